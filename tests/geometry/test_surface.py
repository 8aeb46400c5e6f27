"""Mold surfaces: derivatives against finite differences, distances against brute force.

Molds: paper Appendix A, Eq. (7) (2D) and Eq. (8) + 0.0815 m (3D); the shipped saddle and
dome; seeded random polynomials.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexplan.errors import GeometryError
from flexplan.geometry import PolynomialSurface, parse_monomial

from . import dome_mold, eq7_mold, eq8_mold, saddle_mold

#: Central-difference step [m]: truncation h^2 f''' / 6 and round-off eps f / h balance
#: near 1e-6 for the paper's coefficients (up to 1.7e4 m^-4).
FD_STEP = 1e-6


def random_polynomial(seed: int, dim: int) -> PolynomialSurface:
    """A dense random polynomial of degree <= 4 with O(1) coefficients on [0, 0.5]^2 m."""
    rng = np.random.default_rng(seed)
    terms = {(p, q): rng.normal() for p in range(5) for q in range(5 if dim == 3 else 1)
             if p + q <= 4}
    return PolynomialSurface(terms, (0.0, 0.5), (0.0, 0.5) if dim == 3 else None)


MOLDS = {
    "eq7": eq7_mold,
    "eq8": eq8_mold,
    "saddle": saddle_mold,
    "dome": dome_mold,
    **{f"random3d-{s}": (lambda s=s: random_polynomial(s, 3)) for s in range(4)},
    **{f"random2d-{s}": (lambda s=s: random_polynomial(s, 2)) for s in range(2)},
}


def sample_xy(surface: PolynomialSurface, n: int, seed: int = 0) -> np.ndarray:
    """``n`` seeded plan-view points inside the domain, ``(n, 2)`` [m] (y = 0 in 2D)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(*surface.x_range, n)
    y = rng.uniform(*surface.y_range, n) if surface.dim == 3 else np.zeros(n)
    return np.column_stack([x, y])


def central_difference(f, xy: np.ndarray, dim: int) -> np.ndarray:
    """Central differences of ``f`` along x and y: ``(n, 2, ...)`` (0 along y in 2D)."""
    cols = []
    for k in range(2):
        if k == 1 and dim == 2:
            cols.append(np.zeros_like(f(xy)))
            continue
        e = np.zeros(2)
        e[k] = FD_STEP
        cols.append((f(xy + e) - f(xy - e)) / (2 * FD_STEP))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("name", MOLDS)
def test_gradient_matches_central_differences(name: str) -> None:
    s = MOLDS[name]()
    xy = sample_xy(s, 50)
    fd = central_difference(s.height, xy, s.dim)
    np.testing.assert_allclose(s.gradient(xy), fd, rtol=1e-7, atol=1e-8)


@pytest.mark.parametrize("name", MOLDS)
@pytest.mark.parametrize("n", [3, 50])  # the scalar path (a few points) and the array one
def test_height_and_gradient_in_one_call_are_those_of_each(name: str, n: int) -> None:
    """The constraints read both at once: the same numbers, bit for bit, as apart."""
    s = MOLDS[name]()
    xy = sample_xy(s, n)
    h, g = s.height_and_gradient(xy)
    np.testing.assert_array_equal(h, s.height(xy))
    np.testing.assert_array_equal(g, s.gradient(xy))
    assert h.shape == (n,) and g.shape == (n, 2)


@pytest.mark.parametrize("name", MOLDS)
def test_hessian_matches_central_differences(name: str) -> None:
    s = MOLDS[name]()
    xy = sample_xy(s, 50)
    fd = central_difference(s.gradient, xy, s.dim)  # fd[:, k, l] = d(dh/dx_l)/dx_k
    np.testing.assert_allclose(s.hessian(xy), fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(s.hessian(xy), np.swapaxes(s.hessian(xy), 1, 2))


@pytest.mark.parametrize("name", MOLDS)
def test_normal_is_unit_and_orthogonal_to_surface_tangents(name: str) -> None:
    s = MOLDS[name]()
    xy = sample_xy(s, 30)
    n, g = s.normal(xy), s.gradient(xy)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-14)
    assert np.all(n[:, 2] > 0)
    tx = np.column_stack([np.ones(len(g)), np.zeros(len(g)), g[:, 0]])
    ty = np.column_stack([np.zeros(len(g)), np.ones(len(g)), g[:, 1]])
    np.testing.assert_allclose(np.sum(n * tx, axis=1), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.sum(n * ty, axis=1), 0.0, atol=1e-14)


