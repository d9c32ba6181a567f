"""Benchmarks, printed as ratios against a budget or a baseline measured in the same process.

Run with ``make bench`` (``benchmarks/run.py --pipeline`` adds `dvc repro` of the whole
chain in a fresh clone). Quote results with the machine (2 cores here).
"""

from __future__ import annotations

import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

from fce_throughput import bench_fce_throughput, bench_sweep_check, bench_sweep_wall
from toothpbd.config import load_config
from toothpbd.world.recorder import record_dataset

REPO = Path(__file__).resolve().parents[1]


def default_config(*overrides: str):
    """``conf/`` composed as the stages compose it."""
    return load_config(*overrides, conf_dir=REPO / "conf")


def bench_demonstrate(repeats: int = 3) -> None:
    """Generating the default dataset (budget 20 s, [rig])."""
    cfg = default_config()
    times = []
    for _ in range(repeats):
        out = Path(tempfile.mkdtemp())
        t0 = time.perf_counter()
        record_dataset(out, cfg.dataset, cfg.rig, cfg.demonstrator, cfg.seed)
        times.append(time.perf_counter() - t0)
        rows = sum(1 for _ in out.rglob("*.parquet"))
        shutil.rmtree(out)
    best = min(times)
    n = sum(g.count for g in cfg.dataset.groups)
    print(f"demonstrate: default dataset ({n} demonstrations, {rows} stream files) "
          f"best of {repeats}: {best:.2f} s; budget 20 s -> {20.0 / best:.1f}x under budget")


def bench_changepoints(repeats: int = 3) -> None:
    """Alg 1 (``change_points``, 20 primitives, sparse distance 25 samples) on 6,000 samples
    vs the same breadth-first search with ``ruptures.Binseg(model="l2", jump=1)``'s split."""
    import itertools

    import ruptures as rpt

    from toothpbd.analysis.segment import change_points

    signal = rpt.pw_constant(6_000, 1, 20, noise_std=1.0, seed=0)[0][:, 0]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        mine = change_points(signal, 20, 25)
        times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    algo = rpt.Binseg(model="l2", min_size=25, jump=1).fit(signal)
    p = [0, len(signal)]
    for _ in range(mine.passes):
        new = [k for a, b in itertools.pairwise(p) if (k := algo.single_bkp(a, b)[0]) is not None]
        if not new:
            break
        p = sorted(p + new)
    t_ref = time.perf_counter() - t0
    same = mine.candidates.tolist() == p[1:-1]
    best = min(times)
    print(f"change points: Alg 1 {best * 1e3:.1f} ms, the same search with ruptures' l2 split "
          f"{t_ref:.2f} s -> {t_ref / best:.0f}x faster; identical points: {same}")
    if not same:
        raise SystemExit("change points differ from ruptures")


