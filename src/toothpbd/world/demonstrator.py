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

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from toothpbd.world.params import DemonstratorConfig
from toothpbd.world.rig import Tooth

APPROACH, ROCK, RETREAT = 0, 1, 2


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
    """A :class:`Trajectory` under construction, one sample at a time."""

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

    def extend(self, n: int, **values) -> None:
        """Append ``n`` samples to every column but ``t``: a value repeated, or a list of
        ``n``."""
        for name, v in values.items():
            getattr(self, name).extend(v if isinstance(v, list) else [v] * n)

    def trajectory(self, truth: dict) -> Trajectory:
        """The samples so far as a :class:`Trajectory` (float64 arrays, ``phase`` int8)."""
        arrays = {k: np.asarray(v, dtype=np.float64) for k, v in self.__dict__.items()}
        arrays["phase"] = arrays["phase"].astype(np.int8)
        return Trajectory(**arrays, truth=truth)


def _smoothstep(u: float) -> float:
    u = min(1.0, max(0.0, u))
    return u * u * (3.0 - 2.0 * u)


def min_jerk(u: float) -> float:
    """Minimum-jerk blend 10 u³ − 15 u⁴ + 6 u⁵ on u ∈ [0, 1] (clipped outside)."""
    u = min(1.0, max(0.0, u))
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


def approach(buf: TrajectoryBuffer, t: float, duration_s: float, dt: float) -> float:
    """The forceps move in to the tooth over ``duration_s``; nothing touches yet.

    Adds ``max(1, round(duration_s / dt))`` samples of phase ``APPROACH`` at the
    rest angle, the blend rising along a minimum-jerk profile from 0 (the
    approach path of the recorder, Fig 4-3) towards 1 (at the tooth). Used by
    the demonstrator and by the simulated robot.

    Returns
    -------
    float
        The clock after the approach, s.
    """
    n = max(1, round(duration_s / dt))
    t = _clock(buf, t, dt, n)
    buf.extend(n, theta=0.0, torque=0.0, fy=0.0, fz=0.0, phase=APPROACH, lift=0.0, shift_x=0.0,
               blend=list(_blend(n, 0)))
    return t


def retreat(buf: TrajectoryBuffer, t: float, theta: float, lift_m: float, shift_m: float,
            duration_s: float, dt: float) -> float:
    """The forceps move away without rocking over ``duration_s``, lifting the tooth by ``lift_m``.

    Adds ``max(1, round(duration_s / dt))`` samples of phase ``RETREAT`` at the
    last angle ``theta`` and rotation-centre shift ``shift_m``, unloaded; the
    blend falls and the lift rises along a minimum-jerk profile (Fig 4-3). Used
    by the demonstrator and by the simulated robot.

    Returns
    -------
    float
        The clock after the retreat, s.
    """
    n = max(1, round(duration_s / dt))
    t = _clock(buf, t, dt, n)
    rise = _blend(n, 1)
    buf.extend(n, theta=theta, torque=0.0, fy=0.0, fz=0.0, phase=RETREAT, shift_x=shift_m,
               blend=[1.0 - s for s in rise], lift=[lift_m * s for s in rise])
    return t


def _clock(buf: TrajectoryBuffer, t: float, dt: float, n: int) -> float:
    """Append the clock of ``n`` samples from ``t`` on, ``dt`` apart (summed one step at a
    time, as a sample-by-sample loop does); the clock after them."""
    for _ in range(n):
        buf.t.append(t)
        t += dt
    return t


@functools.lru_cache(maxsize=16)
def _blend(n: int, first: int) -> tuple[float, ...]:
    """``min_jerk(i / n)`` for ``i = first … first + n − 1`` (the same for every robot)."""
    return tuple(min_jerk((i + first) / n) for i in range(n))


