"""FCE throughput: trials run, recorded and analysed per second, per-trial path vs batched.

One process (``execution.n_jobs=1``) runs the same hypothesis three ways: with
``execution.fce_batch_size=1``, the per-trial reference path (one robot, one rig tooth,
one control node at a time; each recording written, read back from its files and
analysed), and with the configured batch size (the robots, the rig and the control node
stepped for all trials at once; each recording ingested from memory as written), and
batched with ``fce.keep_recordings=false`` (nothing written: a sweep's setting). All
analyse a recording without the events of Sec 4-4 (change points, slow-downs, plateaus,
cracks), which no FCE measure reads. The runs give the same trial table
(checked here, and in ``tests/test_batch.py``). It prints both throughputs, their ratio
in wall and in CPU time, and the time a sweep of ``SWEEP_WORLDS`` worlds of
``SWEEP_TRIALS`` trials would take on two cores at each CPU throughput; and the robot +
rig + recording part alone, where batching the simulation acts, so the share of the
analysis is visible; and the batched run with the BLAS and OpenMP thread pools at their
defaults, against the one thread each job gets (``experiments.trials.single_threaded``),
and with the events searched for as well; and the share of a batched trial's CPU
spent in the measures' elastic-slope fits, and one fit's cost against scipy's
``least_squares`` on the same paths. Last, the sweep itself: ``stages/reproduce.py -m``
over 4 and 28 worlds through the joblib launcher, timed, extrapolated to
``SWEEP_WORLDS`` worlds (:func:`bench_sweep_wall`), with a job's ``reproduce`` beside its
trials (:func:`_job_outside_trials`), and the check of its jobs before any runs, Hydra's
basic sweeper against the project's (:func:`bench_sweep_check`).

Run with ``.venv/bin/python benchmarks/fce_throughput.py [trials_per_arm]``; it is part
of ``make bench`` (``benchmarks/run.py``). Quote results with the machine (2 cores here).
"""

from __future__ import annotations

import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from toothpbd.config import load_config

REPO = Path(__file__).resolve().parents[1]
HYPOTHESIS = "h3_fz_crucial"
#: the sweep whose duration is estimated: worlds, trials per world, processes
SWEEP_WORLDS, SWEEP_TRIALS, SWEEP_CORES = 1000, 40, 2


#: bytes the last run wrote into its raw directory, by fce.keep_recordings
_WRITTEN: dict[bool, int] = {}


def _experiment(models: Path, trials: int, batch_size: int | None, keep: bool = True):
    from toothpbd.experiments.experiment import run_experiment
    from toothpbd.pipeline.reproduce import fce_run

    overrides = [f"hypothesis={HYPOTHESIS}", f"hypothesis.trials={trials}"]
    if batch_size is not None:
        overrides.append(f"execution.fce_batch_size={batch_size}")
    if not keep:
        overrides.append("fce.keep_recordings=false")
    cfg = load_config(*overrides, conf_dir=REPO / "conf")
    raw = Path(tempfile.mkdtemp())
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        exp = run_experiment(fce_run(cfg, 1), models, raw)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        _WRITTEN[keep] = sum(p.stat().st_size for p in raw.rglob("*") if p.is_file())
        return wall, cpu, exp, cfg
    finally:
        shutil.rmtree(raw)


def _with_default_pools(models: Path, trials: int) -> tuple[float, float]:
    """(wall, CPU) seconds of the batched run with the jobs run as they come, the BLAS and
    OpenMP pools left at their defaults (``run_trials`` runs each job single-threaded)."""
    from toothpbd.experiments import trials as trials_mod

    original = trials_mod.run_trials
    trials_mod.run_trials = lambda jobs, n_jobs, job=trials_mod._run_job: [job(j) for j in jobs]
    try:
        w, c, _, _ = _experiment(models, trials, None)
    finally:
        trials_mod.run_trials = original
    return w, c


def _with_events(models: Path, trials: int) -> tuple[float, float]:
    """(wall, CPU) seconds of the batched run with each recording's events of Sec 4-4
    searched for as well (``transform`` does; the FCE's measures do not read them)."""
    from toothpbd.analysis.analyse import analyse_demo
    from toothpbd.experiments import trials as trials_mod

    trials_mod.analyse_demo = lambda *a, **k: analyse_demo(*a, **{**k, "events": True})
    try:
        w, c, _, _ = _experiment(models, trials, None)
    finally:
        trials_mod.analyse_demo = analyse_demo
    return w, c


