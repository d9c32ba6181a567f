"""Parameters of the Factor-Controlled Experiments: the working policy, hypotheses, runs.

``fce:`` in ``conf/config.yaml`` and one ``conf/hypothesis/<name>.yaml`` per
hypothesis (``docs/fce.md``). A hypothesis file must give the keys that define
it; the keys whose absence has a meaning (no thesis result, the configured α,
the automatic test, …) have that meaning as their default here, and nowhere else.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from toothpbd.analysis.params import TransformConfig
from toothpbd.data.params import AlignConfig, RepairConfig, TopicsConfig, ValidationConfig
from toothpbd.errors import ConfigError, require, require_finite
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


#: the verdicts a hypothesis file's ``thesis.verdict`` may record (those of
#: :mod:`toothpbd.experiments.stats`), or ``""`` when the thesis gives none
THESIS_VERDICTS = ("supported", "not supported", "inconclusive", "")


@dataclass
class ArmConfig:
    """One arm of a hypothesis: a name and overrides of ``fce.policy`` keys."""

    name: str
    policy: dict[str, Any] = field(default_factory=dict)


def arm_config(arm: Any, index: int) -> ArmConfig:
    """``hypothesis.arms[index]`` as an :class:`ArmConfig`: a mapping of ``name`` and
    optionally ``policy`` (left empty or null: the working policy, as ``{}``).

    The schema types ``arms`` loosely so that these checks, not OmegaConf's, name
    the arm: a misspelled ``policy`` is ``hypothesis.arms[1].polcy``.

    Raises
    ------
    ConfigError
        An arm that is not a mapping, has a key other than ``name`` and ``policy``,
        lacks ``name`` or has one that is not text (a number is taken as its text), or
        whose ``policy`` is not a mapping.
    """
    if isinstance(arm, ArmConfig):
        return arm
    key = f"hypothesis.arms[{index}]"
    if not isinstance(arm, Mapping):
        raise ConfigError(key, arm, "an arm is a mapping of name and policy "
                          "(e.g. {name: without_fz, policy: {fz_mode: none}})")
    for k in arm:
        if k not in ("name", "policy"):
            raise ConfigError(f"{key}.{k}", arm[k], "is not a key of an arm: an arm has a "
                              "name and a policy (a mapping of fce.policy keys to override)")
    if "name" not in arm:
        raise ConfigError(f"{key}.name", None, "is missing: every arm has a name")
    name = arm["name"]
    # a number is named by its text, as OmegaConf does for a str field
    if isinstance(name, bool) or not isinstance(name, str | int | float):
        raise ConfigError(f"{key}.name", name, "expected a name (text): its recordings are "
                          "the directories <name>_<trial>/")
    policy = arm.get("policy")
    if policy is None:
        policy = {}
    if not isinstance(policy, Mapping):
        raise ConfigError(f"{key}.policy", policy, "expected a mapping of fce.policy keys to "
                          "override ({} for the working policy)")
    return ArmConfig(str(name), dict(policy))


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

    def __post_init__(self) -> None:
        # compared word for word with ours in the report's "agrees" column
        require(self.verdict in THESIS_VERDICTS, "hypothesis.thesis.verdict", self.verdict,
                f"must be one of {list(THESIS_VERDICTS)} ('': the thesis gives none)")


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
    #: ArmConfig each once constructed (:func:`arm_config`); a list of anything to OmegaConf
    arms: list[Any]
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

    def __post_init__(self) -> None:
        self.arms = [arm_config(a, i) for i, a in enumerate(self.arms)]


@dataclass
class FceConfig:
    """Factor-Controlled Experiments (Ch 3, 7-3, 8-2; ``docs/fce.md``)."""

    alpha: float
    loose_slope_ratio: float | None
    loose_margin: float
    slope_side: str
    slope_band_low_fraction: float
    slope_band_high_fraction: float
    slope_fit_fraction: float
    slope_smoothing_s: float
    slope_min_samples: int
    slope_min_excursion_rad: float
    slope_trend_estimates: int
    full_goal_fraction: float
    asymmetry_step_rad: float
    keep_samples: int
    keep_recordings: bool
    pair_difference: float
    out_dir: str | None
    recordings: str | None
    policy: FcePolicyConfig



def alpha_of(h: HypothesisConfig, fce: FceConfig) -> float:
    """The significance level of ``h``: its own ``alpha``, else ``fce.alpha``."""
    return h.alpha if h.alpha is not None else fce.alpha


def check_fce(f: FceConfig) -> None:
    """Reject FCE settings that cannot be used, naming the key and value.

    The policy's own limits depend on the robot and are checked with each arm
    (:func:`toothpbd.experiments.hypothesis.arm_policies`).
    """
    require_finite(f, "fce")
    require(0 < f.alpha < 0.5, "fce.alpha", f.alpha, "must be in (0, 0.5)")
    require(f.loose_slope_ratio is None or 0 < f.loose_slope_ratio < 1,
            "fce.loose_slope_ratio", f.loose_slope_ratio,
            "must be in (0, 1), or null for the rig's rig.loose_slope_fraction")
    require(0 <= f.loose_margin < (f.loose_slope_ratio if f.loose_slope_ratio is not None
                                   else 1.0), "fce.loose_margin", f.loose_margin,
            "must be >= 0 and below the loose ratio")
    require(f.slope_side in ("lingual", "buccal"), "fce.slope_side", f.slope_side,
            "must be 'lingual' or 'buccal'")
    require(0 <= f.slope_band_low_fraction < f.slope_band_high_fraction <= 1,
            "fce.slope_band_high_fraction", f.slope_band_high_fraction,
            f"must be in (fce.slope_band_low_fraction={f.slope_band_low_fraction}, 1]"
            " with the low fraction >= 0")
    require(f.slope_band_high_fraction <= f.slope_fit_fraction <= 1, "fce.slope_fit_fraction",
            f.slope_fit_fraction,
            f"must be in [fce.slope_band_high_fraction={f.slope_band_high_fraction}, 1]")
    require(f.slope_smoothing_s >= 0, "fce.slope_smoothing_s", f.slope_smoothing_s,
            "must be >= 0")
    require(f.slope_min_samples >= 3, "fce.slope_min_samples", f.slope_min_samples,
            "must be >= 3")
    require(f.slope_min_excursion_rad > 0, "fce.slope_min_excursion_rad",
            f.slope_min_excursion_rad, "must be > 0")
    require(f.slope_trend_estimates >= 2, "fce.slope_trend_estimates",
            f.slope_trend_estimates, "must be >= 2")
    require(0 < f.full_goal_fraction < 1, "fce.full_goal_fraction", f.full_goal_fraction,
            "must be in (0, 1)")
    require(f.asymmetry_step_rad > 0, "fce.asymmetry_step_rad", f.asymmetry_step_rad,
            "must be > 0")
    require(f.keep_samples >= 0, "fce.keep_samples", f.keep_samples, "must be >= 0")
    require(0 <= f.pair_difference <= 1, "fce.pair_difference", f.pair_difference,
            "must be in [0, 1] (0: both arms of a pair on the same tooth; 1: independent teeth)")


@dataclass
class FceRun:
    """Everything one hypothesis's experiment reads: the hypothesis, the working policy,
    the robot and the rig it runs on, and the analysis its recordings go through.

    The app layer builds it from the configuration
    (:func:`toothpbd.pipeline.reproduce.fce_run`); ``n_jobs`` only says how many
    processes run the trials, ``batch_size`` how many trials one process steps together.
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
    batch_size: int


