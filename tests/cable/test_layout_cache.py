"""The per-layout caches of the ply model change how fast it evaluates, never the answer.

``PlyModel._joint_pattern`` (the scatter of the joint Newton), the end-slope and diagonal
indices are built once per layout and reused; an evaluation with every cache emptied must
give what one with warm caches gives, bit for bit, and the vectorised interpolation of the
diagonal post-processing must be ``np.interp``.
"""

from __future__ import annotations

import itertools

import numpy as np

from flexplan.cable.ply_model import LAYOUT_CACHE, PlyModel, _points_at
from tests.cable.test_warm_and_batch import linear_states, same


def test_points_at_is_np_interp_row_by_row():
    rng = np.random.default_rng(3)
    s = np.cumsum(rng.uniform(0.0, 0.02, size=(7, 33)), axis=1)
    s[:, 0] = 0.0
    s[2, 5] = s[2, 4]  # a zero-length segment
    pts = rng.normal(size=(7, 33, 3))
    target = np.concatenate([0.5 * s[:5, -1], [s[5, 10], s[6, -1] + 1.0]])
    got = _points_at(pts, s, target)
    want = np.array([[np.interp(t, s[i], pts[i, :, k]) for k in range(3)]
                     for i, t in enumerate(target)])
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)


def test_cached_patterns_do_not_change_an_evaluation():
    """Example 2's straight-line drape in contact, with re-hung diagonals: a warm
    evaluation with the layout's caches emptied equals one with them built."""
    problem, states = linear_states("krogh2019-3d", "krogh2019-ex2", 4)
    model = PlyModel(problem.ply, problem.surface)
    P, state = next((P, s) for P, s in states if s.intervals
                    and len(model.layout(s).whole_diagonal_cells))
    model.evaluate(P, state)
    start = dict(model._warm), dict(model._warm_halves)
    lay = model.layout(state)
    P1 = P + np.random.default_rng(0).normal(scale=2e-6, size=P.shape)
    model.evaluate(P1, state)  # builds the caches
    model._warm, model._warm_halves = dict(start[0]), dict(start[1])
    warm = model.evaluate(P1, state)
    assert any(isinstance(k, tuple) and k[0] == "joint" for k in lay.cache), \
        "the warm evaluation must have used a cached joint pattern"
    # the same warm start again, with every cache emptied
    model._warm, model._warm_halves = dict(start[0]), dict(start[1])
    lay.cache.clear()
    model._lengths.clear()
    model._patterns.clear()
    fresh = model.evaluate(P1, state)
    assert warm.converged and fresh.converged
    assert warm.replaced.any(), "the set-up must re-hang a diagonal"
    for name in ("H", "points", "tilt", "end_slopes", "gap", "crossover_gap"):
        np.testing.assert_array_equal(getattr(warm, name), getattr(fresh, name), err_msg=name)
    assert [(f.span, f.end, f.angle) for f in warm.fronts] == \
        [(f.span, f.end, f.angle) for f in fresh.fronts]


def test_a_model_keeps_the_layouts_of_its_last_states():
    """Layouts (with their joint Newton patterns, ~25 MB a state in the 6x4 kit's batch
    replicas) are kept for the last ``LAYOUT_CACHE`` contact states only; a state
    evaluated again after its layout was dropped gets the same layout, and from the same
    warm start the same evaluation (to the solvers' tolerances)."""
    problem, states = linear_states("krogh2019-3d", "krogh2019-ex2", 1)
    distinct = list({s: (P, s) for P, s in states}.values())
    assert len(distinct) > LAYOUT_CACHE + 1
    model = PlyModel(problem.ply, problem.surface)
    for P, s in distinct:
        model.evaluate(P, s)
    assert len(model._layouts) == LAYOUT_CACHE
    assert list(model._layouts) == [s for _, s in distinct[-LAYOUT_CACHE:]]
    P, s = distinct[1]
    fresh = PlyModel(problem.ply, problem.surface)
    for name in ("cable", "s0", "s1", "grip", "fixed", "is_fixed", "edge"):
        np.testing.assert_array_equal(getattr(model.layout(s), name),
                                      getattr(fresh.layout(s), name), err_msg=name)
    fresh._warm = {k: v for k, v in model._warm.items() if k[0] == s}
    same(model.evaluate(P, s), fresh.evaluate(P, s))


def test_layouts_of_one_structure_share_their_patterns():
    """Consecutive contact states of Example 2's straight-line drape whose layouts have
    the same span ends (only where the fronts lie differs) get one joint Newton pattern:
    the second state's evaluation builds none, and equals, bit for bit, the same
    evaluation with the shared patterns emptied (each layout then builds its own)."""
    problem, states = linear_states("krogh2019-3d", "krogh2019-ex2", 1)
    model = PlyModel(problem.ply, problem.surface)

    def structure(s):
        lay = model.layout(s)
        return lay.grip.tobytes(), lay.is_fixed.tobytes(), lay.edge.tobytes()

    pairs = [(a, b) for a, b in itertools.pairwise(states)
             if a[1] != b[1] and a[1].intervals and structure(a[1]) == structure(b[1])]
    assert pairs, "the drape must have two states with layouts of one structure"
    (P0, s0), (P1, s1) = pairs[0]
    model.evaluate(P0, s0)
    model.evaluate(P1, s0)  # s1's first evaluation starts from the state just solved
    built = len(model._patterns)
    shared = model.evaluate(P1, s1)
    lay1 = model.layout(s1)
    assert any(isinstance(k, tuple) and k[0] == "joint" for k in lay1.cache)
    assert len(model._patterns) == built, "the second layout must reuse the first's pattern"
    again = PlyModel(problem.ply, problem.surface)
    again.evaluate(P0, s0)
    again.evaluate(P1, s0)
    again._patterns.clear()
    own = again.evaluate(P1, s1)
    for name in ("H", "points", "tilt", "end_slopes", "gap"):
        np.testing.assert_array_equal(getattr(shared, name), getattr(own, name), err_msg=name)
