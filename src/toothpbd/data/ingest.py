"""Ingestion of a dataset: read → repair (if asked) → validate → align.

The first part of the ``transform`` stage (Sec 4-1 starts from its output).
Every demonstration is validated before anything is written; all problems of
all demonstrations are raised together.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from toothpbd.data.alignment import SAMPLE_COLUMNS, align_streams
from toothpbd.data.params import AlignConfig, RepairConfig, ValidationConfig
from toothpbd.data.recording import (
    Recording,
    Setup,
    list_demos,
    no_demonstration,
    survey_dataset,
)
from toothpbd.data.validation import apply_strict, errors, inspect_demo, warnings
from toothpbd.errors import DatasetError, Problem, RecordingError

#: the warning codes of entries that no reader opens
UNREAD_CODES = ("unread_file", "unread_directory")


@dataclass(frozen=True)
class IngestResult:
    """Aligned samples of every demonstration and the QC counts per demonstration."""

    samples: pd.DataFrame
    qc: dict[str, Any]
    setups: dict[str, Setup] = field(default_factory=dict)


def max_interval(align: AlignConfig, validation: ValidationConfig, wrench_rate_hz: float
                 ) -> float:
    """The widest wrench interval a pose sample may be interpolated across (s):
    ``align.max_interval_s``, or ``validation.max_gap_factor`` nominal wrench periods."""
    if align.max_interval_s is not None:
        return align.max_interval_s
    return validation.max_gap_factor / wrench_rate_hz


def ingest_dataset(
    dataset_dir: str | Path,
    validation: ValidationConfig,
    repair: RepairConfig,
    align: AlignConfig,
    topics: dict[str, str],
    only: list[str] | None = None,
    loaded: dict[str, tuple[Recording, list[Problem]]] | None = None,
    survey: bool = True,
    plausibility: bool = True,
) -> IngestResult:
    """Read, validate and align every demonstration of ``dataset_dir``.

    Returns
    -------
    IngestResult
        ``samples`` has columns :data:`~toothpbd.data.alignment.SAMPLE_COLUMNS`, one
        row per aligned pose sample, demonstrations in directory order; ``qc``
        holds, per demonstration, the rows read, repaired and dropped, and the
        warnings (unread files, plausibility) of the dataset, listed and counted.

    Raises
    ------
    DatasetError
        The directory does not exist or holds no demonstration.
    RecordingError
        Any demonstration is invalid; lists every problem of every demonstration.

    ``only`` restricts the run to the demonstrations with these names; ``loaded`` holds
    demonstrations already read, by name, as :func:`~toothpbd.data.recording.load_demo`
    reads them (e.g. recordings just written, kept in memory: the same checks, repairs
    and alignment, without reading their files again; or never written,
    ``fce.keep_recordings`` false). ``survey`` False skips the
    warnings for the entries of ``dataset_dir`` that are not read
    (:func:`~toothpbd.data.recording.survey_dataset`), for a directory already surveyed
    (one recording of a dataset ingested whole, or of one this package wrote).
    ``plausibility`` False leaves out the plausibility checks
    (:mod:`toothpbd.data.plausibility`), whose findings are warnings unless
    ``validation.strict``, for a caller that would not keep them.
    """
    vcfg, acfg = validation, align
    dataset_dir = Path(dataset_dir)
    if not dataset_dir.is_dir():
        raise DatasetError(f"dataset directory {dataset_dir} does not exist")
    # a recording in ``loaded`` is taken whether or not its files were written
    demos = sorted({*list_demos(dataset_dir, only),
                    *(dataset_dir / n for n in loaded or {} if only is None or n in only)})
    if not demos:
        raise DatasetError(f"dataset directory {dataset_dir} holds no demonstration: "
                           f"{no_demonstration(dataset_dir)}")
    surveyed = apply_strict(survey_dataset(dataset_dir), vcfg) if survey else []
    problems: list[Problem] = errors(surveyed)
    noted: list[Problem] = warnings(surveyed)
    frames: list[pd.DataFrame] = []
    per_demo: dict[str, Any] = {}
    setups: dict[str, Setup] = {}
    for demo_dir in demos:
        rec, found, rows_read, repairs = inspect_demo(demo_dir, vcfg, repair, topics,
                                                      (loaded or {}).get(demo_dir.name),
                                                      plausibility)
        noted += warnings(found)
        if errors(found):
            problems += errors(found)
            continue
        assert rec.setup is not None and rec.pose is not None and rec.wrench is not None
        interval = max_interval(acfg, vcfg, rec.setup.rates_hz["wrench"])
        samples, counts = align_streams(rec.pose.data, rec.wrench.data,
                                        rec.setup.clock_offset_s, interval)
        if len(samples) < vcfg.min_rows:
            problems.append(Problem(str(demo_dir), "too_short",
                                    f"only {len(samples)} pose samples align with the wrench "
                                    f"stream, at least {vcfg.min_rows} are needed"))
            continue
        samples.insert(0, "demo_id", rec.demo_id)
        frames.append(samples)
        setups[rec.demo_id] = rec.setup
        per_demo[rec.demo_id] = {
            "format": rec.format,
            "jaw": rec.setup.jaw,
            "tooth": rec.setup.tooth,
            "rows_read": rows_read,
            "repairs": {k: v.as_dict() for k, v in repairs.items()},
            "alignment": counts.as_dict(),
            "rows_out": len(samples),
        }
    if problems:
        raise RecordingError(problems)
    # one demonstration: its frame is the table (its columns are SAMPLE_COLUMNS, in order)
    samples = (frames[0] if len(frames) == 1 else
               pd.concat(frames, ignore_index=True)[list(SAMPLE_COLUMNS)])
    totals = {
        "demos": len(per_demo),
        "pose_rows_read": sum(d["rows_read"]["pose"] for d in per_demo.values()),
        "wrench_rows_read": sum(d["rows_read"]["wrench"] for d in per_demo.values()),
        "rows_dropped_duplicate": sum(r["duplicate_rows_dropped"] for d in per_demo.values()
                                      for r in d["repairs"].values()),
        "values_filled": sum(r["values_filled"] for d in per_demo.values()
                             for r in d["repairs"].values()),
        "rows_inserted": sum(r["rows_inserted"] for d in per_demo.values()
                             for r in d["repairs"].values()),
        "rows_dropped_unaligned": sum(d["alignment"]["rows_dropped_outside_overlap"]
                                      + d["alignment"]["rows_dropped_in_wrench_gap"]
                                      for d in per_demo.values()),
        "rows_out": len(samples),
        "warnings": len(noted),
        "unread_entries": sum(p.code in UNREAD_CODES for p in noted),
    }
    listed = [{"file": p.file, "code": p.code, "message": p.message} for p in noted]
    return IngestResult(samples, {"totals": totals, "demos": per_demo, "warnings": listed},
                        setups)
