"""Structured configuration of every stage, registered in Hydra's ConfigStore.

The dataclasses here are the schema: Hydra type-checks every key of
``conf/config.yaml`` and of every command-line override against them, so a typo
or a value of the wrong type is an error naming the key. ``conf/`` holds the
values; the defaults here mirror them so that the library can be used from
Python without Hydra.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from hydra.core.config_store import ConfigStore

from toothpbd.errors import ConfigError

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


@dataclass
class PathsConfig:
    """Where the stages read and write, relative to the repository root."""

    raw_root: str = "data/raw"
    processed_dir: str = "data/processed"
    metrics_dir: str = "metrics"
    plots_dir: str = "plots"
    models_dir: str = "models"


@dataclass
class TopicsConfig:
    """rosbag2 topic names; a demo's ``setup.yaml`` ``topics`` entry takes precedence."""

    pose: str = "/forceps/pose"
    wrench: str = "/ft_sensor/wrench"


@dataclass
class KinematicConfig:
    """Kinematic fixture generator (:mod:`toothpbd.world.kinematic`).

    A known-truth stand-in for recordings: the handle rocks about a fixed
    rotation centre between two goals and the wrench is a linear spring
    reaction. Used for the built-in dataset until the physical rig replaces it,
    and by the tests.
    """

    n_demos: int = 3
    duration_s: float = 40.0
    jaw: str = "pig"
    tooth: str = "molar"
    pose_rate_hz: float = 100.0
    wrench_rate_hz: float = 200.0
    clock_offset_s: float = 0.35
    timestamp_jitter_s: float = 0.0005
    lingual_goal_rad: float = 0.35
    buccal_goal_rad: float = -0.30
    primitive_duration_s: float = 4.0
    handle_radius_m: float = 0.09
    stiffness_Nm_per_rad: float = 15.0
    fz_oscillation_N: float = 10.0
    fz_trend_N: float = -20.0
    force_noise_N: float = 0.3
    torque_noise_Nm: float = 0.02
    sensor_force_range_N: float = 660.0
    sensor_torque_range_Nm: float = 60.0


@dataclass
class SideConfig:
    """Elastic-plastic reaction of one side of an intact tooth (Fig 5-2, 5-3).

    The fibre torque on an excursion x ≥ 0 is ``τ_u tanh(k x / τ_u)`` up to the
    ultimate-strength angle ``x_u = ultimate_ratio τ_u / k``, then drops with
    slope ``drop_slope_fraction k`` to ``residual_fraction τ_u``.
    """

    stiffness_Nm_per_rad: float = 15.0
    ultimate_torque_Nm: float = 3.0
    ultimate_ratio: float = 2.0
    yield_fraction: float = 0.7
    drop_slope_fraction: float = 1.5
    residual_fraction: float = 0.3


@dataclass
class SensorConfig:
    """The measurement setup: force/torque sensor and robot recording."""

    pose_rate_hz_min: float = 80.0
    pose_rate_hz_max: float = 100.0
    wrench_rate_hz_min: float = 100.0
    wrench_rate_hz_max: float = 500.0
    timestamp_jitter_fraction: float = 0.05
    clock_offset_max_s: float = 0.5
    force_noise_N: float = 0.4
    torque_noise_Nm: float = 0.03
    force_bias_N: float = 0.5
    torque_bias_Nm: float = 0.05
    force_range_N: float = 660.0
    torque_range_Nm: float = 60.0


@dataclass
class RigConfig:
    """The ground-truth jaw, tooth and sensor (``docs/rig.md``).

    Every causal mechanism has a knob; setting it to 0 switches it off.
    """

    tooth_variation: float = 0.12
    plastic_variation: float = 0.06
    tooth_strength: dict[str, float] = field(default_factory=lambda: {
        "molar": 1.0, "premolar": 0.85, "canine": 0.95, "incisor": 0.7})
    pig_lingual: SideConfig = field(default_factory=lambda: SideConfig(16.0, 3.2))
    pig_buccal: SideConfig = field(default_factory=lambda: SideConfig(14.0, 3.4))
    plastic: SideConfig = field(default_factory=lambda: SideConfig(11.0, 4.5, 2.6))
    damage_rate: float = 1.1
    plastic_damage_rate: float = 0.4
    ultimate_torque_damage_exponent: float = 0.6
    loose_slope_fraction: float = 0.35
    gap_per_damage_rad: float = 0.04
    plastic_gap_per_damage_rad: float = 0.1
    fz_damage_effect: float = 0.9
    fz_reference_N: float = 20.0
    bone_stiffness_Nm_per_rad: float = 50.0
    plastic_bone_stiffness_Nm_per_rad: float = 0.0
    bone_angle_rad: float = 0.1
    bone_recede_rate: float = 0.6
    bone_soften_rate: float = 3.0
    bone_fracture_torque_Nm: float = 9.0
    glue_torque_Nm: float = 1.5
    glue_break_angle_rad: float = 0.12
    complications: bool = True
    gum_angle_lingual_rad: float = 0.95
    gum_angle_buccal_rad: float = 0.85
    gum_angle_sd_rad: float = 0.06
    root_fracture_torque_Nm: float = 8.5
    root_fracture_margin_rad: float = 0.2
    extraction_pull_N: float = 8.0
    extraction_hold_s: float = 1.0
    rocking_fz_N_per_Nm: float = 1.5
    fz_fy_coupling: float = 0.1
    crack_rate_per_s: float = 0.08
    crack_torque_drop_Nm: float = 0.35
    crack_damage: float = 0.01
    root_depth_m: float = 0.015
    force_height_m: float = 0.08
    sensor: SensorConfig = field(default_factory=SensorConfig)
    max_damage: float = 0.95
    crack_heal_rate_per_s: float = 0.5
    glue_ramp_fraction: float = 0.3
    ultimate_drop_fraction: float = 0.01
    root_depth_variation: float = 0.1
    force_height_variation: float = 0.05


