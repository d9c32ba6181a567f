"""CUSUM binary segmentation against ruptures, Alg 1, primitives, cracks."""

from __future__ import annotations

import numpy as np
import pytest
import ruptures as rpt

from toothpbd.analysis.segment import (
    binseg_l2,
    change_points,
    cusum_statistic,
    detect_cracks,
    segment_primitives,
)


@pytest.mark.parametrize(("n", "k", "jump", "dims", "seed"), [
    (400, 1, 1, 1, 0), (900, 15, 1, 1, 1), (700, 8, 5, 1, 2), (600, 6, 1, 3, 3),
    (1500, 40, 1, 1, 4),
])
def test_binseg_equals_ruptures(n, k, jump, dims, seed):
    signal, _ = rpt.pw_constant(n, dims, k, noise_std=1.0, seed=seed)
    reference = rpt.Binseg(model="l2", jump=jump).fit(signal).predict(n_bkps=k)
    assert binseg_l2(signal, k, jump=jump) == reference


def test_squared_cusum_is_the_l2_gain_of_ruptures():
    rng = np.random.default_rng(5)
    y = np.cumsum(rng.normal(size=300))
    cost = rpt.costs.CostL2().fit(y)
    total = cost.error(0, len(y))
    gains = np.array([total - cost.error(0, t) - cost.error(t, len(y))
                      for t in range(1, len(y))])
    np.testing.assert_allclose(cusum_statistic(y) ** 2, gains, rtol=1e-9, atol=1e-9)


def test_alg1_finds_the_steps_of_a_staircase():
    rng = np.random.default_rng(0)
    levels = [0.0, 1.0, -0.5, 1.5, 0.2, -1.0]
    y = np.concatenate([np.full(200, v) for v in levels]) + rng.normal(0, 0.05, 1200)
    cp = change_points(y, n_primitives=len(levels), min_distance=20)
    truth = np.arange(200, 1200, 200)
    assert cp.passes == 5  # ceil(log2(4 · 6 + 1))
    for t in truth:
        assert np.min(np.abs(cp.candidates - t)) <= 2
    assert set(cp.points) <= set(cp.candidates)


def test_primitives_start_where_the_direction_changes():
    t = np.arange(0, 40, 0.02)
    angle = 0.4 * np.sin(2 * np.pi * t / 8.0)
    vel = np.gradient(angle, 0.02)
    prims = segment_primitives(angle, vel, 0.02, 0.05)
    starts = t[[p.start for p in prims]]
    # direction changes of a sine of period 8 s at 2, 6, 10, ... s (plus the start)
    expected = np.concatenate([[0.0], np.arange(2.0, 40.0, 4.0)])
    assert len(prims) == len(expected)
    # a primitive starts once |velocity| exceeds 0.02 rad/s (Fig 4-4): 0.08 s after the
    # turning point at this acceleration, i.e. within 0.1 s on the 0.02-s grid
    np.testing.assert_allclose(starts, expected, atol=0.1)
    assert (starts[1:] >= expected[1:]).all()
    assert [p.direction for p in prims[:3]] == [1, -1, 1]


def test_a_hesitation_does_not_split_a_primitive():
    angle = np.concatenate([np.linspace(0, 0.2, 50), np.full(30, 0.2),
                            np.linspace(0.2, 0.4, 50), np.linspace(0.4, -0.3, 100)])
    vel = np.gradient(angle)
    prims = segment_primitives(angle, vel, 1e-4, 0.05)
    assert [p.direction for p in prims] == [1, -1]


def test_cracks_found_and_slope_changes_ignored():
    rng = np.random.default_rng(1)
    t = np.arange(0, 20, 0.01)
    angle = 0.3 * np.abs(np.sin(2 * np.pi * t / 10))
    force = -40.0 * angle + 30.0 * np.maximum(angle - 0.2, 0.0) * -5  # a sharp bone contact
    steps = [520, 1100]
    for k in steps:
        force[k:] += 5.0 * np.sign(-force[k])  # a release towards zero
    force += rng.normal(0, 0.3, len(t))
    moving_out = np.gradient(angle) > 0  # |angle| grows
    assert moving_out[steps].all()
    found = detect_cracks(t, force, moving_out, threshold=8.0, min_separation_s=1.0)
    assert list(found) == steps
