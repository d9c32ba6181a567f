"""Alg 1 as the pipeline runs it, against ruptures and known breakpoints; primitives; cracks."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import ruptures as rpt

from conftest import default_config
from toothpbd.analysis.analyse import movement_change_points
from toothpbd.analysis.segment import (
    change_points,
    detect_cracks,
    segment_primitives,
)


@pytest.fixture(scope="module")
def transform():
    """The transform settings the pipeline runs with (``conf/``)."""
    return default_config().transform


def _sparse_distance(cfg) -> int:
    """The sparse condition in samples (0.5 s at 50 Hz by default: 25)."""
    return max(1, int(cfg.changepoint_min_distance_s * cfg.resample_hz))


def _breadth_first_binseg(y: np.ndarray, passes: int, min_size: int) -> list[int]:
    """Alg 1's segmentation points from ruptures: every pass splits every segment once at
    ``ruptures.Binseg(model="l2", min_size=..., jump=1).single_bkp``, the best l2 split at
    least ``min_size`` samples from both ends (ruptures' own greedy ``predict`` splits
    one segment per step instead, so it is not the same search)."""
    algo = rpt.Binseg(model="l2", min_size=min_size, jump=1).fit(y)
    p = [0, len(y)]
    for _ in range(passes):
        new = [k for a, b in itertools.pairwise(p) if (k := algo.single_bkp(a, b)[0]) is not None]
        if not new:
            break
        p = sorted(p + new)
    return p[1:-1]


def _rocking_angle(seed: int) -> np.ndarray:
    """A filtered-angle-like signal at 50 Hz: rocking of growing amplitude with dwells."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 60, 0.02)
    a = 0.1 * (1 + t / 30) * np.sin(2 * np.pi * t / 5)
    a = np.where(np.abs(a) > 0.12, np.sign(a) * 0.12, a)
    return a + rng.normal(0, 0.003, len(t))


@pytest.mark.parametrize(("signal", "n_primitives"), [
    *[(("pw", 1200, 5, 1.0, seed), 5) for seed in range(3)],
    (("pw", 3000, 20, 1.0, 0), 20), (("pw", 2600, 12, 2.0, 1), 12),
    (("rock", 0), 24), (("rock", 1), 24),
])
def test_alg1_as_the_pipeline_runs_it_equals_breadth_first_ruptures_binseg(signal,
                                                                           n_primitives,
                                                                           transform):
    """The points, the scores and the final points of Alg 1 with the pipeline's settings,
    against ruptures: the points are the breadth-first binary segmentation with ruptures'
    l2 split (the sparse condition as its ``min_size``); each score, squared and times the
    signal's variance, is ruptures' l2 gain (``CostL2``) of the point between its
    neighbours; the final points are the local maxima of the scores."""
    if signal[0] == "pw":
        _, n, k, noise, seed = signal
        y = rpt.pw_constant(n, 1, k, noise_std=noise, seed=seed)[0][:, 0]
    else:
        y = _rocking_angle(signal[1])
    cp = movement_change_points(y, n_primitives, transform)
    md = _sparse_distance(transform)
    assert md == 25
    assert cp.passes == int(np.ceil(np.log2(transform.changepoint_splits_per_primitive
                                            * n_primitives + 1)))
    assert cp.candidates.tolist() == _breadth_first_binseg(y, cp.passes, max(2, md))
    # the sparse condition: no two points (nor a point and an end) closer than md
    assert np.min(np.diff(np.concatenate([[0], cp.candidates, [len(y)]]))) >= md
    cost = rpt.costs.CostL2().fit(y)
    p = np.concatenate([[0], cp.candidates, [len(y)]])
    gains = [cost.error(lo, hi) - cost.error(lo, k) - cost.error(k, hi)
             for lo, k, hi in zip(p[:-2], p[1:-1], p[2:], strict=True)]
    np.testing.assert_allclose(cp.scores**2 * np.var(y), gains, rtol=1e-8, atol=1e-9)
    padded = np.concatenate([[-np.inf], cp.scores, [-np.inf]])
    local_max = (padded[1:-1] > padded[:-2]) & (padded[1:-1] > padded[2:])
    assert cp.points.tolist() == cp.candidates[local_max].tolist()


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("n_bkps", [1, 2, 3, 4, 5])
def test_alg1_as_the_pipeline_runs_it_finds_known_breakpoints(n_bkps, seed, transform):
    """Piecewise-constant signals (``ruptures.pw_constant``): segments of 200 samples
    (4 s at 50 Hz, 8x the sparse distance), jumps of 3 to 10 noise standard deviations.

    With the pipeline's settings and one primitive per breakpoint, Alg 1's points include
    every true breakpoint within 3 samples (0.06 s), and its ``n_bkps`` best-scored final
    points are the true breakpoints within 3 samples — the breakpoints
    ``ruptures.Binseg(model="l2", jump=1)`` finds. The other final points are local
    maxima of the score between splits inside a constant stretch and score below them.
    """
    tol = 3
    n = 200 * (n_bkps + 1)
    y, bkps = rpt.pw_constant(n, 1, n_bkps, noise_std=1.0, delta=(3, 10), seed=seed)
    y = y[:, 0]
    truth = np.asarray(bkps[:-1])
    cp = movement_change_points(y, n_bkps, transform)
    assert all(np.min(np.abs(cp.candidates - b)) <= tol for b in truth)
    final_scores = cp.scores[np.isin(cp.candidates, cp.points)]
    best = np.sort(cp.points[np.argsort(-final_scores)[:n_bkps]])
    assert len(best) == n_bkps
    assert np.max(np.abs(best - truth)) <= tol
    reference = rpt.Binseg(model="l2", jump=1).fit(y).predict(n_bkps=n_bkps)[:-1]
    assert np.max(np.abs(np.asarray(reference) - truth)) <= tol
    assert best.tolist() == reference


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
