"""Checks of raw recordings at the boundary, and the repairs a config may ask for.

Every check returns :class:`~toothpbd.errors.Problem` objects naming the file,
the column and the first offending row and time; :func:`validate_demo` collects
all problems of a demonstration and raises them together. The codes are listed
in ``docs/recording-format.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from toothpbd.data.params import RepairConfig, ValidationConfig
from toothpbd.data.plausibility import check_plausibility
from toothpbd.data.recording import Recording, Setup, Stream, load_demo
from toothpbd.errors import Problem, RecordingError


def _t_text(t: float) -> str:
    """A time stamp to the microsecond, however large (epoch seconds included)."""
    text = f"{t:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("", "-0") else text


def _fmt_t(t: float | None) -> str:
    return "" if t is None else f", t_s={_t_text(t)}"


def _t_at(data: pd.DataFrame, row: int) -> float | None:
    if "t_s" not in data or not 0 <= row < len(data):
        return None
    t = float(data["t_s"].iloc[row])
    return t if np.isfinite(t) else None


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start indices and lengths of the runs of True in a boolean array."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    d = np.diff(m.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return starts, ends - starts


def _all_finite(data: pd.DataFrame) -> bool:
    """Every value of the float table ``data`` is finite (no NaN, no ±inf)."""
    return bool(np.isfinite(data.to_numpy(dtype=np.float64, copy=False)).all())


def _beyond(data: pd.DataFrame, limits: dict[str, float]) -> set[str]:
    """The columns of ``limits`` in ``data`` holding a finite value whose magnitude is at
    least ``limit`` (one pass over the table; NaN and ±inf are never beyond)."""
    out = set()
    for c in limits:
        if c not in data:
            continue
        v = np.abs(data[c].to_numpy(dtype=np.float64))
        if not len(v):
            continue
        peak = v.max()
        if np.isfinite(peak):     # all finite: the largest decides
            beyond = peak >= limits[c]
        else:
            with np.errstate(invalid="ignore"):
                beyond = bool(((v >= limits[c]) & np.isfinite(v)).any())
        if beyond:
            out.add(c)
    return out


def check_values(stream: Stream) -> list[Problem]:
    """Null, NaN and ±inf in any column, each counted with its first row and time."""
    problems = []
    data = stream.data
    if _all_finite(data) and not any(m.any() for m in stream.null.values()):
        return problems     # the common case, found on the whole table at once
    for col in data.columns:
        values = data[col].to_numpy()
        null = stream.null.get(col, np.zeros(len(values), dtype=bool))
        kinds = {
            "null": null,
            "nan": np.isnan(values) & ~null,
            "inf": np.isinf(values),
        }
        for code, mask in kinds.items():
            if mask.any():
                i = int(np.flatnonzero(mask)[0])
                row = stream.file_row(i)
                word = {"null": "null (missing)", "nan": "NaN", "inf": "infinite"}[code]
                problems.append(Problem(
                    stream.file, code,
                    f"has {int(mask.sum())} {word} value(s) (first at row {row}"
                    f"{_fmt_t(_t_at(data, i))})",
                    column=col, row=row, t_s=_t_at(data, i)))
    return problems


#: time stamps in another unit than seconds that the rate check recognises: (the factor
#: of a period in that unit to one in seconds, the unit)
TIME_UNITS = ((1e3, "milliseconds"), (1e6, "microseconds"), (1e9, "nanoseconds"))


def check_time(stream: Stream, rate_hz: float | None, cfg: ValidationConfig) -> list[Problem]:
    """Monotonic, unique time stamps; gaps; duration and length; rate vs nominal; stamps
    in milliseconds, microseconds or nanoseconds (a rate 1/1000 of the nominal, …)."""
    data = stream.data
    if "t_s" not in data:
        return []
    t_all = data["t_s"].to_numpy()
    problems: list[Problem] = []
    n = len(t_all)
    if n < cfg.min_rows:
        problems.append(Problem(stream.file, "too_short",
                                f"has {n} rows, at least {cfg.min_rows} are needed",
                                column="t_s"))
    # the time checks run on the finite stamps (a null or NaN stamp is check_values'); a
    # problem names the row of the file
    finite = np.isfinite(t_all)
    rows = np.arange(n) if finite.all() else np.flatnonzero(finite)
    t = t_all if len(rows) == n else t_all[rows]
    if stream.file_rows is not None:      # a repair dropped or inserted rows
        rows = stream.file_row_of(rows)
    if len(t) < 2:
        return problems
    dt = np.diff(t)
    dup = dt == 0
    back = dt < 0
    if dup.any():
        i = int(np.flatnonzero(dup)[0]) + 1
        row = int(rows[i])
        problems.append(Problem(stream.file, "duplicate_time",
                                f"has {int(dup.sum())} duplicate time stamp(s) "
                                f"(first at row {row}{_fmt_t(t[i])})",
                                column="t_s", row=row, t_s=float(t[i])))
    if back.any():
        i = int(np.flatnonzero(back)[0]) + 1
        row = int(rows[i])
        problems.append(Problem(stream.file, "non_monotonic_time",
                                f"goes back in time {int(back.sum())} time(s) (first at row "
                                f"{row}: t_s={_t_text(t[i])} after {_t_text(t[i - 1])})",
                                column="t_s", row=row, t_s=float(t[i])))
    duration = float(t.max() - t.min())
    if duration < cfg.min_duration_s:
        problems.append(Problem(stream.file, "too_short",
                                f"lasts {duration:.3g} s, at least {cfg.min_duration_s:g} s "
                                "are needed", column="t_s"))
    positive = dt[dt > 0]
    median_period = float(np.median(positive)) if len(positive) else None
    if rate_hz is not None and median_period is not None:
        for factor, unit in TIME_UNITS:
            if abs(rate_hz * median_period / factor - 1.0) <= cfg.rate_tolerance:
                # every period is then a "gap" and the rate 1/factor of the nominal: one
                # problem says why, in place of those two
                problems.append(Problem(
                    stream.file, "time_unit",
                    f"looks like {unit}, not seconds: its median period {median_period:.4g} "
                    f"is {factor:g} times the nominal {1.0 / rate_hz:.4g} s of "
                    f"rates_hz={rate_hz:g} Hz in setup.yaml (divide t_s by {factor:g})",
                    column="t_s"))
                return problems
    if rate_hz is not None:
        period = 1.0 / rate_hz
        # a step of exactly max_gap_factor periods is none: its float difference of time
        # stamps may exceed the product by the stamps' rounding (their spacing)
        slack = 4 * float(np.spacing(np.max(np.abs(t)))) if len(t) else 0.0
        gap = dt > cfg.max_gap_factor * period * (1 + 1e-9) + slack
        if gap.any():
            idx = np.flatnonzero(gap)
            i = int(idx[0]) + 1
            longest = int(idx[np.argmax(dt[idx])]) + 1
            row = int(rows[i])
            problems.append(Problem(
                stream.file, "gap",
                f"has {len(idx)} gap(s) longer than {cfg.max_gap_factor:g} sample periods "
                f"({cfg.max_gap_factor * period:.4g} s): first {dt[i - 1]:.4g} s before row "
                f"{row}{_fmt_t(t[i])}; longest {dt[longest - 1]:.4g} s before row "
                f"{int(rows[longest])} (t_s={_t_text(t[longest])})",
                column="t_s", row=row, t_s=float(t[i])))
        if median_period is not None:
            observed = 1.0 / median_period
            if abs(observed - rate_hz) > cfg.rate_tolerance * rate_hz:
                problems.append(Problem(
                    stream.file, "rate_mismatch",
                    f"median sample rate {observed:.4g} Hz differs from the nominal "
                    f"rates_hz={rate_hz:g} Hz in setup.yaml", column="t_s"))
    return problems


def check_units(stream: Stream, setup: Setup | None, cfg: ValidationConfig) -> list[Problem]:
    """Values that suggest wrong units, or a sensor out of range or saturated."""
    data = stream.data
    problems: list[Problem] = []

    def first_over(col: str, limit: float, code: str, what: str) -> None:
        if col not in data:
            return
        v = data[col].to_numpy()
        over = np.isfinite(v) & (np.abs(v) > limit)  # NaN and ±inf are check_values' to count
        if over.any():
            i = int(np.flatnonzero(over)[0])
            row = stream.file_row(i)
            problems.append(Problem(
                stream.file, code,
                f"{int(over.sum())} value(s) beyond ±{limit:.4g} ({what}; first at row {row}: "
                f"{v[i]:.6g}{_fmt_t(_t_at(data, i))})",
                column=col, row=row, t_s=_t_at(data, i)))

    if stream.name == "pose":
        # the columns worth a closer look, found on the table at once (>= keeps every
        # column with a value > limit)
        closer = _beyond(data, {"a_rad": cfg.max_angle_rad, "b_rad": cfg.max_angle_rad,
                                "c_rad": cfg.max_angle_rad, "x_m": cfg.max_position_m,
                                "y_m": cfg.max_position_m, "z_m": cfg.max_position_m})
        for col in ("a_rad", "b_rad", "c_rad"):
            if col in closer:
                first_over(col, cfg.max_angle_rad, "angle_units", "angles look like degrees")
        for col in ("x_m", "y_m", "z_m"):
            if col in closer:
                first_over(col, cfg.max_position_m, "position_units",
                           "positions look like millimetres")
        return problems

    if setup is None:
        return problems
    limits = {"fx_N": setup.sensor_range["force_N"], "fy_N": setup.sensor_range["force_N"],
              "fz_N": setup.sensor_range["force_N"], "tx_Nm": setup.sensor_range["torque_Nm"],
              "ty_Nm": setup.sensor_range["torque_Nm"], "tz_Nm": setup.sensor_range["torque_Nm"]}
    # near the limit: at least saturation_fraction of it, which includes beyond it
    fraction = min(cfg.saturation_fraction, 1.0)
    closer = _beyond(data, {c: fraction * limit for c, limit in limits.items()})
    for col, limit in limits.items():
        if col not in closer:
            continue
        first_over(col, limit, "out_of_range", "beyond the sensor range in setup.yaml")
        v = data[col].to_numpy()
        near = np.isfinite(v) & (np.abs(v) >= cfg.saturation_fraction * limit)
        starts, lengths = _runs(near)
        long = lengths >= cfg.saturation_run
        if long.any():
            i = int(starts[long][0])
            row = stream.file_row(i)
            problems.append(Problem(
                stream.file, "saturated",
                f"{int(long.sum())} plateau(s) of >= {cfg.saturation_run} samples at the "
                f"sensor limit ±{limit:g} (first at row {row}{_fmt_t(_t_at(data, i))}, "
                f"{int(lengths[long][0])} samples)",
                column=col, row=row, t_s=_t_at(data, i)))
    return problems


def check_setup(setup: Setup, file: str, cfg: ValidationConfig) -> list[Problem]:
    """``H_r2s`` is a rigid transform; the tooth positions are distinct and plausible."""
    problems: list[Problem] = []
    H = setup.H_r2s
    R = H[:3, :3]
    tol = cfg.rigid_tolerance
    ortho = float(np.abs(R.T @ R - np.eye(3)).max())
    det = float(np.linalg.det(R))
    bottom = float(np.abs(H[3] - np.array([0.0, 0.0, 0.0, 1.0])).max())
    if ortho > tol or abs(det - 1.0) > tol or bottom > tol:
        problems.append(Problem(
            file, "h_r2s_not_rigid",
            f"not a rigid transform: max|RᵀR − I| = {ortho:.3g}, det R = {det:.6g}, "
            f"last row {H[3].tolist()} (tolerance {tol:g})", column="H_r2s"))
    if np.abs(H[:3, 3]).max() > cfg.max_position_m:
        problems.append(Problem(file, "position_units",
                                f"translation {H[:3, 3].tolist()} beyond ±{cfg.max_position_m} m "
                                "(looks like millimetres)", column="H_r2s"))
    P = setup.tooth_positions_m
    if np.abs(P).max() > cfg.max_position_m:
        problems.append(Problem(file, "position_units",
                                f"tooth positions beyond ±{cfg.max_position_m} m "
                                "(look like millimetres)", column="tooth_positions_m"))
    names = ("previous", "target", "next")
    for i in range(3):
        for j in range(i + 1, 3):
            # the tooth row is fitted in the sensor's x-y plane (Eq (4-1)): teeth that
            # differ only in z define no row
            d = float(np.linalg.norm(P[i, :2] - P[j, :2]))
            if d < cfg.min_tooth_spacing_m:
                problems.append(Problem(
                    file, "degenerate_tooth_positions",
                    f"{names[i]} and {names[j]} are {d * 1000:.3g} mm apart in the sensor's "
                    f"x-y plane (minimum {cfg.min_tooth_spacing_m * 1000:g} mm): the tooth row "
                    "direction of Eq (4-1) is undefined", column="tooth_positions_m"))
    chord = P[2, :2] - P[0, :2]
    if np.linalg.norm(chord) >= cfg.min_tooth_spacing_m and \
            np.dot(P[1, :2] - P[0, :2], chord) * np.dot(P[2, :2] - P[1, :2], chord) <= 0:
        problems.append(Problem(
            file, "degenerate_tooth_positions",
            "the target tooth does not lie between the previous and the next tooth along the "
            "tooth row", column="tooth_positions_m"))
    return problems


def check_overlap(rec: Recording, cfg: ValidationConfig) -> list[Problem]:
    """Pose and wrench (after the clock offset) must overlap in time (an error), and over
    most of the pose stream (a warning: the rest is dropped at alignment)."""
    if rec.pose is None or rec.wrench is None or rec.setup is None:
        return []
    tp = rec.pose.data.get("t_s")
    tw = rec.wrench.data.get("t_s")
    if tp is None or tw is None or len(tp) == 0 or len(tw) == 0:
        return []
    tp, tw = tp.to_numpy(), tw.to_numpy() - rec.setup.clock_offset_s
    if not (np.isfinite(tp).all() and np.isfinite(tw).all()):
        return []
    lo, hi = max(tp.min(), tw.min()), min(tp.max(), tw.max())
    overlap = hi - lo
    if overlap < cfg.min_overlap_s:
        return [Problem(
            str(rec.path), "no_overlap",
            f"pose [{_t_text(tp.min())}, {_t_text(tp.max())}] s and wrench (minus "
            f"clock_offset_s={rec.setup.clock_offset_s:g}) [{_t_text(tw.min())}, "
            f"{_t_text(tw.max())}] s overlap for {max(overlap, 0.0):.3g} s, at least "
            f"{cfg.min_overlap_s:g} s are needed")]
    inside = int(((tp >= lo) & (tp <= hi)).sum())
    if inside < cfg.min_overlap_fraction * len(tp):
        return [Problem(
            str(rec.path), "partial_overlap",
            f"{len(tp) - inside} of the {len(tp)} pose rows ({1 - inside / len(tp):.0%}) lie "
            f"outside the wrench stream (minus clock_offset_s={rec.setup.clock_offset_s:g}: "
            f"[{_t_text(tw.min())}, {_t_text(tw.max())}] s; pose [{_t_text(tp.min())}, "
            f"{_t_text(tp.max())}] s) and are dropped when the streams are aligned, where "
            f"validation.min_overlap_fraction={cfg.min_overlap_fraction:g} of them should lie "
            "inside: did the sensor's recording start late or stop early, or is "
            "clock_offset_s off?",
            column="t_s", severity="warning")]
    return []


# ------------------------------------------------------------------------ repairs


@dataclass
class RepairCounts:
    """Rows changed by repairs in one stream (all zero when no repair was asked for)."""

    duplicate_rows_dropped: int = 0
    values_filled: int = 0
    rows_filled: int = 0
    rows_inserted: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


def drop_duplicate_rows(stream: Stream) -> int:
    """Drop rows identical in every column to the row before; return how many."""
    data = stream.data
    if len(data) < 2:
        return 0
    values = data.to_numpy()
    same = np.zeros(len(data), dtype=bool)
    same[1:] = np.all((values[1:] == values[:-1]) | (np.isnan(values[1:]) & np.isnan(values[:-1])),
                      axis=1)
    if same.any():
        keep = ~same
        stream.file_rows = _file_rows(stream)[keep]
        stream.data = data.loc[keep].reset_index(drop=True)
        stream.null = {k: v[keep] for k, v in stream.null.items()}
    return int(same.sum())


def _file_rows(stream: Stream) -> np.ndarray:
    return (np.arange(len(stream.data)) if stream.file_rows is None
            else stream.file_rows)


def fill_short_gaps(stream: Stream, max_samples: int, min_periods: float
                    ) -> tuple[int, int, int]:
    """Fill short holes by linear interpolation in time.

    Two kinds of hole, both up to ``max_samples`` samples long: runs of null/NaN
    values inside a column (with finite neighbours), and missing rows (a time
    step of about ``k + 1`` sampling periods, ``k <= max_samples``, inserts ``k``
    rows). Longer holes are left for validation to report.

    The sampling period is the stream's own median step, not the nominal rate's
    (which ``rates_hz`` may state within ``validation.rate_tolerance``: a stream at
    60 Hz declared as 100 Hz has no missing rows), and a step counts as a hole
    only beyond ``min_periods`` periods (``repair.fill_gaps_min_periods``, 1.75: time
    stamps jittered by up to a third of a period do not read as holes either).

    Returns
    -------
    values_filled, rows_filled, rows_inserted : int
    """
    if max_samples <= 0 or "t_s" not in stream.data or len(stream.data) < 2:
        return 0, 0, 0
    data = stream.data.copy()
    t = data["t_s"].to_numpy()
    if not (np.isfinite(t).all() and (np.diff(t) > 0).all()):
        return 0, 0, 0
    values_filled = 0
    touched = np.zeros(len(data), dtype=bool)
    for col in data.columns:
        if col == "t_s":
            continue
        v = data[col].to_numpy().copy()
        # null and NaN are holes; ±inf is a value the sensor gave, an error, not filled
        bad = np.isnan(v)
        starts, lengths = _runs(bad)
        for s, n in zip(starts, lengths, strict=True):
            if s == 0 or s + n >= len(v) or n > max_samples:
                continue
            if not (np.isfinite(v[s - 1]) and np.isfinite(v[s + n])):
                continue
            seg = slice(s, s + n)
            v[seg] = np.interp(t[seg], [t[s - 1], t[s + n]], [v[s - 1], v[s + n]])
            values_filled += int(n)
            touched[seg] = True
        data[col] = v
        if col in stream.null:
            stream.null[col] = stream.null[col] & ~np.isfinite(v)
    dt = np.diff(t)
    period = float(np.median(dt))
    missing = np.rint(dt / period).astype(np.int64) - 1
    fill = (missing >= 1) & (missing <= max_samples) & (dt > min_periods * period)
    inserted = 0
    if fill.any():
        new_t = [t]
        for i in np.flatnonzero(fill):
            k = int(missing[i])
            new_t.append(t[i] + (t[i + 1] - t[i]) * np.arange(1, k + 1) / (k + 1))
            inserted += k
        all_t = np.sort(np.concatenate(new_t))
        cols = {"t_s": all_t}
        for col in data.columns:
            if col != "t_s":
                cols[col] = np.interp(all_t, t, data[col].to_numpy())
        is_new = ~np.isin(all_t, t)
        rows = np.full(len(all_t), -1, dtype=np.int64)
        rows[~is_new] = _file_rows(stream)
        stream.file_rows = rows
        old_null = {k: v for k, v in stream.null.items()}
        data = pd.DataFrame(cols, columns=list(data.columns))
        stream.null = {}
        for k, v in old_null.items():
            m = np.zeros(len(all_t), dtype=bool)
            m[~is_new] = v
            stream.null[k] = m
    stream.data = data
    return values_filled, int(touched.sum()), inserted


def repair_stream(stream: Stream, cfg: RepairConfig) -> RepairCounts:
    """Apply the repairs that ``cfg`` asks for, in place; return the counts."""
    counts = RepairCounts()
    if cfg.drop_duplicate_rows:
        counts.duplicate_rows_dropped = drop_duplicate_rows(stream)
    if cfg.fill_gaps_max_samples > 0:
        counts.values_filled, counts.rows_filled, counts.rows_inserted = fill_short_gaps(
            stream, cfg.fill_gaps_max_samples, cfg.fill_gaps_min_periods)
    return counts


# ----------------------------------------------------------------- demonstration


@dataclass
class ValidatedDemo:
    """A demonstration that passed validation, with the repairs that were applied."""

    recording: Recording
    setup: Setup
    pose: pd.DataFrame
    wrench: pd.DataFrame
    rows_read: dict[str, int]
    repairs: dict[str, RepairCounts] = field(default_factory=dict)
    warnings: list[Problem] = field(default_factory=list)


def inspect_demo(
    demo_dir: str | Path,
    validation: ValidationConfig,
    repair: RepairConfig,
    topics: dict[str, str],
    loaded: tuple[Recording, list[Problem]] | None = None,
    plausibility: bool = True,
) -> tuple[Recording, list[Problem], dict[str, int], dict[str, RepairCounts]]:
    """Read, repair (if asked) and check one demonstration; never raises on bad content.

    The problems returned are errors and warnings (:attr:`Problem.severity`):
    files of the demonstration that are not read, and, for a recording without
    errors, the plausibility checks of :mod:`toothpbd.data.plausibility`. Under
    ``validation.strict`` every warning is an error. ``loaded`` is the recording
    and its problems as :func:`~toothpbd.data.recording.load_demo` reads them (e.g.
    :func:`~toothpbd.data.recording.recording_from_memory`), if already read.
    ``plausibility`` False leaves the plausibility checks out (their warnings only).
    """
    # the values are checked and reported explicitly (NaN, ±inf, signalling NaNs from a
    # corrupt file): numpy's floating-point warnings about them say nothing more
    with np.errstate(all="ignore"):
        return _inspect_demo(demo_dir, validation, repair, topics, loaded, plausibility)


def _inspect_demo(
    demo_dir: str | Path,
    validation: ValidationConfig,
    repair: RepairConfig,
    topics: dict[str, str],
    loaded: tuple[Recording, list[Problem]] | None,
    plausibility: bool,
) -> tuple[Recording, list[Problem], dict[str, int], dict[str, RepairCounts]]:
    vcfg, rcfg = validation, repair
    rec, problems = load_demo(demo_dir, topics) if loaded is None else loaded
    problems = list(problems)
    rows_read: dict[str, int] = {}
    repairs: dict[str, RepairCounts] = {}
    setup = rec.setup
    if setup is not None:
        problems += check_setup(setup, str(Path(demo_dir) / "setup.yaml"), vcfg)
    for name in ("pose", "wrench"):
        stream = rec.stream(name)
        if stream is None:
            continue
        rows_read[name] = len(stream.data)
        rate = setup.rates_hz.get(name) if setup is not None else None
        repairs[name] = repair_stream(stream, rcfg)
        problems += check_values(stream)
        problems += check_time(stream, rate, vcfg)
        problems += check_units(stream, setup, vcfg)
    problems += check_overlap(rec, vcfg)
    if plausibility and not any(p.is_error for p in problems):
        assert setup is not None and rec.pose is not None and rec.wrench is not None
        problems += check_plausibility(setup, rec.pose.data, rec.wrench.data, vcfg,
                                       str(Path(demo_dir)))
    return rec, apply_strict(problems, vcfg), rows_read, repairs


def apply_strict(problems: list[Problem], cfg: ValidationConfig) -> list[Problem]:
    """``problems`` with every warning made an error when ``validation.strict`` is set."""
    if not cfg.strict:
        return problems
    return [replace(p, severity="error") for p in problems]


def errors(problems: list[Problem]) -> list[Problem]:
    """The problems that make a recording invalid."""
    return [p for p in problems if p.is_error]


def warnings(problems: list[Problem]) -> list[Problem]:
    """The problems that are listed and counted but do not make a recording invalid."""
    return [p for p in problems if not p.is_error]


def validate_demo(
    demo_dir: str | Path,
    validation: ValidationConfig,
    repair: RepairConfig,
    topics: dict[str, str],
) -> ValidatedDemo:
    """Read and validate one demonstration; raise :class:`RecordingError` with every problem."""
    rec, problems, rows_read, repairs = inspect_demo(demo_dir, validation, repair, topics)
    if errors(problems):
        raise RecordingError(errors(problems))
    # No errors means the setup and both streams were read with every column.
    assert rec.setup is not None and rec.pose is not None and rec.wrench is not None
    return ValidatedDemo(rec, rec.setup, rec.pose.data, rec.wrench.data, rows_read, repairs,
                         warnings(problems))
