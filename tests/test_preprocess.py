"""Filter, derivatives, resampling, correlation groups, trimming."""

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
    resample,
    trim_by_correlation,
)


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


def _measured_response(omega: float, dt: float, zero_phase: bool) -> tuple[float, float]:
    """Gain and phase of :func:`lowpass` (τ = 0.2 s) on a unit sine at ``omega`` rad/s,
    by least squares on sin/cos over the steady state (10 τ cut from either end)."""
    tau = 0.2
    t = np.arange(0.0, max(40 * 2 * np.pi / omega, 12.0) + 20 * tau, dt)
    y = lowpass(np.sin(omega * t), tau, dt, zero_phase=zero_phase)
    m = (t > 10 * tau) & (t < t[-1] - 10 * tau)
    basis = np.column_stack([np.sin(omega * t[m]), np.cos(omega * t[m])])
    (a, b), *_ = np.linalg.lstsq(basis, y[m], rcond=None)
    return float(np.hypot(a, b)), float(np.arctan2(b, a))


@pytest.mark.parametrize("dt", [0.01, 0.02])
@pytest.mark.parametrize("omega", [0.5, 5.0, 15.0])
def test_measured_gain_is_that_of_one_over_tau_s_plus_one(omega, dt):
    """The project's filter on sines, against |H(jω)| = 1 / sqrt(1 + (τω)²) of Eq (4-7).

    At the corner (5 rad/s) the causal filter passes 1/sqrt(2) and the zero-phase one,
    which applies it twice, 1/2. Below, at and above the corner the measured gain is
    within 1 % of the closed form (the exact ZOH discretisation differs from it by
    (ωΔt)²/24, < 0.8 % here), and the phase is −atan(τω) minus the half sample of the
    ZOH (causal) or zero. A τ wrong by 2x is off by ≥ 1.5 % in gain (at 0.5 rad/s) and
    by 37 % at the corner.
    """
    tau = 0.2
    h = 1.0 / np.sqrt(1.0 + (tau * omega) ** 2)
    gain, phase = _measured_response(omega, dt, zero_phase=False)
    assert gain == pytest.approx(h, rel=0.01)
    assert abs(phase + np.arctan(tau * omega) + omega * dt / 2) < 0.01
    gain2, phase2 = _measured_response(omega, dt, zero_phase=True)
    assert gain2 == pytest.approx(h**2, rel=0.01)
    assert abs(phase2) < 1e-4
    if omega == 5.0:
        assert gain == pytest.approx(1 / np.sqrt(2), rel=0.01)
        assert gain2 == pytest.approx(0.5, rel=0.01)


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


def test_correlation_groups_are_connected_components():
    rng = np.random.default_rng(0)
    a = rng.normal(size=500)
    b = -a + 0.01 * rng.normal(size=500)
    c = rng.normal(size=500)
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
