"""The drape sequence: the ply at chosen waypoints over the mold (paper Figs. 9, 15, 17, 18)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from flexplan.geometry.surface import Surface
from flexplan.plots import canvas
from flexplan.plots.folder import PlanFolder
from flexplan.plots.shapes import (
    PlyShape,
    mold_points,
    patch_shear_deg,
    ply_shape,
    strip_curve,
)

MM = 1e3  # figures are in millimetres
#: Extra mold drawn around the ply in a 3D panel [m].
MOLD_MARGIN = 0.03
#: Approximate size of the mold quads of a 3D panel [m]; close to the ply's quads so
#: the single depth-sorted collection orders them sensibly.
MOLD_QUAD = 0.012
#: Face and edge colour of the mold in 3D panels (light, as in the paper's Figs. 17, 18).
MOLD_FACE = (0.86, 0.86, 0.86, 1.0)
MOLD_EDGE = (0.78, 0.78, 0.78, 1.0)
#: Height of one row of 3D drape panels [px].
PANEL_ROW_PX = 400
#: Lift of lines drawn on the mold so the surface does not swallow them [m].
LINE_LIFT = 5e-4


def shapes_at(folder: PlanFolder, frames: list[int]) -> list[PlyShape]:
    """Re-simulated ply at each waypoint of ``frames`` (empty without the problem)."""
    if folder.problem is None:
        return []
    return [ply_shape(folder.problem, folder.waypoints[k], folder.ids) for k in frames]


def _title(folder: PlanFolder) -> str:
    p = folder.plan
    names = folder.targets.get("mold", ""), folder.targets.get("ply", "")
    head = " / ".join(n for n in names if n) or str(folder.path)
    return f"{head}: {p.get('strategy', '?')} drape, {p['status']}"


def _mold_profile(folder: PlanFolder) -> np.ndarray | None:
    if folder.problem is None:
        return None
    s = folder.problem.surface
    x = np.linspace(*s.x_range, 400)
    return np.column_stack([x, s.height(np.column_stack([x, np.zeros_like(x)]))])


def _segment_text(shape: PlyShape) -> list[str]:
    out = []
    for c in shape.contact:
        out.append(f"x in [{c[0, 0] * MM:.0f}, {c[-1, 0] * MM:.0f}] mm")
    return out


def drape_2d(folder: PlanFolder, frames: list[int], path: Path) -> Path:
    """Ply curves over the 2D mold: grey dashed, the last frame red (Figs. 9, 15)."""
    fig = canvas.new_figure("drape_2d")
    ax = fig.add_subplot(1, 1, 1)
    mold = _mold_profile(folder)
    if mold is not None:
        ax.plot(mold[:, 0] * MM, mold[:, 1] * MM, color=canvas.MOLD, lw=1.6, label="mold")
    P = folder.positions()
    ax.plot(P[:, :, 0].ravel() * MM, P[:, :, 2].ravel() * MM, ".", color="k", ms=1.8,
            label="gripper waypoints")
    T = folder.target_points()
    ax.plot(T[:, 0] * MM, T[:, 2] * MM, "x", color=canvas.BOUNDARY, ms=7, mew=1.6,
            label="targets")
    shapes = shapes_at(folder, frames)
    for n, shape in enumerate(shapes):
        last = n == len(shapes) - 1
        curve = strip_curve(shape, folder.ids) * MM
        ax.plot(curve[:, 0], curve[:, 2], color=canvas.FINAL if last else canvas.INTERMEDIATE,
                ls="-" if last else "--", lw=1.8 if last else 1.1,
                label=f"ply, iteration {shape.k}" if last else None)
        ax.plot(shape.grippers[:, 0] * MM, shape.grippers[:, 2] * MM, "o", color="k", ms=4.5)
        ax.annotate(f"it. {shape.k}", (curve[-1, 0], curve[-1, 2]), xytext=(4, 0),
                    textcoords="offset points", fontsize=8, va="center",
                    color=canvas.FINAL if last else "0.35")
        if last:
            for c, text in zip(shape.contact, _segment_text(shape), strict=True):
                ax.plot(c[:, 0] * MM, c[:, 2] * MM, color="tab:orange", lw=4, alpha=0.7,
                        solid_capstyle="butt", label=f"contact {text}")
    if shapes:
        ax.plot([], [], ls="--", color=canvas.INTERMEDIATE,
                label="ply, iterations " + ", ".join(str(s.k) for s in shapes[:-1]))
    else:
        ax.text(0.5, 0.95, "ply not drawn: " + "; ".join(folder.notes), transform=ax.transAxes,
                ha="center", va="top", fontsize=8, color="tab:red")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("z [mm]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9)
    ax.set_title(_title(folder) + " (iteration = waypoint k, 0 = start)", fontsize=10)
    fig.subplots_adjust(left=0.06, right=0.74, bottom=0.11, top=0.92)
    return canvas.save(fig, path)


def _panel_box(folder: PlanFolder) -> tuple[float, float, float, float]:
    """Plan-view box [m] holding the ply's targets, net and gripper paths, plus a margin."""
    pts = [folder.positions().reshape(-1, 3)[:, :2]]
    net = folder.targets.get("net")
    if net:
        nodes = np.asarray(net["nodes"], dtype=float).reshape(-1, 3)
        pts.append(nodes[np.all(np.isfinite(nodes), axis=1), :2])
    xy = np.concatenate(pts)
    lo, hi = xy.min(axis=0) - MOLD_MARGIN, xy.max(axis=0) + MOLD_MARGIN
    if folder.problem is not None:
        s = folder.problem.surface
        lo = np.maximum(lo, [s.x_range[0], s.y_range[0]])
        hi = np.minimum(hi, [s.x_range[1], s.y_range[1]])
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def mold_grid(surface: Surface, box: tuple[float, float, float, float],
              quad: float = MOLD_QUAD) -> np.ndarray:
    """Mold surface points over ``box`` [m] at about ``quad`` spacing, ``(nx, ny, 3)`` [m]."""
    x0, x1, y0, y1 = box
    nx = max(2, math.ceil((x1 - x0) / quad) + 1)
    ny = max(2, math.ceil((y1 - y0) / quad) + 1)
    X, Y = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny), indexing="ij")
    Z = surface.height(np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
    return np.stack([X, Y, Z], axis=-1)


def quads(grid: np.ndarray) -> np.ndarray:
    """The quadrilaterals of a point grid ``(n, m, 3)`` as ``((n-1)(m-1), 4, 3)``."""
    a, b = grid[:-1, :-1], grid[1:, :-1]
    c, d = grid[1:, 1:], grid[:-1, 1:]
    return np.stack([a, b, c, d], axis=2).reshape(-1, 4, 3)


def net_outline(targets: dict[str, Any]) -> np.ndarray | None:
    """The prescribed boundary: the outline of the target net, ``(n, 3)`` [m]."""
    net = targets.get("net")
    if not net:
        return None
    nodes = np.asarray(net["nodes"], dtype=float)
    if nodes.ndim != 3 or min(nodes.shape[:2]) < 2:
        return None
    ring = np.concatenate([nodes[:, 0], nodes[-1, 1:], nodes[-2::-1, -1], nodes[0, -2::-1]])
    return ring[np.all(np.isfinite(ring), axis=1)]


def prescribed_boundary(folder: PlanFolder) -> np.ndarray | None:
    """The target net's outline; for explicit targets (no net) the target grid's, on the mold.

    ``(n, 3)`` [m], a closed ring; None for a 2D strip or when nothing is known.
    """
    ring = net_outline(folder.targets)
    if ring is not None or folder.problem is None or folder.is_2d:
        return ring
    g = folder.problem.ply.grid
    idx = ([g.flat(i, 1) for i in range(1, g.nx + 1)]
           + [g.flat(g.nx, j) for j in range(2, g.ny + 1)]
           + [g.flat(i, g.ny) for i in range(g.nx - 1, 0, -1)]
           + [g.flat(1, j) for j in range(g.ny - 1, 0, -1)])
    T = folder.target_points()
    return np.concatenate([mold_points(folder.problem, T[a], T[b], 21)
                           for a, b in itertools.pairwise(idx)])


def gripper_circle(centre: np.ndarray, diameter: float, n: int = 33) -> np.ndarray:
    """A horizontal circle of a gripper's diameter around its centre, ``(n, 3)`` [m]."""
    a = np.linspace(0.0, 2.0 * np.pi, n)
    r = 0.5 * diameter
    return np.column_stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a),
                            np.full(n, centre[2])])


