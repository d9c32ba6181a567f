# Root configuration of every stage. Types are checked against the structured
# config in src/toothpbd/config/schema.py: an unknown key or a wrong type is an error.
defaults:
  - config_schema
  - dataset: synthetic
  - rig: default
  - demonstrator: default
  - hypothesis: h1_working_policy
  - override hydra/job_logging: toothpbd   # one line per stage on stdout
  - override hydra/output: toothpbd   # run in place, sweeps under multirun/
  - override hydra/launcher: local   # sweeps (-m) run in parallel: conf/hydra/launcher/
  - override hydra/sweeper: toothpbd   # checks a batch of jobs before any runs: src/hydra_plugins/
  - _self_

seed: 0

# Every path a stage reads or writes; dvc.yaml reads this group too (vars), so
# each output is named once (docs/configuration.md).
paths:
  raw_root: data/raw
  processed_dir: data/processed
  metrics_dir: metrics
  plots_dir: plots
  models_dir: models
  reports_dir: reports
  runs_root: runs         # a stage run by hand on another dataset than params.yaml's writes here
  calibration: benchmarks/results/calibration.json   # benchmarks/calibration.py's result, cited by the report
  files:
    samples: samples.parquet            # in processed_dir
    primitives: primitives.parquet
    changepoints: changepoints.parquet
    simulation: simulation              # the simulate stage's directory in processed_dir
    transform_metrics: transform.json   # in metrics_dir
    learn_metrics: learn.json
    simulate_metrics: simulate.json
    fce: fce                            # the FCE's directory in raw_root, processed_dir, metrics_dir
    fce_lab: fce_lab                    # a lab's own FCE runs, analysed (fce.recordings)
    params: params.yaml                 # the pipeline-level list of hypotheses
    fce_tables:                         # in processed_dir/fce/<h>/: what reproduce writes
      trials: trials.parquet            # one row per trial: measures, outcome, QC
      commands: commands.parquet        # the robot's command log
      node: primitives_commanded.parquet  # what the control node did per primitive
      samples: samples.parquet          # a few analysed trials per arm (report figures)
      primitives: primitives.parquet    # the primitives of every analysed trial
    summary: summary                    # in metrics_dir: the small flat metrics and plot series
                                        # that DVC compares across revisions (committed to git)
    provenance: provenance.json         # in processed_dir and models_dir: the dataset they are from
    report_figures: figures             # in reports_dir: the report's figures
    robustness: robustness              # in processed_dir/<robustness>/<h>/: the robustness stage's maps and plan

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
  min_overlap_fraction: 0.8   # fewer of the pose rows than this inside the wrench stream: a warning
  max_angle_rad: 6.283185307179586   # |angle| above 2π looks like degrees
  max_position_m: 2.0         # |position| above 2 m looks like millimetres
  saturation_fraction: 0.995  # |value| at this fraction of the sensor range ...
  saturation_run: 5           # ... for this many samples in a row is saturation
  rate_tolerance: 0.5         # median rate may differ from rates_hz by this fraction
  rigid_tolerance: 1.0e-06    # H_r2s: max |RᵀR − I|, |det R − 1|
  min_tooth_spacing_m: 0.002  # in the x-y plane of the sensor, where the tooth row is fitted
  strict: false               # true: every warning below (and unread files) is an error
  # plausibility: physical evidence that a valid recording is also right (warnings)
  min_peak_force_N: 2.0       # peak |F| of a demonstration below this: forces in kN?
  contact_fraction: 0.1       # in contact: |T_x| above this fraction of its peak
  euler_fit_ratio: 1.25       # another Euler reading of a/b/c fitting the pivot this many times better than ZYX: wrong convention
  max_pivot_distance_m: 0.05  # fitted rotation centre at most this far from the target tooth
  max_clock_lag_s: 0.5        # pose–torque cross-correlation peak at most this far from 0 ...
  clock_lag_search_s: 5.0     # ... searched over ± this lag
  lag_resolution_s: 0.02      # ... on a grid of this step
  min_lag_correlation: 0.3    # ... and judged only if the peak correlation reaches this
  first_side: lingual         # the first rocking movement goes this way (null: not checked)
  first_side_amplitude_rad: 0.05  # ... judged where the angle first leaves its start by this; a
                                  # handle never turning this far in contact is no_rocking
  max_window_fraction: 0.5    # transform.trim_window_s above this fraction of a demonstration: no trimming

