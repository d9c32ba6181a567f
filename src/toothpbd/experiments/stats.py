"""Exact statistics for the verdicts of the Factor-Controlled Experiments (Sec 3-1-2).

Every trial of an FCE ends in a yes/no outcome (the criterion of its
hypothesis), so each hypothesis is a comparison of rates:

- one arm: the rate against a reference rate ``p0`` (exact binomial test);
- two paired arms (the same tooth under both, Sec 8-2-3, or two correlated teeth,
  ``fce.pair_difference``): exact McNemar, i.e.
  the binomial test on the discordant pairs;
- two independent arms: Fisher's exact test or Boschloo's test.

A verdict has three values. *Supported*: the one-sided exact test in the
predicted direction rejects "no effect" at α, and (two arms) the effect's bound
does not exclude ``min_effect``. *Not supported*: the one-sided (1 − α)
confidence bound on the effect excludes the effect the hypothesis needs (one
arm: the rate's bound is on the wrong side of ``p0``; two arms: the bound on the
rate difference is below ``min_effect``, which also holds for an effect the test
finds but that is smaller than what matters). *Inconclusive*: neither — too few
trials to say.

Rates are reported with Wilson score intervals; scipy does the tests.

Beside the exact test on the yes/no outcome, the number the criterion
thresholds gets its own effect with a confidence interval (:func:`shift`):
one arm, the Hodges–Lehmann pseudo-median of (measure − threshold) with the
Wilcoxon signed-rank test; two paired arms, the Hodges–Lehmann estimate of the
paired difference with the signed-rank test; two independent arms, the
Hodges–Lehmann shift (median of all differences) with the Mann–Whitney test.
The intervals invert the same tests: their bounds are order statistics of the
Walsh averages or of the pairwise differences at the exact null quantiles
(:func:`signed_rank_null`, :func:`rank_sum_null`).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import math
import threading
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy import special, stats

SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE = "supported", "not supported", "inconclusive"
TESTS = ("binomial", "mcnemar", "fisher", "boschloo")
EXACT_MAX_PAIRS = 2500   # Mann–Whitney: exact p-values up to this many pairs m n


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
    return _boschloo_p(tuple(map(tuple, table.tolist())), alternative)


@functools.lru_cache(maxsize=4096)
def _boschloo_p(table: tuple[tuple[int, int], tuple[int, int]], alternative: str) -> float:
    """Boschloo's one-sided p-value, kept per table: scipy maximises it over the nuisance
    rate (``shgo``) in some 10 ms, and the same tables come back in every world of a
    sweep or a robustness map (the thesis's counts in every job, the all-met outcomes)."""
    with _shgo_quiet():
        return float(stats.boschloo_exact(np.array(table), alternative=alternative).pvalue)


class _ShgoLogging:
    """What scipy's ``shgo`` sees as its ``logging`` module while a Boschloo p is
    computed: the module itself, but ``info`` and ``debug`` log nothing, and a warning or
    error goes through shgo's own logger (``scipy.optimize._shgo``), which, unlike the
    module-level functions, does not configure a root logger without handlers."""

    _LEVELS = ("warning", "error", "critical", "exception", "log")

    def __getattr__(self, name: str) -> Any:
        if name in self._LEVELS:
            return getattr(logging.getLogger("scipy.optimize._shgo"), name)
        return getattr(logging, name)

    @staticmethod
    def info(*args: Any, **kwargs: Any) -> None:
        return None

    debug = info


#: the threads inside :func:`_shgo_quiet`, under its lock, shgo's module and what its
#: ``logging`` was before
_QUIET_LOCK = threading.Lock()
_QUIET_DEPTH = [0]
_SHGO_LOGGING: list[Any] = [None]
try:
    from scipy.optimize import _shgo as _SHGO_MODULE
except ImportError:                     # scipy moved it: its records are logged
    _SHGO_MODULE = None


@contextlib.contextmanager
def _shgo_quiet():
    """Keep scipy's ``shgo`` (the optimiser of ``boschloo_exact``) from logging its search
    bounds at INFO on every call, through the module-level ``logging.info``: a Hydra run,
    whose root logger prints INFO, would print them in the middle of a stage's or
    sweep's output, and outside Hydra (``toothpbd plan``, a script) ``logging.info``
    would configure a root logger without handlers for the rest of the process
    (``logging.basicConfig``). While any thread is inside, shgo's module name
    ``logging`` is :class:`_ShgoLogging`, for every caller of shgo (their INFO records
    are not logged either); the root logger, its handlers and filters, and every other
    module's logging are left as they are; shgo's warnings are still logged."""
    if _SHGO_MODULE is None:
        yield
        return
    with _QUIET_LOCK:
        if _QUIET_DEPTH[0] == 0:
            _SHGO_LOGGING[0] = _SHGO_MODULE.logging
            _SHGO_MODULE.logging = _ShgoLogging()
        _QUIET_DEPTH[0] += 1
    try:
        yield
    finally:
        with _QUIET_LOCK:
            _QUIET_DEPTH[0] -= 1
            if _QUIET_DEPTH[0] == 0:
                _SHGO_MODULE.logging = _SHGO_LOGGING[0]


def wilson_limits(k, n: int, level: float) -> tuple[np.ndarray, np.ndarray]:
    """The Wilson score limits of ``k`` (an array) of ``n``, two-sided at ``level``,
    computed as ``scipy.stats.binomtest(k, n).proportion_ci(level, "wilson")``
    computes them, for every ``k`` at once."""
    k = np.asarray(k)
    p = k / n
    z = special.ndtri(0.5 + 0.5 * level)
    denom = 2 * (n + z ** 2)
    center = (2 * n * p + z ** 2) / denom
    delta = z / denom * np.sqrt(4 * n * p * (1 - p) + z ** 2)
    return np.where(k == 0, 0.0, center - delta), np.where(k == n, 1.0, center + delta)


def newcombe_bound(k_t, n_t: int, k_c, n_c: int, level: float, upper: bool) -> np.ndarray:
    """One bound of Newcombe's hybrid score interval for p_t − p_c (his method 10), for
    arrays of counts ``k_t``, ``k_c`` (broadcast)."""
    (lo_t, hi_t), (lo_c, hi_c) = wilson_limits(k_t, n_t, level), wilson_limits(k_c, n_c, level)
    p1, p2 = np.asarray(k_t) / n_t, np.asarray(k_c) / n_c
    d = p1 - p2
    if upper:
        return d + np.sqrt((hi_t - p1) ** 2 + (p2 - lo_c) ** 2)
    return d - np.sqrt((p1 - lo_t) ** 2 + (hi_c - p2) ** 2)


def unpaired_bound(k_t, n_t: int, k_c, n_c: int, prediction: str, alpha: float
                   ) -> np.ndarray:
    """The one-sided (1 − α) bound on the rate difference in the predicted direction
    that :func:`unpaired` reports (``effect_bound``), for arrays of counts."""
    if prediction == "above":
        return newcombe_bound(k_t, n_t, k_c, n_c, 1 - 2 * alpha, upper=True)
    return -newcombe_bound(k_t, n_t, k_c, n_c, 1 - 2 * alpha, upper=False)


def paired_bound(b: int, n: int, alpha: float) -> float:
    """The one-sided (1 − α) bound on a paired rate difference that :func:`paired`
    reports (``effect_bound``): the Clopper–Pearson bound of the share ``b`` of ``n``
    pairs that go the predicted way."""
    return float(stats.binomtest(b, n).proportion_ci(confidence_level=1 - 2 * alpha,
                                                     method="exact").high)


def two_arm_verdict(p: float, p_opp: float, bound: float, alpha: float,
                    min_effect: float) -> str:
    """The verdict of a two-arm test: not supported where the effect's one-sided bound
    is below ``min_effect`` (an effect smaller than what matters, though the test may
    find one) or the opposite test rejects; else supported where the test rejects."""
    if bound < min_effect or p_opp < alpha:
        return NOT_SUPPORTED
    return SUPPORTED if p < alpha else INCONCLUSIVE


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
    bound = paired_bound(b, n, alpha)
    effect = (b - d) / n
    odds = b / d if d else (float("inf") if b else None)
    verdict = two_arm_verdict(p, p_opp, bound, alpha, min_effect)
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
    bound = float(unpaired_bound(k_t, n_t, k_c, n_c, prediction, alpha))
    den = (n_t - k_t) * k_c
    odds = (k_t * (n_c - k_c)) / den if den else None
    verdict = two_arm_verdict(p, p_opp, bound, alpha, min_effect)
    return TestResult(test, prediction, alpha, p, p_opp, effect, bound, odds,
                      [wilson(k_c, n_c, 1 - alpha), wilson(k_t, n_t, 1 - alpha)], None,
                      verdict)


def signed_rank_null(n: int) -> np.ndarray:
    """Exact null distribution of the Wilcoxon signed-rank statistic T⁺ of ``n``
    differences without ties: P(T⁺ = t), t = 0 … n(n+1)/2, the coefficients of
    ∏ (1 + q^i) / 2 over i = 1 … n."""
    p = np.zeros(n * (n + 1) // 2 + 1)
    p[0] = 1.0
    for i in range(1, n + 1):
        p[i:] = 0.5 * (p[i:] + p[:-i])
        p[:i] *= 0.5
    return p


def rank_sum_null(m: int, n: int) -> np.ndarray:
    """Exact null distribution of the Mann–Whitney statistic U of samples of sizes ``m``
    and ``n`` without ties: P(U = u), u = 0 … m n, the coefficients of the Gaussian
    binomial ∏ (1 − q^(n+i)) / (1 − q^i) over i = 1 … m, over C(m + n, m)."""
    c = np.zeros(m * n + 1)
    c[0] = 1.0
    for i in range(1, m + 1):
        c[n + i:] -= c[: m * n + 1 - (n + i)].copy()   # × (1 − q^(n+i))
        for u in range(i, m * n + 1):                   # ÷ (1 − q^i)
            c[u] += c[u - i]
    return c / c.sum()


def _critical(null: np.ndarray, alpha: float) -> int:
    """The smallest c with P(S ≥ c) ≤ ``alpha`` under the symmetric ``null`` of S."""
    upper = np.cumsum(null[::-1])[::-1]   # upper[c] = P(S ≥ c)
    return int(np.flatnonzero(upper <= alpha)[0]) if (upper <= alpha).any() else len(null)


def _hl_bounds(values: np.ndarray, c: int) -> tuple[float, float]:
    """Lower and upper confidence bounds from the sorted Walsh averages or differences:
    the (N − c + 1)-th and the c-th smallest (1-based), ±∞ when c exceeds N."""
    v = np.sort(values)
    n = len(v)
    if c > n or c < 1:
        return -math.inf, math.inf
    return float(v[n - c]), float(v[c - 1])


@dataclass(frozen=True)
class ShiftResult:
    """The effect on the number behind a yes/no criterion, with its interval.

    ``estimate`` is a Hodges–Lehmann estimate in the measure's unit: one arm,
    the pseudo-median of measure − ``reference`` (the criterion's threshold); two
    arms, treatment − control. ``low``, ``high``: the one-sided (1 − α) bounds
    (together a (1 − 2α) interval, ``level``). ``direction``: where the prediction
    puts the effect (``less`` or ``greater`` than 0). ``p_value`` is the one-sided
    p-value of the signed-rank or Mann–Whitney test in that direction,
    ``p_value_opposite`` the other one (scipy).
    """

    measure: str
    test: str
    direction: str
    reference: float | None
    n: list[int]
    estimate: float
    low: float
    high: float
    level: float
    p_value: float
    p_value_opposite: float
    medians: list[float]
    verdict: str

    def to_dict(self) -> dict:
        return asdict(self)


def _walsh(d: np.ndarray) -> np.ndarray:
    i, j = np.triu_indices(len(d))
    return (d[i] + d[j]) / 2.0


def shift(measure: str, direction: str, alpha: float, *, values: np.ndarray | None = None,
          reference: float | None = None, control: np.ndarray | None = None,
          treatment: np.ndarray | None = None, paired_arms: bool = False) -> ShiftResult:
    """Hodges–Lehmann effect, its bounds and the rank test of a continuous measure.

    One arm: ``values`` against ``reference`` (Wilcoxon signed-rank on
    ``values − reference``). Two arms: ``treatment − control``, paired (signed-rank
    on the differences, the same tooth under both; arrays in pair order) or not
    (Mann–Whitney). ``direction`` (``less``/``greater``) is the predicted sign of
    the effect. Zero differences are dropped (Wilcoxon's convention); the bounds
    use the exact null distribution of the statistic, which is exact without ties;
    the p-values are scipy's, exact without ties (Mann–Whitney: up to
    :data:`EXACT_MAX_PAIRS` pairs; Wilcoxon: scipy's own choice, exact up to 50
    differences).
    """
    if direction not in ("less", "greater"):
        raise ValueError(f"direction must be 'less' or 'greater', got {direction!r}")
    opposite = "greater" if direction == "less" else "less"
    if values is not None:
        x = np.asarray(values, dtype=float)
        d = x - float(reference)
        medians = [float(np.median(x))] if len(x) else [math.nan]
        test = "wilcoxon_one_sample"
    elif paired_arms:
        c = np.asarray(control, dtype=float)
        t = np.asarray(treatment, dtype=float)
        if c.shape != t.shape:
            raise ValueError(f"paired arms differ in length: {c.shape} vs {t.shape}")
        d = t - c
        medians = [float(np.median(c)), float(np.median(t))] if len(c) else [math.nan] * 2
        test = "wilcoxon_paired"
    else:
        c = np.asarray(control, dtype=float)
        t = np.asarray(treatment, dtype=float)
        medians = [float(np.median(c)) if len(c) else math.nan,
                   float(np.median(t)) if len(t) else math.nan]
        test = "mann_whitney"
    nan = math.nan
    if test == "mann_whitney":
        n = [len(c), len(t)]
        if min(n) == 0:
            return ShiftResult(measure, test, direction, reference, n, nan, -math.inf,
                               math.inf, 1 - 2 * alpha, 1.0, 1.0, medians, INCONCLUSIVE)
        diffs = (t[None, :] - c[:, None]).ravel()
        est = float(np.median(diffs))
        lo, hi = _hl_bounds(diffs, _critical(rank_sum_null(len(c), len(t)), alpha))
        # exact without ties (the distribution the bounds use), else the normal approximation
        method = ("exact" if len(np.unique(np.concatenate([c, t]))) == len(c) + len(t)
                  and len(c) * len(t) <= EXACT_MAX_PAIRS else "asymptotic")
        p = float(stats.mannwhitneyu(t, c, alternative=direction, method=method).pvalue)
        p_opp = float(stats.mannwhitneyu(t, c, alternative=opposite, method=method).pvalue)
    else:
        d = d[d != 0]
        n = [len(d)]
        if len(d) == 0:
            return ShiftResult(measure, test, direction, reference, n, 0.0 if values is None
                               or len(values) else nan, -math.inf, math.inf, 1 - 2 * alpha,
                               1.0, 1.0, medians, INCONCLUSIVE)
        w = _walsh(d)
        est = float(np.median(w))
        lo, hi = _hl_bounds(w, _critical(signed_rank_null(len(d)), alpha))
        p = float(stats.wilcoxon(d, alternative=direction).pvalue)
        p_opp = float(stats.wilcoxon(d, alternative=opposite).pvalue)
    verdict = SUPPORTED if p < alpha else NOT_SUPPORTED if p_opp < alpha else INCONCLUSIVE
    return ShiftResult(measure, test, direction, reference, n, est, lo, hi, 1 - 2 * alpha,
                       p, p_opp, medians, verdict)


def censored_median(times: np.ndarray, reached: np.ndarray) -> float | None:
    """The Kaplan–Meier median of times to an event some units never reach.

    ``times[i]`` is when unit ``i`` reached the event if ``reached[i]``, else the last
    time it was seen without it (right-censored); e.g. the primitive from which a tooth
    stays loose, or the number of primitives of a tooth that never got loose. The
    median is the first event time at which the product-limit survival estimate
    (``scipy.stats.ecdf`` of the censored data; a unit censored at an
    event time still counts as at risk then) is at or below 1/2, to rounding (the
    convention of lifelines; R's ``survfit`` takes the midpoint to the next event time
    where the estimate is 1/2 exactly); None when the estimate stays above 1/2 over the
    times seen (with early censoring it can fall below with fewer than half the units
    reaching the event). The median of the reached times alone would leave out the
    units that never reached it and read low.
    """
    times = np.asarray(times, dtype=float)
    reached = np.asarray(reached, dtype=bool)
    if not reached.any():
        return None
    sf = stats.ecdf(stats.CensoredData(uncensored=times[reached],
                                       right=times[~reached])).sf
    at_half = np.flatnonzero(sf.probabilities <= 0.5 + 1e-12)   # e.g. 3/4 · 2/3
    return float(sf.quantiles[at_half[0]]) if len(at_half) else None
