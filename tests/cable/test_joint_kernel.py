"""The joint Newton's step by the compiled kernel (``ply_model._JointKernel``:
``_cbeam.joint_residual`` / ``joint_jacobian``) against numpy's assembly of the same
step (``_slopes``, ``joint_values``, ``_joint_residual``, ``_one_span_rows``,
``_joint_jacobian_numpy``), and that assembly's own corner: a system with no moment
entries (numpy alone)."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from flexplan.cable import beam
from flexplan.cable import ply_model as pm
from flexplan.cable.ply_model import PlyModel
from tests.cable.test_warm_and_batch import linear_states, perturbed


@pytest.fixture
def cbeam():
    return pytest.importorskip("flexplan.cable._cbeam", reason="built without a C compiler")


def test_a_residual_without_moment_entries_keeps_its_length_rows():
    # every edge span taut: no moment entry, only the length rows of slack diagonals.
    # bincount of no entries is int64 whatever its weights: the rows were truncated
    # (0.61 -> 0: Newton saw a converged length and stopped on a span 1.8x too long)
    empty_i, empty_f = np.zeros(0, dtype=np.intp), np.zeros(0)
    pat = SimpleNamespace(m=3, rows=np.array([0, 1]), r_index=empty_i, r_moment=empty_i,
                          r_sign=empty_f, r_dir=empty_i)
    r_log = np.array([0.6135967353384313, -37.8])
    R = PlyModel._joint_residual(pat, r_log, np.zeros((2, 2)), np.ones((2, 2)), 1)
    assert R.dtype == float
    np.testing.assert_array_equal(R, [[0.6135967353384313, -37.8, 0.0]])
    # the Jacobian likewise: its diagonal from the sensitivities, not truncated
    pat_j = SimpleNamespace(m=2, diag=np.array([0, 3]), j_index=empty_i, j_sens=empty_i,
                            j_sign=empty_f, j_a=empty_i, j_b=empty_i)
    sens = np.zeros((9, 2))
    sens[0] = [0.37, 2.5]
    J = PlyModel._joint_jacobian(pat_j, sens, np.zeros(2, dtype=bool), np.ones((2, 2)), 1)
    np.testing.assert_array_equal(J, [[[0.37, 0.0], [0.0, 2.5]]])


def _numpy_step(k: pm._JointKernel, H, tilt):
    """numpy's assembly of the step ``k.residual`` / ``k.jacobian`` take."""
    model, lay, pat, span, rise, q, f0, f1, fabric, chord, taut, log_excess, direction, d, \
        pole, _, B = k.ctx
    slopes = model._slopes(lay, tilt, direction)
    length, moments, sens = beam.joint_values(span, rise, q, model.material.EI, H,
                                              slopes[:, 0], slopes[:, 1], f0, f1)
    r_len = np.where(taut, 0.0, length - fabric)
    over_chord = length - chord
    r_log = np.where(taut, 0.0, np.log(np.where(taut, 1.0, over_chord)) - log_excess)
    M = np.where(taut[:, None], 0.0, moments)
    R = model._joint_residual(pat, r_log, M, d, B)
    model._one_span_rows(pat.one_row, pat.one_col, d[pat.one_span], pat.one_grip, R=R,
                         tilt=tilt)
    J = model._joint_jacobian_numpy(pat, sens, H, pole, over_chord, taut, d, B)
    bad = pm._per_copy(~(np.isfinite(r_log) & np.all(np.isfinite(M), axis=1)), B)
    rel = np.maximum.reduce(np.abs(r_len / fabric).reshape(B, -1), axis=1)
    return r_len, over_chord, R, bad, rel, J, pat.rows


@pytest.mark.parametrize("kit", [("krogh2019-2d", "krogh2019-2d", 4),
                                 ("krogh2019-3d", "krogh2019-ex2", 6)])
