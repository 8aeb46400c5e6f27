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

from flexplan.compiled import compiled_allowed
from flexplan.drape.settings import DrapeSettings
from flexplan.geometry.polynomial import PolynomialSurface
from flexplan.geometry.surface import FloatArray, Surface

#: The drape kernel (``_cdrape.c``) where it answers, else None: built at install where a
#: C compiler is (without one, the numpy code, the same values), switched off by
#: ``FLEXPLAN_COMPILED=0``. The constraints here and the objective's clearance rule
#: (``incremental``) call it.
try:
    from flexplan.drape import _cdrape as cdrape
except ImportError:
    cdrape = None
if not compiled_allowed():
    cdrape = None

#: No ``lower`` for ``cdrape.constraint_rows``.
_EMPTY = np.zeros(0)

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

    @cached_property
    def flat(self) -> np.ndarray:
        """Where the design vector's entries sit in the flattened ``(N, 3)`` positions:
        ``P.reshape(-1)[flat]`` is the design vector of ``P`` (``np.ix_(free, axes)``, once
        for the iteration: SLSQP's subproblems ask for positions tens of thousands of
        times)."""
        return (3 * np.asarray(self.free, dtype=np.intp)[:, None]
                + np.asarray(self.axes, dtype=np.intp)[None, :]).ravel()

    def positions(self, x: FloatArray) -> FloatArray:
        """All gripper positions ``(N, 3)`` [m] for design vector ``x``."""
        return self.placed(self.base, x)

    def placed(self, P: FloatArray, x: FloatArray) -> FloatArray:
        """A copy of positions ``P`` ``(N, 3)`` [m] with design vector ``x`` in place."""
        out = np.array(P, dtype=float, order="C")  # reshape(-1) is then a view
        out.reshape(-1)[self.flat] = np.asarray(x).ravel()
        return out

    def design(self, P: FloatArray) -> FloatArray:
        """The design vector of positions ``P`` ``(N, 3)`` [m] (a new array)."""
        return np.asarray(P, dtype=float).reshape(-1)[self.flat]

    def _free_geometry(self, x: FloatArray
                       ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """All positions ``(N, 3)``, the free grippers' ``(n_free, 3)``, their height above
        the mold [m] and the derivatives of that height by their coordinates ``(n_free,
        3)`` [-] (-dh/dx, -dh/dy, 1), for ``x``: computed once per point (``evaluate`` and
        ``named_values`` ask for them per family; the last point is kept). Not to be
        changed in place."""
        key = np.asarray(x, dtype=float).tobytes()
        kept = self.__dict__.get("_geometry")
        if kept is not None and kept[0] == key:
            return kept[1]
        P = self.positions(x)
        Pf = P[self.free]
        h, grad = self.surface.height_and_gradient(Pf[:, :2])
        above = Pf[:, 2] - h
        up = np.empty((len(Pf), 3))
        np.negative(grad, out=up[:, :2])
        up[:, 2] = 1.0
        out = (P, Pf, above, up)
        self.__dict__["_geometry"] = (key, out)
        return out

    def x0(self) -> FloatArray:
        """Design vector of the iteration's start."""
        return self.design(self.base)

    @cached_property
    def _free_targets(self) -> FloatArray:
        """(n_free, 3) the free grippers' targets [m]."""
        return self.targets[self.free]

    # Every family writes its values ``(k,)`` into ``val`` and, per row, the derivatives
    # ``(k, 3)`` with respect to the coordinates of the row's gripper (the free end of a
    # segment) into ``der``; a segment's other end, when a free gripper, takes the
    # opposite. ``_pattern`` places them in the Jacobian, the same for every point of the
    # iteration; ``_rows`` says which rows each family has.

    # ---- (a) height above the mold, Eq. (3a) and (4); plus z >= mold for every gripper
    @cached_property
    def _height_kept(self) -> np.ndarray:
        """(n_free,) bool: the free grippers (a) applies to (within L_tol only if
        ``keep_height_near_target``)."""
        return self.active | self.settings.keep_height_near_target

    def _height(self, x: FloatArray, val: FloatArray, der: FloatArray) -> None:
        s = self.settings
        _, P, above, up = self._free_geometry(x)
        d = P - self.near_front
        dist = np.sqrt(np.add.reduce(d * d, axis=1))  # as np.linalg.norm of each
        reach = s.c_dist_mold * dist
        sat = reach >= s.c_sat_mold
        keep = self._height_kept
        dmin = np.where(keep, np.where(sat, s.c_sat_mold, reach), 0.0)
        np.subtract(above, dmin, out=val)
        ddmin = np.where((keep & ~sat)[:, None],
                         s.c_dist_mold * d / np.maximum(dist, 1e-12)[:, None], 0.0)
        np.subtract(up, ddmin, out=der)

    # ---- (b) the target cone, Eq. (3b)
    @cached_property
    def _cone_rows(self) -> np.ndarray:
        """Positions in ``free`` of the grippers the cone applies to (the active ones)."""
        return np.flatnonzero(self.active)

    def _cone(self, x: FloatArray, val: FloatArray, der: FloatArray) -> None:
        rows = self._cone_rows
        P = self._free_geometry(x)[1][rows]
        T = self._free_targets[rows]
        tb = np.tan(0.5 * self.settings.beta)
        dxy = P[:, :2] - T[:, :2]
        r = np.sqrt(np.add.reduce(dxy**2, axis=1) + CONE_EPS**2)
        np.subtract((P[:, 2] - T[:, 2]) * tb, r, out=val)
        np.divide(dxy, r[:, None], out=der[:, :2])
        np.negative(der[:, :2], out=der[:, :2])
        der[:, 2] = tb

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

    @cached_property
    def _segment_ends(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, FloatArray]:
        """Per segment the gripper of its free end, where its other end is a gripper,
        that gripper and the fixed points (``_segments``)."""
        a, _, b_grip, point, *_ = self._segment_table
        moving = np.flatnonzero(b_grip >= 0)
        return self.free[a], moving, b_grip[moving], point

    def _segments(self, x: FloatArray, val: FloatArray, der: FloatArray) -> None:
        if not self.segments:
            return
        *_, length, c_max, c_min, row_seg, row_kind = self._segment_table
        ga, moving, gb, point = self._segment_ends
        P = self._free_geometry(x)[0]
        pb = point.copy()
        pb[moving] = P[gb]
        d = P[ga] - pb
        dist = np.sqrt(np.add.reduce(d * d, axis=1))  # as np.linalg.norm of each
        u = d / np.maximum(dist, 1e-12)[:, None]
        tg2 = np.tan(self.settings.gamma) ** 2
        # values and gradients (with respect to the free end) of the three families
        vals = np.empty((3, len(d)))
        vals[0] = c_max * length - dist
        vals[1] = dist - c_min * length
        vals[2] = tg2 * (d[:, 0] ** 2 + d[:, 1] ** 2) - d[:, 2] ** 2
        grads = np.empty((3, len(d), 3))
        np.negative(u, out=grads[0])
        grads[1] = u
        grads[2, :, :2] = 2 * tg2 * d[:, :2]
        grads[2, :, 2] = -2 * d[:, 2]
        val[:] = vals[row_kind, row_seg]
        der[:] = grads[row_kind, row_seg]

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

    def _landing(self, x: FloatArray, val: FloatArray, der: FloatArray) -> None:
        """Height above the mold minus c_land times the plan-view distance to the target
        beyond ``land_radius`` [m], for the guarded grippers: a gripper comes down to the
        mold (within GrpTol it is placed for good) only near its target. Example 2's
        (2,2) came down 16-18 mm from its target where (a), measured from a front right
        under it, asked almost nothing, and was placed there."""
        s = self.settings
        rows = self._guarded
        if len(rows) == 0:
            return
        _, Pf, above, up = self._free_geometry(x)
        dxy = Pf[rows, :2] - self._free_targets[rows, :2]
        r = np.sqrt(np.add.reduce(dxy**2, axis=1) + CONE_EPS**2)
        np.subtract(above[rows], s.c_land * (r - s.land_radius), out=val)
        np.subtract(up[rows, :2], s.c_land * dxy / r[:, None], out=der[:, :2])
        der[:, 2] = 1.0

    # ---- beyond the paper: a gripper within L_tol of its target stays so
    def _ball(self, x: FloatArray, val: FloatArray, der: FloatArray) -> None:
        """L_tol minus the distance to the target of every free gripper within L_tol of it
        at the start [m]. The paper's constraints vanish within L_tol, so nothing stopped a
        gripper there from being drawn out again, where (b) and (c) then hold at once from
        a start that violates them (the gentle 3x2 kit's (1,1) left at 21.3 mm and its
        next waypoint missed the cone by 0.8 mm). The ball is ``BALL_MARGIN`` smaller than
        L_tol: a gripper left on its edge counted as farther than L_tol at the next
        iteration by round-off, where the cone then applied at once (gentle 3x2: drawn to
        20.000 mm, it started that iteration 1.9 mm outside the cone)."""
        rows = self._ball_rows
        if len(rows) == 0:
            return
        d = self._free_geometry(x)[1][rows] - self._free_targets[rows]
        dist = np.sqrt(np.add.reduce(d**2, axis=1) + CONE_EPS**2)
        val[:] = self.settings.L_tol - BALL_MARGIN - dist
        np.divide(d, dist[:, None], out=der)
        np.negative(der, out=der)

    def _floor(self, x: FloatArray, val: FloatArray, der: FloatArray) -> None:
        """Every free gripper stays on or above the mold (it cannot enter it) [m]."""
        _, _, above, up = self._free_geometry(x)
        val[:] = above
        der[:] = up

    @cached_property
    def _ball_rows(self) -> np.ndarray:
        """Positions in ``free`` of the grippers the ball keeps (within L_tol of their
        targets at the start)."""
        return np.flatnonzero(~self.active & self.settings.stay_near_target)

    @cached_property
    def _rows(self) -> tuple[tuple[str, object, slice, np.ndarray], ...]:
        """Per family, in the order of ``evaluate``'s rows: its name, method, rows and the
        gripper of each row (its position in ``free``; for a segment its free end). The
        one description of the row layout that ``scale`` and ``_pattern`` read."""
        nf = len(self.free)
        seg_a = np.zeros(0, dtype=int)
        if self.segments:
            a, *_, row_seg, _ = self._segment_table
            seg_a = a[row_seg]
        families = (("a", self._height, np.arange(nf)), ("b", self._cone, self._cone_rows),
                    ("cd", self._segments, seg_a), ("ball", self._ball, self._ball_rows),
                    ("landing", self._landing, self._guarded),
                    ("floor", self._floor, np.arange(nf)))
        out, start = [], 0
        for name, family, own in families:
            out.append((name, family, slice(start, start + len(own)), own))
            start += len(own)
        return tuple(out)

    def _family_rows(self, name: str) -> slice:
        """The rows of family ``name`` (``_rows``)."""
        return next(rows for n, _, rows, _ in self._rows if n == name)

    @cached_property
    def scale(self) -> FloatArray:
        """Per-constraint scale ``(m,)``: values divided by it are lengths in units of the
        move limit (the inclination family, in m^2, is divided by dG times the segment
        length)."""
        dg = self.settings.move_limit
        scale = np.full(self._rows[-1][2].stop, dg)
        if self.segments:
            *_, length, _, _, row_seg, row_kind = self._segment_table
            incl = row_kind == 2
            scale[self._family_rows("cd")][incl] = dg * length[row_seg[incl]]
        return scale

    @cached_property
    def _pattern(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Where ``evaluate`` puts the derivatives of the families: the rows ``(m, 1)``
        and columns ``(m, n_axes)`` of every row's own gripper, and the rows and columns
        of the segments' other ends that are free grippers (with the opposite sign)."""
        block = np.concatenate([own for *_, own in self._rows]).astype(int)
        other = np.full(len(block), -1)
        if self.segments:
            _, b_col, *_, row_seg, _ = self._segment_table
            other[self._family_rows("cd")] = b_col[row_seg]
        na = len(self.axes)
        cols = np.arange(na)[None, :]
        rows = np.arange(len(block))
        two = np.flatnonzero(other >= 0)
        return (rows[:, None], block[:, None] * na + cols, two[:, None],
                other[two][:, None] * na + cols)

    @cached_property
    def _kernel(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The iteration's constraints packed for the compiled kernel (``_cdrape.c``), or
        None without it (or for a mold that is not a polynomial with non-negative
        exponents). A float64 array: c_dist,mold, c_sat,mold, tan(beta / 2), tan(gamma)^2,
        ``CONE_EPS``^2, L_tol - ``BALL_MARGIN``, c_land, land_radius, then the positions
        at the start ``(N, 3)``, the free grippers' nearest fronts and targets ``(n_free,
        3)`` each, the segments' fixed ends ``(n_seg, 3)``, L_seg, c_max and c_min
        ``(n_seg,)`` each and the coefficients of the mold's Horner schemes (height,
        d/dx, d/dy); an int64 array: N, n_free, n, the cone, segment, (c)/(d), ball and
        landing row counts, m, then ``flat``, ``free``, (a)'s kept flags, the cone rows,
        the segments' free ends and other grippers (-1: a fixed point; storage
        positions), each (c)/(d) row's segment and family (0 upper, 1 lower, 2
        inclination), the ball and landing rows, and per Horner scheme its number of
        rows and each row's length (``polynomial._Horner.rows``)."""
        surf = self.surface
        if cdrape is None or not isinstance(surf, PolynomialSurface):
            return None
        packed = surf.packed_schemes(((0, 0), (1, 0), (0, 1)))
        if packed is None:
            return None
        h_int, h_coef = packed
        s = self.settings
        nf = len(self.free)
        segs = self.segments
        if segs:
            a, _, b_grip, point, length, c_max, c_min, row_seg, row_kind = self._segment_table
            ga = self.free[a]
        else:
            ga = b_grip = row_seg = row_kind = np.zeros(0, dtype=int)
            point = np.zeros((0, 3))
            length = c_max = c_min = np.zeros(0)
        m = self._rows[-1][2].stop
        ints = np.concatenate([
            [len(self.base), nf, len(self.flat), len(self._cone_rows), len(segs),
             len(row_seg), len(self._ball_rows), len(self._guarded), m],
            self.flat, self.free, self._height_kept, self._cone_rows, ga, b_grip, row_seg,
            row_kind, self._ball_rows, self._guarded, h_int]).astype(np.int64)
        floats = np.concatenate([
            [s.c_dist_mold, s.c_sat_mold, np.tan(0.5 * s.beta), np.tan(s.gamma) ** 2,
             CONE_EPS**2, s.L_tol - BALL_MARGIN, s.c_land, s.land_radius],
            np.asarray(self.base, dtype=float).ravel(),
            np.asarray(self.near_front, dtype=float).ravel(), self._free_targets.ravel(),
            point.ravel(), length, c_max, c_min, h_coef]).astype(float)
        return floats, ints

    def _values(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """All constraint values ``(m,)`` and their rows' derivatives ``(m, 3)``: by the
        compiled kernel where it is built (``_kernel``), else by the numpy families (the
        same values, bit for bit)."""
        kernel = self._kernel
        if kernel is None:
            return self._values_numpy(x)
        m = self._rows[-1][2].stop
        val = np.empty(m)
        der = np.empty((m, 3))
        cdrape.constraint_values(kernel[0], kernel[1],
                                  np.ascontiguousarray(x, dtype=float), val, der)
        return val, der

    def _values_numpy(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``_values`` by the numpy families."""
        m = self._rows[-1][2].stop
        val = np.empty(m)
        der = np.empty((m, 3))
        for _, family, rows, _ in self._rows:
            family(x, val[rows], der[rows])
        return val, der

    def evaluate(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """All constraint values ``(m,)`` and their Jacobian ``(m, n)``."""
        val, der = self._values(x)
        if len(self.axes) != 3:
            der = der[:, self.axes]
        rows, cols, rows_b, cols_b = self._pattern
        jac = np.zeros((len(val), len(x)))
        jac[rows, cols] = der
        jac[rows_b, cols_b] -= der[rows_b[:, 0]]
        return val, jac

    def scaled(self, x: FloatArray, factor: FloatArray, lower: FloatArray | None = None
               ) -> tuple[FloatArray, FloatArray]:
        """``evaluate``'s values divided by ``scale`` (minus ``lower``, when given) and its
        Jacobian times ``factor`` ``(m,)`` row by row: what SLSQP's subproblems read
        (``incremental._scaled_constraints``). With the kernel in two calls and no
        temporaries (Example 2's subproblems: ~32,000 points), the same values bit for
        bit as numpy's ``evaluate`` and the same arithmetic after it."""
        if self._kernel is None or cdrape is None:
            val, jm = self.evaluate(x)
            val = val / self.scale if lower is None else val / self.scale - lower
            return val, jm * factor[:, None]
        val, der = self._values(x)
        m = len(val)
        own, two, other, axes = self._kernel_pattern
        val_out = np.empty(m)
        jac = np.empty((m, len(x)))
        cdrape.constraint_rows(val, der, self.scale, _EMPTY if lower is None else
                               np.ascontiguousarray(lower, dtype=float),
                               np.ascontiguousarray(factor, dtype=float), own, two, other,
                               axes, val_out, jac)
        return val_out, jac

    @cached_property
    def _kernel_pattern(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``_pattern`` for ``cdrape.constraint_rows``: each row's own columns ``(m,
        n_axes)``, the rows with a second gripper, their columns, and the axes, int64."""
        _, cols, rows_b, cols_b = self._pattern
        return tuple(np.ascontiguousarray(a, dtype=np.int64)
                     for a in (cols, rows_b[:, 0], cols_b, self.axes))  # type: ignore[return-value]

    def violation(self, x: FloatArray) -> float:
        """Largest violation of any constraint [m or m^2]; 0 when feasible."""
        val = self._values(x)[0]
        return float(max(0.0, -np.min(val, initial=0.0)))

    def worst_violation(self, x: FloatArray, ids: list[str]) -> str:
        """What the most violated constraint at ``x`` asks, in words, with the gripper
        ``ids`` (storage order); "" when every constraint holds. The row is the one whose
        value [m or m^2] is lowest, the one ``violation`` reports."""
        val = self._values(x)[0]
        if len(val) == 0 or not val.min() < 0.0:
            return ""
        r = int(np.argmin(val))
        name, rows, own = next((n, rows, own) for n, _, rows, own in self._rows
                               if rows.start <= r < rows.stop)
        k = r - rows.start
        g = ids[int(self.free[own[k]])]
        if name == "cd":
            *_, row_seg, row_kind = self._segment_table
            seg = self.segments[int(row_seg[k])]
            span = f"the span {g} - " + (ids[seg.b] if seg.b >= 0 else
                                         "a fixed end (contact front, placed or held gripper)")
            return (f"(c) {span} longer than "
                    f"{'its fabric' if seg.relaxed else 'c_max,seg times its fabric'}",
                    f"(c) {span} shorter than c_min,seg times its fabric",
                    f"(d) {span} steeper than gamma")[int(row_kind[k])]
        return {"a": f"(a) {g} below the height it must keep above the mold",
                "b": f"(b) {g} outside its target cone",
                "ball": f"{g} drawn out of L_tol of its target",
                "landing": f"{g} coming down away from its target (landing guard)",
                "floor": f"{g} below the mold"}[name]

    def named_values(self, x: FloatArray) -> dict[str, FloatArray]:
        """Values of each family, for diagnostics and independent checks."""
        val = self._values(x)[0]
        return {name: val[rows] for name, _, rows, _ in self._rows}
