"""The incremental draping scheme (paper Sec. 4, Figs. 5, 6, 14) and the linear strategy.

Each iteration solves one small constrained optimization (SLSQP) of the free grippers'
positions inside the move limit ±ΔG, with the contact state of the previous iteration
held fixed; then what touched the mold is committed (``commit_contact``) and the next
iteration starts from there. Phases (Sec. 4.1):

- ``seed``: bring the ply's seed point to the mold's seed point. 2D: the highest mold
  point and the ply point with the same arc length from the first target. 3D: the seed
  gripper to its target, plus the alignment term (alignment grippers to the lines from
  the seed point to their own targets) and a shear penalty.
- ``drape``: minimise the sum of the ply-mold angles at the contact fronts, the
  penetration penalty Phi and (3D) the diagonal-sag penalty.

Beyond the paper (its Sec. 6): when a second contact segment appears, or an iteration
finds no feasible step, or the drape stalls, the scheme steps back a few iterations,
adapts the settings and continues; every such event is recorded in the plan.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from flexplan.cable.advance import (
    CommitResult,
    SeedPatch,
    Segment,
    commit_contact,
    contact_segments,
)
from flexplan.cable.contact import ContactState
from flexplan.cable.ply_model import Front, Layout, PlyEvaluation, PlyModel
from flexplan.drape import constraints as drape_constraints
from flexplan.drape import parallel, slsqp
from flexplan.drape.constraints import ConstraintSet, EdgeSegment
from flexplan.drape.feasibility import precheck
from flexplan.drape.plan import DrapePlan, IterationInfo, RecoveryEvent, Waypoint, assess
from flexplan.drape.settings import DrapeSettings
from flexplan.geometry.cells import cell_cos_angle, cell_cos_angle_gradient, cell_shear
from flexplan.geometry.surface import FloatArray
from flexplan.problem import Problem
from flexplan.targets import TargetSet, choose_seed, compute_targets, seed_2d, start_positions

log = logging.getLogger(__name__)

#: Forward-difference step of the objective gradient [m]: the cable model is converged
#: to ~1e-10 relative, so 1e-6 m leaves ~1e-4 relative gradient error at most.
FD_STEP = 1e-6
#: SLSQP's iteration limit and accuracy goal (``ftol``: objective change, step length in
#: units of the move limit, Lagrangian gradient, constraint violation) per iteration.
SLSQP_ITERATIONS = 60
SLSQP_FTOL = 1e-8
#: The iteration's step by a trust region on the linearized ply model
#: (``_Drape._linear_step``, ``step_method`` "linearized"; its rounds at most: the
#: setting ``linear_rounds``): the first trust radius [move limits]; the share of the
#: predicted decrease a trial must achieve to be kept; the predicted decrease, relative to
#: max(1, |f|), and the step [m] below which it stops; SLSQP's ``ftol`` on the linearized
#: objective (whose gradient is analytic: ``_Drape.objective_gradient``).
LINEAR_RADIUS = 0.25
LINEAR_ACCEPT = 0.1
LINEAR_FTOL = 1e-6
LINEAR_MIN_STEP = 1e-7
LINEAR_SUBPROBLEM_FTOL = 1e-9
#: The first trust radii [move limits] of ``step_method`` "auto"'s further linearized
#: plans, each tried when the plans before are not ok, before SLSQP's (``_plan_auto``).
RETRY_LINEAR_RADII = (0.125, 0.0625)
#: A step that moves no coordinate more than this is no progress [m].
STALL_STEP = 2e-5
#: Iterations without progress before a stall is declared.
STALL_ITERATIONS = 4
#: Constraint violation accepted from SLSQP [m or m^2].
FEASIBILITY_TOL = 1e-7

#: Contact commits per iteration at most, until the ply comes to rest (``_Drape._settle``).
SETTLE_ROUNDS = 4

#: Deepest penetration [m] an accepted step may cause; half the quality threshold of
#: 1 mm, so that the contact commit of the next iteration can absorb it.
PENETRATION_STEP_LIMIT = 0.5e-3
#: Objective added for an evaluation whose moment balance did not converge [-]: far
#: above any objective of a sound state, so the optimizer steps away from it.
UNCONVERGED_PENALTY = 10.0

#: Smoothing of the objective's kinks (``_Drape.objective``): lengths [m] (alignment
#: distance, hinges of penetration, clearance and diagonal sag), shear and front angles
#: [rad]. The start grid lies on the alignment lines, unsheared, exactly at a kink.
SMOOTH_LENGTH = 1e-4
SMOOTH_SHEAR = 1e-3
SMOOTH_ANGLE = 1e-3
#: ``_LinearDrapeObjective.value``'s terms and ``grad``'s derivatives before the pull-back
#: in one call of the drape kernel each (``_cdrape.linear_value``, ``linear_grad``: the
#: same values bit for bit, numpy's pairwise sums; False: numpy and the kernel's pieces,
#: the tests' reference).
FUSED_LINEAR_VALUE = True
_NO_VALUES = (np.zeros(0), np.zeros((0, 3)))
_NO_ROWS = np.zeros(0, dtype=np.int64)


#: Fabric [m] a landing gripper leaves beyond the mold section under each of its edge
#: spans to the laid ply (``_Drape.slack_aim``): enough to sag onto the mold, too little
#: to wrinkle; and the iterations of that search and the samples of a section.
LANDING_SLACK = 5e-5
LANDING_ROUNDS = 20
SECTION_SAMPLES = 201

#: Fabric left between a contact front and a gripper below which the contact has reached
#: the gripper's own point of the ply (``_Drape.reached``) [m].
REACHED_FABRIC = 2e-3


def kernel_module():
    """The drape kernel (``_cdrape``) where it answers, else None (read at each call, so
    that tests can switch it off)."""
    return drape_constraints.cdrape


def _hinge(x: FloatArray, delta: float) -> FloatArray:
    """max(x, 0) made C1: quadratic on [0, delta], x - delta/2 beyond [same unit as x]."""
    x = np.asarray(x, dtype=float)
    return np.where(x <= 0.0, 0.0, np.where(x < delta, x * x / (2 * delta), x - 0.5 * delta))


def _line_distances(P: FloatArray, lines) -> float:
    """Sum of the plan-view distances [m] of grippers to lines, each smoothed at zero
    (hypot with ``SMOOTH_LENGTH``): ``lines`` of (gripper, origin (2,), unit direction
    (2,)) as ``_Drape._front_lines`` gives them, positions ``P`` ``(N, 3)`` [m]."""
    total = 0.0
    for g, o, d in lines:
        r = P[g, :2] - o
        total += math.hypot(r[0] * d[1] - r[1] * d[0], SMOOTH_LENGTH)
    return total


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """``idx`` (1-D) as the slice it equals when it is a run of consecutive indices (a
    view, not a copy, where it indexes), else ``idx`` itself."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


def _hinge_slope(x: FloatArray, delta: float) -> FloatArray:
    """Derivative of ``_hinge`` [-]: 0, x / delta, 1 on its three pieces."""
    x = np.asarray(x, dtype=float)
    return np.where(x <= 0.0, 0.0, np.where(x < delta, x / delta, 1.0))


Progress = Callable[[dict[str, Any]], None]


@dataclass
class _Snapshot:
    positions: FloatArray
    state: ContactState
    phase: str


@dataclass
class _NoOptimization:
    """Stands for SLSQP's result in an iteration with nothing to optimize."""

    success: bool = True
    message: str = "every free gripper on its final approach"
    nit: int = 0
    nfev: int = 0


def _scaled_constraints(cs: ConstraintSet, x0: FloatArray, radius: float,
                        lower: FloatArray | None = None) -> list[dict[str, Any]]:
    """The constraints as SLSQP takes them, in the step ``v`` = (x - x0) / ``radius`` [m]:
    every constraint divided by its scale (minus ``lower``, when given) and its Jacobian.
    SLSQP asks for the values and then the Jacobian at the same point: one evaluation of
    the constraints serves both (the last point is kept)."""
    last: list = [None, None]
    factor = radius / cs.scale

    def both(v: FloatArray) -> tuple[FloatArray, FloatArray]:
        if last[0] is None or not np.array_equal(v, last[0]):
            last[:] = [np.array(v), cs.scaled(x0 + radius * v, factor, lower)]
        return last[1]

    return [{"type": "ineq", "fun": lambda v: both(v)[0], "jac": lambda v: both(v)[1]}]


def _project(cs: ConstraintSet, x0: FloatArray, u: FloatArray, radius: float,
             lower: FloatArray) -> FloatArray:
    """SLSQP's nearest point to the step ``u`` (in units of ``radius`` [m] from ``x0``,
    within the unit box) where every constraint, divided by its scale, is at least
    ``lower``: a problem of the cheap constraints alone (no ply evaluation). Its result,
    clipped to the box, need not be feasible: callers check."""
    res = slsqp.minimize(lambda v: float(np.sum((v - u) ** 2)), u, jac=lambda v: 2.0 * (v - u),
                         bounds=[(-1.0, 1.0)] * len(u),
                         constraints=_scaled_constraints(cs, x0, radius, lower),
                         options={"maxiter": 100, "ftol": 1e-12})
    return np.clip(res.x, -1.0, 1.0)


def _nearest_elastic(cs: ConstraintSet, x0: FloatArray, x: FloatArray, radius: float
                     ) -> FloatArray | None:
    """The point nearest ``x`` [m] within ``radius`` [m] (max norm) of the iteration's
    start ``x0`` that breaks no constraint the start meets and worsens none it violates
    (the elastic set: each constraint relaxed to its start value where that is
    negative); ``x`` itself when it lies in that set, None when the projection fails.
    In it means within ``FEASIBILITY_TOL`` [m or m^2] of the set, whatever ``radius``:
    the values divided by the scale are in units of the move limit, not of the radius."""
    c0 = np.minimum(cs.evaluate(x0)[0], 0.0) / cs.scale
    tol = FEASIBILITY_TOL / cs.settings.move_limit

    def inside(v: FloatArray) -> bool:
        return bool(np.all(cs.evaluate(x0 + radius * v)[0] / cs.scale - c0 >= -tol))

    u = np.clip((x - x0) / radius, -1.0, 1.0)
    if inside(u):
        return x0 + radius * u
    v = _project(cs, x0, u, radius, c0)
    return x0 + radius * v if inside(v) else None


def segments_report(k: int, segments: tuple[Segment, ...]) -> dict[str, Any]:
    """Where the contact segments lie at iteration ``k`` (plan diagnostics, JSON-ready)."""
    return {"iteration": k, "segments": [
        {"bounds_m": seg.bounds().tolist(), "grippers": list(seg.grippers),
         "intervals": [{"cable": iv.cable, "s_m": [iv.s0, iv.s1], "p0": list(iv.p0),
                        "p1": list(iv.p1)} for iv in seg.intervals]}
        for seg in segments]}


def ev_state(ev: PlyEvaluation) -> ContactState:
    """A contact state with the evaluation's placed grippers (for weights only)."""
    placed = tuple(g for g in range(len(ev.positions)) if g not in ev.layout.free_grippers)
    return ContactState(placed=placed, placed_at=tuple(tuple(ev.positions[g]) for g in placed))


