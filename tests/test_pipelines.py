"""Shell pipelines: ``-`` for standard input, JSON on stdout, messages on stderr, --quiet,
and the example scripts in ``examples/`` run with bash in a temporary folder."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MOLD_2D = ROOT / "molds" / "krogh2019-2d.yaml"
PLY_2D = ROOT / "plies" / "krogh2019-2d.yaml"
BAD_PLY = ROOT / "tests" / "inputs" / "bad" / "ply-ei-zero.yaml"
RELAXED = "quality: {max_contact_segments: 10, max_bridging_gap: 0.01, max_penetration: 0.01}\n"
#: The example scripts' lift of the grippers above their targets [m].
LIFT_M = 0.030


def targets_of(mold: Path, ply: Path) -> dict[str, list[float]]:
    """Target points {id: [x, y, z]} [m], computed in this process."""
    from flexplan.config import load_problem
    from flexplan.targets import compute_targets

    t = compute_targets(load_problem(mold, ply))
    return {gid: [float(v) for v in t.points[k]] for k, gid in enumerate(t.ids)}


def flexplan(*args: str, stdin: str | None = None, cwd: Path | None = None
             ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "flexplan.cli", *args], input=stdin,
                          capture_output=True, text=True, timeout=120, cwd=cwd)


@pytest.fixture(scope="module")
def script_env() -> dict[str, str]:
    """Environment in which ``flexplan`` and ``python3`` are this interpreter's."""
    bindir = Path(sys.executable).parent
    if shutil.which("flexplan", path=str(bindir)) is None or shutil.which("bash") is None:
        pytest.skip("needs bash and the flexplan console script next to the interpreter")
    return {**os.environ, "PATH": f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}",
            "FLEXPLAN": str(bindir / "flexplan"), "PYTHON": sys.executable}


