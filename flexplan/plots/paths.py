"""Every gripper's path through the waypoints: 3D view, plan view, distance to target."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexplan.plots import canvas
from flexplan.plots.drape import MM, _panel_box, gripper_circle, mold_grid, set_3d_box
from flexplan.plots.folder import PlanFolder


def _colours(n: int) -> list[Any]:
    cmap = canvas.colormap("tab10")
    return [cmap(i % 10) for i in range(n)]


def _distance_panel(ax: Any, folder: PlanFolder, colours: list[Any]) -> None:
    P, T = folder.positions(), folder.target_points()
    k = np.arange(len(P))
    d = np.linalg.norm(P - T[None], axis=2) * MM
    for i, gid in enumerate(folder.ids):
        ax.plot(k, d[:, i], color=colours[i], lw=1.2, label=gid)
    ax.set_xlabel("iteration (waypoint k)")
    ax.set_ylabel("distance to target [mm]")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    err = folder.plan["quality"].get("max_target_error_m")
    if err is not None:
        ax.set_title(f"final max target error {err * MM:.2f} mm", fontsize=9)


def paths_2d(folder: PlanFolder, path: Path) -> Path:
    """Paths in the x-z plane over the mold, height above the mold, distance to target."""
    fig = canvas.new_figure("paths")
    colours = _colours(len(folder.ids))
    P, T = folder.positions(), folder.target_points()
    grid = fig.add_gridspec(1, 3, width_ratios=(1.8, 1, 1))
    ax = fig.add_subplot(grid[0])
    ax2 = fig.add_subplot(grid[1])
    k = np.arange(len(P))
    if folder.problem is not None:
        s = folder.problem.surface
        x = np.linspace(*s.x_range, 400)
        ax.plot(x * MM, s.height(np.column_stack([x, 0 * x])) * MM, color=canvas.MOLD, lw=1.4)
        gap = P[..., 2] - s.height(P[..., :2].reshape(-1, 2)).reshape(P.shape[:2])
        for i, gid in enumerate(folder.ids):
            ax2.plot(k, gap[:, i] * MM, color=colours[i], lw=1.2, label=gid)
        ax2.set_ylabel("gripper height above the mold [mm]")
    for i, gid in enumerate(folder.ids):
        ax.plot(P[:, i, 0] * MM, P[:, i, 2] * MM, ".-", color=colours[i], ms=2.5, lw=0.8,
                label=gid)
        ax.plot(*(P[0, i, [0, 2]] * MM), "o", mfc="none", color=colours[i], ms=7)
        ax.plot(*(T[i, [0, 2]] * MM), "x", color=colours[i], ms=8, mew=1.8)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("z [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("paths in the x-z plane (o start, x target)", fontsize=9)
    ax2.set_xlabel("iteration (waypoint k)")
    ax2.grid(alpha=0.3)
    if folder.problem is not None:
        ax2.legend(fontsize=7)
    _distance_panel(fig.add_subplot(grid[2]), folder, colours)
    fig.suptitle(f"gripper paths: {folder.plan.get('strategy', '?')} drape, "
                 f"{len(P) - 1} iterations", fontsize=10)
    fig.subplots_adjust(left=0.05, right=0.98, wspace=0.3)
    return canvas.save(fig, path)


def paths_3d(folder: PlanFolder, path: Path) -> Path:
    """Paths in 3D over the mold and in plan view, and the distance to each target."""
    fig = canvas.new_figure("paths")
    colours = _colours(len(folder.ids))
    P, T = folder.positions(), folder.target_points()
    ax = canvas.add_3d(fig, 1, 3, 1, computed_zorder=False)
    ax2 = fig.add_subplot(1, 3, 2)
    box = _panel_box(folder)
    z = (float(P[..., 2].min()), float(P[..., 2].max()))
    if folder.problem is not None:
        s = folder.problem.surface
        mold = mold_grid(s, box, quad=0.02)
        ax.plot_wireframe(*(mold * MM).transpose(2, 0, 1), color="0.7", lw=0.4)
        z = (min(z[0], float(mold[..., 2].min())), z[1])
        X, Y = mold[..., 0], mold[..., 1]
        cs = ax2.contour(X * MM, Y * MM, mold[..., 2] * MM, levels=10, colors="0.65",
                         linewidths=0.6)
        ax2.clabel(cs, fontsize=6, fmt="%.0f")
    diameter = folder.problem.ply.grid.diameter if folder.problem else 0.04
    for i, gid in enumerate(folder.ids):
        c = colours[i]
        ax.plot(*(P[:, i] * MM).T, ".-", color=c, ms=1.5, lw=0.9, label=gid, zorder=3)
        ax.plot(*(T[i] * MM)[:, None], "x", color=c, ms=6, mew=1.5, zorder=4)
        ax2.plot(P[:, i, 0] * MM, P[:, i, 1] * MM, ".-", color=c, ms=2, lw=0.8, label=gid)
        ax2.plot(*(P[0, i, :2] * MM), "o", mfc="none", color=c, ms=6)
        ring = gripper_circle(T[i], diameter) * MM
        ax2.plot(ring[:, 0], ring[:, 1], color=c, lw=0.8)
        ax2.plot(*(T[i, :2] * MM), "x", color=c, ms=7, mew=1.5)
    set_3d_box(ax, box, z)
    ax.view_init(elev=28, azim=-120)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("3D view (x target)", fontsize=9)
    ax2.set_aspect("equal")
    ax2.set_xlabel("x [mm]")
    ax2.set_ylabel("y [mm]")
    ax2.grid(alpha=0.3)
    ax2.set_title("plan view (o start, x target, circle: gripper at target)", fontsize=9)
    _distance_panel(fig.add_subplot(1, 3, 3), folder, colours)
    fig.suptitle(f"gripper paths: {folder.plan.get('strategy', '?')} drape, "
                 f"{len(P) - 1} iterations", fontsize=10)
    fig.subplots_adjust(left=0.02, right=0.98, wspace=0.25)
    return canvas.save(fig, path)


def paths_figure(folder: PlanFolder, path: Path) -> Path:
    """The gripper-path figure of a 2D or a 3D plan."""
    return paths_2d(folder, path) if folder.is_2d else paths_3d(folder, path)
