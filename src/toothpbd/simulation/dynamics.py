"""Dynamic level (Sec 7-1-4): the tooth's angle under the robot's and its own torque."""

from __future__ import annotations

import numpy as np

from toothpbd.simulation.state import Motion


def integrate(motion: Motion, tau_robot: np.ndarray, dt: float) -> None:
    """One symplectic Euler step, Eq (7-3)–(7-5), in place.

    a = (τ_robot − τ_env) / I, ω ← ω + a Δt, θ ← θ + ω Δt (the new velocity moves
    the angle). ``motion.move`` is 1/I (unit inertia) for running trials and 0 for
    stopped ones, which stay where they are.

    Parameters
    ----------
    motion : Motion
        θ (rad), ω (rad/s), τ_env (Nm); θ and ω are updated.
    tau_robot : numpy.ndarray
        The controller's torque, Nm, shape ``(n,)``.
    dt : float
        Δt, s.
    """
    motion.omega = motion.omega + (tau_robot - motion.tau_env) * motion.move * dt
    motion.theta = motion.theta + motion.omega * dt
