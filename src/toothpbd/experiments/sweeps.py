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
    if not isinstance(m["arms"], dict) or not isinstance(m["test"]["rates"], list):
        return None, "not an FCE result (arms is not a mapping of arm to its counts)"
    return m, ""


def collect_sweep(sweep_dir: str | Path, jobs: list[list[str]] | None = None
                  ) -> tuple[pd.DataFrame, list[tuple[Path, str]]]:
    """One row per job of a ``reproduce`` multirun: its overrides, the verdict, the rates.

    Each job directory holds the ``metrics.json`` and ``overrides.yaml`` the stage
    wrote there (``docs/fce.md``, "Sweeps"). A ``metrics.json`` that is not an FCE
    result (another tool's file beside the jobs) is skipped and returned with the
    reason, never an error. An arm's ``<arm>_met`` is "met/trials the test used", with
    "of <n> trials" where the test left some out (not analysed or not measured), as the
    stage's line says.

    ``jobs``: the overrides of every job the multirun launched, in job order
    (:func:`toothpbd.config.store.sweep_jobs` reads them from its ``multirun.yaml``).
    A job of them without a result (it failed, or has not finished) gets a row with the
    verdict ``no result`` and is returned among the skipped, with the reason.

    Returns
    -------
    table : pandas.DataFrame
        One row per job, in job order.
    skipped : list of (path, reason)
    """
    root = Path(sweep_dir)
    candidates = sorted((p.parent for p in root.glob("*/metrics.json")),
                        key=lambda p: (len(p.name), p.name))
    rows: dict[str, dict[str, Any]] = {}
    skipped = []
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
        for (arm, s), rate in zip(m["arms"].items(), t["rates"], strict=True):
            trials = s.get("trials") if isinstance(s, dict) else None
            row[f"{arm}_met"] = f"{rate['k']}/{rate['n']}" + (
                f" of {trials} trials" if isinstance(trials, int) and rate["n"] < trials
                else "")
        rows[job.name] = row
    if not rows:
        raise DatasetError(f"{root} holds no job with an FCE result (a metrics.json written "
                           "by `stages/reproduce.py -m ...`; is it the directory of such a "
                           "multirun?)" + "".join(f"; skipped {p}: {r}" for p, r in skipped)
                           + _missing_note(root, jobs))
    seen = {p.parent.name for p, _ in skipped}      # a job whose file was skipped, named
    for num, overrides in enumerate(jobs or []):
        if str(num) not in rows and str(num) not in seen:
            chosen = [o.split("=", 1)[1] for o in overrides if o.startswith("hypothesis=")]
            rows[str(num)] = {"job": str(num), "overrides": " ".join(overrides),
                              "hypothesis": chosen[0] if chosen else None,
                              "verdict": "no result"}
            skipped.append((root / str(num), "no FCE result: the job failed or has not "
                            "finished (its log is the multirun's output)"))
    order = sorted(rows, key=lambda name: (len(name), name))
    return pd.DataFrame([rows[name] for name in order]), skipped


def _missing_note(root: Path, jobs: list[list[str]] | None) -> str:
    """The jobs the multirun launched, for the error of a sweep directory with no
    result."""
    if not jobs:
        return ""
    shown = "; ".join(f"{i}: {' '.join(j)}" for i, j in enumerate(jobs[:5]))
    more = f"; and {len(jobs) - 5} more" if len(jobs) > 5 else ""
    return f". Its multirun.yaml launched {len(jobs)} jobs, none with a result: {shown}{more}"
