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
from toothpbd.pipeline import LOG, paths, summary
from toothpbd.pipeline.provenance import write_provenance
from toothpbd.reporting.figures import transform_figures


def transform(cfg: Any) -> dict[str, Any]:
    """``transform`` stage: the analysis of Ch 4 on ``data/raw/<dataset>/``.

    Writes the samples, primitives and change points (``paths.files``) under
    ``paths.processed_dir`` with their provenance, the stage's metrics under
    ``paths.metrics_dir`` (and their flat summary and the demonstrations' slope
    per primitive for DVC) and the figures under ``plots/transform/``; for a dataset
    other than ``params.yaml``'s, all of it under ``paths.runs_root``
    (:func:`toothpbd.pipeline.paths.for_run`). Everything is computed before the
    first file is written.
    """
    c = as_config(cfg)
    check_config(c)
    out = paths.for_run(c.paths, c.dataset.name)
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
                # the aligned rows of the excluded demonstrations, in qc.totals.rows_out
                "rows_excluded": sum(ingested.qc["demos"][d]["rows_out"]
                                     for d in result.excluded),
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
    flat = summary.transform_summary(metrics)
    files = [paths.samples(out), paths.primitives(out), paths.changepoints(out),
             paths.provenance(out.processed_dir, out), paths.metrics(out, "transform"),
             paths.summary(out, "transform"), paths.series(out, "transform_slope"),
             paths.plots_index(out, "transform")]
    plots = paths.plots(out, "transform")
    with output_set(files, [plots]) as tmp:   # the outputs appear together or not at all
        written = transform_figures(result, ingested.samples, t.resample_hz, tmp[plots],
                                    tmp[files[7]], plots.name)
        write_parquet(result.samples, tmp[files[0]])
        write_parquet(result.primitives, tmp[files[1]])
        write_parquet(result.changepoints, tmp[files[2]])
        write_provenance(tmp[files[3]], c.dataset.name)
        write_json(metrics, tmp[files[4]])
        summary.write_summary(flat, tmp[files[5]])
        summary.write_series(summary.slope_series(summary.demo_slopes(result.primitives),
                                                  "tx_slope_Nm_per_rad"), tmp[files[6]])
    LOG.info("transform: %s: %d demonstrations (%d excluded%s), %d samples out, %d rows "
             "dropped, %d samples trimmed, %d primitives, r(F_y, T_x) = %s -> %s/, "
             "%s, %d figures in %s/ (index %s)%s", c.dataset.name, flat["demos"],
             flat["demos_excluded"],
             f", their {flat['rows_excluded']} rows" if flat["rows_excluded"] else "",
             flat["samples_out"], flat["rows_dropped"], flat["samples_trimmed"],
             flat["primitives"], flat["r_fy_tx"], out.processed_dir,
             paths.metrics(out, "transform"), len(written), plots,
             paths.plots_index(out, "transform"), paths.scope_note(c.paths, out, c.dataset.name))
    return metrics