@dataclass(frozen=True)
class Traits:
    """What one demonstrator does throughout a demonstration (drawn once).

    Attributes
    ----------
    speed_rad_per_s : peak angular speed of the hand
    fz_style : ``peaks`` or ``sinusoid`` (Fig 6-5)
    fz_oscillation_N : amplitude of the F_z oscillation
    fz_press_N : press level of the F_z trend (< 0)
    fz_pull_N : pull level of the F_z trend once the tooth feels loose (> 0)
    leak_gain : N of sideways F_y per N of press (0: no leak, Fig 3-4)
    fz_phase_rad : phase lag of the F_z sinusoid
    """

    speed_rad_per_s: float
    fz_style: str
    fz_oscillation_N: float
    fz_press_N: float
    fz_pull_N: float
    leak_gain: float
    fz_phase_rad: float


def draw_traits(cfg: DemonstratorConfig, rng: np.random.Generator, leak: bool) -> Traits:
    """Draw the demonstrator's speed and F_z style and magnitudes (Sec 6-1-1, Fig 6-5)."""
    speed = cfg.peak_speed_rad_per_s * math.exp(rng.normal(0.0, cfg.speed_variation))
    style = str(cfg.fz_styles[int(rng.integers(len(cfg.fz_styles)))])
    osc = float(rng.uniform(cfg.fz_oscillation_N_min, cfg.fz_oscillation_N_max))
    press = float(rng.uniform(cfg.fz_press_N_min, cfg.fz_press_N_max))
    pull = float(rng.uniform(cfg.fz_pull_N_min, cfg.fz_pull_N_max))
    leak_gain = float(rng.uniform(cfg.sideways_leak_min, cfg.sideways_leak_max)) if leak else 0.0
    phase = float(rng.uniform(cfg.fz_phase_min_pi, cfg.fz_phase_max_pi)) * math.pi
    return Traits(speed, style, osc, press, pull, leak_gain, phase)


@dataclass
class Hand:
    """The hand on the forceps: clock (s), angle (rad), angular velocity (rad/s), the
    correlated noise of its forces (N) and the shift of the rotation centre (m)."""

    t: float
    theta: float = 0.0
    omega: float = 0.0
    fz_noise: float = 0.0
    fy_noise: float = 0.0
    shift: float = 0.0


@dataclass
class LooseFeel:
    """How loose the tooth feels: each primitive's felt slope against the first ones.

    Per side, the lowest ratio of a primitive's felt slope to the largest of the
    first ``loose_feel_primitives`` of that side; ``ratio``, the tooth's, is the
    larger of the two sides' (it feels loose once it gives on both): a stiffness
    that only one side loses, the glue bond breaking or the lingual bone
    receding, is not the fibres giving way. 1 for an intact tooth.
    """

    first_slope: dict = field(default_factory=lambda: {"lingual": 0.0, "buccal": 0.0})
    seen: dict = field(default_factory=lambda: {"lingual": 0, "buccal": 0})
    side_ratio: dict = field(default_factory=lambda: {"lingual": 1.0, "buccal": 1.0})

    @property
    def ratio(self) -> float:
        return max(self.side_ratio.values())

    def update(self, side: str, slope: float, cfg: DemonstratorConfig) -> None:
        """Take in the felt slope (Nm/rad) of a finished primitive on ``side``."""
        if slope > 0.0:
            if self.seen[side] < cfg.loose_feel_primitives:
                self.first_slope[side] = max(self.first_slope[side], slope)
            self.seen[side] += 1
            self.side_ratio[side] = min(self.side_ratio[side], slope / self.first_slope[side])

    def progress(self, cfg: DemonstratorConfig) -> float:
        """0 for an intact tooth → 1 once its slope feels ``loose_feel_fraction`` of the first."""
        return _smoothstep((1.0 - self.ratio) / (1.0 - cfg.loose_feel_fraction))


