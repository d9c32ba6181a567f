"""Raw recordings: schema, setup metadata and readers (Parquet, CSV, rosbag2).

The contract is ``docs/recording-format.md``. A demonstration is a directory
``data/raw/<dataset>/<demo_id>/`` holding ``setup.yaml`` and either
``pose.parquet`` + ``wrench.parquet``, ``pose.csv`` + ``wrench.csv``, or one
rosbag2 directory (sqlite3 or MCAP storage) with ``geometry_msgs/msg/PoseStamped``
and ``geometry_msgs/msg/WrenchStamped`` topics.

Readers never raise on bad content: they return what they could read together
with a list of :class:`~toothpbd.errors.Problem`, so that validation reports all
problems of a demonstration at once.
"""

from __future__ import annotations

import csv
import datetime
import json
import math
import re
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import yaml

from toothpbd.errors import DatasetError, Problem
from toothpbd.io import YAML12_FLOAT, YAML12_FLOAT_FIRST, float_frame

POSE_COLUMNS: tuple[str, ...] = ("t_s", "x_m", "y_m", "z_m", "a_rad", "b_rad", "c_rad")
WRENCH_COLUMNS: tuple[str, ...] = ("t_s", "fx_N", "fy_N", "fz_N", "tx_Nm", "ty_Nm", "tz_Nm")
STREAM_COLUMNS: dict[str, tuple[str, ...]] = {"pose": POSE_COLUMNS, "wrench": WRENCH_COLUMNS}
STREAMS: tuple[str, ...] = ("pose", "wrench")
JAWS: tuple[str, ...] = ("pig", "plastic")
TOOTH_KEYS: tuple[str, ...] = ("previous", "target", "next")
SETUP_FILE = "setup.yaml"
TRUTH_DIR = "truth"

POSE_MSGTYPE = "geometry_msgs/msg/PoseStamped"
WRENCH_MSGTYPE = "geometry_msgs/msg/WrenchStamped"



class UniqueKeys:
    """A mapping that names one key twice is an error (YAML requires unique keys; PyYAML
    would keep the last value without a word). Keys merged in with ``<<`` may be
    overridden, as YAML's merge key allows."""

    def construct_mapping(self, node, deep=False):
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)  # type: ignore[attr-defined]
            try:
                first = seen.get(key)
            except TypeError:   # an unhashable key: PyYAML's own error follows
                continue
            if first is not None:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (also on line {first + 1}): "
                    "each key once", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)  # type: ignore[misc]


class _SafeLoader(UniqueKeys, yaml.SafeLoader):
    pass


_CSafeLoader = (type("_CSafeLoader", (UniqueKeys, yaml.CSafeLoader), {})
                if hasattr(yaml, "CSafeLoader") else None)

# YAML 1.2's floats that YAML 1.1, and so PyYAML, reads as strings (``1e-3``, ``6.6e2``)
for _loader in (_SafeLoader, _CSafeLoader):
    if _loader is not None:
        _loader.add_implicit_resolver("tag:yaml.org,2002:float", YAML12_FLOAT,
                                      YAML12_FLOAT_FIRST)


@dataclass(frozen=True)
class Setup:
    """Metadata of one demonstration (``setup.yaml``).

    Attributes
    ----------
    demo_id : str
    jaw : {"pig", "plastic"}
    tooth : str
        Tooth type (``molar``, ``premolar``, ...).
    tooth_positions_m : ndarray, shape (3, 3)
        Rows ``previous``, ``target``, ``next``: tooth positions [x, y, z] in the
        sensor frame, m (Eq (4-1)).
    H_r2s : ndarray, shape (4, 4)
        Homogeneous transform from the robot frame to the sensor frame (Eq (4-4)).
    rates_hz : dict
        Nominal sample rates, keys ``pose`` and ``wrench``.
    sensor_range : dict
        Measuring range of the force/torque sensor, keys ``force_N``, ``torque_Nm``.
    clock_offset_s : float
        Wrench clock minus pose clock, s.
    topics : dict
        rosbag2 topic names (``pose``, ``wrench``), if given.
    extra : dict
        Any further keys, kept as they are (operator, notes, ...).
    """

    demo_id: str
    jaw: str
    tooth: str
    tooth_positions_m: np.ndarray
    H_r2s: np.ndarray
    rates_hz: dict[str, float]
    sensor_range: dict[str, float]
    clock_offset_s: float = 0.0
    topics: dict[str, str] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The ``setup.yaml`` mapping of this setup."""
        out: dict[str, Any] = {
            "demo_id": self.demo_id,
            "jaw": self.jaw,
            "tooth": self.tooth,
            "tooth_positions_m": {
                k: [float(v) for v in self.tooth_positions_m[i]] for i, k in enumerate(TOOTH_KEYS)
            },
            "H_r2s": [[float(v) for v in row] for row in self.H_r2s],
            "rates_hz": {k: float(v) for k, v in self.rates_hz.items()},
            "sensor_range": {k: float(v) for k, v in self.sensor_range.items()},
            "clock_offset_s": float(self.clock_offset_s),
        }
        if self.topics:
            out["topics"] = dict(self.topics)
        out.update(self.extra)
        return out


@dataclass
class Stream:
    """One stream as read from a file, before validation.

    ``data`` holds float64 columns in contract order (missing columns absent);
    ``null`` marks the entries that were null (missing) rather than NaN in the
    file, so validation can tell the two apart.
    """

    name: str
    file: str
    data: pd.DataFrame
    null: dict[str, np.ndarray] = field(default_factory=dict)
    #: after a repair dropped or inserted rows, the file's row of each row of ``data``
    #: (−1: a row the repair inserted); None: the rows are the file's
    file_rows: np.ndarray | None = None

    def file_row(self, row: int) -> int:
        """The file's row (from 0) of row ``row`` of ``data``: the row a problem names.
        A row a repair inserted is named by the file's row after it."""
        return row if self.file_rows is None else int(self.file_row_of(np.array([row]))[0])

    def file_row_of(self, rows: np.ndarray) -> np.ndarray:
        """:meth:`file_row` of every entry of ``rows``."""
        if self.file_rows is None:
            return rows
        big = np.iinfo(np.int64).max
        after = np.minimum.accumulate(np.where(self.file_rows >= 0, self.file_rows,
                                               big)[::-1])[::-1]
        after[after == big] = int(self.file_rows.max()) + 1
        return after[rows]


