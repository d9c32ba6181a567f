"""The FCE report: ``reports/fce.md`` with the verdict table and Fig 8-5 – 8-9.

Reads what the ``reproduce`` stages wrote (``metrics/fce/<h>.json`` and
``data/processed/fce/<h>/``) and nothing else: the report of a lab's own FCE
runs is made the same way.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from toothpbd.errors import DatasetError
from toothpbd.io import atomic_path
from toothpbd.reporting.figures import plt, save, trend
from toothpbd.reporting.page import trials_per_arm_text
from toothpbd.reporting.robustness import (
    RobustnessResults,
    calibration_section,
    margin_moved,
    report_section,
)


def load_results(metrics_dir: Path, processed_dir: Path, names: list[str],
                 tables: dict[str, str]) -> dict[str, dict]:
    """Metrics and processed tables of each hypothesis in ``names``; ``tables`` maps
    ``trials``, ``commands`` and ``samples`` to their file names (``paths.files``)."""
    out = {}
    for name in names:
        path = metrics_dir / f"{name}.json"
        if not path.exists():
            raise DatasetError(f"{path} does not exist: run `reproduce` for hypothesis "
                               f"{name!r} first (dvc repro reproduce@{name})")
        d = processed_dir / name
        out[name] = {
            "metrics": json.loads(path.read_text()),
            **{key: pd.read_parquet(d / tables[key]) for key in ("trials", "commands",
                                                                 "samples")},
        }
    return out


def _find_arm(results: dict, want) -> tuple[str, str] | None:
    """The first (hypothesis, arm) whose arm summary satisfies ``want``."""
    for name, r in results.items():
        for arm, s in r["metrics"]["arms"].items():
            if want(s):
                return name, arm
    return None


def _first_trial(results: dict, where: tuple[str, str]) -> pd.DataFrame:
    name, arm = where
    s = results[name]["samples"]
    s = s[s["arm"] == arm]
    return s[s["demo_id"] == s["demo_id"].iloc[0]] if len(s) else s


def tracking_figure(results: dict, where: tuple[str, str]) -> plt.Figure:
    """Fig 8-5: the reference and the robot's angle in one working-policy run."""
    name, arm = where
    c = results[name]["commands"]
    c = c[c["trial_id"] == f"{arm}_00"]
    fig, (ax, a2) = plt.subplots(2, 1, figsize=(9, 5), sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1]})
    t = c["t_s"] - c["t_s"].iloc[0]
    ax.plot(t, c["theta_rad"], color="tab:blue", lw=2.5, alpha=0.45, label="robot", zorder=1)
    ax.plot(t, c["theta_ref_rad"], color="tab:red", lw=0.9, ls="--",
            label="reference (10 Hz)", zorder=2)
    ax.set_ylabel("angle [rad] (+ lingual)")
    ax.set_title(f"Fig 8-5: reference tracking, {name} / {arm}, trial 0")
    ax.legend(loc="upper right", fontsize=7)
    a2.plot(t, (c["theta_rad"] - c["theta_ref_rad"]) * 1e3, color="0.3", lw=0.8)
    a2.axhline(0.0, color="tab:red", lw=0.6, ls="--")
    a2.set_ylabel("error [mrad]")
    a2.set_xlabel("t [s]")
    return fig


def forces_figure(s: pd.DataFrame, title: str, contour: bool = True) -> plt.Figure:
    """F_y and F_z over time (with their trends) and, optionally, the F_y–angle contour."""
    ncols = 2 if contour else 1
    fig, axes = plt.subplots(1, ncols, figsize=(5.5 * ncols, 3.8), squeeze=False)
    ax = axes[0, 0]
    t = s["t_s"].to_numpy() - s["t_s"].iloc[0]
    for col, color, label in (("fz_N", "tab:red", "F_z"), ("fy_N", "tab:blue", "F_y")):
        v = s[col].to_numpy()
        ax.plot(t, v, color=color, lw=0.5, alpha=0.6, label=label)
        ax.plot(t, trend(t, v, 10.0), color=color, lw=2.0, label=f"{label} trend")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("force [N]")
    ax.legend(loc="lower right", fontsize=7)
    if contour:
        _contour(axes[0, 1], s)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def _contour(ax, s: pd.DataFrame) -> None:
    """The F_y–angle contour, one colour per primitive, named by a colour bar."""
    prims = s["primitive"].to_numpy()
    ids = [p for p in np.unique(prims) if p >= 0]
    cmap = plt.get_cmap("viridis", max(len(ids), 2))
    for i, p in enumerate(ids):
        m = prims == p
        ax.plot(s["ox_rad"].to_numpy()[m], s["fy_N"].to_numpy()[m], lw=0.7, color=cmap(i))
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0.5, max(len(ids), 1) + 0.5))
    ax.figure.colorbar(sm, ax=ax, label="primitive (early → late)")
    ax.set_xlabel("angle [rad]")
    ax.set_ylabel("F_y [N]")
    ax.set_title("F_y–angle contour", fontsize=9)


