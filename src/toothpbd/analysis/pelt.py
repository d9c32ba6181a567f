"""Penalised multiple change points of a piecewise-linear relation (PELT, Sec 4-4).

The regimes of the movement (a constant angular speed: a line of the angle over
time) and of the reaction (a line of the torque over the angle) are segments
of a piecewise-linear fit. :func:`pelt_linear` finds the segmentation
``0 = τ_0 < τ_1 < … < τ_K = n`` that minimises

    Σ_k C(τ_{k−1}, τ_k) + β K,   C(a, b) = min_{c, d} Σ_{a ≤ i < b} (y_i − c − d x_i)²

exactly (optimal partitioning with the pruning of Killick et al., 2012, "PELT"),
with every segment at least ``min_size`` samples long. ``C`` is the cost of
``ruptures.costs.CostLinear`` with the covariates ``[x, 1]``; with prefix sums
of ``x, y, x², xy, y²`` it costs O(1) per segment, so the search is O(n) per
kept candidate instead of a least-squares solve per candidate and end.

The penalty follows Schwarz's rule (BIC): a change adds two line coefficients
and a change location, i.e. three parameters, each worth ``σ² ln n`` of
squared error for Gaussian noise of standard deviation σ (:func:`bic_penalty`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: parameters a change adds to a piecewise-linear fit: two line coefficients and a location
PARAMETERS_PER_CHANGE = 3
#: up to this many samples every segment cost is computed at once, without pruning
DENSE_MAX = 600


def bic_penalty(noise_sd: float, n: int) -> float:
    """Schwarz's penalty per change, ``3 σ² ln n``, in units of squared ``y``.

    Parameters
    ----------
    noise_sd : float
        Standard deviation σ of the noise about the piecewise-linear signal.
    n : int
        Number of samples segmented.
    """
    return PARAMETERS_PER_CHANGE * noise_sd * noise_sd * math.log(max(n, 2))


@dataclass(frozen=True)
class _Sums:
    """Prefix sums (leading zero, shape (n + 1,)) of the centred x, y and their products."""

    x: np.ndarray
    y: np.ndarray
    xx: np.ndarray
    xy: np.ndarray
    yy: np.ndarray

    @classmethod
    def of(cls, x: np.ndarray, y: np.ndarray) -> _Sums:
        xc, yc = x - x.mean(), y - y.mean()

        def c(a: np.ndarray) -> np.ndarray:
            return np.concatenate([[0.0], np.cumsum(a)])

        return cls(c(xc), c(yc), c(xc * xc), c(xc * yc), c(yc * yc))

    def cost(self, a, b) -> np.ndarray:
        """Residual sum of squares of the least-squares line on ``[a, b)`` (broadcasts)."""
        m = np.asarray(b - a, dtype=np.float64)
        sx, sy = self.x[b] - self.x[a], self.y[b] - self.y[a]
        return _rss(m, sx, sy, np.asarray(self.xx[b] - self.xx[a]),
                    np.asarray(self.xy[b] - self.xy[a]), np.asarray(self.yy[b] - self.yy[a]),
                    self.xx[b])

    def costs_to(self, starts: np.ndarray, t0: int, t1: int) -> np.ndarray:
        """:meth:`cost` of ``[s, t)`` for every ``s`` of ``starts`` and ``t0 ≤ t < t1``,
        shape (..., len(starts), t1 − t0), on sums stacked along leading axes (each field
        shape (..., n + 1)); the entries with ``t ≤ s`` are not costs (finite, unused)."""
        def d(v: np.ndarray) -> np.ndarray:
            return v[..., None, t0:t1] - v[..., starts, None]

        m = np.maximum(np.arange(t0, t1)[None, :] - starts[:, None], 1).astype(np.float64)
        return _rss(m, d(self.x), d(self.y), d(self.xx), d(self.xy), d(self.yy),
                    self.xx[..., None, t0:t1])


def _rss(m, sx, sy, sxx, sxy, syy, xx_end) -> np.ndarray:
    """Residual sum of squares of a least-squares line from the segment's length ``m`` and
    its sums of the centred ``x, y, x², xy, y²`` (``xx_end``: the prefix sum of ``x²`` at
    its end, the scale of a flat ``x``); ``sxx``, ``sxy`` and ``syy`` are overwritten.

    ``cyy − cxy² / cxx`` with ``cxx = sxx − sx²/m`` etc., and ``cyy`` where ``cxx`` is
    not above ``1e-300`` of the scale (a flat ``x``), at least 0.
    """
    cxx = np.subtract(sxx, sx * sx / m, out=sxx)
    cxy = np.subtract(sxy, sx * sy / m, out=sxy)
    cyy = np.subtract(syy, sy * sy / m, out=syy)
    flat = cxx <= 1e-300 * np.maximum(1.0, np.abs(xx_end))
    q = np.multiply(cxy, cxy, out=cxy)
    if flat.any():
        cxx = np.where(flat, 1.0, cxx)
        q /= cxx
        q[np.broadcast_to(flat, q.shape)] = 0.0
    else:
        q /= cxx
    rss = np.subtract(cyy, q, out=cyy)
    return np.maximum(rss, 0.0, out=rss)


def pelt_linear(y: np.ndarray, x: np.ndarray, penalty: float, min_size: int = 3) -> list[int]:
    """Optimal piecewise-linear segmentation of ``y`` on ``x`` under a penalty per change.

    Parameters
    ----------
    y, x : ndarray, shape (n,)
        Response and covariate (e.g. angle and time, or torque and angle).
    penalty : float
        β, added per change, in units of squared ``y`` (:func:`bic_penalty`).
    min_size : int
        Fewest samples in a segment (≥ 2; 3 or more leaves a residual).

    Returns
    -------
    list of int
        The ends of the segments, sorted, the last one ``n`` (the convention of
        ``ruptures``: ``ruptures.Pelt(model="linear", min_size=min_size,
        jump=1).fit(np.column_stack([y, x, np.ones(n)])).predict(penalty)``
        returns the same segmentation wherever its pruning keeps the optimum; it
        prunes a candidate as soon as it is beaten, which can lose the optimum when
        ``min_size`` > 1).

    Notes
    -----
    Up to :data:`DENSE_MAX` samples, every segment cost is computed at once and
    the recursion runs without pruning. Beyond, the ends are computed in blocks
    of ``min_size``: the best last change of an end ``t`` lies at or before
    ``t − min_size``, so a block's ends depend only on earlier blocks. A
    candidate ``s`` with ``F(s) + C(s, t) > F(t)`` is dropped for every end
    from ``t + min_size`` on (from there a split at ``t`` is always at least as
    good, since ``C(s, u) ≥ C(s, t) + C(t, u)``); ties go to the earliest
    change.
    """
    y = np.asarray(y, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    n = len(y)
    m = max(2, int(min_size))
    if n < 2 * m:
        return [n]
    sums = _Sums.of(x, y)
    if n <= DENSE_MAX:
        return _backtrack(*_optimal_partitioning(sums, n, penalty, m), n)
    f = np.full(n + 1, np.inf)
    f[0] = -penalty
    last = np.zeros(n + 1, dtype=np.int64)
    never = np.iinfo(np.int64).max
    cand = np.zeros(0, dtype=np.int64)
    expiry = np.zeros(0, dtype=np.int64)
    for start in range(m, n + 1, m):
        ends = np.arange(start, min(start + m, n + 1))
        fresh = np.arange(start - m, start)
        fresh = fresh[(fresh == 0) | (fresh >= m)]
        cand = np.concatenate([cand, fresh])
        expiry = np.concatenate([expiry, np.full(len(fresh), never)])
        allowed = (cand[:, None] <= ends[None, :] - m) & (ends[None, :] < expiry[:, None])
        fit = f[cand][:, None] + sums.cost(cand[:, None], ends[None, :])
        value = np.where(allowed, fit + penalty, np.inf)
        best = np.argmin(value, axis=0)
        f[ends] = value[best, np.arange(len(ends))]
        last[ends] = cand[best]
        beaten = allowed & (fit > f[ends][None, :])
        first_beaten = np.where(beaten, ends[None, :] + m, never).min(axis=1)
        expiry = np.minimum(expiry, first_beaten)
        keep = expiry > start + m
        cand, expiry = cand[keep], expiry[keep]
    return _backtrack(f, last, n)


def _optimal_partitioning(sums: _Sums, n: int, penalty: float, m: int
                          ) -> tuple[np.ndarray, np.ndarray]:
    """The same recursion without pruning, every segment cost computed at once
    (O(n²) memory): faster than the pruned search for a few hundred samples."""
    ends = np.arange(n + 1)
    starts = ends[((ends == 0) | (ends >= m)) & (ends <= n - m)]
    cost = sums.cost(starts[:, None], np.maximum(ends[None, :], starts[:, None] + 1))
    f = np.full(n + 1, np.inf)
    f[0] = -penalty
    last = np.zeros(n + 1, dtype=np.int64)
    for t in range(m, n + 1):
        k = int(np.searchsorted(starts, t - m, side="right"))
        s = starts[:k]
        value = f[s] + cost[:k, t]
        j = int(np.argmin(value))
        f[t] = value[j] + penalty
        last[t] = s[j]
    return f, last


#: ends whose segment costs are computed at once in :func:`pelt_linear_many`
COST_CHUNK = 24


def pelt_linear_many(problems: list[tuple[np.ndarray, np.ndarray, float]], min_size: int = 3
                     ) -> list[list[int]]:
    """:func:`pelt_linear` of every ``(y, x, penalty)`` of ``problems``, solved together.

    The problems of at most :data:`DENSE_MAX` samples share one recursion, that of
    :func:`_optimal_partitioning`: their prefix sums are stacked (padded to the
    longest), and the ends are taken in blocks of ``min_size`` (the best last change
    of an end ``t`` lies at or before ``t − min_size``, so a block's ends depend only
    on earlier blocks), every problem and every end of a block at once; the segment
    costs are computed for :data:`COST_CHUNK` ends at a time. Each optimum is built
    from the same prefix sums by the same floating-point operations as in
    :func:`pelt_linear`, and ties go to the earliest change in both, so the
    segmentations are identical. Longer problems go to :func:`pelt_linear`.

    Parameters
    ----------
    problems : list of (ndarray, ndarray, float)
        Response ``y`` and covariate ``x`` (each shape (n_i,)) and the penalty β per
        change of every problem.
    min_size : int
        Fewest samples in a segment.

    Returns
    -------
    list of list of int
        The ends of the segments of every problem, as :func:`pelt_linear` returns them.
    """
    m = max(2, int(min_size))
    out: list[list[int]] = [[]] * len(problems)
    dense = []
    for i, (y, x, penalty) in enumerate(problems):
        y = np.asarray(y, dtype=np.float64)
        if 2 * m <= len(y) <= DENSE_MAX:
            dense.append((i, _Sums.of(np.asarray(x, dtype=np.float64), y), len(y),
                          float(penalty)))
        else:
            out[i] = pelt_linear(y, x, penalty, m)
    if dense:
        for (i, *_), ends in zip(dense, _partition_many(dense, m), strict=True):
            out[i] = ends
    return out


def _partition_many(dense: list[tuple[int, _Sums, int, float]], m: int) -> list[list[int]]:
    """:func:`_optimal_partitioning` and :func:`_backtrack` of every ``(index, sums, n,
    penalty)`` of ``dense``, the problems stacked along a leading axis."""
    ns = np.array([d[2] for d in dense])
    penalty = np.array([d[3] for d in dense])
    big = int(ns.max())
    ends = np.arange(big + 1)
    starts = ends[((ends == 0) | (ends >= m)) & (ends <= big - m)]

    def stack(name: str) -> np.ndarray:
        # prefix sums padded with their last value; the costs past a problem's end are unused
        return np.stack([np.pad(getattr(d[1], name), (0, big - d[2]), mode="edge")
                         for d in dense])

    sums = _Sums(*(stack(k) for k in ("x", "y", "xx", "xy", "yy")))
    f = np.full((len(dense), big + 1), np.inf)
    f[:, 0] = -penalty
    # F at the starts (columns as in ``starts``), filled as the recursion reaches them
    f_starts = np.full((len(dense), len(starts)), np.inf)
    f_starts[:, 0] = -penalty
    column = np.searchsorted(starts, ends)
    last = np.zeros((len(dense), big + 1), dtype=np.int64)
    chunk = max(m, COST_CHUNK - COST_CHUNK % m)
    for c0 in range(m, big + 1, chunk):
        c1 = min(c0 + chunk, big + 1)
        kc = int(np.searchsorted(starts, c1 - 1 - m, side="right"))
        cost = sums.costs_to(starts[:kc], c0, c1)
        for first in range(c0, c1, m):
            block = np.arange(first, min(first + m, c1))
            k = int(np.searchsorted(starts, block[-1] - m, side="right"))
            s = starts[:k]
            value = f_starts[:, :k, None] + cost[:, :k, first - c0:first - c0 + len(block)]
            value[:, s[:, None] > block[None, :] - m] = np.inf
            j = np.argmin(value, axis=1)
            f[:, block] = value.min(axis=1) + penalty[:, None]
            last[:, block] = s[j]
            is_start = starts[np.minimum(column[block], len(starts) - 1)] == block
            f_starts[:, column[block[is_start]]] = f[:, block[is_start]]
    return [_backtrack(f[r], last[r], int(ns[r])) for r in range(len(dense))]


def _backtrack(f: np.ndarray, last: np.ndarray, n: int) -> list[int]:
    out = [n]
    k = n
    while last[k] > 0:
        k = int(last[k])
        out.append(k)
    return sorted(out)


@dataclass(frozen=True)
class Segments:
    """The least-squares lines of a segmentation (from :func:`fit_segments`).

    ``start``/``end`` are sample indices (end exclusive), ``slope`` and
    ``intercept`` the line ``y = intercept + slope · x`` on each, shape (K,).
    """

    start: np.ndarray
    end: np.ndarray
    slope: np.ndarray
    intercept: np.ndarray


def fit_segments(y: np.ndarray, x: np.ndarray, ends: list[int]) -> Segments:
    """The least-squares line of ``y`` on ``x`` on every segment ending at ``ends``."""
    y = np.asarray(y, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    b = np.asarray(ends, dtype=np.int64)
    a = np.concatenate([[0], b[:-1]])
    slope = np.empty(len(b))
    intercept = np.empty(len(b))
    for i, (lo, hi) in enumerate(zip(a, b, strict=True)):
        xs, ys = x[lo:hi], y[lo:hi]
        xm, ym = xs.mean(), ys.mean()
        sxx = float(np.sum((xs - xm) ** 2))
        slope[i] = float(np.sum((xs - xm) * (ys - ym))) / sxx if sxx > 0 else 0.0
        intercept[i] = ym - slope[i] * xm
    return Segments(a, b, slope, intercept)
