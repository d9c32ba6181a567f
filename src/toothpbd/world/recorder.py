"""The recorder: from a demonstration on the rig to raw recordings.

Turns the internal trajectory of :func:`toothpbd.world.demonstrator.demonstrate` into
what the lab's setup records (``docs/recording-format.md``): the forceps handle
in the robot frame (KUKA A-B-C angles) at the robot's rate, and the wrench at
the sensor origin in the sensor frame at the sensor's rate, each with its own
time stamps, jitter and a clock offset; plus ``setup.yaml`` and the truth
sidecar that only tests and scoring read.

Geometry per session: the tooth row has a random direction in the sensor's
horizontal plane, the robot base a random but rigid pose (``H_r2s``); the
handle sits at radius ``r`` from the rotation centre with a tilt φ₀, so in the
tooth frame it moves on ``c + [s_x, −r sin(θ + φ₀), r cos(θ + φ₀)]`` (Fig 3-3),
with the centre shifting by ``s_x`` along the tooth row between primitives and
hand tremor on top.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from toothpbd.data.recording import POSE_COLUMNS, WRENCH_COLUMNS, Setup, truth_path
from toothpbd.data.rotations import compose, cross, from_euler
from toothpbd.io import float_frame, write_json, write_parquet, write_yaml
from toothpbd.world.demonstrator import APPROACH, RETREAT, Trajectory, demonstrate
from toothpbd.world.params import DemoGroupConfig, DemonstratorConfig, RigConfig
from toothpbd.world.rig import Tooth, sample_tooth

TOOTH_SPACING_M = {"molar": 0.011, "premolar": 0.008, "canine": 0.008, "incisor": 0.006}


@dataclass(frozen=True)
class Session:
    """Geometry of one recording session (all frames, the handle mount)."""

    R_t2s: np.ndarray
    target_S: np.ndarray
    teeth_S: np.ndarray
    H_r2s: np.ndarray
    R_h0: np.ndarray
    handle_radius_m: float
    handle_tilt_rad: float
    approach_T: np.ndarray
    retreat_T: np.ndarray
    approach_rotvec: np.ndarray
    pose_rate_hz: float
    wrench_rate_hz: float
    clock_offset_s: float
    t_start_s: float
    force_bias_N: np.ndarray
    torque_bias_Nm: np.ndarray


def sample_session(tooth_type: str, rig: RigConfig, demo: DemonstratorConfig,
                   rng: np.random.Generator) -> Session:
    """Draw the geometry, rates and sensor bias of one session."""
    row = rng.uniform(-np.pi, np.pi)
    R_t2s = Rotation.from_euler("z", row).as_matrix()
    target = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.05, 0.08)])
    spacing = TOOTH_SPACING_M.get(tooth_type, 0.009)
    u = R_t2s[:, 0]
    wobble = rng.normal(0.0, 0.0007, size=(2, 3))
    teeth = np.vstack([target - spacing * u + wobble[0], target, target + spacing * u + wobble[1]])
    yaw = rng.uniform(-np.pi, np.pi)
    tilt = rng.normal(0.0, 0.02, size=2)
    H = np.eye(4)
    H[:3, :3] = Rotation.from_euler("ZYX", [yaw, tilt[0], tilt[1]]).as_matrix()
    H[:3, 3] = rng.uniform(-0.8, 0.8, size=3)
    R_h0 = Rotation.from_euler("ZYX", rng.normal(0.0, 0.3, size=3)).as_matrix()
    d = demo.approach_distance_m

    def direction(lateral: float) -> np.ndarray:
        v = np.array([rng.normal(0.0, 0.3), lateral, 1.0])
        return d * v / np.linalg.norm(v)

    s = rig.sensor
    return Session(
        R_t2s=R_t2s, target_S=target, teeth_S=teeth, H_r2s=H, R_h0=R_h0,
        handle_radius_m=demo.handle_radius_m * float(np.exp(rng.normal(0.0, 0.05))),
        handle_tilt_rad=float(rng.uniform(demo.handle_tilt_rad_min, demo.handle_tilt_rad_max)),
        approach_T=direction(-0.6), retreat_T=direction(-0.3),
        approach_rotvec=rng.normal(0.0, 0.25, size=3),
        pose_rate_hz=float(rng.uniform(s.pose_rate_hz_min, s.pose_rate_hz_max)),
        wrench_rate_hz=float(rng.uniform(s.wrench_rate_hz_min, s.wrench_rate_hz_max)),
        clock_offset_s=float(rng.uniform(-s.clock_offset_max_s, s.clock_offset_max_s)),
        t_start_s=float(rng.uniform(10.0, 1000.0)),
        force_bias_N=rng.normal(0.0, s.force_bias_N, size=3),
        torque_bias_Nm=rng.normal(0.0, s.torque_bias_Nm, size=3),
    )


def _stamps(duration: float, rate: float, jitter_fraction: float, lead: float,
            rng: np.random.Generator) -> np.ndarray:
    n = int(np.floor((duration + 2 * lead) * rate)) + 1
    t = np.arange(n) / rate - lead
    return t + rng.uniform(-jitter_fraction, jitter_fraction, size=n) / rate


def _tremor(t: np.ndarray, amplitude: float, hz: float, rng: np.random.Generator,
            dims: int = 3) -> np.ndarray:
    """Band-limited tremor around ``hz``: three sinusoids per axis with random phases."""
    out = np.zeros((len(t), dims))
    arg = np.empty((len(t), dims))     # sin(2π hz factor t + phase) / 3, in place
    for factor in (0.8, 1.0, 1.25):
        phase = rng.uniform(0.0, 2 * np.pi, size=dims)
        np.add(2 * np.pi * hz * factor * t[:, None], phase, out=arg)
        np.sin(arg, out=arg)
        arg /= 3.0
        out += arg
    out *= amplitude
    return out


def record(traj: Trajectory, tooth: Tooth, session: Session, rig: RigConfig,
           demo: DemonstratorConfig, rng: np.random.Generator
           ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Sample the pose and wrench streams of one demonstration.

    Returns
    -------
    pose : DataFrame, POSE_COLUMNS, robot frame, pose clock
    wrench : DataFrame, WRENCH_COLUMNS, sensor frame, sensor clock
    """
    sens = rig.sensor
    duration = float(traj.t[-1])
    centre_T = np.array([0.0, 0.0, -tooth.params.root_depth_m])

    # Pose stream.
    tp = _stamps(duration, session.pose_rate_hz, sens.timestamp_jitter_fraction, 0.0, rng)
    tp = tp[(tp >= 0.0) & (tp <= duration)]
    idx = np.clip(np.searchsorted(traj.t, tp, side="right") - 1, 0, len(traj.t) - 1)
    phase = traj.phase[idx]
    theta = np.interp(tp, traj.t, traj.theta)
    blend = np.interp(tp, traj.t, traj.blend)
    lift = np.interp(tp, traj.t, traj.lift)
    shift = np.interp(tp, traj.t, traj.shift_x)
    r, phi0 = session.handle_radius_m, session.handle_tilt_rad
    p_T = np.column_stack([shift, -r * np.sin(theta + phi0), r * np.cos(theta + phi0) + lift])
    p_T = p_T + centre_T
    away = 1.0 - blend
    p_T += np.where((phase == APPROACH)[:, None], away[:, None] * session.approach_T, 0.0)
    p_T += np.where((phase == RETREAT)[:, None], away[:, None] * session.retreat_T, 0.0)
    p_T += _tremor(tp, demo.tremor_position_m, demo.tremor_hz, rng)
    # while approaching, the hand turns the forceps back and forth (not with the path)
    wobble = np.sin(2 * np.pi * 0.6 * tp)[:, None] * away[:, None]
    rot_off = Rotation.from_rotvec(wobble * session.approach_rotvec)
    rot_tremor = Rotation.from_rotvec(_tremor(tp, demo.tremor_angle_rad, demo.tremor_hz, rng))
    R_T = compose(compose(compose(from_euler("x", theta[:, None]),
                                  Rotation.from_matrix(session.R_h0)), rot_off), rot_tremor)
    R_r2s, t_r2s = session.H_r2s[:3, :3], session.H_r2s[:3, 3]
    p_S = p_T @ session.R_t2s.T + session.target_S
    p_R = (p_S - t_r2s) @ R_r2s
    R_R = compose(Rotation.from_matrix(R_r2s.T @ session.R_t2s), R_T)
    abc = R_R.as_euler("ZYX")
    pose = float_frame([tp + session.t_start_s, *p_R.T, *abc.T], POSE_COLUMNS)

    # Wrench stream: at the rotation centre in the tooth frame, moved to the
    # sensor origin and expressed in the sensor frame (torque shift c × F).
    tw = _stamps(duration, session.wrench_rate_hz, sens.timestamp_jitter_fraction, 0.2, rng)
    torque = np.interp(tw, traj.t, traj.torque)
    fy = np.interp(tw, traj.t, traj.fy)
    fz = np.interp(tw, traj.t, traj.fz)
    shift_w = np.interp(tw, traj.t, traj.shift_x)
    zeros = np.zeros_like(tw)
    f_T = np.column_stack([zeros, fy, fz])
    tau_T = np.column_stack([torque, zeros, zeros])
    c_T = np.column_stack([shift_w, zeros, zeros]) + centre_T
    c_S = c_T @ session.R_t2s.T + session.target_S
    f_S = f_T @ session.R_t2s.T
    tau_S = tau_T @ session.R_t2s.T + cross(c_S, f_S)
    f_S = f_S + session.force_bias_N + rng.normal(0.0, sens.force_noise_N, size=f_S.shape)
    tau_S = tau_S + session.torque_bias_Nm + rng.normal(0.0, sens.torque_noise_Nm,
                                                        size=tau_S.shape)
    f_S = np.clip(f_S, -sens.force_range_N, sens.force_range_N)
    tau_S = np.clip(tau_S, -sens.torque_range_Nm, sens.torque_range_Nm)
    wrench = float_frame([tw + session.t_start_s + session.clock_offset_s, *f_S.T, *tau_S.T],
                         WRENCH_COLUMNS)
    return pose, wrench


