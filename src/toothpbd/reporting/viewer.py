"""The Interactive Analysis viewer of one recording (thesis Ch 3 and App A).

One self-contained HTML page per demonstration or FCE trial: time-linked
panels of the handle pose (x, y, z and the KUKA A-B-C angles, robot frame), the
wrench (forces and torques, sensor frame), the tooth-frame angle θ, the torque
T_x at the rotation centre and the forces F_z, F_y, beside the torque–angle
contour. As in the tool of App A, every panel carries a dot that follows the
mouse: the dot of the panel under the mouse is green, the others are red and
move to the same time, and each panel shows its dots' values in its corner; the
contour shows the same time as a point, and moving over the contour moves the
time cursor to the nearest sample. Zooming or panning one time panel zooms all.

Marked on every time panel: the primitives (lingual / buccal), the change
points and cracks the analysis found, what trimming cut, every row a repair
filled, inserted or dropped, every pose row alignment dropped, every validation
problem with a time, and — where a truth sidecar exists — the rig's truth
(primitive starts, change points, cracks, events, the task's span). Each
stream is decimated for display only (:mod:`toothpbd.reporting.decimate`), and
the page says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from bokeh.layouts import gridplot, row
from bokeh.models import ColumnDataSource, CustomJS, Label, Range1d, Span, WheelZoomTool
from bokeh.plotting import figure

from toothpbd.data.recording import POSE_COLUMNS, WRENCH_COLUMNS
from toothpbd.reporting.decimate import minmax_indices
from toothpbd.reporting.demo_record import MARK_KINDS, DemoRecord, mark_counts, median_rate
from toothpbd.reporting.page import esc, fmt, render_page, table

TIME_WIDTH = 880
TIME_HEIGHT = 150
CONTOUR_SIZE = 430
TOOLS = "xpan,xwheel_zoom,xbox_zoom,reset,save"
CHANNEL_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c")
SIDE_COLOURS = {"lingual": "#9ecae1", "buccal": "#fdd0a2"}
CHANGEPOINT_COLOURS = {"movement": "#7b3294", "crack": "#e66101"}
OTHER_COLOURS = ("#008837", "#b2182b", "#2166ac", "#8c510a", "#01665e", "#762a83")


@dataclass(frozen=True)
class PanelSpec:
    """One time panel: which stream, which columns, how they are called."""

    name: str
    title: str
    unit: str
    stream: str
    columns: tuple[str, ...]
    labels: tuple[str, ...]
    colours: tuple[str, ...] = CHANNEL_COLOURS


PANELS = (
    PanelSpec("position", "handle position, robot frame", "m", "pose",
              POSE_COLUMNS[1:4], ("x", "y", "z")),
    PanelSpec("orientation", "handle orientation A-B-C, robot frame", "rad", "pose",
              POSE_COLUMNS[4:7], ("a", "b", "c")),
    PanelSpec("force", "force, sensor frame", "N", "wrench", WRENCH_COLUMNS[1:4],
              ("fx", "fy", "fz")),
    PanelSpec("torque", "torque, sensor frame", "Nm", "wrench", WRENCH_COLUMNS[4:7],
              ("tx", "ty", "tz")),
    PanelSpec("angle", "tooth-frame angle θ = O_x (+ lingual)", "rad", "processed",
              ("ox_rad",), ("θ",), ("#1f77b4",)),
    PanelSpec("tooth_torque", "torque T_x about the rotation centre", "Nm", "processed",
              ("tx_Nm",), ("T_x",), ("#9467bd",)),
    PanelSpec("tooth_force", "tooth-frame forces F_z, F_y", "N", "processed",
              ("fz_N", "fy_N"), ("F_z", "F_y"), ("#d62728", "#1f77b4")),
)


@dataclass(frozen=True)
class Layer:
    """A set of marks drawn on every time panel: vertical lines or spans."""

    key: str
    label: str
    colour: str
    shape: str            # "line" | "span"
    x0: np.ndarray
    x1: np.ndarray | None = None
    dash: str = "solid"
    alpha: float = 0.8
    hatch: str = " "


def _sorted_stream(df: pd.DataFrame | None, columns: tuple[str, ...], shift: float
                   ) -> pd.DataFrame | None:
    """The stream's time on the pose clock, rows with a time, in time order."""
    if df is None or "t_s" not in df:
        return None
    out = pd.DataFrame({"t": df["t_s"].to_numpy() - shift})
    for c in columns:
        out[c] = df[c].to_numpy() if c in df else np.full(len(df), np.nan)
    out = out[np.isfinite(out["t"].to_numpy())]
    return out.sort_values("t", kind="stable").reset_index(drop=True)


