"""Gripper target points, the start configuration and the seed (paper Secs. 2.2, 4.1)."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from flexplan.errors import GeometryError, InputError
from flexplan.geometry.cells import cell_shear
from flexplan.geometry.fishnet import Fishnet, drape_net, gripper_targets
from flexplan.geometry.surface import FloatArray
from flexplan.problem import Problem

log = logging.getLogger(__name__)

#: Explicit targets must lie this close to the mold [m] (a CAD point on the surface;
#: ten times ConTol of Table 2).
TARGET_ON_MOLD_TOL = 3e-3


@dataclass(frozen=True)
class TargetSet:
    """Where every gripper must land, and the draped net behind it."""

    ids: list[str]
    points: FloatArray  #: (N, 3) target points [m], storage order of the grid
    cell_shear: FloatArray  #: (n_cells,) shear of each gripper cell from its targets [rad]
    net: Fishnet | None  #: the kinematic-mapping net (None for explicit targets)
    warnings: list[str] = field(default_factory=list)

    @property
    def max_net_shear(self) -> float:
        """Largest shear of any net cell [rad] (of the gripper cells when explicit)."""
        if self.net is not None and self.net.shear.size:
            return float(np.max(np.abs(self.net.shear)))
        return float(np.max(np.abs(self.cell_shear), initial=0.0))


def cell_ids(problem: Problem) -> list[str]:
    """Ids ``c<i>_<j>`` of the gripper cells, named after their corner gripper (i, j)."""
    g = problem.ply.grid
    return [f"c{i}_{j}" for j in range(1, g.ny) for i in range(1, g.nx)]


def compute_targets(problem: Problem) -> TargetSet:
    """Targets by kinematic mapping (DESIGN.md §4) or from the explicit points."""
    ply, surface, spec = problem.ply, problem.surface, problem.targets
    grid = ply.grid
    src = problem.sources.get("ply", "ply")
    warnings: list[str] = []
    net = None
    if spec.method == "explicit":
        assert spec.points is not None
        pts = np.array([spec.points[g] for g in grid.ids], dtype=float)
        if problem.surface.dim == 2:
            pts[:, 1] = 0.0
        bad = ~surface.contains(pts[:, :2])
        if np.any(bad):
            gid = grid.ids[int(np.argmax(bad))]
            raise GeometryError(f"target {gid} lies outside the mold's domain "
                                f"({surface.domain_text()})", file=src,
                                field=f"targets.points.{gid}")
        off = np.abs(surface.vertical_distance(pts))
        if np.any(off > TARGET_ON_MOLD_TOL):
            k = int(np.argmax(off))
            raise GeometryError(f"target {grid.ids[k]} is {off[k] * 1e3:.2f} mm off the mold "
                                f"surface (tolerance {TARGET_ON_MOLD_TOL * 1e3:g} mm)", file=src,
                                field=f"targets.points.{grid.ids[k]}")
    else:
        assert spec.at is not None
        u0, u1, v0, v1 = ply.extent
        try:
            net = drape_net(surface, extent=(u0, u1, v0, v1), origin_fabric=spec.origin_uv,
                            origin_xy=spec.at, drape_angle=spec.drape_angle, step=spec.step,
                            generators=spec.generators, knots=grid.fabric_uv)
        except GeometryError as exc:
            raise GeometryError(str(exc), file=src, field="targets") from None
        except InputError as exc:
            raise InputError(str(exc), file=src, field="targets") from None
        except ValueError as exc:
            raise InputError(str(exc), file=src, field="targets") from None
        pts = gripper_targets(net, grid.fabric_uv)
        over = net.shear_exceeds(ply.material.locking_angle)
        if np.any(over):
            msg = (f"{int(np.sum(over))} net cell(s) pass the locking angle of "
                   f"{math.degrees(ply.material.locking_angle):.1f} deg (max shear "
                   f"{math.degrees(net.max_shear()):.1f} deg): the ply may wrinkle")
            warnings.append(msg)
            log.warning(msg)
    shear = cell_shear(pts, grid.cells)
    return TargetSet(ids=list(grid.ids), points=pts, cell_shear=shear, net=net,
                     warnings=warnings)


def choose_seed(problem: Problem, targets: TargetSet) -> int:
    """The seed gripper (3D, paper Sec. 4.1), storage position.

    Explicit ``seed`` in the ply file wins. Otherwise: the highest target of the most
    sheared gripper cell ("the highest target point that is also in a direction of shear
    on the mold"); with no cells, the highest target. For 2D problems the seed is a mold
    point, not a gripper; this returns gripper (1,1), which anchors the start.
    """
    grid = problem.ply.grid
    if problem.seed != "auto":
        return grid.lookup(problem.seed)
    if problem.surface.dim == 2 or not grid.cells:
        return 0 if problem.surface.dim == 2 else int(np.argmax(targets.points[:, 2]))
    cell = int(np.argmax(np.abs(targets.cell_shear)))
    corners = list(grid.cells[cell])
    return corners[int(np.argmax(targets.points[corners, 2]))]


def start_positions(problem: Problem, targets: TargetSet, seed: int) -> FloatArray:
    """Start configuration ``(N, 3)`` [m]: a level grid, its anchor above its target.

    The grid's axes follow the drape angle; the anchor (the seed gripper unless the ply
    file names another) is straight above its target at ``height`` (or at ``z``).
    """
    spec, grid = problem.start, problem.ply.grid
    if spec.positions is not None:
        pts = np.array([spec.positions[g] for g in grid.ids], dtype=float)
    else:
        anchor = seed if spec.anchor == "seed" else grid.lookup(spec.anchor)
        ai, aj = grid.index[anchor]
        c, s = math.cos(problem.targets.drape_angle), math.sin(problem.targets.drape_angle)
        base = targets.points[anchor]
        z = spec.z if spec.z is not None else base[2] + float(spec.height or 0.0)
        pts = np.zeros((grid.count, 3))
        for k, (i, j) in enumerate(grid.index):
            du, dv = (i - ai) * spec.spacing[0], (j - aj) * spec.spacing[1]
            pts[k] = (base[0] + c * du - s * dv, base[1] + s * du + c * dv, z)
    if problem.surface.dim == 2:
        pts[:, 1] = 0.0
    src = problem.sources.get("ply", "ply")
    below = problem.surface.vertical_distance(pts) <= 0.0
    inside = problem.surface.contains(pts[:, :2])
    if np.any(below & inside):
        gid = grid.ids[int(np.argmax(below & inside))]
        raise GeometryError(f"gripper {gid} starts on or below the mold", file=src,
                            field="start")
    return pts


@dataclass(frozen=True)
class Seed2D:
    """The 2D seed (Sec. 4.1): the highest mold point and the ply point that goes there."""

    mold_point: FloatArray  #: (3,) [m]
    fabric_u: float  #: fabric coordinate of the ply's seed point from gripper (1,1) [m]


def seed_2d(problem: Problem, targets: TargetSet) -> Seed2D:
    """Highest mold point between the first and last target and its fabric coordinate
    (arc length along the mold from the first target)."""
    x0, x1 = float(targets.points[0, 0]), float(targets.points[-1, 0])
    top = problem.surface.highest_point((min(x0, x1), max(x0, x1)))
    xs = np.linspace(x0, top[0], 2001)
    pts = problem.surface.point(np.column_stack([xs, np.zeros_like(xs)]))
    u = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    return Seed2D(mold_point=top, fabric_u=u)
