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

import ctypes
from collections import Counter
from dataclasses import dataclass, field, replace
from dataclasses import fields as dataclass_fields
from functools import cached_property
from pathlib import Path

import numpy as np

from flexplan.cable import beam
from flexplan.cable.beam import (
    solve_length,
    solve_shape,
)
from flexplan.cable.contact import ContactState
from flexplan.constants import LENGTH_RTOL, TAUT_H
from flexplan.geometry.cells import cell_cos_angle, diagonal_lengths
from flexplan.geometry.surface import FloatArray, Surface
from flexplan.ply import Ply

try:  # the compiled kernel (``_cbeam.c``); used where ``beam.USE_COMPILED`` says so
    from flexplan.cable import _cbeam
except ImportError:  # not built: the numpy path
    _cbeam = None

#: Samples along every span for contact, penetration and output.
SPAN_SAMPLES = 33
#: Spans shorter than this in fabric [m] are dropped (a front sitting on a gripper).
MIN_SPAN_FABRIC = 1e-6
#: Newton tolerance on the moment residual, relative to EI/length [-].
MOMENT_RTOL = 1e-10
MAX_TILT_NEWTON = 30
#: How a nested solve ends (``PlyModel.nested_exits``): converged; no shorter step
#: lowering the residual, or out of ``MAX_TILT_NEWTON`` steps, each with the last Newton
#: step below ``JOINT_ACCEPT_STEP`` ("at the floor": near-taut edges, whose H the length
#: tolerance leaves uncertain by ~1e-5 of itself, put the residual's round-off floor far
#: above the moment tolerance, and Newton creeps or stops there) or not. Bookkeeping only
#: (``benchmarks/bench_replay.py --paths``).
NESTED_EXITS = ("converged", "no descent at the floor", "no descent",
                "out of steps at the floor", "out of steps")
