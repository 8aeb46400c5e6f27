"""Where SLSQP's ply evaluations go in one optimized plan (issue 7's diagnosis).

Plans a kit with every SLSQP run of the optimizer on the ply model traced (its objective
calls and its iterations, by a wrapper around ``scipy.optimize.minimize`` and SLSQP's
callback; the plan itself is unchanged) and prints: the plan's status, iterations and
cable evaluations; SLSQP's iterations and single (objective) evaluations; how many SLSQP
iterations needed 1, 2, ... single evaluations (one is the accepted point, more are line
search steps); the single evaluations spent in iterations of ``--long`` or more; the runs
that reached SLSQP's iteration limit; and the evaluations at an objective of 10 or more
(the unconverged-model penalty or deep penetration). Session 10 on Example 1: 4,922
single evaluations for 1,259 SLSQP iterations, 2,891 of them in the 269 iterations of 8 or
more (the Maratos effect on taut span constraints, and the penetration penalty).

    .venv/bin/python benchmarks/bench_linesearch.py [--mold krogh2019-3d]
        [--ply krogh2019-ex1] [--iterations 400] [--long 8]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from dataclasses import replace
from itertools import pairwise
from pathlib import Path

from flexplan.config import load_problem
from flexplan.drape import incremental

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mold", default="krogh2019-3d")
    ap.add_argument("--ply", default="krogh2019-ex1")
    ap.add_argument("--iterations", type=int, default=400)
    ap.add_argument("--long", type=int, default=8, help="line search steps counted as long")
    args = ap.parse_args()
    problem = load_problem(ROOT / f"molds/{args.mold}.yaml", ROOT / f"plies/{args.ply}.yaml")
    problem = replace(problem, settings=replace(problem.settings,
                                                max_iterations=args.iterations))
    runs: list[dict] = []
    minimize = incremental.minimize

    def traced(fun, x0, **kw):
        # only the optimizer's own SLSQP runs on the ply model (not the projections)
        if kw.get("options", {}).get("maxiter") != incremental.SLSQP_ITERATIONS:
            return minimize(fun, x0, **kw)
        values: list[float] = []
        marks: list[int] = []

        def f(u):
            v = fun(u)
            values.append(float(v))
            return v

        def callback(intermediate_result):
            marks.append(len(values))

        res = minimize(f, x0, callback=callback, **kw)
        runs.append({"values": values, "marks": marks, "nit": int(res.nit)})
        return res

    incremental.minimize = traced
    try:
        t0 = time.perf_counter()
        plan = incremental.plan_drape(problem, workers=1)  # instrumented: in this process
        wall = time.perf_counter() - t0
    finally:
        incremental.minimize = minimize
    per_iteration: Counter[int] = Counter()
    in_long = n_long = singles = iters = 0
    for run in runs:
        bounds = [0, *run["marks"], len(run["values"])]
        for a, b in pairwise(bounds):
            if b == a and b == len(run["values"]):
                continue  # no evaluation after the last iterate
            per_iteration[b - a] += 1
            iters += 1
            if b - a >= args.long:
                in_long += b - a
                n_long += 1
        singles += len(run["values"])
    at_limit = sum(run["nit"] >= incremental.SLSQP_ITERATIONS for run in runs)
    high = sum(v >= 10.0 for run in runs for v in run["values"])
    print(f"{args.mold} / {args.ply}: {plan.status}, {len(plan.waypoints) - 1} iterations, "
          f"{plan.evaluations} evaluations, {wall:.1f} s")
    print(f"SLSQP on the model: {len(runs)} runs, {iters} iterations, {singles} single "
          f"evaluations; {at_limit} runs at the limit of {incremental.SLSQP_ITERATIONS}")
    print("single evaluations per SLSQP iteration: " + ", ".join(
        f"{k}: {per_iteration[k]}" for k in sorted(per_iteration)))
    print(f"in iterations of {args.long} or more: {in_long} single evaluations "
          f"({100 * in_long / max(singles, 1):.0f}%) in {n_long} iterations; "
          f"at an objective of 10 or more: {high}")


if __name__ == "__main__":
    main()
