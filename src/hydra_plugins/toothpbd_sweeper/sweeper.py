"""Hydra's basic sweeper, with a check of a batch that scales to thousands of jobs.

Before it launches a batch, Hydra's ``BasicSweeper`` composes every job's
configuration in the launching process, one job after the other, so that a bad
override fails the sweep before any job runs. A composition costs about a
tenth of a second, and the launcher composes each job again where the job runs:
over a sweep of 1,000 rig worlds the launching process spends minutes while
the workers wait.

:class:`ToothpbdSweeper` checks the same thing for less. For each set of
config-group options the batch's jobs select, it composes the configuration once,
without the jobs' values. A job whose other overrides each set an existing leaf
of that configuration (a number, a string, a boolean or null, not a mapping or a
list) to a value that is not a mapping or a list is checked by applying them to
it with the function Hydra's own composition applies overrides with: a value the
schema refuses (``rig.fz_damage_effect=abc``) fails as it would in the job, and
the configuration keeps its shape for the next job. Hydra's check stops at types; this
one also runs the project's range checks (``check_config``) on each distinct set of a
job's values over the typed configuration of its group options (about half a
millisecond each), so that ``rig.fz_damage_effect=1.5`` stops the sweep before any job
runs too, not when its job starts after the others ran. Any other job is composed in
full, as Hydra would, and its configuration checked the same way: one that adds,
deletes or re-packages a key (``+key``, ``~key``, ``key@pkg``), sets a mapping, a list
or a key the configuration does not have, or sets a ``hydra.*`` key. The jobs, their
order and their overrides are Hydra's.

The launcher composes each job's configuration once more where the job runs
(``load_sweep_config`` of the config loader it is handed): another tenth of a
second, about a tenth of the CPU time of a 40-trial FCE job. The sweeper hands the
launcher a :class:`~hydra_plugins.toothpbd_sweeper._compose.ReusingConfigLoader`,
which composes it the same way for less: in each process that composes jobs (a
joblib worker; under Ray the launching process, which composes every job; a SLURM
job is a process of its own) it composes the configuration once per set of group
options of the sweep, and gives
each job whose overrides set leaves a copy of it with the job's values applied
and the job's own ``hydra.overrides.task`` and ``hydra.job.override_dirname``,
which is the configuration Hydra composes for that job (``tests/test_sweeper.py``
compares the two). Any other job is composed in full.
"""

# no `from __future__ import annotations`: dataclasses would look the module up in
# sys.modules, where Hydra's plugin scan does not put it
import contextlib
import copy
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.config_store import ConfigStore
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override
from hydra.errors import ConfigCompositionException
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf, open_dict

# a module whose name starts with "_" is not executed again by Hydra's plugin scan, which
# each job's start repeats, so what it keeps between a process's jobs stays
from hydra_plugins.toothpbd_sweeper._compose import (
    ReusingConfigLoader,
    plain,
    selects_option,
    sets_a_leaf,
)


def typed_config(cfg: DictConfig) -> Any:
    """The project's typed configuration of a composed job configuration (its ``hydra``
    node left out), or None where it is not one (its errors are the job's to raise)."""
    from toothpbd.config.store import as_config

    plain_cfg = copy.deepcopy(cfg)
    with open_dict(plain_cfg):
        plain_cfg.pop("hydra", None)
    try:
        return as_config(plain_cfg)
    except Exception:
        return None


def with_values(cfg: Any, values: tuple[tuple[str, Any], ...]) -> Any:
    """``cfg`` (typed) with each dotted key set to its value; None where a key is not a
    path of dataclass fields (a list's item, a mapping's key: the job checks those)."""
    for key, value in values:
        parts = key.split(".")
        nodes = [cfg]
        for part in parts[:-1]:
            node = getattr(nodes[-1], part, None)
            if not dataclasses.is_dataclass(node):
                return None
            nodes.append(node)
        if not dataclasses.is_dataclass(nodes[-1]) or not hasattr(nodes[-1], parts[-1]):
            return None
        new = value
        try:
            for node, part in zip(reversed(nodes), reversed(parts), strict=True):
                new = dataclasses.replace(node, **{part: new})
        except (TypeError, ValueError):
            return None
        cfg = new
    return cfg


def hypothesis_file(composed: DictConfig | None) -> Path | None:
    """The hypothesis file a job's configuration ``composed`` (with its ``hydra`` node) was
    composed from: its ``hypothesis`` choice among its config sources."""
    if composed is None:
        return None
    from toothpbd.config.store import option_file

    runtime = OmegaConf.select(composed, "hydra.runtime")
    if runtime is None:
        return None
    choice = (runtime.get("choices") or {}).get("hypothesis")
    return option_file(runtime.get("config_sources"), "hypothesis",
                       None if choice is None else str(choice),
                       OmegaConf.select(composed, "hydra.runtime.cwd", throw_on_missing=False))


def check_ranges(cfg: Any, overrides: Sequence[str] = (),
                 hypothesis: Path | None = None) -> None:
    """The project's range checks of a job's typed configuration (``check_config``; a
    world the robot runs in, whose demonstrator does not demonstrate) and the checks
    ``reproduce`` makes of its hypothesis before any trial (``arm_policies``: the arms'
    factors within the robot's and the rig's limits, the criterion, the test, enough
    trials), so that a value out of range (``rig.fz_damage_effect=1.5``,
    ``hypothesis.trials=0``) stops the sweep before any job runs, as a value of the
    wrong type does; None: not checked here. A refused hypothesis key that the job's
    ``overrides`` do not set names the line of the ``hypothesis`` file that gives it
    (:func:`hypothesis_file`)."""
    if cfg is None:
        return
    from toothpbd.config.schema import check_config
    from toothpbd.experiments.hypothesis import arm_policies
    from toothpbd.pipeline.reproduce import fce_run, located

    with located(hypothesis, list(overrides), cite_override=False):
        check_config(cfg, demonstrating=False)
        arm_policies(fce_run(cfg, 1))


