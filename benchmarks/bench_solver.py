"""Which solver answers the ply evaluations of an optimized plan (issue 7's diagnosis).

Plans a kit (``--iterations`` at most) and prints the cable-model evaluations, how many
single evaluations the joint (H, tilt) Newton solved (and how many of those from the
trial-point predictor; the first evaluation of every contact state has no warm start and
is counted with the rest), how many batch copies it solved, and the wall time. What the
joint Newton does not solve takes the nested solve, ~55 ms each against ~7 ms per joint
call on this 2-core machine (cProfile of Example 1, session 7). Then the tilt solves by
how they were answered, with their count, time and how the nested solves among them
ended: the joint Newton from the warm start or from the last solved state; the nested
solve after the joint Newton gave up (by its reasons), without any start (a cold start
from level grippers: the state's warm start was never made or was dropped with the
cache, and nothing was solved within ``INHERIT_DISTANCE``), or for a batch copy; and
the nested solves' damped Newton steps per solve, how many of them were capped at
``MAX_TILT_STEP`` and how many shortened by the line search.

    .venv/bin/python benchmarks/bench_solver.py [--mold krogh2019-3d] [--ply krogh2019-ex1]
        [--iterations 200]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

from flexplan.cable import ply_model
from flexplan.config import load_problem
from flexplan.drape import incremental

ROOT = Path(__file__).resolve().parents[1]


class _Counters:
    """The evaluation counters of several ply models, summed."""

    def __init__(self, models) -> None:
        for name in ("evaluations", "batch_copies", "fast_solves", "predicted_solves",
                     "batch_fast", "inherited_solves"):
            setattr(self, name, sum(getattr(m, name) for m in models))
        self.joint_exits = sum((m.joint_exits for m in models), Counter())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mold", default="krogh2019-3d")
    ap.add_argument("--ply", default="krogh2019-ex1")
    ap.add_argument("--iterations", type=int, default=200)
    args = ap.parse_args()
    problem = load_problem(ROOT / f"molds/{args.mold}.yaml", ROOT / f"plies/{args.ply}.yaml")
    problem = replace(problem, settings=replace(problem.settings,
                                                max_iterations=args.iterations))
    models = []
    init = incremental._Drape.__init__

    def keep(self, *a, **k):  # the run's ply model, for its counters
        init(self, *a, **k)
        models.append(self.model)

    incremental._Drape.__init__ = keep  # type: ignore[method-assign]
    causes: dict[str, list] = {}
    solve_tilts = ply_model.PlyModel._solve_tilts

    def timed(self, lay, state, *a, remember=True, **k):  # the answer, classified
        before = (self.fast_solves, self.inherited_solves, Counter(self.joint_exits),
                  Counter(self.nested_exits), Counter(self.nested_steps))
        started = (self._warm.get((state, "tilt")) is not None
                   and self._warm.get((state, "H")) is not None)
        t = time.perf_counter()
        out = solve_tilts(self, lay, state, *a, remember=remember, **k)
        dt = time.perf_counter() - t
        gave_up = Counter(self.joint_exits) - before[2]  # positive counts only
        if not remember:
            cause = "nested, a batch copy"
        elif self.fast_solves > before[0]:
            cause = "joint Newton, warm start"
        elif self.inherited_solves > before[1]:
            cause = "joint Newton, from the last solved state"
        elif gave_up or started:
            cause = "nested, the joint Newton gave up: " + (", ".join(sorted(gave_up)) or "-")
        else:
            cause = "nested, no start (cold)"
        row = causes.setdefault(cause, [0, 0.0, Counter(), Counter()])
        row[0] += 1
        row[1] += dt
        row[2].update(Counter(self.nested_exits) - before[3])
        row[3].update(Counter(self.nested_steps) - before[4])
        return out

    ply_model.PlyModel._solve_tilts = timed  # type: ignore[method-assign]
    t0 = time.perf_counter()
    plan = incremental.plan_drape(problem, workers=1)  # instrumented: in this process
    wall = time.perf_counter() - t0
    # plan_drape builds a _Drape for its checks first; "auto" may run two plans: the
    # counters of the models that evaluated, summed
    m = _Counters(models)
    single = m.evaluations - m.batch_copies
    print(f"{args.mold} / {args.ply}: {plan.status}, {len(plan.waypoints) - 1} iterations, "
          f"{m.evaluations} evaluations, {wall:.1f} s")
    print(f"single evaluations {single}: joint Newton {m.fast_solves} "
          f"({100 * m.fast_solves / max(single, 1):.0f}%; from the predictor "
          f"{m.predicted_solves}); batch copies {m.batch_copies}: joint Newton "
          f"{m.batch_fast} ({100 * m.batch_fast / max(m.batch_copies, 1):.0f}%)")
    print(f"first evaluations of a contact state solved from the last one: "
          f"{m.inherited_solves}")
    print("joint Newton copies left to the nested solve: " + (", ".join(
        f"{why} {n}" for why, n in m.joint_exits.most_common()) or "none"))
    print("tilt solves by how they were answered (count, time, nested exits; nested Newton "
          "steps per solve, of them capped at MAX_TILT_STEP and damped by the line search):")
    for cause, (n, dt, ends, steps) in sorted(causes.items(), key=lambda kv: -kv[1][1]):
        exits = ", ".join(f"{why} {c}" for why, c in ends.most_common())
        taken = (f"; {steps['steps'] / n:.1f} steps each, {steps['capped']} capped, "
                 f"{steps['damped']} damped" if steps["steps"] else "")
        print(f"  {cause}: {n}, {dt:.2f} s ({1000 * dt / n:.1f} ms each)"
              + (f"; {exits}" if exits else "") + taken)


if __name__ == "__main__":
    main()
