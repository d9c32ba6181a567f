"""Sweeps over FCE settings: one table from the jobs of a ``reproduce`` multirun."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from toothpbd.errors import DatasetError


def collect_sweep(sweep_dir: str | Path) -> pd.DataFrame:
    """One row per job of a ``reproduce`` multirun: its overrides, the verdict, the rates.

    Each job directory holds the ``metrics.json`` and ``overrides.yaml`` the stage
    wrote there (``docs/fce.md``, "Sweeps").
    """
    root = Path(sweep_dir)
    jobs = sorted((p.parent for p in root.glob("*/metrics.json")),
                  key=lambda p: (len(p.name), p.name))
    if not jobs:
        raise DatasetError(f"{root} holds no job with a metrics.json (is it the directory "
                           "of a `stages/reproduce.py -m ...` multirun?)")
    rows = []
    for job in jobs:
        m = json.loads((job / "metrics.json").read_text())
        ov = job / "overrides.yaml"
        overrides = (yaml.safe_load(ov.read_text()) or {}).get("overrides", []) \
            if ov.exists() else []
        row: dict[str, Any] = {"job": job.name, "overrides": " ".join(overrides),
                               "hypothesis": m["hypothesis"], "verdict": m["verdict"],
                               "test": m["test"]["test"], "p_value": m["test"]["p_value"],
                               "effect": m["test"]["effect"]}
        for arm, rate in zip(m["arms"], m["test"]["rates"], strict=True):
            row[f"{arm}_met"] = f"{rate['k']}/{rate['n']}"
        rows.append(row)
    return pd.DataFrame(rows)

