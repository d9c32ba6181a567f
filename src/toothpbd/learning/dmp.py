"""Discrete Dynamic Movement Primitives (Sec 2-3-1, App C-1), the Sec 6-2 baseline.

Canonical system    τ ẋ = −α_x x                                   Eq (2-1)
transformation      τ ż = α_z (β_z (g − y) − z) + f,  τ ẏ = z       Eq (2-2), (2-3)
forcing term        f(x) = Σ ψ_i(x) w_i / Σ ψ_i(x) · x (g − y₀),
                    ψ_i = exp(−h_i (x − c_i)²)                       Eq (2-4), (2-5)

Learning by locally weighted regression (Eq (C-1)–(C-3)):
f_target = τ² ÿ − α_z (β_z (g − y) − τ ẏ), w_i = sᵀΓ_i f / sᵀΓ_i s with
s = x (g − y₀). β_z = α_z / 4 makes the transformation system critically
damped; τ defaults to 1.05 × the demonstration's duration (App C-1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DMP:
    """A learned one-dimensional discrete DMP."""

    weights: np.ndarray
    centres: np.ndarray
    widths: np.ndarray
    alpha_x: float
    alpha_z: float
    beta_z: float
    tau: float
    y0: float
    goal: float

    def basis(self, x: np.ndarray) -> np.ndarray:
        """ψ_i(x), shape (n, N)."""
        x = np.asarray(x, dtype=np.float64)
        return np.exp(-self.widths * (x[:, None] - self.centres) ** 2)

    def forcing(self, x: np.ndarray, y0: float | None = None, goal: float | None = None
                ) -> np.ndarray:
        """f(x) of Eq (2-5)."""
        y0 = self.y0 if y0 is None else y0
        goal = self.goal if goal is None else goal
        psi = self.basis(x)
        return psi @ self.weights / psi.sum(axis=1) * x * (goal - y0)

    def rollout(self, duration_s: float, dt: float, y0: float | None = None,
                goal: float | None = None, tau: float | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Integrate the DMP (explicit Euler at ``dt``); return t, y, ẏ, ÿ."""
        y0 = self.y0 if y0 is None else y0
        goal = self.goal if goal is None else goal
        tau = self.tau if tau is None else tau
        n = round(duration_s / dt) + 1
        t = np.arange(n) * dt
        # the canonical system is integrated with the same Euler steps, so the
        # forcing term is known for every step before the loop
        x = (1.0 - self.alpha_x / tau * dt) ** np.arange(n)
        f = self.forcing(x, y0, goal).tolist()
        y = np.empty(n)
        yd = np.empty(n)
        ydd = np.empty(n)
        z, yy = 0.0, y0
        az, bz = self.alpha_z, self.beta_z
        for k in range(n):
            zd = (az * (bz * (goal - yy) - z) + f[k]) / tau
            y[k], yd[k], ydd[k] = yy, z / tau, zd / tau
            yy += z / tau * dt
            z += zd * dt
        return t, y, yd, ydd


def fit_dmp(t: np.ndarray, y: np.ndarray, n_basis: int = 10, alpha_z: float = 25.0,
            alpha_x: float = 4.0, tau_factor: float = 1.05) -> DMP:
    """Learn a DMP from one demonstration by LWR (Eq (C-1)–(C-3)).

    Velocity and acceleration are the finite differences of Sec 4-1 (central).
    Basis centres are spaced evenly in time along the canonical system, widths
    from the spacing of neighbouring centres.
    """
    t = np.asarray(t, dtype=np.float64) - t[0]
    y = np.asarray(y, dtype=np.float64)
    tau = tau_factor * t[-1]
    beta_z = alpha_z / 4.0
    yd = np.gradient(y, t)
    ydd = np.gradient(yd, t)
    y0, goal = float(y[0]), float(y[-1])
    x = np.exp(-alpha_x * t / tau)
    centres = np.exp(-alpha_x * np.linspace(0.0, 1.0, n_basis))
    d = np.abs(np.diff(centres))
    widths = 1.0 / np.concatenate([d, d[-1:]]) ** 2
    f_target = tau**2 * ydd - alpha_z * (beta_z * (goal - y) - tau * yd)   # Eq (C-1)
    s = x * (goal - y0)
    psi = np.exp(-widths * (x[:, None] - centres) ** 2)
    num = (psi * (s * f_target)[:, None]).sum(axis=0)                       # sᵀ Γ_i f
    den = (psi * (s * s)[:, None]).sum(axis=0)                              # sᵀ Γ_i s
    weights = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)     # Eq (C-3)
    return DMP(weights, centres, widths, alpha_x, alpha_z, beta_z, tau, y0, goal)


def overshoot(y: np.ndarray, y0: float, goal: float) -> float:
    """Largest excursion beyond the goal, as a fraction of the movement |g − y₀|."""
    span = goal - y0
    if span == 0:
        return 0.0
    return float(max(0.0, np.max((np.asarray(y) - goal) / span)))
