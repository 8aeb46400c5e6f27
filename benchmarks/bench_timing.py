"""Benchmark of the time parametrization: speed per segment and duration / lower bound.

Run ``python benchmarks/bench_timing.py``. The polylines are drape-like: 3-6 grippers on a
2 x 3 grid sweeping down and out along arcs, 25-60 waypoints, the largest gripper step
4.5 mm, 5 µm of optimizer jitter, optionally a phase change ("kink") two thirds of the way;
default limits (0.05 m/s, 0.25 m/s^2, 2.5 m/s^3 per axis, 250 Hz).

Printed per case: Ruckig time per calculation and planning time per segment (both modes),
verification time, and the drape duration over the lower bound (jerk-aware bound, and in
brackets the velocity/acceleration-only bound of issue 5).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from ruckig import InputParameter, Ruckig, Trajectory

from flexplan.timing import (
    MotionLimits,
    bound_ratio,
    duration_lower_bound,
    parametrize,
    verify_stream,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.timing.test_parametrize import drape_like


def ruckig_call_us(dofs: int, repeats: int = 2000) -> float:
    """Mean time [µs] of one offline Ruckig calculation, rest to rest, ``dofs`` axes."""
    otg, inp, traj = Ruckig(dofs), InputParameter(dofs), Trajectory(dofs)
    inp.current_position = [0.0] * dofs
    inp.target_position = list(np.linspace(1e-3, 5e-3, dofs))
    inp.max_velocity, inp.max_acceleration = [0.05] * dofs, [0.25] * dofs
    inp.max_jerk = [2.5] * dofs
    start = time.perf_counter()
    for _ in range(repeats):
        otg.calculate(inp, traj)
    return (time.perf_counter() - start) / repeats * 1e6


def main() -> None:
    limits = MotionLimits()
    print(f"Ruckig, one calculation: 1 axis {ruckig_call_us(1):.1f} µs, "
          f"18 axes {ruckig_call_us(18):.1f} µs (flexplan plans 1 axis per segment)")
    print(f"{'case':<22} {'mode':<9} {'segs':>4} {'ruckig/calc':>11} {'plan/seg':>9} "
          f"{'verify':>8} {'drape s':>8} {'bound s':>8} {'ratio':>14}")
    for K, N, kink in [(25, 3, False), (40, 6, False), (60, 4, False), (25, 3, True),
                       (40, 6, True), (60, 6, True)]:
        w = drape_like(K, N, kink=kink)
        bound = duration_lower_bound(w, limits)
        for mode in ("straight", "blended"):
            start = time.perf_counter()
            stream = parametrize(w, limits, mode=mode)
            plan_s = time.perf_counter() - start
            start = time.perf_counter()
            report = verify_stream(stream, w, limits)
            verify_s = time.perf_counter() - start
            st = stream.stats
            per_calc = st.calculation_s / max(st.n_calculations, 1) * 1e6
            ratio = f"{bound_ratio(stream, w):.2f} ({bound_ratio(stream, w, jerk=False):.2f})"
            name = f"K={K} N={N}{' kink' if kink else ''}"
            print(f"{name:<22} {mode:<9} {st.n_segments:>4} {per_calc:>9.1f}µs "
                  f"{plan_s / st.n_segments * 1e3:>7.2f}ms {verify_s * 1e3:>6.1f}ms "
                  f"{stream.drape_duration:>8.3f} {bound:>8.3f} {ratio:>14}"
                  f"{'' if report.ok else '  VERIFY FAILED'}")


if __name__ == "__main__":
    main()
