"""dvc.yaml's code deps of each stage cover exactly the modules the stage imports.

A stage's code is its script, the stage body it calls and everything that body
imports (statically, function-level imports included, via grimp). Each such
module must lie under one of the stage's ``deps`` (so changing it reruns the
stage), and each code dep must hold a module the stage imports (so changing
unrelated code reruns nothing).
"""

from __future__ import annotations

from pathlib import Path

import grimp
import pytest
import yaml

from conftest import REPO

SRC = REPO / "src"
BODIES = {"demonstrate": "demonstrate", "transform": "transform", "learn_gmr": "learn",
          "simulate": "simulate", "reproduce": "reproduce", "robustness": "robustness",
          "report": "report"}


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph("toothpbd", include_external_packages=False)


def module_file(name: str) -> Path:
    base = SRC / Path(*name.split("."))
    return (base / "__init__.py") if base.is_dir() else base.with_suffix(".py")


def closure(graph, stage: str) -> set[Path]:
    body = f"toothpbd.pipeline.{BODIES[stage]}"
    names = {body, *graph.find_upstream_modules(body)}
    # a module's import also runs the __init__ of every package above it
    for n in list(names):
        parts = n.split(".")
        names.update(".".join(parts[:i]) for i in range(1, len(parts)))
    return {module_file(n).relative_to(REPO) for n in names}


def code_deps(stage: str) -> list[Path]:
    spec = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"][stage]
    return [Path(d) for d in spec["deps"] if str(d).startswith(("src/", "stages/"))]


def covered(module: Path, dep: Path) -> bool:
    return module == dep or dep in module.parents


@pytest.mark.parametrize("stage", sorted(BODIES))
def test_every_module_a_stage_imports_is_a_dep(graph, stage):
    deps = code_deps(stage)
    missing = sorted(str(m) for m in closure(graph, stage)
                     if not any(covered(m, d) for d in deps))
    assert not missing, f"{stage}: imports but does not list {missing}"
    assert Path("stages") / f"{stage}.py" in deps


@pytest.mark.parametrize("stage", sorted(BODIES))
def test_every_code_dep_of_a_stage_is_imported_by_it(graph, stage):
    modules = closure(graph, stage)
    unused = [str(d) for d in code_deps(stage)
              if d.parts[0] == "src" and not any(covered(m, d) for m in modules)]
    assert not unused, f"{stage}: lists {unused} but imports nothing from them"


def test_a_directory_dep_is_listed_only_when_all_of_it_is_imported(graph):
    """A subpackage is a directory dep when the stage imports every module of it, else
    its modules are listed one by one (so editing, say, the FCE does not rerun transform)."""
    for stage in BODIES:
        modules = closure(graph, stage)
        for d in code_deps(stage):
            if (REPO / d).is_dir():
                files = [p.relative_to(REPO) for p in (REPO / d).rglob("*.py")]
                used = [f for f in files if f in modules]
                assert len(used) == len(files), (stage, str(d), len(used), len(files))


def suggested_deps(graph, stage: str) -> list[str]:
    """The code deps these tests ask for (how dvc.yaml's are written)."""
    modules = closure(graph, stage)
    out = [f"stages/{stage}.py"]
    pkg = SRC / "toothpbd"
    for m in sorted(modules):
        if m.parent == pkg.relative_to(REPO):
            out.append(str(m))
    for sub in sorted(p for p in pkg.iterdir() if p.is_dir() and (p / "__init__.py").exists()):
        files = [p.relative_to(REPO) for p in sub.rglob("*.py")]
        used = [f for f in files if f in modules]
        if not used:
            continue
        if len(used) == len(files):
            out.append(str(sub.relative_to(REPO)))
        else:
            out += [str(f) for f in sorted(used)]
    return out


def test_every_output_path_of_dvc_yaml_comes_from_the_paths_group():
    """dvc.yaml names no output path of its own: each out, metric and data dep is built
    from ``paths:`` of conf/config.yaml (``vars``), which the stage bodies read too."""
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    for name, spec in stages.items():
        entries = [*spec.get("outs", []), *spec.get("metrics", []),
                   *(d for d in spec["deps"] if not str(d).startswith(("src/", "stages/")))]
        for entry in entries:
            path = next(iter(entry)) if isinstance(entry, dict) else entry
            assert str(path).startswith("${paths."), (name, path)


