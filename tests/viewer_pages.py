"""Inputs the viewer's tests build once: a rig dataset, a small FCE with its report."""

from __future__ import annotations

from pathlib import Path

from conftest import default_config
from toothpbd.pipeline.report import report
from toothpbd.pipeline.reproduce import reproduce
from toothpbd.world.recorder import record_dataset

HYPOTHESIS = "h3_fz_crucial"
TRIALS = 5


def rig_dataset(root: Path) -> Path:
    """Two rig demonstrations (pig, plastic) with their truth sidecars: ``root/fixture``."""
    cfg = default_config("dataset=fixture")
    out = root / "fixture"
    record_dataset(out, cfg.dataset, cfg.rig, cfg.demonstrator, cfg.seed)
    return out


def fce_overrides(root: Path, models_dir: Path) -> list[str]:
    """Paths of an FCE run under ``root`` in the DVC layout (``raw/fce/<h>/`` …)."""
    return [f"paths.raw_root={root / 'raw'}", f"paths.processed_dir={root / 'processed'}",
            f"paths.metrics_dir={root / 'metrics'}", f"paths.models_dir={models_dir}",
            f"report.out_dir={root / 'reports'}", f"report.hypotheses=[{HYPOTHESIS}]"]


def fce_with_report(root: Path, models_dir: Path) -> list[str]:
    """Run ``reproduce`` for :data:`HYPOTHESIS` with :data:`TRIALS` trials per arm and
    ``report`` over it, under ``root``; return the configuration overrides used."""
    overrides = fce_overrides(root, models_dir)
    cfg = default_config(f"hypothesis={HYPOTHESIS}", f"hypothesis.trials={TRIALS}",
                         "execution.n_jobs=1", *overrides)
    reproduce(cfg)
    report(cfg)
    return overrides
