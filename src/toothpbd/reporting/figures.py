"""Figures mirroring the thesis's figures (PNG, Agg backend, deterministic bytes)."""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from toothpbd.analysis.analyse import COLUMN
from toothpbd.analysis.frames import fit_circle
from toothpbd.io import atomic_path
from toothpbd.learning.gmr import gmr
from toothpbd.learning.policy import policy_data
from toothpbd.learning.reaction import reaction_data
from toothpbd.learning.segments import lingual_outward
from toothpbd.reporting.views import DemoView

PNG_METADATA = {"Software": None}


def save(fig: plt.Figure, path: str | os.PathLike[str]) -> Path:
    """Save ``fig`` atomically as PNG without a software stamp, and close it.

    The canvas is cropped to what is drawn (``bbox_inches="tight"``), so no axis
    label is cut off whatever the layout.
    """
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, metadata=PNG_METADATA, bbox_inches="tight",
                    pad_inches=0.1)
    plt.close(fig)
    return Path(path)


def cusum_cost(y: np.ndarray) -> np.ndarray:
    """The CUSUM statistic of Eq (4-11) for one change point after each sample,
    ``S_t = sqrt(t (n − t) / n) · |mean(y[:t]) − mean(y[t:])|`` over the whole
    signal, divided by its standard deviation (the statistic whose maxima
    :func:`toothpbd.analysis.segment.change_points` splits at), shape (n,).
    NaN at the ends, where one side is empty."""
    y = np.asarray(y, dtype=np.float64)
    n = len(y)
    t = np.arange(1, n)
    c = np.cumsum(y)
    left = c[:-1] / t
    right = (c[-1] - c[:-1]) / (n - t)
    out = np.full(n, np.nan)
    out[1:] = np.sqrt(t * (n - t) / n) * np.abs(left - right) / (np.std(y) or 1.0)
    return out


def _line_colours(ax, n: int, label: str, cmap: str = "viridis"):
    """``n`` colours of ``cmap`` and a colour bar that names them (1 … n)."""
    cm = plt.get_cmap(cmap, max(n, 2))
    sm = plt.cm.ScalarMappable(cmap=cm, norm=plt.Normalize(0.5, max(n, 1) + 0.5))
    ax.figure.colorbar(sm, ax=ax, label=label)
    return [cm(i) for i in range(n)]


def trend(t: np.ndarray, v: np.ndarray, window_s: float = 8.0) -> np.ndarray:
    """Centred moving average over ``window_s`` (the trend of Fig 3-4)."""
    dt = float(np.median(np.diff(t)))
    n = max(1, int(window_s / dt))
    return pd.Series(v).rolling(n, center=True, min_periods=n // 2).mean().to_numpy()


def handle_trajectory(view: DemoView) -> plt.Figure:
    """Fig 3-3: the handle in the tooth frame, with the rotation centre fitted per primitive."""
    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    p = view.position_all * 1000.0
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="tab:red", lw=0.6, label="handle (raw)")
    for prim in view.truth["primitives"]:
        m = view.primitive_mask(prim, "t_end_s")
        if m.sum() < 20:
            continue
        c, _ = fit_circle(view.position[m, 1], view.position[m, 2])
        x = view.position[m, 0].mean()
        ax.scatter([x * 1000], [c[0] * 1000], [c[1] * 1000], color="tab:blue", s=10)
    ax.scatter([], [], [], color="tab:blue", s=10, label="fitted centres (App B)")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_title(f"{view.demo_id}: handle trajectory, tooth frame")
    ax.legend(loc="upper left")
    return fig


def fy_against_fz(view: DemoView) -> plt.Figure:
    """Fig 3-4: F_y and F_z with their trends."""
    fig, ax = plt.subplots(figsize=(8, 4))
    t = view.t - view.t[0]
    ax.plot(t, view.fy, color="tab:blue", lw=0.5, alpha=0.7, label="F_y")
    ax.plot(t, view.fz, color="tab:red", lw=0.5, alpha=0.7, label="F_z")
    ax.plot(t, trend(view.t, view.fy), color="navy", ls="--", lw=2.0, label="F_y trend")
    ax.plot(t, trend(view.t, view.fz), color="darkred", ls="--", lw=2.0, label="F_z trend")
    leak = view.truth["demonstrator"]["sideways_leak"]
    ax.set_title(f"{view.demo_id}: F_y and F_z (sideways press: {'yes' if leak else 'no'})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("force [N]")
    ax.legend()
    return fig


def fz_all(views: list[DemoView]) -> plt.Figure:
    """Fig 6-5: F_z of every demonstration against time."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for v in views:
        ax.plot(v.t - v.t[0], v.fz, lw=0.5,
                label=f"{v.demo_id} ({v.truth['demonstrator']['fz_style']})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("F_z [N]")
    ax.set_title("Vertical force of the demonstrations")
    ax.legend(fontsize=6, ncol=2)
    return fig


def torque_angle(view: DemoView) -> plt.Figure:
    """Fig 5-3: T_x at the rotation centre against O_x, one colour per primitive."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    prims = view.truth["primitives"]
    cmap = plt.get_cmap("viridis", max(len(prims), 2))
    for i, prim in enumerate(prims):
        m = view.primitive_mask(prim)
        ax.plot(view.ox[m], view.tx[m], color=cmap(i), lw=0.8)
        if m.any():
            ax.annotate(str(i + 1), (view.ox[m][-1], view.tx[m][-1]), fontsize=6)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(1, len(prims)))
    fig.colorbar(sm, ax=ax, label="primitive")
    ax.set_xlabel("O_x [rad] (+ lingual)")
    ax.set_ylabel("T_x [Nm]")
    ax.set_title(f"{view.demo_id}: torque against angle")
    return fig


