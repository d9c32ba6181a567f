"""Distances between a reproduced and a demonstrated trajectory (LASA benchmark).

- RMSE: root mean square of the Euclidean distance between time-corresponding
  points.
- Swept error area (SEA): the area swept between the two curves, summed over
  the quadrilaterals of consecutive corresponding points (each split into two
  triangles).
- DTW: dynamic-time-warping distance (Euclidean point cost, sum along the best
  monotone alignment), O(n·m) with a vectorised anti-diagonal-free row sweep.
"""

from __future__ import annotations

import numpy as np


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """RMS Euclidean distance of corresponding points, arrays of shape (n, d)."""
    return float(np.sqrt(np.mean(np.sum((np.asarray(a) - np.asarray(b)) ** 2, axis=1))))


def _tri_area(p, q, r) -> np.ndarray:
    return 0.5 * np.abs((q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1])
                        - (r[:, 0] - p[:, 0]) * (q[:, 1] - p[:, 1]))


def swept_error_area(a: np.ndarray, b: np.ndarray) -> float:
    """Area between two 2-D curves with corresponding points, shape (n, 2)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    p0, p1, q0, q1 = a[:-1], a[1:], b[:-1], b[1:]
    return float(np.sum(_tri_area(p0, p1, q1) + _tri_area(p0, q1, q0)))


def dtw(a: np.ndarray, b: np.ndarray) -> float:
    """Dynamic-time-warping distance of two trajectories (n, d) and (m, d)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    cost = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2))
    n, m = cost.shape
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, n + 1):
        row = D[i]
        prev = D[i - 1]
        c = cost[i - 1]
        best = np.minimum(prev[1:], prev[:-1])      # from above, from the diagonal
        for j in range(1, m + 1):                    # from the left is sequential
            row[j] = c[j - 1] + min(best[j - 1], row[j - 1])
    return float(D[n, m])
