"""The planar cable with bending stiffness of Eq. (1), vectorised over n cables.

Krogh, Sherwood & Jakobsen (2019), Sec. 3.1 and 3.5; DESIGN.md §5. Each cable solves

    H z''(x) - EI z''''(x) = q,    0 <= x <= L,    z(0) = 0,  z(L) = rise,

with, at each end, either a prescribed slope z' = s ("fixed" in Table 1) or zero moment
z'' = 0 ("free", a pinned end). Conventions used throughout:

- x [m] is the local horizontal coordinate along the span from the first end, z [m] the
  height above the first end (upward positive), L = ``span`` [m] the horizontal span.
- q [N/m] is the load per horizontal length, downward positive; the paper's
  q = mg / cos(theta) with theta the chord tilt is the caller's business.
- H [N] is the horizontal force, H > 0 tension. EI [N m^2] the flexural rigidity.
- The moment is M = EI z'' [N m] (positive when sagging). The vertical force that the part
  of the cable right of x exerts on the part left of it is F(x) = H z' - EI z''' [N], with
  F' = q by Eq. (1).

Closed forms (u = x - L/2, a = L/2, lambda = H/EI, k = sqrt(|lambda|)); z is always
A + B u + c1 e(u) + c2 o(u) + particular, with a regime chosen per cable by |k a|:

- |k a| <= 1 ("series"): e = phi2, o = phi3, particular -(q/EI) phi4, where
  phi_j(u) = sum_i lambda^i u^(2i+j) / (2i+j)! are entire in lambda (phi2 = (cosh ku - 1)/k^2,
  ...). Exact and continuous through H = 0, where they are the beam under self-weight.
- lambda a^2 < -1 ("compression"): e = cos(k u), o = sin(k u), particular q u^2 / (2H).
  Centred on the midspan, so both ends are equally well conditioned.
- lambda a^2 > 1 ("tension"): e = exp(-k x), o = exp(-k (L - x)) (scaled exponentials,
  at most 1, no overflow for any kL), particular q u^2 / (2H).

The four coefficients follow from two position conditions (solved in closed form) and a
2x2 system for the end conditions, by Cramer's rule. Cables whose scaled determinant is
below ``CRITICAL_LOAD_RTOL`` sit on a critical load; they get NaN rather than an exception.

Batches whose every cable is in tension, the optimizer's common case, take a path of
their own ("all-tension fast path" below): the same closed form written for few numpy
calls (at n ~ 2..40 cables the cost is per call, not per element), its intermediates kept
for closed-form end values and derivatives, and a single-panel Gauss-Legendre length
quadrature where that needs fewer nodes than the composite rule. Other batches (H near 0,
compression, complex steps) take the general path; both agree to round-off
(tests/cable/test_beam.py::test_all_tension_path_matches_general_path).
"""

from __future__ import annotations

import ctypes
import functools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexplan.compiled import compiled_allowed
from flexplan.constants import (
    BRANCH_MARGIN,
    CRITICAL_LOAD_RTOL,
    LENGTH_RTOL,
    LENGTH_SOLVE_RTOL,
    TAUT_H,
)
from flexplan.errors import CableError, InputError, SolverError

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int_]
Index = slice | NDArray[np.intp]

SERIES, COMPRESSION, TENSION = 0, 1, 2

#: |k a| at and below which the series basis is used (|H| <= 4 EI / L^2). There the series
#: converge fast (|lambda u^2| <= 1); above it the closed forms lose less than a factor
#: 12 / (k a)^2 <= 12 to cancellation (the particular q u^2 / 2H against the beam-like
#: shape ~ q a^4 / 24 EI): shapes and slopes stay good to ~1e-15 of their scale.
_SERIES_KA = 1.0
#: Terms of the phi3 / phi4 series: the first omitted term is below 1/21! ~ 2e-20.
_SERIES_TERMS = 9
_SERIES_COEF = np.array(
    [[1.0 / math.factorial(2 * i + j) for i in range(_SERIES_TERMS)] for j in (3, 4)]
)
#: Their derivatives in w: sum_i i w^(i-1) / (2i+j)!, first omitted term below 9/21!.
_SERIES_DCOEF = np.array(
    [[i / math.factorial(2 * i + j) for i in range(1, _SERIES_TERMS)] for j in (3, 4)]
)

#: Gauss-Legendre points per quadrature panel of ``CableShape.length``.
_GAUSS_POINTS = 10
#: Largest panel width times curvature |z''|: sqrt(1 + z'^2) has its nearest complex
#: singularity about 1 / |z''| off the real axis (exactly so for a parabola), which makes
#: the 10-point rule good to ~1e-13 (measured, see ``CableShape.length``).
_PANEL_CURVATURE = 1.5
_MIN_PANELS = 2
#: End panels shrink to (_LAYER_WIDTH + ln(1 / slope jump)) / k: the singularity of a
#: tension boundary layer with slope jump ds sits ~1/k off the axis, ln(1/ds)/k beyond x=0.
_LAYER_WIDTH = 0.5
#: Cap on uniform panels; reached only by shapes within ~1e-6 of a critical load.
_MAX_PANELS = 1024
#: Cables needing at most this many uniform panels share the batch's grid.
_SHARED_PANELS = 16
#: Complex step [relative to |H| + EI/L^2] for exact H derivatives (Squire & Trapp 1998).
_COMPLEX_STEP = 1e-20
#: Panel cap for the branch tests of ``solve_length``: they only compare a length with
#: the fabric, and shapes next to a critical load are far longer than any fabric.
_BRANCH_TEST_PANELS = 64
#: Points of the inscribed polygon that settles most branch tests first (``longer_at``).
_BRANCH_POLYGON_POINTS = 33
_MAX_NEWTON = 60

_TABLE1_ALPHA_BETA = {  # (free-free, fixed-fixed, free-fixed) -> (mode 1, mode 2) alpha*beta
    0: (1.0, 4.0),
    2: (4.0, 16.0),
    1: (2.046, 2.72 * 2.046),
}

_TAN_X_EQ_X = (4.493409457909064, 7.725251836937707)  # first roots of tan x = x
#: (k L)^2 of the two lowest critical loads of Eq. (1) that a load case can excite, by the
#: number of fixed (prescribed-slope) ends. Pinned-pinned: only symmetric modes are ever
#: excited (its antisymmetric ones have zero load vector), so pi^2 and 9 pi^2.
#: Clamped-clamped: 4 pi^2 (symmetric) and the antisymmetric 8.18 pi^2 = (2 * 4.4934)^2.
#: Pinned-clamped: tan(kL) = kL.
_BRANCH_KL2 = {
    0: (math.pi**2, 9.0 * math.pi**2),
    2: (4.0 * math.pi**2, (2.0 * _TAN_X_EQ_X[0]) ** 2),
    1: (_TAN_X_EQ_X[0] ** 2, _TAN_X_EQ_X[1] ** 2),
}


# ----------------------------------------------------------------------------- results


class _cached:  # noqa: N801 (used like the decorator it replaces)
    """``functools.cached_property`` without the lock it takes in Python 3.11 (about 1.5 us
    a first access, felt at n ~ 15 cables): the value, pure, is computed (in a race at
    worst twice) and stored in the instance ``__dict__``, which then shadows this
    non-data descriptor."""

    def __init__(self, fn: Callable[[CableShape], object]) -> None:
        self.fn = fn
        self.name = fn.__name__
        self.__doc__ = fn.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: object, cls: type | None = None) -> object:
        if obj is None:
            return self
        value = self.fn(obj)  # type: ignore[arg-type]
        obj.__dict__[self.name] = value
        return value


class CableSample(NamedTuple):
    """Points along each cable: ``x`` and ``z`` both ``(n, m)`` float [m] (local frame)."""

    x: FloatArray
    z: FloatArray


@dataclass(frozen=True, eq=False)
class ShapeSensitivities:
    """Exact partial derivatives of a cable's length and end moments, each ``(n,)``.

    ``d<quantity>_d<variable>`` with quantity one of ``length`` [m], ``moment0`` and
    ``moment1`` (EI z'' at x = 0 and x = L [N m]) and variable one of ``H`` [N],
    ``slope0`` and ``slope1`` [-]. The slope derivatives are zero at a free end.
    """

    dlength_dH: FloatArray  # noqa: N815 (H is the paper's symbol)
    dlength_dslope0: FloatArray
    dlength_dslope1: FloatArray
    dmoment0_dH: FloatArray  # noqa: N815
    dmoment0_dslope0: FloatArray
    dmoment0_dslope1: FloatArray
    dmoment1_dH: FloatArray  # noqa: N815
    dmoment1_dslope0: FloatArray
    dmoment1_dslope1: FloatArray


