"""Drape duration against its lower bound on the paper's kits (issue 5's quality figure).

For each kit: the waypoints of the straight-line drape (paper Secs. 3.2, 5.2), time-
parametrized in straight and blended mode with the ply's motion limits, each stream
verified, and its drape duration divided by the time-optimal v/a/j-limited lower bound.

    .venv/bin/python benchmarks/bench_trajectory.py
"""

from __future__ import annotations

import time
from pathlib import Path

from flexplan.config import load_problem
from flexplan.drape.incremental import plan_drape
from flexplan.timing import duration_lower_bound, parametrize, verify_stream

ROOT = Path(__file__).resolve().parents[1]
KITS = [("2D", "krogh2019-2d", "krogh2019-2d"), ("Example 1", "krogh2019-3d", "krogh2019-ex1"),
        ("Example 2", "krogh2019-3d", "krogh2019-ex2"),
        ("validation", "flat-parallelogram", "krogh2019-validation")]


def main() -> None:
    print(f"{'kit':<11} {'K':>4} {'mode':<9} {'duration s':>10} {'bound s':>8} {'ratio':>6} "
          f"{'plan ms':>8} {'verified':>8}")
    for name, mold, ply in KITS:
        problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply}.yaml")
        wps = plan_drape(problem, strategy="linear").path()
        for mode in ("straight", "blended"):
            tol = problem.trajectory.deviation_tol
            t0 = time.perf_counter()
            stream = parametrize(wps, problem.limits, mode=mode, deviation_tol=tol,
                                 surface=problem.surface)
            ms = (time.perf_counter() - t0) * 1e3
            rep = verify_stream(stream, wps, problem.limits, surface=problem.surface,
                                deviation_tol=tol if mode == "blended" else None)
            bound = duration_lower_bound(wps, problem.limits,
                                         tol=tol if mode == "blended" else 0.0)
            print(f"{name:<11} {len(wps):>4} {mode:<9} {stream.drape_duration:>10.2f} "
                  f"{bound:>8.2f} {stream.drape_duration / bound:>6.2f} {ms:>8.1f} "
                  f"{'yes' if rep.ok else 'NO':>8}")


if __name__ == "__main__":
    main()