#: Steps of the joint (H, tilt) Newton from a warm start before falling back.
JOINT_NEWTON = 10
#: A joint Newton step below this (relative in H, absolute in slope) ends the solve.
JOINT_ACCEPT_STEP = 1e-7
#: Largest joint Newton change of log(H - H_pole) per step [-]; a copy that needs a
#: larger one (or a tilt step above ``MAX_TILT_STEP``) takes the nested solve.
MAX_LOG_STEP = 1.0
#: Largest Newton change of a gripper slope per step [-] (keeps Newton on one branch).
MAX_TILT_STEP = 0.25
#: The joint Newton in one call of the kernel where it is built and numpy's own LAPACK
#: solve is found for it (``_JointKernel.solve``, ``_numpy_dgesv``), with held grippers
#: where numpy's own exp is found too (``beam.LOOPS_SET``: their update is the loop's
#: ``_joint_update_numpy``, numpy's exp; without held grippers the loop's update is the
#: kernel's, the C library's exp): the same steps bit for bit as the Python loop (three
#: kernel calls and numpy's solve a step), which stays without the kernel and as the
#: reference the tests compare it with (False: the loop always).
FUSED_JOINT = True
#: The diagonals' post-processing after the span samples in one call of the kernel
#: (``_cbeam.diagonal_halves``) where it is built and numpy's own exp and log loops are
#: found for it (``beam._numpy_loops``): the same halves bit for bit, some 250 us less per
#: single evaluation of a 3x2 ply (False: the numpy code always, the tests' reference).
FUSED_HALVES = True
#: A joint Newton's answer sampled by the kernel (``_cbeam.tension_hang``) where it is
#: built with numpy's loops and every span is in tension: no ``CableShape`` built for it
#: (``_shape``), the same samples, end slopes and shears bit for bit (False: the numpy
#: code always).
FUSED_HANG = True
#: The spans' end points, fabric lengths, spans, directions and rises in one kernel call
#: (``_cbeam.span_geometry``; False: numpy, the same values).
FUSED_GEOMETRY = True
#: Shapes of the general closed form (a span in compression or near H = 0) sampled by the
#: kernel (``_cbeam.general_values``; False: numpy, the same values).
FUSED_GENERAL = True
#: Contact states whose layouts (with their joint Newton patterns) a model keeps, the
#: oldest dropped first; a batch replica keeps fewer, its patterns being ``copies`` times
#: larger (the 6x4 kit's batch of 69 copies: ~25 MB a state; every state was kept
#: before, and that plan had reached 1,042 MB after 27 iterations).
LAYOUT_CACHE = 8
REPLICA_LAYOUT_CACHE = 2
#: Joint Newton patterns a model keeps beyond its layouts' own, by the layout's structure
#: (``_joint_pattern``; a replica keeps fewer, as above): consecutive contact states often
#: differ only in where their fronts lie, not in which span ends hold a gripper.
PATTERN_CACHE = 48
REPLICA_PATTERN_CACHE = 4
#: Batch replicas (one per number of copies) a model keeps, the oldest dropped first: the
#: chunk sizes of ``evaluate_batch`` change as contact splits spans and grippers are
#: placed, and each replica holds its own layouts.
REPLICA_CACHE = 4
#: Spans solved together in one batch replica at most (``evaluate_batch`` solves larger
#: batches in chunks of copies): keeps a batch's quadrature nodes and joint Newton
#: patterns within a few tens of MB. The 3x2 kits' batches of 18 copies (at most ~600
#: spans) are one chunk.
BATCH_SPANS = 1500
#: [m] The first evaluation of a contact state starts from the last solved evaluation
#: when every gripper is within this of where it was then (``_inherited_start``).
INHERIT_DISTANCE = 1e-3
#: Contact states whose last converged solution (``WARM_FIELDS``) a model keeps as warm
#: starts, the least recently solved dropped first (``_remember``).
WARM_CACHE = 24
WARM_FIELDS = ("tilt", "H", "limited", "P")
#: Joint Newton rounds of ``_joint_holding``: each may add grippers held at the limit.
HOLD_ROUNDS = 3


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
    #: Index arrays derived from the layout alone (``PlyModel._joint_pattern``, ``_slopes``,
    #: ``_diagonal_spans``), built on first use: a contact state's layout is fixed while
    #: the optimizer moves the grippers thousands of times.
    cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)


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
    end_shears: FloatArray  #: (n_s, 2) vertical support forces at both ends [N]; 0 if taut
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
        """Force every gripper exerts on the ply, ``(N, 3)`` [N] (horizontal H, vertical
        shear). Taut spans are left out: an inextensible chord's tension is not determined."""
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
    and tilts). Where the equilibrium is unique (spans in tension) it only changes how
    fast Newton converges. A compressed span has several (the length-H curve of Fig. 13
    meets a fabric length up to four times), and there the warm start keeps the ply on
    the branch it was on: continuation, as the ply moves quasi-statically. The first
    evaluation of a new contact state starts from the state just solved at the same
    positions (``_inherited_start``, a commit), so a commit does not make the ply jump
    branch; only a cold start (nothing solved within ``INHERIT_DISTANCE``) begins from
    level grippers.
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
        self._layout_cache = LAYOUT_CACHE
        self._patterns: dict[tuple, _JointPattern] = {}
        self._pattern_cache = PATTERN_CACHE
        self._warm: dict[tuple[ContactState, str], FloatArray] = {}
        self.evaluations = 0
        self._t = np.linspace(0.0, 1.0, samples)
        self.last_converged = True
        #: warm single evaluations solved by the joint Newton (of them from the predictor),
        #: and batch copies in all and by the joint Newton: ``benchmarks/bench_solver.py``
        self.fast_solves = 0
        self.predicted_solves = 0
        #: first evaluations of a contact state solved from the last solved state's
        #: tilts and H (``_inherited_start``)
        self.inherited_solves = 0
        #: why joint Newton copies were left to the nested solve, counted by reason
        #: (shared with the batch replicas)
        self.joint_exits: Counter[str] = Counter()
        #: how nested solves ended, counted by reason (``NESTED_EXITS``; shared likewise)
        self.nested_exits: Counter[str] = Counter()
        #: the nested solves' Newton steps taken ("steps"), of them shortened to
        #: ``MAX_TILT_STEP`` ("capped") or by the line search ("damped"; shared likewise)
        self.nested_steps: Counter[str] = Counter()
        self.batch_copies = 0
        self.batch_fast = 0
        self._warm_halves: dict[tuple, FloatArray] = {}
        self._replicas: dict[int, PlyModel] = {}
        self._predictors: dict[ContactState, _Predictor] = {}
        self._lengths: dict[ContactState, tuple] = {}
        #: the last converged single evaluation: (layout, positions, H, tilts, held mask)
        self._last: tuple | None = None
        #: ``_balance_spans``'s last answer, with the span solution, layout and grippers
        #: it was for: the nested solve asks again for the Jacobian at an accepted trial
        self._balance_memo: tuple | None = None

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
        """The spans for a contact state (cached, ``LAYOUT_CACHE`` states)."""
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
        if len(self._layouts) >= self._layout_cache:
            del self._layouts[next(iter(self._layouts))]  # the oldest
        self._layouts[state] = lay
        return lay

    # ------------------------------------------------------------------ evaluation

    def cable_lengths(self, cell_cos: FloatArray, state: ContactState) -> FloatArray:
        """Fabric length of every cable [m]; diagonals follow the cells' shear, given as
        the fibre-angle cosine of every cell ``(n_cells,)`` (``cell_cos_angle``)."""
        base, cells, k02, k13, f02, f13 = self._length_index(state)
        lengths = base.copy()
        if len(cells) == 0:
            return lengths
        d02, d13 = diagonal_lengths(cell_cos, self.grid.pitch_x, self.grid.pitch_y)
        lengths[k02] = np.where(np.isnan(f02), d02[cells], f02)
        lengths[k13] = np.where(np.isnan(f13), d13[cells], f13)
        return lengths

    def _length_index(self, state: ContactState) -> tuple:
        """For ``cable_lengths`` (cached per state): the cables' unsheared lengths [m], the
        cells with diagonals, their 0-2 and 1-3 diagonal cables and those cables' frozen
        lengths [m] (NaN: not frozen, the length follows the shear)."""
        out = self._lengths.get(state)
        if out is None:
            if len(self._lengths) > 64:
                self._lengths.clear()
            pairs = sorted(self.diagonal_pairs.items())

            def frozen(k: int) -> float:
                return state.frozen_length(k) or np.nan

            out = (np.array([c.length for c in self.cables], dtype=float),
                   np.array([cell for cell, _ in pairs], dtype=int),
                   np.array([k02 for _, (k02, _) in pairs], dtype=int),
                   np.array([k13 for _, (_, k13) in pairs], dtype=int),
                   np.array([frozen(k02) for _, (k02, _) in pairs], dtype=float),
                   np.array([frozen(k13) for _, (_, k13) in pairs], dtype=float))
            self._lengths[state] = out
        return out

    def _span_geometry(self, lay: Layout, positions: FloatArray, lengths: FloatArray):
        """Each span's end points ``(n_s, 2, 3)`` [m] (gripper positions, fixed points
        where pinned), fabric length, horizontal span ``(n_s,)`` [m], unit direction
        ``(n_s, 2)`` and rise ``(n_s,)`` [m]; by the kernel where built (the same values)."""
        if FUSED_GEOMETRY and beam.USE_COMPILED:
            n = len(lay.cable)
            out = (np.empty((n, 2, 3)), np.empty(n), np.empty(n), np.empty((n, 2)),
                   np.empty(n))
            _cbeam.span_geometry(
                (lay.fixed, lay.is_fixed, lay.grip, np.ascontiguousarray(positions, float),
                 lay.s0, lay.s1, lay.cable, np.ascontiguousarray(lengths, dtype=float)), out)
            return out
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

    @staticmethod
    def _slope_grip(lay: Layout) -> np.ndarray:
        """The gripper whose tilt sets each span end's slope ``(n_s, 2)``, 0 at a pinned
        end (whose slope is then set to zero); cached per layout."""
        grip = lay.cache.get("slope_grip")
        if grip is None:
            grip = lay.cache["slope_grip"] = np.where(lay.is_fixed, 0, lay.grip)
        return grip

    def _slopes(self, lay: Layout, tilt: FloatArray, direction: FloatArray) -> FloatArray:
        """End slopes ``(n_s, 2)`` [-] of the spans: the gripper tilt along the span
        direction at a gripper end, zero at a pinned end (front or placed gripper)."""
        s = np.einsum("ijk,ik->ij", tilt[self._slope_grip(lay)], direction)
        s[lay.is_fixed] = 0.0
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
        P = self._with_placed(np.asarray(positions, dtype=float).reshape(self.grid.count, 3),
                              state)
        lay = self.layout(state)
        if len(lay.cable) == 0:
            return self._fully_draped(P, state, lay)
        cos = cell_cos_angle(P, self.grid.cells)
        lengths = self.cable_lengths(cos, state)
        ends, fabric, span, direction, rise = self._span_geometry(lay, P, lengths)
        free_end = lay.is_fixed.copy()
        tilt, limited, sol = self._solve_tilts(lay, state, span, rise, fabric, direction,
                                               free_end, positions=P)
        hung = self._hang(lay, state, P, ends, fabric, span, direction, tilt, sol)
        fronts = _front_arrays(hung["layout"], hung["ends"], hung["end_slopes"],
                               hung["replaced"], self.surface)
        return _evaluation(
            positions=P, tilt_limited=limited, cell_cos=cos,
            converged=self.last_converged and bool(np.logical_and.reduce(sol.ok | sol.taut)),
            fronts=_fronts(*fronts), **hung)

    def evaluate_batch(self, positions: FloatArray, state: ContactState | None = None,
                       predict: bool = True, nested: bool = True) -> list[PlyEvaluation]:
        """``evaluate`` of several gripper configurations ``(B, N, 3)`` [m] with one contact
        state, each equal to what ``evaluate`` gives (to the solvers' tolerances).

        Meant for finite-difference gradients: the B copies are solved together, as one
        ply of B disjoint copies (``_replica``) whose joint Newton is a stack of B small
        systems, so the cost of a batch is near that of one evaluation (batches of more
        than ``BATCH_SPANS`` spans in equal chunks of copies, for memory). Every copy starts
        from this model's warm start for ``state``; a copy whose joint Newton fails takes
        the nested solve on its own. The warm start is left as it was; the batch's
        finite-difference copies become the state's predictor of the next trial points
        (``_Predictor``), unless ``predict`` is False (a second, smaller batch around the
        same point), which also solves a single configuration as a batch of one, so as to
        leave the warm start alone. ``nested`` False: a copy whose joint Newton does not
        finish is left out (None in its place) instead of taking the nested solve (where
        the batch is solved as one; without a warm start every copy is evaluated alone).
        """
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return self._evaluate_batch(positions, state, predict, nested)

    def _evaluate_batch(self, positions: FloatArray, state: ContactState | None,
                        predict: bool = True, nested: bool = True) -> list[PlyEvaluation]:
        state = state or ContactState()
        N = self.grid.count
        Pb = np.asarray(positions, dtype=float).reshape(-1, N, 3)
        B = len(Pb)
        lay1 = self.layout(state)
        warm_tilt = self._warm.get((state, "tilt"))
        warm_H = self._warm.get((state, "H"))
        if ((B < 2 and predict) or len(lay1.cable) == 0 or warm_tilt is None or warm_H is None
                or len(warm_H) != len(lay1.cable)):
            return [self.evaluate(p, state) for p in Pb]
        self.evaluations += B
        n1 = len(lay1.cable)
        chunks = min(B, -(-B * n1 // BATCH_SPANS))  # equal chunks (sizes within one)
        out: list[PlyEvaluation] = []
        found: list[tuple] = []
        for part in np.array_split(Pb, chunks) if chunks > 1 else (Pb,):
            evs, solved = self._solve_copies(part, state, lay1, warm_tilt, warm_H, nested)
            out += evs
            found.append(solved)
        warm_P = self._warm.get((state, "P"))
        if warm_P is not None and predict:
            # from the joint Newton's copies only: they share the warm start's held
            # grippers, so their differences are derivatives (a nested solve may hold or
            # release a gripper, a jump)
            P, H, tilt, fin, taut = (np.concatenate(v) for v in zip(*found, strict=True))
            self._predictors[state] = _Predictor.from_batch(
                warm_P, warm_H, warm_tilt, P.reshape(B, N, 3), H.reshape(B, n1),
                tilt.reshape(B, N, 2), fin, taut.reshape(B, n1))
        return out

    def _solve_copies(self, Pb: FloatArray, state: ContactState, lay1: Layout,
                      warm_tilt: FloatArray, warm_H: FloatArray, nested: bool = True
                      ) -> tuple[list[PlyEvaluation], tuple]:
        """One chunk of ``evaluate_batch``: the evaluations of the configurations ``Pb``
        (B, N, 3) [m], solved as one replica, and what ``_Predictor.from_batch`` takes of
        them (positions, H, tilts, joint Newton finished, taut)."""
        N = self.grid.count
        B = len(Pb)
        rep = self._replica(B)
        rstate = _replicate_state(state, B, N, len(self.cables))
        P = np.concatenate([self._with_placed(p, state) for p in Pb])
        lay = rep.layout(rstate)
        cos = cell_cos_angle(P, rep.grid.cells)
        lengths = rep.cable_lengths(cos, rstate)
        ends, fabric, span, direction, rise = rep._span_geometry(lay, P, lengths)
        free_end = lay.is_fixed.copy()
        held_mask = self._warm.get((state, "limited"))
        held_mask = np.zeros(N, dtype=bool) if held_mask is None else held_mask
        shift = N * np.arange(B)[:, None]
        free1 = np.asarray(lay1.free_grippers, dtype=int)
        unknown = (free1[~held_mask[free1]][None, :] + shift).ravel().tolist()
        held = (free1[held_mask[free1]][None, :] + shift).ravel().tolist()
        res = rep._solve_joint(lay, span, rise, fabric, direction, free_end,
                               np.tile(warm_H, B), np.tile(warm_tilt, (B, 1)), unknown, held,
                               blocks=B)
        tilt, H, taut = res.tilt, res.H, res.taut
        limited = np.zeros(B * N, dtype=bool)
        limited[held] = True
        converged = res.finished.copy()
        self.batch_copies += B
        self.batch_fast += int(res.finished.sum())
        n1 = len(lay1.cable)
        shape = res.shape
        for b in np.flatnonzero(~res.finished) if nested else ():
            sl, gl = slice(b * n1, (b + 1) * n1), slice(b * N, (b + 1) * N)
            t_b, lim_b, sol_b = self._solve_tilts(lay1, state, span[sl], rise[sl], fabric[sl],
                                                  direction[sl], free_end[sl],
                                                  remember=False)
            tilt[gl], limited[gl] = t_b, lim_b
            H[sl], taut[sl] = sol_b.H, sol_b.taut
            converged[b] = self.last_converged and bool(np.all(sol_b.ok | sol_b.taut))
            shape = None
        solved = (P, H.copy(), tilt.copy(), res.finished, taut.copy())
        if shape is None and not _fused_hang():
            shape = rep._shape(lay, span, rise, fabric, direction, H, tilt, taut, free_end)
        ok = ~taut
        hung = rep._hang(lay, rstate, P, ends, fabric, span, direction, tilt,
                         _JointSolution(H=H, shape=shape, ok=ok, taut=taut))
        evs = _split_batch(self, lay1, B, P, cos, limited, converged, hung)
        if not nested:
            evs = [ev if f else None for ev, f in zip(evs, res.finished, strict=True)]
        return evs, solved

    def _with_placed(self, positions: FloatArray, state: ContactState) -> FloatArray:
        """Gripper positions ``(N, 3)`` [m] with the placed ones where they were laid."""
        P = np.array(positions, dtype=float)
        for g, p in zip(state.placed, state.placed_at, strict=True):
            P[g] = p
        return P

    def _replica(self, copies: int) -> PlyModel:
        """A model of ``copies`` disjoint copies of this ply (grippers, cables and cells
        numbered copy by copy), which ``evaluate_batch`` solves in one go (cached, the last
        ``REPLICA_CACHE`` sizes)."""
        rep = self._replicas.get(copies)
        if rep is not None:
            return rep
        N, n_cells = self.grid.count, len(self.grid.cells)
        rep = PlyModel.__new__(PlyModel)
        rep.__dict__.update(self.__dict__)
        rep.grid = _GridView(
            count=copies * N, max_tilt=self.grid.max_tilt, pitch_x=self.grid.pitch_x,
            pitch_y=self.grid.pitch_y,
            cells=[tuple(int(c) + b * N for c in cell) for b in range(copies)
                   for cell in self.grid.cells])
        rep.cables = [replace(c, a=c.a + b * N, b=c.b + b * N,
                              cell=c.cell + b * n_cells if c.cell >= 0 else -1)
                      for b in range(copies) for c in self.cables]
        rep.__dict__.pop("diagonal_pairs", None)
        rep._layouts, rep._warm, rep._warm_halves, rep._replicas = {}, {}, {}, {}
        rep._lengths, rep._patterns, rep._balance_memo = {}, {}, None
        rep._layout_cache = REPLICA_LAYOUT_CACHE
        rep._pattern_cache = REPLICA_PATTERN_CACHE
        if len(self._replicas) >= REPLICA_CACHE:
            del self._replicas[next(iter(self._replicas))]  # the oldest
        self._replicas[copies] = rep
        return rep

    def _shape(self, lay, span, rise, fabric, direction, H, tilt, taut, free_end):
        """The span shapes at given H and tilts, taut spans as weightless chords."""
        mat = self.material
        q = np.where(taut, 0.0, mat.mg * np.hypot(span, rise) / np.maximum(span, 1e-12))
        slopes = self._slopes(lay, tilt, direction)
        fe = free_end | taut[:, None]
        return solve_shape(span, rise, q, mat.EI, H, slopes[:, 0], slopes[:, 1], fe[:, 0],
                           fe[:, 1])

    def _fused_samples(self, lay, ends, fabric, span, direction, tilt, sol):
        """``_hang``'s samples ``(n_s, m, 3)`` [m], fabric coordinates ``(n_s, m)`` [m],
        end slopes and end shears ``(n_s, 2)`` of a joint Newton's answer ``sol`` (its
        shape deferred, ``_fused_hang``) by ``_cbeam.tension_hang``; None where a span is
        not in tension (the caller builds the shape, ``_shape``)."""
        EI = self._kernel_EI()
        if EI is None:
            return None
        n, m = len(span), self.samples
        out = (np.empty((n, m, 3)), np.empty((n, m)), np.empty((n, 2)), np.empty((n, 2)))
        done = _cbeam.tension_hang(
            (np.ascontiguousarray(ends), span, np.ascontiguousarray(direction),
             np.ascontiguousarray(sol.H, dtype=float), np.ascontiguousarray(tilt, dtype=float),
             self._slope_grip(lay), lay.is_fixed, np.ascontiguousarray(sol.taut, dtype=bool),
             lay.s0, fabric, self._t), out, float(self.material.mg), EI)
        return out if done else None

    def _fit_samples(self, lay, ends, fabric, direction, shape):
        """``_hang``'s samples, fabric coordinates, end slopes and shears of an all-tension
        shape (its fit kept: ``_tension_z``) by ``_cbeam.fit_samples`` (numpy's exp), the
        end values by numpy as before; None where it does not apply."""
        if not (FUSED_GENERAL and shape._fit is not None and beam.USE_COMPILED
                and beam.LOOPS_SET
                and all(v.dtype == np.float64 for v in (shape.A, shape.B, shape.P, shape.c1,
                                                         shape.c2, shape.k))):
            return None
        n, m = shape.n, self.samples
        pts, s_abs = np.empty((n, m, 3)), np.empty((n, m))
        f64 = np.ascontiguousarray
        _cbeam.fit_samples(
            (*(f64(v, dtype=float) for v in (shape.A, shape.B, shape.P, shape.c1, shape.c2,
                                              shape.k, shape._fit.kl, shape.span)),
             self._t, f64(ends), f64(direction), lay.s0, fabric), (pts, s_abs))
        return pts, s_abs, shape.end_slopes(), shape.end_shears()

    def _general_samples(self, lay, ends, fabric, direction, shape):
        """``_hang``'s samples, fabric coordinates, end slopes and shears of a shape of the
        general closed form by ``_cbeam.general_values`` (the numpy expressions, numpy's
        cos, sin and exp), or None where it does not apply (an all-tension fit, complex
        arrays, no kernel; ``FUSED_GENERAL`` off)."""
        if not (FUSED_GENERAL and shape.compiled_values_apply()):
            return None
        n, m = shape.n, self.samples
        pts, s_abs, shears = np.empty((n, m, 3)), np.empty((n, m)), np.empty((n, 2))
        values = np.empty((2, 2, n))
        _cbeam.general_values(shape.general_arrays(), values,
                              (self._t, np.ascontiguousarray(ends),
                               np.ascontiguousarray(direction), lay.s0, fabric, pts, s_abs,
                               shears))
        shape.__dict__.setdefault("_end_values", values)  # (the shape's cached end values)
        return pts, s_abs, values[0].T.copy(), shears

    def _hang(self, lay, state, P, ends, fabric, span, direction, tilt, sol) -> dict:
        """Samples, heights, end values and the diagonal post-processing of solved spans:
        the span fields of a ``PlyEvaluation`` (layout extended by re-hung halves)."""
        H = sol.H
        taut = sol.taut
        shape = sol.shape
        sampled = None if shape is not None else self._fused_samples(lay, ends, fabric, span,
                                                                      direction, tilt, sol)
        if sampled is None:
            if shape is None:  # deferred by the joint Newton: not all in tension after all
                rise = ends[:, 1, 2] - ends[:, 0, 2]
                shape = self._shape(lay, span, rise, fabric, direction, H, tilt, taut,
                                    lay.is_fixed)
            sampled = (self._general_samples(lay, ends, fabric, direction, shape)
                       or self._fit_samples(lay, ends, fabric, direction, shape))
        if sampled is not None:
            pts, s_abs, end_slopes, end_shears = sampled
        else:
            t = self._t[None, :] * span[:, None]
            z = shape.z(t)
            pts = ends[:, :1, :] + np.zeros((1, self.samples, 1))
            pts[:, :, :2] = ends[:, 0, None, :2] + t[:, :, None] * direction[:, None, :]
            pts[:, :, 2] = ends[:, 0, None, 2] + z
            s_local = self._arc_coordinates(pts, fabric)
            s_abs = lay.s0[:, None] + s_local
            end_slopes = shape.end_slopes()
            end_shears = shape.end_shears()
        replaced = np.zeros(len(lay.cable), dtype=bool)
        n_cells = len(self.grid.cells)
        crossover = np.full(n_cells, np.nan)
        extra = self._postprocess_diagonals(lay, P, tilt, pts, s_abs, fabric)
        if extra is None:
            gap = self._gap(pts)
        else:
            (rep_idx, cells, mid, add) = extra
            # one mold evaluation for the samples, the halves' samples and the crossovers
            n_main, n_half = pts.shape[0] * pts.shape[1], add["points"].shape[0] * pts.shape[1]
            h = self.surface.height(np.concatenate([pts.reshape(-1, 3),
                                                    add["points"].reshape(-1, 3), mid]))
            gap = pts[:, :, 2] - h[:n_main].reshape(pts.shape[:2])
            gap_half = (add["points"][:, :, 2]
                        - h[n_main:n_main + n_half].reshape(add["points"].shape[:2]))
            crossover[cells] = mid[:, 2] - h[n_main + n_half:]
            replaced[rep_idx] = True
            lay = _extend_layout(lay, add["cable"], add["s0"], add["s1"], add["grip"],
                                 add["fixed"])
            ends = np.concatenate([ends, add["ends"]])
            H = np.concatenate([H, add["H"]])
            fabric = np.concatenate([fabric, add["fabric"]])
            pts = np.concatenate([pts, add["points"]])
            s_abs = np.concatenate([s_abs, add["s"]])
            gap = np.concatenate([gap, gap_half])
            taut = np.concatenate([taut, add["taut"]])
            replaced = np.concatenate([replaced, np.zeros(len(add["H"]), dtype=bool)])
            end_slopes = np.concatenate([end_slopes, add["end_slopes"]])
            end_shears = np.concatenate([end_shears, add["end_shears"]])
        # a taut span's tension is not determined (an inextensible chord): its shape may
        # carry any large H (``TAUT_H`` in the joint Newton), so no vertical force either
        end_shears = np.where(taut[:, None], 0.0, end_shears)
        full_tilt = np.zeros((self.grid.count, 2))
        full_tilt[lay.free_grippers] = tilt[lay.free_grippers]
        placed = np.array(state.placed, dtype=int)
        if len(placed):
            full_tilt[placed] = self.surface.gradient(P[placed, :2])
        return {"layout": lay, "ends": ends, "H": H, "fabric": fabric, "points": pts,
                "s": s_abs, "gap": gap, "taut": taut, "tilt": full_tilt,
                "end_slopes": end_slopes, "end_shears": end_shears,
                "crossover_gap": crossover, "replaced": replaced}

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
                       unknown, *, jacobian: bool = True):
        """Moment residual ``(n_u,)`` [N m] of the free grippers, its Jacobian with respect
        to their tilts (H following each span's length constraint; None unless
        ``jacobian``: ``_moment_jacobian`` gives it later) and the span solution."""
        slopes = self._slopes(lay, tilt, direction)
        sol = self._solve_spans(span, rise, fabric, slopes, free_end, H_guess)
        if len(unknown) == 0:
            return np.zeros(0), np.zeros((0, 0)) if jacobian else None, sol
        n = self.grid.count
        dim = 1 if self.is_2d else 2
        idx = np.asarray(unknown, dtype=int)
        M, use, one = self._balance_spans(lay, sol, idx)
        R = np.zeros((n, 2))
        for e, sign in ((0, -1.0), (1, 1.0)):
            # the moment at end e acts on that end's gripper (edge spans, gripper ends)
            ue = use & ~lay.is_fixed[:, e]
            np.add.at(R, lay.grip[ue, e], (sign * M[ue, e])[:, None] * direction[ue])
        if one is not None:  # a gripper with one slack edge span: as ``_one_span_rows``
            sp, g = one
            self._one_span_rows(2 * g, 2 * g, direction[sp], g, R=R, tilt=tilt)
        Rv = R[idx, :dim].ravel()
        J = self._moment_jacobian(lay, sol, direction, unknown, use, one) if jacobian else None
        return Rv, J, sol

    def _balance_spans(self, lay, sol, idx):
        """What the nested solve's balance at the span solution ``sol`` sums: the end
        moments ``(n_s, 2)`` [N m] (EI z'' at t = 0 and t = L), the spans whose moments
        count (slack edge spans with finite moments) and, in 3D, the unknown grippers
        ``idx`` with one such span (``_one_span_grippers``)."""
        memo = self._balance_memo
        if memo is not None and memo[0] is sol and memo[1] is lay and np.array_equal(memo[2],
                                                                                    idx):
            return memo[3]  # the nested solve's Jacobian at the trial it just accepted
        M = sol.shape.end_moments()
        use = lay.edge & ~sol.taut & np.all(np.isfinite(M), axis=1)
        out = M, use, None if self.is_2d else self._one_span_grippers(lay, use, idx)
        self._balance_memo = (sol, lay, idx, out)
        return out

    def _one_span_grippers(self, lay, use, idx):
        """(spans, grippers) of the unknown grippers ``idx`` with exactly one slack edge
        span among the spans ``use`` (``_one_span_rows``), or None."""
        n = self.grid.count
        sp, en = np.nonzero(use[:, None] & ~lay.is_fixed)
        gs = lay.grip[sp, en]
        count = np.bincount(gs, minlength=n)
        asked = np.zeros(n, dtype=bool)
        asked[idx] = True
        one = (count[gs] == 1) & asked[gs]
        return (sp[one], gs[one]) if one.any() else None

    def _moment_jacobian(self, lay, sol, direction, unknown, use=None, one=None):
        """The Jacobian ``(n_u, n_u)`` [N m] of ``_moment_system``'s residual at its span
        solution ``sol`` (``use``: the spans whose moments count, ``one``: the one-span
        grippers, both as ``_moment_system`` found them; found again when None)."""
        n = self.grid.count
        dim = 1 if self.is_2d else 2
        idx = np.asarray(unknown, dtype=int)
        if use is None:
            _, use, one = self._balance_spans(lay, sol, idx)
        sens = sol.shape.sensitivities()
        lH = np.where(np.abs(sens.dlength_dH) > 0, sens.dlength_dH, np.inf)
        dH_ds0 = -sens.dlength_dslope0 / lH
        dH_ds1 = -sens.dlength_dslope1 / lH
        dM = np.empty((len(lay.cable), 2, 2))  # [end of the moment, end of the slope]
        dM[:, 0, 0] = sens.dmoment0_dslope0 + sens.dmoment0_dH * dH_ds0
        dM[:, 0, 1] = sens.dmoment0_dslope1 + sens.dmoment0_dH * dH_ds1
        dM[:, 1, 0] = sens.dmoment1_dslope0 + sens.dmoment1_dH * dH_ds0
        dM[:, 1, 1] = sens.dmoment1_dslope1 + sens.dmoment1_dH * dH_ds1
        J = np.zeros((n, 2, n, 2))
        dd = direction[:, :, None] * direction[:, None, :]  # (n_s, 2, 2) d d^T
        for e, sign in ((0, -1.0), (1, 1.0)):
            ue = use & ~lay.is_fixed[:, e]
            for f in (0, 1):
                uf = ue & ~lay.is_fixed[:, f]
                np.add.at(J, (lay.grip[uf, e], slice(None), lay.grip[uf, f]),
                          (sign * dM[uf, e, f])[:, None, None] * dd[uf])
        if one is not None:  # R (n, 2) and J (n, 2, n, 2) as a flat vector and matrix
            sp, g = one
            self._one_span_rows(2 * g, 2 * g, direction[sp], g, J=J.reshape(2 * n, 2 * n))
        return J[np.ix_(idx, range(dim), idx, range(dim))].reshape(len(idx) * dim, -1)

    @staticmethod
    def _first_poles(lay: Layout, free_end: np.ndarray) -> FloatArray:
        """-(k L)^2 of each span's first pole ``(n_s,)`` [-] with the pinned ends
        ``free_end`` (n_s, 2; taut spans' ends included), cached per layout and pinned
        ends: ``singular_loads(...)[:, 0]`` is this times EI / L^2 (``beam._first_pole``'s
        arithmetic)."""
        key = ("first poles", free_end.tobytes())
        out = lay.cache.get(key)
        if out is None:
            n_fixed = np.add(~free_end[:, 0], ~free_end[:, 1], dtype=np.intp)
            out = lay.cache[key] = -beam._BRANCH1_KL2[n_fixed]
        return out

    def _solve_joint(self, lay, span, rise, fabric, direction, free_end, H, tilt, unknown,
                     held=(), blocks=1) -> _JointResult:
        """Newton on H of every slack span and the tilts of the free grippers together
        (length constraints and moment balance), from a warm start. A copy that does not
        converge within ``JOINT_NEWTON`` steps, or whose step goes farther than
        ``MAX_LOG_STEP`` / ``MAX_TILT_STEP``, is not ``finished``; the caller then falls
        back to the nested solve.

        The span unknowns are w = log(H - H_pole) and the length rows log(length -
        chord) - log(fabric - chord), as in ``solve_length``: on branch 1 the length falls
        from infinity at the pole to the chord roughly like (H - H_pole)^-2, which these
        variables make nearly linear, and no step can leave the branch. Newton on H itself
        overshot past the pole from slack warm starts (Example 1: 848 of 4,780 warm
        evaluations fell back to the nested solve for it). A span slack now but taut in the
        warm start (H = ``TAUT_H``) starts from the parabola's H = q L^2 / (8 sag), sag =
        sqrt(3 L (fabric - chord) / 8).

        ``held``: grippers held at the tilt limit by the warm start. Their tilts stay
        fixed; at convergence, a full Newton step (their balance included) must not
        bring any of them back inside the limit, else the copy is not finished.
        ``blocks`` > 1: spans and grippers are that many disjoint copies of one ply
        (``_replica``, numbered copy by copy), each its own system; the systems are
        solved as one stack and every copy converges (or fails) on its own."""
        n_s = len(span)
        B = blocks
        n1 = n_s // B
        dim = 1 if self.is_2d else 2
        mat = self.material
        chord = np.hypot(span, rise)
        # taut spans hang as weightless straight chords (as in solve_length): no H unknown,
        # no moment on their grippers
        taut = chord >= fabric * (1.0 - LENGTH_RTOL)
        slack = ~taut
        free_end = free_end | taut[:, None]
        pole = self._first_poles(lay, free_end) * (mat.EI / span**2)
        q = np.where(taut, 0.0, mat.mg * chord / np.maximum(span, 1e-12))
        excess = np.maximum(fabric - chord, 1e-300)  # [m] slack spans: > 0
        fresh_span = slack & ~(np.isfinite(H) & (H < 0.01 * TAUT_H))
        if fresh_span.any():  # warm start taut (or none): the parabola
            sag = np.sqrt(0.375 * span * excess)
            H = np.where(fresh_span, q * span * span / (8.0 * np.maximum(sag, 1e-300)), H)
        H = np.where(taut, TAUT_H, H)
        alive = ~_per_copy(slack & ~(np.isfinite(H) & (pole < H)), B)
        went_over = np.zeros(self.grid.count, dtype=bool)
        exits = self.joint_exits
        exits["start below the pole"] += B - int(np.count_nonzero(alive))
        log_excess = np.log(excess)
        done = np.zeros(B, dtype=bool)
        pat = self._joint_pattern(lay, unknown, held, taut, B)
        all_grips, held_local = pat.all_grips, pat.held_local
        max_slope = np.tan(self.grid.max_tilt)
        # a start (a prediction) never lies beyond the tilt limit, and held grippers on it
        norm = np.sqrt(np.add.reduce(tilt * tilt, axis=1))
        over = norm > max_slope
        if len(held) or over.any():  # (else every scale below is 1)
            scale = np.where(over, max_slope / np.maximum(norm, 1e-300), 1.0)
            if len(held):
                hg = np.asarray(held, dtype=int)
                scale[hg] = max_slope / np.maximum(norm[hg], 1e-300)
            if np.any(np.abs(scale - 1.0) > 1e-12):
                tilt = tilt * scale[:, None]
        tol_m = MOMENT_RTOL * mat.EI / max(self.grid.pitch_x, 1e-3)
        d = direction[:, :dim]
        # what ``_shape`` needs besides H and the tilts, fixed during the solve
        fe0, fe1 = free_end[:, 0].copy(), free_end[:, 1].copy()
        shape, fresh = None, False
        J_full = R_full = None
        # the compiled kernel: each step's residual, Jacobian and update (no held grippers)
        # in three calls, without a CableShape (the shape of the answer is then built
        # once, below)
        kernel = (_JointKernel(self, lay, pat, span, rise, q, fe0, fe1, fabric, chord, taut,
                               log_excess, direction, d, pole, fresh_span, B)
                  if beam.USE_COMPILED else None)
        if (kernel is not None and FUSED_JOINT and _DGESV_SET
                and (not len(held_local) or beam.LOOPS_SET)):
            # the whole loop in one call, held grippers too (their update by numpy's own
            # exp, as the loop's ``_joint_update_numpy``): the same steps and rules (the
            # Python loop below is the reference the tests compare it with)
            H, tilt = kernel.solve(H, tilt, alive, done, went_over, max_slope, tol_m, exits,
                                   held_local)
        else:
            for _ in range(JOINT_NEWTON):
                if kernel is not None:
                    r_len, over_chord, R, bad, rel, sens = kernel.residual(H, tilt)
                else:
                    slopes = self._slopes(lay, tilt, direction)
                    shape = solve_shape(span, rise, q, mat.EI, H, slopes[:, 0], slopes[:, 1], fe0,
                                        fe1)
                    fresh = True
                    length = shape.length()
                    r_len = np.where(taut, 0.0, length - fabric)
                    over_chord = length - chord
                    r_log = np.where(taut, 0.0,
                                     np.log(np.where(taut, 1.0, over_chord)) - log_excess)
                    M = np.where(taut[:, None], 0.0, shape.end_moments())
                    bad = _per_copy(~(np.isfinite(r_log) & np.all(np.isfinite(M), axis=1)), B)
                    R = self._joint_residual(pat, r_log, M, d, B)
                    self._one_span_rows(pat.one_row, pat.one_col, d[pat.one_span], pat.one_grip,
                                        R=R, tilt=tilt)
                    rel = np.maximum.reduce(np.abs(r_len / fabric).reshape(B, n1), axis=1)
                exits["not finite"] += int(np.add.reduce(bad & alive))
                alive &= ~bad
                if len(held_local):
                    R_full = R.copy()
                    R[:, held_local] = 0.0
                mom = np.maximum.reduce(np.abs(R[:, n1:]), axis=1, initial=0.0)
                conv = alive & ~done & (rel < 1e-11) & (mom < tol_m)
                if not len(held_local) and not (alive & ~done & ~conv).any():
                    done |= conv
                    break  # nothing left to step: the Jacobian is not needed
                if kernel is not None:
                    J = kernel.jacobian(H, over_chord, sens)
                else:
                    J = self._joint_jacobian_numpy(pat, shape.sensitivity_rows(), H, pole,
                                                   over_chord, taut, d, B)
                if len(held_local):
                    J_full = J.copy()
                    J[:, held_local] = 0.0
                    J[:, held_local, held_local] = 1.0
                if len(held_local) and conv.any():
                    c = np.flatnonzero(conv)
                    gone = c[self._releases(J_full[c], R_full[c], c, tilt, held_local, all_grips,
                                            n1, dim, max_slope)]
                    conv[gone] = False
                    alive[gone] = False
                    exits["hold released"] += len(gone)
                done |= conv
                act = np.flatnonzero(alive & ~done)
                if len(act) == 0:
                    break
                # dead and finished copies get identity blocks: one stacked solve for the rest
                Ja = J[act]
                Ra = R[act]
                try:
                    step = np.linalg.solve(Ja, -Ra[:, :, None])[:, :, 0]
                except np.linalg.LinAlgError:
                    step = np.zeros_like(Ra)
                    for k in range(len(act)):
                        try:
                            step[k] = np.linalg.solve(Ja[k], -Ra[k])
                        except np.linalg.LinAlgError:
                            exits["singular"] += 1
                            alive[act[k]] = False
                H_new, tilt_new = H.copy(), tilt.copy()
                small = np.zeros(B, dtype=bool)
                if kernel is not None and not len(held_local):
                    counts = kernel.update(step, act, alive, H, H_new, tilt_new, went_over, small,
                                           max_slope)
                else:
                    counts = self._joint_update_numpy(step, act, alive, H, pole, span, slack,
                                                      fresh_span, pat, H_new, tilt_new,
                                                      went_over, small, max_slope, B)
                moving, h_far, t_far, n_over = counts
                exits["H step too long"] += h_far
                exits["tilt step too long"] += t_far
                exits["over the tilt limit"] += n_over
                if moving == 0:
                    break
                H, tilt, fresh = H_new, tilt_new, False
                # Newton converges quadratically: after so small a step the residuals are of
                # the order of its square, far below the tolerances; only the shape is new
                if len(held_local) and small.any():
                    c = np.flatnonzero(small)
                    gone = c[self._releases(J_full[c], R_full[c], c, tilt, held_local, all_grips,
                                            n1, dim, max_slope)]
                    alive[gone] = False
                    exits["hold released"] += len(gone)
                    small &= alive
                done |= small
        finished = done & alive
        exits["not converged"] += int(np.count_nonzero(alive & ~done))
        if not fresh:
            shape = None
        if shape is None and finished.any() and not _fused_hang():
            shape = self._shape(lay, span, rise, fabric, direction, H, tilt, taut, free_end)
        return _JointResult(tilt=tilt, H=H, taut=taut, finished=finished, shape=shape,
                            went_over=went_over)

    def _joint_update_numpy(self, step, act, alive, H, pole, span, slack, fresh, pat,
                            H_new, tilt_new, went_over, small, max_slope, blocks
                            ) -> tuple[int, int, int, int]:
        """``_solve_joint``'s step after the stacked solve in numpy (``_JointKernel.update``
        where built, without held grippers: its exp is the C library's, which differs from
        numpy's SIMD exp in the last bit of ~5% of values; the fused loop takes numpy's
        exp where grippers are held): the steps ``step`` ``(len(act), m)`` of the
        copies ``act``; ``alive``, ``H_new`` / ``tilt_new`` (copies of ``H`` and the
        tilts), ``went_over`` and ``small`` (B,) in place. Returns (moving copies, H steps
        too long, tilt steps too long, copies over the tilt limit)."""
        B = blocks
        n1, N1 = len(span) // B, self.grid.count // B
        dim = 1 if self.is_2d else 2
        step = step.copy()
        step[~alive[act]] = 0.0
        H_b = H.reshape(B, n1)
        pole_b = pole.reshape(B, n1)
        slack_b = slack.reshape(B, n1)
        dw = np.where(slack_b[act], step[:, :n1], 0.0)
        # a copy far from its warm start's solution is left to the nested solve: a long
        # Newton step may land on another equilibrium (a buckled strip has several), where
        # the damped nested solve stays on the warm start's (spans started from the
        # parabola have no warm H to stay near)
        dw_warm = np.where(fresh.reshape(B, n1)[act], 0.0, dw)
        far_H = np.maximum.reduce(np.abs(dw_warm), axis=1, initial=0.0) > MAX_LOG_STEP
        far_t = np.maximum.reduce(np.abs(step[:, n1:]), axis=1, initial=0.0) > MAX_TILT_STEP
        far = far_H | far_t
        h_far = int(np.add.reduce(far_H & alive[act]))
        t_far = int(np.add.reduce(far_t & ~far_H & alive[act]))
        alive[act[far]] = False
        H_step = np.where(slack_b[act], pole_b[act] + (H_b[act] - pole_b[act]) * np.exp(dw),
                          H_b[act])
        moving = act[alive[act]]
        if len(moving) == 0:
            return 0, h_far, t_far, 0
        keep = alive[act]
        H_new.reshape(B, n1)[moving] = H_step[keep]
        g_idx = pat.all_grips.reshape(B, pat.nc)[moving].ravel()
        tilt_new[g_idx, :dim] += step[keep][:, n1:].reshape(-1, dim)  # held: zero step
        free = pat.free_grips
        t_free = tilt_new[free]
        over = np.sqrt(np.add.reduce(t_free * t_free, axis=1)) > max_slope
        n_over = 0
        if over.any():
            hit = np.unique(free[over] // N1)
            n_over = int(np.add.reduce(alive[hit]))
            went_over[free[over]] |= alive[free[over] // N1]
            alive[hit] = False
        scale_H = (np.abs(H_new.reshape(B, n1)[moving])
                   + self.material.EI / span.reshape(B, n1)[moving] ** 2)
        dH = np.where(slack_b[moving], np.abs(H_step[keep] - H_b[moving]) / scale_H, 0.0)
        small[moving] = ((np.maximum.reduce(dH, axis=1) < JOINT_ACCEPT_STEP)
                         & (np.maximum.reduce(np.abs(step[keep][:, n1:]), axis=1, initial=0.0)
                            < JOINT_ACCEPT_STEP) & alive[moving])
        return len(moving), h_far, t_far, n_over

    @staticmethod
    def _releases(J, R, copies, tilt, held_local, all_grips, n1, dim, max_slope
                  ) -> np.ndarray:
        """Per copy in ``copies``: would a Newton step of the full balance (held grippers
        free; ``J`` ``(k, m, m)``, ``R`` ``(k, m)``) bring a held gripper back inside the
        tilt limit? Then the hold is no longer the answer."""
        nc = (J.shape[1] - n1) // dim
        out = np.zeros(len(copies), dtype=bool)
        for k, b in enumerate(copies):
            try:
                step = np.linalg.solve(J[k], -R[k])
            except np.linalg.LinAlgError:
                out[k] = True
                continue
            for c in held_local[::dim]:
                g = all_grips[int(b) * nc + (int(c) - n1) // dim]
                if np.linalg.norm(tilt[g, :dim] + step[c: c + dim]) < max_slope * (1 - 1e-9):
                    out[k] = True
        return out

    def _joint_pattern(self, lay: Layout, unknown, held, taut: np.ndarray, blocks: int
                       ) -> _JointPattern:
        """The index arrays of ``_solve_joint``'s stacked systems (cached per layout).

        They depend on the layout, the unknown and held grippers and the taut spans only,
        not on the positions, so a plan's thousands of evaluations of one contact state
        build them once. Local columns of a copy's system: the span lengths (H) first,
        then the tilts of its unknown and held grippers, ``dim`` each.

        The scatter: span ``i``'s length residual is row ``rows[i]``; ``off[i]`` is the
        first row of its copy's system; ``ends[i, e]`` the local column of the tilt at
        end ``e`` (or -1). Local rows ``>= n1`` are the moment balance of the unknown
        grippers, to which only edge spans contribute (diagonals are no fibres). The slope
        at either end of span ``i`` is ``g . d_i``; the moment of its end ``e`` acts on that
        end's gripper with the sign -1 at the start and +1 at the end. So every entry is
        a sensitivity of one span times a sign and up to two direction components; the
        pattern keeps, per entry and in the order the entries are summed, its flat index
        and where its factors are (``_joint_jacobian``, ``_joint_residual``).
        """
        key = ("joint", tuple(unknown), tuple(held), taut.tobytes(), blocks)
        cache = lay.cache
        pat = cache.get(key)
        if pat is not None:
            return pat
        if len(cache) > 64:
            cache.clear()
        # the same structure in another state's layout: the same pattern (it reads no more
        # of a layout than these arrays)
        shared = self._patterns
        skey = (lay.grip.tobytes(), lay.is_fixed.tobytes(), lay.edge.tobytes(), *key)
        pat = shared.get(skey)
        if pat is None:
            pat = self._build_joint_pattern(lay, unknown, held, taut, blocks)
            if len(shared) >= self._pattern_cache:
                del shared[next(iter(shared))]  # the oldest
            shared[skey] = pat
        cache[key] = pat
        return pat

    def _build_joint_pattern(self, lay: Layout, unknown, held, taut: np.ndarray, blocks: int
                             ) -> _JointPattern:
        """``_joint_pattern``'s arrays, built."""
        B = blocks
        n_s = len(lay.cable)
        n1, N1 = n_s // B, self.grid.count // B
        dim = 1 if self.is_2d else 2
        slack = ~taut
        grips = [int(g) for g in unknown if g < N1] + [int(g) for g in held if g < N1]
        nc = len(grips)
        m = n1 + nc * dim
        colmap = np.full(N1, -1, dtype=int)
        colmap[grips] = n1 + dim * np.arange(nc)
        all_grips = (np.array(grips, dtype=int)[None, :] + N1 * np.arange(B)[:, None]).ravel()
        held_local = np.array([colmap[int(g)] + k for g in held if g < N1 for k in range(dim)],
                              dtype=int)
        # (span, end) -> local column of its gripper's tilt, -1 when not an unknown
        ends = np.full((n_s, 2), -1, dtype=int)
        for e in (0, 1):
            use = ~lay.is_fixed[:, e] & slack
            ends[use, e] = colmap[lay.grip[use, e] % N1]
        off = (np.arange(n_s) // n1) * m
        rows = off + np.arange(n_s) % n1
        local = rows - off
        edge = lay.edge & slack
        spans = np.arange(n_s)
        w = 1 + dim  # the factor table of _joint_jacobian: (1, d_0[, d_1]) per span
        jac: list[list[np.ndarray]] = [[], [], [], [], [], []]  # row, col, sens, sign, a, b
        res: list[list[np.ndarray]] = [[], [], [], []]  # row, moment, sign, direction

        def entries(out, *parts):
            size = len(parts[0])
            for lst, v in zip(out, parts, strict=True):  # (scalars to arrays: np.full is
                # several times cheaper than broadcast_to, which an array does not need)
                lst.append(v if type(v) is np.ndarray and v.shape == (size,)
                           else np.full(size, v))

        for f in (0, 1):  # d length / d slope_f, slope_f = g . d
            su = spans[ends[:, f] >= 0]
            for k in range(dim):
                entries(jac, rows[su], ends[su, f] + k, (1 + f) * n_s + su, 1.0,
                        su * w + 1 + k, su * w)
        for e in (0, 1):  # the moment of end e on its gripper, by H and by both slopes
            su = spans[(ends[:, e] >= 0) & edge]
            if len(su) == 0:
                continue
            for k in range(dim):
                r = off[su] + ends[su, e] + k
                entries(res, r, su * 2 + e, (-1.0, 1.0)[e], su * w + 1 + k)
                entries(jac, r, local[su], (3 + 3 * e) * n_s + su, (-1.0, 1.0)[e],
                        su * w + 1 + k, su * w)
                for f in (0, 1):
                    both = ends[su, f] >= 0
                    sb = su[both]
                    for mm in range(dim):
                        entries(jac, r[both], ends[sb, f] + mm, (4 + 3 * e + f) * n_s + sb,
                                (-1.0, 1.0)[e], sb * w + 1 + k, sb * w + 1 + mm)

        def cat(parts: list, dtype=np.intp) -> np.ndarray:
            return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)

        # unknown grippers (not held) with exactly one slack edge span: ``_one_span_rows``
        one_row = one_col = one_span = one_grip = np.zeros(0, dtype=np.intp)
        if dim == 2:
            held_cols = set(held_local.tolist())
            sp, en = np.nonzero((ends >= 0) & edge[:, None])
            rr = off[sp] + ends[sp, en]
            uniq, count = np.unique(rr, return_counts=True)
            single = set(uniq[count == 1].tolist())
            pick = np.array([int(r) in single and int(ends[i, e]) not in held_cols
                             for r, i, e in zip(rr, sp, en, strict=True)], dtype=bool)
            if pick.any():
                one_row, one_span = rr[pick], sp[pick]
                one_col = ends[sp[pick], en[pick]]
                one_grip = lay.grip[sp[pick], en[pick]]

        return _JointPattern(
            m=m, nc=nc, rows=rows, diag=rows * m + local, all_grips=all_grips,
            free_grips=np.asarray(unknown, dtype=int), held_local=held_local,
            j_index=cat(jac[0]) * m + cat(jac[1]), j_sens=cat(jac[2]),
            j_sign=cat(jac[3], float), j_a=cat(jac[4]), j_b=cat(jac[5]),
            r_index=cat(res[0]), r_moment=cat(res[1]), r_sign=cat(res[2], float),
            r_dir=cat(res[3]), one_row=one_row, one_col=one_col, one_span=one_span,
            one_grip=one_grip)

    def _one_span_rows(self, rows: np.ndarray, cols: np.ndarray, e: FloatArray,
                       grips: np.ndarray, *, R: FloatArray | None = None,
                       tilt: FloatArray | None = None, J: FloatArray | None = None) -> None:
        """In place on residuals ``R`` (any shape, taken flat; with the ``tilt`` (N, 2)) or
        a Jacobian ``J`` ``(rows, columns)`` (a view): the balance of a gripper with one
        slack edge span, whose end moment acts along that span's direction e only, is the
        e component; the other row asks its tilt across e to be zero (times EI / pitch, a
        moment scale [N m]). Per such gripper: ``rows`` its x-balance row (y is the next),
        ``cols`` its x-tilt column, ``e`` (k, 2) the span's plan direction, ``grips`` the
        gripper. Both solvers use it: the joint Newton (``_joint_pattern`` finds those
        grippers once per layout) and the nested one (``_moment_system``).

        The moment balance leaves that component free (it changes only the diagonals'
        end slopes, and diagonals carry no moment): the system is singular, Newton's
        step on it was ~1e15 and the nested solve drifted to wherever its capped steps
        ended (history-dependent tilts, slow convergence). A bellows of any stiffness
        holds such a gripper at no tilt across e; this is that limit."""
        if len(rows) == 0:
            return
        ex, ey = e[:, 0], e[:, 1]
        scale = self.material.EI / max(self.grid.pitch_x, 1e-3)
        rx, ry = rows, rows + 1
        if R is not None and tilt is not None:
            Rf = R.reshape(-1)
            g = tilt[grips]
            Rf[rx] = ex * Rf[rx] + ey * Rf[ry]
            Rf[ry] = scale * (ex * g[:, 1] - ey * g[:, 0])
        if J is not None:
            J[rx] = ex[:, None] * J[rx] + ey[:, None] * J[ry]
            J[ry] = 0.0
            J[ry, cols] = -scale * ey
            J[ry, cols + 1] = scale * ex

    @staticmethod
    def _joint_factors(d: FloatArray) -> FloatArray:
        """The direction factors of ``_joint_pattern``: ``(1, d_0[, d_1])`` per span, flat."""
        return np.column_stack([np.ones(len(d)), d]).ravel()

    @staticmethod
    def _joint_residual(pat: _JointPattern, r_len: FloatArray, M: FloatArray, d: FloatArray,
                        blocks: int) -> FloatArray:
        """The stacked joint Newton residuals ``R`` ``(B, m)``: span length residuals
        ``r_len`` ``(n_s,)`` [m], then the moment balance [N m] of the unknown grippers from
        the end moments ``M`` ``(n_s, 2)`` [N m] along the span directions ``d``
        ``(n_s, dim)`` [-], placed and summed as the cached pattern says
        (``_joint_pattern``)."""
        dext = PlyModel._joint_factors(d)
        vals = (M.ravel()[pat.r_moment] * pat.r_sign) * dext[pat.r_dir]
        # (float: bincount of no entries is int64 whatever the weights, and the length
        # rows set into it were truncated to integers)
        R = np.bincount(pat.r_index, weights=vals, minlength=blocks * pat.m).astype(
            float, copy=False)
        R[pat.rows] = r_len
        return R.reshape(blocks, pat.m)

    def _joint_jacobian_numpy(self, pat: _JointPattern, sens: FloatArray, H: FloatArray,
                              pole: FloatArray, over_chord: FloatArray, taut: np.ndarray,
                              d: FloatArray, blocks: int) -> FloatArray:
        """``_solve_joint``'s Jacobian ``(B, m, m)`` in numpy (``_JointKernel.jacobian``
        where built): the sensitivity rows ``sens`` ``(9, n_s)`` to the log variables (in
        place), ``_joint_jacobian``, the one-span rows, the empty tilt rows."""
        # to the log variables: d/dw = (H - H_pole) d/dH, length rows / (length - chord)
        h_pole = np.where(taut, 1.0, H - pole)
        inv_oc = np.where(taut, 1.0, 1.0 / np.where(taut, 1.0, over_chord))
        sens[0] *= h_pole * inv_oc
        sens[1:3] *= inv_oc
        sens[3] *= h_pole
        sens[6] *= h_pole
        J = self._joint_jacobian(pat, sens, taut, d, blocks)
        self._one_span_rows(pat.one_row, pat.one_col, d[pat.one_span], pat.one_grip,
                            J=J.reshape(-1, J.shape[-1]))
        # a gripper whose edge spans are all taut carries no moment: its tilt stays
        n1 = len(taut) // blocks
        empty = ~(J[:, n1:, :] != 0.0).any(axis=2)
        if empty.any():
            bb, rr = np.nonzero(empty)
            J[bb, n1 + rr, n1 + rr] = 1.0
        return J

    @staticmethod
    def _joint_jacobian(pat: _JointPattern, sens: FloatArray, taut: np.ndarray,
                        d: FloatArray, blocks: int) -> FloatArray:
        """The stacked joint Newton Jacobians ``J`` ``(B, m, m)`` of ``_joint_residual``
        with respect to (H, tilts), from the span sensitivities ``sens`` ``(9, n_s)``
        (``CableShape.sensitivity_rows``) and directions ``d`` ``(n_s, dim)`` [-]; entries
        sharing a place are summed with one ``bincount``. A taut span's row is the
        identity (its H is no unknown)."""
        m = pat.m
        dext = PlyModel._joint_factors(d)
        vals = (sens.ravel()[pat.j_sens] * pat.j_sign) * dext[pat.j_a] * dext[pat.j_b]
        J = np.bincount(pat.j_index, weights=vals, minlength=blocks * m * m).astype(
            float, copy=False)  # (as in ``_joint_residual``)
        J[pat.diag] = np.where(taut, 1.0, sens[0])
        return J.reshape(blocks, m, m)

    def _solve_tilts(self, lay, state, span, rise, fabric, direction, free_end, *,
                     remember=True, positions=None):
        """Damped Newton on the moment balance of the free grippers' tilts (module doc).

        Returns the tilts ``(N, 2)``, the tilt-limited mask and the span solution. When
        Newton cannot reduce the residual any further, the best tilts found are kept and
        ``self.last_converged`` is False (the evaluation is then flagged, never raised).
        ``remember`` False: no joint Newton first and the warm start is left as it was (the
        fallback of ``evaluate_batch``). With the gripper ``positions`` ``(N, 3)`` [m] and
        a predictor of the state (``_Predictor``), the joint Newton starts from its first-
        order prediction, and from the plain warm start if that fails.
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
        if warm is not None and H_guess is not None and remember:
            held_mask = self._warm.get((state, "limited"))
            held_mask = np.zeros(n, dtype=bool) if held_mask is None else held_mask
            held = [g for g in unknown if held_mask[g]]
            free_now = [g for g in unknown if not held_mask[g]]
            pred = self._predictors.get(state)
            guess = None if pred is None or positions is None else pred.predict(positions)
            fast = None
            args = (lay, span, rise, fabric, direction, free_end)
            if guess is not None and len(guess[0]) == len(span):
                fast, held_p = self._joint_holding(*args, guess[0], guess[1], free_now, held)
                self.predicted_solves += int(fast.finished[0])
                if fast.finished[0]:
                    held = held_p
            if fast is None or not fast.finished[0]:
                fast, held = self._joint_holding(
                    *args, np.asarray(H_guess, dtype=float).copy(), tilt.copy(), free_now,
                    held)
            if fast.finished[0]:
                self.fast_solves += 1
                return self._accept_joint(lay, state, fast, held, positions)
        elif remember and positions is not None:
            start = self._inherited_start(lay, positions)
            if start is not None:
                H0, tilt0, held = start
                free_now = [g for g in unknown if g not in held]
                fast, held = self._joint_holding(lay, span, rise, fabric, direction,
                                                 free_end, H0, tilt0, free_now, held)
                if fast.finished[0]:
                    self.inherited_solves += 1
                    return self._accept_joint(lay, state, fast, held, positions)
        # Jacobians only where a step is taken (none for rejected trials or at the end)
        R, J, sol = self._moment_system(lay, tilt, span, rise, fabric, direction, free_end,
                                        H_guess, unknown, jacobian=False)
        for _ in range(MAX_TILT_NEWTON):
            if np.max(np.abs(R), initial=0.0) < tol:
                converged = True
                why = NESTED_EXITS[0]
                break
            if J is None:
                J = self._moment_jacobian(lay, sol, direction, unknown)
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
                Rt, _, st = self._moment_system(lay, trial, span, rise, fabric, direction,
                                                free_end, sol.H, unknown, jacobian=False)
                if np.all(np.isfinite(Rt)) and np.linalg.norm(Rt) < norm0:
                    tilt, R, J, sol, accepted = trial, Rt, None, st, True
                    steps = self.nested_steps
                    steps["steps"] += 1
                    steps["capped"] += int(big > MAX_TILT_STEP)
                    steps["damped"] += int(alpha < 1.0)
                    break
            if not accepted:
                why = NESTED_EXITS[1] if big < JOINT_ACCEPT_STEP else NESTED_EXITS[2]
                break
            norm = np.linalg.norm(tilt, axis=1)
            over = (norm > max_slope * (1 + 1e-12)) & ~limited
            if np.any(over):
                # the bellow stop: hold at the tilt limit, drop that gripper's balance
                tilt[over] *= (max_slope / norm[over])[:, None]
                limited |= over
                unknown = [g for g in unknown if not limited[g]]
                R, J, sol = self._moment_system(lay, tilt, span, rise, fabric, direction,
                                                free_end, sol.H, unknown, jacobian=False)
        else:  # out of steps (MAX_TILT_NEWTON >= 1: a step was taken)
            why = NESTED_EXITS[3] if big < JOINT_ACCEPT_STEP else NESTED_EXITS[4]
        self.last_converged = converged
        self.nested_exits[why] += 1
        if converged and remember:
            self._remember(lay, state, tilt, sol.H, limited, positions)
        return tilt, limited, sol

    def _joint_holding(self, lay, span, rise, fabric, direction, free_end, H, tilt,
                       free_now, held) -> tuple[_JointResult, list[int]]:
        """``_solve_joint`` of one ply, and when a Newton step takes free grippers over
        the tilt limit, again from there with those grippers held at the limit (their
        tilts scaled back onto it: the bellows stop, as the nested solve does), up to
        ``HOLD_ROUNDS`` times. A hold that the balance would release at the end is refused
        by ``_solve_joint`` itself. Returns the result and the held grippers."""
        held = list(held)
        max_slope = np.tan(self.grid.max_tilt)
        for _ in range(HOLD_ROUNDS):
            res = self._solve_joint(lay, span, rise, fabric, direction, free_end, H, tilt,
                                    free_now, held)
            over = np.flatnonzero(res.went_over)
            if res.finished[0] or len(over) == 0:
                break
            tilt = res.tilt.copy()
            norm = np.sqrt(np.add.reduce(tilt[over] * tilt[over], axis=1))
            tilt[over] *= (max_slope / norm)[:, None]
            held = sorted({*held, *over.tolist()})
            free_now = [g for g in free_now if g not in held]
            H = res.H
        return res, held

    def _accept_joint(self, lay, state, fast: _JointResult, held, positions):
        """Keep a finished joint Newton solution as the warm start of ``state`` and
        return it as ``_solve_tilts`` does."""
        sol = _JointSolution(H=fast.H, shape=fast.shape, ok=~fast.taut, taut=fast.taut)
        self.last_converged = True
        limited = np.zeros(self.grid.count, dtype=bool)
        limited[held] = True
        self._remember(lay, state, fast.tilt, sol.H, limited, positions)
        return fast.tilt, limited, sol

    def _remember(self, lay, state, tilt, H, limited, positions) -> None:
        """Store a converged solution of ``state`` (tilts, H, held mask, and with the
        ``positions`` where it was solved, also as the last solved evaluation for
        ``_inherited_start``) as its warm start. The cache keeps ``WARM_CACHE`` states,
        the least recently solved dropped first with its predictor: emptying it whole
        dropped the state being solved too, and every later evaluation of that state then
        started cold (Example 1: 239 nested solves in a row from level grippers, each
        stopping short at the round-off floor, 14 s of a 43 s plan)."""
        for name in WARM_FIELDS:  # re-inserted below: the dict's order is the recency
            self._warm.pop((state, name), None)
        states = list(dict.fromkeys(s for s, _ in self._warm))
        for old in states[:max(0, len(states) + 1 - WARM_CACHE)]:
            for name in WARM_FIELDS:
                self._warm.pop((old, name), None)
            self._predictors.pop(old, None)
        self._warm[(state, "tilt")] = tilt.copy()
        self._warm[(state, "H")] = H.copy()
        self._warm[(state, "limited")] = limited.copy()
        if positions is not None:
            P = np.array(positions, dtype=float)
            self._warm[(state, "P")] = P
            self._last = (lay, P, self._warm[(state, "H")], self._warm[(state, "tilt")],
                          self._warm[(state, "limited")])

    def _inherited_start(self, lay: Layout, positions: FloatArray):
        """A start for the first evaluation of a contact state: the tilts, held grippers
        and span H of the last solved evaluation, when it was at positions within
        ``INHERIT_DISTANCE`` of these (a commit evaluates its new state where the old one
        was just solved). A span keeps the H of the span of the same cable between the same
        kinds of ends (the same grippers, or a front), when there was one such span; the
        rest start from the parabola (NaN, ``_solve_joint``). Returns (H, tilts, held
        grippers) or None."""
        if self._last is None:
            return None
        lay0, P0, H0, tilt0, held0 = self._last
        if lay0 is lay or len(P0) != len(positions):
            return None
        if float(np.max(np.abs(np.asarray(positions) - P0))) > INHERIT_DISTANCE:
            return None

        def keys(L: Layout) -> list[tuple[int, int, int]]:
            return [(int(c), int(a), int(b)) for c, (a, b) in zip(L.cable, L.grip, strict=True)]

        before = keys(lay0)
        old, seen = dict(zip(before, H0, strict=True)), Counter(before)
        H = np.array([old[k] if seen[k] == 1 else np.nan for k in keys(lay)])
        free = np.unique(np.asarray(lay.free_grippers, dtype=int))
        tilt = np.zeros((self.grid.count, 2))
        tilt[free] = tilt0[free]
        return H, tilt, [int(g) for g in free if held0[g]]

    def _diagonal_spans(self, lay: Layout) -> tuple[np.ndarray, np.ndarray]:
        """Span indices ``(n_c,)`` of the corner 0-2 and 1-3 diagonals of every cell in
        ``lay.whole_diagonal_cells`` (cached per layout)."""
        out = lay.cache.get("diagonals")
        if out is None:
            span_of = {int(c): i for i, c in enumerate(lay.cable)}
            pairs = [self.diagonal_pairs[int(cell)] for cell in lay.whole_diagonal_cells]
            out = (np.array([span_of[k02] for k02, _ in pairs], dtype=int),
                   np.array([span_of[k13] for _, k13 in pairs], dtype=int))
            lay.cache["diagonals"] = out
        return out

    def _kernel_EI(self) -> float | None:
        """The material's EI [N m^2] for the sampling kernels, None where it is no finite
        positive float (``beam._ready_cables`` would send it to the general input handling,
        which the kernels do not repeat)."""
        EI = self.material.EI
        return EI if isinstance(EI, float) and 0.0 < EI < np.inf else None

    def _fused_halves(self, lay, P, tilt, pts, s_abs, fabric, i02, i13, guess):
        """``_postprocess_diagonals``'s answer by ``_cbeam.diagonal_halves`` from the
        halves' warm start ``guess`` [N], or None where the halves' length solve leaves
        ``solve_length``'s warm path (the numpy code then takes the general one)."""
        mat = self.material
        EI = self._kernel_EI()
        if EI is None:
            return None
        n_c, m = len(i02), self.samples
        n_add = 2 * n_c
        lo = np.empty(n_c, dtype=np.int64)
        mid = np.empty((n_c, 3))
        ends = np.empty((n_add, 2, 3))
        grip = np.empty((n_add, 2), dtype=np.int64)
        fixed = np.empty((n_add, 2), dtype=bool)
        cable = np.empty(n_add, dtype=np.int64)
        half, s0, s1, H = (np.empty(n_add) for _ in range(4))
        points, s = np.empty((n_add, m, 3)), np.empty((n_add, m))
        end_slopes, end_shears = np.empty((n_add, 2)), np.empty((n_add, 2))
        done = _cbeam.diagonal_halves(
            (np.ascontiguousarray(pts), np.ascontiguousarray(s_abs), fabric, i02, i13,
             np.ascontiguousarray(P, dtype=float), np.ascontiguousarray(tilt, dtype=float),
             lay.grip, lay.is_fixed, lay.cable, np.ascontiguousarray(guess, dtype=float),
             self._t),
            (lo, mid, ends, grip, fixed, cable, half, s0, s1, H, points, s, end_slopes,
             end_shears), float(mat.mg), EI, *_BRANCH1_KL2)
        if not done:
            return None
        return lo, lay.whole_diagonal_cells, mid, {
            "cable": cable, "s0": s0, "s1": s1, "grip": grip, "fixed": fixed, "ends": ends,
            "H": H, "fabric": half, "points": points, "s": s,
            "taut": np.zeros(n_add, dtype=bool), "end_slopes": end_slopes,
            "end_shears": end_shears}

    def _postprocess_diagonals(self, lay, P, tilt, pts, s_abs, fabric):
        """Fig. 11: keep the higher diagonal of a cell, re-hang the lower one as two halves
        from its grippers to the midpoint of the higher one.

        Returns None without whole-diagonal cells, else the replaced spans ``(n_c,)``, the
        cells ``(n_c,)``, the midpoints of their higher diagonals ``(n_c, 3)`` [m] (where the
        crossover height is measured) and the added half spans (two per cell, from
        gripper A to the midpoint and from the midpoint to gripper B); the caller
        evaluates the mold heights of all of them at once.
        """
        cells = lay.whole_diagonal_cells
        if len(cells) == 0:
            return None
        i02, i13 = self._diagonal_spans(lay)
        n_c = len(cells)
        key = (lay.free_grippers.tobytes(), cells.tobytes(), "halves")
        guess = self._warm_halves.get(key)
        if guess is not None and len(guess) != 2 * n_c:
            guess = None
        if guess is not None and FUSED_HALVES and beam.LOOPS_SET and beam.USE_COMPILED:
            out = self._fused_halves(lay, P, tilt, pts, s_abs, fabric, i02, i13, guess)
            if out is not None:
                self._warm_halves[key] = out[3]["H"].copy()
                return out
        both = np.concatenate([i02, i13])
        mids = _points_at(pts[both], s_abs[both] - s_abs[both, :1], 0.5 * fabric[both])
        first = mids[:n_c, 2] >= mids[n_c:, 2]  # the 0-2 diagonal is the higher one
        lo = np.where(first, i13, i02)
        m = np.where(first[:, None], mids[:n_c], mids[n_c:])
        n_add = 2 * n_c
        a, b = lay.grip[lo, 0], lay.grip[lo, 1]
        L = fabric[lo]
        ends = np.empty((n_c, 2, 2, 3))  # (cell, half, end, xyz)
        ends[:, 0, 0], ends[:, 0, 1], ends[:, 1, 0], ends[:, 1, 1] = P[a], m, m, P[b]
        ends = ends.reshape(n_add, 2, 3)
        grip = np.full((n_c, 2, 2), -1, dtype=int)
        grip[:, 0, 0], grip[:, 1, 1] = a, b
        grip = grip.reshape(n_add, 2)
        free_end = np.ones((n_c, 2, 2), dtype=bool)
        free_end[:, 0, 0], free_end[:, 1, 1] = lay.is_fixed[lo, 0], lay.is_fixed[lo, 1]
        free_end = free_end.reshape(n_add, 2)
        cable = np.repeat(lay.cable[lo], 2)
        half = np.repeat(0.5 * L, 2)
        s0 = np.column_stack([np.zeros(n_c), 0.5 * L]).ravel()
        s1 = np.column_stack([0.5 * L, L]).ravel()
        dxy = ends[:, 1, :2] - ends[:, 0, :2]
        span = np.linalg.norm(dxy, axis=1)
        direction = dxy / np.maximum(span, 1e-12)[:, None]
        rise = ends[:, 1, 2] - ends[:, 0, 2]
        slopes = np.zeros((n_add, 2))
        slopes[0::2, 0] = np.einsum("ij,ij->i", tilt[a], direction[0::2])
        slopes[1::2, 1] = np.einsum("ij,ij->i", tilt[b], direction[1::2])
        sol = self._solve_spans(span, rise, half, slopes, free_end, guess)
        if np.all(sol.ok | sol.taut):
            self._warm_halves[key] = sol.H.copy()
        t = self._t[None, :] * span[:, None]
        z = sol.shape.z(t)
        hp = np.empty((n_add, self.samples, 3))
        hp[:, :, :2] = ends[:, 0, None, :2] + t[:, :, None] * direction[:, None, :]
        hp[:, :, 2] = ends[:, 0, None, 2] + z
        hs = s0[:, None] + self._arc_coordinates(hp, half)
        return lo, cells, m, {
            "cable": cable, "s0": s0, "s1": s1, "grip": grip, "fixed": free_end,
            "ends": ends, "H": sol.H, "fabric": half, "points": hp, "s": hs, "taut": sol.taut,
            "end_slopes": sol.shape.end_slopes(), "end_shears": sol.shape.end_shears(),
        }


@dataclass(frozen=True)
class _Predictor:
    """First-order prediction of a contact state's span forces and tilts around a base
    configuration, from the finite-difference copies of a batch (``evaluate_batch``):
    y(P) ~ y(P_b) + sum_i alpha_i dy_i, with P - P_b = sum_i alpha_i dP_i. The optimizer
    evaluates its trial points (up to a move limit away) right after the gradient at its
    iterate, so the joint Newton starts next to the answer rather than at the last one."""

    base: FloatArray  #: (3N,) base positions P_b [m]
    H: FloatArray  #: (n_s,) base H [N]
    tilt: FloatArray  #: (N, 2) base tilts [-]
    d_pos: FloatArray  #: (k, 3N) the copies' offsets [m]
    d_force: FloatArray  #: (k, n_s) their H changes [N] (0 for spans taut anywhere)
    dtilt: FloatArray  #: (k, 2N) their tilt changes [-]
    taut: np.ndarray  #: (n_s,) spans taut at the base or in a copy

    @staticmethod
    def from_batch(P_b, H_b, tilt_b, P, H, tilt, use, taut) -> _Predictor | None:
        """From the base (``P_b`` (N, 3), ``H_b`` (n_s,), ``tilt_b`` (N, 2)) and the batch
        copies ``P`` (B, N, 3), ``H`` (B, n_s), ``tilt`` (B, N, 2) where ``use`` (B,)."""
        if not use.any():
            return None
        t = taut.any(axis=0) | (np.asarray(H_b) >= 0.01 * TAUT_H)
        dH = np.where(t, 0.0, H[use] - H_b)
        return _Predictor(base=np.asarray(P_b, dtype=float).ravel(), H=np.asarray(H_b, float),
                          tilt=np.asarray(tilt_b, float),
                          d_pos=(P[use] - P_b).reshape(int(use.sum()), -1), d_force=dH,
                          dtilt=(tilt[use] - tilt_b).reshape(int(use.sum()), -1), taut=t)

    def predict(self, P: FloatArray) -> tuple[FloatArray, FloatArray] | None:
        """(H (n_s,), tilt (N, 2)) predicted at positions ``P`` (N, 3) [m], or None when
        ``P - P_b`` is not a combination of the copies' offsets (to 1e-6 of it)."""
        d = np.asarray(P, dtype=float).ravel() - self.base
        alpha = np.linalg.lstsq(self.d_pos.T, d, rcond=None)[0]
        if np.linalg.norm(self.d_pos.T @ alpha - d) > 1e-6 * np.linalg.norm(d) + 1e-12:
            return None
        H = np.where(self.taut, self.H, self.H + alpha @ self.d_force)
        return H, self.tilt + (alpha @ self.dtilt).reshape(self.tilt.shape)


@dataclass(frozen=True)
class _JointSolution:
    """The span solution of the joint Newton, shaped like ``beam.LengthSolution``."""

    H: FloatArray
    shape: object
    ok: np.ndarray
    taut: np.ndarray


def _points_at(points: FloatArray, s: FloatArray, target: FloatArray) -> FloatArray:
    """Points ``(k, 3)`` at fabric coordinates ``target`` ``(k,)`` along sampled ``points``
    ``(k, m, 3)`` with increasing coordinates ``s`` ``(k, m)`` [m]: ``np.interp`` row by row
    (clamped to the end samples), in one go."""
    k, n = s.shape
    r = np.arange(k)
    j = np.clip(np.sum(s <= target[:, None], axis=1) - 1, 0, n - 2)
    x0, x1 = s[r, j], s[r, j + 1]
    f0, f1 = points[r, j], points[r, j + 1]
    slope = (f1 - f0) / (x1 - x0)[:, None]
    out = slope * (target - x0)[:, None] + f0
    out = np.where((target == x0)[:, None], f0, out)
    out = np.where((target <= s[:, 0])[:, None], points[:, 0], out)
    return np.where((target >= s[:, -1])[:, None], points[:, -1], out)


def _extend_layout(lay: Layout, cable, s0, s1, grip, is_fixed) -> Layout:
    """``lay`` with the re-hung halves' spans appended (cables, fabric coordinates [m],
    grippers, pinned ends). What depends on the halves' cables, grippers and pinned ends
    alone is kept on ``lay`` (read-only: every evaluation's layout shares it), with one
    ``Layout.cache`` for all the layouts extended so (none of its entries reads the
    fabric coordinates, which follow the cells' shear, new each time)."""
    key = ("extended", cable.tobytes(), grip.tobytes(), is_fixed.tobytes())
    parts = lay.cache.get(key)
    if parts is None:
        n = len(cable)
        parts = (np.concatenate([lay.cable, cable]), np.concatenate([lay.grip, grip]),
                 np.concatenate([lay.fixed, np.full((n, 2, 3), np.nan)]),
                 np.concatenate([lay.is_fixed, is_fixed]),
                 np.concatenate([lay.edge, np.zeros(n, dtype=bool)]))
        for a in parts:
            a.setflags(write=False)
        parts = (*parts, {})
        if len(lay.cache) > 64:
            lay.cache.clear()
        lay.cache[key] = parts
    out = Layout(
        cable=parts[0], s0=np.concatenate([lay.s0, s0]), s1=np.concatenate([lay.s1, s1]),
        grip=parts[1], fixed=parts[2], is_fixed=parts[3], edge=parts[4],
        free_grippers=lay.free_grippers, whole_diagonal_cells=lay.whole_diagonal_cells,
    )
    object.__setattr__(out, "cache", parts[5])  # (a frozen dataclass's field)
    return out


def _front_arrays(lay: Layout, ends: FloatArray, end_slopes: FloatArray,
                  replaced: np.ndarray, surface: Surface):
    """The contact fronts of solved spans as arrays: span ``(k,)``, end ``(k,)``, point
    ``(k, 3)`` [m] and ply-mold angle ``(k,)`` [rad], in (span, end) order.

    A front is a pinned span end on the mold: the end of a contact interval or a placed
    gripper. Its angle is the one between the span's exact end tangent and the mold's
    tangent plane, asin(|t . n|).
    """
    key = ("fronts", replaced.tobytes())
    found = lay.cache.get(key)
    if found is None:
        # a half diagonal's midpoint is pinned but no front
        mask = lay.is_fixed & ~np.isnan(lay.fixed[:, :, 0])
        mask &= ~replaced[:, None]
        found = lay.cache[key] = np.nonzero(mask)
    spans, which = found
    if len(spans) == 0:
        return spans, which, np.zeros((0, 3)), np.zeros(0)
    e = ends[spans]
    d = e[:, 1, :2] - e[:, 0, :2]
    d = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    p = e[np.arange(len(spans)), which]
    t = np.column_stack([d, end_slopes[spans, which]])
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    n = surface.normal(p[:, :2])
    ang = np.arcsin(np.clip(np.abs(np.einsum("ij,ij->i", t, n)), 0.0, 1.0))
    return spans, which, p, ang


_EVALUATION_FIELDS = frozenset(f.name for f in dataclass_fields(PlyEvaluation))


def _evaluation(**values) -> PlyEvaluation:
    """``PlyEvaluation(**values)`` with every field given, without the frozen dataclass's
    ``__init__`` (~6 us of the ~300 of an evaluation)."""
    if values.keys() != _EVALUATION_FIELDS:
        return PlyEvaluation(**values)  # (the dataclass's own error for a wrong field)
    ev = object.__new__(PlyEvaluation)
    ev.__dict__.update(values)
    return ev


def _fronts(spans, which, points, angles) -> tuple[Front, ...]:
    """``Front`` objects from the arrays of ``_front_arrays`` (or a selection of them),
    each with its own copy of its point; built as ``Front(...)`` would be, without the
    frozen dataclass's ``__init__`` (~1.5 us a front, six or more per evaluation)."""
    out = []
    new = object.__new__
    for i, e, p, a in zip(spans.tolist(), which.tolist(), points, angles.tolist(),
                          strict=True):
        f = new(Front)
        f.__dict__.update(span=i, end=e, point=p.copy(), angle=a)
        out.append(f)
    return tuple(out)


def _numpy_dgesv() -> int | None:
    """The address of the LAPACK ``dgesv`` that numpy's own ``linalg.solve`` calls (the
    ILP64 ``scipy_dgesv_64_`` of numpy's bundled OpenBLAS), if it answers a test system
    exactly as ``np.linalg.solve`` does; else None (numpy built against another LAPACK:
    the joint Newton keeps its Python loop). The kernel's joint Newton calls it so that
    its steps are the Python loop's bit for bit: any other elimination changes the
    optimizer's paths at round-off."""
    if _cbeam is None:
        return None
    root = Path(np.__file__).resolve().parent
    for path in sorted([*root.parent.glob("numpy.libs/libscipy_openblas64_*"),
                        *root.glob(".dylibs/libscipy_openblas64_*")]):
        try:
            fn = ctypes.CDLL(str(path)).scipy_dgesv_64_
        except (OSError, AttributeError):
            continue
        address = ctypes.cast(fn, ctypes.c_void_p).value
        if address and _dgesv_agrees(address):
            return address
    return None


def _dgesv_solve(address: int, A: FloatArray, b: FloatArray) -> FloatArray | None:
    """x with ``A`` x = ``b`` (``(n, n)``, ``(n,)``) by the ILP64 ``dgesv`` at ``address``,
    called as ``_cbeam`` calls it (a column-major copy of A, one right-hand side); None
    where it reports a zero pivot."""
    n = len(b)
    fn = ctypes.CFUNCTYPE(None, *[ctypes.c_void_p] * 8)(address)
    nn, one, info = ctypes.c_int64(n), ctypes.c_int64(1), ctypes.c_int64(0)
    a = np.array(A, dtype=float, order="F")  # a copy: dgesv factors it in place
    x, ipiv = np.array(b, dtype=float), np.zeros(n, dtype=np.int64)
    fn(ctypes.addressof(nn), ctypes.addressof(one), a.ctypes.data, ctypes.addressof(nn),
       ipiv.ctypes.data, x.ctypes.data, ctypes.addressof(nn), ctypes.addressof(info))
    return x if info.value == 0 else None


def _dgesv_agrees(address: int) -> bool:
    """Whether ``dgesv`` at ``address`` solves a fixed ill-scaled system exactly as
    ``np.linalg.solve`` does (every bit)."""
    rng = np.random.default_rng(12)
    A = rng.standard_normal((9, 9)) * np.exp(3.0 * rng.standard_normal((9, 1)))
    b = rng.standard_normal(9)
    x = _dgesv_solve(address, A, b)
    return x is not None and np.array_equal(x, np.linalg.solve(A, b))


_DGESV = _numpy_dgesv()
if _DGESV is not None:
    _cbeam.set_dgesv(_DGESV)
#: whether ``_cbeam.joint_solve`` has numpy's dgesv (``FUSED_JOINT``)
_DGESV_SET = _DGESV is not None




def _fused_hang() -> bool:
    """Whether a joint Newton's answer is left without its shape for ``_hang`` to sample
    by the kernel (``FUSED_HANG``)."""
    return FUSED_HANG and beam.LOOPS_SET and beam.USE_COMPILED
#: (k L)^2 of the first pole by the number of prescribed-slope ends (``beam._first_pole``)
_BRANCH1_KL2 = tuple(float(v) for v in beam._BRANCH1_KL2)


class _JointKernel:
    """``_solve_joint``'s step by the compiled kernel (``_cbeam.joint_residual``,
    ``joint_jacobian``, ``joint_update``): what numpy does from the end slopes to the
    stacked residual and Jacobian (``_slopes``, ``joint_values``, the log length rows,
    ``_joint_residual``, ``_one_span_rows``, the sensitivities to the log variables,
    ``_joint_jacobian_numpy``) and, after the stacked solve, the step itself
    (``_joint_update_numpy``), in its order, in three calls; or the whole loop in one
    (``solve``). Holds the arrays fixed during one solve; the step's R,
    J and sensitivities are new arrays each step (the caller keeps or copies them)."""

    def __init__(self, model: PlyModel, lay: Layout, pat: _JointPattern, span, rise, q,
                 free0, free1, fabric, chord, taut, log_excess, direction, d, pole, fresh,
                 blocks: int):
        def f64(a):
            return np.ascontiguousarray(a, dtype=float)

        def i64(a):
            return np.ascontiguousarray(a, dtype=np.int64)

        def flag(a):
            return np.ascontiguousarray(a, dtype=bool)

        grip = PlyModel._slope_grip(lay)
        span, pole, taut, d = f64(span), f64(pole), flag(taut), f64(d)
        r_pat, j_pat, u_pat = pat.kernel_arrays
        self.fixed_r = (span, f64(rise), f64(q), flag(free0), flag(free1), f64(fabric),
                        f64(chord), taut, f64(log_excess), i64(grip), flag(lay.is_fixed),
                        f64(direction[:, :2]), d, *r_pat)
        self.fixed_j = (pole, taut, d, *j_pat)
        self.fixed_u = (pole, span, ~taut, flag(fresh), *u_pat)
        self.EI = float(model.material.EI)
        self.scale = model.material.EI / max(model.grid.pitch_x, 1e-3)
        self.B, self.m, self.n_s, self.nc = blocks, pat.m, len(span), pat.nc
        self.n1, self.N1 = self.n_s // blocks, model.grid.count // blocks

    def residual(self, H: FloatArray, tilt: FloatArray
                 ) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray, FloatArray,
                            FloatArray]:
        """At span forces ``H`` (n_s,) [N] and tilts ``tilt`` (N, 2) [-]: the length
        residuals ``(n_s,)`` [m], length - chord ``(n_s,)`` [m], the stacked residual
        ``(B, m)``, per copy whether a value is not finite and the largest relative
        length residual, and the sensitivity rows ``(9, n_s)`` for ``jacobian``."""
        n, B = self.n_s, self.B
        out = (np.empty(n), np.empty(n), np.empty(B * self.m), np.empty(B, dtype=bool),
               np.empty(B))
        r_len, over_chord, R, bad, rel = out
        sens = np.empty((9, n))
        _cbeam.joint_residual(self.fixed_r, self.EI, self.scale, B, self.m,
                              np.ascontiguousarray(H, dtype=float),
                              np.ascontiguousarray(tilt, dtype=float), np.empty((n, 2)),
                              np.empty(n), np.empty((n, 2)), sens, r_len, over_chord, R,
                              bad, rel)
        return r_len, over_chord, R.reshape(B, self.m), bad, rel, sens

    def update(self, step: FloatArray, act: np.ndarray, alive: np.ndarray, H: FloatArray,
               H_new: FloatArray, tilt_new: FloatArray, went_over: np.ndarray,
               small: np.ndarray, max_slope: float) -> tuple[int, int, int, int]:
        """The step after the stacked solve (``step`` ``(len(act), m)`` of the copies
        ``act``; a held gripper's step is that of its identity row): ``alive``, ``H_new`` /
        ``tilt_new`` (copies of ``H`` and the tilts), ``went_over`` and ``small`` (B,) in
        place; ``max_slope`` the tilt limit's tangent [-]. Returns (moving copies, H steps
        too long, tilt steps too long, copies over the tilt limit)."""
        return _cbeam.joint_update(
            np.ascontiguousarray(step, dtype=float), np.ascontiguousarray(act, np.int64),
            alive, H, *self.fixed_u, H_new, tilt_new, went_over, small, self.m, self.n1,
            self.nc, self.N1, self.EI, float(max_slope), MAX_LOG_STEP, MAX_TILT_STEP,
            JOINT_ACCEPT_STEP)

    def solve(self, H: FloatArray, tilt: FloatArray, alive: np.ndarray, done: np.ndarray,
              went_over: np.ndarray, max_slope: float, tol_m: float, exits: Counter,
              held_local: np.ndarray) -> tuple[FloatArray, FloatArray]:
        """The joint Newton from ``H`` (n_s,) [N] and ``tilt`` (N, 2) [-], whole
        (``_cbeam.joint_solve``: ``residual``, the convergence test, ``jacobian``, each
        unfinished copy's solve, ``update``, up to ``JOINT_NEWTON`` steps, as
        ``_solve_joint``'s loop takes them, the held grippers' rows (local columns
        ``held_local``) and ``_releases`` included; each copy's system by numpy's own
        dgesv, ``_numpy_dgesv``: the loop's steps bit for bit).
        ``alive``, ``done`` (B,) and ``went_over`` (N,) are updated in place, ``exits``
        counted; returns the last step's H and tilts (new arrays). ``tol_m``: the
        moment tolerance [N m]; ``max_slope`` the tilt limit's tangent [-]."""
        H = np.array(H, dtype=float)
        tilt = np.array(tilt, dtype=float)
        counts = _cbeam.joint_solve(
            self.fixed_r, self.fixed_j, self.fixed_u, self.EI, self.scale, self.B, self.m,
            self.nc, self.N1, float(max_slope), MAX_LOG_STEP, MAX_TILT_STEP,
            JOINT_ACCEPT_STEP, JOINT_NEWTON, float(tol_m), H, tilt, alive, done, went_over,
            np.ascontiguousarray(held_local, dtype=np.int64))
        for name, n in zip(("not finite", "H step too long", "tilt step too long",
                            "over the tilt limit", "singular", "hold released"), counts,
                           strict=True):
            exits[name] += n
        return H, tilt

    def jacobian(self, H: FloatArray, over_chord: FloatArray, sens: FloatArray
                 ) -> FloatArray:
        """The stacked Jacobian ``(B, m, m)`` of the step whose ``residual`` gave
        ``over_chord`` and ``sens`` (scaled here in place)."""
        J = np.empty((self.B, self.m, self.m))
        _cbeam.joint_jacobian(self.fixed_j, self.scale, self.B, self.m, self.n1,
                              np.ascontiguousarray(H, dtype=float), over_chord, sens, J)
        return J


@dataclass(frozen=True)
class _JointResult:
    """Outcome of the joint Newton for every copy (``_solve_joint``)."""

    tilt: FloatArray  #: (N, 2) tilts [-]
    H: FloatArray  #: (n_s,) [N]
    taut: np.ndarray  #: (n_s,) bool
    finished: np.ndarray  #: (copies,) bool: converged, hold confirmed
    shape: object  #: the CableShape at (H, tilt), or None when no copy finished
    #: (N,) bool: grippers whose Newton step went over the tilt limit, ending their copy
    went_over: np.ndarray


@dataclass(frozen=True)
class _JointPattern:
    """Where the joint Newton of ``PlyModel._solve_joint`` puts the span sensitivities:
    index arrays of one layout, set of unknown and held grippers and taut spans
    (``PlyModel._joint_pattern``); all indices into the flat stack of B systems of size m."""

    m: int  #: size of one copy's system: n1 lengths, then nc gripper tilts of dim each
    nc: int  #: grippers with tilt columns per copy (unknown, then held)
    rows: np.ndarray  #: (n_s,) row of each span's length residual
    diag: np.ndarray  #: (n_s,) flat J index of (length row, own H column)
    all_grips: np.ndarray  #: (B nc,) gripper of each tilt column block, copy by copy
    free_grips: np.ndarray  #: the unknown grippers
    held_local: np.ndarray  #: local columns of the held grippers' tilts
    j_index: np.ndarray  #: flat J index of every scattered entry
    j_sens: np.ndarray  #: its sensitivity: flat index into the (9, n_s) rows
    j_sign: FloatArray  #: its sign (-1 for the moment at a span's start)
    j_a: np.ndarray  #: its first direction factor (flat index into the factor table)
    j_b: np.ndarray  #: its second direction factor
    r_index: np.ndarray  #: flat R index of every moment entry
    r_moment: np.ndarray  #: its end moment: flat index into the (n_s, 2) moments
    r_sign: FloatArray  #: its sign
    r_dir: np.ndarray  #: its direction factor
    one_row: np.ndarray  #: (k,) flat R row (x tilt) of each gripper with one slack edge span
    one_col: np.ndarray  #: (k,) its local x tilt column
    one_span: np.ndarray  #: (k,) that span
    one_grip: np.ndarray  #: (k,) that gripper (storage position)

    @cached_property
    def kernel_arrays(self) -> tuple[tuple[np.ndarray, ...], ...]:
        """The arrays ``_JointKernel`` hands the kernel, C-contiguous int64 / float64,
        converted once: the tails of its residual, Jacobian and update tuples."""
        def i64(a):
            return np.ascontiguousarray(a, dtype=np.int64)

        one_row, one_span = i64(self.one_row), i64(self.one_span)
        return ((i64(self.r_index), i64(self.r_moment),
                 np.ascontiguousarray(self.r_sign, dtype=float), i64(self.r_dir),
                 i64(self.rows), one_row, one_span, i64(self.one_grip)),
                (i64(self.j_index), i64(self.j_sens),
                 np.ascontiguousarray(self.j_sign, dtype=float), i64(self.j_a), i64(self.j_b),
                 i64(self.diag), one_row, i64(self.one_col), one_span),
                (i64(self.all_grips), i64(self.free_grips)))


@dataclass(frozen=True)
class _GridView:
    """What the model needs of a gripper grid, for the copies of ``PlyModel._replica``."""

    count: int
    cells: list[tuple[int, int, int, int]]
    max_tilt: float
    pitch_x: float
    pitch_y: float


def _per_copy(flags: np.ndarray, copies: int) -> np.ndarray:
    """``(copies,)``: any flag set among each copy's equally many entries."""
    return np.logical_or.reduce(flags.reshape(copies, -1), axis=1)


_REPLICATED: dict[tuple[ContactState, int, int, int], ContactState] = {}


def _replicate_state(state: ContactState, copies: int, n_grippers: int, n_cables: int
                     ) -> ContactState:
    """``state`` for every copy of a ``_replica`` (cached, a few recent states)."""
    key = (state, copies, n_grippers, n_cables)
    out = _REPLICATED.get(key)
    if out is None:
        if len(_REPLICATED) > 32:
            _REPLICATED.clear()
        out = ContactState(
            placed=tuple(g + b * n_grippers for b in range(copies) for g in state.placed),
            placed_at=state.placed_at * copies,
            intervals=tuple(replace(iv, cable=iv.cable + b * n_cables)
                            for b in range(copies) for iv in state.intervals),
            frozen_lengths=tuple((c + b * n_cables, length) for b in range(copies)
                                 for c, length in state.frozen_lengths))
        _REPLICATED[key] = out
    return out


def _split_batch(model: PlyModel, lay1: Layout, copies: int, P: FloatArray, cos: FloatArray,
                 limited: np.ndarray, converged: np.ndarray, hung: dict
                 ) -> list[PlyEvaluation]:
    """The evaluations of every copy from those of a ``_replica`` (``evaluate_batch``)."""
    N, n_cab, n_cells = model.grid.count, len(model.cables), len(model.grid.cells)
    n1 = len(lay1.cable)
    lay = hung["layout"]
    n_half = (len(lay.cable) - copies * n1) // copies
    per_span = ("ends", "H", "fabric", "points", "s", "gap", "taut", "end_slopes",
                "end_shears", "replaced")
    # the fronts of all copies at once (one mold evaluation), then shared out: replica
    # spans are every copy's own spans, copy by copy, then every copy's halves
    f_span, f_end, f_point, f_angle = _front_arrays(lay, hung["ends"], hung["end_slopes"],
                                                    hung["replaced"], model.surface)
    main = f_span < copies * n1
    f_copy = np.where(main, f_span // n1, (f_span - copies * n1) // max(n_half, 1))
    f_local = np.where(main, f_span % n1, n1 + (f_span - copies * n1) % max(n_half, 1))
    # every per-span field in copy order (each copy's spans, then its halves) with one
    # gather, so that each copy's fields are plain slices of it
    n_b = n1 + n_half
    order = np.concatenate([np.arange(copies * n1).reshape(copies, n1),
                            copies * n1 + np.arange(copies * n_half).reshape(copies, n_half)],
                           axis=1).ravel()
    fields = {k: hung[k][order] for k in per_span}
    if n_half:  # the halves' layout entries in copy numbering
        h = slice(copies * n1, None)
        copy_of = np.repeat(np.arange(copies), n_half)
        h_cable = lay.cable[h] - copy_of * n_cab
        h_grip = np.where(lay.grip[h] >= 0, lay.grip[h] - (copy_of * N)[:, None], -1)
    out = []
    for b in range(copies):
        lay_b = lay1
        if n_half:
            hb = slice(b * n_half, (b + 1) * n_half)
            hr = slice(copies * n1 + b * n_half, copies * n1 + (b + 1) * n_half)
            lay_b = _extend_layout(lay1, h_cable[hb], lay.s0[hr], lay.s1[hr], h_grip[hb],
                                   lay.is_fixed[hr])
        g = slice(b * N, (b + 1) * N)
        c = slice(b * n_cells, (b + 1) * n_cells)
        sb = slice(b * n_b, (b + 1) * n_b)
        mine = f_copy == b
        out.append(_evaluation(
            positions=P[g], layout=lay_b, tilt=hung["tilt"][g], tilt_limited=limited[g],
            cell_cos=cos[c], crossover_gap=hung["crossover_gap"][c],
            converged=bool(converged[b]),
            fronts=_fronts(f_local[mine], f_end[mine], f_point[mine], f_angle[mine]),
            **{k: v[sb] for k, v in fields.items()}))
    return out
