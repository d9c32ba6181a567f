"""The ultimate-strength detector (Fig 6-11, Eq (6-1)).

A 2-component GMM on windows of (angle, torque) around the torque's drop at the
end of lingual primitives, each moved so that its last point is at the origin;
a sliding window's mean log-likelihood above a threshold means the ultimate
strength has been passed. Trained on some demonstrations and scored on the
others against the rig's truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.lib.stride_tricks import sliding_window_view

from toothpbd.learning.gmr import GMM, ModelError, fit_gmm, load_gmm
from toothpbd.learning.params import LearnConfig
from toothpbd.learning.segments import lingual_outward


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



def load_detector(path) -> Detector:
    gmm, m = load_gmm(path)
    return Detector(gmm, m["angle_scale_rad"], m["torque_scale_Nm"], m["window"],
                    m["threshold"], m.get("rate_hz", 0.0))



def split_demos(primitives: pd.DataFrame, train_fraction: float) -> tuple[list[str], list[str]]:
    """Training and held-out demonstrations of the detector, in demo order.

    The detector learns from pig-jaw lingual primitives (the ones with a hard
    bone and a clear ultimate strength); with none, from every lingual one.
    The first ``train_fraction`` of the demonstrations (at least one) train it.
    """
    lingual = detector_primitives(primitives)
    demos = sorted(lingual["demo_id"].unique())
    n_train = max(1, round(train_fraction * len(demos)))
    return demos[:n_train], demos[n_train:]


def detector_primitives(primitives: pd.DataFrame) -> pd.DataFrame:
    """The primitives the detector learns from and is scored on (see :func:`split_demos`)."""
    lingual = primitives[(primitives["jaw"] == "pig") & (primitives["side"] == "lingual")]
    return lingual if not lingual.empty else primitives[primitives["side"] == "lingual"]
