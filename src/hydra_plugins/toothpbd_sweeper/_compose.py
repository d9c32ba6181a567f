"""Composing a sweep's jobs: what the sweeper's check and the jobs' config loader share.

:class:`ReusingConfigLoader` keeps, in each process, the configurations it composed
(see :mod:`hydra_plugins.toothpbd_sweeper.sweeper`). Hydra's plugin scan, which the
start of each job repeats, executes the modules of ``hydra_plugins`` again, and with
them their module-level state, except those whose name starts with ``_``: this one.
"""

import copy
import os
import secrets

from hydra._internal.config_loader_impl import ConfigLoaderImpl, get_overrides_dirname
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override, OverrideType
from hydra.core.utils import JobRuntime
from omegaconf import DictConfig, ListConfig, OmegaConf, ValueNode

#: the configurations a :class:`ReusingConfigLoader` composed in this process, of one
#: sweep (its ``sweep`` token, which starts the key), by the composition's circumstances
#: and group options; a new sweep's first job empties it
_BASES: dict[tuple, DictConfig] = {}
_BASES_OF: list[str] = [""]


class ReusingConfigLoader(ConfigLoaderImpl):
    """Hydra's config loader whose :meth:`load_sweep_config` composes a sweep's
    configuration once per set of group options in each process (see the module)."""

    sweep: str = ""   # tells one sweep's compositions from another's in a process

    @classmethod
    def of(cls, loader: ConfigLoaderImpl) -> "ReusingConfigLoader":
        """``loader``'s search path and repository, as a loader of a new sweep."""
        new = cls.__new__(cls)
        new.__dict__.update(loader.__dict__)
        new.sweep = secrets.token_hex(8)
        return new

    def load_sweep_config(self, master_config: DictConfig,
                          sweep_overrides: list[str]) -> DictConfig:
        parser = OverridesParser.create(config_loader=self)
        parsed = parser.parse_overrides(list(sweep_overrides))
        if not all(plain(o) and not o.is_hydra_override() and not o.is_sweep_override()
                   for o in parsed):
            return super().load_sweep_config(master_config, list(sweep_overrides))
        groups = tuple(o.input_line for o in parsed if selects_option(self, o))
        values = [o for o in parsed if not selects_option(self, o)]
        key = (self.sweep, master_config.hydra.job.config_name,
               tuple(master_config.hydra.overrides.hydra), os.getcwd(),
               JobRuntime().get("name"), groups)
        if _BASES_OF[0] != self.sweep:
            _BASES.clear()
            _BASES_OF[0] = self.sweep
        base = _BASES.get(key)
        if base is None:
            base = _BASES[key] = super().load_sweep_config(master_config, list(groups))
        env = base.hydra.job
        if (any(env.env_set.get(k) != os.environ.get(k) for k in env.env_copy)
                or not all(sets_a_leaf(base, o) for o in values)):
            return super().load_sweep_config(master_config, list(sweep_overrides))
        cfg = copy.deepcopy(base)
        ConfigLoaderImpl._apply_overrides_to_config(values, cfg)
        job = cfg.hydra.job
        cfg.hydra.overrides.task = [o.input_line for o in parsed]
        job.override_dirname = get_overrides_dirname(
            overrides=parsed, kv_sep=job.config.override_dirname.kv_sep,
            item_sep=job.config.override_dirname.item_sep,
            exclude_keys=job.config.override_dirname.exclude_keys)
        OmegaConf.copy_cache(from_config=master_config, to_config=cfg)
        return cfg


def selects_option(loader: ConfigLoaderImpl, override: Override) -> bool:
    """``override`` chooses an option of a config group (``hypothesis=h3_fz_crucial``); a
    mapping given to a group (``rig={fz_damage_effect: 0.5}``) is a value, which Hydra
    merges in the order of the command line."""
    return (loader.repository.group_exists(override.key_or_group)
            and not isinstance(override.value(), dict))


def plain(override: Override) -> bool:
    """``key=value`` or ``group=option``: neither adds, deletes nor re-packages."""
    return override.type == OverrideType.CHANGE and override.package is None


def sets_a_leaf(cfg: DictConfig, override: Override) -> bool:
    """``override`` sets a leaf of ``cfg`` (a value node, not a mapping or a list, which
    may be null) to a value that is neither a mapping nor a list."""
    if isinstance(override.value(), dict | list):
        return False
    parent_key, _, last = override.key_or_group.rpartition(".")
    parent = OmegaConf.select(cfg, parent_key, throw_on_missing=False) if parent_key else cfg
    if isinstance(parent, ListConfig):
        if not last.isdigit() or int(last) >= len(parent):
            return False
        node = parent._get_node(int(last))
    elif isinstance(parent, DictConfig) and last in parent:
        node = parent._get_node(last)
    else:
        return False
    return isinstance(node, ValueNode)
