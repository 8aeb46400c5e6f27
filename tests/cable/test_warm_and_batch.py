"""Warm-started and batched evaluations of the ply model equal cold, single ones.

The joint (H, tilt) Newton from a warm start must find the answer of the nested solve
from scratch, also with taut spans and with grippers held at the tilt limit, and
``evaluate_batch`` must give each copy what ``evaluate`` gives it (the optimizer's
finite-difference gradients use it)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flexplan.cable import ply_model
from flexplan.cable.contact import ContactState
from flexplan.cable.ply_model import PlyModel
from flexplan.config import load_problem
from flexplan.drape.incremental import plan_drape
from tests.cable.test_ply_model import MAT_2D, flat, moment_residual, ply

ROOT = Path(__file__).resolve().parents[2]


def same(a, b, *, atol: float = 1e-9) -> None:
    """Two evaluations agree: spans, shapes, tilts, fronts, flags."""
    assert a.converged == b.converged
    assert a.H.shape == b.H.shape
    np.testing.assert_array_equal(a.taut, b.taut)
    np.testing.assert_array_equal(a.tilt_limited, b.tilt_limited)
    slack = ~a.taut
    np.testing.assert_allclose(a.H[slack], b.H[slack], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(a.points, b.points, atol=atol, rtol=0)
    np.testing.assert_allclose(a.tilt, b.tilt, atol=1e-8, rtol=0)
    np.testing.assert_allclose(a.crossover_gap, b.crossover_gap, atol=atol, rtol=0)
    assert len(a.fronts) == len(b.fronts)
    assert a.front_angle_sum == pytest.approx(b.front_angle_sum, abs=1e-8)
    assert a.penetration == pytest.approx(b.penetration, abs=1e-9)


def warm_then(model: PlyModel, P0: np.ndarray, P1: np.ndarray, state=None):
    """Evaluate at ``P0`` (sets the warm start), then at ``P1``; the second evaluation."""
    model.evaluate(P0, state)
    before = model.fast_solves
    ev = model.evaluate(P1, state)
    return ev, model.fast_solves - before


def test_warm_start_with_a_taut_span_matches_the_cold_solve():
    """A strip pulled straight between two grippers (chord = fabric): the joint Newton keeps
    the taut span as a chord and balances the rest, as the nested solve does."""
    p = ply(3, 1, 0.1, MAT_2D)
    surf = flat(2, -1.0)
    P0 = np.array([[0.0, 0, 0.05], [0.1, 0, 0.05], [0.17, 0, 0.04]])
    P1 = P0 + np.array([[0.0, 0, 0], [2e-6, 0, 1e-6], [1e-6, 0, -2e-6]])
    warm, fast = warm_then(PlyModel(p, surf), P0, P1)
    cold = PlyModel(p, surf).evaluate(P1)
    assert warm.taut.any(), "the set-up must have a taut span"
    assert fast == 1, "the warm evaluation must take the joint Newton"
    same(warm, cold)


def test_warm_start_holds_a_gripper_at_the_tilt_limit():
    """The end grippers of a strip whose middle sits far below need more than 40 deg; a
    warm start keeps them held at the limit (joint Newton) as the cold solve does."""
    p = ply(3, 1, 0.08, MAT_2D)
    surf = flat(2, -1.0)
    P0 = np.array([[0.0, 0, 0.06], [0.04, 0, 0.0], [0.08, 0, 0.06]])
    cold = PlyModel(p, surf).evaluate(P0)
    assert cold.converged and cold.tilt_limited.any(), "the set-up must hold a gripper"
    model = PlyModel(p, surf)
    again, fast = warm_then(model, P0, P0)
    assert fast == 1
    same(again, cold)
    # nearby, the hold stays and the free gripper balances (re-solved independently)
    P1 = P0 + np.array([[1e-5, 0, 0], [0, 0, 2e-5], [-1e-5, 0, 1e-5]])
    warm = model.evaluate(P1)
    assert warm.converged
    np.testing.assert_array_equal(warm.tilt_limited, cold.tilt_limited)
    assert warm.max_tilt == pytest.approx(math.radians(40), abs=1e-9)
    res = moment_residual(model, warm)[~warm.tilt_limited]
    assert np.max(np.abs(res)) < 1e-8 * model.material.EI / 0.08


def test_a_hold_is_released_when_the_balance_pulls_back():
    """From a warm start at the limit, a configuration that needs no hold any more must
    come back balanced (not stuck at the limit): the release test of the joint Newton."""
    p = ply(3, 1, 0.08, MAT_2D)
    surf = flat(2, -1.0)
    P0 = np.array([[0.0, 0, 0.06], [0.04, 0, 0.0], [0.08, 0, 0.06]])
    P1 = np.array([[0.0, 0, 0.06], [0.079, 0, 0.06], [0.158, 0, 0.06]])
    warm, _ = warm_then(PlyModel(p, surf), P0, P1)
    cold = PlyModel(p, surf).evaluate(P1)
    assert not cold.tilt_limited.any()
    same(warm, cold)


def linear_states(mold: str, ply_file: str, every: int):
    problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply_file}.yaml")
    plan = plan_drape(problem, strategy="linear")
    w = plan.waypoints
    return problem, [(w[k].positions, w[k - 1].state) for k in range(1, len(w), every)]


def perturbed(problem, P: np.ndarray, rng: np.random.Generator, k: int = 4) -> np.ndarray:
    """``k`` copies of positions ``P`` moved by ~1 um (in the plane of a 2D problem)."""
    Ps = P[None] + 1e-6 * rng.standard_normal((k, *P.shape))
    if problem.surface.dim == 2:
        Ps[:, :, 1] = 0.0
    return Ps


@pytest.mark.parametrize("kit", [("krogh2019-2d", "krogh2019-2d", 6),
                                 ("krogh2019-3d", "krogh2019-ex2", 12)])
@pytest.mark.parametrize("scale", [1e-6, 1e-4])
def test_batch_equals_single_evaluations(kit, scale):
    """Along the paper's straight-line drapes (2D and Example 2, with contact, placed
    grippers, re-hung diagonals): B perturbed copies evaluated together equal the copies
    evaluated one by one from the same warm start."""
    problem, states = linear_states(*kit)
    rng = np.random.default_rng(7)
    checked = 0
    for P, state in states:
        model = PlyModel(problem.ply, problem.surface)
        model.evaluate(P, state)
        if model._warm.get((state, "tilt")) is None:
            continue
        warm = dict(model._warm)
        Ps = P[None] + scale * rng.standard_normal((5, *P.shape))
        if problem.surface.dim == 2:
            Ps[:, :, 1] = 0.0
        batch = model.evaluate_batch(Ps, state)
        assert model._warm == warm, "a batch must leave the warm start as it was"
        for Pk, ev in zip(Ps, batch, strict=True):
            single = PlyModel(problem.ply, problem.surface)
            single._warm = dict(warm)
            same(ev, single.evaluate(Pk, state))
        checked += 1
    assert checked >= 5


def test_a_batch_without_the_nested_solve_leaves_out_only_what_the_joint_newton_left():
    """``nested=False`` (the optimizer's first try of a gradient): a copy whose joint
    Newton does not finish comes back as None, and the rest are what the batch with the
    nested solve gives them. Copies 0.1 mm off an Example 2 state: some of each."""
    problem, states = linear_states("krogh2019-3d", "krogh2019-ex2", 12)
    rng = np.random.default_rng(3)
    left = kept = 0
    for P, state in states:
        model = PlyModel(problem.ply, problem.surface)
        model.evaluate(P, state)
        if model._warm.get((state, "tilt")) is None:
            continue
        Ps = P[None] + 1e-4 * rng.standard_normal((6, *P.shape))
        before = model.batch_fast
        lean = model.evaluate_batch(Ps, state, predict=False, nested=False)
        finished = model.batch_fast - before
        full = model.evaluate_batch(Ps, state, predict=False)
        assert sum(ev is not None for ev in lean) == finished
        for a, b in zip(lean, full, strict=True):
            if a is not None:
                same(a, b, atol=1e-12)
        left += lean.count(None)
        kept += finished
    assert left > 0 and kept > 0, "the set-up must have copies of both kinds"


def test_batch_without_warm_start_falls_back_to_single_evaluations():
    p = ply(3, 2)
    model = PlyModel(p, flat(3))
    P = np.array([((i - 1) * 0.146, (j - 1) * 0.146, 0.08) for i, j in p.grid.index])
    Ps = P[None] + 1e-4 * np.random.default_rng(1).standard_normal((3, *P.shape))
    batch = model.evaluate_batch(Ps, ContactState())
    for Pk, ev in zip(Ps, batch, strict=True):
        same(ev, PlyModel(p, flat(3)).evaluate(Pk), atol=1e-8)


def _one_span_set_up(z11: float = 0.1):
    """A 2x2 ply whose (1,1)-(2,1) edge is drawn taut: grippers (1,1) and (2,1) keep one
    slack edge span each, along y."""
    p = ply(2, 2)
    P = np.array([[0.0, 0.0, z11], [0.15, 0.0, 0.1], [0.0, 0.148, 0.095], [0.148, 0.148, 0.09]])
    return p, P


def test_a_gripper_with_one_slack_edge_span_does_not_tilt_across_it():
    """Its moment balance acts along that span only; across it the tilt is zero (the
    limit of any bellows stiffness), whatever the evaluation before was."""
    p, P1 = _one_span_set_up()
    P0 = P1 + np.array([[0.0, 0.0, 0.0], [-0.005, 0.003, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    cold = PlyModel(p, flat(3, -1.0)).evaluate(P1)
    assert cold.converged
    assert cold.taut[0], "span (1,1)-(2,1) must be taut"
    for g, other in ((0, 2), (1, 3)):  # (1,1), (2,1): their slack edge runs to (1,2), (2,2)
        e = P1[other, :2] - P1[g, :2]
        e /= np.linalg.norm(e)
        assert abs(e[0] * cold.tilt[g, 1] - e[1] * cold.tilt[g, 0]) < 1e-12
    model = PlyModel(p, flat(3, -1.0))
    first = model.evaluate(P0)
    assert not first.taut[0] and abs(first.tilt[0, 0]) > 1e-3, "P0 tilts (1,1) across y"
    warm = model.evaluate(P1)
    same(warm, cold)
    res = moment_residual(model, warm)  # re-solved independently: balanced
    assert np.max(np.abs(res)) < 1e-8 * model.material.EI / 0.15


@pytest.mark.parametrize("drop", [0.0, 0.01, 0.02])
def test_a_near_taut_span_stops_the_nested_solve_at_its_round_off_floor(drop):
    """A strip whose second span has 3 nm of fabric over its chord (H ~ 4 kN, |dlength/dH|
    ~ 4e-12 m/N): the length tolerance (1e-13 m) leaves H uncertain by ~0.03 N, so the
    moment residual cannot fall below ~1e-10 N m, far above its tolerance (1e-14 N m here).
    The nested solve creeps down to that floor and stops there, flagged not converged (the
    optimizer's penalty on such evaluations keeps plans off near-taut edges: accepting
    them as converged made plans no better, see benchmarks/HISTORY.md, session 20), and
    counts it as ended at the floor; the answer is balanced to that floor by an
    independent re-solve. A clearly slack strip converges."""
    p = ply(3, 1, 0.1, MAT_2D)

    def strip(slack):
        chord = 0.1 - slack
        return np.array([[0.02, 0, 0.04], [0.1, 0, 0.05],
                         [0.1 + math.sqrt(chord**2 - drop**2), 0, 0.05 - drop]])

    model = PlyModel(p, flat(2, -1.0))
    ev = model.evaluate(strip(3e-9))
    assert not ev.taut.any() and ev.H[1] > 3000.0, "span 2 must be slack and near taut"
    assert not ev.converged
    assert set(model.nested_exits) <= {"no descent at the floor", "out of steps at the floor"}
    assert sum(model.nested_exits.values()) == 1
    free = ~ev.tilt_limited
    assert np.max(np.abs(moment_residual(model, ev)[free])) < 1e-9
    slack = PlyModel(p, flat(2, -1.0))
    assert slack.evaluate(strip(1e-3)).converged
    assert dict(slack.nested_exits) == {"converged": 1}


def test_warm_start_from_a_taut_span_that_went_slack():
    """A span taut in the warm start (H = TAUT_H) and slack now: the joint Newton starts
    it from the parabola, solves (no fallback) and matches the cold solve."""
    p, P0 = _one_span_set_up()
    P1 = P0 + np.array([[0.0, 0.0, 0.0], [-5e-4, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    warm, fast = warm_then(PlyModel(p, flat(3, -1.0)), P0, P1)
    cold = PlyModel(p, flat(3, -1.0)).evaluate(P1)
    assert cold.converged and not cold.taut[0], "span (1,1)-(2,1) must be slack now"
    assert fast == 1, "the joint Newton must take it"
    same(warm, cold)


def test_the_batch_predictor_starts_a_trial_point_next_to_its_answer():
    """After a finite-difference batch around P (as the optimizer's gradient), a trial
    point a millimetre away starts from the first-order prediction: its error in H and
    tilt is below the plain warm start's, and the evaluation equals one from the plain
    warm start (the prediction changes where Newton starts, not where it ends)."""
    problem, states = linear_states("krogh2019-3d", "krogh2019-ex2", 12)
    P, state = states[2]
    model = PlyModel(problem.ply, problem.surface)
    model.evaluate(P, state)
    warm = dict(model._warm)
    free = [g for g in range(len(P)) if not state.is_placed(g)]
    steps = []
    for g in free:
        for ax in range(3):
            Q = P.copy()
            Q[g, ax] += 1e-6
            steps.append(Q)
    model.evaluate_batch(np.array(steps), state)
    pred = model._predictors.get(state)
    assert pred is not None
    rng = np.random.default_rng(3)
    T = P.copy()
    T[free] += 1e-3 * rng.uniform(-1.0, 1.0, (len(free), 3))
    H_pred, tilt_pred = pred.predict(T)
    plain = PlyModel(problem.ply, problem.surface)
    plain._warm = dict(warm)
    ref = plain.evaluate(T, state)
    n1 = len(warm[(state, "H")])
    slack = ~ref.taut[:n1]
    err_pred = np.max(np.abs(H_pred - ref.H[:n1])[slack] / np.abs(ref.H[:n1][slack]))
    err_warm = np.max(np.abs(warm[(state, "H")] - ref.H[:n1])[slack] / np.abs(ref.H[:n1][slack]))
    # first order in H itself, which is far from linear in the positions near taut
    # spans: measured 0.14 against 0.34 of the warm start here
    assert err_pred < 0.5 * err_warm
    tilt_err = np.max(np.abs(tilt_pred - ref.tilt))
    assert tilt_err < 0.5 * np.max(np.abs(warm[(state, "tilt")] - ref.tilt))
    before = model.predicted_solves
    same(model.evaluate(T, state), ref)
    assert model.predicted_solves == before + 1


def test_a_second_batch_leaves_the_predictor_and_the_warm_start_alone():
    """``predict=False`` (the optimizer's backward copies after a forward batch): the
    predictor of the first batch and the warm start stay as they were, and each copy, a
    single one included (a batch of one), equals ``evaluate`` from that warm start."""
    problem, states = linear_states("krogh2019-3d", "krogh2019-ex2", 12)
    P, state = states[2]
    model = PlyModel(problem.ply, problem.surface)
    model.evaluate(P, state)
    rng = np.random.default_rng(5)
    model.evaluate_batch(P[None] + 1e-6 * rng.standard_normal((6, *P.shape)), state)
    pred, warm = model._predictors[state], dict(model._warm)
    for k in (1, 2):
        Ps = P[None] - 1e-6 * rng.standard_normal((k, *P.shape))
        before = model.evaluations
        batch = model.evaluate_batch(Ps, state, predict=False)
        assert model.evaluations == before + k
        assert model._predictors[state] is pred
        assert model._warm.keys() == warm.keys()
        assert all(np.array_equal(model._warm[key], warm[key]) for key in warm)
        for Pk, ev in zip(Ps, batch, strict=True):
            single = PlyModel(problem.ply, problem.surface)
            single._warm = dict(warm)
            same(ev, single.evaluate(Pk, state))


def test_a_warm_start_beyond_the_tilt_limit_gives_the_cold_answer():
    """A start that lies beyond the 40 deg limit (as a first-order prediction may, for a
    held gripper or a free one) must not leave any tilt there: the evaluation equals the
    cold solve, held grippers on the limit. (Example 1 planned a 58.9 deg tilt from such a
    prediction, session 8.)"""
    p = ply(3, 1, 0.08, MAT_2D)
    surf = flat(2, -1.0)
    P0 = np.array([[0.0, 0, 0.06], [0.04, 0, 0.0], [0.08, 0, 0.06]])
    cold = PlyModel(p, surf).evaluate(P0)
    assert cold.tilt_limited.any()
    model = PlyModel(p, surf)
    model.evaluate(P0)
    state = ContactState()
    model._warm[(state, "tilt")] = 3.0 * model._warm[(state, "tilt")]
    before = model.fast_solves
    ev = model.evaluate(P0)
    assert model.fast_solves == before + 1, "the joint Newton must take it"
    assert ev.max_tilt <= math.radians(40) + 1e-12
    same(ev, cold)


def test_a_new_contact_state_continues_from_the_last_solved_one():
    """The first evaluation of a contact state right after another state was solved at the
    same positions (a commit) starts from that solution (``_inherited_start``). Where the
    equilibrium is unique (tension) it ends where the cold solve from scratch ends; where
    a compressed span has several (Fig. 13), it stays on the branch the ply was on, while
    the cold solve from level grippers jumps (measured along Example 2's straight-line
    drape: tilt jumps of 0.02 against 0.5-0.8 at the same commits, the cold solve often
    unconverged)."""
    problem = load_problem(ROOT / "molds/krogh2019-3d.yaml", ROOT / "plies/krogh2019-ex2.yaml")
    w = plan_drape(problem, strategy="linear").waypoints
    model = PlyModel(problem.ply, problem.surface)
    inherited, equal, cold_jumps, jumps = 0, 0, [], []
    for k in range(1, len(w)):
        if w[k].state == w[k - 1].state or not w[k].state.intervals:
            continue
        prev = model.evaluate(w[k].positions, w[k - 1].state)
        before = model.inherited_solves
        ev = model.evaluate(w[k].positions, w[k].state)
        if model.inherited_solves == before:
            continue
        inherited += 1
        assert ev.converged
        cold = PlyModel(problem.ply, problem.surface).evaluate(w[k].positions, w[k].state)
        free = ev.layout.free_grippers
        jump = np.max(np.abs(ev.tilt[free] - prev.tilt[free]), initial=0.0)
        jump_cold = np.max(np.abs(cold.tilt[free] - prev.tilt[free]), initial=0.0)
        if np.array_equal(ev.tilt_limited, cold.tilt_limited):
            assert jump <= jump_cold + 1e-9
        if (np.max(np.abs(ev.tilt - cold.tilt)) < 1e-6
                and np.allclose(ev.H, cold.H, rtol=1e-5, atol=1e-6)):
            same(ev, cold, atol=1e-8)
            equal += 1
        jumps.append(jump)
        cold_jumps.append(jump_cold)
    assert inherited >= 20 and equal >= 10
    assert max(cold_jumps) > 0.3, "the set-up must have a branch the cold solve leaves"
    assert np.median(jumps) < 0.05


def test_a_batch_in_chunks_equals_the_batch_in_one(monkeypatch):
    """Example 2's straight-line drape in contact: a batch solved in chunks of copies
    (``BATCH_SPANS``, which keeps large plies' batches small in memory) gives every copy
    what the batch in one piece gives it, and the predictor learns from all copies."""
    problem, states = linear_states("krogh2019-3d", "krogh2019-ex2", 12)
    P, state = next((P, s) for P, s in states if s.intervals)
    Ps = P[None] + 1e-5 * np.random.default_rng(4).standard_normal((18, *P.shape))

    def batch():
        model = PlyModel(problem.ply, problem.surface)
        model.evaluate(P, state)
        return model, model.evaluate_batch(Ps, state)

    whole_model, whole = batch()
    n1 = len(whole_model.layout(state).cable)
    monkeypatch.setattr(ply_model, "BATCH_SPANS", 4 * n1)
    chunked_model, chunked = batch()
    assert set(whole_model._replicas) == {18}
    assert set(chunked_model._replicas) == {3, 4}  # at most 4 each: 4, 4, 4, 3, 3
    assert chunked_model.evaluations == whole_model.evaluations
    for a, b in zip(chunked, whole, strict=True):
        same(a, b)
    pa, pb = chunked_model._predictors[state], whole_model._predictors[state]
    assert pa.d_pos.shape == pb.d_pos.shape == (18, P.size)
    np.testing.assert_allclose(pa.d_force, pb.d_force, atol=1e-9)
    np.testing.assert_allclose(pa.dtilt, pb.dtilt, atol=1e-9)
    # every chunk size makes a replica; the model keeps the last REPLICA_CACHE of them
    for per in (2, 5, 6, 9):  # chunks of 2; 5, 5, 4, 4; 6; 9 copies
        monkeypatch.setattr(ply_model, "BATCH_SPANS", per * n1)
        for a, b in zip(chunked_model.evaluate_batch(Ps, state), whole, strict=True):
            same(a, b)
    assert ply_model.REPLICA_CACHE == 4
    assert list(chunked_model._replicas) == [2, 5, 6, 9]


def test_the_warm_start_cache_drops_the_least_recently_solved_state_only():
    """A model keeps the warm starts of ``WARM_CACHE`` contact states. Past that, the
    state solved least recently goes (with its predictor), never the one just solved:
    emptying the whole cache once dropped it too, and every later evaluation of that
    state then started cold from level grippers (Example 1: 239 nested solves in a row,
    a third of the plan's time). A strip in tension, whose warm evaluations take the joint
    Newton, under many distinct states (frozen lengths of a cable the strip does not
    have: they change the key, not the ply)."""
    p = ply(3, 1, 0.1, MAT_2D)
    model = PlyModel(p, flat(2, -1.0))
    P0 = np.array([[0.0, 0, 0.05], [0.1, 0, 0.045], [0.2, 0, 0.05]])
    P1 = P0 + np.array([[1e-6, 0, 0], [0, 0, 2e-6], [-1e-6, 0, 1e-6]])
    cap = ply_model.WARM_CACHE
    states = [ContactState(frozen_lengths=((99, 1.0 + k),)) for k in range(cap + 6)]
    order: list = []  # the states by when they were last solved, as the model should keep
    for k, s in enumerate(states):
        model.evaluate(P0, s)
        order = [*(st for st in order if st != s), s][-cap:]
        if k == cap - 1:  # the first state solved again becomes the most recent
            model.evaluate(P0, states[0])
            order = [*order[1:], states[0]]
        assert list(dict.fromkeys(st for st, _ in model._warm)) == order
    assert states[0] in order and states[1] not in order
    assert all((s, name) in model._warm for s in order for name in ply_model.WARM_FIELDS)
    before = model.fast_solves
    model.evaluate(P1, order[0])
    assert model.fast_solves == before + 1, "a kept state's next evaluation starts warm"
    # a dropped state starts cold again, and its answer is the cold solve's
    same(model.evaluate(P1, states[1]), PlyModel(p, flat(2, -1.0)).evaluate(P1))
