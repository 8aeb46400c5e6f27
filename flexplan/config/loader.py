"""Read YAML input files into validated models and build the core ``Problem``.

Every failure is an ``InputError`` whose message is one line naming the file and the
field, e.g. ``plies/ex1.yaml: material.EI: must be greater than 0``.
"""

from __future__ import annotations

import hashlib
import math
import re
import sys
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml
from pydantic import BaseModel, ValidationError

from flexplan.config.models import GRIPPER_ID, MoldFile, PlyFile, SettingsFile
from flexplan.drape.settings import PRESETS, DrapeSettings, QualityThresholds
from flexplan.errors import InputError
from flexplan.geometry.polynomial import PolynomialSurface
from flexplan.geometry.surface import Surface
from flexplan.ply import GripperGrid, Material, Ply
from flexplan.problem import Problem, StartSpec, TargetSpec, TrajectorySettings

M = TypeVar("M", bound=BaseModel)

#: Paper Sec. 5.2: a 150 mm pitch hangs from a 148 mm start spacing.
DEFAULT_START_RATIO = 148.0 / 150.0
#: Paper Sec. 5.3/5.4: the seed gripper starts 50 mm above its target.
DEFAULT_START_HEIGHT = 0.050
#: Largest fishnet built for kinematic targets: a 5 x 5 m ply at the default 5 mm step,
#: about 8 s and 300 MB; the paper's plies need 10^4 nodes.
MAX_NET_NODES = 1_000_000
#: Largest |z| a mold may reach over its domain [m]: molds are at most a few metres tall,
#: so beyond this a coefficient or the domain is wrong (and squares would overflow).
MAX_MOLD_HEIGHT = 100.0
#: Samples per axis of the domain grid on which the mold's heights are checked [-].
HEIGHT_CHECK_SAMPLES = 21


def read_bytes(path: str | Path) -> tuple[str, bytes]:
    """Name and raw bytes of an input file; ``-`` reads standard input."""
    name = str(path)
    if name == "-":
        return "<stdin>", sys.stdin.buffer.read()
    p = Path(path)
    if p.is_dir():
        raise InputError("is a directory, not a file", file=name)
    try:
        return name, p.read_bytes()
    except FileNotFoundError:
        raise InputError("file not found", file=name) from None
    except PermissionError:
        raise InputError("cannot be read (permission denied)", file=name) from None
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror or exc})", file=name) from None


def check_one_stdin(**paths: str | Path | None) -> None:
    """Standard input (``-``) can feed one input only; the second read would be empty."""
    users = [role for role, p in paths.items() if p is not None and str(p) == "-"]
    if len(users) > 1:
        raise InputError(f"'-' (standard input) is given for {' and '.join(users)}; it can "
                         "feed only one of them", file="<stdin>")


