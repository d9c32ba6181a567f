"""Exact statistics for the verdicts of the Factor-Controlled Experiments (Sec 3-1-2).

Every trial of an FCE ends in a yes/no outcome (the criterion of its
hypothesis), so each hypothesis is a comparison of rates:

- one arm: the rate against a reference rate ``p0`` (exact binomial test);
- two paired arms (the same tooth under both, Sec 8-2-3): exact McNemar, i.e.
  the binomial test on the discordant pairs;
- two independent arms: Fisher's exact test or Boschloo's test.

A verdict has three values. *Supported*: the one-sided exact test in the
predicted direction rejects "no effect" at α. *Not supported*: the one-sided
(1 − α) confidence bound on the effect excludes the effect the hypothesis needs
(one arm: the rate's bound is on the wrong side of ``p0``; two arms: the bound
on the rate difference is below ``min_effect``). *Inconclusive*: neither —
too few trials to say.

Rates are reported with Wilson score intervals; scipy does the tests.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE = "supported", "not supported", "inconclusive"
TESTS = ("binomial", "mcnemar", "fisher", "boschloo")


@dataclass(frozen=True)
class Rate:
    """``k`` of ``n`` trials met the criterion; Wilson interval at ``level``."""

    k: int
    n: int
    rate: float
    low: float
    high: float
    level: float


def wilson(k: int, n: int, level: float = 0.95) -> Rate:
    """Rate with its Wilson score interval (``scipy.stats.binomtest(...).proportion_ci``)."""
    if n == 0:
        return Rate(0, 0, float("nan"), 0.0, 1.0, level)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
    return Rate(k, n, k / n, float(ci.low), float(ci.high), level)


@dataclass(frozen=True)
class TestResult:
    """The outcome of one hypothesis test."""

    test: str
    prediction: str
    alpha: float
    p_value: float
    p_value_opposite: float
    effect: float
    effect_bound: float
    odds_ratio: float | None
    rates: list[Rate]
    discordant: tuple[int, int] | None
    verdict: str

    def to_dict(self) -> dict:
        d = asdict(self)
        d["rates"] = [asdict(r) for r in self.rates]
        return d


def _one_sided(alternative: str, opposite: bool = False) -> str:
    up = alternative == "above"
    if opposite:
        up = not up
    return "greater" if up else "less"


def min_p_value(test: str, n: int, p0: float = 0.5, prediction: str = "above") -> float:
    """Smallest p-value ``test`` can reach with ``n`` trials (per arm): the most
    extreme outcome in the predicted direction. A design whose minimum is not
    below α can never support its hypothesis."""
    if n <= 0:
        return 1.0
    if test == "binomial":
        k = n if prediction == "above" else 0
        return float(stats.binomtest(k, n, p0, alternative=_one_sided(prediction)).pvalue)
    if test == "mcnemar":
        return 0.5 ** n
    table = _table(n, 0, n, n) if prediction == "above" else _table(0, n, n, n)
    return _unpaired_p(test, table, _one_sided(prediction))


def _table(k_t: int, k_c: int, n_t: int, n_c: int) -> np.ndarray:
    """2×2 table, columns treatment/control (the two binomial samples), rows met/not met.

    This is the layout of ``scipy.stats.boschloo_exact``, whose columns are the
    samples of fixed size and whose ``"greater"`` is p_treatment > p_control.
    Fisher's test conditions on both margins, so it is the same either way round.
    """
    return np.array([[k_t, k_c], [n_t - k_t, n_c - k_c]])


def _unpaired_p(test: str, table: np.ndarray, alternative: str) -> float:
    """One-sided p-value of ``test`` on a table laid out by :func:`_table`."""
    if test == "fisher":
        return float(stats.fisher_exact(table, alternative=alternative).pvalue)
    return float(stats.boschloo_exact(table, alternative=alternative).pvalue)


def _newcombe_bound(k_t: int, n_t: int, k_c: int, n_c: int, level: float, upper: bool
                    ) -> float:
    """One bound of Newcombe's hybrid score interval for p_t − p_c (his method 10)."""
    a, b = wilson(k_t, n_t, level), wilson(k_c, n_c, level)
    p1, p2 = a.rate, b.rate
    d = p1 - p2
    if upper:
        return d + float(np.sqrt((a.high - p1) ** 2 + (p2 - b.low) ** 2))
    return d - float(np.sqrt((p1 - a.low) ** 2 + (b.high - p2) ** 2))


