"""How often a kit plans ``ok`` when its input moves by round-off (issue 7's "no loss of
quality", measured as a rate instead of one run).

The optimized drape is sensitive to round-off: the same code on two machines (numpy's
SIMD paths for exp, sin, cos differ by the last bit between CPUs), or two versions of the
ply model that agree to 1e-14, can take different paths through the iterations, and one
may end ``ok`` where the other ends infeasible (session 9: Example 1 at 610fc42 was ``ok``
in 87 iterations on one machine and infeasible after 88 on another). One run therefore
cannot tell whether a change made a kit more or less robust. This script plans the kit
``--runs`` times with the start height moved by ``i * --eps`` (i = 0, 1, ...; 1 nm by
default: far below anything a robot or the mold resolves), ``--jobs`` at a time, and
prints each run's status, iterations, largest target error, cable evaluations and wall
time as the runs finish, with the recovery events by kind of the plan it returned (the
optimizer going back a few iterations with relaxed settings: where a plan's heavy cost
comes from) and how many plans ``step_method: auto`` tried before it (their evaluations
are counted, their events are not), then the rate of ``ok`` runs, the median wall time
and the evaluations and recovery events in all. ``--plan-workers``: processes for each
run's plans of ``step_method: auto`` (``plan_drape``'s ``workers``; 1 by default, so that
``--jobs`` runs use ``--jobs`` cores: the plans are the same either way, only the wall
time of a run whose first plan is not ok changes). ``--radius R``: one linearized plan
per run whose steps start from trust radius R [move limits] (``auto``'s plans in turn are
0.25, 0.125, 0.0625), to see how each of them fares on its own. ``--set NAME=VALUE``
(repeatable): a field of ``flexplan/drape/settings.py`` changed for every run (for
example ``--set linear_rounds=12``, the default before session 25), to compare a setting
over the same starts.

    .venv/bin/python benchmarks/bench_robustness.py [--mold krogh2019-3d]
        [--ply krogh2019-ex1] [--runs 8] [--eps 1e-9] [--jobs 2] [--first 0]
        [--step-method slsqp|linearized|auto] [--plan-workers 1] [--radius R]
        [--set NAME=VALUE ...]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from flexplan.config import load_problem
from flexplan.drape import incremental
from flexplan.drape.plan import DrapePlan
from flexplan.drape.settings import DrapeSettings
from flexplan.problem import Problem
from flexplan.targets import compute_targets

ROOT = Path(__file__).resolve().parents[1]


def shifted(problem: Problem, shift: float, ply: str) -> Problem:
    """``problem`` with its start height (``height`` or ``z``) moved up by ``shift`` [m]."""
    start = problem.start
    if start.height is not None:
        start = replace(start, height=start.height + shift)
    elif start.z is not None:
        start = replace(start, z=start.z + shift)
    elif shift:
        raise SystemExit(f"{ply}: explicit start positions, nothing to shift")
    return replace(problem, start=start)


def setting_changes(pairs: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` pairs as changes of ``DrapeSettings`` fields, each VALUE read as its
    field's default is typed (bool: true / false, yes / no, 1 / 0)."""
    defaults = asdict(DrapeSettings())
    truth = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}
    out: dict[str, Any] = {}
    for pair in pairs:
        name, _, text = pair.partition("=")
        if name not in defaults or not text:
            raise SystemExit(f"--set {pair}: not NAME=VALUE with NAME a field of DrapeSettings")
        kind = type(defaults[name])
        try:
            out[name] = truth[text.lower()] if kind is bool else kind(text)
        except (KeyError, ValueError):
            raise SystemExit(f"--set {pair}: {name} takes a {kind.__name__}") from None
    return out


def single_plan(problem: Problem, radius: float, t0: float) -> DrapePlan:
    """One plan of ``problem``'s own ``step_method`` ("linearized" or "slsqp", not
    ``auto``'s sequence), a linearized one's steps starting from trust radius ``radius``
    [move limits]; its budget counts from ``t0`` [s, ``time.perf_counter``]."""
    return incremental._Drape(problem, compute_targets(problem), None,
                              linear_radius=radius).run(t0)