@dataclass
class Recording:
    """A demonstration as read: setup and the two streams."""

    demo_id: str
    path: Path
    format: str
    setup: Setup | None
    pose: Stream | None
    wrench: Stream | None

    def stream(self, name: str) -> Stream | None:
        return self.pose if name == "pose" else self.wrench


# --------------------------------------------------------------------------- setup


def columns(frame: pd.DataFrame, names: tuple[str, ...] | list[str]) -> np.ndarray:
    """``frame[names].to_numpy()`` without the intermediate frame (the same values), shape
    (len(frame), len(names))."""
    return np.column_stack([frame[c].to_numpy() for c in names])


def _is_number(v: Any) -> bool:
    """A finite int or float (not a bool, not NaN, not ±inf, not an int beyond float range)."""
    if not isinstance(v, int | float) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _number_list(v: Any, n: int) -> bool:
    return isinstance(v, list) and len(v) == n and all(_is_number(x) for x in v)


def parse_setup(mapping: Any, file: str) -> tuple[Setup | None, list[Problem]]:
    """Parse a ``setup.yaml`` mapping; return the setup (or None) and all problems."""
    problems: list[Problem] = []

    def bad(key: str, message: str, code: str = "setup_invalid") -> None:
        problems.append(Problem(file, code, message, column=key))

    if not isinstance(mapping, dict):
        bad("<root>", f"expected a mapping, got {type(mapping).__name__}")
        return None, problems
    required = ("demo_id", "jaw", "tooth", "tooth_positions_m", "H_r2s", "rates_hz",
                "sensor_range")
    for key in required:
        if key not in mapping:
            bad(key, "required key is missing", "setup_missing_key")
    if problems:
        return None, problems

    demo_id, jaw, tooth = mapping["demo_id"], mapping["jaw"], mapping["tooth"]
    if isinstance(demo_id, bool) or not isinstance(demo_id, str | int) or str(demo_id) == "":
        name = Path(file).parent.name
        # an unquoted 94889e8036 or 1e3 is a YAML 1.2 float (docs/recording-format.md),
        # 2024-05-01 a date, true/yes/on a boolean
        hint = (f"; YAML reads an unquoted {name} as {_yaml_kind(demo_id)}: write "
                f"demo_id: \"{name}\"" if _as_yaml_reads(name, demo_id) else "")
        bad("demo_id", f"expected a non-empty string, got {demo_id!r}{hint}")
    if jaw not in JAWS:
        bad("jaw", f"expected one of {list(JAWS)}, got {jaw!r}")
    if not isinstance(tooth, str) or not tooth:
        bad("tooth", f"expected a non-empty string, got {tooth!r}")

    def section(key: str, keys: tuple[str, ...]) -> dict:
        """The mapping under ``key``, its missing keys named; {} if it is not one."""
        value = mapping[key]
        if not isinstance(value, dict):
            bad(key, f"expected a mapping with keys {list(keys)}, got "
                f"{type(value).__name__} {value!r}")
            return {}
        for k in keys:
            if k not in value:
                bad(f"{key}.{k}", "required key is missing", "setup_missing_key")
        unknown_in(key, value, keys)
        return value

    def unknown_in(key: str, value: dict, keys: tuple[str, ...]) -> None:
        """Name each key of section ``key`` that the format does not define: a typo
        or a value meant for another section would otherwise be dropped unread."""
        for k in value:
            if k not in keys:
                bad(f"{key}.{k}", f"unknown key {k}: {value[k]!r} (the keys of {key} are "
                    f"{list(keys)}); further metadata goes at the top level of setup.yaml")

    teeth = section("tooth_positions_m", TOOTH_KEYS)
    positions = np.full((3, 3), np.nan)
    for i, k in enumerate(TOOTH_KEYS):
        if k in teeth:
            v = teeth[k]
            if not _number_list(v, 3):
                bad(f"tooth_positions_m.{k}", f"expected [x, y, z] in m (finite numbers), "
                    f"got {v!r}")
            else:
                positions[i] = np.asarray(v, dtype=float)

    H = mapping["H_r2s"]
    H_arr = np.full((4, 4), np.nan)
    if not (isinstance(H, list) and len(H) == 4 and all(_number_list(r, 4) for r in H)):
        bad("H_r2s", f"expected a 4x4 nested list of finite numbers, got {H!r}")
    else:
        H_arr = np.asarray(H, dtype=float)

    rates: dict[str, float] = {}
    r = section("rates_hz", STREAMS)
    for k in STREAMS:
        if k not in r:
            continue
        v = r[k]
        if not _is_number(v) or v <= 0:
            bad(f"rates_hz.{k}", f"expected a positive rate in Hz, got {v!r}")
        else:
            rates[k] = float(v)

    sensor: dict[str, float] = {}
    s = section("sensor_range", ("force_N", "torque_Nm"))
    for k in ("force_N", "torque_Nm"):
        if k not in s:
            continue
        v = s[k]
        if not _is_number(v) or v <= 0:
            bad(f"sensor_range.{k}", f"expected a positive range, got {v!r}")
        else:
            sensor[k] = float(v)

    offset = mapping.get("clock_offset_s")
    if offset is None:  # absent or null: the clocks agree
        offset = 0.0
    elif not _is_number(offset):
        bad("clock_offset_s", f"expected a number of seconds, got {offset!r}")
        offset = 0.0

    topics = mapping.get("topics", {}) or {}
    if not isinstance(topics, dict) or not all(
        isinstance(name, str) and name.strip() for k, name in topics.items() if k in STREAMS
    ):
        bad("topics", f"expected a mapping of pose/wrench topic names, got {topics!r}")
        topics = {}
    unknown_in("topics", topics, STREAMS)

    if problems:
        return None, problems
    known = set(required) | {"clock_offset_s", "topics"}
    extra = {k: v for k, v in mapping.items() if k not in known}
    return (
        Setup(
            demo_id=str(demo_id),
            jaw=str(jaw),
            tooth=str(tooth),
            tooth_positions_m=positions,
            H_r2s=H_arr,
            rates_hz=rates,
            sensor_range=sensor,
            clock_offset_s=float(offset),
            topics={k: str(v) for k, v in topics.items()},
            extra=extra,
        ),
        problems,
    )