def demonstrate_figures(views: list[DemoView], out_dir: str | Path,
                        index: str | Path, link_dir: str) -> list[Path]:
    """The figures of the ``demonstrate`` stage: over the dataset (Fig 3-4 with and without
    sideways pressing, 6-5) in ``out_dir``, every demonstration's own (Fig 3-3, 3-4, 5-3)
    in ``out_dir/demos/<demo_id>/``, and a Markdown ``index`` of all of them, beside
    ``out_dir`` (which it names ``link_dir``)."""
    out = Path(out_dir)
    pig = [v for v in views if v.jaw == "pig"] or views
    leaking = [v for v in pig if v.truth["demonstrator"]["sideways_leak"]] or pig
    clean = [v for v in pig if not v.truth["demonstrator"]["sideways_leak"]]
    paths = [
        save(fy_against_fz(leaking[0]), out / "fig3-4_fy_fz_trend.png"),
        save(fz_all(pig), out / "fig6-5_fz_all.png"),
    ]
    if clean:
        paths.append(save(fy_against_fz(clean[0]), out / "fig3-4_fy_fz_no_leak.png"))
    plastic = [v for v in views if v.jaw == "plastic"]
    if plastic:
        paths.append(save(fz_all(plastic), out / "fig6-5_fz_all_plastic.png"))
    per_demo: dict[str, list[Path]] = {}
    for v in views:
        d = out / "demos" / v.demo_id
        per_demo[f"{v.demo_id} ({v.jaw})"] = [
            save(handle_trajectory(v), d / "fig3-3_handle_trajectory.png"),
            save(fy_against_fz(v), d / "fig3-4_fy_fz.png"),
            save(torque_angle(v), d / f"fig5-{3 if v.jaw == 'pig' else 4}_torque_angle.png"),
        ]
    index_path = Path(index)
    write_index("Figures of the demonstrate stage", {"the dataset": paths, **per_demo},
                out, index_path, link_dir)
    return paths + [f for figs in per_demo.values() for f in figs]


# ------------------------------------------------------------------ transform


def _demo_curves(ax, d, x: str, y: str, label: str) -> None:
    s = d.samples
    n = int(s["primitive"].max()) + 1
    cmap = plt.get_cmap("viridis", max(n, 2))
    for i in range(n):
        m = (s["primitive"] == i).to_numpy()
        ax.plot(s[x].to_numpy()[m], s[y].to_numpy()[m], color=cmap(i), lw=0.7)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(1, n))
    ax.figure.colorbar(sm, ax=ax, label=label)


def frames_figure(raw: pd.DataFrame, d) -> plt.Figure:
    """Fig 4-2: position and orientation in the robot frame and in the tooth frame."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex="col")
    t = raw["t_s"].to_numpy() - raw["t_s"].iloc[0]
    for c in ("x_m", "y_m", "z_m"):
        axes[0, 0].plot(t, raw[c], lw=0.6, label=c)
    for c in ("a_rad", "b_rad", "c_rad"):
        axes[1, 0].plot(t, raw[c], lw=0.6, label=c)
    ts = d.samples["t_s"].to_numpy() - raw["t_s"].iloc[0]
    for c in ("px_m", "py_m", "pz_m"):
        axes[0, 1].plot(ts, d.samples[c], lw=0.6, label=c)
    for c in ("ox_rad", "oy_rad", "oz_rad"):
        axes[1, 1].plot(ts, d.samples[c], lw=0.6, label=c)
    axes[0, 0].set_title("robot frame (raw)")
    axes[0, 1].set_title("tooth frame (trimmed, filtered)")
    axes[0, 0].set_ylabel("position [m]")
    axes[1, 0].set_ylabel("orientation [rad]")
    for ax in axes.flat:
        ax.legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{d.demo_id}: coordinate transformation (Eq (4-4), (4-5))")
    fig.tight_layout()
    return fig


def trimming_figure(d, resample_hz: float) -> plt.Figure:
    """Fig 4-3: the angle before trimming and the samples kept."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    full = d.raw["filtered_untrimmed"]
    t = d.raw["t"][0] + np.arange(len(full)) / resample_hz
    ax.plot(t - t[0], full[:, COLUMN["pz_m"]], color="tab:blue", lw=0.8,
            label="p_z, whole recording")
    kept = d.samples
    ax.plot(kept["t_s"] - t[0], kept["pz_m"], "x", color="tab:red", ms=2, label="kept")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("p_z [m]")
    ax.set_title(f"{d.demo_id}: trimming by sliding-window correlation (Sec 4-1-5)")
    ax.legend()
    return fig