def plan_once(mold: str, ply: str, shift: float, step_method: str | None = None,
              workers: int = 1, radius: float | None = None,
              changes: dict[str, Any] | None = None
              ) -> tuple[str, int, float, int, float, str, Counter, int]:
    """Plan ``mold`` / ``ply`` with the start moved up by ``shift`` [m] (and the
    optimizer's ``step_method``, if given; ``radius``: one linearized plan whose steps
    start from that trust radius [move limits], as one of ``auto``'s; ``changes``: of
    settings fields): status, iterations, largest target error [m], evaluations, wall
    time [s], reason, recovery events by kind, plans tried before."""
    problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply}.yaml")
    if changes:
        problem = replace(problem, settings=replace(problem.settings, **changes))
    if radius is not None:
        step_method = "linearized"
    if step_method:
        problem = replace(problem, settings=replace(problem.settings, step_method=step_method))
    problem = shifted(problem, shift, ply)
    t0 = time.perf_counter()
    if radius is None:
        plan = incremental.plan_drape(problem, workers=workers)
    else:
        plan = single_plan(problem, radius, t0)
    wall = time.perf_counter() - t0
    return (plan.status, plan.quality.iterations, plan.quality.max_target_error,
            plan.evaluations, wall, plan.reason, Counter(e.kind for e in plan.events),
            len(plan.earlier_attempts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mold", default="krogh2019-3d")
    ap.add_argument("--ply", default="krogh2019-ex1")
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--eps", type=float, default=1e-9, help="start height step [m]")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--first", type=int, default=0, help="first i (skip runs already made)")
    ap.add_argument("--step-method", choices=["slsqp", "linearized", "auto"], default=None,
                    help="the optimizer's step_method (default: the kit's)")
    ap.add_argument("--plan-workers", type=int, default=1,
                    help="processes for each run's plans of step_method auto")
    ap.add_argument("--radius", type=float, default=None,
                    help="one linearized plan from this first trust radius [move limits]")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a DrapeSettings field for every run (repeatable)")
    args = ap.parse_args()
    changes = setting_changes(args.set)
    shifts = [i * args.eps for i in range(args.first, args.first + args.runs)]
    print(f"{args.mold} / {args.ply}: start height + i * {args.eps:g} m, {args.jobs} at a time"
          + "".join(f", {k} {v}" for k, v in changes.items()), flush=True)
    results = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        runs = {pool.submit(plan_once, args.mold, args.ply, sh, args.step_method,
                            args.plan_workers, args.radius, changes): sh for sh in shifts}
        for done in as_completed(runs):  # as they finish: a run may take many minutes
            status, its, err, evals, wall, reason, events, before = done.result()
            results.append((status, its, err, evals, wall, reason, events))
            why = f"  ({reason[:90]})" if reason else ""
            rec = ", ".join(f"{kind} {n}" for kind, n in sorted(events.items()))
            rec = (f"  recovery: {rec}" if rec else "") + (
                f"  after {before} plan(s) not ok" if before else "")
            print(f"  +{runs[done]:.1e} m: {status:10s} {its:4d} iterations  "
                  f"{err * 1e3:6.2f} mm  {evals:7d} evaluations  {wall:7.1f} s{rec}{why}",
                  flush=True)
    ok = sum(r[0] == "ok" for r in results)
    print(f"ok {ok}/{args.runs}; median {statistics.median(r[1] for r in results):.0f} "
          f"iterations, {statistics.median(r[4] for r in results):.1f} s per run "
          f"(with {args.jobs} runs side by side, {args.plan_workers} process(es) each); "
          f"{sum(r[3] for r in results)} evaluations "
          f"and {sum(sum(r[6].values()) for r in results)} recovery events in all")


if __name__ == "__main__":
    main()
