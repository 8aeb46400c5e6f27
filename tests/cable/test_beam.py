"""Tests of the planar cable of Eq. (1) (``flexplan.cable.beam``).

Paper: Krogh, Sherwood & Jakobsen (2019), Sec. 3.1 (Eq. 1), Sec. 3.5 (Eq. 2, Table 1,
Fig. 12, Fig. 13). Material of Sec. 3.4: EI = 9e-5 N m^2, mg = 12.26 N/m.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from flexplan.cable import (
    critical_load,
    singular_loads,
    solve_length,
    solve_length_single,
    solve_shape,
)
from flexplan.constants import TAUT_H
from flexplan.errors import CableError, InputError

EI = 9e-5  # [N m^2], paper Sec. 3.4
MG = 12.26  # [N/m], paper Sec. 3.4
SPAN = 0.1  # [m], Fig. 13

END_TYPES = [(False, False), (True, True), (True, False), (False, True)]  # (free0, free1)


def _shape(H, free=(False, False), span=SPAN, rise=0.02, q=MG, s0=0.3, s1=-0.2):
    return solve_shape(span, rise, q, EI, H, s0, s1, free[0], free[1])


def _k(H, span=SPAN):
    return np.sqrt(np.abs(np.asarray(H, float)) / EI) * span


def _h_of_kl(kl, span=SPAN):
    return EI * (np.asarray(kl, float) / span) ** 2


# H covering compression (both branches), |H| from 1e-12 to 1e-3 N around zero (series
# basis), the regime switch at |k L| = 2, and stiff tension up to kL = 1e4.
H_ALL = np.array([
    -1.0, -0.5, -0.2, -_h_of_kl(2.0) * 1.000001, -_h_of_kl(2.0) * 0.999999, -1e-3, -1e-6,
    -1e-12, 0.0, 1e-12, 1e-6, 1e-3, _h_of_kl(2.0) * 0.999999, _h_of_kl(2.0) * 1.000001,
    0.5, 50.0, _h_of_kl(1e3), _h_of_kl(1e4),
])


# ------------------------------------------------------------------- Eq. (1) itself


@pytest.mark.parametrize("free", END_TYPES)
def test_closed_form_satisfies_eq1_and_end_conditions(free):
    """Eq. (1) (paper Sec. 3.1) and both end conditions hold to round-off in every regime:
    compression, |H| = 1e-12 .. 1e-3 N, tension with kL = 1e3 and 1e4."""
    s0, s1, rise = 0.3, -0.2, 0.02
    shape = _shape(H_ALL, free, rise=rise, s0=s0, s1=s1)
    t = np.concatenate([np.linspace(0.0, 1.0, 201), np.geomspace(1e-7, 1e-2, 30)])
    t = SPAN * np.concatenate([t, 1.0 - t])
    H = H_ALL[:, None]
    scale = np.abs(H * shape.dz(t, 2)) + EI * np.abs(shape.dz(t, 4)) + MG
    assert np.max(np.abs(shape.residual(t)) / scale) < 1e-13

    z_ends = shape.z(np.array([0.0, SPAN]))

    assert np.allclose(z_ends, [0.0, rise], rtol=0, atol=1e-15)
    slopes, moments = shape.end_slopes(), shape.end_moments()
    for end, (is_free, s) in enumerate(zip(free, (s0, s1), strict=True)):
        if is_free:
            curvature_scale = MG * SPAN**2 / EI + np.abs(H_ALL) / EI * SPAN
            assert np.all(np.abs(moments[:, end] / EI) <= 1e-13 * curvature_scale)
        else:
            assert np.allclose(slopes[:, end], s, rtol=0, atol=1e-14)


def _fd_derivatives(shape, x, h):
    """Second and fourth derivatives by 4th-order central differences of z alone."""
    z = np.stack([shape.z(x + i * h) for i in range(-3, 4)], axis=-1)
    c2 = np.array([1 / 90, -3 / 20, 3 / 2, -49 / 18, 3 / 2, -3 / 20, 1 / 90])
    c4 = np.array([-1 / 6, 2.0, -13 / 2, 28 / 3, -13 / 2, 2.0, -1 / 6])
    return z @ c2 / h**2, z @ c4 / h**4


def test_eq1_by_finite_differences_of_z():
    """Eq. (1) checked independently of the analytic derivatives: z'' and z'''' from
    finite differences of z (step L/100, in the boundary layers 0.05/k), inside the layers
    and outside, for compression, H near 0 and tension up to kL = 1e3 (paper Sec. 3.1)."""
    H = np.array([-0.5, -0.2, -1e-3, -1e-12, 0.0, 1e-12, 1e-3, 0.5, 50.0, _h_of_kl(1e3)])
    shape = _shape(H)
    k = np.sqrt(np.abs(H) / EI)
    h_layer = np.minimum(SPAN / 100, 0.05 / np.maximum(k, 1e-30))[:, None]
    x = np.concatenate([
        SPAN * np.broadcast_to([0.2, 0.5, 0.8], (H.size, 3)),
        4 * h_layer * np.array([1.0, 2.0, 5.0]),  # in the left boundary layer
        SPAN - 4 * h_layer * np.array([1.0, 2.0, 5.0]),  # in the right one
    ], axis=1)
    h = np.concatenate([np.full((H.size, 3), SPAN / 100), np.repeat(h_layer, 6, axis=1)], 1)
    z2, z4 = _fd_derivatives(shape, x, h)
    res = H[:, None] * z2 - EI * z4 - MG
    scale = np.abs(H[:, None] * z2) + np.abs(EI * z4) + MG
    # truncation (k h)^4 ~ 6e-6, rounding eps |z| / h^4 relative to |z''''| ~ 1e-7
    assert np.max(np.abs(res) / scale) < 1e-4
    assert np.allclose(z2, shape.dz(x, 2), rtol=1e-4, atol=1e-6 * MG / EI * SPAN**2)


