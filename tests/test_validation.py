"""Every documented bad case is rejected with file, column and row named."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from conftest import CFG, TOPICS, default_config, edit_setup, write_small
from toothpbd.cli import main as cli
from toothpbd.data.validation import validate_demo
from toothpbd.errors import DatasetError, RecordingError
from toothpbd.io import write_parquet


def _edit(d: Path, stream: str, fn) -> None:
    path = d / f"{stream}.parquet"
    df = pd.read_parquet(path)
    df = fn(df)
    write_parquet(df, path)


def _set(stream, col, rows, value):
    def fn(df):
        df.loc[rows, col] = value
        return df
    return lambda d: _edit(d, stream, fn)


def _truncate(d):
    raw = (d / "wrench.parquet").read_bytes()
    (d / "wrench.parquet").write_bytes(raw[: len(raw) // 2])


def _null(d):
    t = pq.read_table(d / "wrench.parquet")
    col = t.column("fz_N").to_pylist()
    col[100] = None
    col[250] = None
    t = t.set_column(t.column_names.index("fz_N"), "fz_N", pa.array(col, pa.float64()))
    pq.write_table(t, d / "wrench.parquet")


def _mistyped(d):
    t = pq.read_table(d / "pose.parquet")
    x = pa.array(np.round(t.column("x_m").to_numpy() * 1000).astype(np.int64))
    t = t.set_column(t.column_names.index("x_m"), "x_m", x)
    pq.write_table(t, d / "pose.parquet")


def _shuffle_time(d):
    def fn(df):
        t = df["t_s"].to_numpy().copy()
        t[300], t[301] = t[301], t[300]
        df["t_s"] = t
        return df
    _edit(d, "pose", fn)


def _duplicate_time(d):
    def fn(df):
        t = df["t_s"].to_numpy().copy()
        t[200] = t[199]
        df["t_s"] = t
        return df
    _edit(d, "pose", fn)


def _gap(d):
    _edit(d, "wrench", lambda df: df.drop(index=range(400, 450)).reset_index(drop=True))


def _too_short(d):
    _edit(d, "pose", lambda df: df.iloc[:30].reset_index(drop=True))
    _edit(d, "wrench", lambda df: df.iloc[:40].reset_index(drop=True))


def _no_overlap(d):
    def fn(df):
        df["t_s"] = df["t_s"] + 7.0
        return df
    _edit(d, "wrench", fn)


def _degrees(d):
    def fn(df):
        df["c_rad"] = np.degrees(df["c_rad"]) + 180.0
        return df
    _edit(d, "pose", fn)


def _millimetres(d):
    def fn(df):
        df[["x_m", "y_m", "z_m"]] = df[["x_m", "y_m", "z_m"]] * 1000.0 + 3000.0
        return df
    _edit(d, "pose", fn)


def _saturated(d):
    _set("wrench", "fy_N", list(range(500, 520)), 660.0)(d)


def _not_rigid(d):
    import yaml

    H = yaml.safe_load((d / "setup.yaml").read_text())["H_r2s"]
    H[0][0] *= 1.1
    edit_setup(d, H_r2s=H)


def _degenerate(d):
    import yaml

    teeth = yaml.safe_load((d / "setup.yaml").read_text())["tooth_positions_m"]
    teeth["next"] = list(teeth["target"])
    edit_setup(d, tooth_positions_m=teeth)


def _rate_mismatch(d):
    edit_setup(d, rates_hz={"pose": 80.0, "wrench": 1000.0})


def _missing_column(d):
    _edit(d, "wrench", lambda df: df.drop(columns=["ty_Nm"]))


def _extra_column(d):
    def fn(df):
        df["temperature_C"] = 21.0
        return df
    _edit(d, "pose", fn)


def _missing_setup_key(d):
    edit_setup(d, sensor_range=None)


def _bad_jaw(d):
    edit_setup(d, jaw="cow")


def _csv_text(d):
    df = pd.read_parquet(d / "pose.parquet")
    (d / "pose.parquet").unlink()
    (d / "wrench.parquet").rename(d / "wrench.keep")
    pd.read_parquet(d / "wrench.keep").to_csv(d / "wrench.csv", index=False)
    (d / "wrench.keep").unlink()
    df = df.astype({"y_m": object})
    df.loc[77, "y_m"] = "12,5"
    df.to_csv(d / "pose.csv", index=False)


def _nan_in_h(d):
    import yaml

    H = yaml.safe_load((d / "setup.yaml").read_text())["H_r2s"]
    H[1][3] = float("nan")
    edit_setup(d, H_r2s=H)


def _inf_tooth(d):
    import yaml

    teeth = yaml.safe_load((d / "setup.yaml").read_text())["tooth_positions_m"]
    teeth["target"][2] = float("inf")
    edit_setup(d, tooth_positions_m=teeth)


def _impossible_date(d):
    with open(d / "setup.yaml", "a") as fh:
        fh.write("recorded: 2016-02-30\n")


def _teeth_in_z_only(d):
    import yaml

    teeth = yaml.safe_load((d / "setup.yaml").read_text())["tooth_positions_m"]
    x, y, z = teeth["target"]
    teeth["previous"] = [x, y, z + 0.005]
    teeth["next"] = [x + 0.0005, y, z - 0.005]
    edit_setup(d, tooth_positions_m=teeth)


def _missing_wrench_rate(d):
    import yaml

    rates = yaml.safe_load((d / "setup.yaml").read_text())["rates_hz"]
    edit_setup(d, rates_hz={"pose": rates["pose"]})


def _imu_rate(d):
    import yaml

    rates = yaml.safe_load((d / "setup.yaml").read_text())["rates_hz"]
    edit_setup(d, rates_hz={**rates, "imu": 400.0})


def _rates_as_a_list(d):
    edit_setup(d, rates_hz=[80.0, 400.0])


def _empty_topic(d):
    edit_setup(d, topics={"pose": "", "wrench": "/ft_sensor/wrench"})


# (case, mutation, code, file, column, row)
CASES = [
    ("missing nested setup key", _missing_wrench_rate, "setup_missing_key", "setup.yaml",
     "rates_hz.wrench", None),
    ("unknown nested setup key", _imu_rate, "setup_invalid", "setup.yaml", "rates_hz.imu",
     None),
    ("setup section not a mapping", _rates_as_a_list, "setup_invalid", "setup.yaml", "rates_hz",
     None),
    ("NaN in H_r2s", _nan_in_h, "setup_invalid", "setup.yaml", "H_r2s", None),
    ("inf tooth position", _inf_tooth, "setup_invalid", "setup.yaml", "tooth_positions_m.target",
     None),
    ("impossible date", _impossible_date, "unreadable", "setup.yaml", None, None),
    ("teeth apart only in z", _teeth_in_z_only, "degenerate_tooth_positions", "setup.yaml",
     "tooth_positions_m", None),
    ("truncated file", _truncate, "unreadable", "wrench.parquet", None, None),
    ("missing column", _missing_column, "missing_column", "wrench.parquet", "ty_Nm", None),
    ("extra column", _extra_column, "extra_column", "pose.parquet", "temperature_C", None),
    ("mistyped column", _mistyped, "mistyped_column", "pose.parquet", "x_m", None),
    ("text in CSV", _csv_text, "mistyped_column", "pose.csv", "y_m", 77),
    ("NaN", _set("wrench", "fz_N", [123, 124], np.nan), "nan", "wrench.parquet", "fz_N", 123),
    ("null", _null, "null", "wrench.parquet", "fz_N", 100),
    ("+inf", _set("pose", "y_m", [222], np.inf), "inf", "pose.parquet", "y_m", 222),
    ("-inf", _set("wrench", "tx_Nm", [7], -np.inf), "inf", "wrench.parquet", "tx_Nm", 7),
    ("non-monotonic time", _shuffle_time, "non_monotonic_time", "pose.parquet", "t_s", 301),
    ("duplicate time", _duplicate_time, "duplicate_time", "pose.parquet", "t_s", 200),
    ("gap", _gap, "gap", "wrench.parquet", "t_s", 400),
    ("too short", _too_short, "too_short", "pose.parquet", "t_s", None),
    ("no overlap", _no_overlap, "no_overlap", "demo_00", None, None),
    ("angles in degrees", _degrees, "angle_units", "pose.parquet", "c_rad", 0),
    ("positions in mm", _millimetres, "position_units", "pose.parquet", "x_m", 0),
    ("force beyond range", _set("wrench", "fx_N", [50], 900.0), "out_of_range",
     "wrench.parquet", "fx_N", 50),
    ("saturation plateau", _saturated, "saturated", "wrench.parquet", "fy_N", 500),
    ("H_r2s not rigid", _not_rigid, "h_r2s_not_rigid", "setup.yaml", "H_r2s", None),
    ("coincident teeth", _degenerate, "degenerate_tooth_positions", "setup.yaml",
     "tooth_positions_m", None),
    ("rate mismatch", _rate_mismatch, "rate_mismatch", "wrench.parquet", "t_s", None),
    ("missing setup key", _missing_setup_key, "setup_missing_key", "setup.yaml",
     "sensor_range", None),
    ("unknown jaw", _bad_jaw, "setup_invalid", "setup.yaml", "jaw", None),
    ("empty topic name", _empty_topic, "setup_invalid", "setup.yaml", "topics", None),
]


@pytest.mark.parametrize(("case", "mutate", "code", "file", "column", "row"), CASES,
                         ids=[c[0] for c in CASES])
def test_bad_case_is_rejected_with_location(tmp_path, capsys, case, mutate, code, file, column,
                                            row):
    d = write_small(tmp_path / "ds")
    mutate(d)
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    hits = [p for p in info.value.problems if p.code == code]
    assert hits, f"{case}: expected {code}, got {info.value.codes}"
    p = hits[0]
    assert p.file.endswith(file) or Path(p.file).name == file or file in p.file
    assert p.column == column
    if row is not None:
        assert p.row == row
        assert f"row {row}" in p.message
        if p.t_s is not None:
            assert "t_s=" in p.message
    # the command line reports the same and exits non-zero, for the demo and the dataset
    for target in (d, d.parent):
        assert cli(["validate", str(target)]) == 1
        out = capsys.readouterr().out
        assert f"[{code}]" in out
        assert file in out
        if column is not None:
            label = "key" if file == "setup.yaml" else "column"
            assert f"{label} {column}" in out


@pytest.mark.parametrize(("factor", "unit"), [(1e3, "milliseconds"), (1e6, "microseconds"),
                                            (1e9, "nanoseconds")])
def test_time_stamps_in_another_unit_are_named_as_such(tmp_path, factor, unit):
    """``t_s`` written in ms (µs, ns): one problem names the unit and the factor, in place
    of a gap at every sample and a rate 1/1000 of the nominal; the other stream, in
    seconds, gets none."""
    d = write_small(tmp_path / "ds")
    _edit(d, "pose", lambda df: df.assign(t_s=df["t_s"] * factor))
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    pose = [p for p in info.value.problems if p.file.endswith("pose.parquet")]
    assert [p.code for p in pose] == ["time_unit"], info.value.problems
    assert f"looks like {unit}" in pose[0].message
    assert f"divide t_s by {factor:g}" in pose[0].message and pose[0].column == "t_s"
    assert not [p for p in info.value.problems if p.file.endswith("wrench.parquet")]


def test_a_rate_far_from_a_thousandth_of_the_nominal_is_a_mismatch(tmp_path):
    """A pose rate 1/300 of setup.yaml's is not read as milliseconds: 1000 times it lies
    beyond validation.rate_tolerance (0.5) of the nominal."""
    d = write_small(tmp_path / "ds")
    _edit(d, "pose", lambda df: df.assign(t_s=df["t_s"] * 300.0))
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    codes = {p.code for p in info.value.problems if p.file.endswith("pose.parquet")}
    assert "time_unit" not in codes and {"gap", "rate_mismatch"} <= codes


def test_an_unquoted_numeric_demo_id_is_named_with_the_quoting_it_needs(tmp_path):
    src = write_small(tmp_path / "ds")
    d = src.rename(src.parent / "007")
    text = (d / "setup.yaml").read_text()
    (d / "setup.yaml").write_text(text.replace(f"demo_id: {src.name}", "demo_id: 007"))
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    [p] = [p for p in info.value.problems if p.column == "demo_id"]
    assert "demo_id '7' differs from the directory name '007'" in p.message
    assert 'write demo_id: "007"' in p.message


@pytest.mark.parametrize(("stream", "column"), [("pose", "y_m"), ("pose", "b_rad"),
                                               ("wrench", "fz_N"), ("wrench", "tx_Nm")])
def test_an_infinite_value_is_one_problem_not_also_a_unit_or_range_one(tmp_path, stream,
                                                                       column):
    d = write_small(tmp_path / "ds")
    _set(stream, column, [40, 41, 42, 43, 44], np.inf)(d)
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    at_column = [p for p in info.value.problems if p.column == column]
    assert [p.code for p in at_column] == ["inf"] and at_column[0].row == 40
    assert "has 5 infinite value(s)" in at_column[0].message


@pytest.mark.parametrize(("case", "row"), [("row 10", 10), ("blank lines above", 10),
                                           ("quoted line breaks above", 10),
                                           ("a row of one empty quoted cell above", 11),
                                           ("row 0", 0), ("header a name short", 0)])
def test_a_csv_row_with_a_cell_too_many_is_named_by_its_row(tmp_path, case, row):
    d = write_small(tmp_path / "ds", fmt="csv")
    lines = (d / "pose.csv").read_text().splitlines()
    if case == "header a name short":
        lines[0] = lines[0].split(",", 1)[1]
    else:
        above = case == "a row of one empty quoted cell above"
        lines[row if above else 1 + row] += ",0.5"      # the header is the file's first line
    if case == "a row of one empty quoted cell above":  # a row to the parser, not a blank
        lines.insert(3, '""')
    if case == "blank lines above":         # counted by the parser as lines, not rows
        lines[5:5] = ["", "  "]
        lines.insert(0, "")
    if case == "quoted line breaks above":  # one row over three lines, one of them blank
        first, rest = lines[3].split(",", 1)
        lines[3] = f'"{first}\n\n",{rest}'
    text = "\n".join(lines) + "\n"
    (d / "pose.csv").write_text(text)
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    [p] = [p for p in info.value.problems if p.file.endswith("pose.csv")]
    assert p.code == "unreadable" and p.row == row
    assert f"row {row} " in p.message
    if case != "header a name short":
        line = 1 + next(i for i, t in enumerate(text.splitlines()) if t.endswith(",0.5"))
        assert f"(line {line} of the file) has " in p.message


def test_a_null_clock_offset_is_the_optional_key_left_out(tmp_path):
    d = write_small(tmp_path / "ds")
    import yaml

    mapping = yaml.safe_load((d / "setup.yaml").read_text())
    mapping["clock_offset_s"] = None
    (d / "setup.yaml").write_text(yaml.safe_dump(mapping))
    assert "clock_offset_s: null" in (d / "setup.yaml").read_text()
    vd = validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    assert vd.recording.setup.clock_offset_s == 0.0


def test_an_empty_topic_on_the_command_line_is_a_setting_error(tmp_path, capsys):
    d = write_small(tmp_path / "ds")
    assert cli(["validate", str(d), "--pose-topic="]) == 2
    err = capsys.readouterr().err
    assert "topics.pose" in err


@pytest.mark.parametrize(("name", "reads", "kind"), [
    ("94889e8036", "inf", "a number"), ("1e3", "1000.0", "a number"),
    ("2024-05-01", "datetime.date(2024, 5, 1)", "a date"),
    ("true", "True", "a boolean"), ("yes", "True", "a boolean"), ("off", "False", "a boolean"),
])
def test_an_unquoted_demo_id_yaml_reads_as_no_text_is_named_with_the_quoting_it_needs(
        tmp_path, name, reads, kind):
    src = write_small(tmp_path / "ds")
    d = src.rename(src.parent / name)
    text = (d / "setup.yaml").read_text()
    (d / "setup.yaml").write_text(text.replace(f"demo_id: {src.name}", f"demo_id: {name}"))
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    [p] = [p for p in info.value.problems if p.column == "demo_id"]
    assert f"got {reads}" in p.message
    assert f'YAML reads an unquoted {name} as {kind}: write demo_id: "{name}"' in p.message
    (d / "setup.yaml").write_text(text.replace(f"demo_id: {src.name}", f'demo_id: "{name}"'))
    validate_demo(d, CFG.validation, CFG.repair, TOPICS)


def test_valid_recordings_pass_in_every_format(tmp_path, capsys):
    write_small(tmp_path / "ds", seed=1)
    write_small(tmp_path / "csv", fmt="csv", seed=2)
    assert cli(["validate", str(tmp_path / "ds"), str(tmp_path / "csv")]) == 0
    out = capsys.readouterr().out
    assert "2 valid, 0 invalid" in out


def test_all_problems_of_a_file_are_reported_at_once(tmp_path):
    d = write_small(tmp_path / "ds")
    _set("wrench", "fz_N", [10], np.nan)(d)
    _set("wrench", "fx_N", [20], 900.0)(d)
    _gap(d)
    _set("pose", "a_rad", [5], 400.0)(d)
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    assert {"nan", "out_of_range", "gap", "angle_units"} <= info.value.codes


def test_single_file_is_checked_with_its_setup(tmp_path, capsys):
    d = write_small(tmp_path / "ds")
    _set("wrench", "fz_N", [33], np.nan)(d)
    assert cli(["validate", str(d / "wrench.parquet")]) == 1
    assert "row 33" in capsys.readouterr().out
    assert cli(["validate", str(d / "pose.parquet")]) == 0


def test_missing_path_is_invalid(tmp_path, capsys):
    assert cli(["validate", str(tmp_path / "nope")]) == 1


def test_duplicate_rows_are_dropped_only_when_asked_and_counted(tmp_path):
    d = write_small(tmp_path / "ds")

    def dup(df):
        return pd.concat([df.iloc[:100], df.iloc[99:100], df.iloc[100:]]).reset_index(drop=True)

    _edit(d, "pose", dup)
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    assert "duplicate_time" in info.value.codes
    vd = validate_demo(d, CFG.validation, replace(CFG.repair, drop_duplicate_rows=True), TOPICS)
    assert vd.repairs["pose"].duplicate_rows_dropped == 1
    assert vd.rows_read["pose"] == len(vd.pose) + 1


def test_short_gaps_are_filled_only_when_asked_and_counted(tmp_path):
    d = write_small(tmp_path / "ds", timestamp_jitter_s=0.0)
    original = pd.read_parquet(d / "wrench.parquet")
    _edit(d, "wrench", lambda df: df.drop(index=range(300, 306)).reset_index(drop=True))
    _set("wrench", "fz_N", [500, 501], np.nan)(d)
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    assert {"gap", "nan"} <= info.value.codes
    with pytest.raises(RecordingError):  # a hole of 6 samples is longer than 5
        validate_demo(d, CFG.validation, replace(CFG.repair, fill_gaps_max_samples=5), TOPICS)
    vd = validate_demo(d, CFG.validation, replace(CFG.repair, fill_gaps_max_samples=6), TOPICS)
    counts = vd.repairs["wrench"]
    assert counts.rows_inserted == 6
    assert counts.values_filled == 2
    assert len(vd.wrench) == len(original)
    np.testing.assert_allclose(vd.wrench["t_s"], original["t_s"], atol=1e-9)


def _jittered_60hz_stream(jitter, keep=None):
    """A 600-row wrench stream at 60 Hz, each stamp moved by up to ``jitter`` of a
    period; the rows where ``keep`` is False taken out. Returns it and the full stamps."""
    from toothpbd.data.recording import Stream

    rng = np.random.default_rng(7)
    period = 1 / 60
    t = np.arange(600) * period + rng.uniform(-jitter, jitter, 600) * period
    keep = np.ones(600, bool) if keep is None else keep
    return Stream("wrench", "wrench.parquet",
                  pd.DataFrame({"t_s": t[keep], "fx_N": np.sin(t)[keep]})), t


@pytest.mark.parametrize("jitter", [0.0, 1 / 6, 1 / 3])
def test_a_complete_jittered_stream_gets_no_rows_inserted(jitter):
    """No row is missing, so none is inserted, with stamps jittered by up to a third of
    a period (repair.fill_gaps_min_periods 1.75: a step up to 1 + 2/3 periods is no hole)."""
    from toothpbd.data.validation import fill_short_gaps

    whole, t = _jittered_60hz_stream(jitter)
    assert fill_short_gaps(whole, 3, CFG.repair.fill_gaps_min_periods) == (0, 0, 0)
    assert np.array_equal(whole.data["t_s"], t)


@pytest.mark.parametrize("jitter", [0.0, 1 / 6])
def test_holes_of_one_two_and_three_rows_get_one_row_each(jitter):
    """Rows taken out of a 60 Hz stream (holes of 1, 2 and 3 rows) are put back, one
    each, near the stamps they had, where the jitter (up to a sixth of a period) leaves
    the holes apart from the stream's own steps."""
    from toothpbd.data.validation import fill_short_gaps

    keep = np.ones(600, bool)
    keep[[100, 200, 201, 300, 301, 302]] = False
    holed, t = _jittered_60hz_stream(jitter, keep)
    assert fill_short_gaps(holed, 3, CFG.repair.fill_gaps_min_periods) == (0, 0, 6)
    assert len(holed.data) == 600
    np.testing.assert_allclose(holed.data["t_s"], t, atol=(0.2 + jitter) / 60)


