"""The analysis of Ch 4: from aligned recordings to clean, segmented data.

Per demonstration (:func:`analyse_demo`): tooth frame (Eq (4-1)–(4-5)) →
uniform resampling → low-pass filter (Eq (4-7)) → trimming by sliding-window
correlation (Sec 4-1-5) → angle re-zeroed at the first kept sample →
velocity/acceleration (Eq (4-6)) → primitives at direction changes (Sec 4-3)
→ rotation centre per primitive by the circle fit (App B) and the torque
moved there → the primitive table → change points (Eq (4-11), Alg 1) → cracks
on the unfiltered F_y (Fig 4-7).

Per dataset (:func:`analyse_dataset`): the correlation table (Table 4-1) and
its groups, and the control-variable scores and choice (Sec 4-2, 6-1-2,
:mod:`toothpbd.analysis.control_vars`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from toothpbd.analysis.frames import fit_circle, rocking_angles, to_tooth_frame, transport_torque
from toothpbd.analysis.preprocess import (
    correlation_groups,
    derivative,
    lowpass,
    resample,
    trim_by_correlation,
)
from toothpbd.analysis.segment import (
    ChangePoints,
    change_points,
    detect_cracks,
    segment_primitives,
)
from toothpbd.config import TransformConfig
from toothpbd.data.recording import Setup
from toothpbd.errors import Problem, RecordingError

VARIABLES: tuple[str, ...] = ("ox_rad", "oy_rad", "oz_rad", "px_m", "py_m", "pz_m",
                              "fx_N", "fy_N", "fz_N", "tx_Nm", "ty_Nm", "tz_Nm")
KINDS: dict[str, str] = {
    "ox_rad": "orientation", "oy_rad": "orientation", "oz_rad": "orientation",
    "px_m": "position", "py_m": "position", "pz_m": "position",
    "fx_N": "force", "fy_N": "force", "fz_N": "force",
    "tx_Nm": "torque", "ty_Nm": "torque", "tz_Nm": "torque",
}
SAMPLE_COLUMNS: tuple[str, ...] = ("demo_id", "t_s", *VARIABLES, "ox_vel_rad_s",
                                   "ox_acc_rad_s2", "fy_raw_N", "primitive")
PRIMITIVE_COLUMNS: tuple[str, ...] = (
    "demo_id", "jaw", "tooth", "index", "side", "direction", "t_start_s", "t_end_s",
    "goal_rad", "start_rad", "peak_torque_Nm", "peak_fy_N", "fy_slope_N_per_rad",
    "tx_slope_Nm_per_rad", "duration_s", "mean_speed_rad_s", "peak_speed_rad_s",
    "centre_y_m", "centre_z_m", "radius_m")


@dataclass
class DemoAnalysis:
    """Everything the analysis found in one demonstration."""

    demo_id: str
    jaw: str
    tooth: str
    samples: pd.DataFrame
    primitives: pd.DataFrame
    changepoints: pd.DataFrame
    cracks: np.ndarray
    qc: dict
    raw: dict = field(default_factory=dict)


def _bad(demo_id: str, code: str, message: str) -> RecordingError:
    return RecordingError([Problem(demo_id, code, message)])


def _tooth_frame_table(samples: pd.DataFrame, setup: Setup) -> tuple[np.ndarray, np.ndarray]:
    """Time and the 12 tooth-frame variables (torque about the target tooth), unfiltered."""
    tf = to_tooth_frame(samples, setup)
    o = rocking_angles(tf.rotation)
    values = np.column_stack([o, tf.position, tf.force, tf.torque])
    return samples["t_s"].to_numpy(), values


def prim_span(prims, n: int) -> np.ndarray:
    """Mask of the samples from the first primitive's start to the last one's end."""
    m = np.zeros(n, dtype=bool)
    m[prims[0].start:prims[-1].end] = True
    return m


def _robust_circle(u: np.ndarray, v: np.ndarray, mask: np.ndarray,
                   start: tuple[np.ndarray, float]) -> tuple[np.ndarray, float]:
    """App B circle fit on the masked samples close to the ``start`` circle, refitted twice.

    ``start`` is the median of the per-primitive fits, which a remnant of the
    approach or the retreat cannot move; samples more than 3 MADs (at least
    2 mm) off the current circle are left out of the next fit.
    """
    u, v = u[mask], v[mask]
    centre, radius = start
    for _ in range(3):
        resid = np.hypot(u - centre[0], v - centre[1]) - radius
        mad = 1.4826 * float(np.median(np.abs(resid - np.median(resid))))
        ok = np.abs(resid - np.median(resid)) <= max(3.0 * mad, 0.002)
        if ok.sum() < 10:
            break
        centre, radius = fit_circle(u[ok], v[ok])
    return centre, radius


def _slope(x: np.ndarray, y: np.ndarray) -> float:
    if len(x) < 3 or np.ptp(x) == 0:
        return float("nan")
    return float(np.polyfit(x, y, 1)[0])


def movement_change_points(angle: np.ndarray, n_primitives: int, cfg: TransformConfig
                           ) -> ChangePoints:
    """Alg 1 on the filtered angle with the configured sparse condition and splits.

    The sparse condition is ``changepoint_min_distance_s`` on the resampled grid
    (at least one sample); ``changepoint_splits_per_primitive`` sets the passes.
    """
    min_distance = max(1, int(cfg.changepoint_min_distance_s * cfg.resample_hz))
    return change_points(angle, n_primitives, min_distance,
                         cfg.changepoint_splits_per_primitive)


def analyse_demo(demo_id: str, samples: pd.DataFrame, setup: Setup, cfg: TransformConfig
                 ) -> DemoAnalysis:
    """Run the per-demonstration analysis of Ch 4 on aligned samples of one demonstration.

    Raises
    ------
    RecordingError
        A demonstration without rocking, with fewer than ``min_primitives``
        primitives, with a constant channel, or that trimming would cut by more
        than ``max_trim_fraction``; the message names the demonstration.
    """
    t_raw, raw = _tooth_frame_table(samples, setup)
    for j, name in enumerate(VARIABLES):
        if np.ptp(raw[:, j]) == 0.0:
            raise _bad(demo_id, "constant_channel",
                       f"channel {name} is constant ({raw[0, j]:g}) over the whole recording")
    dt = 1.0 / cfg.resample_hz
    t, v = resample(t_raw, raw, cfg.resample_hz)
    filt = lowpass(v, cfg.filter_tau_s, dt, zero_phase=cfg.filter_mode == "zero_phase")
    untrimmed = filt.copy()
    fy_raw = v[:, VARIABLES.index("fy_N")]

    # Trimming (Sec 4-1-5): the rotation against every position it moves with
    # (|r| ≥ 0.5 overall); a window is kept only where all of them hold.
    ox = filt[:, 0]
    pos = filt[:, 3:6]
    r_pos = np.array([abs(np.corrcoef(ox, pos[:, k])[0, 1]) for k in range(3)])
    partners = [int(k) for k in np.flatnonzero(r_pos >= 0.5)] or [int(np.argmax(r_pos))]
    # The overall coefficient is recomputed on what is kept until the cut settles:
    # the approach and retreat themselves lower the first one.
    window = max(3, round(cfg.trim_window_s * cfg.resample_hz))
    first, last = 0, len(t)
    for _ in range(cfg.trim_iterations):
        f_new, l_new = first, last
        for k in partners:
            overall_k = abs(np.corrcoef(ox[first:last], pos[first:last, k])[0, 1])
            f_k, l_k, _ = trim_by_correlation(ox[first:last], pos[first:last, k], window,
                                              float(overall_k))
            f_new, l_new = max(f_new, first + f_k), min(l_new, first + l_k)
        if (f_new, l_new) == (first, last) or l_new - f_new < window:
            break
        first, last = f_new, l_new
    n = len(t)
    kept = last - first
    trimmed = n - kept
    if kept <= 0 or trimmed > cfg.max_trim_fraction * n:
        raise _bad(demo_id, "over_trimmed",
                   f"trimming would drop {trimmed} of {n} samples ({trimmed / n:.0%}), more "
                   f"than transform.max_trim_fraction={cfg.max_trim_fraction:g}")
    sl = slice(first, last)
    t, filt, fy_raw, unfilt = t[sl], filt[sl].copy(), fy_raw[sl], v[sl]
    # θ = 0 where the tooth is unloaded: the median angle of the samples whose
    # torque and F_y are within 5 % of their extremes of zero (the rest position)
    tx_t, fy_t = np.abs(filt[:, 9]), np.abs(filt[:, 7])
    rest = (tx_t < 0.05 * tx_t.max()) & (fy_t < 0.05 * fy_t.max())
    theta_rest = float(np.median(filt[rest, 0])) if rest.sum() >= 5 else float(filt[0, 0])
    filt[:, 0] -= theta_rest
    ox = filt[:, 0]
    vel = derivative(ox, dt, cfg.derivative)
    acc = derivative(vel, dt, cfg.derivative)
    if np.ptp(ox) < 2 * cfg.min_primitive_amplitude_rad:
        raise _bad(demo_id, "no_rocking",
                   f"the angle O_x varies by only {np.ptp(ox):.3g} rad after trimming: no "
                   "rocking movement")

    prims = segment_primitives(ox, vel, cfg.min_speed_rad_per_s,
                               cfg.min_primitive_amplitude_rad)
    if len(prims) < cfg.min_primitives:
        raise _bad(demo_id, "too_few_primitives",
                   f"found {len(prims)} primitive(s), at least "
                   f"transform.min_primitives={cfg.min_primitives} are needed")

    # Rotation centre (App B, on the unfiltered positions): fitted per primitive (the
    # shifts of Fig 3-3, in the table) and over all moving samples together; the
    # torque is moved to the latter, since one primitive's arc (~0.5 rad) leaves its
    # centre uncertain by millimetres.
    prim_index = np.full(len(t), -1, dtype=np.int64)
    rows = []
    fits = [fit_circle(unfilt[p.start:p.end, 4], unfilt[p.start:p.end, 5]) for p in prims]
    start = (np.median([f[0] for f in fits], axis=0), float(np.median([f[1] for f in fits])))
    moving = prim_span(prims, len(t)) & (np.abs(vel) > cfg.min_speed_rad_per_s)
    c_all, r_all = _robust_circle(unfilt[:, 4], unfilt[:, 5], moving, start)
    tq = transport_torque(filt[:, 9:12], filt[:, 6:9], np.array([0.0, *c_all]))
    for i, p in enumerate(prims):
        m = slice(p.start, p.end)
        prim_index[m] = i
        c, radius = fits[i]
        a = ox[m]
        goal = float(a.max() if p.direction > 0 else a.min())
        side = "lingual" if goal > 0 else "buccal"
        s = 1.0 if side == "lingual" else -1.0
        outward = (s * a > 0.2 * abs(goal)) & (s * a < 0.8 * abs(goal)) \
            & (s * vel[m] > 0)
        moving = np.abs(vel[m]) > cfg.min_speed_rad_per_s
        goal_side = s * a > 0
        rows.append({
            "demo_id": demo_id, "jaw": setup.jaw, "tooth": setup.tooth, "index": i,
            "side": side, "direction": p.direction,
            "t_start_s": float(t[p.start]), "t_end_s": float(t[p.end - 1]),
            "goal_rad": goal, "start_rad": float(a[0]),
            "peak_torque_Nm": float(np.max(np.abs(tq[m, 0][goal_side]))) if goal_side.any()
            else 0.0,
            "peak_fy_N": float(np.max(np.abs(filt[m, 7][goal_side]))) if goal_side.any()
            else 0.0,
            "fy_slope_N_per_rad": _slope(a[outward], filt[m, 7][outward]),
            "tx_slope_Nm_per_rad": _slope(a[outward], tq[m, 0][outward]),
            "duration_s": float(t[p.end - 1] - t[p.start]),
            "mean_speed_rad_s": float(np.mean(np.abs(vel[m][moving]))) if moving.any() else 0.0,
            "peak_speed_rad_s": float(np.max(np.abs(vel[m]))),
            "centre_y_m": float(c[0]), "centre_z_m": float(c[1]), "radius_m": radius,
        })
    filt[:, 9:12] = tq
    primitives = pd.DataFrame(rows, columns=list(PRIMITIVE_COLUMNS))

    # Change points (Alg 1) on the filtered angle; cracks on the unfiltered F_y.
    cp = movement_change_points(ox, len(prims), cfg)
    cp_prim = prim_index[cp.points]
    changepoints = pd.DataFrame({
        "demo_id": demo_id,
        "kind": "movement",
        "t_s": t[cp.points],
        "primitive": cp_prim,
        "score": cp.scores[np.isin(cp.candidates, cp.points)],
    })
    # Cracks on the unfiltered F_y at the recorded rate, inside the kept window.
    in_window = (t_raw >= t[0]) & (t_raw <= t[-1])
    tr = t_raw[in_window]
    fy_rec = raw[in_window, VARIABLES.index("fy_N")]
    ox_rec = np.interp(tr, t, ox)
    vel_rec = np.interp(tr, t, vel)
    moving_out = (np.sign(vel_rec) == np.sign(ox_rec)) & (np.abs(vel_rec)
                                                          > cfg.min_speed_rad_per_s)
    crack_idx = detect_cracks(tr, fy_rec, moving_out, cfg.crack_threshold,
                              cfg.crack_min_separation_s)
    t_crack = tr[crack_idx]
    crack_prim = prim_index[np.clip(np.searchsorted(t, t_crack), 0, len(t) - 1)]
    cracks = pd.DataFrame({"demo_id": demo_id, "kind": "crack", "t_s": t_crack,
                           "primitive": crack_prim, "score": np.full(len(crack_idx), np.nan)})
    changepoints = pd.concat([changepoints, cracks], ignore_index=True)

    out = pd.DataFrame(filt, columns=list(VARIABLES))
    out.insert(0, "t_s", t)
    out.insert(0, "demo_id", demo_id)
    out["ox_vel_rad_s"] = vel
    out["ox_acc_rad_s2"] = acc
    out["fy_raw_N"] = fy_raw
    out["primitive"] = prim_index
    qc = {
        "samples_resampled": n,
        "samples_trimmed_start": first,
        "samples_trimmed_end": n - last,
        "samples_trimmed": trimmed,
        "samples_out": kept,
        "trim_partners": [VARIABLES[3 + k] for k in partners],
        "rest_angle_rad": theta_rest,
        "trim_overall_r": [float(r_pos[k]) for k in partners],
        "primitives": len(prims),
        "changepoint_passes": cp.passes,
        "changepoint_candidates": len(cp.candidates),
        "changepoints": len(cp.points),
        "cracks": len(crack_idx),
        "rotation_centre": {"centre_y_m": float(c_all[0]), "centre_z_m": float(c_all[1]),
                            "radius_m": r_all},
        "rotation_centres_per_primitive": [
            {"index": r["index"], "centre_y_m": r["centre_y_m"], "centre_z_m": r["centre_z_m"],
             "radius_m": r["radius_m"]} for r in rows],
    }
    return DemoAnalysis(demo_id, setup.jaw, setup.tooth, out[list(SAMPLE_COLUMNS)], primitives,
                        changepoints, t_crack, qc,
                        raw={"t": t_raw, "values": raw, "trim": (t[0], t[-1]),
                             "filtered_untrimmed": untrimmed})


def correlation_table(frames: list[np.ndarray]) -> np.ndarray:
    """Table 4-1 over several demonstrations: Fisher-z average of per-demonstration r.

    Averaging in z = artanh(r) (then tanh back) keeps demonstrations with
    different offsets from diluting the correlation, which pooling the samples
    would do.
    """
    zs = []
    for values in frames:
        r = np.corrcoef(values, rowvar=False)
        zs.append(np.arctanh(np.clip(r, -0.999999, 0.999999)))
    return np.tanh(np.mean(zs, axis=0))


def select_features(frames: list[np.ndarray], cfg: TransformConfig) -> dict:
    """Feature selection (Sec 4-1-4, rule 1 of Sec 4-2): small variables, groups, representatives.

    Parameters
    ----------
    frames : list of ndarray, shape (n_i, 12)
        Filtered, untrimmed tooth-frame variables of each demonstration, in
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


