"""The closed-loop simulation of Ch 7-1: decision, controller, environment, dynamics.

Runs on the *learned* models only (never on the rig), N trials in lock-step as
arrays with per-trial state machines (masks, no Python branching per trial):

- **Decision level** (Fig 7-2): two primitives, lingual and buccal; the
  reference of a primitive is the policy's GMR angle shape scaled from its
  start (the previous goal) to its goal, sent at ``decision_hz`` and held in
  between, rate-limited and clipped to the safety limits. A primitive ends when
  its goal is reached and held for ``dwell_s``, or when the ultimate-strength
  detector fires (lingual). Pig jaw lingual goals: phase 1 grows them until a
  movement enters the plastic region, phase 2 repeats the goal until the slope
  has dropped by 10 %, phase 3 grows them again; buccal goals are fixed. Plastic
  jaw: phase 1 half goals, phase 2 full goals, phase 3 the same and pulling.
  F_z: the policy's F_z-of-angle shape as an oscillation of ±``fz_oscillation_N``
  around a trend that presses to ``fz_trend_min_N`` and rises to
  ``fz_pull_max_N`` once the tooth is loose (Sec 6-3-2).
- **Controller level** (Eq (7-1), (7-2)): impedance with unit mass, stiffness
  200 Nm/rad and damping ratio 0.7 (damping 2ζ√(k m), the usual critical
  damping; Eq (5-1) as printed is not); the outer controller sets the virtual
  position θ_v = r + K_ph e + K_vh ė + K_I Σe Δt.
- **Environment level** (Fig 7-4): on pig jaws, during the first
  ``pig_bone_pushes`` (null: as learned, :func:`toothpbd.learning.learn.bone_phase`)
  lingual primitives the hard bone answers lingual pushes
  linearly (``pig_bone_stiffness_factor`` × the lingual slope), with no plastic
  region (phase 1); then the learned reaction shape of the side θ is
  on, rescaled to the current slope and maximum torque of that side; the
  switching rules of Sec 5-2-2 at the start of every lingual primitive after a
  movement into the plastic region; removal below the learned slope.
- **Dynamics** (Eq (7-3)–(7-5)): unit inertia, symplectic Euler, Δt = 0.01 s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from toothpbd.learning.detector import Detector
from toothpbd.learning.policy import PolicyModel
from toothpbd.learning.reaction import ReactionModel
from toothpbd.simulation.params import SimulateConfig

GRID = np.linspace(0.0, 1.0, 401)
SIGNED_GRID = np.concatenate([-GRID[::-1], GRID[1:]])
STOP_RUNNING, STOP_REMOVED, STOP_TIME, STOP_DIVERGED = 0, 1, 2, 3
STOP_REASONS = {STOP_RUNNING: "running", STOP_REMOVED: "removed", STOP_TIME: "time limit",
                STOP_DIVERGED: "diverged"}


@dataclass(frozen=True)
class SideTables:
    """Lookup tables of one side, sampled from the learned GMR means on ``GRID``."""

    reference: np.ndarray      # normalised angle against normalised time
    fz: np.ndarray             # normalised F_z against normalised angle
    reaction: np.ndarray       # anchored torque shape against angle / range
    initial_slope_01: float
    slope_decay: float
    trend_a: float
    trend_b: float
    initial_slope: float
    removal_slope: float
    drop_slope_01: float = 0.0   # fall of the shape per unit of angle/range beyond 1
    floor_01: float = 1.0        # the shape does not fall below this
    bone_pushes: int = 0         # lingual pushes that meet the hard bone (pig jaws)


@dataclass(frozen=True)
class Models:
    """What the simulation needs from ``learn_gmr`` for one jaw."""

    jaw: str
    lingual: SideTables
    buccal: SideTables
    detector: Detector | None = None


def side_tables(policy: PolicyModel, reaction: ReactionModel) -> SideTables:
    ref = policy.angle(GRID, cov=False)[0][:, 0]
    ref = (ref - ref[0]) / (ref[-1] - ref[0])
    fz = np.clip(policy.fz_of_angle(GRID)[0][:, 0], 0.0, 1.0)
    r = reaction.rules
    return SideTables(
        reference=ref, fz=fz, reaction=reaction.shape(GRID),
        initial_slope_01=reaction.initial_slope_01,
        slope_decay=r["slope_decay_per_primitive"],
        trend_a=r["max_torque_trend"]["per_slope_Nm_per_Nm_per_rad"],
        trend_b=r["max_torque_trend"]["intercept_Nm"],
        initial_slope=r["initial_slope_Nm_per_rad"],
        removal_slope=r["removal_slope_Nm_per_rad"],
        drop_slope_01=r.get("post_range_drop_slope_01", 0.0),
        floor_01=r.get("post_range_floor_01", 1.0),
        bone_pushes=int(r.get("bone_pushes", 0)))


def bone_pushes(models: Models, cfg: SimulateConfig) -> int:
    """Lingual pushes that meet the bone: the config's, or (null) the learned ones."""
    if models.jaw == "plastic":
        return 0
    return cfg.pig_bone_pushes if cfg.pig_bone_pushes is not None else models.lingual.bone_pushes


