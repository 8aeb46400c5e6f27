"""Cables: the planar cable with bending stiffness of Eq. (1) (paper Sec. 3.1, 3.5)."""

from flexplan.cable.beam import (
    CableSample,
    CableShape,
    LengthSolution,
    ShapeSensitivities,
    critical_load,
    singular_loads,
    solve_length,
    solve_length_single,
    solve_shape,
)

__all__ = [
    "CableSample",
    "CableShape",
    "LengthSolution",
    "ShapeSensitivities",
    "critical_load",
    "singular_loads",
    "solve_length",
    "solve_length_single",
    "solve_shape",
]
