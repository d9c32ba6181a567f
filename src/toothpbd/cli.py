"""The ``toothpbd`` command line.

``toothpbd validate PATH...`` checks recordings against the raw-recording
format (``docs/recording-format.md``); PATH is a stream file, a demonstration
directory or a dataset directory. ``toothpbd info PATH`` summarises them.
``toothpbd view PATH`` writes the interactive viewer's pages of a demonstration,
a dataset or an experiment (``docs/viewer.md``).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from hydra.errors import HydraException
from omegaconf.errors import OmegaConfBaseException

from toothpbd import __version__
from toothpbd.config import Config, check_config, load_config
from toothpbd.data.params import ValidationConfig
from toothpbd.data.recording import (
    SETUP_FILE,
    STREAMS,
    find_rosbag,
    list_demos,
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
from toothpbd.errors import DatasetError, Problem, ToothpbdError


def _demo_dirs(path: Path) -> list[Path] | None:
    """Demonstration directories that ``path`` stands for; None if it is a single file."""
    if path.is_file():
        return None
    if (path / SETUP_FILE).exists():
        return [path]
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
    cfg = load_config(*overrides)
    check_config(cfg)
    return cfg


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
            items = [(path, _check_file(path, vcfg))]
        elif not demos:
            items = [(path, [Problem(str(path), "missing_file",
                                     "no demonstration (no sub-directory with setup.yaml)")])]
        else:
            items = []
            if not (path / SETUP_FILE).exists():
                surveyed = apply_strict(survey_dataset(path), vcfg)
                if surveyed:
                    items.append((path, surveyed))
            for d in demos:
                _, problems, _, _ = inspect_demo(d, vcfg, rcfg, topics)
                items.append((d, problems))
        for p, problems in items:
            report.append({"path": str(p), "valid": not errors(problems),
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
                col = f": column {q['column']}" if q.get("column") else ""
                mark = "warning: " if q.get("severity") == "warning" else ""
                print(f"  - {where}{col}: {mark}{q['message']} [{q['code']}]")
    n_bad = sum(not i["valid"] for i in report)
    n_warn = sum(q.get("severity") == "warning" for i in report for q in i["problems"])
    if not args.json:
        print(f"{len(report) - n_bad} valid, {n_bad} invalid, {n_warn} warning(s)")
    return 1 if n_bad else 0


def cmd_info(args: argparse.Namespace) -> int:
    cfg = _config(args)
    topics = {"pose": cfg.topics.pose, "wrench": cfg.topics.wrench}
    rows = []
    for raw in args.paths:
        path = Path(raw)
        demos = _demo_dirs(path) if path.exists() else []
        if not demos:
            print(f"{raw}: no demonstration found", file=sys.stderr)
            return 2
        for d in demos:
            rec, problems, rows_read, _ = inspect_demo(d, cfg.validation, cfg.repair, topics)
            row = {"demo": str(d), "format": rec.format, "valid": not errors(problems),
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
            if find_rosbag(d) is not None:
                row["rosbag2"] = str(find_rosbag(d))
            rows.append(row)
    print(json.dumps(rows, indent=2))
    return 0


def cmd_collect(args: argparse.Namespace) -> int:
    from toothpbd.experiments.sweeps import collect_sweep

    try:
        table = collect_sweep(args.sweep_dir)
    except ToothpbdError as exc:
        print(f"collect: {exc}", file=sys.stderr)
        return 2
    out = Path(args.sweep_dir) / "collected.csv"
    from toothpbd.io import write_csv

    write_csv(table, out)
    print(table.to_string(index=False))
    print(f"\nwritten: {out}")
    return 0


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
        return 2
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
    parser = argparse.ArgumentParser(prog="toothpbd", description=__doc__.split("\n\n")[0])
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
    i = sub.add_parser("info", help="summarise demonstrations")
    i.add_argument("paths", nargs="+")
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
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ToothpbdError as exc:   # a bad setting, named
        print(f"{args.command}: {exc}", file=sys.stderr)
        return 2
    except (HydraException, OmegaConfBaseException) as exc:   # an unknown key, a wrong type
        print(f"{args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
