"""Index pages of the viewer: a dataset (one row per demonstration) and an experiment
(one hypothesis: arms, trials, the test), each linking to the recordings' pages.

Both are self-contained HTML pages (:mod:`toothpbd.reporting.page`) with one
interactive overview figure: hover shows a recording's numbers, a click opens
its page.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from bokeh.models import ColumnDataSource, HoverTool, OpenURL, TapTool, Whisker
from bokeh.plotting import figure

from toothpbd.reporting.demo_record import DemoRecord, mark_counts, median_rate
from toothpbd.reporting.page import esc, fmt, render_page, table, trials_per_arm_text

JAW_COLOURS = {"pig": "#d95f02", "plastic": "#1b9e77"}

#: columns of the dataset index, in order: (key, header, numeric)
DATASET_COLUMNS = (
    ("demo_id", "demonstration", False), ("jaw", "jaw", False), ("tooth", "tooth", False),
    ("format", "format", False), ("duration_s", "duration [s]", True),
    ("pose_hz", "pose [Hz]", True), ("wrench_hz", "wrench [Hz]", True),
    ("rows_pose", "pose rows", True), ("rows_wrench", "wrench rows", True),
    ("duplicates_dropped", "duplicates dropped", True), ("values_filled", "values filled", True),
    ("rows_inserted", "rows inserted", True), ("rows_dropped", "rows dropped (alignment)", True),
    ("trimmed_start_s", "trimmed start [s]", True), ("trimmed_end_s", "trimmed end [s]", True),
    ("primitives", "primitives", True), ("changepoints", "change points", True),
    ("cracks", "cracks", True), ("warnings", "warnings", False),
)


def summary_row(r: DemoRecord, href: str) -> dict:
    """One demonstration's row of the dataset index (QC counts, rates, duration,
    primitives, warnings) and the link to its page."""
    c = r.counts
    reps = c.get("repairs", {})
    al = c.get("alignment", {})
    trim = c.get("trimmed_s", {})
    p = r.processed
    cp = p.changepoints if p is not None else None
    warnings = []
    if r.problems:
        warnings.append(f"{len(r.problems)} validation problem(s): {r.problems[0].message}")
    if r.analysis_error and not r.problems:
        warnings.append(f"not analysed: {r.analysis_error}")
    mc = mark_counts(r.marks)

    return {
        "demo_id": r.demo_id, "href": href,
        "jaw": r.setup.jaw if r.setup else "", "tooth": r.setup.tooth if r.setup else "",
        "format": r.fmt, "duration_s": r.duration_s,
        "pose_hz": median_rate(r.pose), "wrench_hz": median_rate(r.wrench),
        "rows_pose": c.get("rows_read", {}).get("pose", 0),
        "rows_wrench": c.get("rows_read", {}).get("wrench", 0),
        "duplicates_dropped": sum(v.get("duplicate_rows_dropped", 0) for v in reps.values()),
        "values_filled": sum(v.get("values_filled", 0) for v in reps.values()),
        "rows_inserted": sum(v.get("rows_inserted", 0) for v in reps.values()),
        "rows_dropped": al.get("rows_dropped_outside_overlap", 0)
        + al.get("rows_dropped_in_wrench_gap", 0),
        "trimmed_start_s": trim.get("start", float("nan")),
        "trimmed_end_s": trim.get("end", float("nan")),
        "primitives": len(p.primitives) if p is not None else 0,
        "changepoints": int((cp["kind"] != "crack").sum()) if cp is not None else 0,
        "cracks": int((cp["kind"] == "crack").sum()) if cp is not None else 0,
        "problems": mc["problem"],
        "warnings": "; ".join(warnings),
    }


def _overview(rows: pd.DataFrame) -> figure:
    """Duration against primitives per demonstration; hover for numbers, click to open."""
    f = figure(width=760, height=330, tools="pan,wheel_zoom,box_zoom,reset,tap,save",
               title="demonstrations: duration and primitives (click a point to open it)",
               name="panel:overview", output_backend="canvas")
    f.xaxis.axis_label = "duration [s]"
    f.yaxis.axis_label = "primitives"
    cols = ["demo_id", "href", "jaw", "tooth", "duration_s", "primitives", "changepoints",
            "cracks", "rows_dropped", "warnings"]
    for jaw in sorted(rows["jaw"].astype(str).unique()):
        sel = rows[rows["jaw"].astype(str) == jaw]
        src = ColumnDataSource({c: sel[c].tolist() for c in cols})
        f.scatter("duration_s", "primitives", source=src, size=9, alpha=0.8,
                  fill_color=JAW_COLOURS.get(jaw, "#7570b3"), line_color="#333333",
                  legend_label=jaw or "unknown jaw")
    f.add_tools(HoverTool(tooltips=[("demo", "@demo_id"), ("tooth", "@tooth"),
                                    ("duration", "@duration_s{0.0} s"),
                                    ("primitives", "@primitives"),
                                    ("change points", "@changepoints"), ("cracks", "@cracks"),
                                    ("rows dropped", "@rows_dropped"),
                                    ("warnings", "@warnings")]))
    f.select_one(TapTool).callback = OpenURL(url="@href", same_tab=True)
    f.legend.location = "top_left"
    return f


def dataset_page(name: str, rows: Sequence[dict], totals: dict | None = None,
                 note: str = "") -> str:
    """The index page of a dataset.

    Parameters
    ----------
    name : str
        The dataset's name (its directory).
    rows : sequence of dict
        :func:`summary_row` of every demonstration, in order.
    totals : dict, optional
        ``qc.totals`` of ``metrics/transform.json`` (shown as is).
    note : str
        A line under the title (where the pages come from).
    """
    df = pd.DataFrame(list(rows))
    header = [h for _, h, _ in DATASET_COLUMNS]
    body = []
    for rec in df.to_dict("records"):
        cells = []
        for key, _, _ in DATASET_COLUMNS:
            if key == "demo_id":
                cells.append(f'<a href="{esc(rec["href"])}">{esc(rec["demo_id"])}</a>')
            else:
                cells.append(esc(fmt(rec[key])))
        body.append(cells)
    warn = ["warn" if rec["warnings"] else "" for rec in df.to_dict("records")]
    parts = [f"<h1>Dataset {esc(name)}</h1>",
             f'<p class="note">{esc(note)}</p>' if note else "",
             f"<p>{len(df)} recordings; {int((df['warnings'] != '').sum())} with warnings "
             f"(highlighted). Click a name, or a point in the figure, to open its page.</p>"]
    if totals:
        parts.append("<h2>Totals (metrics/transform.json)</h2>")
        parts.append(table(["", ""], list(totals.items())))
    html_parts: list[tuple] = [("html", "\n".join(parts)), ("bokeh", _overview(df)),
                               ("html", "<h2>Recordings</h2>" + table(
                                   header, body, numeric=[n for _, _, n in DATASET_COLUMNS],
                                   row_class=warn, raw=[True] * len(header)))]
    return render_page(f"{name} — toothpbd viewer", html_parts)


def rates_figure(metrics: dict) -> figure | None:
    test = metrics.get("test") or {}
    rates = test.get("rates") or []
    arms = list(metrics.get("arms", {}))
    if not rates or len(rates) != len(arms):
        return None
    src = ColumnDataSource({
        "arm": arms, "rate": [r["rate"] for r in rates], "low": [r["low"] for r in rates],
        "high": [r["high"] for r in rates], "k": [r["k"] for r in rates],
        "n": [r["n"] for r in rates]})
    f = figure(width=420, height=90 + 45 * len(arms), y_range=arms[::-1], x_range=(-0.02, 1.02),
               tools="save", title="rate meeting the criterion (Wilson interval)",
               name="panel:rates", output_backend="canvas")
    f.add_layout(Whisker(source=src, base="arm", upper="high", lower="low",
                         dimension="width"))
    f.scatter("rate", "arm", source=src, size=10, fill_color="#1f78b4")
    f.add_tools(HoverTool(tooltips=[("arm", "@arm"), ("met", "@k/@n"),
                                    ("rate", "@rate{0.00} (@low{0.00}–@high{0.00})")]))
    f.xaxis.axis_label = "rate"
    return f


def trials_figure(trials: pd.DataFrame, measure: str, hrefs: dict[str, str]) -> figure:
    """Each trial's measure per arm; hover for the trial's numbers, click to open it."""
    arms = list(dict.fromkeys(trials["arm"].astype(str)))
    f = figure(width=640, height=330, x_range=arms, tools="pan,wheel_zoom,reset,tap,save",
               title=f"{measure} per trial (click a point to open the trial)",
               name="panel:trials", output_backend="canvas")
    f.yaxis.axis_label = measure
    values = trials[measure].astype(float) if measure in trials else pd.Series(
        np.full(len(trials), np.nan))
    met = trials["met"].astype(bool) if "met" in trials else pd.Series(
        np.zeros(len(trials), dtype=bool))
    analysed = trials["analysed"].astype(bool) if "analysed" in trials else pd.Series(
        np.ones(len(trials), dtype=bool))
    k = trials.groupby("arm", sort=False).cumcount().to_numpy()
    n = trials.groupby("arm", sort=False)["arm"].transform("size").to_numpy()
    offset = (k + 0.5) / np.maximum(n, 1) * 0.6 - 0.3
    status = np.where(~analysed.to_numpy(), "not analysed",
                      np.where(met.to_numpy(), "met", "not met"))
    colour = np.where(status == "met", "#33a02c", np.where(status == "not met", "#6a6a6a",
                                                           "#e31a1c"))
    src = ColumnDataSource({
        "x": [(a, float(o)) for a, o in zip(trials["arm"].astype(str), offset, strict=True)],
        "y": np.where(np.isfinite(values.to_numpy()), values.to_numpy(), 0.0),
        "trial": trials["trial_id"].astype(str).tolist(), "status": status.tolist(),
        "colour": colour.tolist(), "value": values.to_numpy(),
        "href": [hrefs.get(t, "") for t in trials["trial_id"].astype(str)]})
    f.scatter("x", "y", source=src, size=9, fill_color="colour", line_color="#222222")
    f.add_tools(HoverTool(tooltips=[("trial", "@trial"), (measure, "@value"),
                                    ("criterion", "@status")]))
    f.select_one(TapTool).callback = OpenURL(url="@href", same_tab=True)
    return f


def measure_to_plot(metrics: dict, trials: pd.DataFrame) -> str:
    """The continuous measure to plot: the criterion's own if numeric, else the slope ratio."""
    m = (metrics.get("criterion") or {}).get("measure", "")
    if m in trials and trials[m].dtype.kind == "f":
        return m
    for alt in ("slope_ratio", "side_asymmetry", "fz_residual_N"):
        if alt in trials:
            return alt
    return m


