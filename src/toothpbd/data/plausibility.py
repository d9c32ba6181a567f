"""Plausibility checks: physical evidence that a valid recording is also a right one.

A recording can pass every check of :mod:`toothpbd.data.validation` and still be
wrong: ``H_r2s`` given the wrong way round, the clock offset off by seconds, the
forces in kN, the previous and next tooth swapped. Each of these leaves a trace
in the streams themselves, which these checks look for. They work in the sensor
frame on the raw streams (before the analysis of Ch 4), with the tooth-row
direction ``x`` taken as the chord from the previous to the next tooth in the
sensor's x-y plane, ``z`` up and ``y = z × x`` (lingual), as in Eq (4-1):

- **force units**: the peak force of an extraction is tens of newtons; a peak
  below ``min_peak_force_N`` means the forces are not in N (kN, say).
- **rocking**: the checks below read the handle's rocking. Where the handle,
  while in contact, never turns ``first_side_amplitude_rad`` away from its
  orientation at first contact (the angle by which the first rocking movement
  is judged), there is no rocking movement to read: one warning says so, and
  the Euler convention, rotation centre, torque sign, clock and side are not
  checked (a fixed point of a handle that does not turn is not determined, and
  would be blamed on ``H_r2s``).
- **Euler convention**: the handle is rigid and turns about a fixed point, so its
  positions and orientations fit ``c = p(t) + R(t) r`` (below) closely. Read as
  ZYX angles (the raw format's), orientations written in another Euler
  convention do not: where another of the twelve readings of the three angle
  columns (each axis order, intrinsic or extrinsic) leaves an RMS misfit
  ``euler_fit_ratio`` times smaller, the angles are in that convention. The
  misfit is the same in any frame, so ``H_r2s`` plays no part.
- **rotation centre**: the handle rocks the tooth about a centre near its root
  (Sec 4-2, App B), so the pivot point fitted to the pose stream in the sensor
  frame (``c = p(t) + R(t) r`` for a fixed handle offset ``r``, least squares
  over the samples in contact) lies within ``max_pivot_distance_m`` of the
  target tooth across the tooth row. A pivot far away means ``H_r2s`` or the
  tooth positions are not in the frames they claim; the check says whether the
  inverse of ``H_r2s`` would fit.
- **torque sign and clock offset**: the torque about the tooth row follows the
  rocking angle (the tooth is a spring, Sec 5-2), so their cross-correlation,
  after ``clock_offset_s``, peaks positive within ``max_clock_lag_s`` of zero
  lag. A stronger negative correlation near zero lag means a reversed sign
  convention of the wrench; a positive peak further away, a wrong offset.
- **rocking side**: a demonstration starts with a movement to
  ``first_side`` (lingual: the rig's demonstrator, ``docs/rig.md``, and the
  reproduction of Sec 6-3 move lingual, then buccal); a first movement
  to the other side (θ about the previous → next row) means the previous and
  next tooth are swapped, which flips every side.

Every finding is a :class:`~toothpbd.errors.Problem` of severity ``warning``
naming the likely cause; ``validation.strict`` makes it an error.
"""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
from scipy.signal import correlate
from scipy.spatial.transform import Rotation

from toothpbd.data.params import ValidationConfig
from toothpbd.data.recording import Setup, columns
from toothpbd.data.rotations import as_rotvec, compose, from_euler
from toothpbd.errors import Problem

#: the fewest samples in contact the rotation-centre, lag and side checks work on
MIN_CONTACT_SAMPLES = 20

#: the readings of the three angle columns the Euler-convention check tries (in column
#: order a, b, c): the six axis orders, intrinsic (upper case) and extrinsic (lower case)
EULER_SEQUENCES = tuple(o for p in itertools.permutations("XYZ")
                        for o in ("".join(p), "".join(p).lower()))


