"""Time parametrization: geometry, synchronization, limits, seeded random polylines."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from flexplan.constants import STRAIGHT_PATH_TOL
from flexplan.errors import InputError
from flexplan.timing import (
    MotionLimits,
    bound_ratio,
    duration_lower_bound,
    parametrize,
    polyline_traversal_time,
    verify_stream,
)
from flexplan.timing.bounds import axis_bound, path_bound, swing_extremes

_impl = importlib.import_module("flexplan.timing.parametrize")
LIMITS = MotionLimits()


def drape_like(K: int = 40, N: int = 6, step: float = 4.5e-3, kink: bool = False,
               seed: int = 0, jitter: float = 0.0) -> np.ndarray:
    """A smooth drape-like polyline ``(K, N, 3)`` [m]: grippers on a 2 x 3 grid sweep down
    and out along arcs, each by its own amount, the largest step of any gripper ``step``;
    ``kink`` adds a phase change (descent, then sideways) two thirds of the way."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 1.0, K)[:, None]
    gx, gy = np.arange(N) % 3, np.arange(N) // 3
    base = np.column_stack([0.1 * gx, 0.1 * gy, np.full(N, 0.08)])
    reach = 0.5 + 0.5 * (gx + gy)[None, :] / 3.0
    motion = np.stack([0.10 * reach * (u + 0.15 * np.sin(np.pi * u)),
                       0.03 * (gy[None, :] - 0.5) * u,
                       -0.06 * reach * np.sin(0.5 * np.pi * u)], axis=-1)
    if kink:
        late = np.clip((u - 2 / 3) * 3, 0, None)[..., None]
        motion = motion + late * np.array([0.0, 0.04, 0.03])
    scale = step / np.max(np.linalg.norm(np.diff(motion, axis=0), axis=-1))
    return base[None] + scale * motion + rng.normal(scale=jitter, size=motion.shape)


