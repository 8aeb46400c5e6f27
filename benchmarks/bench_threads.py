"""One BLAS thread against OpenBLAS's default (one per core) for the planner's algebra.

``flexplan`` sets ``OPENBLAS_NUM_THREADS=1`` (and the OpenMP / MKL equivalents) unless
they are set already (``flexplan/__init__.py``). This script shows why: in fresh
processes, once with one thread and once with ``--threads`` (default: the core count),
it times the dense kernels of a plan at the sizes the shipped kits produce (the joint
Newton's stacked solves: Example 2's batches of 18 copies of ~30 unknowns, the 6x4 kit's
69 copies of 116; the linearized step's products with ~70 coordinates) and a few
iterations of the 6x4 kit's plan. Ratios are of the two modes in the same run.

    .venv/bin/python benchmarks/bench_threads.py [--iterations 2] [--threads N]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

KERNELS = r"""
import json, time
import numpy as np
rng = np.random.default_rng(0)
out = {}
def timed(fn, reps):
    fn()
    t = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t) / reps
for B, m in [(1, 30), (18, 30), (1, 116), (69, 116)]:
    J = rng.normal(size=(B, m, m)) + 10.0 * np.eye(m)
    R = rng.normal(size=(B, m, 1))
    out[f"solve {B} x {m}x{m}"] = timed(lambda: np.linalg.solve(J, R), 40)
J = rng.normal(size=(69, 16000))
x = rng.normal(size=69)
g = rng.normal(size=16000)
out["x @ J (69 x 16000)"] = timed(lambda: x @ J, 200)
out["J @ g (69 x 16000)"] = timed(lambda: J @ g, 200)
print(json.dumps(out))
"""

PLAN = r"""
import json, sys, time
from dataclasses import replace
from flexplan.config import load_problem
from flexplan.drape.incremental import plan_drape
p = load_problem("{root}/molds/gentle.yaml", "{root}/plies/gentle-6x4.yaml")
p = replace(p, settings=replace(p.settings, step_method="linearized",
                                max_iterations={iterations}))
t = time.perf_counter()
plan = plan_drape(p)
print(json.dumps({{"6x4 plan, {iterations} iterations": time.perf_counter() - t}}))
"""


def run(code: str, threads: int) -> dict[str, float]:
    env = dict(os.environ)
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[name] = str(threads)
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=2,
                    help="iterations of the 6x4 plan (0: kernels only)")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 2)
    args = ap.parse_args()
    codes = [KERNELS]
    if args.iterations > 0:
        codes.append(PLAN.format(root=ROOT, iterations=args.iterations))
    print(f"{'kernel':34s} {'1 thread':>10s} {f'{args.threads} threads':>10s} {'ratio':>6s}")
    for code in codes:
        one, many = run(code, 1), run(code, args.threads)
        for name, t1 in one.items():
            unit, scale = ("s", 1.0) if "plan" in name else ("ms", 1e3)
            print(f"{name:34s} {t1 * scale:8.3f}{unit:>2s} {many[name] * scale:8.3f}{unit:>2s}"
                  f" {many[name] / t1:6.2f}")


if __name__ == "__main__":
    main()
