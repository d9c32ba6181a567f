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
from toothpbd.world.robot import RobotBackend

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



def policy_shapes(models_dir: str | Path, name: str) -> PolicyShapes:
    """The shapes of ``models/policy_<name>`` (e.g. ``pig_buccal``)."""
    path = Path(models_dir) / f"policy_{name}"
    if not path.with_suffix(".npz").exists():
        raise ConfigError("fce.policy.shape", name,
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

