"""The simulated FCE robot: impedance step response, the App D force glitch, safety limits."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from conftest import CFG
from toothpbd.errors import ConfigError
from toothpbd.experiments.control_node import GRID, PolicyShapes, control_node
from toothpbd.experiments.hypothesis import check_policy
from toothpbd.world.rig import Tooth, sample_tooth
from toothpbd.world.robot import SimulatedRobot


class Spring:
    """A stand-in tooth: a linear spring (0 = no contact) that records the F_z it felt."""

    def __init__(self, k: float = 0.0) -> None:
        self.k = k
        self.fz: list[float] = []
        self.extracted = self.gum_damaged = self.root_fractured = False
        self.bone_intact = True

    def step(self, t, theta, fz_N, dt, rng):
        self.fz.append(fz_N)
        return self.k * theta

    def contact_wrench(self, torque, fz, fy):
        return -torque / 0.08, fz


def robot(**kw) -> SimulatedRobot:
    rig = replace(CFG.rig, sensor=replace(CFG.rig.sensor, force_noise_N=0.0))
    return SimulatedRobot(replace(CFG.robot, **kw), rig, np.random.default_rng(0))


def test_step_response_is_critically_damped_at_300_Nm_per_rad():
    """Free motion (no tooth) after a reference step: θ(t) = 1 − (1 + ω t) e^{−ω t}.

    Exactly the symplectic-Euler recursion of unit mass, k = 300, c = 2√k (as a
    matrix power), and within 5 % of the step of the continuous solution
    (ω Δt = 0.17)."""
    r = robot(max_velocity_rad_s=1e9, approach_s=0.01)
    r.reset(Spring())
    r.command(0.1, None)
    t, th = [], []
    for _ in range(15):
        reading = r.wait()
        t.append(reading.t_s - r.t0_rock)
        th.append(reading.theta_rad)
    w = math.sqrt(300.0)
    t = np.asarray(t)
    exact = 0.1 * (1 - (1 + w * t) * np.exp(-w * t))
    assert np.max(np.abs(np.asarray(th) - exact)) < 0.1 * 0.05
    dt, k, c = 0.01, 300.0, 2 * math.sqrt(300.0)
    A = np.array([[1 - k * dt * dt, dt - c * dt * dt], [-k * dt, 1 - c * dt]])
    b = np.array([k * dt * dt, k * dt]) * 0.1
    x, discrete = np.zeros(2), []
    for _ in range(15):
        for _ in range(10):
            x = A @ x + b
        discrete.append(x[0])
    np.testing.assert_allclose(th, discrete, rtol=0, atol=1e-12)
    assert max(th) <= 0.1 * 1.005  # no overshoot


def test_static_error_against_a_stiff_tooth_is_the_stiffness_ratio():
    r = robot(max_velocity_rad_s=1e9, approach_s=0.01)
    r.reset(Spring(k=30.0))
    r.command(0.2, None)
    for _ in range(40):
        reading = r.wait()
    assert reading.theta_rad == pytest.approx(0.2 * 300 / 330, rel=1e-3)


def test_every_new_force_command_first_switches_the_force_off():
    """App D: the overlay drops the force for fz_glitch_s on each new command."""
    for glitch in (0.03, 0.0):
        r = robot(fz_glitch_s=glitch, approach_s=0.01)
        tooth = Spring()
        r.reset(tooth)
        for i in range(60):
            r.command(0.0, -20.0 - 0.1 * (i % 2))   # a new value at every tick
            r.wait()
        fz = np.asarray(tooth.fz[200:])
        if glitch:
            assert fz.max() > -3.0            # switched off after each command
            assert -17.0 < fz.mean() < -4.0   # a nonzero mean well below the command
        else:
            assert np.all(fz < -19.0)


def test_the_robot_clips_and_counts_commands_beyond_its_limits():
    r = robot(approach_s=0.01)
    r.reset(Spring())
    r.command(1.0, 100.0)
    assert r.ref == pytest.approx(0.6 / 10.0)
    assert r.fz_cmd == 40.0
    assert r.log.clipped == 1


policies = st.builds(
    lambda **kw: replace(CFG.fce.policy, **kw),
    lingual_goal_rad=st.floats(0.1, 1.2), buccal_goal_rad=st.floats(0.1, 1.2),
    primitive_duration_s=st.floats(4.0, 8.0), dwell_s=st.floats(0.0, 1.5),
    max_primitives=st.integers(1, 3), half_goal_primitives=st.integers(0, 2),
    fz_mode=st.sampled_from(["periodic", "constant", "none"]),
    fz_trend_min_N=st.floats(-30.0, 0.0), fz_trend_max_N=st.floats(0.0, 25.0),
    fz_oscillation_N=st.floats(0.0, 10.0), fz_constant_N=st.floats(-40.0, 40.0))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(policy=policies, seed=st.integers(0, 1000))
def test_the_control_node_never_commands_beyond_the_limits(policy, seed):
    """Any policy that passes the checks runs without a single clipped command."""
    cfg = CFG.robot
    rig = CFG.rig
    try:
        check_policy(policy, cfg, rig, "fce.policy")
    except ConfigError:
        assume(False)   # the check rejects it before any trial: nothing to run
    rng = np.random.default_rng(seed)
    tooth = Tooth(sample_tooth("plastic", "molar", rig, rng), rig)
    r = SimulatedRobot(cfg, rig, rng)
    shapes = PolicyShapes("min_jerk", GRID**3 * (10 - 15 * GRID + 6 * GRID**2),
                          0.5 + 0.5 * np.sin(np.pi * GRID))
    control_node(r, tooth, policy, shapes, cfg)
    ref = np.asarray(r.log.theta_ref_rad)
    fz = np.asarray(r.log.fz_ref_N)
    assert r.log.clipped == 0
    assert np.all(np.abs(ref) <= cfg.max_angle_rad)
    assert np.all(np.abs(np.diff(ref)) <= cfg.max_velocity_rad_s / cfg.command_hz + 1e-12)
    assert np.all(np.abs(fz[np.isfinite(fz)]) <= cfg.max_fz_N)