def _display_source(df: pd.DataFrame | None, columns: tuple[str, ...], max_points: int
                    ) -> tuple[ColumnDataSource, int, int]:
    """Decimated column source of a stream; also the sample counts before and after."""
    if df is None or not len(df):
        return ColumnDataSource({"t": np.zeros(0), **{c: np.zeros(0) for c in columns}}), 0, 0
    idx = minmax_indices(df["t"].to_numpy(), df[list(columns)].to_numpy(), max_points)
    data = {"t": df["t"].to_numpy()[idx]}
    for c in columns:
        data[c] = df[c].to_numpy()[idx]
    return ColumnDataSource(data), len(df), len(idx)


def _layers(r: DemoRecord) -> list[Layer]:
    """Every set of marks of the page, in the order of the key."""
    out: list[Layer] = []
    p = r.processed
    if p is not None and len(p.primitives):
        for side in ("lingual", "buccal"):
            prim = p.primitives[p.primitives["side"] == side]
            out.append(Layer(f"primitive_{side}", f"primitive, {side}", SIDE_COLOURS[side],
                             "span", prim["t_start_s"].to_numpy(), prim["t_end_s"].to_numpy(),
                             alpha=0.35))
    if p is not None and len(p.changepoints):
        cp = p.changepoints
        methods = sorted(cp["method"].astype(str).unique()) if "method" in cp else [""]
        dashes = ("solid", "dashdot", "dotted", "dashed")
        others = iter(OTHER_COLOURS)
        for kind in sorted(cp["kind"].astype(str).unique()):
            colour = CHANGEPOINT_COLOURS.get(kind) or next(others, "#444444")
            for j, method in enumerate(methods):
                g = cp[(cp["kind"] == kind)
                       & ((cp["method"].astype(str) == method) if method else True)]
                if not len(g):
                    continue
                name = kind + (f", {method}" if method else "")
                label = f"{'crack' if kind == 'crack' else 'change point: ' + name} (found)"
                out.append(Layer(f"changepoint_{kind}_{method}".rstrip("_"), label,
                                 colour, "line",
                                 g["t_s"].to_numpy(dtype=float), dash=dashes[j % 4],
                                 alpha=0.9))
    m = r.marks
    qc_style = {"problem": ("#c51b7d", "solid"), "duplicate_dropped": ("#d73027", "dotted"),
                "value_filled": ("#4575b4", "dotted"), "row_inserted": ("#4575b4", "dashed"),
                "dropped_outside_overlap": ("#d73027", "dashed"),
                "dropped_in_wrench_gap": ("#d73027", "solid")}
    for kind, (colour, dash) in qc_style.items():
        sel = m[(m["kind"] == kind) & np.isfinite(m["t_s"].to_numpy(dtype=float))]
        if len(sel):
            out.append(Layer(f"qc_{kind}", MARK_KINDS[kind], colour, "line",
                             sel["t_s"].to_numpy(dtype=float), dash=dash, alpha=0.6))
    trim = m[m["kind"] == "trimmed"]
    if len(trim):
        out.append(Layer("trimmed", MARK_KINDS["trimmed"], "#969696", "span",
                         trim["t_s"].to_numpy(dtype=float), trim["t_end_s"].to_numpy(dtype=float),
                         alpha=0.25, hatch="/"))
    out += _truth_layers(r.truth)
    return out


