"""End-to-end planning cost per shipped case (issue 7's benchmark).

Each case runs ``flexplan plan MOLD --ply PLY -o DIR --json`` as its own process, as a
user would (process start, imports, targets, drape, time parametrization and export
included), ``--runs`` times. Printed per case: the median wall time of the process, its
spread, the peak resident memory of the process (``wait4``; the largest of the runs), the
peak summed PSS of the process and the plan workers it forks (``tree MB``, sampled every
0.2 s: the figure for the memory goal when plans run side by side), and from the
plan itself status, iterations, cable-model evaluations, evaluations per second of the
drape stage and the ratio planning time / planned drape duration (the robot's time; 1 or
more means planning is slower than the drape it plans). The issue's goals are printed
beside: 2D <= 1 s, Example 1 <= 3 s, Example 2 <= 8 s, 6x4 <= 60 s, peak memory <= 300 MB,
planning below the drape duration.

    .venv/bin/python benchmarks/bench_plan.py [--runs 3] [--cases 2d ex1 ...]
        [--max-wall-time 300] [--step-method slsqp|linearized|auto]

The package is byte-compiled first (``precompile``). ``--max-wall-time`` sets the
optimizer's wall-clock budget [s] (a settings file in a temporary folder); an infeasible
case ends at that budget at the latest, and its line says so. The machine is noisy:
compare figures of one run of this script only.
"""

from __future__ import annotations

import argparse
import compileall
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLEXPLAN = Path(sys.executable).with_name("flexplan")

#: name -> (mold, ply, goal for the process wall time [s] or None)
CASES: dict[str, tuple[str, str, float | None]] = {
    "2d": ("krogh2019-2d", "krogh2019-2d", 1.0),
    "ex1": ("krogh2019-3d", "krogh2019-ex1", 3.0),
    "ex2": ("krogh2019-3d", "krogh2019-ex2", 8.0),
    "saddle-3x2": ("saddle", "saddle-3x2", None),
    "dome-3x3": ("dome", "dome-3x3", None),
    "dome-4x4": ("dome", "dome-4x4", None),
    "gentle-3x2": ("gentle", "gentle-3x2", None),
    "gentle-6x4": ("gentle", "gentle-6x4", 60.0),
}
MEMORY_GOAL_MB = 300.0


def precompile() -> None:
    """Byte-compile the flexplan package that the processes import, as ``pip install`` of
    a wheel does (the Docker image): with PYTHONDONTWRITEBYTECODE set, as on this machine,
    an editable install compiles every module again in every process (0.2-0.4 s of each
    process here), which is not the planner's cost."""
    import flexplan

    compileall.compile_dir(Path(flexplan.__file__).parent, quiet=1)


def tree_pss_kib(root: int) -> int:
    """Summed proportional set size [KiB] of process ``root`` and its descendants (the plan
    workers of ``step_method: auto``, forked: their shared pages counted once in all);
    Linux ``/proc``, 0 elsewhere."""
    parents: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        # the field after the command's closing parenthesis: state, then ppid
        with contextlib.suppress(OSError, ValueError, IndexError):
            parents[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
    tree, frontier = {root}, [root]
    while frontier:
        parent = frontier.pop()
        kids = [c for c, pp in parents.items() if pp == parent and c not in tree]
        tree.update(kids)
        frontier += kids
    total = 0
    for pid in tree:
        with contextlib.suppress(OSError):
            for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    total += int(line.split()[1])
                    break
    return total


def run_once(mold: str, ply: str, settings: Path, out: Path
             ) -> tuple[float, float, float, dict]:
    """One planning process: wall time [s], its peak RSS [MB], the peak summed PSS of it
    and its plan workers [MB] (sampled every 0.2 s), plan.json (or {})."""
    log = out.with_suffix(".log")
    t0 = time.perf_counter()
    tree_peak = [0]
    stop = threading.Event()
    with log.open("w") as sink:
        proc = subprocess.Popen(
            [str(FLEXPLAN), "plan", str(ROOT / f"molds/{mold}.yaml"), "--ply",
             str(ROOT / f"plies/{ply}.yaml"), "-o", str(out), "--settings", str(settings),
             "--json", "--quiet"], stdout=subprocess.DEVNULL, stderr=sink)

        def sample() -> None:
            while not stop.wait(0.2):
                tree_peak[0] = max(tree_peak[0], tree_pss_kib(proc.pid))

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        # wait4: this child's own resource usage (RUSAGE_CHILDREN would give the largest
        # child so far), ru_maxrss in KiB on Linux
        _, status, usage = os.wait4(proc.pid, 0)
        stop.set()
        sampler.join()
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    peak = usage.ru_maxrss / 1024.0
    if proc.returncode not in (0, 3):
        raise SystemExit(f"flexplan plan failed (exit {proc.returncode}): "
                         f"{log.read_text()[-2000:]}")
    plan_file = out / "plan.json"
    plan = json.loads(plan_file.read_text()) if plan_file.exists() else {}
    return wall, peak, tree_peak[0] / 1024.0, plan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--cases", nargs="+", choices=list(CASES), default=list(CASES))
    ap.add_argument("--max-wall-time", type=float, default=300.0)
    ap.add_argument("--step-method", choices=["slsqp", "linearized", "auto"], default=None,
                    help="the optimizer's step_method (default: the kit's)")
    args = ap.parse_args()
    precompile()
    print(f"{'case':<11} {'status':<10} {'wall s':>8} {'spread':>7} {'goal':>5} "
          f"{'peak MB':>8} {'tree MB':>8} {'iter':>5} {'evals':>7} {'evals/s':>8} "
          f"{'plan/drape':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        settings = Path(tmp) / "settings.yaml"
        text = f"optimization:\n  max_wall_time: {args.max_wall_time}\n"
        if args.step_method:
            text += f"  step_method: {args.step_method}\n"
        settings.write_text(text)
        for name in args.cases:
            mold, ply, goal = CASES[name]
            walls, peaks, trees, plan = [], [], [], {}
            for k in range(args.runs):
                out = Path(tmp) / f"{name}-{k}"
                wall, peak, tree, plan = run_once(mold, ply, settings, out)
                walls.append(wall)
                peaks.append(peak)
                trees.append(tree)
            wall = statistics.median(walls)
            spread = max(walls) - min(walls)
            diag = plan.get("diagnostics", {})
            evals = diag.get("cable_evaluations", 0)
            drape_s = plan.get("timing", {}).get("drape_s", float("nan"))
            traj = plan.get("trajectory") or {}
            duration = traj.get("duration_s")
            ratio = f"{wall / duration:10.2f}" if duration else f"{'-':>10}"
            iters = plan.get("quality", {}).get("iterations", 0)
            status = plan.get("status", "?")
            if status != "ok" and "wall-clock budget" in plan.get("reason", ""):
                status = "budget"
            print(f"{name:<11} {status:<10} {wall:8.1f} {spread:7.1f} "
                  f"{goal if goal else '-':>5} {max(peaks):8.0f} {max(trees):8.0f} "
                  f"{iters:5d} {evals:7d} "
                  f"{evals / drape_s if drape_s == drape_s and drape_s > 0 else 0:8.0f} "
                  f"{ratio}", flush=True)
    print(f"goals: wall times as listed, peak memory <= {MEMORY_GOAL_MB:.0f} MB, "
          "plan/drape < 1 for every case; CPU: "
          f"{os.cpu_count()} cores")


if __name__ == "__main__":
    main()