@dataclass
class DemonstratorConfig:
    """The human demonstrator (``docs/rig.md``, "Demonstrator")."""

    approach_s: float = 3.0
    retreat_s: float = 3.0
    approach_distance_m: float = 0.06
    peak_speed_rad_per_s: float = 0.3
    speed_variation: float = 0.15
    acceleration_rad_per_s2: float = 1.0
    lingual_goal_start_rad: float = 0.16
    lingual_goal_growth_rad: float = 0.1
    buccal_goal_rad: float = -0.25
    plastic_lingual_goal_rad: float = 0.9
    plastic_buccal_goal_rad: float = -0.7
    goal_noise_rad: float = 0.015
    comfort_torque_Nm: float = 4.5
    plateau_fraction: float = 0.35
    slow_factor: float = 0.35
    drop_fraction: float = 0.04
    dwell_s: float = 0.6
    dwell_variation: float = 0.5
    fz_styles: list[str] = field(default_factory=lambda: ["peaks", "sinusoid"])
    fz_oscillation_N_min: float = 5.0
    fz_oscillation_N_max: float = 20.0
    fz_press_N_min: float = -40.0
    fz_press_N_max: float = -20.0
    fz_pull_N_min: float = 10.0
    fz_pull_N_max: float = 30.0
    fz_press_ramp_s: float = 10.0
    loose_feel_fraction: float = 0.55
    sideways_leak_min: float = 0.5
    sideways_leak_max: float = 0.8
    tremor_position_m: float = 0.0003
    tremor_angle_rad: float = 0.003
    tremor_hz: float = 9.0
    primitive_shift_m: float = 0.0015
    handle_radius_m: float = 0.08
    handle_tilt_rad_min: float = 0.6
    handle_tilt_rad_max: float = 1.0
    lift_m: float = 0.04
    max_duration_s: float = 300.0
    internal_dt_s: float = 0.005
    hand_lag_s: float = 0.12
    slope_probe_rad: float = 0.02
    plateau_min_torque_fraction: float = 0.25
    goal_tolerance_rad: float = 0.001
    expected_speed_fraction: float = 0.6
    dwell_log_sd_fraction: float = 0.5
    loose_feel_primitives: int = 2
    fz_phase_min_pi: float = 0.3
    fz_phase_max_pi: float = 0.7
    fz_wave_fade: float = 0.7
    hand_noise_tau_s: float = 0.5
    fz_noise_N_per_sqrt_s: float = 1.5
    fy_noise_N_per_sqrt_s: float = 0.8


@dataclass
class DemoGroupConfig:
    """``count`` demonstrations on ``jaw`` jaws of tooth type ``tooth`` (rig generator)."""

    jaw: str = "pig"
    tooth: str = "molar"
    count: int = 1


@dataclass
class DatasetConfig:
    """The dataset a run works on: ``data/raw/<name>/``.

    ``generator`` is the name of the generator that the ``demonstrate`` stage
    runs to produce the dataset (``rig``: the physical rig driven by the human
    demonstrator, :mod:`toothpbd.world.demonstrator`; ``kinematic``: the known-truth
    fixture of :mod:`toothpbd.world.kinematic`), or ``null`` for recorded data.
    ``groups`` lists the demonstrations the rig generator records; the first
    ``leak_free`` of them are by a demonstrator who does not press sideways
    (Fig 3-4: one demonstration of the thesis's set has no F_y trend).
    """

    name: str = "synthetic"
    generator: str | None = None
    groups: list[DemoGroupConfig] = field(default_factory=list)
    leak_free: int = 1
    kinematic: KinematicConfig = field(default_factory=KinematicConfig)


@dataclass
class ValidationConfig:
    """Thresholds of the recording checks (``docs/recording-format.md``)."""

    max_gap_factor: float = 5.0
    min_duration_s: float = 5.0
    min_rows: int = 50
    min_overlap_s: float = 5.0
    max_angle_rad: float = 2 * math.pi
    max_position_m: float = 2.0
    saturation_fraction: float = 0.995
    saturation_run: int = 5
    rate_tolerance: float = 0.5
    rigid_tolerance: float = 1e-6
    min_tooth_spacing_m: float = 0.002


