"""Batched FCE trials (robots, rig and control node stepped together) against the per-trial
reference path: the same recordings, byte for byte, and the same trial table, whatever the
batch a trial is in."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import default_config
from toothpbd.data.ingest import ingest_dataset
from toothpbd.errors import RecordingError
from toothpbd.experiments.control_node import policy_shapes
from toothpbd.experiments.experiment import run_experiment
from toothpbd.experiments.trials import (
    batches,
    run_trial,
    run_trial_batch,
    write_recordings,
)
from toothpbd.pipeline.reproduce import fce_run
from toothpbd.world.rig import sample_tooth


def _trial_set(models_dir: Path):
    """Trials of several policies on both jaws, some of them on teeth made to come out or
    to fracture early (a tooth that loosens at once; a weak root), so that the runs end at
    different ticks."""
    cfg = fce_run(default_config("hypothesis=h3_fz_crucial"), 1)
    base = cfg.fce.policy
    shapes = policy_shapes(models_dir, base.shape)
    pig = replace(base, jaw="pig", lingual_goal_rad=0.35, buccal_goal_rad=0.3)
    policies = [base, replace(base, fz_mode="none"), replace(base, fz_mode="constant"),
                pig, replace(pig, fz_mode="none")]
    trials = []
    for i in range(14):
        policy = policies[i % len(policies)]
        rng = np.random.default_rng(np.random.SeedSequence([7, i]))
        params = sample_tooth(policy.jaw, policy.tooth, cfg.rig, rng)
        if i in (0, 5, 10):     # loosens within a few pushes, then pulled out
            params = replace(params, damage_rate=params.damage_rate * 50.0)
        if i in (2, 3, 8):      # a root that breaks under the first pushes
            params = replace(params, root_fracture_torque_Nm=0.3)
        trials.append((f"t_{i:02d}", params, policy, shapes, (7, 0, i)))
    return cfg, trials


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def _bits(df: pd.DataFrame) -> dict:
    """Every column of ``df``, floats as their bit patterns (-0.0 is not 0.0)."""
    return {c: (df[c].to_numpy().view(np.int64).tolist() if df[c].dtype == np.float64
                else df[c].tolist()) for c in df.columns}


@pytest.fixture(scope="module")
def reference(models_dir, tmp_path_factory):
    cfg, trials = _trial_set(models_dir)
    ref = [run_trial(tid, params, policy, cfg, shapes, seed)
           for tid, params, policy, shapes, seed in trials]
    out = tmp_path_factory.mktemp("reference")
    write_recordings(ref, out)
    return cfg, trials, ref, out


def test_the_reference_trials_end_in_every_way(reference):
    """The set covers teeth extracted and roots fractured before the last primitive, and
    full runs, on both jaws and with every F_z mode."""
    cfg, trials, ref, _ = reference
    last = cfg.fce.policy.max_primitives
    ends = {(r["truth"]["outcome"]["extracted"], r["truth"]["outcome"]["root_fracture"],
             len(r["node"]) < last) for r in ref}
    assert (True, False, True) in ends or (True, True, True) in ends    # out early
    assert (False, True, True) in ends                                  # fractured early
    assert (False, False, False) in ends                                # ran to the end
    assert {t[2].jaw for t in trials} == {"pig", "plastic"}
    assert {t[2].fz_mode for t in trials} == {"periodic", "none", "constant"}
    # the compiled steps draw the cracks from each trial's generator: some teeth crack
    assert sum(len(r["truth"]["events"].get("crack", [])) for r in ref) >= 5


@pytest.mark.parametrize("size", [1, 7, 14])
def test_batched_trials_are_the_per_trial_trials_byte_for_byte(reference, tmp_path, size):
    cfg, trials, ref, ref_dir = reference
    got = []
    for s in range(0, len(trials), size):
        got += run_trial_batch(trials[s:s + size], cfg)
    write_recordings(got, tmp_path)
    assert _files(tmp_path) == _files(ref_dir)      # pose, wrench, setup.yaml, truth
    for a, b in zip(ref, got, strict=True):
        assert a["trial_id"] == b["trial_id"]
        assert a["clipped"] == b["clipped"]
        for key in ("commands", "actual", "node"):
            assert list(a[key].columns) == list(b[key].columns)
            assert _bits(a[key]) == _bits(b[key]), (a["trial_id"], key)
        assert json.dumps(a["truth"], sort_keys=True, default=np.ndarray.tolist) == \
            json.dumps(b["truth"], sort_keys=True, default=np.ndarray.tolist)


def test_batches_group_the_trials_by_the_timing_of_their_primitives(models_dir):
    cfg, trials = _trial_set(models_dir)
    long = replace(trials[0][2], max_primitives=24)
    jobs = [(tid, "a", k, params, long if k % 3 == 0 else policy, cfg, shapes, seed, None)
            for k, (tid, params, policy, shapes, seed) in enumerate(trials)]
    for size, n_jobs in [(64, 1), (4, 1), (64, 2), (1, 2)]:
        groups = batches(jobs, size, n_jobs)
        assert sorted(i for g in groups for i in g) == list(range(len(jobs)))
        for g in groups:
            assert 1 <= len(g) <= size
            assert len({jobs[i][4].max_primitives for i in g}) == 1
        if size >= len(jobs) and n_jobs == 1:
            assert len(groups) == 2
        if n_jobs == 2:
            assert len(groups) >= 2


@pytest.mark.parametrize("hypothesis,extra,runs", [
    ("h3_fz_crucial", (), [(7, 1), (64, 2)]),                        # paired
    ("h3_fz_crucial", ("hypothesis.paired=false",), [(64, 1)]),      # unpaired
])
def test_the_experiment_gives_the_same_trials_batched_or_not(models_dir, tmp_path, hypothesis,
                                                             extra, runs):
    """run_experiment with ``execution.fce_batch_size=1`` (the per-trial path) and batched,
    in one or two processes: the same trial table, metrics, logs and raw recordings."""
    def run(size, n_jobs):
        cfg = default_config(f"hypothesis={hypothesis}", "hypothesis.trials=6",
                             f"execution.fce_batch_size={size}", *extra)
        raw = tmp_path / f"raw_{size}_{n_jobs}"
        raw.mkdir()
        return run_experiment(fce_run(cfg, n_jobs), models_dir, raw), raw

    ref, ref_raw = run(1, 1)
    assert len(ref.trials) == 12
    for size, n_jobs in runs:
        got, raw = run(size, n_jobs)
        pd.testing.assert_frame_equal(got.trials, ref.trials, check_exact=True)
        pd.testing.assert_frame_equal(got.commands, ref.commands, check_exact=True)
        pd.testing.assert_frame_equal(got.node, ref.node, check_exact=True)
        pd.testing.assert_frame_equal(got.samples, ref.samples, check_exact=True)
        assert got.metrics == ref.metrics
        assert _files(raw) == _files(ref_raw)



def test_recordings_not_kept_give_the_trials_of_recordings_written_and_read_back(
        models_dir, tmp_path):
    """``fce.keep_recordings=false`` (a sweep of many worlds): each recording is analysed
    as it would be written, nothing is written, and the experiment is the one whose
    recordings were written and read back from their files, per trial or batched; the
    setting leaves the run's config hash alone."""
    from toothpbd.pipeline.reproduce import config_sha256

    def run(size, keep):
        cfg = default_config("hypothesis=h3_fz_crucial", "hypothesis.trials=6",
                             f"execution.fce_batch_size={size}", f"fce.keep_recordings={keep}")
        raw = tmp_path / f"raw_{size}_{keep}"
        raw.mkdir()
        return run_experiment(fce_run(cfg, 1), models_dir, raw), raw, cfg

    ref, ref_raw, ref_cfg = run(1, "true")
    assert len(_files(ref_raw)) == 12 * 4     # pose, wrench, setup.yaml and truth per trial
    for size in (1, 64):
        got, raw, cfg = run(size, "false")
        assert _files(raw) == {}
        for table in ("trials", "commands", "node", "samples", "primitives"):
            pd.testing.assert_frame_equal(getattr(got, table), getattr(ref, table),
                                          check_exact=True)
        assert got.metrics == ref.metrics
        assert config_sha256(cfg) == config_sha256(ref_cfg)

