"""Figures and report section of the robustness maps (the ``robustness`` stage,
``toothpbd robustness``, ``docs/planning.md``).

They draw the tables :mod:`toothpbd.experiments.robustness` writes: one panel per
mechanism with the effect and its interval over the mechanism's values, each
point coloured by its verdict, the rig's value and the located verdict changes
marked; a 2-D map as a grid of verdicts with the effect written in each cell.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.patches import Patch

from toothpbd.errors import DatasetError

#: the files of one hypothesis's robustness directory
MAP_TABLE, MAP_FIGURE, SUMMARY, PLAN = "map.parquet", "map.png", "summary.json", "plan.json"

VERDICT_COLOURS = {"supported": "tab:green", "not supported": "tab:red",
                   "inconclusive": "tab:gray"}


def _colour(verdict: str) -> str:
    return VERDICT_COLOURS.get(verdict, "tab:purple")


def map_figure(table: pd.DataFrame, flips: dict[str, list[tuple[float, float]]],
               rig_values: dict[str, float], title: str) -> plt.Figure:
    """One panel per mechanism of ``table`` (columns ``mechanism``, ``value``,
    ``verdict``, ``effect``, ``low``, ``high``, ``kind``): effect with its interval,
    coloured by verdict; ``flips`` shades each bracket where the verdict changes,
    ``rig_values`` draws the rig's value."""
    names = list(dict.fromkeys(table["mechanism"]))
    fig, axes = plt.subplots(len(names), 1, figsize=(7.5, 2.9 * len(names)), squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=True):
        t = table[table["mechanism"] == name].sort_values("value")
        x = t["value"].to_numpy(float)
        eff = t["effect"].to_numpy(float)
        lo = np.where(np.isfinite(t["low"].to_numpy(float)), t["low"], eff)
        hi = np.where(np.isfinite(t["high"].to_numpy(float)), t["high"], eff)
        ax.plot(x, eff, color="0.6", lw=0.8, zorder=1)
        for xi, e, a, b, v, kind in zip(x, eff, lo, hi, t["verdict"], t["kind"], strict=True):
            ax.errorbar([xi], [e], yerr=[[e - a], [b - e]], fmt="o" if kind == "grid" else "D",
                        color=_colour(v), ms=6 if kind == "grid" else 4, capsize=3, zorder=2)
        for a, b in flips.get(name, []):
            ax.axvspan(a, b, color="tab:orange", alpha=0.25, lw=0, zorder=0)
        if name in rig_values:
            ax.axvline(rig_values[name], color="k", ls="--", lw=1)
        ax.axhline(0.0, color="0.8", lw=0.8, zorder=0)
        ax.set_xlabel(f"rig.{name}")
        ax.set_ylabel("effect (predicted direction)")
        ax.grid(alpha=0.3)
    handles = [Patch(color=c, label=v) for v, c in VERDICT_COLOURS.items()]
    handles += [Patch(color="tab:orange", alpha=0.25, label="verdict changes here"),
                plt.Line2D([], [], color="k", ls="--", label="rig value")]
    axes[0, 0].legend(handles=handles, fontsize=8, loc="best")
    axes[0, 0].set_title(title)
    fig.tight_layout()
    return fig


