"""Factor-Controlled Experiments: hypothesis checks, measures against the rig's truth,
verdicts that follow the rig's mechanisms, calibration in a null world."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from conftest import CFG, REPO, TOPICS, default_config
from toothpbd.data.recording import load_truth
from toothpbd.errors import ConfigError, DatasetError
from toothpbd.experiments.experiment import run_experiment
from toothpbd.experiments.hypothesis import arm_policies
from toothpbd.experiments.measures import MEASURE_FLOORS, STRICT_FLOORS
from toothpbd.experiments.params import ArmConfig, CriterionConfig, ThesisResultConfig
from toothpbd.experiments.stats import INCONCLUSIVE, NOT_SUPPORTED, SUPPORTED
from toothpbd.pipeline.reproduce import fce_run


def experiment(tmp_path: Path, models_dir: Path, hypothesis: str, *overrides: str,
               trials: int = 10):
    cfg = default_config(f"hypothesis={hypothesis}", f"hypothesis.trials={trials}",
                         *overrides)
    raw = tmp_path / f"raw_{hypothesis}_{abs(hash(overrides))}"
    raw.mkdir()
    return run_experiment(fce_run(cfg, cfg.execution.n_jobs), models_dir, raw), raw


# ------------------------------------------------------------- rejection


def _with(h, **kw):
    cfg = default_config()
    return replace(cfg, hypothesis=replace(cfg.hypothesis, **kw))


@pytest.mark.parametrize("kw,key", [
    ({"arms": [ArmConfig("a", {"fz_mod": "none"})]}, "hypothesis.arms[0].policy.fz_mod"),
    ({"arms": [ArmConfig("a", {"lingual_goal_rad": 1.5})]},
     "hypothesis.arms[0].policy.lingual_goal_rad"),
    ({"arms": [ArmConfig("a", {"fz_constant_N": -60.0, "fz_mode": "constant"})]},
     "hypothesis.arms[0].policy.fz_constant_N"),
    ({"arms": [ArmConfig("a", {"primitive_duration_s": 1.0})]},
     "hypothesis.arms[0].policy.primitive_duration_s"),
    ({"arms": [ArmConfig("a", {"fz_mode": 3})]}, "hypothesis.arms[0].policy.fz_mode"),
    ({"trials": 4}, "hypothesis.trials"),
    ({"criterion": CriterionConfig("fz_residual_N")}, "hypothesis.criterion.op"),
    ({"criterion": CriterionConfig("wobble")}, "hypothesis.criterion.measure"),
    ({"test": "fisher"}, "hypothesis.test"),
    ({"prediction": "more"}, "hypothesis.prediction"),
    ({"thesis": ThesisResultConfig(counts=[[3, 5], [1, 5]])}, "hypothesis.thesis.counts"),
    ({"thesis": ThesisResultConfig(counts=[[6, 5]])}, "hypothesis.thesis.counts"),
    ({"arms": [ArmConfig(".light", {})]}, "hypothesis.arms[0].name"),
    ({"arms": [ArmConfig("light/press", {})]}, "hypothesis.arms[0].name"),
    ({"arms": [ArmConfig("", {})]}, "hypothesis.arms[0].name"),
    ({"arms": [ArmConfig("a", {}), ArmConfig("b", {"fz_mode": "none"})], "paired": True,
      "min_effect": 0.25, "p0": 0.3}, "hypothesis.p0"),
    ({"arms": [ArmConfig("a", {})], "p0": 0.3, "min_effect": 0.4}, "hypothesis.min_effect"),
    ({"arms": [ArmConfig("a", {})], "p0": 0.3, "paired": True}, "hypothesis.paired"),
    # fewer primitives than the analysis needs: no trial could ever be analysed
    ({"arms": [ArmConfig("a", {"max_primitives": 1})]},
     "hypothesis.arms[0].policy.max_primitives"),
    # F_z's peak is the trend's larger end plus the oscillation: the end set is named
    ({"arms": [ArmConfig("a", {"fz_trend_min_N": -45.0})]},
     "hypothesis.arms[0].policy.fz_trend_min_N"),
    # ... or the oscillation, when that is what the arm sets (the end is fce.policy's)
    ({"arms": [ArmConfig("a", {"fz_oscillation_N": 30.0})]},
     "hypothesis.arms[0].policy.fz_oscillation_N"),
])
def test_bad_hypotheses_are_rejected_naming_the_key(kw, key):
    with pytest.raises(ConfigError) as err:
        arm_policies(fce_run(_with(None, **kw), 1))
    assert err.value.key == key


@pytest.mark.parametrize(("measure", "op", "threshold", "refused"), [
    ("fz_residual_N", "<", 0.0, "no"), ("fz_residual_N", "<=", -3.0, "no"),
    ("fz_residual_N", ">=", 0.0, "every"), ("side_asymmetry", ">", -0.1, "every"),
    ("iterations_until_loose", "<", 1.0, "no"), ("iterations_until_loose", ">=", 1.0, "every"),
    # the slope ratio never reaches 0: at it, too
    ("slope_ratio", "<=", 0.0, "no"), ("slope_ratio", ">", 0.0, "every"),
    # at the floor itself: met by the teeth at it, or by those above it
    ("fz_residual_N", "<=", 0.0, None), ("fz_residual_N", ">", 0.0, None),
    ("iterations_until_loose", "<=", 1.0, None), ("iterations_until_loose", ">", 1.0, None),
])
def test_a_criterion_every_value_or_none_of_the_measure_meets_is_refused(
        measure, op, threshold, refused):
    """Every number measure is a ratio of slopes, a magnitude, a range or a count, and a
    tooth loosens at its first primitive at the earliest: a threshold beyond that makes
    the outcome the same for every trial, whatever the factor."""
    run = fce_run(_with(None, criterion=CriterionConfig(measure, op, threshold)), 1)
    if refused is None:
        arm_policies(run)
        return
    with pytest.raises(ConfigError) as err:
        arm_policies(run)
    assert err.value.key == "hypothesis.criterion.threshold"
    assert f"is met by {refused} trial" in str(err.value)


def test_an_unquoted_yaml_boolean_for_a_word_says_why_it_is_one():
    with pytest.raises(ConfigError) as err:
        arm_policies(fce_run(_with(None, arms=[ArmConfig("a", {"fz_mode": False})]), 1))
    assert err.value.key == "hypothesis.arms[0].policy.fz_mode"
    assert 'YAML reads an unquoted off or no as false: quote the word' in str(err.value)


@pytest.mark.parametrize("test", ["fisher", "boschloo"])
def test_an_unpaired_hypothesis_predicting_below_is_accepted(test):
    """H3 unpaired: 20 trials per arm are plenty for either test in either direction."""
    cfg = default_config("hypothesis=h3_fz_crucial", "hypothesis.paired=false")
    assert cfg.hypothesis.prediction == "below"
    cfg = replace(cfg, hypothesis=replace(cfg.hypothesis, test=test))
    assert len(arm_policies(fce_run(cfg, 1))) == 2


@pytest.mark.parametrize(("override", "key"), [
    ("hypothesis.arms.1.policy.fz_mod=none", "hypothesis.arms[1].policy.fz_mod"),
    ("+hypothesis.arms.1.polcy={fz_mode:none}",
     "hypothesis.arms[1].polcy={'fz_mode': 'none'}: is not a key of an arm"),
])
def test_a_bad_hypothesis_stops_the_stage_before_any_trial(tmp_path, override, key):
    """An unknown factor (found by arm_policies) and a misspelled arm key (by arm_config,
    as the configuration is built): the stage names it and writes nothing."""
    r = subprocess.run(
        [sys.executable, str(REPO / "stages" / "reproduce.py"), "hypothesis=h3_fz_crucial",
         override],
        cwd=tmp_path, capture_output=True, text=True, check=False)
    assert r.returncode == 1
    assert key in r.stderr, r.stderr
    assert not (tmp_path / "data").exists() and not (tmp_path / "metrics").exists()


def test_the_thesis_counts_get_the_same_test():
    """H6 on the thesis's counts (≥ 4/10 gums damaged with large goals, 0/5 with small):
    Boschloo's one-sided p, as scipy computes it with the two arms as the columns (its
    binomial samples), and so not significant at 0.05."""
    from scipy.stats import boschloo_exact, fisher_exact

    from toothpbd.experiments.verdict import evaluate_thesis

    cfg = default_config("hypothesis=h6_large_goals_gum")
    t = evaluate_thesis(cfg.hypothesis, 0.05)
    p = boschloo_exact([[4, 0], [6, 5]], alternative="greater").pvalue
    assert t["p_value"] == pytest.approx(p)
    assert t["verdict"] == "inconclusive"
    # an unpaired hypothesis on Fisher's test: Fisher's test on the counts too
    cfg = default_config("hypothesis=h6_large_goals_gum", "hypothesis.paired=false",
                         "hypothesis.test=fisher")
    t = evaluate_thesis(cfg.hypothesis, 0.05)
    assert t["test"] == "fisher"
    assert t["p_value"] == pytest.approx(fisher_exact([[4, 0], [6, 5]],
                                                      alternative="greater").pvalue)


def test_every_shipped_hypothesis_is_valid():
    from toothpbd.pipeline.reproduce import check_hypothesis_file

    for path in sorted((REPO / "conf" / "hypothesis").glob("*.yaml")):
        cfg = default_config(f"hypothesis={path.stem}")
        assert cfg.hypothesis.name == path.stem
        assert cfg.hypothesis.thesis.verdict in ("supported", "not supported", "inconclusive",
                                                "")   # "": the thesis did not test it
        arm_policies(fce_run(cfg, 1))
        check_hypothesis_file(cfg, path.stem)


def test_two_arms_of_one_policy_are_refused_before_any_trial():
    """H3 with its treatment arm's factor set to the default: both arms run the same
    policy, so the verdict could say nothing about the factor."""
    from toothpbd.pipeline.reproduce import check_hypothesis_file

    cfg = default_config("hypothesis=h3_fz_crucial", "hypothesis.arms.1.policy={fz_mode: periodic}")
    with pytest.raises(ConfigError) as info:
        check_hypothesis_file(cfg, "h3_fz_crucial")
    assert info.value.key == "hypothesis.arms"
    assert "'with_fz' and 'without_fz' run the same policy" in str(info.value)


# ------------------------------------------------------- measures vs truth


def _shipped_arms() -> dict[tuple, tuple[str, ArmConfig]]:
    """Every distinct arm policy of the shipped hypotheses: policy -> (hypothesis, arm)."""
    import dataclasses

    arms: dict[tuple, tuple[str, ArmConfig]] = {}
    for path in sorted((REPO / "conf" / "hypothesis").glob("*.yaml")):
        cfg = default_config(f"hypothesis={path.stem}")
        for arm, policy in zip(cfg.hypothesis.arms, arm_policies(fce_run(cfg, 1)), strict=True):
            arms.setdefault(dataclasses.astuple(policy), (path.stem, arm))
    return arms


def test_the_measures_follow_the_truth_in_every_arm_of_every_shipped_hypothesis(
        tmp_path, models_dir):
    """Against the truth sidecar, in each distinct arm of the shipped hypotheses (both
    jaws), 20 teeth each: the slope ratio's median error against the rig's final slope
    fraction is within 0.02 (the F_y-based ratio of the first version was off by up to
    0.07 on pig jaws); "loosened" agrees with the rig's own "loose" in 90 % of the
    trials; the notebook's observations are what happened; with a periodic F_z, the F_y
    per N of F_z trend recovers the rig's coupling (0.1)."""
    arms = _shipped_arms()
    assert {p[0] for p in arms} == {"plastic", "pig"} and len(arms) >= 7
    agree, trials = 0, 0
    for (hyp, arm) in arms.values():
        cfg = default_config(f"hypothesis={hyp}", "hypothesis.trials=20")
        h = replace(cfg.hypothesis, arms=[arm], paired=None, min_effect=None, p0=0.5,
                    prediction="above", thesis=ThesisResultConfig())
        raw = tmp_path / f"{hyp}_{arm.name}"
        raw.mkdir()
        exp = run_experiment(fce_run(replace(cfg, hypothesis=h), cfg.execution.n_jobs),
                             models_dir, raw)
        t = exp.trials.set_index("trial_id")
        assert t["analysed"].all(), (hyp, arm.name)
        truth = {tid: load_truth(raw, tid)["outcome"] for tid in t.index}
        err = t["slope_ratio"] - pd.Series({k: v["final_lingual_slope_fraction"]
                                            for k, v in truth.items()})
        assert abs(err.median()) <= 0.02, (hyp, arm.name, err.median())
        for tid, row in t.iterrows():
            for k in ("extracted", "gum_damage", "root_fracture", "bone_fracture"):
                assert row[k] == truth[tid][k], (hyp, arm.name, tid, k)
            agree += bool(row["loosened"]) == truth[tid]["loose"]
            trials += 1
        if exp.metrics["arms"][arm.name]["fz_mode"] == "periodic":
            assert np.median(t["fy_trend_ratio"]) == pytest.approx(0.1, abs=0.04)
    assert agree >= 0.9 * trials, (agree, trials)