def _blas_threads(_job: tuple) -> int:
    from threadpoolctl import threadpool_info

    return max(p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas")


def _has_blas_pool() -> bool:
    from threadpoolctl import threadpool_info

    return any(p["user_api"] == "blas" for p in threadpool_info())


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_trials_run_with_single_threaded_numerical_libraries(n_jobs):
    """run_trials runs each job with one BLAS thread, in this process and in forked ones,
    and leaves this process's pools as they were."""
    from threadpoolctl import threadpool_info, threadpool_limits

    from toothpbd.experiments.trials import run_trials

    if not _has_blas_pool():
        pytest.skip("numpy's BLAS exposes no thread pool here")
    with threadpool_limits(limits=2):
        before = threadpool_info()
        assert _blas_threads(()) == 2
        assert run_trials([(), ()], n_jobs, _blas_threads) == [1, 1]
        assert threadpool_info() == before


def test_the_experiment_gives_the_same_trials_whatever_the_blas_threads(models_dir, tmp_path):
    """The trials of a batched experiment run as run_trials runs them (one BLAS thread)
    and with two threads per pool: the same trial table and measures, bit for bit."""
    from threadpoolctl import threadpool_limits

    from toothpbd.experiments import trials as trials_mod

    cfg = fce_run(default_config("hypothesis=h3_fz_crucial", "hypothesis.trials=6"), 1)
    for d in ("one", "two"):
        (tmp_path / d).mkdir()
    ref = run_experiment(cfg, models_dir, tmp_path / "one")

    jobs_seen = []

    def two_threads(jobs, n_jobs, job=trials_mod._run_job):
        jobs_seen.append(len(jobs))
        with threadpool_limits(limits=2):
            return [job(j) for j in jobs]

    original = trials_mod.run_trials
    trials_mod.run_trials = two_threads
    try:
        got = run_experiment(cfg, models_dir, tmp_path / "two")
    finally:
        trials_mod.run_trials = original
    assert jobs_seen
    pd.testing.assert_frame_equal(got.trials, ref.trials, check_exact=True)
    assert got.metrics == ref.metrics


def _damaged(runs: list[dict]) -> list[dict]:
    """Copies of trial results, some of their recordings damaged: a repeated wrench row, a
    NaN and a short gap in the pose, a torque beyond the sensor's range, an integer
    column, a stray column, a setup naming another demonstration."""
    out = []
    for i, r in enumerate(runs):
        r = dict(r, pose=r["pose"].copy(), wrench=r["wrench"].copy())
        if i == 1:
            r["wrench"] = pd.concat([r["wrench"].iloc[:50], r["wrench"].iloc[49:]],
                                    ignore_index=True)
            r["pose"].loc[30, "x_m"] = np.nan
            r["pose"] = r["pose"].drop(index=[60, 61]).reset_index(drop=True)
        elif i == 2:
            r["wrench"].loc[100:104, "tx_Nm"] = 1e4
        elif i == 3:
            r["pose"]["z_m"] = np.arange(len(r["pose"]))
            r["wrench"]["extra"] = 0.0
        elif i == 4:
            r["setup"] = replace(r["setup"], demo_id="another")
        out.append(r)
    return out


@pytest.mark.parametrize("repair", [(), ("repair.drop_duplicate_rows=true",
                                         "repair.fill_gaps_max_samples=3")])
def test_recordings_kept_in_memory_are_ingested_as_read_back_from_their_files(
        reference, tmp_path, repair):
    """``ingest_dataset`` with the recordings :func:`write_recordings` keeps in memory
    (``loaded``) gives what it gives reading them from their files: the same aligned
    samples, QC counts and setups, and for a damaged recording the same problems."""
    cfg = default_config(*repair)
    topics = {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench}
    runs = _damaged(reference[2][:6])
    loaded = write_recordings(runs, tmp_path, read_back=True)
    assert sorted(loaded) == sorted(r["trial_id"] for r in runs)
    failed = 0
    for r in runs:
        tid = r["trial_id"]
        outcomes = []
        for keep in (None, {tid: loaded[tid]}):
            try:
                outcomes.append(ingest_dataset(tmp_path, cfg.validation, cfg.repair, cfg.align,
                                               topics, only=[tid], loaded=keep))
            except RecordingError as exc:
                outcomes.append(exc.problems)
        files, memory = outcomes
        if isinstance(files, list):
            failed += 1
            assert memory == files
            continue
        pd.testing.assert_frame_equal(memory.samples, files.samples, check_exact=True)
        assert memory.qc == files.qc
        assert memory.setups[tid].to_dict() == files.setups[tid].to_dict()
    assert failed >= 2
