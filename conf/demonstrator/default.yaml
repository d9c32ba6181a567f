# The human demonstrator (docs/rig.md, "Demonstrator").
approach_s: 3.0
retreat_s: 3.0
approach_distance_m: 0.06
peak_speed_rad_per_s: 0.3
speed_variation: 0.15
acceleration_rad_per_s2: 1.0
lingual_goal_start_rad: 0.16
lingual_goal_growth_rad: 0.1
buccal_goal_rad: -0.25
plastic_lingual_goal_rad: 0.9
plastic_buccal_goal_rad: -0.7
goal_noise_rad: 0.015
comfort_torque_Nm: 4.5
plateau_fraction: 0.35
slow_factor: 0.35
drop_fraction: 0.04
dwell_s: 0.6
dwell_variation: 0.5
fz_styles:
- peaks
- sinusoid
fz_oscillation_N_min: 5.0
fz_oscillation_N_max: 20.0
fz_press_N_min: -40.0
fz_press_N_max: -20.0
fz_pull_N_min: 10.0
fz_pull_N_max: 30.0
fz_press_ramp_s: 10.0
loose_feel_fraction: 0.5
sideways_leak_min: 0.5
sideways_leak_max: 0.8
tremor_position_m: 0.0003
tremor_angle_rad: 0.003
tremor_hz: 9.0
primitive_shift_m: 0.0015
handle_radius_m: 0.08
handle_tilt_rad_min: 0.6
handle_tilt_rad_max: 1.0
lift_m: 0.04
max_duration_s: 300.0
internal_dt_s: 0.005
hand_lag_s: 0.12               # first-order lag of the hand's angular velocity
slope_probe_rad: 0.02          # angle step over which the hand feels the slope
plateau_min_torque_fraction: 0.25  # a plateau counts only above this fraction of the peak torque
goal_tolerance_rad: 0.001      # the goal is reached within this angle
expected_speed_fraction: 0.6   # mean over peak speed: paces the F_z wave over a primitive
dwell_log_sd_fraction: 0.5     # log-normal sd of the dwell = this × dwell_variation
loose_feel_primitives: 2       # the first primitives per side whose slope is the "intact" feel
fz_phase_min_pi: 0.3           # phase lag of the F_z sinusoid, in units of π ...
fz_phase_max_pi: 0.7           # ... drawn per demonstration
fz_wave_fade: 0.7              # fraction of the F_z oscillation that fades while pulling
hand_noise_tau_s: 0.5          # correlation time of the hand's force noise
fz_noise_N_per_sqrt_s: 1.5     # intensity of the hand's F_z noise
fy_noise_N_per_sqrt_s: 0.8     # intensity of the hand's F_y noise
