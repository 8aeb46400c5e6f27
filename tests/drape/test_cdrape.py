"""The compiled constraint kernel (``flexplan/drape/_cdrape.c``) against the numpy families.

The kernel repeats the numpy families' arithmetic operation for operation, so on every
constraint set a plan builds, at its start and at points around it, the values and the
rows' derivatives must be the same to the last bit; and where the kernel is not built (or
the mold is not a polynomial it can evaluate) the numpy families answer.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexplan.config import load_problem
from flexplan.drape import constraints
from flexplan.drape import incremental as inc
from flexplan.geometry.polynomial import PolynomialSurface
from tests.drape.test_constraints import ex1, positions, seed_placed

_cdrape = pytest.importorskip("flexplan.drape._cdrape", reason="built without a C compiler")


@pytest.fixture(autouse=True)
def kernel_on():
    """The kernel answers in these tests even under ``FLEXPLAN_COMPILED=0`` (which the
    README's both-ways run of the suite sets); not by ``monkeypatch``, which
    ``plan_sets`` undoes."""
    saved = constraints.cdrape
    constraints.cdrape = _cdrape
    yield
    constraints.cdrape = saved

ROOT = Path(__file__).resolve().parents[2]


def plan_sets(mold: str, ply: str, iterations: int, monkeypatch) -> list[constraints.ConstraintSet]:
    """Every constraint set of the first ``iterations`` of a linearized plan."""
    problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply}.yaml")
    problem = replace(problem, settings=replace(problem.settings, step_method="linearized",
                                                max_iterations=iterations))
    sets: list[constraints.ConstraintSet] = []
    build = inc._Drape.constraints

    def spy(self, *args, **kwargs):
        cs = build(self, *args, **kwargs)
        sets.append(cs)
        return cs

    monkeypatch.setattr(inc._Drape, "constraints", spy)
    inc.plan_drape(problem)
    monkeypatch.undo()
    return sets


@pytest.mark.parametrize(("mold", "ply", "iterations"), [
    ("krogh2019-2d", "krogh2019-2d", 26), ("krogh2019-3d", "krogh2019-ex1", 24)])
def test_the_kernel_gives_the_numpy_values_bit_for_bit(mold, ply, iterations, monkeypatch):
    sets = plan_sets(mold, ply, iterations, monkeypatch)
    if mold != "krogh2019-2d":  # and sets with the L_tol ball (late in a plan)
        d = ex1(c_land=0.25)
        for name, offset in (("g2_2", 5e-3), ("g1_2", 12e-3), ("g2_1", 25e-3)):
            g = d.grid.ids.index(name)
            sets.append(d.constraints(positions(d, g, offset), seed_placed(d)))
    rng = np.random.default_rng(7)
    rows = {"b": 0, "cd": 0, "ball": 0, "landing": 0}
    kinds = set()
    for cs in sets:
        assert cs._kernel is not None
        x0 = cs.x0()
        for scale in (0.0, 1e-6, 1e-4, 1e-3, 1e-2):
            x = x0 + rng.normal(scale=scale, size=x0.shape)
            val, der = cs._values(x)
            val_np, der_np = cs._values_numpy(x)
            assert np.array_equal(val, val_np)
            assert np.array_equal(der, der_np)
        for name in rows:
            rows[name] += len(cs.named_values(x0)[name])
        if cs.segments:
            kinds |= set(cs._segment_table[-1].tolist())
    # every family of the kernel was compared (landing guard: 3D only)
    assert rows["b"] and rows["cd"] and rows["ball"]
    assert kinds == {0, 1, 2}
    assert bool(rows["landing"]) == (mold != "krogh2019-2d")


def test_evaluate_and_violation_do_not_depend_on_the_kernel(monkeypatch):
    sets = plan_sets("krogh2019-3d", "krogh2019-ex1", 8, monkeypatch)
    rng = np.random.default_rng(3)
    cs = sets[-1]
    xs = [cs.x0() + rng.normal(scale=2e-3, size=cs.x0().shape) for _ in range(20)]
    with_kernel = [(cs.evaluate(x), cs.violation(x)) for x in xs]
    monkeypatch.setattr(constraints, "cdrape", None)
    plain = replace(cs)  # a fresh set: its packed kernel is not cached yet
    assert plain._kernel is None
    for x, ((val, jac), viol) in zip(xs, with_kernel, strict=True):
        val_np, jac_np = plain.evaluate(x)
        assert np.array_equal(val, val_np)
        assert np.array_equal(jac, jac_np)
        assert viol == plain.violation(x)


def test_a_mold_the_kernel_cannot_evaluate_takes_the_numpy_families(monkeypatch):
    """Negative exponents (only the Python API lets them through) have no Horner scheme."""
    cs = plan_sets("krogh2019-3d", "krogh2019-ex1", 2, monkeypatch)[-1]
    surf = cs.surface
    odd = PolynomialSurface({**surf.terms, (-1, 0): 0.0}, surf.x_range, surf.y_range)
    general = replace(cs, surface=odd)
    assert general._kernel is None
    val, der = general._values(general.x0())
    val_np, der_np = general._values_numpy(general.x0())
    assert np.array_equal(val, val_np) and np.array_equal(der, der_np)
    # the same mold to round-off (its general evaluation sums the terms in another order)
    assert np.allclose(val, cs._values(cs.x0())[0], rtol=0.0, atol=1e-12)


def test_the_kernel_refuses_a_design_vector_of_another_size(monkeypatch):
    cs = plan_sets("krogh2019-2d", "krogh2019-2d", 3, monkeypatch)[-1]
    with pytest.raises(ValueError, match="sizes do not match"):
        cs._values(np.zeros(len(cs.x0()) + 1))


@pytest.mark.parametrize(("mold", "ply", "iterations"), [("krogh2019-2d", "krogh2019-2d", 26),
                                                         ("krogh2019-3d", "krogh2019-ex1", 36)])
def test_the_clearance_rule_is_the_same_with_and_without_the_kernel(mold, ply, iterations,
                                                                    monkeypatch):
    """The objective's clearance term and its derivatives by the gaps and the points, on
    evaluations of a plan (the linearized model's among them), bit for bit."""
    problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply}.yaml")
    problem = replace(problem, settings=replace(problem.settings, step_method="linearized",
                                                max_iterations=iterations))
    seen: list = []
    calls = [0]
    objective = inc._Drape.objective

    def spy(self, P, ev, phase):
        calls[0] += 1
        if calls[0] % 3 == 0 and len(seen) < 300 and ev.points.size:
            seen.append((self, None if self._fronts is None else self._fronts.copy(), ev))
        return objective(self, P, ev, phase)

    monkeypatch.setattr(inc._Drape, "objective", spy)
    inc.plan_drape(problem)
    assert len(seen) > 100
    assert {len(f) for _, f, _ in seen if f is not None} - {1}  # several fronts too

    def answers():
        out = []
        for d, fronts, ev in seen:
            d._fronts = fronts
            g = {"gap": np.zeros(ev.gap.shape), "points": np.zeros(ev.points.shape)}
            d._clearance_gradient(ev, 7.0, g)
            out.append((d.clearance_shortfall(ev), g["gap"], g["points"]))
        return out

    with_kernel = answers()
    monkeypatch.setattr(constraints, "cdrape", None)
    for (a, ga, pa), (b, gb, pb) in zip(with_kernel, answers(), strict=True):
        assert a == b
        assert np.array_equal(ga, gb) and np.array_equal(pa, pb)
    assert any(a > 0.0 for a, _, _ in with_kernel)
    assert any(np.any(pa != 0.0) for _, _, pa in with_kernel)


@pytest.mark.parametrize(("mold", "ply", "iterations"), [("krogh2019-2d", "krogh2019-2d", 26),
                                                         ("krogh2019-3d", "krogh2019-ex1", 30)])
def test_the_linearized_objective_is_the_objective_of_the_linearized_model(
        mold, ply, iterations, monkeypatch):
    """``_LinearDrapeObjective`` against ``objective`` / ``objective_gradient`` of
    ``_Linear.at`` (pulled back as ``_linear_step`` did before it), while the plan runs
    (the drape's fronts and constraints are the iteration's): bit for bit."""
    problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply}.yaml")
    problem = replace(problem, settings=replace(problem.settings, step_method="linearized",
                                                max_iterations=iterations))
    value, grad = inc._LinearDrapeObjective.value, inc._LinearDrapeObjective.grad
    checked = {"value": 0, "grad": 0}

    def reference(o, v):
        xx = o.x0 + o.dg * v
        P = o.cs.positions(xx)
        return P, o.model.at(xx)

    def check_value(o, v):
        f = value(o, v)
        if checked["value"] % 5 == 0:
            assert f == o.d.objective(*reference(o, v), "drape")
        checked["value"] += 1
        return f

    def check_grad(o, v):
        g = grad(o, v)
        if checked["grad"] % 3 == 0:
            gP, gd = o.d.objective_gradient(*reference(o, v), "drape")
            assert np.array_equal(g, o.dg * (o.model.pullback(gd) + o.cs.design(gP)))
        checked["grad"] += 1
        return g

    monkeypatch.setattr(inc._LinearDrapeObjective, "value", check_value)
    monkeypatch.setattr(inc._LinearDrapeObjective, "grad", check_grad)
    inc.plan_drape(problem)
    assert checked["value"] > 200 and checked["grad"] > 100


