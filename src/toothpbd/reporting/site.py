"""The viewer's pages written to a directory: one recording, a dataset, an experiment.

``toothpbd view`` resolves its argument to explicit paths (from ``conf/``) and
calls one of :func:`view_demo`, :func:`view_dataset`, :func:`view_experiment`.
Pages link to each other with relative URLs, so a written directory can be moved
or copied and opened offline.

Layout of a written directory::

    <out>/<demo_id>.html                 one recording
    <out>/index.html, <out>/demos/*.html a dataset and its recordings
    <out>/index.html, <out>/trials/*.html an experiment and its trials
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from toothpbd.analysis.params import TransformConfig
from toothpbd.data.params import AlignConfig, RepairConfig, ValidationConfig
from toothpbd.data.recording import list_demos
from toothpbd.errors import DatasetError
from toothpbd.reporting.demo_record import read_record, select_processed
from toothpbd.reporting.indexes import dataset_page, experiment_page, summary_row
from toothpbd.reporting.page import write_page
from toothpbd.reporting.params import ViewerConfig
from toothpbd.reporting.viewer import demo_page

#: columns of an FCE trial's row shown on its page
TRIAL_INFO = ("hypothesis", "arm", "trial", "analysed", "analysis_error", "met", "loosened",
              "extracted", "gum_damage", "root_fracture", "bone_fracture", "slope_ratio",
              "iterations_until_loose", "side_asymmetry", "fy_trend_ratio", "fz_residual_N",
              "clipped_commands")


@dataclass(frozen=True)
class ReadSettings:
    """The settings a recording was read and analysed with (those of ``transform``)."""

    validation: ValidationConfig
    repair: RepairConfig
    align: AlignConfig
    topics: dict[str, str]
    transform: TransformConfig
    viewer: ViewerConfig


@dataclass(frozen=True)
class ProcessedFiles:
    """The processed tables a dataset's (or an experiment's) recordings may be in."""

    samples: Path
    primitives: Path
    changepoints: Path | None
    label: str

    def load(self) -> tuple[pd.DataFrame | None, pd.DataFrame | None, pd.DataFrame | None]:
        def read(p: Path | None):
            return pd.read_parquet(p) if p is not None and p.exists() else None
        return read(self.samples), read(self.primitives), read(self.changepoints)


def _record(demo_dir: Path, s: ReadSettings, tables, label: str, kind: str = "demonstration",
            info: dict | None = None):
    proc = select_processed(*tables, demo_dir.name, label) if tables else None
    return read_record(demo_dir, s.validation, s.repair, s.align, s.topics, s.transform, proc,
                       kind=kind, info=info)


def view_demo(demo_dir: str | Path, s: ReadSettings, out_dir: str | Path,
              processed: ProcessedFiles | None = None) -> Path:
    """Write ``<out_dir>/<demo_id>.html`` for one recording; return its path."""
    demo_dir = Path(demo_dir)
    tables = processed.load() if processed is not None else None
    r = _record(demo_dir, s, tables, processed.label if processed else "")
    return write_page(demo_page(r, s.viewer.max_points), Path(out_dir) / f"{r.demo_id}.html")


def view_dataset(dataset_dir: str | Path, s: ReadSettings, out_dir: str | Path,
                 processed: ProcessedFiles | None = None, metrics: Path | None = None) -> Path:
    """Write the dataset index ``<out_dir>/index.html`` and a page per recording in
    ``<out_dir>/demos/``; return the index's path.

    ``processed`` and ``metrics`` (``metrics/transform.json``) are used when the
    metrics name this dataset; recordings not in the processed tables are analysed
    for their page.
    """
    dataset_dir = Path(dataset_dir)
    demos = list_demos(dataset_dir) if dataset_dir.is_dir() else []
    if not demos:
        raise DatasetError(f"{dataset_dir} holds no demonstration (no sub-directory with a "
                           "setup.yaml)")
    totals = None
    tables = None
    note = "every recording analysed for its page with the transform code and settings"
    if metrics is not None and metrics.exists():
        m = json.loads(metrics.read_text())
        if m.get("dataset") == dataset_dir.name:
            totals = (m.get("qc") or {}).get("totals")
            if processed is not None:
                tables = processed.load()
                note = f"analysed signals from {processed.label} (transform stage)"
    out_dir = Path(out_dir)
    rows = []
    for d in demos:
        r = _record(d, s, tables, processed.label if processed else "")
        href = f"demos/{r.demo_id}.html"
        write_page(demo_page(r, s.viewer.max_points, {"dataset index": "../index.html"}),
                   out_dir / href)
        rows.append(summary_row(r, href))
    return write_page(dataset_page(dataset_dir.name, rows, totals, note), out_dir / "index.html")


def view_experiment(metrics: Path, processed_dir: Path, raw_dir: Path | None,
                    s: ReadSettings, out_dir: str | Path) -> Path:
    """Write an experiment's page ``<out_dir>/index.html`` and a page per recorded trial
    in ``<out_dir>/trials/``; return the page's path.

    Parameters
    ----------
    metrics : path
        ``metrics/fce/<h>.json``.
    processed_dir : path
        ``data/processed/fce/<h>/`` (``trials.parquet``, ``samples.parquet``, …).
    raw_dir : path or None
        The trials' recordings (``data/raw/fce/<h>/``); None: no trial pages.
    """
    if not metrics.exists():
        raise DatasetError(f"{metrics} does not exist: run `reproduce` for this hypothesis "
                           "first")
    m = json.loads(metrics.read_text())
    trials_path = processed_dir / "trials.parquet"
    trials = pd.read_parquet(trials_path) if trials_path.exists() else pd.DataFrame(
        {"trial_id": [], "arm": []})
    out_dir = Path(out_dir)
    hrefs: dict[str, str] = {}
    if raw_dir is not None and raw_dir.is_dir():
        files = ProcessedFiles(processed_dir / "samples.parquet",
                               processed_dir / "primitives.parquet",
                               processed_dir / "changepoints.parquet", str(processed_dir))
        tables = files.load()
        by_id = {str(r["trial_id"]): r for r in trials.to_dict("records")}
        for d in list_demos(raw_dir):
            row = by_id.get(d.name, {})
            info = {k: row[k] for k in TRIAL_INFO if k in row}
            r = _record(d, s, tables, files.label, kind="FCE trial", info=info)
            href = f"trials/{r.demo_id}.html"
            write_page(demo_page(r, s.viewer.max_points, {"experiment": "../index.html"}),
                       out_dir / href)
            hrefs[r.demo_id] = href
    note = f"from {metrics} and {processed_dir}" + (f"; recordings in {raw_dir}"
                                                     if hrefs else "; no recordings found")
    return write_page(experiment_page(m, trials, hrefs, note), out_dir / "index.html")
