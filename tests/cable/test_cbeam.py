"""The compiled arc length (``flexplan/cable/_cbeam.c``) against the numpy closed form.

Both compute the length of Eq. (1)'s closed form by the composite Gauss-Legendre rule of
``CableShape.length`` and d length / dH by a complex step; the kernel gives every cable
its own grid, as numpy does for a batch of one cable. So cable by cable they must agree
to round-off, in every regime and with either end condition.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexplan.cable import beam
from flexplan.cable.ply_model import PlyModel
from tests.cable.test_warm_and_batch import linear_states, perturbed

cbeam = pytest.importorskip("flexplan.cable._cbeam", reason="built without a C compiler")


def _random_cables(n: int, seed: int) -> tuple[np.ndarray, ...]:
    """Ply-like cables in the three regimes, by lambda a^2: series (|.| <= 1), compression
    up to near the pinned-pinned critical load (pi^2 / 4 = 2.47; clamped ends reach 9.87),
    tension up to 1e4; slopes up to 31 deg, pinned and clamped ends."""
    rng = np.random.default_rng(seed)
    span = rng.uniform(0.03, 0.2, n)
    rise = rng.uniform(-0.3, 0.3, n) * span
    q = rng.uniform(3.0, 25.0, n)
    EI = 10.0 ** rng.uniform(-5.5, -3.5, n)
    third = n // 3
    x = np.concatenate([rng.uniform(-1.0, 1.0, third),
                        -(10.0 ** rng.uniform(0.0, np.log10(9.0), third)),
                        10.0 ** rng.uniform(0.0, 4.0, n - 2 * third)])
    H = x * EI / (0.5 * span) ** 2
    s0, s1 = rng.uniform(-0.6, 0.6, n), rng.uniform(-0.6, 0.6, n)
    f0, f1 = rng.random(n) < 0.4, rng.random(n) < 0.4
    return span, rise, q, EI, H, s0, s1, f0, f1


def _compiled(*cables: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = cables[0].shape[0]
    length, dlength = np.empty(n), np.empty(n)
    cbeam.length_and_derivative(*cables, length, dlength)
    return length, dlength


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_length_matches_numpy_cable_by_cable(seed):
    cables = _random_cables(600, seed)
    length, dlength = _compiled(*cables)
    for i in range(len(length)):
        one = [v[i:i + 1] for v in cables]
        ref, dref = beam._length_and_derivative_numpy(*one)
        assert np.isfinite(ref[0])
        assert abs(length[i] - ref[0]) <= 1e-13 * ref[0], i
        # numpy's all-tension path differentiates in closed form, the kernel by a complex
        # step: the same derivative of two slightly different quadratures
        assert abs(dlength[i] - dref[0]) <= 1e-9 * abs(dref[0]), i


def test_compiled_derivative_matches_finite_differences():
    span, rise, q, EI, H, s0, s1, f0, f1 = _random_cables(300, 5)
    length, dlength = _compiled(span, rise, q, EI, H, s0, s1, f0, f1)
    step = 1e-5 * (np.abs(H) + EI / span**2)
    up = _compiled(span, rise, q, EI, H + step, s0, s1, f0, f1)[0]
    down = _compiled(span, rise, q, EI, H - step, s0, s1, f0, f1)[0]
    fd = (up - down) / (2.0 * step)
    # truncation ~ step^2 (measured 4e-6 next to a pole, the cable 45 spans long), and the
    # quadrature's grid may change between H +- step: its error (below 1e-10 of the length
    # on these cables) over the step
    noise = 1e-10 * length / step
    assert np.all(np.abs(fd - dlength) <= 2e-5 * np.abs(dlength) + noise)


def test_cables_are_independent_of_their_batch():
    cables = _random_cables(90, 11)
    whole = _compiled(*cables)
    order = np.random.default_rng(3).permutation(90)
    shuffled = _compiled(*(np.ascontiguousarray(v[order]) for v in cables))
    np.testing.assert_array_equal(shuffled[0], whole[0][order])
    np.testing.assert_array_equal(shuffled[1], whole[1][order])


def test_critical_load_gives_nan_as_numpy():
    """Pinned-pinned at the first Euler load, H = -pi^2 EI / L^2: the end system is singular."""
    span, EI = np.array([0.1]), np.array([9e-5])
    args = (span, np.zeros(1), np.array([12.26]), EI, -np.pi**2 * EI / span**2, np.zeros(1),
            np.zeros(1), np.ones(1, bool), np.ones(1, bool))
    length, dlength = _compiled(*args)
    with np.errstate(invalid="ignore", divide="ignore"):
        ref, _ = beam._length_and_derivative_numpy(*args)
    assert np.isnan(ref[0]) and np.isnan(length[0]) and np.isnan(dlength[0])


def test_dispatch_uses_the_kernel_and_the_switch_turns_it_off(monkeypatch):
    cables = _random_cables(30, 8)
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    on = beam._length_and_derivative(*cables)
    np.testing.assert_array_equal(on[0], _compiled(*cables)[0])
    monkeypatch.setattr(beam, "USE_COMPILED", False)
    off = beam._length_and_derivative(*cables)
    np.testing.assert_array_equal(off[0], beam._length_and_derivative_numpy(*cables)[0])
    # strided views (a column of the slopes) are accepted, as the numpy path accepts them
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    slopes = np.column_stack([cables[5], cables[6]])
    strided = beam._length_and_derivative(*cables[:5], slopes[:, 0], slopes[:, 1], *cables[7:])
    np.testing.assert_array_equal(strided[0], on[0])


def test_wrong_lengths_are_refused():
    cables = list(_random_cables(6, 2))
    cables[3] = cables[3][:5]
    with pytest.raises(ValueError, match="EI"):
        _compiled(*cables)
    # and arrays of another type, which would be read as bytes of the wrong meaning
    cables = list(_random_cables(6, 2))
    cables[7] = cables[7].astype(float)
    with pytest.raises(TypeError, match="free0: expected bool"):
        _compiled(*cables)


def _joint(*cables: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = cables[0].shape[0]
    length, moments, sens = np.empty(n), np.empty((n, 2)), np.empty((9, n))
    cbeam.joint_values(*cables, length, moments, sens)
    return length, moments, sens


@pytest.mark.parametrize("seed", [0, 4])
def test_joint_values_match_the_numpy_shape_cable_by_cable(seed):
    """Length, end moments and the nine sensitivity rows, against ``solve_shape`` on each
    cable alone (the same grid). A pinned end's moment is zero to round-off in both, so
    the moments and their rows are compared to a scale of the cable's own, q L^2."""
    cables = _random_cables(300, seed)
    length, moments, sens = _joint(*cables)
    span, q, EI = cables[0], cables[2], cables[3]
    for i in range(len(length)):
        one = [v[i:i + 1] for v in cables]
        shape = beam.solve_shape(*one)
        assert abs(length[i] - shape.length()[0]) <= 1e-13 * length[i], i
        m_scale = q[i] * span[i] ** 2
        np.testing.assert_allclose(moments[i], shape.end_moments()[0], rtol=1e-9,
                                   atol=1e-12 * m_scale, err_msg=str(i))
        ref = shape.sensitivity_rows()[:, 0]
        # rows by H, slope0, slope1 of length, moment0, moment1: scales of each
        h_scale = EI[i] / span[i] ** 2
        scale = np.array([span[i] / h_scale, span[i], span[i],
                          m_scale / h_scale, m_scale, m_scale,
                          m_scale / h_scale, m_scale, m_scale])
        assert np.all(np.abs(sens[:, i] - ref) <= 1e-7 * np.abs(ref) + 1e-10 * scale), i