@dataclass(frozen=True, eq=False)
class CableShape:
    """Closed-form shapes of n cables of Eq. (1); built by ``solve_shape``.

    The inputs are kept, each ``(n,)``: ``span`` L [m], ``rise`` [m], ``q`` [N/m], ``EI``
    [N m^2], ``H`` [N], ``slope0``, ``slope1`` [-] and ``free0``, ``free1`` (bool). The
    coefficients ``A`` [m], ``B`` [-], ``c1``, ``c2`` and ``P`` = q / (2H) [1/m] have the
    per-regime meaning given in the module docstring (``regime`` (n,) int: 0 series,
    1 compression, 2 tension); ``k`` = sqrt(|H| / EI) [1/m]. Cables on a critical load
    have NaN coefficients. Arrays may be complex inside the complex-step derivatives.
    """

    span: FloatArray
    rise: FloatArray
    q: FloatArray
    EI: FloatArray
    H: FloatArray
    slope0: FloatArray
    slope1: FloatArray
    free0: BoolArray
    free1: BoolArray
    regime: IntArray
    k: FloatArray
    A: FloatArray
    B: FloatArray
    c1: FloatArray
    c2: FloatArray
    P: FloatArray
    groups: tuple[tuple[int, Index], ...]
    #: Intermediates of the all-tension solve (``_fit_tension``), kept for the closed-form
    #: end values and derivatives; None for shapes solved by the general path and for any
    #: shape built by ``__init__`` (or ``dataclasses.replace``), which then stays consistent.
    _fit: _TensionFit | None = field(default=None, init=False, repr=False)

    @property
    def n(self) -> int:
        """Number of cables."""
        return self.span.shape[0]

    @property
    def singular(self) -> BoolArray:
        """``(n,)`` bool: the cable sits on a critical load (NaN shape)."""
        return np.isnan(self.A.real)

    # -- evaluation ---------------------------------------------------------------

    def z(self, t: ArrayLike) -> FloatArray:
        """Height z [m] at local x = ``t`` ((n, m) or (m,) [m]) -> ``(n, m)``."""
        if self._fit is not None and isinstance(t, np.ndarray) and t.ndim == 2 \
                and t.shape[0] == self.n and t.dtype == np.float64:
            return _tension_z(self, t)
        return self.dz(t, 0)

    def dz(self, t: ArrayLike, order: int) -> FloatArray:
        """d^order z / dx^order at local x = ``t`` ((n, m) or (m,) [m]) -> ``(n, m)``.

        ``order`` 0..4; units [m^(1-order)]. Meant for 0 <= t <= L: outside the span the
        tension basis grows like exp(k * distance) and may overflow.
        """
        if order not in (0, 1, 2, 3, 4):
            raise InputError(f"derivative order must be 0..4, got {order}", field="order")
        t = np.asarray(t)
        if t.ndim == 1:
            t = np.broadcast_to(t, (self.n, t.shape[0]))
        if len(self.groups) == 1:
            reg, idx = self.groups[0]
            return _EVAL[reg](self, idx, t, order)
        out = np.empty(t.shape, dtype=np.result_type(self.A, t))
        for reg, idx in self.groups:
            out[idx] = _EVAL[reg](self, idx, t[idx], order)
        return out

    def residual(self, t: ArrayLike) -> FloatArray:
        """Residual H z'' - EI z'''' - q of Eq. (1) at local x = ``t`` -> ``(n, m)`` [N/m]."""
        h, ei, q = self.H[:, None], self.EI[:, None], self.q[:, None]
        return h * self.dz(t, 2) - ei * self.dz(t, 4) - q

    def sample(self, m: int) -> CableSample:
        """``m`` equally spaced points on each cable, both ends included: ``(n, m)`` x, z [m]."""
        x = self.span[:, None] * np.linspace(0.0, 1.0, m)
        return CableSample(x, self.z(x))

    @_cached
    def _end_values(self) -> FloatArray:
        """(2, 2, n): z' [-] and z'' [1/m] (first index) at x = 0 and x = L (second)."""
        if self._fit is not None:
            return _tension_end_values(self._fit)
        if self.compiled_values_apply():  # the same expressions in C, numpy's cos / sin / exp
            out = np.empty((2, 2, self.n))
            _cbeam.general_values(self.general_arrays(), out)
            return out
        ends = self.span[:, None] * np.array([0.0, 1.0])
        if len(self.groups) == 1:  # dz(ends, 1) and dz(ends, 2), the basis evaluated once
            reg, idx = self.groups[0]
            d1, d2 = _EVAL12[reg](self, idx, ends)
        else:
            dtype = np.result_type(self.A, ends)
            d1, d2 = np.empty(ends.shape, dtype=dtype), np.empty(ends.shape, dtype=dtype)
            for reg, idx in self.groups:
                d1[idx], d2[idx] = _EVAL12[reg](self, idx, ends[idx])
        return np.array([d1.T, d2.T])

    def compiled_values_apply(self) -> bool:
        """Whether ``_cbeam.general_values`` takes this shape's end values and samples: a
        real shape of the general closed form (no all-tension fit), with the kernel and
        numpy's loops (``LOOPS_SET``)."""
        return (self._fit is None and USE_COMPILED and LOOPS_SET
                and all(v.dtype == np.float64 for v in (self.H, self.k, self.A, self.B,
                                                         self.c1, self.c2, self.P)))

    def general_arrays(self) -> tuple[NDArray, ...]:
        """The shape as ``_cbeam.general_values`` reads it (C-contiguous copies where
        needed): regime, span, H, EI, q, k, A, B, c1, c2, P and the series table."""
        f64 = np.ascontiguousarray
        return (np.ascontiguousarray(self.regime, dtype=np.int64),
                *(f64(v, dtype=float) for v in (self.span, self.H, self.EI, self.q, self.k,
                                                self.A, self.B, self.c1, self.c2, self.P)),
                _SERIES_COEF)

    def end_slopes(self) -> FloatArray:
        """z' at x = 0 and x = L: ``(n, 2)`` [-]."""
        return self._end_values[0].T.copy()

    def end_moments(self) -> FloatArray:
        """Bending moment EI z'' at x = 0 and x = L: ``(n, 2)`` [N m] (positive sagging)."""
        return (self._end_values[1] * self.EI).T.copy()

    def end_shears(self) -> FloatArray:
        """Upward vertical force each support exerts on the cable: ``(n, 2)`` [N].

        From F(x) = H z' - EI z''' (module docstring): R0 = -F(0), R1 = F(L). By Eq. (1)
        F(u) is linear, H B + q u (H B - EI c2 + q u in the series basis), so
        R0 + R1 = q L exactly: the supports carry the weight on the horizontal span.
        """
        f_mid = self.H * self.B
        if self._fit is None:
            series = self.regime == SERIES
            if series.any():
                f_mid = f_mid - np.where(series, self.EI * self.c2, 0.0)
        out = np.empty((self.n, 2))
        half_weight = 0.5 * self.q * self.span
        np.subtract(half_weight, f_mid, out=out[:, 0])
        np.add(half_weight, f_mid, out=out[:, 1])
        return out

    # -- arc length ---------------------------------------------------------------

    def _panel_needs(self, max_panels: int) -> tuple[NDArray, NDArray]:
        """Per cable: uniform panels needed (curvature bound, capped) and k L / c_l of its
        tension boundary layers (0 without), both ``(n,)`` float; NaN cables need 0."""
        if len(self.groups) == 1:
            curv, layer = _QUAD_NEEDS[self.groups[0][0]](self, self.groups[0][1])
        else:
            curv, layer = np.zeros(self.n), np.zeros(self.n)
            for reg, idx in self.groups:
                curv[idx], layer[idx] = _QUAD_NEEDS[reg](self, idx)
        m = curv * (1.0 / _PANEL_CURVATURE)
        return np.where(m >= 0.0, np.minimum(m, max_panels), 0.0), layer  # NaN -> 0

    def length(self) -> FloatArray:
        """Arc length int_0^L sqrt(1 + z'^2) dx of each cable: ``(n,)`` [m].

        Composite 10-point Gauss-Legendre on M uniform panels (M from a bound on the
        curvature, so that each panel is narrower than the distance 1/|z''| of the
        integrand's nearest complex singularity), the two end panels split geometrically
        (ratio 2) down to the width of a tension boundary layer, ~1/k. Cables share one
        grid, except strongly curved ones (M > 16), which get their own.

        Accuracy, measured against a very fine composite quadrature on 300 seeded random
        cables (kL up to 1e4, slopes up to the 40 deg limit, buckled shapes up to 3 times
        the span long, H near 0): relative error below 2e-12, typically 1e-15; tested
        against adaptive quadrature in
        tests/cable/test_beam.py::test_length_quadrature_accuracy.

        All-tension batches whose cables all have moderate needs (``_SINGLE_PANEL``) use
        one Gauss-Legendre panel of 48 or 64 points instead, when that is fewer nodes:
        relative error at most 5e-15 on 60 000 random cables; see
        tests/cable/test_beam.py::test_all_tension_length_accuracy. The result is
        computed once per shape (later calls return a copy).

        Known gap of the composite rule: in tension its curvature bound (``_needs_tension``)
        counts the outer curvature 2 P only, not the boundary layers' own k^2 (|c1| + |c2|),
        so a cable of moderate k L (5..10) whose layers are strong (k max |c| > 3) can reach
        2e-9 (seeded stress cables with H set apart from the load); among 2500 ply-like
        cables, H from their fabric length, the largest error was 2.3e-13.
        """
        if self._fit is not None:
            return self._tension_quad.length.copy()
        return self._length_nodes[0].copy()

    @_cached
    def _length_nodes(self) -> tuple[FloatArray, tuple[_LengthBlock | None, ...]]:
        """The composite-rule length and its nodes (``_length``)."""
        return self._length(_MAX_PANELS)

    @_cached
    def _tension_quad(self) -> _TensionQuad:
        if self._fit is None:
            raise AttributeError("_tension_quad exists for all-tension shapes only")
        return _tension_quadrature(self._fit)

    def _length(self, max_panels: int
                ) -> tuple[FloatArray, tuple[_LengthBlock | None, ...]]:
        """The lengths ``(n,)`` [m] and the nodes of each grid (``_LengthBlock``; None for
        complex-step shapes)."""
        m, layer = self._panel_needs(max_panels)
        m_max = float(np.maximum.reduce(m))
        if m_max <= _SHARED_PANELS:
            length, block = self._length_on_grid(m_max, float(np.maximum.reduce(layer)))
            return length, (block,)
        # strongly curved cables, in classes of powers of two, get their own grids
        level = np.where(m <= _SHARED_PANELS, 0, np.ceil(np.log2(np.maximum(m, 1.0))))
        out = np.empty(self.n, dtype=self.A.dtype)
        blocks = []
        for lev in np.unique(level):
            idx = (level == lev).nonzero()[0]
            sub = self._subset(idx)
            out[idx], block = sub._length_on_grid(float(np.maximum.reduce(m[idx])),
                                                  float(np.maximum.reduce(layer[idx])))
            blocks.append(None if block is None else block._replace(cables=idx))
        return out, tuple(blocks)

    def _length_on_grid(self, m_need: float, layer: float
                        ) -> tuple[FloatArray, _LengthBlock | None]:
        m = max(_MIN_PANELS, math.ceil(m_need))
        j = _end_halvings(layer / m)
        grid = _quadrature(m, j)
        if np.iscomplexobj(self.A):
            return self._length_dual(grid), None
        parts = []
        if len(self.groups) == 1:
            reg, idx = self.groups[0]
            zp, basis = _SLOPE_AT[reg](self, idx, grid)
            parts.append((reg, idx, basis))
        else:
            zp = np.empty((self.n, grid.tau.shape[0]))
            for reg, idx in self.groups:
                zp[idx], basis = _SLOPE_AT[reg](self, idx, grid)
                parts.append((reg, idx, basis))
        s = np.sqrt(1.0 + zp * zp)
        length = self.span * (s @ grid.w)
        return length, _LengthBlock(np.arange(self.n), grid, zp, s, tuple(parts))

    def _length_jvp(self, dcoef: FloatArray,
                    series_dzp: Callable[[NDArray[np.intp], _Grid], FloatArray],
                    copies: int) -> FloatArray:
        """Derivatives ``(copies, n)`` of the length along ``copies`` perturbations of
        these cables, given as the derivatives ``dcoef`` ``(5, copies, n)`` of the slope
        coefficients (``_slope_coef``) and, for series cables, ``series_dzp(cables,
        grid)``: dz' at the grid's nodes, ``(copies, len(cables), nodes)``. Exact
        derivatives of the computed length: d length = L sum w (z'/s) dz' at this shape's
        own nodes, where dz' is linear in the coefficients' perturbations with basis values
        kept from the length itself."""
        out = np.empty((copies, self.n))
        for blk in self._length_nodes[1]:
            grid = blk.grid
            rho = (blk.zp / blk.s) * grid.w
            for reg, rows, basis in blk.parts:
                r = rho[rows]
                cab = blk.cables[rows]
                if reg == SERIES:
                    dlen = np.einsum("cij,ij->ci", series_dzp(cab, grid), r)
                else:
                    gamma, delta = self._slope_coef[2:4, cab, None]
                    if reg == COMPRESSION:  # z' = al + be tau + ga cos(th) - de sin(th)
                        cs, sn = basis
                        dkl = -grid.tau_c * (gamma * sn + delta * cs)
                        g = (r, r * grid.tau, r * cs, -(r * sn), r * dkl)
                    else:  # z' = al + be tau + ga exp(kL (tau - 1)) - de exp(-kL tau)
                        eg, ef = basis
                        dkl = gamma * grid.tau_m1 * eg - delta * grid.tau_neg * ef
                        g = (r, r * grid.tau, r * eg, -(r * ef), r * dkl)
                    G = np.add.reduce(np.array(g), axis=2)  # (5, rows)
                    dlen = np.einsum("kci,ki->ci", dcoef[:, :, cab], G)
                out[:, cab] = dlen * self.span[cab]
        return out

    def _subset(self, idx: NDArray[np.intp]) -> CableShape:
        """The cables ``idx`` as a shape of their own."""
        fields = {f: getattr(self, f)[idx] for f in _SHAPE_ARRAYS}
        lam_re = (self.H.real / self.EI)[idx]
        _, groups = _regimes(lam_re * (0.25 * fields["span"] ** 2))
        return CableShape(**fields, groups=groups)

    def _length_dual(self, grid: _Grid) -> NDArray:
        """Length of a complex-step shape, its tiny imaginary part propagated to first
        order in real arithmetic at the nodes (complex transcendentals are ~20x slower)."""
        zp0 = np.empty((self.n, grid.tau.shape[0]))
        zp1 = np.empty_like(zp0)
        for reg, idx in self.groups:
            zp0[idx], zp1[idx] = _SLOPE_DUAL[reg](self, idx, grid)
        s = np.sqrt(1.0 + zp0 * zp0)
        return self.span * ((s @ grid.w) + 1j * ((zp0 * zp1 / s) @ grid.w))

    @_cached
    def _slope_coef(self) -> NDArray:
        """(5, n): alpha, beta, gamma, delta, k L of z'(L tau) in the closed-form regimes
        (alpha = B - P L, beta = 2 P L, gamma = k c2, delta = k c1)."""
        pl = self.P * self.span
        return np.array([self.B - pl, 2.0 * pl, self.k * self.c2, self.k * self.c1,
                         self.k * self.span])

    # -- derivatives --------------------------------------------------------------

    def sensitivities(self) -> ShapeSensitivities:
        """Partial derivatives of length and end moments w.r.t. H, slope0 and slope1.

        Exact to round-off. For fixed H the shape is linear in the end slopes, so their
        derivatives solve the same 2x2 end system with unit right-hand sides; d/dH
        differentiates each regime's basis and the end system (all-tension shapes:
        ``_tension_sensitivities``, written for few numpy calls; other shapes:
        ``_closed_form_derivs``, within ~2e-12 of the complex steps
        ``_complex_step_derivs`` kept as its reference, one batched solve of 3n complex
        cables that costs 1.05-1.4x as much), and the length derivatives follow from the
        quadrature's own nodes.
        """
        sens = object.__new__(ShapeSensitivities)  # (frozen dataclass, 9 fields)
        sens.__dict__.update(zip(_SENSITIVITY_FIELDS, self.sensitivity_rows(), strict=True))
        return sens

    def sensitivity_rows(self) -> FloatArray:
        """``sensitivities`` as one ``(9, n)`` array, a row per ``ShapeSensitivities``
        field in its order (length, moment0, moment1, each by H, slope0, slope1); units
        as there. For callers that scatter them all at once."""
        if np.iscomplexobj(self.A):
            return self._complex_step_derivs.copy()
        if USE_COMPILED:
            return self._compiled_derivs.copy()
        if self._fit is not None:
            return self._tension_derivs.copy()
        return self._closed_form_derivs.copy()

    @_cached
    def _compiled_derivs(self) -> FloatArray:
        """``sensitivity_rows`` by the compiled kernel (``joint_values``: each cable on
        its own grid, in tension in closed form, else by complex steps)."""
        return joint_values(self.span, self.rise, self.q, self.EI, self.H, self.slope0,
                            self.slope1, self.free0, self.free1)[2]

    @_cached
    def _tension_derivs(self) -> FloatArray:
        if self._fit is None:
            raise AttributeError("_tension_derivs exists for all-tension shapes only")
        return _tension_sensitivities(self._fit, self._tension_dH, self._end_values[1])

    @_cached
    def _tension_dH(self) -> _TensionDH:
        if self._fit is None:
            raise AttributeError("_tension_dH exists for all-tension shapes only")
        return _tension_length_dH(self._fit, self._tension_quad)

    @_cached
    def _complex_step_derivs(self) -> FloatArray:
        n = self.n
        zero = np.zeros(n)
        h_H = _COMPLEX_STEP * (np.abs(self.H.real) + self.EI / self.span**2)
        h_s = np.full(n, _COMPLEX_STEP)
        hh = np.concatenate([h_H, h_s, h_s])

        def tile(v: NDArray) -> NDArray:
            return np.concatenate([v, v, v])

        shape = _solve(
            tile(self.span), tile(self.rise), tile(self.q), tile(self.EI),
            tile(self.H) + 1j * np.concatenate([h_H, zero, zero]),
            tile(self.slope0) + 1j * np.concatenate([zero, h_s, zero]),
            tile(self.slope1) + 1j * np.concatenate([zero, zero, h_s]),
            tile(self.free0), tile(self.free1),
        )
        def series_dzp(cab: NDArray[np.intp], grid: _Grid) -> FloatArray:
            idx = (cab[None, :] + n * np.arange(3)[:, None]).ravel()
            return (_slope_series(shape, idx, grid).imag / hh[idx, None]).reshape(
                3, len(cab), -1)

        dlen = self._length_jvp((shape._slope_coef.imag / hh).reshape(5, 3, n), series_dzp, 3)
        dmom = (shape.end_moments().imag / hh[:, None]).reshape(3, n, 2)
        # rows: length, moment0, moment1 by H, slope0, slope1 (ShapeSensitivities order)
        return np.concatenate([dlen, dmom[:, :, 0], dmom[:, :, 1]])


    @_cached
    def _closed_form_derivs(self) -> FloatArray:
        """``sensitivity_rows`` of a real shape of the general path in closed form: d/dH of
        the end values of each regime's basis (``_DENDS``) through the 2x2 end system,
        M (dC, dD) = d(rhs) - dM (C, D); d/dslope solves it with a unit right-hand side.
        The end moments are EI (C E'' -+ D O'' + r'') at x = 0, L; the length derivatives
        come from the derivatives of the slope coefficients (``_length_jvp``)."""
        n = self.n
        span, H, EI, q = self.span, self.H, self.EI, self.q
        a = 0.5 * span
        lam = H / EI
        k = self.k
        groups = self.groups
        series = self.regime == SERIES
        h_safe = np.where(series, 1.0, H)
        ends = _by_regime(_ENDS, self.regime, groups, a, lam, k, q, EI, H)
        E2, Oa, O2 = ends[2], ends[3], ends[5]
        _, dE1, dE2, dOa, dOh1, dO2, _, dr1, dr2 = _by_regime(_DENDS, self.regime, groups, a,
                                                             lam, k, q, EI, H)
        f0, f1 = self.free0, self.free1
        m00, m01, m10, m11, inv, C, D = _end_system(ends, groups, self.rise / span,
                                                    self.slope0, self.slope1, f0, f1)
        rhs0 = np.where(f0, -dr2, dr1) - (np.where(f0, dE2, -dE1) * C
                                          + np.where(f0, -dO2, dOh1) * D)
        rhs1 = np.where(f1, -dr2, -dr1) - (np.where(f1, dE2, dE1) * C
                                           + np.where(f1, dO2, dOh1) * D)
        q0, q1 = np.where(f0, 0.0, inv), np.where(f1, 0.0, inv)
        # (3, n): by H, slope0, slope1
        dC = np.array([(rhs0 * m11 - m01 * rhs1) * inv, m11 * q0, -m01 * q1])
        dD = np.array([(m00 * rhs1 - m10 * rhs0) * inv, -m10 * q0, m00 * q1])
        zero = np.zeros(n)
        even = dC * E2 + np.array([C * dE2 + dr2, zero, zero])
        odd = dD * O2 + np.array([D * dO2, zero, zero])
        dM0, dM1 = EI * (even - odd), EI * (even + odd)
        # the slope coefficients: B = (rise / 2 - O(a) D) / a, c1 / c2 from (C, D) per regime
        dB = -(dD * Oa + np.array([D * dOa, zero, zero])) / a
        dc1, dc2 = np.empty((3, n)), np.empty((3, n))
        for reg, idx in groups:
            dc1[:, idx], dc2[:, idx] = _COEF[reg](a[idx], dC[:, idx], dD[:, idx])
        non_series = ~series
        dk = np.where(non_series, k / (2.0 * h_safe), 0.0)  # k^2 = |H| / EI
        dP = np.where(non_series, -self.P / h_safe, 0.0)  # P = q / 2H
        dPL = np.array([dP * span, zero, zero])
        dcoef = np.array([dB - dPL, 2.0 * dPL,
                          dc2 * k + np.array([dk * self.c2, zero, zero]),
                          dc1 * k + np.array([dk * self.c1, zero, zero]),
                          np.array([dk * span, zero, zero])])

        def series_dzp(cab: NDArray[np.intp], grid: _Grid) -> FloatArray:
            ac = a[cab, None]
            u = span[cab, None] * grid.tau - ac
            lam_c = lam[cab, None]
            phis = _phis(lam_c, u)
            _, psi1, psi2, psi3, _ = _psis(lam_c, u, phis)
            c1, c2 = self.c1[cab, None], self.c2[cab, None]
            out = (dB[:, cab, None] + dc1[:, cab, None] * phis[1]
                   + dc2[:, cab, None] * phis[2])
            pc = (q[cab] / EI[cab])[:, None]
            out[0] += (c1 * psi1 + c2 * psi2 - pc * psi3) / EI[cab, None]
            return out

        dlen = self._length_jvp(dcoef, series_dzp, 3)
        # rows: length, moment0, moment1 by H, slope0, slope1 (ShapeSensitivities order)
        return np.concatenate([dlen, dM0, dM1])


