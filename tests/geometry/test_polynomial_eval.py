"""Polynomial mold evaluation (Horner's scheme and its path for a few points) against a
straightforward term-by-term reference; normals and cell angles against their textbook
formulas."""

from __future__ import annotations

import numpy as np
import pytest

from flexplan.geometry import PolynomialSurface
from flexplan.geometry import polynomial as polynomial_module
from flexplan.geometry.cells import cell_cos_angle

#: Round-off allowance relative to the sum of the terms' magnitudes.
RTOL = 1e-13


def falling(e: float, d: int) -> float:
    out = 1.0
    for i in range(d):
        out *= e - i
    return out


def reference(s: PolynomialSurface, xy: np.ndarray, dx: int, dy: int,
              magnitude: bool = False) -> np.ndarray:
    """d^(dx+dy) h / dx^dx dy^dy term by term with float powers (or the sum of the terms'
    magnitudes with ``magnitude``)."""
    x = xy[:, 0]
    y = xy[:, 1] if s.dim == 3 else np.zeros(len(xy))
    out = np.zeros(len(xy))
    for (p, q), c in s.terms.items():
        f = c * falling(p, dx) * falling(q, dy)
        if f == 0.0:
            continue
        t = f * np.power(x, float(p - dx)) * np.power(y, float(q - dy))
        out += np.abs(t) if magnitude else t
    return out


def random_surface(seed: int, dim: int, degree: int, density: float = 0.7
                   ) -> PolynomialSurface:
    """Random terms up to ``degree`` with coefficients spread over five decades."""
    rng = np.random.default_rng(seed)
    terms = {(p, q): rng.normal() * 10.0 ** rng.uniform(-2, 3)
             for p in range(degree + 1) for q in range(degree + 1 if dim == 3 else 1)
             if p + q <= degree and rng.random() < density}
    return PolynomialSurface(terms or {(0, 0): 1.0}, (-0.3, 0.6),
                             (-0.4, 0.5) if dim == 3 else None)


SURFACES = {
    **{f"3d-deg{d}-{s}": (s, 3, d) for d in (0, 1, 2, 3, 5, 8) for s in range(3)},
    **{f"2d-deg{d}-{s}": (s, 2, d) for d in (0, 1, 3, 5, 7) for s in range(2)},
    "3d-sparse": (11, 3, 6, 0.2),
    "2d-sparse": (12, 2, 9, 0.2),
}


def points(s: PolynomialSurface, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.5, 0.7, (n, 2))
    xy[:3] = [[0.0, 0.0], [0.0, -0.3], [-0.2, 0.0]]
    return xy


def check(s: PolynomialSurface, xy: np.ndarray) -> None:
    h, g, hess = s.height(xy), s.gradient(xy), s.hessian(xy)
    assert h.shape == (len(xy),) and g.shape == (len(xy), 2) and hess.shape == (len(xy), 2, 2)
    for got, (dx, dy) in [(h, (0, 0)), (g[:, 0], (1, 0)), (g[:, 1], (0, 1)),
                          (hess[:, 0, 0], (2, 0)), (hess[:, 0, 1], (1, 1)),
                          (hess[:, 1, 0], (1, 1)), (hess[:, 1, 1], (0, 2))]:
        want = reference(s, xy, dx, dy)
        scale = reference(s, np.abs(xy), dx, dy, magnitude=True)
        assert np.all(np.abs(got - want) <= RTOL * scale + 1e-300), (dx, dy)


@pytest.mark.parametrize("name", SURFACES)
def test_matches_term_by_term_reference(name: str) -> None:
    s = random_surface(*SURFACES[name])
    check(s, points(s, 300))


@pytest.mark.parametrize("name", SURFACES)
def test_few_points_equal_the_batch(name: str) -> None:
    """The Python-float path for a few points gives the batch's values exactly."""
    s = random_surface(*SURFACES[name])
    xy = points(s, 40, seed=1)
    batch = (s.height(xy), s.gradient(xy), s.hessian(xy), s.normal(xy))
    for k in range(0, 40, 4):
        for m in (1, 2, polynomial_module._SCALAR_POINTS):
            few = xy[k:k + m]
            for got, want in zip((s.height(few), s.gradient(few), s.hessian(few), s.normal(few)),
                                 batch, strict=True):
                np.testing.assert_array_equal(got, want[k:k + m])
    np.testing.assert_array_equal(s.height(xy[0]), batch[0][:1])  # a (2,) point


def test_point_layouts_and_empty_input() -> None:
    s = random_surface(3, 3, 4)
    xy = points(s, 20)
    xyz = np.column_stack([xy, np.arange(20.0)])
    np.testing.assert_array_equal(s.height(xyz), s.height(xy))
    np.testing.assert_array_equal(s.gradient(xyz[::-1]), s.gradient(xy[::-1]))
    empty = np.zeros((0, 2))
    assert s.height(empty).shape == (0,)
    assert s.gradient(empty).shape == (0, 2)
    assert s.hessian(empty).shape == (0, 2, 2)
    assert s.normal(empty).shape == (0, 3)


def test_2d_surface_ignores_y() -> None:
    s = random_surface(4, 2, 5)
    xy = points(s, 30)
    x0 = np.column_stack([xy[:, 0], np.zeros(30)])
    for f in (s.height, s.gradient, s.hessian):
        np.testing.assert_array_equal(f(xy), f(x0))
    np.testing.assert_array_equal(s.gradient(xy)[:, 1], 0.0)
    np.testing.assert_array_equal(s.hessian(xy)[:, :, 1], 0.0)


