"""The ultimate-strength detector in the loop (Sec 6-3-1, Eq (6-1)) on the last window."""

from __future__ import annotations

import numpy as np

from toothpbd.learning.detector import Detector
from toothpbd.simulation.state import Window


class WindowScorer:
    """Mean log-likelihood of detector windows (Eq (6-1)) in closed form for 2-D GMMs:
    the same density as ``GMM.log_pdf``, without per-call factorisations."""

    def __init__(self, det: Detector) -> None:
        g = det.gmm
        self.det = det
        inv = np.linalg.inv(g.covariances)
        self.a, self.b, self.c = inv[:, 0, 0], inv[:, 0, 1], inv[:, 1, 1]
        self.mx, self.my = g.means[:, 0], g.means[:, 1]
        self.const = (np.log(g.weights) - 0.5 * np.log(np.linalg.det(g.covariances))
                      - np.log(2.0 * np.pi))

    def __call__(self, dth: np.ndarray, dtq: np.ndarray) -> np.ndarray:
        """``dth``, ``dtq``: scaled window features, shape (n, w); returns (n,)."""
        logs = []
        for k in range(len(self.const)):
            x = dth - self.mx[k]
            y = dtq - self.my[k]
            q = x * (self.a[k] * x + (2.0 * self.b[k]) * y) + self.c[k] * (y * y)
            logs.append(self.const[k] - 0.5 * q)
        if len(logs) == 2:
            top = np.maximum(logs[0], logs[1])
            total = np.exp(logs[0] - top) + np.exp(logs[1] - top)
        else:
            top = np.maximum.reduce(logs)
            total = sum(np.exp(v - top) for v in logs)
        return (top + np.log(total)).mean(axis=1)


def fires(det: Detector, scorer: WindowScorer | None, window: Window,
          candidates: np.ndarray) -> np.ndarray | None:
    """Trials among ``candidates`` (bool, shape ``(n,)``) whose window the detector
    scores above its threshold, shape ``(n,)``; None while the window is not yet full
    or there is no candidate.

    Features of each of the ``w`` samples: the angle's distance to the newest sample
    and the torque's change since it, over ``angle_scale`` and ``torque_scale``.
    """
    w = det.window
    if window.filled < w or not candidates.any():
        return None
    idx = np.flatnonzero(candidates)
    th, tq = window.th[:, idx].T, window.tq[:, idx].T
    last = (window.filled - 1) % w
    dth = (th[:, last:last + 1] - th) / det.angle_scale
    dtq = (tq - tq[:, last:last + 1]) / det.torque_scale
    if scorer is not None:
        score = scorer(dth, dtq)
    else:
        F = np.stack([dth, dtq], axis=-1).reshape(-1, 2)
        score = det.gmm.log_pdf(F).reshape(len(idx), w).mean(axis=1)
    fire = np.zeros(len(candidates), dtype=bool)
    fire[idx] = score > det.threshold
    return fire
