"""Kinematic fixture recordings with known truth.

A deliberately simple, fully known stand-in for a recording session, used by
the tests and as the built-in dataset until the physical rig
(:mod:`toothpbd.world.rig`) exists: the forceps handle rocks about a fixed rotation
centre near the root between a lingual and a buccal goal (minimum-jerk
primitives with a dwell at each goal), the tooth reacts like a linear torsion
spring, and the dentist adds a vertical force with an oscillation and a linear
trend. The wrench is the quasi-static load the handle applies, expressed at the
sensor origin in the sensor frame; the pose is the handle in the robot frame.
There is no damage, no plasticity and no human variability here: those belong
to the rig and the demonstrator.

Geometry (``docs/recording-format.md`` for the frames): tooth frame T with x
along the tooth row, z up; the handle sits at ``c + Rx(θ) [0, 0, r]`` with the
rotation centre ``c = [0, 0, -root_depth]`` in T, and θ is a right-handed
rotation about the tooth x axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from toothpbd.data.recording import POSE_COLUMNS, WRENCH_COLUMNS, Setup, truth_path
from toothpbd.io import write_json, write_parquet, write_yaml
from toothpbd.world.params import KinematicConfig

ROOT_DEPTH_M = 0.015
TOOTH_SPACING_M = 0.010
DWELL_S = 0.5


@dataclass(frozen=True)
class SyntheticDemo:
    """One generated demonstration and its truth."""

    setup: Setup
    pose: pd.DataFrame
    wrench: pd.DataFrame
    truth: dict


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend 10 s³ − 15 s⁴ + 6 s⁵ on s ∈ [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def angle_profile(t: np.ndarray, cfg: KinematicConfig) -> tuple[np.ndarray, list[dict]]:
    """θ(t) and the primitive table: alternating lingual/buccal minimum-jerk moves.

    The first primitive starts at θ = 0; each primitive takes
    ``primitive_duration_s`` and is followed by a dwell of 0.5 s at its goal.
    """
    theta = np.zeros_like(t)
    primitives = []
    start, t0, index = 0.0, 0.0, 0
    goals = (cfg.lingual_goal_rad, cfg.buccal_goal_rad)
    while t0 < cfg.duration_s:
        goal = goals[index % 2]
        t1 = t0 + cfg.primitive_duration_s
        m = (t >= t0) & (t < t1 + DWELL_S)
        theta[m] = start + (goal - start) * min_jerk((t[m] - t0) / cfg.primitive_duration_s)
        primitives.append({"index": index, "side": "lingual" if index % 2 == 0 else "buccal",
                           "t_start_s": t0, "t_goal_s": min(t1, cfg.duration_s),
                           "start_rad": start, "goal_rad": goal})
        start, t0, index = goal, t1 + DWELL_S, index + 1
    return theta, primitives


def _random_rigid(rng: np.random.Generator) -> np.ndarray:
    """A robot → sensor transform: a yaw, a small tilt and an offset of up to 0.8 m."""
    yaw = rng.uniform(-np.pi, np.pi)
    tilt = rng.normal(0.0, 0.02, size=2)
    R = Rotation.from_euler("ZYX", [yaw, tilt[0], tilt[1]]).as_matrix()
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = rng.uniform(-0.8, 0.8, size=3)
    return H


def generate_demo(demo_id: str, cfg: KinematicConfig, rng: np.random.Generator) -> SyntheticDemo:
    """Generate one demonstration from ``cfg`` with randomness drawn from ``rng``."""
    # Session geometry: tooth row in the sensor frame, robot base, handle mount.
    row_angle = rng.uniform(-np.pi, np.pi)
    u = np.array([np.cos(row_angle), np.sin(row_angle), 0.0])
    target = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), 0.06])
    wobble = rng.normal(0.0, 0.0005, size=(2, 3))
    teeth = np.vstack([target - TOOTH_SPACING_M * u + wobble[0], target,
                       target + TOOTH_SPACING_M * u + wobble[1]])
    R_t2s = Rotation.from_euler("z", row_angle).as_matrix()  # tooth axes in sensor coords
    H_r2s = _random_rigid(rng)
    R_r2s, p_r2s = H_r2s[:3, :3], H_r2s[:3, 3]
    R_h0 = Rotation.from_euler("ZYX", rng.normal(0.0, 0.3, size=3)).as_matrix()
    centre_T = np.array([0.0, 0.0, -ROOT_DEPTH_M])
    r = cfg.handle_radius_m

    # Pose stream (robot clock).
    t_start = float(rng.uniform(100.0, 1000.0))
    n_pose = int(np.floor(cfg.duration_s * cfg.pose_rate_hz)) + 1
    tp_nominal = np.arange(n_pose) / cfg.pose_rate_hz
    jitter = cfg.timestamp_jitter_s
    tp = tp_nominal + rng.uniform(-jitter, jitter, size=n_pose)
    tp[0] = 0.0
    theta, primitives = angle_profile(tp, cfg)
    c, s = np.cos(theta), np.sin(theta)
    lever_T = np.stack([np.zeros_like(theta), -r * s, r * c], axis=1)  # Rx(θ)[0,0,r]
    p_T = centre_T + lever_T
    p_S = p_T @ R_t2s.T + target
    p_R = (p_S - p_r2s) @ R_r2s  # R_r2sᵀ (p_S − p_r2s), row-wise
    Rx = Rotation.from_euler("x", theta[:, None]).as_matrix()
    R_R = R_r2s.T @ R_t2s @ Rx @ R_h0  # handle orientation in the robot frame
    abc = Rotation.from_matrix(R_R).as_euler("ZYX")
    pose = pd.DataFrame(np.column_stack([tp + t_start, p_R, abc]), columns=list(POSE_COLUMNS))

    # Wrench stream (sensor clock = pose clock + offset).
    n_w = int(np.floor(cfg.duration_s * cfg.wrench_rate_hz)) + 1
    tw_pose_clock = np.arange(n_w) / cfg.wrench_rate_hz + rng.uniform(-jitter, jitter, size=n_w)
    tw_pose_clock[0] = 0.0
    th_w, _ = angle_profile(tw_pose_clock, cfg)
    cw, sw = np.cos(th_w), np.sin(th_w)
    lever_w = np.stack([np.zeros_like(th_w), -r * sw, r * cw], axis=1)
    fz = (cfg.fz_trend_N * tw_pose_clock / cfg.duration_s
          + cfg.fz_oscillation_N * np.sin(np.pi * tw_pose_clock / (cfg.primitive_duration_s
                                                                   + DWELL_S)))
    # Quasi-static equilibrium about the rotation centre: the handle force holds
    # the spring torque k θ; its tangential part also balances the lever of F_z.
    tx_centre = cfg.stiffness_Nm_per_rad * th_w
    tangent = np.stack([np.zeros_like(th_w), -cw, -sw], axis=1)
    f_tan = ((tx_centre - lever_w[:, 1] * fz) / r)[:, None] * tangent
    f_T = f_tan + np.column_stack([np.zeros_like(fz), np.zeros_like(fz), fz])
    f_S = f_T @ R_t2s.T
    handle_S = (centre_T + lever_w) @ R_t2s.T + target
    tau_S = np.cross(handle_S, f_S)
    f_S = f_S + rng.normal(0.0, cfg.force_noise_N, size=f_S.shape)
    tau_S = tau_S + rng.normal(0.0, cfg.torque_noise_Nm, size=tau_S.shape)
    f_S = np.clip(f_S, -cfg.sensor_force_range_N, cfg.sensor_force_range_N)
    tau_S = np.clip(tau_S, -cfg.sensor_torque_range_Nm, cfg.sensor_torque_range_Nm)
    wrench = pd.DataFrame(
        np.column_stack([tw_pose_clock + t_start + cfg.clock_offset_s, f_S, tau_S]),
        columns=list(WRENCH_COLUMNS))

    setup = Setup(
        demo_id=demo_id, jaw=cfg.jaw, tooth=cfg.tooth, tooth_positions_m=teeth, H_r2s=H_r2s,
        rates_hz={"pose": cfg.pose_rate_hz, "wrench": cfg.wrench_rate_hz},
        sensor_range={"force_N": cfg.sensor_force_range_N,
                      "torque_Nm": cfg.sensor_torque_range_Nm},
        clock_offset_s=cfg.clock_offset_s,
    )
    truth = {
        "generator": "kinematic",
        "demo_id": demo_id,
        "t_start_s": t_start,
        "rotation_centre_tooth_m": centre_T,
        "rotation_centre_sensor_m": centre_T @ R_t2s.T + target,
        "handle_radius_m": r,
        "tooth_row_angle_rad": row_angle,
        "handle_orientation_tooth": R_h0,
        "stiffness_Nm_per_rad": cfg.stiffness_Nm_per_rad,
        "primitives": [{**p, "t_start_s": p["t_start_s"] + t_start,
                        "t_goal_s": p["t_goal_s"] + t_start} for p in primitives],
    }
    return SyntheticDemo(setup, pose, wrench, truth)


def write_demo(demo: SyntheticDemo, dataset_dir: str | Path, fmt: str = "parquet") -> Path:
    """Write a demonstration in the raw-recording format; return its directory."""
    d = Path(dataset_dir) / demo.setup.demo_id
    d.mkdir(parents=True, exist_ok=True)
    if fmt == "parquet":
        write_parquet(demo.pose, d / "pose.parquet")
        write_parquet(demo.wrench, d / "wrench.parquet")
    elif fmt == "csv":
        from toothpbd.io import write_csv

        write_csv(demo.pose, d / "pose.csv")
        write_csv(demo.wrench, d / "wrench.csv")
    else:
        raise ValueError(f"unknown format {fmt!r}; expected 'parquet' or 'csv'")
    write_yaml(demo.setup.to_dict(), d / "setup.yaml")
    write_json(demo.truth, truth_path(dataset_dir, demo.setup.demo_id))
    return d


def generate_dataset(dataset_dir: str | Path, cfg: KinematicConfig, seed: int) -> list[str]:
    """Write ``cfg.n_demos`` demonstrations ``demo_00``, ``demo_01``, ... into ``dataset_dir``.

    Each demonstration draws from its own generator spawned from ``seed``, so
    adding demonstrations does not change the earlier ones.
    """
    children = np.random.SeedSequence(seed).spawn(cfg.n_demos)
    ids = []
    for i, ss in enumerate(children):
        demo = generate_demo(f"demo_{i:02d}", cfg, np.random.default_rng(ss))
        write_demo(demo, dataset_dir)
        ids.append(demo.setup.demo_id)
    return ids
