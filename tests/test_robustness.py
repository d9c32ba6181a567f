"""Robustness maps against worlds whose flip points are known by construction; the
mechanisms a hypothesis names; the thesis-set rig values; ``toothpbd robustness``."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from conftest import REPO, default_config
from fce_models import write_policy
from toothpbd.experiments.hypothesis import mechanisms_of
from toothpbd.experiments.robustness import (
    Outcome,
    fce_evaluator,
    grid,
    map_1d,
    map_2d,
    outcome_of,
    rig_value,
    robustness_maps,
    sentence,
    with_value,
)
from toothpbd.experiments.stats import INCONCLUSIVE, NOT_SUPPORTED, SUPPORTED, one_arm, paired
from toothpbd.pipeline.reproduce import fce_run


def threshold_world(threshold: float, calls: list | None = None):
    """A world in which the effect is exactly 0 below ``threshold`` and grows linearly
    above it; supported once it exceeds 0.1, not supported at 0."""

    def evaluate(values: dict[str, float]) -> Outcome:
        x = next(iter(values.values()))
        if calls is not None:
            calls.append(x)
        effect = max(0.0, x - threshold)
        verdict = NOT_SUPPORTED if effect == 0 else SUPPORTED
        return Outcome(verdict, effect, effect - 0.05, effect + 0.05, "known", 0.5)

    return evaluate


@pytest.mark.parametrize("threshold", [0.137, 0.5, 0.81])
def test_a_known_flip_point_is_located_within_the_bisection_tolerance(threshold):
    values = list(np.linspace(0.0, 1.2, 7))   # step 0.2
    steps = 3
    calls: list[float] = []
    m = map_1d(threshold_world(threshold, calls), "h", "k", values, 1.2, steps)
    assert len(m.flips) == 1
    f = m.flips[0]
    assert f.low <= threshold <= f.high
    assert f.high - f.low == pytest.approx(0.2 / 2**steps)
    assert abs(f.value - threshold) <= 0.2 / 2**steps
    assert (f.below, f.above) == (NOT_SUPPORTED, SUPPORTED)
    assert len(calls) == len(values) + steps     # the grid and the bisection, nothing more
    assert set(m.rows["kind"]) == {"grid", "bisection"}
    text = sentence(m, None)
    assert text.startswith("h: supported while k ≥ ")
    assert abs(float(re.search(r"k ≥ ([0-9.]+)", text).group(1)) - threshold) <= 0.2 / 2**steps


def test_a_third_verdict_between_two_splits_the_bracket():
    """not supported below 0.3, inconclusive in [0.3, 0.45), supported from 0.45: both
    changes are found inside one grid step, and the sentence names the supported one."""

    def evaluate(values):
        x = values["k"]
        v = NOT_SUPPORTED if x < 0.3 else INCONCLUSIVE if x < 0.45 else SUPPORTED
        return Outcome(v, x, x - 0.1, x + 0.1, "known", 0.5)

    m = map_1d(evaluate, "h", "k", [0.0, 0.6, 1.0], 1.0, 5)
    assert [(f.below, f.above) for f in m.flips] == [(NOT_SUPPORTED, INCONCLUSIVE),
                                                      (INCONCLUSIVE, SUPPORTED)]
    assert m.flips[0].low < 0.3 <= m.flips[0].high
    assert m.flips[1].low < 0.45 <= m.flips[1].high
    assert "supported while k ≥ 0.4" in sentence(m, None)
    assert "inconclusive below" in sentence(m, None)


def test_changes_beyond_the_nearest_ones_are_named_too():
    """Supported in [0.3, 0.5) and from 0.8 on, with the rig value 0.4: the sentence
    gives the band, and then the verdicts farther out on each side."""

    def evaluate(values):
        x = values["k"]
        v = (NOT_SUPPORTED if x < 0.1 else INCONCLUSIVE if x < 0.3 else SUPPORTED if x < 0.5
             else INCONCLUSIVE if x < 0.8 else SUPPORTED)
        return Outcome(v, x, x - 0.1, x + 0.1, "known", 0.5)

    m = map_1d(evaluate, "h", "k", [0.0, 0.2, 0.4, 0.6, 0.9, 1.0], 0.4, 5)
    assert [f.above for f in m.flips] == [INCONCLUSIVE, SUPPORTED, INCONCLUSIVE, SUPPORTED]
    text = sentence(m, None)
    band = re.search(r"supported while ([0-9.]+) ≤ k ≤ ([0-9.]+) ", text)
    assert band, text
    assert abs(float(band.group(1)) - 0.3) <= 0.2 / 2**5
    assert abs(float(band.group(2)) - 0.5) <= 0.2 / 2**5
    then = re.search(r"then not supported below (0\.\d+), supported above (0\.\d+);", text)
    assert then, text
    assert abs(float(then.group(1)) - 0.1) <= 0.2 / 2**5
    assert abs(float(then.group(2)) - 0.8) <= 0.3 / 2**5


def test_a_band_gets_both_ends_and_the_whole_range_says_so():
    def band(values):
        x = values["k"]
        v = SUPPORTED if 0.25 <= x <= 0.75 else NOT_SUPPORTED
        return Outcome(v, 0.0, -0.1, 0.1, "known", 0.5)

    m = map_1d(band, "h", "k", list(np.linspace(0, 1, 5)), 0.5, 4)
    text = sentence(m, None)
    assert re.search(r"supported while 0\.2\d* ≤ k ≤ 0\.7\d*", text), text
    flat = map_1d(lambda v: Outcome(SUPPORTED, 1.0, 0.9, 1.1, "known", 0.01), "h", "k",
                  [0.0, 1.0], 1.0, 3)
    assert "over the whole range mapped, k from 0 to 1" in sentence(flat, None)


def test_a_2d_map_of_a_known_boundary():
    def evaluate(values):
        a, b = values["a"], values["b"]
        return Outcome(SUPPORTED if a + b >= 1 else NOT_SUPPORTED, a + b - 1, 0, 0, "known", 0)

    t = map_2d(evaluate, "h", ("a", [0.0, 0.5, 1.0]), ("b", [0.0, 0.5, 1.0]))
    assert len(t) == 9
    expected = (t["value_1"] + t["value_2"] >= 1).map({True: SUPPORTED, False: NOT_SUPPORTED})
    assert (t["verdict"] == expected).all()


def test_the_flat_summary_gives_the_known_changes_nearest_the_rig_value(tmp_path):
    """A band supported on [0.25, 0.75] with the rig at 0.5: the change below lies in
    (low, high] around 0.25 and the one above around 0.75; a mechanism whose verdict
    never changes has no flip bounds; the grid values the rig rejects and the FCE
    runs (the evaluator's calls) are counted. Every value is a scalar, and the
    bounds are those of ``summary.json``."""
    from toothpbd.experiments.robustness import RobustnessMaps
    from toothpbd.pipeline.summary import robustness_summary, write_summary

    calls: list[dict] = []

    def band(values):
        calls.append(values)
        x = next(iter(values.values()))
        v = SUPPORTED if 0.25 <= x <= 0.75 else NOT_SUPPORTED
        return Outcome(v, 0.0, -0.1, 0.1, "known", 0.5)

    steps = 4
    k = map_1d(band, "h", "k", list(np.linspace(0, 1, 5)), 0.5, steps,
               {1.5: "above the rig's bound", 1.25: "above the rig's bound"})
    flat_map = map_1d(band, "h", "j", [0.3, 0.7], 0.5, steps)
    pair = map_2d(band, "h", ("k", [0.0, 0.5]), ("j", [0.5, 1.0]))
    maps = RobustnessMaps("h", [k, flat_map], [pair], [sentence(k, None)])
    s = maps.to_dict()
    flat = robustness_summary(s)
    path = write_summary(flat, tmp_path / "h.json")
    assert json.loads(path.read_text()) == flat
    assert all(v is None or isinstance(v, int | float | str) for v in flat.values())
    assert flat["k_flip_below_low"] < 0.25 <= flat["k_flip_below_high"]
    assert flat["k_flip_above_low"] <= 0.75 < flat["k_flip_above_high"]
    for side in ("below", "above"):
        assert flat[f"k_flip_{side}_high"] - flat[f"k_flip_{side}_low"] == \
            pytest.approx(0.25 / 2**steps)
    assert flat["k_verdict_at_rig"] == SUPPORTED and flat["k_rig_value"] == 0.5
    assert flat["k_flips"] == 2
    assert (flat["k_grid_rejected"], flat["k_grid_rejected_values"]) == (2, "1.25, 1.5")
    assert [flat[f"j_flip_{side}_{end}"] for side in ("below", "above")
            for end in ("low", "high")] == [None] * 4
    assert flat["j_flips"] == 0 and flat["j_grid_rejected_values"] is None
    assert flat["fce_runs"] == len(calls) == 5 + 2 * steps + 3 + 4
    assert flat["k_points"] + flat["j_points"] + 4 == len(calls)
    assert (flat["hypothesis"], flat["mechanisms"], flat["pairs"]) == ("h", 2, 1)
    (mk, _) = s["mechanisms"]
    assert [(flat["k_flip_below_low"], flat["k_flip_below_high"]),
            (flat["k_flip_above_low"], flat["k_flip_above_high"])] == \
        [(pytest.approx(f["low"], rel=1e-6), pytest.approx(f["high"], rel=1e-6))
         for f in mk["flips"]]


# ----------------------------------------------------------- reading experiments


def test_outcome_of_takes_the_test_and_a_continuous_effect_when_there_is_one():
    cfg = default_config("hypothesis=h1_working_policy")
    r = one_arm(15, 20, 0.5, "above", 0.05)
    metrics = {"verdict": r.verdict, "test": r.to_dict(), "p0": cfg.hypothesis.p0}
    o = outcome_of(metrics)
    assert o.verdict == SUPPORTED and o.effect == pytest.approx(0.25)
    assert o.low == pytest.approx(r.rates[0].low - 0.5)
    assert o.high == pytest.approx(r.rates[0].high - 0.5)
    metrics["continuous"] = {"estimate": 0.1, "low": 0.02, "high": 0.3, "verdict": SUPPORTED}
    metrics["test"] = {**metrics["test"], "effect_low": 0.1, "effect_high": 0.4}
    o = outcome_of(metrics)
    assert (o.low, o.high, o.ci) == (0.1, 0.4, "test")
    assert o.extra["continuous_estimate"] == 0.1
    c = np.array([True] * 8 + [False] * 12)
    t = np.array([True] * 2 + [False] * 18)
    p = paired(c, t, "below", 0.05, 0.25)
    o = outcome_of({"verdict": p.verdict, "test": p.to_dict(), "p0": None})
    assert o.effect == pytest.approx(0.3) and o.low < 0.3 < o.high


def test_a_loose_verdict_carries_whether_it_holds_within_the_loose_margin(models_dir):
    """A criterion on loosened: the outcome says whether the verdict stays with the loose
    ratio moved by fce.loose_margin (the metrics' loose_threshold); another criterion's
    says nothing of it."""
    cfg = default_config("hypothesis=h1_working_policy")
    r = one_arm(15, 20, 0.5, "above", 0.05)
    metrics = {"verdict": r.verdict, "test": r.to_dict(), "p0": cfg.hypothesis.p0}
    assert "loose_threshold_holds" not in outcome_of(metrics).extra
    for holds in (True, False):
        o = outcome_of(metrics | {"loose_threshold": {"margin": 0.02, "holds": holds}})
        assert o.extra["loose_threshold_holds"] is holds
    # a whole FCE on loosened (H3) and one on gum damage, an observation (H6)
    for name, loose in (("h3_fz_crucial", True), ("h6_large_goals_gum", False)):
        c = default_config(f"hypothesis={name}", "hypothesis.trials=5")
        o = fce_evaluator(fce_run(c, 1), models_dir)({})
        assert ("loose_threshold_holds" in o.extra) is loose


def test_a_map_counts_the_points_whose_verdict_holds_within_the_loose_margin():
    """Holding below 0.5 only, on a grid of 6 points and 2 bisection steps: the summary
    counts the grid points below 0.5 among the grid's; a map without the column, None."""
    from toothpbd.experiments.robustness import RobustnessMaps
    from toothpbd.pipeline.summary import robustness_summary

    def evaluate(values):
        x = values["k"]
        v = NOT_SUPPORTED if x < 0.3 else SUPPORTED
        return Outcome(v, x, x - 0.1, x + 0.1, "known", 0.5,
                       {"loose_threshold_holds": bool(x < 0.5)})

    m = map_1d(evaluate, "h", "k", [0.0, 0.2, 0.4, 0.6, 0.8, 1.0], 0.4, 2)
    held = RobustnessMaps("h", [m], [], []).to_dict()["mechanisms"][0]["loose_threshold_holds"]
    assert held == {"k": 3, "n": 6}             # 0, 0.2 and 0.4 of the grid; not the
    assert len(m.rows) == 6 + 2                 # bisection's points near 0.3
    plain = map_1d(threshold_world(0.5), "h", "j", [0.0, 1.0], 0.4, 0)
    s = RobustnessMaps("h", [m, plain], [], []).to_dict()
    assert s["mechanisms"][1]["loose_threshold_holds"] is None
    # the flat summary DVC compares carries the same counts, None for the plain map
    flat = robustness_summary(s)
    assert (flat["k_loose_threshold_holds"], flat["k_loose_threshold_points"]) == (3, 6)
    assert (flat["j_loose_threshold_holds"], flat["j_loose_threshold_points"]) == (None, None)
    # the report gives the margin the map ran with, and the count
    from toothpbd.reporting.robustness import report_section
    s = RobustnessMaps("h", [m], [], [], {"loose_margin": 0.03}).to_dict()
    assert ("with the loose ratio moved by fce.loose_margin = 0.03 either way, the verdict "
            "holds at 3 of the 6 grid points of k") in report_section([s], [])
    # and a hypothesis's own line words the margin the same way
    from toothpbd.reporting.report import loose_threshold_lines
    (line,) = loose_threshold_lines({"loose_slope_ratio": 0.35, "loose_threshold": {
        "margin": 0.03, "holds": False, "near": {"a": 2},
        "verdicts": {"low": "inconclusive", "low_ratio": 0.32, "high": "supported",
                     "high_ratio": 0.38}}})
    assert line.startswith("- the loose ratio moved by fce.loose_margin = 0.03 either way "
                           "(about one tooth's slope-ratio error): inconclusive at 0.32, "
                           "supported at 0.38; the verdict does not hold"), line


def test_an_unbounded_continuous_interval_reads_the_same_from_the_metrics_file(tmp_path):
    """Three slope ratios bound no 90 % interval (the signed-rank test's critical value
    exceeds the Walsh averages): ±inf in memory, null in the JSON the stage writes; the
    map's row is the same from either."""
    from toothpbd.experiments.stats import shift
    from toothpbd.io import write_json

    r = one_arm(2, 3, 0.5, "above", 0.05)
    cont = shift("slope_ratio", "less", 0.05, values=np.array([0.2, 0.3, 0.5]),
                 reference=0.35)
    assert (cont.low, cont.high) == (-math.inf, math.inf)
    metrics = {"verdict": r.verdict, "test": r.to_dict(), "p0": 0.5,
               "continuous": cont.to_dict()}
    read = json.loads(write_json(metrics, tmp_path / "m.json").read_text())
    assert read["continuous"]["low"] is None and read["continuous"]["high"] is None
    assert outcome_of(read).extra == outcome_of(metrics).extra
    assert outcome_of(read).extra["continuous_low"] == -math.inf


def test_the_mechanisms_a_shipped_hypothesis_names():
    rig = default_config().rig
    got = {p.stem: mechanisms_of(default_config(f"hypothesis={p.stem}").hypothesis, rig)
           for p in sorted((REPO / "conf" / "hypothesis").glob("*.yaml"))}
    assert got["h3_fz_crucial"] == ["fz_damage_effect"]
    assert got["h1_working_policy"] == ["plastic_damage_rate", "fz_damage_effect"]
    assert got["h6_large_goals_gum"] == ["gum_angle_lingual_rad", "gum_angle_buccal_rad"]
    assert got["h2_fy_natural_reaction"] == ["fz_fy_coupling"]
    assert all(got.values()), got   # every shipped hypothesis names at least one


def test_a_misspelled_rig_key_in_depends_on_is_an_error_naming_the_key_it_resembles(capsys):
    from dataclasses import replace

    from toothpbd.errors import ConfigError

    cfg = default_config("hypothesis=h1_working_policy")
    h = replace(cfg.hypothesis, depends_on=["rig: fz_damage_effect, plastic_damage_rat (typo)"])
    with pytest.raises(ConfigError) as err:
        mechanisms_of(h, cfg.rig)
    assert err.value.key == "hypothesis.depends_on[0]"
    assert "'plastic_damage_rat'" in str(err.value) and "'plastic_damage_rate'" in str(err.value)
    # prose around the keys stays prose: |F_z| (h5) is no misspelled key
    h = replace(cfg.hypothesis, depends_on=["rig: fz_damage_effect depends on |F_z| only"])
    assert mechanisms_of(h, cfg.rig) == ["fz_damage_effect"]
    # reproduce and plan refuse it too, before any trial (check_hypothesis_file)
    from toothpbd.cli import main
    from toothpbd.pipeline.reproduce import check_hypothesis_file

    typo = replace(cfg, hypothesis=replace(cfg.hypothesis, depends_on=["rig: fz_damage_efect"]))
    with pytest.raises(ConfigError) as err:
        check_hypothesis_file(typo, "h1_working_policy")
    assert "did you mean 'fz_damage_effect'" in str(err.value)
    assert main(["plan", "h1_working_policy", "-o",
                 "hypothesis.depends_on=[rig: fz_damage_efect]"]) == 2
    assert "config key hypothesis.depends_on[0]" in capsys.readouterr().err


@pytest.mark.parametrize(("entry", "words"), [
    ("rig: fz_damage, plastic_damage_rate", "'fz_damage' is not a rig key a map can scale"),
    ("rig: fzdamageeffect", "did you mean 'fz_damage_effect'?"),
    ("rig: sensor.force_noise_N", "not the sensor's or the demonstrator's"),
])
def test_a_word_written_as_a_rig_key_that_is_none_is_an_error(entry, words):
    """It would drop a mechanism from the map unnoticed; ``Rig:`` is ``rig:``, and
    symbols (``F_z``) and abbreviations (``e.g.``) stay prose."""
    from dataclasses import replace

    from toothpbd.errors import ConfigError

    cfg = default_config("hypothesis=h1_working_policy")
    with pytest.raises(ConfigError) as err:
        mechanisms_of(replace(cfg.hypothesis, depends_on=[entry]), cfg.rig)
    assert words in str(err.value) and err.value.key == "hypothesis.depends_on[0]"
    prose = replace(cfg.hypothesis,
                    depends_on=["Rig: e.g. the F_z effect, fz_damage_effect"])
    assert mechanisms_of(prose, cfg.rig) == ["fz_damage_effect"]


def test_grids_scale_the_rig_value_or_take_the_given_values():
    cfg = default_config()
    r = cfg.robustness
    g = grid(cfg.rig, "fz_damage_effect", r.scales, r.values)
    assert 0.9 in g and 0.0 in g and len(g) == len(r.scales)
    assert grid(cfg.rig, "plastic_bone_stiffness_Nm_per_rad", r.scales, r.values)[0] == 0.0
    side = with_value(cfg.rig, "plastic.yield_fraction", 0.5)
    assert rig_value(side, "plastic.yield_fraction") == 0.5
    assert rig_value(side, "pig_lingual.yield_fraction") == cfg.rig.pig_lingual.yield_fraction


def test_a_stiffer_tooth_is_a_rig_world_the_robot_runs_though_the_demonstrator_could_not():
    """Four times the plastic tooth's stiffness lowers its fracture angle below the
    demonstrator's goals, which refuses the world for demonstrating on it; the FCE's robot
    runs its own policies there, so a map and a stage accept it."""
    from toothpbd.config.schema import check_config
    from toothpbd.errors import ConfigError
    from toothpbd.world.params import check_rig

    cfg = default_config("rig.plastic.stiffness_Nm_per_rad=44")
    with pytest.raises(ConfigError) as info:
        check_config(cfg)
    assert info.value.key == "demonstrator.plastic_lingual_goal_rad"
    check_config(cfg, demonstrating=False)
    base = default_config()
    maps = robustness_maps(fce_run(base, 1),
                           lambda values: Outcome(SUPPORTED, 0.0, 0.0, 0.0, "ci", 0.01),
                           ["plastic.stiffness_Nm_per_rad"], [1.0, 4.0], {}, 0, [], 0, {})
    assert maps.maps[0].rows["value"].tolist() == [11.0, 44.0], maps.maps[0].rows
    assert not maps.maps[0].skipped
    check_rig(with_value(base.rig, "plastic.stiffness_Nm_per_rad", 44.0), base.demonstrator,
              demonstrating=False)


def test_the_rig_values_set_from_the_thesis_are_marked_in_conf_and_docs():
    """robustness.set_from_thesis holds the rig's own values, and docs/rig.md marks each
    of them "FCE outcome"."""
    rig_yaml = yaml.safe_load((REPO / "conf" / "rig" / "default.yaml").read_text())
    marked = default_config().robustness.set_from_thesis
    assert len(marked) >= 5
    doc = (REPO / "docs" / "rig.md").read_text()
    for key, setting in marked.items():
        assert rig_yaml[key] == pytest.approx(setting.value), key
        assert re.search(rf"`{key}`[^\n]*\*\*FCE outcome\*\*", doc), key


# ---------------------------------------------------------------- on the rig


@pytest.fixture(scope="module")
def models_dir(tmp_path_factory) -> Path:
    return write_policy(tmp_path_factory.mktemp("models"))


def test_h2_flips_where_the_rigs_coupling_crosses_its_criterion(models_dir):
    """H2 counts trials whose F_y-per-F_z ratio is at least 1/3, and that ratio measures
    the rig's fz_fy_coupling: by construction the verdict turns to supported where the
    coupling crosses 1/3, up to the measurement's spread. Mapped on a grid of step 0.1
    (10 trials), the located change lies within one grid step of 1/3."""
    cfg = default_config("hypothesis=h2_fy_natural_reaction", "hypothesis.trials=10")
    run = fce_run(cfg, cfg.execution.n_jobs)
    values = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    maps = robustness_maps(run, fce_evaluator(run, models_dir), ["fz_fy_coupling"], [1.0],
                           {"fz_fy_coupling": values}, 2, [], 2,
                           cfg.robustness.set_from_thesis)
    m = maps.maps[0]
    assert m.verdict_at(0.1) != SUPPORTED and m.verdict_at(0.6) == SUPPORTED
    to_support = [f for f in m.flips if f.above == SUPPORTED]
    assert len(to_support) == 1
    assert abs(to_support[0].value - 1 / 3) <= 0.1
    assert "set from the thesis" in maps.sentences[0]


def test_toothpbd_robustness_writes_the_table_the_figure_and_the_sentences(tmp_path,
                                                                          models_dir):
    from toothpbd.cli import main

    out = tmp_path / "maps"
    code = main(["robustness", "h4_residual_fz", "--out", str(out),
                 "-o", f"paths.models_dir={models_dir}", "-o", "hypothesis.trials=5",
                 "-o", "robustness.scales=[0.0,1.0]", "-o", "robustness.bisection_steps=0",
                 "--pair", "rocking_fz_N_per_Nm", "fz_fy_coupling",
                 "-o", "robustness.pair_points=2", "-o", "rig.damage_rate=2.0"])
    assert code == 0
    d = out / "h4_residual_fz"
    table = pd.read_parquet(d / "map.parquet")
    assert list(table["value"]) == [0.0, 1.5] and set(table["mechanism"]) == {
        "rocking_fz_N_per_Nm"}
    assert {"verdict", "effect", "low", "high"} <= set(table.columns)
    summary = json.loads((d / "summary.json").read_text())
    assert summary["sentences"][0].startswith("h4_residual_fz: ")
    # the conditions it holds under: the trials, the seed, the settings changed
    assert summary["sentences"][0].endswith(
        "; 5 trials per arm, seed 0, with rig.damage_rate=2.0).")
    assert summary["conditions"] == {"trials_per_arm": 5, "seed": 0,
                                     "changed": ["rig.damage_rate=2.0"],
                                     "loose_margin": default_config().fce.loose_margin}
    assert (d / "map.png").stat().st_size > 10_000
    pair = pd.read_parquet(d / "pair_rocking_fz_N_per_Nm__fz_fy_coupling.parquet")
    assert len(pair) == 4
    assert (d / "pair_rocking_fz_N_per_Nm__fz_fy_coupling.png").exists()


def test_the_report_section_gives_the_sentences_and_the_plans():
    from toothpbd.experiments.planning import plan_hypothesis
    from toothpbd.reporting.robustness import report_section

    cfg = default_config("hypothesis=h3_fz_crucial", "plan.simulations=0")
    plan = plan_hypothesis(cfg.hypothesis, 0.05, cfg.plan).to_dict()
    m = map_1d(threshold_world(0.3), "h3_fz_crucial", "fz_damage_effect",
               [0.0, 0.45, 0.9], 0.9, 2)
    summary = {"hypothesis": "h3_fz_crucial",
               "sentences": [sentence(m, cfg.robustness.set_from_thesis["fz_damage_effect"])]}
    text = report_section([summary], [plan], {"h3_fz_crucial": "robustness/h3.png"},
                          ["h2_fy_natural_reaction"])
    assert "No robustness map for h2_fy_natural_reaction" in text
    assert "supported while fz_damage_effect ≥" in text and "set from the thesis" in text
    assert "![robustness map of h3_fz_crucial](robustness/h3.png)" in text
    assert "| h3_fz_crucial | mcnemar |" in text and "0.8: 37" in text


def test_the_calibration_section_cites_the_rates_with_their_intervals():
    from scipy.stats import binomtest

    from toothpbd.reporting.robustness import calibration_section

    null, eff = binomtest(9, 212).proportion_ci(0.95), binomtest(180, 205).proportion_ci(0.95)
    summary = {"alpha": 0.05, "level": 0.95, "n_null_worlds": 212, "false_supported": 9,
               "false_support_rate": 9 / 212, "false_support_ci_low": null.low,
               "false_support_ci_high": null.high, "n_effect_worlds": 205, "supported": 180,
               "power": 180 / 205, "power_ci_low": eff.low, "power_ci_high": eff.high,
               "planned_power_median": 0.91, "planned_power_mean": 0.88,
               "worlds_planned": 417, "complete": True,
               "commit": "0123456789abcdef", "dirty": False}
    text = calibration_section(summary, "benchmarks/results/calibration.json")
    assert "Over 212 null worlds" in text and "supported\" in 9" in text
    assert f"{9 / 212:.3f} (95 % Clopper–Pearson interval [{null.low:.3f}, {null.high:.3f}]" \
        in text
    assert f"a power of {180 / 205:.3f} ([{eff.low:.3f}, {eff.high:.3f}])" in text
    assert "expects 0.880 (its mean; median 0.910)" in text
    # a run without effect worlds stores its power as null
    none = calibration_section(summary | {"n_effect_worlds": 0, "power": None,
                                          "planned_power_mean": None}, "x.json")
    assert "No effect worlds were run." in none and "Over 212 null worlds" in none
    assert "commit 0123456789ab; docs/planning.md" in text and "partial" not in text
    partial = calibration_section(summary | {"complete": False}, "x.json")
    assert "a partial run of 417 planned worlds" in partial
    assert "No calibration result (x.json is missing" in calibration_section(None, "x.json")
    detail = {"null": {"by_hypothesis": {"h3": {"k": 9, "n": 212, "rate": 9 / 212,
                                                 "ci_low": null.low, "ci_high": null.high}}},
              "effect": {"by_hypothesis": {}}}
    table = calibration_section(summary, "x.json", detail)
    assert f"| h3 | 9/212 = {9 / 212:.3f} [{null.low:.3f}, {null.high:.3f}] | – |" in table


def test_the_report_says_where_a_loose_verdict_holds_within_the_margin():
    from toothpbd.reporting.robustness import calibration_section, report_section

    summary = {"alpha": 0.05, "level": 0.95, "n_null_worlds": 0, "n_effect_worlds": 0,
               "commit": "0123456789abcdef", "dirty": False}

    def r(k, n):
        return {"k": k, "n": n, "rate": k / n if n else math.nan}

    detail = {"null": {}, "effect": {},
              "loose_threshold": {"null": r(90, 120), "effect": r(40, 80),
                                  "null_supported": r(1, 6), "effect_supported": r(0, 0)}}
    text = calibration_section(summary, "x.json", detail)
    assert "holds in 90 of 120 (0.75) null worlds and 40 of 80 (0.50) effect worlds" in text
    assert "of those supported, in 1 of 6 (0.17) null and 0 of 0 effect worlds" in text
    # a result that does not record the margin names the key; one that does, its value
    assert "moved by fce.loose_margin either way (about one tooth's" in text
    detail["loose_margin"] = 0.02
    text = calibration_section(summary, "x.json", detail)
    assert "moved by fce.loose_margin = 0.02 either way (about one tooth's" in text
    assert "holds in 90 of 120 (0.75) null worlds" in text
    assert "loose ratio moved" not in calibration_section(summary, "x.json", {})
    maps = [{"hypothesis": "h3", "sentences": ["h3: supported while k ≥ 1"],
             "mechanisms": [{"mechanism": "k", "loose_threshold_holds": {"k": 3, "n": 8}},
                            {"mechanism": "j", "loose_threshold_holds": None}]}]
    text = report_section(maps, [])
    assert "the verdict holds at 3 of the 8 grid points of k" in text
    assert "points of j" not in text


def test_a_hypothesis_named_for_the_stage_must_have_a_file(tmp_path):
    from toothpbd.errors import ConfigError
    from toothpbd.pipeline.robustness import check_hypothesis_names, mechanisms

    ok = default_config("hypothesis=h3_fz_crucial",
                        "++robustness.mechanisms.h3_fz_crucial=[damage_rate]")
    check_hypothesis_names(ok)
    assert mechanisms(ok) == ["fz_damage_effect", "damage_rate"]
    for group, value in (("mechanisms", "[damage_rate]"),
                         ("pairs", "[[damage_rate,fz_damage_effect]]")):
        typo = default_config(f"++robustness.{group}.h3_fz_crucal={value}")
        with pytest.raises(ConfigError, match=f"robustness.{group}.h3_fz_crucal"):
            check_hypothesis_names(typo)
        # a lab's hypothesis is known in the folders of its search path
        lab = tmp_path / group / "hypothesis"
        lab.mkdir(parents=True)
        (lab / "h3_fz_crucal.yaml").write_text("name: h3_fz_crucal\n")
        check_hypothesis_names(typo, [REPO / "conf/hypothesis", lab])


def test_toothpbd_robustness_refuses_a_pair_of_one_mechanism_before_any_run(tmp_path,
                                                                             capsys):
    from toothpbd.cli import EXIT_USAGE, main

    out = tmp_path / "maps"
    code = main(["robustness", "h4_residual_fz", "--out", str(out),
                 "--pair", "damage_rate", "damage_rate"])
    assert code == EXIT_USAGE
    assert "--pair damage_rate damage_rate: a 2-D map needs two different mechanisms" \
        in capsys.readouterr().err
    assert not out.exists()


def test_a_mechanism_nearly_a_rig_key_names_the_key_meant():
    from toothpbd.errors import ConfigError
    from toothpbd.experiments.robustness import check_mechanism

    rig = default_config().rig
    with pytest.raises(ConfigError, match=r"did you mean 'plastic\.yield_fraction'\?"):
        check_mechanism(rig, "plastic.yield_fractio")
    with pytest.raises(ConfigError) as info:
        check_mechanism(rig, "sensor_noise")
    assert "did you mean" not in str(info.value)