def primitives_figure(d) -> plt.Figure:
    """Fig 4-4: primitives at direction changes; the velocity below."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    s = d.samples
    t = s["t_s"].to_numpy() - s["t_s"].iloc[0]
    a1.plot(t, s["ox_rad"], lw=0.8)
    starts = d.primitives["t_start_s"].to_numpy() - s["t_s"].iloc[0]
    a1.plot(starts, np.interp(starts, t, s["ox_rad"]), "rx", label="primitive start")
    a1.set_ylabel("O_x [rad]")
    a1.legend()
    a2.plot(t, s["ox_vel_rad_s"], lw=0.8)
    a2.plot(starts, np.interp(starts, t, s["ox_vel_rad_s"]), "rx")
    a2.set_ylabel("dO_x/dt [rad/s]")
    a2.set_xlabel("time [s]")
    a1.set_title(f"{d.demo_id}: segmentation at direction changes (Sec 4-3)")
    return fig


def changepoints_figure(d) -> plt.Figure:
    """Fig 4-6: change points of the angle against the plateau of the force."""
    fig, ax = plt.subplots(figsize=(9, 3.8))
    s = d.samples
    t0 = s["t_s"].iloc[0]
    t = s["t_s"].to_numpy() - t0
    ox = s["ox_rad"].to_numpy()
    fy = s["fy_N"].to_numpy()
    ax.plot(t, ox / np.abs(ox).max(), lw=0.8, label="O_x (normalised)")
    ax.plot(t, -fy / np.abs(fy).max(), lw=0.8, color="tab:green", label="−F_y (normalised)")
    cp = d.changepoints[d.changepoints["kind"] == "movement"]["t_s"].to_numpy() - t0
    ax.plot(cp, np.interp(cp, t, ox / np.abs(ox).max()), "rx", label="change point (Alg 1)")
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=7)
    ax.set_title(f"{d.demo_id}: change points (Eq (4-11), Alg 1)")
    return fig


def cracks_figure(d) -> plt.Figure:
    """Fig 4-7: unfiltered F_y and the detected cracks (shaded); below, the CUSUM cost of
    a change point in F_y (Eq (4-11)), whose local maxima the cracks stand out from."""
    fig, (ax, a2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1]})
    t_raw = d.raw["t"]
    lo, hi = d.raw["trim"]
    m = (t_raw >= lo) & (t_raw <= hi)
    fy = d.raw["values"][m, COLUMN["fy_N"]]
    t = t_raw[m] - lo
    ax.plot(t, fy, lw=0.5, label="F_y (unfiltered)")
    tc = d.changepoints[d.changepoints["kind"] == "crack"]["t_s"].to_numpy()
    ax.plot(tc - lo, np.interp(tc, t_raw[m], fy), "rv", label="crack")
    for x in tc - lo:
        for a in (ax, a2):
            a.axvspan(x - 0.5, x + 0.5, color="tab:red", alpha=0.15, lw=0)
    ax.set_ylabel("F_y [N]")
    ax.legend(fontsize=7)
    ax.set_title(f"{d.demo_id}: crack detection (Fig 4-7)")
    a2.plot(t, cusum_cost(fy), color="0.3", lw=0.8)
    a2.set_ylabel("CUSUM cost\n(Eq (4-11), F_y)")
    a2.set_xlabel("time [s]")
    return fig


def contour_figure(d, y: str, ylabel: str, title: str) -> plt.Figure:
    """Fig 5-1 / 5-3: F_y or T_x against the angle, one colour per primitive."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    _demo_curves(ax, d, "ox_rad", y, "primitive")
    ax.set_xlabel("O_x [rad] (+ lingual)")
    ax.set_ylabel(ylabel)
    ax.set_title(f"{d.demo_id}: {title}")
    return fig


