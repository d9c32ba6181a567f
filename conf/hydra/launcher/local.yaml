# Sweeps on one machine: the joblib launcher, one job per core.
#   python stages/reproduce.py -m hypothesis=h3_fz_crucial rig.fz_damage_effect=0,0.45,0.9

defaults:
  - joblib

n_jobs: 2
