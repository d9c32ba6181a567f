"""The Sec 6-2 comparison: DMPs against the GMR policy on the demonstrated primitives."""

from __future__ import annotations

import numpy as np
import pandas as pd

from toothpbd.learning.dmp import fit_dmp, overshoot
from toothpbd.learning.policy import PolicyModel, policy_data


def compare_dmp_gmr(model: PolicyModel, segments, n_basis: int = 10, max_primitives: int = 30
                    ) -> tuple[dict, dict]:
    """The Sec 6-2 comparison on the normalised primitives of one jaw and side.

    For each primitive (up to ``max_primitives``): a DMP with ``n_basis`` basis
    functions learned from it alone (as in Sec 6-2-1) and rolled out for its
    duration; the GMR mean of the policy model. Reported per method: RMSE to
    the primitive, overshoot beyond the goal (fraction of the movement), and
    the time of peak speed against the demonstration's.

    Returns the metrics and one example (for the Fig 6-7 figure).
    """
    _, info = policy_data(segments, 100)
    curves = info["curves"][:max_primitives]
    t01 = curves[0, :, 0]
    gmr_mean = model.angle(t01, cov=False)[0][:, 0]
    dur = model.duration_s
    t = t01 * dur
    rows = []
    example = None
    for c in curves:
        y = c[:, 1]
        dmp = fit_dmp(t, y, n_basis=n_basis)
        tr, yr, vr, ar = dmp.rollout(dur, dur / 1000.0)
        y_dmp = np.interp(t, tr, yr)
        v_demo = np.gradient(y, t)
        v_gmr = np.gradient(gmr_mean, t)
        v_dmp = np.interp(t, tr, vr)
        rows.append({
            "rmse_dmp": float(np.sqrt(np.mean((y_dmp - y) ** 2))),
            "rmse_gmr": float(np.sqrt(np.mean((gmr_mean - y) ** 2))),
            "overshoot_dmp": overshoot(yr, 0.0, y[-1]),
            "overshoot_gmr": overshoot(gmr_mean, 0.0, 1.0),
            "peak_speed_time_demo": float(t01[np.argmax(v_demo)]),
            "peak_speed_time_dmp": float(t01[np.argmax(v_dmp)]),
            "peak_speed_time_gmr": float(t01[np.argmax(v_gmr)]),
        })
        if example is None:
            example = {"t": t, "demo": y, "dmp": (tr, yr, vr, ar), "gmr": gmr_mean}
    df = pd.DataFrame(rows)
    metrics = {k: float(df[k].median()) for k in df.columns}
    metrics["n_primitives"] = len(rows)
    metrics["n_basis"] = n_basis
    metrics["share_dmp_overshoots"] = float((df["overshoot_dmp"] > 0.01).mean())
    return metrics, example