def test_a_stream_slower_than_its_stated_rate_gets_no_rows_inserted(tmp_path):
    """rates_hz may state a rate within rate_tolerance of the stream's; the holes are
    judged against the stream's own sampling, not the stated rate."""
    import yaml

    d = write_small(tmp_path / "ds", timestamp_jitter_s=0.0)
    rates = yaml.safe_load((d / "setup.yaml").read_text())["rates_hz"]
    edit_setup(d, rates_hz={**rates, "wrench": rates["wrench"] * 1.6,
                            "pose": rates["pose"] * 1.6})
    vd = validate_demo(d, CFG.validation, replace(CFG.repair, fill_gaps_max_samples=3), TOPICS)
    assert vd.repairs["wrench"].rows_inserted == 0 and vd.repairs["pose"].rows_inserted == 0
    assert len(vd.wrench) == vd.rows_read["wrench"]


def test_info_summarises_every_demonstration(tmp_path, capsys):
    import json

    write_small(tmp_path / "ds", seed=1)
    write_small(tmp_path / "ds2", fmt="csv", seed=2)
    assert cli(["info", "--json", str(tmp_path / "ds"), str(tmp_path / "ds2")]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["format"] for r in rows] == ["parquet", "csv"]
    assert all(r["valid"] and r["jaw"] == "pig" for r in rows)
    assert rows[0]["pose"]["median_rate_hz"] == pytest.approx(80.0, rel=0.01)
    assert rows[0]["wrench"]["rows"] == 801
    assert cli(["info", str(tmp_path / "missing")]) == 1   # no data: exit 1 (cli.EXIT_INVALID)


