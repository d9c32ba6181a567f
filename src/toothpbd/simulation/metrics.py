"""What the closed-loop simulation of Ch 7-1 reports: per-jaw metrics and trial tables.

From a batched :class:`~toothpbd.simulation.closed_loop.Result`: how trials stop,
tracking, overshoot, primitives until removal, the detector against the model's
ultimate strength, the bone phase, the slope per primitive, and the largest
commands against the safety limits (Fig 8-1 – 8-4).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from toothpbd.simulation.closed_loop import STOP_REASONS, STOP_REMOVED, Models, Result, bone_pushes
from toothpbd.simulation.params import SimulateConfig


def gave_way_by_push(r: Result, bone: int) -> list[dict[str, int]]:
    """Per lingual push in which the tooth gave way beyond the model's ultimate strength
    in some trial: its number, its number among the pushes the detector watches (after
    the ``bone`` pushes that meet the bone), the trials in which it gave way there and
    those in which the detector stopped it."""
    gave, stopped = r.gave_way_at_push, r.gave_way_stopped_at_push
    return [{"lingual_push": j + 1, "watched_push": j + 1 - bone,
             "giving_way": int(gave[:, j].sum()), "stopped": int(stopped[:, j].sum())}
            for j in range(gave.shape[1]) if gave[:, j].any()]


def detector_metrics(r, used: bool, bone: int) -> dict[str, Any]:
    """When the detector fired against when the model's ultimate strength was reached.

    The model's ultimate strength is the end of the demonstrated lingual range
    (beyond it the learned shape falls, Sec 5-2-1); per trial the first lingual
    crossing and the first firing, and the delay between them; over all watched
    lingual pushes, those that went beyond it and those of them the detector
    stopped before the push ended; and of those, the ones in which the tooth gave
    way beyond it (τ_env fell the detector's ``drop_fraction`` below its largest
    value in the push: a fall there was to detect) and those of them it stopped, in
    all and per push (:func:`gave_way_by_push`; ``bone``: the pushes that meet the
    bone, which the detector does not watch).
    """
    crossed = np.isfinite(r.first_ultimate_s)
    fired = np.isfinite(r.first_fired_s)
    delay = r.first_fired_s - r.first_ultimate_s
    after = crossed & fired & (delay >= 0)

    def q(v: np.ndarray) -> dict | None:
        return ({"median": float(np.median(v)), "p25": float(np.percentile(v, 25)),
                 "p75": float(np.percentile(v, 75))} if len(v) else None)

    return {
        "used": used,
        "trials_firing": int((r.detector_fired > 0).sum()),
        "firings_per_trial_median": float(np.median(r.detector_fired)),
        "trials_reaching_model_ultimate_strength": int(crossed.sum()),
        "model_ultimate_strength_time_s": q(r.first_ultimate_s[crossed]),
        "trials_firing_after_it": int(after.sum()),
        "trials_firing_before_it": int((fired & (~crossed | (delay < 0))).sum()),
        "trials_reaching_it_never_firing": int((crossed & ~fired).sum()),
        "first_firing_delay_s": q(delay[after]),
        "pushes_beyond_it": int(r.pushes_beyond.sum()),
        "pushes_beyond_it_stopped_by_the_detector": int(r.pushes_beyond_stopped.sum()),
        "share_of_pushes_beyond_it_stopped": (float(r.pushes_beyond_stopped.sum()
                                                    / r.pushes_beyond.sum())
                                              if r.pushes_beyond.sum() else None),
        "pushes_giving_way_beyond_it": int(r.pushes_gave_way.sum()),
        "pushes_giving_way_stopped_by_the_detector": int(r.pushes_gave_way_stopped.sum()),
        "share_of_pushes_giving_way_stopped": (float(r.pushes_gave_way_stopped.sum()
                                                     / r.pushes_gave_way.sum())
                                               if r.pushes_gave_way.sum() else None),
        "pushes_giving_way_by_push": gave_way_by_push(r, bone),
    }


def jaw_metrics(r: Result, models: Models, s: SimulateConfig, detector_used: bool
                ) -> dict[str, Any]:
    """The metrics of one jaw's trials (``metrics/simulate.json``, per jaw)."""
    jaw = models.jaw
    sides = {"lingual": models.lingual, "buccal": models.buccal}
    rmse = np.sqrt(r.sq_error / np.maximum(r.n_samples, 1))
    removed = r.stop == STOP_REMOVED
    return {
        "stop": {STOP_REASONS[k]: int((r.stop == k).sum()) for k in sorted(STOP_REASONS)},
        "tracking_rmse_rad": {"median": float(np.median(rmse)),
                              "p95": float(np.percentile(rmse, 95))},
        "static_error_rad": {"median": float(np.median(r.static_error)),
                             "max": float(np.max(r.static_error))},
        "overshoot_fraction": {"median": float(np.median(r.overshoot)),
                               "max": float(np.max(r.overshoot))},
        "primitives_until_removal": {
            "median": float(np.median(r.primitives[removed])) if removed.any() else None,
            "p25": float(np.percentile(r.primitives[removed], 25)) if removed.any()
            else None,
            "p75": float(np.percentile(r.primitives[removed], 75)) if removed.any()
            else None},
        "time_until_removal_s": float(np.median(r.stop_time_s[removed]))
        if removed.any() else None,
        "detector": detector_metrics(r, detector_used, bone_pushes(models, s)),
        "bone_pushes": {"used": bone_pushes(models, s),
                        "source": "config" if s.pig_bone_pushes is not None else
                        "learned" if jaw == "pig" else "no bone (plastic jaw)"},
        "initial_lingual_slope_Nm_per_rad": sides["lingual"].initial_slope,
        "removal_slope_Nm_per_rad": sides["lingual"].removal_slope,
        "final_lingual_slope_Nm_per_rad": {"median": float(np.median(r.final_slope))},
        "lingual_slope_per_primitive_Nm_per_rad": {
            "median_over_trials": [float(np.nanmedian(col)) if np.isfinite(col).any()
                                   else None for col in r.slope_per_primitive.T],
            "trial_0": [None if np.isnan(v) else float(v)
                        for v in r.slope_per_primitive[0]]},
        "ultimate_strength_of_model": {
            "lingual_angle_fraction_of_range": float(
                np.linspace(0, 1, len(sides["lingual"].reaction))[
                    int(np.argmax(sides["lingual"].reaction))])},
        "limits": {
            "max_commanded_angle_rad": float(r.max_ref.max()),
            "angle_limit_rad": s.max_angle_rad,
            "max_commanded_velocity_rad_s": float(r.max_ref_rate.max()),
            "velocity_limit_rad_s": s.max_velocity_rad_s,
            "max_commanded_fz_N": float(r.max_fz.max()), "fz_limit_N": s.max_fz_N,
        },
    }


