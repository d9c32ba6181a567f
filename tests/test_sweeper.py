"""The sweeper of `-m` runs (src/hydra_plugins/toothpbd_sweeper): it checks a batch of jobs
as Hydra's BasicSweeper does, composing fewer of them."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from omegaconf import OmegaConf

from conftest import REPO
from toothpbd.config import sweep_context

BASE = ["hypothesis=h3_fz_crucial"]


@pytest.fixture(scope="module")
def sweepers():
    """The toothpbd sweeper and Hydra's basic one, set up on one multirun configuration."""
    with sweep_context(*BASE, conf_dir=REPO / "conf") as (cfg, context):
        assert cfg.hydra.sweeper._target_.endswith("ToothpbdSweeper")   # conf/config.yaml
        from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

        from hydra_plugins.toothpbd_sweeper.sweeper import ToothpbdSweeper

        out = []
        for cls in (ToothpbdSweeper, BasicSweeper):
            s = cls(max_batch_size=None)
            s.setup(hydra_context=context, task_function=lambda c: None, config=cfg)
            out.append(s)
        yield out


def _outcome(sweeper, batch):
    """None if ``batch`` passes the check, else the exception's type and message."""
    try:
        sweeper.validate_batch_is_legal(batch)
    except Exception as exc:   # whatever Hydra raises, compared between the two sweepers
        return type(exc).__name__, str(exc)
    return None


def _jobs(*values):
    return [[*BASE, f"rig.fz_damage_effect={v}", "hypothesis.trials=10"] for v in values]


BATCHES = {
    "values": _jobs(0.3, 0.45, 0.6, 0.75),
    "a value the schema refuses, third": _jobs(0.3, 0.45, "abc", 0.75),
    "an integer key given a float": [[*BASE, f"hypothesis.trials={n}"] for n in (10, 12.5)],
    "a key the schema does not declare": [[*BASE, "rig.fz_damage_efect=0.3"],
                                          [*BASE, "rig.fz_damage_efect=0.4"]],
    "group options": [["hypothesis=h3_fz_crucial", "seed=1"],
                      ["hypothesis=h1_working_policy", "seed=1"],
                      ["hypothesis=h3_fz_crucial", "seed=2"]],
    "an option that does not exist": [["hypothesis=h3_fz_crucial"], ["hypothesis=h99_none"]],
    "an added key (refused in the job, by toothpbd.config)": [[*BASE, "+extra=1"],
                                                              [*BASE, "+extra=2"]],
    "a deleted key": [[*BASE, "~seed"], [*BASE, "seed=3"]],
    "a deleted key that is not there": [[*BASE, "~nothing"]],
    "different keys per job": [[*BASE, "seed=1"], [*BASE, "rig.max_damage=0.9"],
                               [*BASE, "rig.max_damage=x"]],
    # a job that sets a mapping (or null where one is) must not change what the next is
    # checked against
    "a mapping set to null, then to a mapping": [
        [*BASE, "hypothesis.arms.1.policy=null"],
        [*BASE, "hypothesis.arms.1.policy={lingual_goal_rad: 0.3}"]],
    "a number where a mapping is, then a mapping": [
        [*BASE, "hypothesis.arms.1.policy=5"],
        [*BASE, "hypothesis.arms.1.policy={lingual_goal_rad: 0.3}"]],
    "a group's mapping set to null, then in part": [
        ["dataset=kinematic", "dataset.kinematic=null"],
        ["dataset=kinematic", "dataset.kinematic={n_demos: 2}"]],
    "null on a number the schema requires": [[*BASE, "rig.fz_damage_effect=null"],
                                             [*BASE, "rig.fz_damage_effect=0.4"]],
    # a mapping given to a group is merged as a value, in command-line order
    "a mapping given to a group, before and after a value": [
        [*BASE, "rig.fz_damage_effect=0.4", "rig={fz_damage_effect: 0.5}"],
        [*BASE, "rig={fz_damage_effect: 0.5}", "rig.fz_damage_effect=0.4"]],
}


