"""Controller level (Sec 7-1-2): the robot's impedance and the outer integral controller."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toothpbd.simulation.params import SimulateConfig
from toothpbd.simulation.state import Motion


@dataclass(frozen=True)
class Gains:
    """Impedance stiffness ``kp`` (Nm/rad) and damping ``kv`` (Nm s/rad) of Eq (7-1);
    outer-controller gains ``k_ph``, ``k_vh``, ``k_i`` (1/s) of Eq (7-2)."""

    kp: float
    kv: float
    k_ph: float
    k_vh: float
    k_i: float

    @classmethod
    def of(cls, cfg: SimulateConfig) -> Gains:
        """Damping 2ζ√(k m), the usual critical damping (Eq (5-1) as printed is not)."""
        kp = cfg.stiffness_Nm_per_rad
        kv = 2.0 * cfg.damping_ratio * np.sqrt(kp * cfg.mass)
        return cls(kp, kv, cfg.k_ph, cfg.k_vh, cfg.k_i)


def robot_torque(motion: Motion, ref: np.ndarray, gains: Gains, dt: float) -> np.ndarray:
    """The robot's torque on the tooth, Nm, shape ``(n,)``; advances Σ e Δt.

    The outer controller (Eq (7-2)) sets the virtual position
    θ_v = r + K_ph e + K_vh ė + K_I Σ e Δt with e = r − θ and ė = −ω (the reference
    is held between decisions); the impedance (Eq (7-1), unit desired mass)
    pulls towards it: τ = k_p (θ_v − θ) − k_v ω.

    Parameters
    ----------
    motion : Motion
        θ (rad), ω (rad/s); ``motion.integral`` (rad s) is updated in place.
    ref : numpy.ndarray
        Reference r, rad, shape ``(n,)``.
    gains : Gains
    dt : float
        Integration step, s.
    """
    e = ref - motion.theta
    motion.integral = motion.integral + e * dt
    g = gains
    return (g.kp * (ref + g.k_ph * e - g.k_vh * motion.omega + g.k_i * motion.integral
                    - motion.theta) - g.kv * motion.omega)