TRIAL_COLUMNS = ("arm", "trial", "analysed", "met", "loosened", "extracted", "gum_damage",
                 "root_fracture", "bone_fracture", "slope_ratio", "iterations_until_loose",
                 "side_asymmetry", "fy_trend_ratio", "fz_residual_N", "rows_dropped_unaligned",
                 "samples_trimmed", "analysis_error")


def experiment_page(metrics: dict, trials: pd.DataFrame, hrefs: dict[str, str],
                    note: str = "") -> str:
    """The page of one hypothesis's Factor-Controlled Experiment.

    Parameters
    ----------
    metrics : dict
        ``metrics/fce/<h>.json``.
    trials : DataFrame
        ``data/processed/fce/<h>/trials.parquet``.
    hrefs : dict
        trial_id → relative URL of the trial's page (missing: no page).
    """
    name = metrics.get("hypothesis", "")
    test = metrics.get("test") or {}
    crit = metrics.get("criterion") or {}
    c = crit.get("measure", "")
    if crit.get("op") is not None:
        c += f" {crit['op']} {crit.get('threshold')}"
    parts = [f"<h1>Experiment {esc(name)}</h1>",
             f'<p class="note">{esc(note)}</p>' if note else "",
             f"<p><i>{esc(metrics.get('statement', ''))}</i> "
             f"(Sec {esc(metrics.get('section', ''))})</p>"]
    info = [("factor", metrics.get("factor")), ("criterion", c),
            ("prediction", metrics.get("prediction")), ("p0", metrics.get("p0")),
            ("paired", metrics.get("paired")), ("trials per arm", trials_per_arm_text(metrics)),
            *([("left out of the paired test (no partner)",
                ", ".join(metrics["trials_without_pair"]))]
              if metrics.get("trials_without_pair") else []),
            ("α", metrics.get("alpha")), ("test", test.get("test")),
            ("p (predicted direction)", test.get("p_value")),
            ("p (opposite direction)", test.get("p_value_opposite")),
            ("effect (bound)", f"{fmt(test.get('effect'))} ({fmt(test.get('effect_bound'))})"),
            ("verdict", metrics.get("verdict")),
            ("thesis", (metrics.get("thesis") or {}).get("result")),
            ("thesis's verdict", (metrics.get("thesis") or {}).get("verdict"))]
    parts.append(table(["", ""], info))
    if metrics.get("depends_on"):
        parts.append("<p>The conclusion depends on: " + "; ".join(
            esc(d) for d in metrics["depends_on"]) + "</p>")
    arm_rows = []
    keys = ["trials", "analysed", "met", "loosened", "extracted", "gum_damage", "root_fracture",
            "bone_fracture", "slope_ratio_median", "iterations_until_loose_reached",
            "iterations_until_loose_not_reached", "iterations_until_loose_km_median"]
    for arm, s in (metrics.get("arms") or {}).items():
        arm_rows.append([arm, s.get("fz_mode"), str(s.get("policy") or {}),
                         *[s.get(k) for k in keys]])
    parts.append("<h2>Arms</h2>")
    parts.append(table(["arm", "F_z", "policy overrides", *keys], arm_rows,
                       numeric=[False, False, False, *[True] * len(keys)]))
    html_parts: list[tuple] = [("html", "\n".join(parts))]
    rates = rates_figure(metrics)
    if rates is not None:
        html_parts.append(("bokeh", rates))
    if len(trials):
        html_parts.append(("bokeh", trials_figure(trials, measure_to_plot(metrics, trials), hrefs)))
    cols = [c for c in TRIAL_COLUMNS if c in trials]
    rows, warn = [], []
    for rec in trials.to_dict("records"):
        tid = str(rec["trial_id"])
        link = f'<a href="{esc(hrefs[tid])}">{esc(tid)}</a>' if tid in hrefs else esc(tid)
        rows.append([link, *[esc(fmt(rec[k])) for k in cols]])
        warn.append("" if rec.get("analysed", True) else "warn")
    html_parts.append(("html", "<h2>Trials</h2><p>Click a trial to view its recording.</p>"
                       + table(["trial", *cols], rows, numeric=[False, *[
                           trials[k].dtype.kind in "if" for k in cols]], row_class=warn,
                           raw=[True] * (len(cols) + 1))))
    return render_page(f"{name} — toothpbd viewer", html_parts)


