"""Contact state of a ply on the mold (paper Sec. 3.1, Fig. 8), as an explicit value.

Whatever part of a cable has come within ConTol of the mold is fixed there for good
(tacky prepreg: infinite friction), and a gripper within GrpTol of the mold is placed.
The state is path dependent, so it is carried from one evaluation to the next: each
evaluation takes a ``ContactState`` as input and the drape loop commits a new one.

Fabric coordinates along a cable run from its end A (``s = 0``) to its end B
(``s = length``) [m]; a contact interval keeps the mold points where its two ends were
laid down, so the fabric held between them is conserved exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ContactInterval:
    """A portion ``[s0, s1]`` [m] of cable ``cable`` fixed on the mold, with its end points."""

    cable: int  #: index into the ply's cable list
    s0: float  #: fabric coordinate of the start, from the cable's end A [m]
    s1: float  #: fabric coordinate of the end [m]
    p0: tuple[float, float, float]  #: mold point where ``s0`` lies [m]
    p1: tuple[float, float, float]  #: mold point where ``s1`` lies [m]


@dataclass(frozen=True)
class ContactState:
    """Which grippers are placed (and where) and which cable portions lie on the mold."""

    placed: tuple[int, ...] = ()  #: storage positions of placed grippers
    placed_at: tuple[tuple[float, float, float], ...] = ()  #: their fixed positions [m]
    intervals: tuple[ContactInterval, ...] = ()  #: fixed cable portions, sorted
    #: fabric length [m] of diagonals frozen when they first touched (their shear is fixed)
    frozen_lengths: tuple[tuple[int, float], ...] = field(default=())

    def __hash__(self) -> int:
        # the ply model keys its warm starts and predictors by state, dozens of lookups
        # per evaluation: the fields' hash (nested tuples) is computed once
        h = self.__dict__.get("_hash")
        if h is None:
            h = hash((self.placed, self.placed_at, self.intervals, self.frozen_lengths))
            object.__setattr__(self, "_hash", h)
        return h

    @property
    def empty(self) -> bool:
        """True before any contact."""
        return not self.placed and not self.intervals

    def is_placed(self, gripper: int) -> bool:
        """True when ``gripper`` lies on the mold."""
        return gripper in self.placed

    def placed_position(self, gripper: int) -> np.ndarray:
        """Fixed position ``(3,)`` [m] of a placed gripper."""
        return np.asarray(self.placed_at[self.placed.index(gripper)], dtype=float)

    def on_cable(self, cable: int) -> list[ContactInterval]:
        """Contact intervals of one cable, sorted by ``s0``."""
        return sorted((iv for iv in self.intervals if iv.cable == cable), key=lambda iv: iv.s0)

    def frozen_length(self, cable: int) -> float | None:
        """Frozen fabric length of a diagonal [m], or None."""
        for c, length in self.frozen_lengths:
            if c == cable:
                return length
        return None