_SENSITIVITY_FIELDS = tuple(ShapeSensitivities.__dataclass_fields__)
_SHAPE_ARRAYS = ("span", "rise", "q", "EI", "H", "slope0", "slope1", "free0", "free1",
                 "regime", "k", "A", "B", "c1", "c2", "P")


@dataclass(frozen=True, eq=False)
class LengthSolution:
    """Result of ``solve_length`` for n cables.

    Attributes
    ----------
    H : (n,) float [N], horizontal force giving arc length == fabric length; ``TAUT_H``
        for taut cables.
    shape : the ``CableShape`` at ``H``; for taut cables the weightless straight chord
        (zero q and moments, pinned ends, H = ``TAUT_H`` as in the ply model's joint
        Newton: its forces mean nothing there; with every slack cable in tension the
        shape is then an all-tension one, with closed-form derivatives).
    ok : (n,) bool, the length equation was solved to ``LENGTH_SOLVE_RTOL`` (False for
        taut cables and for failures, which are logged).
    taut : (n,) bool, chord >= fabric length (relative ``LENGTH_RTOL``): no slack solution.
    iterations : (n,) int, Newton iterations (length evaluations) used, excluding the
        one or three evaluations of the branch test.
    branch : (n,) int, 1 if H lies above the first critical load, 2 if between the first
        and second (paper Sec. 3.5), 0 for taut cables.
    fabric_length : (n,) float [m], the prescribed lengths.
    """

    H: FloatArray
    shape: CableShape
    ok: BoolArray
    taut: BoolArray
    iterations: IntArray
    branch: IntArray
    fabric_length: FloatArray

    def residual(self) -> FloatArray:
        """Relative length error (arc length - fabric) / fabric: ``(n,)`` [-]."""
        return self.shape.length() / self.fabric_length - 1.0


# ------------------------------------------------------------------------ regimes


def _series34(w: NDArray) -> tuple[NDArray, NDArray]:
    """sum_i w^i / (2i+3)! and sum_i w^i / (2i+4)! by Horner, elementwise on ``w``."""
    return _horner_pair(_SERIES_COEF, w)


def _dseries34(w: NDArray) -> tuple[NDArray, NDArray]:
    """The derivatives in w of ``_series34``, by Horner."""
    return _horner_pair(_SERIES_DCOEF, w)


def _horner_pair(table: FloatArray, w: NDArray) -> tuple[NDArray, NDArray]:
    """The two polynomials of coefficient rows ``table`` (2, terms) at ``w``."""
    coef = table.reshape(table.shape + (1,) * w.ndim)
    s = coef[:, -1] * np.ones_like(w)
    for i in range(table.shape[1] - 2, -1, -1):
        s = s * w + coef[:, i]
    return s[0], s[1]


def _psis(lam: NDArray, u: NDArray, phis: tuple[NDArray, ...]) -> tuple[NDArray, ...]:
    """d phi_j / d lambda for j = 0..4 at ``u`` (phi_j = u^j / j! + lambda phi_(j+2), so
    psi_j = phi_(j+2) + lambda psi_(j+2); psi_3, psi_4 from the series' derivatives)."""
    u2 = u * u
    d3, d4 = _dseries34(lam * u2)
    u4 = u2 * u2
    psi3 = u4 * u * d3
    psi4 = u4 * u2 * d4
    psi2 = phis[4] + lam * psi4
    psi1 = phis[3] + lam * psi3
    psi0 = phis[2] + lam * psi2
    return psi0, psi1, psi2, psi3, psi4


def _phis(lam: NDArray, u: NDArray) -> tuple[NDArray, ...]:
    """phi0..phi4 (module docstring) at ``u`` for ``lam`` (both broadcastable)."""
    u2 = u * u
    s3, s4 = _series34(lam * u2)
    phi3 = u2 * u * s3
    phi4 = u2 * u2 * s4
    phi2 = 0.5 * u2 + lam * phi4
    phi1 = u + lam * phi3
    phi0 = 1.0 + lam * phi2
    return phi0, phi1, phi2, phi3, phi4


# End values: E(a), E'(a), E''(a), O(a), O'(a) - O(a)/a, O''(a), r(a), r'(a), r''(a) of
# the even basis E, odd basis O and even particular r, all in the centred coordinate u.
# E and O are made dimensionless so that each row of the 2x2 system has one unit.


def _ends_series(a: NDArray, lam: NDArray, k: NDArray, q: NDArray, EI: NDArray,
                 H: NDArray) -> tuple[NDArray, ...]:
    p = q / EI
    phi0, phi1, phi2, phi3, phi4 = _phis(lam, a)
    ia2 = 1.0 / (a * a)
    ia3 = ia2 / a
    return (phi2 * ia2, phi1 * ia2, phi0 * ia2,
            phi3 * ia3, (phi2 - phi3 / a) * ia3, phi1 * ia3,
            -p * phi4, -p * phi3, -p * phi2)


def _ends_compression(a: NDArray, lam: NDArray, k: NDArray, q: NDArray, EI: NDArray,
                      H: NDArray) -> tuple[NDArray, ...]:
    pp = q / (2.0 * H)
    c, sn = np.cos(k * a), np.sin(k * a)
    k2 = k * k
    return (c, -k * sn, -k2 * c,
            sn, k * c - sn / a, -k2 * sn,
            pp * a * a, 2.0 * pp * a, 2.0 * pp)


def _ends_tension(a: NDArray, lam: NDArray, k: NDArray, q: NDArray, EI: NDArray,
                  H: NDArray) -> tuple[NDArray, ...]:
    pp = q / (2.0 * H)
    e = np.exp(-2.0 * k * a)
    ep, em = 0.5 * (1.0 + e), 0.5 * (1.0 - e)
    k2 = k * k
    return (ep, k * em, k2 * ep,
            em, k * ep - em / a, k2 * em,
            pp * a * a, 2.0 * pp * a, 2.0 * pp)


# d/dH of the end values above, the same order (real cables; H != 0 outside the series)


def _dends_series(a: NDArray, lam: NDArray, k: NDArray, q: NDArray, EI: NDArray,
                  H: NDArray) -> tuple[NDArray, ...]:
    p = q / EI
    phis = _phis(lam, a)
    psi0, psi1, psi2, psi3, psi4 = _psis(lam, a, phis)
    ia2 = 1.0 / (EI * a * a)  # d lambda / dH = 1 / EI
    ia3 = ia2 / a
    return (psi2 * ia2, psi1 * ia2, psi0 * ia2,
            psi3 * ia3, (psi2 - psi3 / a) * ia3, psi1 * ia3,
            -p * psi4 / EI, -p * psi3 / EI, -p * psi2 / EI)


def _dends_compression(a: NDArray, lam: NDArray, k: NDArray, q: NDArray, EI: NDArray,
                       H: NDArray) -> tuple[NDArray, ...]:
    dp = -q / (2.0 * H * H)  # d (q / 2H) / dH
    c, sn = np.cos(k * a), np.sin(k * a)
    k2 = k * k
    dk = k / (2.0 * H)  # k^2 = -H / EI
    ka = k * a
    return (-a * sn * dk, -(sn + ka * c) * dk, (ka * k * sn - 2.0 * k * c) * dk,
            a * c * dk, -ka * sn * dk, -(2.0 * k * sn + k2 * a * c) * dk,
            dp * a * a, 2.0 * dp * a, 2.0 * dp)


def _dends_tension(a: NDArray, lam: NDArray, k: NDArray, q: NDArray, EI: NDArray,
                   H: NDArray) -> tuple[NDArray, ...]:
    dp = -q / (2.0 * H * H)
    e = np.exp(-2.0 * k * a)
    ep, em = 0.5 * (1.0 + e), 0.5 * (1.0 - e)
    dk = k / (2.0 * H)  # k^2 = H / EI
    ka = k * a
    ae = a * e
    return (-ae * dk, (em + ka * e) * dk, (2.0 * k * ep - ka * k * e) * dk,
            ae * dk, (ep - ka * e - e) * dk, (2.0 * k * em + ka * k * e) * dk,
            dp * a * a, 2.0 * dp * a, 2.0 * dp)


def _coef_series(a: NDArray, C: NDArray, D: NDArray) -> tuple[NDArray, NDArray]:
    return C / (a * a), D / (a * a * a)


def _coef_compression(a: NDArray, C: NDArray, D: NDArray) -> tuple[NDArray, NDArray]:
    return C, D


def _coef_tension(a: NDArray, C: NDArray, D: NDArray) -> tuple[NDArray, NDArray]:
    # C cosh-like + D sinh-like = (C - D)/2 exp(-k x) + (C + D)/2 exp(-k (L - x))
    return 0.5 * (C - D), 0.5 * (C + D)


def _poly(sh: CableShape, idx: Index, u: NDArray, d: int) -> NDArray:
    """d-th derivative of A + B u + P u^2 (compression and tension regimes)."""
    A, B, P = sh.A[idx, None], sh.B[idx, None], sh.P[idx, None]
    if d == 0:
        return A + u * (B + P * u)
    if d == 1:
        return B + 2.0 * P * u
    if d == 2:
        return 2.0 * P + 0.0 * u
    return 0.0 * u


def _eval_series(sh: CableShape, idx: Index, t: NDArray, d: int) -> NDArray:
    a = 0.5 * sh.span[idx, None]
    lam = (sh.H[idx] / sh.EI[idx])[:, None]
    p = (sh.q[idx] / sh.EI[idx])[:, None]
    c1, c2 = sh.c1[idx, None], sh.c2[idx, None]
    phi0, phi1, phi2, phi3, phi4 = _phis(lam, t - a)
    if d == 0:
        return sh.A[idx, None] + sh.B[idx, None] * (t - a) + c1 * phi2 + c2 * phi3 - p * phi4
    if d == 1:
        return sh.B[idx, None] + c1 * phi1 + c2 * phi2 - p * phi3
    if d == 2:
        return c1 * phi0 + c2 * phi1 - p * phi2
    if d == 3:
        return (c1 * lam - p) * phi1 + c2 * phi0
    return (c1 * lam - p) * phi0 + c2 * lam * phi1


def _eval_compression(sh: CableShape, idx: Index, t: NDArray, d: int) -> NDArray:
    k = sh.k[idx, None]
    u = t - 0.5 * sh.span[idx, None]
    c1, c2 = sh.c1[idx, None], sh.c2[idx, None]
    for _ in range(d):  # (c1 cos + c2 sin)' = k (c2 cos - c1 sin)
        c1, c2 = c2, -c1
    th = k * u
    hom = c1 * np.cos(th) + c2 * np.sin(th)
    return _poly(sh, idx, u, d) + (k**d * hom if d else hom)


def _eval_tension(sh: CableShape, idx: Index, t: NDArray, d: int) -> NDArray:
    k = sh.k[idx, None]
    span = sh.span[idx, None]
    f = np.exp(-k * t)
    g = np.exp(-k * (span - t))
    c1 = sh.c1[idx, None]
    hom = sh.c2[idx, None] * g + (c1 if d % 2 == 0 else -c1) * f
    return _poly(sh, idx, t - 0.5 * span, d) + (k**d * hom if d else hom)


# ``_eval_*`` for orders 1 and 2 at once, sharing the basis functions (for the end values):
# the same expressions, so the same numbers, bit for bit, as two ``_eval_*`` calls.


def _eval12_series(sh: CableShape, idx: Index, t: NDArray) -> tuple[NDArray, NDArray]:
    a = 0.5 * sh.span[idx, None]
    lam = (sh.H[idx] / sh.EI[idx])[:, None]
    p = (sh.q[idx] / sh.EI[idx])[:, None]
    c1, c2 = sh.c1[idx, None], sh.c2[idx, None]
    phi0, phi1, phi2, phi3, _ = _phis(lam, t - a)
    return (sh.B[idx, None] + c1 * phi1 + c2 * phi2 - p * phi3,
            c1 * phi0 + c2 * phi1 - p * phi2)


def _eval12_compression(sh: CableShape, idx: Index, t: NDArray) -> tuple[NDArray, NDArray]:
    k = sh.k[idx, None]
    u = t - 0.5 * sh.span[idx, None]
    c1, c2 = sh.c1[idx, None], sh.c2[idx, None]
    th = k * u
    cs, sn = np.cos(th), np.sin(th)
    hom1 = c2 * cs + (-c1) * sn
    hom2 = (-c1) * cs + (-c2) * sn
    return (_poly(sh, idx, u, 1) + k**1 * hom1, _poly(sh, idx, u, 2) + k**2 * hom2)


def _eval12_tension(sh: CableShape, idx: Index, t: NDArray) -> tuple[NDArray, NDArray]:
    k = sh.k[idx, None]
    span = sh.span[idx, None]
    f = np.exp(-k * t)
    g = np.exp(-k * (span - t))
    c1, c2 = sh.c1[idx, None], sh.c2[idx, None]
    u = t - 0.5 * span
    return (_poly(sh, idx, u, 1) + k**1 * (c2 * g + (-c1) * f),
            _poly(sh, idx, u, 2) + k**2 * (c2 * g + c1 * f))


def _slope_series(sh: CableShape, idx: Index, grid: _Grid) -> NDArray:
    return _eval_series(sh, idx, sh.span[idx, None] * grid.tau, 1)


# z' at the nodes of ``grid`` and the basis values the length derivatives reuse
# (``CableShape._length_jvp``), for the real cables ``idx`` of one regime


def _slope_basis_series(sh: CableShape, idx: Index, grid: _Grid
                        ) -> tuple[NDArray, tuple[NDArray, ...]]:
    return _slope_series(sh, idx, grid), ()


def _slope_basis_compression(sh: CableShape, idx: Index, grid: _Grid
                             ) -> tuple[NDArray, tuple[NDArray, ...]]:
    """z' at x = L tau: alpha + beta tau + gamma cos(theta) - delta sin(theta), with
    theta = k L (tau - 1/2) (coefficients in ``CableShape._slope_coef``); cos, sin."""
    al, be, ga, de, kl = sh._slope_coef[:, idx, None]
    th = kl * grid.tau_c
    cs, sn = np.cos(th), np.sin(th)
    return al + be * grid.tau + ga * cs - de * sn, (cs, sn)


def _slope_basis_tension(sh: CableShape, idx: Index, grid: _Grid
                         ) -> tuple[NDArray, tuple[NDArray, ...]]:
    """z' at x = L tau: alpha + beta tau + gamma exp(-kL (1 - tau)) - delta exp(-kL tau);
    the two exponentials."""
    al, be, ga, de, kl = sh._slope_coef[:, idx, None]
    eg, ef = np.exp(kl * grid.tau_m1), np.exp(kl * grid.tau_neg)
    return al + be * grid.tau + ga * eg - de * ef, (eg, ef)


def _slope_dual_series(sh: CableShape, idx: Index, grid: _Grid) -> tuple[NDArray, NDArray]:
    zp = _slope_series(sh, idx, grid)  # polynomial arithmetic only: complex is cheap here
    return zp.real, zp.imag


def _dual_coef(sh: CableShape, idx: Index) -> tuple[NDArray, NDArray]:
    """Value and (complex-step) perturbation of the slope coefficients, ``(5, n, 1)``."""
    c = sh._slope_coef[:, idx, None]
    return c.real, c.imag


