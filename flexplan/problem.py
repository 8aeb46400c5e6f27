"""A complete drape problem: mold surface, ply, start, targets and settings (core layer)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from flexplan.drape.settings import DrapeSettings, QualityThresholds
from flexplan.geometry.surface import Surface
from flexplan.ply import Ply

if TYPE_CHECKING:
    from flexplan.timing.limits import MotionLimits


@dataclass(frozen=True)
class StartSpec:
    """Start configuration: a level grid with one gripper (the anchor) above its target."""

    spacing: tuple[float, float]  #: plan-view grid spacing along x and y [m]
    anchor: str  #: gripper id straight above its target, or ``"seed"``
    height: float | None  #: anchor height above its target [m]
    z: float | None  #: absolute grid height [m] (instead of ``height``)
    positions: dict[str, tuple[float, float, float]] | None = None  #: explicit [m]


@dataclass(frozen=True)
class TargetSpec:
    """How targets are found: kinematic mapping (Sec. 2.2) or explicit points."""

    method: str  #: ``"kinematic"`` or ``"explicit"``
    origin_uv: tuple[float, float]  #: fabric point from gripper (1,1) put on the mold [m]
    at: tuple[float, float] | None  #: plan-view point where the origin lands [m]
    drape_angle: float  #: plan-view direction of the x fibre [rad]
    step: float  #: fishnet step [m]
    generators: str  #: ``"geodesic"`` or ``"shear-min"``
    points: dict[str, tuple[float, float, float]] | None = None  #: explicit targets [m]


@dataclass(frozen=True)
class TrajectorySettings:
    """How waypoints become setpoint streams."""

    mode: str = "straight"  #: ``"straight"`` or ``"blended"``
    deviation_tol: float = 2e-4  #: blended mode: max deviation from the polyline [m]
    approach_height: float = 0.0  #: vertical approach above the start [m]; 0 for none
    retract_height: float = 0.0  #: vertical retract after the end [m]; 0 for none


@dataclass(frozen=True)
class Problem:
    """Everything a plan needs, validated, in SI units."""

    mold_name: str
    surface: Surface
    ply: Ply
    start: StartSpec
    targets: TargetSpec
    seed: str  #: seed gripper id or ``"auto"``
    settings: DrapeSettings
    quality: QualityThresholds
    limits: MotionLimits
    trajectory: TrajectorySettings
    sources: dict[str, str] = field(default_factory=dict)  #: role -> file name
    input_sha256: str = ""  #: hash of the input files' bytes
