"""The structured config rejects unknown keys, wrong types and unusable values by name."""

from __future__ import annotations

import dataclasses
import re
import shutil
import typing
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

from conftest import REPO
from toothpbd.config import Config, check_config, load_config, register_configs
from toothpbd.errors import ConfigError
from toothpbd.experiments.params import ArmConfig, HypothesisConfig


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


def _schema_classes(cls, seen=None) -> dict[type, str]:
    """Every dataclass reachable from ``cls``, with the config path of its first use."""
    seen = {} if seen is None else seen
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        for arg in [hints[f.name], *typing.get_args(hints[f.name])]:
            for inner in [arg, *typing.get_args(arg)]:
                if dataclasses.is_dataclass(inner) and inner not in seen:
                    seen[inner] = f"{seen.get(cls, '')}{f.name}."
                    _schema_classes(inner, seen)
    return seen


#: keys of a hypothesis file whose absence has a meaning; the schema holds that meaning
OPTIONAL_KEYS = {
    "ArmConfig": {"policy"}, "CriterionConfig": {"op", "threshold"},
    "ThesisResultConfig": {"result", "verdict", "counts"},
    "HypothesisConfig": {"section", "factor", "p0", "min_effect", "paired", "test", "alpha",
                         "depends_on", "thesis"},
}


def test_every_setting_has_its_default_in_exactly_one_place():
    """conf/ holds every value; the schema holds none, except the optional keys of a
    hypothesis file, which no file repeats with the schema's value."""
    classes = _schema_classes(Config)
    assert len(classes) >= 20
    classes.setdefault(ArmConfig, "hypothesis.arms[i].")   # built by arm_config, not OmegaConf
    for cls, where in classes.items():
        defaulted = {f.name for f in dataclasses.fields(cls)
                     if f.default is not dataclasses.MISSING
                     or f.default_factory is not dataclasses.MISSING}
        assert defaulted == OPTIONAL_KEYS.get(cls.__name__, set()), (cls.__name__, where)
    schema = {f.name: (f.default if f.default is not dataclasses.MISSING else f.default_factory())
              for f in dataclasses.fields(HypothesisConfig) if f.name in OPTIONAL_KEYS[
                  "HypothesisConfig"]}
    for path in sorted((REPO / "conf" / "hypothesis").glob("*.yaml")):
        mapping = yaml.safe_load(path.read_text())
        for key, default in schema.items():
            if key in mapping:
                value = mapping[key]
                if dataclasses.is_dataclass(default):
                    default = dataclasses.asdict(default)
                    value = {**default, **value}
                assert value != default, f"{path.name}: {key} repeats the schema's default"


@pytest.mark.parametrize("group", ["dataset", "hypothesis", "rig", "demonstrator"])
def test_every_option_of_every_group_composes_without_a_missing_value(group):
    for path in sorted((REPO / "conf" / group).glob("*.yaml")):
        obj = OmegaConf.to_object(_compose([f"{group}={path.stem}"]))
        assert isinstance(obj, Config), path


def test_every_entry_point_composes_the_same_configuration():
    """Stage scripts compose conf/ with @hydra.main; the CLI, benchmarks and tests with
    load_config: the same file, the same schema, the same values."""
    from toothpbd.config import as_config, load_config

    assert load_config() == as_config(_compose([]))   # as the stages convert it
    for script in sorted((REPO / "stages").glob("*.py")):
        text = script.read_text()
        assert 'config_path="../conf", config_name="config"' in text, script.name
    for path in [*(REPO / "src" / "toothpbd").rglob("*.py"), *(REPO / "benchmarks").glob("*.py")]:
        text = path.read_text()
        assert "initialize_config_dir" not in text or path.name == "store.py", path


def test_unknown_key_is_an_error_naming_it():
    with pytest.raises((ConfigCompositionException, ConfigKeyError)) as info:
        _compose(["validation.max_gap_factr=3"])
    assert "max_gap_factr" in str(info.value) + str(info.value.__cause__)


def test_wrong_type_is_an_error_naming_the_key():
    with pytest.raises((ConfigCompositionException, ValidationError)) as info:
        _compose(["validation.min_rows=many"])
    assert "min_rows" in str(info.value) + str(info.value.__cause__)


