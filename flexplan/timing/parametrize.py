"""Synchronized, jerk-limited time parametrization of a waypoint polyline (DESIGN.md §8).

The planner's K waypoints are states of all N grippers, stacked into points of a
3N-dimensional space ``[x0, y0, z0, x1, ...]``. All 3N axes move as functions of one
shared parameter, so every gripper reaches every waypoint at the same instant.

**straight** (default). Each segment is a rest-to-rest 1-DoF Ruckig profile of the segment
fraction s in [0, 1], mapped onto the segment as ``p_k + s (p_k+1 - p_k)``: exactly
straight. The limits of s follow from the per-axis limits and the segment direction d
(``v_s = min_i v_i / |d_i|``, likewise a and j), so no axis exceeds its own limit.

**blended**. Interior waypoints are passed at speed. Segment k is run at a constant
velocity ``w_k = sigma_k u_k`` (u_k its unit direction in 3N-space) and every corner is a
blend of 2m controller periods centred on the waypoint, in which the velocity moves along
the straight line from w_in to w_out in velocity space, ``v = w_in + dw phi(tau)`` with
``dw = w_out - w_in`` and phi: 0 -> 1 a symmetric jerk-limited S-curve (the time-optimal
profile of a velocity change with all axes in phase, stretched to whole periods; written in
closed form because the deviation bound below needs its symmetry). So

- each axis velocity is a convex combination of the two leg velocities (within v_max),
  the acceleration is ``dw_i phi'`` and the jerk ``dw_i phi''``; phi's peak rate and jerk
  are ``min_i a_i / |dw_i|`` and ``min_i j_i / |dw_i|``, the time-optimal ones;
- gripper g stays within ``|dw_g| Phi(T/2)`` (Phi = int phi) of its polyline and passes
  its waypoint within that distance at the blend centre (proof in ``_Blend``); corner
  speeds are lowered until this bound meets the deviation tolerance;
- the time from waypoint k to k + 1 is exactly ``L_k / sigma_k``, so choosing
  ``sigma_k = L_k / (n_k dt)`` puts every waypoint on a sample.

A blend may take up to half of the periods of each adjacent segment; speeds are planned by
backward and forward passes over the corners (as in machine-tool feed planning), lowering
the faster side of a corner until its blend fits and meets the tolerance. Speed changes
therefore happen in the blends, across several corners where needed; as each blend starts
and ends at zero acceleration, a speed change spread over many short segments is slower
than a time-optimal one (this, and stops at sharp corners, is most of the gap to
``bounds.duration_lower_bound``). A segment next to a
rest point (the first and the last waypoint, approach and retract, a corner too sharp to
pass at speed) is a 1-DoF Ruckig profile of s between rest and its cruise speed (collinear
boundary velocity, so exactly straight), with a discrete duration.

**Simplification** (blended mode). The optimizer's waypoints may zig-zag by small
amounts between iterations; blends would have to nearly stop at each such corner. So the
planner also tries following a simplification of the polyline (``simplify``: kept points
joined by straight 3N-space segments, within ``share * deviation_tol`` of the original in
the Fréchet sense, per gripper) with blends within the remaining
``(1 - share) * deviation_tol``, for each share in ``SIMPLIFY_SHARES``, and keeps the
fastest stream. The tolerance is always against the ORIGINAL polyline: every waypoint gets
the sample found by ``_match_waypoints`` (within ``deviation_tol`` of it, and every sample
between two waypoints' samples within ``deviation_tol`` of their segment), which is what
``verify_stream`` checks; a share whose stream cannot be matched so is given up. Rest
points (first, last, approach and retract ends) are always kept and reached exactly.

A run of collinear waypoints (every gripper on the same fraction of its chord, as the
linear strategy makes them) is one segment in blended mode, so speed is not pulsed at each
of them; they are passed at speed on the line, and each gets the sample nearest to its
passage: the speed on such a segment is capped so that this misses by at most half the
tolerance (``|v_g| dt / 2``).

Why not one Ruckig calculation per moving segment: a short segment passed at speed cannot
absorb up to one period of extra time (a jerk-limited speed dip that loses that much
distance does not fit), so Ruckig's discrete durations land in a blocked interval and it
returns profiles that reverse (measured: a 5 mm part at 0.1 m/s took 0.78 s instead of
0.03 s and left the part on both sides).

Every Ruckig profile is corrected to end exactly on its target (Ruckig's precision is 1e-8
of the planned unit; the correction rescales s by that much), so consecutive pieces join
without a position jump. Ruckig is used offline only: no intermediate waypoints, which the
community edition would send to Ruckig's cloud service.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ruckig import (
    DurationDiscretization,
    InputParameter,
    Result,
    Ruckig,
    RuckigError,
    Trajectory,
)

from flexplan.constants import (
    BLEND_DEVIATION_TOL,
    BLEND_TOL_FRACTION,
    DUPLICATE_WAYPOINT_TOL,
    MOLD_CLEARANCE_TOL,
    STRAIGHT_PATH_TOL,
    TIMING_LIMIT_MARGIN,
)
from flexplan.errors import InputError, TrajectoryError
from flexplan.timing.limits import MotionLimits
from flexplan.timing.simplify import simplify

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Mode = Literal["straight", "blended"]
MODES: tuple[str, ...] = ("straight", "blended")

#: Share of a ramp's length that its speed change from or to rest may use [-]; the rest
#: gives Ruckig room to round the duration up to whole periods.
_RAMP_SHARE = 0.9
#: Corner speeds below this are treated as rest [m/s]; such a blend gains nothing.
_SPEED_FLOOR = 1e-6
#: Factor on the speeds of a corner whose pieces could not be built (Ruckig, mold) [-].
_SPEED_BACKOFF = 0.5
#: Largest relative end-point correction of a Ruckig profile (its precision is 1e-8) [-].
_MAX_END_CORRECTION = 1e-7
#: Overshoot of s past a part's end points that still counts as clean [-] (s is in [0, 1]).
_S_OVERSHOOT_TOL = 1e-9
_BISECTION_STEPS = 32
_PLANNING_ROUNDS = 12
_MAX_REPLANS = 40
#: Shares of the deviation tolerance tried for the path simplification in blended mode
#: [-]; the blend gets the rest, and the fastest verified-by-construction stream wins. 0
#: (no simplification) is always among them, so simplifying never makes a stream slower.
SIMPLIFY_SHARES: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75)
#: Replans after which a simplified path whose samples cannot be matched to the original
#: waypoints is given up (the next share, down to 0, is used instead).
_MAX_MATCH_REPLANS = 6


class _UnmatchedError(Exception):
    """A simplified path's stream could not be matched to the original waypoints."""


