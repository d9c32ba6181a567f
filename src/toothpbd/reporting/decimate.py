"""Decimation for display: fewer samples on screen, every extreme kept.

A page shows a 5-minute recording at 500 Hz in a plot a thousand pixels wide;
sending every sample would make the page tens of megabytes. The time axis is cut
into equal buckets and, per bucket, the samples holding each channel's minimum
and maximum are kept (the envelope every pixel column would show), together with
the first and last sample. Only the display is decimated: the analysis and every
number in the tables use all samples.
"""

from __future__ import annotations

import numpy as np


def minmax_indices(t: np.ndarray, values: np.ndarray, max_points: int) -> np.ndarray:
    """Indices of the samples to display.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Increasing time stamps, s.
    values : ndarray, shape (n, n_channels)
        The channels shown together (one panel); NaN is allowed.
    max_points : int
        At most this many indices are returned (at least ``2 n_channels + 2``).

    Returns
    -------
    ndarray of int, shape (m,), m <= max_points
        Sorted, unique; all of ``0 … n − 1`` when ``n <= max_points``. Otherwise
        ``(max_points − 2) // (2 n_channels)`` buckets of equal duration, and in
        each the argmin and argmax of every channel, plus the first and last sample.
    """
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float).reshape(len(t), -1)
    n, n_channels = values.shape
    if n <= max_points:
        return np.arange(n)
    n_buckets = max(1, (max_points - 2) // (2 * n_channels))
    edges = np.linspace(t[0], t[-1], n_buckets + 1)
    bucket = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, n_buckets - 1)
    starts = np.searchsorted(bucket, np.arange(n_buckets), side="left")
    ends = np.searchsorted(bucket, np.arange(n_buckets), side="right")
    nonempty = ends > starts
    starts, ends = starts[nonempty], ends[nonempty]
    keep = [np.array([0, n - 1])]
    for c in range(n_channels):
        v = values[:, c]
        lo = np.where(np.isnan(v), np.inf, v)
        hi = np.where(np.isnan(v), -np.inf, v)
        keep.append(starts + _segment_arg(lo, starts, ends, np.minimum))
        keep.append(starts + _segment_arg(hi, starts, ends, np.maximum))
    return np.unique(np.concatenate(keep))


def _segment_arg(v: np.ndarray, starts: np.ndarray, ends: np.ndarray, op) -> np.ndarray:
    """Offset within each segment ``starts[i]:ends[i]`` of its first extreme under ``op``."""
    extreme = op.reduceat(v, starts)
    seg = np.repeat(np.arange(len(starts)), ends - starts)
    hit = v[starts[0]:ends[-1]] == extreme[seg]
    pos = np.arange(starts[0], ends[-1])
    first = np.full(len(starts), -1)
    idx = np.flatnonzero(hit)
    # the first hit of each segment: hits are in order, so take the first per segment
    seg_of_hit = seg[idx]
    first_hit = np.r_[True, seg_of_hit[1:] != seg_of_hit[:-1]]
    first[seg_of_hit[first_hit]] = pos[idx[first_hit]]
    return first - starts
