"""Per-trial measures of an FCE recording, from its transform analysis (Sec 7-3, 8-2).

A measure is a number or a yes/no outcome; a hypothesis's criterion turns one
into the trial's outcome. Every yes/no outcome the recording gives is a
threshold on a number (``loosened``: ``slope_ratio`` ≤ ``fce.loose_slope_ratio``,
:data:`CONTINUOUS`), so that the experiment can report the effect on the number
beside the test on the outcome; the experimenter's observations (extracted, gum
damage, root or bone fracture) are yes/no by nature and come from the notebook,
not from the recording, so they exist for every trial, analysed or not.

A measure the recording does not allow (e.g. too few loading paths for a slope
ratio) is *not measured*: NaN for a number, None for an outcome, and the trial
is left out of the test and counted.

The loosening and side measures read the *unfiltered* contour of the rocking
torque T_x about the rotation centre against the angle (:func:`contour_of`):
the low-pass filter of Eq (4-7) smears the kink at the end of the socket's dead
zone (Fig 5-4) into the elastic part of the contour, and T_x, unlike F_y,
carries no share of the vertical force (F_y = −T_x / h + the F_z coupling).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from toothpbd.analysis.analyse import COLUMN, FORCE, TORQUE, DemoAnalysis, block
from toothpbd.analysis.frames import transport_torque
from toothpbd.errors import Problem
from toothpbd.experiments.contour_fit import fit_elastic_contour
from toothpbd.experiments.params import FceConfig, FcePolicyConfig

OBSERVATIONS = ("extracted", "gum_damage", "root_fracture", "bone_fracture")

BOOL_MEASURES = ("loosened", *OBSERVATIONS)

FLOAT_MEASURES = ("slope_ratio", "iterations_until_loose", "fy_trend_ratio", "fy_trend_N",
                  "fz_trend_N", "fz_residual_N", "side_asymmetry", "primitives")

#: the least value of each number measure: every one is a ratio of slopes, a range, a
#: magnitude or a count (docs/fce.md), and a tooth loosens at its first primitive at the
#: earliest; a criterion that no value, or every value, above it meets is refused
MEASURE_FLOORS: dict[str, float] = {m: 0.0 for m in FLOAT_MEASURES} | {
    "iterations_until_loose": 1.0}
#: the measures that never reach their floor: the slope ratio, a ratio of two slopes > 0
STRICT_FLOORS = frozenset({"slope_ratio"})

OPS: dict[str, Callable[[float, float], bool]] = {
    ">=": operator.ge, ">": operator.gt, "<=": operator.le, "<": operator.lt}

#: the yes/no outcomes measured from the recording, as (number, op, fce key of the threshold)
CONTINUOUS: dict[str, tuple[str, str, str]] = {
    "loosened": ("slope_ratio", "<=", "loose_slope_ratio")}


@dataclass(frozen=True)
class Contour:
    """The unfiltered rocking contour of one recording inside the analysed window.

    Attributes
    ----------
    t_s : numpy.ndarray, shape (n,)
        Time of every aligned sample, s (pose clock).
    angle_rad : numpy.ndarray, shape (n,)
        Rocking angle O_x from the rest angle of the analysis, rad (+ lingual).
    torque_Nm : numpy.ndarray, shape (n,)
        Rocking torque T_x about the rotation centre the analysis fitted (App B), Nm.
    """

    t_s: np.ndarray
    angle_rad: np.ndarray
    torque_Nm: np.ndarray


def contour_of(a: DemoAnalysis) -> Contour:
    """The unfiltered contour of an analysed recording: the recorded tooth-frame table
    inside the kept window, the angle from the analysis's rest angle, the torque moved
    to its rotation centre (the same transport as the filtered samples)."""
    t = a.raw["t"]
    values = a.raw["values"]
    t0, t1 = a.raw["trim"]
    keep = (t >= t0) & (t <= t1)
    centre = a.qc["rotation_centre"]
    point = np.array([0.0, centre["centre_y_m"], centre["centre_z_m"]])
    torque = transport_torque(values[keep][:, block(TORQUE)], values[keep][:, block(FORCE)],
                              point)[:, TORQUE.index("tx_Nm")]
    angle = values[keep][:, COLUMN["ox_rad"]] - a.qc["rest_angle_rad"]
    return Contour(t[keep], angle, torque)


def _moving_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving mean over ``n`` samples (shorter windows at the ends)."""
    n = max(1, min(n, len(x)))
    c = np.cumsum(np.concatenate([[0.0], x]))
    half = n // 2
    lo = np.clip(np.arange(len(x)) - half, 0, len(x))
    hi = np.clip(np.arange(len(x)) - half + n, 0, len(x))
    return (c[hi] - c[lo]) / (hi - lo)


