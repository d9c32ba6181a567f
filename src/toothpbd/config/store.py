"""Hydra's side of the configuration: the ConfigStore and composing ``conf/``.

Every entry point composes the configuration the same way: the stage scripts
through ``@hydra.main`` over ``conf/``, and the library's other entry points
(``toothpbd validate``/``info``, benchmarks, tests) through :func:`load_config`,
which composes the same ``conf/`` with the same schema.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from toothpbd.config.schema import Config

CONF_DIR = Path(__file__).resolve().parents[3] / "conf"
RECORDED_DATASET = {"generator": None, "groups": [], "leak_free": 0, "kinematic": None}


def configured_raw_root(conf_dir: str | Path | None = None) -> Path:
    """``paths.raw_root`` as ``conf/config.yaml`` sets it."""
    conf = Path(conf_dir) if conf_dir is not None else CONF_DIR
    return Path(yaml.safe_load((conf / "config.yaml").read_text())["paths"]["raw_root"])


def register_configs(raw_root: str | Path | None = None,
                     conf_dir: str | Path | None = None) -> None:
    """Register the schema, and every dataset directory that has no YAML of its own.

    A lab's recordings under ``<raw_root>/<name>/`` are then selectable as
    ``dataset=<name>`` without writing a config file (a recorded dataset: no
    generator). ``raw_root`` defaults to ``paths.raw_root`` of ``conf/config.yaml``,
    relative to the working directory (the repository root under ``dvc repro``);
    ``conf_dir`` defaults to the repository's ``conf/``.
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


def as_config(cfg: Any) -> Config:
    """The typed config object of a Hydra ``DictConfig`` (or a ``Config`` as is)."""
    if isinstance(cfg, Config):
        return cfg
    obj = OmegaConf.to_object(cfg)
    assert isinstance(obj, Config)
    return obj


def load_config(*overrides: str, conf_dir: str | Path | None = None,
                raw_root: str | Path | None = None) -> Config:
    """The composed, typed configuration of ``conf/`` with Hydra-style ``overrides``.

    The same composition as a stage script's (``conf/config.yaml`` over the
    schema), for use outside a Hydra app.
    """
    conf = Path(conf_dir) if conf_dir is not None else CONF_DIR
    register_configs(raw_root, conf)
    hydra = GlobalHydra.instance()
    if hydra.is_initialized():
        hydra.clear()
    with initialize_config_dir(config_dir=str(conf.resolve()), version_base="1.3"):
        composed = compose(config_name="config", overrides=list(overrides))
    return as_config(composed)
