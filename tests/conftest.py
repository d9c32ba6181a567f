"""Shared fixtures: small generated recordings with known content."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from fce_models import write_policy
from toothpbd.config import Config, load_config
from toothpbd.world.kinematic import SyntheticDemo, generate_demo, write_demo
from toothpbd.world.recorder import record_dataset

REPO = Path(__file__).resolve().parents[1]



def default_config(*overrides: str) -> Config:
    """The composed, typed configuration of ``conf/`` with ``overrides``."""
    return load_config(*overrides, conf_dir=REPO / "conf")


#: the configuration every test starts from: ``conf/`` as the stages compose it
CFG = default_config()
SMALL = replace(default_config("dataset=kinematic").dataset.kinematic, n_demos=1, duration_s=8.0,
                pose_rate_hz=80.0, wrench_rate_hz=100.0)
TOPICS = {"pose": CFG.topics.pose, "wrench": CFG.topics.wrench}


def small_demo(seed: int = 0, **overrides) -> SyntheticDemo:
    """A generated 8-s demonstration (pose 80 Hz, wrench 100 Hz)."""
    return generate_demo("demo_00", replace(SMALL, **overrides), np.random.default_rng(seed))


def write_small(root: Path, fmt: str = "parquet", seed: int = 0, **overrides) -> Path:
    """Write a small valid demonstration under ``root`` and return its directory."""
    return write_demo(small_demo(seed, **overrides), root, fmt)


def edit_setup(demo_dir: Path, **changes) -> None:
    path = demo_dir / "setup.yaml"
    mapping = yaml.safe_load(path.read_text())
    for key, value in changes.items():
        if value is None:
            mapping.pop(key, None)
        else:
            mapping[key] = value
    path.write_text(yaml.safe_dump(mapping, sort_keys=False))


@pytest.fixture
def demo_dir(tmp_path: Path) -> Path:
    return write_small(tmp_path / "ds")


@pytest.fixture(scope="session")
def default_dataset(tmp_path_factory) -> Path:
    """The default dataset of the ``demonstrate`` stage, generated once per test session."""
    cfg = default_config()
    out = tmp_path_factory.mktemp("synthetic")
    record_dataset(out, cfg.dataset, cfg.rig, cfg.demonstrator, cfg.seed)
    return out


@pytest.fixture(scope="session")
def models_dir(tmp_path_factory) -> Path:
    """A pig-jaw buccal policy learned from minimum-jerk primitives with a periodic F_z
    (:func:`fce_models.write_policy`)."""
    return write_policy(tmp_path_factory.mktemp("models"))
