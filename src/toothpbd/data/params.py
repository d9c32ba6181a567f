"""Parameters of the data layer: rosbag2 topics, recording checks, repairs, alignment.

Small dataclasses the readers, checks and alignment take as arguments; the
values live in ``conf/config.yaml`` (``topics``, ``validation``, ``repair``,
``align``), and :mod:`toothpbd.config` composes them.
"""

from __future__ import annotations

from dataclasses import dataclass

from toothpbd.errors import require, require_finite


@dataclass
class TopicsConfig:
    """rosbag2 topic names; a demo's ``setup.yaml`` ``topics`` entry takes precedence."""

    pose: str
    wrench: str


@dataclass
class ValidationConfig:
    """Thresholds of the recording checks (``docs/recording-format.md``).

    ``strict`` turns every warning (a file that is not read, a plausibility
    check that fails) into an error; the fields after it parameterise the
    plausibility checks of :mod:`toothpbd.data.plausibility`.
    """

    max_gap_factor: float
    min_duration_s: float
    min_rows: int
    min_overlap_s: float
    min_overlap_fraction: float
    max_angle_rad: float
    max_position_m: float
    saturation_fraction: float
    saturation_run: int
    rate_tolerance: float
    rigid_tolerance: float
    min_tooth_spacing_m: float
    strict: bool
    min_peak_force_N: float
    contact_fraction: float
    max_pivot_distance_m: float
    euler_fit_ratio: float
    max_clock_lag_s: float
    clock_lag_search_s: float
    lag_resolution_s: float
    min_lag_correlation: float
    first_side: str | None
    first_side_amplitude_rad: float
    max_window_fraction: float


@dataclass
class RepairConfig:
    """Repairs applied before validation; each is off unless asked for."""

    drop_duplicate_rows: bool
    fill_gaps_max_samples: int
    #: a time step longer than this many of the stream's median steps is a hole of
    #: missing rows (``fill_short_gaps``)
    fill_gaps_min_periods: float


@dataclass
class AlignConfig:
    """Stream alignment: the wrench is interpolated onto the pose time stamps.

    A pose sample is kept only if the two wrench samples around it are at most
    ``max_interval_s`` apart (``null``: ``ValidationConfig.max_gap_factor``
    wrench periods), so nothing is interpolated across a gap.
    """

    max_interval_s: float | None


def check_data_params(v: ValidationConfig, r: RepairConfig, a: AlignConfig) -> None:
    """Reject recording-check, repair and alignment settings that cannot be used."""
    require_finite(v, "validation")
    require_finite(a, "align")
    for key in ("max_gap_factor", "min_duration_s", "min_overlap_s", "max_angle_rad",
                "max_position_m", "rigid_tolerance", "min_tooth_spacing_m", "rate_tolerance",
                "min_peak_force_N", "max_pivot_distance_m", "max_clock_lag_s",
                "lag_resolution_s", "first_side_amplitude_rad"):
        value = getattr(v, key)
        require(value > 0, f"validation.{key}", value, "must be > 0")
    for key in ("contact_fraction", "min_lag_correlation", "max_window_fraction",
                "min_overlap_fraction"):
        value = getattr(v, key)
        require(0 < value < 1, f"validation.{key}", value, "must be in (0, 1)")
    require(v.clock_lag_search_s > v.max_clock_lag_s, "validation.clock_lag_search_s",
            v.clock_lag_search_s, f"must exceed validation.max_clock_lag_s={v.max_clock_lag_s}")
    require(v.clock_lag_search_s <= 1000 * v.lag_resolution_s, "validation.clock_lag_search_s",
            v.clock_lag_search_s, "must be at most 1000 validation.lag_resolution_s steps "
            f"({1000 * v.lag_resolution_s:g} s)")
    require(v.euler_fit_ratio > 1, "validation.euler_fit_ratio", v.euler_fit_ratio,
            "must be > 1")
    require(v.first_side in (None, "lingual", "buccal"), "validation.first_side", v.first_side,
            "must be 'lingual', 'buccal' or null")
    require(v.min_rows >= 2, "validation.min_rows", v.min_rows, "must be >= 2")
    require(v.max_gap_factor > 1, "validation.max_gap_factor", v.max_gap_factor,
            "must be > 1: a time step above this many nominal periods is a gap, and every "
            "step of a stream is about one period")
    require(0 < v.saturation_fraction <= 1, "validation.saturation_fraction",
            v.saturation_fraction, "must be in (0, 1]")
    require(v.saturation_run >= 2, "validation.saturation_run", v.saturation_run, "must be >= 2")
    require(r.fill_gaps_max_samples >= 0, "repair.fill_gaps_max_samples",
            r.fill_gaps_max_samples, "must be >= 0")
    require(1.5 <= r.fill_gaps_min_periods < 2, "repair.fill_gaps_min_periods",
            r.fill_gaps_min_periods, "must be in [1.5, 2): a step of two periods is one "
            "missing row, one of 1.5 or less is a jittered sample")
    if a.max_interval_s is not None:
        require(a.max_interval_s > 0, "align.max_interval_s",
                 a.max_interval_s, "must be > 0 or null")
