"""The ``simulate`` stage: the closed loop of Ch 7-1 on the learned models, per jaw."""

from __future__ import annotations

from typing import Any

import numpy as np

from toothpbd.config import as_config, check_config
from toothpbd.errors import ConfigError
from toothpbd.io import output_set, write_json, write_parquet
from toothpbd.learning.detector import FallDetector, load_detector
from toothpbd.learning.policy import load_policy
from toothpbd.learning.reaction import load_reaction
from toothpbd.pipeline import LOG, paths, summary
from toothpbd.pipeline.provenance import check_provenance
from toothpbd.reporting.figures import simulate_figures
from toothpbd.simulation.closed_loop import Models, side_tables
from toothpbd.simulation.closed_loop import simulate as run_trials
from toothpbd.simulation.metrics import jaw_metrics, traces_table, trials_table

JAWS = ("plastic", "pig")


def jaw_generators(seed: int) -> dict[str, np.random.Generator]:
    """One generator per jaw, spawned from ``seed``: a jaw's trials do not depend on
    whether the other jaw's models exist."""
    children = np.random.SeedSequence(seed).spawn(len(JAWS))
    return {jaw: np.random.default_rng(s) for jaw, s in zip(JAWS, children, strict=True)}


def simulate(cfg: Any) -> dict[str, Any]:
    """Run ``simulate.n_trials`` trials per jaw with learned models.

    Writes ``<simulation>/<jaw>_trials.parquet`` (one row per trial) and
    ``<jaw>_traces.parquet`` (the first trials at the decision rate) under
    ``paths.processed_dir``, the stage's metrics (with their flat summary, the
    tracking of trial 0 and the slope per primitive for DVC) and
    ``plots/simulate/``. Models learned from another dataset than ``dataset`` are
    an error naming both.
    """
    c = as_config(cfg)
    check_config(c)
    s = c.simulate
    p = paths.for_run(c.paths, c.dataset.name)
    models_dir = paths.models(p)
    check_provenance(models_dir, p, c.dataset.name, "the models",
                     f"run learn_gmr dataset={c.dataset.name} first")
    rngs = jaw_generators(c.seed)
    metrics: dict[str, Any] = {"config": {"n_trials": s.n_trials, "duration_s": s.duration_s,
                                          "dt_s": s.dt_s, "decision_hz": s.decision_hz}}
    tables, results = {}, {}
    for jaw in JAWS:
        if not (models_dir / f"policy_{jaw}_lingual.npz").exists():
            continue
        sides = {side: side_tables(load_policy(models_dir / f"policy_{jaw}_{side}"),
                                   load_reaction(models_dir / f"reaction_{jaw}_{side}"))
                 for side in ("lingual", "buccal")}
        det_path = models_dir / "detector.npz"
        det = load_detector(models_dir / "detector") if det_path.exists() else None
        if det is not None and not isinstance(det, FallDetector):
            raise ConfigError("paths.models_dir", c.paths.models_dir,
                              "holds the thesis's GMM detector as models/detector; run "
                              "learn_gmr again (it writes the detector simulate uses)")
        models = Models(jaw, sides["lingual"], sides["buccal"], det)
        scale = np.exp(rngs[jaw].normal(0.0, s.slope_perturbation, s.n_trials))
        r = run_trials(models, s, scale, progress=True)   # traces: simulate.trace_trials
        used = det is not None and jaw == "pig" and s.use_detector
        metrics[jaw] = jaw_metrics(r, models, s, used)
        tables[jaw] = trials_table(r, scale, s)
        results[jaw] = r
    if not results:
        raise ConfigError("paths.models_dir", str(models_dir),
                          "holds no policy models; run learn_gmr first")
    out = paths.simulation_dir(p)
    plots = paths.plots(p, "simulate")
    traces = {jaw: traces_table(results[jaw]) for jaw in tables}
    flat = summary.simulate_summary(metrics)
    slopes = {jaw: metrics[jaw]["lingual_slope_per_primitive_Nm_per_rad"]["median_over_trials"]
              for jaw in results}
    files = [paths.metrics(p, "simulate"), paths.summary(p, "simulate"),
             paths.series(p, "simulate_tracking"), paths.series(p, "simulate_slope")]
    with output_set(files, [out, plots]) as tmp:   # together or not at all
        written = simulate_figures(results, tmp[plots])
        for jaw, df in tables.items():
            write_parquet(df, tmp[out] / f"{jaw}_trials.parquet")
            write_parquet(traces[jaw], tmp[out] / f"{jaw}_traces.parquet")
        write_json(metrics, tmp[files[0]])
        summary.write_summary(flat, tmp[files[1]])
        summary.write_series(summary.tracking_series(traces), tmp[files[2]])
        summary.write_series(summary.slope_series(slopes, "slope_Nm_per_rad"), tmp[files[3]])
    per_jaw = "; ".join(
        f"{jaw}: {metrics[jaw]['stop'].get('removed', 0)}/{s.n_trials} removed after "
        f"{flat[f'{jaw}_primitives_until_removal']} primitives (median), tracking RMSE "
        f"{flat[f'{jaw}_tracking_rmse_rad']} rad" for jaw in results)
    LOG.info("simulate: %s: %s -> %s/, %s, %d figures in %s/%s", c.dataset.name, per_jaw, out,
             files[0], len(written), plots, paths.scope_note(c.paths, p, c.dataset.name))
    return metrics
