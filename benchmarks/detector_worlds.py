"""The ultimate-strength detector in rig worlds it was not set on: on the recordings and in
the closed loop (``docs/learn.md``, ``docs/simulate.md``).

For the built-in dataset and seven rig datasets (other seeds, slow and fast sensor
streams, three times the crack rate), each generated from the configuration with its
overrides: the detector of ``learn:`` scored on the held-out pig demonstrations against
the rig's truth (as ``learn_gmr`` scores it), then the pig models learned from the
dataset (as ``learn_gmr`` learns them) run ``simulate.n_trials`` closed-loop trials of
Ch 7-1 (as ``simulate`` runs them): trials in which the detector fires, the pushes
beyond the model's ultimate strength, those in which the tooth gave way and those of
them it stopped. Writes ``benchmarks/results/detector_worlds.json`` (one row per
dataset) and ``detector_worlds.md`` (the table). Not part of ``make bench`` (about
five minutes on the 2 shared cores).

Run with::

    .venv/bin/python benchmarks/detector_worlds.py
    .venv/bin/python benchmarks/detector_worlds.py --only built-in seed-1 --trials 50
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from toothpbd.analysis.analyse import analyse_dataset
from toothpbd.config import as_config, load_config
from toothpbd.data.ingest import ingest_dataset
from toothpbd.data.recording import load_truths
from toothpbd.io import write_json, write_text
from toothpbd.learning.detector import (
    calibrate_detector,
    push_segments,
    robot_view,
    score_detector,
    split_demos,
    watched_pushes,
)
from toothpbd.pipeline.learn import side_models
from toothpbd.pipeline.simulate import jaw_generators
from toothpbd.simulation.closed_loop import Models, bone_pushes, side_tables, simulate
from toothpbd.simulation.metrics import gave_way_by_push
from toothpbd.world.recorder import record_dataset

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "results"

SLOW = ("rig.sensor.pose_rate_hz_min=50", "rig.sensor.pose_rate_hz_max=60",
        "rig.sensor.wrench_rate_hz_min=20", "rig.sensor.wrench_rate_hz_max=40")
FAST = ("rig.sensor.pose_rate_hz_min=120", "rig.sensor.pose_rate_hz_max=150",
        "rig.sensor.wrench_rate_hz_min=800", "rig.sensor.wrench_rate_hz_max=1000")
CRACKS = ("rig.crack_rate_per_s=0.25",)
#: the datasets of docs/transform.md, "Scoring against truth": name -> overrides
WORLDS: dict[str, tuple[str, ...]] = {
    "built-in": (),
    "seed-1": ("seed=1",),
    "seed-2-slow-streams": ("seed=2", *SLOW),
    "seed-3-fast-streams": ("seed=3", *FAST),
    "seed-4-many-cracks": ("seed=4", *CRACKS),
    "seed-11-slow-streams": ("seed=11", *SLOW),
    "seed-12-fast-streams": ("seed=12", *FAST),
    "seed-13-many-cracks": ("seed=13", *CRACKS),
}


def world_row(name: str, overrides: tuple[str, ...], root: Path, n_trials: int) -> dict:
    """The detector's scores on one dataset's recordings and in its closed loop."""
    c = as_config(load_config(*overrides))
    raw = root / name
    raw.mkdir(parents=True)
    record_dataset(raw, c.dataset, c.rig, c.demonstrator, c.seed)
    ing = ingest_dataset(raw, c.validation, c.repair, c.align,
                         {"pose": c.topics.pose, "wrench": c.topics.wrench})
    t, lc = c.transform, c.learn
    res = analyse_dataset(ing.samples, ing.setups, t)
    samples, prims = res.samples, res.primitives
    det = calibrate_detector(lc, t.filter_tau_s, t.resample_hz)
    view = robot_view(samples, t.filter_tau_s, t.resample_hz, t.filter_mode == "zero_phase")
    pushes = watched_pushes(prims, samples)
    _, test = split_demos(prims, lc.detector_train_fraction)
    held = score_detector(det, list(push_segments(view, pushes[pushes.demo_id.isin(test)])),
                          load_truths(raw), lc.detector_tolerance_s)
    # the pig models as learn_gmr learns them, the loop as simulate runs it
    sides = {side: side_tables(m.policy, m.reaction)
             for (_, side), m in side_models(samples, prims, lc, c.seed, ("pig",)).items()}
    s = c.simulate
    scale = np.exp(jaw_generators(c.seed)["pig"].normal(0.0, s.slope_perturbation, n_trials))
    models = Models("pig", sides["lingual"], sides["buccal"], det)
    r = simulate(models, s, scale)
    gave, stopped = int(r.pushes_gave_way.sum()), int(r.pushes_gave_way_stopped.sum())
    delay = r.first_fired_s - r.first_ultimate_s
    first = [p for p in gave_way_by_push(r, bone_pushes(models, c.simulate))
             if p["watched_push"] == 1]
    after = np.isfinite(delay) & (delay >= 0)
    return {"dataset": name, "overrides": " ".join(overrides),
            "held_out_pushes": held["pushes_watched"], "held_out_precision": held["precision"],
            "held_out_recall": held["recall"], "held_out_median_delay_s": held["median_delay_s"],
            "held_out_false_alarms": held["false_positives"],
            "held_out_misses": held["false_negatives"],
            "simulated_trials": n_trials,
            "trials_firing": int((r.detector_fired > 0).sum()),
            "trials_firing_before_ultimate_strength": int(
                (np.isfinite(r.first_fired_s) & ~(delay >= 0)).sum()),
            "first_firing_delay_s_median": (float(np.median(delay[after])) if after.any()
                                            else None),
            "pushes_beyond": int(r.pushes_beyond.sum()),
            "pushes_beyond_stopped": int(r.pushes_beyond_stopped.sum()),
            "pushes_giving_way": gave, "pushes_giving_way_stopped": stopped,
            "share_giving_way_stopped": stopped / gave if gave else None,
            "first_watched_push_giving_way": first[0]["giving_way"] if first else 0,
            "first_watched_push_stopped": first[0]["stopped"] if first else 0}


def table(rows: list[dict]) -> str:
    def f(v, fmt):
        return "–" if v is None else format(v, fmt)

    lines = ["| dataset | held out: precision / recall / median delay | trials firing "
             "| pushes beyond the ultimate strength: stopped / giving way / all "
             "| share of those giving way stopped "
             "| first push after the bone: stopped / giving way |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['dataset']} | {f(r['held_out_precision'], '.2f')} / "
            f"{f(r['held_out_recall'], '.2f')} / {f(r['held_out_median_delay_s'], '+.2f')} s "
            f"| {r['trials_firing']} of {r['simulated_trials']} "
            f"| {r['pushes_giving_way_stopped']} / {r['pushes_giving_way']} / "
            f"{r['pushes_beyond']} | {f(r['share_giving_way_stopped'], '.2f')} "
            f"| {r['first_watched_push_stopped']} / {r['first_watched_push_giving_way']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", choices=sorted(WORLDS), help="these datasets")
    parser.add_argument("--trials", type=int, help="closed-loop trials (simulate.n_trials)")
    parser.add_argument("--out", type=Path, default=OUT, help="output directory")
    args = parser.parse_args(argv)
    n = args.trials if args.trials is not None else as_config(load_config()).simulate.n_trials
    names = args.only or list(WORLDS)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for name in names:
            rows.append(world_row(name, WORLDS[name], Path(tmp), n))
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(rows, args.out / "detector_worlds.json")
    write_text(table(rows), args.out / "detector_worlds.md")
    print(f"{len(rows)} datasets in {time.perf_counter() - t0:.0f} s (2 cores) -> "
          f"{args.out}/detector_worlds.{{json,md}}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