# ------------------------------------------------- plausibility: valid but wrong

def _copy_demo(src: Path, root: Path) -> Path:
    import shutil

    out = root / src.name
    shutil.copytree(src, out)
    return out


def _offset_off(d):
    import yaml

    edit_setup(d, clock_offset_s=yaml.safe_load((d / "setup.yaml").read_text())
               ["clock_offset_s"] + 2.0)


def _h_inverted(d):
    import yaml

    H = np.asarray(yaml.safe_load((d / "setup.yaml").read_text())["H_r2s"])
    edit_setup(d, H_r2s=np.linalg.inv(H).tolist())


def _kilonewtons(d):
    def fn(df):
        for c in df.columns[1:]:
            df[c] = df[c] / 1000.0
        return df
    _edit(d, "wrench", fn)


def _neighbours_swapped(d):
    import yaml

    teeth = yaml.safe_load((d / "setup.yaml").read_text())["tooth_positions_m"]
    teeth["previous"], teeth["next"] = teeth["next"], teeth["previous"]
    edit_setup(d, tooth_positions_m=teeth)


def _wrench_sign_reversed(d):
    def fn(df):
        for c in df.columns[1:]:
            df[c] = -df[c]
        return df
    _edit(d, "wrench", fn)


def _no_rocking(d):
    """The handle held in contact without rocking: its pose still, but for a jitter of
    10 µm and 10 µrad (the wrench as recorded)."""
    def fn(df):
        rng = np.random.default_rng(0)
        for c in df.columns[1:]:
            df[c] = df[c].iloc[0] + rng.normal(0.0, 1e-5, len(df))
        return df
    _edit(d, "pose", fn)


