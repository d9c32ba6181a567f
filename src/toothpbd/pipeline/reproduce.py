"""The ``reproduce`` stage: one hypothesis's Factor-Controlled Experiment on the rig."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml

from toothpbd.config import CONF_DIR, Config, as_config, check_config
from toothpbd.config.schema import PathsConfig
from toothpbd.config.store import key_line, set_on_command_line
from toothpbd.errors import ConfigError, RecordingError
from toothpbd.experiments.experiment import run_experiment
from toothpbd.experiments.hypothesis import arm_policies, mechanisms_of
from toothpbd.experiments.params import FceRun
from toothpbd.io import output_set, write_json, write_parquet, write_yaml
from toothpbd.pipeline import LOG, paths, runtime, summary
from toothpbd.pipeline.provenance import check_provenance

#: the other hypothesis files are read by libyaml where PyYAML has it (a sweep's jobs each
#: read them all)
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

#: what an FCE result depends on, besides its hypothesis: the groups hashed into
#: ``run.config_sha256`` of its metrics (paths and process counts excluded)
RESULT_GROUPS = ("seed", "dataset", "rig", "demonstrator", "robot", "fce", "topics",
                 "validation", "repair", "align", "transform", "learn", "hypothesis")



def fce_run(c: Config, n_jobs: int) -> FceRun:
    """The experiment's inputs, taken from the configuration."""
    return FceRun(seed=c.seed, hypothesis=c.hypothesis, fce=c.fce, robot=c.robot, rig=c.rig,
                  demonstrator=c.demonstrator, validation=c.validation, repair=c.repair,
                  align=c.align, topics=c.topics, transform=c.transform, n_jobs=n_jobs,
                  batch_size=c.execution.fce_batch_size)


