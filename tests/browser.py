"""Headless Debian chromium, driven by Playwright, for the viewer's browser tests.

Playwright is pointed at the system chromium (``/usr/bin/chromium``, Debian's
``chromium`` package; ``.ci/run`` installs it); no browser is downloaded. Every
page is opened from a ``file://`` URL in a fresh profile with the network off,
and any request other than the page itself is recorded (a self-contained page
makes none).
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image
from playwright.sync_api import Page, sync_playwright

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]

#: JavaScript: every canvas in the page, inside Bokeh's shadow roots too, and whether it
#: has pixels that are neither transparent nor the background
CANVAS_JS = """() => {
  const out = [];
  const walk = (root) => root.querySelectorAll("*").forEach((e) => {
    if (e.tagName === "CANVAS" && e.width > 0 && e.height > 0) {
      const ctx = e.getContext("2d");
      let inked = 0;
      if (ctx) {
        const d = ctx.getImageData(0, 0, e.width, e.height).data;
        for (let i = 0; i < d.length; i += 4 * 7) {
          if (d[i + 3] > 0 && (d[i] < 235 || d[i + 1] < 235 || d[i + 2] < 235)) inked++;
        }
      }
      out.push({w: e.width, h: e.height, inked: inked});
    }
    if (e.shadowRoot) walk(e.shadowRoot);
  });
  walk(document);
  return out;
}"""

READY_JS = """() => window.Bokeh !== undefined && Bokeh.documents.length > 0
  && Bokeh.documents.every((d) => d.is_idle)"""


def chromium_path() -> str:
    """The system chromium; an error (not a skip) when it is missing."""
    path = os.environ.get("TOOTHPBD_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
    if not Path(path).exists():
        raise RuntimeError("the browser tests need Debian's chromium (apt-get install chromium "
                           "chromium-driver; .ci/run installs it)")
    return path


@dataclass
class Loaded:
    """A page opened in the browser, with what it said while loading."""

    page: Page
    errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    seconds: float = 0.0


@contextlib.contextmanager
def browser(width: int = 1400, height: int = 1000) -> Iterator:
    """A headless chromium context with a fresh profile and the network off."""
    with sync_playwright() as pw, tempfile.TemporaryDirectory() as profile:
        ctx = pw.chromium.launch_persistent_context(
            profile, executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS,
            offline=True, viewport={"width": width, "height": height})
        try:
            yield ctx
        finally:
            ctx.close()


def open_page(ctx, path: Path, timeout_ms: float = 30000) -> Loaded:
    """Open ``path`` and wait until every Bokeh document is idle (rendered)."""
    page = ctx.new_page()
    url = path.resolve().as_uri()
    out = Loaded(page)
    page.on("console", lambda m: out.errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: out.errors.append(str(e)))

    def route(r):
        if r.request.url != url and not r.request.url.startswith("data:"):
            out.requests.append(r.request.url)
            return r.abort()
        return r.continue_()

    page.route("**/*", route)
    start = time.perf_counter()
    page.goto(url)
    page.wait_for_function(READY_JS, timeout=timeout_ms)
    out.seconds = time.perf_counter() - start
    return out


def canvases(page: Page) -> list[dict]:
    return page.evaluate(CANVAS_JS)


def model(page: Page, name: str, attr: str):
    """An attribute of the Bokeh model called ``name`` (first document that has it)."""
    return page.evaluate(
        """([name, attr]) => { for (const d of Bokeh.documents) {
             const m = d.get_model_by_name(name);
             if (m) { let v = m; for (const a of attr.split(".")) v = v[a];
               return (v && v.constructor === Object) ? JSON.parse(JSON.stringify(v,
                 (k, x) => ArrayBuffer.isView(x) ? Array.from(x) : x)) : v; } }
             return null; }""", [name, attr])


def panel_names(page: Page) -> list[str]:
    """Names of the plots on the page that the viewer calls panels (``panel:…``)."""
    return page.evaluate("""() => { const out = [];
      for (const d of Bokeh.documents) for (const m of d.all_models)
        if (m.name && m.name.startsWith("panel:")) out.push(m.name);
      return out.sort(); }""")


_VIEW_JS = """(name) => { for (const d of Bokeh.documents) { const m = d.get_model_by_name(name);
  if (!m) continue;
  const found = [];
  const visit = (view) => { if (view.model === m) found.push(view);
    if (view.child_views) for (const c of view.child_views) visit(c); };
  for (const root of Object.values(Bokeh.index)) visit(root);
  if (found.length) return found[0]; } return null; }"""


def box(page: Page, name: str, scroll: bool = False) -> dict:
    """Bounding box of the Bokeh plot called ``name``: in page pixels, or (``scroll``)
    in viewport pixels after scrolling it into view."""
    b = page.evaluate(
        f"""([name, scroll]) => {{ const view = ({_VIEW_JS})(name); if (!view) return null;
             if (scroll) view.el.scrollIntoView({{block: "center"}});
             const r = view.el.getBoundingClientRect();
             const dx = scroll ? 0 : window.scrollX, dy = scroll ? 0 : window.scrollY;
             return {{x: r.x + dx, y: r.y + dy, width: r.width, height: r.height}}; }}""",
        [name, scroll])
    if b is None:
        raise AssertionError(f"no rendered plot named {name!r}")
    return b


def hover(page: Page, name: str, fx: float, fy: float = 0.5) -> None:
    """Move the mouse to the fraction (``fx``, ``fy``) of the plot called ``name``."""
    b = box(page, name, scroll=True)
    page.mouse.move(b["x"] + 1, b["y"] + 1)
    page.mouse.move(b["x"] + b["width"] * fx, b["y"] + b["height"] * fy, steps=4)
    page.wait_for_timeout(200)


def screenshot(page: Page, clip: dict | None = None) -> np.ndarray:
    """A screenshot as an RGB array (the full page, or ``clip`` in page pixels)."""
    kwargs = {"full_page": True} if clip is None else {"clip": clip, "full_page": True}
    png = page.screenshot(**kwargs)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def is_blank(image: np.ndarray) -> bool:
    """True if the image is one flat colour (nothing drawn)."""
    return bool(image.reshape(-1, 3).std(axis=0).max() < 1.0)


_SET_DATA_VISIBLE_JS = """([name, on]) => { for (const d of Bokeh.documents) {
  const m = d.get_model_by_name(name);
  if (m) for (const r of m.renderers) if ("data_source" in r) r.visible = on; } }"""


def data_ink(page: Page, name: str) -> int:
    """Pixels of the plot called ``name`` that its data draws: those that change when
    every renderer with a data source is hidden (axes, grid, title and toolbar stay)."""
    clip = box(page, name)
    with_data = screenshot(page, clip)
    page.evaluate(_SET_DATA_VISIBLE_JS, [name, False])
    page.wait_for_timeout(250)
    without = screenshot(page, clip)
    page.evaluate(_SET_DATA_VISIBLE_JS, [name, True])
    page.wait_for_timeout(250)
    diff = np.abs(with_data.astype(int) - without.astype(int)).sum(axis=2)
    return int((diff > 30).sum())
