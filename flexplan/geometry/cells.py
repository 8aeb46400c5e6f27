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
    c = np.asarray(cells, dtype=np.intp)
    # corners 0 1 2 3 0 1 -> edges e_k = p_(k+1) - p_k, k = 0..4 (e_4 = e_0); the angle at
    # corner k+1 has the chords e_(k+1) and -e_k, so its cosine is -e_k.e_(k+1) / |e_k||e_(k+1)|
    p = np.take(positions, c.take(_RING, axis=1), axis=0)  # (n, 6, 3)
    e = p[:, 1:] - p[:, :-1]  # (n, 5, 3)
    length = np.sqrt(np.einsum("ijk,ijk->ij", e, e))  # (n, 5)
    dot = np.einsum("ijk,ijk->ij", e[:, :4], e[:, 1:])  # (n, 4): e_k . e_(k+1)
    r = dot / (length[:, :4] * length[:, 1:])  # minus the cosines at corners 1, 2, 3, 0
    return 0.25 * ((r[:, 0] - (r[:, 3] + r[:, 1])) + r[:, 2])


def cell_cos_angle_gradient(positions: FloatArray, cells: list[tuple[int, int, int, int]]
                            ) -> FloatArray:
    """Derivative of ``cell_cos_angle`` with respect to the positions of each cell's four
    corners, ``(n_cells, 4, 3)`` [1/m]: entry ``[i, k]`` is d cos_i / d (corner k of cell i).

    With r_k = e_k.e_(k+1) / (|e_k| |e_(k+1)|): dr_k/de_k = e_(k+1) / (|e_k| |e_(k+1)|) -
    r_k e_k / |e_k|^2 (and symmetrically for e_(k+1)); e_k = p_(k+1) - p_k.
    """
    if not cells:
        return np.zeros((0, 4, 3))
    c = np.asarray(cells, dtype=np.intp)
    p = np.take(positions, c.take(_RING, axis=1), axis=0)  # (n, 6, 3)
    e = p[:, 1:] - p[:, :-1]  # (n, 5, 3)
    length = np.sqrt(np.einsum("ijk,ijk->ij", e, e))  # (n, 5)
    dot = np.einsum("ijk,ijk->ij", e[:, :4], e[:, 1:])
    ll = length[:, :4] * length[:, 1:]
    r = dot / ll
    a = np.array([0.25, -0.25, 0.25, -0.25])[None, :, None]  # cos = sum a_k r_k
    ek, ek1 = e[:, :4], e[:, 1:]
    d_ek = a * (ek1 / ll[:, :, None] - r[:, :, None] * ek / (length[:, :4, None] ** 2))
    d_ek1 = a * (ek / ll[:, :, None] - r[:, :, None] * ek1 / (length[:, 1:, None] ** 2))
    g_e = np.zeros_like(e)
    g_e[:, :4] += d_ek
    g_e[:, 1:] += d_ek1
    g_p = np.zeros_like(p)  # ring slots: e_k = p_(k+1) - p_k
    g_p[:, 1:] += g_e
    g_p[:, :-1] -= g_e
    g_p[:, :2] += g_p[:, 4:]  # slots 4 and 5 are corners 0 and 1 again
    return g_p[:, :4]


#: Corner indices of a cell's closed ring of edges, plus the first edge again.
_RING = np.array([0, 1, 2, 3, 0, 1])


def cell_shear(positions: FloatArray, cells: list[tuple[int, int, int, int]]) -> FloatArray:
    """Shear angle (90 deg minus the fibre angle) of every cell, ``(n_cells,)`` [rad]."""
    return np.arcsin(np.clip(cell_cos_angle(positions, cells), -1.0, 1.0))


def diagonal_lengths(cos_theta: FloatArray, a: float, b: float) -> tuple[FloatArray, FloatArray]:
    """Fabric lengths [m] of the diagonals corner0-corner2 and corner1-corner3 of cells with
    edge lengths ``a``, ``b`` [m] and fibre angle cosine ``cos_theta`` (parallelogram)."""
    s = a * a + b * b
    d = 2.0 * a * b * cos_theta
    return np.sqrt(s + d), np.sqrt(np.maximum(s - d, 0.0))
