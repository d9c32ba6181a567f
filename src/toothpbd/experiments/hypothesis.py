"""Checking a hypothesis file before any trial runs, and the policy of each of its arms.

A hypothesis (``conf/hypothesis/<name>.yaml``, ``docs/fce.md``) changes exactly
one factor of the working policy of Sec 7-3 in one arm, or tests the working
policy itself against a reference rate.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
from collections.abc import Collection
from typing import Any

from toothpbd.errors import ConfigError
from toothpbd.experiments.control_node import FZ_MODES
from toothpbd.experiments.measures import (
    BOOL_MEASURES,
    FLOAT_MEASURES,
    MEASURE_FLOORS,
    OBSERVATIONS,
    OPS,
    STRICT_FLOORS,
)
from toothpbd.experiments.params import FcePolicyConfig, FceRun, HypothesisConfig, alpha_of
from toothpbd.experiments.stats import TESTS, min_p_value
from toothpbd.experiments.verdict import chosen_test, evaluate_thesis
from toothpbd.world.params import RigConfig, RobotConfig, SideConfig


def _coerce(key: str, value: Any, default: Any) -> Any:
    if isinstance(default, bool) or isinstance(default, str):
        if type(value) is not type(default):
            # YAML 1.1 reads an unquoted off, no, on or yes as a boolean
            hint = (f" (YAML reads an unquoted {'off or no' if not value else 'on or yes'} "
                    f"as {str(value).lower()}: quote the word, e.g. "
                    f"{key.rsplit('.', 1)[-1]}: \"{'off' if not value else 'on'}\")"
                    if isinstance(value, bool) and isinstance(default, str) else "")
            raise ConfigError(key, value, f"must be a {type(default).__name__}{hint}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, value, "must be an integer")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(key, value, "must be a number")
    return float(value)



def check_policy(p: FcePolicyConfig, robot: RobotConfig, rig: RigConfig, key: str,
                 own: Collection[str] | None = None) -> None:
    """Reject a policy that the robot must not run, naming the key.

    ``own``: the factors an arm sets, named under ``key``; the others are named as
    ``fce.policy``'s. None: every factor is named under ``key``. Where several factors
    together break a limit, the one named is one the arm sets, if any."""

    def where(name: str) -> str:
        return f"{key}.{name}" if own is None or name in own else f"fce.policy.{name}"

    def pick(*names: str) -> str:
        return next((n for n in names if own is not None and n in own), names[0])

    def bad(name: str, value: Any, reason: str) -> ConfigError:
        return ConfigError(where(name), value, reason)

    if p.jaw not in ("plastic", "pig"):
        raise bad("jaw", p.jaw, "must be 'plastic' or 'pig'")
    if p.tooth not in rig.tooth_strength:
        raise bad("tooth", p.tooth, f"must be one of {sorted(rig.tooth_strength)}")
    if p.fz_mode not in FZ_MODES:
        raise bad("fz_mode", p.fz_mode, f"must be one of {list(FZ_MODES)}")
    for name in ("lingual_goal_rad", "buccal_goal_rad"):
        v = getattr(p, name)
        if not 0.0 < v <= robot.max_angle_rad:
            raise bad(name, v, f"must be in (0, robot.max_angle_rad={robot.max_angle_rad}] "
                      "(a goal is a magnitude on its side)")
    if not p.primitive_duration_s > 0:
        raise bad("primitive_duration_s", p.primitive_duration_s, "must be > 0")
    if p.dwell_s < 0:
        raise bad("dwell_s", p.dwell_s, "must be >= 0")
    if p.max_primitives < 1:
        raise bad("max_primitives", p.max_primitives, "must be >= 1")
    if p.half_goal_primitives < 0:
        raise bad("half_goal_primitives", p.half_goal_primitives, "must be >= 0")
    speed = (p.lingual_goal_rad + p.buccal_goal_rad) / p.primitive_duration_s
    if speed > robot.max_velocity_rad_s:
        name = pick("primitive_duration_s", "lingual_goal_rad", "buccal_goal_rad")
        raise bad(name, getattr(p, name),
                  f"moving {p.lingual_goal_rad + p.buccal_goal_rad:g} rad from goal to goal in "
                  f"it needs {speed:.3g} rad/s on average, above robot.max_velocity_rad_s="
                  f"{robot.max_velocity_rad_s}")
    peak = {"periodic": max(abs(p.fz_trend_min_N), abs(p.fz_trend_max_N)) + p.fz_oscillation_N,
            "constant": abs(p.fz_constant_N), "none": 0.0}[p.fz_mode]
    if peak > robot.max_fz_N:
        if p.fz_mode == "constant":
            name, how = pick("fz_constant_N", "fz_mode"), ""
        else:
            # the trend's larger end plus the oscillation
            end = ("fz_trend_min_N" if abs(p.fz_trend_min_N) >= abs(p.fz_trend_max_N)
                   else "fz_trend_max_N")
            name = pick(end, "fz_oscillation_N", "fz_mode")
            how = (f" (|{end}|={abs(getattr(p, end)):g} + "
                   f"fz_oscillation_N={p.fz_oscillation_N:g})")
        raise bad(name, getattr(p, name), f"F_z would reach {peak:g} N{how}, above "
                  f"robot.max_fz_N={robot.max_fz_N}")
    if p.fz_oscillation_N < 0:
        raise bad("fz_oscillation_N", p.fz_oscillation_N, "must be >= 0")
    if not 0 < p.pull_slope_fraction < 1:
        raise bad("pull_slope_fraction", p.pull_slope_fraction, "must be in (0, 1)")



def shape_key(h, i: int) -> str:
    """The setting that chose arm ``i``'s policy shape: the arm's own, else ``fce.policy``'s."""
    return (f"hypothesis.arms[{i}].policy.shape" if "shape" in dict(h.arms[i].policy)
            else "fce.policy.shape")