def _truth_layers(truth: dict | None) -> list[Layer]:
    if not truth:
        return []
    out = []
    prims = truth.get("primitives") or []
    if prims:
        out.append(Layer("truth_primitive", "truth: primitive start", "#000000", "line",
                         np.array([q["t_start_s"] for q in prims], dtype=float),
                         dash="dashed", alpha=0.5))
        cps = [q["change_point_s"] for q in prims if q.get("change_point_s") is not None]
        if cps:
            out.append(Layer("truth_changepoint", "truth: change point (slow-down onset)",
                             "#7b3294", "line", np.array(cps, dtype=float), dash="dashed"))
    events = truth.get("events") or {}
    if events.get("crack"):
        out.append(Layer("truth_crack", "truth: crack", "#e66101", "line",
                         np.array([e["t_s"] for e in events["crack"]], dtype=float),
                         dash="dashed"))
    other = [e["t_s"] for k, v in sorted(events.items()) if k != "crack" for e in v]
    if other:
        out.append(Layer("truth_event", "truth: event (" + ", ".join(
            sorted(k for k, v in events.items() if k != "crack" and v)) + ")",
            "#1a9850", "line", np.array(other, dtype=float), dash="dotdash"))
    demo = truth.get("demonstrator") or {}
    if "rock_start_s" in demo:
        out.append(Layer("truth_task", "truth: task start / end (rocking)", "#000000", "line",
                         np.array([demo["rock_start_s"], demo["rock_end_s"]], dtype=float),
                         dash="dotted", alpha=0.9))
    return out


def _event_table(truth: dict) -> list[tuple]:
    rows = []
    for kind, events in sorted((truth.get("events") or {}).items()):
        for e in events:
            rows.append((kind, e.get("t_s"), e.get("side"), e.get("value")))
    return rows


CURSOR_JS = """
const N = figs.length;
function nearest(t, x) {
  let lo = 0, hi = t.length - 1;
  if (hi < 0) return -1;
  if (x <= t[0]) return 0;
  if (x >= t[hi]) return hi;
  while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (t[mid] < x) lo = mid; else hi = mid; }
  return (x - t[lo] <= t[hi] - x) ? lo : hi;
}
function show(v) { return (v === null || v === undefined || Number.isNaN(v)) ? "–" :
  (Math.abs(v) >= 1000 || (Math.abs(v) < 0.01 && v !== 0) ? v.toExponential(3) : v.toFixed(4)); }
let t = cb_obj.x;
let ci = -1;
const c = contour_src.data;
if (active === N) {
  const xs = c.ox_rad, ys = c.tx_Nm;
  const sx = Math.max(contour.x_range.end - contour.x_range.start, 1e-12);
  const sy = Math.max(contour.y_range.end - contour.y_range.start, 1e-12);
  let best = Infinity;
  for (let i = 0; i < xs.length; i++) {
    const d = ((xs[i] - cb_obj.x) / sx) ** 2 + ((ys[i] - cb_obj.y) / sy) ** 2;
    if (d < best) { best = d; ci = i; }
  }
  if (ci < 0) return;
  t = c.t[ci];
}
const readout = [`t = ${t.toFixed(3)} s`];
for (let k = 0; k < N; k++) {
  spans[k].location = t;
  const d = srcs[k].data;
  const i = nearest(d.t, t);
  const colour = k === active ? "#00c000" : "#e00000";
  if (i < 0) { dots[k].data = {x: [], y: [], colour: []}; continue; }
  const x = [], y = [], col = [], parts = [];
  for (let j = 0; j < cols[k].length; j++) {
    const v = d[cols[k][j]][i];
    x.push(d.t[i]); y.push(v); col.push(colour);
    parts.push(`${labels[k][j]} ${show(v)}`);
  }
  dots[k].data = {x: x, y: y, colour: col};
  values[k].x = figs[k].x_range.start;
  values[k].y = figs[k].y_range.end;
  values[k].text = parts.join(", ");
  readout.push(`${names[k]}: ${parts.join(" ")}`);
}
if (ci < 0) ci = nearest(c.t, t);
if (ci >= 0) {
  contour_dot.data = {x: [c.ox_rad[ci]], y: [c.tx_Nm[ci]],
                      colour: [active === N ? "#00c000" : "#e00000"]};
  contour_value.x = contour.x_range.start;
  contour_value.y = contour.y_range.end;
  contour_value.text = `θ ${show(c.ox_rad[ci])} rad, T_x ${show(c.tx_Nm[ci])} Nm`;
}
const p = prims.data;
for (let i = 0; i < p.x0.length; i++) {
  if (t >= p.x0[i] && t <= p.x1[i]) { readout.push(`primitive ${p.index[i]} (${p.side[i]})`); }
}
const el = document.getElementById("readout");
if (el) el.textContent = readout.join("  |  ");
"""

