"""Shortcutting a configuration polyline within a per-gripper Fréchet tolerance.

The planner's waypoints are points ``p_0, ..., p_K-1`` of the 3N-dimensional configuration
space (all grippers together). ``simplify`` keeps a subset of them (always the first, the
last and any point marked as a rest) and replaces the runs in between by straight segments
of the configuration space, so that the simplified polyline Q and the original polyline P
are within ``tol`` [m] of each other **in order and in step**: there are monotone
parametrizations of both under which, at every instant, every gripper of Q is within
``tol`` of the same gripper of P (a Fréchet distance with the max-over-grippers norm). A
point-to-segment (Hausdorff) test would not do: it lets a shortcut skip a reversal of any
size along the segment's own direction; under this test a reversal of amplitude r costs
r / 2.

Test of one shortcut p_a -> p_b. Each skipped point p_j may be matched to any fraction
lambda of the shortcut at which every gripper is within ``tol`` of it; per gripper that is
an interval (a ball meets a line in a segment), so for all grippers it is an interval
``I_j = [lo_j, hi_j]``. If non-decreasing lambda_j in I_j exist, match p_a to 0, p_b to 1,
and each original segment p_j -> p_j+1 linearly onto [lambda_j, lambda_j+1]: along it the
per-gripper offset is a convex combination of the offsets at its ends (the shortcut is
affine), so it stays within ``tol`` too. The earliest choice ``lambda_j = max(lo_0..lo_j)``
exists exactly when ``max(lo_0..lo_j) <= hi_j`` for every j.

Which shortcuts: from each kept point, the farthest point (before the next forced point)
that passes the test; O(K^2) tests of O(K N) each, a few milliseconds for the paper's
drapes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexplan.constants import MOLD_CLEARANCE_TOL

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Spacing of the points at which a shortcut is checked against the mold, per gripper [m]:
#: half the default 0.2 mm deviation tolerance; the verifier checks every sample anyway.
MOLD_CHECK_SPACING = 1e-4
#: Relative margin taken off the tolerance in the test, so that the reported deviations
#: (computed afresh) stay within ``tol`` despite float round-off [-].
TOL_MARGIN = 1e-9
#: The scan for the farthest shortcut from a kept point ends after this many failed tests
#: in a row [-]. The test is not monotone in the end point, so this is a heuristic on the
#: search only (every shortcut taken passes the full test); it keeps long runs linear.
LOOKAHEAD_FAILURES = 8


@dataclass(frozen=True)
class Simplification:
    """The kept points and how every original point is matched onto the simplified
    polyline.

    Attributes
    ----------
    kept : ``(P,)`` int, indices of the kept points, increasing, first 0 and last K - 1
    segment : ``(K,)`` int, the simplified segment each point is matched to (a kept point:
        the segment it starts, the last point: P - 2)
    fraction : ``(K,)`` float [-], where on that segment (0 for a kept point)
    deviation : ``(K,)`` float [m], largest gripper distance of each point from its match
    tol : [m] the tolerance it was made for
    """

    kept: IntArray
    segment: IntArray
    fraction: FloatArray
    deviation: FloatArray
    tol: float


class SurfaceLike(Protocol):
    """What the mold test needs (``flexplan.geometry.Surface`` has it)."""

    def vertical_distance(self, points: ArrayLike) -> FloatArray:
        """Signed height ``(n,)`` [m] of ``points`` ``(n, 3)`` [m] above the mold."""
        ...


def match_intervals(points: FloatArray, a: int, b: int, tol: float,
                    n_grippers: int) -> tuple[FloatArray, FloatArray]:
    """Fractions ``[lo_j, hi_j]`` ``(b - a - 1,)`` of the shortcut ``points[a] ->
    points[b]`` at which every gripper is within ``tol`` [m] of ``points[j]``, for
    a < j < b (``points`` ``(K, 3N)`` [m]); an empty interval has lo > hi."""
    A = points[a].reshape(n_grippers, 3)
    d = points[b].reshape(n_grippers, 3) - A
    E = points[a + 1:b].reshape(b - a - 1, n_grippers, 3) - A
    dd = np.sum(d * d, axis=-1)  # (N,)
    ed = np.sum(E * d, axis=-1)  # (m, N)
    ee = np.sum(E * E, axis=-1)
    moving = dd > 0.0
    safe = np.where(moving, dd, 1.0)
    disc = ed * ed - dd * (ee - tol * tol)  # (|e - lam d|^2 <= tol^2) has real roots
    half = np.sqrt(np.maximum(disc, 0.0)) / safe
    centre = ed / safe
    inside = np.where(moving, disc >= 0.0, ee <= tol * tol)
    lo = np.where(inside, np.where(moving, centre - half, -np.inf), np.inf)
    hi = np.where(inside, np.where(moving, centre + half, np.inf), -np.inf)
    return np.clip(np.max(lo, axis=1), 0.0, None), np.clip(np.min(hi, axis=1), None, 1.0)


def shortcut_fractions(points: FloatArray, a: int, b: int, tol: float,
                       n_grippers: int) -> FloatArray | None:
    """Non-decreasing fractions ``(b - a - 1,)`` matching the points between a and b onto
    the shortcut within ``tol`` [m] (the earliest such), or None if there are none."""
    if b - a < 2:
        return np.zeros(0)
    lo, hi = match_intervals(points, a, b, tol, n_grippers)
    lam = np.maximum.accumulate(lo)
    return lam if bool(np.all(lam <= hi)) else None


def _above_mold(points: FloatArray, a: int, b: int, n_grippers: int, surface: SurfaceLike) -> bool:
    """Whether the shortcut a -> b stays above the mold (within half the verifier's
    clearance tolerance), or at least no lower than the original points it replaces."""
    A = points[a].reshape(n_grippers, 3)
    d = points[b].reshape(n_grippers, 3) - A
    n = int(np.ceil(np.max(np.linalg.norm(d, axis=1)) / MOLD_CHECK_SPACING)) + 1
    s = np.linspace(0.0, 1.0, n + 1)[:, None, None]
    clearance = surface.vertical_distance((A + s * d).reshape(-1, 3))
    lowest = float(np.min(clearance))
    if lowest >= -0.5 * MOLD_CLEARANCE_TOL:
        return True
    original = surface.vertical_distance(points[a:b + 1].reshape(-1, 3))
    return lowest >= float(np.min(original))


def simplify(points: FloatArray, tol: float, n_grippers: int, *,
             forced: BoolArray | None = None, surface: SurfaceLike | None = None) -> Simplification:
    """Drop points of a configuration polyline while it stays within ``tol`` (see module
    doc).

    Parameters
    ----------
    points : ``(K, 3N)`` float [m], stacked gripper positions ``[x0, y0, z0, x1, ...]``
    tol : [m] Fréchet tolerance, per gripper (3D distance)
    n_grippers : N
    forced : ``(K,)`` bool, points that must be kept (the first and last always are)
    surface : the mold (``vertical_distance((n, 3)) -> (n,)`` [m]); a shortcut that would
        take a gripper below it is not taken
    """
    K = len(points)
    test_tol = tol * (1.0 - TOL_MARGIN)
    keep_mask = np.zeros(K, dtype=bool) if forced is None else np.asarray(forced, bool).copy()
    keep_mask[[0, K - 1]] = True
    kept = [0]
    segment = np.zeros(K, dtype=np.int64)
    fraction = np.zeros(K)
    while kept[-1] < K - 1:
        a = kept[-1]
        stop = a + 1 + int(np.argmax(keep_mask[a + 1:]))  # the next forced point
        feasible: list[tuple[int, FloatArray]] = [(a + 1, np.zeros(0))]
        misses = 0
        for b in range(a + 2, stop + 1):
            lam = shortcut_fractions(points, a, b, test_tol, n_grippers) if tol > 0.0 else None
            if lam is None:
                misses += 1
                if misses >= LOOKAHEAD_FAILURES:
                    break
                continue
            misses = 0
            feasible.append((b, lam))
        best, best_lam = next((b, lam) for b, lam in reversed(feasible)
                              if b == a + 1 or surface is None
                              or _above_mold(points, a, b, n_grippers, surface))
        segment[a:best] = len(kept) - 1
        fraction[a + 1:best] = best_lam
        kept.append(best)
    kept_arr = np.array(kept, dtype=np.int64)
    segment[K - 1] = max(len(kept) - 2, 0)
    fraction[K - 1] = 1.0 if K > 1 else 0.0
    deviation = _deviation(points, kept_arr, segment, fraction, n_grippers)
    return Simplification(kept_arr, segment, fraction, deviation, float(tol))


def _deviation(points: FloatArray, kept: IntArray, segment: IntArray, fraction: FloatArray,
               n_grippers: int) -> FloatArray:
    if len(kept) < 2:
        return np.zeros(len(points))
    a, b = points[kept[segment]], points[kept[segment + 1]]
    match = a + fraction[:, None] * (b - a)
    off = (points - match).reshape(len(points), n_grippers, 3)
    return np.max(np.linalg.norm(off, axis=2), axis=1)
