"""The human demonstrator: a dentist who rocks the tooth on the rig and feels it.

Closed loop on :class:`~toothpbd.world.rig.Tooth`, like a person who feels the
reaction through the forceps (``docs/rig.md``, "Demonstrator"):

- approach to the tooth and retreat after it is out (what Sec 4-1-5 trims);
- alternating lingual/buccal primitives: on pig jaws exploratory lingual goals
  that grow from one primitive to the next and near-fixed buccal goals; on
  plastic jaws fixed goals of ≈ 0.9 / −0.7 rad (Sec 6-1-1);
- slowing down when the felt torque plateaus (the change points of Fig 4-6),
  stopping when it gives way (the ultimate strength) or becomes uncomfortable,
  dwelling at each goal;
- a vertical force in one of the styles of Fig 6-5 (periodic peaks, or a
  sinusoid) on a press-then-pull trend (Sec 6-1-1), pulling when the tooth
  feels loose;
- sideways pressing that leaks part of the downward press into F_y (Fig 3-4),
  in the demonstrations where ``leak`` is on.

The output is the internal trajectory at ``internal_dt_s``; the recorder
(:mod:`toothpbd.world.recorder`) turns it into sensor streams.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from toothpbd.world.params import DemonstratorConfig
from toothpbd.world.rig import Tooth

APPROACH, ROCK, RETREAT = 0, 1, 2
HUMAN_LAG_S = 0.12
SLOPE_PROBE_RAD = 0.02


@dataclass
class Trajectory:
    """Internal trajectory of one demonstration, sampled every ``dt`` seconds.

    Attributes (arrays of shape (n,))
    ----------
    t : s from the start of the recording
    theta : tooth angle, rad (+ lingual)
    torque : torque the forceps apply about the rotation centre, Nm
    fy, fz : forces on the tooth at the rotation centre, tooth frame, N
    phase : APPROACH, ROCK or RETREAT
    blend : 0 → 1 over the approach, 1 while rocking, 1 → 0 over the retreat
    lift : upward movement of the tooth once it is out, m
    shift_x : shift of the rotation centre along the tooth row (Fig 3-3), m
    """

    t: np.ndarray
    theta: np.ndarray
    torque: np.ndarray
    fy: np.ndarray
    fz: np.ndarray
    phase: np.ndarray
    blend: np.ndarray
    lift: np.ndarray
    shift_x: np.ndarray
    truth: dict = field(default_factory=dict)


@dataclass
class TrajectoryBuffer:
    t: list = field(default_factory=list)
    theta: list = field(default_factory=list)
    torque: list = field(default_factory=list)
    fy: list = field(default_factory=list)
    fz: list = field(default_factory=list)
    phase: list = field(default_factory=list)
    blend: list = field(default_factory=list)
    lift: list = field(default_factory=list)
    shift_x: list = field(default_factory=list)

    def add(self, t, theta, torque, fy, fz, phase, blend, lift, shift_x):
        self.t.append(t)
        self.theta.append(theta)
        self.torque.append(torque)
        self.fy.append(fy)
        self.fz.append(fz)
        self.phase.append(phase)
        self.blend.append(blend)
        self.lift.append(lift)
        self.shift_x.append(shift_x)


def _smoothstep(u: float) -> float:
    u = min(1.0, max(0.0, u))
    return u * u * (3.0 - 2.0 * u)


def min_jerk(u: float) -> float:
    u = min(1.0, max(0.0, u))
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


def demonstrate(tooth: Tooth, cfg: DemonstratorConfig, rng: np.random.Generator,
                leak: bool) -> Trajectory:
    """Extract ``tooth`` like a dentist; return the trajectory and the truth of what happened.

    Parameters
    ----------
    tooth : Tooth
        A freshly sampled tooth on the rig; it is stepped in place.
    cfg : DemonstratorConfig
    rng : numpy.random.Generator
    leak : bool
        Whether this demonstrator presses sideways while pressing down (Fig 3-4).
    """
    dt = cfg.internal_dt_s
    jaw = tooth.params.jaw
    speed = cfg.peak_speed_rad_per_s * math.exp(rng.normal(0.0, cfg.speed_variation))
    accel = cfg.acceleration_rad_per_s2
    style = str(cfg.fz_styles[int(rng.integers(len(cfg.fz_styles)))])
    osc = float(rng.uniform(cfg.fz_oscillation_N_min, cfg.fz_oscillation_N_max))
    press = float(rng.uniform(cfg.fz_press_N_min, cfg.fz_press_N_max))
    pull = float(rng.uniform(cfg.fz_pull_N_min, cfg.fz_pull_N_max))
    leak_gain = float(rng.uniform(cfg.sideways_leak_min, cfg.sideways_leak_max)) if leak else 0.0
    osc_lag = float(rng.uniform(0.3, 0.7)) * math.pi
    buf = TrajectoryBuffer()
    t = 0.0

    # Approach: the forceps move in to the tooth; nothing touches yet.
    n_app = max(1, round(cfg.approach_s / dt))
    for i in range(n_app):
        buf.add(t, 0.0, 0.0, 0.0, 0.0, APPROACH, min_jerk(i / n_app), 0.0, 0.0)
        t += dt

    primitives: list[dict] = []
    theta, omega = 0.0, 0.0
    fz_noise, fy_noise = 0.0, 0.0
    shift = 0.0
    last_lingual: float | None = None
    slope_first = {"lingual": 0.0, "buccal": 0.0}
    seen = {"lingual": 0, "buccal": 0}
    felt_ratio = 1.0
    t_rock0 = t
    index = 0
    while not tooth.extracted and not tooth.root_fractured and t < cfg.max_duration_s:
        side = "lingual" if index % 2 == 0 else "buccal"
        direction = 1.0 if side == "lingual" else -1.0
        noise = float(rng.normal(0.0, cfg.goal_noise_rad))
        if jaw == "plastic":
            goal = (cfg.plastic_lingual_goal_rad if side == "lingual"
                    else cfg.plastic_buccal_goal_rad) + noise
        elif side == "lingual":
            # exploratory: a little further than last time; the hand stops earlier
            # where the tooth gives way (the ultimate strength) or the bone blocks it
            goal = (cfg.lingual_goal_start_rad if last_lingual is None
                    else last_lingual + cfg.lingual_goal_growth_rad) + noise
        else:
            goal = cfg.buccal_goal_rad + noise
        shift += float(rng.normal(0.0, cfg.primitive_shift_m))
        start = theta
        t_start = t
        expected = abs(goal - start) / (0.6 * speed) + cfg.dwell_s
        slowed, t_slow = False, None
        peak, k_ref = 0.0, 0.0
        probe_theta, probe_torque = abs(theta), 0.0
        stop_reason = "goal"
        slope_at_start = tooth.slope("lingual")
        damage_at_start = tooth.damage
        moving = True
        dwell = cfg.dwell_s * math.exp(rng.normal(0.0, cfg.dwell_variation * 0.5))
        t_goal = None
        while True:
            # Decision: how fast to move now (or hold at the goal).
            if moving:
                remaining = direction * (goal - theta)
                cap = speed * (cfg.slow_factor if slowed else 1.0)
                v_des = direction * min(cap, math.sqrt(2.0 * accel * max(remaining, 0.0)))
                omega += (v_des - omega) * dt / HUMAN_LAG_S
                theta += omega * dt
            # Vertical force and sideways leak of the hand.
            progress = _smoothstep((1.0 - felt_ratio) / (1.0 - cfg.loose_feel_fraction))
            ramp = min(1.0, (t - t_rock0) / cfg.fz_press_ramp_s)
            trend = press * ramp * (1.0 - progress) + pull * progress
            u = (t - t_start) / max(expected, 1e-6)
            # Periodic presses (zero mean, so the trend is the press/pull level) or
            # a sinusoid; both fade while pulling, when the shape becomes irregular.
            if style == "peaks":
                wave = -osc * (abs(math.sin(math.pi * u)) - 2.0 / math.pi)
            else:
                wave = osc * math.sin(math.pi * (index + u) + osc_lag)
            wave *= 1.0 - 0.7 * progress
            fz_noise += (-fz_noise * dt / 0.5) + 1.5 * math.sqrt(dt) * float(rng.normal())
            fy_noise += (-fy_noise * dt / 0.5) + 0.8 * math.sqrt(dt) * float(rng.normal())
            fz_hand = trend + wave + fz_noise
            fy_hand = leak_gain * max(0.0, -trend) + fy_noise
            torque = tooth.step(t, theta, fz_hand, dt, rng)
            fy, fz = tooth.contact_wrench(torque, fz_hand, fy_hand)
            buf.add(t, theta, torque, fy, fz, ROCK, 1.0, 0.0, shift)
            t += dt

            if moving and direction * theta > 0.0:
                # What the hand feels on the way out: slope, plateau, give, comfort.
                a = abs(theta)
                T = abs(torque)
                peak = max(peak, T)
                if a - probe_theta >= SLOPE_PROBE_RAD:
                    local = (T - probe_torque) / (a - probe_theta)
                    k_ref = max(k_ref, local)
                    if (not slowed and k_ref > 0 and local < cfg.plateau_fraction * k_ref
                            and T > 0.25 * peak):
                        slowed, t_slow = True, t
                    probe_theta, probe_torque = a, T
                if T > cfg.comfort_torque_Nm:
                    stop_reason = "comfort"
                elif slowed and T < (1.0 - cfg.drop_fraction) * peak:
                    stop_reason = "give"
                elif direction * (goal - theta) <= 1e-3:
                    stop_reason = "goal"
                else:
                    stop_reason = None
                if stop_reason is not None:
                    moving, omega, t_goal = False, 0.0, t
                    goal_reached = theta
            if tooth.extracted or tooth.root_fractured or t >= cfg.max_duration_s:
                if t_goal is None:
                    t_goal, goal_reached = t, theta
                    stop_reason = "ended"
                break
            if not moving and t - t_goal >= dwell:
                break
        # How loose the tooth feels: this primitive's slope against the first ones.
        if k_ref > 0.0:
            if seen[side] < 2:
                slope_first[side] = max(slope_first[side], k_ref)
            seen[side] += 1
            felt_ratio = min(felt_ratio, k_ref / slope_first[side])
        if side == "lingual" and jaw == "pig":
            last_lingual = abs(goal_reached)
        primitives.append({
            "index": index, "side": side, "t_start_s": t_start, "t_goal_s": t_goal,
            "t_end_s": t, "start_rad": start, "planned_goal_rad": goal,
            "goal_rad": goal_reached, "stop": stop_reason, "change_point_s": t_slow,
            "peak_torque_Nm": peak, "lingual_slope_Nm_per_rad": slope_at_start,
            "damage": damage_at_start,
        })
        index += 1

    # Retreat: lift the tooth (if out) and move the forceps away without rocking.
    n_ret = max(1, round(cfg.retreat_s / dt))
    lift = cfg.lift_m if tooth.extracted else 0.0
    for i in range(n_ret):
        s = min_jerk((i + 1) / n_ret)
        buf.add(t, theta, 0.0, 0.0, 0.0, RETREAT, 1.0 - s, lift * s, shift)
        t += dt

    truth = {
        "fz_style": style,
        "fz_oscillation_N": osc,
        "fz_press_N": press,
        "fz_pull_N": pull,
        "sideways_leak": leak,
        "sideways_leak_gain": leak_gain,
        "peak_speed_rad_per_s": speed,
        "primitives": primitives,
        "rock_start_s": t_rock0,
        "rock_end_s": primitives[-1]["t_end_s"] if primitives else t_rock0,
    }
    arrays = {k: np.asarray(v, dtype=np.float64) for k, v in buf.__dict__.items()}
    arrays["phase"] = arrays["phase"].astype(np.int8)
    return Trajectory(**arrays, truth=truth)
