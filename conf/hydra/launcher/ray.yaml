# Sweeps on a Ray cluster (pip install -e ".[ray]"): start or join a cluster
# (`ray start --head`, or set ray.init.address), then
#   python stages/reproduce.py -m hydra/launcher=ray hypothesis=h6_large_goals_gum \
#       rig.gum_angle_buccal_rad=0.8,0.85,0.9,0.95
defaults:
  - ray

ray:
  init:
    address: null
  remote:
    num_cpus: 2
