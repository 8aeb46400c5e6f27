"""Rules of the 3D drape phase beyond the paper (``DrapeSettings.land_when_reached`` and
``w_front_alignment``), on Example 1 (paper Fig. 17), checked on hand-made contact states.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

from flexplan.cable.advance import contact_segments
from flexplan.cable.contact import ContactInterval, ContactState
from flexplan.config import load_problem
from flexplan.drape.incremental import FEASIBILITY_TOL, REACHED_FABRIC, _Drape
from flexplan.targets import compute_targets

ROOT = Path(__file__).resolve().parents[2]


def ex1(**changes) -> _Drape:
    return kit("krogh2019-3d", "krogh2019-ex1", **changes)


def kit(mold: str, ply: str, **changes) -> _Drape:
    problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply}.yaml")
    problem = replace(problem, settings=replace(problem.settings, **changes))
    return _Drape(problem, compute_targets(problem), None)


def laid_edge(d: _Drape, g: int, left: float) -> tuple[int, ContactInterval]:
    """The edge cable from the seed to ``g`` laid on the mold along the straight line
    between their targets (plan view) up to ``left`` [m] of fabric before ``g``."""
    k = next(i for i, c in enumerate(d.model.cables) if c.kind == "edge"
             and {c.a, c.b} == {d.seed, g})
    c = d.model.cables[k]
    s_end = c.length - left
    a, b = d.T[c.a], d.T[c.b]
    if c.a == g:  # the laid part runs from the seed end, fabric coordinates from end A
        iv_s = (left, c.length)
        p_near, p_seed = a + (b - a) * (left / c.length), b
        return k, ContactInterval(k, iv_s[0], iv_s[1], tuple(p_near), tuple(p_seed))
    p_near = a + (b - a) * (s_end / c.length)
    return k, ContactInterval(k, 0.0, s_end, tuple(a), tuple(p_near))


def on_mold(d: _Drape, p):
    p = np.asarray(p, dtype=float)
    return (float(p[0]), float(p[1]), float(d.surface.height(p[None, :2])[0]))


def state_with(d: _Drape, g: int, left: float) -> ContactState:
    _, iv = laid_edge(d, g, left)
    iv = ContactInterval(iv.cable, iv.s0, iv.s1, on_mold(d, iv.p0), on_mold(d, iv.p1))
    return ContactState(placed=(d.seed,), placed_at=(tuple(d.T[d.seed]),), intervals=(iv,))


@pytest.mark.parametrize("left", [0.5e-3, 30e-3])
def test_reached_when_the_contact_is_within_reach_of_the_gripper(left):
    d = ex1()
    g = d.grid.ids.index("g2_1")
    state = state_with(d, g, left)
    assert d.reached(g, state) == (left <= REACHED_FABRIC)
    assert not d.reached(d.grid.ids.index("g2_2"), state)
    assert not ex1(land_when_reached=False).reached(g, state)


def test_a_reached_gripper_lands_without_the_floor_of_constraint_a():
    """3 mm above its target, 1.5 mm of fabric from the laid ply: with the rule it goes
    down the normal onto its target; without it constraint (a)'s floor, c_dist,mold times
    its distance to the laid point, holds it above GrpTol for good: never placed."""
    g_id = "g2_1"
    heights = {}
    for rule in (True, False):
        d = ex1(land_when_reached=rule, landing_slack_shift=0.0)
        g = d.grid.ids.index(g_id)
        state = state_with(d, g, 1.5e-3)
        P = d.T.copy()
        n = d.surface.normal(d.T[g : g + 1, :2])[0]
        P[g] = d.T[g] + 3e-3 * n
        for _ in range(8):
            P, held = d.approach(P, state)
            assert g in held
        heights[rule] = float(np.dot(P[g] - d.T[g], n))
    assert heights[True] == pytest.approx(0.0, abs=1e-12)
    assert heights[False] > d.settings.grp_tol


def test_a_reached_gripper_lands_where_its_fabric_reaches():
    """The ply laid up to 1.5 mm of fabric before the gripper, but along a line 6 mm to the
    side of its target: the target is out of the fabric's reach, so the gripper lands on
    the mold 1.5 mm from the laid end towards the target, not on the target (which would
    stretch the ply), and is held out of the optimization while it descends
    (``land_on_fabric``; off by default: no landing point)."""
    assert ex1().landing_point(ex1().grid.ids.index("g2_1"),
                               state_with(ex1(), ex1().grid.ids.index("g2_1"), 0.5e-3)) is None
    d = ex1(land_on_fabric=True)
    g = d.grid.ids.index("g2_1")
    k, iv = laid_edge(d, g, 1.5e-3)
    c = d.model.cables[k]
    near = np.asarray(iv.p0 if c.a == g else iv.p1, dtype=float)
    side = np.cross(d.T[g] - d.T[d.seed], [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    q = on_mold(d, near + 6e-3 * side)
    iv = ContactInterval(iv.cable, iv.s0, iv.s1, q if c.a == g else on_mold(d, iv.p0),
                         q if c.b == g else on_mold(d, iv.p1))
    state = ContactState(placed=(d.seed,), placed_at=(tuple(d.T[d.seed]),), intervals=(iv,))
    land = d.landing_point(g, state)
    q = np.asarray(q)
    assert np.linalg.norm(land - q) == pytest.approx(1.5e-3, rel=1e-2)  # then onto the mold
    assert land[2] == pytest.approx(float(d.surface.height(land[None, :2])[0]), abs=1e-15)
    assert np.linalg.norm(land - d.T[g]) == pytest.approx(np.linalg.norm(q - d.T[g]) - 1.5e-3,
                                                          abs=5e-5)
    P = d.T.copy()
    P[g] = land + np.array([0.0, 0.0, 4e-3])
    for _ in range(4):
        P, held = d.approach(P, state)
        assert g in held
    assert np.linalg.norm(P[g] - land) < 1e-9
    assert d.landing_point(d.grid.ids.index("g2_2"), state) is None


def test_contact_next_to_a_reached_gripper_is_one_segment_with_it():
    """The fabric of the gripper's other edge touching down 10 mm from it is one contact
    segment with the laid ply (patch around the gripper), two without the rule."""
    counts = {}
    for rule in (True, False):
        d = ex1(land_when_reached=rule)
        g = d.grid.ids.index("g2_1")
        h = d.grid.ids.index("g2_2")
        state = state_with(d, g, 0.5e-3)
        k = next(i for i, c in enumerate(d.model.cables) if c.kind == "edge"
                 and {c.a, c.b} == {g, h})
        c = d.model.cables[k]
        a, b = d.T[c.a], d.T[c.b]
        s0, s1 = (10e-3, 40e-3) if c.a == g else (c.length - 40e-3, c.length - 10e-3)
        iv = ContactInterval(k, s0, s1, on_mold(d, a + (b - a) * s0 / c.length),
                             on_mold(d, a + (b - a) * s1 / c.length))
        both = replace(state, intervals=tuple(sorted((*state.intervals, iv),
                                                     key=lambda v: v.cable)))
        counts[rule] = len(contact_segments(d.model, both, None, d.patches(both)))
    assert counts == {True: 1, False: 2}


def test_front_alignment_is_the_plan_view_distance_to_the_front_target_line():
    """Moving the gripper along the line from the front to its target costs nothing;
    moving it across by 3 mm costs 3 mm (finite, smoothed at zero)."""
    d = ex1()
    g = d.grid.ids.index("g2_1")
    state = state_with(d, g, 60e-3)
    P = d.T.copy()
    P[g, 2] += 30e-3
    ev = d.model.evaluate(P, state)
    fronts = [fr for fr in ev.fronts if int(ev.layout.grip[fr.span, 1 - fr.end]) == g
              and ev.layout.edge[fr.span]]
    assert len(fronts) == 1
    free = np.array([g])
    o = np.asarray(fronts[0].point[:2])
    u = (d.T[g, :2] - o) / np.linalg.norm(d.T[g, :2] - o)

    def off_line(X):
        r = X[g, :2] - o
        return float(np.hypot(r[0] * u[1] - r[1] * u[0], 1e-4))  # SMOOTH_LENGTH

    base = d.front_alignment(P, ev, free)
    assert base == pytest.approx(off_line(P), rel=1e-9)
    assert base < 2e-4
    Q = P.copy()
    Q[g, :2] += 3e-3 * np.array([-u[1], u[0]])
    assert d.front_alignment(Q, ev, free) == pytest.approx(off_line(Q), rel=1e-9)
    assert off_line(Q) == pytest.approx(3e-3, abs=2e-4)
    R = P.copy()
    R[g, :2] += 3e-3 * u
    assert d.front_alignment(R, ev, free) == pytest.approx(base, abs=1e-9)


def _front_span_pose(d: _Drape, g: int, elevation_deg: float) -> np.ndarray:
    """The seed placed, gripper ``g`` on its edge from the seed at c_max,seg of the fabric
    and ``elevation_deg`` above the seed-target line; the others 50 mm above their
    targets."""
    P = d.T + np.array([0.0, 0.0, 0.05])
    P[d.seed] = d.T[d.seed]
    k = next(i for i, c in enumerate(d.model.cables) if c.kind == "edge"
             and {c.a, c.b} == {d.seed, g})
    u = d.T[g] - d.T[d.seed]
    u /= np.linalg.norm(u)
    side = np.cross(u, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    up = np.cross(side, u)
    a = np.radians(elevation_deg)
    r = d.settings.c_max_seg * d.model.cables[k].length
    P[g] = d.T[d.seed] + r * (np.cos(a) * u + np.sin(a) * up)
    return P


def test_clearance_cap_lets_a_taut_front_span_come_down():
    """The wedge of 3x2 grids (``DrapeSettings.c_sat_front``; seen on the gentle 3x2 kit,
    its seed's neighbours taut 49 mm up for 25 iterations): a gripper on a taut edge from
    the placed seed, 20 deg up. Lowering it to 16 deg drops the middle of the span below
    the clearance rule's cone of slope c_dist,mold from the seed (shortfall grows), though
    the span only reaches the mold next to the seed; with the cap of 1 mm on such spans
    the lowered span costs nothing, and the rule still holds spans between two free
    grippers to c_sat,mold."""
    for cap, grows in ((None, True), (1e-3, False)):
        d = kit("gentle", "gentle-3x2", c_sat_front=cap)
        seeded = ContactState(placed=(d.seed,), placed_at=(tuple(d.T[d.seed]),))
        d._fronts = d.front_points(seeded)
        g = next(c.b if c.a == d.seed else c.a for c in d.model.cables
                 if c.kind == "edge" and d.seed in (c.a, c.b))
        high, low = (d.model.evaluate(_front_span_pose(d, g, e), seeded) for e in (20.0, 16.0))
        span = next(i for i, c in enumerate(low.layout.cable)
                    if {d.model.cables[c].a, d.model.cables[c].b} == {d.seed, g})
        beyond = np.linalg.norm(low.points[span] - d.T[d.seed], axis=1) > d.settings.L_tol
        # the lowered span comes down to the mold next to the seed (the wave), no further
        assert np.min(low.gap[span][beyond]) > -d.settings.con_tol
        assert np.max(low.gap[span][beyond]) > 10e-3
        rise = d.clearance_shortfall(low) - d.clearance_shortfall(high)
        assert (rise > 1e-5) == grows, (cap, rise)
    # the cap leaves gripper-gripper spans alone: a sagging span between two free grippers
    # 10 mm above the mold, 100 mm from any front, falls short either way
    for cap in (None, 1e-3):
        d = kit("gentle", "gentle-3x2", c_sat_front=cap)
        d._fronts = np.array([d.T[d.seed]])
        far = d.T + np.array([0.0, 0.0, 0.01])
        ev = d.model.evaluate(far, ContactState())
        assert d.clearance_shortfall(ev) > 1e-3


def test_the_clearance_inputs_kept_follow_the_evaluation_and_the_fronts():
    """``_clearance_inputs`` keeps its last answer for the objective and its gradient at
    one point: another evaluation, or the same one after the iteration's fronts changed,
    gets its own, the same as a fresh drape's (and the shortfall its own value)."""
    d = kit("gentle", "gentle-3x2", c_sat_front=None)
    seeded = ContactState(placed=(d.seed,), placed_at=(tuple(d.T[d.seed]),))
    g = next(c.b if c.a == d.seed else c.a for c in d.model.cables
             if c.kind == "edge" and d.seed in (c.a, c.b))
    high, low = (d.model.evaluate(_front_span_pose(d, g, e), seeded) for e in (20.0, 16.0))
    fronts = [d.front_points(seeded), np.array([d.T[d.seed] + [0.02, 0.0, 0.0]])]

    def fresh(ev, f):
        other = kit("gentle", "gentle-3x2", c_sat_front=None)
        other._fronts = f
        return other.clearance_shortfall(ev)

    for f in (*fronts, fronts[0]):
        d._fronts = f
        for ev in (high, low, high):
            assert d.clearance_shortfall(ev) == fresh(ev, f)
    assert fresh(high, fronts[0]) != fresh(low, fronts[0])
    assert fresh(high, fronts[0]) != fresh(high, fronts[1])


@pytest.mark.parametrize(("short", "radius", "segments"),
                         [(15e-3, 0.0, 2), (15e-3, 30e-3, 1), (45e-3, 30e-3, 2)])
def test_contact_near_a_laid_crossover_is_one_segment(short, radius, segments):
    """One diagonal of the cell lies on the mold through its midpoint (the crossover); the
    other touches down ending ``short`` [m] of fabric before its own midpoint: one contact
    segment within ``crossover_radius``, two beyond it or without the rule (Example 2's
    second segments, 15 mm from the crossover)."""
    d = ex1()
    diag = [k for k, c in enumerate(d.model.cables) if c.kind == "diagonal" and c.cell == 0]
    assert len(diag) == 2
    laid, other = diag

    def interval(k, s0, s1):
        c = d.model.cables[k]
        a, b = d.T[c.a], d.T[c.b]
        return ContactInterval(k, s0, s1, on_mold(d, a + (b - a) * s0 / c.length),
                               on_mold(d, a + (b - a) * s1 / c.length))

    L_laid, L_other = (d.model.cables[k].length for k in diag)
    state = ContactState(intervals=(interval(laid, 0.3 * L_laid, 0.7 * L_laid),
                                    interval(other, 0.5 * L_other - short - 30e-3,
                                             0.5 * L_other - short)))
    assert len(contact_segments(d.model, state, crossover_radius=radius)) == segments


@pytest.mark.parametrize("over", [0.0, 0.1e-3])
def test_held_neighbours_do_not_stretch_their_edge(over):
    """Two edge neighbours on their final approach at once (both within approach_radius,
    held out of the optimization), their edge ``over`` [m] longer than its fabric at the
    start: after the approach moves it is no longer than at the start. (Each move is
    checked against where the other actually is; checked against its tentative goal, a
    neighbour that was then cut back left the edge longer: the gentle 3x2 kit's (1,2)-(2,2)
    grew 0.2 mm beyond its fabric so.)"""
    d = kit("gentle", "gentle-3x2", c_dist_mold=0.12)
    a, b = d.grid.ids.index("g1_2"), d.grid.ids.index("g2_2")
    k = next(i for i, c in enumerate(d.model.cables) if c.kind == "edge"
             and {c.a, c.b} == {a, b})
    L = d.model.cables[k].length
    n = d.surface.normal(d.T[[a, b], :2])
    P = d.T + np.array([0.0, 0.0, 0.03])
    P[[a, b]] = d.T[[a, b]] + 5e-3 * n
    mid = 0.5 * (P[a] + P[b])
    u = (P[b] - P[a]) / np.linalg.norm(P[b] - P[a])
    P[a], P[b] = mid - 0.5 * (L + over) * u, mid + 0.5 * (L + over) * u
    state = ContactState(placed=(d.seed,), placed_at=(tuple(d.T[d.seed]),))
    for _ in range(3):
        start = float(np.linalg.norm(P[a] - P[b]))
        P, held = d.approach(P, state)
        assert {a, b} <= held
        assert np.linalg.norm(P[a] - P[b]) <= max(start, L) + 1e-9


def mold_section(d: _Drape, p, q, samples: int = 20001) -> float:
    """Length [m] of the mold curve in the vertical plane from ``p`` to ``q`` (plan view),
    sampled densely (independent of ``_Drape._section_lengths``)."""
    t = np.linspace(0.0, 1.0, samples)[:, None]
    xy = np.asarray(p)[None, :2] + t * (np.asarray(q)[None, :2] - np.asarray(p)[None, :2])
    curve = np.column_stack([xy, d.surface.height(xy)])
    return float(np.sum(np.linalg.norm(np.diff(curve, axis=0), axis=1)))


def ex2_last_gripper(away: float, **changes):
    """Example 2 (paper Fig. 18) with (2,2) placed on the mold ``away`` [m] (plan view)
    beyond its target from (3,2), whose 150 mm edge to it is then the only span from (3,2)
    to the laid ply: the drape, (3,2), the placed position and the state."""
    d = kit("krogh2019-3d", "krogh2019-ex2", **changes)
    g, o = d.grid.ids.index("g3_2"), d.grid.ids.index("g2_2")
    u = d.T[o, :2] - d.T[g, :2]
    xy = d.T[o, :2] + away * u / np.linalg.norm(u)
    p_o = on_mold(d, xy)
    return d, g, p_o, ContactState(placed=(o,), placed_at=(p_o,))


def test_a_landing_gripper_leaves_its_span_to_the_laid_ply_enough_fabric():
    """The mold under Example 2's edge (2,2)-(3,2) is concave: its section between the
    targets is longer than the 150 mm of fabric, more so with (2,2) placed 0.6 mm beyond
    its target (the 5.1 mm bridge of a plan that landed (3,2) on its target). The landing
    point is on the mold, within the shift cap of the target, and the section from it to
    (2,2) is no longer than the fabric (the span can sag onto the mold)."""
    d, g, p_o, state = ex2_last_gripper(0.6e-3)
    fabric = next(c.length for c in d.model.cables if c.kind == "edge"
                  and {c.a, c.b} == {g, d.grid.ids.index("g2_2")})
    assert mold_section(d, d.T[g], p_o) > fabric + 0.5e-3  # the premise: it would bridge
    aim = d.slack_aim(g, state)
    assert aim[2] == pytest.approx(float(d.surface.height(aim[None, :2])[0]), abs=1e-12)
    shift = float(np.linalg.norm(aim - d.T[g]))
    assert 0.5e-3 < shift <= d.settings.landing_slack_shift + 1e-9
    assert mold_section(d, aim, p_o) <= fabric + 1e-6


def test_the_landing_shift_is_capped_and_vanishes_with_slack():
    """With the cap at 0.2 mm the gripper lands 0.2 mm from its target (as far as the cap
    goes); with (2,2) placed 2 mm nearer than its target the span has fabric to spare and
    the gripper lands on its target; with the rule off, on its target too."""
    d, g, _, state = ex2_last_gripper(0.6e-3, landing_slack_shift=0.2e-3)
    assert np.linalg.norm(d.slack_aim(g, state)[:2] - d.T[g, :2]) == pytest.approx(0.2e-3)
    d, g, _, state = ex2_last_gripper(-2e-3)
    assert np.array_equal(d.slack_aim(g, state), d.T[g])
    d, g, _, state = ex2_last_gripper(0.6e-3, landing_slack_shift=0.0)
    assert np.array_equal(d.slack_aim(g, state), d.T[g])


@dataclass(frozen=True)
class _FakeCommit:
    state: ContactState
    newly_placed: tuple = ()


class _FakeEv:
    def __init__(self, depth, converged=True):
        self.max_penetration = depth
        self.converged = converged


def _moves_with(monkeypatch, commit_of):
    """Example 1's drape whose commits are fakes: ``commit_of(frac)`` is the evaluation of
    the commit after a move of ``frac`` of the way down 4 mm from the start (the state
    never changes, so no further round can help). Returns the drape and the move."""
    d = ex1()
    P0 = d.start.copy()
    P1 = P0 + np.array([0.0, 0.0, -4e-3])

    def fake_settle(P, state, ev):
        return _FakeCommit(state), commit_of(float(np.max(np.abs(P - P0))) / 4e-3)

    monkeypatch.setattr(d, "_settle", fake_settle)
    monkeypatch.setattr(d.model, "evaluate", lambda P, state: None)
    return d, P0, P1


def test_a_step_whose_commit_penetrates_is_shortened(monkeypatch):
    """``_settle_step`` keeps the longest of the move halvings whose committed ply
    penetrates at most PENETRATION_STEP_LIMIT (here: moves up to a quarter of the way),
    and the whole move when none does (the penetration is then the commit's own)."""
    deep = {"from": 0.3}
    d, P0, P1 = _moves_with(monkeypatch,
                            lambda frac: _FakeEv(2.5e-3 if frac > deep["from"] else 0.0))
    P, _commit, ev = d._settle_step(P0, P1, ContactState())
    assert np.allclose(P, P0 + 0.25 * (P1 - P0)) and ev.max_penetration == 0.0
    deep["from"] = -1.0  # every move penetrates
    P, _commit, ev = d._settle_step(P0, P1, ContactState())
    assert np.array_equal(P, P1) and ev.max_penetration == 2.5e-3


def test_a_step_whose_commit_does_not_converge_is_shortened(monkeypatch):
    """A committed ply without moment balance (``converged`` False) is no iterate either:
    ``_settle_step`` keeps the longest halving whose commit converges and does not
    penetrate (here a commit converges for moves up to 0.4 of the way and penetrates
    beyond 0.2: a quarter converges but penetrates, an eighth is kept), and the whole
    move when none converges."""
    bad = {"from": 0.4}
    d, P0, P1 = _moves_with(monkeypatch, lambda frac: _FakeEv(
        2.5e-3 if frac > 0.2 else 0.0, converged=frac <= bad["from"]))
    P, _commit, ev = d._settle_step(P0, P1, ContactState())
    assert np.allclose(P, P0 + 0.125 * (P1 - P0)) and ev.converged
    bad["from"] = -1.0  # no commit converges
    P, _commit, ev = d._settle_step(P0, P1, ContactState())
    assert np.array_equal(P, P1) and not ev.converged


def test_a_penetrating_commit_is_settled_further_before_the_step_is_cut(monkeypatch):
    """When one more commit round lays the penetrating fabric on the mold (Example 2's
    iteration 59), the whole move stands with that deeper commit."""
    d = ex1()
    P0 = d.start.copy()
    P1 = P0 + np.array([0.0, 0.0, -4e-3])
    once, twice = ContactState(placed=(0,), placed_at=((0.0, 0.0, 0.0),)), \
        ContactState(placed=(0, 1), placed_at=((0.0, 0.0, 0.0), (0.1, 0.0, 0.0)))

    def fake_settle(P, state, ev):
        nxt = {ContactState(): once, once: twice}.get(state, state)
        return _FakeCommit(nxt), _FakeEv(0.0 if nxt == twice else 2.5e-3)

    monkeypatch.setattr(d, "_settle", fake_settle)
    monkeypatch.setattr(d.model, "evaluate", lambda P, state: None)
    P, commit, ev = d._settle_step(P0, P1, ContactState())
    assert np.array_equal(P, P1) and commit.state == twice and ev.max_penetration == 0.0


@pytest.mark.parametrize(("arc", "offset"), [(4e-3, 1e-6), (6e-4, 0.0)])
def test_a_shortened_move_keeps_the_lower_bound_of_c(arc, offset):
    """Halving a move (``_limit_penetration``, ``_settle_step``) moves along a chord:
    a pair that turns at c_min,seg L apart at both ends comes closer on the way (the
    lower bound of (c) is not convex). ``_shortened`` keeps such a point in the elastic
    set of the iteration's constraints, next to the plain midpoint. Also for a short
    move (0.6 mm of arc from the bound itself: the midpoint 0.3 um inside it): the
    elastic set's tolerance is ``FEASIBILITY_TOL`` whatever the move's length (Example 2,
    session 14: a move cut to 1/64 kept a point 1.7 um inside the bound, its test's
    tolerance divided by the move's own length)."""
    d = ex1()
    P0 = d.start.copy()
    seg = next(sg for sg in d.constraints(P0, ContactState()).segments
               if sg.b >= 0 and not sg.relaxed)
    a, b, L = seg.a, seg.b, seg.length
    c_min = d.settings.c_min_seg
    # put b at c_min L (+ offset) from a, then turn it about a by ``arc``
    r = P0[b] - P0[a]
    r[:2] *= (c_min * L + offset) / np.linalg.norm(r)
    P0[b] = P0[a] + r
    turn = arc / np.linalg.norm(r[:2])
    c, s = np.cos(turn), np.sin(turn)
    P1 = P0.copy()
    P1[b, :2] = P0[a, :2] + np.array([[c, -s], [s, c]]) @ r[:2]
    d._cs = cs = d.constraints(P0, ContactState())
    dist = lambda P: float(np.linalg.norm(P[a] - P[b]))  # noqa: E731
    assert dist(P1) >= c_min * L
    plain = P0 + 0.5 * (P1 - P0)
    assert dist(plain) < c_min * L - 2 * FEASIBILITY_TOL, "the set-up must dip inside"
    P = d._shortened(P0, P1, 0.5)
    assert dist(P) >= c_min * L - FEASIBILITY_TOL
    x = lambda Q: Q[np.ix_(cs.free, cs.axes)].ravel()  # noqa: E731
    start = cs.evaluate(x(P0))[0]
    assert np.all(cs.evaluate(x(P))[0] >= np.minimum(start, 0.0) - 1e-9)
    assert np.max(np.abs(P - P0)) <= np.max(np.abs(plain - P0)) + 1e-12
    assert np.max(np.abs(P - plain)) < 1e-4
    d_off = ex1(elastic_steps=False)
    d_off._cs = cs
    assert np.array_equal(d_off._shortened(P0, P1, 0.5), plain)


@pytest.mark.parametrize(("left", "right", "placed", "join", "segments"), [
    (1.35e-6, None, True, 0.3e-3, 1),  # 2D run: 1.35 um short of a placed gripper
    (1.35e-6, None, True, 0.0, 2),  # without the rule (END_TOL 1 um) two segments
    (52e-6, 32e-6, False, 0.3e-3, 1),  # 2D run: either side of a free gripper
    (52e-6, 32e-6, False, 0.0, 2),
    (0.5e-3, 32e-6, False, 0.3e-3, 2),  # more fabric than ConTol left: two
])
def test_contact_ending_next_to_a_gripper_joins_it(left, right, placed, join, segments):
    """Intervals on the two cables of a 2D strip either side of its middle gripper, ending
    ``left`` and ``right`` [m of fabric] short of it (``right`` None: no interval there,
    the gripper is placed instead): one segment when that fabric is within ``join_fabric``
    (the drape passes ConTol), two otherwise."""
    d = kit("krogh2019-2d", "krogh2019-2d")
    (c0, c1) = [k for k, c in enumerate(d.model.cables) if 1 in (c.a, c.b)]
    L0, L1 = d.model.cables[c0].length, d.model.cables[c1].length
    mid = tuple(float(v) for v in d.T[1])
    assert (d.model.cables[c0].b, d.model.cables[c1].a) == (1, 1)
    ivs = [ContactInterval(c0, 0.2 * L0, L0 - left, on_mold(d, d.T[0]), mid)]
    if right is not None:
        ivs.append(ContactInterval(c1, right, 0.5 * L1, mid, on_mold(d, d.T[2])))
    state = ContactState(placed=(1,) if placed else (), placed_at=(mid,) if placed else (),
                         intervals=tuple(ivs))
    assert len(contact_segments(d.model, state, join_fabric=join)) == segments