def correlation_figure(names: list[str], r: np.ndarray) -> plt.Figure:
    """Table 4-1 as a heatmap."""
    fig, ax = plt.subplots(figsize=(9, 7.5))
    im = ax.imshow(r, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(len(names)), names, rotation=90, fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    for i in range(len(names)):
        for j in range(len(names)):
            # white on the dark cells (|r| > 0.5), black on the light ones
            ax.text(j, i, f"{r[i, j]:.2f}", ha="center", va="center", fontsize=7,
                    color="white" if abs(r[i, j]) > 0.5 else "black")
    fig.colorbar(im, ax=ax, label="r")
    ax.set_title("Correlation of the tooth-frame variables (Table 4-1)")
    fig.tight_layout()
    return fig


def cusum_figure(d) -> plt.Figure:
    """Fig 4-5: one change point of the position (p_z) by Eq (4-11): above, p_z and the
    force along the movement (F_y), normalised; below, the CUSUM cost, whose many local
    maxima (one per primitive) are what Alg 1 splits at."""
    s = d.samples
    t = s["t_s"].to_numpy() - s["t_s"].iloc[0]
    pz = s["pz_m"].to_numpy()
    fy = s["fy_N"].to_numpy()
    cost = cusum_cost(pz)
    k = int(np.nanargmax(cost))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    a1.plot(t, pz / np.abs(pz).max(), lw=0.8, label="p_z (normalised)")
    a1.plot(t, fy / np.abs(fy).max(), lw=0.8, color="tab:green", label="F_y (normalised)")
    a1.plot(t[k], pz[k] / np.abs(pz).max(), "rx", ms=9, mew=2, label="one change point")
    a1.legend(fontsize=7, loc="upper right")
    a1.set_title(f"{d.demo_id}: one change point of the position (Eq (4-11), Fig 4-5)")
    a2.plot(t, cost, color="0.3", lw=0.8)
    a2.plot(t[k], cost[k], "rx", ms=9, mew=2)
    a2.set_ylabel("CUSUM cost")
    a2.set_xlabel("time [s]")
    return fig


def _two_lines(x: np.ndarray, y: np.ndarray) -> int:
    """The breakpoint of the continuous two-segment line through (x, y) with the least
    squared error (searched over every interior sample)."""
    best, k_best = np.inf, len(x) // 2
    for k in range(3, len(x) - 3):
        basis = np.column_stack([np.ones_like(x), x, np.maximum(x - x[k], 0.0)])
        coef, res, *_ = np.linalg.lstsq(basis, y, rcond=None)
        sse = float(res[0]) if len(res) else float(np.sum((basis @ coef - y) ** 2))
        if sse < best:
            best, k_best = sse, k
    return k_best


def strain_stress_figure(d) -> plt.Figure:
    """Fig 5-2: one lingual primitive as a strain–stress curve: T_x against the angle on
    the way out, split where a continuous two-segment line fits it best into the
    elastic (blue, linear rise) and plastic (green) regions; the ultimate strength is
    the largest torque."""
    prims = d.primitives
    s = d.samples
    ling = prims[prims["side"] == "lingual"]
    fig, ax = plt.subplots(figsize=(6, 4.5))
    if len(ling):
        p = ling.iloc[len(ling) // 2]
        m = (s["t_s"] >= p["t_start_s"]) & (s["t_s"] <= p["t_end_s"])
        a = s["ox_rad"].to_numpy()[m]
        tq = s["tx_Nm"].to_numpy()[m]
        out = slice(0, int(np.argmax(a)) + 1)
        a, tq = a[out], tq[out]
        if len(a) >= 8:
            k = _two_lines(a, tq)
            ax.plot(a[:k + 1], tq[:k + 1], color="tab:blue", lw=2, label="elastic")
            ax.plot(a[k:], tq[k:], color="tab:green", lw=2, label="plastic")
            u = int(np.argmax(tq))
            ax.plot(a[u], tq[u], "r*", ms=12, label="ultimate strength")
            ax.legend(fontsize=8)
        ax.set_title(f"{d.demo_id}, lingual primitive {int(p['index'])}: strain–stress "
                     "(Fig 5-2)")
    ax.set_xlabel("O_x [rad] (strain)")
    ax.set_ylabel("T_x [Nm] (stress)")
    return fig


def _over_time(demos, column: str, ylabel: str, title: str) -> plt.Figure:
    """Fig 6-1 / 6-3: one variable against time for every demonstration, a panel per jaw."""
    jaws = sorted({d.jaw for d in demos})
    fig, axes = plt.subplots(1, len(jaws), figsize=(6 * len(jaws), 3.8), squeeze=False)
    for ax, jaw in zip(axes[0], jaws, strict=True):
        for d in [x for x in demos if x.jaw == jaw]:
            s = d.samples
            ax.plot(s["t_s"] - s["t_s"].iloc[0], s[column], lw=0.6, label=d.demo_id)
        ax.set_title(f"{jaw} jaw")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=6, ncol=2)
    fig.suptitle(title)
    return fig


def _extremes_by_tooth(demos, column: str, ylabel: str, title: str,
                       trend_window_s: float | None = None) -> plt.Figure:
    """Fig 6-2 / 6-4 / 6-6: per primitive the largest and smallest value of ``column``,
    grouped by tooth type (one group of columns each), one colour per demonstration,
    the primitive's index along each group; with ``trend_window_s`` a last group holds
    the largest and smallest value of each demonstration's trend (Fig 6-6)."""
    fig, ax = plt.subplots(figsize=(10, 4.2))
    teeth = sorted({d.tooth for d in demos})
    cmap = plt.get_cmap("tab20", max(len(demos), 2))
    x0, centres, names = 0.0, [], []
    width = max((int(d.samples["primitive"].max()) + 1 for d in demos), default=1)
    for tooth in teeth:
        for i, d in enumerate(demos):
            if d.tooth != tooth:
                continue
            g = d.samples[d.samples["primitive"] >= 0].groupby("primitive")[column]
            hi, lo = g.max().to_numpy(), g.min().to_numpy()
            x = x0 + np.arange(len(hi))
            c = cmap(i)
            ax.plot(x, hi, "^", color=c, ms=4, label=d.demo_id)
            ax.plot(x, lo, "v", color=c, ms=4)
        centres.append(x0 + width / 2)
        names.append(tooth)
        x0 += width + 3
    if trend_window_s is not None:
        for i, d in enumerate(demos):
            s = d.samples
            tr = trend(s["t_s"].to_numpy(), s[column].to_numpy(), trend_window_s)
            ax.plot([x0 + i * 0.3] * 2, [np.nanmax(tr), np.nanmin(tr)], "o", color=cmap(i),
                    ms=4)
        centres.append(x0 + len(demos) * 0.15)
        names.append("trend")
    ax.set_xticks(centres, names)
    ax.set_xlabel("tooth type (within a group: the primitive's index)")
    ax.set_ylabel(ylabel)
    ax.set_title(title + " (▲ largest, ▼ smallest per primitive)")
    ax.legend(fontsize=6, ncol=3, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def demo_figures(d, raw: pd.DataFrame, resample_hz: float, out_dir: Path) -> list[Path]:
    """The figures of one demonstration (Fig 4-2, 4-3, 4-4, 4-6, 4-7, 5-1, 5-3) into
    ``out_dir``."""
    out = Path(out_dir)
    return [
        save(frames_figure(raw, d), out / "fig4-2_frames.png"),
        save(trimming_figure(d, resample_hz), out / "fig4-3_trimming.png"),
        save(primitives_figure(d), out / "fig4-4_primitives.png"),
        save(changepoints_figure(d), out / "fig4-6_changepoints.png"),
        save(cracks_figure(d), out / "fig4-7_cracks.png"),
        save(contour_figure(d, "fy_N", "F_y [N]", "F_y against the angle (Fig 5-1)"),
             out / "fig5-1_fy_angle.png"),
        save(contour_figure(d, "tx_Nm", "T_x [Nm]", "torque against the angle (Fig 5-3)"),
             out / "fig5-3_tx_angle.png"),
    ]


def write_index(title: str, groups: dict[str, list[Path]], root: Path, path: Path,
                link_dir: str) -> Path:
    """A Markdown index of figures: one section per group, each figure (a file under
    ``root``) linked as ``<link_dir>/<its path under root>``, ``link_dir`` being where
    ``root`` lands beside ``path`` (its name once the stage's outputs are in place)."""
    lines = [f"# {title}", ""]
    for name, figures in groups.items():
        lines += [f"## {name}", ""]
        lines += [f"- [{f.stem}]({link_dir}/{f.relative_to(root).as_posix()})"
                  for f in figures]
        lines.append("")
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines), encoding="utf-8")
    return path


