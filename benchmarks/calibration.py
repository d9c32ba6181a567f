"""Calibration of the FCE verdicts at scale: the false-support rate over null worlds and the
power over effect worlds (``docs/planning.md``, :mod:`toothpbd.experiments.calibration`).

Every world runs its hypothesis's whole FCE (robot, rig, recording, analysis, test) with
``execution.fce_batch_size`` trials stepped together; the worlds run in ``--jobs``
processes. The true rates of each effect family come first (robot and rig only,
``calibration.truth_teeth`` teeth per arm). Writes ``benchmarks/results/calibration.json``
(a flat ``summary``, the breakdowns, the effect families, the commit and configuration)
and ``calibration_worlds.csv`` (a row per world); both are the same bytes for the same
commit, configuration and models, whatever ``--jobs``. Not part of ``make bench``
(about 20 min on the 2 cores for the configured 200 + 200 worlds).

Run with::

    .venv/bin/python benchmarks/calibration.py                      # calibration: as configured
    .venv/bin/python benchmarks/calibration.py --null 10 --effect 10 --truth-teeth 50 \\
        --out /tmp/calib                                            # a small run
    .venv/bin/python benchmarks/calibration.py -o '~calibration.populations.wide'

Quote results with the machine (2 cores here) and the wall time it prints.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from toothpbd.config import check_config, load_config
from toothpbd.errors import ConfigError
from toothpbd.experiments import calibration as cal
from toothpbd.experiments.params import alpha_of
from toothpbd.experiments.trials import run_trials
from toothpbd.experiments.verdict import chosen_test
from toothpbd.io import write_csv, write_json
from toothpbd.pipeline.reproduce import fce_run

REPO = Path(__file__).resolve().parents[1]
OUT = Path(__file__).resolve().parent / "results"


def _commit() -> dict:
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True,
                              check=False).stdout.strip()

    return {"commit": git("rev-parse", "HEAD"),
            "dirty": bool(git("status", "--porcelain", "--untracked-files=no"))}


def _shown(path: Path) -> str:
    """``path`` relative to the repository when inside it, else as given."""
    try:
        return str(Path(path).resolve().relative_to(REPO))
    except ValueError:
        return str(path)


def _world_job(job: tuple) -> dict:
    run, h, world, scales, models, truth = job
    outcome = cal.run_world(run, h, world, scales, models)
    return cal.world_row(world, chosen_test(cal.world_run(run, h, world).hypothesis), outcome,
                         truth)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--null", type=int, help="null worlds (calibration.null_worlds)")
    parser.add_argument("--effect", type=int, help="effect worlds (calibration.effect_worlds)")
    parser.add_argument("--truth-teeth", type=int,
                        help="teeth per arm of an effect family's truth (calibration.truth_teeth)")
    parser.add_argument("--jobs", type=int, help="processes (execution.n_jobs)")
    parser.add_argument("--models", type=Path, default=REPO / "models",
                        help="the learned policies (default: models/)")
    parser.add_argument("--out", type=Path, default=OUT, help="output directory")
    parser.add_argument("-o", "--override", action="append", default=[],
                        help="a configuration override key=value (repeatable)")
    args = parser.parse_args(argv)
    overrides = list(args.override)
    for flag, key in ((args.null, "null_worlds"), (args.effect, "effect_worlds"),
                      (args.truth_teeth, "truth_teeth")):
        if flag is not None:
            overrides.append(f"calibration.{key}={flag}")
    if args.jobs is not None:
        overrides.append(f"execution.n_jobs={args.jobs}")
    if args.null is not None or args.effect is not None:
        c0 = load_config(*overrides, conf_dir=REPO / "conf").calibration
        offset = max(c0.effect_seed_offset, c0.null_worlds)
        overrides += [f"calibration.effect_seed_offset={offset}",
                      f"calibration.truth_seed_offset="
                      f"{max(c0.truth_seed_offset, offset + c0.effect_worlds)}"]
    cfg = load_config(*overrides, conf_dir=REPO / "conf")
    check_config(cfg)
    c = cfg.calibration
    jobs_n = cfg.execution.n_jobs
    t_start = time.perf_counter()
    commit = _commit()

    names = sorted(set(c.null_designs) | set(c.effect_designs))
    hyp = {}
    for name in names:
        hc = load_config(*overrides, f"hypothesis={name}", conf_dir=REPO / "conf")
        hyp[name] = (fce_run(hc, 1), hc.hypothesis,
                     alpha_of(hc.hypothesis, hc.fce))
    pops = list(c.populations)

    def designs(spec: dict[str, list[str]]) -> list[tuple[str, bool]]:
        return [(n, d == "paired") for n in sorted(spec) for d in spec[n]]

    # the effect families' true rates
    families, qualifying = [], []
    fam_cells = cal.cells_of(designs(c.effect_designs), pops, c.effect_pair_differences)
    for j, (name, paired, pop, d) in enumerate(fam_cells):
        run, h, alpha = hyp[name]
        w = cal.World("effect", name, paired, c.seed + c.truth_seed_offset + j, pop, d)
        planned = cal.world_run(run, h, w)
        r = dataclasses.replace(planned,
                                rig=cal.population_rig(planned, c.populations[pop], pop),
                                hypothesis=dataclasses.replace(planned.hypothesis,
                                                               trials=c.truth_teeth),
                                n_jobs=jobs_n)
        truth = cal.true_rates(cal.truth_met(r, args.models), planned.hypothesis, alpha,
                               c.level)
        ok = truth.effect_low >= h.min_effect
        families.append({"hypothesis": name, "paired": paired, "population": pop,
                         "pair_difference": d, "truth_seed": w.seed, "min_effect": h.min_effect,
                         "effect_world_family": ok, **truth.to_dict()})
        if ok:
            qualifying.append(((name, paired, pop, d), truth))
        print(f"truth {name} {'paired' if paired else 'unpaired'} {pop} d={d:g}: rates "
              f"{truth.rates[0]:.3f} / {truth.rates[1]:.3f}, effect {truth.effect:.3f} "
              f"[{truth.effect_low:.3f}, {truth.effect_high:.3f}], planned power "
              f"{truth.planned_power:.3f}{'' if ok else '  (below min_effect: no worlds)'}",
              flush=True)
    t_truth = time.perf_counter() - t_start
    truth_of = dict(qualifying)

    null_worlds = cal.grid_worlds("null", c.null_worlds, cal.cells_of(
        designs(c.null_designs), pops, c.null_pair_differences), c.seed)
    effect_worlds = cal.grid_worlds("effect", c.effect_worlds, [q[0] for q in qualifying],
                                    c.seed + c.effect_seed_offset)
    # null and effect worlds alternate, so that a run stopped early has both
    worlds = [w for pair in itertools.zip_longest(null_worlds, effect_worlds) for w in pair
              if w is not None]
    jobs = [(hyp[w.hypothesis][0], hyp[w.hypothesis][1], w, c.populations[w.population],
             args.models, truth_of.get(w.family[1:]) if w.kind == "effect" else None)
            for w in worlds]
    rows: list[dict] = []
    chunk = max(1, 10 * jobs_n)
    for s in range(0, len(jobs), chunk):
        rows += run_trials(jobs[s:s + chunk], jobs_n, _world_job)
        print(f"worlds {len(rows)}/{len(worlds)} ({time.perf_counter() - t_start:.0f} s)",
              flush=True)
        _write(rows, len(worlds), families, overrides, args, cfg, commit, names, hyp)
    wall = time.perf_counter() - t_start
    result = _write(rows, len(worlds), families, overrides, args, cfg, commit, names, hyp)
    s = result["summary"]
    print(f"calibration on {platform.machine()} with {os.cpu_count()} cores, {jobs_n} "
          f"processes: {len(worlds)} worlds in {wall:.0f} s (truth {t_truth:.0f} s)")
    print(f"  false support: {s['false_supported']}/{s['n_null_worlds']} = "
          f"{s['false_support_rate']:.4f} [{s['false_support_ci_low']:.4f}, "
          f"{s['false_support_ci_high']:.4f}] (alpha {s['alpha']})")
    print(f"  power: {s['supported']}/{s['n_effect_worlds']} = {s['power']:.4f} "
          f"[{s['power_ci_low']:.4f}, {s['power_ci_high']:.4f}]; planned power median "
          f"{s['planned_power_median']:.4f}, mean {s['planned_power_mean']:.4f}")
    loose = result["detail"].get("loose_threshold")
    if loose:
        print(f"  criteria on loosened, the verdict holding with the loose ratio moved by "
              f"±{result['detail']['loose_margin']:g} (fce.loose_margin): " + ", ".join(
                  f"{k.replace('_', ' ')} {v['k']}/{v['n']}" for k, v in loose.items()))
    print(f"  wrote {args.out / 'calibration.json'} and {args.out / 'calibration_worlds.csv'}")
    return 0


def _write(rows: list[dict], planned: int, families: list[dict], overrides: list[str],
           args: argparse.Namespace, cfg, commit: dict, names: list[str], hyp: dict) -> dict:
    """Write the results of the worlds done so far (``complete`` once all are); what
    was written (``summary``, ``detail``, ...)."""
    c = cfg.calibration
    table = pd.DataFrame(rows)
    alphas = {hyp[n][2] for n in names}
    if len(alphas) != 1:
        raise ConfigError("calibration.null_designs", names,
                          "the hypotheses calibrated together must share one alpha, not "
                          + ", ".join(f"{n}: {hyp[n][2]}" for n in names))
    # the margin the loose ratio was moved by: the FCEs of the worlds ran with cfg's
    result = cal.summarize(table, alphas.pop(), c.level, cfg.fce.loose_margin)
    # how the run executes (processes) and where the models lie change no result, so
    # neither is part of the hashed record; the models are, by content
    config = {"calibration": dataclasses.asdict(c),
              "overrides": [o for o in overrides if not o.startswith("execution.n_jobs=")],
              "models_sha256": cal.models_sha256(args.models),
              "fce_batch_size": cfg.execution.fce_batch_size}
    text = json.dumps(config, sort_keys=True, default=str)
    config["sha256"] = hashlib.sha256(text.encode()).hexdigest()
    config["models"] = _shown(args.models)
    result["summary"].update({"worlds_planned": planned, "complete": len(rows) == planned,
                              "commit": commit["commit"], "dirty": commit["dirty"],
                              "config_sha256": config["sha256"]})
    result["config"] = config
    result["effect_families"] = families
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(result, args.out / "calibration.json")
    write_csv(table, args.out / "calibration_worlds.csv")
    return result


if __name__ == "__main__":
    sys.exit(main())
