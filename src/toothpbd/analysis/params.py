"""Parameters of the analysis of Ch 4 (``transform:`` in ``conf/config.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass

from toothpbd.errors import require, require_finite


@dataclass
class TransformConfig:
    """The analysis of Ch 4 (``docs/transform.md``)."""

    resample_hz: float
    filter_tau_s: float
    filter_mode: str
    derivative: str
    small_variance_fraction: float
    correlation_threshold: float
    representative_priority: list[str]
    trim_window_s: float
    trim_iterations: int
    max_trim_fraction: float
    exclude_bad_demos: bool
    min_speed_rad_per_s: float
    min_primitive_amplitude_rad: float
    min_primitives: int
    onset_filter_tau_s: float
    onset_noise_sds: float
    changepoint_splits_per_primitive: int
    changepoint_min_distance_s: float
    pelt_min_segment_s: float
    slowdown_speed_ratio: float
    slowdown_min_duration_s: float
    slowdown_noise_window_s: float
    plateau_slope_ratio: float
    plateau_min_span_rad: float
    plateau_min_advance_rad: float
    crack_threshold: float
    crack_min_separation_s: float
    crack_trend_samples: int
    convergence_cv: float
    monotonic_threshold: float
    independence_threshold: float
    boundary_tolerance_s: float
    changepoint_tolerance_s: float
    crack_tolerance_s: float
    trim_partner_r: float
    rest_fraction: float
    rest_min_samples: int
    min_rocking_amplitudes: float
    circle_refits: int
    circle_outlier_mads: float
    circle_min_tolerance_m: float
    circle_min_samples: int
    slope_from_goal_fraction: float
    slope_to_goal_fraction: float
    profile_points: int



#: the highest resampling rate accepted, Hz: twice the fastest stream of the recording
#: format (wrench up to 500 Hz, ``docs/recording-format.md``); above it a grid only costs
#: memory (``1e9`` would allocate hundreds of GiB)
MAX_RESAMPLE_HZ = 1000.0


def check_transform(t: TransformConfig) -> None:
    """Reject transform settings that cannot be used, naming the key."""
    require_finite(t, "transform")
    require(t.resample_hz <= MAX_RESAMPLE_HZ, "transform.resample_hz", t.resample_hz,
            f"must be <= {MAX_RESAMPLE_HZ:g} Hz (twice the fastest stream rate of the format)")
    for key in ("resample_hz", "filter_tau_s", "trim_window_s", "min_speed_rad_per_s",
                "min_primitive_amplitude_rad", "onset_filter_tau_s", "onset_noise_sds",
                "changepoint_min_distance_s", "pelt_min_segment_s", "slowdown_min_duration_s",
                "slowdown_noise_window_s", "plateau_min_span_rad", "plateau_min_advance_rad",
                "crack_threshold", "crack_min_separation_s", "convergence_cv",
                "boundary_tolerance_s", "changepoint_tolerance_s", "crack_tolerance_s",
                "min_rocking_amplitudes", "circle_outlier_mads", "circle_min_tolerance_m"):
        value = getattr(t, key)
        require(value > 0, f"transform.{key}", value, "must be > 0")
    require(t.filter_mode in ("zero_phase", "causal"), "transform.filter_mode", t.filter_mode,
             "must be 'zero_phase' or 'causal'")
    require(t.derivative in ("forward", "central"), "transform.derivative", t.derivative,
             "must be 'forward' or 'central'")
    for key in ("small_variance_fraction", "correlation_threshold", "max_trim_fraction",
                "monotonic_threshold", "independence_threshold", "trim_partner_r",
                "rest_fraction", "slowdown_speed_ratio", "plateau_slope_ratio"):
        value = getattr(t, key)
        require(0 < value < 1 or (key == "max_trim_fraction" and value == 1), f"transform.{key}",
                 value, "must be in (0, 1)")
    kinds = {"orientation", "position", "torque", "force"}
    require(set(t.representative_priority) <= kinds, "transform.representative_priority",
             list(t.representative_priority), f"entries must be among {sorted(kinds)}")
    require(t.trim_iterations >= 1, "transform.trim_iterations", t.trim_iterations,
             "must be >= 1")
    require(t.min_primitives >= 2, "transform.min_primitives", t.min_primitives,
             "must be >= 2")
    require(t.changepoint_splits_per_primitive >= 1, "transform.changepoint_splits_per_primitive",
             t.changepoint_splits_per_primitive, "must be >= 1")
    require(t.crack_trend_samples >= 2, "transform.crack_trend_samples",
            t.crack_trend_samples, "must be >= 2")
    for key in ("rest_min_samples", "circle_min_samples"):
        require(getattr(t, key) >= 1, f"transform.{key}", getattr(t, key), "must be >= 1")
    require(t.circle_refits >= 0, "transform.circle_refits", t.circle_refits, "must be >= 0")
    require(t.profile_points >= 2, "transform.profile_points", t.profile_points,
            "must be >= 2")
    require(0 <= t.slope_from_goal_fraction < t.slope_to_goal_fraction,
            "transform.slope_from_goal_fraction", t.slope_from_goal_fraction,
            f"must be in [0, transform.slope_to_goal_fraction={t.slope_to_goal_fraction})")
    require(t.slope_to_goal_fraction <= 1, "transform.slope_to_goal_fraction",
            t.slope_to_goal_fraction, "must be <= 1")