def _smoothing_samples(c: Contour, fce: FceConfig) -> int:
    """Samples of the moving mean over ``slope_smoothing_s`` at the contour's rate."""
    if len(c.t_s) < 2:
        return 1
    return max(1, round(fce.slope_smoothing_s / float(np.median(np.diff(c.t_s)))))


def _band_slope(x: np.ndarray, y: np.ndarray, y_smooth: np.ndarray, floor: float,
                peak: float, fce: FceConfig) -> tuple[float, np.ndarray]:
    """Straight-line slope (Nm/rad) of the elastic band of one path and its samples;
    NaN (and no samples) if the band holds fewer than ``slope_min_samples``.

    The band is the angle range over which the smoothed torque lies between
    ``slope_band_low_fraction`` and ``slope_band_high_fraction`` of the way from the
    excursion's lowest torque (``floor``: the unloaded tooth, whatever the sensor's
    bias) to its peak; the line is the least-squares line of the *raw* torque on
    the raw angle over the samples in that angle range. Selecting the samples by
    the angle, not by the noisy torque itself, keeps the line free of the
    attenuation that selecting on the response causes.
    """
    span = peak - floor
    inb = (y_smooth >= floor + fce.slope_band_low_fraction * span) & (
        y_smooth <= floor + fce.slope_band_high_fraction * span)
    none = np.zeros(0, dtype=np.int64)
    if not inb.any():
        return float("nan"), none
    m = np.flatnonzero((x >= x[inb].min()) & (x <= x[inb].max()))
    if len(m) < fce.slope_min_samples or np.ptp(x[m]) <= 0:
        return float("nan"), none
    xm, ym = x[m], y[m]
    dx = xm - xm.mean()
    return float(dx @ (ym - ym.mean()) / (dx @ dx)), m


def elastic_slope(x: np.ndarray, y: np.ndarray, y_smooth: np.ndarray, floor: float,
                  peak: float, fce: FceConfig) -> tuple[float, float]:
    """Elastic slope (Nm/rad) at the start of one loading or unloading path, and the
    index (float) of the samples it rests on; NaN when the path is too short.

    The elastic-plastic contour of Fig 5-2 rises with the elastic slope k from
    the end of the socket's dead zone θ₀ and bends over towards a plateau A:
    T = T_floor + A tanh(k max(0, θ − θ₀) / A). It is fitted by least squares to
    the raw samples whose smoothed torque is below ``slope_fit_fraction`` of the
    way from the floor to the peak (below the yield, where the push does not yet
    tear fibres), starting from the straight line of :func:`_band_slope`, by the
    bounded Trust Region Reflective method of ``scipy.optimize.least_squares``,
    compiled (:mod:`toothpbd.experiments.contour_fit`). A straight line through a
    bending contour would read a slope that depends on how far the push went.
    """
    k0, band = _band_slope(x, y, y_smooth, floor, peak, fce)
    if not np.isfinite(k0) or k0 <= 0:
        return float("nan"), float("nan")
    span = peak - floor
    fit = np.flatnonzero(y_smooth <= floor + fce.slope_fit_fraction * span)
    xf, yf = x[fit], y[fit] - floor
    theta0 = float(x[band].min() - fce.slope_band_low_fraction * span / k0)

    lo = np.array([0.3 * span, 0.2 * k0, float(x.min()) - 1.0])
    hi = np.array([10.0 * span, 5.0 * k0, float(x.max())])
    start = np.clip([span, k0, theta0], lo, hi)
    p, status, _ = fit_elastic_contour(np.ascontiguousarray(xf, dtype=float),
                                       np.ascontiguousarray(yf, dtype=float), start, lo, hi)
    return (float(p[1]) if status > 0 else k0), float(band.mean())