def _slope_dual_compression(sh: CableShape, idx: Index, grid: _Grid
                            ) -> tuple[NDArray, NDArray]:
    (a0, b0, g0, d0, k0), (a1, b1, g1, d1, k1) = _dual_coef(sh, idx)
    th1 = k1 * grid.tau_c
    th = k0 * grid.tau_c
    cs, sn = np.cos(th), np.sin(th)
    zp0 = a0 + b0 * grid.tau + g0 * cs - d0 * sn
    zp1 = a1 + b1 * grid.tau + (g1 - d0 * th1) * cs - (d1 + g0 * th1) * sn
    return zp0, zp1


def _slope_dual_tension(sh: CableShape, idx: Index, grid: _Grid
                        ) -> tuple[NDArray, NDArray]:
    (a0, b0, g0, d0, k0), (a1, b1, g1, d1, k1) = _dual_coef(sh, idx)
    eg, ef = np.exp(k0 * grid.tau_m1), np.exp(k0 * grid.tau_neg)
    zp0 = a0 + b0 * grid.tau + g0 * eg - d0 * ef
    zp1 = (a1 + b1 * grid.tau + (g1 + (g0 * k1) * grid.tau_m1) * eg
           - (d1 + (d0 * k1) * grid.tau_neg) * ef)
    return zp0, zp1


def _needs_series(sh: CableShape, idx: Index) -> tuple[NDArray, NDArray]:
    a = 0.5 * sh.span[idx]
    p = sh.q[idx] / sh.EI[idx]
    # |phi0| <= cosh 1, |phi1| <= sinh(1) a, |phi2| <= (cosh 1 - 1) a^2 for |k a| <= 1
    curv = 1.55 * np.abs(sh.c1[idx]) + 1.18 * a * np.abs(sh.c2[idx]) + 0.55 * np.abs(p) * a * a
    return 2.0 * a * curv, np.zeros_like(a)


def _needs_compression(sh: CableShape, idx: Index) -> tuple[NDArray, NDArray]:
    k = sh.k[idx].real
    curv = k * k * (np.abs(sh.c1[idx]) + np.abs(sh.c2[idx])) + 2.0 * np.abs(sh.P[idx])
    return curv * sh.span[idx], np.zeros_like(k)


def _needs_tension(sh: CableShape, idx: Index) -> tuple[NDArray, NDArray]:
    """Outer curvature times L, and k L / c_l: end panels must shrink to c_l / k, where c_l grows
    as the boundary layer's slope jump ds shrinks (its singularity moves off the end)."""
    k = sh.k[idx].real
    jump = k * np.maximum(np.abs(sh.c1[idx]), np.abs(sh.c2[idx]))
    c_l = _LAYER_WIDTH + np.log(1.0 / np.maximum(jump, 1e-300)).clip(0.0, 30.0)
    kl = k * sh.span[idx]
    # no layer, no refinement: a taut span's weightless chord (``_layer_needs``)
    return 2.0 * np.abs(sh.P[idx]) * sh.span[idx], np.where(jump > 0.0, kl / c_l, 0.0)


_EVAL: dict[int, Callable[..., NDArray]] = {
    SERIES: _eval_series, COMPRESSION: _eval_compression, TENSION: _eval_tension,
}
_EVAL12: dict[int, Callable[..., tuple[NDArray, NDArray]]] = {
    SERIES: _eval12_series, COMPRESSION: _eval12_compression, TENSION: _eval12_tension,
}
_SLOPE_AT: dict[int, Callable[..., tuple[NDArray, tuple[NDArray, ...]]]] = {
    SERIES: _slope_basis_series, COMPRESSION: _slope_basis_compression,
    TENSION: _slope_basis_tension,
}
_SLOPE_DUAL: dict[int, Callable[..., tuple[NDArray, NDArray]]] = {
    SERIES: _slope_dual_series, COMPRESSION: _slope_dual_compression,
    TENSION: _slope_dual_tension,
}
_QUAD_NEEDS: dict[int, Callable[..., tuple[NDArray, NDArray]]] = {
    SERIES: _needs_series, COMPRESSION: _needs_compression, TENSION: _needs_tension,
}


class _Grid(NamedTuple):
    """Quadrature nodes ``tau`` in [0, 1] with weights ``w`` (sum 1), and tau - 1/2,
    tau - 1, -tau for the slope formulas; all ``(N,)``, mirror-symmetric about 1/2
    (tau[::-1] = 1 - tau to one rounding, w[::-1] = w). For the all-tension path: ``poly``
    (2, N) rows 1 and tau, ``w3`` (3, N) rows w, w (tau - 1), w tau, ``wp`` (N, 2)."""

    tau: FloatArray
    w: FloatArray
    tau_c: FloatArray
    tau_m1: FloatArray
    tau_neg: FloatArray
    poly: FloatArray
    w3: FloatArray
    wp: FloatArray


class _LengthBlock(NamedTuple):
    """The nodes of one grid of ``CableShape.length`` (composite rule): the shape's cables
    ``cables`` (nb,) on ``grid``, z' and sqrt(1 + z'^2) there, both (nb, N), and per
    regime group its rows in the block with the basis values of ``_SLOPE_AT``."""

    cables: NDArray[np.intp]
    grid: _Grid
    zp: FloatArray
    s: FloatArray
    parts: tuple[tuple[int, Index, tuple[NDArray, ...]], ...]


@functools.lru_cache(maxsize=256)
def _quadrature(m: int, j: int) -> _Grid:
    """m uniform panels on [0, 1], the end panels split j times (ratio 2)."""
    h = 1.0 / m
    geo = h * 2.0 ** -np.arange(j, 0, -1)  # h/2^j, ..., h/2
    breaks = np.concatenate([[0.0], geo, h * np.arange(1, m), 1.0 - geo[::-1], [1.0]])
    xi, wi = np.polynomial.legendre.leggauss(_GAUSS_POINTS)
    lo, width = breaks[:-1, None], np.diff(breaks)[:, None]
    tau = (lo + 0.5 * width * (xi + 1.0)).ravel()
    return _grid(tau, (0.5 * width * wi).ravel())


@functools.lru_cache(maxsize=8)
def _single_panel(points: int) -> _Grid:
    """Gauss-Legendre with ``points`` nodes on [0, 1] (``_SINGLE_PANEL``)."""
    xi, wi = np.polynomial.legendre.leggauss(points)
    return _grid(0.5 * (xi + 1.0), 0.5 * wi)


def _grid(tau: FloatArray, w: FloatArray) -> _Grid:
    # mirror symmetry to the last bit (the right half is 1 - the left, rounded once):
    # the all-tension path gets exp(k L (tau - 1)) as exp(-k L tau) reversed
    half = tau.shape[0] // 2  # (even: 10 points per panel, even single panels)
    tau[half:] = 1.0 - tau[:half][::-1]
    w[half:] = w[:half][::-1]
    grid = _Grid(tau, w, tau - 0.5, tau - 1.0, -tau, np.array([np.ones_like(tau), tau]),
                 np.array([w, w * (tau - 1.0), w * tau]), np.array([w, w * tau]).T.copy())
    for v in grid:
        v.setflags(write=False)
    return grid


# ------------------------------------------------------------- all-tension fast path
#
# The common case, every cable in tension (lambda a^2 > 1): the tension closed form of the
# general path (module docstring), written for few numpy calls at n ~ 2..40 cables, where
# the cost is per call (~0.3 us for a same-shape op on (n,) arrays, twice that with
# broadcasting or a Python-float operand), not per element. The 2x2 end system is solved
# by Cramer's rule, decoupled when no end is free; its intermediates are kept
# (``_TensionFit``) so that the end values and all derivatives follow in closed form:
# d/dslope solves the same system with a unit right-hand side (the shape is linear in
# the slopes), d/dH differentiates the basis and the system in k. Length derivatives are
# moments of the integrand's derivative at the length quadrature's own nodes: exact
# derivatives of the computed length.

_ALL_TENSION: tuple[tuple[int, Index], ...] = ((TENSION, slice(None)),)
# 0-d arrays: as operands they cost what an array does, a Python float twice that
_HALF, _QUARTER, _TWO, _ZERO = np.array(0.5), np.array(0.25), np.array(2.0), np.array(0.0)
_TEN, _MINUS_TEN = np.array(10.0), np.array(-10.0)
_LAYER_WIDTH_A = np.array(_LAYER_WIDTH)
#: exp(-30): the floor of the slope jump in the boundary-layer rule of ``_needs_tension``.
_JUMP_FLOOR = np.array(math.exp(-30.0))
#: Single-panel Gauss-Legendre rules (points, largest ``layer`` = k L / c_l, largest
#: ``m_need`` = curvature bound of ``_needs_tension``) that replace the composite rule of
#: ``CableShape.length`` in an all-tension batch whose every cable is within both bounds,
#: when they have fewer nodes: Gauss-Legendre clusters its nodes at the ends, where the
#: boundary layers put the integrand's singularities, so one high-order panel beats
#: geometric refinement at moderate k L. Measured against a fine composite rule (400
#: panels of 20 points, graded to 0.002 L at the ends) on 60 000 seeded random tension
#: cables (k L 2..160, slopes to 40 deg, rises to 0.4 L, q to 4 mg, pinned and clamped
#: ends): relative error at most 2.6e-15 (48 points) and 4.9e-15 (64 points) inside the
#: bounds; a step outside, 1.5e-14 (48 points at layer 25) and 3e-14 (64 points at layer
#: 40), 1.5e-13 (64 points at m 3). Tested in tests/cable/test_beam.py.
_SINGLE_PANEL = ((48, 20.0, 2.0), (64, 35.0, 2.5))


class _TensionBatch:
    """The H-independent part of the all-tension solve of n cables: the inputs (as in
    ``CableShape``) and derived ``(n,)`` arrays; ``any_free0/1``: some end 0/1 is free."""

    __slots__ = ("EI", "a2", "any_free0", "any_free1", "free0", "free1", "inv_a", "neg_q", "q",
                 "q_half", "regime", "rise", "rise_half", "s_diff", "s_rel0", "s_rel1", "s_sum",
                 "slope0", "slope1", "span")

    def __init__(self, span: FloatArray, rise: FloatArray, q: FloatArray, EI: FloatArray,
                 slope0: FloatArray, slope1: FloatArray, free0: BoolArray, free1: BoolArray,
                 a2: FloatArray) -> None:
        self.span, self.rise, self.q, self.EI = span, rise, q, EI
        self.slope0, self.slope1, self.free0, self.free1 = slope0, slope1, free0, free1
        self.a2 = a2  # (L/2)^2 [m^2]: lambda a2 > 1 is the tension regime (``_regimes``)
        self.inv_a = _TWO / span
        self.rise_half = _HALF * rise
        self.q_half = _HALF * q
        self.any_free0 = bool(np.logical_or.reduce(free0))
        self.any_free1 = bool(np.logical_or.reduce(free1))
        chord_slope = rise / span
        self.s_rel0 = slope0 - chord_slope  # prescribed slope - chord slope
        self.s_rel1 = slope1 - chord_slope
        if self.any_free0 or self.any_free1:
            self.neg_q = -q
        else:  # the decoupled system of two prescribed slopes
            self.s_diff = slope1 - slope0
            self.s_sum = self.s_rel0 + self.s_rel1
        self.regime = _tension_regime(span.shape[0])


@functools.lru_cache(maxsize=64)
def _tension_regime(n: int) -> IntArray:
    regime = np.full(n, TENSION)
    regime.setflags(write=False)
    return regime


class _TensionFit(NamedTuple):
    """H-dependent intermediates of the all-tension solve, each ``(n,)``.

    With the even and odd tension bases E = (f + g) / 2, O = (g - f) / 2 (f = exp(-k x),
    g = exp(-k (L - x))), z = A + B u + P u^2 + C E + D O, so c1 = (C - D) / 2 and
    c2 = (C + D) / 2; E(a) = ep, O(a) = em. The end conditions are the 2x2 system
    [m00 m01; m10 m11] (C, D) = (r0, r1), a row per end: prescribed slope [sigma k em,
    k ep - em / a | slope - chord slope - sigma P L], zero moment (divided by k^2)
    [ep, sigma em | -2 P / k^2], sigma = -1 at x = 0 and +1 at x = L. With two prescribed
    slopes at every cable it decouples: 2 k em C = r1 - r0, 2 (k ep - em / a) D = r0 + r1.
    """

    batch: _TensionBatch
    H: FloatArray  # [N]
    lam: FloatArray  # H / EI = k^2 [1/m^2]
    k: FloatArray  # [1/m]
    kl: FloatArray  # k L [-]
    e: FloatArray  # exp(-k L)
    ep: FloatArray  # (1 + e) / 2
    em: FloatArray  # (1 - e) / 2
    P: FloatArray  # q / 2H [1/m]
    PL: FloatArray  # P L [-]
    B: FloatArray  # [-]
    C: FloatArray  # [m]
    D: FloatArray  # [m]
    kem2: FloatArray  # 2 k em [1/m]
    h2: FloatArray  # 2 (k ep - em / a) [1/m]
    #: With free ends: r_free = -2 P / k^2 and the system (m00, m01, m10, m11, 1/det)
    r_free: FloatArray | None
    system: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray] | None


def _fit_tension(b: _TensionBatch, H: FloatArray, lam: FloatArray) -> _TensionFit:
    """The all-tension solve of the cables ``b`` under ``H`` (lam = H / EI)."""
    k = np.sqrt(lam)
    kl = k * b.span
    e = np.exp(-kl)
    he = _HALF * e
    em = _HALF - he
    ep = _HALF + he
    P = b.q_half / H
    PL = P * b.span
    kem = k * em
    h = k * ep - em * b.inv_a
    kem2, h2 = kem + kem, h + h
    r_free = system = None
    if b.any_free0 or b.any_free1:
        r0, r1 = b.s_rel0 + PL, b.s_rel1 - PL
        m00, m01, m10, m11 = -kem, h, kem, h
        r_free = b.neg_q / (H * lam)
        if b.any_free0:
            f0 = b.free0
            m00, m01, r0 = np.where(f0, ep, m00), np.where(f0, -em, m01), np.where(f0, r_free, r0)
        if b.any_free1:
            f1 = b.free1
            m10, m11, r1 = np.where(f1, ep, m10), np.where(f1, em, m11), np.where(f1, r_free, r1)
        inv = 1.0 / (m00 * m11 - m01 * m10)
        C = (r0 * m11 - m01 * r1) * inv
        D = (m00 * r1 - m10 * r0) * inv
        system = (m00, m01, m10, m11, inv)
    else:
        C = (b.s_diff - PL - PL) / kem2
        D = b.s_sum / h2
    B = (b.rise_half - D * em) * b.inv_a
    return _TensionFit(b, H, lam, k, kl, e, ep, em, P, PL, B, C, D, kem2, h2, r_free, system)


def _tension_shape(fit: _TensionFit) -> CableShape:
    """The ``CableShape`` of an all-tension solve."""
    b, C, D = fit.batch, fit.C, fit.D
    sh = object.__new__(CableShape)  # the frozen dataclass's __init__, minus its overhead
    sh.__dict__.update(
        span=b.span, rise=b.rise, q=b.q, EI=b.EI, H=fit.H, slope0=b.slope0, slope1=b.slope1,
        free0=b.free0, free1=b.free1, regime=b.regime, k=fit.k,
        A=b.rise_half - (fit.P * b.a2 + C * fit.ep), B=fit.B, c1=_HALF * (C - D),
        c2=_HALF * (C + D), P=fit.P, groups=_ALL_TENSION, _fit=fit,
    )
    return sh