def set_3d_box(ax: Any, box: tuple[float, float, float, float], z: tuple[float, float]) -> None:
    """Axis limits [mm] and a true-to-scale box aspect."""
    x0, x1, y0, y1 = (v * MM for v in box)
    z0, z1 = z[0] * MM, z[1] * MM
    # A flat mold and net would make a box of no height: give it a tenth of its width.
    z1 = max(z1, z0 + 0.1 * max(x1 - x0, y1 - y0))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_zlim(z0, z1)
    ax.set_box_aspect((x1 - x0, y1 - y0, max(z1 - z0, 1e-6)), zoom=1.1)
    from matplotlib.ticker import MaxNLocator

    ax.zaxis.set_major_locator(MaxNLocator(4 if z1 - z0 > 0.25 * max(x1 - x0, y1 - y0) else 3))


def _cell_colours(shape: PlyShape, by: str, cmap: Any, norm: Any) -> tuple[np.ndarray, ...]:
    polys, colours = [], []
    for patch in shape.cells:
        q = quads(patch)
        polys.append(q)
        values = (patch_shear_deg(patch).ravel() if by == "shear"
                  else q[:, :, 2].mean(axis=1) * MM)
        colours.append(cmap(norm(values)))
    return (np.concatenate(polys), np.concatenate(colours)) if polys else (
        np.zeros((0, 4, 3)), np.zeros((0, 4)))


