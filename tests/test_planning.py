"""Power and sample size against statsmodels, scipy and simulation; the sequential
design's error rates; ``toothpbd plan``."""

from __future__ import annotations

import json
import math
import re
import shutil

import numpy as np
import pytest
from scipy import integrate, stats
from statsmodels.stats.contingency_tables import mcnemar
from statsmodels.stats.power import NormalIndPower
from statsmodels.stats.proportion import binom_test_reject_interval, proportion_effectsize

from conftest import REPO, default_config
from fce_models import write_policy
from toothpbd.experiments.planning import (
    Design,
    boschloo_region,
    design_of,
    fisher_pvalues,
    log_mixture_e,
    mcnemar_critical,
    paired_bound_critical,
    plan_hypothesis,
    power,
    power_binomial,
    rig_power,
    sample_sizes,
    simulate_sequential,
    unpaired_region,
)
from toothpbd.experiments.stats import SUPPORTED, one_arm, paired, unpaired

ALPHA = 0.05


def _one_arm(p0, p1):
    return Design("binomial", "above" if p1 > p0 else "below", ALPHA, abs(p1 - p0), p0,
                  None, None, 0.0)


def _unpaired(test, pc, pt):
    # min_effect 0: the power of the test alone, which statsmodels computes
    return Design(test, "above" if pt > pc else "below", ALPHA, abs(pt - pc), None, pc, None,
                  0.0)


def _paired(p_pred, p_opp):
    return Design("mcnemar", "above", ALPHA, p_pred - p_opp, None, None, p_opp, 0.0)


# ------------------------------------------------------------ rejection regions


@pytest.mark.parametrize("p0", [0.3, 0.5, 0.8])
@pytest.mark.parametrize("prediction", ["above", "below"])
def test_exact_binomial_power_is_statsmodels_rejection_interval_enumerated(p0, prediction):
    """statsmodels' one-sided rejection interval of the exact binomial test (P ≤ α; no
    outcome here has P = α exactly), its probability under p1: the same number."""
    p1 = min(0.95, p0 + 0.2) if prediction == "above" else max(0.05, p0 - 0.2)
    for n in (5, 12, 20, 37, 60):
        alt = "larger" if prediction == "above" else "smaller"
        low, upp = binom_test_reject_interval(p0, n, alpha=ALPHA, alternative=alt)
        expected = (stats.binom.sf(upp - 1, n, p1) if prediction == "above"
                    else stats.binom.cdf(low, n, p1))
        assert power_binomial(n, p0, p1, ALPHA, prediction) == pytest.approx(expected,
                                                                               abs=1e-12)


def test_binomial_and_mcnemar_regions_are_the_verdicts_of_the_stats_module():
    """Every outcome in the region is supported by :mod:`toothpbd.experiments.stats`,
    every other one is not."""
    for n in range(1, 31):
        crit = mcnemar_critical(n, ALPHA)
        for k in range(n + 1):
            r = one_arm(k, n, 0.5, "above", ALPHA)
            assert (r.verdict == SUPPORTED) == (k >= crit[n]), (n, k)
    for m in range(0, 16):
        for b in range(m + 1):
            t = np.r_[np.ones(b, bool), np.zeros(m - b, bool), np.zeros(3, bool)]
            c = np.r_[np.zeros(m, bool), np.zeros(3, bool)]
            c[b:m] = True
            t_res = paired(c, t, "above", ALPHA, 0.25)
            assert (t_res.verdict == SUPPORTED) == (b >= mcnemar_critical(m, ALPHA)[m]), (m, b)