def _cpu_timed(function, spent: list):
    """``function``, adding the CPU seconds of each call to ``spent[0]`` and counting the
    calls in ``spent[1]``."""
    def timed(*args, **kwargs):
        c0 = time.process_time()
        try:
            return function(*args, **kwargs)
        finally:
            spent[0] += time.process_time() - c0
            spent[1] += 1

    return timed


def _elastic_fits(models: Path, trials: int) -> tuple[float, float, int, float, float, float]:
    """(CPU seconds of the batched run, CPU seconds in its elastic-slope fits, fits, the
    CPU seconds per fit of the compiled fit and of ``scipy.optimize.least_squares``, run
    back to back on the paths the run fitted, and the largest relative difference of
    their slopes on those paths): the batched run with
    ``experiments.measures.elastic_slope`` timed call by call."""
    from toothpbd.experiments import measures
    from toothpbd.experiments.contour_fit import least_squares_reference

    original, original_fit = measures.elastic_slope, measures.fit_elastic_contour
    spent = [0.0, 0]
    paths = []
    timed = _cpu_timed(original, spent)

    def kept(*args):
        paths.append(args)                  # the arrays themselves: no copy
        return original_fit(*args)

    measures.elastic_slope, measures.fit_elastic_contour = timed, kept
    try:
        _, c, _, _ = _experiment(models, trials, None)
    finally:
        measures.elastic_slope, measures.fit_elastic_contour = original, original_fit

    t0 = time.process_time()
    ours = [original_fit(*args)[0] for args in paths]
    compiled = time.process_time() - t0
    t0 = time.process_time()
    theirs = [least_squares_reference(*args).x for args in paths]
    reference = time.process_time() - t0
    # the slope k of every path, compiled against scipy's: the largest relative difference
    worst = max(abs(a[1] - b[1]) / abs(b[1]) for a, b in zip(ours, theirs, strict=True))
    return c, spent[0], spent[1], compiled / len(paths), reference / len(paths), worst


def _runs_only(models: Path, trials: int, batch_size: int) -> tuple[float, float, int]:
    """Seconds for robot + rig + recording of every trial: one at a time, and batched."""
    from toothpbd.experiments.control_node import policy_shapes
    from toothpbd.experiments.hypothesis import arm_policies
    from toothpbd.experiments.trials import run_trial, run_trial_batch, teeth
    from toothpbd.pipeline.reproduce import fce_run

    cfg = fce_run(load_config(f"hypothesis={HYPOTHESIS}", f"hypothesis.trials={trials}",
                              conf_dir=REPO / "conf"), 1)
    jobs = []
    for i, (arm, policy) in enumerate(zip(cfg.hypothesis.arms, arm_policies(cfg), strict=True)):
        shapes = policy_shapes(models, policy.shape)
        jobs += [(f"{arm.name}_{k:02d}", params, policy, shapes, seed)
                 for k, (params, seed) in enumerate(teeth(cfg, policy, i))]
    t0 = time.perf_counter()
    for trial_id, params, policy, shapes, seed in jobs:
        run_trial(trial_id, params, policy, cfg, shapes, seed)
    one = time.perf_counter() - t0
    t0 = time.perf_counter()
    for s in range(0, len(jobs), batch_size):
        run_trial_batch(jobs[s:s + batch_size], cfg)
    return one, time.perf_counter() - t0, len(jobs)


def _hydra_sweep(models: Path, worlds: int, trials_per_arm: int) -> float:
    """Wall seconds of a ``reproduce`` multirun of ``HYPOTHESIS`` over ``worlds`` rig worlds
    (values of ``rig.fz_damage_effect``), as a user runs it: the joblib launcher (2 jobs at
    a time), ``fce.keep_recordings=false``."""
    import subprocess

    values = ",".join(f"{0.3 + 0.6 * i / max(1, worlds - 1):.4f}" for i in range(worlds))
    root = Path(tempfile.mkdtemp())
    try:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, str(REPO / "stages" / "reproduce.py"), "-m",
                        f"hypothesis={HYPOTHESIS}", f"hypothesis.trials={trials_per_arm}",
                        f"rig.fz_damage_effect={values}", "fce.keep_recordings=false",
                        f"paths.models_dir={models}", f"hydra.sweep.dir={root / 'sweep'}"],
                       cwd=root, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        assert len(list((root / "sweep").glob("*/metrics.json"))) == worlds
        return wall
    finally:
        shutil.rmtree(root)


