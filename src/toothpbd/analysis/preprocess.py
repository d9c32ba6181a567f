"""Preprocessing of Sec 4-1: resampling, derivatives, the low-pass filter,
correlation check and feature grouping, trimming.

The filter of Eq (4-7), T(s) = 1 / (τ s + 1) with τ = 0.2 s, has its corner at
1/τ = 5 rad/s ≈ 0.8 Hz (the thesis text says "5 Hz"; 5 rad/s is what the
transfer function gives, and what is implemented). It is discretised exactly
for a zero-order-hold input at the sample period Δt:

    y[k] = a y[k−1] + (1 − a) x[k−1],   a = exp(−Δt / τ)

(``scipy.signal.cont2discrete`` with ``method="zoh"`` gives the same
coefficients). Run forward it is causal — what a robot sees online; run
forward and backward (``filtfilt``) it has zero phase — for analysis.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal as sps

MAD_TO_SD = 1.4826   # 1 / Φ⁻¹(3/4): the MAD of normal data times this is its standard deviation


def resample(t: np.ndarray, values: np.ndarray, rate_hz: float,
             t0: float | None = None, t1: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of ``values`` (shape (n,) or (n, d)) onto a uniform grid.

    The grid starts at ``t0`` (default ``t[0]``) and has step ``1 / rate_hz``,
    ending at or before ``t1`` (default ``t[-1]``).
    """
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    start = t[0] if t0 is None else t0
    stop = t[-1] if t1 is None else t1
    n = math.floor((stop - start) * rate_hz + 1e-9) + 1
    grid = start + np.arange(n) / rate_hz
    if v.ndim == 1:
        return grid, np.interp(grid, t, v)
    return grid, np.column_stack([np.interp(grid, t, v[:, j]) for j in range(v.shape[1])])


def lowpass_coefficients(tau_s: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the exact ZOH discretisation of 1 / (τ s + 1)."""
    a1 = math.exp(-dt_s / tau_s)
    return np.array([0.0, 1.0 - a1]), np.array([1.0, -a1])


def lowpass(x: np.ndarray, tau_s: float, dt_s: float, zero_phase: bool) -> np.ndarray:
    """Filter columns of ``x`` with T(s) = 1 / (τ s + 1) (Eq (4-7)), sampled at ``dt_s``.

    The causal filter starts at rest on the first sample (no start-up
    transient); the zero-phase one is ``filtfilt`` with odd padding.
    """
    b, a = lowpass_coefficients(tau_s, dt_s)
    x = np.asarray(x, dtype=np.float64)
    if zero_phase:
        # the ZOH filter has a one-sample delay (b0 = 0); forward-backward cancels it
        return sps.filtfilt(b, a, x, axis=0, padtype="odd",
                            padlen=min(len(x) - 1, int(3 * tau_s / dt_s)))
    zi = sps.lfilter_zi(b, a)
    x0 = x[:1]
    if x.ndim == 1:
        y, _ = sps.lfilter(b, a, x, zi=zi * x0[0])
        return y
    zi2 = zi[:, None] * x0
    y, _ = sps.lfilter(b, a, x, axis=0, zi=zi2)
    return y


def derivative(x: np.ndarray, dt_s: float, method: str = "forward") -> np.ndarray:
    """Finite-difference derivative (Eq (4-6)), same length as ``x``.

    ``forward``: (x[k+1] − x[k]) / Δt as in Eq (4-6), last value repeated;
    ``central``: numpy's second-order central differences.
    """
    x = np.asarray(x, dtype=np.float64)
    if method == "forward":
        d = np.diff(x, axis=0) / dt_s
        return np.concatenate([d, d[-1:]], axis=0)
    if method == "central":
        return np.gradient(x, dt_s, axis=0)
    raise ValueError(f"unknown derivative method {method!r}; expected 'forward' or 'central'")


def robust_spread(x: np.ndarray) -> float:
    """Robust spread of ``x``: the median absolute deviation scaled to a standard deviation.

    ``MAD_TO_SD · median(|x − median(x)|)`` (:data:`MAD_TO_SD` = 1.4826), which
    equals the standard deviation for normal data and ignores a minority of
    outliers (Sec 4-1-5's remnants of the approach, the cracks of Fig 4-7).
    """
    return MAD_TO_SD * float(np.median(np.abs(x - np.median(x))))


def correlation_groups(names: list[str], r: np.ndarray, threshold: float) -> list[list[str]]:
    """Groups of variables linked by |r| ≥ ``threshold`` (connected components)."""
    n = len(names)
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if abs(r[i, j]) >= threshold:
                parent[find(i)] = find(j)
    groups: dict[int, list[str]] = {}
    for i, name in enumerate(names):
        groups.setdefault(find(i), []).append(name)
    return sorted(groups.values(), key=lambda g: names.index(g[0]))


def window_sums(a: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Sums of ``a`` and of ``a²`` over every full window of ``window`` samples."""
    a = np.asarray(a, dtype=np.float64)
    k = np.ones(window)
    return np.convolve(a, k, "valid"), np.convolve(a * a, k, "valid")


def sliding_correlation(a: np.ndarray, b: np.ndarray, window: int,
                        sums_a: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """|r| of ``a`` and ``b`` in a centred window around every sample (NaN at the edges).

    ``sums_a``: :func:`window_sums` of ``a``, when several ``b`` are correlated with it."""
    n = len(a)
    out = np.full(n, np.nan)
    if window < 3 or n < window:
        return out
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    k = np.ones(window)
    sa, saa = window_sums(a, window) if sums_a is None else sums_a
    sb = np.convolve(b, k, "valid")
    sbb = np.convolve(b * b, k, "valid")
    sab = np.convolve(a * b, k, "valid")
    cov = sab - sa * sb / window
    va = saa - sa * sa / window
    vb = sbb - sb * sb / window
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.abs(cov) / np.sqrt(va * vb)
    half = window // 2
    out[half:half + len(r)] = r
    return out


def trim_by_correlation(a: np.ndarray, b: np.ndarray, window: int, overall: float,
                        sums_a: tuple[np.ndarray, np.ndarray] | None = None
                        ) -> tuple[int, int, np.ndarray]:
    """Trim the start and the end where the two variables stop being correlated (Sec 4-1-5).

    Windows whose |r| is below ``overall`` (the coefficient over the whole
    recording, Table 4-1) are dropped, from the start and from the end: the
    approach to the tooth and the movement after it is out (Fig 4-3). Windows
    inside the task (a dwell, where the variables hardly move) are kept.

    Returns
    -------
    first, last : int
        The kept samples are ``first … last − 1``: from the centre of the first
        window above ``overall`` to the centre of the last one.
    good : ndarray of bool
        Windows above the overall coefficient.
    """
    r = sliding_correlation(a, b, window, sums_a)
    good = r >= overall
    idx = np.flatnonzero(good)
    if len(idx) == 0:
        return 0, 0, good
    return int(idx[0]), int(idx[-1]) + 1, good
