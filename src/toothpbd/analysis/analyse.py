"""The analysis of Ch 4: from aligned recordings to clean, segmented data.

Per demonstration (:func:`analyse_demo`): tooth frame (Eq (4-1)–(4-5)) →
uniform resampling → low-pass filter (Eq (4-7)) → trimming by sliding-window
correlation (Sec 4-1-5) → angle re-zeroed at the rest position →
velocity/acceleration (Eq (4-6)) → primitives at direction changes (Sec 4-3)
→ rotation centre per primitive and over all moving samples by the circle fit
(App B), the torque moved to the latter → the primitive table → change points
(Eq (4-11), Alg 1) → cracks on the unfiltered F_y (Fig 4-7). The tables of the
12 tooth-frame variables have the columns :data:`VARIABLES`, addressed by name
through :data:`COLUMN` and :func:`block`; the thresholds are ``transform:``
settings (``docs/transform.md``).

Per dataset (:func:`analyse_dataset`): the correlation table (Table 4-1) and
its groups, and the control-variable scores and choice (Sec 4-2, 6-1-2,
:mod:`toothpbd.analysis.control_vars`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment
from scipy.signal import savgol_filter

from toothpbd.analysis.frames import fit_circle, rocking_angles, to_tooth_frame, transport_torque
from toothpbd.analysis.params import TransformConfig
from toothpbd.analysis.preprocess import (
    correlation_groups,
    derivative,
    lowpass,
    resample,
    robust_spread,
    trim_by_correlation,
    window_sums,
)
from toothpbd.analysis.segment import (
    ChangePoints,
    Primitive,
    change_points,
    detect_cracks,
    movement_onsets,
    noise_sd,
    plateau_onset,
    plateau_onsets,
    segment_primitives,
    slowdown,
    slowdown_onsets,
)
from toothpbd.data.recording import Setup
from toothpbd.errors import Problem, RecordingError
from toothpbd.io import float_frame

ORIENTATION: tuple[str, ...] = ("ox_rad", "oy_rad", "oz_rad")
POSITION: tuple[str, ...] = ("px_m", "py_m", "pz_m")
FORCE: tuple[str, ...] = ("fx_N", "fy_N", "fz_N")
TORQUE: tuple[str, ...] = ("tx_Nm", "ty_Nm", "tz_Nm")
VARIABLES: tuple[str, ...] = (*ORIENTATION, *POSITION, *FORCE, *TORQUE)
COLUMN: dict[str, int] = {name: j for j, name in enumerate(VARIABLES)}
KINDS: dict[str, str] = {
    **dict.fromkeys(ORIENTATION, "orientation"), **dict.fromkeys(POSITION, "position"),
    **dict.fromkeys(FORCE, "force"), **dict.fromkeys(TORQUE, "torque"),
}
SAMPLE_COLUMNS: tuple[str, ...] = ("demo_id", "t_s", *VARIABLES, "ox_vel_rad_s",
                                   "ox_acc_rad_s2", "fy_raw_N", "primitive")
PRIMITIVE_COLUMNS: tuple[str, ...] = (
    "demo_id", "jaw", "tooth", "index", "side", "direction", "t_start_s", "t_end_s",
    "goal_rad", "start_rad", "peak_torque_Nm", "peak_fy_N", "fy_slope_N_per_rad",
    "tx_slope_Nm_per_rad", "duration_s", "mean_speed_rad_s", "peak_speed_rad_s",
    "centre_y_m", "centre_z_m", "radius_m")
R_MAX = 0.999999   # |r| is clipped here before artanh (Fisher z), which is infinite at ±1


def block(names: tuple[str, ...]) -> slice:
    """The columns of ``names`` (consecutive in :data:`VARIABLES`, in order) in a table of
    the tooth-frame variables, e.g. ``values[:, block(TORQUE)]``."""
    first = COLUMN[names[0]]
    if VARIABLES[first:first + len(names)] != tuple(names):
        raise ValueError(f"{names} are not consecutive in {VARIABLES}")
    return slice(first, first + len(names))


@dataclass
class DemoAnalysis:
    """Everything the analysis found in one demonstration.

    ``raw`` holds the recorded tooth-frame table (``t``, ``values`` with the
    :data:`VARIABLES` columns), the kept time span (``trim``) and the filtered
    table before trimming (``filtered_untrimmed``).
    """

    demo_id: str
    jaw: str
    tooth: str
    samples: pd.DataFrame
    primitives: pd.DataFrame
    changepoints: pd.DataFrame
    cracks: np.ndarray
    qc: dict
    raw: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Trim:
    """Where trimming (Sec 4-1-5) cuts: samples ``first … last − 1`` are kept.

    ``partners`` are the positions the angle is correlated with, ``overall_r``
    their overall |r| with the angle before trimming.
    """

    first: int
    last: int
    partners: list[str]
    overall_r: list[float]


def _bad(demo_id: str, code: str, message: str) -> RecordingError:
    return RecordingError([Problem(demo_id, code, message)])


def _tooth_frame_table(samples: pd.DataFrame, setup: Setup) -> tuple[np.ndarray, np.ndarray]:
    """Time and the 12 tooth-frame variables (torque about the target tooth), unfiltered.

    The columns of the table are :data:`VARIABLES` (Eq (4-1)–(4-5)).
    """
    tf = to_tooth_frame(samples, setup)
    o = rocking_angles(tf.rotation)
    values = np.column_stack([o, tf.position, tf.force, tf.torque])
    return samples["t_s"].to_numpy(), values


def _check_channels(demo_id: str, values: np.ndarray) -> None:
    """A recording with a constant channel is an error naming it."""
    for name in VARIABLES:
        column = values[:, COLUMN[name]]
        if np.ptp(column) == 0.0:
            raise _bad(demo_id, "constant_channel",
                       f"the tooth-frame channel {name} (Eq (4-1)-(4-5), computed from the "
                       f"pose and wrench streams) is constant ({column[0]:g}) over the whole "
                       "recording")


def _resample_and_filter(t_raw: np.ndarray, values: np.ndarray, cfg: TransformConfig
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform resampling at ``resample_hz`` (Sec 4-1-6) and the low-pass filter of Eq (4-7).

    Returns the time grid, the resampled and the filtered tables.
    """
    t, v = resample(t_raw, values, cfg.resample_hz)
    filt = lowpass(v, cfg.filter_tau_s, 1.0 / cfg.resample_hz,
                   zero_phase=cfg.filter_mode == "zero_phase")
    return t, v, filt


