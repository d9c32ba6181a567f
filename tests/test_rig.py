"""The rig and the demonstrator: realism of the default dataset and every knob.

Realism is measured on the recordings after the tooth-frame transform
(Eq (4-4)/(4-5)), the same way the analysis sees them; only the choice of the
rocking window and the primitive boundaries comes from the truth sidecar.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from conftest import CFG, TOPICS, default_config
from toothpbd.config import check_config
from toothpbd.data.recording import list_demos
from toothpbd.errors import ConfigError
from toothpbd.reporting.figures import trend
from toothpbd.reporting.views import DemoView, view_demo
from toothpbd.world.demonstrator import (
    Hand,
    LooseFeel,
    TrajectoryBuffer,
    demonstrate,
    draw_traits,
    rock_primitive,
)
from toothpbd.world.params import DemonstratorConfig, RigConfig, check_rig
from toothpbd.world.recorder import record_dataset
from toothpbd.world.rig import Tooth, sample_tooth


@pytest.fixture(scope="session")
def analysed(default_dataset) -> dict[str, DemoView]:
    return {d.name: view_demo(d, CFG.validation, CFG.repair, CFG.align, TOPICS)
            for d in list_demos(default_dataset)}


def test_default_dataset_composition(analysed):
    jaws = [a["jaw"] for a in analysed.values()]
    teeth = {a["truth"]["tooth"]["tooth"] for a in analysed.values() if a["jaw"] == "pig"}
    assert jaws.count("pig") >= 12 and jaws.count("plastic") >= 6
    assert len(teeth) >= 3


def test_correlation_pattern_of_table_4_1(analysed):
    """Per demonstration, then the median over the pig-jaw demonstrations."""
    cols = ("ox", "py", "pz", "fy", "fz", "tx")
    tables = [pd.DataFrame({c: a[c] for c in cols}).corr().to_numpy()
              for a in analysed.values() if a["jaw"] == "pig"]
    r = pd.DataFrame(np.median(tables, axis=0), index=cols, columns=cols)
    for a, b in (("ox", "py"), ("ox", "pz"), ("py", "pz")):
        assert abs(r.loc[a, b]) >= 0.95, (a, b, r.loc[a, b])
    assert abs(r.loc["ox", "fz"]) <= 0.3
    assert r.loc["fy", "tx"] <= -0.8


def test_circle_fit_finds_the_rotation_centre(analysed):
    for name, a in analysed.items():
        truth = a["truth"]["session"]
        np.testing.assert_allclose(a["centre"], truth["rotation_centre_tooth_m"][1:],
                                   atol=0.004, err_msg=name)
        assert abs(a["radius"] - truth["handle_radius_m"]) < 0.004, name


def test_intact_stiffness_per_side_is_10_to_20_Nm_per_rad(analysed):
    for name, a in analysed.items():
        if a["jaw"] != "pig":
            continue
        prims = a["truth"]["primitives"]
        for side in ("lingual", "buccal"):
            p = next(q for q in prims if q["side"] == side)
            m = a.primitive_mask(p)
            sign = 1.0 if side == "lingual" else -1.0
            x = sign * a["ox"][m]
            elastic = (x > 0.01) & (x < 0.06)
            k = np.polyfit(x[elastic], sign * a["tx"][m][elastic], 1)[0]
            assert 10.0 <= k <= 20.0, (name, side, k)


def _contour_slope(a: dict, p: dict) -> float:
    """Slope of the T_x–angle contour on the way out (20–80 % of the primitive's goal)."""
    m = a.primitive_mask(p)
    sign = 1.0 if p["side"] == "lingual" else -1.0
    x, y = sign * a["ox"][m], sign * a["tx"][m]
    top = x.max()
    sel = (x > 0.2 * top) & (x < 0.8 * top)
    return float(np.polyfit(x[sel], y[sel], 1)[0])


def test_slope_falls_over_primitives(analysed):
    """The buccal T_x–angle contour flattens as the tooth loosens (Fig 5-1, 5-3)."""
    from scipy.stats import spearmanr

    for name, a in analysed.items():
        buccal = [p for p in a["truth"]["primitives"] if p["side"] == "buccal"
                  and p["stop"] != "ended"]
        slopes = [_contour_slope(a, p) for p in buccal]
        assert slopes[-1] < 0.8 * slopes[0], (name, slopes)
        assert spearmanr(np.arange(len(slopes)), slopes).statistic < -0.5, (name, slopes)


def test_plastic_goals_near_minus_0p7_and_0p9(analysed):
    for name, a in analysed.items():
        if a["jaw"] != "plastic":
            continue
        prims = [p for p in a["truth"]["primitives"] if p["stop"] != "ended"]
        for side, target in (("lingual", 0.9), ("buccal", -0.7)):
            goals = [a["ox"][a.primitive_mask(p)][-1] for p in prims if p["side"] == side]
            assert abs(np.median(goals) - target) <= 0.1, (name, side, np.median(goals))


_trend = trend


def test_vertical_force_ranges_of_sec_6_1_1(analysed):
    for name, a in analysed.items():
        trend = _trend(a["t"], a["fz"])
        assert -50.0 <= np.nanmin(trend) <= -15.0, (name, np.nanmin(trend))
        lo, hi = np.percentile(a["fz"], [1, 99])
        assert lo >= -75.0 and hi <= 50.0, (name, lo, hi)
        osc = a["fz"] - trend
        assert 2.0 <= np.nanstd(osc) <= 20.0, (name, np.nanstd(osc))


def test_primitives_per_demonstration(analysed):
    counts = {name: len(a["truth"]["primitives"]) for name, a in analysed.items()}
    assert all(10 <= n <= 30 for n in counts.values()), counts
    assert 15 <= np.median(list(counts.values())) <= 30, counts


def test_fy_trend_exactly_in_the_leaking_demonstrations(analysed):
    """F_y follows the press of F_z (Fig 3-4) where the demonstrator presses sideways.

    The trends (8-s means) of F_y are regressed on those of T_x and F_z: the
    F_z coefficient is the rig's natural coupling (0.1 N/N) where nobody presses
    sideways, and negative (F_y rises while F_z presses down) where one does.
    """
    coupling = CFG.rig.fz_fy_coupling
    for name, a in analysed.items():
        fy, fz, tx = (_trend(a["t"], a[c]) for c in ("fy", "fz", "tx"))
        ok = np.isfinite(fy) & np.isfinite(fz) & np.isfinite(tx)
        A = np.column_stack([tx[ok], fz[ok], np.ones(ok.sum())])
        beta = np.linalg.lstsq(A, fy[ok], rcond=None)[0][1]
        if a["truth"]["demonstrator"]["sideways_leak"]:
            assert beta < coupling - 0.15, (name, beta)
        else:
            assert abs(beta - coupling) < 0.05, (name, beta)
    assert sum(not a["truth"]["demonstrator"]["sideways_leak"] for a in analysed.values()) == 1


# --------------------------------------------------------------------- knobs


def _run(rig: RigConfig, seed: int = 3, jaw: str = "pig", demo: DemonstratorConfig | None = None):
    rng = np.random.default_rng(seed)
    tooth = Tooth(sample_tooth(jaw, "molar", rig, rng), rig)
    traj = demonstrate(tooth, demo or CFG.demonstrator, rng, leak=True)
    return tooth, traj


@pytest.mark.parametrize("jaw", ["plastic", "pig"])
def test_the_hand_feels_the_slope_and_slows_at_the_plateau_wherever_it_starts(jaw):
    """Fig 4-6: the hand feels the tooth's elastic slope from the rest position and marks
    its slow-down (the truth's change point) where the reaction flattens, beyond the
    yield angle and before the goal: the same excursion whether the primitive starts at
    rest or on the other side (a tooth that neither loosens nor has bone or glue, so
    the start leaves it unchanged)."""
    rig = replace(CFG.rig, crack_rate_per_s=0.0, damage_rate=0.0, plastic_damage_rate=0.0,
                  crack_damage=0.0, bone_stiffness_Nm_per_rad=0.0, glue_torque_Nm=0.0)
    marks = []
    for start in (0.0, -0.3, -0.6):
        rng = np.random.default_rng(5)
        tooth = Tooth(sample_tooth(jaw, "molar", rig, rng), rig)
        traits = draw_traits(CFG.demonstrator, rng, leak=False)
        buf = TrajectoryBuffer()
        record, felt = rock_primitive(tooth, Hand(t=0.0, theta=start), traits, LooseFeel(), 0,
                                      0.9, 0.0, CFG.demonstrator, rng, buf)
        assert felt == pytest.approx(tooth.slope("lingual"), rel=0.02)
        mark = float(np.interp(record["change_point_s"], buf.t, buf.theta))
        assert tooth.yield_angle("lingual") < mark < record["goal_rad"]
        marks.append(mark)
    assert max(marks) - min(marks) < 1.5 * CFG.demonstrator.slope_probe_rad


def test_damage_rate_zero_means_no_loosening():
    tooth, _ = _run(replace(CFG.rig, damage_rate=0.0, crack_damage=0.0),
                    demo=replace(CFG.demonstrator, max_duration_s=60.0))
    assert tooth.damage == 0.0 and not tooth.loose and not tooth.extracted


def test_vertical_force_effect_on_damage_can_be_switched_off():
    """Same tooth and the same scripted rocking, with and without F_z."""
    def rock(rig: RigConfig, fz: float) -> float:
        rng = np.random.default_rng(0)
        tooth = Tooth(sample_tooth("plastic", "molar", rig, rng), rig)
        t = 0.0
        for theta in np.concatenate([np.linspace(0, 0.8, 400), np.linspace(0.8, -0.6, 700)] * 3):
            tooth.step(t, float(theta), fz, 0.005, rng)
            t += 0.005
        return tooth.damage

    on = replace(CFG.rig, crack_rate_per_s=0.0)
    assert rock(on, 0.0) < 0.5 * rock(on, -25.0)
    off = replace(on, fz_damage_effect=0.0)
    assert rock(off, 0.0) == pytest.approx(rock(off, -25.0), rel=1e-12)


def test_bone_limits_early_lingual_excursions_and_can_be_removed():
    _, with_bone = _run(CFG.rig)
    _, no_bone = _run(replace(CFG.rig, bone_stiffness_Nm_per_rad=0.0))
    stops = [p["stop"] for p in with_bone.truth["primitives"] if p["side"] == "lingual"]
    assert stops[:3] == ["comfort"] * 3
    first = [p for p in no_bone.truth["primitives"] if p["side"] == "lingual"][:3]
    assert all(p["stop"] != "comfort" for p in first)


def test_complications_switch_off():
    demo = replace(CFG.demonstrator, plastic_lingual_goal_rad=1.05,
                   plastic_buccal_goal_rad=-1.0, max_duration_s=60.0)
    on, _ = _run(CFG.rig, jaw="plastic", demo=demo)
    assert on.gum_damaged
    off, _ = _run(replace(CFG.rig, complications=False), jaw="plastic", demo=demo)
    assert not off.gum_damaged and not off.root_fractured and off.bone_intact


def test_cracks_switch_off():
    on, _ = _run(replace(CFG.rig, crack_rate_per_s=2.0))
    off, _ = _run(replace(CFG.rig, crack_rate_per_s=0.0))
    assert any(e.kind == "crack" for e in on.events)
    assert not any(e.kind == "crack" for e in off.events)


def test_rocking_reaction_and_natural_coupling_knobs():
    rig = CFG.rig
    tooth = Tooth(sample_tooth("pig", "molar", rig, np.random.default_rng(0)), rig)
    fy, fz = tooth.contact_wrench(2.0, -20.0, 0.0)
    assert fz == pytest.approx(-20.0 - rig.rocking_fz_N_per_Nm * 2.0)
    assert fy == pytest.approx(-2.0 / tooth.params.force_height_m + rig.fz_fy_coupling * -20.0)
    silent = Tooth(tooth.params, replace(rig, rocking_fz_N_per_Nm=0.0, fz_fy_coupling=0.0))
    assert silent.contact_wrench(2.0, -20.0, 0.0) == (pytest.approx(-2.0 / tooth.params
                                                                     .force_height_m), -20.0)


def test_same_seed_same_bytes(tmp_path):
    cfg = default_config("dataset=fixture")
    for run in ("a", "b"):
        record_dataset(tmp_path / run, cfg.dataset, cfg.rig, cfg.demonstrator, 11)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*")
                   if p.is_file())
    assert files
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()


