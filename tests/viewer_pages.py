"""Inputs the viewer's tests build once per test session: a rig dataset, a small FCE
with its report (the test modules share them: each is built on first use)."""

from __future__ import annotations

from pathlib import Path

from conftest import default_config
from toothpbd.pipeline.report import report
from toothpbd.pipeline.reproduce import reproduce
from toothpbd.world.recorder import record_dataset

HYPOTHESIS = "h3_fz_crucial"
TRIALS = 5
_BUILT: dict[str, object] = {}


def rig_dataset(tmp_path_factory) -> Path:
    """Two rig demonstrations (pig, plastic) with their truth sidecars (``.../fixture``)."""
    if "rig" not in _BUILT:
        cfg = default_config("dataset=fixture")
        out = tmp_path_factory.mktemp("rig") / "fixture"
        record_dataset(out, cfg.dataset, cfg.rig, cfg.demonstrator, cfg.seed)
        _BUILT["rig"] = out
    return _BUILT["rig"]


def fce_overrides(root: Path, models_dir: Path) -> list[str]:
    """Paths of an FCE run under ``root`` in the DVC layout (``raw/fce/<h>/`` …)."""
    return [f"paths.raw_root={root / 'raw'}", f"paths.processed_dir={root / 'processed'}",
            f"paths.metrics_dir={root / 'metrics'}", f"paths.models_dir={models_dir}",
            f"report.out_dir={root / 'reports'}", f"report.hypotheses=[{HYPOTHESIS}]"]


def fce_with_report(tmp_path_factory, models_dir: Path) -> tuple[Path, list[str]]:
    """Run ``reproduce`` for :data:`HYPOTHESIS` with :data:`TRIALS` trials per arm and
    ``report`` over it; return the run's root and the configuration overrides used."""
    if "fce" not in _BUILT:
        root = tmp_path_factory.mktemp("fce")
        overrides = fce_overrides(root, models_dir)
        cfg = default_config(f"hypothesis={HYPOTHESIS}", f"hypothesis.trials={TRIALS}",
                             "execution.n_jobs=1", *overrides)
        reproduce(cfg)
        report(cfg)
        _BUILT["fce"] = (root, overrides)
    return _BUILT["fce"]