PAGE_JS = """
const toothpbdHidden = new Set();
function toothpbdLayer(key, on) {
  if (on) toothpbdHidden.delete(key); else toothpbdHidden.add(key);
  for (const doc of Bokeh.documents) {
    for (const kind of ["lines", "strips"]) {
      const all = doc.get_model_by_name("marks:" + kind + "_all");
      const shown = doc.get_model_by_name("marks:" + kind);
      if (!all || !shown) continue;
      const keep = all.data.layer.map((l) => !toothpbdHidden.has(l));
      const data = {};
      for (const [name, column] of Object.entries(all.data)) {
        data[name] = Array.from(column).filter((_, i) => keep[i]);
      }
      shown.data = data;
    }
  }
}
"""


def demo_layout(r: DemoRecord, max_points: int):
    """The Bokeh layout of one recording's page and the display counts per stream.

    Returns
    -------
    layout : bokeh layout
    shown : dict
        Per stream (``pose``, ``wrench``, ``processed``): samples in the recording
        and samples displayed.
    layers : list of Layer
    """
    p = r.processed
    proc_cols = ("ox_rad", "tx_Nm", "fz_N", "fy_N")
    streams = {
        "pose": _sorted_stream(r.pose, POSE_COLUMNS[1:], 0.0),
        "wrench": _sorted_stream(r.wrench, WRENCH_COLUMNS[1:], r.clock_offset_s),
        "processed": None if p is None else _sorted_stream(
            p.samples, proc_cols, 0.0),
    }
    columns = {"pose": POSE_COLUMNS[1:], "wrench": WRENCH_COLUMNS[1:], "processed": proc_cols}
    sources, shown = {}, {}
    for name, df in streams.items():
        sources[name], n_all, n_shown = _display_source(df, columns[name], max_points)
        shown[name] = (n_all, n_shown)
    times = np.concatenate([s.data["t"] for s in sources.values()])
    lo, hi = (float(times.min()), float(times.max())) if len(times) else (0.0, 1.0)
    pad = max(hi - lo, 1e-6) * 0.01
    x_range = Range1d(lo - pad, hi + pad, bounds=(lo - 10 * pad, hi + 10 * pad))
    layers = _layers(r)
    marks = _mark_sources(layers)
    lines, strips = (ColumnDataSource(dict(m.data), name=f"marks:{k}")
                     for k, m in (("lines", marks[0]), ("strips", marks[1])))

    figs, spans, dots, srcs, values = [], [], [], [], []
    for k, spec in enumerate(PANELS):
        f = figure(width=TIME_WIDTH, height=TIME_HEIGHT, x_range=x_range, tools=TOOLS,
                   title=f"{spec.title} [{spec.unit}]", name=f"panel:{spec.name}",
                   output_backend="canvas")
        f.toolbar.active_scroll = f.select_one({"type": WheelZoomTool})
        f.title.text_font_size = "11px"
        f.yaxis.axis_label = spec.unit
        f.min_border_left = 60
        if k < len(PANELS) - 1:
            f.xaxis.major_label_text_font_size = "0px"
        else:
            f.xaxis.axis_label = "t [s] (pose clock)"
        f.vstrip("x0", "x1", source=strips, fill_color="colour", fill_alpha="alpha",
                 line_alpha=0, hatch_pattern="hatch", hatch_color="colour", hatch_alpha=0.5)
        f.vspan("x0", source=lines, line_color="colour", line_alpha="alpha", line_dash="dash",
                line_width=1)
        src = sources[spec.stream]
        for col, label, colour in zip(spec.columns, spec.labels, spec.colours, strict=True):
            f.line("t", col, source=src, line_color=colour, line_width=1.0, legend_label=label)
        f.legend.location = "top_right"
        f.legend.orientation = "horizontal"
        f.legend.label_text_font_size = "9px"
        f.legend.padding = 2
        f.legend.background_fill_alpha = 0.6
        f.legend.click_policy = "hide"
        # cursor and dots on the overlay level: moving them repaints only that layer
        span = Span(location=None, dimension="height", line_color="#e00000", line_width=1,
                    level="overlay",
                    name=f"cursor:{spec.name}")
        f.add_layout(span)
        value = _value_label(f"values:{spec.name}")
        f.add_layout(value)
        values.append(value)
        dot = ColumnDataSource({"x": [], "y": [], "colour": []}, name=f"dots:{spec.name}")
        f.scatter("x", "y", source=dot, size=7, fill_color="colour", line_color="#ffffff",
                  level="overlay")
        figs.append(f)
        spans.append(span)
        dots.append(dot)
        srcs.append(src)

    proc = sources["processed"]
    contour = figure(width=CONTOUR_SIZE, height=CONTOUR_SIZE, tools="pan,wheel_zoom,box_zoom,"
                     "reset,save", title="contour T_x–θ", name="panel:contour",
                     output_backend="canvas")
    contour.title.text_font_size = "11px"
    contour.xaxis.axis_label = "θ [rad] (+ lingual)"
    contour.yaxis.axis_label = "T_x [Nm]"
    contour.multi_line("xs", "ys", source=_contour_segments(r, proc), line_color="colour",
                       line_width=1.0)
    contour_dot = ColumnDataSource({"x": [], "y": [], "colour": []}, name="dots:contour")
    contour_value = _value_label("values:contour")
    contour.add_layout(contour_value)
    contour.scatter("x", "y", source=contour_dot, size=10, fill_color="colour", level="overlay",
                    line_color="#ffffff")
    prim_src = ColumnDataSource(_primitive_columns(r))
    args = {"figs": figs, "spans": spans, "dots": dots, "srcs": srcs,
            "cols": [list(s.columns) for s in PANELS], "labels": [list(s.labels) for s in PANELS],
            "names": [s.name for s in PANELS], "contour": contour, "contour_src": proc,
            "contour_dot": contour_dot, "prims": prim_src, "marks_all": list(marks),
            "values": values, "contour_value": contour_value}
    grid = gridplot([[f] for f in figs], merge_tools=True, toolbar_location="right")
    for k, f in enumerate([*figs, contour]):
        f.js_on_event("mousemove", CustomJS(args={**args, "active": k}, code=CURSOR_JS))
    return row(grid, contour, name="viewer"), shown, layers


