"""Segmentation: primitives at direction changes and their onsets (Sec 4-3),
change points by binary segmentation with the CUSUM statistic (Eq (4-11),
Alg 1, the thesis baseline), slow-downs of the movement by a penalised
piecewise-linear segmentation (:mod:`toothpbd.analysis.pelt`, Fig 4-6) and
cracks, the abrupt releases of the reaction (Fig 4-7).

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
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from toothpbd.analysis.pelt import (
    Segments,
    bic_penalty,
    fit_segments,
    pelt_linear,
    pelt_linear_many,
)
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
    # runs of moving samples of one sign: [direction, first moving index, last moving index]
    s = sign[idx]
    turn = np.flatnonzero(s[1:] != s[:-1]) + 1
    firsts, lasts = np.r_[0, turn], np.r_[turn - 1, len(idx) - 1]
    runs = [[int(d), int(f), int(g)] for d, f, g in zip(s[firsts], idx[firsts], idx[lasts],
                                                       strict=True)]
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


def movement_onsets(angle: np.ndarray, velocity: np.ndarray, starts: list[int],
                    directions: list[int], tolerance: float, min_amplitude: float
                    ) -> list[int]:
    """Where each primitive's movement leaves the turning point (the onset, Fig 4-4).

    :func:`segment_primitives` starts a primitive where the filtered velocity
    exceeds ``min_speed``: early after a dwell (the zero-phase filter spreads
    the movement into it) and late on a slow start. Here the onset is the last
    sample at which ``direction · angle`` is within ``tolerance`` of its
    minimum, the turning point, searched from the filtered turning point (the
    last sample at or before the start where ``direction · velocity ≤ 0``) to
    where the angle has moved ``min_amplitude`` in the new direction.

    Parameters
    ----------
    angle : ndarray, shape (n,)
        The angle, rad, filtered only lightly (the onset's resolution).
    velocity : ndarray, shape (n,)
        The filtered angular velocity, rad/s.
    starts, directions : list of int
        The primitives' starts (sample indices) and directions (±1).
    tolerance : float
        Departure from the turning point that counts as moving, rad.
    min_amplitude : float
        Travel after which the movement has certainly started, rad.

    Returns
    -------
    list of int
        The onset of every primitive, sample index.
    """
    a = np.asarray(angle, dtype=np.float64)
    v = np.asarray(velocity, dtype=np.float64)
    n = len(a)
    onsets = []
    for s, d in zip(starts, directions, strict=True):
        back = np.flatnonzero(d * v[:s + 1] <= 0.0)
        lo = int(back[-1]) if len(back) else 0
        moved = np.flatnonzero(d * (a[s:] - a[s]) >= min_amplitude)
        hi = s + int(moved[0]) if len(moved) else n
        u = d * a[lo:hi]
        within = np.flatnonzero(u <= u.min() + tolerance)
        onsets.append(lo + int(within[-1]))
    return onsets


def slowdown(t: np.ndarray, angle: np.ndarray, direction: int, noise_sd: float,
             speed_ratio: float, min_speed: float, min_duration_s: float,
             min_size: int) -> int | None:
    """The slow-down onset of one outward movement (Fig 4-6), or None.

    The angle of the movement is segmented into lines over time (constant
    speeds) by :func:`~toothpbd.analysis.pelt.pelt_linear` with the BIC
    penalty for ``noise_sd``. A slow-down is a regime of the movement that goes
    on, still moving (speed ≥ ``min_speed``), for at least ``min_duration_s``
    at below ``speed_ratio`` of the fastest speed before it; its onset is where
    the speed first fell below that, i.e. the start of the transition into it.
    The stop at the goal (a deceleration through every speed, shorter than a
    slow regime) and the dwell after it are not slow-downs.

    Parameters
    ----------
    t, angle : ndarray, shape (n,)
        Time (s) and the unfiltered angle (rad) from the movement's onset to its stop.
    direction : int
        +1 or −1, the direction of the movement.

    Returns
    -------
    int or None
        Sample index (into ``t``) of the onset.
    """
    problem = _slowdown_problem(t, angle, direction, noise_sd, min_size)
    if problem is None:
        return None
    y, x, penalty = problem
    return _slowdown_onset(x, fit_segments(y, x, pelt_linear(y, x, penalty, min_size)),
                           speed_ratio, min_speed, min_duration_s)


def _solved_together(problems: list[tuple | None], min_size: int,
                     onset: Callable[[tuple, list], int | None]) -> list[int | None]:
    """``onset(problem, segments)`` of every segmentation ``problem`` (``(y, x, penalty,
    ...)``; None: none, so no onset), the segmentations solved together
    (:func:`~toothpbd.analysis.pelt.pelt_linear_many`)."""
    ends = iter(pelt_linear_many([q[:3] for q in problems if q is not None], min_size))
    return [None if q is None else onset(q, fit_segments(q[0], q[1], next(ends)))
            for q in problems]


def slowdown_onsets(movements: list[tuple[np.ndarray, np.ndarray, int]], noise_sd: float,
                    speed_ratio: float, min_speed: float, min_duration_s: float,
                    min_size: int) -> list[int | None]:
    """:func:`slowdown` of every ``(t, angle, direction)`` of ``movements``, their
    segmentations solved together (:func:`~toothpbd.analysis.pelt.pelt_linear_many`,
    the same segmentations as :func:`~toothpbd.analysis.pelt.pelt_linear`'s)."""
    return _solved_together(
        [_slowdown_problem(t, a, d, noise_sd, min_size) for t, a, d in movements], min_size,
        lambda p, segs: _slowdown_onset(p[1], segs, speed_ratio, min_speed, min_duration_s))


def _slowdown_problem(t: np.ndarray, angle: np.ndarray, direction: int, noise_sd: float,
                      min_size: int) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The segmentation :func:`slowdown` solves, as ``(y, x, penalty)``; None if too short."""
    if len(t) < 2 * min_size:
        return None
    x = np.asarray(t, dtype=np.float64) - t[0]
    y = direction * np.asarray(angle, dtype=np.float64)
    return y, x, bic_penalty(noise_sd, len(y))


def _slowdown_onset(x: np.ndarray, seg: Segments, speed_ratio: float, min_speed: float,
                    min_duration_s: float) -> int | None:
    """The slow-down onset of :func:`slowdown` from the lines ``seg`` of the movement."""
    fastest = -np.inf
    onset = None
    for a, b, speed in zip(seg.start, seg.end, seg.slope, strict=True):
        if speed < speed_ratio * fastest:
            onset = int(a) if onset is None else onset
            if speed < min_speed:
                return None
            if x[b - 1] - x[a] >= min_duration_s:
                return onset
        else:
            onset = None
        fastest = max(fastest, speed)
    return None


def detect_cracks(t: np.ndarray, reaction: np.ndarray, pushing: np.ndarray, threshold: float,
                  min_separation_s: float, lag: int = 1, trend_samples: int = 5
                  ) -> np.ndarray:
    """Abrupt releases of the unfiltered reaction (cracks, Fig 4-7), sample indices.

    A crack lowers the reaction within a sample while the tooth is pushed; a
    change of slope (bone contact, the hand stopping, the tooth giving way)
    does not change its level. With ``g = lag + 1`` (a step recorded through a
    wrench ``lag`` pose samples apart spreads over ``lag`` samples), the change
    ``D_k = y[k] − y[k − g]`` towards zero is compared with what each side's
    trend predicts, ``g`` times the median of the ``lag``-sample increments per
    sample over ``trend_samples · lag`` samples before the gap and after it. A
    kink falls between the two predictions, a release below both: the
    residual is the change towards zero beyond the larger prediction, in units
    of ``√2 σ`` with σ the noise of one sample (:func:`noise_sd` at ``lag``).
    Several recordings of the same reaction with independent noise (columns of
    ``reaction``, in the units and sign of the first) add their residuals,
    ``z = Σ z_c / √c``; the side of the push is the first column's sign.

    A crack is ``z`` beyond ``threshold`` while the reaction was pushed
    (``pushing[k − g]``) on a loaded tooth: the median of the first column over
    the ``trend_samples · lag`` samples before the gap and over those from
    ``k`` both above ``threshold σ`` on the side of the push (a release to
    nothing, such as the tooth coming out, and the reaction crossing zero at
    the rest position are not cracks); of detections closer than
    ``min_separation_s`` the strongest is kept.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time, s.
    reaction : ndarray, shape (n,) or (n, c)
        The unfiltered reaction at the recorded rate (e.g. T_x about the
        rotation centre and F_y scaled to it, Nm).
    pushing : ndarray of bool, shape (n,)
        The tooth is moved in the direction of the reaction.
    lag : int
        Pose samples per wrench sample, rounded up (≥ 1).
    trend_samples : int
        Wrench samples of each side's trend.

    Returns
    -------
    ndarray of int
        The first sample of every release.
    """
    ys = np.asarray(reaction, dtype=np.float64)
    ys = ys[:, None] if ys.ndim == 1 else ys
    n = len(ys)
    lag = max(1, int(lag))
    gap = lag + 1
    w = max(2, int(trend_samples)) * lag
    if n < 2 * w + gap + 2 * lag:
        return np.zeros(0, dtype=np.int64)
    k = np.arange(gap + w, n - w)
    side = np.sign(ys[k - gap, 0])
    z = np.zeros(len(k))
    sigmas = []
    for y in ys.T:
        sigma = noise_sd(y, lag) or 1e-12
        sigmas.append(sigma)
        per_sample = (y[lag:] - y[:-lag]) / lag
        trend = np.median(sliding_window_view(per_sample, w - lag + 1), axis=1)
        change = side * (y[k] - y[k - gap])
        expected = np.minimum(side * trend[k - gap - w] * gap, side * trend[k] * gap)
        z += (change - expected) / (math.sqrt(2.0) * sigma)
    z /= math.sqrt(ys.shape[1])
    level = np.median(sliding_window_view(ys[:, 0], w), axis=1)
    loaded = np.minimum(side * level[k - gap - w + 1], side * level[k]) > threshold * sigmas[0]
    found = (z < -threshold) & loaded & np.asarray(pushing, dtype=bool)[k - gap]
    cand = k[found]
    score = -z[found]
    picks: list[int] = []
    for i in cand[np.argsort(-score, kind="stable")]:
        if all(abs(t[i] - t[j]) >= min_separation_s for j in picks):
            picks.append(int(i))
    return np.sort(np.asarray(picks, dtype=np.int64) - gap + 1)


def noise_sd(y: np.ndarray, lag: int = 1) -> float:
    """Standard deviation of white noise on a smooth signal, from its second differences.

    ``1.4826 · MAD(y[k + lag] − 2 y[k] + y[k − lag]) / √6``
    (:func:`~toothpbd.analysis.preprocess.robust_spread`): the second
    difference of independent noise has variance 6σ², that of a smooth
    signal almost none. ``lag`` spans samples interpolated from one reading
    (a wrench slower than the pose), which are not independent.
    """
    y = np.asarray(y, dtype=np.float64)
    if len(y) < 2 * lag + 1:
        return 0.0
    return robust_spread(y[2 * lag:] - 2.0 * y[lag:-lag] + y[:-2 * lag]) / math.sqrt(6.0)



def plateau_onset(angle: np.ndarray, torque: np.ndarray, direction: int, noise_sd: float,
                  slope_ratio: float, min_span: float, min_advance: float,
                  min_size: int) -> int | None:
    """The onset of the reaction's plateau on one outward movement (Fig 4-6), or None.

    The torque beyond the rest position is segmented into lines over the angle
    by :func:`~toothpbd.analysis.pelt.pelt_linear` with the BIC penalty for the
    torque's ``noise_sd`` (the elastic rise, the bone's stiffening, the plateau
    are regimes of one piecewise-linear contour). The plateau starts with the
    first segment whose slope is below ``slope_ratio`` of the stiffest slope
    before it, where only segments spanning at least ``min_span`` rad count as
    the stiffest (a few samples at a bone contact or a stop give a slope of no
    extent); the angle must then still advance by ``min_advance`` rad (a
    plateau is felt while the tooth moves, not in the torque's settling once the
    hand has stopped). A dead zone at the rest position, before any stiff
    segment, is not a plateau.

    Parameters
    ----------
    angle, torque : ndarray, shape (n,)
        The unfiltered angle (rad) and torque (Nm, about the rotation centre) from
        the movement's onset to where it stops.
    direction : int
        +1 or −1, the direction of the movement.
    noise_sd : float
        Standard deviation of the torque's noise, Nm.
    min_size : int
        Fewest samples in a segment.

    Returns
    -------
    int or None
        Sample index (into ``angle``) of the onset.
    """
    problem = _plateau_problem(angle, torque, direction, noise_sd, min_size)
    if problem is None:
        return None
    y, x, penalty, first = problem
    return _plateau_onset(x, fit_segments(y, x, pelt_linear(y, x, penalty, min_size)), first,
                          slope_ratio, min_span, min_advance)


def plateau_onsets(movements: list[tuple[np.ndarray, np.ndarray, int]], noise_sd: float,
                   slope_ratio: float, min_span: float, min_advance: float,
                   min_size: int) -> list[int | None]:
    """:func:`plateau_onset` of every ``(angle, torque, direction)`` of ``movements``, their
    segmentations solved together (:func:`~toothpbd.analysis.pelt.pelt_linear_many`,
    the same segmentations as :func:`~toothpbd.analysis.pelt.pelt_linear`'s)."""
    return _solved_together(
        [_plateau_problem(a, tq, d, noise_sd, min_size) for a, tq, d in movements], min_size,
        lambda p, segs: _plateau_onset(p[1], segs, p[3], slope_ratio, min_span, min_advance))


def _plateau_problem(angle: np.ndarray, torque: np.ndarray, direction: int, noise_sd: float,
                     min_size: int) -> tuple[np.ndarray, np.ndarray, float, int] | None:
    """The segmentation :func:`plateau_onset` solves, as ``(y, x, penalty, first)`` with
    ``first`` the first sample beyond the rest position; None if too few are."""
    a = direction * np.asarray(angle, dtype=np.float64)
    tq = direction * np.asarray(torque, dtype=np.float64)
    out = np.flatnonzero(a > 0.0)
    if len(out) < 2 * min_size:
        return None
    first = int(out[0])
    x, y = a[first:], tq[first:]
    return y, x, bic_penalty(noise_sd, len(y)), first


def _plateau_onset(x: np.ndarray, seg: Segments, first: int, slope_ratio: float,
                   min_span: float, min_advance: float) -> int | None:
    """The plateau onset of :func:`plateau_onset` from the lines ``seg`` of the contour."""
    stiffest = 0.0
    for lo, hi, slope in zip(seg.start, seg.end, seg.slope, strict=True):
        if stiffest > 0.0 and slope < slope_ratio * stiffest:
            return first + int(lo) if x[-1] - x[lo] >= min_advance else None
        if x[hi - 1] - x[lo] >= min_span:
            stiffest = max(stiffest, slope)
    return None