def config_sha256(c: Config) -> str:
    """SHA-256 of the settings an FCE result depends on (:data:`RESULT_GROUPS`), as
    canonical JSON; where its output goes (``fce.out_dir``, ``fce.recordings``), whether
    the robot's recordings are kept (``fce.keep_recordings``) and how many processes
    run it are left out."""
    values = {g: getattr(c, g) for g in RESULT_GROUPS}
    values = {g: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v
              for g, v in values.items()}
    values["fce"] = {k: v for k, v in values["fce"].items()
                     if k not in ("out_dir", "recordings", "keep_recordings")}
    text = json.dumps(values, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def fce_paths(c: Config, p: PathsConfig | None = None) -> tuple[Path, Path, Path]:
    """Raw, processed and metrics paths of one hypothesis run.

    Under ``dvc repro``: :func:`toothpbd.pipeline.paths.fce` (of ``p``, the run's
    paths). In a Hydra multirun (a sweep), or with ``fce.out_dir`` set, everything
    goes under that one directory instead (``raw/``, ``processed/``,
    ``metrics.json``), never over the DVC outputs. A lab's own runs
    (``fce.recordings``) are analysed into ``fce_lab/`` instead of ``fce/``.
    """
    out = c.fce.out_dir if c.fce.out_dir is not None else runtime.sweep_job_dir()
    if out is not None:
        root = Path(out)
        return root / "raw", root / "processed", root / "metrics.json"
    return paths.fce(p or c.paths, c.hypothesis.name, lab=c.fce.recordings is not None)


def unwritten(exc: RecordingError, tmp: Path, raw: Path) -> RecordingError:
    """``exc`` with the robot's recordings named where the stage would have published them:
    ``tmp``, their directory while the stage runs, is removed when it fails."""
    problems = [dataclasses.replace(
        q, file=q.file.replace(str(tmp), str(raw)),
        message=q.message.replace(str(tmp), str(raw))) for q in exc.problems]
    first = problems[0]
    problems[0] = dataclasses.replace(
        first, message=f"{first.message} (not kept: a stage that fails writes nothing)")
    return RecordingError(problems)


@contextlib.contextmanager
def located(path: Path | None, overrides: list[str] | None,
            cite_override: bool = True) -> Iterator[None]:
    """Add to a refusal of a ``hypothesis.*`` key where it was given: the override that
    set it, or the line of the hypothesis file ``path`` (none if neither gives it).
    Without ``cite_override`` a refusal of a key an override set is left as it is (the
    caller names the overrides)."""
    try:
        yield
    except ConfigError as exc:
        given = set_on_command_line(exc.key, overrides)
        line = key_line(path, exc.key, "hypothesis") if path is not None and not given \
            else None
        if (given is None or not cite_override) and line is None:
            raise
        where = f"set on the command line: {given}" if given else f"{path}, line {line}"
        raise ConfigError(exc.key, exc.value, f"{exc.reason} ({where})") from exc


def check_hypothesis_file(c: Config, choice: str | None,
                          conf_dir: str | Path | list[Path] | None = None,
                          overrides: list[str] | None = None, reachable: bool = False
                          ) -> None:
    """Reject a hypothesis whose ``name`` is not its file's name (it would write over
    the outputs of the hypothesis it names), two arms the robot would run with the
    same policy (the factor set to its default in one, or to the same value in both: no
    experiment can tell them apart, and its verdict would mean nothing; the
    calibration's null worlds build such designs in code, not from files), and a
    ``thesis:`` block copied from another hypothesis file (the thesis's result belongs
    to one hypothesis).

    ``choice`` is the ``hypothesis=`` option the configuration was composed with
    (None outside Hydra: only the thesis block is checked). The hypothesis's own checks
    (:func:`~toothpbd.experiments.hypothesis.arm_policies`, ``depends_on``) name the
    file and line that give the refused key, or the command-line override of
    ``overrides`` (by default the Hydra job's own, :func:`runtime.task_overrides`). The
    hypothesis files are those of ``conf_dir`` (a list: the config directories of a search
    path, :func:`~toothpbd.config.store.search_path_dirs`, the first holding the file
    composed); by default the file Hydra composed (a user's own ``--config-dir`` or
    search path too), and for the thesis block every hypothesis directory of Hydra's
    search path and the project's (a file of the same name elsewhere on the path is the
    same hypothesis, shadowed).
    ``reachable``: as :func:`~toothpbd.experiments.hypothesis.arm_policies` takes it
    (False for a plan, which answers how many trials a test needs).
    """
    if overrides is None:
        overrides = runtime.task_overrides()
    name = c.hypothesis.name
    if not re.fullmatch(r"[A-Za-z0-9_\-]+", name):
        raise ConfigError("hypothesis.name", name, "must be letters, digits, '_' or '-'")
    if conf_dir is None:
        folders = list(dict.fromkeys([*runtime.group_dirs("hypothesis"),
                                      CONF_DIR / "hypothesis"]))
        composed = runtime.option_file("hypothesis")
    else:
        folders = [Path(d) / "hypothesis" for d in
                   (conf_dir if isinstance(conf_dir, list) else [conf_dir])]
        composed = next((f / f"{choice}.yaml" for f in folders
                         if choice and (f / f"{choice}.yaml").is_file()), None)
    own = composed if composed is not None or choice is None else \
        folders[0] / f"{choice}.yaml"
    if choice is not None and name != choice:
        given = set_on_command_line("hypothesis.name", overrides)
        fix = ("leave the override out" if given else
               f"set `name: {choice}`" if re.fullmatch(r"[A-Za-z0-9_\-]+", choice) else
               "a name has no '/': move the file into hypothesis/ itself")
        raise ConfigError("hypothesis.name", name,
                          f"must equal its file's name {choice!r}: "
                          + (f"the command line sets it ({given})" if given else
                             f"{own} names itself {name!r}")
                          + f" (its outputs would go to those of {name!r}); {fix}")
    with located(own, overrides):
        mechanisms_of(c.hypothesis, c.rig)   # a near-miss rig key in depends_on is an error
        policies = arm_policies(fce_run(c, 1), reachable=reachable)
        if c.fce.recordings is None and len(c.hypothesis.arms) == 2 \
                and policies[0] == policies[1]:
            arms = [a.name for a in c.hypothesis.arms]
            raise ConfigError("hypothesis.arms", arms,
                              f"the arms {arms[0]!r} and {arms[1]!r} run the same policy "
                              f"({[dict(a.policy) for a in c.hypothesis.arms]} over "
                              "fce.policy): no experiment can tell them apart; give the "
                              "treatment arm the factor it changes")
    thesis = dataclasses.asdict(c.hypothesis.thesis)
    if not any(thesis.values()):
        return
    if own is None:                 # outside Hydra: the file named as the hypothesis is
        own = folders[0] / f"{name}.yaml"
    for path in (p for folder in folders for p in sorted(folder.glob("*.yaml"))):
        if path.stem == own.stem:       # the file itself, or one of its name it shadows
            continue
        try:
            loaded = yaml.load(path.read_text(encoding="utf-8"), Loader=SAFE_LOADER)
        except (yaml.YAMLError, UnicodeDecodeError):
            continue    # another hypothesis's broken file is its own composition's error
        other = loaded.get("thesis") if isinstance(loaded, dict) else None
        if isinstance(other, dict) and other.get("result") == thesis["result"] \
                and other.get("counts", []) == thesis["counts"]:
            raise ConfigError("hypothesis.thesis.result", thesis["result"],
                              f"{own} repeats the thesis block of "
                              f"{path}: the thesis's result belongs to that hypothesis; "
                              "remove the block from the new file (no thesis result)")


def reproduce(cfg: Any) -> dict[str, Any]:
    """Check the hypothesis, run every trial with the simulated robot, write the raw
    recordings, analyse them with the transform code and write the trial table, the
    robot's command log, a few analysed trials and the verdict (with its flat
    summary for DVC). Models learned from another dataset than ``dataset`` are an
    error naming both."""
    c = as_config(cfg)
    check_config(c, demonstrating=False)
    check_hypothesis_file(c, runtime.config_choice("hypothesis"), reachable=True)
    name = c.hypothesis.name
    p = paths.for_run(c.paths, c.dataset.name)
    check_provenance(p.models_dir, p, c.dataset.name, "the models",
                     f"run learn_gmr dataset={c.dataset.name} first")
    raw, processed, metrics_path = fce_paths(c, p)
    # under joblib or Ray one job already runs per core: its trials run in turn
    run = fce_run(c, 1 if runtime.in_parallel_sweep() else c.execution.n_jobs)
    in_sweep = c.fce.out_dir is not None or metrics_path.name == "metrics.json"
    overrides = runtime.task_overrides()
    lab = c.fce.recordings is not None
    files = [metrics_path]
    if in_sweep and overrides is not None:
        files.append(metrics_path.parent / "overrides.yaml")
    if not in_sweep:
        files.append(paths.fce_summary(p, name, lab=lab))
    dirs = [processed] if lab else [raw, processed]
    with output_set(files, dirs) as tmp:   # recordings, tables and metrics together
        try:
            exp = run_experiment(run, p.models_dir,
                                 Path(c.fce.recordings) if lab else tmp[raw])
        except RecordingError as exc:
            if lab:
                raise
            raise unwritten(exc, tmp[raw], raw) from exc
        tables = c.paths.files.fce_tables
        for key in ("trials", "commands", "node", "samples", "primitives"):
            write_parquet(getattr(exp, key), tmp[processed] / tables[key])
        metrics = exp.metrics | {"run": {"dataset": c.dataset.name, "seed": c.seed,
                                         "pair_difference": c.fce.pair_difference,
                                         "config_sha256": config_sha256(c)}}
        flat = summary.fce_summary(metrics)
        if in_sweep and overrides is not None:
            write_yaml({"overrides": overrides}, tmp[files[1]])
        if not in_sweep:
            summary.write_summary(flat, tmp[files[1]])
        write_json(metrics, tmp[metrics_path])
    # the trials the test used, and of how many where it left some out (not measured)
    rates = ", ".join(
        f"{arm} {flat[f'arm{i}_met']}/{flat[f'arm{i}_analysed']}"
        + (f" of {s['trials']} trials" if flat[f"arm{i}_analysed"] < s["trials"] else "")
        for i, (arm, s) in enumerate(metrics["arms"].items(), start=1))
    recordings = (f"{c.fce.recordings}/" if lab else f"{raw}/" if c.fce.keep_recordings
                  else "the recordings not kept (fce.keep_recordings=false)")
    # what the verdict holds under: α, and the effect with its bound against what it needs
    t = metrics["test"]
    needs = (f"min_effect {metrics['min_effect']:g}" if metrics.get("min_effect") is not None
             else f"p0 {metrics['p0']:g}")
    LOG.info("reproduce %s: %s (%s, p = %s, alpha %g; effect %+.3g, bound %+.3g, %s; %s) "
             "-> %s, %s/, %s%s", name, flat["verdict"], flat["test"], flat["p_value"],
             metrics["alpha"], t["effect"], t["effect_bound"], needs, rates, metrics_path,
             processed, recordings, paths.scope_note(c.paths, p, c.dataset.name))
    return metrics
