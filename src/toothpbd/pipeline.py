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
    """``transform`` stage: the analysis of Ch 4 on ``data/raw/<dataset>/``.

    Writes ``samples.parquet``, ``primitives.parquet`` and ``changepoints.parquet``
    under ``paths.processed_dir``, ``transform.json`` under ``paths.metrics_dir``
    and the figures under ``plots/transform/``. Everything is computed before
    the first file is written.
    """
    import json

    from .analysis import analyse_dataset, score_against_truth
    from .plots import transform_figures
    from .recording import TRUTH_DIR

    c = _as_config(cfg)
    check_config(c)
    dataset_dir = Path(c.paths.raw_root) / c.dataset.name
    ingested = ingest_dataset(dataset_dir, c.validation, c.repair, c.align,
                              {"pose": c.topics.pose, "wrench": c.topics.wrench})
    t = c.transform
    result = analyse_dataset(ingested.samples, ingested.setups, t)
    truth_dir = dataset_dir / TRUTH_DIR
    truths = {p.stem: json.loads(p.read_text()) for p in sorted(truth_dir.glob("*.json"))}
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
                   "corner_hz": 1.0 / (2 * 3.141592653589793 * t.filter_tau_s),
                   "mode": t.filter_mode, "discretisation": "exact zero-order hold"},
        "truth_scores": score_against_truth(result, truths, t) if truths else None,
    }
    processed = Path(c.paths.processed_dir)
    transform_figures(result, ingested.samples, t.resample_hz,
                      Path(c.paths.plots_dir) / "transform")
    write_parquet(result.samples, processed / "samples.parquet")
    write_parquet(result.primitives, processed / "primitives.parquet")
    write_parquet(result.changepoints, processed / "changepoints.parquet")
    write_json(metrics, Path(c.paths.metrics_dir) / "transform.json")
    return metrics
