"""Exact tests and intervals against statsmodels, verdict rules, and calibration under the null."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy import stats
from statsmodels.stats.contingency_tables import mcnemar
from statsmodels.stats.proportion import confint_proportions_2indep, proportion_confint

from toothpbd.experiments.stats import (
    INCONCLUSIVE,
    NOT_SUPPORTED,
    SUPPORTED,
    TESTS,
    censored_median,
    min_p_value,
    one_arm,
    paired,
    unpaired,
    wilson,
    wilson_limits,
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
    assert min_p_value("fisher", 3, prediction="below") == pytest.approx(1 / 20)


def _one_sided(prediction: str) -> str:
    return "greater" if prediction == "above" else "less"


def _reference_min_p(test: str, n: int, p0: float, prediction: str) -> float:
    """The reference library's one-sided p-value of the most extreme outcome of ``n`` trials
    (per arm) in the predicted direction: every trial (pair, treatment trial) meets the
    criterion and no control trial does for ``above``, the reverse for ``below``."""
    up = prediction == "above"
    if test == "binomial":
        return stats.binomtest(n if up else 0, n, p0, alternative=_one_sided(prediction)).pvalue
    if test == "mcnemar":
        # statsmodels' layout: [[c & t, c & ~t], [~c & t, ~c & ~t]]; its exact two-sided
        # p-value is twice the one-sided one (unclipped for n >= 2)
        table = [[0, 0], [n, 0]] if up else [[0, n], [0, 0]]
        return mcnemar(table, exact=True).pvalue / 2
    k_t, k_c = (n, 0) if up else (0, n)
    if test == "fisher":  # rows are the arms; the one-sided test is symmetric in that
        return stats.fisher_exact([[k_t, n - k_t], [k_c, n - k_c]],
                                  alternative=_one_sided(prediction)).pvalue
    # scipy's Boschloo test takes each column as one binomial sample (arm)
    return stats.boschloo_exact([[k_t, k_c], [n - k_t, n - k_c]],
                                alternative=_one_sided(prediction)).pvalue


def _extreme_result(test: str, n: int, p0: float, prediction: str):
    """The project's test on the same most extreme outcome."""
    up = prediction == "above"
    if test == "binomial":
        return one_arm(n if up else 0, n, p0, prediction, 0.05)
    if test == "mcnemar":
        met, not_met = np.ones(n, bool), np.zeros(n, bool)
        control, treatment = (not_met, met) if up else (met, not_met)
        return paired(control, treatment, prediction, 0.05, 0.25)
    k_t, k_c = (n, 0) if up else (0, n)
    return unpaired(k_c, n, k_t, n, prediction, 0.05, 0.25, test)


@pytest.mark.parametrize("prediction", ["above", "below"])
@pytest.mark.parametrize("test", TESTS)
def test_min_p_value_is_the_reference_p_value_of_the_most_extreme_outcome(test, prediction):
    """For every test and both predictions, min_p_value is the p-value scipy/statsmodels
    give on the most extreme outcome in the predicted direction, equals what the project's
    own test returns on that outcome, and falls strictly with the number of trials."""
    ns = range(2, 13)
    for p0 in ((0.3, 0.5, 0.8) if test == "binomial" else (0.5,)):
        best = [min_p_value(test, n, p0, prediction) for n in ns]
        for n, p in zip(ns, best, strict=True):
            assert p == pytest.approx(_reference_min_p(test, n, p0, prediction), rel=1e-9)
            assert p == pytest.approx(_extreme_result(test, n, p0, prediction).p_value,
                                      rel=1e-9)
        assert np.all(np.diff(best) < 0)
    # a large enough design can support the hypothesis in either direction
    assert min_p_value(test, 12, 0.5, prediction) < 0.05


@pytest.mark.parametrize("prediction", ["above", "below"])
@pytest.mark.parametrize(("k", "n", "p0"), [(0, 10, 0.5), (3, 10, 0.5), (9, 12, 0.6),
                                            (15, 20, 0.5), (2, 25, 0.2), (30, 30, 0.9)])
