"""Byte mutations of recordings, shared by ``tests/test_fuzz.py`` and ``benchmarks/fuzz.py``.

A *seed* is a valid demonstration in one of the formats (Parquet, CSV, rosbag2
with sqlite3 or MCAP storage, written with rosbags' own writer); a *case*
mutates the bytes of one of its files (a stream file, ``setup.yaml``, the bag's
storage file or its ``metadata.yaml``) and runs the readers and checks on it.
The only exceptions allowed out are the project's typed errors.
"""

from __future__ import annotations

import shutil
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin

from conftest import CFG, TOPICS, small_demo
from test_recording import write_rosbag
from toothpbd.data.recording import read_setup
from toothpbd.data.validation import inspect_demo, validate_demo
from toothpbd.errors import ToothpbdError
from toothpbd.world.kinematic import write_demo

#: the formats of the seeds, and the files of each that a case may mutate
TARGETS: dict[str, tuple[str, ...]] = {
    "parquet": ("pose.parquet", "wrench.parquet", "setup.yaml"),
    "csv": ("pose.csv", "wrench.csv", "setup.yaml"),
    "sqlite3": ("bag/bag.db3", "bag/metadata.yaml", "setup.yaml"),
    "mcap": ("bag/bag.mcap", "bag/metadata.yaml", "setup.yaml"),
}

#: byte strings that parsers treat specially, spliced in by the ``splice`` mutation
TOKENS: tuple[bytes, ...] = (
    b"\x00", b"\xff", b"\xff\xfe", b"\xc3\x28", b"nan", b"-inf", b".inf", b".nan", b"1e400",
    b"-0", b"", b",", b"\n", b"\r\n", b'"', b"'", b":", b"- ", b"{", b"[", b"]", b"}", b"&a",
    b"*a", b"!!binary", b"!!int x", b"!!timestamp x", b"2016-02-30", b"2016-13-01 25:00:00",
    b"~", b"null", b"true", b"1e-320", b"99999999999999999999999", b"0x1p3", b"PAR1",
    b"\x00\x00\x00\x00\x00\x00\xf8\x7f", b"\x00\x00\x00\x00\x00\x00\xf0\x7f",
)

OPS: tuple[str, ...] = ("flip", "overwrite", "splice", "delete", "truncate", "duplicate")


@dataclass(frozen=True)
class Mutation:
    """One edit of a byte string; positions are fractions of its length (in [0, 1))."""

    op: str
    where: float
    size: int = 1
    token: int = 0
    value: int = 0

    def apply(self, data: bytes) -> bytes:
        n = len(data)
        i = min(int(self.where * n), max(n - 1, 0))
        if self.op == "flip" and n:
            b = bytearray(data)
            b[i] ^= 1 << (self.value % 8)
            return bytes(b)
        if self.op == "overwrite" and n:
            b = bytearray(data)
            for k in range(i, min(n, i + self.size)):
                b[k] = (self.value + 31 * k) % 256
            return bytes(b)
        if self.op == "splice":
            return data[:i] + TOKENS[self.token % len(TOKENS)] + data[i + self.size % 4:]
        if self.op == "delete":
            return data[:i] + data[i + self.size:]
        if self.op == "truncate":
            return data[:i]
        if self.op == "duplicate":
            return data[:i + self.size] + data[i:i + self.size] + data[i + self.size:]
        return data


def make_seeds(root: Path) -> dict[str, Path]:
    """One small valid demonstration per format under ``root``, by format name."""
    seeds = {}
    for fmt in TARGETS:
        base = root / fmt
        demo = small_demo(seed=7, duration_s=6.0)
        if fmt in ("parquet", "csv"):
            seeds[fmt] = write_demo(demo, base, fmt)
        else:
            d = write_demo(demo, base, "parquet")
            (d / "pose.parquet").unlink()
            (d / "wrench.parquet").unlink()
            plugin = StoragePlugin.SQLITE3 if fmt == "sqlite3" else StoragePlugin.MCAP
            write_rosbag(d / "bag", demo.pose, demo.wrench, plugin)
            seeds[fmt] = d
    return seeds


@dataclass
class Outcome:
    """What one case did: ``accepted``, ``rejected`` (a typed error) or ``untyped``."""

    kind: str
    detail: str = ""


def run_case(seed_dir: Path, work: Path, target: str, mutations: list[Mutation]) -> Outcome:
    """Copy ``seed_dir`` into ``work``, mutate ``target`` and run the readers and checks.

    Runs ``read_setup``, ``inspect_demo`` (which never raises on bad content) and
    ``validate_demo`` (which raises only :class:`~toothpbd.errors.RecordingError`).
    """
    work = work / seed_dir.name   # setup.yaml's demo_id must equal the directory name
    if work.exists():
        shutil.rmtree(work)
    shutil.copytree(seed_dir, work)
    path = work / target
    data = path.read_bytes()
    for m in mutations:
        data = m.apply(data)
    path.write_bytes(data)
    try:
        read_setup(work / "setup.yaml")
        inspect_demo(work, CFG.validation, CFG.repair, TOPICS)
        validate_demo(work, CFG.validation, CFG.repair, TOPICS)
    except ToothpbdError as exc:
        return Outcome("rejected", type(exc).__name__)
    except Exception as exc:  # what the fuzzing looks for
        return Outcome("untyped", "".join(traceback.format_exception(exc)))
    return Outcome("accepted")


def random_mutations(rng: np.random.Generator) -> list[Mutation]:
    """1–3 mutations drawn from ``rng``."""
    return [Mutation(op=str(rng.choice(OPS)), where=float(rng.random()),
                     size=int(rng.integers(1, 64)), token=int(rng.integers(len(TOKENS))),
                     value=int(rng.integers(256)))
            for _ in range(int(rng.integers(1, 4)))]
