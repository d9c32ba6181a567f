"""Exact tests and intervals against statsmodels, verdict rules, and calibration under the null."""

from __future__ import annotations

import numpy as np
import pytest
from statsmodels.stats.contingency_tables import mcnemar
from statsmodels.stats.proportion import confint_proportions_2indep, proportion_confint

from toothpbd.experiments.stats import (
    INCONCLUSIVE,
    NOT_SUPPORTED,
    SUPPORTED,
    min_p_value,
    one_arm,
    paired,
    unpaired,
    wilson,
)


@pytest.mark.parametrize("k,n", [(0, 5), (3, 5), (7, 20), (20, 20), (13, 40)])
def test_wilson_interval_matches_statsmodels(k, n):
    r = wilson(k, n, 0.95)
    lo, hi = proportion_confint(k, n, alpha=0.05, method="wilson")
    assert r.low == pytest.approx(lo, abs=1e-12)
    assert r.high == pytest.approx(hi, abs=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_exact_mcnemar_matches_statsmodels(seed):
    rng = np.random.default_rng(seed)
    c = rng.random(20) < 0.6
    t = rng.random(20) < 0.3
    r = paired(c, t, "below", 0.05, 0.25)
    table = [[np.sum(c & t), np.sum(c & ~t)], [np.sum(~c & t), np.sum(~c & ~t)]]
    two_sided = mcnemar(table, exact=True).pvalue
    assert min(1.0, 2 * min(r.p_value, r.p_value_opposite)) == pytest.approx(two_sided,
                                                                             abs=1e-12)


@pytest.mark.parametrize("k_c,k_t", [(2, 9), (5, 5), (10, 1), (0, 0)])
def test_newcombe_bound_matches_statsmodels(k_c, k_t):
    n = 12
    r = unpaired(k_c, n, k_t, n, "above", 0.05, 0.25, "fisher")
    _, hi = confint_proportions_2indep(k_t, n, k_c, n, method="newcomb", compare="diff",
                                       alpha=0.10)
    assert r.effect_bound == pytest.approx(hi, abs=1e-9)


def test_verdicts_have_three_values():
    assert one_arm(20, 20, 0.5, "above", 0.05).verdict == SUPPORTED
    assert one_arm(0, 20, 0.5, "above", 0.05).verdict == NOT_SUPPORTED
    assert one_arm(3, 5, 0.5, "above", 0.05).verdict == INCONCLUSIVE
    same = np.array([True] * 10 + [False] * 10)
    assert paired(same, same, "above", 0.05, 0.25).verdict == NOT_SUPPORTED
    assert paired(np.zeros(20, bool), same, "above", 0.05, 0.25).verdict == SUPPORTED
    few_c, few_t = np.array([0, 0, 0, 1], bool), np.array([1, 1, 0, 0], bool)
    assert paired(few_c, few_t, "above", 0.05, 0.25).verdict == INCONCLUSIVE


def test_min_p_value_is_the_most_extreme_outcome():
    assert min_p_value("binomial", 4) == pytest.approx(0.0625)
    assert min_p_value("binomial", 5) == pytest.approx(0.03125)
    assert min_p_value("mcnemar", 5) == pytest.approx(0.03125)
    assert min_p_value("fisher", 3) == pytest.approx(1 / 20)


def test_false_support_rate_under_the_null_stays_within_alpha():
    """Calibration: data drawn with no effect are called supported at most α of the time."""
    rng = np.random.default_rng(0)
    alpha, reps, n = 0.05, 2000, 20
    k = rng.binomial(n, 0.5, size=reps)
    one = np.mean([one_arm(int(ki), n, 0.5, "above", alpha).verdict == SUPPORTED for ki in k])
    pairs = rng.random((reps, 2, n)) < 0.4
    two = np.mean([paired(p[0], p[1], "above", alpha, 0.25).verdict == SUPPORTED
                   for p in pairs])
    # a binomial 99.9 % upper bound on the Monte-Carlo rate at the nominal α
    slack = 3.1 * np.sqrt(alpha * (1 - alpha) / reps)
    assert one <= alpha + slack
    assert two <= alpha + slack


def test_not_supported_is_rarely_said_of_an_effect_that_is_there():
    """Coverage of the bound: with a true paired difference of exactly min_effect,
    'not supported' (bound below min_effect) is said at most α of the time."""
    rng = np.random.default_rng(2)
    alpha, reps, n = 0.05, 2000, 20
    # per pair: predicted way with 0.30, the other way with 0.05 -> difference 0.25
    u = rng.random((reps, n))
    treat = u < 0.30
    ctrl = (u >= 0.30) & (u < 0.35)
    said = np.mean([paired(c, t, "above", alpha, 0.25).verdict == NOT_SUPPORTED
                    for c, t in zip(ctrl, treat, strict=True)])
    slack = 3.1 * np.sqrt(alpha * (1 - alpha) / reps)
    assert said <= alpha + slack
