"""Stage bodies: each stage script in ``stages/`` calls one function here.

These functions own the file I/O of a stage (paths come from the config) and
delegate the computation to the library modules.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from toothpbd.config import Config, check_config
from toothpbd.data.ingest import ingest_dataset
from toothpbd.errors import ConfigError, ToothpbdError
from toothpbd.io import atomic_directory, write_json, write_parquet

GENERATORS = ("rig", "kinematic")
LAB_FCE = "fce_lab"   # where a lab's own FCE runs are analysed (processed, metrics)


def run(stage: Callable[[Any], Any], cfg: Any) -> None:
    """Run a stage body; on bad input print the error (no traceback) and exit 1."""
    try:
        stage(cfg)
    except ToothpbdError as exc:
        print(f"{stage.__name__}: {exc}", file=sys.stderr)
        sys.exit(1)


def _as_config(cfg: Any) -> Config:
    """The typed config object of a Hydra ``DictConfig`` (or a ``Config`` as is)."""
    if isinstance(cfg, Config):
        return cfg
    obj = OmegaConf.to_object(cfg)
    assert isinstance(obj, Config)
    return obj


def demonstrate(cfg: Any) -> Path:
    """``demonstrate`` stage: generate ``data/raw/<dataset>/`` from the dataset's generator."""
    c = _as_config(cfg)
    check_config(c)
    generator = c.dataset.generator
    if generator is None:
        raise ConfigError("dataset.generator", None,
                          f"dataset {c.dataset.name!r} is recorded data; there is nothing to "
                          "generate (choose a dataset with a generator, e.g. dataset=synthetic)")
    if generator not in GENERATORS:
        raise ConfigError("dataset.generator", generator, f"must be one of {list(GENERATORS)}")
    out = Path(c.paths.raw_root) / c.dataset.name
    with atomic_directory(out) as tmp:
        if generator == "rig":
            from toothpbd.world.recorder import record_dataset

            if not c.dataset.groups:
                raise ConfigError("dataset.groups", [], "the rig generator needs at least "
                                  "one group of demonstrations")
            record_dataset(tmp, c.dataset, c.rig, c.demonstrator, c.seed)
            figures = Path(c.paths.plots_dir) / "demonstrate"
            from toothpbd.data.recording import list_demos
            from toothpbd.reporting.figures import demonstrate_figures
            from toothpbd.reporting.views import view_demo

            demonstrate_figures([view_demo(d) for d in list_demos(tmp)], figures)
        else:
            from toothpbd.world.kinematic import generate_dataset

            generate_dataset(tmp, c.dataset.kinematic, c.seed)
    return out


def transform(cfg: Any) -> dict[str, Any]:
    """``transform`` stage: the analysis of Ch 4 on ``data/raw/<dataset>/``.

    Writes ``samples.parquet``, ``primitives.parquet`` and ``changepoints.parquet``
    under ``paths.processed_dir``, ``transform.json`` under ``paths.metrics_dir``
    and the figures under ``plots/transform/``. Everything is computed before
    the first file is written.
    """
    from toothpbd.analysis.analyse import analyse_dataset, score_against_truth
    from toothpbd.data.recording import load_truths
    from toothpbd.reporting.figures import transform_figures

    c = _as_config(cfg)
    check_config(c)
    dataset_dir = Path(c.paths.raw_root) / c.dataset.name
    ingested = ingest_dataset(dataset_dir, c.validation, c.repair, c.align,
                              {"pose": c.topics.pose, "wrench": c.topics.wrench})
    t = c.transform
    result = analyse_dataset(ingested.samples, ingested.setups, t)
    truths = load_truths(dataset_dir)
    features = result.features
    names = features["variables"]
    metrics = {
        "dataset": c.dataset.name,
        "qc": ingested.qc,
        "analysis": {
            "demos": result.qc,
            "excluded": result.excluded,
            "totals": {
                "demos_analysed": len(result.demos),
                "demos_excluded": len(result.excluded),
                "samples_trimmed": sum(q["samples_trimmed"] for q in result.qc.values()),
                "samples_out": len(result.samples),
                "primitives": len(result.primitives),
            },
        },
        "correlation": {
            "variables": names,
            "table": {a: dict(zip(names, row, strict=True))
                      for a, row in zip(names, features["correlation"], strict=True)},
            "table_untrimmed": {a: dict(zip(names, row, strict=True)) for a, row in
                                zip(names, features["correlation_untrimmed"], strict=True)},
            "small_variance": features["small_variance"],
            "groups": features["groups"],
            "representatives": features["representatives"],
            "threshold": t.correlation_threshold,
        },
        "control_variables": result.control,
        "filter": {"tau_s": t.filter_tau_s, "corner_rad_s": 1.0 / t.filter_tau_s,
                   "corner_hz": 1.0 / (2 * 3.141592653589793 * t.filter_tau_s),
                   "mode": t.filter_mode, "discretisation": "exact zero-order hold"},
        "truth_scores": score_against_truth(result, truths, t) if truths else None,
    }
    processed = Path(c.paths.processed_dir)
    transform_figures(result, ingested.samples, t.resample_hz,
                      Path(c.paths.plots_dir) / "transform")
    write_parquet(result.samples, processed / "samples.parquet")
    write_parquet(result.primitives, processed / "primitives.parquet")
    write_parquet(result.changepoints, processed / "changepoints.parquet")
    write_json(metrics, Path(c.paths.metrics_dir) / "transform.json")
    return metrics


