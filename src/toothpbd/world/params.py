"""Parameters of the simulated world: rig, sensor, demonstrator, kinematic fixture, robot.

The values live in ``conf/rig/``, ``conf/demonstrator/``, ``conf/dataset/`` and
``robot:`` in ``conf/config.yaml`` (``docs/rig.md``, ``docs/robot.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from toothpbd.errors import require


@dataclass
class KinematicConfig:
    """Kinematic fixture generator (:mod:`toothpbd.world.kinematic`).

    A known-truth stand-in for recordings: the handle rocks about a fixed
    rotation centre between two goals and the wrench is a linear spring
    reaction. Used for the built-in dataset until the physical rig replaces it,
    and by the tests.
    """

    n_demos: int
    duration_s: float
    jaw: str
    tooth: str
    pose_rate_hz: float
    wrench_rate_hz: float
    clock_offset_s: float
    timestamp_jitter_s: float
    lingual_goal_rad: float
    buccal_goal_rad: float
    primitive_duration_s: float
    handle_radius_m: float
    stiffness_Nm_per_rad: float
    fz_oscillation_N: float
    fz_trend_N: float
    force_noise_N: float
    torque_noise_Nm: float
    sensor_force_range_N: float
    sensor_torque_range_Nm: float


@dataclass
class SideConfig:
    """Elastic-plastic reaction of one side of an intact tooth (Fig 5-2, 5-3).

    The fibre torque on an excursion x ≥ 0 is ``τ_u tanh(k x / τ_u)`` up to the
    ultimate-strength angle ``x_u = ultimate_ratio τ_u / k``, then drops with
    slope ``drop_slope_fraction k`` to ``residual_fraction τ_u``.
    """

    stiffness_Nm_per_rad: float
    ultimate_torque_Nm: float
    ultimate_ratio: float
    yield_fraction: float
    drop_slope_fraction: float
    residual_fraction: float


@dataclass
class SensorConfig:
    """The measurement setup: force/torque sensor and robot recording."""

    pose_rate_hz_min: float
    pose_rate_hz_max: float
    wrench_rate_hz_min: float
    wrench_rate_hz_max: float
    timestamp_jitter_fraction: float
    clock_offset_max_s: float
    force_noise_N: float
    torque_noise_Nm: float
    force_bias_N: float
    torque_bias_Nm: float
    force_range_N: float
    torque_range_Nm: float


@dataclass
class RigConfig:
    """The ground-truth jaw, tooth and sensor (``docs/rig.md``).

    Every causal mechanism has a knob; setting it to 0 switches it off.
    """

    tooth_variation: float
    plastic_variation: float
    tooth_strength: dict[str, float]
    pig_lingual: SideConfig
    pig_buccal: SideConfig
    plastic: SideConfig
    damage_rate: float
    plastic_damage_rate: float
    ultimate_torque_damage_exponent: float
    loose_slope_fraction: float
    gap_per_damage_rad: float
    plastic_gap_per_damage_rad: float
    fz_damage_effect: float
    fz_reference_N: float
    bone_stiffness_Nm_per_rad: float
    plastic_bone_stiffness_Nm_per_rad: float
    bone_angle_rad: float
    bone_recede_rate: float
    bone_soften_rate: float
    bone_fracture_torque_Nm: float
    glue_torque_Nm: float
    glue_break_angle_rad: float
    complications: bool
    gum_angle_lingual_rad: float
    gum_angle_buccal_rad: float
    gum_angle_sd_rad: float
    root_fracture_torque_Nm: float
    root_fracture_margin_rad: float
    extraction_pull_N: float
    extraction_hold_s: float
    rocking_fz_N_per_Nm: float
    fz_fy_coupling: float
    crack_rate_per_s: float
    crack_torque_drop_Nm: float
    crack_damage: float
    root_depth_m: float
    force_height_m: float
    sensor: SensorConfig
    max_damage: float
    crack_heal_rate_per_s: float
    glue_ramp_fraction: float
    ultimate_drop_fraction: float
    root_depth_variation: float
    force_height_variation: float


@dataclass
class DemonstratorConfig:
    """The human demonstrator (``docs/rig.md``, "Demonstrator")."""

    approach_s: float
    retreat_s: float
    approach_distance_m: float
    peak_speed_rad_per_s: float
    speed_variation: float
    acceleration_rad_per_s2: float
    lingual_goal_start_rad: float
    lingual_goal_growth_rad: float
    buccal_goal_rad: float
    plastic_lingual_goal_rad: float
    plastic_buccal_goal_rad: float
    goal_noise_rad: float
    comfort_torque_Nm: float
    plateau_fraction: float
    slow_factor: float
    drop_fraction: float
    dwell_s: float
    dwell_variation: float
    fz_styles: list[str]
    fz_oscillation_N_min: float
    fz_oscillation_N_max: float
    fz_press_N_min: float
    fz_press_N_max: float
    fz_pull_N_min: float
    fz_pull_N_max: float
    fz_press_ramp_s: float
    loose_feel_fraction: float
    sideways_leak_min: float
    sideways_leak_max: float
    tremor_position_m: float
    tremor_angle_rad: float
    tremor_hz: float
    primitive_shift_m: float
    handle_radius_m: float
    handle_tilt_rad_min: float
    handle_tilt_rad_max: float
    lift_m: float
    max_duration_s: float
    internal_dt_s: float
    hand_lag_s: float
    slope_probe_rad: float
    plateau_min_torque_fraction: float
    goal_tolerance_rad: float
    expected_speed_fraction: float
    dwell_log_sd_fraction: float
    loose_feel_primitives: int
    fz_phase_min_pi: float
    fz_phase_max_pi: float
    fz_wave_fade: float
    hand_noise_tau_s: float
    fz_noise_N_per_sqrt_s: float
    fy_noise_N_per_sqrt_s: float


@dataclass
class DemoGroupConfig:
    """``count`` demonstrations on ``jaw`` jaws of tooth type ``tooth`` (rig generator)."""

    jaw: str
    tooth: str
    count: int


@dataclass
class RobotConfig:
    """The simulated robot of the FCE (Sec 7-2, App D; ``docs/robot.md``)."""

    stiffness_Nm_per_rad: float
    damping_ratio: float
    inertia: float
    dt_s: float
    command_hz: float
    fz_lag_s: float
    fz_glitch_s: float
    max_angle_rad: float
    max_velocity_rad_s: float
    max_fz_N: float
    approach_s: float
    retreat_s: float
    pose_noise_m: float
    pose_noise_rad: float
    lift_m: float



def fracture_angle(side: SideConfig, margin: float) -> float:
    """Excursion at which an intact side's root fractures (ultimate angle + margin), rad."""
    return side.ultimate_ratio * side.ultimate_torque_Nm / side.stiffness_Nm_per_rad + margin



