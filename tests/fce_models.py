"""A small learned policy for FCE runs in tests (the ``models_dir`` fixture of ``conftest.py``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from toothpbd.learning.gmr import fit_gmm, save_gmm
from toothpbd.learning.policy import PolicyModel


def write_policy(out: Path) -> Path:
    """A pig-jaw buccal policy learned from minimum-jerk primitives with a periodic F_z,
    written as ``out/policy_pig_buccal``; returns ``out``."""
    rng = np.random.default_rng(0)
    t = np.tile(np.linspace(0, 1, 100), 10)
    angle = t**3 * (10 - 15 * t + 6 * t * t) + rng.normal(0, 0.01, t.size)
    fz = 0.5 + 0.5 * np.sin(np.pi * t) + rng.normal(0, 0.02, t.size)
    gmm, _ = fit_gmm(np.column_stack([t, angle, fz]), 4, 0)
    model = PolicyModel("pig", "buccal", gmm, -0.25, 0.0, 4.0, -30.0, 10.0, 10)
    save_gmm(model.gmm, out / "policy_pig_buccal", model.meta())
    return out
