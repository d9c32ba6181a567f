# A tiny generated dataset for tests: two short demonstrations.
name: fixture
generator: kinematic
synthetic:
  n_demos: 2
  duration_s: 8.0
  pose_rate_hz: 80.0
  wrench_rate_hz: 100.0
