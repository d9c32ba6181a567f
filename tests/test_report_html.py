"""``reports/fce.html`` (``report_page``): each hypothesis's section keeps its own
robustness sentence and map, and the report's closing sections appear once."""

from __future__ import annotations

import base64
import html
import json
import re

import pandas as pd

from conftest import default_config
from toothpbd.experiments.robustness import Outcome, RobustnessMaps, map_1d, sentence
from toothpbd.experiments.stats import NOT_SUPPORTED, SUPPORTED, one_arm
from toothpbd.pipeline.robustness import write_maps
from toothpbd.reporting.report import write_report
from toothpbd.reporting.report_html import report_page
from toothpbd.reporting.robustness import MAP_FIGURE, load_robustness

#: hypothesis → its mechanism and the value above which its verdict is supported
MAPPED = {"h2_fy_natural_reaction": ("fz_fy_coupling", 0.33),
          "h3_fz_crucial": ("fz_damage_effect", 0.45)}
#: a hypothesis without a robustness map
UNMAPPED = "h6_large_goals_gum"
#: trials meeting the criterion, of 20: one hypothesis of each verdict
MET = {"h2_fy_natural_reaction": 9, "h3_fz_crucial": 15, UNMAPPED: 2}


def fce_metrics(name: str, met: int, trials: int = 20) -> dict:
    """The metrics ``reproduce`` writes for a one-arm hypothesis (``metrics/fce/<h>.json``)
    whose arm met the criterion in ``met`` of ``trials`` trials, tested by the real test."""
    h = default_config(f"hypothesis={name}").hypothesis
    result = one_arm(met, trials, 0.3, "above", 0.05)
    arm = {"policy": {"goal_scale": 1.0}, "trials": trials, "analysed": trials, "met": met,
           "loosened": met, "extracted": 0, "gum_damage": 0, "root_fracture": 0,
           "iterations_until_loose_median": None, "slope_ratio_median": None,
           "fy_trend_ratio_median": None, "fz_residual_N_median": None,
           "fz_mode": "periodic"}
    return {"hypothesis": name, "statement": h.statement, "section": h.section,
            "factor": h.factor, "criterion": {"measure": "loosened", "op": None,
                                              "threshold": None},
            "prediction": "above", "p0": 0.3, "paired": False, "trials_per_arm": trials,
            "alpha": 0.05, "arms": {"working": arm}, "test": result.to_dict(),
            "verdict": result.verdict, "continuous": None,
            "thesis": {"result": "", "verdict": "", "counts": [], "test": None},
            "depends_on": list(h.depends_on), "pairs_used": None}


def threshold_world(threshold: float):
    """Supported once the mechanism exceeds ``threshold``, not supported below."""

    def evaluate(values: dict[str, float]) -> Outcome:
        x = next(iter(values.values()))
        return Outcome(SUPPORTED if x > threshold else NOT_SUPPORTED, x - threshold,
                       x - threshold - 0.1, x - threshold + 0.1, "known", 0.5)

    return evaluate


def sections(page: str) -> dict[str, list[str]]:
    """Every heading of ``page`` (h1–h3, as text) with the text up to the next heading
    (tags removed), once per time the heading occurs."""
    out: dict[str, list[str]] = {}
    pieces = re.split(r"<h[1-3]>(.*?)</h[1-3]>", page)
    for head, text in zip(pieces[1::2], pieces[2::2], strict=True):
        out.setdefault(html.unescape(head), []).append(text)
    return out


def plain(fragment: str) -> str:
    return html.unescape(re.sub(r"<[^>]+>", "", fragment))