@dataclass
class SequentialPlanConfig:
    """The sequential design of ``toothpbd plan`` (``docs/planning.md``): it runs at most
    ``max_factor`` × the fixed design's trials for the first target, and stops for
    futility once the e-value falls below ``futility`` (0: never)."""

    max_factor: float
    futility: float


@dataclass
class PlanConfig:
    """Power and sample-size planning of a hypothesis's test (``toothpbd plan``,
    ``docs/planning.md``).

    ``targets``: the powers whose sample sizes are reported. ``min_effect``: the
    effect a one-arm design is planned for (its rate beyond ``p0``); a two-arm
    design uses its own ``min_effect``. ``control_rate``: two independent arms,
    the control arm's rate. ``opposite_rate``: two paired arms, the share of pairs
    going against the prediction. ``max_trials``: where the sample-size search
    stops (per arm). ``simulations`` and ``seed``: the Monte-Carlo runs of the
    sequential design. ``rig_replicates``: FCE runs on the rig (with new seeds)
    for the rig's own power (0: none).
    """

    targets: list[float]
    min_effect: float
    control_rate: float
    opposite_rate: float
    max_trials: int
    simulations: int
    seed: int
    rig_replicates: int
    sequential: SequentialPlanConfig


@dataclass
class ThesisSetting:
    """A rig value chosen from the thesis's own outcomes: the value and where from."""

    value: float
    source: str


