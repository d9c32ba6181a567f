"""The ``report`` stage: ``reports/fce.md`` and its figures from the FCE results."""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path
from typing import Any

import yaml

from toothpbd.config import as_config
from toothpbd.errors import ConfigError
from toothpbd.io import atomic_directory
from toothpbd.pipeline import LOG, paths, summary
from toothpbd.reporting.report import load_results, write_report
from toothpbd.reporting.report_html import write_report_html
from toothpbd.reporting.robustness import load_robustness

#: what a run's results depend on in the repository (its working-tree changes are
#: named), besides the pipeline-level params file (``paths.files.params``)
SOURCES = ("src", "stages", "conf", "dvc.yaml")


def source_revision(params: str, root: str | Path = ".") -> str:
    """The git commit that last changed the code or configuration of ``root``
    (:data:`SOURCES` and ``params``), and whether they differ from it.

    ``"<sha>"``, ``"<sha> with uncommitted changes to conf/config.yaml, …"`` (as under
    ``dvc exp run -S``), or ``"unknown (not a git checkout)"``. A commit of results
    alone (``dvc.lock``, ``metrics/summary/``) or of documentation leaves it as it
    was, so the report of a fresh clone's ``dvc repro`` has the bytes ``dvc.lock``
    records; HEAD's commit where no commit touches them (a shallow clone's history).
    """
    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True,
                              check=False, timeout=60)
    try:
        head = git("rev-parse", "HEAD")
    except (OSError, subprocess.TimeoutExpired):
        return "unknown (git is not available)"
    if head.returncode != 0:
        return "unknown (not a git checkout)"
    last = git("log", "-1", "--format=%H", "--", *SOURCES, params)
    changed = git("status", "--porcelain", "--untracked-files=no", "--", *SOURCES, params)
    files = sorted(line[3:] for line in changed.stdout.splitlines() if line.strip())
    sha = last.stdout.strip() or head.stdout.strip()
    if not files:
        return sha
    shown = ", ".join(files[:5]) + (f" and {len(files) - 5} more" if len(files) > 5 else "")
    return f"{sha} with uncommitted changes to {shown}"


def run_header(results: dict[str, dict], dataset: str, params: str) -> dict[str, str]:
    """Dataset, seed and configuration hash of the reported results, from what each
    ``reproduce`` run recorded (``run`` of its metrics), and the source revision
    (``params``: the pipeline-level params file, ``paths.files.params``)."""
    runs = {name: r["metrics"].get("run") or {} for name, r in results.items()}
    datasets = sorted({str(v.get("dataset", dataset)) for v in runs.values()})
    seeds = sorted({str(v.get("seed", "unknown")) for v in runs.values()})
    hashes = [f"{name}:{v.get('config_sha256', 'unknown')}" for name, v in sorted(runs.items())]
    combined = hashlib.sha256("\n".join(hashes).encode()).hexdigest()
    return {"dataset": ", ".join(datasets), "seed": ", ".join(seeds),
            "config": combined[:12], "commit": source_revision(params)}


def report(cfg: Any) -> list[Path]:
    """Report ``report.hypotheses`` (empty: those of ``params.yaml``, else every result)."""
    c = as_config(cfg)
    p = paths.for_run(c.paths, c.dataset.name)
    names = list(c.report.hypotheses)
    metrics_dir, processed_dir = paths.fce_results(p, c.report.results)
    params = paths.params_file(c.paths)
    if not names and c.report.results == c.paths.files.fce and params.exists():
        # the simulated runs: the hypotheses `dvc repro` ran
        names = list((yaml.safe_load(params.read_text()) or {}).get("hypotheses", []))
    if not names:
        names = sorted(q.stem for q in metrics_dir.glob("*.json"))
    if not names:
        raise ConfigError("report.hypotheses", [], "no hypothesis to report (list them in "
                          f"{params} `hypotheses` or report.hypotheses)")
    results = load_results(metrics_dir, processed_dir, names, c.paths.files.fce_tables)
    header = run_header(results, c.dataset.name, c.paths.files.params)
    out_dir = Path(c.report.out_dir if c.report.out_dir is not None else p.reports_dir)
    # the robustness maps are of the simulated rig: a lab's own runs have none
    maps = (load_robustness(paths.robustness(p), names, Path(c.paths.calibration))
            if c.report.results == c.paths.files.fce else None)
    with atomic_directory(out_dir) as tmp:
        written = write_report(results, tmp, header, c.paths.files.report_figures, maps)
        written.append(write_report_html(results, tmp, c.viewer.max_points))
    summary.write_series(summary.rates_series(results),
                         paths.series(p, f"{c.report.results}_rates"))
    verdicts = [r["metrics"]["verdict"] for r in results.values()]
    counts = ", ".join(f"{verdicts.count(v)} {v}" for v in
                       ("supported", "not supported", "inconclusive") if v in verdicts)
    LOG.info("report: %d hypotheses (%s); dataset %s, seed %s, config %s -> %s, %s, "
             "%d figures%s", len(results), counts, header["dataset"], header["seed"],
             header["config"], out_dir / "fce.md", out_dir / "fce.html", len(written) - 2,
             paths.scope_note(c.paths, p, c.dataset.name))
    return [out_dir / q.relative_to(tmp) for q in written]
