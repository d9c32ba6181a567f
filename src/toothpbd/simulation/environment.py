"""Environment level (Sec 7-1-3, Fig 7-4): the learned tooth's reaction and its switching.

The tooth answers the angle with the learned reaction shape of the side it is on
(Sec 5-2-1), rescaled to that side's current slope and maximum torque; on pig
jaws the hard lingual bone answers the first lingual pushes linearly. At the
start of a lingual primitive the switching rules of Sec 5-2-2 change the model
(:func:`apply_switching_rules`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toothpbd.simulation.models import SIGNED_GRID, Models, SideTables, bone_pushes
from toothpbd.simulation.params import SimulateConfig
from toothpbd.simulation.state import Motion, Outcome, Tooth


@dataclass(frozen=True)
class Environment:
    """The tooth model of one jaw for all trials.

    Attributes
    ----------
    lingual, buccal : SideTables
    reaction : numpy.ndarray
        Torque shape on ``SIGNED_GRID`` (angle / range, buccal negative), shape
        ``(2 len(GRID) − 1,)``: the buccal shape mirrored, then the lingual one.
    falls : bool
        Either side's shape falls beyond the demonstrated range.
    pushes : int
        Lingual pushes that meet the hard bone (:func:`bone_pushes`).
    bone_factor : float
        The bone's stiffness / the lingual slope (``pig_bone_stiffness_factor``).
    plastic_onset : float
        Angle / range beyond which a movement is in the plastic region.
    torque_floor : float
        Lower bound of the maximum torque, Nm (``max_torque_floor_Nm``).
    """

    lingual: SideTables
    buccal: SideTables
    reaction: np.ndarray
    falls: bool
    pushes: int
    bone_factor: float
    plastic_onset: float
    torque_floor: float

    @classmethod
    def of(cls, models: Models, cfg: SimulateConfig) -> Environment:
        L, B = models.lingual, models.buccal
        return cls(L, B, np.concatenate([-B.reaction[::-1], L.reaction[1:]]),
                   L.drop_slope_01 > 0 or B.drop_slope_01 > 0, bone_pushes(models, cfg),
                   cfg.pig_bone_stiffness_factor, cfg.plastic_onset, cfg.max_torque_floor_Nm)


def trend_torque(t: SideTables, slope: np.ndarray, floor: float) -> np.ndarray:
    """Maximum torque (Nm) of a slope (Nm/rad) on the learned slope–max-torque trend
    (Fig 5-6), at least ``floor``."""
    return np.maximum(t.trend_a * slope + t.trend_b, floor)


def _rescale(env: Environment, tooth: Tooth) -> None:
    """Each side's 1 / range: the learned shape's initial slope ``initial_slope_01``
    (per unit of angle / range) times the maximum torque over the range is the slope."""
    tooth.inv_range_l = tooth.slope_l / (env.lingual.initial_slope_01 * tooth.tmax_l)
    tooth.inv_range_b = tooth.slope_b / (env.buccal.initial_slope_01 * tooth.tmax_b)


def initial_tooth(env: Environment, slope_scale: np.ndarray) -> Tooth:
    """The tooth of every trial at the start: the learned initial slopes times
    ``slope_scale`` (shape ``(n,)``), their trend torques, the bone in place."""
    n = len(slope_scale)
    slope_l = env.lingual.initial_slope * slope_scale
    slope_b = env.buccal.initial_slope * slope_scale
    tooth = Tooth(slope_l=slope_l, slope_b=slope_b, slope_l0=slope_l.copy(),
                  tmax_l=trend_torque(env.lingual, slope_l, env.torque_floor),
                  tmax_b=trend_torque(env.buccal, slope_b, env.torque_floor),
                  inv_range_l=np.empty(n), inv_range_b=np.empty(n),
                  plastic_entry=np.zeros(n, dtype=bool), bone=np.full(n, env.pushes >= 1))
    _rescale(env, tooth)
    return tooth


def apply_switching_rules(env: Environment, tooth: Tooth, to_lingual: np.ndarray,
                          n_lingual: np.ndarray) -> np.ndarray:
    """The switching rules of Sec 5-2-2 for the trials that begin a lingual primitive.

    After a movement into the plastic region both slopes fall by the learned
    ``slope_decay`` and the maximum torques follow the slope–max-torque trend
    (Fig 5-6); the shapes are rescaled to them. The bone stops answering after
    ``env.pushes`` lingual pushes. Updates ``tooth`` in place.

    Parameters
    ----------
    env : Environment
    tooth : Tooth
    to_lingual : numpy.ndarray
        Trials that begin a lingual primitive now, bool, shape ``(n,)``.
    n_lingual : numpy.ndarray
        Lingual primitives of every trial including the one that begins, shape ``(n,)``.

    Returns
    -------
    numpy.ndarray
        The trials whose model changed (the previous lingual movement went into
        the plastic region), bool, shape ``(n,)``.
    """
    L, B = env.lingual, env.buccal
    decayed = to_lingual & tooth.plastic_entry
    tooth.slope_l = np.where(decayed, tooth.slope_l * L.slope_decay, tooth.slope_l)
    tooth.slope_b = np.where(decayed, tooth.slope_b * B.slope_decay, tooth.slope_b)
    tooth.tmax_l = np.where(decayed, trend_torque(L, tooth.slope_l, env.torque_floor),
                            tooth.tmax_l)
    tooth.tmax_b = np.where(decayed, trend_torque(B, tooth.slope_b, env.torque_floor),
                            tooth.tmax_b)
    _rescale(env, tooth)
    tooth.plastic_entry = np.where(to_lingual, False, tooth.plastic_entry)
    tooth.bone = tooth.bone & (n_lingual <= env.pushes)
    return decayed


def removed(env: Environment, tooth: Tooth) -> np.ndarray:
    """Trials whose lingual slope is below the learned removal slope (Sec 5-2-2)."""
    return tooth.slope_l < env.lingual.removal_slope


def beyond_range(x: np.ndarray, end: np.ndarray, drop: np.ndarray, floor: np.ndarray
                 ) -> np.ndarray:
    """The shape past the demonstrated range, |x| > 1: from its value at 1 it falls
    by ``drop`` per unit of |x| − 1 down to ``floor`` (the tooth gives way)."""
    return np.maximum(np.minimum(end, floor), end - drop * (np.abs(x) - 1.0))


def react(env: Environment, motion: Motion, tooth: Tooth, out: Outcome, t: float,
          bone_any: bool) -> None:
    """The tooth's torque τ_env (Nm) on the angle θ, in ``motion.tau_env``.

    Also marks movements into the plastic region (``tooth.plastic_entry``; a push
    against the bone that takes the fibres behind it that far loosens the tooth as
    well, as the demonstrations' lingual slopes fall push by push through the bone
    phase) and
    the first time ``t`` (s) a running trial's lingual angle crosses the end of
    the demonstrated range, the model's ultimate strength (``out.first_ult``).
    ``bone_any``: some trial still meets the bone.
    """
    L, B = env.lingual, env.buccal
    theta = motion.theta
    on_lingual = theta >= 0.0
    x_raw = theta * np.where(on_lingual, tooth.inv_range_l, tooth.inv_range_b)
    shape = np.interp(x_raw, SIGNED_GRID, env.reaction)     # held at the ends of the grid
    beyond = np.abs(x_raw) >= 1.0
    if beyond.any():
        if env.falls:
            fall = beyond_range(x_raw, np.where(on_lingual, L.reaction[-1], B.reaction[-1]),
                                np.where(on_lingual, L.drop_slope_01, B.drop_slope_01),
                                np.where(on_lingual, L.floor_01, B.floor_01))
            shape = np.where(beyond, np.sign(x_raw) * fall, shape)
        crossed = beyond & on_lingual & ~tooth.bone & out.active & np.isnan(out.first_ult)
        out.first_ult = np.where(crossed, t, out.first_ult)
    motion.tau_env = shape * np.where(on_lingual, tooth.tmax_l, tooth.tmax_b)
    if bone_any:
        against_bone = tooth.bone & on_lingual
        motion.tau_env = np.where(against_bone, env.bone_factor * tooth.slope_l * theta,
                                  motion.tau_env)
    tooth.plastic_entry |= x_raw > env.plastic_onset
