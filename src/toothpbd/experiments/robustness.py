"""Robustness maps: a hypothesis's verdict over the strength of the rig's mechanisms.

For a real jaw the strength of each mechanism that decides a hypothesis (how
much F_z tears the fibres, the F_z→F_y coupling, the gum's tolerance, …) is
unknown, and several rig values were chosen from the thesis's own outcomes.
A verdict is therefore reported with the range of each mechanism it holds in:
the FCE is run on a grid of the mechanism's values (multiples of the rig's
value, or an explicit list), every change of verdict between neighbours is
located by bisection, and a pair of mechanisms can be mapped in 2-D.

The map takes whatever an experiment returns: an *evaluator* maps the
mechanisms' values to an :class:`Outcome` (a verdict, an effect estimate and
its interval); :func:`fce_evaluator` runs the hypothesis's FCE on the rig and
reads its metrics with :func:`outcome_of`. Points share the seed, hence the
teeth (common random numbers), so neighbouring points differ only by the
mechanism.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import math
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from toothpbd.errors import ConfigError, ToothpbdError
from toothpbd.experiments.hypothesis import rig_keys
from toothpbd.experiments.params import FceRun, ThesisSetting
from toothpbd.world.params import RigConfig, check_rig


@dataclass(frozen=True)
class Outcome:
    """What one experiment says: its verdict, the effect in the predicted direction
    with an interval (``low``, ``high``; ``ci`` says which), the one-sided p-value,
    and any further numbers the experiment reports (``extra``)."""

    verdict: str
    effect: float
    low: float
    high: float
    ci: str
    p_value: float
    extra: dict[str, float | str | bool] = field(default_factory=dict)


Evaluator = Callable[[dict[str, float]], Outcome]


def _wilson_effect(rates: list[dict], prediction: str, p0: float | None
                   ) -> tuple[float, float]:
    """Interval of the effect from the arms' Wilson intervals: one arm, the rate's
    interval less ``p0``; two arms, Newcombe's hybrid score interval of the rate
    difference (treatment − control), both turned to the predicted direction."""
    if len(rates) == 1:
        lo, hi = rates[0]["low"] - p0, rates[0]["high"] - p0
    else:
        c, t = rates
        d = t["rate"] - c["rate"]
        lo = d - math.hypot(t["rate"] - t["low"], c["high"] - c["rate"])
        hi = d + math.hypot(t["high"] - t["rate"], c["rate"] - c["low"])
    return (lo, hi) if prediction == "above" else (-hi, -lo)


def outcome_of(metrics: dict) -> Outcome:
    """The :class:`Outcome` in an experiment's metrics (``metrics/fce/<h>.json``).

    The effect is the test's; its interval is the test's own when it reports one
    (``effect_low``/``effect_high``), else the (1 − α) interval from the arms'
    Wilson intervals (:func:`_wilson_effect`). A continuous effect the
    experiment reports beside the test (``continuous``: estimate, low, high,
    verdict) is kept in ``extra``; a bound the metrics' JSON holds as null (it cannot
    hold infinity) is the unbounded ±inf it stands for, as in the experiment's own
    metrics, so a map of metrics read from files equals one of metrics in memory.
    For a criterion on ``loosened``, ``extra`` holds ``loose_threshold_holds``: whether
    the verdict stays with the loose ratio moved by ``fce.loose_margin`` either way
    (``loose_threshold`` of the metrics, :func:`~toothpbd.experiments.verdict.
    loose_sensitivity`).
    """
    t = metrics["test"]
    if t.get("effect_low") is not None and t.get("effect_high") is not None:
        low, high, ci = float(t["effect_low"]), float(t["effect_high"]), "test"
    else:
        low, high = _wilson_effect(t["rates"], t["prediction"], metrics.get("p0"))
        level = t["rates"][0]["level"]
        ci = f"wilson {level:g}" if len(t["rates"]) == 1 else f"newcombe {level:g}"
    extra: dict[str, float | str | bool] = {}
    cont = metrics.get("continuous")
    if isinstance(cont, dict):
        for key in ("estimate", "low", "high", "verdict"):
            if key in cont and cont[key] is not None:
                extra[f"continuous_{key}"] = cont[key]
        # an unbounded side of the interval: ±inf in memory, null in the metrics' JSON
        for key, unbounded in (("low", -math.inf), ("high", math.inf)):
            if key in cont and cont[key] is None:
                extra[f"continuous_{key}"] = unbounded
    loose = metrics.get("loose_threshold")
    if isinstance(loose, dict) and "holds" in loose:
        extra["loose_threshold_holds"] = bool(loose["holds"])
    return Outcome(metrics["verdict"], float(t["effect"]), low, high, ci,
                   float(t["p_value"]), extra)


# --------------------------------------------------------------- mechanisms


def rig_value(rig: RigConfig, name: str) -> float:
    head, _, tail = name.partition(".")
    v = getattr(rig, head)
    return float(getattr(v, tail) if tail else v)


def with_value(rig: RigConfig, name: str, value: float) -> RigConfig:
    """``rig`` with mechanism ``name`` (a rig key, ``<side>.<key>`` for a side) set."""
    head, _, tail = name.partition(".")
    if tail:
        side = getattr(rig, head)
        return dataclasses.replace(rig, **{head: dataclasses.replace(side, **{tail: value})})
    return dataclasses.replace(rig, **{head: type(getattr(rig, head))(value)})


def check_mechanism(rig: RigConfig, name: str) -> None:
    keys = rig_keys(rig)
    if name not in keys:
        near = difflib.get_close_matches(name, keys, n=1, cutoff=0.8)
        hint = f"did you mean {near[0]!r}? " if near else ""
        raise ConfigError("robustness mechanism", name,
                          f"is no number of the rig; {hint}known: {keys}")


def grid(rig: RigConfig, name: str, scales: Sequence[float],
         values: dict[str, list[float]]) -> list[float]:
    """The values a mechanism is mapped on: ``values[name]``, else ``scales`` × the rig's
    value; the rig's value is always one of them."""
    default = rig_value(rig, name)
    if name in values:
        out = [float(v) for v in values[name]]
    elif default == 0:
        raise ConfigError(f"robustness.values.{name}", None,
                          f"rig.{name} is 0, so it has no scale: give its values")
    else:
        out = [float(s) * default for s in scales]
    return sorted(set(out) | {default})


