"""Polynomial mold surfaces (paper Appendix A): z = sum_k c_k x^p_k y^q_k [m]."""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from flexplan.compiled import compiled_allowed
from flexplan.geometry.surface import FloatArray, Surface, as_xy

#: The Horner kernel (``_cpoly.c``) where it is built, else None: the same values as
#: ``_Horner`` bit for bit, without numpy's per-call overhead; off, like the other
#: compiled kernels, with the environment variable ``FLEXPLAN_COMPILED=0``.
try:
    from flexplan.geometry import _cpoly
except ImportError:  # an install without a C compiler: the numpy and Python schemes
    _cpoly = None
if not compiled_allowed():
    _cpoly = None

_FACTOR = re.compile(r"^\s*([xy])\s*(?:(?:\^|\*\*)\s*(\d+))?\s*$")


def parse_monomial(text: str) -> tuple[int, int]:
    """Exponents ``(p, q)`` of the monomial x^p y^q written as ``"1"``, ``"x"``, ``"x^2*y"``, ...

    Factors are ``x`` or ``y`` with an optional power (``^n`` or ``**n``), joined by ``*``.
    Raises ``ValueError`` with a one-line reason otherwise.
    """
    s = str(text).strip()
    if s == "1":
        return 0, 0
    if not s:
        raise ValueError("empty monomial")
    p = q = 0
    for factor in re.split(r"\*(?!\*)", s.replace("**", "^")):
        m = _FACTOR.match(factor)
        if m is None:
            raise ValueError(
                f"cannot parse monomial {text!r}: use '1' or factors x, y, x^n, y^n joined by '*'"
            )
        power = int(m.group(2)) if m.group(2) else 1
        if m.group(1) == "x":
            p += power
        else:
            q += power
    return p, q


def format_monomial(p: int, q: int) -> str:
    """Inverse of ``parse_monomial``: ``(2, 1)`` -> ``"x^2*y"``."""
    parts = [f"{v}^{e}" if e > 1 else v for v, e in (("x", p), ("y", q)) if e > 0]
    return "*".join(parts) if parts else "1"


