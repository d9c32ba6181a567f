"""The reproduction policy (Sec 6-2-2, 6-3): a GMM over (time, angle, F_z), with GMR.

Per jaw and side, a GMM over (normalised time, angle, F_z) of every primitive —
each moved to the origin and scaled to [0, 1] (Min-Max, Eq (4-9)) — with K = 4;
GMR gives the angle against time with its variance (Fig 6-8), F_z against time
(Fig 6-9) and against the angle (Fig 6-10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toothpbd.learning.gmr import GMM, ModelError, conditioner, fit_gmm, gmr, load_gmm
from toothpbd.learning.params import LearnConfig

POLICY_DIMS = ("t", "angle", "fz")



def _resample01(values: np.ndarray, n: int) -> np.ndarray:
    x = np.linspace(0.0, 1.0, len(values))
    return np.interp(np.linspace(0.0, 1.0, n), x, values)



@dataclass(frozen=True)
class PolicyModel:
    """GMM over (t, angle, F_z) in [0, 1]³ for one jaw and side, with its scales."""

    jaw: str
    side: str
    gmm: GMM
    goal_rad: float
    start_rad: float
    duration_s: float
    fz_min_N: float
    fz_max_N: float
    n_primitives: int

    def angle(self, t01: np.ndarray, cov: bool = True):
        """GMR of the normalised angle on normalised time (Fig 6-8)."""
        return gmr(conditioner(self.gmm, [0], [1]), np.asarray(t01)[:, None],
                   "total" if cov else None)

    def fz_of_time(self, t01: np.ndarray):
        """GMR of the normalised F_z on normalised time (Fig 6-9)."""
        return gmr(conditioner(self.gmm, [0], [2]), np.asarray(t01)[:, None])

    def fz_of_angle(self, a01: np.ndarray):
        """GMR of the normalised F_z on the normalised angle (Fig 6-10)."""
        return gmr(conditioner(self.gmm, [1], [2]), np.asarray(a01)[:, None])

    def meta(self) -> dict:
        return {"kind": "policy", "jaw": self.jaw, "side": self.side,
                "dims": list(POLICY_DIMS), "goal_rad": self.goal_rad,
                "start_rad": self.start_rad, "duration_s": self.duration_s,
                "fz_range_N": [self.fz_min_N, self.fz_max_N],
                "n_primitives": self.n_primitives,
                "normalisation": "per primitive: t/duration; (angle - start)/(goal - start); "
                                 "(F_z - min)/(max - min) (Sec 6-2-2, Eq (4-9))"}



def policy_data(segments, n: int) -> tuple[np.ndarray, dict]:
    """Normalised (t, angle, F_z) points of the primitives, ``n`` per primitive."""
    rows, goals, starts, durations, fmins, fmaxs = [], [], [], [], [], []
    for p, s in segments:
        t = s["t_s"].to_numpy()
        a = s["ox_rad"].to_numpy()
        fz = s["fz_N"].to_numpy()
        span = a[-1] - a[0] if abs(p.goal_rad - a[0]) < 1e-9 else p.goal_rad - a[0]
        if abs(span) < 1e-6 or np.ptp(fz) == 0 or t[-1] == t[0]:
            continue
        tn = (t - t[0]) / (t[-1] - t[0])
        an = (a - a[0]) / span
        fn = (fz - fz.min()) / np.ptp(fz)
        rows.append(np.column_stack([_resample01(tn, n), _resample01(an, n),
                                     _resample01(fn, n)]))
        goals.append(p.goal_rad)
        starts.append(a[0])
        durations.append(t[-1] - t[0])
        fmins.append(fz.min())
        fmaxs.append(fz.max())
    if not rows:
        raise ModelError("policy: no usable primitive")
    return np.vstack(rows), {"goal": float(np.median(goals)), "start": float(np.median(starts)),
                             "duration": float(np.median(durations)),
                             "fz_min": float(np.median(fmins)),
                             "fz_max": float(np.median(fmaxs)), "n": len(rows),
                             "curves": np.stack(rows)}



def learn_policy(jaw: str, side: str, segments, cfg: LearnConfig, seed: int
                 ) -> tuple[PolicyModel, dict]:
    """Fit the policy GMM of one jaw and side; return the model and its fit metrics."""
    X, info = policy_data(segments, cfg.points_per_primitive)
    gmm, fit = fit_gmm(X, cfg.policy_components, seed, reg_covar=cfg.reg_covar,
                       n_init=cfg.n_init, name=f"policy/{jaw}_{side}")
    model = PolicyModel(jaw, side, gmm, info["goal"], info["start"], info["duration"],
                        info["fz_min"], info["fz_max"], info["n"])
    curves = info["curves"]
    t01 = curves[0, :, 0]
    mean, _ = model.angle(t01, cov=False)
    rmse = float(np.sqrt(np.mean((curves[:, :, 1] - mean[:, 0]) ** 2)))
    span = abs(model.goal_rad - model.start_rad)
    return model, {**fit.as_dict(), "n_primitives": info["n"],
                   "reproduction_rmse_normalised": rmse,
                   "reproduction_rmse_rad": rmse * span}



def load_policy(path) -> PolicyModel:
    gmm, m = load_gmm(path)
    return PolicyModel(m["jaw"], m["side"], gmm, m["goal_rad"], m["start_rad"],
                       m["duration_s"], m["fz_range_N"][0], m["fz_range_N"][1],
                       m["n_primitives"])



def fz_command(shape01, pulling, ramp, trend_min_N: float, pull_N: float,
               oscillation_N: float):
    """The policy's periodic F_z command, N (+ up; Sec 6-3-2, 7-3).

    The learned F_z shape ``shape01`` ∈ [0, 1] at this instant of the primitive
    as ±``oscillation_N`` around a trend: pressing at ``trend_min_N × ramp``
    (``ramp`` ∈ [0, 1] grows over the first primitives) until the tooth feels
    loose, then pulling at ``pull_N`` (``pulling``). Scalars or arrays of one
    shape (one entry per trial); the caller clips to its force limit.
    """
    trend = np.where(pulling, pull_N, trend_min_N * ramp)
    out = trend + oscillation_N * (2.0 * np.asarray(shape01, dtype=np.float64) - 1.0)
    return float(out) if np.ndim(out) == 0 else out