def learn_gmr(cfg: Any) -> dict[str, Any]:
    """``learn_gmr`` stage: policy, reaction model and detector from ``data/processed/``.

    Writes ``models/`` (npz + JSON, with the normalisation ranges),
    ``metrics/learn.json`` and ``plots/learn/``. The truth sidecar, where it
    exists, is read only to score the detector on held-out demonstrations.
    """
    import numpy as np
    import pandas as pd

    from toothpbd.data.recording import load_truths
    from toothpbd.learning.gmr import ModelError, save_model
    from toothpbd.learning.learn import (
        compare_dmp_gmr,
        evaluate_detector,
        learn_detector,
        learn_policy,
        learn_reaction,
        primitive_segments,
    )
    from toothpbd.reporting.figures import learn_figures

    c = _as_config(cfg)
    check_config(c)
    processed = Path(c.paths.processed_dir)
    samples = pd.read_parquet(processed / "samples.parquet")
    prims = pd.read_parquet(processed / "primitives.parquet")
    lc = c.learn
    rng = np.random.default_rng(c.seed)
    seeds = [int(s) for s in rng.integers(0, 2**31 - 1, size=16)]
    models: dict[str, tuple[dict, dict]] = {}
    metrics: dict[str, Any] = {"policy": {}, "reaction": {}, "detector": None,
                               "dmp_vs_gmr": {}}
    policies, reactions, examples = {}, {}, {}
    for (jaw, side), g in prims.groupby(["jaw", "side"], sort=True):
        segs = list(primitive_segments(samples, g))
        pol, m_pol = learn_policy(jaw, side, segs, lc, seeds[0])
        rea, m_rea = learn_reaction(jaw, side, segs, prims[prims["jaw"] == jaw], lc, seeds[1])
        policies[(jaw, side)] = (pol, segs)
        reactions[(jaw, side)] = (rea, segs)
        models[f"policy_{jaw}_{side}"] = (pol.gmm.to_arrays(), pol.meta() | {"fit": m_pol})
        models[f"reaction_{jaw}_{side}"] = (rea.gmm.to_arrays(), rea.meta() | {"fit": m_rea})
        metrics["policy"][f"{jaw}_{side}"] = m_pol
        metrics["reaction"][f"{jaw}_{side}"] = m_rea | {"rules": rea.rules}
        m_cmp, examples[(jaw, side)] = compare_dmp_gmr(pol, segs)
        metrics["dmp_vs_gmr"][f"{jaw}_{side}"] = m_cmp

    dataset_dir = Path(c.paths.raw_root) / c.dataset.name
    truths = load_truths(dataset_dir)
    lingual = prims[(prims["jaw"] == "pig") & (prims["side"] == "lingual")]
    if lingual.empty:
        lingual = prims[prims["side"] == "lingual"]
    demos = sorted(lingual["demo_id"].unique())
    n_train = max(1, round(lc.detector_train_fraction * len(demos)))
    train, test = demos[:n_train], demos[n_train:]
    test_segs = list(primitive_segments(samples, lingual[lingual.demo_id.isin(test)]))
    try:
        det, m_det = learn_detector(
            primitive_segments(samples, lingual[lingual.demo_id.isin(train)]), lc, seeds[2])
    except ModelError as exc:  # too few ultimate-strength examples: recorded, not fatal
        det, m_det = None, {"error": str(exc)}
    scores = evaluate_detector(det, test_segs, truths) if det and truths and test else None
    if det is not None:
        models["detector"] = (det.gmm.to_arrays(), det.meta() | {"fit": m_det})
    metrics["detector"] = {"fit": m_det, "train_demos": train, "test_demos": test,
                           "held_out": scores}
    learn_figures(policies, reactions, det, test_segs, examples,
                  Path(c.paths.plots_dir) / "learn")
    out = Path(c.paths.models_dir)
    for name, (arrays, meta) in models.items():
        save_model(arrays, meta, out / name)
    write_json(metrics, Path(c.paths.metrics_dir) / "learn.json")
    return metrics


