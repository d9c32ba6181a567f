"""The ``reproduce`` stage: one hypothesis's Factor-Controlled Experiment on the rig."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from toothpbd.config import Config, as_config, check_config
from toothpbd.errors import ConfigError
from toothpbd.experiments.experiment import run_experiment
from toothpbd.experiments.params import FceRun
from toothpbd.io import output_set, write_json, write_parquet, write_yaml
from toothpbd.pipeline import paths, runtime


def fce_run(c: Config, n_jobs: int) -> FceRun:
    """The experiment's inputs, taken from the configuration."""
    return FceRun(seed=c.seed, hypothesis=c.hypothesis, fce=c.fce, robot=c.robot, rig=c.rig,
                  demonstrator=c.demonstrator, validation=c.validation, repair=c.repair,
                  align=c.align, topics=c.topics, transform=c.transform, n_jobs=n_jobs)


def fce_paths(c: Config) -> tuple[Path, Path, Path]:
    """Raw, processed and metrics paths of one hypothesis run.

    Under ``dvc repro``: :func:`toothpbd.pipeline.paths.fce`. In a Hydra
    multirun (a sweep), or with ``fce.out_dir`` set, everything goes under that
    one directory instead (``raw/``, ``processed/``, ``metrics.json``), never
    over the DVC outputs. A lab's own runs (``fce.recordings``) are analysed
    into ``fce_lab/`` instead of ``fce/``.
    """
    out = c.fce.out_dir if c.fce.out_dir is not None else runtime.sweep_job_dir()
    if out is not None:
        root = Path(out)
        return root / "raw", root / "processed", root / "metrics.json"
    return paths.fce(c.paths, c.hypothesis.name, lab=c.fce.recordings is not None)


def reproduce(cfg: Any) -> dict[str, Any]:
    """Check the hypothesis, run every trial with the simulated robot, write the raw
    recordings, analyse them with the transform code and write the trial table, the
    robot's command log, a few analysed trials and the verdict."""
    c = as_config(cfg)
    check_config(c)
    name = c.hypothesis.name
    if not re.fullmatch(r"[A-Za-z0-9_\-]+", name):
        raise ConfigError("hypothesis.name", name, "must be letters, digits, '_' or '-'")
    raw, processed, metrics_path = fce_paths(c)
    # under the joblib launcher one job already runs per core: its trials run in turn
    run = fce_run(c, 1 if runtime.in_joblib_sweep() else c.execution.n_jobs)
    overrides = runtime.task_overrides()
    files = [metrics_path]
    if (c.fce.out_dir is not None or metrics_path.name == "metrics.json") and \
            overrides is not None:
        files.append(metrics_path.parent / "overrides.yaml")
    lab = c.fce.recordings is not None
    dirs = [processed] if lab else [raw, processed]
    with output_set(files, dirs) as tmp:   # recordings, tables and metrics together
        exp = run_experiment(run, c.paths.models_dir,
                             Path(c.fce.recordings) if lab else tmp[raw])
        tables = c.paths.files.fce_tables
        for key in ("trials", "commands", "node", "samples", "primitives"):
            write_parquet(getattr(exp, key), tmp[processed] / tables[key])
        if len(files) > 1:
            write_yaml({"overrides": overrides}, tmp[files[1]])
        write_json(exp.metrics, tmp[metrics_path])
    return exp.metrics
