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

The routine is loaded from its file (``routine``), not through ``scipy.optimize``, whose
package import takes ~0.3 s of every ``flexplan`` process (numpy's and scipy's linear
algebra, sparse, special functions...: a quarter of the 2D kit's wall time); flexplan
needs nothing else of it (``Result`` stands for its ``OptimizeResult``). Where the
routine is not there (scipy < 1.16) or does not solve a small problem of known answer
(``routine``, checked once), or the problem is not of the kind handled here (finite
bounds on every variable, not all fixed; inequality constraints with a Jacobian), or
``DIRECT`` is False (tests), ``scipy.optimize.minimize`` answers, imported then."""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

FloatArray = np.ndarray

#: Use the direct driver where the routine answers (tests switch it off to compare).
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


class Result(dict):
    """An SLSQP result as scipy's ``OptimizeResult`` holds one: a dict whose keys read and
    write as attributes (``x``, ``fun``, ``nit``, ``status``, ``message``, ...)."""

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError as e:
            raise AttributeError(name) from e

    __setattr__ = dict.__setitem__  # type: ignore[assignment]


def minimize(fun: Callable[[FloatArray], float], x0: FloatArray, *,
             jac: Callable[[FloatArray], FloatArray], bounds: Sequence[tuple[float, float]],
             constraints: Sequence[dict[str, Any]] = (),
             options: dict[str, Any] | None = None) -> Result:
    """``scipy.optimize.minimize(fun, x0, jac=jac, method="SLSQP", bounds=bounds,
    constraints=constraints, options=options)``, the same result to the last bit.

    ``bounds``: ``(lower, upper)`` per variable; ``constraints``: dicts of ``type``
    "ineq", ``fun`` and ``jac`` as ``minimize`` takes them; ``options``: ``maxiter`` and
    ``ftol`` (defaults 100 and 1e-6, as scipy's)."""
    options = dict(options or {})
    maxiter = int(options.pop("maxiter", 100))
    ftol = float(options.pop("ftol", 1e-6))
    slsqp = routine() if DIRECT else None
    box = None if slsqp is None else _handled(bounds, constraints, options,
                                              len(np.atleast_1d(x0)))
    if box is None:
        return _scipy(fun, x0, jac, bounds, constraints, {**options, "maxiter": maxiter,
                                                            "ftol": ftol})
    return _direct(slsqp, fun, x0, jac, box, constraints, maxiter, ftol)


def _scipy(fun, x0, jac, bounds, constraints, options) -> Result:
    from scipy.optimize import minimize as scipy_minimize  # ~0.3 s: only when needed

    return Result(scipy_minimize(fun, x0, jac=jac, method="SLSQP", bounds=bounds,
                                 constraints=constraints, options=options))


def _handled(bounds, constraints, options, n: int) -> FloatArray | None:
    """The bounds ``(n, 2)`` where the direct driver takes this problem: no other option,
    finite bounds on all ``n`` variables, not all of them fixed (``minimize`` answers
    that case without SLSQP), inequality constraints with a callable ``jac``; else
    None."""
    if options or len(bounds) != n or n == 0:
        return None
    b = np.asarray(bounds, dtype=float)
    if b.shape != (n, 2) or not np.all(np.isfinite(b)) or np.all(b[:, 0] == b[:, 1]):
        return None
    if not all(c.get("type") == "ineq" and callable(c.get("jac")) and not c.get("args")
               for c in constraints):
        return None
    return b


def _direct(slsqp: Callable, fun, x0, jac, box: FloatArray, constraints, maxiter: int,
            ftol: float) -> Result:
    """``_minimize_slsqp``'s loop for finite bounds ``box`` ``(n, 2)`` and inequality
    constraints, around the routine ``slsqp``."""
    lo, hi = box[:, 0].copy(), box[:, 1].copy()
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
        slsqp(state, fx, g, C, d, x, mult, lo, hi, work, indices)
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
    return Result(x=x, fun=fx, jac=g, nit=state["iter"], nfev=nfev, njev=njev,
                          status=mode, message=EXIT_MODES[mode], success=mode == 0,
                          multipliers=mult[:m])


def _scalar(fx: Any) -> Any:
    """The objective's value as ``ScalarFunction`` keeps it: a scalar as returned, else
    the one element of an array."""
    return fx if np.isscalar(fx) else np.asarray(fx).item()


@cache
def routine() -> Callable | None:
    """scipy's C SLSQP routine (``scipy.optimize._slsqplib.slsqp``, scipy >= 1.16), loaded
    from its file without the ``scipy.optimize`` package, if it solves a small problem of
    known answer; else None. Checked once: the routine is scipy's private interface, which
    a release may change (the tests compare the driver with ``minimize`` bit for bit)."""
    module = sys.modules.get("scipy.optimize._slsqplib")
    try:
        if module is None:
            module = _load_extension("scipy", "optimize", "_slsqplib")
        slsqp = None if module is None else getattr(module, "slsqp", None)
        return slsqp if slsqp is not None and _solves_known_problem(slsqp) else None
    except Exception:  # any failure of a private interface: minimize answers
        return None


def _load_extension(package: str, *parts: str):
    """The compiled module ``package.parts...`` loaded from its file, without running the
    ``__init__`` of the packages it sits in; None where there is no such file."""
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        return None
    folder = Path(spec.origin).parent.joinpath(*parts[:-1])
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = folder / f"{parts[-1]}{suffix}"
        if path.exists():
            name = ".".join((package, *parts))
            ext = importlib.util.spec_from_file_location(name, path)
            if ext is None or ext.loader is None:
                return None
            module = importlib.util.module_from_spec(ext)
            ext.loader.exec_module(module)
            return module
    return None


def _solves_known_problem(slsqp: Callable) -> bool:
    """Whether the driver around ``slsqp`` finds the optimum of scipy's own SLSQP example
    (``minimize``'s documentation: (x - 1)^2 + (y - 2.5)^2 under three linear
    constraints, x, y >= 0; the optimum (1.4, 1.7) on the first, found here from (2, 0))."""
    A = np.array([[1.0, -2.0], [-1.0, -2.0], [-1.0, 2.0]])
    b = np.array([2.0, 6.0, 2.0])
    cons = [{"type": "ineq", "fun": lambda v: A @ v + b, "jac": lambda v: A}]
    r = _direct(slsqp, lambda v: float((v[0] - 1.0) ** 2 + (v[1] - 2.5) ** 2), [2.0, 0.0],
                lambda v: np.array([2.0 * (v[0] - 1.0), 2.0 * (v[1] - 2.5)]),
                np.array([[0.0, 10.0], [0.0, 10.0]]), cons, 100, 1e-10)
    return bool(r.status == 0 and 0 < r.nit < 100
                and np.max(np.abs(r.x - np.array([1.4, 1.7]))) < 1e-8)