def _detector_metrics(r, used: bool) -> dict[str, Any]:
    """When the detector fired against when the model's ultimate strength was reached.

    The model's ultimate strength is the end of the demonstrated lingual range
    (beyond it the learned shape falls, Sec 5-2-1); per trial the first lingual
    crossing and the first firing, and the delay between them.
    """
    import numpy as np

    crossed = np.isfinite(r.first_ultimate_s)
    fired = np.isfinite(r.first_fired_s)
    delay = r.first_fired_s - r.first_ultimate_s
    after = crossed & fired & (delay >= 0)

    def q(v: np.ndarray) -> dict | None:
        return ({"median": float(np.median(v)), "p25": float(np.percentile(v, 25)),
                 "p75": float(np.percentile(v, 75))} if len(v) else None)

    return {
        "used": used,
        "trials_firing": int((r.detector_fired > 0).sum()),
        "firings_per_trial_median": float(np.median(r.detector_fired)),
        "trials_reaching_model_ultimate_strength": int(crossed.sum()),
        "model_ultimate_strength_time_s": q(r.first_ultimate_s[crossed]),
        "trials_firing_after_it": int(after.sum()),
        "trials_firing_before_it": int((fired & (~crossed | (delay < 0))).sum()),
        "trials_reaching_it_never_firing": int((crossed & ~fired).sum()),
        "first_firing_delay_s": q(delay[after]),
    }