def test_beam_under_self_weight_at_h_zero():
    """H = 0: the beam under its own weight (clamped-clamped and pinned-pinned)."""
    x = np.linspace(0.0, SPAN, 11)
    c = solve_shape(SPAN, 0.0, MG, EI, 0.0, 0.0, 0.0, False, False)
    assert np.allclose(c.z(x)[0], -MG / (24 * EI) * x**2 * (SPAN - x) ** 2, rtol=1e-14,
                       atol=1e-18)
    p = solve_shape(SPAN, 0.0, MG, EI, 0.0, 0.0, 0.0, True, True)
    exact = -MG / (24 * EI) * x * (SPAN**3 - 2 * SPAN * x**2 + x**3)
    assert np.allclose(p.z(x)[0], exact, rtol=1e-14, atol=1e-16)


@pytest.mark.parametrize("free", END_TYPES)
def test_continuity_through_h_zero_and_regime_switches(free):
    """The shape is continuous (indeed smooth) in H: near H = 0 (|H| = 1e-12 .. 1e-3 N)
    it departs from the H = 0 beam linearly, and the two sides of each regime switch
    (|k L| = 2, tension and compression) agree to round-off."""
    t = np.linspace(0.0, SPAN, 41)
    zero = _shape(0.0, free).z(t)
    for h in (1e-12, 1e-9, 1e-6, 1e-3):
        for sgn in (1.0, -1.0):
            dz = _shape(sgn * h, free).z(t) - zero
            slope = (_shape(1e-9, free).z(t) - _shape(-1e-9, free).z(t)) / 2e-9
            # second-order remainder: |z(H) - z(0) - H dz/dH| <= C H^2, C ~ (L^2/EI)^2 |z|
            tol = 1e-15 + (h * SPAN**2 / EI) ** 2 * 0.05
            assert np.max(np.abs(dz - sgn * h * slope)) < tol, (h, sgn)
    for sgn in (1.0, -1.0):
        h0 = sgn * _h_of_kl(2.0)
        below, above = _shape(h0 * (1 - 1e-15), free), _shape(h0 * (1 + 1e-15), free)
        assert below.regime[0] != above.regime[0]
        for order in range(5):  # measured: at most 1.3e-14 of the largest value
            a, b = below.dz(t, order), above.dz(t, order)
            assert np.max(np.abs(a - b)) <= 5e-14 * np.max(np.abs(a))


def test_stiff_tension_has_no_overflow_and_tends_to_the_chord():
    """kL up to 1e6: finite, boundary layers of width 1/k carry the prescribed slopes."""
    H = _h_of_kl(np.array([1e2, 1e4, 1e6]))
    shape = _shape(H, rise=0.02, s0=0.5, s1=-0.5)
    t = SPAN * np.linspace(0.0, 1.0, 1001)
    z = shape.z(t)
    assert np.all(np.isfinite(z)) and np.all(np.isfinite(shape.dz(t, 4)))
    assert np.max(np.abs(z[-1] - 0.02 * t / SPAN)) < 1e-6
    assert np.allclose(shape.end_slopes(), [0.5, -0.5], atol=1e-12)
    # the layers add ~ (chord slope x slope jump) / k to the chord
    excess = shape.length() / np.hypot(SPAN, 0.02) - 1.0
    assert np.all((excess > 0) & (excess < 0.2 / (np.sqrt(H / EI) * SPAN)))


def test_end_shears_balance_the_weight_and_match_the_shear_force():
    """R0 + R1 = q L, and R0 = -(H z' - EI z''')(0), R1 = (H z' - EI z''')(L)."""
    for free in END_TYPES:
        shape = _shape(H_ALL, free)
        R = shape.end_shears()
        assert np.allclose(R.sum(axis=1), MG * SPAN, rtol=1e-12)
        ends = np.array([0.0, SPAN])
        F = H_ALL[:, None] * shape.dz(ends, 1) - EI * shape.dz(ends, 3)
        scale = np.abs(H_ALL[:, None] * shape.dz(ends, 1)) + np.abs(EI * shape.dz(ends, 3))
        assert np.all(np.abs(R - np.stack([-F[:, 0], F[:, 1]], 1)) <= 1e-10 * (scale + MG * SPAN))


# -------------------------------------------------------------- the arc length


def _reference_length(span, rise, H, s0, s1, free0, free1):
    """Adaptive quadrature (scipy.integrate.quad, epsrel 1e-14), with breakpoints at
    multiples of the boundary-layer width 1/k."""
    shape = solve_shape(span, rise, MG, EI, H, s0, s1, free0, free1)
    k = max(np.sqrt(abs(H) / EI), 1.0 / span)
    pts = sorted({min(span / 2, c / k) for c in (0.25, 1, 4, 16, 64)}
                 | {max(span / 2, span - c / k) for c in (0.25, 1, 4, 16, 64)})

    def integrand(x):
        return np.sqrt(1.0 + shape.dz(np.array([x]), 1)[0, 0] ** 2)

    return quad(integrand, 0.0, span, points=pts, epsabs=0.0, epsrel=2e-14, limit=5000)[0]


