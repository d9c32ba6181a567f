"""Calibration worlds: null worlds whose arms are equal by construction, pairs of teeth that
differ but come from one population, effect worlds whose truth is the rig's, and the
summary's intervals (``toothpbd.experiments.calibration``, ``docs/planning.md``)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from conftest import default_config
from fce_models import write_policy
from toothpbd.config import check_config
from toothpbd.errors import ConfigError
from toothpbd.experiments import calibration as cal
from toothpbd.experiments.control_node import policy_shapes
from toothpbd.experiments.experiment import run_experiment
from toothpbd.experiments.hypothesis import arm_policies
from toothpbd.experiments.trials import run_trial_batch, teeth, write_recordings
from toothpbd.pipeline.reproduce import fce_run
from toothpbd.world.rig import N_DEVIATES, pair_deviates, sample_tooth, tooth_from_deviates


@pytest.fixture(scope="module")
def models_dir(tmp_path_factory) -> Path:
    return write_policy(tmp_path_factory.mktemp("models"))


def _run(hypothesis: str, trials: int, *overrides: str):
    cfg = default_config(f"hypothesis={hypothesis}", f"hypothesis.trials={trials}", *overrides)
    return fce_run(cfg, 1), cfg.hypothesis


def test_the_models_hash_covers_what_the_fce_reads_and_not_where_it_lies(models_dir, tmp_path):
    """models_sha256: the same for a copy of the models elsewhere; different when a
    policy file the FCE loads changes, its metadata or its arrays; unchanged by a model
    the FCE does not load (a reaction model)."""
    import shutil

    base = cal.models_sha256(models_dir)
    copy = shutil.copytree(models_dir, tmp_path / "elsewhere" / "models")
    assert cal.models_sha256(copy) == base
    (copy / "reaction_pig_lingual.json").write_text("{}")
    assert cal.models_sha256(copy) == base
    meta = json.loads((copy / "policy_pig_buccal.json").read_text())
    meta["goal_rad"] = -0.3
    (copy / "policy_pig_buccal.json").write_text(json.dumps(meta))
    assert cal.models_sha256(copy) != base
    other = shutil.copytree(models_dir, tmp_path / "arrays")
    data = dict(np.load(other / "policy_pig_buccal.npz"))
    data["weights"] = data["weights"][::-1].copy()
    np.savez(other / "policy_pig_buccal.npz", **data)
    assert cal.models_sha256(other) != base


# ------------------------------------------------------------------ the pairs


def test_pair_difference_zero_gives_todays_teeth_and_seeds():
    """With fce.pair_difference 0 (the default) both arms of a paired hypothesis get the
    tooth the rig population draws from the trial's own generator (sample_tooth of
    SeedSequence([seed, 0, i, 99])) and the same seed; with 0.5 the first arm's teeth
    stay those, the second arm's differ."""
    run, _ = _run("h3_fz_crucial", 6)
    assert run.fce.pair_difference == 0.0
    policies = arm_policies(run)
    first, second = teeth(run, policies[0], 0), teeth(run, policies[1], 1)
    for i, ((a, seed_a), (b, seed_b)) in enumerate(zip(first, second, strict=True)):
        rng = np.random.default_rng(np.random.SeedSequence([run.seed, 0, i, 99]))
        today = sample_tooth(policies[0].jaw, policies[0].tooth, run.rig, rng)
        assert a == today and b == today
        assert seed_a == seed_b == (run.seed, 0, i)
    diff = dataclasses.replace(run, fce=dataclasses.replace(run.fce, pair_difference=0.5))
    assert [t for t, _ in teeth(diff, policies[0], 0)] == [t for t, _ in first]
    moved = teeth(diff, policies[1], 1)
    assert all(m.lingual != a.lingual for (m, _), (a, _) in zip(moved, first, strict=True))


