"""flexplan runs its BLAS on one thread unless the caller chose a count
(``flexplan/__init__.py``; ``benchmarks/bench_threads.py`` measures why)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

NAMES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _seen(env_extra: dict[str, str]) -> list[str]:
    env = {k: v for k, v in os.environ.items() if k not in NAMES}
    env.update(env_extra)
    code = f"import flexplan, os; print(*(os.environ[n] for n in {NAMES!r}))"
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                         capture_output=True, text=True).stdout
    return out.split()


def test_one_blas_thread_by_default():
    assert _seen({}) == ["1", "1", "1"]


@pytest.mark.parametrize("name", NAMES)
def test_a_count_the_caller_set_is_kept(name):
    seen = dict(zip(NAMES, _seen({name: "2"}), strict=True))
    assert seen[name] == "2"
    assert all(v == "1" for k, v in seen.items() if k != name)