def pair_figure(table: pd.DataFrame, title: str) -> plt.Figure:
    """A 2-D map (columns ``mechanism_1``, ``value_1``, ``mechanism_2``, ``value_2``,
    ``verdict``, ``effect``): a cell per pair of values, coloured by verdict."""
    a, b = table["mechanism_1"].iloc[0], table["mechanism_2"].iloc[0]
    xs = sorted(table["value_1"].unique())
    ys = sorted(table["value_2"].unique())
    fig, ax = plt.subplots(figsize=(1.1 * len(xs) + 2.5, 0.8 * len(ys) + 2))
    for _, r in table.iterrows():
        i, j = xs.index(r["value_1"]), ys.index(r["value_2"])
        ax.add_patch(plt.Rectangle((i - 0.5, j - 0.5), 1, 1, color=_colour(r["verdict"]),
                                   alpha=0.6))
        ax.text(i, j, f"{r['effect']:.2f}", ha="center", va="center", fontsize=8)
    ax.set_xlim(-0.5, len(xs) - 0.5)
    ax.set_ylim(-0.5, len(ys) - 0.5)
    ax.set_xticks(range(len(xs)), [f"{v:.3g}" for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:.3g}" for v in ys])
    ax.set_xlabel(f"rig.{a}")
    ax.set_ylabel(f"rig.{b}")
    ax.legend(handles=[Patch(color=c, alpha=0.6, label=v) for v, c in VERDICT_COLOURS.items()],
              fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"{title}\n(cell: effect)")
    fig.tight_layout()
    return fig


@dataclass
class RobustnessResults:
    """What the robustness stage wrote for the reported hypotheses: the summaries
    (sentences, flips), the plans and the map figures, and the hypotheses that have
    none (``missing``); and the calibration benchmark's summary (None: no result at
    ``calibration_source``)."""

    summaries: list[dict] = field(default_factory=list)
    plans: list[dict] = field(default_factory=list)
    figures: dict[str, Path] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    calibration: dict | None = None
    calibration_detail: dict | None = None
    calibration_source: str = ""


def _read_json(path: Path, *keys: str) -> dict:
    """The JSON object in ``path``, which must hold ``keys``.

    Raises
    ------
    DatasetError
        The file is no JSON object or lacks one of ``keys`` (both named).
    """
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: not readable as JSON ({exc})") from exc
    missing = [k for k in keys if not isinstance(value, dict) or k not in value]
    if missing:
        raise DatasetError(f"{path}: no {', '.join(repr(k) for k in missing)} (written by "
                           "the robustness stage or benchmarks/calibration.py?)")
    return value


def load_robustness(root: Path, names: list[str], calibration: Path) -> RobustnessResults:
    """The robustness results of ``names`` under ``root`` (``<root>/<h>/``) and the
    summary of the calibration result ``calibration``, if there is one."""
    out = RobustnessResults(calibration_source=str(calibration))
    if calibration.exists():
        result = _read_json(calibration, "summary")
        out.calibration, out.calibration_detail = result["summary"], result.get("detail")
    for name in names:
        d = root / name
        if not (d / SUMMARY).exists():
            out.missing.append(name)
            continue
        out.summaries.append(_read_json(d / SUMMARY, "hypothesis", "sentences", "mechanisms"))
        if (d / PLAN).exists():
            out.plans.append(_read_json(d / PLAN, "hypothesis", "design", "sample_sizes"))
        if (d / MAP_FIGURE).exists():
            out.figures[name] = d / MAP_FIGURE
    return out


def margin_moved(margin: float | None) -> str:
    """How far the loose ratio was moved, as the report words it wherever it names the
    margin (its value where the results record it)."""
    return ("fce.loose_margin" if margin is None else f"fce.loose_margin = {margin:g}") \
        + " either way"


def report_section(summaries: list[dict], plans: list[dict],
                   figures: dict[str, str] | None = None,
                   missing: list[str] | None = None) -> str:
    """Markdown for ``reports/fce.md``: per hypothesis its robustness sentences (the
    ``summary.json`` of the robustness stage) with the map's figure, the hypotheses
    without a map (``missing``), and a table of the plans (``Plan.to_dict()``)."""
    figures = figures or {}
    lines = ["## Robustness of the verdicts", "",
             "Each verdict over the range of every rig mechanism its hypothesis depends "
             "on (the FCE rerun on a grid of the mechanism's values, each verdict change "
             "bisected; docs/planning.md). A rig value chosen from the thesis's own "
             "outcomes is marked \"set from the thesis\" (docs/rig.md, \"FCE outcome\"): a "
             "verdict that holds only near such a value is no independent evidence for "
             "the thesis.", ""]
    for s in summaries:
        lines.append(f"### {s['hypothesis']} over the rig's mechanisms")
        lines.append("")
        lines += [f"- {text}" for text in s["sentences"]]
        if not s["sentences"]:
            lines.append("- no rig mechanism named in its depends_on or "
                         "robustness.mechanisms")
        held = [(m["mechanism"], m["loose_threshold_holds"]) for m in s.get("mechanisms", [])
                if m.get("loose_threshold_holds")]
        if held:
            lines.append("- with the loose ratio moved by "
                         f"{margin_moved(s.get('conditions', {}).get('loose_margin'))}, the "
                         "verdict holds at " + "; ".join(
                             f"{h['k']} of the {h['n']} grid points of {name}"
                             for name, h in held))
        if s["hypothesis"] in figures:
            lines += ["", f"![robustness map of {s['hypothesis']}]({figures[s['hypothesis']]})"]
        lines.append("")
    if missing:
        lines += ["No robustness map for " + ", ".join(missing) + " (the robustness stage "
                  "has not run for them: `dvc repro robustness`).", ""]
    if plans:
        lines += ["## Power and sample size", "",
                  "Exact power of each hypothesis's own test at its trials, the trials (pairs "
                  "when paired) for each target power, and the always-valid sequential design "
                  "that lets a lab stop early: its type-I error, power and mean trials "
                  "(with and without the effect), by simulation (docs/planning.md).", "",
                  "| hypothesis | test | planned rates | trials | power | n for each target "
                  "| sequential: type-I, power, mean n (effect / none), at most |",
                  "|---|---|---|---|---|---|---|"]
        for p in plans:
            rates = ", ".join(f"{k} {v:.3g}" for k, v in p["rates"].items())
            sizes = "; ".join(
                f"{s['target']:g}: "
                + (str(s["first"]) if s["first"] is not None else f"> {s['searched']}")
                for s in p["sample_sizes"])
            q = p.get("sequential")
            seq = (f"{q['type1']:.3f}, {q['power']:.3f}, {q['expected_trials_alternative']:.1f}"
                   f" / {q['expected_trials_null']:.1f}, {q['max_trials']}" if q else "–")
            lines.append(f"| {p['hypothesis']} | {p['design']['test']} | {rates} | "
                         f"{p['trials']} | {p['power_at_trials']:.3f} | {sizes} | {seq} |")
        lines.append("")
    return "\n".join(lines)


def calibration_section(summary: dict | None, source: str, detail: dict | None = None
                        ) -> str:
    """Markdown for ``reports/fce.md``: the false-support rate over the null worlds and
    the power over the effect worlds of ``benchmarks/calibration.py`` (its
    ``summary``, read from ``source``), or that there is none; with its ``detail``,
    both per hypothesis."""
    lines = ["## Calibration of the verdicts", ""]
    if summary is None:
        return "\n".join([*lines, f"No calibration result ({source} is missing: run "
                           "`benchmarks/calibration.py`, docs/planning.md).", ""])
    s = summary
    pct = f"{100 * s['level']:g} %"
    if s["n_null_worlds"]:
        lines += [
            f"Over {s['n_null_worlds']} null worlds (the factor inert by construction: both "
            "arms run the same policy; several hypotheses, paired and unpaired designs, "
            "seeds, tooth populations and pairs of different teeth) the verdict was "
            f"\"supported\" in {s['false_supported']}: a false-support rate of "
            f"{s['false_support_rate']:.3f} ({pct} Clopper–Pearson interval "
            f"[{s['false_support_ci_low']:.3f}, {s['false_support_ci_high']:.3f}]; "
            f"α = {s['alpha']:g}).", ""]
    else:
        lines += ["No null worlds were run.", ""]
    if s["n_effect_worlds"]:
        lines += [
            f"Over {s['n_effect_worlds']} worlds with a true effect of at least the "
            "hypothesis's `min_effect` (measured on the rig's truth with many teeth) it was "
            f"supported in {s['supported']}: a power of {s['power']:.3f} "
            f"([{s['power_ci_low']:.3f}, {s['power_ci_high']:.3f}]), where the planner's "
            "exact power at the worlds' true rates expects "
            f"{s['planned_power_mean']:.3f} (its mean; median "
            f"{s['planned_power_median']:.3f}).", ""]
    else:
        lines += ["No effect worlds were run.", ""]
    if detail:
        def rate(r: dict) -> str:
            return f"{r['k']}/{r['n']} = {r['rate']:.3f} [{r['ci_low']:.3f}, {r['ci_high']:.3f}]"

        lines += ["| hypothesis | false support (null worlds) | power (effect worlds) |",
                  "|---|---|---|"]
        null = detail.get("null", {}).get("by_hypothesis", {})
        eff = detail.get("effect", {}).get("by_hypothesis", {})
        for name in sorted({*null, *eff}):
            lines.append(f"| {name} | {rate(null[name]) if name in null else '–'} | "
                         f"{rate(eff[name]) if name in eff else '–'} |")
        lines.append("")
    loose = (detail or {}).get("loose_threshold")
    if loose and loose["null"]["n"] + loose["effect"]["n"]:
        def held(r: dict) -> str:
            return f"{r['k']} of {r['n']}" + (f" ({r['rate']:.2f})" if r["n"] else "")

        lines += [
            f"With the loose ratio moved by {margin_moved((detail or {}).get('loose_margin'))}"
            " (about one tooth's "
            "slope-ratio error), the verdict of a criterion on `loosened` holds in "
            f"{held(loose['null'])} null worlds and {held(loose['effect'])} effect worlds; "
            f"of those supported, in {held(loose['null_supported'])} null and "
            f"{held(loose['effect_supported'])} effect worlds.", ""]
    lines += [
        f"From {source}, commit {str(s['commit'])[:12]}"
        + (" (with uncommitted changes)" if s.get("dirty") else "")
        + ("" if s.get("complete", True) else
           f"; a partial run of {s['worlds_planned']} planned worlds")
        + "; docs/planning.md says how the worlds are built and which of them cannot "
        "give \"supported\" at all.", ""]
    return "\n".join(lines)
