"""Factor-Controlled Experiments (Ch 3, Sec 7-2, 7-3, 8-2): hypotheses, trials, verdicts.

A hypothesis (``conf/hypothesis/<name>.yaml``, ``docs/fce.md``) changes exactly
one factor of the working policy of Sec 7-3 in one arm, or tests the working
policy itself against a reference rate. Each trial samples a tooth from the
rig population (paired arms share the tooth, like the opposite teeth of
Sec 8-2-3), runs the control node on the simulated robot
(:mod:`toothpbd.world.robot`), records raw recordings in the lab format, and
analyses them with the same code as the demonstrations
(:func:`~toothpbd.analysis.analyse.analyse_demo`). The experimenter's observations
(extracted, gum damage, root or bone fracture) are noted in each recording's
``setup.yaml`` under ``observations``, as a lab would note them. The verdict
comes from :mod:`toothpbd.experiments.stats`.

The control node (Sec 7-2, 6-3): alternating lingual and buccal primitives; the
reference of each is the learned policy's GMR angle shape (by default the pig
jaw's buccal one, applied to both sides of the plastic jaw, Sec 7-3) rescaled
from the previous goal to the new one, sent at 10 Hz, rate-limited to the
robot's velocity limit; the first ``half_goal_primitives`` go to half the goals
for safety. F_z: ``periodic`` is the learned F_z shape as ±``fz_oscillation_N``
around a trend that presses at ``fz_trend_min_N`` and pulls at
``fz_trend_max_N`` once the felt F_y–angle slope has fallen below
``pull_slope_fraction`` of the first full primitive's; ``constant`` holds
``fz_constant_N``; ``none`` leaves the force overlay off.
"""

from __future__ import annotations

import dataclasses
import json
import math
import operator
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from toothpbd.config import (
    Config,
    FcePolicyConfig,
    HypothesisConfig,
    RigConfig,
    RobotConfig,
)
from toothpbd.errors import ConfigError, DatasetError
from toothpbd.experiments.stats import TESTS, TestResult, min_p_value, one_arm, paired, unpaired
from toothpbd.world.rig import Tooth, ToothParams, sample_tooth
from toothpbd.world.robot import RobotBackend, SimulatedRobot

GRID = np.linspace(0.0, 1.0, 201)
FZ_MODES = ("periodic", "constant", "none")
BOOL_MEASURES = ("loosened", "extracted", "gum_damage", "root_fracture", "bone_fracture")
FLOAT_MEASURES = ("slope_ratio", "iterations_until_loose", "fy_trend_ratio", "fy_trend_N",
                  "fz_trend_N", "fz_residual_N", "side_asymmetry", "primitives")
OPS: dict[str, Callable[[float, float], bool]] = {
    ">=": operator.ge, ">": operator.gt, "<=": operator.le, "<": operator.lt}
OBSERVATIONS = ("extracted", "gum_damage", "root_fracture", "bone_fracture")


# ------------------------------------------------------------------ shapes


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
    from toothpbd.learning.learn import load_policy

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


# ------------------------------------------------------------ control node


def fz_command(p: FcePolicyConfig, fz_shape: float, pulling: bool, ramp: float
               ) -> float | None:
    """The F_z command (N, + up; None: overlay off) for the learned F_z shape's value
    ``fz_shape`` ∈ [0, 1] at this instant of the primitive (Sec 6-3-2, 7-3)."""
    if p.fz_mode == "none":
        return None
    if p.fz_mode == "constant":
        return p.fz_constant_N
    trend = p.fz_trend_max_N if pulling else p.fz_trend_min_N * ramp
    return trend + p.fz_oscillation_N * (2.0 * fz_shape - 1.0)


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


# ------------------------------------------------------------------ trials


def robot_demonstrator(cfg: Config):
    """The recorder's view of the robot: no hand tremor, only the robot's pose noise."""
    return dataclasses.replace(cfg.demonstrator, tremor_position_m=cfg.robot.pose_noise_m,
                               tremor_angle_rad=cfg.robot.pose_noise_rad)