def test_joint_sensitivities_match_finite_differences():
    """Each of the nine rows against central differences of the kernel's own values, on
    cables away from the critical loads (there the end system is ill-conditioned and
    differences lose their digits; the comparison with numpy above covers them)."""
    cables = _random_cables(200, 9)
    x = cables[4] * (0.5 * cables[0]) ** 2 / cables[3]
    span, rise, q, EI, H, s0, s1, f0, f1 = (v[x > -2.0] for v in cables)
    _, _, sens = _joint(span, rise, q, EI, H, s0, s1, f0, f1)
    h_H = 1e-5 * (np.abs(H) + EI / span**2)
    h_s = np.full_like(H, 1e-6)
    for k, (dH, d0, d1, h) in enumerate([(h_H, 0, 0, h_H), (0, h_s, 0, h_s),
                                         (0, 0, h_s, h_s)]):
        up = _joint(span, rise, q, EI, H + dH, s0 + d0, s1 + d1, f0, f1)
        down = _joint(span, rise, q, EI, H - dH, s0 - d0, s1 - d1, f0, f1)
        fd_len = (up[0] - down[0]) / (2.0 * h)
        fd_m = (up[1] - down[1]) / (2.0 * h[:, None])
        noise_len = 1e-10 * up[0] / h  # the quadrature grid may change between the steps
        assert np.all(np.abs(fd_len - sens[k]) <= 2e-5 * np.abs(sens[k]) + noise_len), k
        for end in range(2):
            row = sens[3 + 3 * end + k]
            m_noise = 1e-12 * q * span**2 / h
            assert np.all(np.abs(fd_m[:, end] - row) <= 2e-5 * np.abs(row) + m_noise), k