def test_regions_with_a_min_effect_are_the_verdicts_of_the_stats_module():
    """Where the effect's bound can fall below ``min_effect`` though the test rejects
    (many trials, a large min_effect), the region still holds exactly the outcomes the
    verdict calls supported: McNemar on 60 pairs, Fisher and Boschloo on 30 + 30."""
    n, me = 60, 0.3
    for b in range(n + 1):
        for d in range(n + 1 - b):
            t = np.r_[np.ones(b, bool), np.zeros(d, bool), np.zeros(n - b - d, bool)]
            c = np.r_[np.zeros(b, bool), np.ones(d, bool), np.zeros(n - b - d, bool)]
            expected = paired(c, t, "above", ALPHA, me).verdict == SUPPORTED
            m = b + d
            crit = max(mcnemar_critical(m, ALPHA)[m], paired_bound_critical(n, ALPHA, me))
            assert expected == (b >= crit), (b, d)
    bites = 0
    for test, prediction in (("fisher", "above"), ("boschloo", "below")):
        region = unpaired_region(test, 30, 30, ALPHA, prediction, 0.4)
        plain = unpaired_region(test, 30, 30, ALPHA, prediction)
        bites += int((plain & ~region).sum())
        for kt in range(31):
            for kc in range(31):
                v = unpaired(kc, 30, kt, 30, prediction, ALPHA, 0.4, test).verdict
                assert region[kt, kc] == (v == SUPPORTED), (test, kt, kc)
    assert bites > 0          # the bound's condition takes tables out of both regions


def test_fisher_pvalues_of_every_table_are_scipys():
    for nt, nc in ((6, 6), (5, 9)):
        for pred, alt in (("above", "greater"), ("below", "less")):
            fp = fisher_pvalues(nt, nc, pred)
            for kt in range(nt + 1):
                for kc in range(nc + 1):
                    p = stats.fisher_exact([[kt, kc], [nt - kt, nc - kc]], alternative=alt)
                    assert fp[kt, kc] == pytest.approx(p.pvalue, rel=1e-9, abs=1e-14)


@pytest.mark.parametrize("nt,nc,prediction", [(8, 8, "above"), (10, 10, "below"),
                                               (7, 11, "above")])
def test_boschloo_region_is_scipys_decision_on_every_table(nt, nc, prediction):
    region = boschloo_region(nt, nc, ALPHA, prediction)
    alt = "greater" if prediction == "above" else "less"
    for kt in range(nt + 1):
        for kc in range(nc + 1):
            p = stats.boschloo_exact([[kt, kc], [nt - kt, nc - kc]], alternative=alt).pvalue
            assert region[kt, kc] == (p < ALPHA), (kt, kc, p)


# ------------------------------------------------------- power against simulation


def _mc_close(simulated: float, exact: float, draws: int) -> bool:
    se = math.sqrt(max(exact * (1 - exact), 1e-4) / draws)
    return abs(simulated - exact) <= 4 * se


def test_planned_power_matches_the_exact_tests_on_simulated_draws():
    """Draw the trials' outcomes, run the verdict's own test on each experiment
    (:mod:`toothpbd.experiments.stats`): the share supported is the planner's power
    within 4 Monte-Carlo standard errors."""
    rng = np.random.default_rng(1)
    draws = 3000
    # one arm: 20 trials at p1 = 0.75 against p0 = 0.5
    d, n = _one_arm(0.5, 0.75), 20
    verdict = [one_arm(k, n, 0.5, "above", ALPHA).verdict == SUPPORTED for k in range(n + 1)]
    sim = np.mean(np.asarray(verdict)[rng.binomial(n, 0.75, draws)])
    assert _mc_close(sim, power(d, n), draws)
    # paired: 25 pairs, 35 % going the predicted way, 5 % the other
    d, n = _paired(0.35, 0.05), 25
    hits = 0
    for _ in range(draws):
        u = rng.random(n)
        t = u < 0.35                          # treatment met, control not
        c = (u >= 0.35) & (u < 0.40)          # control met, treatment not
        both = u >= 0.7                       # concordant pairs that both met
        hits += paired(c | both, t | both, "above", ALPHA, 0.25).verdict == SUPPORTED
    assert _mc_close(hits / draws, power(d, n), draws)
    # unpaired: Boschloo on 10 per arm, 0.2 against 0.7 (scipy's test, tables cached)
    d, n = _unpaired("boschloo", 0.2, 0.7), 10
    cache: dict[tuple[int, int], bool] = {}
    kc, kt = rng.binomial(n, 0.2, 600), rng.binomial(n, 0.7, 600)
    for a, b in zip(kc, kt, strict=True):
        if (a, b) not in cache:
            cache[(a, b)] = unpaired(int(a), n, int(b), n, "above", ALPHA, 0.25,
                                     "boschloo").verdict == SUPPORTED
    sim = np.mean([cache[(a, b)] for a, b in zip(kc, kt, strict=True)])
    assert _mc_close(sim, power(d, n), 600)


