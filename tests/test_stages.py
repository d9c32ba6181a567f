"""Stages through their Hydra entry points, and the DVC pipeline on a copy of the repo."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import REPO, write_small

PY = sys.executable


def run_stage(stage: str, cwd: Path, *overrides: str) -> subprocess.CompletedProcess:
    return subprocess.run([PY, str(REPO / "stages" / f"{stage}.py"), *overrides], cwd=cwd,
                          capture_output=True, text=True, check=False)


def test_demonstrate_then_transform_writes_samples_and_qc(tmp_path):
    r = run_stage("demonstrate", tmp_path, "dataset=fixture")
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == [
        "demonstrate: fixture: 2 demonstrations recorded by the rig generator -> "
        "data/raw/fixture/, 10 figures in plots/demonstrate/ (index plots/demonstrate.md)"]
    r = run_stage("transform", tmp_path, "dataset=fixture")
    assert r.returncode == 0, r.stderr
    samples = pd.read_parquet(tmp_path / "data/processed/samples.parquet")
    metrics = json.loads((tmp_path / "metrics/transform.json").read_text())
    (line,) = r.stdout.splitlines()   # one line on success: what it wrote, its key numbers
    assert line.startswith("transform: fixture: 2 demonstrations (0 excluded), "
                           f"{len(samples)} samples out, ")
    assert "data/processed/, metrics/transform.json" in line
    flat = json.loads((tmp_path / "metrics/summary/transform.json").read_text())
    assert all(not isinstance(v, dict | list) for v in flat.values())
    assert flat["samples_out"] == len(samples) == metrics["analysis"]["totals"]["samples_out"]
    assert flat["r_fy_tx"] == pytest.approx(
        metrics["correlation"]["table"]["fy_N"]["tx_Nm"], rel=1e-5)
    assert json.loads((tmp_path / "data/processed/provenance.json").read_text()) == \
        {"dataset": "fixture"}
    assert sorted(samples["demo_id"].unique()) == ["pig_00", "plastic_00"]
    qc = metrics["qc"]
    for m in qc["demos"].values():
        a = m["alignment"]
        assert m["rows_out"] == a["rows_kept"]
        assert a["rows_kept"] + a["rows_dropped_outside_overlap"] \
            + a["rows_dropped_in_wrench_gap"] == m["rows_read"]["pose"]
    analysis = metrics["analysis"]
    assert analysis["totals"]["samples_out"] == len(samples)
    for demo, q in analysis["demos"].items():
        n = int((samples["demo_id"] == demo).sum())
        assert q["samples_resampled"] - q["samples_trimmed"] == q["samples_out"] == n
    primitives = pd.read_parquet(tmp_path / "data/processed/primitives.parquet")
    assert len(primitives) == analysis["totals"]["primitives"] > 0
    assert (tmp_path / "data/processed/changepoints.parquet").exists()
    # figures over the dataset, each demonstration's own, and an index linking every one
    for demo in ("pig_00", "plastic_00"):
        assert "fig4-4_primitives.png" in {
            p.name for p in (tmp_path / "plots/transform/demos" / demo).iterdir()}
    index = (tmp_path / "plots/transform.md").read_text()
    linked = [line.split("](")[1].rstrip(")") for line in index.splitlines() if "](" in line]
    drawn = sorted(p.relative_to(tmp_path / "plots").as_posix()
                   for p in (tmp_path / "plots/transform").rglob("*.png"))
    assert sorted(linked) == drawn and len(drawn) == 9 + 2 * 7
    r = run_stage("learn_gmr", tmp_path, "dataset=fixture")
    assert r.returncode == 0, r.stderr
    learned = json.loads((tmp_path / "metrics/learn.json").read_text())
    assert set(learned["policy"]) == {"pig_lingual", "pig_buccal", "plastic_lingual",
                                      "plastic_buccal"}
    assert (tmp_path / "models/policy_pig_lingual.npz").exists()
    assert (tmp_path / "models/reaction_plastic_buccal.json").exists()
    assert json.loads((tmp_path / "models/provenance.json").read_text()) == \
        {"dataset": "fixture"}
    # models of one dataset never feed a run on another
    r = run_stage("simulate", tmp_path, "dataset=kinematic", "simulate.n_trials=8")
    assert r.returncode == 1
    assert "'fixture'" in r.stderr and "'kinematic'" in r.stderr
    r = run_stage("simulate", tmp_path, "dataset=fixture", "simulate.n_trials=8",
                  "simulate.duration_s=60")
    assert r.returncode == 0, r.stderr
    # the progress bars complete, even when every trial ends before duration_s
    bars = [b for b in r.stderr.replace("\r", "\n").splitlines() if b.startswith("simulate ")]
    assert {b.split(":")[0] for b in bars if "100%" in b} == {"simulate pig",
                                                               "simulate plastic"}
    assert r.stdout.startswith("simulate: fixture: ")
    tracking = pd.read_csv(tmp_path / "metrics/summary/simulate_tracking.csv")
    traces = pd.read_parquet(tmp_path / "data/processed/simulation/pig_traces.parquet")
    trial0 = traces[traces["trial"] == 0]
    pig = tracking.dropna(subset=["pig_angle_rad"])
    np.testing.assert_allclose(pig["pig_angle_rad"], trial0["theta"], rtol=1e-5, atol=1e-9)
    sim = json.loads((tmp_path / "metrics/simulate.json").read_text())
    assert set(sim) >= {"pig", "plastic"}
    trials = pd.read_parquet(tmp_path / "data/processed/simulation/pig_trials.parquet")
    assert len(trials) == 8
    assert (trials["max_ref_rad"] <= 1.0 + 1e-12).all()
    # an FCE on these models, and its report; a hypothesis without a thesis block
    r = run_stage("reproduce", tmp_path, "dataset=fixture", "hypothesis=h1_working_policy",
                  "hypothesis.trials=4", "hypothesis.p0=0.1", "hypothesis.thesis.result=",
                  "hypothesis.thesis.verdict=", "hypothesis.thesis.counts=[]")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("reproduce h1_working_policy: ")
    fce = json.loads((tmp_path / "metrics/fce/h1_working_policy.json").read_text())
    assert fce["run"]["dataset"] == "fixture" and fce["run"]["seed"] == 0
    flat = json.loads((tmp_path / "metrics/summary/fce/h1_working_policy.json").read_text())
    assert flat["verdict"] == fce["verdict"] and flat["arms"] == "working"
    assert flat["arm1_analysed"] == fce["test"]["rates"][0]["n"]
    # its robustness map over the rig's mechanisms and its plan, on a coarse grid
    r = run_stage("robustness", tmp_path, "dataset=fixture", "hypothesis=h1_working_policy",
                  "hypothesis.trials=4", "hypothesis.p0=0.1", "hypothesis.thesis.result=",
                  "hypothesis.thesis.verdict=", "hypothesis.thesis.counts=[]",
                  "robustness.scales=[0.0,1.0]", "robustness.bisection_steps=0",
                  "plan.simulations=200")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("robustness h1_working_policy: 2 mechanism(s)")
    maps = tmp_path / "data/processed/robustness/h1_working_policy"
    assert sorted(q.name for q in maps.iterdir()) == ["map.parquet", "map.png", "plan.json",
                                                      "summary.json"]
    table = pd.read_parquet(maps / "map.parquet")
    assert set(table["mechanism"]) == {"plastic_damage_rate", "fz_damage_effect"}
    # beside them, the flat summary DVC compares: the changes nearest the rig's value
    # as summary.json names them, and as the map's own rows place them
    flat = json.loads((tmp_path / "metrics/summary/robustness/h1_working_policy.json")
                      .read_text())
    assert all(not isinstance(v, dict | list) for v in flat.values())
    assert flat["fce_runs"] == len(table) and flat["mechanisms"] == 2
    mapped = json.loads((maps / "summary.json").read_text())["mechanisms"]
    assert any(m["flips"] for m in mapped)   # the grid holds a change: the bounds are compared
    for m in mapped:
        name, rig = m["mechanism"], m["rig_value"]
        rows = table[table["mechanism"] == name].sort_values("value")
        assert flat[f"{name}_verdict_at_rig"] == m["verdict_at_rig_value"] == \
            rows.loc[rows["at_rig_value"], "verdict"].item()
        assert flat[f"{name}_points"] == len(rows)
        x, verdict = rows["value"].tolist(), rows["verdict"].tolist()
        changes = [(x[i], x[i + 1]) for i in range(len(x) - 1) if verdict[i] != verdict[i + 1]]
        below = [c for c in changes if c[1] <= rig]
        above = [c for c in changes if c[0] >= rig]
        for side, found in (("below", below[-1] if below else None),
                            ("above", above[0] if above else None)):
            f = m[f"flip_{side}"]
            got = (flat[f"{name}_flip_{side}_low"], flat[f"{name}_flip_{side}_high"])
            if found is None:
                assert f is None and got == (None, None)
            else:
                assert got == (pytest.approx(f["low"], rel=1e-6),
                               pytest.approx(f["high"], rel=1e-6))
                assert got == (pytest.approx(found[0], rel=1e-6),
                               pytest.approx(found[1], rel=1e-6))
    r = run_stage("report", tmp_path, "dataset=fixture", "report.hypotheses=[h1_working_policy]")
    assert r.returncode == 0, r.stderr
    report = (tmp_path / "reports/fce.md").read_text()
    sentences = json.loads((maps / "summary.json").read_text())["sentences"]
    assert "## Robustness of the verdicts" in report and sentences[0] in report
    # under the verdict too, without the hypothesis's name
    own = sentences[0].removeprefix("h1_working_policy: ")
    assert f"- over the rig's mechanisms: {own}" in report
    assert "![robustness map of h1_working_policy](figures/robustness_h1_working_policy.png)" \
        in report
    assert (tmp_path / "reports/figures/robustness_h1_working_policy.png").read_bytes() == \
        (maps / "map.png").read_bytes()
    assert "| h1_working_policy | binomial |" in report
    assert "## Calibration of the verdicts" in report   # no result in this copy
    assert "No calibration result (benchmarks/results/calibration.json is missing" in report
    head = report.splitlines()[2:6]
    assert head[0] == "- dataset: fixture" and head[2] == "- seed: 0"
    assert head[1].startswith("- commit: unknown") and head[3].startswith("- config: ")
    assert "| – | | – |" in report and "thesis (Sec 8-2)" not in report
    assert (tmp_path / "reports/figures/fce_rates.png").exists()
    rates = pd.read_csv(tmp_path / "metrics/summary/fce_rates.csv")
    assert list(rates["hypothesis_arm"]) == ["h1_working_policy/working"]
    figures = sorted(p.name for p in (tmp_path / "plots/demonstrate").rglob("*.png"))
    assert "fig5-3_torque_angle.png" in figures and "fig6-5_fz_all.png" in figures
    assert len(list((tmp_path / "plots/demonstrate/demos").iterdir())) == 2   # every demo
    # Hydra wrote nothing of its own into the working directory
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data", "metrics", "models", "plots",
                                                          "reports"]
    # each jaw has its own generator: the pig trials do not depend on the plastic models
    pig_only = tmp_path / "pig_only"
    pig_only.mkdir()
    for f in (tmp_path / "models").iterdir():
        if "plastic" not in f.name:
            shutil.copy(f, pig_only / f.name)
    r = run_stage("simulate", tmp_path, "dataset=fixture", "simulate.n_trials=8",
                  "simulate.duration_s=60", f"paths.models_dir={pig_only}",
                  f"paths.processed_dir={tmp_path / 'alone'}",
                  f"paths.metrics_dir={tmp_path / 'alone'}",
                  f"paths.plots_dir={tmp_path / 'alone'}")
    assert r.returncode == 0, r.stderr
    alone = pd.read_parquet(tmp_path / "alone/simulation/pig_trials.parquet")
    assert not (tmp_path / "alone/simulation/plastic_trials.parquet").exists()
    pd.testing.assert_frame_equal(alone, trials)


def test_same_config_and_seed_give_identical_bytes(tmp_path):
    for run in ("a", "b"):
        d = tmp_path / run
        d.mkdir()
        assert run_stage("demonstrate", d, "dataset=fixture", "seed=7").returncode == 0
        assert run_stage("transform", d, "dataset=fixture").returncode == 0
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*")
                   if p.is_file())
    assert len(files) > 5
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    d = tmp_path / "c"
    d.mkdir()
    assert run_stage("demonstrate", d, "dataset=fixture", "seed=8").returncode == 0
    f = Path("data/raw/fixture/pig_00/pose.parquet")
    assert (tmp_path / "a" / f).read_bytes() != (d / f).read_bytes()


def test_transform_on_a_labs_own_dataset(tmp_path):
    write_small(tmp_path / "data/raw/mylab", fmt="csv")
    r = run_stage("transform", tmp_path, "dataset=mylab")
    assert r.returncode == 0, r.stderr
    metrics = json.loads((tmp_path / "metrics/transform.json").read_text())
    assert metrics["dataset"] == "mylab"
    assert metrics["qc"]["demos"]["demo_00"]["format"] == "csv"


def test_invalid_recording_fails_the_stage_and_writes_nothing(tmp_path):
    d = write_small(tmp_path / "data/raw/mylab")
    (d / "wrench.parquet").write_bytes(b"PAR1 not really")
    r = run_stage("transform", tmp_path, "dataset=mylab")
    assert r.returncode != 0
    assert "wrench.parquet" in r.stderr + r.stdout and "unreadable" in r.stderr + r.stdout
    assert not (tmp_path / "data/processed").exists()
    assert not (tmp_path / "metrics").exists()


def test_override_with_a_typo_fails_naming_the_key(tmp_path):
    """The stage names the setting meant, where Hydra advised adding the key with ``+``
    (which the schema then refuses)."""
    r = run_stage("transform", tmp_path, "validation.min_rowz=3")
    assert r.returncode != 0
    assert "validation.min_rowz='3': is not a setting" in r.stderr
    assert "did you mean validation.min_rows?" in r.stderr
    assert "+validation" not in r.stderr + r.stdout and "Traceback" not in r.stderr
    assert not (tmp_path / "metrics").exists()


def test_a_misspelled_key_of_a_selected_conf_file_fails_the_stage_naming_it(tmp_path):
    """``paried: true`` in a hypothesis file: the stage names the key, the file and its
    line, and the key meant, where Hydra's ConfigKeyError named neither file nor line."""
    shutil.copytree(REPO / "conf", tmp_path / "conf")
    shutil.copytree(REPO / "stages", tmp_path / "stages")
    path = tmp_path / "conf" / "hypothesis" / "h3_fz_crucial.yaml"
    text = path.read_text()
    path.write_text(text.replace("\npaired: true", "\nparied: true"))
    line = text[:text.index("\npaired: true")].count("\n") + 2
    out = tmp_path / "out"
    r = subprocess.run([PY, str(tmp_path / "stages" / "reproduce.py"), "hypothesis=h3_fz_crucial",
                        f"paths.processed_dir={out}/p", f"paths.metrics_dir={out}/m"],
                       cwd=tmp_path, capture_output=True, text=True, check=False)
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr and "ConfigKeyError" not in r.stderr
    assert f"reproduce: config key hypothesis.paried=True: is not a setting ({path}, line " \
           f"{line}); did you mean 'paired'?" in r.stderr
    assert not out.exists()