@pytest.mark.parametrize("text", ["", "name: h_new\nstatement: x\n"])
def test_a_hypothesis_file_lacking_a_required_key_is_an_error_naming_it(tmp_path, text):
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    (conf / "hypothesis" / "h_new.yaml").write_text(text)
    with pytest.raises(ConfigError, match=r"config key hypothesis\.arms='\?\?\?': is missing") \
            as info:
        load_config("hypothesis=h_new", conf_dir=conf)
    for key in ("arms", "criterion", "prediction", "trials"):
        assert f"hypothesis.{key}" in str(info.value)
    assert ("hypothesis.name" in str(info.value)) == (text == "")


def test_the_missing_keys_found_with_the_unknown_ones_are_omegaconfs(tmp_path):
    """as_config finds the unknown and the missing keys in one walk: the missing ones are
    those OmegaConf.missing_keys finds, on a hypothesis file lacking some keys and an
    arm lacking its name, and with every value of the default configuration given."""
    from toothpbd.config.store import schema_keys

    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    (conf / "hypothesis" / "h_new.yaml").write_text(
        "name: h_new\nstatement: x\narms:\n  - name: ???\n    policy: {}\n  - ???\n")
    register_configs("data/raw")
    found = {}
    for overrides in (["hypothesis=h_new"], [], ["+robot.foo=1"]):
        with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
            cfg = compose(config_name="config", overrides=overrides)
        unknown, missing = schema_keys(cfg, skip="hydra")
        assert sorted(missing) == sorted(k for k in OmegaConf.missing_keys(cfg)
                                         if not k.startswith("hydra"))
        found[overrides[0] if overrides else ""] = unknown, set(missing)
    assert ({"hypothesis.arms[0].name", "hypothesis.arms[1]", "hypothesis.criterion"}
            <= found["hypothesis=h_new"][1])
    assert found[""] == ([], set())
    assert found["+robot.foo=1"] == (["robot.foo"], set())


H3_ARMS = ("arms:\n  - name: with_fz\n    policy: {}\n"
           "  - name: without_fz\n    policy: {fz_mode: none}\n")


@pytest.mark.parametrize(("arms", "key"), [
    ("arms:\n  - name: with_fz\n  - name: without_fz\n    polcy: {fz_mode: none}\n",
     "hypothesis.arms[1].polcy"),
    ("arms:\n  - name: with_fz\n  - policy: {fz_mode: none}\n", "hypothesis.arms[1].name"),
    ("arms:\n  - name: with_fz\n  - name: b\n    policy: [fz_mode, none]\n",
     "hypothesis.arms[1].policy"),
    ("arms:\n  - with_fz\n  - without_fz\n", "hypothesis.arms[0]"),
    ("arms:\n  - name: with_fz\n  - name:\n", "hypothesis.arms[1].name"),
    ("arms:\n  - name: with_fz\n  - name: [a]\n", "hypothesis.arms[1].name"),
    ("arms:\n  - name: with_fz\n  - name: true\n", "hypothesis.arms[1].name"),
])
def test_a_malformed_arm_is_an_error_naming_it(tmp_path, arms, key):
    """An arm of a hypothesis file is checked where it is built, so that the message
    names the arm (OmegaConf's own named only the key, e.g. polcy)."""
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    text = (conf / "hypothesis" / "h3_fz_crucial.yaml").read_text()
    assert H3_ARMS in text
    (conf / "hypothesis" / "h3_fz_crucial.yaml").write_text(text.replace(H3_ARMS, arms))
    with pytest.raises(ConfigError) as info:
        load_config("hypothesis=h3_fz_crucial", conf_dir=conf)
    assert info.value.key == key


def test_an_arm_without_a_policy_or_with_an_empty_one_is_the_working_policy(tmp_path):
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    text = (conf / "hypothesis" / "h3_fz_crucial.yaml").read_text()
    arms = ("arms:\n  - name: a\n    policy:\n  - name: b\n"
            "  - name: c\n    policy: {fz_mode: none}\n")
    (conf / "hypothesis" / "h3_fz_crucial.yaml").write_text(text.replace(H3_ARMS, arms))
    got = load_config("hypothesis=h3_fz_crucial", conf_dir=conf).hypothesis.arms
    assert [(a.name, a.policy) for a in got] == [("a", {}), ("b", {}), ("c", {"fz_mode": "none"})]