def arm_policies(cfg: FceRun, reachable: bool = True) -> list[FcePolicyConfig]:
    """The policy of every arm of ``cfg.hypothesis``: ``fce.policy`` with the arm's factor.

    ``reachable`` False accepts a number of trials too small for the test to ever
    reach α (a plan answers how many it needs).

    Raises
    ------
    ConfigError
        An arm name that is not a plain name, arms of the same name, an unknown
        factor, a value of the wrong type or outside the robot's or rig's limits, an
        unknown measure or test, ``p0`` on a two-arm hypothesis or none on a one-arm
        one, or too few trials for the test to ever reach α; the key is named.
    """
    h = cfg.hypothesis
    alpha = alpha_of(h, cfg.fce)
    if not 0 < alpha < 0.5:
        raise ConfigError("hypothesis.alpha", alpha, "must be in (0, 0.5)")
    if len(h.arms) not in (1, 2):
        raise ConfigError("hypothesis.arms", len(h.arms),
                          "needs 1 arm (against p0) or 2 arms (control, treatment)")
    names = [a.name for a in h.arms]
    for i, name in enumerate(names):
        # an arm's recordings are the directories <name>_<trial>/ (docs/fce.md)
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_\-]*", name):
            raise ConfigError(f"hypothesis.arms[{i}].name", name,
                              "must be letters, digits, '_' or '-', starting with a letter or "
                              "digit: its recordings are the directories <name>_<trial>/")
    if len(set(names)) != len(names):
        raise ConfigError("hypothesis.arms", names, "arm names must differ")
    known = {f.name: getattr(cfg.fce.policy, f.name)
             for f in dataclasses.fields(FcePolicyConfig)}
    policies = []
    for i, arm in enumerate(h.arms):
        values = {}
        for k, v in dict(arm.policy).items():
            key = f"hypothesis.arms[{i}].policy.{k}"
            if k not in known:
                raise ConfigError(key, v, f"unknown factor; the policy's factors are "
                                  f"{sorted(known)}")
            values[k] = _coerce(key, v, known[k])
        base = dataclasses.replace(cfg.fce.policy)
        p = dataclasses.replace(base, **values)
        check_policy(p, cfg.robot, cfg.rig, f"hypothesis.arms[{i}].policy", own=values)
        # a measure of the recording needs its analysis; an observation does not
        if h.criterion.measure not in OBSERVATIONS \
                and p.max_primitives < cfg.transform.min_primitives:
            where = (f"hypothesis.arms[{i}].policy" if "max_primitives" in values
                     else "fce.policy")
            raise ConfigError(f"{where}.max_primitives", p.max_primitives,
                              f"a trial of at most {p.max_primitives} primitive(s) cannot be "
                              "analysed: the analysis needs at least "
                              f"transform.min_primitives={cfg.transform.min_primitives}, and "
                              f"{h.criterion.measure!r} is a measure of the recording")
        policies.append(p)
    c = h.criterion
    if c.measure in BOOL_MEASURES:
        if c.op is not None or c.threshold is not None:
            raise ConfigError("hypothesis.criterion.op", c.op,
                              f"{c.measure!r} is a yes/no outcome; give no op or threshold")
    elif c.measure in FLOAT_MEASURES:
        if c.op not in OPS:
            raise ConfigError("hypothesis.criterion.op", c.op,
                              f"{c.measure!r} is a number; op must be one of {list(OPS)}")
        if c.threshold is None or not math.isfinite(c.threshold):
            raise ConfigError("hypothesis.criterion.threshold", c.threshold,
                              f"{c.measure!r} needs a finite threshold")
        floor, strict = MEASURE_FLOORS[c.measure], c.measure in STRICT_FLOORS
        if c.threshold < floor or (c.threshold == floor and (strict or c.op in ("<", ">="))):
            met = "every" if c.op in (">=", ">") else "no"
            raise ConfigError("hypothesis.criterion.threshold", c.threshold,
                              f"{c.measure!r} is never {'at or ' if strict else ''}below "
                              f"{floor:g}, so '{c.op} {c.threshold:g}' is met by {met} "
                              "trial and the test could find no effect")
    else:
        raise ConfigError("hypothesis.criterion.measure", c.measure,
                          f"must be one of {list(BOOL_MEASURES + FLOAT_MEASURES)}")
    if h.prediction not in ("above", "below"):
        raise ConfigError("hypothesis.prediction", h.prediction, "must be 'above' or 'below'")
    if len(h.arms) == 2:
        if h.paired is None:
            raise ConfigError("hypothesis.paired", None, "a two-arm hypothesis must say "
                              "whether its arms share their teeth (true or false)")
        if h.min_effect is None or not 0 <= h.min_effect <= 1:
            raise ConfigError("hypothesis.min_effect", h.min_effect,
                              "a two-arm hypothesis needs min_effect in [0, 1]")
    test = chosen_test(h)
    if test not in TESTS:
        raise ConfigError("hypothesis.test", h.test, f"must be 'auto' or one of {list(TESTS)}")
    if (test == "binomial") != (len(h.arms) == 1) or (test == "mcnemar" and not h.paired) \
            or (test in ("fisher", "boschloo") and h.paired):
        raise ConfigError("hypothesis.test", test,
                          f"does not fit {len(h.arms)} arm(s) with paired={h.paired}")
    if len(h.arms) == 1 and (h.p0 is None or not 0 < h.p0 < 1):
        raise ConfigError("hypothesis.p0", h.p0, "a one-arm hypothesis needs p0 in (0, 1)")
    if len(h.arms) == 1:
        for key, value in (("min_effect", h.min_effect), ("paired", h.paired)):
            if value is not None:
                plan = ("; `toothpbd plan` takes the effect to plan for from "
                        "plan.min_effect" if key == "min_effect" else "")
                raise ConfigError(f"hypothesis.{key}", value,
                                  "belongs to a two-arm hypothesis; a one-arm one compares "
                                  f"its rate with p0 (remove {key}{plan})")
    if len(h.arms) == 2 and h.p0 is not None:
        raise ConfigError("hypothesis.p0", h.p0, "is the reference rate of a one-arm "
                          "hypothesis; a two-arm one compares its arms (remove p0)")
    if h.trials < 1:
        raise ConfigError("hypothesis.trials", h.trials, "must be >= 1")
    evaluate_thesis(h, alpha)
    best = min_p_value(test, h.trials, h.p0 if h.p0 is not None else 0.5, h.prediction)
    if reachable and best >= alpha:
        raise ConfigError("hypothesis.trials", h.trials,
                          f"too few for the {test} test: even the most extreme outcome gives "
                          f"p = {best:.3g} >= alpha = {alpha}")
    return policies