def _euler_angles_as(seq):
    """The orientations written as ``seq`` Euler angles (in a_rad, b_rad, c_rad)."""
    from scipy.spatial.transform import Rotation

    def fn(df):
        cols = ["a_rad", "b_rad", "c_rad"]
        df[cols] = Rotation.from_euler("ZYX", df[cols].to_numpy()).as_euler(seq)
        return df
    return lambda d: _edit(d, "pose", fn)


# (case, mutation, code, words of the likely cause in the message)
WRONG_BUT_VALID = [
    ("Euler angles XYZ", _euler_angles_as("XYZ"), "euler_convention",
     "look like intrinsic XYZ angles"),
    ("Euler angles reversed", _euler_angles_as("xyz"), "euler_convention",
     "the ZYX angles in the column order c, b, a"),
    ("no rocking", _no_rocking, "no_rocking", "a demonstration rocks the tooth"),
    ("wrench sign reversed", _wrench_sign_reversed, "torque_sign", "opposite sign convention"),
    ("clock offset off by 2 s", _offset_off, "clock_offset_suspect", "off by -2"),
    ("H_r2s inverted", _h_inverted, "rotation_centre_far", "H_r2s looks inverted"),
    ("forces in kN", _kilonewtons, "force_units", "kN"),
    ("previous and next swapped", _neighbours_swapped, "first_side", "swapped"),
]


