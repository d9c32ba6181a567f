"""Three rotation operations of scipy, vectorised: the same floats, without the per-rotation cost.

``scipy.spatial.transform.Rotation`` (1.17) composes rotations, builds them from
Euler angles and turns them into rotation vectors one rotation at a time (about
0.5, 1.4 and 0.8 µs per rotation), which is most of the time of reading a
recording's orientations. :func:`compose`, :func:`from_euler` and
:func:`as_rotvec` do the same arithmetic, in the same order, on whole arrays:

- ``p * q``: the Hamilton product (scalar last) ``[p_w q_v + q_w p_v + p_v × q_v,
  p_w q_w − p_v · q_v]``, then divided by its norm
  ``sqrt(((x² + y²) + z²) + w²)``, as ``Rotation(quat, normalize=True)`` does;
- ``from_euler(seq, angles)``: the elementary quaternions ``[sin(a/2) on the
  axis, cos(a/2)]`` composed left to right for intrinsic sequences (upper case),
  right to left for extrinsic ones, not normalised;
- ``as_rotvec()``: the canonical quaternion (w ≥ 0), the angle
  ``2 atan2(sqrt((x² + y²) + z²), w)`` and the vector part scaled by
  ``angle / sin(angle/2)``, or by its Taylor series ``2 + a²/12 + 7a⁴/2880`` for
  angles up to 1e-3 rad. NumPy's ``arctan2`` and ``sin`` are not the C library's
  to the last bit, so this one is a compiled loop (Numba, ``toothpbd.data._rotvec``),
  used where Numba is loaded anyway.

``tests/test_rotations.py`` checks all three bit for bit against scipy (the version
pinned in pyproject.toml). Everything else (matrices, means, inverses) stays
scipy's. :func:`cross` is NumPy's cross product of 3-vectors, the same products
and differences without its copies (about 6× faster on a recording's 20,000 rows),
checked bit for bit against ``np.cross`` there too.
"""

from __future__ import annotations

import itertools
import sys

import numpy as np
from scipy.spatial.transform import Rotation

_AXIS = {"x": 0, "y": 1, "z": 2}


def _product(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (scalar last), shape (..., 4), broadcast."""
    px, py, pz, pw = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qx, qy, qz, qw = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    cx = py * qz - pz * qy
    cy = pz * qx - px * qz
    cz = px * qy - py * qx
    return np.stack([pw * qx + qw * px + cx, pw * qy + qw * py + cy, pw * qz + qw * pz + cz,
                     pw * qw - px * qx - py * qy - pz * qz], axis=-1)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross(a, b)`` of float arrays of 3-vectors, shape (..., 3), broadcast: each
    component ``a_i b_j - a_j b_i`` as NumPy computes it, written in place."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def _rotation(quat: np.ndarray) -> Rotation:
    return Rotation(quat, normalize=False, copy=False)


def compose(p: Rotation, q: Rotation) -> Rotation:
    """``p * q`` (``q`` first, then ``p``), as scipy computes it; one or n rotations each."""
    r = _product(p.as_quat(canonical=False), q.as_quat(canonical=False))
    x, y, z, w = r[..., 0], r[..., 1], r[..., 2], r[..., 3]
    norm = np.sqrt(x * x + y * y + z * z + w * w)
    return _rotation(r / norm[..., None])


def from_euler(seq: str, angles: np.ndarray) -> Rotation:
    """``Rotation.from_euler(seq, angles)`` (radians), as scipy computes it.

    Parameters
    ----------
    seq : str
        One to three axes, ``"XYZ"``-style (intrinsic) or ``"xyz"``-style (extrinsic).
    angles : ndarray, shape (n, len(seq)) or (len(seq),)
    """
    if not (1 <= len(seq) <= 3 and (seq.isupper() or seq.islower())
            and set(seq.lower()) <= set(_AXIS)
            and all(a != b for a, b in itertools.pairwise(seq))):
        raise ValueError(f"from_euler: unsupported axis sequence {seq!r}")
    angles = np.asarray(angles, dtype=np.float64)
    single = angles.ndim == 1
    angles = np.atleast_2d(angles)
    if angles.shape[-1] != len(seq):
        raise ValueError(f"from_euler: {angles.shape[-1]} angles for the axes {seq!r}")
    intrinsic = seq.isupper()

    def elementary(i: int) -> np.ndarray:
        a = angles[:, i]
        quat = np.zeros((len(a), 4))
        quat[:, 3] = np.cos(a / 2.0)
        quat[:, _AXIS[seq[i].lower()]] = np.sin(a / 2.0)
        return quat

    quat = elementary(0)
    for i in range(1, len(seq)):
        e = elementary(i)
        quat = _product(quat, e) if intrinsic else _product(e, quat)
    return _rotation(quat[0] if single else quat)


def as_rotvec(rotation: Rotation) -> np.ndarray:
    """``rotation.as_rotvec()`` (radians), as scipy computes it; shape (n, 3) or (3,).

    The compiled loop runs where Numba is already loaded, as in the FCE's processes,
    which step their robots with it and analyse many recordings each. Elsewhere
    (a transform stage, ``toothpbd validate``) scipy's own gives the same floats
    without Numba's import (about 0.4 s) and the loop's loading (about 0.4 s more),
    which would cost more than scipy's 0.4–0.8 µs per rotation saves.
    """
    if "numba" not in sys.modules:
        return rotation.as_rotvec()
    from toothpbd.data._rotvec import rotvec

    quat = np.ascontiguousarray(rotation.as_quat(canonical=False), dtype=np.float64)
    single = quat.ndim == 1
    quat = np.atleast_2d(quat)
    out = np.empty((len(quat), 3))
    rotvec(quat, out)
    return out[0] if single else out
