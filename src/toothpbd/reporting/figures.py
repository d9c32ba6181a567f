"""Figures mirroring the thesis's figures (PNG, Agg backend, deterministic bytes)."""

from __future__ import annotations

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
    """Save ``fig`` atomically as PNG without a software stamp, and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, metadata=PNG_METADATA)
    plt.close(fig)
    return Path(path)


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
    ax.plot(t, view.fy, color="tab:blue", lw=0.5, label="F_y")
    ax.plot(t, view.fz, color="tab:red", lw=0.5, label="F_z")
    ax.plot(t, trend(view.t, view.fy), color="tab:green", ls="--", label="trend")
    ax.plot(t, trend(view.t, view.fz), color="tab:green", ls="--")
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


def demonstrate_figures(views: list[DemoView], out_dir: str | Path) -> list[Path]:
    """The figures of the ``demonstrate`` stage (Fig 3-3, 3-4, 5-3, 6-5 equivalents)."""
    out = Path(out_dir)
    pig = [v for v in views if v.jaw == "pig"] or views
    leaking = [v for v in pig if v.truth["demonstrator"]["sideways_leak"]] or pig
    clean = [v for v in pig if not v.truth["demonstrator"]["sideways_leak"]]
    paths = [
        save(handle_trajectory(pig[0]), out / "fig3-3_handle_trajectory.png"),
        save(fy_against_fz(leaking[0]), out / "fig3-4_fy_fz_trend.png"),
        save(torque_angle(pig[0]), out / "fig5-3_torque_angle_pig.png"),
        save(fz_all(pig), out / "fig6-5_fz_all.png"),
    ]
    if clean:
        paths.append(save(fy_against_fz(clean[0]), out / "fig3-4_fy_fz_no_leak.png"))
    plastic = [v for v in views if v.jaw == "plastic"]
    if plastic:
        paths.append(save(torque_angle(plastic[0]), out / "fig5-4_torque_angle_plastic.png"))
    return paths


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
    """Fig 4-7: unfiltered F_y and the detected cracks."""
    fig, ax = plt.subplots(figsize=(9, 3.5))
    t_raw = d.raw["t"]
    lo, hi = d.raw["trim"]
    m = (t_raw >= lo) & (t_raw <= hi)
    fy = d.raw["values"][m, COLUMN["fy_N"]]
    ax.plot(t_raw[m] - lo, fy, lw=0.5, label="F_y (unfiltered)")
    tc = d.changepoints[d.changepoints["kind"] == "crack"]["t_s"].to_numpy()
    ax.plot(tc - lo, np.interp(tc, t_raw[m], fy), "rv", label="crack")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("F_y [N]")
    ax.legend()
    ax.set_title(f"{d.demo_id}: crack detection (Fig 4-7)")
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
    fig, ax = plt.subplots(figsize=(7, 6))
    im = ax.imshow(r, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(len(names)), names, rotation=90, fontsize=7)
    ax.set_yticks(range(len(names)), names, fontsize=7)
    for i in range(len(names)):
        for j in range(len(names)):
            ax.text(j, i, f"{r[i, j]:.2f}", ha="center", va="center", fontsize=5)
    fig.colorbar(im, ax=ax, label="r")
    ax.set_title("Correlation of the tooth-frame variables (Table 4-1)")
    fig.tight_layout()
    return fig


def transform_figures(result, raw_samples: pd.DataFrame, resample_hz: float,
                      out_dir: str | Path) -> list[Path]:
    """The figures of the ``transform`` stage (Fig 4-2, 4-3, 4-4, 4-6, 4-7, 5-1, 5-3)."""
    out = Path(out_dir)
    demos = result.demos
    pig = [d for d in demos if d.jaw == "pig"] or demos
    d = pig[0]
    raw = raw_samples[raw_samples["demo_id"] == d.demo_id]
    cracked = max(demos, key=lambda x: len(x.cracks))
    paths = [
        save(frames_figure(raw, d), out / "fig4-2_frames.png"),
        save(trimming_figure(d, resample_hz), out / "fig4-3_trimming.png"),
        save(primitives_figure(d), out / "fig4-4_primitives.png"),
        save(changepoints_figure(d), out / "fig4-6_changepoints.png"),
        save(cracks_figure(cracked), out / "fig4-7_cracks.png"),
        save(contour_figure(d, "fy_N", "F_y [N]", "F_y against the angle (Fig 5-1)"),
             out / "fig5-1_fy_angle.png"),
        save(contour_figure(d, "tx_Nm", "T_x [Nm]", "torque against the angle (Fig 5-3)"),
             out / "fig5-3_tx_angle.png"),
        save(correlation_figure(result.features["variables"], result.features["correlation"]),
             out / "table4-1_correlation.png"),
    ]
    plastic = [x for x in demos if x.jaw == "plastic"]
    if plastic:
        paths.append(save(contour_figure(plastic[0], "tx_Nm", "T_x [Nm]",
                                         "torque against the angle (Fig 5-4)"),
                          out / "fig5-4_tx_angle_plastic.png"))
    return paths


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


def policy_figure(policies: dict, which: int, ylabel: str, title: str) -> plt.Figure:
    """Fig 6-8 (angle), 6-9 (F_z against time): demonstrations and the GMR with ±2σ."""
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
    return _finish(fig, title)


def fz_angle_figure(policies: dict) -> plt.Figure:
    """Fig 6-10: F_z against the angle."""
    fig, panels = _side_panels(policies)
    a = np.linspace(0, 1, 100)
    for ax, _key, (model, _segs) in panels:
        mean, cov = model.fz_of_angle(a)
        _band(ax, a, mean[:, 0], cov[:, 0, 0], "tab:blue", "GMR ±2σ")
        ax.set_xlabel("normalised angle")
        ax.set_ylabel("normalised F_z")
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


def learn_figures(policies, reactions, det, test_segments, examples, out_dir) -> list[Path]:
    """The figures of the ``learn_gmr`` stage (Fig 5-5, 6-8, 6-9, 6-10, 6-11 equivalents)."""
    out = Path(out_dir)
    paths = [
        save(reaction_figure(reactions), out / "fig5-5_reaction_model.png"),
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
    """Fig 8-1 / 8-3: the angle tracking its reference; detector firings marked."""
    tr = result.traces
    fig, ax = plt.subplots(figsize=(9, 3.5))
    ax.plot(tr["t"], tr["ref"][:, trial], color="tab:red", lw=0.8, label="reference")
    ax.plot(tr["t"], tr["theta"][:, trial], color="tab:blue", lw=0.8, label="angle")
    fired = np.flatnonzero(np.diff(tr["fired"][:, trial]) > 0) + 1
    if len(fired):
        ax.plot(tr["t"][fired], tr["theta"][fired, trial], "m+", ms=10,
                label="ultimate strength detected")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angle [rad]")
    ax.set_title(f"simulation, {jaw} jaw, trial {trial}")
    ax.legend(fontsize=7)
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