def trials_table(r: Result, scale: np.ndarray, s: SimulateConfig) -> pd.DataFrame:
    """One row per trial: how it stopped, tracking, the largest commands."""
    rmse = np.sqrt(r.sq_error / np.maximum(r.n_samples, 1))
    return pd.DataFrame({
        "trial": np.arange(s.n_trials), "slope_scale": scale,
        "stop": [STOP_REASONS[int(k)] for k in r.stop], "stop_time_s": r.stop_time_s,
        "primitives": r.primitives, "detector_firings": r.detector_fired,
        "tracking_rmse_rad": rmse, "static_error_rad": r.static_error,
        "overshoot_fraction": r.overshoot, "final_lingual_slope": r.final_slope,
        "max_ref_rad": r.max_ref, "max_ref_rate_rad_s": r.max_ref_rate,
        "max_fz_N": r.max_fz})


def traces_table(r: Result) -> pd.DataFrame:
    """The kept trials at the decision rate, one row per trial and time."""
    tr = r.traces
    n_keep = tr["theta"].shape[1]
    return pd.DataFrame({
        "trial": np.repeat(np.arange(n_keep), len(tr["t"])),
        "t_s": np.tile(tr["t"], n_keep),
        **{f"{k}": tr[k].T.ravel() for k in ("theta", "ref", "torque", "fz", "side",
                                              "fired")}})