def _pair_text(m: dict) -> str:
    """What a pair of a paired FCE is: the same tooth under both arms, or (with
    ``fce.pair_difference`` > 0, ``run.pair_difference`` of its metrics) two
    correlated teeth."""
    d = (m.get("run") or {}).get("pair_difference") or 0.0
    return ("the same tooth under both arms" if d == 0 else
            f"two correlated teeth, one per arm (fce.pair_difference {d:g})")


def with_without_figure(results: dict, name: str, arms: list[str]) -> plt.Figure:
    """Fig 8-8: the F_y–angle contour of a pair's teeth under the two arms."""
    fig, axes = plt.subplots(1, len(arms), figsize=(5.5 * len(arms), 3.8), squeeze=False)
    for ax, arm in zip(axes[0], arms, strict=True):
        s = _first_trial(results, (name, arm))
        if len(s):
            _contour(ax, s)
        ax.set_title(f"{arm}", fontsize=9)
    fig.suptitle(f"Fig 8-8: {name}, {_pair_text(results[name]['metrics'])}", fontsize=10)
    return fig


def rates_figure(results: dict) -> plt.Figure:
    """Rate of trials meeting each hypothesis's criterion, per arm, with Wilson intervals.

    A verdict belongs to a hypothesis, not to an arm: the arms are drawn in one
    colour (the control or only arm hollow, the treatment filled, joined by an
    arrow in the predicted direction), the predicted reference rate p0 of a
    one-arm hypothesis as a bar, and the verdict is written beside each hypothesis.
    """
    colours = {"supported": "tab:green", "not supported": "tab:red",
               "inconclusive": "tab:gray"}
    rows = sum(len(r["metrics"]["arms"]) for r in results.values())
    fig, ax = plt.subplots(figsize=(8, 0.42 * rows + 0.6 * len(results) + 1.0))
    y, ticks, labels = 0.0, [], []
    for name, r in results.items():
        m = r["metrics"]
        rates = m["test"]["rates"]
        ys = []
        for i, (arm, rate) in enumerate(zip(m["arms"], rates, strict=True)):
            treated = i == 1
            ax.errorbar(rate["rate"], y, xerr=[[rate["rate"] - rate["low"]],
                                               [rate["high"] - rate["rate"]]],
                        fmt="o", color="tab:blue", mfc="tab:blue" if treated else "white",
                        capsize=3, ms=7)
            ticks.append(y)
            labels.append(f"{arm} ({rate['k']}/{rate['n']})")
            ys.append(y)
            y -= 1.0
        if len(rates) == 2:
            ax.annotate("", xy=(rates[1]["rate"], ys[1]), xytext=(rates[0]["rate"], ys[0]),
                        arrowprops={"arrowstyle": "->", "color": "0.5", "lw": 0.8})
        elif m.get("p0") is not None:
            ax.plot([m["p0"], m["p0"]], [ys[0] - 0.35, ys[0] + 0.35], color="0.3", lw=1.5)
        ax.text(1.04, float(np.mean(ys)), f"{name}\n{m['verdict']}", va="center", ha="left",
                fontsize=7, color=colours.get(m["verdict"], "black"),
                transform=ax.get_yaxis_transform())
        ax.axhline(y + 0.5, color="0.85", lw=0.6)
        y -= 0.4
    ax.set_yticks(ticks, labels, fontsize=7)
    ax.set_xlim(-0.02, 1.02)
    ax.set_xlabel("rate of trials meeting the criterion (Wilson interval)")
    ax.plot([], [], "o", color="tab:blue", mfc="white", label="control / only arm")
    ax.plot([], [], "o", color="tab:blue", label="treatment arm")
    ax.plot([], [], "|", color="0.3", ms=10, mew=1.5, label="p0 (one arm)")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=7,
              frameon=False)
    return fig


