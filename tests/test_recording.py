"""Readers: Parquet, CSV and rosbag2 (sqlite3 and MCAP) give the same recording."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from conftest import CFG, TOPICS, edit_setup, small_demo, write_small
from toothpbd.cli import main as cli
from toothpbd.data.recording import (
    POSE_COLUMNS,
    WRENCH_COLUMNS,
    detect_format,
    has_empty_cell,
    load_demo,
    parse_setup,
)
from toothpbd.data.validation import validate_demo


def write_rosbag(bag: Path, pose: pd.DataFrame, wrench: pd.DataFrame, storage: StoragePlugin,
                 pose_topic: str = "/forceps/pose", wrench_topic: str = "/ft_sensor/wrench"):
    """Write pose and wrench as PoseStamped / WrenchStamped with rosbags' own writer."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    PoseStamped = ts.types["geometry_msgs/msg/PoseStamped"]
    WrenchStamped = ts.types["geometry_msgs/msg/WrenchStamped"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    Pose = ts.types["geometry_msgs/msg/Pose"]
    Point = ts.types["geometry_msgs/msg/Point"]
    Quaternion = ts.types["geometry_msgs/msg/Quaternion"]
    Wrench = ts.types["geometry_msgs/msg/Wrench"]
    Vector3 = ts.types["geometry_msgs/msg/Vector3"]

    def stamp(t: float):
        ns = round(t * 1e9)
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), ns

    quats = Rotation.from_euler("ZYX", pose[["a_rad", "b_rad", "c_rad"]].to_numpy()).as_quat()
    with Writer(bag, version=9, storage_plugin=storage) as writer:
        cp = writer.add_connection(pose_topic, PoseStamped.__msgtype__, typestore=ts)
        cw = writer.add_connection(wrench_topic, WrenchStamped.__msgtype__, typestore=ts)
        events = []
        for row, q in zip(pose.itertuples(index=False), quats, strict=True):
            t, ns = stamp(row.t_s)
            msg = PoseStamped(header=Header(stamp=t, frame_id="robot_base"),
                              pose=Pose(position=Point(x=row.x_m, y=row.y_m, z=row.z_m),
                                        orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])))
            events.append((ns, cp, ts.serialize_cdr(msg, PoseStamped.__msgtype__)))
        for row in wrench.itertuples(index=False):
            t, ns = stamp(row.t_s)
            msg = WrenchStamped(header=Header(stamp=t, frame_id="ft_sensor"),
                                wrench=Wrench(force=Vector3(x=row.fx_N, y=row.fy_N, z=row.fz_N),
                                              torque=Vector3(x=row.tx_Nm, y=row.ty_Nm,
                                                             z=row.tz_Nm)))
            events.append((ns, cw, ts.serialize_cdr(msg, WrenchStamped.__msgtype__)))
        for ns, conn, data in sorted(events, key=lambda e: e[0]):
            writer.write(conn, ns, data)


def test_parquet_reads_back_what_was_written(tmp_path):
    demo = small_demo()
    d = write_small(tmp_path)
    vd = validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    assert vd.recording.format == "parquet"
    pd.testing.assert_frame_equal(vd.pose, demo.pose)
    pd.testing.assert_frame_equal(vd.wrench, demo.wrench)
    assert vd.setup.jaw == "pig"
    np.testing.assert_array_equal(vd.setup.H_r2s, demo.setup.H_r2s)
    np.testing.assert_array_equal(vd.setup.tooth_positions_m, demo.setup.tooth_positions_m)