def _value_label(name: str) -> Label:
    """The values at the cursor, in the panel's top left corner (App A: "the title of
    each subplot is displaying the value of its own dot"); drawn on the overlay level,
    so updating it repaints no signal and changes no layout."""
    return Label(x=0.0, y=0.0, text="", name=name, level="overlay", x_offset=4, y_offset=-3,
                 text_font_size="10px", text_baseline="top", text_color="#a00000",
                 background_fill_color="#ffffff", background_fill_alpha=0.8)


def _mark_sources(layers: list[Layer]) -> tuple[ColumnDataSource, ColumnDataSource]:
    """Every mark in two tables (lines, spans), with the layer each belongs to.

    These are the full sets (named ``marks:lines_all``, ``marks:strips_all``); the
    panels draw copies that the page's key filters by layer.
    """
    lines = {"x0": [], "colour": [], "alpha": [], "dash": [], "layer": []}
    strips = {"x0": [], "x1": [], "colour": [], "alpha": [], "hatch": [], "layer": []}
    for layer in layers:
        n = len(layer.x0)
        target = strips if layer.shape == "span" else lines
        target["x0"] += [float(x) for x in layer.x0]
        if layer.shape == "span":
            target["x1"] += [float(x) for x in layer.x1]
            target["hatch"] += [layer.hatch] * n
        else:
            target["dash"] += [layer.dash] * n
        target["colour"] += [layer.colour] * n
        target["alpha"] += [layer.alpha] * n
        target["layer"] += [layer.key] * n
    return (ColumnDataSource(lines, name="marks:lines_all"),
            ColumnDataSource(strips, name="marks:strips_all"))


