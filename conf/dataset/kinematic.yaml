# Kinematic fixture recordings with known geometry (src/toothpbd/world/kinematic.py):
# rocking about a fixed rotation centre, a linear spring reaction, no damage.
name: kinematic
generator: kinematic
groups: []
leak_free: 0
kinematic:
  n_demos: 3
  duration_s: 40.0
  jaw: pig
  tooth: molar
  pose_rate_hz: 100.0
  wrench_rate_hz: 200.0
  clock_offset_s: 0.35
  timestamp_jitter_s: 0.0005
  lingual_goal_rad: 0.35
  buccal_goal_rad: -0.30
  primitive_duration_s: 4.0
  handle_radius_m: 0.09
  stiffness_Nm_per_rad: 15.0
  fz_oscillation_N: 10.0
  fz_trend_N: -20.0
  force_noise_N: 0.3
  torque_noise_Nm: 0.02
  sensor_force_range_N: 660.0
  sensor_torque_range_Nm: 60.0
