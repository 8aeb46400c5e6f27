"""The final approach (beyond the paper): a gripper within ``approach_radius`` of its
target goes onto the mold normal through the target and down it, by at most the move
limit per coordinate, never lower than constraint (a) allows; the others are untouched."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexplan.cable.contact import ContactState
from flexplan.config import load_problem
from flexplan.drape.incremental import _Drape
from flexplan.targets import compute_targets

ROOT = Path(__file__).resolve().parents[2]


def drape(**changes) -> _Drape:
    problem = load_problem(ROOT / "molds/krogh2019-2d.yaml", ROOT / "plies/krogh2019-2d.yaml")
    problem = replace(problem, settings=replace(problem.settings, **changes))
    return _Drape(problem, compute_targets(problem), None)


def slack(d: _Drape, g: int = 1) -> np.ndarray:
    """Positions with every gripper but ``g`` 80% of the way from ``g``'s target to its
    own, 5 mm up: every span of ``g`` has slack, whatever the test does with ``g``."""
    P = d.T[g] + 0.8 * (d.T - d.T[g])
    P[:, 2] += 5e-3
    return P


def normal_frame(d: _Drape, g: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit normal of the mold at gripper ``g``'s target and a unit tangent (2D: x-z)."""
    n = d.surface.normal(d.T[g : g + 1, :2])[0]
    t = np.array([n[2], 0.0, -n[0]])
    return n, t / np.linalg.norm(t)


def test_near_gripper_moves_towards_the_normal_and_down_it():
    d = drape()
    s = d.settings
    n, t = normal_frame(d, 1)
    P = slack(d)
    P[1] = d.T[1] + 5e-3 * n + 2e-3 * t  # within the radius (8 mm), off the normal line
    fronts = np.array([d.T[1] + 0.5e-3 * t])  # a front right next to it: (a) allows landing
    state = ContactState(placed=(), placed_at=())
    d.front_points = lambda _state: fronts  # the fronts this test puts there
    Q, held = d.approach(P, state)
    assert held == frozenset({1})
    np.testing.assert_array_equal(np.delete(Q, 1, axis=0), np.delete(P, 1, axis=0))
    step = Q[1] - P[1]
    assert np.max(np.abs(step)) <= s.move_limit * (1 + 1e-12)
    r_before = np.dot(P[1] - d.T[1], t)
    r_after = np.dot(Q[1] - d.T[1], t)
    assert abs(r_after) < abs(r_before)  # closer to the normal line
    assert np.dot(Q[1] - d.T[1], n) < np.dot(P[1] - d.T[1], n)  # and lower along it


def test_approach_stops_at_the_height_constraint_a_allows():
    d = drape()
    s = d.settings
    n, _ = normal_frame(d, 1)
    P = slack(d)
    P[1] = d.T[1] + 6e-3 * n
    front = d.T[1] + np.array([0.06, 0.0, 0.0])  # the nearest front 60 mm away
    d.front_points = lambda _state: front[None, :]
    Q, _ = d.approach(P, ContactState())
    d_con = np.linalg.norm(front - P[1])
    floor = min(s.c_dist_mold * d_con, s.c_sat_mold)
    assert floor > 6e-3 + s.move_limit  # (a) asks for more than it has and can get at once
    # it does not descend: it rises, by the move limit, towards what (a) asks
    np.testing.assert_allclose(Q[1, :2], P[1, :2], atol=1e-15)
    assert Q[1, 2] == pytest.approx(P[1, 2] + s.move_limit, abs=1e-15)


def test_approach_keeps_constraint_a_where_the_step_is_clipped():
    """A gripper off the normal line far from it, the front on the far side: the clipped
    step ends off the line; there (a), checked vertically, still holds."""
    d = drape()
    s = d.settings
    n, t = normal_frame(d, 1)
    front = d.T[1] - 0.01 * t
    d.front_points = lambda _state: front[None, :]
    P = slack(d)
    P[1] = d.T[1] + 5.0e-3 * n - 6.0e-3 * t
    P[1, 2] = max(P[1, 2], d.surface.height(P[1:2, :2])[0]
                  + s.c_dist_mold * np.linalg.norm(P[1] - front) + 1e-4)
    Q, _ = d.approach(P, ContactState())
    assert np.max(np.abs(Q[1] - P[1])) <= s.move_limit * (1 + 1e-12)
    height = Q[1, 2] - d.surface.height(Q[1:2, :2])[0]
    assert height >= min(s.c_dist_mold * np.linalg.norm(Q[1] - front), s.c_sat_mold) - 1e-12