@pytest.mark.parametrize("shift", [0.0, 1e-3, -2e-4])
def test_the_kernels_hinges_are_numpys(shift):
    """``hinges`` against ``_hinge`` / ``_hinge_slope`` of ``shift - x`` on all three
    pieces, their joints, signed zeros, infinities and NaN: the same bits."""
    rng = np.random.default_rng(5)
    delta = inc.SMOOTH_LENGTH
    x = np.concatenate([rng.normal(scale=3 * delta, size=5000),
                        shift - np.array([0.0, -0.0, delta, 0.5 * delta, np.nextafter(delta, 0)]),
                        [np.inf, -np.inf, np.nan]])
    for slope, ref in ((False, inc._hinge), (True, inc._hinge_slope)):
        out = np.empty(len(x))
        _cdrape.hinges(x, out, shift, -1.0, delta, slope)
        want = ref(shift - x, delta)
        assert np.array_equal(out, want, equal_nan=True)
        assert np.array_equal(np.signbit(out), np.signbit(want))
    with pytest.raises(ValueError, match="differ in size"):
        _cdrape.hinges(x, np.empty(3), shift, -1.0, delta, False)


@pytest.mark.parametrize(("mold", "ply", "iterations"), [
    ("krogh2019-2d", "krogh2019-2d", 12), ("krogh2019-3d", "krogh2019-ex1", 16)])
