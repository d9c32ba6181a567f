"""Atomic, deterministic file output.

Every artifact of the pipeline is written through this module: to a temporary
file in the target directory (``.<name>.<random>.tmp``), flushed to disk with
``fsync``, then moved into place with :func:`os.replace`, so a failing or killed
stage never leaves a half-written file behind. Temporary files that a killed
run left are removed the next time the same target is written (and are ignored
by git: ``.gitignore`` lists ``.*.tmp``).

A stage whose outputs are several files and directories writes them as one
:func:`output_set`: all are written to temporary paths first; then a journal
(``.<first target>.set.json``) lists the moves, the moves are made, and the
journal is removed. A run killed before the journal exists leaves the old set;
one killed after it is rolled forward to the new set when the next run (or
:func:`recover_output_set`) finds the journal, so a stage's outputs are the old
set or the new one, never a mix.

Parquet files carry a fixed column order, no index and no pandas metadata, so
the same data gives the same bytes (with the pinned pyarrow).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

PARQUET_COMPRESSION = "zstd"
PARQUET_COMPRESSION_LEVEL = 3


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temp_file(target: Path) -> Path:
    """An empty ``.<name>.<random>.tmp`` beside ``target``, with the umask's permissions
    (as a plain ``open`` would give, not ``mkstemp``'s 0600)."""
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    os.chmod(name, 0o666 & ~_umask())
    return Path(name)


def _temp_dir(target: Path) -> Path:
    """An empty ``.<name>.<random>.tmp`` directory beside ``target`` (umask permissions)."""
    name = tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.chmod(name, 0o777 & ~_umask())
    return Path(name)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    """Make the directory entries of ``path`` (created, renamed files) durable."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_tree(path: Path) -> None:
    """``fsync`` a file, or every file and directory under a directory."""
    if path.is_dir():
        for root, _dirs, files in os.walk(path):
            for name in files:
                _fsync_file(Path(root) / name)
            _fsync_dir(Path(root))
    else:
        _fsync_file(path)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def stale_temporaries(target: str | os.PathLike[str]) -> list[Path]:
    """Temporary files and directories a killed write of ``target`` left beside it.

    ``.<name>.<random>.tmp`` (a write in progress) and ``.<name>.old`` (a
    directory being replaced), sorted.
    """
    target = Path(target)
    if not target.parent.is_dir():
        return []
    found = set(target.parent.glob(f".{glob_escape(target.name)}.*.tmp"))
    old = target.with_name(f".{target.name}.old")
    if old.exists():
        found.add(old)
    return sorted(found)


def glob_escape(name: str) -> str:
    """``name`` with the glob metacharacters ``*?[`` matched literally."""
    return "".join(f"[{c}]" if c in "*?[" else c for c in name)


def clean_stale(target: str | os.PathLike[str]) -> int:
    """Remove what :func:`stale_temporaries` finds; return how many entries."""
    stale = stale_temporaries(target)
    for p in stale:
        _remove(p)
    return len(stale)


def _replace_dir(tmp: Path, target: Path) -> None:
    """Move directory ``tmp`` onto ``target`` (an existing one goes via ``.<name>.old``)."""
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old")
        if old.exists():
            shutil.rmtree(old)
        os.replace(target, old)
    os.replace(tmp, target)
    if old is not None:
        shutil.rmtree(old)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], sync: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it onto ``path`` on success.

    The file is flushed to disk before the move (without ``sync``, not: for files in a
    directory that is flushed as a whole when it is published, e.g. by
    :func:`output_set`, or thrown away). On an exception the temporary file is removed
    and ``path`` is untouched; temporary files of earlier, killed writes of ``path``
    are removed first.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    clean_stale(target)
    tmp = _temp_file(target)
    try:
        yield tmp
        if sync:
            _fsync_file(tmp)
        os.replace(tmp, target)
        if sync:
            _fsync_dir(target.parent)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_directory(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary directory beside ``path``; it replaces ``path`` on success.

    Used for outputs that are whole directories (a generated dataset). Its
    files are flushed to disk before the swap. On an exception the temporary
    directory is removed and ``path`` is untouched.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    clean_stale(target)
    tmp = _temp_dir(target)
    try:
        yield tmp
        _fsync_tree(tmp)
        _replace_dir(tmp, target)
        _fsync_dir(target.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def journal_path(targets: list[Path]) -> Path:
    """The journal of an output set: ``.<first target>.set.json`` beside the first target."""
    first = targets[0]
    return first.with_name(f".{first.name}.set.json")


def recover_output_set(targets: list[str | os.PathLike[str]]) -> str:
    """Finish or discard a killed :func:`output_set` write of ``targets``.

    A journal means every new output was complete on disk: its moves are made
    (roll forward). Then every temporary file a killed write left is removed.

    Returns
    -------
    str
        ``"rolled_forward"``, ``"cleaned"`` (temporary files removed) or ``"clean"``.
    """
    paths = [Path(t) for t in targets]
    journal = journal_path(paths)
    state = "clean"
    if journal.exists():
        try:
            moves = json.loads(journal.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            moves = []  # a journal is written atomically; an unreadable one was never committed
        for tmp_name, target_name, kind in moves:
            tmp, target = journal.parent / tmp_name, journal.parent / target_name
            if tmp.exists():
                if kind == "dir":
                    _replace_dir(tmp, target)
                else:
                    os.replace(tmp, target)
        journal.unlink(missing_ok=True)
        _fsync_dir(journal.parent)
        state = "rolled_forward"
    removed = sum(clean_stale(p) for p in [*paths, journal])
    if removed and state == "clean":
        state = "cleaned"
    return state


@contextlib.contextmanager
def output_set(files: list[str | os.PathLike[str]],
               dirs: list[str | os.PathLike[str]] = ()) -> Iterator[dict[Path, Path]]:
    """Write several outputs so that they appear together or not at all.

    Yields a mapping from each target (file in ``files``, directory in ``dirs``)
    to the temporary path to write it to (an empty directory for ``dirs``).
    When the block ends, everything is flushed to disk, a journal of the moves
    is written, the moves are made and the journal is removed; see the module
    notes for what a killed run leaves. On an exception every temporary path
    (and every directory made for one) is removed and the old outputs are
    untouched.
    """
    targets = [Path(f) for f in files] + [Path(d) for d in dirs]
    if not targets:
        raise ValueError("output_set needs at least one target")
    recover_output_set(targets)
    kinds = ["file"] * len(files) + ["dir"] * len(dirs)
    temps: dict[Path, Path] = {}
    created: list[Path] = []   # parent directories made here, removed again on failure
    try:
        for target, kind in zip(targets, kinds, strict=True):
            missing = [p for p in (target.parent, *target.parent.parents) if not p.exists()]
            target.parent.mkdir(parents=True, exist_ok=True)
            created += missing
            temps[target] = _temp_dir(target) if kind == "dir" else _temp_file(target)
        yield dict(temps)
        for tmp in temps.values():
            _fsync_tree(tmp)
        journal = journal_path(targets)
        moves = [[os.path.relpath(temps[t], journal.parent), os.path.relpath(t, journal.parent), k]
                 for t, k in zip(targets, kinds, strict=True)]
        with atomic_path(journal) as tmp_journal:
            tmp_journal.write_text(json.dumps(moves), encoding="utf-8")
    except BaseException:
        for tmp in temps.values():
            _remove(tmp)
        for d in sorted(created, key=lambda p: len(p.parts), reverse=True):
            with contextlib.suppress(OSError):   # not empty: something else is there
                d.rmdir()
        raise
    recover_output_set(targets)


def float_frame(columns: Sequence[np.ndarray], names: Sequence[str]) -> pd.DataFrame:
    """The DataFrame of the float64 ``columns`` (1-D, of one length) named ``names``.

    The frame ``pd.DataFrame(dict(zip(names, columns)))`` gives, held as pandas holds
    it (one columns × rows block, each column contiguous), built in one copy: pandas
    builds that block column by column from a dict, and from
    ``np.column_stack(columns)`` by a transposing copy, either several times slower
    on a recording's streams (``tests/test_io.py`` checks the frames are equal).
    """
    if not columns:
        return pd.DataFrame({}, columns=list(names))
    block = np.stack([np.asarray(c, dtype=np.float64) for c in columns])
    return pd.DataFrame(block.T, columns=list(names), copy=False)


def table_from_frame(df: pd.DataFrame) -> pa.Table:
    """Arrow table of ``df`` with its column order, without index or pandas metadata.

    NaN stays NaN (pandas' own conversion would turn it into null): the raw
    format tells the two apart.
    """
    arrays, names = [], []
    for name in df.columns:
        col = df[name]
        if isinstance(col.dtype, pd.BooleanDtype | pd.Int64Dtype):
            # pandas' nullable yes/no and counts: a missing value is Parquet's null
            kind = pa.bool_() if isinstance(col.dtype, pd.BooleanDtype) else pa.int64()
            arrays.append(pa.array(col.to_numpy(dtype=object, na_value=None), type=kind))
            names.append(str(name))
            continue
        values = col.to_numpy()
        if values.dtype.kind in "fiub":
            arrays.append(pa.array(values, from_pandas=False))
        else:
            arrays.append(pa.array(values.astype(object), type=pa.string(), from_pandas=True))
        names.append(str(name))
    return pa.Table.from_arrays(arrays, names=names)


def write_parquet(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Write ``df`` to ``path`` atomically and deterministically."""
    return write_table(table_from_frame(df), path)


def write_table(table: pa.Table, path: str | os.PathLike[str], sync: bool = True) -> Path:
    """Write the Arrow ``table`` (e.g. of :func:`table_from_frame`) as :func:`write_parquet`
    writes a frame (``sync``: as :func:`atomic_path`)."""
    with atomic_path(path, sync) as tmp:
        pq.write_table(
            table,
            tmp,
            compression=PARQUET_COMPRESSION,
            compression_level=PARQUET_COMPRESSION_LEVEL,
            use_dictionary=False,
            write_statistics=True,
        )
    return Path(path)


def write_csv(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Write ``df`` as CSV (no index; floats with full round-trip precision)."""
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.17g", lineterminator="\n")
    return Path(path)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_jsonable(v) for v in obj.tolist()]
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating | float):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, Path):
        return obj.as_posix()
    return obj


def write_json(obj: Any, path: str | os.PathLike[str], sync: bool = True) -> Path:
    """Write ``obj`` as indented JSON; non-finite floats become ``null`` (``sync``: as
    :func:`atomic_path`)."""
    text = json.dumps(_jsonable(obj), indent=2, allow_nan=False) + "\n"
    with atomic_path(path, sync) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


#: YAML 1.2's floats that YAML 1.1, and so PyYAML, reads as strings: an exponent without a
#: dot in the mantissa or without a sign (``1e-3``, ``6.6e2``, ``.5e3``). The setup reader
#: resolves them as floats (:func:`toothpbd.data.recording.load_yaml_text`), so the writers
#: quote a string that looks like one
YAML12_FLOAT = re.compile(
    r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$")
YAML12_FLOAT_FIRST = list("-+.0123456789")


def _quoting_yaml12_floats(dumper: type) -> type:
    out = type(dumper.__name__, (dumper,), {})
    out.add_implicit_resolver("tag:yaml.org,2002:float", YAML12_FLOAT, YAML12_FLOAT_FIRST)
    return out


_SAFE_DUMPER = _quoting_yaml12_floats(yaml.SafeDumper)
#: libyaml's emitter where PyYAML has it: the same safe representer (the same scalars),
#: several times faster than the pure-Python emitter
_C_SAFE_DUMPER = (_quoting_yaml12_floats(yaml.CSafeDumper) if hasattr(yaml, "CSafeDumper")
                  else None)


def _plain_ascii(obj: Any) -> bool:
    """Whether every string in ``obj`` (keys too) is printable ASCII."""
    if isinstance(obj, str):
        return obj.isascii() and obj.isprintable()
    if isinstance(obj, dict):
        return all(_plain_ascii(k) and _plain_ascii(v) for k, v in obj.items())
    if isinstance(obj, list | tuple):
        return all(_plain_ascii(v) for v in obj)
    return True


def yaml_text(obj: Any) -> str:
    """The text :func:`write_yaml` writes for ``obj``: ``yaml.safe_dump`` of it (keys in
    insertion order, lists of scalars in flow style).

    Emitted by libyaml when every string is printable ASCII; libyaml wraps long
    double-quoted strings with escapes (non-ASCII, tabs, newlines) at other columns than
    PyYAML's emitter, so those go through PyYAML's. Either way the text is PyYAML's
    (``tests/test_io.py``), whether or not libyaml is installed.
    """
    plain = _jsonable(obj)
    dumper = (_C_SAFE_DUMPER if _C_SAFE_DUMPER is not None and _plain_ascii(plain)
              else _SAFE_DUMPER)
    return yaml.dump(plain, Dumper=dumper, sort_keys=False, default_flow_style=None)


def write_yaml(obj: Any, path: str | os.PathLike[str]) -> Path:
    """Write ``obj`` as block-style YAML, keys in insertion order."""
    return write_text(yaml_text(obj), path)


def write_text(text: str, path: str | os.PathLike[str], sync: bool = True) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (``sync``: as :func:`atomic_path`)."""
    with atomic_path(path, sync) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)