def _profile(values: np.ndarray, n: int = 50) -> np.ndarray:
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
            entry["angle"].append(_profile(sign * s["ox_rad"].to_numpy()[m]))
            entry["torque"].append(_profile(sign * s["tx_Nm"].to_numpy()[m]))
    fz_stats = {}
    fi = VARIABLES.index("fz_N")
    force_idx = [VARIABLES.index(v) for v in ("fx_N", "fy_N", "fz_N")]
    for jaw in sorted({d.jaw for d in demos}):
        ds = [d for d in demos if d.jaw == jaw]
        rs = [np.corrcoef(d.samples["ox_rad"], d.samples["fz_N"])[0, 1] for d in ds]
        stds = np.median([np.std(d.samples[["fx_N", "fy_N", "fz_N"]].to_numpy(), axis=0)
                          for d in ds], axis=0)
        fz_stats[jaw] = {"relative_std": float(stds[force_idx.index(fi)] / stds.max()),
                         "r_with_angle": float(np.tanh(np.mean(np.arctanh(np.clip(
                             rs, -0.999999, 0.999999)))))}
    control = choose_control_variables(prims, profiles, fz_stats, cfg)
    qc = {d.demo_id: d.qc for d in demos}
    return DatasetAnalysis(
        samples=pd.concat([d.samples for d in demos], ignore_index=True),
        primitives=prims,
        changepoints=pd.concat([d.changepoints for d in demos], ignore_index=True),
        features=features, control=control, qc=qc, excluded=excluded, demos=demos)


