"""Figures like the paper's: Fig 2-3 (ankle and hip, generated vs human) and Fig 13 (ZMP
between the stability margins).  Rendered off-screen (matplotlib's Agg backend)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def trajectories_figure(columns: dict, human: dict, title: str):
    """Ankle (Fig 2) and hip (Fig 3) x and y against time, generated and scaled human."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    t = columns["time"]
    for row, part in enumerate(("ankle_r", "hip")):
        for col, axis in enumerate(("x", "y")):
            ax = axes[row, col]
            ax.plot(t, columns[f"{part}_{axis}"], label="generated")
            ax.plot(t, human[f"{part}_{axis}"], "--", label="human (scaled)")
            name = "right ankle" if part == "ankle_r" else "hip"
            ax.set_ylabel(f"{name} {axis} (m)")
            ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    axes[0, 0].legend()
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def zmp_figure(columns: dict, title: str, extra: dict | None = None):
    """ZMP between the support polygon's edges (Fig 13)."""
    fig, ax = plt.subplots(figsize=(10, 4))
    t = columns["time"]
    ax.fill_between(t, columns["support_min_x"], columns["support_max_x"], color="0.85", label="support polygon")
    ax.plot(t, columns["support_min_x"], color="0.4", lw=0.8)
    ax.plot(t, columns["support_max_x"], color="0.4", lw=0.8)
    ax.plot(t, columns["zmp_x"], color="C3", label="ZMP (Eq 6)")
    for label, values in (extra or {}).items():
        ax.plot(t, values, lw=1.0, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("x (m)")
    ax.set_title(title)
    ax.legend(loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


JOINT_LABELS = {"hip": "hip flexion", "knee": "knee flexion", "ankle": "ankle dorsiflexion"}


def torques_figure(table: dict, joints, title: str):
    """Joint torques against time (the paper's Fig 6)."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    t = table["time"]
    for ax, part in zip(axes, ("ankle", "knee", "hip")):
        for leg, style in (("r", "-"), ("l", "--")):
            ax.plot(t, table[f"tau_{part}_{leg}"], style, label=f"{part}_{leg}")
        ax.set_ylabel(f"{part} torque (N.m)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def angles_figure(table: dict, names, title: str, reference_suffix: str = "_ref", ylabel: str = "angle (rad)"):
    """Reference against real angles, one panel per name (the paper's Fig 8-12)."""
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 1.9 * len(names)), sharex=True)
    t = table["time"]
    for ax, name in zip(axes, names):
        ax.plot(t, table[f"{name}{reference_suffix}"], "--", color="0.3", label="reference")
        ax.plot(t, table[name], color="C0", label="real")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.supylabel(ylabel)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def surface_figure(surface, name: str):
    """The stability surface over (xed, xsd) (the paper's Fig 7): the real motion's minimum ZMP
    margin, with the planned pattern's margin as contours and each candidate's fate marked."""
    import numpy as np

    xed = np.unique(surface["xed_m"].to_numpy())
    xsd = np.unique(surface["xsd_m"].to_numpy())
    real = np.full((len(xed), len(xsd)), np.nan)
    planned = np.full_like(real, np.nan)
    for _, r in surface.iterrows():
        i, j = np.searchsorted(xed, r["xed_m"]), np.searchsorted(xsd, r["xsd_m"])
        real[i, j] = r["margin_real_m"] * 1000
        planned[i, j] = r["margin_planned_m"] * 1000
    fig, ax = plt.subplots(figsize=(7.5, 6))
    limit = np.nanmax(np.abs(real)) if np.isfinite(real).any() else 1.0
    mesh = ax.pcolormesh(xsd * 100, xed * 100, real, cmap="RdYlGn", vmin=-limit, vmax=limit, shading="nearest")
    fig.colorbar(mesh, ax=ax, label="min ZMP margin of the real motion (mm)")
    if np.isfinite(planned).sum() > 3:
        levels = ax.contour(xsd * 100, xed * 100, planned, levels=[-10, 0, 5, 10], colors="0.2", linewidths=0.8)
        ax.clabel(levels, fmt="planned %d mm", fontsize=7)
    markers = {"unreachable": "x", "unstable_pattern": ".", "tracking_failed": "v", "sizing_failed": "s",
               "fallen": "v", "fmu_error": "*", "unstable_real": "o", "stable": "^"}
    for status, marker in markers.items():
        rows = surface[surface["status"] == status]
        if len(rows):
            ax.scatter(rows["xsd_m"] * 100, rows["xed_m"] * 100, marker=marker, s=18, color="k",
                       facecolors="none" if marker in "os^v" else None, label=status)
    finite = surface[surface["status"] == "stable"]
    if len(finite):
        best = finite.loc[finite["margin_real_m"].idxmax()]
        ax.scatter([best["xsd_m"] * 100], [best["xed_m"] * 100], marker="*", s=220, color="gold", edgecolor="k",
                   label="best", zorder=5)
    ax.set_xlabel("xsd (cm)")
    ax.set_ylabel("xed (cm)")
    ax.set_title(f"{name}: stability of the real motion over (xed, xsd)")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    return fig