def row_frame(setup: Setup) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors ``x`` (previous → next in the sensor x-y plane), ``y = z × x``, ``z``.

    Returns
    -------
    x, y, z : ndarray, shape (3,)
    """
    chord = setup.tooth_positions_m[2] - setup.tooth_positions_m[0]
    x = np.array([chord[0], chord[1], 0.0])
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, 1.0])
    return x, np.cross(z, x), z


def fit_pivot(position: np.ndarray, rotation: Rotation) -> np.ndarray:
    """Least-squares fixed point ``c`` of a rigid body: ``c = p(t) + R(t) r`` for all t.

    Parameters
    ----------
    position : ndarray, shape (n, 3)
        Handle positions, m.
    rotation : Rotation, n rotations
        Handle orientations in the same frame.

    Returns
    -------
    c : ndarray, shape (3,)
        The pivot, m. Along a rotation axis that never changes, ``c`` is not
        determined; ``lstsq``'s minimum-norm solution is returned, so only its
        distance across that axis is meaningful.
    """
    return _pivot_fit(position, rotation)[2][:3]


def _pivot_fit(position: np.ndarray, rotation: Rotation
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The system ``[I, -R(t)] [c; r] = p(t)`` of :func:`fit_pivot`, and its solution."""
    n = len(position)
    A = np.hstack([np.tile(np.eye(3), (n, 1)), -rotation.as_matrix().reshape(3 * n, 3)])
    b = position.reshape(-1)
    return A, b, np.linalg.lstsq(A, b, rcond=None)[0]


def pivot_residual(position: np.ndarray, rotation: Rotation) -> float:
    """RMS distance, m, by which the points ``p(t) + R(t) r`` of :func:`fit_pivot`'s
    least-squares pivot and handle offset miss the pivot: 0 for a rigid body turning
    about a fixed point."""
    A, b, sol = _pivot_fit(position, rotation)
    return float(np.sqrt(np.mean((A @ sol - b) ** 2) * 3.0))


def _sequence_name(seq: str) -> str:
    return f"{'intrinsic' if seq.isupper() else 'extrinsic'} {seq}"


def _pivot_distance(setup: Setup, H: np.ndarray, p_r: np.ndarray, R_s: Rotation,
                    y: np.ndarray, z: np.ndarray) -> float:
    """Distance across the tooth row from the target tooth of the pivot of the handle
    positions ``p_r`` (robot frame) and orientations ``R_s`` (sensor frame, through
    ``H``), with ``H`` as the robot → sensor transform."""
    c = fit_pivot(p_r @ H[:3, :3].T + H[:3, 3], R_s)
    d = c - setup.tooth_positions_m[1]
    return float(np.hypot(d @ y, d @ z))


def lag_correlation(a: np.ndarray, b: np.ndarray, max_lag: int) -> tuple[np.ndarray, np.ndarray]:
    """Correlation of ``a[i]`` with ``b[i + lag]`` for every lag in ``[-max_lag, max_lag]``.

    Parameters
    ----------
    a, b : ndarray, shape (n,)
        Signals on one uniform grid, ``n > 2 max_lag``.

    Returns
    -------
    lags : ndarray of int, shape (2 max_lag + 1,)
        In samples.
    r : ndarray, shape (2 max_lag + 1,)
        Correlations, normalised by the full-length norms (so a lag that leaves
        less overlap scores less).
    """
    a = a - a.mean()
    b = b - b.mean()
    lags = np.arange(-max_lag, max_lag + 1)
    norm = float(np.sqrt(np.dot(a, a) * np.dot(b, b)))
    if norm == 0.0:
        return lags, np.zeros(len(lags))
    full = correlate(b, a, mode="full", method="auto") / norm   # index n-1 is lag 0
    return lags, full[len(a) - 1 + lags]