def test_landing_when_the_front_has_arrived():
    """With the front next to the target, (a) lets the gripper down geometrically (its
    floor is c_dist,mold times its distance to the front): within GrpTol, where the drape
    places it, after two iterations, on the normal line through its target."""
    d = drape()
    n, t = normal_frame(d, 0)
    P = slack(d, 0)
    P[0] = d.T[0] + 3e-3 * n
    d.front_points = lambda _state: (d.T[0] + 0.2e-3 * t)[None, :]
    for _ in range(2):
        P, _ = d.approach(P, ContactState())
    off = P[0] - d.T[0]
    assert abs(np.dot(off, t)) < 1e-12
    assert 0.0 <= np.dot(off, n) < d.settings.grp_tol


def test_far_grippers_and_the_rule_switched_off_leave_positions_alone():
    d = drape(approach_radius=0.0)
    P = d.T + 1e-3
    Q, held = d.approach(P, ContactState())
    assert held == frozenset()
    np.testing.assert_array_equal(Q, P)
    d = drape()
    P = d.T + np.array([0.0, 0.0, 0.05])  # 50 mm above every target: none is near
    Q, held = d.approach(P, ContactState())
    assert held == frozenset()
    np.testing.assert_array_equal(Q, P)


def test_a_prescribed_move_never_stretches_a_span_beyond_its_fabric():
    """The inextensible ply cannot follow a held gripper's move that would pull one of its
    spans longer than the fabric: the move is shortened (halved until it fits)."""
    d = drape()
    s = d.settings
    n, t = normal_frame(d, 1)
    P = slack(d)
    P[2] = P[1] + (P[2] - P[1]) * (79.8e-3 / np.linalg.norm(P[2] - P[1]))  # nearly taut
    P[1] = d.T[1] + 6e-3 * n - 4e-3 * t
    d.front_points = lambda _state: (d.T[1] - 0.5e-3 * t)[None, :]
    goal = P[1] - 4e-3 * t - 2e-3 * n  # away from gripper 2: would stretch span 1-2
    Q = d._within_fabric(1, P[1], goal, P, ContactState())
    assert np.linalg.norm(Q - P[2]) <= 80e-3 + 1e-12
    assert np.linalg.norm(goal - P[2]) > 80e-3  # the premise: the full move stretches it
    f = np.dot(Q - P[1], goal - P[1]) / np.dot(goal - P[1], goal - P[1])
    assert 0.0 <= f < 1.0
    np.testing.assert_allclose(Q, P[1] + f * (goal - P[1]), atol=1e-15)
    # a move towards the neighbour is kept whole
    toward = P[1] + 0.5 * s.move_limit * (P[2] - P[1]) / np.linalg.norm(P[2] - P[1])
    np.testing.assert_array_equal(d._within_fabric(1, P[1], toward, P, ContactState()), toward)


def taut_to_a_free_neighbour(d: _Drape) -> tuple[np.ndarray, np.ndarray]:
    """Gripper 1 near its target and 4 mm up, its span to the free gripper 2 pulled to
    the fabric exactly, the way down to its target pointing away from 2; the front next to
    it (constraint (a) lets it land). Returns the positions and gripper 1's approach goal
    with nothing in its way."""
    n, t = normal_frame(d, 1)
    P = slack(d)
    P[1] = d.T[1] + 4e-3 * n + 1e-3 * t * np.sign(np.dot(P[2] - d.T[1], t))
    fabric = d.grid.pitch_x
    P[2] = P[1] + (P[2] - P[1]) * (fabric / np.linalg.norm(P[2] - P[1]))
    d.front_points = lambda _state: (d.T[1] - 0.5e-3 * t)[None, :]
    goal = P[1] + np.clip(d.T[1] - P[1], -d.settings.move_limit, d.settings.move_limit)
    assert np.linalg.norm(goal - P[2]) > fabric + 1e-3  # the premise: it would stretch it
    return P, goal


def test_an_approach_move_leads_its_free_neighbours():
    """``approach_leads``: the move is not shortened against a taut span to a free
    gripper; constraint (c) to the new position makes that gripper follow (the optimizer
    must bring it closer), as the seed's descent does."""
    d = drape()
    P, _ = taut_to_a_free_neighbour(d)
    Q, held = d.approach(P, ContactState())
    assert held == frozenset({1})
    fabric = d.grid.pitch_x
    assert np.linalg.norm(Q[1] - P[2]) > fabric + 1e-4  # moved on, stretching the span
    assert np.linalg.norm(Q[1] - d.T[1]) < np.linalg.norm(P[1] - d.T[1]) - 1e-3
    cs = d.constraints(Q, ContactState(), held, start=P)
    (seg,) = [sg for sg in cs.segments if sg.a == 2 and sg.b == -1]
    np.testing.assert_array_equal(seg.point, Q[1])  # the follower's fixed end: the new place
    assert seg.relaxed and seg.length == pytest.approx(fabric)  # (c): at most the fabric
    assert np.linalg.norm(P[2] - seg.point) > seg.length + 1e-3  # 2 has to come closer