@dataclass
class RepairConfig:
    """Repairs applied before validation; each is off unless asked for."""

    drop_duplicate_rows: bool = False
    fill_gaps_max_samples: int = 0


@dataclass
class AlignConfig:
    """Stream alignment: the wrench is interpolated onto the pose time stamps.

    A pose sample is kept only if the two wrench samples around it are at most
    ``max_interval_s`` apart (``null``: ``ValidationConfig.max_gap_factor``
    wrench periods), so nothing is interpolated across a gap.
    """

    max_interval_s: float | None = None


@dataclass
class TransformConfig:
    """The analysis of Ch 4 (``docs/transform.md``)."""

    resample_hz: float = 50.0
    filter_tau_s: float = 0.2
    filter_mode: str = "zero_phase"
    derivative: str = "forward"
    small_variance_fraction: float = 0.2
    correlation_threshold: float = 0.95
    representative_priority: list[str] = field(default_factory=lambda: [
        "orientation", "position", "torque", "force"])
    trim_window_s: float = 1.5
    trim_iterations: int = 2
    max_trim_fraction: float = 0.5
    exclude_bad_demos: bool = False
    min_speed_rad_per_s: float = 0.03
    min_primitive_amplitude_rad: float = 0.05
    min_primitives: int = 2
    changepoint_splits_per_primitive: int = 4
    changepoint_min_distance_s: float = 0.5
    crack_threshold: float = 8.0
    crack_min_separation_s: float = 1.0
    convergence_cv: float = 0.15
    monotonic_threshold: float = 0.6
    independence_threshold: float = 0.3
    boundary_tolerance_s: float = 0.5
    changepoint_tolerance_s: float = 1.0
    crack_tolerance_s: float = 0.3
    trim_partner_r: float = 0.5
    rest_fraction: float = 0.05
    rest_min_samples: int = 5
    min_rocking_amplitudes: float = 2.0
    circle_refits: int = 3
    circle_outlier_mads: float = 3.0
    circle_min_tolerance_m: float = 0.002
    circle_min_samples: int = 10
    slope_from_goal_fraction: float = 0.2
    slope_to_goal_fraction: float = 0.8
    profile_points: int = 50


@dataclass
class LearnConfig:
    """The learning of Ch 5–6 (``docs/learn.md``)."""

    policy_components: int = 4
    reaction_components: int = 4
    points_per_primitive: int = 50
    reg_covar: float = 1e-4
    n_init: int = 3
    covariance: str = "total"
    detector_window: int = 12
    detector_threshold: float = 0.0
    detector_train_fraction: float = 0.5
    detector_context: int = 25


@dataclass
class SimulateConfig:
    """The closed-loop simulation of Ch 7-1 (``docs/simulate.md``)."""

    n_trials: int = 200
    duration_s: float = 300.0
    dt_s: float = 0.01
    decision_hz: float = 10.0
    mass: float = 1.0
    stiffness_Nm_per_rad: float = 200.0
    damping_ratio: float = 0.7
    k_ph: float = 4.0
    k_vh: float = 0.0
    k_i: float = 50.0
    env_stiffness_max_Nm_per_rad: float = 20.0
    primitive_duration_s: float = 3.0
    dwell_s: float = 1.0
    goal_tolerance_rad: float = 0.02
    max_angle_rad: float = 1.0
    max_velocity_rad_s: float = 0.6
    max_fz_N: float = 60.0
    pig_lingual_goal_start_rad: float = 0.15
    pig_lingual_goal_growth_rad: float = 0.03
    pig_buccal_goal_rad: float = -0.25
    plastic_lingual_goal_rad: float = 0.9
    plastic_buccal_goal_rad: float = -0.7
    plastic_half_goal_primitives: int = 2
    plastic_onset: float = 0.7
    pig_bone_pushes: int | None = None
    pig_bone_stiffness_factor: float = 1.0
    fz_oscillation_N: float = 20.0
    fz_trend_min_N: float = -30.0
    fz_pull_max_N: float = 20.0
    slope_perturbation: float = 0.1
    use_detector: bool = True
    max_abs_theta_rad: float = 3.0
    max_abs_omega_rad_s: float = 20.0


@dataclass
class RobotConfig:
    """The simulated robot of the FCE (Sec 7-2, App D; ``docs/robot.md``)."""

    stiffness_Nm_per_rad: float = 300.0
    damping_ratio: float = 1.0
    inertia: float = 1.0
    dt_s: float = 0.01
    command_hz: float = 10.0
    fz_lag_s: float = 0.05
    fz_glitch_s: float = 0.03
    max_angle_rad: float = 1.2
    max_velocity_rad_s: float = 0.6
    max_fz_N: float = 40.0
    approach_s: float = 3.0
    retreat_s: float = 3.0
    pose_noise_m: float = 0.0001
    pose_noise_rad: float = 0.001
    lift_m: float = 0.01


