"""DMP baseline: LWR weights, reproduction, goal convergence, time invariance."""

from __future__ import annotations

import numpy as np
import pytest

from toothpbd.learning.dmp import fit_dmp, overshoot


def _min_jerk(t):
    s = t / t[-1]
    return 0.4 * s**3 * (10 - 15 * s + 6 * s * s)


def test_lwr_weights_are_the_weighted_least_squares_solutions():
    t = np.linspace(0, 2.0, 201)
    dmp = fit_dmp(t, _min_jerk(t), n_basis=8)
    tau = dmp.tau
    x = np.exp(-dmp.alpha_x * t / tau)
    y = _min_jerk(t)
    yd = np.gradient(y, t)
    ydd = np.gradient(yd, t)
    f = tau**2 * ydd - dmp.alpha_z * (dmp.beta_z * (dmp.goal - y) - tau * yd)
    s = x * (dmp.goal - dmp.y0)
    for i in range(8):
        w = np.sqrt(np.exp(-dmp.widths[i] * (x - dmp.centres[i]) ** 2))
        ref = np.linalg.lstsq((w * s)[:, None], w * f, rcond=None)[0][0]
        assert dmp.weights[i] == pytest.approx(ref, rel=1e-9)


def test_reproduces_a_smooth_demonstration_and_reaches_the_goal():
    t = np.linspace(0, 2.0, 401)
    y = _min_jerk(t)
    dmp = fit_dmp(t, y, n_basis=20)
    tr, yr, _, _ = dmp.rollout(3.0, 0.001)
    m = tr <= 2.0
    rms = np.sqrt(np.mean((np.interp(t, tr[m], yr[m]) - y) ** 2))
    assert rms < 0.02 * 0.4
    assert yr[-1] == pytest.approx(0.4, abs=0.005)
    assert overshoot(yr, 0.0, 0.4) < 0.05


def test_new_goal_and_time_scaling_keep_the_shape():
    t = np.linspace(0, 2.0, 401)
    dmp = fit_dmp(t, _min_jerk(t), n_basis=15)
    _, y1, _, _ = dmp.rollout(2.0, 0.001)
    _, y2, _, _ = dmp.rollout(4.0, 0.001, goal=0.8, tau=2 * dmp.tau)
    np.testing.assert_allclose(2 * y1, y2[::2][: len(y1)], atol=5e-3)
