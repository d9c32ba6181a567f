"""Typed errors of toothpbd.

Every error raised on bad input says where the problem is: the file, the
column, the first offending row and its time, or the configuration key and its
value. Validation collects all problems of a recording before raising, so one
run reports everything that is wrong with a file.
"""

from __future__ import annotations

from dataclasses import dataclass


class ToothpbdError(Exception):
    """Base class of all errors raised by toothpbd on bad input."""


class ConfigError(ToothpbdError, ValueError):
    """A configuration value that cannot be used; the message names the key."""

    def __init__(self, key: str, value: object, reason: str) -> None:
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f"config key {key}={value!r}: {reason}")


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
        The column (or setup key) concerned.
    row : int or None
        The first offending row (0-based, in file order).
    t_s : float or None
        The time stamp of that row.
    """

    file: str
    code: str
    message: str
    column: str | None = None
    row: int | None = None
    t_s: float | None = None

    def __str__(self) -> str:
        where = [self.file]
        if self.column is not None:
            where.append(f"column {self.column}")
        head = ": ".join(where)
        return f"{head}: {self.message} [{self.code}]"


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
