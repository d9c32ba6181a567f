"""The ``transform`` stage: the analysis of Ch 4 on a dataset's raw recordings."""

from __future__ import annotations

import math
from typing import Any

from toothpbd.analysis.analyse import analyse_dataset, score_against_truth
from toothpbd.config import as_config, check_config
from toothpbd.data.ingest import ingest_dataset
from toothpbd.data.recording import load_truths
from toothpbd.io import write_json, write_parquet
from toothpbd.pipeline import paths
from toothpbd.reporting.figures import transform_figures


def transform(cfg: Any) -> dict[str, Any]:
    """``transform`` stage: the analysis of Ch 4 on ``data/raw/<dataset>/``.

    Writes the samples, primitives and change points (``paths.files``) under
    ``paths.processed_dir``, the stage's metrics under ``paths.metrics_dir`` and
    the figures under ``plots/transform/``. Everything is computed before
    the first file is written.
    """
    c = as_config(cfg)
    check_config(c)
    dataset_dir = paths.dataset_dir(c.paths, c.dataset.name)
    ingested = ingest_dataset(dataset_dir, c.validation, c.repair, c.align,
                              {"pose": c.topics.pose, "wrench": c.topics.wrench})
    t = c.transform
    result = analyse_dataset(ingested.samples, ingested.setups, t)
    truths = load_truths(dataset_dir)
    features = result.features
    names = features["variables"]
    metrics = {
        "dataset": c.dataset.name,
        "qc": ingested.qc,
        "analysis": {
            "demos": result.qc,
            "excluded": result.excluded,
            "totals": {
                "demos_analysed": len(result.demos),
                "demos_excluded": len(result.excluded),
                "samples_trimmed": sum(q["samples_trimmed"] for q in result.qc.values()),
                "samples_out": len(result.samples),
                "primitives": len(result.primitives),
            },
        },
        "correlation": {
            "variables": names,
            "table": {a: dict(zip(names, row, strict=True))
                      for a, row in zip(names, features["correlation"], strict=True)},
            "table_untrimmed": {a: dict(zip(names, row, strict=True)) for a, row in
                                zip(names, features["correlation_untrimmed"], strict=True)},
            "small_variance": features["small_variance"],
            "groups": features["groups"],
            "representatives": features["representatives"],
            "threshold": t.correlation_threshold,
        },
        "control_variables": result.control,
        "filter": {"tau_s": t.filter_tau_s, "corner_rad_s": 1.0 / t.filter_tau_s,
                   "corner_hz": 1.0 / (2 * math.pi * t.filter_tau_s),
                   "mode": t.filter_mode, "discretisation": "exact zero-order hold"},
        "truth_scores": score_against_truth(result, truths, t) if truths else None,
    }
    transform_figures(result, ingested.samples, t.resample_hz, paths.plots(c.paths, "transform"))
    write_parquet(result.samples, paths.samples(c.paths))
    write_parquet(result.primitives, paths.primitives(c.paths))
    write_parquet(result.changepoints, paths.changepoints(c.paths))
    write_json(metrics, paths.metrics(c.paths, "transform"))
    return metrics
