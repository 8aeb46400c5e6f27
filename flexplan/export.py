"""JSON documents of the controller contract (DESIGN.md §8) and atomic output folders."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from flexplan.problem import Problem
from flexplan.targets import TargetSet, cell_ids


def _clean(obj: Any) -> Any:
    """JSON-ready copy: numpy to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "biu" or (obj.dtype.kind == "f" and np.isfinite(obj).all()):
            return obj.tolist()  # Python bools, ints and floats already: nothing to clean
        return _clean(obj.tolist())
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def dumps(doc: Any, *, indent: int | None = 1) -> str:
    """Deterministic JSON text (sorted only where the caller sorted; no NaN)."""
    return json.dumps(_clean(doc), indent=indent, allow_nan=False) + "\n"


def targets_document(problem: Problem, targets: TargetSet, *, include_net: bool = True
                     ) -> dict[str, Any]:
    """``targets.json``: targets {id: [x, y, z]} [m], cell_shear_deg {cell: deg}, the net."""
    doc: dict[str, Any] = {
        "mold": problem.mold_name,
        "ply": problem.ply.name,
        "units": {"length": "m", "angle": "deg"},
        "targets": {gid: targets.points[k] for k, gid in enumerate(targets.ids)},
        "cell_shear_deg": {cid: math.degrees(a) for cid, a in
                           zip(cell_ids(problem), targets.cell_shear, strict=True)},
        "max_net_shear_deg": math.degrees(targets.max_net_shear),
        "locking_angle_deg": math.degrees(problem.ply.material.locking_angle),
        "method": problem.targets.method,
        "warnings": list(targets.warnings),
    }
    net = targets.net
    if net is not None and include_net:
        doc["net"] = {
            "step_m": problem.targets.step,
            "u": net.u, "v": net.v,
            "nodes": net.nodes,
            "shear_deg": np.degrees(net.shear),
        }
    return doc


@contextmanager
def atomic_directory(target: Path) -> Iterator[Path]:
    """Build an output folder in a sibling temporary folder and move it into place.

    On any exception (or interruption) the temporary folder is removed and ``target`` is
    left as it was, so no half-written output is ever seen at ``target``.
    """
    target = Path(target)
    parent = target.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".partial", dir=parent))
    try:
        yield tmp
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=parent))
            os.replace(target, old / "prev")
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_text(path: Path, text: str) -> None:
    """Write a text file (inside an atomic folder)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
