"""``reports/fce.html``: the FCE report as one self-contained HTML page.

The text is ``fce.md`` itself, rendered from Markdown (markdown-it-py, CommonMark
with tables), so the two never disagree. The static figures are embedded as PNG
data; the rates figure is replaced by an interactive one (hover for k/n and the
Wilson interval), and each hypothesis's section gets interactive figures: the
criterion's measure per trial, and per arm the F_y and F_z of the first kept trial
over time (hover for values; zooming one arm zooms the others) beside its
F_y–angle contour.
"""

from __future__ import annotations

import base64
import re
from pathlib import Path

from bokeh.layouts import column, gridplot
from bokeh.models import ColumnDataSource, CrosshairTool, HoverTool, Range1d, Span
from bokeh.plotting import figure
from markdown_it import MarkdownIt

from toothpbd.reporting.decimate import minmax_indices
from toothpbd.reporting.indexes import (
    measure_to_plot,
    rates_all_figure,
    rates_figure,
    trials_figure,
)
from toothpbd.reporting.page import esc, render_page, write_page

RATES_FIGURE = "fce_rates.png"
_IMG = re.compile(r'<img src="([^"]+)" alt="([^"]*)" />')


def markdown_html(text: str) -> str:
    """``text`` (CommonMark with tables) as HTML; raw HTML in it is escaped."""
    return MarkdownIt("commonmark", {"html": False}).enable("table").render(text)


def _forces_panel(name: str, r: dict, max_points: int):
    """Per arm: F_y and F_z of the first kept trial over time, and its F_y–angle contour."""
    s = r["samples"]
    if not len(s):
        return None
    arms = list(r["metrics"]["arms"])
    x_range = None
    cross = Span(dimension="height", line_color="#555555", line_dash="dashed")
    rows = []
    for arm in arms:
        a = s[s["arm"] == arm]
        if not len(a):
            continue
        trial = a["demo_id"].iloc[0]
        a = a[a["demo_id"] == trial]
        t = a["t_s"].to_numpy() - a["t_s"].iloc[0]
        idx = minmax_indices(t, a[["fy_N", "fz_N", "ox_rad"]].to_numpy(), max_points)
        src = ColumnDataSource({"t": t[idx], "fy": a["fy_N"].to_numpy()[idx],
                                "fz": a["fz_N"].to_numpy()[idx],
                                "ox": a["ox_rad"].to_numpy()[idx]})
        if x_range is None:
            x_range = Range1d(float(t[0]), float(t[-1]))
        f = figure(width=620, height=220, x_range=x_range, tools="xpan,xwheel_zoom,reset,save",
                   title=f"{name} / {arm}: {trial}, F_y and F_z", name=f"panel:{name}:{arm}",
                   output_backend="canvas")
        f.line("t", "fz", source=src, line_color="#d62728", legend_label="F_z")
        f.line("t", "fy", source=src, line_color="#1f77b4", legend_label="F_y")
        f.add_tools(HoverTool(tooltips=[("t", "@t{0.00} s"), ("F_z", "@fz{0.0} N"),
                                        ("F_y", "@fy{0.0} N"), ("θ", "@ox{0.000} rad")],
                              mode="vline"), CrosshairTool(overlay=cross))
        f.xaxis.axis_label = "t [s] from the trial's first analysed sample"
        f.yaxis.axis_label = "N"
        f.legend.location = "top_left"
        f.legend.click_policy = "hide"
        c = figure(width=300, height=220, tools="pan,wheel_zoom,reset,save",
                   title="F_y–angle", name=f"panel:{name}:{arm}:contour",
                   output_backend="canvas")
        c.line("ox", "fy", source=src, line_color="#555555", line_width=0.8)
        c.add_tools(HoverTool(tooltips=[("t", "@t{0.00} s"), ("θ", "@ox{0.000} rad"),
                                        ("F_y", "@fy{0.0} N")]))
        c.xaxis.axis_label = "θ [rad]"
        c.yaxis.axis_label = "F_y [N]"
        rows.append([f, c])
    if not rows:
        return None
    return gridplot(rows, merge_tools=False)


def _hypothesis_figures(name: str, r: dict, max_points: int):
    trials = r["trials"]
    figs = []
    rates = rates_figure(r["metrics"])
    if rates is not None:
        rates.name = f"panel:{name}:rates"
        figs.append(rates)
    if len(trials):
        t = trials_figure(trials, measure_to_plot(r["metrics"], trials), {})
        t.name = f"panel:{name}:trials"
        figs.append(t)
    forces = _forces_panel(name, r, max_points)
    if forces is not None:
        figs.append(forces)
    return column(*figs, name=f"hypothesis:{name}") if figs else None


def report_page(results: dict, markdown: str, figures_dir: Path, max_points: int) -> str:
    """The HTML report: ``markdown`` (the text of ``fce.md``) with interactive figures.

    Parameters
    ----------
    results : dict
        :func:`toothpbd.reporting.report.load_results` of the reported hypotheses.
    markdown : str
        The text of ``fce.md``.
    figures_dir : path
        Where the PNG figures ``fce.md`` names are (embedded as data).
    max_points : int
        Display budget per trace (``viewer.max_points``).
    """
    body = markdown_html(markdown)

    def expand(html: str) -> list[tuple]:
        """``html`` with its figures embedded (the rates figure made interactive)."""
        out: list[tuple] = []
        pos = 0
        for m in _IMG.finditer(html):
            out.append(("html", html[pos:m.start()]))
            src, alt = m.group(1), m.group(2)
            if Path(src).name == RATES_FIGURE:   # a block inside the figures' paragraph
                out += [("html", "</p>"), ("bokeh", rates_all_figure(
                    {n: r["metrics"] for n, r in results.items()})), ("html", "<p>")]
            else:
                png = base64.b64encode((figures_dir / src).read_bytes()).decode("ascii")
                out.append(("html", f'<img src="data:image/png;base64,{png}" '
                                    f'alt="{esc(alt)}" title="{esc(src)}"><br>'))
            pos = m.end()
        out.append(("html", html[pos:]))
        return out

    # the interactive figures of each hypothesis follow its section, which ends at the
    # next heading of its level or above
    heads = sorted((i, n) for i, n in ((body.find(f"<h3>{esc(name)}</h3>"), name)
                                       for name in results) if i >= 0)
    bounds = sorted(m.start() for m in re.finditer(r"<h[1-3][ >]", body))
    parts: list[tuple] = []
    start = 0
    for i, name in heads:
        end = next((b for b in bounds if b > i), len(body))
        parts += expand(body[start:end])
        figs = _hypothesis_figures(name, results[name], max_points)
        if figs is not None:
            parts.append(("html", f'<p class="note">Interactive: {esc(name)} (hover for values; '
                                  "the F_y/F_z panels zoom together).</p>"))
            parts.append(("bokeh", figs))
        start = end
    parts += expand(body[start:])
    return render_page("Factor-Controlled Experiments — toothpbd", parts)


def write_report_html(results: dict, out_dir: Path, max_points: int) -> Path:
    """Write ``fce.html`` beside ``fce.md`` (and its figures) in ``out_dir``."""
    markdown = (out_dir / "fce.md").read_text(encoding="utf-8")
    return write_page(report_page(results, markdown, out_dir, max_points),
                      out_dir / "fce.html")

