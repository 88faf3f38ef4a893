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
    """The stability surface over (xed, xsd) (the paper's Fig 7): the planned pattern's minimum ZMP
    margin beside the real motion's, each candidate's fate marked on the second."""
    import numpy as np

    xed = np.unique(surface["xed_m"].to_numpy())
    xsd = np.unique(surface["xsd_m"].to_numpy())
    grids = {}
    for column in ("margin_planned_m", "margin_real_m"):
        g = np.full((len(xed), len(xsd)), np.nan)
        for _, r in surface.iterrows():
            g[np.searchsorted(xed, r["xed_m"]), np.searchsorted(xsd, r["xsd_m"])] = r[column] * 1000
        grids[column] = g
    planned = grids["margin_planned_m"]
    limit = np.nanmax(np.abs(planned)) if np.isfinite(planned).any() else 1.0
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.2), sharey=True)
    for ax, (column, title) in zip(axes, (("margin_planned_m", "planned pattern"), ("margin_real_m", "real motion"))):
        # the colour scale is the planned margins'; a real margin beyond it saturates
        mesh = ax.pcolormesh(xsd * 100, xed * 100, np.clip(grids[column], -limit, limit), cmap="RdYlGn",
                             vmin=-limit, vmax=limit, shading="nearest")
        ax.set_xlabel("xsd (cm)")
        ax.set_title(f"{title}: min ZMP margin (mm)")
    axes[0].set_ylabel("xed (cm)")
    fig.colorbar(mesh, ax=axes, label="min ZMP margin (mm), clipped to the planned range")
    ax = axes[1]
    markers = {"unreachable": "x", "unstable_pattern": ".", "tracking_failed": "v", "sizing_failed": "s",
               "fallen": "v", "fmu_error": "*", "fmu_crash": "*", "fmu_timeout": "*", "error": "*",
               "unstable_real": "o", "stable": "^"}
    for status, marker in markers.items():
        rows = surface[surface["status"] == status]
        if len(rows):
            ax.scatter(rows["xsd_m"] * 100, rows["xed_m"] * 100, marker=marker, s=18, color="k", label=status)
    stable = surface[surface["status"] == "stable"]
    if len(stable):
        best = stable.loc[stable["margin_real_m"].idxmax()]
        ax.scatter([best["xsd_m"] * 100], [best["xed_m"] * 100], marker="*", s=240, color="gold", edgecolor="k",
                   label="best", zorder=5)
    if ax.get_legend_handles_labels()[0]:  # (a status without a marker would leave it empty: a warning on stderr)
        ax.legend(loc="upper right", fontsize=7)
    fig.suptitle(f"{name}: stability over (xed, xsd)")
    return fig