# Repairs, each off unless asked for; every repaired row is counted in metrics
repair:
  drop_duplicate_rows: false
  fill_gaps_max_samples: 0
  fill_gaps_min_periods: 1.75   # a step beyond this many median steps is a hole (of about k + 1 for k rows)

align:
  max_interval_s: null        # null: max_gap_factor wrench periods

# The analysis of Ch 4 (docs/transform.md)
transform:
  resample_hz: 50.0
  filter_tau_s: 0.2
  filter_mode: zero_phase
  derivative: forward
  small_variance_fraction: 0.2
  correlation_threshold: 0.95
  representative_priority:
  - orientation
  - position
  - torque
  - force
  trim_window_s: 1.5
  trim_iterations: 2
  max_trim_fraction: 0.5
  exclude_bad_demos: false
  min_speed_rad_per_s: 0.03
  min_primitive_amplitude_rad: 0.05
  min_primitives: 2
  onset_filter_tau_s: 0.05      # primitive onsets: the angle filtered only this lightly (zero phase)
  onset_noise_sds: 4.0          # ... and moving once this many noise sds off the turning point
  changepoint_splits_per_primitive: 4
  changepoint_min_distance_s: 0.5
  pelt_min_segment_s: 0.06      # slow-downs: shortest segment of the piecewise-linear angle
  slowdown_speed_ratio: 0.6     # ... a slow regime: below this fraction of the speed before it
  slowdown_min_duration_s: 0.2  # ... going on, still moving, at least this long
  slowdown_noise_window_s: 0.2  # ... the penalty's noise: the angle about a local cubic this long
  plateau_slope_ratio: 0.35     # plateau of the reaction: T_x-angle slope below this of the stiffest
  plateau_min_span_rad: 0.02    # ... the stiffest over a segment of at least this angle
  plateau_min_advance_rad: 0.01 # ... and the angle advancing this far on the plateau
  crack_threshold: 6.0          # cracks: a release beyond both trends by this many noise sds
  crack_min_separation_s: 1.0
  crack_trend_samples: 5        # ... each side's trend over this many wrench samples
  convergence_cv: 0.15
  monotonic_threshold: 0.6
  independence_threshold: 0.3
  boundary_tolerance_s: 0.5
  changepoint_tolerance_s: 1.0
  crack_tolerance_s: 0.3
  trim_partner_r: 0.5           # trimming: positions with overall |r| >= this with O_x
  rest_fraction: 0.05           # angle zero: |T_x|, |F_y| within this fraction of their extremes
  rest_min_samples: 5           # ... in at least this many samples (else the first angle)
  min_rocking_amplitudes: 2.0   # O_x must vary by this many min_primitive_amplitude_rad
  circle_refits: 3              # rotation centre: outlier refits of the circle fit (App B)
  circle_outlier_mads: 3.0      # ... leaving out samples this many robust spreads off
  circle_min_tolerance_m: 0.002 # ... but never closer than this
  circle_min_samples: 10        # ... and stopping when fewer samples would be left
  slope_from_goal_fraction: 0.2 # contour slopes on the outward samples from this fraction
  slope_to_goal_fraction: 0.8   # ... to this fraction of the goal
  profile_points: 50            # points of each primitive's profile (control variables)

# The learning of Ch 5-6 (docs/learn.md)
learn:
  policy_components: 4
  reaction_components: 4
  points_per_primitive: 50
  reg_covar: 0.0001
  n_init: 3
  covariance: total
  detector_window: 12             # the thesis's detector (Fig 6-11): window of the GMM, ...
  detector_threshold: 0.0         # ... mean log-likelihood above this fires it (Eq (6-1))
  detector_train_fraction: 0.5    # ... trained on the first this fraction of the pig demos
  detector_context: 25            # ... on pushes of at least this many samples
  detector_drop_fraction: 0.01    # the detector: the torque this far below its running max ...
  detector_min_advance_rad: 0.002 # ... with the angle this far beyond where the max was
  detector_lead_fraction: 0.3     # ... reading the torque with this share of the filter lag led
  detector_lead_samples: 5        # ... back by a difference over this many samples,
  detector_plateau_fraction: 0.7  # ... once the contour's slope fell below this of its stiffest
  detector_probe_rad: 0.02        # ... read over this angle step (the plateau of Fig 5-2)
  detector_tolerance_s: 1.0       # scoring: a firing within this of a crossing detects it

