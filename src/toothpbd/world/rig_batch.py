"""Many rig teeth stepped at once: :meth:`toothpbd.world.rig.Tooth.step` over a struct of arrays.

:class:`TeethBatch` holds the state of N :class:`~toothpbd.world.rig.Tooth`
objects as arrays of shape ``(n,)``; :func:`step_teeth` advances all of them by
one step with the same operations, in the same order, as the scalar
:meth:`Tooth.step` (the reference implementation): every result is the same
float, bit for bit. The step is compiled (Numba, no ``fastmath``: IEEE
arithmetic, no contraction into fused multiply-adds, in the order written) and
runs the scalar step's code row by row:

- Python's ``max(a, b)`` and ``min(a, b)`` are written out as ``b if b > a else
  a`` and ``b if b < a else a``, so the choice between equal operands (0.0 and
  −0.0) is Python's; :func:`_max` / :func:`_min` do the same on arrays for the
  robot and the control node, whose references can be −0.0;
- ``tanh`` and ``**`` are the C library's, as :func:`math.tanh` and Python's
  ``**`` are (``tests/test_rig_batch.py`` checks the step against the scalar one,
  step by step, on teeth that tear, crack, break bone and glue, damage the gum,
  fracture roots, loosen and come out; ``tests/test_batch.py`` checks whole
  trials).

Random draws stay per tooth: each row has its own generator, and a row draws
exactly when and what the scalar step would (one ``random()`` per tearing step
when cracks are on), so a tooth's outcome does not depend on which other teeth
share its batch. The draws come from each row's NumPy generator between the two
compiled passes of a step (Numba draws from a ``numpy.random.Generator`` exactly as
NumPy does, and advances its state). Events are recorded in arrays and appended to
each tooth's own list in the scalar order.
:meth:`TeethBatch.write_back` puts the state into the
:class:`~toothpbd.world.rig.Tooth` objects, which the recorder and the truth
sidecar read as after a scalar run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numba
import numpy as np
from numba.typed import List

from toothpbd.world.params import RigConfig
from toothpbd.world.rig import Event, Tooth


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

    def select(self, keep: np.ndarray) -> TeethBatch:
        """The rows where ``keep`` is true, in order."""
        keep = np.asarray(keep, bool)
        parts = {f.name: getattr(self, f.name)[..., keep] for f in fields(self) if f.name != "side"}
        # C order, as :meth:`of` makes it: the compiled step is compiled for that layout
        return TeethBatch(side=np.ascontiguousarray(self.side[:, np.repeat(keep, 2)]), **parts)

    def arrays(self) -> tuple[np.ndarray, ...]:
        """Every array but ``rows``, in the order of the fields (the compiled step's)."""
        return tuple(getattr(self, f.name) for f in fields(self)[1:])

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


# --------------------------------------------------------------- the step, compiled
#
# Two compiled passes over the rows, split where the scalar step draws a crack: the
# draws come from each row's NumPy generator between them (step_rows). Each pass is
# the scalar step's code for one row, in its order; Python's max(a, b) and min(a, b)
# are written out as ``b if b > a else a`` and ``b if b < a else a``.

#: the rows of ``work`` that the first pass hands to the second
_X, _X_EFF, _DX, _T, _BONE, _XY = range(6)
#: the events the second pass flags, in the scalar step's order; True: on a side
EVENT_KINDS = (("ultimate_strength", True), ("bone_fracture", True), ("glue_break", True),
               ("gum_damage", True), ("root_fracture", True), ("loose", False),
               ("extracted", False))


@numba.njit(cache=True)
def _react(theta, fz, side, damage, tu_factor, gap_per_damage, root_fractured, crack_offset,
           bone_intact, bone_k, bone_strength, bone_angle, glue_intact, glue_T, damage_rate,
           extracted, last_x, last_sign, glue_ramp, fz_reference, fz_effect, max_damage,
           signed, work, lin, tear):
    """The reaction, the excursion change and the fibres' tearing of every row still in
    (:meth:`Tooth._reaction`, ``_excursion_change``, ``_tear_fibres`` without the
    cracks); the number of rows tearing."""
    tearing = 0
    for r in range(len(theta)):
        if extracted[r]:
            signed[r] = 0.0
            tear[r] = False
            continue
        th_r = theta[r]
        li = th_r >= 0.0
        lin[r] = li
        j = 2 * r + (1 if li else 0)
        k0, tu0, ratio, atanh_yield = side[0, j], side[1, j], side[2, j], side[3, j]
        drop, residual, tanh_ratio = side[4, j], side[5, j], side[6, j]
        k = k0 * (1.0 - damage[r])
        tu = tu0 * tu_factor[r]
        x = abs(th_r)
        v = x - gap_per_damage[r] * damage[r]
        x_eff = v if v > 0.0 else 0.0
        if root_fractured[r]:
            torque = residual * tu * math.tanh(k * x_eff / tu)
        elif x_eff <= 0.0:
            torque = 0.0
        else:
            xu = ratio * tu / k
            if x_eff <= xu:
                torque = tu * math.tanh(k * x_eff / tu)
            else:
                a = residual * tu
                b = tu * tanh_ratio - drop * k * (x_eff - xu)
                torque = b if b > a else a
        v = torque - crack_offset[r]
        torque = v if v > 0.0 else 0.0
        bone = 0.0
        if li and bone_intact[r] and bone_k[r] > 0:
            v = x - bone_angle[r]
            bone = bone_k[r] * bone_strength[r] * (v if v > 0.0 else 0.0)
        if glue_intact[r]:
            torque += glue_T[r] * math.tanh(x / glue_ramp)
        total = torque + bone
        signed[r] = total if li else -total
        dx = x - last_x[r] if li == (last_sign[r] >= 0.0) else x
        last_x[r] = x
        last_sign[r] = th_r
        xy = atanh_yield * tu / k
        t_r = x_eff > xy and dx > 0.0 and not root_fractured[r]
        tear[r] = t_r
        if t_r:
            tearing += 1
            v = abs(fz[r]) / fz_reference
            fz_mult = 1.0 - fz_effect * (1.0 - (v if v < 1.0 else 1.0))
            dd = damage_rate[r] * fz_mult * ((x_eff - xy) / xy) * (dx / xy)
            v = damage[r] + dd * (1.0 - damage[r])
            damage[r] = v if v < max_damage else max_damage
        work[_X, r], work[_X_EFF, r], work[_DX, r] = x, x_eff, dx
        work[_T, r], work[_BONE, r], work[_XY, r] = abs(signed[r]), bone, xy
    return tearing


@numba.njit(cache=True)
def _respond(fz, side, k0_l, damage, tu_factor, root_fractured, crack_offset, bone_intact,
             bone_strength, bone_angle, bone_fracture_T, glue_intact, root_T, gum_damaged,
             loose, extracted, pull_time, excursion_peak, beyond_ultimate, max_exc_l,
             max_exc_b, work, lin, tear, dt, p, heal_step, drop_fraction, bone_recede,
             bone_soften, complications, glue_break, root_margin, loose_fraction, pull_N,
             hold_s, events, values):
    """The rest of the scalar step on every row still in, after the cracks: healing, the
    ultimate strength, the bone, the glue, the complications, loosening and extraction;
    ``events`` flags (``values``: the value) what happened per :data:`EVENT_KINDS`; the
    number of events."""
    n_events = 0
    for r in range(len(fz)):
        for e in range(events.shape[0]):
            events[e, r] = False
        if extracted[r]:
            continue
        li = lin[r]
        j = 2 * r + (1 if li else 0)
        k0, tu0, ratio, gum = side[0, j], side[1, j], side[2, j], side[7, j]
        x, x_eff, dx = work[_X, r], work[_X_EFF, r], work[_DX, r]
        T, bone, xy = work[_T, r], work[_BONE, r], work[_XY, r]
        if tear[r]:
            tu_factor[r] = (1.0 - damage[r]) ** p
        if crack_offset[r] > 0.0:
            v = crack_offset[r] - heal_step
            crack_offset[r] = v if v > 0.0 else 0.0
        if dx > 0.0 and x_eff > xy:
            if T > excursion_peak[r]:
                excursion_peak[r] = T
            elif T < (1.0 - drop_fraction) * excursion_peak[r] and not beyond_ultimate[r]:
                beyond_ultimate[r] = True
                events[0, r], values[0, r] = True, x
        elif dx < 0.0:
            excursion_peak[r] = 0.0
            beyond_ultimate[r] = False
        if bone > 0.0:
            pen = x - bone_angle[r]
            bone_angle[r] = bone_angle[r] + bone_recede * pen * dt
            v = bone_strength[r] - bone_soften * pen * dt
            bone_strength[r] = v if v > 0.0 else 0.0
            if complications and bone > bone_fracture_T[r]:
                bone_intact[r] = False
                events[1, r], values[1, r] = True, bone
        if glue_intact[r] and x > glue_break:
            glue_intact[r] = False
            events[2, r], values[2, r] = True, x
        if complications:
            if x > gum and not gum_damaged[r]:
                gum_damaged[r] = True
                events[3, r], values[3, r] = True, x
            ua = ratio * (tu0 * tu_factor[r]) / (k0 * (1.0 - damage[r]))
            if not root_fractured[r] and (T > root_T[r] or x_eff > ua + root_margin):
                root_fractured[r] = True
                events[4, r], values[4, r] = True, T
        if li:
            max_exc_l[r] = x if x > max_exc_l[r] else max_exc_l[r]
        else:
            max_exc_b[r] = x if x > max_exc_b[r] else max_exc_b[r]
        if not loose[r] and k0_l[r] * (1.0 - damage[r]) < loose_fraction * k0_l[r]:
            loose[r] = True
            events[5, r], values[5, r] = True, damage[r]
        if (loose[r] or root_fractured[r]) and fz[r] > pull_N:
            pull_time[r] = pull_time[r] + dt
            if pull_time[r] >= hold_s:
                extracted[r] = True
                events[6, r], values[6, r] = True, fz[r]
        else:
            pull_time[r] = 0.0
        for e in range(events.shape[0]):
            if events[e, r]:
                n_events += 1
    return n_events


#: the event code of a crack in the compiled step's event records (after EVENT_KINDS)
CRACK = len(EVENT_KINDS)
#: the rig's numbers the compiled step reads, in the order of :func:`step_parameters`
_GLUE_RAMP, _FZ_REF, _FZ_EFFECT, _MAX_DAMAGE, _CRACK_RATE, _CRACK_DROP, _CRACK_DAMAGE, \
    _TU_EXPONENT, _HEAL, _DROP_FRACTION, _BONE_RECEDE, _BONE_SOFTEN, _GLUE_BREAK, \
    _ROOT_MARGIN, _LOOSE_FRACTION, _PULL_N, _HOLD_S = range(17)


#: Numba's type of a NumPy generator (an empty typed list of them needs it)
_GENERATOR = numba.typeof(np.random.default_rng(0))


def generators(rngs: list[np.random.Generator]) -> List:
    """``rngs`` as the typed list the compiled step draws from (the same generators)."""
    return List(rngs) if rngs else List.empty_list(_GENERATOR)


def step_parameters(cfg: RigConfig) -> np.ndarray:
    """The rig's numbers of the compiled step, computed as the scalar step computes them."""
    return np.array([
        cfg.glue_ramp_fraction * cfg.glue_break_angle_rad, cfg.fz_reference_N,
        cfg.fz_damage_effect, cfg.max_damage, cfg.crack_rate_per_s, cfg.crack_torque_drop_Nm,
        cfg.crack_damage, cfg.ultimate_torque_damage_exponent,
        cfg.crack_heal_rate_per_s * cfg.crack_torque_drop_Nm, cfg.ultimate_drop_fraction,
        cfg.bone_recede_rate, cfg.bone_soften_rate, cfg.glue_break_angle_rad,
        cfg.root_fracture_margin_rad, cfg.loose_slope_fraction, cfg.extraction_pull_N,
        cfg.extraction_hold_s], dtype=np.float64)


def event_records(n: int) -> tuple[np.ndarray, ...]:
    """Room for the events of ``n`` row steps (each at most a crack and one of every
    kind): their clock, row, code (:data:`EVENT_KINDS` index or :data:`CRACK`), whether
    on the lingual side, and value."""
    m = n * (len(EVENT_KINDS) + 1)
    return (np.empty(m), np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m, bool),
            np.empty(m))


