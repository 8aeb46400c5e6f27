"""The cable ply model (paper Sec. 3): cables between grippers, contact, diagonals.

A ply is a set of planar cables (``flexplan.cable.beam``) hung between gripper centres:
edge cables between edge neighbours and, in 3D, two diagonal cables per unit cell whose
fabric lengths follow the cell's shear (parallelogram assumption, Sec. 3.3). Where a
cable has touched the mold (``ContactState``) it is split into sub-cables ("spans")
between grippers and contact fronts.

Unknowns and the equations that fix them (the choice asked for in the issue):
the horizontal force H of every span is fixed by its fabric length; the tilt of every
free gripper is fixed by **moment balance** of the edge spans attached to it. A suction
cup on its bellow rotates freely (up to the tilt limit), so it can carry no net moment:
the bending moments EI z'' of its edge cables must balance, in both horizontal
directions. This replaces the paper's minimisation of the squared reaction forces
(its ref. [17]) by the physical condition; it is a square system solved by Newton's
method with an exact Jacobian, and it reduces to the paper's zero-moment end condition
at a gripper with one cable (2D strip ends, ply corners along each edge direction).
A gripper whose balanced tilt would exceed ``max_tilt`` is held at the tilt limit (its
bellow stop takes the moment): the prescribed-slope condition of Sec. 3.1.
Diagonal spans take the slopes of their grippers' tilts but do not enter the balance:
they are not fibres (paper Fig. 10) and stand for the cell's interior only.
Contact fronts and placed grippers are pinned (zero moment) ends: the angle at which
the ply leaves the mold there is what the optimizer minimises.

All positions [m], forces [N], moments [N m]; 2D problems lie in the plane y = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from flexplan.cable.beam import singular_loads, solve_length, solve_shape
from flexplan.cable.contact import ContactState
from flexplan.geometry.cells import cell_cos_angle, diagonal_lengths
from flexplan.geometry.surface import FloatArray, Surface
from flexplan.ply import Ply

#: Samples along every span for contact, penetration and output.
SPAN_SAMPLES = 33
#: Spans shorter than this in fabric [m] are dropped (a front sitting on a gripper).
MIN_SPAN_FABRIC = 1e-6
#: Newton tolerance on the moment residual, relative to EI/length [-].
MOMENT_RTOL = 1e-10
MAX_TILT_NEWTON = 30
#: Steps of the joint (H, tilt) Newton from a warm start before falling back.
JOINT_NEWTON = 6
#: A joint Newton step below this (relative in H, absolute in slope) ends the solve.
JOINT_ACCEPT_STEP = 1e-7
#: Largest Newton change of a gripper slope per step [-] (keeps Newton on one branch).
MAX_TILT_STEP = 0.25


@dataclass(frozen=True)
class Cable:
    """A cable of the ply between grippers ``a`` and ``b`` (storage positions)."""

    kind: str  #: ``"edge"`` or ``"diagonal"``
    a: int
    b: int
    length: float  #: fabric length [m]; for diagonals the unsheared length
    cell: int = -1  #: unit cell of a diagonal, -1 for edges


def build_cables(ply: Ply) -> list[Cable]:
    """Edge cables (x then y) and, for 3D plies, two diagonals per unit cell."""
    g = ply.grid
    cables = [Cable("edge", a, b, g.pitch_x) for a, b in g.x_edges]
    cables += [Cable("edge", a, b, g.pitch_y) for a, b in g.y_edges]
    diag = float(np.hypot(g.pitch_x, g.pitch_y))
    for k, (c0, c1, c2, c3) in enumerate(g.cells):
        cables.append(Cable("diagonal", c0, c2, diag, k))
        cables.append(Cable("diagonal", c1, c3, diag, k))
    return cables


@dataclass(frozen=True)
class Layout:
    """The spans of a ply for one contact state: index arrays, built once per state."""

    cable: np.ndarray  #: (n_s,) cable of each span
    s0: FloatArray  #: (n_s,) fabric coordinate of the span's end A on its cable [m]
    s1: FloatArray  #: (n_s,) same for end B; NaN: the cable's (shear-dependent) length
    grip: np.ndarray  #: (n_s, 2) gripper at each end, -1 for a front
    fixed: FloatArray  #: (n_s, 2, 3) fixed end points (fronts, placed grippers) [m]
    is_fixed: np.ndarray  #: (n_s, 2) bool: end is a front or a placed gripper (pinned)
    edge: np.ndarray  #: (n_s,) bool: span of an edge cable (enters the moment balance)
    free_grippers: np.ndarray  #: (n_f,) grippers whose tilt is unknown
    whole_diagonal_cells: np.ndarray  #: cells whose two diagonals are untouched


@dataclass(frozen=True)
class Front:
    """Where the ply leaves the mold: an end of a contact interval or a placed gripper."""

    span: int  #: span index
    end: int  #: 0 (end A) or 1 (end B) of the span
    point: FloatArray  #: (3,) [m]
    angle: float  #: ply-mold angle [rad]


@dataclass(frozen=True)
class PlyEvaluation:
    """One evaluation of the ply model for gripper positions and a contact state."""

    positions: FloatArray  #: (N, 3) gripper positions [m]
    layout: Layout
    ends: FloatArray  #: (n_s, 2, 3) span end points [m]
    H: FloatArray  #: (n_s,) horizontal force of each span [N]
    fabric: FloatArray  #: (n_s,) fabric length of each span [m]
    points: FloatArray  #: (n_s, m, 3) samples along each span [m]
    s: FloatArray  #: (n_s, m) fabric coordinate of each sample on its cable [m]
    gap: FloatArray  #: (n_s, m) vertical height of each sample above the mold [m]
    taut: np.ndarray  #: (n_s,) bool: chord at least the fabric length (no slack solution)
    tilt: FloatArray  #: (N, 2) gripper tangent-plane gradient [dz/dx, dz/dy] [-]
    tilt_limited: np.ndarray  #: (N,) bool: held at the tilt limit
    end_slopes: FloatArray  #: (n_s, 2) slope dz/dt at both ends [-]
    end_shears: FloatArray  #: (n_s, 2) vertical support forces at both ends [N]
    cell_cos: FloatArray  #: (n_cells,) fibre-angle cosine per cell [-]
    crossover_gap: FloatArray  #: (n_cells,) diagonal crossover height above the mold [m]
    replaced: np.ndarray  #: (n_s,) bool: lower diagonal replaced by its two halves
    converged: bool = True  #: the gripper moment balance converged
    fronts: tuple[Front, ...] = field(default=())

    @property
    def penetration(self) -> float:
        """Phi: sum of the penetration depths at all span samples [m] (paper Eq. 3)."""
        g = self.gap[~self.replaced]
        return float(np.sum(np.maximum(-g, 0.0)))

    @property
    def max_penetration(self) -> float:
        """Deepest sample below the mold [m] (0 when none)."""
        g = self.gap[~self.replaced]
        return float(max(0.0, -np.min(g, initial=0.0)))

    @property
    def front_angle_sum(self) -> float:
        """Sum of the ply-mold angles at the contact fronts [rad] (paper Eq. 3)."""
        return float(sum(f.angle for f in self.fronts))

    @property
    def max_gap(self) -> float:
        """Largest height of the ply above the mold over all spans [m]."""
        g = self.gap[~self.replaced]
        return float(np.max(g, initial=0.0))

    def reactions(self, n_grippers: int) -> FloatArray:
        """Force every gripper exerts on the ply, ``(N, 3)`` [N] (horizontal H, vertical shear)."""
        out = np.zeros((n_grippers, 3))
        d = self.ends[:, 1, :2] - self.ends[:, 0, :2]
        span = np.linalg.norm(d, axis=1)
        u = d / np.maximum(span, 1e-300)[:, None]
        H = np.where(self.taut, 0.0, self.H)
        for end, sign in ((0, -1.0), (1, 1.0)):
            g = self.layout.grip[:, end]
            ok = (g >= 0) & ~self.replaced
            np.add.at(out[:, :2], g[ok], (sign * H[ok])[:, None] * u[ok])
            np.add.at(out[:, 2], g[ok], self.end_shears[ok, end])
        return out

    @property
    def max_tilt(self) -> float:
        """Largest gripper tilt [rad]."""
        return float(np.arctan(np.max(np.linalg.norm(self.tilt, axis=1), initial=0.0)))


class PlyModel:
    """Evaluates the cable model of one ply on one mold.

    ``evaluate(positions, state)`` is pure apart from a warm-start cache (previous H
    and tilts), which only changes how fast Newton converges, never the answer.
    """

    def __init__(self, ply: Ply, surface: Surface, *, samples: int = SPAN_SAMPLES):
        self.ply = ply
        self.surface = surface
        self.grid = ply.grid
        self.material = ply.material
        self.cables = build_cables(ply)
        self.samples = samples
        self.is_2d = surface.dim == 2
        self._layouts: dict[ContactState, Layout] = {}
        self._warm: dict[tuple[ContactState, str], FloatArray] = {}
        self.evaluations = 0
        self._t = np.linspace(0.0, 1.0, samples)
        self.last_converged = True
        self.fast_solves = 0
        self._warm_halves: dict[tuple, FloatArray] = {}

    # ------------------------------------------------------------------ layout

    @cached_property
    def diagonal_pairs(self) -> dict[int, tuple[int, int]]:
        """Cell -> the indices of its two diagonal cables (corner0-2, corner1-3)."""
        out: dict[int, list[int]] = {}
        for k, c in enumerate(self.cables):
            if c.kind == "diagonal":
                out.setdefault(c.cell, []).append(k)
        return {cell: (v[0], v[1]) for cell, v in out.items()}

    def layout(self, state: ContactState) -> Layout:
        """The spans for a contact state (cached)."""
        cached = self._layouts.get(state)
        if cached is not None:
            return cached
        rows: list[tuple[int, float, float, int, int, FloatArray, FloatArray, bool, bool]] = []
        nan3 = np.full(3, np.nan)
        untouched: set[int] = set()
        for k, c in enumerate(self.cables):
            ivs = state.on_cable(k)
            if c.kind == "diagonal" and not ivs:
                untouched.add(k)
            length = state.frozen_length(k) if c.kind == "diagonal" else c.length
            cuts: list[tuple[float, int, FloatArray, bool]] = []  # (s, gripper, point, fixed)
            pa = state.placed_position(c.a) if state.is_placed(c.a) else nan3
            cuts.append((0.0, c.a, pa, state.is_placed(c.a)))
            for iv in ivs:
                cuts.append((iv.s0, -1, np.asarray(iv.p0), True))
                cuts.append((iv.s1, -1, np.asarray(iv.p1), True))
            pb = state.placed_position(c.b) if state.is_placed(c.b) else nan3
            end_s = np.nan if length is None else float(length)
            cuts.append((end_s, c.b, pb, state.is_placed(c.b)))
            for m in range(0, len(cuts), 2):
                (sa, ga, xa, fa), (sb, gb, xb, fb) = cuts[m], cuts[m + 1]
                if np.isfinite(sb) and sb - sa < MIN_SPAN_FABRIC:
                    continue
                rows.append((k, sa, sb, ga, gb, xa, xb, fa, fb))
        n = len(rows)
        grip = np.array([[r[3], r[4]] for r in rows], dtype=int).reshape(n, 2)
        fixed = np.array([[r[5], r[6]] for r in rows], dtype=float).reshape(n, 2, 3)
        is_fixed = np.array([[r[7], r[8]] for r in rows], dtype=bool).reshape(n, 2)
        cable = np.array([r[0] for r in rows], dtype=int)
        edge = np.array([self.cables[k].kind == "edge" for k in cable], dtype=bool)
        free = np.array(sorted(g for g in range(self.grid.count) if not state.is_placed(g)),
                        dtype=int)
        cells = np.array(sorted(cell for cell, (d1, d2) in self.diagonal_pairs.items()
                                if d1 in untouched and d2 in untouched), dtype=int)
        lay = Layout(cable=cable, s0=np.array([r[1] for r in rows], dtype=float),
                     s1=np.array([r[2] for r in rows], dtype=float), grip=grip, fixed=fixed,
                     is_fixed=is_fixed, edge=edge, free_grippers=free,
                     whole_diagonal_cells=cells)
        self._layouts[state] = lay
        return lay

    # ------------------------------------------------------------------ evaluation

    def cable_lengths(self, cell_cos: FloatArray, state: ContactState) -> FloatArray:
        """Fabric length of every cable [m]; diagonals follow the cells' shear, given as
        the fibre-angle cosine of every cell ``(n_cells,)`` (``cell_cos_angle``)."""
        lengths = np.array([c.length for c in self.cables], dtype=float)
        if not self.diagonal_pairs:
            return lengths
        cos = cell_cos
        d02, d13 = diagonal_lengths(cos, self.grid.pitch_x, self.grid.pitch_y)
        for cell, (k02, k13) in self.diagonal_pairs.items():
            lengths[k02] = state.frozen_length(k02) or d02[cell]
            lengths[k13] = state.frozen_length(k13) or d13[cell]
        return lengths

    def _span_geometry(self, lay: Layout, positions: FloatArray, lengths: FloatArray):
        ends = lay.fixed.copy()
        for e in (0, 1):
            use = ~lay.is_fixed[:, e]
            ends[use, e] = positions[lay.grip[use, e]]
        s1 = np.where(np.isnan(lay.s1), lengths[lay.cable], lay.s1)
        fabric = s1 - lay.s0
        dxy = ends[:, 1, :2] - ends[:, 0, :2]
        span = np.linalg.norm(dxy, axis=1)
        direction = dxy / np.maximum(span, 1e-12)[:, None]
        rise = ends[:, 1, 2] - ends[:, 0, 2]
        return ends, fabric, span, direction, rise

    def _slopes(self, lay: Layout, tilt: FloatArray, direction: FloatArray) -> FloatArray:
        s = np.zeros((len(lay.cable), 2))
        for e in (0, 1):
            g = lay.grip[:, e]
            use = ~lay.is_fixed[:, e]
            s[use, e] = np.einsum("ij,ij->i", tilt[g[use]], direction[use])
        return s

    def _solve_spans(self, span, rise, fabric, slopes, free_end, H_guess):
        mat = self.material
        q = mat.mg * np.sqrt(span**2 + rise**2) / np.maximum(span, 1e-12)
        return solve_length(span, rise, q, mat.EI, fabric, slopes[:, 0], slopes[:, 1],
                            free_end[:, 0], free_end[:, 1], H_guess=H_guess)

    def evaluate(self, positions: FloatArray, state: ContactState | None = None) -> PlyEvaluation:
        """Hang the ply from gripper ``positions`` ``(N, 3)`` [m] with contact ``state``.

        Floating-point warnings are silenced here: a span far outside the model's range
        (say, near a critical load) may overflow, and comes back flagged (``converged``,
        ``taut``) rather than as noise on the user's terminal.
        """
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return self._evaluate(positions, state)

    def _evaluate(self, positions: FloatArray, state: ContactState | None) -> PlyEvaluation:
        state = state or ContactState()
        self.evaluations += 1
        P = np.asarray(positions, dtype=float).reshape(self.grid.count, 3).copy()
        for g, p in zip(state.placed, state.placed_at, strict=True):
            P[g] = p
        lay = self.layout(state)
        if len(lay.cable) == 0:
            return self._fully_draped(P, state, lay)
        cos = cell_cos_angle(P, self.grid.cells)
        lengths = self.cable_lengths(cos, state)
        ends, fabric, span, direction, rise = self._span_geometry(lay, P, lengths)
        free_end = lay.is_fixed.copy()
        tilt, limited, sol = self._solve_tilts(lay, state, span, rise, fabric, direction,
                                               free_end)
        H = sol.H
        shape = sol.shape
        t = self._t[None, :] * span[:, None]
        z = shape.z(t)
        pts = ends[:, :1, :] + np.zeros((1, self.samples, 1))
        pts[:, :, :2] = ends[:, 0, None, :2] + t[:, :, None] * direction[:, None, :]
        pts[:, :, 2] = ends[:, 0, None, 2] + z
        s_local = self._arc_coordinates(pts, fabric)
        s_abs = lay.s0[:, None] + s_local
        gap = self._gap(pts)
        replaced = np.zeros(len(lay.cable), dtype=bool)
        n_cells = len(self.grid.cells)
        crossover = np.full(n_cells, np.nan)
        end_slopes = shape.end_slopes()
        end_shears = shape.end_shears()
        taut = sol.taut
        extra = self._postprocess_diagonals(lay, P, tilt, pts, s_abs, gap, fabric, crossover)
        if extra is not None:
            (rep_idx, add) = extra
            replaced[rep_idx] = True
            lay = _extend_layout(lay, add["cable"], add["s0"], add["s1"], add["grip"],
                                 add["fixed"])
            ends = np.concatenate([ends, add["ends"]])
            H = np.concatenate([H, add["H"]])
            fabric = np.concatenate([fabric, add["fabric"]])
            pts = np.concatenate([pts, add["points"]])
            s_abs = np.concatenate([s_abs, add["s"]])
            gap = np.concatenate([gap, add["gap"]])
            taut = np.concatenate([taut, add["taut"]])
            replaced = np.concatenate([replaced, np.zeros(len(add["H"]), dtype=bool)])
            end_slopes = np.concatenate([end_slopes, add["end_slopes"]])
            end_shears = np.concatenate([end_shears, add["end_shears"]])
        full_tilt = np.zeros((self.grid.count, 2))
        full_tilt[lay.free_grippers] = tilt[lay.free_grippers]
        placed = np.array(state.placed, dtype=int)
        if len(placed):
            full_tilt[placed] = self.surface.gradient(P[placed, :2])
        ev = PlyEvaluation(
            positions=P, layout=lay, ends=ends, H=H, fabric=fabric, points=pts, s=s_abs,
            gap=gap, taut=taut, tilt=full_tilt, tilt_limited=limited, end_slopes=end_slopes,
            end_shears=end_shears, cell_cos=cos, crossover_gap=crossover, replaced=replaced,
            converged=self.last_converged and bool(np.all(sol.ok | sol.taut)),
        )
        return _with_fronts(ev, self.surface)

    def _fully_draped(self, P: FloatArray, state: ContactState, lay: Layout) -> PlyEvaluation:
        """Evaluation of a ply whose every cable lies on the mold (no spans left)."""
        n_cells = len(self.grid.cells)
        tilt = np.zeros((self.grid.count, 2))
        placed = np.array(state.placed, dtype=int)
        if len(placed):
            tilt[placed] = self.surface.gradient(P[placed, :2])
        e2, e3 = np.zeros((0, 2)), np.zeros((0, self.samples))
        return PlyEvaluation(
            positions=P, layout=lay, ends=np.zeros((0, 2, 3)), H=np.zeros(0), fabric=np.zeros(0),
            points=np.zeros((0, self.samples, 3)), s=e3, gap=e3, taut=np.zeros(0, dtype=bool),
            tilt=tilt, tilt_limited=np.zeros(self.grid.count, dtype=bool), end_slopes=e2,
            end_shears=e2, cell_cos=cell_cos_angle(P, self.grid.cells),
            crossover_gap=np.full(n_cells, np.nan), replaced=np.zeros(0, dtype=bool))

    # ------------------------------------------------------------------ pieces

    def _gap(self, pts: FloatArray) -> FloatArray:
        flat = pts.reshape(-1, 3)
        return (flat[:, 2] - self.surface.height(flat[:, :2])).reshape(pts.shape[:2])

    @staticmethod
    def _arc_coordinates(pts: FloatArray, fabric: FloatArray) -> FloatArray:
        """Fabric coordinate of every sample from the span's end A, scaled to ``fabric``."""
        seg = np.linalg.norm(np.diff(pts, axis=1), axis=2)
        cum = np.concatenate([np.zeros((len(pts), 1)), np.cumsum(seg, axis=1)], axis=1)
        total = np.maximum(cum[:, -1:], 1e-300)
        return cum / total * fabric[:, None]

    def _moment_system(self, lay, tilt, span, rise, fabric, direction, free_end, H_guess,
                       unknown):
        """Moment residual ``(n_u,)`` [N m] of the free grippers, its Jacobian with respect
        to their tilts (H following each span's length constraint), and the span solution."""
        n = self.grid.count
        dim = 1 if self.is_2d else 2
        slopes = self._slopes(lay, tilt, direction)
        sol = self._solve_spans(span, rise, fabric, slopes, free_end, H_guess)
        if len(unknown) == 0:
            return np.zeros(0), np.zeros((0, 0)), sol
        M = sol.shape.end_moments()  # (n_s, 2) EI z'' at t = 0 and t = L
        sens = sol.shape.sensitivities()
        lH = np.where(np.abs(sens.dlength_dH) > 0, sens.dlength_dH, np.inf)
        dH_ds0 = -sens.dlength_dslope0 / lH
        dH_ds1 = -sens.dlength_dslope1 / lH
        dM = np.empty((len(span), 2, 2))  # [end of the moment, end of the slope]
        dM[:, 0, 0] = sens.dmoment0_dslope0 + sens.dmoment0_dH * dH_ds0
        dM[:, 0, 1] = sens.dmoment0_dslope1 + sens.dmoment0_dH * dH_ds1
        dM[:, 1, 0] = sens.dmoment1_dslope0 + sens.dmoment1_dH * dH_ds0
        dM[:, 1, 1] = sens.dmoment1_dslope1 + sens.dmoment1_dH * dH_ds1
        R = np.zeros((n, 2))
        J = np.zeros((n, 2, n, 2))
        use = lay.edge & ~sol.taut & np.all(np.isfinite(M), axis=1)
        for sidx in np.flatnonzero(use):
            d = direction[sidx]
            dd = np.outer(d, d)
            for e, sign in ((0, -1.0), (1, 1.0)):
                if lay.is_fixed[sidx, e]:
                    continue
                g = lay.grip[sidx, e]
                R[g] += sign * M[sidx, e] * d
                for f in (0, 1):
                    if not lay.is_fixed[sidx, f]:
                        J[g, :, lay.grip[sidx, f], :] += sign * dM[sidx, e, f] * dd
        idx = np.asarray(unknown, dtype=int)
        Rv = R[idx, :dim].ravel()
        Jm = J[np.ix_(idx, range(dim), idx, range(dim))].reshape(len(idx) * dim, -1)
        return Rv, Jm, sol

    def _solve_joint(self, lay, span, rise, fabric, direction, free_end, H, tilt, unknown):
        """Newton on H of every slack span and the tilts of the free grippers together
        (length constraints and moment balance), from a warm start. Returns
        ``(tilt, sol)`` or None when it does not converge within a few steps or leaves
        the first branch; the caller then falls back to the nested solve."""
        n_s = len(span)
        dim = 1 if self.is_2d else 2
        mat = self.material
        q = mat.mg * np.sqrt(span**2 + rise**2) / np.maximum(span, 1e-12)
        chord = np.hypot(span, rise)
        if np.any(chord >= fabric * (1 - 1e-9)) or not np.all(np.isfinite(H)):
            return None
        pole = singular_loads(span, mat.EI, free_end[:, 0], free_end[:, 1])[:, 0]
        if np.any(pole >= H):
            return None
        col = {g: k for k, g in enumerate(unknown)}
        nu = len(unknown) * dim
        tol_m = MOMENT_RTOL * mat.EI / max(self.grid.pitch_x, 1e-3)
        # (span, end) -> first design column of its gripper's tilt, -1 when not an unknown
        ends = np.full((n_s, 2), -1, dtype=int)
        for e in (0, 1):
            for i in np.flatnonzero(~lay.is_fixed[:, e]):
                g = int(lay.grip[i, e])
                if g in col:
                    ends[i, e] = n_s + col[g] * dim
        d = direction[:, :dim]
        for _ in range(JOINT_NEWTON):
            slopes = self._slopes(lay, tilt, direction)
            shape = solve_shape(span, rise, q, mat.EI, H, slopes[:, 0], slopes[:, 1],
                                free_end[:, 0], free_end[:, 1])
            r_len = shape.length() - fabric
            M = shape.end_moments()
            if not (np.all(np.isfinite(r_len)) and np.all(np.isfinite(M))):
                return None
            sens = shape.sensitivities()
            J = np.zeros((n_s + nu, n_s + nu))
            R = np.zeros(n_s + nu)
            R[:n_s] = r_len
            J[np.arange(n_s), np.arange(n_s)] = sens.dlength_dH
            dl_ds = np.stack([sens.dlength_dslope0, sens.dlength_dslope1], axis=1)
            dM_dH = np.stack([sens.dmoment0_dH, sens.dmoment1_dH], axis=1)
            dM_ds = np.stack([np.stack([sens.dmoment0_dslope0, sens.dmoment0_dslope1], 1),
                              np.stack([sens.dmoment1_dslope0, sens.dmoment1_dslope1], 1)], 1)
            self._assemble_joint(J, R, ends, lay.edge, d, dl_ds, M, dM_dH, dM_ds, n_s, dim)
            if (np.max(np.abs(r_len / fabric)) < 1e-11
                    and np.max(np.abs(R[n_s:]), initial=0.0) < tol_m):
                ok = np.ones(n_s, dtype=bool)
                return tilt, _JointSolution(H=H.copy(), shape=shape, ok=ok,
                                            taut=np.zeros(n_s, dtype=bool))
            try:
                step = np.linalg.solve(J, -R)
            except np.linalg.LinAlgError:
                return None
            H_new = H + step[:n_s]
            if np.any(H_new <= pole + 0.1 * (H - pole)):
                return None
            H = H_new
            tilt = tilt.copy()
            tilt[unknown, :dim] += step[n_s:].reshape(len(unknown), dim)
            if np.any(np.linalg.norm(tilt[unknown], axis=1) > np.tan(self.grid.max_tilt)):
                return None
            scale_H = np.abs(H) + mat.EI / span**2
            if (np.max(np.abs(step[:n_s]) / scale_H) < JOINT_ACCEPT_STEP
                    and np.max(np.abs(step[n_s:]), initial=0.0) < JOINT_ACCEPT_STEP):
                # Newton converges quadratically: after so small a step the residuals are
                # of the order of its square, far below the tolerances; only the shape is new
                slopes = self._slopes(lay, tilt, direction)
                shape = solve_shape(span, rise, q, mat.EI, H, slopes[:, 0], slopes[:, 1],
                                    free_end[:, 0], free_end[:, 1])
                return tilt, _JointSolution(H=H.copy(), shape=shape,
                                            ok=np.ones(n_s, dtype=bool),
                                            taut=np.zeros(n_s, dtype=bool))
        return None

    @staticmethod
    def _assemble_joint(J, R, ends, edge, d, dl_ds, M, dM_dH, dM_ds, n_s, dim):
        """Scatter the span sensitivities into the joint Newton system (in place).

        Rows ``< n_s``: length residuals; the rest: moment balance of the unknown tilts,
        to which only edge spans contribute (``edge``; diagonals are no fibres).
        ``ends[i, e]``: first column of the tilt at end ``e`` of span ``i`` (or -1).
        The slope at either end of span ``i`` is ``g . d_i``; the moment of its end ``e``
        acts on that end's gripper with the sign -1 at the start and +1 at the end.
        Entries are collected as (row, column, value) and summed with one ``bincount``.
        """
        n = J.shape[0]
        rows_j, cols_j, vals_j, rows_r, vals_r = [], [], [], [], []
        span_idx = np.arange(n_s)
        sign = (-1.0, 1.0)
        for f in (0, 1):
            use = ends[:, f] >= 0
            for k in range(dim):
                rows_j.append(span_idx[use])
                cols_j.append(ends[use, f] + k)
                vals_j.append(dl_ds[use, f] * d[use, k])
        for e in (0, 1):
            use = (ends[:, e] >= 0) & edge
            if not np.any(use):
                continue
            for k in range(dim):
                r = ends[use, e] + k
                rows_r.append(r)
                vals_r.append(sign[e] * M[use, e] * d[use, k])
                rows_j.append(r)
                cols_j.append(span_idx[use])
                vals_j.append(sign[e] * dM_dH[use, e] * d[use, k])
                for f in (0, 1):
                    both = ends[use, f] >= 0
                    for m in range(dim):
                        rows_j.append(r[both])
                        cols_j.append(ends[use, f][both] + m)
                        vals_j.append(sign[e] * dM_ds[use, e, f][both] * d[use, k][both]
                                      * d[use, m][both])
        if rows_j:
            flat = np.concatenate(rows_j) * n + np.concatenate(cols_j)
            J += np.bincount(flat, weights=np.concatenate(vals_j), minlength=n * n).reshape(n, n)
        if rows_r:
            R += np.bincount(np.concatenate(rows_r), weights=np.concatenate(vals_r), minlength=n)

    def _solve_tilts(self, lay, state, span, rise, fabric, direction, free_end):
        """Damped Newton on the moment balance of the free grippers' tilts (module doc).

        Returns the tilts ``(N, 2)``, the tilt-limited mask and the span solution. When
        Newton cannot reduce the residual any further, the best tilts found are kept and
        ``self.last_converged`` is False (the evaluation is then flagged, never raised).
        """
        n = self.grid.count
        dim = 1 if self.is_2d else 2
        key = (state, "tilt")
        tilt = np.zeros((n, 2))
        warm = self._warm.get(key)
        if warm is not None:
            tilt[:] = warm
        H_guess = self._warm.get((state, "H"))
        if H_guess is not None and len(H_guess) != len(span):
            H_guess = None
        limited = np.zeros(n, dtype=bool)
        max_slope = np.tan(self.grid.max_tilt)
        tol = MOMENT_RTOL * self.material.EI / max(self.grid.pitch_x, 1e-3)
        converged = False
        unknown = [int(g) for g in lay.free_grippers]
        if warm is not None and H_guess is not None:
            fast = self._solve_joint(lay, span, rise, fabric, direction, free_end,
                                     np.asarray(H_guess, dtype=float).copy(), tilt.copy(),
                                     unknown)
            if fast is not None:
                tilt, sol = fast
                self.last_converged = True
                self._warm[key] = tilt.copy()
                self._warm[(state, "H")] = sol.H.copy()
                self.fast_solves += 1
                return tilt, limited, sol
        R, J, sol = self._moment_system(lay, tilt, span, rise, fabric, direction, free_end,
                                        H_guess, unknown)
        for _ in range(MAX_TILT_NEWTON):
            if np.max(np.abs(R), initial=0.0) < tol:
                converged = True
                break
            try:
                step = np.linalg.solve(J, -R)
            except np.linalg.LinAlgError:
                step = np.linalg.lstsq(J, -R, rcond=None)[0]
            big = np.max(np.abs(step), initial=0.0)
            if big > MAX_TILT_STEP:
                step *= MAX_TILT_STEP / big
            norm0 = np.linalg.norm(R)
            accepted = False
            for alpha in (1.0, 0.5, 0.25, 0.125, 0.0625):
                trial = tilt.copy()
                trial[unknown, :dim] += alpha * step.reshape(len(unknown), dim)
                Rt, Jt, st = self._moment_system(lay, trial, span, rise, fabric, direction,
                                                 free_end, sol.H, unknown)
                if np.all(np.isfinite(Rt)) and np.linalg.norm(Rt) < norm0:
                    tilt, R, J, sol, accepted = trial, Rt, Jt, st, True
                    break
            if not accepted:
                break
            norm = np.linalg.norm(tilt, axis=1)
            over = (norm > max_slope * (1 + 1e-12)) & ~limited
            if np.any(over):
                # the bellow stop: hold at the tilt limit, drop that gripper's balance
                tilt[over] *= (max_slope / norm[over])[:, None]
                limited |= over
                unknown = [g for g in unknown if not limited[g]]
                R, J, sol = self._moment_system(lay, tilt, span, rise, fabric, direction,
                                                free_end, sol.H, unknown)
        self.last_converged = converged
        if converged:
            self._warm[key] = tilt.copy()
            self._warm[(state, "H")] = sol.H.copy()
            if len(self._warm) > 64:
                self._warm.clear()
        return tilt, limited, sol

    def _postprocess_diagonals(self, lay, P, tilt, pts, s_abs, gap, fabric, crossover):
        """Fig. 11: keep the higher diagonal of a cell, re-hang the lower one as two halves
        from its grippers to the midpoint of the higher one. Returns replaced spans and the
        added half spans, or None."""
        cells = lay.whole_diagonal_cells
        if len(cells) == 0:
            return None
        span_of = {int(c): i for i, c in enumerate(lay.cable)}
        rep, rows = [], []
        for cell in cells:
            k02, k13 = self.diagonal_pairs[int(cell)]
            i02, i13 = span_of[k02], span_of[k13]
            mid = {}
            for i in (i02, i13):
                mid[i] = _point_at(pts[i], s_abs[i] - s_abs[i, 0], 0.5 * fabric[i])
            hi, lo = (i02, i13) if mid[i02][2] >= mid[i13][2] else (i13, i02)
            m = mid[hi]
            crossover[cell] = m[2] - self.surface.height(m[None, :2])[0]
            rep.append(lo)
            rows.append((lo, m))
        n_add = 2 * len(rows)
        ends = np.zeros((n_add, 2, 3))
        grip = -np.ones((n_add, 2), dtype=int)
        cable = np.zeros(n_add, dtype=int)
        s0 = np.zeros(n_add)
        s1 = np.zeros(n_add)
        half = np.zeros(n_add)
        free_end = np.zeros((n_add, 2), dtype=bool)
        for r, (lo, m) in enumerate(rows):
            a, b = lay.grip[lo]
            L = fabric[lo]
            ends[2 * r] = (P[a], m)
            ends[2 * r + 1] = (m, P[b])
            grip[2 * r] = (a, -1)
            grip[2 * r + 1] = (-1, b)
            free_end[2 * r] = (lay.is_fixed[lo, 0], True)
            free_end[2 * r + 1] = (True, lay.is_fixed[lo, 1])
            cable[2 * r: 2 * r + 2] = lay.cable[lo]
            s0[2 * r], s1[2 * r] = 0.0, 0.5 * L
            s0[2 * r + 1], s1[2 * r + 1] = 0.5 * L, L
            half[2 * r: 2 * r + 2] = 0.5 * L
        dxy = ends[:, 1, :2] - ends[:, 0, :2]
        span = np.linalg.norm(dxy, axis=1)
        direction = dxy / np.maximum(span, 1e-12)[:, None]
        rise = ends[:, 1, 2] - ends[:, 0, 2]
        slopes = np.zeros((n_add, 2))
        for e in (0, 1):
            use = grip[:, e] >= 0
            slopes[use, e] = np.einsum("ij,ij->i", tilt[grip[use, e]], direction[use])
        key = (lay.free_grippers.tobytes(), cells.tobytes(), "halves")
        guess = self._warm_halves.get(key)
        if guess is not None and len(guess) != n_add:
            guess = None
        sol = self._solve_spans(span, rise, half, slopes, free_end, guess)
        if np.all(sol.ok | sol.taut):
            self._warm_halves[key] = sol.H.copy()
        t = self._t[None, :] * span[:, None]
        z = sol.shape.z(t)
        hp = np.zeros((n_add, self.samples, 3))
        hp[:, :, :2] = ends[:, 0, None, :2] + t[:, :, None] * direction[:, None, :]
        hp[:, :, 2] = ends[:, 0, None, 2] + z
        hs = s0[:, None] + self._arc_coordinates(hp, half)
        return rep, {
            "cable": cable, "s0": s0, "s1": s1, "grip": grip, "fixed": free_end,
            "ends": ends, "H": sol.H,
            "fabric": half, "points": hp, "s": hs, "gap": self._gap(hp), "taut": sol.taut,
            "end_slopes": sol.shape.end_slopes(), "end_shears": sol.shape.end_shears(),
        }


