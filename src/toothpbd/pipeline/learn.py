"""The ``learn_gmr`` stage: policy, reaction model and detector from the processed data."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from toothpbd.config import as_config, check_config
from toothpbd.data.recording import load_truths
from toothpbd.io import output_set, write_json
from toothpbd.learning.comparison import compare_dmp_gmr
from toothpbd.learning.detector import (
    calibrate_detector,
    learn_thesis_detector,
    push_segments,
    robot_view,
    score_detector,
    split_demos,
    watched_pushes,
)
from toothpbd.learning.gmr import ModelError, save_model
from toothpbd.learning.params import LearnConfig
from toothpbd.learning.policy import PolicyModel, learn_policy
from toothpbd.learning.reaction import ReactionModel, learn_reaction
from toothpbd.learning.segments import primitive_segments
from toothpbd.pipeline import LOG, paths, summary
from toothpbd.pipeline.provenance import check_provenance, write_provenance
from toothpbd.reporting.figures import learn_figures


def learn_gmr(cfg: Any) -> dict[str, Any]:
    """Fit, per jaw and side, the policy and the reaction model; the detector; the DMPs.

    Writes the models (npz + JSON, with the normalisation ranges) under
    ``paths.models_dir``, the stage's metrics and ``plots/learn/``. The truth
    sidecar, where it exists, is read only to score the detector on held-out
    demonstrations. Processed data of another dataset than ``dataset`` is an
    error naming both.
    """
    c = as_config(cfg)
    check_config(c)
    out_paths = paths.for_run(c.paths, c.dataset.name)
    check_provenance(out_paths.processed_dir, out_paths, c.dataset.name, "the processed data",
                     f"run transform dataset={c.dataset.name} first")
    samples = pd.read_parquet(paths.samples(out_paths))
    prims = pd.read_parquet(paths.primitives(out_paths))
    seeds = model_seeds(c.seed)
    models: dict[str, tuple[dict, dict]] = {}
    metrics: dict[str, Any] = {"policy": {}, "reaction": {}, "detector": None,
                               "dmp_vs_gmr": {}}
    policies, reactions, examples = {}, {}, {}
    for (jaw, side), fit in side_models(samples, prims, c.learn, c.seed).items():
        pol, m_pol, rea, m_rea, segs = (fit.policy, fit.policy_fit, fit.reaction,
                                        fit.reaction_fit, fit.segments)
        policies[(jaw, side)] = (pol, segs)
        reactions[(jaw, side)] = (rea, segs)
        models[f"policy_{jaw}_{side}"] = (pol.gmm.to_arrays(), pol.meta() | {"fit": m_pol})
        models[f"reaction_{jaw}_{side}"] = (rea.gmm.to_arrays(), rea.meta() | {"fit": m_rea})
        metrics["policy"][f"{jaw}_{side}"] = m_pol
        metrics["reaction"][f"{jaw}_{side}"] = m_rea | {"rules": rea.rules}
        m_cmp, examples[(jaw, side)] = compare_dmp_gmr(pol, segs)
        metrics["dmp_vs_gmr"][f"{jaw}_{side}"] = m_cmp

    metrics["detector"], models["detector"], thesis, test_segs = _detectors(
        c, samples, prims, seeds[2])
    if thesis is not None:
        models["detector_thesis"] = (thesis.gmm.to_arrays(), thesis.meta() | {
            "fit": metrics["detector"]["thesis"]["fit"]})
    out = paths.models(out_paths)
    plots = paths.plots(out_paths, "learn")
    flat = summary.learn_summary(metrics)
    files = [paths.metrics(out_paths, "learn"), paths.summary(out_paths, "learn")]
    with output_set(files, [out, plots]) as tmp:   # together or not at all
        written = learn_figures(policies, reactions, thesis, test_segs, examples, tmp[plots])
        for name, (arrays, meta) in models.items():
            save_model(arrays, meta, tmp[out] / name)
        write_provenance(paths.provenance(tmp[out], out_paths), c.dataset.name)
        write_json(metrics, tmp[files[0]])
        summary.write_summary(flat, tmp[files[1]])
    LOG.info("learn_gmr: %s: %d models (%s) -> %s/, detector held out: precision %s, "
             "recall %s -> %s, %d figures in %s/%s", c.dataset.name, len(models),
             ", ".join(sorted(models)), out, flat["detector_precision"],
             flat["detector_recall"], files[0], len(written), plots,
             paths.scope_note(c.paths, out_paths, c.dataset.name))
    return metrics


def model_seeds(seed: int) -> list[int]:
    """The seeds of ``learn_gmr``, drawn from ``seed``: [0] the policies' EM, [1] the
    reaction models', [2] the thesis's detector's."""
    rng = np.random.default_rng(seed)
    return [int(s) for s in rng.integers(0, 2**31 - 1, size=16)]