def test_mcnemar_power_is_statsmodels_exact_test_enumerated():
    """Sum over every (predicted-way, other-way) discordant count of its multinomial
    probability where statsmodels' exact McNemar (two-sided, halved) rejects."""
    n, pb, pd_ = 18, 0.3, 0.1
    total = 0.0
    for b in range(n + 1):
        for dd in range(n + 1 - b):
            if b <= dd:
                continue
            p_two = mcnemar([[0, dd], [b, 0]], exact=True).pvalue
            if p_two / 2 < ALPHA:
                total += stats.multinomial.pmf([b, dd, n - b - dd], n, [pb, pd_, 1 - pb - pd_])
    assert power(_paired(pb, pd_), n) == pytest.approx(total, abs=1e-12)


# --------------------------------------------------------------- sample sizes


@pytest.mark.parametrize("design", [
    _one_arm(0.5, 0.75), _one_arm(0.3, 0.6), _one_arm(0.5, 0.3),
    _paired(0.3, 0.05), _paired(0.25, 0.0),
    _unpaired("fisher", 0.5, 0.25), _unpaired("boschloo", 0.2, 0.6),
], ids=lambda d: f"{d.test}-{d.effect:g}")
def test_the_sample_size_is_the_smallest_n_reaching_the_target(design):
    for s in sample_sizes(design, [0.8, 0.9], 200):
        assert s.first is not None
        assert power(design, s.first) >= s.target
        assert power(design, s.first - 1) < s.target
        assert all(power(design, n) < s.target for n in range(1, s.first))
        assert s.stable >= s.first
        assert all(power(design, n) >= s.target for n in range(s.stable, s.searched + 1))


@pytest.mark.parametrize("design,ratio,tolerance", [
    (_one_arm(0.5, 0.75), 0, (0.95, 1.15)), (_one_arm(0.3, 0.6), 0, (0.95, 1.15)),
    (_one_arm(0.5, 0.3), 0, (0.95, 1.15)),
    (_unpaired("boschloo", 0.5, 0.75), 1, (0.95, 1.15)),
    (_unpaired("boschloo", 0.2, 0.6), 1, (0.95, 1.15)),
    # Fisher's test conditions on the margins: conservative, it needs more trials
    (_unpaired("fisher", 0.5, 0.25), 1, (1.0, 1.40)),
], ids=lambda x: x.test if isinstance(x, Design) else None)
def test_exact_sample_sizes_agree_with_statsmodels_normal_approximation(design, ratio,
                                                                        tolerance):
    """statsmodels' power of the one-sided normal test on the arcsine effect size
    (Cohen's h; ``ratio=0`` is one sample): the exact n lies within the stated factors
    of it (a discrete exact test needs as many trials or a few more)."""
    r = design.rates()
    p1, p2 = (r["p1"], r["p0"]) if design.test == "binomial" else (r["treatment"],
                                                                    r["control"])
    h = abs(proportion_effectsize(p1, p2))
    for s in sample_sizes(design, [0.8, 0.9], 200):
        approx = NormalIndPower().solve_power(h, nobs1=None, alpha=ALPHA, power=s.target,
                                              ratio=ratio, alternative="larger")
        lo, hi = tolerance
        assert lo * approx - 1 <= s.first <= hi * approx + 2, (s, approx)


# --------------------------------------------------------- sequential design


