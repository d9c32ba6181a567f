"""Alg 1 as the pipeline runs it, against ruptures and known breakpoints; the penalised
piecewise-linear search against ruptures and the exhaustive recursion; primitives and their
onsets; slow-downs; cracks."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import ruptures as rpt
from scipy.signal import savgol_filter

from conftest import default_config
from toothpbd.analysis import pelt
from toothpbd.analysis.analyse import movement_change_points
from toothpbd.analysis.pelt import bic_penalty, fit_segments, pelt_linear
from toothpbd.analysis.preprocess import derivative, lowpass, robust_spread
from toothpbd.analysis.segment import (
    change_points,
    detect_cracks,
    movement_onsets,
    noise_sd,
    plateau_onset,
    plateau_onsets,
    segment_primitives,
    slowdown,
    slowdown_onsets,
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


def _primitives_by_the_definition(angle, vel, min_speed, min_amplitude):
    """Fig 4-4 sample by sample: runs of one moving sign, runs of small travel dropped,
    neighbours of one direction merged; (start, end, direction) of each primitive."""
    runs = []
    for i, v in enumerate(vel):
        sign = 1 if v > min_speed else -1 if v < -min_speed else 0
        if sign == 0:
            continue
        if runs and runs[-1][0] == sign:
            runs[-1][2] = i
        else:
            runs.append([sign, i, i])
    kept = []
    for r in runs:
        if abs(angle[r[2]] - angle[r[1]]) < min_amplitude:
            continue
        if kept and kept[-1][0] == r[0]:
            kept[-1][2] = r[2]
        else:
            kept.append(r)
    return [(r[1], kept[i + 1][1] if i + 1 < len(kept) else len(angle), r[0])
            for i, r in enumerate(kept)]


@pytest.mark.parametrize("seed", range(6))
def test_primitives_are_the_definitions_sample_by_sample(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3000))
    # a random walk of the angle: pauses, hesitations, tremor and single moving samples
    vel = rng.choice([0.0, 1.0, -1.0], size=n, p=[0.3, 0.35, 0.35]) * rng.uniform(0, 0.2, n)
    vel = np.repeat(vel, rng.integers(1, 40, n))[:n]
    angle = np.cumsum(vel) * 0.01
    for min_speed, min_amplitude in [(0.02, 0.0), (0.05, 0.01), (0.1, 0.05), (0.3, 0.0)]:
        got = [(p.start, p.end, p.direction)
               for p in segment_primitives(angle, vel, min_speed, min_amplitude)]
        assert got == _primitives_by_the_definition(angle, vel, min_speed, min_amplitude)
    assert segment_primitives(angle, np.zeros(n), 0.02, 0.0) == []


def _linear_cost(y: np.ndarray, x: np.ndarray, a: int, b: int) -> float:
    """Residual sum of squares of the least-squares line on ``[a, b)`` (numpy's lstsq)."""
    design = np.column_stack([x[a:b], np.ones(b - a)])
    resid = y[a:b] - design @ np.linalg.lstsq(design, y[a:b], rcond=None)[0]
    return float(resid @ resid)


def _exhaustive(y: np.ndarray, x: np.ndarray, penalty: float, min_size: int
                ) -> tuple[list[int], float]:
    """The optimal partitioning recursion over every admissible last change, no pruning."""
    n = len(y)
    f = [-penalty] + [np.inf] * n
    last = [0] * (n + 1)
    for t in range(min_size, n + 1):
        for s in [0, *range(min_size, t - min_size + 1)]:
            v = f[s] + _linear_cost(y, x, s, t) + penalty
            if v < f[t] - 1e-12:
                f[t], last[t] = v, s
    ends, k = [n], n
    while last[k] > 0:
        k = last[k]
        ends.append(k)
    return sorted(ends), f[n]


def _objective(y, x, ends, penalty) -> float:
    starts = [0, *ends[:-1]]
    return sum(_linear_cost(y, x, a, b) for a, b in zip(starts, ends, strict=True)) \
        + penalty * (len(ends) - 1)


def _piecewise_linear(rng, n: int, k: int, noise: float, uniform: bool):
    """A piecewise-linear signal with ``k`` random knots at least 12 samples apart (jumps and
    new slopes) and noise."""
    x = np.arange(n) / 50.0 if uniform else np.sort(rng.uniform(0.0, 1.0, n))
    slots = np.arange(1, n // 20)
    knots = np.sort(rng.choice(slots, k, replace=False)) * 20 + rng.integers(-4, 5, k)
    y = np.zeros(n)
    level, slope = 0.0, rng.normal(0, 5)
    for a, b in itertools.pairwise([0, *knots, n]):
        y[a:b] = level + slope * (x[a:b] - x[a])
        level, slope = y[b - 1] + rng.normal(0, 0.3), rng.normal(0, 5)
    return x, y + rng.normal(0, noise, n), knots


@pytest.mark.parametrize("dense", [True, False])
@pytest.mark.parametrize("seed", range(6))
def test_pelt_is_the_exact_optimum_and_equals_ruptures(seed, dense, monkeypatch):
    """The segmentation minimises the penalised piecewise-linear cost exactly: it equals the
    recursion over every admissible last change (no pruning), and
    ``ruptures.Pelt(model="linear", jump=1)`` on ``[y, x, 1]`` (ruptures' own least squares)
    with the same penalty and minimum size; its objective is ruptures' ``Dynp`` optimum for
    its number of changes plus the penalties. Both the dense recursion and the pruned
    search (``DENSE_MAX`` = 0) are checked."""
    if not dense:
        monkeypatch.setattr(pelt, "DENSE_MAX", 0)
    rng = np.random.default_rng(seed)
    n = int(rng.integers(90, 130))
    x, y, _ = _piecewise_linear(rng, n, int(rng.integers(1, 4)), 0.05, uniform=seed % 2 == 0)
    min_size = int(rng.integers(3, 6))
    penalty = bic_penalty(0.05, n) * float(rng.uniform(0.5, 2.0))
    ends = pelt_linear(y, x, penalty, min_size)
    reference, best = _exhaustive(y, x, penalty, min_size)
    assert ends == reference
    np.testing.assert_allclose(_objective(y, x, ends, penalty), best, rtol=1e-9)
    signal = np.column_stack([y, x, np.ones(n)])
    assert ends == rpt.Pelt(model="linear", min_size=min_size, jump=1).fit(signal).predict(
        pen=penalty)
    if len(ends) > 1:
        dynp = rpt.Dynp(model="linear", min_size=min_size, jump=1).fit(signal)
        np.testing.assert_allclose(
            _objective(y, x, dynp.predict(n_bkps=len(ends) - 1), 0.0) + penalty * (len(ends) - 1),
            best, rtol=1e-9)


@pytest.mark.parametrize("dense", [True, False])
def test_pelt_keeps_the_optimum_where_immediate_pruning_loses_it(dense, monkeypatch):
    """24 samples, segments of at least 6: the optimum is [6, 16, 24]. Pruning a candidate
    as soon as it is beaten, as ``ruptures.Pelt`` does, drops the change at 6 before the
    segment after a later split is long enough and returns [6, 12, 18, 24], at a higher
    penalised cost; the search here defers the pruning by ``min_size`` and keeps it."""
    if not dense:
        monkeypatch.setattr(pelt, "DENSE_MAX", 0)
    rng = np.random.default_rng(113)
    n, m = 24, 6
    x = np.arange(n) / 50.0
    y = np.cumsum(rng.normal(0, 1, n)) * 0.1 + rng.normal(0, 0.05, n)
    penalty = bic_penalty(0.05, n) * float(rng.uniform(0.2, 5))
    exact, best = _exhaustive(y, x, penalty, m)
    assert exact == [6, 16, 24]
    assert pelt_linear(y, x, penalty, m) == exact
    ref = rpt.Pelt(model="linear", min_size=m, jump=1).fit(
        np.column_stack([y, x, np.ones(n)])).predict(pen=penalty)
    assert ref == [6, 12, 18, 24]
    assert _objective(y, x, ref, penalty) > best + 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_pelt_with_the_bic_penalty_finds_known_knots(seed):
    """Piecewise-linear signals of 600 samples with 4 knots (jumps of ~6 noise sds or new
    slopes): with Schwarz's penalty for the true noise, every knot is found within 2 samples
    and no other change is; on the noise alone, no change is."""
    rng = np.random.default_rng(100 + seed)
    x, y, knots = _piecewise_linear(rng, 600, 4, 0.05, uniform=True)
    ends = pelt_linear(y, x, bic_penalty(0.05, len(y)), 3)
    assert len(ends) - 1 == len(knots)
    assert np.max(np.abs(np.asarray(ends[:-1]) - knots)) <= 2
    noise = rng.normal(0, 0.05, 600)
    assert pelt_linear(noise, x, bic_penalty(0.05, 600), 3) == [600]
    seg = fit_segments(y, x, ends)
    assert seg.start.tolist() == [0, *ends[:-1]] and seg.end.tolist() == ends


def test_noise_sd_is_the_white_noise_level_of_a_smooth_signal():
    """Second differences: the sd of the noise on a smooth curve, within 5 %. On readings
    interpolated three samples apart, the neighbouring differences see little of the noise,
    those three samples apart more than twice as much."""
    rng = np.random.default_rng(3)
    t = np.arange(0, 60, 0.01)
    smooth = 2.0 * np.sin(2 * np.pi * t / 7.0) + 0.5 * t
    assert noise_sd(smooth + rng.normal(0, 0.03, len(t))) == pytest.approx(0.03, rel=0.05)
    coarse = np.arange(0, 60, 0.03)
    slow = np.interp(t, coarse, 2.0 * np.sin(2 * np.pi * coarse / 7.0)
                     + rng.normal(0, 0.03, len(coarse)))
    assert noise_sd(slow, lag=3) > 2.0 * noise_sd(slow, lag=1)


def _hand(goal: float, slow_at: float | None, speed: float = 0.3, rate: float = 50.0,
          dwell_s: float = 1.0, seed: int = 0):
    """An angle driven like the rig's hand: speed-capped, decelerating to stop at ``goal``
    (1 rad/s²), through a 0.12-s lag; the cap falls to 35 % once the angle passes
    ``slow_at``; a dwell before and after; 9-Hz tremor of 3 mrad and 1 mrad of noise.
    Returns the time (s), the recorded angle, the true slow-down and goal times."""
    dt = 0.005
    th = om = 0.0
    t, ts, tg = dwell_s, None, None
    out = [(0.0, 0.0), (dwell_s, 0.0)]
    while tg is None:
        cap = speed * (0.35 if ts is not None else 1.0)
        rem = goal - th
        om += (min(cap, np.sqrt(2.0 * max(rem, 0.0))) - om) * dt / 0.12
        th += om * dt
        t += dt
        out.append((t, th))
        if slow_at is not None and ts is None and th >= slow_at:
            ts = t
        if goal - th <= 0.001:
            tg = t
    out.append((t + dwell_s, th))
    arr = np.array(out)
    grid = np.arange(0.0, arr[-1, 0], 1.0 / rate)
    rng = np.random.default_rng(seed)
    angle = np.interp(grid, arr[:, 0], arr[:, 1])
    angle += 0.001 * np.sin(2 * np.pi * 9.0 * grid + rng.uniform(0, 6)) \
        + 0.001 * np.sin(2 * np.pi * 7.2 * grid + rng.uniform(0, 6)) \
        + 0.001 * np.sin(2 * np.pi * 11.25 * grid + rng.uniform(0, 6)) \
        + rng.normal(0, 0.001, len(grid))
    return grid, angle, ts, tg, dwell_s


def _slowdown_of(t, angle, cfg):
    """The pipeline's slow-down search on one movement (onset to the stop), with the noise
    of the angle about a local cubic (``slowdown_noise_window_s``)."""
    filtered = lowpass(angle, cfg.filter_tau_s, 1.0 / cfg.resample_hz, zero_phase=True)
    stop = int(np.argmax(filtered))
    window = 2 * round(cfg.slowdown_noise_window_s * cfg.resample_hz / 2) + 1
    noise = robust_spread(angle - savgol_filter(angle, window, 3))
    k = slowdown(t[:stop + 1], angle[:stop + 1], 1, noise, cfg.slowdown_speed_ratio,
                 cfg.min_speed_rad_per_s, cfg.slowdown_min_duration_s,
                 round(cfg.pelt_min_segment_s * cfg.resample_hz))
    return None if k is None else t[k]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize(("goal", "slow_at"), [(0.6, 0.35), (0.9, 0.7), (0.5, 0.42)])
def test_a_slowdown_is_found_at_its_onset(goal, slow_at, seed, transform):
    """A hand that slows to 35 % of its speed 0.08–0.25 rad before its goal: the slow-down is
    found within 0.2 s after the hand was told to slow (its 0.12-s lag and the first segment
    below the slow speed ratio)."""
    t, angle, ts, tg, _ = _hand(goal, slow_at, seed=seed)
    assert tg - ts > 0.4
    found = _slowdown_of(t, angle, transform)
    assert found is not None
    assert -0.05 <= found - ts <= 0.2


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("goal", [0.25, 0.6, 0.9])
def test_a_stop_is_not_a_slowdown(goal, seed, transform):
    """The deceleration into the goal and the dwell after it are not slow-downs; nor is a
    slow-down the hand is told 0.1 s before it would stop (it changes nothing)."""
    t, angle, _, tg, _ = _hand(goal, None, seed=seed)
    assert _slowdown_of(t, angle, transform) is None
    t, angle, ts, tg, _ = _hand(goal, goal - 0.02, seed=seed)
    assert tg - ts < 0.2
    assert _slowdown_of(t, angle, transform) is None


def _push(reaction, goal: float = 0.6, speed: float = 0.3, rate: float = 50.0,
          start: float = -0.2, torque_sd: float = 0.03, seed: int = 0):
    """One outward push from ``start`` (the other side) to ``goal`` at ``speed`` with the
    rig's 3-mrad tremor, and the torque ``reaction(θ)`` plus its noise (Nm); the hand
    stops at the goal at once (a stop for comfort) and holds it for 0.3 s while the
    torque settles by 0.1 Nm. Returns the angle and the torque."""
    rng = np.random.default_rng(seed)
    n_move, n_hold = int((goal - start) / speed * rate), int(0.3 * rate)
    theta = np.concatenate([np.linspace(start, goal, n_move), np.full(n_hold, goal)])
    theta = theta + 0.003 * np.sin(2 * np.pi * 9.0 * np.arange(len(theta)) / rate)
    settle = np.concatenate([np.zeros(n_move), np.linspace(0.0, 0.1, n_hold)])
    torque = np.sign(theta) * (reaction(np.abs(theta)) - settle) \
        + rng.normal(0.0, torque_sd, len(theta))
    return theta, torque


def _plateau_of(theta, torque, cfg, direction: int = 1):
    return plateau_onset(theta, torque, direction, noise_sd(torque), cfg.plateau_slope_ratio,
                         cfg.plateau_min_span_rad, cfg.plateau_min_advance_rad,
                         round(cfg.pelt_min_segment_s * cfg.resample_hz))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize(("knee", "goal"), [(0.3, 0.6), (0.45, 0.6), (0.2, 0.9)])
def test_the_plateau_of_the_reaction_is_found_at_its_knee(knee, goal, seed, transform):
    """Fig 4-6: an elastic rise of 12 Nm/rad that turns into a plateau of 1 Nm/rad at
    ``knee``: its onset is found within 0.03 rad of the knee, whichever way the push goes."""
    def reaction(x):
        return np.where(x < knee, 12.0 * x, 12.0 * knee + 1.0 * (x - knee))
    theta, torque = _push(reaction, goal, seed=seed)
    k = _plateau_of(theta, torque, transform)
    assert k is not None and abs(theta[k] - knee) <= 0.03
    k = _plateau_of(-theta, -torque, transform, direction=-1)
    assert k is not None and abs(theta[k] - knee) <= 0.03


@pytest.mark.parametrize("seed", range(4))
def test_no_plateau_in_an_elastic_push_a_bone_contact_or_a_dead_zone(seed, transform):
    """A push that stays elastic to its goal and stops there, one that meets a hard bone
    (the slope rises to 60 Nm/rad at 0.15 rad) until the hand stops, one whose bone
    contact starts with a 0.015-rad spike of 112 Nm/rad (no extent: not the stiffest
    slope) before 37 Nm/rad, and one through a dead zone of 0.05 rad at the rest
    position: none has a plateau (the torque settling while the hand holds is not one)."""
    elastic = _push(lambda x: 12.0 * x, 0.4, seed=seed)
    bone = _push(lambda x: 12.0 * x + 48.0 * np.maximum(0.0, x - 0.15), 0.2, seed=seed)
    spike = _push(lambda x: 12.0 * x + 100.0 * np.clip(x - 0.15, 0.0, 0.015)
                  + 25.0 * np.maximum(0.0, x - 0.165), 0.21, seed=seed)
    dead = _push(lambda x: 12.0 * np.maximum(0.0, x - 0.05), 0.4, seed=seed)
    for theta, torque in (elastic, bone, spike, dead):
        assert _plateau_of(theta, torque, transform) is None


def _onsets(t, angle, cfg):
    """Primitive starts by direction changes (Sec 4-3) and refined to the onsets."""
    dt = 1.0 / cfg.resample_hz
    filtered = lowpass(angle, cfg.filter_tau_s, dt, zero_phase=True)
    vel = derivative(filtered, dt, cfg.derivative)
    prims = segment_primitives(filtered, vel, cfg.min_speed_rad_per_s,
                               cfg.min_primitive_amplitude_rad)
    light = lowpass(angle, cfg.onset_filter_tau_s, dt, zero_phase=True)
    onsets = movement_onsets(light, vel, [p.start for p in prims],
                             [p.direction for p in prims],
                             cfg.onset_noise_sds * noise_sd(angle),
                             cfg.min_primitive_amplitude_rad)
    return t[[p.start for p in prims]], t[onsets]


@pytest.mark.parametrize("seed", range(3))
def test_onset_of_a_fast_start_after_a_dwell(seed, transform):
    """The rig's hand (a 0.12-s lag) leaving a 1-s dwell: the onset within 0.05 s after the
    true one; the filtered-velocity threshold alone starts the primitive > 0.1 s early
    (the zero-phase filter spreads the movement into the dwell)."""
    t, angle, _, _, dwell = _hand(0.5, None, seed=seed)
    starts, onsets = _onsets(t, angle, transform)
    assert len(onsets) == 1
    assert 0.0 <= onsets[0] - dwell <= 0.05
    assert starts[0] - dwell < -0.1


@pytest.mark.parametrize("rate", [50.0, 83.0])
def test_onset_of_a_minimum_jerk_start(rate, transform):
    """Minimum-jerk primitives of 4 s between ±0.35 rad with 0.5-s dwells (the kinematic
    generator's profile) at other pose rates, resampled to the analysis rate: every onset
    within 0.1 s after the true one; the threshold alone is > 0.2 s late."""
    from toothpbd.world.kinematic import min_jerk

    cfg = transform
    recorded = np.arange(0.0, 40.0, 1.0 / rate)
    truth = np.arange(0.0, 40.0, 4.5)
    angle = np.zeros_like(recorded)
    start = 0.0
    for i, t0 in enumerate(truth):
        goal = 0.35 if i % 2 == 0 else -0.30
        m = recorded >= t0
        angle[m] = start + (goal - start) * min_jerk((recorded[m] - t0) / 4.0)
        start = goal
    t = np.arange(0.0, recorded[-1], 1.0 / cfg.resample_hz)
    starts, onsets = _onsets(t, np.interp(t, recorded, angle), cfg)
    assert len(onsets) == len(truth)
    assert np.all((onsets - truth >= -0.02) & (onsets - truth <= 0.1))
    assert np.all(starts[1:] - truth[1:] > 0.2)


def _reaction(rate: float, seed: int):
    """A torque-like reaction at ``rate`` Hz with 0.03 Nm of noise: a loading through a
    bone contact (the slope × 4), a stop at 4.5 Nm with a slow relaxation, a second loading
    through the plastic region with three cracks (−0.35 Nm) and one right at a stop, and at
    the end a release to nothing (the tooth coming out) while still pushed. Returns the
    time, the reaction, the pushing mask and the crack times."""
    t = np.arange(0.0, 30.0, 1.0 / rate)
    y = np.zeros_like(t)
    pushing = np.zeros(len(t), dtype=bool)
    # 1-3.6 s: 1 Nm/s, bone at 3 s (4 Nm/s), stop at 4.5 Nm, relaxation, back to 0 by 7 s
    stop1 = 3 + 2.5 / 4
    a = (t >= 1) & (t < 3)
    y[a] = t[a] - 1
    b = (t >= 3) & (t < stop1)
    y[b] = 2 + 4 * (t[b] - 3)
    pushing[(t >= 1) & (t < stop1)] = True
    c = (t >= stop1) & (t < 5)
    y[c] = 4.5 - 0.3 * (t[c] - stop1)
    back = 4.5 - 0.3 * (5 - stop1)
    d = (t >= 5) & (t < 7)
    y[d] = back * (1 - (t[d] - 5) / 2)
    # 8-17.5 s: plastic loading towards 3 Nm, cracks at 11, 14.5 and 17.5 s, the push
    # stopping right at the last one; unloaded by 21 s
    e = (t >= 8) & (t < 17.5)
    y[e] = 3.0 * np.tanh((t[e] - 8) / 3.0)
    cracks = [11.0, 14.5, 17.5]
    for tc in cracks[:2]:
        y[e & (t >= tc)] -= 0.35
    pushing[e] = True
    held = 3.0 * np.tanh(9.5 / 3.0) - 1.05
    f = (t >= 17.5) & (t < 19)
    y[f] = held
    g = (t >= 19) & (t < 21)
    y[g] = held * (1 - (t[g] - 19) / 2)
    # 22-25 s: pushed again, then released to nothing at 25 s
    h = (t >= 22) & (t < 25)
    y[h] = 0.5 * (t[h] - 22)
    pushing[t >= 22] = True
    rng = np.random.default_rng(seed)
    return t, y + rng.normal(0, 0.03, len(t)), pushing, np.array(cracks)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize(("pose_hz", "wrench_hz"), [(90.0, 400.0), (100.0, 130.0),
                                                    (55.0, 25.0)])
def test_cracks_found_and_slope_changes_ignored(pose_hz, wrench_hz, seed, transform):
    """The reaction recorded by a wrench at ``wrench_hz`` and interpolated onto pose stamps
    at ``pose_hz`` (as the alignment does): exactly the three cracks are found, each within
    one wrench period; the bone contact, the stops, the relaxation and the release to
    nothing are not cracks."""
    tw, yw, pw, cracks = _reaction(wrench_hz, seed)
    tp = np.arange(0.0, 30.0, 1.0 / pose_hz)
    y = np.interp(tp, tw, yw)
    pushing = np.interp(tp, tw, pw.astype(float)) > 0.5
    lag = int(np.ceil(pose_hz / wrench_hz))
    found = detect_cracks(tp, y, pushing, transform.crack_threshold,
                          transform.crack_min_separation_s, lag, transform.crack_trend_samples)
    assert len(found) == len(cracks)
    assert np.all(np.abs(tp[found] - cracks) <= 1.0 / wrench_hz + 1.0 / pose_hz)


def _segmentation_problems(seed: int, count: int) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Piecewise-linear problems of many lengths (too short to split, a few samples, up to
    beyond ``DENSE_MAX``), on uniform and uneven ``x``, with ties (a response on a coarse
    grid, a constant response) and a flat covariate, under small and large penalties."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        n = int(rng.choice([1, 5, 7, int(rng.integers(8, 60)), int(rng.integers(100, 280)),
                            pelt.DENSE_MAX + int(rng.integers(1, 40))]))
        x, y, _ = _piecewise_linear(rng, max(n, 100), int(rng.integers(1, 4)),
                                    float(rng.uniform(0.01, 0.3)), uniform=i % 2 == 0)
        x, y = x[:n], y[:n]
        if i % 5 == 1:
            y = np.round(y, 1)
        if i % 9 == 2:
            y = np.full(n, 0.25)
        if i % 11 == 3:
            x = np.full(n, 1.0)
        out.append((y, x, bic_penalty(float(rng.uniform(0.01, 0.5)), n)
                    * float(rng.uniform(0.2, 3.0))))
    return out


