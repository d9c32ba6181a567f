"""The trials of an FCE: teeth, robot runs, their raw recordings and their analysis.

Each trial samples a tooth from the rig population (paired arms share the
tooth, like the opposite teeth of Sec 8-2-3), runs the control node on the
simulated robot (:mod:`toothpbd.world.robot`), records raw recordings in the lab
format, and analyses them with the same code as the demonstrations
(:func:`~toothpbd.analysis.analyse.analyse_demo`). The experimenter's
observations (extracted, gum damage, root or bone fracture) are noted in each
recording's ``setup.yaml`` under ``observations``, as a lab would note them;
they belong to the trial whether or not the analysis can use its recording.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa

from toothpbd.analysis.analyse import analyse_demo
from toothpbd.data.ingest import ingest_dataset
from toothpbd.data.recording import (
    SETUP_FILE,
    Recording,
    list_demos,
    recording_from_memory,
    truth_path,
)
from toothpbd.errors import DatasetError, Problem, RecordingError
from toothpbd.experiments.control_node import PolicyShapes, control_node, control_node_batch
from toothpbd.experiments.measures import (
    contour_of,
    meets,
    observed,
    seen_loose,
    trial_measures,
)
from toothpbd.experiments.params import FcePolicyConfig, FceRun, HypothesisConfig
from toothpbd.io import table_from_frame, write_json, write_table, write_text, yaml_text
from toothpbd.world.demonstrator import Trajectory
from toothpbd.world.recorder import (
    events_truth,
    outcome_truth,
    record,
    sample_session,
    session_setup,
    session_truth,
)
from toothpbd.world.rig import N_DEVIATES, Tooth, ToothParams, pair_deviates, tooth_from_deviates
from toothpbd.world.robot import CommandLog, SimulatedRobot
from toothpbd.world.robot_batch import BatchedRobot


def robot_demonstrator(cfg: FceRun):
    """The recorder's view of the robot: no hand tremor, only the robot's pose noise."""
    return dataclasses.replace(cfg.demonstrator, tremor_position_m=cfg.robot.pose_noise_m,
                               tremor_angle_rad=cfg.robot.pose_noise_rad)



def _trial_streams(seed: tuple[int, ...]) -> tuple[np.random.Generator, np.random.Generator]:
    """The robot's and the recording session's generators of the trial ``seed``."""
    ss = np.random.SeedSequence(list(seed))
    rng_robot, rng_session = (np.random.default_rng(s) for s in ss.spawn(2))
    return rng_robot, rng_session


def run_trial(trial_id: str, params: ToothParams, policy: FcePolicyConfig, cfg: FceRun,
              shapes: PolicyShapes, seed: tuple[int, ...]) -> dict:
    """One trial: the tooth, the robot run, its raw recording, the notebook and the truth.

    The reference implementation of :func:`run_trial_batch`."""
    rng_robot, rng_session = _trial_streams(seed)
    tooth = Tooth(params, cfg.rig)
    robot = SimulatedRobot(cfg.robot, cfg.rig, rng_robot)
    prims = control_node(robot, tooth, policy, shapes, cfg.robot)
    return _trial_result(trial_id, params, policy, cfg, tooth, robot.trajectory(), robot.log,
                         prims, robot.observations(), rng_session)


def run_trial_batch(trials: list[tuple[str, ToothParams, FcePolicyConfig, PolicyShapes,
                                       tuple[int, ...]]], cfg: FceRun) -> list[dict]:
    """:func:`run_trial` of every ``(trial_id, params, policy, shapes, seed)``, the robots
    and the rig stepped together (:class:`~toothpbd.world.robot_batch.BatchedRobot`).

    Each trial keeps its own generators, so its result is that of :func:`run_trial`
    whatever the other trials of the batch; the policies must share the timing of
    their primitives (:func:`~toothpbd.experiments.control_node.control_node_batch`).
    """
    streams, teeth_, robot, prims = _step_batch(trials, cfg)
    out = []
    for r, ((trial_id, params, policy, _, _), tooth) in enumerate(zip(trials, teeth_,
                                                                     strict=True)):
        obs = {"extracted": tooth.extracted, "gum_damage": tooth.gum_damaged,
               "root_fracture": tooth.root_fractured, "bone_fracture": not tooth.bone_intact}
        out.append(_trial_result(trial_id, params, policy, cfg, tooth, robot.trajectory(r),
                                 robot.log(r), prims[r], obs, streams[r][1]))
    return out


def truth_outcomes(trials: list[tuple[str, ToothParams, FcePolicyConfig, PolicyShapes,
                                      tuple[int, ...]]], cfg: FceRun) -> list[dict]:
    """What really happened to the tooth of every trial of :func:`run_trial_batch`
    (``outcome`` of its truth sidecar, :func:`~toothpbd.world.recorder.outcome_truth`),
    without recording or analysing it: the robot's generator is the trial's own, so
    the outcome is that of the trial run in full."""
    _, teeth_, _, _ = _step_batch(trials, cfg)
    return [outcome_truth(tooth) for tooth in teeth_]


def _step_batch(trials: list[tuple], cfg: FceRun
                ) -> tuple[list[tuple[np.random.Generator, np.random.Generator]], list[Tooth],
                           BatchedRobot, list[list[dict]]]:
    """Run the control node of every trial on the batched robots and rig teeth."""
    streams = [_trial_streams(seed) for *_, seed in trials]
    teeth_ = [Tooth(params, cfg.rig) for _, params, *_ in trials]
    policies = [policy for _, _, policy, _, _ in trials]
    hz = cfg.robot.command_hz
    p0 = policies[0]
    ticks = p0.max_primitives * (max(1, round(p0.primitive_duration_s * hz))
                                 + max(0, round(p0.dwell_s * hz)))
    robot = BatchedRobot(cfg.robot, cfg.rig, [s[0] for s in streams], ticks)
    prims = control_node_batch(robot, teeth_, policies, [t[3] for t in trials], cfg.robot)
    return streams, teeth_, robot, prims


def _trial_result(trial_id: str, params: ToothParams, policy: FcePolicyConfig, cfg: FceRun,
                  tooth: Tooth, traj: Trajectory, log: CommandLog, prims: list[dict],
                  observations: dict[str, bool], rng_session: np.random.Generator) -> dict:
    """The raw recording, the notebook and the truth of one robot run."""
    demo = robot_demonstrator(cfg)
    session = sample_session(policy.tooth, cfg.rig, demo, rng_session)
    session = dataclasses.replace(session, approach_rotvec=np.zeros(3))
    pose, wrench = record(traj, tooth, session, cfg.rig, demo, rng_session)
    setup = session_setup(trial_id, policy.jaw, policy.tooth, session, cfg.rig,
                          extra={"operator": "robot (simulated, toothpbd.world.robot)",
                                 "observations": observations})
    t0 = session.t_start_s
    truth = {
        "generator": "robot",
        "demo_id": trial_id,
        "clock": "pose t_s",
        "tooth": params.to_dict(),
        "session": session_truth(session, params.root_depth_m),
        "events": events_truth(tooth, t0),
        "outcome": outcome_truth(tooth),
    }
    commands = pd.DataFrame({"trial_id": trial_id, "t_s": np.asarray(log.t_s) + t0,
                             "theta_ref_rad": log.theta_ref_rad, "fz_ref_N": log.fz_ref_N})
    every = slice(None, None, 10)   # the actual angle at every 10th step, for the command log
    actual = pd.DataFrame({"trial_id": trial_id, "t_s": traj.t[every] + t0,
                           "theta_rad": traj.theta[every], "phase": traj.phase[every]})
    node = pd.DataFrame([{"trial_id": trial_id} | p | {"t_start_s": p["t_start_s"] + t0,
                                                       "t_end_s": p["t_end_s"] + t0}
                         for p in prims])
    return {"trial_id": trial_id, "setup": setup, "pose": pose, "wrench": wrench,
            "truth": truth, "commands": commands, "actual": actual, "node": node,
            "clipped": log.clipped}



def teeth(cfg: FceRun, policy: FcePolicyConfig, arm: int) -> list[tuple[ToothParams, tuple]]:
    """The sampled tooth and the trial seed of every trial of one arm.

    Paired arms share their seeds and their teeth's deviates: the second arm's tooth
    is the first arm's pair partner (:func:`~toothpbd.world.rig.pair_deviates`,
    ``fce.pair_difference``; 0: the same tooth under both arms). Unpaired arms draw
    their own.
    """
    h = cfg.hypothesis
    paired = bool(h.paired) and len(h.arms) == 2
    stream = 0 if paired or len(h.arms) == 1 else arm + 1
    out = []
    for i in range(h.trials):
        seed = (cfg.seed, stream, i)
        rng = np.random.default_rng(np.random.SeedSequence([*seed, 99]))
        z = rng.standard_normal(N_DEVIATES)
        if paired and arm == 1:
            z = pair_deviates(z, cfg.fce.pair_difference, rng)
        out.append((tooth_from_deviates(policy.jaw, policy.tooth, cfg.rig, z), seed))
    return out



def _run_job(job: tuple) -> dict:
    """Run one trial, write its recording into ``raw_dir`` and analyse it from there, read
    back from its files: the per-trial reference path. Without ``fce.keep_recordings``
    the recording is analysed as it would be written, and not written."""
    trial_id, arm, k, params, policy, cfg, shapes, seed, raw_dir = job
    r = run_trial(trial_id, params, policy, cfg, shapes, seed)
    if cfg.fce.keep_recordings:
        write_recordings([r], raw_dir)
        out = analyse_trial(trial_id, arm, k, policy, cfg, raw_dir)
    else:
        out = analyse_trial(trial_id, arm, k, policy, cfg, raw_dir,
                            loaded={trial_id: recording_as_written(r, raw_dir)})
    out["row"]["clipped_commands"] = r["clipped"]
    out.update(commands=r["commands"], actual=r["actual"], node=r["node"])
    return out



def _run_batch_job(batch: list[tuple]) -> list[dict]:
    """:func:`_run_job` of every job of ``batch``, the trials run together
    (:func:`run_trial_batch`); the recordings are written and analysed one by one, each
    ingested from what was written, kept in memory, instead of read back."""
    cfg, raw_dir = batch[0][5], batch[0][8]
    runs = run_trial_batch([(tid, params, policy, shapes, seed)
                            for tid, _, _, params, policy, _, shapes, seed, _ in batch], cfg)
    out = []
    for (trial_id, arm, k, _, policy, _, _, _, _), r in zip(batch, runs, strict=True):
        loaded = (write_recordings([r], raw_dir, read_back=True) if cfg.fce.keep_recordings
                  else {trial_id: recording_as_written(r, raw_dir)})
        o = analyse_trial(trial_id, arm, k, policy, cfg, raw_dir, loaded=loaded)
        o["row"]["clipped_commands"] = r["clipped"]
        o.update(commands=r["commands"], actual=r["actual"], node=r["node"])
        out.append(o)
    return out


def batches(jobs: list[tuple], batch_size: int, n_jobs: int) -> list[list[int]]:
    """The indices of ``jobs`` (as :func:`_run_job` takes them) grouped into batches.

    Trials whose policies share the timing of their primitives go together, at
    most ``batch_size`` and few enough that ``n_jobs`` processes each get a
    batch. A trial's result does not depend on its batch.
    """
    groups: dict[tuple, list[int]] = {}
    for i, job in enumerate(jobs):
        p = job[4]
        groups.setdefault((p.primitive_duration_s, p.dwell_s, p.max_primitives), []).append(i)
    size = max(1, min(batch_size, -(-len(jobs) // max(1, n_jobs))))
    return [g[s:s + size] for g in groups.values() for s in range(0, len(g), size)]


def run_batched(jobs: list[tuple], batch_size: int, n_jobs: int) -> list[dict]:
    """:func:`_run_job` of every entry of ``jobs`` (results in job order), in batches of
    :func:`batches` run by ``n_jobs`` processes; ``batch_size`` 1 runs the per-trial path."""
    if batch_size <= 1:
        return run_trials(jobs, n_jobs)
    groups = batches(jobs, batch_size, n_jobs)
    done = run_trials([[jobs[i] for i in g] for g in groups], n_jobs, _run_batch_job)
    out: list[dict | None] = [None] * len(jobs)
    for g, results in zip(groups, done, strict=True):
        for i, r in zip(g, results, strict=True):
            out[i] = r
    return out



def _analyse_job(job: tuple) -> dict:
    return analyse_trial(*job)



def analyse_trial(trial_id: str, arm: str, k: int, policy: FcePolicyConfig, cfg: FceRun,
                  raw_dir: Path,
                  loaded: dict[str, tuple[Recording, list[Problem]]] | None = None) -> dict:
    """Ingest and analyse the recording ``raw_dir/<trial_id>``; its row of the trial table.

    The analysis is :func:`~toothpbd.analysis.analyse.analyse_demo` without the events
    of Sec 4-4, which no measure reads. ``loaded``: the recording as read from
    ``raw_dir`` (:func:`write_recordings`), if it is in memory
    (:func:`~toothpbd.data.ingest.ingest_dataset`). The entries of ``raw_dir`` that are
    not read are not surveyed here: :func:`~toothpbd.experiments.experiment.run_experiment`
    ingests a lab's directory whole first, and writes its own.
    """

    row: dict[str, Any] = {"hypothesis": cfg.hypothesis.name, "arm": arm, "trial": k,
                           "trial_id": trial_id, "clipped_commands": -1}
    out: dict[str, Any] = {"row": row, "commands": None, "actual": None, "node": None,
                           "samples": None, "primitives": None}
    # an invalid recording is an error (RecordingError, naming file, column and row);
    # one the analysis cannot use (e.g. the tooth came out in the first push) is a result
    # the plausibility checks' warnings have no place in the trial table: they are made
    # where they are errors (validation.strict), and by `toothpbd validate` on raw_dir
    ing = ingest_dataset(raw_dir, cfg.validation, cfg.repair, cfg.align,
                         {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench},
                         only=[trial_id], loaded=loaded, survey=False,
                         plausibility=cfg.validation.strict)
    setup = ing.setups[trial_id]
    # the experimenter's observations hold whether or not the analysis can use the recording
    obs = observed(setup.extra.get("observations", {}))
    row.update(obs)
    q = ing.qc["demos"][trial_id]
    row.update({
        "rows_read_pose": q["rows_read"]["pose"], "rows_read_wrench": q["rows_read"]["wrench"],
        "rows_dropped_duplicate": sum(r["duplicate_rows_dropped"]
                                      for r in q["repairs"].values()),
        "values_filled": sum(r["values_filled"] for r in q["repairs"].values()),
        "rows_inserted": sum(r["rows_inserted"] for r in q["repairs"].values()),
        "rows_dropped_unaligned": q["alignment"]["rows_dropped_outside_overlap"]
        + q["alignment"]["rows_dropped_in_wrench_gap"],
        "rows_aligned": q["rows_out"]})
    # the measures read the samples, the primitives and the contour, not the events of
    # Sec 4-4 (change points, slow-downs, plateaus, cracks), which are not searched for
    try:
        a = analyse_demo(trial_id, ing.samples, setup, cfg.transform, events=False)
    except RecordingError as exc:
        row.update({"analysed": False, "analysis_error": str(exc)})
        row["met"] = meets(cfg.hypothesis.criterion, {**obs, "loosened": seen_loose(obs)})
        return out
    row.update({"samples_trimmed": a.qc["samples_trimmed"], "samples_out": a.qc["samples_out"]})
    m = trial_measures(contour_of(a), a.primitives, a.samples, obs, policy, cfg.fce)
    row.update({"analysed": True, "analysis_error": ""}, **m)
    row["met"] = meets(cfg.hypothesis.criterion, m)
    out["samples"] = a.samples.assign(arm=arm) if k < cfg.fce.keep_samples else None
    out["primitives"] = a.primitives
    return out



def recorded_trials(recordings: Path, h: HypothesisConfig) -> list[tuple[str, str, int]]:
    """(trial_id, arm, k) of every recording ``<arm>_<k>/`` of a lab's FCE directory.

    Raises
    ------
    DatasetError
        A recording that belongs to no arm of the hypothesis, an arm without any, or
        two recordings of one trial (e.g. ``with_fz_5/`` and ``with_fz_05/``).
    """
    if not recordings.is_dir():
        raise DatasetError(f"fce.recordings: {recordings} is not a directory")
    names = {a.name for a in h.arms}
    found, stray = [], []
    for d in list_demos(recordings):
        m = re.fullmatch(r"(.+)_(\d+)", d.name)
        if m and m.group(1) in names:
            found.append((d.name, m.group(1), int(m.group(2))))
        else:
            stray.append(d.name)
    if stray:
        raise DatasetError(f"fce.recordings: {recordings} holds recordings of no arm of "
                           f"{h.name} ({sorted(names)}): {stray}; name them <arm>_<trial>")
    claims: dict[tuple[str, int], list[str]] = {}
    for name, arm, k in found:
        claims.setdefault((arm, k), []).append(name)
    twice = {key: dirs for key, dirs in claims.items() if len(dirs) > 1}
    if twice:
        (arm, k), dirs = min(twice.items())
        raise DatasetError(f"fce.recordings: {recordings} holds trial {k} of arm {arm!r} "
                           f"more than once: {dirs}; each trial is one recording <arm>_<trial>/")
    for a in sorted(names):
        if not any(f[1] == a for f in found):
            raise DatasetError(f"fce.recordings: {recordings} has no recording of arm {a!r} "
                               f"(expected {a}_00/, {a}_01/, ...)")
    return sorted(found, key=lambda f: ([x.name for x in h.arms].index(f[1]), f[2]))



def single_threaded(job, j: tuple):
    """``job(j)`` with the numerical libraries' thread pools (BLAS, OpenMP) at one thread.

    The FCE's parallelism is its processes (``execution.n_jobs``). On the small arrays
    of a trial those pools' threads mostly wait, spinning: in one process they cost
    about 1.6 times the CPU time for the same wall time on this 2-core machine, and
    in ``n_jobs`` processes they would contend for the same cores. Results are the
    same bytes either way (``tests/test_batch.py``)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return job(j)