def test_an_arm_named_by_a_number_is_named_by_its_text(tmp_path):
    """As OmegaConf's str field did: an arm ``name: 3`` is the arm "3" (its recordings
    ``3_<trial>/``)."""
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    text = (conf / "hypothesis" / "h3_fz_crucial.yaml").read_text()
    arms = "arms:\n  - name: 3\n  - name: 4.5\n    policy: {fz_mode: none}\n"
    (conf / "hypothesis" / "h3_fz_crucial.yaml").write_text(text.replace(H3_ARMS, arms))
    got = load_config("hypothesis=h3_fz_crucial", conf_dir=conf).hypothesis.arms
    assert [a.name for a in got] == ["3", "4.5"]


def test_unusable_value_is_rejected_by_key():
    cfg = OmegaConf.to_object(_compose(["validation.max_gap_factor=-1"]))
    with pytest.raises(ConfigError, match=r"validation\.max_gap_factor=-1\.0"):
        check_config(cfg)
    cfg = OmegaConf.to_object(_compose(["validation.max_gap_factor=0.5"]))
    with pytest.raises(ConfigError, match=r"validation\.max_gap_factor=0\.5: must be > 1"):
        check_config(cfg)
    cfg = OmegaConf.to_object(_compose(["dataset=kinematic", "dataset.kinematic.pose_rate_hz=0"]))
    with pytest.raises(ConfigError, match=r"dataset\.kinematic\.pose_rate_hz"):
        check_config(cfg)


def test_a_dataset_directory_is_selectable_without_a_config_file(tmp_path):
    (tmp_path / "lab_2026").mkdir()
    cfg = _compose(["dataset=lab_2026"], raw_root=tmp_path)
    assert cfg.dataset.name == "lab_2026"
    assert cfg.dataset.generator is None


def test_a_dataset_name_of_no_file_or_directory_names_the_nearest(tmp_path):
    """Among forty lab directories, ``dataset=lab_2062`` names the nearest ones and how
    many there are, where Hydra listed every directory under ``raw_root``."""
    for i in range(40):
        (tmp_path / f"lab_{2020 + i}").mkdir()
    with pytest.raises(ConfigError) as info:
        load_config("dataset=lab_2062", raw_root=tmp_path)
    assert (info.value.key, info.value.value) == ("dataset", "lab_2062")
    message = str(info.value)
    assert "did you mean lab_20" in message and "lab_2052" in message
    # the 40 directories and the 3 files of conf/dataset/ (and any dataset another test of
    # this process registered)
    assert int(re.search(r"\((\d+) options\)", message).group(1)) >= 43
    assert "lab_2030" not in message
    with pytest.raises(ConfigError, match=r"'h3_fz': is no hypothesis.*mean h3_fz_crucial"):
        load_config("hypothesis=h1_working_policy,h3_fz")


def _conf_edited(tmp_path: Path, file: str, old: str, new: str) -> tuple[Path, Path]:
    """A copy of ``conf/`` with the one ``old`` of ``file`` replaced by ``new``: the copy's
    directory and the file edited."""
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    path = conf / file
    text = path.read_text()
    assert text.count(old) == 1
    path.write_text(text.replace(old, new))
    return conf, path


@pytest.mark.parametrize(("file", "old", "new", "key", "near"), [
    ("hypothesis/h3_fz_crucial.yaml", "paired: true", "paried: true", "hypothesis.paried",
     "paired"),
    ("hypothesis/h3_fz_crucial.yaml", "  measure: loosened", "  meaure: loosened",
     "hypothesis.criterion.meaure", "measure"),
    ("hypothesis/h3_fz_crucial.yaml", "  verdict: supported", "  verdict: supported\n  n: 3",
     "hypothesis.thesis.n", None),
    ("rig/default.yaml", "loose_slope_fraction:", "loose_slope_fractoin:",
     "rig.loose_slope_fractoin", "loose_slope_fraction"),
    ("config.yaml", "\nseed: 0\n", "\nseed: 0\nsed: 1\n", "sed", "seed"),
])
def test_a_key_the_schema_does_not_declare_is_named_with_its_file_and_line(
        tmp_path, file, old, new, key, near):
    """Hydra's ConfigKeyError names the key only; the error names the file, its line and
    the declared key nearest to it."""
    conf, path = _conf_edited(tmp_path, file, old, new)
    name = key.rsplit(".", 1)[-1]
    line = 1 + path.read_text()[:re.search(rf"^ *{name}:", path.read_text(), re.M).start()] \
        .count("\n")
    with pytest.raises(ConfigError) as err:
        load_config("hypothesis=h3_fz_crucial", conf_dir=conf)
    assert err.value.key == key
    assert f"({path}, line {line})" in str(err.value)
    assert (f"did you mean {near!r}?" in str(err.value)) if near else \
        "did you mean" not in str(err.value)


