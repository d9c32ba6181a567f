"""Stream alignment: exact on linear signals, never across a gap, every drop counted."""

from __future__ import annotations

import numpy as np
import pandas as pd

from toothpbd.data.alignment import align_streams
from toothpbd.data.recording import POSE_COLUMNS, WRENCH_COLUMNS


def _pose(t):
    cols = {c: np.zeros_like(t) for c in POSE_COLUMNS}
    cols["t_s"] = t
    cols["x_m"] = 0.1 * t
    return pd.DataFrame(cols, columns=list(POSE_COLUMNS))


def _wrench(t, offset=0.0):
    """Linear channels of the pose-clock time; stamped on the wrench clock."""
    tp = t - offset
    cols = {c: (i + 1) * tp - 3.0 for i, c in enumerate(WRENCH_COLUMNS[1:])}
    cols["t_s"] = t
    return pd.DataFrame(cols, columns=list(WRENCH_COLUMNS))


def test_linear_wrench_is_interpolated_exactly_with_clock_offset():
    rng = np.random.default_rng(3)
    tp = np.cumsum(rng.uniform(0.009, 0.012, size=500)) + 50.0
    offset = 0.731
    tw = np.cumsum(rng.uniform(0.002, 0.004, size=2500)) + 49.9 + offset
    samples, counts = align_streams(_pose(tp), _wrench(tw, offset), offset, 0.01)
    t = samples["t_s"].to_numpy()
    for i, c in enumerate(WRENCH_COLUMNS[1:]):
        np.testing.assert_allclose(samples[c], (i + 1) * t - 3.0, rtol=0, atol=1e-9)
    assert counts.rows_kept == len(samples)
    assert counts.rows_kept + counts.rows_dropped_outside_overlap == len(tp)
    # pose samples after the last wrench sample are dropped, not extrapolated
    assert t.max() <= tw.max() - offset


def test_no_value_is_filled_across_a_wrench_gap():
    tp = np.arange(0.0, 10.0, 0.01)
    tw = np.arange(0.0, 10.0, 0.005)
    gap = (tw > 4.0) & (tw < 4.5)
    samples, counts = align_streams(_pose(tp), _wrench(tw[~gap]), 0.0, 0.02)
    t = samples["t_s"].to_numpy()
    assert not ((t > 4.0 + 1e-9) & (t < 4.5 - 1e-9)).any()
    assert counts.rows_dropped_in_wrench_gap == int(((tp > 4.0 + 1e-9) & (tp < 4.5 - 1e-9)).sum())
    assert counts.rows_kept + counts.rows_dropped_in_wrench_gap \
        + counts.rows_dropped_outside_overlap == len(tp)


def test_agrees_with_pandas_merge_asof_on_coincident_stamps():
    """Where the wrench has a sample at the pose time, both give that sample."""
    tp = np.arange(0.0, 5.0, 0.01)
    tw = np.arange(0.0, 5.0, 0.005)
    w = _wrench(tw)
    w["fz_N"] = np.random.default_rng(0).normal(size=len(tw))
    samples, _ = align_streams(_pose(tp), w, 0.0, 0.01)
    ref = pd.merge_asof(_pose(tp), w, on="t_s", direction="nearest", tolerance=1e-9)
    ref = ref.dropna()
    np.testing.assert_allclose(samples["fz_N"].to_numpy()[: len(ref)], ref["fz_N"], atol=1e-9)
