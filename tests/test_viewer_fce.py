"""The experiment's page and ``reports/fce.html``: what they show is what ``reproduce``
and ``report`` wrote."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from toothpbd.cli import main
from toothpbd.reporting.report_html import markdown_html
from viewer_pages import HYPOTHESIS, TRIALS, fce_with_report


@pytest.fixture(scope="module")
def fce_root(tmp_path_factory, models_dir) -> tuple[Path, list[str]]:
    return fce_with_report(tmp_path_factory, models_dir)


def _o(overrides: list[str]) -> list[str]:
    return [x for o in overrides for x in ("-o", o)]


@pytest.mark.parametrize("which", ["metrics", "processed", "raw"])
def test_view_of_an_experiment_links_every_trial_to_its_recording(fce_root, tmp_path, which):
    root, overrides = fce_root
    target = {"metrics": root / "metrics" / "fce" / f"{HYPOTHESIS}.json",
              "processed": root / "processed" / "fce" / HYPOTHESIS,
              "raw": root / "raw" / "fce" / HYPOTHESIS}[which]
    out = tmp_path / "v"
    assert main(["view", str(target), "--out", str(out), *_o(overrides)]) == 0
    page = (out / "index.html").read_text(encoding="utf-8")
    trials = pd.read_parquet(root / "processed" / "fce" / HYPOTHESIS / "trials.parquet")
    assert len(trials) == 2 * TRIALS
    m = json.loads((root / "metrics" / "fce" / f"{HYPOTHESIS}.json").read_text())
    assert m["verdict"] in page and m["test"]["test"] in page
    for arm in m["arms"]:
        assert f"<td>{arm}</td>" in page
    for tid in trials["trial_id"]:
        assert f'href="trials/{tid}.html"' in page
        trial = (out / "trials" / f"{tid}.html").read_text(encoding="utf-8")
        assert "FCE trial" in trial and 'href="../index.html"' in trial


def test_view_of_every_experiment_indexes_them(fce_root, tmp_path):
    root, overrides = fce_root
    out = tmp_path / "v"
    assert main(["view", str(root / "metrics" / "fce"), "--out", str(out), *_o(overrides)]) == 0
    index = (out / "index.html").read_text(encoding="utf-8")
    m = json.loads((root / "metrics" / "fce" / f"{HYPOTHESIS}.json").read_text())
    assert f'href="{HYPOTHESIS}/index.html"' in index and f"<b>{m['verdict']}</b>" in index
    assert (out / HYPOTHESIS / "index.html").exists()
    assert len(list((out / HYPOTHESIS / "trials").glob("*.html"))) == 2 * TRIALS


def test_view_of_one_trial_shows_its_row_of_the_trial_table(fce_root, tmp_path):
    root, overrides = fce_root
    trials = pd.read_parquet(root / "processed" / "fce" / HYPOTHESIS / "trials.parquet")
    tid = str(trials["trial_id"].iloc[-1])
    out = tmp_path / "v"
    assert main(["view", str(root / "raw" / "fce" / HYPOTHESIS / tid), "--out", str(out),
                 *_o(overrides)]) == 0
    page = (out / f"{tid}.html").read_text(encoding="utf-8")
    row = trials.iloc[-1]
    assert "FCE trial" in page and f"<td>{row['arm']}</td>" in page
    assert f"<td>{row['slope_ratio']:.4g}</td>" in page
    # the same inputs, the same bytes
    assert main(["view", str(root / "raw" / "fce" / HYPOTHESIS / tid), "--out",
                 str(tmp_path / "again"), *_o(overrides)]) == 0
    assert (tmp_path / "again" / f"{tid}.html").read_bytes() == page.encode()


def test_view_of_a_run_directory(fce_root, tmp_path, models_dir):
    from conftest import default_config
    from toothpbd.pipeline.reproduce import reproduce

    run = tmp_path / "run"
    reproduce(default_config(f"hypothesis={HYPOTHESIS}", "hypothesis.trials=5",
                             "execution.n_jobs=1", f"fce.out_dir={run}",
                             f"paths.models_dir={models_dir}"))
    assert main(["view", str(run), "--out", str(tmp_path / "v")]) == 0
    page = (tmp_path / "v" / "index.html").read_text(encoding="utf-8")
    assert page.count('href="trials/') == 2 * 5


def test_the_html_report_has_the_text_of_fce_md_and_its_figures(fce_root):
    root, _ = fce_root
    md = (root / "reports" / "fce.md").read_text(encoding="utf-8")
    html = (root / "reports" / "fce.html").read_text(encoding="utf-8")
    # the same text: every paragraph and table of fce.md, rendered
    for block in re.findall(r"<(?:td|li|h[1-3])>(.*?)</", markdown_html(md)):
        assert block in html
    # every static figure embedded as PNG data, the rates figure interactive
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert "figures/fce_rates.png" in figures and len(figures) >= 2
    assert html.count('src="data:image/png;base64,') == len(figures) - 1
    assert '"panel:rates_all"' in html and f'"hypothesis:{HYPOTHESIS}"' in html
    # nothing is read from beside the page
    assert not re.search(r'<img src="(?!data:)', html)


def test_the_html_report_is_the_same_bytes_when_made_again(fce_root, tmp_path):
    from conftest import default_config
    from toothpbd.pipeline.report import report

    root, overrides = fce_root
    report(default_config(*overrides, f"report.out_dir={tmp_path / 'again'}"))
    for name in ("fce.md", "fce.html"):
        assert (tmp_path / "again" / name).read_bytes() == (root / "reports" / name).read_bytes()