# ---------------------------------------------------------------------- maps


@dataclass(frozen=True)
class Flip:
    """The verdict changes from ``below`` (at ``low``) to ``above`` (at ``high``)
    somewhere in (low, high]; ``value`` is the bracket's midpoint."""

    mechanism: str
    low: float
    high: float
    below: str
    above: str

    @property
    def value(self) -> float:
        return 0.5 * (self.low + self.high)


@dataclass
class Map1D:
    """One mechanism's map: a row per point (grid and bisection), the flips, the rig's
    value, and the grid values the rig rejects (``skipped``: value → reason)."""

    hypothesis: str
    mechanism: str
    default: float
    rows: pd.DataFrame
    flips: list[Flip]
    skipped: dict[float, str]

    def verdict_at(self, value: float) -> str:
        r = self.rows[np.isclose(self.rows["value"], value)]
        return str(r["verdict"].iloc[0])


def _row(hypothesis: str, values: dict[str, float], kind: str, o: Outcome) -> dict:
    row: dict = {"hypothesis": hypothesis}
    for i, (k, v) in enumerate(values.items()):
        suffix = "" if len(values) == 1 else f"_{i + 1}"
        row[f"mechanism{suffix}"] = k
        row[f"value{suffix}"] = v
    row.update({"kind": kind, "verdict": o.verdict, "effect": o.effect, "low": o.low,
                "high": o.high, "ci": o.ci, "p_value": o.p_value, **o.extra})
    return row


def valid_values(rig: RigConfig, name: str, values: list[float],
                 check: Callable[[RigConfig], None]) -> tuple[list[float], dict[float, str]]:
    """The values the rig accepts (``check``), and the others with the reason."""
    ok, skipped = [], {}
    for v in values:
        try:
            check(with_value(rig, name, v))
        except ToothpbdError as exc:
            skipped[v] = str(exc)
        else:
            ok.append(v)
    return ok, skipped