def transform_figures(result, raw_samples: pd.DataFrame, resample_hz: float,
                      out_dir: str | Path, index: str | Path, link_dir: str) -> list[Path]:
    """The figures of the ``transform`` stage: over the dataset (Table 4-1, Fig 4-5, 5-2,
    6-1 – 6-4, 6-6, and 4-7 of the demonstration with the most cracks) in ``out_dir``,
    every demonstration's own (:func:`demo_figures`) in ``out_dir/demos/<demo_id>/``,
    and a Markdown ``index`` of all of them, beside ``out_dir`` (named ``link_dir``)."""
    out = Path(out_dir)
    demos = result.demos
    pig = [d for d in demos if d.jaw == "pig"] or demos
    d = pig[0]
    cracked = max(demos, key=lambda x: len(x.cracks))
    paths = [
        save(correlation_figure(result.features["variables"], result.features["correlation"]),
             out / "table4-1_correlation.png"),
        save(cusum_figure(d), out / "fig4-5_cusum.png"),
        save(cracks_figure(cracked), out / "fig4-7_cracks.png"),
        save(strain_stress_figure(d), out / "fig5-2_strain_stress.png"),
        save(_over_time(demos, "ox_rad", "O_x [rad] (+ lingual)",
                        "Angle of the demonstrations against time (Fig 6-1)"),
             out / "fig6-1_angle_time.png"),
        save(_extremes_by_tooth(demos, "ox_rad", "O_x [rad]",
                                "Angle extremes per primitive by tooth type (Fig 6-2)"),
             out / "fig6-2_angle_extremes.png"),
        save(_over_time(demos, "tx_Nm", "T_x [Nm]",
                        "Torque of the demonstrations against time (Fig 6-3)"),
             out / "fig6-3_torque_time.png"),
        save(_extremes_by_tooth(demos, "tx_Nm", "T_x [Nm]",
                                "Torque extremes per primitive by tooth type (Fig 6-4)"),
             out / "fig6-4_torque_extremes.png"),
        save(_extremes_by_tooth(demos, "fz_N", "F_z [N]",
                                "F_z extremes per primitive by tooth type (Fig 6-6)",
                                trend_window_s=8.0),
             out / "fig6-6_fz_extremes.png"),
    ]
    per_demo: dict[str, list[Path]] = {}
    for x in demos:
        raw = raw_samples[raw_samples["demo_id"] == x.demo_id]
        per_demo[f"{x.demo_id} ({x.jaw}, {x.tooth})"] = demo_figures(
            x, raw, resample_hz, out / "demos" / x.demo_id)
    index_path = Path(index)
    write_index("Figures of the transform stage",
                {"the dataset": paths, **per_demo}, out, index_path, link_dir)
    return paths + [f for figs in per_demo.values() for f in figs]


