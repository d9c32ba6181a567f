"""Power, sample size and a sequential design for a hypothesis's exact test (Sec 3-1-2).

Each trial on a real jaw costs a tooth, so a lab needs to know, for the test a
verdict uses (:mod:`toothpbd.experiments.stats`), how likely the hypothesis's
``trials`` are to support it if the effect is as large as planned, how many
trials a target power needs, and when it may stop early.

**Exact power.** "Supported" means the one-sided exact p-value is below α, so
the rejection region is a set of outcomes, and the power is their probability
under the planned rates, summed over every outcome:

- binomial (one arm): K ~ Bin(n, p₁), region K ≥ k*(n) (``above``) or K ≤ k*(n);
- exact McNemar (paired): the discordant pairs (B, D) ~ Multinomial(n; p_b, p_d)
  with p_b the share of pairs that go the predicted way, p_d the other way;
  region B ≥ b*(B + D), the binomial test of B out of B + D against 1/2;
- Fisher and Boschloo (two independent arms of n): (K_c, K_t) ~ Bin(n, p_c) ×
  Bin(n, p_t), region from the test's p-value on every table. Boschloo's
  p-value is the supremum over the common rate π of P_π(Fisher p ≤ observed);
  it is computed for all tables at once on a grid of π and refined with a
  bounded search at the region's edge (:func:`boschloo_region`).

The sample size for a target is the smallest n whose power reaches it. Exact
power is not monotone in n (the discrete tests' saw-tooth), so the n from which
every larger n up to ``max_trials`` reaches it is reported too.

**Sequential design.** An always-valid test: a mixture likelihood-ratio
e-process (uniform prior on the alternative side of the null rate), checked
after every trial (one arm) or every pair (two arms; unpaired arms alternate
and are taken in pairs). Under the null it is a non-negative supermartingale,
so by Ville's inequality stopping the first time it reaches 1/α keeps the
type-I error at most α whenever the lab looks; pairs of independent arms are
used through their discordant pairs, which go either way with probability 1/2
when the rates are equal (at most 1/2 under the one-sided null). It may also
stop for futility once the e-value falls below ``futility``, and stops at
``max_trials``. Its error rates and trial counts are shown by simulation
(:func:`simulate_sequential`).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy import optimize, special, stats

from toothpbd.errors import ConfigError
from toothpbd.experiments.params import FceRun, HypothesisConfig, PlanConfig
from toothpbd.experiments.stats import paired_bound, unpaired_bound
from toothpbd.experiments.verdict import chosen_test

#: points of the grid of the common rate π on which Boschloo's supremum is found
NUISANCE_GRID = 201
#: Fisher p-values within this relative distance are ties (scipy's ``boschloo_exact``)
TIE_TOLERANCE = 1e-13


@dataclass(frozen=True)
class Design:
    """What a power computation needs: the test, its direction and α, and the planned
    effect with the rates it implies.

    ``effect`` is the rate difference in the predicted direction: one arm, the
    rate beyond ``p0``; paired, the share of pairs going the predicted way minus
    the share going the other way (``opposite_rate``); unpaired, the treatment
    rate beyond ``control_rate``. ``min_effect`` is the verdict's
    (:func:`verdict_min_effect`; two arms: supported needs the effect's bound at or
    above it as well as the test's rejection; 0 for one arm, and for the test alone),
    which need not be the effect planned for. It has no default, so that a design made
    by hand says whether its power is the verdict's or the test's.
    """

    test: str
    prediction: str
    alpha: float
    effect: float
    p0: float | None
    control_rate: float | None
    opposite_rate: float | None
    min_effect: float

    @property
    def paired(self) -> bool:
        return self.test == "mcnemar"

    def rates(self) -> dict[str, float]:
        """The rates under the planned alternative (and the null's boundary)."""
        sign = 1.0 if self.prediction == "above" else -1.0
        if self.test == "binomial":
            return {"p0": self.p0, "p1": self.p0 + sign * self.effect}
        if self.test == "mcnemar":
            return {"predicted": self.opposite_rate + self.effect,
                    "opposite": self.opposite_rate}
        return {"control": self.control_rate,
                "treatment": self.control_rate + sign * self.effect}

    def check(self) -> None:
        for name, value in self.rates().items():
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"the planned effect {self.effect:g} puts the {name} rate at "
                                 f"{value:g}, outside [0, 1]")
        r = self.rates()
        if self.test == "mcnemar" and r["predicted"] + r["opposite"] > 1:
            raise ValueError(f"discordant shares {r['predicted']:g} + {r['opposite']:g} > 1")


def design_of(h: HypothesisConfig, alpha: float, plan: PlanConfig,
              min_effect: float | None = None) -> Design:
    """The design of hypothesis ``h``: its test and direction, the effect to plan for
    (``min_effect`` if given, else the hypothesis's own, else ``plan.min_effect``
    for a one-arm design, which has none) and the planning rates of ``plan``."""
    test = chosen_test(h)
    own = h.min_effect is not None and len(h.arms) == 2
    effect = min_effect if min_effect is not None else (
        h.min_effect if own else plan.min_effect)
    if not effect > 0:
        key = ("--min-effect" if min_effect is not None else "hypothesis.min_effect" if own
               else "plan.min_effect")
        raise ConfigError(key, effect, "a plan needs an effect > 0 to plan for (at no effect "
                          "the power is at most alpha); give the smallest effect that "
                          "matters, e.g. --min-effect 0.25")
    d = Design(test, h.prediction, alpha, float(effect),
               h.p0 if test == "binomial" else None,
               plan.control_rate if test in ("fisher", "boschloo") else None,
               plan.opposite_rate if test == "mcnemar" else None,
               verdict_min_effect(h))
    d.check()
    return d


def verdict_min_effect(h: HypothesisConfig) -> float:
    """The ``min_effect`` the verdict of ``h`` holds the effect's bound to (0 for one arm)."""
    return float(h.min_effect) if len(h.arms) == 2 and h.min_effect is not None else 0.0


# ------------------------------------------------------------ rejection regions


def binomial_critical(n: int, p0: float, alpha: float, prediction: str) -> int:
    """``above``: the smallest k with P(K ≥ k | p0) < α (n + 1 if none);
    ``below``: the largest k with P(K ≤ k | p0) < α (−1 if none)."""
    k = np.arange(n + 1)
    if prediction == "above":
        ok = np.flatnonzero(stats.binom.sf(k - 1, n, p0) < alpha)
        return int(ok[0]) if len(ok) else n + 1
    ok = np.flatnonzero(stats.binom.cdf(k, n, p0) < alpha)
    return int(ok[-1]) if len(ok) else -1


def mcnemar_critical(n: int, alpha: float) -> np.ndarray:
    """b*(m) for m = 0 … n discordant pairs: the smallest b with P(B ≥ b | m, 1/2) < α
    (m + 1 if none)."""
    out = np.empty(n + 1, dtype=int)
    for m in range(n + 1):
        out[m] = binomial_critical(m, 0.5, alpha, "above")
    return out


def fisher_pvalues(n_t: int, n_c: int, prediction: str) -> np.ndarray:
    """One-sided Fisher p-value of every table, shape (n_t + 1, n_c + 1), indexed
    [k_t, k_c] (``scipy.stats.fisher_exact`` on :func:`~toothpbd.experiments.stats._table`)."""
    kt = np.arange(n_t + 1)[:, None]
    kc = np.arange(n_c + 1)[None, :]
    total, met = n_t + n_c, kt + kc
    if prediction == "above":
        return stats.hypergeom.sf(kt - 1, total, met, n_t)
    return stats.hypergeom.cdf(kt, total, met, n_t)


def boschloo_region(n_t: int, n_c: int, alpha: float, prediction: str) -> np.ndarray:
    """The tables Boschloo's one-sided test rejects at α, shape (n_t + 1, n_c + 1).

    Boschloo's p-value of a table is sup_π P_π(Fisher p ≤ its Fisher p) with both
    arms Bin(·, π). Sorting the tables by Fisher p, that probability is a
    cumulative sum, non-decreasing along the order for every π, so the region is
    the longest prefix (ending at a tie group's end) whose supremum is below α.
    The supremum is taken on :data:`NUISANCE_GRID` points, which can only
    underestimate it; the prefix's edge is then checked with a bounded search
    around the grid's maximum and shortened while the refined supremum reaches α.
    """
    fp = fisher_pvalues(n_t, n_c, prediction).ravel()
    order = np.argsort(fp, kind="stable")
    sorted_p = fp[order]
    kt_all = np.repeat(np.arange(n_t + 1), n_c + 1)[order]
    kc_all = np.tile(np.arange(n_c + 1), n_t + 1)[order]
    # the last index of each tie group (Fisher p within the tolerance of the group's own)
    ends = np.flatnonzero(np.r_[sorted_p[1:] > sorted_p[:-1] * (1 + TIE_TOLERANCE), True])
    grid = np.linspace(0.0, 1.0, NUISANCE_GRID)
    lt = stats.binom.pmf(np.arange(n_t + 1)[:, None], n_t, grid[None, :])
    lc = stats.binom.pmf(np.arange(n_c + 1)[:, None], n_c, grid[None, :])
    # a prefix longer than the first tie group reaching α on the grid is never needed
    sup = np.zeros(len(ends))
    cum = np.zeros(len(grid))
    start = 0
    last = -1
    for g, end in enumerate(ends):
        cum = cum + (lt[kt_all[start:end + 1]] * lc[kc_all[start:end + 1]]).sum(axis=0)
        start = end + 1
        sup[g] = cum.max()
        if sup[g] >= alpha:
            break
        last = g

    def refined(g: int) -> float:
        idx = slice(0, ends[g] + 1)
        kt, kc = kt_all[idx], kc_all[idx]

        def neg(pi: float) -> float:
            return -float(np.sum(stats.binom.pmf(kt, n_t, pi) * stats.binom.pmf(kc, n_c, pi)))

        mass = (lt[kt] * lc[kc]).sum(axis=0)
        i = int(np.argmax(mass))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        r = optimize.minimize_scalar(neg, bounds=(lo, hi), method="bounded",
                                     options={"xatol": 1e-10})
        return max(float(mass[i]), -float(r.fun))

    while last >= 0 and refined(last) >= alpha:
        last -= 1
    region = np.zeros(fp.size, dtype=bool)
    if last >= 0:
        region[order[: ends[last] + 1]] = True
    return region.reshape(n_t + 1, n_c + 1)


def unpaired_region(test: str, n_t: int, n_c: int, alpha: float, prediction: str,
                    min_effect: float = 0.0) -> np.ndarray:
    """The tables, indexed [k_t, k_c], that the verdict calls supported: in the rejection
    region of Fisher's or Boschloo's one-sided test, with the effect's bound
    (:func:`~toothpbd.experiments.stats.unpaired_bound`) not below ``min_effect``."""
    if test == "fisher":
        region = fisher_pvalues(n_t, n_c, prediction) < alpha
    elif test == "boschloo":
        region = boschloo_region(n_t, n_c, alpha, prediction)
    else:
        raise ValueError(f"unpaired test must be 'fisher' or 'boschloo', got {test!r}")
    if min_effect > 0:
        region &= unpaired_bound(np.arange(n_t + 1)[:, None], n_t,
                                 np.arange(n_c + 1)[None, :], n_c, prediction,
                                 alpha) >= min_effect
    return region


def paired_bound_critical(n: int, alpha: float, min_effect: float) -> int:
    """The smallest number b of ``n`` pairs going the predicted way whose effect bound
    (:func:`~toothpbd.experiments.stats.paired_bound`, increasing in b) is not below
    ``min_effect``: the verdict's other condition for support (n + 1 if none)."""
    if min_effect <= 0:
        return 0
    lo, hi = 0, n + 1                   # the answer lies in [lo, hi]
    while lo < hi:
        mid = (lo + hi) // 2
        if paired_bound(mid, n, alpha) >= min_effect:
            hi = mid
        else:
            lo = mid + 1
    return lo


# ------------------------------------------------------------------ exact power


def power_binomial(n: int, p0: float, p1: float, alpha: float, prediction: str) -> float:
    """P(the exact binomial test supports) with K ~ Bin(n, p1)."""
    k = binomial_critical(n, p0, alpha, prediction)
    if prediction == "above":
        return float(stats.binom.sf(k - 1, n, p1))
    return float(stats.binom.cdf(k, n, p1))


def power_mcnemar(n: int, p_predicted: float, p_opposite: float, alpha: float,
                  min_effect: float = 0.0) -> float:
    """P(the verdict on exact McNemar is supported) over n pairs whose shares going the
    predicted and the other way are ``p_predicted``, ``p_opposite``: the test rejects
    and the effect's bound is not below ``min_effect`` (:func:`paired_bound_critical`)."""
    disc = p_predicted + p_opposite
    if disc <= 0:
        return 0.0
    m = np.arange(n + 1)
    crit = np.maximum(mcnemar_critical(n, alpha), paired_bound_critical(n, alpha, min_effect))
    given = stats.binom.sf(crit - 1, m, p_predicted / disc)
    return float(np.sum(stats.binom.pmf(m, n, disc) * given))


def power_unpaired(n_t: int, n_c: int, p_t: float, p_c: float, alpha: float,
                   prediction: str, test: str, min_effect: float = 0.0) -> float:
    """P(the verdict on Fisher's or Boschloo's test is supported) with K_t ~ Bin(n_t, p_t),
    K_c ~ Bin(n_c, p_c) (:func:`unpaired_region`)."""
    region = unpaired_region(test, n_t, n_c, alpha, prediction, min_effect)
    pt = stats.binom.pmf(np.arange(n_t + 1), n_t, p_t)
    pc = stats.binom.pmf(np.arange(n_c + 1), n_c, p_c)
    return float(pt @ region @ pc)


def power(d: Design, n: int) -> float:
    """Exact power of design ``d`` with ``n`` trials per arm (pairs when paired)."""
    r = d.rates()
    if d.test == "binomial":
        return power_binomial(n, d.p0, r["p1"], d.alpha, d.prediction)
    if d.test == "mcnemar":
        return power_mcnemar(n, r["predicted"], r["opposite"], d.alpha, d.min_effect)
    return power_unpaired(n, n, r["treatment"], r["control"], d.alpha, d.prediction, d.test,
                          d.min_effect)


@dataclass(frozen=True)
class SampleSize:
    """Trials per arm (pairs when paired) for power ``target``: ``first``, the smallest n
    reaching it; ``stable``, the smallest n from which every n up to ``searched``
    reaches it; None when not reached within ``searched``."""

    target: float
    first: int | None
    power_first: float | None
    stable: int | None
    searched: int


def power_curve(d: Design, max_trials: int) -> np.ndarray:
    """Exact power for n = 0 … ``max_trials`` (entry 0 is 0)."""
    out = np.zeros(max_trials + 1)
    for n in range(1, max_trials + 1):
        out[n] = power(d, n)
    return out


def sample_sizes(d: Design, targets: list[float], max_trials: int) -> list[SampleSize]:
    """The sample size of every target, from one power curve (:func:`power_curve_until`:
    n = 1, 2, … a little beyond where the highest target is first reached, at most
    ``max_trials``); ``stable`` is judged on the n computed."""
    curve = power_curve_until(d, max(targets), max_trials)
    out = []
    for target in targets:
        hit = np.flatnonzero(curve >= target)
        first = int(hit[0]) if len(hit) else None
        miss = np.flatnonzero(curve < target)
        stable = int(miss[-1]) + 1 if first is not None else None
        if stable is not None and stable > len(curve) - 1:
            stable = None
        out.append(SampleSize(target, first, float(curve[first]) if first is not None
                              else None, stable, len(curve) - 1))
    return out


def power_curve_until(d: Design, target: float, max_trials: int, margin: float = 0.25
                      ) -> np.ndarray:
    """Exact power for n = 0 … N: N is ``max_trials``, or, once ``target`` is reached at
    n₀, the larger of n₀ + 5 and (1 + ``margin``) n₀, so that a saw-tooth dip after
    n₀ is seen."""
    vals = [0.0]
    stop = max_trials
    for n in range(1, max_trials + 1):
        vals.append(power(d, n))
        if vals[-1] >= target and stop == max_trials:
            stop = min(max_trials, max(n + 5, math.ceil((1 + margin) * n)))
        if n >= stop:
            break
    return np.asarray(vals)


# ------------------------------------------------------------ sequential design


def log_mixture_e(k: np.ndarray, m: np.ndarray, p0: float, prediction: str) -> np.ndarray:
    """log of the mixture e-value after ``k`` of ``m`` trials met the criterion.

    E = ∫ p^k (1 − p)^(m−k) dG(p) / (p0^k (1 − p0)^(m−k)) with G uniform on
    [p0, 1] (``above``) or [0, p0] (``below``): a non-negative martingale when the
    rate is p0 and a supermartingale on the null side. With p0 = 1/2 and k, m the
    discordant pairs going the predicted way and all discordant pairs, it is the
    e-value of the paired (or paired-up unpaired) comparison.
    """
    k = np.asarray(k, dtype=float)
    m = np.asarray(m, dtype=float)
    a, b = k + 1.0, m - k + 1.0
    if prediction == "above":
        tail, width = special.betaincc(a, b, p0), 1.0 - p0
    else:
        tail, width = special.betainc(a, b, p0), p0
    with np.errstate(divide="ignore"):
        return (special.betaln(a, b) + np.log(tail) - math.log(width)
                - k * math.log(p0) - (m - k) * math.log(1.0 - p0))


@dataclass(frozen=True)
class SequentialResult:
    """Monte-Carlo behaviour of the sequential design under the null and the alternative.

    Trials are per arm (pairs when paired or paired up). ``type1`` and ``power``
    are the shares of simulated experiments that stop for support, with their
    Monte-Carlo standard errors; ``expected_trials_*`` the mean trials used;
    ``quantile90_trials_*`` the 90 % quantile.
    """

    max_trials: int
    threshold: float
    futility: float
    simulations: int
    type1: float
    type1_se: float
    power: float
    power_se: float
    expected_trials_null: float
    expected_trials_alternative: float
    quantile90_trials_null: float
    quantile90_trials_alternative: float

    def to_dict(self) -> dict:
        return asdict(self)


def _step_probabilities(d: Design, null: bool) -> tuple[str, dict[str, float]]:
    """What one step draws: ``rate`` (one arm: P(met)) or ``disc`` (P(predicted-way
    discordant), P(other-way discordant)) per pair."""
    r = d.rates()
    if d.test == "binomial":
        return "rate", {"p": r["p0"] if null else r["p1"]}
    if d.test == "mcnemar":
        if null:   # the null's boundary: as many discordant pairs, half each way
            half = (r["predicted"] + r["opposite"]) / 2
            return "disc", {"b": half, "d": half}
        return "disc", {"b": r["predicted"], "d": r["opposite"]}
    pc = r["control"]
    pt = pc if null else r["treatment"]
    if d.prediction == "above":
        return "disc", {"b": pt * (1 - pc), "d": pc * (1 - pt)}
    return "disc", {"b": pc * (1 - pt), "d": pt * (1 - pc)}


def _run_sequential(d: Design, null: bool, max_trials: int, futility: float,
                    simulations: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    kind, p = _step_probabilities(d, null)
    u = rng.random((simulations, max_trials))
    if kind == "rate":
        hit = u < p["p"]
        k = np.cumsum(hit, axis=1)
        m = np.broadcast_to(np.arange(1, max_trials + 1), k.shape)
        log_e = log_mixture_e(k, m, d.p0, d.prediction)
    else:
        b = u < p["b"]
        dd = (u >= p["b"]) & (u < p["b"] + p["d"])
        k = np.cumsum(b, axis=1)
        m = k + np.cumsum(dd, axis=1)
        log_e = log_mixture_e(k, m, 0.5, "above")
    support = log_e >= math.log(1.0 / d.alpha)
    stop = support | (log_e <= math.log(futility)) if futility > 0 else support
    any_stop = stop.any(axis=1)
    first = np.where(any_stop, stop.argmax(axis=1), max_trials - 1)
    supported = support[np.arange(simulations), first]
    return supported, first + 1.0


def simulate_sequential(d: Design, max_trials: int, futility: float, simulations: int,
                        rng: np.random.Generator) -> SequentialResult:
    """Simulate the always-valid sequential design under the null's boundary and under
    the planned alternative (``simulations`` experiments each)."""
    s0, n0 = _run_sequential(d, True, max_trials, futility, simulations, rng)
    s1, n1 = _run_sequential(d, False, max_trials, futility, simulations, rng)
    t1, pw = float(s0.mean()), float(s1.mean())
    return SequentialResult(max_trials, 1.0 / d.alpha, futility, simulations, t1,
                            math.sqrt(t1 * (1 - t1) / simulations), pw,
                            math.sqrt(pw * (1 - pw) / simulations), float(n0.mean()),
                            float(n1.mean()), float(np.quantile(n0, 0.9)),
                            float(np.quantile(n1, 0.9)))


# -------------------------------------------------------------------- the plan


@dataclass(frozen=True)
class Plan:
    """A hypothesis's plan: its design, the power at its trials, the sample sizes,
    and the sequential design's behaviour."""

    hypothesis: str
    design: Design
    trials: int
    power_at_trials: float
    sample_sizes: list[SampleSize]
    sequential: SequentialResult | None

    def to_dict(self) -> dict:
        return {"hypothesis": self.hypothesis, "design": asdict(self.design),
                "rates": self.design.rates(), "trials": self.trials,
                "power_at_trials": self.power_at_trials,
                "sample_sizes": [asdict(s) for s in self.sample_sizes],
                "sequential": self.sequential.to_dict() if self.sequential else None}


def plan_hypothesis(h: HypothesisConfig, alpha: float, plan: PlanConfig,
                    min_effect: float | None = None) -> Plan:
    """The plan of ``h`` (:func:`design_of`, exact power and sample sizes, the
    sequential design simulated with ``plan.simulations`` experiments from
    ``plan.seed``; it runs at most ``plan.sequential.max_factor`` × the fixed
    design's trials for the first target, or ``plan.max_trials``)."""
    d = design_of(h, alpha, plan, min_effect)
    sizes = sample_sizes(d, list(plan.targets), plan.max_trials)
    base = sizes[0].first if sizes and sizes[0].first is not None else None
    n_max = (min(plan.max_trials, math.ceil(plan.sequential.max_factor * base))
             if base is not None else plan.max_trials)
    rng = np.random.default_rng(plan.seed)
    seq = (simulate_sequential(d, n_max, plan.sequential.futility, plan.simulations, rng)
           if plan.simulations > 0 else None)
    return Plan(h.name, d, h.trials, power(d, h.trials), sizes, seq)


def format_plan(p: Plan) -> str:
    """A readable table of a plan."""
    d = p.design
    unit = "pairs" if d.paired else "trials per arm" if d.test != "binomial" else "trials"
    rates = ", ".join(f"{k} {v:.3g}" for k, v in d.rates().items())
    lines = [f"{p.hypothesis}: {d.test} test, prediction {d.prediction}, alpha {d.alpha:g}",
             f"  planned effect {d.effect:g} ({rates})",
             *([f"  supported also needs the effect's upper bound >= min_effect "
                f"{d.min_effect:g} (in the power too)"] if d.min_effect > 0 else []),
             "",
             f"  {'':38s}{unit:>16s}{'power':>9s}",
             f"  {'the hypothesis as written':38s}{p.trials:>16d}{p.power_at_trials:>9.3f}"]
    for s in p.sample_sizes:
        n = f"{s.first}" if s.first is not None else f"> {s.searched}"
        pw = f"{s.power_first:.3f}" if s.power_first is not None else "-"
        lines.append(f"  {'needed for power ' + format(s.target, 'g'):38s}{n:>16s}{pw:>9s}")
        if s.first is not None and s.stable is not None and s.stable != s.first:
            lines.append(f"  {'  ... and every n from':38s}{s.stable:>16d}")
    q = p.sequential
    if q is not None:
        lines += ["",
                  f"  sequential (always valid; stop when the e-value reaches {q.threshold:g}"
                  + (f" or falls below {q.futility:g}" if q.futility > 0 else "")
                  + f"; at most {q.max_trials} {unit}; {q.simulations} simulations each):",
                  f"    type-I error {q.type1:.4f} ± {q.type1_se:.4f}   (alpha {d.alpha:g})",
                  f"    power        {q.power:.4f} ± {q.power_se:.4f}",
                  f"    {unit} used: mean {q.expected_trials_alternative:.1f} "
                  f"(90 % within {q.quantile90_trials_alternative:g}) with the effect, "
                  f"mean {q.expected_trials_null:.1f} "
                  f"(90 % within {q.quantile90_trials_null:g}) without"]
        if d.min_effect > 0:
            lines.append(f"    it tests no effect, not min_effect {d.min_effect:g}: at a stop "
                         "for support, read the effect's upper bound that reproduce prints")
    return "\n".join(lines)


# ------------------------------------------------------------ power on the rig


@dataclass(frozen=True)
class RigPower:
    """The rig's own power: ``supported`` of ``replicates`` FCE runs (new seeds, so new
    teeth) supported the hypothesis (``low``, ``high``: Wilson 95 %); the rates pooled
    over all runs, and the exact power at those rates (``planned``)."""

    replicates: int
    supported: int
    share: float
    low: float
    high: float
    trials: int
    rates: dict[str, float]
    planned: float

    def format(self) -> str:
        rates = ", ".join(f"{k} {v:.3g}" for k, v in self.rates.items())
        return (f"  on the rig ({self.replicates} FCE runs of {self.trials}, new seeds): "
                f"supported {self.supported}/{self.replicates} = {self.share:.2f} "
                f"[{self.low:.2f}, {self.high:.2f}]\n"
                f"  exact power at the rig's pooled rates ({rates}): {self.planned:.3f}")


def rig_power(run: FceRun, models_dir: str | Path, replicates: int, design: Design
              ) -> RigPower:
    """Run the hypothesis's FCE ``replicates`` times on the rig, each with its own seed
    (``run.seed + 1``, ``+ 2``, …), and compare the share supported with the exact
    power at the rates the runs show together."""
    from toothpbd.experiments.experiment import in_memory, run_experiment
    from toothpbd.experiments.stats import SUPPORTED, wilson

    results = []
    for r in range(replicates):
        with tempfile.TemporaryDirectory() as tmp:
            exp = run_experiment(in_memory(dataclasses.replace(run, seed=run.seed + r + 1)),
                                 models_dir, Path(tmp))
        results.append(exp.metrics)
    won = sum(m["verdict"] == SUPPORTED for m in results)
    ci = wilson(won, replicates, 0.95)
    sign = 1.0 if design.prediction == "above" else -1.0
    if design.test == "binomial":
        k = sum(m["test"]["rates"][0]["k"] for m in results)
        n = sum(m["test"]["rates"][0]["n"] for m in results)
        rates = {"p1": k / n}
        d = dataclasses.replace(design, effect=sign * (k / n - design.p0))
    elif design.test == "mcnemar":
        b = sum(m["test"]["discordant"][0] for m in results)
        dd = sum(m["test"]["discordant"][1] for m in results)
        n = sum(m["test"]["rates"][0]["n"] for m in results)
        rates = {"predicted": b / n, "opposite": dd / n}
        d = dataclasses.replace(design, effect=(b - dd) / n, opposite_rate=dd / n)
    else:
        kc = sum(m["test"]["rates"][0]["k"] for m in results)
        nc = sum(m["test"]["rates"][0]["n"] for m in results)
        kt = sum(m["test"]["rates"][1]["k"] for m in results)
        nt = sum(m["test"]["rates"][1]["n"] for m in results)
        rates = {"control": kc / nc, "treatment": kt / nt}
        d = dataclasses.replace(design, control_rate=kc / nc,
                                effect=sign * (kt / nt - kc / nc))
    return RigPower(replicates, won, won / replicates, ci.low, ci.high,
                    run.hypothesis.trials, rates, power(d, run.hypothesis.trials))