def map_1d(evaluate: Evaluator, hypothesis: str, name: str, values: list[float],
           default: float, bisection_steps: int, skipped: dict[float, str] | None = None
           ) -> Map1D:
    """Evaluate ``name`` at every grid value, then bisect every bracket whose ends differ
    in verdict ``bisection_steps`` times. A midpoint with a third verdict splits the
    bracket in two, each bisected with the steps left, so every change is kept. The
    rig's value ``default`` is always evaluated."""
    values = sorted(set(values) | {default})
    out = {v: evaluate({name: v}) for v in values}
    rows = [_row(hypothesis, {name: v}, "grid", out[v]) for v in values]
    flips: list[Flip] = []

    def bisect(lo: float, hi: float, steps: int) -> None:
        for left in range(steps, 0, -1):
            mid = 0.5 * (lo + hi)
            o = evaluate({name: mid})
            rows.append(_row(hypothesis, {name: mid}, "bisection", o))
            out[mid] = o
            if o.verdict == out[lo].verdict:
                lo = mid
            elif o.verdict == out[hi].verdict:
                hi = mid
            else:
                bisect(lo, mid, left - 1)
                bisect(mid, hi, left - 1)
                return
        flips.append(Flip(name, lo, hi, out[lo].verdict, out[hi].verdict))

    for a, b in itertools.pairwise(values):
        if out[a].verdict != out[b].verdict:
            bisect(a, b, bisection_steps)
    flips.sort(key=lambda f: f.low)
    table = pd.DataFrame(rows).sort_values("value", kind="stable").reset_index(drop=True)
    table.insert(4, "at_rig_value", np.isclose(table["value"], default))
    return Map1D(hypothesis, name, default, table, flips, dict(skipped or {}))


def map_2d(evaluate: Evaluator, hypothesis: str, a: tuple[str, list[float]],
           b: tuple[str, list[float]]) -> pd.DataFrame:
    """The outcome at every pair of values of two mechanisms (no bisection)."""
    rows = []
    for va in a[1]:
        for vb in b[1]:
            o = evaluate({a[0]: va, b[0]: vb})
            rows.append(_row(hypothesis, {a[0]: va, b[0]: vb}, "grid", o))
    return pd.DataFrame(rows)


def thin(values: list[float], points: int, keep: float) -> list[float]:
    """``points`` of ``values`` evenly by index, always with ``keep`` (the rig's value)."""
    idx = np.unique(np.round(np.linspace(0, len(values) - 1, points)).astype(int))
    return sorted({values[i] for i in idx} | {keep})


# ----------------------------------------------------------------- sentences


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def nearest_flips(m: Map1D) -> tuple[Flip | None, Flip | None]:
    """The verdict changes nearest the rig's value below and above it (None: no change
    on that side over the mapped range): the range the verdict at the rig's value
    holds in. The rig's value is a grid point, so every change lies on one side."""
    below = [f for f in m.flips if f.high <= m.default + 1e-12]
    above = [f for f in m.flips if f.low >= m.default - 1e-12]
    return (below[-1] if below else None), (above[0] if above else None)