def read_setup(path: str | Path) -> tuple[Setup | None, list[Problem]]:
    """Read and parse ``setup.yaml``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None, [Problem(str(path), "missing_file", "setup.yaml not found")]
    except (OSError, UnicodeDecodeError) as exc:
        return None, [Problem(str(path), "unreadable", f"cannot read as UTF-8 text: {exc}")]
    return setup_from_text(text, str(path))


def setup_from_text(text: str, file: str) -> tuple[Setup | None, list[Problem]]:
    """Parse the text of a ``setup.yaml`` (``file``: where it is, for the problems)."""
    mapping, problem = load_yaml_text(text, file)
    if problem is not None:
        return None, [problem]
    return parse_setup(mapping, file)


def load_yaml_text(text: str, file: str) -> tuple[Any, Problem | None]:
    """``yaml.safe_load`` of ``text``; any failure becomes an ``unreadable`` problem, and
    so does a key given twice in one mapping.

    Besides :class:`yaml.YAMLError`, PyYAML's constructors raise ``ValueError``
    (an impossible date such as ``2016-02-30``, ``!!int x``), ``AttributeError``
    (``!!timestamp x``), ``TypeError`` and ``RecursionError`` (deep nesting), so
    every exception of the parser is mapped, with its type in the message.

    The text is parsed by libyaml where PyYAML has it (``CSafeLoader``: the same
    safe constructor, so the same objects, several times faster); a text libyaml
    rejects is parsed again in pure Python, whose error is the one reported.
    """
    if _CSafeLoader is not None:
        try:
            return yaml.load(text, Loader=_CSafeLoader), None
        except Exception:  # reported below, by the pure-Python parser
            pass
    try:
        return yaml.load(text, Loader=_SafeLoader), None
    except Exception as exc:  # PyYAML's constructors raise many types
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" (line {line + 1})" if line is not None else ""
        return None, Problem(file, "unreadable",
                             f"cannot parse YAML{where}: {type(exc).__name__}: {exc}")


# ------------------------------------------------------------------------ streams


def _layout_hint(stream: str, names: list[str], csv_file: bool) -> str:
    """What a header that names none of ``stream``'s columns most likely is: the other
    stream's, one field holding another separator, or a first row of numbers."""
    other = next(s for s in STREAMS if s != stream)
    if set(names) == set(STREAM_COLUMNS[other]):
        return f"the columns are the {other} stream's: are {stream} and {other} swapped?"
    if not csv_file:
        return ""
    if len(names) == 1:
        for sep in (";", "\t", "|", " "):
            if sep in names[0]:
                return (f"the header is one field holding {sep!r}: the fields look separated "
                        f"by {sep!r}, where this format's CSV separates them by ',' and writes "
                        "'.' for the decimal point")
    try:
        [float(n) for n in names]
    except ValueError:
        return ""
    return ("the first line holds numbers: the file has no header row, where this format's "
            "CSV starts with one naming the columns")


def _schema_problems(file: str, stream: str, names: list[str],
                     csv_file: bool = False) -> list[Problem]:
    expected = STREAM_COLUMNS[stream]
    problems = [
        Problem(file, "missing_column", f"required {stream} column is missing", column=c)
        for c in expected
        if c not in names
    ]
    if problems and not set(names) & set(expected[1:]):
        hint = _layout_hint(stream, names, csv_file)
        if hint:
            problems[0] = replace(problems[0], message=f"{problems[0].message} ({hint})")
    problems += [
        Problem(file, "extra_column",
                f"column is not part of the {stream} stream {list(expected)}", column=c)
        for c in names
        if c not in expected
    ]
    return problems


def _first_time(data: pd.DataFrame, row: int) -> float | None:
    if "t_s" in data and 0 <= row < len(data):
        t = float(data["t_s"].iloc[row])
        return t if math.isfinite(t) else None
    return None


def read_parquet_stream(path: str | Path, stream: str) -> tuple[Stream | None, list[Problem]]:
    """Read one stream from a Parquet file.

    Columns must be float64 (``double``); nulls are recorded separately from NaN.
    """
    file = str(path)
    try:
        # one file: ParquetFile reads it without read_table's dataset machinery (the same table)
        with pq.ParquetFile(path) as parquet:
            table = parquet.read()
    except FileNotFoundError:
        return None, [Problem(file, "missing_file", f"{stream} file not found")]
    except (OSError, pa.ArrowException) as exc:
        return None, [Problem(file, "unreadable", f"cannot read Parquet: {exc}")]
    return stream_from_table(table, file, stream)


def stream_from_table(table: pa.Table, file: str, stream: str
                      ) -> tuple[Stream, list[Problem]]:
    """One stream from the Arrow table of a Parquet file (``file``: where it is).

    Columns must be float64 (``double``); nulls are recorded separately from NaN.
    """
    names = table.column_names
    problems = _schema_problems(file, stream, names)
    cols: dict[str, np.ndarray] = {}
    null: dict[str, np.ndarray] = {}
    for name in STREAM_COLUMNS[stream]:
        if name not in names:
            continue
        if names.count(name) > 1:
            # Parquet allows a name twice; which of the columns is the stream's is unknown
            problems.append(Problem(file, "extra_column",
                                    f"column is given {names.count(name)} times; the "
                                    f"{stream} stream has each column once", column=name))
            continue
        col = table.column(name)
        if not pa.types.is_float64(col.type):
            problems.append(Problem(file, "mistyped_column",
                                    f"has type {col.type}, expected double (float64)",
                                    column=name))
            continue
        mask = (pc.is_null(col).to_numpy(zero_copy_only=False) if col.null_count
                else np.zeros(len(col), dtype=bool))
        null[name] = mask
        cols[name] = col.to_numpy(zero_copy_only=False).astype(np.float64, copy=True)
        cols[name][mask] = np.nan
    kept = [c for c in STREAM_COLUMNS[stream] if c in cols]
    return Stream(stream, file, float_frame([cols[c] for c in kept], kept), null), problems


def _csv_ragged_row(path: str | Path, fewer: bool = False
                    ) -> tuple[int, int, int, int] | None:
    """The first data row with more cells than the header (``fewer``: or fewer):
    ``(row, line, cells, header cells)``; ``row`` from 0 (the first after the header),
    ``line`` the file's line it starts on (from 1). Rows are read as pandas' parser
    reads them: a quoted cell may hold line breaks, and a line of nothing but blanks
    is not a row (a line holding ``""`` is one)."""
    taken: list[str] = []

    def lines(fh):
        for text in fh:
            taken.append(text)
            yield text

    try:
        with open(path, newline="", encoding="utf-8") as fh:
            header, row, line = None, -1, 1
            for cells in csv.reader(lines(fh), skipinitialspace=True):
                start, blank = line, not "".join(taken).strip()
                line += len(taken)
                taken.clear()
                if blank:
                    continue
                if header is None:
                    header = len(cells)
                    continue
                row += 1
                if len(cells) > header or (fewer and len(cells) < header):
                    return row, start, len(cells), header
    except (OSError, UnicodeDecodeError, csv.Error):
        return None
    return None


