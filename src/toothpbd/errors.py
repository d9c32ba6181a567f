"""Typed errors of toothpbd.

Every error raised on bad input says where the problem is: the file, the
column, the first offending row and its time, or the configuration key and its
value. Validation collects all problems of a recording before raising, so one
run reports everything that is wrong with a file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, is_dataclass


class ToothpbdError(Exception):
    """Base class of all errors raised by toothpbd on bad input."""


class ConfigError(ToothpbdError, ValueError):
    """A configuration value that cannot be used; the message names the key."""

    def __init__(self, key: str, value: object, reason: str) -> None:
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f"config key {key}={value!r}: {reason}")


def field_label(file: str) -> str:
    """What a problem's ``column`` is in ``file``: a YAML file's (setup.yaml, a bag's
    metadata.yaml) ``key``, a stream's ``column``."""
    return "key" if str(file).endswith((".yaml", ".yml")) else "column"


@dataclass(frozen=True)
class Problem:
    """One problem found in a recording.

    Attributes
    ----------
    file : str
        The file (or rosbag2 directory) the problem is in.
    code : str
        A short, stable identifier of the kind of problem (``"nan"``,
        ``"non_monotonic_time"``, ...), listed in ``docs/recording-format.md``.
    message : str
        What is wrong, quoting the bad value.
    column : str or None
        The column (or setup key) concerned; printed as ``key`` for a YAML file.
    row : int or None
        The first offending row (0-based, in file order).
    t_s : float or None
        The time stamp of that row.
    severity : {"error", "warning"}
        An error makes the recording invalid; a warning (a file that is not
        read, a recording that is valid but physically implausible) is listed
        and counted, and becomes an error under ``validation.strict``.
    """

    file: str
    code: str
    message: str
    column: str | None = None
    row: int | None = None
    t_s: float | None = None
    severity: str = "error"

    def __str__(self) -> str:
        where = [self.file]
        if self.column is not None:
            where.append(f"{field_label(self.file)} {self.column}")
        head = ": ".join(where)
        mark = "warning: " if self.severity == "warning" else ""
        return f"{head}: {mark}{self.message} [{self.code}]"

    @property
    def is_error(self) -> bool:
        return self.severity == "error"


class RecordingError(ToothpbdError):
    """A recording that failed validation; holds every problem found.

    Parameters
    ----------
    problems : list of Problem
        All problems of the recording(s), in the order they were found.
    """

    def __init__(self, problems: list[Problem]) -> None:
        if not problems:
            raise ValueError("RecordingError needs at least one problem")
        self.problems = list(problems)
        lines = [f"{len(self.problems)} problem(s) in recording:"]
        lines += [f"  - {p}" for p in self.problems]
        super().__init__("\n".join(lines))

    def __reduce__(self):
        # rebuilt from its problems when it crosses a process boundary
        return (type(self), (self.problems,))

    @property
    def codes(self) -> set[str]:
        return {p.code for p in self.problems}


class DatasetError(ToothpbdError):
    """A dataset directory that cannot be used as a whole (missing, empty)."""


def require(cond: bool, key: str, value: object, reason: str) -> None:
    """Raise :class:`ConfigError` naming ``key`` and ``value`` unless ``cond`` holds."""
    if not cond:
        raise ConfigError(key, value, reason)


def require_finite(obj: object, key: str) -> None:
    """Raise :class:`ConfigError` for the first NaN or ±inf anywhere in ``obj``.

    ``obj`` is a number, a dataclass, a mapping or a list, walked recursively;
    the error names the dotted key of the value (``robot.dt_s``,
    ``hypothesis.arms[1].policy.dwell_s``). Range checks compare with ``<`` and
    ``>``, which a NaN passes, so this runs before them.
    """
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return
    if isinstance(obj, float):
        require(math.isfinite(obj), key, obj, "must be a finite number")
    elif is_dataclass(obj) and not isinstance(obj, type):
        for f in fields(obj):
            require_finite(getattr(obj, f.name), f"{key}.{f.name}" if key else f.name)
    elif isinstance(obj, dict):
        for k, v in obj.items():
            require_finite(v, f"{key}.{k}" if key else str(k))
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            require_finite(v, f"{key}[{i}]")