@dataclass
class OutwardFeel:
    """What the hand feels on a primitive's way out: peak torque, slope, plateau.

    The slope is probed over steps of ``slope_probe_rad`` of the excursion from
    the rest position (excursion 0, torque 0: a primitive starts on the other
    side, and the hand feels only once it has crossed the rest position);
    ``k_ref`` is the largest probed slope. The hand slows down (``t_slow``, the change point of
    Fig 4-6) once a probed slope is below ``plateau_fraction`` of ``k_ref``
    with the torque above ``plateau_min_torque_fraction`` of the peak.
    """

    probe_theta: float
    probe_torque: float = 0.0
    peak: float = 0.0
    k_ref: float = 0.0
    slowed: bool = False
    t_slow: float | None = None

    def feel(self, a: float, torque: float, t: float, cfg: DemonstratorConfig) -> None:
        """Take in the excursion ``a`` (rad) and torque (Nm, ≥ 0) felt at time ``t``."""
        self.peak = max(self.peak, torque)
        if a - self.probe_theta >= cfg.slope_probe_rad:
            local = (torque - self.probe_torque) / (a - self.probe_theta)
            self.k_ref = max(self.k_ref, local)
            if (not self.slowed and self.k_ref > 0 and local < cfg.plateau_fraction * self.k_ref
                    and torque > cfg.plateau_min_torque_fraction * self.peak):
                self.slowed, self.t_slow = True, t
            self.probe_theta, self.probe_torque = a, torque

    def stop(self, torque: float, remaining: float, exploring: bool, cfg: DemonstratorConfig
             ) -> str | None:
        """Why the hand stops now, or ``None``: the torque is uncomfortable (``comfort``), it
        gives way after the plateau (``give``, the ultimate strength; only on the way to an
        ``exploring`` goal, Sec 6-1-2: towards a fixed goal the hand goes on to it), or the
        goal is ``remaining`` ≤ ``goal_tolerance_rad`` away (``goal``)."""
        if torque > cfg.comfort_torque_Nm:
            return "comfort"
        if exploring and self.slowed and torque < (1.0 - cfg.drop_fraction) * self.peak:
            return "give"
        if remaining <= cfg.goal_tolerance_rad:
            return "goal"
        return None


def choose_goal(side: str, jaw: str, last_lingual: float | None, cfg: DemonstratorConfig,
                rng: np.random.Generator) -> float:
    """The goal angle (rad) a primitive on ``side`` aims for (Fig 6-2, Sec 6-1-1).

    Plastic jaws: fixed goals. Pig jaws: exploratory lingual goals, a little
    further than the last reached lingual angle ``last_lingual`` (the hand
    stops earlier where the tooth gives way or the bone blocks it), and
    near-fixed buccal goals. Each with ``goal_noise_rad`` of noise.
    """
    noise = float(rng.normal(0.0, cfg.goal_noise_rad))
    if jaw == "plastic":
        return (cfg.plastic_lingual_goal_rad if side == "lingual"
                else cfg.plastic_buccal_goal_rad) + noise
    if side == "lingual":
        return (cfg.lingual_goal_start_rad if last_lingual is None
                else last_lingual + cfg.lingual_goal_growth_rad) + noise
    return cfg.buccal_goal_rad + noise


def move_hand(hand: Hand, direction: float, goal: float, cap: float,
              cfg: DemonstratorConfig) -> None:
    """One step of the hand towards ``goal``: as fast as ``cap`` (rad/s) and the
    deceleration to stop there allow, through the hand's lag ``hand_lag_s``."""
    dt = cfg.internal_dt_s
    remaining = direction * (goal - hand.theta)
    v_des = direction * min(cap, math.sqrt(2.0 * cfg.acceleration_rad_per_s2
                                           * max(remaining, 0.0)))
    hand.omega += (v_des - hand.omega) * dt / cfg.hand_lag_s
    hand.theta += hand.omega * dt


def fz_wave(traits: Traits, index: int, u: float) -> float:
    """The F_z oscillation (N) at progress ``u`` through primitive ``index`` (Fig 6-5).

    Periodic presses, one per primitive (zero mean, so the trend is the
    press/pull level), or a sinusoid of half a period per primitive.
    """
    if traits.fz_style == "peaks":
        return -traits.fz_oscillation_N * (abs(math.sin(math.pi * u)) - 2.0 / math.pi)
    return traits.fz_oscillation_N * math.sin(math.pi * (index + u) + traits.fz_phase_rad)


