"""The ``toothpbd`` command line.

``toothpbd validate PATH...`` checks recordings against the raw-recording
format (``docs/recording-format.md``); PATH is a stream file, a demonstration
directory or a dataset directory. ``toothpbd info PATH...`` summarises them in a
table. ``toothpbd view PATH`` writes the interactive viewer's pages of a
demonstration, a dataset or an experiment (``docs/viewer.md``). ``toothpbd collect
SWEEP_DIR`` collects a ``reproduce`` multirun into one table. ``toothpbd plan H``
gives the power and sample sizes of a hypothesis's test and a sequential design;
``toothpbd robustness H`` maps its verdict over the rig's mechanisms
(``docs/planning.md``). ``validate`` and
``info`` compose ``conf/`` as the stages do (``-o key=value`` for any setting), so
they reach the verdict the ``transform`` stage reaches.

Exit codes, the same for every command: 0 success; 1 the data is invalid or there
is none (every problem is printed; ``info``, a summary, exits 1 only when it finds no
demonstration, and marks the invalid ones in its table); 2 the command line or a
setting is wrong (an unknown option, key or value, named).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from hydra.errors import HydraException
from omegaconf.errors import OmegaConfBaseException

from toothpbd import __version__
from toothpbd.config import Config, check_config, load_config
from toothpbd.config.store import CONF_DIR
from toothpbd.data.params import ValidationConfig
from toothpbd.data.recording import (
    SETUP_FILE,
    STREAMS,
    Recording,
    find_rosbag,
    list_demos,
    load_demo,
    no_demonstration,
    read_csv_stream,
    read_parquet_stream,
    read_setup,
    survey_dataset,
)
from toothpbd.data.validation import (
    apply_strict,
    check_setup,
    check_time,
    check_units,
    check_values,
    errors,
    inspect_demo,
)
from toothpbd.errors import (
    ConfigError,
    DatasetError,
    Problem,
    RecordingError,
    ToothpbdError,
    field_label,
)

#: exit codes of every command (module docstring, README "Command line")
EXIT_OK, EXIT_INVALID, EXIT_USAGE = 0, 1, 2


def _demo_dirs(path: Path) -> list[Path] | None:
    """Demonstration directories that ``path`` stands for; None if it is a single file."""
    if path.is_file():
        return None
    if (path / SETUP_FILE).exists():
        # "." or "x/..": the directory's own name is the one its setup.yaml must give
        return [path.resolve() if path.name in ("", "..") else path]
    return list_demos(path)


def _check_file(path: Path, vcfg: ValidationConfig) -> list[Problem]:
    """Checks of one stream file, with the setup beside it if there is one."""
    if path.name == SETUP_FILE:
        setup, problems = read_setup(path)
        if setup is not None:
            problems += check_setup(setup, str(path), vcfg)
        return problems
    stream_name = path.stem
    if stream_name not in STREAMS or path.suffix not in (".parquet", ".csv"):
        return [Problem(str(path), "unknown_file",
                        "expected pose/wrench .parquet/.csv, setup.yaml or a directory")]
    reader = read_parquet_stream if path.suffix == ".parquet" else read_csv_stream
    stream, problems = reader(path, stream_name)
    setup, setup_problems = read_setup(path.parent / SETUP_FILE)
    if setup is None and (path.parent / SETUP_FILE).exists():
        problems += setup_problems
    if stream is not None:
        rate = setup.rates_hz.get(stream_name) if setup is not None else None
        with np.errstate(all="ignore"):   # bad values are reported, not warned about
            problems += check_values(stream) + check_time(stream, rate, vcfg)
            problems += check_units(stream, setup, vcfg)
    return problems


def _config(args: argparse.Namespace) -> Config:
    """``conf/`` composed as the stages compose it, with the command's overrides."""
    overrides = list(getattr(args, "override", None) or [])
    for flag, key in (("max_gap_factor", "validation.max_gap_factor"),
                      ("fill_gaps", "repair.fill_gaps_max_samples"),
                      ("pose_topic", "topics.pose"), ("wrench_topic", "topics.wrench")):
        value = getattr(args, flag, None)
        if value is not None:
            overrides.append(f"{key}={value}")
    if getattr(args, "drop_duplicate_rows", False):
        overrides.append("repair.drop_duplicate_rows=true")
    cfg = load_config(*overrides, conf_dir=conf_dir())
    check_config(cfg, demonstrating=False)
    return cfg