@pytest.mark.parametrize("name", ["eq7", "eq8", "saddle", "dome"])
def test_offset_along_normal_is_recovered(name: str) -> None:
    """p = S(u) + d n(u) has foot u and signed normal distance d (|d| below the radius of
    curvature, >= 0.04 m on these molds)."""
    s = MOLDS[name]()
    rng = np.random.default_rng(1)
    lo, hi = 0.15, 0.85  # keep the feet well inside the domain
    xy = sample_xy(s, 40, seed=2)
    xy[:, 0] = s.x_range[0] + (lo + (hi - lo) * rng.random(40)) * np.ptp(s.x_range)
    d = rng.uniform(-0.02, 0.02, 40)
    p = s.point(xy) + d[:, None] * s.normal(xy)
    foot = s.closest_point(p)
    np.testing.assert_allclose(foot[:, 0], xy[:, 0], atol=1e-12)
    if s.dim == 3:
        np.testing.assert_allclose(foot[:, 1], xy[:, 1], atol=1e-12)
    np.testing.assert_allclose(s.normal_distance(p), d, atol=1e-12)


@pytest.mark.parametrize("name", ["eq7", "eq8", "saddle", "dome", "random3d-0"])
def test_closest_point_residual_is_along_the_normal(name: str) -> None:
    s = MOLDS[name]()
    rng = np.random.default_rng(3)
    xy = sample_xy(s, 40, seed=4)
    p = s.point(xy) + np.column_stack([rng.normal(0, 0.01, (40, 2)), rng.normal(0, 0.02, 40)])
    if s.dim == 2:
        p[:, 1] = 0.0
    foot = s.closest_point(p)
    r = p - s.point(foot)
    n = s.normal(foot)
    np.testing.assert_allclose(np.linalg.norm(np.cross(r, n), axis=1), 0.0, atol=1e-13)


def brute_force_distance(s: PolynomialSurface, p: np.ndarray) -> float:
    """Unsigned distance [m] from ``p`` (3,) to the surface by nested grid search."""
    cx, cy, half = p[0], p[1], 0.06
    for _ in range(6):
        x = np.linspace(cx - half, cx + half, 201)
        y = np.linspace(cy - half, cy + half, 201) if s.dim == 3 else np.array([p[1]])
        gx, gy = np.meshgrid(x, y, indexing="ij")
        grid = np.column_stack([gx.ravel(), gy.ravel()])
        d = np.linalg.norm(s.point(grid) - p, axis=1)
        k = int(np.argmin(d))
        cx, cy, half = grid[k, 0], grid[k, 1], half / 20
    return float(d[k])


@pytest.mark.parametrize("name", ["eq7", "eq8", "saddle", "dome"])
def test_normal_distance_matches_brute_force(name: str) -> None:
    s = MOLDS[name]()
    rng = np.random.default_rng(5)
    xy = sample_xy(s, 8, seed=6)
    xy[:, 0] = np.clip(xy[:, 0], s.x_range[0] + 0.04, s.x_range[1] - 0.04)
    if s.dim == 3:
        xy[:, 1] = np.clip(xy[:, 1], s.y_range[0] + 0.04, s.y_range[1] - 0.04)
    p = s.point(xy) + np.column_stack([rng.normal(0, 0.005, (8, 2)), rng.normal(0, 0.01, 8)])
    if s.dim == 2:
        p[:, 1] = 0.0
    got = s.normal_distance(p)
    want = np.array([brute_force_distance(s, q) for q in p])
    np.testing.assert_allclose(np.abs(got), want, atol=1e-9)
    np.testing.assert_array_equal(np.sign(got), np.sign(s.vertical_distance(p)))


def test_eq7_highest_point() -> None:
    """DESIGN.md §3: the Eq. (7) mold peaks at x = 36.1 mm, z = 35.1 mm."""
    top = eq7_mold().highest_point()
    assert top[0] == pytest.approx(0.0361, abs=5e-5)
    assert top[2] == pytest.approx(0.0351, abs=5e-5)