def test_length_quadrature_accuracy():
    """``CableShape.length`` against adaptive quadrature: relative error < 1e-11 for stiff
    tension with prescribed slopes (kL up to 1e4, slope jumps up to 1.5 at the layers),
    buckled shapes up to 2.4 times the span, and H = 0."""
    cases = [  # span, rise, H, s0, s1, free0, free1
        (0.1, 0.02, _h_of_kl(1e4), 0.84, -0.84, False, False),
        (0.1, -0.03, _h_of_kl(1e3), 0.5, 0.84, False, True),
        (0.05, 0.0, _h_of_kl(30.0), -0.84, 0.84, False, False),
        (0.1, 0.0, 0.0, 0.0, 0.0, False, False),
        (0.1, 0.01, -0.3, 0.2, -0.4, False, False),  # near the first critical load
        (0.1, 0.0, -1.2, 0.0, 0.0, False, False),  # second branch of Fig. 13
        (0.08, 0.02, -0.6, 0.3, 0.3, True, False),
    ]
    cols = [np.array(c) for c in zip(*cases, strict=True)]
    shape = solve_shape(*cols[:2], MG, EI, *cols[2:5], cols[5].astype(bool),
                        cols[6].astype(bool))
    ref = np.array([_reference_length(*c) for c in cases])
    assert ref.max() / 0.1 > 2.0  # the buckled cases are long
    err = np.abs(shape.length() / ref - 1.0)
    assert err.max() < 1e-11, err


def _fine_length(shape, panels=600, points=20):
    """Composite 20-point Gauss on 600 panels graded (ratio 1.1) into both ends down to
    0.01/k: a grid independent of the one ``length`` builds."""
    xi, wi = np.polynomial.legendre.leggauss(points)
    names = ("span", "rise", "q", "EI", "H", "slope0", "slope1", "free0", "free1")
    out = []
    for i in range(shape.n):
        one = solve_shape(*(getattr(shape, f)[i] for f in names))
        span, k = one.span[0], max(one.k[0], 1.0 / one.span[0])
        geo = np.minimum(0.01 / k * 1.1 ** np.arange(200), 0.5 * span)
        br = np.unique(np.concatenate([geo, span - geo, np.linspace(0, span, panels)]))
        x = (br[:-1, None] + 0.5 * np.diff(br)[:, None] * (xi + 1)).ravel()
        w = (0.5 * np.diff(br)[:, None] * wi).ravel()
        zp = one.dz(x, 1)[0]
        out.append(np.sqrt(1 + zp * zp) @ w)
    return np.array(out)


def test_length_accuracy_on_random_cables():
    """Seeded random cables of every kind (tension kL 1 .. 1e4, compression on both
    branches, H near 0; slopes up to the 40 deg limit, any end types): relative error of
    ``length`` below 1e-11 against a very fine independent composite quadrature."""
    rng = np.random.default_rng(11)
    n = 60
    span = rng.uniform(0.02, 0.15, n)
    free0, free1 = rng.random(n) < 0.3, rng.random(n) < 0.3
    poles = singular_loads(span, EI, free0, free1)
    kind = np.arange(n) % 4
    H = np.select(
        [kind == 0, kind == 1, kind == 2],
        [EI * (10 ** rng.uniform(0, 4, n) / span) ** 2,  # tension
         poles[:, 0] * rng.uniform(0, 0.99, n),  # compression, branch 1
         poles[:, 0] + (poles[:, 1] - poles[:, 0]) * rng.uniform(0.05, 0.95, n)],
        rng.uniform(-4, 4, n) * EI / span**2)  # near zero
    shape = solve_shape(span, rng.uniform(-0.3, 0.3, n) * span, MG, EI, H,
                        rng.uniform(-0.84, 0.84, n), rng.uniform(-0.84, 0.84, n), free0, free1)
    err = np.abs(shape.length() / _fine_length(shape) - 1.0)
    assert err.max() < 1e-11, err.max()


# ------------------------------------------------------- critical loads (Table 1)


def test_critical_loads_table1_and_fig13_peaks():
    """Eq. (2) with Table 1: span 100 mm, EI = 9e-5 N m^2, fixed-fixed -> -0.355 N and
    -1.42 N, "identical to the values determined from the graph" (paper Sec. 3.5)."""
    h = critical_load(SPAN, EI, True, True, [1, 2])
    assert np.allclose(h, [-0.355, -1.42], rtol=0, atol=[0.0005, 0.005])
    ab = -critical_load(1.0, 1.0, [False, True, False], [False, True, True], 1) / np.pi**2
    assert np.allclose(ab, [1.0, 4.0, 2.046])
    ab2 = -critical_load(1.0, 1.0, [False, True, True], [False, True, False], 2) / np.pi**2
    assert np.allclose(ab2, [4.0, 16.0, 2.72 * 2.046])
    with pytest.raises(InputError):
        critical_load(SPAN, EI, True, True, 3)