def test_the_slope_ratio_follows_the_truth_in_worlds_it_was_not_tuned_on(tmp_path, models_dir):
    """H3 (plastic jaw) and H7 (pig jaw), 20 teeth per arm, in each of the rig worlds of
    ``slope_worlds.UNTUNED_WORLDS``: against the truth sidecar's final slope fraction,
    the slope ratio's median error is within 0.05 in every arm (a seventh of the rig's
    loose fraction, 0.35) and within 0.02 in at least 80 % of them; at most 1 tooth in 5
    of an arm is not measured (NaN: fewer than three buccal estimates, a tooth out early).
    Observed with the tests' policy: 24 of 28 arms within 0.02, the worst −0.039, and at
    most 2 of 20 teeth not measured (the pig arms at twice the tooth variation)."""
    from slope_worlds import HYPOTHESES, UNTUNED_WORLDS, slope_errors

    medians = {}
    for world, overrides in UNTUNED_WORLDS.items():
        for hyp in HYPOTHESES:
            raw = tmp_path / f"{hyp}_{len(medians)}"
            raw.mkdir()
            for arm, err in slope_errors(hyp, overrides, 20, models_dir, raw).items():
                assert err.isna().sum() <= len(err) / 5, (world, hyp, arm)
                medians[(world, hyp, arm)] = err.median()
    assert len(medians) == 4 * len(UNTUNED_WORLDS)
    assert all(abs(m) <= 0.05 for m in medians.values()), medians
    close = [k for k, m in medians.items() if abs(m) <= 0.02]
    assert len(close) >= 0.8 * len(medians), medians


