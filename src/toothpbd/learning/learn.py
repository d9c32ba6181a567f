"""Learning from the segmented demonstrations (Ch 5–6).

- **Reproduction policy** (Sec 6-2-2, 6-3): per jaw and side, a GMM over
  (normalised time, angle, F_z) of every primitive — each moved to the origin
  and scaled to [0, 1] (Min-Max, Eq (4-9)) — with K = 4; GMR gives the angle
  against time with its variance (Fig 6-8), F_z against time (Fig 6-9) and
  against the angle (Fig 6-10).
- **Tooth reaction model** (Sec 5-2): per jaw and side, GMR of the normalised
  torque on the normalised angle of the outward movements (Fig 5-5); rescaled
  to a desired slope and maximum torque, constant beyond the demonstrated
  range; the switching rules of Sec 5-2-2 estimated from the primitive table.
- **Ultimate-strength detector** (Fig 6-11, Eq (6-1)): a 2-component GMM on
  windows of (angle, torque) around the torque's drop at the end of lingual
  primitives, each moved so that its last point is at the origin; a sliding
  window's mean log-likelihood above a threshold means the ultimate strength
  has been passed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from toothpbd.config import LearnConfig
from toothpbd.learning.gmr import GMM, Conditioner, ModelError, conditioner, fit_gmm, gmr

POLICY_DIMS = ("t", "angle", "fz")


def _resample01(values: np.ndarray, n: int) -> np.ndarray:
    x = np.linspace(0.0, 1.0, len(values))
    return np.interp(np.linspace(0.0, 1.0, n), x, values)


def primitive_segments(samples: pd.DataFrame, primitives: pd.DataFrame):
    """Yield (primitive row, its samples) for every primitive of the table."""
    by_demo = {d: g for d, g in samples.groupby("demo_id", sort=True)}
    for p in primitives.itertuples(index=False):
        g = by_demo[p.demo_id]
        m = (g["primitive"] == p.index).to_numpy()
        if m.sum() >= 5:
            yield p, g[m]


# ---------------------------------------------------------------------- policy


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


def fz_with_trend(profile01: np.ndarray, start_N: float, peak_N: float, end_N: float
                  ) -> np.ndarray:
    """A normalised F_z profile with a trend: the halves split at its maximum are scaled
    so that it runs from ``start_N`` up to ``peak_N`` and down to ``end_N`` (Sec 6-3-2)."""
    p = np.asarray(profile01, dtype=np.float64)
    k = int(np.argmax(p))
    out = np.empty_like(p)
    top = p[k]
    lo1, lo2 = p[: k + 1].min(), p[k:].min()
    first = (p[: k + 1] - lo1) / (top - lo1) if top > lo1 else np.ones(k + 1)
    second = (p[k:] - lo2) / (top - lo2) if top > lo2 else np.ones(len(p) - k)
    out[: k + 1] = start_N + first * (peak_N - start_N)
    out[k:] = end_N + second * (peak_N - end_N)
    return out


# -------------------------------------------------------------- reaction model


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


@dataclass(frozen=True)
class ToothState:
    """State of the learned tooth simulation between primitives (Sec 5-2-2)."""

    slope_Nm_per_rad: float
    max_torque_Nm: float
    removed: bool = False


def initial_state(model: ReactionModel) -> ToothState:
    """The tooth at the start: the demonstrations' initial slope and its trend torque."""
    r = model.rules
    slope = r["initial_slope_Nm_per_rad"]
    return ToothState(slope, _trend_torque(r, slope), slope < r["removal_slope_Nm_per_rad"])


def _trend_torque(rules: dict, slope: float) -> float:
    t = rules["max_torque_trend"]
    return max(t["per_slope_Nm_per_Nm_per_rad"] * slope + t["intercept_Nm"], 1e-6)


def switch(model: ReactionModel, state: ToothState, entered_plastic: bool) -> ToothState:
    """Apply the switching rules at the start of a lingual primitive (Sec 5-2-2).

    After a movement that went into the plastic region the slope falls by the
    learned proportion, the maximum torque follows the slope–max-torque trend
    (Fig 5-6), and the tooth counts as removed once the slope is below the
    learned removal slope.
    """
    if state.removed or not entered_plastic:
        return state
    r = model.rules
    slope = state.slope_Nm_per_rad * r["slope_decay_per_primitive"]
    return ToothState(slope, _trend_torque(r, slope), slope < r["removal_slope_Nm_per_rad"])