def test_one_arm_matches_scipy_and_statsmodels(k, n, p0, prediction):
    alpha = 0.05
    r = one_arm(k, n, p0, prediction, alpha)
    opposite = "less" if prediction == "above" else "greater"
    assert r.p_value == pytest.approx(
        stats.binomtest(k, n, p0, alternative=_one_sided(prediction)).pvalue, rel=1e-12)
    assert r.p_value_opposite == pytest.approx(
        stats.binomtest(k, n, p0, alternative=opposite).pvalue, rel=1e-12)
    # the one-sided (1 - alpha) Clopper-Pearson bound is one end of the 1 - 2 alpha interval
    lo, hi = proportion_confint(k, n, alpha=2 * alpha, method="beta")
    sign = 1.0 if prediction == "above" else -1.0
    assert r.effect == pytest.approx(sign * (k / n - p0), abs=1e-12)
    assert r.effect_bound == pytest.approx(hi - p0 if prediction == "above" else p0 - lo,
                                           abs=1e-9)


@pytest.mark.parametrize("prediction", ["above", "below"])
@pytest.mark.parametrize("seed", range(6))
def test_paired_matches_scipy_and_statsmodels_in_both_directions(seed, prediction):
    rng = np.random.default_rng(10 + seed)
    n = 24
    c = rng.random(n) < rng.uniform(0.2, 0.8)
    t = rng.random(n) < rng.uniform(0.2, 0.8)
    alpha = 0.05
    r = paired(c, t, prediction, alpha, 0.25)
    up, down = int(np.sum(t & ~c)), int(np.sum(c & ~t))
    b, d = (up, down) if prediction == "above" else (down, up)
    assert r.discordant == (b, d)
    if b + d:
        assert r.p_value == pytest.approx(
            stats.binomtest(b, b + d, 0.5, alternative="greater").pvalue, rel=1e-12)
        assert r.p_value_opposite == pytest.approx(
            stats.binomtest(b, b + d, 0.5, alternative="less").pvalue, rel=1e-12)
    table = [[np.sum(c & t), np.sum(c & ~t)], [np.sum(~c & t), np.sum(~c & ~t)]]
    two_sided = mcnemar(table, exact=True).pvalue
    assert min(1.0, 2 * min(r.p_value, r.p_value_opposite)) == pytest.approx(two_sided,
                                                                             abs=1e-12)
    _, hi = proportion_confint(b, n, alpha=2 * alpha, method="beta")
    assert r.effect_bound == pytest.approx(hi, abs=1e-9)
    assert r.effect == pytest.approx((b - d) / n, abs=1e-12)


@pytest.mark.parametrize("prediction", ["above", "below"])
@pytest.mark.parametrize("test", ["fisher", "boschloo"])
@pytest.mark.parametrize(("k_c", "n_c", "k_t", "n_t"), [
    (1, 6, 7, 9), (5, 6, 1, 9), (6, 10, 2, 7), (3, 12, 9, 12), (4, 8, 4, 8),
])
def test_unpaired_matches_scipy_and_statsmodels_in_both_directions(k_c, n_c, k_t, n_t, test,
                                                                   prediction):
    alpha = 0.05
    r = unpaired(k_c, n_c, k_t, n_t, prediction, alpha, 0.25, test)
    opposite = "less" if prediction == "above" else "greater"
    for alt, p in ((_one_sided(prediction), r.p_value), (opposite, r.p_value_opposite)):
        if test == "fisher":
            ref = stats.fisher_exact([[k_t, n_t - k_t], [k_c, n_c - k_c]], alternative=alt)
        else:  # columns are the two binomial samples (scipy's convention)
            ref = stats.boschloo_exact([[k_t, k_c], [n_t - k_t, n_c - k_c]], alternative=alt)
        assert p == pytest.approx(ref.pvalue, rel=1e-6)
    lo, hi = confint_proportions_2indep(k_t, n_t, k_c, n_c, method="newcomb", compare="diff",
                                        alpha=2 * alpha)
    assert r.effect_bound == pytest.approx(hi if prediction == "above" else -lo, abs=1e-9)


def _boschloo_by_definition(k_t: int, n_t: int, k_c: int, n_c: int, alternative: str) -> float:
    """Boschloo's p-value from its definition: the largest probability, over the common
    rate π of two independent binomial arms, of a Fisher p-value at most the observed one
    (π on a grid of 1/400, which gives it to better than 1e-4 here)."""
    fisher = np.array([[stats.fisher_exact([[a, n_t - a], [b, n_c - b]],
                                           alternative=alternative).pvalue
                        for b in range(n_c + 1)] for a in range(n_t + 1)])
    extreme = fisher <= fisher[k_t, k_c] * (1 + 1e-7)
    return max(float(np.outer(stats.binom.pmf(np.arange(n_t + 1), n_t, pi),
                              stats.binom.pmf(np.arange(n_c + 1), n_c, pi))[extreme].sum())
               for pi in np.linspace(0.0, 1.0, 401))


