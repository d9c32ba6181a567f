"""The ``robustness`` stage: one hypothesis's verdict over the rig's mechanisms, and its plan.

For every mechanism the hypothesis names in ``depends_on`` (and those listed
for it under ``robustness.mechanisms``) the FCE is run on a grid of the
mechanism's values with every verdict change bisected
(:mod:`toothpbd.experiments.robustness`); its pairs in ``robustness.pairs`` get a
2-D map. Beside the maps goes the hypothesis's plan (power at its trials, the
trials needed for each target power and the sequential design,
:mod:`toothpbd.experiments.planning`). The report cites both. ``toothpbd
robustness`` writes the same files by hand, outside DVC.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from toothpbd.config import CONF_DIR, Config, as_config, check_config
from toothpbd.errors import ConfigError
from toothpbd.experiments.hypothesis import arm_policies, mechanisms_of
from toothpbd.experiments.params import alpha_of
from toothpbd.experiments.planning import plan_hypothesis
from toothpbd.experiments.robustness import (
    RobustnessMaps,
    fce_evaluator,
    robustness_maps,
)
from toothpbd.io import output_set, write_json, write_parquet
from toothpbd.pipeline import LOG, paths, runtime, summary
from toothpbd.pipeline.provenance import check_provenance
from toothpbd.pipeline.reproduce import check_hypothesis_file, fce_run
from toothpbd.reporting.figures import save
from toothpbd.reporting.robustness import (
    MAP_FIGURE,
    MAP_TABLE,
    PLAN,
    SUMMARY,
    map_figure,
    pair_figure,
)


def check_hypothesis_names(c: Config, folders: list[Path] | None = None) -> None:
    """Reject a hypothesis named under ``robustness.mechanisms`` or ``robustness.pairs``
    that has no file in the hypothesis ``folders`` (its maps would silently never be
    made); by default those of Hydra's search path and ``conf/hypothesis/``."""
    if folders is None:
        folders = list(dict.fromkeys([*runtime.group_dirs("hypothesis"),
                                      CONF_DIR / "hypothesis"]))
    known = {q.stem for f in folders for q in Path(f).glob("*.yaml")}
    for group in ("mechanisms", "pairs"):
        for name in getattr(c.robustness, group):
            if name not in known:
                where = " or ".join(str(f) for f in folders if Path(f).is_dir())
                raise ConfigError(f"robustness.{group}.{name}", name,
                                  f"names no hypothesis of {where} ({', '.join(sorted(known))})")


def mechanisms(c: Config, extra: list[str] | None = None) -> list[str]:
    """The rig keys mapped for ``c.hypothesis``: those its ``depends_on`` names, then
    ``robustness.mechanisms[<hypothesis>]``, then ``extra``, each once."""
    own = c.robustness.mechanisms.get(c.hypothesis.name, [])
    return list(dict.fromkeys([*mechanisms_of(c.hypothesis, c.rig), *own, *(extra or [])]))


#: overrides that do not change what a map's point runs, or that its sentence states
#: otherwise (the trials per arm, the seed)
NOT_CONDITIONS = ("hypothesis=", "hypothesis.trials=", "dataset=", "execution.", "paths.",
                  "robustness.", "plan.", "hydra.", "seed=")


def compute_maps(c: Config, models_dir: str | Path, names: list[str],
                 pairs: list[list[str]], n_jobs: int,
                 overrides: list[str] | None = None) -> RobustnessMaps:
    """The maps of ``c.hypothesis`` over ``names`` and the 2-D ``pairs``; ``overrides``:
    the command line's, of which the sentences name those that change what a point runs
    (not ``hypothesis=``, the execution, the paths or the maps' own settings)."""
    run = fce_run(c, n_jobs)
    arm_policies(run)   # a bad hypothesis stops here, before any trial
    r = c.robustness
    changed = [o for o in overrides or [] if not o.lstrip("+~").startswith(NOT_CONDITIONS)]
    return robustness_maps(run, fce_evaluator(run, models_dir), names, r.scales, r.values,
                           r.bisection_steps, pairs, r.pair_points, r.set_from_thesis,
                           changed)


def write_maps(maps: RobustnessMaps, out: Path, title: str) -> list[Path]:
    """Write the table, figure and summary of ``maps`` (and each 2-D map) into ``out``."""
    written = []
    if maps.maps:
        written.append(write_parquet(maps.table(), out / MAP_TABLE))
        flips = {m.mechanism: [(f.low, f.high) for f in m.flips] for m in maps.maps}
        defaults = {m.mechanism: m.default for m in maps.maps}
        written.append(save(map_figure(maps.table(), flips, defaults,
                                       f"{title}: verdict and effect over the rig's "
                                       "mechanisms"), out / MAP_FIGURE))
    for t in maps.pairs:
        stem = f"pair_{t['mechanism_1'].iloc[0]}__{t['mechanism_2'].iloc[0]}"
        written.append(write_parquet(t, out / f"{stem}.parquet"))
        written.append(save(pair_figure(t, f"{title}: verdict"), out / f"{stem}.png"))
    written.append(write_json(maps.to_dict(), out / SUMMARY))
    return written


def robustness(cfg: Any) -> list[Path]:
    """Map the verdict of ``hypothesis`` over its mechanisms on the rig and plan its
    trials; write ``<processed_dir>/robustness/<h>/`` (map, figure, sentences, plan)
    and its flat summary for DVC (``<metrics_dir>/summary/robustness/<h>.json``)
    together. Models learned from another dataset than ``dataset`` are an error
    naming both."""
    c = as_config(cfg)
    check_config(c, demonstrating=False)
    check_hypothesis_file(c, runtime.config_choice("hypothesis"), reachable=True)
    p = paths.for_run(c.paths, c.dataset.name)
    check_provenance(p.models_dir, p, c.dataset.name, "the models",
                     f"run learn_gmr dataset={c.dataset.name} first")
    h = c.hypothesis
    names = mechanisms(c)
    check_hypothesis_names(c)
    pairs = [list(q) for q in c.robustness.pairs.get(h.name, [])]
    maps = compute_maps(c, p.models_dir, names, pairs, c.execution.n_jobs,
                        runtime.task_overrides())
    alpha = alpha_of(h, c.fce)
    plan = plan_hypothesis(h, alpha, c.plan)
    out = paths.robustness(p, h.name)
    flat = paths.robustness_summary(p, h.name)
    with output_set([flat], [out]) as tmp:   # maps, plan and the flat summary together
        written = write_maps(maps, tmp[out], h.name)
        written.append(write_json(plan.to_dict(), tmp[out] / PLAN))
        summary.write_summary(summary.robustness_summary(maps.to_dict()), tmp[flat])
    LOG.info("robustness %s: %d mechanism(s), %d 2-D map(s), %d FCE runs; %s -> %s/, %s%s",
             h.name, len(maps.maps), len(maps.pairs), maps.fce_runs,
             " ".join(maps.sentences) or "no mechanism named", out, flat,
             paths.scope_note(c.paths, p, c.dataset.name))
    return [out / q.relative_to(tmp[out]) for q in written] + [flat]