def _ragged_row_problem(file: str, row: int, line: int, cells: int, header: int) -> Problem:
    hint = ""
    if header == 1:
        first = _first_line(Path(file))
        sep = next((c for c in (";", "\t", "|") if c in first), None)
        if sep is not None:
            hint = (f" (the header is one field holding {sep!r}: the file looks separated by "
                    f"{sep!r}, with ',' for the decimal point, where this format's CSV "
                    "separates fields by ',' and writes '.' for the decimal point)")
    return Problem(file, "unreadable", f"cannot read CSV: row {row} (line {line} of the file) "
                   f"has {cells} cells, the header names {header} column(s){hint}", row=row)


def _first_line(path: Path) -> str:
    """The first non-blank line of a text file, '' where it cannot be read."""
    try:
        with path.open(encoding="utf-8-sig", errors="replace") as fh:
            return next((ln for ln in fh if ln.strip()), "")
    except OSError:
        return ""


def _csv_header_problems(path: str | Path, file: str, stream: str, columns: int
                         ) -> tuple[list[str] | None, list[Problem]]:
    """The names of the CSV header as the file writes them (None where it names no name
    twice and none empty, or cannot be read as ``columns`` cells) and a problem for each
    name given more than once and each empty one."""
    try:
        header = [c.strip() for c in next(csv.reader([_first_line(Path(path))],
                                                     skipinitialspace=True))]
    except (csv.Error, StopIteration):
        return None, []
    if len(header) != columns or (all(header) and len(set(header)) == len(header)):
        return None, []
    problems = [Problem(file, "extra_column", f"column is given {header.count(name)} times "
                        f"in the header; the {stream} stream has each column once",
                        column=name)
                for i, name in enumerate(header) if name and header.index(name) == i
                and header.count(name) > 1]
    empty = [i for i, name in enumerate(header) if not name]
    if empty:
        problems.append(Problem(
            file, "extra_column", f"{len(empty)} column(s) without a name in the header (at "
            f"position {', '.join(str(i) for i in empty)}, from 0): a ',' at the end of "
            "each line?"))
    return header, problems


def has_empty_cell(raw: pd.DataFrame) -> bool:
    """Whether a cell of the text table ``raw`` is empty: column by column, pandas's
    string comparison, some 10x faster on a stream's columns than comparing the
    object array of the whole table."""
    return any(bool((raw.iloc[:, i] == "").any()) for i in range(raw.shape[1]))


def read_csv_stream(path: str | Path, stream: str) -> tuple[Stream | None, list[Problem]]:
    """Read one stream from a CSV file with a header row.

    An empty cell is a null; ``nan``/``inf`` texts are NaN/inf; any other text
    that is not a number makes the column mistyped (first such row reported).
    """
    file = str(path)
    try:
        raw = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except FileNotFoundError:
        return None, [Problem(file, "missing_file", f"{stream} file not found")]
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        ragged = (_csv_ragged_row(path)
                  if re.search(r"Expected \d+ fields in line \d+", str(exc)) else None)
        if ragged is None:
            return None, [Problem(file, "unreadable", f"cannot read CSV: {str(exc).strip()}")]
        return None, [_ragged_row_problem(file, *ragged)]
    if not isinstance(raw.index, pd.RangeIndex):
        # row 0 has a cell more than the header names: pandas would take the first
        # column for an index and shift the others left under the wrong names
        ragged = _csv_ragged_row(path)
        return None, [_ragged_row_problem(file, *ragged) if ragged else Problem(
            file, "unreadable", f"cannot read CSV: the header names {len(raw.columns)} "
            f"column(s), but row 0 has {len(raw.columns) + 1} cells", row=0)]
    if has_empty_cell(raw):
        # pandas reads the cells a row lacks as empty, like empty cells: a row of fewer
        # cells than the header would be read with its values under the wrong columns
        short = _csv_ragged_row(path, fewer=True)
        if short is not None:
            return None, [_ragged_row_problem(file, *short)]
    header, problems = _csv_header_problems(path, file, stream, len(raw.columns))
    if header is not None:
        # pandas renames a repeated name (x_m.1) and names an empty one (Unnamed: 7): the
        # file's own names, a repeated one's first column kept (the stream is invalid:
        # its problem says which name) and the unnamed ones left out
        keep = [i for i, name in enumerate(header) if name and header.index(name) == i]
        raw = raw.iloc[:, keep]
        raw.columns = [header[i] for i in keep]
    names = [str(c).strip() for c in raw.columns]
    raw.columns = names
    problems += _schema_problems(file, stream, names, csv_file=True)
    cols: dict[str, np.ndarray] = {}
    null: dict[str, np.ndarray] = {}
    for name in STREAM_COLUMNS[stream]:
        if name not in names:
            continue
        text = raw[name].str.strip()
        mask = (text == "").to_numpy()
        values = pd.to_numeric(text.mask(text == ""), errors="coerce").to_numpy(dtype=np.float64)
        lowered = text.str.lower()
        literal_nan = lowered.isin(["nan", "-nan", "+nan"]).to_numpy()
        bad = np.isnan(values) & ~mask & ~literal_nan
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            problems.append(Problem(
                file, "mistyped_column",
                f"{int(bad.sum())} value(s) are not numbers (first at row {row}: "
                f"{raw[name].iloc[row]!r})", column=name, row=row))
            continue
        null[name] = mask
        cols[name] = values
    kept = [c for c in STREAM_COLUMNS[stream] if c in cols]
    return Stream(stream, file, float_frame([cols[c] for c in kept], kept), null), problems


#: the file name endings of rosbag2 storage files (sqlite3, mcap)
BAG_STORAGE_SUFFIXES = (".db3", ".mcap")
#: why such storage files cannot be read, and how to mend them
_BAG_METADATA_MISSING = ("without the bag's metadata.yaml, through which a bag is read: a "
                         "recorder stopped before it wrote it? `ros2 bag reindex <bag "
                         "directory>` writes it again")
