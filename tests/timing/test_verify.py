"""The verifier catches each deliberately introduced fault, and passes good streams."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexplan.errors import TrajectoryError
from flexplan.timing import MotionLimits, Stream, parametrize, verify_stream
from flexplan.timing.verify import segment_distance

LIMITS = MotionLimits()


class FlatMold:
    """z = height everywhere."""

    def __init__(self, height: float):
        self.height = height

    def vertical_distance(self, points: np.ndarray) -> np.ndarray:
        return np.atleast_2d(points)[:, 2] - self.height


def _waypoints() -> np.ndarray:
    """Three grippers, five waypoints, one long segment so every limit is reached."""
    base = np.array([[0.0, 0.0, 0.05], [0.1, 0.0, 0.05], [0.0, 0.1, 0.05]])
    steps = np.array([[0, 0, 0], [0.004, 0.001, -0.002], [0.008, 0.003, -0.004],
                      [0.15, 0.01, -0.01], [0.154, 0.012, -0.014]])
    return base[None] + steps[:, None, :] * np.array([1.0, 0.8, 1.2])[None, :, None]


@pytest.fixture(scope="module")
def waypoints() -> np.ndarray:
    return _waypoints()


@pytest.fixture(scope="module", params=["straight", "blended"])
def stream(request: pytest.FixtureRequest, waypoints: np.ndarray) -> Stream:
    return parametrize(waypoints, LIMITS, mode=request.param, approach=0.01, retract=0.01)


def _with(stream: Stream, **arrays: np.ndarray) -> Stream:
    return dataclasses.replace(stream, **arrays)


def _moved(stream: Stream, start: int, delta: np.ndarray, gripper: int = 0) -> Stream:
    """``stream`` with ``delta`` ``(n, 3)`` added to gripper ``gripper`` from sample ``start``."""
    x = stream.position.copy()
    x[start:start + len(delta), gripper] += delta
    return _with(stream, position=x)


def _failed(stream: Stream, waypoints: np.ndarray, **kw: object) -> tuple[str, ...]:
    return verify_stream(stream, waypoints, LIMITS, **kw).failed_checks  # type: ignore[arg-type]


def test_good_streams_pass_every_check(stream: Stream, waypoints: np.ndarray) -> None:
    report = verify_stream(stream, waypoints, LIMITS, surface=FlatMold(0.0))
    assert report.ok, report.messages()
    assert {"velocity", "acceleration", "jerk", "path", "waypoints", "mold", "time_base",
            "rest_start", "rest_end", "velocity_consistency"} <= set(report.checks)
    report.raise_if_failed()


def test_positions_rounded_as_in_the_csv_still_pass(stream: Stream,
                                                     waypoints: np.ndarray) -> None:
    """The finite-difference tolerances cover positions written with 12 decimals [m]."""
    rounded = _with(stream, position=np.round(stream.position, 12),
                    velocity=np.round(stream.velocity, 12),
                    acceleration=np.round(stream.acceleration, 12))
    report = verify_stream(rounded, waypoints, LIMITS)
    assert report.ok, report.messages()


def test_limits_are_actually_reached(stream: Stream) -> None:
    """The fault tests below are meaningful: the good stream runs at its limits."""
    h = LIMITS.dt
    x = stream.position
    assert np.max(np.abs(np.diff(x, 3, axis=0))) / h**3 > 0.99 * LIMITS.j_max.max()
    assert np.max(np.abs(np.diff(x, 2, axis=0))) / h**2 > 0.9 * LIMITS.a_max.max()


def test_catches_a_velocity_spike(stream: Stream, waypoints: np.ndarray) -> None:
    i = stream.n_samples // 2
    jump = np.array([[1.5 * LIMITS.v_max[0] * LIMITS.dt, 0.0, 0.0]])
    broken = _moved(stream, i, np.repeat(jump, stream.n_samples - i, axis=0), gripper=1)
    report = verify_stream(broken, waypoints, LIMITS)
    assert "velocity" in report.failed_checks
    first = next(f for f in report.failures if f.check == "velocity")
    assert first.gripper == 1
    assert first.time == pytest.approx(stream.t[i - 1])
    assert first.value > first.limit  # type: ignore[operator]
    with pytest.raises(TrajectoryError, match="velocity"):
        report.raise_if_failed()


def test_catches_an_acceleration_over_the_limit(waypoints: np.ndarray) -> None:
    """A stream planned for twice the acceleration fails against the real limit."""
    fast = MotionLimits(a_max=2.0 * LIMITS.a_max)
    broken = parametrize(waypoints, fast)
    failed = _failed(broken, waypoints)
    assert "acceleration" in failed and "acceleration_reported" in failed
    assert "jerk" not in failed and "velocity" not in failed


def test_catches_a_jerk_spike_from_a_nanometre_jump(stream: Stream,
                                                    waypoints: np.ndarray) -> None:
    """5 nm is harmless for velocity and acceleration but not in a full-jerk phase."""
    h = LIMITS.dt
    jerk = np.abs(np.diff(stream.position, 3, axis=0)) / h**3
    i, g, ax = np.unravel_index(np.argmax(jerk), jerk.shape)
    sign = np.sign(np.diff(stream.position, 3, axis=0)[i, g, ax])
    delta = np.zeros((stream.n_samples - i - 2, 3))
    delta[:, ax] = -sign * 5e-9  # x_i+2 - x_i+1 enters the third difference with +3
    failed = _failed(_moved(stream, i + 2, delta, gripper=int(g)), waypoints)
    assert "jerk" in failed
    assert "velocity" not in failed and "acceleration" not in failed


def test_catches_a_sample_off_the_polyline(waypoints: np.ndarray) -> None:
    """A smooth 0.1 µm bump sideways: within every limit, off the straight segment."""
    stream = parametrize(waypoints, LIMITS)
    a, b = stream.waypoint_index[2], stream.waypoint_index[3]
    s = np.linspace(0.0, 1.0, b - a + 1)
    delta = np.zeros((len(s), 3))
    delta[:, 2] = 1e-7 * np.sin(np.pi * s) ** 4
    failed = _failed(_moved(stream, a, delta), waypoints)
    assert failed == ("path",)


def test_blended_tolerance_is_the_streams_own(waypoints: np.ndarray) -> None:
    stream = parametrize(waypoints, LIMITS, mode="blended", deviation_tol=2e-4)
    assert verify_stream(stream, waypoints, LIMITS).ok
    assert "path" in _failed(stream, waypoints, deviation_tol=1e-9)


def test_catches_a_waypoint_missed_in_time(stream: Stream, waypoints: np.ndarray) -> None:
    idx = stream.waypoint_index.copy()
    idx[3] += 50  # reached 0.2 s later than recorded
    late = _with(stream, waypoint_index=idx, waypoint_times=stream.t[idx])
    assert "waypoints" in _failed(late, waypoints)
    times = stream.waypoint_times.copy()
    times[2] += LIMITS.dt
    assert "waypoints" in _failed(_with(stream, waypoint_times=times), waypoints)


def test_catches_a_gripper_below_a_flat_mold(stream: Stream, waypoints: np.ndarray) -> None:
    lowest = stream.position[:, 2, 2].min()
    report = verify_stream(stream, waypoints, LIMITS, surface=FlatMold(lowest + 1e-5))
    assert report.failed_checks == ("mold",)
    assert any(f.gripper == 2 for f in report.failures)
    assert verify_stream(stream, waypoints, LIMITS, surface=FlatMold(lowest - 1e-5)).ok


def test_catches_a_non_uniform_time_base(stream: Stream, waypoints: np.ndarray) -> None:
    t = stream.t.copy()
    t[100:] += 0.5 * LIMITS.dt
    assert "time_base" in _failed(_with(stream, t=t), waypoints)
    slower = MotionLimits(rate_hz=200.0)
    assert "time_base" in verify_stream(stream, waypoints, slower).failed_checks
    t = stream.t.copy()
    t[5] = t[4]
    assert "time_base" in _failed(_with(stream, t=t), waypoints)


def _cut(stream: Stream, start: int, stop: int) -> Stream:
    """Samples start..stop of ``stream`` on a fresh time base from 0."""
    M = stop - start
    return _with(stream, t=np.arange(M) / LIMITS.rate_hz,
                 position=stream.position[start:stop], velocity=stream.velocity[start:stop],
                 acceleration=stream.acceleration[start:stop],
                 waypoint_index=np.clip(stream.waypoint_index - start, 0, M - 1),
                 waypoint_times=np.clip(stream.waypoint_index - start, 0, M - 1)
                 / LIMITS.rate_hz, duration=(M - 1) / LIMITS.rate_hz)


def test_catches_a_stream_not_starting_or_ending_at_rest(stream: Stream,
                                                         waypoints: np.ndarray) -> None:
    i = stream.waypoint_index[0] // 2  # in the middle of the approach
    assert "rest_start" in _failed(_cut(stream, i, stream.n_samples), waypoints)
    j = (stream.waypoint_index[-1] + stream.n_samples) // 2
    assert "rest_end" in _failed(_cut(stream, 0, j), waypoints)
    v = stream.velocity.copy()
    v[-1, 0, 0] = 1e-3  # claims to move at the end
    assert "rest_end" in _failed(_with(stream, velocity=v), waypoints)


def test_catches_reported_values_that_disagree_with_the_motion(stream: Stream,
                                                               waypoints: np.ndarray) -> None:
    assert "velocity_consistency" in _failed(
        _with(stream, velocity=stream.velocity * 1.01), waypoints)
    assert "acceleration_consistency" in _failed(
        _with(stream, acceleration=stream.acceleration * 1.05), waypoints)


def test_catches_approach_that_is_not_vertical(waypoints: np.ndarray) -> None:
    stream = parametrize(waypoints, LIMITS, approach=0.02)
    n = stream.waypoint_index[0]
    delta = np.zeros((n, 3))
    delta[:, 0] = 1e-6 * np.sin(0.5 * np.pi * np.arange(n) / n) ** 4  # drifts in x
    assert "approach" in _failed(_moved(stream, 0, delta), waypoints)


def test_shape_mismatch_is_one_failure(stream: Stream, waypoints: np.ndarray) -> None:
    report = verify_stream(stream, waypoints[:, :2], LIMITS)
    assert report.failed_checks == ("shape",)
    nan = stream.position.copy()
    nan[3, 0, 0] = np.nan
    assert _failed(_with(stream, position=nan), waypoints) == ("finite",)


def test_segment_distance_matches_geometry() -> None:
    a = np.array([[0.0, 0.0, 0.0]])
    b = np.array([[1.0, 0.0, 0.0]])
    p = np.array([[[0.5, 2.0, 0.0]], [[-3.0, 4.0, 0.0]], [[2.0, 0.0, 0.0]]])
    np.testing.assert_allclose(segment_distance(p, a, b)[:, 0], [2.0, 5.0, 1.0])
    np.testing.assert_allclose(segment_distance(p, a, a)[:, 0], np.linalg.norm(p[:, 0], axis=1))
