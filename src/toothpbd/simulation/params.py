"""Parameters of the closed-loop simulation of Ch 7-1 (``simulate:`` in ``conf/config.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toothpbd.errors import require
from toothpbd.simulation.stability import closed_loop_eigenvalues


@dataclass
class SimulateConfig:
    """The closed-loop simulation of Ch 7-1 (``docs/simulate.md``)."""

    n_trials: int
    duration_s: float
    dt_s: float
    decision_hz: float
    mass: float
    stiffness_Nm_per_rad: float
    damping_ratio: float
    k_ph: float
    k_vh: float
    k_i: float
    env_stiffness_max_Nm_per_rad: float
    primitive_duration_s: float
    dwell_s: float
    goal_tolerance_rad: float
    max_angle_rad: float
    max_velocity_rad_s: float
    max_fz_N: float
    pig_lingual_goal_start_rad: float
    pig_lingual_goal_growth_rad: float
    pig_buccal_goal_rad: float
    plastic_lingual_goal_rad: float
    plastic_buccal_goal_rad: float
    plastic_half_goal_primitives: int
    plastic_onset: float
    pig_bone_pushes: int | None
    pig_bone_stiffness_factor: float
    fz_oscillation_N: float
    fz_trend_min_N: float
    fz_pull_max_N: float
    slope_perturbation: float
    use_detector: bool
    max_abs_theta_rad: float
    max_abs_omega_rad_s: float
    # loose: lingual slope below this × its initial value (F_z pulls; plastic phase 3)
    loose_slope_ratio: float
    # pig phase 2 → 3 once the lingual slope is below this × its initial value (a 10 % drop)
    pig_phase3_slope_ratio: float
    # F_z press trend in primitive n: min(n / this, 1) × fz_trend_min_N
    fz_press_ramp_primitives: int
    # plastic phase 1: this fraction of the lingual and buccal goals (Sec 6-3-1: half)
    plastic_phase1_goal_fraction: float
    # |goal| and |goal − start| count as at least this in the F_z angle fraction and overshoot
    goal_floor_rad: float
    # the slope–max-torque trend (Fig 5-6) is at least this: positive, the range finite
    max_torque_floor_Nm: float
    # finished trials leave the arrays once at least this many ...
    compact_min_trials: int
    # ... and this fraction of those in the arrays are done (outcomes unchanged)
    compact_idle_fraction: float
    # trajectories kept at the decision rate for the first this many trials
    trace_trials: int



def check_simulate(s: SimulateConfig) -> None:
    """Reject simulation settings that cannot be used, naming the keys."""
    for key in ("duration_s", "dt_s", "decision_hz", "mass", "stiffness_Nm_per_rad",
                "damping_ratio", "primitive_duration_s", "goal_tolerance_rad", "max_angle_rad",
                "max_velocity_rad_s", "max_fz_N", "max_abs_theta_rad", "max_abs_omega_rad_s",
                "env_stiffness_max_Nm_per_rad"):
        value = getattr(s, key)
        require(value > 0, f"simulate.{key}", value, "must be > 0")
    require(s.pig_bone_pushes is None or s.pig_bone_pushes >= 0, "simulate.pig_bone_pushes",
             s.pig_bone_pushes,
             "must be >= 0 (0: no bone phase) or null (as learned)")
    require(s.pig_bone_stiffness_factor > 0, "simulate.pig_bone_stiffness_factor",
             s.pig_bone_stiffness_factor, "must be > 0")
    for key in ("k_ph", "k_vh", "k_i", "dwell_s", "slope_perturbation", "trace_trials"):
        value = getattr(s, key)
        require(value >= 0, f"simulate.{key}", value, "must be >= 0")
    require(s.n_trials >= 1, "simulate.n_trials", s.n_trials, "must be >= 1")
    for key in ("goal_floor_rad", "max_torque_floor_Nm"):
        value = getattr(s, key)
        require(value > 0, f"simulate.{key}", value, "must be > 0")
    for key in ("loose_slope_ratio", "pig_phase3_slope_ratio", "plastic_phase1_goal_fraction"):
        value = getattr(s, key)
        require(0 < value <= 1, f"simulate.{key}", value, "must be in (0, 1]")
    for key in ("fz_press_ramp_primitives", "compact_min_trials"):
        value = getattr(s, key)
        require(value >= 1, f"simulate.{key}", value, "must be >= 1")
    require(0 <= s.compact_idle_fraction <= 1, "simulate.compact_idle_fraction",
            s.compact_idle_fraction, "must be in [0, 1]")
    steps = 1.0 / (s.decision_hz * s.dt_s)
    require(abs(steps - round(steps)) < 1e-9 and steps >= 1, "simulate.decision_hz",
             s.decision_hz, f"must divide the step rate 1/dt_s = {1 / s.dt_s:g} Hz")
    for key in ("pig_lingual_goal_start_rad", "plastic_lingual_goal_rad"):
        value = getattr(s, key)
        require(0 < value <= s.max_angle_rad, f"simulate.{key}", value,
                 f"must be in (0, simulate.max_angle_rad={s.max_angle_rad}]")
    for key in ("pig_buccal_goal_rad", "plastic_buccal_goal_rad"):
        value = getattr(s, key)
        require(-s.max_angle_rad <= value < 0, f"simulate.{key}", value,
                 "must be in [-simulate.max_angle_rad, 0)")
    require(abs(s.fz_trend_min_N) + s.fz_oscillation_N <= s.max_fz_N
             and s.fz_pull_max_N + s.fz_oscillation_N <= s.max_fz_N,
             "simulate.fz_oscillation_N", s.fz_oscillation_N,
             f"with the trend it would exceed simulate.max_fz_N={s.max_fz_N}")
    radius = float(np.max(np.abs(closed_loop_eigenvalues(s, s.env_stiffness_max_Nm_per_rad))))
    require(radius < 1.0, "simulate.dt_s", s.dt_s,
             f"the discrete closed loop with simulate.stiffness_Nm_per_rad="
             f"{s.stiffness_Nm_per_rad}, damping_ratio={s.damping_ratio}, k_ph={s.k_ph}, "
             f"k_vh={s.k_vh}, k_i={s.k_i} and a tooth of "
             f"{s.env_stiffness_max_Nm_per_rad} Nm/rad has spectral radius {radius:.4f} >= 1 "
             "(unstable); reduce dt_s or the gains")

