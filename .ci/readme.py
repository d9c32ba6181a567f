#!/usr/bin/env python3
"""Run every ```bash block of README.md, in order, in a fresh clone of this repository.

The README's promise is that its commands work copy-pasted into a fresh clone,
from a shell in which no virtual environment is activated. This script checks
exactly that: it clones the repository (its committed HEAD) into a temporary
directory, removes any active virtual environment from the environment
(``VIRTUAL_ENV`` and its ``bin`` on ``PATH``), and runs each ```bash block of
README.md as one ``bash -euo pipefail`` script in the clone's root, in the order
of the file: the quickstart (``make repro``, ``make test``) first, then every
other block. The first block that fails stops the run with its exit code.

Usage: ``python3 .ci/readme.py [--keep]`` (``--keep`` leaves the clone in place).
Only the standard library is used: the clone's ``make`` creates its ``.venv``.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```bash\n(.*?)^```", re.S | re.M)


def blocks(readme: str) -> list[tuple[str, str]]:
    """Each ```bash block of ``readme`` with the heading of its section."""
    out = []
    for m in BLOCK.finditer(readme):
        prose = re.sub(r"^```.*?^```", "", readme[:m.start()], flags=re.S | re.M)
        heads = re.findall(r"^#+ (.+)$", prose, re.M)
        out.append((heads[-1] if heads else "(top)", m.group(1)))
    return out


def plain_environment() -> dict[str, str]:
    """The environment of a shell without an activated virtual environment."""
    env = dict(os.environ)
    venv = env.pop("VIRTUAL_ENV", None)
    env.pop("TOOTHPBD_PYTHON", None)
    env.pop("PYTHONPATH", None)
    parts = [p for p in env.get("PATH", "").split(os.pathsep)
             if p and not (Path(p).parent / "pyvenv.cfg").exists()
             and (venv is None or Path(p).resolve() != (Path(venv) / "bin").resolve())]
    env["PATH"] = os.pathsep.join(parts)
    env["DVC_NO_ANALYTICS"] = "1"
    return env


def main() -> int:
    keep = "--keep" in sys.argv[1:]
    todo = blocks((REPO / "README.md").read_text(encoding="utf-8"))
    if not todo:
        print("readme: README.md has no bash block", file=sys.stderr)
        return 1
    root = Path(tempfile.mkdtemp(prefix="toothpbd-readme-"))
    clone = root / "toothpbd"
    subprocess.run(["git", "clone", "--quiet", str(REPO), str(clone)], check=True)
    env = plain_environment()
    for key, value in (("user.name", "readme-ci"), ("user.email", "readme-ci@localhost")):
        have = subprocess.run(["git", "config", key], cwd=clone, capture_output=True,
                              text=True, check=False).stdout.strip()
        if not have:   # `dvc exp run` commits experiments (README: a git identity is needed)
            subprocess.run(["git", "config", key, value], cwd=clone, check=True)
    failed = 0
    try:
        for i, (section, script) in enumerate(todo, start=1):
            print(f"\n=== README block {i}/{len(todo)} ({section}) ===\n{script}", flush=True)
            t0 = time.perf_counter()
            r = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=clone, env=env,
                               stdin=subprocess.DEVNULL, check=False)
            print(f"=== block {i}: exit {r.returncode} after {time.perf_counter() - t0:.0f} s",
                  flush=True)
            if r.returncode != 0:
                failed = r.returncode
                break
    finally:
        if keep:
            print(f"readme: the clone is in {clone}")
        else:
            shutil.rmtree(root, ignore_errors=True)
    if failed:
        print(f"readme: block {i} ({section}) failed", file=sys.stderr)
        return failed
    print(f"readme: all {len(todo)} bash blocks of README.md ran in a fresh clone")
    return 0


if __name__ == "__main__":
    sys.exit(main())