def test_the_mixture_e_value_is_its_integral():
    for k, m, p0, pred in ((3, 5, 0.5, "above"), (9, 12, 0.3, "above"), (1, 10, 0.6, "below"),
                           (0, 0, 0.5, "above")):
        lo, hi = (p0, 1.0) if pred == "above" else (0.0, p0)
        num = integrate.quad(lambda p, k=k, m=m: p**k * (1 - p) ** (m - k), lo, hi)[0] / (hi - lo)
        expected = num / (p0**k * (1 - p0) ** (m - k))
        assert math.exp(log_mixture_e(k, m, p0, pred)) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("design", [_one_arm(0.5, 0.75), _one_arm(0.5, 0.3),
                                    _paired(0.3, 0.05), _unpaired("boschloo", 0.5, 0.25)],
                         ids=lambda d: f"{d.test}-{d.prediction}")
def test_the_sequential_design_keeps_alpha_whenever_the_lab_looks(design):
    """Simulated under the null's boundary with a look after every trial and a long
    horizon (300), the share stopping for support stays at most α (3 standard errors);
    with the planned effect it has power, and uses fewer trials than its maximum."""
    rng = np.random.default_rng(7)
    r = simulate_sequential(design, 300, 0.0, 3000, rng)
    assert r.type1 <= ALPHA + 3 * math.sqrt(ALPHA * (1 - ALPHA) / 3000)
    assert r.power > 0.9
    fixed = sample_sizes(design, [0.8], 300)[0].first
    r = simulate_sequential(design, 2 * fixed, 0.2, 3000, rng)
    assert r.type1 <= ALPHA
    assert r.power >= 0.75
    assert r.expected_trials_alternative < 2 * fixed
    assert r.expected_trials_null < 2 * fixed


# ------------------------------------------------------------------- the plan


def test_plan_of_a_shipped_hypothesis_uses_its_own_test_and_min_effect():
    cfg = default_config("hypothesis=h3_fz_crucial")
    d = design_of(cfg.hypothesis, cfg.fce.alpha, cfg.plan)
    assert (d.test, d.prediction, d.effect, d.opposite_rate) == (
        "mcnemar", "below", 0.25, cfg.plan.opposite_rate)
    p = plan_hypothesis(cfg.hypothesis, cfg.fce.alpha, cfg.plan)
    assert p.power_at_trials == pytest.approx(power(d, cfg.hypothesis.trials))
    assert [s.target for s in p.sample_sizes] == list(cfg.plan.targets)
    one = default_config("hypothesis=h1_working_policy")
    assert design_of(one.hypothesis, 0.05, one.plan).effect == one.plan.min_effect


