"""Independent verification of a setpoint stream before it is written (issue 5).

Nothing here calls Ruckig or trusts the planner: the checks use the sampled positions, the
stream's reported velocities and accelerations, the waypoints and the limits.

Finite differences and their tolerances, for period h and positions rounded by at most e
(``SETPOINT_POSITION_ROUNDING``):

- ``(x_i+1 - x_i) / h`` is the mean velocity over a period, so it is within v_max; the
  rounding adds at most ``2 e / h``.
- ``(x_i+1 - 2 x_i + x_i-1) / h^2`` is the acceleration averaged with a triangular kernel
  and ``(x_i+3 - 3 x_i+2 + 3 x_i+1 - x_i) / h^3`` the jerk averaged with a quadratic
  B-spline kernel (Peano kernels, both positive), so they are within a_max and j_max; the
  rounding adds ``4 e / h^2`` and ``8 e / h^3``.
- The reported velocity differs from the central difference by at most ``j_max h^2 / 6``
  (the first-order terms cancel, the remainder is bounded by the jerk) and the reported
  acceleration from the second difference by at most ``j_max h / 3`` (the acceleration
  is j_max-Lipschitz; the kernel's mean |s| is h / 3); rounding adds ``e / h`` and
  ``4 e / h^2``.

Every limit is multiplied by ``1 + rtol`` on top (``VERIFY_LIMIT_RTOL``).

Path: the samples from waypoint k's sample to waypoint k+1's must lie within the tolerance
of segment k (per gripper, 3D distance); before the first waypoint and after the last one,
on the vertical above it (approach, retract). The segments are always those of the
waypoints given here (the original polyline), whatever polyline the planner followed (in
blended mode it may be a simplification): with every waypoint within the tolerance of its
sample, this certifies an in-step matching of the samples onto the original polyline.
The report carries the deviations found (``waypoint_deviation``, ``max_path_deviation``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexplan.constants import (
    MOLD_CLEARANCE_TOL,
    SETPOINT_POSITION_ROUNDING,
    STRAIGHT_PATH_TOL,
    TIME_BASE_TOL,
    VERIFY_LIMIT_RTOL,
)
from flexplan.errors import TrajectoryError
from flexplan.timing.limits import MotionLimits
from flexplan.timing.parametrize import MoldLike, Stream

FloatArray = NDArray[np.float64]
_AXES = "xyz"
#: A waypoint counts as reached exactly when every gripper is this close to it at its
#: sample [m]: the round-off of a rest point (0 in practice), far below any blend.
EXACT_WAYPOINT_TOL = 1e-12


@dataclass(frozen=True)
class Failure:
    """One failed check: which check, where, and the offending value against its limit."""

    check: str
    message: str
    gripper: int | None = None
    time: float | None = None
    value: float | None = None
    limit: float | None = None

    def __str__(self) -> str:
        return f"{self.check}: {self.message}"


@dataclass(frozen=True)
class VerificationReport:
    """The outcome of ``verify_stream``: the failures (empty when the stream is good)."""

    failures: tuple[Failure, ...]
    checks: tuple[str, ...]
    n_samples: int
    #: ``(K,)`` [m] largest gripper distance from each waypoint at its sample (empty when
    #: the shapes did not match)
    waypoint_deviation: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: [m] largest gripper distance of a sample from its waypoint segment (drape part)
    max_path_deviation: float = 0.0

    @property
    def exact_waypoints(self) -> tuple[int, ...]:
        """Waypoints every gripper reaches exactly at its sample (within
        ``EXACT_WAYPOINT_TOL``)."""
        return tuple(int(k) for k in np.flatnonzero(self.waypoint_deviation
                                                     <= EXACT_WAYPOINT_TOL))

    @property
    def ok(self) -> bool:
        """True when every check passed."""
        return not self.failures

    @property
    def failed_checks(self) -> tuple[str, ...]:
        """Names of the checks that failed, in order, without repeats."""
        return tuple(dict.fromkeys(f.check for f in self.failures))

    def messages(self) -> list[str]:
        """One line per failure."""
        return [str(f) for f in self.failures]

    def raise_if_failed(self, max_messages: int = 5) -> None:
        """Raise ``TrajectoryError`` with the first ``max_messages`` failures."""
        if self.ok:
            return
        lines = self.messages()
        more = f" (+{len(lines) - max_messages} more)" if len(lines) > max_messages else ""
        raise TrajectoryError("setpoint stream failed verification: "
                              + "; ".join(lines[:max_messages]) + more)


class _Collector:
    """Accumulates failures; one per check and gripper (the worst sample)."""

    def __init__(self, t: FloatArray):
        self.t = t
        self.failures: list[Failure] = []
        self.checks: list[str] = []

    def run(self, name: str) -> None:
        self.checks.append(name)

    def add(self, check: str, message: str, **where: float | int | None) -> None:
        self.failures.append(Failure(check, message, **where))  # type: ignore[arg-type]

    def limit(self, check: str, what: str, unit: str, values: FloatArray, limit: FloatArray,
              sample_offset: int = 0) -> None:
        """Report ``|values| > limit``; ``values`` ``(n, N, 3)``, ``limit`` ``(3,)``."""
        self.run(check)
        if values.size == 0:
            return
        excess = np.abs(values) / limit
        for g in np.flatnonzero(np.any(excess > 1.0, axis=(0, 2))):
            i, ax = np.unravel_index(np.argmax(excess[:, g, :]), excess[:, g, :].shape)
            time = float(self.t[min(i + sample_offset, len(self.t) - 1)])
            value, lim = float(values[i, g, ax]), float(limit[ax])
            self.add(check, f"gripper {g} at t = {time:.4f} s: {what} {_AXES[ax]} = "
                     f"{value:.6g} {unit} exceeds {lim:.6g} {unit}",
                     gripper=int(g), time=time, value=value, limit=lim)

    def distance(self, check: str, what: str, dist: FloatArray, tol: float,
                 samples: NDArray[np.int64]) -> None:
        """Report ``dist > tol``; ``dist`` ``(n, N)`` [m] at sample indices ``samples``."""
        if dist.size == 0:
            return
        for g in np.flatnonzero(np.any(dist > tol, axis=0)):
            i = int(np.argmax(dist[:, g]))
            time = float(self.t[samples[i]])
            self.add(check, f"gripper {g} at t = {time:.4f} s: {what} {dist[i, g]:.4g} m "
                     f"exceeds {tol:.4g} m", gripper=int(g), time=time,
                     value=float(dist[i, g]), limit=tol)


def segment_distance(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance [m] of ``points`` ``(n, N, 3)`` from the segments ``a -> b`` (each
    ``(n, N, 3)`` or broadcastable), ``(n, N)``; a zero-length segment is a point."""
    ab = b - a
    den = np.sum(ab * ab, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(den > 0.0, np.sum((points - a) * ab, axis=-1) / den, 0.0)
    s = np.clip(s, 0.0, 1.0)
    return np.linalg.norm(points - a - s[..., None] * ab, axis=-1)


def verify_stream(stream: Stream, waypoints: ArrayLike, limits: MotionLimits, *,
                  surface: MoldLike | None = None, deviation_tol: float | None = None,
                  rtol: float = VERIFY_LIMIT_RTOL, atol: float = SETPOINT_POSITION_ROUNDING,
                  mold_tol: float = MOLD_CLEARANCE_TOL) -> VerificationReport:
    """Check ``stream`` against ``waypoints`` ``(K, N, 3)`` [m] and ``limits``.

    Parameters
    ----------
    deviation_tol : [m] how far a sample may be from its waypoint segment and a waypoint
        from its recorded sample; default ``STRAIGHT_PATH_TOL`` for a straight stream and
        the stream's own tolerance for a blended one
    rtol : relative slack on every v/a/j limit [-]
    atol : [m] rounding of the stored positions; sets the finite-difference tolerances
    mold_tol : [m] how far below ``surface`` a gripper may be
    surface : the mold, anything with ``vertical_distance((n, 3)) -> (n,)`` [m]; None skips

    Checks: ``shape``, ``finite``, ``time_base``, ``rest_start``, ``rest_end``,
    ``velocity``, ``acceleration``, ``jerk`` (finite differences), ``velocity_reported``,
    ``acceleration_reported`` (limits), ``velocity_consistency``,
    ``acceleration_consistency`` (reported vs finite differences), ``waypoints``, ``path``,
    ``approach``, ``retract``, ``mold``.
    """
    w = np.asarray(waypoints, dtype=float)
    if deviation_tol is None:
        deviation_tol = STRAIGHT_PATH_TOL if stream.mode == "straight" else stream.deviation_tol
    out = _Collector(np.asarray(stream.t, dtype=float))
    if not _check_shapes(stream, w, out):
        return VerificationReport(tuple(out.failures), tuple(out.checks), len(stream.t))
    measured: dict[str, float | FloatArray] = {}
    x = np.asarray(stream.position, dtype=float)
    h = limits.dt
    _check_time_base(stream, limits, out)
    _check_rest(stream, limits, out, rtol, atol)
    _check_finite_differences(x, limits, out, rtol, atol)
    _check_reported(stream, limits, out, rtol, atol, h)
    _check_waypoints(stream, w, out, deviation_tol, measured)
    _check_path(stream, w, out, deviation_tol, measured)
    if surface is not None:
        _check_mold(x, surface, out, mold_tol)
    return VerificationReport(tuple(out.failures), tuple(out.checks), len(stream.t),
                              **measured)  # type: ignore[arg-type]


def _check_shapes(stream: Stream, w: FloatArray, out: _Collector) -> bool:
    out.run("shape")
    M = len(stream.t)
    expected = (M, w.shape[1] if w.ndim == 3 else -1, 3)
    problems = [name for name in ("position", "velocity", "acceleration")
                if np.shape(getattr(stream, name)) != expected]
    if w.ndim != 3 or w.shape[2] != 3:
        problems.append(f"waypoints {w.shape} (need (K, N, 3))")
    K = w.shape[0] if w.ndim == 3 else -1
    problems += [name for name in ("waypoint_times", "waypoint_index")
                 if np.shape(getattr(stream, name)) != (K,)]
    if M < 1:
        problems.append("no samples")
    if problems:
        out.add("shape", f"arrays do not match {M} samples of {expected[1]} grippers and "
                f"{K} waypoints: {', '.join(problems)}")
        return False
    out.run("finite")
    arrays = (stream.t, stream.position, stream.velocity, stream.acceleration)
    if not all(np.all(np.isfinite(a)) for a in arrays):
        out.add("finite", "the stream holds NaN or infinite values")
        return False
    return True


def _check_time_base(stream: Stream, limits: MotionLimits, out: _Collector) -> None:
    out.run("time_base")
    t = np.asarray(stream.t, dtype=float)
    ideal = np.arange(len(t)) / limits.rate_hz
    err = np.abs(t - ideal)
    if np.any(err > TIME_BASE_TOL):
        i = int(np.argmax(err > TIME_BASE_TOL))
        out.add("time_base", f"sample {i} at t = {t[i]:.6f} s, expected {ideal[i]:.6f} s "
                f"(uniform at {limits.rate_hz:g} Hz from 0)", time=float(t[i]))
    if len(t) > 1 and np.any(np.diff(t) <= 0.0):
        i = int(np.argmax(np.diff(t) <= 0.0))
        out.add("time_base", f"time does not increase after sample {i} (t = {t[i]:.6f} s)",
                time=float(t[i]))
    if abs(stream.duration - t[-1]) > TIME_BASE_TOL:
        out.add("time_base", f"duration {stream.duration:.6f} s is not the last sample time "
                f"{t[-1]:.6f} s")


def _check_rest(stream: Stream, limits: MotionLimits, out: _Collector, rtol: float,
                atol: float) -> None:
    x, h = np.asarray(stream.position), limits.dt
    j = limits.j_max * (1.0 + rtol)
    # from rest, one period moves at most j h^3 / 6
    fd_tol = j * h * h / 6.0 + 2.0 * atol / h
    for name, i, step in (("rest_start", 0, 1), ("rest_end", -1, -1)):
        out.run(name)
        where = "start" if i == 0 else "end"
        for label, values, tol in (("velocity", stream.velocity[i], limits.v_max * rtol),
                                   ("acceleration", stream.acceleration[i],
                                    limits.a_max * rtol)):
            bad = np.abs(values) > tol
            if np.any(bad):
                g, ax = np.unravel_index(np.argmax(np.abs(values) / tol), bad.shape)
                out.add(name, f"gripper {g}: {label} {_AXES[ax]} = {values[g, ax]:.4g} at "
                        f"the {where}, not at rest", gripper=int(g),
                        time=float(stream.t[i]), value=float(values[g, ax]), limit=0.0)
        if len(x) > 1:
            fd = np.abs(x[i + step] - x[i]) / h
            bad = fd > fd_tol
            if np.any(bad):
                g, ax = np.unravel_index(np.argmax(fd / fd_tol), bad.shape)
                out.add(name, f"gripper {g}: moves {fd[g, ax] * h:.4g} m in {_AXES[ax]} in "
                        f"the {where} period, more than from rest", gripper=int(g),
                        time=float(stream.t[i]), value=float(fd[g, ax]),
                        limit=float(fd_tol[ax]))


def _check_finite_differences(x: FloatArray, limits: MotionLimits, out: _Collector,
                              rtol: float, atol: float) -> None:
    h = limits.dt
    g = 1.0 + rtol
    out.limit("velocity", "finite-difference velocity", "m/s", np.diff(x, 1, axis=0) / h,
              limits.v_max * g + 2.0 * atol / h)
    out.limit("acceleration", "finite-difference acceleration", "m/s^2",
              np.diff(x, 2, axis=0) / h**2, limits.a_max * g + 4.0 * atol / h**2,
              sample_offset=1)
    out.limit("jerk", "finite-difference jerk", "m/s^3", np.diff(x, 3, axis=0) / h**3,
              limits.j_max * g + 8.0 * atol / h**3, sample_offset=1)


def _check_reported(stream: Stream, limits: MotionLimits, out: _Collector, rtol: float,
                    atol: float, h: float) -> None:
    x = np.asarray(stream.position)
    v, a = np.asarray(stream.velocity), np.asarray(stream.acceleration)
    g = 1.0 + rtol
    out.limit("velocity_reported", "velocity", "m/s", v, limits.v_max * g)
    out.limit("acceleration_reported", "acceleration", "m/s^2", a, limits.a_max * g)
    if len(x) < 3:
        out.run("velocity_consistency")
        out.run("acceleration_consistency")
        return
    central = (x[2:] - x[:-2]) / (2.0 * h)
    second = (x[2:] - 2.0 * x[1:-1] + x[:-2]) / h**2
    j = limits.j_max * g
    out.limit("velocity_consistency", "reported - finite-difference velocity", "m/s",
              v[1:-1] - central, j * h * h / 6.0 + atol / h + limits.v_max * rtol,
              sample_offset=1)
    out.limit("acceleration_consistency", "reported - finite-difference acceleration",
              "m/s^2", a[1:-1] - second, j * h / 3.0 + 4.0 * atol / h**2
              + limits.a_max * rtol, sample_offset=1)


def _check_waypoints(stream: Stream, w: FloatArray, out: _Collector, tol: float,
                     measured: dict[str, float | FloatArray]) -> None:
    out.run("waypoints")
    idx = np.asarray(stream.waypoint_index)
    wt = np.asarray(stream.waypoint_times, dtype=float)
    M = len(stream.t)
    if np.any((idx < 0) | (idx >= M)) or np.any(np.diff(idx) < 0):
        out.add("waypoints", f"waypoint_index must be non-decreasing sample indices in "
                f"[0, {M - 1}], got {idx.min()}..{idx.max()}")
        return
    lag = np.abs(np.asarray(stream.t)[idx] - wt)
    for k in np.flatnonzero(lag > TIME_BASE_TOL):
        out.add("waypoints", f"waypoint {k}: recorded at t = {wt[k]:.4f} s but its sample "
                f"{idx[k]} is at t = {stream.t[idx[k]]:.4f} s", time=float(wt[k]))
    dist = np.linalg.norm(np.asarray(stream.position)[idx] - w, axis=-1)  # (K, N)
    measured["waypoint_deviation"] = np.max(dist, axis=1)
    for k, g in zip(*np.nonzero(dist > tol), strict=True):
        out.add("waypoints", f"waypoint {k} missed by gripper {g} at t = {wt[k]:.4f} s: "
                f"{dist[k, g]:.4g} m from it, tolerance {tol:.4g} m", gripper=int(g),
                time=float(wt[k]), value=float(dist[k, g]), limit=tol)


def _check_path(stream: Stream, w: FloatArray, out: _Collector, tol: float,
                measured: dict[str, float | FloatArray]) -> None:
    out.run("path")
    x = np.asarray(stream.position)
    idx = np.asarray(stream.waypoint_index)
    if np.any((idx < 0) | (idx >= len(x))) or np.any(np.diff(idx) < 0):
        return  # reported by the waypoint check
    if len(w) > 1:
        samples = np.arange(idx[0], idx[-1] + 1)
        k = np.clip(np.searchsorted(idx, samples, side="right") - 1, 0, len(w) - 2)
        dist = segment_distance(x[samples], w[k], w[k + 1])
        measured["max_path_deviation"] = float(np.max(dist))
        out.distance("path", "off its waypoint segment by", dist, tol, samples)
    _check_end_move(x, w[0], np.arange(0, idx[0] + 1), "approach", tol, out)
    _check_end_move(x, w[-1], np.arange(idx[-1], len(x)), "retract", tol, out)


def _check_end_move(x: FloatArray, wp: FloatArray, samples: NDArray[np.int64], name: str,
                    tol: float, out: _Collector) -> None:
    """Samples before the first (after the last) waypoint: a vertical move above it."""
    out.run(name)
    if len(samples) < 2:
        return
    end = x[samples[0]] if name == "approach" else x[samples[-1]]
    top = wp.copy()
    top[:, 2] = np.maximum(end[:, 2], wp[:, 2])
    dist = segment_distance(x[samples], top[None], wp[None])
    out.distance(name, "off the vertical above its end waypoint by", dist, tol, samples)


def _check_mold(x: FloatArray, surface: MoldLike, out: _Collector, tol: float) -> None:
    out.run("mold")
    M, N, _ = x.shape
    d = np.asarray(surface.vertical_distance(x.reshape(-1, 3)), dtype=float).reshape(M, N)
    out.distance("mold", "below the mold by", -d, tol, np.arange(M))