NO_BAG_METADATA = f"a rosbag2 storage file {_BAG_METADATA_MISSING}"
NO_BAG_METADATA_DIR = f"a directory of rosbag2 storage files {_BAG_METADATA_MISSING}"


def _storage_files(d: Path) -> list[str]:
    """The names of the rosbag2 storage files (``.db3``, ``.mcap``) directly in ``d``."""
    return [f.name for f in sorted(d.glob("*"))
            if f.suffix.lower() in BAG_STORAGE_SUFFIXES and f.is_file()]


def find_rosbag(demo_dir: Path) -> Path | None:
    """The rosbag2 directory inside ``demo_dir`` (one holding ``metadata.yaml``)."""
    if (demo_dir / "metadata.yaml").is_file():
        return demo_dir
    bags = sorted(p.parent for p in demo_dir.glob("*/metadata.yaml"))
    return bags[0] if bags else None


def _rosbag_storage(bag: Path) -> str:
    """``storage_identifier`` of the bag's ``metadata.yaml``, or ``unknown``.

    An unreadable ``metadata.yaml`` is reported by :func:`read_rosbag2`, whose
    reader parses it again.
    """
    try:
        text = (bag / "metadata.yaml").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return "unknown"
    meta, problem = load_yaml_text(text, str(bag))
    if problem is not None:
        return "unknown"
    try:
        return str(meta["rosbag2_bagfile_information"]["storage_identifier"])
    except (KeyError, TypeError, IndexError):
        return "unknown"


def _not_utf8(path: Path) -> bool:
    try:
        path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        return True
    except OSError:
        return False
    return False


def read_rosbag2(
    bag: str | Path, topics: dict[str, str]
) -> tuple[dict[str, Stream], list[Problem]]:
    """Read pose and wrench streams from a rosbag2 (sqlite3 or MCAP storage).

    Time stamps are the messages' ``header.stamp`` (the time of measurement);
    orientations are converted from quaternions to KUKA A-B-C angles,
    ``R = Rz(a) Ry(b) Rx(c)``.

    Parameters
    ----------
    bag : path
        The rosbag2 directory (holding ``metadata.yaml``).
    topics : dict
        Topic names, keys ``pose`` and ``wrench``.
    """
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    from scipy.spatial.transform import Rotation

    file = str(bag)
    problems: list[Problem] = []
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    expected = {"pose": POSE_MSGTYPE, "wrench": WRENCH_MSGTYPE}
    rows: dict[str, list[tuple[float, ...]]] = {"pose": [], "wrench": []}
    quats: list[tuple[float, float, float, float]] = []
    try:
        with Reader(bag) as reader:
            conns = {}
            for stream in STREAMS:
                found = [c for c in reader.connections if c.topic == topics[stream]]
                if not found:
                    available = sorted({c.topic for c in reader.connections})
                    problems.append(Problem(
                        file, "missing_topic",
                        f"{stream} topic {topics[stream]!r} not in bag (topics: {available})",
                        column=topics[stream]))
                    continue
                if found[0].msgtype != expected[stream]:
                    problems.append(Problem(
                        file, "mistyped_topic",
                        f"topic {topics[stream]!r} has type {found[0].msgtype}, "
                        f"expected {expected[stream]}", column=topics[stream]))
                    continue
                conns[stream] = found[0]
            by_id = {id(c): s for s, c in conns.items()}
            selected = list(conns.values()) if conns else []
            for conn, _t, raw in (reader.messages(connections=selected) if selected else ()):
                stream = by_id[id(conn)]
                msg = typestore.deserialize_cdr(raw, conn.msgtype)
                t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                if stream == "pose":
                    p, q = msg.pose.position, msg.pose.orientation
                    rows["pose"].append((t, p.x, p.y, p.z))
                    quats.append((q.x, q.y, q.z, q.w))
                else:
                    f, m = msg.wrench.force, msg.wrench.torque
                    rows["wrench"].append((t, f.x, f.y, f.z, m.x, m.y, m.z))
    except Exception as exc:  # rosbags raises many unrelated types on corrupt bags
        meta = Path(bag) / "metadata.yaml"
        if isinstance(exc, UnicodeDecodeError) and _not_utf8(meta):
            return {}, [Problem(str(meta), "unreadable",
                                f"cannot read rosbag2: metadata.yaml is not UTF-8: {exc}")]
        return {}, [Problem(file, "unreadable", f"cannot read rosbag2: {exc}")]
    for stream, conn in conns.items():
        # a corrupt chunk can end the storage's messages early without an exception
        if len(rows[stream]) != conn.msgcount:
            return {}, [Problem(file, "unreadable",
                                f"cannot read rosbag2: {len(rows[stream])} messages read on "
                                f"topic {conn.topic!r}, metadata.yaml counts {conn.msgcount} "
                                "(a corrupt or truncated storage file)",
                                column=conn.topic)]

    out: dict[str, Stream] = {}
    for stream in STREAMS:
        if any(p.column == topics[stream] for p in problems):
            continue
        arr = np.asarray(rows[stream], dtype=np.float64).reshape(-1, 4 if stream == "pose" else 7)
        if stream == "pose":
            q = np.asarray(quats, dtype=np.float64).reshape(-1, 4)
            finite = np.isfinite(q).all(axis=1)
            norms = np.zeros(len(q))
            # scaled before squaring, so that no finite quaternion overflows
            scale = np.where(finite, np.abs(np.where(finite[:, None], q, 0.0)).max(axis=1), 0.0)
            unit = np.divide(np.where(finite[:, None], q, 0.0), scale[:, None],
                             out=np.zeros_like(q), where=scale[:, None] > 0)
            norms[finite] = scale[finite] * np.linalg.norm(unit[finite], axis=1)
            abc = np.full((len(q), 3), np.nan)
            ok = finite & (norms > 1e-9)
            if ok.any():
                with warnings.catch_warnings():
                    # a pitch of ±90°: scipy sets the third angle to zero, as the format allows
                    warnings.simplefilter("ignore", UserWarning)
                    abc[ok] = Rotation.from_quat(unit[ok]).as_euler("ZYX")
            if not ok.all():
                row = int(np.flatnonzero(~ok)[0])
                problems.append(Problem(file, "nan", f"{int((~ok).sum())} zero or non-finite "
                                        f"quaternion(s) (first at message {row})",
                                        column="a_rad", row=row))
            arr = np.hstack([arr, abc])
        data = pd.DataFrame(arr, columns=list(STREAM_COLUMNS[stream]))
        out[stream] = Stream(stream, f"{file}:{topics[stream]}", data,
                             {c: np.zeros(len(data), dtype=bool) for c in data.columns})
    return out, problems