def test_iterations_until_loose_follow_the_truth_in_worlds_it_was_not_chosen_on(
        tmp_path, models_dir):
    """``iterations_until_loose`` against the primitive of the rig's ``loose`` event
    (truth sidecar), H3, H5 (constant F_z) and H7, 20 teeth per arm, in rig worlds its
    definition was not chosen on (that was seeds 0 and 1 of the default rig): seed 3,
    damage rates, tooth variation and sensor noise doubled. A tooth counts as loose by
    the measure exactly when it is ``loosened``; over all trials the measure's loose
    teeth agree with the rig's at F1 ≥ 0.8, at most 1 in 10 of the teeth the rig did not
    make loose is called loose, and, where both say loose, the primitive is within one
    of the truth's for at least 60 % (a floor, not a guard against the old measure).
    With the shipped policies: F1 0.93 and 77 % within one
    (``benchmarks/results/loose_worlds.md``). The first single slope estimate at the
    ratio, which it replaced, gave F1 0.63 and 62 % there (89 called loose)."""
    from slope_worlds import LOOSE_HYPOTHESES, LOOSE_WORLDS, loose_primitives, loose_scores

    parts = []
    for world, overrides in LOOSE_WORLDS.items():
        for hyp in LOOSE_HYPOTHESES:
            raw = tmp_path / f"{hyp}_{len(parts)}"
            raw.mkdir()
            parts.append(loose_primitives(hyp, overrides, 20, models_dir, raw).assign(world=world))
    d = pd.concat(parts, ignore_index=True)
    measured = np.isfinite(d["measured"].to_numpy(dtype=float))
    assert (measured == (d["loosened"] == True).to_numpy()).all()   # noqa: E712 (nullable)
    s = loose_scores(d)
    assert s["true_positives"] >= 40, s
    assert s["f1"] >= 0.8, s
    assert s["false_positives"] <= 0.1 * (s["teeth"] - s["truly_loose"]), s
    assert s["within_one"] >= 0.6, s


@pytest.mark.parametrize(("hypothesis", "world"), [
    ("h7_pig_fz_crucial", ("rig.pig_lingual.ultimate_torque_Nm=1.6", "seed=5")),
    ("h3_fz_crucial", ("rig.root_fracture_torque_Nm=4.25",)),
])
def test_teeth_that_came_out_or_broke_are_loosened_as_the_rig_says(
        tmp_path, models_dir, hypothesis, world):
    """Worlds where teeth come out early (the pig's lingual ultimate torque halved) or
    break at the root (its fracture torque lowered): a tooth that came out whole is
    loosened, whatever its slope ratio reads, and one whose root broke is not
    loosened and stays in the test, as in the rig's truth."""
    exp, raw = experiment(tmp_path, models_dir, hypothesis, *world, trials=12)
    t = exp.trials[exp.trials["analysed"]]
    truth = pd.Series({tid: load_truth(raw, tid)["outcome"]["loose"] for tid in t["trial_id"]},
                      dtype=bool)
    whole = t[t["extracted"] & ~t["root_fracture"]]
    broke = t[t["root_fracture"] | t["bone_fracture"]]
    assert len(whole) + len(broke) >= 3, t[["extracted", "root_fracture"]].sum()
    assert (whole["loosened"] == True).all()                            # noqa: E712
    assert truth[whole["trial_id"]].all()
    assert (broke["loosened"] == False).all() and not truth[broke["trial_id"]].any()  # noqa: E712
    assert (whole["iterations_until_loose"] <= whole["primitives"]).all()
    assert broke["iterations_until_loose"].isna().all()
    assert broke["met"].notna().all()                  # in the test, not left out
    # the floors a criterion's threshold is checked against hold in these worlds too
    for measure, floor in MEASURE_FLOORS.items():
        measured = t[measure].dropna()
        assert len(measured) and (measured >= floor).all(), (measure, measured.min())
        assert measure not in STRICT_FLOORS or (measured > floor).all()


def test_loosened_is_the_rigs_own_loose():
    """The threshold of "loosened" is the rig's definition of loose, not a value fitted
    to the thesis: changing the rig's changes it."""
    assert CFG.fce.loose_slope_ratio == CFG.rig.loose_slope_fraction
    cfg = default_config("rig.loose_slope_fraction=0.5")
    assert cfg.fce.loose_slope_ratio == 0.5


def test_the_fce_recordings_are_raw_recordings(tmp_path, models_dir):
    from toothpbd.data.ingest import ingest_dataset

    _, raw = experiment(tmp_path, models_dir, "h1_working_policy", trials=5)
    ing = ingest_dataset(raw, CFG.validation, CFG.repair, CFG.align, TOPICS)
    assert sorted(ing.setups) == [f"working_{i:02d}" for i in range(5)]
    assert set(ing.setups["working_00"].extra["observations"]) == {
        "extracted", "gum_damage", "root_fracture", "bone_fracture"}


# ------------------------------------------------ verdicts follow the rig


@pytest.mark.parametrize("hypothesis,default,mechanism_changed", [
    ("h2_fy_natural_reaction", "not supported", "rig.fz_fy_coupling=0.5"),
    ("h4_residual_fz", "not supported", "rig.rocking_fz_N_per_Nm=0.0"),
    ("h6_large_goals_gum", "supported", "rig.gum_angle_buccal_rad=1.6"),
    # a lasting lingual bone on the plastic jaw (one that does not give way at once)
    ("h1b_two_buccal_sides", "supported", "rig.plastic_bone_stiffness_Nm_per_rad=30.0 "
     "rig.bone_soften_rate=0.3 rig.bone_recede_rate=0.1"),
])
def test_changing_the_mechanism_behind_a_hypothesis_flips_its_verdict(
        tmp_path, models_dir, hypothesis, default, mechanism_changed):
    base, _ = experiment(tmp_path, models_dir, hypothesis)
    changed, _ = experiment(tmp_path, models_dir, hypothesis, *mechanism_changed.split())
    assert base.metrics["verdict"] == default
    assert changed.metrics["verdict"] != default
    if default != SUPPORTED:
        assert changed.metrics["verdict"] == SUPPORTED