def conf_dir() -> Path:
    """The ``conf/`` the commands compose: the working directory's, as a stage script run
    there composes its checkout's; else (no ``conf/`` of this project there: its
    ``config.yaml`` and ``hypothesis/``) the package's."""
    here = Path.cwd() / "conf"
    ours = (here / "config.yaml").is_file() and (here / "hypothesis").is_dir()
    return here if ours else CONF_DIR


#: the codes of the transform stage's analysis rejecting a demonstration
ANALYSIS_CODES = ("no_rocking", "too_few_primitives", "constant_channel", "over_trimmed")


def _transform_problems(d: Path, cfg: Config, topics: dict[str, str],
                        loaded: tuple[Recording, list[Problem]]) -> list[Problem]:
    """What the ``transform`` stage finds in the valid demonstration ``d`` beyond
    validation, as the stage finds it, with the directory for their file: the rejections
    of its analysis (Ch 4: no rocking, too few primitives, a constant tooth-frame
    channel, trimmed too far), warnings where ``transform.exclude_bad_demos`` makes the
    stage leave the demonstration out instead; and a trimming window too long for it
    (``window_too_long``, an error under ``validation.strict``). A demonstration the
    stage does not read (a hidden or ``truth`` directory) has none. ``loaded``: ``d``
    as :func:`~toothpbd.data.recording.load_demo` read it (ingested here, not read
    again). The analysis runs without the search for the events of Sec 4-4, which
    rejects nothing: every rejection comes before it, and the rest of the analysis is
    the same without it (:func:`~toothpbd.analysis.analyse.analyse_demo`)."""
    from toothpbd.analysis.analyse import analyse_demo
    from toothpbd.data.ingest import ingest_dataset
    from toothpbd.data.plausibility import check_window

    # absolute, not resolved: a demonstration linked into the dataset keeps its own name
    where = Path(os.path.abspath(d))
    if not list_demos(where.parent, [where.name]):
        return []
    try:
        ing = ingest_dataset(where.parent, cfg.validation, cfg.repair, cfg.align, topics,
                             only=[where.name], loaded={where.name: loaded}, survey=False,
                             plausibility=False)
    except (DatasetError, RecordingError):
        return []
    t = ing.samples["t_s"].to_numpy()
    found = [dataclasses.replace(q, file=str(d)) for q in apply_strict(check_window(
        "transform.trim_window_s", cfg.transform.trim_window_s,
        {where.name: float(t.max() - t.min())}, cfg.validation), cfg.validation)]
    try:
        analyse_demo(where.name, ing.samples, ing.setups[where.name], cfg.transform,
                     events=False)
    except RecordingError as exc:
        excluded = cfg.transform.exclude_bad_demos
        what = ("the transform stage leaves it out (transform.exclude_bad_demos)" if excluded
                else "the transform stage rejects it")
        found += [dataclasses.replace(q, file=str(d), message=f"{what}: {q.message}",
                                      severity="warning" if excluded else q.severity)
                  for q in exc.problems]
    return found


