"""The state of N trials as a struct of arrays, and the record of their outcomes.

Every per-trial quantity is an array whose last axis is the trial (shape ``(n,)``,
the detector's history ``(m, n)``), grouped by the level of Ch 7-1 that owns it:
:class:`Motion` (dynamics and controller), :class:`Plan` (decision level),
:class:`Tooth` (environment level) and :class:`Outcome` (what a trial reports).
:meth:`Batch.select` keeps a subset of trials in all of them at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Self

import numpy as np

from toothpbd.learning.detector import FallDetector, FallState
from toothpbd.simulation.params import SimulateConfig

STOP_RUNNING, STOP_REMOVED, STOP_TIME, STOP_DIVERGED = 0, 1, 2, 3
STOP_REASONS = {STOP_RUNNING: "running", STOP_REMOVED: "removed", STOP_TIME: "time limit",
                STOP_DIVERGED: "diverged"}
TRACES = ("t", "theta", "ref", "torque", "fz", "side", "fired", "slope")


@dataclass(frozen=True)
class Clock:
    """Step counts of the loop: integration at ``dt``, decisions every ``every`` steps.

    Attributes
    ----------
    dt : float
        Integration step Δt, s (Eq (7-4), (7-5)).
    every : int
        Integration steps per decision (``1 / (decision_hz Δt)``).
    dt_dec : float
        Decision period, s.
    steps : int
        Integration steps of ``duration_s``.
    every_det : int
        Integration steps per sample the detector reads: its rate
        ``FallDetector.rate_hz``, else the decision rate.
    """

    dt: float
    every: int
    dt_dec: float
    steps: int
    every_det: int

    @classmethod
    def of(cls, cfg: SimulateConfig, det: FallDetector | None) -> Clock:
        dt = cfg.dt_s
        every = round(1.0 / (cfg.decision_hz * dt))
        every_det = (max(1, round(1.0 / (det.rate_hz * dt))) if det is not None and det.rate_hz > 0
                     else every)
        return cls(dt, every, every * dt, round(cfg.duration_s / dt), every_det)


class Batch:
    """Arrays of trials (trial on the last axis), nested batches and scalars."""

    __slots__ = ()

    def select(self, mask: np.ndarray) -> Self:
        """The trials where ``mask`` (shape ``(n,)``, bool) holds, as copies; scalars kept."""
        def part(v):
            if isinstance(v, Batch):
                return v.select(mask)
            return v[..., mask] if isinstance(v, np.ndarray) else v
        return replace(self, **{f.name: part(getattr(self, f.name)) for f in fields(self)})

    def put(self, rows: np.ndarray, part: Self) -> None:
        """Write the trials of ``part`` into rows ``rows`` (integer, shape ``(len(part),)``)."""
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, Batch):
                v.put(rows, getattr(part, f.name))
            elif isinstance(v, np.ndarray):
                v[..., rows] = getattr(part, f.name)


@dataclass(slots=True)
class Motion(Batch):
    """Angle θ (rad), velocity ω (rad/s), the outer controller's Σ e Δt (rad s), the
    tooth's torque τ_env (Nm) and ``move`` = 1/inertia while running, 0 once stopped."""

    theta: np.ndarray
    omega: np.ndarray
    integral: np.ndarray
    tau_env: np.ndarray
    move: np.ndarray

    @classmethod
    def at_rest(cls, n: int, mass: float) -> Motion:
        return cls(theta=np.zeros(n), omega=np.zeros(n), integral=np.zeros(n),
                   tau_env=np.zeros(n), move=np.ones(n) / mass)


@dataclass(slots=True)
class Plan(Batch):
    """The decision level's primitive of every trial (Fig 7-2).

    ``ref`` (rad) and ``fz`` (N): the commands held between decisions; ``side``:
    +1 lingual, −1 buccal; ``start``, ``goal`` (rad); ``k_start``: step at which
    the primitive began; ``dwell`` (s) at the goal; ``phase`` of the lingual goals
    (1, 2, 3; Sec 6-3-1); ``n_prim``: primitives so far; ``n_lingual``: lingual
    primitives so far.
    """

    ref: np.ndarray
    fz: np.ndarray
    side: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    k_start: np.ndarray
    dwell: np.ndarray
    phase: np.ndarray
    n_prim: np.ndarray
    n_lingual: np.ndarray


@dataclass(slots=True)
class Tooth(Batch):
    """The learned tooth of every trial (Sec 5-2).

    Slopes (Nm/rad) and maximum torques (Nm) of the lingual (``_l``) and buccal
    (``_b``) models, the initial lingual slope ``slope_l0``, the reciprocal of each
    side's range (1/rad) that maps θ onto the reaction's shape, ``plastic_entry``
    (the current movement went beyond ``plastic_onset`` of the range) and
    ``bone`` (the hard lingual bone still answers, pig jaws).
    """

    slope_l: np.ndarray
    slope_b: np.ndarray
    slope_l0: np.ndarray
    tmax_l: np.ndarray
    tmax_b: np.ndarray
    inv_range_l: np.ndarray
    inv_range_b: np.ndarray
    plastic_entry: np.ndarray
    bone: np.ndarray