def bench_pelt(n: int = 12_000) -> None:
    """The penalised piecewise-linear search (``pelt_linear``, the slow-downs' engine) on
    12,000 samples of an angle-like signal (a new speed every 0.6–1.4 s at 50 Hz, 2 mrad of
    noise, the BIC penalty) vs ``ruptures.Pelt(model="linear", min_size=3, jump=1)`` with
    the same penalty, once each."""
    import numpy as np
    import ruptures as rpt

    from toothpbd.analysis.pelt import bic_penalty, pelt_linear

    rng = np.random.default_rng(0)
    t = np.arange(n) / 50.0
    knots = np.cumsum(rng.integers(30, 70, n // 30))
    knots = knots[knots < n]
    speed = np.repeat(rng.uniform(-0.3, 0.3, len(knots) + 1), np.diff([0, *knots, n]))
    angle = np.cumsum(speed) / 50.0 + rng.normal(0.0, 0.002, n)
    penalty = bic_penalty(0.002, n)
    t0 = time.perf_counter()
    mine = pelt_linear(angle, t, penalty, 3)
    t_mine = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = rpt.Pelt(model="linear", min_size=3, jump=1).fit(
        np.column_stack([angle, t, np.ones(n)])).predict(pen=penalty)
    t_ref = time.perf_counter() - t0
    print(f"slow-down segmentation: pelt_linear on {n:,} samples {t_mine:.2f} s "
          f"({len(mine) - 1} changes, {len(knots)} true), ruptures.Pelt(model='linear') "
          f"{t_ref:.1f} s -> {t_ref / t_mine:.0f}x faster; identical: {mine == ref}")
    if mine != ref:
        raise SystemExit("the piecewise-linear segmentation differs from ruptures")


def bench_transform() -> None:
    """The transform stage's analysis on the default dataset (budget 15 s)."""
    from toothpbd.analysis.analyse import analyse_dataset
    from toothpbd.data.ingest import ingest_dataset

    cfg = default_config()
    out = Path(tempfile.mkdtemp())
    record_dataset(out, cfg.dataset, cfg.rig, cfg.demonstrator, cfg.seed)
    t0 = time.perf_counter()
    ingested = ingest_dataset(out, cfg.validation, cfg.repair, cfg.align,
                              {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench})
    t1 = time.perf_counter()
    analyse_dataset(ingested.samples, ingested.setups, cfg.transform)
    t2 = time.perf_counter()
    shutil.rmtree(out)
    total = t2 - t0
    print(f"transform: ingest {t1 - t0:.2f} s + analysis {t2 - t1:.2f} s = {total:.2f} s on the "
          f"default dataset; budget 15 s -> {15.0 / total:.1f}x under budget "
          "(the stage adds its figures, ~3 s)")




_FIRST_ROTVEC = """
import time, numpy as np
from scipy.spatial.transform import Rotation
t0 = time.perf_counter()
import toothpbd.data._rotvec
t1 = time.perf_counter()
from toothpbd.data.rotations import as_rotvec
as_rotvec(Rotation.from_rotvec(np.array([[0.1, 0.2, 0.3]])))
print(t1 - t0, time.perf_counter() - t1)
"""


def bench_rotations(n: int = 20_000, repeats: int = 5) -> None:
    """``toothpbd.data.rotations`` against the scipy ``Rotation`` methods they reproduce, per
    rotation, on the same ``n`` rotations in one process (results compared bit for bit):
    the orientations of a recording of a few minutes at the pose rate. ``as_rotvec`` is
    the compiled loop the FCE's processes run (where Numba is loaded anyway); what it
    costs a fresh process (importing Numba with it, then its first call, compiling into
    an empty cache and loading the cached code) is why other processes call scipy's."""
    import subprocess

    import numpy as np
    from scipy.spatial.transform import Rotation

    import toothpbd.data._rotvec  # noqa: F401  (Numba loaded, as in the FCE: the compiled loop)
    from toothpbd.data.rotations import as_rotvec, compose, from_euler

    rng = np.random.default_rng(0)
    angles = rng.uniform(-np.pi, np.pi, size=(n, 3))
    p, q = Rotation.from_euler("ZYX", angles), Rotation.from_rotvec(rng.normal(size=(n, 3)))
    as_rotvec(p[:2])                                # compiled or loaded once

    def best(f) -> tuple[float, np.ndarray]:
        out = None
        cost = float("inf")
        for _ in range(repeats):
            t0 = time.process_time()
            out = f()
            cost = min(cost, time.process_time() - t0)
        return cost, out

    cases = [
        ("from_euler", lambda: from_euler("ZYX", angles).as_quat(canonical=False),
         lambda: Rotation.from_euler("ZYX", angles).as_quat(canonical=False)),
        ("compose", lambda: compose(p, q).as_quat(canonical=False),
         lambda: (p * q).as_quat(canonical=False)),
        ("as_rotvec", lambda: as_rotvec(p), lambda: p.as_rotvec()),
    ]
    parts = []
    for name, mine, theirs in cases:
        (tm, a), (ts, b) = best(mine), best(theirs)
        same = a.view(np.int64).tolist() == b.view(np.int64).tolist()
        parts.append(f"{name} {tm / n * 1e9:.0f} against {ts / n * 1e9:.0f} ns ({ts / tm:.0f}x, "
                     f"{'bit-identical' if same else 'DIFFERENT'})")
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        first = [[float(x) for x in subprocess.run(
            [sys.executable, "-c", _FIRST_ROTVEC], env=env, check=True, capture_output=True,
            text=True).stdout.split()] for _ in range(2)]
    print(f"rotations ({n} of them, per rotation, against scipy's Rotation): " + "; ".join(parts)
          + f"; the compiled as_rotvec in a fresh process: {first[1][0]:.2f} s importing Numba "
          f"with it, then its first call {first[0][1]:.2f} s compiling, {first[1][1]:.2f} s "
          "loading the cached code")


def bench_gmr(n_queries: int = 10_000) -> None:
    """GMR mean + covariance vs gmr.GMM.predict (means) and per-point condition().to_mvn()."""
    import gmr as gmr_lib
    import numpy as np

    from toothpbd.learning.gmr import conditioner, fit_gmm, gmr

    rng = np.random.default_rng(0)
    t = rng.uniform(0, 1, 3000)
    data = np.column_stack([t, np.sin(6 * t), np.cos(4 * t)]) + rng.normal(0, 0.05, (3000, 3))
    gmm, _ = fit_gmm(data, 4, seed=0)
    ref = gmr_lib.GMM(n_components=4, priors=gmm.weights, means=gmm.means,
                      covariances=gmm.covariances)
    xq = rng.uniform(0, 1, (n_queries, 1))
    cond = conditioner(gmm, [0], [1, 2])

    def best(fn, repeats=5):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return min(times)

    t_mine = best(lambda: gmr(cond, xq))
    t_means = best(lambda: ref.predict(np.array([0]), xq))
    n_slow = 300
    t0 = time.perf_counter()
    for i in range(n_slow):
        ref.condition(np.array([0]), xq[i]).to_mvn()
    t_slow = (time.perf_counter() - t0) * n_queries / n_slow
    print(f"gmr: mean+covariance for {n_queries} queries (3-D, K=4) {t_mine * 1e3:.1f} ms; "
          f"gmr.GMM.predict (means only) {t_means * 1e3:.1f} ms -> {t_means / t_mine:.1f}x "
          f"(target >= 1x); per-point condition().to_mvn() {t_slow:.2f} s (extrapolated from "
          f"{n_slow}) -> {t_slow / t_mine:.0f}x (target >= 100x)")


def bench_learn() -> None:
    """The learn_gmr stage body on the default dataset (budget 20 s)."""
    from toothpbd.pipeline.demonstrate import demonstrate
    from toothpbd.pipeline.learn import learn_gmr
    from toothpbd.pipeline.transform import transform

    cfg = default_config()
    root = Path(tempfile.mkdtemp())
    cfg.paths.raw_root = str(root / "raw")
    cfg.paths.processed_dir = str(root / "processed")
    cfg.paths.metrics_dir = str(root / "metrics")
    cfg.paths.plots_dir = str(root / "plots")
    cfg.paths.models_dir = str(root / "models")
    demonstrate(cfg)
    transform(cfg)
    t0 = time.perf_counter()
    learn_gmr(cfg)
    dt = time.perf_counter() - t0
    shutil.rmtree(root)
    print(f"learn_gmr: {dt:.1f} s on the default dataset with its figures; budget 20 s -> "
          f"{20.0 / dt:.1f}x under budget")




def bench_simulate(n_trials: int = 1000) -> None:
    """The closed loop at N = 1,000 against the plain-Python reference (target 10 M steps/s)."""
    import sys
    from dataclasses import replace

    import numpy as np

    sys.path.insert(0, str(REPO / "tests"))
    from sim_reference import simulate_one
    from test_simulate import models
    from toothpbd.simulation.closed_loop import simulate

    for jaw in ("plastic", "pig"):
        m = models(jaw)
        cfg = replace(default_config().simulate, duration_s=300.0, dwell_s=1.0)
        t0 = time.perf_counter()
        r = simulate(m, cfg, np.exp(np.random.default_rng(0).normal(0, 0.1, n_trials)),
                     keep=0)
        t_batch = time.perf_counter() - t0
        steps = float(np.sum(np.round(r.stop_time_s / cfg.dt_s)))      # until each stops
        lockstep = n_trials * float(np.round(r.stop_time_s.max() / cfg.dt_s))
        t0 = time.perf_counter()
        one = simulate_one(m, cfg, 1.0)
        t_ref = time.perf_counter() - t0
        ref_rate = round(one["stop_time_s"] / cfg.dt_s) / t_ref
        rate = steps / t_batch
        print(f"simulate {jaw}: N={n_trials} trials of up to {cfg.duration_s:.0f} s in "
              f"{t_batch:.2f} s (target: 1,000 300-s extractions in < 3 s); N x steps of the "
              f"longest trial: {lockstep / t_batch / 1e6:.1f} M trial-steps/s (target 10), "
              f"{rate / 1e6:.1f} M/s counting only the steps before each trial stops; scalar "
              f"reference {ref_rate / 1e3:.0f} k steps/s -> {rate / ref_rate:.0f}x")


_FIRST_STEP = """
import time, numpy as np
t0 = time.perf_counter()
from toothpbd.config import load_config
from toothpbd.world.rig import Tooth, sample_tooth
from toothpbd.world.rig_batch import TeethBatch, step_teeth
rig = load_config(conf_dir={conf!r}).rig
rng = np.random.default_rng(0)
teeth = [Tooth(sample_tooth("pig", "molar", rig, rng), rig) for _ in range(3)]
b = TeethBatch.of(teeth)
t1 = time.perf_counter()
step_teeth(b, rig, 0.0, np.array([0.1, -0.1, 0.2]), np.zeros(3), 1e-3, [rng] * 3, [[], [], []])
print(time.perf_counter() - t1)
"""


def bench_rig_step(n_teeth: int = 40, steps: int = 2000) -> None:
    """The FCE's compiled batch step of the rig teeth (``world.rig_batch.step_teeth``)
    against the scalar ``Tooth.step`` it reproduces, per tooth-step, on the same teeth and
    drive in one process (their torques compared bit for bit); and its first call in a
    fresh process, compiling (an empty Numba cache) and loading the cached code."""
    import math
    import subprocess

    import numpy as np
    from numba.typed import List

    from toothpbd.world.rig import Tooth, sample_tooth
    from toothpbd.world.rig_batch import TeethBatch, step_teeth

    rig = default_config().rig
    rng = np.random.default_rng(0)
    params = [sample_tooth(("pig", "plastic")[i % 2], "molar", rig, rng) for i in range(n_teeth)]
    dt = 1e-3
    t = np.arange(steps) * dt
    theta = (rng.uniform(0.2, 0.6, n_teeth)[:, None]
             * np.sin(2.0 * math.pi * rng.uniform(0.5, 1.5, n_teeth)[:, None] * t[None, :]))
    fz = np.where(np.sin(math.pi * t)[None, :] > 0, 15.0, 0.0) * np.ones((n_teeth, 1))

    def batched() -> tuple[float, np.ndarray]:
        teeth = [Tooth(p, rig) for p in params]
        b = TeethBatch.of(teeth)
        # as the batched robot holds them: one typed list for all the steps
        gens = List([np.random.default_rng(i) for i in range(n_teeth)])
        events = [tooth.events for tooth in teeth]
        out = np.empty((steps, n_teeth))
        t0 = time.process_time()
        for s in range(steps):
            out[s] = step_teeth(b, rig, s * dt, theta[:, s], fz[:, s], dt, gens, events)
        return time.process_time() - t0, out

    def scalar() -> tuple[float, np.ndarray]:
        teeth = [Tooth(p, rig) for p in params]
        gens = [np.random.default_rng(i) for i in range(n_teeth)]
        out = np.empty((steps, n_teeth))
        t0 = time.process_time()
        for s in range(steps):
            out[s] = [tooth.step(s * dt, float(theta[i, s]), float(fz[i, s]), dt, gens[i])
                      for i, tooth in enumerate(teeth)]
        return time.process_time() - t0, out

    batched()                                       # compiled or loaded once
    tb, got = min((batched() for _ in range(3)), key=lambda r: r[0])
    ts, want = min((scalar() for _ in range(3)), key=lambda r: r[0])
    same = got.view(np.int64).tolist() == want.view(np.int64).tolist()
    ticks = n_teeth * steps
    code = _FIRST_STEP.format(conf=str(REPO / "conf"))
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        first = [float(subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                      capture_output=True, text=True).stdout)
                 for _ in range(2)]
    print(f"rig step (FCE batch, {n_teeth} teeth x {steps} steps): compiled "
          f"{tb / steps * 1e6:.0f} us per step of the batch, {tb / ticks * 1e9:.0f} ns per "
          f"tooth-step; scalar Tooth.step {ts / ticks * 1e9:.0f} ns -> {ts / tb:.0f}x; "
          f"torques {'bit-identical' if same else 'DIFFERENT'}; its first call in a fresh "
          f"process: {first[0]:.1f} s compiling, {first[1]:.2f} s loading the cached code")


def bench_fce(parallel_trials: int = 40) -> None:
    """The default FCE: every hypothesis of params.yaml as its stage runs it (budget 60 s),
    and a hypothesis of ``parallel_trials`` trials with 2 processes against 1 in the same
    process (enough trials that the processes' start-up does not dominate)."""
    import subprocess
    import sys

    import yaml

    from toothpbd.experiments.experiment import run_experiment
    from toothpbd.pipeline.reproduce import fce_run

    models = REPO / "models"
    if not (models / "policy_pig_buccal.npz").exists():
        print("fce: skipped (no models/; run `make repro` first)")
        return
    names = yaml.safe_load((REPO / "params.yaml").read_text())["hypotheses"]
    root = Path(tempfile.mkdtemp())
    trials = 0
    t0 = time.perf_counter()
    for name in names:
        out = root / name
        subprocess.run([sys.executable, str(REPO / "stages" / "reproduce.py"),
                        f"hypothesis={name}", f"fce.out_dir={out}"], cwd=REPO, check=True,
                       capture_output=True)
        trials += len(list((out / "raw").glob("*_*")))
    total = time.perf_counter() - t0
    # a stage process's fixed cost: its imports and Hydra's composition of its config
    # (``--cfg job`` prints the job's config and returns before the stage runs)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, str(REPO / "stages" / "reproduce.py"), "--cfg", "job",
                    f"hypothesis={names[0]}"], cwd=REPO, check=True, capture_output=True)
    start = time.perf_counter() - t0
    print(f"fce: {len(names)} hypotheses, {trials} trials (run, recorded, analysed), each "
          f"stage in its own process: {total:.1f} s; budget 60 s -> {60.0 / total:.1f}x under "
          f"budget; a stage process's start-up alone (imports and Hydra's composition, "
          f"`--cfg job`) {start:.1f} s, {len(names)} of them {len(names) * start:.0f} s "
          f"({len(names) * start / total:.0%})")
    cfg = default_config(f"hypothesis={names[0]}", f"hypothesis.trials={parallel_trials}")
    timings = {}
    for n_jobs in (1, 2):
        d = root / f"jobs{n_jobs}"
        d.mkdir()
        t0 = time.perf_counter()
        exp = run_experiment(fce_run(cfg, n_jobs), models, d)
        timings[n_jobs] = time.perf_counter() - t0
    n = len(exp.trials)
    print(f"fce {names[0]}, {n} trials: 1 process {timings[1]:.2f} s, 2 processes "
          f"{timings[2]:.2f} s -> {timings[1] / timings[2]:.2f}x")
    shutil.rmtree(root)


