"""The result of planning a drape: waypoints, diagnostics, recovery events, quality."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flexplan.cable.contact import ContactState
from flexplan.drape.settings import DrapeSettings, QualityThresholds
from flexplan.geometry.surface import FloatArray


@dataclass(frozen=True)
class Waypoint:
    """Gripper positions after one iteration (k = 0: the start configuration)."""

    k: int
    phase: str  #: ``"start"``, ``"seed"`` (before seed contact), ``"drape"``, ``"linear"``
    positions: FloatArray  #: (N, 3) [m]
    placed: tuple[int, ...]  #: storage positions of placed grippers
    contact_segments: int
    objective: float
    fronts: int = 0  #: number of contact fronts
    front_angle_sum: float = 0.0  #: [rad]
    penetration: float = 0.0  #: max penetration of the ply [m]
    max_tilt: float = 0.0  #: [rad]
    state: ContactState = field(default_factory=ContactState)  #: contact after the iteration


@dataclass(frozen=True)
class IterationInfo:
    """What the optimizer did in one iteration."""

    k: int
    phase: str
    success: bool
    message: str
    nit: int
    nfev: int
    objective: float
    violation: float  #: largest constraint violation of the accepted step
    step: float  #: largest coordinate move [m]
    wall_time: float  #: [s]


@dataclass(frozen=True)
class RecoveryEvent:
    """A step back with adapted settings (beyond the paper, its Sec. 6)."""

    k: int  #: iteration where the trouble appeared
    kind: str  #: ``"second-contact-segment"``, ``"no-feasible-step"``, ``"stall"``
    detail: str
    back_to: int  #: iteration the drape resumed from
    changes: dict[str, float] = field(default_factory=dict)  #: settings changed (new values)


@dataclass(frozen=True)
class Quality:
    """Quality figures of a plan and whether each meets its threshold."""

    max_target_error: float  #: [m]
    max_contact_segments: int
    max_bridging_gap: float  #: [m]
    max_penetration: float  #: [m]
    max_tilt: float  #: [rad]
    iterations: int
    failures: tuple[str, ...] = ()  #: criteria missed, one line each

    @property
    def ok(self) -> bool:
        """True when every criterion is met."""
        return not self.failures


def assess(waypoints: list[Waypoint], targets: FloatArray, final_gap: float,
           all_placed: bool, thresholds: QualityThresholds) -> Quality:
    """Quality figures of a sequence of waypoints against ``thresholds``."""
    final = waypoints[-1].positions
    err = float(np.max(np.linalg.norm(final - targets, axis=1)))
    segs = max(w.contact_segments for w in waypoints)
    pen = max(w.penetration for w in waypoints)
    tilt = max(w.max_tilt for w in waypoints)
    fails: list[str] = []
    if not all_placed:
        n = len(final) - len(waypoints[-1].placed)
        fails.append(f"{n} gripper(s) never reached the mold")
    if err > thresholds.max_target_error:
        fails.append(f"max target error {err * 1e3:.2f} mm > "
                     f"{thresholds.max_target_error * 1e3:.2f} mm")
    if segs > thresholds.max_contact_segments:
        k = next(w.k for w in waypoints if w.contact_segments == segs)
        fails.append(f"{segs} contact segments at iteration {k} > "
                     f"{thresholds.max_contact_segments}")
    if final_gap > thresholds.max_bridging_gap:
        fails.append(f"bridging gap {final_gap * 1e3:.2f} mm > "
                     f"{thresholds.max_bridging_gap * 1e3:.2f} mm")
    if pen > thresholds.max_penetration:
        fails.append(f"penetration {pen * 1e3:.2f} mm > {thresholds.max_penetration * 1e3:.2f} mm")
    if tilt > thresholds.max_tilt + 1e-9:
        fails.append(f"gripper tilt {np.degrees(tilt):.1f} deg > "
                     f"{np.degrees(thresholds.max_tilt):.1f} deg")
    return Quality(max_target_error=err, max_contact_segments=segs, max_bridging_gap=final_gap,
                   max_penetration=pen, max_tilt=tilt, iterations=len(waypoints) - 1,
                   failures=tuple(fails))


@dataclass(frozen=True)
class DrapePlan:
    """A planned drape."""

    status: str  #: ``"ok"`` or ``"infeasible"``
    reason: str  #: why it is infeasible ("" when ok)
    strategy: str  #: ``"optimized"`` or ``"linear"``
    ids: list[str]
    start: FloatArray  #: (N, 3) [m]
    targets: FloatArray  #: (N, 3) [m]
    seed: int | None  #: seed gripper (3D), None in 2D (the seed is a mold point)
    seed_point: FloatArray  #: (3,) the seed point on the mold [m]
    waypoints: list[Waypoint]
    iterations: list[IterationInfo]
    events: list[RecoveryEvent]
    quality: Quality
    settings: DrapeSettings
    thresholds: QualityThresholds
    final_state: ContactState
    evaluations: int  #: cable-model evaluations
    wall_time: float  #: [s]
    first_second_segment: dict | None = None  #: where/when a 2nd segment first appeared
    #: plans tried before this one (``step_method`` "auto"): per attempt its step method,
    #: status, reason, iterations, cable evaluations and wall time [s]
    earlier_attempts: tuple[dict, ...] = ()

    @property
    def ok(self) -> bool:
        """True when the plan meets every quality criterion."""
        return self.status == "ok"

    def path(self) -> FloatArray:
        """All waypoint positions ``(K, N, 3)`` [m]."""
        return np.stack([w.positions for w in self.waypoints])
