"""Calibration of the FCE verdicts: how often they support a factor that does nothing, and
how often one that does (Ch 3, Sec 8-2-3; ``docs/planning.md``).

A verdict's test is exact for the counts it is given, but the counts come from the
rig through the robot, the recording and the analysis; whether the whole chain keeps
the false-support rate at α is a question of many worlds whose truth is known:

- a *null world* is a two-arm hypothesis whose treatment arm runs the control arm's
  policy (:func:`null_hypothesis`), on a tooth population of its own (rig keys
  scaled, :func:`population_rig`), with its own seed and, when paired, a pair
  difference (``fce.pair_difference``). Unpaired, both arms draw teeth from one
  population with one policy; paired, the two teeth of a pair are exchangeable
  (:func:`~toothpbd.world.rig.pair_deviates`). Either way the two arms' true rates
  are equal by construction. One-arm hypotheses are left out: a world is null for
  them only when the true rate of the *measured* criterion equals ``p0``, which is
  known only as an estimate with its own error;
- an *effect world* is a shipped two-arm hypothesis, paired or not, whose true effect
  is measured on the rig's truth (:func:`true_rates`: the criterion's truth outcome,
  e.g. the rig's own loose state, of ``teeth`` teeth per arm, once per family of
  worlds, with its confidence interval); only families whose lower bound reaches
  ``min_effect`` make effect worlds.

Each world runs the hypothesis's whole FCE (:func:`~toothpbd.experiments.robustness.
fce_evaluator`); :func:`summarize` gives the false-support rate over the null worlds
and the power over the effect worlds with Clopper–Pearson intervals, beside the
exact power the planner computes at the true rates (:func:`~toothpbd.experiments.
planning.power`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from toothpbd.errors import ConfigError
from toothpbd.experiments.control_node import policy_shapes
from toothpbd.experiments.hypothesis import arm_policies, shape_key
from toothpbd.experiments.params import ArmConfig, FceRun, HypothesisConfig
from toothpbd.experiments.planning import Design, power, verdict_min_effect
from toothpbd.experiments.robustness import (
    Outcome,
    check_mechanism,
    fce_evaluator,
    rig_value,
    with_value,
)
from toothpbd.experiments.stats import SUPPORTED, newcombe_bound
from toothpbd.experiments.trials import run_trials, teeth, truth_outcomes
from toothpbd.experiments.verdict import chosen_test
from toothpbd.world.params import RigConfig, check_rig

#: the key of the truth sidecar's ``outcome`` that is the truth of a yes/no criterion
TRUTH_OF = {"loosened": "loose", "gum_damage": "gum_damage", "extracted": "extracted",
            "root_fracture": "root_fracture", "bone_fracture": "bone_fracture"}


@dataclass(frozen=True)
class World:
    """One world: a hypothesis (``paired`` or not), a seed, a tooth population (a name
    of the populations given to :func:`world_run`) and, when paired, the pair
    difference. ``kind`` is ``null`` or ``effect``."""

    kind: str
    hypothesis: str
    paired: bool
    seed: int
    population: str
    pair_difference: float

    @property
    def family(self) -> tuple[str, str, bool, str, float]:
        """The worlds that differ only by their seed share their true rates."""
        return (self.kind, self.hypothesis, self.paired, self.population,
                self.pair_difference)


def null_hypothesis(h: HypothesisConfig, paired: bool) -> HypothesisConfig:
    """``h`` with its treatment arm running the control arm's policy (the factor made
    inert), paired or not; the arms keep their names, the prediction and
    ``min_effect`` stay."""
    if len(h.arms) != 2:
        raise ConfigError("hypothesis.arms", len(h.arms),
                          f"{h.name}: a null world needs two arms (one-arm hypotheses have "
                          "no null with a known true rate)")
    control, treatment = h.arms
    arms = [control, ArmConfig(treatment.name, dict(control.policy))]
    return dataclasses.replace(h, arms=arms, paired=paired, test="auto")


def effect_hypothesis(h: HypothesisConfig, paired: bool) -> HypothesisConfig:
    """``h`` as it is, paired or not (its test then the one that fits)."""
    if len(h.arms) != 2:
        raise ConfigError("hypothesis.arms", len(h.arms),
                          f"{h.name}: an effect world needs two arms")
    return dataclasses.replace(h, paired=paired, test="auto")


def population_values(rig: RigConfig, scales: dict[str, float]) -> dict[str, float]:
    """The rig values of a population: each key (``<side>.<key>`` for a side's) at its
    scale × the rig's value."""
    return {k: float(s) * rig_value(rig, k) for k, s in sorted(scales.items())}


def population_rig(run: FceRun, scales: dict[str, float], name: str = "") -> RigConfig:
    """``run.rig`` with a population's scales applied, checked by the rig's own limits
    (``check_rig``; a key out of range is an error naming the population)."""
    rig = run.rig
    for k in scales:
        try:
            check_mechanism(rig, k)
        except ConfigError as exc:
            raise ConfigError(f"calibration.populations.{name}.{k}", scales[k],
                              exc.reason) from exc
    for k, v in population_values(run.rig, scales).items():
        rig = with_value(rig, k, v)
    try:
        check_rig(rig, run.demonstrator, demonstrating=False)
    except ConfigError as exc:
        raise ConfigError(f"calibration.populations.{name}", dict(scales), str(exc)) from exc
    return rig


def world_run(run: FceRun, h: HypothesisConfig, world: World) -> FceRun:
    """The FCE of ``world`` (its hypothesis ``h`` made null or kept, by ``world.kind``):
    ``run`` with the world's hypothesis, seed and pair difference. The population is
    applied by :func:`run_world` (the rig values of ``fce_evaluator``)."""
    hyp = (null_hypothesis if world.kind == "null" else effect_hypothesis)(h, world.paired)
    fce = dataclasses.replace(run.fce, pair_difference=world.pair_difference)
    return dataclasses.replace(run, hypothesis=hyp, seed=world.seed, fce=fce)


def run_world(run: FceRun, h: HypothesisConfig, world: World, scales: dict[str, float],
              models_dir: str | Path) -> Outcome:
    """The outcome of one world's FCE (:func:`~toothpbd.experiments.robustness.
    fce_evaluator` with the population's rig values)."""
    r = world_run(run, h, world)
    population_rig(r, scales, world.population)
    return fce_evaluator(r, models_dir)(population_values(r.rig, scales))


# ------------------------------------------------------------------- the truth


@dataclass(frozen=True)
class TrueRates:
    """A family's true rates, from the truth outcome of ``n`` teeth per arm (pairs when
    paired): per arm the share meeting the criterion (Clopper–Pearson ``level``
    intervals); paired, the shares of pairs going the predicted way (``predicted``)
    and the other way (``opposite``); the effect (the rate difference in the
    predicted direction) with its ``level`` interval; and the exact power of the
    hypothesis's test at these rates and its ``trials`` (``planned_power``).

    The effect's interval: unpaired, Newcombe's hybrid score interval; paired,
    ``predicted`` − ``opposite`` with each share's Clopper–Pearson interval at
    1 − (1 − ``level``)/2 (Bonferroni, so at least ``level`` together).
    """

    n: int
    met: list[int]
    rates: list[float]
    rate_low: list[float]
    rate_high: list[float]
    predicted: float | None
    opposite: float | None
    effect: float
    effect_low: float
    effect_high: float
    level: float
    planned_power: float

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _cp(k: int, n: int, level: float) -> tuple[float, float]:
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=level, method="exact")
    return float(ci.low), float(ci.high)