def one_arm(k: int, n: int, p0: float, prediction: str, alpha: float) -> TestResult:
    """Exact binomial test of the rate ``k/n`` against ``p0``."""
    p = float(stats.binomtest(k, n, p0, alternative=_one_sided(prediction)).pvalue)
    p_opp = float(stats.binomtest(k, n, p0, alternative=_one_sided(prediction, True)).pvalue)
    sign = 1.0 if prediction == "above" else -1.0
    effect = sign * (k / n - p0)
    # The Clopper–Pearson bound that is dual to the opposite test.
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=1 - 2 * alpha, method="exact")
    bound = sign * ((ci.high if prediction == "above" else ci.low) - p0)
    verdict = SUPPORTED if p < alpha else NOT_SUPPORTED if p_opp < alpha else INCONCLUSIVE
    return TestResult("binomial", prediction, alpha, p, p_opp, effect, bound, None,
                      [wilson(k, n, 1 - alpha)], None, verdict)


def paired(control: np.ndarray, treatment: np.ndarray, prediction: str, alpha: float,
           min_effect: float) -> TestResult:
    """Exact McNemar test on paired yes/no outcomes (treatment vs control, same tooth).

    The effect is the rate difference ``p_treatment − p_control`` in the predicted
    direction, i.e. the share of pairs that go the predicted way minus the share
    that go the other way. It is at most the first share, so its one-sided
    (1 − α) bound is the Clopper–Pearson bound of that share: valid without
    conditioning on the number of discordant pairs, and conservative when some
    pairs go the other way.
    """
    c = np.asarray(control, dtype=bool)
    t = np.asarray(treatment, dtype=bool)
    if c.shape != t.shape:
        raise ValueError(f"paired arms differ in length: {c.shape} vs {t.shape}")
    n = len(c)
    up = prediction == "above"
    b = int(np.sum(t & ~c)) if up else int(np.sum(~t & c))   # pairs the predicted way
    d = int(np.sum(~t & c)) if up else int(np.sum(t & ~c))   # pairs the other way
    nd = b + d
    if nd:
        p = float(stats.binomtest(b, nd, 0.5, alternative="greater").pvalue)
        p_opp = float(stats.binomtest(b, nd, 0.5, alternative="less").pvalue)
    else:
        p, p_opp = 1.0, 1.0
    bound = float(stats.binomtest(b, n).proportion_ci(confidence_level=1 - 2 * alpha,
                                                      method="exact").high)
    effect = (b - d) / n
    odds = b / d if d else (float("inf") if b else None)
    verdict = (SUPPORTED if p < alpha else NOT_SUPPORTED
               if (p_opp < alpha or bound < min_effect) else INCONCLUSIVE)
    rates = [wilson(int(c.sum()), n, 1 - alpha), wilson(int(t.sum()), n, 1 - alpha)]
    return TestResult("mcnemar", prediction, alpha, p, p_opp, effect, bound, odds, rates,
                      (b, d), verdict)


def unpaired(k_c: int, n_c: int, k_t: int, n_t: int, prediction: str, alpha: float,
             min_effect: float, test: str = "boschloo") -> TestResult:
    """Fisher's exact or Boschloo's test of two independent arms (treatment vs control)."""
    if test not in ("fisher", "boschloo"):
        raise ValueError(f"unpaired test must be 'fisher' or 'boschloo', got {test!r}")
    table = _table(k_t, k_c, n_t, n_c)
    alt = _one_sided(prediction)
    p = _unpaired_p(test, table, alt)
    p_opp = _unpaired_p(test, table, _one_sided(prediction, True))
    sign = 1.0 if prediction == "above" else -1.0
    effect = sign * (k_t / n_t - k_c / n_c)
    if prediction == "above":
        bound = _newcombe_bound(k_t, n_t, k_c, n_c, 1 - 2 * alpha, upper=True)
    else:
        bound = -_newcombe_bound(k_t, n_t, k_c, n_c, 1 - 2 * alpha, upper=False)
    den = (n_t - k_t) * k_c
    odds = (k_t * (n_c - k_c)) / den if den else None
    verdict = (SUPPORTED if p < alpha else NOT_SUPPORTED
               if (p_opp < alpha or bound < min_effect) else INCONCLUSIVE)
    return TestResult(test, prediction, alpha, p, p_opp, effect, bound, odds,
                      [wilson(k_c, n_c, 1 - alpha), wilson(k_t, n_t, 1 - alpha)], None,
                      verdict)
