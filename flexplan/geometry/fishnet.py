"""Target points by kinematic mapping: fishnet draping of a woven ply (paper Sec. 2.2).

The ply is a pin-jointed net whose fibre segments keep their fabric length on the mold
while the cells shear freely (DESIGN.md §4). An origin node is put on the mold; the two
generators (the row and the column of the net through it) are laid out first and every
other node follows from its two neighbours nearer the origin:

- ``generators="geodesic"`` (reproduces the paper's Table A.1): the generators start along
  the surface tangents whose plan-view directions are the drape angle and the drape angle
  + 90 deg (so the origin starts slightly sheared in 3D); each later generator node lies at
  chord distance ``step`` from the previous one in the plane spanned by the local surface
  normal and the previous chord (a discrete geodesic).
- ``generators="shear-min"``: the author's later KinDrape code (Krogh, github.com/chrkrogh/
  KinDrape): the generators are two-cell-wide strips whose direction is chosen cell by cell
  so that each strip cell has zero mean shear. DESIGN.md §4 reports it misses Table A.1 by
  3-8 mm; it is offered as an option only.

Every other node is where the spheres of radius one fabric step around its two known
neighbours meet the mold, on the side away from their common diagonal neighbour: Newton on
the node's plan-view position, vectorised over a whole front of nodes at the same index
distance from the origin.

Fabric coordinates: ``u`` along the ply's x fibre, ``v`` along its y fibre [m]. A 2D
problem (surface z(x), ``surface.dim == 2``) has a one-row net along the mold curve whose
nodes lie at exact arc length (Gauss-Legendre quadrature and Newton), since the paper
places the 2D targets "80 mm and 160 mm along the arc length of the mold" (Sec. 3.2).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexplan.errors import GeometryError, InputError
from flexplan.geometry.surface import FloatArray, Surface

log = logging.getLogger(__name__)

#: Generator variants offered by ``drape_net``.
GENERATORS = ("geodesic", "shear-min")

#: Newton stops when the update is below this [m] (positions) or [rad] (angles); about
#: ten ulps of a coordinate of the paper's 0.45 m mold, far below any tolerance it uses.
NEWTON_TOL = 1e-14
#: Newton iterations allowed per node; a converging solve needs 3-6.
NEWTON_MAX_ITER = 40
#: A solved node must meet its length conditions to this [m]: 1e-10 m is 2e-8 of a 5 mm
#: step, far inside ``LENGTH_RTOL``-level round-off accumulated over a net.
PLACEMENT_TOL = 1e-10
#: Lattice nodes closer than this fraction of ``step`` to an extent edge or a knot are
#: dropped in favour of the exact point, so fabric steps lie in [0.25, 1.25) x ``step``.
KNOT_MERGE = 0.25
#: Fabric coordinates within this [m] of a node line are read as on it (round-off of
#: ``u0 + i * step``).
SNAP_TOL = 1e-12
#: Gauss-Legendre points per sub-interval and sub-intervals per arc for 2D arc lengths:
#: the integrand sqrt(1 + h'^2) is smooth, so 32 x 8 points reach round-off on Eq. (7).
ARC_GAUSS_POINTS = 8
ARC_SUBINTERVALS = 32


class EdgeLengths(NamedTuple):
    """Fibre edge lengths of a net [m]: ``u`` ``(nu - 1, nv)``, ``v`` ``(nu, nv - 1)``."""

    u: FloatArray
    v: FloatArray


@dataclass(frozen=True, eq=False)
class Fishnet:
    """A ply draped as a pin-jointed net on a mold.

    Attributes
    ----------
    u : ``(nu,)`` float [m], increasing fabric coordinates of the node columns (x fibre)
    v : ``(nv,)`` float [m], increasing fabric coordinates of the node rows (y fibre);
        ``(1,)`` for a 2D net
    nodes : ``(nu, nv, 3)`` float [m], node ``(i, j)`` is fabric point ``(u[i], v[j])``
    shear : ``(nu - 1, nv - 1)`` float [rad], signed cell shear angle: 90 deg minus the
        angle between the cell's +u and +v fibre edges, averaged over its four corners
        (so positive when the fibres close up); ``(nu - 1, 0)`` for a 2D net
    origin_index : ``(i0, j0)``, the node placed at the origin
    surface : the mold
    drape_angle : plan-view direction of the u fibre at the origin [rad]
    generators : ``"geodesic"`` or ``"shear-min"``
    """

    u: FloatArray
    v: FloatArray
    nodes: FloatArray
    shear: FloatArray
    origin_index: tuple[int, int]
    surface: Surface = field(repr=False)
    drape_angle: float = 0.0
    generators: str = "geodesic"

    def __post_init__(self) -> None:
        for name in ("u", "v", "nodes", "shear"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def dim(self) -> int:
        """2 for a net on a curve z(x), 3 on a surface z(x, y)."""
        return self.surface.dim

    @property
    def origin(self) -> FloatArray:
        """Position of the origin node ``(3,)`` [m]."""
        return self.nodes[self.origin_index]

    # -- looking up fabric points --------------------------------------------------------

    def points_at(self, uv: ArrayLike) -> FloatArray:
        """Mold positions ``(n, 3)`` [m] of fabric points ``uv`` ``(n, 2)`` [m].

        Exact at nodes. Inside a cell the plan-view position is interpolated bilinearly
        and lifted onto the mold; on the fibre lines of a 3D net this is accurate to
        O(step^2 curvature) (~1e-5 m for 5 mm steps on the paper's mold), so put fabric
        points that matter on node lines with ``drape_net(knots=...)``. In 2D the point is
        found at exact arc length from its cell's node.
        """
        q = self._as_uv(uv)
        i, wu = _locate(self.u, q[:, 0], "u")
        if self.dim == 2:
            out = self._curve_points(i, q[:, 0])
            ii = np.where(wu == 1.0, np.minimum(i + 1, len(self.u) - 1), i)
            at_node = (wu == 0.0) | (wu == 1.0)
            out[at_node] = self.nodes[ii[at_node], 0]
            return out
        j, wv = _locate(self.v, q[:, 1], "v")
        n = self.nodes
        i1, j1 = np.minimum(i + 1, len(self.u) - 1), np.minimum(j + 1, len(self.v) - 1)
        xy = ((1 - wu) * (1 - wv))[:, None] * n[i, j, :2] \
            + (wu * (1 - wv))[:, None] * n[i1, j, :2] \
            + ((1 - wu) * wv)[:, None] * n[i, j1, :2] \
            + (wu * wv)[:, None] * n[i1, j1, :2]
        out = self.surface.point(xy)
        at_node = ((wu == 0.0) | (wu == 1.0)) & ((wv == 0.0) | (wv == 1.0))
        ii, jj = np.where(wu == 1.0, i1, i), np.where(wv == 1.0, j1, j)
        out[at_node] = n[ii[at_node], jj[at_node]]
        return out

    def point_at(self, u: float, v: float = 0.0) -> FloatArray:
        """Mold position ``(3,)`` [m] of the fabric point ``(u, v)`` [m]; see ``points_at``."""
        return self.points_at([[u, v]])[0]

    def shear_at(self, u: float, v: float) -> float:
        """Shear angle [rad] of the cell holding fabric point ``(u, v)`` [m] (0 in 2D)."""
        if self.dim == 2 or self.shear.size == 0:
            return 0.0
        i, _ = _locate(self.u, np.array([u]), "u")
        j, _ = _locate(self.v, np.array([v]), "v")
        return float(self.shear[i[0], j[0]])

    def max_shear(self) -> float:
        """Largest absolute cell shear angle [rad] (0 for a 2D net)."""
        return float(np.max(np.abs(self.shear), initial=0.0))

    def shear_exceeds(self, locking_angle: float) -> NDArray[np.bool_]:
        """Mask ``(nu - 1, nv - 1)`` of cells sheared beyond ``locking_angle`` [rad]."""
        return np.abs(self.shear) > locking_angle

    # -- self checks ---------------------------------------------------------------------

    def edge_lengths(self) -> EdgeLengths:
        """Length of every fibre edge [m]: the chord in 3D, the mold arc in 2D.

        A 3D net's edges are straight pin-jointed bars; a 2D strip follows its curve.
        """
        n = self.nodes
        if self.dim == 2:
            x = n[:, 0, 0]
            return EdgeLengths(_arc_length(self.surface, x[:-1], x[1:])[:, None],
                               np.zeros((len(x), 0)))
        du = np.linalg.norm(np.diff(n, axis=0), axis=-1)
        dv = np.linalg.norm(np.diff(n, axis=1), axis=-1)
        return EdgeLengths(du, dv)

    def fabric_edge_lengths(self) -> EdgeLengths:
        """Fabric length of every fibre edge [m], shaped as ``edge_lengths()``."""
        du = np.broadcast_to(np.diff(self.u)[:, None], (len(self.u) - 1, len(self.v)))
        dv = np.broadcast_to(np.diff(self.v)[None, :], (len(self.u), len(self.v) - 1))
        if self.dim == 2:
            dv = np.zeros((len(self.u), 0))
        return EdgeLengths(du.copy(), dv.copy())

    def max_edge_strain(self) -> float:
        """Largest relative deviation |length / fabric length - 1| of any fibre edge [-]."""
        got, want = self.edge_lengths(), self.fabric_edge_lengths()
        strain = [np.abs(g / w - 1.0) for g, w in zip(got, want, strict=True) if g.size]
        return float(max((np.max(s) for s in strain), default=0.0))

    def max_surface_distance(self) -> float:
        """Largest |vertical distance| of a node from the mold [m]."""
        return float(np.max(np.abs(self.surface.vertical_distance(self.nodes.reshape(-1, 3)))))

    def path_length(self, u0: float, v0: float, u1: float, v1: float) -> float:
        """Length [m] along the net of the fibre from fabric point (u0, v0) to (u1, v1).

        The two points must lie on one fibre line (u0 == u1 or v0 == v1). The length is the
        sum of the chords between the net's node crossings of that fibre (in 2D the mold
        arc, as in ``edge_lengths``).
        """
        if self.dim == 2:
            x = self.points_at([[u0, 0.0], [u1, 0.0]])[:, 0]
            return float(abs(_arc_length(self.surface, x[:1], x[1:])[0]))
        if abs(u0 - u1) <= SNAP_TOL:
            axis, lo, hi, fixed = self.v, min(v0, v1), max(v0, v1), u0
        elif abs(v0 - v1) <= SNAP_TOL:
            axis, lo, hi, fixed = self.u, min(u0, u1), max(u0, u1), v0
        else:
            raise ValueError(f"fabric points ({u0}, {v0}) and ({u1}, {v1}) m are not on one "
                             "fibre line (need u0 == u1 or v0 == v1)")
        inner = axis[(axis > lo + SNAP_TOL) & (axis < hi - SNAP_TOL)]
        s = np.concatenate([[lo], inner, [hi]])
        uv = (np.column_stack([np.full_like(s, fixed), s]) if axis is self.v
              else np.column_stack([s, np.full_like(s, fixed)]))
        pts = self.points_at(uv)
        return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))

    # -- helpers -------------------------------------------------------------------------

    def _as_uv(self, uv: ArrayLike) -> FloatArray:
        q = np.atleast_2d(np.asarray(uv, dtype=float))
        if q.shape[1] == 1:
            q = np.column_stack([q[:, 0], np.zeros(len(q))])
        if q.ndim != 2 or q.shape[1] != 2:
            raise ValueError(f"fabric points must be (n, 2) [m], got shape {q.shape}")
        return q

    def _curve_points(self, i: NDArray[np.intp], u: FloatArray) -> FloatArray:
        """2D: points at exact arc length ``u - u[i]`` beyond node ``i`` along +u."""
        x_i = self.nodes[i, 0, 0]
        x_next = self.nodes[np.minimum(i + 1, len(self.u) - 1), 0, 0]
        sign = np.where(x_next >= x_i, 1.0, -1.0)
        x = _x_at_arc(self.surface, x_i, sign * (u - self.u[i]))
        return self.surface.point(np.column_stack([x, np.zeros_like(x)]))


def gripper_targets(net: Fishnet, fabric_uv: ArrayLike) -> FloatArray:
    """Target points ``(N, 3)`` [m] of grippers held at fabric points ``fabric_uv`` ``(N, 2)`` [m].

    Exact when the fabric points are nodes of the net (pass them as ``knots`` to
    ``drape_net``); interpolated as in ``Fishnet.points_at`` otherwise.
    """
    return net.points_at(fabric_uv)


# -- building the net ------------------------------------------------------------------------


def drape_net(surface: Surface, *, extent: Sequence[float], origin_fabric: ArrayLike,
              origin_xy: ArrayLike, drape_angle: float = 0.0, step: float = 0.005,
              generators: str = "geodesic", knots: ArrayLike = ()) -> Fishnet:
    """Drape the fabric rectangle ``extent`` onto ``surface`` by kinematic mapping.

    Parameters
    ----------
    surface : the mold
    extent : ``(u_min, u_max, v_min, v_max)`` [m], the fabric rectangle to drape; in 2D
        ``(u_min, u_max)`` (v entries, if given, are ignored)
    origin_fabric : ``(u0, v0)`` [m], the fabric point put on the mold (2D: ``u0``)
    origin_xy : ``(x, y)`` [m], where it is put, in plan view (2D: ``x``)
    drape_angle : plan-view direction of the u fibre at the origin [rad]; in 2D 0 (u runs
        along +x) or pi (along -x)
    step : fabric distance between nodes [m]; nodes are at ``u0 + i * step``,
        ``v0 + j * step`` plus the extent edges and the ``knots``; a lattice node closer than
        ``KNOT_MERGE * step`` to an edge or knot gives way to it, so the steps next to
        those are between 0.25 and 1.25 ``step``
    generators : ``"geodesic"`` (the paper's Table A.1) or ``"shear-min"`` (KinDrape)
    knots : ``(m, 2)`` fabric points [m] (e.g. the gripper positions) whose u and v become
        node lines, so that their targets are exact nodes

    Raises
    ------
    GeometryError
        when a node leaves the mold's domain or cannot be placed (the net locks).
    InputError
        on an origin or knot outside the extent, a non-positive step, or an unknown
        generator variant.
    """
    if generators not in GENERATORS:
        raise InputError(f"unknown generators {generators!r}; offered: {', '.join(GENERATORS)}",
                         field="generators")
    if not step > 0.0:
        raise InputError(f"must be > 0 m, got {step}", field="step")
    ext = [float(e) for e in extent]
    o_f = np.atleast_1d(np.asarray(origin_fabric, dtype=float))
    o_xy = np.atleast_1d(np.asarray(origin_xy, dtype=float))
    kn = np.asarray(knots, dtype=float)
    if surface.dim == 2 and kn.ndim == 1:
        kn = np.column_stack([kn, np.zeros_like(kn)])
    kn = kn.reshape(-1, 2) if kn.size else np.zeros((0, 2))
    if surface.dim == 2:
        return _drape_curve(surface, ext[:2], float(o_f[0]), float(o_xy[0]), drape_angle,
                            step, kn[:, 0])
    if len(ext) != 4 or o_f.size != 2 or o_xy.size != 2:
        raise InputError("a 3D net needs extent (u_min, u_max, v_min, v_max), "
                         "origin_fabric (u0, v0) and origin_xy (x, y)")
    u, i0 = _axis_nodes(ext[0], ext[1], o_f[0], step, kn[:, 0], "u")
    v, j0 = _axis_nodes(ext[2], ext[3], o_f[1], step, kn[:, 1], "v")
    surface.require_inside(o_xy, f"the net's origin, fabric point (u, v) = "
                                 f"({o_f[0]:.4f}, {o_f[1]:.4f}) m,")
    nodes = np.full((len(u), len(v), 3), np.nan)
    known = np.zeros((len(u), len(v)), dtype=bool)
    nodes[i0, j0] = surface.point(o_xy)[0]
    known[i0, j0] = True
    builder = _NetBuilder(surface, u, v, nodes, known, (i0, j0))
    if generators == "geodesic":
        builder.geodesic_generators(drape_angle)
    else:
        builder.shear_min_generators(drape_angle)
    builder.fill()
    log.debug("draped %d x %d net (step %g m, %s generators)", len(u), len(v), step, generators)
    return Fishnet(u=u, v=v, nodes=nodes, shear=_cell_shear(nodes), origin_index=(i0, j0),
                   surface=surface, drape_angle=float(drape_angle), generators=generators)


def _axis_nodes(lo: float, hi: float, origin: float, step: float, knots: FloatArray,
                name: str) -> tuple[FloatArray, int]:
    """Fabric node coordinates ``(n,)`` [m] along one axis and the origin's index."""
    if not lo <= origin <= hi:
        raise InputError(f"{name}0 = {origin:g} m lies outside the extent [{lo:g}, {hi:g}] m",
                         field="origin_fabric")
    bad = knots[(knots < lo - SNAP_TOL) | (knots > hi + SNAP_TOL)]
    if bad.size:
        raise InputError(f"knot {name} = {bad[0]:g} m lies outside the extent "
                         f"[{lo:g}, {hi:g}] m", field="knots")
    required = np.unique(np.concatenate([[lo, hi], np.clip(knots, lo, hi)]))
    # a knot on an end of the extent (up to round-off) is one node, not a zero-length edge
    required = required[np.concatenate([[True], np.diff(required) > SNAP_TOL])]
    k = np.arange(np.ceil((lo - origin) / step - 1e-9), np.floor((hi - origin) / step + 1e-9) + 1)
    lattice = origin + k * step
    gap = np.min(np.abs(lattice[:, None] - required[None, :]), axis=1)
    keep = (gap >= KNOT_MERGE * step) | (k == 0)
    required = required[np.abs(required - origin) > SNAP_TOL]
    nodes = np.unique(np.concatenate([lattice[keep], required]))
    return nodes, int(np.flatnonzero(nodes == origin)[0])


@dataclass(frozen=True)
class _Strip:
    """One KinDrape generator arm: a strip of cells between two node lines.

    ``axis`` 0 runs along u (lines are rows j), 1 along v (lines are columns i); ``along``
    the indices of the new nodes in order, ``sign`` their index step; ``q_line`` carries
    the angle-placed nodes, ``b_line`` their partners; ``psi0`` the first plan angle [rad].
    """

    axis: int
    along: range
    sign: int
    q_line: int
    b_line: int
    psi0: float
    name: str


@dataclass(frozen=True)
class _StripCell:
    """Node indices of one strip cell (P, B known; Q, R new) and its fabric edges [m]."""

    p: tuple[int, int]
    b: tuple[int, int]
    q: tuple[int, int]
    r: tuple[int, int]
    ra: float
    rb: float

    def corner(self, key: str) -> tuple[int, int]:
        """Position ``(di, dj)`` in the cell's 2 x 2 corner array of node ``key``."""
        nodes = (self.p, self.b, self.q, self.r)
        i, j = getattr(self, key)
        return i - min(n[0] for n in nodes), j - min(n[1] for n in nodes)


class _NetBuilder:
    """Places the nodes of a 3D net in place, generators first, then fronts."""

    def __init__(self, surface: Surface, u: FloatArray, v: FloatArray, nodes: FloatArray,
                 known: NDArray[np.bool_], origin_index: tuple[int, int]):
        self.s = surface
        self.u, self.v = u, v
        self.nodes, self.known = nodes, known
        self.i0, self.j0 = origin_index

    def _fabric(self, i: ArrayLike, j: ArrayLike) -> str:
        return f"fabric point (u, v) = ({self.u[i]:.4f}, {self.v[j]:.4f}) m"

    def _check(self, pts: FloatArray, idx: Sequence[tuple[int, int]], what: Sequence[str],
               ok: NDArray[np.bool_]) -> None:
        """Raise ``GeometryError`` for the first node that failed or left the domain."""
        inside = self.s.contains(pts[:, :2])
        for k in np.flatnonzero(~ok | ~inside):
            i, j = idx[k]
            label = f"the net's {what[k]}, {self._fabric(i, j)},"
            if not ok[k]:
                raise GeometryError(f"{label} cannot be placed on the mold: the circle of its "
                                    "fibre neighbours misses it (the net locks or folds)")
            self.s.require_inside(pts[k], label)

    # -- geodesic generators ------------------------------------------------------------

    def geodesic_generators(self, angle: float) -> None:
        """Lay out the row and the column through the origin as discrete geodesics."""
        arms = [(np.arange(self.i0 + 1, len(self.u)), None, 0.0, "generator +u"),
                (np.arange(self.i0 - 1, -1, -1), None, np.pi, "generator -u"),
                (None, np.arange(self.j0 + 1, len(self.v)), np.pi / 2, "generator +v"),
                (None, np.arange(self.j0 - 1, -1, -1), 3 * np.pi / 2, "generator -v")]
        o = self.nodes[self.i0, self.j0]
        g = self.s.gradient(o[None, :2])[0]
        paths, radii, names, starts = [], [], [], []
        for ii, jj, turn, name in arms:
            if ii is not None:
                path = [(int(i), self.j0) for i in ii]
                fab = np.abs(np.diff(self.u[np.concatenate([[self.i0], ii])]))
            else:
                path = [(self.i0, int(j)) for j in jj]
                fab = np.abs(np.diff(self.v[np.concatenate([[self.j0], jj])]))
            if not path:
                continue
            d = np.array([np.cos(angle + turn), np.sin(angle + turn)])
            starts.append(np.array([d[0], d[1], g @ d]))
            paths.append(path)
            radii.append(fab)
            names.append(name)
        if paths:
            self._march(np.array(starts), paths, radii, names)

    def _march(self, tangents: FloatArray, paths: list[list[tuple[int, int]]],
               radii: list[FloatArray], names: list[str]) -> None:
        """March the arms in lock step, each node in the normal plane of the last chord."""
        m = len(paths)
        p = np.repeat(self.nodes[self.i0, self.j0][None], m, axis=0)
        d = tangents / np.linalg.norm(tangents, axis=1, keepdims=True)
        phi = np.zeros(m)
        for k in range(max(len(path) for path in paths)):
            act = np.array([k < len(path) for path in paths])
            r = np.array([radii[a][k] for a in np.flatnonzero(act)])
            x, phi_a, ok = _normal_plane_step(self.s, p[act], d[act], r, phi[act])
            idx = [paths[a][k] for a in np.flatnonzero(act)]
            self._check(x, idx, [names[a] for a in np.flatnonzero(act)], ok)
            d[act] = (x - p[act]) / r[:, None]
            p[act], phi[act] = x, phi_a
            for (i, j), xk in zip(idx, x, strict=True):
                self.nodes[i, j] = xk
                self.known[i, j] = True

    # -- shear-minimising generators (KinDrape) -----------------------------------------

    def shear_min_generators(self, angle: float) -> None:
        """KinDrape's generator strips: each strip cell's direction makes its mean shear 0.

        As in KinDrape_eff_NR.m (Steps 1 and 2), for an origin cell spanned by
        (i0 + eu, j0 + ev), eu = ev = +1 unless the extent ends there: node (i0, j0 + ev)
        is placed on the vertical circle at plan angle ``angle + ev 90 deg``; then four
        two-node-wide arms are laid out cell by cell, the new node Q of the angle line on
        the vertical circle at a plan angle psi, its partner R from the spheres, psi solved
        (secant) for zero mean cell shear. The arms, angle line first: along +-u on rows
        (j0, j0 + ev) and (j0 + ev, j0); along +-v on columns (i0 + eu, i0), from
        j0 + 2 ev, and (i0, i0 + eu), from j0 - ev.
        """
        i0, j0, nu, nv = self.i0, self.j0, len(self.u), len(self.v)
        if nu < 2 or nv < 2:
            raise InputError("generators='shear-min' needs at least two net nodes along u "
                             "and along v (KinDrape's origin cell)", field="extent")
        eu = 1 if i0 + 1 < nu else -1
        ev = 1 if j0 + 1 < nv else -1
        o = self.nodes[i0, j0]
        q, ok = _vertical_circle_point(self.s, o[None], np.array([angle + ev * np.pi / 2]),
                                       np.array([abs(self.v[j0 + ev] - self.v[j0])]))
        self._check(q, [(i0, j0 + ev)], ["generator v"], ok)
        self.nodes[i0, j0 + ev] = q[0]
        self.known[i0, j0 + ev] = True

        def steps(start: int, sign: int, n: int) -> range:
            return range(start, n if sign > 0 else -1, sign)

        fwd_u, back_u = (0.0, np.pi) if eu > 0 else (np.pi, 0.0)
        fwd_v, back_v = (np.pi / 2, -np.pi / 2) if ev > 0 else (-np.pi / 2, np.pi / 2)
        self._strips([
            _Strip(0, steps(i0 + eu, eu, nu), eu, j0, j0 + ev, angle + fwd_u, "generator u"),
            _Strip(0, steps(i0 - eu, -eu, nu), -eu, j0 + ev, j0, angle + back_u,
                   "generator u")])
        self._strips([
            _Strip(1, steps(j0 + 2 * ev, ev, nv), ev, i0 + eu, i0, angle + fwd_v,
                   "generator v"),
            _Strip(1, steps(j0 - ev, -ev, nv), -ev, i0, i0 + eu, angle + back_v,
                   "generator v")])

    def _strips(self, arms: list[_Strip]) -> None:
        """Lay out strips in lock step, solving each cell's angle psi [rad]."""
        arms = [a for a in arms if len(a.along)]
        psi = np.array([a.psi0 for a in arms])
        for k in range(max((len(a.along) for a in arms), default=0)):
            act = [n for n, a in enumerate(arms) if k < len(a.along)]
            cells = [self._strip_cell(arms[n], arms[n].along[k]) for n in act]
            psi[act] = self._solve_strip(cells, psi[act], [arms[n].name for n in act])

    def _strip_cell(self, arm: _Strip, t: int) -> _StripCell:
        def at(along: int, line: int) -> tuple[int, int]:
            return (along, line) if arm.axis == 0 else (line, along)

        fab, cross = (self.u, self.v) if arm.axis == 0 else (self.v, self.u)
        prev = t - arm.sign
        return _StripCell(p=at(prev, arm.q_line), b=at(prev, arm.b_line), q=at(t, arm.q_line),
                          r=at(t, arm.b_line), ra=abs(fab[t] - fab[prev]),
                          rb=abs(cross[arm.q_line] - cross[arm.b_line]))

    def _strip_place(self, cells: list[_StripCell], psi: FloatArray
                     ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], FloatArray]:
        """New strip nodes Q, R ``(m, 3)`` [m] for cell angles ``psi``, success, cell shear."""
        p = np.array([self.nodes[c.p] for c in cells])
        b = np.array([self.nodes[c.b] for c in cells])
        ra = np.array([c.ra for c in cells])
        rb = np.array([c.rb for c in cells])
        q, ok_q = _vertical_circle_point(self.s, p, psi, ra)
        r, ok_r = _sphere_sphere_surface(self.s, b, q, p, ra, rb)
        quads = np.empty((len(cells), 2, 2, 3))
        m = np.arange(len(cells))
        for key, x in (("p", p), ("b", b), ("q", q), ("r", r)):
            corner = np.array([c.corner(key) for c in cells])
            quads[m, corner[:, 0], corner[:, 1]] = x
        shear = _quad_shear(quads[:, 0, 0], quads[:, 1, 0], quads[:, 0, 1], quads[:, 1, 1])
        return q, r, ok_q & ok_r, shear

    def _solve_strip(self, cells: list[_StripCell], psi: FloatArray, names: list[str]
                     ) -> FloatArray:
        """Secant iteration on each cell's angle psi [rad] for zero mean cell shear."""
        psi_a, psi_b = psi, psi + 1e-6
        f_a = self._strip_place(cells, psi_a)[3]
        q, r, ok, f_b = self._strip_place(cells, psi_b)
        for _ in range(NEWTON_MAX_ITER):
            with np.errstate(divide="ignore", invalid="ignore"):
                delta = np.where(f_b != f_a, f_b * (psi_b - psi_a) / (f_b - f_a), 0.0)
            psi_a, f_a = psi_b, f_b
            psi_b = psi_b - delta
            q, r, ok, f_b = self._strip_place(cells, psi_b)
            if np.all(np.abs(delta) < NEWTON_TOL * 1e2):
                break
        # 1e-10 rad of mean shear is far below KinDrape's own 1e-3 deg stopping tolerance
        ok &= np.abs(f_b) < 1e-10
        idx = [c.q for c in cells] + [c.r for c in cells]
        self._check(np.vstack([q, r]), idx, names + names, np.concatenate([ok, ok]))
        for k, c in enumerate(cells):
            self.nodes[c.q], self.nodes[c.r] = q[k], r[k]
            self.known[c.q] = self.known[c.r] = True
        return psi_b

    # -- constrained nodes --------------------------------------------------------------

    def fill(self) -> None:
        """Place every unknown node from its two neighbours nearer the origin, front by front."""
        ii, jj = np.meshgrid(np.arange(len(self.u)), np.arange(len(self.v)), indexing="ij")
        dist = np.abs(ii - self.i0) + np.abs(jj - self.j0)
        todo = ~self.known
        for front in range(int(dist.max(initial=0)) + 1):
            sel = todo & (dist == front)
            if not sel.any():
                continue
            i, j = ii[sel], jj[sel]
            si, sj = np.sign(i - self.i0), np.sign(j - self.j0)
            a, b, d = self.nodes[i - si, j], self.nodes[i, j - sj], self.nodes[i - si, j - sj]
            ra = np.abs(self.u[i] - self.u[i - si])
            rb = np.abs(self.v[j] - self.v[j - sj])
            x, ok = _sphere_sphere_surface(self.s, a, b, d, ra, rb)
            idx = list(zip(i.tolist(), j.tolist(), strict=True))
            self._check(x, idx, ["node"] * len(idx), ok)
            self.nodes[i, j] = x
            self.known[i, j] = True