def test_each_hypothesis_keeps_its_own_robustness_and_calibration_comes_once(tmp_path):
    cfg = default_config()
    names = [*MAPPED, UNMAPPED]
    results = {name: {"metrics": fce_metrics(name, MET[name]),
                      "trials": pd.DataFrame(), "commands": pd.DataFrame(),
                      "samples": pd.DataFrame()} for name in names}
    # the robustness stage's files of the mapped hypotheses, and a calibration result
    root = tmp_path / "robustness"
    sentences = {}
    for name, (mechanism, threshold) in MAPPED.items():
        m = map_1d(threshold_world(threshold), name, mechanism, [0.0, 0.5, 1.0], 1.0, 2)
        text = sentence(m, cfg.robustness.set_from_thesis.get(mechanism))
        sentences[name] = text
        write_maps(RobustnessMaps(name, [m], [], [text]), root / name, name)
    calibration = tmp_path / "calibration.json"
    calibration.write_text(json.dumps({"summary": {
        "alpha": 0.05, "level": 0.95, "n_null_worlds": 212, "false_supported": 9,
        "false_support_rate": 9 / 212, "false_support_ci_low": 0.02,
        "false_support_ci_high": 0.08, "n_effect_worlds": 0, "supported": 0, "power": None,
        "power_ci_low": None, "power_ci_high": None, "planned_power_median": None,
        "planned_power_mean": None, "worlds_planned": 212, "complete": True,
        "commit": "0123456789abcdef", "dirty": False}}))
    maps = load_robustness(root, names, calibration)
    assert maps.missing == [UNMAPPED]
    pngs = {name: (root / name / MAP_FIGURE).read_bytes() for name in MAPPED}
    assert len(set(pngs.values())) == len(pngs)   # each map is told apart by its bytes
    out = tmp_path / "reports"
    write_report(results, out, None, "figures", maps)
    page = report_page(results, (out / "fce.md").read_text(encoding="utf-8"), out, 1000)

    found = sections(page)
    own = {name: text.removeprefix(f"{name}: ") for name, text in sentences.items()}
    for name in names:
        (body,) = found[name]                      # the hypothesis's section, once
        text = plain(body)
        assert f"Interactive: {name} " in text
        for other in names:
            if other != name:
                assert f"Interactive: {other} " not in text, (name, other)
        for other, sent in own.items():
            assert (f"over the rig's mechanisms: {sent}" in text) == (other == name), \
                (name, other)
        assert "data:image/png" not in body        # the maps are in their own sections
    for name in MAPPED:
        (body,) = found[f"{name} over the rig's mechanisms"]
        text = plain(body)
        assert sentences[name] in text
        assert not any(sentences[other] in text for other in MAPPED if other != name)
        (img,) = re.findall(r'<img src="data:image/png;base64,([^"]+)" alt="([^"]*)" '
                            r'title="([^"]*)">', body)
        assert base64.b64decode(img[0]) == pngs[name]
        assert img[1:] == (f"robustness map of {name}", f"figures/robustness_{name}.png")
    assert len(found["Robustness of the verdicts"]) == 1
    assert plain(page).count(f"No robustness map for {UNMAPPED}") == 1
    assert not any(UNMAPPED in head for head in found if head != UNMAPPED)
    (calib,) = found["Calibration of the verdicts"]
    assert "Over 212 null worlds" in plain(calib)
    assert plain(page).count("Over 212 null worlds") == 1
    assert list(found).index("Calibration of the verdicts") == len(found) - 1


def test_an_arm_with_trials_left_out_says_how_many_the_test_used(tmp_path):
    """A hypothesis file without the optional section and factor prints neither, and an
    arm whose measure some trials lack says how many trials the test has."""
    from toothpbd.reporting.report import markdown

    m = fce_metrics(UNMAPPED, 2, trials=10)
    m.update(section="", factor="")
    m["arms"]["working"].update(not_measured=8, met=0)
    m["criterion"]["measure"] = "iterations_until_loose"
    results = {UNMAPPED: {"metrics": m}}
    text = markdown(results, [])
    assert "(Sec )" not in text and "- factor:" not in text
    assert ("10/10 analysed, 2 with `iterations_until_loose` measured (the others are not "
            "in the test)") in text
    m["arms"]["working"]["not_measured"] = 0
    assert "measured (the others" not in markdown(results, [])


def test_an_arm_line_says_how_many_teeth_got_loose_and_their_km_median(tmp_path):
    """The report's arm line: the teeth that loosened or came out, of those whose slope
    was measured, and the Kaplan–Meier median (not the median of the loose alone)."""
    name = UNMAPPED
    metrics = fce_metrics(name, MET[name])
    arm = metrics["arms"]["working"]
    arm.update(iterations_until_loose_median=16.0, iterations_until_loose_reached=6,
               iterations_until_loose_not_reached=14, iterations_until_loose_km_median=None)
    results = {name: {"metrics": metrics, "trials": pd.DataFrame(),
                      "commands": pd.DataFrame(), "samples": pd.DataFrame()}}
    write_report(results, tmp_path, None, "figures")
    text = (tmp_path / "fce.md").read_text(encoding="utf-8")
    assert "loose or out in 6/20 teeth (Kaplan–Meier median not reached;" in text
    assert "16" not in text.split("arm `working`")[1].split("\n")[0]
    arm.update(iterations_until_loose_reached=12, iterations_until_loose_not_reached=8,
               iterations_until_loose_km_median=9.0)
    write_report(results, tmp_path, None, "figures")
    text = (tmp_path / "fce.md").read_text(encoding="utf-8")
    assert "loose or out in 12/20 teeth (Kaplan–Meier median primitive 9;" in text