class MoldLike(Protocol):
    """What the timing layer needs of a mold (``flexplan.geometry.Surface`` has it)."""

    def vertical_distance(self, points: ArrayLike) -> FloatArray:
        """Signed height ``(n,)`` [m] of ``points`` ``(n, 3)`` [m] above the mold."""
        ...


@dataclass(frozen=True)
class TimingStats:
    """How a stream was computed (not part of the controller contract).

    ``n_calculations`` Ruckig calculations took ``calculation_s`` [s] in all; ``n_replans``
    times corner speeds were lowered because a piece could not be built.
    """

    n_segments: int
    n_calculations: int
    calculation_s: float
    n_replans: int


@dataclass(frozen=True, eq=False)
class Stream:
    """Setpoints of all grippers on one time base (DESIGN.md §8).

    Attributes
    ----------
    t : ``(M,)`` float [s], ``i / rate_hz``
    position : ``(M, N, 3)`` float [m]
    velocity : ``(M, N, 3)`` float [m/s], analytic values of the profile
    acceleration : ``(M, N, 3)`` float [m/s^2], analytic values of the profile
    waypoint_times : ``(K,)`` float [s], when each waypoint is reached
    waypoint_index : ``(K,)`` int, the sample at which each waypoint is reached (for a
        waypoint inside a collinear run in blended mode, the sample nearest to its passage)
    duration : [s], ``t[-1]``
    mode : ``"straight"`` or ``"blended"``
    limits : the limits and rate the stream was planned for
    deviation_tol : [m] the path tolerance the stream was planned for (blended mode): the
        largest distance of any sample from the ORIGINAL waypoint polyline
    stats : how it was computed
    path_waypoints : ``(K,)`` bool, the waypoints that are corners of the polyline the
        stream follows (all of them in straight mode; blended mode may simplify the
        polyline, see ``flexplan.timing.simplify``), or None
    simplify_tol : [m] the share of ``deviation_tol`` the simplification used (0: none)
    """

    t: FloatArray
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    waypoint_times: FloatArray
    waypoint_index: IntArray
    duration: float
    mode: str
    limits: MotionLimits
    deviation_tol: float
    stats: TimingStats = field(default_factory=lambda: TimingStats(0, 0, 0.0, 0))
    path_waypoints: NDArray[np.bool_] | None = None
    simplify_tol: float = 0.0

    @property
    def n_grippers(self) -> int:
        """Number of grippers N."""
        return int(self.position.shape[1])

    @property
    def n_samples(self) -> int:
        """Number of samples M."""
        return int(self.t.shape[0])

    @property
    def drape_duration(self) -> float:
        """Time from the first to the last waypoint [s] (without approach and retract)."""
        return float(self.waypoint_times[-1] - self.waypoint_times[0])


# -- input -------------------------------------------------------------------------------


