"""The ``report`` stage: ``reports/fce.md`` and its figures from the FCE results."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from toothpbd.config import as_config
from toothpbd.errors import ConfigError
from toothpbd.io import atomic_directory
from toothpbd.pipeline import paths
from toothpbd.reporting.report import load_results, write_report
from toothpbd.reporting.report_html import write_report_html


def report(cfg: Any) -> list[Path]:
    """Report ``report.hypotheses`` (empty: those of ``params.yaml``, else every result)."""
    c = as_config(cfg)
    names = list(c.report.hypotheses)
    metrics_dir, processed_dir = paths.fce_results(c.paths, c.report.results)
    params = paths.params_file(c.paths)
    if not names and c.report.results == c.paths.files.fce and params.exists():
        # the simulated runs: the hypotheses `dvc repro` ran
        names = list((yaml.safe_load(params.read_text()) or {}).get("hypotheses", []))
    if not names:
        names = sorted(p.stem for p in metrics_dir.glob("*.json"))
    if not names:
        raise ConfigError("report.hypotheses", [], "no hypothesis to report (list them in "
                          f"{params} `hypotheses` or report.hypotheses)")
    results = load_results(metrics_dir, processed_dir, names, c.paths.files.fce_tables)
    with atomic_directory(Path(c.report.out_dir)) as tmp:
        paths_written = write_report(results, tmp)
        paths_written.append(write_report_html(results, tmp, c.viewer.max_points))
    return [Path(c.report.out_dir) / p.name for p in paths_written]
