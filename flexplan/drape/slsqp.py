"""SLSQP as ``scipy.optimize.minimize(method="SLSQP")`` runs it, without its wrappers.

A plan solves ~1,000 small SLSQP problems (Example 2: 973 linearized subproblems of 3-15
variables, ~15 iterations each), so the per-call work of ``minimize`` around SLSQP's own
routine counts: the standardization of bounds and constraints, ``ScalarFunction`` with
its array-API conversions and copies, the constraint wrappers. ``minimize`` here drives
scipy's routine (``scipy.optimize._slsqplib.slsqp``, scipy >= 1.16) in the loop
``scipy.optimize._slsqp_py._minimize_slsqp`` runs, with the same arrays, the same calls
of the objective (a value only where ``x`` changed, as ``ScalarFunction`` memoizes) and
of the constraints, so the same iterates to the last bit and the same result fields
(``x``, ``fun``, ``jac``, ``nit``, ``nfev``, ``njev``, ``status``, ``message``,
``success``).

Where the routine is not there or does not give scipy's own answer on a small test
problem (``direct_agrees``, checked once), or the problem is not of the kind handled here
(finite bounds on every variable, inequality constraints with a Jacobian), it calls
``scipy.optimize.minimize``. ``DIRECT`` False switches the driver off (tests)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cache
from typing import Any

import numpy as np
from scipy.optimize import OptimizeResult
from scipy.optimize import minimize as scipy_minimize

try:  # scipy >= 1.16: the C translation of Kraft's routine
    from scipy.optimize._slsqplib import slsqp as _slsqp_routine
except ImportError:  # older scipy: its Fortran routine, another interface
    _slsqp_routine = None

FloatArray = np.ndarray

#: Use the direct driver where it agrees with scipy (tests switch it off to compare).
DIRECT = True

#: ``minimize``'s messages by SLSQP's exit mode (as scipy words them).
EXIT_MODES = {
    -1: "Gradient evaluation required (g & a)",
    0: "Optimization terminated successfully",
    1: "Function evaluation required (f & c)",
    2: "More equality constraints than independent variables",
    3: "More than 3*n iterations in LSQ subproblem",
    4: "Inequality constraints incompatible",
    5: "Singular matrix E in LSQ subproblem",
    6: "Singular matrix C in LSQ subproblem",
    7: "Rank-deficient equality constraint subproblem HFTI",
    8: "Positive directional derivative for linesearch",
    9: "Iteration limit reached",
}


def minimize(fun: Callable[[FloatArray], float], x0: FloatArray, *,
             jac: Callable[[FloatArray], FloatArray], bounds: Sequence[tuple[float, float]],
             constraints: Sequence[dict[str, Any]] = (),
             options: dict[str, Any] | None = None) -> OptimizeResult:
    """``scipy.optimize.minimize(fun, x0, jac=jac, method="SLSQP", bounds=bounds,
    constraints=constraints, options=options)``, the same result to the last bit.

    ``bounds``: ``(lower, upper)`` per variable; ``constraints``: dicts of ``type``
    "ineq", ``fun`` and ``jac`` as ``minimize`` takes them; ``options``: ``maxiter`` and
    ``ftol`` (defaults 100 and 1e-6, as scipy's)."""
    options = dict(options or {})
    maxiter = int(options.pop("maxiter", 100))
    ftol = float(options.pop("ftol", 1e-6))
    if not _handled(bounds, constraints, options, len(np.atleast_1d(x0))):
        return _scipy(fun, x0, jac, bounds, constraints, {**options, "maxiter": maxiter,
                                                            "ftol": ftol})
    return _direct(fun, x0, jac, bounds, constraints, maxiter, ftol)


def _scipy(fun, x0, jac, bounds, constraints, options) -> OptimizeResult:
    return scipy_minimize(fun, x0, jac=jac, method="SLSQP", bounds=bounds,
                          constraints=constraints, options=options)


def _handled(bounds, constraints, options, n: int) -> bool:
    """Whether the direct driver takes this problem: switched on and checked, no other
    option, finite bounds on all ``n`` variables, not all of them fixed (``minimize``
    answers that case without SLSQP), inequality constraints with a callable ``jac``."""
    if not DIRECT or options or not direct_agrees() or len(bounds) != n or n == 0:
        return False
    b = np.asarray(bounds, dtype=float)
    if b.shape != (n, 2) or not np.all(np.isfinite(b)) or np.all(b[:, 0] == b[:, 1]):
        return False
    return all(c.get("type") == "ineq" and callable(c.get("jac")) and not c.get("args")
               for c in constraints)


def _direct(fun, x0, jac, bounds, constraints, maxiter: int, ftol: float
            ) -> OptimizeResult:
    """``_minimize_slsqp``'s loop for finite bounds and inequality constraints."""
    b = np.asarray(bounds, dtype=float)
    lo, hi = b[:, 0].copy(), b[:, 1].copy()
    x = np.clip(np.asarray(x0, dtype=float).reshape(-1), lo, hi)
    n = len(x)
    cons = [(c["fun"], c["jac"]) for c in constraints]
    sizes = [len(np.atleast_1d(f(x))) for f, _ in cons]
    m = sum(sizes)
    state = {"acc": ftol, "alpha": 0.0, "f0": 0.0, "gs": 0.0, "h1": 0.0, "h2": 0.0,
             "h3": 0.0, "h4": 0.0, "t": 0.0, "t0": 0.0, "tol": 10.0 * ftol, "exact": 0,
             "inconsistent": 0, "reset": 0, "iter": 0, "itermax": maxiter, "line": 0,
             "m": m, "meq": 0, "mode": 0, "n": n}
    indices = np.zeros(max(m + 2 * n + 2, 1), dtype=np.int32)
    size = n * (n + 1) // 2 + 3 * m * n + 9 * m + 8 * n * n + 35 * n + 28  # meq = 0
    if m == 0:
        size += 2 * n * (n + 1)
    work = np.zeros(max(size, 1))
    mult = np.zeros(max(1, m + 2 * n + 2))
    C = np.zeros((max(1, m), n), order="F")
    d = np.zeros(max(1, m))

    def values() -> None:
        row = 0
        for (f, _), k in zip(cons, sizes, strict=True):
            d[row:row + k] = np.atleast_1d(f(x)).ravel()
            row += k

    def normals() -> None:
        row = 0
        for (_, g), k in zip(cons, sizes, strict=True):
            C[row:row + k, :] = np.atleast_2d(g(x))
            row += k

    # ScalarFunction's memo: the point of the last value and gradient, each kept until
    # SLSQP moves; each call gets that point's own copy (scipy passes copies too)
    at = x.copy()
    fx = _scalar(fun(at.copy()))
    g = np.atleast_1d(jac(at.copy()))
    nfev = njev = 1
    have_f = have_g = True
    if m:
        normals()
        values()
    while True:
        _slsqp_routine(state, fx, g, C, d, x, mult, lo, hi, work, indices)
        mode = state["mode"]
        if mode in (1, -1) and not np.array_equal(x, at):
            at = x.copy()
            have_f = have_g = False
        if mode == 1:
            if not have_f:
                fx, have_f = _scalar(fun(at.copy())), True
                nfev += 1
            if m:
                values()
        if mode == -1:
            if not have_g:
                g, have_g = np.atleast_1d(jac(at.copy())), True
                njev += 1
            if m:
                normals()
        if abs(mode) != 1:
            break
    return OptimizeResult(x=x, fun=fx, jac=g, nit=state["iter"], nfev=nfev, njev=njev,
                          status=mode, message=EXIT_MODES[mode], success=mode == 0,
                          multipliers=mult[:m])


def _scalar(fx: Any) -> Any:
    """The objective's value as ``ScalarFunction`` keeps it: a scalar as returned, else
    the one element of an array."""
    return fx if np.isscalar(fx) else np.asarray(fx).item()


@cache
def direct_agrees() -> bool:
    """Whether the direct driver gives ``scipy.optimize.minimize``'s answer, bit for bit,
    on a small problem with active bounds and constraints (checked once: the routine is
    scipy's private interface, which a scipy release may change)."""
    if _slsqp_routine is None:
        return False

    def fun(v: FloatArray) -> float:
        return float((v[0] - 1.0) ** 2 + (v[1] - 2.5) ** 2 + 0.1 * np.sin(v[2]))

    def jac(v: FloatArray) -> FloatArray:
        return np.array([2.0 * (v[0] - 1.0), 2.0 * (v[1] - 2.5), 0.1 * np.cos(v[2])])

    A = np.array([[1.0, -2.0, 0.0], [-1.0, -2.0, 0.5], [-1.0, 2.0, 0.0]])
    c = np.array([2.0, 6.0, 2.0])
    cons = [{"type": "ineq", "fun": lambda v: A @ v + c - 0.1 * v[2] ** 2,
             "jac": lambda v: A - np.array([0.0, 0.0, 0.2 * v[2]])[None, :]}]
    bounds = [(0.0, 3.0), (0.0, 3.0), (-1.0, 2.0)]
    x0 = np.array([2.0, 0.0, 1.5])
    try:
        mine = _direct(fun, x0, jac, bounds, cons, 100, 1e-10)
        theirs = _scipy(fun, x0, jac, bounds, cons, {"maxiter": 100, "ftol": 1e-10})
    except Exception:  # any failure of a private interface: use scipy's
        return False
    return bool(np.array_equal(mine.x, theirs.x) and mine.fun == theirs.fun
                and mine.nit == theirs.nit and mine.status == theirs.status
                and mine.nfev == theirs.nfev and mine.njev == theirs.njev)