def excursion_slopes(c: Contour, fce: FceConfig,
                     sides: tuple[str, ...] = ("lingual", "buccal")) -> pd.DataFrame:
    """The elastic slope of the loading and the unloading path of every excursion.

    An excursion is a run of samples on one side of the rest angle (by the sign of
    the angle smoothed over ``slope_smoothing_s``) that reaches at least
    ``slope_min_excursion_rad``; its loading (outward) path runs up to its largest
    angle, its unloading (inward) path from there back. The loading slope is the
    tooth's state before the push, the unloading slope after it (the rig's
    reaction, like a tooth's, has no hysteresis besides its damage).

    Returns
    -------
    pandas.DataFrame
        One row per excursion in time order: ``side``, ``t_start_s``, ``t_end_s``,
        ``max_angle_rad`` (on its side), ``peak_torque_Nm`` and ``floor_torque_Nm``
        (the largest and smallest smoothed torque on its side), and per path
        (``out``, ``in``) the slope ``slope_<path>_Nm_per_rad`` (NaN when the path
        is too short, e.g. cut by the end of the recording, or the side is not one
        of ``sides``) and its time ``t_<path>_s``.
    """
    cols = ["side", "t_start_s", "t_end_s", "max_angle_rad", "peak_torque_Nm",
            "floor_torque_Nm", "slope_out_Nm_per_rad", "t_out_s", "slope_in_Nm_per_rad", "t_in_s"]
    t, x, y = c.t_s, c.angle_rad, c.torque_Nm
    if len(t) < 3:
        return pd.DataFrame(columns=cols)
    n = _smoothing_samples(c, fce)
    xs, ys = _moving_mean(x, n), _moving_mean(y, n)
    sign = np.sign(xs)
    cuts = np.flatnonzero(np.diff(sign) != 0) + 1
    rows = []
    for seg in np.split(np.arange(len(x)), cuts):
        s = sign[seg[0]]
        if s == 0 or len(seg) < 3:
            continue
        ax, ay, axs, ays = s * x[seg], s * y[seg], s * xs[seg], s * ys[seg]
        k = int(np.argmax(axs))
        if axs[k] < fce.slope_min_excursion_rad:
            continue
        peak, floor = float(ays.max()), float(ays.min())
        row: dict[str, Any] = {"side": "lingual" if s > 0 else "buccal",
                               "t_start_s": float(t[seg[0]]), "t_end_s": float(t[seg[-1]]),
                               "max_angle_rad": float(axs[k]), "peak_torque_Nm": peak,
                               "floor_torque_Nm": floor}
        for path, part in (("out", slice(0, k + 1)), ("in", slice(k, None))):
            slope, at = (elastic_slope(ax[part], ay[part], ays[part], floor, peak, fce)
                         if peak > floor and row["side"] in sides
                         else (float("nan"), float("nan")))
            row[f"slope_{path}_Nm_per_rad"] = slope
            row[f"t_{path}_s"] = (float(np.interp(at, np.arange(len(seg))[part],
                                                  t[seg][part])) if np.isfinite(at)
                                  else float("nan"))
        rows.append(row)
    return pd.DataFrame(rows, columns=cols)


def _history(exc: pd.DataFrame, side: str) -> tuple[np.ndarray, ...]:
    """The columns of :func:`slope_history` as arrays: ``t_s``, ``slope_Nm_per_rad``,
    ``path`` and ``pushes``."""
    on_side = (exc["side"] == side).to_numpy(dtype=bool)
    index = np.flatnonzero(on_side)
    t = np.concatenate([exc[f"t_{p}_s"].to_numpy(dtype=float)[on_side] for p in ("out", "in")])
    slope = np.concatenate([exc[f"slope_{p}_Nm_per_rad"].to_numpy(dtype=float)[on_side]
                            for p in ("out", "in")])
    path = np.repeat(np.array(["out", "in"]), len(index))
    pushes = np.concatenate([index, index + 1]).astype(float)
    keep = np.flatnonzero(np.isfinite(slope) & (slope > 0))
    order = keep[np.argsort(t[keep], kind="stable")]
    return t[order], slope[order], path[order], pushes[order]


