"""``iterations_until_loose`` against the truth in rig worlds it was not chosen on
(``docs/fce.md``).

H3 (plastic jaw), H5 (constant F_z) and H7 (pig jaw), ``--trials`` per arm, with the
shipped policies (``models/``, from ``dvc repro``), in the default world and in each
world of ``tests/slope_worlds.py`` (``LOOSE_WORLDS``: those ``tests/test_fce.py`` checks
with the tests' small policy, and the other worlds of ``UNTUNED_WORLDS``). Per world
and hypothesis, and over the untuned worlds together (per hypothesis and all): the
teeth the measure calls loose (``loosened``) against the rig's ``loose`` event in each
truth sidecar, as true and false positives and misses, F1, and, where both say loose,
the share whose primitive is within one of the truth's; and over every world, of the
teeth that came out whole and those whose root or bone broke, how many are
``loosened`` and how many the rig made loose, with two worlds of each beside those
the reading of the observations was chosen on (``OUT_OR_BROKEN``). Writes
``benchmarks/results/loose_worlds.json`` and ``loose_worlds.md``. Not part of
``make bench`` (about 80 s on the 2 shared cores).

Run with::

    .venv/bin/python benchmarks/loose_worlds.py [--trials 20]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from slope_worlds import (  # noqa: E402
    LOOSE_HYPOTHESES,
    LOOSE_WORLDS,
    UNTUNED_WORLDS,
    loose_primitives,
    loose_scores,
)
from toothpbd.io import write_json, write_text  # noqa: E402

OUT = REPO / "benchmarks" / "results"
#: worlds where teeth come out early or break at the root, other than those ``loosened``'s
#: reading of the observations was chosen on (seed 3, the pig's lingual ultimate torque
#: halved with seed 5, the root's fracture torque at 4.25 Nm, the damage rates doubled)
OUT_OR_BROKEN = {
    "pig lingual ultimate x0.5, seed 7": ("rig.pig_lingual.ultimate_torque_Nm=1.6", "seed=7"),
    "root fracture torque 4.5 Nm, seed 8": ("rig.root_fracture_torque_Nm=4.5", "seed=8"),
}
WORLDS = {"default": (), **LOOSE_WORLDS,
          **{w: o for w, o in UNTUNED_WORLDS.items() if w not in LOOSE_WORLDS},
          **OUT_OR_BROKEN}


def table(rows: list[dict]) -> str:
    lines = ["| world | hypothesis | teeth | truly loose | called loose (wrongly) | missed | "
             "F1 | primitive within one |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "came_out_whole" in r:
            lines.append(f"\nTeeth that came out whole: {r['came_out_whole']}, loosened "
                         f"{r['came_out_whole_loosened']}, truly loose "
                         f"{r['came_out_whole_truly_loose']}. Teeth whose root or bone "
                         f"broke: {r['broke']}, not loosened {r['broke_not_loosened']}, "
                         f"truly loose {r['broke_truly_loose']}.")
            continue
        lines.append(f"| {r['world']} | {r['hypothesis']} | {r['teeth']} | "
                     f"{r['truly_loose']} | {r['true_positives'] + r['false_positives']} "
                     f"({r['false_positives']}) | {r['missed']} | {r['f1']:.2f} | "
                     f"{r['within_one']:.0%} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=20, help="trials per arm")
    parser.add_argument("--models", type=Path, default=REPO / "models", help="policies")
    parser.add_argument("--out", type=Path, default=OUT, help="output directory")
    args = parser.parse_args(argv)
    if not (args.models / "policy_pig_buccal.npz").exists():
        print(f"loose worlds: no policies in {args.models} (run `make repro` first)")
        return 1
    t0 = time.perf_counter()
    rows, parts = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for world, overrides in WORLDS.items():
            for hyp in LOOSE_HYPOTHESES:
                raw = Path(tmp) / f"{hyp}_{len(rows)}"
                raw.mkdir()
                d = loose_primitives(hyp, overrides, args.trials, args.models, raw)
                parts[world, hyp] = d
                rows.append({"world": world, "overrides": " ".join(overrides),
                             "hypothesis": hyp, **loose_scores(d)})
                print(table(rows[-1:]).splitlines()[-1], flush=True)
    untuned = UNTUNED_WORLDS.keys() | LOOSE_WORLDS.keys()
    for name, worlds in (("checked by the test", LOOSE_WORLDS), ("all untuned", untuned)):
        for hyp in (*LOOSE_HYPOTHESES, "all"):
            d = pd.concat([v for (w, h), v in parts.items()
                           if w in worlds and hyp in (h, "all")], ignore_index=True)
            rows.append({"world": f"({name})", "overrides": "", "hypothesis": hyp,
                         **loose_scores(d)})
    every = pd.concat(parts.values(), ignore_index=True)
    out_whole = every[every["extracted"] & ~every["broke"]]
    broke = every[every["broke"]]
    observed = {"came_out_whole": len(out_whole),
                "came_out_whole_loosened": int((out_whole["loosened"] == True).sum()),  # noqa: E712
                "came_out_whole_truly_loose": int(out_whole["truly_loose"].sum()),
                "broke": len(broke),
                "broke_not_loosened": int((broke["loosened"] == False).sum()),  # noqa: E712
                "broke_truly_loose": int(broke["truly_loose"].sum())}
    print(f"teeth that came out whole: {observed['came_out_whole']}, loosened "
          f"{observed['came_out_whole_loosened']}, truly loose "
          f"{observed['came_out_whole_truly_loose']}; that broke: {observed['broke']}, "
          f"not loosened {observed['broke_not_loosened']}, truly loose "
          f"{observed['broke_truly_loose']}")
    rows.append({"world": "(every world: teeth that came out or broke)", "overrides": "",
                 "hypothesis": "all", **observed})
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(rows, args.out / "loose_worlds.json")
    write_text(table(rows), args.out / "loose_worlds.md")
    print("\n".join(table(rows[-2 * (len(LOOSE_HYPOTHESES) + 1):]).splitlines()[2:]))
    print(f"{len(WORLDS) * len(LOOSE_HYPOTHESES)} runs in {time.perf_counter() - t0:.0f} s "
          f"(2 cores) -> {args.out}/loose_worlds.{{json,md}}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