# -------------------------------------------------------------------- demonstration


def detect_format(demo_dir: Path) -> str | None:
    """``parquet``, ``csv``, ``rosbag2-sqlite3``, ``rosbag2-mcap`` or None."""
    if (demo_dir / "pose.parquet").exists() or (demo_dir / "wrench.parquet").exists():
        return "parquet"
    if (demo_dir / "pose.csv").exists() or (demo_dir / "wrench.csv").exists():
        return "csv"
    bag = find_rosbag(demo_dir)
    if bag is not None:
        storage = _rosbag_storage(bag)
        return f"rosbag2-{storage}"
    return None


def demo_id_problems(setup: Setup | None, demo_dir: Path) -> list[Problem]:
    """A ``setup_invalid`` problem of ``<demo_dir>/setup.yaml`` when its ``demo_id``
    is not the name of ``demo_dir`` (the name the samples, primitives and truth
    sidecar of the demonstration are keyed by); none when they agree or the setup
    could not be parsed (its own problems say why)."""
    if setup is None or setup.demo_id == demo_dir.name:
        return []
    # YAML reads an unquoted 007 as the number 7 (0x1f as 31; 1e3 as a float, refused)
    hint = (f"; YAML reads an unquoted {demo_dir.name} as a number: write "
            f"demo_id: \"{demo_dir.name}\"" if _as_yaml_reads(demo_dir.name, setup.demo_id)
            else "")
    return [Problem(str(demo_dir / SETUP_FILE), "setup_invalid",
                    f"demo_id {setup.demo_id!r} differs from the directory name "
                    f"{demo_dir.name!r}{hint}", column="demo_id")]


def _as_yaml_reads(text: str, value: Any) -> bool:
    """Whether ``text``, unquoted, is what the setup reader reads as the number ``value``
    (``007`` as 7, ``1e3`` as 1000.0, ``94889e8036`` as inf), the boolean or date
    ``value`` (``yes`` as True, ``2024-05-01`` as a date), or as its text ``value``
    (``007`` as "7"): a ``demo_id`` that needs quotes."""
    read, problem = load_yaml_text(f"demo_id: {text}\n", "")
    if problem is not None or not isinstance(read, dict):
        return False
    got = read.get("demo_id")
    if isinstance(got, bool | datetime.date):
        return type(got) is type(value) and got == value
    if not isinstance(got, int | float) or str(got) == text:
        return False
    return got == value or str(got) == str(value)


def _yaml_kind(value: Any) -> str:
    """What YAML read a bare word as, for a hint: a boolean, a date or a number."""
    return ("a boolean" if isinstance(value, bool) else
            "a date" if isinstance(value, datetime.date) else "a number")


def load_demo(demo_dir: str | Path, topics: dict[str, str]
              ) -> tuple[Recording, list[Problem]]:
    """Read a demonstration directory; return what was read and every problem found.

    Parameters
    ----------
    demo_dir : path
        ``data/raw/<dataset>/<demo_id>/``.
    topics : dict, optional
        Default rosbag2 topic names (``pose``, ``wrench``); a ``topics`` entry in
        ``setup.yaml`` takes precedence.
    """
    demo_dir = Path(demo_dir)
    setup, problems = read_setup(demo_dir / SETUP_FILE)
    fmt = detect_format(demo_dir)
    streams: dict[str, Stream | None] = {"pose": None, "wrench": None}
    if fmt is None:
        storage = _storage_files(demo_dir)
        held = [d for d in sorted(demo_dir.iterdir())
                if d.is_dir() and not d.name.startswith(".") and _storage_files(d)]
        hint = (f" ({', '.join(storage)}: {NO_BAG_METADATA})" if storage else
                f" ({', '.join(f'{d.name}/' for d in held)}: {NO_BAG_METADATA_DIR})" if held
                else "")
        problems.append(Problem(
            str(demo_dir), "missing_file",
            f"no pose/wrench files (Parquet or CSV) and no rosbag2 found{hint}"))
    elif fmt in ("parquet", "csv"):
        reader = read_parquet_stream if fmt == "parquet" else read_csv_stream
        for stream in STREAMS:
            s, p = reader(demo_dir / f"{stream}.{fmt}", stream)
            streams[stream] = s
            problems += p
    else:
        names = dict(topics)
        if setup is not None:
            names.update({k: v for k, v in setup.topics.items() if v})
        found, p = read_rosbag2(find_rosbag(demo_dir), names)  # type: ignore[arg-type]
        problems += p
        streams.update(found)
    problems += [Problem(str(p), "unread_file" if p.is_file() else "unread_directory",
                         f"not read: {_unread_reason(p, fmt)}", severity="warning")
                 for p in unread_entries(demo_dir, fmt)]
    problems += demo_id_problems(setup, demo_dir)
    rec = Recording(demo_dir.name, demo_dir, fmt or "unknown", setup,
                    streams["pose"], streams["wrench"])
    return rec, problems


def recording_from_memory(demo_dir: str | Path, setup_text: str,
                          tables: dict[str, pa.Table]) -> tuple[Recording, list[Problem]]:
    """What :func:`load_demo` reads from ``demo_dir`` when it holds exactly ``setup.yaml``
    with ``setup_text`` and ``<stream>.parquet`` with the Arrow table ``tables[stream]``
    for both streams (e.g. a recording just written, kept in memory): the same parsing of
    the setup and the same conversion and checks of the streams, without reading the files.
    """
    demo_dir = Path(demo_dir)
    setup, problems = setup_from_text(setup_text, str(demo_dir / SETUP_FILE))
    streams: dict[str, Stream] = {}
    for stream in STREAMS:
        streams[stream], p = stream_from_table(tables[stream],
                                               str(demo_dir / f"{stream}.parquet"), stream)
        problems += p
    problems += demo_id_problems(setup, demo_dir)
    return Recording(demo_dir.name, demo_dir, "parquet", setup, streams["pose"],
                     streams["wrench"]), problems


ROSBAG_SUFFIXES: tuple[str, ...] = (".db3", ".db3-shm", ".db3-wal", ".mcap")