def sentence(m: Map1D, thesis: ThesisSetting | None, conditions: str = "") -> str:
    """The verdict at the rig's value with the range it holds in, e.g. "supported while
    fz_damage_effect ≥ 0.31 (changes between 0.28 and 0.34; rig value 0.9, set from
    the thesis: …; 20 trials per arm, seed 0)"; a change farther from the rig value than
    the nearest on its side is named after them ("then inconclusive above 72.5");
    ``conditions``: what else the map holds under (:func:`map_conditions`)."""
    here = m.verdict_at(m.default)
    lo, hi = nearest_flips(m)
    name = m.mechanism
    if lo is not None and hi is not None:
        where = f"while {_fmt(lo.value)} ≤ {name} ≤ {_fmt(hi.value)}"
    elif lo is not None:
        where = f"while {name} ≥ {_fmt(lo.value)}"
    elif hi is not None:
        where = f"while {name} ≤ {_fmt(hi.value)}"
    else:
        v = m.rows["value"]
        where = f"over the whole range mapped, {name} from {_fmt(v.min())} to {_fmt(v.max())}"
    notes = []
    for f, other in ((lo, "below"), (hi, "above")):
        if f is not None:
            verdict = f.below if other == "below" else f.above
            notes.append(f"{verdict} {other}: it changes between {_fmt(f.low)} and "
                         f"{_fmt(f.high)}")
    # the changes beyond those: where the verdict changes again farther from the rig value
    farther = [f"{f.below} below {_fmt(f.value)}" for f in reversed(m.flips)
               if lo is not None and f is not lo and f.high <= lo.low + 1e-12]
    farther += [f"{f.above} above {_fmt(f.value)}" for f in m.flips
                if hi is not None and f is not hi and f.low >= hi.high - 1e-12]
    if farther:
        notes.append("then " + ", ".join(farther))
    origin = f"rig value {_fmt(m.default)}"
    if thesis is not None and math.isclose(thesis.value, m.default, rel_tol=1e-9,
                                           abs_tol=1e-12):
        origin += f", set from the thesis ({thesis.source})"
    text = (f"{m.hypothesis}: {here} {where} "
            f"({'; '.join([*notes, origin, *([conditions] if conditions else [])])})")
    if m.skipped:
        text += f"; {len(m.skipped)} grid value(s) outside what the rig accepts left out"
    return text + "."


# ----------------------------------------------------------------- the FCE


def fce_evaluator(run: FceRun, models_dir: str | Path) -> Evaluator:
    """Run the hypothesis's FCE on the rig with the mechanisms set (recordings into a
    temporary directory, removed after), and read its :class:`Outcome`. Results are
    cached by the values."""
    from toothpbd.experiments.experiment import in_memory, run_experiment

    cache: dict[tuple, Outcome] = {}

    def evaluate(values: dict[str, float]) -> Outcome:
        key = tuple(sorted(values.items()))
        if key not in cache:
            rig = run.rig
            for k, v in values.items():
                rig = with_value(rig, k, v)
            with tempfile.TemporaryDirectory() as tmp:
                exp = run_experiment(in_memory(dataclasses.replace(run, rig=rig)), models_dir,
                                     Path(tmp))
            cache[key] = outcome_of(exp.metrics)
        return cache[key]

    return evaluate


@dataclass
class RobustnessMaps:
    """Every map of one hypothesis, and a sentence per mechanism."""

    hypothesis: str
    maps: list[Map1D]
    pairs: list[pd.DataFrame]
    sentences: list[str]
    #: what every point holds under besides its mechanism (:func:`map_conditions`)
    conditions: dict = field(default_factory=dict)

    def table(self) -> pd.DataFrame:
        return pd.concat([m.rows for m in self.maps], ignore_index=True)

    @property
    def fce_runs(self) -> int:
        """The points evaluated, one FCE each: every 1-D point and every 2-D cell."""
        return sum(len(m.rows) for m in self.maps) + sum(len(t) for t in self.pairs)

    def to_dict(self) -> dict:
        """``summary.json``: per mechanism the rig's value and the verdict there, every
        located change (``flips``) and the nearest on each side of the rig's value
        (``flip_below``, ``flip_above``: :func:`nearest_flips`, None where there is
        none), the points run and the grid values the rig rejects (``skipped``);
        the sentences, the number of 2-D maps and of FCE runs. For a criterion on
        ``loosened``, per mechanism ``loose_threshold_holds``: the grid points (``k`` of
        ``n``; :func:`_holding`) whose verdict stays with the loose ratio moved by
        ``fce.loose_margin`` either way (:func:`outcome_of`; the 2-D maps' tables hold
        it per cell, uncounted); None for another criterion."""

        def flip(f: Flip | None) -> dict | None:
            return None if f is None else dataclasses.asdict(f) | {"value": f.value}

        mechanisms = []
        for m in self.maps:
            below, above = nearest_flips(m)
            mechanisms.append({"mechanism": m.mechanism, "rig_value": m.default,
                               "verdict_at_rig_value": m.verdict_at(m.default),
                               "flips": [flip(f) for f in m.flips],
                               "flip_below": flip(below), "flip_above": flip(above),
                               "points": len(m.rows),
                               "loose_threshold_holds": _holding(m.rows),
                               "skipped": {str(k): v for k, v in m.skipped.items()}})
        return {"hypothesis": self.hypothesis, "sentences": self.sentences,
                "conditions": self.conditions, "mechanisms": mechanisms,
                "pairs": len(self.pairs), "fce_runs": self.fce_runs}