def hand_forces(hand: Hand, traits: Traits, progress: float, index: int, u: float,
                t_rock: float, cfg: DemonstratorConfig, rng: np.random.Generator
                ) -> tuple[float, float]:
    """The vertical force and the sideways leak of the hand (F_z, F_y), N.

    F_z: a press that ramps in over ``fz_press_ramp_s`` of rocking (``t_rock``)
    and turns into a pull as the tooth feels loose (``progress``, Sec 6-1-1),
    plus the oscillation of :func:`fz_wave` (fading by ``fz_wave_fade`` while
    pulling, when the shape becomes irregular) and correlated noise. F_y: the
    leak of the press (Fig 3-4) plus its own noise.
    """
    dt = cfg.internal_dt_s
    ramp = min(1.0, t_rock / cfg.fz_press_ramp_s)
    trend = traits.fz_press_N * ramp * (1.0 - progress) + traits.fz_pull_N * progress
    wave = fz_wave(traits, index, u)
    wave *= 1.0 - cfg.fz_wave_fade * progress
    tau = cfg.hand_noise_tau_s
    hand.fz_noise += ((-hand.fz_noise * dt / tau)
                      + cfg.fz_noise_N_per_sqrt_s * math.sqrt(dt) * float(rng.normal()))
    hand.fy_noise += ((-hand.fy_noise * dt / tau)
                      + cfg.fy_noise_N_per_sqrt_s * math.sqrt(dt) * float(rng.normal()))
    fz_hand = trend + wave + hand.fz_noise
    fy_hand = traits.leak_gain * max(0.0, -trend) + hand.fy_noise
    return fz_hand, fy_hand


def _ended(tooth: Tooth, hand: Hand, cfg: DemonstratorConfig) -> bool:
    return tooth.extracted or tooth.root_fractured or hand.t >= cfg.max_duration_s


def rock_primitive(tooth: Tooth, hand: Hand, traits: Traits, loose: LooseFeel, index: int,
                   goal: float, t_rock0: float, cfg: DemonstratorConfig,
                   rng: np.random.Generator, buf: TrajectoryBuffer) -> tuple[dict, float]:
    """One primitive towards ``goal``: move out, feel, stop, dwell (Fig 4-5, 4-6, 6-1).

    Returns
    -------
    record : dict
        The primitive's truth entry (times on the rig clock).
    slope : float
        The slope the hand felt on the way out, Nm/rad (0 if none).
    """
    dt = cfg.internal_dt_s
    side = "lingual" if index % 2 == 0 else "buccal"
    direction = 1.0 if side == "lingual" else -1.0
    hand.shift += float(rng.normal(0.0, cfg.primitive_shift_m))
    start, t_start = hand.theta, hand.t
    expected = abs(goal - start) / (cfg.expected_speed_fraction * traits.speed_rad_per_s) \
        + cfg.dwell_s
    out = OutwardFeel(0.0)
    exploring = tooth.params.jaw == "pig" and side == "lingual"   # choose_goal's growing goals
    stop_reason: str | None = "goal"
    slope_at_start = tooth.slope("lingual")
    damage_at_start = tooth.damage
    moving = True
    dwell = cfg.dwell_s * math.exp(rng.normal(0.0, cfg.dwell_variation
                                              * cfg.dwell_log_sd_fraction))
    progress = loose.progress(cfg)
    t_goal, goal_reached = None, hand.theta
    while True:
        if moving:
            cap = traits.speed_rad_per_s * (cfg.slow_factor if out.slowed else 1.0)
            move_hand(hand, direction, goal, cap, cfg)
        t = hand.t
        fz_hand, fy_hand = hand_forces(hand, traits, progress, index,
                                       (t - t_start) / max(expected, 1e-6), t - t_rock0, cfg,
                                       rng)
        torque = tooth.step(t, hand.theta, fz_hand, dt, rng)
        fy, fz = tooth.contact_wrench(torque, fz_hand, fy_hand)
        buf.add(t, hand.theta, torque, fy, fz, ROCK, 1.0, 0.0, hand.shift)
        hand.t = t + dt
        if moving and direction * hand.theta > 0.0:
            out.feel(abs(hand.theta), abs(torque), hand.t, cfg)
            stop_reason = out.stop(abs(torque), direction * (goal - hand.theta), exploring, cfg)
            if stop_reason is not None:
                moving, hand.omega, t_goal = False, 0.0, hand.t
                goal_reached = hand.theta
        if _ended(tooth, hand, cfg):
            if t_goal is None:
                t_goal, goal_reached = hand.t, hand.theta
                stop_reason = "ended"
            break
        if not moving and hand.t - t_goal >= dwell:
            break
    record = {
        "index": index, "side": side, "t_start_s": t_start, "t_goal_s": t_goal,
        "t_end_s": hand.t, "start_rad": start, "planned_goal_rad": goal,
        "goal_rad": goal_reached, "stop": stop_reason, "change_point_s": out.t_slow,
        "peak_torque_Nm": out.peak, "lingual_slope_Nm_per_rad": slope_at_start,
        "damage": damage_at_start,
    }
    return record, out.k_ref


