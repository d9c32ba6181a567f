"""The analysis of Ch 4 on the default dataset, scored against the rig's truth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from conftest import CFG, TOPICS
from toothpbd.analysis.analyse import PRIMITIVE_COLUMNS, analyse_dataset, score_against_truth
from toothpbd.data.ingest import ingest_dataset
from toothpbd.data.recording import load_truths
from toothpbd.errors import RecordingError


@pytest.fixture(scope="module")
def ingested(default_dataset):
    return ingest_dataset(default_dataset, CFG.validation, CFG.repair, CFG.align, TOPICS)


@pytest.fixture(scope="module")
def result(ingested):
    return analyse_dataset(ingested.samples, ingested.setups, CFG.transform)


@pytest.fixture(scope="module")
def truths(default_dataset):
    return load_truths(default_dataset)


def test_control_variables_are_chosen_as_in_the_thesis(result):
    """Sec 6-1-2: O_x with fixed buccal and exploratory lingual goals on pig jaws,
    fixed goals on both sides of plastic jaws, and F_z."""
    c = result.control
    assert c["pig"]["lingual"]["choice"] == {"variable": "angle", "goal": "exploratory",
                                             "rule": 4}
    assert c["pig"]["buccal"]["choice"]["variable"] == "angle"
    assert c["pig"]["buccal"]["choice"]["goal"] == "fixed"
    for side in ("lingual", "buccal"):
        assert c["plastic"][side]["choice"]["variable"] == "angle"
        assert c["plastic"][side]["choice"]["goal"] == "fixed"
    assert c["pig"]["fz"]["control_variable"] and c["plastic"]["fz"]["control_variable"]


def test_feature_groups_of_table_4_1(result):
    f = result.features
    group = next(g for g in f["groups"] if "ox_rad" in g)
    assert {"ox_rad", "py_m", "pz_m"} <= set(group)
    assert "ox_rad" in f["representatives"]
    assert "fz_N" not in group and "fy_N" not in group
    names = f["variables"]
    r = f["correlation"]
    assert r[names.index("fy_N"), names.index("tx_Nm")] < -0.8
    assert abs(r[names.index("ox_rad"), names.index("fz_N")]) < 0.3
    assert {"oy_rad", "oz_rad", "px_m", "fx_N"} <= set(f["small_variance"])


def test_primitive_boundaries_match_the_truth(result, truths):
    scores = score_against_truth(result, truths, CFG.transform)
    assert scores["demos_scored"] == len(truths)
    assert scores["total"]["boundaries"]["f1"] >= 0.9
    for demo, s in scores["demos"].items():
        assert abs(s["trim_error_s"]["start"]) < 2.5, demo


def test_trimming_removes_approach_and_retreat(result, truths):
    """The 3-s approach and retreat go; the rocking stays (Fig 4-3)."""
    starts, ends = [], []
    for d in result.demos:
        q = d.qc
        assert q["samples_trimmed"] == q["samples_trimmed_start"] + q["samples_trimmed_end"]
        truth = truths[d.demo_id]["demonstrator"]
        starts.append(d.samples["t_s"].iloc[0] - truth["rock_start_s"])
        ends.append(d.samples["t_s"].iloc[-1] - truth["rock_end_s"])
    starts, ends = np.array(starts), np.array(ends)
    assert (starts > -2.5).all() and (starts < 1.5).all(), starts
    assert (ends < 2.5).all() and (ends > -2.0).all(), ends
    assert np.median(np.abs(starts)) < 1.5 and np.median(np.abs(ends)) < 1.5


def test_primitive_table(result):
    p = result.primitives
    assert list(p.columns) == list(PRIMITIVE_COLUMNS)
    assert set(p["side"]) == {"lingual", "buccal"}
    assert (p.loc[p["side"] == "lingual", "goal_rad"] > 0).all()
    assert (p["duration_s"] > 0).all() and (p["peak_speed_rad_s"] > 0).all()
    for _, g in p.groupby("demo_id"):
        assert (np.diff(g["t_start_s"]) > 0).all()
    # loosening: the buccal T_x–angle slope of the last primitives below the first ones
    drops = []
    for _, g in p[p["side"] == "buccal"].groupby("demo_id"):
        s = g["tx_slope_Nm_per_rad"].dropna().to_numpy()
        drops.append(np.mean(s[-3:]) < np.mean(s[:3]))
    assert np.mean(drops) >= 0.9


def test_rotation_centres_per_primitive_near_the_truth(result, truths):
    for d in result.demos:
        truth = truths[d.demo_id]["session"]["rotation_centre_tooth_m"]
        fit = d.qc["rotation_centre"]
        np.testing.assert_allclose([fit["centre_y_m"], fit["centre_z_m"]], truth[1:],
                                   atol=0.002, err_msg=d.demo_id)
        c = np.median(d.primitives[["centre_y_m", "centre_z_m"]].to_numpy(), axis=0)
        np.testing.assert_allclose(c, truth[1:], atol=0.008, err_msg=d.demo_id)


def test_changepoints_and_cracks_are_reported(result, truths):
    scores = score_against_truth(result, truths, CFG.transform)
    cracks = scores["total"]["cracks"]
    assert cracks["hits"] + cracks["misses"] == sum(
        len(t["events"].get("crack", [])) for t in truths.values()) - sum(
        1 for t in truths.values() for e in t["events"].get("crack", [])
        if not (result.samples[result.samples.demo_id == t["demo_id"]].t_s.min() <= e["t_s"]
                <= result.samples[result.samples.demo_id == t["demo_id"]].t_s.max()))
    assert cracks["precision"] > 0.3 and cracks["recall"] > 0.3
    cp = result.changepoints
    assert set(cp["kind"]) <= {"movement", "crack"}
    assert (cp.groupby("demo_id").size() > 0).all()


def _only(ingested, demo_id: str):
    s = ingested.samples[ingested.samples["demo_id"] == demo_id].reset_index(drop=True)
    return s, {demo_id: ingested.setups[demo_id]}


def test_demo_without_rocking_is_rejected_by_name(ingested):
    s, setups = _only(ingested, "pig_03")
    still = s.copy()
    first = still.iloc[0]
    for c in ("x_m", "y_m", "z_m", "a_rad", "b_rad", "c_rad"):
        still[c] = first[c] + np.random.default_rng(0).normal(0, 1e-6, len(still))
    with pytest.raises(RecordingError) as info:
        analyse_dataset(still, setups, CFG.transform)
    assert info.value.problems[0].file == "pig_03"
    assert info.value.codes & {"no_rocking", "over_trimmed", "too_few_primitives"}


def test_constant_channel_is_rejected_by_name(ingested):
    s, setups = _only(ingested, "pig_04")
    s = s.copy()
    for c in ("fx_N", "fy_N", "fz_N", "tx_Nm", "ty_Nm", "tz_Nm"):
        s[c] = 0.0
    with pytest.raises(RecordingError) as info:
        analyse_dataset(s, setups, CFG.transform)
    assert "constant_channel" in info.value.codes
    assert "pig_04" in str(info.value) and "fx_N" in str(info.value)


def test_single_primitive_is_rejected_or_excluded(ingested):
    s, setups = _only(ingested, "pig_05")
    t = s["t_s"].to_numpy()
    one = s[t < t[0] + 5.0].reset_index(drop=True)  # approach + the first push only
    with pytest.raises(RecordingError) as info:
        analyse_dataset(one, setups, CFG.transform)
    assert "pig_05" in str(info.value)
    both = pd.concat([one, _only(ingested, "pig_06")[0]], ignore_index=True)
    setups = {**setups, "pig_06": ingested.setups["pig_06"]}
    res = analyse_dataset(both, setups, replace(CFG.transform, exclude_bad_demos=True))
    assert list(res.excluded) == ["pig_05"]
    assert [d.demo_id for d in res.demos] == ["pig_06"]


def test_over_trimming_is_rejected(ingested):
    s, setups = _only(ingested, "pig_07")
    with pytest.raises(RecordingError) as info:
        analyse_dataset(s, setups, replace(CFG.transform, max_trim_fraction=0.01))
    assert "over_trimmed" in info.value.codes