def test_csv_written_by_a_lab_script_is_read(tmp_path):
    """A CSV as another tool would write it: shuffled column order, 9 significant digits."""
    demo = small_demo()
    d = write_small(tmp_path)
    (d / "pose.parquet").unlink()
    (d / "wrench.parquet").unlink()
    demo.pose[list(reversed(POSE_COLUMNS))].to_csv(d / "pose.csv", index=False,
                                                    float_format="%.9g")
    demo.wrench.to_csv(d / "wrench.csv", index=False, float_format="%.9g")
    vd = validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    assert vd.recording.format == "csv"
    assert list(vd.pose.columns) == list(POSE_COLUMNS)
    np.testing.assert_allclose(vd.pose.to_numpy(), demo.pose.to_numpy(), rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(vd.wrench.to_numpy(), demo.wrench.to_numpy(), rtol=1e-8,
                               atol=1e-9)


def test_parquet_written_by_pandas_is_read(tmp_path):
    """A lab exporting with plain ``DataFrame.to_parquet`` (pandas metadata, RangeIndex)."""
    demo = small_demo()
    d = write_small(tmp_path)
    demo.pose.to_parquet(d / "pose.parquet")
    demo.wrench.to_parquet(d / "wrench.parquet", index=False)
    vd = validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    pd.testing.assert_frame_equal(vd.pose, demo.pose)
    pd.testing.assert_frame_equal(vd.wrench, demo.wrench)


def test_csv_full_precision_round_trip(tmp_path):
    demo = small_demo()
    d = write_small(tmp_path, fmt="csv")
    vd = validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    np.testing.assert_array_equal(vd.pose.to_numpy(), demo.pose.to_numpy())
    np.testing.assert_array_equal(vd.wrench.to_numpy(), demo.wrench.to_numpy())


@pytest.mark.parametrize("storage,name", [(StoragePlugin.SQLITE3, "sqlite3"),
                                          (StoragePlugin.MCAP, "mcap")])
def test_rosbag2_is_read_in_both_storages(tmp_path, storage, name):
    demo = small_demo()
    d = write_small(tmp_path)
    (d / "pose.parquet").unlink()
    (d / "wrench.parquet").unlink()
    write_rosbag(d / "session_bag", demo.pose, demo.wrench, storage)
    assert detect_format(d) == f"rosbag2-{name}"
    assert cli(["validate", str(d)]) == 0
    vd = validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    # header stamps are integer nanoseconds
    np.testing.assert_allclose(vd.pose["t_s"], demo.pose["t_s"], atol=1e-6, rtol=0)
    np.testing.assert_allclose(vd.wrench["t_s"], demo.wrench["t_s"], atol=1e-6, rtol=0)
    np.testing.assert_array_equal(vd.pose[["x_m", "y_m", "z_m"]], demo.pose[["x_m", "y_m", "z_m"]])
    np.testing.assert_array_equal(vd.wrench[list(WRENCH_COLUMNS[1:])],
                                  demo.wrench[list(WRENCH_COLUMNS[1:])])
    # orientation survives ABC -> quaternion -> ABC as a rotation
    R_in = Rotation.from_euler("ZYX", demo.pose[["a_rad", "b_rad", "c_rad"]].to_numpy())
    R_out = Rotation.from_euler("ZYX", vd.pose[["a_rad", "b_rad", "c_rad"]].to_numpy())
    assert np.max((R_in.inv() * R_out).magnitude()) < 1e-9


def test_rosbag2_topic_names_come_from_setup(tmp_path):
    demo = small_demo()
    d = write_small(tmp_path)
    for f in ("pose.parquet", "wrench.parquet"):
        (d / f).unlink()
    write_rosbag(d / "bag", demo.pose, demo.wrench, StoragePlugin.MCAP,
                 pose_topic="/iiwa/handle_pose", wrench_topic="/jr3/wrench")
    _, problems = load_demo(d, TOPICS)
    assert {p.code for p in problems} == {"missing_topic"}
    assert any("/forceps/pose" in p.message for p in problems)
    edit_setup(d, topics={"pose": "/iiwa/handle_pose", "wrench": "/jr3/wrench"})
    vd = validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    assert len(vd.pose) == len(demo.pose)
    # the same topics can also come from the caller (the `topics` config group)
    edit_setup(d, topics=None)
    vd = validate_demo(d, CFG.validation, CFG.repair,
                       {"pose": "/iiwa/handle_pose", "wrench": "/jr3/wrench"})
    assert len(vd.wrench) == len(demo.wrench)


def test_setup_parse_reports_every_missing_key():
    setup, problems = parse_setup({"demo_id": "d", "jaw": "pig"}, "setup.yaml")
    assert setup is None
    missing = {p.column for p in problems if p.code == "setup_missing_key"}
    assert missing == {"tooth", "tooth_positions_m", "H_r2s", "rates_hz", "sensor_range"}


def test_a_demo_id_other_than_the_directory_is_the_same_problem_on_disk_and_in_memory(
        tmp_path):
    """A demonstration read from its files (``load_demo``) and the same files held in
    memory (``recording_from_memory``, the FCE's path) report a ``demo_id`` that is
    not the directory's name as one identical problem, and a matching one not at all."""
    import pyarrow.parquet as pq

    from toothpbd.data.recording import recording_from_memory

    d = write_small(tmp_path)
    moved = d.rename(tmp_path / "renamed_demo")

    def both(demo_dir: Path) -> tuple[list, list]:
        tables = {s: pq.read_table(demo_dir / f"{s}.parquet") for s in ("pose", "wrench")}
        _, disk = load_demo(demo_dir, TOPICS)
        _, memory = recording_from_memory(demo_dir, (demo_dir / "setup.yaml").read_text(),
                                          tables)
        return disk, memory

    disk, memory = both(moved)
    assert disk == memory
    (problem,) = [p for p in disk if p.column == "demo_id"]
    assert (problem.file, problem.code, problem.severity) == (
        str(moved / "setup.yaml"), "setup_invalid", "error")
    assert problem.message == (f"demo_id {d.name!r} differs from the directory name "
                               "'renamed_demo'")
    edit_setup(moved, demo_id="renamed_demo")
    assert both(moved) == ([], [])


def test_setup_keeps_unknown_keys(tmp_path):
    d = write_small(tmp_path)
    edit_setup(d, operator="dentist A", notes="left mandible")
    vd = validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    assert vd.setup.extra == {"operator": "dentist A", "notes": "left mandible"}
    assert vd.setup.to_dict()["operator"] == "dentist A"


def _bag_demo(tmp_path, storage):
    """The small demonstration recorded as a rosbag2 in ``storage`` instead of Parquet."""
    demo = small_demo()
    d = write_small(tmp_path)
    for f in ("pose.parquet", "wrench.parquet"):
        (d / f).unlink()
    write_rosbag(d / "bag", demo.pose, demo.wrench, storage)
    return demo, d


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_a_bag_whose_metadata_is_not_utf8_is_unreadable_not_a_traceback(tmp_path, capsys,
                                                                          storage):
    _, d = _bag_demo(tmp_path, storage)
    meta = d / "bag" / "metadata.yaml"
    meta.write_bytes(b"\xff\xfe" + meta.read_bytes()[2:])
    _, problems = load_demo(d, TOPICS)
    assert [p.code for p in problems] == ["unreadable"]
    assert problems[0].file.endswith("bag/metadata.yaml")
    assert cli(["validate", str(d)]) == 1
    assert cli(["info", str(d)]) == 0
    assert "[unreadable]" in capsys.readouterr().out


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_a_bag_without_its_metadata_is_named_as_such(tmp_path, storage):
    """A recorder stopped before it wrote metadata.yaml leaves the storage file alone:
    the demonstration has no recording, and the message says what the file is."""
    _, d = _bag_demo(tmp_path, storage)
    (d / "bag" / "metadata.yaml").unlink()
    for f in (d / "bag").iterdir():
        f.rename(d / f.name)
    (d / "bag").rmdir()
    _, problems = load_demo(d, TOPICS)
    by_code = {p.code: p for p in problems}
    assert sorted(by_code) == ["missing_file", "unread_file"], problems
    for p in problems:
        assert "without the bag's metadata.yaml" in p.message
        assert "ros2 bag reindex" in p.message


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_a_bag_directory_without_its_metadata_is_named_as_such(tmp_path, storage):
    """The same in the bag's own directory inside the demonstration: the directory is
    named as a bag without its metadata.yaml, with the storage file it holds."""
    _, d = _bag_demo(tmp_path, storage)
    (d / "bag" / "metadata.yaml").unlink()
    [storage_file] = [f.name for f in (d / "bag").iterdir()]
    _, problems = load_demo(d, TOPICS)
    by_code = {p.code: p for p in problems}
    assert sorted(by_code) == ["missing_file", "unread_directory"], problems
    assert by_code["unread_directory"].file == str(d / "bag")
    assert storage_file in by_code["unread_directory"].message
    assert "bag/" in by_code["missing_file"].message
    for p in problems:
        assert "directory of rosbag2 storage files without the bag's metadata.yaml" in p.message
        assert "ros2 bag reindex" in p.message
    # beside Parquet files, it is a second format, which reindexing would not mend
    demo = write_small(tmp_path / "pq")
    shutil.copytree(d / "bag", demo / "bag")
    _, problems = load_demo(demo, TOPICS)
    [p] = [p for p in problems if p.file == str(demo / "bag")]
    assert "read as parquet (one format per demonstration)" in p.message
    assert "reindex" not in p.message


def test_a_second_format_or_bag_in_a_demonstration_is_named_as_such(tmp_path):
    demo, d = _bag_demo(tmp_path, StoragePlugin.SQLITE3)
    write_rosbag(d / "bag_retry", demo.pose, demo.wrench, StoragePlugin.MCAP)
    _, problems = load_demo(d, TOPICS)
    assert [(Path(p.file).name, p.code) for p in problems] == [
        ("bag_retry", "unread_directory")], problems
    assert "another rosbag2 directory" in problems[0].message
    assert "bag/ is the one read" in problems[0].message
    # Parquet files beside the bag: the demonstration is read as Parquet, the bag is not
    pq_demo = write_small(tmp_path / "pq")
    for f in ("pose.parquet", "wrench.parquet"):
        (d / f).write_bytes((pq_demo / f).read_bytes())
    _, problems = load_demo(d, TOPICS)
    assert sorted(Path(p.file).name for p in problems) == ["bag", "bag_retry"], problems
    assert all("read as parquet (one format per demonstration)" in p.message
               for p in problems), problems


def test_files_beside_a_bag_are_listed_and_the_bag_itself_is_read(tmp_path):
    demo = small_demo()
    d = write_small(tmp_path)
    for f in ("pose.parquet", "wrench.parquet"):
        (d / f).unlink()
    write_rosbag(d / "bag", demo.pose, demo.wrench, StoragePlugin.SQLITE3)
    # inside the bag, what its metadata.yaml does not list is not read either
    (d / "bag" / "notes.txt").write_text("not part of the bag")
    (d / "bag" / "old_run.mcap").write_bytes(b"an earlier bag's storage")
    (d / "old_bag").mkdir()
    (d / "pose.csv.bak").write_text("t_s\n")
    vd = validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    assert len(vd.pose) == len(demo.pose)                              # the bag is read
    unread = sorted((str(Path(p.file).relative_to(d)), p.code, p.severity)
                    for p in vd.warnings)
    assert unread == [("bag/notes.txt", "unread_file", "warning"),
                      ("bag/old_run.mcap", "unread_file", "warning"),
                      ("old_bag", "unread_directory", "warning"),
                      ("pose.csv.bak", "unread_file", "warning")]
    [p] = [p for p in vd.warnings if p.file.endswith("old_run.mcap")]
    assert "not one of the files its metadata.yaml lists" in p.message


def test_an_impossible_date_in_setup_is_a_typed_error_for_every_command(tmp_path, capsys):
    d = write_small(tmp_path / "ds")
    with open(d / "setup.yaml", "a") as fh:
        fh.write("recorded: 2016-13-45\n")
    assert cli(["validate", str(d)]) == 1
    assert "cannot parse YAML" in capsys.readouterr().out
    assert cli(["info", "--json", str(d)]) == 0
    assert '"valid": false' in capsys.readouterr().out


@pytest.mark.parametrize("extra, line, first", [
    ("jaw: plastic\n", "jaw", None),                    # a second jaw: after the first one
    ("notes: {operator: a, operator: b}\n", "operator", "notes"),
])
def test_a_key_given_twice_in_setup_is_an_error_naming_it_and_both_lines(tmp_path, capsys,
                                                                        extra, line, first):
    d = write_small(tmp_path / "ds")
    text = (d / "setup.yaml").read_text()
    (d / "setup.yaml").write_text(text + extra)
    _, problems = load_demo(d, TOPICS)
    assert [p.code for p in problems] == ["unreadable"]
    lines = text.splitlines()
    n = len(lines) + 1
    # the second occurrence is the line appended; the first the setup's own line
    also = (next(i for i, t in enumerate(lines, 1) if t.startswith(f"{line}:"))
            if first is None else n)
    assert f"(line {n})" in problems[0].message
    assert f"duplicate key '{line}' (also on line {also})" in problems[0].message
    assert cli(["validate", str(d)]) == 1
    assert "duplicate key" in capsys.readouterr().out


def test_a_merge_key_may_be_overridden_in_setup(tmp_path):
    d = write_small(tmp_path / "ds")
    with open(d / "setup.yaml", "a") as fh:
        fh.write("base: &b {operator: a, room: 2}\nnotes:\n  <<: *b\n  operator: b\n")
    setup, problems = load_demo(d, TOPICS)
    assert problems == [] and setup.setup.extra["notes"] == {"operator": "b", "room": 2}


def test_a_corrupt_truth_sidecar_is_a_typed_error_naming_the_file(tmp_path):
    from toothpbd.data.recording import load_truths
    from toothpbd.errors import DatasetError

    write_small(tmp_path)
    (tmp_path / "truth").mkdir(exist_ok=True)
    (tmp_path / "truth" / "demo_00.json").write_bytes(b'{"demonstrator": \xff}')
    with pytest.raises(DatasetError, match=r"demo_00\.json"):
        load_truths(tmp_path)


def test_a_truth_sidecar_of_no_demonstration_is_listed_and_not_read(tmp_path):
    """``truth/demo_07.json`` left behind when demo_07/ was removed: a warning naming it,
    and neither transform's nor learn's truths take it (it would score nothing)."""
    from toothpbd.data.recording import load_truths, survey_dataset

    d = write_small(tmp_path / "ds")
    (d.parent / "truth").mkdir(exist_ok=True)
    (d.parent / "truth" / f"{d.name}.json").write_text('{"loose": true}\n')
    orphan = d.parent / "truth" / "demo_07.json"
    orphan.write_text("not even JSON")
    (p,) = survey_dataset(d.parent)
    assert (p.file, p.code, p.severity) == (str(orphan), "unread_file", "warning")
    assert "no demonstration demo_07/" in p.message
    assert list(load_truths(d.parent)) == [d.name]



@pytest.mark.parametrize("content", [b'{"demonstrator": \xff}', b'{"loose": tru', b""])
def test_validate_names_a_truth_sidecar_that_is_not_json(tmp_path, content, capsys):
    """``toothpbd validate`` on the dataset: the sidecar transform would fail on is an
    error of the dataset's listing, named, where it was not looked at."""
    from toothpbd.cli import EXIT_INVALID, EXIT_OK
    from toothpbd.cli import main as cli
    from toothpbd.data.recording import survey_dataset

    write_small(tmp_path / "ds")
    (tmp_path / "ds" / "truth").mkdir(exist_ok=True)
    good = tmp_path / "ds" / "truth" / "demo_00.json"
    good.write_text('{"loose": true}\n')
    assert survey_dataset(tmp_path / "ds") == []
    assert cli(["validate", str(tmp_path / "ds")]) == EXIT_OK
    good.write_bytes(content)
    problems = survey_dataset(tmp_path / "ds")
    assert [(p.file, p.code, p.severity) for p in problems] == [(str(good), "unreadable",
                                                                 "error")]
    capsys.readouterr()
    assert cli(["validate", str(tmp_path / "ds")]) == EXIT_INVALID
    out = capsys.readouterr().out
    assert f"{good}: truth sidecar is not valid JSON" in out and "[unreadable]" in out

    # a hidden file is neither surveyed nor read as a sidecar (macOS's ._demo_00.json)
    from toothpbd.data.recording import load_truths

    good.write_text('{"loose": true}\n')
    (good.parent / "._demo_00.json").write_bytes(b"\x00\x05\x16\x07")
    assert survey_dataset(tmp_path / "ds") == []
    assert load_truths(tmp_path / "ds") == {"demo_00": {"loose": True}}


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_a_bag_holding_fewer_messages_than_its_metadata_counts_is_unreadable(tmp_path, storage):
    # a storage file corrupted mid-way can end rosbags' messages early without an exception:
    # the messages read are held against metadata.yaml's count of the topic
    demo, d = _bag_demo(tmp_path, storage)
    meta = d / "bag" / "metadata.yaml"
    n = len(demo.wrench)
    text = meta.read_text()
    assert f"message_count: {n}\n" in text
    meta.write_text(text.replace(f"message_count: {n}\n", f"message_count: {n + 7}\n", 1))
    _, problems = load_demo(d, TOPICS)
    [p] = problems
    assert p.code == "unreadable" and p.column == "/ft_sensor/wrench"
    assert f"{n} messages read" in p.message and f"counts {n + 7}" in p.message


def test_a_parquet_column_given_twice_is_a_typed_error_not_a_traceback(tmp_path, capsys):
    import pyarrow.parquet as pq

    d = write_small(tmp_path)
    table = pq.read_table(d / "pose.parquet")
    pq.write_table(table.append_column("x_m", table.column("x_m")), d / "pose.parquet")
    _, problems = load_demo(d, TOPICS)
    [p] = [p for p in problems if p.column == "x_m"]
    assert p.code == "extra_column" and "given 2 times" in p.message
    assert p.file.endswith("pose.parquet")
    assert cli(["validate", str(d)]) == 1
    assert cli(["info", str(d)]) == 0          # info summarises: the demonstration is invalid
    assert "no (1)" in capsys.readouterr().out


def test_yaml_1_2_floats_in_setup_are_numbers_and_strings_like_them_stay_strings(tmp_path):
    # `6.6e2` and `1e-3` are floats in YAML 1.2 (PyYAML, YAML 1.1, reads them as strings)
    from toothpbd.data.recording import read_setup
    from toothpbd.io import yaml_text

    d = write_small(tmp_path)
    text = (d / "setup.yaml").read_text()
    setup, problems = read_setup(d / "setup.yaml")
    assert not problems
    force = setup.sensor_range["force_N"]
    edited = text.replace(f"force_N: {yaml_text(force).strip()}", "force_N: 6.6e2")
    assert edited != text
    (d / "setup.yaml").write_text(edited)
    setup, problems = read_setup(d / "setup.yaml")
    assert not problems and setup.sensor_range["force_N"] == 660.0
    # the writers quote a string that would read as such a float
    assert yaml_text({"operator": "1e5"}).strip() == "{operator: '1e5'}"


def test_semicolons_with_decimal_commas_are_named_as_such(tmp_path):
    """A European spreadsheet's CSV (';' between fields, ',' in the numbers): the rows
    then hold more cells than the one-field header, and the problem says why."""
    d = write_small(tmp_path, fmt="csv")
    pose = d / "pose.csv"
    header, body = pose.read_text().split("\n", 1)
    pose.write_text(header.replace(",", ";") + "\n"
                    + body.replace(",", ";").replace(".", ","))
    _, problems = load_demo(d, TOPICS)
    (p,) = [p for p in problems if p.file.endswith("pose.csv")]
    assert p.code == "unreadable" and p.row == 0
    assert "the header names 1 column(s)" in p.message
    assert "separated by ';', with ',' for the decimal point" in p.message


@pytest.mark.parametrize(("case", "hint"), [
    ("semicolons", "the fields look separated by ';'"),
    ("tabs", "the fields look separated by '\\t'"),
    ("no header", "the file has no header row"),
    ("swapped", "are pose and wrench swapped?"),
])
def test_a_header_naming_none_of_the_columns_says_what_it_looks_like(tmp_path, case, hint):
    """One hint, on the first missing column, besides the problem of every column."""
    d = write_small(tmp_path, fmt="csv")
    pose = d / "pose.csv"
    text = pose.read_text()
    if case == "semicolons":
        pose.write_text(text.replace(",", ";"))
    elif case == "tabs":
        pose.write_text(text.replace(",", "\t"))
    elif case == "no header":
        pose.write_text(text.split("\n", 1)[1])
    else:
        wrench = d / "wrench.csv"
        w = wrench.read_text()
        wrench.write_text(text)
        pose.write_text(w)
    _, problems = load_demo(d, TOPICS)
    hinted = [p for p in problems if hint in p.message]
    assert len(hinted) == 1 and hinted[0].code == "missing_column", problems
    assert hinted[0].file.endswith("pose.csv")
    assert {"missing_column", "extra_column"} <= {p.code for p in problems}


def test_a_csv_row_of_fewer_cells_is_unreadable_and_an_empty_cell_a_null(tmp_path):
    """A row that lost a cell (6 of 7) would be read with its later values under the
    wrong columns and the last one empty: it is unreadable, naming its row and line.
    A cell left empty (``1.0,,2.0``: 7 cells) is a null, as documented."""
    d = write_small(tmp_path, fmt="csv")
    pose = d / "pose.csv"
    lines = pose.read_text().split("\n")
    cells = lines[11].split(",")                 # data row 10, on line 12 of the file
    lines[11] = ",".join(cells[:2] + cells[3:])
    pose.write_text("\n".join(lines))
    _, problems = load_demo(d, TOPICS)
    (p,) = [p for p in problems if p.file.endswith("pose.csv")]
    assert p.code == "unreadable" and p.row == 10
    assert f"row 10 (line 12 of the file) has {len(cells) - 1} cells, the header names " \
           f"{len(cells)} column(s)" in p.message
    lines[11] = ",".join([*cells[:2], "", *cells[3:]])
    pose.write_text("\n".join(lines))
    rec, problems = load_demo(d, TOPICS)
    assert not [p for p in problems if p.file.endswith("pose.csv")]
    column = rec.pose.data.columns[2]
    assert np.flatnonzero(rec.pose.null[column]).tolist() == [10]   # validation's null
    assert rec.pose.data[rec.pose.data.columns[3]].iloc[10] == float(cells[3])


@pytest.mark.parametrize("content,says", [
    ("[1, 2]", "must be a JSON object, got list"),
    ('{"generator": "rig"}', "key primitives: must be a list, got NoneType"),
    ('{"generator": "rig", "primitives": [{"t_start_s": "1"}], "events": {}}',
     "key primitives[0].t_start_s: must be a number, got '1'"),
    ('{"generator": "rig", "primitives": [], "events": {"crack": [{"t": 1}]}}',
     "key events.crack[0]: must be an object with a number t_s"),
])
def test_a_truth_sidecar_of_another_shape_is_named_by_validate_and_by_its_reader(
        tmp_path, content, says):
    """Valid JSON, but not what transform's and learn's scoring read: validate lists it,
    and reading it is a typed error naming the file and the key, not a traceback."""
    from toothpbd.data.recording import load_truths, survey_dataset
    from toothpbd.errors import DatasetError

    write_small(tmp_path / "ds")
    (tmp_path / "ds" / "truth").mkdir(exist_ok=True)
    sidecar = tmp_path / "ds" / "truth" / "demo_00.json"
    sidecar.write_text(content)
    (p,) = survey_dataset(tmp_path / "ds")
    assert (p.file, p.code) == (str(sidecar), "unreadable") and says in p.message
    with pytest.raises(DatasetError, match=r"demo_00\.json") as info:
        load_truths(tmp_path / "ds")
    assert says in str(info.value)


@pytest.mark.parametrize("how", ["twice", "trailing comma"])
def test_a_csv_header_is_named_as_the_file_writes_it(tmp_path, how):
    """A name given twice, or a ',' at the end of every line: the problems name the
    file's own column names, not pandas' renamings (x_m.1, Unnamed: 7)."""
    d = write_small(tmp_path, fmt="csv")
    pose = d / "pose.csv"
    lines = pose.read_text().splitlines()
    if how == "twice":
        header = lines[0].split(",")
        lines[0] = ",".join([*header[:-1], "x_m"])
    else:
        lines = [ln + "," for ln in lines]
    pose.write_text("\n".join(lines) + "\n")
    _, problems = load_demo(d, TOPICS)
    mine = [p for p in problems if p.file.endswith("pose.csv")]
    assert not any(".1" in (p.column or "") or "Unnamed" in p.message + (p.column or "")
                   for p in mine), mine
    if how == "twice":
        assert [(p.code, p.column) for p in mine if "given 2 times" in p.message] == [
            ("extra_column", "x_m")]
    else:
        (p,) = mine
        assert p.code == "extra_column" and "1 column(s) without a name" in p.message
        assert "a ',' at the end of each line?" in p.message


def test_the_empty_cell_scan_is_the_whole_tables_comparison(tmp_path):
    """``has_empty_cell`` (column by column) against comparing the object array of the
    whole text table with "", on CSVs read as the reader reads them: no empty cell, one
    in the first or last row or column, a row with fewer cells, an all-empty column."""
    rng = np.random.default_rng(3)
    body = [[f"{v:.6f}" for v in row] for row in rng.normal(size=(50, 4))]
    cases = {"none": body}
    for name, (r, c) in {"first": (0, 0), "last": (49, 3), "middle": (17, 2)}.items():
        cases[name] = [list(row) for row in body]
        cases[name][r][c] = ""
    cases["short row"] = [list(row) for row in body]
    cases["short row"][20] = cases["short row"][20][:2]
    cases["empty column"] = [[*row[:3], ""] for row in body]
    for name, rows in cases.items():
        path = tmp_path / f"{name}.csv"
        path.write_text("a,b,c,d\n" + "".join(",".join(row) + "\n" for row in rows))
        raw = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
        assert has_empty_cell(raw) == bool((raw.to_numpy() == "").any()) == (name != "none"), \
            name