def test_the_kernels_step_is_numpys(monkeypatch, kit, cbeam):
    """Along the paper's straight-line drapes (contact, placed grippers, taut spans, the
    one-span grippers of Example 2), single evaluations and batches: every step of the
    joint Newton by the kernel equals numpy's assembly of it (the length rows to
    round-off: ``log`` may be numpy's own; the rest bit for bit), and so does the step
    after the solve (``update``: ``exp`` likewise, but no plan of this machine told
    them apart)."""
    monkeypatch.setattr(beam, "USE_COMPILED", True)  # (built: this module runs)
    monkeypatch.setattr(pm, "FUSED_JOINT", False)  # the kernel's steps one by one
    problem, states = linear_states(*kit)
    steps = []
    init = pm._JointKernel.__init__

    def recording_init(self, *args):
        init(self, *args)
        self.ctx = args

    def residual(self, H, tilt):
        out = pm._JointKernel.__dict__["_residual"](self, H, tilt)
        # copies: the solver zeroes the rows of held grippers in place
        kept = tuple(a.copy() if isinstance(a, np.ndarray) else a for a in out)
        steps.append((self, H.copy(), tilt.copy(), kept, None))
        return out

    def jacobian(self, H, over_chord, sens):
        J = pm._JointKernel.__dict__["_jacobian"](self, H, over_chord, sens)
        s, H0, tilt0, out, _ = steps[-1]
        steps[-1] = (s, H0, tilt0, out, J.copy())
        return J

    updates = []

    def update(self, step, act, alive, H, H_new, tilt_new, went_over, small, max_slope):
        model, pat, span, pole, fresh, B = (self.ctx[0], self.ctx[2], self.ctx[3],
                                            self.ctx[14], self.ctx[15], self.ctx[16])
        ref = [a.copy() for a in (alive, H_new, tilt_new, went_over, small)]
        ref_counts = model._joint_update_numpy(step, act, ref[0], H, pole, span,
                                               ~self.ctx[10], fresh, pat, *ref[1:],
                                               max_slope, B)
        counts = pm._JointKernel.__dict__["_update"](self, step, act, alive, H, H_new,
                                                      tilt_new, went_over, small, max_slope)
        updates.append((counts, ref_counts, (alive, H_new, tilt_new, went_over, small), ref))
        return counts

    monkeypatch.setattr(pm._JointKernel, "_update", pm._JointKernel.update, raising=False)
    monkeypatch.setattr(pm._JointKernel, "update", update)
    monkeypatch.setattr(pm._JointKernel, "_residual", pm._JointKernel.residual, raising=False)
    monkeypatch.setattr(pm._JointKernel, "_jacobian", pm._JointKernel.jacobian, raising=False)
    monkeypatch.setattr(pm._JointKernel, "__init__", recording_init)
    monkeypatch.setattr(pm._JointKernel, "residual", residual)
    monkeypatch.setattr(pm._JointKernel, "jacobian", jacobian)
    rng = np.random.default_rng(5)
    for P, state in states:
        model = PlyModel(problem.ply, problem.surface)
        model.evaluate(P, state)
        Ps = perturbed(problem, P, rng)
        model.evaluate_batch(Ps, state)
    assert len(steps) > 20
    one_span = jacobians = 0
    for k, H, tilt, (r_len, oc, R, bad, rel, _), J in steps:
        ref_len, ref_oc, ref_R, ref_bad, ref_rel, ref_J, rows = _numpy_step(k, H, tilt)
        np.testing.assert_array_equal(r_len, ref_len)
        np.testing.assert_array_equal(oc, ref_oc)
        np.testing.assert_array_equal(bad, ref_bad)
        np.testing.assert_array_equal(rel, ref_rel)
        Rf, ref_Rf = R.ravel(), ref_R.ravel()
        moment_rows = np.setdiff1d(np.arange(Rf.size), rows)
        np.testing.assert_array_equal(Rf[moment_rows], ref_Rf[moment_rows])
        np.testing.assert_allclose(Rf[rows], ref_Rf[rows], rtol=1e-14, atol=1e-300)
        if J is not None:
            jacobians += 1
            np.testing.assert_array_equal(J, ref_J)
        one_span += len(k.ctx[2].one_row) > 0
    assert jacobians > 10
    moved = 0
    for counts, ref_counts, got, ref in updates:
        assert counts == ref_counts
        moved += counts[0] > 0
        if counts[0] == 0:  # nothing moved: the caller drops H_new and tilt_new
            got, ref = got[::3], ref[::3]  # alive, went_over (small: all False)
        for a, b in zip(got, ref, strict=True):
            if a.dtype == bool:
                np.testing.assert_array_equal(a, b)
            else:
                np.testing.assert_allclose(a, b, rtol=1e-14, atol=0.0)
    assert moved > 10
    if problem.surface.dim == 3:
        assert one_span, "Example 2's drape should meet grippers with one slack edge span"