def test_no_stage_body_writes_a_path_of_the_paths_group_literally():
    """The file names of ``paths.files`` appear in conf/config.yaml only, never in code."""
    from toothpbd.config import load_config

    files = dict(vars(load_config().paths.files))
    files.update(files.pop("fce_tables"))
    assert len(files) > 10
    for path in (SRC / "toothpbd").rglob("*.py"):
        text = path.read_text()
        for key, name in files.items():
            if "." in name:   # file names; bare directory names are too common a word
                assert f'"{name}"' not in text, (str(path), key, name)


def test_the_committed_flat_metrics_are_those_dvc_lock_records():
    """``metrics/summary/`` is committed with ``dvc.lock`` (README, "What DVC compares"): each
    file there that the lock records as a stage's output has the lock's MD5, and each is
    in git, so ``dvc metrics show`` on a clone gives the numbers of the locked run."""
    import hashlib
    import subprocess

    lock = yaml.safe_load((REPO / "dvc.lock").read_text())
    recorded = {o["path"]: o["md5"] for s in lock["stages"].values()
                for o in s.get("outs", []) if o["path"].startswith("metrics/summary/")}
    assert recorded, "dvc.lock records no flat metrics"
    tracked = set(subprocess.run(["git", "ls-files", "metrics/summary"], cwd=REPO,
                                 capture_output=True, text=True, check=True).stdout.split())
    assert set(recorded) <= tracked, sorted(set(recorded) - tracked)
    stale = [p for p, md5 in recorded.items()
             if hashlib.md5((REPO / p).read_bytes()).hexdigest() != md5]
    assert not stale, f"committed metrics that differ from dvc.lock: {stale}"


def test_the_report_names_the_commit_that_last_changed_the_sources(tmp_path, monkeypatch):
    """The report's revision is the last commit of the code and configuration: a commit
    of ``dvc.lock`` and the flat metrics alone (how a regenerated lock lands) leaves it,
    so a fresh clone's report has the bytes the lock records; a change to ``conf/``
    moves it; an uncommitted change is named; outside git it says so."""
    import subprocess

    from toothpbd.pipeline.report import source_revision

    # git looks no further up than tmp_path: a temporary directory inside a checkout
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))

    def git(*args: str) -> str:
        return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
                              cwd=tmp_path, capture_output=True, text=True,
                              check=True).stdout.strip()

    assert source_revision("params.yaml", tmp_path) == "unknown (not a git checkout)"
    git("init", "-q")
    for name in ("src/a.py", "conf/config.yaml", "params.yaml", "dvc.lock"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("1\n")
    git("add", "-A")
    git("commit", "-qm", "code")
    code = git("rev-parse", "HEAD")
    (tmp_path / "dvc.lock").write_text("2\n")
    (tmp_path / "README.md").write_text("docs\n")
    git("add", "-A")
    git("commit", "-qm", "lock and docs")
    assert git("rev-parse", "HEAD") != code
    assert source_revision("params.yaml", tmp_path) == code
    (tmp_path / "conf/config.yaml").write_text("2\n")
    assert source_revision("params.yaml", tmp_path) == \
        f"{code} with uncommitted changes to conf/config.yaml"
    git("commit", "-qam", "conf")
    assert source_revision("params.yaml", tmp_path) == git("rev-parse", "HEAD")


def test_the_stage_interpreter_runs_numpy_s_avx2_kernels_on_an_avx512_cpu():
    """``stages/python`` (every stage command of ``dvc.yaml``) keeps NumPy from its
    AVX-512 kernels and OpenBLAS at its Haswell ones on a CPU with AVX-512, where their
    floats would differ from the committed lock's; a value the user set, empty
    included, is kept; on another CPU nothing is set."""
    import ast
    import os
    import subprocess
    import sys

    cpuinfo = Path("/proc/cpuinfo")
    avx512 = cpuinfo.exists() and "avx512f" in cpuinfo.read_text().split()
    probe = ("import os; from numpy._core._multiarray_umath import __cpu_features__ as f;"
             "print(repr((os.environ.get('NPY_DISABLE_CPU_FEATURES'), "
             "os.environ.get('OPENBLAS_CORETYPE'), f.get('X86_V4'))))")
    base = {k: v for k, v in os.environ.items()
            if k not in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE")}

    def run(**env: str) -> tuple:
        out = subprocess.run([str(REPO / "stages" / "python"), "-c", probe],
                             env=base | {"TOOTHPBD_PYTHON": sys.executable} | env,
                             capture_output=True, text=True, check=True).stdout
        return ast.literal_eval(out)

    if avx512:
        assert run() == ("X86_V4", "Haswell", False)       # NumPy's AVX-512 group off
        assert run(NPY_DISABLE_CPU_FEATURES="", OPENBLAS_CORETYPE="Zen") == ("", "Zen", True)
    else:
        assert run()[:2] == (None, None)
