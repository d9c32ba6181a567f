"""Property tests: any NaN is rejected, shuffled time is rejected, valid data round-trips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import CFG, SMALL, TOPICS, write_small
from toothpbd.data.recording import POSE_COLUMNS, WRENCH_COLUMNS, read_parquet_stream
from toothpbd.data.validation import validate_demo
from toothpbd.errors import RecordingError
from toothpbd.io import write_parquet

SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


@SETTINGS
@given(stream=st.sampled_from(["pose", "wrench"]), data=st.data())
def test_a_nan_at_any_index_is_rejected(tmp_path_factory, stream, data):
    d = write_small(tmp_path_factory.mktemp("nan"))
    path = d / f"{stream}.parquet"
    df = pd.read_parquet(path)
    col = data.draw(st.sampled_from(list(df.columns)))
    row = data.draw(st.integers(0, len(df) - 1))
    df.loc[row, col] = np.nan
    write_parquet(df, path)
    try:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    except RecordingError as exc:
        hits = [p for p in exc.problems if p.code == "nan"]
        assert hits and hits[0].column == col and hits[0].row == row
    else:
        raise AssertionError(f"NaN at {stream}.{col}[{row}] was accepted")


@SETTINGS
@given(stream=st.sampled_from(["pose", "wrench"]), seed=st.integers(0, 2**32 - 1),
       span=st.integers(2, 200))
def test_shuffled_timestamps_are_rejected(tmp_path_factory, stream, seed, span):
    d = write_small(tmp_path_factory.mktemp("shuffle"))
    path = d / f"{stream}.parquet"
    df = pd.read_parquet(path)
    rng = np.random.default_rng(seed)
    start = int(rng.integers(0, len(df) - span))
    order = np.arange(len(df))
    block = order[start:start + span].copy()
    while np.all(np.diff(block) > 0):
        rng.shuffle(block)
    order[start:start + span] = block
    write_parquet(df.iloc[order].reset_index(drop=True), path)
    try:
        validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    except RecordingError as exc:
        assert "non_monotonic_time" in exc.codes
    else:
        raise AssertionError("shuffled time stamps were accepted")


finite = st.floats(-1.5, 1.5, allow_nan=False, allow_infinity=False, width=64)


@SETTINGS
@given(n=st.integers(60, 300), rate=st.floats(20.0, 500.0), t0=st.floats(0.0, 1e6),
       seed=st.integers(0, 2**32 - 1), scale=finite)
def test_random_valid_recordings_are_accepted_and_round_trip_byte_identical(
        tmp_path_factory, n, rate, t0, seed, scale):
    rng = np.random.default_rng(seed)
    root = tmp_path_factory.mktemp("valid")
    d = write_small(root)
    duration = max(6.0, n / rate)
    streams = {}
    for name, cols in (("pose", POSE_COLUMNS), ("wrench", WRENCH_COLUMNS)):
        m = max(n, int(duration * rate) + 1)
        t = t0 + np.arange(m) / rate + rng.uniform(-0.2, 0.2, size=m) / rate
        values = scale * rng.uniform(-1.0, 1.0, size=(m, len(cols) - 1))
        df = pd.DataFrame(np.column_stack([t, values]), columns=list(cols))
        write_parquet(df, d / f"{name}.parquet")
        streams[name] = df
    from conftest import edit_setup
    edit_setup(d, rates_hz={"pose": rate, "wrench": rate}, clock_offset_s=0.0)
    vd = validate_demo(d, CFG.validation, CFG.repair, TOPICS)
    pd.testing.assert_frame_equal(vd.pose, streams["pose"])
    pd.testing.assert_frame_equal(vd.wrench, streams["wrench"])
    for name in ("pose", "wrench"):
        first = (d / f"{name}.parquet").read_bytes()
        stream, problems = read_parquet_stream(d / f"{name}.parquet", name)
        assert not problems
        again = Path(root) / f"again_{name}.parquet"
        write_parquet(stream.data, again)
        assert again.read_bytes() == first


def _number_keys(mapping, prefix=""):
    """Dotted keys (``H_r2s[1][3]``, ``tooth_positions_m.next[2]``) of every number."""
    if isinstance(mapping, dict):
        for k, v in mapping.items():
            yield from _number_keys(v, f"{prefix}.{k}" if prefix else k)
    elif isinstance(mapping, list):
        for i, v in enumerate(mapping):
            yield from _number_keys(v, f"{prefix}[{i}]")
    elif isinstance(mapping, float):
        yield prefix


def _set_key(mapping, key, value):
    import re

    parts = re.findall(r"[^.\[\]]+", key)
    node = mapping
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node[p]
    last = parts[-1]
    node[int(last) if isinstance(node, list) else last] = value


#: values no number in setup.yaml may take (``null`` is named too, except where the
#: format gives it a meaning: ``clock_offset_s: null`` means the clocks agree)
_NOT_A_NUMBER = [float("nan"), float("inf"), -float("inf"), 10**400, "1.0", None, True]
_NULL_MEANS_DEFAULT = {"clock_offset_s"}


@pytest.mark.parametrize("value", _NOT_A_NUMBER, ids=repr)
def test_a_non_finite_or_non_number_anywhere_in_setup_is_named(value):
    """Every number of setup.yaml, in turn, set to ``value``: refused and named."""
    import copy

    from toothpbd.data.recording import parse_setup
    from toothpbd.world.kinematic import generate_demo

    base = generate_demo("demo_00", SMALL, np.random.default_rng(0)).setup.to_dict()
    keys = sorted(_number_keys(base))
    assert "H_r2s[1][3]" in keys and "clock_offset_s" in keys and len(keys) > 20
    for key in keys:
        mapping = copy.deepcopy(base)
        _set_key(mapping, key, value)
        setup, problems = parse_setup(mapping, "setup.yaml")
        if value is None and key in _NULL_MEANS_DEFAULT:
            assert setup is not None and setup.clock_offset_s == 0.0, problems
            continue
        assert setup is None, f"{key}={value!r} was accepted"
        named = {p.column for p in problems}
        assert any(key == c or key.startswith(f"{c}.") or key.startswith(f"{c}[") for c in named), \
            (key, named)
