"""The analysis of Ch 4 on the default dataset and on rig datasets with other seeds, rates
and crack rates, scored against the rig's truth; the kinematic recordings at other rates;
the optimal matching of the scores against reference matchers."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from ruptures.metrics import precision_recall
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

from conftest import CFG, TOPICS, default_config
from toothpbd.analysis.analyse import (
    COLUMN,
    PRIMITIVE_COLUMNS,
    VARIABLES,
    analyse_dataset,
    analyse_demo,
    match_events,
    rest_angle,
    score_against_truth,
)
from toothpbd.data.ingest import ingest_dataset
from toothpbd.data.recording import load_truths
from toothpbd.errors import RecordingError
from toothpbd.world.kinematic import generate_dataset
from toothpbd.world.recorder import record_dataset


@pytest.fixture(scope="module")
def ingested(default_dataset):
    return ingest_dataset(default_dataset, CFG.validation, CFG.repair, CFG.align, TOPICS)


@pytest.fixture(scope="module")
def result(ingested):
    return analyse_dataset(ingested.samples, ingested.setups, CFG.transform)


@pytest.fixture(scope="module")
def truths(default_dataset):
    return load_truths(default_dataset)


@pytest.fixture(scope="module")
def scores(result, truths):
    return score_against_truth(result, truths, CFG.transform)


#: rig datasets besides the default: another seed with slow pose and wrench streams, one
#: with fast streams, and one with three times the crack rate
OTHER_RIGS = {
    "slow_streams": ("seed=11", "rig.sensor.pose_rate_hz_min=50", "rig.sensor.pose_rate_hz_max=60",
                     "rig.sensor.wrench_rate_hz_min=20", "rig.sensor.wrench_rate_hz_max=40"),
    "fast_streams": ("seed=12", "rig.sensor.pose_rate_hz_min=120",
                     "rig.sensor.pose_rate_hz_max=150", "rig.sensor.wrench_rate_hz_min=800",
                     "rig.sensor.wrench_rate_hz_max=1000"),
    "many_cracks": ("seed=13", "rig.crack_rate_per_s=0.25"),
}


@pytest.fixture(scope="module", params=sorted(OTHER_RIGS))
def other_scores(request, tmp_path_factory):
    """Scores of the analysis (default settings) on a rig dataset of :data:`OTHER_RIGS`."""
    cfg = default_config(*OTHER_RIGS[request.param])
    out = tmp_path_factory.mktemp(request.param)
    record_dataset(out, cfg.dataset, cfg.rig, cfg.demonstrator, cfg.seed)
    ing = ingest_dataset(out, CFG.validation, CFG.repair, CFG.align, TOPICS)
    res = analyse_dataset(ing.samples, ing.setups, CFG.transform)
    return score_against_truth(res, load_truths(out), CFG.transform)


def _check_instrument_scores(sc: dict) -> None:
    """The bounds the analysis meets on every rig dataset (docs/transform.md, "Scores")."""
    total = sc["total"]
    assert total["boundaries"]["f1"] >= 0.95
    assert abs(sc["start_error_s"]["median"]) <= 0.1
    assert sc["start_error_s"]["p05"] >= -0.2 and sc["start_error_s"]["p95"] <= 0.2
    assert sc["trim"]["max_removed_start_s"] <= 0.2
    assert sc["trim"]["max_removed_end_s"] <= 0.2
    slow, visible, alg1 = (total[k] for k in ("changepoints", "changepoints_visible",
                                               "changepoints_alg1"))
    assert slow["precision"] >= 0.85 and slow["recall"] >= 0.85
    assert slow["f1"] >= 0.9
    assert visible["precision"] >= 0.95 and visible["f1"] >= 0.9
    assert slow["f1"] >= alg1["f1"] + 0.5
    cracks = total["cracks"]
    assert cracks["f1"] >= 0.9 and cracks["precision"] >= 0.95
    assert total["cracks_strict"]["hits"] == cracks["hits"]


def test_instruments_meet_their_bounds_on_the_default_dataset(scores):
    _check_instrument_scores(scores)


def test_instruments_meet_their_bounds_on_other_rig_datasets(other_scores):
    _check_instrument_scores(other_scores)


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


def test_trimming_keeps_the_task_and_little_else(result, truths):
    """No sample of the rocking is cut at either end; of the 3-s approach and retreat (Fig
    4-3) at most 2 s is kept."""
    for d in result.demos:
        q = d.qc
        assert q["samples_trimmed"] == q["samples_trimmed_start"] + q["samples_trimmed_end"]
        truth = truths[d.demo_id]["demonstrator"]
        start = d.samples["t_s"].iloc[0] - truth["rock_start_s"]
        end = d.samples["t_s"].iloc[-1] - truth["rock_end_s"]
        assert -2.0 <= start <= 0.2, d.demo_id
        assert -0.2 <= end <= 2.0, d.demo_id


@pytest.mark.parametrize("held_at", [0.35, -0.3, None])
def test_angle_zero_is_the_rest_position_of_the_rocking(held_at):
    """Step 6: the rest angle is where the rocking tooth is unloaded (T_x = 12 Nm/rad ×
    (θ − 0.1), F_y with an offset of a sideways press), also when the tooth comes out at
    the end and is held, unloaded, at ``held_at`` for longer than the rocking took."""
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 20.0, 0.02)
    theta = 0.1 + 0.4 * np.sin(2 * np.pi * t / 8.0)
    tx = 12.0 * (theta - 0.1)
    fy = -tx / 0.02 + 2.0 * np.sin(2 * np.pi * t / 40.0)
    if held_at is not None:
        n = 1500
        theta = np.concatenate([theta, np.full(n, held_at)])
        tx, fy = np.concatenate([tx, np.zeros(n)]), np.concatenate([fy, np.zeros(n)])
    table = np.zeros((len(theta), len(VARIABLES)))
    table[:, COLUMN["ox_rad"]] = theta + rng.normal(0.0, 1e-3, len(theta))
    table[:, COLUMN["tx_Nm"]] = tx + rng.normal(0.0, 0.03, len(theta))
    table[:, COLUMN["fy_N"]] = fy + rng.normal(0.0, 1.0, len(theta))
    assert rest_angle(table, CFG.transform) == pytest.approx(0.1, abs=0.01)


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


def test_every_crack_and_glue_break_is_accounted_for(result, truths, scores):
    """Hits plus misses are the rig's cracks inside the kept windows; the releases found at
    the glue bond breaking are every glue break inside them (one per plastic jaw); the
    change-point table has Alg 1's points, the slow-downs, the plateaus and the cracks, at
    most one slow-down or plateau per primitive."""
    inside = {"crack": 0, "glue_break": 0}
    for d in result.demos:
        t0, t1 = d.samples["t_s"].iloc[0], d.samples["t_s"].iloc[-1]
        for kind in inside:
            inside[kind] += sum(t0 <= e["t_s"] <= t1
                                for e in truths[d.demo_id]["events"].get(kind, []))
    cracks = scores["total"]["cracks"]
    assert cracks["hits"] + cracks["misses"] == inside["crack"] > 0
    assert scores["other_releases"]["glue_break"] == inside["glue_break"] == 6
    cp = result.changepoints
    assert set(cp["kind"]) == {"movement", "slowdown", "plateau", "crack"}
    assert (cp.groupby("demo_id").size() > 0).all()
    regime = cp[cp["kind"].isin(["slowdown", "plateau"])]
    assert not regime.duplicated(["demo_id", "primitive"]).any()


@pytest.mark.parametrize(("pose_hz", "wrench_hz"), [(55.0, 30.0), (140.0, 900.0)])
def test_kinematic_recordings_at_other_rates(pose_hz, wrench_hz, tmp_path):
    """The kinematic generator's minimum-jerk primitives (no approach, no retreat) at other
    pose and wrench rates: every true start is found within 0.15 s after it (the median
    within 0.1 s); a smooth deceleration into the goal is not a slow-down; and trimming
    cuts at most 0.2 s of the recording at either end."""
    kin = replace(default_config("dataset=kinematic").dataset.kinematic, n_demos=2,
                  duration_s=40.0, pose_rate_hz=pose_hz, wrench_rate_hz=wrench_hz)
    generate_dataset(tmp_path, kin, seed=3)
    ing = ingest_dataset(tmp_path, CFG.validation, CFG.repair, CFG.align, TOPICS)
    res = analyse_dataset(ing.samples, ing.setups, CFG.transform)
    truths = load_truths(tmp_path)
    for d in res.demos:
        true_starts = np.array([p["t_start_s"] for p in truths[d.demo_id]["primitives"]])
        found = d.primitives["t_start_s"].to_numpy()
        i, j = match_events(found, true_starts, CFG.transform.boundary_tolerance_s)
        assert len(j) >= len(true_starts) - 1
        err = found[i] - true_starts[j]
        assert np.all((err >= -0.02) & (err <= 0.15)), err
        assert np.median(err) <= 0.1
        assert not (d.changepoints["kind"] == "slowdown").any()
        recorded = ing.samples.loc[ing.samples["demo_id"] == d.demo_id, "t_s"]
        assert d.samples["t_s"].iloc[0] - recorded.iloc[0] <= 0.2
        assert recorded.iloc[-1] - d.samples["t_s"].iloc[-1] <= 0.2


def _brute_force_matches(det, tru, tol) -> int:
    """The most one-to-one pairs within ``tol``, by trying every assignment."""
    best = 0
    for k in range(min(len(det), len(tru)), 0, -1):
        for ds in itertools.combinations(range(len(det)), k):
            for ts in itertools.permutations(range(len(tru)), k):
                if all(abs(det[a] - tru[b]) <= tol for a, b in zip(ds, ts, strict=True)):
                    return k
    return best


@pytest.mark.parametrize("seed", range(40))
def test_matching_is_optimal(seed):
    """As many pairs as scipy's maximum bipartite matching of the pairs within the
    tolerance, and (for up to six events each) as trying every assignment; each event in
    one pair at most, every pair within the tolerance."""
    rng = np.random.default_rng(seed)
    det = np.sort(rng.uniform(0, 5, int(rng.integers(0, 7))))
    tru = np.sort(rng.uniform(0, 5, int(rng.integers(0, 7))))
    tol = float(rng.uniform(0.2, 1.0))
    i, j = match_events(det, tru, tol)
    assert len(set(i)) == len(i) and len(set(j)) == len(j)
    assert np.all(np.abs(det[i] - tru[j]) <= tol)
    graph = csr_matrix((np.abs(det[:, None] - tru[None, :]) <= tol).astype(int))
    reference = int(np.sum(maximum_bipartite_matching(graph, perm_type="column") >= 0)) \
        if len(det) and len(tru) else 0
    assert len(i) == reference == _brute_force_matches(det, tru, tol)


def test_matching_beats_nearest_first_and_agrees_with_ruptures():
    """Nearest-first pairing of detection 1.1 with truth 1.0 leaves 0.2 unpaired; the
    optimal matching pairs both. On separated events the precision and recall equal
    ``ruptures.metrics.precision_recall`` (sample indices; ruptures' margin is strict)."""
    i, _ = match_events(np.array([0.6, 1.5]), np.array([0.0, 1.0]), 0.7)
    assert len(i) == 2
    true_bkps = [100, 250, 400, 700, 1000]
    my_bkps = [103, 262, 520, 690, 1000]
    p_ref, r_ref = precision_recall(true_bkps, my_bkps, margin=13)
    i, _ = match_events(np.array(my_bkps[:-1], float), np.array(true_bkps[:-1], float), 12.0)
    assert (len(i) / 4, len(i) / 4) == (p_ref, r_ref) == (0.75, 0.75)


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


def test_single_primitive_is_rejected_or_excluded(ingested, truths):
    s, setups = _only(ingested, "pig_05")
    t = s["t_s"].to_numpy()
    first = truths["pig_05"]["primitives"][0]
    one = s[t < first["t_goal_s"] + 0.2].reset_index(drop=True)  # approach + the first push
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


def test_the_analysis_is_that_of_the_reference_segmentations_on_the_rig(result, ingested):
    """On the rig's recordings, the slow-downs and plateaus segmented together
    (``slowdown_onsets``, ``plateau_onsets``) give the same analysis as the reference
    implementation, one primitive at a time (``analyse_demo(..., reference=True)``): the
    same change points, primitives, samples and QC, to the bit."""
    checked = 0
    for d in result.demos[:8]:
        samples = ingested.samples[ingested.samples["demo_id"] == d.demo_id]
        ref = analyse_demo(d.demo_id, samples.reset_index(drop=True), ingested.setups[d.demo_id],
                           CFG.transform, reference=True)
        pd.testing.assert_frame_equal(d.changepoints, ref.changepoints, check_exact=True)
        pd.testing.assert_frame_equal(d.primitives, ref.primitives, check_exact=True)
        pd.testing.assert_frame_equal(d.samples, ref.samples, check_exact=True)
        assert d.qc == ref.qc
        checked += int((ref.changepoints["kind"].isin(["slowdown", "plateau"])).any())
    assert checked >= 4   # the recordings hold slow-downs and plateaus


def test_without_events_the_analysis_is_the_same_but_for_them(result, ingested):
    """``analyse_demo(..., events=False)`` (what the FCE runs): the same samples,
    primitives, raw table and QC, to the bit, without change points, slow-downs,
    plateaus and cracks (their counts None)."""
    names = ("changepoint_passes", "changepoint_candidates", "changepoints", "slowdowns",
             "plateaus", "cracks")
    for d in result.demos[:6]:
        samples = ingested.samples[ingested.samples["demo_id"] == d.demo_id]
        lean = analyse_demo(d.demo_id, samples.reset_index(drop=True),
                            ingested.setups[d.demo_id], CFG.transform, events=False)
        assert len(d.changepoints) > 0 and len(lean.changepoints) == 0
        assert list(lean.changepoints.columns) == list(d.changepoints.columns)
        assert len(lean.cracks) == 0
        pd.testing.assert_frame_equal(lean.primitives, d.primitives, check_exact=True)
        pd.testing.assert_frame_equal(lean.samples, d.samples, check_exact=True)
        for key in ("t", "values", "filtered_untrimmed"):
            np.testing.assert_array_equal(lean.raw[key], d.raw[key])
        assert lean.raw["trim"] == d.raw["trim"]
        assert {k: v for k, v in lean.qc.items() if k not in names} == \
            {k: v for k, v in d.qc.items() if k not in names}
        assert all(lean.qc[k] is None for k in names)