def rig_keys(rig: RigConfig) -> list[str]:
    """Every number of the rig a map can scale: top-level keys and ``<side>.<key>``."""
    out = []
    for f in dataclasses.fields(rig):
        v = getattr(rig, f.name)
        if isinstance(v, SideConfig):
            out += [f"{f.name}.{g.name}" for g in dataclasses.fields(v)]
        elif isinstance(v, int | float) and not isinstance(v, bool):
            out.append(f.name)
    return out


def mechanisms_of(h: HypothesisConfig, rig: RigConfig) -> list[str]:
    """The rig keys a hypothesis names in its ``depends_on`` entries that start with
    ``rig:`` (before any parenthesis), in order.

    The words around them are prose. A word that would drop a mechanism from the
    robustness map unnoticed is an error naming it: one written as a key (lower-case
    words joined by ``_``, or dotted after a rig group) that is no rig key a map can
    scale (``fz_damage``; ``sensor.force_noise_N``, a setting of the sensor), or one
    nearly a rig key (``plastic_damage_rat``, ``fzdamageeffect``), with the key it
    resembles. ``F_z`` and other symbols are prose. ``Rig:`` is ``rig:``.
    """
    known = rig_keys(rig)
    fields = {f.name for f in dataclasses.fields(rig)}
    out: list[str] = []
    for i, entry in enumerate(h.depends_on):
        text = entry.strip()
        if not text.lower().startswith("rig:"):
            continue
        head = text[4:].split("(")[0]
        for token in re.findall(r"[A-Za-z_][A-Za-z0-9_.]*", head):
            if token in known:
                if token not in out:
                    out.append(token)
                continue
            near = difflib.get_close_matches(token, known, n=1, cutoff=0.8)
            as_key = (re.fullmatch(r"[a-z][a-z0-9]*(_[A-Za-z0-9]+)+", token) is not None
                      or ("." in token and token.split(".")[0] in fields))
            if near or as_key:
                hint = (f"; did you mean {near[0]!r}?" if near else
                        "; a map scales the rig's top-level numbers and <side>.<key> "
                        "(docs/rig.md), not the sensor's or the demonstrator's")
                raise ConfigError(f"hypothesis.depends_on[{i}]", entry,
                                  f"{token!r} is not a rig key a map can scale{hint}")
    return out