def rates_all_figure(metrics: dict[str, dict]) -> figure:
    """Every hypothesis's arms with their rates and Wilson intervals, coloured by verdict
    (``metrics``: ``metrics/fce/<h>.json`` by name; the interactive ``fce_rates.png``)."""
    labels, rate, low, high, k, n, verdict = [], [], [], [], [], [], []
    for name, m in metrics.items():
        for arm, q in zip(m["arms"], m["test"]["rates"], strict=True):
            labels.append(f"{name} / {arm}")
            rate.append(q["rate"])
            low.append(q["low"])
            high.append(q["high"])
            k.append(q["k"])
            n.append(q["n"])
            verdict.append(m["verdict"])
    colours = {"supported": "#33a02c", "not supported": "#e31a1c", "inconclusive": "#7f7f7f"}
    src = ColumnDataSource({"label": labels, "rate": rate, "low": low, "high": high, "k": k,
                            "n": n, "verdict": verdict,
                            "colour": [colours.get(v, "#1f78b4") for v in verdict]})
    f = figure(width=760, height=60 + 24 * len(labels), y_range=labels[::-1],
               x_range=(-0.02, 1.02), tools="save", name="panel:rates_all",
               title="rate of trials meeting each hypothesis's criterion (Wilson interval); "
                     "colour: verdict", output_backend="canvas")
    f.segment("low", "label", "high", "label", source=src, line_color="colour", line_width=2)
    f.scatter("rate", "label", source=src, size=9, fill_color="colour", line_color="#222222")
    f.add_tools(HoverTool(tooltips=[("", "@label"), ("met", "@k/@n"),
                                    ("rate", "@rate{0.00} (@low{0.00}–@high{0.00})"),
                                    ("verdict", "@verdict")]))
    f.xaxis.axis_label = "rate"
    return f


def experiments_page(metrics: dict[str, dict], hrefs: dict[str, str], note: str = "") -> str:
    """An index of experiments: one row per hypothesis (statement, test, p, verdict, the
    thesis's verdict) linking to its page, and every arm's rate."""
    rows = []
    for name, m in metrics.items():
        t = m.get("test") or {}
        link = f'<a href="{esc(hrefs[name])}">{esc(name)}</a>' if name in hrefs else esc(name)
        rows.append([link, esc(m.get("statement", "")), esc(fmt(t.get("test"))),
                     esc(fmt(t.get("p_value"))), f"<b>{esc(m.get('verdict', ''))}</b>",
                     esc(fmt((m.get("thesis") or {}).get("verdict") or None))])
    head = [f"<h1>Factor-Controlled Experiments ({len(metrics)})</h1>",
            f'<p class="note">{esc(note)}</p>' if note else "",
            table(["hypothesis", "statement", "test", "p", "verdict", "thesis"], rows,
                  raw=[True] * 6)]
    return render_page("Experiments — toothpbd viewer",
                       [("html", "\n".join(head)), ("bokeh", rates_all_figure(metrics))])