def _as_waypoints(waypoints: ArrayLike) -> FloatArray:
    """``waypoints`` as a ``(K, N, 3)`` finite float array, else ``InputError``."""
    try:
        w = np.array(waypoints, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError("must be a (K, N, 3) array of numbers [m]", field="waypoints") from exc
    if w.ndim != 3 or w.shape[2] != 3 or w.shape[0] < 1 or w.shape[1] < 1:
        raise InputError(f"must have shape (K, N, 3) with K, N >= 1, got {w.shape}",
                         field="waypoints")
    if not np.all(np.isfinite(w)):
        k = int(np.argmax(~np.all(np.isfinite(w), axis=(1, 2))))
        raise InputError(f"waypoint {k} is not finite", field="waypoints")
    return w


def _height(value: float | None, name: str) -> float:
    if value is None:
        return 0.0
    try:
        h = float(value)
    except (TypeError, ValueError):
        h = math.nan
    if not math.isfinite(h) or h < 0.0:
        raise InputError(f"must be finite and >= 0 m, got {value!r}", field=name)
    return h


# -- the path ------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Path:
    """The polyline actually followed, in 3N-space, without zero-length segments.

    In blended mode a run of collinear waypoints is one segment; the waypoints inside it
    are passed at speed (``through``), at the sample nearest to their passage.
    """

    points: FloatArray  # (P, D) [m]
    rest: NDArray[np.bool_]  # (P,) the motion stops at this point
    waypoint_point: IntArray  # (K,) index into points of each waypoint, -1 if passed through
    through: IntArray  # (K,) segment that passes the waypoint, -1 if it is a path point
    waypoints: FloatArray  # (K, D) [m]
    simplified: bool = False  # the points are a simplification, not collinear merges

    @property
    def merged_segments(self) -> NDArray[np.bool_]:
        """``(P - 1,)`` segments that pass waypoints inside them."""
        out = np.zeros(max(len(self.points) - 1, 0), dtype=bool)
        out[self.through[self.through >= 0]] = True
        return out


def _collinear(a: FloatArray, inner: FloatArray, b: FloatArray, n_grippers: int) -> bool:
    """Whether the points ``inner`` ``(m, D)`` lie on the segment a -> b, in order, every
    gripper within ``STRAIGHT_PATH_TOL`` of the same fraction of its own chord."""
    d = b - a
    lam = (inner - a) @ d / (d @ d)
    if np.any(np.diff(np.concatenate([[0.0], lam, [1.0]])) <= 0.0):
        return False
    off = (inner - a - lam[:, None] * d).reshape(len(inner), n_grippers, 3)
    return bool(np.max(np.linalg.norm(off, axis=2)) <= STRAIGHT_PATH_TOL)


def distinct_points(raw: FloatArray) -> list[int]:
    """Indices of the points ``(P, D)`` that differ from the previous kept one by more than
    ``DUPLICATE_WAYPOINT_TOL`` on some axis (the first always kept)."""
    keep = [0]
    for i in range(1, len(raw)):
        if np.max(np.abs(raw[i] - raw[keep[-1]])) > DUPLICATE_WAYPOINT_TOL:
            keep.append(i)
    return keep


def merge_collinear(pts: FloatArray, rest: NDArray[np.bool_], n_grippers: int) -> list[int]:
    """Indices of ``pts`` that stay path points when collinear runs become one segment."""
    out = [0]
    i = 0
    while i < len(pts) - 1:
        j = i + 1
        while (j + 1 < len(pts) and not rest[j]
               and _collinear(pts[i], pts[i + 1:j + 1], pts[j + 1], n_grippers)):
            j += 1
        out.append(j)
        i = j
    return out


def _build_path(w: FloatArray, approach: float, retract: float, mode: str,
                simplify_tol: float = 0.0, surface: MoldLike | None = None) -> _Path:
    K, N, _ = w.shape
    up = np.zeros((N, 3))
    up[:, 2] = 1.0
    pts = [*([w[0] + approach * up] if approach > 0 else []), *w,
           *([w[-1] + retract * up] if retract > 0 else [])]
    first = 1 if approach > 0 else 0
    raw = np.array(pts).reshape(len(pts), 3 * N)
    rest = np.zeros(len(raw), dtype=bool)
    rest[[0, first, first + K - 1, -1]] = True
    if mode == "straight":
        rest[:] = True
    keep = distinct_points(raw)
    index = np.cumsum(np.isin(np.arange(len(raw)), keep)) - 1
    dedup_rest = np.zeros(len(keep), dtype=bool)
    np.logical_or.at(dedup_rest, index, rest)
    dedup = raw[keep]
    simplified = mode == "blended" and simplify_tol > 0.0
    if simplified:
        kept = simplify(dedup, simplify_tol, N, forced=dedup_rest, surface=surface).kept.tolist()
    elif mode == "blended":
        kept = merge_collinear(dedup, dedup_rest, N)
    else:
        kept = list(range(len(dedup)))
    point_of = np.full(len(dedup), -1, dtype=np.int64)
    point_of[kept] = np.arange(len(kept))
    segment_of = np.searchsorted(np.array(kept), np.arange(len(dedup)), side="right") - 1
    wp = index[first:first + K]
    through = np.where(point_of[wp] < 0, segment_of[wp], -1)
    return _Path(dedup[kept], dedup_rest[kept], point_of[wp], through, w.reshape(K, 3 * N),
                 simplified)


@dataclass(frozen=True)
class _Segments:
    """Geometry and 1-DoF path limits of the P - 1 segments (3N-space, margin applied)."""

    length: FloatArray  # (S,) [m]
    unit: FloatArray  # (S, D) [-]
    v: FloatArray  # (S,) [m/s] path-speed limit: min_i v_i / |u_i|
    a: FloatArray  # (S,) [m/s^2]
    j: FloatArray  # (S,) [m/s^3]


def _directional_limit(lim: FloatArray, direction: FloatArray) -> FloatArray:
    """``min_i lim_i / |direction_i|`` over the last axis of ``direction`` [lim units]."""
    with np.errstate(divide="ignore"):
        return np.min(lim / np.abs(direction), axis=-1)


def _segments(points: FloatArray, v: FloatArray, a: FloatArray, j: FloatArray) -> _Segments:
    d = np.diff(points, axis=0)
    length = np.linalg.norm(d, axis=1)
    unit = d / length[:, None]
    return _Segments(length, unit, _directional_limit(v, unit), _directional_limit(a, unit),
                     _directional_limit(j, unit))


def _speed_change_length(v0: float, v1: float, a: float, j: float) -> float:
    """Shortest distance [m] of a jerk-limited speed change v0 -> v1 between zero
    accelerations: (v0 + v1) / 2 times its duration, by the profile's symmetry."""
    dv = abs(v1 - v0)
    t = dv / a + a / j if dv * j >= a * a else 2.0 * math.sqrt(dv / j)
    return 0.5 * (v0 + v1) * t


def _rest_to_rest_time(L: float, v: float, a: float, j: float) -> float:
    """Least time [s] of a jerk-limited rest-to-rest move of length L [m]."""
    def ramp(vp: float) -> float:  # duration of the speed change 0 -> vp
        return vp / a + a / j if vp * j >= a * a else 2.0 * math.sqrt(vp / j)

    if v * ramp(v) <= L:  # reaches v: ramp, cruise, ramp (each ramp covers v ramp(v) / 2)
        return 2.0 * ramp(v) + (L - v * ramp(v)) / v
    vp = (0.5 * L * math.sqrt(j)) ** (2.0 / 3.0)  # peak speed without a constant-a phase
    if vp * j > a * a:
        vp = 0.5 * a * (-a / j + math.sqrt((a / j) ** 2 + 4.0 * L / a))
    return 2.0 * ramp(vp)


# -- corner blends -------------------------------------------------------------------------


@dataclass(frozen=True)
class _Blend:
    """A symmetric jerk-limited transition phi: 0 -> 1 of duration ``T = 2 m dt``.

    Jerk +J for t1, constant phi' = a_p for t2, jerk -J for t1 (T = 2 t1 + t2 and
    a_p (t1 + t2) = 1), so phi(tau) + phi(T - tau) = 1 and Phi(T) = T / 2 with
    Phi(tau) = int_0^tau phi. The corner motion ``x(tau) = A + w_in tau + dw Phi(tau)``
    starts at ``A = C - w_in T/2`` and ends at ``C + w_out T/2``. For tau <= T/2 the point
    ``C - w_in (T/2 - tau)`` lies on the incoming leg and ``x`` is ``dw Phi(tau)`` away from
    it; for tau >= T/2, ``x - (C + w_out (tau - T/2)) = dw Phi(T - tau)`` by the symmetry.
    So a gripper's distance from its polyline is at most ``|dw_g| Phi(T/2)``, reached at
    the centre, where it passes its waypoint.
    """

    m: int  # half duration in periods
    T: float  # [s]
    a_p: float  # [1/s] peak phi'
    J: float  # [1/s^2] |phi''|
    t1: float  # [s]
    t2: float  # [s]

    @property
    def phi_half(self) -> float:
        """Phi(T/2) [s]."""
        a, t1, t2 = self.a_p, self.t1, self.t2
        return a * t1 * t1 / 6.0 + a * t1 * t2 / 4.0 + a * t2 * t2 / 8.0

    def evaluate(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(Phi, phi, phi')`` at local times ``tau`` ``(n,)`` [s] in [0, T]."""
        second = tau > 0.5 * self.T
        r = np.where(second, self.T - tau, tau)
        in1 = r <= self.t1
        u = r - self.t1
        J, a, t1 = self.J, self.a_p, self.t1
        f1, F1 = 0.5 * a * t1, a * t1 * t1 / 6.0
        Phi = np.where(in1, J * r**3 / 6.0, F1 + f1 * u + 0.5 * a * u * u)
        phi = np.where(in1, 0.5 * J * r * r, f1 + a * u)
        dphi = np.where(in1, J * r, a)
        Phi = np.where(second, tau - 0.5 * self.T + Phi, Phi)
        phi = np.where(second, 1.0 - phi, phi)
        return Phi, phi, dphi


def _blend(dw: FloatArray, inv_a: FloatArray, inv_j: FloatArray, dt: float) -> _Blend:
    """The shortest blend of whole periods that turns the velocity by ``dw`` ``(D,)`` [m/s]
    within the per-axis limits ``1 / inv_a``, ``1 / inv_j`` ``(D,)``."""
    adw = np.abs(dw)
    return _blend_for(_inverse(float(np.max(adw * inv_a))), _inverse(float(np.max(adw * inv_j))),
                      dt)


def _inverse(x: float) -> float:
    return math.inf if x == 0.0 else 1.0 / x


def _blend_for(a_lim: float, j_lim: float, dt: float) -> _Blend:
    """The shortest blend of whole periods with peak rate <= ``a_lim`` [1/s] and jerk <=
    ``j_lim`` [1/s^2] (infinite when the velocity does not change)."""
    if not math.isfinite(j_lim):
        t_min = 0.0
    elif a_lim * a_lim <= j_lim:
        t_min = 1.0 / a_lim + a_lim / j_lim
    else:
        t_min = 2.0 / math.sqrt(j_lim)
    m = max(1, math.ceil(t_min / (2.0 * dt) * (1.0 - 1e-12)))
    T = 2.0 * m * dt
    # the smallest peak rate for duration T at jerk J (the smaller root of
    # a_p^2 / J - a_p T + 1 = 0, written without cancellation); with dw = 0 any J will do
    J = j_lim if math.isfinite(j_lim) else 8.0 / (T * T)
    a_p = 2.0 / (T + math.sqrt(max(T * T - 4.0 / J, 0.0)))
    t1 = a_p / J
    return _Blend(m, T, a_p, J, t1, max(T - 2.0 * t1, 0.0))


# -- corner speeds (blended mode) ----------------------------------------------------------


class _SpeedPlanner:
    """Segment speeds ``sigma`` [m/s] and corner blends for the blended mode.

    A segment between two moving corners cruises at ``L / (n dt)`` and lends each of its
    blends at most ``n // 2`` periods. A segment with one rest end is a Ruckig ramp; its
    moving end's blend may take what the ramp's speed change leaves of its length.
    """

    def __init__(self, path: _Path, seg: _Segments, a: FloatArray, j: FloatArray, dt: float,
                 tol: float):
        self.seg, self.dt, self.tol = seg, dt, tol
        self.moving = ~path.rest.copy()
        self.cap = (1.0 - TIMING_LIMIT_MARGIN) * seg.v
        self.inv_a, self.inv_j = 1.0 / a, 1.0 / j

    def quantize(self, k: int, x: float) -> float:
        """The largest speed <= x [m/s] that segment k can run at."""
        if not (self.moving[k] and self.moving[k + 1]):
            return x
        L = self.seg.length[k]
        return L / (math.ceil(L / (x * self.dt) * (1.0 - 1e-12)) * self.dt)

    def periods(self, k: int, sigma: float) -> int:
        """Periods of cruise segment k at its (quantized) speed."""
        return round(self.seg.length[k] / (sigma * self.dt))

    def room(self, k: int, sigma: float) -> int:
        """Half-blend periods segment k lends to each moving end at speed ``sigma``."""
        if sigma <= 0.0:
            return 0
        if self.moving[k] and self.moving[k + 1]:
            return self.periods(k, sigma) // 2
        seg = self.seg
        ramp = _speed_change_length(0.0, sigma, seg.a[k], seg.j[k]) / _RAMP_SHARE
        return max(0, math.floor((seg.length[k] - ramp) / (sigma * self.dt)))

    def blend(self, c: int, x: float, y: float) -> tuple[_Blend, FloatArray]:
        """Blend at corner c between the speeds ``x`` (in) and ``y`` (out), and its dw."""
        dw = y * self.seg.unit[c] - x * self.seg.unit[c - 1]
        return _blend(dw, self.inv_a, self.inv_j, self.dt), dw

    def deviation(self, b: _Blend, dw: FloatArray) -> float:
        """Bound on any gripper's distance from its polyline in the blend [m]."""
        return math.sqrt(float(np.max(np.sum((dw * dw).reshape(-1, 3), axis=1)))) * b.phi_half

    def ok(self, c: int, x: float, y: float) -> bool:
        """Whether corner c can be blended at the speeds ``x`` (in) and ``y`` (out)."""
        if x <= 0.0 or y <= 0.0:
            return False
        b, dw = self.blend(c, x, y)
        return (b.m <= self.room(c - 1, x) and b.m <= self.room(c, y)
                and self.deviation(b, dw) <= self.tol)

    def plan(self, sigma: FloatArray | None = None) -> FloatArray:
        """Segment speeds ``(S,)`` [m/s], lowered from ``sigma`` (or the caps) until every
        moving corner's blend fits. Corners that cannot be passed at speed, or whose
        segments would be quicker stopping, become rests; each round adds at least one, so
        this ends."""
        s = self._passes(sigma)
        while True:
            bad = [c for c in range(1, len(s))
                   if self.moving[c] and not self.ok(c, s[c - 1], s[c])]
            if bad:
                self.moving[bad] = False
                s = self._passes(s)
                continue
            slow = self._crawling(s)
            if not slow:
                return s
            self.moving[slow] = False
            s = self._passes(None)

    def _passes(self, sigma: FloatArray | None) -> FloatArray:
        """Backward and forward passes from ``sigma`` (or the caps)."""
        s = self.cap.copy() if sigma is None else np.minimum(sigma, self.cap)
        for k in range(len(s)):
            s[k] = self.quantize(k, s[k]) if s[k] > 0.0 else 0.0
        for _ in range(_PLANNING_ROUNDS):
            corners = [c for c in range(1, len(s)) if self.moving[c]]
            for c in reversed(corners):
                self._brake(c, s)
            for c in corners:
                self._accelerate(c, s)
            bad = [c for c in corners if not self.ok(c, s[c - 1], s[c])]
            for c in bad:
                self._slow_both(c, s)
            if not bad:
                break
        return s

    def _crawling(self, s: FloatArray) -> list[int]:
        """Moving ends of segments that would be quicker stopping at both ends."""
        seg, out = self.seg, []
        for k in range(len(s)):
            ends = [c for c in (k, k + 1) if self.moving[c]]
            if ends and (s[k] < _SPEED_FLOOR or seg.length[k] / s[k] > _rest_to_rest_time(
                    seg.length[k], seg.v[k], seg.a[k], seg.j[k])):
                out += ends
        return out

    def _largest(self, ok: Callable[[float], bool], lo: float, hi: float) -> float:
        """Largest x in [lo, hi] with ``ok(x)`` by bisection; ``lo`` must satisfy ``ok``
        (rounding to whole periods makes ``ok`` step-wise, so lo is kept feasible)."""
        if ok(hi):
            return hi
        for _ in range(_BISECTION_STEPS):
            mid = 0.5 * (lo + hi)
            if ok(mid):
                lo = mid
            else:
                hi = mid
        return lo

    def _brake(self, c: int, s: FloatArray) -> None:
        """Lower the incoming speed of corner c towards the outgoing one until it fits."""
        x, y = s[c - 1], s[c]
        if x <= y or self.ok(c, x, y):
            return
        k = c - 1
        lo = self.quantize(k, y)
        if self.ok(c, lo, y):
            z = self._largest(lambda z: self.ok(c, self.quantize(k, z), y), y, x)
            s[k] = self.quantize(k, z)

    def _accelerate(self, c: int, s: FloatArray) -> None:
        """Lower the outgoing speed of corner c towards the incoming one until it fits."""
        x, y = s[c - 1], s[c]
        if y <= x or self.ok(c, x, y):
            return
        lo = self.quantize(c, x)
        if self.ok(c, x, lo):
            z = self._largest(lambda z: self.ok(c, x, self.quantize(c, z)), x, y)
            s[c] = self.quantize(c, z)

    def _slow_both(self, c: int, s: FloatArray) -> None:
        """Lower both speeds of corner c to a common value that fits, if there is one."""
        top = min(s[c - 1], s[c])

        def ok(z: float) -> bool:
            return self.ok(c, self.quantize(c - 1, z), self.quantize(c, z))

        low = top * 1e-6
        if ok(low):
            z = self._largest(ok, low, top)
            s[c - 1], s[c] = self.quantize(c - 1, z), self.quantize(c, z)
        else:
            self.moving[c] = False


# -- pieces of the stream ------------------------------------------------------------------


class _Piece(Protocol):
    n: int  # periods

    def evaluate(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]: ...


@dataclass(frozen=True)
class _RuckigPiece:
    """``x = p0 + s d`` on one segment, s(tau) a corrected 1-DoF Ruckig profile."""

    n: int
    p0: FloatArray
    p1: FloatArray
    s0: float
    s1: float
    v1: float  # target speed [1/s]
    scale: float  # end-point correction of the Ruckig profile, 1 +- 1e-8
    trajectory: Trajectory

    def evaluate(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        states = np.array([[x[0] for x in self.trajectory.at_time(float(t))] for t in tau])
        s = self.s0 + (states[:, 0] - self.s0) * self.scale
        sd, sdd = states[:, 1] * self.scale, states[:, 2] * self.scale
        end = tau >= self.trajectory.duration  # the exact target state (rest is exactly 0)
        s[end], sd[end], sdd[end] = self.s1, self.v1, 0.0
        d = self.p1 - self.p0
        # measured from the nearer end point, so both ends are exact
        x = np.where((s <= 0.5)[:, None], self.p0 + s[:, None] * d,
                     self.p1 - (1.0 - s)[:, None] * d)
        return x, sd[:, None] * d, sdd[:, None] * d


@dataclass(frozen=True)
class _CruisePiece:
    """Constant velocity ``w`` from ``start``."""

    n: int
    start: FloatArray
    w: FloatArray

    def evaluate(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        v = np.broadcast_to(self.w, (len(tau), len(self.w)))
        return self.start + tau[:, None] * self.w, v.copy(), np.zeros_like(v)


@dataclass(frozen=True)
class _BlendPiece:
    """The corner motion ``A + w_in tau + dw Phi(tau)`` (see ``_Blend``)."""

    n: int
    start: FloatArray
    w_in: FloatArray
    dw: FloatArray
    blend: _Blend

    def evaluate(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        Phi, phi, dphi = self.blend.evaluate(tau)
        x = self.start + tau[:, None] * self.w_in + Phi[:, None] * self.dw
        return x, self.w_in + phi[:, None] * self.dw, dphi[:, None] * self.dw


class _Ruckig:
    """One Ruckig instance (1 DoF, discrete durations) and its bookkeeping."""

    def __init__(self, dt: float):
        self.dt = dt
        self.otg = Ruckig(1, dt)
        self.inp = InputParameter(1)
        self.inp.duration_discretization = DurationDiscretization.Discrete
        self.n_calculations = 0
        self.seconds = 0.0

    def part(self, p0: FloatArray, p1: FloatArray, s0: float, s1: float, v0: float,
             v1: float, lim: tuple[float, float, float]) -> _RuckigPiece | None:
        """Segment p0 -> p1 from fraction s0 at speed v0 to s1 at v1 [1/s], or None when
        Ruckig finds no clean profile (error, reversal, off the period grid)."""
        inp = self.inp
        inp.current_position, inp.target_position = [s0], [s1]
        inp.current_velocity, inp.target_velocity = [v0], [v1]
        inp.current_acceleration, inp.target_acceleration = [0.0], [0.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [lim[0]], [lim[1]], [lim[2]]
        traj = Trajectory(1)
        start = time.perf_counter()
        try:
            result = self.otg.calculate(inp, traj)
        except RuckigError as exc:
            logger.debug("Ruckig rejected a part: %s", exc)
            return None
        finally:
            self.seconds += time.perf_counter() - start
            self.n_calculations += 1
        if result != Result.Working:
            return None
        n = round(traj.duration / self.dt)
        end = traj.at_time(traj.duration)[0][0]
        ext = traj.position_extrema[0]
        if (n < 1 or abs(traj.duration - n * self.dt) > 1e-9 * self.dt or end == s0
                or ext.min < s0 - _S_OVERSHOOT_TOL or ext.max > s1 + _S_OVERSHOOT_TOL):
            return None
        scale = (s1 - s0) / (end - s0)
        if abs(scale - 1.0) > _MAX_END_CORRECTION:
            return None
        return _RuckigPiece(n, p0, p1, s0, s1, v1, scale, traj)


@dataclass
class _Assembly:
    """Pieces in order and where each path point is reached (piece, period offset)."""

    pieces: list[_Piece] = field(default_factory=list)
    reached: list[tuple[int, int]] = field(default_factory=lambda: [(0, 0)])
    trouble: list[int] = field(default_factory=list)  # segments whose speed must come down


def _assemble(path: _Path, seg: _Segments, sigma: FloatArray, planner: _SpeedPlanner,
              ruckig: _Ruckig, surface: MoldLike | None) -> _Assembly:
    dt, moving = ruckig.dt, planner.moving
    out = _Assembly()
    blends = {c: planner.blend(c, sigma[c - 1], sigma[c])
              for c in range(1, len(path.points) - 1) if moving[c]}
    for k in range(len(seg.length)):
        L, u, sg = seg.length[k], seg.unit[k], sigma[k]
        m0 = blends[k][0].m if k in blends else 0
        m1 = blends[k + 1][0].m if k + 1 in blends else 0
        if moving[k] and moving[k + 1]:
            n = planner.periods(k, sg) - m0 - m1
            if n > 0:
                out.pieces.append(_CruisePiece(n, path.points[k] + sg * m0 * dt * u, sg * u))
        else:
            part = ruckig.part(path.points[k], path.points[k + 1], sg * m0 * dt / L,
                               1.0 - sg * m1 * dt / L, sg / L if moving[k] else 0.0,
                               sg / L if moving[k + 1] else 0.0,
                               (seg.v[k] / L, seg.a[k] / L, seg.j[k] / L))
            if part is None:
                if not (moving[k] or moving[k + 1]):
                    raise TrajectoryError(f"Ruckig found no rest-to-rest profile for segment "
                                          f"{k} of length {L:.3g} m")
                out.trouble.append(k)
                continue
            out.pieces.append(part)
        if k + 1 in blends:
            b, dw = blends[k + 1]
            start = path.points[k + 1] - sg * b.m * dt * u
            piece = _BlendPiece(2 * b.m, start, sg * u, dw, b)
            if surface is not None and _below(piece, surface, dt):
                out.trouble += [k, k + 1]
            out.pieces.append(piece)
            out.reached.append((len(out.pieces) - 1, b.m))
        else:
            out.reached.append((len(out.pieces) - 1, out.pieces[-1].n))
    return out


def _below(piece: _BlendPiece, surface: MoldLike, dt: float) -> bool:
    x, _, _ = piece.evaluate(np.arange(piece.n + 1) * dt)
    return bool(np.min(surface.vertical_distance(x.reshape(-1, 3))) < -MOLD_CLEARANCE_TOL)


# -- sampling ------------------------------------------------------------------------------


def _sample(pieces: list[_Piece], D: int,
            rate_hz: float) -> tuple[FloatArray, FloatArray, FloatArray, IntArray]:
    """Positions, velocities, accelerations ``(M, D)`` and each piece's first sample."""
    n_total = sum(p.n for p in pieces)
    x = np.empty((n_total + 1, D))
    v = np.empty_like(x)
    a = np.empty_like(x)
    starts = np.zeros(len(pieces) + 1, dtype=np.int64)
    i = 0
    for k, piece in enumerate(pieces):
        last = k == len(pieces) - 1
        tau = np.arange(piece.n + (1 if last else 0)) / rate_hz
        x[i:i + len(tau)], v[i:i + len(tau)], a[i:i + len(tau)] = piece.evaluate(tau)
        starts[k] = i
        i += piece.n
    starts[-1] = n_total
    return x, v, a, starts


# -- public --------------------------------------------------------------------------------


def parametrize(waypoints: ArrayLike, limits: MotionLimits | None = None, *,
                mode: Mode = "straight", deviation_tol: float = BLEND_DEVIATION_TOL,
                approach: float | None = None, retract: float | None = None,
                surface: MoldLike | None = None, simplify_path: bool = True) -> Stream:
    """Time-parametrize the waypoint polyline into a setpoint stream.

    Parameters
    ----------
    waypoints : ``(K, N, 3)`` float [m], the states of all N grippers, in order
    limits : per-axis limits and controller rate (``MotionLimits()`` if None)
    mode : ``"straight"`` (stop at every waypoint, exactly straight segments) or
        ``"blended"`` (pass interior waypoints at speed within ``deviation_tol``)
    deviation_tol : [m] largest distance of any gripper from its polyline, and from each
        waypoint at its time, in blended mode
    approach : [m] height of a vertical move down onto the first waypoint, or None
    retract : [m] height of a vertical move up from the last waypoint, or None
    surface : the mold (``vertical_distance((n, 3)) -> (n,)`` [m]); in blended mode a
        corner whose blend would dip below it is passed slower, down to rest
    simplify_path : blended mode: also try following a simplification of the polyline
        (``flexplan.timing.simplify``) that takes a share of ``deviation_tol``; the fastest
        stream wins, and every sample stays within ``deviation_tol`` of the original
        polyline, every waypoint within it of its sample

    Returns
    -------
    A ``Stream`` at ``limits.rate_hz`` that starts and ends at rest; the first and last
    waypoints are always rest points. Consecutive duplicate waypoints share one sample.

    Raises
    ------
    InputError : malformed waypoints, mode, tolerance or heights
    TrajectoryError : Ruckig found no profile even from rest to rest (not seen in tests)
    """
    lim = limits if limits is not None else MotionLimits()
    if mode not in MODES:
        raise InputError(f"must be one of {', '.join(MODES)}, got {mode!r}", field="mode")
    tol = float(deviation_tol)
    if not math.isfinite(tol) or tol <= 0.0:
        raise InputError(f"must be finite and > 0 m, got {deviation_tol!r}",
                         field="deviation_tol")
    w = _as_waypoints(waypoints)
    up, down = _height(approach, "approach"), _height(retract, "retract")
    N = w.shape[1]
    ruckig = _Ruckig(lim.dt)
    best: tuple[_Path, _Planned, float] | None = None
    for share in SIMPLIFY_SHARES if mode == "blended" and simplify_path else (0.0,):
        path = _build_path(w, up, down, mode, share * tol, surface)
        if best is not None and len(path.points) >= len(best[0].points):
            continue  # nothing more to gain than a tighter blend tolerance
        try:
            planned = _plan(path, lim, N, (1.0 - share) * tol, surface, ruckig, tol)
        except _UnmatchedError as exc:
            logger.debug("simplification share %g given up: %s", share, exc)
            continue
        if share > 0.0 and surface is not None and _below_samples(planned[0], surface):
            continue
        if best is None or len(planned[0]) < len(best[1][0]):
            best = (path, planned, share)
    assert best is not None  # share 0 never raises _UnmatchedError
    path, (x, vel, acc, wi, replans), share = best
    M = len(x)
    t = np.arange(M) / lim.rate_hz
    stats = TimingStats(len(path.points) - 1, ruckig.n_calculations, ruckig.seconds, replans)
    logger.debug("parametrized %d waypoints (%s, simplification share %g): %.3f s, "
                 "%d Ruckig calls, %d replans", len(w), mode, share, t[-1],
                 ruckig.n_calculations, replans)
    corner = np.zeros(len(w), dtype=bool) if path.simplified else path.waypoint_point >= 0
    if path.simplified:  # a waypoint is a corner when it is the one that made its point
        first = np.flatnonzero(path.waypoint_point >= 0)
        _, at = np.unique(path.waypoint_point[first], return_index=True)
        corner[first[at]] = True
    arrays = [t, x.reshape(M, N, 3), vel.reshape(M, N, 3), acc.reshape(M, N, 3), t[wi], wi,
              corner]
    for arr in arrays:
        arr.setflags(write=False)
    return Stream(*arrays[:6], duration=float(t[-1]), mode=mode, limits=lim,
                  deviation_tol=tol, stats=stats, path_waypoints=arrays[6],
                  simplify_tol=share * tol)


_Planned = tuple[FloatArray, FloatArray, FloatArray, IntArray, int]


def _below_samples(x: FloatArray, surface: MoldLike) -> bool:
    """Whether any sample ``(M, 3N)`` [m] is below the mold by more than the tolerance."""
    return bool(np.min(surface.vertical_distance(x.reshape(-1, 3))) < -MOLD_CLEARANCE_TOL)


def _plan(path: _Path, lim: MotionLimits, N: int, tol: float, surface: MoldLike | None,
          ruckig: _Ruckig, total_tol: float) -> _Planned:
    """Samples ``(M, 3N)`` of position, velocity and acceleration, the sample index of
    every waypoint and the number of replans. ``tol`` [m] is the blends' share of the
    deviation budget, ``total_tol`` [m] the whole budget (a simplified path's samples are
    matched to the original waypoints within it)."""
    D, dt = 3 * N, lim.dt
    if len(path.points) == 1:
        zero = np.zeros((1, D))
        K = len(path.waypoint_point)
        return path.points[:1], zero, zero.copy(), np.zeros(K, dtype=np.int64), 0
    v, a, j = (x * (1.0 - TIMING_LIMIT_MARGIN) for x in lim.tiled(N))
    seg = _segments(path.points, v, a, j)
    tol_used = BLEND_TOL_FRACTION * tol
    merged = path.merged_segments
    if np.any(merged):  # passing a waypoint between samples misses it by <= speed * dt / 2
        spread = np.max(np.linalg.norm(seg.unit.reshape(len(seg.v), N, 3), axis=2), axis=1)
        seg = replace(seg, v=np.where(merged, np.minimum(seg.v, tol_used / (dt * spread)),
                                      seg.v))
    planner = _SpeedPlanner(path, seg, a, j, dt, tol_used)
    sigma = planner.plan() if np.any(planner.moving) else np.zeros(len(seg.length))
    replans = 0
    while True:
        out = _assemble(path, seg, sigma, planner, ruckig, surface)
        if not out.trouble:  # rest-to-rest parts never come back as trouble
            x, vel, acc, starts = _sample(out.pieces, D, lim.rate_hz)
            point_index = np.array([starts[p] + off for p, off in out.reached], dtype=np.int64)
            if path.simplified:
                index, missed = _match_waypoints(path, x, point_index, total_tol)
            else:
                index, missed = _waypoint_samples(path, x, point_index, tol_used)
            if not missed:
                return x, vel, acc, index, replans
            if path.simplified and replans >= _MAX_MATCH_REPLANS:
                raise _UnmatchedError(f"segments {sorted(set(missed))} after {replans} replans")
            out.trouble += missed
        replans += 1
        if replans > 2 * _MAX_REPLANS:  # pragma: no cover - all corners at rest by now
            raise TrajectoryError(f"could not plan the stream: segments {sorted(out.trouble)} "
                                  "keep failing")
        for k in set(out.trouble):
            sigma[k] *= _SPEED_BACKOFF
            if sigma[k] < _SPEED_FLOOR or replans >= _MAX_REPLANS:
                planner.moving[[k, k + 1]] = False
        sigma = planner.plan(sigma)


def _waypoint_samples(path: _Path, x: FloatArray, point_index: IntArray,
                      tol: float) -> tuple[IntArray, list[int]]:
    """Sample of every waypoint, and the segments that pass one of theirs by more than
    ``tol`` [m]. A waypoint inside a segment gets the sample nearest to it."""
    index = np.where(path.waypoint_point >= 0, point_index[path.waypoint_point], 0)
    missed: list[int] = []
    n_grippers = x.shape[1] // 3
    for k in np.flatnonzero(path.through >= 0):
        s = path.through[k]
        lo, hi = point_index[s], point_index[s + 1]
        gap = np.linalg.norm((x[lo:hi + 1] - path.waypoints[k]).reshape(-1, n_grippers, 3),
                             axis=2).max(axis=1)
        index[k] = lo + int(np.argmin(gap))
        if gap.min() > tol:
            missed.append(int(s))
    return index, missed


def _gripper_segment_distance(x: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance ``(n, N)`` [m] of each gripper of ``x`` ``(n, N, 3)`` from its segment
    ``a -> b`` (each ``(N, 3)``; a zero-length segment is a point). The verifier has its
    own copy on purpose."""
    d = b - a
    den = np.sum(d * d, axis=-1)
    s = np.sum((x - a) * d, axis=-1) / np.where(den > 0.0, den, 1.0)
    s = np.clip(np.where(den > 0.0, s, 0.0), 0.0, 1.0)
    return np.linalg.norm(x - a - s[..., None] * d, axis=-1)


def _reachable(valid: NDArray[np.bool_], entry: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Samples reachable from an ``entry`` sample through a run of ``valid`` ones (M,)."""
    i = np.arange(len(valid))
    last_entry = np.maximum.accumulate(np.where(entry, i, -1))
    last_invalid = np.maximum.accumulate(np.where(valid, -1, i))
    return valid & (last_entry > last_invalid)


def _match_waypoints(path: _Path, x: FloatArray, point_index: IntArray,
                     tol: float) -> tuple[IntArray, list[int]]:
    """A sample for every original waypoint of a simplified path, such that each waypoint
    is within ``tol`` [m] of its sample (every gripper) and every sample between the
    samples of waypoints k and k + 1 is within ``tol`` of the original segment k: the
    certificate ``verify_stream`` checks. A reachability sweep over the samples, one
    original segment at a time, then a backward pass that picks, among the admissible
    samples, the one nearest to each waypoint. Rest waypoints keep their own sample.

    Returns the samples ``(K,)`` and, when no such matching exists, the path segments
    around the first waypoint that cannot be reached (to be slowed down)."""
    K, M, D = len(path.waypoints), len(x), x.shape[1]
    N, P = D // 3, len(path.points)
    wp = path.waypoints.reshape(K, N, 3)
    xs = x.reshape(M, N, 3)
    is_point = path.waypoint_point >= 0
    lo_pt = np.where(is_point, path.waypoint_point, path.through)
    hi_pt = np.where(is_point, path.waypoint_point, path.through + 1)
    fixed = np.where(is_point & path.rest[np.maximum(path.waypoint_point, 0)],
                     point_index[np.maximum(path.waypoint_point, 0)], -1)
    entry = np.zeros(M, dtype=bool)
    entry[fixed[0]] = True
    entries, valids = [entry], []
    for k in range(K - 1):
        i0 = int(point_index[max(lo_pt[k] - 1, 0)])
        i1 = int(point_index[min(hi_pt[k + 1] + 1, P - 1)]) + 1
        valid = np.zeros(M, dtype=bool)
        seg = _gripper_segment_distance(xs[i0:i1], wp[k], wp[k + 1])
        valid[i0:i1] = np.max(seg, axis=1) <= tol
        near = np.zeros(M, dtype=bool)
        near[i0:i1] = np.max(np.linalg.norm(xs[i0:i1] - wp[k + 1], axis=2), axis=1) <= tol
        entry = _reachable(valid, entry) & near
        if fixed[k + 1] >= 0:
            keep = entry[fixed[k + 1]]
            entry = np.zeros(M, dtype=bool)
            entry[fixed[k + 1]] = keep
        if not np.any(entry):
            return np.zeros(K, dtype=np.int64), list(range(max(lo_pt[k] - 1, 0),
                                                            min(hi_pt[k + 1] + 1, P - 1)))
        entries.append(entry)
        valids.append(valid)
    index = np.zeros(K, dtype=np.int64)
    index[-1] = int(np.flatnonzero(entries[-1])[-1])
    for k in range(K - 2, -1, -1):
        j = int(index[k + 1])
        bad = np.flatnonzero(~valids[k][:j + 1])
        start = int(bad[-1]) + 1 if len(bad) else 0
        cand = start + np.flatnonzero(entries[k][start:j + 1])
        gap = np.max(np.linalg.norm(xs[cand] - wp[k], axis=2), axis=1)
        index[k] = int(cand[np.argmin(gap)])
    return index, []
