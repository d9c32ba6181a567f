"""The command line: the same verdict as the stages, a table or JSON, one set of exit codes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from conftest import REPO, edit_setup, write_small
from toothpbd.cli import EXIT_INVALID, EXIT_OK, EXIT_USAGE, info_table
from toothpbd.cli import main as cli
from toothpbd.io import write_parquet


def run_stage(stage: str, cwd, *overrides: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(REPO / "stages" / f"{stage}.py"), *overrides],
                          cwd=cwd, capture_output=True, text=True, check=False)


def test_exit_codes_are_distinct_and_documented():
    assert (EXIT_OK, EXIT_INVALID, EXIT_USAGE) == (0, 1, 2)
    readme = (REPO / "README.md").read_text()
    assert "**0** success; **1** the data is invalid" in readme
    assert "**2** a wrong option, key or value" in readme


@pytest.mark.parametrize("override, verdict", [
    (None, EXIT_OK),
    # a threshold of conf/ the data does not meet: both the stage and the CLI reject it
    ("validation.min_rows=100000", EXIT_INVALID),
])
def test_validate_and_info_reach_the_verdict_of_the_transform_stage(tmp_path, override,
                                                                    verdict):
    write_small(tmp_path / "data/raw/mylab")
    extra = [] if override is None else [override]
    stage = run_stage("transform", tmp_path, "dataset=mylab", *extra)
    assert (stage.returncode == 0) == (verdict == EXIT_OK), stage.stderr
    flags = [] if override is None else ["-o", override]
    assert cli(["validate", str(tmp_path / "data/raw/mylab"), *flags]) == verdict
    assert cli(["info", str(tmp_path / "data/raw/mylab"), *flags]) == EXIT_OK


def _pose_still(columns, jitter):
    """The pose columns ``columns`` held at their first value, plus a normal jitter of
    ``jitter`` (m or rad)."""
    def edit(demo):
        path = demo / "pose.parquet"
        df = pd.read_parquet(path)
        rng = np.random.default_rng(0)
        for c in columns:
            df[c] = df[c].iloc[0] + (rng.normal(0.0, jitter, len(df)) if jitter else 0.0)
        write_parquet(df, path)
    return edit


@pytest.mark.parametrize("edit, codes", [
    # the handle held still: the format checks pass, the analysis finds no rocking
    (_pose_still(["x_m", "y_m", "z_m", "a_rad", "b_rad", "c_rad"], 1e-6),
     {"no_rocking", "over_trimmed", "too_few_primitives"}),
    # the positions exact constants: so is each tooth-frame position channel
    (_pose_still(["x_m", "y_m", "z_m"], 0.0), {"constant_channel"}),
])
def test_validate_rejects_what_the_transform_stage_rejects_in_its_analysis(
        tmp_path, capsys, edit, codes):
    demo = write_small(tmp_path / "data/raw/mylab")
    edit(demo)
    stage = run_stage("transform", tmp_path, "dataset=mylab")
    assert stage.returncode == 1, stage.stderr
    assert any(f"[{c}]" in stage.stderr for c in codes), stage.stderr
    capsys.readouterr()
    assert cli(["validate", "--json", str(tmp_path / "data/raw/mylab")]) == EXIT_INVALID
    [item] = json.loads(capsys.readouterr().out)
    found = [q for q in item["problems"] if q["severity"] == "error"]
    assert found and all(q["file"] == str(demo) for q in found)
    assert all("the transform stage rejects it" in q["message"] for q in found)
    assert {q["code"] for q in found} <= {c for c in codes if f"[{c}]" in stage.stderr}
    # a stage that leaves such demonstrations out: warnings, as its metrics count them;
    # with none left it stops, and so does validate
    exclude = ["-o", "transform.exclude_bad_demos=true"]
    excluding = run_stage("transform", tmp_path, "dataset=mylab", exclude[1])
    assert excluding.returncode == 1 and "[no_demonstration]" in excluding.stderr
    assert cli(["validate", "--json", str(tmp_path / "data/raw/mylab"), *exclude]) \
        == EXIT_INVALID
    demo_item, dataset_item = json.loads(capsys.readouterr().out)
    left_out = [q for q in demo_item["problems"] if "leaves it out" in q["message"]]
    assert {q["code"] for q in left_out} == {q["code"] for q in found}
    assert all(q["severity"] == "warning" for q in left_out) and demo_item["valid"]
    assert [q["code"] for q in dataset_item["problems"]] == ["no_demonstration"]
    # beside a good one, it is left out and the stage goes on
    good = write_small(tmp_path / "good")
    edit_setup(good, demo_id="demo_01")
    good.rename(tmp_path / "data/raw/mylab/demo_01")
    done = run_stage("transform", tmp_path, "dataset=mylab", exclude[1])
    assert done.returncode == 0, done.stderr
    # the excluded demonstration's rows are counted: those ingestion read out of it
    metrics = json.loads((tmp_path / "metrics/transform.json").read_text())
    rows = metrics["qc"]["demos"][demo.name]["rows_out"]
    assert rows > 0 and metrics["analysis"]["totals"]["rows_excluded"] == rows
    assert metrics["qc"]["totals"]["rows_out"] == rows + metrics["qc"]["demos"]["demo_01"][
        "rows_out"]
    flat = json.loads((tmp_path / "metrics/summary/transform.json").read_text())
    assert flat["demos_excluded"] == 1 and flat["rows_excluded"] == rows
    assert f"(1 excluded, their {rows} rows)" in done.stdout
    assert cli(["validate", str(tmp_path / "data/raw/mylab"), *exclude]) == EXIT_OK
    assert "leaves it out" in capsys.readouterr().out


def test_validate_analyses_a_demonstration_linked_into_the_dataset(tmp_path, capsys):
    """A dataset entry that is a symbolic link to a demonstration kept elsewhere is the
    demonstration of the link's name (the one its setup.yaml gives, and the one the
    transform stage reads it by): validate analyses it under that name."""
    store = write_small(tmp_path / "store")
    edit_setup(store, demo_id="linked")
    _pose_still(["x_m", "y_m", "z_m", "a_rad", "b_rad", "c_rad"], 1e-6)(store)
    (tmp_path / "ds").mkdir()
    (tmp_path / "ds" / "linked").symlink_to(store, target_is_directory=True)
    assert cli(["validate", "--json", str(tmp_path / "ds")]) == EXIT_INVALID
    [item] = json.loads(capsys.readouterr().out)
    found = [q for q in item["problems"] if q["severity"] == "error"]
    assert {q["code"] for q in found} & {"no_rocking", "over_trimmed", "too_few_primitives"}
    assert all("the transform stage rejects it" in q["message"] for q in found), found


def test_validate_knows_every_rejection_the_analysis_raises():
    """``cli.ANALYSIS_CODES`` (a dataset ``validate`` finds wholly left out) are the codes
    ``analyse_demo`` rejects a demonstration with, read from its source."""
    import re

    from toothpbd.cli import ANALYSIS_CODES

    source = (REPO / "src" / "toothpbd" / "analysis" / "analyse.py").read_text()
    assert set(re.findall(r'_bad\(demo_id, "([a-z_]+)"', source)) == set(ANALYSIS_CODES)


def test_validate_names_a_trimming_window_too_long_for_a_demonstration(tmp_path, capsys):
    """``transform.trim_window_s`` at least half a demonstration: the stage's warning, an
    error under ``validation.strict`` for both the stage and ``validate``."""
    demo = write_small(tmp_path / "data/raw/mylab")
    long_window = ["transform.trim_window_s=6", "validation.strict=true"]
    stage = run_stage("transform", tmp_path, "dataset=mylab", *long_window)
    assert stage.returncode == 1 and "[window_too_long]" in stage.stderr, stage.stderr
    flags = [f for o in long_window for f in ("-o", o)]
    capsys.readouterr()
    assert cli(["validate", str(demo), *flags]) == EXIT_INVALID
    assert "[window_too_long]" in capsys.readouterr().out
    assert cli(["validate", str(demo), *flags[:2]]) == EXIT_OK
    assert "warning: transform.trim_window_s=6 s" in capsys.readouterr().out


def test_a_dataset_outside_data_raw_is_selected_by_overriding_raw_root(tmp_path):
    """Recordings under another root, no ``conf/dataset/<name>.yaml``: ``paths.raw_root=``
    on the command line registers the datasets under it, as ``conf/config.yaml``'s does."""
    from toothpbd.config import load_config

    root = tmp_path / "elsewhere"
    write_small(root / "extlab")
    stage = run_stage("transform", tmp_path, f"paths.raw_root={root}", "dataset=extlab")
    assert stage.returncode == 0, stage.stderr
    assert "extlab: 1 demonstrations" in stage.stdout
    cfg = load_config(f"paths.raw_root={root}", "dataset=extlab")
    assert (cfg.dataset.name, cfg.paths.raw_root) == ("extlab", str(root))
    assert cfg.dataset.generator is None
    # a sweep over two roots: the datasets under each are registered
    other = tmp_path / "other"
    write_small(other / "extlab", seed=1)
    sweep = run_stage("transform", tmp_path, "-m", "hydra/launcher=basic",
                      f"hydra.sweep.dir={tmp_path / 'sweep'}", f"paths.raw_root={root},{other}",
                      "dataset=extlab")
    assert sweep.returncode == 0, sweep.stderr
    assert sweep.stdout.count("extlab: 1 demonstrations") == 2, sweep.stdout