@dataclass
class FcePolicyConfig:
    """The working policy of the FCE (Sec 7-3): what a hypothesis arm overrides."""

    jaw: str = "plastic"
    tooth: str = "molar"
    shape: str = "pig_buccal"
    lingual_goal_rad: float = 0.7
    buccal_goal_rad: float = 0.9
    half_goal_primitives: int = 2
    primitive_duration_s: float = 4.0
    dwell_s: float = 1.0
    max_primitives: int = 16
    fz_mode: str = "periodic"
    fz_trend_min_N: float = -30.0
    fz_trend_max_N: float = 25.0
    fz_oscillation_N: float = 10.0
    fz_constant_N: float = -25.0
    pull_slope_fraction: float = 0.5


@dataclass
class ArmConfig:
    """One arm of a hypothesis: a name and overrides of ``fce.policy`` keys."""

    name: str = "working"
    policy: dict[str, Any] = field(default_factory=dict)


@dataclass
class CriterionConfig:
    """The per-trial outcome a hypothesis counts: a measure, and for a number a threshold."""

    measure: str = "loosened"
    op: str | None = None
    threshold: float | None = None


@dataclass
class ThesisResultConfig:
    """What the thesis found for this hypothesis (Sec 8-2), reported beside ours.

    ``counts``: per arm, [trials meeting the criterion, trials] as the thesis
    reports them (empty when it reports no counts); the same test is then run
    on them, unpaired (the thesis reports no pairs).
    """

    result: str = ""
    verdict: str = ""
    counts: list[list[int]] = field(default_factory=list)


@dataclass
class HypothesisConfig:
    """One hypothesis of the FCE (``conf/hypothesis/<name>.yaml``, ``docs/fce.md``).

    One arm: the rate of trials meeting the criterion is predicted ``above`` or
    ``below`` ``p0``. Two arms: the rate of the second (treatment) arm is
    predicted ``above`` or ``below`` that of the first (control) arm.
    """

    name: str = "h1_working_policy"
    statement: str = ""
    section: str = ""
    factor: str = ""
    arms: list[ArmConfig] = field(default_factory=lambda: [ArmConfig()])
    criterion: CriterionConfig = field(default_factory=CriterionConfig)
    prediction: str = "above"
    p0: float = 0.5
    min_effect: float = 0.25
    trials: int = 20
    paired: bool = True
    test: str = "auto"
    alpha: float | None = None
    depends_on: list[str] = field(default_factory=list)
    thesis: ThesisResultConfig = field(default_factory=ThesisResultConfig)


@dataclass
class FceConfig:
    """Factor-Controlled Experiments (Ch 3, 7-3, 8-2; ``docs/fce.md``)."""

    alpha: float = 0.05
    loose_slope_ratio: float = 0.6
    n_jobs: int = 2
    keep_samples: int = 3
    out_dir: str | None = None
    recordings: str | None = None
    policy: FcePolicyConfig = field(default_factory=FcePolicyConfig)


@dataclass
class ReportConfig:
    """The ``report`` stage: which hypotheses (empty: ``params.yaml: hypotheses``), from
    which results (``fce``: the simulated runs; ``fce_lab``: a lab's own), where."""

    hypotheses: list[str] = field(default_factory=list)
    results: str = "fce"
    out_dir: str = "reports"