def trim(demo_id: str, filt: np.ndarray, cfg: TransformConfig) -> Trim:
    """Trimming (Sec 4-1-5) of the filtered table ``filt``.

    The rotation is correlated with every position it moves with (overall
    |r| ≥ ``trim_partner_r``; the best one if none is); a window is kept only
    where all of them hold (:func:`trim_by_correlation`). The overall
    coefficient is recomputed on what is kept until the cut settles, at most
    ``trim_iterations`` times: the approach and retreat themselves lower the
    first one. The cut falls half a window inside the task (the first good
    window's centre), so it is then extended outward over the samples where
    the handle stays on its rotation circle (:func:`_extend_on_circle`).

    Raises
    ------
    RecordingError
        Trimming would cut more than ``max_trim_fraction`` of the samples.
    """
    ox = filt[:, COLUMN["ox_rad"]]
    pos = {name: filt[:, COLUMN[name]] for name in POSITION}
    r_pos = {name: abs(np.corrcoef(ox, p)[0, 1]) for name, p in pos.items()}
    partners = [name for name in POSITION if r_pos[name] >= cfg.trim_partner_r] \
        or [POSITION[int(np.argmax([r_pos[name] for name in POSITION]))]]
    window = max(3, round(cfg.trim_window_s * cfg.resample_hz))
    n = len(ox)
    first, last = 0, n
    for _ in range(cfg.trim_iterations):
        f_new, l_new = first, last
        a = ox[first:last]
        sums_a = window_sums(a, window) if len(a) >= window >= 3 else None
        for name in partners:
            b = pos[name][first:last]
            overall = abs(np.corrcoef(a, b)[0, 1])
            f_k, l_k, _ = trim_by_correlation(a, b, window, float(overall), sums_a)
            f_new, l_new = max(f_new, first + f_k), min(l_new, first + l_k)
        if (f_new, l_new) == (first, last) or l_new - f_new < window:
            break
        first, last = f_new, l_new
    first, last = _extend_on_circle(filt, first, last, cfg)
    kept = last - first
    trimmed = n - kept
    if kept <= 0 or trimmed > cfg.max_trim_fraction * n:
        raise _bad(demo_id, "over_trimmed",
                   f"trimming would drop {trimmed} of {n} samples ({trimmed / n:.0%}), more "
                   f"than transform.max_trim_fraction={cfg.max_trim_fraction:g}")
    return Trim(first, last, partners, [float(r_pos[name]) for name in partners])


def _extend_on_circle(filt: np.ndarray, first: int, last: int, cfg: TransformConfig
                      ) -> tuple[int, int]:
    """Extend the kept samples ``first … last − 1`` outward while the handle is on its circle.

    While the tooth is rocked, the handle moves on a circle about the rotation
    centre at the rocking angle (App B): in the tooth y-z plane, ``p = c + r
    (sin φ, cos φ)`` with ``φ = a O_x + b``. The circle (:func:`fit_circle`)
    and ``a, b`` (least squares on the angle of ``p − c``) are fitted on the
    kept samples; every sample's distance from its predicted point is the
    residual. The cut moves outward, at either end, over the samples whose
    residual is within the median plus ``circle_outlier_mads`` robust spreads
    of the kept ones (at least ``circle_min_tolerance_m``): the end of the
    approach, where the forceps already hold the tooth, and the last movement,
    which the correlation window's half-width cuts off; the approach and the
    retreat proper, which leave the circle, stay out.
    """
    ox = filt[:, COLUMN["ox_rad"]]
    py, pz = filt[:, COLUMN["py_m"]], filt[:, COLUMN["pz_m"]]
    centre, radius = fit_circle(py[first:last], pz[first:last])
    phi = np.unwrap(np.arctan2(py - centre[0], pz - centre[1]))
    design = np.column_stack([ox[first:last], np.ones(last - first)])
    gain, offset = np.linalg.lstsq(design, phi[first:last], rcond=None)[0]
    phase = gain * ox + offset
    resid = np.hypot(py - centre[0] - radius * np.sin(phase),
                     pz - centre[1] - radius * np.cos(phase))
    kept = resid[first:last]
    tolerance = max(float(np.median(kept)) + cfg.circle_outlier_mads * robust_spread(kept),
                    cfg.circle_min_tolerance_m)
    on = resid <= tolerance
    while first > 0 and on[first - 1]:
        first -= 1
    while last < len(on) and on[last]:
        last += 1
    return first, last


def rest_angle(filt: np.ndarray, cfg: TransformConfig) -> float:
    """The angle where the tooth is unloaded, rad: θ = 0 of the analysis.

    The median angle of the samples whose T_x and F_y are both within
    ``rest_fraction`` of their extremes of zero, among the samples of the rocking:
    from the first to the last time T_x swings from a load on one side to a load on
    the other (beyond ``rest_fraction`` of its extreme each). Unloaded samples
    outside it (the tooth out and held, at the end) may lie at any angle. The
    first angle if fewer than ``rest_min_samples`` such samples are.
    """
    ox = filt[:, COLUMN["ox_rad"]]
    tx, fy = np.abs(filt[:, COLUMN["tx_Nm"]]), np.abs(filt[:, COLUMN["fy_N"]])
    rest = (tx < cfg.rest_fraction * tx.max()) & (fy < cfg.rest_fraction * fy.max())
    loaded = np.flatnonzero(tx > cfg.rest_fraction * tx.max())
    side = np.sign(filt[loaded, COLUMN["tx_Nm"]])
    swings = loaded[1:][side[1:] != side[:-1]]
    if len(swings):
        rest[:int(loaded[np.searchsorted(loaded, swings[0]) - 1])] = False
        rest[int(swings[-1]) + 1:] = False
    return float(np.median(ox[rest])) if rest.sum() >= cfg.rest_min_samples else float(ox[0])