def cmd_validate(args: argparse.Namespace) -> int:
    cfg = _config(args)
    vcfg, rcfg = cfg.validation, cfg.repair
    topics = {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench}
    report: list[dict] = []
    for raw in args.paths:
        path = Path(raw)
        if not path.exists():
            report.append({"path": raw, "valid": False,
                           "problems": [{"code": "missing_file", "message": "path not found"}]})
            continue
        demos = _demo_dirs(path)
        if demos is None:
            items = [(path, "file", _check_file(path, vcfg))]
        elif not demos:
            why = no_demonstration(path)
            # a demonstration's own directory given, its metadata file misnamed
            own = sorted(q.name for q in path.iterdir()
                         if q.is_file() and q.stem.lower() == "setup" and q.name != SETUP_FILE)
            if own:
                why += (f"; {path.name}/ itself holds {', '.join(own)}: a demonstration's "
                        f"metadata file must be named {SETUP_FILE}")
            items = [(path, "dataset", [Problem(str(path), "missing_file",
                                                f"no demonstration: {why}")])]
        else:
            items = []
            if not (path / SETUP_FILE).exists():
                # the dataset's own entries (unread files beside the demonstrations)
                surveyed = apply_strict(survey_dataset(path), vcfg)
                if surveyed:
                    items.append((path, "dataset", surveyed))
            left_out = 0
            for d in demos:
                with np.errstate(all="ignore"):   # as inspect_demo reads it
                    loaded = load_demo(d, topics)
                # inspect_demo repairs the streams in place: the stage's ingest gets them
                # as read
                _, problems, _, _ = inspect_demo(d, vcfg, rcfg, topics, copy.deepcopy(loaded))
                if not errors(problems):
                    found = _transform_problems(d, cfg, topics, loaded)
                    left_out += any(q.code in ANALYSIS_CODES for q in found)
                    problems += found
                items.append((d, "demonstration", problems))
            if cfg.transform.exclude_bad_demos and left_out == len(demos) \
                    and not (path / SETUP_FILE).exists():
                # the stage leaves each of the dataset's out, then has none to analyse
                items.append((path, "dataset", [Problem(
                    str(path), "no_demonstration", "the transform stage would leave out every "
                    "demonstration (transform.exclude_bad_demos) and stop: none is left")]))
        for p, kind, problems in items:
            report.append({"path": str(p), "kind": kind, "valid": not errors(problems),
                           "problems": [dict(q.__dict__) for q in problems]})
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for item in report:
            n_err = sum(q.get("severity", "error") == "error" for q in item["problems"])
            n_warn = len(item["problems"]) - n_err
            note = f"  ({n_warn} warning(s))" if n_warn else ""
            if item["valid"]:
                print(f"OK       {item['path']}{note}")
            else:
                print(f"INVALID  {item['path']}  ({n_err} problem(s)){note}")
            for q in item["problems"]:
                where = q.get("file", item["path"])
                col = f": {field_label(where)} {q['column']}" if q.get("column") else ""
                mark = "warning: " if q.get("severity") == "warning" else ""
                print(f"  - {where}{col}: {mark}{q['message']} [{q['code']}]")
    n_bad = sum(not i["valid"] for i in report)
    n_warn = sum(q.get("severity") == "warning" for i in report for q in i["problems"])
    if not args.json:
        # the counts are of demonstrations and files; a dataset's own listing is not one
        checked = [i for i in report if i.get("kind") != "dataset"]
        bad = sum(not i["valid"] for i in checked)
        datasets = [i["path"] for i in report if i.get("kind") == "dataset" and not i["valid"]]
        print(f"{len(checked) - bad} valid, {bad} invalid, {n_warn} warning(s)"
              + (f"; invalid dataset listing(s): {', '.join(datasets)}" if datasets else ""))
    return EXIT_INVALID if n_bad else EXIT_OK


def _info_row(d: Path, cfg: Config, topics: dict[str, str]) -> dict:
    """The summary of one demonstration: format, setup, and per stream rows, duration
    and median rate."""
    rec, problems, rows_read, _ = inspect_demo(d, cfg.validation, cfg.repair, topics)
    row: dict = {"demo": str(d), "format": rec.format, "valid": not errors(problems),
                 "problems": len(errors(problems)),
                 "warnings": len(problems) - len(errors(problems))}
    if rec.setup is not None:
        row.update(jaw=rec.setup.jaw, tooth=rec.setup.tooth,
                   clock_offset_s=rec.setup.clock_offset_s)
    for name in STREAMS:
        s = rec.stream(name)
        if s is not None and "t_s" in s.data and len(s.data) > 1:
            t = s.data["t_s"].to_numpy()
            dt = np.diff(t)
            rate = 1.0 / float(np.median(dt)) if (dt > 0).any() else float("nan")
            row[name] = {"rows": rows_read.get(name, 0),
                         "duration_s": round(float(np.nanmax(t) - np.nanmin(t)), 6),
                         "median_rate_hz": round(rate, 3)}
    bag = find_rosbag(d)
    if bag is not None:
        row["rosbag2"] = str(bag)
    return row


