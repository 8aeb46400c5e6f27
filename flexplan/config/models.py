"""Pydantic models of the input files. Every field names its unit.

Conventions: lengths in metres, forces in newtons, angles in degrees where the field name
ends in ``_deg``. Gripper ids are ``g<i>_<j>`` with the paper's indices from 1.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from flexplan.geometry.polynomial import parse_monomial

GRIPPER_ID = re.compile(r"^g(\d+)_(\d+)$")
MAX_GRIPPERS_PER_SIDE = 20  # a 20 x 20 grid is far beyond any FlexDraper-style tool

Length = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
Point3 = Annotated[list[Annotated[float, Field(allow_inf_nan=False)]],
                   Field(min_length=3, max_length=3)]
Point2 = Annotated[list[Annotated[float, Field(allow_inf_nan=False)]],
                   Field(min_length=2, max_length=2)]
Vec3Pos = Annotated[list[Annotated[float, Field(gt=0.0, allow_inf_nan=False)]],
                    Field(min_length=3, max_length=3)]


class Strict(BaseModel):
    """Base: unknown keys are errors, NaN and inf are rejected."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


def _check_gripper_id(gid: str) -> str:
    if not GRIPPER_ID.match(gid):
        raise ValueError(f"gripper id {gid!r} is not of the form g<i>_<j>, e.g. g1_1")
    return gid


# --------------------------------------------------------------------------- mold file


class Domain(Strict):
    """Rectangular domain of the height field [m]; omit ``y`` for a 2D mold z(x)."""

    x: Point2 = Field(description="x range [x_min, x_max] [m]")
    y: Point2 | None = Field(None, description="y range [y_min, y_max] [m]; omit for z(x)")

    @field_validator("x", "y")
    @classmethod
    def _increasing(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"range must be increasing, got [{v[0]}, {v[1]}]")
        return v


class PolynomialSurfaceModel(Strict):
    """z = sum of coefficient * monomial [m]; monomials written "1", "x", "x^2*y", ..."""

    kind: Literal["polynomial"] = Field(description="surface kind")
    terms: dict[str, Annotated[float, Field(allow_inf_nan=False)]] = Field(
        min_length=1,
        description="monomial -> coefficient [m^(1-degree)], e.g. {'1': 0.0815, 'x^2*y': 8.889}",
    )
    domain: Domain = Field(description="where the polynomial describes the mold [m]")

    @field_validator("terms")
    @classmethod
    def _parse_terms(cls, v: dict[str, float]) -> dict[str, float]:
        for key in v:
            parse_monomial(key)
        return v

    @model_validator(mode="after")
    def _2d_has_no_y(self) -> PolynomialSurfaceModel:
        if self.domain.y is None:
            for key in self.terms:
                if parse_monomial(key)[1] > 0:
                    raise ValueError(f"term {key!r} contains y but the domain has no y range "
                                     "(a 2D mold is z(x))")
        return self

    def exponents(self) -> dict[tuple[int, int], float]:
        """Terms as ``{(p, q): coefficient}``."""
        out: dict[tuple[int, int], float] = {}
        for key, c in self.terms.items():
            pq = parse_monomial(key)
            out[pq] = out.get(pq, 0.0) + c
        return out


class MoldFile(Strict):
    """A mold: its name, a description, and its surface."""

    name: str = Field(min_length=1, description="short name of the mold")
    description: str = Field("", description="free text")
    surface: PolynomialSurfaceModel = Field(description="the mold surface z(x) or z(x, y) [m]")


# --------------------------------------------------------------------------- ply file


class Dimensions(Strict):
    """Size of the rectangular ply and where its corner lies relative to gripper (1,1)."""

    size_x: Length = Field(description="ply length along its x fibre [m]")
    size_y: float = Field(ge=0.0, allow_inf_nan=False,
                          description="ply width along its y fibre [m]; 0 for a 2D strip")
    corner: Point2 | None = Field(
        None, description="fabric coordinates [u, v] of the ply corner (min u, min v) relative "
        "to gripper (1,1) [m]; default: the gripper grid centred on the ply")


class MaterialModel(Strict):
    """Cable-model material (paper Sec. 3.4)."""

    EI: Length = Field(description="flexural rigidity of a cable [N m^2] (paper 3D: 9e-5)")
    mg: Length = Field(description="weight per unit length of a cable [N/m] (paper 3D: 12.26)")
    thickness: Length = Field(3e-4, description="ply thickness [m]")
    areal_density: Length = Field(0.314, description="areal mass density [kg/m^2]")
    locking_angle_deg: float = Field(45.0, gt=0.0, lt=90.0,
                                     description="shear locking angle [deg]")


