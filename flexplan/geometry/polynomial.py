"""Polynomial mold surfaces (paper Appendix A): z = sum_k c_k x^p_k y^q_k [m]."""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from flexplan.geometry.surface import FloatArray, Surface, as_xy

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

    @property
    def degree(self) -> int:
        """Total degree of the polynomial."""
        return int(np.max(self._p + self._q, initial=0))

    def _powers(self, v: FloatArray, e: FloatArray, d: int) -> FloatArray:
        """d-th derivative factor of v^e: e!/(e-d)! v^(e-d), shape ``(n, terms)``."""
        coef = np.ones_like(e)
        for i in range(d):
            coef = coef * (e - i)
        exp = np.maximum(e - d, 0.0)
        with np.errstate(invalid="ignore"):
            out = coef[None, :] * np.power(v[:, None], exp[None, :])
        return np.where(coef[None, :] == 0.0, 0.0, out)

    def _derivative(self, xy: ArrayLike, dx: int, dy: int) -> FloatArray:
        p = as_xy(xy)
        x, y = p[:, 0], (p[:, 1] if self.dim == 3 else np.zeros(len(p)))
        return (self._powers(x, self._p, dx) * self._powers(y, self._q, dy)) @ self._c

    def height(self, xy: ArrayLike) -> FloatArray:
        return self._derivative(xy, 0, 0)

    def gradient(self, xy: ArrayLike) -> FloatArray:
        return np.column_stack([self._derivative(xy, 1, 0), self._derivative(xy, 0, 1)])

    def hessian(self, xy: ArrayLike) -> FloatArray:
        hxx = self._derivative(xy, 2, 0)
        hxy = self._derivative(xy, 1, 1)
        hyy = self._derivative(xy, 0, 2)
        return np.stack([np.stack([hxx, hxy], -1), np.stack([hxy, hyy], -1)], -2)

    def text(self) -> str:
        """The polynomial as a readable string."""
        return " + ".join(f"{c:g}*{format_monomial(p, q)}" for (p, q), c in self.terms.items())