def simulate(cfg: Any) -> dict[str, Any]:
    """``simulate`` stage: the closed loop of Ch 7-1 on the learned models, per jaw.

    Writes ``<processed_dir>/simulation/<jaw>_trials.parquet`` (one row per
    trial) and ``<jaw>_traces.parquet`` (the first trials at the decision
    rate), ``metrics/simulate.json`` and ``plots/simulate/``.
    """
    import numpy as np
    import pandas as pd

    from toothpbd.learning.learn import load_detector, load_policy, load_reaction
    from toothpbd.reporting.figures import simulate_figures
    from toothpbd.simulation.closed_loop import STOP_REASONS, Models, bone_pushes, side_tables
    from toothpbd.simulation.closed_loop import simulate as run_trials

    c = _as_config(cfg)
    check_config(c)
    s = c.simulate
    models_dir = Path(c.paths.models_dir)
    rng = np.random.default_rng(c.seed)
    metrics: dict[str, Any] = {"config": {"n_trials": s.n_trials, "duration_s": s.duration_s,
                                          "dt_s": s.dt_s, "decision_hz": s.decision_hz}}
    tables, results = {}, {}
    for jaw in ("plastic", "pig"):
        if not (models_dir / f"policy_{jaw}_lingual.npz").exists():
            continue
        sides = {side: side_tables(load_policy(models_dir / f"policy_{jaw}_{side}"),
                                   load_reaction(models_dir / f"reaction_{jaw}_{side}"))
                 for side in ("lingual", "buccal")}
        det_path = models_dir / "detector.npz"
        det = load_detector(models_dir / "detector") if det_path.exists() else None
        models = Models(jaw, sides["lingual"], sides["buccal"], det)
        scale = np.exp(rng.normal(0.0, s.slope_perturbation, s.n_trials))
        r = run_trials(models, s, scale, keep=min(4, s.n_trials), progress=True)
        rmse = np.sqrt(r.sq_error / np.maximum(r.n_samples, 1))
        removed = r.stop == 1
        metrics[jaw] = {
            "stop": {STOP_REASONS[k]: int((r.stop == k).sum()) for k in sorted(STOP_REASONS)},
            "tracking_rmse_rad": {"median": float(np.median(rmse)),
                                  "p95": float(np.percentile(rmse, 95))},
            "static_error_rad": {"median": float(np.median(r.static_error)),
                                 "max": float(np.max(r.static_error))},
            "overshoot_fraction": {"median": float(np.median(r.overshoot)),
                                   "max": float(np.max(r.overshoot))},
            "primitives_until_removal": {
                "median": float(np.median(r.primitives[removed])) if removed.any() else None,
                "p25": float(np.percentile(r.primitives[removed], 25)) if removed.any()
                else None,
                "p75": float(np.percentile(r.primitives[removed], 75)) if removed.any()
                else None},
            "time_until_removal_s": float(np.median(r.stop_time_s[removed]))
            if removed.any() else None,
            "detector": _detector_metrics(r, det is not None and jaw == "pig"
                                          and s.use_detector),
            "bone_pushes": {"used": bone_pushes(models, s),
                            "source": "config" if s.pig_bone_pushes is not None else
                            "learned" if jaw == "pig" else "no bone (plastic jaw)"},
            "initial_lingual_slope_Nm_per_rad": sides["lingual"].initial_slope,
            "removal_slope_Nm_per_rad": sides["lingual"].removal_slope,
            "final_lingual_slope_Nm_per_rad": {"median": float(np.median(r.final_slope))},
            "lingual_slope_per_primitive_Nm_per_rad": {
                "median_over_trials": [float(np.nanmedian(col)) if np.isfinite(col).any()
                                       else None for col in r.slope_per_primitive.T],
                "trial_0": [None if np.isnan(v) else float(v)
                            for v in r.slope_per_primitive[0]]},
            "ultimate_strength_of_model": {
                "lingual_angle_fraction_of_range": float(
                    np.linspace(0, 1, len(sides["lingual"].reaction))[
                        int(np.argmax(sides["lingual"].reaction))])},
            "limits": {
                "max_commanded_angle_rad": float(r.max_ref.max()),
                "angle_limit_rad": s.max_angle_rad,
                "max_commanded_velocity_rad_s": float(r.max_ref_rate.max()),
                "velocity_limit_rad_s": s.max_velocity_rad_s,
                "max_commanded_fz_N": float(r.max_fz.max()), "fz_limit_N": s.max_fz_N,
            },
        }
        tables[jaw] = pd.DataFrame({
            "trial": np.arange(s.n_trials), "slope_scale": scale,
            "stop": [STOP_REASONS[int(k)] for k in r.stop], "stop_time_s": r.stop_time_s,
            "primitives": r.primitives, "detector_firings": r.detector_fired,
            "tracking_rmse_rad": rmse, "static_error_rad": r.static_error,
            "overshoot_fraction": r.overshoot, "final_lingual_slope": r.final_slope,
            "max_ref_rad": r.max_ref, "max_ref_rate_rad_s": r.max_ref_rate,
            "max_fz_N": r.max_fz})
        results[jaw] = r
    if not results:
        raise ConfigError("paths.models_dir", c.paths.models_dir,
                          "holds no policy models; run learn_gmr first")
    out = Path(c.paths.processed_dir) / "simulation"
    simulate_figures(results, Path(c.paths.plots_dir) / "simulate")
    for jaw, df in tables.items():
        write_parquet(df, out / f"{jaw}_trials.parquet")
        tr = results[jaw].traces
        n_keep = tr["theta"].shape[1]
        traces = pd.DataFrame({
            "trial": np.repeat(np.arange(n_keep), len(tr["t"])),
            "t_s": np.tile(tr["t"], n_keep),
            **{f"{k}": tr[k].T.ravel() for k in ("theta", "ref", "torque", "fz", "side",
                                                  "fired")}})
        write_parquet(traces, out / f"{jaw}_traces.parquet")
    write_json(metrics, Path(c.paths.metrics_dir) / "simulate.json")
    return metrics


