"""The routines the batched FCE path replaced, as they were (verbatim but for names): the
references the fast routines are checked against, to the bit where the fast one claims it."""

from __future__ import annotations

import numpy as np


def pelt_dense(y: np.ndarray, x: np.ndarray, penalty: float, min_size: int) -> list[int]:
    """``pelt_linear`` for up to ``DENSE_MAX`` samples: every segment cost at once, then the
    optimal-partitioning recursion one end at a time (ties to the earliest change)."""
    y = np.asarray(y, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    n = len(y)
    m = max(2, int(min_size))
    if n < 2 * m:
        return [n]
    xc, yc = x - x.mean(), y - y.mean()

    def c(a: np.ndarray) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(a)])

    sx_, sy_, sxx_, sxy_, syy_ = c(xc), c(yc), c(xc * xc), c(xc * yc), c(yc * yc)

    def cost(a, b):
        mm = np.asarray(b - a, dtype=np.float64)
        sx, sy = sx_[b] - sx_[a], sy_[b] - sy_[a]
        cxx = sxx_[b] - sxx_[a] - sx * sx / mm
        cxy = sxy_[b] - sxy_[a] - sx * sy / mm
        cyy = syy_[b] - syy_[a] - sy * sy / mm
        flat = cxx <= 1e-300 * np.maximum(1.0, np.abs(sxx_[b]))
        rss = cyy - np.where(flat, 0.0, cxy * cxy / np.where(flat, 1.0, cxx))
        return np.maximum(rss, 0.0)

    ends = np.arange(n + 1)
    starts = ends[((ends == 0) | (ends >= m)) & (ends <= n - m)]
    costs = cost(starts[:, None], np.maximum(ends[None, :], starts[:, None] + 1))
    f = np.full(n + 1, np.inf)
    f[0] = -penalty
    last = np.zeros(n + 1, dtype=np.int64)
    for t in range(m, n + 1):
        k = int(np.searchsorted(starts, t - m, side="right"))
        s = starts[:k]
        value = f[s] + costs[:k, t]
        j = int(np.argmin(value))
        f[t] = value[j] + penalty
        last[t] = s[j]
    out = [n]
    k = n
    while last[k] > 0:
        k = int(last[k])
        out.append(k)
    return sorted(out)