# ---------------------------------------------------------------- bad config


@pytest.mark.parametrize(("override", "key"), [
    ("rig.pig_lingual.stiffness_Nm_per_rad=-3", "rig.pig_lingual.stiffness_Nm_per_rad"),
    ("rig.sensor.force_noise_N=-0.1", "rig.sensor.force_noise_N"),
    ("rig.sensor.pose_rate_hz_min=0", "rig.sensor.pose_rate_hz_min"),
    ("demonstrator.plastic_lingual_goal_rad=2.5", "demonstrator.plastic_lingual_goal_rad"),
    ("demonstrator.buccal_goal_rad=-3.0", "demonstrator.buccal_goal_rad"),
    ("rig.damage_rate=-1", "rig.damage_rate"),
    ("demonstrator.fz_styles=[wobbly]", "demonstrator.fz_styles"),
    ("dataset.groups=[{jaw: cow, tooth: molar, count: 1}]", "dataset.groups[0].jaw"),
])
def test_unphysical_config_is_rejected_naming_the_key(override, key):
    cfg = default_config(override)
    with pytest.raises(ConfigError) as info:
        check_config(cfg)
    assert info.value.key == key
    assert key in str(info.value)


def test_default_rig_config_is_physical():
    check_rig(CFG.rig, CFG.demonstrator)
    check_config(default_config())
