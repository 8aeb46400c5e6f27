"""The direct SLSQP driver (``flexplan/drape/slsqp.py``) against ``scipy.optimize.minimize``.

The driver runs scipy's own routine in ``_minimize_slsqp``'s loop, so on any problem it
takes it must give ``minimize``'s result to the last bit: the same iterate, value,
gradient, iteration and evaluation counts and exit mode; where it does not take a
problem (or is switched off, or its check fails) ``minimize`` answers.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize as scipy_minimize

from flexplan.config import load_problem
from flexplan.drape import incremental, slsqp

ROOT = Path(__file__).resolve().parents[2]

needs_routine = pytest.mark.skipif(slsqp.routine() is None,
                                   reason="scipy < 1.16: no C SLSQP routine to drive")


@pytest.fixture
def scipy_calls(monkeypatch) -> list[dict]:
    """The calls that reach ``scipy.optimize.minimize`` (its keyword arguments)."""
    import scipy.optimize

    calls: list[dict] = []
    monkeypatch.setattr(scipy.optimize, "minimize",
                        lambda *a, **k: calls.append(k) or scipy_minimize(*a, **k))
    return calls


def problem(rng: np.random.Generator, n: int, m: int):
    """A smooth nonconvex objective with ``m`` quadratic inequality constraints and a
    box; the start is random inside the box (often infeasible)."""
    Q = rng.normal(size=(n, n))
    Q = Q @ Q.T / n + 0.1 * np.eye(n)
    c = rng.normal(size=n)
    w = rng.uniform(0.0, 0.5, size=n)
    A = rng.normal(size=(m, n))
    b = rng.uniform(-0.5, 1.0, size=m)
    D = rng.uniform(0.0, 0.3, size=(m, n))

    def fun(v):
        return float(0.5 * v @ Q @ v + c @ v + np.sum(w * np.sin(3.0 * v)))

    def jac(v):
        return Q @ v + c + 3.0 * w * np.cos(3.0 * v)

    cons = [{"type": "ineq", "fun": lambda v: A @ v + b - D @ (v * v),
             "jac": lambda v: A - 2.0 * D * v[None, :]}] if m else []
    lo = rng.uniform(-2.0, -0.2, size=n)
    hi = rng.uniform(0.2, 2.0, size=n)
    x0 = rng.uniform(lo, hi)
    return fun, jac, cons, list(zip(lo, hi, strict=True)), x0


def same(a, b) -> bool:
    return bool(np.array_equal(a.x, b.x) and a.fun == b.fun and np.array_equal(a.jac, b.jac)
                and (a.nit, a.nfev, a.njev, a.status, a.message, a.success)
                == (b.nit, b.nfev, b.njev, b.status, b.message, b.success))


@needs_routine
def test_the_routine_is_loaded_without_scipy_optimize():
    """In a fresh process: the routine answers its check, ``scipy.optimize`` (~0.3 s of
    imports) is not imported, and neither is it by the 2D kit's plan."""
    code = (
        "import sys; from flexplan.drape import slsqp; assert slsqp.routine() is not None;"
        "from pathlib import Path; from dataclasses import replace;"
        "from flexplan.config import load_problem; from flexplan.drape import incremental;"
        f"p = load_problem(Path({str(ROOT / 'molds/krogh2019-2d.yaml')!r}),"
        f" Path({str(ROOT / 'plies/krogh2019-2d.yaml')!r}));"
        "p = replace(p, settings=replace(p.settings, max_iterations=4));"
        "plan = incremental.plan_drape(p, workers=1); assert len(plan.waypoints) > 3;"
        "print(sorted(m for m in sys.modules if m.startswith('scipy')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert set(ast.literal_eval(out)) <= {"scipy.optimize._slsqplib"}  # the routine at most


@needs_routine
@pytest.mark.parametrize("seed", range(6))
def test_random_problems_get_minimizes_answer_bit_for_bit(seed, scipy_calls):
    rng = np.random.default_rng(seed)
    modes = set()
    for _ in range(25):
        n, m = int(rng.integers(1, 13)), int(rng.integers(0, 9))
        fun, jac, cons, bounds, x0 = problem(rng, n, m)
        maxiter = int(rng.choice([3, 100]))  # a few runs stop at the iteration limit
        options = {"maxiter": maxiter, "ftol": float(rng.choice([1e-6, 1e-9, 1e-12]))}
        mine = slsqp.minimize(fun, x0, jac=jac, bounds=bounds, constraints=cons,
                              options=options)
        theirs = scipy_minimize(fun, x0, jac=jac, method="SLSQP", bounds=bounds,
                                constraints=cons, options=options)
        assert same(mine, theirs), (seed, n, m, mine.message, theirs.message)
        modes.add(int(mine.status))
    assert not scipy_calls  # every problem went through the direct driver
    assert 0 in modes and len(modes) > 1  # converged runs and others (limit, line search)


@needs_routine
def test_the_driver_calls_the_objective_as_scalarfunction_does():
    """A value only where SLSQP moved, a gradient only where one is asked for: the same
    sequence of calls (points and kind) as ``minimize`` makes."""
    rng = np.random.default_rng(7)
    fun, jac, cons, bounds, x0 = problem(rng, 6, 4)

    def logged(log):
        return (lambda v: log.append(("f", v.tobytes())) or fun(v),
                lambda v: log.append(("g", v.tobytes())) or jac(v))

    mine, theirs = [], []
    f, g = logged(mine)
    slsqp.minimize(f, x0, jac=g, bounds=bounds, constraints=cons)
    f, g = logged(theirs)
    scipy_minimize(f, x0, jac=g, method="SLSQP", bounds=bounds, constraints=cons)
    assert mine == theirs and len(mine) > 4


def test_problems_it_does_not_take_go_to_minimize(scipy_calls, monkeypatch):
    calls = scipy_calls
    rng = np.random.default_rng(3)
    fun, jac, cons, bounds, x0 = problem(rng, 4, 2)
    fixed = [(0.5, 0.5)] * 4  # every variable fixed: minimize answers without SLSQP
    r = slsqp.minimize(fun, x0, jac=jac, bounds=fixed, constraints=cons)
    assert np.array_equal(r.x, np.full(4, 0.5))
    open_box = [(-1.0, np.inf)] * 4
    r = slsqp.minimize(fun, x0, jac=jac, bounds=open_box, constraints=cons)
    ref = scipy_minimize(fun, x0, jac=jac, method="SLSQP", bounds=open_box, constraints=cons)
    assert same(r, ref)
    monkeypatch.setattr(slsqp, "DIRECT", False)
    r = slsqp.minimize(fun, x0, jac=jac, bounds=bounds, constraints=cons,
                       options={"ftol": 1e-9})
    assert len(calls) == 3 and calls[-1]["options"] == {"maxiter": 100, "ftol": 1e-9}
    assert r.success


def test_a_routine_that_fails_its_check_leaves_minimize_answering(monkeypatch):
    class Broken:
        @staticmethod
        def slsqp(state, *args):
            state["mode"] = 9  # as if the private interface had changed its meaning
    monkeypatch.setitem(sys.modules, "scipy.optimize._slsqplib", Broken)
    slsqp.routine.cache_clear()
    try:
        assert slsqp.routine() is None
        rng = np.random.default_rng(4)
        fun, jac, cons, bounds, x0 = problem(rng, 5, 3)
        r = slsqp.minimize(fun, x0, jac=jac, bounds=bounds, constraints=cons)
        ref = scipy_minimize(fun, x0, jac=jac, method="SLSQP", bounds=bounds,
                             constraints=cons)
        assert same(r, ref)
    finally:
        monkeypatch.undo()
        slsqp.routine.cache_clear()


@needs_routine
@pytest.mark.parametrize("method", ["linearized", "slsqp"])
def test_the_2d_plan_is_the_same_to_the_bit_either_way(method, monkeypatch):
    """The plans' waypoints with the direct driver and with ``minimize``: the linearized
    subproblems and (``slsqp``) SLSQP on the model itself, projections included."""
    p = load_problem(ROOT / "molds/krogh2019-2d.yaml", ROOT / "plies/krogh2019-2d.yaml")
    p = replace(p, settings=replace(p.settings, step_method=method, max_iterations=12))
    direct = incremental.plan_drape(p, workers=1)
    monkeypatch.setattr(slsqp, "DIRECT", False)
    scipys = incremental.plan_drape(p, workers=1)
    assert len(direct.waypoints) == len(scipys.waypoints) > 5
    for a, b in zip(direct.waypoints, scipys.waypoints, strict=True):
        assert np.array_equal(a.positions, b.positions)
    assert direct.evaluations == scipys.evaluations
