"""The tooth reaction model (Sec 5-2): the learned torque–angle shape and its switching rules.

Per jaw and side, GMR of the normalised torque on the normalised angle of the
outward movements (Fig 5-5); rescaled to a desired slope and maximum torque,
constant beyond the demonstrated range; the switching rules of Sec 5-2-2
(slope decay per primitive, the slope–max-torque trend of Fig 5-6, the removal
slope), the fall past the ultimate strength and, on pig jaws, the number of
lingual pushes that meet the hard bone, estimated from the primitives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from toothpbd.learning.gmr import GMM, Conditioner, ModelError, conditioner, fit_gmm, gmr, load_gmm
from toothpbd.learning.params import LearnConfig
from toothpbd.learning.segments import lingual_outward, outward


@dataclass(frozen=True)
class ReactionModel:
    """Normalised torque against normalised angle for one jaw and side (Fig 5-5)."""

    jaw: str
    side: str
    gmm: GMM
    initial_slope_01: float
    rules: dict

    @property
    def cond(self) -> Conditioner:
        return conditioner(self.gmm, [0], [1])

    def raw_shape(self, x01: np.ndarray) -> np.ndarray:
        """GMR of the normalised torque on the normalised angle, as learned."""
        x = np.asarray(x01, dtype=np.float64)
        return gmr(self.cond, x[:, None], None)[0][:, 0]

    def shape(self, x01: np.ndarray) -> np.ndarray:
        """The learned shape anchored at 0 at rest and 1 at its maximum, held constant
        beyond [0, 1] (Sec 5-2-1: the tooth is broken for angles never demonstrated)."""
        x = np.clip(np.asarray(x01, dtype=np.float64), 0.0, 1.0)
        f0, fmax = self.anchors
        return (self.raw_shape(x) - f0) / (fmax - f0)

    @property
    def anchors(self) -> tuple[float, float]:
        grid = self.raw_shape(np.linspace(0.0, 1.0, 201))
        return float(grid[0]), float(grid.max())

    def torque(self, theta: np.ndarray, slope_Nm_per_rad: float, max_torque_Nm: float
               ) -> np.ndarray:
        """Reaction torque (sign of the side) rescaled to a slope and a maximum torque.

        The angle range is chosen so that the initial slope of the learned shape
        becomes ``slope_Nm_per_rad``: θ_range = s₀ · τ_max / slope, where s₀ is
        the shape's slope at the origin in normalised units.
        """
        theta = np.asarray(theta, dtype=np.float64)
        sign = 1.0 if self.side == "lingual" else -1.0
        theta_range = self.initial_slope_01 * max_torque_Nm / slope_Nm_per_rad
        x = np.maximum(sign * theta, 0.0) / theta_range
        return sign * max_torque_Nm * self.shape(x)

    def meta(self) -> dict:
        return {"kind": "reaction", "jaw": self.jaw, "side": self.side,
                "dims": ["angle/goal", "torque/peak"],
                "initial_slope_normalised": self.initial_slope_01, "rules": self.rules}



def reaction_data(segments, n: int) -> tuple[np.ndarray, list]:
    """Outward (angle/goal, torque/peak) of every primitive, ``n`` points each."""
    rows, table = [], []
    for p, s in segments:
        a, tq = outward(p.side, s)
        if a.max() <= 0 or tq.max() <= 0:
            continue
        # on the goal side and loaded towards it (not the unloading from the other side)
        m = (a >= 0) & (tq >= -0.05 * tq.max())
        if m.sum() < 5:
            continue
        a, tq = a[m], tq[m]
        order = np.argsort(a, kind="stable")
        xs = np.linspace(0.0, 1.0, n)
        x = a[order] / a.max()
        y = tq[order] / tq.max()
        rows.append(np.column_stack([xs, np.interp(xs, x, y)]))
        table.append(p)
    if not rows:
        raise ModelError("reaction: no usable outward movement")
    return np.vstack(rows), table



def post_peak_fall(segments) -> dict:
    """How the torque falls past the ultimate strength, in the reaction model's units.

    From every outward movement whose torque peaks before its largest angle and
    then falls by more than 3 %: the slope of torque/peak against angle/largest
    angle after the peak (positive = falling) and the lowest torque/peak reached.
    They extend the learned shape beyond the demonstrated range (Sec 5-2-1: the
    tooth is broken past the ultimate strength): the median slope, down to the
    lowest torque/peak of all these movements. Each movement's own lowest value is
    where the demonstrator stopped pushing, not where the tooth stops giving way
    (their median, 0.93 on the built-in data, is a fall of a few per cent), so only
    the deepest fall demonstrated bounds how far the torque is known to fall.
    """
    slopes, floors = [], []
    for p, s in segments:
        a, tq = outward(p.side, s)
        if len(a) < 10 or a.max() <= 0 or tq.max() <= 0:
            continue
        j = int(np.argmax(tq))
        tail_a, tail_t = a[j:] / a.max(), tq[j:] / tq.max()
        if len(tail_a) < 4 or tail_t.min() > 0.97 or np.ptp(tail_a) <= 0:
            continue
        slopes.append(-float(np.polyfit(tail_a, tail_t, 1)[0]))
        floors.append(float(tail_t.min()))
    ok = [(sl, f) for sl, f in zip(slopes, floors, strict=True) if sl > 0]
    return {"post_range_drop_slope_01": float(np.median([o[0] for o in ok])) if ok else 0.0,
            "post_range_floor_01": float(min(o[1] for o in ok)) if ok else 1.0,
            "post_peak_movements": len(ok)}



def stiffening_ratio(s: pd.DataFrame) -> float | None:
    """Late over early slope of a lingual push's torque–angle contour (40–100 % of the
    way out against 10–40 %): above 1 the tooth stiffens towards the goal (it meets
    the hard bone, Fig 5-1), below 1 it yields (the plastic region)."""
    a, tq = lingual_outward(s)
    if len(a) < 10:
        return None
    top = a.max()
    lo = (a > 0.1 * top) & (a < 0.4 * top)
    hi = (a > 0.6 * top) & (a <= top)
    if lo.sum() < 3 or hi.sum() < 3:
        return None
    k_lo = np.polyfit(a[lo], tq[lo], 1)[0]
    k_hi = np.polyfit(a[hi], tq[hi], 1)[0]
    return float(k_hi / k_lo) if k_lo > 0 else None



def bone_phase(segments) -> dict:
    """How many lingual pushes meet the hard bone before it gives way (pig jaws, Fig 8-4).

    Per demonstration, the leading lingual primitives whose contour stiffens
    (:func:`stiffening_ratio` ≥ 1); the median over demonstrations with at least
    three lingual primitives.
    """
    by_demo: dict[str, list] = {}
    for p, s in segments:
        if p.side == "lingual":
            by_demo.setdefault(p.demo_id, []).append(stiffening_ratio(s))
    counts = []
    for ratios in by_demo.values():
        known = [r for r in ratios if r is not None]
        if len(known) < 3:
            continue
        n = 0
        while n < len(known) and known[n] >= 1.0:
            n += 1
        counts.append(n)
    return {"bone_pushes": round(float(np.median(counts))) if counts else 0,
            "bone_pushes_per_demo": counts}



def switching_rules(prims: pd.DataFrame, side: str) -> dict:
    """Slope decay, slope–max-torque trend (Fig 5-6) and removal threshold (Sec 5-2-2)."""
    p = prims[prims["side"] == side].dropna(subset=["tx_slope_Nm_per_rad"])
    ratios, last = [], []
    for _, g in p.groupby("demo_id", sort=True):
        s = g["tx_slope_Nm_per_rad"].to_numpy()
        s = s[s > 0]
        if len(s) >= 2:
            ratios += list(s[1:] / s[:-1])
            last.append(s[-1])
    slope = p["tx_slope_Nm_per_rad"].to_numpy()
    peak = p["peak_torque_Nm"].to_numpy()
    ok = slope > 0
    a, b = (np.polyfit(slope[ok], peak[ok], 1) if ok.sum() >= 3 else (0.0, float(peak.mean())))
    return {
        "slope_decay_per_primitive": float(np.median(ratios)) if ratios else 1.0,
        "max_torque_trend": {"per_slope_Nm_per_Nm_per_rad": float(a), "intercept_Nm": float(b)},
        "initial_slope_Nm_per_rad": float(np.median([g["tx_slope_Nm_per_rad"].iloc[0]
                                                     for _, g in p.groupby("demo_id")])),
        "removal_slope_Nm_per_rad": float(np.median(last)) if last else 0.0,
        "position_threshold_rad": float(np.max(np.abs(p["goal_rad"]))),
    }



def learn_reaction(jaw: str, side: str, segments, prims: pd.DataFrame, cfg: LearnConfig,
                   seed: int) -> tuple[ReactionModel, dict]:
    """Fit the reaction model of one jaw and side.

    ``segments`` is any iterable of (primitive, samples), e.g. the generator
    :func:`~toothpbd.learning.segments.primitive_segments` returns; it is read
    once into a list, since the shape, the post-peak fall and the bone phase
    each go over all of it.
    """
    segments = list(segments)
    X, _ = reaction_data(segments, cfg.points_per_primitive)
    gmm, fit = fit_gmm(X, cfg.reaction_components, seed, reg_covar=cfg.reg_covar,
                       n_init=cfg.n_init, name=f"reaction/{jaw}_{side}")
    rules = {**switching_rules(prims, side), **post_peak_fall(segments)}
    if jaw == "pig" and side == "lingual":
        rules.update(bone_phase(segments))
    model = ReactionModel(jaw, side, gmm, 1.0, rules)
    probe = model.shape(np.array([0.0, 0.05]))
    s0 = float((probe[1] - probe[0]) / 0.05)
    model = ReactionModel(jaw, side, gmm, s0, rules)
    return model, {**fit.as_dict(), "initial_slope_normalised": s0}



def load_reaction(path) -> ReactionModel:
    gmm, m = load_gmm(path)
    return ReactionModel(m["jaw"], m["side"], gmm, m["initial_slope_normalised"], m["rules"])

