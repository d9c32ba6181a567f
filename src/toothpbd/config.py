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

from hydra.core.config_store import ConfigStore

from .errors import ConfigError

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


@dataclass
class PathsConfig:
    """Where the stages read and write, relative to the repository root."""

    raw_root: str = "data/raw"
    processed_dir: str = "data/processed"
    metrics_dir: str = "metrics"
    plots_dir: str = "plots"


@dataclass
class TopicsConfig:
    """rosbag2 topic names; a demo's ``setup.yaml`` ``topics`` entry takes precedence."""

    pose: str = "/forceps/pose"
    wrench: str = "/ft_sensor/wrench"


@dataclass
class SyntheticConfig:
    """Kinematic fixture generator (:mod:`toothpbd.synthetic`).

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
class DatasetConfig:
    """The dataset a run works on: ``data/raw/<name>/``.

    ``generator`` is the name of the generator that the ``demonstrate`` stage
    runs to produce the dataset, or ``null`` for recorded data.
    """

    name: str = "synthetic"
    generator: str | None = None
    synthetic: SyntheticConfig = field(default_factory=SyntheticConfig)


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
class Config:
    """Root configuration (``conf/config.yaml``)."""

    seed: int = 0
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    paths: PathsConfig = field(default_factory=PathsConfig)
    topics: TopicsConfig = field(default_factory=TopicsConfig)
    validation: ValidationConfig = field(default_factory=ValidationConfig)
    repair: RepairConfig = field(default_factory=RepairConfig)
    align: AlignConfig = field(default_factory=AlignConfig)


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
    s = cfg.dataset.synthetic
    for key in ("duration_s", "pose_rate_hz", "wrench_rate_hz", "primitive_duration_s",
                "handle_radius_m", "stiffness_Nm_per_rad", "sensor_force_range_N",
                "sensor_torque_range_Nm"):
        value = getattr(s, key)
        _require(value > 0, f"dataset.synthetic.{key}", value, "must be > 0")
    for key in ("timestamp_jitter_s", "force_noise_N", "torque_noise_Nm"):
        value = getattr(s, key)
        _require(value >= 0, f"dataset.synthetic.{key}", value, "must be >= 0")
    _require(s.n_demos >= 1, "dataset.synthetic.n_demos", s.n_demos, "must be >= 1")
    _require(s.jaw in ("pig", "plastic"), "dataset.synthetic.jaw", s.jaw,
             "must be 'pig' or 'plastic'")
    _require(s.timestamp_jitter_s < 0.25 / max(s.pose_rate_hz, s.wrench_rate_hz),
             "dataset.synthetic.timestamp_jitter_s", s.timestamp_jitter_s,
             "must be below a quarter of the shortest sample period")
