"""Primitives as the learning sees them: each primitive's samples, and its movement out.

The segmented samples of ``transform`` (``samples.parquet``) and the primitive
table (``primitives.parquet``) give, per primitive, its samples; the *outward*
part of a primitive is its movement towards its side (lingual: + angle), up to
its largest angle, with angle and torque both positive on the way out.
"""

from __future__ import annotations

import numpy as np
import pandas as pd


def primitive_segments(samples: pd.DataFrame, primitives: pd.DataFrame):
    """Yield (primitive row, its samples) for every primitive of the table."""
    by_demo = {d: g for d, g in samples.groupby("demo_id", sort=True)}
    for p in primitives.itertuples(index=False):
        g = by_demo[p.demo_id]
        m = (g["primitive"] == p.index).to_numpy()
        if m.sum() >= 5:
            yield p, g[m]



def outward(side: str, s: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Angle and torque of a primitive towards its side (both positive on the way out),
    up to its largest angle."""
    sign = 1.0 if side == "lingual" else -1.0
    a = sign * s["ox_rad"].to_numpy()
    tq = sign * s["tx_Nm"].to_numpy()
    k = int(np.argmax(a))
    return a[: k + 1], tq[: k + 1]



def lingual_outward(s: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Angle and torque of a lingual primitive on the way out, on the lingual side."""
    a, tq = outward("lingual", s)
    m = a > 0
    return a[m], tq[m]