# The closed-loop simulation of Ch 7-1 (docs/simulate.md)
simulate:
  n_trials: 200
  duration_s: 300.0
  dt_s: 0.01
  decision_hz: 10.0
  mass: 1.0
  stiffness_Nm_per_rad: 200.0
  damping_ratio: 0.7
  k_ph: 4.0
  k_vh: 0.0
  k_i: 50.0
  env_stiffness_max_Nm_per_rad: 20.0
  primitive_duration_s: 3.0
  dwell_s: 1.0
  goal_tolerance_rad: 0.02
  max_angle_rad: 1.0
  max_velocity_rad_s: 0.6
  max_fz_N: 60.0
  pig_lingual_goal_start_rad: 0.15
  pig_lingual_goal_growth_rad: 0.03
  pig_buccal_goal_rad: -0.25
  plastic_lingual_goal_rad: 0.9
  plastic_buccal_goal_rad: -0.7
  plastic_half_goal_primitives: 2
  plastic_onset: 0.7
  pig_bone_pushes: null          # null: as learned from the demonstrations (learn.bone_phase)
  pig_bone_stiffness_factor: 1.0
  fz_oscillation_N: 20.0
  fz_trend_min_N: -30.0
  fz_pull_max_N: 20.0
  slope_perturbation: 0.1
  use_detector: true
  max_abs_theta_rad: 3.0
  max_abs_omega_rad_s: 20.0
  loose_slope_ratio: 0.5         # loose: the lingual slope < this × initial (F_z pulls, phase 3)
  pig_phase3_slope_ratio: 0.9    # pig phase 2 → 3: lingual slope < this × initial (a 10 % drop)
  fz_press_ramp_primitives: 4    # the F_z press trend reaches fz_trend_min_N over these primitives
  plastic_phase1_goal_fraction: 0.5  # plastic phase 1: this fraction of the goals (Sec 6-3-1: half)
  goal_floor_rad: 1.0e-9         # |goal|, |goal − start| at least this as divisors (F_z, overshoot)
  max_torque_floor_Nm: 1.0e-6    # the slope–max-torque trend (Fig 5-6) is at least this
  compact_min_trials: 64         # finished trials leave the arrays once at least this many ...
  compact_idle_fraction: 0.5     # ... and this fraction of the rows are done (outcomes unchanged)
  trace_trials: 4                # trajectories kept for the first this many trials

# The simulated robot of the FCE (Sec 7-2, App D; docs/robot.md)
robot:
  stiffness_Nm_per_rad: 300.0   # Cartesian impedance about the rotation centre (Sec 7-2)
  damping_ratio: 1.0            # critically damped
  inertia: 1.0
  dt_s: 0.01
  command_hz: 10.0              # the control node's rate (Sec 7-2)
  fz_lag_s: 0.05                # force overlay response
  fz_glitch_s: 0.03             # App D: a new force command first switches the force off
  max_angle_rad: 1.2            # safety limits: never commanded beyond
  max_velocity_rad_s: 0.6
  max_fz_N: 40.0
  approach_s: 3.0
  retreat_s: 3.0
  pose_noise_m: 0.0001
  pose_noise_rad: 0.001
  lift_m: 0.01                  # the tooth, once out, is lifted this far during the retreat

