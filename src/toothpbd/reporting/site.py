"""The viewer's pages written to a directory: one recording, a dataset, an experiment.

``toothpbd view`` resolves its argument to explicit paths (from ``conf/``) and
calls one of :func:`view_demo`, :func:`view_trial`, :func:`view_dataset`,
:func:`view_experiment`, :func:`view_experiments`.
Pages link to each other with relative URLs, so a written directory can be moved
or copied and opened offline.

Layout of a written directory::

    <out>/<demo_id>.html                 one recording
    <out>/index.html, <out>/demos/*.html a dataset and its recordings
    <out>/index.html, <out>/trials/*.html an experiment and its trials
    <out>/index.html, <out>/<h>/...       every experiment of a metrics directory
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
from toothpbd.reporting.indexes import (
    dataset_page,
    experiment_page,
    experiments_page,
    summary_row,
)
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
    trials_file: str   # an experiment's trial table in its processed directory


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


def _transform_outputs(dataset: str, processed: ProcessedFiles | None, metrics: Path | None
                       ) -> tuple[tuple | None, dict]:
    """The processed tables and ``metrics/transform.json`` if these are of ``dataset``
    (the metrics name the dataset they were computed on); else (None, {})."""
    if metrics is None or not metrics.exists():
        return None, {}
    m = json.loads(metrics.read_text())
    if m.get("dataset") != dataset:
        return None, {}
    return (processed.load() if processed is not None else None), m


def view_demo(demo_dir: str | Path, s: ReadSettings, out_dir: str | Path,
              processed: ProcessedFiles | None = None, metrics: Path | None = None) -> Path:
    """Write ``<out_dir>/<demo_id>.html`` for one recording; return its path.

    ``processed`` (the ``transform`` stage's tables) is used when ``metrics``
    (``metrics/transform.json``) names the recording's dataset and the tables hold it.
    """
    demo_dir = Path(demo_dir)
    tables, _ = _transform_outputs(demo_dir.resolve().parent.name, processed, metrics)
    r = _record(demo_dir, s, tables, processed.label if processed else "")
    return write_page(demo_page(r, s.viewer.max_points), Path(out_dir) / f"{r.demo_id}.html")


def view_dataset(dataset_dir: str | Path, s: ReadSettings, out_dir: str | Path,
                 processed: ProcessedFiles | None = None, metrics: Path | None = None) -> Path:
    """Write the dataset index ``<out_dir>/index.html`` and a page per recording in
    ``<out_dir>/demos/``; return the index's path.

    ``processed`` and ``metrics`` (``metrics/transform.json``) are used when the
    metrics name this dataset; recordings not in the processed tables are analysed
    for their page. A recording the stage excluded (``transform.exclude_bad_demos``)
    says why in its row's warnings.
    """
    dataset_dir = Path(dataset_dir)
    demos = list_demos(dataset_dir) if dataset_dir.is_dir() else []
    if not demos:
        raise DatasetError(f"{dataset_dir} holds no demonstration (no sub-directory with a "
                           "setup.yaml)")
    tables, m = _transform_outputs(dataset_dir.resolve().name, processed, metrics)
    totals = (m.get("qc") or {}).get("totals")
    excluded = (m.get("analysis") or {}).get("excluded") or {}
    held = tables is not None and tables[0] is not None
    note = (f"analysed signals from {processed.label} (transform stage)" if held else
            "every recording analysed for its page with the transform code and settings")
    out_dir = Path(out_dir)
    rows = []
    for d in demos:
        r = _record(d, s, tables, processed.label if processed else "")
        href = f"demos/{r.demo_id}.html"
        write_page(demo_page(r, s.viewer.max_points, {"dataset index": "../index.html"}),
                   out_dir / href)
        row = summary_row(r, href)
        if r.demo_id in excluded:
            row["warnings"] = "; ".join(x for x in (
                f"excluded by transform: {excluded[r.demo_id]}", row["warnings"]) if x)
        rows.append(row)
    return write_page(dataset_page(dataset_dir.name, rows, totals, note), out_dir / "index.html")


def _trials(processed_dir: Path, s: ReadSettings) -> pd.DataFrame:
    path = processed_dir / s.trials_file
    return pd.read_parquet(path) if path.exists() else pd.DataFrame({"trial_id": [], "arm": []})


def _trial_page(trial_dir: Path, trials: pd.DataFrame, s: ReadSettings, out: Path,
                links: dict[str, str]) -> Path:
    """An FCE trial's page. ``reproduce`` keeps the samples of a few trials only and no
    change-point table, so every trial is analysed for its page, as ``reproduce`` did."""
    row = next((r for r in trials.to_dict("records") if str(r["trial_id"]) == trial_dir.name),
               {})
    info = {k: row[k] for k in TRIAL_INFO if k in row}
    r = _record(trial_dir, s, None, "", kind="FCE trial", info=info)
    return write_page(demo_page(r, s.viewer.max_points, links), out)


def view_trial(trial_dir: str | Path, processed_dir: Path, s: ReadSettings,
               out_dir: str | Path) -> Path:
    """Write ``<out_dir>/<trial_id>.html`` for one FCE trial's recording, with its row of
    ``<processed_dir>/trials.parquet``; return its path."""
    trial_dir = Path(trial_dir)
    return _trial_page(trial_dir, _trials(processed_dir, s), s,
                       Path(out_dir) / f"{trial_dir.name}.html", {})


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
    trials = _trials(processed_dir, s)
    out_dir = Path(out_dir)
    hrefs: dict[str, str] = {}
    if raw_dir is not None and raw_dir.is_dir():
        for d in list_demos(raw_dir):
            href = f"trials/{d.name}.html"
            _trial_page(d, trials, s, out_dir / href, {"experiment": "../index.html"})
            hrefs[d.name] = href
    note = f"from {metrics} and {processed_dir}" + (f"; recordings in {raw_dir}"
                                                     if hrefs else "; no recordings found")
    return write_page(experiment_page(m, trials, hrefs, note), out_dir / "index.html")


def view_experiments(runs: dict[str, tuple[Path, Path, Path | None]], s: ReadSettings,
                     out_dir: str | Path, note: str = "") -> Path:
    """Write every experiment of ``runs`` (name → metrics file, processed directory,
    recordings) under ``<out_dir>/<name>/`` and an index of them in
    ``<out_dir>/index.html``; return the index's path."""
    out_dir = Path(out_dir)
    metrics, hrefs = {}, {}
    for name, (m, processed, raw) in runs.items():
        view_experiment(m, processed, raw, s, out_dir / name)
        metrics[name] = json.loads(m.read_text())
        hrefs[name] = f"{name}/index.html"
    return write_page(experiments_page(metrics, hrefs, note), out_dir / "index.html")