@dataclass(slots=True)
class Outcome(Batch):
    """What every trial reports: ``active`` (still running), stop reason and time (s),
    detector firings and the first firing (s), the first crossing of the model's
    ultimate strength (s), the watched lingual pushes that went beyond it (``beyond``)
    and those of them the detector stopped (``beyond_stopped``), those beyond it in
    which the tooth gave way (``gave_way``: τ_env fell ``drop_fraction`` of the
    detector below its maximum in the push) and those of them the detector stopped
    (``gave_way_stopped``), Σ (r − θ)² (rad²) and
    its count at the decision rate, the
    static error of the last finished primitive (rad), the largest overshoot beyond a
    goal (fraction of the movement), and the largest |r| (rad), |Δr|/Δt (rad/s) and
    |F_z| (N) commanded."""

    active: np.ndarray
    stop: np.ndarray
    stop_t: np.ndarray
    fired: np.ndarray
    first_fire: np.ndarray
    first_ult: np.ndarray
    beyond: np.ndarray
    beyond_stopped: np.ndarray
    gave_way: np.ndarray
    gave_way_stopped: np.ndarray
    sq: np.ndarray
    cnt: np.ndarray
    static: np.ndarray
    over: np.ndarray
    max_ref: np.ndarray
    max_rate: np.ndarray
    max_fz: np.ndarray

    @classmethod
    def start(cls, n: int, duration_s: float) -> Outcome:
        z = np.zeros
        return cls(active=np.ones(n, dtype=bool), stop=z(n, dtype=np.int64),
                   stop_t=np.full(n, duration_s), fired=z(n, dtype=np.int64),
                   first_fire=np.full(n, np.nan), first_ult=np.full(n, np.nan),
                   beyond=z(n, dtype=np.int64), beyond_stopped=z(n, dtype=np.int64),
                   gave_way=z(n, dtype=np.int64), gave_way_stopped=z(n, dtype=np.int64), sq=z(n),
                   cnt=z(n), static=z(n), over=z(n), max_ref=z(n), max_rate=z(n), max_fz=z(n))


@dataclass(slots=True)
class Watch(Batch):
    """What the ultimate-strength detector reads and keeps (Sec 6-3-1), per trial.

    θ and τ_env come through the robot's causal filter of Eq (4-7) at the
    detector's rate: ``th``, ``tq`` the filtered values, ``th_in``, ``tq_in`` the
    last inputs (rad, Nm). The other arrays are the detector's state of the push
    (:class:`~toothpbd.learning.detector.FallState`: ``history`` ``(m, 2, n)`` and
    ``count``, ``peak``, ``at_peak``, ``probe_angle``, ``probe_torque``,
    ``stiffest``, ``plateau``); ``fired``: it fired since the
    last decision; ``beyond``: the watched push has gone beyond the model's ultimate
    strength (the end of the demonstrated range); ``top``: the largest τ_env of the
    watched push (Nm, −∞ outside one); ``gave``: beyond it, τ_env has fallen the
    detector's ``drop_fraction`` below ``top`` (the tooth gave way).
    """

    th: np.ndarray
    tq: np.ndarray
    th_in: np.ndarray
    tq_in: np.ndarray
    history: np.ndarray
    peak: np.ndarray
    at_peak: np.ndarray
    probe_angle: np.ndarray
    probe_torque: np.ndarray
    stiffest: np.ndarray
    plateau: np.ndarray
    fired: np.ndarray
    beyond: np.ndarray
    top: np.ndarray
    gave: np.ndarray
    count: int = 0

    @classmethod
    def empty(cls, det: FallDetector | None, n: int) -> Watch:
        st = FallState.empty(det, n) if det is not None else None
        z = np.zeros(n)
        if st is None:
            st = FallState(np.zeros((1, 2, n)), z.copy(), z.copy(), z.copy(), z.copy(), z.copy(),
                           np.zeros(n, dtype=bool))
        return cls(z.copy(), z.copy(), z.copy(), z.copy(), st.history, st.peak, st.at_peak,
                   st.probe_angle, st.probe_torque, st.stiffest, st.plateau,
                   np.zeros(n, dtype=bool), np.zeros(n, dtype=bool), np.full(n, -np.inf),
                   np.zeros(n, dtype=bool))


@dataclass(slots=True)
class Trials(Batch):
    """All trials still in the arrays; ``ids``: the trial of every row."""

    motion: Motion
    plan: Plan
    tooth: Tooth
    out: Outcome
    window: Watch
    ids: np.ndarray


