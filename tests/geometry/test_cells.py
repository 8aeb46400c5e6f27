"""Cell geometry: the derivative of the fibre-angle cosine (``cell_cos_angle_gradient``)."""

from __future__ import annotations

import numpy as np

from flexplan.geometry.cells import cell_cos_angle, cell_cos_angle_gradient


def test_the_cosine_gradient_matches_central_differences_on_sheared_skewed_cells():
    # two cells of a 3x2 grid, corners moved out of plane and sheared at random
    rng = np.random.default_rng(3)
    grid = np.array([[x, y, 0.0] for y in (0.0, 0.1) for x in (0.0, 0.1, 0.2)])
    P = grid + 0.02 * rng.normal(size=grid.shape)
    cells = [(0, 1, 4, 3), (1, 2, 5, 4)]
    g = cell_cos_angle_gradient(P, cells)
    assert g.shape == (2, 4, 3)
    h = 1e-7
    for i, cell in enumerate(cells):
        for k, corner in enumerate(cell):
            for a in range(3):
                up, down = P.copy(), P.copy()
                up[corner, a] += h
                down[corner, a] -= h
                fd = (cell_cos_angle(up, cells)[i] - cell_cos_angle(down, cells)[i]) / (2 * h)
                assert abs(g[i, k, a] - fd) < 1e-6 * max(1.0, abs(fd))
    # a rigid motion changes no angle: the gradient is orthogonal to translations
    np.testing.assert_allclose(g.sum(axis=1), 0.0, atol=1e-12)


def test_no_cells_no_gradient():
    assert cell_cos_angle_gradient(np.zeros((2, 3)), []).shape == (0, 4, 3)
