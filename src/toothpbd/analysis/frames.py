"""Frames: robot, sensor and tooth coordinates (Eq (4-1)–(4-5)) and the circle fit (App B).

The tooth frame has its origin at the target tooth, x along the tooth row, z up
(the sensor's z) and y = z × x. Conventions, and where they differ from the
thesis text:

- The tooth-row direction is the total-least-squares line through the three
  tooth positions in the sensor's x-y plane (principal direction of the
  centred points), not the y = a x + b regression of Eq (4-1), which fails
  when the teeth line up along the sensor's y axis. It points from the
  previous to the next tooth.
- ``H_s2t`` maps sensor to tooth coordinates, ``p_t = R_s2t (p_s − p_target)``;
  Eq (4-3) writes the translation as ``p_target`` itself, which is not the
  translation of a homogeneous transform with that rotation.
- Orientations are rotation matrices throughout (Eq (4-5) in spirit): the
  handle orientation in the tooth frame is ``R_t = R_s2t R_r2s R_r`` and the
  rocking angles are the rotation vector of ``R_t R_ref⁻¹`` relative to a
  reference orientation, so no Euler angles are ever added or unwrapped. For a
  handle held rigidly on the tooth (``R_t = Rx(θ) C``) the x component is
  exactly ``θ − θ_ref``.
- App B's circle ``x² + y² + a x + b y + c = 0`` has its centre at
  ``(−a/2, −b/2)`` and radius ``sqrt(a²/4 + b²/4 − c)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from toothpbd.data.recording import Setup, columns
from toothpbd.data.rotations import as_rotvec, compose, cross, from_euler


def tooth_row_direction(tooth_positions_m: np.ndarray) -> np.ndarray:
    """Unit direction of the tooth row in the sensor x-y plane, shape (3,), z = 0.

    Total least squares through the three positions (rows previous, target,
    next), oriented from previous to next.
    """
    P = np.asarray(tooth_positions_m, dtype=float)[:, :2]
    centred = P - P.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    u = vt[0]
    if np.dot(u, P[2] - P[0]) < 0:
        u = -u
    return np.array([u[0], u[1], 0.0]) / np.linalg.norm(u)


def sensor_to_tooth(setup: Setup) -> np.ndarray:
    """``H_s2t``, shape (4, 4): sensor → tooth frame (Eq (4-2)/(4-3), see module notes)."""
    x = tooth_row_direction(setup.tooth_positions_m)
    z = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, x)
    R = np.vstack([x, y, z])
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = -R @ setup.tooth_positions_m[1]
    return H


@dataclass(frozen=True)
class ToothFrameData:
    """Pose and wrench in the tooth frame.

    Attributes
    ----------
    position : ndarray, shape (n, 3)
        Handle position, m.
    rotation : scipy Rotation, n rotations
        Handle orientation ``R_t`` in the tooth frame.
    force : ndarray, shape (n, 3)
        Force on the tooth, N.
    torque : ndarray, shape (n, 3)
        Torque about the tooth-frame origin (the target tooth), N·m.
    """

    position: np.ndarray
    rotation: Rotation
    force: np.ndarray
    torque: np.ndarray


def to_tooth_frame(samples: pd.DataFrame, setup: Setup) -> ToothFrameData:
    """Express aligned pose + wrench samples in the tooth frame (Eq (4-4), (4-5)).

    Parameters
    ----------
    samples : DataFrame with the pose columns (robot frame) and the wrench
        columns (sensor frame), one row per time stamp.
    setup : Setup
    """
    H_s2t = sensor_to_tooth(setup)
    H = H_s2t @ setup.H_r2s
    p_r = columns(samples, ("x_m", "y_m", "z_m"))
    position = p_r @ H[:3, :3].T + H[:3, 3]
    R_r = from_euler("ZYX", columns(samples, ("a_rad", "b_rad", "c_rad")))
    rotation = compose(Rotation.from_matrix(H[:3, :3]), R_r)
    R_s2t = H_s2t[:3, :3]
    f_s = columns(samples, ("fx_N", "fy_N", "fz_N"))
    tau_s = columns(samples, ("tx_Nm", "ty_Nm", "tz_Nm"))
    target = setup.tooth_positions_m[1]
    force = f_s @ R_s2t.T
    torque = (tau_s - cross(target, f_s)) @ R_s2t.T
    return ToothFrameData(position, rotation, force, torque)


def rocking_angles(rotation: Rotation, reference: Rotation | None = None) -> np.ndarray:
    """Rotation vectors of ``R_t R_ref⁻¹``, shape (n, 3); column 0 is the angle O_x.

    ``reference`` defaults to the mean orientation of all samples.
    """
    ref = rotation.mean() if reference is None else reference
    return as_rotvec(compose(rotation, ref.inv()))


def transport_torque(torque: np.ndarray, force: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Torque about ``point`` from the torque about the origin: ``τ_p = τ − p × F``."""
    return torque - cross(np.asarray(point, dtype=float), force)


def fit_circle(u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle through points (u, v) (App B, Eq (B-1)/(B-2)).

    Returns
    -------
    centre : ndarray, shape (2,)
    radius : float
    """
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    A = np.column_stack([u, v, np.ones_like(u)])
    a, b, c = -np.linalg.lstsq(A, u**2 + v**2, rcond=None)[0]
    centre = np.array([-a / 2.0, -b / 2.0])
    radius = float(np.sqrt(max(a * a / 4.0 + b * b / 4.0 - c, 0.0)))
    return centre, radius