# ----------------------------------------------------------------------- learn


def _band(ax, x, mean, var, color, label):
    sd = np.sqrt(np.maximum(var, 0.0))
    ax.fill_between(x, mean - 2 * sd, mean + 2 * sd, color=color, alpha=0.2)
    ax.plot(x, mean, color=color, lw=2, label=label)


def _side_panels(models: dict):
    """One panel per (jaw, side) in key order: yields (axis, key, value); returns the figure."""
    keys = sorted(models)
    fig, axes = plt.subplots(1, len(keys), figsize=(4 * len(keys), 3.5), squeeze=False)
    panels = [(ax, key, models[key]) for ax, key in zip(axes[0], keys, strict=True)]
    for ax, key, _ in panels:
        ax.set_title(f"{key[0]} {key[1]}")
    return fig, panels


def _finish(fig: plt.Figure, title: str) -> plt.Figure:
    fig.axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _newton_axis(ax, model) -> None:
    """A right-hand axis in newtons for a normalised F_z axis: F_z = min + v (max − min)
    with the model's range (the median over its primitives, Sec 6-2-2)."""
    lo, hi = model.fz_min_N, model.fz_max_N
    span = (hi - lo) or 1.0
    sec = ax.secondary_yaxis("right", functions=(lambda v: lo + v * span,
                                                 lambda f: (f - lo) / span))
    sec.set_ylabel("F_z [N]")


def policy_figure(policies: dict, which: int, ylabel: str, title: str) -> plt.Figure:
    """Fig 6-8 (angle), 6-9 (F_z against time): demonstrations and the GMR with ±2σ;
    F_z also in newtons (right axis)."""
    fig, panels = _side_panels(policies)
    t = np.linspace(0, 1, 100)
    for ax, _key, (model, segs) in panels:
        _X, info = policy_data(segs, 50)
        for curve in info["curves"]:
            ax.plot(curve[:, 0], curve[:, which], color="0.6", lw=0.4)
        mean, cov = (model.angle if which == 1 else model.fz_of_time)(t)
        _band(ax, t, mean[:, 0], cov[:, 0, 0], "tab:red", "GMR ±2σ")
        ax.set_xlabel("normalised time")
        ax.set_ylabel(ylabel)
        if which == 2:
            _newton_axis(ax, model)
    return _finish(fig, title)


def fz_angle_figure(policies: dict) -> plt.Figure:
    """Fig 6-10: F_z against the angle, normalised and in newtons (right axis)."""
    fig, panels = _side_panels(policies)
    a = np.linspace(0, 1, 100)
    for ax, _key, (model, _segs) in panels:
        mean, cov = model.fz_of_angle(a)
        _band(ax, a, mean[:, 0], cov[:, 0, 0], "tab:blue", "GMR ±2σ")
        ax.set_xlabel("normalised angle")
        ax.set_ylabel("normalised F_z")
        _newton_axis(ax, model)
    return _finish(fig, "Vertical force against the angle (Fig 6-10)")


