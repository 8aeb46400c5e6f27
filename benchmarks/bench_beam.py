"""Micro-benchmark of the cable kernel: calls per second for n = 11 cables.

Run ``python benchmarks/bench_beam.py``. The batch is what the optimizer evaluates for a
2D ply: spans 50-100 mm, rises up to +-20 mm, end slopes up to +-0.5, fabric 2-15 %
longer than the chord (sag up to about a quarter of the span), the paper's 3D material
(EI = 9e-5 N m^2, mg = 12.26 N/m, Sec. 3.4), one pinned end at each ply edge.
"""

from __future__ import annotations

import timeit

import numpy as np

from flexplan.cable import solve_length, solve_shape


def _batch(n: int = 11, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    span = rng.uniform(0.05, 0.10, n)
    rise = rng.uniform(-0.02, 0.02, n)
    free0 = np.zeros(n, bool)
    free1 = np.zeros(n, bool)
    free0[0] = free1[-1] = True
    return {
        "span": span, "rise": rise, "q": np.full(n, 12.26), "EI": np.full(n, 9e-5),
        "slope0": rng.uniform(-0.5, 0.5, n), "slope1": rng.uniform(-0.5, 0.5, n),
        "free0": free0, "free1": free1,
        "length": np.hypot(span, rise) * rng.uniform(1.02, 1.15, n),
    }


def _rate(stmt, number: int) -> float:
    best = min(timeit.repeat(stmt, number=number, repeat=25))
    return number / best


def _report(n: int) -> None:
    b = _batch(n)
    args = {k: v for k, v in b.items() if k != "length"}
    sol = solve_length(length=b["length"], **args)
    H = sol.H
    shape = solve_shape(H=H, **args)
    cases = {
        "solve_shape": lambda: solve_shape(H=H, **args),
        "solve_shape + length": lambda: solve_shape(H=H, **args).length(),
        "CableShape.length": shape.length,
        "CableShape.sensitivities": shape.sensitivities,
        "solve_length (cold)": lambda: solve_length(length=b["length"], **args),
        "solve_length (warm, slack 1 % off)": lambda: solve_length(
            length=np.hypot(b["span"], b["rise"]) * 0.01 + b["length"] * 0.99,
            H_guess=H, **args),
    }
    regimes = np.bincount(shape.regime, minlength=3)
    print(f"n = {shape.n} cables, kL = {np.round(shape.k * shape.span, 1)}\n"
          f"regimes (series, compression, tension) = {tuple(int(r) for r in regimes)}, "
          f"Newton iterations (cold) <= {sol.iterations.max()}")
    for name, fn in cases.items():
        rate = _rate(fn, 40)
        print(f"  {name:36s} {rate:9.0f} calls/s  {1e6 / rate:8.1f} us/call")


def main() -> None:
    for n in (11, 20):
        _report(n)


if __name__ == "__main__":
    main()