def _segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    s = np.clip(np.sum((x - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-300), 0, 1)
    return np.linalg.norm(x - a - s[..., None] * ab, axis=-1)


# -- limits --------------------------------------------------------------------------------


def test_limits_defaults_and_validation() -> None:
    lim = MotionLimits()
    assert lim.v_max.shape == (3,) and lim.rate_hz == 250.0 and lim.dt == 0.004
    assert MotionLimits(v_max=0.1).v_max.tolist() == [0.1, 0.1, 0.1]
    assert MotionLimits(**{k: v for k, v in lim.to_dict().items()}) == lim
    for field, bad in [("v_max", [0.1, 0.0, 0.1]), ("a_max", -1.0), ("j_max", [1.0, 2.0]),
                       ("rate_hz", float("nan")), ("v_max", [0.1, np.inf, 0.1])]:
        with pytest.raises(InputError, match=f"limits.{field}"):
            MotionLimits(**{field: bad})


# -- straight mode -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def drape() -> np.ndarray:
    return drape_like()


def test_straight_segments_are_straight_and_synchronized(drape: np.ndarray) -> None:
    s = parametrize(drape, LIMITS)
    idx = s.waypoint_index
    np.testing.assert_array_equal(s.position[idx], drape)  # every gripper, same sample
    assert np.all(s.velocity[idx] == 0.0) and np.all(s.acceleration[idx] == 0.0)
    np.testing.assert_allclose(s.waypoint_times, idx / LIMITS.rate_hz, rtol=0, atol=1e-12)
    for k in range(len(drape) - 1):
        x = s.position[idx[k]:idx[k + 1] + 1]
        assert np.max(_segment_distance(x, drape[k], drape[k + 1])) <= 1e-9
    assert verify_stream(s, drape, LIMITS).ok


def test_straight_mode_runs_at_the_limits(drape: np.ndarray) -> None:
    s = parametrize(drape[:3], LIMITS)
    h = LIMITS.dt
    jerk = np.abs(np.diff(s.position, 3, axis=0)) / h**3
    assert jerk.max() <= LIMITS.j_max[0] and jerk.max() > 0.999 * LIMITS.j_max[0]


def test_stream_is_on_the_controller_grid(drape: np.ndarray) -> None:
    lim = MotionLimits(rate_hz=1000.0)
    for mode in ("straight", "blended"):
        s = parametrize(drape, lim, mode=mode, approach=0.01)
        np.testing.assert_array_equal(s.t, np.arange(s.n_samples) / 1000.0)
        assert s.duration == s.t[-1]
        assert np.all(s.velocity[[0, -1]] == 0.0) and np.all(s.acceleration[[0, -1]] == 0.0)
        assert not s.position.flags.writeable


def test_reported_derivatives_match_finite_differences(drape: np.ndarray) -> None:
    """The analytic velocity and acceleration against central differences, within the
    truncation bounds j h^2 / 6 and j h / 3 of a jerk-limited motion."""
    h, j = LIMITS.dt, LIMITS.j_max[0]
    for mode in ("straight", "blended"):
        s = parametrize(drape, LIMITS, mode=mode)
        x = s.position
        central = (x[2:] - x[:-2]) / (2 * h)
        second = (x[2:] - 2 * x[1:-1] + x[:-2]) / h**2
        assert np.max(np.abs(s.velocity[1:-1] - central)) <= j * h * h / 6 + 1e-9
        assert np.max(np.abs(s.acceleration[1:-1] - second)) <= j * h / 3 + 1e-6


def test_blend_profile_derivatives() -> None:
    """Phi, phi, phi' of a corner blend against finite differences; Phi(T) = T / 2."""
    dw = np.array([0.02, -0.01, 0.0, 0.004, 0.0, 0.03])
    b = _impl._blend(dw, np.full(6, 1 / 0.25), np.full(6, 1 / 2.5), 0.004)
    tau = np.linspace(0.0, b.T, 2001)
    Phi, phi, dphi = b.evaluate(tau)
    d = tau[1] - tau[0]
    np.testing.assert_allclose(np.gradient(Phi, d), phi, atol=1e-6)
    np.testing.assert_allclose(np.gradient(phi, d)[1:-1], dphi[1:-1], atol=b.J * d)
    assert Phi[-1] == pytest.approx(b.T / 2, abs=1e-15) and phi[-1] == pytest.approx(1.0)
    assert Phi[1000] == pytest.approx(b.phi_half, rel=1e-12)
    assert np.max(np.abs(dphi)) * np.max(np.abs(dw) / 0.25) <= 1.0 + 1e-12


# -- blended mode --------------------------------------------------------------------------


def test_blended_passes_waypoints_within_tolerance(drape: np.ndarray) -> None:
    tol = 2e-4
    s = parametrize(drape, LIMITS, mode="blended", deviation_tol=tol)
    miss = np.linalg.norm(s.position[s.waypoint_index] - drape, axis=-1)
    assert miss.max() <= tol and miss[[0, -1]].max() == 0.0
    assert np.max(np.abs(s.velocity[s.waypoint_index[1:-1]])) > 0.0  # passed at speed
    for k in range(len(drape) - 1):
        a, b = s.waypoint_index[k], s.waypoint_index[k + 1]
        assert np.max(_segment_distance(s.position[a:b + 1], drape[k], drape[k + 1])) <= tol
    assert verify_stream(s, drape, LIMITS).ok


@pytest.mark.parametrize("kink", [False, True])
def test_blended_is_within_1_5_of_the_lower_bound(kink: bool) -> None:
    """Goal of issue 5 on drape-like polylines (40 waypoints of 4.5 mm, 6 grippers, 5 µm
    jitter); measured 1.34 smooth, 1.45 with the kink (1.40 / 1.50 against the bound
    without jerk)."""
    w = drape_like(kink=kink, jitter=5e-6)
    straight = parametrize(w, LIMITS)
    blended = parametrize(w, LIMITS, mode="blended")
    assert bound_ratio(blended, w, tol=2e-4) <= 1.5
    assert bound_ratio(blended, w) <= bound_ratio(blended, w, jerk=False) <= 1.55
    assert blended.drape_duration < 0.4 * straight.drape_duration


def test_blended_runs_through_collinear_waypoints() -> None:
    """The linear strategy's 1 mm steps: collinear runs are one segment each, their
    waypoints passed at speed at the nearest sample (within the tolerance)."""
    a, b, c = np.zeros((3, 3)), np.full((3, 3), 0.03), np.array([[0.06, 0.0, 0.03]] * 3)
    b[:, 2] = 0.0
    c = c + np.arange(3)[:, None] * 0.01
    run1 = a[None] + np.linspace(0, 1, 31)[:, None, None] * (b - a)[None]
    run2 = b[None] + np.linspace(0, 1, 31)[1:, None, None] * (c - b)[None]
    w = np.concatenate([run1, run2])
    s = parametrize(w, LIMITS, mode="blended")
    assert verify_stream(s, w, LIMITS).ok
    assert s.stats.n_segments == 2
    assert np.all(np.diff(s.waypoint_index) >= 0)
    assert np.linalg.norm(s.position[s.waypoint_index] - w, axis=-1).max() <= 2e-4
    assert bound_ratio(s, w) < 1.5  # it stops at the 90-degree corner; the bound does not
    assert s.drape_duration < 0.2 * parametrize(w, LIMITS).drape_duration


def test_tighter_tolerance_is_slower_but_kept(drape: np.ndarray) -> None:
    w = drape_like(kink=True, jitter=5e-6)
    loose = parametrize(w, LIMITS, mode="blended", deviation_tol=1e-3)
    tight = parametrize(w, LIMITS, mode="blended", deviation_tol=1e-6)
    assert tight.duration >= loose.duration
    assert verify_stream(tight, w, LIMITS).ok and verify_stream(loose, w, LIMITS).ok


class Dome:
    """z = -(x^2 + y^2) / (2 R): a convex mold (a rounded ridge for small R)."""

    def __init__(self, R: float):
        self.R = R

    def vertical_distance(self, p: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(p)
        return p[:, 2] + (p[:, 0] ** 2 + p[:, 1] ** 2) / (2 * self.R)


def test_blended_corners_stay_above_the_mold() -> None:
    """An inverted V 5 µm above a ridge of 5 mm radius: the polyline clears the mold (by
    1 µm at its closest), a corner cut at speed would not."""
    ridge = Dome(0.005)
    x = np.linspace(-0.02, 0.02, 5)
    w = np.column_stack([x, np.zeros_like(x), 5e-6 - 0.04 * np.abs(x)])[:, None, :]
    assert verify_stream(parametrize(w, LIMITS), w, LIMITS, surface=ridge).ok
    free = parametrize(w, LIMITS, mode="blended")
    assert "mold" in verify_stream(free, w, LIMITS, surface=ridge).failed_checks
    aware = parametrize(w, LIMITS, mode="blended", surface=ridge)
    assert verify_stream(aware, w, LIMITS, surface=ridge).ok
    assert aware.duration > free.duration


# -- special inputs ------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["straight", "blended"])
def test_duplicate_waypoints_share_their_time(mode: str) -> None:
    w = drape_like(K=8, N=3)
    w = np.concatenate([w[:3], w[2:3], w[2:3], w[3:], w[-1:]])
    s = parametrize(w, LIMITS, mode=mode)
    assert s.waypoint_index[2] == s.waypoint_index[3] == s.waypoint_index[4]
    assert s.waypoint_index[-1] == s.waypoint_index[-2] == s.n_samples - 1
    assert verify_stream(s, w, LIMITS).ok


@pytest.mark.parametrize("mode", ["straight", "blended"])
def test_motionless_and_single_waypoints(mode: str) -> None:
    one = np.zeros((1, 2, 3))
    s = parametrize(one, LIMITS, mode=mode)
    assert s.n_samples == 1 and s.duration == 0.0 and s.waypoint_index.tolist() == [0]
    same = np.zeros((4, 2, 3))
    s = parametrize(same, LIMITS, mode=mode)
    assert s.n_samples == 1 and s.waypoint_index.tolist() == [0, 0, 0, 0]
    assert verify_stream(s, same, LIMITS).ok


@pytest.mark.parametrize("mode", ["straight", "blended"])
def test_approach_and_retract_are_vertical(mode: str) -> None:
    w = drape_like(K=10, N=4)
    s = parametrize(w, LIMITS, mode=mode, approach=0.03, retract=0.02)
    np.testing.assert_allclose(s.position[0], w[0] + [0, 0, 0.03], atol=1e-15)
    np.testing.assert_allclose(s.position[-1], w[-1] + [0, 0, 0.02], atol=1e-15)
    i0, i1 = s.waypoint_index[0], s.waypoint_index[-1]
    assert i0 > 0 and i1 < s.n_samples - 1
    np.testing.assert_allclose(s.position[:i0 + 1, :, :2], np.broadcast_to(
        w[0, :, :2], (i0 + 1, 4, 2)), atol=1e-15)
    np.testing.assert_allclose(s.position[i1:, :, :2], np.broadcast_to(
        w[-1, :, :2], (s.n_samples - i1, 4, 2)), atol=1e-15)
    assert s.drape_duration == pytest.approx(s.t[i1] - s.t[i0])
    assert verify_stream(s, w, LIMITS).ok


def test_input_errors() -> None:
    w = drape_like(K=4, N=2)
    with pytest.raises(InputError, match="waypoints"):
        parametrize(w[..., :2], LIMITS)
    bad = w.copy()
    bad[2, 1, 0] = np.nan
    with pytest.raises(InputError, match="waypoint 2"):
        parametrize(bad, LIMITS)
    with pytest.raises(InputError, match="mode"):
        parametrize(w, LIMITS, mode="fast")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="deviation_tol"):
        parametrize(w, LIMITS, mode="blended", deviation_tol=0.0)
    with pytest.raises(InputError, match="approach"):
        parametrize(w, LIMITS, approach=-0.01)


# -- lower bound ---------------------------------------------------------------------------


def test_lower_bound_of_one_move_is_the_rest_to_rest_time() -> None:
    """One gripper, one axis: D / v + v / a (long move) and 2 sqrt(D / a) (short move)."""
    lim = MotionLimits(v_max=[0.05, 1.0, 1.0], a_max=[0.25, 1.0, 1.0])
    for D, expected in [(0.1, 0.1 / 0.05 + 0.05 / 0.25), (0.004, 2 * np.sqrt(0.004 / 0.25))]:
        w = np.array([[[0.0, 0.0, 0.0]], [[D, 0.0, 0.0]]])
        assert duration_lower_bound(w, lim) == pytest.approx(expected, rel=1e-12)


def test_lower_bound_counts_reversals() -> None:
    """Out and back: two rest-to-rest moves, more than the path bound alone."""
    w = np.array([[[0.0, 0, 0]], [[0.05, 0, 0]], [[0.0, 0, 0]]])
    P, v, a = w.reshape(3, 3), np.full(3, 0.05), np.full(3, 0.25)
    assert swing_extremes(P[:, 0], 0.0).tolist() == [0.0, 0.05, 0.0]
    assert axis_bound(P, v, a) == pytest.approx(2 * (0.05 / 0.05 + 0.05 / 0.25))
    assert axis_bound(P, v, a) > path_bound(P, v, a)
    assert swing_extremes(np.array([0.0, 1e-5, 0.0, 1.0]), 1e-4).tolist() == [0.0, 1.0]


def test_polyline_traversal_of_one_move_and_of_a_corner() -> None:
    """Closed forms: one diagonal move is limited by its tightest axis (segment fraction s
    with v_s = min v_i / |d_i|, a_s = min a_i / |d_i|); collinear waypoints on it change
    nothing; a 90-degree corner is passed at rest, so an L is the sum of its two legs."""
    lim = MotionLimits(v_max=[0.05, 0.1, 1.0], a_max=[0.25, 0.1, 1.0])
    d = np.array([0.1, 0.02, 0.0])
    v_s, a_s = min(0.05 / 0.1, 0.1 / 0.02), min(0.25 / 0.1, 0.1 / 0.02)
    one = 1.0 / v_s + v_s / a_s  # long enough to cruise: v_s^2 / a_s < 1
    w = np.array([[[0.0, 0.0, 0.0]], [d]])
    assert polyline_traversal_time(w, lim) == pytest.approx(one, rel=1e-12)
    run = np.linspace(0.0, 1.0, 11)[:, None, None] * d[None, None, :]
    run = np.concatenate([run[:4], run[3:4], run[4:]])  # a repeated waypoint too
    assert polyline_traversal_time(run, lim) == pytest.approx(one, rel=1e-12)
    up = np.array([[[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.004]]])  # short: 2 sqrt(D / a)
    assert polyline_traversal_time(up, lim) == pytest.approx(2 * np.sqrt(0.004), rel=1e-12)
    ell = np.array([[[0.0, 0.0, 0.0]], [d], [d + np.array([0.0, 0.0, 0.004])]])
    assert polyline_traversal_time(ell, lim) == pytest.approx(one + 2 * np.sqrt(0.004),
                                                              rel=1e-12)
    with pytest.raises(InputError, match="waypoints"):
        polyline_traversal_time(np.zeros((3, 2)), lim)


# -- seeded random polylines ---------------------------------------------------------------


def _random_case(rng: np.random.Generator) -> dict:
    N, K = int(rng.integers(1, 7)), int(rng.integers(1, 14))
    kind = int(rng.integers(0, 4))
    if kind == 0:  # random walk: sharp corners, reversals
        steps = rng.normal(size=(K, N, 3)) * rng.uniform(1e-4, 2e-2)
    elif kind == 1:  # smooth arcs
        u = np.linspace(0, 1, K)[:, None, None]
        path = rng.normal(size=(1, N, 3)) * 0.05 * u + rng.normal(size=(1, N, 3)) * 0.01 * \
            np.sin(3 * u)
        steps = np.diff(np.concatenate([np.zeros((1, N, 3)), path]), axis=0)
    elif kind == 2:  # duplicates and tiny steps
        steps = rng.normal(size=(K, N, 3)) * 5e-3
        mask = rng.random(K) < 0.3
        steps[mask] *= rng.choice([0.0, 1e-13, 1e-10, 1e-7], size=mask.sum())[:, None, None]
    else:  # collinear runs of equal steps, as the linear strategy makes them
        runs = rng.normal(size=(int(rng.integers(1, 4)), 1, N, 3)) * 2e-3
        steps = np.concatenate([np.repeat(r, int(rng.integers(1, 8)), axis=0) for r in runs])
    w = np.cumsum(steps, axis=0) + rng.normal(size=(1, N, 3)) * 0.1
    lim = MotionLimits(v_max=rng.uniform(0.01, 0.3, 3), a_max=rng.uniform(0.05, 2.0, 3),
                       j_max=rng.uniform(0.5, 40.0, 3),
                       rate_hz=float(rng.choice([100, 250, 500, 1000])))
    return {"w": w, "lim": lim, "mode": str(rng.choice(["straight", "blended"])),
            "tol": float(rng.choice([1e-5, 2e-4, 1e-3])),
            "approach": float(rng.choice([0, 0, 0.01, 0.05])) or None,
            "retract": float(rng.choice([0, 0, 0.02])) or None}


def _check_random(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    for i in range(n):
        c = _random_case(rng)
        s = parametrize(c["w"], c["lim"], mode=c["mode"], deviation_tol=c["tol"],
                        approach=c["approach"], retract=c["retract"])
        report = verify_stream(s, c["w"], c["lim"])
        assert report.ok, (i, c["mode"], c["w"].shape, report.messages()[:3])
        tol = c["tol"] if c["mode"] == "blended" else STRAIGHT_PATH_TOL
        bound = duration_lower_bound(c["w"], c["lim"], tol=tol)
        assert s.drape_duration >= bound * (1 - 1e-9), (i, s.drape_duration, bound)
        # the exact traversal passes every waypoint within 1e-9 m (it merges runs collinear
        # to that tolerance), so the bound for that tolerance holds for it; a straight
        # stream is an exact traversal with a jerk limit on top: never faster
        exact = polyline_traversal_time(c["w"], c["lim"])
        near = duration_lower_bound(c["w"], c["lim"], tol=STRAIGHT_PATH_TOL, jerk=False)
        assert exact >= near * (1 - 1e-9), (i, exact, near)
        if c["mode"] == "straight":
            assert s.drape_duration >= exact * (1 - 1e-9), (i, s.drape_duration, exact)


def test_random_polylines_verify() -> None:
    """400 seeded random polylines (N 1..6, K 1..21, both modes, random limits and
    rates, duplicates, tiny steps, reversals, collinear runs): every stream passes
    ``verify_stream`` and lasts at least the lower bound."""
    _check_random(seed=20240605, n=400)


@pytest.mark.deep
def test_random_polylines_verify_many() -> None:
    _check_random(seed=7, n=5000)