def beyond_range(x: np.ndarray, end: np.ndarray, drop: np.ndarray, floor: np.ndarray
                 ) -> np.ndarray:
    """The shape past the demonstrated range, |x| > 1: from its value at 1 it falls
    by ``drop`` per unit of |x| − 1 down to ``floor`` (the tooth gives way)."""
    return np.maximum(np.minimum(end, floor), end - drop * (np.abs(x) - 1.0))


@dataclass
class Result:
    """Per-trial outcomes and, for the first ``keep`` trials, the trajectories."""

    stop: np.ndarray
    stop_time_s: np.ndarray
    primitives: np.ndarray
    detector_fired: np.ndarray
    sq_error: np.ndarray
    n_samples: np.ndarray
    static_error: np.ndarray
    overshoot: np.ndarray
    max_ref: np.ndarray
    max_ref_rate: np.ndarray
    max_fz: np.ndarray
    final_slope: np.ndarray
    traces: dict = field(default_factory=dict)
    slope_per_primitive: np.ndarray | None = None
    first_ultimate_s: np.ndarray | None = None
    first_fired_s: np.ndarray | None = None


class _WindowScorer:
    """Mean log-likelihood of detector windows (Eq (6-1)) in closed form for 2-D GMMs:
    the same density as ``GMM.log_pdf``, without per-call factorisations."""

    def __init__(self, det: Detector) -> None:
        g = det.gmm
        self.det = det
        inv = np.linalg.inv(g.covariances)
        self.a, self.b, self.c = inv[:, 0, 0], inv[:, 0, 1], inv[:, 1, 1]
        self.mx, self.my = g.means[:, 0], g.means[:, 1]
        self.const = (np.log(g.weights) - 0.5 * np.log(np.linalg.det(g.covariances))
                      - np.log(2.0 * np.pi))

    def __call__(self, dth: np.ndarray, dtq: np.ndarray) -> np.ndarray:
        """``dth``, ``dtq``: scaled window features, shape (n, w); returns (n,)."""
        logs = []
        for k in range(len(self.const)):
            x = dth - self.mx[k]
            y = dtq - self.my[k]
            q = x * (self.a[k] * x + (2.0 * self.b[k]) * y) + self.c[k] * (y * y)
            logs.append(self.const[k] - 0.5 * q)
        if len(logs) == 2:
            top = np.maximum(logs[0], logs[1])
            total = np.exp(logs[0] - top) + np.exp(logs[1] - top)
        else:
            top = np.maximum.reduce(logs)
            total = sum(np.exp(v - top) for v in logs)
        return (top + np.log(total)).mean(axis=1)


def _trend_torque(a: float, b: float, slope: np.ndarray) -> np.ndarray:
    return np.maximum(a * slope + b, 1e-6)


OUTPUTS = ("stop", "stop_t", "n_prim", "fired", "sq", "cnt", "static", "over", "max_ref",
           "max_rate", "max_fz", "slope_l", "first_ult", "first_fire")