def _warnings(d, validation=CFG.validation):
    from toothpbd.data.validation import inspect_demo

    _, problems, _, _ = inspect_demo(d, validation, CFG.repair, TOPICS)
    assert not [p for p in problems if p.is_error], problems
    return problems


@pytest.mark.parametrize("demo", ["pig_03", "plastic_02"])
@pytest.mark.parametrize(("case", "mutate", "code", "cause"), WRONG_BUT_VALID,
                         ids=[c[0] for c in WRONG_BUT_VALID])
def test_a_valid_but_wrong_recording_is_flagged_with_its_likely_cause(
        default_dataset, tmp_path, demo, case, mutate, code, cause):
    d = _copy_demo(default_dataset / demo, tmp_path)
    assert _warnings(d) == []
    mutate(d)
    found = _warnings(d)
    assert [p.code for p in found] == [code], found
    assert cause in found[0].message and found[0].severity == "warning"
    # validation.strict makes it an error
    with pytest.raises(RecordingError) as info:
        validate_demo(d, replace(CFG.validation, strict=True), CFG.repair, TOPICS)
    assert info.value.codes == {code}


def test_a_wrench_stream_covering_part_of_the_pose_stream_is_flagged_with_its_count(
        default_dataset, tmp_path):
    """The sensor's recording stopped at 40 % of the pose stream: a warning naming how
    many pose rows the alignment drops, the number the stage counts."""
    from toothpbd.data.ingest import ingest_dataset

    d = _copy_demo(default_dataset / "pig_03", tmp_path / "ds")
    tp = pd.read_parquet(d / "pose.parquet")["t_s"].to_numpy()
    offset = float(yaml.safe_load((d / "setup.yaml").read_text())["clock_offset_s"])
    stop = tp[0] + 0.4 * (tp[-1] - tp[0])
    _edit(d, "wrench", lambda df: df[df["t_s"] - offset <= stop].reset_index(drop=True))
    found = _warnings(d)
    assert [p.code for p in found] == ["partial_overlap"], found
    qc = ingest_dataset(tmp_path / "ds", CFG.validation, CFG.repair, CFG.align, TOPICS).qc
    dropped = qc["demos"]["pig_03"]["alignment"]["rows_dropped_outside_overlap"]
    assert 0.5 * len(tp) < dropped < 0.7 * len(tp)
    assert found[0].message.startswith(f"{dropped} of the {len(tp)} pose rows")
    assert qc["totals"]["warnings"] == 1