def _primitive_columns(r: DemoRecord) -> dict:
    p = r.processed
    if p is None or not len(p.primitives):
        return {"x0": [], "x1": [], "index": [], "side": []}
    q = p.primitives
    return {"x0": q["t_start_s"].to_numpy(), "x1": q["t_end_s"].to_numpy(),
            "index": q["index"].to_numpy(), "side": q["side"].astype(str).tolist()}


def _contour_segments(r: DemoRecord, proc: ColumnDataSource) -> ColumnDataSource:
    """The displayed contour, one line per primitive, coloured by side."""
    p = r.processed
    t = proc.data["t"]
    xs, ys, colours = [], [], []
    if p is not None and len(t):
        side_at = np.full(len(t), "", dtype=object)
        index_at = np.full(len(t), -1)
        for q in p.primitives.itertuples():
            m = (t >= q.t_start_s) & (t <= q.t_end_s)
            side_at[m] = q.side
            index_at[m] = q.index
        cuts = np.flatnonzero(np.diff(index_at)) + 1
        for seg in np.split(np.arange(len(t)), cuts):
            if not len(seg):
                continue
            xs.append(proc.data["ox_rad"][seg])
            ys.append(proc.data["tx_Nm"][seg])
            side = side_at[seg[0]]
            colours.append({"lingual": "#08519c", "buccal": "#d94801"}.get(side, "#999999"))
    return ColumnDataSource({"xs": xs, "ys": ys, "colour": colours})


def _key_html(layers: list[Layer]) -> str:
    items = []
    for layer in layers:
        if layer.shape == "span":
            style = f"background:{layer.colour};opacity:{max(layer.alpha, 0.4)}"
        else:
            border = {"solid": "solid", "dashed": "dashed", "dotted": "dotted",
                      "dotdash": "dashed", "dashdot": "dashed"}[layer.dash]
            style = f"border-top:2px {border} {layer.colour};height:0"
        items.append(f'<label><input type="checkbox" checked data-layer="{esc(layer.key)}" '
                     'onchange="toothpbdLayer(this.dataset.layer, this.checked)">'
                     f'<span class="sw" style="{style}"></span>{esc(layer.label)} '
                     f'({len(layer.x0)})</label>')
    return '<p class="key">' + " ".join(items) + "</p>" if items else ""


