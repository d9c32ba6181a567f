"""Segmentation: primitives at direction changes (Sec 4-3), CUSUM binary
segmentation and change points (Eq (4-11), Alg 1), crack detection (Fig 4-7).

The CUSUM statistic of Eq (4-11) for a split after ``t`` of ``n`` samples is

    S_t = sqrt(t (n − t) / n) · |mean(y[:t]) − mean(y[t:])|

(the two square-root weights of Eq (4-11) multiplied out), and ``S_t²`` is the
reduction of the sum of squared deviations from the segment means — the
"l2" gain of binary segmentation. Every pass here is O(n) with prefix sums.

Eq (4-11) also divides by the segment mean, which is a constant within a
segment (it does not move the best split) but is unstable for angles that
oscillate about zero; the scores compared across segments in Alg 1's last step
are divided by the standard deviation of the whole signal instead.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass

import numpy as np

from toothpbd.analysis.preprocess import robust_spread


def _prefix(signal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y = np.asarray(signal, dtype=np.float64)
    if y.ndim == 1:
        y = y[:, None]
    zero = np.zeros((1, y.shape[1]))
    return np.vstack([zero, np.cumsum(y, axis=0)]), np.vstack([zero, np.cumsum(y * y, axis=0)])


def cusum_statistic(y: np.ndarray) -> np.ndarray:
    """``S_t`` for every split t = 1 … n−1 of a 1-D signal, shape (n − 1,) (Eq (4-11))."""
    y = np.asarray(y, dtype=np.float64)
    n = len(y)
    t = np.arange(1, n, dtype=np.float64)
    c = np.cumsum(y)[:-1]
    total = c[-1] + y[-1] if n else 0.0
    mean_l = c / t
    mean_r = (total - c) / (n - t)
    return np.sqrt(t * (n - t) / n) * np.abs(mean_l - mean_r)


def _best_split(S: np.ndarray, start: int, end: int, min_size: int, jump: int
                ) -> tuple[int | None, float]:
    """Best l2 split of [start, end) on ruptures' grid: candidates start, start+jump, …

    ``S`` holds the prefix sums of the signal, shape (n + 1, d).
    """
    first = start + max(min_size, 0)
    first = start + ((first - start + jump - 1) // jump) * jump
    last = end - min_size
    if first > last:
        return None, 0.0
    ks = np.arange(first, last + 1, jump)
    n = end - start
    nl = (ks - start).astype(np.float64)
    nr = (end - ks).astype(np.float64)
    if S.shape[1] == 1:
        s = S[:, 0]
        left = s[ks] - s[start]
        total = s[end] - s[start]
        right = total - left
        # gain = Σ_L²/n_L + Σ_R²/n_R − Σ²/n  (= t(n−t)/n (m_L − m_R)²)
        gain = left * left / nl + right * right / nr - total * total / n
    else:
        left = S[ks] - S[start]
        total = S[end] - S[start]
        right = total - left
        gain = (left**2 / nl[:, None] + right**2 / nr[:, None] - total**2 / n).sum(axis=1)
    best = gain.max()
    # ruptures takes max((gain, bkp)): among equal gains the largest bkp
    i = len(gain) - 1 - int(np.argmax(gain[::-1] == best))
    return int(ks[i]), float(best)


def binseg_l2(signal: np.ndarray, n_bkps: int, min_size: int = 2, jump: int = 1) -> list[int]:
    """Greedy binary segmentation with the l2 cost, as ``ruptures.Binseg(model="l2")``.

    Each step splits, among all current segments, the one whose best split has
    the largest gain (the leftmost segment among equal gains). Returns the
    sorted breakpoints followed by ``n_samples``, like ruptures'
    ``predict(n_bkps=...)``. Each step evaluates only the two new segments, in
    O(segment length) with prefix sums, and keeps the candidates in a heap.

    Parameters
    ----------
    signal : ndarray, shape (n,) or (n, d)
    n_bkps : int
    min_size, jump : int
        Minimum segment length and grid step, as in ruptures.
    """
    S, _ = _prefix(signal)
    n = S.shape[0] - 1
    heap: list[tuple[float, int, int, int]] = []

    def push(start: int, end: int) -> None:
        k, g = _best_split(S, start, end, min_size, jump)
        if k is not None:
            heapq.heappush(heap, (-g, start, end, k))

    push(0, n)
    bkps = [n]
    while len(bkps) - 1 < n_bkps and heap:
        _, start, end, k = heapq.heappop(heap)
        bkps.append(k)
        push(start, k)
        push(k, end)
    return sorted(bkps)


@dataclass(frozen=True)
class ChangePoints:
    """Result of :func:`change_points` (Alg 1)."""

    candidates: np.ndarray
    scores: np.ndarray
    points: np.ndarray
    passes: int


def change_points(y: np.ndarray, n_primitives: int, min_distance: int,
                  splits_per_primitive: int = 4) -> ChangePoints:
    """Change points of a (filtered) position or angle signal by Alg 1.

    Splits every current segment once per pass at its CUSUM maximum, for
    ``ceil(log2(splits_per_primitive · n_primitives))`` passes (≥ 80 points in
    7 passes for 20 primitives); a split closer than ``min_distance`` samples
    to an existing point is not added (the sparse condition). Each interior
    point is then scored in the interval between its neighbours, and the points
    whose score exceeds both neighbours' are the change points.

    Returns
    -------
    ChangePoints
        ``candidates`` (sample indices, sorted), their ``scores`` (divided by
        the signal's standard deviation) and the final ``points``.
    """
    y = np.asarray(y, dtype=np.float64)
    n = len(y)
    S, _ = _prefix(y)
    target = max(1, splits_per_primitive * max(n_primitives, 1))
    passes = max(1, math.ceil(math.log2(target + 1)))
    p = [0, n]
    for _ in range(passes):
        new = []
        for start, end in itertools.pairwise(p):
            k, _ = _best_split(S, start, end, 2, 1)
            if k is None:
                continue
            if min(abs(k - q) for q in p) >= min_distance:
                new.append(k)
        if not new:
            break
        p = sorted(p + new)
    scale = float(np.std(y)) or 1.0
    cand = np.asarray(p[1:-1], dtype=np.int64)
    scores = np.empty(len(cand))
    for i, k in enumerate(cand):
        lo, hi = p[i], p[i + 2]
        m = hi - lo
        t = k - lo
        mean_l = (S[k, 0] - S[lo, 0]) / t
        mean_r = (S[hi, 0] - S[k, 0]) / (m - t)
        scores[i] = math.sqrt(t * (m - t) / m) * abs(mean_l - mean_r) / scale
    left = np.concatenate([[-np.inf], scores[:-1]])
    right = np.concatenate([scores[1:], [-np.inf]])
    final = cand[(scores > left) & (scores > right)]
    return ChangePoints(cand, scores, final, passes)


@dataclass(frozen=True)
class Primitive:
    """A movement primitive between two direction changes (Sec 4-3)."""

    start: int
    end: int
    direction: int


def segment_primitives(angle: np.ndarray, velocity: np.ndarray, min_speed: float,
                       min_amplitude: float) -> list[Primitive]:
    """Primitives at the direction changes of ``angle`` (Fig 4-4).

    The movement is "moving" where ``|velocity| > min_speed``; runs of the same
    sign belong to one primitive (a pause does not split it). A primitive
    starts where the angle starts moving in a new direction (the red crosses of
    Fig 4-4) and ends where the next one starts; a run whose angle changes by
    less than ``min_amplitude`` is merged into its neighbours.

    Returns
    -------
    list of Primitive
        ``start``/``end`` are sample indices (end exclusive); ``direction`` is
        +1 (towards lingual, increasing angle) or −1.
    """
    v = np.asarray(velocity, dtype=np.float64)
    a = np.asarray(angle, dtype=np.float64)
    sign = np.where(v > min_speed, 1, np.where(v < -min_speed, -1, 0))
    idx = np.flatnonzero(sign != 0)
    if len(idx) == 0:
        return []
    runs: list[list[int]] = []  # [direction, first moving index, last moving index]
    for i in idx:
        if runs and runs[-1][0] == sign[i]:
            runs[-1][2] = i
        else:
            runs.append([int(sign[i]), int(i), int(i)])
    # drop runs whose travel is too small (tremor, a hesitation), then re-merge
    kept: list[list[int]] = []
    for r in runs:
        travel = abs(a[r[2]] - a[r[1]])
        if travel < min_amplitude:
            continue
        if kept and kept[-1][0] == r[0]:
            kept[-1][2] = r[2]
        else:
            kept.append(r)
    prims = []
    for i, r in enumerate(kept):
        end = kept[i + 1][1] if i + 1 < len(kept) else len(a)
        prims.append(Primitive(r[1], end, r[0]))
    return prims


def detect_cracks(t: np.ndarray, force: np.ndarray, moving_out: np.ndarray, threshold: float,
                  min_separation_s: float, half_window: int = 5) -> np.ndarray:
    """Abrupt releases of an unfiltered force signal (cracks, Fig 4-7).

    A crack changes the force within a sample, towards zero, while the tooth
    is pushed outward; rocking changes it smoothly (even where the slope
    changes, e.g. at bone contact). Each step ``d_k = F[k] − F[k−1]`` is
    compared with the local trend, the median of the ``half_window`` steps on
    either side; the residual, in units of its robust spread
    (:func:`~toothpbd.analysis.preprocess.robust_spread`, 1.4826 · MAD),
    marks a crack where it exceeds ``threshold``, the step goes towards zero
    and ``moving_out[k]`` holds. Detections closer than ``min_separation_s``
    keep the strongest.

    Returns
    -------
    ndarray of int
        Sample indices of the detected cracks (the first sample after the step).
    """
    f = np.asarray(force, dtype=np.float64)
    n = len(f)
    w = half_window
    if n <= 2 * w + 2:
        return np.zeros(0, dtype=np.int64)
    d = np.diff(f)
    from numpy.lib.stride_tricks import sliding_window_view

    win = sliding_window_view(np.pad(d, w, mode="edge"), 2 * w + 1)
    neighbours = np.delete(win, w, axis=1)
    resid = d - np.median(neighbours, axis=1)
    spread = robust_spread(resid) or 1e-12
    z = np.abs(resid) / spread
    towards_zero = np.sign(d) == -np.sign(f[:-1])
    cand = np.flatnonzero((z > threshold) & towards_zero & np.asarray(moving_out)[1:])
    picks: list[int] = []
    for i in cand[np.argsort(-z[cand], kind="stable")]:
        if all(abs(t[i + 1] - t[j + 1]) >= min_separation_s for j in picks):
            picks.append(int(i))
    return np.sort(np.asarray(picks, dtype=np.int64) + 1)