def _tension_end_values(fit: _TensionFit) -> FloatArray:
    """(2, 2, n): z' = B + sigma (P L + k C em) + k D ep and z'' = 2 P + k^2 (C ep +
    sigma D em) at x = 0 (sigma = -1) and x = L (sigma = +1)."""
    out = np.empty((2, 2, fit.k.shape[0]))
    odd = fit.PL + _HALF * fit.kem2 * fit.C
    even = fit.B + (fit.k * fit.D) * fit.ep
    np.subtract(even, odd, out=out[0, 0])
    np.add(even, odd, out=out[0, 1])
    odd = fit.lam * (fit.D * fit.em)
    even = fit.P + fit.P + fit.lam * (fit.C * fit.ep)
    np.subtract(even, odd, out=out[1, 0])
    np.add(even, odd, out=out[1, 1])
    return out


def _tension_z(sh: CableShape, t: FloatArray) -> FloatArray:
    """z at x = ``t`` (n, m): A + u (B + P u) + c1 exp(-k t) + c2 exp(-k (L - t)), with
    u = t - L/2; (m, n) layout, where the per-cable factors broadcast along rows."""
    tt = t.T
    k = sh.k
    u = tt - _HALF * sh.span
    z = sh.c1 * np.exp(tt * -k)
    z += sh.c2 * np.exp(tt * k - sh._fit.kl)  # type: ignore[union-attr]
    z += sh.A + u * (sh.B + sh.P * u)
    return z.T


class _TensionQuad(NamedTuple):
    """The length quadrature of an all-tension shape, N nodes on one grid for all cables
    (or, split, one grid per group of cables)."""

    grid: _Grid | None
    coef: FloatArray  # (4, n): alpha, beta, gamma, -delta of ``CableShape._slope_coef``
    basis: FloatArray | None  # (4, n, N): 1, tau, exp(k L (tau - 1)), exp(-k L tau)
    zp: FloatArray | None  # (n, N) z' at the nodes, = coef . basis
    s: FloatArray | None  # (n, N) sqrt(1 + z'^2)
    length: FloatArray  # (n,) [m]
    #: a split quadrature (``_split_layers``): (cables, their quadrature) per group;
    #: ``grid``, ``basis``, ``zp`` and ``s`` are then None
    parts: tuple[tuple[NDArray[np.intp], _TensionQuad], ...] = ()


def _uniform_panels(m_need: float) -> int:
    """Uniform panels of a shared tension grid for the batch's curvature need ``m_need``
    (capped at ``_MAX_PANELS``; NaN, all cables NaN: the fewest)."""
    m = math.ceil(m_need) if m_need <= _MAX_PANELS else (_MAX_PANELS if m_need > 0 else 0)
    return max(_MIN_PANELS, m)


def _end_halvings(worst: float) -> int:
    """Halvings of the end panels for a boundary layer ``worst`` = (k L / c_l) / m panels
    wide: none below 1 or from 1e18 on (non-finite included)."""
    return math.ceil(math.log2(worst)) if 1.0 < worst < 1e18 else 0


def _layer_needs(absc: FloatArray, kl: FloatArray) -> FloatArray:
    """k L / c_l per cable ``(n,)`` (``_needs_tension``) from |beta|, |gamma|, |delta| of
    the slope coefficients ``absc`` (3, n): 0 for a cable without boundary layers
    (gamma = delta = 0, as a taut span's weightless chord at H = ``TAUT_H``, k L ~ 1e16,
    whose ~50 end-panel halvings would otherwise refine the grid of its whole batch)."""
    raw = np.fmax(absc[1], absc[2])
    jump = np.fmax(raw, _JUMP_FLOOR)
    return np.where(raw > _ZERO, kl / (_LAYER_WIDTH_A - np.minimum(np.log(jump), _ZERO)),
                    _ZERO)


def _tension_grid(coef: FloatArray, kl: FloatArray) -> _Grid:
    """The grid of ``CableShape.length`` for the slope coefficients ``coef`` (4, n): the
    rule of ``_needs_tension`` on one grid for all cables (strongly curved cables get no
    grids of their own here: M > 16 uniform panels needs |beta| > 24, a slope change over
    the span far beyond any ply's)."""
    absc = np.abs(coef[1:])
    m_need = float(np.fmax.reduce(absc[0])) * (1.0 / _PANEL_CURVATURE)  # NaN cables: 0
    layer = float(np.fmax.reduce(_layer_needs(absc, kl)))
    m = _uniform_panels(m_need)
    j = _end_halvings(layer / m)
    for points, layer_max, m_max in _SINGLE_PANEL:
        if points < _GAUSS_POINTS * (m + 2 * j) and layer <= layer_max and m_need <= m_max:
            return _single_panel(points)
    return _quadrature(m, j)


def _tension_quadrature(fit: _TensionFit) -> _TensionQuad:
    """z'(L tau) = alpha + beta tau + gamma exp(k L (tau - 1)) - delta exp(-k L tau),
    alpha = B - P L, beta = 2 P L, gamma = k c2, delta = k c1."""
    hk = _HALF * fit.k
    C, D = fit.C, fit.D
    coef = np.array([fit.B - fit.PL, fit.PL + fit.PL, hk * (C + D), hk * (D - C)])
    grid = _tension_grid(coef, fit.kl)
    if hk.shape[0] * grid.tau.shape[0] > _SPLIT_NODES:
        groups = _split_layers(coef, fit.kl, grid)
        if groups is not None:
            span = fit.batch.span
            parts = tuple((idx, _quadrature_on(coef[:, idx], fit.kl[idx], span[idx],
                                               _tension_grid(coef[:, idx], fit.kl[idx])))
                          for idx in groups)
            length = np.empty(hk.shape[0])
            for idx, part in parts:
                length[idx] = part.length
            return _TensionQuad(None, coef, None, None, None, length, parts)
    return _quadrature_on(coef, fit.kl, fit.batch.span, grid)


def _quadrature_on(coef: FloatArray, kl: FloatArray, span: FloatArray, grid: _Grid
                   ) -> _TensionQuad:
    """``_tension_quadrature`` of cables with slope coefficients ``coef`` (4, n), k L and
    span ``(n,)`` on one ``grid``."""
    n, N = kl.shape[0], grid.tau.shape[0]
    basis = np.empty((4, n, N))  # contiguous (n, N) blocks: same-shape ops stay fast
    basis[:2] = grid.poly[:, None, :]
    ef = np.multiply(kl[:, None], grid.tau_neg, out=basis[3])
    np.exp(ef, out=ef)
    basis[2] = ef[:, ::-1]  # exp(k L (tau - 1)), by the grid's mirror symmetry
    zp = np.matmul(np.ascontiguousarray(coef.T)[:, None, :], basis.transpose(1, 0, 2))[:, 0]
    s = zp * zp
    s += 1.0
    np.sqrt(s, out=s)
    return _TensionQuad(grid, coef, basis, zp, s, span * (s @ grid.w))


#: Node count (cables x nodes) of a shared tension grid above which ``_split_layers``
#: looks for cables whose boundary layers alone make the grid fine: a cable near taut
#: (k L up to ~1e16 in a Newton iterate) sets ~50 halvings of the end panels, ~1,000
#: nodes, for every cable of a batch that would need ~100 (the 6x4 kit, before the rules
#: of ``_layer_needs`` and ``_TAUT_GUESS``, which remove most such cables: grids over 300
#: nodes were half the quadrature work, and one batch of 69 copies' re-hung diagonal
#: halves peaked at ~520 MB).
_SPLIT_NODES = 20_000
#: Node-equivalent cost of one more grid (its ~15 numpy calls), for ``_split_layers``.
_GRID_COST = 3_000


def _split_layers(coef: FloatArray, kl: FloatArray, grid: _Grid
                  ) -> tuple[NDArray[np.intp], NDArray[np.intp]] | None:
    """The cables of an all-tension batch in two groups by the end refinement their
    boundary layers need (``_tension_grid``: layer k L / c_l, halvings log2(layer / m)),
    split where the nodes of two grids (the composite rule's count, 10 (m + 2 j)) plus
    ``_GRID_COST`` are fewest; None when that does not save a third of ``grid``'s nodes.
    The uniform panels m stay shared (they follow the outer curvature, which varies
    little across a ply's cables)."""
    n = kl.shape[0]
    absc = np.abs(coef[1:])
    m_need = float(np.fmax.reduce(absc[0])) * (1.0 / _PANEL_CURVATURE)
    m = _uniform_panels(m_need)
    worst = _layer_needs(absc, kl) / m
    with np.errstate(divide="ignore", invalid="ignore"):  # ``_end_halvings`` per cable
        halvings = np.where((worst > 1.0) & (worst < 1e18), np.ceil(np.log2(worst)), 0.0)
    order = np.argsort(halvings, kind="stable")
    sorted_j = halvings[order]
    # splitting after position i: cables order[:i + 1] at sorted_j[i], the rest at the top
    count = np.arange(1, n + 1)
    nodes = _GAUSS_POINTS * (m + 2.0 * sorted_j)
    cost = count * nodes + (n - count) * nodes[-1] + _GRID_COST
    cost[-1] = np.inf  # no split
    i = int(np.argmin(cost))
    if not cost[i] < (2.0 / 3.0) * n * grid.tau.shape[0]:
        return None
    return np.sort(order[:i + 1]), np.sort(order[i + 1:])


class _TensionDH(NamedTuple):
    """H d/dH of the all-tension solve, ``(n,)`` each."""

    dlen_dc: FloatArray  # d length / dC at fixed H [-]
    dlen_dd: FloatArray  # d length / dD at fixed H [-]
    dc: FloatArray  # H dC/dH [m]
    dd: FloatArray  # H dD/dH [m]
    ke4: FloatArray  # k L e / 4 = -H d(ep)/dH = H d(em)/dH
    length: FloatArray  # H d length / dH [m]


def _tension_moments(quad: _TensionQuad) -> tuple[FloatArray, ...]:
    """Moments of rho = z'/s over the nodes, ``(n,)`` each: w, w tau, w eg, w (tau - 1) eg,
    w ef, w tau ef (eg = exp(k L (tau - 1)), ef = exp(-k L tau)). One GEMM on three
    same-shape products; as contiguous rows, and none of them has to cancel."""
    if quad.parts:
        out = np.empty((6, quad.length.shape[0]))
        for idx, part in quad.parts:
            out[:, idx] = _tension_moments(part)
        return tuple(out)
    n, N = quad.zp.shape
    prod = np.empty((3, n, N))
    rho = np.divide(quad.zp, quad.s, out=prod[0])
    np.multiply(quad.basis[3], rho, out=prod[1])
    np.multiply(quad.basis[2], rho, out=prod[2])
    G = quad.grid.w3 @ prod.reshape(3 * n, N).T  # (3, 3n): rows w, w (tau - 1), w tau
    return G[0, :n], G[2, :n], G[0, 2 * n:], G[1, 2 * n:], G[0, n:2 * n], G[2, n:2 * n]


def _tension_dcd_dlnh(fit: _TensionFit, ke4: FloatArray) -> tuple[FloatArray, FloatArray]:
    """H dC/dH and H dD/dH: M (H dC, H dD) = H d(rhs) - (H dM) (C, D), per end."""
    b, k, C, D = fit.batch, fit.k, fit.C, fit.D
    # at a prescribed-slope end sigma x1 - x2
    x1 = fit.PL - k * (_HALF * fit.em + ke4) * C
    x2 = (_HALF * k * fit.ep - ke4 * (k + b.inv_a)) * D
    if fit.system is None:
        return (x1 + x1) / fit.kem2, -(x2 + x2) / fit.h2
    r0, r1 = -x1 - x2, x1 - x2
    assert fit.r_free is not None
    y = ke4 * C - _TWO * fit.r_free  # at a zero-moment end: y - sigma z
    z = ke4 * D
    if b.any_free0:
        r0 = np.where(b.free0, y + z, r0)
    if b.any_free1:
        r1 = np.where(b.free1, y - z, r1)
    m00, m01, m10, m11, inv = fit.system
    return (r0 * m11 - m01 * r1) * inv, (m00 * r1 - m10 * r0) * inv


def _tension_length_dH(fit: _TensionFit, quad: _TensionQuad) -> _TensionDH:
    """H dC/dH, H dD/dH and H d length/dH of an all-tension shape, with d length / dC
    and d length / dD at fixed H (the slope derivatives need them).

    H d/dH of k, k L, P, e is k/2, k L/2, -P, -k L e/2; z'(L tau) = alpha + beta tau +
    gamma exp(kL (tau - 1)) - delta exp(-kL tau) gives d length = L sum w z'/s dz' over
    the quadrature nodes, six moments of z'/s per cable (``_tension_moments``).
    """
    g0, g1, g2, g3, g4, g5 = _tension_moments(quad)
    L, k, D, kl = fit.batch.span, fit.k, fit.D, fit.kl
    hk = _HALF * k
    ke4 = _QUARTER * kl * fit.e
    gC = L * (hk * (g2 - g4))
    gD = L * (hk * (g2 + g4) - fit.em * fit.batch.inv_a * g0)
    dC, dD = _tension_dcd_dlnh(fit, ke4)
    _, beta, gamma, mdelta = quad.coef
    rest = (g0 * (fit.PL - D * ke4 * fit.batch.inv_a) - beta * g1
            + _HALF * (gamma * g2 + mdelta * g4 + kl * (gamma * g3 - mdelta * g5)))
    return _TensionDH(gC, gD, dC, dD, ke4, dC * gC + dD * gD + L * rest)


def _tension_dlength_dlnh(fit: _TensionFit, quad: _TensionQuad) -> FloatArray:
    """H d length / dH [m] alone (``_tension_length_dH``, its terms collected by moment:
    the Newton steps of ``solve_length`` need no more)."""
    g0, g1, g2, g3, g4, g5 = _tension_moments(quad)
    k, D = fit.k, fit.D
    ke4 = _QUARTER * fit.kl * fit.e
    dC, dD = _tension_dcd_dlnh(fit, ke4)
    _, beta, gamma, mdelta = quad.coef
    c0 = fit.PL - fit.batch.inv_a * (fit.em * dD + D * ke4)
    odd = (k * (dC + dD) + gamma) * g2 + (k * (dD - dC) + mdelta) * g4
    return fit.batch.span * (c0 * g0 - beta * g1
                             + _HALF * (odd + fit.kl * (gamma * g3 - mdelta * g5)))


def _tension_sensitivities(fit: _TensionFit, dh: _TensionDH, curv: FloatArray) -> FloatArray:
    """(9, n) rows of ``ShapeSensitivities`` for an all-tension solve; ``curv`` (2, n) z''
    at the ends."""
    b = fit.batch
    out = np.empty((9, fit.k.shape[0]))
    EI, H = b.EI, fit.H
    ei_h = EI / H
    np.divide(dh.length, H, out=out[0])
    # H dM/dH = M - 4 P EI + EI k^2 (H dC ep + sigma H dD em + ke4 (sigma D - C))
    odd = dh.dd * fit.em + fit.D * dh.ke4
    even = dh.dc * fit.ep - fit.C * dh.ke4
    p4 = _TWO * (fit.P + fit.P)
    np.multiply(curv[0] - p4 + fit.lam * (even - odd), ei_h, out=out[3])
    np.multiply(curv[1] - p4 + fit.lam * (even + odd), ei_h, out=out[6])
    # unit slope right-hand sides: (dC, dD) = M^-1 e_j at a prescribed-slope end, else 0;
    # d moment_j = EI k^2 (ep dC + sigma_j em dD)
    eik2 = EI * fit.lam
    if fit.system is None:  # dC = -+1 / (2 k em), dD = 1 / (2 (k ep - em / a))
        c, d = 1.0 / fit.kem2, 1.0 / fit.h2
        lc, ld = c * dh.dlen_dc, d * dh.dlen_dd
        np.subtract(ld, lc, out=out[1])
        np.add(ld, lc, out=out[2])
        x, y = eik2 * fit.ep * c, eik2 * fit.em * d
        np.negative(x + y, out=out[4])
        np.subtract(x, y, out=out[5])
        np.subtract(y, x, out=out[7])
        np.add(x, y, out=out[8])
        return out
    m00, m01, m10, m11, inv = fit.system
    q0 = np.where(b.free0, 0.0, inv) if b.any_free0 else inv
    q1 = np.where(b.free1, 0.0, inv) if b.any_free1 else inv
    dc0, dd0 = m11 * q0, -m10 * q0  # d/dslope0
    dc1, dd1 = -m01 * q1, m00 * q1  # d/dslope1
    np.add(dc0 * dh.dlen_dc, dd0 * dh.dlen_dd, out=out[1])
    np.add(dc1 * dh.dlen_dc, dd1 * dh.dlen_dd, out=out[2])
    e_ep, e_em = eik2 * fit.ep, eik2 * fit.em
    for dc, dd, r in ((dc0, dd0, 4), (dc1, dd1, 5)):
        x, y = dc * e_ep, dd * e_em
        np.subtract(x, y, out=out[r])
        np.add(x, y, out=out[r + 3])
    return out