class GrippersModel(Strict):
    """The rectangular gripper grid."""

    nx: int = Field(ge=2, le=MAX_GRIPPERS_PER_SIDE, description="grippers along x [-]")
    ny: int = Field(ge=1, le=MAX_GRIPPERS_PER_SIDE, description="grippers along y [-]; 1: 2D")
    pitch_x: Length = Field(description="fabric length between x-neighbours [m]")
    pitch_y: Length | None = Field(None, description="fabric length between y-neighbours [m]; "
                                   "default pitch_x")
    diameter: Length = Field(0.040, description="suction cup diameter [m]")
    max_tilt_deg: float = Field(40.0, gt=0.0, le=90.0,
                                description="largest tilt the bellow allows [deg]")


class StartModel(Strict):
    """Start configuration: the ply hanging from a level grid above the mold."""

    spacing: Length | Point2 | None = Field(
        None, description="plan-view grid spacing [m] (one value or [x, y]); "
        "default: 148/150 of each pitch, as in the paper's Sec. 5.2")
    anchor: str = Field("seed", description="gripper placed straight above its target: "
                        "a gripper id, or 'seed' for the seed gripper (2D: g1_1)")
    height: float | None = Field(None, gt=0.0, allow_inf_nan=False,
                                 description="anchor height above its target [m] "
                                 "(default 0.05, the paper's 50 mm)")
    z: float | None = Field(None, allow_inf_nan=False,
                            description="absolute height of the level grid [m]; "
                            "instead of height")
    positions: dict[str, Point3] | None = Field(
        None, description="explicit start positions {id: [x, y, z]} [m] for every gripper")

    @field_validator("anchor")
    @classmethod
    def _anchor(cls, v: str) -> str:
        return v if v == "seed" else _check_gripper_id(v)

    @field_validator("positions")
    @classmethod
    def _ids(cls, v: dict[str, list[float]] | None) -> dict[str, list[float]] | None:
        for k in v or {}:
            _check_gripper_id(k)
        return v

    @model_validator(mode="after")
    def _height_or_z(self) -> StartModel:
        if self.height is not None and self.z is not None:
            raise ValueError("give either height or z, not both")
        return self


class TargetsModel(Strict):
    """How the gripper target points are found."""

    method: Literal["kinematic", "explicit"] = Field(
        "kinematic", description="'kinematic' (fishnet mapping, paper Sec. 2.2) or 'explicit'")
    origin: Literal["centre"] | Point2 = Field(
        "centre", description="ply point put on the mold: 'centre' or fabric [u, v] from "
        "gripper (1,1) [m]")
    at: Point2 | None = Field(None, description="plan-view [x, y] where the origin lands [m] "
                              "(2D: [x, 0])")
    drape_angle_deg: float = Field(0.0, ge=-180.0, le=180.0, allow_inf_nan=False,
                                   description="plan-view direction of the x fibre [deg]")
    step: float = Field(0.005, gt=0.0, le=0.05, allow_inf_nan=False,
                        description="fishnet step, finer than the gripper pitch [m]")
    generators: Literal["geodesic", "shear-min"] = Field(
        "geodesic", description="generator construction; 'geodesic' reproduces Table A.1")
    points: dict[str, Point3] | None = Field(
        None, description="explicit target points {id: [x, y, z]} [m] (method 'explicit')")

    @field_validator("points")
    @classmethod
    def _ids(cls, v: dict[str, list[float]] | None) -> dict[str, list[float]] | None:
        for k in v or {}:
            _check_gripper_id(k)
        return v

    @model_validator(mode="after")
    def _complete(self) -> TargetsModel:
        if self.method == "explicit" and not self.points:
            raise ValueError("method 'explicit' needs points")
        if self.method == "kinematic" and self.at is None:
            raise ValueError("method 'kinematic' needs 'at', the mold point of the origin")
        return self


