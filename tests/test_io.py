"""Atomic writes leave nothing behind on failure; Parquet output is deterministic."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from toothpbd.io import atomic_directory, atomic_path, float_frame, write_json, write_parquet


def test_failed_write_leaves_target_and_directory_untouched(tmp_path):
    target = tmp_path / "out.parquet"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("stage failed")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.parquet"]


def test_failed_directory_write_keeps_the_old_directory(tmp_path):
    target = tmp_path / "dataset"
    target.mkdir()
    (target / "a.txt").write_text("old")
    with pytest.raises(RuntimeError), atomic_directory(target) as tmp:
        (tmp / "b.txt").write_text("new")
        raise RuntimeError("generator failed")
    assert sorted(p.name for p in target.iterdir()) == ["a.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dataset"]
    with atomic_directory(target) as tmp:
        (tmp / "b.txt").write_text("new")
    assert sorted(p.name for p in target.iterdir()) == ["b.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dataset"]


def test_parquet_bytes_depend_only_on_the_data(tmp_path):
    rng = np.random.default_rng(0)
    df = pd.DataFrame({"demo_id": ["a"] * 50 + ["b"] * 50, "t_s": np.arange(100.0),
                       "fz_N": rng.normal(size=100)})
    write_parquet(df, tmp_path / "1.parquet")
    write_parquet(df.copy(), tmp_path / "2.parquet")
    assert (tmp_path / "1.parquet").read_bytes() == (tmp_path / "2.parquet").read_bytes()
    back = pd.read_parquet(tmp_path / "1.parquet")
    pd.testing.assert_frame_equal(back, df, check_dtype=False)
    assert list(back.columns) == ["demo_id", "t_s", "fz_N"]


def test_nan_is_kept_as_nan_not_null(tmp_path):
    import pyarrow.parquet as pq

    write_parquet(pd.DataFrame({"x": [1.0, np.nan, 3.0]}), tmp_path / "n.parquet")
    col = pq.read_table(tmp_path / "n.parquet").column("x")
    assert col.null_count == 0
    assert np.isnan(col.to_numpy()[1])


def test_json_writes_non_finite_as_null(tmp_path):
    write_json({"a": np.float64(np.nan), "b": np.int64(3), "c": np.arange(2)}, tmp_path / "m.json")
    assert json.loads((tmp_path / "m.json").read_text()) == {"a": None, "b": 3, "c": [0, 1]}


# ----------------------------------------------------------------- output sets

KILLER = r'''
import os, signal, sys
from pathlib import Path
from toothpbd import io

root, kill_at, version = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
files = [root / "a.parquet", root / "sub" / "b.json", root / "c.txt"]
dirs = [root / "figures"]
real_replace = os.replace
count = [0]


def replace(src, dst):
    # the commit's moves onto the targets, and the journal's, are counted
    name = Path(dst).name
    if name.endswith(".set.json") or not name.startswith("."):
        count[0] += 1
        if count[0] == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
    return real_replace(src, dst)


os.replace = replace
with io.output_set(files, dirs) as tmp:
    for i, f in enumerate(files):
        tmp[f].write_text(f"{version} {i}")
        if kill_at == 0 and i == 1:        # killed while writing the set
            os.kill(os.getpid(), signal.SIGKILL)
    (tmp[dirs[0]] / "fig.png").write_text(f"{version} fig")
'''


def _set_state(root):
    """``old``, ``new`` or a description of the mix, from the content of the set."""
    texts = [(root / "a.parquet").read_text(), (root / "sub" / "b.json").read_text(),
             (root / "c.txt").read_text(), (root / "figures" / "fig.png").read_text()]
    versions = {t.split()[0] for t in texts}
    return versions.pop() if len(versions) == 1 else f"mixed {texts}"


def _git_untracked(root, gitignore):
    import subprocess

    subprocess.run(["git", "init", "-q", str(root)], check=True)
    (root / ".gitignore").write_text(gitignore)
    out = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=root,
                         capture_output=True, text=True, check=True).stdout
    return sorted(line[3:] for line in out.splitlines() if line.startswith("??"))


@pytest.mark.parametrize("kill_at", [0, 1, 2, 3, 4, 5, 6])
def test_a_killed_output_set_is_the_old_or_the_new_set(tmp_path, kill_at):
    """SIGKILL while writing (0), at the journal's move (1) and before each of the four
    moves onto the targets (2-5), and after all (6 = no kill): before the journal is in
    place the old set stays; after it, the next run rolls the new set forward. What a
    killed run leaves is ignored by git, and removed by the next run."""
    import subprocess
    import sys

    from conftest import REPO
    from toothpbd.io import output_set, recover_output_set

    root = tmp_path / "repo"
    files = [root / "a.parquet", root / "sub" / "b.json", root / "c.txt"]
    with output_set(files, [root / "figures"]) as tmp:
        for i, f in enumerate(files):
            tmp[f].write_text(f"old {i}")
        (tmp[root / "figures"] / "fig.png").write_text("old fig")
    r = subprocess.run([sys.executable, "-c", KILLER, str(root), str(kill_at), "new"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == (0 if kill_at == 6 else -9), r.stderr
    outputs = ["a.parquet", "c.txt", "figures/fig.png", "sub/b.json"]
    rule = (REPO / ".gitignore").read_text()
    # nothing but outputs is visible (a directory target is absent for the instant
    # between its two moves, kill_at=5; the journal brings it back)
    visible = _git_untracked(root, rule)
    assert set(visible) <= {".gitignore", *outputs}
    assert len(visible) == 1 + len(outputs) - (kill_at == 5)
    state = recover_output_set([*files, root / "figures"])   # what the next run does first
    assert _set_state(root) == ("old" if kill_at <= 1 else "new")
    assert state == {0: "cleaned", 1: "cleaned", 6: "clean"}.get(kill_at, "rolled_forward")
    leftovers = sorted(str(p.relative_to(root)) for p in root.rglob("*")
                       if p.is_file() and ".git" not in p.parts)
    assert leftovers == sorted([".gitignore", *outputs])


def test_a_failing_output_set_leaves_the_old_set_and_no_temporaries(tmp_path):
    from toothpbd.io import output_set

    files = [tmp_path / "a.txt", tmp_path / "b.txt"]
    for f in files:
        f.write_text("old")
    with pytest.raises(RuntimeError), output_set(files, [tmp_path / "d"]) as tmp:
        tmp[files[0]].write_text("new")
        raise RuntimeError("stage failed")
    assert [f.read_text() for f in files] == ["old", "old"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]
    with pytest.raises(RuntimeError), output_set([tmp_path / "new" / "m" / "x.json"]):
        raise RuntimeError("stage failed")
    assert not (tmp_path / "new").exists()   # no directory made for nothing


def test_stale_temporaries_are_removed_by_the_next_write(tmp_path):
    stale = [tmp_path / ".out.parquet.k1ll3d.tmp", tmp_path / ".out.parquet.old"]
    stale[0].write_bytes(b"half")
    stale[1].mkdir()
    other = tmp_path / ".other.parquet.abc.tmp"
    other.write_bytes(b"not ours")
    write_parquet(pd.DataFrame({"x": [1.0]}), tmp_path / "out.parquet")
    assert not any(p.exists() for p in stale)
    assert other.exists()


def test_files_are_flushed_to_disk_before_they_are_moved_into_place(tmp_path, monkeypatch):
    import os

    from toothpbd import io

    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        return real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", str(src)))
        return real_replace(src, dst)

    monkeypatch.setattr(io.os, "fsync", fsync)
    monkeypatch.setattr(io.os, "replace", replace)
    write_json({"a": 1}, tmp_path / "m.json")
    moved = [e[1] for e in events if e[0] == "replace"]
    assert len(moved) == 1
    synced = [i for i, e in enumerate(events) if e == ("fsync", moved[0])]
    assert synced and synced[0] < events.index(("replace", moved[0]))
    assert ("fsync", str(tmp_path)) in events[events.index(("replace", moved[0])):]


STAGE_KILLER = r'''
import os, runpy, signal, sys
from pathlib import Path

stage, kill_at = sys.argv[1], int(sys.argv[2])
real_replace = os.replace
count = [0]


def replace(src, dst):
    # moves of the commit: the journal's and those onto the stage's targets
    dst = Path(dst)
    if not any(part.endswith(".tmp") for part in dst.parts) and (
            dst.name.endswith(".set.json") or not dst.name.startswith(".")):
        count[0] += 1
        if count[0] == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
    return real_replace(src, dst)


os.replace = replace
sys.argv = [stage, *sys.argv[3:]]
runpy.run_path(stage, run_name="__main__")
'''


def test_recordings_are_written_whole_and_flushed_only_with_their_output_set(tmp_path,
                                                                             monkeypatch):
    """write_recordings moves each file into place whole (a temporary, then a rename) and
    does not fsync it; the output set that holds them fsyncs every one of them before
    it publishes the directory."""
    import os
    from types import SimpleNamespace

    from toothpbd import io
    from toothpbd.experiments.trials import write_recordings

    synced, moved = [], []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(io.os, "fsync", lambda fd: (synced.append(
        os.readlink(f"/proc/self/fd/{fd}")), real_fsync(fd))[1])
    monkeypatch.setattr(io.os, "replace", lambda a, b: (moved.append(str(b)),
                                                         real_replace(a, b))[1])
    frame = pd.DataFrame({"t_s": [0.0, 0.01], "x_m": [0.0, 1.0]})
    trial = {"trial_id": "a_00", "pose": frame, "wrench": frame,
             "setup": SimpleNamespace(to_dict=lambda: {"demo_id": "a_00"}),
             "truth": {"outcome": {"extracted": True}}}
    raw = tmp_path / "raw"
    with io.output_set([], [raw]) as tmp:
        write_recordings([trial], tmp[raw])
        written = sorted(str(p.relative_to(tmp[raw])) for p in tmp[raw].rglob("*")
                         if p.is_file())
        assert written == ["a_00/pose.parquet", "a_00/setup.yaml", "a_00/wrench.parquet",
                           "truth/a_00.json"]
        assert len(moved) == 4 and synced == []
    assert sorted(str(p.relative_to(raw)) for p in raw.rglob("*") if p.is_file()) == written
    for name in written:      # flushed when the set was published, under its temporary name
        assert any(s.endswith(name) for s in synced), name


def test_a_killed_transform_stage_leaves_the_old_or_the_new_outputs(tmp_path):
    """The transform stage killed with SIGKILL after its first output moved into place
    (samples new, the rest old) is rolled forward to the new set by the next run's first
    step; killed before its commit, it leaves the old set and only git-ignored
    temporaries, which the next run removes."""
    import json
    import subprocess
    import sys
    from dataclasses import replace

    from conftest import REPO, default_config
    from toothpbd.io import recover_output_set
    from toothpbd.pipeline import paths
    from toothpbd.world.kinematic import generate_dataset

    cfg = default_config("dataset=kinematic")
    generate_dataset(tmp_path / "data/raw/kinematic", replace(cfg.dataset.kinematic, n_demos=2),
                     cfg.seed)
    stage = str(REPO / "stages" / "transform.py")
    p = cfg.paths
    files = [tmp_path / f for f in (paths.samples(p), paths.primitives(p),
                                   paths.changepoints(p), paths.metrics(p, "transform"))]
    extra = [tmp_path / f for f in (paths.provenance(p.processed_dir, p),
                                    paths.summary(p, "transform"),
                                    paths.series(p, "transform_slope"))]
    targets = [*files[:3], extra[0], files[3], *extra[1:], tmp_path / paths.plots(p, "transform")]

    def run(kill_at, *overrides):
        return subprocess.run([sys.executable, "-c", STAGE_KILLER, stage, str(kill_at),
                               "dataset=kinematic", *overrides], cwd=tmp_path,
                              capture_output=True, text=True, check=False)

    r = run(0)
    assert r.returncode == 0, r.stderr
    old = [f.read_bytes() for f in files]

    def tau():
        return json.loads(files[3].read_text())["filter"]["tau_s"]

    r = run(3, "transform.filter_tau_s=0.25")   # 1: journal, 2: samples, killed before 3
    assert r.returncode == -9, r.stderr
    now = [f.read_bytes() for f in files]
    assert now[0] != old[0] and now[1:] == old[1:]    # on disk: a mix, and its journal
    assert recover_output_set(targets) == "rolled_forward"
    assert all(f.read_bytes() != o for f, o in zip(files, old, strict=True))
    assert tau() == 0.25
    old = [f.read_bytes() for f in files]

    r = run(1, "transform.filter_tau_s=0.3")    # killed at the journal's move
    assert r.returncode == -9, r.stderr
    assert [f.read_bytes() for f in files] == old
    left = [q for q in tmp_path.rglob(".*") if q.name.endswith((".tmp", ".set.json"))]
    assert left
    assert recover_output_set(targets) == "cleaned"
    assert [f.read_bytes() for f in files] == old and tau() == 0.25
    assert not [q for q in tmp_path.rglob("*") if ".tmp" in q.name or ".set.json" in q.name]


YAML_CASES = [
    {"floats": [0.0, -0.0, 1e-300, 1.5e300, float("nan"), float("inf"), -float("inf"),
                0.1 + 0.2, 123456789.123456789], "ints": [0, -1, 2**62]},
    {"strings": ["yes", "no", "1.0", "~", "null", ": x", "- a", "#c", "a: b", "é ü 漢",
                 "line one\nline two", "   padded ", "", "'quoted'", '"dq"', "x" * 200]},
    {"nested": {"empty_list": [], "empty_map": {}, "rows": [[1, 2.5, "a"], [3, 4.5, "b"]],
                "maps": [{"k": 1}, {"k": [1, 2]}]}, "long": list(np.linspace(0, 1, 60))},
    {"bools": [True, False, None], "order": {"z": 1, "a": 2, "m": 3}},
]


@pytest.mark.parametrize("obj", YAML_CASES)
def test_yaml_text_is_pyyamls_safe_dump(obj):
    import yaml

    from toothpbd.io import _jsonable, yaml_text

    plain = _jsonable(obj)
    assert yaml_text(obj) == yaml.safe_dump(plain, sort_keys=False, default_flow_style=None)


def test_yaml_text_of_every_recorded_setup_is_pyyamls_safe_dump(default_dataset):
    """The setups the rig records (and the FCE writes) are dumped as PyYAML's pure-Python
    emitter dumps them, so that the files do not depend on libyaml being installed."""
    import yaml

    from toothpbd.io import yaml_text

    setups = sorted(default_dataset.glob("*/setup.yaml"))
    assert setups
    for path in setups:
        obj = yaml.safe_load(path.read_text())
        assert yaml_text(obj) == yaml.safe_dump(obj, sort_keys=False, default_flow_style=None)
        assert yaml_text(obj) == path.read_text()


def test_yaml_text_of_random_strings_is_pyyamls_safe_dump():
    """Strings of every kind (quotes, YAML indicators, escapes, non-ASCII, long ones that
    wrap), as values, keys and in nested flow lists: PyYAML's pure-Python emitter's text,
    with strings that YAML 1.2 reads as floats (``1e5``) quoted, and read back by the
    setup reader as the same strings."""
    import yaml

    from toothpbd.data.recording import load_yaml_text
    from toothpbd.io import YAML12_FLOAT, YAML12_FLOAT_FIRST, yaml_text

    class Reference(yaml.SafeDumper):
        pass

    Reference.add_implicit_resolver("tag:yaml.org,2002:float", YAML12_FLOAT,
                                    YAML12_FLOAT_FIRST)

    rng = np.random.default_rng(7)
    alphabets = [[chr(c) for c in range(32, 127)], list(" :#-'\"ab\t\n"), list("ab é漢\x85"),
                 list("a:-{}[],&*!|>'\"%@` "), list("0123456789.e-+ ")]
    for _ in range(400):
        chars = alphabets[rng.integers(len(alphabets))]
        c = "".join(rng.choice(chars, size=int(rng.choice([1, 5, 20, 60, 100, 300]))))
        for obj in ({"s": c}, {"k": [c, 1.0, c]}, {c[:10] or "x": {"n": c, "l": [[c]]}}):
            text = yaml_text(obj)
            assert text == yaml.dump(obj, Dumper=Reference, sort_keys=False,
                                     default_flow_style=None), repr(c)
            assert load_yaml_text(text, "x") == (obj, None), repr(c)
    assert yaml_text({"s": "94889e8036"}) == "{s: '94889e8036'}\n"
    # YAML 1.2's floats with a leading dot, read as numbers and so written quoted as text
    assert yaml_text({"s": ".5e3"}) == "{s: '.5e3'}\n"
    assert load_yaml_text("a: .5e3\nb: -.5E-3\nc: .inf\nd: .5e\n", "x") == (
        {"a": 500.0, "b": -0.0005, "c": float("inf"), "d": ".5e"}, None)


def test_nullable_yes_no_and_counts_are_written_with_parquet_nulls(tmp_path):
    # the FCE's trial table: `met` is missing (pd.NA) for a trial whose recording the
    # analysis could not use
    df = pd.DataFrame({"met": pd.array([True, None, False], dtype="boolean"),
                       "k": pd.array([3, None, 1], dtype="Int64"),
                       "all": pd.array([True, False, True], dtype="boolean")})
    write_parquet(df, tmp_path / "t.parquet")
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "t.parquet")
    assert [str(f.type) for f in table.schema] == ["bool", "int64", "bool"]
    assert table.column("met").to_pylist() == [True, None, False]
    assert table.column("k").to_pylist() == [3, None, 1]
    assert table.column("all").null_count == 0



@pytest.mark.parametrize("n", [0, 1, 20_000])
def test_a_float_frame_is_the_frame_pandas_builds_from_the_columns(n):
    rng = np.random.default_rng(0)
    names = ["t_s", "x_m", "y_m"]
    columns = [rng.normal(size=n), np.full(n, np.nan), rng.normal(size=n) * 1e-310]
    got = float_frame(columns, names)
    expected = pd.DataFrame(dict(zip(names, columns, strict=True)), columns=names)
    pd.testing.assert_frame_equal(got, expected, check_exact=True)
    assert list(got.dtypes) == [np.float64] * 3 and isinstance(got.index, pd.RangeIndex)
    for name, column in zip(names, columns, strict=True):
        assert got[name].to_numpy().tobytes() == column.tobytes()
        assert got[name].to_numpy().flags["C_CONTIGUOUS"]   # one column, one stretch
    columns[0][:] = 1.0    # the frame holds its own copy
    assert n == 0 or not (got["t_s"] == 1.0).all()
    pd.testing.assert_frame_equal(float_frame([], []), pd.DataFrame({}, columns=[]))
