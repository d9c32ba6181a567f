"""The ultimate-strength detector in the loop (Sec 6-3-1): what the robot reads, every
sample at the detector's rate."""

from __future__ import annotations

import numpy as np

from toothpbd.learning.detector import FallDetector, FallState, fall_step, filter_coefficient
from toothpbd.simulation.state import Watch


def watch(det: FallDetector, w: Watch, theta: np.ndarray, tau: np.ndarray,
          watching: np.ndarray) -> None:
    """Read one sample of θ (rad) and τ_env (Nm), shape ``(n,)``, in place in ``w``.

    The signals pass the robot's causal filter of Eq (4-7) (ZOH, time constant
    ``det.filter_tau_s`` at ``det.rate_hz``: y[k] = a y[k−1] + (1 − a) x[k−1]), the
    filter the detector's training signals came through; then one step of the
    detector (:func:`~toothpbd.learning.detector.fall_step`) on the ``watching``
    trials (bool, ``(n,)``). A firing stays in ``w.fired`` until the decision
    level reads it.
    """
    a = filter_coefficient(det.filter_tau_s, det.rate_hz)
    w.th = a * w.th + (1.0 - a) * w.th_in
    w.tq = a * w.tq + (1.0 - a) * w.tq_in
    w.th_in = theta.copy()
    w.tq_in = tau.copy()
    st = FallState(w.history, w.peak, w.at_peak, w.probe_angle, w.probe_torque, w.stiffest,
                   w.plateau, w.count)
    fire = fall_step(det, st, w.th, w.tq, watching)
    (w.history, w.peak, w.at_peak, w.probe_angle, w.probe_torque, w.stiffest, w.plateau,
     w.count) = (st.history, st.peak, st.at_peak, st.probe_angle, st.probe_torque,
                 st.stiffest, st.plateau, st.count)
    w.fired = w.fired | fire
