"""What DVC compares across revisions: flat metrics and small data series of each stage.

Each stage writes its full detail (``metrics/<stage>.json``, Parquet tables) as a
cached DVC output, and beside it, in ``<metrics_dir>/<summary>/``, a flat JSON of
its key numbers (``dvc metrics show/diff``, ``dvc exp show``) and the CSV series
its declared plots draw (``dvc plots show/diff``). Those are small, committed to
git (``cache: false``), so every commit and experiment can be compared with any
other (``docs/configuration.md``, "Metrics and plots for DVC").
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from toothpbd.io import atomic_path, write_json

Flat = dict[str, float | int | str | None]


def _num(v: Any) -> float | int | None:
    """A JSON number (None for missing or non-finite), rounded to 6 significant digits."""
    if v is None or isinstance(v, bool):
        return None if v is None else int(v)
    if isinstance(v, int | np.integer):
        return int(v)
    v = float(v)
    if not math.isfinite(v):
        return None
    return float(f"{v:.6g}")


def _get(d: Any, *keys: str) -> Any:
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def transform_summary(m: dict[str, Any]) -> Flat:
    """The key numbers of ``metrics/transform.json``: data kept and dropped, the
    correlation of Table 4-1 that names the groups, and the scores against the truth."""
    qc = m["qc"]["totals"]
    totals = m["analysis"]["totals"]
    corr = m["correlation"]["table"]
    out: Flat = {
        "dataset": m["dataset"],
        "demos": qc.get("demos"),
        "demos_excluded": totals["demos_excluded"],
        "rows_excluded": totals["rows_excluded"],
        "pose_rows_read": qc.get("pose_rows_read"),
        "rows_dropped": sum(int(qc.get(k) or 0) for k in
                            ("rows_dropped_duplicate", "rows_dropped_unaligned")),
        "values_filled": qc.get("values_filled"),
        "samples_trimmed": totals["samples_trimmed"],
        "samples_out": totals["samples_out"],
        "primitives": totals["primitives"],
        "r_fy_tx": _num(_get(corr, "fy_N", "tx_Nm")),
        "r_ox_pz": _num(_get(corr, "ox_rad", "pz_m")),
        "r_fz_ox": _num(_get(corr, "fz_N", "ox_rad")),
        "groups": len(m["correlation"]["groups"]),
    }
    scores = m.get("truth_scores") or {}
    for kind in ("boundaries", "changepoints", "cracks"):
        out[f"{kind}_f1"] = _num(_get(scores, "total", kind, "f1"))
    return {k: _num(v) if not isinstance(v, str) else v for k, v in out.items()}


def learn_summary(m: dict[str, Any]) -> Flat:
    """The key numbers of ``metrics/learn.json``: per jaw and side the policy's
    reproduction error and log-likelihood, the DMP-vs-GMR errors; the detector's
    held-out precision and recall."""
    out: Flat = {}
    for key, p in sorted(m["policy"].items()):
        out[f"policy_{key}_rmse_rad"] = _num(p.get("reproduction_rmse_rad"))
        out[f"policy_{key}_log_likelihood"] = _num(p.get("log_likelihood"))
    for key, r in sorted(m["reaction"].items()):
        out[f"reaction_{key}_initial_slope_Nm_per_rad"] = _num(
            _get(r, "rules", "initial_slope_Nm_per_rad"))
    for key, c in sorted(m["dmp_vs_gmr"].items()):
        out[f"dmp_{key}_rmse"] = _num(c.get("rmse_dmp"))
        out[f"gmr_{key}_rmse"] = _num(c.get("rmse_gmr"))
    held = _get(m, "detector", "held_out") or {}
    out["detector_precision"] = _num(held.get("precision"))
    out["detector_recall"] = _num(held.get("recall"))
    return out


def simulate_summary(m: dict[str, Any]) -> Flat:
    """The key numbers of ``metrics/simulate.json``, per jaw: how many trials removed
    the tooth, after how many primitives, tracking, overshoot, the detector (trials in
    which it fired; the share of the pushes giving way beyond the model's ultimate
    strength that it stopped, in all and in the first push it watches, after the
    bone), the largest commands."""
    out: Flat = {"n_trials": m["config"]["n_trials"]}
    for jaw in ("pig", "plastic"):
        j = m.get(jaw)
        if j is None:
            continue
        n = sum(j["stop"].values())
        out[f"{jaw}_removed_fraction"] = _num(j["stop"].get("removed", 0) / max(n, 1))
        out[f"{jaw}_primitives_until_removal"] = _num(_get(j, "primitives_until_removal",
                                                          "median"))
        out[f"{jaw}_time_until_removal_s"] = _num(j.get("time_until_removal_s"))
        out[f"{jaw}_tracking_rmse_rad"] = _num(_get(j, "tracking_rmse_rad", "median"))
        out[f"{jaw}_overshoot_fraction"] = _num(_get(j, "overshoot_fraction", "median"))
        out[f"{jaw}_detector_trials_firing"] = _num(_get(j, "detector", "trials_firing"))
        out[f"{jaw}_detector_share_of_pushes_giving_way_stopped"] = _num(
            _get(j, "detector", "share_of_pushes_giving_way_stopped"))
        first = [p for p in (_get(j, "detector", "pushes_giving_way_by_push") or [])
                 if p["watched_push"] == 1]
        out[f"{jaw}_detector_share_of_first_watched_pushes_giving_way_stopped"] = _num(
            first[0]["stopped"] / first[0]["giving_way"] if first else None)
        out[f"{jaw}_max_commanded_angle_rad"] = _num(_get(j, "limits",
                                                          "max_commanded_angle_rad"))
        out[f"{jaw}_max_commanded_fz_N"] = _num(_get(j, "limits", "max_commanded_fz_N"))
    return out


def fce_summary(m: dict[str, Any]) -> Flat:
    """The key numbers of ``metrics/fce/<h>.json``: the verdict, the test, each arm's rate.

    The arms are ``arm1`` (the control, or the only arm) and ``arm2`` (the treatment),
    their names in ``arms``, so that every hypothesis has the same keys and
    ``dvc metrics show`` lines them up; ``loose_threshold_holds``: whether a verdict on
    ``loosened`` stays with the loose ratio moved by ``fce.loose_margin`` either way.
    """
    t = m["test"]
    out: Flat = {"verdict": m["verdict"], "test": t["test"], "p_value": _num(t["p_value"]),
                 "effect": _num(t["effect"]), "effect_bound": _num(t["effect_bound"]),
                 "trials_per_arm": m["trials_per_arm"], "arms": " / ".join(m["arms"])}
    for i, rate in enumerate(t["rates"], start=1):
        out[f"arm{i}_met"] = rate["k"]
        out[f"arm{i}_analysed"] = rate["n"]
        out[f"arm{i}_rate"] = _num(rate["rate"])
    # a criterion on loosened: whether the verdict is the same with the loose ratio moved
    # by fce.loose_margin either way (None for another criterion)
    sens = m.get("loose_threshold")
    out["loose_threshold_holds"] = sens["holds"] if sens else None
    return out


def robustness_summary(s: dict[str, Any]) -> Flat:
    """The key numbers of a hypothesis's robustness maps (their ``summary.json``).

    Per mechanism ``<m>``: the rig's value and the verdict there; the bracket
    (``_low``, ``_high``) of the verdict change nearest the rig's value below it
    (``<m>_flip_below_*``) and above it (``<m>_flip_above_*``), None where the
    verdict does not change on that side over the mapped range; the number of
    changes located and of points run; the grid values the rig rejects (their
    count, and the values as text, None when there is none); for a criterion on
    ``loosened``, the grid points whose verdict stays with the loose ratio moved by
    ``fce.loose_margin`` either way (``<m>_loose_threshold_holds``) of those that say
    (``<m>_loose_threshold_points``), both None for another criterion. Beside them, the
    number of mechanisms, of 2-D maps and of FCE runs. A flip point that moves
    between two revisions shows in ``dvc metrics diff``.
    """
    out: Flat = {"hypothesis": s["hypothesis"], "mechanisms": len(s["mechanisms"]),
                 "pairs": s["pairs"], "fce_runs": s["fce_runs"]}
    for m in s["mechanisms"]:
        name = m["mechanism"]
        out[f"{name}_rig_value"] = _num(m["rig_value"])
        out[f"{name}_verdict_at_rig"] = m["verdict_at_rig_value"]
        for side in ("below", "above"):
            f = m[f"flip_{side}"]
            for end in ("low", "high"):
                out[f"{name}_flip_{side}_{end}"] = None if f is None else _num(f[end])
        out[f"{name}_flips"] = len(m["flips"])
        out[f"{name}_points"] = m["points"]
        held = m.get("loose_threshold_holds")
        out[f"{name}_loose_threshold_holds"] = None if held is None else held["k"]
        out[f"{name}_loose_threshold_points"] = None if held is None else held["n"]
        rejected = sorted(float(v) for v in m["skipped"])
        out[f"{name}_grid_rejected"] = len(rejected)
        out[f"{name}_grid_rejected_values"] = (", ".join(f"{v:.6g}" for v in rejected)
                                               if rejected else None)
    return out


def write_summary(flat: Flat, path: Path) -> Path:
    return write_json(flat, path)


def tracking_series(traces: dict[str, pd.DataFrame], trial: int = 0) -> pd.DataFrame:
    """Fig 8-1 / 8-3 as data: trial ``trial``'s reference and angle per jaw, on the
    decision clock (a jaw's columns are empty after its trial ended)."""
    cols: dict[str, pd.Series] = {}
    for jaw, tr in sorted(traces.items()):
        t = tr[tr["trial"] == trial].set_index("t_s")
        cols[f"{jaw}_reference_rad"] = t["ref"]
        cols[f"{jaw}_angle_rad"] = t["theta"]
    df = pd.DataFrame(cols).sort_index()
    df.index.name = "t_s"
    return df.reset_index()


def slope_series(by_jaw: dict[str, list[float | None]], name: str) -> pd.DataFrame:
    """The lingual slope per primitive (Fig 5-1: the slope falls as the tooth loosens),
    one column per jaw, one row per primitive."""
    n = max((len(v) for v in by_jaw.values()), default=0)
    cols: dict[str, list] = {"primitive": list(range(1, n + 1))}
    for jaw, values in sorted(by_jaw.items()):
        cols[f"{jaw}_{name}"] = [np.nan if v is None else v for v in values] \
            + [np.nan] * (n - len(values))
    return pd.DataFrame(cols)


def demo_slopes(prims: pd.DataFrame) -> dict[str, list[float | None]]:
    """Median over the demonstrations of the T_x–angle slope of the k-th lingual
    primitive of each, per jaw (the demonstrations' counterpart of the simulation's)."""
    out: dict[str, list[float | None]] = {}
    ling = prims[prims["side"] == "lingual"].sort_values(["demo_id", "t_start_s"])
    for jaw, g in ling.groupby("jaw", sort=True):
        k = g.groupby("demo_id").cumcount()
        med = g["tx_slope_Nm_per_rad"].groupby(k.to_numpy()).median()
        out[str(jaw)] = [float(v) for v in med.to_numpy()]
    return out


def rates_series(results: dict[str, dict]) -> pd.DataFrame:
    """The FCE rates as data: per hypothesis and arm, the rate and its Wilson interval."""
    rows: dict[str, list] = {"hypothesis_arm": [], "rate": [], "low": [], "high": [],
                             "verdict": []}
    for name, r in results.items():
        m = r["metrics"]
        for arm, rate in zip(m["arms"], m["test"]["rates"], strict=True):
            rows["hypothesis_arm"].append(f"{name}/{arm}")
            rows["rate"].append(rate["rate"])
            rows["low"].append(rate["low"])
            rows["high"].append(rate["high"])
            rows["verdict"].append(m["verdict"])
    return pd.DataFrame(rows)


def write_series(df: pd.DataFrame, path: Path) -> Path:
    """Write a series as CSV: 6 significant digits, an empty field for a missing value
    (small files whose diffs show what changed, not the last bits of a float)."""
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.6g", lineterminator="\n")
    return Path(path)
