# The ground-truth rig: jaw, tooth, sensor (docs/rig.md). 0 switches a mechanism off.
tooth_variation: 0.12
plastic_variation: 0.06
tooth_strength:
  molar: 1.0
  premolar: 0.85
  canine: 0.95
  incisor: 0.7
pig_lingual:
  stiffness_Nm_per_rad: 16.0
  ultimate_torque_Nm: 3.2
  ultimate_ratio: 2.0
  yield_fraction: 0.7
  drop_slope_fraction: 1.5
  residual_fraction: 0.3
pig_buccal:
  stiffness_Nm_per_rad: 14.0
  ultimate_torque_Nm: 3.4
  ultimate_ratio: 2.0
  yield_fraction: 0.7
  drop_slope_fraction: 1.5
  residual_fraction: 0.3
plastic:
  stiffness_Nm_per_rad: 11.0
  ultimate_torque_Nm: 4.5
  ultimate_ratio: 2.6
  yield_fraction: 0.7
  drop_slope_fraction: 1.5
  residual_fraction: 0.3
damage_rate: 1.1
plastic_damage_rate: 0.4
ultimate_torque_damage_exponent: 0.6
loose_slope_fraction: 0.35
gap_per_damage_rad: 0.04
plastic_gap_per_damage_rad: 0.1
fz_damage_effect: 0.9
fz_reference_N: 20.0
bone_stiffness_Nm_per_rad: 50.0
plastic_bone_stiffness_Nm_per_rad: 0.0   # plastic jaws: no bone ("two buccal sides", Sec 7-3)
bone_angle_rad: 0.1
bone_recede_rate: 0.6
bone_soften_rate: 3.0
bone_fracture_torque_Nm: 9.0
glue_torque_Nm: 1.5
glue_break_angle_rad: 0.12
complications: true
gum_angle_lingual_rad: 0.95
gum_angle_buccal_rad: 0.85
gum_angle_sd_rad: 0.06
root_fracture_torque_Nm: 8.5
root_fracture_margin_rad: 0.2
extraction_pull_N: 8.0
extraction_hold_s: 1.0
rocking_fz_N_per_Nm: 1.5
fz_fy_coupling: 0.1
crack_rate_per_s: 0.08
crack_torque_drop_Nm: 0.35
crack_damage: 0.01
root_depth_m: 0.015
force_height_m: 0.08
sensor:
  pose_rate_hz_min: 80.0
  pose_rate_hz_max: 100.0
  wrench_rate_hz_min: 100.0
  wrench_rate_hz_max: 500.0
  timestamp_jitter_fraction: 0.05
  clock_offset_max_s: 0.5
  force_noise_N: 0.4
  torque_noise_Nm: 0.03
  force_bias_N: 0.5
  torque_bias_Nm: 0.05
  force_range_N: 660.0
  torque_range_Nm: 60.0
max_damage: 0.95             # damage never reaches 1: the fibres keep a remnant of their slope
crack_heal_rate_per_s: 0.5   # a crack's torque step closes at this many steps per s (~2 s)
glue_ramp_fraction: 0.3      # the glue torque builds up over this fraction of glue_break_angle_rad
ultimate_drop_fraction: 0.01 # ultimate strength: a fall by this fraction below the excursion's peak
root_depth_variation: 0.1    # log-normal sd of root_depth_m per tooth
force_height_variation: 0.05 # log-normal sd of force_height_m per tooth