@pytest.mark.parametrize("min_size", [2, 3, 5])
@pytest.mark.parametrize("seed", range(3))
def test_segmentations_solved_together_are_those_solved_one_by_one(seed, min_size):
    """``pelt_linear_many`` (the problems stacked, ends in blocks) returns, problem by
    problem, exactly ``pelt_linear``'s segmentation (itself cross-checked against ruptures),
    including ties, flat covariates, problems too short to split and problems beyond
    ``DENSE_MAX``."""
    problems = _segmentation_problems(seed, 40)
    together = pelt.pelt_linear_many(problems, min_size)
    assert together == [pelt_linear(y, x, p, min_size) for y, x, p in problems]
    assert any(len(y) <= pelt.DENSE_MAX for y, _, _ in problems)
    assert any(len(y) > pelt.DENSE_MAX for y, _, _ in problems)
    assert any(len(e) > 2 for e in together)   # the problems hold changes


def test_segmentations_solved_together_fill_the_cost_chunks_in_any_size(monkeypatch):
    """The costs computed a few ends at a time (``COST_CHUNK`` smaller than the block of
    ``min_size`` ends, not a multiple of it, or larger than every problem) give the same
    segmentations."""
    problems = _segmentation_problems(7, 12)
    expected = [pelt_linear(y, x, p, 4) for y, x, p in problems]
    for chunk in (1, 6, 10, 10_000):
        monkeypatch.setattr(pelt, "COST_CHUNK", chunk)
        assert pelt.pelt_linear_many(problems, 4) == expected