@pytest.mark.parametrize("kit", [("krogh2019-2d", "krogh2019-2d", 4, None),
                                 ("krogh2019-3d", "krogh2019-ex2", 6, None),
                                 ("krogh2019-3d", "krogh2019-ex2", 3, 20.0)])
def test_the_fused_joint_newton_takes_the_loops_steps_bit_for_bit(monkeypatch, kit, cbeam):
    """Along the same drapes, single evaluations and batches from the same warm starts:
    the joint Newton in one call (``_JointKernel.solve``, each copy's system by numpy's
    own dgesv) and the loop of the kernel's steps with numpy's solve give the same
    evaluations, every bit, with the same exits. With the bellows' tilt limit lowered to
    20 deg, grippers are held at it: the fused loop's held update takes numpy's exp, as
    the loop's ``_joint_update_numpy``."""
    if not pm._DGESV_SET:
        pytest.skip("numpy's dgesv not found: the joint Newton keeps its Python loop")
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    *kit, tilt_deg = kit
    problem, states = linear_states(*kit)
    if tilt_deg is not None:
        if not beam.LOOPS_SET:
            pytest.skip("numpy's exp loop not found: held grippers keep the Python loop")
        grid = replace(problem.ply.grid, max_tilt=np.radians(tilt_deg))
        problem = replace(problem, ply=replace(problem.ply, grid=grid))
    calls, held = [], []
    solve = pm._JointKernel.solve

    def counting(self, *args):
        calls.append(self.B)
        held.append(len(args[-1]))  # the held grippers' local columns
        return solve(self, *args)

    monkeypatch.setattr(pm._JointKernel, "solve", counting)
    rng = np.random.default_rng(3)
    compared = 0
    for P, state in states:
        Ps = perturbed(problem, P, rng)
        out = {}
        for fused in (True, False):
            monkeypatch.setattr(pm, "FUSED_JOINT", fused)
            model = PlyModel(problem.ply, problem.surface)
            evs = [model.evaluate(P, state), model.evaluate(Ps[0], state),
                   *model.evaluate_batch(Ps[1:], state)]
            out[fused] = (evs, model.fast_solves, +model.joint_exits)  # (no zero counts)
        (evs, fast, exits), (ref, ref_fast, ref_exits) = out[True], out[False]
        assert fast == ref_fast
        assert exits == ref_exits
        for e, r in zip(evs, ref, strict=True):
            assert e.converged == r.converged
            for name in ("H", "tilt", "points", "taut", "end_slopes"):
                np.testing.assert_array_equal(getattr(e, name), getattr(r, name))
            compared += 1
    assert len(calls) > 10 and max(calls) > 1  # singles and batches went through it
    if tilt_deg is not None:
        assert sum(h > 0 for h in held) > 20  # with grippers held at the tilt limit
    assert compared > 20