@pytest.mark.parametrize("free", END_TYPES)
def test_exactly_critical_load_gives_nan_not_an_error(free):
    """At a critical load Eq. (1) with its end conditions is singular: NaN, no raise."""
    H = singular_loads(SPAN, EI, free[0], free[1])[0]
    shape = _shape(np.append(H, -0.01), free)
    assert shape.singular.tolist() == [True, True, False]
    assert np.all(np.isnan(shape.length()[:2])) and np.isfinite(shape.length()[2])
    # next to them the length is finite and large (paper Fig. 13 peaks)
    near = _shape(H * (1 - 1e-6), free)
    assert np.all(np.isfinite(near.length())) and np.all(near.length() > 10 * SPAN)


def test_exact_singular_loads():
    """The poles bounding the branches: pinned-pinned pi^2, 9 pi^2; clamped-clamped
    4 pi^2 and the antisymmetric 80.763; pinned-clamped 20.19 and 59.68 (EI / L^2)."""
    kl2 = -singular_loads(1.0, 1.0, [True, False, True], [True, False, False])
    assert np.allclose(kl2, [[np.pi**2, 9 * np.pi**2], [4 * np.pi**2, 80.763],
                             [20.191, 59.680]], rtol=1e-4)


# ---------------------------------------------------------------- Fig. 13


FIG13_ROOTS = np.array([-1.54174859, -1.29948124, -0.59293856, -0.11664733])  # [N]


def test_fig13_length_curve_peaks_and_four_roots():
    """Paper Fig. 13: span 100 mm, fixed (zero) end slopes, level ends, EI = 9e-5 N m^2,
    mg = 12.26 N/m. The length-H curve has its singular peaks at the Table 1 loads
    -0.355 N and -1.42 N and four values of H give a length of 150 mm.

    Computed here: the roots are H = -1.5417, -1.2995, -0.5929 and -0.1166 N. Exactly
    these four lie in any plotted window [H_lo, H_hi] with -3.118 N < H_lo <= -1.542 N
    and H_hi >= -0.117 N, e.g. the -2 .. +0.5 N the figure presumably shows. Outside,
    two more roots (-3.118 and -3.277 N) flank the next symmetric pole, -36 pi^2 EI/L^2
    = -3.198 N; the antisymmetric poles of the clamped cable are not excited here.
    """
    H = np.linspace(-2.0, 0.5, 2501)
    length = solve_shape(SPAN, 0.0, MG, EI, H, 0.0, 0.0, False, False).length()
    peaks = critical_load(SPAN, EI, True, True, [1, 2])
    for p in peaks:  # blows up at the peaks, from both sides
        near = solve_shape(SPAN, 0.0, MG, EI, p * (1 + np.array([-1e-4, 1e-4])), 0.0, 0.0,
                           False, False).length()
        assert np.all(near > 5.0)
    f = length - 0.15
    crossing = np.flatnonzero((np.sign(f[:-1]) != np.sign(f[1:]))
                              & (np.abs(f[:-1]) < 1.0) & (np.abs(f[1:]) < 1.0))
    assert crossing.size == 4

    def g(h):
        return solve_shape(SPAN, 0.0, MG, EI, h, 0.0, 0.0, False, False).length()[0] - 0.15

    roots = np.array([brentq(g, H[i], H[i + 1], xtol=1e-14) for i in crossing])
    assert np.allclose(roots, FIG13_ROOTS, rtol=0, atol=1e-7)
    assert roots[0] < peaks[1] < roots[1] < roots[2] < peaks[0] < roots[3] < 0.0
    # the window: the next roots lie beyond -3.118 N
    assert g(-3.0) < 0 and g(-3.11832) < 0 < g(-3.1184)
    # solve_length finds the branch-1 root (H above the first critical load)
    sol = solve_length_single(SPAN, 0.0, MG, EI, 0.15)
    assert sol.branch[0] == 1 and abs(sol.H[0] - FIG13_ROOTS[3]) < 1e-9


# ------------------------------------------------------------ symmetry (Fig. 12)


@pytest.mark.parametrize("free", [(False, False), (True, True)])
def test_symmetric_setup_gives_symmetric_shape(free):
    """Level ends, mirrored slopes (s, -s): z(L - x) = z(x) in every regime."""
    shape = _shape(H_ALL, free, rise=0.0, s0=0.3, s1=-0.3)
    t = SPAN * np.linspace(0.0, 1.0, 51)
    z = shape.z(t)
    assert np.allclose(z, z[:, ::-1], rtol=0, atol=1e-14 * (1 + np.abs(z).max()))


@pytest.mark.parametrize("free", END_TYPES)
def test_reversed_cable_is_the_mirrored_shape(free):
    """Swapping the ends (x -> L - x, z -> z - rise, slopes -> -slopes reversed) gives
    the mirrored shape."""
    rise, s0, s1 = 0.02, 0.3, -0.1
    fwd = solve_shape(SPAN, rise, MG, EI, H_ALL, s0, s1, free[0], free[1])
    rev = solve_shape(SPAN, -rise, MG, EI, H_ALL, -s1, -s0, free[1], free[0])
    t = SPAN * np.linspace(0.0, 1.0, 51)
    z_f, z_r = fwd.z(t), rev.z(SPAN - t) + rise
    assert np.allclose(z_f, z_r, rtol=0, atol=1e-14 * (1 + np.abs(z_f).max()))
    assert np.allclose(fwd.length(), rev.length(), rtol=1e-13)
    assert np.allclose(fwd.end_moments(), rev.end_moments()[:, ::-1], rtol=1e-10,
                       atol=1e-16)
    assert np.allclose(fwd.end_shears(), rev.end_shears()[:, ::-1], rtol=1e-10, atol=1e-14)