# -- vectorised node solvers -----------------------------------------------------------------


def _normal_plane_step(surface: Surface, p: FloatArray, d: FloatArray, r: FloatArray,
                       phi: FloatArray) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Next discrete-geodesic nodes ``(m, 3)`` [m] at chord ``r`` ``(m,)`` [m] from ``p``.

    The node lies in the plane through ``p`` spanned by the surface normal at ``p`` and the
    previous chord (or start tangent) ``d`` ``(m, 3)``: X = p + r (cos phi t + sin phi n),
    t the unit in-plane direction normal to n; Newton on phi [rad], started at ``phi``.
    Returns the nodes, their phi and a success mask.
    """
    n = surface.normal(p[:, :2])
    t = d - np.sum(d * n, axis=1, keepdims=True) * n
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    phi = phi.copy()
    for _ in range(NEWTON_MAX_ITER):
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
        x = p + r[:, None] * (c * t + s * n)
        dx = r[:, None] * (-s * t + c * n)
        g = x[:, 2] - surface.height(x[:, :2])
        dg = dx[:, 2] - np.sum(surface.gradient(x[:, :2]) * dx[:, :2], axis=1)
        delta = g / dg
        phi -= delta
        if np.all(np.abs(delta) < NEWTON_TOL):
            break
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    x = p + r[:, None] * (c * t + s * n)
    x[:, 2] = surface.height(x[:, :2])
    ok = np.isfinite(x).all(axis=1) & (np.abs(phi) < np.pi / 2)
    ok &= np.abs(np.linalg.norm(x - p, axis=1) - r) < PLACEMENT_TOL
    return x, phi, ok


def _vertical_circle_point(surface: Surface, p: FloatArray, psi: FloatArray, r: FloatArray
                           ) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Points ``(m, 3)`` [m] of the mold at chord ``r`` [m] from ``p`` in the vertical plane
    of plan-view direction ``psi`` [rad], ahead of ``p`` (KinDrape's ``MoldCircIntersec``)."""
    e = np.column_stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)])
    slope = np.sum(surface.gradient(p[:, :2]) * e[:, :2], axis=1)
    th = np.arctan(slope)
    z = np.array([0.0, 0.0, 1.0])
    for _ in range(NEWTON_MAX_ITER):
        x = p + r[:, None] * (np.cos(th)[:, None] * e + np.sin(th)[:, None] * z)
        dx = r[:, None] * (-np.sin(th)[:, None] * e + np.cos(th)[:, None] * z)
        g = x[:, 2] - surface.height(x[:, :2])
        dg = dx[:, 2] - np.sum(surface.gradient(x[:, :2]) * dx[:, :2], axis=1)
        delta = g / dg
        th -= delta
        if np.all(np.abs(delta) < NEWTON_TOL):
            break
    x = p + r[:, None] * (np.cos(th)[:, None] * e + np.sin(th)[:, None] * z)
    x[:, 2] = surface.height(x[:, :2])
    ok = np.isfinite(x).all(axis=1) & (np.abs(th) < np.pi / 2)
    ok &= np.abs(np.linalg.norm(x - p, axis=1) - r) < PLACEMENT_TOL
    return x, ok


