"""The span sampling kernels against the numpy code they replace: the diagonals'
post-processing (``_cbeam.diagonal_halves``, ``PlyModel._fused_halves``; numpy:
``_postprocess_diagonals`` with ``FUSED_HALVES`` off), the samples of a joint Newton's
answer (``_cbeam.tension_hang``, ``PlyModel._fused_samples``; numpy: ``_shape`` and
``_hang`` with ``FUSED_HANG`` off), and the numpy loops they call (``beam._ufunc_loop``,
``_numpy_loops``): every bit, or the numpy code where a kernel declines."""

from __future__ import annotations

import numpy as np
import pytest

from flexplan.cable import beam
from flexplan.cable import ply_model as pm
from flexplan.cable.ply_model import PlyModel
from tests.cable.test_warm_and_batch import linear_states


@pytest.fixture
def cbeam():
    cb = pytest.importorskip("flexplan.cable._cbeam", reason="built without a C compiler")
    if not beam.LOOPS_SET:
        pytest.skip("numpy's exp and log loops not found: the numpy post-processing stays")
    return cb


@pytest.fixture(scope="module")
def ex2_states():
    return linear_states("krogh2019-3d", "krogh2019-ex2", 5)


def _mid_drape(states):
    """A fresh model's first evaluation (model, evaluation, layout, state) half-way down
    a straight-line drape's ``(problem, states)``."""
    problem, states = states
    P, state = states[len(states) // 2]
    model = PlyModel(problem.ply, problem.surface)
    ev = model.evaluate(P, state)
    return model, ev, model.layout(state), state


def _compare(monkeypatch, problem, states, rng, flag="FUSED_HALVES", kernel="_fused_halves",
             scale=1e-6):
    """Evaluate each state (a single, a second single, a batch) with and without the
    kernel (module ``flag``, method ``kernel``) from the same fresh model; return
    (evaluations compared, whether each kernel call answered)."""
    answered = []
    fused = getattr(PlyModel, kernel)

    def spy(self, *args):
        out = fused(self, *args)
        answered.append(out is not None)
        return out

    monkeypatch.setattr(PlyModel, kernel, spy)
    compared = 0
    for P, state in states:
        Ps = P[None] + scale * rng.standard_normal((5, *P.shape))
        if problem.surface.dim == 2:
            Ps[:, :, 1] = 0.0
        out = {}
        for on in (True, False):
            monkeypatch.setattr(pm, flag, on)
            model = PlyModel(problem.ply, problem.surface)
            evs = [model.evaluate(P, state), model.evaluate(Ps[0], state),
                   *model.evaluate_batch(Ps[1:], state)]
            out[on] = (evs, {k: v.copy() for k, v in model._warm_halves.items()})
        (evs, warm), (ref, ref_warm) = out[True], out[False]
        assert warm.keys() == ref_warm.keys()
        for k in warm:
            np.testing.assert_array_equal(warm[k], ref_warm[k])
        for e, r in zip(evs, ref, strict=True):
            assert e.converged == r.converged
            for name in ("H", "fabric", "points", "s", "gap", "taut", "end_slopes",
                         "end_shears", "crossover_gap", "replaced", "ends", "tilt",
                         "tilt_limited"):
                a, b = getattr(e, name), getattr(r, name)
                assert a.dtype == b.dtype and a.shape == b.shape, name
                np.testing.assert_array_equal(a, b, err_msg=name)
            for name in ("cable", "s0", "s1", "grip", "is_fixed"):
                np.testing.assert_array_equal(getattr(e.layout, name),
                                              getattr(r.layout, name), err_msg=name)
            assert [(f.span, f.end, f.angle) for f in e.fronts] == \
                [(f.span, f.end, f.angle) for f in r.fronts]
            compared += 1
    return compared, answered


def test_the_fused_halves_are_the_numpy_halves_bit_for_bit(monkeypatch, ex2_states, cbeam):
    """Along Example 2's straight-line drape (re-hung diagonals over contact, fronts,
    placed grippers): single evaluations and batches give the same evaluations, every
    bit, and leave the same warm starts of the halves."""
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    problem, states = ex2_states
    compared, answered = _compare(monkeypatch, problem, states, np.random.default_rng(3))
    assert compared > 20
    assert sum(answered) > 10 and sum(answered) > 0.5 * len(answered), answered


@pytest.mark.parametrize("kit", [("krogh2019-2d", "krogh2019-2d", 3),
                                 ("krogh2019-3d", "krogh2019-ex1", 4),
                                 ("dome", "dome-3x3", 5)])
def test_the_fused_samples_are_the_numpy_samples_bit_for_bit(monkeypatch, kit, cbeam):
    """Along three straight-line drapes (2D, Example 1, the dome), single evaluations and
    batches: the joint Newton's answers sampled by the kernel (or, where a span is not in
    tension, by the shape built after all) give the same evaluations, every bit."""
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    problem, states = linear_states(*kit)
    compared, answered = _compare(monkeypatch, problem, states, np.random.default_rng(5),
                                  "FUSED_HANG", "_fused_samples")
    assert compared > 60
    assert sum(answered) >= 10 and not all(answered)  # both ways met


def test_a_span_out_of_tension_is_declined(monkeypatch, ex2_states, cbeam):
    """A joint Newton's answer with a span in compression (H below the tension regime's
    EI / (L/2)^2) or a non-finite H: the kernel declines and ``_hang`` builds the shape."""
    problem, states = ex2_states
    P, state = states[len(states) // 2]
    monkeypatch.setattr(pm, "FUSED_HANG", False)
    model = PlyModel(problem.ply, problem.surface)
    model.evaluate(P, state)
    ev = model.evaluate(P, state)  # from the warm start: by the joint Newton, its shape
    assert model.fast_solves == 1
    lay = model.layout(state)
    n_s = len(lay.cable)
    ends, fabric, span, direction, _ = model._span_geometry(lay, ev.positions,
                                                            model.cable_lengths(ev.cell_cos,
                                                                                state))
    sol = pm._JointSolution(H=ev.H[:n_s].copy(), shape=None, ok=~ev.taut[:n_s],
                            taut=ev.taut[:n_s].copy())
    got = model._fused_samples(lay, ends, fabric, span, direction, ev.tilt, sol)
    assert got is not None
    np.testing.assert_array_equal(got[0], ev.points[:n_s])
    for H in (-1e-3, np.nan):
        bad = sol.H.copy()
        bad[np.flatnonzero(~sol.taut)[0]] = H
        assert model._fused_samples(lay, ends, fabric, span, direction, ev.tilt,
                                    pm._JointSolution(H=bad, shape=None, ok=sol.ok,
                                                      taut=sol.taut)) is None


def test_a_half_off_the_warm_path_gets_the_numpy_answer(monkeypatch, ex2_states, cbeam):
    """Warm starts of the halves below the first pole, or taut (``TAUT_H``): the kernel
    declines (``solve_length`` leaves its warm path there) and the numpy code answers."""
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    problem, states = ex2_states
    P, state = states[len(states) // 2]
    model = PlyModel(problem.ply, problem.surface)
    model.evaluate(P, state)
    (guess,) = model._warm_halves.values()
    lay = model.layout(state)
    ev = model.evaluate(P, state)
    i02, i13 = model._diagonal_spans(lay)
    n_s = len(lay.cable)
    args = (lay, ev.positions, ev.tilt, ev.points[:n_s], ev.s[:n_s], ev.fabric[:n_s], i02,
            i13)
    assert model._fused_halves(*args, guess) is not None
    for bad in (np.full_like(guess, -1e6), np.full_like(guess, 1e30),
                np.where(np.arange(len(guess)) == 1, np.nan, guess)):
        assert model._fused_halves(*args, bad) is None


def test_numpys_loops_are_read_from_the_ufuncs(cbeam):
    """The loop addresses read from np.exp and np.log answer as the ufuncs do, to the
    bit, on arguments other than those of the import-time check, in one call and in runs
    of one; other ufuncs are told apart by name and signature."""
    rng = np.random.default_rng(11)
    x = np.concatenate([rng.uniform(-740.0, 709.0, 20000), rng.uniform(-1e-3, 1e-3, 500)])
    y = np.exp(rng.uniform(-740.0, 709.0, 20000))
    for which, uf, arg in ((0, np.exp, x), (1, np.log, y)):
        out = np.empty_like(arg)
        cbeam.numpy_loop(which, arg, out)
        np.testing.assert_array_equal(out, uf(arg))
        one = np.empty(1)
        for v in arg[:300]:
            cbeam.numpy_loop(which, np.array([v]), one)
            assert one[0] == uf(v)
    assert beam._ufunc_loop(np.add) is None  # two arguments
    assert beam._ufunc_loop(np.exp) != beam._ufunc_loop(np.log)
    with pytest.raises(ValueError, match="out: 3 items, expected 2"):
        cbeam.numpy_loop(0, np.zeros(2), np.zeros(3))


def test_mismatched_arrays_are_refused(ex2_states, cbeam):
    model, ev, lay, _ = _mid_drape(ex2_states)
    (guess,) = model._warm_halves.values()
    i02, i13 = model._diagonal_spans(lay)
    n_s, m = len(lay.cable), model.samples
    n_c = len(i02)
    ins = [np.ascontiguousarray(ev.points[:n_s]), np.ascontiguousarray(ev.s[:n_s]),
           ev.fabric[:n_s].copy(), i02, i13, ev.positions, ev.tilt, lay.grip, lay.is_fixed,
           lay.cable, guess, model._t]
    n_add = 2 * n_c
    outs = [np.empty(n_c, np.int64), np.empty(3 * n_c), np.empty(6 * n_add),
            np.empty(2 * n_add, np.int64), np.empty(2 * n_add, bool),
            np.empty(n_add, np.int64), *(np.empty(n_add) for _ in range(4)),
            np.empty(3 * m * n_add), np.empty(m * n_add), np.empty(2 * n_add),
            np.empty(2 * n_add)]
    tail = (float(model.material.mg), float(model.material.EI), *pm._BRANCH1_KL2)
    assert cbeam.diagonal_halves(tuple(ins), tuple(outs), *tail)
    bad = list(ins)
    bad[3] = i02 + n_s  # a span past the layout
    with pytest.raises(IndexError, match="i02"):
        cbeam.diagonal_halves(tuple(bad), tuple(outs), *tail)
    bad = list(ins)
    bad[7] = np.full_like(lay.grip, 99)  # a gripper past the ply
    with pytest.raises(IndexError, match="gripper index"):
        cbeam.diagonal_halves(tuple(bad), tuple(outs), *tail)
    bad = list(outs)
    bad[10] = np.empty(3)
    with pytest.raises(ValueError, match="points"):
        cbeam.diagonal_halves(tuple(ins), tuple(bad), *tail)
    bad = list(ins)
    bad[7] = lay.grip.astype(float)
    with pytest.raises(TypeError, match="grip: expected int64"):
        cbeam.diagonal_halves(tuple(bad), tuple(outs), *tail)


@pytest.mark.parametrize("kit", [("krogh2019-2d", "krogh2019-2d", 4),
                                 ("krogh2019-3d", "krogh2019-ex2", 6)])
def test_the_span_geometry_kernel_is_numpys(monkeypatch, kit, cbeam):
    """``_cbeam.span_geometry`` (end points, fabric, spans, directions, rises) gives the
    numpy code's evaluations, every bit, along the 2D drape and Example 2's (pinned
    fronts, placed grippers, frozen and shear-following fabric lengths)."""
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    problem, states = linear_states(*kit)
    compared, answered = _compare(monkeypatch, problem, states, np.random.default_rng(9),
                                  "FUSED_GEOMETRY", "_span_geometry")
    assert compared > 20 and len(answered) > 20


def test_the_span_geometry_kernel_refuses_bad_indices(ex2_states, cbeam):
    model, ev, lay, state = _mid_drape(ex2_states)
    lengths = model.cable_lengths(ev.cell_cos, state)
    n = len(lay.cable)
    outs = (np.empty((n, 2, 3)), np.empty(n), np.empty(n), np.empty((n, 2)), np.empty(n))
    ins = [lay.fixed, lay.is_fixed, lay.grip, ev.positions, lay.s0, lay.s1, lay.cable, lengths]
    cbeam.span_geometry(tuple(ins), outs)
    np.testing.assert_array_equal(outs[0], ev.ends[:n])
    bad = list(ins)
    bad[2] = np.where(lay.is_fixed, lay.grip, 99)
    with pytest.raises(IndexError, match="gripper index"):
        cbeam.span_geometry(tuple(bad), outs)
    bad = list(ins)
    bad[3] = ev.positions.ravel()[:-1].copy()
    with pytest.raises(ValueError, match="not \\(N, 3\\)"):
        cbeam.span_geometry(tuple(bad), outs)


def test_an_evaluation_built_without_init_has_every_field(ex2_states):
    """``_evaluation`` sets exactly the dataclass's fields (else the dataclass itself is
    called, with its own error)."""
    problem, states = ex2_states
    P, state = states[len(states) // 2]
    ev = PlyModel(problem.ply, problem.surface).evaluate(P, state)
    assert set(vars(ev)) == pm._EVALUATION_FIELDS
    with pytest.raises(TypeError, match="unexpected keyword"):
        pm._evaluation(**vars(ev), extra=1)


def _random_shapes(rng, n):
    """n cables across the three regimes (tension, compression short of the first pole,
    near H = 0), random ends and slopes, mixed in one batch."""
    span = rng.uniform(0.05, 0.3, n)
    EI = np.full(n, 9e-5)
    pole = -np.pi**2 * EI / span**2
    H = np.concatenate([rng.uniform(0.05, 5.0, n // 3),
                        rng.uniform(0.05, 0.9, n // 3) * pole[: n // 3],
                        rng.uniform(-1.0, 1.0, n - 2 * (n // 3)) * EI[0] / span[-1] ** 2])
    return beam.solve_shape(span, rng.uniform(-0.05, 0.05, n), rng.uniform(5.0, 20.0, n), EI,
                            H, rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n),
                            rng.random(n) < 0.4, rng.random(n) < 0.4)


@pytest.mark.parametrize("seed", range(6))
def test_general_shapes_end_values_and_samples_are_numpys(monkeypatch, seed, cbeam):
    """``_cbeam.general_values`` against ``CableShape._end_values`` / ``z`` / ``end_shears``
    in numpy on batches of every regime mix (one regime alone, two, all three): every
    bit."""
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    rng = np.random.default_rng(seed)
    t_unit = np.linspace(0.0, 1.0, 21)
    checked = set()
    for n in (1, 3, 7, 30):
        shapes = [_random_shapes(rng, n)]
        shapes += [beam.solve_shape(*(getattr(shapes[0], f)[idx] for f in (
            "span", "rise", "q", "EI", "H", "slope0", "slope1", "free0", "free1")))
            for _, idx in shapes[0].groups]  # each regime alone
        for sh in shapes:
            if sh._fit is not None:  # all in tension: the fit's own path
                continue
            assert sh.compiled_values_apply()
            checked.add(tuple(reg for reg, _ in sh.groups))
            got = np.empty((2, 2, sh.n))
            cbeam.general_values(sh.general_arrays(), got)
            pts, s = np.empty((sh.n, 21, 3)), np.empty((sh.n, 21))
            shears, again = np.empty((sh.n, 2)), np.empty((2, 2, sh.n))
            ends = np.zeros((sh.n, 2, 3))
            direction = np.tile([1.0, 0.0], (sh.n, 1))
            cbeam.general_values(sh.general_arrays(), again,
                                 (t_unit, ends, direction, np.zeros(sh.n), sh.span, pts, s,
                                  shears))
            monkeypatch.setattr(beam, "LOOPS_SET", False)  # numpy's own expressions
            fresh = beam.solve_shape(sh.span, sh.rise, sh.q, sh.EI, sh.H, sh.slope0,
                                     sh.slope1, sh.free0, sh.free1)
            np.testing.assert_array_equal(got, fresh._end_values)
            np.testing.assert_array_equal(again, got)
            np.testing.assert_array_equal(pts[:, :, 2], fresh.z(t_unit * sh.span[:, None]))
            np.testing.assert_array_equal(shears, fresh.end_shears())
            monkeypatch.setattr(beam, "LOOPS_SET", True)
    assert {(0,), (1,), (0, 1, 2)} <= checked  # series, compression alone, and all mixed


def test_numpys_trigonometric_loops_are_read_too(cbeam):
    rng = np.random.default_rng(4)
    x = np.concatenate([rng.uniform(-50.0, 50.0, 5000), rng.uniform(-1e6, 1e6, 500)])
    for which, uf in ((2, np.cos), (3, np.sin)):
        out = np.empty_like(x)
        cbeam.numpy_loop(which, x, out)
        np.testing.assert_array_equal(out, uf(x))
    with pytest.raises(ValueError, match="which is 0"):
        cbeam.numpy_loop(4, x, np.empty_like(x))


@pytest.mark.parametrize("seed", range(4))
def test_the_general_closed_form_in_c_is_numpys(monkeypatch, seed, cbeam):
    """``_cbeam.general_shape`` (``beam._solve``'s general closed form) against numpy's on
    batches of every regime mix, with cables on and next to critical loads (the end
    system's singular test, NaN shapes): every coefficient, every bit."""
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    rng = np.random.default_rng(100 + seed)
    fields = ("regime", "k", "A", "B", "c1", "c2", "P")
    compared = 0
    for n in (1, 2, 5, 12, 40):
        sh = _random_shapes(rng, n)
        args = [getattr(sh, f).copy() for f in ("span", "rise", "q", "EI", "H", "slope0",
                                                "slope1", "free0", "free1")]
        # some cables onto their critical loads (pinned-pinned, clamped-clamped), or 1e-13
        # away: the singular test decides
        poles = beam.singular_loads(args[0], args[3], args[7], args[8])[:, 0]
        on = rng.random(n) < 0.3
        args[4] = np.where(on, poles * (1.0 + rng.choice([0.0, 1e-13, -1e-13], n)),
                           args[4])
        got = beam.solve_shape(*args)
        monkeypatch.setattr(beam, "LOOPS_SET", False)
        want = beam.solve_shape(*args)
        monkeypatch.setattr(beam, "LOOPS_SET", True)
        if want._fit is not None:
            continue
        for f in fields:
            np.testing.assert_array_equal(getattr(got, f), getattr(want, f), err_msg=f)
        assert [(r, np.asarray(i).tolist() if not isinstance(i, slice) else i)
                for r, i in got.groups] == [(r, np.asarray(i).tolist() if not isinstance(
                    i, slice) else i) for r, i in want.groups]
        compared += 1
    assert compared >= 3


def test_the_general_closed_form_kernel_refuses_bad_input(cbeam):
    n = 3
    f = np.ones(n)
    ins = (np.array([0, 1, 3], dtype=np.int64), f, f, f, f, f, f, f, np.zeros(n, bool),
           np.zeros(n, bool), beam._SERIES_COEF)
    outs = tuple(np.empty(n) for _ in range(6))
    with pytest.raises(ValueError, match="regime is 0, 1 or 2"):
        cbeam.general_shape(ins, outs, False, 1e-12)
    with pytest.raises(ValueError, match="11 input and 6 output"):
        cbeam.general_shape(ins[:5], outs, False, 1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_an_answer_out_of_tension_is_the_general_paths_own(monkeypatch, seed, cbeam):
    """``solve_length`` from warm starts whose answers are out of tension (compression or
    near H = 0): ``_solve_length_warm`` returns the general path's answer from its own
    Newton run (``_newton_branch1_compiled``'s ``out_of_tension``) without running it
    twice more; the same solution, every bit, as the general path taken in full."""
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    rng = np.random.default_rng(200 + seed)
    shortcuts = 0
    for n in (1, 3, 8, 20):
        sh = _random_shapes(rng, n)
        fabric = sh.length()
        guess = sh.H + 1e-3 * np.abs(sh.H) + 1e-6
        args = (sh.span, sh.rise, sh.q, sh.EI, fabric, sh.slope0, sh.slope1, sh.free0,
                sh.free1)
        found: list = []
        compiled = beam._newton_branch1_compiled

        def spy(*a, found=found, compiled=compiled):
            out = compiled(*a)
            if a[-1] is not None and a[-1]:
                found.append(True)
            return out

        monkeypatch.setattr(beam, "_newton_branch1_compiled", spy)
        got = beam.solve_length(*args, H_guess=guess)
        monkeypatch.setattr(beam, "_newton_branch1_compiled", compiled)
        monkeypatch.setattr(beam, "_solve_length_warm", lambda *a: None)  # the full path
        want = beam.solve_length(*args, H_guess=guess)
        monkeypatch.undo()
        monkeypatch.setattr(beam, "USE_COMPILED", True)
        shortcuts += bool(found)
        for f in ("H", "ok", "taut", "iterations", "branch", "fabric_length"):
            a, b = getattr(got, f), getattr(want, f)
            assert a.dtype == b.dtype, f
            np.testing.assert_array_equal(a, b, err_msg=f)
        for f in ("regime", "k", "A", "B", "c1", "c2", "P"):
            np.testing.assert_array_equal(getattr(got.shape, f), getattr(want.shape, f),
                                          err_msg=f)
    assert shortcuts >= 2


@pytest.mark.parametrize("kit", [("krogh2019-3d", "krogh2019-ex1", 4),
                                 ("dome", "dome-3x3", 5)])
def test_the_given_shapes_samples_are_numpys(monkeypatch, kit, cbeam):
    """Shapes given by the nested solve or built after the joint Newton, of the general
    closed form (``_cbeam.general_values``) or all in tension with their fit
    (``_cbeam.fit_samples``): the evaluations equal numpy's sampling (``FUSED_GENERAL``
    off), every bit, along two drapes, singles and batches."""
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    problem, states = linear_states(*kit)
    compared, answered = _compare(monkeypatch, problem, states, np.random.default_rng(13),
                                  "FUSED_GENERAL", "_fit_samples")
    assert compared > 40
    assert sum(answered) >= 5  # fit shapes met and sampled by the kernel