def session_setup(demo_id: str, jaw: str, tooth_type: str, session: Session, rig: RigConfig,
                  extra: dict | None = None) -> Setup:
    """The ``setup.yaml`` of one recording made in ``session``."""
    return Setup(
        demo_id=demo_id, jaw=jaw, tooth=tooth_type, tooth_positions_m=session.teeth_S,
        H_r2s=session.H_r2s,
        rates_hz={"pose": round(session.pose_rate_hz, 3),
                  "wrench": round(session.wrench_rate_hz, 3)},
        sensor_range={"force_N": rig.sensor.force_range_N,
                      "torque_Nm": rig.sensor.torque_range_Nm},
        clock_offset_s=session.clock_offset_s,
        extra=dict(extra or {}),
    )


def session_truth(session: Session, root_depth_m: float) -> dict:
    """The geometry of a session for the truth sidecar."""
    centre_S = session.R_t2s @ np.array([0.0, 0.0, -root_depth_m]) + session.target_S
    return {
        "rotation_centre_sensor_m": centre_S,
        "rotation_centre_tooth_m": [0.0, 0.0, -root_depth_m],
        "tooth_row_axis_sensor": session.R_t2s[:, 0],
        "handle_radius_m": session.handle_radius_m,
        "handle_tilt_rad": session.handle_tilt_rad,
        "pose_rate_hz": session.pose_rate_hz,
        "wrench_rate_hz": session.wrench_rate_hz,
        "clock_offset_s": session.clock_offset_s,
        "force_bias_N": session.force_bias_N,
        "torque_bias_Nm": session.torque_bias_Nm,
    }


