"""The compiled loop of :func:`toothpbd.data.rotations.as_rotvec`.

A module of its own, imported only where Numba is already loaded (about 0.4 s to
import), so that the other stages never pay for it.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def rotvec(quat: np.ndarray, out: np.ndarray) -> None:
    """Rotation vectors of unit quaternions (scalar last), row by row into ``out``."""
    for i in range(quat.shape[0]):
        x, y, z, w = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        # the canonical quaternion: w ≥ 0, and the first non-zero of x, y, z positive if w = 0
        if w < 0 or (w == 0 and (x < 0 or (x == 0 and (y < 0 or (y == 0 and z < 0))))):
            x, y, z, w = -x, -y, -z, -w
        angle = 2 * math.atan2(math.sqrt(x * x + y * y + z * z), w)
        if angle <= 1e-3:
            angle2 = angle * angle
            scale = 2 + angle2 / 12 + 7 * angle2 * angle2 / 2880
        else:
            scale = angle / math.sin(angle / 2)
        out[i, 0] = scale * x
        out[i, 1] = scale * y
        out[i, 2] = scale * z