INFO_COLUMNS = ("demo", "format", "jaw", "tooth", "valid", "pose rows", "pose s", "pose Hz",
                "wrench rows", "wrench s", "wrench Hz", "offset s")


def info_table(rows: list[dict]) -> str:
    """The rows of ``info`` as an aligned text table (one line per demonstration)."""
    def cells(r: dict) -> list[str]:
        out = [r["demo"], r["format"], r.get("jaw", "?"), r.get("tooth", "?"),
               "yes" if r["valid"] else f"no ({r['problems']})"]
        for name in STREAMS:
            s = r.get(name)
            out += ([str(s["rows"]), f"{s['duration_s']:.1f}", f"{s['median_rate_hz']:.1f}"]
                    if s else ["–", "–", "–"])
        off = r.get("clock_offset_s")
        out.append("–" if off is None else f"{off:g}")
        return out
    table = [list(INFO_COLUMNS), *[cells(r) for r in rows]]
    widths = [max(len(row[i]) for row in table) for i in range(len(INFO_COLUMNS))]
    numeric = {i for i, c in enumerate(INFO_COLUMNS) if c.endswith(("rows", " s", "Hz"))}
    lines = ["  ".join(c.rjust(w) if i in numeric else c.ljust(w)
                       for i, (c, w) in enumerate(zip(row, widths, strict=True))).rstrip()
             for row in table]
    return "\n".join([lines[0], "  ".join("-" * w for w in widths), *lines[1:]])


def cmd_info(args: argparse.Namespace) -> int:
    cfg = _config(args)
    topics = {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench}
    rows, missing = [], []
    for raw in args.paths:
        path = Path(raw)
        demos = _demo_dirs(path) if path.exists() else []
        if not demos:
            missing.append(raw)
            print(f"info: {raw}: no demonstration found: {no_demonstration(path)}",
                  file=sys.stderr)
            continue
        rows += [_info_row(d, cfg, topics) for d in demos]
    if args.json:
        print(json.dumps(rows, indent=2))
    elif rows:
        print(info_table(rows))
        n_bad = sum(not r["valid"] for r in rows)
        print(f"{len(rows)} demonstration(s), {n_bad} invalid"
              + (" (`toothpbd validate` lists the problems)" if n_bad else ""))
    return EXIT_INVALID if missing or not rows else EXIT_OK


def cmd_collect(args: argparse.Namespace) -> int:
    from toothpbd.config.store import sweep_jobs
    from toothpbd.experiments.sweeps import collect_sweep
    from toothpbd.io import write_csv

    try:
        table, skipped = collect_sweep(args.sweep_dir, sweep_jobs(args.sweep_dir))
    except ToothpbdError as exc:
        print(f"collect: {exc}", file=sys.stderr)
        return EXIT_INVALID
    for path, reason in skipped:
        print(f"collect: skipped {path}: {reason}", file=sys.stderr)
    out = Path(args.sweep_dir) / "collected.csv"
    write_csv(table, out)
    print(table.to_string(index=False))
    print(f"\nwritten: {out}")
    return EXIT_OK