def check_rig(rig: RigConfig, demo: DemonstratorConfig, demonstrating: bool = True) -> None:
    """Reject a rig or demonstrator that cannot be physical, naming the key and value.

    ``demonstrating``: the demonstrator's goals must also lie within the fracture angle
    of the rig's intact tooth, for a run in which the demonstrator demonstrates on this
    rig (``demonstrate``); where the robot runs its policies on it instead (an FCE, its
    robustness maps and calibration worlds) they play no part, and a rig world that
    only they would refuse (a stiffer tooth, whose fracture angle is smaller) is
    accepted."""
    for name in ("pig_lingual", "pig_buccal", "plastic"):
        side = getattr(rig, name)
        for key in ("stiffness_Nm_per_rad", "ultimate_torque_Nm", "ultimate_ratio"):
            value = getattr(side, key)
            require(value > 0, f"rig.{name}.{key}", value, "must be > 0")
        require(0 < side.yield_fraction < 1, f"rig.{name}.yield_fraction",
                 side.yield_fraction, "must be in (0, 1)")
        require(0 <= side.residual_fraction < 1, f"rig.{name}.residual_fraction",
                 side.residual_fraction, "must be in [0, 1)")
        require(side.drop_slope_fraction >= 0, f"rig.{name}.drop_slope_fraction",
                 side.drop_slope_fraction, "must be >= 0")
    nonneg = ("tooth_variation", "plastic_variation", "damage_rate", "plastic_damage_rate",
              "ultimate_torque_damage_exponent", "gap_per_damage_rad",
              "plastic_gap_per_damage_rad", "bone_stiffness_Nm_per_rad",
              "plastic_bone_stiffness_Nm_per_rad", "bone_recede_rate",
              "bone_soften_rate", "glue_torque_Nm", "gum_angle_sd_rad", "rocking_fz_N_per_Nm",
              "crack_rate_per_s", "crack_torque_drop_Nm", "crack_damage", "extraction_hold_s",
              "crack_heal_rate_per_s", "root_depth_variation", "force_height_variation")
    for key in nonneg:
        value = getattr(rig, key)
        require(value >= 0, f"rig.{key}", value, "must be >= 0 (0 switches it off)")
    positive = ("fz_reference_N", "bone_angle_rad", "bone_fracture_torque_Nm",
                "glue_break_angle_rad", "gum_angle_lingual_rad", "gum_angle_buccal_rad",
                "root_fracture_torque_Nm", "root_depth_m", "force_height_m",
                "extraction_pull_N", "glue_ramp_fraction")
    for key in positive:
        value = getattr(rig, key)
        require(value > 0, f"rig.{key}", value, "must be > 0")
    require(0 <= rig.fz_damage_effect <= 1, "rig.fz_damage_effect", rig.fz_damage_effect,
             "must be in [0, 1]")
    require(0 < rig.loose_slope_fraction < 1, "rig.loose_slope_fraction",
             rig.loose_slope_fraction, "must be in (0, 1)")
    require(0 < rig.max_damage < 1, "rig.max_damage", rig.max_damage, "must be in (0, 1)")
    require(0 <= rig.ultimate_drop_fraction < 1, "rig.ultimate_drop_fraction",
            rig.ultimate_drop_fraction, "must be in [0, 1)")
    for strength_type, value in rig.tooth_strength.items():
        require(value > 0, f"rig.tooth_strength.{strength_type}", value, "must be > 0")
    s = rig.sensor
    for key in ("pose_rate_hz_min", "pose_rate_hz_max", "wrench_rate_hz_min",
                "wrench_rate_hz_max", "force_range_N", "torque_range_Nm"):
        value = getattr(s, key)
        require(value > 0, f"rig.sensor.{key}", value, "must be > 0")
    for key in ("timestamp_jitter_fraction", "clock_offset_max_s", "force_noise_N",
                "torque_noise_Nm", "force_bias_N", "torque_bias_Nm"):
        value = getattr(s, key)
        require(value >= 0, f"rig.sensor.{key}", value, "must be >= 0")
    require(s.timestamp_jitter_fraction < 0.5, "rig.sensor.timestamp_jitter_fraction",
             s.timestamp_jitter_fraction, "must be < 0.5 (time stamps would reorder)")
    for lo, hi in (("pose_rate_hz_min", "pose_rate_hz_max"),
                   ("wrench_rate_hz_min", "wrench_rate_hz_max")):
        require(getattr(s, lo) <= getattr(s, hi), f"rig.sensor.{lo}", getattr(s, lo),
                 f"must be <= rig.sensor.{hi}={getattr(s, hi)}")

    d = demo
    positive = ("approach_s", "retreat_s", "peak_speed_rad_per_s", "acceleration_rad_per_s2",
                "comfort_torque_Nm", "slow_factor", "handle_radius_m", "max_duration_s",
                "internal_dt_s", "tremor_hz", "fz_press_ramp_s", "lingual_goal_start_rad",
                "plastic_lingual_goal_rad", "hand_lag_s", "slope_probe_rad",
                "expected_speed_fraction", "hand_noise_tau_s")
    for key in positive:
        value = getattr(d, key)
        require(value > 0, f"demonstrator.{key}", value, "must be > 0")
    for key in ("approach_distance_m", "speed_variation", "lingual_goal_growth_rad",
                "goal_noise_rad", "dwell_s", "dwell_variation", "tremor_position_m",
                "tremor_angle_rad", "primitive_shift_m", "lift_m", "drop_fraction",
                "sideways_leak_min", "sideways_leak_max", "fz_oscillation_N_min",
                "plateau_min_torque_fraction", "goal_tolerance_rad", "dwell_log_sd_fraction",
                "fz_noise_N_per_sqrt_s", "fy_noise_N_per_sqrt_s"):
        value = getattr(d, key)
        require(value >= 0, f"demonstrator.{key}", value, "must be >= 0")
    for key in ("buccal_goal_rad", "plastic_buccal_goal_rad"):
        value = getattr(d, key)
        require(value < 0, f"demonstrator.{key}", value, "buccal goals are negative angles")
    require(0 < d.plateau_fraction < 1, "demonstrator.plateau_fraction", d.plateau_fraction,
             "must be in (0, 1)")
    require(0 < d.loose_feel_fraction < 1, "demonstrator.loose_feel_fraction",
             d.loose_feel_fraction, "must be in (0, 1)")
    require(0 <= d.fz_wave_fade <= 1, "demonstrator.fz_wave_fade", d.fz_wave_fade,
            "must be in [0, 1]")
    require(d.loose_feel_primitives >= 1, "demonstrator.loose_feel_primitives",
            d.loose_feel_primitives, "must be >= 1")
    require(d.internal_dt_s <= 0.02, "demonstrator.internal_dt_s", d.internal_dt_s,
             "must be <= 0.02 s to resolve the hand's motion")
    for lo, hi in (("fz_oscillation_N_min", "fz_oscillation_N_max"),
                   ("fz_press_N_min", "fz_press_N_max"), ("fz_pull_N_min", "fz_pull_N_max"),
                   ("sideways_leak_min", "sideways_leak_max"),
                   ("handle_tilt_rad_min", "handle_tilt_rad_max"),
                   ("fz_phase_min_pi", "fz_phase_max_pi")):
        require(getattr(d, lo) <= getattr(d, hi), f"demonstrator.{lo}", getattr(d, lo),
                 f"must be <= demonstrator.{hi}={getattr(d, hi)}")
    require(d.fz_press_N_max <= 0, "demonstrator.fz_press_N_max", d.fz_press_N_max,
             "pressing is a negative vertical force")
    require(d.fz_pull_N_min >= 0, "demonstrator.fz_pull_N_min", d.fz_pull_N_min,
             "pulling is a positive vertical force")
    styles = {"peaks", "sinusoid"}
    require(bool(d.fz_styles) and set(d.fz_styles) <= styles, "demonstrator.fz_styles",
             list(d.fz_styles), f"must be a non-empty subset of {sorted(styles)}")
    if not demonstrating:
        return
    # Goals the rig cannot survive: beyond the fracture angle of an intact tooth.
    goals = {
        "demonstrator.plastic_lingual_goal_rad": (d.plastic_lingual_goal_rad, rig.plastic),
        "demonstrator.plastic_buccal_goal_rad": (-d.plastic_buccal_goal_rad, rig.plastic),
        "demonstrator.buccal_goal_rad": (-d.buccal_goal_rad, rig.pig_buccal),
        "demonstrator.lingual_goal_start_rad": (d.lingual_goal_start_rad, rig.pig_lingual),
    }
    for key, (goal, side) in goals.items():
        limit = fracture_angle(side, rig.root_fracture_margin_rad)
        require(goal < limit, key, goal if "buccal" not in key else -goal,
                 f"beyond the rig's fracture angle {limit:.3g} rad of an intact tooth")