def unread_entries(demo_dir: Path, fmt: str | None) -> list[Path]:
    """Entries of a demonstration directory that no reader opens, sorted.

    Read are ``setup.yaml`` and the two stream files of the detected format; for
    a rosbag2, the bag directory (``metadata.yaml`` and its storage files when
    the bag is the demonstration directory itself). Hidden entries (a leading
    dot) are never listed.
    """
    read = {SETUP_FILE}
    inside: list[Path] = []
    if fmt in ("parquet", "csv"):
        read |= {f"{s}.{fmt}" for s in STREAMS}
    elif fmt is not None and fmt.startswith("rosbag2"):
        bag = find_rosbag(demo_dir)
        if bag is not None:
            own = _bag_files(bag)
            if bag == demo_dir:
                read |= own
            else:
                read.add(bag.name)
                inside = [p for p in bag.iterdir()
                          if not p.name.startswith(".") and p.name not in own]
    return sorted([p for p in demo_dir.iterdir()
                   if not p.name.startswith(".") and p.name not in read] + inside)


def _bag_files(bag: Path) -> set[str]:
    """The entries of a rosbag2 directory its reader opens: ``metadata.yaml`` and the
    storage files it lists (``relative_file_paths``), or, where ``metadata.yaml`` does
    not say (it is unreadable, which :func:`read_rosbag2` reports), every storage file
    with a rosbag2 suffix and its SQLite companions."""
    names = {p.name for p in bag.iterdir() if p.suffix in ROSBAG_SUFFIXES}
    try:
        meta, problem = load_yaml_text((bag / "metadata.yaml").read_text(encoding="utf-8"),
                                       str(bag))
        listed = meta["rosbag2_bagfile_information"]["relative_file_paths"]
    except (OSError, UnicodeDecodeError, KeyError, TypeError):
        return {"metadata.yaml"} | names
    if problem is not None or not isinstance(listed, list):
        return {"metadata.yaml"} | names
    files = {str(f) for f in listed}
    # SQLite's write-ahead log and shared memory belong to their database
    files |= {f"{f}{x}" for f in files for x in ("-shm", "-wal")}
    return {"metadata.yaml"} | files


def _unread_reason(p: Path, fmt: str | None) -> str:
    if (p.parent / "metadata.yaml").is_file() and fmt is not None and fmt.startswith("rosbag2"):
        return ("in the rosbag2 directory, but not one of the files its metadata.yaml lists "
                "(relative_file_paths)")
    if p.suffix.lower() in BAG_STORAGE_SUFFIXES or p.name == "metadata.yaml":
        if fmt in ("parquet", "csv"):
            return f"part of a rosbag2, but the demonstration is read as {fmt} (one format " \
                   "per demonstration)"
        if p.is_file() and not (p.parent / "metadata.yaml").is_file():
            return NO_BAG_METADATA
    if p.is_dir() and (p / "metadata.yaml").is_file():
        read = find_rosbag(p.parent)
        return (f"another rosbag2 directory: one bag per demonstration, and {read.name}/ is "
                "the one read" if read is not None and read != p and fmt is not None
                and fmt.startswith("rosbag2") else
                f"a rosbag2 directory, but the demonstration is read as {fmt} (one format per "
                "demonstration)")
    if p.is_dir() and _storage_files(p):
        if fmt in ("parquet", "csv"):
            return (f"a directory of rosbag2 storage files, but the demonstration is read as "
                    f"{fmt} (one format per demonstration)")
        return f"{NO_BAG_METADATA_DIR} ({', '.join(_storage_files(p))})"
    if p.is_dir():
        return "a directory inside a demonstration (only a rosbag2 directory is read)"
    stem, suffix = p.stem, p.suffix
    if stem.lower() in STREAMS and suffix.lower() in (".parquet", ".csv", ".pq") and \
            p.name not in {f"{s}.{e}" for s in STREAMS for e in ("parquet", "csv")}:
        return f"looks like a stream file, but only {', '.join(f'{s}.parquet' for s in STREAMS)} "\
               f"or {', '.join(f'{s}.csv' for s in STREAMS)} (lower case) are read"
    if stem.lower() == "setup":
        return "only setup.yaml is read as the metadata"
    if p.name in {f"{s}.{e}" for s in STREAMS for e in ("parquet", "csv")}:
        return f"the demonstration is read as {fmt} (one format per demonstration)"
    return "not part of the recording format"


def survey_dataset(dataset_dir: str | Path) -> list[Problem]:
    """Warnings for every entry of a dataset directory that is not read, sorted, and an
    error for a truth sidecar that does not parse.

    Files beside the demonstrations, directories without ``setup.yaml`` (naming
    a metadata file of another name such as ``setup.yml``), files in ``truth/``
    that are not ``<demo_id>.json``, and a ``truth/<demo_id>.json`` of no demonstration
    of the dataset (not read either). Hidden entries are not listed. A
    ``truth/<demo_id>.json`` that is not UTF-8 JSON is ``unreadable`` (an error:
    ``transform`` reads every sidecar to score its analysis, :func:`load_truths`).
    """
    dataset_dir = Path(dataset_dir)
    problems: list[Problem] = []
    for p in sorted(dataset_dir.iterdir()):
        if p.name.startswith("."):
            continue
        if p.name == TRUTH_DIR and p.is_dir():
            for q in sorted(p.iterdir()):
                if q.name.startswith("."):
                    continue
                if not (q.is_file() and q.suffix == ".json"):
                    problems.append(Problem(str(q), "unread_file", "not read: the truth "
                                            "directory holds only <demo_id>.json files",
                                            severity="warning"))
                    continue
                if not is_demo_dir(dataset_dir / q.stem):
                    problems.append(Problem(
                        str(q), "unread_file", f"not read: the dataset has no demonstration "
                        f"{q.stem}/ (with a setup.yaml) for this truth sidecar: one removed "
                        "or renamed?", severity="warning"))
                    continue
                try:
                    shape = _truth_shape_problem(json.loads(q.read_bytes().decode("utf-8")))
                except ValueError as exc:   # UnicodeDecodeError and JSONDecodeError
                    problems.append(Problem(str(q), "unreadable",
                                            f"truth sidecar is not valid JSON: {exc}"))
                    continue
                if shape:
                    problems.append(Problem(str(q), "unreadable",
                                            f"truth sidecar not of the shape scored: {shape}"))
        elif p.is_file():
            problems.append(Problem(str(p), "unread_file",
                                    "not read: a dataset holds demonstration directories only",
                                    severity="warning"))
        elif not (p / SETUP_FILE).exists():
            near = _misnamed_setup(p)
            hint = (f"; it holds {', '.join(near)}: the metadata file must be named setup.yaml"
                    if near else "")
            problems.append(Problem(str(p), "unread_directory",
                                    f"not read as a demonstration: no setup.yaml{hint}",
                                    severity="warning"))
    return problems