# ------------------------------------------------------------------------ solving


_ENDS: dict[int, Callable[..., tuple[NDArray, ...]]] = {
    SERIES: _ends_series, COMPRESSION: _ends_compression, TENSION: _ends_tension,
}
_DENDS: dict[int, Callable[..., tuple[NDArray, ...]]] = {
    SERIES: _dends_series, COMPRESSION: _dends_compression, TENSION: _dends_tension,
}
_COEF: dict[int, Callable[..., tuple[NDArray, NDArray]]] = {
    SERIES: _coef_series, COMPRESSION: _coef_compression, TENSION: _coef_tension,
}


def _regimes(x: FloatArray) -> tuple[IntArray, tuple[tuple[int, Index], ...]]:
    """Regime per cable from x = Re(lambda) a^2, and the cables of each regime."""
    lim = _SERIES_KA**2
    lo, hi = np.minimum.reduce(x), np.maximum.reduce(x)
    for reg, alone in ((TENSION, lo > lim), (COMPRESSION, hi < -lim),
                       (SERIES, lo >= -lim and hi <= lim)):
        if alone:
            return np.full(x.shape[0], reg), ((reg, slice(None)),)
    tension, compression = x > lim, x < -lim
    regime = tension * TENSION + compression * COMPRESSION
    groups = []
    for reg, mask in ((SERIES, ~(tension | compression)), (COMPRESSION, compression),
                      (TENSION, tension)):
        idx = mask.nonzero()[0]
        if idx.shape[0]:
            groups.append((reg, idx))
    return regime, tuple(groups)


def _by_regime(table: dict[int, Callable[..., tuple[NDArray, ...]]], regime: IntArray,
               groups: tuple[tuple[int, Index], ...], a: NDArray, lam: NDArray, k: NDArray,
               q: NDArray, EI: NDArray, H: NDArray) -> tuple[NDArray, ...]:
    """Each cable's values of ``table`` (``_ENDS`` or ``_DENDS``) for its regime: with
    several regimes every regime's formulas on all cables, then selected (cheaper than
    gathers); series formulas see lambda = 0 elsewhere (the series of a stiff cable could
    overflow) and the others H = 1 at series cables (q / 2H is not used there)."""
    if len(groups) == 1:
        return table[groups[0][0]](a, lam, k, q, EI, H)
    series = regime == SERIES
    h_safe = np.where(series, 1.0, H)
    stack = None
    for reg, _ in groups:
        lam_r = np.where(series, lam, 0.0) if reg == SERIES else lam
        vals = np.array(table[reg](a, lam_r, k, q, EI, h_safe))
        stack = vals if stack is None else np.where(regime == reg, vals, stack)
    return tuple(stack)


def _end_system(ends: tuple[NDArray, ...], groups: tuple[tuple[int, Index], ...],
                chord_slope: NDArray, slope0: NDArray, slope1: NDArray, free0: BoolArray,
                free1: BoolArray) -> tuple[NDArray, ...]:
    """The 2x2 end system of the closed form (prescribed slope or zero moment at each
    end) from the end values ``ends``: m00, m01, m10, m11, the inverse of its
    determinant (NaN on a critical load) and the solution C, D."""
    _, E1, E2, _, Oh1, O2, _, r1, r2 = ends
    m00 = np.where(free0, E2, -E1)
    m01 = np.where(free0, -O2, Oh1)
    b0 = np.where(free0, -r2, slope0 + r1 - chord_slope)
    m10 = np.where(free1, E2, E1)
    m11 = np.where(free1, O2, Oh1)
    b1 = np.where(free1, -r2, slope1 - r1 - chord_slope)
    det = m00 * m11 - m01 * m10
    if any(reg == COMPRESSION for reg, _ in groups):  # the only regime with critical loads
        scale = np.maximum(np.abs(m00), np.abs(m01)) * np.maximum(np.abs(m10), np.abs(m11))
        singular = ~(np.abs(det.real) > CRITICAL_LOAD_RTOL * scale)
        if singular.any():
            det = np.where(singular, np.nan, det)
    inv = 1.0 / det
    C = (b0 * m11 - m01 * b1) * inv
    D = (m00 * b1 - m10 * b0) * inv
    return m00, m01, m10, m11, inv, C, D


def _solve(span, rise, q, EI, H, slope0, slope1, free0, free1) -> CableShape:
    """``solve_shape`` on validated ``(n,)`` arrays (H and slopes may be complex)."""
    if H.dtype == np.float64 and slope0.dtype == np.float64 and slope1.dtype == np.float64:
        lam = H / EI
        a = 0.5 * span
        a2 = a * a
        if np.minimum.reduce(lam * a2) > _SERIES_KA**2:  # all tension (``_regimes``)
            batch = _TensionBatch(span, rise, q, EI, slope0, slope1, free0, free1, a2)
            return _tension_shape(_fit_tension(batch, H, lam))
    a = 0.5 * span
    lam = H / EI
    lam_re = lam.real
    regime, groups = _regimes(lam_re * (a * a))
    n = span.shape[0]
    if (USE_COMPILED and LOOPS_SET and lam.dtype == np.float64 and slope0.dtype == np.float64
            and slope1.dtype == np.float64):  # real: the same expressions in C
        f64 = np.ascontiguousarray
        out = tuple(np.empty(n) for _ in range(6))  # k, A, B, c1, c2, P
        _cbeam.general_shape(
            (np.ascontiguousarray(regime, dtype=np.int64), *(f64(v, dtype=float) for v in (
                span, rise, q, EI, H, slope0, slope1)), f64(free0, dtype=bool),
             f64(free1, dtype=bool), _SERIES_COEF), out,
            any(reg == COMPRESSION for reg, _ in groups), CRITICAL_LOAD_RTOL)
        k, A, B, c1, c2, P = out
        return CableShape(
            span=span, rise=rise, q=q, EI=EI, H=H, slope0=slope0, slope1=slope1,
            free0=free0, free1=free1, regime=regime, k=k, A=A, B=B, c1=c1, c2=c2,
            P=P, groups=groups,
        )
    if len(groups) == 1 and groups[0][0] != SERIES:
        k = np.sqrt(-lam if groups[0][0] == COMPRESSION else lam)
    else:  # analytic in lambda on each side (complex steps), sqrt|lambda| for real lambda
        k = np.sqrt(np.where(lam_re < 0.0, -lam, lam))

    ends = _by_regime(_ENDS, regime, groups, a, lam, k, q, EI, H)
    if len(groups) == 1:
        P = ends[8] * 0.5 if groups[0][0] != SERIES else np.zeros(n)
    else:
        P = np.where(regime == SERIES, 0.0, 0.5 * ends[8])
    Ea, _, _, Oa, _, _, ra, _, _ = ends
    *_, C, D = _end_system(ends, groups, rise / span, slope0, slope1, free0, free1)
    A = 0.5 * rise - ra - Ea * C
    B = (0.5 * rise - Oa * D) / a

    if len(groups) == 1:
        c1, c2 = _COEF[groups[0][0]](a, C, D)
    else:
        c1, c2 = np.empty_like(C), np.empty_like(D)
        for reg, idx in groups:
            c1[idx], c2[idx] = _COEF[reg](a[idx], C[idx], D[idx])
    return CableShape(
        span=span, rise=rise, q=q, EI=EI, H=H, slope0=slope0, slope1=slope1,
        free0=free0, free1=free1, regime=regime, k=k, A=A, B=B, c1=c1, c2=c2,
        P=P, groups=groups,
    )


def _as_cables(*args: ArrayLike) -> list[NDArray]:
    """Broadcast the arguments to one ``(n,)`` shape (scalars give n = 1)."""
    arrs = [v if isinstance(v, np.ndarray) else np.asarray(v) for v in args]
    shape = arrs[0].shape
    if len(shape) == 1 and all(v.shape == shape or not v.ndim for v in arrs):
        # (n,) arrays and scalars (e.g. one EI): np.full is cheaper than broadcast_to
        return [v if v.ndim else np.full(shape, v) for v in arrs]
    shape = np.broadcast_shapes(*(v.shape for v in arrs))
    if len(shape) == 0:
        shape = (1,)
    if len(shape) != 1:
        raise InputError(f"cable arguments must broadcast to (n,), got shape {shape}")
    return [v if v.shape == shape else np.broadcast_to(v, shape) for v in arrs]


_F64, _BOOL = np.dtype(np.float64), np.dtype(np.bool_)


def _ready_cables(span: object, floats: tuple[object, ...], bools: tuple[object, ...],
                  EI: object, positive: tuple[object, ...] = ()) -> FloatArray | None:
    """The ``(n,)`` EI array when the arguments need no conversion, else None (then the
    general input handling converts them, or raises ``InputError``).

    Ready means: ``span`` and ``floats`` float64 ndarrays of one (n,) shape, ``bools``
    bool ndarrays of that shape, ``EI`` a float or such an array; ``span``, ``EI`` and
    ``positive`` (float64 (n,) arrays too) finite and > 0. Saves ~5 us a call at n ~ 15.
    """
    nd, f64, b1 = np.ndarray, _F64, _BOOL  # (identity: a non-canonical dtype is not ready)
    if type(span) is not nd or span.ndim != 1 or span.dtype is not f64:
        return None
    shape = span.shape
    for v in floats + positive:
        if type(v) is not nd or v.shape != shape or v.dtype is not f64:
            return None
    for v in bools:
        if type(v) is not nd or v.shape != shape or v.dtype is not b1:
            return None
    if isinstance(EI, float):
        if not 0.0 < EI < math.inf:
            return None
        ei = np.full(shape, EI)
    elif type(EI) is nd and EI.shape == shape and EI.dtype is f64:
        ei = EI
        positive = (*positive, EI)
    else:
        return None
    for v in (span, *positive):
        if not (np.minimum.reduce(v) > 0.0 and np.maximum.reduce(v) < math.inf):
            return None
    return ei


def _check_positive(span: NDArray, EI: NDArray, length: NDArray | None = None) -> None:
    """Raise ``InputError`` naming the first of span, EI, length not finite and > 0."""
    v = np.minimum(span, EI)
    w = np.maximum(span, EI)
    if length is not None:
        v, w = np.minimum(v, length), np.maximum(w, length)
    if np.minimum.reduce(v) > 0.0 and np.maximum.reduce(w) < np.inf:
        return
    for name, x, unit in (("span", span, "m"), ("EI", EI, "N m^2"), ("length", length, "m")):
        bad = None if x is None else x[~((x > 0.0) & np.isfinite(x))]
        if bad is not None and bad.size:
            raise InputError(f"must be finite and > 0 {unit}, got {bad[0]}", field=name)


def _as(v: NDArray, dtype: type) -> NDArray:
    return v if v.dtype == dtype else v.astype(dtype)


def solve_shape(
    span: ArrayLike, rise: ArrayLike, q: ArrayLike, EI: ArrayLike, H: ArrayLike,
    slope0: ArrayLike, slope1: ArrayLike, free0: ArrayLike, free1: ArrayLike,
) -> CableShape:
    """Closed-form shapes of n cables of Eq. (1) for given horizontal forces.

    Parameters (all broadcastable to ``(n,)``)
    ----------
    span : horizontal span L [m], > 0
    rise : height of the second end above the first [m]
    q : load per horizontal length, downward positive [N/m] (paper: mg / cos(theta))
    EI : flexural rigidity [N m^2], > 0
    H : horizontal force [N], tension positive; any sign, including 0
    slope0, slope1 : prescribed end slopes dz/dx [-]; ignored at a free end
    free0, free1 : bool, zero-moment (pinned) end instead of a prescribed slope

    Returns
    -------
    CableShape with per-cable coefficients. Cables exactly on a critical load come back
    with NaN coefficients (``CableShape.singular``); nothing is raised for them.
    """
    ready = _ready_cables(span, (rise, q, H, slope0, slope1), (free0, free1), EI)
    if ready is not None:
        return _solve(span, rise, q, ready, H, slope0, slope1, free0, free1)  # type: ignore
    span, rise, q, EI, H, slope0, slope1, free0, free1 = _as_cables(
        span, rise, q, EI, H, slope0, slope1, free0, free1
    )
    _check_positive(span, EI)
    fdt = np.result_type(H, slope0, slope1, float).type
    return _solve(
        _as(span, np.float64), _as(rise, np.float64), _as(q, np.float64),
        _as(EI, np.float64), _as(H, fdt), _as(slope0, fdt), _as(slope1, fdt),
        _as(free0, np.bool_), _as(free1, np.bool_),
    )


# ------------------------------------------------------------------ critical loads


def _n_fixed(end0_fixed: NDArray, end1_fixed: NDArray) -> IntArray:
    return end0_fixed.astype(int) + end1_fixed.astype(int)


def critical_load(
    span: ArrayLike, EI: ArrayLike, end0_fixed: ArrayLike, end1_fixed: ArrayLike,
    mode: ArrayLike,
) -> FloatArray:
    """Euler critical horizontal force of Eq. (2), H_cr = -alpha beta pi^2 EI / L^2 [N].

    Paper Table 1: free-free alpha beta = 1 and 4, fixed-fixed 4 and 16, free-fixed 2.046
    and 2.72 * 2.046 for modes 1 and 2 ("fixed" = prescribed slope, "free" = zero
    moment). Negative (compression). All arguments broadcast to ``(n,)``; ``mode`` 1 or 2.

    The second-mode entries are the paper's, not the exact second eigenvalues of Eq. (1):
    fixed-fixed 16 is the second *symmetric* mode (the antisymmetric one, 8.18, lies
    below it) and free-fixed 2.72 * 2.046 = 5.57 differs from the exact 6.05.
    ``solve_length`` therefore brackets with ``singular_loads`` instead.
    """
    span, EI, end0_fixed, end1_fixed, mode = _as_cables(span, EI, end0_fixed, end1_fixed, mode)
    if not np.all((mode == 1) | (mode == 2)):
        raise InputError(f"must be 1 or 2, got {mode[(mode != 1) & (mode != 2)][0]}",
                         field="mode")
    table = np.array([_TABLE1_ALPHA_BETA[i] for i in range(3)])
    ab = table[_n_fixed(np.asarray(end0_fixed, bool), np.asarray(end1_fixed, bool)),
               np.asarray(mode, int) - 1]
    return -ab * math.pi**2 * EI / span**2