@pytest.mark.parametrize(("k_c", "n_c", "k_t", "n_t", "prediction"), [
    (1, 6, 7, 9, "above"), (6, 9, 2, 9, "below"),
])
def test_boschloo_conditions_on_the_arm_sizes(k_c, n_c, k_t, n_t, prediction):
    """The arms are the two binomial samples: their sizes are fixed, not the number met."""
    r = unpaired(k_c, n_c, k_t, n_t, prediction, 0.05, 0.25, "boschloo")
    truth = _boschloo_by_definition(k_t, n_t, k_c, n_c, _one_sided(prediction))
    assert r.p_value == pytest.approx(truth, abs=1e-4)


def test_boschloo_logs_nothing_on_the_root_logger(caplog):
    """scipy's shgo, which Boschloo's test runs, logs its bounds at INFO on the root logger;
    a stage under Hydra prints the root logger's INFO, so the verdict keeps shgo from
    logging them and leaves the root logger's other records, its filters and shgo's
    module as they were."""
    from toothpbd.experiments.stats import _boschloo_p

    _boschloo_p.cache_clear()         # scipy runs, not the p kept from another test
    with caplog.at_level(logging.INFO):
        r = unpaired(1, 6, 7, 9, "above", 0.05, 0.25, "boschloo")
        logging.getLogger().info("after the test")
    assert 0.0 < r.p_value < 1.0
    assert [rec.getMessage() for rec in caplog.records] == ["after the test"]
    assert logging.getLogger().filters == []
    from scipy.optimize import _shgo
    assert _shgo.logging is logging