def truth_met(run: FceRun, models_dir: str | Path) -> list[np.ndarray]:
    """The truth of the criterion of ``run.hypothesis`` for every trial of every arm
    (``hypothesis.trials`` per arm, the teeth of :func:`~toothpbd.experiments.trials.
    teeth`): robot and rig only (:func:`~toothpbd.experiments.trials.truth_outcomes`),
    in batches of ``run.batch_size`` over ``run.n_jobs`` processes. Shape (trials,)
    per arm, bool."""
    h = run.hypothesis
    key = TRUTH_OF.get(h.criterion.measure)
    if key is None:
        raise ConfigError("hypothesis.criterion.measure", h.criterion.measure,
                          f"has no truth outcome on the rig; known: {sorted(TRUTH_OF)}")
    policies = arm_policies(run)
    shapes = {p.shape: policy_shapes(models_dir, p.shape, shape_key(h, i))
              for i, p in enumerate(policies)}
    jobs = []
    for i, (arm, policy) in enumerate(zip(h.arms, policies, strict=True)):
        jobs += [(f"{arm.name}_{k:03d}", params, policy, shapes[policy.shape], seed)
                 for k, (params, seed) in enumerate(teeth(run, policy, i))]
    size = max(1, run.batch_size)
    chunks = [(jobs[s:s + size], run) for s in range(0, len(jobs), size)]
    outcomes = [o for part in run_trials(chunks, run.n_jobs, _truth_job) for o in part]
    met = np.array([bool(o[key]) for o in outcomes])
    return [met[i * h.trials:(i + 1) * h.trials] for i in range(len(h.arms))]


def _truth_job(job: tuple) -> list[dict]:
    trials, run = job
    return truth_outcomes(trials, run)


