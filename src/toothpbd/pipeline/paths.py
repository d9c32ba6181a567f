"""Every path a stage reads or writes, from ``paths:`` of the configuration.

``dvc.yaml`` reads the same group (``vars: conf/config.yaml:paths``) for its
``deps`` and ``outs``, so a file is named in one place: ``conf/config.yaml``.
"""

from __future__ import annotations

from pathlib import Path

from toothpbd.config.schema import PathsConfig


def dataset_dir(p: PathsConfig, name: str) -> Path:
    """``<raw_root>/<name>/``: a dataset's raw recordings."""
    return Path(p.raw_root) / name


def samples(p: PathsConfig) -> Path:
    return Path(p.processed_dir) / p.files.samples


def primitives(p: PathsConfig) -> Path:
    return Path(p.processed_dir) / p.files.primitives


def changepoints(p: PathsConfig) -> Path:
    return Path(p.processed_dir) / p.files.changepoints


def simulation_dir(p: PathsConfig) -> Path:
    return Path(p.processed_dir) / p.files.simulation


def metrics(p: PathsConfig, stage: str) -> Path:
    """``<metrics_dir>/<file>`` of ``stage`` (``transform``, ``learn`` or ``simulate``)."""
    return Path(p.metrics_dir) / getattr(p.files, f"{stage}_metrics")


def plots(p: PathsConfig, stage: str) -> Path:
    """``<plots_dir>/<stage>/``: a stage's figures."""
    return Path(p.plots_dir) / stage


def models(p: PathsConfig) -> Path:
    return Path(p.models_dir)


def fce(p: PathsConfig, hypothesis: str, lab: bool = False) -> tuple[Path, Path, Path]:
    """Raw, processed and metrics paths of one hypothesis under ``dvc repro``:
    ``<raw_root>/fce/<h>/``, ``<processed_dir>/fce/<h>/``, ``<metrics_dir>/fce/<h>.json``
    (a lab's own runs: ``fce_lab`` in place of ``fce`` for the last two)."""
    group = p.files.fce_lab if lab else p.files.fce
    return (Path(p.raw_root) / p.files.fce / hypothesis,
            Path(p.processed_dir) / group / hypothesis,
            Path(p.metrics_dir) / group / f"{hypothesis}.json")


def fce_results(p: PathsConfig, results: str) -> tuple[Path, Path]:
    """Metrics and processed directories of a set of FCE results (``fce`` or ``fce_lab``)."""
    return Path(p.metrics_dir) / results, Path(p.processed_dir) / results


def params_file(p: PathsConfig) -> Path:
    """The pipeline-level ``params.yaml`` (the hypotheses ``dvc repro`` runs)."""
    return Path(p.files.params)