# -------------------------------------------------------------- solve_length


def _random_cables(n, seed):
    rng = np.random.default_rng(seed)
    span = rng.uniform(0.02, 0.15, n)
    rise = rng.uniform(-0.5, 0.5, n) * span
    chord = np.hypot(span, rise)
    return {
        "span": span, "rise": rise, "q": MG / np.cos(np.arctan2(rise, span)), "EI": EI,
        "slope0": rng.uniform(-0.84, 0.84, n), "slope1": rng.uniform(-0.84, 0.84, n),
        "free0": rng.random(n) < 0.3, "free1": rng.random(n) < 0.3,
        "length": chord * (1.0 + 10.0 ** rng.uniform(-8, np.log10(0.6), n)),
    }


def test_solve_length_round_trip_random():
    """Seeded random spans, rises, slopes (up to the 40 deg gripper limit), end types and
    fabric lengths 1e-8 .. 60 % above the chord: arc length == fabric to 1e-10."""
    cab = _random_cables(300, seed=2019)
    sol = solve_length(**cab)
    assert sol.ok.all() and not sol.taut.any()
    assert np.max(np.abs(sol.residual())) < 1e-10
    h_cr1 = singular_loads(cab["span"], EI, cab["free0"], cab["free1"])[:, 0]
    assert np.all(h_cr1 < sol.H)
    # the shape is the one of solve_shape at H
    again = solve_shape(cab["span"], cab["rise"], cab["q"], EI, sol.H, cab["slope0"],
                        cab["slope1"], cab["free0"], cab["free1"])
    assert np.allclose(again.length(), cab["length"], rtol=1e-10)
    # warm start from a nearby solution (slack 1 % longer) needs fewer iterations
    chord = np.hypot(cab["span"], cab["rise"])
    cab["length"] = chord + 1.01 * (cab["length"] - chord)
    warm = solve_length(**cab, H_guess=sol.H)
    assert warm.ok.all() and np.max(np.abs(warm.residual())) < 1e-10
    assert warm.iterations.mean() < sol.iterations.mean()


def test_taut_cables_are_flagged_not_raised():
    """Chord >= fabric: no slack solution; flagged, H = TAUT_H, shape the straight chord."""
    span = np.array([0.1, 0.1, 0.1])
    rise = np.array([0.02, 0.0, 0.0])
    chord = np.hypot(span, rise)
    length = chord * np.array([0.99, 1.0, 1.01])
    sol = solve_length(span, rise, MG, EI, length, 0.3, -0.3, False, False)
    assert sol.taut.tolist() == [True, True, False]
    assert sol.ok.tolist() == [False, False, True]
    assert np.all(sol.H[:2] == TAUT_H)
    t = span[:, None] * np.linspace(0, 1, 11)
    assert np.allclose(sol.shape.z(t)[:2], (rise[:, None] * t / span[:, None])[:2])
    assert np.allclose(sol.shape.length()[:2], chord[:2], rtol=1e-15)
    with pytest.raises(CableError, match=r"chord 0\.10198 m is longer than the fabric"):
        solve_length_single(0.1, 0.02, MG, EI, 0.1)


def test_second_mode_for_equal_end_slopes_fig12_right():
    """Paper Sec. 3.5 and Fig. 12 right: equal prescribed slopes at level ends leave the
    first (symmetric) mode unexcited when the cable is (nearly) weightless, so the length
    just above the first critical load stays below the fabric and the solution is the
    S-shaped second mode, between the second and the first critical load."""
    H_pole = singular_loads(SPAN, EI, False, False)[0]
    for q in (0.0, 0.005):
        sol = solve_length_single(SPAN, 0.0, q, EI, 0.13, 0.5, 0.5, False, False)
        assert sol.branch[0] == 2
        assert H_pole[1] < sol.H[0] < H_pole[0]
        assert abs(sol.residual()[0]) < 1e-10
        _, z = sol.shape.sample(101)
        # S shape: up on the first half, down on the second, nearly antisymmetric
        assert z[0, 25] > 0.01 and z[0, 75] < -0.01
        assert np.max(np.abs(z[0] + z[0, ::-1])) < 0.1 * np.max(np.abs(z[0]))
    # with the real weight the symmetric mode is excited and branch 1 is used
    heavy = solve_length_single(SPAN, 0.0, MG, EI, 0.13, 0.5, 0.5, False, False)
    assert heavy.branch[0] == 1 and heavy.H[0] > H_pole[0]


def test_input_errors_name_the_field():
    with pytest.raises(InputError, match="span"):
        solve_shape(-0.1, 0.0, MG, EI, 1.0, 0.0, 0.0, False, False)
    with pytest.raises(InputError, match="EI"):
        solve_shape(0.1, 0.0, MG, [EI, 0.0], 1.0, 0.0, 0.0, False, False)
    with pytest.raises(InputError, match="length"):
        solve_length(0.1, 0.0, MG, EI, np.nan, 0.0, 0.0, False, False)
    with pytest.raises(InputError):
        solve_shape(np.ones((2, 2)), 0.0, MG, EI, 1.0, 0.0, 0.0, False, False)


# ----------------------------------------------------------------- sensitivities


def _fd(fun, x, h):
    return (fun(x + h) - fun(x - h)) / (2 * h)