def test_without_approach_leads_the_taut_span_holds_the_move_back():
    """The rule switched off: the same move halves until the span fits, here to nothing,
    the neighbour's (c) to gripper 1 is met as it stands (the old deadlock: the move waits
    for a neighbour that has no reason to come)."""
    d = drape(approach_leads=False)
    P, _ = taut_to_a_free_neighbour(d)
    Q, held = d.approach(P, ContactState())
    assert held == frozenset({1})
    np.testing.assert_array_equal(Q, P)  # even 1/16 of the move stretches the span
    cs = d.constraints(Q, ContactState(), held, start=P)
    (seg,) = [sg for sg in cs.segments if sg.a == 2 and sg.b == -1]
    assert np.linalg.norm(P[2] - seg.point) <= seg.length + 1e-12  # 2 may stay where it is


def test_an_approach_move_is_still_held_back_by_a_neighbour_that_cannot_follow():
    """A neighbour on its own final approach is no design variable: against it the move is
    shortened as before."""
    d = drape()
    P, _ = taut_to_a_free_neighbour(d)
    d.T[2] = P[2] + np.array([0.0, 0.0, -2e-3])  # gripper 2 within the radius of its target
    Q, held = d.approach(P, ContactState())
    assert held == frozenset({1, 2})
    np.testing.assert_array_equal(Q[1], P[1])  # 2 goes straight down: no room for 1
    assert np.linalg.norm(Q[1] - Q[2]) <= d.grid.pitch_x + 1e-12


def test_a_lead_is_cut_back_as_far_as_its_neighbour_did_not_follow():
    """After the step, a lead whose free neighbour ended short of it (its other
    constraints, the elastic set) is shortened to fit the span at the neighbour's new
    place: no waypoint stretches the ply. A neighbour that followed leaves it alone."""
    d = drape()
    P, _ = taut_to_a_free_neighbour(d)
    Q, held = d.approach(P, ContactState())
    fabric = d.grid.pitch_x
    assert np.linalg.norm(Q[1] - Q[2]) > fabric + 1e-4  # 2 has not moved yet
    led = d._followed(P, Q, ContactState(), held, "drape")  # and does not
    assert np.linalg.norm(led[1] - Q[2]) <= fabric + 1e-7
    assert np.linalg.norm(led[1] - P[1]) < np.linalg.norm(Q[1] - P[1])
    np.testing.assert_array_equal(np.delete(led, 1, axis=0), np.delete(Q, 1, axis=0))
    # 2 follows: its span to 1's new place at the fabric
    out = Q.copy()
    out[2] = Q[1] + (Q[2] - Q[1]) * (fabric / np.linalg.norm(Q[2] - Q[1]))
    assert d._followed(P, out, ContactState(), held, "drape") is out
    assert drape(approach_leads=False)._followed(P, Q, ContactState(), held, "drape") is Q


def test_a_lead_between_a_neighbour_that_followed_and_one_that_did_not():
    """Gripper 1 on its final approach drops straight down with both edges taut: 2 follows
    (drops as far), 0 does not. No place of 1 on its way fits both spans (any drop
    stretches 0 - 1, any cut back stretches 1 - 2, whose end has dropped), and leaving 1
    at its start stretched 1 - 2 by ~h^2 / 2L (the gentle 3x2 kit's g2_2 - g3_2, 2.2 um):
    the whole move is shortened instead, and no span of 1 is longer than it may be."""
    d = drape()
    d._cs = None  # no iteration's constraint set: the shortened move is the straight one
    L = d.grid.pitch_x
    P = np.array([[0.0, 0.0, 0.05], [L, 0.0, 0.05], [2 * L, 0.0, 0.05]])
    h = 4e-3
    out = P.copy()
    out[1, 2] -= h  # the lead's drop
    out[2, 2] -= h  # its free neighbour follows it; 0 stays
    state = ContactState()
    led = d._followed(P, out, state, frozenset({1}), "drape")
    bound = L * (1.0 if np.linalg.norm(P[1] - d.T[1]) <= d.settings.L_tol
                 else d.settings.c_max_seg)
    start = np.linalg.norm(P[1] - P[0])  # both spans at the fabric at the start
    for other in (0, 2):
        assert np.linalg.norm(led[1] - led[other]) <= max(start, bound) + 1e-7
    # the plain cut-back would have left 1 at its start with 1 - 2 stretched
    assert np.linalg.norm(P[1] - out[2]) > L + 0.4 * h * h / L