def _check_rocking(demo_id: str, ox: np.ndarray, cfg: TransformConfig) -> None:
    """The angle must vary by ``min_rocking_amplitudes`` primitive amplitudes at least."""
    if np.ptp(ox) < cfg.min_rocking_amplitudes * cfg.min_primitive_amplitude_rad:
        raise _bad(demo_id, "no_rocking",
                   f"the angle O_x varies by only {np.ptp(ox):.3g} rad after trimming: no "
                   "rocking movement")


def _primitives(demo_id: str, ox: np.ndarray, vel: np.ndarray, ox_light: np.ndarray,
                tolerance: float, cfg: TransformConfig) -> list[Primitive]:
    """Primitives at direction changes (Sec 4-3), at least ``min_primitives`` of them, each
    starting at its movement's onset (:func:`movement_onsets` on ``ox_light`` within
    ``tolerance``) and ending where the next one starts."""
    prims = segment_primitives(ox, vel, cfg.min_speed_rad_per_s,
                               cfg.min_primitive_amplitude_rad)
    if len(prims) < cfg.min_primitives:
        raise _bad(demo_id, "too_few_primitives",
                   f"found {len(prims)} primitive(s), at least "
                   f"transform.min_primitives={cfg.min_primitives} are needed")
    onsets = movement_onsets(ox_light, vel, [p.start for p in prims],
                             [p.direction for p in prims], tolerance,
                             cfg.min_primitive_amplitude_rad)
    for i in range(1, len(onsets)):
        onsets[i] = max(onsets[i], onsets[i - 1] + 1)
    ends = [*onsets[1:], len(ox)]
    return [Primitive(a, b, p.direction) for a, b, p in zip(onsets, ends, prims, strict=True)]


def prim_span(prims, n: int) -> np.ndarray:
    """Mask of the samples from the first primitive's start to the last one's end."""
    m = np.zeros(n, dtype=bool)
    m[prims[0].start:prims[-1].end] = True
    return m


def primitive_index(prims, n: int) -> np.ndarray:
    """The primitive of every one of ``n`` samples (−1 outside all of them)."""
    index = np.full(n, -1, dtype=np.int64)
    for i, p in enumerate(prims):
        index[p.start:p.end] = i
    return index


def _robust_circle(u: np.ndarray, v: np.ndarray, mask: np.ndarray,
                   start: tuple[np.ndarray, float], cfg: TransformConfig
                   ) -> tuple[np.ndarray, float]:
    """App B circle fit on the masked samples close to the ``start`` circle, refitted.

    ``start`` is the median of the per-primitive fits, which a remnant of the
    approach or the retreat cannot move. ``circle_refits`` times, samples more
    than ``circle_outlier_mads`` robust spreads (:func:`robust_spread`; at least
    ``circle_min_tolerance_m``) off the current circle are left out of the next
    fit; the refitting stops when fewer than ``circle_min_samples`` are left.
    """
    u, v = u[mask], v[mask]
    centre, radius = start
    for _ in range(cfg.circle_refits):
        resid = np.hypot(u - centre[0], v - centre[1]) - radius
        spread = robust_spread(resid)
        ok = np.abs(resid - np.median(resid)) <= max(cfg.circle_outlier_mads * spread,
                                                     cfg.circle_min_tolerance_m)
        if ok.sum() < cfg.circle_min_samples:
            break
        centre, radius = fit_circle(u[ok], v[ok])
    return centre, radius


def rotation_centres(unfilt: np.ndarray, prims: list, vel: np.ndarray, cfg: TransformConfig
                     ) -> tuple[list[tuple[np.ndarray, float]], np.ndarray, float]:
    """Rotation centre (App B) on the unfiltered positions in the tooth y-z plane.

    Fitted per primitive (the shifts of Fig 3-3, in the primitive table) and
    over all moving samples together (:func:`_robust_circle`); the torque is
    moved to the latter, since one primitive's arc (~0.5 rad) leaves its
    centre uncertain by millimetres.

    Returns
    -------
    fits : list of (centre, radius)
        Per primitive.
    centre : ndarray, shape (2,)
        Over all moving samples, (y, z), m.
    radius : float
        Over all moving samples, m.
    """
    py, pz = unfilt[:, COLUMN["py_m"]], unfilt[:, COLUMN["pz_m"]]
    fits = [fit_circle(py[p.start:p.end], pz[p.start:p.end]) for p in prims]
    start = (np.median([f[0] for f in fits], axis=0), float(np.median([f[1] for f in fits])))
    moving = prim_span(prims, len(vel)) & (np.abs(vel) > cfg.min_speed_rad_per_s)
    centre, radius = _robust_circle(py, pz, moving, start, cfg)
    return fits, centre, radius


