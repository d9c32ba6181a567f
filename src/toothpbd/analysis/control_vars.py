"""Choosing the control variables (Sec 4-2 rules 1–5, Sec 6-1-2), as numbers.

For each jaw and side, the candidate variables of the movement are the angle
O_x (goal: the angle a primitive reaches) and the torque T_x (goal: the peak
torque of the primitive). From the primitive table:

- ``within_cv`` — spread of a demonstration's goals (IQR / |median|), median
  over demonstrations (rule 2 within, and the convergence of rule 3);
- ``between_cv`` — spread of the demonstrations' median goals (rule 2);
- ``monotonic`` — mean sign of successive changes of |goal| within a
  demonstration (+1: every goal further than the last), median over
  demonstrations (rule 4);
- ``uniformity`` — mean correlation of each primitive's time-normalised
  profile with the mean profile (rule 5).

Choice, in the order of the rules: a variable whose goals converge (within_cv
below ``convergence_cv`` and not monotonic) is controlled with a fixed goal,
the angle before the torque (rule 3: "if the position converges, it will be
selected regardless whether force converges"); otherwise one whose goals move
monotonically is controlled with exploratory goals (rule 4), the more
monotonic one, the angle on a tie; otherwise the one with the more uniform
shape (rule 5). The vertical force F_z is a control variable of its own when it
is large (rule 1) and not inferable from the chosen angle (|r| below
``independence_threshold``; it is the direction without a physical constraint,
Sec 6-1-1).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from toothpbd.analysis.params import TransformConfig

CANDIDATES = {"angle": "goal_rad", "torque": "peak_torque_Nm"}


def _robust_cv(x: np.ndarray) -> float:
    """Interquartile range over |median|: a spread that ignores a few first primitives
    (a glue bond breaking) but not a goal capped for half of the demonstration."""
    x = np.asarray(x, dtype=float)
    med = float(np.median(x))
    if len(x) < 2 or med == 0:
        return float("inf")
    q1, q3 = np.percentile(x, [25, 75])
    return float((q3 - q1) / abs(med))


def _monotonic(x: np.ndarray) -> float:
    d = np.diff(np.abs(np.asarray(x, dtype=float)))
    return float(np.mean(np.sign(d))) if len(d) else 0.0


def score_side(prims: pd.DataFrame, profiles: dict[str, list[np.ndarray]]) -> dict:
    """Scores of each candidate on one jaw and side (rows of the primitive table)."""
    out = {}
    for name, col in CANDIDATES.items():
        by_demo = [g[col].to_numpy() for _, g in prims.groupby("demo_id", sort=True)]
        within = [_robust_cv(g) for g in by_demo if len(g) >= 3]
        mono = [_monotonic(g) for g in by_demo if len(g) >= 3]
        medians = [float(np.median(g)) for g in by_demo]
        shapes = profiles.get(name, [])
        if len(shapes) >= 2:
            mean = np.mean(shapes, axis=0)
            uni = float(np.mean([np.corrcoef(s, mean)[0, 1] for s in shapes
                                 if np.ptp(s) > 0]))
        else:
            uni = float("nan")
        out[name] = {
            "within_cv": float(np.median(within)) if within else float("inf"),
            "between_cv": _robust_cv(np.asarray(medians)) if len(medians) >= 2 else 0.0,
            "monotonic": float(np.median(mono)) if mono else 0.0,
            "uniformity": uni,
            "median_goal": float(np.median(prims[col])),
        }
    return out


def choose_side(scores: dict, cfg: TransformConfig) -> dict:
    """The control variable and goal type of one side from its scores (rules 3, 4, 5)."""
    order = ("angle", "torque")
    for name in order:
        s = scores[name]
        if s["within_cv"] < cfg.convergence_cv and abs(s["monotonic"]) < cfg.monotonic_threshold:
            return {"variable": name, "goal": "fixed", "rule": 3}
    mono = [n for n in order if abs(scores[n]["monotonic"]) >= cfg.monotonic_threshold]
    if mono:
        best = max(mono, key=lambda n: (abs(scores[n]["monotonic"]), n == "angle"))
        kind = "exploratory" if scores[best]["monotonic"] > 0 else "decreasing"
        return {"variable": best, "goal": kind, "rule": 4}
    best = max(order, key=lambda n: np.nan_to_num(scores[n]["uniformity"], nan=-1.0))
    return {"variable": best, "goal": "free", "rule": 5}


def choose_control_variables(primitives: pd.DataFrame, profiles: dict, fz_stats: dict,
                             cfg: TransformConfig) -> dict:
    """Scores and choice per jaw and side, and whether F_z is a control variable.

    Parameters
    ----------
    primitives : the primitive table of the dataset
    profiles : {(jaw, side): {"angle": [...], "torque": [...]}} time-normalised
        profiles per primitive
    fz_stats : {jaw: {"relative_std": float, "r_with_angle": float}}
    """
    result: dict = {}
    for jaw, g in primitives.groupby("jaw", sort=True):
        result[jaw] = {}
        for side in ("lingual", "buccal"):
            rows = g[g["side"] == side]
            if len(rows) < 3:
                result[jaw][side] = {"scores": None, "choice": None,
                                     "reason": f"only {len(rows)} {side} primitives"}
                continue
            scores = score_side(rows, profiles.get((jaw, side), {}))
            result[jaw][side] = {"scores": scores, "choice": choose_side(scores, cfg)}
        fz = fz_stats.get(jaw, {})
        large = fz.get("relative_std", 0.0) >= cfg.small_variance_fraction
        independent = abs(fz.get("r_with_angle", 1.0)) < cfg.independence_threshold
        result[jaw]["fz"] = {**fz, "large": bool(large), "independent": bool(independent),
                             "control_variable": bool(large and independent)}
    return result
