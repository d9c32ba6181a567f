"""Every path a stage reads or writes, from ``paths:`` of the configuration.

``dvc.yaml`` reads the same group (``vars: conf/config.yaml:paths``) for its
``deps`` and ``outs``, so a file is named in one place: ``conf/config.yaml``.

The outputs of a run belong to one dataset. Under ``dvc repro`` (and ``dvc exp
run``) that is the ``dataset`` of ``params.yaml``, and the outputs are where
``paths:`` puts them. A stage run by hand on another dataset writes its outputs
under ``<runs_root>/<dataset>/`` instead (:func:`for_run`), in the same layout,
so that they never mix with the pipeline's; its raw recordings are read from
``<raw_root>/<dataset>/`` as always.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import yaml

from toothpbd.config.schema import PathsConfig
from toothpbd.errors import ConfigError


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


def summary_dir(p: PathsConfig) -> Path:
    """``<metrics_dir>/<summary>/``: the small files DVC compares across revisions."""
    return Path(p.metrics_dir) / p.files.summary


def summary(p: PathsConfig, stage: str) -> Path:
    """The flat metrics of ``stage`` for DVC: ``<metrics_dir>/<summary>/<file>``."""
    return summary_dir(p) / getattr(p.files, f"{stage}_metrics")


def series(p: PathsConfig, name: str) -> Path:
    """A data series for ``dvc plots``: ``<metrics_dir>/<summary>/<name>.csv``."""
    return summary_dir(p) / f"{name}.csv"


def plots(p: PathsConfig, stage: str) -> Path:
    """``<plots_dir>/<stage>/``: a stage's figures."""
    return Path(p.plots_dir) / stage


def plots_index(p: PathsConfig, stage: str) -> Path:
    """``<plots_dir>/<stage>.md``: the index of a stage's figures (every demonstration's),
    beside the figures' directory (inside it, ``dvc plots`` would take it for a plot)."""
    return Path(p.plots_dir) / f"{stage}.md"


def models(p: PathsConfig) -> Path:
    return Path(p.models_dir)


def provenance(directory: str | Path, p: PathsConfig) -> Path:
    """The provenance file (the dataset it was computed from) in ``directory``."""
    return Path(directory) / p.files.provenance


def fce(p: PathsConfig, hypothesis: str, lab: bool = False) -> tuple[Path, Path, Path]:
    """Raw, processed and metrics paths of one hypothesis under ``dvc repro``:
    ``<raw_root>/fce/<h>/``, ``<processed_dir>/fce/<h>/``, ``<metrics_dir>/fce/<h>.json``
    (a lab's own runs: ``fce_lab`` in place of ``fce`` for the last two)."""
    group = p.files.fce_lab if lab else p.files.fce
    return (Path(p.raw_root) / p.files.fce / hypothesis,
            Path(p.processed_dir) / group / hypothesis,
            Path(p.metrics_dir) / group / f"{hypothesis}.json")


def fce_summary(p: PathsConfig, hypothesis: str, lab: bool = False) -> Path:
    """The flat metrics of one hypothesis for DVC: ``<metrics_dir>/<summary>/fce/<h>.json``."""
    group = p.files.fce_lab if lab else p.files.fce
    return summary_dir(p) / group / f"{hypothesis}.json"


def robustness(p: PathsConfig, hypothesis: str | None = None) -> Path:
    """The robustness stage's maps and plan of one hypothesis,
    ``<processed_dir>/<robustness>/<h>/`` (``hypothesis`` None: of them all)."""
    root = Path(p.processed_dir) / p.files.robustness
    return root / hypothesis if hypothesis is not None else root


def robustness_summary(p: PathsConfig, hypothesis: str) -> Path:
    """The flat metrics of one hypothesis's robustness maps for DVC:
    ``<metrics_dir>/<summary>/<robustness>/<h>.json``."""
    return summary_dir(p) / p.files.robustness / f"{hypothesis}.json"


def fce_results(p: PathsConfig, results: str) -> tuple[Path, Path]:
    """Metrics and processed directories of a set of FCE results (``fce`` or ``fce_lab``)."""
    return Path(p.metrics_dir) / results, Path(p.processed_dir) / results


def params_file(p: PathsConfig) -> Path:
    """The pipeline-level ``params.yaml`` (the dataset and hypotheses ``dvc repro`` runs)."""
    return Path(p.files.params)


def pipeline_dataset(p: PathsConfig) -> str | None:
    """The ``dataset`` of ``params.yaml`` (the one ``dvc repro`` runs on), or None
    when there is no ``params.yaml`` (a stage run outside a checkout)."""
    path = params_file(p)
    if not path.exists():
        return None
    value = (yaml.safe_load(path.read_text()) or {}).get("dataset")
    if value is not None and not isinstance(value, str):
        raise ConfigError(f"{path}: dataset", value, "must be a dataset name")
    return value


def for_run(p: PathsConfig, dataset: str) -> PathsConfig:
    """The paths a run on ``dataset`` writes to (and reads its intermediate results from).

    ``p`` itself for the pipeline's dataset (``params.yaml``, or no ``params.yaml``);
    for any other dataset every output directory moves under
    ``<runs_root>/<dataset>/`` (``runs/mylab/data/processed/``, ``runs/mylab/models/``,
    …). ``raw_root`` moves too, for the FCE's recordings; read a dataset's own
    recordings with :func:`dataset_dir` of the configured paths.
    """
    if pipeline_dataset(p) in (None, dataset):
        return p
    root = Path(p.runs_root) / dataset
    return replace(p, **{key: str(root / getattr(p, key)) for key in (
        "raw_root", "processed_dir", "metrics_dir", "plots_dir", "models_dir", "reports_dir")})


def scope_note(configured: PathsConfig, used: PathsConfig, dataset: str) -> str:
    """A note for the stage's log line when its outputs moved under ``runs_root``."""
    if used is configured:
        return ""
    return (f" (dataset {dataset!r} is not params.yaml's {pipeline_dataset(configured)!r}: "
            f"outputs under {Path(configured.runs_root) / dataset}/)")