def _slope(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of ``y`` on ``x``; NaN with fewer than three samples or no spread."""
    if len(x) < 3 or np.ptp(x) == 0:
        return float("nan")
    return float(np.polyfit(x, y, 1)[0])


def primitive_row(p, index: int, t: np.ndarray, ox: np.ndarray, vel: np.ndarray,
                  fy: np.ndarray, tx: np.ndarray, fit: tuple[np.ndarray, float],
                  cfg: TransformConfig) -> dict:
    """One row of the primitive table (without ``demo_id``, ``jaw``, ``tooth``).

    Side = sign of the extreme angle (+ lingual); peaks on the goal side; the
    slopes of the F_y–angle and T_x–angle contours on the outward samples
    between ``slope_from_goal_fraction`` and ``slope_to_goal_fraction`` of the
    goal (the loosening signal of Sec 5-1-1).
    """
    m = slice(p.start, p.end)
    a = ox[m]
    goal = float(a.max() if p.direction > 0 else a.min())
    side = "lingual" if goal > 0 else "buccal"
    s = 1.0 if side == "lingual" else -1.0
    outward = (s * a > cfg.slope_from_goal_fraction * abs(goal)) \
        & (s * a < cfg.slope_to_goal_fraction * abs(goal)) & (s * vel[m] > 0)
    moving = np.abs(vel[m]) > cfg.min_speed_rad_per_s
    goal_side = s * a > 0
    centre, radius = fit
    return {
        "index": index, "side": side, "direction": p.direction,
        "t_start_s": float(t[p.start]), "t_end_s": float(t[p.end - 1]),
        "goal_rad": goal, "start_rad": float(a[0]),
        "peak_torque_Nm": float(np.max(np.abs(tx[m][goal_side]))) if goal_side.any()
        else 0.0,
        "peak_fy_N": float(np.max(np.abs(fy[m][goal_side]))) if goal_side.any() else 0.0,
        "fy_slope_N_per_rad": _slope(a[outward], fy[m][outward]),
        "tx_slope_Nm_per_rad": _slope(a[outward], tx[m][outward]),
        "duration_s": float(t[p.end - 1] - t[p.start]),
        "mean_speed_rad_s": float(np.mean(np.abs(vel[m][moving]))) if moving.any() else 0.0,
        "peak_speed_rad_s": float(np.max(np.abs(vel[m]))),
        "centre_y_m": float(centre[0]), "centre_z_m": float(centre[1]), "radius_m": radius,
    }


def movement_change_points(angle: np.ndarray, n_primitives: int, cfg: TransformConfig
                           ) -> ChangePoints:
    """Alg 1 on the filtered angle with the configured sparse condition and splits.

    The sparse condition is ``changepoint_min_distance_s`` on the resampled grid
    (at least one sample); ``changepoint_splits_per_primitive`` sets the passes.
    """
    min_distance = max(1, int(cfg.changepoint_min_distance_s * cfg.resample_hz))
    return change_points(angle, n_primitives, min_distance,
                         cfg.changepoint_splits_per_primitive)


def _change_points(demo_id: str, t: np.ndarray, ox: np.ndarray, n_prims: int,
                   prim_index: np.ndarray, cfg: TransformConfig):
    """Change points of the filtered angle (Eq (4-11), Alg 1): the table and the search."""
    cp = movement_change_points(ox, n_prims, cfg)
    table = pd.DataFrame({
        "demo_id": demo_id,
        "kind": "movement",
        "t_s": t[cp.points],
        "primitive": prim_index[cp.points],
        "score": cp.scores[np.isin(cp.candidates, cp.points)],
    })
    return table, cp


#: the columns of the change-point table and their types
EVENT_COLUMNS = {"demo_id": str, "kind": str, "t_s": np.float64, "primitive": np.int64,
                 "score": np.float64}


def _events(rows: list[dict]) -> pd.DataFrame:
    """Rows of the change-point table, typed also when there are none."""
    if not rows:
        return _no_events().copy()
    return pd.DataFrame(rows, columns=list(EVENT_COLUMNS)).astype(EVENT_COLUMNS)


@functools.cache
def _no_events() -> pd.DataFrame:
    """The empty change-point table (copied by :func:`_events`: building it costs more)."""
    return pd.DataFrame([], columns=list(EVENT_COLUMNS)).astype(EVENT_COLUMNS)


#: smallest noise of the slow-downs' penalty, rad: keeps a noise-free straight stretch one
#: segment (the rounding of the prefix sums is far below it)
NOISE_FLOOR_RAD = 1e-7
#: the least torque noise of a plateau's penalty, Nm (a noise-free contour stays one line)
NOISE_FLOOR_NM = 1e-7


def _slowdowns(demo_id: str, t: np.ndarray, ox_raw: np.ndarray, ox_light: np.ndarray,
               prims: list[Primitive], cfg: TransformConfig, reference: bool = False
               ) -> pd.DataFrame:
    """Slow-down onsets (Fig 4-6; :func:`slowdown`) of every primitive's movement, from its
    onset to its stop (the extreme of ``ox_light``), on the unfiltered angle ``ox_raw``;
    the movements are segmented together (:func:`slowdown_onsets`), or one by one with
    ``reference`` (the reference implementation, same result).

    The noise of the segmentation's penalty is the robust spread of the angle about
    a local cubic (Savitzky–Golay over ``slowdown_noise_window_s``): the tremor and
    the sensor noise, not the movement's curvature, which a smooth deceleration
    would otherwise hide in long segments of intermediate speed; at least
    :data:`NOISE_FLOOR_RAD`.
    """
    window = max(5, 2 * round(cfg.slowdown_noise_window_s * cfg.resample_hz / 2) + 1)
    local = savgol_filter(ox_raw, window, 3) if len(ox_raw) > window else ox_raw
    noise = max(robust_spread(ox_raw - local), NOISE_FLOOR_RAD)
    min_size = max(2, round(cfg.pelt_min_segment_s * cfg.resample_hz))
    spans = []
    for p in prims:
        stop = p.start + int(np.argmax(p.direction * ox_light[p.start:p.end]))
        spans.append(slice(p.start, stop + 1))
    args = (noise, cfg.slowdown_speed_ratio, cfg.min_speed_rad_per_s,
            cfg.slowdown_min_duration_s, min_size)
    if reference:
        onsets = [slowdown(t[span], ox_raw[span], p.direction, *args)
                  for span, p in zip(spans, prims, strict=True)]
    else:
        onsets = slowdown_onsets([(t[span], ox_raw[span], p.direction)
                                  for span, p in zip(spans, prims, strict=True)], *args)
    rows = []
    for i, (p, k) in enumerate(zip(prims, onsets, strict=True)):
        if k is not None:
            rows.append({"demo_id": demo_id, "kind": "slowdown", "t_s": float(t[p.start + k]),
                         "primitive": i, "score": float("nan")})
    return _events(rows)


def _plateaus(demo_id: str, t: np.ndarray, ox_raw: np.ndarray, tx_raw: np.ndarray,
              ox_light: np.ndarray, prims: list[Primitive], slowdowns: pd.DataFrame,
              lag: int, cfg: TransformConfig, reference: bool = False) -> pd.DataFrame:
    """Plateau onsets of the reaction (Fig 4-6; :func:`plateau_onset`), kind ``plateau``, in
    the primitives whose movement shows no slow-down; the contours are segmented together
    (:func:`plateau_onsets`), or one by one with ``reference`` (same result).

    Fig 4-6 finds the slow-down of the movement at the start of the force's
    plateau; where the hand reaches its goal or stops within a moment of that
    (it was decelerating anyway), the movement does not show it and the
    reaction's plateau is the event. Each primitive is searched on the unfiltered
    angle and T_x about the rotation centre from its onset to where the lightly
    filtered angle comes within ``onset_noise_sds`` noise sds of its stop (the
    tolerance of the onsets, :func:`_primitives`). The torque's noise is that of
    its ``lag``-spaced second differences (``lag``: samples per wrench reading).
    """
    noise = max(noise_sd(tx_raw, lag), NOISE_FLOOR_NM)
    near_stop = cfg.onset_noise_sds * noise_sd(ox_raw)
    min_size = max(2, round(cfg.pelt_min_segment_s * cfg.resample_hz))
    seen = set(slowdowns["primitive"])
    todo = []
    for i, p in enumerate(prims):
        if i in seen:
            continue
        stop = p.start + int(np.argmax(p.direction * ox_light[p.start:p.end]))
        a = p.direction * ox_light[p.start:stop + 1]
        end = p.start + int(np.flatnonzero(a >= a[-1] - near_stop)[0])
        todo.append((i, p, slice(p.start, end + 1)))
    args = (noise, cfg.plateau_slope_ratio, cfg.plateau_min_span_rad,
            cfg.plateau_min_advance_rad, min_size)
    if reference:
        onsets = [plateau_onset(ox_raw[span], tx_raw[span], p.direction, *args)
                  for _, p, span in todo]
    else:
        onsets = plateau_onsets([(ox_raw[span], tx_raw[span], p.direction)
                                 for _, p, span in todo], *args)
    rows = []
    for (i, p, _), k in zip(todo, onsets, strict=True):
        if k is not None:
            rows.append({"demo_id": demo_id, "kind": "plateau", "t_s": float(t[p.start + k]),
                         "primitive": i, "score": float("nan")})
    return _events(rows)


def _cracks(demo_id: str, t_raw: np.ndarray, raw: np.ndarray, setup: Setup, t: np.ndarray,
            vel: np.ndarray, centre: np.ndarray, prim_index: np.ndarray, cfg: TransformConfig
            ) -> tuple[pd.DataFrame, np.ndarray]:
    """Cracks (Fig 4-7; :func:`detect_cracks`) on the unfiltered reaction at the recorded
    rate, inside the kept window, while the tooth is pushed in the direction of the
    torque: the table and the crack times.

    The reaction is recorded twice with independent noise: T_x about the rotation
    ``centre`` and F_y (Fig 4-7's force along the movement), which the torque's
    lever turns into ``F_y ≈ −T_x / h``; F_y enters scaled to the torque,
    ``−h F_y`` with ``h = −cov(T_x, F_y) / var(F_y)``. A wrench slower than the
    pose is interpolated onto the pose stamps; ``lag`` is the number of pose
    samples per wrench sample (the recorded pose rate over the nominal wrench
    rate of ``setup.yaml``, rounded up).
    """
    in_window = (t_raw >= t[0]) & (t_raw <= t[-1])
    tr = t_raw[in_window]
    rec = raw[in_window]
    tx_rec = transport_torque(rec[:, block(TORQUE)], rec[:, block(FORCE)],
                              np.array([0.0, *centre]))[:, TORQUE.index("tx_Nm")]
    fy_rec = rec[:, COLUMN["fy_N"]]
    spread = float(np.var(fy_rec))
    lever = -float(np.cov(tx_rec, fy_rec)[0, 1]) / spread if spread > 0 else 0.0
    reaction = np.column_stack([tx_rec, -lever * fy_rec]) if lever > 0 else tx_rec
    vel_rec = np.interp(tr, t, vel)
    pushing = (np.sign(vel_rec) == np.sign(tx_rec)) & (np.abs(vel_rec)
                                                       > cfg.min_speed_rad_per_s)
    pose_hz = 1.0 / float(np.median(np.diff(tr))) if len(tr) > 1 else setup.rates_hz["pose"]
    lag = max(1, math.ceil(pose_hz / float(setup.rates_hz["wrench"]) - 1e-9))
    crack_idx = detect_cracks(tr, reaction, pushing, cfg.crack_threshold,
                              cfg.crack_min_separation_s, lag, cfg.crack_trend_samples)
    t_crack = tr[crack_idx]
    crack_prim = prim_index[np.clip(np.searchsorted(t, t_crack), 0, len(t) - 1)]
    table = pd.DataFrame({"demo_id": demo_id, "kind": "crack", "t_s": t_crack,
                          "primitive": crack_prim, "score": np.full(len(crack_idx), np.nan)})
    return table, t_crack


def analyse_demo(demo_id: str, samples: pd.DataFrame, setup: Setup, cfg: TransformConfig,
                 reference: bool = False, events: bool = True) -> DemoAnalysis:
    """Run the per-demonstration analysis of Ch 4 on aligned samples of one demonstration.

    Tooth frame (:func:`_tooth_frame_table`) → resampling and filter
    (:func:`_resample_and_filter`) → trimming (:func:`trim`) → angle zero
    (:func:`rest_angle`) → derivatives → primitives (:func:`_primitives`) →
    rotation centres (:func:`rotation_centres`) and the torque moved there →
    primitive table (:func:`primitive_row`) → change points
    (:func:`_change_points`) → cracks (:func:`_cracks`).

    With ``reference``, the slow-downs and plateaus are segmented one primitive at a
    time (the reference implementation; the result is the same). Without ``events``
    the change points, slow-downs, plateaus and cracks are not searched for (an empty
    ``changepoints`` table, no cracks, their counts in ``qc`` None); everything else
    is the same, to the bit.

    Raises
    ------
    RecordingError
        A demonstration without rocking, with fewer than ``min_primitives``
        primitives, with a constant channel, or that trimming would cut by more
        than ``max_trim_fraction``; the message names the demonstration.
    """
    t_raw, raw = _tooth_frame_table(samples, setup)
    _check_channels(demo_id, raw)
    t, resampled, filt = _resample_and_filter(t_raw, raw, cfg)
    untrimmed = filt.copy()
    n = len(t)
    cut = trim(demo_id, filt, cfg)
    kept = slice(cut.first, cut.last)
    t, filt, unfilt = t[kept], filt[kept].copy(), resampled[kept]
    theta_rest = rest_angle(filt, cfg)
    filt[:, COLUMN["ox_rad"]] -= theta_rest
    ox = filt[:, COLUMN["ox_rad"]]
    dt = 1.0 / cfg.resample_hz
    vel = derivative(ox, dt, cfg.derivative)
    acc = derivative(vel, dt, cfg.derivative)
    _check_rocking(demo_id, ox, cfg)
    ox_raw = unfilt[:, COLUMN["ox_rad"]] - theta_rest
    ox_light = lowpass(ox_raw, cfg.onset_filter_tau_s, dt, zero_phase=True)
    onset_tolerance = cfg.onset_noise_sds * noise_sd(ox_raw)
    prims = _primitives(demo_id, ox, vel, ox_light, onset_tolerance, cfg)

    fits, c_all, r_all = rotation_centres(unfilt, prims, vel, cfg)
    tq = transport_torque(filt[:, block(TORQUE)], filt[:, block(FORCE)],
                          np.array([0.0, *c_all]))
    prim_index = primitive_index(prims, len(t))
    fy, tx = filt[:, COLUMN["fy_N"]], tq[:, TORQUE.index("tx_Nm")]
    rows = [{"demo_id": demo_id, "jaw": setup.jaw, "tooth": setup.tooth}
            | primitive_row(p, i, t, ox, vel, fy, tx, fits[i], cfg)
            for i, p in enumerate(prims)]
    filt[:, block(TORQUE)] = tq
    primitives = pd.DataFrame(rows, columns=list(PRIMITIVE_COLUMNS))

    if events:
        movement, cp = _change_points(demo_id, t, ox, len(prims), prim_index, cfg)
        slowdowns = _slowdowns(demo_id, t, ox_raw, ox_light, prims, cfg, reference)
        tx_raw = transport_torque(unfilt[:, block(TORQUE)], unfilt[:, block(FORCE)],
                                  np.array([0.0, *c_all]))[:, TORQUE.index("tx_Nm")]
        lag = max(1, math.ceil(cfg.resample_hz / float(setup.rates_hz["wrench"]) - 1e-9))
        plateaus = _plateaus(demo_id, t, ox_raw, tx_raw, ox_light, prims, slowdowns, lag,
                             cfg, reference)
        cracks, t_crack = _cracks(demo_id, t_raw, raw, setup, t, vel, c_all, prim_index, cfg)
        changepoints = pd.concat([movement, slowdowns, plateaus, cracks], ignore_index=True)
        counts = {"changepoint_passes": cp.passes, "changepoint_candidates": len(cp.candidates),
                  "changepoints": len(cp.points), "slowdowns": len(slowdowns),
                  "plateaus": len(plateaus), "cracks": len(t_crack)}
    else:
        changepoints, t_crack = _events([]), np.zeros(0)
        counts = dict.fromkeys(("changepoint_passes", "changepoint_candidates", "changepoints",
                                "slowdowns", "plateaus", "cracks"))

    # the columns of SAMPLE_COLUMNS, the floats in one block
    out = float_frame([t, *filt.T, vel, acc, unfilt[:, COLUMN["fy_N"]]], SAMPLE_COLUMNS[1:-1])
    out.insert(0, "demo_id", demo_id)
    out["primitive"] = prim_index
    qc = {
        "samples_resampled": n,
        "samples_trimmed_start": cut.first,
        "samples_trimmed_end": n - cut.last,
        "samples_trimmed": n - (cut.last - cut.first),
        "samples_out": cut.last - cut.first,
        "trim_partners": cut.partners,
        "rest_angle_rad": theta_rest,
        "trim_overall_r": cut.overall_r,
        "primitives": len(prims),
        **counts,
        "rotation_centre": {"centre_y_m": float(c_all[0]), "centre_z_m": float(c_all[1]),
                            "radius_m": r_all},
        "rotation_centres_per_primitive": [
            {"index": r["index"], "centre_y_m": r["centre_y_m"], "centre_z_m": r["centre_z_m"],
             "radius_m": r["radius_m"]} for r in rows],
    }
    return DemoAnalysis(demo_id, setup.jaw, setup.tooth, out, primitives,
                        changepoints, t_crack, qc,
                        raw={"t": t_raw, "values": raw, "trim": (t[0], t[-1]),
                             "filtered_untrimmed": untrimmed})


def fisher_mean(r, axis: int = 0) -> np.ndarray:
    """Average of correlation coefficients in Fisher z = artanh(r), then tanh back.

    Averaging in z keeps demonstrations with different offsets from diluting
    the correlation, which pooling the samples would do; |r| is clipped at
    :data:`R_MAX` first.
    """
    return np.tanh(np.mean(np.arctanh(np.clip(np.asarray(r), -R_MAX, R_MAX)), axis=axis))


def correlation_table(frames: list[np.ndarray]) -> np.ndarray:
    """Table 4-1 over several demonstrations: :func:`fisher_mean` of per-demonstration r."""
    return fisher_mean([np.corrcoef(values, rowvar=False) for values in frames])


def select_features(frames: list[np.ndarray], cfg: TransformConfig) -> dict:
    """Feature selection (Sec 4-1-4, rule 1 of Sec 4-2): small variables, groups, representatives.

    Parameters
    ----------
    frames : list of ndarray, shape (n_i, 12)
        Filtered tooth-frame variables of each demonstration, in
        :data:`VARIABLES` order.
    """
    r = correlation_table(frames)
    std = np.median([np.std(f, axis=0) for f in frames], axis=0)
    small = []
    for kind in ("orientation", "position", "force", "torque"):
        idx = [i for i, v in enumerate(VARIABLES) if KINDS[v] == kind]
        top = max(std[i] for i in idx)
        small += [VARIABLES[i] for i in idx if std[i] < cfg.small_variance_fraction * top]
    keep = [v for v in VARIABLES if v not in small]
    ki = [VARIABLES.index(v) for v in keep]
    groups = correlation_groups(keep, r[np.ix_(ki, ki)], cfg.correlation_threshold)
    priority = {k: i for i, k in enumerate(cfg.representative_priority)}
    representatives = {}
    for g in groups:
        best = min(g, key=lambda v: (priority.get(KINDS[v], 99), -std[VARIABLES.index(v)]))
        representatives[best] = g
    return {
        "variables": list(VARIABLES),
        "correlation": r,
        "std": std,
        "small_variance": small,
        "groups": groups,
        "representatives": representatives,
    }


@dataclass
class DatasetAnalysis:
    """Tables and metrics of the whole dataset."""

    samples: pd.DataFrame
    primitives: pd.DataFrame
    changepoints: pd.DataFrame
    features: dict
    control: dict
    qc: dict
    excluded: dict
    demos: list[DemoAnalysis]


def _profile(values: np.ndarray, n: int) -> np.ndarray:
    """``values`` interpolated onto ``n`` points evenly spread over their duration."""
    x = np.linspace(0.0, 1.0, len(values))
    return np.interp(np.linspace(0.0, 1.0, n), x, values)


def analyse_dataset(samples: pd.DataFrame, setups: dict[str, Setup], cfg: TransformConfig
                    ) -> DatasetAnalysis:
    """The analysis of Ch 4 over every demonstration of a dataset.

    Demonstrations that fail (no rocking, too few primitives, a constant
    channel, over-trimmed) raise one :class:`RecordingError` with all of them,
    or are excluded and counted when ``cfg.exclude_bad_demos`` is true.
    """
    from toothpbd.analysis.control_vars import choose_control_variables

    demos: list[DemoAnalysis] = []
    problems: list[Problem] = []
    excluded: dict[str, str] = {}
    for demo_id, g in samples.groupby("demo_id", sort=True):
        try:
            demos.append(analyse_demo(str(demo_id), g.reset_index(drop=True),
                                      setups[str(demo_id)], cfg))
        except RecordingError as exc:
            if cfg.exclude_bad_demos:
                excluded[str(demo_id)] = "; ".join(p.message for p in exc.problems)
            else:
                problems += exc.problems
    if problems:
        raise RecordingError(problems)
    if not demos:
        raise RecordingError([Problem("dataset", "no_demonstration",
                                      f"every demonstration was excluded: {excluded}")])
    features = select_features([d.samples[list(VARIABLES)].to_numpy() for d in demos], cfg)
    features["correlation_untrimmed"] = correlation_table(
        [d.raw["filtered_untrimmed"] for d in demos])
    prims = pd.concat([d.primitives for d in demos], ignore_index=True)
    profiles: dict = {}
    for d in demos:
        s = d.samples
        for p in d.primitives.itertuples():
            m = (s["primitive"] == p.index).to_numpy()
            sign = 1.0 if p.side == "lingual" else -1.0
            entry = profiles.setdefault((d.jaw, p.side), {"angle": [], "torque": []})
            for key, name in (("angle", "ox_rad"), ("torque", "tx_Nm")):
                entry[key].append(_profile(sign * s[name].to_numpy()[m], cfg.profile_points))
    fz_stats = {}
    for jaw in sorted({d.jaw for d in demos}):
        ds = [d for d in demos if d.jaw == jaw]
        rs = [np.corrcoef(d.samples["ox_rad"], d.samples["fz_N"])[0, 1] for d in ds]
        stds = np.median([np.std(d.samples[list(FORCE)].to_numpy(), axis=0) for d in ds],
                         axis=0)
        fz_stats[jaw] = {"relative_std": float(stds[FORCE.index("fz_N")] / stds.max()),
                         "r_with_angle": float(fisher_mean(rs))}
    control = choose_control_variables(prims, profiles, fz_stats, cfg)
    qc = {d.demo_id: d.qc for d in demos}
    return DatasetAnalysis(
        samples=pd.concat([d.samples for d in demos], ignore_index=True),
        primitives=prims,
        changepoints=pd.concat([d.changepoints for d in demos], ignore_index=True),
        features=features, control=control, qc=qc, excluded=excluded, demos=demos)


def match_events(detected: np.ndarray, truth: np.ndarray, tolerance: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Optimal one-to-one matching of detected and true event times within ``tolerance``.

    The most pairs with ``|detected − truth| ≤ tolerance``, each event in at
    most one, and among those the least total distance: an assignment
    (``scipy.optimize.linear_sum_assignment``) on the distances, with every
    pair beyond the tolerance costing more than all admissible pairs
    together.

    Returns
    -------
    det, tru : ndarray of int
        Indices of the matched detections and true events, pairwise.
    """
    det = np.asarray(detected, dtype=np.float64)
    tru = np.asarray(truth, dtype=np.float64)
    if len(det) == 0 or len(tru) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    dist = np.abs(det[:, None] - tru[None, :])
    ok = dist <= tolerance
    beyond = (min(len(det), len(tru)) + 1) * (tolerance + 1.0)
    rows, cols = linear_sum_assignment(np.where(ok, dist, beyond))
    keep = ok[rows, cols]
    return rows[keep].astype(np.int64), cols[keep].astype(np.int64)


def _counts(detected: np.ndarray, truth: np.ndarray, tolerance: float) -> tuple[int, int, int]:
    """(hits, false alarms, misses) of :func:`match_events`."""
    hits = len(match_events(detected, truth, tolerance)[0])
    return hits, len(detected) - hits, len(truth) - hits


def _f1(hits: int, fa: int, miss: int) -> dict:
    precision = hits / (hits + fa) if hits + fa else float("nan")
    recall = hits / (hits + miss) if hits + miss else float("nan")
    f1 = 2 * hits / (2 * hits + fa + miss) if hits + fa + miss else float("nan")
    return {"hits": hits, "false_alarms": fa, "misses": miss, "precision": precision,
            "recall": recall, "f1": f1}


#: the rig's other abrupt releases of the reaction, against which a crack false alarm is named
RELEASES: tuple[str, ...] = ("glue_break", "bone_fracture", "root_fracture", "extracted")


def _truth_events(d: DemoAnalysis, truth: dict, cfg: TransformConfig) -> dict[str, np.ndarray]:
    """The rig's events of one demonstration inside its kept window, on the pose clock."""
    t0, t1 = d.samples["t_s"].iloc[0], d.samples["t_s"].iloc[-1]

    def inside(times) -> np.ndarray:
        a = np.asarray(list(times), dtype=np.float64)
        return a[(a >= t0) & (a <= t1)]

    prims = truth["primitives"]
    marked = [p for p in prims if p["change_point_s"] is not None]
    return {
        "boundaries": inside(p["t_start_s"] for p in prims),
        "changepoints": inside(p["change_point_s"] for p in marked),
        "changepoints_visible": inside(
            p["change_point_s"] for p in marked
            if p["t_goal_s"] - p["change_point_s"] >= cfg.slowdown_min_duration_s),
        "cracks": inside(e["t_s"] for e in truth["events"].get("crack", [])),
        **{k: inside(e["t_s"] for e in truth["events"].get(k, [])) for k in RELEASES},
    }


def score_against_truth(result: DatasetAnalysis, truths: dict[str, dict],
                        cfg: TransformConfig) -> dict:
    """Primitive starts, change points and cracks against the rig's truth sidecar.

    Only the demonstrations with a truth sidecar of the rig are scored, on the
    pose clock, each kind by :func:`match_events` within its tolerance:

    - ``boundaries``: primitive starts against the true movement onsets
      (``boundary_tolerance_s``), with the signed start errors of the matched
      ones (``start_error_s``: median and 5–95 % range);
    - ``changepoints``: the slow-downs of the movement (kind ``slowdown``) and the
      reaction's plateau onsets (kind ``plateau``, in the primitives without a
      slow-down) against the demonstrator's slow-down onsets (Fig 4-6,
      ``changepoint_tolerance_s``); ``changepoints_visible``: the movement's
      slow-downs alone against the onsets after which the hand still moves
      for ``slowdown_min_duration_s`` before it stops (a slow-down closer to the
      stop leaves the movement as it was: the hand was decelerating anyway);
      ``changepoints_alg1``: Alg 1's final points (kind ``movement``, the thesis
      baseline) against all of them;
    - ``cracks``: the releases (kind ``crack``) against the rig's cracks
      (``crack_tolerance_s``); a release found at another abrupt release the
      rig marks (:data:`RELEASES`: the glue bond breaking, a bone or root
      fracture, the tooth coming out) is counted in ``other_releases`` by kind
      instead of as a false alarm; ``cracks_strict`` counts it as one;
    - ``trim``: task removed at the start (``removed_start_s``, kept start minus
      the rig's ``rock_start_s``, at least 0) and at the end, per demonstration.
    """
    kinds = ("boundaries", "changepoints", "changepoints_visible", "changepoints_alg1",
             "cracks", "cracks_strict")
    tol = {"boundaries": cfg.boundary_tolerance_s, "changepoints": cfg.changepoint_tolerance_s,
           "changepoints_visible": cfg.changepoint_tolerance_s,
           "changepoints_alg1": cfg.changepoint_tolerance_s, "cracks": cfg.crack_tolerance_s,
           "cracks_strict": cfg.crack_tolerance_s}
    totals = {k: [0, 0, 0] for k in kinds}
    per_demo: dict = {}
    start_errors: list[float] = []
    at_release = dict.fromkeys(RELEASES, 0)
    for d in result.demos:
        truth = truths.get(d.demo_id)
        if truth is None or truth.get("generator") != "rig":
            continue
        ev = _truth_events(d, truth, cfg)
        cp = d.changepoints
        detected = {
            "boundaries": d.primitives["t_start_s"].to_numpy(),
            "changepoints": np.sort(cp.loc[cp["kind"].isin(["slowdown", "plateau"]),
                                           "t_s"].to_numpy()),
            "changepoints_visible": cp.loc[cp["kind"] == "slowdown", "t_s"].to_numpy(),
            "changepoints_alg1": cp.loc[cp["kind"] == "movement", "t_s"].to_numpy(),
            "cracks": cp.loc[cp["kind"] == "crack", "t_s"].to_numpy(),
        }
        detected["cracks_strict"] = detected["cracks"]
        against = {**ev, "changepoints_alg1": ev["changepoints"], "cracks_strict": ev["cracks"]}
        found = {k: _counts(detected[k], against[k], tol[k]) for k in kinds}
        i, j = match_events(detected["boundaries"], ev["boundaries"], tol["boundaries"])
        start_errors += (detected["boundaries"][i] - ev["boundaries"][j]).tolist()
        hit, _ = match_events(detected["cracks"], ev["cracks"], tol["cracks"])
        alarms = np.delete(detected["cracks"], hit)
        for kind in RELEASES:
            at = match_events(alarms, ev[kind], tol["cracks"])[0]
            at_release[kind] += len(at)
            alarms = np.delete(alarms, at)
        hits, _, misses = found["cracks"]
        found["cracks"] = (hits, len(alarms), misses)
        t0, t1 = d.samples["t_s"].iloc[0], d.samples["t_s"].iloc[-1]
        per_demo[d.demo_id] = {k: _f1(*v) for k, v in found.items()}
        per_demo[d.demo_id]["trim_error_s"] = {
            "start": float(t0 - truth["demonstrator"]["rock_start_s"]),
            "end": float(t1 - truth["demonstrator"]["rock_end_s"])}
        for k, v in found.items():
            totals[k] = [a + b for a, b in zip(totals[k], v, strict=True)]
    errors = np.asarray(start_errors)
    trims = [v["trim_error_s"] for v in per_demo.values()]
    return {
        "demos_scored": len(per_demo),
        "tolerance_s": {k: tol[k] for k in ("boundaries", "changepoints", "cracks")},
        "total": {k: _f1(*v) for k, v in totals.items()},
        "start_error_s": {
            "median": float(np.median(errors)) if len(errors) else float("nan"),
            "p05": float(np.percentile(errors, 5)) if len(errors) else float("nan"),
            "p95": float(np.percentile(errors, 95)) if len(errors) else float("nan"),
            "matched": len(errors)},
        "trim": {
            "max_removed_start_s": max((max(0.0, v["start"]) for v in trims), default=0.0),
            "max_removed_end_s": max((max(0.0, -v["end"]) for v in trims), default=0.0)},
        "other_releases": at_release,
        "demos": per_demo}
