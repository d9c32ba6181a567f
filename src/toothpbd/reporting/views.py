"""Tooth-frame view of a recorded demonstration, for figures and realism checks.

Reads one demonstration of a generated dataset, validates and aligns it,
expresses it in the tooth frame (Eq (4-4)/(4-5)), fits the rotation centre
(App B) and transports the torque there. The rocking window and the primitive
boundaries come from the truth sidecar, so this is for the rig's own figures
and tests, not for the analysis of recordings (``transform`` finds those
itself).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from toothpbd.analysis.frames import fit_circle, rocking_angles, to_tooth_frame, transport_torque
from toothpbd.data.alignment import align_streams
from toothpbd.data.ingest import max_interval
from toothpbd.data.params import AlignConfig, RepairConfig, ValidationConfig
from toothpbd.data.recording import load_truth
from toothpbd.data.validation import validate_demo


@dataclass(frozen=True)
class DemoView:
    """Tooth-frame variables of one demonstration over its rocking window.

    Arrays have shape (n,) except ``position`` (n, 3); ``t`` is the pose clock.
    """

    demo_id: str
    jaw: str
    truth: dict
    t: np.ndarray
    position: np.ndarray
    ox: np.ndarray
    fy: np.ndarray
    fz: np.ndarray
    tx: np.ndarray
    centre: np.ndarray
    radius: float
    t_all: np.ndarray
    position_all: np.ndarray

    def __getitem__(self, key: str):
        """Columns by name (``ox``, ``py``, ``pz``, ``fy``, ``fz``, ``tx``, ``t``, ...)."""
        if key == "py":
            return self.position[:, 1]
        if key == "pz":
            return self.position[:, 2]
        return getattr(self, key)

    def primitive_mask(self, primitive: dict, until: str = "t_goal_s") -> np.ndarray:
        """Samples of one truth primitive, from its start to its goal (or ``t_end_s``)."""
        end = primitive[until] if primitive[until] is not None else primitive["t_end_s"]
        return (self.t >= primitive["t_start_s"]) & (self.t <= end)


def view_demo(demo_dir: str | Path, validation: ValidationConfig, repair: RepairConfig,
              align: AlignConfig, topics: dict[str, str]) -> DemoView:
    """Build the :class:`DemoView` of ``data/raw/<dataset>/<demo_id>/``, checked and
    aligned with the same settings as the ``transform`` stage."""
    demo_dir = Path(demo_dir)
    vd = validate_demo(demo_dir, validation, repair, topics)
    truth = load_truth(demo_dir.parent, demo_dir.name)
    interval = max_interval(align, validation, vd.setup.rates_hz["wrench"])
    s, _ = align_streams(vd.pose, vd.wrench, vd.setup.clock_offset_s, interval)
    tf = to_tooth_frame(s, vd.setup)
    t = s["t_s"].to_numpy()
    d = truth["demonstrator"]
    rock = (t > d["rock_start_s"]) & (t < d["rock_end_s"])
    idx = np.flatnonzero(rock)
    centre, radius = fit_circle(tf.position[rock, 1], tf.position[rock, 2])
    ox = rocking_angles(tf.rotation[idx], tf.rotation[idx[0]])[:, 0]
    tq = transport_torque(tf.torque[rock], tf.force[rock], np.array([0.0, *centre]))
    return DemoView(demo_dir.name, vd.setup.jaw, truth, t[rock], tf.position[rock], ox,
                    tf.force[rock, 1], tf.force[rock, 2], tq[:, 0], centre, radius,
                    t, tf.position)
