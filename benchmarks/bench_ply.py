"""Cable-model evaluations per second of one 3x2 ply state with contact (issue 3 goal:
>= 2000/s on one core).

The state: paper Example 2 (3x2 grid on the Eq. 8 mold) part-way down its straight-line
drape, with cables in contact. Each evaluation perturbs the gripper positions by a few
micrometres, as the optimizer's finite differences do, so warm starts are as in a plan.
The process runs on one core (the first it may use). The single evaluations are timed in
``--blocks`` blocks of equal length: the median block and the fastest (the machine's
speed drifts by up to 2x within minutes here; the fastest block is the least disturbed,
as ``timeit`` takes its minimum).

    .venv/bin/python benchmarks/bench_ply.py [--seconds 5] [--blocks 5]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from flexplan.cable.ply_model import PlyModel
from flexplan.config import load_problem
from flexplan.drape.incremental import plan_drape

ROOT = Path(__file__).resolve().parents[1]


def contact_state():
    """Positions and contact state of Example 2's linear drape at its first contact + 10."""
    problem = load_problem(ROOT / "molds/krogh2019-3d.yaml", ROOT / "plies/krogh2019-ex2.yaml")
    plan = plan_drape(problem, strategy="linear")
    first = next(w.k for w in plan.waypoints if not w.state.empty)
    w = plan.waypoints[min(first + 10, len(plan.waypoints) - 1)]
    return problem, w.positions, w.state


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--blocks", type=int, default=5)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):  # one core, as the goal says
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    problem, P, state = contact_state()
    model = PlyModel(problem.ply, problem.surface)
    ev = model.evaluate(P, state)
    print(f"state: {len(ev.H)} spans, {len(state.intervals)} contact intervals, "
          f"{len(state.placed)} placed grippers, {len(ev.fronts)} fronts")
    rng = np.random.default_rng(0)
    rates = []
    for _ in range(max(1, args.blocks)):
        n = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < args.seconds / max(1, args.blocks):
            model.evaluate(P + rng.normal(scale=2e-6, size=P.shape), state)
            n += 1
        rates.append(n / (time.perf_counter() - t0))
    single = float(np.median(rates))
    print(f"{single:.0f} evaluations/s ({1e6 / single:.0f} us each; median of "
          f"{len(rates)} blocks, fastest {max(rates):.0f}/s, slowest {min(rates):.0f}/s), "
          f"{model.fast_solves} of {model.evaluations} by the warm joint Newton")
    # the optimizer's forward-difference gradient: 3N copies a step apart, in one batch
    B = 3 * len(P)
    model.evaluate(P, state)
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < args.seconds:
        model.evaluate_batch(P[None] + rng.normal(scale=2e-6, size=(B, *P.shape)), state)
        n += B
    dt = time.perf_counter() - t0
    print(f"batches of {B}: {n / dt:.0f} evaluations/s, {n / dt / single:.2f}x the single "
          "evaluations of this run")


if __name__ == "__main__":
    main()