def run_script(name: str, *args: str, env: dict[str, str], cwd: Path
               ) -> subprocess.Popen[str]:
    return subprocess.Popen(["bash", str(ROOT / "examples" / name), *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


# --------------------------------------------------------------------------- stdin


def test_check_reads_the_mold_from_stdin() -> None:
    done = flexplan("check", "-", "--ply", str(PLY_2D), stdin=MOLD_2D.read_text())
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "ok"


def test_targets_reads_the_ply_from_stdin_and_prints_json() -> None:
    done = flexplan("targets", str(MOLD_2D), "--ply", "-", "--no-net",
                    stdin=PLY_2D.read_text())
    assert done.returncode == 0, done.stderr
    assert set(json.loads(done.stdout)["targets"]) == {"g1_1", "g2_1", "g3_1"}
    assert done.stderr == ""


def test_simulate_reads_the_grippers_from_stdin() -> None:
    targets = targets_of(MOLD_2D, PLY_2D)
    pos = {gid: [x, y, z + LIFT_M] for gid, (x, y, z) in targets.items()}
    done = flexplan("simulate", str(MOLD_2D), "--ply", str(PLY_2D), "--grippers", "-",
                    stdin=json.dumps(pos))
    assert done.returncode == 0, done.stderr
    assert {c["cable"] for c in json.loads(done.stdout)["cables"]} == {"g1_1-g2_1",
                                                                       "g2_1-g3_1"}


def test_invalid_input_on_stdin_is_one_message_on_stderr() -> None:
    done = flexplan("check", str(MOLD_2D), "--ply", "-", stdin=BAD_PLY.read_text())
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.count("\n") == 1
    assert done.stderr.startswith("flexplan: error: <stdin>: material.EI:")


# --------------------------------------------------------------------------- example scripts


def test_targets_to_simulate_script(tmp_path: Path, script_env: dict[str, str]) -> None:
    proc = run_script("targets_to_simulate.sh", str(MOLD_2D), str(PLY_2D), env=script_env,
                      cwd=tmp_path)
    bad = run_script("targets_to_simulate.sh", str(MOLD_2D), str(BAD_PLY), env=script_env,
                     cwd=tmp_path)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    state = json.loads(out)
    targets = targets_of(MOLD_2D, PLY_2D)
    first = next(c for c in state["cables"] if c["cable"] == "g1_1-g2_1")
    assert first["points"][0][2] == pytest.approx(targets["g1_1"][2] + LIFT_M, abs=1e-9)
    assert first["points"][-1][2] == pytest.approx(targets["g2_1"][2] + LIFT_M, abs=1e-9)
    out, err = bad.communicate(timeout=120)
    assert bad.returncode == 2
    assert out == ""
    assert err.count("flexplan: error:") == 1, "a bad input stops the pipe with one message"
    assert list(tmp_path.iterdir()) == []


STUB = """#!/usr/bin/env bash
# a stand-in for flexplan: prints a canned --json summary and exits with a canned code
printf '%s\\n' "$*" > "$(dirname "$0")/args.txt"
[ -n "$STUB_SUMMARY" ] && printf '%s\\n' "$STUB_SUMMARY"
[ -n "$STUB_MESSAGE" ] && printf '%s\\n' "$STUB_MESSAGE" >&2
exit "$STUB_CODE"
"""


@pytest.mark.parametrize(("summary", "code", "want_code", "want_out"), [
    ({"status": "ok", "reason": "", "max_target_error_mm": 0.4}, 0, 0,
     "status ok  max target error 0.40 mm"),
    ({"status": "infeasible", "reason": "gap 3.4 mm > 3.0 mm", "max_target_error_mm": 1.25},
     3, 3, "status infeasible  max target error 1.25 mm  (gap 3.4 mm > 3.0 mm)"),
    (None, 2, 2, ""),
    (None, 1, 1, ""),
    (None, 130, 130, ""),
])
def test_plan_filter_script_filters_the_summary(tmp_path: Path, script_env: dict[str, str],
                                                summary: dict | None, code: int,
                                                want_code: int, want_out: str) -> None:
    stub = tmp_path / "bin" / "flexplan"
    stub.parent.mkdir()
    stub.write_text(STUB, encoding="utf-8")
    stub.chmod(0o755)
    env = {**script_env, "FLEXPLAN": str(stub), "STUB_CODE": str(code),
           "STUB_SUMMARY": json.dumps(summary) if summary else "",
           "STUB_MESSAGE": "" if summary else "flexplan: error: something"}
    proc = run_script("plan_filter.sh", "m.yaml", "p.yaml", "out", "--strategy", "linear",
                      env=env, cwd=tmp_path)
    out, err = proc.communicate(timeout=30)
    assert (proc.returncode, out.strip()) == (want_code, want_out), err
    args = (stub.parent / "args.txt").read_text(encoding="utf-8").split()
    assert args == ["plan", "m.yaml", "--ply", "p.yaml", "-o", "out", "--json", "--quiet",
                    "--strategy", "linear"]
    usage = run_script("plan_filter.sh", "m.yaml", env=env, cwd=tmp_path)
    _, err = usage.communicate(timeout=30)
    assert usage.returncode == 2 and err.startswith("usage:")


@pytest.mark.slow
def test_plan_filter_script_on_real_plans(tmp_path: Path, script_env: dict[str, str]) -> None:
    settings = tmp_path / "relaxed.yaml"
    settings.write_text(RELAXED, encoding="utf-8")
    infeasible = run_script("plan_filter.sh", str(MOLD_2D), str(PLY_2D), "out-inf",
                            "--strategy", "linear", env=script_env, cwd=tmp_path)
    ok = run_script("plan_filter.sh", str(MOLD_2D), str(PLY_2D), "out-ok", "--strategy",
                    "linear", "--settings", str(settings), env=script_env, cwd=tmp_path)
    out, err = infeasible.communicate(timeout=120)
    assert infeasible.returncode == 3, err
    assert err == "", "--quiet: no message on stderr"
    assert out.startswith("status infeasible  max target error ")
    assert (tmp_path / "out-inf" / "plan.json").is_file()
    out, err = ok.communicate(timeout=120)
    assert ok.returncode == 0, err
    assert out.strip() == "status ok  max target error 0.00 mm"
    assert (tmp_path / "out-ok" / "setpoints.json").is_file()
    bad = run_script("plan_filter.sh", str(MOLD_2D), str(BAD_PLY), "out-bad", env=script_env,
                     cwd=tmp_path)
    out, err = bad.communicate(timeout=120)
    assert bad.returncode == 2 and out == "" and "material.EI" in err
    assert not (tmp_path / "out-bad").exists()


def test_scripts_pass_bash_syntax_check() -> None:
    for script in sorted((ROOT / "examples").glob("*.sh")):
        done = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
        assert done.returncode == 0, (script.name, done.stderr)
        assert os.access(script, os.X_OK), f"{script.name} is not executable"
