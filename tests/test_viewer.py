"""The viewer's pages: what they show is what the recordings, the pipeline's tables
and the truth sidecar hold; they are small, deterministic and self-contained.

Browser behaviour (rendering, linked cursor, zoom) is in test_viewer_browser.py.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import CFG, TOPICS, default_config
from toothpbd.analysis.analyse import analyse_dataset
from toothpbd.cli import main
from toothpbd.data.ingest import ingest_dataset
from toothpbd.data.recording import load_truth
from toothpbd.reporting.decimate import minmax_indices
from toothpbd.reporting.demo_record import mark_counts, read_record, select_processed
from toothpbd.reporting.page import canonical_ids
from toothpbd.reporting.viewer import demo_layout, demo_page
from toothpbd.world.kinematic import generate_demo, write_demo
from viewer_pages import rig_dataset as build_rig_dataset

MB = 1024 * 1024


def record(demo_dir: Path, cfg=CFG, processed=None):
    return read_record(demo_dir, cfg.validation, cfg.repair, cfg.align, TOPICS, cfg.transform,
                       processed)


def kinematic_demo(root: Path, demo_id: str = "demo_00", seed: int = 0, **overrides) -> Path:
    k = replace(default_config("dataset=kinematic").dataset.kinematic, **overrides)
    return write_demo(generate_demo(demo_id, k, np.random.default_rng(seed)), root)


@pytest.fixture(scope="module")
def rig_dataset(tmp_path_factory) -> Path:
    """Two rig demonstrations (pig, plastic) with their truth sidecars."""
    return build_rig_dataset(tmp_path_factory)


# ----------------------------------------------------------------- decimation


def test_decimation_keeps_each_buckets_extremes_and_nothing_beyond_the_budget():
    rng = np.random.default_rng(3)
    n, max_points = 50_000, 2_000
    t = np.cumsum(rng.uniform(0.5, 1.5, n)) * 0.002
    v = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    v[rng.integers(0, n, 50), 1] = np.nan
    idx = minmax_indices(t, v, max_points)
    assert len(idx) <= max_points and idx[0] == 0 and idx[-1] == n - 1
    assert np.all(np.diff(idx) > 0)
    # brute force: every bucket's min and max of every channel are shown
    n_buckets = (max_points - 2) // 6
    edges = np.linspace(t[0], t[-1], n_buckets + 1)
    kept = set(idx.tolist())
    for b in range(n_buckets):
        m = np.flatnonzero((t >= edges[b]) & ((t < edges[b + 1]) | (b == n_buckets - 1)))
        for c in range(3):
            seg = v[m, c]
            assert np.nanmin(seg) in v[[i for i in m if i in kept], c]
            assert np.nanmax(seg) in v[[i for i in m if i in kept], c]
    # below the budget, every sample is shown
    assert np.array_equal(minmax_indices(t[:100], v[:100], max_points), np.arange(100))


# -------------------------------------------------------- quality-control marks


def _damage(demo_dir: Path) -> dict:
    """Damage a recording at known places; return those places (pose clock)."""
    pose = pd.read_parquet(demo_dir / "pose.parquet")
    wrench = pd.read_parquet(demo_dir / "wrench.parquet")
    offset = 0.35   # the kinematic fixture's clock_offset_s
    dup_rows = [200, 900]
    gone_rows = [1500, 1501]    # a hole of two pose rows, filled by insertion
    nan_rows = [700, 701, 702]  # a NaN run in the wrench's fz_N, filled
    truth = {"duplicate_dropped": sorted(pose["t_s"].iloc[dup_rows].tolist()),
             "row_inserted": sorted(pose["t_s"].iloc[gone_rows].tolist()),
             "value_filled": sorted((wrench["t_s"].iloc[nan_rows] - offset).tolist())}
    wrench.loc[nan_rows, "fz_N"] = np.nan
    # the wrench starts 0.5 s late: the pose rows before it cannot be aligned
    late = wrench["t_s"].iloc[0] + 0.5
    t_pose = pose["t_s"].to_numpy()
    truth["dropped_outside_overlap"] = sorted(t_pose[t_pose < late - offset].tolist())
    wrench = wrench[wrench["t_s"] >= late]
    pose = pd.concat([pose.drop(index=gone_rows), pose.iloc[dup_rows]]).sort_values(
        "t_s", kind="stable")
    pose.to_parquet(demo_dir / "pose.parquet", index=False)
    wrench.to_parquet(demo_dir / "wrench.parquet", index=False)
    return truth


def test_qc_marks_are_the_rows_repaired_and_dropped_at_their_times(tmp_path):
    demo = kinematic_demo(tmp_path / "ds", duration_s=30.0, pose_rate_hz=100.0,
                          wrench_rate_hz=200.0, timestamp_jitter_s=0.0)
    truth = _damage(demo)
    cfg = default_config("repair.drop_duplicate_rows=true", "repair.fill_gaps_max_samples=3")
    r = record(demo, cfg)
    assert not r.problems, r.problems
    for kind, times in truth.items():
        got = sorted(r.marks.loc[r.marks["kind"] == kind, "t_s"].tolist())
        assert np.allclose(got, times, atol=1e-9), kind
    # the same counts as the transform stage's ingestion puts in metrics/transform.json
    qc = ingest_dataset(tmp_path / "ds", cfg.validation, cfg.repair, cfg.align,
                        TOPICS).qc["demos"]["demo_00"]
    mc = mark_counts(r.marks)
    assert mc["duplicate_dropped"] == sum(v["duplicate_rows_dropped"]
                                          for v in qc["repairs"].values())
    assert mc["value_filled"] == sum(v["values_filled"] for v in qc["repairs"].values())
    assert mc["row_inserted"] == sum(v["rows_inserted"] for v in qc["repairs"].values())
    assert mc["dropped_outside_overlap"] == qc["alignment"]["rows_dropped_outside_overlap"]
    assert r.counts["alignment"] == qc["alignment"]


def test_an_invalid_recording_is_shown_with_its_problems_not_raised(tmp_path):
    demo = kinematic_demo(tmp_path / "ds", duration_s=20.0)
    pose = pd.read_parquet(demo / "pose.parquet")
    t_bad = float(pose["t_s"].iloc[300])
    pose.loc[300:302, "x_m"] = np.nan
    pose.to_parquet(demo / "pose.parquet", index=False)
    r = record(demo)
    assert r.problems and r.processed is None and "invalid" in r.analysis_error
    problems = r.marks[r.marks["kind"] == "problem"]
    assert np.isclose(problems["t_s"].min(), t_bad)
    text = demo_page(r, CFG.viewer.max_points)
    assert "column x_m" in text and "[null]" in text


# ------------------------------------------------------- what the panels show


def test_processed_tables_truth_and_marks_are_what_the_page_draws(rig_dataset):
    ing = ingest_dataset(rig_dataset, CFG.validation, CFG.repair, CFG.align, TOPICS)
    res = analyse_dataset(ing.samples, ing.setups, CFG.transform)
    demo = "plastic_00"
    proc = select_processed(res.samples, res.primitives, res.changepoints, demo, "processed")
    r = record(rig_dataset / demo, processed=proc)
    truth = load_truth(rig_dataset, demo)
    layout, shown, layers = demo_layout(r, CFG.viewer.max_points)
    by_key = {layer.key: layer for layer in layers}
    # the truth overlay is the sidecar's
    assert np.allclose(by_key["truth_primitive"].x0,
                       [p["t_start_s"] for p in truth["primitives"]])
    assert np.allclose(by_key["truth_task"].x0, [truth["demonstrator"]["rock_start_s"],
                                                 truth["demonstrator"]["rock_end_s"]])
    cps = [p["change_point_s"] for p in truth["primitives"] if p["change_point_s"] is not None]
    assert np.allclose(by_key["truth_changepoint"].x0, cps)
    # the found primitives and change points are the analysis's
    d = res.primitives[res.primitives["demo_id"] == demo]
    lingual = np.sort(d.loc[d["side"] == "lingual", "t_start_s"])
    assert np.allclose(np.sort(by_key["primitive_lingual"].x0), lingual)
    cp = res.changepoints[res.changepoints["demo_id"] == demo]
    found = np.concatenate([v.x0 for k, v in by_key.items() if k.startswith("changepoint_")])
    assert np.allclose(np.sort(found), np.sort(cp["t_s"]))
    # trimming: the spans before and after the analysed samples
    trim = by_key["trimmed"]
    s = res.samples[res.samples["demo_id"] == demo]
    assert np.isclose(trim.x1[0], s["t_s"].iloc[0]) and np.isclose(trim.x0[1], s["t_s"].iloc[-1])
    # every displayed angle sample is a processed one (decimated for display only)
    assert shown["processed"][0] == len(s)
    panel = next(m for m in layout.references() if getattr(m, "name", "") == "panel:angle")
    line_src = {rr.data_source for rr in panel.renderers if hasattr(rr, "data_source")
                and "ox_rad" in rr.data_source.data}
    assert len(line_src) == 1
    data = line_src.pop().data
    rows = np.searchsorted(s["t_s"].to_numpy(), data["t"])
    assert np.array_equal(s["t_s"].to_numpy()[rows], data["t"])
    assert np.array_equal(s["ox_rad"].to_numpy()[rows], data["ox_rad"])


def test_a_recording_missing_from_the_processed_tables_is_analysed_for_its_page(rig_dataset):
    r = record(rig_dataset / "pig_00")
    assert r.processed is not None and "analysed for this page" in r.processed.source
    ing = ingest_dataset(rig_dataset, CFG.validation, CFG.repair, CFG.align, TOPICS,
                         only=["pig_00"])
    res = analyse_dataset(ing.samples, ing.setups, CFG.transform)
    assert np.array_equal(r.processed.samples["ox_rad"].to_numpy(),
                          res.samples["ox_rad"].to_numpy())


def test_change_points_are_drawn_per_kind_and_method(rig_dataset):
    """A change-point table with more kinds and a ``method`` column (a baseline beside a
    new method) gets one layer of marks per kind and method."""
    ing = ingest_dataset(rig_dataset, CFG.validation, CFG.repair, CFG.align, TOPICS,
                         only=["pig_00"])
    res = analyse_dataset(ing.samples, ing.setups, CFG.transform)
    cp = res.changepoints.copy()
    cp["method"] = np.where(np.arange(len(cp)) % 2 == 0, "alg1", "pelt")
    extra = cp.iloc[:2].assign(kind="yield", method="pelt")
    cp = pd.concat([cp, extra], ignore_index=True)
    proc = select_processed(res.samples, res.primitives, cp, "pig_00", "processed")
    _, _, layers = demo_layout(record(rig_dataset / "pig_00", processed=proc),
                               CFG.viewer.max_points)
    found = {layer.key: layer for layer in layers if layer.key.startswith("changepoint_")}
    for (kind, method), g in cp.groupby(["kind", "method"]):
        assert np.array_equal(np.sort(found[f"changepoint_{kind}_{method}"].x0),
                              np.sort(g["t_s"].to_numpy()))
    assert len(found) == cp.groupby(["kind", "method"]).ngroups
    assert len({found[k].colour for k in found if "yield" in k} | {
        found[k].colour for k in found if "movement" in k}) == 2


# ------------------------------------------------------- size and determinism


def test_a_five_minute_demonstration_page_is_under_5_MB_and_says_it_is_decimated(tmp_path):
    demo = kinematic_demo(tmp_path / "ds", duration_s=300.0, pose_rate_hz=100.0,
                          wrench_rate_hz=500.0)
    r = record(demo)
    assert r.processed is not None and r.duration_s > 299
    text = demo_page(r, CFG.viewer.max_points)
    assert len(text.encode()) <= 5 * MB
    assert "Decimated for display only" in text
    # the budget is what keeps it small: every sample would not fit
    assert len(demo_page(r, 10**7).encode()) > 5 * MB


def test_the_same_inputs_give_the_same_bytes_in_any_process(tmp_path):
    demo = kinematic_demo(tmp_path / "ds", duration_s=20.0)
    first = demo_page(record(demo), CFG.viewer.max_points)
    demo_page(record(kinematic_demo(tmp_path / "other", seed=1)), CFG.viewer.max_points)
    again = demo_page(record(demo), CFG.viewer.max_points)
    assert first == again
    out = subprocess.run([sys.executable, "-m", "toothpbd.cli", "view", str(demo), "--out",
                          str(tmp_path / "v")], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "v" / "demo_00.html").read_text(encoding="utf-8") == first
    uuids = set(re.findall(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}",
                           first))
    assert uuids and all(u.startswith("00000000-0000-4000-8000-") for u in uuids)


def test_canonical_ids_rename_by_first_appearance_only_ids():
    text = ('{"id":"p1007","a":{"id":"p1003"},"b":"p1007","roots":{"p1003":"x"},'
            '"c":"p99","uuid":"9b2c7e1a-0f3d-4c2b-9a1e-3d5f6a7b8c9d"}')
    assert canonical_ids(text) == (
        '{"id":"p1","a":{"id":"p2"},"b":"p1","roots":{"p2":"x"},"c":"p99",'
        '"uuid":"00000000-0000-4000-8000-000000000001"}')


# ---------------------------------------------------------------- the CLI


def test_view_writes_a_dataset_index_linking_every_demonstration(rig_dataset, tmp_path):
    out = tmp_path / "v"
    assert main(["view", str(rig_dataset), "--out", str(out)]) == 0
    index = (out / "index.html").read_text(encoding="utf-8")
    for demo in ("pig_00", "plastic_00"):
        assert f'href="demos/{demo}.html"' in index
        page = (out / "demos" / f"{demo}.html").read_text(encoding="utf-8")
        assert 'href="../index.html"' in page and "truth: primitive start" in page


def test_view_reads_the_processed_tables_of_the_dataset_metrics_name(rig_dataset, tmp_path):
    processed, metrics = tmp_path / "processed", tmp_path / "metrics"
    processed.mkdir()
    metrics.mkdir()
    ing = ingest_dataset(rig_dataset, CFG.validation, CFG.repair, CFG.align, TOPICS)
    res = analyse_dataset(ing.samples, ing.setups, CFG.transform)
    # mark the tables: a page drawn from them shows the mark
    res.samples.assign(ox_rad=res.samples["ox_rad"] + 10.0).to_parquet(
        processed / CFG.paths.files.samples, index=False)
    res.primitives.to_parquet(processed / CFG.paths.files.primitives, index=False)
    res.changepoints.to_parquet(processed / CFG.paths.files.changepoints, index=False)
    (metrics / CFG.paths.files.transform_metrics).write_text(json.dumps(
        {"dataset": rig_dataset.name, "qc": ing.qc}))
    out = tmp_path / "v"
    assert main(["view", str(rig_dataset), "--out", str(out), "-o",
                 f"paths.processed_dir={processed}", "-o", f"paths.metrics_dir={metrics}"]) == 0
    index = (out / "index.html").read_text(encoding="utf-8")
    assert f"analysed signals from {processed}" in index and "pose_rows_read" in index
    page = (out / "demos" / "pig_00.html").read_text(encoding="utf-8")
    assert f"<td>{processed}</td>" in page


def test_view_rejects_a_path_that_is_no_recording(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["view", str(tmp_path / "empty")]) == 1   # no data: cli.EXIT_INVALID
    assert "not a demonstration" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "missing")]) == 1