class OptimizationModel(Strict):
    """Optimizer settings (paper Tables 2-4); omitted fields come from the preset."""

    preset: Literal["paper-2d", "paper-3d"] | None = Field(
        None, description="'paper-2d' (Table 3) or 'paper-3d' (Table 4); default by problem")
    con_tol: Length | None = Field(None, description="ConTol, ply contact tolerance [m]")
    grp_tol: Length | None = Field(None, description="GrpTol, gripper contact tolerance [m]")
    c_sat_mold: Length | None = Field(None, description="c_sat,mold [m]")
    c_max_seg: float | None = Field(None, gt=0.0, le=1.0, description="c_max,seg [-]")
    gamma_deg: float | None = Field(None, gt=0.0, lt=90.0, description="gamma [deg]")
    L_tol: Length | None = Field(None, description="L_tol [m]")
    move_limit: Length | None = Field(None, description="Delta G, move limit [m]")
    c_dist_mold: float | None = Field(None, gt=0.0, le=10.0, description="c_dist,mold [-]")
    c_min_seg: float | None = Field(None, gt=0.0, le=1.0, description="c_min,seg [-]")
    c_min_front: float | None = Field(None, gt=0.0, le=1.0, description="c_min,seg of the "
                                      "spans from a contact front to a gripper [-]")
    beta_deg: float | None = Field(None, gt=0.0, lt=180.0, description="beta, cone [deg]")
    c_diag_sag: float | None = Field(None, ge=0.0, description="c_diag,sag [m]")
    w_penetration: float | None = Field(None, ge=0.0, description="weight of Phi [1/m]")
    w_alignment: float | None = Field(None, ge=0.0, description="alignment weight [1/m]")
    w_shear: float | None = Field(None, ge=0.0, description="shear penalty weight [1/rad]")
    w_diag_sag: float | None = Field(None, ge=0.0, description="diagonal-sag weight [1/m]")
    w_target: float | None = Field(None, ge=0.0, description="gripper-target distance weight "
                                   "in the drape phase [1/m]")
    keep_height_near_target: bool | None = Field(
        None, description="keep constraint (a) within L_tol of the target (default true)")
    w_target_near: float | None = Field(None, ge=0.0, description="gripper-target distance "
                                        "weight within L_tol of the target [1/m]")
    w_clearance: float | None = Field(None, ge=0.0, description="ply clearance penalty "
                                      "weight [1/m]")
    c_sat_front: Length | None = Field(None, description="saturation of the clearance "
                                       "rule on edge spans from a contact front to a "
                                       "gripper [m]; c_sat_mold: as on the other spans")
    land_on_fabric: bool | None = Field(
        None, description="3D: a gripper the contact has reached lands where its fabric "
        "reaches, not on its target (default false)")
    stay_near_target: bool | None = Field(
        None, description="a gripper within L_tol of its target stays within L_tol "
        "(default true)")
    step_method: Literal["slsqp", "linearized", "auto"] | None = Field(
        None, description="how an iteration finds its step: SLSQP on the ply model, a "
        "trust region on the model linearized from its gradient's batch (fewer "
        "evaluations, less robust on 3x2 grids) or auto (the default: linearized, again "
        "from smaller trust regions (twice) while that plan is not ok, then SLSQP)")
    linear_rounds: int | None = Field(
        None, ge=1, le=100, description="trust-region rounds (trial points) at most in "
        "one linearized step (default 8; 12 suits the dome 3x3 kit better) [-]")
    elastic_steps: bool | None = Field(
        None, description="an infeasible iteration breaks no constraint its start met "
        "(default true)")
    c_land: float | None = Field(
        None, ge=0.0, le=10.0, description="3D landing guard: a free gripper farther than "
        "land_radius from its target stays c_land times that excess above the mold [-]; "
        "0: off")
    land_radius: float | None = Field(
        None, ge=0.0, le=0.1, description="plan-view distance from its target within "
        "which the landing guard lets a gripper come down [m]")
    landing_slack_shift: float | None = Field(
        None, ge=0.0, le=0.1, description="3D: how far from its target (plan view) a "
        "gripper may land so that its whole edges to placed grippers have as much fabric "
        "as the mold section under them (no taut bridge) [m]; 0: off")
    crossover_patch_radius: float | None = Field(
        None, ge=0.0, le=1.0, description="contact on a diagonal this close (fabric) to a "
        "crossover laid by the other diagonal is one segment with it [m]; 0: off")
    approach_radius: float | None = Field(
        None, ge=0.0, le=1.0, description="final approach radius: a gripper this close to "
        "its target goes down the mold normal onto it [m]; 0: off")
    approach_leads: bool | None = Field(
        None, description="a final-approach move is shortened only against spans to "
        "grippers that cannot follow; free neighbours follow it through constraint (c) "
        "(default true)")
    seed_descent: bool | None = Field(
        None, description="3D: the seed gripper descends straight onto its target (the "
        "last approach_radius down the mold normal), and the drape phase starts when it is "
        "placed (default true)")
    seed_patch_radius: float | None = Field(
        None, ge=0.0, le=1.0, description="3D: contact on the seed gripper's cables this "
        "close to the seed point (plan view) is one segment with the seed [m]; 0: off")
    w_front_alignment: float | None = Field(
        None, ge=0.0, description="3D drape phase: weight of each free gripper's plan-view "
        "distance to the line from the contact front on its edge cables to its target [1/m]")
    land_when_reached: bool | None = Field(
        None, description="3D: a gripper the contact has reached (its own ply point laid) "
        "lands without constraint (a)'s floor, and contact around it is one segment with it "
        "(default true)")
    linear_step: Length | None = Field(None, description="step of the linear strategy [m]")
    max_iterations: int | None = Field(None, ge=1, le=100000, description="iteration budget [-]")
    max_wall_time: float | None = Field(None, gt=0.0, description="wall-clock budget [s]")
    max_backtracks: int | None = Field(None, ge=0, le=100, description="recoveries allowed [-]")
    backtrack_steps: int | None = Field(None, ge=1, le=50,
                                        description="iterations stepped back [-]")

    @model_validator(mode="after")
    def _segments(self) -> OptimizationModel:
        if (self.c_min_seg is not None and self.c_max_seg is not None
                and self.c_min_seg > self.c_max_seg):
            raise ValueError("c_min_seg must not exceed c_max_seg")
        if (self.c_min_front is not None and self.c_max_seg is not None
                and self.c_min_front > self.c_max_seg):
            raise ValueError("c_min_front must not exceed c_max_seg")
        return self

    def overrides(self) -> dict[str, float]:
        """Set fields in core names and units (degrees -> radians)."""
        out: dict[str, float] = {}
        for name, value in self.model_dump(exclude={"preset"}, exclude_none=True).items():
            if name.endswith("_deg"):
                out[name[:-4]] = math.radians(value)
            else:
                out[name] = value
        return out