def _panel(ax: Any, folder: PlanFolder, shape: PlyShape, placed_ids: list[str],
           mold: np.ndarray | None, outline: np.ndarray | None,
           colour: tuple[str, Any, Any]) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    by, cmap, norm = colour
    if mold is not None:
        # The mold is drawn first and the ply over it (computed_zorder off): the ply lies
        # on or above the mold, and depth-sorting the two together makes them z-fight
        # where they touch.
        ax.add_collection3d(Poly3DCollection(quads(mold) * MM, facecolors=MOLD_FACE,
                                             edgecolors=MOLD_EDGE, linewidths=0.2, zorder=1))
    ply_q, ply_c = _cell_colours(shape, by, cmap, norm)
    ax.add_collection3d(Poly3DCollection(ply_q * MM, facecolors=ply_c, edgecolors=ply_c,
                                         linewidths=0.2, zorder=2))
    for cable in shape.cables.values():
        ax.plot(*(cable * MM).T, color="0.25", lw=0.5, zorder=3)
    if outline is not None:
        o = (outline + np.array([0.0, 0.0, LINE_LIFT])) * MM
        ax.plot(*o.T, color=canvas.BOUNDARY, ls="--", lw=1.2, zorder=4)
    diameter = folder.problem.ply.grid.diameter if folder.problem else 0.04
    placed = set(placed_ids)
    for gid, g in zip(folder.ids, shape.grippers, strict=True):
        ring = gripper_circle(g, diameter) * MM
        ax.plot(*ring.T, color="k", lw=1.1, zorder=5)
        ax.plot(*(g * MM)[:, None], "o", color="tab:green" if gid in placed else "k",
                ms=2.5, zorder=5)
    if len(shape.fronts):
        ax.plot(*(shape.fronts * MM).T, "o", color="tab:red", ms=2.5, zorder=5)


def drape_3d_layout(n: int) -> tuple[int, int, tuple[int, int]]:
    """Rows, columns and pixel size of a 3D drape figure of ``n`` panels.

    Up to six panels in rows of three (the paper's Figs. 17, 18 have six), more in rows
    of four; each row is ``PANEL_ROW_PX`` high.
    """
    n = max(n, 1)
    cols = min(n, 3) if n <= 6 else 4
    rows = math.ceil(n / cols)
    width, two_rows = canvas.FIGURE_PX["drape_3d"]
    return rows, cols, (width, two_rows - (2 - rows) * PANEL_ROW_PX)