def test_a_selected_conf_file_that_is_not_yaml_fails_the_stage_naming_it(tmp_path):
    """A hypothesis file with a YAML syntax error: the stage names it, its line and
    column, without a traceback, and writes nothing; a broken file the command does not
    select stops nothing."""
    shutil.copytree(REPO / "conf", tmp_path / "conf")
    shutil.copytree(REPO / "stages", tmp_path / "stages")
    broken = tmp_path / "conf" / "hypothesis" / "h9_broken.yaml"
    broken.write_text("name: h9_broken\narms: [{name: a, policy: {}}\ntrials: 10\n")
    out = tmp_path / "out"
    for args in (["hypothesis=h9_broken"], ["-m", "hypothesis=h1_working_policy,h9_broken"]):
        r = subprocess.run([PY, str(tmp_path / "stages" / "reproduce.py"), *args,
                            f"paths.processed_dir={out}/p", f"paths.metrics_dir={out}/m"],
                           cwd=tmp_path, capture_output=True, text=True, check=False)
        assert r.returncode == 1, r.stderr
        assert "Traceback" not in r.stderr
        assert f"reproduce: config key hypothesis.h9_broken='h9_broken.yaml': {broken} is " \
               "not valid YAML" in r.stderr
        assert "line 3, column 1" in r.stderr
        assert not out.exists()
    # the other stages, and this one for another hypothesis, do not read it
    r = subprocess.run([PY, str(tmp_path / "stages" / "reproduce.py"),
                        "hypothesis=h1_working_policy", "--cfg", "job"],
                       cwd=tmp_path, capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    assert "name: h1_working_policy" in r.stdout


def test_a_stage_reads_a_labs_hypothesis_where_hydras_search_path_finds_it(tmp_path):
    """A hypothesis only in a lab's own directory, given as ``--config-dir`` or on
    ``hydra.searchpath``, is the one the stage composes, not refused as unknown; a file
    of the project's name there is shadowed by the project's, as Hydra composes it (so
    the lab's broken one stops nothing); a broken lab file that is selected, and a
    misspelt name, are named with the lab's directory."""
    lab = tmp_path / "lab"
    (lab / "hypothesis").mkdir(parents=True)
    text = (REPO / "conf/hypothesis/h4_residual_fz.yaml").read_text()
    (lab / "hypothesis" / "h_lab.yaml").write_text(
        text.replace("name: h4_residual_fz", "name: h_lab").replace("trials: 20", "trials: 12"))
    (lab / "hypothesis" / "h3_fz_crucial.yaml").write_text("name: [h3\n")
    broken = lab / "hypothesis" / "h_lab_broken.yaml"
    broken.write_text("name: h_lab_broken\narms: [{name: a\n")
    for place in (["--config-dir", str(lab)], [f"hydra.searchpath=[file://{lab}]"]):
        r = run_stage("reproduce", tmp_path, *place, "hypothesis=h_lab", "--cfg", "job")
        assert r.returncode == 0, r.stderr
        assert "name: h_lab\n" in r.stdout and "trials: 12\n" in r.stdout
        r = run_stage("reproduce", tmp_path, *place, "hypothesis=h3_fz_crucial", "--cfg", "job")
        assert r.returncode == 0, r.stderr
        assert "name: h3_fz_crucial\n" in r.stdout
        r = run_stage("reproduce", tmp_path, *place, "hypothesis=h_lab_broken")
        assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
        assert f"reproduce: config key hypothesis.h_lab_broken='h_lab_broken.yaml': {broken} " \
               "is not valid YAML" in r.stderr
        r = run_stage("reproduce", tmp_path, *place, "hypothesis=h_lb")
        assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
        assert f"is no hypothesis of {REPO / 'conf/hypothesis'}/ or {lab / 'hypothesis'}/; " \
               "did you mean h_lab" in r.stderr
    assert not (tmp_path / "outputs").exists() and not (tmp_path / "metrics").exists()


def test_the_stages_search_path_is_hydras_own(tmp_path, monkeypatch):
    """The directories the pre-check reads (:func:`search_path_dirs`) are those of
    Hydra's own search path (``--info searchpath``), in its order, for a relative
    ``--config-dir``, a package, a relative ``file://`` entry and one without scheme; a
    package's hypothesis is composed, a primary config of a lab's ``--config-dir``
    (``--config-name``) gives its ``hydra.searchpath``, and ``+hydra.searchpath=``,
    which Hydra does not read as its search path, adds none."""
    from toothpbd.config.store import package_dir, search_path_dirs

    pkg = tmp_path / "pkgs" / "labpkg" / "conf" / "hypothesis"
    pkg.mkdir(parents=True)
    for init in (pkg.parents[1], pkg.parent):
        (init / "__init__.py").write_text("")
    text = (REPO / "conf/hypothesis/h4_residual_fz.yaml").read_text()
    (pkg / "h_pkg.yaml").write_text(text.replace("name: h4_residual_fz", "name: h_pkg"))
    for lab in ("lab", "lab2"):
        (tmp_path / lab / "hypothesis").mkdir(parents=True)
    (tmp_path / "lab" / "hypothesis" / "h_lab.yaml").write_text(
        text.replace("name: h4_residual_fz", "name: h_lab"))
    (tmp_path / "lab2" / "labmain.yaml").write_text(
        "defaults:\n  - config\n  - _self_\nhydra:\n  searchpath: [file://lab]\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "pkgs")}

    def stage(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([PY, str(REPO / "stages" / "reproduce.py"), *args], cwd=tmp_path,
                              env=env, capture_output=True, text=True, check=False)

    overrides = ["hydra.searchpath=[pkg://labpkg.conf,file://lab,lab2]"]
    r = stage("--info", "searchpath", "--config-dir", "lab2", *overrides)
    assert r.returncode == 0, r.stderr
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path / "pkgs"))
    hydras = []         # Hydra's table: | provider | scheme://path |
    for provider, entry in (map(str.strip, line.split("|")[1:3])
                            for line in r.stdout.splitlines() if line.startswith("| ")):
        scheme, _, where = entry.partition("://")
        if provider not in ("Provider", "hydra", "schema"):
            hydras.append(Path(where).absolute() if scheme == "file" else package_dir(where))
    assert search_path_dirs(REPO / "conf", overrides, "lab2") == hydras
    assert hydras == [REPO / "conf", tmp_path / "lab2", tmp_path / "pkgs/labpkg/conf",
                      tmp_path / "lab", tmp_path / "lab2"]

    r = stage(*overrides, "hypothesis=h_pkg", "--cfg", "job")
    assert r.returncode == 0 and "name: h_pkg\n" in r.stdout, r.stderr
    r = stage("--config-dir", "lab2", "--config-name", "labmain", "hypothesis=h_lab",
              "--cfg", "job")
    assert r.returncode == 0 and "name: h_lab\n" in r.stdout, r.stderr
    r = stage("+hydra.searchpath=[file://lab]", "hypothesis=h_lab", "--cfg", "job")
    assert r.returncode == 1 and f"is no hypothesis of {REPO / 'conf/hypothesis'}/." in r.stderr
    # a package without __init__.py Hydra passes over ("not available"), as does the check
    (tmp_path / "pkgs" / "nsonly" / "conf" / "hypothesis").mkdir(parents=True)
    assert search_path_dirs(REPO / "conf", ["hydra.searchpath=[pkg://nsonly.conf]"]) == \
        [REPO / "conf"]
    r = stage("hydra.searchpath=[pkg://nsonly.conf,file://lab]", "hypothesis=h_lab",
              "--cfg", "job")
    assert r.returncode == 0 and "name: h_lab\n" in r.stdout, r.stderr
    # an entry Hydra resolves (an interpolation) is left to Hydra, not refused
    (tmp_path / "lab2" / "envmain.yaml").write_text(
        "defaults:\n  - config\n  - _self_\nhydra:\n  searchpath: ['file://${oc.env:LAB}']\n")
    env["LAB"] = str(tmp_path / "lab")
    r = stage("--config-dir", "lab2", "--config-name", "envmain", "hypothesis=h_lab",
              "--cfg", "job")
    assert r.returncode == 0 and "name: h_lab\n" in r.stdout, r.stderr
    # a primary config of no file is Hydra's to name, without a traceback
    r = stage("--config-name", "nosuch", "--cfg", "job")
    assert r.returncode == 1 and "Cannot find primary config 'nosuch'" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.slow
def test_dvc_repro_on_a_fresh_copy_builds_everything_then_is_a_no_op(tmp_path):
    """`dvc repro` in a clean git checkout: no Hydra files in the repo, second run does nothing."""
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    src = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True)
    tracked = [f for f in src.stdout.decode().split("\0") if f]
    if "dvc.yaml" not in tracked:
        pytest.skip("not a git checkout of the project")
    repo = tmp_path / "repo"
    for f in tracked:
        if (REPO / f).is_file():
            (repo / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / f, repo / f)
    env = {**os.environ, "PATH": f"{Path(PY).parent}{os.pathsep}{os.environ['PATH']}",
           "DVC_NO_ANALYTICS": "1", "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t",
           "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t"}
    # the robustness maps on a coarse grid: this checks the wiring, not the maps
    conf = repo / "conf" / "config.yaml"
    text = conf.read_text()
    for a, b in (("scales: [0.0, 0.25, 0.5, 1.0, 2.0, 4.0]", "scales: [0.5, 1.0]"),
                 ("bisection_steps: 3 ", "bisection_steps: 0 "),
                 ("simulations: 4000 ", "simulations: 200 ")):
        assert a in text, a
        text = text.replace(a, b)
    conf.write_text(text)
    for cmd in (["git", "init", "-q"], ["git", "config", "user.name", "t"],
                ["git", "config", "user.email", "t@t"], ["git", "add", "-A"],
                ["git", "commit", "-qm", "x"]):
        subprocess.run(cmd, cwd=repo, check=True, env=env, capture_output=True)
    dvc = [PY, "-m", "dvc"]
    r = subprocess.run([*dvc, "repro"], cwd=repo, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (repo / "data/processed/samples.parquet").exists()
    assert (repo / "metrics/transform.json").exists()
    assert not (repo / "outputs").exists() and not (repo / ".hydra").exists()
    status = subprocess.run(["git", "status", "--porcelain", "--ignored"], cwd=repo, env=env,
                            capture_output=True, text=True, check=True).stdout
    assert "outputs" not in status and ".hydra" not in status
    r = subprocess.run([*dvc, "repro"], cwd=repo, env=env, capture_output=True, text=True)
    assert r.returncode == 0
    assert "Running stage" not in r.stdout
    # DVC sees small flat metrics and declared plots, every one of which loads
    r = subprocess.run([*dvc, "metrics", "show", "--json"], cwd=repo, env=env,
                       capture_output=True, text=True, check=True)
    (shown,) = (rev["data"] for rev in json.loads(r.stdout).values())   # the workspace
    assert shown and all(f.startswith("metrics/summary/") for f in shown), sorted(shown)
    assert all(not isinstance(v, dict | list) for f in shown.values()
               for v in f["data"].values())
    assert len(r.stdout) < 50_000
    r = subprocess.run([*dvc, "plots", "show", "--json"], cwd=repo, env=env,
                       capture_output=True, text=True, check=True)
    plots = json.loads(r.stdout)
    assert not plots.get("errors"), plots.get("errors")
    assert {"tracking", "slope_per_primitive", "metrics/summary/fce_rates.csv"} <= \
        set(plots["data"])
    # an experiment on one setting of conf/config.yaml reruns only the stage that reads it;
    # setting it back restores that stage from the run cache
    for cmd in (["git", "add", "-A"], ["git", "commit", "-qm", "outputs"]):
        subprocess.run(cmd, cwd=repo, check=True, env=env, capture_output=True)
    for n, expect in ((40, "Running stage 'simulate'"), (200, "Stage 'simulate' is cached")):
        r = subprocess.run([*dvc, "exp", "run", "-S", f"conf/config.yaml:simulate.n_trials={n}"],
                           cwd=repo, env=env, capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr
        ran = {line.split("'")[1] for line in r.stdout.splitlines()
               if line.startswith("Running stage")}
        assert ran == ({"simulate"} if n == 40 else set()), (n, ran)
        assert expect in r.stdout
    r = subprocess.run([*dvc, "metrics", "diff", "--json"], cwd=repo, env=env,
                       capture_output=True, text=True, check=True)
    assert json.loads(r.stdout) == {}, r.stdout     # back to the committed results
    # the FCE: one verdict per hypothesis of params.yaml, and the report over them
    import yaml

    names = yaml.safe_load((repo / "params.yaml").read_text())["hypotheses"]
    for name in names:
        m = json.loads((repo / "metrics" / "fce" / f"{name}.json").read_text())
        assert m["verdict"] in ("supported", "not supported", "inconclusive")
    report = (repo / "reports" / "fce.md").read_text()
    assert all(f"| {name} |" in report for name in names)
    assert all(f"![robustness map of {name}]" in report for name in names
               if json.loads((repo / "data/processed/robustness" / name / "summary.json")
                             .read_text())["mechanisms"])
    # a changed hypothesis file reruns its own experiment and the report, nothing else
    h = repo / "conf" / "hypothesis" / f"{names[0]}.yaml"
    h.write_text(h.read_text().replace("trials: 20", "trials: 12"))
    r = subprocess.run([*dvc, "repro"], cwd=repo, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    ran = {line.split("'")[1] for line in r.stdout.splitlines()
           if line.startswith("Running stage")}
    assert ran == {f"reproduce@{names[0]}", f"robustness@{names[0]}", "report"}
