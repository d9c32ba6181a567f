"""The statistics of a hypothesis: which test, on which counts (Sec 3-1-2, 8-2-3), and the
effect on the number its criterion thresholds."""

from __future__ import annotations

import numpy as np
import pandas as pd

from toothpbd.errors import ConfigError
from toothpbd.experiments.measures import continuous_criterion, observed, seen_loose
from toothpbd.experiments.params import FceConfig, HypothesisConfig
from toothpbd.experiments.stats import ShiftResult, TestResult, one_arm, paired, shift, unpaired


def chosen_test(h: HypothesisConfig) -> str:
    """The test a hypothesis uses (``auto``: binomial, exact McNemar or Boschloo)."""
    if h.test != "auto":
        return h.test
    if len(h.arms) == 1:
        return "binomial"
    return "mcnemar" if h.paired else "boschloo"



def evaluate_thesis(h: HypothesisConfig, alpha: float) -> dict | None:
    """The hypothesis's test on the thesis's own counts (``thesis.counts``), or None.

    The counts are unpaired (the thesis reports no pairs): two arms are compared by
    the hypothesis's own unpaired test (``test: fisher`` or ``boschloo``), by
    Boschloo's where its test is paired (McNemar) or ``auto``."""
    counts = [list(c) for c in h.thesis.counts]
    if not counts:
        return None
    if len(counts) != len(h.arms) or any(len(c) != 2 or not 0 <= c[0] <= c[1] or c[1] < 1
                                         for c in counts):
        raise ConfigError("hypothesis.thesis.counts", counts,
                          f"needs one [met, trials] pair per arm ({len(h.arms)}), "
                          "0 <= met <= trials, trials >= 1")
    if len(counts) == 1:
        r = one_arm(counts[0][0], counts[0][1], h.p0, h.prediction, alpha)
    else:
        (kc, nc), (kt, nt) = counts
        test = chosen_test(h)
        r = unpaired(kc, nc, kt, nt, h.prediction, alpha, h.min_effect,
                     test if test in ("fisher", "boschloo") else "boschloo")
    return r.to_dict()



def evaluate(h: HypothesisConfig, trials: pd.DataFrame, alpha: float) -> TestResult:
    """The test result of ``h`` on the per-trial table (column ``met``)."""
    test = chosen_test(h)
    names = [a.name for a in h.arms]
    if test == "binomial":
        met = trials.loc[trials["arm"] == names[0], "met"].to_numpy(dtype=bool)
        return one_arm(int(met.sum()), len(met), h.p0, h.prediction, alpha)
    c = trials[trials["arm"] == names[0]].sort_values("trial")["met"].to_numpy(dtype=bool)
    t = trials[trials["arm"] == names[1]].sort_values("trial")["met"].to_numpy(dtype=bool)
    if test == "mcnemar":
        return paired(c, t, h.prediction, alpha, h.min_effect)
    return unpaired(int(c.sum()), len(c), int(t.sum()), len(t), h.prediction, alpha,
                    h.min_effect, test)



def loose_sensitivity(h: HypothesisConfig, trials: pd.DataFrame, alpha: float,
                      ratio: float, margin: float) -> dict | None:
    """The verdict of a criterion on ``loosened`` with the loose ratio moved by
    ``margin`` either way, on the same measured ``trials`` (columns ``met``,
    ``slope_ratio`` and the observations): how much the verdict rests on teeth whose
    slope ratio lies within the slope ratio's own error (``fce.loose_margin``) of the
    loose ratio. A tooth the observations decide (out whole: loose; root or bone broken:
    not) keeps its outcome. None for another criterion or a margin of 0.

    Returns
    -------
    dict
        ``margin``; ``near``: per arm, the teeth the slope ratio decides within
        ``margin`` of ``ratio``; ``verdicts``: the verdict at ``ratio − margin`` and at
        ``ratio + margin`` (``low``, ``high``, with the ratios ``low_ratio``,
        ``high_ratio``); ``holds``: whether both equal the verdict at ``ratio``.
    """
    if h.criterion.measure != "loosened" or margin <= 0:
        return None
    decided = pd.Series([seen_loose(observed(r)) for r in trials.to_dict("records")],
                        index=trials.index, dtype=object)
    by_ratio = decided.isna()
    slope = trials["slope_ratio"].astype(float)
    near = by_ratio & ((slope - ratio).abs() <= margin)
    out: dict = {"margin": margin,
                 "near": {a.name: int((near & (trials["arm"] == a.name)).sum())
                          for a in h.arms}}
    here = evaluate(h, trials, alpha).verdict
    verdicts = {}
    for side, r in (("low", ratio - margin), ("high", ratio + margin)):
        moved = trials.copy()
        moved["met"] = [bool(d) if d is not None else bool(v <= r)
                        for d, v in zip(decided, slope, strict=True)]
        verdicts[side] = evaluate(h, moved, alpha).verdict
        verdicts[f"{side}_ratio"] = round(r, 12)
    out["verdicts"] = verdicts
    out["holds"] = verdicts["low"] == here == verdicts["high"]
    return out


def effect_direction(op: str, prediction: str) -> str:
    """Where the prediction puts the number: a criterion met by small values (``<=``,
    ``<``) met more often (``above``) means smaller numbers (``less``)."""
    small = op in ("<=", "<")
    return "less" if small == (prediction == "above") else "greater"


def evaluate_continuous(h: HypothesisConfig, trials: pd.DataFrame, alpha: float,
                        fce: FceConfig) -> ShiftResult | None:
    """The effect on the number behind the criterion (:func:`~toothpbd.experiments.stats.shift`),
    on the trials (pairs) where it was measured; None for an observation.

    One arm: against the criterion's threshold; two paired arms: the differences of
    the pairs measured in both arms; two independent arms: the two samples.
    """
    spec = continuous_criterion(h.criterion, fce)
    if spec is None:
        return None
    measure, op, threshold = spec
    direction = effect_direction(op, h.prediction)
    names = [a.name for a in h.arms]
    ok = trials[np.isfinite(trials[measure].to_numpy(dtype=float))]
    if len(names) == 1:
        v = ok.loc[ok["arm"] == names[0], measure].to_numpy(dtype=float)
        return shift(measure, direction, alpha, values=v, reference=threshold)
    by = {a: ok[ok["arm"] == a].set_index("trial")[measure] for a in names}
    if h.paired:
        common = sorted(set(by[names[0]].index) & set(by[names[1]].index))
        return shift(measure, direction, alpha, control=by[names[0]].loc[common].to_numpy(float),
                     treatment=by[names[1]].loc[common].to_numpy(float), paired_arms=True)
    return shift(measure, direction, alpha, control=by[names[0]].to_numpy(float),
                 treatment=by[names[1]].to_numpy(float))
