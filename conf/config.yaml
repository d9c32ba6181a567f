# Root configuration of every stage. Types are checked against the structured
# config in src/toothpbd/config.py: an unknown key or a wrong type is an error.
defaults:
  - config_schema
  - dataset: synthetic
  - rig: default
  - demonstrator: default
  - override hydra/job_logging: stdout
  - _self_

seed: 0

paths:
  raw_root: data/raw
  processed_dir: data/processed
  metrics_dir: metrics
  plots_dir: plots

# rosbag2 topic names (a demo's setup.yaml `topics` entry takes precedence)
topics:
  pose: /forceps/pose
  wrench: /ft_sensor/wrench

# Checks of raw recordings (docs/recording-format.md, "Validation")
validation:
  max_gap_factor: 5.0         # a time step above this many nominal periods is a gap
  min_duration_s: 5.0
  min_rows: 50
  min_overlap_s: 5.0          # pose and wrench must overlap at least this long
  max_angle_rad: 6.283185307179586   # |angle| above 2π looks like degrees
  max_position_m: 2.0         # |position| above 2 m looks like millimetres
  saturation_fraction: 0.995  # |value| at this fraction of the sensor range ...
  saturation_run: 5           # ... for this many samples in a row is saturation
  rate_tolerance: 0.5         # median rate may differ from rates_hz by this fraction
  rigid_tolerance: 1.0e-06    # H_r2s: max |RᵀR − I|, |det R − 1|
  min_tooth_spacing_m: 0.002

# Repairs, each off unless asked for; every repaired row is counted in metrics
repair:
  drop_duplicate_rows: false
  fill_gaps_max_samples: 0

align:
  max_interval_s: null        # null: max_gap_factor wrench periods

hydra:
  run:
    dir: .
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  output_subdir: null
  job:
    chdir: false
