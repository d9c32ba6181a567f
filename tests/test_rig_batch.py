"""The compiled batch step of the rig teeth against the scalar :meth:`Tooth.step`, step by step:
the same torques, states and events, bit for bit, on teeth driven through every
mechanism (tearing, cracks, bone, glue, gum damage, root fracture, loosening, extraction),
with cracks and complications on or off, and rows leaving the batch half-way as a robot's
do when its run ends."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import CFG
from toothpbd.world.rig import Tooth, sample_tooth
from toothpbd.world.rig_batch import TeethBatch, step_teeth

STATE = ("damage", "bone_angle_rad", "bone_intact", "bone_strength", "glue_intact", "loose",
         "extracted", "root_fractured", "gum_damaged", "pull_time_s", "crack_offset_Nm",
         "_beyond_ultimate", "_excursion_peak", "_last_x", "_last_theta_sign")


def _teeth(rig, n: int, seed: int) -> list:
    """``n`` sampled teeth of both jaws (even: pig, odd: plastic), some made to loosen
    fast, to break a root or the bone early, plastic ones to hold no glue or to meet a
    bone (as the robustness maps make them), so that every mechanism acts within a short
    run."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        jaw = ("pig", "plastic")[i % 2]
        p = sample_tooth(jaw, "molar", rig, rng)
        if i % 5 == 1:
            p = replace(p, damage_rate=p.damage_rate * 40.0)
        if i % 7 == 2:
            p = replace(p, root_fracture_torque_Nm=0.4)
        if i % 6 == 2:
            p = replace(p, bone_fracture_torque_Nm=0.2)
        if i % 4 == 1:
            p = replace(p, glue_torque_Nm=0.0)
        if i % 4 == 3:
            p = replace(p, bone_stiffness_Nm_per_rad=30.0)
        out.append(p)
    return out


def _drive(n: int, steps: int, dt: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Angles rocking lingual and buccal with growing, per-tooth amplitudes, some beyond
    the gum's angle (noise on top, so the excursions move back and forth), and vertical
    forces held for blocks of 1.5 s, pulling or pressing or none."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * dt
    amp = rng.uniform(0.1, 1.1, n)[:, None] * (0.2 + t / t[-1])[None, :]
    freq = rng.uniform(0.2, 0.6, n)[:, None]
    theta = amp * np.sin(2.0 * math.pi * freq * t[None, :]) + rng.normal(0.0, 2e-3, (n, steps))
    block = (t / 1.5).astype(int)
    levels = rng.choice([0.0, -5.0, 20.0, 40.0], size=(n, block[-1] + 1))
    return theta, levels[:, block]


@pytest.mark.parametrize("cracks, complications", [(True, True), (False, True), (True, False)])
def test_the_batch_step_is_the_scalar_step_bit_for_bit(cracks, complications):
    rig = replace(CFG.rig, complications=complications,
                  crack_rate_per_s=CFG.rig.crack_rate_per_s * 20.0 if cracks else 0.0)
    n, steps, dt = 23, 6000, 0.002
    params = _teeth(rig, n, 3)
    theta, fz = _drive(n, steps, dt, 4)
    scalar = [Tooth(p, rig) for p in params]
    batched = [Tooth(p, rig) for p in params]
    b = TeethBatch.of(batched)
    rng_s = [np.random.default_rng([9, i]) for i in range(n)]
    rng_b = [np.random.default_rng([9, i]) for i in range(n)]
    rows = np.arange(n)                  # the tooth of each row still in the batch
    for s in range(steps):
        t = s * dt
        if s == steps // 2:              # some robots leave, as BatchedRobot.leave does
            keep = rows % 3 != 1
            b.write_back(batched, ~keep)
            b, rows = b.select(keep), rows[keep]
            assert b.side.flags["C_CONTIGUOUS"]
        want = np.array([scalar[i].step(t, float(theta[i, s]), float(fz[i, s]), dt, rng_s[i])
                         for i in rows])
        got = step_teeth(b, rig, t, theta[rows, s], fz[rows, s], dt,
                         [rng_b[i] for i in rows], [batched[i].events for i in rows])
        assert got.view(np.int64).tolist() == want.view(np.int64).tolist(), f"step {s}"
    b.write_back(batched)
    kinds = set()
    for one, other in zip(scalar, batched, strict=True):
        for name in STATE:
            a, c = getattr(one, name), getattr(other, name)
            assert type(a)(c) == a and math.copysign(1.0, float(a)) == math.copysign(
                1.0, float(c)), name
        assert one.max_excursion == other.max_excursion
        assert [(e.t_s, e.kind, e.side, e.value) for e in one.events] == \
            [(e.t_s, e.kind, e.side, e.value) for e in other.events]
        kinds |= {e.kind for e in one.events}
    # the run exercises what it claims to, and only that
    expected = ({"ultimate_strength", "glue_break", "loose", "extracted"}
                | ({"crack"} if cracks else set())
                | ({"bone_fracture", "gum_damage", "root_fracture"} if complications else set()))
    assert kinds == expected, kinds ^ expected
    assert sum(t.extracted for t in scalar) not in (0, n)
    for g, h in zip(rng_s, rng_b, strict=True):     # the same draws, no more, no fewer
        assert g.bit_generator.state == h.bit_generator.state


def test_a_batch_of_no_robots_steps_its_clock():
    from toothpbd.world.robot_batch import BatchedRobot

    cfg = CFG
    robot = BatchedRobot(cfg.robot, cfg.rig, [], 10)
    robot.reset([])
    t0 = robot.t
    robot.command(np.zeros(0), np.zeros(0), np.zeros(0, bool))
    reading = robot.wait()
    assert len(reading["theta_rad"]) == 0
    assert robot.t == pytest.approx(t0 + robot.substeps * cfg.robot.dt_s)
    assert len(step_teeth(TeethBatch.of([]), cfg.rig, 0.0, np.zeros(0), np.zeros(0), 1e-3,
                          [], [])) == 0