def outcome_truth(tooth: Tooth) -> dict:
    """What really happened to ``tooth``, for the truth sidecar."""
    return {
        "loose": tooth.loose, "extracted": tooth.extracted,
        "gum_damage": tooth.gum_damaged, "root_fracture": tooth.root_fractured,
        "bone_fracture": not tooth.bone_intact, "final_damage": tooth.damage,
        "final_lingual_slope_Nm_per_rad": tooth.slope("lingual"),
        "final_lingual_slope_fraction": tooth.slope("lingual")
        / tooth.params.lingual.stiffness_Nm_per_rad,
    }


def events_truth(tooth: Tooth, t0: float) -> dict:
    """The rig's events of ``tooth`` on the pose clock (``t0`` added)."""
    by_kind: dict[str, list] = {}
    for e in tooth.events:
        by_kind.setdefault(e.kind, []).append({"t_s": e.t_s + t0, "side": e.side,
                                               "value": e.value})
    return by_kind


def record_demo(demo_id: str, jaw: str, tooth_type: str, leak: bool, rig: RigConfig,
                demo: DemonstratorConfig, rng: np.random.Generator
                ) -> tuple[Setup, pd.DataFrame, pd.DataFrame, dict]:
    """Sample a tooth and a session, demonstrate, record; return setup, streams and truth."""
    params = sample_tooth(jaw, tooth_type, rig, rng)
    tooth = Tooth(params, rig)
    session = sample_session(tooth_type, rig, demo, rng)
    traj = demonstrate(tooth, demo, rng, leak)
    pose, wrench = record(traj, tooth, session, rig, demo, rng)
    setup = session_setup(demo_id, jaw, tooth_type, session, rig)
    t0 = session.t_start_s

    def shift(v: float | None) -> float | None:
        return None if v is None else v + t0

    primitives = [{**p, "t_start_s": p["t_start_s"] + t0, "t_goal_s": shift(p["t_goal_s"]),
                   "t_end_s": p["t_end_s"] + t0, "change_point_s": shift(p["change_point_s"])}
                  for p in traj.truth["primitives"]]
    truth = {
        "generator": "rig",
        "demo_id": demo_id,
        "clock": "pose t_s",
        "tooth": params.to_dict(),
        "session": session_truth(session, params.root_depth_m),
        "demonstrator": {k: v for k, v in traj.truth.items() if k != "primitives"}
        | {"rock_start_s": traj.truth["rock_start_s"] + t0,
           "rock_end_s": traj.truth["rock_end_s"] + t0},
        "primitives": primitives,
        "events": events_truth(tooth, t0),
        "outcome": outcome_truth(tooth),
    }
    return setup, pose, wrench, truth


