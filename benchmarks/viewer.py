"""Viewer benchmarks in headless Debian chromium (Playwright): printed, never asserted.

- a dataset index of 100 demonstrations: time from navigation until every Bokeh
  document is idle (drawn), against the 2 s goal and against a one-figure Bokeh
  page loaded in the same browser (the cost of BokehJS itself);
- a 5-minute demonstration (pose 100 Hz, wrench 500 Hz): page size against the
  5 MB budget, time to build it and time until drawn.

Run: ``.venv/bin/python benchmarks/viewer.py`` (needs ``chromium``, as the browser
tests do). Quote results with the machine (2 cores here).
"""

from __future__ import annotations

import platform
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from bokeh.plotting import figure

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

import browser  # noqa: E402  (tests/browser.py: the browser tests' driver)
from toothpbd.config import load_config  # noqa: E402
from toothpbd.reporting.demo_record import read_record  # noqa: E402
from toothpbd.reporting.indexes import dataset_page, summary_row  # noqa: E402
from toothpbd.reporting.page import render_page, write_page  # noqa: E402
from toothpbd.reporting.viewer import demo_page  # noqa: E402
from toothpbd.world.kinematic import generate_demo, write_demo  # noqa: E402
from toothpbd.world.recorder import record_dataset  # noqa: E402

MB = 1024 * 1024


def _load(ctx, path: Path, repeats: int) -> float:
    """Best time (s) of ``repeats`` loads of ``path`` until drawn."""
    best = float("inf")
    for _ in range(repeats):
        loaded = browser.open_page(ctx, path)
        assert not loaded.errors, loaded.errors
        best = min(best, loaded.seconds)
        loaded.page.close()
    return best


def _index_rows(tmp: Path, cfg, n: int) -> list[dict]:
    """``n`` rows of a dataset index: the rig's two fixture demonstrations' rows, renamed."""
    out = tmp / "fixture"
    fixture = load_config("dataset=fixture", conf_dir=REPO / "conf")
    record_dataset(out, fixture.dataset, cfg.rig, cfg.demonstrator, cfg.seed)
    base = []
    for d in sorted(p for p in out.iterdir() if (p / "setup.yaml").exists()):
        r = read_record(d, cfg.validation, cfg.repair, cfg.align,
                        {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench}, cfg.transform)
        base.append(summary_row(r, f"demos/{d.name}.html"))
    rng = np.random.default_rng(0)
    rows = []
    for i in range(n):
        row = dict(base[i % len(base)])
        row["demo_id"] = f"{row['jaw']}_{i:03d}"
        row["href"] = f"demos/{row['demo_id']}.html"
        row["duration_s"] *= float(rng.uniform(0.7, 1.3))
        row["primitives"] += int(rng.integers(-4, 5))
        rows.append(row)
    return rows


def main() -> None:
    cfg = load_config(conf_dir=REPO / "conf")
    print(f"machine: {platform.machine()}, {platform.python_version()}, chromium headless")
    with tempfile.TemporaryDirectory() as d, browser.browser() as ctx:
        tmp = Path(d)
        one = figure(width=300, height=200, name="panel:one")
        one.line([0, 1, 2], [0, 1, 0])
        write_page(render_page("baseline", [("bokeh", one)]), tmp / "baseline.html")
        base = _load(ctx, tmp / "baseline.html", 5)

        rows = _index_rows(tmp, cfg, 100)
        t0 = time.perf_counter()
        write_page(dataset_page("bench", rows, None, "100 demonstrations"), tmp / "index.html")
        build = time.perf_counter() - t0
        index = _load(ctx, tmp / "index.html", 5)
        size = (tmp / "index.html").stat().st_size / MB
        print(f"dataset index, 100 demonstrations: built in {build:.2f} s, {size:.2f} MB; "
              f"drawn in {index:.2f} s (best of 5) -> goal 2 s: {2.0 / index:.1f}x under; "
              f"{index / base:.2f}x a one-figure page ({base:.2f} s)")

        k = replace(load_config("dataset=kinematic", conf_dir=REPO / "conf").dataset.kinematic,
                    duration_s=300.0, pose_rate_hz=100.0, wrench_rate_hz=500.0)
        demo = write_demo(generate_demo("demo_5min", k, np.random.default_rng(0)), tmp / "ds")
        t0 = time.perf_counter()
        r = read_record(demo, cfg.validation, cfg.repair, cfg.align,
                        {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench}, cfg.transform)
        text = demo_page(r, cfg.viewer.max_points)
        build = time.perf_counter() - t0
        path = write_page(text, tmp / "demo.html")
        size = path.stat().st_size / MB
        drawn = _load(ctx, path, 3)
        print(f"5-minute demonstration ({len(r.pose)} pose, {len(r.wrench)} wrench rows): "
              f"{size:.2f} MB -> budget 5 MB: {5.0 / size:.1f}x under; built (read, analysed, "
              f"page) in {build:.2f} s; drawn in {drawn:.2f} s (best of 3), "
              f"{drawn / base:.2f}x a one-figure page")


if __name__ == "__main__":
    main()
