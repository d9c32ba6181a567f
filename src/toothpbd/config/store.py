"""Hydra's side of the configuration: the ConfigStore and composing ``conf/``.

Every entry point composes the configuration the same way: the stage scripts
through ``@hydra.main`` over ``conf/``, and the library's other entry points
(``toothpbd validate``/``info``, benchmarks, tests) through :func:`load_config`,
which composes the same ``conf/`` with the same schema.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import functools
import os
import re
import types
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import DictConfig, ListConfig, OmegaConf

from toothpbd.config.schema import Config
from toothpbd.data.recording import UniqueKeys
from toothpbd.errors import ConfigError

CONF_DIR = Path(__file__).resolve().parents[3] / "conf"
RECORDED_DATASET = {"generator": None, "groups": [], "leak_free": 0, "kinematic": None}


class _UniqueKeyLoader(UniqueKeys, yaml.SafeLoader):
    """PyYAML's safe loader refusing a key given twice in one mapping, as OmegaConf's
    does (PyYAML itself keeps the last)."""


def _parse(path: Path) -> Any:
    return yaml.load(path.read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)


def configured_raw_root(conf_dir: str | Path | None = None) -> Path:
    """``paths.raw_root`` as ``conf/config.yaml`` sets it."""
    conf = Path(conf_dir) if conf_dir is not None else CONF_DIR
    return Path(yaml.safe_load((conf / "config.yaml").read_text())["paths"]["raw_root"])


def raw_root_overrides(overrides: list[str] | tuple[str, ...]) -> list[str]:
    """The values of ``paths.raw_root`` among command-line ``overrides``, as Hydra parses
    them: the last one's, or each of a sweep's (``-m paths.raw_root=/a,/b``), for
    registering the datasets under them; empty if none sets it. Arguments that are no
    override (``-m``, a flag's value) or do not parse are passed over: Hydra names those."""
    parser = _override_parser()
    values: list[str] = []
    for arg in overrides:
        if "paths.raw_root" not in arg or arg.startswith("-"):
            continue
        try:
            [o] = parser.parse_overrides([arg])
        except HydraException:
            continue
        if o.key_or_group == "paths.raw_root" and not o.is_delete():
            values = (list(o.sweep_string_iterator()) if o.is_sweep_override()
                      else [str(o.value())])
    return [v for v in values if v]


def register_configs(raw_root: str | Path | None = None,
                     conf_dir: str | Path | None = None) -> None:
    """Register the schema, and every dataset directory that has no YAML of its own.

    A lab's recordings under ``<raw_root>/<name>/`` are then selectable as
    ``dataset=<name>`` without writing a config file (a recorded dataset: no
    generator). ``raw_root`` defaults to ``paths.raw_root`` of ``conf/config.yaml``,
    relative to the working directory (the repository root under ``dvc repro``);
    :func:`raw_root_overrides` gives those of a command line; ``conf_dir`` defaults to
    the repository's ``conf/``.
    """
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    conf = Path(conf_dir) if conf_dir is not None else CONF_DIR
    raw = Path(raw_root) if raw_root is not None else configured_raw_root(conf)
    known = {p.stem for p in (conf / "dataset").glob("*.yaml")}
    if raw.is_dir():
        for d in sorted(raw.iterdir()):
            if d.is_dir() and not d.name.startswith(".") and d.name not in known:
                cs.store(group="dataset", name=d.name, node={"name": d.name, **RECORDED_DATASET})


def schema_keys(node: Any, key: str = "", skip: str | None = None
                ) -> tuple[list[str], list[str]]:
    """The dotted keys of ``node`` that its schema dataclass does not declare, and those
    whose value is missing (``???``, the keys of ``OmegaConf.missing_keys``), in one walk.

    Hydra's struct mode rejects an unknown key in an override (``robot.foo=1``),
    but ``+robot.foo=1`` adds it, and ``OmegaConf.to_object`` then drops it
    without a word; a value the user meant would be ignored.

    ``skip``: a top-level key not walked (``hydra``, whose interpolations
    ``OmegaConf.missing_keys`` would resolve).
    """
    unknown: list[str] = []
    missing: list[str] = []

    def walk(node: Any, key: str) -> None:
        if isinstance(node, DictConfig):
            schema = OmegaConf.get_type(node)
            declared = ({f.name for f in dataclasses.fields(schema)}
                        if schema is not None and dataclasses.is_dataclass(schema) else None)
            for k in node.keys():
                if not key and k == skip:
                    continue
                name = f"{key}.{k}" if key else str(k)
                if declared is not None and k not in declared:
                    unknown.append(name)
                elif OmegaConf.is_missing(node, k):
                    missing.append(name)
                else:
                    walk(node._get_node(k), name)
        elif isinstance(node, ListConfig):
            for i in range(len(node)):
                if OmegaConf.is_missing(node, i):
                    missing.append(f"{key}[{i}]")
                else:
                    walk(node._get_node(i), f"{key}[{i}]")

    walk(node, key)
    return unknown, missing


def as_config(cfg: Any) -> Config:
    """The typed config object of a Hydra ``DictConfig`` (or a ``Config`` as is).

    Raises
    ------
    ConfigError
        ``cfg`` holds a key the schema does not know (added with ``+key=value``), or
        lacks one the schema requires (e.g. a hypothesis file without ``criterion``).
    """
    if isinstance(cfg, Config):
        return cfg
    extra, missing = schema_keys(cfg, skip="hydra")
    if extra:
        raise ConfigError(extra[0], OmegaConf.select(cfg, extra[0]),
                          "is not a setting of the schema (src/toothpbd/config/schema.py); "
                          f"unknown key(s): {', '.join(extra)}")
    missing.sort()
    if missing:
        where = ("the hypothesis file, conf/hypothesis/<name>.yaml (docs/fce.md)"
                 if missing[0].startswith("hypothesis.") else
                 "conf/config.yaml or its group's file in conf/ (docs/configuration.md)")
        raise ConfigError(missing[0], "???", f"is missing: set it in {where}; missing "
                          f"key(s): {', '.join(missing)}")
    obj = OmegaConf.to_object(cfg)
    assert isinstance(obj, Config)
    return resolve_derived(obj)


def resolve_derived(c: Config) -> Config:
    """Settings whose ``null`` means another group's value: ``fce.loose_slope_ratio``
    null is the rig's own definition of loose, ``rig.loose_slope_fraction``
    (``docs/fce.md``). Written as ``null`` rather than an interpolation so that
    ``conf/config.yaml`` stays plain YAML for DVC's parameter parser."""
    if c.fce.loose_slope_ratio is None:
        c.fce.loose_slope_ratio = c.rig.loose_slope_fraction
    return c


def load_config(*overrides: str, conf_dir: str | Path | None = None,
                raw_root: str | Path | None = None) -> Config:
    """The composed, typed configuration of ``conf/`` with Hydra-style ``overrides``.

    The same composition as a stage script's (``conf/config.yaml`` over the
    schema), for use outside a Hydra app.
    """
    conf = Path(conf_dir) if conf_dir is not None else CONF_DIR
    for root in [raw_root] if raw_root is not None else raw_root_overrides(overrides) or [None]:
        register_configs(root, conf)
    check_selected_yaml(list(overrides), conf)   # the file the overrides select, named
    hydra = GlobalHydra.instance()
    if hydra.is_initialized():
        hydra.clear()
    with initialize_config_dir(config_dir=str(conf.resolve()), version_base="1.3"):
        try:
            composed = compose(config_name="config", overrides=list(overrides))
        except yaml.YAMLError as exc:
            raise unparsable_config(conf, exc) from exc
    return as_config(composed)


@contextlib.contextmanager
def sweep_context(*overrides: str, conf_dir: str | Path | None = None
                  ) -> Iterator[tuple[DictConfig, Any]]:
    """Hydra as ``-m`` sets it up, for code that drives its sweeper (the benchmark of
    the sweep's check, its tests): the multirun configuration of ``conf/`` with
    ``overrides``, and the ``HydraContext`` (config loader, callbacks) a sweeper's
    ``setup`` takes. Plugins imported inside the context are those Hydra instantiates
    (its plugin scan executes their modules again)."""
    from hydra._internal.callbacks import Callbacks
    from hydra.types import HydraContext, RunMode

    conf = Path(conf_dir) if conf_dir is not None else CONF_DIR
    register_configs(None, conf)
    hydra = GlobalHydra.instance()
    if hydra.is_initialized():
        hydra.clear()
    with initialize_config_dir(config_dir=str(conf.resolve()), version_base="1.3"):
        app = GlobalHydra.instance().hydra
        cfg = app.compose_config("config", list(overrides), run_mode=RunMode.MULTIRUN,
                                 with_log_configuration=False)
        yield cfg, HydraContext(config_loader=app.config_loader, callbacks=Callbacks(cfg))


def check_selected_yaml(overrides: list[str], conf_dir: str | Path | None = None, *,
                        config_dir: str | Path | None = None,
                        config_name: str = "config") -> None:
    """Parse, as YAML, the primary config (``conf/config.yaml``) and the file of each of
    its groups that the command line ``overrides`` select (``hypothesis=h3_fz_crucial``, a
    sweep's ``hypothesis=h1,h3``), else its default's, each where Hydra's search path
    finds it (:func:`search_path_dirs`: a lab's ``--config-dir``, given as
    ``config_dir``, and ``hydra.searchpath`` too).

    A stage script runs this before ``@hydra.main``, which reports a YAML syntax error
    as a traceback; a broken file no command selects is left to the command that does.

    Raises
    ------
    ConfigError
        Naming the first such file that is not valid YAML, with PyYAML's line and column,
        or an option no directory of the search path holds.
    """
    conf = Path(conf_dir) if conf_dir is not None else CONF_DIR
    config_name = config_name.removesuffix(".yaml")      # as Hydra takes it
    primary, sources = _search_path(conf, overrides, config_dir, config_name)
    check_overrides(overrides)
    if primary is None:
        return            # no file of it here (a structured config): Hydra's to compose
    dirs = [d for d in sources if d is not None]
    selected: dict[str, list[str]] = {}
    try:
        root = _parse(primary) or {}
        for entry in root.get("defaults", []) if isinstance(root, dict) else []:
            if isinstance(entry, dict):
                for group, option in entry.items():
                    if isinstance(group, str) and isinstance(option, str):
                        selected[group] = [option]
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise _not_yaml(primary.parent, primary, exc) from exc
    for arg in overrides:
        key, eq, value = arg.lstrip("+~").partition("=")
        if eq and "." not in key and "/" not in key and "(" not in value:
            options = _group_options(arg)
            if options is not None:
                selected[key] = options
    for group, options in selected.items():
        if group == "hydra" or not any((d / group).is_dir() for d in dirs):
            continue          # Hydra's own groups; a group unknown is Hydra's to name
        for option in options:
            # the first source that holds it, as Hydra's; one not read here may be it
            first = next((d for d in sources
                          if d is None or (d / group / f"{option}.yaml").is_file()), False)
            if first is None:
                continue
            if first is False:
                check_option(dirs, group, option)
                continue
            path = first / group / f"{option}.yaml"
            try:
                _parse(path)
            except (yaml.YAMLError, UnicodeDecodeError) as exc:
                raise _not_yaml(first, path, exc) from exc
            check_keys(path, group)
    check_keys(primary, "")


def search_path_dirs(conf: Path, overrides: list[str] | tuple[str, ...] = (),
                     config_dir: str | Path | None = None,
                     config_name: str = "config") -> list[Path]:
    """The config directories on Hydra's search path for the primary config directory
    ``conf``, in Hydra's order, whose first holding a group's option is the file composed:
    ``conf``, a ``--config-dir`` (``config_dir``), then each entry of ``hydra.searchpath``
    as the ``overrides`` give it (``hydra.searchpath=[file:///lab/conf]``), else as the
    primary config (``<config_name>.yaml``, the first of those two holding it) does.
    Relative paths are the working directory's, as Hydra reads them; a package
    (``pkg://lab.conf``) is its directory, and one Hydra finds unavailable (no
    ``__init__.py``) is passed over, as Hydra does. An entry that is no directory here (a
    zipped package, an interpolation Hydra resolves) is left out:
    :func:`check_selected_yaml` then leaves an option it may hold to Hydra."""
    return [d for d in _search_path(conf, overrides, config_dir, config_name)[1]
            if d is not None]


def _search_path(conf: Path, overrides: list[str] | tuple[str, ...],
                 config_dir: str | Path | None, config_name: str
                 ) -> tuple[Path | None, list[Path | None]]:
    """The primary config's file (None if neither ``conf`` nor ``config_dir`` holds one),
    and the directories of :func:`search_path_dirs` with None where an entry is none
    here."""
    dirs: list[Path | None] = [conf]
    if config_dir is not None:
        dirs.append(Path(os.path.abspath(config_dir)))
    primary = next((d / f"{config_name}.yaml" for d in dirs
                    if d is not None and (d / f"{config_name}.yaml").is_file()), None)
    searchpath: Any = None
    for ov in overrides:        # Hydra's key exactly: it reads no +hydra.searchpath=
        if ov.partition("=")[0] == "hydra.searchpath":
            try:
                searchpath = _override_parser().parse_override(ov).value()
            except HydraException:
                searchpath = None     # Hydra names it
            break
    else:
        with contextlib.suppress(OSError, UnicodeDecodeError, yaml.YAMLError, AttributeError):
            hydra = (_parse(primary) or {}).get("hydra") if primary else None
            searchpath = hydra.get("searchpath") if isinstance(hydra, dict) else None
    for entry in searchpath if isinstance(searchpath, list) else ():
        dirs += _source_dir(str(entry))
    return primary, dirs


def _source_dir(entry: str, cwd: str | Path | None = None) -> list[Path | None]:
    """The directory of a search path's entry (``file:///lab``, ``lab``, relative to
    ``cwd``, by default the working directory; ``pkg://lab.conf``) as one item; None for
    one that may hold configs but is no directory here (a zipped package, an
    interpolation, another scheme); no item for a package Hydra finds unavailable and
    passes over (not importable, no ``__init__.py``)."""
    if "${" in entry:
        return [None]
    scheme, sep, where = entry.partition("://")
    if not sep or scheme == "file":
        return [Path(os.path.abspath(Path(cwd or os.getcwd()) / (where if sep else entry)))]
    if scheme != "pkg":
        return [None]
    from importlib import resources

    try:             # Hydra's test of a package source (ImportlibResourcesConfigSource)
        files = resources.files(where.replace("/", ".").rstrip("."))
        available = any(f.name == "__init__.py" and f.is_file() for f in files.iterdir())
    except (ImportError, TypeError, ValueError, OSError):
        return []
    return [package_dir(where)] if available else []


def package_dir(module: str) -> Path | None:
    """The directory of the package ``module`` of a ``pkg://`` config source (``lab.conf``
    or ``lab/conf``, as Hydra reads it), or None if it is none here (not importable, zipped,
    a namespace package)."""
    from importlib import resources

    try:
        root = resources.files(module.replace("/", ".").rstrip("."))
    except (ImportError, TypeError, ValueError):
        return None
    return Path(str(root)) if isinstance(root, Path) and root.is_dir() else None


def _group_options(arg: str) -> list[str] | None:
    """The options a group override ``arg`` selects (``hypothesis=h3_fz_crucial``, a
    sweep ``hypothesis=h1,h3``, quoted ``'h3'``, a list ``[h1, h3]``) as Hydra's grammar
    reads them; None for an override it cannot parse (Hydra names it) or one that is no
    plain option (an interpolation)."""
    try:
        (ov,) = _override_parser().parse_overrides([arg])
        value = list(ov.sweep_string_iterator()) if ov.is_sweep_override() else ov.value()
    except HydraException:
        return None
    options = value if isinstance(value, list) else [value]
    if not all(isinstance(o, str) and o and "${" not in o for o in options):
        return None
    return options


def sweep_jobs(sweep_dir: str | Path) -> list[list[str]] | None:
    """The overrides of each job of the multirun in ``sweep_dir``, in job order
    (``<sweep_dir>/<job>/``), as Hydra's basic sweeper (and toothpbd's, which checks and
    then launches the same batch) splits its ``multirun.yaml``'s sweeper parameters and
    command line; None without a readable ``multirun.yaml``, for sweeps only a config
    loader can expand (``glob(...)``), or for job directories not named by the job's
    number (``hydra.sweep.subdir`` other than ``${hydra.job.num}``)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

    try:
        saved = yaml.safe_load((Path(sweep_dir) / "multirun.yaml").read_text(encoding="utf-8"))
        hydra = saved["hydra"]
        if str(hydra["sweep"]["subdir"]) != "${hydra.job.num}":
            return None       # job directories named otherwise: not matched by number
        params = (hydra.get("sweeper") or {}).get("params") or {}
        arguments = [f"{k}={v}" for k, v in params.items()] + list(hydra["overrides"]["task"])
        batches = BasicSweeper.split_arguments(
            _override_parser().parse_overrides(arguments), None)
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError, AttributeError,
            HydraException):
        return None
    return [list(job) for batch in batches for job in batch]


def check_option(dirs: list[Path], group: str, option: str) -> None:
    """Refuse ``option`` of the config ``group`` if it is neither a file
    ``<group>/<option>.yaml`` of a config directory of ``dirs`` (``conf/``, those of
    Hydra's search path: :func:`search_path_dirs`) nor registered (a dataset directory
    under ``paths.raw_root``), naming the nearest options, where Hydra would list every
    one (every directory under ``raw_root``, for a dataset).

    Raises
    ------
    ConfigError
        Key ``group``, value ``option``.
    """
    try:
        stored = [n.removesuffix(".yaml") for n in ConfigStore.instance().list(group)]
    except OSError:
        stored = []
    known = sorted({p.stem for d in dirs for p in (d / group).glob("*.yaml")} | set(stored))
    if option in known or "${" in option:
        return
    near = _nearest(option, known, n=3)
    hint = f"; did you mean {' or '.join(near)}?" if near else "."
    where = " or ".join(f"{d / group}/" for d in dirs if (d / group).is_dir()) \
        + (" or a directory with recordings under paths.raw_root" if group == "dataset" else "")
    listed = (f" The {len(known)} options: {', '.join(known)}" if len(known) <= 12 else
              f" ({len(known)} options)")
    raise ConfigError(group, option, f"is no {group} of {where}{hint}{listed}")


def check_overrides(overrides: list[str] | tuple[str, ...]) -> None:
    """Refuse a command-line override of a setting the schema does not declare
    (``validation.min_rowz=3``), with the nearest declared one, and a value the setting's
    type cannot take (``hypothesis.trials=10.5``, ``fce.keep_recordings=maybe``), each
    value of a sweep (``hypothesis.trials=10,10.5``) included, before Hydra composes:
    Hydra would advise adding the key with ``+``, which the schema then refuses, or print
    OmegaConf's conversion error; a top-level key that is neither a setting nor a config
    group (``seedz=1``), with the nearest. Overrides of Hydra's own settings
    (``hydra.*``, ``hydra/launcher=...``), of a config group (``hypothesis=h3_fz_crucial``)
    and deletions (``~key``) are Hydra's, as is a new key below a mapping the schema
    leaves open (``robustness.mechanisms.h3_fz_crucial=[...]``, which Hydra rightly
    tells to add with ``+``); an override Hydra's grammar cannot parse is left for Hydra
    to name.

    Raises
    ------
    ConfigError
        Naming the first such key and value.
    """
    parser = _override_parser()
    for arg in overrides:
        try:      # one by one: an argument that is none (``-cn``, its value) checks nothing
            (ov,) = parser.parse_overrides([arg])
        except HydraException:
            continue
        key = ov.key_or_group
        if ov.is_delete() or ov.package is not None or key.split(".")[0] == "hydra" \
                or "/" in key:
            continue
        if "." not in key and not _is_setting(key):
            if key in typing.get_type_hints(Config):
                continue        # a config group (hypothesis=h3_fz_crucial): Hydra's
            near = _nearest(key, list(typing.get_type_hints(Config)))
            raise ConfigError(key, (ov.input_line or "").partition("=")[2],
                              "is not a setting or config group (docs/configuration.md)"
                              + (f"; did you mean {near[0]}?" if near else ""))
        try:
            values = list(ov.sweep_iterator()) if ov.is_sweep_override() else [ov.value()]
        except HydraException:
            continue        # a sweep only a sweeper can list (interval)
        where = ("docs/fce.md" if re.split(r"[.\[]", key)[0] == "hypothesis"
                 else "docs/configuration.md")
        kind, known = _declared(key)
        if known is not None:
            parent, _, name = key.rpartition(".")
            near = _nearest(name, known)
            hint = f"; did you mean {parent + '.' if parent else ''}{near[0]}?" if near else ""
            raise ConfigError(key, (ov.input_line or "").partition("=")[2],
                              f"is not a setting ({where}){hint}")
        if kind not in _SCALAR_WORDS:
            continue
        for value in values:
            if value is None or (isinstance(value, str) and "${" in value):
                continue        # null for an optional setting is the schema's; interpolations
                                # are OmegaConf's to resolve
            if not _takes(kind, value):
                raise ConfigError(key, value, f"must be {_SCALAR_WORDS[kind]} ({where})")


def _nearest(name: str, known: list[str], n: int = 1) -> list[str]:
    """The ``n`` entries of ``known`` nearest to ``name`` (those it begins first, then
    :func:`difflib.get_close_matches`): the "did you mean" of a key or option."""
    starts = sorted((k for k in known if k.startswith(name) and k != name),
                    key=lambda k: (len(k), k))      # the shortest completion first
    return list(dict.fromkeys(starts + difflib.get_close_matches(name, known, n=n)))[:n]


def _is_setting(name: str) -> bool:
    """Whether the top-level ``name`` is a setting (``seed``) rather than a config group
    (``hypothesis``) or unknown (a group Hydra names)."""
    kind = typing.get_type_hints(Config).get(name)
    return kind is not None and not dataclasses.is_dataclass(_optional_of(kind))


def _declared(key: str) -> tuple[Any, list[str] | None]:
    """(declared type, None) of the dotted ``key`` in the schema, or (None, the keys
    declared beside it) where the schema declares no such key; (None, None) below a
    mapping or a list the schema leaves open."""
    schema: Any = Config
    for part in key.split("."):
        schema = _optional_of(schema)
        origin = typing.get_origin(schema)
        if dataclasses.is_dataclass(schema):
            hints = typing.get_type_hints(schema)
            if part not in hints:
                return None, list(hints)
            schema = hints[part]
        elif origin is dict:
            schema = typing.get_args(schema)[1]
        elif origin is list and part.isdigit():
            schema = typing.get_args(schema)[0]
        else:
            return None, None
    return _optional_of(schema), None


def _optional_of(schema: Any) -> Any:
    """``X`` of a declared ``X | None``, else ``schema``."""
    args = [a for a in typing.get_args(schema) if a is not type(None)]
    if typing.get_origin(schema) in (typing.Union, types.UnionType) and len(args) == 1:
        return args[0]
    return schema


def _takes(kind: type, value: Any) -> bool:
    """Whether OmegaConf converts the override ``value`` to a ``kind`` (int, float, bool)
    node, as composing would: text as :func:`_reads_as` reads it."""
    if isinstance(value, str):
        return _reads_as(value, kind)
    if kind is bool:
        return isinstance(value, bool | int)
    if isinstance(value, bool):
        return False
    return isinstance(value, int) if kind is int else isinstance(value, int | float)


def _package(text: str) -> str | None:
    """The ``# @package`` of a config file's header (its comment lines before any
    content, as Hydra reads them), or None."""
    for line in text.splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            break
        m = re.fullmatch(r"#\s*@package\s+(\S+)\s*", line)
        if m:
            return m.group(1)
    return None


def key_line(path: Path, key: str, group: str) -> int | None:
    """The line of ``path`` (a file of the config group ``group``, its content under the
    group) that gives the dotted ``key`` (``hypothesis.arms[1].policy.fz_mod``); None if
    the file does not give that key (or cannot be read: its own check reports that)."""
    if not key.startswith(f"{group}."):
        return None
    try:
        node = yaml.compose(path.read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)
    except (OSError, UnicodeDecodeError, yaml.YAMLError, ConfigError):
        return None
    line = None
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", key[len(group) + 1:]):
        if part.startswith("[") and isinstance(node, yaml.SequenceNode) \
                and int(part[1:-1]) < len(node.value):
            node = node.value[int(part[1:-1])]
        elif isinstance(node, yaml.MappingNode):
            match = [(k, v) for k, v in node.value if k.value == part]
            if not match:
                return None
            node = match[0][1]
            line = match[0][0].start_mark.line + 1
            continue
        else:
            return None
        line = node.start_mark.line + 1
    return line


def set_on_command_line(key: str, overrides: list[str] | tuple[str, ...] | None) -> str | None:
    """The override of ``overrides`` that sets ``key``, a key enclosing it or one inside
    it (``hypothesis.arms.1.policy.fz_mod=none`` for ``hypothesis.arms[1].policy.fz_mod``,
    ``hypothesis.arms=[...]`` too, and ``hypothesis.arms.1.name=a`` for
    ``hypothesis.arms``; not ``hypothesis=h3``, which chooses the file, but
    ``hypothesis={min_effect: 0.3}``, a mapping given to the group, for the keys it
    gives), or None."""
    dotted = re.sub(r"\[(\d+)\]", r".\1", key)
    for ov in overrides or ():
        name, _, value = ov.partition("=")
        name = name.lstrip("+~")
        # a top-level name that encloses the key is a group's option (hypothesis=h3)
        if name and (dotted == name or ("." in name and dotted.startswith(name + "."))
                     or name.startswith(dotted + ".")):
            return ov
        if name and "." not in name and dotted.startswith(name + ".") \
                and value.lstrip().startswith("{") and _mapping_gives(ov, dotted[len(name) + 1:]):
            return ov
    return None


@functools.lru_cache(maxsize=1)
def _override_parser() -> Any:
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return OverridesParser.create()


def _mapping_gives(override: str, dotted: str) -> bool:
    """Whether the mapping ``override`` gives its group (``hypothesis={min_effect: 0.3}``,
    as Hydra parses it: ``{min_effect:0.3}`` too, as a sweep's jobs write it) gives the
    key ``dotted`` within it, one enclosing it, or a list holding it (a list given
    replaces the file's whole); True if Hydra cannot parse it here (the command line is
    then the likelier source than the file)."""
    try:
        node: Any = _override_parser().parse_override(override).value()
    except Exception:   # whatever Hydra's grammar raises; the job's composition names it
        return True
    for part in dotted.split("."):
        if isinstance(node, list):
            return True
        if not isinstance(node, dict):
            return True                 # a value given where the key's mapping is
        if part not in node:
            return False
        node = node[part]
    return True


def group_dirs(sources: Any, group: str, cwd: str | Path | None = None) -> list[Path]:
    """The directories of config group ``group`` in Hydra's config ``sources``
    (``hydra.runtime.config_sources``; file and package sources, in the search path's
    order; a relative one from ``cwd``, Hydra's ``runtime.cwd``)."""
    return [r / group for r in _source_roots(sources, cwd)
            if r is not None and (r / group).is_dir()]


def _source_roots(sources: Any, cwd: str | Path | None) -> list[Path | None]:
    """The directory of each file or package source of ``sources``; None for one that
    is none here (:func:`_source_dir`)."""
    return [root for src in sources or () if src.get("schema") in ("file", "pkg")
            for root in _source_dir(f"{src['schema']}://{src['path']}", cwd)]


def option_file(sources: Any, group: str, option: str | None,
                cwd: str | Path | None = None) -> Path | None:
    """The file ``<group>/<option>.yaml`` that Hydra composed from its config ``sources``
    (``hydra.runtime.config_sources``: the first file or package source, in the search
    path's order, that holds it), or None (no option, a structured config, or a source
    before it that is no directory here, which may hold it)."""
    if not option:
        return None
    for root in _source_roots(sources, cwd):
        if root is None:
            return None
        if (root / group / f"{option}.yaml").is_file():
            return root / group / f"{option}.yaml"
    return None


def check_keys(path: Path, group: str) -> None:
    """Refuse what the YAML file ``path`` gives that its schema cannot take, naming the key
    with its file and line, where Hydra would name neither: a key the schema does not
    declare, with the nearest declared key (``paried``: did you mean ``paired``?); a
    boolean or number given as quoted text (``paired: "no"``, ``trials: '10'``), which
    OmegaConf would convert without a word, or as plain text that is none
    (``trials: ten``); a single value where the schema declares a list or a mapping
    (``counts: [9, 10]`` for ``[[9, 10], [0, 5]]``); a number with a fraction where the
    schema declares an integer (``trials: 10.5``). Interpolations (``${...}``) and
    ``???`` are left to OmegaConf. It reads the file before Hydra composes it;
    :func:`schema_keys` checks the composed configuration for keys added on the command
    line (``+key=value``).

    ``group``: the config group of the file (``hypothesis``), ``""`` for
    ``conf/config.yaml``. Its content sits under the group, or where a ``# @package``
    header puts it (``_global_``: the root; another package is not checked here).
    ``defaults`` (and, at the root, ``hydra``) are Hydra's keys.

    Raises
    ------
    ConfigError
        For the first such key, in the order of the file.
    """
    text = path.read_text(encoding="utf-8")
    package = _package(text)
    prefix = group if package in (None, "_group_") else "" if package == "_global_" else None
    schema = Config if prefix == "" else typing.get_type_hints(Config).get(prefix or "")
    if prefix is None or schema is None:
        return
    node = yaml.compose(text, Loader=_UniqueKeyLoader)
    hydra_keys = ("defaults", "hydra") if prefix == "" else ("defaults",)
    for key, line, v_node, kind, known in _walk(node, schema, prefix):
        own = key[len(prefix) + 1:] if prefix else key      # the key as the file spells it
        if re.split(r"[.\[]", own)[0] in hydra_keys:
            continue
        where = ("docs/fce.md" if re.split(r"[.\[]", key)[0] == "hypothesis"
                 else "docs/configuration.md")
        if known is not None:
            name = key.rsplit(".", 1)[-1]
            near = _nearest(name, known)
            hint = f"; did you mean {near[0]!r}?" if near else "."
            raise ConfigError(key, yaml.safe_load(yaml.serialize(v_node)),
                              f"is not a setting ({path}, line {line}){hint} The settings "
                              f"here: {', '.join(sorted(known))} ({where})")
        if isinstance(v_node, yaml.SequenceNode | yaml.MappingNode):
            given = "a list" if isinstance(v_node, yaml.SequenceNode) else "a mapping"
            raise ConfigError(key or group, yaml.safe_load(yaml.serialize(v_node)),
                              f"is {given} in {path}, line {line}, where the setting is "
                              f"{_shape(kind)} ({where})")
        if not isinstance(v_node, yaml.ScalarNode) or v_node.tag == "tag:yaml.org,2002:null" \
                or "${" in v_node.value or v_node.value == "???":
            continue
        container = typing.get_origin(kind) in (list, dict) or dataclasses.is_dataclass(kind)
        if container:
            what = "a list" if typing.get_origin(kind) is list else "a mapping"
            raise ConfigError(key, yaml.safe_load(yaml.serialize(v_node)),
                              f"is a single value in {path}, line {line}, where the setting "
                              f"is {what} ({where})")
        if kind is int and v_node.tag == "tag:yaml.org,2002:float":
            raise ConfigError(key, yaml.safe_load(yaml.serialize(v_node)),
                              f"is a number with a fraction in {path}, line {line}, where "
                              f"the setting is an integer ({where})")
        if kind in _SCALAR_WORDS and v_node.tag == "tag:yaml.org,2002:str":
            quoted = v_node.style in ("'", '"')
            if quoted or not _reads_as(v_node.value, kind):
                fix = "write it without quotes" if quoted else f"write {_SCALAR_WORDS[kind]}"
                what = f"{'quoted ' if quoted else ''}text"
                if not quoted and kind is int and _reads_as(v_node.value, float):
                    # 1e2: YAML 1.1 reads an exponent without a dot as text, and
                    # OmegaConf makes no integer of it
                    what = "a number in exponent form, which YAML reads as text,"
                    number = float(v_node.value)
                    if number.is_integer():
                        fix = f"write {int(number)}"
                raise ConfigError(key, v_node.value,
                                  f"is {what} in {path}, line {line}, where the setting is "
                                  f"{_SCALAR_WORDS[kind]}: {fix} ({where})")
        if _text_type(kind) and v_node.tag == "tag:yaml.org,2002:bool" and v_node.style is None:
            # YAML 1.1 reads an unquoted yes, no, on or off as a boolean, which OmegaConf
            # would turn into the text 'True' or 'False'
            name = key.rsplit(".", 1)[-1]
            raise ConfigError(key, v_node.value,
                              f"is a boolean to YAML in {path}, line {line} (it reads an "
                              f"unquoted {v_node.value} as true or false), where the setting "
                              f"is text: quote the word, {name}: \"{v_node.value}\" ({where})")


def _text_type(kind: Any) -> bool:
    """Whether the declared type ``kind`` is text (``str``, or ``str | None``)."""
    args = [a for a in typing.get_args(kind) if a is not type(None)]
    return kind is str or (typing.get_origin(kind) in (typing.Union, types.UnionType)
                            and args == [str])


_SCALAR_WORDS = {bool: "a boolean (true/false)", int: "an integer", float: "a number"}
# the texts OmegaConf itself reads as booleans (BooleanNode), any case
_BOOL_TEXTS = {"y", "n", "yes", "no", "true", "false", "on", "off"}


def _reads_as(text: str, kind: type) -> bool:
    """Whether OmegaConf converts the text ``text`` to a ``kind`` node of its own, as its
    ``IntegerNode``, ``FloatNode`` and ``BooleanNode`` do: a boolean word (``y``, ``off``,
    any case) or the text of an integer for a boolean, ``int(text)`` for an integer,
    ``float(text)`` for a number (``1e2``, which YAML 1.1 leaves as text)."""
    if kind is bool and text.strip().lower() in _BOOL_TEXTS:
        return True
    try:
        (int if kind in (int, bool) else float)(text)
    except ValueError:
        return False
    return True


def _walk(node: Any, schema: Any, key: str) -> list[tuple[str, int, Any, Any, list[str] | None]]:
    """(dotted key, line, value node, declared type, None) of every key of the YAML
    ``node`` that the dataclass ``schema`` (or one nested in it) declares as a leaf, and
    (…, None, the declared keys beside it) of every key it does not declare."""
    args = [a for a in typing.get_args(schema) if a is not type(None)]
    if typing.get_origin(schema) in (typing.Union, types.UnionType) and len(args) == 1:
        schema = args[0]
    origin, found = typing.get_origin(schema), []
    if dataclasses.is_dataclass(schema) and isinstance(node, yaml.MappingNode):
        hints = typing.get_type_hints(schema)
        for k_node, v_node in node.value:
            if k_node.tag == "tag:yaml.org,2002:merge" or not isinstance(k_node.value, str):
                continue
            name = f"{key}.{k_node.value}" if key else k_node.value
            if k_node.value in hints:
                found += _walk(v_node, hints[k_node.value], name)
            else:
                found.append((name, k_node.start_mark.line + 1, v_node, None, list(hints)))
    elif origin is list and isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            found += _walk(item, typing.get_args(schema)[0], f"{key}[{i}]")
    elif origin is dict and isinstance(node, yaml.MappingNode):
        for k_node, v_node in node.value:
            found += _walk(v_node, typing.get_args(schema)[1], f"{key}.{k_node.value}")
    elif isinstance(node, yaml.ScalarNode):
        found.append((key, node.start_mark.line + 1, node, schema, None))
    elif isinstance(node, yaml.SequenceNode | yaml.MappingNode) and (
            origin in (list, dict) or dataclasses.is_dataclass(schema)):
        # a list where the schema declares a mapping, or a mapping where it declares a list
        found.append((key, node.start_mark.line + 1, node, schema, None))
    return found


def _shape(kind: Any) -> str:
    return "a list" if typing.get_origin(kind) is list else "a mapping"


def _not_yaml(conf: Path, path: Path, exc: Exception) -> ConfigError:
    where = str(exc).replace('"<unicode string>"', str(path))
    return ConfigError(str(path.relative_to(conf).with_suffix("")).replace("/", "."),
                       path.name, f"{path} is not valid YAML: {where}")


def unparsable_config(conf: Path, exc: yaml.YAMLError) -> ConfigError:
    """The typed error of a composition that met YAML that does not parse: PyYAML names
    no file, so the files of ``conf`` are parsed again to name the first that fails."""
    for path in sorted(conf.rglob("*.yaml")):
        try:
            _parse(path)
        except (yaml.YAMLError, UnicodeDecodeError) as err:
            return _not_yaml(conf, path, err)
    return ConfigError("conf", str(conf), f"a file of the configuration is not valid YAML: {exc}")