class DatasetPlan(Protocol):
    """What the recorder reads of a dataset definition (``dataset:`` of the config)."""

    groups: list[DemoGroupConfig]
    leak_free: int


def demo_plan(dataset: DatasetPlan) -> list[tuple[str, str, str, bool]]:
    """(demo_id, jaw, tooth, leak) for every demonstration of the dataset, in order."""
    plan = []
    counters: dict[str, int] = {}
    for group in dataset.groups:
        for _ in range(group.count):
            n = counters.get(group.jaw, 0)
            counters[group.jaw] = n + 1
            leak = len(plan) >= dataset.leak_free
            plan.append((f"{group.jaw}_{n:02d}", group.jaw, group.tooth, leak))
    return plan


def record_dataset(out_dir: str | Path, dataset: DatasetPlan, rig: RigConfig,
                   demo: DemonstratorConfig, seed: int) -> list[str]:
    """Record every demonstration of ``dataset`` into ``out_dir`` (raw format + truth).

    Each demonstration draws from its own generator spawned from ``seed``, so
    one demonstration does not change when another is added or removed after it.
    """
    out = Path(out_dir)
    plan = demo_plan(dataset)
    children = np.random.SeedSequence(seed).spawn(len(plan))
    for (demo_id, jaw, tooth, leak), ss in zip(plan, children, strict=True):
        setup, pose, wrench, truth = record_demo(demo_id, jaw, tooth, leak, rig, demo,
                                                 np.random.default_rng(ss))
        d = out / demo_id
        write_parquet(pose, d / "pose.parquet")
        write_parquet(wrench, d / "wrench.parquet")
        write_yaml(setup.to_dict(), d / "setup.yaml")
        write_json(truth, truth_path(out, demo_id))
    return [p[0] for p in plan]