@dataclass(frozen=True)
class SideModels:
    """The policy and the reaction model of one jaw and side, with their fit metrics and
    the primitives they were learned from."""

    policy: PolicyModel
    policy_fit: dict
    reaction: ReactionModel
    reaction_fit: dict
    segments: list


def side_models(samples: pd.DataFrame, prims: pd.DataFrame, lc: LearnConfig, seed: int,
                jaws: tuple[str, ...] | None = None) -> dict[tuple[str, str], SideModels]:
    """Per (jaw, side) of ``prims`` (of ``jaws``; default every one), sorted, the models
    ``learn_gmr`` learns with the seeds of :func:`model_seeds` of ``seed``."""
    seeds = model_seeds(seed)
    out = {}
    for (jaw, side), g in prims.groupby(["jaw", "side"], sort=True):
        if jaws is not None and jaw not in jaws:
            continue
        segs = list(primitive_segments(samples, g))
        pol, m_pol = learn_policy(jaw, side, segs, lc, seeds[0])
        rea, m_rea = learn_reaction(jaw, side, segs, prims[prims["jaw"] == jaw], lc, seeds[1])
        out[(jaw, side)] = SideModels(pol, m_pol, rea, m_rea, segs)
    return out


def _detectors(c, samples: pd.DataFrame, prims: pd.DataFrame, seed: int):
    """The ultimate-strength detector and the thesis's, on the signals a robot sees.

    Both read :func:`robot_view` of the samples (the causal filter of
    ``transform``), watch the lingual pushes after the bone phase
    (:func:`watched_pushes`) and are scored on the held-out demonstrations
    against the truth sidecar, where there is one. Returns the metrics, the
    detector's model file (arrays, metadata), the thesis's detector (None if it
    cannot be trained) and the held-out pushes.
    """
    lc, t = c.learn, c.transform
    view = robot_view(samples, t.filter_tau_s, t.resample_hz, t.filter_mode == "zero_phase")
    pushes = watched_pushes(prims, samples)
    train, test = split_demos(prims, lc.detector_train_fraction)
    det = calibrate_detector(lc, t.filter_tau_s, t.resample_hz)
    try:
        thesis, m_thesis = learn_thesis_detector(
            primitive_segments(view, pushes[pushes.demo_id.isin(train)]), lc, seed,
            t.resample_hz)
    except ModelError as exc:  # too few ultimate-strength examples: recorded, not fatal
        thesis, m_thesis = None, {"error": str(exc)}
    test_segs = list(push_segments(view, pushes[pushes.demo_id.isin(test)]))
    truths = load_truths(paths.dataset_dir(c.paths, c.dataset.name))
    scored = bool(truths) and bool(test)
    m = {"detector": det.meta(), "train_demos": train, "test_demos": test,
         "pushes_watched": len(pushes),
         "held_out": score_detector(det, test_segs, truths, lc.detector_tolerance_s)
         if scored else None,
         "thesis": {"fit": m_thesis, "model": thesis.meta() if thesis else None,
                    "held_out": score_detector(thesis, test_segs, truths,
                                               lc.detector_tolerance_s)
                    if scored and thesis is not None else None}}
    return m, ({}, det.meta()), thesis, test_segs
