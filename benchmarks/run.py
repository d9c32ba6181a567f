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


def main() -> None:
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    bench_demonstrate()


if __name__ == "__main__":
    main()
