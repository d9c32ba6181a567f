"""Rig worlds the slope measure was not tuned on, shared by ``tests/test_fce.py`` and
``benchmarks/slope_worlds.py``: each mechanism the slope ratio reads through scaled,
other seeds and tooth populations (``docs/fce.md``)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from toothpbd.config import load_config
from toothpbd.data.recording import load_truth
from toothpbd.experiments.experiment import run_experiment
from toothpbd.pipeline.reproduce import fce_run

REPO = Path(__file__).resolve().parents[1]

UNTUNED_WORLDS = {
    "seed 1": ("seed=1",),
    "damage rates x2": ("rig.plastic_damage_rate=0.8", "rig.damage_rate=2.0"),
    "sensor noise x2": ("rig.sensor.force_noise_N=0.8", "rig.sensor.torque_noise_Nm=0.06"),
    "dead zone x2": ("rig.gap_per_damage_rad=0.08", "rig.plastic_gap_per_damage_rad=0.2"),
    "cracks x2.5": ("rig.crack_rate_per_s=0.2",),
    "tooth variation x2, seed 2": ("rig.tooth_variation=0.25", "seed=2"),
    "sensor bias x4": ("rig.sensor.torque_bias_Nm=0.2", "rig.sensor.force_bias_N=2.0"),
}

HYPOTHESES = ("h3_fz_crucial", "h7_pig_fz_crucial")   # a plastic jaw, a pig jaw

# where ``iterations_until_loose`` is checked against the rig's loose event: worlds its
# definition was not chosen on (that was seeds 0 and 1 of the default rig)
LOOSE_WORLDS = {"seed 3": ("seed=3",), **{w: UNTUNED_WORLDS[w] for w in (
    "damage rates x2", "tooth variation x2, seed 2", "sensor noise x2")}}
LOOSE_HYPOTHESES = ("h3_fz_crucial", "h5_constant_fz", "h7_pig_fz_crucial")


def slope_errors(hypothesis: str, overrides: tuple[str, ...], trials: int, models_dir: Path,
                 raw: Path) -> dict[str, pd.Series]:
    """Per arm of ``hypothesis`` (``trials`` per arm) in the world of ``overrides``, the
    slope ratio of each trial minus the truth sidecar's final slope fraction (NaN: not
    measured); the recordings are written under ``raw``."""
    cfg = load_config(f"hypothesis={hypothesis}", f"hypothesis.trials={trials}", *overrides,
                      conf_dir=REPO / "conf")
    exp = run_experiment(fce_run(cfg, cfg.execution.n_jobs), models_dir, raw)
    t = exp.trials.set_index("trial_id")
    truth = pd.Series({tid: load_truth(raw, tid)["outcome"]["final_lingual_slope_fraction"]
                       for tid in t.index})
    return {str(arm): err for arm, err in (t["slope_ratio"] - truth).groupby(t["arm"])}


def loose_primitives(hypothesis: str, overrides: tuple[str, ...], trials: int,
                     models_dir: Path, raw: Path) -> pd.DataFrame:
    """Per trial of ``hypothesis`` (``trials`` per arm) in the world of ``overrides``: the
    measured ``iterations_until_loose`` and ``loosened``, and the truth's: the
    primitive (1-based, of those the analysis found) the rig's ``loose`` event falls in,
    None for a tooth the rig never made loose; the observations ``extracted`` and
    ``broke`` (root or bone) and whether the rig made it loose (``truly_loose``); the
    recordings are written under ``raw``."""
    cfg = load_config(f"hypothesis={hypothesis}", f"hypothesis.trials={trials}", *overrides,
                      conf_dir=REPO / "conf")
    exp = run_experiment(fce_run(cfg, cfg.execution.n_jobs), models_dir, raw)
    rows = []
    for r in exp.trials.itertuples():
        loose = load_truth(raw, r.trial_id)["events"].get("loose", [])
        starts = exp.primitives.loc[exp.primitives["demo_id"] == r.trial_id, "t_start_s"]
        k_true = (max(1, int((starts.to_numpy() <= loose[0]["t_s"]).sum()))
                  if loose and len(starts) else None)
        rows.append({"trial_id": r.trial_id, "measured": r.iterations_until_loose,
                     "loosened": r.loosened, "truth": k_true,
                     "extracted": r.extracted, "broke": r.root_fracture or r.bone_fracture,
                     "truly_loose": bool(loose)})
    return pd.DataFrame(rows)


def loose_scores(d: pd.DataFrame) -> dict:
    """How :func:`loose_primitives`'s measured primitives match the truth's: true and false
    positives and misses of "loose" (measured or not against the rig's loose event), F1,
    and, of the teeth both call loose, the share whose primitive is within one of the
    truth's."""
    measured = d["measured"].astype(float).notna().to_numpy()
    truth = d["truth"].notna().to_numpy()
    tp = int((measured & truth).sum())
    fp = int((measured & ~truth).sum())
    fn = int((~measured & truth).sum())
    both = d[measured & truth]
    err = (both["measured"].astype(float) - both["truth"].astype(float)).abs()
    return {"teeth": len(d), "truly_loose": int(truth.sum()), "true_positives": tp,
            "false_positives": fp, "missed": fn,
            "f1": 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else float("nan"),
            "within_one": float((err <= 1).mean()) if len(err) else float("nan")}