def true_rates(met: Sequence[np.ndarray], h: HypothesisConfig, alpha: float,
               level: float) -> TrueRates:
    """The :class:`TrueRates` of a two-arm hypothesis ``h`` from the truth ``met`` of its
    arms (control, treatment; paired: in pair order), the planned power at ``h.trials``
    and α ``alpha``."""
    c, t = (np.asarray(m, dtype=bool) for m in met)
    up = h.prediction == "above"
    sign = 1.0 if up else -1.0
    k = [int(c.sum()), int(t.sum())]
    n = len(c)
    cis = [_cp(k[0], len(c), level), _cp(k[1], len(t), level)]
    rates = [k[0] / len(c), k[1] / len(t)]
    test = chosen_test(h)
    if h.paired:
        if len(c) != len(t):
            raise ValueError(f"paired arms differ in length: {len(c)} vs {len(t)}")
        b = int(np.sum(t & ~c)) if up else int(np.sum(~t & c))
        d = int(np.sum(~t & c)) if up else int(np.sum(t & ~c))
        each = 1 - (1 - level) / 2
        (b_lo, b_hi), (d_lo, d_hi) = _cp(b, n, each), _cp(d, n, each)
        effect, low, high = (b - d) / n, b_lo - d_hi, b_hi - d_lo
        predicted, opposite = b / n, d / n
        design = Design(test, h.prediction, alpha, effect, None, None, opposite,
                        verdict_min_effect(h))
    else:
        effect = sign * (rates[1] - rates[0])
        lo = float(newcombe_bound(k[1], len(t), k[0], len(c), level, upper=False))
        hi = float(newcombe_bound(k[1], len(t), k[0], len(c), level, upper=True))
        low, high = (lo, hi) if up else (-hi, -lo)
        predicted = opposite = None
        design = Design(test, h.prediction, alpha, effect, None, rates[0], None,
                        verdict_min_effect(h))
    return TrueRates(n, k, rates, [ci[0] for ci in cis], [ci[1] for ci in cis], predicted,
                     opposite, effect, low, high, level, power(design, h.trials))


# ------------------------------------------------------------------- the worlds


def grid_worlds(kind: str, count: int, cells: Sequence[tuple[str, bool, str, float]],
                first_seed: int) -> list[World]:
    """``count`` worlds of ``kind`` spread over ``cells`` (hypothesis, paired,
    population, pair difference) in turn, world ``i`` with seed ``first_seed + i``."""
    if count > 0 and not cells:
        raise ConfigError(f"calibration.{kind}_worlds", count,
                          "there is no design (effect: no family whose true effect reaches "
                          "min_effect) to make worlds of")
    return [World(kind, cells[i % len(cells)][0], cells[i % len(cells)][1], first_seed + i,
                  cells[i % len(cells)][2], cells[i % len(cells)][3]) for i in range(count)]


def cells_of(designs: Sequence[tuple[str, bool]], populations: Sequence[str],
             pair_differences: Sequence[float]) -> list[tuple[str, bool, str, float]]:
    """Every (hypothesis, paired, population, pair difference): the pair differences of
    paired designs, 0 for unpaired ones (which have no pairs)."""
    return [(name, paired, pop, float(d)) for name, paired in designs for pop in populations
            for d in (pair_differences if paired else [0.0])]


def world_row(world: World, test: str, outcome: Outcome, truth: TrueRates | None) -> dict:
    """One row of the world table: the world, its ``test``, the verdict, the one-sided
    p-value and the measured effect, and the true rates (null worlds: the true effect
    is 0 by construction, the rates are not estimated)."""
    row = {"kind": world.kind, "hypothesis": world.hypothesis, "paired": world.paired,
           "test": test,
           "seed": world.seed, "population": world.population,
           "pair_difference": world.pair_difference,
           "verdict": outcome.verdict, "supported": outcome.verdict == SUPPORTED,
           "p_value": outcome.p_value, "effect_measured": outcome.effect,
           # a criterion on loosened: whether the verdict stays with the loose ratio moved
           # by fce.loose_margin either way (None for another criterion)
           "loose_threshold_holds": outcome.extra.get("loose_threshold_holds")}
    t = truth
    row.update({
        "true_rate_control": t.rates[0] if t else math.nan,
        "true_rate_treatment": t.rates[1] if t else math.nan,
        "true_effect": t.effect if t else (0.0 if world.kind == "null" else math.nan),
        "true_effect_low": t.effect_low if t else math.nan,
        "true_effect_high": t.effect_high if t else math.nan,
        "planned_power": t.planned_power if t else math.nan})
    return row


# ------------------------------------------------------------------ the summary


