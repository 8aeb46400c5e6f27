"""An output folder of ``flexplan plan`` read back for figures and the report.

Reads ``plan.json``, ``targets.json`` and (for a feasible plan) ``setpoints/<id>.csv``;
re-loads the input files named in ``plan.json`` ``inputs`` when they can still be found,
so the ply can be re-simulated at a waypoint. Nothing here imports matplotlib.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexplan.errors import FlexplanError, InputError
from flexplan.problem import Problem

log = logging.getLogger(__name__)

#: Header of a setpoint CSV (the controller contract, DESIGN.md §8).
SETPOINT_HEADER = "t,x,y,z,vx,vy,vz,ax,ay,az"
#: Waypoints drawn by default in the drape sequence (paper Figs. 15, 17, 18 show 6).
DEFAULT_FRAMES = 6


@dataclass(frozen=True)
class Setpoints:
    """Sampled setpoint streams of every gripper (one time base)."""

    t: np.ndarray  #: (M,) [s]
    position: np.ndarray  #: (M, N, 3) [m]
    velocity: np.ndarray  #: (M, N, 3) [m/s]
    acceleration: np.ndarray  #: (M, N, 3) [m/s^2]


@dataclass(frozen=True)
class PlanFolder:
    """What a plan output folder holds, plus the problem when its inputs can be re-read."""

    path: Path
    plan: dict[str, Any]
    targets: dict[str, Any]
    setpoints: Setpoints | None = None
    problem: Problem | None = None
    notes: tuple[str, ...] = field(default=())  #: what could not be read, one line each
    input_paths: dict[str, Path] = field(default_factory=dict)  #: role -> input file found

    @property
    def ids(self) -> list[str]:
        """Gripper ids in storage order."""
        return [g["id"] for g in self.plan["grippers"]]

    @property
    def is_2d(self) -> bool:
        """True for a 2D strip (all coordinates in the plane y = 0)."""
        if self.problem is not None:
            return self.problem.surface.dim == 2
        return all(g["index"][1] == 1 for g in self.plan["grippers"]) and all(
            g["target"][1] == 0.0 for g in self.plan["grippers"])

    @property
    def waypoints(self) -> list[dict[str, Any]]:
        """The plan's waypoints, the start configuration first."""
        return self.plan["waypoints"]

    def positions(self) -> np.ndarray:
        """Gripper positions of every waypoint, ``(K, N, 3)`` [m]."""
        ids = self.ids
        return np.array([[w["positions"][g] for g in ids] for w in self.waypoints], dtype=float)

    def target_points(self) -> np.ndarray:
        """Gripper targets ``(N, 3)`` [m]."""
        return np.array([g["target"] for g in self.plan["grippers"]], dtype=float)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("not found (is this a 'flexplan plan' output folder?)",
                         file=str(path)) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read ({exc})".splitlines()[0], file=str(path)) from None
    if not isinstance(doc, dict):
        raise InputError("must be a JSON object", file=str(path))
    return doc


def _check_plan(doc: dict[str, Any], name: str) -> None:
    for key in ("status", "grippers", "waypoints", "quality"):
        if key not in doc:
            raise InputError("missing (not a flexplan plan.json)", file=name, field=key)
    if not doc["waypoints"]:
        raise InputError("has no waypoints", file=name, field="waypoints")


def read_setpoints(folder: Path, ids: list[str]) -> Setpoints | None:
    """Setpoint CSVs of ``ids`` from ``folder/setpoints``; None when there are none."""
    sp = folder / "setpoints"
    if not sp.is_dir():
        return None
    blocks = []
    for gid in ids:
        path = sp / f"{gid}.csv"
        try:
            with path.open(encoding="utf-8") as fh:
                header = fh.readline().strip()
                data = np.loadtxt(fh, delimiter=",", ndmin=2)
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read ({exc})".splitlines()[0], file=str(path)) from None
        if header != SETPOINT_HEADER or data.shape[1] != 10:
            raise InputError(f"header must be '{SETPOINT_HEADER}'", file=str(path))
        blocks.append(data)
    if len({b.shape[0] for b in blocks}) != 1:
        raise InputError("setpoint files differ in length (not one time base)", file=str(sp))
    stack = np.stack(blocks, axis=1)  # (M, N, 10)
    return Setpoints(t=stack[:, 0, 0], position=stack[:, :, 1:4],
                     velocity=stack[:, :, 4:7], acceleration=stack[:, :, 7:10])


def _candidates(name: str, folder: Path) -> list[Path]:
    p = Path(name)
    if p.is_absolute():
        return [p]
    # As given (relative to the cwd of the run), then beside the output folder.
    return [p, folder.resolve().parent / p]