def run_trial(trial_id: str, params: ToothParams, policy: FcePolicyConfig, cfg: Config,
              shapes: PolicyShapes, seed: tuple[int, ...]) -> dict:
    """One trial: the tooth, the robot run, its raw recording, the notebook and the truth."""
    from toothpbd.world.recorder import (
        events_truth,
        outcome_truth,
        record,
        sample_session,
        session_setup,
        session_truth,
    )

    ss = np.random.SeedSequence(list(seed))
    rng_robot, rng_session = (np.random.default_rng(s) for s in ss.spawn(2))
    tooth = Tooth(params, cfg.rig)
    robot = SimulatedRobot(cfg.robot, cfg.rig, rng_robot)
    prims = control_node(robot, tooth, policy, shapes, cfg.robot)
    traj = robot.trajectory()
    demo = robot_demonstrator(cfg)
    session = sample_session(policy.tooth, cfg.rig, demo, rng_session)
    session = dataclasses.replace(session, approach_rotvec=np.zeros(3))
    pose, wrench = record(traj, tooth, session, cfg.rig, demo, rng_session)
    observations = robot.observations()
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
    log = robot.log
    commands = pd.DataFrame({"trial_id": trial_id, "t_s": np.asarray(log.t_s) + t0,
                             "theta_ref_rad": log.theta_ref_rad, "fz_ref_N": log.fz_ref_N})
    actual = pd.DataFrame({"trial_id": trial_id, "t_s": traj.t + t0, "theta_rad": traj.theta,
                           "phase": traj.phase})
    node = pd.DataFrame(prims)
    node.insert(0, "trial_id", trial_id)
    node[["t_start_s", "t_end_s"]] += t0
    return {"trial_id": trial_id, "setup": setup, "pose": pose, "wrench": wrench,
            "truth": truth, "commands": commands, "actual": actual[::10], "node": node,
            "clipped": log.clipped}


# --------------------------------------------------------------- measures


def _moving_mean(x: np.ndarray, n: int) -> np.ndarray:
    n = max(1, min(n, len(x)))
    c = np.cumsum(np.concatenate([[0.0], x]))
    half = n // 2
    lo = np.clip(np.arange(len(x)) - half, 0, len(x))
    hi = np.clip(np.arange(len(x)) - half + n, 0, len(x))
    return (c[hi] - c[lo]) / (hi - lo)


def elastic_slopes(primitives: pd.DataFrame, samples: pd.DataFrame,
                   fraction: float = 0.5) -> np.ndarray:
    """|F_y| per rad on the way out of each primitive, below ``fraction`` of its peak |F_y|.

    The slope of the elastic part of the F_y–angle contour (Fig 8-6, right),
    from the rest angle: damage lowers it, and so does the dead zone of a
    widening socket. A least-squares line through the origin of the kept
    (|angle|, |F_y|) points.
    """
    prim = samples["primitive"].to_numpy()
    ox = samples["ox_rad"].to_numpy()
    vel = samples["ox_vel_rad_s"].to_numpy()
    fy = np.abs(samples["fy_N"].to_numpy())
    out = np.full(len(primitives), np.nan)
    for j, index in enumerate(primitives["index"].to_numpy()):
        m = (prim == index) & (np.sign(vel) == np.sign(ox)) & (np.abs(ox) > 0.02)
        if m.sum() < 5:
            continue
        x, y = np.abs(ox[m]), fy[m]
        keep = y <= fraction * y.max()
        if keep.sum() < 3:
            continue
        out[j] = float(x[keep] @ y[keep] / (x[keep] @ x[keep]))
    return out