def test_the_commands_compose_the_conf_of_the_working_directory(tmp_path, monkeypatch,
                                                                 capsys):
    """A checkout's ``conf/`` in the working directory is the one ``validate`` composes
    (here one whose ``validation.min_rows`` the recording does not meet); elsewhere, the
    package's own."""
    import shutil

    demo = write_small(tmp_path / "ds")
    monkeypatch.chdir(tmp_path)
    assert cli(["validate", str(demo)]) == EXIT_OK
    shutil.copytree(REPO / "conf", tmp_path / "conf")
    text = (tmp_path / "conf" / "config.yaml").read_text()
    assert text.count("\n  min_rows: 50\n") == 1
    (tmp_path / "conf" / "config.yaml").write_text(
        text.replace("\n  min_rows: 50\n", "\n  min_rows: 100000\n"))
    capsys.readouterr()
    assert cli(["validate", str(demo)]) == EXIT_INVALID
    assert "[too_short]" in capsys.readouterr().out


def test_validate_and_info_take_the_demonstration_directory_as_dot(tmp_path, monkeypatch):
    """``validate .`` inside a demonstration: its setup.yaml's demo_id is checked against
    the directory's own name, not against the empty name of ``.``."""
    demo = write_small(tmp_path / "ds")
    monkeypatch.chdir(demo)
    assert cli(["validate", "."]) == EXIT_OK
    assert cli(["info", "."]) == EXIT_OK
    monkeypatch.chdir(demo / "..")
    assert cli(["validate", f"{demo.name}/../{demo.name}"]) == EXIT_OK


