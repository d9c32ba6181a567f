"""Parameters of the learning of Ch 5–6 (``learn:`` in ``conf/config.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass

from toothpbd.errors import require


@dataclass
class LearnConfig:
    """The learning of Ch 5–6 (``docs/learn.md``)."""

    policy_components: int
    reaction_components: int
    points_per_primitive: int
    reg_covar: float
    n_init: int
    covariance: str
    detector_window: int
    detector_threshold: float
    detector_train_fraction: float
    detector_context: int
    detector_drop_fraction: float
    detector_min_advance_rad: float
    detector_lead_fraction: float
    detector_lead_samples: int
    detector_plateau_fraction: float
    detector_probe_rad: float
    detector_tolerance_s: float



def check_learn(c: LearnConfig) -> None:
    """Reject learning settings that cannot be used, naming the key."""
    for key in ("policy_components", "reaction_components", "n_init"):
        require(getattr(c, key) >= 1, f"learn.{key}", getattr(c, key), "must be >= 1")
    require(c.points_per_primitive >= 5, "learn.points_per_primitive", c.points_per_primitive,
             "must be >= 5")
    require(c.reg_covar > 0, "learn.reg_covar", c.reg_covar, "must be > 0")
    require(c.covariance in ("total", "weighted"), "learn.covariance", c.covariance,
             "must be 'total' or 'weighted'")
    require(c.detector_window >= 3, "learn.detector_window", c.detector_window, "must be >= 3")
    require(c.detector_context >= c.detector_window, "learn.detector_context",
             c.detector_context, f"must be >= learn.detector_window={c.detector_window}")
    require(0 < c.detector_train_fraction < 1, "learn.detector_train_fraction",
             c.detector_train_fraction, "must be in (0, 1)")
    require(0 < c.detector_drop_fraction < 1, "learn.detector_drop_fraction",
            c.detector_drop_fraction, "must be in (0, 1)")
    require(c.detector_min_advance_rad >= 0, "learn.detector_min_advance_rad",
            c.detector_min_advance_rad, "must be >= 0")
    require(0 <= c.detector_lead_fraction <= 1, "learn.detector_lead_fraction",
            c.detector_lead_fraction, "must be in [0, 1]")
    require(c.detector_lead_samples >= 1, "learn.detector_lead_samples",
            c.detector_lead_samples, "must be >= 1")
    require(0 < c.detector_plateau_fraction <= 1, "learn.detector_plateau_fraction",
            c.detector_plateau_fraction, "must be in (0, 1]")
    require(c.detector_probe_rad > 0, "learn.detector_probe_rad", c.detector_probe_rad,
            "must be > 0")
    require(c.detector_tolerance_s > 0, "learn.detector_tolerance_s", c.detector_tolerance_s,
            "must be > 0")