class PolynomialSurface(Surface):
    """z = sum c_pq x^p y^q [m] on a rectangle; ``dim == 2`` when no term contains y.

    Parameters
    ----------
    terms : mapping ``(p, q) -> c`` of exponents to coefficients [m^(1-p-q)]
    x_range : ``(x_min, x_max)`` [m]
    y_range : ``(y_min, y_max)`` [m]; ``None`` for a 2D surface z(x)
    """

    def __init__(self, terms: Mapping[tuple[int, int], float], x_range: tuple[float, float],
                 y_range: tuple[float, float] | None = None):
        merged: dict[tuple[int, int], float] = {}
        for (p, q), c in terms.items():
            merged[(int(p), int(q))] = merged.get((int(p), int(q)), 0.0) + float(c)
        self.terms = dict(sorted(merged.items()))
        self._p = np.array([k[0] for k in self.terms], dtype=float)
        self._q = np.array([k[1] for k in self.terms], dtype=float)
        self._c = np.array(list(self.terms.values()), dtype=float)
        self.dim = 2 if y_range is None else 3
        if self.dim == 2 and np.any(self._q > 0):
            raise ValueError("a 2D surface z(x) cannot contain y")
        self.x_range = (float(x_range[0]), float(x_range[1]))
        self.y_range = (-np.inf, np.inf) if y_range is None else (float(y_range[0]),
                                                                  float(y_range[1]))
        # Horner's scheme (``_Horner``); the former np.power evaluation, unchanged, for
        # negative exponents, which only the Python API lets through (it takes such a
        # power as 1: ``_powers`` clamps exponents at 0)
        self._general = bool(np.any(self._p < 0) or np.any(self._q < 0))
        self._horners: dict[tuple[int, int], _Horner] = {}
        self._packed: dict[tuple[tuple[int, int], ...], tuple[np.ndarray, np.ndarray]] = {}

    @property
    def degree(self) -> int:
        """Total degree of the polynomial."""
        return int(np.max(self._p + self._q, initial=0))

    def _powers(self, v: FloatArray, e: FloatArray, d: int) -> FloatArray:
        """d-th derivative factor of v^e: e!/(e-d)! v^(e-d), shape ``(n, terms)``.

        The former evaluation by ``np.power``, kept for negative exponents."""
        coef = np.ones_like(e)
        for i in range(d):
            coef = coef * (e - i)
        exp = np.maximum(e - d, 0.0)
        with np.errstate(invalid="ignore"):
            out = coef[None, :] * np.power(v[:, None], exp[None, :])
        return np.where(coef[None, :] == 0.0, 0.0, out)

    def _general_derivatives(self, xy: ArrayLike, orders: tuple[tuple[int, int], ...]
                             ) -> FloatArray:
        p = as_xy(xy)
        x, y = p[:, 0], (p[:, 1] if self.dim == 3 else np.zeros(len(p)))
        return np.column_stack([
            (self._powers(x, self._p, dx) * self._powers(y, self._q, dy)) @ self._c
            for dx, dy in orders])

    def _horner(self, dx: int, dy: int) -> _Horner:
        h = self._horners.get((dx, dy))
        if h is None:
            h = self._horners[(dx, dy)] = _Horner(self.terms, dx, dy)
        return h

    def packed_schemes(self, orders: tuple[tuple[int, int], ...]
                       ) -> tuple[np.ndarray, np.ndarray] | None:
        """The Horner schemes of ``orders`` ``((dx, dy), ...)`` as the compiled kernels read
        them (``_cpoly``, and ``_cdrape`` through ``ConstraintSet._kernel``): an int64
        array (per scheme its number of rows, then each row's length) and the float64
        coefficients in order (``_Horner.rows`` flattened); cached; None for a polynomial
        evaluated in general form (negative exponents)."""
        if self._general:
            return None
        packed = self._packed.get(orders)
        if packed is None:
            schemes = [self._horner(dx, dy).rows for dx, dy in orders]
            ints = [v for rows in schemes for v in (len(rows), *(len(r) for r in rows))]
            coef = [c for rows in schemes for r in rows for c in r]
            packed = self._packed[orders] = (np.array(ints, dtype=np.int64),
                                             np.array(coef, dtype=float))
        return packed

    def _derivatives(self, xy: ArrayLike, orders: tuple[tuple[int, int], ...]) -> FloatArray:
        """The partial derivatives d^(dx+dy) h / dx^dx dy^dy for ``orders`` ``((dx, dy), ...)``
        at ``xy`` ``(n, 2)`` [m]: ``(n, len(orders))``."""
        if self._general:
            return self._general_derivatives(xy, orders)
        p = as_xy(xy)
        if _cpoly is not None and p.shape[1] == 2:
            packed = self.packed_schemes(orders)
            out = np.empty((len(p), len(orders)))
            _cpoly.derivatives(packed[0], packed[1], np.ascontiguousarray(p), out)
            return out
        horners = [self._horner(dx, dy) for dx, dy in orders]
        if len(p) <= _SCALAR_POINTS:
            return np.array([[h.scalar(x, y) for h in horners] for x, y in p.tolist()],
                            dtype=float).reshape(len(p), len(orders))
        x, y = p[:, 0], p[:, 1]
        out = np.empty((len(p), len(orders)))
        for k, h in enumerate(horners):
            h.evaluate(x, y, out[:, k])
        return out

    def horner_rows(self, dx: int, dy: int) -> list[tuple[float, ...]] | None:
        """The Horner scheme of d^(dx+dy) h / dx^dx dy^dy (``_Horner.rows``: per power of y,
        highest first, the coefficients of its polynomial in x, highest power first), or
        None for a polynomial evaluated in general form (negative exponents)."""
        return None if self._general else self._horner(dx, dy).rows

    def height(self, xy: ArrayLike) -> FloatArray:
        return self._derivatives(xy, _HEIGHT)[:, 0]

    def gradient(self, xy: ArrayLike) -> FloatArray:
        return self._derivatives(xy, _GRADIENT)

    def height_and_gradient(self, xy: ArrayLike) -> tuple[FloatArray, FloatArray]:
        d = self._derivatives(xy, _HEIGHT + _GRADIENT)  # each order on its own: the same
        return d[:, 0], d[:, 1:]

    def normal(self, xy: ArrayLike) -> FloatArray:
        p = as_xy(xy)
        if _cpoly is None or self._general or p.shape[1] != 2:
            return super().normal(p)
        packed = self.packed_schemes(_GRADIENT)
        out = np.empty((len(p), 3))
        _cpoly.normals(packed[0], packed[1], np.ascontiguousarray(p), out)
        return out

    def hessian(self, xy: ArrayLike) -> FloatArray:
        d = self._derivatives(xy, _HESSIAN)  # hxx, hxy, hyy
        return d[:, [0, 1, 1, 2]].reshape(-1, 2, 2)

    def text(self) -> str:
        """The polynomial as a readable string."""
        return " + ".join(f"{c:g}*{format_monomial(p, q)}" for (p, q), c in self.terms.items())