# Factor-Controlled Experiments (docs/fce.md); the hypotheses are conf/hypothesis/*.yaml
fce:
  alpha: 0.05
  # loosened: the elastic slope down to this fraction of its first value; null: the rig's
  # own definition of loose, rig.loose_slope_fraction (a lab sets what its clinicians call
  # loose, docs/fce.md)
  loose_slope_ratio: null
  loose_margin: 0.02            # the verdict of a criterion on loosened is also given with the loose
                                # ratio moved by this much either way: the median |error| of one
                                # tooth's slope ratio against the rig's truth (0.020 over 556 teeth
                                # of untuned worlds, benchmarks/slope_worlds.py)
  slope_side: buccal            # the slope ratio's side: the one without a hard bone (Fig 5-1)
  slope_band_low_fraction: 0.05   # elastic slope: first a line where the torque is between
  slope_band_high_fraction: 0.3   # ... these fractions of the way from its floor to its peak,
  slope_fit_fraction: 0.6       # ... then the saturating curve of Fig 5-2 up to this fraction
  slope_smoothing_s: 0.1        # ... found on the torque smoothed over this long
  slope_min_samples: 8          # ... a slope from at least this many samples
  slope_min_excursion_rad: 0.05 # excursions smaller than this are not read
  slope_trend_estimates: 8      # the end slope: ln-slope trend per push of the side's last estimates
  full_goal_fraction: 0.75      # full-goal excursion: at least this fraction of the side's largest
  asymmetry_step_rad: 0.02      # side asymmetry: the stiffest slope over this angle step
  keep_samples: 3               # analysed trials per arm kept for the report figures
  keep_recordings: true         # false: each robot recording is analysed in memory, not written
                                # (a sweep of many worlds: ~1.3 MB a trial); the results are the same
  pair_difference: 0.0          # paired arms: how far the second tooth of a pair differs from the
                                # first, sds of independent variation (0: the same tooth; 1: unrelated)
  out_dir: null                 # null: DVC paths; a sweep writes under its own directory
  recordings: null              # a lab's FCE runs (<arm>_<trial>/ recordings): analyse, run nothing
  policy:                       # the working policy (Sec 7-3); an arm overrides one factor
    jaw: plastic
    tooth: molar
    shape: pig_buccal           # models/policy_<shape>: the pig jaw's buccal policy
    lingual_goal_rad: 0.7
    buccal_goal_rad: 0.9
    half_goal_primitives: 2     # the first primitives go to half the goals (safety)
    primitive_duration_s: 4.0
    dwell_s: 1.0
    max_primitives: 16
    fz_mode: periodic           # periodic | constant | none
    fz_trend_min_N: -30.0       # press (Sec 7-3)
    fz_trend_max_N: 25.0        # pull once it feels loose
    fz_oscillation_N: 10.0
    fz_constant_N: -25.0
    pull_slope_fraction: 0.5

# The report over the FCE results (reports/fce.md)
report:
  hypotheses: []                # empty: the `hypotheses` list of params.yaml
  results: fce                  # fce: the simulated runs; fce_lab: a lab's own (fce.recordings)
  out_dir: null                 # null: paths.reports_dir

# The interactive viewer (docs/viewer.md): `toothpbd view` and reports/fce.html
viewer:
  max_points: 6000              # samples of one stream on a page (decimated for display only)
  out_dir: views                # where `toothpbd view` writes unless --out says (not a DVC output)

# Power and sample size of a hypothesis's test, and a sequential design (docs/planning.md):
# `toothpbd plan <hypothesis>` and the robustness stage (the report's power table)
plan:
  targets: [0.8, 0.9]           # powers whose sample sizes are reported
  min_effect: 0.25              # one arm: plan for a rate this far beyond p0 (two arms: their min_effect)
  control_rate: 0.5             # two independent arms: the control arm's rate
  opposite_rate: 0.05           # two paired arms: share of pairs going against the prediction
  max_trials: 300               # the sample-size search stops here (per arm)
  simulations: 4000             # Monte-Carlo experiments of the sequential design (each way)
  seed: 0
  rig_replicates: 0             # FCE runs on the rig with new seeds for the rig's own power (0: none)
  sequential:
    max_factor: 2.0             # at most this × the fixed design's trials for the first target
    futility: 0.2               # stop for futility when the e-value falls below this (0: never)