def append_events(records: tuple[np.ndarray, ...], count: int, events: list[list[Event]]
                  ) -> None:
    """Append the first ``count`` event records to each row's list of ``events``, in
    their order (per row, the scalar step's)."""
    t, row, code, lingual, value = records
    for j in range(count):
        kind, on_side = ("crack", True) if code[j] == CRACK else EVENT_KINDS[code[j]]
        where = ("lingual" if lingual[j] else "buccal") if on_side else None
        events[row[j]].append(Event(float(t[j]), kind, where, float(value[j])))


@numba.njit(cache=True)
def step_rows(t, theta, fz, dt, side, k0_l, damage_rate, gap_per_damage, bone_k,
              bone_fracture_T, glue_T, root_T, damage, tu_factor, bone_angle, bone_intact,
              bone_strength, glue_intact, loose, extracted, root_fractured, gum_damaged,
              pull_time, crack_offset, max_exc_l, max_exc_b, beyond_ultimate, excursion_peak,
              last_x, last_sign, par, complications, rngs, signed, ev_t, ev_row, ev_code,
              ev_lingual, ev_value, n_ev):
    """One step of every row (the arrays of :class:`TeethBatch` after ``rows``, in its
    order; ``par``: :func:`step_parameters`): the first pass, each tearing row's crack
    draw from its own generator (``rngs``), the second pass. The holding torques go
    into ``signed``; the events are recorded from index ``n_ev`` on (:func:`event_records`);
    returns the new count."""
    n = len(theta)
    work = np.empty((6, n))
    lin = np.zeros(n, np.bool_)
    tear = np.zeros(n, np.bool_)
    tearing = _react(theta, fz, side, damage, tu_factor, gap_per_damage, root_fractured,
                     crack_offset, bone_intact, bone_k, bone_strength, bone_angle, glue_intact,
                     glue_T, damage_rate, extracted, last_x, last_sign, par[_GLUE_RAMP],
                     par[_FZ_REF], par[_FZ_EFFECT], par[_MAX_DAMAGE], signed, work, lin, tear)
    if tearing and par[_CRACK_RATE] > 0.0:
        chance = par[_CRACK_RATE] * dt
        for r in range(n):
            if tear[r] and rngs[r].random() < chance:
                crack_offset[r] += par[_CRACK_DROP]
                v = damage[r] + par[_CRACK_DAMAGE]
                damage[r] = v if v < par[_MAX_DAMAGE] else par[_MAX_DAMAGE]
                ev_t[n_ev], ev_row[n_ev], ev_code[n_ev] = t, r, CRACK
                ev_lingual[n_ev], ev_value[n_ev] = lin[r], par[_CRACK_DROP]
                n_ev += 1
    flags = np.empty((len(EVENT_KINDS), n), np.bool_)
    values = np.empty((len(EVENT_KINDS), n))
    if _respond(fz, side, k0_l, damage, tu_factor, root_fractured, crack_offset, bone_intact,
                bone_strength, bone_angle, bone_fracture_T, glue_intact, root_T, gum_damaged,
                loose, extracted, pull_time, excursion_peak, beyond_ultimate, max_exc_l,
                max_exc_b, work, lin, tear, dt, par[_TU_EXPONENT], par[_HEAL] * dt,
                par[_DROP_FRACTION], par[_BONE_RECEDE], par[_BONE_SOFTEN], complications,
                par[_GLUE_BREAK], par[_ROOT_MARGIN], par[_LOOSE_FRACTION], par[_PULL_N],
                par[_HOLD_S], flags, values):
        for r in range(n):
            for e in range(len(EVENT_KINDS)):
                if flags[e, r]:
                    ev_t[n_ev], ev_row[n_ev], ev_code[n_ev] = t, r, e
                    ev_lingual[n_ev], ev_value[n_ev] = lin[r], values[e, r]
                    n_ev += 1
    return n_ev