def resolve_inputs(plan: dict[str, Any], folder: Path, overrides: dict[str, str] | None = None
                   ) -> tuple[dict[str, Path], str]:
    """Input files of a plan that can be found: ``({role: path}, why-not)``.

    ``overrides`` (role -> path, empty for none) replace the names in ``plan.json``.
    """
    inputs = dict(plan.get("inputs") or {})
    inputs.update({k: v for k, v in (overrides or {}).items() if v})
    paths: dict[str, Path] = {}
    for role in ("mold", "ply", "settings"):
        name = inputs.get(role)
        if name is None:
            continue
        if name == "-":
            return paths, f"the {role} was read from stdin; give --{role} to draw the ply"
        found = next((c for c in _candidates(name, folder) if c.is_file()), None)
        if found is None:
            return paths, f"{role} file {name} not found; give --{role} to draw the ply"
        paths[role] = found
    return paths, ""


def reload_problem(plan: dict[str, Any], folder: Path,
                   overrides: dict[str, str] | None = None) -> tuple[Problem | None, str]:
    """The problem of a plan from its input files, or None and a one-line reason."""
    from flexplan.config import load_problem

    paths, why = resolve_inputs(plan, folder, overrides)
    if why:
        return None, why
    if "mold" not in paths or "ply" not in paths:
        return None, "plan.json names no input files"
    try:
        problem = load_problem(paths["mold"], paths["ply"], paths.get("settings"))
    except FlexplanError as exc:
        return None, f"inputs cannot be re-read: {exc}"
    if plan.get("input_sha256") and problem.input_sha256 != plan["input_sha256"]:
        return problem, ("input files changed since planning (sha256 differs): the ply "
                         "shapes are re-simulated with the current files")
    return problem, ""


def load_folder(path: str | Path, *, mold: str | None = None, ply: str | None = None,
                settings: str | None = None) -> PlanFolder:
    """Read a plan output folder; input files from ``plan.json`` unless overridden."""
    folder = Path(path)
    if not folder.is_dir():
        raise InputError("not a folder (give the -o folder of 'flexplan plan')",
                         file=str(folder))
    plan = _read_json(folder / "plan.json")
    _check_plan(plan, str(folder / "plan.json"))
    tpath = folder / "targets.json"
    notes: list[str] = []
    targets = _read_json(tpath) if tpath.is_file() else {}
    if not targets:
        notes.append("targets.json missing: no target net figure")
    ids = [g["id"] for g in plan["grippers"]]
    setpoints = read_setpoints(folder, ids)
    if setpoints is None:
        notes.append("no setpoints (the plan is infeasible or was not time-parametrized): "
                     "no motion figures")
    overrides = {"mold": mold or "", "ply": ply or "", "settings": settings or ""}
    problem, why = reload_problem(plan, folder, overrides)
    if why:
        log.warning("%s", why)
        notes.append(why)
    return PlanFolder(path=folder, plan=plan, targets=targets, setpoints=setpoints,
                      problem=problem, notes=tuple(notes),
                      input_paths=resolve_inputs(plan, folder, overrides)[0])


def choose_frames(ks: int | Sequence[int], requested: list[int] | None = None,
                  frames: int = DEFAULT_FRAMES) -> list[int]:
    """Positions in the waypoint list to draw: those of the ``requested`` waypoint numbers
    (checked) or ``frames`` spread evenly.

    ``ks`` are the waypoints' numbers ``k`` as plan.json gives them (0 = start; a recovery
    event steps back and leaves a gap), or their count K when they are 0..K-1.
    The default always includes the first and the last waypoint.
    """
    ks = list(range(ks)) if isinstance(ks, int) else [int(k) for k in ks]
    count = len(ks)
    if requested:
        index = {k: i for i, k in enumerate(ks)}
        bad = [k for k in requested if k not in index]
        if bad:
            gaps = "" if ks == list(range(count)) else \
                ", with gaps where recovery events stepped back"
            raise InputError(f"{bad[0]} is not a waypoint ({ks[0]}..{ks[-1]}{gaps})",
                             field="--iterations")
        return sorted({index[k] for k in requested})
    return sorted({round(float(v)) for v in np.linspace(0, count - 1, min(frames, count))})


def parse_iterations(text: str | None) -> list[int] | None:
    """``"1,12,24"`` -> ``[1, 12, 24]``; None or empty -> None (the default frames)."""
    if text is None or not text.strip():
        return None
    try:
        return [int(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        raise InputError(f"must be comma-separated waypoint numbers, got {text!r}",
                         field="--iterations") from None
