"""The simulated FCE robot on many teeth at once: :class:`~toothpbd.world.robot.SimulatedRobot`
as a struct of arrays.

:class:`BatchedRobot` runs one robot per tooth in lockstep (the same command
ticks, the same clock) with the state of all of them in arrays of shape
``(n,)``, all the steps of a command tick in one compiled loop (:func:`_steps`, the
rig's step :func:`~toothpbd.world.rig_batch.step_rows`).
It computes what N :class:`SimulatedRobot` objects compute, in the same
order and with the same floats; each robot keeps its own generator (the
force-sensor noise of its readings and its tooth's cracks), so a trial's run
does not depend on the batch it is in. :meth:`BatchedRobot.leave` takes the
robots whose run ended out of the arrays (their tooth's state is written back
and they retreat); :meth:`BatchedRobot.trajectory` and
:meth:`BatchedRobot.log` give each robot's trajectory and command log as
:class:`SimulatedRobot` would.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from toothpbd.world.demonstrator import ROCK, Trajectory, TrajectoryBuffer, approach, retreat
from toothpbd.world.params import RigConfig, RobotConfig
from toothpbd.world.rig import Tooth
from toothpbd.world.rig_batch import (
    TeethBatch,
    _max,
    _min,
    append_events,
    event_records,
    generators,
    step_parameters,
    step_rows,
)
from toothpbd.world.robot import CommandLog


class BatchedRobot:
    """N simulated FCE robots (Sec 7-2) on N rig teeth, stepped together.

    Parameters
    ----------
    cfg, rig : the robot and the rig, shared by all robots
    rngs : one generator per robot (what each :class:`SimulatedRobot` gets)
    max_ticks : the most command ticks a run can last (sizes the trajectory arrays)
    """

    def __init__(self, cfg: RobotConfig, rig: RigConfig, rngs: list[np.random.Generator],
                 max_ticks: int) -> None:
        self.cfg = cfg
        self.rig = rig
        self.n = len(rngs)
        self.all_rngs = list(rngs)
        self.command_hz = cfg.command_hz
        self.substeps = max(1, round(1.0 / (cfg.command_hz * cfg.dt_s)))
        self.damping = 2.0 * cfg.damping_ratio * math.sqrt(cfg.stiffness_Nm_per_rad
                                                           * cfg.inertia)
        self.max_ticks = max_ticks

    # ------------------------------------------------------------ protocol

    def reset(self, teeth: list[Tooth]) -> dict[str, np.ndarray]:
        """Approach and grip every tooth; the first readings (arrays over the robots)."""
        c = self.cfg
        n = self.n
        self.teeth = teeth
        self.tb = TeethBatch.of(teeth)
        self.events = [t.events for t in teeth]
        self.rows = np.arange(n)
        self.rngs = list(self.all_rngs)
        self._rng_list = generators(self.rngs)
        self._par = step_parameters(self.rig)
        self._approach = TrajectoryBuffer()
        self.t = approach(self._approach, 0.0, c.approach_s, c.dt_s)
        self.t0_rock = self.t
        zeros = np.zeros(n)
        self.theta, self.omega, self.ref = zeros.copy(), zeros.copy(), zeros.copy()
        self.has_fz = np.zeros(n, bool)
        self.fz_cmd = np.full(n, np.nan)
        self.fz_act = zeros.copy()
        self.glitch_until = np.full(n, -1.0)
        self._torque, self._fy, self._fz = zeros.copy(), zeros.copy(), zeros.copy()
        self.clipped = np.zeros(n, int)
        steps = self.max_ticks * self.substeps
        self._t_rock = np.empty(steps)
        self._rock = np.empty((4, steps, n))     # theta, torque, fy, fz of every step
        self._steps = 0
        self._log_t = np.empty(self.max_ticks)
        self._log_ref = np.empty((self.max_ticks, n))
        self._log_fz = np.empty((self.max_ticks, n))
        self._ticks = 0
        self.end_steps = np.zeros(n, int)
        self.end_ticks = np.zeros(n, int)
        self._retreats: list[TrajectoryBuffer | None] = [None] * n
        self._h = np.array([t.params.force_height_m for t in teeth])
        return self._reading()

    def command(self, theta_ref_rad: np.ndarray, fz_N: np.ndarray, has_fz: np.ndarray) -> None:
        """:meth:`SimulatedRobot.command` of every robot; ``fz_N`` counts where ``has_fz``."""
        c = self.cfg
        step = c.max_velocity_rad_s / c.command_hz
        ref = theta_ref_rad
        inner = _min(self.ref + step, _max(self.ref - step, ref))
        bounded = _min(c.max_angle_rad, _max(-c.max_angle_rad, inner))
        f = _min(c.max_fz_N, _max(-c.max_fz_N, fz_N))
        self.clipped[self.rows] += (bounded != ref) | (has_fz & (f != fz_N))
        self.ref = bounded
        glitch = has_fz & (~self.has_fz | (f != self.fz_cmd))
        self.glitch_until = np.where(glitch, self.t + c.fz_glitch_s, self.glitch_until)
        self.fz_cmd = np.where(has_fz, f, np.nan)
        self.has_fz = has_fz.copy()
        k = self._ticks
        self._log_t[k] = self.t
        self._log_ref[k, self.rows] = self.ref
        self._log_fz[k, self.rows] = self.fz_cmd
        self._ticks += 1

    def wait(self) -> dict[str, np.ndarray]:
        """:meth:`SimulatedRobot.wait` of every robot: the steps of one command tick,
        compiled (:func:`_steps`)."""
        c = self.cfg
        dt, k, d, m = c.dt_s, c.stiffness_Nm_per_rad, self.damping, c.inertia
        lag = dt / max(c.fz_lag_s, dt)
        rig = self.rig
        tb, rows = self.tb, self.rows
        n = len(rows)
        theta, omega = self.theta.copy(), self.omega.copy()
        fz_act = self.fz_act.copy()
        tick = np.empty((4, self.substeps, n))
        s0 = self._steps
        records = event_records(n * self.substeps)
        self.t, count = _steps(self.substeps, self.t, float(dt), lag, theta, omega, fz_act,
                               self.has_fz, self.glitch_until, self.fz_cmd, self.ref, self._h,
                               float(rig.fz_fy_coupling), float(rig.rocking_fz_N_per_Nm),
                               float(k), float(d), float(m), tick, self._t_rock, s0,
                               *tb.arrays(), self._par, bool(rig.complications),
                               self._rng_list, *records)
        append_events(records, count, [self.events[r] for r in tb.rows])
        self._steps += self.substeps
        self._rock[:, s0:self._steps, rows] = tick
        self.theta, self.omega, self.fz_act = theta, omega, fz_act
        self._torque, self._fy, self._fz = (tick[j, -1].copy() for j in (1, 2, 3))
        return self._reading()

    def observations(self) -> dict[str, np.ndarray]:
        tb = self.tb
        return {"extracted": tb.extracted.copy(), "gum_damage": tb.gum_damaged.copy(),
                "root_fracture": tb.root_fractured.copy(), "bone_fracture": ~tb.bone_intact}

    def leave(self, done: np.ndarray) -> None:
        """The robots where ``done`` release their tooth and retreat
        (:meth:`SimulatedRobot.finish`); the others stay in the arrays."""
        c = self.cfg
        tb = self.tb
        tb.write_back(self.teeth, done)
        for i in np.flatnonzero(done):
            r = self.rows[i]
            buf = TrajectoryBuffer()
            lift = c.lift_m if tb.extracted[i] else 0.0
            retreat(buf, self.t, float(self.theta[i]), lift, 0.0, c.retreat_s, c.dt_s)
            self._retreats[r] = buf
            self.end_steps[r] = self._steps
            self.end_ticks[r] = self._ticks
        keep = ~done
        self.tb = tb.select(keep)
        self.rngs = [g for g, k in zip(self.rngs, keep, strict=True) if k]
        self._rng_list = generators(self.rngs)
        self.rows = self.rows[keep]
        for name in ("theta", "omega", "ref", "has_fz", "fz_cmd", "fz_act", "glitch_until",
                     "_torque", "_fy", "_fz", "_h"):
            setattr(self, name, getattr(self, name)[keep])

    # ------------------------------------------------------------- helpers

    def _reading(self) -> dict[str, np.ndarray]:
        noise = self.rig.sensor.force_noise_N
        n = len(self.rows)
        r = np.zeros((n, 2))
        if noise > 0 and n:
            _sensor_noise(self._rng_list, float(noise), r)
        return {"t_s": self.t, "theta_rad": self.theta.copy(), "omega_rad_s": self.omega.copy(),
                "torque_Nm": self._torque, "fy_N": self._fy + r[:, 0], "fz_N": self._fz + r[:, 1]}

    def log(self, r: int) -> CommandLog:
        """The command log of robot ``r`` (its clipped commands included)."""
        k = self.end_ticks[r]
        return CommandLog(t_s=self._log_t[:k].tolist(), theta_ref_rad=self._log_ref[:k, r].tolist(),
                          fz_ref_N=self._log_fz[:k, r].tolist(), clipped=int(self.clipped[r]))

    def trajectory(self, r: int) -> Trajectory:
        """The internal trajectory of robot ``r`` (approach, rocking, retreat)."""
        a, back = self._approach, self._retreats[r]
        assert back is not None, "leave() first"
        s = self.end_steps[r]
        n = s
        parts = {
            "t": (a.t, self._t_rock[:s], back.t),
            "theta": (a.theta, self._rock[0, :s, r], back.theta),
            "torque": (a.torque, self._rock[1, :s, r], back.torque),
            "fy": (a.fy, self._rock[2, :s, r], back.fy),
            "fz": (a.fz, self._rock[3, :s, r], back.fz),
            "phase": (a.phase, np.full(n, ROCK), back.phase),
            "blend": (a.blend, np.ones(n), back.blend),
            "lift": (a.lift, np.zeros(n), back.lift),
            "shift_x": (a.shift_x, np.zeros(n), back.shift_x),
        }
        arrays = {k: np.concatenate([np.asarray(p, dtype=np.float64) for p in v])
                  for k, v in parts.items()}
        arrays["phase"] = arrays["phase"].astype(np.int8)
        return Trajectory(**arrays, truth={"rock_start_s": self.t0_rock})


@numba.njit(cache=True)
def _steps(substeps, t, dt, lag, theta, omega, fz_act, has_fz, glitch_until, fz_cmd, ref, h,
           coupling, rocking, k, d, m, tick, t_rock, s0, side, k0_l, damage_rate, gap_per_damage,
           bone_k, bone_fracture_T, glue_T, root_T, damage, tu_factor, bone_angle, bone_intact,
           bone_strength, glue_intact, loose, extracted, root_fractured, gum_damaged, pull_time,
           crack_offset, max_exc_l, max_exc_b, beyond_ultimate, excursion_peak, last_x,
           last_sign, par, complications, rngs, ev_t, ev_row, ev_code, ev_lingual, ev_value):
    """The ``substeps`` steps of one command tick of every robot (:meth:`SimulatedRobot.wait`):
    the force applied, the teeth's step (:func:`~toothpbd.world.rig_batch.step_rows`), the
    step's record and the joint's motion; the clock after them and the events recorded."""
    torque = np.empty(len(theta))
    n_ev = 0
    for i in range(substeps):
        _actual_fz(fz_act, has_fz, glitch_until, fz_cmd, t, lag)
        # an extracted tooth holds nothing (torque 0) and changes no more
        n_ev = step_rows(t, theta, fz_act, dt, side, k0_l, damage_rate, gap_per_damage, bone_k,
                         bone_fracture_T, glue_T, root_T, damage, tu_factor, bone_angle,
                         bone_intact, bone_strength, glue_intact, loose, extracted,
                         root_fractured, gum_damaged, pull_time, crack_offset, max_exc_l,
                         max_exc_b, beyond_ultimate, excursion_peak, last_x, last_sign, par,
                         complications, rngs, torque, ev_t, ev_row, ev_code, ev_lingual,
                         ev_value, n_ev)
        t_rock[s0 + i] = t
        _move(theta, omega, ref, torque, fz_act, h, extracted, coupling, rocking, k, d, m, dt,
              tick, i)
        t += dt
    return t, n_ev


@numba.njit(cache=True)
def _sensor_noise(rngs, noise, out):
    """Each robot's force-sensor noise on F_y and F_z, from its own generator (as
    ``normal(0, noise, size=2)``)."""
    for i in range(len(rngs)):
        v = rngs[i].normal(0.0, noise, size=2)
        out[i, 0], out[i, 1] = v[0], v[1]


@numba.njit(cache=True)
def _actual_fz(fz_act, has_fz, glitch_until, fz_cmd, t, lag):
    """The vertical force each robot applies this step (:meth:`SimulatedRobot.wait`): none
    without a command or during a command's glitch, else lagging the command."""
    for r in range(len(fz_act)):
        if not has_fz[r] or t < glitch_until[r]:
            fz_act[r] = 0.0
        else:
            fz_act[r] = fz_act[r] + (fz_cmd[r] - fz_act[r]) * lag


@numba.njit(cache=True)
def _move(theta, omega, ref, torque, fz_act, h, extracted, coupling, rocking, k, d, m, dt,
          tick, i):
    """One step of every robot after its tooth's (:meth:`SimulatedRobot.wait`): the
    contact forces, the step's record (``tick[:, i]``: θ, torque, F_y, F_z) and the
    compliant joint's motion."""
    for r in range(len(theta)):
        if extracted[r]:
            fy, fz = 0.0, 0.0
        else:
            fy = -torque[r] / h[r] + coupling * fz_act[r] + 0.0
            fz = fz_act[r] - rocking * abs(torque[r])
        tick[0, i, r], tick[1, i, r], tick[2, i, r], tick[3, i, r] = theta[r], torque[r], fy, fz
        acc = (k * (ref[r] - theta[r]) - d * omega[r] - torque[r]) / m
        omega[r] = omega[r] + acc * dt
        theta[r] = theta[r] + omega[r] * dt