@pytest.mark.parametrize("demo", ["pig_03", "plastic_02"])
def test_a_recording_that_starts_mid_rocking_is_not_taken_for_one_without(
        default_dataset, tmp_path, demo):
    """Cut to start at 20, 40 or 60 % of the demonstration (first contact mid-rocking):
    the handle still turns far from its first orientation in contact, so no no_rocking
    (the side check may then warn: the first movement seen is not the first made)."""
    from toothpbd.data.validation import inspect_demo

    for start in (0.2, 0.4, 0.6):
        d = _copy_demo(default_dataset / demo, tmp_path / f"cut_{start}")
        for stream in ("pose", "wrench"):
            t = pd.read_parquet(d / f"{stream}.parquet")["t_s"]
            cut = float(t.iloc[0] + start * (t.iloc[-1] - t.iloc[0]))
            _edit(d, stream, lambda df, cut=cut: df[df["t_s"] >= cut].reset_index(drop=True))
        _, problems, _, _ = inspect_demo(d, CFG.validation, CFG.repair, TOPICS)
        assert not [p for p in problems if p.is_error], (start, problems)
        assert "no_rocking" not in {p.code for p in problems}, (start, problems)


def test_no_false_alarm_on_the_built_in_and_generated_datasets(default_dataset, tmp_path):
    from toothpbd.data.ingest import ingest_dataset
    from toothpbd.world.kinematic import generate_dataset

    kinematic = default_config("dataset=kinematic").dataset.kinematic
    datasets = [default_dataset]
    for seed in (0, 1):
        generate_dataset(tmp_path / f"kinematic_{seed}", kinematic, seed)
        datasets.append(tmp_path / f"kinematic_{seed}")
    write_small(tmp_path / "small")
    datasets.append(tmp_path / "small")
    for ds in datasets:
        qc = ingest_dataset(ds, CFG.validation, CFG.repair, CFG.align, TOPICS).qc
        assert qc["totals"]["warnings"] == 0, (ds, qc["warnings"])
    strict = replace(CFG.validation, strict=True)
    ingest_dataset(default_dataset, strict, CFG.repair, CFG.align, TOPICS)


def test_trim_window_longer_than_the_demonstrations_is_flagged():
    from toothpbd.data.plausibility import check_window

    durations = {"a": 60.0, "b": 20.0}
    assert check_window("transform.trim_window_s", 1.5, durations, CFG.validation) == []
    found = check_window("transform.trim_window_s", 15.0, durations, CFG.validation)
    assert [p.code for p in found] == ["window_too_long"]
    assert "b" in found[0].message and "1 demonstration" in found[0].message
    assert len(check_window("transform.trim_window_s", 1e4, durations, CFG.validation)) == 1


# ------------------------------------------------------ nothing dropped silently

def test_files_that_are_not_read_are_listed_counted_and_strict_rejects_them(tmp_path, capsys):
    from toothpbd.data.ingest import ingest_dataset

    ds = tmp_path / "ds"
    d = write_small(ds)
    (d / "notes.txt").write_text("operator A")
    (d / "pose.PARQUET").write_bytes((d / "pose.parquet").read_bytes())
    other = write_small(tmp_path / "tmp2", seed=3)
    other.rename(ds / "demo_01")
    (ds / "demo_01" / "setup.yaml").rename(ds / "demo_01" / "setup.yml")
    (ds / "readme.md").write_text("lab notes")
    (ds / ".hidden").mkdir()
    qc = ingest_dataset(ds, CFG.validation, CFG.repair, CFG.align, TOPICS).qc
    assert qc["totals"]["unread_entries"] == qc["totals"]["warnings"] == 4
    assert sorted(Path(w["file"]).name for w in qc["warnings"]) == \
        ["demo_01", "notes.txt", "pose.PARQUET", "readme.md"]
    yml = next(w for w in qc["warnings"] if w["file"].endswith("demo_01"))
    assert "setup.yml" in yml["message"] and yml["code"] == "unread_directory"
    assert cli(["validate", str(ds)]) == 0
    out = capsys.readouterr().out
    assert out.count("warning: not read") == 4 and "4 warning(s)" in out
    assert cli(["validate", str(ds), "-o", "validation.strict=true"]) == 1
    with pytest.raises(RecordingError) as info:
        ingest_dataset(ds, replace(CFG.validation, strict=True), CFG.repair, CFG.align, TOPICS)
    assert info.value.codes == {"unread_file", "unread_directory"}