def _holding(rows: pd.DataFrame) -> dict | None:
    """``k`` of ``n`` grid points of a 1-D map whose verdict holds within the loose margin
    (column ``loose_threshold_holds``; the bisection's points, which crowd where the
    verdict changes, are left out); None where no grid point carries it."""
    if "loose_threshold_holds" not in rows:
        return None
    held = rows.loc[rows["kind"] == "grid", "loose_threshold_holds"].dropna().astype(bool)
    return {"k": int(held.sum()), "n": len(held)} if len(held) else None


def map_conditions(run: FceRun, changed: Sequence[str] = ()) -> dict:
    """What a map's every point holds under besides its mechanism: the trials per arm,
    the seed (the same teeth at every point), the settings ``changed`` from the
    shipped configuration (``key=value`` overrides, e.g. ``rig.damage_rate=2.0``), and
    ``fce.loose_margin``, by which a criterion on ``loosened`` moves the loose ratio for
    ``loose_threshold_holds``."""
    return {"trials_per_arm": run.hypothesis.trials, "seed": run.seed,
            "changed": list(changed), "loose_margin": run.fce.loose_margin}


def conditions_text(conditions: dict) -> str:
    """:func:`map_conditions` as the sentence's words: "20 trials per arm, seed 0" and,
    where any, "with rig.damage_rate=2.0"."""
    if not conditions:
        return ""
    text = f"{conditions['trials_per_arm']} trials per arm, seed {conditions['seed']}"
    return text + (f", with {', '.join(conditions['changed'])}" if conditions["changed"]
                   else "")


def robustness_maps(run: FceRun, evaluate: Evaluator, mechanisms: list[str],
                    scales: Sequence[float], values: dict[str, list[float]],
                    bisection_steps: int, pairs: list[list[str]], pair_points: int,
                    set_from_thesis: dict[str, ThesisSetting],
                    changed: Sequence[str] = ()) -> RobustnessMaps:
    """The maps of ``run.hypothesis`` over ``mechanisms`` (and the 2-D ``pairs``);
    ``changed``: the settings of ``run`` changed from the shipped configuration, which
    the sentences name with the trials and the seed."""
    rig = run.rig
    h = run.hypothesis.name
    for name in [*mechanisms, *(n for p in pairs for n in p)]:
        check_mechanism(rig, name)

    def check(r: RigConfig) -> None:
        check_rig(r, run.demonstrator, demonstrating=False)

    maps, grids = [], {}
    for name in mechanisms:
        ok, skipped = valid_values(rig, name, grid(rig, name, scales, values), check)
        grids[name] = ok
        maps.append(map_1d(evaluate, h, name, ok, rig_value(rig, name), bisection_steps,
                           skipped))
    tables = []
    for a, b in pairs:
        ga = grids.get(a) or valid_values(rig, a, grid(rig, a, scales, values), check)[0]
        gb = grids.get(b) or valid_values(rig, b, grid(rig, b, scales, values), check)[0]
        tables.append(map_2d(evaluate, h, (a, thin(ga, pair_points, rig_value(rig, a))),
                             (b, thin(gb, pair_points, rig_value(rig, b)))))
    conditions = map_conditions(run, changed)
    sentences = [sentence(m, set_from_thesis.get(m.mechanism), conditions_text(conditions))
                 for m in maps]
    return RobustnessMaps(h, maps, tables, sentences, conditions)

