"""The cable ply model (paper Sec. 3): assembly, symmetry, contact, diagonals, Sec. 5.2."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexplan.cable.advance import commit_contact, contact_segments
from flexplan.cable.contact import ContactState
from flexplan.cable.ply_model import PlyModel
from flexplan.config import load_problem
from flexplan.geometry.polynomial import PolynomialSurface
from flexplan.ply import GripperGrid, Material, Ply
from flexplan.simulate import state_from_json, state_to_json

MAT_3D = Material(EI=9e-5, mg=12.26, thickness=3e-4, areal_density=0.314,
                  locking_angle=math.radians(45))  # paper Sec. 3.4
MAT_2D = Material(EI=1e-5, mg=12.0, thickness=3e-4, areal_density=0.314,
                  locking_angle=math.radians(45))  # paper Sec. 3.2


def flat(dim: int, z: float = 0.0) -> PolynomialSurface:
    return PolynomialSurface({(0, 0): z}, (-1.0, 1.0), None if dim == 2 else (-1.0, 1.0))


def ply(nx: int, ny: int, pitch: float = 0.15, mat: Material = MAT_3D) -> Ply:
    grid = GripperGrid(nx=nx, ny=ny, pitch_x=pitch, pitch_y=pitch, diameter=0.04,
                       max_tilt=math.radians(40))
    return Ply(name="t", size_x=(nx - 1) * pitch, size_y=(ny - 1) * pitch if ny > 1 else 0.0,
               corner_uv=(0.0, 0.0), material=mat, grid=grid)


def level_grid(p: Ply, spacing: float, z: float) -> np.ndarray:
    g = p.grid
    return np.array([((i - 1) * spacing, (j - 1) * spacing, z) for i, j in g.index])


def moment_residual(model: PlyModel, ev) -> np.ndarray:
    """Net bending moment of the edge spans at every free gripper [N m], re-solved here with
    ``solve_shape`` from each span's ends, H and end slopes, and summed with this test's own
    sign convention (the moment EI z'' acts against the span's direction at its start)."""
    from flexplan.cable.beam import solve_shape

    lay = ev.layout
    out = np.zeros((model.grid.count, 2))
    for i in np.flatnonzero(lay.edge & ~ev.replaced[: len(lay.edge)]):
        a, b = ev.ends[i]
        d = b[:2] - a[:2]
        span = np.linalg.norm(d)
        d /= span
        q = model.material.mg * np.hypot(span, b[2] - a[2]) / span
        sh = solve_shape([span], [b[2] - a[2]], [q], model.material.EI, [ev.H[i]],
                         [ev.end_slopes[i, 0]], [ev.end_slopes[i, 1]],
                         [lay.is_fixed[i, 0]], [lay.is_fixed[i, 1]])
        m = sh.end_moments()[0]
        for e, sign in ((0, -1.0), (1, 1.0)):
            g = lay.grip[i, e]
            if g >= 0 and not lay.is_fixed[i, e]:
                out[g] += sign * m[e] * d
    return out


def test_symmetric_strip_gives_symmetric_shape():
    """A symmetric 3-gripper strip over a flat mold hangs symmetrically (2D, paper Sec. 3.2)."""
    p = ply(3, 1, pitch=0.08, mat=MAT_2D)
    model = PlyModel(p, flat(2))
    P = np.array([[0.0, 0, 0.06], [0.075, 0, 0.06], [0.15, 0, 0.06]])
    ev = model.evaluate(P)
    assert ev.converged
    assert ev.H[0] == pytest.approx(ev.H[1], rel=1e-9)
    assert ev.tilt[0, 0] == pytest.approx(-ev.tilt[2, 0], abs=1e-9)
    assert abs(ev.tilt[1, 0]) < 1e-9
    left, right = ev.points[0], ev.points[1][::-1]
    np.testing.assert_allclose(left[:, 2], right[:, 2], atol=1e-10)
    np.testing.assert_allclose(left[:, 0], 0.15 - right[:, 0], atol=1e-10)


def test_symmetric_grid_gives_mirror_shape():
    """A 2x2 grid with the shape mirrored about x = 0.074: cables mirror too."""
    p = ply(2, 2)
    model = PlyModel(p, flat(3))
    P = level_grid(p, 0.148, 0.05)
    ev = model.evaluate(P)
    assert ev.converged
    tilt = ev.tilt
    np.testing.assert_allclose(tilt[0], [-tilt[1, 0], tilt[1, 1]], atol=1e-9)
    np.testing.assert_allclose(tilt[0], [tilt[2, 0], -tilt[2, 1]], atol=1e-9)
    z_all = np.sort(ev.points[~ev.replaced][:, :, 2].ravel())
    mirrored = ev.points[~ev.replaced].copy()
    mirrored[:, :, 0] = 0.148 - mirrored[:, :, 0]
    # every mirrored sample lies on some sampled cable of the original (same z set)
    np.testing.assert_allclose(np.sort(mirrored[:, :, 2].ravel()), z_all, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_rigid_motion_moves_the_shape_rigidly(dim):
    """Translating every support (and, in 3D, turning them about z) moves the shape alike."""
    p = ply(3, 1, 0.08, MAT_2D) if dim == 2 else ply(3, 2)
    model = PlyModel(p, flat(dim, -1.0))
    if dim == 2:
        P = np.array([[0.0, 0, 0.06], [0.074, 0, 0.065], [0.15, 0, 0.055]])
        shift, turn = np.array([0.031, 0.0, -0.012]), 0.0
    else:
        P = level_grid(p, 0.148, 0.05)
        P[1, 2] += 0.01
        shift, turn = np.array([0.031, -0.02, 0.007]), math.radians(33)
    c, s = math.cos(turn), math.sin(turn)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    ev0 = model.evaluate(P)
    ev1 = PlyModel(p, flat(dim, -1.0)).evaluate(P @ R.T + shift)
    np.testing.assert_allclose(ev1.H, ev0.H, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(ev1.points, ev0.points @ R.T + shift, atol=1e-9)


def test_free_grippers_balance_their_moments():
    """Moment balance at every freely tilting gripper (ply_model docs), checked from the
    sampled shapes by finite differences."""
    p = ply(3, 2)
    model = PlyModel(p, flat(3))
    P = level_grid(p, 0.146, 0.08)
    P[4, 2] += 0.02
    P[1, 0] += 0.003
    ev = model.evaluate(P)
    assert ev.converged
    res = moment_residual(model, ev)
    scale = model.material.EI / 0.15  # moment of a curvature 1/L
    assert np.max(np.abs(res)) < 1e-8 * scale


def test_taut_spans_carry_no_reaction():
    """A taut span is an inextensible chord whose tension the model does not determine
    (any large H hangs it straight; the warm joint Newton uses ``TAUT_H``): reactions
    leave it out. A 3-gripper strip, its first span pulled taut at a 30 deg incline:
    the first gripper carries nothing, and the vertical reactions sum to the weight the
    slack span carries, q L = mg x its chord (Eq. 1: F' = q), in both the first (nested)
    evaluation and a warm one."""
    p = ply(3, 1, pitch=0.08, mat=MAT_2D)
    model = PlyModel(p, flat(2, -1.0))
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    chord = 0.08 * (1.0 + 1e-6)  # just longer than the fabric: taut
    P = np.array([[0.0, 0, 0.06], [chord * c, 0, 0.06 + chord * s],
                  [chord * c + 0.07, 0, 0.06 + chord * s]])
    for k in range(3):  # the first from scratch, then warm starts 1 um apart
        ev = model.evaluate(P + np.array([0.0, 0.0, 1e-6 * k]) * (np.arange(3) == 2)[:, None])
        assert ev.converged
        assert ev.taut[0] and not ev.taut[1]
        R = ev.reactions(3)
        assert np.all(np.isfinite(R))
        np.testing.assert_allclose(R[0], 0.0, atol=1e-12)
        a, b = ev.ends[1]
        weight = MAT_2D.mg * np.linalg.norm(b - a)
        assert R[:, 2].sum() == pytest.approx(weight, rel=1e-9)
        assert np.all(ev.end_shears[0] == 0.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_nested_moment_jacobian_matches_central_differences(dim):
    """The nested solve's Newton system (``_moment_system``): the Jacobian of the free
    grippers' moment residual with respect to their tilts (each span's H following its
    length constraint) against central differences of the residual, and the residual the
    same with and without the Jacobian (the line search asks for the residual alone)."""
    if dim == 3:
        p, surf = ply(3, 2), flat(3)
        P = level_grid(p, 0.146, 0.08)
        P[4, 2] += 0.02
        P[1, 0] += 0.003
    else:
        p, surf = ply(3, 1, 0.1, MAT_2D), flat(2, -1.0)
        P = np.array([[0.0, 0, 0.05], [0.095, 0, 0.03], [0.19, 0, 0.06]])
    model = PlyModel(p, surf)
    state = ContactState()
    lay = model.layout(state)
    lengths = model.cable_lengths(model.evaluate(P).cell_cos, state)
    _, fabric, span, direction, rise = model._span_geometry(lay, P, lengths)
    free_end = lay.is_fixed.copy()
    unknown = [int(g) for g in lay.free_grippers]
    k = 2 if dim == 3 else 1
    rng = np.random.default_rng(3)
    tilt = np.zeros((p.grid.count, 2))
    tilt[:, :k] = rng.uniform(-0.2, 0.2, size=(p.grid.count, k))

    def residual(t):
        R, J, _ = model._moment_system(lay, t, span, rise, fabric, direction, free_end, None,
                                       unknown, jacobian=False)
        assert J is None
        return R

    R, J, _ = model._moment_system(lay, tilt, span, rise, fabric, direction, free_end, None,
                                   unknown)
    np.testing.assert_array_equal(residual(tilt), R)
    h = 1e-6
    fd = np.empty_like(J)
    for c, (g, comp) in enumerate((g, comp) for g in unknown for comp in range(k)):
        tp, tm = tilt.copy(), tilt.copy()
        tp[g, comp] += h
        tm[g, comp] -= h
        fd[:, c] = (residual(tp) - residual(tm)) / (2 * h)
    scale = np.max(np.abs(J))
    assert scale > 0
    np.testing.assert_allclose(J, fd, rtol=0, atol=1e-6 * scale)


def test_tilt_limit_is_enforced():
    """A strip whose middle gripper sits far below its neighbours would need > 40 deg tilt
    at the ends; the prescribed-slope condition holds them at the limit (paper Sec. 3.1)."""
    p = ply(3, 1, 0.08, MAT_2D)
    model = PlyModel(p, flat(2, -1.0))
    P = np.array([[0.0, 0, 0.06], [0.04, 0, 0.0], [0.08, 0, 0.06]])
    ev = model.evaluate(P)
    assert ev.max_tilt <= math.radians(40) + 1e-9


def test_diagonals_meet_after_postprocessing():
    """Fig. 11: the lower diagonal is re-hung from its grippers to the midpoint of the higher
    one; the two halves share that point and each has half the diagonal's fabric."""
    p = ply(2, 2)
    model = PlyModel(p, flat(3, -1.0))
    P = level_grid(p, 0.140, 0.05)
    P[3, 2] += 0.012  # lift a corner: the diagonals no longer meet by themselves
    P[3, 0] += 0.004
    ev = model.evaluate(P)
    assert not ev.taut.any()
    rep = np.flatnonzero(ev.replaced)
    assert len(rep) == 1
    halves = np.arange(len(ev.replaced) - 2, len(ev.replaced))
    mid_a, mid_b = ev.points[halves[0], -1], ev.points[halves[1], 0]
    np.testing.assert_allclose(mid_a, mid_b, atol=1e-12)
    hi = next(i for i in range(len(ev.layout.edge)) if not ev.layout.edge[i]
              and not ev.replaced[i] and i not in halves)
    s_hi = ev.s[hi] - ev.s[hi, 0]
    mid = np.array([np.interp(0.5 * ev.fabric[hi], s_hi, ev.points[hi, :, k]) for k in range(3)])
    np.testing.assert_allclose(mid_a, mid, atol=1e-12)
    np.testing.assert_allclose(ev.fabric[halves], 0.5 * ev.fabric[rep[0]], rtol=1e-12)
    for i in halves:
        arc = np.sum(np.linalg.norm(np.diff(ev.points[i], axis=0), axis=1))
        assert arc == pytest.approx(ev.fabric[i], rel=2e-3)  # polyline of 33 samples


def test_diagonal_lengths_follow_the_cell_shear():
    """Parallelogram cell (paper Sec. 3.3): d^2 = a^2 + b^2 +- 2ab cos(theta)."""
    from flexplan.geometry.cells import cell_cos_angle, diagonal_lengths

    a = b = 0.15
    theta = math.radians(70)
    P = np.array([[0, 0, 0], [a, 0, 0], [a + b * math.cos(theta), b * math.sin(theta), 0],
                  [b * math.cos(theta), b * math.sin(theta), 0]])
    cos = cell_cos_angle(P, [(0, 1, 2, 3)])
    assert cos[0] == pytest.approx(math.cos(theta), abs=1e-12)
    d02, d13 = diagonal_lengths(cos, a, b)
    assert d02[0] == pytest.approx(np.linalg.norm(P[2] - P[0]), rel=1e-12)
    assert d13[0] == pytest.approx(np.linalg.norm(P[3] - P[1]), rel=1e-12)


def _lowered_strip():
    p = ply(3, 1, 0.08, MAT_2D)
    surface = flat(2, 0.0)
    model = PlyModel(p, surface)
    P = np.array([[0.0, 0, 0.03], [0.075, 0, 0.03], [0.15, 0, 0.03]])
    state = ContactState()
    for _ in range(40):
        ev = model.evaluate(P, state)
        if ev.gap.min() < 3e-4:
            break
        P[:, 2] -= 0.001
    return model, P, state, ev


def test_contact_splitting_conserves_fabric():
    """Fig. 8: the portion within ConTol is fixed and the cable splits into sub-cables; the
    fabric of the sub-cables plus that of the contact intervals is the cable's length."""
    model, P, state, ev = _lowered_strip()
    commit = commit_contact(model, state, ev, con_tol=3e-4, grp_tol=3.5e-4)
    new = commit.state
    assert new.intervals, "the strip must have touched"
    ev2 = model.evaluate(P, new)
    for k, cable in enumerate(model.cables):
        spans = ev2.fabric[(ev2.layout.cable == k) & ~ev2.replaced]
        laid = sum(iv.s1 - iv.s0 for iv in new.on_cable(k))
        assert spans.sum() + laid == pytest.approx(cable.length, abs=1e-12)
    assert len(contact_segments(model, new)) == len(commit.segments) >= 1
    for iv in new.intervals:  # laid on the mold
        assert iv.p0[2] == pytest.approx(0.0, abs=1e-12)
        assert iv.p1[2] == pytest.approx(0.0, abs=1e-12)


def test_contact_state_round_trips_through_json():
    model, P, state, ev = _lowered_strip()
    new = commit_contact(model, state, ev, con_tol=3e-4, grp_tol=3.5e-4).state
    back = state_from_json(model, state_to_json(model, new), "x")
    assert back == new
    np.testing.assert_allclose(model.evaluate(P, back).points, model.evaluate(P, new).points)


def test_a_contact_state_hashes_by_its_fields_alone():
    # the hash is computed once and kept (the ply model's caches look states up dozens of
    # times per evaluation): equal states hash equal whether or not one was hashed
    # before, through JSON and pickling, and the kept hash is no field
    import pickle
    from dataclasses import asdict, fields, replace

    model, _, state, ev = _lowered_strip()
    new = commit_contact(model, state, ev, con_tol=3e-4, grp_tol=3.5e-4).state
    fresh = hash((new.placed, new.placed_at, new.intervals, new.frozen_lengths))
    assert hash(new) == fresh and hash(new) == fresh
    back = state_from_json(model, state_to_json(model, new), "x")
    copied = pickle.loads(pickle.dumps(new))
    assert hash(back) == hash(new) == hash(copied) and back == new == copied
    assert {new: 1}[back] == 1
    assert [f.name for f in fields(new)] == list(asdict(new))
    moved = replace(new, intervals=new.intervals[:-1])
    assert moved != new and hash(moved) == hash((moved.placed, moved.placed_at,
                                                 moved.intervals, moved.frozen_lengths))


def test_validation_setup_sag(capsys):
    """Paper Sec. 5.2 / Fig. 16(a): a 300 x 150 mm ply on a 3x2 grid at 148 mm spacing,
    40 mm above the flat mold. The paper reports only that the cable model's maximum vertical
    displacement exceeds the FE model's by 2.5 mm; we report ours and check it against the
    inextensible-parabola estimate of each cable (edge: sqrt(3 L dL / 8) ~ 10.6 mm,
    diagonal ~ 14.9 mm), which bending stiffness can only reduce."""
    problem = load_problem("molds/flat-parallelogram.yaml", "plies/krogh2019-validation.yaml")
    from flexplan.targets import compute_targets, start_positions

    t = compute_targets(problem)
    P = start_positions(problem, t, 0)
    model = PlyModel(problem.ply, problem.surface)
    ev = model.evaluate(P)
    sag = float(P[:, 2].max() - ev.points[:, :, 2].min())
    edge_est = math.sqrt(3 * 0.150 * 0.002 / 8)
    diag_est = math.sqrt(3 * math.hypot(0.15, 0.15) * (math.hypot(0.15, 0.15)
                                                       - math.hypot(0.148, 0.148)) / 8)
    with capsys.disabled():
        print(f"\nSec. 5.2 set-up: max sag {sag * 1e3:.2f} mm below the grippers "
              f"(parabola estimates: edge {edge_est * 1e3:.1f} mm, diagonal "
              f"{diag_est * 1e3:.1f} mm); lowest point {ev.points[:, :, 2].min() * 1e3:.1f} mm "
              "above the mold")
    assert 0.5 * edge_est < sag < 1.05 * diag_est
    assert ev.points[:, :, 2].min() > 0.0  # still clear of the mold, as in Fig. 16(a)