def test_info_prints_a_table_and_json_on_request(tmp_path, capsys):
    write_small(tmp_path / "ds", seed=1)
    assert cli(["info", str(tmp_path / "ds")]) == EXIT_OK
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["demo", "format", "jaw", "tooth", "valid", "pose", "rows",
                              "pose", "s", "pose", "Hz", "wrench", "rows", "wrench", "s",
                              "wrench", "Hz", "offset", "s"]
    row = out[2].split()
    assert row[1:5] == ["parquet", "pig", "molar", "yes"]
    assert float(row[7]) == pytest.approx(80.0, rel=0.01)     # the pose rate of the demo
    assert row[8] == "801"                                    # wrench rows: 8 s at 100 Hz
    assert out[-1] == "1 demonstration(s), 0 invalid"
    assert cli(["info", "--json", str(tmp_path / "ds")]) == EXIT_OK
    (r,) = json.loads(capsys.readouterr().out)
    assert r["wrench"]["rows"] == 801 and r["valid"]


def test_info_table_marks_an_invalid_demo_and_a_missing_stream():
    rows = [{"demo": "a", "format": "csv", "valid": False, "problems": 3,
             "pose": {"rows": 10, "duration_s": 1.0, "median_rate_hz": 9.0}}]
    lines = info_table(rows).splitlines()
    cells = lines[2].split()
    assert cells[:4] == ["a", "csv", "?", "?"]                # no setup: jaw and tooth unknown
    assert cells[4:6] == ["no", "(3)"] and cells[6:9] == ["10", "1.0", "9.0"]
    assert cells[9:] == ["–"] * 4                            # no wrench stream, no offset


def test_info_goes_on_after_a_missing_path_and_exits_1(tmp_path, capsys):
    write_small(tmp_path / "ds")
    assert cli(["info", str(tmp_path / "nope"), str(tmp_path / "ds")]) == EXIT_INVALID
    captured = capsys.readouterr()
    assert "nope: no demonstration found" in captured.err
    assert "1 demonstration(s)" in captured.out


def test_a_wrong_setting_exits_2_naming_it(tmp_path, capsys):
    write_small(tmp_path / "ds")
    assert cli(["validate", str(tmp_path / "ds"), "-o", "validation.min_rowz=3"]) == EXIT_USAGE
    assert "min_rowz" in capsys.readouterr().err
    assert cli(["info", str(tmp_path / "ds"), "-o", "validation.min_rows=-1"]) == EXIT_USAGE
    assert "validation.min_rows" in capsys.readouterr().err
    # a value of the wrong type: the key and the reason, not only "Error merging override"
    assert cli(["validate", str(tmp_path / "ds"), "-o", "transform.resample_hz=abc"]) \
        == EXIT_USAGE
    err = capsys.readouterr().err
    assert "transform.resample_hz='abc': must be a number" in err