def test_toothpbd_plan_takes_a_labs_hypothesis_on_hydras_search_path(capsys, tmp_path):
    """A hypothesis kept in a lab's own ``<dir>/hypothesis/`` is planned by name or by
    its file with ``-o hydra.searchpath=[file://<dir>]``; without it, its file is refused
    with that advice; and a key reproduce would refuse in it is named with the lab's file
    and line, not the project's."""
    from toothpbd.cli import main

    lab = tmp_path / "lab"
    (lab / "hypothesis").mkdir(parents=True)
    text = (REPO / "conf/hypothesis/h1_working_policy.yaml").read_text()
    text = re.sub(r"\nthesis:\n(  .*\n)*", "\n", text)     # the thesis's result is H1's
    own = lab / "hypothesis" / "h_lab.yaml"
    own.write_text(text.replace("name: h1_working_policy", "name: h_lab"))
    search = f"hydra.searchpath=[file://{lab}]"
    for arg in ("h_lab", str(own)):
        assert main(["plan", arg, "--json", "-o", search, "-o", "plan.simulations=100"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["design"]["test"] == "binomial"
    assert main(["plan", str(own)]) == 2
    assert f"or add -o hydra.searchpath=[file://{lab}]" in capsys.readouterr().err
    # a lab file of a shipped hypothesis's name is not the one Hydra composes
    shadowed = lab / "hypothesis" / "h1_working_policy.yaml"
    shadowed.write_text(text)
    assert main(["plan", str(shadowed), "-o", search]) == 2
    assert f"is shadowed by {REPO / 'conf/hypothesis/h1_working_policy.yaml'}" in \
        capsys.readouterr().err
    bad = lab / "hypothesis" / "h_lab_bad.yaml"
    bad.write_text(text.replace("name: h1_working_policy", "name: h_lab_bad")
                   .replace("trials: ", "trials: 0\n# was: "))
    line = 1 + bad.read_text().splitlines().index("trials: 0")
    assert main(["plan", "h_lab_bad", "-o", search]) == 2
    err = capsys.readouterr().err
    assert "config key hypothesis.trials=0" in err and f"({bad}, line {line})" in err, err


def test_toothpbd_plan_prints_the_table(capsys, tmp_path):
    from toothpbd.cli import main

    assert main(["plan", "h1_working_policy", "-o", "plan.simulations=200"]) == 0
    out = capsys.readouterr().out
    assert "binomial test" in out and "needed for power 0.8" in out
    assert "type-I error" in out
    assert "min_effect" not in out            # one arm: the verdict is the test's
    # two arms: the verdict's bound condition is in the power, not in the sequential design
    assert main(["plan", "h3_fz_crucial", "-o", "plan.simulations=200"]) == 0
    out = capsys.readouterr().out
    assert "supported also needs the effect's upper bound >= min_effect 0.25 (in the power" in out
    assert "it tests no effect, not min_effect 0.25" in out
    assert main(["plan", "h3_fz_crucial", "--min-effect", "2"]) == 2
    capsys.readouterr()
    # an effect against the prediction is no effect to plan for (as plan.min_effect)
    assert main(["plan", "h1_working_policy", "--min-effect=-0.25"]) == 2
    assert "--min-effect -0.25: must be in (0, 1)" in capsys.readouterr().err
    # the hypothesis's file names it too, as --help says ("a conf/hypothesis/<name>.yaml")
    for arg in ("h1_working_policy.yaml", "conf/hypothesis/h1_working_policy.yaml"):
        assert main(["plan", arg, "--json", "-o", "plan.simulations=100"]) == 0
        assert json.loads(capsys.readouterr().out)["design"]["test"] == "binomial"
    # a file Hydra cannot select, and a misspelt name, are named with what to do
    own = tmp_path / "my_h1.yaml"
    shutil.copy(REPO / "conf/hypothesis/h1_working_policy.yaml", own)
    assert main(["plan", str(own)]) == 2
    err = capsys.readouterr().err
    assert f"hypothesis='{own}': is a file outside" in err and "name it as my_h1" in err
    assert main(["plan", "h3_fz_crucal"]) == 2
    err = capsys.readouterr().err
    assert "hypothesis='h3_fz_crucal': is no hypothesis of" in err
    assert "did you mean h3_fz_crucial" in err and "Traceback" not in err
    # a hypothesis reproduce would refuse is refused, naming the key, before any planning
    for override, key in [("hypothesis.trials=0", "hypothesis.trials=0"),
                          ("hypothesis.alpha=0.9", "hypothesis.alpha=0.9"),
                          ("hypothesis.arms.0.name=.x", "hypothesis.arms[0].name='.x'")]:
        assert main(["plan", "h3_fz_crucial", "-o", override]) == 2
        assert f"config key {key}" in capsys.readouterr().err
    # an effect that moves a planned rate out of [0, 1] names the settings behind it
    assert main(["plan", "h3_fz_crucial", "-o", "hypothesis.min_effect=1.0"]) == 2
    err = capsys.readouterr().err
    assert "outside [0, 1]: the effect is hypothesis.min_effect" in err and "--min-effect" in err
    assert main(["plan", "h1_working_policy", "--min-effect", "0.6"]) == 2
    assert "the effect is --min-effect, the rate it moves hypothesis.p0" in \
        capsys.readouterr().err
    assert main(["plan", "h3_fz_crucial", "--rig", "-1"]) == 2
    assert "--rig -1: must be >= 0" in capsys.readouterr().err
    # too few trials for the test to reach alpha is a question a plan answers
    assert main(["plan", "h3_fz_crucial", "-o", "hypothesis.trials=4"]) == 0
    capsys.readouterr()
    assert main(["plan", "h3_fz_crucial", "--json", "-o", "plan.simulations=100"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["design"]["test"] == "mcnemar" and plan["rig"] is None
    assert [s["first"] for s in plan["sample_sizes"]] == [37, 47]


def test_plan_refuses_an_arm_whose_policy_shape_was_not_learned(models_dir, tmp_path,
                                                                capsys):
    from toothpbd.cli import main

    typo = "++hypothesis.arms.1.policy.shape=pig_buccl"
    args = ["plan", "h3_fz_crucial", "-o", "plan.simulations=100", "-o", typo]
    assert main([*args, "-o", f"paths.models_dir={models_dir}"]) == 2
    err = capsys.readouterr().err
    assert "config key hypothesis.arms[1].policy.shape='pig_buccl'" in err
    assert "known: ['pig_buccal']" in err
    # the shape the other arm takes from fce.policy is there: only the typo is refused
    assert main([*args[:-1], "++hypothesis.arms.1.policy.shape=pig_buccal", "-o",
                 f"paths.models_dir={models_dir}"]) == 0
    capsys.readouterr()
    # before learn_gmr has written any model a plan is made: it needs no policy
    (tmp_path / "empty").mkdir()
    for models in (tmp_path / "not_learned", tmp_path / "empty"):
        assert main([*args, "-o", f"paths.models_dir={models}"]) == 0
        assert "needed for power 0.8" in capsys.readouterr().out
    # nor does a plan for a lab's own recordings, which reproduce analyses without a policy
    assert main([*args, "-o", f"paths.models_dir={models_dir}", "-o",
                 f"fce.recordings={tmp_path / 'lab'}"]) == 0
    capsys.readouterr()


def test_the_rigs_own_power_matches_the_planned_power_at_its_rates(tmp_path):
    """H1 with 6 trials, run 3 times on the rig with new seeds: the share supported is
    the exact power at the rates the runs show together, within its Monte-Carlo error
    (3 standard errors, and at least one run's worth)."""
    from toothpbd.pipeline.reproduce import fce_run

    cfg = default_config("hypothesis=h1_working_policy", "hypothesis.trials=6")
    d = design_of(cfg.hypothesis, cfg.fce.alpha, cfg.plan)
    r = rig_power(fce_run(cfg, cfg.execution.n_jobs), write_policy(tmp_path), 3, d)
    assert r.replicates == 3 and 0 <= r.supported <= 3
    assert 0 <= r.rates["p1"] <= 1
    se = math.sqrt(r.planned * (1 - r.planned) / 3)
    assert abs(r.share - r.planned) <= max(3 * se, 1 / 3) + 1e-9
    assert "on the rig (3 FCE runs of 6" in r.format()


@pytest.mark.parametrize(("override", "key"), [
    ("plan.targets=[0.8,1.2]", "plan.targets"),
    ("plan.min_effect=0", "plan.min_effect"),
    ("plan.opposite_rate=1.0", "plan.opposite_rate"),
    ("plan.sequential.max_factor=0.5", "plan.sequential.max_factor"),
    ("plan.simulations=-1", "plan.simulations"),
    ("robustness.scales=[1.0]", "robustness.scales"),
    ("++robustness.pairs={h3_fz_crucial:[[fz_damage_effect,fz_damage_effect]]}",
     "robustness.pairs.h3_fz_crucial[0]"),
    ("++robustness.set_from_thesis={fz_damage_efect:{value:0.9,source:x}}",
     "robustness.set_from_thesis.fz_damage_efect"),
])
def test_planning_and_robustness_settings_are_checked_naming_the_key(override, key):
    from toothpbd.config import check_config
    from toothpbd.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        check_config(default_config(override))
    assert info.value.key == key


def test_a_plan_for_no_effect_is_refused_naming_the_key():
    """A two-arm file may say min_effect 0 (then only an effect below 0 is excluded),
    but a plan needs an effect to plan for."""
    from toothpbd.errors import ConfigError

    cfg = default_config("hypothesis=h3_fz_crucial", "hypothesis.min_effect=0")
    with pytest.raises(ConfigError) as info:
        design_of(cfg.hypothesis, ALPHA, cfg.plan)
    assert info.value.key == "hypothesis.min_effect" and "needs an effect > 0" in str(info.value)
    assert design_of(cfg.hypothesis, ALPHA, cfg.plan, 0.3).effect == 0.3
