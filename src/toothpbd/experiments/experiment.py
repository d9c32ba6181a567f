"""One hypothesis's Factor-Controlled Experiment (Ch 3, Sec 7-2, 7-3, 8-2), end to end.

The hypothesis is checked, every trial is run, recorded and analysed
(:mod:`toothpbd.experiments.trials`), and the verdict comes from
:mod:`toothpbd.experiments.verdict`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from toothpbd.data.ingest import ingest_dataset
from toothpbd.data.recording import SETUP_FILE, read_setup
from toothpbd.errors import DatasetError, RecordingError
from toothpbd.experiments.control_node import policy_shapes
from toothpbd.experiments.hypothesis import arm_policies, shape_key
from toothpbd.experiments.measures import BOOL_MEASURES, OBSERVATIONS, observation_problems
from toothpbd.experiments.params import FceRun, alpha_of
from toothpbd.experiments.stats import censored_median
from toothpbd.experiments.trials import (
    _analyse_job,
    recorded_trials,
    run_batched,
    run_trials,
    teeth,
)
from toothpbd.experiments.verdict import (
    evaluate,
    evaluate_continuous,
    evaluate_thesis,
    loose_sensitivity,
)


@dataclass
class Experiment:
    """Everything one hypothesis produced: the trial table, logs, analysis, verdict."""

    trials: pd.DataFrame
    commands: pd.DataFrame
    node: pd.DataFrame
    samples: pd.DataFrame
    primitives: pd.DataFrame
    metrics: dict



def in_memory(cfg: FceRun) -> FceRun:
    """``cfg`` with the robot's recordings analysed in memory, not written
    (``fce.keep_recordings`` false): for runs whose recordings no one reads (robustness
    maps, the planner's simulations), whose results are the same."""
    return dataclasses.replace(cfg, fce=dataclasses.replace(cfg.fce, keep_recordings=False))


def run_experiment(cfg: FceRun, models_dir: str | Path, raw_dir: Path) -> Experiment:
    """Run hypothesis ``cfg.hypothesis``: trials, recordings into ``raw_dir``, analysis, test.

    The hypothesis is checked (:func:`arm_policies`) before any trial runs. The
    trials are run in batches of up to ``batch_size`` (``execution.fce_batch_size``), the
    robots and the rig stepped together, each trial then recorded and analysed; the
    batches are split over ``n_jobs`` processes (``execution.n_jobs``). A trial's result
    does not depend on its batch; ``batch_size`` 1 runs the per-trial reference path.
    The recordings are not flushed to disk one by one (:func:`write_recordings`):
    ``raw_dir`` is flushed by whoever publishes it (the stage's output set).
    """
    h = cfg.hypothesis
    policies = arm_policies(cfg)
    alpha = alpha_of(h, cfg.fce)
    raw_dir = Path(raw_dir)
    if cfg.fce.recordings is not None:
        # a lab's own FCE runs: analyse the recordings, run nothing
        policy_of = {a.name: p for a, p in zip(h.arms, policies, strict=True)}
        found = recorded_trials(raw_dir, h)
        # every problem of every recording at once, before any analysis: the
        # observations of every setup.yaml that parses, and what ingest finds
        problems = []
        for tid, _, _ in found:
            setup, _ = read_setup(raw_dir / tid / SETUP_FILE)
            if setup is not None:
                problems += observation_problems(str(raw_dir / tid / SETUP_FILE), setup.extra)
        try:
            ingest_dataset(raw_dir, cfg.validation, cfg.repair, cfg.align,
                           {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench},
                           only=[f[0] for f in found])
        except RecordingError as exc:
            problems = exc.problems + problems
        if problems:
            raise RecordingError(problems)
        jobs = [(tid, arm, k, policy_of[arm], cfg, raw_dir) for tid, arm, k in found]
        results = run_trials(jobs, cfg.n_jobs, _analyse_job)
    else:
        shapes = {p.shape: policy_shapes(models_dir, p.shape, shape_key(h, i))
                  for i, p in enumerate(policies)}
        jobs = []
        for i, (arm, policy) in enumerate(zip(h.arms, policies, strict=True)):
            for k, (params, seed) in enumerate(teeth(cfg, policy, i)):
                jobs.append((f"{arm.name}_{k:02d}", arm.name, k, params, policy, cfg,
                             shapes[policy.shape], seed, raw_dir))
        results = run_batched(jobs, cfg.batch_size, cfg.n_jobs)
    trials = pd.DataFrame([r["row"] for r in results])
    for col in ("met", *BOOL_MEASURES):
        if col not in trials:
            trials[col] = None
    for col in OBSERVATIONS:
        trials[col] = trials[col].fillna(False).astype(bool)
    # outcomes that may be not measured: nullable (a missing value is not a "no")
    for col in ("met", *(m for m in BOOL_MEASURES if m not in OBSERVATIONS)):
        trials[col] = trials[col].astype("boolean")
    # an observation is measured in every trial; a measure of the recording only if analysed
    observation = h.criterion.measure in OBSERVATIONS
    trials["measured"] = trials["met"].notna() & (observation | trials["analysed"])
    analysed = trials[trials["measured"]]
    without_pair = None
    if len(h.arms) == 2 and h.paired:
        ok = analysed.groupby("trial")["arm"].nunique()
        paired = analysed["trial"].isin(ok[ok == 2].index)
        # a trial whose partner is missing or was not measured is left out of the test
        without_pair = sorted(analysed.loc[~paired, "trial_id"].tolist())
        analysed = analysed[paired]
    if analysed.empty or any((analysed["arm"] == a.name).sum() == 0 for a in h.arms):
        failed = trials[~trials["analysed"]]
        reasons = "; ".join(f"{r.trial_id}: {r.analysis_error.splitlines()[-1].strip()}"
                            for r in failed.head(3).itertuples())
        unmeasured = int((~trials["measured"]).sum())
        hint = ""
        if unmeasured > len(failed) and h.criterion.measure in (
                "loosened", "slope_ratio", "iterations_until_loose"):
            # analysed, yet the slope ratio had too few elastic-slope estimates
            prims = sorted({p.max_primitives for p in policies})
            hint = (f"; the slope ratio needs a loading slope of the first excursion of "
                    f"fce.slope_side={cfg.fce.slope_side!r} and at least 3 elastic-slope "
                    f"estimates of that side in a trial: trials of at most "
                    f"{'/'.join(map(str, prims))} primitives (max_primitives) may give too "
                    "few; give the arms more primitives")
        raise DatasetError(f"hypothesis {h.name}: no trial of some arm could be analysed "
                           f"and measured ({len(failed)} of {len(trials)} not analysed"
                           f"{'; ' + reasons if reasons else ''}; {unmeasured} without "
                           f"{h.criterion.measure!r} measured{hint})")
    result = evaluate(h, analysed, alpha)
    continuous = evaluate_continuous(h, trials[trials["analysed"]], alpha, cfg.fce)
    summary = {}
    for arm, policy in zip(h.arms, policies, strict=True):
        t = trials[trials["arm"] == arm.name]
        a_ok = t[t["analysed"]]
        measured = t[t["measured"]]
        summary[arm.name] = {
            "policy": dict(arm.policy), "trials": len(t), "analysed": len(a_ok),
            "not_analysed": int(len(t) - len(a_ok)),
            "not_measured": int(len(t) - len(measured)),
            "met": int(measured["met"].sum()),
            # observations of every trial, analysed or not; measures of the analysed ones
            **{k: int(t[k].sum()) for k in OBSERVATIONS},
            **{k: int(a_ok[k].fillna(False).sum()) for k in BOOL_MEASURES
               if k not in OBSERVATIONS},
            # of the teeth that loosened; and over every tooth whose slope was measured,
            # those that did not censored at their last primitive
            "iterations_until_loose_median": _median(a_ok, "iterations_until_loose"),
            **_loose_by(a_ok),
            "slope_ratio_median": _median(a_ok, "slope_ratio"),
            "fy_trend_ratio_median": _median(a_ok, "fy_trend_ratio"),
            "fz_trend_N_median": _median(a_ok, "fz_trend_N"),
            "fz_residual_N_median": _median(a_ok, "fz_residual_N"),
            "clipped_commands": (int(t["clipped_commands"].sum())
                                 if cfg.fce.recordings is None else None),
            "fz_mode": policy.fz_mode,
        }
    counted = ("rows_read_pose", "rows_read_wrench", "rows_dropped_duplicate", "values_filled",
               "rows_inserted", "rows_dropped_unaligned", "rows_aligned", "samples_trimmed",
               "samples_out")
    qc = {k: int(trials[k].fillna(0).sum()) for k in counted if k in trials}
    qc["trials_not_analysed"] = int((~trials["analysed"]).sum())
    qc["trials_not_measured"] = int((~trials["measured"]).sum())
    metrics = {
        "hypothesis": h.name, "statement": h.statement, "section": h.section,
        "qc": qc,
        "factor": h.factor, "criterion": dataclasses.asdict(h.criterion),
        "prediction": h.prediction, "p0": h.p0 if len(h.arms) == 1 else None,
        "min_effect": h.min_effect, "paired": h.paired,
        # a lab's recordings: as many as there are (each arm's count is in "arms")
        "trials_per_arm": (h.trials if cfg.fce.recordings is None
                           else _common({a: s["trials"] for a, s in summary.items()})),
        "alpha": alpha, "loose_slope_ratio": cfg.fce.loose_slope_ratio,
        "arms": summary, "test": result.to_dict(), "verdict": result.verdict,
        "continuous": continuous.to_dict() if continuous is not None else None,
        # the verdict with the loose ratio moved by the slope ratio's own error
        "loose_threshold": loose_sensitivity(h, analysed, alpha, cfg.fce.loose_slope_ratio,
                                             cfg.fce.loose_margin),
        "thesis": dataclasses.asdict(h.thesis) | {"test": evaluate_thesis(h, alpha)},
        "depends_on": list(h.depends_on),
        "pairs_used": int(len(analysed) // 2) if len(h.arms) == 2 and h.paired else None,
        "trials_without_pair": without_pair,
    }
    if cfg.fce.recordings is None:
        commands = pd.concat([r["commands"] for r in results], ignore_index=True)
        node = pd.concat([r["node"] for r in results], ignore_index=True)
        actual = pd.concat([r["actual"] for r in results], ignore_index=True)
        commands = pd.merge_asof(commands.sort_values("t_s"), actual.sort_values("t_s"),
                                 on="t_s", by="trial_id", direction="nearest")
        commands = commands.sort_values(["trial_id", "t_s"], kind="stable")
        commands = commands.reset_index(drop=True)
    else:   # a lab's runs come without the simulated robot's command log
        commands = pd.DataFrame(columns=["trial_id", "t_s", "theta_ref_rad", "fz_ref_N",
                                         "theta_rad", "phase"])
        node = pd.DataFrame(columns=["trial_id", "index", "side", "goal_rad"])
    kept = [r["samples"] for r in results if r["samples"] is not None]
    prims = [r["primitives"] for r in results if r["primitives"] is not None]
    samples = pd.concat(kept, ignore_index=True) if kept else pd.DataFrame()
    prims_all = pd.concat(prims, ignore_index=True) if prims else pd.DataFrame()
    return Experiment(trials, commands, node, samples, prims_all, metrics)



def _common(counts: dict[str, int]) -> int | None:
    """The count every arm has, or None if the arms' counts differ."""
    values = set(counts.values())
    return values.pop() if len(values) == 1 else None


def _loose_by(analysed: pd.DataFrame) -> dict[str, Any]:
    """When the ``analysed`` trials' teeth got loose, of those whose ``loosened`` was
    measured: how many loosened (``iterations_until_loose`` measured; a tooth that came
    out whole at its last primitive), how many did not within their primitives
    (censored there; one whose root or bone broke ended its trial so), and the
    Kaplan–Meier median primitive (:func:`~toothpbd.experiments.stats.censored_median`;
    None while the estimate stays above one half)."""
    keys = ("iterations_until_loose_reached", "iterations_until_loose_not_reached",
            "iterations_until_loose_km_median")
    if "iterations_until_loose" not in analysed or "primitives" not in analysed:
        return dict.fromkeys(keys)
    measured = analysed["loosened"].notna().to_numpy()
    it = analysed["iterations_until_loose"].to_numpy(dtype=float)[measured]
    last = analysed["primitives"].to_numpy(dtype=float)[measured]
    reached = np.isfinite(it)
    times = np.where(reached, it, last)
    return dict(zip(keys, (int(reached.sum()), int((~reached).sum()),
                           censored_median(times, reached)), strict=True))


def _median(df: pd.DataFrame, col: str) -> float | None:
    if col not in df:
        return None
    v = df[col].to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if len(v) else None

