# Sweeps with Ray (pip install -e ".[ray]"): `ray.init()` starts a Ray instance on
# this machine (address: null), or joins a running cluster with
# hydra.launcher.ray.init.address=auto (after `ray start --head`), e.g.
#   python stages/reproduce.py -m hydra/launcher=ray_local hypothesis=h6_large_goals_gum \
#       rig.gum_angle_buccal_rad=0.8,0.85,0.9,0.95
# The file is not called ray.yaml: `defaults: [ray]` would then name this file itself.
defaults:
  - ray

ray:
  init:
    address: null
    num_cpus: 2             # a local instance: the cores it may use
    include_dashboard: false
  remote:
    num_cpus: 1             # one core per sweep job (its trials run in turn)
