"""Policy, reaction model and ultimate-strength detector on the default dataset."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from toothpbd.analysis.analyse import analyse_dataset
from toothpbd.config import LearnConfig, TransformConfig
from toothpbd.data.ingest import ingest_dataset
from toothpbd.data.recording import load_truths
from toothpbd.learning.gmr import ModelError, load_gmm, save_model
from toothpbd.learning.learn import (
    broken_by_position,
    evaluate_detector,
    fz_with_trend,
    initial_state,
    learn_detector,
    learn_policy,
    learn_reaction,
    primitive_segments,
    switch,
)


@pytest.fixture(scope="module")
def processed(default_dataset):
    ing = ingest_dataset(default_dataset)
    res = analyse_dataset(ing.samples, ing.setups, TransformConfig())
    return res.samples, res.primitives


@pytest.fixture(scope="module")
def truths(default_dataset):
    return load_truths(default_dataset)


@pytest.mark.parametrize(("jaw", "side"), [("pig", "lingual"), ("pig", "buccal"),
                                           ("plastic", "lingual"), ("plastic", "buccal")])
def test_policy_reproduces_the_primitives(processed, jaw, side):
    samples, prims = processed
    segs = list(primitive_segments(samples, prims[(prims.jaw == jaw) & (prims.side == side)]))
    model, m = learn_policy(jaw, side, segs, LearnConfig(), seed=0)
    assert model.gmm.n_components == 4 and m["converged"]
    t = np.linspace(0, 1, 21)
    mean, cov = model.angle(t)
    assert mean[0, 0] < 0.15 and mean[-1, 0] > 0.85   # from the start to the goal
    assert (np.diff(mean[:, 0]) > -0.02).all()          # no turning back on the way
    assert (cov[:, 0, 0] > 0).all()
    assert m["reproduction_rmse_normalised"] < 0.12
    assert (model.goal_rad > 0) == (side == "lingual")


def test_fz_trend_by_scaling_the_halves():
    profile = np.array([0.2, 0.5, 1.0, 0.6, 0.0])
    out = fz_with_trend(profile, start_N=-30.0, peak_N=20.0, end_N=-10.0)
    assert out[0] == pytest.approx(-30.0) and out[2] == pytest.approx(20.0)
    assert out[-1] == pytest.approx(-10.0)
    assert out[1] == pytest.approx(-30.0 + (0.5 - 0.2) / 0.8 * 50.0)


def test_reaction_model_rescales_to_a_slope_and_max_torque(processed):
    samples, prims = processed
    g = prims[(prims.jaw == "pig") & (prims.side == "buccal")]
    model, _ = learn_reaction("pig", "buccal", list(primitive_segments(samples, g)),
                              prims[prims.jaw == "pig"], LearnConfig(), seed=0)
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


def test_detector_on_held_out_demonstrations(processed, truths):
    samples, prims = processed
    ling = prims[(prims.jaw == "pig") & (prims.side == "lingual")]
    demos = sorted(ling.demo_id.unique())
    train, test = demos[:6], demos[6:]
    det, info = learn_detector(primitive_segments(samples, ling[ling.demo_id.isin(train)]),
                               LearnConfig(), seed=0)
    assert det.gmm.n_components == 2 and info["training_windows"] >= 10
    scores = evaluate_detector(det, list(primitive_segments(
        samples, ling[ling.demo_id.isin(test)])), truths)
    assert scores["true_positives"] + scores["false_negatives"] > 0
    assert scores["precision"] >= 0.6
    assert scores["recall"] >= 0.15


def test_detector_needs_examples(processed):
    samples, prims = processed
    buccal = prims[(prims.jaw == "pig") & (prims.side == "buccal")].head(2)
    with pytest.raises(ModelError, match="detector"):
        learn_detector(primitive_segments(samples, buccal), LearnConfig(), seed=0)


def test_model_files_round_trip(tmp_path, processed):
    samples, prims = processed
    g = prims[(prims.jaw == "plastic") & (prims.side == "lingual")]
    model, m = learn_policy("plastic", "lingual", list(primitive_segments(samples, g)),
                            LearnConfig(), seed=0)
    save_model(model.gmm.to_arrays(), model.meta() | {"fit": m}, tmp_path / "p")
    back, meta = load_gmm(tmp_path / "p")
    np.testing.assert_array_equal(back.means, model.gmm.means)
    assert meta["fz_range_N"] == [model.fz_min_N, model.fz_max_N]
    assert meta["dims"] == ["t", "angle", "fz"]


def test_switching_rules_loosen_the_tooth_until_removal(processed):
    samples, prims = processed
    g = prims[(prims.jaw == "pig") & (prims.side == "lingual")]
    model, _ = learn_reaction("pig", "lingual", list(primitive_segments(samples, g)),
                              prims[prims.jaw == "pig"], LearnConfig(), seed=0)
    state = initial_state(model)
    assert switch(model, state, entered_plastic=False) == state
    slopes = [state.slope_Nm_per_rad]
    for _ in range(200):
        state = switch(model, state, entered_plastic=True)
        slopes.append(state.slope_Nm_per_rad)
        if state.removed:
            break
    assert state.removed
    assert all(b < a for a, b in itertools.pairwise(slopes))
    assert 5 <= len(slopes) <= 60  # primitives until removal, like the demonstrations
    assert broken_by_position(model, 10.0) and not broken_by_position(model, 0.0)


def test_the_bone_phase_is_the_leading_pushes_whose_contour_stiffens():
    """Known truth: in each demonstration the first k lingual pushes stiffen towards the
    goal (a bone, torque ∝ θ + 8 θ²), the later ones yield (tanh); k = 2, 3, 3, 4."""
    from collections import namedtuple

    from toothpbd.learning.learn import bone_phase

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