def test_the_kernel_calls_numpys_own_dgesv(cbeam):
    # the address found answers as np.linalg.solve does, to the bit, on systems other
    # than the one it was checked with at import (where none is found: no fused loop)
    if not pm._DGESV_SET:
        pytest.skip("numpy's dgesv not found: the joint Newton keeps its Python loop")
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = int(rng.integers(2, 40))
        A = rng.standard_normal((n, n)) * np.exp(3.0 * rng.standard_normal((n, 1)))
        b = rng.standard_normal(n)
        x = pm._dgesv_solve(pm._DGESV, A, b)
        assert x is not None
        np.testing.assert_array_equal(x, np.linalg.solve(A, b))
    assert pm._dgesv_solve(pm._DGESV, np.zeros((3, 3)), np.ones(3)) is None  # singular


def test_mismatched_arrays_are_refused(cbeam):
    _cbeam = cbeam
    f = np.zeros(3)
    i = np.zeros(3, dtype=np.int64)
    b = np.zeros(3, dtype=bool)
    with pytest.raises(ValueError, match="21 fixed arrays"):
        _cbeam.joint_residual((f,), 1.0, 1.0, 1, 3, f, f, f, f, f, f, f, f, f, b, f)
    fixed = (f, f, f, b, b, f, f, b, f, np.zeros(6, dtype=np.int64), np.zeros(6, dtype=bool),
             np.zeros(6), f, i, i, f, i, i, np.zeros(0, dtype=np.int64),
             np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    out = (np.zeros(6), f, np.zeros(6), np.zeros(27), f, f, np.zeros(3), np.zeros(1, bool),
           np.zeros(1))
    with pytest.raises(TypeError, match="grip: expected int64"):  # a float index array
        bad = list(fixed)
        bad[9] = np.zeros(6)
        _cbeam.joint_residual(tuple(bad), 1.0, 1.0, 1, 3, f, np.zeros(4), *out)
    with pytest.raises(IndexError, match="grip"):  # an index past the grippers
        bad = list(fixed)
        bad[9] = np.full(6, 7, dtype=np.int64)
        _cbeam.joint_residual(tuple(bad), 1.0, 1.0, 1, 3, f, np.zeros(4), *out)
    with pytest.raises(ValueError, match="R: 3 items, expected 6"):
        _cbeam.joint_residual(fixed, 1.0, 1.0, 2, 3, f, np.zeros(4), *out)
    # the whole solve reads the same tuples: a short one, or state arrays of the wrong
    # size, are refused before any step
    jac = (f, b, f, i, i, f, i, i, i, np.zeros(0, dtype=np.int64),
           np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    upd = (f, f, b, b, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    none = np.zeros(0, dtype=np.int64)
    state = (f.copy(), np.zeros(4), np.ones(1, bool), np.zeros(1, bool), np.zeros(2, bool),
             none)
    with pytest.raises(ValueError, match="21 fixed arrays"):
        _cbeam.joint_solve((f,), jac, upd, 1.0, 1.0, 1, 3, 0, 2, 1.0, 1.0, 0.25, 1e-7, 10,
                           1e-9, *state)
    state = (f.copy(), np.zeros(4), np.ones(2, bool), np.zeros(1, bool), np.zeros(2, bool),
             none)
    with pytest.raises(ValueError, match="alive: 2 items, expected 1"):
        _cbeam.joint_solve(fixed, jac, upd, 1.0, 1.0, 1, 3, 0, 2, 1.0, 1.0, 0.25, 1e-7, 10,
                           1e-9, *state)
    # a held column must be a tilt column of the copy's system (n1 <= column < m)
    state = (f.copy(), np.zeros(4), np.ones(1, bool), np.zeros(1, bool), np.zeros(2, bool),
             np.zeros(1, dtype=np.int64))
    with pytest.raises(IndexError, match="held"):
        _cbeam.joint_solve(fixed, jac, upd, 1.0, 1.0, 1, 3, 0, 2, 1.0, 1.0, 0.25, 1e-7, 10,
                           1e-9, *state)
