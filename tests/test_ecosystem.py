"""DVC and Hydra as their users work them: launchers, sweeps, hypothesis files, datasets."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir

from conftest import REPO, default_config
from toothpbd.config import load_config, register_configs
from toothpbd.errors import ConfigError
from toothpbd.experiments.sweeps import collect_sweep
from toothpbd.pipeline import paths
from toothpbd.pipeline.provenance import check_provenance, write_provenance
from toothpbd.pipeline.reproduce import check_hypothesis_file, config_sha256

LAUNCHERS = sorted(p.stem for p in (REPO / "conf/hydra/launcher").glob("*.yaml"))
#: the Hydra plugin each launcher config builds on, and the module that provides it
PLUGINS = {"local": "hydra_plugins.hydra_joblib_launcher",
           "slurm": "hydra_plugins.hydra_submitit_launcher",
           "ray_local": "hydra_plugins.hydra_ray_launcher"}


# ------------------------------------------------------------------ launchers


def test_no_launcher_config_names_itself_in_its_defaults():
    """`defaults: [ray]` in conf/hydra/launcher/ray.yaml is that file itself (RecursionError
    when composed): each file's defaults must name another config."""
    for name in LAUNCHERS:
        mapping = yaml.safe_load((REPO / "conf/hydra/launcher" / f"{name}.yaml").read_text())
        parents = [d if isinstance(d, str) else next(iter(d)) for d in mapping["defaults"]]
        assert name not in parents, name
    assert set(LAUNCHERS) == set(PLUGINS)


@pytest.mark.parametrize("name", LAUNCHERS)
def test_every_launcher_config_composes(name):
    if importlib.util.find_spec(PLUGINS[name].split(".")[0]) is None or \
            importlib.util.find_spec(PLUGINS[name]) is None:
        extra = {"slurm": "slurm", "ray_local": "ray"}.get(name, "")
        pytest.skip(f"{PLUGINS[name]} is not installed (pip install -e '.[{extra}]')")
    register_configs()
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"hydra/launcher={name}"],
                      return_hydra_config=True)
    assert cfg.hydra.launcher._target_.startswith(PLUGINS[name] + ".")