def trial_measures(primitives: pd.DataFrame, samples: pd.DataFrame,
                   observations: dict[str, bool], policy: FcePolicyConfig,
                   loose_slope_ratio: float) -> dict[str, Any]:
    """Per-trial outcomes from the transform analysis of one FCE recording.

    - ``slope_ratio``: per side, the mean |F_y–angle slope| of the last two
      full-goal primitives over that of the first (Sec 7-3: loosening is a
      slope decrease of the contour); the mean over the sides.
    - ``loosened``: ``slope_ratio ≤ loose_slope_ratio``.
    - ``iterations_until_loose``: the first primitive (1-based) at that ratio.
    - ``fy_trend_ratio``: |b| of the least-squares fit F_y ≈ a T_x + a' |T_x| +
      b F_z + c — the F_y that follows F_z, per N of it, once the rocking (T_x)
      and the socket's vertical reaction to it (|T_x|) are accounted for; so the
      F_y trend that F_z's trend causes is ``fy_trend_ratio`` times the F_z trend
      (Sec 7-3's criterion compares the ratio with 1/3). ``fz_trend_N`` is the
      range of the F_z trend (moving mean over one lingual–buccal cycle) and
      ``fy_trend_N = fy_trend_ratio × fz_trend_N``.
    - ``fz_residual_N``: the 95th percentile of |F_z| while rocking (Fig 8-7).
    - ``side_asymmetry``: |ln(first lingual slope / first buccal slope)| of the
      full-goal primitives (0 for "two buccal sides").
    """
    out: dict[str, Any] = {k: bool(observations.get(k, False)) for k in OBSERVATIONS}
    nan = float("nan")
    ratios, refs = [], {}
    first_loose = nan
    prims = primitives.assign(slope=elastic_slopes(primitives, samples))
    for side in ("lingual", "buccal"):
        s = prims[prims["side"] == side]
        if s.empty:
            continue
        reach = s["goal_rad"].abs()
        full = s[reach >= 0.75 * reach.max()]
        slopes = full["slope"].to_numpy()
        if len(slopes) == 0 or not np.isfinite(slopes[0]) or slopes[0] <= 0:
            continue
        refs[side] = slopes[0]
        if len(slopes) >= 3:
            ratios.append(float(np.mean(slopes[-2:]) / slopes[0]))
        below = np.flatnonzero(slopes / slopes[0] <= loose_slope_ratio)
        if len(below):
            first = float(full["index"].to_numpy()[below[0]] + 1)
            first_loose = first if not np.isfinite(first_loose) else min(first_loose, first)
    out["slope_ratio"] = float(np.mean(ratios)) if ratios else nan
    out["loosened"] = bool(ratios) and out["slope_ratio"] <= loose_slope_ratio
    out["iterations_until_loose"] = first_loose
    out["side_asymmetry"] = (abs(math.log(refs["lingual"] / refs["buccal"]))
                             if len(refs) == 2 else nan)
    out["primitives"] = float(len(primitives))
    fy = samples["fy_N"].to_numpy()
    fz = samples["fz_N"].to_numpy()
    tx = samples["tx_Nm"].to_numpy()
    t = samples["t_s"].to_numpy()
    rate = (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 else 1.0
    cycle = 2.0 * (policy.primitive_duration_s + policy.dwell_s)
    fz_trend = _moving_mean(fz, round(cycle * rate))
    out["fz_trend_N"] = float(np.ptp(fz_trend)) if len(fz) else nan
    if len(fz) > 10 and out["fz_trend_N"] > 1.0:
        X = np.column_stack([tx, np.abs(tx), fz, np.ones_like(tx)])
        coef = np.linalg.lstsq(X, fy, rcond=None)[0]
        out["fy_trend_ratio"] = float(abs(coef[2]))
        out["fy_trend_N"] = out["fy_trend_ratio"] * out["fz_trend_N"]
    else:
        out["fy_trend_ratio"] = nan
        out["fy_trend_N"] = nan
    out["fz_residual_N"] = float(np.percentile(np.abs(fz), 95)) if len(fz) else nan
    return out


def meets(criterion, measures: dict[str, Any]) -> bool:
    """Whether one trial meets the hypothesis's criterion (NaN never does)."""
    v = measures[criterion.measure]
    if criterion.measure in BOOL_MEASURES:
        return bool(v)
    return bool(np.isfinite(v) and OPS[criterion.op](v, criterion.threshold))


# ------------------------------------------------------------- hypothesis


def chosen_test(h: HypothesisConfig) -> str:
    """The test a hypothesis uses (``auto``: binomial, exact McNemar or Boschloo)."""
    if h.test != "auto":
        return h.test
    if len(h.arms) == 1:
        return "binomial"
    return "mcnemar" if h.paired else "boschloo"


def _coerce(key: str, value: Any, default: Any) -> Any:
    if isinstance(default, bool) or isinstance(default, str):
        if type(value) is not type(default):
            raise ConfigError(key, value, f"must be a {type(default).__name__}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, value, "must be an integer")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(key, value, "must be a number")
    return float(value)


def check_policy(p: FcePolicyConfig, robot: RobotConfig, rig: RigConfig, key: str) -> None:
    """Reject a policy that the robot must not run, naming the key."""

    def bad(name: str, value: Any, reason: str) -> ConfigError:
        return ConfigError(f"{key}.{name}", value, reason)

    if p.jaw not in ("plastic", "pig"):
        raise bad("jaw", p.jaw, "must be 'plastic' or 'pig'")
    if p.tooth not in rig.tooth_strength:
        raise bad("tooth", p.tooth, f"must be one of {sorted(rig.tooth_strength)}")
    if p.fz_mode not in FZ_MODES:
        raise bad("fz_mode", p.fz_mode, f"must be one of {list(FZ_MODES)}")
    for name in ("lingual_goal_rad", "buccal_goal_rad"):
        v = getattr(p, name)
        if not 0.0 < v <= robot.max_angle_rad:
            raise bad(name, v, f"must be in (0, robot.max_angle_rad={robot.max_angle_rad}] "
                      "(a goal is a magnitude on its side)")
    if not p.primitive_duration_s > 0:
        raise bad("primitive_duration_s", p.primitive_duration_s, "must be > 0")
    if p.dwell_s < 0:
        raise bad("dwell_s", p.dwell_s, "must be >= 0")
    if p.max_primitives < 1:
        raise bad("max_primitives", p.max_primitives, "must be >= 1")
    if p.half_goal_primitives < 0:
        raise bad("half_goal_primitives", p.half_goal_primitives, "must be >= 0")
    speed = (p.lingual_goal_rad + p.buccal_goal_rad) / p.primitive_duration_s
    if speed > robot.max_velocity_rad_s:
        raise bad("primitive_duration_s", p.primitive_duration_s,
                  f"moving {p.lingual_goal_rad + p.buccal_goal_rad:g} rad from goal to goal in "
                  f"it needs {speed:.3g} rad/s on average, above robot.max_velocity_rad_s="
                  f"{robot.max_velocity_rad_s}")
    peak = {"periodic": max(abs(p.fz_trend_min_N), abs(p.fz_trend_max_N)) + p.fz_oscillation_N,
            "constant": abs(p.fz_constant_N), "none": 0.0}[p.fz_mode]
    if peak > robot.max_fz_N:
        name = "fz_constant_N" if p.fz_mode == "constant" else "fz_oscillation_N"
        raise bad(name, getattr(p, name), f"F_z would reach {peak:g} N, above "
                  f"robot.max_fz_N={robot.max_fz_N}")
    if p.fz_oscillation_N < 0:
        raise bad("fz_oscillation_N", p.fz_oscillation_N, "must be >= 0")
    if not 0 < p.pull_slope_fraction < 1:
        raise bad("pull_slope_fraction", p.pull_slope_fraction, "must be in (0, 1)")


def arm_policies(cfg: Config) -> list[FcePolicyConfig]:
    """The policy of every arm of ``cfg.hypothesis``: ``fce.policy`` with the arm's factor.

    Raises
    ------
    ConfigError
        An unknown factor, a value of the wrong type or outside the robot's or
        rig's limits, an unknown measure or test, or too few trials for the test
        to ever reach α; the key is named.
    """
    h = cfg.hypothesis
    alpha = h.alpha if h.alpha is not None else cfg.fce.alpha
    if not 0 < alpha < 0.5:
        raise ConfigError("hypothesis.alpha", alpha, "must be in (0, 0.5)")
    if len(h.arms) not in (1, 2):
        raise ConfigError("hypothesis.arms", len(h.arms),
                          "needs 1 arm (against p0) or 2 arms (control, treatment)")
    names = [a.name for a in h.arms]
    if len(set(names)) != len(names):
        raise ConfigError("hypothesis.arms", names, "arm names must differ")
    known = {f.name: f.default for f in dataclasses.fields(FcePolicyConfig)}
    policies = []
    for i, arm in enumerate(h.arms):
        values = {}
        for k, v in dict(arm.policy).items():
            key = f"hypothesis.arms[{i}].policy.{k}"
            if k not in known:
                raise ConfigError(key, v, f"unknown factor; the policy's factors are "
                                  f"{sorted(known)}")
            values[k] = _coerce(key, v, known[k])
        base = dataclasses.replace(cfg.fce.policy)
        p = dataclasses.replace(base, **values)
        check_policy(p, cfg.robot, cfg.rig, f"hypothesis.arms[{i}].policy" if values
                     else "fce.policy")
        policies.append(p)
    c = h.criterion
    if c.measure in BOOL_MEASURES:
        if c.op is not None or c.threshold is not None:
            raise ConfigError("hypothesis.criterion.op", c.op,
                              f"{c.measure!r} is a yes/no outcome; give no op or threshold")
    elif c.measure in FLOAT_MEASURES:
        if c.op not in OPS:
            raise ConfigError("hypothesis.criterion.op", c.op,
                              f"{c.measure!r} is a number; op must be one of {list(OPS)}")
        if c.threshold is None or not math.isfinite(c.threshold):
            raise ConfigError("hypothesis.criterion.threshold", c.threshold,
                              f"{c.measure!r} needs a finite threshold")
    else:
        raise ConfigError("hypothesis.criterion.measure", c.measure,
                          f"must be one of {list(BOOL_MEASURES + FLOAT_MEASURES)}")
    if h.prediction not in ("above", "below"):
        raise ConfigError("hypothesis.prediction", h.prediction, "must be 'above' or 'below'")
    test = chosen_test(h)
    if test not in TESTS:
        raise ConfigError("hypothesis.test", h.test, f"must be 'auto' or one of {list(TESTS)}")
    if (test == "binomial") != (len(h.arms) == 1) or (test == "mcnemar" and not h.paired) \
            or (test in ("fisher", "boschloo") and h.paired):
        raise ConfigError("hypothesis.test", test,
                          f"does not fit {len(h.arms)} arm(s) with paired={h.paired}")
    if len(h.arms) == 1 and not 0 < h.p0 < 1:
        raise ConfigError("hypothesis.p0", h.p0, "must be in (0, 1)")
    if not 0 <= h.min_effect <= 1:
        raise ConfigError("hypothesis.min_effect", h.min_effect, "must be in [0, 1]")
    if h.trials < 1:
        raise ConfigError("hypothesis.trials", h.trials, "must be >= 1")
    evaluate_thesis(h, alpha)
    best = min_p_value(test, h.trials, h.p0, h.prediction)
    if best >= alpha:
        raise ConfigError("hypothesis.trials", h.trials,
                          f"too few for the {test} test: even the most extreme outcome gives "
                          f"p = {best:.3g} >= alpha = {alpha}")
    return policies


def teeth(cfg: Config, policy: FcePolicyConfig, arm: int) -> list[tuple[ToothParams, tuple]]:
    """The sampled tooth and the trial seed of every trial of one arm.

    Paired arms share their teeth and seeds (the same tooth under both arms);
    unpaired arms draw their own.
    """
    h = cfg.hypothesis
    stream = 0 if h.paired else arm + 1
    out = []
    for i in range(h.trials):
        seed = (cfg.seed, stream, i)
        rng = np.random.default_rng(np.random.SeedSequence([*seed, 99]))
        out.append((sample_tooth(policy.jaw, policy.tooth, cfg.rig, rng), seed))
    return out


def evaluate_thesis(h: HypothesisConfig, alpha: float) -> dict | None:
    """The hypothesis's test on the thesis's own counts (``thesis.counts``), or None."""
    counts = [list(c) for c in h.thesis.counts]
    if not counts:
        return None
    if len(counts) != len(h.arms) or any(len(c) != 2 or not 0 <= c[0] <= c[1] or c[1] < 1
                                         for c in counts):
        raise ConfigError("hypothesis.thesis.counts", counts,
                          f"needs one [met, trials] pair per arm ({len(h.arms)}), "
                          "0 <= met <= trials, trials >= 1")
    if len(counts) == 1:
        r = one_arm(counts[0][0], counts[0][1], h.p0, h.prediction, alpha)
    else:
        (kc, nc), (kt, nt) = counts
        r = unpaired(kc, nc, kt, nt, h.prediction, alpha, h.min_effect, "boschloo")
    return r.to_dict()


def evaluate(h: HypothesisConfig, trials: pd.DataFrame, alpha: float) -> TestResult:
    """The test result of ``h`` on the per-trial table (column ``met``)."""
    test = chosen_test(h)
    names = [a.name for a in h.arms]
    if test == "binomial":
        met = trials.loc[trials["arm"] == names[0], "met"].to_numpy(dtype=bool)
        return one_arm(int(met.sum()), len(met), h.p0, h.prediction, alpha)
    c = trials[trials["arm"] == names[0]].sort_values("trial")["met"].to_numpy(dtype=bool)
    t = trials[trials["arm"] == names[1]].sort_values("trial")["met"].to_numpy(dtype=bool)
    if test == "mcnemar":
        return paired(c, t, h.prediction, alpha, h.min_effect)
    return unpaired(int(c.sum()), len(c), int(t.sum()), len(t), h.prediction, alpha,
                    h.min_effect, test)


# ------------------------------------------------------------- experiment


@dataclass
class Experiment:
    """Everything one hypothesis produced: the trial table, logs, analysis, verdict."""

    trials: pd.DataFrame
    commands: pd.DataFrame
    node: pd.DataFrame
    samples: pd.DataFrame
    primitives: pd.DataFrame
    metrics: dict


def _run_job(job: tuple) -> dict:
    """Run one trial, write its recording into ``raw_dir`` and analyse it from there."""
    trial_id, arm, k, params, policy, cfg, shapes, seed, raw_dir = job
    r = run_trial(trial_id, params, policy, cfg, shapes, seed)
    write_recordings([r], raw_dir)
    out = analyse_trial(trial_id, arm, k, policy, cfg, raw_dir)
    out["row"]["clipped_commands"] = r["clipped"]
    out.update(commands=r["commands"], actual=r["actual"], node=r["node"])
    return out


def _analyse_job(job: tuple) -> dict:
    return analyse_trial(*job)


def analyse_trial(trial_id: str, arm: str, k: int, policy: FcePolicyConfig, cfg: Config,
                  raw_dir: Path) -> dict:
    """Ingest and analyse the recording ``raw_dir/<trial_id>``; its row of the trial table."""
    from toothpbd.analysis.analyse import analyse_demo
    from toothpbd.data.ingest import ingest_dataset
    from toothpbd.errors import RecordingError

    row: dict[str, Any] = {"hypothesis": cfg.hypothesis.name, "arm": arm, "trial": k,
                           "trial_id": trial_id, "clipped_commands": -1}
    out: dict[str, Any] = {"row": row, "commands": None, "actual": None, "node": None,
                           "samples": None, "primitives": None}
    # an invalid recording is an error (RecordingError, naming file, column and row);
    # one the analysis cannot use (e.g. the tooth came out in the first push) is a result
    ing = ingest_dataset(raw_dir, cfg.validation, cfg.repair, cfg.align,
                         {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench},
                         only=[trial_id])
    setup = ing.setups[trial_id]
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
    try:
        a = analyse_demo(trial_id, ing.samples.drop(columns="demo_id"), setup, cfg.transform)
    except RecordingError as exc:
        row.update({"analysed": False, "analysis_error": str(exc)})
        return out
    row.update({"samples_trimmed": a.qc["samples_trimmed"], "samples_out": a.qc["samples_out"]})
    obs = setup.extra.get("observations", {})
    m = trial_measures(a.primitives, a.samples, obs, policy, cfg.fce.loose_slope_ratio)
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
        A recording that belongs to no arm of the hypothesis, or an arm without any.
    """
    import re

    from toothpbd.data.recording import list_demos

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
    for a in sorted(names):
        if not any(f[1] == a for f in found):
            raise DatasetError(f"fce.recordings: {recordings} has no recording of arm {a!r} "
                               f"(expected {a}_00/, {a}_01/, ...)")
    return sorted(found, key=lambda f: ([x.name for x in h.arms].index(f[1]), f[2]))


def run_trials(jobs: list[tuple], n_jobs: int, job=_run_job) -> list[dict]:
    """Run ``job`` on every entry of ``jobs``, in forked processes when ``n_jobs > 1``;
    results in job order."""
    if n_jobs > 1 and len(jobs) > 1:
        from joblib import Parallel, delayed

        return Parallel(n_jobs=n_jobs, backend="multiprocessing")(
            delayed(job)(j) for j in jobs)
    return [job(j) for j in jobs]


def write_recordings(results: list[dict], raw_dir: Path) -> None:
    """Write every trial in the raw format (``docs/recording-format.md``) plus its truth."""
    from toothpbd.data.recording import TRUTH_DIR
    from toothpbd.io import write_json, write_parquet, write_yaml

    for r in results:
        d = raw_dir / r["trial_id"]
        write_parquet(r["pose"], d / "pose.parquet")
        write_parquet(r["wrench"], d / "wrench.parquet")
        write_yaml(r["setup"].to_dict(), d / "setup.yaml")
        write_json(r["truth"], raw_dir / TRUTH_DIR / f"{r['trial_id']}.json")


def run_experiment(cfg: Config, models_dir: str | Path, raw_dir: Path) -> Experiment:
    """Run hypothesis ``cfg.hypothesis``: trials, recordings into ``raw_dir``, analysis, test.

    The hypothesis is checked (:func:`arm_policies`) before any trial runs. Each
    trial is run, recorded and analysed in one job (``fce.n_jobs`` processes).
    """
    h = cfg.hypothesis
    policies = arm_policies(cfg)
    alpha = h.alpha if h.alpha is not None else cfg.fce.alpha
    raw_dir = Path(raw_dir)
    if cfg.fce.recordings is not None:
        # a lab's own FCE runs: analyse the recordings, run nothing
        from toothpbd.data.ingest import ingest_dataset

        policy_of = {a.name: p for a, p in zip(h.arms, policies, strict=True)}
        found = recorded_trials(raw_dir, h)
        # every problem of every recording at once, before any analysis
        ingest_dataset(raw_dir, cfg.validation, cfg.repair, cfg.align,
                       {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench},
                       only=[f[0] for f in found])
        jobs = [(tid, arm, k, policy_of[arm], cfg, raw_dir) for tid, arm, k in found]
        results = run_trials(jobs, cfg.fce.n_jobs, _analyse_job)
    else:
        shapes = {p.shape: policy_shapes(models_dir, p.shape) for p in policies}
        jobs = []
        for i, (arm, policy) in enumerate(zip(h.arms, policies, strict=True)):
            for k, (params, seed) in enumerate(teeth(cfg, policy, i)):
                jobs.append((f"{arm.name}_{k:02d}", arm.name, k, params, policy, cfg,
                             shapes[policy.shape], seed, raw_dir))
        results = run_trials(jobs, cfg.fce.n_jobs)
    trials = pd.DataFrame([r["row"] for r in results])
    for col in ("met", *BOOL_MEASURES):
        if col not in trials:
            trials[col] = False
        trials[col] = trials[col].fillna(False).astype(bool)
    analysed = trials[trials["analysed"]]
    if len(h.arms) == 2 and h.paired:
        ok = analysed.groupby("trial")["arm"].nunique()
        analysed = analysed[analysed["trial"].isin(ok[ok == 2].index)]
    if analysed.empty or any((analysed["arm"] == a.name).sum() == 0 for a in h.arms):
        failed = trials[~trials["analysed"]]
        reasons = "; ".join(f"{r.trial_id}: {r.analysis_error.splitlines()[-1].strip()}"
                            for r in failed.head(3).itertuples())
        raise DatasetError(f"hypothesis {h.name}: no trial of some arm could be analysed "
                           f"({len(failed)} of {len(trials)} failed; {reasons})")
    result = evaluate(h, analysed, alpha)
    summary = {}
    for arm, policy in zip(h.arms, policies, strict=True):
        t = trials[trials["arm"] == arm.name]
        a_ok = t[t["analysed"]]
        summary[arm.name] = {
            "policy": dict(arm.policy), "trials": len(t), "analysed": len(a_ok),
            "not_analysed": int(len(t) - len(a_ok)),
            "met": int(a_ok["met"].sum()),
            **{k: int(a_ok[k].sum()) for k in BOOL_MEASURES},
            "iterations_until_loose_median": _median(a_ok, "iterations_until_loose"),
            "slope_ratio_median": _median(a_ok, "slope_ratio"),
            "fy_trend_ratio_median": _median(a_ok, "fy_trend_ratio"),
            "fz_trend_N_median": _median(a_ok, "fz_trend_N"),
            "fz_residual_N_median": _median(a_ok, "fz_residual_N"),
            "clipped_commands": (int(t["clipped_commands"].sum())
                                 if cfg.fce.recordings is None else None),
            "fz_mode": policy.fz_mode,
        }
    counted = ("rows_read_pose", "rows_read_wrench", "rows_dropped_duplicate", "values_filled",
               "rows_inserted", "rows_dropped_unaligned", "rows_aligned", "samples_trimmed",
               "samples_out")
    qc = {k: int(trials[k].fillna(0).sum()) for k in counted if k in trials}
    qc["trials_not_analysed"] = int((~trials["analysed"]).sum())
    metrics = {
        "hypothesis": h.name, "statement": h.statement, "section": h.section,
        "qc": qc,
        "factor": h.factor, "criterion": dataclasses.asdict(h.criterion),
        "prediction": h.prediction, "p0": h.p0 if len(h.arms) == 1 else None,
        "min_effect": h.min_effect, "paired": h.paired, "trials_per_arm": h.trials,
        "alpha": alpha, "loose_slope_ratio": cfg.fce.loose_slope_ratio,
        "arms": summary, "test": result.to_dict(), "verdict": result.verdict,
        "thesis": dataclasses.asdict(h.thesis) | {"test": evaluate_thesis(h, alpha)},
        "depends_on": list(h.depends_on),
        "pairs_used": int(len(analysed) // len(h.arms)) if h.paired else None,
    }
    if cfg.fce.recordings is None:
        commands = pd.concat([r["commands"] for r in results], ignore_index=True)
        node = pd.concat([r["node"] for r in results], ignore_index=True)
        actual = pd.concat([r["actual"] for r in results], ignore_index=True)
        commands = pd.merge_asof(commands.sort_values("t_s"), actual.sort_values("t_s"),
                                 on="t_s", by="trial_id", direction="nearest")
        commands = commands.sort_values(["trial_id", "t_s"], kind="stable")
        commands = commands.reset_index(drop=True)
    else:   # a lab's runs come without the simulated robot's command log
        commands = pd.DataFrame(columns=["trial_id", "t_s", "theta_ref_rad", "fz_ref_N",
                                         "theta_rad", "phase"])
        node = pd.DataFrame(columns=["trial_id", "index", "side", "goal_rad"])
    kept = [r["samples"] for r in results if r["samples"] is not None]
    prims = [r["primitives"] for r in results if r["primitives"] is not None]
    samples = pd.concat(kept, ignore_index=True) if kept else pd.DataFrame()
    prims_all = pd.concat(prims, ignore_index=True) if prims else pd.DataFrame()
    return Experiment(trials, commands, node, samples, prims_all, metrics)


def _median(df: pd.DataFrame, col: str) -> float | None:
    if col not in df:
        return None
    v = df[col].to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if len(v) else None


# ------------------------------------------------------------------ sweeps


def collect_sweep(sweep_dir: str | Path) -> pd.DataFrame:
    """One row per job of a ``reproduce`` multirun: its overrides, the verdict, the rates.

    Each job directory holds the ``metrics.json`` and ``overrides.yaml`` the stage
    wrote there (``docs/fce.md``, "Sweeps").
    """
    import yaml

    root = Path(sweep_dir)
    jobs = sorted((p.parent for p in root.glob("*/metrics.json")),
                  key=lambda p: (len(p.name), p.name))
    if not jobs:
        raise DatasetError(f"{root} holds no job with a metrics.json (is it the directory "
                           "of a `stages/reproduce.py -m ...` multirun?)")
    rows = []
    for job in jobs:
        m = json.loads((job / "metrics.json").read_text())
        ov = job / "overrides.yaml"
        overrides = (yaml.safe_load(ov.read_text()) or {}).get("overrides", []) \
            if ov.exists() else []
        row: dict[str, Any] = {"job": job.name, "overrides": " ".join(overrides),
                               "hypothesis": m["hypothesis"], "verdict": m["verdict"],
                               "test": m["test"]["test"], "p_value": m["test"]["p_value"],
                               "effect": m["test"]["effect"]}
        for arm, rate in zip(m["arms"], m["test"]["rates"], strict=True):
            row[f"{arm}_met"] = f"{rate['k']}/{rate['n']}"
        rows.append(row)
    return pd.DataFrame(rows)