class QualityModel(Strict):
    """Thresholds a plan must meet to be 'ok'."""

    max_target_error: Length | None = Field(None, description="gripper-target error [m]")
    max_contact_segments: int | None = Field(None, ge=1, description="contact segments [-]")
    max_bridging_gap: Length | None = Field(None, description="final ply-mold gap [m]")
    max_penetration: Length | None = Field(None, description="ply below the mold [m]")
    max_tilt_deg: float | None = Field(None, gt=0.0, le=90.0, description="gripper tilt [deg]")

    def overrides(self) -> dict[str, float]:
        """Set fields in core names and units."""
        out: dict[str, float] = {}
        for name, value in self.model_dump(exclude_none=True).items():
            out[name[:-4] if name.endswith("_deg") else name] = (
                math.radians(value) if name.endswith("_deg") else value)
        return out


class MotionModel(Strict):
    """Motion limits per axis and the controller rate."""

    v_max: Vec3Pos | None = Field(None, description="max velocity [x, y, z] [m/s]")
    a_max: Vec3Pos | None = Field(None, description="max acceleration [x, y, z] [m/s^2]")
    j_max: Vec3Pos | None = Field(None, description="max jerk [x, y, z] [m/s^3]")
    rate_hz: float | None = Field(None, gt=0.0, le=10000.0, description="controller rate [Hz]")
    mode: Literal["straight", "blended"] | None = Field(
        None, description="'straight' (rest at each waypoint) or 'blended'")
    deviation_tol: Length | None = Field(None, description="blended: max path deviation [m]")
    approach_height: float | None = Field(None, ge=0.0, description="approach move [m]")
    retract_height: float | None = Field(None, ge=0.0, description="retract move [m]")


class PlyFile(Strict):
    """A ply: dimensions, material, grippers, start, targets, optimizer and motion settings."""

    name: str = Field(min_length=1, description="short name of the ply")
    description: str = Field("", description="free text")
    dimensions: Dimensions
    material: MaterialModel
    grippers: GrippersModel
    start: StartModel = Field(default_factory=StartModel)
    seed: str = Field("auto", description="seed gripper id, or 'auto' (paper Sec. 4.1)")
    targets: TargetsModel
    optimization: OptimizationModel = Field(default_factory=OptimizationModel)
    quality: QualityModel = Field(default_factory=QualityModel)
    motion: MotionModel = Field(default_factory=MotionModel)

    @field_validator("seed")
    @classmethod
    def _seed(cls, v: str) -> str:
        return v if v == "auto" else _check_gripper_id(v)


class SettingsFile(Strict):
    """A settings file (``--settings``): overrides the ply file's sections."""

    optimization: OptimizationModel | None = None
    quality: QualityModel | None = None
    motion: MotionModel | None = None
