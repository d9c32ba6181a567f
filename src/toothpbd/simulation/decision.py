"""Decision level (Sec 7-1-1, Fig 7-2): references, F_z, goals and primitive switches.

Two primitives, lingual and buccal (Sec 6-3). The reference of a primitive is
the policy's GMR angle shape scaled from its start (the previous goal) to its
goal, sent at ``decision_hz`` and held in between, rate-limited and clipped to
the safety limits. A primitive ends when its goal is reached and held for
``dwell_s``, or when the ultimate-strength detector has fired during a lingual
push after the pushes that meet the hard bone, which it watches at its own
rate (:func:`observe`).
Lingual goals follow the three phases of Sec 6-3-1, which differ between pig
and plastic jaws; F_z follows Sec 6-3-2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toothpbd.learning.detector import FallDetector
from toothpbd.learning.policy import fz_command
from toothpbd.simulation.detector import watch
from toothpbd.simulation.environment import Environment, apply_switching_rules, removed
from toothpbd.simulation.models import GRID, Models, SideTables, bone_pushes
from toothpbd.simulation.params import SimulateConfig
from toothpbd.simulation.state import Clock, Outcome, Plan, Trials


@dataclass(frozen=True)
class Decision:
    """The decision level of one jaw: the policy tables, the ultimate-strength detector
    (None: off), the lingual pushes that meet the bone (learned, :func:`bone_pushes`),
    the settings and the clock."""

    lingual: SideTables
    buccal: SideTables
    plastic: bool
    det: FallDetector | None
    bone_pushes: int
    cfg: SimulateConfig
    clock: Clock

    @classmethod
    def of(cls, models: Models, cfg: SimulateConfig) -> Decision:
        plastic = models.jaw == "plastic"
        det = models.detector if (cfg.use_detector and not plastic) else None
        return cls(models.lingual, models.buccal, plastic, det, bone_pushes(models, cfg), cfg,
                   Clock.of(cfg, det))


def first_primitives(d: Decision, n: int) -> Plan:
    """Every trial begins a lingual primitive from 0 rad: half goals on plastic jaws
    (phase 1), ``pig_lingual_goal_start_rad`` on pig jaws."""
    cfg = d.cfg
    goal = (cfg.plastic_phase1_goal_fraction * cfg.plastic_lingual_goal_rad if d.plastic
            else cfg.pig_lingual_goal_start_rad)
    return Plan(ref=np.zeros(n), fz=np.zeros(n), side=np.ones(n), start=np.zeros(n),
                goal=np.full(n, goal), k_start=np.zeros(n, dtype=np.int64), dwell=np.zeros(n),
                phase=np.ones(n), n_prim=np.ones(n, dtype=np.int64),
                n_lingual=np.ones(n, dtype=np.int64))


def command_reference(d: Decision, plan: Plan, out: Outcome, t_prim: np.ndarray) -> None:
    """The new reference r (rad) of the running trials, in ``plan.ref``.

    r follows start + (goal − start) × the side's GMR angle shape at
    ``t_prim / primitive_duration_s`` (held at 1 after), moves at most
    ``max_velocity_rad_s`` per decision period and stays within ±``max_angle_rad``.
    ``t_prim``: time since the primitive began, s, shape ``(n,)``.
    """
    cfg, dt_dec = d.cfg, d.clock.dt_dec
    u = np.minimum(t_prim / cfg.primitive_duration_s, 1.0)
    shape = np.where(plan.side > 0, np.interp(u, GRID, d.lingual.reference),
                     np.interp(u, GRID, d.buccal.reference))
    target = plan.start + (plan.goal - plan.start) * shape
    step_max = cfg.max_velocity_rad_s * dt_dec
    new_ref = np.clip(np.clip(target, plan.ref - step_max, plan.ref + step_max),
                      -cfg.max_angle_rad, cfg.max_angle_rad)
    out.max_rate = np.where(out.active, np.maximum(out.max_rate, np.abs(new_ref - plan.ref)
                                                   / dt_dec), out.max_rate)
    plan.ref = np.where(out.active, new_ref, plan.ref)
    out.max_ref = np.where(out.active, np.maximum(out.max_ref, np.abs(plan.ref)), out.max_ref)


def command_force(d: Decision, plan: Plan, out: Outcome, theta: np.ndarray,
                  loose: np.ndarray) -> None:
    """The F_z command (N), in ``plan.fz`` (Sec 6-3-2).

    The side's GMR F_z-of-angle shape at |θ| / |goal| becomes an oscillation of
    ±``fz_oscillation_N`` around a trend that presses to ``fz_trend_min_N`` over
    the first ``fz_press_ramp_primitives`` primitives and pulls with
    ``fz_pull_max_N`` once the tooth is ``loose`` (bool, shape ``(n,)``);
    clipped to ±``max_fz_N``.
    """
    cfg = d.cfg
    a01 = np.clip(np.abs(theta) / np.maximum(np.abs(plan.goal), cfg.goal_floor_rad), 0.0, 1.0)
    osc = np.where(plan.side > 0, np.interp(a01, GRID, d.lingual.fz),
                   np.interp(a01, GRID, d.buccal.fz))
    ramp = np.minimum(plan.n_prim / cfg.fz_press_ramp_primitives, 1.0)
    fz = fz_command(osc, loose, ramp, cfg.fz_trend_min_N, cfg.fz_pull_max_N,
                    cfg.fz_oscillation_N)
    plan.fz = np.clip(fz, -cfg.max_fz_N, cfg.max_fz_N)
    out.max_fz = np.where(out.active, np.maximum(out.max_fz, np.abs(plan.fz)), out.max_fz)


def watched(d: Decision, trials: Trials) -> np.ndarray:
    """Trials whose push the detector watches: running lingual pushes past the rest angle
    after the ``bone_pushes`` that meet the hard bone (whose torque gives way when the
    bone does, not the fibres), bool, shape ``(n,)``."""
    plan = trials.plan
    return ((plan.side > 0) & (trials.motion.theta > 0) & trials.out.active
            & (plan.n_lingual > d.bone_pushes))


def observe(d: Decision, trials: Trials) -> None:
    """The detector reads one sample of θ and τ_env of every trial (at its own rate); the
    watched pushes beyond the model's ultimate strength (θ past the end of the
    demonstrated lingual range), and those in which the tooth then gave way (τ_env
    ``drop_fraction`` of the detector below its largest value in the push), are
    marked, for the metrics."""
    if d.det is not None:
        w, theta, tau = trials.window, trials.motion.theta, trials.motion.tau_env
        on = watched(d, trials)
        watch(d.det, w, theta, tau, on)
        w.beyond = on & (w.beyond | (theta * trials.tooth.inv_range_l >= 1.0))
        w.top = np.where(on, np.maximum(w.top, tau), -np.inf)
        w.gave = on & (w.gave | (w.beyond & (tau < (1.0 - d.det.drop_fraction) * w.top)))


def primitive_ends(d: Decision, trials: Trials, t_prim: np.ndarray, t: float) -> np.ndarray:
    """Trials whose primitive ends now, bool, shape ``(n,)``.

    A primitive ends once θ has been within ``goal_tolerance_rad`` of the goal,
    after the primitive's duration, for ``dwell_s``; a watched lingual push also
    ends when the detector has fired since the last decision (counted in
    ``out.fired``; the first time ``t`` (s) in ``out.first_fire``).
    """
    plan, out, theta, cfg = trials.plan, trials.out, trials.motion.theta, d.cfg
    reached = (np.abs(theta - plan.goal) < cfg.goal_tolerance_rad) & (
        t_prim >= cfg.primitive_duration_s)
    plan.dwell = np.where(reached, plan.dwell + d.clock.dt_dec, plan.dwell)
    done = plan.dwell >= cfg.dwell_s
    if d.det is not None:
        w = trials.window
        fire = w.fired & watched(d, trials) & ~done
        w.fired = np.zeros_like(w.fired)
        out.fired += fire
        out.first_fire = np.where(fire & np.isnan(out.first_fire), t, out.first_fire)
        done = done | fire
        ends = done & out.active & (plan.side > 0) & w.beyond
        out.beyond += ends
        out.beyond_stopped += ends & fire
        gave = ends & w.gave
        out.gave_way += gave
        out.gave_way_stopped += gave & fire
    return done


def score_primitive(d: Decision, plan: Plan, out: Outcome, theta: np.ndarray,
                    done: np.ndarray) -> None:
    """Static error |goal − θ| (rad) of the primitives that end (``done``), and the
    overshoot beyond the goal as a fraction of the movement |goal − start|."""
    out.static = np.where(done & out.active, np.abs(plan.goal - theta), out.static)
    movement = np.maximum(np.abs(plan.goal - plan.start), d.cfg.goal_floor_rad)
    out.over = np.where(out.active, np.maximum(out.over, plan.side * (theta - plan.goal)
                                               / movement), out.over)


def _plastic_goals(d: Decision, plan: Plan, to_lingual: np.ndarray, loose: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Plastic jaw: phase 1 ``plastic_phase1_goal_fraction`` of the goals for the first
    ``plastic_half_goal_primitives`` lingual primitives, phase 2 the full goals,
    phase 3 (``loose``) the same while F_z pulls. Returns (lingual, buccal) goals, rad."""
    cfg = d.cfg
    phase = np.where(to_lingual & (plan.n_lingual >= cfg.plastic_half_goal_primitives),
                     np.maximum(plan.phase, 2), plan.phase)
    plan.phase = np.where(to_lingual & loose, 3, phase)
    full = plan.phase >= 2
    part = cfg.plastic_phase1_goal_fraction
    return (np.where(full, cfg.plastic_lingual_goal_rad, part * cfg.plastic_lingual_goal_rad),
            np.where(full, cfg.plastic_buccal_goal_rad, part * cfg.plastic_buccal_goal_rad))


