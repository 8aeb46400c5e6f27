"""Path simplification of a zig-zag configuration polyline, and the tolerance contract that
the blended stream keeps against the ORIGINAL waypoints."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from flexplan.timing import MotionLimits, bound_ratio, parametrize, verify_stream
from flexplan.timing.simplify import shortcut_fractions, simplify

LIMITS = MotionLimits()


def zigzag(K: int = 30, N: int = 3, amplitude: float = 1e-4, seed: int = 0,
           step: float = 3e-3) -> np.ndarray:
    """``(K, N, 3)`` [m]: grippers stepping ``step`` [m] along their own straight lines, with
    back-and-forth and sideways jitter of ``amplitude`` between the steps (as the optimizer's
    drape iterations have)."""
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(N, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    base = rng.normal(size=(N, 3)) * 0.05
    along = step * np.arange(K)[:, None, None] * direction[None]
    jitter = amplitude * np.where(np.arange(K) % 2 == 0, 1.0, -1.0)[:, None, None] * (
        direction[None] * rng.uniform(0.5, 1.0, (K, N, 1)) + rng.normal(size=(K, N, 3)) * 0.3)
    jitter[[0, -1]] = 0.0
    return base[None] + along + jitter


def _resample(poly: np.ndarray, step: float) -> np.ndarray:
    """Points ``(n, N, 3)`` along a polyline ``(K, N, 3)``, no gripper moving more than
    ``step`` [m] between two of them."""
    out = [poly[:1]]
    for a, b in itertools.pairwise(poly):
        n = max(1, int(np.ceil(np.max(np.linalg.norm(b - a, axis=1)) / step)))
        s = np.linspace(0.0, 1.0, n + 1)[1:, None, None]
        out.append(a[None] + s * (b - a)[None])
    return np.concatenate(out)


def discrete_frechet(p: np.ndarray, q: np.ndarray) -> float:
    """Discrete Fréchet distance [m] of two point sequences ``(n, N, 3)``, ``(m, N, 3)``
    with the max-over-grippers distance (Eiter and Mannila 1994), written independently of
    ``flexplan.timing.simplify``."""
    d = np.max(np.linalg.norm(p[:, None] - q[None], axis=-1), axis=-1)
    F = np.full(d.shape, np.inf)
    for i in range(len(p)):
        for j in range(len(q)):
            prev = 0.0 if i == j == 0 else min(
                F[i - 1, j] if i else np.inf, F[i, j - 1] if j else np.inf,
                F[i - 1, j - 1] if i and j else np.inf)
            F[i, j] = max(d[i, j], prev)
    return float(F[-1, -1])


def _point_polyline_distance(x: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Per-gripper distance ``(n, N)`` of points ``(n, N, 3)`` from the polyline ``(K, N, 3)``
    (each gripper from its own polyline, order ignored)."""
    a, b = poly[:-1][None], poly[1:][None]  # (1, K-1, N, 3)
    ab = b - a
    s = np.sum((x[:, None] - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-300)
    foot = a + np.clip(s, 0.0, 1.0)[..., None] * ab
    return np.min(np.linalg.norm(x[:, None] - foot, axis=-1), axis=1)


@pytest.mark.parametrize("seed", range(6))
def test_simplified_polyline_is_within_tolerance_both_ways(seed: int) -> None:
    """Every original waypoint is within tol of the new polyline and every point of the new
    polyline within tol of the original (per gripper), and in step: the discrete Fréchet
    distance of densely resampled copies is within tol plus the resampling step."""
    rng = np.random.default_rng(100 + seed)
    w = zigzag(K=10, N=int(rng.integers(1, 4)), amplitude=rng.uniform(2e-5, 2e-4), seed=seed,
               step=6e-4)
    tol = 1e-4
    s = simplify(w.reshape(len(w), -1), tol, w.shape[1])
    q = w[s.kept]
    assert len(s.kept) < len(w)
    assert np.max(_point_polyline_distance(w, q)) <= tol * (1 + 1e-9)
    fine = tol / 20
    assert np.max(_point_polyline_distance(_resample(q, fine), w)) <= tol * (1 + 1e-9)
    step = tol / 4
    assert discrete_frechet(_resample(w, step), _resample(q, step)) <= tol + step
    assert np.max(s.deviation) <= tol


def test_first_last_and_forced_points_are_kept_exactly() -> None:
    w = zigzag(K=20, amplitude=5e-5)
    P = w.reshape(len(w), -1)
    forced = np.zeros(len(w), dtype=bool)
    forced[7] = True
    s = simplify(P, 2e-4, 3, forced=forced)
    assert s.kept[0] == 0 and s.kept[-1] == len(w) - 1 and 7 in s.kept
    assert np.all(s.deviation[s.kept] == 0.0)
    assert simplify(P, 2e-4, 3).kept.tolist() == [0, len(w) - 1]  # a straight line


def test_removes_a_small_zigzag_and_keeps_a_large_reversal() -> None:
    """One gripper, along x: back-and-forth by 0.15 mm is within reach of a 0.1 mm
    tolerance (a reversal costs half its amplitude); by 0.3 mm it is not, although every
    point lies on the chord (a point-to-segment test would wrongly drop it)."""
    x = [0.0, 1e-3, 0.85e-3, 2e-3, 1.85e-3, 3e-3]
    w = np.array([[[v, 0.0, 0.05]] for v in x])
    assert simplify(w.reshape(6, 3), 1e-4, 1).kept.tolist() == [0, 5]
    big = w.copy()
    big[2, 0, 0] = big[4, 0, 0] - 1.1e-3  # 0.7 mm
    big[2, 0, 0] = 0.7e-3
    assert shortcut_fractions(big.reshape(6, 3), 0, 5, 1e-4, 1) is None
    assert len(simplify(big.reshape(6, 3), 1e-4, 1).kept) > 2


def test_blended_stream_of_a_zigzag_is_faster_and_verified_on_the_original() -> None:
    w = zigzag(K=30, amplitude=4e-5, step=5e-4)  # reverses at every waypoint
    raw = parametrize(w, LIMITS, mode="blended", simplify_path=False)
    fast = parametrize(w, LIMITS, mode="blended")
    assert fast.simplify_tol > 0.0 and np.sum(fast.path_waypoints) < len(w)
    assert fast.drape_duration < 0.25 * raw.drape_duration  # measured 0.63 s vs 3.27 s
    assert bound_ratio(fast, w, tol=2e-4) <= 1.5
    report = verify_stream(fast, w, LIMITS, deviation_tol=2e-4)
    assert report.ok, report.messages()
    assert report.max_path_deviation <= 2e-4
    assert report.exact_waypoints[0] == 0 and report.exact_waypoints[-1] == len(w) - 1
    np.testing.assert_array_equal(fast.position[-1], w[-1])  # the targets, exactly
    np.testing.assert_array_equal(fast.position[0], w[0])
    assert np.all(np.diff(fast.waypoint_index) >= 0)


def test_straight_mode_is_not_simplified() -> None:
    w = zigzag(K=12, amplitude=8e-5)
    s = parametrize(w, LIMITS)
    assert s.simplify_tol == 0.0 and np.all(s.path_waypoints)
    np.testing.assert_array_equal(s.position[s.waypoint_index], w)


def test_verifier_catches_a_stream_off_the_original_polyline() -> None:
    """A stream simplified within 1 mm passes its own tolerance but not 0.2 mm against the
    original waypoints."""
    w = zigzag(K=30, amplitude=2e-4, step=5e-4)
    loose = parametrize(w, LIMITS, mode="blended", deviation_tol=1e-3)
    assert loose.simplify_tol > 0.0
    assert verify_stream(loose, w, LIMITS).ok
    failed = verify_stream(loose, w, LIMITS, deviation_tol=2e-4).failed_checks
    assert "path" in failed or "waypoints" in failed


def test_simplified_corners_stay_above_the_mold() -> None:
    """A gripper passing over a ridge 20 µm above it: a 0.1 mm shortcut of its arc would
    cut into the ridge, so such shortcuts are not taken."""
    class Ridge:
        def vertical_distance(self, p: np.ndarray) -> np.ndarray:
            p = np.atleast_2d(p)
            return p[:, 2] - (-1e-3 * (p[:, 0] / 0.02) ** 2 - 2e-5)

    u = np.linspace(-1.0, 1.0, 21)
    w = np.column_stack([0.02 * u, np.zeros_like(u), -1e-3 * u**2])[:, None, :]
    free = simplify(w.reshape(21, 3), 1e-4, 1)
    aware = simplify(w.reshape(21, 3), 1e-4, 1, surface=Ridge())
    assert len(aware.kept) > len(free.kept)
    s = parametrize(w, LIMITS, mode="blended", surface=Ridge())
    assert verify_stream(s, w, LIMITS, surface=Ridge()).ok
