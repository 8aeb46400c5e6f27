"""The target net of the kinematic mapping coloured by shear, locking angle on the colour bar."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexplan.plots import canvas
from flexplan.plots.drape import (
    MM,
    MOLD_EDGE,
    MOLD_FACE,
    mold_grid,
    prescribed_boundary,
    quads,
    set_3d_box,
)
from flexplan.plots.folder import PlanFolder


def _shear_colours(targets: dict[str, Any]) -> tuple[Any, Any, float]:
    """Colormap (red above the locking angle) and its 0..locking normalisation."""
    from matplotlib.colors import Normalize

    lock = float(targets.get("locking_angle_deg") or 45.0)
    cmap = canvas.colormap("viridis").with_extremes(over="tab:red", bad="white")
    return cmap, Normalize(0.0, lock), lock


def _colorbar(fig: Any, mappable: Any, ax: Any, lock: float) -> None:
    bar = fig.colorbar(mappable, ax=ax, extend="max", fraction=0.04, pad=0.03)
    bar.set_label("net shear angle [deg] (red: past locking)")
    bar.ax.axhline(lock, color="tab:red", lw=3)
    ticks = [float(t) for t in bar.get_ticks() if 0.0 <= t < lock - 0.05 * lock] + [lock]
    bar.set_ticks(ticks, labels=[f"{t:g}" for t in ticks[:-1]] + [f"{lock:g} locking"])
    bar.ax.get_yticklabels()[-1].set_color("tab:red")


def _nodes(targets: dict[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    net = targets.get("net")
    if not net:
        return None
    nodes = np.asarray(net["nodes"], dtype=float)
    shear = np.asarray(net["shear_deg"], dtype=float)
    return nodes, shear


def net_cells(folder: PlanFolder) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pieces ``(nodes (n, m, 3) [m], shear (n-1, m-1) [deg])`` to colour by shear.

    The kinematic net when there is one; for explicit targets one quad per gripper cell,
    its corners the targets, its colour the cell's shear from ``targets.json``.
    """
    got = _nodes(folder.targets)
    if got is not None:
        return [got]
    if folder.problem is None:
        return []
    T = folder.target_points()
    shear = list(folder.targets.get("cell_shear_deg", {}).values())
    out = []
    for n, (a, b, c, d) in enumerate(folder.problem.ply.grid.cells):
        nodes = np.array([[T[a], T[d]], [T[b], T[c]]])
        value = float(shear[n]) if n < len(shear) and shear[n] is not None else np.nan
        out.append((nodes, np.array([[value]])))
    return out


def _label_targets(ax: Any, folder: PlanFolder, plane: tuple[int, int]) -> None:
    T = folder.target_points() * MM
    a, b = plane
    ax.plot(T[:, a], T[:, b], "x", color="k", ms=7, mew=1.8, label="gripper targets")
    for gid, p in zip(folder.ids, T, strict=True):
        ax.annotate(gid, (p[a], p[b]), xytext=(5, 4), textcoords="offset points", fontsize=8)


def net_2d(folder: PlanFolder, path: Path) -> Path:
    """The strip's net nodes on the 2D mold, segments coloured by shear (zero in 2D)."""
    from matplotlib.collections import LineCollection

    fig = canvas.new_figure("target_net_2d")
    ax = fig.add_subplot(1, 1, 1)
    cmap, norm, lock = _shear_colours(folder.targets)
    if folder.problem is not None:
        s = folder.problem.surface
        x = np.linspace(*s.x_range, 400)
        ax.plot(x * MM, s.height(np.column_stack([x, 0 * x])) * MM, color=canvas.MOLD, lw=1,
                label="mold")
    got = _nodes(folder.targets)
    if got is not None:
        line = got[0][:, 0][:, [0, 2]] * MM
        segs = np.stack([line[:-1], line[1:]], axis=1)
        lc = LineCollection(segs, cmap=cmap, norm=norm, linewidths=5, label="target net")
        lc.set_array(np.zeros(len(segs)))  # a strip does not shear
        ax.add_collection(lc)
        ax.plot(line[:, 0], line[:, 1], ".", color="k", ms=2)
        _colorbar(fig, lc, ax, lock)
    _label_targets(ax, folder, (0, 2))
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("z [mm]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("target net (kinematic mapping): fabric arc length kept on the mold; "
                 "a 2D strip has no shear", fontsize=10)
    return canvas.save(fig, path, reserve=canvas.colormap_samples(cmap))


def _cell_outline(folder: PlanFolder) -> list[np.ndarray]:
    T = folder.target_points()
    if folder.problem is None:
        return []
    return [T[[*c, c[0]]] for c in folder.problem.ply.grid.cells]