def singular_loads(
    span: ArrayLike, EI: ArrayLike, free0: ArrayLike, free1: ArrayLike,
) -> FloatArray:
    """The two highest (least compressive) critical loads of Eq. (1) that a load case can
    excite, exact: ``(n, 2)`` [N], negative.

    Pinned-pinned -pi^2 and -9 pi^2 EI/L^2 (its antisymmetric modes never appear in the
    shape); clamped-clamped -4 pi^2 and -80.76 EI/L^2 (antisymmetric); pinned-clamped
    -20.19 and -59.68 EI/L^2 (tan kL = kL). These are the poles of the length-H curve
    that bound the branches ``solve_length`` searches.
    """
    span, EI, free0, free1 = _as_cables(span, EI, free0, free1)
    table = np.array([_BRANCH_KL2[i] for i in range(3)])
    kl2 = table[_n_fixed(~np.asarray(free0, bool), ~np.asarray(free1, bool))]
    return -kl2 * (EI / span**2)[:, None]


# ---------------------------------------------------------------- length equation


try:  # the compiled kernel (``_cbeam.c``), built at install where a C compiler is
    from flexplan.cable import _cbeam
except ImportError:  # an install without one: the numpy path, the same to ~1e-13
    _cbeam = None
#: Whether the compiled kernel answers (``USE_COMPILED``): wherever it is built, unless
#: the environment variable ``FLEXPLAN_COMPILED`` is ``0`` (or ``false``, ``no``, ``off``;
#: read at import). Its round-off sends the optimizer down other paths than numpy's (the
#: same model to ~1e-13), so a plan.json says which one made it
#: (``diagnostics.compiled_kernel``); the default since session 22 (README, Performance).
#: The switch is ``flexplan.compiled.compiled_allowed``, shared with the other kernels.


def _ufunc_loop(uf: np.ufunc) -> tuple[int, int] | None:
    """(address, data) of numpy's own float64 -> float64 inner loop of the one-argument
    ufunc ``uf``, read from the ufunc object: ``PyUFuncObject``'s public layout on 64-bit
    CPython (nin, nout, nargs at bytes 16, 20, 24; the loop and data arrays at 32 and 40;
    ntypes at 48; the name at 56; the type signatures at 64), after the fields it can
    check (the counts, the name) agree; None otherwise."""
    if ctypes.sizeof(ctypes.c_void_p) != 8:
        return None
    base = id(uf)

    def word(offset: int, kind=ctypes.c_void_p):
        return kind.from_address(base + offset).value

    if [word(16 + 4 * i, ctypes.c_int) for i in range(3)] != [1, 1, 2]:
        return None
    ntypes, name, types = word(48, ctypes.c_int), word(56), word(64)
    if not (0 < ntypes <= 64 and name and types):
        return None
    if ctypes.string_at(name) != uf.__name__.encode():
        return None
    sig = bytes([np.dtype(np.float64).num] * 2)
    table = ctypes.string_at(types, 2 * ntypes)
    for k in range(ntypes):
        if table[2 * k: 2 * k + 2] == sig:
            fn = ctypes.c_void_p.from_address(word(32) + 8 * k).value
            data = ctypes.c_void_p.from_address(word(40) + 8 * k).value
            return (fn, data or 0) if fn else None
    return None


def _numpy_loops() -> bool:
    """Set ``_cbeam``'s exp, log, cos and sin to numpy's own loops (``_ufunc_loop``) if
    they give np.exp's, np.log's, np.cos's and np.sin's values bit for bit on a fixed
    test set (ordinary, tiny, huge, overflowing and special arguments, in runs of several
    lengths); whether it did. The kernels that replace numpy code calling these ufuncs
    call them (numpy's SIMD versions differ from the C library's in the last bit of some
    values: other optimizer paths)."""
    if _cbeam is None:
        return False
    ufuncs = (np.exp, np.log, np.cos, np.sin)
    loops = [_ufunc_loop(uf) for uf in ufuncs]
    if None in loops:
        return False
    _cbeam.set_loops(*(v for loop in loops for v in loop))
    rng = np.random.default_rng(7)
    special = [0.0, -0.0, 1.0, -1.0, 709.8, -745.2, 1e-310, np.inf, -np.inf, np.nan]
    x = np.concatenate([rng.uniform(-60.0, 60.0, 4000), np.exp(rng.uniform(-700, 700, 997)),
                        special])
    for which, uf in enumerate(ufuncs):
        with np.errstate(all="ignore"):
            want = uf(x)
        for lo, hi in ((0, len(x)), (0, 1), (3, 10), (17, 30)):
            out = np.empty(hi - lo)
            with np.errstate(all="ignore"):
                _cbeam.numpy_loop(which, x[lo:hi].copy(), out)
            if not np.array_equal(out, want[lo:hi], equal_nan=True):
                return False
    return True


#: whether ``_cbeam`` has numpy's own exp, log, cos and sin (``_numpy_loops``): the
#: kernels that replace numpy code calling them answer only then
LOOPS_SET = _numpy_loops()


#: Since session 27 the kernel answers every batch: its tension path is real arithmetic
#: with the derivatives in closed form (numpy's all-tension formulas, cable by cable), and
#: beats numpy's vectorised tension path on the batches the ply model solves (the joint
#: Newton's 14- and 252-cable batches of ``bench_ply.py``'s state: 27 against 236 us and
#: 412 against 447 us a call); with a span in compression or near H = 0 numpy's general
#: path (complex steps over the whole batch) is slower still. Read at each call (tests
#: switch it).
USE_COMPILED = _cbeam is not None and compiled_allowed()


def _length_and_derivative(
    span, rise, q, EI, H, s0, s1, f0, f1
) -> tuple[FloatArray, FloatArray]:
    """Arc length [m] and d length / dH [m/N] of ``(n,)`` cables: by the compiled kernel
    where it answers (``USE_COMPILED``: each cable on its own quadrature grid), else in
    numpy (``_length_and_derivative_numpy``)."""
    if not USE_COMPILED:
        return _length_and_derivative_numpy(span, rise, q, EI, H, s0, s1, f0, f1)
    n = span.shape[0]
    length, dlength = np.empty(n), np.empty(n)
    _cbeam.length_and_derivative(*_kernel_args(n, span, rise, q, EI, H, s0, s1, f0, f1),
                                 length, dlength)
    return length, dlength