@pytest.mark.parametrize(("file", "old", "new", "key", "kind"), [
    ("hypothesis/h3_fz_crucial.yaml", "paired: true", 'paired: "no"', "hypothesis.paired",
     "a boolean"),
    ("hypothesis/h3_fz_crucial.yaml", "trials: 20", "trials: '10'", "hypothesis.trials",
     "an integer"),
    ("hypothesis/h3_fz_crucial.yaml", "min_effect: 0.25", 'min_effect: "0.25"',
     "hypothesis.min_effect", "a number"),
    ("rig/default.yaml", "crack_rate_per_s: 0.08", "crack_rate_per_s: '0.08'",
     "rig.crack_rate_per_s", "a number"),
    # plain text that is none: OmegaConf refuses it, without the file's line
    ("hypothesis/h3_fz_crucial.yaml", "trials: 20", "trials: ten", "hypothesis.trials",
     "an integer"),
    ("hypothesis/h3_fz_crucial.yaml", "paired: true", "paired: maybe", "hypothesis.paired",
     "a boolean"),
    # a number YAML 1.1 leaves as text, which OmegaConf reads as a float, not an integer
    ("hypothesis/h3_fz_crucial.yaml", "trials: 20", "trials: 1e2", "hypothesis.trials",
     "an integer"),
])
def test_a_boolean_or_number_written_as_quoted_text_is_named(tmp_path, file, old, new, key,
                                                             kind):
    """OmegaConf would read ``paired: "no"`` as false and ``trials: '10'`` as 10 without a
    word, and name no line for ``trials: ten``; the error names the key, the text, the
    file and its line, and the type."""
    conf, path = _conf_edited(tmp_path, file, old, new)
    line = 1 + path.read_text()[:path.read_text().index(new)].count("\n")
    with pytest.raises(ConfigError) as err:
        load_config("hypothesis=h3_fz_crucial", conf_dir=conf)
    assert err.value.key == key
    assert f"{path}, line {line}" in str(err.value)
    assert f"where the setting is {kind}" in str(err.value)
    assert repr(new.split(": ")[1].strip("'\"")) in str(err.value)


@pytest.mark.parametrize(("new", "fix"), [("trials: 1e2", "write 100"),
                                          ("trials: 3E1", "write 30"),
                                          ("trials: 1e-3", "write an integer")])
def test_an_integer_in_exponent_form_is_named_as_such_with_its_integer(tmp_path, new, fix):
    """YAML 1.1 reads ``1e2`` (no dot) as text and OmegaConf makes no integer of it: the
    error says it is a number in exponent form and gives the integer to write, where
    there is one."""
    conf, path = _conf_edited(tmp_path, "hypothesis/h3_fz_crucial.yaml", "trials: 20", new)
    with pytest.raises(ConfigError) as err:
        load_config("hypothesis=h3_fz_crucial", conf_dir=conf)
    assert err.value.key == "hypothesis.trials"
    line = 1 + path.read_text()[:path.read_text().index(new)].count("\n")
    assert f"is a number in exponent form, which YAML reads as text, in {path}, line " \
        f"{line}," in str(err.value)
    assert f"where the setting is an integer: {fix} (docs/fce.md)" in str(err.value)


