"""Figures mirroring the thesis's figures (PNG, Agg backend, deterministic bytes)."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from .frames import fit_circle
from .io import atomic_path
from .views import DemoView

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