def joint_values(span: FloatArray, rise: FloatArray, q: FloatArray, EI: FloatArray,
                 H: FloatArray, slope0: FloatArray, slope1: FloatArray, free0: BoolArray,
                 free1: BoolArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """What a Newton step of the ply model reads of ``(n,)`` cables, by the compiled kernel
    (``USE_COMPILED`` must be true): arc length ``(n,)`` [m], end moments ``(n, 2)`` [N m]
    and ``sensitivity_rows`` ``(9, n)``, without building a ``CableShape``. The same values
    as ``solve_shape(...)``'s ``length()``, ``end_moments()`` and ``sensitivity_rows()`` to
    round-off (each cable on its own quadrature grid; derivatives by complex steps)."""
    n = span.shape[0]
    length, moments, sens = np.empty(n), np.empty((n, 2)), np.empty((9, n))
    _cbeam.joint_values(*_kernel_args(n, span, rise, q, EI, H, slope0, slope1, free0, free1),
                        length, moments, sens)
    return length, moments, sens


def _kernel_args(n: int, *cables) -> list[NDArray]:
    """The kernel's inputs as contiguous ``(n,)`` arrays, float64 for the first seven and
    bool after them (the cable arguments' order); scalars (a ply's one EI) broadcast."""
    out = []
    for k, v in enumerate(cables):
        dt = _BOOL if k >= 7 else _F64
        if not (type(v) is np.ndarray and v.dtype == dt and v.shape == (n,)
                and v.flags.c_contiguous):  # (the common case costs no numpy call)
            v = (np.full(n, v, dtype=dt) if np.ndim(v) == 0  # (a few times cheaper)
                 else np.ascontiguousarray(np.broadcast_to(v, (n,)), dtype=dt))
        out.append(v)
    return out


def _length_and_derivative_numpy(
    span, rise, q, EI, H, s0, s1, f0, f1
) -> tuple[FloatArray, FloatArray]:
    """``_length_and_derivative`` in numpy: in closed form for all-tension batches, else
    by one complex-step solve."""
    lam = H / EI
    a = 0.5 * span
    a2 = a * a
    if np.minimum.reduce(lam * a2) > _SERIES_KA**2:  # all tension (``_regimes``)
        fit = _fit_tension(_TensionBatch(span, rise, q, EI, s0, s1, f0, f1, a2), H, lam)
        quad = _tension_quadrature(fit)
        return quad.length, _tension_dlength_dlnh(fit, quad) / H
    h = _COMPLEX_STEP * (np.abs(H) + EI / span**2)
    lc = _solve(span, rise, q, EI, H + 1j * h, s0, s1, f0, f1).length()
    return lc.real, lc.imag / h


def _first_pole(span: FloatArray, EI: FloatArray, f0: BoolArray, f1: BoolArray) -> FloatArray:
    """``singular_loads(...)[:, 0]`` for validated ``(n,)`` arrays [N]."""
    n_fixed = np.add(~f0, ~f1, dtype=np.intp)
    return -_BRANCH1_KL2[n_fixed] * (EI / span**2)


#: (k L)^2 of the first pole by number of prescribed-slope ends (``_BRANCH_KL2``).
_BRANCH1_KL2 = np.array([_BRANCH_KL2[i][0] for i in range(3)])
#: Guesses of ``solve_length`` at or above this [N] are a taut cable's ``TAUT_H`` (a slack
#: cable's H is below ~1e5 N: its excess over the chord is above ``LENGTH_RTOL``): a cable
#: slack again starts from the parabolic estimate instead of walking down from 1e30 N in
#: Newton steps clipped to e^10 (six or seven of them, on grids refined for k L ~ 1e16).
_TAUT_GUESS = 0.01 * TAUT_H
#: Newton steps of the warm start before ``solve_length`` falls back to its full search;
#: a guess within a few per cent converges in 3 or 4.
_WARM_NEWTON = 12


def _newton_branch1(span, rise, q, EI, fabric, s0, s1, f0, f1, chord, pole, w, w_lo,
                    max_iter: int, out_of_tension: list | None = None
                    ) -> tuple[FloatArray, IntArray, CableShape] | None:
    """Safeguarded Newton of ``_newton_length`` on branch 1 for an all-tension batch,
    every cable evaluated every step (converged ones at their H: no gathers, and the
    last step's shape, with its quadrature, is the solution's). ``w`` = log(H - pole)
    starts in (w_lo, inf). Returns (H, iterations, shape), or None when a step leaves
    tension or some cable has not converged within ``max_iter`` steps (the caller then
    runs the full search); a non-finite length fails the bracket test, so it ends so too.
    """
    n = span.shape[0]
    a = 0.5 * span
    a2 = a * a
    batch = _TensionBatch(span, rise, q, EI, s0, s1, f0, f1, a2)
    if USE_COMPILED:  # the same Newton per cable in C, then the shape at its answer
        return _newton_branch1_compiled(batch, fabric, chord, pole, w, w_lo, max_iter,
                                        out_of_tension)
    inv_excess = 1.0 / (fabric - chord)
    tol = LENGTH_SOLVE_RTOL * fabric
    lo, hi = w_lo, np.full(n, np.inf)
    done = np.zeros(n, np.bool_)
    pending = []  # done before each step: the iteration counts
    for _ in range(max_iter):
        ew = np.exp(w)
        H = pole + ew
        lam = H / EI
        if not np.minimum.reduce(lam * a2) > _SERIES_KA**2:
            return None
        fit = _fit_tension(batch, H, lam)
        quad = _tension_quadrature(fit)
        length = quad.length
        f = length - fabric
        pending.append(done)
        done = done | (np.abs(f) <= tol)
        if np.logical_and.reduce(done):
            shape = _tension_shape(fit)
            shape.__dict__["_tension_quad"] = quad
            its = len(pending) - np.add.reduce(np.array(pending), axis=0, dtype=np.int_)
            return H, its, shape
        # Newton on r = log((length - chord) / excess) over w, inside the bracket
        ex = length - chord
        dl = _tension_dlength_dlnh(fit, quad) * ew
        if np.minimum.reduce(ex) > 0.0:
            step = np.log(ex * inv_excess) * (ex * H) / dl
        else:  # a length at the chord (round-off): NaN steps, which the bracket refuses
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.log(ex * inv_excess) * (ex * H) / dl
        w_new = w - np.minimum(np.maximum(step, _MINUS_TEN), _TEN)
        lo = np.where(f > _ZERO, w, lo)
        hi = np.where(f < _ZERO, w, hi)
        good = (w_new > lo) & (w_new < hi)  # False for NaN
        if not np.logical_and.reduce(good | done):
            bisect = np.where(np.isfinite(hi), 0.5 * (lo + hi), np.maximum(w, lo) + 2.0)
            w_new = np.where(good, w_new, bisect)
        w = np.where(done, w, w_new)
    return None


def _newton_branch1_compiled(batch: _TensionBatch, fabric, chord, pole, w, w_lo,
                             max_iter: int, out_of_tension: list | None = None
                             ) -> tuple[FloatArray, IntArray, CableShape] | None:
    """``_newton_branch1`` by the kernel's Newton (``_newton_loop``, compiled: the same
    safeguarded steps on log(H - pole), cable by cable, each on its own grid), then the
    all-tension shape at its H; None as there (a cable not converged within
    ``max_iter`` steps or out of tension at its answer).

    ``out_of_tension`` (a list): where every cable converged but some answer is out of
    tension, and no step met ``_newton_loop``'s ``give_up_low`` test, (H, iterations) is
    appended to it: then the answer of ``_newton_length``'s untested search from the same
    start (``_branch1_untested``: the lean loop again, which fails the same way, then the
    general loop, whose steps are these same steps) is known, bit for bit."""
    n = batch.span.shape[0]
    w, w_lo = np.array(w, dtype=float), np.array(w_lo, dtype=float)
    H, its = np.empty(n), np.empty(n, np.int64)
    ok = np.ones(n, np.bool_)
    args = _kernel_args(n, batch.span, batch.rise, batch.q, batch.EI, fabric, batch.slope0,
                        batch.slope1, batch.free0, batch.free1)
    # mode 2: the steps of mode 0 (no give-up), reporting whether mode 1 would have stopped
    met = _cbeam.newton_loop(*args, *_kernel_args(n, chord, fabric - chord, pole), w, w_lo,
                             np.full(n, np.inf), ok, H, its, max_iter, 2, LENGTH_SOLVE_RTOL)
    if not np.logical_and.reduce(ok):
        return None
    lam = H / batch.EI
    if not np.minimum.reduce(lam * batch.a2) > _SERIES_KA**2:
        if out_of_tension is not None and not met:
            out_of_tension.append((H, its.astype(np.int_)))
        return None
    return H, its.astype(np.int_), _tension_shape(_fit_tension(batch, H, lam))


def _solve_length_warm(span, rise, q, EI, fabric, s0, s1, f0, f1, guess
                       ) -> LengthSolution | None:
    """``solve_length`` with a warm start on validated ``(n,)`` arrays, when every cable
    is slack, its guess lies on branch 1 (and is no taut cable's ``TAUT_H``) and the lean
    Newton converges there; else None.

    No branch test: a root on branch 1 (H above the first pole) exists exactly when the
    length just above the pole exceeds the fabric, since on branch 1 the length falls
    monotonically to the chord (the bracketing of ``_newton_length`` rests on the same),
    so converging to one is the test's answer, at no extra cost.
    """
    chord = np.hypot(span, rise)
    if np.logical_or.reduce(chord >= fabric * (1.0 - LENGTH_RTOL)):
        return None  # taut cables: the general path
    if not np.maximum.reduce(guess) < _TAUT_GUESS:
        return None  # a cable taut at the guess, slack now: ``_newton_start`` starts it
    pole = _first_pole(span, EI, f0, f1)
    w_lo = np.log(np.abs(pole) * BRANCH_MARGIN)
    d = guess - pole
    if not np.minimum.reduce(d) > 0.0:
        return None
    w = np.log(d)
    if not np.minimum.reduce(w - w_lo) > 0.0:
        return None
    w = np.maximum(w, w_lo + 1e-3)
    general: list = []
    res = _newton_branch1(span, rise, q, EI, fabric, s0, s1, f0, f1, chord, pole, w, w_lo,
                          _WARM_NEWTON, general)
    n = span.shape[0]
    if res is None and general:
        # converged out of tension: the general path's own answer (its untested search
        # from this start takes these steps; ``_newton_branch1_compiled``), its shape by
        # the general closed form as there
        H, its = general[0]
        return LengthSolution(H=H, shape=_solve(span, rise, q, EI, H, s0, s1, f0, f1),
                              ok=np.ones(n, np.bool_), taut=np.zeros(n, np.bool_),
                              iterations=its, branch=np.ones(n, np.int_),
                              fabric_length=fabric)
    if res is None:
        return None
    H, its, shape = res
    return LengthSolution(H=H, shape=shape, ok=np.ones(n, np.bool_),
                          taut=np.zeros(n, np.bool_), iterations=its,
                          branch=np.ones(n, np.int_), fabric_length=fabric)


def solve_length(
    span: ArrayLike, rise: ArrayLike, q: ArrayLike, EI: ArrayLike, length: ArrayLike,
    slope0: ArrayLike, slope1: ArrayLike, free0: ArrayLike, free1: ArrayLike,
    H_guess: ArrayLike | None = None,
) -> LengthSolution:
    """Horizontal force H per cable such that its arc length equals its fabric length.

    Arguments as ``solve_shape`` (all broadcastable to ``(n,)``) with ``length`` the
    fabric length [m] instead of H, and an optional warm start ``H_guess`` [N].

    Paper Sec. 3.5: H is searched above the first critical load (branch 1). Where the
    length just above it (``BRANCH_MARGIN``) is still shorter than the fabric, the first
    mode is not excited (e.g. equal end slopes, Fig. 12 right) and H is searched between
    the second and the first critical load (branch 2). The critical loads are the exact
    poles of ``singular_loads`` (Table 1's second-mode values are not poles of every set-up,
    see ``critical_load``). On branch 1 the length falls from infinity at the pole to the
    chord as H grows, roughly like (H - H_pole)^-2 at both ends, so Newton's method on
    log(length - chord) over log(H - H_pole), safeguarded by bisection inside the bracket,
    converges in a few steps from anywhere (branch 2 alike, between its poles); the
    derivative is exact (closed form for all-tension batches, else complex step).
    Converged means |length - fabric| <= ``LENGTH_SOLVE_RTOL`` * fabric.

    With ``H_guess`` on branch 1 for every cable the branch test is skipped: converging
    on branch 1 proves it (there the length falls monotonically to the chord, as the
    bracketing assumes), and otherwise the full search above runs. The branch test itself
    first tries the inscribed polygon through 33 points, a lower bound of the length:
    next to an excited pole the length is hundreds of fabrics long.

    Cables whose chord is not shorter than the fabric (``taut``) get ``H = TAUT_H`` and the
    straight chord, and failures get ``ok = False``; nothing is raised here (see
    ``solve_length_single``).
    """
    if H_guess is not None:
        ready = _ready_cables(span, (rise, q, slope0, slope1, H_guess), (free0, free1), EI,
                              positive=(length,))
        if ready is not None:
            sol = _solve_length_warm(span, rise, q, ready, length, slope0, slope1, free0,
                                     free1, H_guess)
            if sol is not None:
                return sol
    args = _as_cables(span, rise, q, EI, length, slope0, slope1, free0, free1,
                      np.nan if H_guess is None else H_guess)
    span, rise, q, EI, fabric, s0, s1 = (np.asarray(v, float) for v in args[:7])
    f0, f1 = (np.asarray(v, bool) for v in args[7:9])
    guess = np.asarray(args[9], float)
    _check_positive(span, EI, fabric)
    n = span.shape[0]

    chord = np.hypot(span, rise)
    taut = chord >= fabric * (1.0 - LENGTH_RTOL)
    H = np.full(n, TAUT_H)
    ok = np.zeros(n, bool)
    its = np.zeros(n, int)
    branch = np.zeros(n, int)

    act = np.flatnonzero(~taut)
    shape = None
    if act.size:
        res = _newton_length(span[act], rise[act], q[act], EI[act], fabric[act], s0[act],
                             s1[act], f0[act], f1[act], guess[act], chord[act])
        H[act], ok[act], its[act], branch[act], shape = res
        if act.size < n:
            shape = None
        if not ok[act].all():
            logger.debug("solve_length: %d of %d cables did not converge",
                         int((~ok[act]).sum()), act.size)
    if shape is None:  # taut cables at H = TAUT_H: no series regime for them
        shape = _solve(span, rise, np.where(taut, 0.0, q), EI, H, s0, s1, f0 | taut,
                       f1 | taut)
    return LengthSolution(H=H, shape=shape, ok=ok, taut=taut, iterations=its,
                          branch=branch, fabric_length=fabric)


def _newton_length(span, rise, q, EI, fabric, s0, s1, f0, f1, guess, chord):
    """Branch selection and safeguarded Newton for slack cables; all ``(n,)``.

    With a warm start ``guess`` [N] on branch 1 for every cable, Newton on branch 1 runs
    first, without the branch test (``_branch1_untested``); only when some cable does not
    converge within ``_WARM_NEWTON`` steps does the full search below run, from scratch.
    """
    n = span.shape[0]
    poles = singular_loads(span, EI, f0, f1)
    p1, p2 = poles[:, 0], poles[:, 1]
    excess = fabric - chord
    quick = _branch1_untested(span, rise, q, EI, fabric, s0, s1, f0, f1, guess, chord, p1,
                              excess)
    if quick is not None:
        return quick

    def length_at(h: NDArray, sel: Index) -> NDArray:
        shape = _solve(span[sel], rise[sel], q[sel], EI[sel], h, s0[sel], s1[sel],
                       f0[sel], f1[sel])
        return shape._length(_BRANCH_TEST_PANELS)[0]

    def longer_at(h: NDArray, sel: Index) -> BoolArray:
        """length > fabric at H = h; next to an excited pole the length is hundreds of
        fabrics, which the inscribed polygon (a lower bound of the arc length) shows at
        a tenth of the quadrature's cost; only undecided cables get the quadrature."""
        fab = fabric[sel]
        shape = _solve(span[sel], rise[sel], q[sel], EI[sel], h, s0[sel], s1[sel],
                       f0[sel], f1[sel])
        x, z = shape.sample(_BRANCH_POLYGON_POINTS)
        longer = np.hypot(np.diff(x, axis=1), np.diff(z, axis=1)).sum(axis=1) > fab
        rest = np.flatnonzero(~longer)
        if rest.size:
            longer[rest] = shape._subset(rest)._length(_BRANCH_TEST_PANELS)[0] > fab[rest]
        return longer

    test_h = p1 * (1.0 - BRANCH_MARGIN)
    second = ~longer_at(test_h, slice(None))
    pole = np.where(second, p2, p1)
    w_lo = np.log(np.abs(pole) * BRANCH_MARGIN)  # H = pole (1 - margin)
    w_hi = np.where(second, np.log(p1 * (1.0 + BRANCH_MARGIN) - p2), np.inf)
    ok = np.ones(n, bool)
    if second.any():  # branch 2 needs a sign change between its two ends
        sel = np.flatnonzero(second)
        lo_longer = longer_at(p2[sel] * (1.0 - BRANCH_MARGIN), sel)
        hi_len = length_at(p1[sel] * (1.0 + BRANCH_MARGIN), sel)
        ok[sel] = lo_longer & (hi_len < fabric[sel])

    w = _newton_start(span, rise, q, excess, guess, second, pole, w_lo, w_hi)
    if not second.any():  # all on branch 1: the lean loop, when the batch stays in tension
        lean = _newton_branch1(span, rise, q, EI, fabric, s0, s1, f0, f1, chord, p1, w, w_lo,
                               _MAX_NEWTON)
        if lean is not None:
            return lean[0], ok, lean[1], np.ones(n, np.int_), lean[2]
    H, ok, its = _newton_loop(span, rise, q, EI, fabric, s0, s1, f0, f1, chord, excess,
                              pole, w, w_lo, w_hi, ok, _MAX_NEWTON)
    branch = np.where(second, 2, 1)
    return H, ok, its, branch, None


def _newton_start(span, rise, q, excess, guess, second, pole, w_lo, w_hi) -> FloatArray:
    """Start w = log(H - pole) of ``_newton_length``: the guess if it lies in the branch,
    else a parabolic-cable estimate (all ``(n,)``; ``excess`` = fabric - chord [m])."""
    m2 = (rise / span) ** 2
    h_par = np.abs(q) * span**1.5 / np.sqrt(24.0 * excess * (1.0 + m2) ** 1.5)
    w_default = np.where(second, w_hi - 1.0, np.log(np.maximum(h_par, 0.0) - pole))
    w_default = np.where(np.isfinite(w_default), w_default, w_lo + 1.0)
    with np.errstate(invalid="ignore"):
        w_guess = np.log(guess - pole)
    use_guess = (np.isfinite(w_guess) & (w_guess > w_lo) & (w_guess < w_hi)
                 & (guess < _TAUT_GUESS))
    w = np.where(use_guess, w_guess, w_default)
    return np.minimum(np.maximum(w, w_lo + 1e-3), np.where(second, w_hi - 1e-3, np.inf))


def _branch1_untested(span, rise, q, EI, fabric, s0, s1, f0, f1, guess, chord, p1, excess):
    """``_newton_length`` without its branch test, for warm starts on branch 1: the result
    when every cable converges on branch 1 within ``_WARM_NEWTON`` steps, else None.

    Converging on branch 1 is the branch test's answer: there the length falls
    monotonically from the pole to the chord (as the bracketing assumes), so a root above
    the test point H = p1 (1 - margin) means the length there exceeds the fabric. With
    every cable on branch 1 the start and the iterates are those of the tested search, so
    the result is the same, bit for bit; only the test's two or three shape solves and
    samples are saved (in the 2D kit's spans with compression, the common case).
    """
    n = span.shape[0]
    if not np.minimum.reduce(guess - p1) > 0.0:  # (False for NaN: no warm start)
        return None
    second = np.zeros(n, np.bool_)
    w_lo = np.log(np.abs(p1) * BRANCH_MARGIN)
    w_hi = np.full(n, np.inf)
    with np.errstate(invalid="ignore"):
        w_guess = np.log(guess - p1)
    if not np.minimum.reduce(w_guess - w_lo) > 0.0:
        return None
    w = _newton_start(span, rise, q, excess, guess, second, p1, w_lo, w_hi)
    lean = _newton_branch1(span, rise, q, EI, fabric, s0, s1, f0, f1, chord, p1, w, w_lo,
                           _MAX_NEWTON)
    ones = np.ones(n, np.int_)
    if lean is not None:
        return lean[0], np.ones(n, bool), lean[1], ones, lean[2]
    H, ok, its = _newton_loop(span, rise, q, EI, fabric, s0, s1, f0, f1, chord, excess,
                              p1, w, w_lo, w_hi, np.ones(n, bool), _WARM_NEWTON,
                              give_up_low=True)
    if not np.logical_and.reduce(ok):
        return None
    return H, ok, its, ones, None


def _newton_loop(span, rise, q, EI, fabric, s0, s1, f0, f1, chord, excess, pole, w, w_lo,
                 w_hi, ok, max_iter: int, give_up_low: bool = False
                 ) -> tuple[FloatArray, BoolArray, IntArray]:
    """The safeguarded Newton of ``_newton_length`` on w = log(H - pole) inside the
    brackets (``w_lo``, ``w_hi``), for the cables with ``ok`` (the others are left as
    failed); at most ``max_iter`` steps. Returns H [N], converged and iterations, ``(n,)``.
    ``w``, ``w_lo``, ``w_hi`` and ``ok`` are updated in place.

    ``give_up_low``: stop, every cable failed, as soon as a Newton step of a cable that
    has not yet been longer than its fabric leaves the bracket at its lower end, towards
    the pole: the sign of a root on the other branch (``_branch1_untested``), else of a
    search the caller repeats anyway."""
    n = span.shape[0]
    if USE_COMPILED:  # the same loop per cable in C (``_cbeam.newton_loop``)
        H, its = np.empty(n), np.empty(n, np.int64)
        args = _kernel_args(n, span, rise, q, EI, fabric, s0, s1, f0, f1)
        tail = _kernel_args(n, chord, excess, pole)
        gave_up = _cbeam.newton_loop(*args, *tail, w, w_lo, w_hi, ok, H, its, max_iter,
                                     give_up_low, LENGTH_SOLVE_RTOL)
        if gave_up:
            ok[:] = False
        return H, ok, its
    w_lo0 = w_lo.copy() if give_up_low else w_lo
    cab = (span, rise, q, EI)
    H = pole + np.exp(w)
    done = ~ok
    its = np.zeros(n, int)
    for _ in range(max_iter):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        if act.size == n:  # every cable active: views, not gathers (the same values)
            act = slice(None)
        wa = w[act].copy()
        ha = pole[act] + np.exp(wa)
        la, dla = _length_and_derivative(*(v[act] for v in cab), ha, s0[act], s1[act],
                                         f0[act], f1[act])
        its[act] += 1
        H[act] = ha
        f = la - fabric[act]
        conv = np.abs(f) <= LENGTH_SOLVE_RTOL * fabric[act]
        lo = np.where(f > 0.0, wa, w_lo[act])
        hi = np.where(f < 0.0, wa, w_hi[act])
        w_lo[act], w_hi[act] = lo, hi
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.log((la - chord[act]) / excess[act])
            dr = dla * np.exp(wa) / (la - chord[act])
            step = -r / dr
        step = np.minimum(np.maximum(step, _MINUS_TEN), _TEN)  # np.clip, without its overhead
        w_new = wa + step
        if give_up_low and np.logical_or.reduce((lo <= w_lo0[act]) & ~(w_new > lo)):
            ok[:] = False
            return H, ok, its
        bad = ~np.isfinite(w_new) | (w_new <= lo) | (w_new >= hi)
        bisect = np.where(np.isfinite(hi), 0.5 * (lo + hi), np.maximum(wa, lo) + 2.0)
        w_new = np.where(bad, bisect, w_new)
        stalled = (hi - lo) <= 1e-15 * np.maximum(1.0, np.abs(wa))
        w[act] = w_new
        newly = conv | stalled | ~np.isfinite(f)
        ok[act] = np.where(newly, conv, ok[act])
        done[act] = newly
    ok &= done & np.isfinite(H)
    return H, ok, its


def solve_length_single(
    span: float, rise: float, q: float, EI: float, length: float,
    slope0: float = 0.0, slope1: float = 0.0, free0: bool = False, free1: bool = False,
    H_guess: float | None = None,
) -> LengthSolution:
    """``solve_length`` for one cable (n = 1) that raises instead of flagging.

    Raises ``CableError`` when the chord is not shorter than the fabric, ``SolverError``
    when no H on the searched branch gives the length.
    """
    sol = solve_length(span, rise, q, EI, length, slope0, slope1, free0, free1, H_guess)
    if sol.taut[0]:
        chord = math.hypot(float(span), float(rise))
        raise CableError(f"chord {chord:.6g} m is longer than the fabric {float(length):.6g} m")
    if not sol.ok[0]:
        raise SolverError(
            f"no horizontal force gives arc length {float(length):.6g} m on branch "
            f"{int(sol.branch[0])} (span {float(span):.6g} m, rise {float(rise):.6g} m)"
        )
    return sol