@pytest.mark.parametrize(("old", "new", "value"), [
    ("trials: 20", "trials: ${oc.env:TOOTHPBD_NO_SUCH_VAR,12}", 12),
    ("trials: 20", "trials: '${oc.env:TOOTHPBD_NO_SUCH_VAR,12}'", 12),
    ("trials: 20", "trials: !!int '14'", 14),
    ("paired: true", "paired: y", True),
    ("paired: true", "paired: 'off'", None),     # quoted: refused (see above)
    ("min_effect: 0.25", "min_effect: 2.5e-1", 0.25),
    ("min_effect: 0.25", "min_effect: ${rig.loose_slope_fraction}", 0.35),
])
def test_what_omegaconf_reads_as_the_setting_s_type_still_composes(tmp_path, old, new, value):
    """Interpolations, explicit tags, OmegaConf's own boolean words and YAML-1.2 numbers
    pass the file's type check and compose as OmegaConf reads them; only quoted text for
    a boolean or number is refused."""
    conf, _ = _conf_edited(tmp_path, "hypothesis/h3_fz_crucial.yaml", old, new)
    key = old.split(":")[0]
    if value is None:
        with pytest.raises(ConfigError, match="is quoted text"):
            load_config("hypothesis=h3_fz_crucial", conf_dir=conf)
        return
    cfg = load_config("hypothesis=h3_fz_crucial", conf_dir=conf)
    assert getattr(cfg.hypothesis, key) == value


@pytest.mark.parametrize(("old", "new", "key", "what"), [
    ("  counts: [[9, 10], [0, 5]]", "  counts: [9, 10]", "hypothesis.thesis.counts[0]", "a list"),
])
def test_a_single_value_where_a_list_or_mapping_belongs_is_named(tmp_path, old, new, key,
                                                                  what):
    """OmegaConf refuses ``counts: [9, 10]`` (pairs meant) naming ``full_key: 0``; the
    error names the key, the file and its line."""
    conf, path = _conf_edited(tmp_path, "hypothesis/h3_fz_crucial.yaml", old, new)
    line = 1 + path.read_text()[:path.read_text().index(new)].count("\n")
    with pytest.raises(ConfigError) as err:
        load_config("hypothesis=h3_fz_crucial", conf_dir=conf)
    assert err.value.key == key
    assert f"{path}, line {line}, where the setting is {what}" in str(err.value)


def test_the_key_check_leaves_hydra_s_own_keys_and_package_headers_alone(tmp_path):
    """A group file inheriting another (``defaults``) and one placed by a ``# @package``
    header compose as Hydra composes them; under ``_global_`` a misspelled key is still
    named."""
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    (conf / "rig" / "stiff.yaml").write_text("defaults:\n  - default\n  - _self_\n"
                                             "fz_damage_effect: 0.2\n")
    assert load_config("rig=stiff", conf_dir=conf).rig.fz_damage_effect == 0.2
    body = (conf / "hypothesis" / "h3_fz_crucial.yaml").read_text() \
        .replace("name: h3_fz_crucial", "name: h_glob")
    nested = "".join(f"  {line}\n" if line else "\n" for line in body.splitlines())
    path = conf / "hypothesis" / "h_glob.yaml"
    path.write_text(f"# @package _global_\nhypothesis:\n{nested}")
    assert load_config("hypothesis=h_glob", conf_dir=conf).hypothesis.name == "h_glob"
    path.write_text(f"# @package _global_\nhypothesis:\n{nested}".replace("  paired:",
                                                                          "  paried:"))
    with pytest.raises(ConfigError) as err:
        load_config("hypothesis=h_glob", conf_dir=conf)
    assert err.value.key == "hypothesis.paried" and f"({path}, line " in str(err.value)


@pytest.mark.parametrize(("written", "said"), [
    ("Supported", []),
    # a boolean to YAML, which OmegaConf would turn into the text 'True': the error names
    # the word the file wrote and how to quote it
    ("yes", ["is a boolean to YAML in {path}, line", 'quote the word, verdict: "yes"']),
])
def test_a_thesis_verdict_is_one_of_the_verdicts_the_tests_give(tmp_path, written, said):
    from toothpbd.experiments import stats
    from toothpbd.experiments.params import THESIS_VERDICTS

    assert set(THESIS_VERDICTS) == {stats.SUPPORTED, stats.NOT_SUPPORTED, stats.INCONCLUSIVE, ""}
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    path = conf / "hypothesis" / "h3_fz_crucial.yaml"
    path.write_text(path.read_text().replace("verdict: supported", f"verdict: {written}"))
    with pytest.raises(ConfigError) as err:
        load_config("hypothesis=h3_fz_crucial", conf_dir=conf)
    assert err.value.key == "hypothesis.thesis.verdict" and err.value.value == written
    for part in said:
        assert part.format(path=path) in str(err.value)