@dataclass(frozen=True)
class _JointSolution:
    """The span solution of the joint Newton, shaped like ``beam.LengthSolution``."""

    H: FloatArray
    shape: object
    ok: np.ndarray
    taut: np.ndarray


def _point_at(points: FloatArray, s: FloatArray, target: float) -> FloatArray:
    """Point ``(3,)`` at fabric coordinate ``target`` along sampled ``points`` ``(m, 3)``."""
    return np.array([np.interp(target, s, points[:, k]) for k in range(3)])


def _extend_layout(lay: Layout, cable, s0, s1, grip, is_fixed) -> Layout:
    n = len(cable)
    return Layout(
        cable=np.concatenate([lay.cable, cable]), s0=np.concatenate([lay.s0, s0]),
        s1=np.concatenate([lay.s1, s1]), grip=np.concatenate([lay.grip, grip]),
        fixed=np.concatenate([lay.fixed, np.full((n, 2, 3), np.nan)]),
        is_fixed=np.concatenate([lay.is_fixed, is_fixed]),
        edge=np.concatenate([lay.edge, np.zeros(n, dtype=bool)]),
        free_grippers=lay.free_grippers, whole_diagonal_cells=lay.whole_diagonal_cells,
    )


def _with_fronts(ev: PlyEvaluation, surface: Surface) -> PlyEvaluation:
    """Attach the contact fronts and their ply-mold angles to an evaluation.

    A front is a pinned span end on the mold: the end of a contact interval or a placed
    gripper. Its angle is the one between the span's exact end tangent and the mold's
    tangent plane, asin(|t . n|).
    """
    lay = ev.layout
    d = ev.ends[:, 1, :2] - ev.ends[:, 0, :2]
    d = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    mask = lay.is_fixed & ~np.isnan(lay.fixed[:, :, 0])  # a half diagonal's midpoint: no front
    mask &= ~ev.replaced[:, None]
    spans, ends = np.nonzero(mask)
    fronts: list[Front] = []
    if len(spans):
        p = ev.ends[spans, ends]
        t = np.column_stack([d[spans], ev.end_slopes[spans, ends]])
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        n = surface.normal(p[:, :2])
        ang = np.arcsin(np.clip(np.abs(np.einsum("ij,ij->i", t, n)), 0.0, 1.0))
        fronts = [Front(span=int(i), end=int(e), point=p[k].copy(), angle=float(ang[k]))
                  for k, (i, e) in enumerate(zip(spans, ends, strict=True))]
    return PlyEvaluation(**{**ev.__dict__, "fronts": tuple(fronts)})
