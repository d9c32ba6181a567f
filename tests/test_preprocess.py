"""Filter, derivatives, resampling, normalisation, correlation, trimming."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal as sps

from toothpbd.analysis.preprocess import (
    correlation_groups,
    derivative,
    lowpass,
    lowpass_coefficients,
    minmax,
    pearson,
    resample,
    trim_by_correlation,
    zscore,
)
from toothpbd.errors import ToothpbdError


@pytest.mark.parametrize("dt", [0.01, 0.02, 0.1])
def test_zoh_coefficients_equal_scipy_cont2discrete(dt):
    b, a = lowpass_coefficients(0.2, dt)
    bd, ad, _ = sps.cont2discrete(([1.0], [0.2, 1.0]), dt, method="zoh")
    np.testing.assert_allclose(b, np.ravel(bd), atol=1e-14)
    np.testing.assert_allclose(a, ad, atol=1e-14)


def test_causal_step_response_is_exact():
    dt = 0.02
    x = np.concatenate([[0.0], np.ones(200)])
    y = lowpass(x, 0.2, dt, zero_phase=False)
    k = np.arange(len(x))
    expected = np.where(k >= 2, 1.0 - np.exp(-(k - 1) * dt / 0.2), 0.0)
    np.testing.assert_allclose(y, expected, atol=1e-12)


def test_zero_phase_filter_does_not_delay_a_slow_sine():
    dt = 0.02
    t = np.arange(0, 60, dt)
    x = np.sin(2 * np.pi * 0.06 * t)  # the task frequency of Sec 4-1-6
    y = lowpass(x, 0.2, dt, zero_phase=True)
    lag = np.argmax(np.correlate(y[500:-500], x[500:-500], "full")) - (len(t) - 1001)
    assert lag == 0
    causal = lowpass(x, 0.2, dt, zero_phase=False)
    peak_x, peak_c = np.argmax(x[:1000]), np.argmax(causal[:1000])
    assert peak_c > peak_x  # the causal one lags


def test_corner_is_5_rad_per_s():
    _w, h = sps.freqs([1.0], [0.2, 1.0], worN=[5.0])
    assert abs(abs(h[0]) - 1 / np.sqrt(2)) < 1e-12


@settings(max_examples=40, deadline=None)
@given(a=st.floats(-5, 5), b=st.floats(-5, 5), rate=st.floats(5, 200), n=st.integers(5, 200),
       seed=st.integers(0, 2**31))
def test_resampling_a_linear_signal_is_exact(a, b, rate, n, seed):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 10, n))
    t = np.unique(t)
    if len(t) < 2:
        return
    grid, v = resample(t, a * t + b, rate)
    np.testing.assert_allclose(v, a * grid + b, atol=1e-9)
    assert grid[0] == t[0] and grid[-1] <= t[-1] + 1e-9


def test_derivatives_of_a_line_and_a_parabola():
    dt = 0.1
    t = np.arange(0, 5, dt)
    np.testing.assert_allclose(derivative(3 * t, dt), 3.0)
    np.testing.assert_allclose(derivative(t**2, dt, "central")[1:-1], 2 * t[1:-1], atol=1e-9)
    with pytest.raises(ValueError, match="unknown derivative"):
        derivative(t, dt, "backward")


def test_normalisations():
    v = np.array([2.0, 4.0, 6.0])
    np.testing.assert_allclose(minmax(v), [0.0, 0.5, 1.0])
    np.testing.assert_allclose(minmax(v, -1, 1), [-1.0, 0.0, 1.0])
    z = zscore(v)
    assert abs(z.mean()) < 1e-12 and abs(z.std() - 1) < 1e-12
    with pytest.raises(ToothpbdError):
        minmax(np.ones(4))
    with pytest.raises(ToothpbdError):
        zscore(np.ones(4))


def test_pearson_matches_numpy_and_groups_are_connected_components():
    rng = np.random.default_rng(0)
    a = rng.normal(size=500)
    b = -a + 0.01 * rng.normal(size=500)
    c = rng.normal(size=500)
    assert pearson(a, b) == pytest.approx(np.corrcoef(a, b)[0, 1], abs=1e-12)
    r = np.corrcoef(np.vstack([a, b, c, b + 0.01 * rng.normal(size=500)]))
    assert correlation_groups(["a", "b", "c", "d"], r, 0.95) == [["a", "b", "d"], ["c"]]


def test_trimming_drops_the_uncorrelated_ends_and_keeps_a_dwell():
    rng = np.random.default_rng(2)
    t = np.arange(0, 60, 0.02)
    angle = 0.3 * np.sin(2 * np.pi * t / 5)
    angle[(t > 30) & (t < 31)] = angle[np.searchsorted(t, 30)]  # a dwell inside the task
    pos = -0.08 * angle + rng.normal(0, 0.0003, len(t))
    head, tail = t < 5, t > 55
    angle[head] = rng.normal(0, 0.01, head.sum())
    pos[head] = np.linspace(0.05, 0.0, head.sum())
    angle[tail] = angle[~tail][-1]
    pos[tail] = np.linspace(0.0, 0.05, tail.sum())
    overall = abs(np.corrcoef(angle, pos)[0, 1])
    first, last, _ = trim_by_correlation(angle, pos, 75, overall)
    assert 4.0 <= t[first] <= 6.0
    assert 54.0 <= t[last - 1] <= 56.0