def test_zero_and_constant_polynomials() -> None:
    for terms in ({(0, 0): 0.0}, {(0, 0): 0.05}, {(1, 0): 2.0, (0, 1): -1.0}):
        s = PolynomialSurface(terms, (0.0, 1.0), (0.0, 1.0))
        for n in (3, 30):
            xy = points(s, n)
            check(s, xy)
            np.testing.assert_array_equal(s.hessian(xy), 0.0)


@pytest.mark.parametrize("name", ["3d-deg3-0", "3d-deg5-1", "2d-deg5-0"])
def test_normal_matches_its_formula(name: str) -> None:
    s = random_surface(*SURFACES[name])
    xy = points(s, 100)
    g = s.gradient(xy)
    n = np.column_stack([-g[:, 0], -g[:, 1], np.ones(len(g))])
    np.testing.assert_array_equal(s.normal(xy), n / np.linalg.norm(n, axis=1, keepdims=True))


def reference_cos(positions: np.ndarray, cells: list[tuple[int, int, int, int]]) -> np.ndarray:
    def cos_at(p: np.ndarray, k: int, m: int, n: int) -> float:
        u, v = p[m] - p[k], p[n] - p[k]
        return float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))

    return np.array([0.25 * (cos_at(p, 0, 1, 3) + cos_at(p, 2, 3, 1) - cos_at(p, 1, 2, 0)
                             - cos_at(p, 3, 0, 2)) for p in (positions[list(c)] for c in cells)])


def test_cell_cos_angle_matches_the_corner_formula() -> None:
    rng = np.random.default_rng(6)
    P = rng.normal(size=(60, 3))
    cells = [tuple(int(i) for i in rng.choice(60, 4, replace=False)) for _ in range(200)]
    np.testing.assert_allclose(cell_cos_angle(P, cells), reference_cos(P, cells),
                               rtol=0, atol=1e-15)
    # a sheared parallelogram: cos theta = sin(shear) exactly in exact arithmetic
    shear = 0.3
    quad = np.array([[0, 0, 0], [1, 0, 0], [1 + np.sin(shear), np.cos(shear), 0],
                     [np.sin(shear), np.cos(shear), 0]])
    np.testing.assert_allclose(cell_cos_angle(quad, [(0, 1, 2, 3)]), np.sin(shear),
                               atol=1e-15)
    assert cell_cos_angle(P, []).shape == (0,)


@pytest.mark.parametrize("name", SURFACES)
def test_the_compiled_scheme_is_the_python_scheme_bit_for_bit(name: str, monkeypatch) -> None:
    """``_cpoly.derivatives`` against ``_Horner.evaluate`` (numpy) and ``_Horner.scalar``
    (a few points): every derivative order the surface offers, every size, every bit."""
    cpoly = polynomial_module._cpoly
    if cpoly is None:
        pytest.skip("built without a C compiler (or FLEXPLAN_COMPILED=0)")
    s = random_surface(*SURFACES[name])
    for n in (1, 2, 4, 5, 40, 300):
        xy = points(s, max(n, 3), seed=n)[-n:]
        got = (s.height(xy), s.gradient(xy), s.hessian(xy), *s.height_and_gradient(xy),
               s.normal(xy))
        monkeypatch.setattr(polynomial_module, "_cpoly", None)
        want = (s.height(xy), s.gradient(xy), s.hessian(xy), *s.height_and_gradient(xy),
                s.normal(xy))
        monkeypatch.setattr(polynomial_module, "_cpoly", cpoly)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)


def test_the_compiled_scheme_refuses_mismatched_arrays() -> None:
    cpoly = polynomial_module._cpoly
    if cpoly is None:
        pytest.skip("built without a C compiler (or FLEXPLAN_COMPILED=0)")
    ints, coef = np.array([1, 2], dtype=np.int64), np.array([2.0, 1.0])  # 2x + 1
    xy, out = np.array([[0.5, 0.0], [1.0, 0.0]]), np.empty((2, 1))
    cpoly.derivatives(ints, coef, xy, out)
    np.testing.assert_array_equal(out[:, 0], [2.0, 3.0])
    for bad in ((ints, coef[:1], xy, out), (np.array([2, 2], dtype=np.int64), coef, xy, out),
                (ints, coef, xy, np.empty((3, 1))), (np.array([-1], dtype=np.int64), coef, xy,
                                                      out)):
        with pytest.raises(ValueError, match="do not match"):
            cpoly.derivatives(*bad)
    with pytest.raises(TypeError, match="8-byte"):
        cpoly.derivatives(ints.astype(np.int32), coef, xy, out)
    # normals: the two gradient schemes of h = x^2 + y (d/dx = 2x, d/dy = 1)
    ints2 = np.array([1, 2, 1, 1], dtype=np.int64)
    coef2 = np.array([2.0, 0.0, 1.0])
    normals = np.empty((2, 3))
    cpoly.normals(ints2, coef2, xy, normals)
    g = np.array([[1.0, 1.0], [2.0, 1.0]])
    length = np.sqrt(g[:, 0] ** 2 + g[:, 1] ** 2 + 1.0)
    np.testing.assert_allclose(normals, np.column_stack([-g / length[:, None], 1 / length]),
                               rtol=1e-15)
    for bad in ((ints, coef, xy, normals), (ints2, coef2, xy, np.empty((2, 2)))):
        with pytest.raises(ValueError, match="do not match"):
            cpoly.normals(*bad)
