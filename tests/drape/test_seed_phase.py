"""The 3D seed phase (beyond the paper, see ``DrapeSettings.seed_descent`` and
``flexplan.cable.advance.SeedPatch``) and the smoothing of the objective's kinks.

Example 1 (paper Fig. 17) is the case that needs them: the mold rises 6.5 mm from the
seed target (1,1) towards (1,2) and 3.6 mm along the cell diagonal, so the sagging ply
touches that ridge before the seed gripper lands.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexplan.cable.advance import SeedPatch, contact_segments
from flexplan.cable.contact import ContactInterval, ContactState
from flexplan.config import load_problem
from flexplan.drape.incremental import _Drape, _hinge
from flexplan.targets import compute_targets

ROOT = Path(__file__).resolve().parents[2]


def ex1(**changes) -> _Drape:
    problem = load_problem(ROOT / "molds/krogh2019-3d.yaml", ROOT / "plies/krogh2019-ex1.yaml")
    problem = replace(problem, settings=replace(problem.settings, **changes))
    return _Drape(problem, compute_targets(problem), None)


def test_the_example_1_mold_rises_from_the_seed_target():
    """The premise: the mold between (1,1) and (1,2) is higher than both targets."""
    d = ex1()
    a, b = d.T[d.seed], d.T[d.grid.ids.index("g1_2")]
    xy = a[:2] + np.linspace(0, 1, 21)[:, None] * (b[:2] - a[:2])
    assert d.surface.height(xy).max() > a[2] + 5e-3


def test_seed_gripper_descends_straight_onto_its_target_by_the_move_limit():
    d = ex1()
    s = d.settings
    state = ContactState()
    P = d.start.copy()
    # the others 80% of the way from the seed to their targets: slack spans (a taut one
    # would shorten the move, see test_approach.py)
    P[np.arange(d.grid.count) != d.seed] = (d.T[d.seed] + 0.8 * (d.T - d.T[d.seed]))[
        np.arange(d.grid.count) != d.seed]
    Q, held = d.approach(P, state, "seed")
    assert d.seed in held
    others = [g for g in range(d.grid.count) if g != d.seed]
    np.testing.assert_array_equal(Q[others], P[others])
    step = Q[d.seed] - P[d.seed]
    assert np.max(np.abs(step)) == pytest.approx(s.move_limit, rel=1e-12)
    to_target = d.T[d.seed] - P[d.seed]
    assert np.linalg.norm(np.cross(step, to_target)) < 1e-12 * np.linalg.norm(to_target)
    assert np.dot(step, to_target) > 0
    # repeated, it lands on its target: no floor for the seed (its own contact is wanted);
    # the last approach_radius goes down the normal
    n = d.surface.normal(d.T[d.seed : d.seed + 1, :2])[0]
    for _ in range(40):
        R, _ = d.approach(Q, state, "seed")
        if np.linalg.norm(Q[d.seed] - d.T[d.seed]) <= s.approach_radius:
            off = lambda X: np.linalg.norm(np.cross(X - d.T[d.seed], n))  # noqa: E731
            assert off(R[d.seed]) <= off(Q[d.seed]) + 1e-15
        Q = R
    np.testing.assert_allclose(Q[d.seed], d.T[d.seed], atol=1e-12)


def test_seed_descent_only_in_the_3d_seed_phase_and_when_enabled():
    d = ex1()
    state = ContactState()
    P = d.start.copy()
    assert d.approach(P, state, "drape")[1] == frozenset()
    placed = ContactState(placed=(d.seed,), placed_at=(tuple(d.T[d.seed]),))
    assert d.seed not in d.approach(P, placed, "seed")[1]
    off = ex1(seed_descent=False)
    assert off.approach(P, state, "seed")[1] == frozenset()


def _interval(d: _Drape, cable: int, s0: float, s1: float) -> ContactInterval:
    c = d.model.cables[cable]
    a, b = d.T[c.a], d.T[c.b]
    pts = [a + (b - a) * (s / c.length) for s in (s0, s1)]
    return ContactInterval(cable, s0, s1, tuple(pts[0]), tuple(pts[1]))


def test_seed_patch_joins_nearby_contact_on_the_seed_cables_only():
    d = ex1()
    by_ends = {(c.a, c.b): k for k, c in enumerate(d.model.cables)}
    g12, g21, g22 = (d.grid.ids.index(i) for i in ("g1_2", "g2_1", "g2_2"))
    edge, diag = by_ends[(d.seed, g12)], by_ends[(d.seed, g22)]
    other = by_ends[(g21, g22)]
    patch = SeedPatch(d.seed, tuple(d.T[d.seed]), 40e-3)
    near = ContactState(intervals=(_interval(d, edge, 3e-3, 33e-3),
                                   _interval(d, diag, 27e-3, 58e-3)))
    assert len(contact_segments(d.model, near)) == 2  # the cable net alone: two segments
    assert len(contact_segments(d.model, near, patch=patch)) == 1
    far = ContactState(intervals=(_interval(d, edge, 3e-3, 33e-3),
                                  _interval(d, diag, 90e-3, 120e-3)))
    assert len(contact_segments(d.model, far, patch=patch)) == 2  # 90 mm out: not the patch
    elsewhere = ContactState(intervals=(_interval(d, edge, 3e-3, 33e-3),
                                        _interval(d, other, 0.0, 20e-3)))
    assert len(contact_segments(d.model, elsewhere, patch=patch)) == 2  # not a seed cable
    placed = ContactState(placed=(d.seed,), placed_at=(tuple(d.T[d.seed]),),
                          intervals=near.intervals)
    assert len(contact_segments(d.model, placed, patch=patch)) == 1
    assert len(contact_segments(d.model, placed)) == 3


def test_settle_only_lays_fabric_down_and_conserves_it():
    """``_settle`` commits the contact of the ply at rest: the contact only grows, the
    evaluation it returns is that of its state, and every cable keeps its fabric."""
    d = ex1()
    P = d.start.copy()
    P[:, 2] = d.T[:, 2] + 8e-3  # every gripper 8 mm above its target: the ply touches
    state = ContactState()
    ev = d.model.evaluate(P, state)
    assert ev.gap.min() < d.settings.con_tol
    commit, ev2 = d._settle(P, state, ev)
    assert commit.state.intervals
    np.testing.assert_array_equal(ev2.positions, P)
    again, _ = d._settle(P, commit.state, d.model.evaluate(P, commit.state))
    laid = lambda st: sum(iv.s1 - iv.s0 for iv in st.intervals)  # noqa: E731
    assert laid(again.state) >= laid(commit.state) - 1e-12
    np.testing.assert_array_equal(d.model.evaluate(P, commit.state).points, ev2.points)
    for k, cable in enumerate(d.model.cables):
        spans = ev2.fabric[(ev2.layout.cable == k) & ~ev2.replaced]
        on = sum(iv.s1 - iv.s0 for iv in commit.state.on_cable(k))
        length = commit.state.frozen_length(k) or cable.length
        if not ev2.replaced[ev2.layout.cable == k].any():
            assert spans.sum() + on == pytest.approx(length, abs=1e-12)


@pytest.mark.parametrize("delta", [1e-4, 1e-3])
def test_hinge_is_c1_and_tends_to_max(delta):
    x = np.linspace(-3 * delta, 3 * delta, 6001)
    h = _hinge(x, delta)
    assert np.all(h >= 0) and np.all(h <= np.maximum(x, 0) + 1e-18)
    assert np.max(np.maximum(x, 0) - h) == pytest.approx(delta / 2)
    dh = np.gradient(h, x)
    assert np.max(np.abs(np.diff(dh))) < 5 * (x[1] - x[0]) / delta  # no jump in slope
    np.testing.assert_allclose(_hinge(np.array([-1.0, 10 * delta]), delta), [0, 9.5 * delta])
