"""Hydra's basic sweeper, with a check of a batch that scales to thousands of jobs.

Before it launches a batch, Hydra's ``BasicSweeper`` composes every job's
configuration in the launching process, one job after the other, so that a bad
override fails the sweep before any job runs. A composition costs about a
tenth of a second, and the launcher composes each job again where the job runs:
over a sweep of 1,000 rig worlds the launching process spends minutes while
the workers wait.

:class:`ToothpbdSweeper` checks the same thing for less. Jobs whose overrides
select the same config-group options and set the same keys differ only in
values; it composes the first job of each such set with Hydra's config loader
and applies each other job's values to that configuration with the function
Hydra's own composition applies overrides with, so a value the schema refuses
(``rig.fz_damage_effect=abc``) fails exactly as it would in the job. A job whose
overrides add, delete or re-package a key (``+key``, ``~key``, ``key@pkg``) is
composed in full. The jobs, their order and their overrides are Hydra's.
"""

# no `from __future__ import annotations`: dataclasses would look the module up in
# sys.modules, where Hydra's plugin scan does not put it
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.config_store import ConfigStore
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override, OverrideType
from omegaconf import DictConfig


@dataclass
class ToothpbdSweeperConf:
    _target_: str = "hydra_plugins.toothpbd_sweeper.sweeper.ToothpbdSweeper"
    max_batch_size: int | None = None
    params: dict[str, str] | None = None


ConfigStore.instance().store(group="hydra/sweeper", name="toothpbd", node=ToothpbdSweeperConf,
                             provider="toothpbd")


class ToothpbdSweeper(BasicSweeper):
    """:class:`~hydra._internal.core_plugins.basic_sweeper.BasicSweeper` whose check of a
    batch composes one job per set of group choices and keys (see the module)."""

    composed_jobs: int = 0   # jobs the last check composed in full

    def _value_only(self, override: Override) -> bool:
        """``key=value`` on a key of the composed configuration (not a config group)."""
        loader = self.hydra_context.config_loader
        return (_plain(override)
                and not loader.repository.group_exists(override.key_or_group))

    def validate_batch_is_legal(self, batch: Sequence[Sequence[str]]) -> None:
        loader = self.hydra_context.config_loader
        assert isinstance(loader, ConfigLoaderImpl) and self.config is not None
        parser = OverridesParser.create(config_loader=loader)
        composed: dict[Any, DictConfig] = {}
        self.composed_jobs = 0
        for overrides in batch:
            parsed = parser.parse_overrides(list(overrides))
            values = [o for o in parsed if self._value_only(o)]
            shape = None   # adds, deletes or packages: composed as Hydra would
            if all(_plain(o) for o in parsed):
                shape = (tuple(o.input_line for o in parsed if o not in values),
                         tuple(o.key_or_group for o in values))
            if shape is None or shape not in composed:
                cfg = loader.load_sweep_config(master_config=self.config,
                                               sweep_overrides=list(overrides))
                self.composed_jobs += 1
                if shape is not None:
                    composed[shape] = cfg
                continue
            ConfigLoaderImpl._apply_overrides_to_config(values, composed[shape])


def _plain(override: Override) -> bool:
    """``key=value`` or ``group=option``: neither adds, deletes nor re-packages."""
    return override.type == OverrideType.CHANGE and override.package is None