def simulate(models: Models, cfg: SimulateConfig, slope_scale: np.ndarray, keep: int = 4,
             progress: bool = False, compact_min: int = 64) -> Result:
    """Run ``len(slope_scale)`` trials in lock-step; ``slope_scale`` perturbs each tooth's
    initial slopes (model perturbation).

    Finished trials are compacted out of the arrays (their outcomes kept) once at
    least ``compact_min`` of them, and half of those still in the arrays, are
    done; the first ``keep`` trials, whose trajectories are kept, stay.
    """
    n = len(slope_scale)
    L, B = models.lingual, models.buccal
    dt = cfg.dt_s
    every = round(1.0 / (cfg.decision_hz * dt))
    dt_dec = every * dt
    steps = round(cfg.duration_s / dt)
    kp = cfg.stiffness_Nm_per_rad
    kv = 2.0 * cfg.damping_ratio * np.sqrt(kp * cfg.mass)
    k_ph, k_vh, k_i = cfg.k_ph, cfg.k_vh, cfg.k_i
    reaction = np.concatenate([-B.reaction[::-1], L.reaction[1:]])
    falls = L.drop_slope_01 > 0 or B.drop_slope_01 > 0
    plastic = models.jaw == "plastic"
    det = models.detector if (cfg.use_detector and not plastic) else None
    w = det.window if det is not None else 1
    scorer = _WindowScorer(det) if det is not None and det.gmm.n_dims == 2 else None
    # the detector's window is sampled at its training rate (else at the decision rate)
    every_det = (max(1, round(1.0 / (det.rate_hz * dt))) if det is not None and det.rate_hz > 0
                 else every)

    theta = np.zeros(n)
    omega = np.zeros(n)
    integ = np.zeros(n)
    ref = np.zeros(n)
    fz_cmd = np.zeros(n)
    side = np.ones(n)                       # +1 lingual primitive, −1 buccal
    start = np.zeros(n)
    goal = np.full(n, cfg.plastic_lingual_goal_rad / 2 if plastic
                   else cfg.pig_lingual_goal_start_rad)
    k_start = np.zeros(n, dtype=np.int64)  # step at which the primitive started
    dwell = np.zeros(n)
    phase = np.ones(n)
    n_prim = np.ones(n, dtype=np.int64)
    n_lingual = np.ones(n, dtype=np.int64)
    plastic_entry = np.zeros(n, dtype=bool)
    # pig jaws, environment phase 1: the hard lingual bone answers the first lingual
    # pushes elastically, without a plastic region (Sec 7-1-3, Fig 8-4)
    pushes = bone_pushes(models, cfg)
    bone = np.full(n, pushes >= 1)
    kb = cfg.pig_bone_stiffness_factor
    bone_any = bool(bone.any())
    slope_l = L.initial_slope * slope_scale
    slope_b = B.initial_slope * slope_scale
    slope_l0 = slope_l.copy()
    tmax_l = _trend_torque(L.trend_a, L.trend_b, slope_l)
    tmax_b = _trend_torque(B.trend_a, B.trend_b, slope_b)
    active = np.ones(n, dtype=bool)
    stop = np.zeros(n, dtype=np.int64)
    stop_t = np.full(n, cfg.duration_s)
    fired = np.zeros(n, dtype=np.int64)
    first_ult = np.full(n, np.nan)
    first_fire = np.full(n, np.nan)
    sq = np.zeros(n)
    cnt = np.zeros(n)
    static = np.zeros(n)
    over = np.zeros(n)
    max_ref = np.zeros(n)
    max_rate = np.zeros(n)
    max_fz = np.zeros(n)
    slope_log: list = []
    ids = np.arange(n)                       # the trial of every row of the state arrays
    full_slope_l0 = slope_l0.copy()
    buf_th = np.zeros((w, n))   # sample-major: one contiguous row per buffered sample
    buf_tq = np.zeros((w, n))
    filled = 0
    tau_env = np.zeros(n)
    move = np.ones(n) / cfg.mass
    inv_range_l = slope_l / (L.initial_slope_01 * tmax_l)
    inv_range_b = slope_b / (B.initial_slope_01 * tmax_b)
    traces = {k: [] for k in ("t", "theta", "ref", "torque", "fz", "side", "fired",
                              "slope")}
    full = {name: v.copy() for name, v in (
        ("stop", stop), ("stop_t", stop_t), ("n_prim", n_prim), ("fired", fired), ("sq", sq),
        ("cnt", cnt), ("static", static), ("over", over), ("max_ref", max_ref),
        ("max_rate", max_rate), ("max_fz", max_fz), ("slope_l", slope_l),
        ("first_ult", first_ult), ("first_fire", first_fire))}
    rng_iter = range(steps)
    if progress:
        from tqdm import tqdm

        rng_iter = tqdm(rng_iter, desc=f"simulate {models.jaw}", unit="step",
                        mininterval=1.0)

    for k in rng_iter:
        if det is not None and k % every_det == 0:
            # ring buffer of the last w samples of angle and torque for the detector
            buf_th[filled % w] = theta
            buf_tq[filled % w] = tau_env
            filled += 1
        if k % every == 0:
            # ---------------- decision level (10 Hz)
            lingual = side > 0
            dur = cfg.primitive_duration_s
            t_prim = (k - k_start) * dt
            u = np.minimum(t_prim / dur, 1.0)
            shape = np.where(lingual, np.interp(u, GRID, L.reference),
                             np.interp(u, GRID, B.reference))
            target = start + (goal - start) * shape
            step_max = cfg.max_velocity_rad_s * dt_dec
            new_ref = np.clip(np.clip(target, ref - step_max, ref + step_max),
                              -cfg.max_angle_rad, cfg.max_angle_rad)
            max_rate = np.where(active, np.maximum(max_rate, np.abs(new_ref - ref) / dt_dec),
                                max_rate)
            ref = np.where(active, new_ref, ref)
            max_ref = np.where(active, np.maximum(max_ref, np.abs(ref)), max_ref)
            # F_z: oscillation from the angle on a press-then-pull trend
            a01 = np.clip(np.abs(theta) / np.maximum(np.abs(goal), 1e-9), 0.0, 1.0)
            osc = np.where(lingual, np.interp(a01, GRID, L.fz), np.interp(a01, GRID, B.fz))
            loose = slope_l < 0.5 * slope_l0
            ramp = np.minimum(n_prim / 4.0, 1.0)
            trend = np.where(loose, cfg.fz_pull_max_N, cfg.fz_trend_min_N * ramp)
            fz_cmd = np.clip(trend + cfg.fz_oscillation_N * (2.0 * osc - 1.0),
                             -cfg.max_fz_N, cfg.max_fz_N)
            max_fz = np.where(active, np.maximum(max_fz, np.abs(fz_cmd)), max_fz)
            # goal reached and held, or the detector fires
            reached = (np.abs(theta - goal) < cfg.goal_tolerance_rad) & (t_prim >= dur)
            dwell = np.where(reached, dwell + dt_dec, dwell)
            done = dwell >= cfg.dwell_s
            if det is not None:
                # only lingual pushes are scored
                cand = lingual & (theta > 0) & active & ~done
                if filled >= w and cand.any():
                    idx = np.flatnonzero(cand)
                    th, tq = buf_th[:, idx].T, buf_tq[:, idx].T
                    last = (filled - 1) % w
                    dth = (th[:, last:last + 1] - th) / det.angle_scale
                    dtq = (tq - tq[:, last:last + 1]) / det.torque_scale
                    if scorer is not None:
                        score = scorer(dth, dtq)
                    else:
                        F = np.stack([dth, dtq], axis=-1).reshape(-1, 2)
                        score = det.gmm.log_pdf(F).reshape(len(idx), w).mean(axis=1)
                    fire = np.zeros(len(ids), dtype=bool)
                    fire[idx] = score > det.threshold
                    fired += fire
                    first_fire = np.where(fire & np.isnan(first_fire), k * dt, first_fire)
                    done = done | fire
            static = np.where(done & active, np.abs(goal - theta), static)
            over = np.where(active, np.maximum(over, side * (theta - goal)
                                               / np.maximum(np.abs(goal - start), 1e-9)), over)
            # switch primitives (the previous goal becomes the new start)
            sw = done & active
            to_lingual = sw & (side < 0)
            # switching rules of the tooth at the start of a lingual primitive
            decay = to_lingual & plastic_entry
            slope_l = np.where(decay, slope_l * L.slope_decay, slope_l)
            slope_b = np.where(decay, slope_b * B.slope_decay, slope_b)
            tmax_l = np.where(decay, _trend_torque(L.trend_a, L.trend_b, slope_l), tmax_l)
            tmax_b = np.where(decay, _trend_torque(B.trend_a, B.trend_b, slope_b), tmax_b)
            removed = active & (slope_l < L.removal_slope)
            # phases of the lingual goal
            if plastic:
                phase = np.where(to_lingual & (n_lingual >= cfg.plastic_half_goal_primitives),
                                 np.maximum(phase, 2), phase)
                phase = np.where(to_lingual & loose, 3, phase)
                lingual_goal = np.where(phase >= 2, cfg.plastic_lingual_goal_rad,
                                        cfg.plastic_lingual_goal_rad / 2)
                buccal_goal = np.where(phase >= 2, cfg.plastic_buccal_goal_rad,
                                       cfg.plastic_buccal_goal_rad / 2)
            else:
                phase = np.where(to_lingual & (phase == 1) & plastic_entry, 2, phase)
                phase = np.where(to_lingual & (phase == 2) & (slope_l < 0.9 * slope_l0), 3,
                                 phase)
                grow = to_lingual & (phase != 2)
                lingual_goal = np.where(grow, np.minimum(
                    np.where(side < 0, start, goal) + cfg.pig_lingual_goal_growth_rad,
                    cfg.max_angle_rad), np.where(side < 0, start, goal))
                buccal_goal = np.full(len(ids), cfg.pig_buccal_goal_rad)
            new_goal = np.where(side > 0, buccal_goal, lingual_goal)
            # a detector stop ends the lingual movement where it is
            prev_goal = np.where(sw & (side > 0), np.minimum(goal, theta), goal)
            start = np.where(sw, prev_goal, start)
            goal = np.where(sw, new_goal, goal)
            n_lingual = n_lingual + to_lingual
            bone = bone & (n_lingual <= pushes)
            bone_any = bool(bone.any())
            plastic_entry = np.where(to_lingual, False, plastic_entry)
            side = np.where(sw, -side, side)
            k_start = np.where(sw, k, k_start)
            dwell = np.where(sw, 0.0, dwell)
            n_prim = n_prim + sw
            if sw.any():
                idx = np.flatnonzero(sw)
                slope_log.append((n_prim[idx].copy(), ids[idx], slope_l[idx].copy()))
            stop = np.where(removed, STOP_REMOVED, stop)
            stop_t = np.where(removed, k * dt, stop_t)
            # divergence (checked at the decision rate): NaN, |θ| or |ω| beyond bounds
            bad = active & ~removed & ~(np.isfinite(theta) & np.isfinite(omega)
                                        & (np.abs(theta) <= cfg.max_abs_theta_rad)
                                        & (np.abs(omega) <= cfg.max_abs_omega_rad_s))
            stop = np.where(bad, STOP_DIVERGED, stop)
            stop_t = np.where(bad, k * dt, stop_t)
            active = active & ~removed & ~bad
            omega = np.where(active, omega, 0.0)          # stopped trials stay where they are
            move = active.astype(np.float64) / cfg.mass
            sq = sq + np.where(active, (ref - theta) ** 2, 0.0)   # tracking error at 10 Hz
            cnt = cnt + active
            # the reaction of each side, rescaled to its current slope and maximum torque
            inv_range_l = slope_l / (L.initial_slope_01 * tmax_l)
            inv_range_b = slope_b / (B.initial_slope_01 * tmax_b)
            if keep:
                traces["t"].append(k * dt)
                traces["theta"].append(theta[:keep].copy())
                traces["ref"].append(ref[:keep].copy())
                traces["torque"].append(tau_env[:keep].copy())
                traces["fz"].append(fz_cmd[:keep].copy())
                traces["side"].append(side[:keep].copy())
                traces["fired"].append(fired[:keep].copy())
                traces["slope"].append(slope_l[:keep].copy())
            if not active.any():
                break
            idle = ~active & (ids >= keep)
            n_idle = int(idle.sum())
            if n_idle >= compact_min and 2 * n_idle >= len(ids):
                # compact: write the finished trials' outcomes back, drop their rows
                outs = (stop, stop_t, n_prim, fired, sq, cnt, static, over, max_ref, max_rate,
                        max_fz, slope_l, first_ult, first_fire)
                for name, v in zip(OUTPUTS, outs, strict=True):
                    full[name][ids[idle]] = v[idle]
                sel = ~idle
                state = (theta, omega, integ, ref, fz_cmd, side, start, goal, k_start, dwell,
                         phase, n_lingual, plastic_entry, bone, slope_b, slope_l0, tmax_l,
                         tmax_b, active, tau_env, move, inv_range_l, inv_range_b)
                (theta, omega, integ, ref, fz_cmd, side, start, goal, k_start, dwell, phase,
                 n_lingual, plastic_entry, bone, slope_b, slope_l0, tmax_l, tmax_b, active,
                 tau_env, move, inv_range_l, inv_range_b) = (v[sel] for v in state)
                (stop, stop_t, n_prim, fired, sq, cnt, static, over, max_ref, max_rate, max_fz,
                 slope_l, first_ult, first_fire) = (v[sel] for v in outs)
                ids = ids[sel]
                buf_th, buf_tq = buf_th[:, sel], buf_tq[:, sel]
                bone_any = bool(bone.any())
        # ---------------- controller level (Eq (7-1), (7-2))
        e = ref - theta
        integ = integ + e * dt
        tau_robot = kp * (ref + k_ph * e - k_vh * omega + k_i * integ - theta) - kv * omega
        # ---------------- environment level (Fig 7-4)
        on_lingual = theta >= 0.0
        x_raw = theta * np.where(on_lingual, inv_range_l, inv_range_b)
        shape = np.interp(x_raw, SIGNED_GRID, reaction)     # held at the ends of the grid
        out = np.abs(x_raw) >= 1.0
        if out.any():
            if falls:
                fall = beyond_range(x_raw, np.where(on_lingual, L.reaction[-1], B.reaction[-1]),
                                    np.where(on_lingual, L.drop_slope_01, B.drop_slope_01),
                                    np.where(on_lingual, L.floor_01, B.floor_01))
                shape = np.where(out, np.sign(x_raw) * fall, shape)
            # the model's ultimate strength: the end of the demonstrated lingual range
            crossed = out & on_lingual & ~bone & active & np.isnan(first_ult)
            first_ult = np.where(crossed, k * dt, first_ult)
        tau_env = shape * np.where(on_lingual, tmax_l, tmax_b)
        if bone_any:
            against_bone = bone & on_lingual
            tau_env = np.where(against_bone, kb * slope_l * theta, tau_env)
            plastic_entry |= (x_raw > cfg.plastic_onset) & ~against_bone
        else:
            plastic_entry |= x_raw > cfg.plastic_onset
        # ---------------- dynamics (Eq (7-3)–(7-5)), symplectic Euler
        omega = omega + (tau_robot - tau_env) * move * dt
        theta = theta + omega * dt
    stop = np.where(active, STOP_TIME, stop)
    outs = (stop, stop_t, n_prim, fired, sq, cnt, static, over, max_ref, max_rate, max_fz,
            slope_l, first_ult, first_fire)
    for name, v in zip(OUTPUTS, outs, strict=True):
        full[name][ids] = v
    (stop, stop_t, n_prim, fired, sq, cnt, static, over, max_ref, max_rate, max_fz, slope_l,
     first_ult, first_fire) = (full[name] for name in OUTPUTS)
    # lingual slope at the start of every primitive, (n, max primitives), NaN after the end
    slopes = np.full((n, int(n_prim.max()) + 1), np.nan)
    slopes[:, 1] = full_slope_l0
    for prim, idx, value in slope_log:
        slopes[idx, prim] = value
    return Result(stop, stop_t, n_prim, fired, sq, cnt, static, over, max_ref, max_rate,
                  max_fz, slope_l, {k: np.asarray(v) for k, v in traces.items()},
                  slopes[:, 1:], first_ult, first_fire)
