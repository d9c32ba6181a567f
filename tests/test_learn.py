"""Policy, reaction model and ultimate-strength detector on the default dataset."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from conftest import CFG, TOPICS
from toothpbd.analysis.analyse import analyse_dataset
from toothpbd.data.ingest import ingest_dataset
from toothpbd.data.recording import load_truths
from toothpbd.learning.detector import (
    FallDetector,
    ThesisDetector,
    calibrate_detector,
    learn_thesis_detector,
    push_segments,
    robot_view,
    score_detector,
    split_demos,
    watched_pushes,
)
from toothpbd.learning.gmr import ModelError, load_gmm, save_model
from toothpbd.learning.policy import learn_policy
from toothpbd.learning.reaction import learn_reaction
from toothpbd.learning.segments import primitive_segments


@pytest.fixture(scope="module")
def processed(default_dataset):
    ing = ingest_dataset(default_dataset, CFG.validation, CFG.repair, CFG.align, TOPICS)
    res = analyse_dataset(ing.samples, ing.setups, CFG.transform)
    return res.samples, res.primitives


@pytest.fixture(scope="module")
def truths(default_dataset):
    return load_truths(default_dataset)


@pytest.mark.parametrize(("jaw", "side"), [("pig", "lingual"), ("pig", "buccal"),
                                           ("plastic", "lingual"), ("plastic", "buccal")])
def test_policy_reproduces_the_primitives(processed, jaw, side):
    samples, prims = processed
    segs = list(primitive_segments(samples, prims[(prims.jaw == jaw) & (prims.side == side)]))
    model, m = learn_policy(jaw, side, segs, CFG.learn, seed=0)
    assert model.gmm.n_components == 4 and m["converged"]
    t = np.linspace(0, 1, 21)
    mean, cov = model.angle(t)
    assert mean[0, 0] < 0.15 and mean[-1, 0] > 0.85   # from the start to the goal
    assert (np.diff(mean[:, 0]) > -0.02).all()          # no turning back on the way
    assert (cov[:, 0, 0] > 0).all()
    assert m["reproduction_rmse_normalised"] < 0.12
    assert (model.goal_rad > 0) == (side == "lingual")


def test_reaction_model_rescales_to_a_slope_and_max_torque(processed):
    samples, prims = processed
    g = prims[(prims.jaw == "pig") & (prims.side == "buccal")]
    model, _ = learn_reaction("pig", "buccal", list(primitive_segments(samples, g)),
                              prims[prims.jaw == "pig"], CFG.learn, seed=0)
    theta = -np.linspace(0, 0.6, 601)
    tq = model.torque(theta, slope_Nm_per_rad=12.0, max_torque_Nm=3.0)
    assert (tq <= 1e-9).all()                                  # buccal: negative torque
    slope = (tq[5] - tq[0]) / (theta[5] - theta[0])
    assert slope == pytest.approx(12.0, rel=0.15)
    theta_range = model.initial_slope_01 * 3.0 / 12.0
    beyond = theta < -theta_range * 1.05
    np.testing.assert_allclose(tq[beyond], tq[beyond][0], atol=1e-12)   # constant beyond
    assert abs(tq).max() == pytest.approx(3.0, rel=1e-6)
    assert tq[0] == pytest.approx(0.0, abs=1e-12)
    rules = model.rules
    assert 0.5 < rules["slope_decay_per_primitive"] < 1.0      # the slope falls
    assert rules["removal_slope_Nm_per_rad"] < rules["initial_slope_Nm_per_rad"]


def _held_out(processed, truths, det_of):
    samples, prims = processed
    t = CFG.transform
    view = robot_view(samples, t.filter_tau_s, t.resample_hz, t.filter_mode == "zero_phase")
    pushes = watched_pushes(prims, samples)
    train, test = split_demos(prims, CFG.learn.detector_train_fraction)
    det = det_of(view, pushes[pushes.demo_id.isin(train)])
    return det, score_detector(det, list(push_segments(view, pushes[pushes.demo_id.isin(test)])),
                               truths, CFG.learn.detector_tolerance_s)


def test_detector_on_held_out_demonstrations(processed, truths):
    """On the signals the robot sees, the detector finds the rig's ultimate-strength
    crossings of the held-out demonstrations: precision and recall >= 0.9, median delay
    within 0.2 s (the first one here had 0.83 / 0.29 and a delay of the wrong sign)."""
    t = CFG.transform
    _, scores = _held_out(processed, truths,
                            lambda v, p: calibrate_detector(CFG.learn, t.filter_tau_s,
                                                            t.resample_hz))
    assert scores["true_positives"] + scores["false_negatives"] >= 10
    assert scores["precision"] >= 0.9
    assert scores["recall"] >= 0.9
    assert abs(scores["median_delay_s"]) <= 0.2


def test_the_thesis_detector_is_scored_the_same_way_as_the_baseline(processed, truths):
    """The GMM of Fig 6-11, trained on the training demonstrations' causal pushes, scored
    on the same held-out pushes and truth: a baseline below the detector."""
    t = CFG.transform
    _, ours = _held_out(processed, truths,
                        lambda v, p: calibrate_detector(CFG.learn, t.filter_tau_s,
                                                        t.resample_hz))
    thesis, base = _held_out(processed, truths, lambda v, p: learn_thesis_detector(
        primitive_segments(v, p), CFG.learn, 0, t.resample_hz)[0])
    assert thesis.gmm.n_components == 2
    assert base["true_positives"] + base["false_negatives"] == \
        ours["true_positives"] + ours["false_negatives"]
    f1 = {k: 2 * r["true_positives"] / (2 * r["true_positives"] + r["false_positives"]
                                       + r["false_negatives"]) for k, r in
          (("ours", ours), ("thesis", base))}
    assert f1["thesis"] < f1["ours"]


def test_the_thesis_detector_times_a_firing_on_the_samples_it_scored():
    """The firing index points into the outward lingual samples; its time is theirs, not
    that of the same index in the whole push (which starts on the buccal side)."""
    gmm = load_gmm_like()
    det = ThesisDetector(gmm, 0.01, 0.05, 4, -50.0, 50.0)
    t = np.arange(40) * 0.02
    angle = np.linspace(-0.2, 0.2, 40)            # the first half on the buccal side
    torque = np.where(angle > 0, 2.0 * angle, angle)
    out = np.flatnonzero(angle > 0)
    i = det.fires(angle[out], torque[out])
    assert i is not None
    assert det.fire_time(t, angle, torque) == pytest.approx(t[out][i])
    assert det.fire_time(t, angle, torque) > t[i]


def load_gmm_like():
    from toothpbd.learning.gmr import GMM

    return GMM(np.array([0.5, 0.5]), np.array([[0.0, 0.0], [1.0, 1.0]]),
               np.array([np.eye(2), np.eye(2)]))


def _push(give_way_at: float | None, hold_after: float | None = None, back: bool = False):
    """Causal signals of a lingual push at 0.1 rad/s from 0 to 0.4 rad, 50 Hz, through the
    filter of Eq (4-7): an elastic-plastic contour (3 Nm tanh) that gives way by 10 %
    beyond ``give_way_at`` (rad), or is held from ``hold_after`` (s) while it relaxes,
    or turns back at 0.3 rad. Held, the torque relaxes from one filter lag (5 τ) after
    the hold on: a relaxation within the lag of the stop looks, through the filter,
    like giving way while the angle still creeps out (docs/learn.md)."""
    from toothpbd.analysis.preprocess import lowpass

    dt = 0.02
    t = np.arange(0, 4.0, dt)
    angle = np.minimum(0.1 * t, 0.4)
    if back:
        angle = np.where(t < 3.0, np.minimum(0.1 * t, 0.3), np.maximum(0.3 - 0.1 * (t - 3.0), 0))
    if hold_after is not None:
        angle = np.minimum(angle, 0.1 * hold_after)
    torque = 3.0 * np.tanh(angle / 0.1)
    if give_way_at is not None:
        torque = torque - np.clip((angle - give_way_at) / 0.02, 0, 1) * 0.3
    if hold_after is not None:
        torque = torque - np.clip(t - hold_after - 5 * 0.2, 0, None) * 0.3
    causal = lowpass(np.column_stack([angle, torque]), 0.2, dt, zero_phase=False)
    return t, causal[:, 0], causal[:, 1]


def test_the_detector_fires_where_a_known_push_gives_way():
    """Known truth: the push gives way at 0.3 rad (at 3.0 s): it fires within 0.3 s; a push
    that only saturates, that is held while its torque then relaxes, or that turns back
    and unloads, never fires."""
    det = calibrate_detector(CFG.learn, 0.2, 50.0)
    t, a, q = _push(0.3)
    fired = det.fire_time(t, a, q)
    assert fired is not None and 3.0 <= fired <= 3.3
    assert det.fire_time(*_push(None)) is None
    assert det.fire_time(*_push(None, hold_after=2.5)) is None
    assert det.fire_time(*_push(None, back=True)) is None


def test_the_detector_catches_a_fast_push_whose_contour_flattens_only_at_its_peak():
    """Known truth: a linear 20 Nm/rad contour to 0.3 rad that then gives way by 30 % over
    0.05 rad, pushed at 0.2 rad/s through the robot's filter (τ = 0.2 s, 50 Hz). The
    only probe step flatter than the stiffest is the one that holds the peak; read
    while the torque still holds, it is the plateau, and the detector fires once the
    fall shows (within 0.4 s of the give-way at 1.5 s). A plateau asked for by the
    time of the running maximum, which the led torque reaches early on a fast push,
    never came on this push."""
    from toothpbd.analysis.preprocess import lowpass

    dt = 0.02
    t = np.arange(0, 2.5, dt)
    angle = np.minimum(0.2 * t, 0.4)
    torque = 20.0 * np.minimum(angle, 0.3) - np.clip((angle - 0.3) / 0.05, 0, 1) * 0.3 * 6.0
    causal = lowpass(np.column_stack([angle, torque]), 0.2, dt, zero_phase=False)
    det = calibrate_detector(CFG.learn, 0.2, 50.0)
    fired = det.fire_time(t, causal[:, 0], causal[:, 1])
    assert fired is not None and 1.5 <= fired <= 1.9
    # the same contour, held at 0.3 rad where it peaks: no fall, no firing
    held = np.minimum(angle, 0.3)
    causal = lowpass(np.column_stack([held, 20.0 * held]), 0.2, dt, zero_phase=False)
    assert det.fire_time(t, causal[:, 0], causal[:, 1]) is None


def test_the_fall_past_the_ultimate_strength_is_the_median_slope_to_the_deepest_fall():
    """Known truth: three outward movements peak at 60 % of their largest angle and fall
    linearly to 0.9, 0.8 and 0.5 of the peak by it, a fourth never falls. The fall is
    the median slope (torque/peak per unit of angle/largest angle: 0.25, 0.5, 1.25)
    and the floor the deepest fall (0.5): a movement's own lowest torque is where the
    demonstrator stopped, not where the tooth stops giving way."""
    from toothpbd.learning.reaction import post_peak_fall

    class P:
        side = "lingual"

    def movement(low: float | None) -> pd.DataFrame:
        x = np.linspace(0.0, 1.0, 101)
        y = np.where(x <= 0.6, x / 0.6, 1.0 - (1.0 - (low if low else 1.0)) * (x - 0.6) / 0.4)
        if low is None:
            y = np.tanh(3 * x) / np.tanh(3)
        return pd.DataFrame({"ox_rad": 0.4 * x, "tx_Nm": 3.0 * y,
                             "t_s": np.arange(101) * 0.02})

    fall = post_peak_fall([(P(), movement(v)) for v in (0.9, 0.8, 0.5, None)])
    assert fall["post_peak_movements"] == 3
    assert fall["post_range_drop_slope_01"] == pytest.approx(0.5, abs=1e-9)
    assert fall["post_range_floor_01"] == pytest.approx(0.5, abs=1e-9)


def test_the_learned_pig_loop_equals_the_scalar_reference_and_stops_what_gives_way(processed):
    """On the models learned from the default dataset (both pig policies and reaction
    models, the detector of ``learn:``), 20 closed-loop trials of Ch 7-1: trial by trial
    the batched loop and the scalar reference (tests/sim_reference.py) stop alike,
    fire alike and count alike the pushes beyond the model's ultimate strength and
    those in which the tooth gave way, push by push; and the detector stops at least three quarters
    of those (on the built-in data 542 of 651 over 200 trials, docs/simulate.md)."""
    from sim_reference import simulate_one
    from toothpbd.pipeline.learn import side_models
    from toothpbd.pipeline.simulate import jaw_generators
    from toothpbd.simulation.closed_loop import Models, bone_pushes, side_tables, simulate

    samples, prims = processed
    sides = {side: side_tables(m.policy, m.reaction)       # as learn_gmr learns them
             for (_, side), m in side_models(samples, prims, CFG.learn, CFG.seed,
                                             ("pig",)).items()}
    t = CFG.transform
    models = Models("pig", sides["lingual"], sides["buccal"],
                    calibrate_detector(CFG.learn, t.filter_tau_s, t.resample_hz))
    s = CFG.simulate
    scale = np.exp(jaw_generators(CFG.seed)["pig"].normal(0.0, s.slope_perturbation, 20))
    batch = simulate(models, s, scale, keep=0)
    keys = ("pushes_beyond", "pushes_beyond_stopped", "pushes_gave_way",
            "pushes_gave_way_stopped")
    for i, k in enumerate(scale):
        ref = simulate_one(models, s, float(k))
        assert (batch.stop[i], batch.primitives[i], batch.detector_fired[i]) == \
            (ref["stop"], ref["primitives"], ref["fired"]), i
        assert [int(getattr(batch, key)[i]) for key in keys] == [ref[key] for key in keys]
        np.testing.assert_equal(batch.first_fired_s[i], ref["first_fired_s"])
        pushes = np.flatnonzero(batch.gave_way_at_push[i])
        assert [(int(j) + 1, bool(batch.gave_way_stopped_at_push[i, j])) for j in pushes] \
            == ref["gave_way_pushes"], i
    assert batch.pushes_gave_way.sum() > 0
    assert batch.pushes_gave_way_stopped.sum() >= 0.75 * batch.pushes_gave_way.sum()
    bone = bone_pushes(models, s)       # the pushes that meet the bone are not watched
    assert bone > 0 and not batch.gave_way_at_push[:, :bone].any()
    assert batch.gave_way_at_push[:, bone].any()


def test_the_robot_view_is_the_causal_filter_of_the_samples():
    """Known truth: a signal filtered zero-phase by the analysis, then trimmed, gives back
    its causal filtering (the project's own discrete filter, Eq (4-7)) on every sample
    once the start-up of the two filters has died away."""
    from toothpbd.analysis.preprocess import lowpass

    rng = np.random.default_rng(3)
    dt, tau = 1.0 / CFG.transform.resample_hz, CFG.transform.filter_tau_s
    x = np.cumsum(rng.normal(0, 0.05, (3000, 2)), axis=0) + np.sin(np.arange(3000) * 0.01)[:, None]
    zero = lowpass(x, tau, dt, zero_phase=True)
    causal = lowpass(x, tau, dt, zero_phase=False)
    keep = slice(400, 2600)                                   # a trimmed recording
    samples = pd.DataFrame({"demo_id": "d", "t_s": np.arange(3000)[keep] * dt,
                            "ox_rad": zero[keep, 0], "tx_Nm": zero[keep, 1]})
    view = robot_view(samples, tau, 1.0 / dt, zero_phase=True)
    np.testing.assert_allclose(view["ox_rad"].to_numpy()[1:], causal[keep, 0][1:], atol=1e-9)
    np.testing.assert_allclose(view["tx_Nm"].to_numpy()[1:], causal[keep, 1][1:], atol=1e-9)
    assert np.abs(view["ox_rad"].to_numpy() - zero[keep, 0]).max() > 1e-3   # it did change
    same = robot_view(samples, tau, 1.0 / dt, zero_phase=False)
    np.testing.assert_array_equal(same["ox_rad"], samples["ox_rad"])


def test_the_detector_watches_the_pushes_after_the_bone_phase():
    """Known truth: per demonstration the first k lingual pushes stiffen (a bone), the
    later ones yield; a push too short to tell stays in the phase it is in."""
    a = np.linspace(0.0, 0.3, 60)
    rows, prims = [], []
    for d, k in enumerate((2, 3)):
        for i in range(6):
            tq = 5 * a + 40 * a**2 if i < k else 2.0 * np.tanh(12 * a)
            n = 6 if i == 1 else 60                              # a short second push
            rows.append(pd.DataFrame({"demo_id": f"pig_{d}", "primitive": 2 * i,
                                      "ox_rad": a[:n], "tx_Nm": tq[:n]}))
            prims.append({"demo_id": f"pig_{d}", "jaw": "pig", "side": "lingual",
                          "index": 2 * i})
    w = watched_pushes(pd.DataFrame(prims), pd.concat(rows, ignore_index=True))
    assert sorted(w[w.demo_id == "pig_0"]["index"]) == [4, 6, 8, 10]
    assert sorted(w[w.demo_id == "pig_1"]["index"]) == [6, 8, 10]


def test_detector_files_round_trip(tmp_path):
    from toothpbd.learning.detector import load_detector

    det = calibrate_detector(CFG.learn, 0.2, 50.0)
    save_model({}, det.meta(), tmp_path / "detector")
    assert load_detector(tmp_path / "detector") == det
    assert isinstance(det, FallDetector)


def test_detector_needs_examples(processed):
    samples, prims = processed
    buccal = prims[(prims.jaw == "pig") & (prims.side == "buccal")].head(2)
    with pytest.raises(ModelError, match="detector"):
        learn_thesis_detector(primitive_segments(samples, buccal), CFG.learn, 0, 50.0)


def test_model_files_round_trip(tmp_path, processed):
    samples, prims = processed
    g = prims[(prims.jaw == "plastic") & (prims.side == "lingual")]
    model, m = learn_policy("plastic", "lingual", list(primitive_segments(samples, g)),
                            CFG.learn, seed=0)
    save_model(model.gmm.to_arrays(), model.meta() | {"fit": m}, tmp_path / "p")
    back, meta = load_gmm(tmp_path / "p")
    np.testing.assert_array_equal(back.means, model.gmm.means)
    assert meta["fz_range_N"] == [model.fz_min_N, model.fz_max_N]
    assert meta["dims"] == ["t", "angle", "fz"]


def test_switching_rules_loosen_the_tooth_until_removal(processed):
    """Sec 5-2-2: each plastic excursion multiplies the slope by the learned decay; the
    tooth is removed below the removal slope, after as many primitives as demonstrated."""
    samples, prims = processed
    g = prims[(prims.jaw == "pig") & (prims.side == "lingual")]
    model, _ = learn_reaction("pig", "lingual", list(primitive_segments(samples, g)),
                              prims[prims.jaw == "pig"], CFG.learn, seed=0)
    r = model.rules
    decay, start, end = (r["slope_decay_per_primitive"], r["initial_slope_Nm_per_rad"],
                         r["removal_slope_Nm_per_rad"])
    assert 0 < decay < 1 and 0 < end < start
    until_removal = np.log(end / start) / np.log(decay)
    demonstrated = g.groupby("demo_id").size()
    assert demonstrated.min() / 3 <= until_removal <= 3 * demonstrated.max()
    assert r["position_threshold_rad"] == pytest.approx(np.abs(g["goal_rad"]).max())


def test_the_reaction_model_reads_a_generator_of_segments_like_a_list(processed):
    """primitive_segments returns a generator; the post-peak fall and the bone phase must
    see every segment of it, not what is left after the shape was fitted."""
    samples, prims = processed
    g = prims[(prims.jaw == "pig") & (prims.side == "lingual")]
    pig = prims[prims.jaw == "pig"]
    listed, _ = learn_reaction("pig", "lingual", list(primitive_segments(samples, g)), pig,
                               CFG.learn, seed=0)
    streamed, _ = learn_reaction("pig", "lingual", primitive_segments(samples, g), pig,
                                 CFG.learn, seed=0)
    assert listed.rules["post_peak_movements"] > 0 and listed.rules["bone_pushes"] > 0
    assert streamed.rules == listed.rules


def test_the_bone_phase_is_the_leading_pushes_whose_contour_stiffens():
    """Known truth: in each demonstration the first k lingual pushes stiffen towards the
    goal (a bone, torque ∝ θ + 8 θ²), the later ones yield (tanh); k = 2, 3, 3, 4."""
    from collections import namedtuple

    from toothpbd.learning.reaction import bone_phase

    P = namedtuple("P", "demo_id side")
    a = np.linspace(0.0, 0.3, 60)
    stiff = pd.DataFrame({"ox_rad": a, "tx_Nm": 5 * a + 40 * a**2})
    yielding = pd.DataFrame({"ox_rad": a, "tx_Nm": 2.0 * np.tanh(12 * a)})
    buccal = pd.DataFrame({"ox_rad": -a, "tx_Nm": -5 * a})
    segments = []
    for d, k in enumerate((2, 3, 3, 4)):
        for i in range(7):
            segments.append((P(f"pig_{d}", "lingual"), stiff if i < k else yielding))
            segments.append((P(f"pig_{d}", "buccal"), buccal))
    out = bone_phase(segments)
    assert out["bone_pushes_per_demo"] == [2, 3, 3, 4]
    assert out["bone_pushes"] == 3
