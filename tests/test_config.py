"""The structured config rejects unknown keys, wrong types and unusable values by name."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

from conftest import REPO
from toothpbd.config import (
    Config,
    LearnConfig,
    SimulateConfig,
    TransformConfig,
    ValidationConfig,
    check_config,
    register_configs,
)
from toothpbd.errors import ConfigError


def _compose(overrides, raw_root="data/raw"):
    register_configs(raw_root)
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_default_config_composes_to_the_schema():
    cfg = _compose([])
    obj = OmegaConf.to_object(cfg)
    assert isinstance(obj, Config)
    check_config(obj)
    assert obj.dataset.name == "synthetic"
    # conf/ spells out every value (so DVC tracks it) and agrees with the schema defaults
    assert obj.validation == ValidationConfig()
    assert obj.transform == TransformConfig()
    assert obj.learn == LearnConfig()
    assert obj.simulate == SimulateConfig()


def test_unknown_key_is_an_error_naming_it():
    with pytest.raises((ConfigCompositionException, ConfigKeyError)) as info:
        _compose(["validation.max_gap_factr=3"])
    assert "max_gap_factr" in str(info.value) + str(info.value.__cause__)


def test_wrong_type_is_an_error_naming_the_key():
    with pytest.raises((ConfigCompositionException, ValidationError)) as info:
        _compose(["validation.min_rows=many"])
    assert "min_rows" in str(info.value) + str(info.value.__cause__)


def test_unusable_value_is_rejected_by_key():
    cfg = OmegaConf.to_object(_compose(["validation.max_gap_factor=-1"]))
    with pytest.raises(ConfigError, match=r"validation\.max_gap_factor=-1\.0"):
        check_config(cfg)
    cfg = OmegaConf.to_object(_compose(["dataset.kinematic.pose_rate_hz=0"]))
    with pytest.raises(ConfigError, match=r"dataset\.kinematic\.pose_rate_hz"):
        check_config(cfg)


def test_a_dataset_directory_is_selectable_without_a_config_file(tmp_path):
    (tmp_path / "lab_2026").mkdir()
    cfg = _compose(["dataset=lab_2026"], raw_root=tmp_path)
    assert cfg.dataset.name == "lab_2026"
    assert cfg.dataset.generator is None
