"""Stage bodies: each stage script in ``stages/`` calls one function here.

These functions own the file I/O of a stage (paths come from the config) and
delegate the computation to the library modules.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from .config import Config, check_config
from .errors import ConfigError, ToothpbdError
from .ingest import ingest_dataset
from .io import atomic_directory, write_json, write_parquet

GENERATORS = ("rig", "kinematic")


def run(stage: Callable[[Any], Any], cfg: Any) -> None:
    """Run a stage body; on bad input print the error (no traceback) and exit 1."""
    try:
        stage(cfg)
    except ToothpbdError as exc:
        print(f"{stage.__name__}: {exc}", file=sys.stderr)
        sys.exit(1)


def _as_config(cfg: Any) -> Config:
    """The typed config object of a Hydra ``DictConfig`` (or a ``Config`` as is)."""
    if isinstance(cfg, Config):
        return cfg
    obj = OmegaConf.to_object(cfg)
    assert isinstance(obj, Config)
    return obj


def demonstrate(cfg: Any) -> Path:
    """``demonstrate`` stage: generate ``data/raw/<dataset>/`` from the dataset's generator."""
    c = _as_config(cfg)
    check_config(c)
    generator = c.dataset.generator
    if generator is None:
        raise ConfigError("dataset.generator", None,
                          f"dataset {c.dataset.name!r} is recorded data; there is nothing to "
                          "generate (choose a dataset with a generator, e.g. dataset=synthetic)")
    if generator not in GENERATORS:
        raise ConfigError("dataset.generator", generator, f"must be one of {list(GENERATORS)}")
    out = Path(c.paths.raw_root) / c.dataset.name
    with atomic_directory(out) as tmp:
        if generator == "rig":
            from .recorder import record_dataset

            if not c.dataset.groups:
                raise ConfigError("dataset.groups", [], "the rig generator needs at least "
                                  "one group of demonstrations")
            record_dataset(tmp, c.dataset, c.rig, c.demonstrator, c.seed)
            figures = Path(c.paths.plots_dir) / "demonstrate"
            from .plots import demonstrate_figures
            from .recording import list_demos
            from .views import view_demo

            demonstrate_figures([view_demo(d) for d in list_demos(tmp)], figures)
        else:
            from .synthetic import generate_dataset

            generate_dataset(tmp, c.dataset.kinematic, c.seed)
    return out


def transform(cfg: Any) -> dict[str, Any]:
    """``transform`` stage: ingest ``data/raw/<dataset>/`` into ``samples.parquet`` + QC metrics."""
    c = _as_config(cfg)
    check_config(c)
    dataset_dir = Path(c.paths.raw_root) / c.dataset.name
    result = ingest_dataset(dataset_dir, c.validation, c.repair, c.align,
                            {"pose": c.topics.pose, "wrench": c.topics.wrench})
    metrics = {"dataset": c.dataset.name, "qc": result.qc}
    write_parquet(result.samples, Path(c.paths.processed_dir) / "samples.parquet")
    write_json(metrics, Path(c.paths.metrics_dir) / "transform.json")
    return metrics
