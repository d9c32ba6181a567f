"""The ``transform`` stage: the analysis of Ch 4 on a dataset's raw recordings."""

from __future__ import annotations

import math
from typing import Any

from toothpbd.analysis.analyse import analyse_dataset, score_against_truth
from toothpbd.config import as_config, check_config
from toothpbd.data.ingest import ingest_dataset
from toothpbd.data.plausibility import check_window
from toothpbd.data.recording import load_truths
from toothpbd.data.validation import apply_strict, errors
from toothpbd.errors import RecordingError
from toothpbd.io import output_set, write_json, write_parquet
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
    span = ingested.samples.groupby("demo_id", sort=True)["t_s"].agg(["min", "max"])
    window = apply_strict(check_window("transform.trim_window_s", t.trim_window_s,
                                       (span["max"] - span["min"]).to_dict(), c.validation),
                          c.validation)
    if errors(window):
        raise RecordingError(window)
    qc = ingested.qc
    qc["warnings"] += [{"file": p.file, "code": p.code, "message": p.message} for p in window]
    qc["totals"]["warnings"] += len(window)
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
    files = [paths.samples(c.paths), paths.primitives(c.paths), paths.changepoints(c.paths),
             paths.metrics(c.paths, "transform")]
    plots = paths.plots(c.paths, "transform")
    with output_set(files, [plots]) as tmp:   # the outputs appear together or not at all
        transform_figures(result, ingested.samples, t.resample_hz, tmp[plots])
        write_parquet(result.samples, tmp[files[0]])
        write_parquet(result.primitives, tmp[files[1]])
        write_parquet(result.changepoints, tmp[files[2]])
        write_json(metrics, tmp[files[3]])
    return metrics
