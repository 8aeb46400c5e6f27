"""Geometry of the gripper grid's unit cells: fibre angle, shear, diagonal lengths."""

from __future__ import annotations

import numpy as np

from flexplan.geometry.surface import FloatArray


def cell_cos_angle(positions: FloatArray, cells: list[tuple[int, int, int, int]]) -> FloatArray:
    """Cosine of the fibre angle of every cell from its corner chords, ``(n_cells,)`` [-].

    Parallelogram assumption: the angle at corners 0 and 2 is theta, at 1 and 3 pi - theta;
    the four estimates are averaged.
    """
    if not cells:
        return np.zeros(0)
    c = np.asarray(cells)
    p = positions[c]  # (n, 4, 3)

    def cos_at(k: int, m: int, n: int) -> FloatArray:
        u = p[:, m] - p[:, k]
        v = p[:, n] - p[:, k]
        return np.einsum("ij,ij->i", u, v) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))

    return 0.25 * (cos_at(0, 1, 3) + cos_at(2, 3, 1) - cos_at(1, 2, 0) - cos_at(3, 0, 2))


def cell_shear(positions: FloatArray, cells: list[tuple[int, int, int, int]]) -> FloatArray:
    """Shear angle (90 deg minus the fibre angle) of every cell, ``(n_cells,)`` [rad]."""
    return np.arcsin(np.clip(cell_cos_angle(positions, cells), -1.0, 1.0))


def diagonal_lengths(cos_theta: FloatArray, a: float, b: float) -> tuple[FloatArray, FloatArray]:
    """Fabric lengths [m] of the diagonals corner0-corner2 and corner1-corner3 of cells with
    edge lengths ``a``, ``b`` [m] and fibre angle cosine ``cos_theta`` (parallelogram)."""
    s = a * a + b * b
    d = 2.0 * a * b * cos_theta
    return np.sqrt(s + d), np.sqrt(np.maximum(s - d, 0.0))
