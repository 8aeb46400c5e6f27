"""Every waypoint of an optimized drape satisfies constraints (a)-(d) of Eq. (3) and the
move limit (Krogh et al. 2019, Sec. 4.1, Fig. 14), checked here from the waypoints alone:
positions, the contact state after each iteration, the targets and the settings. Nothing
of the optimizer's own constraint code is used.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexplan.config import load_problem
from flexplan.drape.incremental import plan_drape

ROOT = Path(__file__).resolve().parents[2]
#: Constraint tolerance [m]: SLSQP's feasibility at convergence is ~1e-9 of the move limit;
#: 1 µm is far below every tolerance of the paper's Table 2.
TOL = 1e-6


def fronts_of(state, seed_point):
    pts = [np.asarray(p) for p in state.placed_at]
    for iv in state.intervals:
        pts += [np.asarray(iv.p0), np.asarray(iv.p1)]
    return np.array(pts) if pts else np.asarray(seed_point)[None]


#: Fabric left between a contact interval and a gripper's own end of its edge cable below
#: which the contact has reached the gripper (``DrapeSettings.land_when_reached``) [m].
REACHED = 2e-3


def reached(state, grid, g):
    """Whether an interval on one of ``g``'s edge cables ends within ``REACHED`` of it."""
    pairs = edge_pairs(grid)
    for iv in state.intervals:
        if iv.cable >= len(pairs):
            continue  # a diagonal
        a, b = pairs[iv.cable]
        L = grid.pitch_x if iv.cable < len(grid.x_edges) else grid.pitch_y
        if (a == g and iv.s0 <= REACHED) or (b == g and iv.s1 >= L - REACHED):
            return True
    return False


def edge_pairs(grid):
    return grid.x_edges + grid.y_edges


def settings_at(plan, problem, k):
    """The settings iteration ``k`` ran with: the problem's, changed by every recovery
    event before it (an event at iteration e applies to the iterations after e)."""
    s = problem.settings
    for e in plan.events:
        if e.k < k:
            s = replace(s, **e.changes)
    return s


def check(plan, problem):
    """Violations ``[(k, what, amount)]`` of the move limit and constraints (a)-(d)."""
    grid = problem.ply.grid
    surface = problem.surface
    T = plan.targets
    bad = []
    for prev, w in zip(plan.waypoints[:-1], plan.waypoints[1:], strict=True):
        s = settings_at(plan, problem, w.k)
        P0, P = prev.positions, w.positions
        state = prev.state
        free = [g for g in range(grid.count) if not state.is_placed(g)]
        step = np.max(np.abs(P[free] - P0[free]), initial=0.0)
        if step > s.move_limit + TOL:
            bad.append((w.k, "move limit", step - s.move_limit))
        fr = fronts_of(state, plan.seed_point)
        for g in free:
            near = fr[np.argmin(np.linalg.norm(fr - P0[g], axis=1))]
            if plan.seed is not None and g == plan.seed:
                near = plan.seed_point
            far = np.linalg.norm(P0[g] - T[g]) > s.L_tol
            height = P[g, 2] - surface.height(P[g:g + 1, :2])[0]
            landing = s.land_when_reached and problem.surface.dim == 3 \
                and reached(state, grid, g)
            if (far or s.keep_height_near_target) and not landing:
                dmin = min(s.c_dist_mold * np.linalg.norm(P[g] - near), s.c_sat_mold)
                if height < dmin - TOL:
                    bad.append((w.k, f"(a) gripper {g}", dmin - height))
            if height < -TOL:
                bad.append((w.k, f"below the mold, gripper {g}", -height))
            if far:
                r = np.linalg.norm(P[g, :2] - T[g, :2])
                allowed = (P[g, 2] - T[g, 2]) * math.tan(0.5 * s.beta)
                if r > allowed + TOL:
                    bad.append((w.k, f"(b) gripper {g}", r - allowed))
        # (c), (d) between edge neighbours that are both free and not yet in contact
        for a, b in edge_pairs(grid):
            if a not in free or b not in free:
                continue
            cable = edge_pairs(grid).index((a, b))
            if state.on_cable(cable):
                continue
            L = grid.pitch_x if cable < len(grid.x_edges) else grid.pitch_y
            relaxed = (np.linalg.norm(P0[a] - T[a]) <= s.L_tol
                       or np.linalg.norm(P0[b] - T[b]) <= s.L_tol)
            d = np.linalg.norm(P[a] - P[b])
            bound = (1.0 if relaxed else s.c_max_seg) * L  # relaxed: the fabric itself
            if d > bound + TOL:
                bad.append((w.k, f"(c) max {a}-{b}", d - bound))
            if not relaxed:
                if d < s.c_min_seg * L - TOL:
                    bad.append((w.k, f"(c) min {a}-{b}", s.c_min_seg * L - d))
                dz = abs(P[a, 2] - P[b, 2])
                incl = math.atan2(dz, np.linalg.norm(P[a, :2] - P[b, :2]))
                if incl > s.gamma + 1e-6:
                    bad.append((w.k, f"(d) {a}-{b}", incl - s.gamma))
    return bad


@pytest.mark.parametrize("kit", [
    ("molds/krogh2019-2d.yaml", "plies/krogh2019-2d.yaml", 14),
    ("molds/krogh2019-3d.yaml", "plies/krogh2019-ex1.yaml", 6),
])
def test_waypoints_satisfy_constraints(kit):
    mold, ply, iterations = kit
    problem = load_problem(ROOT / mold, ROOT / ply)
    # no recovery events: the settings stay those the checker reads
    problem = replace(problem, settings=replace(problem.settings, max_iterations=iterations,
                                                max_backtracks=0))
    plan = plan_drape(problem)
    assert len(plan.waypoints) >= 2
    assert check(plan, problem) == []


def test_checker_catches_a_violation():
    """The checker is not vacuous: moving one waypoint by twice the move limit is caught."""
    problem = load_problem(ROOT / "molds/krogh2019-2d.yaml", ROOT / "plies/krogh2019-2d.yaml")
    problem = replace(problem, settings=replace(problem.settings, max_iterations=3,
                                                max_backtracks=0))
    plan = plan_drape(problem)
    w = plan.waypoints[2]
    moved = w.positions.copy()
    moved[1, 2] -= 2 * plan.settings.move_limit
    broken = replace(plan, waypoints=[*plan.waypoints[:2], replace(w, positions=moved),
                                      *plan.waypoints[3:]])
    kinds = {what for _, what, _ in check(broken, problem)}
    assert "move limit" in kinds