def slope_history(exc: pd.DataFrame, side: str) -> pd.DataFrame:
    """Every finite slope estimate of ``side`` in time order: ``t_s``, ``slope_Nm_per_rad``,
    ``path`` (``out``/``in``) and ``pushes``, the excursions (of either side) pushed
    before it: its own excursion's index for a loading path, one more for unloading."""
    t, slope, path, pushes = _history(exc, side)
    return pd.DataFrame({"t_s": t, "slope_Nm_per_rad": slope, "path": path, "pushes": pushes})


def theil_sen_slope(y: np.ndarray, x: np.ndarray) -> float:
    """The Theil–Sen slope of ``y`` on ``x``: the median of the slopes between every two
    points of different ``x`` (the slope of ``scipy.stats.theilslopes``, the same float,
    without its intercept and confidence interval; ``x`` must not be constant)."""
    dx = x[:, np.newaxis] - x
    dy = y[:, np.newaxis] - y
    return float(np.median(dy[dx > 0] / dx[dx > 0]))


def slope_ratio(exc: pd.DataFrame, fce: FceConfig) -> tuple[float, float]:
    """The elastic slope of ``slope_side`` after the recording's last push over its first one.

    The reference is the loading slope of the side's first excursion (before any
    push of that side into the plastic region). The end value comes from the last
    ``slope_trend_estimates`` estimates of the side: a Theil–Sen line of ln(slope)
    against the number of pushes before each estimate (the median of the pairwise
    slopes, clipped at 0: loosening does not heal; its level the median of the
    residuals), evaluated after every excursion of the recording has pushed. The
    medians keep one estimate from a push the tooth came out in (its contour is
    not the elastic one) from moving the end value. Damage comes push by push
    (Sec 5-2-2), so the trend per push carries the last estimates over the last
    pushes, whose unloading the recording no longer holds.

    Returns
    -------
    ratio, reference : float
        NaN (not measured) with fewer than three estimates or no loading slope of
        the first excursion; the reference in Nm/rad.
    """
    nan = float("nan")
    first = np.flatnonzero((exc["side"] == fce.slope_side).to_numpy(dtype=bool))[:1]
    _, slope, _, pushes = _history(exc, fce.slope_side)
    if not len(first) or len(slope) < 3:
        return nan, nan
    ref = float(exc["slope_out_Nm_per_rad"].to_numpy(dtype=float)[first[0]])
    if not (np.isfinite(ref) and ref > 0):
        return nan, nan
    last = slice(max(0, len(slope) - fce.slope_trend_estimates), None)
    return _trend_end(slope[last], pushes[last], len(exc)) / ref, ref


def _trend_end(slope: np.ndarray, pushes: np.ndarray, at: int) -> float:
    """The Theil–Sen line of ln(``slope``) against ``pushes`` (its slope clipped at 0, its
    level the median of the residuals; :func:`slope_ratio`), after ``at`` pushes."""
    ll = np.log(slope)
    rate = min(0.0, theil_sen_slope(ll, pushes)) if np.ptp(pushes) > 0 else 0.0
    level = float(np.median(ll - rate * pushes))
    return float(math.exp(level + rate * at))