def reaction_figure(reactions: dict) -> plt.Figure:
    """Fig 5-5: the learned reaction (normalised torque on normalised angle) per side."""
    fig, panels = _side_panels(reactions)
    x = np.linspace(0, 1, 100)
    for ax, _key, (model, segs) in panels:
        X, _ = reaction_data(segs, 50)
        ax.plot(X[:, 0], X[:, 1], ".", color="0.6", ms=1)
        mean, cov = gmr(model.cond, x[:, None])
        _band(ax, x, mean[:, 0], cov[:, 0, 0], "tab:green", "GMR ±2σ")
        ax.set_xlabel("angle / goal")
        ax.set_ylabel("torque / peak")
    return _finish(fig, "Tooth reaction model (Fig 5-5)")


def detector_figure(det, segments) -> plt.Figure:
    """Fig 6-11: the detector's density (left) and its firing on held-out primitives (right)."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    g = np.linspace(-1.0, 1.0, 120)
    G = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    dens = det.gmm.log_pdf(G).reshape(len(g), len(g))
    im = a1.imshow(dens, origin="lower", extent=[g[0], g[-1], g[0], g[-1]], vmin=-5,
                   cmap="magma", aspect="auto")
    fig.colorbar(im, ax=a1, label="log-likelihood")
    a1.set_xlabel("(θ_last − θ) / scale")
    a1.set_ylabel("(τ − τ_last) / scale")
    a1.set_title("detector model")
    cmap = plt.get_cmap("viridis", max(len(segments), 2))
    for i, (_p, s) in enumerate(segments):
        a, tq = lingual_outward(s)
        if len(a) < det.window:
            continue
        a2.plot(a, tq, color=cmap(i), lw=0.8)
        k = det.fires(a, tq)
        if k is not None:
            a2.plot(a[k], tq[k], "m+", ms=10)
    a2.set_xlabel("O_x [rad]")
    a2.set_ylabel("T_x [Nm]")
    a2.set_title("held-out lingual primitives (+: detector fires)")
    fig.suptitle("Ultimate-strength detector (Fig 6-11, Eq (6-1))")
    fig.tight_layout()
    return fig


def dmp_figure(example: dict, title: str) -> plt.Figure:
    """Fig 6-7: position, speed and acceleration of the DMP against the demonstration."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.5))
    t = example["t"]
    y = example["demo"]
    tr, yr, vr, ar = example["dmp"]
    v = np.gradient(y, t)
    a = np.gradient(v, t)
    for ax, demo, dmp, label in zip(axes, (y, v, a), (yr, vr, ar),
                                    ("normalised angle", "speed [1/s]", "acceleration [1/s²]"),
                                    strict=True):
        ax.plot(t, demo, color="tab:red", label="demonstration")
        ax.plot(tr, dmp, color="tab:blue", label="DMP (10 basis functions)")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(label)
    axes[0].plot(t, example["gmr"], color="tab:green", ls="--", label="GMR mean")
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def max_torque_figure(reactions: dict) -> plt.Figure:
    """Fig 5-6: what sets a primitive's largest torque, per jaw, on the side whose rules
    the reaction model learns (lingual): left, the slope of the T_x–angle contour
    against the previous primitive's largest torque, coloured by this one's largest
    torque; right, the largest torque against the slope, with the learned trend
    (``rules.max_torque_trend``, Sec 5-2-2)."""
    keys = sorted(k for k in reactions if k[1] == "lingual") or sorted(reactions)
    fig, axes = plt.subplots(len(keys), 2, figsize=(11, 4 * len(keys)), squeeze=False)
    for (a1, a2), key in zip(axes, keys, strict=True):
        model, segs = reactions[key]
        rows = sorted((p for p, _s in segs), key=lambda p: (p.demo_id, p.t_start_s))
        slope = np.array([abs(p.tx_slope_Nm_per_rad) for p in rows])
        torque = np.array([abs(p.peak_torque_Nm) for p in rows])
        prev = np.array([np.nan] + [abs(a.peak_torque_Nm) if a.demo_id == b.demo_id
                                    else np.nan for a, b in itertools.pairwise(rows)])
        sc = a1.scatter(prev, slope, c=torque, cmap="viridis", s=14)
        fig.colorbar(sc, ax=a1, label="largest torque [Nm]")
        a1.set_xlabel(f"previous {key[1]} primitive's largest torque [Nm]")
        a1.set_ylabel("T_x–angle slope [Nm/rad]")
        a1.set_title(f"{key[0]} {key[1]}: torque by slope and history", fontsize=9)
        a2.plot(slope, torque, ".", color="tab:blue", ms=5, label="primitives")
        trend_rule = (model.rules or {}).get("max_torque_trend")
        if trend_rule and len(slope):
            x = np.linspace(0.0, float(slope.max()), 50)
            a2.plot(x, trend_rule["intercept_Nm"] + trend_rule["per_slope_Nm_per_Nm_per_rad"] * x,
                    color="tab:red", label="learned trend (Sec 5-2-2)")
        a2.set_xlabel("T_x–angle slope [Nm/rad]")
        a2.set_ylabel("largest torque [Nm]")
        a2.legend(fontsize=7)
    fig.suptitle("Largest torque of a primitive (Fig 5-6)")
    fig.tight_layout()
    return fig