def _pig_goals(d: Decision, plan: Plan, to_lingual: np.ndarray, decayed: np.ndarray,
               slope_l: np.ndarray, slope_l0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pig jaw (Sec 6-3-1): phase 1 grows the lingual goal by
    ``pig_lingual_goal_growth_rad`` until a lingual movement has entered the plastic
    region (``decayed``), phase 2 repeats it until the lingual slope is below
    ``pig_phase3_slope_ratio`` of its initial value, phase 3 grows it again (up to
    ``max_angle_rad``); the buccal goal is fixed. Returns (lingual, buccal) goals, rad."""
    cfg = d.cfg
    phase = np.where(decayed & (plan.phase == 1), 2, plan.phase)
    plan.phase = np.where(to_lingual & (phase == 2)
                          & (slope_l < cfg.pig_phase3_slope_ratio * slope_l0), 3, phase)
    grow = to_lingual & (plan.phase != 2)
    last = np.where(plan.side < 0, plan.start, plan.goal)     # the last lingual goal
    lingual = np.where(grow, np.minimum(last + cfg.pig_lingual_goal_growth_rad,
                                        cfg.max_angle_rad), last)
    return lingual, np.full(len(plan.side), cfg.pig_buccal_goal_rad)


def begin_primitives(plan: Plan, sw: np.ndarray, new_goal: np.ndarray, theta: np.ndarray,
                     k: int) -> None:
    """Switch the trials of ``sw`` to the other side at step ``k``: the previous goal
    becomes the start (a lingual push stopped short of its goal, by the detector,
    starts the buccal one where it is), ``new_goal`` the goal."""
    to_lingual = sw & (plan.side < 0)
    prev_goal = np.where(sw & (plan.side > 0), np.minimum(plan.goal, theta), plan.goal)
    plan.start = np.where(sw, prev_goal, plan.start)
    plan.goal = np.where(sw, new_goal, plan.goal)
    plan.n_lingual = plan.n_lingual + to_lingual
    plan.side = np.where(sw, -plan.side, plan.side)
    plan.k_start = np.where(sw, k, plan.k_start)
    plan.dwell = np.where(sw, 0.0, plan.dwell)
    plan.n_prim = plan.n_prim + sw


def decide(d: Decision, env: Environment, trials: Trials, k: int
           ) -> tuple[np.ndarray, np.ndarray]:
    """One decision at step ``k`` (Fig 7-2), in place.

    New reference and F_z; the primitives that end switch sides, the tooth's
    model changes by the switching rules of Sec 5-2-2 at the start of a lingual
    primitive, and the next goals follow the phases.

    Returns
    -------
    sw, gone : numpy.ndarray
        Trials that begin a new primitive, and running trials whose tooth is
        removed (lingual slope below the removal slope), bool, shape ``(n,)``.
    """
    plan, out, tooth, theta = trials.plan, trials.out, trials.tooth, trials.motion.theta
    dt, cfg = d.clock.dt, d.cfg
    t_prim = (k - plan.k_start) * dt
    loose = tooth.slope_l < cfg.loose_slope_ratio * tooth.slope_l0
    command_reference(d, plan, out, t_prim)
    command_force(d, plan, out, theta, loose)
    done = primitive_ends(d, trials, t_prim, k * dt)
    score_primitive(d, plan, out, theta, done)
    sw = done & out.active
    to_lingual = sw & (plan.side < 0)
    decayed = apply_switching_rules(env, tooth, to_lingual, plan.n_lingual + to_lingual)
    gone = out.active & removed(env, tooth)
    if d.plastic:
        lingual_goal, buccal_goal = _plastic_goals(d, plan, to_lingual, loose)
    else:
        lingual_goal, buccal_goal = _pig_goals(d, plan, to_lingual, decayed, tooth.slope_l,
                                               tooth.slope_l0)
    begin_primitives(plan, sw, np.where(plan.side > 0, buccal_goal, lingual_goal), theta, k)
    return sw, gone
