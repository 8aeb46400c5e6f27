"""The ply, its material and its gripper grid (core layer: plain frozen dataclasses).

Fabric coordinates ``(u, v)`` [m] run along the ply's x and y fibres, measured from
gripper (1, 1). Gripper (i, j) (paper indexing, from 1; i along x, j along y) sits at
fabric ``((i - 1) * pitch_x, (j - 1) * pitch_y)``. Its id is ``g<i>_<j>``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from flexplan.geometry.surface import FloatArray


def gripper_id(i: int, j: int) -> str:
    """Id of gripper (i, j), indices from 1: ``g<i>_<j>``."""
    return f"g{i}_{j}"


@dataclass(frozen=True)
class Material:
    """Cable-model material of a woven prepreg ply (paper Sec. 3.4)."""

    EI: float  #: flexural rigidity of a cable [N m^2]
    mg: float  #: weight per unit length of a cable [N/m]
    thickness: float  #: ply thickness [m]
    areal_density: float  #: areal mass density [kg/m^2]
    locking_angle: float  #: shear locking angle [rad]


@dataclass(frozen=True)
class GripperGrid:
    """A rectangular grid of ``nx`` x ``ny`` suction grippers on the ply."""

    nx: int  #: grippers along x (the ply's u fibre)
    ny: int  #: grippers along y (the ply's v fibre); 1 for a 2D strip
    pitch_x: float  #: fabric length between x-neighbours [m]
    pitch_y: float  #: fabric length between y-neighbours [m]
    diameter: float  #: suction cup diameter [m]
    max_tilt: float  #: largest tilt the bellow allows [rad]

    @property
    def count(self) -> int:
        """Number of grippers N."""
        return self.nx * self.ny

    @cached_property
    def index(self) -> list[tuple[int, int]]:
        """Paper indices (i, j) from 1, in storage order (j outer, i inner)."""
        return [(i, j) for j in range(1, self.ny + 1) for i in range(1, self.nx + 1)]

    @cached_property
    def ids(self) -> list[str]:
        """Gripper ids ``g<i>_<j>`` in storage order."""
        return [gripper_id(i, j) for i, j in self.index]

    def flat(self, i: int, j: int) -> int:
        """Storage position of gripper (i, j)."""
        return (j - 1) * self.nx + (i - 1)

    def lookup(self, gid: str) -> int:
        """Storage position of the gripper with id ``gid``; ``KeyError`` if unknown."""
        return self.ids.index(gid)

    @cached_property
    def fabric_uv(self) -> FloatArray:
        """Fabric coordinates of every gripper, ``(N, 2)`` [m]."""
        return np.array([((i - 1) * self.pitch_x, (j - 1) * self.pitch_y)
                         for i, j in self.index], dtype=float)

    @cached_property
    def x_edges(self) -> list[tuple[int, int]]:
        """Pairs of storage positions joined along x (i, j)-(i+1, j)."""
        return [(self.flat(i, j), self.flat(i + 1, j))
                for j in range(1, self.ny + 1) for i in range(1, self.nx)]

    @cached_property
    def y_edges(self) -> list[tuple[int, int]]:
        """Pairs of storage positions joined along y (i, j)-(i, j+1)."""
        return [(self.flat(i, j), self.flat(i, j + 1))
                for j in range(1, self.ny) for i in range(1, self.nx + 1)]

    @cached_property
    def edges(self) -> list[tuple[int, int]]:
        """All edge-neighbour pairs (x edges first)."""
        return self.x_edges + self.y_edges

    def edge_pitch(self, k: int) -> float:
        """Fabric length of edge ``k`` of ``edges`` [m]."""
        return self.pitch_x if k < len(self.x_edges) else self.pitch_y

    @cached_property
    def cells(self) -> list[tuple[int, int, int, int]]:
        """Unit cells as storage positions of corners (i,j), (i+1,j), (i+1,j+1), (i,j+1)."""
        return [(self.flat(i, j), self.flat(i + 1, j), self.flat(i + 1, j + 1), self.flat(i, j + 1))
                for j in range(1, self.ny) for i in range(1, self.nx)]

    @cached_property
    def neighbours(self) -> list[list[int]]:
        """Edge neighbours of every gripper (storage positions)."""
        out: list[list[int]] = [[] for _ in range(self.count)]
        for a, b in self.edges:
            out[a].append(b)
            out[b].append(a)
        return out


@dataclass(frozen=True)
class Ply:
    """A rectangular ply with a gripper grid; fibres parallel to its edges."""

    name: str
    size_x: float  #: ply length along its x fibre [m]
    size_y: float  #: ply width along its y fibre [m]; 0 for a 2D strip
    corner_uv: tuple[float, float]  #: fabric coordinates of the ply corner (min u, min v) [m]
    material: Material
    grid: GripperGrid
    description: str = ""
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def is_2d(self) -> bool:
        """True for a strip of grippers in the x-z plane (paper Sec. 3.2, 5.1)."""
        return self.grid.ny == 1 and self.size_y == 0.0

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """Fabric rectangle ``(u_min, u_max, v_min, v_max)`` of the ply [m]."""
        u0, v0 = self.corner_uv
        return (u0, u0 + self.size_x, v0, v0 + self.size_y)

    @property
    def centre_uv(self) -> tuple[float, float]:
        """Fabric coordinates of the ply centre [m]."""
        u0, u1, v0, v1 = self.extent
        return (0.5 * (u0 + u1), 0.5 * (v0 + v1))
