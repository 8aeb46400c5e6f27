"""``solve_length`` warm starts on branch 1 skip the branch test (``_branch1_untested``)
without changing the answer: H, iterations, branch and shape equal, bit for bit, those
of the tested search, for compressed, pinned and mixed-regime batches (the 2D kit's
spans) and for batches with a cable on branch 2, which fall back to the tested search."""

from __future__ import annotations

import numpy as np
import pytest

from flexplan.cable import beam


def _cables(seed: int, n: int):
    """Random slack cables [m, N/m, N m^2], fabric 1..15 % longer than the chord."""
    rng = np.random.default_rng(seed)
    span = rng.uniform(0.02, 0.12, n)
    rise = rng.uniform(-0.04, 0.04, n)
    q = rng.uniform(0.05, 0.5, n)
    EI = rng.uniform(2e-4, 5e-3, n)
    fabric = np.hypot(span, rise) * rng.uniform(1.01, 1.15, n)
    s0, s1 = rng.uniform(-0.6, 0.6, n), rng.uniform(-0.6, 0.6, n)
    f0, f1 = rng.random(n) < 0.3, rng.random(n) < 0.3
    return span, rise, q, EI, fabric, s0, s1, f0, f1


def _tested(monkeypatch, *args, H_guess):
    with monkeypatch.context() as m:
        m.setattr(beam, "_branch1_untested", lambda *a, **k: None)
        return beam.solve_length(*args, H_guess=H_guess)


@pytest.mark.parametrize("seed", range(40))
def test_untested_branch1_equals_tested_search(monkeypatch, seed):
    n = 1 + seed % 4
    args = _cables(seed, n)
    cold = beam.solve_length(*args)
    rng = np.random.default_rng(1000 + seed)
    # warm starts a little off the solution (the plan's case) and far off
    for scale in (1e-3, 0.3):
        pole = beam.singular_loads(args[0], args[3], args[7], args[8])[:, 0]
        guess = cold.H + scale * rng.standard_normal(n) * (np.abs(cold.H) + np.abs(pole))
        new = beam.solve_length(*args, H_guess=guess)
        old = _tested(monkeypatch, *args, H_guess=guess)
        np.testing.assert_array_equal(new.H, old.H)
        np.testing.assert_array_equal(new.ok, old.ok)
        np.testing.assert_array_equal(new.iterations, old.iterations)
        np.testing.assert_array_equal(new.branch, old.branch)
        np.testing.assert_array_equal(new.shape.length(), old.shape.length())
        np.testing.assert_array_equal(new.shape.end_moments(), old.shape.end_moments())


def test_cases_covered(monkeypatch):
    """The seeds above include compressed and stretched cables (H < 0 < H), and the warm
    starts near the solution skip the branch test: by the untested path, or (answers out
    of tension, since session 32) by the warm path's own Newton run, whose steps are the
    untested path's (``_newton_branch1_compiled``'s ``out_of_tension``)."""
    H, hits = [], 0
    original, warm = beam._branch1_untested, beam._solve_length_warm

    def counting(*a, **k):
        nonlocal hits
        out = original(*a, **k)
        hits += out is not None
        return out

    def counting_warm(*a, **k):
        nonlocal hits
        out = warm(*a, **k)
        hits += out is not None and out.shape._fit is None  # out of tension
        return out

    monkeypatch.setattr(beam, "_branch1_untested", counting)
    monkeypatch.setattr(beam, "_solve_length_warm", counting_warm)
    for seed in range(40):
        args = _cables(seed, 1 + seed % 4)
        sol = beam.solve_length(*args)
        H.extend(sol.H)
        beam.solve_length(*args, H_guess=sol.H * (1.0 + 1e-4))
    assert min(H) < 0.0 < max(H)
    assert hits >= 20


@pytest.mark.parametrize("seed", range(6))
def test_end_values_equal_dz_bitwise(seed):
    """General-path end values (one basis evaluation for z' and z'') equal
    ``dz(ends, 1)`` and ``dz(ends, 2)`` bit for bit, real and complex-step shapes, single
    and mixed regimes."""
    rng = np.random.default_rng(seed)
    for _ in range(40):
        n = int(rng.integers(1, 7))
        span, EI = rng.uniform(0.02, 0.3, n), rng.uniform(1e-4, 1e-2, n)
        x = rng.choice([-30.0, -3.0, -0.5, 0.0, 0.3, 3.0, 30.0], n) * rng.uniform(0.5, 1.5, n)
        H = x * EI / (0.25 * span**2)
        rise, q = rng.uniform(-0.1, 0.1, n), rng.uniform(0.0, 2.0, n)
        s0, s1 = rng.uniform(-0.8, 0.8, n), rng.uniform(-0.8, 0.8, n)
        f0, f1 = rng.random(n) < 0.4, rng.random(n) < 0.4
        for h in (H, H + 1j * 1e-20 * (np.abs(H) + 1.0)):
            sh = beam._solve(span, rise, q, EI, h, s0, s1, f0, f1)
            if sh._fit is not None:
                continue  # all-tension shapes have closed-form end values of their own
            ends = sh.span[:, None] * np.array([0.0, 1.0])
            ref = np.array([sh.dz(ends, 1).T, sh.dz(ends, 2).T])
            np.testing.assert_array_equal(sh._end_values, ref)
