"""Many rig teeth stepped at once: :meth:`toothpbd.world.rig.Tooth.step` over a struct of arrays.

:class:`TeethBatch` holds the state of N :class:`~toothpbd.world.rig.Tooth`
objects as arrays of shape ``(n,)`` and advances all of them by one step with
the same operations, in the same order, as the scalar :meth:`Tooth.step` (the
reference implementation): every result is the same float, bit for bit. Two
things make that hold:

- branches become masks that pick between the values both branches compute;
  Python's ``max``/``min`` become ``np.maximum``/``np.minimum``, which give the
  same float wherever neither operand is NaN or −0.0 — true of every operand
  here (angles, torques, damage, times: finite and ≥ +0.0 by construction).
  Where an operand can be −0.0 (the robot's and the control node's references)
  :func:`_max` / :func:`_min` (``b if b > a else a``) keep Python's choice;
- ``tanh`` and ``**`` go through the C library (:func:`math.tanh`,
  :func:`math.pow`) element by element, as the scalar code does: NumPy's
  vectorised ``tanh``/``power`` differ from it in the last bit on some CPUs.

Random draws stay per tooth: each row has its own generator, and a row draws
exactly when and what the scalar step would (one ``random()`` per tearing step
when cracks are on), so a tooth's outcome does not depend on which other teeth
share its batch. Events are appended to each tooth's own list in the scalar
order. :meth:`TeethBatch.write_back` puts the state into the
:class:`~toothpbd.world.rig.Tooth` objects, which the recorder and the truth
sidecar read as after a scalar run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from toothpbd.world.params import RigConfig
from toothpbd.world.rig import Event, Tooth


def _libm_tanh(x: np.ndarray) -> np.ndarray:
    """``math.tanh`` of every element (the C library's, as the scalar step uses)."""
    return np.fromiter(map(math.tanh, x.tolist()), np.float64, len(x))


def _libm_pow(x: np.ndarray, p: float) -> np.ndarray:
    """``x ** p`` of every element with Python floats (the C library's ``pow``)."""
    return np.fromiter((v ** p for v in x.tolist()), np.float64, len(x))


def _any(mask: np.ndarray) -> bool:
    """Whether any element of the boolean ``mask`` is true (the cheapest test NumPy has)."""
    return np.count_nonzero(mask) > 0


def _all(mask: np.ndarray) -> bool:
    """Whether every element of the boolean ``mask`` is true."""
    return np.count_nonzero(mask) == mask.size


def _max(a, b):
    """Python's ``max(a, b)`` elementwise: ``b if b > a else a``."""
    return np.where(b > a, b, a)


def _min(a, b):
    """Python's ``min(a, b)`` elementwise: ``b if b < a else a``."""
    return np.where(b < a, b, a)


SIDE_PARAMS = {
    "k0": lambda t, s, side: s.stiffness_Nm_per_rad,
    "tu0": lambda t, s, side: s.ultimate_torque_Nm,
    "ratio": lambda t, s, side: s.ultimate_ratio,
    "atanh_yield": lambda t, s, side: math.atanh(s.yield_fraction),
    "drop": lambda t, s, side: s.drop_slope_fraction,
    "residual": lambda t, s, side: s.residual_fraction,
    "tanh_ratio": lambda t, s, side: math.tanh(s.ultimate_ratio),
    "gum": lambda t, s, side: (t.params.gum_angle_lingual_rad if side == "lingual"
                               else t.params.gum_angle_buccal_rad),
}


@dataclass
class TeethBatch:
    """The parameters and the state of N teeth, one row each (arrays of shape ``(n,)``).

    ``side`` holds the parameters of both sides, shape (len(SIDE_PARAMS), 2 n),
    the buccal one of row r at 2 r, the lingual one at 2 r + 1; ``k0_l`` is the
    intact lingual slope again (loosening reads it); ``tu_factor`` is
    ``(1 − damage)^p`` of the ultimate torque; ``rows`` maps a row to the index
    of its tooth in the list the batch was made from.
    """

    rows: np.ndarray
    # parameters
    side: np.ndarray
    k0_l: np.ndarray
    damage_rate: np.ndarray
    gap_per_damage: np.ndarray
    bone_k: np.ndarray
    bone_fracture_T: np.ndarray
    glue_T: np.ndarray
    root_T: np.ndarray
    # state
    damage: np.ndarray
    tu_factor: np.ndarray
    bone_angle: np.ndarray
    bone_intact: np.ndarray
    bone_strength: np.ndarray
    glue_intact: np.ndarray
    loose: np.ndarray
    extracted: np.ndarray
    root_fractured: np.ndarray
    gum_damaged: np.ndarray
    pull_time: np.ndarray
    crack_offset: np.ndarray
    max_exc_l: np.ndarray
    max_exc_b: np.ndarray
    beyond_ultimate: np.ndarray
    excursion_peak: np.ndarray
    last_x: np.ndarray
    last_sign: np.ndarray

    @classmethod
    def of(cls, teeth: list[Tooth]) -> TeethBatch:
        """The batch of ``teeth`` (all on one rig configuration), in their current state."""

        def arr(get, dtype=np.float64):
            return np.array([get(t) for t in teeth], dtype=dtype)

        def side(get):
            return [[get(t, t.params.buccal, "buccal") for t in teeth],
                    [get(t, t.params.lingual, "lingual") for t in teeth]]

        p = teeth[0].cfg.ultimate_torque_damage_exponent if teeth else 1.0
        return cls(
            rows=np.arange(len(teeth)),
            side=np.array([side(g) for g in SIDE_PARAMS.values()],
                          dtype=np.float64).transpose(0, 2, 1).reshape(len(SIDE_PARAMS), -1),
            k0_l=arr(lambda t: t.params.lingual.stiffness_Nm_per_rad),
            damage_rate=arr(lambda t: t.params.damage_rate),
            gap_per_damage=arr(lambda t: t.params.gap_per_damage_rad),
            bone_k=arr(lambda t: t.params.bone_stiffness_Nm_per_rad),
            bone_fracture_T=arr(lambda t: t.params.bone_fracture_torque_Nm),
            glue_T=arr(lambda t: t.params.glue_torque_Nm),
            root_T=arr(lambda t: t.params.root_fracture_torque_Nm),
            damage=arr(lambda t: t.damage),
            tu_factor=arr(lambda t: (1.0 - t.damage) ** p),
            bone_angle=arr(lambda t: t.bone_angle_rad),
            bone_intact=arr(lambda t: t.bone_intact, bool),
            bone_strength=arr(lambda t: t.bone_strength),
            glue_intact=arr(lambda t: t.glue_intact, bool),
            loose=arr(lambda t: t.loose, bool),
            extracted=arr(lambda t: t.extracted, bool),
            root_fractured=arr(lambda t: t.root_fractured, bool),
            gum_damaged=arr(lambda t: t.gum_damaged, bool),
            pull_time=arr(lambda t: t.pull_time_s),
            crack_offset=arr(lambda t: t.crack_offset_Nm),
            max_exc_l=arr(lambda t: t.max_excursion["lingual"]),
            max_exc_b=arr(lambda t: t.max_excursion["buccal"]),
            beyond_ultimate=arr(lambda t: t._beyond_ultimate, bool),
            excursion_peak=arr(lambda t: t._excursion_peak),
            last_x=arr(lambda t: t._last_x),
            last_sign=arr(lambda t: t._last_theta_sign),
        )

    def assign(self, where: np.ndarray, part: TeethBatch) -> None:
        """Put the rows of ``part`` (a :meth:`select` of ``where``) back into place."""
        for f in fields(self):
            if f.name != "side":
                getattr(self, f.name)[..., where] = getattr(part, f.name)

    def select(self, keep: np.ndarray) -> TeethBatch:
        """The rows where ``keep`` is true, in order."""
        keep = np.asarray(keep, bool)
        parts = {f.name: getattr(self, f.name)[..., keep] for f in fields(self) if f.name != "side"}
        return TeethBatch(side=self.side[:, np.repeat(keep, 2)], **parts)

    def write_back(self, teeth: list[Tooth], keep: np.ndarray | None = None) -> None:
        """Put the state of every row (or of the rows where ``keep``) into ``teeth``."""
        for r in np.flatnonzero(np.ones(len(self.rows), bool) if keep is None else keep):
            t = teeth[self.rows[r]]
            t.damage = float(self.damage[r])
            t.bone_angle_rad = float(self.bone_angle[r])
            t.bone_intact = bool(self.bone_intact[r])
            t.bone_strength = float(self.bone_strength[r])
            t.glue_intact = bool(self.glue_intact[r])
            t.loose = bool(self.loose[r])
            t.extracted = bool(self.extracted[r])
            t.root_fractured = bool(self.root_fractured[r])
            t.gum_damaged = bool(self.gum_damaged[r])
            t.pull_time_s = float(self.pull_time[r])
            t.crack_offset_Nm = float(self.crack_offset[r])
            t.max_excursion = {"lingual": float(self.max_exc_l[r]),
                               "buccal": float(self.max_exc_b[r])}
            t._beyond_ultimate = bool(self.beyond_ultimate[r])
            t._excursion_peak = float(self.excursion_peak[r])
            t._last_x = float(self.last_x[r])
            t._last_theta_sign = float(self.last_sign[r])


def step_teeth(b: TeethBatch, cfg: RigConfig, t: float, theta: np.ndarray, fz_N: np.ndarray,
               dt: float, rngs: list[np.random.Generator], events: list[list[Event]]
               ) -> np.ndarray:
    """Advance every tooth of ``b`` by ``dt``: :meth:`Tooth.step` on all rows at once.

    Every tooth of ``b`` must still be in (an extracted tooth's step does nothing
    and holds nothing: leave its row out, as :class:`~toothpbd.world.robot_batch.
    BatchedRobot` does).

    Parameters
    ----------
    b : TeethBatch
        Updated in place.
    t : float
        Rig clock, s (shared by the rows).
    theta, fz_N : ndarray, shape (n,)
        Imposed angle (rad, + lingual) and vertical force (N, + up) of each row.
    rngs : list of numpy.random.Generator, one per row
        Each row's crack draws.
    events : list of lists of Event, one per row
        Each row's events are appended here.

    Returns
    -------
    ndarray, shape (n,)
        The holding torque of each row, Nm.
    """
    lin = theta >= 0.0
    n = len(theta)
    k0, tu0, ratio, atanh_yield, drop, residual, tanh_ratio, gum_angle = \
        np.take(b.side, 2 * np.arange(n) + lin, axis=1)
    p = cfg.ultimate_torque_damage_exponent
    k = k0 * (1.0 - b.damage)
    tu = tu0 * b.tu_factor

    # _reaction
    x = np.abs(theta)
    x_eff = np.maximum(0.0, x - b.gap_per_damage * b.damage)
    th = _libm_tanh(k * x_eff / tu)
    xu = ratio * tu / k
    peak = tu * tanh_ratio
    beyond = np.maximum(residual * tu, peak - drop * k * (x_eff - xu))
    fibre = np.where(x_eff <= 0.0, 0.0, np.where(x_eff <= xu, tu * th, beyond))
    torque = np.where(b.root_fractured, residual * tu * th, fibre)
    torque = np.maximum(0.0, torque - b.crack_offset)
    bone_live = b.bone_intact & (b.bone_k > 0)
    has_bone = _any(bone_live)
    if has_bone:
        bone = np.where(lin & bone_live,
                        b.bone_k * b.bone_strength * np.maximum(0.0, x - b.bone_angle), 0.0)
    else:
        bone = np.zeros(n)
    glued = _any(b.glue_intact)
    if glued:
        g = b.glue_T * _libm_tanh(x / (cfg.glue_ramp_fraction * cfg.glue_break_angle_rad))
        torque = np.where(b.glue_intact, torque + g, torque)
    total = torque + bone
    signed = np.where(lin, total, -total)
    T = np.abs(signed)

    # _excursion_change
    same = lin == (b.last_sign >= 0.0)
    dx = np.where(same, x - b.last_x, x)
    b.last_x = x
    b.last_sign = theta

    xy = atanh_yield * tu / k
    plastic = x_eff > xy
    up = (dx > 0.0) & plastic

    def note(mask, kind, value, with_side=True):
        if not _any(mask):
            return
        for r in np.flatnonzero(mask):
            side = ("lingual" if lin[r] else "buccal") if with_side else None
            events[r].append(Event(t, kind, side, float(value[r]) if np.ndim(value) else value))

    # _tear_fibres
    tear = up & ~b.root_fractured
    if _any(tear):
        fz_share = np.minimum(1.0, np.abs(fz_N) / cfg.fz_reference_N)
        fz_mult = 1.0 - cfg.fz_damage_effect * (1.0 - fz_share)
        dd = b.damage_rate * fz_mult * ((x_eff - xy) / xy) * (dx / xy)
        b.damage = np.where(tear, np.minimum(cfg.max_damage, b.damage + dd * (1.0 - b.damage)),
                            b.damage)
        if cfg.crack_rate_per_s > 0.0:
            chance = cfg.crack_rate_per_s * dt
            for r in np.flatnonzero(tear):
                if rngs[r].random() < chance:
                    b.crack_offset[r] += cfg.crack_torque_drop_Nm
                    b.damage[r] = min(cfg.max_damage, b.damage[r] + cfg.crack_damage)
                    events[r].append(Event(t, "crack", "lingual" if lin[r] else "buccal",
                                           cfg.crack_torque_drop_Nm))
        b.tu_factor[tear] = _libm_pow(1.0 - b.damage[tear], p)

    # _heal_cracks
    heal = b.crack_offset > 0.0
    if _any(heal):
        closed = np.maximum(0.0, b.crack_offset - cfg.crack_heal_rate_per_s
                            * cfg.crack_torque_drop_Nm * dt)
        b.crack_offset = np.where(heal, closed, b.crack_offset)

    # _track_ultimate_strength
    rise = up & (T > b.excursion_peak)
    fall = (up & ~rise & (T < (1.0 - cfg.ultimate_drop_fraction) * b.excursion_peak)
            & ~b.beyond_ultimate)
    back = ~up & (dx < 0.0)
    b.excursion_peak = np.where(rise, T, np.where(back, 0.0, b.excursion_peak))
    b.beyond_ultimate = (b.beyond_ultimate | fall) & ~back
    note(fall, "ultimate_strength", x)

    # _push_bone
    push = bone > 0.0
    if has_bone and _any(push):
        pen = x - b.bone_angle
        b.bone_angle = np.where(push, b.bone_angle + cfg.bone_recede_rate * pen * dt,
                                b.bone_angle)
        softened = np.maximum(0.0, b.bone_strength - cfg.bone_soften_rate * pen * dt)
        b.bone_strength = np.where(push, softened, b.bone_strength)
        if cfg.complications:
            broke = push & (bone > b.bone_fracture_T)
            b.bone_intact = b.bone_intact & ~broke
            note(broke, "bone_fracture", bone)

    # _break_glue
    if glued:
        glue = b.glue_intact & (x > cfg.glue_break_angle_rad)
        b.glue_intact = b.glue_intact & ~glue
        note(glue, "glue_break", x)

    # _complications
    if cfg.complications:
        if not _all(b.gum_damaged):
            gum = (x > gum_angle) & ~b.gum_damaged
            b.gum_damaged = b.gum_damaged | gum
            note(gum, "gum_damage", x)
        ua = ratio * (tu0 * b.tu_factor) / (k0 * (1.0 - b.damage))
        root = ~b.root_fractured & ((T > b.root_T) | (x_eff > ua + cfg.root_fracture_margin_rad))
        b.root_fractured = b.root_fractured | root
        note(root, "root_fracture", T)

    b.max_exc_l = np.where(lin, np.maximum(b.max_exc_l, x), b.max_exc_l)
    b.max_exc_b = np.where(lin, b.max_exc_b, np.maximum(b.max_exc_b, x))

    # _loosen
    if not _all(b.loose):
        loosen = ~b.loose & (b.k0_l * (1.0 - b.damage) < cfg.loose_slope_fraction * b.k0_l)
        b.loose = b.loose | loosen
        note(loosen, "loose", b.damage, with_side=False)

    # _extract
    pulled = (b.loose | b.root_fractured) & (fz_N > cfg.extraction_pull_N)
    b.pull_time = np.where(pulled, b.pull_time + dt, 0.0)
    out = pulled & (b.pull_time >= cfg.extraction_hold_s)
    b.extracted = b.extracted | out
    note(out, "extracted", fz_N, with_side=False)
    return signed
