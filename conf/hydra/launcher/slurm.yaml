# Sweeps on a SLURM cluster (pip install -e ".[slurm]"): one job per sweep point.
#   python stages/reproduce.py -m hydra/launcher=slurm hypothesis=h3_fz_crucial \
#       rig.fz_damage_effect=0,0.3,0.6,0.9 hypothesis.trials=100
# Adjust partition, time and cpus to your cluster.
defaults:
  - submitit_slurm

partition: null
timeout_min: 60
cpus_per_task: 2
mem_gb: 4
nodes: 1
tasks_per_node: 1
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