def step_teeth(b: TeethBatch, cfg: RigConfig, t: float, theta: np.ndarray, fz_N: np.ndarray,
               dt: float, rngs: list[np.random.Generator], events: list[list[Event]]
               ) -> np.ndarray:
    """Advance every tooth of ``b`` by ``dt``: :meth:`Tooth.step` on every row
    (:func:`step_rows`, which :class:`~toothpbd.world.robot_batch.BatchedRobot` runs for
    all the steps of a command tick at once).

    An extracted tooth's row holds nothing (torque 0) and does not change, as the
    scalar step does nothing for it.

    Parameters
    ----------
    b : TeethBatch
        Updated in place.
    t : float
        Rig clock, s (shared by the rows).
    theta, fz_N : ndarray, shape (n,)
        Imposed angle (rad, + lingual) and vertical force (N, + up) of each row.
    rngs : list of numpy.random.Generator, one per row
        Each row's crack draws (a ``numba.typed.List`` of them is taken as it is, for a
        caller stepping the same rows many times).
    events : list of lists of Event, one per row
        Each row's events are appended here.

    Returns
    -------
    ndarray, shape (n,)
        The holding torque of each row, Nm.
    """
    n = len(theta)
    signed = np.empty(n)
    if n == 0:
        return signed
    records = event_records(n)
    count = step_rows(float(t), np.ascontiguousarray(theta, dtype=np.float64),
                      np.ascontiguousarray(fz_N, dtype=np.float64), float(dt), *b.arrays(),
                      step_parameters(cfg), bool(cfg.complications),
                      rngs if isinstance(rngs, List) else generators(rngs),
                      signed, *records, 0)
    append_events(records, count, events)
    return signed