def test_a_hypothesis_file_that_is_not_yaml_is_a_config_error_naming_it(tmp_path):
    # PyYAML names no file; the error does, and the other hypotheses still compose
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    (conf / "hypothesis" / "h_broken.yaml").write_text("name: h_broken\ntrials: [12\n")
    with pytest.raises(ConfigError) as err:
        load_config("hypothesis=h_broken", conf_dir=conf)
    assert err.value.key == "hypothesis.h_broken"
    assert "h_broken.yaml is not valid YAML" in str(err.value) and "line 2" in str(err.value)
    from toothpbd.pipeline.reproduce import check_hypothesis_file

    cfg = load_config("hypothesis=h3_fz_crucial", conf_dir=conf)
    check_hypothesis_file(cfg, "h3_fz_crucial", conf)      # the broken sibling is not read

    # a key given twice (OmegaConf refuses it, PyYAML would keep the last) names this
    # file and the line, not the broken sibling that sorts before it
    (conf / "hypothesis" / "h_twice.yaml").write_text(
        (conf / "hypothesis" / "h3_fz_crucial.yaml").read_text()
        .replace("name: h3_fz_crucial", "name: h_twice") + "min_effect: 0.5\n")
    with pytest.raises(ConfigError) as err:
        load_config("hypothesis=h_twice", conf_dir=conf)
    assert err.value.key == "hypothesis.h_twice"
    assert "duplicate key 'min_effect' (also on line" in str(err.value)
    assert "h_twice.yaml, line" in str(err.value)


@pytest.mark.parametrize(("override", "key", "value", "kind"), [
    ("hypothesis.trials=10.5", "hypothesis.trials", 10.5, "an integer"),
    ("hypothesis.trials=10,10.5", "hypothesis.trials", 10.5, "an integer"),   # a sweep
    ("seed=abc", "seed", "abc", "an integer"),
    ("fce.keep_recordings=maybe", "fce.keep_recordings", "maybe", "a boolean"),
    ("rig.sensor.force_noise_N=loud", "rig.sensor.force_noise_N", "loud", "a number"),
])
def test_an_override_its_setting_cannot_take_is_named_before_composing(override, key,
                                                                       value, kind):
    """Where OmegaConf's conversion error reached the user through Hydra, the
    override's key and the value that cannot be converted are named, for each value of a
    sweep too."""
    from toothpbd.config.store import check_overrides

    with pytest.raises(ConfigError) as info:
        check_overrides([override])
    assert (info.value.key, info.value.value) == (key, value)
    assert f"must be {kind}" in str(info.value)


@pytest.mark.parametrize("override", [
    "hypothesis.trials=12", "hypothesis.trials=10,20", "fce.keep_recordings=no",
    "rig.sensor.force_noise_N=1", "seed=range(0,3)", "hypothesis=h3_fz_crucial",
    "~hypothesis.thesis", "hydra.job.chdir=true",
    "fce.loose_slope_ratio=null", "paths.files.fce_tables.trials=t.parquet",
    "fce.loose_slope_ratio=${rig.loose_slope_fraction}", "hypothesis.trials=${seed}",
    "fce.keep_recordings='1'", "hypothesis='h3_fz_crucial'", "hypothesis=[h3_fz_crucial]",
])
def test_overrides_the_schema_takes_pass_the_override_check(override):
    """Values OmegaConf converts (an int for a float, ``no`` or '1' for a boolean),
    interpolations, sweeps, group selections (quoted, a list), deletions, Hydra's
    settings and null for an optional setting: each composes as well."""
    from toothpbd.config.store import check_overrides, check_selected_yaml

    check_overrides([override])
    check_selected_yaml([override])
    if not override.startswith(("~", "hydra.", "seed=range")) and "," not in override:
        load_config(override)      # (a sweep composes only under -m)


def test_an_argument_that_is_no_override_does_not_switch_the_check_off():
    """``-cn config seed=abc``: the flag and its value are skipped, the override checked."""
    from toothpbd.config.store import check_overrides

    with pytest.raises(ConfigError, match="seed='abc': must be an integer"):
        check_overrides(["-cn", "config", "seed=abc"])