# Robustness maps of the verdicts over the rig's mechanisms (docs/planning.md):
# the robustness stage (dvc.yaml; the report's maps) and `toothpbd robustness <hypothesis>`
robustness:
  scales: [0.0, 0.25, 0.5, 1.0, 2.0, 4.0]   # grid: these multiples of the rig's value
  values:                       # explicit grids (a mechanism whose rig value is 0 has no scale)
    plastic_bone_stiffness_Nm_per_rad: [0.0, 10.0, 20.0, 30.0, 45.0, 60.0]
  bisection_steps: 3            # per verdict change between grid neighbours
  pairs: {}                     # 2-D maps per hypothesis, e.g.
                                # {h1_working_policy: [[fz_damage_effect, plastic_damage_rate]]}
  pair_points: 5                # grid points per axis of a 2-D map
  mechanisms: {}                # rig keys mapped besides a hypothesis's depends_on, e.g.
                                # {h3_fz_crucial: [damage_rate]}
  out_dir: robustness           # where `toothpbd robustness` writes (the stage: paths)
  # rig values chosen from the thesis's own outcomes (docs/rig.md marks them "FCE outcome");
  # a verdict that depends on one is no independent evidence for the thesis
  set_from_thesis:
    fz_damage_effect:
      value: 0.9
      source: "Sec 8-2-2: none of the runs without F_z loosened the tooth"
    plastic_damage_rate:
      value: 0.4
      source: "Sec 8-2-3: the initial policy loosened 9 of 10 plastic teeth in one session"
    gum_angle_lingual_rad:
      value: 0.95
      source: "Sec 8-2-2: the large goals [0.7, 0.9] rad damaged gums, the small ones did not"
    gum_angle_buccal_rad:
      value: 0.85
      source: "Sec 8-2-2: the large goals [0.7, 0.9] rad damaged gums, the small ones did not"
    fz_fy_coupling:
      value: 0.1
      source: "Sec 8-2-1: the F_y trend of the robot runs stayed below 1/3 of the F_z trend"
    rocking_fz_N_per_Nm:
      value: 1.5
      source: "Sec 8-2-2, Fig 8-7: F_z oscillates strongly with no F_z commanded"
    plastic_bone_stiffness_Nm_per_rad:
      value: 0.0
      source: "Sec 7-3, 8-2-1: the plastic jaw has two buccal sides"

# Calibration of the verdicts over worlds of known truth (docs/planning.md):
# benchmarks/calibration.py; no stage reads these
calibration:
  null_worlds: 200              # worlds whose factor is inert (treatment arm = control arm's policy)
  effect_worlds: 200            # worlds whose true effect's lower bound reaches min_effect
  null_designs:                 # two-arm hypotheses and the designs they are run in
    h3_fz_crucial: [paired, unpaired]
    h6_large_goals_gum: [paired]
    h7_pig_fz_crucial: [paired, unpaired]
  effect_designs:
    h3_fz_crucial: [paired, unpaired]
    h6_large_goals_gum: [paired]
    h7_pig_fz_crucial: [paired]
  populations:                  # tooth populations: rig keys at these multiples of the rig's value
    rig: {}
    strong:
      plastic.stiffness_Nm_per_rad: 1.25
      plastic.ultimate_torque_Nm: 1.25
      pig_lingual.stiffness_Nm_per_rad: 1.25
      pig_lingual.ultimate_torque_Nm: 1.25
      pig_buccal.stiffness_Nm_per_rad: 1.25
      pig_buccal.ultimate_torque_Nm: 1.25
    wide:
      plastic_variation: 2.5
      tooth_variation: 2.0
      gum_angle_sd_rad: 2.0
    fast_damage:
      plastic_damage_rate: 1.3
      damage_rate: 1.3
  null_pair_differences: [0.0, 0.5, 1.0]   # fce.pair_difference of the paired worlds
  effect_pair_differences: [0.0, 0.5]
  truth_teeth: 400              # teeth (pairs) per arm of an effect family's true rates
  level: 0.95                   # the intervals of the true rates and of the summary
  seed: 1000                    # null world i: seed + i; effect world i: seed + effect_seed_offset + i
  effect_seed_offset: 100000
  truth_seed_offset: 200000     # the truth of effect family j: seed + truth_seed_offset + j

# How a run executes, not what it computes: no stage tracks these, so changing
# them reruns nothing
execution:
  n_jobs: 2                     # FCE trials in parallel processes
  fce_batch_size: 64            # FCE trials stepped together in one process (1: one at a time);
                                # results do not depend on it (docs/robot.md, "Batches")

# Hydra writes nothing of its own into the repository on `dvc repro`: no .hydra/
# directory, no change of directory. Where runs and sweeps go is in
# conf/hydra/output/toothpbd.yaml, how stages log in conf/hydra/job_logging/toothpbd.yaml
# (group files: `dvc exp run -S` rewrites this file, which holds no interpolation).
hydra:
  output_subdir: null
  job:
    chdir: false