@dataclass
class RobustnessConfig:
    """Robustness maps of the verdicts over the rig's mechanisms (``toothpbd robustness``,
    ``docs/planning.md``).

    Each mechanism is mapped on ``scales`` × its rig value, or on ``values[name]``
    when given (a mechanism whose value is 0 has no scale); a verdict change
    between neighbours is bisected ``bisection_steps`` times. ``pairs`` are
    mapped in 2-D on ``pair_points`` of each one's grid, per hypothesis;
    ``mechanisms`` names, per hypothesis, rig keys mapped besides those of its
    ``depends_on``. ``set_from_thesis`` lists
    the rig values chosen from the thesis's outcomes (``docs/rig.md``), so a
    verdict that depends on one says so. Written under ``out_dir``.
    """

    scales: list[float]
    values: dict[str, list[float]]
    bisection_steps: int
    pairs: dict[str, list[list[str]]]
    pair_points: int
    mechanisms: dict[str, list[str]]
    out_dir: str
    set_from_thesis: dict[str, ThesisSetting]


@dataclass
class CalibrationConfig:
    """Calibration of the verdicts over worlds of known truth (``benchmarks/calibration.py``,
    ``docs/planning.md``; :mod:`toothpbd.experiments.calibration`).

    ``null_worlds`` worlds whose factor is inert and ``effect_worlds`` worlds with a true
    effect of at least ``min_effect``. ``null_designs`` and ``effect_designs``: per
    two-arm hypothesis, the designs it is run in (``paired``, ``unpaired``).
    ``populations``: tooth populations, each rig keys (``<side>.<key>`` for a side's)
    and the multiple of the rig's value they are set to. ``null_pair_differences`` and
    ``effect_pair_differences``: the ``fce.pair_difference`` of paired worlds.
    ``truth_teeth``: teeth (pairs) per arm of an effect family's true rates, their
    intervals at ``level``, as the summary's. World ``i`` of the null worlds has
    seed ``seed + i``, of the effect worlds ``seed + effect_seed_offset + i``, and
    the truth of family ``j`` ``seed + truth_seed_offset + j``.
    """

    null_worlds: int
    effect_worlds: int
    null_designs: dict[str, list[str]]
    effect_designs: dict[str, list[str]]
    populations: dict[str, dict[str, float]]
    null_pair_differences: list[float]
    effect_pair_differences: list[float]
    truth_teeth: int
    level: float
    seed: int
    effect_seed_offset: int
    truth_seed_offset: int


