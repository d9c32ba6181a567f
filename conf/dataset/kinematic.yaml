# Kinematic fixture recordings with known geometry (src/toothpbd/synthetic.py):
# rocking about a fixed rotation centre, a linear spring reaction, no damage.
name: kinematic
generator: kinematic
kinematic:
  n_demos: 3
  duration_s: 40.0
