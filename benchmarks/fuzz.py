"""A long seeded fuzzing run of the readers: executions, outcomes and untyped exceptions.

Each execution mutates one file of a valid demonstration (Parquet, CSV, rosbag2
in sqlite3 and MCAP storage; a stream file, ``setup.yaml`` or the bag's
``metadata.yaml``) with 1-3 byte edits drawn from ``numpy.random.default_rng(seed)``
and runs the readers and checks (``tests/fuzzing.py``, the same mutations as
``tests/test_fuzz.py``). The goal is 0 untyped exceptions in at least 20,000
executions. Warnings are errors, as under pytest. Run with::

    python benchmarks/fuzz.py [--executions 20000] [--seed 0]

It prints the executions, their outcomes per format and file, the rate, and
every distinct untyped exception with the mutations that raised it; it exits
1 if there was any.
"""

from __future__ import annotations

import argparse
import collections
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from fuzzing import TARGETS, make_seeds, random_mutations, run_case  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--executions", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    # as under pytest (pyproject: filterwarnings = error): a warning is a finding too
    warnings.simplefilter("error")
    rng = np.random.default_rng(args.seed)
    cases = [(fmt, target) for fmt, targets in TARGETS.items() for target in targets]
    outcomes: collections.Counter[tuple[str, str, str]] = collections.Counter()
    untyped: dict[str, tuple[str, str, list, str]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        seeds = make_seeds(Path(tmp) / "seeds")
        work = Path(tmp) / "work"
        t0 = time.perf_counter()
        for i in range(args.executions):
            fmt, target = cases[i % len(cases)]
            mutations = random_mutations(rng)
            outcome = run_case(seeds[fmt], work, target, mutations)
            outcomes[(fmt, target, outcome.kind)] += 1
            if outcome.kind == "untyped":
                last = outcome.detail.strip().splitlines()[-1]
                untyped.setdefault(last, (fmt, target, mutations, outcome.detail))
        elapsed = time.perf_counter() - t0
    n_untyped = sum(n for (_, _, kind), n in outcomes.items() if kind == "untyped")
    print(f"fuzz: {args.executions} executions (seed {args.seed}) in {elapsed:.0f} s "
          f"({args.executions / elapsed:.0f}/s)")
    for fmt, target in cases:
        row = {kind: outcomes[(fmt, target, kind)] for kind in ("accepted", "rejected",
                                                                  "untyped")}
        print(f"  {fmt:8s} {target:18s} accepted {row['accepted']:5d}  rejected (typed) "
              f"{row['rejected']:5d}  untyped {row['untyped']:3d}")
    print(f"untyped exceptions: {n_untyped} ({len(untyped)} distinct)")
    for last, (fmt, target, mutations, detail) in untyped.items():
        print(f"--- {fmt} {target}: {last}\n    mutations: {mutations}\n{detail}")
    return 1 if n_untyped else 0


if __name__ == "__main__":
    sys.exit(main())