def test_slowdowns_and_plateaus_found_together_are_those_found_one_by_one(transform):
    """``slowdown_onsets`` and ``plateau_onsets`` on many movements give, movement by
    movement, ``slowdown``'s and ``plateau_onset``'s onset (or None)."""
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 2.0, 1.0 / transform.resample_hz)
    moves, contours = [], []
    for i in range(12):
        goal, slow_at = float(rng.uniform(0.1, 0.3)), float(rng.uniform(0.2, 0.8))
        speed = np.where(t < slow_at, 1.0, float(rng.choice([0.2, 0.5, 1.0])))
        angle = np.minimum(np.cumsum(speed) / transform.resample_hz * goal / 1.2, goal)
        angle = angle + rng.normal(0, 1e-3, len(t))
        torque = np.where(angle < 0.1, 8.0 * angle, 0.8 + float(rng.uniform(0.1, 2)) * (
            angle - 0.1)) + rng.normal(0, 0.01, len(t))
        d = 1 if i % 2 else -1
        span = slice(0, int(rng.integers(3, len(t))))
        moves.append((t[span], d * angle[span], d))
        contours.append((d * (angle[span] - 0.02), d * torque[span], d))
    args = (1e-3, transform.slowdown_speed_ratio, transform.min_speed_rad_per_s,
            transform.slowdown_min_duration_s, 3)
    found = slowdown_onsets(moves, *args)
    assert found == [slowdown(*m, *args) for m in moves]
    assert any(k is not None for k in found) and None in found
    pargs = (0.01, transform.plateau_slope_ratio, transform.plateau_min_span_rad,
             transform.plateau_min_advance_rad, 3)
    found = plateau_onsets(contours, *pargs)
    assert found == [plateau_onset(*c, *pargs) for c in contours]
    assert any(k is not None for k in found)
