# Sweeps on one machine: the joblib launcher, one job per core.
#   python stages/reproduce.py -m hydra/launcher=local hypothesis=h3_fz_crucial \
#       rig.fz_damage_effect=0,0.45,0.9 fce.n_jobs=1
defaults:
  - joblib

n_jobs: 2