def check_job(overrides: Sequence[str], cfg: Any, *, first_batch: bool,
              hypothesis: Path | None) -> None:
    """:func:`check_ranges` of the job ``overrides`` (``cfg`` typed, from the
    ``hypothesis`` file); a refusal is Hydra's compact error (its message, no
    traceback), naming the key, the value and the job, the project's error its cause.
    ``first_batch``: no job of the sweep has run yet."""
    from toothpbd.errors import ToothpbdError

    try:
        check_ranges(cfg, overrides, hypothesis)
    except ToothpbdError as exc:
        stopped = ("before any job ran" if first_batch else
                   "before this batch's jobs ran; the earlier batches' jobs did")
        raise ConfigCompositionException(
            f"{exc} (in the job {' '.join(overrides)}; the sweep stopped {stopped})") from exc


@dataclass
class ToothpbdSweeperConf:
    _target_: str = "hydra_plugins.toothpbd_sweeper.sweeper.ToothpbdSweeper"
    max_batch_size: int | None = None
    params: dict[str, str] | None = None


ConfigStore.instance().store(group="hydra/sweeper", name="toothpbd", node=ToothpbdSweeperConf,
                             provider="toothpbd")


class ToothpbdSweeper(BasicSweeper):
    """:class:`~hydra._internal.core_plugins.basic_sweeper.BasicSweeper` whose check of a
    batch composes one configuration per set of group options (see the module)."""

    composed_jobs: int = 0   # compositions the last check made

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction,
              config: DictConfig) -> None:
        loader = hydra_context.config_loader
        if isinstance(loader, ConfigLoaderImpl) and not isinstance(loader, ReusingConfigLoader):
            hydra_context = HydraContext(config_loader=ReusingConfigLoader.of(loader),
                                         callbacks=hydra_context.callbacks)
        super().setup(hydra_context=hydra_context, task_function=task_function, config=config)

    batches_checked: int = 0   # batches of the current sweep that passed the check

    def sweep(self, arguments: list[str]) -> Any:
        """Hydra's sweep; a sweep refused before any job ran leaves no sweep directory
        behind (Hydra writes its ``multirun.yaml``, and the directories above it, before
        it checks the first batch), and a sweep directory that was there as it was."""
        assert self.config is not None
        sweep_dir = Path(self.config.hydra.sweep.dir).absolute()
        record = sweep_dir / "multirun.yaml"
        kept = record.read_bytes() if record.is_file() else None
        missing = [d for d in (sweep_dir, *sweep_dir.parents) if not d.exists()]
        self.batches_checked = 0
        try:
            return super().sweep(arguments)
        except ConfigCompositionException:
            if self.batches_checked == 0:     # refused in the first batch: no job ran
                if kept is not None:
                    record.write_bytes(kept)      # the record of the sweep that was there
                else:
                    record.unlink(missing_ok=True)
                for d in missing:             # innermost first
                    with contextlib.suppress(OSError):
                        d.rmdir()
            raise

    def _is_group(self, override: Override) -> bool:
        return selects_option(self.hydra_context.config_loader, override)

    def _compose(self, overrides: Sequence[str]) -> DictConfig:
        self.composed_jobs += 1
        # Hydra's own composition, in full (not the jobs' ReusingConfigLoader.load_sweep_config)
        return ConfigLoaderImpl.load_sweep_config(self.hydra_context.config_loader,
                                                  master_config=self.config,
                                                  sweep_overrides=list(overrides))

    def _check_composed(self, overrides: Sequence[str], first_batch: bool) -> None:
        """:func:`check_job` of the job ``overrides``, composed in full."""
        composed = self._compose(overrides)
        check_job(overrides, typed_config(composed), first_batch=first_batch,
                  hypothesis=hypothesis_file(composed))

    def validate_batch_is_legal(self, batch: Sequence[Sequence[str]]) -> None:
        loader = self.hydra_context.config_loader
        assert isinstance(loader, ConfigLoaderImpl) and self.config is not None
        parser = OverridesParser.create(config_loader=loader)
        bases: dict[tuple[str, ...], DictConfig | None] = {}
        typed: dict[tuple[str, ...], Any] = {}
        checked: set[tuple] = set()
        self.composed_jobs = 0
        first = self.batches_checked == 0
        for overrides in batch:
            parsed = parser.parse_overrides(list(overrides))
            values = [o for o in parsed if not self._is_group(o)]
            groups = tuple(o.input_line for o in parsed if self._is_group(o))
            if not all(plain(o) for o in parsed) or any(o.is_hydra_override() for o in parsed):
                self._check_composed(overrides, first)
                continue
            if groups not in bases:
                try:
                    bases[groups] = self._compose(groups)
                except Exception:   # the job's own composition says what is wrong
                    bases[groups] = None
                typed[groups] = (typed_config(bases[groups]) if bases[groups] is not None
                                 else None)
            base = bases[groups]
            if base is None or not all(sets_a_leaf(base, o) for o in values):
                self._check_composed(overrides, first)
                continue
            ConfigLoaderImpl._apply_overrides_to_config(values, base)
            # the job's values, as the schema converted them, over the group options' own
            job = tuple((o.key_or_group, OmegaConf.select(base, o.key_or_group))
                        for o in values)
            # the same values under other group options are another job to check
            if typed[groups] is not None and (groups, job) not in checked:
                checked.add((groups, job))
                check_job(overrides, with_values(typed[groups], job), first_batch=first,
                          hypothesis=hypothesis_file(base))
        self.batches_checked += 1
