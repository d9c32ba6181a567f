"""Policy, reaction model and ultimate-strength detector on the default dataset."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from conftest import CFG, TOPICS
from toothpbd.analysis.analyse import analyse_dataset
from toothpbd.data.ingest import ingest_dataset
from toothpbd.data.recording import load_truths
from toothpbd.learning.detector import evaluate_detector, learn_detector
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


def test_detector_on_held_out_demonstrations(processed, truths):
    samples, prims = processed
    ling = prims[(prims.jaw == "pig") & (prims.side == "lingual")]
    demos = sorted(ling.demo_id.unique())
    train, test = demos[:6], demos[6:]
    det, info = learn_detector(primitive_segments(samples, ling[ling.demo_id.isin(train)]),
                               CFG.learn, seed=0)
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
        learn_detector(primitive_segments(samples, buccal), CFG.learn, seed=0)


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
