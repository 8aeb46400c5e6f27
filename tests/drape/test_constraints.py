"""Constraints (a)-(d) of one iteration (paper Eqs. 3-6) and the L_tol ball beyond the
paper: exact Jacobians against central finite differences, the ball's meaning, and the
rule that a step never trades a violation away for a new one."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexplan.cable.contact import ContactState
from flexplan.config import load_problem
from flexplan.drape.constraints import BALL_MARGIN
from flexplan.drape.incremental import FEASIBILITY_TOL, _Drape
from flexplan.targets import compute_targets

ROOT = Path(__file__).resolve().parents[2]


def ex1(**changes) -> _Drape:
    problem = load_problem(ROOT / "molds/krogh2019-3d.yaml", ROOT / "plies/krogh2019-ex1.yaml")
    problem = replace(problem, settings=replace(problem.settings, **changes))
    return _Drape(problem, compute_targets(problem), None)


def seed_placed(d: _Drape) -> ContactState:
    return ContactState(placed=(d.seed,), placed_at=(tuple(d.T[d.seed]),))


def positions(d: _Drape, near: int, offset: float) -> np.ndarray:
    """The grippers 30 mm above their targets, unsheared; ``near`` ``offset`` [m] beside
    its target (plan view) and 2 mm up."""
    P = d.T + np.array([0.0, 0.0, 0.03])
    P[d.seed] = d.T[d.seed]
    P[near] = d.T[near] + np.array([offset, 0.0, 2e-3])
    return P


def test_constraint_jacobians_match_finite_differences():
    d = ex1(c_land=0.25)
    g = d.grid.ids.index("g2_2")
    cs = d.constraints(positions(d, g, 5e-3), seed_placed(d))
    assert not cs.active[list(cs.free).index(g)]  # within L_tol: the ball applies to it
    assert len(cs.named_values(cs.x0())["landing"]) == 1  # the guard: only g is off-target
    x0 = cs.x0()
    val, jac = cs.evaluate(x0)
    h = 1e-7
    fd = np.column_stack([(cs.evaluate(x0 + h * e)[0] - cs.evaluate(x0 - h * e)[0]) / (2 * h)
                          for e in np.eye(len(x0))])
    assert np.max(np.abs(fd - jac)) < 1e-6 * max(1.0, np.max(np.abs(jac)))
    assert len(val) == len(cs.scale)


@pytest.mark.parametrize("offset", [5e-3, 19e-3])
def test_the_ball_keeps_a_near_gripper_within_l_tol(offset):
    """A gripper within L_tol of its target at the start: the ball's value is L_tol minus
    its distance to the target, negative once a move would take it farther; a gripper
    outside L_tol has no such constraint."""
    d = ex1()
    g = d.grid.ids.index("g2_2")
    P = positions(d, g, offset)
    cs = d.constraints(P, seed_placed(d))
    ball = cs.named_values(cs.x0())["ball"]
    inner = d.settings.L_tol - BALL_MARGIN  # strictly inside L_tol
    assert ball == pytest.approx([inner - np.linalg.norm(P[g] - d.T[g])], abs=1e-9)
    Q = P.copy()
    Q[g, 0] += 5e-3
    x = Q[np.ix_(cs.free, cs.axes)].ravel()
    assert (cs.named_values(x)["ball"][0] < 0) == (np.linalg.norm(Q[g] - d.T[g]) > inner)
    far = d.constraints(positions(d, g, 25e-3), seed_placed(d))
    assert len(far.named_values(far.x0())["ball"]) == 0


@pytest.mark.parametrize("off", [0.5e-3, 10e-3])
def test_the_landing_guard_keeps_a_gripper_off_the_mold_away_from_its_target(off):
    """1 mm above the mold and ``off`` [m] from its target (plan view): 10 mm off, the
    guard (c_land 0.25 beyond land_radius 1 mm) asks for 2.25 mm and is violated by
    1.25 mm; 0.5 mm off, it has no row for the gripper; with c_land 0 no row at all."""
    d = ex1(c_land=0.25)
    g = d.grid.ids.index("g2_2")
    P = positions(d, g, off)
    P[g, 2] = float(d.surface.height(P[g : g + 1, :2])[0]) + 1e-3
    cs = d.constraints(P, seed_placed(d))
    rows = list(cs.free[cs._guarded])
    land = cs.named_values(cs.x0())["landing"]
    if off > d.settings.land_radius:
        assert land[rows.index(g)] == pytest.approx(1e-3 - 0.25 * (off - 1e-3), abs=1e-9)
    else:
        assert g not in rows
    off_cs = ex1(c_land=0.0).constraints(P, seed_placed(d))
    assert len(off_cs.named_values(off_cs.x0())["landing"]) == 0


@pytest.mark.parametrize("trial", range(5))
def test_an_infeasible_start_breaks_nothing_that_held(trial, monkeypatch):
    """Seeded random starts of Example 1 with the seed placed: the grippers 30 mm above
    their targets with 8 mm of noise, one of them 0.5-3 mm above the mold, far below what
    constraint (a) asks and more than one move limit can mend. The step stays infeasible,
    but every constraint the start met holds after it and none it violated is violated
    more (without the elastic projection four of these five starts break one, by up to
    0.18 mm). The penetration step limit, which shortens the move afterwards, is a rule
    of its own and is switched off here."""
    d = ex1()
    monkeypatch.setattr(d, "_limit_penetration", lambda state, P0, P1: P1)
    state = seed_placed(d)
    rng = np.random.default_rng(1)
    for _ in range(trial + 1):
        P = d.T + np.array([0.0, 0.0, 0.03]) + rng.normal(0.0, 8e-3, d.T.shape)
        P[d.seed] = d.T[d.seed]
        g = int(rng.integers(1, 4))
        P[g, 2] = float(d.surface.height(P[g : g + 1, :2])[0]) + rng.uniform(0.5e-3, 3e-3)
    P_new, _res, _f, _viol, viol0 = d._step(P, state, "drape")
    cs = d._cs
    c0 = cs.evaluate(cs.x0())[0]
    c1 = cs.evaluate(P_new[np.ix_(cs.free, cs.axes)].ravel())[0]
    assert viol0 > 5e-3
    held = c0 >= 0.0
    assert np.all(c1[held] >= -FEASIBILITY_TOL)
    assert np.all(c1[~held] >= c0[~held] - FEASIBILITY_TOL)
    assert np.max(np.abs(P_new - P)) <= d.settings.move_limit * (1 + 1e-9)


def test_segment_constraints_row_by_row():
    """(c) and (d) of every segment of the 2D straight-line drape's waypoints (fronts as
    fixed ends, placed grippers, segments relaxed near their targets), against Eqs. (3c),
    (3d) written out segment by segment, and their Jacobian against central differences."""
    from flexplan.drape.incremental import plan_drape

    problem = load_problem(ROOT / "molds/krogh2019-2d.yaml", ROOT / "plies/krogh2019-2d.yaml")
    d = _Drape(problem, compute_targets(problem), None)
    s = d.settings
    plan = plan_drape(problem, strategy="linear")
    kinds = set()
    for w0, w1 in zip(plan.waypoints[:-1], plan.waypoints[1:], strict=True):
        cs = d.constraints(w1.positions, w0.state)
        if len(cs.free) == 0:
            continue
        x0 = cs.x0()
        P = cs.positions(x0)
        want = []
        for seg in cs.segments:
            dv = P[seg.a] - (P[seg.b] if seg.b >= 0 else seg.point)
            dist = np.linalg.norm(dv)
            kinds.add(("front" if seg.b < 0 else "gripper", seg.relaxed))
            want.append((1.0 if seg.relaxed else s.c_max_seg) * seg.length - dist)
            if not seg.relaxed:
                c_min = s.c_min_seg if seg.c_min is None else seg.c_min
                want += [dist - c_min * seg.length,
                         np.tan(s.gamma) ** 2 * (dv[0] ** 2 + dv[1] ** 2) - dv[2] ** 2]
        named = cs.named_values(x0)
        np.testing.assert_array_equal(named["cd"], want)
        rows = slice(len(named["a"]) + len(named["b"]),
                     len(named["a"]) + len(named["b"]) + len(want))  # (a), (b), then these
        jac = cs.evaluate(x0)[1][rows]
        h = 1e-7
        fd = np.column_stack([(cs.named_values(x0 + h * e)["cd"]
                               - cs.named_values(x0 - h * e)["cd"]) / (2 * h)
                              for e in np.eye(len(x0))])
        assert np.max(np.abs(fd - jac), initial=0.0) < 1e-6
    assert {("front", False), ("gripper", False), ("gripper", True)} <= kinds


def test_the_most_violated_constraint_is_named():
    """``worst_violation`` names the row with the lowest value, the one ``violation``
    reports (the message of a "no-feasible-step" recovery): its family and gripper at
    random points around an iteration's start, and a span pulled 50% longer than its
    fabric as (c)'s upper bound on that span; nothing at a feasible point."""
    d = ex1()
    ids = d.grid.ids
    start = d.constraints(d.start, ContactState())  # the plan's start: all held
    assert start.violation(start.x0()) == 0.0 and start.worst_violation(start.x0(), ids) == ""
    cs = d.constraints(positions(d, ids.index("g2_2"), 5e-3), seed_placed(d))
    x0 = cs.x0()
    words = {"a": "(a) {g} below", "b": "(b) {g} outside its target cone",
             "ball": "{g} drawn out of L_tol", "landing": "{g} coming down away",
             "floor": "{g} below the mold"}
    rows = {name: (r, own) for name, _, r, own in cs._rows}
    rng = np.random.default_rng(3)
    seen = set()
    for i in range(200):
        x = x0 if i == 0 else x0 + rng.normal(scale=0.02, size=x0.shape)
        named = cs.named_values(x)
        text = cs.worst_violation(x, ids)
        low = min((v.min(), name) for name, v in named.items() if len(v))
        if low[0] >= 0.0:
            assert text == ""
            continue
        name = low[1]
        g = ids[int(cs.free[rows[name][1][int(np.argmin(named[name]))]])]
        seen.add(name)
        if name == "cd":
            assert text.startswith((f"(c) the span {g} - ", f"(d) the span {g} - ")), text
        else:
            assert text.startswith(words[name].format(g=g)), text
    assert {"a", "b", "cd"} <= seen
    # one span, pulled to 50% longer than its fabric by its free end (more than the start
    # breaks (a) by)
    seg = next(s for s in cs.segments if not s.relaxed)
    P = cs.positions(x0)
    end = P[seg.b] if seg.b >= 0 else seg.point
    P[seg.a] = end + 1.5 * seg.length * (P[seg.a] - end) / np.linalg.norm(P[seg.a] - end)
    x = cs.design(P)
    text = cs.worst_violation(x, ids)
    assert text.startswith(f"(c) the span {ids[seg.a]} - ") and "longer than" in text, text
    assert cs.violation(x) >= (1.5 - d.settings.c_max_seg) * seg.length - 1e-12