def test_a_number_with_a_fraction_for_an_integer_in_a_file_is_named(tmp_path):
    """``trials: 10.5`` in a hypothesis file: the key, the file and its line, where
    OmegaConf's conversion error named no file."""
    conf, _ = _conf_edited(tmp_path, "hypothesis/h3_fz_crucial.yaml", "trials: 20",
                           "trials: 10.5")
    with pytest.raises(ConfigError) as info:
        load_config("hypothesis=h3_fz_crucial", conf_dir=conf)
    assert (info.value.key, info.value.value) == ("hypothesis.trials", 10.5)
    assert "h3_fz_crucial.yaml, line" in str(info.value)
    assert "where the setting is an integer" in str(info.value)


@pytest.mark.parametrize(("override", "near"), [
    ("validation.min_rowz=3", "validation.min_rows"),
    ("rig.sensor.force_nois_N=0.5", "rig.sensor.force_noise_N"),
    ("hypothesis.trialz=12", "hypothesis.trials"),
    ("seedz=1", "seed"),
    ("demonstrator.dwell=2", "demonstrator.dwell_s"),      # the shortest completion
    ("robustness.pair=3", "robustness.pairs"),
])
def test_an_override_of_an_undeclared_key_names_the_nearest_setting(override, near):
    """Hydra would advise adding the key with ``+``, which the schema then refuses."""
    from toothpbd.config import load_config
    from toothpbd.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        load_config(override)
    key, value = override.split("=")
    assert (info.value.key, info.value.value) == (key, value)
    assert f"did you mean {near}?" in str(info.value)


@pytest.mark.parametrize(("edit", "key", "says"), [
    (lambda t: "- a\n- b\n", "hypothesis", "is a list in {path}, line 1, where the setting "
     "is a mapping"),
    (lambda t: t.replace(H3_ARMS, "arms: {with_fz: {}, without_fz: {fz_mode: none}}\n"),
     "hypothesis.arms", "is a mapping in {path}, line 6, where the setting is a list"),
    (lambda t: t.replace("criterion:\n  measure: loosened", "criterion:\n  - measure: loosened"),
     "hypothesis.criterion", "is a list in {path}, line 12, where the setting is a mapping"),
])
def test_a_list_for_a_mapping_or_a_mapping_for_a_list_names_file_and_line(tmp_path, edit,
                                                                           key, says):
    """The shapes Hydra would report as a merge or validation error without the file:
    the whole file a list, the arms a mapping, the criterion a list."""
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    text = (conf / "hypothesis" / "h3_fz_crucial.yaml").read_text()
    assert H3_ARMS in text
    path = conf / "hypothesis" / "h_new.yaml"
    path.write_text(edit(text.replace("name: h3_fz_crucial", "name: h_new")))
    with pytest.raises(ConfigError) as info:
        load_config("hypothesis=h_new", conf_dir=conf)
    assert info.value.key == key
    assert says.format(path=path) in str(info.value)




def test_a_groups_file_is_the_first_file_source_that_holds_it(tmp_path):
    """As Hydra's search path finds a config: the first file source holding
    ``<group>/<option>.yaml``, past a package source and one without it."""
    from toothpbd.config.store import option_file

    for d in ("lab", "project"):
        (tmp_path / d / "hypothesis").mkdir(parents=True)
        (tmp_path / d / "hypothesis" / f"h_{d}.yaml").write_text("name: x\n")
    (tmp_path / "project" / "hypothesis" / "h_lab.yaml").write_text("name: x\n")
    sources = [{"path": "hydra.conf", "schema": "pkg", "provider": "hydra"},
               {"path": str(tmp_path / "lab"), "schema": "file", "provider": "main"},
               {"path": str(tmp_path / "project"), "schema": "file", "provider": "more"},
               {"path": "", "schema": "structured", "provider": "schema"}]
    assert option_file(sources, "hypothesis", "h_lab") == \
        tmp_path / "lab" / "hypothesis" / "h_lab.yaml"
    assert option_file(sources, "hypothesis", "h_project") == \
        tmp_path / "project" / "hypothesis" / "h_project.yaml"
    assert option_file(sources, "hypothesis", "h_none") is None
    assert option_file(sources, "hypothesis", None) is None
