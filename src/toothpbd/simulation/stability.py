"""Stability of the discrete closed loop of Ch 7-1 (impedance + outer integral controller)."""

from __future__ import annotations

import math

import numpy as np


def closed_loop_eigenvalues(s, env_stiffness: float) -> np.ndarray:
    """Eigenvalues of the discrete closed loop (impedance + outer integral controller,
    a linear tooth of ``env_stiffness``, symplectic Euler at ``dt_s``).

    State [θ, ω, I] with I the integral of the tracking error; reference 0.
    The outer controller sets the virtual position θ_v = K_ph e + K_vh ė + K_I I
    (Eq (7-2)); the impedance applies K_p (θ_v − θ) − K_v ω (Eq (7-1), unit mass).
    """
    dt, m = s.dt_s, s.mass
    kp = s.stiffness_Nm_per_rad
    kv = 2.0 * s.damping_ratio * math.sqrt(kp * m)
    # e = −θ, ė = −ω
    # a = (kp (θ_v − θ) − kv ω − k_env θ) / m, θ_v = −K_ph θ − K_vh ω + K_I I
    a_th = (-kp * s.k_ph - kp - env_stiffness) / m
    a_om = (-kp * s.k_vh - kv) / m
    a_i = kp * s.k_i / m
    # symplectic Euler: ω' = ω + a dt; θ' = θ + ω' dt; I' = I + (−θ) dt
    A = np.array([
        [1.0 + a_th * dt * dt, dt + a_om * dt * dt, a_i * dt * dt],
        [a_th * dt, 1.0 + a_om * dt, a_i * dt],
        [-dt, 0.0, 1.0],
    ])
    return np.linalg.eigvals(A)

