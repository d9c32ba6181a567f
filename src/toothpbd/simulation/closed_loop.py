"""The closed-loop simulation of Ch 7-1: decision, controller, environment, dynamics.

Runs on the *learned* models only (never on the rig), N trials in lock-step as
arrays with per-trial state machines (masks, no Python branching per trial).
One step of :func:`simulate` runs the levels of Fig 7-1 in turn:

- **Decision level** (Fig 7-2, :mod:`toothpbd.simulation.decision`), at
  ``decision_hz``: reference and F_z of the current primitive, its end (goal
  held, or the ultimate-strength detector, which reads θ and τ_env through the
  robot's causal filter at its own rate, :mod:`toothpbd.simulation.detector`),
  the next goal by the phases of Sec 6-3-1.
- **Controller level** (Eq (7-1), (7-2), :mod:`toothpbd.simulation.controller`):
  impedance with unit mass, stiffness 200 Nm/rad and damping ratio 0.7; the outer
  controller sets the virtual position θ_v = r + K_ph e + K_vh ė + K_I Σe Δt.
- **Environment level** (Fig 7-4, :mod:`toothpbd.simulation.environment`): the
  hard bone during the first lingual pushes (pig jaws), then the learned reaction
  shape of the side θ is on, rescaled to the current slope and maximum torque of
  that side; the switching rules of Sec 5-2-2 at the start of every lingual
  primitive after a movement into the plastic region; removal below the learned
  slope.
- **Dynamics** (Eq (7-3)–(7-5), :mod:`toothpbd.simulation.dynamics`): unit
  inertia, symplectic Euler, Δt = 0.01 s.

The per-trial state is a struct of arrays (:mod:`toothpbd.simulation.state`);
the settings are ``simulate:`` in ``conf/config.yaml`` (``docs/simulate.md``).
"""

from __future__ import annotations

import numpy as np

from toothpbd.simulation.controller import Gains, robot_torque
from toothpbd.simulation.decision import Decision, decide, first_primitives, observe
from toothpbd.simulation.dynamics import integrate
from toothpbd.simulation.environment import (
    Environment,
    apply_switching_rules,
    beyond_range,
    initial_tooth,
    react,
)
from toothpbd.simulation.models import (
    GRID,
    SIGNED_GRID,
    Models,
    SideTables,
    bone_pushes,
    side_tables,
)
from toothpbd.simulation.params import SimulateConfig
from toothpbd.simulation.state import (
    STOP_DIVERGED,
    STOP_REASONS,
    STOP_REMOVED,
    STOP_RUNNING,
    STOP_TIME,
    Motion,
    Outcome,
    Recorder,
    Result,
    Trials,
    Watch,
)

__all__ = ["GRID", "SIGNED_GRID", "STOP_DIVERGED", "STOP_REASONS", "STOP_REMOVED",
           "STOP_RUNNING", "STOP_TIME", "Models", "Result", "SideTables",
           "apply_switching_rules", "beyond_range", "bone_pushes", "side_tables", "simulate"]


def stop_trials(trials: Trials, gone: np.ndarray, t: float, cfg: SimulateConfig) -> None:
    """Stop the removed trials (``gone``) and those that diverged, at time ``t`` (s).

    Divergence (checked at the decision rate): θ or ω not finite, or beyond
    ``max_abs_theta_rad`` / ``max_abs_omega_rad_s``. Stopped trials stay where
    they are. Then the tracking error (r − θ)² of the running trials is added up
    at the decision rate.
    """
    out, m = trials.out, trials.motion
    out.stop = np.where(gone, STOP_REMOVED, out.stop)
    out.stop_t = np.where(gone, t, out.stop_t)
    bad = out.active & ~gone & ~(np.isfinite(m.theta) & np.isfinite(m.omega)
                                 & (np.abs(m.theta) <= cfg.max_abs_theta_rad)
                                 & (np.abs(m.omega) <= cfg.max_abs_omega_rad_s))
    out.stop = np.where(bad, STOP_DIVERGED, out.stop)
    out.stop_t = np.where(bad, t, out.stop_t)
    out.active = out.active & ~gone & ~bad
    m.omega = np.where(out.active, m.omega, 0.0)
    m.move = out.active.astype(np.float64) / cfg.mass
    out.sq = out.sq + np.where(out.active, (trials.plan.ref - m.theta) ** 2, 0.0)
    out.cnt = out.cnt + out.active