def check_robot(r: RobotConfig) -> None:
    """Reject robot settings the simulated robot cannot run, naming the key and value."""
    for key in ("stiffness_Nm_per_rad", "damping_ratio", "inertia", "dt_s", "command_hz",
                "max_angle_rad", "max_velocity_rad_s", "max_fz_N", "approach_s", "retreat_s"):
        value = getattr(r, key)
        require(math.isfinite(value) and value > 0, f"robot.{key}", value,
                "must be a finite number > 0")
    for key in ("fz_lag_s", "fz_glitch_s", "pose_noise_m", "pose_noise_rad"):
        value = getattr(r, key)
        require(math.isfinite(value) and value >= 0, f"robot.{key}", value,
                "must be a finite number >= 0")
    steps = 1.0 / (r.command_hz * r.dt_s)
    require(abs(steps - round(steps)) < 1e-9 and steps >= 1, "robot.command_hz", r.command_hz,
            f"must divide the step rate 1/robot.dt_s = {1 / r.dt_s:g} Hz")
    require(r.fz_glitch_s < 1.0 / r.command_hz, "robot.fz_glitch_s", r.fz_glitch_s,
            f"must be shorter than one command period ({1 / r.command_hz:g} s)")
    # symplectic Euler on the impedance alone is stable for ω dt < 2, ω = sqrt(K / I)
    omega_dt = math.sqrt(r.stiffness_Nm_per_rad / r.inertia) * r.dt_s
    require(omega_dt < 1.0, "robot.stiffness_Nm_per_rad", r.stiffness_Nm_per_rad,
            f"with robot.inertia={r.inertia} and robot.dt_s={r.dt_s}, sqrt(K/I)·dt = "
            f"{omega_dt:.3g}: the integration would be inaccurate or unstable (needs < 1)")