def _plan_view(fig: Any, ax: Any, folder: PlanFolder,
               pieces: list[tuple[np.ndarray, np.ndarray]], cmap: Any, norm: Any,
               lock: float) -> None:
    mesh = None
    for nodes, shear in pieces:
        mesh = ax.pcolormesh(nodes[..., 0] * MM, nodes[..., 1] * MM,
                             np.ma.masked_invalid(shear), cmap=cmap, norm=norm, shading="flat")
    if folder.problem is not None:
        s = folder.problem.surface
        X, Y = np.meshgrid(np.linspace(*s.x_range, 120), np.linspace(*s.y_range, 120))
        Z = s.height(np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
        cs = ax.contour(X * MM, Y * MM, Z * MM, levels=12, colors="0.6", linewidths=0.6)
        ax.clabel(cs, fontsize=6, fmt="%.0f")
    outline = prescribed_boundary(folder)
    if outline is not None:
        ax.plot(outline[:, 0] * MM, outline[:, 1] * MM, "--", color=canvas.BOUNDARY, lw=1.2,
                label="prescribed boundary")
    for ring in _cell_outline(folder):
        ax.plot(ring[:, 0] * MM, ring[:, 1] * MM, color="k", lw=0.8, ls=":")
    cells = folder.targets.get("cell_shear_deg", {})
    if folder.problem is not None:
        T = folder.target_points()
        for (cid, ang), c in zip(cells.items(), folder.problem.ply.grid.cells, strict=False):
            m = T[list(c)].mean(axis=0) * MM
            ax.text(m[0], m[1], f"{cid}\n{ang:.1f} deg", ha="center", va="center", fontsize=8,
                    bbox={"fc": "white", "alpha": 0.7, "lw": 0})
    _label_targets(ax, folder, (0, 1))
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.legend(loc="lower left", fontsize=7)
    top = max((float(np.nanmax(sh)) for _, sh in pieces if np.isfinite(sh).any()), default=0.0)
    ax.set_title(f"plan view; max shear {top:.1f} deg", fontsize=9)
    _colorbar(fig, mesh, ax, lock)


def net_3d(folder: PlanFolder, path: Path) -> Path:
    """Plan view and 3D view of the target net coloured by shear (3D molds)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = canvas.new_figure("target_net_3d")
    cmap, norm, lock = _shear_colours(folder.targets)
    pieces = net_cells(folder)
    ax = fig.add_axes((0.06, 0.1, 0.36, 0.78))
    if not pieces:
        ax.text(0.5, 0.5, "no target net to draw", ha="center", transform=ax.transAxes)
        return canvas.save(fig, path)
    _plan_view(fig, ax, folder, pieces, cmap, norm, lock)
    ax3 = canvas.add_3d(fig, rect=(0.56, 0.02, 0.44, 0.9), computed_zorder=False)
    q = np.concatenate([quads(nodes) for nodes, _ in pieces])
    colours = cmap(norm(np.nan_to_num(np.concatenate([sh.ravel() for _, sh in pieces]),
                                      nan=0.0)))
    allnodes = np.concatenate([nodes.reshape(-1, 3) for nodes, _ in pieces])
    x0, x1 = np.nanmin(allnodes[:, 0]) - 0.02, np.nanmax(allnodes[:, 0]) + 0.02
    y0, y1 = np.nanmin(allnodes[:, 1]) - 0.02, np.nanmax(allnodes[:, 1]) + 0.02
    z = (float(np.nanmin(allnodes[:, 2])), float(np.nanmax(allnodes[:, 2])))
    if folder.problem is not None:
        s = folder.problem.surface
        box = (max(x0, s.x_range[0]), min(x1, s.x_range[1]),
               max(y0, s.y_range[0]), min(y1, s.y_range[1]))
        mold = mold_grid(s, box, quad=0.015)
        mq = quads(mold)
        ax3.add_collection3d(Poly3DCollection(mq * MM, facecolors=MOLD_FACE,
                                              edgecolors=MOLD_EDGE, linewidths=0.2, zorder=1))
        z = (min(z[0], float(mold[..., 2].min())), max(z[1], float(mold[..., 2].max())))
    else:
        box = (x0, x1, y0, y1)
    ax3.add_collection3d(Poly3DCollection(q * MM, facecolors=colours, edgecolors=colours,
                                          linewidths=0.2, zorder=2))
    T = folder.target_points() * MM
    ax3.plot(*T.T, "x", color="k", ms=6, mew=1.5, zorder=5)
    set_3d_box(ax3, box, z)
    ax3.view_init(elev=32, azim=-120)
    ax3.tick_params(labelsize=6)
    ax3.set_title("on the mold", fontsize=9)
    how = {"kinematic": "kinematic mapping"}.get(folder.targets.get("method", ""),
                                                 f"{folder.targets.get('method', '?')} targets")
    fig.suptitle(f"target net ({how}), coloured by shear angle", fontsize=10)
    return canvas.save(fig, path, reserve=canvas.colormap_samples(cmap))


def net_figure(folder: PlanFolder, path: Path) -> Path:
    """The target-net figure of a 2D or a 3D plan."""
    return net_2d(folder, path) if folder.is_2d else net_3d(folder, path)
