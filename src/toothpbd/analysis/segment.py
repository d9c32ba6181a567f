"""Segmentation: primitives at direction changes (Sec 4-3), change points by
binary segmentation with the CUSUM statistic (Eq (4-11), Alg 1), crack detection
(Fig 4-7).

The CUSUM statistic of Eq (4-11) for a split after ``t`` of ``n`` samples is

    S_t = sqrt(t (n − t) / n) · |mean(y[:t]) − mean(y[t:])|

(the two square-root weights of Eq (4-11) multiplied out), and ``S_t²`` is the
reduction of the sum of squared deviations from the segment means — the
"l2" gain of binary segmentation (``ruptures.costs.CostL2``). Every pass here
is O(n) with prefix sums.

Eq (4-11) also divides by the segment mean, which is a constant within a
segment (it does not move the best split) but is unstable for angles that
oscillate about zero; the scores compared across segments in Alg 1's last step
are divided by the standard deviation of the whole signal instead.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from toothpbd.analysis.preprocess import robust_spread


def _best_split(s: np.ndarray, start: int, end: int, min_size: int) -> int | None:
    """The split of ``y[start:end]`` with the largest CUSUM statistic, or None.

    Candidates are ``start + min_size … end − min_size``; among equal statistics
    the largest index wins (as in ``ruptures.Binseg.single_bkp``). ``s`` holds the
    prefix sums of the signal with a leading zero, shape (n + 1,).
    """
    first, last = start + min_size, end - min_size
    if first > last:
        return None
    ks = np.arange(first, last + 1)
    nl = (ks - start).astype(np.float64)
    nr = (end - ks).astype(np.float64)
    left = s[ks] - s[start]
    total = s[end] - s[start]
    right = total - left
    # S_t² = Σ_L²/n_L + Σ_R²/n_R − Σ²/n  (= t(n−t)/n (m_L − m_R)²)
    gain = left * left / nl + right * right / nr - total * total / (end - start)
    i = len(gain) - 1 - int(np.argmax(gain[::-1] == gain.max()))
    return int(ks[i])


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

    Splits every current segment once per pass, for
    ``ceil(log2(splits_per_primitive · n_primitives + 1))`` passes (≥ 80 points
    in 7 passes for 20 primitives). The split is the CUSUM maximum among the
    points the sparse condition admits: those at least ``min_distance`` samples
    (and at least 2) from every existing point, i.e. from the segment's ends. A
    segment too short to hold one is not split. (Taking the maximum first and
    then dropping it when it is too close, as Alg 1 reads literally, leaves a
    segment whose maximum sits near one of its ends unsplit for good, however
    long it is and whatever change it holds; on noise the CUSUM maximum often
    sits near an end.) Each pass is therefore ``ruptures.Binseg(model="l2", min_size=max(2,
    min_distance), jump=1).single_bkp`` on every segment. Each interior point is
    then scored in the interval between its neighbours, and the points whose
    score exceeds both neighbours' are the change points.

    Parameters
    ----------
    y : ndarray, shape (n,)
        The signal.
    n_primitives : int
        Number of primitives in the signal; sets the number of passes.
    min_distance : int
        The sparse condition, in samples.
    splits_per_primitive : int
        Points sought per primitive (4 in Sec 4-4).

    Returns
    -------
    ChangePoints
        ``candidates`` (sample indices, sorted), their ``scores`` (divided by
        the signal's standard deviation) and the final ``points``.

    Notes
    -----
    The number of passes is fixed, so a change that binary segmentation reaches
    only deeper than that is not among the points, and unbalanced splits leave
    fewer than ``splits_per_primitive · n_primitives`` points; of two changes
    that are neighbours among the points only the higher-scored one is final.
    """
    y = np.asarray(y, dtype=np.float64)
    n = len(y)
    s = np.concatenate([[0.0], np.cumsum(y)])
    target = max(1, splits_per_primitive * max(n_primitives, 1))
    passes = max(1, math.ceil(math.log2(target + 1)))
    min_size = max(2, min_distance)
    p = [0, n]
    for _ in range(passes):
        new = [k for start, end in itertools.pairwise(p)
               if (k := _best_split(s, start, end, min_size)) is not None]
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
        mean_l = (s[k] - s[lo]) / t
        mean_r = (s[hi] - s[k]) / (m - t)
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
