"""End to end: ``flexplan plan`` writes the controller contract of DESIGN.md §8 and README.

The drapes here use the linear strategy (straight-line gripper paths, paper Secs. 3.2 and
5.2) with loosened quality thresholds, so that every file of a feasible plan is written
quickly; the contract does not depend on the strategy.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flexplan import __version__
from flexplan.cli import app
from flexplan.config import load_problem
from flexplan.pipeline import SETPOINT_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
LOOSE = """quality:
  max_contact_segments: 10
  max_bridging_gap: 0.05
  max_penetration: 0.05
  max_target_error: 0.05
"""
CASES = {
    "2d": ("molds/krogh2019-2d.yaml", "plies/krogh2019-2d.yaml"),
    "ex1": ("molds/krogh2019-3d.yaml", "plies/krogh2019-ex1.yaml"),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def planned(request, tmp_path_factory):
    mold, ply = (str(ROOT / p) for p in CASES[request.param])
    tmp = tmp_path_factory.mktemp(request.param)
    settings = tmp / "loose.yaml"
    settings.write_text(LOOSE)
    out = tmp / "out"
    res = CliRunner().invoke(app, ["plan", mold, "--ply", ply, "-o", str(out), "--strategy",
                                   "linear", "--settings", str(settings), "--json", "--quiet"])
    return request.param, mold, ply, settings, out, res


def test_exit_code_and_json_summary(planned):
    res = planned[5]
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)  # one JSON object, nothing else on stdout
    assert summary["status"] == "ok"
    for key in ("iterations", "max_target_error_mm", "drape_duration_s", "planning_time_s"):
        assert key in summary


def test_output_files(planned):
    out = planned[4]
    plan = json.loads((out / "plan.json").read_text())
    ids = [g["id"] for g in plan["grippers"]]
    assert sorted(p.name for p in out.iterdir()) == ["plan.json", "setpoints", "setpoints.json",
                                                     "targets.json"]
    assert sorted(p.name for p in (out / "setpoints").iterdir()) == sorted(f"{i}.csv"
                                                                           for i in ids)


def test_plan_json_keys(planned):
    name, mold, ply, settings, out, _ = planned
    plan = json.loads((out / "plan.json").read_text())
    for key in ("status", "flexplan_version", "input_sha256", "seed_gripper", "grippers",
                "waypoints", "quality", "trajectory", "settings", "timing"):
        assert key in plan
    assert plan["flexplan_version"] == __version__
    digest = hashlib.sha256()
    for path in (mold, ply, settings):
        digest.update(hashlib.sha256(Path(path).read_bytes()).digest())
    assert plan["input_sha256"] == digest.hexdigest()
    for g in plan["grippers"]:
        assert set(g) >= {"id", "index", "start", "target", "final", "target_error_m"}
        i, j = g["index"]
        assert g["id"] == f"g{i}_{j}"
        assert g["target_error_m"] == pytest.approx(
            float(np.linalg.norm(np.subtract(g["final"], g["target"]))), abs=1e-15)
    w0 = plan["waypoints"][0]
    assert w0["k"] == 0 and w0["phase"] == "start"
    for w in plan["waypoints"]:
        assert set(w) >= {"k", "phase", "positions", "placed", "contact_segments", "objective"}
    assert set(plan["quality"]) >= {"max_target_error_m", "max_contact_segments",
                                    "max_bridging_gap_m", "max_penetration_m", "max_tilt_deg",
                                    "iterations"}
    tr = plan["trajectory"]
    assert set(tr) >= {"duration_s", "rate_hz", "mode", "limits", "waypoint_times_s"}
    assert set(tr["limits"]) == {"v_max", "a_max", "j_max"}
    assert len(tr["waypoint_times_s"]) == len(plan["waypoints"])
    assert np.all(np.diff(tr["waypoint_times_s"]) >= 0)
    # the path keys of the README contract (session 2): what the stream was verified against
    assert set(tr) >= {"duration_lower_bound_s", "deviation_tol_m", "simplification_tol_m",
                       "path_waypoints", "exact_waypoints", "waypoint_deviation_m",
                       "max_path_deviation_m"}
    K = len(plan["waypoints"])
    assert tr["duration_lower_bound_s"] <= tr["duration_s"] * (1 + 1e-9)
    # a straight stream follows the polyline exactly with a jerk limit on top of the exact
    # v/a-limited traversal's limits: never faster (the jerk-limited lower bound may exceed
    # the traversal, which has no jerk limit)
    assert tr["drape_duration_s"] == pytest.approx(
        tr["waypoint_times_s"][-1] - tr["waypoint_times_s"][0], abs=1e-9)
    if tr["mode"] == "straight":
        assert tr["drape_duration_s"] >= tr["polyline_traversal_s"] * (1 - 1e-9)
    assert 0.0 <= tr["simplification_tol_m"] <= tr["deviation_tol_m"]
    for key in ("path_waypoints", "exact_waypoints"):
        ks = tr[key]
        assert ks == sorted(set(ks)) and ks[0] == 0 and ks[-1] == K - 1, key
    assert set(tr["exact_waypoints"]) <= set(tr["path_waypoints"])
    assert len(tr["waypoint_deviation_m"]) == K
    assert max(tr["waypoint_deviation_m"]) <= tr["deviation_tol_m"] * (1 + 1e-9) + 1e-12
    assert 0.0 <= tr["max_path_deviation_m"] <= tr["deviation_tol_m"] * (1 + 1e-9) + 1e-12
    if tr["mode"] == "straight":
        assert tr["exact_waypoints"] == list(range(K))
    if name == "2d":
        assert plan["seed_gripper"] is None  # the 2D seed is a mold point (Sec. 4.1)
    else:
        assert plan["seed_gripper"] == "g1_1"


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_setpoint_streams(planned):
    """Header, one time base, start and end at rest, waypoints reached at their times,
    and the limits respected by finite differences of the files as written."""
    out = planned[4]
    plan = json.loads((out / "plan.json").read_text())
    tr = plan["trajectory"]
    dt = 1.0 / tr["rate_hz"]
    times = None
    for g in plan["grippers"]:
        header, data = _read_csv(out / "setpoints" / f"{g['id']}.csv")
        assert header == list(SETPOINT_COLUMNS)
        t = data[:, 0]
        if times is None:
            times = t
        np.testing.assert_array_equal(t, times)
        np.testing.assert_allclose(np.diff(t), dt, atol=1e-9)
        assert t[0] == 0.0 and t[-1] == pytest.approx(tr["duration_s"], abs=1e-9)
        np.testing.assert_allclose(data[[0, -1], 4:], 0.0, atol=1e-12)
        np.testing.assert_allclose(data[0, 1:4], g["start"], atol=1e-12)
        np.testing.assert_allclose(data[-1, 1:4], g["final"], atol=1e-12)
        for w, tw in zip(plan["waypoints"], tr["waypoint_times_s"], strict=True):
            k = round(tw / dt)
            np.testing.assert_allclose(data[k, 1:4], w["positions"][g["id"]], atol=1e-9)
        pos = data[:, 1:4]
        v = np.diff(pos, axis=0) / dt
        a = np.diff(v, axis=0) / dt
        vmax, amax = np.array(tr["limits"]["v_max"]), np.array(tr["limits"]["a_max"])
        assert np.all(np.abs(v) <= vmax * (1 + 1e-6) + 1e-9)
        assert np.all(np.abs(a) <= amax * (1 + 1e-3) + 1e-6)


def test_setpoints_json_matches_csv(planned):
    out = planned[4]
    doc = json.loads((out / "setpoints.json").read_text())
    assert doc["columns"] == list(SETPOINT_COLUMNS)
    for gid, rows in doc["grippers"].items():
        _, data = _read_csv(out / "setpoints" / f"{gid}.csv")
        np.testing.assert_allclose(np.asarray(rows), data[:, 1:], atol=1e-12)
        np.testing.assert_allclose(doc["t"], data[:, 0], atol=1e-9)


def test_targets_json(planned):
    _, mold, ply, _, out, _ = planned
    doc = json.loads((out / "targets.json").read_text())
    plan = json.loads((out / "plan.json").read_text())
    for g in plan["grippers"]:
        np.testing.assert_allclose(doc["targets"][g["id"]], g["target"], atol=0)
    problem = load_problem(mold, ply)
    assert len(doc["cell_shear_deg"]) == len(problem.ply.grid.cells)
    assert all(math.isfinite(v) for v in doc["cell_shear_deg"].values())


def test_same_inputs_give_identical_files(planned, tmp_path):
    """Determinism: apart from ``timing``, a second run writes byte-identical files."""
    _, mold, ply, settings, out, _ = planned
    out2 = tmp_path / "again"
    res = CliRunner().invoke(app, ["plan", mold, "--ply", ply, "-o", str(out2), "--strategy",
                                   "linear", "--settings", str(settings), "--quiet"])
    assert res.exit_code == 0
    for path in sorted(out.rglob("*")):
        if path.is_dir():
            continue
        rel = path.relative_to(out)
        a, b = path.read_bytes(), (out2 / rel).read_bytes()
        if rel.name == "plan.json":
            da, db = json.loads(a), json.loads(b)
            da.pop("timing"), db.pop("timing")
            assert da == db
        else:
            assert a == b, rel


def test_infeasible_plan_writes_diagnostics_but_no_setpoints(tmp_path):
    """Exit 3: the 2D linear drape of Fig. 9 makes a second contact segment."""
    mold, ply = (str(ROOT / p) for p in CASES["2d"])
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["plan", mold, "--ply", ply, "-o", str(out), "--strategy",
                                   "linear", "--quiet"])
    assert res.exit_code == 3
    assert sorted(p.name for p in out.iterdir()) == ["plan.json", "targets.json"]
    plan = json.loads((out / "plan.json").read_text())
    assert plan["status"] == "infeasible"
    assert plan["trajectory"] is None
    assert "contact segments" in plan["reason"]


def test_invalid_input_writes_nothing(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nsurface: {kind: polynomial, terms: {'z': 1}, domain: {x: [0, 1]}}\n")
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["plan", str(bad), "--ply", str(ROOT / CASES["2d"][1]), "-o",
                                   str(out)])
    assert res.exit_code == 2
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [bad]


def test_optimized_plan_reports_its_step_method(tmp_path):
    # step_method "auto" (the default): the 2D kit's linearized plan is ok, so it is the
    # one written; the summary, plan.json's diagnostics and settings say so
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["plan", str(ROOT / "molds/krogh2019-2d.yaml"), "--ply",
                                   str(ROOT / "plies/krogh2019-2d.yaml"), "-o", str(out),
                                   "--json", "--quiet"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["step_method"] == "linearized"
    assert summary["earlier_attempts"] == 0
    plan = json.loads((out / "plan.json").read_text())
    assert plan["diagnostics"]["earlier_attempts"] == []
    # which closed form made the plan (the kernel's round-off is another path)
    from flexplan.cable import beam

    assert plan["diagnostics"]["compiled_kernel"] is beam.USE_COMPILED
    assert plan["settings"]["optimization_initial"]["step_method"] == "auto"
    assert plan["settings"]["optimization"]["step_method"] == "linearized"


def test_plans_side_by_side_or_in_turn_write_the_same_plan(tmp_path):
    # --workers 1: step_method auto's plans in turn, in this process; the default (one
    # per core, at most 2) may run the next plan beside the first: the same files
    docs = []
    for extra in ([], ["--workers", "1"], ["--workers", "2"]):
        out = tmp_path / f"out{len(docs)}"
        res = CliRunner().invoke(app, ["plan", str(ROOT / "molds/krogh2019-2d.yaml"),
                                       "--ply", str(ROOT / "plies/krogh2019-2d.yaml"),
                                       "-o", str(out), "--quiet", *extra])
        assert res.exit_code == 0, res.output
        doc = json.loads((out / "plan.json").read_text())
        doc.pop("timing")
        docs.append(doc)
        assert (out / "setpoints.json").read_bytes() == (
            tmp_path / "out0" / "setpoints.json").read_bytes()
    assert docs[0] == docs[1] == docs[2]
    out = tmp_path / "never"
    res = CliRunner().invoke(app, ["plan", str(ROOT / "molds/krogh2019-2d.yaml"), "--ply",
                                   str(ROOT / "plies/krogh2019-2d.yaml"), "-o", str(out),
                                   "--workers", "0"])
    assert res.exit_code == 2 and not out.exists()
    assert "--workers" in res.output