def crests(s: PolynomialSurface, lo: float, hi: float) -> np.ndarray:
    """The local maxima of a 2D polynomial mold in (lo, hi) [m]: the real roots of h'
    (numpy's companion-matrix roots) where h'' < 0."""
    deg = max(p for p, _ in s.terms)
    coef = np.zeros(deg + 1)  # highest power first
    for (p, q), c in s.terms.items():
        if q == 0:
            coef[deg - p] += c
    roots = np.roots(np.polyder(coef))
    x = np.real(roots[np.abs(np.imag(roots)) < 1e-12])
    x = x[(x > lo) & (x < hi)]
    return x[np.polyval(np.polyder(coef, 2), x) < 0]


def test_the_2d_crest_is_the_highest_root_of_the_slope() -> None:
    """``highest_point`` in 2D: the highest of the local maxima (roots of h') or an end
    of the range, to round-off: the slope there vanishes, no sample is higher."""
    inside = 0
    for seed in range(24):
        s = random_polynomial(seed, 2)
        lo, hi = s.x_range
        top = s.highest_point()
        candidates = np.concatenate([crests(s, lo, hi), [lo, hi]])
        heights = s.height(np.column_stack([candidates, np.zeros_like(candidates)]))
        want = candidates[np.argmax(heights)]
        assert top[0] == pytest.approx(want, abs=1e-9 * (hi - lo)), seed
        assert top[2] >= heights.max() - 1e-15
        if lo < top[0] < hi:
            inside += 1
            assert abs(s.gradient([[top[0], 0.0]])[0, 0]) < 1e-12, seed
    assert inside >= 4  # crests inside the range, not only its ends


def test_a_2d_range_that_rises_throughout_peaks_at_its_end() -> None:
    s = eq7_mold()
    top = s.highest_point((0.0, 0.02))  # the mold peaks at x = 36.1 mm
    assert top[0] == 0.02


def test_eq8_reproduces_a_table_a1_height() -> None:
    """Table A.1, Example 1, target 1,1: (0.1477, 0.0522) m lies at z = 0.1832 m."""
    assert eq8_mold().height([[0.1477, 0.0522]])[0] == pytest.approx(0.1832, abs=5e-5)


def test_require_inside_names_point_and_domain() -> None:
    s = eq8_mold()
    s.require_inside([[0.2, 0.2]], "gripper g1_1")
    with pytest.raises(GeometryError, match=r"gripper g1_1 .*0\.5000.*x in \[0, 0\.45\] m"):
        s.require_inside([[0.2, 0.2], [0.5, 0.1]], "gripper g1_1")


@pytest.mark.parametrize(("text", "exps"), [("1", (0, 0)), ("x", (1, 0)), ("x^2*y", (2, 1)),
                                            ("y**3", (0, 3)), ("x*x*y^2", (2, 2))])
def test_parse_monomial(text: str, exps: tuple[int, int]) -> None:
    assert parse_monomial(text) == exps


@pytest.mark.parametrize("text", ["", "z", "x^", "2*x", "x+y"])
def test_parse_monomial_rejects(text: str) -> None:
    with pytest.raises(ValueError, match="monomial"):
        parse_monomial(text)


def test_closest_point_beyond_the_centre_of_curvature() -> None:
    """Points 20-60 mm below the Eq. (7) peak, whose radius of curvature is about 26 mm:
    the vertical projection is a maximum of the distance along the curve there, so the
    foot must be found by descent, and it must match the brute-force minimum."""
    s = eq7_mold()
    x = np.linspace(0.02, 0.05, 7)
    p = np.column_stack([x, np.zeros(7), s.height(np.column_stack([x, np.zeros(7)]))
                         - np.linspace(0.02, 0.06, 7)])
    foot = s.closest_point(p)
    r = p - s.point(foot)
    np.testing.assert_allclose(np.linalg.norm(np.cross(r, s.normal(foot)), axis=1), 0.0,
                               atol=1e-13)
    want = np.array([brute_force_distance(s, q) for q in p])
    np.testing.assert_allclose(-s.normal_distance(p), want, atol=1e-9)