def test_the_verdict_with_the_loose_ratio_moved_by_its_margin():
    """One arm against p0 = 0.5 (binomial, α 0.05): 15 of 20 loose is supported
    (p = 0.021), 13 of 20 is not (p = 0.13). Two of the 15 read loose at 0.345 and
    0.34, within 0.02 of 0.35: at 0.33 the count is 13, so the verdict does not hold. A
    tooth out whole at 0.36 stays loose and a broken one at 0.30 not loose at either
    ratio; neither is counted as near."""
    from scipy.stats import binomtest

    from toothpbd.experiments.verdict import evaluate, loose_sensitivity

    h = default_config("hypothesis=h1_working_policy").hypothesis
    slope = [0.2] * 12 + [0.345, 0.34, 0.36, 0.30] + [0.6] * 4
    extracted = [False] * 14 + [True, False] + [False] * 4
    broke = [False] * 15 + [True] + [False] * 4
    loose = [s <= 0.35 for s in slope]
    loose[14], loose[15] = True, False
    t = pd.DataFrame({"arm": "working", "trial": range(20), "slope_ratio": slope,
                      "extracted": extracted, "root_fracture": broke,
                      "bone_fracture": False, "met": loose})
    assert sum(loose) == 15
    assert binomtest(15, 20, 0.5, "greater").pvalue < 0.05 < binomtest(13, 20, 0.5,
                                                                       "greater").pvalue
    assert evaluate(h, t, 0.05).verdict == SUPPORTED
    s = loose_sensitivity(h, t, 0.05, 0.35, 0.02)
    assert s["near"] == {"working": 2}
    assert (s["verdicts"]["low"], s["verdicts"]["high"]) == (INCONCLUSIVE, SUPPORTED)
    assert s["verdicts"]["low_ratio"] == pytest.approx(0.33) and not s["holds"]
    # with 0.004 no tooth is near, and the verdict holds
    s = loose_sensitivity(h, t, 0.05, 0.35, 0.004)
    assert s["near"] == {"working": 0} and s["holds"]
    assert loose_sensitivity(h, t, 0.05, 0.35, 0.0) is None
    other = default_config("hypothesis=h4_residual_fz").hypothesis
    assert loose_sensitivity(other, t, 0.05, 0.35, 0.02) is None


def _truth_result(exp, raw, h):
    """The same test on what really happened to the teeth: "loosened" replaced by the
    rig's own "loose" of each trial's truth sidecar."""
    from toothpbd.experiments.verdict import evaluate

    t = exp.trials[exp.trials["measured"]].copy()
    t["met"] = [load_truth(raw, tid)["outcome"]["loose"] for tid in t["trial_id"]]
    return evaluate(h, t, exp.metrics["alpha"])


@pytest.mark.parametrize("hypothesis", ["h3_fz_crucial", "h7_pig_fz_crucial"])
def test_the_loosening_verdicts_are_those_of_the_rigs_truth(tmp_path, models_dir, hypothesis):
    """F_z crucial for loosening, on the plastic and the pig jaw, 20 pairs: the exact test
    on the measured "loosened" gives the verdict it gives on the rig's own "loose" (with
    the old threshold of 0.6, H3 read 20/20 loosened under F_z and H7 came out
    inconclusive where the truth supports it); beside it, the continuous effect on the
    slope ratio (paired Wilcoxon, Hodges–Lehmann) goes the predicted way."""
    cfg = default_config(f"hypothesis={hypothesis}")
    exp, raw = experiment(tmp_path, models_dir, hypothesis, trials=20)
    assert exp.metrics["verdict"] == _truth_result(exp, raw, cfg.hypothesis).verdict
    c = exp.metrics["continuous"]
    assert c["measure"] == "slope_ratio" and c["test"] == "wilcoxon_paired"
    assert c["direction"] == "greater"        # without F_z the slope falls less
    assert c["verdict"] == SUPPORTED and c["low"] > 0


def test_without_an_fz_effect_the_continuous_effect_goes(tmp_path, models_dir):
    """H3 in a rig where F_z does not speed up the tearing: the continuous effect of the
    slope ratio is no longer supported (and the exact test cannot be either)."""
    exp, _ = experiment(tmp_path, models_dir, "h3_fz_crucial", "rig.fz_damage_effect=0.0",
                        trials=20)
    assert exp.metrics["continuous"]["verdict"] != SUPPORTED
    assert exp.metrics["verdict"] != SUPPORTED


def test_an_effect_smaller_than_min_effect_is_not_supported_as_the_truth_says(
        tmp_path, models_dir):
    """H3 in a rig where F_z speeds up the tearing, but less than by default
    (``rig.fz_damage_effect=0.15``, against 0.5; a world the rig was not tuned on), with
    150 pairs: without F_z the teeth loosen less often, so p < α, in the measured trials
    and in the rig's own "loose" alike; but by less than H3's ``min_effect``, whose upper
    confidence bound is below it in both. The verdict is then not supported, and it is
    the truth's verdict: p < α alone would have supported it."""
    h = default_config("hypothesis=h3_fz_crucial").hypothesis
    exp, raw = experiment(tmp_path, models_dir, "h3_fz_crucial",
                          "rig.fz_damage_effect=0.15", trials=150)
    alpha, m = exp.metrics["alpha"], exp.metrics["test"]
    t = _truth_result(exp, raw, replace(h, trials=150))
    assert m["p_value"] < alpha and t.p_value < alpha
    assert 0 < m["effect"] <= m["effect_bound"] < h.min_effect
    assert 0 < t.effect <= t.effect_bound < h.min_effect
    assert exp.metrics["verdict"] == t.verdict == NOT_SUPPORTED


@pytest.mark.parametrize(("arm", "overrides", "verdict"), [
    ({}, (), SUPPORTED),
    ({}, ("rig.fz_fy_coupling=0.5",), SUPPORTED),        # F_z's share of F_y does not enter
    ({"jaw": "pig", "fz_mode": "none", "lingual_goal_rad": 0.35, "buccal_goal_rad": 0.3},
     (), NOT_SUPPORTED),                                 # a pig jaw's bone, even without F_z
])
def test_two_buccal_sides_responds_to_a_bone_not_to_the_fz_coupling(
        tmp_path, models_dir, arm, overrides, verdict):
    cfg = default_config("hypothesis=h1b_two_buccal_sides", "hypothesis.trials=10",
                         *overrides)
    cfg = replace(cfg, hypothesis=replace(cfg.hypothesis, arms=[ArmConfig("working", arm)]))
    raw = tmp_path / "raw"
    raw.mkdir()
    exp = run_experiment(fce_run(cfg, cfg.execution.n_jobs), models_dir, raw)
    assert exp.metrics["verdict"] == verdict


def test_in_a_null_world_support_stays_within_alpha(tmp_path, models_dir):
    """Calibration in a world without any effect: two arms with the same (working) policy,
    each on its own independently drawn teeth, met when the slope ratio after 8 primitives
    is at most 0.55 (about half the trials). Neither "above" nor "below" may be supported
    beyond α.

    Each of 36 seeds is an experiment of 3 trials per arm (Boschloo's test; its smallest
    p-value, 4⁻³ ≈ 0.016, is below α). Its own verdict is the "above" one; "below" is the
    same trials evaluated the other way. With a test of size at most α, the number of
    seeds supported in one direction is at most Binomial(36, 0.05), which exceeds its 99 %
    quantile (5) with probability < 1 %. A test whose true size is 0.25 exceeds it with
    probability 0.92 (``binom.sf(5, 36, 0.25)``): the check fails for it with probability
    ≥ 0.9 in either direction.

    H3 with ``rig.fz_damage_effect=0`` is no such check: the same tooth then tears alike
    under both arms, so its pairs hardly ever disagree and p is about 1 whatever the test.
    """
    from scipy.stats import binom

    from toothpbd.experiments.verdict import evaluate

    seeds, alpha = 36, 0.05
    limit = binom.ppf(0.99, seeds, alpha)
    assert limit == 5 and binom.sf(limit, seeds, 0.25) >= 0.9
    cfg = default_config("hypothesis=h3_fz_crucial", "execution.n_jobs=1",
                         "fce.policy.max_primitives=8")
    h = replace(cfg.hypothesis, arms=[ArmConfig("control", {}), ArmConfig("same", {})],
                paired=False, prediction="above", trials=3, thesis=ThesisResultConfig(),
                criterion=CriterionConfig("slope_ratio", "<=", 0.55))
    cfg = replace(cfg, hypothesis=h)
    supported = {"above": 0, "below": 0}
    for seed in range(seeds):
        raw = tmp_path / f"null_{seed}"
        raw.mkdir()
        exp = run_experiment(fce_run(replace(cfg, seed=seed), 1), models_dir, raw)
        assert exp.metrics["test"]["test"] == "boschloo"
        assert exp.trials["analysed"].all()
        supported["above"] += exp.metrics["verdict"] == SUPPORTED
        measured = exp.trials[exp.trials["measured"]]
        below = evaluate(replace(h, prediction="below"), measured, alpha)
        supported["below"] += below.verdict == SUPPORTED
    assert supported["above"] <= limit and supported["below"] <= limit, supported