@pytest.mark.parametrize("free", END_TYPES)
def test_sensitivities_match_finite_differences(free):
    """All nine partial derivatives against central differences (relative step 1e-6),
    in compression, near H = 0, and in tension up to kL = 1e3."""
    H = np.array([-0.3, -0.1, -1e-4, 0.0, 2e-3, 0.2, 2.0, _h_of_kl(1e3)])
    s0, s1, rise = 0.3, -0.2, 0.02
    sens = _shape(H, free, rise=rise, s0=s0, s1=s1).sensitivities()

    def quantities(h=H, a=s0, b=s1):
        sh = solve_shape(SPAN, rise, MG, EI, h, a, b, free[0], free[1])
        return np.column_stack([sh.length(), sh.end_moments()])

    dh = (1e-6 * (np.abs(H) + EI / SPAN**2))[:, None]
    steps = {"H": dh, "slope0": 1e-6, "slope1": 1e-6}
    fd = {
        "H": _fd(lambda h: quantities(h=h[:, 0]), H[:, None], dh),
        "slope0": _fd(lambda a: quantities(a=a), s0, 1e-6),
        "slope1": _fd(lambda b: quantities(b=b), s1, 1e-6),
    }
    size = np.array([SPAN, MG * SPAN**2, MG * SPAN**2])  # length and moment scales
    for var, d in fd.items():
        got = np.column_stack([getattr(sens, f"d{q}_d{var}")
                               for q in ("length", "moment0", "moment1")])
        # truncation ~ step^2 relative; rounding ~ eps * size / step (zero-moment ends)
        tol = 1e-6 * np.abs(d) + 1e-13 * size / steps[var]
        assert np.all(np.abs(got - d) <= tol), (var, got, d)
    if free[0]:
        assert np.all(sens.dlength_dslope0 == 0.0)


# --------------------------------------------------- the all-tension fast path
#
# A batch whose every cable is in tension (k a > 1) takes a path of its own in
# ``flexplan.cable.beam`` (closed-form end values and derivatives, single-panel
# quadrature when it has fewer nodes). The same cables in a batch with one more cable
# near H = 0 take the general path: the two must agree.


def _tension_batch(n, seed, free=True, kl=(0.4, 4.0)):
    rng = np.random.default_rng(seed)
    span = rng.uniform(0.02, 0.15, n)
    args = dict(
        span=span, rise=rng.uniform(-0.3, 0.3, n) * span, q=rng.uniform(0.0, 3.0, n) * MG,
        EI=EI, H=EI * (10 ** rng.uniform(*kl, n) / span) ** 2,
        slope0=rng.uniform(-0.84, 0.84, n), slope1=rng.uniform(-0.84, 0.84, n),
        free0=(rng.random(n) < 0.3) if free else np.zeros(n, bool),
        free1=(rng.random(n) < 0.3) if free else np.zeros(n, bool),
    )
    return args


def _with_series_cable(args):
    """The batch plus one cable at H = 0 (series basis): the general path for all."""
    out = {}
    for key, v in args.items():
        extra = {"span": 0.1, "H": 0.0, "q": MG}.get(key, False if key.startswith("free")
                                                          else 0.0)
        out[key] = v if np.ndim(v) == 0 else np.append(v, extra)
    return out


@pytest.mark.parametrize("free", [False, True])
def test_all_tension_path_matches_general_path(free):
    """Shape, end values, length and all nine sensitivities of the all-tension path
    against the general path (complex-step derivatives), kL 2.5 .. 1e4."""
    args = _tension_batch(40, seed=7, free=free)
    fast = solve_shape(**args)
    general = solve_shape(**_with_series_cable(args))
    assert (fast.regime == 2).all() and general.regime[-1] == 0
    n = fast.n
    t = fast.span[:, None] * np.linspace(0.0, 1.0, 33)
    z_general = general.z(np.vstack([t, t[:1]]))[:n]
    scale_z = np.abs(z_general).max(axis=1) + 1e-3 * fast.span
    assert np.all(np.abs(fast.z(t) - z_general) <= 1e-13 * scale_z[:, None])
    assert np.allclose(fast.end_slopes(), general.end_slopes()[:n], rtol=0, atol=1e-13)
    m_scale = MG * fast.span**2 + np.abs(fast.H) * fast.span  # moments scale [N m]
    assert np.all(np.abs(fast.end_moments() - general.end_moments()[:n])
                  <= 1e-12 * m_scale[:, None])
    assert np.allclose(fast.end_shears(), general.end_shears()[:n], rtol=1e-12,
                       atol=1e-15)
    # different quadratures (single panel or composite), each good to ~1e-14
    assert np.allclose(fast.length(), general.length()[:n], rtol=1e-13, atol=0)
    sf, sg = fast.sensitivities(), general.sensitivities()
    for name in ("dlength_dH", "dlength_dslope0", "dlength_dslope1", "dmoment0_dH",
                 "dmoment0_dslope0", "dmoment0_dslope1", "dmoment1_dH",
                 "dmoment1_dslope0", "dmoment1_dslope1"):
        a, b = getattr(sf, name), getattr(sg, name)[:n]
        var = name.split("_d")[1]
        # quantity scale / variable scale
        q_scale = fast.span if name.startswith("dlength") else m_scale
        v_scale = np.abs(fast.H) + EI / fast.span**2 if var == "H" else 1.0
        assert np.all(np.abs(a - b) <= 1e-9 * q_scale / v_scale), name


