"""The mold surface interface: a height field z = h(x, y) over a rectangular domain.

Every method is vectorised: points are ``(n, 2)`` plan-view positions ``[x, y]`` [m] or
``(n, 3)`` points ``[x, y, z]`` [m]. A 2D problem (``dim == 2``) has a surface z = h(x)
whose ``y`` argument is ignored; such a problem lies in the plane y = 0.

New surface kinds (a sampled height grid, a triangle mesh) implement ``height``,
``gradient`` and ``hessian``; everything else is derived here.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexplan.constants import DOMAIN_TOL, PROJECTION_ITERATIONS
from flexplan.errors import GeometryError

FloatArray = NDArray[np.float64]

#: Iteration cap of ``closest_point``: Newton converges in a few of ``PROJECTION_ITERATIONS``
#: on the paper's molds; the Gauss-Newton fallback is linear, so allow four times as many.
_CLOSEST_POINT_MAX_ITER = 4 * PROJECTION_ITERATIONS
#: Step halvings tried before a Newton or Gauss-Newton step is taken as it is.
_CLOSEST_POINT_HALVINGS = 30
#: Bisections of ``highest_point``'s 2D bracket (two sample spacings): 80 halvings reach
#: the spacing of doubles from any bracket a mold's domain can give.
_CREST_BISECTIONS = 80


def as_xy(points: ArrayLike) -> FloatArray:
    """Plan-view part of ``points``: ``(n, 2)`` [m] from ``(n, 2)``, ``(n, 3)`` or ``(2,)``."""
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[None, :]
    return p[:, :2]


class Surface(ABC):
    """A height field z = h(x, y) [m] on ``x_range`` x ``y_range`` [m]."""

    #: 2 for z(x) (2D problems in the x-z plane), 3 for z(x, y).
    dim: int
    #: Domain bounds [m]; for ``dim == 2`` the y range is unbounded.
    x_range: tuple[float, float]
    y_range: tuple[float, float]

    @abstractmethod
    def height(self, xy: ArrayLike) -> FloatArray:
        """Mold height h at ``xy`` ``(n, 2)`` [m] -> ``(n,)`` [m]."""

    @abstractmethod
    def gradient(self, xy: ArrayLike) -> FloatArray:
        """Gradient [dh/dx, dh/dy] at ``xy`` ``(n, 2)`` [m] -> ``(n, 2)`` [-]."""

    @abstractmethod
    def hessian(self, xy: ArrayLike) -> FloatArray:
        """Hessian of h at ``xy`` ``(n, 2)`` [m] -> ``(n, 2, 2)`` [1/m]."""

    # -- derived quantities -------------------------------------------------------------

    def height_and_gradient(self, xy: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``height`` [m] and ``gradient`` [-] at ``xy`` ``(n, 2)`` [m] in one call, each
        as those give it."""
        return self.height(xy), self.gradient(xy)

    def point(self, xy: ArrayLike) -> FloatArray:
        """Surface points above ``xy``: ``(n, 3)`` [m]."""
        p = as_xy(xy)
        return np.column_stack([p, self.height(p)])

    def normal(self, xy: ArrayLike) -> FloatArray:
        """Upward unit normal at ``xy`` ``(n, 2)`` [m] -> ``(n, 3)`` [-]."""
        g = self.gradient(xy)
        gx, gy = g[:, 0], g[:, 1]
        length = np.sqrt(gx * gx + gy * gy + 1.0)  # |(-gx, -gy, 1)|
        n = np.empty((len(g), 3))
        np.divide(gx, -length, out=n[:, 0])  # = -gx / length exactly
        np.divide(gy, -length, out=n[:, 1])
        np.divide(1.0, length, out=n[:, 2])
        return n

    def vertical_distance(self, points: ArrayLike) -> FloatArray:
        """Signed height z - h(x, y) ``(n,)`` [m] of ``points`` ``(n, 3)`` [m] above the surface."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        return p[:, 2] - self.height(p[:, :2])

    def closest_point(self, points: ArrayLike) -> FloatArray:
        """Foot ``(n, 2)`` [m] of the perpendicular from ``points`` ``(n, 3)`` [m] to the surface.

        Minimises f(u) = |S(u) - p|^2 / 2 with S(u) = (u, h(u)), started at the vertical
        projection: Newton steps where the Hessian of f is positive definite, Gauss-Newton
        steps elsewhere (near and beyond a centre of curvature, where plain Newton heads
        for a saddle or a maximum of the distance), each halved until f decreases. So the
        foot is a local minimum no farther from p than the vertical projection. The foot
        is not clipped to the domain.
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        u = p[:, :2].copy()
        f = self._half_squared_distance(u, p)
        for _ in range(_CLOSEST_POINT_MAX_ITER):
            step = self._closest_point_step(u, p)
            # below 1 nm the step is in Newton's quadratic range, where f only changes by
            # round-off and cannot judge it
            large = np.max(np.abs(step), axis=1) > 1e-9
            t = np.ones(len(u))
            for _ in range(_CLOSEST_POINT_HALVINGS):
                f_new = self._half_squared_distance(u - t[:, None] * step, p)
                worse = (f_new > f) & large
                if not np.any(worse):
                    break
                t = np.where(worse, 0.5 * t, t)
            u = u - t[:, None] * step
            f = f_new
            if np.max(np.abs(step), initial=0.0) < 1e-14:
                break
        return u

    def _half_squared_distance(self, u: FloatArray, p: FloatArray) -> FloatArray:
        """|S(u) - p|^2 / 2 ``(n,)`` [m^2] for feet ``u`` ``(n, 2)`` and points ``p`` ``(n, 3)``."""
        return 0.5 * np.sum((self.point(u) - p) ** 2, axis=1)

    def _closest_point_step(self, u: FloatArray, p: FloatArray) -> FloatArray:
        """Newton step ``(n, 2)`` [m] on |S(u) - p|^2 / 2, Gauss-Newton where not convex."""
        g = self.gradient(u)
        r = self.height(u) - p[:, 2]
        grad = (u - p[:, :2]) + r[:, None] * g
        gauss_newton = np.eye(2)[None] + g[:, :, None] * g[:, None, :]
        jac = gauss_newton + r[:, None, None] * self.hessian(u)
        if self.dim == 2:
            for m in (jac, gauss_newton):
                m[:, 1, :] = 0.0
                m[:, :, 1] = 0.0
                m[:, 1, 1] = 1.0
            grad[:, 1] = 0.0
        convex = (jac[:, 0, 0] > 0.0) & (np.linalg.det(jac) > 0.0)
        mat = np.where(convex[:, None, None], jac, gauss_newton)
        return np.linalg.solve(mat, grad[:, :, None])[:, :, 0]

    def normal_distance(self, points: ArrayLike) -> FloatArray:
        """Signed distance of ``points`` ``(n, 3)`` [m] along the normal, + above, ``(n,)`` [m]."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        foot = self.point(self.closest_point(p))
        d = np.linalg.norm(p - foot, axis=1)
        return np.where(self.vertical_distance(p) >= 0.0, d, -d)

    def contains(self, xy: ArrayLike, tol: float = DOMAIN_TOL) -> NDArray[np.bool_]:
        """Mask ``(n,)`` of the plan-view points ``xy`` [m] that lie inside the domain (+ tol)."""
        p = as_xy(xy)
        ok = (p[:, 0] >= self.x_range[0] - tol) & (p[:, 0] <= self.x_range[1] + tol)
        if self.dim == 3:
            ok &= (p[:, 1] >= self.y_range[0] - tol) & (p[:, 1] <= self.y_range[1] + tol)
        return ok

    def require_inside(self, xy: ArrayLike, what: str) -> None:
        """Raise ``GeometryError`` naming ``what`` when a point of ``xy`` is off the domain."""
        p = as_xy(xy)
        bad = ~self.contains(p)
        if np.any(bad):
            x, y = p[np.argmax(bad)]
            where = f"x = {x:.4f} m" if self.dim == 2 else f"(x, y) = ({x:.4f}, {y:.4f}) m"
            raise GeometryError(
                f"{what} leaves the mold's domain at {where} ({self.domain_text()})")

    def domain_text(self) -> str:
        """The domain in words, for messages."""
        xs = f"x in [{self.x_range[0]:g}, {self.x_range[1]:g}] m"
        if self.dim == 2:
            return xs
        return f"{xs}, y in [{self.y_range[0]:g}, {self.y_range[1]:g}] m"

    def highest_point(self, x_range: tuple[float, float] | None = None,
                      y_range: tuple[float, float] | None = None) -> FloatArray:
        """The highest surface point ``(3,)`` [m] over a sub-rectangle of the domain.

        Dense sampling followed by a polish; used for the 2D seed point (Sec. 4.1). 2D:
        bisection of the slope between the best sample's neighbours, to round-off (no
        ``scipy.optimize``, whose import takes ~0.3 s of a process); 3D: a bounded
        L-BFGS-B polish.
        """
        xr = x_range or self.x_range
        yr = (0.0, 0.0) if self.dim == 2 else (y_range or self.y_range)
        nx, ny = 401, (1 if self.dim == 2 else 201)
        gx, gy = np.meshgrid(np.linspace(*xr, nx), np.linspace(*yr, ny), indexing="ij")
        grid = np.column_stack([gx.ravel(), gy.ravel()])
        best = grid[np.argmax(self.height(grid))]
        if self.dim == 2:
            u = self._crest_2d(grid[:, 0], best)
        else:
            from scipy.optimize import minimize

            res = minimize(lambda u: -self.height(u[None])[0], best, method="L-BFGS-B",
                           jac=lambda u: -self.gradient(u[None])[0], bounds=[xr, yr])
            u = res.x
        u = u if self.height(u[None])[0] >= self.height(best[None])[0] else best
        return self.point(u[None])[0]

    def _crest_2d(self, xs: FloatArray, best: FloatArray) -> FloatArray:
        """Where the slope dh/dx changes from rising to falling between the samples ``xs``
        [m] either side of the best one ``best`` ``(2,)`` [m], by bisection to
        round-off; ``best`` where it does not (a maximum at an end of the range)."""
        i = int(np.searchsorted(xs, best[0]))
        lo, hi = xs[max(i - 1, 0)], xs[min(i + 1, len(xs) - 1)]

        def slope(x: float) -> float:
            return float(self.gradient(np.array([[x, 0.0]]))[0, 0])

        if not (slope(lo) > 0.0 > slope(hi)):
            return best
        for _ in range(_CREST_BISECTIONS):
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            if slope(mid) > 0.0:
                lo = mid
            else:
                hi = mid
        return np.array([0.5 * (lo + hi), 0.0])
