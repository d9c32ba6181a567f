"""The viewer's pages in a real browser: headless Debian chromium (driven by Playwright).

Each kind of page — a demonstration, a dataset index, an experiment, one FCE
trial, the HTML report — is opened offline from a file and must load without a
console error or a network request, draw every panel and not be blank. On a
demonstration's page, hovering one panel moves the cursor on all the others
and the point on the contour, hovering the contour moves the time cursor, and
zooming one time panel zooms all. Without chromium these tests fail (they do not
skip): ``.ci/run`` installs it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import browser as b
from toothpbd.cli import main
from viewer_pages import HYPOTHESIS, fce_with_report, rig_dataset

TIME_PANELS = ("position", "orientation", "force", "torque", "angle", "tooth_torque",
               "tooth_force")


def _o(overrides: list[str]) -> list[str]:
    return [x for o in overrides for x in ("-o", o)]


@pytest.fixture(scope="module")
def pages(tmp_path_factory, models_dir) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("pages")
    dataset = rig_dataset(tmp_path_factory)
    assert main(["view", str(dataset), "--out", str(root / "ds")]) == 0
    fce, overrides = fce_with_report(tmp_path_factory, models_dir)
    metrics = fce / "metrics" / "fce" / f"{HYPOTHESIS}.json"
    assert main(["view", str(metrics), "--out", str(root / "exp"), *_o(overrides)]) == 0
    trial = sorted((root / "exp" / "trials").glob("*.html"))[0]
    return {"demonstration": root / "ds" / "demos" / "plastic_00.html",
            "dataset": root / "ds" / "index.html", "experiment": root / "exp" / "index.html",
            "trial": trial, "report": fce / "reports" / "fce.html"}


@pytest.fixture(scope="module")
def ctx():
    with b.browser() as c:
        yield c


EXPECTED_PANELS = {
    "demonstration": {f"panel:{p}" for p in (*TIME_PANELS, "contour")},
    "trial": {f"panel:{p}" for p in (*TIME_PANELS, "contour")},
    "dataset": {"panel:overview"},
    "experiment": {"panel:rates", "panel:trials"},
    "report": {"panel:rates_all", f"panel:{HYPOTHESIS}:trials"},
}


@pytest.mark.parametrize("kind", list(EXPECTED_PANELS))
def test_page_loads_offline_and_draws_every_panel(ctx, pages, kind):
    loaded = b.open_page(ctx, pages[kind])
    page = loaded.page
    assert loaded.errors == []
    assert loaded.requests == []   # self-contained: nothing fetched, the network is off
    names = b.panel_names(page)
    assert EXPECTED_PANELS[kind] <= set(names), names
    for name in names:
        assert not b.is_blank(b.screenshot(page, b.box(page, name))), name
        assert b.data_ink(page, name) > 20, f"{name}: its data draws nothing"
    inked = [c for c in b.canvases(page) if c["inked"] > 50]
    assert len(inked) >= len(names)
    assert not b.is_blank(b.screenshot(page))
    page.close()


@pytest.fixture(scope="module")
def demo(ctx, pages):
    loaded = b.open_page(ctx, pages["demonstration"])
    assert loaded.errors == []
    yield loaded.page
    loaded.page.close()


def _cursor(page) -> dict[str, float | None]:
    return {p: b.model(page, f"cursor:{p}", "location") for p in TIME_PANELS}


def test_hover_on_one_panel_moves_the_cursor_on_all_others(demo):
    page = demo
    assert set(_cursor(page).values()) == {None}
    force = b.box(page, "panel:force")
    before = b.screenshot(page, force)
    b.hover(page, "panel:angle", 0.3)
    first = _cursor(page)
    assert len(set(first.values())) == 1 and None not in first.values()
    t = first["angle"]
    lo, hi = b.model(page, "panel:angle", "x_range.start"), b.model(page, "panel:angle",
                                                                    "x_range.end")
    assert lo < t < hi and abs((t - lo) / (hi - lo) - 0.3) < 0.1
    # the dots: green on the panel under the mouse, red on every other, at the same time
    for p in TIME_PANELS:
        dots = b.model(page, f"dots:{p}", "data")
        assert dots["x"] and np.allclose(dots["x"], dots["x"][0])
        assert abs(dots["x"][0] - t) < 0.5
        assert set(dots["colour"]) == {"#00c000" if p == "angle" else "#e00000"}
    # each panel shows its dots' values (App A: in the title; here in the corner)
    for p, labels in (("position", ("x ", "y ", "z ")), ("angle", ("θ ",)),
                      ("tooth_force", ("F_z ", "F_y "))):
        text = b.model(page, f"values:{p}", "text")
        assert all(label in text for label in labels), text
    contour = b.model(page, "dots:contour", "data")
    assert len(contour["x"]) == 1 and contour["colour"] == ["#e00000"]
    angle_dot = b.model(page, "dots:angle", "data")
    assert np.isclose(contour["x"][0], angle_dot["y"][0])   # the same sample's θ
    assert "t = " in page.evaluate("() => document.getElementById('readout').textContent")
    after = b.screenshot(page, b.box(page, "panel:force"))
    assert before.shape != after.shape or np.abs(before.astype(int) - after).sum() > 0
    b.hover(page, "panel:position", 0.7)
    second = _cursor(page)
    assert len(set(second.values())) == 1 and second["force"] > t


def test_hover_on_the_contour_moves_the_time_cursor(demo):
    page = demo
    b.hover(page, "panel:angle", 0.5)
    t0 = _cursor(page)["angle"]
    b.hover(page, "panel:contour", 0.9, 0.1)
    moved = _cursor(page)
    assert len(set(moved.values())) == 1 and moved["angle"] != t0
    assert b.model(page, "dots:contour", "data")["colour"] == ["#00c000"]


def test_zooming_one_time_panel_zooms_all(demo):
    page = demo
    ranges = {p: (b.model(page, f"panel:{p}", "x_range.start"),
                  b.model(page, f"panel:{p}", "x_range.end")) for p in TIME_PANELS}
    b.hover(page, "panel:position", 0.5)
    page.mouse.wheel(0, -400)
    page.wait_for_timeout(400)
    zoomed = {p: (b.model(page, f"panel:{p}", "x_range.start"),
                  b.model(page, f"panel:{p}", "x_range.end")) for p in TIME_PANELS}
    width = {p: r[1] - r[0] for p, r in zoomed.items()}
    assert width["position"] < 0.95 * (ranges["position"][1] - ranges["position"][0])
    assert len(set(zoomed.values())) == 1


def test_the_key_hides_and_shows_a_layer_of_marks(demo):
    page = demo
    count = page.evaluate("""() => Bokeh.documents[0].get_model_by_name("marks:lines")
                             .data.layer.filter((l) => l === "truth_primitive").length""")
    assert count > 0
    box = page.locator("input[data-layer='truth_primitive']")
    box.uncheck()
    hidden = page.evaluate("""() => Bokeh.documents[0].get_model_by_name("marks:lines")
                              .data.layer.filter((l) => l === "truth_primitive").length""")
    box.check()
    shown = page.evaluate("""() => Bokeh.documents[0].get_model_by_name("marks:lines")
                             .data.layer.filter((l) => l === "truth_primitive").length""")
    assert hidden == 0 and shown == count
