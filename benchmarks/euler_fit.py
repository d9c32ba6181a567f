"""How often the raw format's ZYX reading of the orientations fits the handle's pivot best.

The ``euler_convention`` plausibility check (``docs/recording-format.md``,
:mod:`toothpbd.data.plausibility`) warns when another of the twelve readings of
``a_rad, b_rad, c_rad`` fits the handle's fixed point ``validation.euler_fit_ratio``
times better than ZYX. Its premise is that ZYX fits best on recordings written in
ZYX. This counts, over recordings in ZYX that were not used to set the ratio, the
ones the check reaches (enough samples in contact, a rocking handle), those where
ZYX fits best of the twelve, and those the configured ratio flags:

- the demonstrations of the synthetic dataset generated with ``--seeds`` (the
  shipped dataset is seed 0);
- the FCE recordings of every hypothesis of ``conf/hypothesis/`` (the robot's runs,
  kept), when ``models/`` holds the learned policies (``make repro``);
- the recordings of each dataset directory given (a lab's own, in ZYX as
  ``docs/recording-format.md`` asks).

The check is run as the stages run it (:func:`~toothpbd.data.validation.inspect_demo`)
with ``euler_fit_ratio`` 1 (a warning: another reading fits better than ZYX) and 0 (a
warning whenever the check is reached), and as configured; where another reading fits
better, the ratio at which the check starts to warn is bisected: ZYX's misfit over the
best one's, the margin the configured ratio leaves.

Run with ``.venv/bin/python benchmarks/euler_fit.py [DATASET_DIR ...] [--seeds 0 1 2]``
(``--seeds`` with no seed: no synthetic dataset). Quote results
with the machine (2 cores here).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

from toothpbd.config import load_config
from toothpbd.data.recording import list_demos
from toothpbd.data.validation import inspect_demo
from toothpbd.world.recorder import record_dataset

REPO = Path(__file__).resolve().parents[1]


def _flagged(d: Path, cfg, ratio: float) -> bool:
    """Whether the Euler check of the recording ``d`` warns at ``euler_fit_ratio`` ``ratio``."""
    v = dataclasses.replace(cfg.validation, euler_fit_ratio=ratio, strict=False)
    _, problems, _, _ = inspect_demo(d, v, cfg.repair,
                                     {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench})
    return any(p.code == "euler_convention" for p in problems)


def euler_counts(demo_dirs: list[Path], cfg, tolerance: float = 1e-3) -> dict[str, float]:
    """Of ``demo_dirs``: those the Euler check reaches, those where ZYX fits best, those
    the configured ``euler_fit_ratio`` flags, and the largest ratio of ZYX's misfit to the
    best reading's (1 where ZYX is best everywhere; located by bisection on the ratio at
    which the check warns, to ``tolerance``)."""
    counts = {"recordings": 0, "reached": 0, "zyx_best": 0, "flagged": 0, "worst_ratio": 1.0}
    for d in demo_dirs:
        reached = _flagged(d, cfg, 0.0)
        not_best = _flagged(d, cfg, 1.0)
        counts["recordings"] += 1
        counts["reached"] += reached
        counts["zyx_best"] += reached and not not_best
        counts["flagged"] += _flagged(d, cfg, cfg.validation.euler_fit_ratio)
        if not_best:
            # between 1 and twice the configured ratio: a recording beyond that is flagged
            lo, hi = 1.0, 2.0 * cfg.validation.euler_fit_ratio
            while hi - lo > tolerance:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if _flagged(d, cfg, mid) else (lo, mid)
            counts["worst_ratio"] = max(counts["worst_ratio"], 0.5 * (lo + hi))
    return counts


def _fce_recordings(raw: Path, models: Path) -> dict[str, list[Path]]:
    from toothpbd.experiments.experiment import run_experiment
    from toothpbd.pipeline.reproduce import fce_run

    out = {}
    for path in sorted((REPO / "conf" / "hypothesis").glob("*.yaml")):
        cfg = load_config(f"hypothesis={path.stem}", "fce.keep_recordings=true",
                          conf_dir=REPO / "conf")
        d = raw / path.stem
        run_experiment(fce_run(cfg, 1), models, d)
        out[path.stem] = list_demos(d)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets", type=Path, nargs="*",
                        help="dataset directories of recordings in ZYX to count as well")
    parser.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2])
    parser.add_argument("--models", type=Path, default=REPO / "models")
    args = parser.parse_args(argv)
    cfg = load_config(conf_dir=REPO / "conf")
    t0 = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            out = Path(tmp) / f"synthetic_{seed}"
            record_dataset(out, cfg.dataset, cfg.rig, cfg.demonstrator, seed)
            rows.append((f"synthetic dataset, seed {seed}", euler_counts(list_demos(out), cfg)))
        for d in args.datasets:
            rows.append((f"dataset {d}", euler_counts(list_demos(d), cfg)))
        if (args.models / "policy_pig_buccal.npz").exists():
            for name, dirs in _fce_recordings(Path(tmp) / "fce", args.models).items():
                rows.append((f"FCE {name}", euler_counts(dirs, cfg)))
        else:
            print(f"FCE recordings: skipped (no models in {args.models}; run `make repro`)")
    if not rows:
        print("no recordings: give --seeds, dataset directories or models")
        return 1
    print(f"euler_convention check, ratio {cfg.validation.euler_fit_ratio:g}, "
          f"{time.perf_counter() - t0:.0f} s:")
    print("| recordings | n | check reached | ZYX fits best | flagged | largest misfit ratio "
          "ZYX / best |")
    print("|---|---|---|---|---|---|")
    total = dict.fromkeys(rows[0][1], 0)
    for label, c in rows:
        print(f"| {label} | {c['recordings']} | {c['reached']} | {c['zyx_best']} | "
              f"{c['flagged']} | {c['worst_ratio']:.3f} |")
        total = {k: max(total[k], c[k]) if k == "worst_ratio" else total[k] + c[k]
                 for k in total}
    print(f"| **all** | {total['recordings']} | {total['reached']} | {total['zyx_best']} | "
          f"{total['flagged']} | {total['worst_ratio']:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