def bench_sweep(n_sweep_jobs: int = 4, trials: int = 20) -> None:
    """A ``reproduce`` multirun of ``n_sweep_jobs`` jobs with the joblib launcher (the
    default for ``-m``: 2 jobs at a time) against the same jobs one after the other
    (``hydra/launcher=basic``, each job's trials in one process)."""
    import subprocess
    import sys

    models = REPO / "models"
    if not (models / "policy_pig_buccal.npz").exists():
        print("sweep: skipped (no models/; run `make repro` first)")
        return
    seeds = ",".join(str(i) for i in range(n_sweep_jobs))
    common = [sys.executable, str(REPO / "stages" / "reproduce.py"), "-m",
              "hypothesis=h1_working_policy", f"hypothesis.trials={trials}", f"seed={seeds}",
              f"paths.models_dir={models}", "execution.n_jobs=1"]
    timings = {}
    for launcher in ("basic", "local"):
        root = Path(tempfile.mkdtemp())
        t0 = time.perf_counter()
        subprocess.run([*common, f"hydra/launcher={launcher}",
                        f"hydra.sweep.dir={root / 'sweep'}"], cwd=root, check=True,
                       capture_output=True)
        timings[launcher] = time.perf_counter() - t0
        jobs = len(list((root / "sweep").glob("*/metrics.json")))
        assert jobs == n_sweep_jobs, (launcher, jobs)
        shutil.rmtree(root)
    print(f"sweep: {n_sweep_jobs} jobs of {trials} trials: one after the other "
          f"{timings['basic']:.1f} s, joblib (2 at a time) {timings['local']:.1f} s -> "
          f"{timings['basic'] / timings['local']:.2f}x")


