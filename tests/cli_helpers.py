"""Shared helpers for tests that drive the CLI and read output folders."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from flexplan.cli import app
from flexplan.export import dumps, write_text
from flexplan.pipeline import setpoint_csv, setpoints_document
from flexplan.timing import parametrize
from flexplan.timing.limits import MotionLimits


def invoke(*args: str) -> tuple[int, str, str]:
    """Run ``flexplan ARGS`` in-process: exit code, stdout, stderr; no exception escapes."""
    result = CliRunner().invoke(app, list(args))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise AssertionError(f"exception escaped the CLI: {result.exception!r}")
    return result.exit_code, result.stdout, result.stderr


def add_setpoints(src: Path, dst: Path) -> Path:
    """Copy a plan folder and add setpoint streams of its waypoints (straight mode,
    default limits) the way the pipeline writes them, for plans that have none."""
    shutil.copytree(src, dst)
    plan = json.loads((dst / "plan.json").read_text())
    ids = [g["id"] for g in plan["grippers"]]
    W = np.array([[w["positions"][g] for g in ids] for w in plan["waypoints"]])
    limits = MotionLimits()
    stream = parametrize(W, limits, mode="straight")
    for k, gid in enumerate(ids):
        write_text(dst / "setpoints" / f"{gid}.csv", setpoint_csv(stream, k))
    write_text(dst / "setpoints.json", dumps(setpoints_document(stream, ids), indent=None))
    plan["trajectory"] = {
        "duration_s": float(stream.duration), "rate_hz": limits.rate_hz, "mode": stream.mode,
        "limits": {k: v for k, v in limits.to_dict().items() if k != "rate_hz"},
        "waypoint_times_s": [float(t) for t in stream.waypoint_times],
    }
    (dst / "plan.json").write_text(dumps(plan))
    return dst
