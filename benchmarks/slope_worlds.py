"""The slope ratio against the truth in rig worlds it was not tuned on (``docs/fce.md``).

H3 (plastic jaw) and H7 (pig jaw), ``--trials`` per arm, with the shipped policies
(``models/``, from ``dvc repro``), in the default world, in each world of
``tests/slope_worlds.py`` (which ``tests/test_fce.py`` runs with the tests' small
policy) and far outside them (``rig.plastic_damage_rate`` 125 times the rig's): per
arm, the median of ``slope_ratio`` minus the truth sidecar's final slope fraction,
its range over the teeth and the teeth not measured. Writes
``benchmarks/results/slope_worlds.json`` (one row per arm) and ``slope_worlds.md``
(the table). Not part of ``make bench`` (about a minute on the 2 shared cores).

Run with::

    .venv/bin/python benchmarks/slope_worlds.py [--trials 20]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from slope_worlds import HYPOTHESES, UNTUNED_WORLDS, slope_errors  # noqa: E402
from toothpbd.io import write_json, write_text  # noqa: E402

OUT = REPO / "benchmarks" / "results"
WORLDS = {"default": (), **UNTUNED_WORLDS,
          "plastic damage x125": ("rig.plastic_damage_rate=50",)}


def table(rows: list[dict]) -> str:
    lines = ["| world | hypothesis | arm | median error | teeth: min / max error | "
             "not measured |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['world']} | {r['hypothesis']} | {r['arm']} | "
                     f"{r['median_error']:+.3f} | {r['min_error']:+.3f} / "
                     f"{r['max_error']:+.3f} | {r['not_measured']} of {r['trials']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=20, help="trials per arm")
    parser.add_argument("--models", type=Path, default=REPO / "models", help="policies")
    parser.add_argument("--out", type=Path, default=OUT, help="output directory")
    args = parser.parse_args(argv)
    if not (args.models / "policy_pig_buccal.npz").exists():
        print(f"slope worlds: no policies in {args.models} (run `make repro` first)")
        return 1
    t0 = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for world, overrides in WORLDS.items():
            for hyp in HYPOTHESES:
                raw = Path(tmp) / f"{hyp}_{len(rows)}"
                raw.mkdir()
                for arm, err in slope_errors(hyp, overrides, args.trials, args.models,
                                             raw).items():
                    rows.append({"world": world, "overrides": " ".join(overrides),
                                 "hypothesis": hyp, "arm": arm, "trials": len(err),
                                 "median_error": float(err.median()),
                                 "min_error": float(err.min()), "max_error": float(err.max()),
                                 "abs_errors": [round(float(e), 6)
                                                for e in err.abs().dropna().sort_values()],
                                 "not_measured": int(err.isna().sum())})
                    print(table(rows[-1:]).splitlines()[-1], flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(rows, args.out / "slope_worlds.json")
    write_text(table(rows), args.out / "slope_worlds.md")
    untuned = [r for r in rows if r["world"] in UNTUNED_WORLDS]
    close = sum(abs(r["median_error"]) <= 0.02 for r in untuned)
    # one tooth's error, over every tooth of the untuned worlds: the band around the loose
    # ratio in which a slope ratio does not decide a tooth firmly (fce.loose_margin)
    errors = np.sort(np.concatenate([r["abs_errors"] for r in untuned]))
    q50, q75, q90 = (float(np.quantile(errors, q)) for q in (0.5, 0.75, 0.9))
    print(f"{len(rows)} arms in {time.perf_counter() - t0:.0f} s (2 cores); in the worlds "
          f"not tuned on, {close} of {len(untuned)} arms within ±0.02; one tooth's |error| "
          f"over their {len(errors)} teeth: median {q50:.3f}, 75 % {q75:.3f}, 90 % "
          f"{q90:.3f} -> {args.out}/slope_worlds.{{json,md}}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
