"""The schema of the whole configuration: one root dataclass over every group.

Each group's dataclass lives beside the code it parameterises (``data/params.py``,
``analysis/params.py``, …) and has no default values: ``conf/`` holds every value
(``docs/configuration.md``). Hydra type-checks ``conf/`` and every override against
this schema, so a typo or a value of the wrong type is an error naming the key;
:func:`check_config` then rejects values that type-check but cannot be used.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from toothpbd.analysis.params import TransformConfig, check_transform
from toothpbd.data.params import (
    AlignConfig,
    RepairConfig,
    TopicsConfig,
    ValidationConfig,
    check_data_params,
)
from toothpbd.errors import require, require_finite
from toothpbd.experiments.params import (
    CalibrationConfig,
    FceConfig,
    HypothesisConfig,
    PlanConfig,
    RobustnessConfig,
    check_calibration,
    check_fce,
    check_plan,
    check_robustness,
)
from toothpbd.learning.params import LearnConfig, check_learn
from toothpbd.reporting.params import ReportConfig, ViewerConfig, check_viewer
from toothpbd.simulation.params import SimulateConfig, check_simulate
from toothpbd.world.params import (
    DemoGroupConfig,
    DemonstratorConfig,
    KinematicConfig,
    RigConfig,
    RobotConfig,
    check_rig,
    check_robot,
)


@dataclass
class FilesConfig:
    """File and directory names inside the directories of :class:`PathsConfig`.

    ``dvc.yaml`` reads them (``vars: conf/config.yaml:paths``) and so does the
    code (:mod:`toothpbd.pipeline.paths`): each output is named once.
    ``fce_tables`` names the tables of one hypothesis's results
    (``trials``, ``commands``, ``node``, ``samples``, ``primitives``);
    ``robustness`` the robustness stage's directory in ``processed_dir``.
    """

    samples: str
    primitives: str
    changepoints: str
    simulation: str
    transform_metrics: str
    learn_metrics: str
    simulate_metrics: str
    fce: str
    fce_lab: str
    params: str
    fce_tables: dict[str, str]
    summary: str
    provenance: str
    report_figures: str
    robustness: str


@dataclass
class PathsConfig:
    """Where the stages read and write, relative to the repository root.

    ``calibration`` is the result of ``benchmarks/calibration.py`` (committed), which
    the report cites."""

    raw_root: str
    processed_dir: str
    metrics_dir: str
    plots_dir: str
    models_dir: str
    reports_dir: str
    runs_root: str
    calibration: str
    files: FilesConfig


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
    ``kinematic`` parameterises the kinematic generator (``null`` otherwise).
    """

    name: str
    generator: str | None
    groups: list[DemoGroupConfig]
    leak_free: int
    kinematic: KinematicConfig | None


@dataclass
class ExecutionConfig:
    """How a run executes, not what it computes: DVC does not track these."""

    n_jobs: int
    fce_batch_size: int


@dataclass
class Config:
    """Root configuration (``conf/config.yaml``)."""

    seed: int
    dataset: DatasetConfig
    rig: RigConfig
    demonstrator: DemonstratorConfig
    paths: PathsConfig
    topics: TopicsConfig
    validation: ValidationConfig
    repair: RepairConfig
    align: AlignConfig
    transform: TransformConfig
    learn: LearnConfig
    simulate: SimulateConfig
    robot: RobotConfig
    fce: FceConfig
    hypothesis: HypothesisConfig
    report: ReportConfig
    viewer: ViewerConfig
    plan: PlanConfig
    robustness: RobustnessConfig
    calibration: CalibrationConfig
    execution: ExecutionConfig


def check_dataset(d: DatasetConfig, rig: RigConfig) -> None:
    """Reject a dataset definition that cannot be generated or read, naming the key."""
    if d.kinematic is not None:
        check_kinematic(d.kinematic)
    for i, group in enumerate(d.groups):
        require(group.jaw in ("pig", "plastic"), f"dataset.groups[{i}].jaw", group.jaw,
                "must be 'pig' or 'plastic'")
        require(group.tooth in rig.tooth_strength, f"dataset.groups[{i}].tooth",
                group.tooth, f"must be one of {sorted(rig.tooth_strength)}")
        require(group.count >= 1, f"dataset.groups[{i}].count", group.count, "must be >= 1")
    require(d.leak_free >= 0, "dataset.leak_free", d.leak_free, "must be >= 0")


