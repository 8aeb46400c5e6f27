"""Replay the ply-model evaluations of one plan: the cost of evaluating, without the
optimizer's path (issue 7's diagnosis).

A plan's wall time follows the optimizer's path, which changes with any change of the
evaluation (iteration counts vary by +-50% between variants that agree to the solvers'
tolerances). ``record`` plans a kit and stores every ``evaluate`` and ``evaluate_batch``
call (positions and contact state, in order); ``replay`` evaluates that fixed sequence
with a fresh model of the code at hand and prints its time, so two versions of the
model can be compared on the same work (run both with the same recording).

    .venv/bin/python benchmarks/bench_replay.py record out/ex1.calls \\
        [--mold krogh2019-3d] [--ply krogh2019-ex1] [--iterations 200]
    .venv/bin/python benchmarks/bench_replay.py replay out/ex1.calls [--runs 2] [--calls N]
        [--paths]
"""

from __future__ import annotations

import argparse
import pickle
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from flexplan.cable.ply_model import PlyModel
from flexplan.config import load_problem
from flexplan.drape import incremental

ROOT = Path(__file__).resolve().parents[1]


def record(args: argparse.Namespace) -> None:
    problem = load_problem(ROOT / f"molds/{args.mold}.yaml", ROOT / f"plies/{args.ply}.yaml")
    problem = replace(problem, settings=replace(problem.settings,
                                                max_iterations=args.iterations))
    calls: list[tuple[str, np.ndarray, object, bool, bool]] = []
    single, batch = PlyModel.evaluate, PlyModel.evaluate_batch

    def rec_single(self, positions, state=None):
        calls.append(("single", np.array(positions, dtype=float), state, False, True))
        return single(self, positions, state)

    def rec_batch(self, positions, state=None, predict=True, nested=True):
        calls.append(("batch", np.array(positions, dtype=float), state, predict, nested))
        return batch(self, positions, state, predict, nested)

    PlyModel.evaluate, PlyModel.evaluate_batch = rec_single, rec_batch  # type: ignore
    try:
        plan = incremental.plan_drape(problem, workers=1)  # instrumented: in this process
    finally:
        PlyModel.evaluate, PlyModel.evaluate_batch = single, batch  # type: ignore
    out = Path(args.file)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("wb") as f:
        pickle.dump({"mold": args.mold, "ply": args.ply, "calls": calls}, f)
    n = sum(1 if c[0] == "single" else len(c[1]) for c in calls)
    print(f"{args.mold} / {args.ply}: {plan.status}, {len(plan.waypoints) - 1} iterations; "
          f"{len(calls)} calls, {n} evaluations -> {out}")


def replay(args: argparse.Namespace) -> None:
    with Path(args.file).open("rb") as f:
        rec = pickle.load(f)
    problem = load_problem(ROOT / f"molds/{rec['mold']}.yaml", ROOT / f"plies/{rec['ply']}.yaml")
    # (kind, positions, state, predict, nested); recordings before the predictor have
    # neither, before session 29's batches without the nested solve no nested flag
    calls = [(*c, True, True)[:5] for c in rec["calls"][: args.calls]]
    n = sum(1 if c[0] == "single" else len(c[1]) for c in calls)
    n_single = sum(1 for c in calls if c[0] == "single")
    for run in range(args.runs):
        model = PlyModel(problem.ply, problem.surface)
        t_single = t_batch = 0.0
        unconverged = 0
        for kind, P, state, predict, nested in calls:
            t0 = time.perf_counter()
            if kind == "single":
                ev = model.evaluate(P, state)
                t_single += time.perf_counter() - t0
                unconverged += not ev.converged
            else:
                model.evaluate_batch(P, state, predict, nested)
                t_batch += time.perf_counter() - t0
        total = t_single + t_batch
        print(f"run {run + 1}: {n} evaluations in {total:.1f} s ({n / total:.0f}/s); "
              f"{n_single} single {t_single:.1f} s ({n_single / max(t_single, 1e-9):.0f}/s, "
              f"{unconverged} unconverged), {n - n_single} in batches {t_batch:.1f} s "
              f"({(n - n_single) / max(t_batch, 1e-9):.0f}/s)")
    if args.paths:
        paths(problem, calls)


def paths(problem, calls) -> None:
    """One more pass, timed by the solver that answered: single evaluations by the joint
    Newton (warm), from the last solved state (a new contact state), or the nested solve
    (converged or not); batch copies by the joint Newton or the nested fallback; and why
    the joint Newton gave up (``PlyModel.joint_exits``), and how the nested solves ended
    (``PlyModel.nested_exits``)."""
    model = PlyModel(problem.ply, problem.surface)
    fallback = [0, 0.0]
    solve_tilts = PlyModel._solve_tilts

    def timed(self, *a, **k):
        t0 = time.perf_counter()
        out = solve_tilts(self, *a, **k)
        if not k.get("remember", True):  # a batch copy the joint Newton gave up on
            fallback[0] += 1
            fallback[1] += time.perf_counter() - t0
        return out

    PlyModel._solve_tilts = timed  # type: ignore[method-assign]
    count: dict[str, int] = {}
    spent: dict[str, float] = {}
    t_batch = 0.0
    try:
        for kind, P, state, predict, nested in calls:
            t0 = time.perf_counter()
            if kind == "batch":
                model.evaluate_batch(P, state, predict, nested)
                t_batch += time.perf_counter() - t0
                continue
            fast, inherited = model.fast_solves, model.inherited_solves
            ev = model.evaluate(P, state)
            dt = time.perf_counter() - t0
            if model.fast_solves > fast:
                path = "joint Newton"
            elif model.inherited_solves > inherited:
                path = "from the last state"
            else:
                path = "nested, " + ("converged" if ev.converged else "not converged")
            count[path] = count.get(path, 0) + 1
            spent[path] = spent.get(path, 0.0) + dt
    finally:
        PlyModel._solve_tilts = solve_tilts  # type: ignore[method-assign]
    print("single evaluations by solver: " + "; ".join(
        f"{p} {count[p]}, {spent[p]:.2f} s ({1e3 * spent[p] / count[p]:.1f} ms)"
        for p in sorted(count)))
    print(f"batch copies {model.batch_copies} in {t_batch:.2f} s: joint Newton "
          f"{model.batch_fast}, nested fallback {fallback[0]} in {fallback[1]:.2f} s")
    print("joint Newton gave up (singles and copies): " + (", ".join(
        f"{why} {k}" for why, k in model.joint_exits.most_common() if k) or "never"))
    print("nested solves ended (singles and fallback copies): " + (", ".join(
        f"{why} {k}" for why, k in model.nested_exits.most_common() if k) or "never"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("file")
    r.add_argument("--mold", default="krogh2019-3d")
    r.add_argument("--ply", default="krogh2019-ex1")
    r.add_argument("--iterations", type=int, default=200)
    p = sub.add_parser("replay")
    p.add_argument("file")
    p.add_argument("--runs", type=int, default=1)
    p.add_argument("--calls", type=int, default=None, help="replay only the first N calls")
    p.add_argument("--paths", action="store_true",
                   help="then one more pass, timed by the solver that answered")
    args = ap.parse_args()
    if args.cmd == "record":
        record(args)
    else:
        replay(args)


if __name__ == "__main__":
    main()