def test_one_demonstration_of_a_dataset_is_ingested_alone_with_or_without_the_survey(tmp_path):
    """``only`` reads the named demonstrations and looks at no other; the entries that are
    not read are still listed (and strict still rejects them) unless ``survey`` is off,
    for a directory already surveyed."""
    from toothpbd.data.ingest import ingest_dataset

    ds = tmp_path / "ds"
    write_small(ds)                                     # demo_00
    other = write_small(tmp_path / "tmp2", seed=3)
    other.rename(ds / "demo_01")
    edit_setup(ds / "demo_01", demo_id="demo_01")
    (ds / "readme.md").write_text("lab notes")
    (ds / "demo_02").mkdir()                            # an unread directory, not named
    whole = ingest_dataset(ds, CFG.validation, CFG.repair, CFG.align, TOPICS)
    one = ingest_dataset(ds, CFG.validation, CFG.repair, CFG.align, TOPICS, only=["demo_01"])
    assert list(one.setups) == ["demo_01"]
    pd.testing.assert_frame_equal(
        one.samples, whole.samples[whole.samples["demo_id"] == "demo_01"].reset_index(drop=True))
    assert sorted(Path(w["file"]).name for w in one.qc["warnings"]) == ["demo_02", "readme.md"]
    alone = ingest_dataset(ds, CFG.validation, CFG.repair, CFG.align, TOPICS,
                           only=["demo_01"], survey=False)
    pd.testing.assert_frame_equal(alone.samples, one.samples)
    assert alone.qc["warnings"] == [] and alone.qc["totals"]["unread_entries"] == 0
    strict = replace(CFG.validation, strict=True)
    with pytest.raises(RecordingError) as info:
        ingest_dataset(ds, strict, CFG.repair, CFG.align, TOPICS, only=["demo_01"])
    assert info.value.codes == {"unread_file", "unread_directory"}
    ingest_dataset(ds, strict, CFG.repair, CFG.align, TOPICS, only=["demo_01"], survey=False)
    # a name that is no demonstration of the dataset reads nothing, nor one outside it
    outside = write_small(tmp_path / "outside")
    for name in ("demo_02", f"../outside/{outside.name}", str(outside), "..", ""):
        with pytest.raises(DatasetError, match="holds no demonstration"):
            ingest_dataset(ds, CFG.validation, CFG.repair, CFG.align, TOPICS, only=[name])


def test_a_dataset_whose_only_metadata_files_are_misnamed_says_so(tmp_path, capsys):
    """Every demonstration's ``setup.yaml`` named ``setup.yml``: no demonstration, and the
    stages' and ``validate``'s messages name the folders and the file name they need."""
    from toothpbd.cli import main as cli
    from toothpbd.data.ingest import ingest_dataset

    ds = tmp_path / "ds"
    ds.mkdir()
    for name in ("demo_00", "demo_01"):
        write_small(tmp_path / name).rename(ds / name)
        (ds / name / "setup.yaml").rename(ds / name / "setup.yml")
    with pytest.raises(DatasetError) as info:
        ingest_dataset(ds, CFG.validation, CFG.repair, CFG.align, TOPICS)
    message = str(info.value)
    assert "holds no demonstration" in message
    assert "must be named setup.yaml" in message
    names = sorted(p.name for p in ds.iterdir())
    assert all(f"{n}/ holds setup.yml" in message for n in names) and len(names) == 2
    assert cli(["validate", str(ds)]) == 1
    out = capsys.readouterr().out
    assert f"{names[0]}/ holds setup.yml" in out and "must be named setup.yaml" in out
    # one demonstration's own directory given: the same hint, for that directory
    assert cli(["validate", str(ds / names[0])]) == 1
    out = capsys.readouterr().out
    assert (f"{names[0]}/ itself holds setup.yml: a demonstration's metadata file must be "
            "named setup.yaml") in out


# ------------------------------------------------------- every setting checked

@pytest.mark.parametrize(("override", "key"), [
    ("robot.dt_s=0", "robot.dt_s"),
    ("robot.inertia=-1", "robot.inertia"),
    ("robot.stiffness_Nm_per_rad=1e12", "robot.stiffness_Nm_per_rad"),
    ("robot.command_hz=-10", "robot.command_hz"),
    ("transform.resample_hz=inf", "transform.resample_hz"),
    ("transform.resample_hz=1e9", "transform.resample_hz"),
    ("simulate.dt_s=nan", "simulate.dt_s"),
    ("fce.alpha=nan", "fce.alpha"),
    ("fce.loose_slope_ratio=1.5", "fce.loose_slope_ratio"),
    ("fce.keep_samples=-1", "fce.keep_samples"),
    ("rig.sensor.force_range_N=inf", "rig.sensor.force_range_N"),
    ("validation.max_pivot_distance_m=-1", "validation.max_pivot_distance_m"),
    ("validation.euler_fit_ratio=1.0", "validation.euler_fit_ratio"),
    ("validation.first_side=left", "validation.first_side"),
    ("paths.files.samples=''", "paths.files.samples"),
    ("+robot.gain=3", "robot.gain"),
    ("+surprise=1", "surprise"),
])
def test_every_setting_is_checked_naming_key_and_value(override, key):
    from toothpbd.config import check_config
    from toothpbd.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        check_config(default_config(override))
    assert info.value.key == key


def test_a_stage_rejects_a_key_added_with_plus(tmp_path):
    import subprocess
    import sys

    from conftest import REPO

    r = subprocess.run([sys.executable, str(REPO / "stages" / "transform.py"),
                        "+transform.trim_windw_s=3"], cwd=tmp_path, capture_output=True,
                       text=True, check=False)
    assert r.returncode == 1
    assert "transform.trim_windw_s" in r.stderr and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_step_back_in_time_or_a_nan_stamp_hides_no_other_time_problem(tmp_path):
    # the gap and the rate mismatch are found beside a back-step and a NaN time stamp, at
    # the rows of the file
    d = write_small(tmp_path / "ds")
    _gap(d)                                                  # wrench rows 400..449 missing

    def back_and_nan(df):
        df.loc[100, "t_s"], df.loc[101, "t_s"] = df.loc[101, "t_s"], df.loc[100, "t_s"]
        df.loc[700, "t_s"] = np.nan
        return df
    _edit(d, "wrench", back_and_nan)
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    by_code = {p.code: p for p in info.value.problems if p.file.endswith("wrench.parquet")}
    assert {"non_monotonic_time", "gap", "nan"} <= set(by_code)
    assert by_code["non_monotonic_time"].row == 101
    assert by_code["gap"].row == 400                        # the first row after the hole
    assert by_code["nan"].row == 700


