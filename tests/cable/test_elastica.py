"""The linearised cable of Eq. (1) against the full nonlinear elastica with self-weight.

Paper Sec. 3.1: Eq. (1) linearises the Euler elastica "assuming small sag (less than 1/4
of the span)", with the weight spread on the horizontal projection, q = mg / cos(theta).
The reference here is the inextensible elastica in arc length s, solved independently
with ``scipy.integrate.solve_bvp``:

    x' = cos(phi),  z' = sin(phi),  EI phi'' = H sin(phi) - (V0 + mg s) cos(phi),

with H and V0 (the end forces) unknown, weight mg per unit *arc* length, the same
supports, the same fabric length and the same end conditions (phi = atan(slope) at a
clamped end, phi' = 0 at a pinned one).

Error estimate. Eq. (1) drops, relative to the terms it keeps, the factor
(1 + z'^2)^(-3/2) ~ 1 - 3/2 z'^2 of the curvature and replaces the weight on the arc,
mg sqrt(1 + z'^2) per horizontal length, by mg / cos(theta): both relative errors are of
order s^2, s the largest slope. The resulting shape error is a fraction of the sag times
s^2; the test asserts Hausdorff distance <= 0.15 sag s^2.

Measured (span 100 mm, EI = 9e-5 N m^2, mg = 12.26 N/m, paper Sec. 3.4; clamped ends are
horizontal; Hausdorff distance d of the two curves, largest vertical difference dz at
equal x, H of Eq. (1) and of the elastica):

    ends     rise   sag     s_max  d/span   dz/span  d/(sag s^2)  H_lin   H_ela [N]
    pinned   0      L/10    0.35   4.1e-4   3.9e-4   0.033        1.457   1.485
    pinned   0      L/4     0.85   5.1e-3   6.3e-3   0.028        0.534   0.603
    clamped  0      L/10    0.32   5.5e-4   5.6e-4   0.055        0.940   0.980
    clamped  0      L/4     0.77   6.0e-3   7.4e-3   0.040        0.152   0.273
    pinned   0.3 L  L/10    0.66   2.0e-3   2.3e-3   0.047        1.525   1.555
    pinned   0.3 L  L/4     1.15   1.3e-2   1.8e-2   0.039        0.561   0.622
    clamped  0.3 L  L/10    0.63   3.7e-3   4.3e-3   0.095        1.024   1.103
    clamped  0.3 L  L/4     1.08   2.2e-2   3.1e-2   0.074        0.179   0.313

So the shape is good to 0.05 % of the span at sag L/10 on level supports and to ~2 % at
the paper's limit L/4 with tilted supports, while H itself is far less accurate at large
sag (up to 45 % low for clamped ends at L/4): the forces of Eq. (1) should be read as
indicative where the sag is large.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_bvp
from scipy.optimize import brentq
from scipy.spatial import cKDTree

from flexplan.cable import CableShape, solve_length, solve_shape

EI = 9e-5  # [N m^2], paper Sec. 3.4
MG = 12.26  # [N/m]
SPAN = 0.1  # [m]


def _sag(shape: CableShape) -> float:
    x, z = shape.sample(2001)
    return float(np.max(shape.rise[0] * x[0] / shape.span[0] - z[0]))


def _arc_parametrised(shape: CableShape, m: int = 2001):
    """s, x, z, phi, phi' of a linear shape along its arc length."""
    x, z = shape.sample(m)
    zp, zpp = shape.dz(x, 1)[0], shape.dz(x, 2)[0]
    ds = np.sqrt(1.0 + zp**2)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(x[0]))])
    return s, x[0], z[0], np.arctan(zp), zpp / ds**3


def _elastica(rise, length, slope0, slope1, free0, free1, guess: CableShape):
    """Inextensible elastica with weight MG per arc length through (0, 0), (SPAN, rise)."""
    s, x, z, phi, kappa = _arc_parametrised(guess)
    s = s * length / s[-1]

    def rhs(t, y, p):
        H, V0 = p
        moment = (H * np.sin(y[2]) - (V0 + MG * t) * np.cos(y[2])) / EI
        return np.vstack([np.cos(y[2]), np.sin(y[2]), y[3], moment])

    def bc(ya, yb, p):
        end0 = ya[3] if free0 else ya[2] - np.arctan(slope0)
        end1 = yb[3] if free1 else yb[2] - np.arctan(slope1)
        return np.array([ya[0], ya[1], yb[0] - SPAN, yb[1] - rise, end0, end1])

    pick = np.linspace(0, s.size - 1, 201).astype(int)
    p0 = [float(guess.H[0]), -float(guess.end_shears()[0, 0])]
    sol = solve_bvp(rhs, bc, s[pick], np.vstack([x, z, phi, kappa])[:, pick], p=p0,
                    tol=1e-8, max_nodes=100_000)
    assert sol.status == 0, sol.message
    return sol


def _hausdorff(p: np.ndarray, q: np.ndarray) -> float:
    return max(cKDTree(q).query(p)[0].max(), cKDTree(p).query(q)[0].max())


@pytest.mark.parametrize("rise_frac", [0.0, 0.3])
@pytest.mark.parametrize("free", [True, False], ids=["pinned", "clamped"])
@pytest.mark.parametrize("sag_frac", [0.1, 0.25])
def test_linear_cable_against_nonlinear_elastica(rise_frac, free, sag_frac):
    """Shape of Eq. (1) vs the elastica at the same fabric length (paper Sec. 3.1; the
    measured numbers are in the module docstring)."""
    rise = rise_frac * SPAN
    q = MG / np.cos(np.arctan2(rise, SPAN))  # paper: load on the horizontal projection
    target = sag_frac * SPAN

    def sag_error(H):
        return _sag(solve_shape(SPAN, rise, q, EI, H, 0.0, 0.0, free, free)) - target

    h_sag = brentq(sag_error, 1e-4, 100.0, xtol=1e-14)
    length = solve_shape(SPAN, rise, q, EI, h_sag, 0.0, 0.0, free, free).length()[0]
    lin = solve_length(SPAN, rise, q, EI, length, 0.0, 0.0, free, free)
    assert lin.ok[0] and abs(lin.H[0] / h_sag - 1) < 1e-8
    shape = lin.shape

    ela = _elastica(rise, length, 0.0, 0.0, free, free, shape)
    ye = ela.sol(np.linspace(0.0, length, 4001))
    x, z = shape.sample(4001)
    d = _hausdorff(np.column_stack([ye[0], ye[1]]), np.column_stack([x[0], z[0]]))
    dz = np.max(np.abs(np.interp(x[0], ye[0], ye[1]) - z[0]))
    s_max = float(np.max(np.abs(shape.dz(x, 1))))
    print(f"\n{'pinned' if free else 'clamped'} rise={rise_frac}L sag={sag_frac}L "
          f"s_max={s_max:.2f} hausdorff/span={d / SPAN:.2e} dz/span={dz / SPAN:.2e} "
          f"d/(sag s^2)={d / (target * s_max**2):.3f} H_lin={lin.H[0]:.4f} "
          f"H_ela={ela.p[0]:.4f}")
    assert d <= 0.15 * target * s_max**2
    assert dz <= 0.2 * target * s_max**2
    # both models carry the same weight: vertical reactions sum to mg * length (elastica)
    # and q * span (Eq. 1); these agree to O(s^2) as well
    assert abs(q * SPAN / (MG * length) - 1.0) < 0.6 * s_max**2
