"""The joint Newton's stacked systems (``PlyModel._joint_residual`` /
``_joint_jacobian``): a system with no moment entries."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from flexplan.cable.ply_model import PlyModel


def test_a_residual_without_moment_entries_keeps_its_length_rows():
    # every edge span taut: no moment entry, only the length rows of slack diagonals.
    # bincount of no entries is int64 whatever its weights: the rows were truncated
    # (0.61 -> 0: Newton saw a converged length and stopped on a span 1.8x too long)
    empty_i, empty_f = np.zeros(0, dtype=np.intp), np.zeros(0)
    pat = SimpleNamespace(m=3, rows=np.array([0, 1]), r_index=empty_i, r_moment=empty_i,
                          r_sign=empty_f, r_dir=empty_i)
    r_log = np.array([0.6135967353384313, -37.8])
    R = PlyModel._joint_residual(pat, r_log, np.zeros((2, 2)), np.ones((2, 2)), 1)
    assert R.dtype == float
    np.testing.assert_array_equal(R, [[0.6135967353384313, -37.8, 0.0]])
    # the Jacobian likewise: its diagonal from the sensitivities, not truncated
    pat_j = SimpleNamespace(m=2, diag=np.array([0, 3]), j_index=empty_i, j_sens=empty_i,
                            j_sign=empty_f, j_a=empty_i, j_b=empty_i)
    sens = np.zeros((9, 2))
    sens[0] = [0.37, 2.5]
    J = PlyModel._joint_jacobian(pat_j, sens, np.zeros(2, dtype=bool), np.ones((2, 2)), 1)
    np.testing.assert_array_equal(J, [[[0.37, 0.0], [0.0, 2.5]]])