def _match(detected: np.ndarray, truth: np.ndarray, tol: float) -> tuple[int, int, int]:
    """Greedy one-to-one matching within ``tol``: (hits, false alarms, misses)."""
    used = np.zeros(len(truth), dtype=bool)
    hits = 0
    for x in np.sort(detected):
        if len(truth) == 0:
            break
        d = np.abs(truth - x)
        d[used] = np.inf
        j = int(np.argmin(d))
        if d[j] <= tol:
            used[j] = True
            hits += 1
    return hits, len(detected) - hits, len(truth) - hits


def _f1(hits: int, fa: int, miss: int) -> dict:
    precision = hits / (hits + fa) if hits + fa else float("nan")
    recall = hits / (hits + miss) if hits + miss else float("nan")
    f1 = 2 * hits / (2 * hits + fa + miss) if hits + fa + miss else float("nan")
    return {"hits": hits, "false_alarms": fa, "misses": miss, "precision": precision,
            "recall": recall, "f1": f1}


def score_against_truth(result: DatasetAnalysis, truths: dict[str, dict],
                        cfg: TransformConfig) -> dict:
    """F1 of primitive boundaries and change points, crack hits and false alarms.

    Only the demonstrations with a truth sidecar of the rig are scored; times compared on
    the pose clock within the configured tolerances. The truth change points
    are the demonstrator's slow-down onsets (Fig 4-6).
    """
    totals = {"boundaries": [0, 0, 0], "changepoints": [0, 0, 0], "cracks": [0, 0, 0]}
    per_demo = {}
    for d in result.demos:
        truth = truths.get(d.demo_id)
        if truth is None or truth.get("generator") != "rig":
            continue
        t0, t1 = d.samples["t_s"].iloc[0], d.samples["t_s"].iloc[-1]
        tb = np.array([p["t_start_s"] for p in truth["primitives"]])
        tc = np.array([p["change_point_s"] for p in truth["primitives"]
                       if p["change_point_s"] is not None])
        tk = np.array([e["t_s"] for e in truth["events"].get("crack", [])])
        tk = tk[(tk >= t0) & (tk <= t1)]
        cp = d.changepoints
        found = {
            "boundaries": _match(d.primitives["t_start_s"].to_numpy(), tb,
                                 cfg.boundary_tolerance_s),
            "changepoints": _match(cp.loc[cp["kind"] == "movement", "t_s"].to_numpy(), tc,
                                   cfg.changepoint_tolerance_s),
            "cracks": _match(cp.loc[cp["kind"] == "crack", "t_s"].to_numpy(), tk,
                             cfg.crack_tolerance_s),
        }
        per_demo[d.demo_id] = {k: _f1(*v) for k, v in found.items()}
        per_demo[d.demo_id]["trim_error_s"] = {
            "start": float(t0 - truth["demonstrator"]["rock_start_s"]),
            "end": float(t1 - truth["demonstrator"]["rock_end_s"])}
        for k, v in found.items():
            totals[k] = [a + b for a, b in zip(totals[k], v, strict=True)]
    return {"demos_scored": len(per_demo),
            "tolerance_s": {"boundaries": cfg.boundary_tolerance_s,
                            "changepoints": cfg.changepoint_tolerance_s,
                            "cracks": cfg.crack_tolerance_s},
            "total": {k: _f1(*v) for k, v in totals.items()}, "demos": per_demo}