@pytest.mark.parametrize("free", END_TYPES)
def test_all_tension_sensitivities_match_finite_differences(free):
    """The closed-form derivatives of the all-tension path (d/dslope by unit right-hand
    sides, d/dH by differentiating the basis in k) against central differences, in tension
    from kL = 2.5 to 1e3."""
    H = _h_of_kl(np.array([2.5, 4.0, 10.0, 30.0, 100.0, 1e3]))
    s0, s1, rise = 0.3, -0.2, 0.02
    shape = _shape(H, free, rise=rise, s0=s0, s1=s1)
    assert shape._fit is not None  # (the fast path)
    sens = shape.sensitivities()

    def quantities(h=H, a=s0, b=s1):
        sh = solve_shape(SPAN, rise, MG, EI, h, a, b, free[0], free[1])
        return np.column_stack([sh.length(), sh.end_moments()])

    dh = (1e-6 * H)[:, None]
    fd = {
        "H": _fd(lambda h: quantities(h=h[:, 0]), H[:, None], dh),
        "slope0": _fd(lambda a: quantities(a=a), s0, 1e-6),
        "slope1": _fd(lambda b: quantities(b=b), s1, 1e-6),
    }
    size = np.array([SPAN, MG * SPAN**2, MG * SPAN**2])
    steps = {"H": dh, "slope0": 1e-6, "slope1": 1e-6}
    for var, d in fd.items():
        got = np.column_stack([getattr(sens, f"d{q}_d{var}")
                               for q in ("length", "moment0", "moment1")])
        tol = 1e-6 * np.abs(d) + 1e-13 * size / steps[var]
        assert np.all(np.abs(got - d) <= tol), (var, got, d)
    for end in (0, 1):
        if free[end]:  # exact zeros at a free end
            assert np.all(getattr(sens, f"dlength_dslope{end}") == 0.0)
            assert np.all(getattr(sens, f"dmoment0_dslope{end}") == 0.0)


def test_all_tension_length_accuracy():
    """``length`` of all-tension batches, one cable at a time so that each gets the grid
    its own needs select, against the independent fine quadrature: below 1e-13 on the
    single-panel Gauss-Legendre rules (48 and 64 points; measured 5e-15 on 60 000 cables,
    see ``beam._SINGLE_PANEL``), below 1e-11 on the composite rule, which strongly curved
    cables (slope change up to 30 over the span here) take, as on the general path."""
    args = _tension_batch(120, seed=3, kl=(0.35, 2.2))
    lengths, points = [], []
    for i in range(120):
        one = solve_shape(**{k: v if np.ndim(v) == 0 else v[i:i + 1] for k, v in args.items()})
        lengths.append(one.length()[0])
        grid = one._tension_quad.grid
        points.append(0 if grid.tau.size % 10 == 0 else grid.tau.size)  # 0: composite
    points = np.array(points)
    assert {0, 48, 64} <= set(points.tolist())
    err = np.abs(np.array(lengths) / _fine_length(solve_shape(**args)) - 1.0)
    assert err[points > 0].max() < 1e-13, err[points > 0].max()
    assert err.max() < 1e-11, err.max()


def test_quadrature_grids_are_mirror_symmetric():
    """The all-tension path takes exp(kL (tau - 1)) as exp(-kL tau) reversed."""
    from flexplan.cable.beam import _quadrature, _single_panel

    for grid in (_quadrature(2, 0), _quadrature(3, 4), _single_panel(48), _single_panel(64)):
        assert np.max(np.abs(grid.tau[::-1] - (1.0 - grid.tau))) <= 2.0**-53  # one rounding
        assert np.array_equal(grid.w[::-1], grid.w)
        assert abs(grid.w.sum() - 1.0) < 1e-15


def test_results_are_fresh_arrays():
    """Cached per-shape values are returned as copies: mutating a result changes nothing."""
    shape = solve_shape(**_tension_batch(5, seed=1))
    length, slopes, sens = shape.length(), shape.end_slopes(), shape.sensitivities()
    length[:] = 0.0
    slopes[:] = 0.0
    sens.dlength_dH[:] = 0.0
    assert np.all(shape.length() > 0.0) and not np.all(shape.end_slopes() == 0.0)
    assert np.all(shape.sensitivities().dlength_dH < 0.0)  # tauter is shorter


@pytest.mark.parametrize("free", [False, True])
def test_warm_started_solve_length_agrees_with_cold(free):
    """The warm start (no branch test, branch 1 proven by converging there) gives the
    cold solution: H to 1e-10, residual below 1e-10, in at most 4 evaluations from 1 %."""
    args = _tension_batch(30, seed=11, free=free, kl=(0.5, 2.0))
    H = args.pop("H")
    fabric = solve_shape(H=H, **args).length()
    cold = solve_length(length=fabric, **args)
    warm = solve_length(length=fabric, H_guess=1.01 * H, **args)
    dl_dh = solve_shape(H=H, **args).sensitivities().dlength_dH
    for sol in (cold, warm):
        assert sol.ok.all() and (sol.branch == 1).all() and not sol.taut.any()
        assert np.max(np.abs(sol.residual())) < 1e-10
        # H is known to the length tolerance over d length / dH (stiff cables: loosely)
        assert np.all(np.abs((sol.H - H) * dl_dh) <= 1e-11 * fabric)
    assert warm.iterations.max() <= 4 and warm.iterations.mean() < cold.iterations.mean()
    # the returned shape is the one of solve_shape at H
    again = solve_shape(H=warm.H, **args)
    assert np.allclose(again.end_moments(), warm.shape.end_moments(), rtol=1e-12,
                       atol=1e-15)


