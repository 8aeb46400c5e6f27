"""Drape duration against its lower bound on the paper's kits (issue 5's quality figure).

For each kit: the waypoints of the straight-line drape (paper Secs. 3.2, 5.2), time-
parametrized in straight and blended mode with the ply's motion limits, each stream
verified against the original waypoints, and its drape duration divided by the time-optimal
v/a/j-limited lower bound. Blended mode is run twice: on the waypoint polyline as it is
("blend-raw") and with the path simplification (``flexplan.timing.simplify``, the default).

Two references per stream: ``bound`` is ``duration_lower_bound`` (any motion through the
waypoints within the stream's tolerance; rigorous for both modes) and ``poly`` is
``polyline_traversal_time`` (the time-optimal v/a-limited exact traversal of the polyline,
at rest at every corner: issue 5's example of a bound; blended mode may beat it).

Optimized drapes take seconds to minutes to plan, so they are read from ``plan.json`` files
(an infeasible plan's waypoints serve too), each argument ``MOLD,PLY,PLAN_JSON`` (names under
``molds/`` and ``plies/``); without arguments ``/tmp/opt2d/plan.json`` if present (made by
``flexplan plan molds/krogh2019-2d.yaml --ply plies/krogh2019-2d.yaml -o /tmp/opt2d``).

    .venv/bin/python benchmarks/bench_trajectory.py [MOLD,PLY,PLAN_JSON ...]
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from flexplan.config import load_problem
from flexplan.drape.incremental import plan_drape
from flexplan.problem import Problem
from flexplan.timing import (
    duration_lower_bound,
    parametrize,
    polyline_traversal_time,
    verify_stream,
)

ROOT = Path(__file__).resolve().parents[1]
KITS = [("2D", "krogh2019-2d", "krogh2019-2d"), ("Example 1", "krogh2019-3d", "krogh2019-ex1"),
        ("Example 2", "krogh2019-3d", "krogh2019-ex2"),
        ("validation", "flat-parallelogram", "krogh2019-validation")]
OPTIMIZED_2D = Path("/tmp/opt2d/plan.json")
MODES = [("straight", "straight", False), ("blend-raw", "blended", False),
         ("blended", "blended", True)]


def plan_waypoints(path: Path) -> np.ndarray:
    """Waypoints ``(K, N, 3)`` [m] of a ``plan.json`` (as ``DrapePlan.path()``)."""
    doc = json.loads(path.read_text())
    ids = [g["id"] for g in doc["grippers"]]
    return np.array([[w["positions"][i] for i in ids] for w in doc["waypoints"]])


def report(name: str, problem: Problem, wps: np.ndarray) -> None:
    tol = problem.trajectory.deviation_tol
    for label, mode, simplify in MODES:
        t0 = time.perf_counter()
        stream = parametrize(wps, problem.limits, mode=mode, deviation_tol=tol,
                             surface=problem.surface, simplify_path=simplify)
        ms = (time.perf_counter() - t0) * 1e3
        rep = verify_stream(stream, wps, problem.limits, surface=problem.surface,
                            deviation_tol=tol if mode == "blended" else None)
        bound = duration_lower_bound(wps, problem.limits, tol=tol if mode == "blended" else 0.0)
        poly = polyline_traversal_time(wps, problem.limits)
        corners = int(np.sum(stream.path_waypoints))
        print(f"{name:<13} {len(wps):>4} {label:<9} {stream.drape_duration:>10.2f} "
              f"{bound:>8.2f} {stream.drape_duration / bound:>6.2f} "
              f"{poly:>7.2f} {stream.drape_duration / poly:>6.2f} {ms:>8.1f} "
              f"{corners:>7} {len(rep.exact_waypoints):>5} {rep.max_path_deviation * 1e3:>8.4f} "
              f"{'yes' if rep.ok else 'NO':>8}")


def main(argv: list[str]) -> None:
    print(f"{'kit':<13} {'K':>4} {'mode':<9} {'duration s':>10} {'bound s':>8} {'ratio':>6} "
          f"{'poly s':>7} {'ratio':>6} {'plan ms':>8} {'corners':>7} {'exact':>5} {'dev mm':>8} "
          f"{'verified':>8}")
    for name, mold, ply in KITS:
        problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply}.yaml")
        report(name, problem, plan_drape(problem, strategy="linear").path())
    plans = [arg.split(",", 2) for arg in argv]
    if not plans:
        if not OPTIMIZED_2D.exists():
            print(f"(no optimized 2D plan at {OPTIMIZED_2D}; pass MOLD,PLY,PLAN_JSON)")
            return
        plans = [["krogh2019-2d", "krogh2019-2d", str(OPTIMIZED_2D)]]
    for mold, ply, path in plans:
        problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply}.yaml")
        doc = json.loads(Path(path).read_text())
        name = f"{ply.removeprefix('krogh2019-')} opt"
        if doc["status"] != "ok":
            name += " (inf)"
        report(name, problem, plan_waypoints(Path(path)))


if __name__ == "__main__":
    main(sys.argv[1:])