def test_time_stamps_in_epoch_seconds_are_named_to_the_microsecond(tmp_path):
    d = write_small(tmp_path / "ds")
    epoch = 1_700_000_000.0
    edit_setup(d, clock_offset_s=0.0)
    for stream in ("pose", "wrench"):
        _edit(d, stream, lambda df: df.assign(t_s=df["t_s"] + epoch))
    _set("wrench", "fz_N", [33], np.nan)(d)
    t33 = pd.read_parquet(d / "wrench.parquet")["t_s"].iloc[33]
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    [p] = [p for p in info.value.problems if p.code == "nan"]
    assert f"t_s={t33:.6f}".rstrip("0").rstrip(".") in p.message
    assert "e+09" not in p.message


def test_fill_gaps_fills_null_and_nan_but_leaves_inf_an_error(tmp_path):
    d = write_small(tmp_path / "ds")
    _set("wrench", "fy_N", [50, 51], np.inf)(d)
    _set("wrench", "fz_N", [60, 61], np.nan)(d)
    repair = replace(CFG.repair, fill_gaps_max_samples=3)
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, repair, TOPICS)
    [p] = [p for p in info.value.problems if p.code == "inf"]
    assert p.column == "fy_N" and p.row == 50
    assert not any(p.column == "fz_N" for p in info.value.problems)     # the NaN was filled


def test_the_summary_counts_demonstrations_not_the_dataset_listing(tmp_path, capsys):
    write_small(tmp_path / "ds")
    (tmp_path / "ds" / "notes.txt").write_text("a stray file")
    assert cli(["validate", str(tmp_path / "ds")]) == 0
    out = capsys.readouterr().out
    assert "1 valid, 0 invalid, 1 warning(s)" in out
    assert cli(["validate", str(tmp_path / "ds"), "-o", "validation.strict=true"]) == 1
    out = capsys.readouterr().out
    assert "1 valid, 0 invalid" in out and "invalid dataset listing(s)" in out


def test_the_columns_beyond_a_limit_are_those_with_a_finite_value_that_far_out():
    from toothpbd.data.validation import _beyond

    rng = np.random.default_rng(11)
    specials = [np.nan, np.inf, -np.inf, -0.0, 0.0]
    for case in range(300):
        n = int(rng.integers(0, 6))
        data = pd.DataFrame({c: rng.normal(0.0, 2.0, n) for c in "abc"})
        for c in "abc":
            for i in np.flatnonzero(rng.random(n) < 0.3):
                data.loc[i, c] = specials[rng.integers(len(specials))]
        limits = {c: float(rng.choice([0.0, 1.0, 3.0, np.inf])) for c in "abd"}
        want = {c for c in limits if c in data
                and any(np.isfinite(v) and abs(v) >= limits[c] for v in data[c])}
        assert _beyond(data, limits) == want, (case, data, limits)


@pytest.mark.parametrize("rate_hz,t0", [(200.0, 0.0), (200.0, 1.7e9), (100.0, 12.34)])
def test_a_step_of_exactly_max_gap_factor_periods_is_no_gap_and_one_more_is(rate_hz, t0):
    """Stamps on a uniform grid with k − 1 samples missing, a step of k periods: no gap
    at k = max_gap_factor (the float difference of stamps, even epoch seconds, does not
    count as longer), a gap at k + 1."""
    from toothpbd.data.recording import Stream
    from toothpbd.data.validation import check_time

    k = int(CFG.validation.max_gap_factor)
    assert k == CFG.validation.max_gap_factor
    for missing, gap in ((k - 1, False), (k, True)):
        i = np.arange(2000)
        i = np.r_[i[:1000], i[1000 + missing:]]
        t = t0 + i / rate_hz
        stream = Stream("wrench", "wrench.parquet", pd.DataFrame({"t_s": t}))
        found = [p for p in check_time(stream, rate_hz, CFG.validation) if p.code == "gap"]
        assert bool(found) is gap, (missing, found)
        if gap:
            assert found[0].row == 1000


def test_after_a_repair_a_problem_names_the_files_row(tmp_path):
    """Two duplicate rows dropped before an infinite value, three missing rows filled in
    before one beyond the sensor's range: each problem names the row of the file (where
    a reader finds it), not the row of the repaired table."""
    d = write_small(tmp_path / "ds", timestamp_jitter_s=0.0)
    w = pd.read_parquet(d / "wrench.parquet")
    dup = pd.concat([w.iloc[:101], w.iloc[[100, 100]], w.iloc[101:]], ignore_index=True)
    dup.loc[502, "fx_N"] = np.inf                    # file row 502, repaired row 500
    write_parquet(dup, d / "wrench.parquet")
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, replace(CFG.repair, drop_duplicate_rows=True), TOPICS)
    (p,) = [p for p in info.value.problems if p.code == "inf"]
    assert p.row == 502 and "first at row 502" in p.message
    gap = w.drop(index=range(300, 303)).reset_index(drop=True)
    gap.loc[500, "fz_N"] = -1e4                      # file row 500, repaired row 503
    write_parquet(gap, d / "wrench.parquet")
    with pytest.raises(RecordingError) as info:
        validate_demo(d, CFG.validation, replace(CFG.repair, fill_gaps_max_samples=3), TOPICS)
    (p,) = [p for p in info.value.problems if p.code == "out_of_range"]
    assert p.row == 500 and "first at row 500" in p.message
    assert p.t_s == pytest.approx(gap.loc[500, "t_s"])