def _fce_paths(c: Config) -> tuple[Path, Path, Path]:
    """Raw, processed and metrics paths of one hypothesis run.

    Under ``dvc repro``: ``data/raw/fce/<h>/``, ``data/processed/fce/<h>/`` and
    ``metrics/fce/<h>.json``. In a Hydra multirun (a sweep), or with
    ``fce.out_dir`` set, everything goes under that one directory instead
    (``raw/``, ``processed/``, ``metrics.json``), never over the DVC outputs.
    A lab's own runs (``fce.recordings``) are analysed into ``fce_lab/`` instead
    of ``fce/``.
    """
    out = c.fce.out_dir
    if out is None:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        if HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
            out = HydraConfig.get().runtime.output_dir
    if out is not None:
        root = Path(out)
        return root / "raw", root / "processed", root / "metrics.json"
    name = c.hypothesis.name
    group = "fce" if c.fce.recordings is None else LAB_FCE
    return (Path(c.paths.raw_root) / "fce" / name, Path(c.paths.processed_dir) / group / name,
            Path(c.paths.metrics_dir) / group / f"{name}.json")


def _in_joblib_sweep() -> bool:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized() or HydraConfig.get().mode != RunMode.MULTIRUN:
        return False
    return "joblib" in str(HydraConfig.get().launcher.get("_target_", ""))


def reproduce(cfg: Any) -> dict[str, Any]:
    """``reproduce`` stage: one hypothesis's Factor-Controlled Experiment on the rig.

    Checks the hypothesis, runs every trial with the simulated robot, writes the
    raw recordings, analyses them with the transform code and writes the trial
    table, the robot's command log, a few analysed trials and the verdict.
    """
    import re

    from toothpbd.experiments.fce import run_experiment
    from toothpbd.io import write_yaml

    c = _as_config(cfg)
    check_config(c)
    name = c.hypothesis.name
    if not re.fullmatch(r"[A-Za-z0-9_\-]+", name):
        raise ConfigError("hypothesis.name", name, "must be letters, digits, '_' or '-'")
    raw, processed, metrics_path = _fce_paths(c)
    if _in_joblib_sweep():
        # the launcher already runs one job per core: each job runs its trials in turn
        c.fce.n_jobs = 1
    if c.fce.recordings is not None:
        exp = run_experiment(c, c.paths.models_dir, Path(c.fce.recordings))
    else:
        with atomic_directory(raw) as tmp:
            exp = run_experiment(c, c.paths.models_dir, tmp)
    with atomic_directory(processed) as tmp:
        write_parquet(exp.trials, tmp / "trials.parquet")
        write_parquet(exp.commands, tmp / "commands.parquet")
        write_parquet(exp.node, tmp / "primitives_commanded.parquet")
        write_parquet(exp.samples, tmp / "samples.parquet")
        write_parquet(exp.primitives, tmp / "primitives.parquet")
    if c.fce.out_dir is not None or metrics_path.name == "metrics.json":
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            write_yaml({"overrides": list(HydraConfig.get().overrides.task)},
                       metrics_path.parent / "overrides.yaml")
    write_json(exp.metrics, metrics_path)
    return exp.metrics


def report(cfg: Any) -> list[Path]:
    """``report`` stage: ``reports/fce.md`` and its figures from the FCE results."""
    import yaml

    from toothpbd.reporting.report import load_results, write_report

    c = _as_config(cfg)
    names = list(c.report.hypotheses)
    metrics_dir = Path(c.paths.metrics_dir) / c.report.results
    params = Path("params.yaml")
    if not names and c.report.results == "fce" and params.exists():
        # the simulated runs: the hypotheses `dvc repro` ran
        names = list((yaml.safe_load(params.read_text()) or {}).get("hypotheses", []))
    if not names:
        names = sorted(p.stem for p in metrics_dir.glob("*.json"))
    if not names:
        raise ConfigError("report.hypotheses", [], "no hypothesis to report (list them in "
                          "params.yaml `hypotheses` or report.hypotheses)")
    results = load_results(metrics_dir, Path(c.paths.processed_dir) / c.report.results, names)
    with atomic_directory(Path(c.report.out_dir)) as tmp:
        paths = write_report(results, tmp)
    return [Path(c.report.out_dir) / p.name for p in paths]