def learn_figures(policies, reactions, det, test_segments, examples, out_dir) -> list[Path]:
    """The figures of the ``learn_gmr`` stage (Fig 5-5, 5-6, 6-7 – 6-11 equivalents)."""
    out = Path(out_dir)
    paths = [
        save(reaction_figure(reactions), out / "fig5-5_reaction_model.png"),
        save(max_torque_figure(reactions), out / "fig5-6_max_torque.png"),
        save(policy_figure(policies, 1, "normalised angle", "Angle against time (Fig 6-8)"),
             out / "fig6-8_angle_time.png"),
        save(policy_figure(policies, 2, "normalised F_z", "F_z against time (Fig 6-9)"),
             out / "fig6-9_fz_time.png"),
        save(fz_angle_figure(policies), out / "fig6-10_fz_angle.png"),
    ]
    if det is not None:
        paths.append(save(detector_figure(det, test_segments), out / "fig6-11_detector.png"))
    if ("pig", "lingual") in examples:
        paths.append(save(dmp_figure(examples[("pig", "lingual")],
                                     "DMP against the demonstration, pig lingual (Fig 6-7)"),
                          out / "fig6-7_dmp.png"))
    return paths


# -------------------------------------------------------------------- simulate


def tracking_figure(result, jaw: str, trial: int = 0) -> plt.Figure:
    """Fig 8-1 / 8-3: the angle tracking its reference, detector firings marked; below,
    the tracking error (angle − reference), which is too small to see above."""
    tr = result.traces
    fig, (ax, a2) = plt.subplots(2, 1, figsize=(9, 5), sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1]})
    ax.plot(tr["t"], tr["theta"][:, trial], color="tab:blue", lw=2.5, alpha=0.45,
            label="angle", zorder=1)
    ax.plot(tr["t"], tr["ref"][:, trial], color="tab:red", lw=0.9, ls="--",
            label="reference", zorder=2)
    fired = np.flatnonzero(np.diff(tr["fired"][:, trial]) > 0) + 1
    if len(fired):
        ax.plot(tr["t"][fired], tr["theta"][fired, trial], "m+", ms=10, mew=2,
                label="ultimate strength detected", zorder=3)
    ax.set_ylabel("angle [rad] (+ lingual)")
    ax.set_title(f"Fig 8-{1 if jaw == 'plastic' else 3}: simulation, {jaw} jaw, trial {trial}")
    ax.legend(fontsize=7, loc="upper left")
    a2.plot(tr["t"], (tr["theta"][:, trial] - tr["ref"][:, trial]) * 1e3, color="0.3", lw=0.8)
    a2.axhline(0.0, color="tab:red", lw=0.6, ls="--")
    a2.set_ylabel("error [mrad]")
    a2.set_xlabel("time [s]")
    return fig


def sim_contour_figure(result, jaw: str, trial: int = 0) -> plt.Figure:
    """Fig 8-2 / 8-4: torque against angle, one colour per primitive."""
    tr = result.traces
    side = tr["side"][:, trial]
    prim = np.concatenate([[0], np.cumsum(np.diff(side) != 0)])
    fig, ax = plt.subplots(figsize=(6, 4.5))
    n = int(prim.max()) + 1
    cmap = plt.get_cmap("viridis", max(n, 2))
    for i in range(n):
        m = prim == i
        ax.plot(tr["theta"][m, trial], tr["torque"][m, trial], color=cmap(i), lw=0.8)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(1, n))
    fig.colorbar(sm, ax=ax, label="primitive")
    ax.set_xlabel("angle [rad] (+ lingual)")
    ax.set_ylabel("tooth torque [Nm]")
    ax.set_title(f"simulated tooth response, {jaw} jaw")
    return fig


def simulate_figures(results: dict, out_dir) -> list[Path]:
    out = Path(out_dir)
    paths = []
    names = {"plastic": ("fig8-1_tracking_plastic.png", "fig8-2_response_plastic.png"),
             "pig": ("fig8-3_tracking_pig.png", "fig8-4_response_pig.png")}
    for jaw, r in results.items():
        a, b = names[jaw]
        paths.append(save(tracking_figure(r, jaw), out / a))
        paths.append(save(sim_contour_figure(r, jaw), out / b))
    return paths