def compact(trials: Trials, record: Recorder, keep: int, at_least: int, fraction: float
            ) -> Trials:
    """Drop finished trials from the arrays once at least ``at_least`` of them, and
    ``fraction`` of the rows, are done (their outcomes go to ``record``); the first
    ``keep`` trials, whose trajectories are kept, stay."""
    idle = ~trials.out.active & (trials.ids >= keep)
    n_idle = int(idle.sum())
    if n_idle >= at_least and n_idle >= fraction * len(trials.ids):
        record.store(trials, idle)
        return trials.select(~idle)
    return trials


def _bar(steps: int, progress: bool, jaw: str):
    """A progress bar over the time steps (None without ``progress``)."""
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=steps, desc=f"simulate {jaw}", unit="step", mininterval=1.0)


def _finish(bar, steps: int, k: int, dt: float) -> None:
    """Complete the bar: the loop stops early once every trial has ended."""
    if bar is None:
        return
    if k + 1 < steps:
        bar.set_postfix_str(f"every trial ended at t = {k * dt:.1f} s", refresh=False)
    bar.update(steps - bar.n)
    bar.close()


def simulate(models: Models, cfg: SimulateConfig, slope_scale: np.ndarray,
             keep: int | None = None, progress: bool = False,
             compact_min: int | None = None) -> Result:
    """Run ``len(slope_scale)`` trials in lock-step.

    Parameters
    ----------
    models : Models
        The learned models of one jaw.
    cfg : SimulateConfig
    slope_scale : numpy.ndarray
        Factor on each trial's initial slopes (model perturbation), shape ``(n,)``.
    keep : int, optional
        Trials whose trajectories are kept (the first ones); default
        ``min(cfg.trace_trials, n)``.
    progress : bool
        Show a progress bar.
    compact_min : int, optional
        Finished trials are compacted out of the arrays once at least this many
        (default ``cfg.compact_min_trials``), and ``cfg.compact_idle_fraction`` of
        those still in the arrays, are done; outcomes are the same either way.

    Returns
    -------
    Result
        Per-trial outcomes, shape ``(n,)``; traces ``(decisions, keep)``.
    """
    n = len(slope_scale)
    keep = min(cfg.trace_trials, n) if keep is None else keep
    at_least = cfg.compact_min_trials if compact_min is None else compact_min
    d = Decision.of(models, cfg)
    env = Environment.of(models, cfg)
    gains = Gains.of(cfg)
    clock = d.clock
    trials = Trials(motion=Motion.at_rest(n, cfg.mass), plan=first_primitives(d, n),
                    tooth=initial_tooth(env, slope_scale), out=Outcome.start(n, cfg.duration_s),
                    window=Watch.empty(d.det, n),
                    ids=np.arange(n))
    record = Recorder(trials, keep)
    bone_any = bool(trials.tooth.bone.any())
    bar = _bar(clock.steps, progress, models.jaw)
    k = 0
    for k in range(clock.steps):
        if bar is not None and k % 1000 == 0:
            bar.update(k - bar.n)
        t = k * clock.dt
        if d.det is not None and k % clock.every_det == 0:
            observe(d, trials)
        if k % clock.every == 0:
            sw, gone = decide(d, env, trials, k)
            record.switches(trials, sw)
            stop_trials(trials, gone, t, cfg)
            record.trace(t, trials)
            if not trials.out.active.any():
                break
            trials = compact(trials, record, keep, at_least, cfg.compact_idle_fraction)
            bone_any = bool(trials.tooth.bone.any())
        tau_robot = robot_torque(trials.motion, trials.plan.ref, gains, clock.dt)
        react(env, trials.motion, trials.tooth, trials.out, t, bone_any)
        integrate(trials.motion, tau_robot, clock.dt)
    _finish(bar, clock.steps, k, clock.dt)
    trials.out.stop = np.where(trials.out.active, STOP_TIME, trials.out.stop)
    record.store(trials)
    return record.result()
