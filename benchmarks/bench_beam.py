"""Micro-benchmark of the cable kernel ``flexplan.cable.beam``: microseconds per call.

Run ``python benchmarks/bench_beam.py [--baseline REV|PATH] [--n 2 15 40]``. Times, for
n cables, the chain one ply evaluation needs (``PlyModel._solve_joint`` and
``_moment_system``): ``solve_shape``, then ``length``, ``sensitivities``, the three end
values and z at 33 points, each row adding one step to the previous; z alone on a solved
shape; and ``solve_length`` warm (``H_guess`` 1 % above the solution) and cold.

The batch is the optimizer's common case: spans 100-150 mm, rises up to +-20 mm, end
slopes up to +-0.3, all cables in tension (H 0.1-2 N, kL about 5-20), the paper's 3D
material (EI = 9e-5 N m^2, mg = 12.26 N/m, Sec. 3.4), clamped (prescribed-slope) ends.

With a baseline (default: the committed ``HEAD`` version of beam.py, via ``git show``),
both versions are timed in the same run, interleaved, as the best of many repeats of the
process's CPU time (``time.process_time``), so that the comparison survives a busy
machine; ``--baseline none`` times the working tree only.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
import timeit
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np

import flexplan.cable.beam as current

ROOT = Path(__file__).resolve().parents[1]
BEAM = "flexplan/cable/beam.py"
EI = 9e-5  # [N m^2], paper Sec. 3.4
MG = 12.26  # [N/m], paper Sec. 3.4
T_SAMPLES = 33  # points of z per cable, as PlyModel samples


def _batch(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "span": rng.uniform(0.1, 0.15, n), "rise": rng.uniform(-0.02, 0.02, n),
        "q": np.full(n, MG), "EI": EI, "H": rng.uniform(0.1, 2.0, n),
        "slope0": rng.uniform(-0.3, 0.3, n), "slope1": rng.uniform(-0.3, 0.3, n),
        "free0": np.zeros(n, bool), "free1": np.zeros(n, bool),
    }


def _load_baseline(spec: str) -> ModuleType | None:
    """beam.py at git revision ``spec`` or from file ``spec``, as a module of its own."""
    if spec.lower() == "none":
        return None
    path = Path(spec)
    if not path.is_file():
        try:
            src = subprocess.run(["git", "show", f"{spec}:{BEAM}"], cwd=ROOT, check=True,
                                 capture_output=True, text=True).stdout
        except (OSError, subprocess.CalledProcessError) as exc:
            print(f"no baseline ({spec}): {exc}", file=sys.stderr)
            return None
        with tempfile.NamedTemporaryFile("w", suffix="_beam_baseline.py", delete=False) as tmp:
            tmp.write(src)
        path = Path(tmp.name)
    name = "flexplan.cable._beam_baseline"
    module_spec = importlib.util.spec_from_file_location(name, path)
    assert module_spec is not None and module_spec.loader is not None
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module  # dataclasses look their module up
    module_spec.loader.exec_module(module)
    return module


def _cases(beam: ModuleType, n: int) -> dict[str, Callable[[], object]]:
    b = _batch(n)
    args = {k: v for k, v in b.items() if k != "H"}
    H = b["H"]
    t = np.linspace(0.0, 1.0, T_SAMPLES)[None, :] * b["span"][:, None]
    fabric = beam.solve_shape(**b).length()
    shape = beam.solve_shape(**b)

    def chain(steps: int) -> Callable[[], object]:
        def run() -> None:
            s = beam.solve_shape(**b)
            if steps > 0:
                s.length()
            if steps > 1:
                s.sensitivities()
            if steps > 2:
                s.end_moments()
                s.end_slopes()
                s.end_shears()
            if steps > 3:
                s.z(t)
        return run

    return {
        "solve_shape": chain(0),
        "  + length": chain(1),
        "  + sensitivities": chain(2),
        "  + end_moments/slopes/shears": chain(3),
        "  + z at 33 points (full chain)": chain(4),
        "z at 33 points alone": lambda: shape.z(t),
        "solve_length warm (H_guess 1.01 H)": lambda: beam.solve_length(
            length=fabric, H_guess=1.01 * H, **args),
        "solve_length cold": lambda: beam.solve_length(length=fabric, **args),
    }


def _best_us(fn: Callable[[], object], number: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=3, timer=time.process_time)) / number * 1e6


def _report(n: int, baseline: ModuleType | None, rounds: int) -> None:
    versions = {"after": current} if baseline is None else {"before": baseline,
                                                              "after": current}
    cases = {name: _cases(mod, n) for name, mod in versions.items()}
    best = {name: dict.fromkeys(cases["after"], np.inf) for name in versions}
    number = {}
    for case, fn in cases["after"].items():  # about 2 ms per timing
        once = _best_us(fn, 1)
        number[case] = max(1, int(2000.0 / max(once, 1.0)))
    for _ in range(rounds):  # interleaved: both versions see the same machine load
        for case in number:
            for name in versions:
                best[name][case] = min(best[name][case],
                                       _best_us(cases[name][case], number[case]))
    header = f"n = {n:2d}{'':31s}" + "".join(f"{v:>10s}" for v in versions)
    print(header + ("    speed-up" if baseline is not None else "") + "   [us/call]")
    for case in number:
        row = f"  {case:37s}" + "".join(f"{best[v][case]:10.1f}" for v in versions)
        if baseline is not None:
            row += f"{best['before'][case] / best['after'][case]:10.1f}x"
        print(row)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", default="HEAD",
                        help="git revision or path of the beam.py to compare with, or none")
    parser.add_argument("--n", type=int, nargs="+", default=[2, 15, 40])
    parser.add_argument("--rounds", type=int, default=7, help="interleaved repeats")
    opts = parser.parse_args()
    baseline = _load_baseline(opts.baseline)
    for n in opts.n:
        _report(n, baseline, opts.rounds)


if __name__ == "__main__":
    main()