class _Objective:
    """Phase objective of one iteration with a forward-difference gradient (cached)."""

    def __init__(self, drape: _Drape, cs: ConstraintSet, state: ContactState, phase: str):
        self.d = drape
        self.cs = cs
        self.state = state
        self.phase = phase
        self._x: FloatArray | None = None
        self._f = 0.0
        self._g: FloatArray | None = None
        self._Ps: FloatArray | None = None
        self.ev: PlyEvaluation | None = None  #: the evaluation at ``_x``
        self.batch: list[PlyEvaluation] = []  #: the gradient's evaluations at ``_x``
        self.steps: FloatArray = np.zeros(0)  #: their steps along each coordinate [m]

    def _value(self, x: FloatArray) -> float:
        P = self.cs.positions(x)
        ev = self.d.model.evaluate(P, self.state)
        self.ev = ev
        return self.d.objective(P, ev, self.phase)

    def value(self, x: FloatArray) -> float:
        if self._x is None or not np.array_equal(x, self._x):
            self._x = np.array(x, dtype=float)
            self._f = self._value(self._x)
            self._g = None
            self._Ps = None  # the gradient batch's positions, once evaluated
        return self._f

    def grad(self, x: FloatArray) -> FloatArray:
        """Forward differences, ``FD_STEP`` [m] per coordinate, all in one batch, each from
        the warm start of the point itself (so the gradient does not depend on the order
        of the steps). A copy whose moment balance does not converge, at a converged
        point, is taken a step backward instead when that one converges (one more small
        batch): the ply model's branch rule (``beam.solve_length``) makes its balance
        discontinuous in a band next to a degenerate first mode, and a forward copy that
        lands in it would carry ``UNCONVERGED_PENALTY`` / ``FD_STEP`` into the gradient and
        leave the step without a linearization (``_Linear.of``), to SLSQP on the model
        (Example 2's first plan: three such steps, 60 iterations and 377-576 evaluations
        each, 25 of its 95 s).

        The first batch is solved by the joint Newton alone (``evaluate_batch(...,
        nested=False)``). A forward copy it does not finish from the point's own solution
        lies beyond a jump of the model (Example 1's plan: 114 such copies of 1,638, the
        nested solve's answer a median 0.24 in gripper slope away from the point's, some
        span's H changed by its own size: a span gone taut or slack, another equilibrium),
        so its quotient over ``FD_STEP`` is no derivative; the copy is taken a step
        backward, by the joint Newton too, when that one finishes (the one-sided
        derivative on the point's own side), else forward by the nested solve as before.
        The nested solve of those copies had been a quarter of Example 2's plan (1,430
        copies, 16.7 of 70 s). A converged copy of another structure than the point's
        (another diagonal re-hung, other fronts: ``_same_structure``) is taken backward
        too, where that one has the point's structure: else no linearization can be made
        there (the gentle 6x4 kit: three in its first 60 s, each left to SLSQP on the
        model, ~3 s)."""
        f0 = self.value(x)
        if self._g is None:
            self.evaluate_batch(x)
            self._g = np.array([(self.d.objective(P, ev, self.phase) - f0) / hj
                                for P, ev, hj in zip(self._Ps, self.batch, self.steps,
                                                     strict=True)])
        return self._g

    def evaluate_batch(self, x: FloatArray) -> None:
        """``grad``'s evaluations at ``x`` (``batch``, ``steps``), without the objective's
        quotients: the linearized step reads only these (Example 2's plan: 6,009 copies'
        objectives, ~0.6 s, were computed for nothing)."""
        self.value(x)
        if self._Ps is None:
            steps = FD_STEP * np.eye(len(x))
            h = np.full(len(x), FD_STEP)
            Ps = np.array([self.cs.positions(self._x + e) for e in steps])
            model, ev0 = self.d.model, self.ev
            at_solution = ev0 is not None and ev0.converged
            evs = model.evaluate_batch(Ps, self.state, nested=False)
            jumped = [j for j, ev in enumerate(evs) if ev is None]
            if jumped and at_solution:
                self._take_back(jumped, steps, Ps, evs, h, nested=False,
                                keep=lambda j, ev: ev is not None)
                jumped = [j for j in jumped if evs[j] is None]
            if jumped:
                for j, ev in zip(jumped, model.evaluate_batch(Ps[jumped], self.state,
                                                              predict=False), strict=True):
                    evs[j] = ev
            if at_solution:
                flipped = {j for j, ev in enumerate(evs) if ev.converged and h[j] > 0
                           and not _same_structure(ev, ev0)}
                back = sorted(flipped | {j for j, ev in enumerate(evs)
                                         if not ev.converged and h[j] > 0})
                if back:
                    self._take_back(back, steps, Ps, evs, h, nested=True, keep=lambda j, ev: (
                        ev.converged and (j not in flipped or _same_structure(ev, ev0))))
            self.batch, self.steps, self._Ps = evs, h, Ps

    def _take_back(self, js: list[int], steps: FloatArray, Ps: FloatArray,
                   evs: list[PlyEvaluation], h: FloatArray, *, nested: bool,
                   keep: Callable[[int, PlyEvaluation], bool]) -> None:
        """The gradient's copies ``js`` a step backward, in a second batch (which must not
        replace the first one's predictor of trial points); each kept in ``Ps``, ``evs``
        and ``h`` (with minus ``FD_STEP``) where ``keep(j, ev)``."""
        Pb = np.array([self.cs.positions(self._x - steps[j]) for j in js])
        for j, P, ev in zip(js, Pb, self.d.model.evaluate_batch(
                Pb, self.state, predict=False, nested=nested), strict=True):
            if keep(j, ev):
                Ps[j], evs[j], h[j] = P, ev, -FD_STEP


def _same_structure(e: PlyEvaluation, ev0: PlyEvaluation) -> bool:
    """Whether ``e`` has the spans, re-hung halves and fronts of ``ev0`` (what a
    linearization from copies needs, ``_Linear.of``)."""
    return (e.points.shape == ev0.points.shape and len(e.fronts) == len(ev0.fronts)
            and np.array_equal(e.replaced, ev0.replaced)
            and all(f.span == g.span and f.end == g.end
                    for f, g in zip(e.fronts, ev0.fronts, strict=True)))


class _Linear:
    """The ply model's outputs that the objective reads (sample gaps and points, front
    angles, span forces, crossover gaps), at ``x0`` and to first order around it, from
    the finite-difference batch of the gradient there (``steps`` [m] per coordinate:
    ``FD_STEP``, or minus it for a copy taken backward, ``_Objective.grad``).
    ``at(x)`` is a ``PlyEvaluation`` of the linearized model: the objective of it costs
    no ply evaluation (``_Drape._linear_step``)."""

    FIELDS = ("gap", "points", "s", "crossover_gap")

    def __init__(self, x0: FloatArray, ev0: PlyEvaluation, evs: list[PlyEvaluation],
                 steps: FloatArray | None = None):
        steps = np.full(len(evs), FD_STEP) if steps is None else np.asarray(steps, float)
        self.x0 = np.array(x0, dtype=float)
        self.ev0 = ev0
        # every field flat, one after the other: y = y0 + dx @ J in one product
        base, jac, self.parts = [], [], []
        start = 0
        # span forces: only of spans slack at x0 and in every copy (a taut span's H jumps)
        slack = ~ev0.taut & np.all([~e.taut for e in evs], axis=0)
        for name in (*self.FIELDS, "H", "angle"):
            if name == "angle":
                b = np.array([fr.angle for fr in ev0.fronts])
                rows = np.array([[fr.angle for fr in e.fronts] for e in evs]).reshape(
                    len(evs), len(b)) - b
            else:
                b = np.asarray(getattr(ev0, name), dtype=float)
                rows = np.array([np.asarray(getattr(e, name), dtype=float) - b for e in evs])
                if name == "H":
                    rows = np.where(slack, rows, 0.0)
            base.append(b.ravel())
            jac.append(np.nan_to_num(rows.reshape(len(evs), -1) / steps[:, None]))
            self.parts.append((name, start, start + b.size, b.shape))
            start += b.size
        self.y0 = np.concatenate(base)
        self.J = np.concatenate(jac, axis=1)

    @staticmethod
    def of(x0: FloatArray, ev0: PlyEvaluation | None, evs: list[PlyEvaluation],
           steps: FloatArray | None = None) -> _Linear | None:
        """The linearization, or None where the copies differ from ``ev0`` in structure
        (spans, re-hung halves, fronts) or did not converge. A span taut at ``x0`` or in
        a copy keeps its force (a taut span's H is a flag value, not a function of x);
        its samples stay linearized (a span going taut straightens continuously)."""
        if ev0 is None or not ev0.converged or len(evs) != len(x0):
            return None
        if not all(e.converged and _same_structure(e, ev0) for e in evs):
            return None
        return _Linear(x0, ev0, evs, steps)

    def pullback(self, g: dict[str, FloatArray]) -> FloatArray:
        """The design-vector gradient ``(n,)`` of a function of the outputs whose
        derivatives are ``g`` (name -> array shaped like the field, as
        ``_Drape.objective_gradient`` gives them): J^T-weighted sum, exact for this linear
        model."""
        gy = np.concatenate([np.asarray(g[name], dtype=float).ravel()
                             for name, _, _, _ in self.parts])
        return self.J @ gy

    def at(self, x: FloatArray) -> PlyEvaluation:
        y = self.y0 + (np.asarray(x, dtype=float) - self.x0) @ self.J
        vals = {name: y[a:b].reshape(shape) for name, a, b, shape in self.parts}
        angles = vals.pop("angle").tolist()
        fronts = tuple(Front(fr.span, fr.end, fr.point, a)
                       for fr, a in zip(self.ev0.fronts, angles, strict=True))
        return replace(self.ev0, fronts=fronts, **vals)


