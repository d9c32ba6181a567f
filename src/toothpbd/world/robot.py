"""The robot of the Factor-Controlled Experiments: a protocol and a simulated backend.

The control node (:mod:`toothpbd.experiments.control_node`) talks to a robot through
:class:`RobotBackend` only (``docs/robot.md``): reset on a tooth, command an
angle reference and a vertical force at ``command_hz`` (10 Hz, Sec 7-2), read
the pose and the wrench, and ask the experimenter what they saw. A real
robot (a ROS 2 node driving a KUKA iiwa) implements the same five methods.

:class:`SimulatedRobot` is the KUKA of Sec 7-2 on the rig: a Cartesian
impedance about the tooth's rotation centre (300 Nm/rad, critically damped,
unit inertia) whose reference is held between commands, and the "constant
force overlay" of App D for F_z — which switches the current force off at once, for ``fz_glitch_s``,
every time it receives a new force command, then follows the command with a
first-order lag ``fz_lag_s``. It steps a :class:`~toothpbd.world.rig.Tooth`
with symplectic Euler at ``dt_s`` and keeps the internal trajectory, which
:func:`~toothpbd.world.recorder.record` turns into raw recordings exactly as it does
for a demonstration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from toothpbd.world.demonstrator import ROCK, Trajectory, TrajectoryBuffer, approach, retreat
from toothpbd.world.params import RigConfig, RobotConfig
from toothpbd.world.rig import Tooth


@dataclass(frozen=True)
class Reading:
    """What the control node reads at a command tick, in the calibrated tooth frame."""

    t_s: float
    theta_rad: float
    omega_rad_s: float
    torque_Nm: float
    fy_N: float
    fz_N: float


class RobotBackend(Protocol):
    """The robot as the control node sees it."""

    command_hz: float

    def reset(self, tooth: Tooth) -> Reading:
        """Approach and grip ``tooth``; return the first reading."""

    def command(self, theta_ref_rad: float, fz_N: float | None) -> None:
        """Set the angle reference (rad, + lingual) and the vertical force (N,
        + pulls up; ``None`` leaves the force overlay off)."""

    def wait(self) -> Reading:
        """Run until the next command tick; return the reading there."""

    def observations(self) -> dict[str, bool]:
        """What the experimenter sees: ``extracted``, ``gum_damage``,
        ``root_fracture``, ``bone_fracture``."""

    def finish(self) -> None:
        """Release the tooth and retreat."""


@dataclass
class CommandLog:
    """Every command the robot received, and every one it had to clip."""

    t_s: list = field(default_factory=list)
    theta_ref_rad: list = field(default_factory=list)
    fz_ref_N: list = field(default_factory=list)
    clipped: int = 0


class SimulatedRobot:
    """The FCE robot of Sec 7-2 acting on the rig (see the module docstring)."""

    def __init__(self, cfg: RobotConfig, rig: RigConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rig = rig
        self.rng = rng
        self.command_hz = cfg.command_hz
        self.substeps = max(1, round(1.0 / (cfg.command_hz * cfg.dt_s)))
        self.damping = 2.0 * cfg.damping_ratio * math.sqrt(cfg.stiffness_Nm_per_rad
                                                           * cfg.inertia)
        self.log = CommandLog()
        self._buf = TrajectoryBuffer()
        self.tooth: Tooth | None = None

    # ------------------------------------------------------------ protocol

    def reset(self, tooth: Tooth) -> Reading:
        c = self.cfg
        self.tooth = tooth
        self.log = CommandLog()
        self._buf = TrajectoryBuffer()
        self.t = 0.0
        self.theta = 0.0
        self.omega = 0.0
        self.ref = 0.0
        self.fz_cmd: float | None = None
        self.fz_act = 0.0
        self.glitch_until = -1.0
        self._torque = 0.0
        self._fy = 0.0
        self._fz = 0.0
        self.t = approach(self._buf, self.t, c.approach_s, c.dt_s)
        self.t0_rock = self.t
        return self._reading()

    def command(self, theta_ref_rad: float, fz_N: float | None) -> None:
        c = self.cfg
        ref = float(theta_ref_rad)
        # Last line of safety: the robot itself never goes beyond its limits.
        step = c.max_velocity_rad_s / c.command_hz
        bounded = min(c.max_angle_rad, max(-c.max_angle_rad,
                                           min(self.ref + step, max(self.ref - step, ref))))
        if fz_N is not None:
            f = min(c.max_fz_N, max(-c.max_fz_N, float(fz_N)))
        if bounded != ref or (fz_N is not None and f != fz_N):
            self.log.clipped += 1
        self.ref = bounded
        if fz_N is None:
            self.fz_cmd = None
        else:
            if self.fz_cmd is None or f != self.fz_cmd:
                # App D: a new force command first switches the current force off.
                self.glitch_until = self.t + c.fz_glitch_s
            self.fz_cmd = f
        self.log.t_s.append(self.t)
        self.log.theta_ref_rad.append(self.ref)
        self.log.fz_ref_N.append(np.nan if fz_N is None else self.fz_cmd)

    def wait(self) -> Reading:
        c = self.cfg
        tooth = self.tooth
        assert tooth is not None, "reset() first"
        dt, k, d, m = c.dt_s, c.stiffness_Nm_per_rad, self.damping, c.inertia
        lag = dt / max(c.fz_lag_s, dt)
        rng = self.rng
        add = self._buf.add
        for _ in range(self.substeps):
            if self.fz_cmd is None or self.t < self.glitch_until:
                self.fz_act = 0.0                     # switched off at once
            else:
                self.fz_act += (self.fz_cmd - self.fz_act) * lag
            torque = tooth.step(self.t, self.theta, self.fz_act, dt, rng)
            fy, fz = tooth.contact_wrench(torque, self.fz_act, 0.0)
            add(self.t, self.theta, torque, fy, fz, ROCK, 1.0, 0.0, 0.0)
            acc = (k * (self.ref - self.theta) - d * self.omega - torque) / m
            self.omega += acc * dt
            self.theta += self.omega * dt
            self.t += dt
            self._torque, self._fy, self._fz = torque, fy, fz
        return self._reading()

    def observations(self) -> dict[str, bool]:
        tooth = self.tooth
        assert tooth is not None, "reset() first"
        return {"extracted": tooth.extracted, "gum_damage": tooth.gum_damaged,
                "root_fracture": tooth.root_fractured, "bone_fracture": not tooth.bone_intact}

    def finish(self) -> None:
        c = self.cfg
        tooth = self.tooth
        assert tooth is not None, "reset() first"
        lift = c.lift_m if tooth.extracted else 0.0
        self.t = retreat(self._buf, self.t, self.theta, lift, 0.0, c.retreat_s, c.dt_s)

    # ------------------------------------------------------------- helpers

    def _reading(self) -> Reading:
        noise = self.rig.sensor.force_noise_N
        r = self.rng.normal(0.0, noise, size=2) if noise > 0 else (0.0, 0.0)
        return Reading(self.t, self.theta, self.omega, self._torque,
                       self._fy + float(r[0]), self._fz + float(r[1]))

    def trajectory(self) -> Trajectory:
        """The internal trajectory so far, for :func:`toothpbd.world.recorder.record`."""
        return self._buf.trajectory({"rock_start_s": self.t0_rock})