@pytest.mark.slow
def test_a_two_job_sweep_on_a_local_ray_instance(tmp_path):
    """Runs only where `.[ray]` is installed: two jobs of a reproduce multirun on Ray."""
    pytest.importorskip("ray")
    pytest.importorskip("hydra_plugins.hydra_ray_launcher")
    models = tmp_path / "models"
    _write_policy(models)
    r = subprocess.run(
        [sys.executable, str(REPO / "stages" / "reproduce.py"), "-m", "hydra/launcher=ray_local",
         "hypothesis=h1_working_policy", "hypothesis.trials=5,6", f"paths.models_dir={models}",
         f"hydra.sweep.dir={tmp_path / 'sweep'}"],
        cwd=tmp_path, capture_output=True, text=True, check=False, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    table, skipped = collect_sweep(tmp_path / "sweep")
    assert len(table) == 2 and not skipped
    assert sorted(table["working_met"].str.split("/").str[1].astype(int)) == [5, 6]


def _write_policy(out: Path) -> None:
    """The pig-jaw buccal policy of the FCE tests (tests/fce_models.py), into ``out``."""
    from fce_models import write_policy

    out.mkdir(parents=True, exist_ok=True)
    write_policy(out)


# --------------------------------------------------------------------- collect


def _fce_result(hypothesis: str, k: int, n: int) -> dict:
    return {"hypothesis": hypothesis, "verdict": "supported", "arms": {"working": {}},
            "test": {"test": "binomial", "p_value": 0.01, "effect": 0.3,
                     "rates": [{"k": k, "n": n}]}}


def test_collect_skips_files_that_are_not_sweep_results(tmp_path):
    sweep = tmp_path / "sweep"
    for job, m in (("0", _fce_result("h1", 4, 5)), ("1", {"accuracy": 0.9}),
                   ("2", _fce_result("h1", 6, 6))):
        (sweep / job).mkdir(parents=True)
        (sweep / job / "metrics.json").write_text(json.dumps(m))
    (sweep / "3").mkdir()
    (sweep / "3" / "metrics.json").write_text("not json")
    table, skipped = collect_sweep(sweep)
    assert list(table["job"]) == ["0", "2"]
    assert list(table["working_met"]) == ["4/5", "6/6"]
    assert [p.parent.name for p, _ in skipped] == ["1", "3"]
    assert "not an FCE result" in skipped[0][1] and "JSON" in skipped[1][1]
    shutil.rmtree(sweep / "0")
    shutil.rmtree(sweep / "2")
    from toothpbd.errors import DatasetError

    with pytest.raises(DatasetError, match="no job with an FCE result"):
        collect_sweep(sweep)


def test_collect_names_trials_the_test_left_out_and_jobs_without_a_result(tmp_path):
    """"met/used of n trials" where the test used fewer trials than ran, as the stage's
    line says; a job the multirun launched that wrote no result is a "no result" row."""
    from toothpbd.errors import DatasetError

    sweep = tmp_path / "sweep"
    (sweep / "0").mkdir(parents=True)
    m = _fce_result("h1", 4, 9) | {"arms": {"working": {"trials": 10}}}
    (sweep / "0" / "metrics.json").write_text(json.dumps(m))
    (sweep / "1").mkdir()
    table, skipped = collect_sweep(sweep, [["hypothesis.trials=10"], ["hypothesis.trials=12"]])
    assert list(table["working_met"].fillna("")) == ["4/9 of 10 trials", ""]
    assert list(table["verdict"]) == ["supported", "no result"]
    assert table["overrides"][1] == "hypothesis.trials=12"
    assert [(p.name, "failed" in r) for p, r in skipped] == [("1", True)]
    # a job whose metrics.json is no FCE result is named once, with that reason
    (sweep / "1" / "metrics.json").write_text(json.dumps({"arms": [], "hypothesis": "h",
                                                          "verdict": "x", "test": {"rates": []}}))
    table, skipped = collect_sweep(sweep, [["hypothesis.trials=10"], ["hypothesis.trials=12"]])
    assert list(table["job"]) == ["0"]
    assert [(p.parent.name, "not an FCE result" in r) for p, r in skipped] == [("1", True)]
    (sweep / "0" / "metrics.json").unlink()
    (sweep / "1" / "metrics.json").unlink()
    with pytest.raises(DatasetError, match="launched 2 jobs, none with a result: 0: hyp"):
        collect_sweep(sweep, [["hypothesis.trials=10"], ["hypothesis.trials=12"]])


# ----------------------------------------------------------------- hypotheses


@pytest.mark.parametrize("path", sorted((REPO / "conf/hypothesis").glob("*.yaml")),
                         ids=lambda p: p.stem)
def test_every_hypothesis_file_is_named_after_itself_with_its_own_thesis_block(path):
    c = default_config(f"hypothesis={path.stem}")
    check_hypothesis_file(c, path.stem)
    assert c.hypothesis.name == path.stem


def test_a_name_that_is_not_the_file_name_is_an_error_naming_both():
    c = default_config("hypothesis=h3_fz_crucial", "hypothesis.name=h1_working_policy")
    with pytest.raises(ConfigError) as err:
        check_hypothesis_file(c, "h3_fz_crucial")
    assert "h3_fz_crucial.yaml" in str(err.value) and "'h1_working_policy'" in str(err.value)


def test_a_name_set_on_the_command_line_is_blamed_on_the_command_line():
    c = default_config("hypothesis=h3_fz_crucial", "hypothesis.name=h1_working_policy")
    with pytest.raises(ConfigError) as err:
        check_hypothesis_file(c, "h3_fz_crucial",
                              overrides=["hypothesis=h3_fz_crucial",
                                         "hypothesis.name=h1_working_policy"])
    assert "the command line sets it (hypothesis.name=h1_working_policy)" in str(err.value)
    assert "names itself" not in str(err.value)


@pytest.mark.parametrize(("override", "where"), [
    (None, "{conf}/hypothesis/h_new.yaml, line {line}"),
    ("hypothesis.arms.1.policy.fz_mode=nowhere",
     "set on the command line: hypothesis.arms.1.policy.fz_mode=nowhere"),
    ("hypothesis.arms=[{name: a, policy: {}}, {name: b, policy: {fz_mode: nowhere}}]",
     "set on the command line: hypothesis.arms=["),
])
def test_a_refused_factor_names_the_file_and_line_or_the_override_that_gives_it(
        tmp_path, override, where):
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    text = (REPO / "conf/hypothesis/h3_fz_crucial.yaml").read_text()
    text = text.replace("name: h3_fz_crucial", "name: h_new").replace(
        "{fz_mode: none}", "{fz_mode: nowhere}")
    text = text[:text.index("thesis:")] if "thesis:" in text else text
    (conf / "hypothesis" / "h_new.yaml").write_text(text)
    line = 1 + text.splitlines().index("    policy: {fz_mode: nowhere}")
    overrides = ["hypothesis=h_new", *([override] if override else [])]
    c = load_config(*overrides, conf_dir=conf)
    with pytest.raises(ConfigError) as err:
        check_hypothesis_file(c, "h_new", conf_dir=conf, overrides=overrides)
    assert err.value.key == "hypothesis.arms[1].policy.fz_mode"
    assert f"({where.format(conf=conf, line=line)}" in str(err.value), str(err.value)


def test_a_stage_run_from_a_labs_own_config_dir_names_its_hypothesis_file(tmp_path):
    """Under Hydra the hypothesis file is the one the job was composed from (a lab's own
    ``--config-dir``), not the project's file of that name."""
    from hydra.core.hydra_config import HydraConfig

    from toothpbd.config import sweep_context
    from toothpbd.pipeline import runtime

    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    path = conf / "hypothesis" / "h3_fz_crucial.yaml"
    text = path.read_text().replace("{fz_mode: none}", "{fz_mode: nowhere}")
    path.write_text(text)
    line = 1 + text.splitlines().index("    policy: {fz_mode: nowhere}")
    with sweep_context("hypothesis=h3_fz_crucial", conf_dir=conf) as (cfg, _):
        HydraConfig.instance().set_config(cfg)
        try:
            assert runtime.option_file("hypothesis") == path
            with pytest.raises(ConfigError) as err:
                check_hypothesis_file(load_config("hypothesis=h3_fz_crucial", conf_dir=conf),
                                      "h3_fz_crucial", overrides=["hypothesis=h3_fz_crucial"])
        finally:
            HydraConfig.instance().cfg = None
    assert f"({path}, line {line})" in str(err.value)
    assert runtime.option_file("hypothesis") is None          # outside Hydra


def test_a_copied_thesis_block_is_found_on_hydras_whole_search_path(tmp_path):
    """A lab's hypothesis file in a directory of its own on Hydra's search path, copied
    from H3 with its thesis block kept, is refused as a copy of the project's H3, and H3
    beside it as well, naming both files (as two files of one directory are); a lab file
    of H3's own name is the same hypothesis, shadowed, not a copy."""
    from hydra.core.hydra_config import HydraConfig

    from hydra_plugins.toothpbd_sweeper.sweeper import typed_config
    from toothpbd.config import sweep_context

    lab = tmp_path / "lab"
    (lab / "hypothesis").mkdir(parents=True)
    text = (REPO / "conf/hypothesis/h3_fz_crucial.yaml").read_text()
    (lab / "hypothesis" / "h_lab.yaml").write_text(text.replace("name: h3_fz_crucial",
                                                                "name: h_lab"))
    (lab / "hypothesis" / "h3_fz_crucial.yaml").write_text(text)
    ours, theirs = lab / "hypothesis" / "h_lab.yaml", REPO / "conf/hypothesis/h3_fz_crucial.yaml"
    for choice, own, other in (("h_lab", ours, theirs), ("h3_fz_crucial", theirs, ours)):
        overrides = [f"hypothesis={choice}", f"hydra.searchpath=[file://{lab}]"]
        with sweep_context(*overrides, conf_dir=REPO / "conf") as (cfg, _):
            HydraConfig.instance().set_config(cfg)
            try:
                c = typed_config(cfg)           # as Hydra composed it
                assert c.hypothesis.name == choice
                with pytest.raises(ConfigError) as err:
                    check_hypothesis_file(c, choice, overrides=overrides)
            finally:
                HydraConfig.instance().cfg = None
        assert err.value.key == "hypothesis.thesis.result"
        assert f"{own} repeats the thesis block of {other}" in str(err.value)


def test_a_hypothesis_in_a_sub_directory_is_told_it_cannot_match_its_name(tmp_path):
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    (conf / "hypothesis" / "sub").mkdir()
    path = conf / "hypothesis" / "sub" / "h9.yaml"
    path.write_text((REPO / "conf/hypothesis/h4_residual_fz.yaml").read_text()
                    .replace("name: h4_residual_fz", "name: h9"))
    c = load_config("hypothesis=sub/h9", conf_dir=conf)
    with pytest.raises(ConfigError) as err:
        check_hypothesis_file(c, "sub/h9", conf_dir=conf, overrides=["hypothesis=sub/h9"])
    assert f"{path} names itself 'h9'" in str(err.value)
    assert "a name has no '/': move the file into hypothesis/ itself" in str(err.value)


def test_a_refusal_the_command_line_caused_is_not_blamed_on_the_file():
    """An override inside the refused key (an arm's name, for "arm names must differ")
    is named, and so is a mapping given to the group that gives the key; a key the file
    does not give (the criterion's op, which a measure set on the command line needs)
    gets no line of the file."""
    for overrides, key, where in (
            (["hypothesis.arms.1.name=with_fz"], "hypothesis.arms",
             "(set on the command line: hypothesis.arms.1.name=with_fz)"),
            (["hypothesis={min_effect: -3}"], "hypothesis.min_effect",
             "(set on the command line: hypothesis={min_effect: -3})"),
            # as a sweep's job writes it (Hydra's own spelling, which YAML reads otherwise)
            (["hypothesis={min_effect:-3}"], "hypothesis.min_effect",
             "(set on the command line: hypothesis={min_effect:-3})"),
            # a list given replaces the file's: the arm's goal is the command line's
            (["hypothesis={arms:[{name:a},{name:b,policy:{fz_mode:nowhere}}]}"],
             "hypothesis.arms[1].policy.fz_mode",
             "(set on the command line: hypothesis={arms:[{name:a},"),
            (["hypothesis.criterion.measure=slope_ratio"], "hypothesis.criterion.op", None)):
        c = default_config("hypothesis=h3_fz_crucial", *overrides)
        with pytest.raises(ConfigError) as err:
            check_hypothesis_file(c, "h3_fz_crucial",
                                  overrides=["hypothesis=h3_fz_crucial", *overrides])
        assert err.value.key == key
        assert (where in str(err.value)) if where else "line" not in str(err.value), \
            str(err.value)


def test_a_copied_thesis_block_is_an_error_naming_both_files(tmp_path):
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf" / "hypothesis", conf / "hypothesis")
    copy = conf / "hypothesis" / "h8_new.yaml"
    text = (REPO / "conf/hypothesis/h3_fz_crucial.yaml").read_text()
    copy.write_text(text.replace("name: h3_fz_crucial", "name: h8_new"))
    c = default_config("hypothesis=h3_fz_crucial", "hypothesis.name=h8_new")
    with pytest.raises(ConfigError) as err:
        check_hypothesis_file(c, "h8_new", conf_dir=conf)
    assert "h8_new.yaml" in str(err.value) and "h3_fz_crucial.yaml" in str(err.value)
    # without the block (as the README says) the copy is accepted
    empty = dataclasses.replace(c.hypothesis, thesis=type(c.hypothesis.thesis)())
    check_hypothesis_file(dataclasses.replace(c, hypothesis=empty), "h8_new", conf_dir=conf)


def test_the_stage_refuses_a_hypothesis_named_after_another(tmp_path):
    r = subprocess.run(
        [sys.executable, str(REPO / "stages" / "reproduce.py"), "hypothesis=h3_fz_crucial",
         "hypothesis.name=h1_working_policy"],
        cwd=tmp_path, capture_output=True, text=True, check=False)
    assert r.returncode == 1
    # the command line gave the name, not the file: the error says so
    assert "must equal its file's name 'h3_fz_crucial'" in r.stderr
    assert "the command line sets it (hypothesis.name=h1_working_policy)" in r.stderr
    assert not (tmp_path / "data").exists() and not (tmp_path / "metrics").exists()


def test_the_config_hash_covers_what_a_result_depends_on_and_nothing_else():
    base = config_sha256(default_config("hypothesis=h3_fz_crucial"))
    assert base == config_sha256(default_config("hypothesis=h3_fz_crucial",
                                                "execution.n_jobs=1", "fce.out_dir=/x",
                                                "paths.models_dir=/y"))
    for changed in ("seed=1", "rig.fz_damage_effect=0.1", "hypothesis.trials=12",
                    "transform.filter_tau_s=0.3", "learn.policy_components=3"):
        assert config_sha256(default_config("hypothesis=h3_fz_crucial", changed)) != base, \
            changed


# ------------------------------------------------------------------- datasets


def test_paths_of_another_dataset_than_the_pipelines_move_under_runs_root(tmp_path,
                                                                          monkeypatch):
    monkeypatch.chdir(tmp_path)
    p = default_config().paths
    assert paths.for_run(p, "mylab") is p                  # no params.yaml: no pipeline
    (tmp_path / "params.yaml").write_text("dataset: synthetic\nhypotheses: []\n")
    assert paths.for_run(p, "synthetic") is p
    q = paths.for_run(p, "mylab")
    root = Path(p.runs_root) / "mylab"
    assert Path(q.processed_dir) == root / p.processed_dir
    assert Path(q.models_dir) == root / p.models_dir
    assert Path(q.plots_dir) == root / p.plots_dir and Path(q.metrics_dir) == root / p.metrics_dir
    assert paths.dataset_dir(p, "mylab") == Path(p.raw_root) / "mylab"   # read in place
    assert "runs/mylab" in paths.scope_note(p, q, "mylab")


def test_models_of_another_dataset_are_an_error_naming_both(tmp_path):
    p = default_config().paths
    write_provenance(paths.provenance(tmp_path, p), "synthetic")
    check_provenance(tmp_path, p, "synthetic", "the models", "run learn_gmr")
    with pytest.raises(ConfigError) as err:
        check_provenance(tmp_path, p, "mylab", "the models", "run learn_gmr dataset=mylab")
    assert "'synthetic'" in str(err.value) and "'mylab'" in str(err.value)
    check_provenance(tmp_path / "none", p, "mylab", "the models", "")   # no file: as they are


def test_simulate_stops_on_models_learned_from_another_dataset(tmp_path):
    from toothpbd.pipeline.simulate import simulate

    models = tmp_path / "models"
    _write_policy(models)
    write_provenance(paths.provenance(models, default_config().paths), "fixture")
    with pytest.raises(ConfigError) as err:
        simulate(default_config("dataset=kinematic", f"paths.models_dir={models}",
                                f"paths.processed_dir={tmp_path}/p",
                                f"paths.metrics_dir={tmp_path}/m"))
    assert "'fixture'" in str(err.value) and "'kinematic'" in str(err.value)
    assert not (tmp_path / "p").exists() and not (tmp_path / "m").exists()
