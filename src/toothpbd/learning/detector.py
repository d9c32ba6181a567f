"""The ultimate-strength detector (Sec 6-3-1, Fig 6-11, Eq (6-1)) on what a robot sees.

A robot sees its signals online, through the causal version of the low-pass
filter of Eq (4-7) (:func:`robot_view` recovers exactly that from the
zero-phase samples of ``transform``). Two detectors watch a lingual push:

- :class:`FallDetector`, the one ``simulate`` uses: once the push has reached
  its plateau (Fig 5-2), the torque, filtered as the robot filters it and with a
  part of the filter's lag led back, has fallen ``drop_fraction`` below its
  running maximum of the push while the angle has advanced ``min_advance_rad``
  beyond where that maximum was: the tooth gives way while it is pushed further
  (the drop of Fig 5-3).
- :class:`ThesisDetector`, the baseline of Fig 6-11: a 2-component GMM on
  windows of (angle, torque) moved so that their last point is at the origin; a
  window's mean log-likelihood above a threshold (Eq (6-1)) means the ultimate
  strength has been passed. Trained on the windows after the torque peak of the
  training demonstrations' lingual pushes.

Both watch the pushes of phases 2 and 3 of Sec 6-3-1, after the pushes that
meet the hard bone (:func:`watched_pushes`), and both are scored on held-out
demonstrations against the rig's ultimate-strength crossings
(:func:`score_detector`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.lib.stride_tricks import sliding_window_view
from scipy.optimize import linear_sum_assignment

from toothpbd.learning.gmr import GMM, ModelError, fit_gmm, load_gmm, load_model
from toothpbd.learning.params import LearnConfig
from toothpbd.learning.reaction import stiffening_ratio
from toothpbd.learning.segments import lingual_outward

#: the channels a robot's detector reads
CHANNELS = ("ox_rad", "tx_Nm")


def filter_coefficient(tau_s: float, rate_hz: float) -> float:
    """``a = exp(−Δt / τ)`` of the ZOH discretisation of Eq (4-7) at ``rate_hz``."""
    return math.exp(-1.0 / (rate_hz * tau_s))


def robot_view(samples: pd.DataFrame, tau_s: float, rate_hz: float, zero_phase: bool
               ) -> pd.DataFrame:
    """The samples with :data:`CHANNELS` as the causal filter of Eq (4-7) gives them online.

    ``transform`` filters forward and backward (``zero_phase``): z = B(F(x)), with
    F the causal filter y[k] = a y[k−1] + (1 − a) x[k−1] and B the same run
    backwards, w[k] = a w[k+1] + (1 − a) y[k+1]. B is inverted exactly by the
    two-tap FIR y[k] = (z[k−1] − a z[k]) / (1 − a), which leaves the forward
    pass y — the robot's signal — on every sample but a demonstration's first
    (kept as it was). The rest angle and the torque's move to the rotation
    centre are constant and linear, so they commute with the filter. With a
    causal ``transform`` filter the samples are returned as they are.

    Parameters
    ----------
    samples : pandas.DataFrame
        ``transform``'s samples (``demo_id``, ``t_s`` and :data:`CHANNELS`), each
        demonstration's rows in time order on the ``rate_hz`` grid.
    tau_s, rate_hz : float
        The filter's time constant, s, and the grid's rate, Hz
        (``transform.filter_tau_s``, ``transform.resample_hz``).
    zero_phase : bool
        ``transform.filter_mode == "zero_phase"``.
    """
    out = samples.copy()
    if not zero_phase:
        return out
    a = filter_coefficient(tau_s, rate_hz)
    first = out["demo_id"].ne(out["demo_id"].shift()).to_numpy()
    for name in CHANNELS:
        z = out[name].to_numpy()
        y = z.copy()
        y[1:] = (z[:-1] - a * z[1:]) / (1.0 - a)
        y[first] = z[first]
        out[name] = y
    return out


def watched_pushes(primitives: pd.DataFrame, samples: pd.DataFrame) -> pd.DataFrame:
    """The lingual pushes a detector watches: those of the pig-jaw demonstrations after
    each one's bone phase (phases 2 and 3 of Sec 6-3-1), in table order.

    The bone phase of a demonstration is its leading lingual pushes whose contour
    stiffens towards the goal (:func:`~toothpbd.learning.reaction.stiffening_ratio`
    ≥ 1, as the reaction model's ``bone_pushes``; a push too short to tell belongs
    to the phase it is in), read from the (zero-phase) samples of the analysis;
    without pig jaws every lingual push is watched.
    """
    lingual = primitives[primitives["side"] == "lingual"]
    pig = lingual[lingual["jaw"] == "pig"]
    if pig.empty:
        return lingual
    keep = []
    by_demo = {d: g for d, g in samples.groupby("demo_id", sort=False)}
    for demo, g in pig.groupby("demo_id", sort=False):
        s = by_demo[demo]
        prim = s["primitive"].to_numpy()
        in_bone = True
        for row in g.itertuples():
            if in_bone:
                ratio = stiffening_ratio(s[prim == row.index])
                if ratio is not None:   # too short to tell: the phase goes on as it was
                    in_bone = ratio >= 1.0
            keep.append(not in_bone)
    return pig[np.array(keep, dtype=bool)]


# ------------------------------------------------------------------ the detector


@dataclass(frozen=True)
class FallDetector:
    """Ultimate-strength detector on the robot's causally filtered signals.

    It fires on a watched push once (1) the push has reached its plastic region:
    a slope of the contour over ``probe_rad`` of angle that does not fall has fallen
    below ``plateau_fraction`` of the push's stiffest one (the plateau of Fig 5-2)
    while the torque still held within ``drop_fraction`` of its running maximum;
    (2) the torque, with a share of the filter's lag led back, has fallen
    ``drop_fraction`` below that maximum; (3) the angle has advanced
    ``min_advance_rad`` beyond where the maximum was: the tooth gives way while it
    is pushed further, not while it is held. The angle
    of (3) is read through the exact inverse of the causal filter (one sample late):
    the robot knows its own angle without the filter's lag, and through the lag a
    push that has stopped would still seem to advance for a few tenths of a second.

    Attributes
    ----------
    filter_tau_s : float
        Time constant of the causal filter its signals come through (Eq (4-7)), s.
    rate_hz : float
        Rate at which it reads them, Hz.
    drop_fraction : float
        Fall of the torque below its running maximum of the push that fires it.
    min_advance_rad : float
        Advance of the angle beyond where that maximum was, rad.
    lead_fraction : float
        Share β of the filter's lag τ led back: the torque read is
        q + β τ (q[k] − q[k−n]) / (n Δt).
    lead_samples : int
        n, the samples of that finite difference.
    plateau_fraction : float
        A slope below this fraction of the push's stiffest one is its plateau.
    probe_rad : float
        Angle step over which the contour's slope is read, rad.
    """

    filter_tau_s: float
    rate_hz: float
    drop_fraction: float
    min_advance_rad: float
    lead_fraction: float
    lead_samples: int
    plateau_fraction: float
    probe_rad: float

    def meta(self) -> dict:
        return {"kind": "fall_detector", "filter_tau_s": self.filter_tau_s,
                "rate_hz": self.rate_hz, "drop_fraction": self.drop_fraction,
                "min_advance_rad": self.min_advance_rad, "lead_fraction": self.lead_fraction,
                "lead_samples": self.lead_samples, "plateau_fraction": self.plateau_fraction,
                "probe_rad": self.probe_rad}

    def fire_time(self, t: np.ndarray, angle: np.ndarray, torque: np.ndarray) -> float | None:
        """First time (s) it fires on one lingual push given as causal signals from its
        start (angle in rad, + lingual; torque in Nm), or None; the push is watched
        while its angle is on the lingual side."""
        state = FallState.empty(self, 1)
        for k in range(len(t)):
            fire = fall_step(self, state, angle[k:k + 1], torque[k:k + 1],
                             np.array([angle[k] > 0.0]))
            if fire[0]:
                return float(t[k])
        return None


@dataclass
class FallState:
    """What :func:`fall_step` keeps, for ``n`` pushes at once (arrays of shape ``(n,)``).

    ``history``: the last ``lead_samples + 1`` torques and angles read,
    ``(lead_samples + 1, 2, n)``
    (a ring, ``count`` of them written); ``peak`` and ``at_peak``: the running
    maximum of the led torque in the push (Nm) and the angle there (rad);
    ``probe_angle``, ``probe_torque``: the last point the slope was read from (NaN:
    the push has not begun); ``stiffest``: the push's stiffest slope so far
    (Nm/rad); ``plateau``: the push has reached its plateau before its torque fell.
    """

    history: np.ndarray
    peak: np.ndarray
    at_peak: np.ndarray
    probe_angle: np.ndarray
    probe_torque: np.ndarray
    stiffest: np.ndarray
    plateau: np.ndarray
    count: int = 0

    @classmethod
    def empty(cls, det: FallDetector, n: int) -> FallState:
        z = np.zeros(n)
        return cls(np.zeros((det.lead_samples + 1, 2, n)), np.full(n, -np.inf), z.copy(),
                   np.full(n, np.nan), z.copy(), z.copy(), np.zeros(n, dtype=bool))


def fall_step(det: FallDetector, state: FallState, angle: np.ndarray, torque: np.ndarray,
              watching: np.ndarray) -> np.ndarray:
    """One sample of the robot's causally filtered angle (rad) and torque (Nm), shape
    ``(n,)``; which of the ``watching`` pushes (bool, ``(n,)``) the detector fires on now.

    Updates ``state`` in place; a push not watched forgets its running maximum and
    its plateau, so the next watched one begins afresh.
    """
    m = det.lead_samples + 1
    state.history[state.count % m] = (torque, angle)
    state.count += 1
    if state.count >= m:
        old_torque = state.history[state.count % m][0]
        gain = det.lead_fraction * det.filter_tau_s * det.rate_hz / det.lead_samples
        led = torque + gain * (torque - old_torque)
    else:
        led = torque
    if state.count >= 2:
        a = filter_coefficient(det.filter_tau_s, det.rate_hz)
        prev = state.history[(state.count - 2) % m][1]
        led_angle = (angle - a * prev) / (1.0 - a)
    else:
        led_angle = angle
    # the contour's slope over probe_rad, and the plateau (Fig 5-2)
    begin = watching & np.isnan(state.probe_angle)
    state.probe_angle = np.where(watching, np.where(begin, angle, state.probe_angle), np.nan)
    state.probe_torque = np.where(begin, torque, state.probe_torque)
    state.stiffest = np.where(watching & ~begin, state.stiffest, 0.0)
    state.plateau = watching & ~begin & state.plateau
    step = watching & (angle - state.probe_angle >= det.probe_rad)
    with np.errstate(invalid="ignore", divide="ignore"):
        local = (torque - state.probe_torque) / (angle - state.probe_angle)
    state.stiffest = np.where(step, np.maximum(state.stiffest, local), state.stiffest)
    # a step that does not fall and is flatter than the stiffest, read before the torque
    # has fallen: a falling step is the fall itself, not the plateau that comes before it
    holding = led >= (1.0 - det.drop_fraction) * state.peak
    state.plateau |= (step & holding & (state.stiffest > 0) & (local >= 0.0)
                      & (local < det.plateau_fraction * state.stiffest))
    state.probe_angle = np.where(step, angle, state.probe_angle)
    state.probe_torque = np.where(step, torque, state.probe_torque)
    # the running maximum of the push and the fall from it
    state.peak = np.where(watching, state.peak, -np.inf)
    new = watching & (led > state.peak)
    state.peak = np.where(new, led, state.peak)
    state.at_peak = np.where(new, led_angle, state.at_peak)
    return (watching & state.plateau
            & (led < (1.0 - det.drop_fraction) * state.peak)
            & (led_angle >= state.at_peak + det.min_advance_rad))


def calibrate_detector(cfg: LearnConfig, tau_s: float, rate_hz: float) -> FallDetector:
    """The detector of ``learn:`` for signals through the filter of time constant
    ``tau_s`` (s) at ``rate_hz`` (Hz)."""
    return FallDetector(tau_s, rate_hz, cfg.detector_drop_fraction,
                        cfg.detector_min_advance_rad, cfg.detector_lead_fraction,
                        cfg.detector_lead_samples, cfg.detector_plateau_fraction,
                        cfg.detector_probe_rad)


# ------------------------------------------------------ the thesis's detector


@dataclass(frozen=True)
class ThesisDetector:
    """The detector of Fig 6-11: a 2-component GMM on moved windows (Eq (6-1))."""

    gmm: GMM
    angle_scale: float
    torque_scale: float
    window: int
    threshold: float
    rate_hz: float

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
        A = sliding_window_view(a, w)
        T = sliding_window_view(tq, w)
        F = np.stack([(A[:, -1:] - A) / self.angle_scale, (T - T[:, -1:]) / self.torque_scale],
                     axis=-1)
        ll = self.gmm.log_pdf(F.reshape(-1, 2)).reshape(len(A), w)
        out[w - 1:] = ll.mean(axis=1)
        return out

    def fires(self, angle: np.ndarray, torque: np.ndarray) -> int | None:
        """Index of the first sample where the score exceeds the threshold, or None."""
        idx = np.flatnonzero(self.score(angle, torque) > self.threshold)
        return int(idx[0]) if len(idx) else None

    def fire_time(self, t: np.ndarray, angle: np.ndarray, torque: np.ndarray) -> float | None:
        """First time (s) it fires on the way out of one lingual push (the samples with
        a positive angle up to the largest one, as it was trained), or None."""
        t = np.asarray(t, dtype=np.float64)
        k = int(np.argmax(angle))
        out = np.flatnonzero(angle[: k + 1] > 0)
        if len(out) < self.window:
            return None
        i = self.fires(angle[out], torque[out])
        return float(t[out][i]) if i is not None else None

    def meta(self) -> dict:
        return {"kind": "thesis_detector", "angle_scale_rad": self.angle_scale,
                "torque_scale_Nm": self.torque_scale, "window": self.window,
                "threshold": self.threshold, "rate_hz": self.rate_hz,
                "features": ["(angle_last - angle)/angle_scale",
                             "(torque - torque_last)/torque_scale"]}


def learn_thesis_detector(segments, cfg: LearnConfig, seed: int, rate_hz: float
                          ) -> tuple[ThesisDetector, dict]:
    """Train the detector of Fig 6-11 on the lingual pushes whose torque drops before the
    goal (Fig 5-3): the windows of ``detector_window`` samples after the torque's peak.

    ``segments``: (primitive row, samples) pairs, as the robot sees them (:func:`robot_view`).
    """
    windows, peaks = [], 0
    for _p, s in segments:
        a, tq = lingual_outward(s)
        if len(a) < cfg.detector_context:
            continue
        k = int(np.argmax(tq))
        drop = tq[k] - tq[-1]
        if k >= len(tq) - 3 or drop < 0.05 * tq[k]:
            continue
        peaks += 1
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
    det = ThesisDetector(GMM(np.ones(1), np.zeros((1, 2)), np.eye(2)[None]), angle_scale,
                         torque_scale, cfg.detector_window, cfg.detector_threshold, rate_hz)
    X = np.vstack([det.features(a, t) for a, t in windows])
    gmm, fit = fit_gmm(X, 2, seed, reg_covar=cfg.reg_covar, n_init=cfg.n_init,
                       tol=1e-6, max_iter=1000, name="detector")
    det = ThesisDetector(gmm, angle_scale, torque_scale, cfg.detector_window,
                         cfg.detector_threshold, rate_hz)
    return det, {**fit.as_dict(), "training_windows": len(windows), "training_primitives": peaks}


# -------------------------------------------------------------------- scoring


def _match(fired: np.ndarray, truth: np.ndarray, tolerance: float) -> list[tuple[int, int]]:
    """Optimal one-to-one pairs (firing, crossing) within ``tolerance`` s (least total
    |Δt| among the largest matchings)."""
    if len(fired) == 0 or len(truth) == 0:
        return []
    d = np.abs(fired[:, None] - truth[None, :])
    cost = np.where(d <= tolerance, d, tolerance * len(fired) * len(truth) + 1.0)
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if d[r, c] <= tolerance]


def push_segments(view: pd.DataFrame, pushes: pd.DataFrame):
    """Yield (push, its samples as the robot sees them): from the push's start until the
    robot's angle stops growing.

    The analysis ends a push where the zero-phase angle turns back; the causal
    angle turns ``filter lag`` later, and the robot is still pushing out in
    between, so the samples run on into the next primitive up to the causal
    angle's largest value there.
    """
    by_demo = {d: g for d, g in view.groupby("demo_id", sort=True)}
    for p in pushes.itertuples(index=False):
        g = by_demo[p.demo_id]
        prim = g["primitive"].to_numpy()
        own = np.flatnonzero(prim == p.index)
        if len(own) < 5:
            continue
        nxt = np.flatnonzero(prim == p.index + 1)
        end = own[-1] + 1
        if len(nxt):
            a = g["ox_rad"].to_numpy()[nxt]
            end = nxt[0] + int(np.argmax(a)) + 1
        yield p, g.iloc[own[0]:end]


def score_detector(det, pushes, truths: dict[str, dict], tolerance_s: float) -> dict:
    """Precision, recall and delay of a detector on the watched lingual pushes.

    Each watched push (primitive row and its causal samples, :func:`push_segments`)
    gives the detector's first firing, if any. The truth is the rig's lingual
    ultimate-strength crossings (the first fall of the holding torque during an
    outward plastic push) from ``tolerance_s`` before a watched push's first
    sample to its last; firings and crossings of a demonstration are paired one to
    one within ``tolerance_s`` (:func:`_match`). The delay is the firing time minus
    its crossing's: > 0 late. Crossings outside the watched pushes (during the
    bone phase, or after the recording's analysed window) are counted apart.
    """
    fired: dict[str, list[float]] = {}
    spans: dict[str, list[tuple[float, float]]] = {}
    pushes_watched = 0
    for p, s in pushes:
        truth = truths.get(p.demo_id)
        if truth is None:
            continue
        pushes_watched += 1
        t = s["t_s"].to_numpy()
        spans.setdefault(p.demo_id, []).append((float(t[0]), float(t[-1])))
        t_fire = det.fire_time(s["t_s"].to_numpy(), s["ox_rad"].to_numpy(),
                               s["tx_Nm"].to_numpy())
        if t_fire is not None:
            fired.setdefault(p.demo_id, []).append(t_fire)
    tp = fp = fn = 0
    unwatched = 0
    delays: list[float] = []
    for demo, sp in spans.items():
        events = [e["t_s"] for e in truths[demo]["events"].get("ultimate_strength", [])
                  if e["side"] == "lingual"]
        inside = [e for e in events if any(a - tolerance_s <= e <= b for a, b in sp)]
        unwatched += len(events) - len(inside)
        f = np.array(sorted(fired.get(demo, [])))
        c = np.array(sorted(inside))
        pairs = _match(f, c, tolerance_s)
        tp += len(pairs)
        fp += len(f) - len(pairs)
        fn += len(c) - len(pairs)
        delays += [float(f[i] - c[j]) for i, j in pairs]
    precision = tp / (tp + fp) if tp + fp else float("nan")
    recall = tp / (tp + fn) if tp + fn else float("nan")
    return {"pushes_watched": pushes_watched, "true_positives": tp, "false_positives": fp,
            "false_negatives": fn, "precision": precision, "recall": recall,
            "median_delay_s": float(np.median(delays)) if delays else None,
            "delay_s_p25_p75": ([float(np.percentile(delays, 25)),
                                 float(np.percentile(delays, 75))] if delays else None),
            "crossings_not_watched": unwatched, "tolerance_s": tolerance_s}


# ------------------------------------------------------------------ files


def load_detector(path) -> FallDetector | ThesisDetector:
    """A detector written by ``learn_gmr``: ``<path>.json`` (its settings) and, for the
    thesis's, ``<path>.npz`` (its GMM)."""
    _arrays, m = load_model(path)
    if m.get("kind") == "fall_detector":
        return FallDetector(m["filter_tau_s"], m["rate_hz"], m["drop_fraction"],
                            m["min_advance_rad"], m["lead_fraction"], int(m["lead_samples"]),
                            m["plateau_fraction"], m["probe_rad"])
    gmm, m = load_gmm(path)
    return ThesisDetector(gmm, m["angle_scale_rad"], m["torque_scale_Nm"], m["window"],
                          m["threshold"], m["rate_hz"])


def split_demos(primitives: pd.DataFrame, train_fraction: float) -> tuple[list[str], list[str]]:
    """Training and held-out demonstrations, in demo order: the first ``train_fraction``
    (at least one) of the pig-jaw demonstrations (of all, without pig jaws) train the
    thesis's detector; both detectors are scored on the others."""
    pig = primitives[primitives["jaw"] == "pig"]
    demos = sorted((pig if not pig.empty else primitives)["demo_id"].unique())
    n_train = max(1, round(train_fraction * len(demos)))
    return demos[:n_train], demos[n_train:]