def _loading_path(c: Contour, side: str, row, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Smoothed angle and torque (side-signed, torque from the excursion's floor) of the
    loading path of the excursion of ``side`` whose ``t_start_s``, ``t_end_s`` and
    ``floor_torque_Nm`` (:func:`excursion_slopes`) ``row`` holds; ``n``: samples of the
    moving mean."""
    s = 1.0 if side == "lingual" else -1.0
    seg = (c.t_s >= row["t_start_s"]) & (c.t_s <= row["t_end_s"])
    xs = _moving_mean(s * c.angle_rad[seg], n)
    ys = _moving_mean(s * c.torque_Nm[seg], n) - row["floor_torque_Nm"]
    k = int(np.argmax(xs))
    return xs[: k + 1], ys[: k + 1]


def stiffest_slope(x: np.ndarray, y: np.ndarray, step: float) -> float:
    """The largest secant slope (Nm/rad) of a loading path over an angle step ``step``
    (rad): from every sample to the first one at least ``step`` further out; NaN if the
    path is shorter than ``step``."""
    j = np.searchsorted(np.maximum.accumulate(x), x + step)
    ok = j < len(x)
    if not ok.any():
        return float("nan")
    i = np.flatnonzero(ok)
    return float(np.max((y[j[i]] - y[i]) / (x[j[i]] - x[i])))


def side_asymmetry(exc: pd.DataFrame, c: Contour, fce: FceConfig) -> float:
    """|ln| of the lingual over the buccal stiffest slope of the contour (H1b).

    From the first full-goal excursion of each side (maximum angle at least
    ``full_goal_fraction`` of the side's largest): the largest slope of the
    smoothed loading path over ``asymmetry_step_rad`` (:func:`stiffest_slope`).
    The fibres alone bend the contour over, so their stiffest part is the
    elastic start, about alike on both sides of "two buccal sides"; a hard
    lingual bone adds its stiffness beyond the bone angle to the lingual side
    only (the abrupt climb of Fig 5-1). The torque about the rotation centre
    carries no share of F_z, so the F_z → F_y coupling does not enter. NaN
    without a full-goal excursion on both sides.
    """
    n = _smoothing_samples(c, fce)
    sides = exc["side"].to_numpy(dtype=object)
    reach = exc["max_angle_rad"].to_numpy(dtype=float)
    k = {}
    for side in ("lingual", "buccal"):
        on = np.flatnonzero(sides == side)
        if not len(on):
            return float("nan")
        first = on[reach[on] >= fce.full_goal_fraction * reach[on].max()][0]
        row = {col: exc[col].to_numpy()[first] for col in ("t_start_s", "t_end_s",
                                                          "floor_torque_Nm")}
        k[side] = stiffest_slope(*_loading_path(c, side, row, n), fce.asymmetry_step_rad)
    if not (k["lingual"] > 0 and k["buccal"] > 0):
        return float("nan")
    return abs(math.log(k["lingual"] / k["buccal"]))


def _iterations_until_loose(exc: pd.DataFrame, ratio: float, ref: float,
                            samples: pd.DataFrame, fce: FceConfig) -> float:
    """The primitive (1-based) from which the tooth stays loose: the slope ratio of
    :func:`slope_ratio`, taken after each excursion from the estimates made by its end
    (the last ``slope_trend_estimates`` of them, evaluated after its pushes), is at or
    below ``loose_slope_ratio`` from this excursion to the last; the primitive is the
    last one begun by the excursion's end (the first, should none be). NaN when the
    tooth is not loose at the end (``ratio``, the whole recording's, above the ratio,
    or not measured), so it is measured exactly when ``loosened``. Damage does not
    heal (Sec 5-2-2): a dip of the estimates that the later ones undo is noise, which
    the first single estimate at the ratio often was."""
    nan = float("nan")
    if not (np.isfinite(ratio) and ratio <= fce.loose_slope_ratio):
        return nan
    t_h, slope, _, pushes = _history(exc, fce.slope_side)
    t_end = exc["t_end_s"].to_numpy(dtype=float)
    running = np.full(len(exc), np.nan)
    for j in range(len(exc)):
        made = np.flatnonzero(t_h <= t_end[j])
        if len(made) >= 3:
            last = made[max(0, len(made) - fce.slope_trend_estimates):]
            running[j] = _trend_end(slope[last], pushes[last], j + 1) / ref
    measured = np.flatnonzero(np.isfinite(running))
    above = measured[running[measured] > fce.loose_slope_ratio]
    later = measured[measured > above[-1]] if len(above) else measured
    # the last excursion's running ratio is ``ratio`` (every estimate is made by its end)
    j = int(later[0]) if len(later) else len(exc) - 1
    # the last primitive begun by the excursion's end (one that holds its samples)
    t = samples["t_s"].to_numpy()
    begun = samples["primitive"].to_numpy()[: np.searchsorted(t, t_end[j], side="right")]
    return float(max(0, int(begun.max(initial=-1))) + 1)


def seen_loose(observed: dict[str, Any]) -> bool | None:
    """What the experimenter's observations (:func:`observed`) say of ``loosened``: a
    tooth that came out whole was loose, whatever its slope ratio read (the last
    excursions before it came out can leave the trend of its slope above the ratio);
    one whose root or bone broke ended its trial broken, not loosened; None where they
    say nothing (the slope ratio decides). In the rig's truth, in the worlds
    ``docs/fce.md`` names, every tooth that came out whole was loose and none that
    broke was (``tests/test_fce.py`` checks two of them)."""
    if observed.get("extracted") and not observed.get("root_fracture"):
        return True
    if observed.get("root_fracture") or observed.get("bone_fracture"):
        return False
    return None


def observed(observations: dict[str, Any]) -> dict[str, bool]:
    """The experimenter's yes/no observations of a trial (absent: not seen, False)."""
    return {k: bool(observations.get(k, False)) for k in OBSERVATIONS}


def observation_problems(setup_file: str, setup_extra: dict[str, Any]) -> list[Problem]:
    """What is wrong with the ``observations`` of a lab's FCE recording (``setup.yaml``).

    Each of :data:`OBSERVATIONS` must be there as ``true`` or ``false``: an observation
    left out is not a "no" (a hypothesis on it would count the trial wrong), a string
    such as ``"no"`` is not a yes/no, and an unknown key (a misspelling) would be
    ignored.
    """
    def problem(code: str, message: str, key: str) -> Problem:
        return Problem(setup_file, code, message, column=key)

    listed = ", ".join(OBSERVATIONS)
    if "observations" not in setup_extra:
        return [problem("setup_missing_key", "the experimenter's observations are missing: "
                        f"observations: {{{', '.join(k + ': false' for k in OBSERVATIONS)}}} "
                        "with what was seen (docs/fce.md)", "observations")]
    obs = setup_extra["observations"]
    if not isinstance(obs, dict):
        return [problem("setup_invalid", f"must map each of {listed} to true or false, got "
                        f"{obs!r}", "observations")]
    found = [problem("setup_missing_key", "missing: say true or false (not seen is false)",
                     f"observations.{k}") for k in OBSERVATIONS if k not in obs]
    found += [problem("setup_invalid", f"must be true or false, got {obs[k]!r}",
                      f"observations.{k}") for k in OBSERVATIONS
              if k in obs and not isinstance(obs[k], bool)]
    found += [problem("setup_invalid", f"is not an observation (one of {listed})",
                      f"observations.{k}") for k in obs if k not in OBSERVATIONS]
    return found


def trial_measures(contour: Contour, primitives: pd.DataFrame, samples: pd.DataFrame,
                   observations: dict[str, Any], policy: FcePolicyConfig,
                   fce: FceConfig) -> dict[str, Any]:
    """Per-trial outcomes from the transform analysis of one FCE recording.

    - ``slope_ratio``: the elastic T_x–angle slope of ``fce.slope_side`` at the end
      of the recording over that of its first excursion (:func:`slope_ratio`);
      Sec 7-3: loosening is a slope decrease of the contour. The rig's damage
      lowers both sides' slopes alike; the buccal side has no hard bone, whose
      receding on a pig jaw's lingual side (Fig 5-1) would read as loosening.
    - ``loosened``: true for a tooth that came out whole, false for one whose root or
      bone broke (:func:`seen_loose`), otherwise ``slope_ratio ≤ fce.loose_slope_ratio``
      (the rig's own definition of loose, ``rig.loose_slope_fraction``); None (not
      measured) when the slope ratio is not.
    - ``iterations_until_loose``: the primitive (1-based) from which the slope ratio,
      taken after each excursion, stays at that ratio (:func:`_iterations_until_loose`),
      the last one for a tooth that came out whole with its slope ratio above it;
      measured exactly when ``loosened`` is true.
    - ``fy_trend_ratio``: |b| of the least-squares fit F_y ≈ a T_x + a' |T_x| +
      b F_z + c — the F_y that follows F_z, per N of it, once the rocking (T_x)
      and the socket's vertical reaction to it (|T_x|) are accounted for; so the
      F_y trend that F_z's trend causes is ``fy_trend_ratio`` times the F_z trend
      (Sec 7-3's criterion compares the ratio with 1/3). ``fz_trend_N`` is the
      range of the F_z trend (moving mean over one lingual–buccal cycle) and
      ``fy_trend_N = fy_trend_ratio × fz_trend_N``.
    - ``fz_residual_N``: the 95th percentile of |F_z| while rocking (Fig 8-7).
    - ``side_asymmetry``: :func:`side_asymmetry` (0 for "two buccal sides").
    - the observations (:func:`observed`).
    """
    out: dict[str, Any] = dict(observed(observations))
    nan = float("nan")
    exc = excursion_slopes(contour, fce, (fce.slope_side,))
    ratio, ref = slope_ratio(exc, fce)
    out["slope_ratio"] = ratio
    seen = seen_loose(out)
    out["loosened"] = seen if seen is not None else (
        bool(ratio <= fce.loose_slope_ratio) if np.isfinite(ratio) else None)
    out["primitives"] = float(len(primitives))
    # a tooth that came out whole without its slope ratio at the loose ratio: loose by
    # its last primitive
    by_ratio = bool(np.isfinite(ratio) and ratio <= fce.loose_slope_ratio)
    out["iterations_until_loose"] = (
        nan if not out["loosened"]
        else _iterations_until_loose(exc, ratio, ref, samples, fce) if by_ratio
        else out["primitives"])
    out["side_asymmetry"] = side_asymmetry(exc, contour, fce)
    fy = samples["fy_N"].to_numpy()
    fz = samples["fz_N"].to_numpy()
    tx = samples["tx_Nm"].to_numpy()
    t = samples["t_s"].to_numpy()
    rate = (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 else 1.0
    cycle = 2.0 * (policy.primitive_duration_s + policy.dwell_s)
    fz_trend = _moving_mean(fz, round(cycle * rate))
    out["fz_trend_N"] = float(np.ptp(fz_trend)) if len(fz) else nan
    if len(fz) > 10 and out["fz_trend_N"] > 1.0:
        X = np.column_stack([tx, np.abs(tx), fz, np.ones_like(tx)])
        coef = np.linalg.lstsq(X, fy, rcond=None)[0]
        out["fy_trend_ratio"] = float(abs(coef[2]))
        out["fy_trend_N"] = out["fy_trend_ratio"] * out["fz_trend_N"]
    else:
        out["fy_trend_ratio"] = nan
        out["fy_trend_N"] = nan
    out["fz_residual_N"] = float(np.percentile(np.abs(fz), 95)) if len(fz) else nan
    return out


def continuous_criterion(criterion, fce: FceConfig) -> tuple[str, str, float] | None:
    """The number a criterion thresholds, as (measure, op, threshold): the criterion
    itself for a number, :data:`CONTINUOUS` for a measured yes/no outcome; None for
    an observation (yes/no by nature)."""
    if criterion.measure in FLOAT_MEASURES:
        return criterion.measure, criterion.op, float(criterion.threshold)
    if criterion.measure in CONTINUOUS:
        measure, op, key = CONTINUOUS[criterion.measure]
        return measure, op, float(getattr(fce, key))
    return None


def meets(criterion, measures: dict[str, Any]) -> bool | None:
    """Whether one trial meets the hypothesis's criterion; None when the criterion's
    measure was not measured (None or NaN).

    ``iterations_until_loose`` of a tooth that did not loosen (``loosened`` false) is
    censored at its ``primitives``: it meets ``<`` or ``<=`` no threshold (it was not
    loose by any primitive it ran), and ``>`` or ``>=`` one its trial ran to (it was
    not loose by then); a threshold beyond its trial's end is not known (None)."""
    v = measures.get(criterion.measure)
    if criterion.measure == "iterations_until_loose" and measures.get("loosened") is False:
        if criterion.op in ("<", "<="):
            return False
        last = measures.get("primitives")
        if last is None or not np.isfinite(last):
            return None
        return True if OPS[criterion.op](last, criterion.threshold) else None
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return None
    if criterion.measure in BOOL_MEASURES:
        return bool(v)
    return bool(OPS[criterion.op](v, criterion.threshold))
