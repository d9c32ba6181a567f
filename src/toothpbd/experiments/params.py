"""Parameters of the Factor-Controlled Experiments: the working policy, hypotheses, runs.

``fce:`` in ``conf/config.yaml`` and one ``conf/hypothesis/<name>.yaml`` per
hypothesis (``docs/fce.md``). A hypothesis file must give the keys that define
it; the keys whose absence has a meaning (no thesis result, the configured α,
the automatic test, …) have that meaning as their default here, and nowhere else.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from toothpbd.analysis.params import TransformConfig
from toothpbd.data.params import AlignConfig, RepairConfig, TopicsConfig, ValidationConfig
from toothpbd.errors import require, require_finite
from toothpbd.world.params import DemonstratorConfig, RigConfig, RobotConfig


@dataclass
class FcePolicyConfig:
    """The working policy of the FCE (Sec 7-3): what a hypothesis arm overrides."""

    jaw: str
    tooth: str
    shape: str
    lingual_goal_rad: float
    buccal_goal_rad: float
    half_goal_primitives: int
    primitive_duration_s: float
    dwell_s: float
    max_primitives: int
    fz_mode: str
    fz_trend_min_N: float
    fz_trend_max_N: float
    fz_oscillation_N: float
    fz_constant_N: float
    pull_slope_fraction: float


@dataclass
class ArmConfig:
    """One arm of a hypothesis: a name and overrides of ``fce.policy`` keys."""

    name: str
    policy: dict[str, Any] = field(default_factory=dict)


@dataclass
class CriterionConfig:
    """The per-trial outcome a hypothesis counts: a measure, and for a number a threshold."""

    measure: str
    op: str | None = None
    threshold: float | None = None


@dataclass
class ThesisResultConfig:
    """What the thesis found for this hypothesis (Sec 8-2), reported beside ours.

    ``counts``: per arm, [trials meeting the criterion, trials] as the thesis
    reports them (empty when it reports no counts); the same test is then run
    on them, unpaired (the thesis reports no pairs).
    """

    result: str = ""
    verdict: str = ""
    counts: list[list[int]] = field(default_factory=list)


@dataclass
class HypothesisConfig:
    """One hypothesis of the FCE (``conf/hypothesis/<name>.yaml``, ``docs/fce.md``).

    One arm: the rate of trials meeting the criterion is predicted ``above`` or
    ``below`` ``p0``. Two arms: the rate of the second (treatment) arm is
    predicted ``above`` or ``below`` that of the first (control) arm, by at least
    ``min_effect``, on the same teeth (``paired``) or not. Each of ``p0``,
    ``min_effect`` and ``paired`` is required by the design it belongs to and
    meaningless in the other.
    """

    name: str
    statement: str
    arms: list[ArmConfig]
    criterion: CriterionConfig
    prediction: str
    trials: int
    min_effect: float | None = None
    paired: bool | None = None
    section: str = ""
    factor: str = ""
    p0: float | None = None
    test: str = "auto"
    alpha: float | None = None
    depends_on: list[str] = field(default_factory=list)
    thesis: ThesisResultConfig = field(default_factory=ThesisResultConfig)


@dataclass
class FceConfig:
    """Factor-Controlled Experiments (Ch 3, 7-3, 8-2; ``docs/fce.md``)."""

    alpha: float
    loose_slope_ratio: float
    keep_samples: int
    out_dir: str | None
    recordings: str | None
    policy: FcePolicyConfig



@dataclass
class FceRun:
    """Everything one hypothesis's experiment reads: the hypothesis, the working policy,
    the robot and the rig it runs on, and the analysis its recordings go through.

    The app layer builds it from the configuration
    (:func:`toothpbd.pipeline.reproduce.fce_run`); ``n_jobs`` only says how many
    processes run the trials.
    """

    seed: int
    hypothesis: HypothesisConfig
    fce: FceConfig
    robot: RobotConfig
    rig: RigConfig
    demonstrator: DemonstratorConfig
    validation: ValidationConfig
    repair: RepairConfig
    align: AlignConfig
    topics: TopicsConfig
    transform: TransformConfig
    n_jobs: int


def check_fce(f: FceConfig) -> None:
    """Reject FCE settings that cannot be used, naming the key and value.

    The policy's own limits depend on the robot and are checked with each arm
    (:func:`toothpbd.experiments.hypothesis.arm_policies`).
    """
    require_finite(f, "fce")
    require(0 < f.alpha < 0.5, "fce.alpha", f.alpha, "must be in (0, 0.5)")
    require(0 < f.loose_slope_ratio < 1, "fce.loose_slope_ratio", f.loose_slope_ratio,
            "must be in (0, 1)")
    require(f.keep_samples >= 0, "fce.keep_samples", f.keep_samples, "must be >= 0")
