"""Benchmarks, printed as ratios against a budget or a baseline measured in the same process.

Run with ``make bench``. Quote results with the machine (2 cores here).
"""

from __future__ import annotations

import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from toothpbd.config import register_configs
from toothpbd.recorder import record_dataset

REPO = Path(__file__).resolve().parents[1]


def default_config():
    register_configs()
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        return OmegaConf.to_object(compose(config_name="config"))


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
    """Binary segmentation vs ruptures.Binseg(model="l2", jump=5), 30,000 samples, 80 splits."""
    import ruptures as rpt

    from toothpbd.segment import binseg_l2

    signal, _ = rpt.pw_constant(30_000, 1, 80, noise_std=1.0, seed=0)
    t0 = time.perf_counter()
    reference = rpt.Binseg(model="l2", jump=5).fit(signal).predict(n_bkps=80)
    t_ref = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        mine = binseg_l2(signal, 80, jump=5)
        times.append(time.perf_counter() - t0)
    same = mine == reference
    best = min(times)
    print(f"change points: binseg_l2 {best * 1e3:.1f} ms, ruptures Binseg {t_ref:.2f} s -> "
          f"{t_ref / best:.0f}x faster (target 200x); identical breakpoints: {same}")
    if not same:
        raise SystemExit("breakpoints differ from ruptures")


def bench_transform() -> None:
    """The transform stage's analysis on the default dataset (budget 15 s)."""
    from toothpbd.analysis import analyse_dataset
    from toothpbd.ingest import ingest_dataset

    cfg = default_config()
    out = Path(tempfile.mkdtemp())
    record_dataset(out, cfg.dataset, cfg.rig, cfg.demonstrator, cfg.seed)
    t0 = time.perf_counter()
    ingested = ingest_dataset(out, cfg.validation, cfg.repair, cfg.align)
    t1 = time.perf_counter()
    analyse_dataset(ingested.samples, ingested.setups, cfg.transform)
    t2 = time.perf_counter()
    shutil.rmtree(out)
    total = t2 - t0
    print(f"transform: ingest {t1 - t0:.2f} s + analysis {t2 - t1:.2f} s = {total:.2f} s on the "
          f"default dataset; budget 15 s -> {15.0 / total:.1f}x under budget "
          "(the stage adds its figures, ~3 s)")


def main() -> None:
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    bench_demonstrate()
    bench_changepoints()
    bench_transform()


if __name__ == "__main__":
    main()