def test_the_two_teeth_of_a_pair_come_from_one_population():
    """z₂ = √(1 − d²) z + d e: standard normal like z (Kolmogorov–Smirnov against N(0, 1))
    with correlation √(1 − d²); the teeth made from z and z₂ have the same distribution
    (two-sample KS on the lingual stiffness and the buccal gum angle of 3000 pairs)."""
    rig = default_config().rig
    d = 0.6
    rng = np.random.default_rng(3)
    z = rng.standard_normal((3000, N_DEVIATES))
    z2 = np.array([pair_deviates(row, d, rng) for row in z])
    assert stats.kstest(z2.ravel(), "norm").pvalue > 1e-3
    r = np.corrcoef(z[:, 0], z2[:, 0])[0, 1]
    assert abs(r - np.sqrt(1 - d * d)) < 0.04
    assert np.array_equal(pair_deviates(z[0], 0.0, rng), z[0])
    one = [tooth_from_deviates("plastic", "molar", rig, row) for row in z]
    two = [tooth_from_deviates("plastic", "molar", rig, row) for row in z2]
    for get in (lambda t: t.lingual.stiffness_Nm_per_rad, lambda t: t.gum_angle_buccal_rad):
        a, b = np.array([get(t) for t in one]), np.array([get(t) for t in two])
        assert stats.ks_2samp(a, b).pvalue > 1e-3
        assert not np.allclose(a, b)


@pytest.mark.parametrize("override,key", [
    ("fce.pair_difference=1.5", "fce.pair_difference"),
    ("calibration.level=1.0", "calibration.level"),
    ("calibration.null_pair_differences=[0.0,-0.5]", "calibration.null_pair_differences"),
    ("calibration.null_designs.h3_fz_crucial=[pairs]", "calibration.null_designs.h3_fz_crucial"),
    ("calibration.effect_seed_offset=10", "calibration.effect_seed_offset")])
def test_unusable_pair_and_calibration_settings_are_rejected_by_key(override, key):
    check_config(default_config())
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        check_config(default_config(override))


# ------------------------------------------------------------------ null worlds


def test_a_null_world_runs_the_control_policy_in_both_arms():
    run, h = _run("h6_large_goals_gum", 6)
    null = cal.null_hypothesis(h, paired=False)
    assert [a.name for a in null.arms] == [a.name for a in h.arms]
    assert null.arms[1].policy == h.arms[0].policy != h.arms[1].policy
    assert null.paired is False
    p = arm_policies(dataclasses.replace(run, hypothesis=null))
    assert p[0] == p[1]
    one, _ = _run("h1_working_policy", 6)
    with pytest.raises(ConfigError, match=r"hypothesis\.arms"):
        cal.null_hypothesis(one.hypothesis, paired=True)


def _trials(run, h, world, models_dir, tmp_path):
    r = cal.world_run(run, h, world)
    exp = run_experiment(r, models_dir, tmp_path)
    return exp.trials, r


def test_identical_pairs_give_identical_trials_different_pairs_do_not(models_dir, tmp_path):
    """A paired null world with pair difference 0: the same tooth, seed and policy under both
    arms, so every trial of the two arms is the same trial (its truth sidecar, its
    measures, its outcome). With 0.8 the first arm's teeth stay, the second arm's differ
    and so does what the rig does to them (the final damage of the truth)."""
    run, h = _run("h3_fz_crucial", 5)
    same, _ = _trials(run, h, cal.World("null", h.name, True, 7, "rig", 0.0), models_dir,
                      tmp_path / "same")
    arms = [a.name for a in h.arms]
    a, b = (same[same["arm"] == n].sort_values("trial").reset_index(drop=True) for n in arms)
    assert a["met"].tolist() == b["met"].tolist()
    np.testing.assert_array_equal(a["slope_ratio"].to_numpy(float),
                                  b["slope_ratio"].to_numpy(float))
    for k in range(5):
        ta = json.loads((tmp_path / "same" / "truth" / f"{arms[0]}_{k:02d}.json").read_text())
        tb = json.loads((tmp_path / "same" / "truth" / f"{arms[1]}_{k:02d}.json").read_text())
        assert ta["tooth"] == tb["tooth"] and ta["outcome"] == tb["outcome"]
    differ = cal.world_run(run, h, cal.World("null", h.name, True, 7, "rig", 0.8))
    p = arm_policies(differ)
    shapes = policy_shapes(models_dir, p[0].shape)
    runs = [run_trial_batch([(f"{n}_{k:02d}", params, p[i], shapes, seed)
                             for k, (params, seed) in enumerate(teeth(differ, p[i], i))],
                            differ) for i, n in enumerate(arms)]
    for k in range(5):
        ta, tb = runs[0][k]["truth"], runs[1][k]["truth"]
        assert ta["tooth"] == json.loads((tmp_path / "same" / "truth" /
                                          f"{arms[0]}_{k:02d}.json").read_text())["tooth"]
        assert ta["tooth"]["lingual"] != tb["tooth"]["lingual"]
        assert ta["outcome"]["final_damage"] != tb["outcome"]["final_damage"]


