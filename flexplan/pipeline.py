"""The whole job of ``flexplan plan``: targets, drape, time parametrization, export.

``run_plan`` is the library function behind the command; it returns a summary and
writes the output folder atomically (DESIGN.md §8):

- ``targets.json``, ``plan.json`` always (an infeasible drape too: exit code 3);
- ``setpoints/<id>.csv`` and ``setpoints.json`` only for a feasible drape whose streams
  passed the independent verification.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexplan import __version__
from flexplan.cable import beam
from flexplan.cable.ply_model import PlyModel
from flexplan.constants import STRAIGHT_PATH_TOL
from flexplan.drape.incremental import Progress, plan_drape
from flexplan.drape.plan import DrapePlan
from flexplan.drape.settings import settings_dict
from flexplan.export import atomic_directory, dumps, targets_document, write_text
from flexplan.problem import Problem
from flexplan.simulate import state_to_json
from flexplan.targets import TargetSet, compute_targets

#: Columns of every setpoint CSV (SI: s, m, m/s, m/s^2). Part of the controller contract.
SETPOINT_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az")
#: Decimal places written for positions, velocities and accelerations: 1e-12 m keeps
#: third differences at 1 kHz (j dt^3 ~ 2.5e-9 m for j = 2.5 m/s^3) meaningful.
CSV_DECIMALS = 12
#: Decimal places of the time column [s] (1 ns; periods are >= 0.1 ms).
CSV_TIME_DECIMALS = 9


@dataclass(frozen=True)
class PlanOutcome:
    """What ``run_plan`` did."""

    plan: DrapePlan
    targets: TargetSet
    summary: dict[str, Any]
    exit_code: int  #: 0 ok, 3 infeasible
    stream: Any = None  #: the verified setpoint stream (None when infeasible)
    timing: dict[str, float] = field(default_factory=dict)


def _xyz(p: np.ndarray) -> list[float]:
    return [float(v) for v in p]


def settings_document(problem: Problem, plan: DrapePlan) -> dict[str, Any]:
    """Resolved settings with units: lengths [m], angles [deg] (``*_deg``)."""
    def convert(d: dict[str, float], angles: set[str]) -> dict[str, Any]:
        return {(f"{k}_deg" if k in angles else k): (math.degrees(v) if k in angles else v)
                for k, v in d.items()}

    traj = problem.trajectory
    return {
        "optimization": convert(settings_dict(plan.settings), {"gamma", "beta"}),
        "optimization_initial": convert(settings_dict(problem.settings), {"gamma", "beta"}),
        "quality": convert(settings_dict(plan.thresholds), {"max_tilt"}),
        "motion": {**problem.limits.to_dict(), "mode": traj.mode,
                   "deviation_tol": traj.deviation_tol,
                   "approach_height": traj.approach_height,
                   "retract_height": traj.retract_height},
    }


def plan_document(problem: Problem, plan: DrapePlan, trajectory: dict[str, Any] | None,
                  timing: dict[str, float]) -> dict[str, Any]:
    """``plan.json`` (DESIGN.md §8)."""
    ids = plan.ids
    grid = problem.ply.grid
    model = PlyModel(problem.ply, problem.surface)
    final = plan.waypoints[-1].positions
    err = np.linalg.norm(final - plan.targets, axis=1)
    q = plan.quality
    return {
        "status": plan.status,
        "reason": plan.reason,
        "flexplan_version": __version__,
        "input_sha256": problem.input_sha256,
        "inputs": dict(problem.sources),
        "strategy": plan.strategy,
        "seed_gripper": ids[plan.seed] if plan.seed is not None else None,
        "seed_point": _xyz(plan.seed_point),
        "units": {"length": "m", "time": "s", "angle": "deg"},
        "grippers": [
            {"id": gid, "index": list(grid.index[k]), "start": _xyz(plan.start[k]),
             "target": _xyz(plan.targets[k]), "final": _xyz(final[k]),
             "target_error_m": float(err[k])}
            for k, gid in enumerate(ids)
        ],
        "waypoints": [
            {"k": w.k, "phase": w.phase,
             "positions": {gid: _xyz(w.positions[i]) for i, gid in enumerate(ids)},
             "placed": [ids[g] for g in w.placed], "contact_segments": w.contact_segments,
             "objective": w.objective, "fronts": w.fronts,
             "front_angle_sum_deg": math.degrees(w.front_angle_sum),
             "max_penetration_m": w.penetration, "max_tilt_deg": math.degrees(w.max_tilt),
             "contact_state": state_to_json(model, w.state)}
            for w in plan.waypoints
        ],
        "quality": {
            "max_target_error_m": q.max_target_error,
            "max_contact_segments": q.max_contact_segments,
            "max_bridging_gap_m": q.max_bridging_gap,
            "max_penetration_m": q.max_penetration,
            "max_tilt_deg": math.degrees(q.max_tilt),
            "iterations": q.iterations,
            "failures": list(q.failures),
        },
        "trajectory": trajectory,
        "diagnostics": {
            "cable_evaluations": plan.evaluations,
            # the same model to ~1e-13 either way, but another path for the optimizer
            "compiled_kernel": beam.USE_COMPILED,
            "iterations": [
                {"k": it.k, "phase": it.phase, "success": it.success, "message": it.message,
                 "nit": it.nit, "nfev": it.nfev, "objective": it.objective,
                 "violation": it.violation, "step_m": it.step}
                for it in plan.iterations
            ],
            "recovery_events": [
                {"k": e.k, "kind": e.kind, "detail": e.detail, "back_to": e.back_to,
                 "changes": e.changes} for e in plan.events
            ],
            "first_second_segment": plan.first_second_segment,
            # their wall times go to ``timing``: the rest is the same for the same inputs
            "earlier_attempts": [{k: v for k, v in a.items() if k != "wall_time_s"}
                                 for a in plan.earlier_attempts],
        },
        "settings": settings_document(problem, plan),
        "timing": timing,
    }


def setpoint_csv(stream: Any, g: int) -> str:
    """CSV text of gripper ``g`` of a stream: header ``t,x,y,z,vx,vy,vz,ax,ay,az``."""
    data = 0.0 + np.column_stack([stream.t, stream.position[:, g], stream.velocity[:, g],
                            stream.acceleration[:, g]])
    fmt = ",".join([f"%.{CSV_TIME_DECIMALS}f"] + [f"%.{CSV_DECIMALS}f"] * 9)
    lines = [",".join(SETPOINT_COLUMNS)]
    lines += [fmt % tuple(row) for row in data.tolist()]  # one format per row
    return "\n".join(lines) + "\n"


def setpoints_document(stream: Any, ids: list[str]) -> dict[str, Any]:
    """``setpoints.json``: the same streams in one document."""
    return {
        "rate_hz": stream.limits.rate_hz,
        "duration_s": float(stream.duration),
        "columns": list(SETPOINT_COLUMNS),
        "t": [round(float(v), CSV_TIME_DECIMALS) for v in stream.t],
        "grippers": {
            gid: np.round(np.column_stack([stream.position[:, k], stream.velocity[:, k],
                                           stream.acceleration[:, k]]), CSV_DECIMALS)
            for k, gid in enumerate(ids)
        },
    }


def time_parametrize(problem: Problem, plan: DrapePlan) -> tuple[Any, dict[str, Any]]:
    """Synchronized jerk-limited streams of a plan, verified independently."""
    from flexplan.timing import (
        duration_lower_bound,
        parametrize,
        polyline_traversal_time,
        verify_stream,
    )

    traj = problem.trajectory
    wps = plan.path()
    blended = traj.mode == "blended"
    stream = parametrize(wps, problem.limits, mode=traj.mode, deviation_tol=traj.deviation_tol,
                         approach=traj.approach_height or None,
                         retract=traj.retract_height or None, surface=problem.surface)
    tol = traj.deviation_tol if blended else STRAIGHT_PATH_TOL
    report = verify_stream(stream, wps, problem.limits, surface=problem.surface,
                           deviation_tol=tol)
    report.raise_if_failed()
    bound = duration_lower_bound(wps, problem.limits, tol=traj.deviation_tol if blended else 0.0)
    drape = float(stream.drape_duration)
    doc = {
        "duration_s": float(stream.duration),
        "drape_duration_s": drape,
        "rate_hz": problem.limits.rate_hz,
        "mode": stream.mode,
        "limits": {k: v for k, v in problem.limits.to_dict().items() if k != "rate_hz"},
        "waypoint_times_s": [float(t) for t in stream.waypoint_times],
        "samples": len(stream.t),
        "duration_lower_bound_s": float(bound),
        "duration_ratio": drape / bound if bound > 0 else None,
        # issue 5's reference: the time-optimal v/a-limited exact traversal of the polyline
        "polyline_traversal_s": polyline_traversal_time(wps, problem.limits),
        # how closely the stream keeps to the waypoints the ply model was checked at
        "deviation_tol_m": float(tol),
        "simplification_tol_m": float(stream.simplify_tol),
        "path_waypoints": [int(k) for k in np.flatnonzero(stream.path_waypoints)],
        "exact_waypoints": list(report.exact_waypoints),
        "waypoint_deviation_m": [float(d) for d in report.waypoint_deviation],
        "max_path_deviation_m": report.max_path_deviation,
    }
    return stream, doc


def run_plan(problem: Problem, outdir: str | Path, *, strategy: str = "optimized",
             progress: Progress | None = None, workers: int | None = None) -> PlanOutcome:
    """Plan, time-parametrize and export; the output folder appears whole or not at all.
    ``workers``: processes for ``step_method`` auto's plans (``plan_drape``)."""
    t0 = time.perf_counter()
    targets = compute_targets(problem)
    t1 = time.perf_counter()
    plan = plan_drape(problem, strategy=strategy, targets=targets, progress=progress,
                      workers=workers)
    t2 = time.perf_counter()
    stream, traj_doc = (None, None)
    if plan.ok:
        stream, traj_doc = time_parametrize(problem, plan)
    t3 = time.perf_counter()
    timing = {"targets_s": t1 - t0, "drape_s": t2 - t1, "trajectory_s": t3 - t2}
    if plan.earlier_attempts:  # in drape_s; beside the others' time when side by side
        timing["earlier_attempts_s"] = sum(a["wall_time_s"] for a in plan.earlier_attempts)
    with atomic_directory(Path(outdir)) as tmp:
        write_text(tmp / "targets.json", dumps(targets_document(problem, targets)))
        if stream is not None:
            for k, gid in enumerate(plan.ids):
                write_text(tmp / "setpoints" / f"{gid}.csv", setpoint_csv(stream, k))
            write_text(tmp / "setpoints.json", dumps(setpoints_document(stream, plan.ids),
                                                     indent=None))
        timing["export_s"] = time.perf_counter() - t3
        timing["total_s"] = time.perf_counter() - t0
        write_text(tmp / "plan.json", dumps(plan_document(problem, plan, traj_doc, timing)))
    summary = {
        "status": plan.status,
        "reason": plan.reason,
        "strategy": strategy,
        "output": str(outdir),
        "iterations": plan.quality.iterations,
        "max_target_error_mm": plan.quality.max_target_error * 1e3,
        "max_contact_segments": plan.quality.max_contact_segments,
        "max_bridging_gap_mm": plan.quality.max_bridging_gap * 1e3,
        "recovery_events": len(plan.events),
        "drape_duration_s": traj_doc["duration_s"] if traj_doc else None,
        "planning_time_s": time.perf_counter() - t0,
        "cable_evaluations": plan.evaluations,
        "step_method": plan.settings.step_method if plan.strategy == "optimized" else None,
        "earlier_attempts": len(plan.earlier_attempts),
    }
    return PlanOutcome(plan=plan, targets=targets, summary=summary,
                       exit_code=0 if plan.ok else 3, stream=stream, timing=timing)
