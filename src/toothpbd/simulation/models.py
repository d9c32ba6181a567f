"""The learned models of one jaw as the simulation reads them: lookup tables on ``GRID``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toothpbd.learning.detector import FallDetector
from toothpbd.learning.policy import PolicyModel
from toothpbd.learning.reaction import ReactionModel
from toothpbd.simulation.params import SimulateConfig

GRID = np.linspace(0.0, 1.0, 401)
SIGNED_GRID = np.concatenate([-GRID[::-1], GRID[1:]])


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
    detector: FallDetector | None = None


def side_tables(policy: PolicyModel, reaction: ReactionModel) -> SideTables:
    """The tables of one side from its policy (Sec 6-2) and reaction model (Sec 5-2).

    Parameters
    ----------
    policy : PolicyModel
        GMR policy of the side: angle of time and F_z of angle.
    reaction : ReactionModel
        Torque–angle shape of the side and its switching rules (Sec 5-2-2).

    Returns
    -------
    SideTables
        ``reference`` (normalised angle, 0 → 1) and ``fz`` (normalised F_z,
        clipped to [0, 1]) and ``reaction`` (torque / maximum torque), each of
        shape ``(len(GRID),)``, with the learned rules as scalars.
    """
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