def bench_sweep_wall(trials_per_arm: int = 20, small: int = 4, large: int = 28) -> None:
    """The sweep itself, through Hydra: ``small`` and ``large`` worlds of
    ``2 * trials_per_arm`` trials, timed; the wall time per world beyond the first
    ``small``, extrapolated to ``SWEEP_WORLDS`` worlds; and the cost of composing one
    job's configuration where the job runs (:func:`_job_composition`; the sweeper's check
    before any job starts is :func:`bench_sweep_check`)."""
    models = REPO / "models"
    if not (models / "policy_pig_buccal.npz").exists():
        print("fce sweep: skipped (no models/; run `make repro` first)")
        return
    w_small, w_large = (_hydra_sweep(models, w, trials_per_arm) for w in (small, large))
    per_world = (w_large - w_small) / (large - small)
    fixed = max(0.0, w_small - small * per_world)
    hydras, ours = _job_composition(trials_per_arm)
    job, trials, first_list = _job_outside_trials(models, trials_per_arm)
    print(f"  the sweep through Hydra (stages/reproduce.py -m, joblib launcher, "
          f"fce.keep_recordings=false, {2 * trials_per_arm} trials a world): {small} worlds "
          f"{w_small:.1f} s, {large} worlds {w_large:.1f} s -> {per_world:.2f} s per world "
          f"(+{fixed:.1f} s start-up); {SWEEP_WORLDS} worlds "
          f"{(fixed + SWEEP_WORLDS * per_world) / 60:.1f} min; composing a job's configuration "
          f"where it runs: Hydra's composition {hydras:.3f} s of CPU, the sweep's config loader "
          f"(ReusingConfigLoader: once per set of group options in a process, then a copy with "
          f"the job's values) {ours:.3f} s -> {hydras / ours:.0f}x")
    print(f"  a sweep job's reproduce, in one process (after its first job): {job:.2f} s of "
          f"CPU, of which its {2 * trials_per_arm} trials {trials:.2f} s and the rest "
          f"(checks, test, tables, metrics) {job - trials:.2f} s; once per process, the "
          f"compiled rig's typed list of generators {first_list:.2f} s")