def _hypothesis_name(arg: str, overrides: list[str] | None = None) -> str:
    """The hypothesis a ``plan`` or ``robustness`` argument names: ``h3_fz_crucial``, or
    its file ``h3_fz_crucial.yaml`` / ``conf/hypothesis/h3_fz_crucial.yaml`` (the file's
    name without ``.yaml``: Hydra's choice of ``conf/hypothesis/``, or of a lab's
    ``<dir>/hypothesis/`` that ``-o hydra.searchpath=[file://<dir>]`` adds).

    Raises
    ------
    ConfigError
        For a file outside the ``hypothesis/`` directories the commands compose, which
        Hydra cannot select, or one that a file of its name before it on the search path
        shadows (Hydra would compose that one).
    """
    from toothpbd.config.store import search_path_dirs

    if not arg.endswith(".yaml"):
        return arg
    path = Path(arg)
    groups = [(d / "hypothesis").resolve() for d in search_path_dirs(conf_dir(), overrides or [])
              if (d / "hypothesis").is_dir()]
    folder = path.parent.resolve()      # the folder it is listed in (a link's own)
    if path.is_file() and folder in groups:
        first = next(g / path.name for g in groups if (g / path.name).is_file())
        if first.parent != folder:
            raise ConfigError("hypothesis", arg,
                              f"is shadowed by {first}, the file of that name Hydra composes "
                              "(the first on its search path): give yours a name of its own")
    elif path.is_file():
        given = [o for o in overrides or [] if o.startswith("hydra.searchpath=")]
        lab = f"file://{folder.parent}" if folder.name == "hypothesis" else "file://<dir>"
        add = (f"add {lab} to {given[0]}" if given else f"add -o hydra.searchpath=[{lab}]")
        keep = "" if folder.name == "hypothesis" else \
            f"keep it as <dir>/hypothesis/{path.stem}.yaml and "
        raise ConfigError("hypothesis", arg,
                          "is a file outside " + " and ".join(f"{g}/" for g in groups)
                          + ", the hypotheses the commands compose: copy it there and name "
                          f"it as {path.stem}, or {keep}{add}")
    return path.stem


def cmd_plan(args: argparse.Namespace) -> int:
    from toothpbd.config.store import search_path_dirs
    from toothpbd.experiments.control_node import policy_shapes
    from toothpbd.experiments.hypothesis import arm_policies, shape_key
    from toothpbd.experiments.params import alpha_of
    from toothpbd.experiments.planning import format_plan, plan_hypothesis, rig_power
    from toothpbd.pipeline.paths import for_run
    from toothpbd.pipeline.reproduce import check_hypothesis_file, fce_run

    if args.rig is not None and args.rig < 0:
        print(f"plan: --rig {args.rig}: must be >= 0 (0: no simulation on the rig)",
              file=sys.stderr)
        return EXIT_USAGE
    if args.min_effect is not None and not 0 < args.min_effect < 1:
        print(f"plan: --min-effect {args.min_effect}: must be in (0, 1), the effect in the "
              "predicted direction (as plan.min_effect)", file=sys.stderr)
        return EXIT_USAGE
    args.hypothesis = _hypothesis_name(args.hypothesis, args.override)
    args.override = [f"hypothesis={args.hypothesis}", *(args.override or [])]
    cfg = _config(args)
    # the checks reproduce makes before any trial: a plan for a hypothesis it would refuse
    # would be a plan for nothing
    check_hypothesis_file(cfg, args.hypothesis, search_path_dirs(conf_dir(), args.override),
                          overrides=args.override)
    run = fce_run(cfg, cfg.execution.n_jobs)
    h = cfg.hypothesis
    models = Path(for_run(cfg.paths, cfg.dataset.name).models_dir)
    policies = arm_policies(run, reachable=False)
    # as reproduce does when the robot runs here: every arm's learned policy shape exists
    # (not for a lab's own recordings, nor before learn_gmr has learned any policy)
    if cfg.fce.recordings is None and any(models.glob("policy_*.npz")):
        for i, policy in enumerate(policies):
            policy_shapes(models, policy.shape, shape_key(h, i))
    alpha = alpha_of(h, cfg.fce)
    try:
        plan = plan_hypothesis(h, alpha, cfg.plan, args.min_effect)
    except ValueError as exc:
        # the settings that made the planned rates: the effect, and the rate it moves
        given = ("--min-effect" if args.min_effect is not None else
                 "plan.min_effect" if len(h.arms) == 1 else "hypothesis.min_effect")
        base = ("hypothesis.p0" if len(h.arms) == 1 else
                "plan.opposite_rate" if h.paired else "plan.control_rate")
        hint = "; plan for a smaller one with --min-effect" if args.min_effect is None else ""
        print(f"plan: {exc}: the effect is {given}, the rate it moves {base}{hint}",
              file=sys.stderr)
        return EXIT_USAGE
    replicates = args.rig if args.rig is not None else cfg.plan.rig_replicates
    rig = (rig_power(run, models, replicates, plan.design)
           if replicates > 0 else None)
    if args.json:
        out = plan.to_dict() | {"rig": dataclasses.asdict(rig) if rig is not None else None}
        print(json.dumps(out, indent=2))
        return EXIT_OK
    print(format_plan(plan))
    if rig is not None:
        print("\n" + rig.format())
    return EXIT_OK


