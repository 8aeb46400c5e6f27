"""Tests of flexplan.geometry; the molds they share are built here.

Sources: paper = Krogh, Sherwood & Jakobsen (2019), Adv. Manuf.: Polym. Compos. Sci. 5(4)
234-249, Appendix A; the saddle and the dome are the ones shipped in ``molds/saddle.yaml``
and ``molds/dome.yaml``.
"""

from __future__ import annotations

from flexplan.geometry.polynomial import PolynomialSurface

#: Offset [m] of the paper's 3D mold: Table A.1's z values are all Eq. (8) + 0.0815 m
#: (DESIGN.md §3).
EQ8_OFFSET = 0.0815


def eq7_mold() -> PolynomialSurface:
    """Paper Eq. (7), the 2D mold: z(x) on x in [0, 0.16] m."""
    return PolynomialSurface({(5, 0): -17113.0, (4, 0): 5413.0, (3, 0): -440.0,
                              (2, 0): -5.45, (1, 0): 1.24, (0, 0): 0.01}, (0.0, 0.16))


def eq8_mold() -> PolynomialSurface:
    """Paper Eq. (8) + 0.0815 m, the 3D mold, on [0, 0.45]^2 m."""
    return PolynomialSurface({(0, 0): EQ8_OFFSET, (1, 0): 1.004, (0, 1): 1.089,
                              (2, 0): -3.667, (1, 1): -4.4, (0, 2): -3.75, (3, 0): 3.086,
                              (2, 1): 8.889, (0, 3): 4.321}, (0.0, 0.45), (0.0, 0.45))


def saddle_mold() -> PolynomialSurface:
    """z = 0.1 + 1.5 (x - 0.25)^2 - 1.5 (y - 0.25)^2 on [0, 0.5]^2 m (molds/saddle.yaml)."""
    return PolynomialSurface({(0, 0): 0.1, (1, 0): -0.75, (2, 0): 1.5, (0, 1): 0.75,
                              (0, 2): -1.5}, (0.0, 0.5), (0.0, 0.5))


def dome_mold() -> PolynomialSurface:
    """z = 0.15 - 1.5 (x - 0.3)^2 - 1.5 (y - 0.3)^2 on [0, 0.6]^2 m (molds/dome.yaml)."""
    return PolynomialSurface({(0, 0): -0.12, (1, 0): 0.9, (0, 1): 0.9, (2, 0): -1.5,
                              (0, 2): -1.5}, (0.0, 0.6), (0.0, 0.6))


def flat_mold(height: float = 0.05) -> PolynomialSurface:
    """The plane z = ``height`` [m] on [0, 1]^2 m."""
    return PolynomialSurface({(0, 0): height}, (0.0, 1.0), (0.0, 1.0))