def test_warm_start_on_the_wrong_branch_falls_back():
    """A guess on branch 1 for an S-shaped second-mode solution (Fig. 12 right): the warm
    Newton cannot converge there, and the full search (with its branch test) takes over."""
    cold = solve_length_single(SPAN, 0.0, 0.0, EI, 0.13, 0.5, 0.5, False, False)
    assert cold.branch[0] == 2
    guess = np.array([0.5])  # tension, branch 1
    warm = solve_length(np.array([SPAN]), np.array([0.0]), np.array([0.0]), EI,
                        np.array([0.13]), np.array([0.5]), np.array([0.5]),
                        np.array([False]), np.array([False]), H_guess=guess)
    assert warm.ok[0] and warm.branch[0] == 2 and abs(warm.H[0] - cold.H[0]) < 1e-9


def test_taut_cables_keep_a_slack_batch_in_tension():
    """A length solve with taut cables among slack ones in tension: the taut cables hang
    as weightless straight chords at H = ``TAUT_H`` (as in the ply model's joint Newton),
    so the whole shape is an all-tension one (closed-form derivatives, no complex steps;
    at H = 0 they made the batch take the general path). The slack cables' H, shape, end
    moments and sensitivities are those of the same cables solved alone."""
    span = np.array([0.10, 0.12, 0.15, 0.10])
    rise = np.array([0.0, 0.01, -0.02, 0.03])
    chord = np.hypot(span, rise)
    fabric = chord * np.array([1.004, 1.0 - 1e-6, 1.01, 1.0])  # cables 1 and 3 taut
    s0, s1 = np.array([0.05, 0.0, -0.1, 0.2]), np.array([-0.05, 0.1, 0.0, 0.0])
    f0, f1 = np.array([False, False, True, False]), np.array([False, True, False, False])
    q = MG * chord / span
    sol = solve_length(span, rise, q, EI, fabric, s0, s1, f0, f1)
    assert sol.taut.tolist() == [False, True, False, True] and sol.ok[[0, 2]].all()
    assert sol.shape._fit is not None, "an all-tension shape"
    t = span[:, None] * np.linspace(0.0, 1.0, 21)
    z = sol.shape.z(t)
    np.testing.assert_allclose(z[[1, 3]], (rise[:, None] * t / span[:, None])[[1, 3]],
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(sol.shape.end_moments()[[1, 3]], 0.0, atol=1e-15)
    slack = np.array([0, 2])
    alone = solve_length(span[slack], rise[slack], q[slack], EI, fabric[slack], s0[slack],
                         s1[slack], f0[slack], f1[slack])
    np.testing.assert_allclose(sol.H[slack], alone.H, rtol=1e-13)
    np.testing.assert_allclose(z[slack], alone.shape.z(t[slack]), rtol=0, atol=1e-15)
    m_scale = MG * span[slack] ** 2 + alone.H * span[slack]
    assert np.all(np.abs(sol.shape.end_moments()[slack] - alone.shape.end_moments())
                  <= 1e-13 * m_scale[:, None])
    rows, ref = sol.shape.sensitivity_rows()[:, slack], alone.shape.sensitivity_rows()
    assert np.all(np.isfinite(rows))
    scale = np.abs(ref).max(axis=1, keepdims=True)
    assert np.all(np.abs(rows - ref) <= 1e-10 * scale)


@pytest.mark.parametrize("seed", range(6))
def test_closed_form_sensitivities_match_complex_steps(seed):
    """The general path's closed-form derivatives (``_closed_form_derivs``: d/dH of each
    regime's basis through the end system) against complex steps of the closed form
    itself (``_complex_step_derivs``, an independent differentiation), on random mixed
    batches: series, compression and tension cables, pinned and clamped ends, and a
    compressed batch of its own. Normwise per row: lengths and moments by H and by either
    slope."""
    rng = np.random.default_rng(seed)
    n = 37
    span = rng.uniform(0.03, 0.15, n)
    kinds = rng.integers(0, 3, n) if seed < 5 else np.ones(n, int)
    lam_a2 = np.select([kinds == 0, kinds == 1],  # H / EI (L/2)^2 per regime
                       [rng.uniform(-0.9, 0.9, n), -rng.uniform(1.2, 8.0, n)],
                       rng.uniform(1.2, 400.0, n))
    H = lam_a2 * EI / (0.5 * span) ** 2
    sh = solve_shape(span, rng.uniform(-0.2, 0.2, n) * span, rng.uniform(0.2, 3.0, n) * MG,
                     EI, H, rng.uniform(-0.8, 0.8, n), rng.uniform(-0.8, 0.8, n),
                     rng.random(n) < 0.3, rng.random(n) < 0.3)
    assert sh._fit is None  # the general path
    got = sh.sensitivity_rows()
    ref = sh._complex_step_derivs
    ok = np.all(np.isfinite(ref), axis=0)  # not on a critical load
    assert ok.sum() > n // 2
    scale = np.max(np.abs(ref[:, ok]), axis=1)
    rows = scale > 0  # a moment at pinned ends only: identically zero
    err = np.max(np.abs(got[:, ok] - ref[:, ok]), axis=1)
    assert np.all(err[rows] <= 1e-10 * scale[rows]), err / np.where(rows, scale, 1.0)
