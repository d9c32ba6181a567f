"""The control node of the FCE (Sec 7-2, 6-3): the working policy on a robot.

Alternating lingual and buccal primitives; the reference of each is the learned
policy's GMR angle shape (by default the pig jaw's buccal one, applied to both
sides of the plastic jaw, Sec 7-3) rescaled from the previous goal to the new
one, sent at the robot's command rate, rate-limited to its velocity limit; the
first ``half_goal_primitives`` go to half the goals for safety. F_z: ``periodic``
is the learned F_z shape as ±``fz_oscillation_N`` around a trend that presses at
``fz_trend_min_N`` and pulls at ``fz_trend_max_N`` once the felt F_y–angle slope
has fallen below ``pull_slope_fraction`` of the first full primitive's;
``constant`` holds ``fz_constant_N``; ``none`` leaves the force overlay off.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from toothpbd.errors import ConfigError
from toothpbd.experiments.params import FcePolicyConfig
from toothpbd.learning.policy import fz_command as policy_fz
from toothpbd.learning.policy import load_policy
from toothpbd.world.params import RobotConfig
from toothpbd.world.rig import Tooth
from toothpbd.world.rig_batch import _max, _min
from toothpbd.world.robot import RobotBackend
from toothpbd.world.robot_batch import BatchedRobot

GRID = np.linspace(0.0, 1.0, 201)

FZ_MODES = ("periodic", "constant", "none")



@dataclass(frozen=True)
class PolicyShapes:
    """Normalised shapes of the learned policy on :data:`GRID` (normalised time).

    ``angle`` runs from 0 to 1 (start to goal); ``fz`` spans [0, 1].
    """

    name: str
    angle: np.ndarray
    fz: np.ndarray

    def at(self, u: float) -> tuple[float, float]:
        return (float(np.interp(u, GRID, self.angle)), float(np.interp(u, GRID, self.fz)))



def policy_shapes(models_dir: str | Path, name: str,
                  key: str = "fce.policy.shape") -> PolicyShapes:
    """The shapes of ``models/policy_<name>`` (e.g. ``pig_buccal``); ``key``: the setting
    that chose ``name``, which an unknown one names."""
    path = Path(models_dir) / f"policy_{name}"
    if not path.with_suffix(".npz").exists():
        raise ConfigError(key, name,
                          f"no learned policy {path}.npz (run learn_gmr first; known: "
                          f"{sorted(p.stem[7:] for p in Path(models_dir).glob('policy_*.npz'))})")
    model = load_policy(path)
    a = model.angle(GRID, cov=False)[0][:, 0]
    f = model.fz_of_time(GRID)[0][:, 0]
    a = (a - a[0]) / (a[-1] - a[0]) if a[-1] != a[0] else GRID.copy()
    span = f.max() - f.min()
    f = (f - f.min()) / span if span > 0 else np.full_like(f, 0.5)
    return PolicyShapes(name, a, f)



def fz_command(p: FcePolicyConfig, fz_shape: float, pulling: bool, ramp: float
               ) -> float | None:
    """The F_z command (N, + up; None: overlay off) for the learned F_z shape's value
    ``fz_shape`` ∈ [0, 1] at this instant of the primitive (Sec 6-3-2, 7-3)."""
    if p.fz_mode == "none":
        return None
    if p.fz_mode == "constant":
        return p.fz_constant_N
    return policy_fz(fz_shape, pulling, ramp, p.fz_trend_min_N, p.fz_trend_max_N,
                     p.fz_oscillation_N)



def control_node(robot: RobotBackend, tooth: Tooth, p: FcePolicyConfig, shapes: PolicyShapes,
                 limits: RobotConfig) -> list[dict]:
    """Run the working policy (with the arm's factor changed) on ``robot``; return what
    the node did per primitive. Never commands beyond ``limits``."""
    hz = robot.command_hz
    step = limits.max_velocity_rad_s / hz * (1.0 - 1e-9)
    reading = robot.reset(tooth)
    ref = 0.0
    first_slope: dict[str, float | None] = {"lingual": None, "buccal": None}
    pulling = False
    done = False
    prims: list[dict] = []
    n_move = max(1, round(p.primitive_duration_s * hz))
    n_dwell = max(0, round(p.dwell_s * hz))
    elapsed = 0
    for index in range(p.max_primitives):
        side = "lingual" if index % 2 == 0 else "buccal"
        sign = 1.0 if side == "lingual" else -1.0
        full = index >= p.half_goal_primitives
        size = p.lingual_goal_rad if side == "lingual" else p.buccal_goal_rad
        goal = sign * size * (1.0 if full else 0.5)
        start = ref
        t_start = reading.t_s
        xs, ys = [], []
        for j in range(n_move + n_dwell):
            u = min(1.0, (j + 1) / n_move)
            a, f = shapes.at(u)
            target = start + (goal - start) * a
            ref += min(step, max(-step, target - ref))
            ref = min(limits.max_angle_rad, max(-limits.max_angle_rad, ref))
            ramp = min(1.0, elapsed / n_move)
            fz = fz_command(p, f, pulling, ramp)
            if fz is not None:
                fz = min(limits.max_fz_N, max(-limits.max_fz_N, fz))
            robot.command(ref, fz)
            reading = robot.wait()
            elapsed += 1
            if j < n_move and sign * reading.theta_rad > 0.1 * size:
                xs.append(abs(reading.theta_rad))
                ys.append(abs(reading.fy_N))
            obs = robot.observations()
            if obs["extracted"] or obs["root_fracture"]:
                done = True
                break
        x, y = np.asarray(xs), np.asarray(ys)
        slope = float(x @ y / (x @ x)) if len(x) >= 3 else float("nan")
        if full and np.isfinite(slope):
            ref_slope = first_slope[side]
            if ref_slope is None:
                first_slope[side] = slope
            elif p.fz_mode == "periodic" and slope < p.pull_slope_fraction * ref_slope:
                pulling = True
        prims.append({"index": index, "side": side, "goal_rad": goal, "t_start_s": t_start,
                      "t_end_s": reading.t_s, "felt_slope_N_per_rad": slope,
                      "pulling": pulling})
        if done:
            break
    robot.finish()
    return prims




def control_node_batch(robot: BatchedRobot, teeth: list[Tooth], policies: list[FcePolicyConfig],
                       shapes: list[PolicyShapes], limits: RobotConfig) -> list[list[dict]]:
    """:func:`control_node` for many trials at once, one robot and tooth each.

    Every trial's state machine (reference, goal, felt slopes, pulling) is an
    array over the trials that still run; all of them command at the same ticks
    (their policies must share ``primitive_duration_s``, ``dwell_s`` and
    ``max_primitives``), and a trial whose tooth came out or fractured leaves the
    arrays at the tick :func:`control_node` would stop it. The commands and what
    is returned are those of :func:`control_node` on each trial alone.
    """
    hz = robot.command_hz
    step = limits.max_velocity_rad_s / hz * (1.0 - 1e-9)
    p0 = policies[0]
    n_move = max(1, round(p0.primitive_duration_s * hz))
    n_dwell = max(0, round(p0.dwell_s * hz))
    for p in policies:
        if (max(1, round(p.primitive_duration_s * hz)), max(0, round(p.dwell_s * hz)),
                p.max_primitives) != (n_move, n_dwell, p0.max_primitives):
            raise ValueError("control_node_batch: the policies of one batch must share "
                             "primitive_duration_s, dwell_s and max_primitives")
    n = len(policies)

    def arr(get, dtype=np.float64):
        return np.array([get(p) for p in policies], dtype=dtype)

    lingual_goal, buccal_goal = arr(lambda p: p.lingual_goal_rad), arr(lambda p: p.buccal_goal_rad)
    half = arr(lambda p: p.half_goal_primitives, int)
    mode = np.array([p.fz_mode for p in policies])
    periodic, constant = mode == "periodic", mode == "constant"
    has_fz = mode != "none"
    trend_min, trend_max = arr(lambda p: p.fz_trend_min_N), arr(lambda p: p.fz_trend_max_N)
    oscillation, fz_constant = arr(lambda p: p.fz_oscillation_N), arr(lambda p: p.fz_constant_N)
    pull_fraction = arr(lambda p: p.pull_slope_fraction)
    by_shape = {s.name: s for s in shapes}
    shape_of = np.array([s.name for s in shapes])

    reading = robot.reset(teeth)
    rows = np.arange(n)                         # trial of each row still running
    ref = np.zeros(n)
    first = {"lingual": np.full(n, np.nan), "buccal": np.full(n, np.nan)}
    pulling = np.zeros(n, bool)
    prims: list[list[dict]] = [[] for _ in range(n)]
    elapsed = 0
    xs = np.empty((n_move, n))
    ys = np.empty((n_move, n))
    for index in range(p0.max_primitives):
        if len(rows) == 0:
            break
        side = "lingual" if index % 2 == 0 else "buccal"
        sign = 1.0 if side == "lingual" else -1.0
        full = index >= half[rows]
        size = lingual_goal[rows] if side == "lingual" else buccal_goal[rows]
        goal = sign * size * np.where(full, 1.0, 0.5)
        start = ref.copy()
        t_start = reading["t_s"]
        count = np.zeros(len(rows), int)
        for j in range(n_move + n_dwell):
            u = min(1.0, (j + 1) / n_move)
            a = np.empty(len(rows))
            f = np.empty(len(rows))
            for name, s in by_shape.items():
                here = shape_of[rows] == name
                a[here], f[here] = s.at(u)
            target = start + (goal - start) * a
            ref = ref + _min(step, _max(-step, target - ref))
            ref = _min(limits.max_angle_rad, _max(-limits.max_angle_rad, ref))
            ramp = min(1.0, elapsed / n_move)
            r = rows
            fz = np.where(constant[r], fz_constant[r], np.nan)
            if periodic[r].any():
                fz = np.where(periodic[r],
                              policy_fz(f, pulling, ramp, trend_min[r], trend_max[r],
                                        oscillation[r]), fz)
            fz = _min(limits.max_fz_N, _max(-limits.max_fz_N, fz))
            robot.command(ref, fz, has_fz[r])
            reading = robot.wait()
            elapsed += 1
            theta = reading["theta_rad"]
            if j < n_move:
                felt = sign * theta > 0.1 * size
                cols = np.flatnonzero(felt)
                xs[count[cols], cols] = np.abs(theta[cols])
                ys[count[cols], cols] = np.abs(reading["fy_N"][cols])
                count[cols] += 1
            obs = robot.observations()
            done = obs["extracted"] | obs["root_fracture"]
            last = j == n_move + n_dwell - 1
            if not (done.any() or last):
                continue
            ended = np.ones(len(rows), bool) if last else done
            for i in np.flatnonzero(ended):
                c = count[i]
                x, y = np.array(xs[:c, i]), np.array(ys[:c, i])
                slope = float(x @ y / (x @ x)) if len(x) >= 3 else float("nan")
                if full[i] and np.isfinite(slope):
                    ref_slope = first[side][i]
                    if np.isnan(ref_slope):
                        first[side][i] = slope
                    elif periodic[rows[i]] and slope < pull_fraction[rows[i]] * ref_slope:
                        pulling[i] = True
                prims[rows[i]].append({
                    "index": index, "side": side, "goal_rad": float(goal[i]),
                    "t_start_s": t_start, "t_end_s": reading["t_s"],
                    "felt_slope_N_per_rad": slope, "pulling": bool(pulling[i])})
            if done.any():
                robot.leave(done)
                keep = ~done
                rows, ref, start, goal, size, full = (v[keep] for v in (rows, ref, start, goal,
                                                                        size, full))
                pulling, count = pulling[keep], count[keep]
                first = {k: v[keep] for k, v in first.items()}
                xs, ys = xs[:, keep], ys[:, keep]
                reading = {k: (v[keep] if np.ndim(v) else v) for k, v in reading.items()}
            if last or len(rows) == 0:
                break
    if len(rows):
        robot.leave(np.ones(len(rows), bool))
    return prims