def no_demonstration(dataset_dir: str | Path) -> str:
    """Why ``dataset_dir`` holds no demonstration, for its error: no sub-directory holds a
    ``setup.yaml``; those that hold a metadata file of another name named (up to three)."""
    dataset_dir = Path(dataset_dir)
    misnamed = ([f"{p.name}/ holds {', '.join(near)}" for p in sorted(dataset_dir.iterdir())
                 if p.is_dir() and not p.name.startswith(".") and (near := _misnamed_setup(p))]
                if dataset_dir.is_dir() else [])
    text = "no sub-directory with a setup.yaml"
    if misnamed:
        more = f" (and {len(misnamed) - 3} more)" if len(misnamed) > 3 else ""
        text += f"; {'; '.join(misnamed[:3])}{more}: the metadata file must be named setup.yaml"
    return text


def _misnamed_setup(demo_dir: Path) -> list[str]:
    """The files of ``demo_dir`` that look like its metadata file under another name
    (``setup.yml``, ``Setup.yaml``, …), when it has no ``setup.yaml``."""
    if (demo_dir / SETUP_FILE).exists():
        return []
    return sorted(q.name for q in demo_dir.iterdir()
                  if q.is_file() and q.stem.lower() == "setup" and q.name != SETUP_FILE)


def is_demo_dir(p: Path) -> bool:
    """Whether the entry ``p`` of a dataset directory is a demonstration: a directory
    holding ``setup.yaml``, neither hidden nor the truth directory."""
    return (p.is_dir() and not p.name.startswith(".") and p.name != TRUTH_DIR
            and (p / SETUP_FILE).exists())


def list_demos(dataset_dir: str | Path, only: list[str] | None = None) -> list[Path]:
    """Demonstration directories of a dataset (those holding ``setup.yaml``), sorted;
    with ``only``, those of these names, entries of ``dataset_dir`` itself (the others
    are not looked at; a name with a path separator names none)."""
    dataset_dir = Path(dataset_dir)
    entries = dataset_dir.iterdir() if only is None else (
        dataset_dir / n for n in set(only) if n and Path(n).name == n)
    return sorted(p for p in entries if is_demo_dir(p))


def truth_path(dataset_dir: str | Path, demo_id: str) -> Path:
    """Path of the truth sidecar of ``demo_id``: ``<dataset_dir>/truth/<demo_id>.json``.

    The sidecar's content is described in ``docs/rig.md`` ("Truth sidecar").
    """
    return Path(dataset_dir) / TRUTH_DIR / f"{demo_id}.json"


def load_truth(dataset_dir: str | Path, demo_id: str) -> dict:
    """The truth sidecar of one demonstration of a generated dataset (rig or kinematic).

    Only tests, scoring metrics and figures read it; the analysis never does.

    Raises
    ------
    FileNotFoundError
        ``demo_id`` has no truth sidecar (recorded data has none).
    DatasetError
        The sidecar is not UTF-8 JSON, or not of the shape the scoring reads
        (:func:`_truth_shape_problem`); the file and the key are named.
    """
    path = truth_path(dataset_dir, demo_id)
    raw = path.read_bytes()
    try:
        truth = json.loads(raw.decode("utf-8"))
    except ValueError as exc:   # UnicodeDecodeError and JSONDecodeError
        raise DatasetError(f"truth sidecar {path}: not valid JSON: {exc}") from exc
    problem = _truth_shape_problem(truth)
    if problem:
        raise DatasetError(f"truth sidecar {path}: {problem}")
    return truth


def _is_time(v: object, nullable: bool = False) -> bool:
    return (v is None and nullable) or (isinstance(v, int | float) and not isinstance(v, bool))


def _truth_shape_problem(truth: object) -> str | None:
    """What in a truth sidecar is not of the shape the scoring reads, None if nothing: a
    JSON object, its ``generator`` (if any) a text; the rig's also ``primitives`` (a list of
    objects with the times ``t_start_s``, ``t_goal_s`` and ``change_point_s``, the
    latter two null where there is none) and ``events`` (an object of lists of objects
    with a time ``t_s``)."""
    if not isinstance(truth, dict):
        return f"must be a JSON object, got {type(truth).__name__}"
    if not isinstance(truth.get("generator", ""), str):
        return f"key generator: must be a text, got {truth['generator']!r}"
    if truth.get("generator") != "rig":
        return None
    prims, events = truth.get("primitives"), truth.get("events")
    if not isinstance(prims, list):
        return f"key primitives: must be a list, got {type(prims).__name__}"
    for i, p in enumerate(prims):
        if not isinstance(p, dict):
            return f"key primitives[{i}]: must be an object, got {type(p).__name__}"
        for key, nullable in (("t_start_s", False), ("t_goal_s", True),
                              ("change_point_s", True)):
            if not _is_time(p.get(key), nullable):
                return (f"key primitives[{i}].{key}: must be a number"
                        f"{' or null' if nullable else ''}, got {p.get(key)!r}")
    if not isinstance(events, dict):
        return f"key events: must be an object, got {type(events).__name__}"
    for kind, items in events.items():
        if not isinstance(items, list):
            return f"key events.{kind}: must be a list, got {type(items).__name__}"
        for i, e in enumerate(items):
            if not isinstance(e, dict) or not _is_time(e.get("t_s")):
                return f"key events.{kind}[{i}]: must be an object with a number t_s"
    return None


def load_truths(dataset_dir: str | Path) -> dict[str, dict]:
    """Every truth sidecar of a dataset's demonstrations, by demo_id in sorted order (empty
    for recorded data). Hidden files (a leading dot, e.g. ``._demo_00.json``) are not
    sidecars, nor is the ``<demo_id>.json`` of no demonstration of the dataset (which
    :func:`survey_dataset` lists as not read)."""
    return {p.stem: load_truth(dataset_dir, p.stem)
            for p in sorted((Path(dataset_dir) / TRUTH_DIR).glob("*.json"))
            if not p.name.startswith(".") and p.is_file()
            and is_demo_dir(Path(dataset_dir) / p.stem)}