# ------------------------------------------------------------------ the truth


@pytest.mark.parametrize("hypothesis,paired,scales,truth_key", [
    ("h6_large_goals_gum", True, {}, "gum_damage"),
    ("h3_fz_crucial", False, {"plastic_damage_rate": 2.0}, "loose")])
def test_an_effect_worlds_true_rates_are_the_truth_sidecars(models_dir, tmp_path, hypothesis,
                                                            paired, scales, truth_key):
    """The truth an effect family's rates come from (robot and rig only) is, trial by
    trial, the outcome in the truth sidecar that the FCE's own trial path writes for the
    same trial (run_trial_batch, write_recordings); both outcomes occur."""
    run, h = _run(hypothesis, 5, "execution.fce_batch_size=4")
    world = cal.World("effect", h.name, paired, 11, "fast", 0.0)
    r = cal.world_run(run, h, world)
    r = dataclasses.replace(r, rig=cal.population_rig(r, scales, "fast"))
    policies = arm_policies(r)
    for i, (arm, policy) in enumerate(zip(r.hypothesis.arms, policies, strict=True)):
        shapes = policy_shapes(models_dir, policy.shape)
        jobs = [(f"{arm.name}_{k:02d}", params, policy, shapes, seed)
                for k, (params, seed) in enumerate(teeth(r, policy, i))]
        write_recordings(run_trial_batch(jobs, r), tmp_path)
    met = cal.truth_met(r, models_dir)
    for arm, got in zip(r.hypothesis.arms, met, strict=True):
        side = [json.loads((tmp_path / "truth" / f"{arm.name}_{k:02d}.json").read_text())
                ["outcome"][truth_key] for k in range(5)]
        assert got.tolist() == side
    assert 0 < sum(int(m.sum()) for m in met) < 10
    rates = cal.true_rates(met, r.hypothesis, 0.05, 0.95)
    assert rates.met == [int(m.sum()) for m in met]
    assert rates.n == 5


def test_true_rates_of_pairs_and_of_independent_arms():
    """Paired: the effect is the share of pairs going the predicted way less the share
    going the other way, its interval the two Clopper–Pearson intervals at 97.5 %
    (Bonferroni); unpaired: the rate difference with Newcombe's interval, which
    contains it."""
    c = np.array([1, 1, 0, 0, 0, 0, 1, 0, 0, 0] * 4, dtype=bool)
    t = np.array([0, 1, 0, 0, 1, 1, 1, 0, 1, 0] * 4, dtype=bool)
    _, h = _run("h6_large_goals_gum", 20)       # prediction above
    r = cal.true_rates([c, t], h, 0.05, 0.95)
    b, d = 4 * 3, 4 * 1
    assert (r.predicted, r.opposite) == (b / 40, d / 40)
    assert r.effect == pytest.approx((b - d) / 40)
    b_ci = stats.binomtest(b, 40).proportion_ci(0.975, "exact")
    d_ci = stats.binomtest(d, 40).proportion_ci(0.975, "exact")
    assert r.effect_low == pytest.approx(b_ci.low - d_ci.high)
    assert r.effect_high == pytest.approx(b_ci.high - d_ci.low)
    assert 0 < r.planned_power < 1
    u = cal.true_rates([c, t], dataclasses.replace(h, paired=False), 0.05, 0.95)
    assert u.effect == pytest.approx(t.mean() - c.mean())
    assert u.effect_low < u.effect < u.effect_high
    assert u.predicted is None


# ------------------------------------------------------------------ the summary


def _table(null_supported: list[bool], effect_supported: list[bool]) -> pd.DataFrame:
    rows = []
    for i, s in enumerate(null_supported):
        rows.append({"kind": "null", "hypothesis": "h", "paired": i % 2 == 0, "seed": i,
                     "population": "rig", "pair_difference": 0.5 * (i % 3), "supported": s,
                     "planned_power": np.nan, "true_effect": 0.0})
    for i, s in enumerate(effect_supported):
        rows.append({"kind": "effect", "hypothesis": "h", "paired": True, "seed": 100 + i,
                     "population": "rig", "pair_difference": 0.0, "supported": s,
                     "planned_power": 0.6 + 0.01 * i, "true_effect": 0.4})
    return pd.DataFrame(rows)