_HEIGHT = ((0, 0),)
_GRADIENT = ((1, 0), (0, 1))
_HESSIAN = ((2, 0), (1, 1), (0, 2))
#: Up to this many points, ``_Horner`` runs on Python floats: the same operations in the
#: same order (so the same results), without numpy's per-call overhead.
_SCALAR_POINTS = 4


def _falling(e: int, d: int) -> int:
    """e (e - 1) ... (e - d + 1): the factor of d x^(e-d) / dx^d for x^e (0 when d > e)."""
    out = 1
    for i in range(d):
        out *= e - i
    return out


class _Horner:
    """One partial derivative d^(dx+dy) h / dx^dx dy^dy of a polynomial with non-negative
    integer exponents, by Horner's scheme: in y over polynomials in x, each in turn by
    Horner's scheme, with in-place operations on ``(n,)`` arrays (no ``(n, terms)`` tables,
    whose fresh memory costs more than the arithmetic on large batches)."""

    def __init__(self, terms: Mapping[tuple[int, int], float], dx: int, dy: int):
        by_y: dict[int, dict[int, float]] = {}
        for (p, q), c in terms.items():
            f = _falling(p, dx) * _falling(q, dy)
            if f != 0:
                by_y.setdefault(q - dy, {})[p - dx] = c * f
        #: for y^m down to y^0 (m the highest power of y): the coefficients of the polynomial
        #: in x that multiplies it, highest power of x first; () where there is none. Empty
        #: for a zero derivative.
        self.rows: list[tuple[float, ...]] = [
            tuple(by_y[j].get(i, 0.0) for i in range(max(by_y[j]), -1, -1)) if j in by_y else ()
            for j in range(max(by_y, default=-1), -1, -1)]

    @staticmethod
    def _in_x(coef: tuple[float, ...], x: FloatArray, out: FloatArray) -> FloatArray:
        """sum coef[k] x^(m-k) into ``out``."""
        if len(coef) == 1:
            out.fill(coef[0])
            return out
        np.multiply(x, coef[0], out=out)
        for c in coef[1:-1]:
            if c != 0.0:
                out += c
            out *= x
        if coef[-1] != 0.0:
            out += coef[-1]
        return out

    @staticmethod
    def _scalar_in_x(coef: tuple[float, ...], x: float) -> float:
        """``_in_x`` of one point."""
        if len(coef) == 1:
            return coef[0]
        out = x * coef[0]
        for c in coef[1:-1]:
            if c != 0.0:
                out += c
            out *= x
        if coef[-1] != 0.0:
            out += coef[-1]
        return out

    def scalar(self, x: float, y: float) -> float:
        """``evaluate`` of one point, operation for operation."""
        rows = self.rows
        if not rows:
            return 0.0
        out = self._scalar_in_x(rows[0], x)
        for row in rows[1:]:
            out *= y
            if not row:
                continue
            if len(row) == 1:
                if row[0] != 0.0:
                    out += row[0]
                continue
            out += self._scalar_in_x(row, x)
        return out

    def evaluate(self, x: FloatArray, y: FloatArray, out: FloatArray) -> FloatArray:
        """The derivative at ``(x, y)`` ``(n,)`` [m] into ``out`` ``(n,)``, which it returns."""
        rows = self.rows
        if not rows:
            out.fill(0.0)
            return out
        self._in_x(rows[0], x, out)
        tmp = None
        for row in rows[1:]:
            out *= y
            if not row:
                continue
            if len(row) == 1:
                if row[0] != 0.0:
                    out += row[0]
                continue
            if tmp is None:
                tmp = np.empty(len(out))
            out += self._in_x(row, x, tmp)
        return out