def _sphere_sphere_surface(surface: Surface, a: FloatArray, b: FloatArray, d: FloatArray,
                           ra: FloatArray, rb: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Mold points ``(m, 3)`` [m] at distance ``ra`` from ``a`` and ``rb`` from ``b`` [m].

    ``a``, ``b``, ``d`` are ``(m, 3)`` [m]; of the two solutions the one away from the
    diagonal neighbour ``d`` is taken: Newton on the plan-view position, started at the
    parallelogram corner a + b - d. Returns the points and a success mask.
    """
    xy = a[:, :2] + b[:, :2] - d[:, :2]
    for _ in range(NEWTON_MAX_ITER):
        x = np.column_stack([xy, surface.height(xy)])
        g = surface.gradient(xy)
        ea, eb = x - a, x - b
        f1 = np.sum(ea * ea, axis=1) - ra**2
        f2 = np.sum(eb * eb, axis=1) - rb**2
        j11 = ea[:, 0] + ea[:, 2] * g[:, 0]
        j12 = ea[:, 1] + ea[:, 2] * g[:, 1]
        j21 = eb[:, 0] + eb[:, 2] * g[:, 0]
        j22 = eb[:, 1] + eb[:, 2] * g[:, 1]
        det = 2.0 * (j11 * j22 - j12 * j21)
        with np.errstate(divide="ignore", invalid="ignore"):
            dx = (j22 * f1 - j12 * f2) / det
            dy = (j11 * f2 - j21 * f1) / det
        xy = xy - np.column_stack([dx, dy])
        if not np.all(np.isfinite(xy)) or np.max(np.abs([dx, dy]), initial=0.0) < NEWTON_TOL:
            break
    x = np.column_stack([xy, surface.height(xy)])
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(x).all(axis=1)
        ok &= np.abs(np.linalg.norm(x - a, axis=1) - ra) < PLACEMENT_TOL
        ok &= np.abs(np.linalg.norm(x - b, axis=1) - rb) < PLACEMENT_TOL
        ok &= np.sum((x - d) * (0.5 * (a + b) - d), axis=1) > 0.0
    return x, ok


def _cell_shear(nodes: FloatArray) -> FloatArray:
    """Signed shear ``(nu - 1, nv - 1)`` [rad] of the cells of ``nodes`` ``(nu, nv, 3)`` [m]."""
    return _quad_shear(nodes[:-1, :-1], nodes[1:, :-1], nodes[:-1, 1:], nodes[1:, 1:])


def _quad_shear(p00: FloatArray, p10: FloatArray, p01: FloatArray, p11: FloatArray
                ) -> FloatArray:
    """Signed shear [rad] of cells with corners ``pij`` ``(..., 3)`` [m], i along u, j along v.

    At each corner the angle between the cell's +u and +v fibre edges; the shear is 90 deg
    minus the mean of the four (for a planar parallelogram all four are equal).
    """
    u0, u1 = p10 - p00, p11 - p01
    v0, v1 = p01 - p00, p11 - p10
    pairs = ((u0, v0), (u0, v1), (u1, v0), (u1, v1))
    angles = [np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))
              for a, b in pairs]
    return np.pi / 2 - np.mean(angles, axis=0)


# -- 2D: a strip along the curve z(x) --------------------------------------------------------


def _drape_curve(surface: Surface, extent: Sequence[float], u0: float, x0: float,
                 drape_angle: float, step: float, knots: FloatArray) -> Fishnet:
    """A one-row net on a 2D mold: nodes at exact arc length ``u - u0`` from ``x0``."""
    if abs(np.sin(drape_angle)) > 1e-9:
        raise InputError(f"a 2D net runs along +x (0) or -x (pi), got {drape_angle} rad",
                         field="drape_angle")
    sign = 1.0 if np.cos(drape_angle) > 0 else -1.0
    u, i0 = _axis_nodes(extent[0], extent[1], u0, step, knots, "u")
    surface.require_inside([x0, 0.0], f"the net's origin, fabric point u = {u0:.4f} m,")
    for end, s_end in ((0, u[0] - u0), (-1, u[-1] - u0)):
        edge = surface.x_range[1] if sign * s_end > 0 else surface.x_range[0]
        avail = abs(_arc_length(surface, np.array([x0]), np.array([edge]))[0])
        if abs(s_end) > avail + SNAP_TOL:
            raise GeometryError(f"the net, fabric point u = {u[end]:.4f} m, leaves the mold's "
                                f"domain: it lies {abs(s_end):.4f} m of arc from the origin "
                                f"at x = {x0:.4f} m, but the mold ends {avail:.4f} m of arc "
                                f"away at x = {edge:g} m ({surface.domain_text()})")
    x = _x_at_arc(surface, np.full(len(u), x0), sign * (u - u0))
    nodes = surface.point(np.column_stack([x, np.zeros_like(x)]))[:, None, :]
    return Fishnet(u=u, v=np.zeros(1), nodes=nodes, shear=np.zeros((len(u) - 1, 0)),
                   origin_index=(i0, 0), surface=surface, drape_angle=float(drape_angle),
                   generators="geodesic")


def _arc_length(surface: Surface, xa: FloatArray, xb: FloatArray) -> FloatArray:
    """Signed arc length ``(n,)`` [m] of the 2D mold curve from ``xa`` to ``xb`` ``(n,)`` [m].

    Composite Gauss-Legendre quadrature of sqrt(1 + h'(x)^2).
    """
    t, w = np.polynomial.legendre.leggauss(ARC_GAUSS_POINTS)
    m = ARC_SUBINTERVALS
    edges = xa[:, None] + (xb - xa)[:, None] * np.linspace(0.0, 1.0, m + 1)[None, :]
    half = 0.5 * (edges[:, 1:] - edges[:, :-1])  # (n, m)
    mid = 0.5 * (edges[:, 1:] + edges[:, :-1])
    x = mid[:, :, None] + half[:, :, None] * t[None, None, :]  # (n, m, k)
    g = surface.gradient(np.column_stack([x.ravel(), np.zeros(x.size)]))[:, 0]
    f = np.sqrt(1.0 + g**2).reshape(x.shape)
    return np.sum(half * np.sum(f * w, axis=-1), axis=-1)


def _x_at_arc(surface: Surface, x0: FloatArray, s: FloatArray) -> FloatArray:
    """x ``(n,)`` [m] of the points at signed arc length ``s`` [m] from ``x0`` ``(n,)`` [m]."""
    def speed(x: FloatArray) -> FloatArray:
        g = surface.gradient(np.column_stack([x, np.zeros_like(x)]))[:, 0]
        return np.sqrt(1.0 + g**2)

    x = x0 + s / speed(x0)
    for _ in range(NEWTON_MAX_ITER):
        dx = (_arc_length(surface, x0, x) - s) / speed(x)
        x = x - dx
        if np.max(np.abs(dx), initial=0.0) < NEWTON_TOL:
            break
    return x


def _locate(axis: FloatArray, q: FloatArray, name: str) -> tuple[NDArray[np.intp], FloatArray]:
    """Cell index ``(n,)`` and local weight in [0, 1] ``(n,)`` of coordinates ``q`` on ``axis``."""
    lo, hi = axis[0], axis[-1]
    bad = (q < lo - SNAP_TOL) | (q > hi + SNAP_TOL)
    if np.any(bad):
        raise GeometryError(f"fabric {name} = {q[np.argmax(bad)]:.6g} m lies outside the "
                            f"net's extent [{lo:g}, {hi:g}] m")
    if len(axis) == 1:
        return np.zeros(len(q), dtype=np.intp), np.zeros(len(q))
    i = np.clip(np.searchsorted(axis, q, side="right") - 1, 0, len(axis) - 2)
    w = np.clip((q - axis[i]) / (axis[i + 1] - axis[i]), 0.0, 1.0)
    w = np.where(np.abs(q - axis[i]) <= SNAP_TOL, 0.0, w)
    w = np.where(np.abs(q - axis[i + 1]) <= SNAP_TOL, 1.0, w)
    return i, w