@pytest.mark.parametrize("k,n", [(0, 30), (3, 200), (11, 200), (200, 200)])
def test_the_false_support_interval_is_clopper_pearson(k, n):
    """The summary's interval is scipy's exact (Clopper–Pearson) interval, which is the
    beta quantiles B(α/2; k, n − k + 1) and B(1 − α/2; k + 1, n − k)."""
    table = _table([i < k for i in range(n)], [True, False, True])
    s = cal.summarize(table, 0.05, 0.95)["summary"]
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    assert (s["false_support_ci_low"], s["false_support_ci_high"]) == (ci.low, ci.high)
    low = stats.beta.ppf(0.025, k, n - k + 1) if k > 0 else 0.0
    high = stats.beta.ppf(0.975, k + 1, n - k) if k < n else 1.0
    assert s["false_support_ci_low"] == pytest.approx(low, abs=1e-9)
    assert s["false_support_ci_high"] == pytest.approx(high, abs=1e-9)
    assert s["false_support_rate"] == k / n and s["n_null_worlds"] == n
    assert s["false_support_within_alpha"] == (low <= 0.05)


def test_the_summary_counts_power_and_the_planned_power_per_design():
    table = _table([False] * 9 + [True], [True, False, True, True])
    out = cal.summarize(table, 0.05, 0.95)
    s, detail = out["summary"], out["detail"]
    assert (s["supported"], s["n_effect_worlds"], s["power"]) == (3, 4, 0.75)
    assert s["planned_power_median"] == pytest.approx(0.615)
    assert s["planned_power_mean"] == pytest.approx(0.615)
    by = detail["null"]["by_design"]
    assert by["paired"]["n"] + by["unpaired"]["n"] == 10
    assert sum(v["k"] for v in by.values()) == 1
    assert sum(v["n"] for v in detail["null"]["by_pair_difference"].values()) == 5


def test_the_summary_counts_the_loose_verdicts_that_hold_within_the_margin():
    """Worlds of a criterion on loosened carry whether their verdict holds within
    fce.loose_margin, others None: the shares count only the former, by kind and among
    the supported."""
    table = _table([True, True, False, False, False, True], [True, True, False, True])
    table["loose_threshold_holds"] = [False, True, True, None, True, None,
                                      True, False, False, None]
    detail = cal.summarize(table, 0.05, 0.95, loose_margin=0.02)["detail"]
    loose = detail["loose_threshold"]
    assert detail["loose_margin"] == 0.02
    assert (loose["null"]["k"], loose["null"]["n"]) == (3, 4)
    assert (loose["null_supported"]["k"], loose["null_supported"]["n"]) == (1, 2)
    assert (loose["effect"]["k"], loose["effect"]["n"]) == (1, 3)
    assert (loose["effect_supported"]["k"], loose["effect_supported"]["n"]) == (1, 2)
    ci = stats.binomtest(3, 4).proportion_ci(confidence_level=0.95, method="exact")
    assert (loose["null"]["ci_low"], loose["null"]["ci_high"]) == (ci.low, ci.high)
    # no world of a criterion on loosened: no such detail
    table["loose_threshold_holds"] = None
    detail = cal.summarize(table, 0.05, 0.95, loose_margin=0.02)["detail"]
    assert "loose_threshold" not in detail and "loose_margin" not in detail


def test_worlds_are_spread_over_the_cells_with_their_own_seeds():
    cells = cal.cells_of([("a", True), ("b", False)], ["rig", "wide"], [0.0, 0.5])
    assert len(cells) == 2 * 2 + 2
    assert ("b", False, "wide", 0.0) in cells and ("b", False, "wide", 0.5) not in cells
    worlds = cal.grid_worlds("null", 13, cells, 1000)
    assert [w.seed for w in worlds] == list(range(1000, 1013))
    counts = pd.Series([w.family for w in worlds]).value_counts()
    assert counts.max() - counts.min() <= 1


def test_a_population_outside_the_rigs_limits_is_rejected_by_name():
    run, _ = _run("h3_fz_crucial", 6)
    rig = cal.population_rig(run, {"plastic.stiffness_Nm_per_rad": 1.25}, "strong")
    assert rig.plastic.stiffness_Nm_per_rad == pytest.approx(1.25 * run.rig.plastic
                                                             .stiffness_Nm_per_rad)
    with pytest.raises(ConfigError, match=r"calibration\.populations\.bad"):
        cal.population_rig(run, {"fz_damage_effect": 2.0}, "bad")
    with pytest.raises(ConfigError, match=r"calibration\.populations\.typo"):
        cal.population_rig(run, {"no_such_key": 1.0}, "typo")
