"""Kinematic mapping (fishnet draping): invariants, the paper's Table A.1 and 2D targets.

Sources: Krogh, Sherwood & Jakobsen (2019), Sec. 2.2, Sec. 3.2 and Appendix A (Eq. 7, 8,
Table A.1); DESIGN.md §4 (which generator variant and origins reproduce Table A.1) and §7
(the 2D targets at x = 74.2 mm and 147.6 mm).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from flexplan.errors import GeometryError, InputError
from flexplan.geometry import Fishnet, drape_net, gripper_targets

from . import dome_mold, eq7_mold, eq8_mold, flat_mold, saddle_mold

PITCH = 0.150  # gripper grid pitch [m], paper Sec. 2.3

# Table A.1 of the paper: target (i, j) -> [x, y, z] m; i along x, j along y, from 1.
TABLE_A1 = {
    1: {(1, 1): (0.1477, 0.0522, 0.1832), (2, 1): (0.2948, 0.0522, 0.1577),
        (1, 2): (0.1502, 0.1992, 0.1707), (2, 2): (0.2961, 0.1984, 0.1357)},
    2: {(1, 1): (0.0956, 0.0504, 0.1755), (2, 1): (0.2440, 0.0528, 0.1720),
        (1, 2): (0.1081, 0.1967, 0.1800), (2, 2): (0.2539, 0.1979, 0.1450),
        (3, 1): (0.3877, 0.0608, 0.1303), (3, 2): (0.4017, 0.2084, 0.1270)},
}
# DESIGN.md §4: origin fabric point from gripper (1,1) [m], where it is placed [m], and a
# fabric extent covering the grippers and the origin [m].
EXAMPLES = {
    1: {"origin_fabric": (0.075, 0.075), "origin_xy": (0.2250, 0.1270),
        "extent": (0.0, 0.15, 0.0, 0.15)},
    2: {"origin_fabric": (0.125, 0.200), "origin_xy": (0.2300, 0.2429),
        "extent": (0.0, 0.30, 0.0, 0.20)},
}


def gripper_uv(example: int) -> tuple[list[tuple[int, int]], np.ndarray]:
    """Gripper indices and their fabric points ``(N, 2)`` [m], gripper (1,1) at (0, 0)."""
    ids = list(TABLE_A1[example])
    return ids, np.array([[PITCH * (i - 1), PITCH * (j - 1)] for i, j in ids])


def example_targets(example: int, step: float = 0.005, **kw) -> np.ndarray:
    net = drape_net(eq8_mold(), step=step, **{**EXAMPLES[example], **kw})
    return gripper_targets(net, gripper_uv(example)[1])


# -- flat mold -------------------------------------------------------------------------------


@pytest.mark.parametrize("angle_deg", [0.0, 30.0])
def test_flat_mold_gives_a_square_grid_without_shear(angle_deg: float) -> None:
    # extent edges not on the 10 mm lattice from the origin: shorter edge steps
    ext, origin, at = (0.0, 0.203, -0.011, 0.117), (0.1, 0.05), (0.45, 0.4)
    net = drape_net(flat_mold(0.05), extent=ext, origin_fabric=origin, origin_xy=at,
                    drape_angle=np.radians(angle_deg), step=0.01)
    assert net.u[0] == ext[0] and net.u[-1] == ext[1]
    assert net.v[0] == ext[2] and net.v[-1] == ext[3]
    np.testing.assert_allclose(np.diff(net.u)[1:-1], 0.01, rtol=1e-12)
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    du, dv = np.meshgrid(net.u - origin[0], net.v - origin[1], indexing="ij")
    want = np.stack([at[0] + c * du - s * dv, at[1] + s * du + c * dv,
                     np.full_like(du, 0.05)], axis=-1)
    np.testing.assert_allclose(net.nodes, want, atol=1e-13)
    assert net.max_shear() < 1e-12


# -- invariants on curved molds --------------------------------------------------------------

CURVED = {
    "eq8-ex1": (eq8_mold, {"extent": (-0.05, 0.2, -0.05, 0.2), "origin_fabric": (0.075, 0.075),
                           "origin_xy": (0.225, 0.127)}),
    "eq8-ex2-rotated": (eq8_mold, {"extent": (-0.05, 0.3, -0.03, 0.2),
                                   "origin_fabric": (0.125, 0.2), "origin_xy": (0.23, 0.2429),
                                   "drape_angle": np.radians(-5.0)}),
    "saddle": (saddle_mold, {"extent": (0.0, 0.3, 0.0, 0.25), "origin_fabric": (0.15, 0.1),
                             "origin_xy": (0.25, 0.25), "drape_angle": np.radians(20.0)}),
    "dome": (dome_mold, {"extent": (0.0, 0.4, 0.0, 0.3), "origin_fabric": (0.2, 0.15),
                         "origin_xy": (0.31, 0.28), "drape_angle": np.radians(45.0)}),
}


@pytest.fixture(scope="module", params=list(CURVED))
def curved_net(request) -> Fishnet:
    make, kw = CURVED[request.param]
    return drape_net(make(), step=0.007, **kw)


def test_fibre_edges_keep_their_length(curved_net: Fishnet) -> None:
    assert curved_net.max_edge_strain() < 1e-9  # "to 0.1 %"; the solves reach round-off


def test_nodes_lie_on_the_mold(curved_net: Fishnet) -> None:
    assert curved_net.max_surface_distance() < 1e-9
    assert np.all(curved_net.surface.contains(curved_net.nodes.reshape(-1, 2 + 1)[:, :2]))


def test_generators_are_discrete_geodesics(curved_net: Fishnet) -> None:
    """Each generator chord lies in the plane of the surface normal and the previous chord;
    the first chord in the plane of the normal and the drape-angle tangent at the origin."""
    net, (i0, j0) = curved_net, curved_net.origin_index
    s = net.surface
    for line in (net.nodes[:, j0], net.nodes[i0, :]):
        c = np.diff(line, axis=0)
        n = s.normal(line[1:-1, :2])
        coplanar = np.sum(np.cross(c[:-1], c[1:]) * n, axis=1)
        scale = np.linalg.norm(c[:-1], axis=1) * np.linalg.norm(c[1:], axis=1)
        np.testing.assert_allclose(coplanar / scale, 0.0, atol=1e-12)
    o, g, n0 = net.origin, s.gradient(net.origin[None, :2])[0], s.normal(net.origin[None, :2])[0]
    eu = 1 if i0 + 1 < len(net.u) else -1
    ev = 1 if j0 + 1 < len(net.v) else -1
    for turn, nxt in (((1 - eu) * np.pi / 2, net.nodes[i0 + eu, j0]),
                      (ev * np.pi / 2, net.nodes[i0, j0 + ev])):
        d = np.array([np.cos(net.drape_angle + turn), np.sin(net.drape_angle + turn)])
        tangent = np.array([d[0], d[1], g @ d])
        side = np.cross(tangent, n0)
        assert abs(side @ (nxt - o)) / np.linalg.norm(side) < 1e-12
        assert (nxt - o)[:2] @ d > 0


def test_shear_is_90_deg_minus_the_fibre_angle(curved_net: Fishnet) -> None:
    n = curved_net.nodes
    i, j = 3, 2
    eu, ev = n[i + 1, j] - n[i, j], n[i, j + 1] - n[i, j]
    corner = np.pi / 2 - np.arccos(eu @ ev / np.linalg.norm(eu) / np.linalg.norm(ev))
    assert curved_net.shear[i, j] == pytest.approx(corner, abs=2e-3)  # mean of 4 corners
    uc, vc = 0.5 * (curved_net.u[i] + curved_net.u[i + 1]), curved_net.v[j] + 1e-4
    assert curved_net.shear_at(uc, vc) == curved_net.shear[i, j]
    assert curved_net.max_shear() == np.max(np.abs(curved_net.shear))


# -- Table A.1 -------------------------------------------------------------------------------


@pytest.mark.parametrize("example", [1, 2])
def test_table_a1_targets(example: int) -> None:
    """Paper Table A.1 by kinematic mapping with DESIGN.md §4's origins, geodesic
    generators, drape angle 0, 5 mm step. Measured: at most 0.137 mm (Ex. 1) and 0.145 mm
    (Ex. 2) off, per coordinate at most 0.13 mm: the table and the origin are printed to
    0.1 mm."""
    ids, _ = gripper_uv(example)
    got = example_targets(example)
    want = np.array([TABLE_A1[example][k] for k in ids])
    err = np.linalg.norm(got - want, axis=1)
    assert np.all(err < 0.5e-3), dict(zip(ids, np.round(err * 1e3, 3), strict=True))
    assert np.all(np.abs(got - want) < 0.15e-3)


@pytest.mark.parametrize("example", [1, 2])
def test_targets_do_not_depend_on_the_ply_extent(example: int) -> None:
    """Each node depends only on nodes nearer the origin: a larger ply (the 50 mm margins
    of plies/krogh2019-ex*.yaml) and knots on the grippers leave the targets unchanged."""
    uv = gripper_uv(example)[1]
    lo_u, hi_u, lo_v, hi_v = EXAMPLES[example]["extent"]
    big = (lo_u - 0.05, hi_u + 0.05, lo_v - 0.05, max(hi_v, 0.2))
    got = example_targets(example, extent=big, knots=uv)
    np.testing.assert_allclose(got, example_targets(example), atol=1e-12)


@pytest.mark.parametrize("example", [1, 2])
def test_grid_edges_measure_one_pitch_along_the_net(example: int) -> None:
    net = drape_net(eq8_mold(), step=0.005, **EXAMPLES[example])
    ids, uv = gripper_uv(example)
    pos = dict(zip(ids, uv, strict=True))
    for (i, j), (u, v) in pos.items():
        for nb in ((i + 1, j), (i, j + 1)):
            if nb in pos:
                length = net.path_length(u, v, *pos[nb])
                assert length == pytest.approx(PITCH, rel=1e-9)  # asked: 0.1 %


@pytest.mark.parametrize("example", [1, 2])
def test_targets_are_step_independent(example: int) -> None:
    """DESIGN.md §4: results move by at most ~0.05 mm over steps of 2.5-25 mm. Measured
    between 2.5, 5 and 10 mm: at most 0.010 mm (Ex. 1) and 0.015 mm (Ex. 2); 25 mm moves
    them by up to 0.07 mm and 0.10 mm."""
    runs = [example_targets(example, step=h) for h in (0.0025, 0.005, 0.01)]
    spread = max(np.max(np.linalg.norm(a - b, axis=1)) for a in runs for b in runs)
    assert spread < 0.05e-3


# -- lookup and interpolation ----------------------------------------------------------------


def test_off_node_points_are_interpolated_close_to_exact_nodes() -> None:
    """A fabric point between node lines comes out within 0.02 mm of the exact node a net
    with that point as knot gives (bilinear in plan view, lifted onto the mold)."""
    kw = {"extent": (0.0, 0.15, 0.0, 0.15), "origin_fabric": (0.075, 0.075),
          "origin_xy": (0.225, 0.127)}
    uv = np.array([[0.0123, 0.0456], [0.1401, 0.0777], [0.075, 0.1313]])
    coarse = drape_net(eq8_mold(), step=0.01, **kw)
    exact = gripper_targets(drape_net(eq8_mold(), step=0.01, knots=uv, **kw), uv)
    got = gripper_targets(coarse, uv)
    assert np.max(np.linalg.norm(got - exact, axis=1)) < 2e-5
    np.testing.assert_allclose(coarse.surface.vertical_distance(got), 0.0, atol=1e-15)


def test_point_at_is_exact_at_nodes_and_net_is_immutable() -> None:
    net = drape_net(eq8_mold(), step=0.01, **EXAMPLES[1])
    np.testing.assert_array_equal(net.point_at(net.u[3], net.v[7]), net.nodes[3, 7])
    np.testing.assert_array_equal(net.point_at(*EXAMPLES[1]["origin_fabric"]), net.origin)
    with pytest.raises(ValueError, match="read-only"):
        net.nodes[0, 0, 0] = 1.0
    with pytest.raises(GeometryError, match=r"fabric u = 0\.2 m lies outside"):
        gripper_targets(net, [[0.2, 0.0]])


# -- 2D: the strip on the Eq. (7) mold -------------------------------------------------------


def test_2d_targets_at_80_and_160_mm_of_arc() -> None:
    """Paper Sec. 3.2 / DESIGN.md §7: first target at x = 5 mm, the others 80 mm and 160 mm
    of mold arc further, at x = 74.2 mm and 147.6 mm (measured 74.161 and 147.628 mm)."""
    net = drape_net(eq7_mold(), extent=(0.0, 0.16), origin_fabric=0.0, origin_xy=0.005)
    t = gripper_targets(net, [[0.0, 0.0], [0.08, 0.0], [0.16, 0.0]])
    np.testing.assert_allclose(t[:, 0], [0.005, 0.0742, 0.1476], atol=0.1e-3)
    np.testing.assert_array_equal(t[:, 1], 0.0)
    np.testing.assert_allclose(t[:, 2], eq7_mold().height(t[:, :2]), atol=1e-15)
    speed = lambda x: np.sqrt(1.0 + eq7_mold().gradient([[x, 0.0]])[0, 0] ** 2)  # noqa: E731
    for x, arc in zip(t[1:, 0], (0.08, 0.16), strict=True):
        assert quad(speed, 0.005, x, epsabs=1e-14)[0] == pytest.approx(arc, abs=1e-11)
    assert net.max_edge_strain() < 1e-9
    assert net.path_length(0.0, 0.0, 0.16, 0.0) == pytest.approx(0.16, abs=1e-12)


def test_2d_off_node_points_at_exact_arc_and_minus_x() -> None:
    s = eq7_mold()
    net = drape_net(s, extent=(0.0, 0.1), origin_fabric=0.0, origin_xy=0.15, drape_angle=np.pi,
                    step=0.007)
    assert np.all(np.diff(net.nodes[:, 0, 0]) < 0)
    p = net.point_at(0.0333)
    speed = lambda x: np.sqrt(1.0 + s.gradient([[x, 0.0]])[0, 0] ** 2)  # noqa: E731
    assert quad(speed, p[0], 0.15, epsabs=1e-14)[0] == pytest.approx(0.0333, abs=1e-11)


# -- failures --------------------------------------------------------------------------------


def test_leaving_the_domain_names_the_point_direction_and_domain() -> None:
    with pytest.raises(GeometryError, match=r"generator \+u, fabric point \(u, v\) = "
                                            r"\(0\.3050, 0\.0750\) m, leaves the mold's domain"
                                            r".*x in \[0, 0\.45\] m, y in \[0, 0\.45\] m"):
        drape_net(eq8_mold(), extent=(0.0, 0.4, 0.0, 0.15), origin_fabric=(0.075, 0.075),
                  origin_xy=(0.225, 0.127))
    with pytest.raises(GeometryError, match=r"node, fabric point .* leaves the mold's domain"):
        drape_net(saddle_mold(), extent=(0.0, 0.3, 0.0, 0.3), origin_fabric=(0.0, 0.0),
                  origin_xy=(0.25, 0.25), drape_angle=np.radians(45.0))
    with pytest.raises(GeometryError, match="origin"):
        drape_net(eq8_mold(), extent=(0.0, 0.1, 0.0, 0.1), origin_fabric=(0.0, 0.0),
                  origin_xy=(0.5, 0.1))
    with pytest.raises(GeometryError, match=r"u = 0\.2000 m.*0\.1765 m of arc away at x = 0\.16"):
        drape_net(eq7_mold(), extent=(0.0, 0.2), origin_fabric=0.0, origin_xy=0.005)


def test_bad_arguments() -> None:
    kw = {"extent": (0.0, 0.15, 0.0, 0.15), "origin_xy": (0.225, 0.127)}
    with pytest.raises(InputError, match="unknown generators"):
        drape_net(eq8_mold(), origin_fabric=(0.0, 0.0), generators="spiral", **kw)
    with pytest.raises(InputError, match=r"u0 = 0\.2 m lies outside the extent"):
        drape_net(eq8_mold(), origin_fabric=(0.2, 0.0), **kw)
    with pytest.raises(InputError, match="step"):
        drape_net(eq8_mold(), origin_fabric=(0.0, 0.0), step=0.0, **kw)
    net = drape_net(eq8_mold(), origin_fabric=(0.0, 0.0), step=0.01, **kw)
    with pytest.raises(ValueError, match="one fibre line"):
        net.path_length(0.0, 0.0, 0.1, 0.1)


# -- the KinDrape variant --------------------------------------------------------------------


def test_shear_min_generators_zero_strip_shear_and_miss_table_a1() -> None:
    """KinDrape's shear-minimising strips (DESIGN.md §4: an option, it misses Table A.1).
    Measured, Example 1 at 10 mm: 3.4-3.5 mm off Table A.1."""
    net = drape_net(eq8_mold(), step=0.01, generators="shear-min", **EXAMPLES[1])
    i0, j0 = net.origin_index
    assert net.max_edge_strain() < 1e-9
    assert net.max_surface_distance() < 1e-9
    np.testing.assert_allclose(net.shear[:, j0], 0.0, atol=1e-9)  # the u-arm strips
    np.testing.assert_allclose(net.shear[i0, :], 0.0, atol=1e-9)  # the v-arm strips
    ids, uv = gripper_uv(1)
    err = np.linalg.norm(gripper_targets(net, uv) - np.array([TABLE_A1[1][k] for k in ids]),
                         axis=1)
    assert np.all((err > 2e-3) & (err < 8e-3))