def test_pinned_end_moments_are_zero_and_clamped_slopes_are_kept():
    """A pinned (free) end carries no moment whatever the slopes; a clamped end's moment
    responds to its slope."""
    span, rise, q, EI, H, s0, s1, _, _ = _random_cables(60, 13)
    pinned = np.ones(60, bool)
    _, moments, sens = _joint(span, rise, q, EI, H, s0, s1, pinned, pinned)
    assert np.all(np.abs(sens[3:]) <= 1e-9 * (q * span**2 * (1.0 + span**2 / EI)))
    assert np.all(np.abs(moments) <= 1e-12 * (q * span**2)[:, None])
    clamped = np.zeros(60, bool)
    _, _, sens_c = _joint(span, rise, q, EI, H, s0, s1, clamped, clamped)
    assert np.all(np.abs(sens_c[4]) > 0.0)  # d moment0 / d slope0


def test_the_kernel_answers_wherever_it_is_on(monkeypatch):
    """Since its tension path is real arithmetic in closed form, all-tension batches too
    (before, numpy's vectorised tension path answered them): the dispatch gives the
    kernel's values for every batch when it is on, numpy's when it is off."""
    _, rise, q, _, _, s0, s1, f0, f1 = _random_cables(3, 4)
    span, EI = np.full(3, 0.1), np.full(3, 1e-4)
    tension = np.full(3, 5.0) * EI / (0.5 * span) ** 2  # lambda a^2 = 5
    one_compressed = tension * np.array([1.0, -0.1, 1.0])
    batches = (tension, one_compressed, tension * np.array([1.0, np.nan, 1.0]))
    for on in (True, False):
        monkeypatch.setattr(beam, "USE_COMPILED", on)
        for H in batches:
            cables = (span, rise, q, EI, H, s0, s1, f0, f1)
            with np.errstate(invalid="ignore"):  # (the NaN cable)
                got = beam._length_and_derivative(*cables)
                want = (_compiled(*cables) if on
                        else beam._length_and_derivative_numpy(*cables))
            for a, b in zip(got, want, strict=True):
                np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_tension_path_is_numpys_closed_form_cable_by_cable(seed):
    """The kernel's tension path (real arithmetic, derivatives in closed form) against
    numpy's all-tension closed form for a batch of one cable, on tension cables up to
    lambda a^2 = 1e4 with both end conditions: lengths to 1e-13, end moments and their
    derivatives to 1e-12 (the same formulas), the length derivatives to 1e-10 (the same
    nodes, summed in another order), and those against the complex-step reference
    (``_complex_step_derivs``) to 1e-11."""
    span, rise, q, EI, H, s0, s1, f0, f1 = _random_cables(900, seed)
    t = H / EI * (0.5 * span) ** 2 > 1.0
    cables = [np.ascontiguousarray(v[t]) for v in (span, rise, q, EI, H, s0, s1, f0, f1)]
    length, moments, sens = _joint(*cables)
    assert len(length) > 250
    for i in range(len(length)):
        sh = beam.solve_shape(*[v[i:i + 1] for v in cables])
        assert abs(length[i] - sh.length()[0]) <= 1e-13 * sh.length()[0]
        np.testing.assert_allclose(moments[i], sh.end_moments()[0], rtol=1e-12, atol=1e-15)
        ref = sh._tension_derivs[:, 0]
        np.testing.assert_allclose(sens[3:, i], ref[3:], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(sens[:3, i], ref[:3], rtol=1e-10, atol=1e-15)
        cs = sh._complex_step_derivs[:3, 0]
        np.testing.assert_allclose(sens[:3, i], cs, rtol=1e-11, atol=1e-12 * np.max(np.abs(cs)))


@pytest.mark.parametrize("warm", [False, True])
def test_length_solve_by_the_compiled_loop_matches_numpy(monkeypatch, warm):
    """``solve_length`` (branch test, safeguarded Newton, warm starts) with the kernel's
    Newton loop against the numpy loop: the same converged cables and H to round-off
    amplified by the length's slope in H (the loop stops at |length - fabric| <= 1e-12
    of the fabric)."""
    span, rise, q, EI, H, s0, s1, f0, f1 = _random_cables(240, 21)
    monkeypatch.setattr(beam, "USE_COMPILED", False)
    fabric = beam.solve_shape(span, rise, q, EI, H, s0, s1, f0, f1).length()
    keep = np.isfinite(fabric)
    args = [v[keep] for v in (span, rise, q, EI)] + [fabric[keep]] + \
        [v[keep] for v in (s0, s1, f0, f1)]
    guess = (H[keep] * 1.3) if warm else None
    ref = beam.solve_length(*args, H_guess=guess)
    monkeypatch.setattr(beam, "USE_COMPILED", True)
    got = beam.solve_length(*args, H_guess=guess)
    assert ref.ok.mean() > 0.9
    np.testing.assert_array_equal(got.ok, ref.ok)
    both = ref.ok
    # the compiled answer meets the length constraint (by the kernel's length, per-cable
    # grids) as the numpy one does
    length = _compiled(*args[:4], got.H, *args[5:])[0]
    assert np.all(np.abs(length[both] - args[4][both]) <= 1.01e-12 * args[4][both])
    # and lies on the same branch, next to the numpy H
    dH = np.abs(got.H[both] - ref.H[both])
    assert np.all(dH <= 1e-6 * (np.abs(ref.H[both]) + EI[keep][both] / span[keep][both] ** 2))


@pytest.mark.parametrize("kit", [("krogh2019-2d", "krogh2019-2d", 4),
                                 ("krogh2019-3d", "krogh2019-ex2", 8)])
def test_ply_evaluations_with_the_kernel_match_numpy(monkeypatch, kit):
    """Along the paper's straight-line drapes (contact, placed grippers, buckled spans), the
    ply model with the kernel (the default where built) gives numpy's equilibria:
    each state evaluated cold by both, single and as a batch of perturbed copies."""
    problem, states = linear_states(*kit)
    rng = np.random.default_rng(3)
    compressed = 0
    for P, state in states:
        Ps = perturbed(problem, P, rng)
        out = {}
        for on in (False, True):
            monkeypatch.setattr(beam, "USE_COMPILED", on)
            model = PlyModel(problem.ply, problem.surface)
            out[on] = (model.evaluate(P, state), model.evaluate_batch(Ps, state))
        (ref, ref_b), (got, got_b) = out[False], out[True]
        assert got.converged == ref.converged
        if not ref.converged:
            continue
        compressed += int(np.any(ref.H < 0))
        for a, b in [(got, ref), *zip(got_b, ref_b, strict=True)]:
            np.testing.assert_allclose(a.tilt, b.tilt, atol=1e-7)
            np.testing.assert_allclose(a.H, b.H, rtol=1e-6, atol=1e-9)
            np.testing.assert_allclose(a.points, b.points, atol=1e-9)
    assert compressed, "the drape should pass through spans in compression"


@pytest.mark.parametrize(("value", "on"), [(None, True), ("1", True), ("", True),
                                           ("0", False), ("false", False), (" OFF ", False)])
def test_the_kernel_answers_unless_switched_off(value, on):
    # read at import, in a fresh interpreter: built (this module is skipped otherwise),
    # the kernel is the default; FLEXPLAN_COMPILED=0 (false, no, off) is numpy's path
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "FLEXPLAN_COMPILED"}
    if value is not None:
        env["FLEXPLAN_COMPILED"] = value
    out = subprocess.run([sys.executable, "-c",
                          "from flexplan.cable import beam; print(beam.USE_COMPILED)"],
                         env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == str(on)
