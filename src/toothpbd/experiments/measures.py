"""Per-trial measures of an FCE recording, from its transform analysis (Sec 7-3, 8-2).

A measure is a number or a yes/no outcome; a hypothesis's criterion turns one
into the trial's outcome. A measure the recording does not allow (e.g. no
full-goal primitive to take a slope ratio from) is *not measured*: NaN for a
number, None for an outcome, and the trial is left out of the test and counted.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

from toothpbd.experiments.params import FcePolicyConfig

BOOL_MEASURES = ("loosened", "extracted", "gum_damage", "root_fracture", "bone_fracture")

FLOAT_MEASURES = ("slope_ratio", "iterations_until_loose", "fy_trend_ratio", "fy_trend_N",
                  "fz_trend_N", "fz_residual_N", "side_asymmetry", "primitives")

OPS: dict[str, Callable[[float, float], bool]] = {
    ">=": operator.ge, ">": operator.gt, "<=": operator.le, "<": operator.lt}

OBSERVATIONS = ("extracted", "gum_damage", "root_fracture", "bone_fracture")



def _moving_mean(x: np.ndarray, n: int) -> np.ndarray:
    n = max(1, min(n, len(x)))
    c = np.cumsum(np.concatenate([[0.0], x]))
    half = n // 2
    lo = np.clip(np.arange(len(x)) - half, 0, len(x))
    hi = np.clip(np.arange(len(x)) - half + n, 0, len(x))
    return (c[hi] - c[lo]) / (hi - lo)



def elastic_slopes(primitives: pd.DataFrame, samples: pd.DataFrame,
                   fraction: float = 0.5) -> np.ndarray:
    """|F_y| per rad on the way out of each primitive, below ``fraction`` of its peak |F_y|.

    The slope of the elastic part of the F_y–angle contour (Fig 8-6, right),
    from the rest angle: damage lowers it, and so does the dead zone of a
    widening socket. A least-squares line through the origin of the kept
    (|angle|, |F_y|) points.
    """
    prim = samples["primitive"].to_numpy()
    ox = samples["ox_rad"].to_numpy()
    vel = samples["ox_vel_rad_s"].to_numpy()
    fy = np.abs(samples["fy_N"].to_numpy())
    out = np.full(len(primitives), np.nan)
    for j, index in enumerate(primitives["index"].to_numpy()):
        m = (prim == index) & (np.sign(vel) == np.sign(ox)) & (np.abs(ox) > 0.02)
        if m.sum() < 5:
            continue
        x, y = np.abs(ox[m]), fy[m]
        keep = y <= fraction * y.max()
        if keep.sum() < 3:
            continue
        out[j] = float(x[keep] @ y[keep] / (x[keep] @ x[keep]))
    return out



def trial_measures(primitives: pd.DataFrame, samples: pd.DataFrame,
                   observations: dict[str, bool], policy: FcePolicyConfig,
                   loose_slope_ratio: float) -> dict[str, Any]:
    """Per-trial outcomes from the transform analysis of one FCE recording.

    - ``slope_ratio``: per side, the mean |F_y–angle slope| of the last two
      full-goal primitives over that of the first (Sec 7-3: loosening is a
      slope decrease of the contour); the mean over the sides.
    - ``loosened``: ``slope_ratio ≤ loose_slope_ratio``; None (not measured) when no
      side has the three full-goal primitives a slope ratio needs.
    - ``iterations_until_loose``: the first primitive (1-based) at that ratio.
    - ``fy_trend_ratio``: |b| of the least-squares fit F_y ≈ a T_x + a' |T_x| +
      b F_z + c — the F_y that follows F_z, per N of it, once the rocking (T_x)
      and the socket's vertical reaction to it (|T_x|) are accounted for; so the
      F_y trend that F_z's trend causes is ``fy_trend_ratio`` times the F_z trend
      (Sec 7-3's criterion compares the ratio with 1/3). ``fz_trend_N`` is the
      range of the F_z trend (moving mean over one lingual–buccal cycle) and
      ``fy_trend_N = fy_trend_ratio × fz_trend_N``.
    - ``fz_residual_N``: the 95th percentile of |F_z| while rocking (Fig 8-7).
    - ``side_asymmetry``: |ln(first lingual slope / first buccal slope)| of the
      full-goal primitives (0 for "two buccal sides").
    """
    out: dict[str, Any] = {k: bool(observations.get(k, False)) for k in OBSERVATIONS}
    nan = float("nan")
    ratios, refs = [], {}
    first_loose = nan
    prims = primitives.assign(slope=elastic_slopes(primitives, samples))
    for side in ("lingual", "buccal"):
        s = prims[prims["side"] == side]
        if s.empty:
            continue
        reach = s["goal_rad"].abs()
        full = s[reach >= 0.75 * reach.max()]
        slopes = full["slope"].to_numpy()
        if len(slopes) == 0 or not np.isfinite(slopes[0]) or slopes[0] <= 0:
            continue
        refs[side] = slopes[0]
        if len(slopes) >= 3:
            ratios.append(float(np.mean(slopes[-2:]) / slopes[0]))
        below = np.flatnonzero(slopes / slopes[0] <= loose_slope_ratio)
        if len(below):
            first = float(full["index"].to_numpy()[below[0]] + 1)
            first_loose = first if not np.isfinite(first_loose) else min(first_loose, first)
    out["slope_ratio"] = float(np.mean(ratios)) if ratios else nan
    out["loosened"] = (bool(out["slope_ratio"] <= loose_slope_ratio) if ratios
                       else None)
    out["iterations_until_loose"] = first_loose
    out["side_asymmetry"] = (abs(math.log(refs["lingual"] / refs["buccal"]))
                             if len(refs) == 2 else nan)
    out["primitives"] = float(len(primitives))
    fy = samples["fy_N"].to_numpy()
    fz = samples["fz_N"].to_numpy()
    tx = samples["tx_Nm"].to_numpy()
    t = samples["t_s"].to_numpy()
    rate = (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 else 1.0
    cycle = 2.0 * (policy.primitive_duration_s + policy.dwell_s)
    fz_trend = _moving_mean(fz, round(cycle * rate))
    out["fz_trend_N"] = float(np.ptp(fz_trend)) if len(fz) else nan
    if len(fz) > 10 and out["fz_trend_N"] > 1.0:
        X = np.column_stack([tx, np.abs(tx), fz, np.ones_like(tx)])
        coef = np.linalg.lstsq(X, fy, rcond=None)[0]
        out["fy_trend_ratio"] = float(abs(coef[2]))
        out["fy_trend_N"] = out["fy_trend_ratio"] * out["fz_trend_N"]
    else:
        out["fy_trend_ratio"] = nan
        out["fy_trend_N"] = nan
    out["fz_residual_N"] = float(np.percentile(np.abs(fz), 95)) if len(fz) else nan
    return out



def meets(criterion, measures: dict[str, Any]) -> bool | None:
    """Whether one trial meets the hypothesis's criterion; None when the criterion's
    measure was not measured (None or NaN)."""
    v = measures[criterion.measure]
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return None
    if criterion.measure in BOOL_MEASURES:
        return bool(v)
    return bool(OPS[criterion.op](v, criterion.threshold))
