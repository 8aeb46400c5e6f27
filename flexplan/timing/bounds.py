"""A rigorous lower bound on the duration of a drape along a waypoint polyline.

What is bounded: any motion of the N grippers that starts at rest (zero velocity and
acceleration) at the first waypoint, ends at rest at the last one, passes the waypoints in
order (all grippers at the same instant, each within ``tol`` of its own waypoint position
[m]), and keeps every axis within its velocity and acceleration limits (and, with
``jerk=True``, its jerk limit). The path between waypoints and the controller's period
grid are ignored, so the bound holds for every stream ``parametrize`` can return, in either
mode.

Write ``D(p, q) = max(|p - q| - 2 tol, 0)`` for the distance an axis must cover between two
waypoint values, and for one axis with limits v, a

- ``T_rr(D) = D / v + v / a`` (or ``2 sqrt(D / a)`` when D < v^2 / a): the least time to
  cover D from rest to rest,
- ``T_r(D) = D / v + v / (2 a)`` (or ``sqrt(2 D / a)`` when D < v^2 / (2 a)): from rest with
  any end speed. With ``jerk=True`` the speed from rest at zero acceleration is at most
  ``min(j t^2 / 2, a t - a^2 / (2 j), v)`` at time t (for t below / above a / j), so the
  displacement is at most its integral E(t) and ``T_r(D) = E^-1(D)``.

The bound is the larger of two:

1. **Along the path.** With t_k the time of waypoint k: t_k >= T_r(D(p_k, p_0)) for every
   axis (it starts at rest), T - t_m >= T_r(D(p_end, p_m)) (it ends at rest), and
   t_{l+1} - t_l >= D(p_l+1, p_l) / v on every axis. Summing, for every k <= m,
   ``T >= G_start(k) + sum_{l=k}^{m-1} delta_l + G_end(m)``, each term maximised over the
   axes.
2. **Per axis with its reversals.** Let E_0, ..., E_r+1 be the alternating extreme values of
   one axis along the waypoints (start, local maxima and minima whose swings exceed
   2 tol, end). Between the times of two consecutive extremes the axis has a maximum (or
   minimum) inside the interval, where its velocity is zero, and it travels at least
   ``D(E_j, E_j+1)`` from one such rest to the next, so T >= sum_j T_rr(D(E_j, E_j+1)).
   (Choose the rest instants inductively in [previous rest, time of E_j+1]: the extreme of
   the axis there is not at either end, so its velocity vanishes.)

**The polyline reference** (``polyline_traversal_time``, issue 5's example of a bound) is a
different figure: the least time to follow the waypoint polyline EXACTLY with the velocity
and acceleration limits (no jerk limit). Following a kink exactly with a finite
acceleration means passing it at rest (the velocity must be parallel to both segments), so
it is a sum of rest-to-rest straight moves, one per run of collinear segments, each
time-optimal (bang-bang in the segment fraction s, whose limits are the tightest axis's
``v_i / |d_i|`` and ``a_i / |d_i|``). It bounds every stream that follows the polyline
exactly (straight mode: the jerk limit only adds time) but not one that rounds its
corners: blended mode may beat it. ``duration_lower_bound`` bounds both.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexplan.errors import InputError
from flexplan.timing.limits import MotionLimits
from flexplan.timing.parametrize import Stream, distinct_points, merge_collinear

FloatArray = NDArray[np.float64]


def _from_rest(D: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
    """Least time [s] to cover ``D`` [m] from rest with any end speed (per axis)."""
    return np.where(v * v / (2.0 * a) <= D, D / v + v / (2.0 * a), np.sqrt(2.0 * D / a))


def _reach(t: FloatArray, v: FloatArray, a: FloatArray, j: FloatArray) -> FloatArray:
    """Largest displacement [m] by time ``t`` [s] from rest at zero acceleration: the
    integral of the speed envelope min(j t^2 / 2, a t - a^2 / (2 j), v)."""
    tj = a / j
    t_v = np.where(v <= a * tj / 2.0, np.sqrt(2.0 * v / j), (v + a * tj / 2.0) / a)
    tau = np.minimum(t, t_v)
    early = np.minimum(tau, tj)
    late = np.maximum(tau - tj, 0.0)
    F = j * early**3 / 6.0 + (a * tj / 2.0) * late + 0.5 * a * late**2
    return F + v * np.maximum(t - t_v, 0.0)


def _from_rest_jerk(D: FloatArray, v: FloatArray, a: FloatArray, j: FloatArray) -> FloatArray:
    """Least time [s] to cover ``D`` [m] from rest at zero acceleration (jerk-limited
    envelope), by bisection on ``_reach`` (monotone in t)."""
    lo = np.zeros_like(D)
    hi = D / v + a / j + v / a + 2.0 * np.sqrt(np.cbrt(D / j) ** 2 + 1e-300)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        short = _reach(mid, v, a, j) < D
        lo, hi = np.where(short, mid, lo), np.where(short, hi, mid)
    return lo


def _rest_to_rest(D: FloatArray, v: float, a: float) -> FloatArray:
    """Least time [s] to cover ``D`` [m] from rest to rest."""
    return np.where(v * v / a <= D, D / v + v / a, 2.0 * np.sqrt(D / a))


def _shrink(d: FloatArray, tol: float) -> FloatArray:
    return np.maximum(np.abs(d) - 2.0 * tol, 0.0)


def path_bound(P: FloatArray, v: FloatArray, a: FloatArray, tol: float = 0.0,
               j: FloatArray | None = None) -> float:
    """Bound 1 [s] for points ``P`` ``(K, D)`` [m] and per-axis limits ``v``, ``a`` (and
    ``j`` when given) ``(D,)``."""
    def from_rest(D: FloatArray) -> FloatArray:
        return _from_rest(D, v, a) if j is None else _from_rest_jerk(D, v, a, j)

    delta = np.max(_shrink(np.diff(P, axis=0), tol) / v, axis=1)
    S = np.concatenate([[0.0], np.cumsum(delta)])
    g_start = np.max(from_rest(_shrink(P - P[0], tol)), axis=1)
    g_end = np.max(from_rest(_shrink(P[-1] - P, tol)), axis=1)
    best_start = np.maximum.accumulate(g_start - S)  # max over k <= m
    return float(np.max(best_start + S + g_end))


def swing_extremes(x: FloatArray, threshold: float) -> FloatArray:
    """Start value, the alternating extremes whose swings exceed ``threshold``, end value.

    ``x`` ``(K,)`` [m]; returns ``(r + 2,)`` [m] (fewer when ``x`` barely moves).
    """
    ext = [x[0]]
    direction = 0
    for value in x[1:]:
        if direction == 0:
            if abs(value - ext[0]) > threshold:
                direction = 1 if value > ext[0] else -1
                ext.append(value)
        elif (value - ext[-1]) * direction > 0:
            ext[-1] = value
        elif abs(value - ext[-1]) > threshold:
            direction = -direction
            ext.append(value)
    if direction == 0 or ext[-1] != x[-1]:
        ext.append(x[-1])
    return np.array(ext)


def axis_bound(P: FloatArray, v: FloatArray, a: FloatArray, tol: float = 0.0) -> float:
    """Bound 2 [s] for points ``P`` ``(K, D)`` [m] and per-axis limits ``v``, ``a`` ``(D,)``.

    Jerk is not used: at a reversal the velocity is zero but the acceleration need not be.
    """
    best = 0.0
    for i in range(P.shape[1]):
        ext = swing_extremes(P[:, i], 2.0 * tol)
        runs = _shrink(np.diff(ext), tol)
        best = max(best, float(np.sum(_rest_to_rest(runs, v[i], a[i]))))
    return best


def duration_lower_bound(waypoints: ArrayLike, limits: MotionLimits, *, tol: float = 0.0,
                         jerk: bool = True) -> float:
    """Lower bound [s] on the time from the first to the last waypoint (see module doc).

    Parameters
    ----------
    waypoints : ``(K, N, 3)`` float [m]
    limits : per-axis limits (the rate is not used)
    tol : [m] how far from each waypoint the grippers may pass it (0: exactly through)
    jerk : also use the jerk limit for starting and stopping (a tighter bound); False gives
        the velocity- and acceleration-limited bound
    """
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 3 or w.shape[2] != 3 or len(w) < 1:
        raise InputError(f"must have shape (K, N, 3), got {w.shape}", field="waypoints")
    if not tol >= 0.0:
        raise InputError(f"must be >= 0 m, got {tol!r}", field="tol")
    P = w.reshape(len(w), -1)
    v, a, j = limits.tiled(w.shape[1])
    return max(path_bound(P, v, a, tol, j if jerk else None), axis_bound(P, v, a, tol))


def polyline_traversal_time(waypoints: ArrayLike, limits: MotionLimits) -> float:
    """Least time [s] to follow the waypoint polyline exactly, from rest to rest, within
    the per-axis velocity and acceleration limits (see module doc; no jerk limit).

    Runs of collinear waypoints (every gripper within 1e-9 m of the same fraction of its
    chord, as in blended mode) are one move; repeated waypoints (within 1e-12 m) take no
    time. ``waypoints`` ``(K, N, 3)`` [m].
    """
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 3 or w.shape[2] != 3 or len(w) < 1:
        raise InputError(f"must have shape (K, N, 3), got {w.shape}", field="waypoints")
    P = w.reshape(len(w), -1)
    v, a, _ = limits.tiled(w.shape[1])
    pts = P[distinct_points(P)]
    rest = np.zeros(len(pts), dtype=bool)
    rest[[0, -1]] = True
    corners = merge_collinear(pts, rest, w.shape[1])
    total = 0.0
    for i, k in itertools.pairwise(corners):
        d = np.abs(pts[k] - pts[i])
        moving = d > 0.0
        v_s = float(np.min(v[moving] / d[moving]))
        a_s = float(np.min(a[moving] / d[moving]))
        total += float(_rest_to_rest(np.array(1.0), v_s, a_s))
    return total


def bound_ratio(stream: Stream, waypoints: ArrayLike, *, tol: float = 0.0,
                jerk: bool = True) -> float:
    """Drape duration of ``stream`` (first to last waypoint) over the lower bound [-]."""
    bound = duration_lower_bound(waypoints, stream.limits, tol=tol, jerk=jerk)
    return stream.drape_duration / bound if bound > 0.0 else float("nan")