def rock(tooth: Tooth, hand: Hand, traits: Traits, cfg: DemonstratorConfig,
         rng: np.random.Generator, buf: TrajectoryBuffer) -> list[dict]:
    """Alternate lingual and buccal primitives (lingual first) until the tooth is out, its
    root fractures or ``max_duration_s`` is reached; the primitives' truth entries."""
    jaw = tooth.params.jaw
    t_rock0 = hand.t
    loose = LooseFeel()
    last_lingual: float | None = None
    primitives: list[dict] = []
    index = 0
    while not _ended(tooth, hand, cfg):
        side = "lingual" if index % 2 == 0 else "buccal"
        goal = choose_goal(side, jaw, last_lingual, cfg, rng)
        record, slope = rock_primitive(tooth, hand, traits, loose, index, goal, t_rock0, cfg,
                                       rng, buf)
        loose.update(side, slope, cfg)
        if side == "lingual" and jaw == "pig":
            last_lingual = abs(record["goal_rad"])
        primitives.append(record)
        index += 1
    return primitives


def demonstrate(tooth: Tooth, cfg: DemonstratorConfig, rng: np.random.Generator,
                leak: bool) -> Trajectory:
    """Extract ``tooth`` like a dentist; return the trajectory and the truth of what happened.

    The steps: the demonstrator's traits (:func:`draw_traits`), the approach
    (:func:`approach`), the rocking primitives (:func:`rock`), the retreat
    lifting the tooth if it is out (:func:`retreat`).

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
    traits = draw_traits(cfg, rng, leak)
    buf = TrajectoryBuffer()
    hand = Hand(t=approach(buf, 0.0, cfg.approach_s, dt))
    t_rock0 = hand.t
    primitives = rock(tooth, hand, traits, cfg, rng, buf)
    lift = cfg.lift_m if tooth.extracted else 0.0
    retreat(buf, hand.t, hand.theta, lift, hand.shift, cfg.retreat_s, dt)
    truth = {
        "fz_style": traits.fz_style,
        "fz_oscillation_N": traits.fz_oscillation_N,
        "fz_press_N": traits.fz_press_N,
        "fz_pull_N": traits.fz_pull_N,
        "sideways_leak": leak,
        "sideways_leak_gain": traits.leak_gain,
        "peak_speed_rad_per_s": traits.speed_rad_per_s,
        "primitives": primitives,
        "rock_start_s": t_rock0,
        "rock_end_s": primitives[-1]["t_end_s"] if primitives else t_rock0,
    }
    return buf.trajectory(truth)