def check_kinematic(s: KinematicConfig) -> None:
    """Reject kinematic-fixture settings that cannot be generated, naming the key."""
    for key in ("duration_s", "pose_rate_hz", "wrench_rate_hz", "primitive_duration_s",
                "handle_radius_m", "stiffness_Nm_per_rad", "sensor_force_range_N",
                "sensor_torque_range_Nm"):
        value = getattr(s, key)
        require(value > 0, f"dataset.kinematic.{key}", value, "must be > 0")
    for key in ("timestamp_jitter_s", "force_noise_N", "torque_noise_Nm"):
        value = getattr(s, key)
        require(value >= 0, f"dataset.kinematic.{key}", value, "must be >= 0")
    require(s.n_demos >= 1, "dataset.kinematic.n_demos", s.n_demos, "must be >= 1")
    require(s.jaw in ("pig", "plastic"), "dataset.kinematic.jaw", s.jaw,
            "must be 'pig' or 'plastic'")
    require(s.timestamp_jitter_s < 0.25 / max(s.pose_rate_hz, s.wrench_rate_hz),
            "dataset.kinematic.timestamp_jitter_s", s.timestamp_jitter_s,
            "must be below a quarter of the shortest sample period")


def check_paths(p: PathsConfig) -> None:
    """Directories are non-empty paths; file names are plain names (no ``/``)."""
    for key in ("raw_root", "processed_dir", "metrics_dir", "plots_dir", "models_dir",
                "reports_dir", "runs_root", "calibration"):
        value = getattr(p, key)
        require(value.strip() != "" and "\0" not in value, f"paths.{key}", value,
                "must be a non-empty path")
    names = {f"paths.files.{f.name}": getattr(p.files, f.name) for f in fields(p.files)
             if f.name != "fce_tables"}
    names.update({f"paths.files.fce_tables.{k}": v for k, v in p.files.fce_tables.items()})
    for key, value in names.items():
        require(value.strip() not in ("", ".", "..") and "/" not in value and "\0" not in value,
                key, value, "must be a plain file or directory name")


def check_config(cfg: Config, demonstrating: bool = True) -> None:
    """Reject values that type-check but cannot be used, naming the key.

    First every number of every group must be finite (a NaN passes ``<`` and
    ``>`` checks); then each package's own range checks run. ``demonstrating``
    false: the run does not demonstrate on ``cfg.rig`` (an FCE, ``toothpbd``'s
    commands), so the demonstrator's goals are not held against its fracture angle
    (:func:`~toothpbd.world.params.check_rig`).
    """
    require_finite(cfg, "")
    check_paths(cfg.paths)
    for stream in ("pose", "wrench"):
        name = getattr(cfg.topics, stream)
        require(bool(name.strip()), f"topics.{stream}", name,
                "must be a topic name (a rosbag2 stream is read from that topic)")
    check_data_params(cfg.validation, cfg.repair, cfg.align)
    check_dataset(cfg.dataset, cfg.rig)
    check_rig(cfg.rig, cfg.demonstrator, demonstrating)
    check_robot(cfg.robot)
    check_transform(cfg.transform)
    check_learn(cfg.learn)
    check_simulate(cfg.simulate)
    check_fce(cfg.fce)
    check_viewer(cfg.viewer)
    check_plan(cfg.plan)
    check_robustness(cfg.robustness, cfg.rig)
    check_calibration(cfg.calibration)
    require(cfg.execution.n_jobs >= 1, "execution.n_jobs", cfg.execution.n_jobs, "must be >= 1")
    require(cfg.execution.fce_batch_size >= 1, "execution.fce_batch_size",
            cfg.execution.fce_batch_size, "must be >= 1")