def check_calibration(c: CalibrationConfig) -> None:
    """Reject calibration settings that cannot be used, naming the key and value."""
    require(c.null_worlds >= 0, "calibration.null_worlds", c.null_worlds, "must be >= 0")
    require(c.effect_worlds >= 0, "calibration.effect_worlds", c.effect_worlds,
            "must be >= 0")
    for key in ("null_designs", "effect_designs"):
        for name, designs in getattr(c, key).items():
            require(bool(designs) and all(d in ("paired", "unpaired") for d in designs)
                    and len(set(designs)) == len(designs), f"calibration.{key}.{name}",
                    list(designs), "must list 'paired' and/or 'unpaired', each once")
    require(bool(c.populations), "calibration.populations", dict(c.populations),
            "needs at least one population ({} for the rig as it is)")
    for name, scales in c.populations.items():
        for key, scale in scales.items():
            require(scale > 0, f"calibration.populations.{name}.{key}", scale, "must be > 0")
    for key in ("null_pair_differences", "effect_pair_differences"):
        values = list(getattr(c, key))
        require(bool(values) and all(0 <= d <= 1 for d in values), f"calibration.{key}",
                values, "must be values in [0, 1]")
    require(c.truth_teeth >= 1, "calibration.truth_teeth", c.truth_teeth, "must be >= 1")
    require(0 < c.level < 1, "calibration.level", c.level, "must be in (0, 1)")
    require(c.effect_seed_offset >= c.null_worlds, "calibration.effect_seed_offset",
            c.effect_seed_offset, f"must be >= calibration.null_worlds={c.null_worlds} "
            "(the null and effect worlds' seeds must differ)")
    require(c.truth_seed_offset >= c.effect_seed_offset + c.effect_worlds,
            "calibration.truth_seed_offset", c.truth_seed_offset,
            "must be >= calibration.effect_seed_offset + calibration.effect_worlds")


def check_plan(p: PlanConfig) -> None:
    """Reject planning settings that cannot be used, naming the key and value."""
    require(bool(p.targets) and all(0 < t < 1 for t in p.targets), "plan.targets",
            list(p.targets), "must be powers in (0, 1)")
    require(0 < p.min_effect < 1, "plan.min_effect", p.min_effect, "must be in (0, 1)")
    require(0 <= p.control_rate <= 1, "plan.control_rate", p.control_rate,
            "must be in [0, 1]")
    require(0 <= p.opposite_rate < 1, "plan.opposite_rate", p.opposite_rate,
            "must be in [0, 1)")
    require(p.max_trials >= 1, "plan.max_trials", p.max_trials, "must be >= 1")
    require(p.simulations >= 0, "plan.simulations", p.simulations, "must be >= 0")
    require(p.rig_replicates >= 0, "plan.rig_replicates", p.rig_replicates, "must be >= 0")
    require(p.sequential.max_factor >= 1, "plan.sequential.max_factor",
            p.sequential.max_factor, "must be >= 1")
    require(0 <= p.sequential.futility < 1, "plan.sequential.futility",
            p.sequential.futility, "must be in [0, 1)")


def _is_rig_key(rig: RigConfig, name: str) -> bool:
    """``name`` is a key of ``rig`` (``key`` or ``group.key``)."""
    head, _, tail = name.partition(".")
    return hasattr(rig, head) and (not tail or hasattr(getattr(rig, head), tail))


def check_robustness(r: RobustnessConfig, rig: RigConfig) -> None:
    """Reject robustness settings that cannot be used, naming the key and value."""
    require(len(r.scales) >= 2 and all(s >= 0 for s in r.scales), "robustness.scales",
            list(r.scales), "needs at least 2 scales, each >= 0")
    for name, values in r.values.items():
        require(len(values) >= 2, f"robustness.values.{name}", list(values),
                "needs at least 2 values")
    require(r.bisection_steps >= 0, "robustness.bisection_steps", r.bisection_steps,
            "must be >= 0")
    require(r.pair_points >= 2, "robustness.pair_points", r.pair_points, "must be >= 2")
    for h, pairs in r.pairs.items():
        for i, pair in enumerate(pairs):
            require(len(pair) == 2 and pair[0] != pair[1], f"robustness.pairs.{h}[{i}]",
                    list(pair), "must name two different mechanisms")
    for h, names in r.mechanisms.items():
        require(len(names) > 0, f"robustness.mechanisms.{h}", list(names),
                "must name at least one rig key")
        for name in names:
            require(_is_rig_key(rig, name), f"robustness.mechanisms.{h}", name,
                    "is no key of rig")
    require(bool(r.out_dir), "robustness.out_dir", r.out_dir, "must not be empty")
    for name in r.set_from_thesis:
        require(_is_rig_key(rig, name), f"robustness.set_from_thesis.{name}", name,
                "is no key of rig")
