"""``benchmarks/bench_replay.py``: a plan's recorded ply-model calls replay as the same
work (issue 7's tool for comparing two versions of the model on one sequence)."""

from __future__ import annotations

import pickle
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "bench_replay.py"


def _run(*args: str) -> str:
    return subprocess.run([sys.executable, str(SCRIPT), *args], check=True,
                          capture_output=True, text=True, cwd=ROOT).stdout


def test_a_recorded_plan_replays_its_evaluations(tmp_path):
    # the 2D plan: its gradients call evaluate_batch without the nested solve; the
    # recording keeps that flag and the replay makes every evaluation the plan made
    calls = tmp_path / "2d.calls"
    out = _run("record", str(calls), "--mold", "krogh2019-2d", "--ply", "krogh2019-2d")
    made = re.search(r"ok, (\d+) iterations; (\d+) calls, (\d+) evaluations", out)
    assert made, out
    rec = pickle.loads(calls.read_bytes())
    batches = [c for c in rec["calls"] if c[0] == "batch"]
    assert batches and all(len(c) == 5 for c in rec["calls"])
    assert any(not c[4] for c in batches)  # gradient batches by the joint Newton only
    replayed = re.search(r"run 1: (\d+) evaluations", _run("replay", str(calls), "--runs", "1"))
    assert replayed and int(replayed.group(1)) == int(made.group(3))