def parse_yaml(name: str, data: bytes) -> dict[str, Any]:
    """Parse YAML bytes into a mapping, with one-line errors naming ``name``."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("is not UTF-8 text", file=name) from None
    if not text.strip():
        raise InputError("file is empty", file=name)
    try:
        doc = yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise InputError(f"YAML syntax error{where}: {exc.problem}", file=name) from None
    except yaml.YAMLError as exc:
        raise InputError(f"YAML error: {exc}".splitlines()[0], file=name) from None
    except RecursionError:
        raise InputError("YAML nested too deeply", file=name) from None
    if doc is None:
        raise InputError("file has no content (only comments or blank lines)", file=name)
    if not isinstance(doc, dict):
        raise InputError(f"top level must be a mapping, got {type(doc).__name__}", file=name)
    return doc


def read_yaml(path: str | Path) -> tuple[str, bytes, dict[str, Any]]:
    """Name, raw bytes and parsed mapping of a YAML input file."""
    name, data = read_bytes(path)
    return name, data, parse_yaml(name, data)


#: Names pydantic gives the members of a union in an error's location (``constrained-float``,
#: ``list[constrained-float]``, ``literal['centre']``, ...): not fields, left out of paths.
_UNION_TAG = re.compile(r"(constrained-)?(float|int|str|bool)|constrained-[\w-]+|"
                        r"(list|dict|literal|nullable|union|tagged-union|function-[\w-]+)\[.*\]")


def _field_path(loc: tuple[Any, ...]) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif _UNION_TAG.fullmatch(str(item)):
            continue
        else:
            parts.append(("." if parts else "") + str(item))
    return "".join(parts) or "(top level)"


def validate(model: type[M], doc: dict[str, Any], name: str) -> M:
    """Validate ``doc`` against ``model``; the first error becomes a one-line ``InputError``."""
    try:
        return model.model_validate(doc)
    except ValidationError as exc:
        err = exc.errors()[0]
        msg = str(err["msg"]).removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        elif err["type"] == "missing":
            msg = "required field is missing"
        more = len(exc.errors()) - 1
        suffix = f" (and {more} more error{'s' if more > 1 else ''})" if more else ""
        raise InputError(msg.splitlines()[0] + suffix, file=name,
                         field=_field_path(tuple(err["loc"]))) from None


# --------------------------------------------------------------------------- builders


def build_surface(mold: MoldFile) -> Surface:
    """The core surface of a validated mold file."""
    s = mold.surface
    y = tuple(s.domain.y) if s.domain.y is not None else None
    return PolynomialSurface(s.exponents(), tuple(s.domain.x), y)  # type: ignore[arg-type]


def _ply_from_model(m: PlyFile, name: str) -> Ply:
    g = m.grippers
    pitch_y = g.pitch_y if g.pitch_y is not None else g.pitch_x
    span_x, span_y = (g.nx - 1) * g.pitch_x, (g.ny - 1) * pitch_y
    d = m.dimensions
    if span_x > d.size_x * (1 + 1e-9):
        raise InputError(f"the gripper grid spans {span_x:g} m along x but the ply is only "
                         f"{d.size_x:g} m long", file=name, field="dimensions.size_x")
    if span_y > d.size_y * (1 + 1e-9):
        raise InputError(f"the gripper grid spans {span_y:g} m along y but the ply is only "
                         f"{d.size_y:g} m wide", file=name, field="dimensions.size_y")
    if g.ny == 1 and d.size_y != 0.0:
        raise InputError("a 2D strip (grippers.ny = 1) must have size_y 0", file=name,
                         field="dimensions.size_y")
    corner = (tuple(d.corner) if d.corner is not None else
              (-(d.size_x - span_x) / 2, -(d.size_y - span_y) / 2))
    if not (corner[0] <= 1e-12 and corner[0] + d.size_x >= span_x - 1e-12
            and corner[1] <= 1e-12 and corner[1] + d.size_y >= span_y - 1e-12):
        raise InputError("the ply does not cover every gripper", file=name,
                         field="dimensions.corner")
    mat = m.material
    return Ply(
        name=m.name, description=m.description, size_x=d.size_x, size_y=d.size_y,
        corner_uv=(float(corner[0]), float(corner[1])),
        material=Material(EI=mat.EI, mg=mat.mg, thickness=mat.thickness,
                          areal_density=mat.areal_density,
                          locking_angle=math.radians(mat.locking_angle_deg)),
        grid=GripperGrid(nx=g.nx, ny=g.ny, pitch_x=g.pitch_x, pitch_y=pitch_y,
                         diameter=g.diameter, max_tilt=math.radians(g.max_tilt_deg)),
    )


def _check_ids(ids: list[str], grid: GripperGrid, name: str, fld: str, complete: bool) -> None:
    for gid in ids:
        i, j = (int(v) for v in GRIPPER_ID.match(gid).groups())  # type: ignore[union-attr]
        if not (1 <= i <= grid.nx and 1 <= j <= grid.ny):
            raise InputError(f"gripper {gid} is not in the {grid.nx}x{grid.ny} grid", file=name,
                             field=fld)
    if complete:
        missing = [g for g in grid.ids if g not in ids]
        if missing:
            raise InputError(f"missing gripper{'s' if len(missing) > 1 else ''} "
                             f"{', '.join(missing)}", file=name, field=fld)


def _start_spec(m: PlyFile, ply: Ply, name: str) -> StartSpec:
    s = m.start
    grid = ply.grid
    if s.spacing is None:
        spacing = (grid.pitch_x * DEFAULT_START_RATIO, grid.pitch_y * DEFAULT_START_RATIO)
    elif isinstance(s.spacing, list):
        spacing = (float(s.spacing[0]), float(s.spacing[1]))
    else:
        spacing = (float(s.spacing), float(s.spacing))
    if s.anchor != "seed":
        _check_ids([s.anchor], grid, name, "start.anchor", complete=False)
    positions = None
    if s.positions is not None:
        _check_ids(list(s.positions), grid, name, "start.positions", complete=True)
        positions = {k: (v[0], v[1], v[2]) for k, v in s.positions.items()}
    height = s.height if (s.height is not None or s.z is not None) else DEFAULT_START_HEIGHT
    return StartSpec(spacing=spacing, anchor=s.anchor, height=height, z=s.z,
                     positions=positions)


def _check_net_size(ply: Ply, step: float, name: str) -> None:
    """Refuse a fishnet too large to build in reasonable time and memory."""
    nodes = (ply.size_x / step + 2) * (ply.size_y / step + 2 if not ply.is_2d else 1)
    if nodes > MAX_NET_NODES:
        raise InputError(f"the fishnet of a {ply.size_x:g} x {ply.size_y:g} m ply at this step "
                         f"would have {nodes:.3g} nodes, more than {MAX_NET_NODES:.0e}: use a "
                         "larger step (or check the ply's dimensions)", file=name,
                         field="targets.step")


def _target_spec(m: PlyFile, ply: Ply, name: str) -> TargetSpec:
    t = m.targets
    points = None
    if t.points is not None:
        _check_ids(list(t.points), ply.grid, name, "targets.points",
                   complete=t.method == "explicit")
        points = {k: (v[0], v[1], v[2]) for k, v in t.points.items()}
    if t.origin == "centre":
        origin = ply.centre_uv
    else:
        origin = (float(t.origin[0]), float(t.origin[1]))
        u0, u1, v0, v1 = ply.extent
        if not (u0 - 1e-12 <= origin[0] <= u1 + 1e-12 and v0 - 1e-12 <= origin[1] <= v1 + 1e-12):
            raise InputError(f"origin {list(origin)} m is not on the ply "
                             f"(u in [{u0:g}, {u1:g}], v in [{v0:g}, {v1:g}] m)", file=name,
                             field="targets.origin")
        # on the ply within round-off: clamp, so an origin on the ply's edge is accepted
        origin = (min(max(origin[0], u0), u1), min(max(origin[1], v0), v1))
    if t.method == "kinematic":
        _check_net_size(ply, t.step, name)
    at = (float(t.at[0]), float(t.at[1])) if t.at is not None else None
    return TargetSpec(method=t.method, origin_uv=origin, at=at,
                      drape_angle=math.radians(t.drape_angle_deg), step=t.step,
                      generators=t.generators, points=points)


def _settings(m: PlyFile, extra: SettingsFile | None, is_2d: bool) -> tuple[
        DrapeSettings, QualityThresholds, Any, TrajectorySettings]:
    opt = extra.optimization if extra and extra.optimization else None
    preset_name = (opt.preset if opt and opt.preset else m.optimization.preset) or (
        "paper-2d" if is_2d else "paper-3d")
    overrides = {**PRESETS[preset_name], **m.optimization.overrides(),
                 **(opt.overrides() if opt else {})}
    settings = DrapeSettings(**overrides)
    q_over = {**m.quality.overrides(),
              **(extra.quality.overrides() if extra and extra.quality else {})}
    q_over.setdefault("max_tilt", math.radians(m.grippers.max_tilt_deg))
    quality = QualityThresholds(**q_over)
    motion = m.motion.model_dump(exclude_none=True)
    if extra and extra.motion:
        motion.update(extra.motion.model_dump(exclude_none=True))
    traj_keys = {"mode", "deviation_tol", "approach_height", "retract_height"}
    traj = TrajectorySettings(**{k: v for k, v in motion.items() if k in traj_keys})
    lim = {k: v for k, v in motion.items() if k not in traj_keys}
    from flexplan.timing.limits import MotionLimits

    limits = MotionLimits(**lim) if lim else MotionLimits()
    return settings, quality, limits, traj


def load_mold(path: str | Path) -> tuple[str, bytes, MoldFile, Surface]:
    """Read and validate a mold file: name, bytes, model and core surface."""
    name, data, doc = read_yaml(path)
    model = validate(MoldFile, doc, name)
    try:
        surface = build_surface(model)
    except ValueError as exc:
        raise InputError(str(exc), file=name, field="surface") from None
    _check_heights(surface, name)
    return name, data, model, surface


def _check_heights(surface: Surface, name: str) -> None:
    """The mold stays finite and within ``MAX_MOLD_HEIGHT`` over a grid on its domain."""
    xs = np.linspace(*surface.x_range, HEIGHT_CHECK_SAMPLES)
    ys = (np.linspace(*surface.y_range, HEIGHT_CHECK_SAMPLES) if surface.dim == 3
          else np.zeros(1))
    xy = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    with np.errstate(all="ignore"):
        values = np.concatenate([surface.height(xy), surface.gradient(xy).ravel(),
                                 surface.hessian(xy).ravel()])
        z = np.abs(surface.height(xy))
    if not np.all(np.isfinite(values)) or np.max(z) > MAX_MOLD_HEIGHT:
        worst = float(np.nanmax(np.where(np.isfinite(z), z, np.inf)))
        raise InputError(f"the mold reaches |z| = {worst:.3g} m or a non-finite slope over "
                         f"its domain ({surface.domain_text()}); heights must stay within "
                         f"+-{MAX_MOLD_HEIGHT:g} m (a coefficient or the domain is off)",
                         file=name, field="surface.terms")


def load_ply(path: str | Path) -> tuple[str, bytes, PlyFile]:
    """Read and validate a ply file: name, bytes and model."""
    name, data, doc = read_yaml(path)
    return name, data, validate(PlyFile, doc, name)


def load_settings(path: str | Path) -> tuple[str, bytes, SettingsFile]:
    """Read and validate a settings file."""
    name, data, doc = read_yaml(path)
    return name, data, validate(SettingsFile, doc, name)


def load_problem(mold_path: str | Path, ply_path: str | Path,
                 settings_path: str | Path | None = None) -> Problem:
    """Read, validate and combine the input files into a ``Problem``."""
    check_one_stdin(mold=mold_path, ply=ply_path, settings=settings_path)
    mold_name, mold_bytes, mold, surface = load_mold(mold_path)
    ply_name, ply_bytes, plym = load_ply(ply_path)
    extra = None
    digest = hashlib.sha256()
    for blob in (mold_bytes, ply_bytes):
        digest.update(hashlib.sha256(blob).digest())
    sources = {"mold": mold_name, "ply": ply_name}
    if settings_path is not None:
        set_name, set_bytes, extra = load_settings(settings_path)
        digest.update(hashlib.sha256(set_bytes).digest())
        sources["settings"] = set_name
    ply = _ply_from_model(plym, ply_name)
    if ply.is_2d != (surface.dim == 2):
        kind = "2D strip (ny = 1)" if ply.is_2d else "3D grid"
        raise InputError(f"a {kind} needs a {'2D z(x)' if ply.is_2d else '3D z(x, y)'} mold, "
                         f"but {mold_name} is {surface.dim}D", file=ply_name, field="grippers.ny")
    if plym.seed != "auto":
        _check_ids([plym.seed], ply.grid, ply_name, "seed", complete=False)
    settings, quality, limits, traj = _settings(plym, extra, ply.is_2d)
    return Problem(
        mold_name=mold.name, surface=surface, ply=ply,
        start=_start_spec(plym, ply, ply_name), targets=_target_spec(plym, ply, ply_name),
        seed=plym.seed, settings=settings, quality=quality, limits=limits, trajectory=traj,
        sources=sources, input_sha256=digest.hexdigest(),
    )
