"""Stream alignment: pose and wrench on one time base (the pose time stamps).

The wrench clock is shifted by ``clock_offset_s`` (wrench minus pose) and each
wrench channel is interpolated linearly at the pose time stamps. A pose sample
is kept only if wrench samples exist on both sides of it no more than
``max_interval_s`` apart, so no value is ever filled across a gap or
extrapolated beyond the overlap of the two streams; every pose row dropped is
counted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from toothpbd.data.recording import POSE_COLUMNS, WRENCH_COLUMNS
from toothpbd.io import float_frame

SAMPLE_COLUMNS: tuple[str, ...] = ("demo_id", *POSE_COLUMNS, *WRENCH_COLUMNS[1:])


@dataclass(frozen=True)
class AlignCounts:
    """Pose rows kept and dropped by :func:`align_streams`."""

    rows_kept: int
    rows_dropped_outside_overlap: int
    rows_dropped_in_wrench_gap: int

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


def align_streams(
    pose: pd.DataFrame,
    wrench: pd.DataFrame,
    clock_offset_s: float,
    max_interval_s: float,
) -> tuple[pd.DataFrame, AlignCounts]:
    """Put the wrench on the pose time stamps.

    Parameters
    ----------
    pose : DataFrame, columns POSE_COLUMNS, strictly increasing ``t_s``
    wrench : DataFrame, columns WRENCH_COLUMNS, strictly increasing ``t_s``
    clock_offset_s : float
        Wrench clock minus pose clock, s: a wrench sample stamped ``t`` was
        taken at pose time ``t - clock_offset_s``.
    max_interval_s : float
        Largest spacing of the two wrench samples around a pose sample over
        which the wrench is interpolated.

    Returns
    -------
    samples : DataFrame, columns POSE_COLUMNS + wrench value columns
        One row per kept pose sample, ``t_s`` on the pose clock.
    counts : AlignCounts
    """
    tp = pose["t_s"].to_numpy()
    tw = wrench["t_s"].to_numpy() - clock_offset_s
    j = np.searchsorted(tw, tp, side="right")
    exact = (j >= 1) & (tw[np.clip(j - 1, 0, len(tw) - 1)] == tp)
    inside = (j >= 1) & (j < len(tw))
    outside = ~inside & ~exact
    lo = np.clip(j - 1, 0, len(tw) - 1)
    hi = np.clip(j, 0, len(tw) - 1)
    span = tw[hi] - tw[lo]
    in_gap = inside & ~exact & (span > max_interval_s)
    keep = exact | (inside & ~in_gap)

    w = np.zeros(len(tp))
    ok = keep & ~exact
    w[ok] = (tp[ok] - tw[lo[ok]]) / span[ok]
    out = {c: pose[c].to_numpy()[keep] for c in POSE_COLUMNS}
    for c in WRENCH_COLUMNS[1:]:
        v = wrench[c].to_numpy()
        out[c] = ((1.0 - w) * v[lo] + w * v[hi])[keep]
    names = [*POSE_COLUMNS, *WRENCH_COLUMNS[1:]]
    samples = float_frame([np.asarray(out[c], dtype=np.float64) for c in names], names)
    counts = AlignCounts(int(keep.sum()), int(outside.sum()), int(in_gap.sum()))
    return samples, counts