# ------------------------------------------------------------------ sweeps


def test_a_two_job_joblib_multirun_writes_under_the_sweep_dir(tmp_path, models_dir):
    from toothpbd.cli import main

    r = subprocess.run(
        [sys.executable, str(REPO / "stages" / "reproduce.py"), "-m",
         "hypothesis=h1_working_policy", "hypothesis.trials=5,6",
         f"paths.models_dir={models_dir}"],
        cwd=tmp_path, capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    assert "Joblib.Parallel" in r.stdout + r.stderr   # the default launcher for -m
    assert "cannot be nested" not in r.stderr             # trials run in turn in each job
    (sweep,) = (tmp_path / "multirun").iterdir()
    jobs = sorted(p.name for p in sweep.iterdir() if p.is_dir())
    assert jobs == ["0", "1"]
    for job, n in (("0", 5), ("1", 6)):
        m = json.loads((sweep / job / "metrics.json").read_text())
        assert m["arms"]["working"]["trials"] == n
        assert len(list((sweep / job / "raw").glob("working_*"))) == n
    # nothing where `dvc repro` keeps its outputs
    assert not (tmp_path / "data").exists() and not (tmp_path / "metrics").exists()
    assert main(["collect", str(sweep)]) == 0
    table = (sweep / "collected.csv").read_text().splitlines()
    assert len(table) == 3 and "hypothesis.trials=5" in table[1]
    # the jobs as the multirun.yaml gives them are those the jobs themselves recorded
    from toothpbd.config.store import sweep_jobs

    written = [yaml.safe_load((sweep / j / "overrides.yaml").read_text())["overrides"]
               for j in jobs]
    assert sweep_jobs(sweep) == written
    # a job without a result (failed, or not finished) is a row of its own, and named
    (sweep / "1" / "metrics.json").unlink()
    assert main(["collect", str(sweep)]) == 0
    rows = pd.read_csv(sweep / "collected.csv")
    assert list(rows["verdict"])[1] == "no result"
    assert rows["overrides"][1] == " ".join(written[1])


def test_same_config_and_seed_give_byte_identical_files_in_parallel_or_not(tmp_path,
                                                                            models_dir):
    from toothpbd.pipeline.reproduce import reproduce

    outs = []
    for n_jobs in (1, 2):
        out = tmp_path / f"jobs{n_jobs}"
        reproduce(default_config("hypothesis=h6_large_goals_gum", "hypothesis.trials=5",
                                 f"execution.n_jobs={n_jobs}", f"fce.out_dir={out}",
                                 f"paths.models_dir={models_dir}"))
        outs.append(out)
    files = sorted(p.relative_to(outs[0]) for p in outs[0].rglob("*") if p.is_file())
    assert len(files) > 20
    for rel in files:
        assert (outs[0] / rel).read_bytes() == (outs[1] / rel).read_bytes(), rel


# ------------------------------------------------------- a lab's own runs


def test_a_labs_own_fce_recordings_are_analysed_without_running_anything(tmp_path,
                                                                         models_dir):
    """Recordings named <arm>_<trial>/ give the same verdict as when the robot ran here."""
    import shutil

    from toothpbd.pipeline.reproduce import reproduce

    exp, raw = experiment(tmp_path, models_dir, "h6_large_goals_gum", trials=6)
    lab = tmp_path / "lab_h6"
    shutil.copytree(raw, lab, ignore=shutil.ignore_patterns("truth"))
    m = reproduce(default_config("hypothesis=h6_large_goals_gum", "hypothesis.trials=6",
                                 f"fce.recordings={lab}", f"paths.processed_dir={tmp_path}/p",
                                 f"paths.metrics_dir={tmp_path}/m"))
    assert m["verdict"] == exp.metrics["verdict"]
    assert m["test"] == exp.metrics["test"]
    assert (tmp_path / "m" / "fce_lab" / "h6_large_goals_gum.json").exists()
    (lab / "other_00").mkdir()
    shutil.copy(lab / "small_goals_00" / "setup.yaml", lab / "other_00" / "setup.yaml")
    with pytest.raises(DatasetError, match="other_00"):
        reproduce(default_config("hypothesis=h6_large_goals_gum", f"fce.recordings={lab}",
                                 f"paths.processed_dir={tmp_path}/p",
                                 f"paths.metrics_dir={tmp_path}/m"))


def test_a_trials_plausibility_finding_counts_where_it_is_an_error(tmp_path, models_dir,
                                                                   monkeypatch):
    """The plausibility checks' warnings do not reach a trial's row, so a trial's ingest
    makes them only under validation.strict, where they are errors: a trial recording
    with the wrench's sign reversed gets the row it gets with the checks made, and is
    refused under strict."""
    import pandas as pd

    from toothpbd.errors import RecordingError
    from toothpbd.experiments import trials
    from toothpbd.experiments.trials import analyse_trial

    _, raw = experiment(tmp_path, models_dir, "h1_working_policy", trials=5)
    wrench = raw / "working_02" / "wrench.parquet"
    df = pd.read_parquet(wrench)
    df[df.columns[1:]] = -df[df.columns[1:]]
    df.to_parquet(wrench)
    cfg = default_config("hypothesis=h1_working_policy", "hypothesis.trials=5")
    [policy] = arm_policies(fce_run(cfg, 1))
    row = analyse_trial("working_02", "working", 2, policy, fce_run(cfg, 1), raw)["row"]
    ingest = trials.ingest_dataset
    with monkeypatch.context() as m:
        m.setattr(trials, "ingest_dataset",
                  lambda *a, **k: ingest(*a, **{**k, "plausibility": True}))
        checked = analyse_trial("working_02", "working", 2, policy, fce_run(cfg, 1), raw)
    pd.testing.assert_series_equal(pd.Series(row), pd.Series(checked["row"]))
    strict = default_config("hypothesis=h1_working_policy", "hypothesis.trials=5",
                            "validation.strict=true")
    with pytest.raises(RecordingError) as err:
        analyse_trial("working_02", "working", 2, policy, fce_run(strict, 1), raw)
    assert err.value.codes == {"torque_sign"}
    # and on the unchanged recordings strict finds nothing
    analyse_trial("working_03", "working", 3, policy, fce_run(strict, 1), raw)


def test_an_invalid_lab_recording_is_an_error_naming_file_and_column(tmp_path, models_dir):
    import shutil

    import pandas as pd

    from toothpbd.errors import RecordingError
    from toothpbd.pipeline.reproduce import reproduce

    exp, raw = experiment(tmp_path, models_dir, "h1_working_policy", trials=5)
    # every row read and every row kept is counted in the metrics
    rows = sum(len(pd.read_parquet(p)) for p in raw.glob("working_*/pose.parquet"))
    assert exp.metrics["qc"]["rows_read_pose"] == rows
    assert exp.metrics["qc"]["rows_aligned"] + exp.metrics["qc"]["rows_dropped_unaligned"] \
        == rows
    lab = tmp_path / "lab"
    shutil.copytree(raw, lab)
    pose = lab / "working_03" / "pose.parquet"
    pd.read_parquet(pose).drop(columns="b_rad").to_parquet(pose)
    out = tmp_path / "out"
    with pytest.raises(RecordingError) as err:
        reproduce(default_config("hypothesis=h1_working_policy", "hypothesis.trials=5",
                                 f"fce.recordings={lab}", f"paths.processed_dir={out}/p",
                                 f"paths.metrics_dir={out}/m"))
    assert "working_03" in str(err.value) and "pose.parquet" in str(err.value)
    assert "b_rad" in str(err.value)
    assert not out.exists()


def test_a_labs_observations_must_each_be_a_yes_or_no(tmp_path, models_dir):
    """An observation left out, not true/false, misspelled, or a trial recorded twice is
    an error naming the file and the key before any analysis; nothing is written."""
    import shutil

    import yaml

    from toothpbd.errors import RecordingError
    from toothpbd.pipeline.reproduce import reproduce

    _, raw = experiment(tmp_path, models_dir, "h1_working_policy", trials=5)
    lab = tmp_path / "lab"
    shutil.copytree(raw, lab, ignore=shutil.ignore_patterns("truth"))

    def edit(trial: str, change) -> None:
        path = lab / trial / "setup.yaml"
        setup = yaml.safe_load(path.read_text())
        change(setup)
        path.write_text(yaml.safe_dump(setup, sort_keys=False))

    edit("working_00", lambda s: s.update(observations=None))
    edit("working_01", lambda s: s["observations"].update(gum_damage="no"))
    edit("working_02", lambda s: s["observations"].update(
        gum_damage_=s["observations"].pop("gum_damage")))
    edit("working_03", lambda s: s.pop("observations"))
    # a stream the ingest rejects does not hide the other recordings' observations
    pose = lab / "working_04" / "pose.parquet"
    pd.read_parquet(pose).drop(columns="b_rad").to_parquet(pose)
    out = tmp_path / "out"

    def run():
        return reproduce(default_config("hypothesis=h1_working_policy", "hypothesis.trials=5",
                                        f"fce.recordings={lab}", f"paths.processed_dir={out}/p",
                                        f"paths.metrics_dir={out}/m"))

    with pytest.raises(RecordingError) as err:
        run()
    got = {(Path(p.file).parent.name, p.code, p.column) for p in err.value.problems}
    assert got == {("working_00", "setup_invalid", "observations"),
                   ("working_01", "setup_invalid", "observations.gum_damage"),
                   ("working_02", "setup_missing_key", "observations.gum_damage"),
                   ("working_02", "setup_invalid", "observations.gum_damage_"),
                   ("working_03", "setup_missing_key", "observations"),
                   ("working_04", "missing_column", "b_rad")}
    assert not out.exists()
    for trial in ("working_00", "working_01", "working_02", "working_03"):
        shutil.copy(raw / trial / "setup.yaml", lab / trial / "setup.yaml")
    shutil.copy(raw / "working_04" / "pose.parquet", pose)
    shutil.copytree(lab / "working_03", lab / "working_003")
    with pytest.raises(DatasetError, match=r"trial 3 of arm 'working' more than once: "
                                           r"\['working_003', 'working_03'\]"):
        run()
    shutil.rmtree(lab / "working_003")
    assert run()["verdict"]


def test_a_labs_unequal_arms_are_counted_and_the_trials_left_unpaired_named(tmp_path,
                                                                           models_dir, caplog):
    import logging
    import re
    import shutil

    from toothpbd.pipeline.reproduce import reproduce

    _, raw = experiment(tmp_path, models_dir, "h3_fz_crucial", trials=6)
    lab = tmp_path / "lab"
    shutil.copytree(raw, lab, ignore=shutil.ignore_patterns("truth"))
    shutil.rmtree(lab / "without_fz_02")
    m = reproduce(default_config("hypothesis=h3_fz_crucial", "hypothesis.trials=6",
                                 f"fce.recordings={lab}", f"paths.processed_dir={tmp_path}/p",
                                 f"paths.metrics_dir={tmp_path}/m"))
    assert m["trials_per_arm"] is None
    assert {a: s["trials"] for a, s in m["arms"].items()} == {"with_fz": 6, "without_fz": 5}
    assert m["trials_without_pair"] == ["with_fz_02"] and m["pairs_used"] == 5
    # the stage's line says the test used 5 of with_fz's 6 trials
    with caplog.at_level(logging.INFO, logger="toothpbd.pipeline"):
        reproduce(default_config("hypothesis=h3_fz_crucial", "hypothesis.trials=6",
                                 f"fce.recordings={lab}", f"paths.processed_dir={tmp_path}/q",
                                 f"paths.metrics_dir={tmp_path}/n"))
    line = next(r.getMessage() for r in caplog.records if "reproduce h3_fz_crucial" in
                r.getMessage())
    assert re.search(r"with_fz \d/5 of 6 trials, without_fz \d/5\)", line), line
    # and what the verdict holds under: α, the effect and its bound against min_effect
    t = m["test"]
    assert (f"alpha 0.05; effect {t['effect']:+.3g}, bound {t['effect_bound']:+.3g}, "
            "min_effect 0.25; ") in line, line


def test_a_recording_error_survives_a_process_boundary():
    import pickle

    from toothpbd.errors import Problem, RecordingError

    e = RecordingError([Problem("x/pose.parquet", "missing_column", "column b is missing")])
    back = pickle.loads(pickle.dumps(e))
    assert back.problems == e.problems and str(back) == str(e)


def test_the_observations_of_every_trial_count_analysed_or_not(tmp_path, models_dir):
    """A world whose roots fracture at once, with an analysis that can use no recording:
    every trial's notebook says "root fracture"; the arm counts them all, a hypothesis on
    root fractures is tested on all of them, and one on a measure of the recording has
    none to rest on (the first version counted 0 fractures and could not test either)."""
    over = ("rig.root_fracture_torque_Nm=0.5", "transform.min_primitives=100")
    cfg = default_config("hypothesis=h1_working_policy", "hypothesis.trials=8", *over)
    h = replace(cfg.hypothesis, criterion=CriterionConfig("root_fracture"))
    raw = tmp_path / "raw"
    raw.mkdir()
    exp = run_experiment(fce_run(replace(cfg, hypothesis=h), 1), models_dir, raw)
    arm = exp.metrics["arms"]["working"]
    assert arm["analysed"] == 0 and arm["not_analysed"] == 8
    truth = [load_truth(raw, tid)["outcome"]["root_fracture"] for tid in exp.trials.trial_id]
    assert all(truth) and arm["root_fracture"] == 8 and arm["met"] == 8
    assert exp.metrics["test"]["rates"][0]["n"] == 8
    assert exp.metrics["verdict"] == SUPPORTED
    assert exp.metrics["continuous"] is None           # an observation: yes/no by nature
    on_recording = replace(h, criterion=CriterionConfig("slope_ratio", "<=", 0.5))
    # more primitives than a trial can have: refused before any trial
    with pytest.raises(ConfigError, match=r"fce\.policy\.max_primitives=16"):
        run_experiment(fce_run(replace(cfg, hypothesis=on_recording), 1), models_dir,
                       tmp_path / "unused")
    # as many as a trial can have, but the roots fracture first: found only after the trials
    raw2 = tmp_path / "raw2"
    raw2.mkdir()
    cfg16 = replace(cfg, transform=replace(cfg.transform, min_primitives=16))
    with pytest.raises(DatasetError, match="slope_ratio"):
        run_experiment(fce_run(replace(cfg16, hypothesis=on_recording), 1), models_dir, raw2)


def _contour(slopes: list[float], gap: float = 0.0, offset: float = 0.0,
             noise: float = 0.0, seed: int = 0):
    """The unfiltered contour of a tooth rocked to ±0.5 rad at 0.2 rad/s, 100 Hz, whose
    elastic slope is ``slopes[i]`` (Nm/rad) during excursion i: T = A tanh(k (|θ| − gap)
    / A) beyond a dead zone, A = 2 Nm, plus a sensor offset and noise."""
    from toothpbd.experiments.measures import Contour

    rng = np.random.default_rng(seed)
    t_all, a_all, q_all = [], [], []
    t0 = 0.0
    for i, k in enumerate(slopes):
        s = 1.0 if i % 2 == 0 else -1.0
        u = np.linspace(0.0, 1.0, 500)
        x = 0.5 * np.sin(np.pi * u)
        q = 2.0 * np.tanh(k * np.maximum(0.0, x - gap) / 2.0)
        t_all.append(t0 + 5.0 * u)
        a_all.append(s * x)
        q_all.append(s * q)
        t0 += 5.0 + 0.01
    t = np.concatenate(t_all)
    return Contour(t, np.concatenate(a_all) + rng.normal(0, noise * 0.01, len(t)),
                   np.concatenate(q_all) + offset + rng.normal(0, noise * 0.03, len(t)))


def test_the_slope_ratio_reads_a_known_contour():
    """Known truth: a tooth whose elastic slope falls by 8 % per excursion, behind a dead
    zone, with a sensor offset and noise: the ratio of its last buccal slope to its first
    is read to 0.02; it is the same without dead zone, offset or noise; fewer than three
    buccal estimates are not measured (NaN, "loosened" None) rather than a "no"."""
    from toothpbd.experiments.measures import excursion_slopes, meets, slope_ratio

    fce = CFG.fce
    slopes = [12.0 * 0.92 ** i for i in range(12)]
    truth = slopes[-1] / slopes[1]                 # the buccal excursions are 1, 3, ..., 11
    for kw in ({}, {"gap": 0.03, "offset": -0.2, "noise": 1.0}):
        ratio, ref = slope_ratio(excursion_slopes(_contour(slopes, **kw), fce), fce)
        assert ratio == pytest.approx(truth, abs=0.02), kw
        assert ref == pytest.approx(slopes[1], rel=0.05)
    ratio, _ = slope_ratio(excursion_slopes(_contour(slopes[:3]), fce), fce)
    assert np.isnan(ratio)
    m = {"slope_ratio": ratio, "loosened": None}
    assert meets(CriterionConfig("loosened"), m) is None
    assert meets(CriterionConfig("slope_ratio", "<=", 0.5), m) is None


def test_the_side_asymmetry_sees_a_stiffer_lingual_side():
    """Known truth: the same contour on both sides reads about 0; a lingual side that
    stiffens by 30 Nm/rad beyond 0.1 rad (a bone) reads ln of about 4."""
    from toothpbd.experiments.measures import Contour, excursion_slopes, side_asymmetry

    fce = CFG.fce
    c = _contour([12.0] * 6)
    assert side_asymmetry(excursion_slopes(c, fce), c, fce) == pytest.approx(0.0, abs=0.05)
    bone = np.where(c.angle_rad > 0.1, 30.0 * (c.angle_rad - 0.1), 0.0)
    c2 = Contour(c.t_s, c.angle_rad, c.torque_Nm + bone)
    assert side_asymmetry(excursion_slopes(c2, fce), c2, fce) > np.log(3.0)


def test_the_compiled_contour_fit_is_scipys_least_squares(monkeypatch):
    """Reference library: the compiled Trust Region Reflective fit gives scipy's
    ``least_squares`` result (same success, parameters to a relative 1e-6) on 300
    contours that bend, stay straight (the plateau pinned to its upper bound), start
    at the dead zone's bound or are mostly noise, and on every path that
    :func:`excursion_slopes` fits on a noisy known contour; it takes the same steps
    (the same termination status and number of evaluations in all but 2 % of the
    fits, where rounding tips a yes/no test), stops at the same point when the
    budget runs out, and refuses what ``least_squares`` refuses."""
    from toothpbd.experiments import measures
    from toothpbd.experiments.contour_fit import fit_elastic_contour, least_squares_reference

    rng = np.random.default_rng(7)
    cases = []
    for i in range(300):
        kind = i % 4
        m = int(rng.integers(15, 400))
        a, k, t0 = rng.uniform(0.2, 3.0), rng.uniform(5.0, 80.0), rng.uniform(0.0, 0.02)
        x = np.sort(rng.uniform(0.0, rng.uniform(0.02, 0.2), m))
        if kind == 1:                              # straight: no bend within the push
            y = k * np.maximum(0.0, x - t0) * rng.uniform(0.5, 1.0)
        else:
            y = a * np.tanh(k * np.maximum(0.0, x - t0) / a)
        y = y + rng.normal(0.0, (0.5 if kind == 3 else 0.01) * max(np.ptp(y), 1e-3), m)
        span = max(np.ptp(y), 1e-3)
        k0 = k * rng.uniform(0.5, 1.5)
        lo = np.array([0.3 * span, 0.2 * k0, x.min() - 1.0])
        hi = np.array([10.0 * span, 5.0 * k0, x.max()])
        guess = x.min() - 1.0 if kind == 2 else t0 + rng.normal(0.0, 0.005)
        cases.append((x, y, np.clip([span, k0, guess], lo, hi), lo, hi))
    seen = []
    original = measures.fit_elastic_contour

    def capture(x, y, start, lo, hi):
        seen.append((x.copy(), y.copy(), start.copy(), lo.copy(), hi.copy()))
        return original(x, y, start, lo, hi)

    monkeypatch.setattr(measures, "fit_elastic_contour", capture)
    measures.excursion_slopes(_contour([12.0 * 0.92 ** i for i in range(12)], gap=0.03,
                                       offset=-0.2, noise=1.0), CFG.fce)
    assert len(seen) >= 12
    same_steps, active = 0, np.zeros((2, 3), dtype=int)
    for x, y, start, lo, hi in cases + seen:
        want = least_squares_reference(x, y, start, lo, hi)
        got, status, nfev = fit_elastic_contour(x, y, start, lo, hi)
        assert (status > 0) == want.success
        assert np.all(np.abs(got - want.x) <= 1e-6 * np.abs(want.x) + 1e-12 * (hi - lo)), (
            got, want.x)
        same_steps += status == want.status and nfev == want.nfev
        active[0] += want.active_mask == -1
        active[1] += want.active_mask == 1
    assert same_steps >= 0.98 * len(cases + seen), same_steps
    # the bounds were exercised: the plateau at both of its bounds, the dead zone's
    # end at its lower one
    assert active[1, 0] >= 20 and active[0, 0] >= 5 and active[0, 2] >= 20, active
    for x, y, start, lo, hi in cases[:40]:        # the budget runs out
        want = least_squares_reference(x, y, start, lo, hi, max_nfev=3)
        got, status, nfev = fit_elastic_contour(x, y, start, lo, hi, 3)
        assert status == want.status and nfev == want.nfev <= 3
        assert np.all(np.abs(got - want.x) <= 1e-6 * np.abs(want.x) + 1e-12 * (hi - lo))
    x, y, start, lo, hi = cases[0]
    for bad in ((x, np.where(np.arange(len(y)) == 3, np.nan, y), start, lo, hi),
                (x, y, hi + 1.0, lo, hi), (x, y, start, lo, np.where([1, 0, 0], lo, hi))):
        with pytest.raises(ValueError):
            least_squares_reference(*bad)
        with pytest.raises(ValueError):
            fit_elastic_contour(*bad)


def test_trials_the_analysis_cannot_use_are_kept_and_the_trial_table_is_written(
        tmp_path, models_dir):
    """Roots that fracture at 5 Nm: some runs end before the criterion's measure, the
    slope ratio, can be taken (``loosened`` is then the observation's: not loose).
    Those trials stay in the table, `met` missing (a Parquet null), out of the test;
    the table is written as the stage writes it."""
    import pyarrow.parquet as pq

    from toothpbd.io import write_parquet

    exp, _ = experiment(tmp_path, models_dir, "h3_fz_crucial", "rig.root_fracture_torque_Nm=5.0",
                        "hypothesis.criterion.measure=slope_ratio",
                        "hypothesis.criterion.op='<='", "hypothesis.criterion.threshold=0.35",
                        trials=8)
    t = exp.trials
    assert t["met"].isna().any() and t["met"].notna().any()
    assert not t.loc[t["met"].isna(), "measured"].any()
    assert exp.metrics["qc"]["trials_not_measured"] == int(t["met"].isna().sum())
    write_parquet(t, tmp_path / "trials.parquet")
    back = pq.read_table(tmp_path / "trials.parquet")
    assert str(back.schema.field("met").type) == "bool"
    assert back.column("met").null_count == int(t["met"].isna().sum()) > 0


def test_an_arms_unknown_policy_shape_names_the_arms_key(tmp_path, models_dir):
    cfg = default_config("hypothesis=h3_fz_crucial", "hypothesis.trials=6")
    control, treatment = cfg.hypothesis.arms
    arms = [control, ArmConfig(treatment.name, {**dict(treatment.policy), "shape": "nope"})]
    cfg = replace(cfg, hypothesis=replace(cfg.hypothesis, arms=arms))
    with pytest.raises(ConfigError) as err:
        run_experiment(fce_run(cfg, 1), models_dir, tmp_path)
    assert err.value.key == "hypothesis.arms[1].policy.shape" and err.value.value == "nope"



def test_a_failed_stage_names_the_robots_recordings_where_they_would_have_been(tmp_path):
    """The robot's recordings are written into the stage's temporary directory, which is
    removed when the stage fails: its errors name the published place instead."""
    from toothpbd.errors import Problem, RecordingError
    from toothpbd.pipeline.reproduce import unwritten

    tmp, raw = tmp_path / ".h3.x1y2.tmp", tmp_path / "h3"
    e = RecordingError([
        Problem(str(tmp / "a_00" / "wrench.parquet"), "saturated", "plateaus", column="tx_Nm"),
        Problem(str(tmp / "a_00"), "too_short", f"{tmp / 'a_00'} is short")])
    out = unwritten(e, tmp, raw)
    assert [p.file for p in out.problems] == [str(raw / "a_00" / "wrench.parquet"),
                                              str(raw / "a_00")]
    assert str(tmp) not in str(out) and "not kept" in out.problems[0].message
    assert out.codes == e.codes and out.problems[0].column == "tx_Nm"


def test_the_theil_sen_slope_is_scipys_to_the_bit():
    from scipy.stats import theilslopes

    from toothpbd.experiments.measures import theil_sen_slope

    rng = np.random.default_rng(4)
    for n in range(2, 40):
        x = rng.integers(0, max(2, n // 2), n).astype(float)   # ties in x, as pushes have
        if np.ptp(x) == 0:
            continue
        y = np.log(rng.uniform(10.0, 300.0, n))
        assert theil_sen_slope(y, x) == float(theilslopes(y, x).slope), n


def test_a_criterion_on_iterations_until_loose_counts_the_teeth_that_never_loosened():
    """A tooth not loose by the end of its trial is censored at its primitives: it is not
    loose within any N, and it is loose only after N if its trial ran N primitives."""
    from toothpbd.experiments.measures import meets

    nan = float("nan")
    loose_at_5 = {"loosened": True, "iterations_until_loose": 5.0, "primitives": 16.0}
    never = {"loosened": False, "iterations_until_loose": nan, "primitives": 16.0}
    broke_at_4 = {"loosened": False, "iterations_until_loose": nan, "primitives": 4.0}
    within_8, after_8 = CriterionConfig("iterations_until_loose", "<=", 8.0), \
        CriterionConfig("iterations_until_loose", ">", 8.0)
    assert [meets(within_8, m) for m in (loose_at_5, never, broke_at_4)] == [True, False, False]
    assert [meets(after_8, m) for m in (loose_at_5, never, broke_at_4)] == [False, True, None]
    assert meets(within_8, {"loosened": None, "iterations_until_loose": nan}) is None


def test_trials_too_short_for_the_slope_ratio_are_named_with_the_primitives(tmp_path,
                                                                            models_dir):
    """Three primitives a trial pass the check against transform.min_primitives, and
    every trial is analysed, but none gives the slope ratio 'loosened' needs: the error
    says so, naming max_primitives, and nothing is written."""
    from toothpbd.pipeline.reproduce import reproduce

    out = tmp_path / "o"
    with pytest.raises(DatasetError) as info:
        reproduce(default_config("hypothesis=h3_fz_crucial", "hypothesis.trials=6",
                                 "fce.policy.max_primitives=3", "fce.keep_recordings=false",
                                 f"fce.out_dir={out}", f"paths.models_dir={models_dir}"))
    text = str(info.value)
    assert "0 of 12 not analysed; 12 without 'loosened' measured" in text
    assert "trials of at most 3 primitives (max_primitives) may give too few" in text
    assert not out.exists() or not any(out.rglob("*.json"))