class _LinearDrapeObjective:
    """The drape phase's objective and its gradient on a linearized model (``_Linear``)
    as functions of the step ``v`` (in move limits ``dg`` from ``x0``), where the drape
    kernel is built: ``_Drape.objective`` / ``objective_gradient`` of ``model.at(x)`` term
    by term, in the same order and the same arithmetic (the clearance rule by the kernel,
    as there), so the same values to the last bit and the same plans, without an
    evaluation object per point. What does not change with ``v`` is found once per
    model: where each term's outputs sit in the model's output vector, the masks, weights,
    fronts and lines. SLSQP asks for the value and then the gradient at one point; the
    outputs of the last point are kept. (Example 2: the subproblems' objective took
    ~190 us a value and ~200 us a gradient through ``model.at``.)"""

    def __init__(self, drape: _Drape, model: _Linear, cs: ConstraintSet, x0: FloatArray,
                 dg: float):
        self.d, self.model, self.cs, self.x0, self.dg = drape, model, cs, x0, dg
        s = self.s = drape.settings
        ev0 = model.ev0
        part = {name: (a, b) for name, a, b, _ in model.parts}
        m = self.m = ev0.points.shape[1]
        rows = np.flatnonzero(~ev0.replaced)
        k = (rows[:, None] * m + np.arange(m)[None, :]).ravel()
        #: [y index] of the kept spans' gaps and points (flat, x y z per sample), span by
        #: span: slices where every span is kept (the common case: views of y, not copies)
        self.gap_at = _as_slice(part["gap"][0] + k)
        self.pts_at = _as_slice((part["points"][0] + 3 * k[:, None]
                                 + np.arange(3)[None, :]).ravel())
        self.clearance = bool(s.w_clearance) and ev0.points.size > 0
        if self.clearance:
            self.fronts = np.ascontiguousarray(drape.clearance_fronts(), dtype=float)
            self.cap = drape._clearance_rows(ev0)[2]
        self.angle_sl = slice(*part["angle"])
        lay = ev0.layout
        n_e = len(lay.edge)
        self.comp_idx = part["H"][0] + np.flatnonzero(lay.edge & ~ev0.taut[:n_e])
        self.cross_sl = slice(*part["crossover_gap"])
        self.free = cs.free
        self.free_rows = np.ascontiguousarray(cs.free, dtype=np.int64)
        # the rows of y the gradient kernel writes: the kept gaps, their points, the
        # compressed spans' H (``linear_grad``)
        at = np.arange(model.y0.size, dtype=np.int64)
        self._rows = (np.ascontiguousarray(at[self.gap_at]),
                      np.ascontiguousarray(at[self.pts_at]),
                      np.ascontiguousarray(self.comp_idx, dtype=np.int64))
        self.w = np.where(cs.active, s.w_target, s.w_target_near)
        self.T_free = drape.T[cs.free]
        self.lines = (drape._front_lines(ev0, cs.free)
                      if s.w_front_alignment and ev0.fronts and not drape.is_2d else [])
        self.kernel = kernel_module()
        self._kept: tuple | None = None

    @staticmethod
    def applies(drape: _Drape, phase: str) -> bool:
        """Whether this replaces ``objective(model.at(x))``: the drape phase, the kernel
        built and a front to measure the clearance rule from."""
        return (phase == "drape" and kernel_module() is not None
                and len(drape.clearance_fronts()) > 0)

    def _point(self, v: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Positions ``(N, 3)`` [m], the model's outputs, the kept gaps and points at
        ``v``."""
        key = np.asarray(v, dtype=float).tobytes()
        if self._kept is not None and self._kept[0] == key:
            return self._kept[1]
        xx = self.x0 + self.dg * v
        P = self.cs.positions(xx)
        y = self.model.y0 + (np.asarray(xx, dtype=float) - self.model.x0) @ self.model.J
        out = (P, y, y[self.gap_at], y[self.pts_at].reshape(-1, 3))
        self._kept = (key, out)
        return out

    def value(self, v: FloatArray) -> float:
        """``_Drape.objective`` of the linearized model at ``v`` [-]."""
        s = self.s
        P, y, gap, pts = self._point(v)
        if FUSED_LINEAR_VALUE:  # the terms below in one kernel call, numpy's sums
            align = s.w_front_alignment * _line_distances(P, self.lines) if self.lines else 0.0
            fronts, cap, angles, comp, cross = self._kernel_inputs(y)
            return self.kernel.linear_value(
                (gap, pts, fronts, cap, angles, comp, P, self.free_rows, self.T_free, self.w,
                 cross),
                (s.w_penetration, s.w_clearance, float(self.m), s.c_dist_mold, s.L_tol,
                 SMOOTH_LENGTH, SMOOTH_ANGLE**2, SMOOTH_ANGLE, s.w_compression, align,
                 s.w_diag_sag, s.c_diag_sag),
                (self.clearance, bool(s.w_compression), bool(self.lines), not self.d.is_2d))
        f = s.w_penetration * float(self._hinges(gap, 0.0).sum())
        if self.clearance:  # (without samples the rule adds 0 to a sum that is >= 0)
            out = np.empty(len(gap))
            self.kernel.clearance_terms(pts, gap, self.fronts, self.cap, out,
                                        s.c_dist_mold, s.L_tol, SMOOTH_LENGTH)
            f += s.w_clearance * (float(out.sum()) / self.m)
        angles = y[self.angle_sl]
        f += float((np.sqrt(angles**2 + SMOOTH_ANGLE**2) - SMOOTH_ANGLE).sum())
        if s.w_compression:
            f += s.w_compression * float(np.maximum(-y[self.comp_idx], 0.0).sum())
        if self.lines:
            f += s.w_front_alignment * _line_distances(P, self.lines)
        r = P[self.free] - self.T_free
        f += float((self.w * np.sqrt(np.add.reduce(r * r, axis=1))).sum())  # norm's sum
        if not self.d.is_2d:
            cross = y[self.cross_sl]
            gaps = cross[np.isfinite(cross)]
            f += s.w_diag_sag * float(self._hinges(gaps, s.c_diag_sag).sum())
        return float(f)

    def _kernel_inputs(self, y: FloatArray) -> tuple[FloatArray, ...]:
        """What ``linear_value`` and ``linear_grad`` read of the model's outputs ``y`` besides
        the gaps and points: the clearance rule's fronts and caps, the front angles, the
        compressed spans' H, the crossover gaps (empty where a term is off)."""
        none, s = _NO_VALUES, self.s
        return (self.fronts if self.clearance else none[1],
                self.cap if self.clearance else none[0], y[self.angle_sl],
                y[self.comp_idx] if s.w_compression else none[0],
                none[0] if self.d.is_2d else y[self.cross_sl])

    def _hinges(self, x: FloatArray, shift: float, slope: bool = False) -> FloatArray:
        """``_hinge(shift - x, SMOOTH_LENGTH)`` (or ``_hinge_slope``) by the kernel: the
        same values, without numpy's temporaries."""
        out = np.empty(len(x))
        self.kernel.hinges(np.ascontiguousarray(x, dtype=float), out, shift, -1.0,
                           SMOOTH_LENGTH, slope)
        return out

    def grad(self, v: FloatArray) -> FloatArray:
        """The derivative of ``value`` by ``v`` ``(n,)``: ``objective_gradient`` pulled
        back through the model (``_Linear.pullback``), times ``dg``."""
        s = self.s
        P, y, gap, pts = self._point(v)
        if FUSED_LINEAR_VALUE:  # the derivatives below in one kernel call, then the same
            gP = np.zeros_like(P, dtype=float)
            for g, o, d in self.lines:
                self.d._cross_gradient(P, g, o, d, s.w_front_alignment, gP)
            gy = np.empty(self.model.y0.size)
            rows = self._rows
            fronts, cap, angles, comp, cross = self._kernel_inputs(y)
            self.kernel.linear_grad(
                (gap, pts, fronts, cap, angles, comp, cross, P, self.T_free, self.w, gy, gP),
                (rows[0], rows[1] if self.clearance else _NO_ROWS,
                 rows[2] if s.w_compression else _NO_ROWS, self.free_rows),
                (s.w_penetration, SMOOTH_LENGTH, s.c_dist_mold, s.L_tol, s.w_clearance,
                 float(self.m), SMOOTH_ANGLE**2, -s.w_compression, -s.w_diag_sag,
                 s.c_diag_sag, float(self.angle_sl.start), float(self.cross_sl.start)),
                (self.clearance, bool(s.w_compression), not self.d.is_2d))
            return self.dg * (self.model.J @ gy + self.cs.design(gP))
        gP = np.zeros_like(P, dtype=float)
        gy = np.zeros(self.model.y0.size)
        gi = self.gap_at
        gy[gi] -= s.w_penetration * self._hinges(gap, 0.0, slope=True)
        if self.clearance:
            h = np.empty(len(gap))
            dp = np.empty((len(gap), 3))
            self.kernel.clearance_slopes(pts, gap, self.fronts, self.cap, h, dp,
                                         s.c_dist_mold, s.L_tol, SMOOTH_LENGTH,
                                         s.w_clearance, float(self.m))
            gy[gi] -= h
            gy[self.pts_at] += dp.ravel()
        angles = y[self.angle_sl]
        if len(angles):
            gy[self.angle_sl] = angles / np.sqrt(angles**2 + SMOOTH_ANGLE**2)
        if s.w_compression:
            gy[self.comp_idx] = np.where(y[self.comp_idx] < 0.0, -s.w_compression, 0.0)
        for g, o, d in self.lines:
            self.d._cross_gradient(P, g, o, d, s.w_front_alignment, gP)
        r = P[self.free] - self.T_free
        nr = np.sqrt(np.add.reduce(r * r, axis=1))  # np.linalg.norm's arithmetic
        gP[self.free] += (self.w / np.where(nr > 0.0, nr, np.inf))[:, None] * r
        if not self.d.is_2d:
            cross = y[self.cross_sl]
            fin = np.isfinite(cross)
            gc = np.zeros(len(cross))
            gc[fin] = -s.w_diag_sag * self._hinges(cross[fin], s.c_diag_sag, slope=True)
            gy[self.cross_sl] = gc
        return self.dg * (self.model.J @ gy + self.cs.design(gP))


class _Drape:
    """One planning run."""

    def __init__(self, problem: Problem, targets: TargetSet, progress: Progress | None,
                 linear_radius: float = LINEAR_RADIUS):
        self.problem = problem
        self.linear_radius = linear_radius  #: first trust radius of a linearized step
        self.surface = problem.surface
        self.ply = problem.ply
        self.grid = problem.ply.grid
        self.is_2d = problem.surface.dim == 2
        self.axes: tuple[int, ...] = (0, 2) if self.is_2d else (0, 1, 2)
        self.targets = targets
        self.T = targets.points
        self.seed = choose_seed(problem, targets)
        self.start = start_positions(problem, targets, self.seed)
        self.model = PlyModel(problem.ply, problem.surface)
        self.settings: DrapeSettings = problem.settings
        self.progress = progress
        if self.is_2d:
            s2 = seed_2d(problem, targets)
            self.seed_point = s2.mold_point
            self.seed_u = s2.fabric_u
        else:
            self.seed_point = self.T[self.seed].copy()
            self.seed_u = 0.0
        self.alignment = [] if self.is_2d else list(self.grid.neighbours[self.seed])
        self.patch = None if self.is_2d or self.settings.seed_patch_radius <= 0.0 else \
            SeedPatch(self.seed, tuple(float(v) for v in self.seed_point),
                      self.settings.seed_patch_radius)
        self._cs: ConstraintSet | None = None  # the current iteration's constraints
        self._violated = ""  # the last step's most violated constraint, in words
        self._fronts: FloatArray | None = None  # and its contact fronts [m]
        #: the last ``_clearance_inputs``: (evaluation, fronts, its answer); the objective
        #: and its gradient at one point read the same evaluation
        self._clearance_kept: tuple | None = None
        self._rows_kept: tuple | None = None  #: the last ``_clearance_rows``, with its keys
        self._lines_kept: tuple | None = None  #: the last ``_front_lines``, with its keys

    # ------------------------------------------------------------------ objective

    def ply_point(self, ev: PlyEvaluation, u: float) -> FloatArray:
        """Point of a 2D strip at fabric coordinate ``u`` from gripper (1,1) [m]."""
        found = self._strip_span(ev, u)
        if found is None:
            return self.seed_point.copy()  # the seed is already in contact
        i, s = found
        return np.array([np.interp(s, ev.s[i], ev.points[i, :, k]) for k in range(3)])

    def _strip_span(self, ev: PlyEvaluation, u: float) -> tuple[int, float] | None:
        """The span of a 2D strip holding fabric coordinate ``u`` [m] from gripper (1,1)
        and ``u`` on its cable's own coordinate [m], or None where no span holds it (the
        point lies on the mold)."""
        pitch = self.grid.pitch_x
        cable = min(int(u // pitch), self.grid.nx - 2)
        s = u - cable * pitch
        for i in np.flatnonzero(ev.layout.cable == cable):
            if ev.s[i, 0] - 1e-12 <= s <= ev.s[i, -1] + 1e-12:
                return int(i), s
        return None

    def objective(self, P: FloatArray, ev: PlyEvaluation, phase: str) -> float:
        """Objective of ``phase`` at positions ``P`` with evaluation ``ev`` [-].

        Every |.| and max(., 0) of the terms is smoothed at its kink (``SMOOTH_*``,
        ``_hinge``): the optima sit at those kinks (a ply tangent at its fronts, a ply just
        touching the mold), where SLSQP's quasi-Newton model is wrong and it runs out of
        iterations.
        """
        s = self.settings
        f = s.w_penetration * float(_hinge(-ev.gap[~ev.replaced], SMOOTH_LENGTH).sum())
        if s.w_clearance:
            f += s.w_clearance * self.clearance_shortfall(ev)
        if not ev.converged:
            f += UNCONVERGED_PENALTY
        if phase == "seed":
            # seed distance in units of the initial move limit: a recovery that changes
            # the move limit must not change the weight of the seed term
            unit = self.problem.settings.move_limit
            if self.is_2d:
                gap = self.ply_point(ev, self.seed_u) - self.seed_point
                f += np.linalg.norm(gap) / unit
            else:
                f += np.linalg.norm(P[self.seed] - self.seed_point) / unit
                f += s.w_alignment * sum(self._line_distance(P, a) for a in self.alignment)
                if self.grid.cells:
                    shear = cell_shear(P, self.grid.cells)
                    f += s.w_shear * float(np.sum(np.sqrt(shear**2 + SMOOTH_SHEAR**2)))
        else:
            angles = np.array([fr.angle for fr in ev.fronts])
            f += float((np.sqrt(angles**2 + SMOOTH_ANGLE**2) - SMOOTH_ANGLE).sum())
            if s.w_compression:
                H = ev.H[: len(ev.layout.edge)][ev.layout.edge & ~ev.taut[: len(ev.layout.edge)]]
                f += s.w_compression * float(np.maximum(-H, 0.0).sum())
            cs = self._cs if self._cs is not None else self.constraints(P, ev_state(ev))
            free = cs.free
            if s.w_front_alignment and ev.fronts and not self.is_2d:
                f += s.w_front_alignment * self.front_alignment(P, ev, free)
            w = np.where(cs.active, s.w_target, s.w_target_near)
            f += float((w * np.linalg.norm(P[free] - self.T[free], axis=1)).sum())
            if not self.is_2d:
                gaps = ev.crossover_gap[np.isfinite(ev.crossover_gap)]
                f += s.w_diag_sag * float(_hinge(s.c_diag_sag - gaps, SMOOTH_LENGTH).sum())
        return float(f)

    def objective_gradient(self, P: FloatArray, ev: PlyEvaluation, phase: str
                           ) -> tuple[FloatArray, dict[str, FloatArray]]:
        """Derivatives of ``objective`` with respect to the positions ``P`` (``(N, 3)``,
        [1/m]) and to the evaluation's outputs it reads, each shaped like that field of
        ``ev``: "gap", "points", "s", "crossover_gap" [1/m], "H" [1/N], "angle" (one per
        front) [1/rad]. The contact state, the fronts' points and the structure (spans,
        taut flags, layout) count as fixed, as in ``_Linear``, whose outputs are linear in
        the design vector: the chain rule through them is the linearized objective's
        exact gradient (``_Drape._linear_step``). At a kink (the compression term's
        max(-H, 0), the clearance rule's min and max, a distance of zero) the derivative
        of the piece ``objective`` evaluates there is taken."""
        s = self.settings
        gP = np.zeros_like(P, dtype=float)
        g = {name: np.zeros(np.shape(getattr(ev, name)))
             for name in ("gap", "points", "s", "crossover_gap", "H")}
        g["angle"] = np.zeros(len(ev.fronts))
        keep = ~ev.replaced
        g["gap"][keep] -= s.w_penetration * _hinge_slope(-ev.gap[keep], SMOOTH_LENGTH)
        if s.w_clearance and ev.points.size:
            self._clearance_gradient(ev, s.w_clearance, g)
        if phase == "seed":
            unit = self.problem.settings.move_limit
            if self.is_2d:
                self._ply_point_gradient(ev, self.seed_u, self.seed_point, 1.0 / unit, g)
            else:
                r = P[self.seed] - self.seed_point
                nr = float(np.linalg.norm(r))
                if nr > 0.0:
                    gP[self.seed] += r / (nr * unit)
                for a in self.alignment:
                    self._cross_gradient(P, a, *self._alignment_line(a), s.w_alignment, gP)
                if self.grid.cells:
                    cos = np.clip(cell_cos_angle(P, self.grid.cells), -1.0, 1.0)
                    shear = np.arcsin(cos)
                    dshear = np.where(np.abs(cos) < 1.0, 1.0 / np.sqrt(
                        np.maximum(1.0 - cos * cos, 1e-300)), 0.0)
                    w = s.w_shear * shear / np.sqrt(shear**2 + SMOOTH_SHEAR**2) * dshear
                    dc = cell_cos_angle_gradient(P, self.grid.cells)  # (n_cells, 4, 3)
                    np.add.at(gP, np.asarray(self.grid.cells, dtype=np.intp),
                              w[:, None, None] * dc)
            return gP, g
        angles = np.array([fr.angle for fr in ev.fronts])
        if len(angles):
            g["angle"] = angles / np.sqrt(angles**2 + SMOOTH_ANGLE**2)
        if s.w_compression:
            n_e = len(ev.layout.edge)
            use = ev.layout.edge & ~ev.taut[:n_e]
            gH = g["H"][:n_e]
            gH[use] = np.where(ev.H[:n_e][use] < 0.0, -s.w_compression, 0.0)
        cs = self._cs if self._cs is not None else self.constraints(P, ev_state(ev))
        free = cs.free
        if s.w_front_alignment and ev.fronts and not self.is_2d:
            for gg, o, d in self._front_lines(ev, free):
                self._cross_gradient(P, gg, o, d, s.w_front_alignment, gP)
        w = np.where(cs.active, s.w_target, s.w_target_near)
        r = P[free] - self.T[free]
        nr = np.linalg.norm(r, axis=1)
        gP[free] += (w / np.where(nr > 0.0, nr, np.inf))[:, None] * r
        if not self.is_2d:
            fin = np.isfinite(ev.crossover_gap)
            g["crossover_gap"][fin] = -s.w_diag_sag * _hinge_slope(
                s.c_diag_sag - ev.crossover_gap[fin], SMOOTH_LENGTH)
        return gP, g

    @staticmethod
    def _cross_gradient(P: FloatArray, a: int, o: FloatArray, d: FloatArray, weight: float,
                        gP: FloatArray) -> None:
        """Adds to ``gP`` the derivative of weight * hypot(r x d, SMOOTH_LENGTH), r = P[a, :2]
        - o: the smoothed plan-view distance of gripper ``a`` to the line o + t d."""
        r = P[a, :2] - o
        c = r[0] * d[1] - r[1] * d[0]
        k = weight * c / math.hypot(c, SMOOTH_LENGTH)
        gP[a, 0] += k * d[1]
        gP[a, 1] -= k * d[0]

    def _clearance_gradient(self, ev: PlyEvaluation, weight: float,
                            g: dict[str, FloatArray]) -> None:
        """Adds weight x the derivative of ``clearance_shortfall`` to ``g["gap"]`` and
        ``g["points"]`` (the fronts fixed)."""
        s = self.settings
        m = ev.points.shape[1]
        kernel = self._clearance_kernel(ev)
        if kernel is not None:
            keep, pts, gap, fronts, cap = kernel
            h = np.empty(len(gap))
            dp = np.empty((len(gap), 3))
            kernel_module().clearance_slopes(pts, gap, fronts, cap, h, dp, s.c_dist_mold,
                                             s.L_tol, SMOOTH_LENGTH, weight, float(m))
            g["gap"][keep] -= h.reshape(-1, m)
            g["points"][keep] += dp.reshape(-1, m, 3)
            return
        keep, gap, diff, cap, d2 = self._clearance_inputs(ev)
        near = np.argmin(d2, axis=1)
        d = np.sqrt(d2[np.arange(len(gap)), near])
        raw = s.c_dist_mold * np.maximum(d - s.L_tol, 0.0)
        need = np.minimum(raw, cap)
        h = weight * _hinge_slope(need - gap, SMOOTH_LENGTH) / m
        slope = np.where((d > s.L_tol) & (raw < cap), s.c_dist_mold, 0.0)
        unit = diff[:, np.arange(len(gap)), near].T / np.where(d > 0.0, d, np.inf)[:, None]
        g["gap"][keep] -= h.reshape(-1, m)
        g["points"][keep] += ((h * slope)[:, None] * unit).reshape(-1, m, 3)

    def _ply_point_gradient(self, ev: PlyEvaluation, u: float, target: FloatArray,
                            weight: float, g: dict[str, FloatArray]) -> None:
        """Adds weight x the derivative of |ply_point(ev, u) - target| to ``g["points"]`` and
        ``g["s"]`` (the interpolation of ``ply_point``, the sample bracketing the fabric
        coordinate kept)."""
        found = self._strip_span(ev, u)
        if found is None:
            return
        i, sc = found
        si = ev.s[i]
        r = self.ply_point(ev, u) - target
        nr = float(np.linalg.norm(r))
        if nr == 0.0:
            return
        gv = weight * r / nr  # d/d(ply point)
        if sc <= si[0]:
            g["points"][i, 0] += gv
            return
        if sc >= si[-1]:
            g["points"][i, -1] += gv
            return
        j = int(np.clip(np.searchsorted(si, sc, side="right") - 1, 0, len(si) - 2))
        s0, s1 = si[j], si[j + 1]
        t = (sc - s0) / (s1 - s0)
        dp = ev.points[i, j + 1] - ev.points[i, j]
        g["points"][i, j] += (1.0 - t) * gv
        g["points"][i, j + 1] += t * gv
        slope = float(gv @ dp)
        g["s"][i, j] += slope * (sc - s1) / (s1 - s0) ** 2
        g["s"][i, j + 1] -= slope * (sc - s0) / (s1 - s0) ** 2

    def front_alignment(self, P: FloatArray, ev: PlyEvaluation, free: np.ndarray) -> float:
        """Sum over the edge spans from a contact front to a free gripper of the plan-view
        distance of the gripper to the line from the front to its target [m], smoothed
        at zero (``SMOOTH_LENGTH``)."""
        return _line_distances(P, self._front_lines(ev, free))

    def _front_lines(self, ev: PlyEvaluation, free: np.ndarray
                     ) -> list[tuple[int, FloatArray, FloatArray]]:
        """The lines of ``front_alignment``: per edge span from a contact front to a free
        gripper farther than L_tol in plan view from its target, the gripper, the front's
        plan-view point [m] and the unit direction from it to the target [-]. Kept for the
        last fronts (their spans, ends and point objects), ``free`` and settings: the
        linearized model's evaluations (``_Linear.at``) share them."""
        lay = ev.layout
        kept = self._lines_kept
        if (kept is not None and kept[0] is lay and kept[1] is free and kept[4] is self.settings
                and len(kept[2]) == len(ev.fronts)
                and all(a is fr.point and b == (fr.span, fr.end)
                        for (a, b), fr in zip(kept[2], ev.fronts, strict=True))):
            return kept[3]
        lines = []
        free_set = set(free.tolist())
        for fr in ev.fronts:
            g = int(lay.grip[fr.span, 1 - fr.end])
            if g < 0 or g not in free_set or not lay.edge[fr.span]:
                continue
            o = np.asarray(fr.point[:2])
            d = self.T[g, :2] - o
            n = float(np.linalg.norm(d))
            if n < self.settings.L_tol:
                continue
            lines.append((g, o, d / n))
        self._lines_kept = (lay, free, [(fr.point, (fr.span, fr.end)) for fr in ev.fronts],
                            lines, self.settings)
        return lines

    def clearance_shortfall(self, ev: PlyEvaluation) -> float:
        """Sum over the ply's samples of how far each lies below the height that rule (a)
        asks of it, min(c_dist,mold (d - L_tol), c_sat,mold) with d its distance to the
        nearest contact front [m], smoothed (``_hinge``), per sample of a span (see
        ``DrapeSettings.w_clearance``)."""
        if ev.points.size == 0:
            return 0.0
        s = self.settings
        kernel = self._clearance_kernel(ev)
        if kernel is not None:
            _, pts, gap, fronts, cap = kernel
            out = np.empty(len(gap))
            kernel_module().clearance_terms(pts, gap, fronts, cap, out, s.c_dist_mold,
                                            s.L_tol, SMOOTH_LENGTH)
            return float(out.sum()) / ev.points.shape[1]
        _, gap, _, cap, d2 = self._clearance_inputs(ev)
        d = np.sqrt(np.min(d2, axis=1))
        # within L_tol of a front the ply is free to lay down (it must, around the seed)
        need = np.minimum(s.c_dist_mold * np.maximum(d - s.L_tol, 0.0), cap)
        return float(_hinge(need - gap, SMOOTH_LENGTH).sum()) / ev.points.shape[1]

    def clearance_fronts(self) -> FloatArray:
        """The points the clearance rule measures from ``(fronts, 3)`` [m]: the iteration's
        contact fronts, the seed point before there is one."""
        return self._fronts if self._fronts is not None else self.seed_point[None]

    def _clearance_kernel(self, ev: PlyEvaluation
                          ) -> tuple[np.ndarray, FloatArray, FloatArray, FloatArray,
                                     FloatArray] | None:
        """What the compiled clearance rule (``_cdrape.clearance_terms`` / ``_slopes``, the
        arithmetic of the numpy code below, value for value) reads, or None without the
        kernel (or without a front): the spans not replaced (``keep``), their samples'
        points ``(samples, 3)`` and gaps [m], the fronts ``(fronts, 3)`` [m] (the seed
        point before the first contact) and the saturation heights [m]."""
        if kernel_module() is None:
            return None
        fronts = self.clearance_fronts()
        if len(fronts) == 0:
            return None
        keep, every, cap = self._clearance_rows(ev)
        pts = ev.points.reshape(-1, 3) if every else ev.points[keep].reshape(-1, 3)
        gap = ev.gap.ravel() if every else ev.gap[keep].ravel()
        return (keep, np.ascontiguousarray(pts, dtype=float),
                np.ascontiguousarray(gap, dtype=float),
                np.ascontiguousarray(fronts, dtype=float), cap)

    def _clearance_inputs(self, ev: PlyEvaluation
                          ) -> tuple[np.ndarray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """What ``clearance_shortfall`` and its derivative read, per sample of the spans not
        replaced (``keep``, by span): the gaps [m], the offsets from every contact front
        ``(3, samples, fronts)`` [m] (the seed point before the first contact), the
        saturation height of the sample's span [m] and the squared distances to the fronts
        ``(samples, fronts)`` [m^2]. Kept for the last evaluation (not to be changed)."""
        fronts = self.clearance_fronts()
        kept = self._clearance_kept
        if kept is not None and kept[0] is ev and kept[1] is fronts:
            return kept[2]
        keep, every, cap = self._clearance_rows(ev)
        pts = ev.points.reshape(-1, 3) if every else ev.points[keep].reshape(-1, 3)
        # coordinate first and contiguous: numpy broadcasts and sums over a last axis of 3
        # slowly (Example 2: these offsets were 7% of a plan); the same sums, in order
        diff = (np.ascontiguousarray(pts.T)[:, :, None]
                - np.ascontiguousarray(fronts.T)[:, None, :])
        sq = diff * diff
        out = (keep, ev.gap.ravel() if every else ev.gap[keep].ravel(), diff, cap,
               sq[0] + sq[1] + sq[2])
        self._clearance_kept = (ev, fronts, out)
        return out

    def _clearance_rows(self, ev: PlyEvaluation) -> tuple[np.ndarray, bool, FloatArray]:
        """The spans ``_clearance_inputs`` reads (not replaced), whether that is every span,
        and the saturation height of each of their samples [m]; kept for the last layout,
        replaced flags, sample count and settings (the linearized model's evaluations share
        them)."""
        m = ev.points.shape[1]
        kept = self._rows_kept
        if (kept is not None and kept[0] is ev.layout and kept[1] is ev.replaced
                and kept[2] == m and kept[4] is self.settings):
            return kept[3]
        s = self.settings
        keep = ~ev.replaced
        cap = np.full(int(np.sum(keep)), s.c_sat_mold)
        if s.c_sat_front is not None:
            lay = ev.layout
            cap[(lay.edge & lay.is_fixed.any(axis=1))[keep]] = min(s.c_sat_front, s.c_sat_mold)
        out = (keep, bool(np.all(keep)), np.repeat(cap, m))
        self._rows_kept = (ev.layout, ev.replaced, m, out, self.settings)
        return out

    def _line_distance(self, P: FloatArray, a: int) -> float:
        """Plan-view distance of alignment gripper ``a`` to the line from the seed point
        to its own target [m] (paper Sec. 4.1), smoothed at zero (``SMOOTH_LENGTH``)."""
        o, d = self._alignment_line(a)
        r = P[a, :2] - o
        return float(math.hypot(r[0] * d[1] - r[1] * d[0], SMOOTH_LENGTH))

    def _alignment_line(self, a: int) -> tuple[FloatArray, FloatArray]:
        """The line of alignment gripper ``a``: the seed point in plan view [m] and the
        unit direction from it to the gripper's target [-]."""
        o = self.seed_point[:2]
        d = self.T[a, :2] - o
        return o, d / max(np.linalg.norm(d), 1e-12)

    # ------------------------------------------------------------------ constraints

    def seed_descent(self, phase: str, state: ContactState) -> bool:
        """Whether the 3D seed gripper is on its prescribed descent this iteration
        (``DrapeSettings.seed_descent``)."""
        return (self.settings.seed_descent and not self.is_2d and phase == "seed"
                and not state.is_placed(self.seed))

    def approach(self, P: FloatArray, state: ContactState, phase: str = "drape"
                 ) -> tuple[FloatArray, frozenset[int]]:
        """The final approach (``DrapeSettings.approach_radius``): positions with every free
        gripper within the radius of its target moved onto the mold normal through the
        target and down it, by at most Delta G per coordinate and never below what
        constraint (a) asks, and the set of those grippers (held out of this iteration's
        optimization). A move that would stretch one of the gripper's spans beyond what
        constraint (c) allows is shortened (``_within_fabric``), except the seed's descent;
        with ``approach_leads`` only against spans to grippers that cannot follow (free
        neighbours follow by their constraint (c), and ``_followed`` cuts the move back
        after the step as far as they did not).
        In the 3D seed phase the seed gripper descends from wherever it is
        (``DrapeSettings.seed_descent``): on the straight line to its target, then, within
        the radius, as the others but with no floor: its own contact is the one wanted."""
        s = self.settings
        dist = np.linalg.norm(self.T - P, axis=1)
        descending = self.seed_descent(phase, state)
        landing = {g: self.landing_point(g, state) for g in range(self.grid.count)
                   if not state.is_placed(g) and not (descending and g == self.seed)}
        landing = {g: p for g, p in landing.items() if p is not None}
        near = [g for g in range(self.grid.count) if not state.is_placed(g)
                and ((s.approach_radius > 0.0 and dist[g] <= s.approach_radius)
                     or (descending and g == self.seed) or g in landing)]
        out = P.copy()
        if not near:
            return out, frozenset()
        aims = np.array([landing[g] if g in landing else self.slack_aim(g, state)
                         for g in near])
        normals = self.surface.normal(aims[:, :2])
        fronts = self.front_points(state)
        for g, n, aim in zip(near, normals, aims, strict=True):
            if dist[g] > s.approach_radius and g not in landing:
                # the seed descent, outside the approach radius: the straight line to the
                # target, which stays inside the target cone (b) the start lies in
                step = self.T[g] - P[g]
                big = float(np.max(np.abs(step)))
                out[g] = self.T[g] if big <= s.move_limit else P[g] + step * (s.move_limit / big)
                continue
            # onto the mold normal through the target, then down it: the gripper lands
            # face-on, and the ply leaves it along the mold (a slanted line can drag it in);
            # no lower than constraint (a) allows, so the fronts reach it before it lands
            h = max(float(np.dot(P[g] - aim, n)), 0.0)
            near_front = fronts[np.argmin(np.linalg.norm(fronts - P[g], axis=1))]
            if g == self.seed and not self.is_2d:
                near_front = self.seed_point  # as in ``constraints``: the seed's own contact
            d_con = float(np.linalg.norm(near_front - P[g]))
            keep = s.keep_height_near_target and not self.reached(g, state)
            floor = min(s.c_dist_mold * d_con, s.c_sat_mold) if keep else 0.0
            goal = aim + n * min(h, max(h - s.move_limit, floor))
            step = goal - P[g]
            big = float(np.max(np.abs(step)))
            out[g] = goal if big <= s.move_limit else P[g] + step * (s.move_limit / big)
            if keep:
                # (a) as it is checked, vertically at the new position, which may lie off the
                # normal line (a clipped step) or farther from the front: lift to it (a
                # contraction, c_dist,mold < 1; a few passes reach round-off)
                for _ in range(6):
                    need = min(s.c_dist_mold * float(np.linalg.norm(out[g] - near_front)),
                               s.c_sat_mold)
                    lift = float(self.surface.height(out[g : g + 1, :2])[0]) + need - out[g, 2]
                    if lift <= 0.0:
                        break
                    out[g, 2] = min(out[g, 2] + lift, P[g, 2] + s.move_limit)
        # the moves one after the other, each against where its neighbours are at that
        # point (a neighbour's goal may yet be cut back), none lengthening a span that is
        # already too long at the start: checked against the neighbours' tentative goals,
        # the held (1,2) of the gentle 3x2 kit stretched its edge to the held (2,2) 0.2 mm
        # beyond the fabric over six iterations
        tentative = out.copy()
        movers = [g for g in near if not (descending and g == self.seed)]
        out[movers] = P[movers]
        # the seed's descent leads: its neighbours are design variables, and their
        # constraint (c) to the seed's new position makes them follow; with
        # ``approach_leads`` so does every move here, against its free neighbours
        follow = frozenset(g for g in range(self.grid.count) if not state.is_placed(g)
                           and g not in near) if s.approach_leads else frozenset()
        for g in movers:
            out[g] = self._within_fabric(g, P[g], tentative[g], out, state, start=P,
                                         follow=follow)
        return out, frozenset(near)

    def reached_point(self, g: int, state: ContactState) -> tuple[float, float, float] | None:
        """The mold point where the contact has reached gripper ``g``'s own point of the
        ply (an interval on one of its edge cables ending within ``REACHED_FABRIC`` of its
        fabric end), or None (also when ``land_when_reached`` is off). The ply under the
        gripper then lies on the mold: constraint (a)'s floor, which exists to let the front
        arrive first, has done its work, and contact around the gripper is one segment
        with it (``patches``)."""
        reach = self._reach(g, state)
        return None if reach is None else reach[0]

    def _reach(self, g: int, state: ContactState
               ) -> tuple[tuple[float, float, float], float] | None:
        """``reached_point`` and the fabric left between it and the gripper [m]."""
        if not self.settings.land_when_reached or self.is_2d:
            return None
        for iv in state.intervals:
            c = self.model.cables[iv.cable]
            if c.kind != "edge":
                continue
            if c.a == g and iv.s0 <= REACHED_FABRIC:
                return iv.p0, iv.s0
            if c.b == g and iv.s1 >= c.length - REACHED_FABRIC:
                length = state.frozen_length(iv.cable) or c.length
                return iv.p1, max(length - iv.s1, 0.0)
        return None

    def landing_point(self, g: int, state: ContactState) -> FloatArray | None:
        """Where a gripper the contact has reached lands [m] (``reached_point``; None when
        it has not been reached or ``land_on_fabric`` is off): its target when the fabric
        left between the laid ply and the gripper (at most ``REACHED_FABRIC``) reaches it,
        else the mold point that far from the laid end towards the target. The ply is laid
        up to the gripper's own point: where the laying put it is where the gripper must
        put it down (a target the fabric cannot reach would stretch the ply; Example 2 and
        the dome hovered so, 2-8 mm off, for tens of iterations)."""
        reach = self._reach(g, state) if self.settings.land_on_fabric else None
        if reach is None:
            return None
        q, r = np.asarray(reach[0], dtype=float), reach[1]
        d = self.T[g] - q
        n = float(np.linalg.norm(d))
        if n <= r:
            return self.T[g].copy()
        p = q + d * (r / n)
        p[2] = float(self.surface.height(p[None, :2])[0])
        return p

    def slack_aim(self, g: int, state: ContactState) -> FloatArray:
        """Where gripper ``g`` lands on its final approach [m]: its target, or, where a
        whole edge span from it to a placed gripper (no contact on it yet) has less fabric
        than the mold section under the span is long, the mold point nearest the target at
        which every such span has that much fabric, at most
        ``DrapeSettings.landing_slack_shift`` from the target in plan view (then as far as
        that goes).

        An edge cable hangs in the vertical plane through its ends; with less fabric than
        the mold curve in that plane it lands taut over the mold and bridges. Example 2's
        (3,2) landed on its target 149.9 mm from the placed (2,2), whose 150 mm edge
        spans a 150.7 mm section there: a 5.1 mm bridge (the paper's Fig. 18 shows 3 mm
        at that gripper). Spans to a contact front are left alone: the laid fabric moves
        the front every iteration, and so would the aim (on Example 1 (1,2) aimed 0.9 mm
        off its target while 7 mm away, then hovered 0.45 mm above the mold, wedged)."""
        cap = self.settings.landing_slack_shift
        target = self.T[g]
        if cap <= 0.0 or self.is_2d:
            return target.copy()
        lay = self.model.layout(state)
        ends, fabric = [], []
        for i in np.flatnonzero(lay.edge):
            for e in (0, 1):
                o = 1 - e
                if (lay.grip[i, e] == g and not lay.is_fixed[i, e] and lay.is_fixed[i, o]
                        and lay.grip[i, o] >= 0):
                    ends.append(lay.fixed[i, o])
                    fabric.append(self._span_fabric(lay, i) - LANDING_SLACK)
        if not ends:
            return target.copy()
        E, F = np.array(ends), np.array(fabric)
        xy = target[:2].copy()
        for _ in range(LANDING_ROUNDS):
            excess = self._section_lengths(xy, E) - F
            worst = int(np.argmax(excess))
            if excess[worst] <= LANDING_SLACK * 0.1:
                break
            # towards that end, by the excess (the section grows about as fast as the
            # plan-view distance there, more steeply on a slope: several rounds)
            d = E[worst, :2] - xy
            xy = xy + d / max(float(np.linalg.norm(d)), 1e-12) * excess[worst]
        shift = xy - target[:2]
        n = float(np.linalg.norm(shift))
        if n > cap:
            xy = target[:2] + shift * (cap / n)
        return np.array([xy[0], xy[1], float(self.surface.height(xy[None, :])[0])])

    def _span_fabric(self, lay: Layout, i: int) -> float:
        """Fabric length of span ``i`` of layout ``lay`` [m] (an open end: the cable's
        unsheared length)."""
        s1 = lay.s1[i] if np.isfinite(lay.s1[i]) else self.model.cables[lay.cable[i]].length
        return float(s1 - lay.s0[i])

    def _section_lengths(self, xy: FloatArray, ends: FloatArray) -> FloatArray:
        """Length [m] of the mold curve in the vertical plane from plan point ``xy`` to
        each of ``ends`` (k, 3), sampled every millimetre or so."""
        t = np.linspace(0.0, 1.0, SECTION_SAMPLES)[None, :, None]
        pts = xy[None, None, :] + t * (ends[:, None, :2] - xy[None, None, :])
        z = self.surface.height(pts.reshape(-1, 2)).reshape(len(ends), -1)
        curve = np.concatenate([pts, z[..., None]], axis=2)
        return np.sum(np.linalg.norm(np.diff(curve, axis=1), axis=2), axis=1)

    def reached(self, g: int, state: ContactState) -> bool:
        """Whether the contact has reached gripper ``g`` (``reached_point``)."""
        return self.reached_point(g, state) is not None

    def patches(self, state: ContactState) -> tuple[SeedPatch, ...]:
        """The seed patch and one patch (same radius) around every unplaced gripper the
        contact has reached, for the segment count (``SeedPatch``)."""
        out = [] if self.patch is None else [self.patch]
        for g in range(self.grid.count):
            if g == self.seed or state.is_placed(g):
                continue
            p = self.reached_point(g, state)
            if p is not None:
                out.append(SeedPatch(g, p, self.settings.seed_patch_radius))
        return tuple(out)

    def _within_fabric(self, g: int, p0: FloatArray, p1: FloatArray, P: FloatArray,
                       state: ContactState, start: FloatArray | None = None,
                       follow: frozenset[int] = frozenset(), tol: float = 0.0) -> FloatArray:
        """The farthest of ``p1`` and points back towards ``p0`` (halving the move) at which
        no edge span of gripper ``g`` is longer than constraint (c) allows: c_max,seg times
        its fabric, the fabric itself within L_tol of the target (an inextensible ply
        cannot follow a prescribed move that would stretch it); the other ends of its
        spans at ``P`` [m]. A span already longer than that with both ends at ``start``
        (the iteration's start positions; default ``P``) may stay as long, no longer.
        Spans to the grippers in ``follow`` are not checked: those are design variables,
        which their own constraint (c) to ``g``'s new position makes follow. ``tol`` [m]:
        how much longer than that a span may be (round-off of a solved step)."""
        fit = self._span_room(g, p0, P, state, start, follow, tol)
        if fit is None:
            return p1
        excess, allowed = fit
        for f in (1.0, 0.5, 0.25, 0.125, 0.0625):
            p = p0 + f * (p1 - p0)
            if np.all(excess(p) <= allowed):
                return p
        return p0.copy()

    def _span_room(self, g: int, p0: FloatArray, P: FloatArray, state: ContactState,
                   start: FloatArray | None, follow: frozenset[int], tol: float
                   ) -> tuple[Callable[[FloatArray], FloatArray], FloatArray] | None:
        """What ``_within_fabric`` tests for gripper ``g`` (start ``p0``): the excess of each
        of its edge spans over constraint (c)'s bound as a function of its position, the
        other ends at ``P`` [m], and the excess each may keep [m]; None without spans."""
        lay = self.model.layout(state)
        spans = [(i, e) for i in np.flatnonzero(lay.edge) for e in (0, 1)
                 if lay.grip[i, e] == g and not lay.is_fixed[i, e]
                 and (lay.is_fixed[i, 1 - e] or int(lay.grip[i, 1 - e]) not in follow)]
        if not spans:
            return None
        ends = np.empty((len(spans), 3))
        ends0 = np.empty((len(spans), 3))
        fabric = np.empty(len(spans))
        base = P if start is None else start
        for k, (i, e) in enumerate(spans):
            o = 1 - e
            ends[k] = lay.fixed[i, o] if lay.is_fixed[i, o] else P[lay.grip[i, o]]
            ends0[k] = lay.fixed[i, o] if lay.is_fixed[i, o] else base[lay.grip[i, o]]
            fabric[k] = self._span_fabric(lay, i)

        # constraint (c)'s bound: relaxed to the fabric within L_tol of the target
        relaxed = np.linalg.norm(p0 - self.T[g]) <= self.settings.L_tol
        fabric = fabric * (1.0 if relaxed else self.settings.c_max_seg)

        def excess(p: FloatArray) -> FloatArray:
            return np.linalg.norm(ends - p, axis=1) - fabric

        # a span already too long at the start may stay as long
        allowed = (np.maximum(np.linalg.norm(ends0 - p0, axis=1) - fabric, 0.0)
                   + max(tol, 1e-12))
        return excess, allowed

    def constraints(self, P: FloatArray, state: ContactState,
                    held: frozenset[int] = frozenset(),
                    start: FloatArray | None = None) -> ConstraintSet:
        """Constraints (a)-(d) of the grippers neither placed nor ``held`` (final
        approach); held grippers are fixed ends of their segments. What is relaxed near a
        target is decided at the iteration's ``start`` positions (default ``P``), before
        the held grippers' moves, as the paper's constraints are."""
        s = self.settings
        free = np.array([g for g in range(self.grid.count)
                         if not state.is_placed(g) and g not in held], dtype=int)
        fronts = self.front_points(state)
        d = np.linalg.norm(P[free, None, :] - fronts[None, :, :], axis=2)
        near = fronts[np.argmin(d, axis=1)]
        if not self.is_2d:
            # the seed gripper's own contact is the one wanted: it keeps its distance to
            # its target (the seed point), not to a front its own sag may have made
            near[free == self.seed] = self.seed_point
        active = np.linalg.norm(P[free] - self.T[free], axis=1) > s.L_tol
        lay = self.model.layout(state)
        segs: list[EdgeSegment] = []
        near_target = np.linalg.norm((P if start is None else start) - self.T, axis=1) \
            <= s.L_tol
        for i in np.flatnonzero(lay.edge):
            ga, gb = lay.grip[i]
            fa, fb = lay.is_fixed[i]
            ends = [(ga, fa, 0), (gb, fb, 1)]
            movable = [(g, e) for g, fx, e in ends if not fx and g >= 0 and g not in held]
            if not movable:
                continue
            a, ea = movable[0]
            if len(movable) == 2:
                b, point = movable[1][0], np.zeros(3)
            else:
                other = 1 - ea
                b = -1
                g_other = int(lay.grip[i, other])
                point = P[g_other] if g_other in held else lay.fixed[i, other]
            length = self._span_fabric(lay, i)
            held_near = b < 0 and int(lay.grip[i, 1 - ea]) in held \
                and near_target[int(lay.grip[i, 1 - ea])]
            relaxed = bool(length < s.L_tol or near_target[a] or (b >= 0 and near_target[b])
                           or held_near)
            to_front = b < 0 and int(lay.grip[i, 1 - ea]) < 0
            segs.append(EdgeSegment(a=int(a), b=int(b), point=np.asarray(point, dtype=float),
                                    length=length, relaxed=relaxed,
                                    c_min=s.c_min_front if to_front else s.c_min_seg))
        return ConstraintSet(surface=self.surface, free=free, axes=self.axes, base=P.copy(),
                             targets=self.T, near_front=near, active=active,
                             segments=tuple(segs), settings=s)

    def front_points(self, state: ContactState) -> FloatArray:
        """Contact fronts of a state ``(n, 3)`` [m]; before contact the seed point."""
        pts = [np.asarray(p) for p in state.placed_at]
        for iv in state.intervals:
            pts += [np.asarray(iv.p0), np.asarray(iv.p1)]
        return np.array(pts) if pts else self.seed_point[None, :].copy()

    # ------------------------------------------------------------------ iterations

    def _waypoint(self, k: int, phase: str, P: FloatArray, state: ContactState,
                  ev: PlyEvaluation, segments: int, objective: float) -> Waypoint:
        return Waypoint(k=k, phase=phase, positions=P.copy(), placed=tuple(sorted(state.placed)),
                        contact_segments=segments, objective=objective,
                        fronts=len(ev.fronts), front_angle_sum=ev.front_angle_sum,
                        penetration=ev.max_penetration, max_tilt=ev.max_tilt, state=state)

    def _step(self, P: FloatArray, state: ContactState, phase: str
              ) -> tuple[FloatArray, Any, float, float, float]:
        before = P
        P, held = self.approach(P, state, phase)
        cs = self.constraints(P, state, held, start=before)
        self._cs = cs
        self._fronts = self.front_points(state)
        obj = _Objective(self, cs, state, phase)
        x0 = cs.x0()
        self._violated = ""
        if len(x0) == 0:  # every free gripper on its final approach
            return P, _NoOptimization(), obj.value(x0), 0.0, 0.0
        dg = self.settings.move_limit
        # SLSQP works on the step in units of the move limit, u = (x - x0) / dG in [-1, 1],
        # with constraints in units of dG: every quantity it sees is O(1)
        n = len(x0)

        def to_x(u: FloatArray) -> FloatArray:
            return x0 + dg * u

        linear = self.settings.step_method == "linearized"  # "auto": see plan_drape
        res = self._linear_step(cs, obj, x0) if linear else None
        if res is None:
            res = slsqp.minimize(lambda u: obj.value(to_x(u)), np.zeros(n),
                                 jac=lambda u: obj.grad(to_x(u)) * dg,
                                 bounds=[(-1.0, 1.0)] * n,
                                 constraints=_scaled_constraints(cs, x0, dg),
                                 options={"maxiter": SLSQP_ITERATIONS, "ftol": SLSQP_FTOL})
        u = np.clip(res.x, -1.0, 1.0)
        viol = cs.violation(to_x(u))
        if viol > FEASIBILITY_TOL:
            # SLSQP stopped short of feasibility (iteration limit, incompatible local
            # constraints): project its point onto the constraints, nearest in the step, a
            # problem of the cheap constraints alone (no ply evaluation)
            v = _project(cs, x0, u, dg, np.zeros(len(cs.scale)))
            viol_v = cs.violation(to_x(v))
            if viol_v < viol:
                u, viol = v, viol_v
        if viol > FEASIBILITY_TOL and self.settings.elastic_steps:
            # still infeasible (the iteration's own start may be: a contact commit
            # shortens a front span's fabric): never trade a violation away for a new one.
            # Project onto the elastic set, each constraint relaxed to its value at the
            # start where that violates it, which the start itself satisfies: what held
            # at the start holds after the step, nothing violated gets worse (the gentle
            # 3x2 kit's waypoint 31 broke the cone and (c) between free grippers, which
            # its start met, to ease front spans the commit had made too short)
            near = _nearest_elastic(cs, x0, to_x(u), dg)
            if near is not None:
                u, viol = (near - x0) / dg, cs.violation(near)
            else:
                u, viol = np.zeros(n), cs.violation(x0)
        res.x = to_x(u)
        x = res.x
        viol0 = cs.violation(x0)
        if viol > max(FEASIBILITY_TOL, viol0):
            x, viol = x0, viol0  # SLSQP made things worse: stay (flagged by the caller)
        # the step limits shorten the whole move, the held grippers' prescribed moves with
        # the optimized ones: what the optimizer made feasible stays so (constraint (c) is
        # convex in the positions of a pair)
        out = self._limit_penetration(state, before, cs.positions(x))
        x = cs.design(out)
        led = self._followed(before, out, state, held, phase)
        if led is not out:
            # a lead cut back: its spans' constraints are those of where it now is (the
            # objective stays the optimizer's, taken with the lead where it was)
            cs = self.constraints(led, state, held, start=before)
            return led, res, obj.value(x), self._violation(cs, cs.design(led)), viol0
        return out, res, obj.value(x), self._violation(cs, x), viol0

    def _violation(self, cs: ConstraintSet, x: FloatArray) -> float:
        """``cs.violation(x)`` [m or m^2]; when above ``FEASIBILITY_TOL``, what is violated
        is kept in words for a "no-feasible-step" recovery's message (``_violated``)."""
        viol = cs.violation(x)
        if viol > FEASIBILITY_TOL:
            self._violated = cs.worst_violation(x, self.grid.ids)
        return viol

    def _followed(self, before: FloatArray, out: FloatArray, state: ContactState,
                  held: frozenset[int], phase: str) -> FloatArray:
        """``out`` with each final-approach move that led its free neighbours
        (``approach_leads``) cut back as far as they followed: where a neighbour's step
        ended short of its constraint (c) to the lead's new position (its other
        constraints, or the elastic set keeping a violation its start had), the lead's
        move is shortened to fit its spans at their new ends (``_within_fabric``, within
        ``FEASIBILITY_TOL``), so no waypoint stretches the ply (the gentle 3x2 kit's
        (3,1)-(3,2) edge 1.7 mm longer than its fabric otherwise). ``out`` itself when
        nothing is cut."""
        if not self.settings.approach_leads or not held:
            return out
        seed = self.seed if self.seed_descent(phase, state) else None
        leads = sorted(held - {seed})
        led = out
        for g in leads:
            p = self._within_fabric(g, before[g], out[g], led, state, start=before,
                                    tol=FEASIBILITY_TOL)
            if not np.array_equal(p, out[g]):
                if led is out:
                    led = out.copy()
                led[g] = p
        if led is out or self._leads_fit(leads, before, led, state):
            return led
        # a lead between a neighbour that did not follow and one that did, which no place
        # on its way fits (``_within_fabric`` then leaves it at its start, where the span
        # to the one that followed is too long: the gentle 3x2 kit's g2_2 - g3_2 2.2 um
        # over its fabric): the whole move shortened instead. Along it every span's
        # length is convex and the start meets its start value, so some fraction fits.
        for frac in (0.5, 0.25, 0.125, 0.0625):
            cand = self._shortened(before, out, frac)
            if self._leads_fit(leads, before, cand, state):
                return cand
        return before.copy()

    def _leads_fit(self, leads: list[int], before: FloatArray, P: FloatArray,
                   state: ContactState) -> bool:
        """Whether every lead's spans at positions ``P`` [m] are within what
        ``_within_fabric`` allows them (from the iteration's start ``before``)."""
        for g in leads:
            fit = self._span_room(g, before[g], P, state, before, frozenset(),
                                  FEASIBILITY_TOL)
            if fit is not None and not np.all(fit[0](P[g]) <= fit[1]):
                return False
        return True

    def _linear_step(self, cs: ConstraintSet, obj: _Objective, x0: FloatArray
                     ) -> slsqp.Result | None:
        """The iteration's step by a trust region on the linearized ply model.

        At the current point the gradient's batch (``_Objective.grad``) gives the model's
        outputs to first order (``_Linear``); SLSQP minimises the objective of that
        linearization, with the exact constraints, within the trust region (no ply
        evaluation); one ply evaluation at its point decides: kept if it achieves at least
        ``LINEAR_ACCEPT`` of the predicted decrease (or, from an infeasible point, reduces
        the violation), else the region shrinks. Returns SLSQP's result shape with ``x``
        in units of the move limit from ``x0`` (``nit`` the rounds, ``nfev`` the single
        evaluations, as SLSQP counts them; each linearization is a batch besides), or
        None when the first linearization is not possible (a copy unconverged or of
        another structure: the caller then runs SLSQP on the model itself).

        SLSQP on the model itself spends most of its evaluations in line searches: on
        Example 1, 2,891 of 4,922 single evaluations in 269 of 1,259 iterations whose line
        search took 8-11 steps (the Maratos effect at iterates on the boundary of several
        taut span constraints, and steps into the steep penetration penalty)."""
        dg = self.settings.move_limit
        n = len(x0)
        u = np.zeros(n)
        f = obj.value(x0)
        viol = cs.violation(x0)
        radius = self.linear_radius  # [move limits]
        nfev, rounds, lin = 1, 0, None
        limit = self.settings.linear_rounds
        message = f"trust region limit of {limit} rounds reached"
        cons = _scaled_constraints(cs, x0, dg)
        for rounds in range(1, limit + 1):
            x = x0 + dg * u
            if lin is None and rounds > 1 and not obj.ev.converged:
                # a point kept for its lower violation with its balance unconverged: no
                # linearization there (``_Linear.of``), so no gradient batch for it either
                # (Example 2: 8 such batches, every copy left to the nested solve)
                message = "the model cannot be linearized here"
                break
            if lin is None:
                obj.evaluate_batch(x)
                lin = _Linear.of(x, obj.ev, obj.batch, obj.steps)
                if lin is None:
                    if rounds == 1:
                        return None
                    message = "the model cannot be linearized here"
                    break
            model = lin
            if _LinearDrapeObjective.applies(self, obj.phase):
                fused = _LinearDrapeObjective(self, model, cs, x0, dg)
                flin, glin = fused.value, fused.grad
            else:
                kept: list = [None, None, None]  # the last point: v's bytes, P, outputs

                def point(v: FloatArray, model: _Linear = model, kept: list = kept) -> tuple:
                    """Positions and linearized outputs at ``v`` (SLSQP asks for the
                    objective and then its gradient at the same point)."""
                    key = np.asarray(v, dtype=float).tobytes()
                    if kept[0] != key:
                        xx = x0 + dg * v
                        kept[:] = [key, cs.positions(xx), model.at(xx)]
                    return kept[1], kept[2]

                # this round's point and model bound (a later round redefines them)
                def flin(v: FloatArray, point=point) -> float:
                    return self.objective(*point(v), obj.phase)

                def glin(v: FloatArray, model: _Linear = model, point=point) -> FloatArray:
                    gP, g = self.objective_gradient(*point(v), obj.phase)
                    return dg * (model.pullback(g) + cs.design(gP))

            lo, hi = np.maximum(-1.0, u - radius), np.minimum(1.0, u + radius)
            r = slsqp.minimize(flin, u, jac=glin, bounds=list(zip(lo, hi, strict=True)),
                               constraints=cons,
                               options={"maxiter": 100, "ftol": LINEAR_SUBPROBLEM_FTOL})
            v = np.clip(r.x, lo, hi)
            step = float(np.max(np.abs(v - u), initial=0.0))
            pred = f - flin(v)
            if step * dg < LINEAR_MIN_STEP or (viol <= FEASIBILITY_TOL
                                               and pred < LINEAR_FTOL * max(1.0, abs(f))):
                message = "no further decrease predicted"
                break
            xv = x0 + dg * v
            fv = obj.value(xv)
            nfev += 1
            viol_v = cs.violation(xv)
            if viol > FEASIBILITY_TOL:
                good = viol_v < viol
            else:
                good = viol_v <= FEASIBILITY_TOL and f - fv >= LINEAR_ACCEPT * pred
            if good:
                if pred > 0 and f - fv >= 0.75 * pred and step >= 0.9 * radius:
                    radius = min(2.0 * radius, 2.0)
                u, f, viol, lin = v, fv, viol_v, None
            else:
                radius = 0.25 * step
        return slsqp.Result(x=u, success=True, message=message, nit=rounds, nfev=nfev)

    def _limit_penetration(self, state: ContactState, P0: FloatArray, P1: FloatArray
                           ) -> FloatArray:
        """Shorten the move ``P0`` -> ``P1`` until the ply penetrates the mold by at most
        ``PENETRATION_STEP_LIMIT`` (the penalty Phi alone lets SLSQP cut through)."""
        limit = min(PENETRATION_STEP_LIMIT, self.problem.quality.max_penetration)
        P, frac = P1, 1.0
        for _ in range(6):
            ev = self.model.evaluate(P, state)
            if ev.max_penetration <= limit or np.array_equal(P, P0):
                return P
            frac *= 0.5
            P = self._shortened(P0, P1, frac)
        return P

    def _shortened(self, P0: FloatArray, P1: FloatArray, frac: float) -> FloatArray:
        """The move ``P0`` -> ``P1`` shortened to ``frac`` of it, kept in the elastic set of
        the iteration's constraints (``_nearest_elastic``): the lower bound of (c) is not
        convex, so a point on the way between two that meet it may not (Example 1,
        waypoint 12: 0.04 mm inside c_min,seg after a move cut to 1/8)."""
        P = P0 + frac * (P1 - P0)
        cs = self._cs
        if cs is None or not self.settings.elastic_steps or len(cs.free) == 0:
            return P
        x0 = cs.x0()
        x = cs.design(P)
        radius = float(np.max(np.abs(x - x0), initial=0.0))
        if radius <= 0.0:
            return P
        near = _nearest_elastic(cs, x0, x, radius)
        if near is None:
            return P
        return cs.placed(P, near)

    def _settle_step(self, P0: FloatArray, P1: FloatArray, state: ContactState
                     ) -> tuple[FloatArray, CommitResult, PlyEvaluation]:
        """The move ``P0`` -> ``P1`` with its contact committed (``_settle``) so that the
        committed ply penetrates the mold by at most ``PENETRATION_STEP_LIMIT``. A commit
        may leave a short sub-cable that buckles into the mold (Example 2, iteration 59: a
        21 mm diagonal span from its front to gripper (2,2) at -5 N leaving the front 48
        deg down, 2.5 mm deep, where the uncommitted ply did not penetrate): more commit
        rounds first (that fabric touches the mold and stays: one more round laid it
        there), then the move shortened by halving, as ``_limit_penetration`` does. When
        neither helps the whole move stands (the penetration is then the commit's,
        whatever the step). Returns the positions, commit and evaluation.

        The committed ply must also be an equilibrium (``converged``): a commit changes
        the spans (new fronts, shorter sub-cables), and the moment balance of the new
        state may have no solution at positions where the old one had (a span at the
        switch between buckling branches, ``beam.solve_length``). Kept, that iterate
        cannot be linearized and the next step ran SLSQP on the model itself through the
        non-converged region (Example 1: three such steps of 60 iterations, 2,363
        evaluations and 30 of a 53 s plan); a shorter move whose commit converges is
        taken instead, by the same halvings."""
        limit = min(PENETRATION_STEP_LIMIT, self.problem.quality.max_penetration)
        full = (P1, *self._settle_deep(P1, state, limit))

        def good(ev: PlyEvaluation) -> bool:
            return ev.max_penetration <= limit and ev.converged

        if good(full[2]) or np.array_equal(P1, P0):
            return full
        frac = 1.0
        for _ in range(5):
            frac *= 0.5
            P = self._shortened(P0, P1, frac)
            commit, ev = self._settle_deep(P, state, limit)
            if good(ev):
                return P, commit, ev
        return full

    def _settle_deep(self, P: FloatArray, state: ContactState, limit: float
                     ) -> tuple[CommitResult, PlyEvaluation]:
        """``_settle``, then up to ``SETTLE_ROUNDS`` more rounds while the committed ply
        penetrates deeper than ``limit`` [m]."""
        commit, ev = self._settle(P, state, self.model.evaluate(P, state))
        for _ in range(SETTLE_ROUNDS):
            if ev.max_penetration <= limit:
                break
            more, ev_more = self._settle(P, commit.state, ev)
            if more.state == commit.state:
                break
            placed = commit.newly_placed + tuple(g for g in more.newly_placed
                                                 if g not in commit.newly_placed)
            commit, ev = replace(more, newly_placed=placed), ev_more
        return commit, ev

    def _settle(self, P: FloatArray, state: ContactState, ev: PlyEvaluation
                ) -> tuple[CommitResult, PlyEvaluation]:
        """Commit the contact of ``ev`` (the ply at ``P`` with ``state``) until the ply
        comes to rest or ``SETTLE_ROUNDS`` are used: a committed interval pins the span
        next to it, which may then sag onto the mold too (that fabric touches and stays,
        paper Fig. 8). Returns the last commit, whose ``newly_placed`` gathers every
        round, and the evaluation of its state at ``P``."""
        s = self.settings
        placed: list[int] = []
        for _ in range(SETTLE_ROUNDS):
            commit = commit_contact(self.model, state, ev, con_tol=s.con_tol,
                                    grp_tol=s.grp_tol, patch=self.patches(state))
            placed += [g for g in commit.newly_placed if g not in placed]
            if commit.state == state:
                break
            state = commit.state
            ev = self.model.evaluate(P, state)
        # the count with the patches of the committed state: a gripper the contact reached
        # in this very commit joins what lies around it
        segments = contact_segments(self.model, commit.state, ev, self.patches(commit.state),
                                    join_fabric=s.con_tol,
                                    crossover_radius=s.crossover_patch_radius)
        return replace(commit, newly_placed=tuple(placed), segments=segments), ev

    def run(self, t0: float) -> DrapePlan:
        s = self.settings
        state = ContactState()
        P = self.start.copy()
        ev = self.model.evaluate(P, state)
        phase = "seed"
        waypoints = [self._waypoint(0, "start", P, state, ev, 0, self.objective(P, ev, phase))]
        history = [_Snapshot(P.copy(), state, phase)]
        infos: list[IterationInfo] = []
        events: list[RecoveryEvent] = []
        reason = ""
        stall = 0
        first_second: dict | None = None
        k = 0
        while True:
            if len(state.placed) == self.grid.count:
                break
            if k >= s.max_iterations:
                reason = f"iteration budget of {s.max_iterations} reached at iteration {k}"
                break
            if time.perf_counter() - t0 > s.max_wall_time:
                reason = f"wall-clock budget of {s.max_wall_time:g} s reached at iteration {k}"
                break
            k += 1
            t_it = time.perf_counter()
            P_new, res, fval, viol, viol0 = self._step(P, state, phase)
            P_new, commit, ev = self._settle_step(P, P_new, state)
            nseg = len(commit.segments)
            step = float(np.max(np.abs(P_new - P)))
            infos.append(IterationInfo(k=k, phase=phase, success=bool(res.success),
                                       message=str(res.message), nit=int(res.nit),
                                       nfev=int(res.nfev), objective=fval, violation=viol,
                                       step=step, wall_time=time.perf_counter() - t_it))
            trouble = None
            if nseg > 1:
                trouble = ("second-contact-segment",
                           f"{nseg} contact segments after iteration {k}",
                           {"c_dist_mold": min(s.c_dist_mold * 1.5, 2.0)})
                if first_second is None:
                    first_second = segments_report(k, commit.segments)
            elif viol > FEASIBILITY_TOL and viol >= viol0 * (1 - 1e-3):
                what = f" ({self._violated})" if self._violated else ""
                trouble = ("no-feasible-step", f"largest constraint violation {viol:.3g} at "
                           f"iteration {k}{what}", {"c_min_seg": max(0.5, s.c_min_seg - 0.03),
                            "c_min_front": max(0.5, s.c_min_front - 0.03)})
            elif step < STALL_STEP and not commit.newly_placed:
                stall += 1
                if stall >= STALL_ITERATIONS:
                    trouble = ("stall", f"no gripper moved more than {STALL_STEP * 1e3:g} mm "
                               f"for {stall} iterations (until {k})",
                               {"move_limit": s.move_limit * 1.5,
                                "c_dist_mold": s.c_dist_mold * 0.7})
            else:
                stall = 0
            if trouble is not None:
                kind, detail, changes = trouble
                if len(events) >= s.max_backtracks:
                    reason = (f"{detail}; recovery budget of {s.max_backtracks} "
                              "step-backs used up")
                    if kind != "stall":
                        P, state = P_new, commit.state
                        waypoints.append(self._waypoint(k, phase, P, state, ev, nseg, fval))
                    break
                back = max(0, len(history) - 1 - s.backtrack_steps)
                snap = history[back]
                events.append(RecoveryEvent(k=k, kind=kind, detail=detail,
                                            back_to=waypoints[back].k, changes=changes))
                log.info("recovery at iteration %d: %s; back to %d with %s", k, detail,
                         waypoints[back].k, changes)
                self.settings = s = replace(s, **changes)
                del history[back + 1:]
                del waypoints[back + 1:]
                P, state, phase = snap.positions.copy(), snap.state, snap.phase
                stall = 0
                continue
            P, state = P_new, commit.state
            if phase == "seed":
                # 2D: the drape starts with the first contact; 3D: with the seed gripper
                # placed (paper Sec. 4.2) -- the ply next to it may touch first where the
                # mold rises from the seed (Example 1), and the wave must start at the seed
                if self.is_2d or not self.settings.seed_descent:
                    started = not state.empty
                else:
                    started = state.is_placed(self.seed)
                if started:
                    phase = "drape"
            waypoints.append(self._waypoint(k, phase if phase == "drape" else "seed", P, state,
                                            ev, nseg, fval))
            history.append(_Snapshot(P.copy(), state, phase))
            if self.progress:
                self.progress({"iteration": k, "phase": phase, "placed": len(state.placed),
                               "grippers": self.grid.count, "segments": nseg,
                               "objective": fval})
        return self._finish("optimized", waypoints, infos, events, state, reason, first_second,
                            t0)

    def run_linear(self, t0: float) -> DrapePlan:
        """Straight-line gripper paths from start to target (Secs. 3.2 and 5.2)."""
        s = self.settings
        disp = self.T - self.start
        n = max(1, math.ceil(float(np.max(np.abs(disp))) / s.linear_step - 1e-9))
        state = ContactState()
        ev = self.model.evaluate(self.start, state)
        waypoints = [self._waypoint(0, "start", self.start, state, ev, 0, 0.0)]
        first_second: dict | None = None
        for k in range(1, n + 1):
            P = self.start + disp * (k / n)
            ev = self.model.evaluate(P, state)
            commit = commit_contact(self.model, state, ev, con_tol=s.con_tol, grp_tol=s.grp_tol,
                                    patch=self.patch)
            state = commit.state
            nseg = len(commit.segments)
            if nseg > 1 and first_second is None:
                first_second = segments_report(k, commit.segments)
            waypoints.append(self._waypoint(k, "linear", P, state, ev, nseg,
                                            ev.front_angle_sum))
            if self.progress:
                self.progress({"iteration": k, "phase": "linear", "placed": len(state.placed),
                               "grippers": self.grid.count, "segments": nseg})
        reason = ""
        return self._finish("linear", waypoints, [], [], state, reason, first_second, t0)

    def refuse(self, failures: list[str], strategy: str, t0: float) -> DrapePlan:
        """An infeasible plan that never started: the start configuration only."""
        state = ContactState()
        ev = self.model.evaluate(self.start, state)
        waypoints = [self._waypoint(0, "start", self.start, state, ev, 0, 0.0)]
        return self._finish(strategy, waypoints, [], [], state, "; ".join(failures), None, t0)

    def _finish(self, strategy: str, waypoints: list[Waypoint], infos: list[IterationInfo],
                events: list[RecoveryEvent], state: ContactState, reason: str,
                first_second: dict | None, t0: float) -> DrapePlan:
        final = self.model.evaluate(waypoints[-1].positions, state)
        gap = final.max_gap if final.points.size else 0.0
        all_placed = len(state.placed) == self.grid.count
        quality = assess(waypoints, self.T, gap, all_placed, self.problem.quality)
        status = "ok" if quality.ok and not reason else "infeasible"
        if status != "ok" and not reason:
            reason = "; ".join(quality.failures)
        elif reason and quality.failures:
            reason = reason + "; " + "; ".join(quality.failures)
        return DrapePlan(
            status=status, reason=reason, strategy=strategy, ids=list(self.grid.ids),
            start=self.start, targets=self.T, seed=None if self.is_2d else self.seed,
            seed_point=self.seed_point, waypoints=waypoints, iterations=infos, events=events,
            quality=quality, settings=self.settings, thresholds=self.problem.quality,
            final_state=state, evaluations=self.model.evaluations,
            wall_time=time.perf_counter() - t0, first_second_segment=first_second,
        )


def plan_drape(problem: Problem, *, strategy: str = "optimized",
               targets: TargetSet | None = None, progress: Progress | None = None,
               workers: int | None = None) -> DrapePlan:
    """Plan the drape of ``problem`` (mold, ply and settings).

    ``strategy``: ``"optimized"`` (the incremental scheme of Sec. 4) or ``"linear"``
    (straight-line gripper paths, Secs. 3.2 and 5.2, for comparison). The plan's
    ``status`` is ``"ok"`` only when every quality threshold is met. The settings'
    ``step_method`` "auto" is resolved here (``_plan_auto``); one ``_Drape`` run uses one
    method ("auto" acting there as "slsqp"). ``workers``: processes for "auto"'s plans,
    the next one in line started beside the current one (``parallel.first_ok``: the
    same plan as one after another, sooner when a plan is not ok); None: one per core,
    at most two (``parallel.default_workers``); 1: in this process, in turn.
    """
    t0 = time.perf_counter()
    targets = targets or compute_targets(problem)
    drape = _Drape(problem, targets, progress)
    failures = precheck(problem, targets)
    if failures:
        return drape.refuse(failures, strategy, t0)
    if strategy == "linear":
        return drape.run_linear(t0)
    if strategy != "optimized":
        raise ValueError(f"unknown strategy {strategy!r}: use 'optimized' or 'linear'")
    if problem.settings.step_method != "auto":
        return drape.run(t0)
    return _plan_auto(problem, targets, progress, t0,
                      parallel.default_workers() if workers is None else workers)


def _plan_auto(problem: Problem, targets: TargetSet, progress: Progress | None,
               t0: float, workers: int = 1) -> DrapePlan:
    """``step_method`` "auto": a linearized plan; when it is not ok, further linearized
    plans whose steps start from smaller trust regions (``RETRY_LINEAR_RADII``); when
    none is ok, a plan by SLSQP from the start; all within one wall-clock budget
    (``max_wall_time`` from ``t0``).

    The optimized drape is path-sensitive (``benchmarks/bench_robustness.py``): a change
    at round-off level takes another path, and plans that fail do so on a few starts,
    not on the same ones for two variants. The linearized plan is ok on most starts
    (Example 1: 17 of 20 from starts 0-19 nm apart), about a fifth of SLSQP's cost, so a
    second linearized variant mostly succeeds where the first did not, at that cost
    (Example 2, session 16: the two starts of 0-7 nm whose first two linearized plans
    failed, for two versions of the code, were ok by a third, at radius 0.0625, in 74 and
    100 s, where SLSQP's plan failed after 800-1,100 s); SLSQP's plan (the reference
    method) is the last resort, and returned when nothing is ok. The plan returned lists
    the ones tried before it in ``earlier_attempts`` (each with its own wall time) and
    counts the evaluations of all; its wall time is the whole call's.

    ``workers`` > 1: the next plan in line runs beside the current one in another process
    (``parallel.first_ok``), so a plan not ok costs only the time it runs beyond the one
    after it; the plan returned is the same (a plan started early only has more of the
    budget left), and the plans stopped because an earlier one was ok are not counted."""
    def with_method(method: str) -> Problem:
        return replace(problem, settings=replace(problem.settings, step_method=method))

    def attempt(plan: DrapePlan, method: str, radius: float | None) -> dict:
        out = {"step_method": method, "status": plan.status, "reason": plan.reason,
               "iterations": plan.quality.iterations, "cable_evaluations": plan.evaluations,
               "wall_time_s": plan.wall_time}
        if radius is not None:
            out["trust_radius"] = radius
        return out

    tries = [("linearized", LINEAR_RADIUS),
             *(("linearized", radius) for radius in RETRY_LINEAR_RADII), ("slsqp", None)]

    def task(method: str, radius: float | None) -> parallel.Task[DrapePlan]:
        def run(show: Progress | None) -> DrapePlan:
            start = time.perf_counter()
            drape = _Drape(with_method(method), targets, show,
                           linear_radius=LINEAR_RADIUS if radius is None else radius)
            plan = drape.run(t0)  # the budget counts from the first plan's start
            return replace(plan, wall_time=time.perf_counter() - start)  # its own
        return run

    def within_budget() -> bool:
        return time.perf_counter() - t0 < problem.settings.max_wall_time

    def announce(i: int, plan: DrapePlan) -> None:  # plan i is not ok, i + 1 follows
        if progress is not None:
            method, radius = tries[i + 1]
            info = {"attempt": method, "after": tries[i][0], "reason": plan.reason}
            progress(info if radius is None else {**info, "trust_radius": radius})

    plans = parallel.first_ok([task(m, r) for m, r in tries], lambda p: p.ok,
                              workers=workers, progress=progress,
                              may_continue=within_budget, on_next=announce)
    *before, plan = plans
    if not before:
        return replace(plan, wall_time=time.perf_counter() - t0)
    return replace(plan, evaluations=sum(p.evaluations for p in plans),
                   wall_time=time.perf_counter() - t0,
                   earlier_attempts=tuple(attempt(p, *tries[i]) for i, p in enumerate(before)))