@pytest.mark.parametrize("name", list(BATCHES))
def test_a_batch_passes_or_fails_the_check_as_with_hydras_sweeper(sweepers, name):
    ours, basic = sweepers
    got, want = _outcome(ours, BATCHES[name]), _outcome(basic, BATCHES[name])
    assert got == want
    failing = {"a value the schema refuses, third", "an integer key given a float",
               "a key the schema does not declare", "an option that does not exist",
               "a deleted key that is not there", "different keys per job",
               "a mapping set to null, then to a mapping",
               "a number where a mapping is, then a mapping",
               "null on a number the schema requires"}
    assert (got is not None) == (name in failing), got


@pytest.mark.parametrize("batch", [
    _jobs(0.3, 0.45, 1.5),                                        # values set on leaves
    [[*BASE, "rig.fz_damage_effect=0.4"], [*BASE, "rig={fz_damage_effect: 1.5}"]],  # in full
])
def test_a_value_out_of_its_range_stops_the_sweep_before_any_job_runs(sweepers, batch):
    """Hydra's sweeper checks types only: the job with rig.fz_damage_effect=1.5 would fail
    after the others ran. The project's runs the range checks of every job's values."""
    from hydra.errors import ConfigCompositionException

    from toothpbd.errors import ConfigError

    ours, basic = sweepers
    assert _outcome(basic, batch) is None
    ours.batches_checked = 0          # the first batch of a sweep, as sweep() starts it
    with pytest.raises(ConfigCompositionException) as info:
        ours.validate_batch_is_legal(batch)
    cause = info.value.__cause__
    assert isinstance(cause, ConfigError)
    assert cause.key == "rig.fz_damage_effect" and cause.value == 1.5
    assert "rig.fz_damage_effect=1.5" in str(info.value) and "before any job" in str(info.value)
    # a later batch: the sweep's earlier jobs ran
    ours.batches_checked = 1
    with pytest.raises(ConfigCompositionException) as info:
        ours.validate_batch_is_legal(batch)
    assert "before this batch's jobs ran; the earlier batches' jobs did" in str(info.value)
    # the values each checked once, over the group options' configuration
    ours.validate_batch_is_legal(_jobs(*[0.3 + 0.01 * i for i in range(50)]))


def test_jobs_that_set_leaves_are_checked_on_one_composition_per_group_options(sweepers):
    ours, _ = sweepers
    ours.validate_batch_is_legal(_jobs(*[0.3 + 0.01 * i for i in range(50)]))
    assert ours.composed_jobs == 1
    ours.validate_batch_is_legal(BATCHES["group options"])
    assert ours.composed_jobs == 2      # one per option of hypothesis
    ours.validate_batch_is_legal(BATCHES["a deleted key"])
    assert ours.composed_jobs == 2      # a deletion composed in full, then the options
    ours.validate_batch_is_legal(BATCHES["a group's mapping set to null, then in part"])
    assert ours.composed_jobs == 3      # the options, then each job in full


def test_a_sweep_with_a_bad_value_fails_before_any_job_runs(tmp_path, models_dir):
    r = subprocess.run(
        [sys.executable, str(REPO / "stages" / "reproduce.py"), "-m",
         *BASE, "hypothesis.trials=10", "rig.fz_damage_effect=0.3,0.5,abc",
         f"paths.models_dir={models_dir}", f"hydra.sweep.dir={tmp_path / 'sweep'}"],
        cwd=tmp_path, capture_output=True, text=True, check=False)
    assert r.returncode == 1
    assert "fz_damage_effect" in r.stderr and "abc" in r.stderr
    assert not list((tmp_path / "sweep").glob("*/metrics.json"))    # no job ran