def cmd_robustness(args: argparse.Namespace) -> int:
    from toothpbd.config.store import search_path_dirs
    from toothpbd.pipeline.robustness import (
        check_hypothesis_names,
        compute_maps,
        mechanisms,
        write_maps,
    )

    args.hypothesis = _hypothesis_name(args.hypothesis, args.override)
    args.override = [f"hypothesis={args.hypothesis}", *(args.override or [])]
    cfg = _config(args)
    check_hypothesis_names(cfg, [d / "hypothesis" for d in
                                 search_path_dirs(conf_dir(), args.override)])
    r = cfg.robustness
    names = mechanisms(cfg, args.mechanism)
    pairs = [list(p) for p in (args.pair or r.pairs.get(cfg.hypothesis.name, []))]
    same = [p for p in args.pair or [] if p[0] == p[1]]
    if same:
        print(f"robustness: --pair {same[0][0]} {same[0][1]}: a 2-D map needs two different "
              "mechanisms", file=sys.stderr)
        return EXIT_USAGE
    if not names and not pairs:
        print(f"robustness: {cfg.hypothesis.name} names no rig mechanism in depends_on; "
              "name one with --mechanism", file=sys.stderr)
        return EXIT_USAGE
    maps = compute_maps(cfg, cfg.paths.models_dir, names, pairs, cfg.execution.n_jobs,
                        args.override)
    written = write_maps(maps, Path(args.out or r.out_dir) / cfg.hypothesis.name,
                         cfg.hypothesis.name)
    if maps.maps:
        cols = ["mechanism", "value", "kind", "verdict", "effect", "low", "high"]
        print(maps.table()[cols].to_string(index=False, float_format=lambda x: f"{x:.3g}"))
        print()
    for text in maps.sentences:
        print(text)
    for path in written:
        print(f"written: {path}")
    return EXIT_OK


def _view_target(path: Path, cfg: Config) -> tuple[str, str]:
    """What ``toothpbd view`` was given: (``demo`` | ``dataset`` | ``experiment`` |
    ``experiments``, name).

    An experiment is named by its metrics file (``<metrics_dir>/fce/<h>.json``), its
    processed directory (``<processed_dir>/fce/<h>/``) or its recordings
    (``<raw_root>/fce/<h>/``); ``fce_lab`` in place of ``fce`` for a lab's own runs;
    every experiment by ``<metrics_dir>/fce/``;
    or by the directory of one run (``fce.out_dir``, a sweep job: ``metrics.json``,
    ``processed/``, ``raw/``).
    """
    p = cfg.paths
    groups = (p.files.fce, p.files.fce_lab)
    parent = path.resolve().parent
    if path.is_dir() and path.resolve().name in groups and \
            parent == Path(p.metrics_dir).resolve():
        return "experiments", path.resolve().name
    if path.suffix == ".json" and parent.name in groups and \
            parent.parent == Path(p.metrics_dir).resolve():
        return "experiment", f"{parent.name}/{path.stem}"
    for root in (Path(p.processed_dir), Path(p.raw_root)):
        if path.is_dir() and parent.name in groups and parent.parent == root.resolve():
            return "experiment", f"{parent.name}/{path.name}"
    if path.is_dir() and (path / "metrics.json").exists() and (path / "processed").is_dir():
        return "experiment", f"run/{path.name}"   # fce.out_dir or a sweep job's directory
    if (path / SETUP_FILE).exists():
        return "demo", path.name
    if path.is_dir() and list_demos(path):
        return "dataset", path.name
    raise DatasetError(f"{path}: not a demonstration (no {SETUP_FILE}), a dataset (no "
                       "sub-directory with one) or an experiment's results "
                       f"({p.metrics_dir}/{p.files.fce}/<h>.json)")


