"""Checks that settle a drape as infeasible before any iteration runs.

Each returns one line saying which criterion fails and where; ``plan_drape`` turns them
into an ``infeasible`` plan at iteration 0 (exit code 3) instead of spending its budget.
"""

from __future__ import annotations

import math

import numpy as np

from flexplan.problem import Problem
from flexplan.targets import TargetSet


def tilt_failures(problem: Problem, targets: TargetSet) -> list[str]:
    """Targets on mold slopes steeper than the gripper tilt limit: a placed suction cup
    lies flat on the mold, so its bellow must tilt by the mold's slope there."""
    grid = problem.ply.grid
    g = problem.surface.gradient(targets.points[:, :2])
    slope = np.degrees(np.arctan(np.linalg.norm(g, axis=1)))
    limit = math.degrees(problem.quality.max_tilt)
    return [f"target {grid.ids[k]} lies on a {slope[k]:.1f} deg mold slope, beyond the "
            f"{limit:.1f} deg tilt limit (iteration 0)"
            for k in np.flatnonzero(slope > limit + 1e-9)]


def locking_failures(problem: Problem, targets: TargetSet) -> list[str]:
    """Draped shear beyond the ply's locking angle: the fabric would wrinkle (Sec. 2)."""
    lock = problem.ply.material.locking_angle
    shear = targets.max_net_shear
    if shear > lock:
        return [f"the draped net shears by {math.degrees(shear):.1f} deg, beyond the locking "
                f"angle of {math.degrees(lock):.1f} deg (iteration 0)"]
    return []


def precheck(problem: Problem, targets: TargetSet) -> list[str]:
    """All criteria that fail before the drape starts, one line each."""
    return tilt_failures(problem, targets) + locking_failures(problem, targets)
