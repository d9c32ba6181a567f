"""Sweeps over FCE settings: one table from the jobs of a ``reproduce`` multirun."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from toothpbd.errors import DatasetError

#: the keys of an FCE result (``metrics.json`` of a ``reproduce`` job) that the table reads
RESULT_KEYS = ("hypothesis", "verdict", "test", "arms")


def _result(path: Path) -> tuple[dict[str, Any] | None, str]:
    """The FCE result in ``path``, or None and why it is not one."""
    try:
        m = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, f"not readable as JSON ({exc})"
    if not isinstance(m, dict):
        return None, "not an FCE result (not a JSON object)"
    missing = [k for k in RESULT_KEYS if k not in m]
    if missing or not isinstance(m["test"], dict) or "rates" not in m["test"]:
        return None, f"not an FCE result (no {', '.join(missing) or 'test.rates'})"
    return m, ""


def collect_sweep(sweep_dir: str | Path) -> tuple[pd.DataFrame, list[tuple[Path, str]]]:
    """One row per job of a ``reproduce`` multirun: its overrides, the verdict, the rates.

    Each job directory holds the ``metrics.json`` and ``overrides.yaml`` the stage
    wrote there (``docs/fce.md``, "Sweeps"). A ``metrics.json`` that is not an FCE
    result (another tool's file beside the jobs) is skipped and returned with the
    reason, never an error.

    Returns
    -------
    table : pandas.DataFrame
        One row per job, in job order.
    skipped : list of (path, reason)
    """
    root = Path(sweep_dir)
    candidates = sorted((p.parent for p in root.glob("*/metrics.json")),
                        key=lambda p: (len(p.name), p.name))
    rows, skipped = [], []
    for job in candidates:
        m, reason = _result(job / "metrics.json")
        if m is None:
            skipped.append((job / "metrics.json", reason))
            continue
        ov = job / "overrides.yaml"
        overrides = (yaml.safe_load(ov.read_text()) or {}).get("overrides", []) \
            if ov.exists() else []
        t = m["test"]
        row: dict[str, Any] = {"job": job.name, "overrides": " ".join(overrides),
                               "hypothesis": m["hypothesis"], "verdict": m["verdict"],
                               "test": t.get("test"), "p_value": t.get("p_value"),
                               "effect": t.get("effect")}
        for arm, rate in zip(m["arms"], t["rates"], strict=True):
            row[f"{arm}_met"] = f"{rate['k']}/{rate['n']}"
        rows.append(row)
    if not rows:
        raise DatasetError(f"{root} holds no job with an FCE result (a metrics.json written "
                           "by `stages/reproduce.py -m ...`; is it the directory of such a "
                           "multirun?)" + "".join(f"; skipped {p}: {r}" for p, r in skipped))
    return pd.DataFrame(rows), skipped