@dataclass
class Result:
    """Per-trial outcomes and, for the first ``keep`` trials, the trajectories."""

    stop: np.ndarray
    stop_time_s: np.ndarray
    primitives: np.ndarray
    detector_fired: np.ndarray
    sq_error: np.ndarray
    n_samples: np.ndarray
    static_error: np.ndarray
    overshoot: np.ndarray
    max_ref: np.ndarray
    max_ref_rate: np.ndarray
    max_fz: np.ndarray
    final_slope: np.ndarray
    traces: dict = field(default_factory=dict)
    slope_per_primitive: np.ndarray | None = None
    first_ultimate_s: np.ndarray | None = None
    first_fired_s: np.ndarray | None = None
    pushes_beyond: np.ndarray | None = None
    pushes_beyond_stopped: np.ndarray | None = None
    pushes_gave_way: np.ndarray | None = None
    pushes_gave_way_stopped: np.ndarray | None = None
    gave_way_at_push: np.ndarray | None = None
    gave_way_stopped_at_push: np.ndarray | None = None


class Recorder:
    """The outcomes of all ``n`` trials, filled in as trials leave the arrays.

    Also the lingual slope at the start of every primitive, the lingual pushes in which
    the tooth gave way beyond the model's ultimate strength (and whether the detector
    stopped them) and, for the first ``keep`` trials, the trajectories at the decision
    rate.
    """

    def __init__(self, trials: Trials, keep: int) -> None:
        self.full = trials.select(np.ones(len(trials.ids), dtype=bool))
        self.keep = keep
        self.slope_log: list = []
        self.gave_log: list = []
        n = len(trials.ids)
        self._gave = np.zeros(n, dtype=np.int64)
        self._gave_stopped = np.zeros(n, dtype=np.int64)
        self.traces: dict[str, list] = {name: [] for name in TRACES}

    def switches(self, trials: Trials, sw: np.ndarray) -> None:
        """Log the lingual slope of the trials that have just begun a primitive, and the
        number of the lingual push that has just ended giving way, if it did."""
        if sw.any():
            idx = np.flatnonzero(sw)
            ids = trials.ids[idx]
            self.slope_log.append((trials.plan.n_prim[idx].copy(), ids,
                                   trials.tooth.slope_l[idx].copy()))
            out = trials.out
            gave = out.gave_way[idx] > self._gave[ids]
            if gave.any():
                stopped = out.gave_way_stopped[idx] > self._gave_stopped[ids]
                self.gave_log.append((trials.plan.n_lingual[idx][gave].copy(), ids[gave],
                                      stopped[gave]))
                self._gave[ids] = out.gave_way[idx]
                self._gave_stopped[ids] = out.gave_way_stopped[idx]

    def trace(self, t: float, trials: Trials) -> None:
        """Append the kept trials' state at time ``t`` (s)."""
        if not self.keep:
            return
        m, p, keep = trials.motion, trials.plan, self.keep
        for name, v in (("theta", m.theta), ("ref", p.ref), ("torque", m.tau_env),
                        ("fz", p.fz), ("side", p.side), ("fired", trials.out.fired),
                        ("slope", trials.tooth.slope_l)):
            self.traces[name].append(v[:keep].copy())
        self.traces["t"].append(t)

    def store(self, trials: Trials, rows: np.ndarray | None = None) -> None:
        """Write back the trials of the boolean mask ``rows`` (all if None)."""
        part = trials if rows is None else trials.select(rows)
        self.full.put(part.ids, part)

    def result(self) -> Result:
        """The outcomes of every trial; the lingual slope per primitive is
        ``(n, max primitives)``, NaN after a trial's end; whether the tooth gave way
        beyond the model's ultimate strength in lingual push j + 1, and whether the
        detector stopped that push, ``(n, max lingual pushes)``."""
        f = self.full
        slopes = np.full((len(f.ids), int(f.plan.n_prim.max()) + 1), np.nan)
        slopes[:, 1] = f.tooth.slope_l0
        for prim, idx, value in self.slope_log:
            slopes[idx, prim] = value
        width = int(f.plan.n_lingual.max())
        gave = np.zeros((len(f.ids), width), dtype=bool)
        gave_stopped = np.zeros_like(gave)
        for push, idx, stopped in self.gave_log:
            gave[idx, push - 1] = True
            gave_stopped[idx, push - 1] = stopped
        o = f.out
        return Result(stop=o.stop, stop_time_s=o.stop_t, primitives=f.plan.n_prim,
                      detector_fired=o.fired, sq_error=o.sq, n_samples=o.cnt,
                      static_error=o.static, overshoot=o.over, max_ref=o.max_ref,
                      max_ref_rate=o.max_rate, max_fz=o.max_fz, final_slope=f.tooth.slope_l,
                      traces={k: np.asarray(v) for k, v in self.traces.items()},
                      slope_per_primitive=slopes[:, 1:], first_ultimate_s=o.first_ult,
                      first_fired_s=o.first_fire, pushes_beyond=o.beyond,
                      pushes_beyond_stopped=o.beyond_stopped, pushes_gave_way=o.gave_way,
                      pushes_gave_way_stopped=o.gave_way_stopped, gave_way_at_push=gave,
                      gave_way_stopped_at_push=gave_stopped)