@pytest.mark.parametrize("values,says", [
    (["rig.fz_damage_effect=0.3,1.5"], "config key rig.fz_damage_effect=1.5: must be in [0, 1]"),
    (["hypothesis.trials=6,0"], "config key hypothesis.trials=0: must be >= 1"),
    (["hypothesis.trials=6,1"], "config key hypothesis.trials=1: too few for the mcnemar test"),
])
def test_a_value_out_of_range_ends_the_sweep_in_one_message(tmp_path, values, says):
    """Out of range (the schema's ranges, and what reproduce checks of a hypothesis before
    any trial): the sweep stops before any job, with the project's message and the job,
    not a traceback."""
    r = subprocess.run(
        [sys.executable, str(REPO / "stages" / "reproduce.py"), "-m", *BASE, *values,
         f"hydra.sweep.dir={tmp_path / 'multirun' / 'sweep'}"],
        cwd=tmp_path, capture_output=True, text=True, check=False,
        env={k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"})
    assert r.returncode == 1
    assert says in r.stderr, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    assert "the sweep stopped before any job ran" in r.stderr
    # no job ran, and neither multirun.yaml nor the directories Hydra made for it are left
    assert not (tmp_path / "multirun").exists()
    if values[0].startswith("rig."):
        # a sweep directory that was there keeps what it held, without Hydra's record
        (tmp_path / "sweep").mkdir()
        (tmp_path / "sweep" / "notes.txt").write_text("kept")
        r = subprocess.run(
            [sys.executable, str(REPO / "stages" / "reproduce.py"), "-m", *BASE, *values,
             f"hydra.sweep.dir={tmp_path / 'sweep'}"],
            cwd=tmp_path, capture_output=True, text=True, check=False)
        assert r.returncode == 1 and says in r.stderr
        assert sorted(p.name for p in (tmp_path / "sweep").iterdir()) == ["notes.txt"]


def _composed(compose, cfg, overrides):
    """The job's configuration as YAML (unresolved), or the exception's type and message."""
    try:
        return OmegaConf.to_yaml(compose(cfg, list(overrides)))
    except Exception as exc:   # whatever Hydra raises, compared between the two loaders
        return type(exc).__name__, str(exc)


def test_each_job_gets_the_configuration_hydra_composes_for_it(monkeypatch):
    """The loader the sweeper hands the launcher (ReusingConfigLoader) against Hydra's
    composition, job after job in one process: every batch above (cache hits, group
    options, refused values, added and deleted keys, mappings and nulls), then a job
    whose configuration was handed out and changed by its task."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    from hydra_plugins.toothpbd_sweeper import _compose
    from hydra_plugins.toothpbd_sweeper.sweeper import ToothpbdSweeper

    jobs = [job for batch in BATCHES.values() for job in batch]
    jobs += [*_jobs(0.3, 0.45), ["hypothesis=h1_working_policy", "seed=1", "paths.raw_root=x"]]
    with sweep_context(*BASE, conf_dir=REPO / "conf") as (cfg, context):
        sweeper = ToothpbdSweeper(max_batch_size=None)
        sweeper.setup(hydra_context=context, task_function=lambda c: None, config=cfg)
        loader = sweeper.launcher.hydra_context.config_loader
        assert isinstance(loader, _compose.ReusingConfigLoader)

        def hydras(c, overrides):
            return ConfigLoaderImpl.load_sweep_config(loader, c, overrides)

        full = 0
        original = ConfigLoaderImpl.load_configuration

        def counted(self, *args, **kwargs):
            nonlocal full
            full += 1
            return original(self, *args, **kwargs)

        for job in jobs:
            want = _composed(hydras, cfg, job)
            monkeypatch.setattr(ConfigLoaderImpl, "load_configuration", counted)
            got = _composed(loader.load_sweep_config, cfg, job)
            monkeypatch.setattr(ConfigLoaderImpl, "load_configuration", original)
            assert got == want, job
        # one composition per set of group options, plus each job that is not all leaves
        # (the deletions, the mappings, the additions) or whose group options do not compose
        assert full < len(jobs) // 2, (full, len(jobs))

        job = _jobs(0.6)[0]
        handed = loader.load_sweep_config(cfg, job)
        handed.rig.fz_damage_effect = 0.9
        assert _composed(loader.load_sweep_config, cfg, job) == _composed(hydras, cfg, job)
        assert loader.load_sweep_config(cfg, job).rig.fz_damage_effect == 0.6


def _refusal(sweeper, *jobs) -> str:
    """The message with which ``sweeper`` refuses the first batch ``jobs``."""
    from hydra.errors import ConfigCompositionException

    sweeper.batches_checked = 0
    with pytest.raises(ConfigCompositionException) as info:
        sweeper.validate_batch_is_legal(list(jobs))
    return str(info.value)


def test_a_refused_hypothesis_value_names_its_files_line(sweepers):
    """The check before any job runs locates a refused hypothesis value as reproduce does:
    the robot's limit set by the job makes H6's second arm's buccal goal (0.9 rad)
    unreachable; its file gives it, so the file's line is named, with the job."""
    path = REPO / "conf" / "hypothesis" / "h6_large_goals_gum.yaml"
    line = 1 + path.read_text()[:path.read_text().index("buccal_goal_rad: 0.9")].count("\n")
    text = _refusal(sweepers[0], ["hypothesis=h6_large_goals_gum", "robot.max_angle_rad=0.8"])
    assert "buccal_goal_rad" in text and "robot.max_angle_rad=0.8" in text
    assert f"({path}, line {line}) (in the job hypothesis=h6_large_goals_gum " \
        "robot.max_angle_rad=0.8; the sweep stopped before any job ran)" in text


def test_a_refused_value_is_located_in_the_users_own_config_dir_unless_the_job_sets_it(
        tmp_path):
    """A sweep composed from a lab's own configuration directory names its hypothesis
    file, not the project's; a key the job's overrides set is named by the job alone."""
    import shutil

    from hydra_plugins.toothpbd_sweeper.sweeper import ToothpbdSweeper

    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    path = conf / "hypothesis" / "h_never.yaml"
    text = (conf / "hypothesis" / "h3_fz_crucial.yaml").read_text()
    text = text.replace("name: h3_fz_crucial", "name: h_never").replace(
        "  measure: loosened", "  measure: slope_ratio\n  op: <=\n  threshold: 0.0")
    text = text[:text.index("\nthesis:") + 1]       # the thesis block belongs to H3
    path.write_text(text)
    line = 1 + text[:text.index("  threshold:")].count("\n")
    with sweep_context("hypothesis=h_never", conf_dir=conf) as (cfg, context):
        sweeper = ToothpbdSweeper(max_batch_size=None)
        sweeper.setup(hydra_context=context, task_function=lambda c: None, config=cfg)
        text = _refusal(sweeper, ["hypothesis=h_never", "rig.fz_damage_effect=0.4"])
        assert "hypothesis.criterion.threshold" in text
        assert f"({path}, line {line}) (in the job" in text
        text = _refusal(sweeper, ["hypothesis=h_never", "hypothesis.criterion.threshold=-0.5"])
        assert "hypothesis.criterion.threshold=-0.5" in text and ", line " not in text
        assert "set on the command line" not in text


def test_the_same_values_under_another_hypothesis_are_checked_again(sweepers):
    """A job's values are checked once per set of group options, not once in all: with
    the robot's limit at 0.8 rad, H6b's goals are reachable and H6's second arm's
    (0.9 rad) is not, whichever job comes first."""
    values = ["fce.policy.buccal_goal_rad=0.5", "robot.max_angle_rad=0.8"]
    h6b, h6 = ["hypothesis=h6b_small_goals_loosen", *values], ["hypothesis=h6_large_goals_gum",
                                                                *values]
    for batch in ([h6b, h6], [h6, h6b]):
        text = _refusal(sweepers[0], *batch)
        assert "buccal_goal_rad=0.9" in text and "hypothesis=h6_large_goals_gum" in text


def test_a_mapping_a_sweeps_job_gives_its_group_is_blamed_on_the_job(sweepers):
    """Hydra writes a job's mapping override without spaces (``{min_effect:-3}``), which
    YAML would read as one key: the refusal still names the job, not H3's file."""
    text = _refusal(sweepers[0], ["hypothesis=h3_fz_crucial", "hypothesis={min_effect:-3}"])
    assert "min_effect" in text and "hypothesis={min_effect:-3}" in text
    assert ", line " not in text