def check_plausibility(setup: Setup, pose: pd.DataFrame, wrench: pd.DataFrame,
                       cfg: ValidationConfig, file: str) -> list[Problem]:
    """The plausibility checks of a recording that passed validation (module notes).

    Parameters
    ----------
    setup : Setup
    pose : DataFrame, the pose columns, strictly increasing ``t_s`` (robot frame)
    wrench : DataFrame, the wrench columns, strictly increasing ``t_s`` (sensor frame)
    cfg : ValidationConfig
    file : str
        The demonstration directory, for the problems' ``file``.

    Returns
    -------
    list of Problem
        Warnings (``force_units``, ``no_rocking``, ``euler_convention``,
        ``rotation_centre_far``, ``torque_sign``, ``clock_offset_suspect``, ``first_side``).
    """
    problems: list[Problem] = []

    def warn(code: str, message: str, column: str | None = None) -> None:
        problems.append(Problem(file, code, message, column=column, severity="warning"))

    F = columns(wrench, ("fx_N", "fy_N", "fz_N"))
    tau = columns(wrench, ("tx_Nm", "ty_Nm", "tz_Nm"))
    peak_force = float(np.linalg.norm(F, axis=1).max())
    if peak_force < cfg.min_peak_force_N:
        warn("force_units", f"the largest force of the whole demonstration is {peak_force:.3g} N, "
             f"below validation.min_peak_force_N={cfg.min_peak_force_N:g} N; an extraction needs "
             "tens of N: are the forces (and torques) in kN rather than N?", column="fx_N")
        return problems

    x, y, z = row_frame(setup)
    target = setup.tooth_positions_m[1]
    tp = pose["t_s"].to_numpy()
    tw = wrench["t_s"].to_numpy() - setup.clock_offset_s
    torque_x = (tau - np.cross(target, F)) @ x
    inside = (tp >= tw[0]) & (tp <= tw[-1])
    torque_at_pose = np.interp(tp, tw, torque_x)
    peak = float(np.abs(torque_at_pose[inside]).max()) if inside.any() else 0.0
    contact = inside & (np.abs(torque_at_pose) > cfg.contact_fraction * peak)
    if contact.sum() < MIN_CONTACT_SAMPLES or peak == 0.0:
        return problems

    H = setup.H_r2s
    # the orientations once, for the pivot (the rows in contact) and the clock check
    R_r = from_euler("ZYX", columns(pose, ("a_rad", "b_rad", "c_rad")))
    first = int(np.flatnonzero(contact)[0])
    # how far the handle turns from its first contact, about any axis: the same in any frame
    turned = float(np.linalg.norm(
        as_rotvec(compose(R_r[contact], R_r[first].inv())), axis=1).max())
    if turned < cfg.first_side_amplitude_rad:
        warn("no_rocking",
             f"while in contact the handle turns at most {turned:.3g} rad from its orientation "
             f"at first contact (t_s={tp[first]:.6g}), less than the "
             f"validation.first_side_amplitude_rad={cfg.first_side_amplitude_rad:g} rad by which "
             "a rocking movement is judged: a demonstration rocks the tooth (Sec 4-2). Is this "
             "a rocking extraction, and does the pose stream (a_rad, b_rad, c_rad) follow the "
             "handle? The Euler convention, rotation centre, torque sign, clock offset and first "
             "side are not checked",
             column="a_rad")
        return problems
    p_c = columns(pose, ("x_m", "y_m", "z_m"))[contact]
    # a rigid handle turning about a fixed point: does another reading of the angles fit it
    # far better than the documented ZYX? (in the robot frame: H_r2s is not involved)
    angles = columns(pose, ("a_rad", "b_rad", "c_rad"))[contact]
    rms = {seq: pivot_residual(p_c, R_r[contact] if seq == "ZYX" else from_euler(seq, angles))
           for seq in EULER_SEQUENCES}
    best = min(rms, key=lambda seq: rms[seq])
    if rms["ZYX"] > cfg.euler_fit_ratio * rms[best]:
        reversed_ = " (the ZYX angles in the column order c, b, a)" if best == "xyz" else ""
        warn("euler_convention",
             f"the orientations read as intrinsic ZYX Euler angles (yaw a, pitch b, roll c; the "
             f"raw format's) turn the handle about no fixed point: the pivot fit leaves "
             f"{rms['ZYX'] * 1000:.3g} mm RMS over the samples in contact; read as "
             f"{_sequence_name(best)}, {rms[best] * 1000:.3g} mm (less than "
             f"1/validation.euler_fit_ratio={cfg.euler_fit_ratio:g} of that): a_rad, b_rad, "
             f"c_rad look like {_sequence_name(best)} angles{reversed_} "
             "(docs/recording-format.md), or are not the orientations of the handle whose "
             "positions x_m, y_m, z_m are", column="a_rad")
        return problems
    R_s = compose(Rotation.from_matrix(H[:3, :3]), R_r)
    distance = _pivot_distance(setup, H, p_c, R_s[contact], y, z)
    if distance > cfg.max_pivot_distance_m:
        H_inv = np.linalg.inv(H)
        inverse = _pivot_distance(setup, H_inv, p_c,
                                  compose(Rotation.from_matrix(H_inv[:3, :3]), R_r[contact]), y, z)
        cause = (f"with the inverse of H_r2s it would be {inverse * 1000:.3g} mm: H_r2s looks "
                 "inverted (sensor → robot given instead of robot → sensor)"
                 if inverse <= cfg.max_pivot_distance_m else
                 "H_r2s or tooth_positions_m may be in other frames or units than setup.yaml says")
        warn("rotation_centre_far",
             f"the rotation centre fitted to the handle motion lies {distance * 1000:.3g} mm from "
             f"the target tooth across the tooth row (at most validation.max_pivot_distance_m="
             f"{cfg.max_pivot_distance_m * 1000:g} mm expected, near the root); {cause}",
             column="H_r2s")
        return problems

    theta = as_rotvec(compose(R_s, R_s[contact].mean().inv())) @ x

    step = cfg.lag_resolution_s
    lo, hi = max(tp[0], tw[0]), min(tp[-1], tw[-1])
    grid = lo + step * np.arange(int(np.floor((hi - lo) / step)) + 1)
    max_lag = round(cfg.clock_lag_search_s / step)
    if len(grid) > 2 * max_lag + 2:
        lags, corr = lag_correlation(np.interp(grid, tp, theta), np.interp(grid, tw, torque_x),
                                     max_lag)
        near = np.abs(lags * step) <= cfg.max_clock_lag_s
        best = int(np.argmax(corr))
        lag_s, r = float(lags[best] * step), float(corr[best])
        reversed_r = float(-corr[near].min())
        if reversed_r >= cfg.min_lag_correlation and reversed_r > r:
            warn("torque_sign",
                 f"the torque about the tooth row falls as the rocking angle rises (correlation "
                 f"{-reversed_r:.2f} near zero lag, stronger than any positive one): the wrench "
                 "has the opposite sign convention (the load on the sensor, not on the tooth), "
                 "or the sensor frame is rotated against the frame of the tooth positions",
                 column="tx_Nm")
            return problems
        if r >= cfg.min_lag_correlation and abs(lag_s) > cfg.max_clock_lag_s:
            warn("clock_offset_suspect",
                 f"the torque about the tooth row follows the rocking angle best at a lag of "
                 f"{lag_s:+.3g} s (correlation {r:.2f}), beyond ±validation.max_clock_lag_s="
                 f"{cfg.max_clock_lag_s:g} s: clock_offset_s={setup.clock_offset_s:g} looks off by "
                 f"{lag_s:+.3g} s (clock_offset_s={setup.clock_offset_s + lag_s:.4g} would "
                 "align the streams)", column="clock_offset_s")
            return problems

    if cfg.first_side is not None:
        moved = np.flatnonzero(np.abs(theta[first:] - theta[first]) > cfg.first_side_amplitude_rad)
        if len(moved):
            i = first + int(moved[0])
            side = "lingual" if theta[i] > theta[first] else "buccal"
            if side != cfg.first_side:
                warn("first_side",
                     f"the first rocking movement (at t_s={tp[i]:.6g}) goes {side} (θ about the "
                     f"row previous → next {'rises' if side == 'lingual' else 'falls'}), but "
                     f"demonstrations start {cfg.first_side} (validation.first_side): the "
                     "previous and next tooth in tooth_positions_m look swapped, which flips "
                     "every side", column="tooth_positions_m")
    return problems


def check_window(key: str, window_s: float, durations: dict[str, float],
                 cfg: ValidationConfig) -> list[Problem]:
    """A sliding-window setting that cannot slide over the demonstrations it is used on.

    Trimming (Sec 4-1-5) slides a window of ``transform.trim_window_s`` along a
    demonstration; a window of ``max_window_fraction`` of the demonstration or
    more cannot tell the approach and retreat from the rocking, and trimming
    is in effect off without an error.

    Parameters
    ----------
    key : str
        The setting, for the message (``transform.trim_window_s``).
    window_s : float
        Its value, s.
    durations : dict
        Duration of each demonstration after alignment, s, by demo_id.
    """
    too_long = {d: t for d, t in durations.items() if window_s >= cfg.max_window_fraction * t}
    if not too_long:
        return []
    shortest = min(too_long, key=too_long.__getitem__)
    return [Problem(
        "config", "window_too_long",
        f"{key}={window_s:g} s is at least validation.max_window_fraction="
        f"{cfg.max_window_fraction:g} of {len(too_long)} demonstration(s) (shortest {shortest}: "
        f"{too_long[shortest]:.3g} s): the window cannot slide, trimming is in effect off",
        column=key, severity="warning")]
