"""What a stage needs to know of the Hydra run it is in (single run or sweep job)."""

from __future__ import annotations

from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode


def sweep_job_dir() -> str | None:
    """The output directory of this job when it runs in a multirun (sweep), else None."""
    if HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
        return str(HydraConfig.get().runtime.output_dir)
    return None


#: launchers that already run one sweep job per core (their jobs' trials run in turn)
PARALLEL_LAUNCHERS = ("joblib", "ray")


def in_parallel_sweep() -> bool:
    """Whether this job runs under a launcher that runs jobs in parallel (joblib, Ray)."""
    if sweep_job_dir() is None:
        return False
    target = str(HydraConfig.get().launcher.get("_target_", "")).lower()
    return any(name in target for name in PARALLEL_LAUNCHERS)


def task_overrides() -> list[str] | None:
    """The command-line overrides of this Hydra job, or None outside Hydra."""
    return list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else None


def config_choice(group: str) -> str | None:
    """The option of config group ``group`` this Hydra job was composed with (e.g. the
    ``hypothesis=`` file), or None outside Hydra."""
    if not HydraConfig.initialized():
        return None
    value = HydraConfig.get().runtime.choices.get(group)
    return None if value is None else str(value)


def option_file(group: str) -> Path | None:
    """The file of config group ``group`` this Hydra job was composed with, among its
    config sources (:func:`toothpbd.config.store.option_file`; a user's own
    ``--config-dir`` or search path too), or None outside Hydra."""
    if not HydraConfig.initialized():
        return None
    from toothpbd.config.store import option_file as find

    runtime = HydraConfig.get().runtime
    return find(runtime.config_sources, group, config_choice(group), runtime.cwd)


def group_dirs(group: str) -> list[Path]:
    """The directories of config group ``group`` among this Hydra job's config sources
    (:func:`toothpbd.config.store.group_dirs`), in the search path's order; none outside
    Hydra."""
    if not HydraConfig.initialized():
        return []
    from toothpbd.config.store import group_dirs as dirs

    runtime = HydraConfig.get().runtime
    return dirs(runtime.config_sources, group, runtime.cwd)