def share(k: int, n: int, level: float) -> dict:
    """``k`` of ``n`` with its Clopper–Pearson interval
    (``scipy.stats.binomtest(k, n).proportion_ci(method="exact")``)."""
    if n == 0:
        return {"k": 0, "n": 0, "rate": math.nan, "ci_low": 0.0, "ci_high": 1.0}
    lo, hi = _cp(k, n, level)
    return {"k": int(k), "n": int(n), "rate": k / n, "ci_low": lo, "ci_high": hi}


def _design(df: pd.DataFrame) -> pd.Series:
    return np.where(df["paired"], "paired", "unpaired")


def summarize(table: pd.DataFrame, alpha: float, level: float,
              loose_margin: float | None = None) -> dict:
    """The false-support rate over the null worlds and the power over the effect worlds
    of the world table (:func:`world_row`), overall and per design (paired,
    unpaired), per hypothesis and, for the null worlds, per pair difference; each a
    :func:`share` with its ``level`` interval. Beside the power: the planner's exact
    power at the true rates, its median and mean over the effect worlds (the mean is
    the share the planner expects supported). For the worlds of a criterion on
    ``loosened`` (``loose_threshold_holds`` not null), ``detail["loose_threshold"]``:
    the share whose verdict stays with the loose ratio moved by ``fce.loose_margin``
    either way, over the null and the effect worlds, and over those of them supported,
    and ``detail["loose_margin"]``, the ``loose_margin`` the worlds ran with."""
    null = table[table["kind"] == "null"]
    eff = table[table["kind"] == "effect"]

    def by(df: pd.DataFrame, col: pd.Series | str) -> dict:
        keys = df[col] if isinstance(col, str) else col
        return {str(k): share(int(g["supported"].sum()), len(g), level)
                for k, g in df.groupby(keys, sort=True)}

    fs = share(int(null["supported"].sum()), len(null), level)
    pw = share(int(eff["supported"].sum()), len(eff), level)
    planned = eff["planned_power"].to_numpy(dtype=float)
    summary = {
        "alpha": alpha, "level": level,
        "n_null_worlds": fs["n"], "false_supported": fs["k"],
        "false_support_rate": fs["rate"], "false_support_ci_low": fs["ci_low"],
        "false_support_ci_high": fs["ci_high"],
        "false_support_within_alpha": bool(fs["n"] > 0 and fs["ci_low"] <= alpha),
        "n_effect_worlds": pw["n"], "supported": pw["k"], "power": pw["rate"],
        "power_ci_low": pw["ci_low"], "power_ci_high": pw["ci_high"],
        "planned_power_median": float(np.median(planned)) if len(planned) else math.nan,
        "planned_power_mean": float(np.mean(planned)) if len(planned) else math.nan,
    }
    detail = {
        "null": {"by_design": by(null, _design(null)), "by_hypothesis": by(null, "hypothesis"),
                 "by_pair_difference": by(null[null["paired"]], "pair_difference"),
                 "by_population": by(null, "population")},
        "effect": {"by_design": by(eff, _design(eff)), "by_hypothesis": by(eff, "hypothesis"),
                   "by_family": {
                       f"{h}|{'paired' if p else 'unpaired'}|{pop}|{d:g}": share(
                           int(g["supported"].sum()), len(g), level)
                       | {"planned_power": float(g["planned_power"].iloc[0]),
                          "true_effect": float(g["true_effect"].iloc[0])}
                       for (h, p, pop, d), g in eff.groupby(
                           ["hypothesis", "paired", "population", "pair_difference"],
                           sort=True)}},
    }
    loose = table[table["loose_threshold_holds"].notna()] \
        if "loose_threshold_holds" in table else table.iloc[:0]
    if len(loose):
        held = loose["loose_threshold_holds"].astype(bool)
        kinds = {"null": loose["kind"] == "null", "effect": loose["kind"] == "effect"}
        detail["loose_threshold"] = {
            **{k: share(int(held[m].sum()), int(m.sum()), level) for k, m in kinds.items()},
            **{f"{k}_supported": share(int(held[m & loose["supported"]].sum()),
                                       int((m & loose["supported"]).sum()), level)
               for k, m in kinds.items()}}
        detail["loose_margin"] = loose_margin
    return {"summary": summary, "detail": detail}


def models_sha256(models: str | Path) -> str:
    """SHA-256 over the files of ``models`` the FCE loads: every ``policy_*`` model, its
    arrays (``.npz``) and its metadata (``.json``), each with its file name, in name
    order (the FCE uses the arrays' shapes; the metadata it parses is hashed too)."""
    digest = hashlib.sha256()
    for path in sorted(p for p in Path(models).glob("policy_*")
                       if p.suffix in (".npz", ".json")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()