def test_the_scaled_constraints_are_evaluates_bit_for_bit(mold, ply, iterations, monkeypatch):
    """``ConstraintSet.scaled`` by the kernel (``constraint_rows``) against ``evaluate``
    divided by the scale (minus a lower bound) and times a factor per row in numpy, on
    every set of a plan's first iterations, at points around their starts: the same
    bits, segments with a second free gripper (the negated columns) included."""
    sets = plan_sets(mold, ply, iterations, monkeypatch)
    rng = np.random.default_rng(11)
    two_rows = 0
    for cs in sets:
        x0 = cs.x0()
        factor = 5e-3 / cs.scale
        lower = rng.normal(scale=0.1, size=len(cs.scale))
        two_rows += len(cs._kernel_pattern[1])
        for scale in (0.0, 1e-4, 1e-2):
            x = x0 + rng.normal(scale=scale, size=x0.shape)
            val, jac = cs.evaluate(x)
            for low in (None, lower):
                want_val = val / cs.scale if low is None else val / cs.scale - low
                got_val, got_jac = cs.scaled(x, factor, low)
                assert np.array_equal(got_val, want_val)
                assert np.array_equal(got_jac, jac * factor[:, None])
                assert np.array_equal(np.signbit(got_jac), np.signbit(jac * factor[:, None]))
    assert two_rows > 0


def test_constraint_rows_refuses_sizes_that_do_not_match():
    m, n = 3, 6
    own = np.zeros((m, 3), dtype=np.int64)
    args = [np.zeros(m), np.zeros((m, 3)), np.ones(m), np.zeros(0), np.ones(m), own,
            np.zeros(0, dtype=np.int64), np.zeros((0, 3), dtype=np.int64),
            np.arange(3, dtype=np.int64), np.empty(m), np.empty((m, n))]
    _cdrape.constraint_rows(*args)  # consistent: accepted
    bad = list(args)
    bad[5] = np.full((m, 3), n, dtype=np.int64)  # a column past the Jacobian
    with pytest.raises(ValueError, match="constraint_rows"):
        _cdrape.constraint_rows(*bad)
    bad = list(args)
    bad[2] = np.ones(m + 1)
    with pytest.raises(ValueError, match="constraint_rows"):
        _cdrape.constraint_rows(*bad)