def _job_composition(trials_per_arm: int, jobs: int = 10) -> tuple[float, float]:
    """CPU seconds of composing one sweep job's configuration, as a launcher does where the
    job runs (``load_sweep_config``): Hydra's composition, and the config loader the
    project's sweeper hands the launcher, over ``jobs`` jobs of one process (the first
    composes, the others copy)."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    from toothpbd.config import sweep_context

    base = [f"hypothesis={HYPOTHESIS}", f"hypothesis.trials={trials_per_arm}",
            "fce.keep_recordings=false"]
    with sweep_context(*base, conf_dir=REPO / "conf") as (cfg, context):
        from hydra_plugins.toothpbd_sweeper.sweeper import ToothpbdSweeper

        sweeper = ToothpbdSweeper(max_batch_size=None)
        sweeper.setup(hydra_context=context, task_function=lambda c: None, config=cfg)
        loader = sweeper.launcher.hydra_context.config_loader
        cpu = []
        for compose in (lambda o: ConfigLoaderImpl.load_sweep_config(loader, cfg, o),
                        lambda o: loader.load_sweep_config(cfg, o)):
            t0 = time.process_time()
            for i in range(jobs):
                compose([*base, f"rig.fz_damage_effect={0.3 + 0.05 * i:.2f}"])
            cpu.append((time.process_time() - t0) / jobs)
    return cpu[0], cpu[1]


def _job_outside_trials(models: Path, trials_per_arm: int, jobs: int = 6
                        ) -> tuple[float, float, float]:
    """CPU seconds of a sweep job's ``reproduce`` (the hypothesis checks, the test, the
    tables and metrics written, the verdict's sensitivities), in this process, over
    ``jobs`` worlds after a first one: (in all, in its trials, one fixed cost of a
    process: the compiled rig's typed list of generators, built once, timed in a fresh
    process). Hydra's own setup
    of a job (its output directory, logging and ``.hydra/`` files) and the composition
    (:func:`_job_composition`) come on top."""
    import subprocess

    from toothpbd.experiments import experiment as experiment_mod
    from toothpbd.pipeline.reproduce import reproduce

    # in a fresh process: this one has built the list already if it ran any batch
    first_list = float(subprocess.run(
        [sys.executable, "-c", "import time, numpy as np\n"
         "from toothpbd.world.rig_batch import generators\n"
         "t0 = time.process_time(); generators([np.random.default_rng(0)])\n"
         "print(time.process_time() - t0)"],
        check=True, capture_output=True, text=True).stdout)
    original = experiment_mod.run_batched
    inside = [0.0, 0]
    root = Path(tempfile.mkdtemp())
    experiment_mod.run_batched = _cpu_timed(original, inside)
    try:
        total = 0.0
        for i in range(jobs + 1):
            cfg = load_config(f"hypothesis={HYPOTHESIS}", f"hypothesis.trials={trials_per_arm}",
                              "fce.keep_recordings=false", f"paths.models_dir={models}",
                              # a parallel sweep's job runs its trials in turn
                              "execution.n_jobs=1", f"rig.fz_damage_effect={0.3 + 0.05 * i:.2f}",
                              f"fce.out_dir={root / str(i)}", conf_dir=REPO / "conf")
            if i == 0:                      # the process's first job: imports, compilation
                reproduce(cfg)
                inside[0] = 0.0
                continue
            t0 = time.process_time()
            reproduce(cfg)
            total += time.process_time() - t0
    finally:
        experiment_mod.run_batched = original
        shutil.rmtree(root)
    return total / jobs, inside[0] / jobs, first_list


def bench_sweep_check(worlds: int = SWEEP_WORLDS) -> None:
    """The check of a sweep's jobs before any runs, in the launching process, one core:
    Hydra's ``BasicSweeper`` (every job composed) against the project's sweeper
    (``hydra/sweeper: toothpbd``: the configuration composed once per set of group
    options, each job's values applied to it and range-checked), on ``worlds`` jobs of
    ``rig.fz_damage_effect`` values; both accept the batch. Hydra's is timed on a tenth
    of the jobs and scaled."""
    from toothpbd.config import sweep_context

    base = [f"hypothesis={HYPOTHESIS}", "fce.keep_recordings=false"]
    jobs = [[*base, f"rig.fz_damage_effect={0.3 + 0.6 * i / (worlds - 1):.4f}"]
            for i in range(worlds)]
    with sweep_context(*base, conf_dir=REPO / "conf") as (cfg, context):
        from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

        from hydra_plugins.toothpbd_sweeper.sweeper import ToothpbdSweeper

        cpu = {}
        for cls, batch in ((ToothpbdSweeper, jobs), (BasicSweeper, jobs[::10])):
            sweeper = cls(max_batch_size=None)
            sweeper.setup(hydra_context=context, task_function=lambda c: None, config=cfg)
            t0 = time.process_time()
            sweeper.validate_batch_is_legal(batch)
            cpu[cls.__name__] = (time.process_time() - t0) * len(jobs) / len(batch)
    ours, basic = cpu["ToothpbdSweeper"], cpu["BasicSweeper"]
    print(f"  checking the {worlds} jobs of the sweep before any runs (the launching process, "
          f"one core): Hydra's BasicSweeper {basic:.0f} s of CPU (timed on {len(jobs[::10])} "
          f"jobs), the project's sweeper {ours:.2f} s -> {basic / ours:.0f}x")


def bench_fce_throughput(trials_per_arm: int = 20, repeats: int = 3) -> None:
    """Trials per second of ``HYPOTHESIS`` (``trials_per_arm`` per arm), one process; the
    two paths alternate ``repeats`` times and the best run of each counts (the machine is
    shared), in wall time and in CPU time of this process."""
    models = REPO / "models"
    if not (models / "policy_pig_buccal.npz").exists():
        print("fce throughput: skipped (no models/; run `make repro` first)")
        return
    runs = {"per-trial": (1, True), "batched": (None, True), "not kept": (None, False)}
    wall: dict[str, list[float]] = {k: [] for k in runs}
    cpu: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(repeats):
        for name, (size, keep) in runs.items():
            w, c, exp, run_cfg = _experiment(models, trials_per_arm, size, keep)
            wall[name].append(w)
            cpu[name].append(c)
            if name == "per-trial":
                ref = exp
            else:
                pd.testing.assert_frame_equal(exp.trials, ref.trials, check_exact=True)
            if name == "batched":
                cfg = run_cfg
    n = len(ref.trials)
    size = cfg.execution.fce_batch_size
    w1, wb, c1, cb = (min(wall["per-trial"]), min(wall["batched"]), min(cpu["per-trial"]),
                      min(cpu["batched"]))
    wk, ck = min(wall["not kept"]), min(cpu["not kept"])
    print(f"fce throughput ({HYPOTHESIS}, {n} trials run, recorded and analysed, 1 process, "
          f"best of {repeats}): per-trial reference path {n / w1:.1f} trials/s ({w1:.1f} s), "
          f"batched (execution.fce_batch_size={size}) {n / wb:.1f} trials/s ({wb:.1f} s) -> "
          f"{w1 / wb:.2f}x; CPU time {c1:.1f} s vs {cb:.1f} s ({c1 / n * 1e3:.0f} vs "
          f"{cb / n * 1e3:.0f} ms per trial) -> {c1 / cb:.2f}x; trial tables identical")
    print(f"  batched, the recordings analysed in memory and not written "
          f"(fce.keep_recordings=false, a sweep's setting): {n / wk:.1f} trials/s "
          f"({wk:.1f} s) -> {w1 / wk:.2f}x the per-trial path; CPU {ck / n * 1e3:.0f} ms per "
          f"trial -> {c1 / ck:.2f}x; trial table identical; written "
          f"{_WRITTEN[False] / n / 1e6:.2f} MB per trial against {_WRITTEN[True] / n / 1e6:.2f} MB "
          f"kept ({_WRITTEN[True] / n * SWEEP_WORLDS * SWEEP_TRIALS / 1e9:.0f} GB for a sweep of "
          f"{SWEEP_WORLDS} worlds x {SWEEP_TRIALS} trials)")
    total = SWEEP_WORLDS * SWEEP_TRIALS
    print(f"  the trials alone of a sweep of {SWEEP_WORLDS} worlds x {SWEEP_TRIALS} trials, on "
          f"{SWEEP_CORES} cores at these CPU times: per-trial reference "
          f"{total * c1 / n / SWEEP_CORES / 60:.0f} min, "
          f"batched {total * cb / n / SWEEP_CORES / 60:.0f} min, batched with the recordings "
          f"not kept {total * ck / n / SWEEP_CORES / 60:.1f} min")
    wp, cp = min(_with_default_pools(models, trials_per_arm) for _ in range(repeats))
    print(f"  batched with the numerical libraries' default thread pools instead of one "
          f"thread: {wp:.1f} s wall, {cp:.1f} s CPU ({cp / n * 1e3:.0f} ms per trial, "
          f"{cp / cb:.2f}x the single-threaded CPU time)")
    we, ce = min(_with_events(models, trials_per_arm) for _ in range(repeats))
    print(f"  batched with the events of Sec 4-4 searched for as well: {we:.1f} s wall, "
          f"{ce:.1f} s CPU ({ce / n * 1e3:.0f} ms per trial, {ce / cb:.2f}x)")
    cf, fits_s, fits, one_fit, one_scipy, worst = min(_elastic_fits(models, trials_per_arm)
                                                      for _ in range(repeats))
    print(f"  of a batched trial, the measures' elastic-slope fits (the compiled "
          f"least_squares of experiments.contour_fit, {fits / n:.0f} paths per trial): "
          f"{fits_s / n * 1e3:.1f} ms of CPU, {fits_s / cf:.0%} of the trial's; one fit "
          f"{one_fit * 1e6:.0f} us against scipy.optimize.least_squares' {one_scipy * 1e6:.0f} "
          f"us on the same paths -> {one_scipy / one_fit:.1f}x; their slopes differ by at most "
          f"{worst:.1e} (relative)")
    one, batched, m = _runs_only(models, trials_per_arm, size)
    print(f"  robot + rig + recording alone: per-trial {m / one:.1f} trials/s, batched "
          f"{m / batched:.1f} trials/s -> {one / batched:.2f}x; the rest of a batched trial "
          f"(writing, ingest, analysis) {(wb - batched) / m * 1e3:.0f} ms")


def main() -> None:
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    trials = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    bench_fce_throughput(trials)
    bench_sweep_check()
    bench_sweep_wall(trials)


if __name__ == "__main__":
    main()