def _spin(n: int) -> float:
    s = 0.0
    for i in range(n):
        s += i * 0.5
    return s


def bench_parallel_ceiling(n: int = 6_000_000, tasks: int = 4) -> float:
    """What 2 processes give on this machine for pure CPU work that shares nothing
    (the same joblib backend as the FCE): the ceiling the FCE's and the sweep's
    ratios are read against (2.0 on two idle physical cores; less where the
    virtual cores share a physical one or the host is busy)."""
    from joblib import Parallel, delayed

    t0 = time.perf_counter()
    for _ in range(tasks):
        _spin(n)
    serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    Parallel(n_jobs=2, backend="multiprocessing")(delayed(_spin)(n) for _ in range(tasks))
    parallel = time.perf_counter() - t0
    ratio = serial / parallel
    print(f"parallel ceiling: {tasks} tasks of pure CPU work, 1 process {serial:.2f} s, "
          f"2 processes {parallel:.2f} s -> {ratio:.2f}x (what this machine gives 2 "
          "processes; the FCE and sweep ratios below are read against it)")
    return ratio


def bench_csv_reader(rows: int = 30_000, repeats: int = 5) -> None:
    """A lab's wrench CSV of ``rows`` rows read by ``read_csv_stream`` (every check of
    docs/recording-format.md) against the ``pandas.read_csv`` call it starts with, and its
    scan for an empty cell (a row with fewer cells than the header reads as empty cells),
    ``has_empty_cell``, against comparing the table's object array with ""."""
    import numpy as np
    import pandas as pd

    from toothpbd.data.recording import STREAM_COLUMNS, has_empty_cell, read_csv_stream

    cols = STREAM_COLUMNS["wrench"]
    rng = np.random.default_rng(0)
    frame = pd.DataFrame(rng.normal(size=(rows, len(cols))), columns=list(cols))
    frame["t_s"] = np.arange(rows) / 500.0
    path = Path(tempfile.mkdtemp()) / "wrench.csv"
    try:
        frame.to_csv(path, index=False)
        ours, theirs, scan, whole = [], [], [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            stream, problems = read_csv_stream(path, "wrench")
            ours.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            raw = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
            theirs.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            found = has_empty_cell(raw)
            scan.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            found_whole = bool((raw.to_numpy() == "").any())
            whole.append(time.perf_counter() - t0)
        assert found is found_whole is False
        assert stream is not None and not problems
        assert np.array_equal(stream.data.to_numpy(), frame[list(cols)].to_numpy())
    finally:
        shutil.rmtree(path.parent)
    print(f"CSV stream ({rows} rows, {len(cols)} columns): read_csv_stream {min(ours):.3f} s, "
          f"its pandas.read_csv {min(theirs):.3f} s -> {min(ours) / min(theirs):.2f}x the "
          f"parse alone; the scan for an empty cell {1e3 * min(scan):.1f} ms "
          f"({100 * min(scan) / min(ours):.0f} % of the read), the whole table's object "
          f"array compared with \"\" {1e3 * min(whole):.1f} ms -> "
          f"{min(whole) / min(scan):.0f}x")


def bench_boschloo(repeats: int = 50) -> None:
    """Boschloo's one-sided p of one 20 + 20 table by ``scipy.stats.boschloo_exact``
    against the verdict's (``stats.unpaired``), which keeps it per table: every job of a
    sweep tests the thesis's counts again, and a robustness map's grid points repeat
    outcomes."""
    from scipy import stats as sps

    from toothpbd.experiments.stats import unpaired

    table = [[9, 2], [11, 18]]        # 9/20 against 2/20, columns treatment / control
    t0 = time.perf_counter()
    ref = [sps.boschloo_exact(table, alternative="greater").pvalue for _ in range(5)]
    scipy_each = (time.perf_counter() - t0) / 5
    unpaired(2, 20, 9, 20, "above", 0.05, 0.25, "boschloo")
    t0 = time.perf_counter()
    for _ in range(repeats):
        r = unpaired(2, 20, 9, 20, "above", 0.05, 0.25, "boschloo")
    ours_each = (time.perf_counter() - t0) / repeats
    assert r.p_value == ref[0]
    print(f"Boschloo's p of one 20 + 20 table: scipy {1e3 * scipy_each:.1f} ms a call, the "
          f"verdict's whole test with the p kept per table {1e3 * ours_each:.2f} ms -> "
          f"{scipy_each / ours_each:.0f}x (the same p, to the bit)")


def bench_pipeline(full: bool = False) -> None:
    """A no-op `dvc repro` of this checkout (budget 3 s), when `make repro` has brought it
    up to date (`dvc status` clean; otherwise skipped, as a repro would run stages here);
    with ``full`` (``--pipeline``) first `dvc repro` of the whole chain in a fresh clone,
    which is what `make repro` does and takes as long (the README gives its time)."""
    import json
    import subprocess

    dvc = str(Path(sys.executable).parent / "dvc")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    if full:
        root = Path(tempfile.mkdtemp())
        repo = root / "clone"
        subprocess.run(["git", "clone", "-q", str(REPO), str(repo)], check=True)
        t0 = time.perf_counter()
        subprocess.run([dvc, "repro"], cwd=repo, env=env, check=True, capture_output=True)
        full_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        subprocess.run([dvc, "repro"], cwd=repo, env=env, check=True, capture_output=True)
        noop = time.perf_counter() - t0
        shutil.rmtree(root)
        print(f"dvc repro of the whole chain in a fresh clone: {full_s:.0f} s; no-op dvc repro "
              f"{noop:.1f} s (budget 3 s -> {3.0 / noop:.1f}x under)")
        return
    status = subprocess.run([dvc, "status", "--json"], cwd=REPO, env=env, check=False,
                            capture_output=True, text=True)
    if status.returncode != 0 or json.loads(status.stdout or "{}"):
        print("no-op dvc repro: skipped (this checkout is not up to date: `dvc status`; run "
              "`make repro` first)")
        return
    times = []
    for _ in range(2):   # the first may hash files whose times changed; the second may not
        t0 = time.perf_counter()
        subprocess.run([dvc, "repro"], cwd=REPO, env=env, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    # the baseline: DVC reading dvc.lock and the params files with ruamel.yaml's pure-Python
    # parser, as without ruamel.yaml.clib (its C parser is hidden from the import)
    pure = ("import sys; sys.modules['_ruamel_yaml'] = None; from dvc.cli import main; "
            "sys.exit(main(['repro']))")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", pure], cwd=REPO, env=env, check=True,
                   capture_output=True)
    pure_s = time.perf_counter() - t0
    print(f"no-op dvc repro of this checkout: {times[0]:.1f} s, then {times[1]:.1f} s "
          f"(budget 3 s -> {3.0 / times[1]:.1f}x); with ruamel.yaml's pure-Python parser "
          f"{pure_s:.1f} s ({pure_s / times[1]:.1f}x slower); the whole chain: `make repro` "
          "(README), or `benchmarks/run.py --pipeline` for a fresh clone's")


def main() -> None:
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    bench_demonstrate()
    bench_changepoints()
    bench_pelt()
    bench_transform()
    bench_rotations()
    bench_gmr()
    bench_learn()
    bench_simulate()
    bench_rig_step()
    bench_parallel_ceiling()
    bench_csv_reader()
    bench_boschloo()
    bench_fce()
    bench_fce_throughput()
    bench_sweep_check()
    bench_sweep_wall()
    bench_sweep()
    bench_pipeline(full="--pipeline" in sys.argv[1:])


if __name__ == "__main__":
    main()
