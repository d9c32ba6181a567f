"""The batched closed loop against the plain-Python reference, safety limits, stability."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import CFG
from sim_reference import simulate_one
from toothpbd.errors import ConfigError
from toothpbd.learning.detector import FallDetector
from toothpbd.simulation.closed_loop import (
    GRID,
    STOP_REMOVED,
    Models,
    SideTables,
    beyond_range,
    bone_pushes,
    simulate,
)
from toothpbd.simulation.params import check_simulate
from toothpbd.simulation.stability import closed_loop_eigenvalues


def tables(initial_slope: float, decay: float = 0.9, drop: float = 0.0,
           bone: int = 0) -> SideTables:
    s = GRID
    return SideTables(
        reference=s**3 * (10 - 15 * s + 6 * s * s),            # minimum jerk
        fz=0.5 + 0.5 * np.sin(np.pi * s),
        reaction=np.tanh(2.5 * s) / np.tanh(2.5),               # elastic-plastic shape
        initial_slope_01=2.5 / np.tanh(2.5),
        slope_decay=decay, trend_a=0.2, trend_b=0.5, initial_slope=initial_slope,
        removal_slope=5.0, drop_slope_01=drop, floor_01=0.3, bone_pushes=bone)


#: a detector that sees the tooth of :func:`tables` give way through a short filter
DETECTOR = FallDetector(filter_tau_s=0.02, rate_hz=50.0, drop_fraction=0.01,
                        min_advance_rad=0.002, lead_fraction=0.3, lead_samples=5,
                        plateau_fraction=0.7, probe_rad=0.02)


def models(jaw: str, detector: bool = True, det: FallDetector = DETECTOR) -> Models:
    return Models(jaw, tables(16.0, drop=1.5, bone=3), tables(13.0, 0.92),
                  det if detector else None)


SIM = replace(CFG.simulate, duration_s=120.0)


@pytest.mark.parametrize("jaw", ["pig", "plastic"])
def test_batch_equals_scalar_reference_for_each_member(jaw):
    scales = np.array([1.0, 0.8, 1.25, 0.95])
    m = models(jaw)
    batch = simulate(m, SIM, scales, keep=len(scales))
    for i, s in enumerate(scales):
        ref = simulate_one(m, SIM, float(s))
        assert batch.stop[i] == ref["stop"]
        assert batch.stop_time_s[i] == pytest.approx(ref["stop_time_s"], abs=1e-12)
        assert batch.primitives[i] == ref["primitives"]
        assert batch.detector_fired[i] == ref["fired"]
        for key in ("pushes_beyond", "pushes_beyond_stopped", "pushes_gave_way",
                    "pushes_gave_way_stopped"):
            assert getattr(batch, key)[i] == ref[key], f"{jaw} trial {i} {key}"
        for key in ("first_ultimate_s", "first_fired_s"):
            np.testing.assert_equal(getattr(batch, key)[i], ref[key])
        n = len(ref["theta"])
        for key in ("theta", "ref", "torque", "fz"):
            np.testing.assert_allclose(batch.traces[key][:n, i], ref[key], rtol=0, atol=1e-12,
                                       err_msg=f"{jaw} trial {i} {key}")
    single = simulate(m, SIM, scales[:1], keep=1)  # N = 1 (it stops when its trial does)
    n = len(single.traces["theta"])
    np.testing.assert_allclose(single.traces["theta"][:, 0], batch.traces["theta"][:n, 0],
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("jaw", ["pig", "plastic"])
def test_the_named_rules_act_alike_in_both_implementations(jaw):
    """The loose and phase-3 slope ratios, the F_z press ramp and the plastic phase-1
    goal fraction, away from their defaults, change both implementations alike."""
    cfg = replace(SIM, loose_slope_ratio=0.8, pig_phase3_slope_ratio=0.97,
                  fz_press_ramp_primitives=2, plastic_phase1_goal_fraction=0.6)
    check_simulate(cfg)
    scales = np.array([1.0, 0.9])
    m = models(jaw)
    batch = simulate(m, cfg, scales, keep=len(scales))
    default = simulate(m, SIM, scales, keep=len(scales))
    assert not np.array_equal(batch.traces["fz"], default.traces["fz"])
    for i, s in enumerate(scales):
        ref = simulate_one(m, cfg, float(s))
        assert batch.primitives[i] == ref["primitives"]
        n = len(ref["theta"])
        for key in ("theta", "ref", "fz"):
            np.testing.assert_allclose(batch.traces[key][:n, i], ref[key], rtol=0, atol=1e-12,
                                       err_msg=f"{jaw} trial {i} {key}")
    with pytest.raises(ConfigError, match="loose_slope_ratio"):
        check_simulate(replace(cfg, loose_slope_ratio=1.5))


def test_beyond_the_demonstrated_range_the_tooth_gives_way_in_both_implementations():
    """Lingual goals past the learned range: the torque falls, the crossing time of the
    model's ultimate strength and the detector's first firing agree with the reference."""
    cfg = replace(SIM, pig_lingual_goal_start_rad=0.55, pig_lingual_goal_growth_rad=0.05)
    scales = np.array([1.0, 0.9])
    m = models("pig")
    batch = simulate(m, cfg, scales, keep=len(scales))
    assert np.isfinite(batch.first_ultimate_s).all()
    for i, s in enumerate(scales):
        ref = simulate_one(m, cfg, float(s))
        for key in ("first_ultimate_s", "first_fired_s"):
            np.testing.assert_equal(getattr(batch, key)[i], ref[key])
        n = len(ref["theta"])
        np.testing.assert_allclose(batch.traces["torque"][:n, i], ref["torque"], rtol=0,
                                   atol=1e-12)
    # the fall itself: linear from the shape's end value down to the floor
    np.testing.assert_allclose(beyond_range(np.array([1.2, -1.2, 1.5, 3.0]), 1.0, 1.5, 0.3),
                               [0.7, 0.7, 0.3, 0.3])


def test_trials_loosen_and_are_removed():
    r = simulate(models("pig", detector=False), replace(SIM, duration_s=300.0), np.ones(3))
    assert (r.stop == STOP_REMOVED).all()
    assert (r.final_slope < 5.0).all()
    rmse = np.sqrt(r.sq_error / r.n_samples)
    assert (rmse < 0.05).all() and (r.static_error < SIM.goal_tolerance_rad).all()


def test_unstable_gains_are_rejected_naming_the_keys():
    with pytest.raises(ConfigError, match="spectral radius") as info:
        check_simulate(replace(CFG.simulate, k_i=5000.0))
    assert "k_i=5000.0" in str(info.value)
    radius = np.abs(closed_loop_eigenvalues(CFG.simulate, 20.0)).max()
    assert radius < 1.0


def test_diverging_trial_stops_with_its_reason():
    cfg = replace(SIM, max_abs_omega_rad_s=0.05)
    r = simulate(models("pig", detector=False), cfg, np.ones(2))
    assert (r.stop == 3).all()  # diverged: |ω| beyond the bound
    assert (r.stop_time_s < cfg.duration_s).all()


@settings(max_examples=15, deadline=None)
@given(max_angle=st.floats(0.3, 1.2), max_velocity=st.floats(0.05, 1.0),
       fz_osc=st.floats(0.0, 20.0), growth=st.floats(0.0, 0.2), duration=st.floats(0.5, 5.0),
       scale=st.floats(0.5, 2.0))
def test_commands_never_exceed_the_safety_limits(max_angle, max_velocity, fz_osc, growth,
                                                 duration, scale):
    cfg = replace(CFG.simulate, duration_s=60.0, max_angle_rad=max_angle,
                  max_velocity_rad_s=max_velocity, fz_oscillation_N=fz_osc,
                  pig_lingual_goal_growth_rad=growth, primitive_duration_s=duration,
                  pig_lingual_goal_start_rad=min(0.15, max_angle),
                  pig_buccal_goal_rad=-min(0.25, max_angle),
                  plastic_lingual_goal_rad=min(0.9, max_angle),
                  plastic_buccal_goal_rad=-min(0.7, max_angle))
    check_simulate(cfg)
    for jaw in ("pig", "plastic"):
        r = simulate(models(jaw), cfg, np.array([scale, 1.0]), keep=0)
        assert (r.max_ref <= cfg.max_angle_rad + 1e-12).all()
        assert (r.max_ref_rate <= cfg.max_velocity_rad_s + 1e-9).all()
        assert (r.max_fz <= cfg.max_fz_N + 1e-12).all()


def test_pig_bone_phase_answers_the_first_lingual_pushes_elastically():
    cfg = replace(SIM, pig_bone_pushes=2, pig_bone_stiffness_factor=2.0)
    r = simulate(models("pig", detector=False), cfg, np.ones(1), keep=1)
    tr = r.traces
    side = tr["side"][:, 0]
    prim = np.concatenate([[0], np.cumsum(np.diff(side) != 0)])
    first = (prim == 0) & (tr["theta"][:, 0] > 0.05)
    # the trace holds the torque of the step before the angle it is next to
    ratio = tr["torque"][first, 0] / tr["theta"][first, 0]
    np.testing.assert_allclose(ratio, 2.0 * 16.0, rtol=0.08)   # factor × initial slope
    assert r.slope_per_primitive[0, 4] == r.slope_per_primitive[0, 0]  # no loosening yet
    later = (prim == 6) & (tr["theta"][:, 0] > 0.05)
    assert np.all(tr["torque"][later, 0] / tr["theta"][later, 0] < 2.0 * 16.0 * 0.9)


def test_a_bone_push_into_the_plastic_region_loosens_the_tooth():
    """The demonstrations' lingual slopes fall push by push through the bone phase, so a
    push against the bone that takes the fibres past ``plastic_onset`` loosens the tooth
    by the learned decay, as any other; pushes short of it leave the slope as it is."""
    m = models("pig", detector=False)
    # range of the first lingual push: s0 · τ_max / slope (rad), τ_max on the trend
    inv_range = 16.0 / (m.lingual.initial_slope_01 * (0.2 * 16.0 + 0.5))
    deep = replace(SIM, pig_bone_pushes=3, pig_lingual_goal_growth_rad=0.0,
                   pig_lingual_goal_start_rad=0.85 / inv_range)
    short = replace(deep, pig_lingual_goal_start_rad=0.5 / inv_range)
    s_deep = simulate(m, deep, np.ones(1), keep=1).slope_per_primitive[0]
    s_short = simulate(m, short, np.ones(1), keep=1).slope_per_primitive[0]
    # columns alternate lingual, buccal; the second lingual push (column 2) is still bone
    np.testing.assert_allclose(s_deep[[0, 2, 4]], 16.0 * 0.9 ** np.arange(3), rtol=1e-12)
    np.testing.assert_array_equal(s_short[[0, 2, 4]], [16.0, 16.0, 16.0])


@pytest.mark.parametrize("blind", [False, True])
def test_pushes_beyond_the_ultimate_strength_are_counted_alike_in_both_implementations(blind):
    """Per trial, the watched pushes beyond the model's ultimate strength, those in which
    the tooth then gave way, and those of each the detector stopped, as the scalar
    reference counts them; a detector that cannot fire (it asks the angle to advance
    10 rad past the peak) stops none of the pushes that give way."""
    det = replace(DETECTOR, min_advance_rad=10.0) if blind else DETECTOR
    cfg = replace(SIM, pig_lingual_goal_growth_rad=0.05, duration_s=120.0)
    scales = np.array([1.0, 0.8, 1.25, 0.95])
    m = models("pig", det=det)
    batch = simulate(m, cfg, scales, keep=0)
    keys = ("pushes_beyond", "pushes_beyond_stopped", "pushes_gave_way",
            "pushes_gave_way_stopped")
    for i, s in enumerate(scales):
        ref = simulate_one(m, cfg, float(s))
        assert [int(getattr(batch, k)[i]) for k in keys] == [ref[k] for k in keys], i
        pushes = np.flatnonzero(batch.gave_way_at_push[i])
        assert [(int(j) + 1, bool(batch.gave_way_stopped_at_push[i, j])) for j in pushes] \
            == ref["gave_way_pushes"], i
    bone = bone_pushes(m, cfg)
    assert bone > 0 and not batch.gave_way_at_push[:, :bone].any()   # the bone is not watched
    assert batch.gave_way_at_push[:, bone:].any()
    np.testing.assert_array_equal(batch.gave_way_at_push.sum(axis=1), batch.pushes_gave_way)
    np.testing.assert_array_equal(batch.gave_way_stopped_at_push.sum(axis=1),
                                  batch.pushes_gave_way_stopped)
    assert (batch.pushes_gave_way > 0).any()
    assert (batch.pushes_gave_way <= batch.pushes_beyond).all()
    if blind:
        assert (batch.pushes_beyond_stopped == 0).all()
    else:
        assert (batch.pushes_gave_way_stopped > 0).any()
        # a push that ends at the ultimate strength without the tooth giving way
        assert (batch.pushes_beyond > batch.pushes_gave_way).any()


def test_the_pushes_giving_way_are_tallied_push_by_push():
    """gave_way_by_push on known outcomes: three trials, two bone pushes; the tooth gives
    way in lingual push 3 of all three (the detector stops two) and in push 5 of one
    (stopped); pushes in which it never gives way are left out."""
    from toothpbd.simulation.metrics import gave_way_by_push

    gave = np.zeros((3, 6), dtype=bool)
    stopped = np.zeros_like(gave)
    gave[:, 2] = True
    stopped[[0, 2], 2] = True
    gave[1, 4] = stopped[1, 4] = True
    r = SimpleNamespace(gave_way_at_push=gave, gave_way_stopped_at_push=stopped)
    assert gave_way_by_push(r, 2) == [
        {"lingual_push": 3, "watched_push": 1, "giving_way": 3, "stopped": 2},
        {"lingual_push": 5, "watched_push": 3, "giving_way": 1, "stopped": 1}]


def test_the_flat_summary_gives_the_share_stopped_of_the_first_watched_push():
    """simulate_summary: the first watched push's share is its stopped / giving way
    (watched_push 1, whatever its lingual number); null where no push gives way."""
    from toothpbd.pipeline.summary import simulate_summary

    def jaw(by_push):
        return {"stop": {"removed": 3}, "detector": {
            "trials_firing": 3, "share_of_pushes_giving_way_stopped": 0.5,
            "pushes_giving_way_by_push": by_push}}

    flat = simulate_summary({"config": {"n_trials": 3}, "pig": jaw([
        {"lingual_push": 4, "watched_push": 1, "giving_way": 8, "stopped": 2},
        {"lingual_push": 5, "watched_push": 2, "giving_way": 8, "stopped": 8}]),
        "plastic": jaw([])})
    assert flat["pig_detector_share_of_first_watched_pushes_giving_way_stopped"] == 0.25
    assert flat["plastic_detector_share_of_first_watched_pushes_giving_way_stopped"] is None


@pytest.mark.parametrize("jaw", ["pig", "plastic"])
def test_compacting_finished_trials_changes_no_outcome(jaw):
    """Trials dropped from the arrays once finished end exactly as when they ride along."""
    scales = np.exp(np.random.default_rng(1).normal(0.0, 0.3, 40))
    m = models(jaw)
    cfg = replace(SIM, duration_s=200.0)
    a = simulate(m, cfg, scales, keep=2, compact_min=1)
    b = simulate(m, cfg, scales, keep=2, compact_min=10**9)
    assert len(np.unique(a.stop_time_s)) > 5          # trials end at different times
    for key in ("stop", "stop_time_s", "primitives", "detector_fired", "sq_error", "n_samples",
                "static_error", "overshoot", "max_ref", "max_ref_rate", "max_fz",
                "final_slope", "slope_per_primitive", "first_ultimate_s", "first_fired_s",
                "pushes_beyond", "pushes_beyond_stopped", "pushes_gave_way",
                "pushes_gave_way_stopped", "gave_way_at_push", "gave_way_stopped_at_push"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    for key in a.traces:
        np.testing.assert_array_equal(a.traces[key], b.traces[key], err_msg=key)


def test_the_loop_reads_the_tooth_as_the_learned_detector_does():
    """The detector in the loop filters θ and τ_env itself (the robot's causal filter,
    Eq (4-7)) and then steps the learned detector: on one push it fires on the sample
    where the learned detector, given the causally filtered push, fires."""
    from toothpbd.analysis.preprocess import lowpass
    from toothpbd.learning.detector import calibrate_detector
    from toothpbd.simulation.detector import watch
    from toothpbd.simulation.state import Watch

    det = calibrate_detector(CFG.learn, 0.2, 50.0)
    dt = 1.0 / det.rate_hz
    t = np.arange(0.0, 5.0, dt)
    theta = np.minimum(0.1 * t, 0.45)
    tau = 3.0 * np.tanh(theta / 0.1) - np.clip((theta - 0.3) / 0.02, 0, 1) * 0.3
    causal = lowpass(np.column_stack([theta, tau]), det.filter_tau_s, dt, zero_phase=False)
    expected = det.fire_time(t, causal[:, 0], causal[:, 1])
    w = Watch.empty(det, 1)
    fired_at = None
    for k in range(len(t)):
        watch(det, w, theta[k:k + 1], tau[k:k + 1], np.array([True]))
        if w.fired[0] and fired_at is None:
            fired_at = t[k]
    assert expected is not None and fired_at == pytest.approx(expected)
