"""Everything the viewer shows of one recording, gathered without plotting.

A :class:`DemoRecord` holds one demonstration (or one FCE trial) as read, the
quality-control marks — where validation found a problem, where a repair dropped
or filled a row, where alignment dropped a pose row, what trimming cut — the
analysed tooth-frame signals with their primitives and change points, and the
truth sidecar where one exists.

The marks are found by running the project's own steps (``inspect_demo``,
``align_streams``) and comparing what went in with what came out, so they are
the rows the ``transform`` stage repaired, dropped and trimmed, at their times;
their numbers equal the QC counts of ``metrics/transform.json``. The analysed
signals are those of the processed tables (``data/processed/``) when these hold
the recording, otherwise the recording is analysed for the page with the same
code and settings as ``transform`` and ``reproduce`` (``source`` says which).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from toothpbd.analysis.analyse import analyse_demo
from toothpbd.analysis.params import TransformConfig
from toothpbd.data.alignment import align_streams
from toothpbd.data.ingest import max_interval
from toothpbd.data.params import AlignConfig, RepairConfig, ValidationConfig
from toothpbd.data.recording import STREAMS, Setup, load_demo, load_truth, truth_path
from toothpbd.data.validation import inspect_demo
from toothpbd.errors import Problem, RecordingError

#: columns of :attr:`DemoRecord.marks`
MARK_COLUMNS = ("stream", "kind", "t_s", "t_end_s", "column", "note")

#: mark kinds and what they mean (the page's key)
MARK_KINDS = {
    "problem": "validation problem (the recording is invalid)",
    "duplicate_dropped": "repair: duplicate row dropped",
    "value_filled": "repair: value filled (interpolated)",
    "row_inserted": "repair: missing row inserted (interpolated)",
    "dropped_outside_overlap": "alignment: pose row dropped outside the wrench stream",
    "dropped_in_wrench_gap": "alignment: pose row dropped in a wrench gap",
    "trimmed": "trimming: approach/retreat cut (Sec 4-1-5)",
}


@dataclass(frozen=True)
class Processed:
    """The analysed signals of one recording.

    ``samples`` has the columns of ``data/processed/samples.parquet`` (tooth frame,
    resampled, filtered, trimmed); ``primitives`` and ``changepoints`` those of
    the processed tables; ``source`` says where they come from.
    """

    samples: pd.DataFrame
    primitives: pd.DataFrame
    changepoints: pd.DataFrame
    source: str


@dataclass
class DemoRecord:
    """One recording as the viewer shows it.

    Attributes
    ----------
    demo_id, kind : str
        ``kind`` is ``demonstration`` or ``FCE trial``.
    setup : Setup or None
        None if ``setup.yaml`` could not be read.
    fmt : str
        Recording format (``parquet``, ``csv``, ``rosbag2``).
    pose, wrench : DataFrame or None
        The streams as read (before any repair), columns of the recording format;
        the wrench ``t_s`` on its own clock.
    problems : list of Problem
        Every validation problem (empty: the recording is valid).
    marks : DataFrame, columns MARK_COLUMNS
        One row per repaired, dropped or trimmed row (trimming: one row per cut
        span) and per problem, times on the pose clock.
    counts : dict
        Rows read, repaired, dropped and trimmed, as in ``metrics/transform.json``.
    processed : Processed or None
        None if the recording is invalid or the analysis rejected it
        (``analysis_error`` says why).
    truth : dict or None
        The truth sidecar (synthetic data only).
    info : dict
        Extra rows for the page's header (e.g. an FCE trial's measures).
    """

    demo_id: str
    kind: str
    setup: Setup | None
    fmt: str
    pose: pd.DataFrame | None
    wrench: pd.DataFrame | None
    problems: list[Problem]
    marks: pd.DataFrame
    counts: dict
    processed: Processed | None
    analysis_error: str = ""
    truth: dict | None = None
    info: dict = field(default_factory=dict)

    @property
    def clock_offset_s(self) -> float:
        """Wrench clock minus pose clock, s (0 without a setup)."""
        return self.setup.clock_offset_s if self.setup is not None else 0.0

    @property
    def duration_s(self) -> float:
        """Duration of the pose stream as read, s (NaN without one)."""
        if self.pose is None or "t_s" not in self.pose or len(self.pose) < 2:
            return float("nan")
        t = self.pose["t_s"].to_numpy()
        return float(np.nanmax(t) - np.nanmin(t))


def _stream_data(rec, name: str) -> pd.DataFrame | None:
    s = rec.stream(name)
    return None if s is None else s.data.copy()


def _repair_marks(name: str, before: pd.DataFrame, after: pd.DataFrame, shift: float
                  ) -> list[tuple]:
    """Rows dropped, inserted and values filled by the repairs of one stream.

    ``before`` is the stream as read, ``after`` as repaired; times are compared
    exactly (a repair keeps the time stamps it does not drop). ``shift`` moves the
    stream's clock onto the pose clock.
    """
    if "t_s" not in before or "t_s" not in after or not len(before):
        return []
    tb, ta = before["t_s"].to_numpy(), after["t_s"].to_numpy()
    ub, first, cb = np.unique(tb, return_index=True, return_counts=True)
    ua, ca = np.unique(ta, return_counts=True)
    pos = np.clip(np.searchsorted(ua, ub), 0, max(len(ua) - 1, 0))
    kept = np.where((len(ua) > 0) & (ua[pos] == ub), ca[pos] if len(ua) else 0, 0)
    dropped = np.repeat(ub, np.maximum(cb - kept, 0))
    marks = [(name, "duplicate_dropped", t - shift, np.nan, "", "") for t in dropped]
    at = np.clip(np.searchsorted(ub, ta), 0, len(ub) - 1)
    old = ub[at] == ta
    new = ~old & np.isfinite(ta)   # rows without a time are a validation problem
    marks += [(name, "row_inserted", t - shift, np.nan, "", "") for t in ta[new]]
    # rows in both: a value missing as read and present after the repair was filled
    ia = np.flatnonzero(old)
    ib = first[at[old]]
    for col in after.columns:
        if col == "t_s" or col not in before:
            continue
        filled = ~np.isfinite(before[col].to_numpy()[ib]) & np.isfinite(after[col].to_numpy()[ia])
        marks += [(name, "value_filled", t - shift, np.nan, col, "") for t in ta[ia[filled]]]
    return marks


def _problem_marks(problems: list[Problem], shift: dict[str, float]) -> list[tuple]:
    out = []
    for p in problems:
        stream = next((s for s in STREAMS if Path(p.file).stem == s), "")
        t = np.nan if p.t_s is None else p.t_s - shift.get(stream, 0.0)
        out.append((stream, "problem", t, np.nan, p.column or "", f"{p.message} [{p.code}]"))
    return out


def read_record(demo_dir: str | Path, validation: ValidationConfig, repair: RepairConfig,
                align: AlignConfig, topics: dict[str, str], transform: TransformConfig,
                processed: Processed | None = None, kind: str = "demonstration",
                info: dict | None = None) -> DemoRecord:
    """Gather everything the viewer shows of ``demo_dir``.

    Parameters
    ----------
    demo_dir : path
        ``<dataset>/<demo_id>/`` (a truth sidecar is read from ``<dataset>/truth/``).
    validation, repair, align, topics, transform
        The settings the ``transform`` stage (or ``reproduce``) ran with.
    processed : Processed, optional
        The recording's rows of the processed tables; None: analyse it here.
    kind, info
        Shown in the page's header.

    Never raises on bad content: an invalid recording is shown with its problems.
    """
    demo_dir = Path(demo_dir)
    as_read, _ = load_demo(demo_dir, topics)
    pose0, wrench0 = _stream_data(as_read, "pose"), _stream_data(as_read, "wrench")
    rec, problems, rows_read, repairs = inspect_demo(demo_dir, validation, repair, topics)
    setup = rec.setup
    offset = setup.clock_offset_s if setup is not None else 0.0
    shifts = {"pose": 0.0, "wrench": offset}
    marks: list[tuple] = _problem_marks(problems, shifts)
    counts: dict = {"rows_read": rows_read,
                    "repairs": {k: v.as_dict() for k, v in repairs.items()}}
    for name, before in (("pose", pose0), ("wrench", wrench0)):
        after = _stream_data(rec, name)
        if before is not None and after is not None:
            marks += _repair_marks(name, before, after, shifts[name])
    error = ""
    if problems:
        error = "the recording is invalid (validation problems below)"
    else:
        assert setup is not None and rec.pose is not None and rec.wrench is not None
        pose, wrench = rec.pose.data, rec.wrench.data
        interval = max_interval(align, validation, setup.rates_hz["wrench"])
        aligned, acounts = align_streams(pose, wrench, offset, interval)
        counts["alignment"] = acounts.as_dict()
        counts["rows_out"] = len(aligned)
        tp = pose["t_s"].to_numpy()
        tw = wrench["t_s"].to_numpy() - offset
        dropped = tp[~np.isin(tp, aligned["t_s"].to_numpy())]
        outside = (dropped < tw[0]) | (dropped > tw[-1])
        marks += [("pose", "dropped_outside_overlap" if o else "dropped_in_wrench_gap", t,
                   np.nan, "", "") for t, o in zip(dropped, outside, strict=True)]
        if processed is None:
            try:
                a = analyse_demo(rec.demo_id, aligned, setup, transform)
                processed = Processed(a.samples, a.primitives, a.changepoints,
                                      "analysed for this page with the transform code and "
                                      "settings (the processed tables do not hold it)")
            except RecordingError as exc:
                error = "; ".join(p.message for p in exc.problems)
        if processed is not None and len(processed.samples) and len(aligned):
            t_in = aligned["t_s"].to_numpy()
            t_out = processed.samples["t_s"].to_numpy()
            n_start = int(np.sum(t_in < t_out[0]))
            n_end = int(np.sum(t_in > t_out[-1]))
            counts["trimmed_s"] = {"start": float(max(t_out[0] - t_in[0], 0.0)),
                                   "end": float(max(t_in[-1] - t_out[-1], 0.0))}
            counts["samples_out"] = len(t_out)
            if n_start:
                marks.append(("", "trimmed", float(t_in[0]), float(t_out[0]), "", "start"))
            if n_end:
                marks.append(("", "trimmed", float(t_out[-1]), float(t_in[-1]), "", "end"))
    truth = None
    if truth_path(demo_dir.parent, demo_dir.name).exists():
        truth = load_truth(demo_dir.parent, demo_dir.name)
    frame = pd.DataFrame(marks, columns=list(MARK_COLUMNS))
    frame = frame.sort_values(["t_s", "kind", "stream", "column"], kind="stable",
                              na_position="first").reset_index(drop=True)
    return DemoRecord(
        demo_id=demo_dir.name, kind=kind, setup=setup, fmt=rec.format,
        pose=pose0, wrench=wrench0, problems=problems, marks=frame, counts=counts,
        processed=processed, analysis_error=error, truth=truth,
        info=copy.deepcopy(info) if info else {})


def select_processed(samples: pd.DataFrame | None, primitives: pd.DataFrame | None,
                     changepoints: pd.DataFrame | None, demo_id: str, source: str
                     ) -> Processed | None:
    """The rows of one recording in the processed tables; None unless all three hold it."""
    if samples is None or primitives is None or changepoints is None:
        return None
    s = samples[samples["demo_id"] == demo_id]
    if not len(s):
        return None
    return Processed(s.reset_index(drop=True),
                     primitives[primitives["demo_id"] == demo_id].reset_index(drop=True),
                     changepoints[changepoints["demo_id"] == demo_id].reset_index(drop=True),
                     source)


def median_rate(df: pd.DataFrame | None) -> float:
    """Median sample rate of a stream as read, Hz (NaN with fewer than two times)."""
    if df is None or "t_s" not in df or len(df) < 2:
        return float("nan")
    dt = np.diff(np.sort(df["t_s"].dropna().to_numpy()))
    dt = dt[dt > 0]
    return float(1.0 / np.median(dt)) if len(dt) else float("nan")


def mark_counts(marks: pd.DataFrame) -> dict[str, int]:
    """Number of marks of each kind (trimming: number of cut spans)."""
    return {k: int((marks["kind"] == k).sum()) for k in MARK_KINDS}
