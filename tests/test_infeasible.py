"""Infeasible or hard drapes end with exit 3 and say which criterion failed when; an
interrupted plan leaves no output folder (issue 9)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from flexplan.cli import app

ROOT = Path(__file__).resolve().parents[1]


def _ply_variant(tmp_path: Path, ply: str, change) -> Path:
    doc = yaml.safe_load((ROOT / ply).read_text())
    change(doc)
    out = tmp_path / Path(ply).name
    out.write_text(yaml.safe_dump(doc))
    return out


def _plan(mold: str, ply: Path, out: Path):
    return CliRunner().invoke(app, ["plan", str(ROOT / mold), "--ply", str(ply), "-o",
                                    str(out), "--quiet"])


def _expect_infeasible(res, out: Path, *words: str) -> dict:
    assert res.exit_code == 3, res.output
    assert sorted(p.name for p in out.iterdir()) == ["plan.json", "targets.json"]
    plan = json.loads((out / "plan.json").read_text())
    assert plan["status"] == "infeasible"
    for w in words:
        assert w in plan["reason"], plan["reason"]
    return plan


def test_target_beyond_the_tilt_limit(tmp_path):
    """The 2D mold of Eq. (7) is 51 deg steep where gripper (1,1) lands: with the paper's
    40 deg bellow limit the target cannot be reached."""
    ply = _ply_variant(tmp_path, "plies/krogh2019-2d.yaml",
                       lambda d: d["grippers"].update(max_tilt_deg=40))
    res = _plan("molds/krogh2019-2d.yaml", ply, tmp_path / "out")
    plan = _expect_infeasible(res, tmp_path / "out", "g1_1", "tilt limit", "iteration 0")
    assert plan["quality"]["iterations"] == 0


def test_locking_angle_exceeded(tmp_path):
    """Example 2's net shears by about 23 deg: a 15 deg locking angle is passed."""
    ply = _ply_variant(tmp_path, "plies/krogh2019-ex2.yaml",
                       lambda d: d["material"].update(locking_angle_deg=15))
    res = _plan("molds/krogh2019-3d.yaml", ply, tmp_path / "out")
    plan = _expect_infeasible(res, tmp_path / "out", "iteration 0")
    assert "tilt limit" in plan["reason"] or "locking angle" in plan["reason"]


def test_iteration_budget_ends_a_hard_drape(tmp_path):
    """A drape that cannot finish within its iteration budget (a setting) stops there."""
    ply = _ply_variant(tmp_path, "plies/krogh2019-2d.yaml",
                       lambda d: d["optimization"].update(max_iterations=3))
    res = _plan("molds/krogh2019-2d.yaml", ply, tmp_path / "out")
    plan = _expect_infeasible(res, tmp_path / "out", "iteration budget of 3",
                              "never reached the mold")
    assert len(plan["waypoints"]) == 4


def test_wall_clock_budget_ends_a_hard_drape(tmp_path):
    ply = _ply_variant(tmp_path, "plies/krogh2019-ex1.yaml",
                       lambda d: d["optimization"].update(max_wall_time=0.5))
    res = _plan("molds/krogh2019-3d.yaml", ply, tmp_path / "out")
    _expect_infeasible(res, tmp_path / "out", "wall-clock budget of 0.5 s")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interruption_leaves_no_output(tmp_path, sig):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "flexplan.cli", "plan", str(ROOT / "molds/krogh2019-3d.yaml"),
           "--ply", str(ROOT / "plies/krogh2019-ex2.yaml"), "-o", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    # well inside Example 2's optimized drape (~10-20 s; Example 1's, ~3 s since session
    # 31, could finish first)
    time.sleep(3.0)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert b"Traceback" not in stderr
    assert stderr.decode().count("\n") == 1 and "interrupted" in stderr.decode()
    assert list(tmp_path.iterdir()) == []  # neither the folder nor a temporary one


def test_mold_too_curved_for_the_grid(tmp_path):
    """A tight dome (radius 0.1 m) under a 3x3 grid at 150 mm: the outer targets sit on
    slopes the bellows cannot follow (or the net shears past the locking angle, or leaves
    the mold): the drape is refused at iteration 0 with the criterion named."""
    mold = tmp_path / "tight-dome.yaml"
    mold.write_text(yaml.safe_dump({
        "name": "tight-dome",
        "surface": {"kind": "polynomial",
                    "terms": {"1": -0.75, "x": 3.0, "y": 3.0, "x^2": -5.0, "y^2": -5.0},
                    "domain": {"x": [-0.2, 0.8], "y": [-0.2, 0.8]}}}))
    ply = _ply_variant(tmp_path, "plies/dome-3x3.yaml", lambda d: None)
    res = CliRunner().invoke(app, ["plan", str(mold), "--ply", str(ply), "-o",
                                   str(tmp_path / "out"), "--quiet"])
    if res.exit_code == 2:  # the net left the mold: an input the kit cannot drape
        assert "leaves the mold" in res.output or "leave" in res.output
        return
    plan = _expect_infeasible(res, tmp_path / "out", "iteration 0")
    assert "tilt limit" in plan["reason"] or "locking angle" in plan["reason"]