def drape_3d(folder: PlanFolder, frames: list[int], path: Path, color_by: str = "height"
             ) -> Path:
    """Ply cells over the 3D mold in panels (a), (b), ... (Figs. 17, 18)."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    rows, cols, size = drape_3d_layout(len(frames))
    fig = canvas.new_figure(size)
    shapes = shapes_at(folder, frames)
    box = _panel_box(folder)
    mold = mold_grid(folder.problem.surface, box) if folder.problem is not None else None
    outline = prescribed_boundary(folder)
    P = folder.positions()
    zs = [P[..., 2].ravel()] + ([mold[..., 2].ravel()] if mold is not None else [])
    z_lo, z_hi = float(min(v.min() for v in zs)), float(max(v.max() for v in zs))
    if color_by == "shear":
        lock = float(folder.targets.get("locking_angle_deg", 45.0))
        cmap = canvas.colormap("viridis").with_extremes(over="tab:red")
        norm, label = Normalize(0.0, lock), "shear [deg] (red: past locking)"
    else:
        ply_z = [c[..., 2] for s in shapes for c in s.cells] or [P[..., 2]]
        lo = float(min(v.min() for v in ply_z)) * MM
        hi = float(max(v.max() for v in ply_z)) * MM
        cmap, norm, label = canvas.colormap("viridis"), Normalize(lo, max(hi, lo + 1e-3)), (
            "ply height z [mm]")
    axes = []
    for i, k in enumerate(frames):
        ax = canvas.add_3d(fig, rows, cols, i + 1, computed_zorder=False)
        axes.append(ax)
        w = folder.waypoints[k]
        if shapes:
            _panel(ax, folder, shapes[i], w.get("placed", []), mold, outline,
                   (color_by, cmap, norm))
        else:
            ax.plot(*(P[k] * MM).T, "o", color="k")
        set_3d_box(ax, box, (z_lo, z_hi))
        ax.view_init(elev=32, azim=-120)
        ax.set_title(f"({chr(97 + i)}) iteration {w['k']}: {w['phase']}, placed "
                     f"{len(w['placed'])}/{len(folder.ids)}, {w['contact_segments']} "
                     "segment(s)", fontsize=9)
        ax.tick_params(labelsize=6, pad=0)
        ax.set_xlabel("x [mm]", fontsize=7, labelpad=-4)
        ax.set_ylabel("y [mm]", fontsize=7, labelpad=-4)
        ax.set_zlabel("z [mm]", fontsize=7, labelpad=-4)
    head = 80 / size[1]  # the suptitle's share of the height
    fig.subplots_adjust(left=0.03, right=0.9, bottom=0.02, top=1 - head - 0.02, wspace=0.02,
                        hspace=0.12)
    if shapes:
        cax = fig.add_axes((0.92, 0.12, 0.012, 0.86 - head))
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cax, label=label,
                     extend="max" if color_by == "shear" else "neither")
    note = "blue dashed: prescribed boundary; circles: grippers; red dots: contact fronts"
    if not shapes:
        note = "ply not drawn: " + "; ".join(folder.notes)
    fig.suptitle(f"{_title(folder)}\n{note}", fontsize=10)
    return canvas.save(fig, path, reserve=canvas.colormap_samples(cmap))


def drape_px(folder: PlanFolder, frames: list[int]) -> tuple[int, int]:
    """Pixel size (width, height) of the drape figure for ``frames``."""
    if folder.is_2d:
        return canvas.FIGURE_PX["drape_2d"]
    return drape_3d_layout(len(frames))[2]


def drape_figure(folder: PlanFolder, frames: list[int], path: Path,
                 color_by: str = "height") -> Path:
    """The drape sequence figure of a 2D or a 3D plan."""
    if folder.is_2d:
        return drape_2d(folder, frames, path)
    return drape_3d(folder, frames, path, color_by=color_by)