def test_the_fused_linear_value_is_the_kernels_pieces(monkeypatch):
    """``_cdrape.linear_value`` and ``linear_grad`` (``FUSED_LINEAR_VALUE``) against the
    value and gradient computed from the kernel's pieces and numpy at every call of
    Example 2's first iterations: bit for bit."""
    if inc.kernel_module() is None:
        pytest.skip("built without a C compiler (or FLEXPLAN_COMPILED=0)")
    problem = load_problem(ROOT / "molds/krogh2019-3d.yaml", ROOT / "plies/krogh2019-ex2.yaml")
    problem = replace(problem, settings=replace(problem.settings, step_method="linearized",
                                                max_iterations=25))
    value, grad = inc._LinearDrapeObjective.value, inc._LinearDrapeObjective.grad
    checked = [0, 0]

    def both(o, v):
        monkeypatch.setattr(inc, "FUSED_LINEAR_VALUE", False)
        want = value(o, v)
        monkeypatch.setattr(inc, "FUSED_LINEAR_VALUE", True)
        got = value(o, v)
        assert got == want or (np.isnan(got) and np.isnan(want))
        checked[0] += 1
        return got

    def both_grad(o, v):
        monkeypatch.setattr(inc, "FUSED_LINEAR_VALUE", False)
        want = grad(o, v)
        monkeypatch.setattr(inc, "FUSED_LINEAR_VALUE", True)
        got = grad(o, v)
        np.testing.assert_array_equal(got, want)
        checked[1] += 1
        return got

    monkeypatch.setattr(inc._LinearDrapeObjective, "value", both)
    monkeypatch.setattr(inc._LinearDrapeObjective, "grad", both_grad)
    inc.plan_drape(problem, workers=1)
    assert checked[0] > 200 and checked[1] > 100


def test_the_kernels_sums_are_numpys():
    """The pairwise sum of ``linear_value`` (its target term alone: P = (x, 0, 0), targets
    at 0, weights 1) equals numpy's ``sum`` for every length up to 600 and a few beyond."""
    if inc.kernel_module() is None:
        pytest.skip("built without a C compiler (or FLEXPLAN_COMPILED=0)")
    k = inc.kernel_module()
    rng = np.random.default_rng(8)
    none, none3 = np.zeros(0), np.zeros((0, 3))
    for n in [*range(1, 600), 1000, 4097]:
        x = np.abs(rng.standard_normal(n)) * np.exp(rng.uniform(-20, 20, n))
        P = np.zeros((n, 3))
        P[:, 0] = x
        f = k.linear_value((none, none3, none3, none, none, none, P,
                            np.arange(n, dtype=np.int64), np.zeros((n, 3)), np.ones(n), none),
                           (1.0, 1.0, 1.0, 0.0, 0.0, 1e-4, 1e-6, 1e-3, 0.0, 0.0, 1.0, 0.0),
                           (False, False, False, False))
        assert f == float(np.sum(x)), n
    with pytest.raises(ValueError, match="sizes do not match"):
        k.linear_value((none, none3, none3, none, none, none, np.zeros((2, 3)),
                        np.array([5], dtype=np.int64), np.zeros((1, 3)), np.ones(1), none),
                       (1.0,) * 12, (False,) * 4)


def test_the_gradient_kernel_refuses_mismatched_arrays():
    if inc.kernel_module() is None:
        pytest.skip("built without a C compiler (or FLEXPLAN_COMPILED=0)")
    k = inc.kernel_module()
    none, none3, rows = np.zeros(0), np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    P, gP, gy = np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(4)
    par = (1.0, 1e-4, 0.0, 0.0, 1.0, 1.0, 1e-6, -1.0, -1.0, 0.0, 0.0, 0.0)
    arrays = (none, none3, none3, none, none, none, none, P, np.zeros((1, 3)), np.ones(1), gy,
              gP)
    k.linear_grad(arrays, (rows, rows, rows, np.array([1], dtype=np.int64)), par,
                  (False, False, False))
    np.testing.assert_array_equal(gy, 0.0)
    for free in (np.array([2], dtype=np.int64), np.array([-1], dtype=np.int64)):
        with pytest.raises(ValueError, match="sizes do not match"):  # a gripper past P
            k.linear_grad(arrays, (rows, rows, rows, free), par, (False, False, False))
    with pytest.raises(ValueError, match="sizes do not match"):  # angles past y
        k.linear_grad(arrays, (rows, rows, rows, np.array([1], dtype=np.int64)),
                      (*par[:10], 5.0, 0.0), (False, False, False))