def _fmt_rate(rate: dict) -> str:
    return f"{rate['k']}/{rate['n']} ({rate['rate']:.2f}, {rate['low']:.2f}–{rate['high']:.2f})"


def _agree(ours: str, theirs: str) -> str:
    if not theirs:
        return ""
    return "yes" if ours == theirs else "no"


def _given(thesis: dict) -> bool:
    """Whether the hypothesis file gives a thesis result (a ``thesis:`` block)."""
    return bool(thesis.get("result") or thesis.get("verdict") or thesis.get("counts"))


def markdown(results: dict, figures: list[str], header: dict[str, str] | None = None,
             robustness: str = "", conditions: dict[str, list[str]] | None = None) -> str:
    """The text of ``reports/fce.md``.

    ``header``: ``dataset``, ``commit``, ``seed`` and ``config`` (a hash of the
    settings the results depend on), shown first; ``robustness``: the section of the
    robustness maps and plans (:func:`~toothpbd.reporting.robustness.report_section`),
    shown last; ``conditions``: per hypothesis the sentences saying over which range of
    each mechanism its verdict holds, shown under the verdict.
    """
    conditions = conditions or {}
    lines = ["# Factor-Controlled Experiments", ""]
    if header:
        lines += [f"- dataset: {header['dataset']}", f"- commit: {header['commit']}",
                  f"- seed: {header['seed']}",
                  f"- config: {header['config']} (SHA-256 over each hypothesis's "
                  "`run.config_sha256` in metrics/fce/<h>.json: the settings its result "
                  "depends on)", ""]
    lines += [
        "Each hypothesis changes one factor of the working policy of Sec 7-3 (or tests "
        "the working policy itself) and is reproduced by the simulated robot on teeth "
        "sampled from the rig population. The recordings are analysed with the same "
        "transform code as the demonstrations. Verdicts: *supported* if the exact test "
        "in the predicted direction rejects at α; *not supported* if the one-sided "
        "confidence bound on the effect excludes the effect the hypothesis needs; "
        "otherwise *inconclusive* (`docs/fce.md`).",
        "",
        "| hypothesis | criterion | arms: met/n (rate, Wilson interval) | test | p | "
        "effect (upper bound) | verdict | thesis | agrees | thesis's counts, same test |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        m = r["metrics"]
        t = m["test"]
        crit = m["criterion"]
        c = crit["measure"] if crit["op"] is None else \
            f"{crit['measure']} {crit['op']} {crit['threshold']:g}"
        arms = "; ".join(f"{arm}: {_fmt_rate(rate)}"
                         for arm, rate in zip(m["arms"], t["rates"], strict=True))
        if m["p0"] is not None:
            c += f" ({m['prediction']} p0 = {m['p0']:g})"
        else:
            c += f" (treatment {m['prediction']} control)"
        th = m["thesis"]
        thesis_cells = (f"{th['verdict'] or 'no verdict'} | "
                        f"{_agree(m['verdict'], th['verdict'])} | {_thesis_test(th)}"
                        if _given(th) else "– | | –")
        lines.append(
            f"| {name} | {c} | {arms} | {t['test']} | {t['p_value']:.3g} | "
            f"{t['effect']:+.2f} ({t['effect_bound']:+.2f}) | **{m['verdict']}** | "
            f"{thesis_cells} |")
    alpha = next(iter(results.values()))["metrics"]["alpha"]
    lines += ["", f"α = {alpha} for every hypothesis unless its file sets its own. The "
              "effect is the rate difference (two arms) or the rate minus p0 (one arm) in "
              "the predicted direction; its upper bound is the one-sided (1 − α) confidence "
              "bound that decides *not supported*. The last column runs the same test on "
              "the counts the thesis reports (Sec 8-2-3; unpaired, as it reports no pairs): "
              "what its own experiments support at this α.", ""]
    lines += ["## Figures", ""]
    lines += [f"![{Path(f).stem}]({f})" for f in figures]
    lines += ["", "## Each hypothesis", ""]
    for name, r in results.items():
        m = r["metrics"]
        # section and factor are optional keys of a hypothesis file: left out when empty
        lines += [f"### {name}", "",
                  f"*{m['statement']}*" + (f" (Sec {m['section']})" if m["section"] else ""),
                  "", *([f"- factor: {m['factor']}"] if m["factor"] else []),
                  f"- trials per arm: {trials_per_arm_text(m)}"
                  + (f", paired ({_pair_text(m)}; {m['pairs_used']} pairs "
                     "analysed)" if m["paired"] and len(m["arms"]) == 2 else ""),
                  *([f"- left out of the paired test, their partner missing or not "
                     f"measured: {', '.join(m['trials_without_pair'])}"]
                    if m.get("trials_without_pair") else []),
                  f"- verdict: **{m['verdict']}** (p = {m['test']['p_value']:.3g}, "
                  f"opposite direction p = {m['test']['p_value_opposite']:.3g})",
                  *(f"- over the rig's mechanisms: {text.removeprefix(f'{name}: ')}"
                    for text in conditions.get(name, [])),
                  *continuous_effect_lines(m), *loose_threshold_lines(m)]
        if _given(m["thesis"]):
            lines.append(f"- thesis (Sec 8-2): {m['thesis']['result']} — "
                         f"{m['thesis']['verdict'] or 'no verdict'}")
        run = m.get("run")
        if run:
            lines.append(f"- run: dataset {run['dataset']}, seed {run['seed']}, config "
                         f"{run['config_sha256'][:12]}")
        for arm, s in m["arms"].items():
            lines.append(
                f"- arm `{arm}` ({s['fz_mode']} F_z, overrides {s['policy'] or '{}'}): "
                f"{s['analysed']}/{s['trials']} analysed"
                + (f", {s['trials'] - s['not_measured']} with `{m['criterion']['measure']}` "
                   "measured (the others are not in the test)" if s.get("not_measured") else "")
                + f"; loosened {s['loosened']}, "
                f"extracted {s['extracted']}, gum damage {s['gum_damage']}, root fracture "
                f"{s['root_fracture']}; {_loose_by(s)}, slope ratio "
                f"{_num(s['slope_ratio_median'])}, F_y/F_z trend ratio "
                f"{_num(s['fy_trend_ratio_median'])}, residual |F_z| "
                f"{_num(s['fz_residual_N_median'])} N")
        if m["depends_on"]:
            lines.append("- the conclusion depends on: " + "; ".join(m["depends_on"]))
        lines.append("")
    if robustness:
        lines.append(robustness)
    return "\n".join(lines) + "\n"


def loose_threshold_lines(m: dict) -> list[str]:
    """The verdict with the loose ratio moved by ``fce.loose_margin`` either way
    (``metrics/fce/<h>.json`` → ``loose_threshold``; none for another criterion)."""
    s = m.get("loose_threshold")
    if not s:
        return []
    v = s["verdicts"]
    near = ", ".join(f"{arm} {n}" for arm, n in s["near"].items())
    says = ("holds" if s["holds"] else "does not hold")
    return [f"- the loose ratio moved by {margin_moved(s['margin'])} (about one tooth's "
            f"slope-ratio error): {v['low']} at {v['low_ratio']:.3g}, {v['high']} at "
            f"{v['high_ratio']:.3g}; the verdict {says} (teeth the slope ratio decides "
            f"within ±{s['margin']:g} of {m['loose_slope_ratio']:.3g}: {near})"]


def continuous_effect_lines(m: dict) -> list[str]:
    """The effect on the number behind the criterion, beside the exact test
    (``metrics/fce/<h>.json`` → ``continuous``; none for an observation)."""
    c = m.get("continuous")
    if not c:
        return []
    what = ("pseudo-median of the measure minus the threshold" if c["test"] ==
            "wilcoxon_one_sample" else "treatment − control")
    test = {"wilcoxon_one_sample": "Wilcoxon signed-rank", "wilcoxon_paired":
            "Wilcoxon signed-rank, paired", "mann_whitney": "Mann–Whitney"}[c["test"]]
    def num(v, none: str) -> str:   # non-finite values are null in the metrics
        return none if v is None else f"{v:+.3g}"

    return [f"- continuous effect on `{c['measure']}` ({what}, Hodges–Lehmann): "
            f"{num(c['estimate'], '–')}, {c['level']:.0%} interval "
            f"[{num(c['low'], '−∞')}, {num(c['high'], '+∞')}]; {test} p = "
            f"{c['p_value']:.3g} (predicted: {c['direction']} than 0) — {c['verdict']}"]


def _thesis_test(thesis: dict) -> str:
    t = thesis.get("test")
    if not t:
        return "no counts"
    counts = ", ".join(f"{c[0]}/{c[1]}" for c in thesis["counts"])
    return f"{counts}: {t['verdict']} (p = {t['p_value']:.3g}, {t['test']})"


def _loose_by(s: dict) -> str:
    """When an arm's teeth got loose: how many loosened (or came out first), of those
    whose slope was measured, and the Kaplan–Meier median primitive."""
    k, never = s.get("iterations_until_loose_reached"), s.get("iterations_until_loose_not_reached")
    if k is None or never is None:
        return f"median iterations until loose {_num(s['iterations_until_loose_median'])}"
    if not k + never:
        return "no tooth's slope measured, so no iterations until loose"
    km = s["iterations_until_loose_km_median"]
    median = (f"Kaplan–Meier median primitive {_num(km)}" if km is not None
              else "Kaplan–Meier median not reached")
    return (f"loose or out in {k}/{k + never} teeth ({median}; the others censored at their "
            "last primitive)")


def _num(v) -> str:
    return "–" if v is None else f"{v:.3g}"


def write_report(results: dict, out_dir: Path, header: dict[str, str] | None,
                 figures_dir: str, robustness: RobustnessResults | None = None
                 ) -> list[Path]:
    """Write ``fce.md`` (opening with ``header``, see :func:`markdown`) into ``out_dir``
    and its figures into ``out_dir/<figures_dir>/``; with ``robustness``, its section
    and each hypothesis's map (``robustness_<h>.png``, copied as written)."""
    written: list[tuple[str, plt.Figure]] = []
    working = _find_arm(results, lambda s: not s["policy"] and s["fz_mode"] == "periodic")
    if working:
        if len(results[working[0]]["commands"]):   # a lab's runs may come without it
            written.append(("fig8-5_tracking.png", tracking_figure(results, working)))
        s = _first_trial(results, working)
        written.append(("fig8-6_forces_contour.png", forces_figure(
            s, f"Fig 8-6: F_y and F_z, F_y–angle ({working[0]} / {working[1]})")))
    none = _find_arm(results, lambda s: s["fz_mode"] == "none")
    if none:
        written.append(("fig8-7_without_fz.png", forces_figure(
            _first_trial(results, none), f"Fig 8-7: without F_z control ({none[0]} / "
            f"{none[1]})", contour=False)))
    for name, r in results.items():
        modes = [s["fz_mode"] for s in r["metrics"]["arms"].values()]
        if len(modes) == 2 and "none" in modes and "periodic" in modes:
            written.append(("fig8-8_with_without_fz.png",
                            with_without_figure(results, name, list(r["metrics"]["arms"]))))
            break
    const = _find_arm(results, lambda s: s["fz_mode"] == "constant")
    if const:
        written.append(("fig8-9_constant_fz.png", forces_figure(
            _first_trial(results, const), f"Fig 8-9: constant F_z ({const[0]} / "
            f"{const[1]})", contour=False)))
    written.append(("fce_rates.png", rates_figure(results)))
    paths = [save(fig, out_dir / figures_dir / fname) for fname, fig in written]
    section, maps = "", []
    if robustness is not None:
        for name, src in robustness.figures.items():
            with atomic_path(out_dir / figures_dir / f"robustness_{name}.png") as tmp:
                tmp.write_bytes(src.read_bytes())
            maps.append(out_dir / figures_dir / f"robustness_{name}.png")
        section = report_section(robustness.summaries, robustness.plans,
                                 {name: f"{figures_dir}/robustness_{name}.png"
                                  for name in robustness.figures}, robustness.missing)
        section += "\n" + calibration_section(robustness.calibration,
                                              robustness.calibration_source,
                                              robustness.calibration_detail)
    with atomic_path(out_dir / "fce.md") as tmp:
        tmp.write_text(markdown(
            results, [f"{figures_dir}/{p.name}" for p in paths], header, section,
            {q["hypothesis"]: q["sentences"] for q in robustness.summaries}
            if robustness is not None else None), encoding="utf-8")
    return [*paths, *maps, out_dir / "fce.md"]