def test_boschloo_leaves_a_root_logger_without_handlers_unconfigured():
    """Outside Hydra the root logger has no handlers, and ``logging.info`` (which shgo
    calls) would give it one for the rest of the process (``basicConfig``): every later
    warning would then be printed as ``WARNING:name:message``, and a lab's own
    ``basicConfig`` would do nothing. The verdict's test leaves the root logger without
    handlers, shgo's module its ``logging``; a warning logged meanwhile by another module
    reaches stderr once, as it would have."""
    import subprocess
    import sys

    code = ("import logging\n"
            "from scipy.optimize import _shgo\n"
            "from toothpbd.experiments.stats import _shgo_quiet, unpaired\n"
            "r = unpaired(1, 6, 7, 9, 'above', 0.05, 0.25, 'boschloo')\n"
            "print(len(logging.getLogger().handlers), 0 < r.p_value < 1,\n"
            "      _shgo.logging is logging)\n"
            "with _shgo_quiet():\n"
            "    logging.getLogger('lab').warning('printed inside')\n"
            "logging.getLogger('lab').warning('printed after')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.split() == ["0", "True", "True"]
    lines = out.stderr.splitlines()
    assert lines.count("printed inside") == 1 and lines.count("printed after") == 1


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


# ------------------------------------------------- the continuous effect


@pytest.mark.parametrize("n", [1, 5, 12, 20])
def test_the_signed_rank_null_is_scipys_exact_distribution(n):
    """P(T⁺ ≥ t) from :func:`signed_rank_null` is scipy's exact one-sided p-value."""
    from toothpbd.experiments.stats import signed_rank_null

    rng = np.random.default_rng(n)
    null = signed_rank_null(n)
    assert null.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(null, null[::-1], atol=1e-15)     # symmetric
    for _ in range(5):
        d = rng.normal(0.3, 1.0, n)
        ranks = stats.rankdata(np.abs(d))
        t_plus = round(ranks[d > 0].sum())
        ref = stats.wilcoxon(d, alternative="greater", method="exact").pvalue
        assert null[t_plus:].sum() == pytest.approx(ref, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize(("m", "n"), [(1, 4), (5, 7), (9, 9), (12, 20)])
def test_the_rank_sum_null_is_scipys_exact_distribution(m, n):
    from toothpbd.experiments.stats import rank_sum_null

    rng = np.random.default_rng(m * 100 + n)
    null = rank_sum_null(m, n)
    assert len(null) == m * n + 1 and null.sum() == pytest.approx(1.0, abs=1e-12)
    for _ in range(5):
        x, y = rng.normal(0.0, 1.0, m), rng.normal(0.4, 1.0, n)
        r = stats.mannwhitneyu(y, x, alternative="greater", method="exact")
        assert null[int(r.statistic):].sum() == pytest.approx(r.pvalue, rel=1e-9, abs=1e-15)


def _walsh_median(d):
    return np.median([(d[i] + d[j]) / 2 for i in range(len(d)) for j in range(i, len(d))])


@pytest.mark.parametrize("design", ["one", "paired", "unpaired"])
def test_the_shift_estimate_and_its_bounds_invert_the_rank_test(design):
    """Hodges–Lehmann estimate by brute force; each one-sided bound is where scipy's test
    of the shifted data crosses α: just inside the bound it keeps the shift, just
    outside it rejects it."""
    from toothpbd.experiments.stats import shift

    rng = np.random.default_rng({"one": 1, "paired": 2, "unpaired": 3}[design])
    alpha, eps = 0.05, 1e-9
    c, t = rng.normal(0.0, 1.0, 14), rng.normal(0.7, 1.0, 14)
    if design == "one":
        r = shift("m", "greater", alpha, values=t, reference=0.2)
        d = t - 0.2
        assert r.estimate == pytest.approx(_walsh_median(d), abs=1e-12)

        def p(delta, alt):
            return stats.wilcoxon(d - delta, alternative=alt).pvalue
    elif design == "paired":
        r = shift("m", "greater", alpha, control=c, treatment=t, paired_arms=True)
        d = t - c
        assert r.estimate == pytest.approx(_walsh_median(d), abs=1e-12)

        def p(delta, alt):
            return stats.wilcoxon(d - delta, alternative=alt).pvalue
    else:
        r = shift("m", "greater", alpha, control=c, treatment=t)
        assert r.estimate == pytest.approx(np.median(t[None, :] - c[:, None]), abs=1e-12)

        def p(delta, alt):
            return stats.mannwhitneyu(t - delta, c, alternative=alt, method="exact").pvalue
    assert r.low < r.estimate < r.high and r.level == pytest.approx(0.9)
    assert p(r.low - eps, "greater") < alpha <= p(r.low + eps, "greater")
    assert p(r.high + eps, "less") < alpha <= p(r.high - eps, "less")
    assert r.p_value == pytest.approx(p(0.0, "greater"))
    assert (r.verdict == SUPPORTED) == (r.p_value < alpha)


def test_the_shift_bound_covers_the_true_shift():
    """Coverage: with a true shift of 0.5, the one-sided (1 − α) lower bound lies above
    it at most α of the time (paired and unpaired)."""
    from toothpbd.experiments.stats import shift

    rng = np.random.default_rng(7)
    alpha, reps, n = 0.05, 400, 15
    miss = {"paired": 0, "unpaired": 0}
    for _ in range(reps):
        c = rng.normal(0.0, 1.0, n)
        t = c + 0.5 + rng.normal(0.0, 0.5, n)
        miss["paired"] += shift("m", "greater", alpha, control=c, treatment=t,
                                paired_arms=True).low > 0.5
        miss["unpaired"] += shift("m", "greater", alpha, control=c,
                                  treatment=rng.normal(0.5, 1.0, n)).low > 0.5
    slack = 3.1 * np.sqrt(alpha * (1 - alpha) / reps)
    assert miss["paired"] / reps <= alpha + slack
    assert miss["unpaired"] / reps <= alpha + slack


# Kaplan–Meier medians worked out by hand: S(t) = Π over event times ≤ t of (1 − d/n),
# n the units still at risk (a unit censored at t is at risk at t)
KM_CASES = {
    # 5 at risk: S(2) = 4/5, S(3) = 4/5 · 3/4 = 0.6, S(4) = 0.6 · 2/3 = 0.4
    "censored after the events": ([2, 3, 4, 5, 6], [1, 1, 1, 0, 0], 4.0),
    # the unit censored at 2 leaves the risk set: S(3) = 2/3, S(4) = 2/3 · 1/2 = 1/3
    "censored before an event": ([3, 2, 4, 5], [1, 0, 1, 1], 4.0),
    # two events among 4 at risk at 3 (one more censored there): S(3) = 1/2 exactly
    "at one half exactly": ([3, 3, 3, 4], [1, 1, 0, 1], 3.0),
    # S(4) = 8/10 · 6/8 · 5/6 = 1/2 in exact arithmetic, 0.5000000000000001 as
    # scipy's product (the next event time, 6, would be the median without a tolerance)
    "one half by a product": ([4, 1, 3, 6, 6, 1, 7, 5, 3, 7], [1, 1, 1, 1, 0, 1, 1, 0, 1, 1],
                              4.0),
    # S(2) = 3/4 and nothing after: fewer than half reach the event
    "not reached": ([2, 5, 5, 5], [1, 0, 0, 0], None),
    "no event": ([4, 5], [0, 0], None),
    # without censoring the Kaplan–Meier median is the lower median of the times
    "no censoring": ([5, 1, 4, 2], [1, 1, 1, 1], 2.0),
}


@pytest.mark.parametrize("name", list(KM_CASES))
def test_censored_median_is_the_kaplan_meier_median_worked_out_by_hand(name):
    times, reached, want = KM_CASES[name]
    assert censored_median(np.array(times, float), np.array(reached, bool)) == want


def test_an_arms_iterations_until_loose_count_the_teeth_that_never_got_loose():
    """Per arm: the teeth whose ``loosened`` was measured that loosened
    (``iterations_until_loose`` measured), those that did not (censored at their
    primitives), and the Kaplan–Meier median, which the median of the reached alone
    overstates as an arm's."""
    import pandas as pd

    from toothpbd.experiments.experiment import _loose_by

    nan = float("nan")
    trials = pd.DataFrame({
        "iterations_until_loose": [3.0, nan, 5.0, nan, nan, nan],
        "primitives": [16.0, 16.0, 16.0, 12.0, 16.0, 16.0],
        "loosened": pd.array([True, False, True, False, None, False],  # the fifth: not
                             dtype="boolean"),                           # measured
    })
    got = _loose_by(trials)
    assert got == {"iterations_until_loose_reached": 2,
                   "iterations_until_loose_not_reached": 3,
                   "iterations_until_loose_km_median": None}   # S(5) = 4/5 · 3/4 = 0.6
    two_more = pd.concat([trials, pd.DataFrame({
        "iterations_until_loose": [4.0, 6.0], "primitives": [16.0, 16.0],
        "loosened": pd.array([True, True], dtype="boolean")})])
    # 7 measured: S(3) = 6/7, S(4) = 5/7, S(5) = 4/7, S(6) = 3/7
    assert _loose_by(two_more)["iterations_until_loose_km_median"] == 6.0
    # censored at its own primitives: a tooth whose trial ended after 4 (a root fracture:
    # not loosened) leaves the risk set before the event at 5
    ended = pd.DataFrame({"iterations_until_loose": [3.0, nan, 5.0, nan],
                          "primitives": [16.0, 4.0, 16.0, 16.0],
                          "loosened": pd.array([True, False, True, False], dtype="boolean")})
    # S(3) = 3/4, S(5) = 3/4 · 1/2 = 3/8 (at risk at 5: two, the one censored at 4 gone)
    assert _loose_by(ended) == {"iterations_until_loose_reached": 2,
                                "iterations_until_loose_not_reached": 2,
                                "iterations_until_loose_km_median": 5.0}
    # one that came out whole after 4 primitives is loosened there (trial_measures)
    ended.loc[1, ["iterations_until_loose", "loosened"]] = [4.0, True]
    # S(3) = 3/4, S(4) = 3/4 · 2/3 = 1/2
    assert _loose_by(ended) == {"iterations_until_loose_reached": 3,
                                "iterations_until_loose_not_reached": 1,
                                "iterations_until_loose_km_median": 4.0}


def test_an_effect_the_test_finds_but_smaller_than_min_effect_is_not_supported():
    """200 trials an arm, 10 % against 2 %: the exact tests reject "no effect" (p far
    below α), yet the effect's bound (about 0.12) excludes the 0.25 that matters, so the
    verdict is not supported; with a min_effect the bound reaches, supported."""
    r = unpaired(4, 200, 20, 200, "above", 0.05, 0.25, "fisher")
    assert r.p_value < 1e-3 and r.effect_bound < 0.25
    assert r.verdict == NOT_SUPPORTED
    assert unpaired(4, 200, 20, 200, "above", 0.05, 0.05, "fisher").verdict == SUPPORTED
    c = np.zeros(200, bool)
    t = np.r_[np.ones(20, bool), np.zeros(180, bool)]
    r = paired(c, t, "above", 0.05, 0.25)
    assert r.p_value < 1e-3 and r.effect_bound < 0.25
    assert r.verdict == NOT_SUPPORTED
    assert paired(c, t, "above", 0.05, 0.1).verdict == SUPPORTED


@pytest.mark.parametrize("n,level", [(1, 0.9), (7, 0.9), (40, 0.95), (113, 0.8)])
def test_wilson_limits_are_scipys_on_every_count(n, level):
    lo, hi = wilson_limits(np.arange(n + 1), n, level)
    for k in range(n + 1):
        ci = stats.binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
        assert (lo[k], hi[k]) == (ci.low, ci.high), k