def broken_by_position(model: ReactionModel, theta: float) -> bool:
    """Plastic-jaw variant: beyond the largest demonstrated angle the tooth is broken."""
    return abs(theta) > model.rules["position_threshold_rad"]


def outward(side: str, s: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Angle and torque of a primitive towards its side (both positive on the way out),
    up to its largest angle."""
    sign = 1.0 if side == "lingual" else -1.0
    a = sign * s["ox_rad"].to_numpy()
    tq = sign * s["tx_Nm"].to_numpy()
    k = int(np.argmax(a))
    return a[: k + 1], tq[: k + 1]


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
    The medians extend the learned shape beyond the demonstrated range
    (Sec 5-2-1: the tooth is broken past the ultimate strength).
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
            "post_range_floor_01": float(np.median([o[1] for o in ok])) if ok else 1.0,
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
    """Fit the reaction model of one jaw and side."""
    X, _ = reaction_data(segments, cfg.points_per_primitive)
    gmm, fit = fit_gmm(X, cfg.reaction_components, seed, reg_covar=cfg.reg_covar,
                       n_init=cfg.n_init, name=f"reaction/{jaw}_{side}")
    segments = list(segments)
    rules = {**switching_rules(prims, side), **post_peak_fall(segments)}
    if jaw == "pig" and side == "lingual":
        rules.update(bone_phase(segments))
    model = ReactionModel(jaw, side, gmm, 1.0, rules)
    probe = model.shape(np.array([0.0, 0.05]))
    s0 = float((probe[1] - probe[0]) / 0.05)
    model = ReactionModel(jaw, side, gmm, s0, rules)
    return model, {**fit.as_dict(), "initial_slope_normalised": s0}


# ------------------------------------------------------------------ detector


@dataclass(frozen=True)
class Detector:
    """Ultimate-strength detector: a 2-component GMM on moved windows (Eq (6-1))."""

    gmm: GMM
    angle_scale: float
    torque_scale: float
    window: int
    threshold: float
    rate_hz: float = 0.0   # sample rate of the training windows (0: not recorded)

    def features(self, angle: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """Window points relative to the last one: (θ_last − θ_i, τ_i − τ_last), scaled."""
        return np.column_stack([(angle[-1] - angle) / self.angle_scale,
                                (torque - torque[-1]) / self.torque_scale])

    def score(self, angle: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """Mean log-likelihood (Eq (6-1)) of the window ending at every sample (NaN before)."""
        a = np.asarray(angle, dtype=np.float64)
        tq = np.asarray(torque, dtype=np.float64)
        w = self.window
        out = np.full(len(a), np.nan)
        if len(a) < w:
            return out
        from numpy.lib.stride_tricks import sliding_window_view

        A = sliding_window_view(a, w)
        T = sliding_window_view(tq, w)
        F = np.stack([(A[:, -1:] - A) / self.angle_scale, (T - T[:, -1:]) / self.torque_scale],
                     axis=-1)
        ll = self.gmm.log_pdf(F.reshape(-1, 2)).reshape(len(A), w)
        out[w - 1:] = ll.mean(axis=1)
        return out

    def fires(self, angle: np.ndarray, torque: np.ndarray) -> int | None:
        """Index of the first sample where the score exceeds the threshold, or None."""
        s = self.score(angle, torque)
        idx = np.flatnonzero(s > self.threshold)
        return int(idx[0]) if len(idx) else None

    def meta(self) -> dict:
        return {"kind": "ultimate_strength_detector", "angle_scale_rad": self.angle_scale,
                "torque_scale_Nm": self.torque_scale, "window": self.window,
                "threshold": self.threshold, "rate_hz": self.rate_hz,
                "features": ["(angle_last - angle)/angle_scale",
                             "(torque - torque_last)/torque_scale"]}


def lingual_outward(s: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Angle and torque of a lingual primitive on the way out, on the lingual side."""
    a, tq = outward("lingual", s)
    m = a > 0
    return a[m], tq[m]


def learn_detector(segments, cfg: LearnConfig, seed: int) -> tuple[Detector, dict]:
    """Train on the lingual primitives whose torque drops before the goal (Fig 5-3)."""
    segments = list(segments)
    windows, peaks_a, peaks_t = [], [], []
    for _p, s in segments:
        a, tq = lingual_outward(s)
        if len(a) < cfg.detector_context:
            continue
        k = int(np.argmax(tq))
        drop = tq[k] - tq[-1]
        if k >= len(tq) - 3 or drop < 0.05 * tq[k]:
            continue
        peaks_a.append(a[k])
        peaks_t.append(tq[k])
        for end in range(k + 2, len(a)):
            start = end - cfg.detector_window + 1
            if start >= 0:
                windows.append((a[start:end + 1], tq[start:end + 1]))
    if len(windows) < 10:
        raise ModelError(f"detector: only {len(windows)} windows after an ultimate strength "
                         "in the training demonstrations")
    # features in units of a typical training window's extent, so that the density
    # separates the shape of the window (the torque falling while the angle grows)
    # rather than how short it is
    angle_scale = float(np.median([a[-1] - a[0] for a, _ in windows]))
    torque_scale = float(np.median([abs(t[0] - t[-1]) for _, t in windows]))
    if angle_scale <= 0 or torque_scale <= 0:
        raise ModelError("detector: training windows without movement or torque change")
    det = Detector(GMM(np.ones(1), np.zeros((1, 2)), np.eye(2)[None]), angle_scale,
                   torque_scale, cfg.detector_window, cfg.detector_threshold)
    X = np.vstack([det.features(a, t) for a, t in windows])
    gmm, fit = fit_gmm(X, 2, seed, reg_covar=cfg.reg_covar, n_init=cfg.n_init,
                       tol=1e-6, max_iter=1000, name="detector")
    dts = [float(np.median(np.diff(s["t_s"].to_numpy()))) for _p, s in segments
           if len(s) > 1]
    rate = 1.0 / float(np.median(dts)) if dts else 0.0
    det = Detector(gmm, angle_scale, torque_scale, cfg.detector_window, cfg.detector_threshold,
                   rate)
    return det, {**fit.as_dict(), "training_windows": len(windows),
                 "training_primitives": len(peaks_a)}


def evaluate_detector(det: Detector, segments, truths: dict[str, dict]) -> dict:
    """Precision and recall per lingual primitive against the rig's ultimate-strength crossings.

    A primitive is positive when the truth has an ultimate-strength crossing
    between its start and end; the detector is positive when it fires in it.
    """
    tp = fp = fn = tn = 0
    delays = []
    for p, s in segments:
        truth = truths.get(p.demo_id)
        if truth is None:
            continue
        crossings = [e["t_s"] for e in truth["events"].get("ultimate_strength", [])
                     if e["side"] == "lingual" and p.t_start_s <= e["t_s"] <= p.t_end_s]
        a, tq = lingual_outward(s)
        i = det.fires(a, tq) if len(a) >= det.window else None
        fired = i is not None
        if crossings and fired:
            tp += 1
            delays.append(float(s["t_s"].to_numpy()[i] - crossings[0]))
        elif fired:
            fp += 1
        elif crossings:
            fn += 1
        else:
            tn += 1
    precision = tp / (tp + fp) if tp + fp else float("nan")
    recall = tp / (tp + fn) if tp + fn else float("nan")
    return {"true_positives": tp, "false_positives": fp, "false_negatives": fn,
            "true_negatives": tn, "precision": precision, "recall": recall,
            "median_delay_s": float(np.median(delays)) if delays else None}


# ----------------------------------------------------------- DMP vs GMR (6-2)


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
    from toothpbd.learning.dmp import fit_dmp, overshoot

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


# --------------------------------------------------------------------- loading


def load_policy(path) -> PolicyModel:
    from toothpbd.learning.gmr import load_gmm

    gmm, m = load_gmm(path)
    return PolicyModel(m["jaw"], m["side"], gmm, m["goal_rad"], m["start_rad"],
                       m["duration_s"], m["fz_range_N"][0], m["fz_range_N"][1],
                       m["n_primitives"])


def load_reaction(path) -> ReactionModel:
    from toothpbd.learning.gmr import load_gmm

    gmm, m = load_gmm(path)
    return ReactionModel(m["jaw"], m["side"], gmm, m["initial_slope_normalised"], m["rules"])


def load_detector(path) -> Detector:
    from toothpbd.learning.gmr import load_gmm

    gmm, m = load_gmm(path)
    return Detector(gmm, m["angle_scale_rad"], m["torque_scale_Nm"], m["window"],
                    m["threshold"], m.get("rate_hz", 0.0))
