"""Atomic writes leave nothing behind on failure; Parquet output is deterministic."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from toothpbd.io import atomic_directory, atomic_path, write_json, write_parquet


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