def header_html(r: DemoRecord, shown: dict, max_points: int, links: dict | None = None) -> str:
    """The page's text: what the recording is, its QC counts, problems and notes."""
    s = r.setup
    links = links or {}
    nav = " · ".join(f'<a href="{esc(href)}">{esc(text)}</a>' for text, href in links.items())
    parts = [f"<p>{nav}</p>" if nav else "",
             f"<h1>{esc(r.demo_id)} — {esc(r.kind)}</h1>"]
    meta = [("jaw", s.jaw if s else None), ("tooth", s.tooth if s else None),
            ("format", r.fmt), ("duration [s]", r.duration_s),
            ("pose rate [Hz] nominal / measured",
             f"{fmt(s.rates_hz.get('pose') if s else None)} / {fmt(median_rate(r.pose))}"),
            ("wrench rate [Hz] nominal / measured",
             f"{fmt(s.rates_hz.get('wrench') if s else None)} / {fmt(median_rate(r.wrench))}"),
            ("clock offset (wrench − pose) [s]", r.clock_offset_s),
            ("analysed signals", r.processed.source if r.processed else "none"),
            ("truth sidecar", "yes (rig truth overlaid)" if r.truth else "no")]
    parts.append(table(["", ""], meta))
    if r.info:
        parts.append("<h3>Trial</h3>")
        parts.append(table(["", ""], list(r.info.items())))
    c = r.counts
    reps = c.get("repairs", {})
    rows_read = c.get("rows_read", {})
    mc = mark_counts(r.marks)
    al = c.get("alignment", {})
    trim = c.get("trimmed_s", {})
    qc = [("rows read (pose / wrench)",
           f"{rows_read.get('pose', '–')} / {rows_read.get('wrench', '–')}"),
          ("duplicate rows dropped (pose / wrench)",
           " / ".join(str(reps.get(k, {}).get("duplicate_rows_dropped", "–"))
                      for k in ("pose", "wrench"))),
          ("values filled (pose / wrench)",
           " / ".join(str(reps.get(k, {}).get("values_filled", "–")) for k in ("pose", "wrench"))),
          ("rows inserted (pose / wrench)",
           " / ".join(str(reps.get(k, {}).get("rows_inserted", "–")) for k in ("pose", "wrench"))),
          ("pose rows dropped by alignment (outside overlap / in wrench gap)",
           f"{al.get('rows_dropped_outside_overlap', '–')} / "
           f"{al.get('rows_dropped_in_wrench_gap', '–')}"),
          ("trimmed [s] (start / end)", f"{fmt(trim.get('start'))} / {fmt(trim.get('end'))}"),
          ("validation problems", mc["problem"])]
    parts.append("<h3>Quality control</h3>")
    parts.append(table(["", ""], qc))
    if r.problems:
        items = "".join(
            f"<li>{esc(p.file)}{': column ' + esc(p.column) if p.column else ''}"
            f"{', row ' + str(p.row) if p.row is not None else ''}"
            f"{', t_s=' + fmt(p.t_s) if p.t_s is not None else ''}: {esc(p.message)} "
            f"[{esc(p.code)}]</li>" for p in r.problems)
        parts.append(f'<ul class="problems">{items}</ul>')
    if r.analysis_error:
        parts.append(f'<p class="note"><b>Not analysed:</b> {esc(r.analysis_error)}</p>')
    counts = ", ".join(f"{name} {a} samples, {b} shown" for name, (a, b) in shown.items() if a)
    parts.append(
        f'<p class="note"><b>Decimated for display only:</b> each stream is shown with at most '
        f"{max_points} samples (per time bucket the samples holding every channel's minimum and "
        f"maximum are kept); the tables and the analysis use every sample ({esc(counts)}). "
        "Wrench times are moved onto the pose clock (t − clock offset). Hover over a panel: "
        "its dot is green, the others move to the same time; zoom or pan one time panel and "
        "all follow.</p>")
    return "\n".join(parts)


def _tables_html(r: DemoRecord) -> str:
    parts = []
    p = r.processed
    if p is not None and len(p.primitives):
        cols = [c for c in ("index", "side", "t_start_s", "t_end_s", "start_rad", "goal_rad",
                            "peak_torque_Nm", "tx_slope_Nm_per_rad", "mean_speed_rad_s")
                if c in p.primitives]
        parts.append("<h3>Primitives</h3>")
        parts.append(table(cols, p.primitives[cols].itertuples(index=False, name=None),
                           numeric=[c not in ("side",) for c in cols]))
    if p is not None and len(p.changepoints):
        cols = [c for c in p.changepoints.columns if c != "demo_id"]
        parts.append("<h3>Change points and cracks</h3>")
        parts.append(table(cols, p.changepoints[cols].itertuples(index=False, name=None)))
    if r.truth:
        rows = _event_table(r.truth)
        if rows:
            parts.append("<h3>Truth: events</h3>")
            parts.append(table(["event", "t_s", "side", "value"], rows))
        if r.truth.get("outcome"):
            parts.append("<h3>Truth: outcome</h3>")
            parts.append(table(["", ""], list(r.truth["outcome"].items())))
    return "\n".join(parts)


def demo_page(r: DemoRecord, max_points: int, links: dict | None = None) -> str:
    """The HTML page of one recording.

    Parameters
    ----------
    r : DemoRecord
    max_points : int
        Display budget per stream (``viewer.max_points``).
    links : dict, optional
        Navigation links at the top (text → relative URL).
    """
    layout, shown, layers = demo_layout(r, max_points)
    head = header_html(r, shown, max_points, links)
    body = [("html", head), ("html", "<h2>Signals</h2>"), ("html", _key_html(layers)),
            ("html", '<div id="readout">move the mouse over a panel</div>'),
            ("bokeh", layout), ("html", _tables_html(r))]
    return render_page(f"{r.demo_id} — toothpbd viewer", body, PAGE_JS)
