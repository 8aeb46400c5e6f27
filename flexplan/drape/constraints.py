"""Constraints (a)-(d) of the incremental optimization (paper Eqs. 3-6, Fig. 14).

They act on gripper positions (and fixed contact fronts) only, so they are cheap; each
comes with its exact Jacobian. The design vector ``x`` holds the coordinates of the free
grippers, ``(n_free * n_axes,)`` [m], with ``n_axes`` 2 ([x, z]) in 2D and 3 in 3D.
All constraint values are ``>= 0`` when satisfied (scipy's ``ineq`` convention) [m or m^2].
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from flexplan.drape.settings import DrapeSettings
from flexplan.geometry.surface import FloatArray, Surface

#: Smoothing length [m] of |d| in the cone constraint: keeps its gradient finite on the
#: cone axis; 1 µm is far below every tolerance of Table 2.
CONE_EPS = 1e-6
#: How far inside L_tol the ball keeps a near gripper [m]: ten times SLSQP's feasibility
#: tolerance, so that its end point is never counted as outside L_tol.
BALL_MARGIN = 1e-6


@dataclass(frozen=True)
class EdgeSegment:
    """An edge cable segment of constraint (c)/(d): a free gripper and another end."""

    a: int  #: free gripper (storage position)
    b: int  #: the other gripper, or -1 for a fixed point
    point: FloatArray  #: (3,) the fixed other end when ``b`` is -1 (front or placed gripper)
    length: float  #: fabric length of the segment L_seg [m]
    relaxed: bool  #: L_tol rule: only the upper bound, relaxed to the fabric length
    c_min: float | None = None  #: c_min,seg of this segment [-]; None: the settings'


@dataclass(frozen=True)
class ConstraintSet:
    """Constraints (a)-(d) for one iteration, plus physical bounds (not below the mold) and
    the L_tol ball (``_ball``)."""

    surface: Surface
    free: np.ndarray  #: (n_free,) storage positions of the free grippers
    axes: tuple[int, ...]  #: coordinates in x: (0, 2) in 2D, (0, 1, 2) in 3D
    base: FloatArray  #: (N, 3) positions at the start of the iteration [m]
    targets: FloatArray  #: (N, 3) [m]
    near_front: FloatArray  #: (n_free, 3) nearest contact front of each free gripper [m]
    active: np.ndarray  #: (n_free,) bool: gripper farther than L_tol from its target
    segments: tuple[EdgeSegment, ...]
    settings: DrapeSettings

    def positions(self, x: FloatArray) -> FloatArray:
        """All gripper positions ``(N, 3)`` [m] for design vector ``x``."""
        P = self.base.copy()
        P[np.ix_(self.free, self.axes)] = np.asarray(x).reshape(len(self.free), len(self.axes))
        return P

    def _free_geometry(self, x: FloatArray
                       ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """All positions ``(N, 3)``, the free grippers' ``(n_free, 3)`` and the mold height
        [m] and gradient [-] under those, for ``x``: computed once per point (``evaluate``
        asks for them six times; the last point is kept). Not to be changed in place."""
        key = np.asarray(x, dtype=float).tobytes()
        kept = self.__dict__.get("_geometry")
        if kept is not None and kept[0] == key:
            return kept[1]
        P = self.positions(x)
        Pf = P[self.free]
        out = (P, Pf, self.surface.height(Pf[:, :2]), self.surface.gradient(Pf[:, :2]))
        self.__dict__["_geometry"] = (key, out)
        return out

    def x0(self) -> FloatArray:
        """Design vector of the iteration's start."""
        return self.base[np.ix_(self.free, self.axes)].ravel()

    # Every family returns its values ``(k,)`` and, per row, the derivatives ``(k, n_axes)``
    # with respect to the coordinates of the row's gripper (the free end of a segment); a
    # segment's other end, when a free gripper, takes the opposite. ``_pattern`` places
    # them in the Jacobian, the same for every point of the iteration.

    # ---- (a) height above the mold, Eq. (3a) and (4); plus z >= mold for every gripper
    def _height(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        s = self.settings
        _, P, h, grad_h = self._free_geometry(x)
        d = P - self.near_front
        dist = np.linalg.norm(d, axis=1)
        sat = s.c_dist_mold * dist >= s.c_sat_mold
        dmin = np.where(sat, s.c_sat_mold, s.c_dist_mold * dist)
        keep = self.active | self.settings.keep_height_near_target
        dmin = np.where(keep, dmin, 0.0)
        val = P[:, 2] - h - dmin
        ddmin = np.where((keep & ~sat)[:, None],
                         s.c_dist_mold * d / np.maximum(dist, 1e-12)[:, None], 0.0)
        full = np.column_stack([-grad_h[:, 0], -grad_h[:, 1], np.ones(len(P))]) - ddmin
        return val, full[:, self.axes]

    # ---- (b) the target cone, Eq. (3b)
    def _cone(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        P = self._free_geometry(x)[1]
        T = self.targets[self.free]
        tb = np.tan(0.5 * self.settings.beta)
        dxy = P[:, :2] - T[:, :2]
        r = np.sqrt(np.sum(dxy**2, axis=1) + CONE_EPS**2)
        val = (P[:, 2] - T[:, 2]) * tb - r
        full = np.column_stack([-dxy[:, 0] / r, -dxy[:, 1] / r, np.full(len(P), tb)])
        keep = self.active
        return val[keep], full[np.ix_(keep, self.axes)]

    # ---- (c) segment lengths, Eqs. (3c), (5), (6); (d) inclination, Eq. (3d)
    @cached_property
    def _segment_table(self) -> tuple:
        """The segments as arrays (``_segments``): per segment its free end's column
        block, the other end's (-1 when fixed) and gripper (-1 for a fixed point), that
        point, L_seg, the upper bound's factor (1 when relaxed) and c_min; per constraint
        row (the order of ``scale``: the upper bound, then unless relaxed the lower bound
        and the inclination) its segment and family."""
        s = self.settings
        col = {int(g): k for k, g in enumerate(self.free)}
        segs = self.segments
        a = np.array([col[seg.a] for seg in segs], dtype=int)
        b_col = np.array([col.get(seg.b, -1) if seg.b >= 0 else -1 for seg in segs], dtype=int)
        b_grip = np.array([seg.b for seg in segs], dtype=int)
        point = np.array([seg.point if seg.b < 0 else np.zeros(3) for seg in segs],
                         dtype=float).reshape(len(segs), 3)
        length = np.array([seg.length for seg in segs], dtype=float)
        relaxed = np.array([seg.relaxed for seg in segs], dtype=bool)
        c_max = np.where(relaxed, 1.0, s.c_max_seg)
        c_min = np.array([s.c_min_seg if seg.c_min is None else seg.c_min for seg in segs],
                         dtype=float)
        row_seg = np.concatenate([[i] if seg.relaxed else [i, i, i]
                                  for i, seg in enumerate(segs)]).astype(int)
        row_kind = np.concatenate([[0] if seg.relaxed else [0, 1, 2] for seg in segs]
                                  ).astype(int)
        return a, b_col, b_grip, point, length, c_max, c_min, row_seg, row_kind

    def _segments(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        if not self.segments:
            return np.zeros(0), np.zeros((0, len(self.axes)))
        a, _, b_grip, point, length, c_max, c_min, row_seg, row_kind = self._segment_table
        P = self._free_geometry(x)[0]
        pb = np.where((b_grip >= 0)[:, None], P[np.maximum(b_grip, 0)], point)
        d = P[self.free[a]] - pb
        dist = np.sqrt((d * d).sum(axis=1))  # as np.linalg.norm of each, bit for bit
        u = d / np.maximum(dist, 1e-12)[:, None]
        tg2 = np.tan(self.settings.gamma) ** 2
        # values and gradients (with respect to the free end) of the three families
        vals = np.stack([c_max * length - dist, dist - c_min * length,
                         tg2 * (d[:, 0] ** 2 + d[:, 1] ** 2) - d[:, 2] ** 2])
        grads = np.stack([-u, u, np.column_stack([2 * tg2 * d[:, 0], 2 * tg2 * d[:, 1],
                                                  -2 * d[:, 2]])])
        return vals[row_kind, row_seg], grads[row_kind, row_seg][:, list(self.axes)]

    # ---- beyond the paper: no touch-down away from the target (3D)
    @cached_property
    def _guarded(self) -> np.ndarray:
        """Free grippers (positions in ``free``) the landing guard applies to: 3D, the
        guard on, farther than ``land_radius`` from the target in plan view at the start."""
        s = self.settings
        if s.c_land <= 0.0 or len(self.axes) != 3:
            return np.zeros(0, dtype=int)
        P = self.base[self.free]
        r = np.linalg.norm(P[:, :2] - self.targets[self.free, :2], axis=1)
        return np.flatnonzero(r > s.land_radius)

    def _landing(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Height above the mold minus c_land times the plan-view distance to the target
        beyond ``land_radius`` [m], for the guarded grippers: a gripper comes down to the
        mold (within GrpTol it is placed for good) only near its target. Example 2's
        (2,2) came down 16-18 mm from its target where (a), measured from a front right
        under it, asked almost nothing, and was placed there."""
        s = self.settings
        rows = self._guarded
        if len(rows) == 0:
            return np.zeros(0), np.zeros((0, len(self.axes)))
        _, Pf, hf, gf = self._free_geometry(x)
        P, h, g = Pf[rows], hf[rows], gf[rows]
        dxy = P[:, :2] - self.targets[self.free][rows, :2]
        r = np.sqrt(np.sum(dxy**2, axis=1) + CONE_EPS**2)
        val = P[:, 2] - h - s.c_land * (r - s.land_radius)
        full = np.column_stack([-g[:, 0] - s.c_land * dxy[:, 0] / r,
                                -g[:, 1] - s.c_land * dxy[:, 1] / r, np.ones(len(rows))])
        return val, full[:, self.axes]

    # ---- beyond the paper: a gripper within L_tol of its target stays so
    def _ball(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """L_tol minus the distance to the target of every free gripper within L_tol of it
        at the start [m]. The paper's constraints vanish within L_tol, so nothing stopped a
        gripper there from being drawn out again, where (b) and (c) then hold at once from
        a start that violates them (the gentle 3x2 kit's (1,1) left at 21.3 mm and its
        next waypoint missed the cone by 0.8 mm). The ball is ``BALL_MARGIN`` smaller than
        L_tol: a gripper left on its edge counted as farther than L_tol at the next
        iteration by round-off, where the cone then applied at once (gentle 3x2: drawn to
        20.000 mm, it started that iteration 1.9 mm outside the cone)."""
        near = self._near
        P = self._free_geometry(x)[1][near]
        d = P - self.targets[self.free][near]
        dist = np.sqrt(np.sum(d**2, axis=1) + CONE_EPS**2)
        val = self.settings.L_tol - BALL_MARGIN - dist
        return val, -d[:, self.axes] / dist[:, None]

    def _floor(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Every free gripper stays on or above the mold (it cannot enter it) [m]."""
        _, P, h, g = self._free_geometry(x)
        val = P[:, 2] - h
        full = np.column_stack([-g[:, 0], -g[:, 1], np.ones(len(P))])
        return val, full[:, self.axes]

    @cached_property
    def _near(self) -> np.ndarray:
        """(n_free,) bool: the free grippers within L_tol of their targets the ball keeps."""
        return ~self.active & self.settings.stay_near_target

    @cached_property
    def scale(self) -> FloatArray:
        """Per-constraint scale ``(m,)``: values divided by it are lengths in units of the
        move limit (the inclination family, in m^2, is divided by dG times the segment
        length)."""
        dg = self.settings.move_limit
        parts = [np.full(len(self.free), dg), np.full(int(np.sum(self.active)), dg)]
        for seg in self.segments:
            parts.append(np.array([dg] if seg.relaxed else [dg, dg, dg * seg.length]))
        parts.append(np.full(int(np.sum(self._near)), dg))
        parts.append(np.full(len(self._guarded), dg))
        parts.append(np.full(len(self.free), dg))
        return np.concatenate(parts)

    def _families(self, x: FloatArray) -> list[tuple[FloatArray, FloatArray]]:
        """(values, derivatives) of every family, in the order of ``scale``."""
        return [self._height(x), self._cone(x), self._segments(x), self._ball(x),
                self._landing(x), self._floor(x)]

    @cached_property
    def _pattern(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Where ``evaluate`` puts the derivatives of ``_families``: the rows ``(m, 1)``
        and columns ``(m, n_axes)`` of every row's own gripper, and the rows and columns
        of the segments' other ends that are free grippers (with the opposite sign)."""
        nf = len(self.free)
        # the segment rows' two ends: their free gripper, the other one (-1 when fixed)
        seg_a = seg_b = np.zeros(0, dtype=int)
        if self.segments:
            a, b_col, *_, row_seg, _ = self._segment_table
            seg_a, seg_b = a[row_seg], b_col[row_seg]
        own = [np.arange(nf), np.flatnonzero(self.active), seg_a,
               np.flatnonzero(self._near), self._guarded, np.arange(nf)]
        block = np.concatenate(own).astype(int)
        other = np.full(len(block), -1)
        start = len(own[0]) + len(own[1])
        other[start:start + len(seg_b)] = seg_b
        na = len(self.axes)
        cols = np.arange(na)[None, :]
        rows = np.arange(len(block))
        two = np.flatnonzero(other >= 0)
        return (rows[:, None], block[:, None] * na + cols, two[:, None],
                other[two][:, None] * na + cols)

    def evaluate(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """All constraint values ``(m,)`` and their Jacobian ``(m, n)``."""
        parts = self._families(x)
        val = np.concatenate([p[0] for p in parts])
        deriv = np.concatenate([p[1] for p in parts])
        rows, cols, rows_b, cols_b = self._pattern
        jac = np.zeros((len(val), len(x)))
        jac[rows, cols] = deriv
        jac[rows_b, cols_b] -= deriv[rows_b[:, 0]]
        return val, jac

    def violation(self, x: FloatArray) -> float:
        """Largest violation of any constraint [m or m^2]; 0 when feasible."""
        val, _ = self.evaluate(x)
        return float(max(0.0, -np.min(val, initial=0.0)))

    def named_values(self, x: FloatArray) -> dict[str, FloatArray]:
        """Values of each family, for diagnostics and independent checks."""
        return {"a": self._height(x)[0], "b": self._cone(x)[0], "cd": self._segments(x)[0],
                "ball": self._ball(x)[0], "landing": self._landing(x)[0],
                "floor": self._floor(x)[0]}