def cmd_view(args: argparse.Namespace) -> int:
    from toothpbd.pipeline import paths
    from toothpbd.reporting.site import (
        ProcessedFiles,
        ReadSettings,
        view_dataset,
        view_demo,
        view_experiment,
        view_experiments,
        view_trial,
    )

    cfg = _config(args)
    path = Path(args.path)
    if not path.exists():
        print(f"view: {path} does not exist", file=sys.stderr)
        return EXIT_INVALID
    kind, name = _view_target(path, cfg)
    s = ReadSettings(cfg.validation, cfg.repair, cfg.align,
                     {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench}, cfg.transform,
                     cfg.viewer, cfg.paths.files.fce_tables["trials"])
    p = cfg.paths
    out = Path(args.out) if args.out else Path(cfg.viewer.out_dir) / name.replace("/", "_")
    transform_files = ProcessedFiles(paths.samples(p), paths.primitives(p), paths.changepoints(p),
                                     str(p.processed_dir))
    if kind == "experiments":
        lab = name == p.files.fce_lab
        runs = {}
        for m in sorted(path.glob("*.json")):
            raw, processed, metrics = paths.fce(p, m.stem, lab=lab)
            if lab:
                raw = Path(cfg.fce.recordings) if cfg.fce.recordings else None
            runs[m.stem] = (metrics, processed, raw)
        if not runs:
            raise DatasetError(f"{path} holds no experiment's metrics (<h>.json)")
        written = view_experiments(runs, s, out, f"from {path}")
    elif kind == "experiment":
        group, h = name.split("/")
        if group == "run":
            raw, processed, metrics = path / "raw", path / "processed", path / "metrics.json"
        else:
            lab = group == p.files.fce_lab
            raw, processed, metrics = paths.fce(p, h, lab=lab)
            if lab:
                raw = Path(cfg.fce.recordings) if cfg.fce.recordings else None
        written = view_experiment(metrics, processed, raw, s, out)
    elif kind == "dataset":
        written = view_dataset(path, s, out, transform_files, paths.metrics(p, "transform"))
    else:
        dataset = path.resolve().parent
        if dataset.parent == (Path(p.raw_root) / p.files.fce).resolve():   # an FCE trial
            written = view_trial(path, paths.fce(p, dataset.name)[1], s, out)
        else:
            written = view_demo(path, s, out, transform_files, paths.metrics(p, "transform"))
    print(f"written: {written}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="toothpbd", description=__doc__.split("\n\n")[0],
        epilog="exit codes: 0 success; 1 invalid data or none found (info: none found; "
        "its table marks the invalid); 2 a wrong option or setting")
    parser.add_argument("--version", action="version", version=f"toothpbd {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    v = sub.add_parser("validate", help="check recordings against the raw-recording format")
    v.add_argument("paths", nargs="+", help="stream file, demonstration or dataset directory")
    v.add_argument("--json", action="store_true", help="print the report as JSON")
    v.add_argument("--max-gap-factor", type=float, default=None,
                   help="a time step above this many nominal periods is a gap "
                   "(validation.max_gap_factor; default: conf/)")
    v.add_argument("--drop-duplicate-rows", action="store_true",
                   help="drop exact duplicate rows before checking (repair.drop_duplicate_rows)")
    v.add_argument("--fill-gaps", type=int, default=None, metavar="N",
                   help="fill holes of up to N samples before checking "
                   "(repair.fill_gaps_max_samples)")
    v.add_argument("--pose-topic", default=None, help="rosbag2 pose topic (topics.pose)")
    v.add_argument("--wrench-topic", default=None, help="rosbag2 wrench topic (topics.wrench)")
    v.set_defaults(func=cmd_validate)
    i = sub.add_parser("info", help="summarise demonstrations in a table")
    i.add_argument("paths", nargs="+", help="demonstration or dataset directory")
    i.add_argument("--json", action="store_true", help="print the summary as JSON")
    for p in (v, i):
        p.add_argument("-o", "--override", action="append", metavar="KEY=VALUE",
                       help="a setting of conf/, as a stage takes it (e.g. "
                       "validation.min_rows=100); repeatable")
    i.set_defaults(func=cmd_info)
    c = sub.add_parser("collect", help="collect a reproduce multirun into one table")
    c.add_argument("sweep_dir", help="the multirun directory (multirun/<date>_<time>)")
    c.set_defaults(func=cmd_collect)
    w = sub.add_parser("view", help="write the interactive viewer's HTML pages "
                       "(docs/viewer.md)")
    w.add_argument("path", help="a demonstration directory, a dataset directory, an "
                   "experiment's results (metrics/fce/<h>.json, data/processed/fce/<h>/ or "
                   "data/raw/fce/<h>/), or every experiment (metrics/fce/)")
    w.add_argument("--out", default=None, help="output directory (default: "
                   "viewer.out_dir/<name>)")
    w.add_argument("-o", "--override", action="append", metavar="KEY=VALUE",
                   help="a setting of conf/, as a stage takes it (e.g. "
                   "paths.processed_dir=/elsewhere/processed); repeatable")
    w.set_defaults(func=cmd_view)
    pl = sub.add_parser("plan", help="power, sample size and a sequential design of a "
                        "hypothesis's test (docs/planning.md)")
    pl.add_argument("hypothesis", help="a conf/hypothesis/<name>.yaml")
    pl.add_argument("--min-effect", type=float, default=None,
                    help="the effect to plan for (default: the hypothesis's min_effect; "
                    "one arm: plan.min_effect)")
    pl.add_argument("--rig", type=int, default=None, metavar="N",
                    help="also run the FCE N times on the rig (new seeds) for its own power "
                    "(plan.rig_replicates; needs the learned models)")
    pl.add_argument("--json", action="store_true", help="print the plan as JSON")
    pl.add_argument("-o", "--override", action="append", metavar="KEY=VALUE",
                    help="a setting of conf/ (e.g. plan.opposite_rate=0.1); repeatable")
    pl.set_defaults(func=cmd_plan)
    rb = sub.add_parser("robustness", help="the verdict of a hypothesis over the rig's "
                        "mechanisms, with its flip points (docs/planning.md)")
    rb.add_argument("hypothesis", help="a conf/hypothesis/<name>.yaml")
    rb.add_argument("--mechanism", action="append", metavar="KEY",
                    help="a rig key to map besides the hypothesis's depends_on (e.g. "
                    "plastic.yield_fraction); repeatable")
    rb.add_argument("--pair", nargs=2, action="append", metavar=("KEY1", "KEY2"),
                    help="map two rig keys together in 2-D (default: "
                    "robustness.pairs.<hypothesis>); repeatable")
    rb.add_argument("--out", default=None,
                    help="output directory (default: robustness.out_dir); the maps go to "
                    "<out>/<hypothesis>/")
    rb.add_argument("-o", "--override", action="append", metavar="KEY=VALUE",
                    help="a setting of conf/ (e.g. hypothesis.trials=10); repeatable")
    rb.set_defaults(func=cmd_robustness)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; its exit code (:data:`EXIT_OK`, :data:`EXIT_INVALID`,
    :data:`EXIT_USAGE`; argparse's own usage errors exit 2 too)."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ConfigError as exc:   # a bad setting, named
        print(f"{args.command}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ToothpbdError as exc:   # bad data, named
        print(f"{args.command}: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except (HydraException, OmegaConfBaseException) as exc:   # an unknown key, a wrong type
        # Hydra's "Error merging override k=v" keeps the reason in the exception's cause
        cause = exc.__cause__
        reason = f"\n{cause}" if cause is not None and str(cause) not in str(exc) else ""
        print(f"{args.command}: {exc}{reason}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
