"""Where one plan goes (issue 7's diagnosis of plans that are not ``ok``).

Plans one kit once, with its start height moved by ``--shift`` [m] (the optimized drape
is sensitive to round-off: ``bench_robustness.py`` finds which starts fail, this script
shows how), by one plan of ``--step-method`` (default "linearized", whose first trust
radius is ``--radius`` [move limits]: ``auto``'s plans are 0.25, 0.125, 0.0625, then
"slsqp"). Prints the status and why, each recovery event with the iteration it went back
to, the settings it changed and the plan's time when it happened [s], the order in which
the grippers were placed, and, at ``--waypoints`` waypoints spread over the plan, every
gripper's distance to its target and height above the mold [mm]. ``--set NAME=VALUE``:
a settings field changed, as in ``bench_robustness.py``.

    .venv/bin/python benchmarks/bench_anatomy.py [--mold krogh2019-3d]
        [--ply krogh2019-ex2] [--shift 0] [--step-method linearized] [--radius 0.25]
        [--waypoints 3] [--set NAME=VALUE ...]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from bench_robustness import setting_changes, shifted, single_plan  # run as a script

from flexplan.config import load_problem
from flexplan.drape import incremental

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mold", default="krogh2019-3d")
    ap.add_argument("--ply", default="krogh2019-ex2")
    ap.add_argument("--shift", type=float, default=0.0, help="start height shift [m]")
    ap.add_argument("--step-method", choices=["linearized", "slsqp"], default="linearized")
    ap.add_argument("--radius", type=float, default=incremental.LINEAR_RADIUS,
                    help="first trust radius of a linearized plan [move limits]")
    ap.add_argument("--waypoints", type=int, default=3)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a DrapeSettings field (repeatable)")
    args = ap.parse_args()
    problem = load_problem(ROOT / f"molds/{args.mold}.yaml", ROOT / f"plies/{args.ply}.yaml")
    problem = shifted(problem, args.shift, args.ply)
    problem = replace(problem, settings=replace(problem.settings, step_method=args.step_method,
                                                **setting_changes(args.set)))
    t0 = time.perf_counter()
    plan = single_plan(problem, args.radius, t0)
    print(f"{args.mold} / {args.ply}, start + {args.shift:.1e} m, {args.step_method} "
          f"(first radius {args.radius}): {plan.status}, {len(plan.waypoints) - 1} "
          f"iterations, {plan.evaluations} evaluations, {time.perf_counter() - t0:.1f} s")
    if plan.reason:
        print(f"  why: {plan.reason}")
    # the plan's time at each event: iterations in the order they ran, an event at k
    # seen when iteration k is reached after the event before it
    spent, at, events = 0.0, [], list(plan.events)
    for it in plan.iterations:
        spent += it.wall_time
        while len(at) < len(events) and it.k == events[len(at)].k:
            at.append(spent)
    for e, t in zip(events, at + [float("nan")] * (len(events) - len(at)), strict=True):
        changes = ", ".join(f"{k} {v:.4g}" for k, v in e.changes.items())
        print(f"  {t:7.1f} s  {e.kind} at {e.k}, back to {e.back_to}: {changes}")
    order: list[str] = []
    for w in plan.waypoints:
        order += [plan.ids[g] for g in w.placed if plan.ids[g] not in order]
    print("  placed in this order: " + (", ".join(order) or "none"))
    n = len(plan.waypoints)
    for k in sorted({round(i * (n - 1) / max(args.waypoints, 1))
                     for i in range(1, args.waypoints + 1)}):
        w = plan.waypoints[k]
        P = w.positions
        above = P[:, 2] - problem.surface.height(P[:, :2])
        print(f"  waypoint {k} ({w.phase}, {w.contact_segments} segment(s), {w.fronts} "
              "fronts): to target / above the mold [mm]")
        print("    " + "  ".join(
            f"{gid} {np.linalg.norm(P[g] - plan.targets[g]) * 1e3:.2f}/{above[g] * 1e3:.2f}"
            for g, gid in enumerate(plan.ids)))


if __name__ == "__main__":
    main()