@dataclass
class Config:
    """Root configuration (``conf/config.yaml``)."""

    seed: int = 0
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    rig: RigConfig = field(default_factory=RigConfig)
    demonstrator: DemonstratorConfig = field(default_factory=DemonstratorConfig)
    paths: PathsConfig = field(default_factory=PathsConfig)
    topics: TopicsConfig = field(default_factory=TopicsConfig)
    validation: ValidationConfig = field(default_factory=ValidationConfig)
    repair: RepairConfig = field(default_factory=RepairConfig)
    align: AlignConfig = field(default_factory=AlignConfig)
    transform: TransformConfig = field(default_factory=TransformConfig)
    learn: LearnConfig = field(default_factory=LearnConfig)
    simulate: SimulateConfig = field(default_factory=SimulateConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    fce: FceConfig = field(default_factory=FceConfig)
    hypothesis: HypothesisConfig = field(default_factory=HypothesisConfig)
    report: ReportConfig = field(default_factory=ReportConfig)


def register_configs(raw_root: str | Path = "data/raw", conf_dir: str | Path | None = None) -> None:
    """Register the schema, and every dataset directory that has no YAML of its own.

    A lab's recordings under ``data/raw/<name>/`` are then selectable as
    ``dataset=<name>`` without writing a config file. ``raw_root`` is relative
    to the working directory (the repository root under ``dvc repro``);
    ``conf_dir`` defaults to the repository's ``conf/``.
    """
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    raw = Path(raw_root)
    conf = Path(conf_dir) if conf_dir is not None else CONF_DIR
    known = {p.stem for p in (conf / "dataset").glob("*.yaml")}
    if raw.is_dir():
        for d in sorted(raw.iterdir()):
            if d.is_dir() and not d.name.startswith(".") and d.name not in known:
                cs.store(group="dataset", name=d.name, node=DatasetConfig(name=d.name))


def _require(cond: bool, key: str, value: object, reason: str) -> None:
    if not cond:
        raise ConfigError(key, value, reason)


def check_config(cfg: Config) -> None:
    """Reject values that type-check but cannot be used, naming the key."""
    v = cfg.validation
    for key in ("max_gap_factor", "min_duration_s", "min_overlap_s", "max_angle_rad",
                "max_position_m", "rigid_tolerance", "min_tooth_spacing_m", "rate_tolerance"):
        value = getattr(v, key)
        _require(value > 0, f"validation.{key}", value, "must be > 0")
    _require(v.min_rows >= 2, "validation.min_rows", v.min_rows, "must be >= 2")
    _require(0 < v.saturation_fraction <= 1, "validation.saturation_fraction",
             v.saturation_fraction, "must be in (0, 1]")
    _require(v.saturation_run >= 2, "validation.saturation_run", v.saturation_run, "must be >= 2")
    _require(cfg.repair.fill_gaps_max_samples >= 0, "repair.fill_gaps_max_samples",
             cfg.repair.fill_gaps_max_samples, "must be >= 0")
    if cfg.align.max_interval_s is not None:
        _require(cfg.align.max_interval_s > 0, "align.max_interval_s",
                 cfg.align.max_interval_s, "must be > 0 or null")
    s = cfg.dataset.kinematic
    for key in ("duration_s", "pose_rate_hz", "wrench_rate_hz", "primitive_duration_s",
                "handle_radius_m", "stiffness_Nm_per_rad", "sensor_force_range_N",
                "sensor_torque_range_Nm"):
        value = getattr(s, key)
        _require(value > 0, f"dataset.kinematic.{key}", value, "must be > 0")
    for key in ("timestamp_jitter_s", "force_noise_N", "torque_noise_Nm"):
        value = getattr(s, key)
        _require(value >= 0, f"dataset.kinematic.{key}", value, "must be >= 0")
    _require(s.n_demos >= 1, "dataset.kinematic.n_demos", s.n_demos, "must be >= 1")
    _require(s.jaw in ("pig", "plastic"), "dataset.kinematic.jaw", s.jaw,
             "must be 'pig' or 'plastic'")
    _require(s.timestamp_jitter_s < 0.25 / max(s.pose_rate_hz, s.wrench_rate_hz),
             "dataset.kinematic.timestamp_jitter_s", s.timestamp_jitter_s,
             "must be below a quarter of the shortest sample period")
    for i, group in enumerate(cfg.dataset.groups):
        _require(group.jaw in ("pig", "plastic"), f"dataset.groups[{i}].jaw", group.jaw,
                 "must be 'pig' or 'plastic'")
        _require(group.tooth in cfg.rig.tooth_strength, f"dataset.groups[{i}].tooth",
                 group.tooth, f"must be one of {sorted(cfg.rig.tooth_strength)}")
        _require(group.count >= 1, f"dataset.groups[{i}].count", group.count, "must be >= 1")
    _require(cfg.dataset.leak_free >= 0, "dataset.leak_free", cfg.dataset.leak_free,
             "must be >= 0")
    check_rig(cfg.rig, cfg.demonstrator)
    check_transform(cfg.transform)
    check_learn(cfg.learn)
    check_simulate(cfg.simulate)


def closed_loop_eigenvalues(s: SimulateConfig, env_stiffness: float) -> np.ndarray:
    """Eigenvalues of the discrete closed loop (impedance + outer integral controller,
    a linear tooth of ``env_stiffness``, symplectic Euler at ``dt_s``).

    State [θ, ω, I] with I the integral of the tracking error; reference 0.
    The outer controller sets the virtual position θ_v = K_ph e + K_vh ė + K_I I
    (Eq (7-2)); the impedance applies K_p (θ_v − θ) − K_v ω (Eq (7-1), unit mass).
    """
    dt, m = s.dt_s, s.mass
    kp = s.stiffness_Nm_per_rad
    kv = 2.0 * s.damping_ratio * math.sqrt(kp * m)
    # e = −θ, ė = −ω
    # a = (kp (θ_v − θ) − kv ω − k_env θ) / m, θ_v = −K_ph θ − K_vh ω + K_I I
    a_th = (-kp * s.k_ph - kp - env_stiffness) / m
    a_om = (-kp * s.k_vh - kv) / m
    a_i = kp * s.k_i / m
    # symplectic Euler: ω' = ω + a dt; θ' = θ + ω' dt; I' = I + (−θ) dt
    A = np.array([
        [1.0 + a_th * dt * dt, dt + a_om * dt * dt, a_i * dt * dt],
        [a_th * dt, 1.0 + a_om * dt, a_i * dt],
        [-dt, 0.0, 1.0],
    ])
    return np.linalg.eigvals(A)


def check_simulate(s: SimulateConfig) -> None:
    """Reject simulation settings that cannot be used, naming the keys."""
    for key in ("duration_s", "dt_s", "decision_hz", "mass", "stiffness_Nm_per_rad",
                "damping_ratio", "primitive_duration_s", "goal_tolerance_rad", "max_angle_rad",
                "max_velocity_rad_s", "max_fz_N", "max_abs_theta_rad", "max_abs_omega_rad_s",
                "env_stiffness_max_Nm_per_rad"):
        value = getattr(s, key)
        _require(value > 0, f"simulate.{key}", value, "must be > 0")
    _require(s.pig_bone_pushes is None or s.pig_bone_pushes >= 0, "simulate.pig_bone_pushes",
             s.pig_bone_pushes,
             "must be >= 0 (0: no bone phase) or null (as learned)")
    _require(s.pig_bone_stiffness_factor > 0, "simulate.pig_bone_stiffness_factor",
             s.pig_bone_stiffness_factor, "must be > 0")
    for key in ("k_ph", "k_vh", "k_i", "dwell_s", "slope_perturbation"):
        value = getattr(s, key)
        _require(value >= 0, f"simulate.{key}", value, "must be >= 0")
    _require(s.n_trials >= 1, "simulate.n_trials", s.n_trials, "must be >= 1")
    steps = 1.0 / (s.decision_hz * s.dt_s)
    _require(abs(steps - round(steps)) < 1e-9 and steps >= 1, "simulate.decision_hz",
             s.decision_hz, f"must divide the step rate 1/dt_s = {1 / s.dt_s:g} Hz")
    for key in ("pig_lingual_goal_start_rad", "plastic_lingual_goal_rad"):
        value = getattr(s, key)
        _require(0 < value <= s.max_angle_rad, f"simulate.{key}", value,
                 f"must be in (0, simulate.max_angle_rad={s.max_angle_rad}]")
    for key in ("pig_buccal_goal_rad", "plastic_buccal_goal_rad"):
        value = getattr(s, key)
        _require(-s.max_angle_rad <= value < 0, f"simulate.{key}", value,
                 "must be in [-simulate.max_angle_rad, 0)")
    _require(abs(s.fz_trend_min_N) + s.fz_oscillation_N <= s.max_fz_N
             and s.fz_pull_max_N + s.fz_oscillation_N <= s.max_fz_N,
             "simulate.fz_oscillation_N", s.fz_oscillation_N,
             f"with the trend it would exceed simulate.max_fz_N={s.max_fz_N}")
    radius = float(np.max(np.abs(closed_loop_eigenvalues(s, s.env_stiffness_max_Nm_per_rad))))
    _require(radius < 1.0, "simulate.dt_s", s.dt_s,
             f"the discrete closed loop with simulate.stiffness_Nm_per_rad="
             f"{s.stiffness_Nm_per_rad}, damping_ratio={s.damping_ratio}, k_ph={s.k_ph}, "
             f"k_vh={s.k_vh}, k_i={s.k_i} and a tooth of "
             f"{s.env_stiffness_max_Nm_per_rad} Nm/rad has spectral radius {radius:.4f} >= 1 "
             "(unstable); reduce dt_s or the gains")


def check_learn(c: LearnConfig) -> None:
    """Reject learning settings that cannot be used, naming the key."""
    for key in ("policy_components", "reaction_components", "n_init"):
        _require(getattr(c, key) >= 1, f"learn.{key}", getattr(c, key), "must be >= 1")
    _require(c.points_per_primitive >= 5, "learn.points_per_primitive", c.points_per_primitive,
             "must be >= 5")
    _require(c.reg_covar > 0, "learn.reg_covar", c.reg_covar, "must be > 0")
    _require(c.covariance in ("total", "weighted"), "learn.covariance", c.covariance,
             "must be 'total' or 'weighted'")
    _require(c.detector_window >= 3, "learn.detector_window", c.detector_window, "must be >= 3")
    _require(c.detector_context >= c.detector_window, "learn.detector_context",
             c.detector_context, f"must be >= learn.detector_window={c.detector_window}")
    _require(0 < c.detector_train_fraction < 1, "learn.detector_train_fraction",
             c.detector_train_fraction, "must be in (0, 1)")


def check_transform(t: TransformConfig) -> None:
    """Reject transform settings that cannot be used, naming the key."""
    for key in ("resample_hz", "filter_tau_s", "trim_window_s", "min_speed_rad_per_s",
                "min_primitive_amplitude_rad", "changepoint_min_distance_s", "crack_threshold",
                "crack_min_separation_s", "convergence_cv", "boundary_tolerance_s",
                "changepoint_tolerance_s", "crack_tolerance_s", "min_rocking_amplitudes",
                "circle_outlier_mads", "circle_min_tolerance_m"):
        value = getattr(t, key)
        _require(value > 0, f"transform.{key}", value, "must be > 0")
    _require(t.filter_mode in ("zero_phase", "causal"), "transform.filter_mode", t.filter_mode,
             "must be 'zero_phase' or 'causal'")
    _require(t.derivative in ("forward", "central"), "transform.derivative", t.derivative,
             "must be 'forward' or 'central'")
    for key in ("small_variance_fraction", "correlation_threshold", "max_trim_fraction",
                "monotonic_threshold", "independence_threshold", "trim_partner_r",
                "rest_fraction"):
        value = getattr(t, key)
        _require(0 < value < 1 or (key == "max_trim_fraction" and value == 1), f"transform.{key}",
                 value, "must be in (0, 1)")
    kinds = {"orientation", "position", "torque", "force"}
    _require(set(t.representative_priority) <= kinds, "transform.representative_priority",
             list(t.representative_priority), f"entries must be among {sorted(kinds)}")
    _require(t.trim_iterations >= 1, "transform.trim_iterations", t.trim_iterations,
             "must be >= 1")
    _require(t.min_primitives >= 2, "transform.min_primitives", t.min_primitives,
             "must be >= 2")
    _require(t.changepoint_splits_per_primitive >= 1, "transform.changepoint_splits_per_primitive",
             t.changepoint_splits_per_primitive, "must be >= 1")
    for key in ("rest_min_samples", "circle_min_samples"):
        _require(getattr(t, key) >= 1, f"transform.{key}", getattr(t, key), "must be >= 1")
    _require(t.circle_refits >= 0, "transform.circle_refits", t.circle_refits, "must be >= 0")
    _require(t.profile_points >= 2, "transform.profile_points", t.profile_points,
             "must be >= 2")
    _require(0 <= t.slope_from_goal_fraction < t.slope_to_goal_fraction,
             "transform.slope_from_goal_fraction", t.slope_from_goal_fraction,
             f"must be in [0, transform.slope_to_goal_fraction={t.slope_to_goal_fraction})")
    _require(t.slope_to_goal_fraction <= 1, "transform.slope_to_goal_fraction",
             t.slope_to_goal_fraction, "must be <= 1")


def _fracture_angle(side: SideConfig, margin: float) -> float:
    """Excursion at which an intact side's root fractures (ultimate angle + margin), rad."""
    return side.ultimate_ratio * side.ultimate_torque_Nm / side.stiffness_Nm_per_rad + margin


def check_rig(rig: RigConfig, demo: DemonstratorConfig) -> None:
    """Reject a rig or demonstrator that cannot be physical, naming the key and value."""
    for name in ("pig_lingual", "pig_buccal", "plastic"):
        side = getattr(rig, name)
        for key in ("stiffness_Nm_per_rad", "ultimate_torque_Nm", "ultimate_ratio"):
            value = getattr(side, key)
            _require(value > 0, f"rig.{name}.{key}", value, "must be > 0")
        _require(0 < side.yield_fraction < 1, f"rig.{name}.yield_fraction",
                 side.yield_fraction, "must be in (0, 1)")
        _require(0 <= side.residual_fraction < 1, f"rig.{name}.residual_fraction",
                 side.residual_fraction, "must be in [0, 1)")
        _require(side.drop_slope_fraction >= 0, f"rig.{name}.drop_slope_fraction",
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
        _require(value >= 0, f"rig.{key}", value, "must be >= 0 (0 switches it off)")
    positive = ("fz_reference_N", "bone_angle_rad", "bone_fracture_torque_Nm",
                "glue_break_angle_rad", "gum_angle_lingual_rad", "gum_angle_buccal_rad",
                "root_fracture_torque_Nm", "root_depth_m", "force_height_m",
                "extraction_pull_N", "glue_ramp_fraction")
    for key in positive:
        value = getattr(rig, key)
        _require(value > 0, f"rig.{key}", value, "must be > 0")
    _require(0 <= rig.fz_damage_effect <= 1, "rig.fz_damage_effect", rig.fz_damage_effect,
             "must be in [0, 1]")
    _require(0 < rig.loose_slope_fraction < 1, "rig.loose_slope_fraction",
             rig.loose_slope_fraction, "must be in (0, 1)")
    _require(0 < rig.max_damage < 1, "rig.max_damage", rig.max_damage, "must be in (0, 1)")
    _require(0 <= rig.ultimate_drop_fraction < 1, "rig.ultimate_drop_fraction",
             rig.ultimate_drop_fraction, "must be in [0, 1)")
    for strength_type, value in rig.tooth_strength.items():
        _require(value > 0, f"rig.tooth_strength.{strength_type}", value, "must be > 0")
    s = rig.sensor
    for key in ("pose_rate_hz_min", "pose_rate_hz_max", "wrench_rate_hz_min",
                "wrench_rate_hz_max", "force_range_N", "torque_range_Nm"):
        value = getattr(s, key)
        _require(value > 0, f"rig.sensor.{key}", value, "must be > 0")
    for key in ("timestamp_jitter_fraction", "clock_offset_max_s", "force_noise_N",
                "torque_noise_Nm", "force_bias_N", "torque_bias_Nm"):
        value = getattr(s, key)
        _require(value >= 0, f"rig.sensor.{key}", value, "must be >= 0")
    _require(s.timestamp_jitter_fraction < 0.5, "rig.sensor.timestamp_jitter_fraction",
             s.timestamp_jitter_fraction, "must be < 0.5 (time stamps would reorder)")
    for lo, hi in (("pose_rate_hz_min", "pose_rate_hz_max"),
                   ("wrench_rate_hz_min", "wrench_rate_hz_max")):
        _require(getattr(s, lo) <= getattr(s, hi), f"rig.sensor.{lo}", getattr(s, lo),
                 f"must be <= rig.sensor.{hi}={getattr(s, hi)}")

    d = demo
    positive = ("approach_s", "retreat_s", "peak_speed_rad_per_s", "acceleration_rad_per_s2",
                "comfort_torque_Nm", "slow_factor", "handle_radius_m", "max_duration_s",
                "internal_dt_s", "tremor_hz", "fz_press_ramp_s", "lingual_goal_start_rad",
                "plastic_lingual_goal_rad", "hand_lag_s", "slope_probe_rad",
                "expected_speed_fraction", "hand_noise_tau_s")
    for key in positive:
        value = getattr(d, key)
        _require(value > 0, f"demonstrator.{key}", value, "must be > 0")
    for key in ("approach_distance_m", "speed_variation", "lingual_goal_growth_rad",
                "goal_noise_rad", "dwell_s", "dwell_variation", "tremor_position_m",
                "tremor_angle_rad", "primitive_shift_m", "lift_m", "drop_fraction",
                "sideways_leak_min", "sideways_leak_max", "fz_oscillation_N_min",
                "plateau_min_torque_fraction", "goal_tolerance_rad", "dwell_log_sd_fraction",
                "fz_noise_N_per_sqrt_s", "fy_noise_N_per_sqrt_s"):
        value = getattr(d, key)
        _require(value >= 0, f"demonstrator.{key}", value, "must be >= 0")
    for key in ("buccal_goal_rad", "plastic_buccal_goal_rad"):
        value = getattr(d, key)
        _require(value < 0, f"demonstrator.{key}", value, "buccal goals are negative angles")
    _require(0 < d.plateau_fraction < 1, "demonstrator.plateau_fraction", d.plateau_fraction,
             "must be in (0, 1)")
    _require(0 < d.loose_feel_fraction < 1, "demonstrator.loose_feel_fraction",
             d.loose_feel_fraction, "must be in (0, 1)")
    _require(0 <= d.fz_wave_fade <= 1, "demonstrator.fz_wave_fade", d.fz_wave_fade,
             "must be in [0, 1]")
    _require(d.loose_feel_primitives >= 1, "demonstrator.loose_feel_primitives",
             d.loose_feel_primitives, "must be >= 1")
    _require(d.internal_dt_s <= 0.02, "demonstrator.internal_dt_s", d.internal_dt_s,
             "must be <= 0.02 s to resolve the hand's motion")
    for lo, hi in (("fz_oscillation_N_min", "fz_oscillation_N_max"),
                   ("fz_press_N_min", "fz_press_N_max"), ("fz_pull_N_min", "fz_pull_N_max"),
                   ("sideways_leak_min", "sideways_leak_max"),
                   ("handle_tilt_rad_min", "handle_tilt_rad_max"),
                   ("fz_phase_min_pi", "fz_phase_max_pi")):
        _require(getattr(d, lo) <= getattr(d, hi), f"demonstrator.{lo}", getattr(d, lo),
                 f"must be <= demonstrator.{hi}={getattr(d, hi)}")
    _require(d.fz_press_N_max <= 0, "demonstrator.fz_press_N_max", d.fz_press_N_max,
             "pressing is a negative vertical force")
    _require(d.fz_pull_N_min >= 0, "demonstrator.fz_pull_N_min", d.fz_pull_N_min,
             "pulling is a positive vertical force")
    styles = {"peaks", "sinusoid"}
    _require(bool(d.fz_styles) and set(d.fz_styles) <= styles, "demonstrator.fz_styles",
             list(d.fz_styles), f"must be a non-empty subset of {sorted(styles)}")
    # Goals the rig cannot survive: beyond the fracture angle of an intact tooth.
    goals = {
        "demonstrator.plastic_lingual_goal_rad": (d.plastic_lingual_goal_rad, rig.plastic),
        "demonstrator.plastic_buccal_goal_rad": (-d.plastic_buccal_goal_rad, rig.plastic),
        "demonstrator.buccal_goal_rad": (-d.buccal_goal_rad, rig.pig_buccal),
        "demonstrator.lingual_goal_start_rad": (d.lingual_goal_start_rad, rig.pig_lingual),
    }
    for key, (goal, side) in goals.items():
        limit = _fracture_angle(side, rig.root_fracture_margin_rad)
        _require(goal < limit, key, goal if "buccal" not in key else -goal,
                 f"beyond the rig's fracture angle {limit:.3g} rad of an intact tooth")