def run_trials(jobs: list[tuple], n_jobs: int, job=_run_job) -> list[dict]:
    """Run ``job`` on every entry of ``jobs``, in forked processes when ``n_jobs > 1``,
    each single-threaded (:func:`single_threaded`); results in job order."""
    if n_jobs > 1 and len(jobs) > 1:
        from joblib import Parallel, delayed

        return Parallel(n_jobs=n_jobs, backend="multiprocessing")(
            delayed(single_threaded)(job, j) for j in jobs)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return [job(j) for j in jobs]



def _raw_forms(r: dict) -> tuple[dict[str, pa.Table], str]:
    """The Arrow tables of a trial's pose and wrench streams and its ``setup.yaml`` text,
    as the raw format (``docs/recording-format.md``) holds them."""
    return ({name: table_from_frame(r[name]) for name in ("pose", "wrench")},
            yaml_text(r["setup"].to_dict()))


def recording_as_written(r: dict, raw_dir: Path) -> tuple[Recording, list[Problem]]:
    """The recording of the trial ``r`` and its problems as
    :func:`~toothpbd.data.recording.load_demo` would read them back from
    ``raw_dir/<trial_id>`` once :func:`write_recordings` wrote it, without writing
    anything (``fce.keep_recordings`` false; the robustness maps, the planner's
    simulations)."""
    tables, text = _raw_forms(r)
    return recording_from_memory(raw_dir / r["trial_id"], text, tables)


def write_recordings(results: list[dict], raw_dir: Path, read_back: bool = False
                     ) -> dict[str, tuple[Recording, list[Problem]]]:
    """Write every trial in the raw format (``docs/recording-format.md``) plus its truth.

    Each file is written atomically but not flushed to disk on its own: ``raw_dir`` is
    a stage's output directory, which :func:`~toothpbd.io.output_set` flushes as a
    whole before it publishes it, or a temporary one.

    Returns
    -------
    dict
        With ``read_back``, per trial, the recording and its problems as
        :func:`~toothpbd.data.recording.load_demo` reads them back from ``raw_dir``
        (:func:`~toothpbd.data.recording.recording_from_memory` of what was written);
        else empty.
    """
    out = {}
    for r in results:
        d = raw_dir / r["trial_id"]
        tables, text = _raw_forms(r)
        for name, table in tables.items():
            write_table(table, d / f"{name}.parquet", sync=False)
        write_text(text, d / SETUP_FILE, sync=False)
        write_json(r["truth"], truth_path(raw_dir, r["trial_id"]), sync=False)
        if read_back:
            out[r["trial_id"]] = recording_from_memory(d, text, tables)
    return out
