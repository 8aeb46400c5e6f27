"""The command line on good input: --version, check, targets, simulate (DESIGN.md §8)."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from flexplan import __version__
from flexplan.cli import app

ROOT = Path(__file__).resolve().parent.parent
MOLDS = ROOT / "molds"
PLIES = ROOT / "plies"
KITS = [
    ("krogh2019-2d", "krogh2019-2d"),
    ("krogh2019-3d", "krogh2019-ex1"),
    ("krogh2019-3d", "krogh2019-ex2"),
    ("flat-parallelogram", "krogh2019-validation"),
    ("dome", "dome-3x3"),
    ("dome", "dome-4x4"),
    ("gentle", "gentle-6x4"),
    ("gentle", "gentle-3x2"),
    ("saddle", "saddle-3x2"),
]
KIT_IDS = [ply for _, ply in KITS]
#: Lift of the gripper positions above their targets in the simulate tests [m].
LIFT = 0.04


def invoke(*args: str, stdin: str | bytes | None = None) -> tuple[int, str, str]:
    result = CliRunner().invoke(app, list(args), input=stdin)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise AssertionError(f"exception escaped the CLI: {result.exception!r}")
    return result.exit_code, result.stdout, result.stderr


def kit_args(mold: str, ply: str) -> list[str]:
    return [str(MOLDS / f"{mold}.yaml"), "--ply", str(PLIES / f"{ply}.yaml")]


def targets_doc(mold: str, ply: str) -> dict[str, Any]:
    code, out, err = invoke("targets", *kit_args(mold, ply))
    assert code == 0, err
    return json.loads(out)


def lifted(targets: dict[str, list[float]], is_2d: bool) -> dict[str, list[float]]:
    """Gripper positions ``LIFT`` above the targets, drawn 1 % towards their centroid."""
    pts = np.array(list(targets.values()))
    centre = pts.mean(axis=0)
    out = {}
    for gid, p in zip(targets, pts, strict=True):
        q = centre + 0.99 * (p - centre) + [0.0, 0.0, LIFT]
        if is_2d:
            q[1] = 0.0
        out[gid] = q.tolist()
    return out


def test_version() -> None:
    code, out, _ = invoke("--version")
    assert code == 0
    assert out == f"flexplan {__version__}\n"


def test_the_version_is_the_installed_distributions() -> None:
    """``flexplan/_version.py`` is where ``pyproject.toml`` reads the version from: the
    package's and the installed metadata's agree, and the package does not need
    ``importlib.metadata`` (~50 ms of a process) to know it."""
    from importlib.metadata import version

    assert __version__ == version("flexplan")
    proc = subprocess.run([sys.executable, "-c", "import sys, flexplan; "
                           "print('importlib.metadata' in sys.modules)"],
                          capture_output=True, text=True, timeout=60, check=True)
    assert proc.stdout.strip() == "False"


def test_version_as_a_process() -> None:
    proc = subprocess.run([sys.executable, "-m", "flexplan.cli", "--version"],
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"flexplan {__version__}"
    assert proc.stderr == ""


def test_no_arguments_shows_help() -> None:
    result = CliRunner().invoke(app, [])
    assert "check" in result.output and "targets" in result.output


def test_help_names_the_plot_extra() -> None:
    # rich markup would read "[plot]" as a tag and print "flexplan" alone
    for cmd in ("plot", "report"):
        code, out, _ = invoke(cmd, "--help")
        assert code == 0
        assert "flexplan[plot]" in out


@pytest.mark.parametrize(("mold", "ply"), KITS, ids=KIT_IDS)
def test_check_every_kit(mold: str, ply: str) -> None:
    code, out, err = invoke("check", *kit_args(mold, ply))
    assert code == 0, err
    lines = out.splitlines()
    assert lines[-1] == "ok"
    doc = targets_doc(mold, ply)
    for gid, (x, y, z) in doc["targets"].items():
        assert f"  {gid:<6} [{x:.4f}, {y:.4f}, {z:.4f}] m" in lines
    assert any(line.startswith("max shear ") for line in lines)


@pytest.mark.parametrize(("mold", "ply"), KITS, ids=KIT_IDS)
def test_targets_document(mold: str, ply: str) -> None:
    """DESIGN.md §8: targets {id: [x, y, z]}, cell_shear_deg {cell: angle}, the net."""
    doc = targets_doc(mold, ply)
    ids = list(doc["targets"])
    assert all(re.fullmatch(r"g\d+_\d+", g) for g in ids)
    for p in doc["targets"].values():
        assert len(p) == 3 and all(isinstance(v, float) and math.isfinite(v) for v in p)
    nx = max(int(g[1:].split("_")[0]) for g in ids)
    ny = max(int(g.split("_")[1]) for g in ids)
    assert len(ids) == nx * ny
    assert len(doc["cell_shear_deg"]) == (nx - 1) * (ny - 1)
    assert all(re.fullmatch(r"c\d+_\d+", c) for c in doc["cell_shear_deg"])
    if ny == 1:
        assert all(p[1] == 0.0 for p in doc["targets"].values())
    if doc["method"] == "kinematic":
        net = doc["net"]
        nodes = np.array(net["nodes"], dtype=float)
        assert nodes.shape == (len(net["u"]), len(net["v"]), 3) or nodes.shape == (
            len(net["v"]), len(net["u"]), 3)
        assert np.all(np.isfinite(nodes))
    else:
        assert "net" not in doc


def test_targets_no_net() -> None:
    code, out, _ = invoke("targets", *kit_args("krogh2019-3d", "krogh2019-ex1"), "--no-net")
    assert code == 0
    doc = json.loads(out)
    assert "net" not in doc
    assert doc["targets"] == targets_doc("krogh2019-3d", "krogh2019-ex1")["targets"]


def test_targets_output_file_equals_stdout(tmp_path: Path) -> None:
    code, stdout, _ = invoke("targets", *kit_args("krogh2019-3d", "krogh2019-ex2"))
    assert code == 0
    out = tmp_path / "targets.json"
    code, printed, err = invoke("targets", *kit_args("krogh2019-3d", "krogh2019-ex2"),
                                "-o", str(out))
    assert code == 0, err
    assert printed == ""
    assert out.read_text(encoding="utf-8") == stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["targets.json"]  # no leftovers


def test_targets_output_replaces_an_existing_file(tmp_path: Path) -> None:
    out = tmp_path / "targets.json"
    out.write_text("old\n")
    code, _, _ = invoke("targets", *kit_args("krogh2019-3d", "krogh2019-ex1"), "-o", str(out))
    assert code == 0
    assert "targets" in json.loads(out.read_text())


def test_targets_dash_output_is_stdout() -> None:
    code, out, _ = invoke("targets", *kit_args("saddle", "saddle-3x2"), "-o", "-")
    assert code == 0
    assert json.loads(out) == targets_doc("saddle", "saddle-3x2")


def test_ply_from_stdin() -> None:
    ply = (PLIES / "krogh2019-ex1.yaml").read_text(encoding="utf-8")
    code, out, err = invoke("targets", str(MOLDS / "krogh2019-3d.yaml"), "--ply", "-",
                            stdin=ply)
    assert code == 0, err
    assert json.loads(out) == targets_doc("krogh2019-3d", "krogh2019-ex1")


def test_mold_from_stdin_check() -> None:
    mold = (MOLDS / "krogh2019-3d.yaml").read_bytes()
    code, out, err = invoke("check", "-", "--ply", str(PLIES / "krogh2019-ex1.yaml"),
                            stdin=mold)
    assert code == 0, err
    assert out.splitlines()[-1] == "ok"


# --------------------------------------------------------------------------- simulate


def simulate_doc(mold: str, ply: str, *extra: str, stdin: str | None = None,
                 positions: dict[str, list[float]] | None = None,
                 tmp: Path | None = None) -> dict[str, Any]:
    is_2d = ply == "krogh2019-2d"
    pos = positions or lifted(targets_doc(mold, ply)["targets"], is_2d)
    if stdin is None:
        assert tmp is not None
        path = tmp / "pos.json"
        path.write_text(json.dumps(pos))
        args = ["--grippers", str(path)]
    else:
        args = ["--grippers", "-"]
    code, out, err = invoke("simulate", *kit_args(mold, ply), *args, *extra, stdin=stdin)
    assert code == 0, err
    return json.loads(out)


def check_simulate_doc(doc: dict[str, Any], ids: list[str]) -> None:
    """Cables (kind, ends, H, >= 20 points [x, y, z]) and the contact report."""
    assert doc["cables"]
    for c in doc["cables"]:
        assert c["kind"] in ("edge", "diagonal")
        assert len(c["ends"]) == 2
        assert all(e in ids or re.fullmatch(r"front\d+|crossover", e) for e in c["ends"])
        assert c["H"] is None or math.isfinite(c["H"])
        pts = np.array(c["points"], dtype=float)
        assert pts.ndim == 2 and pts.shape[0] >= 20 and pts.shape[1] == 3
        assert np.all(np.isfinite(pts))
    contact = doc["contact"]
    for key in ("segments", "segment_details", "fronts", "penetration_sum_m",
                "max_penetration_m", "placed", "next_state"):
        assert key in contact
    assert isinstance(contact["segments"], int)
    assert set(doc["reactions_N"]) == set(ids) == set(doc["tilt_deg"])


@pytest.mark.parametrize(("mold", "ply"), [KITS[0], KITS[1], KITS[2], KITS[3]],
                         ids=KIT_IDS[:4])
def test_simulate_kits(tmp_path: Path, mold: str, ply: str) -> None:
    doc = simulate_doc(mold, ply, tmp=tmp_path)
    ids = list(targets_doc(mold, ply)["targets"])
    check_simulate_doc(doc, ids)
    edges = [c for c in doc["cables"] if c["kind"] == "edge"]
    assert len(edges) >= len(ids) - 1
    if ply != "krogh2019-2d":
        assert any(c["kind"] == "diagonal" for c in doc["cables"])


def test_simulate_cable_ends_are_the_grippers(tmp_path: Path) -> None:
    pos = lifted(targets_doc("krogh2019-3d", "krogh2019-ex1")["targets"], False)
    doc = simulate_doc("krogh2019-3d", "krogh2019-ex1", positions=pos, tmp=tmp_path)
    for c in doc["cables"]:
        for end, point in zip(c["ends"], (c["points"][0], c["points"][-1]), strict=True):
            if end in pos:
                np.testing.assert_allclose(point, pos[end], atol=1e-9)


def test_simulate_positions_from_stdin(tmp_path: Path) -> None:
    pos = lifted(targets_doc("krogh2019-3d", "krogh2019-ex1")["targets"], False)
    from_file = simulate_doc("krogh2019-3d", "krogh2019-ex1", positions=pos, tmp=tmp_path)
    from_stdin = simulate_doc("krogh2019-3d", "krogh2019-ex1", positions=pos,
                              stdin=json.dumps(pos))
    assert from_stdin == from_file


def test_simulate_output_file(tmp_path: Path) -> None:
    pos = lifted(targets_doc("krogh2019-3d", "krogh2019-ex1")["targets"], False)
    (tmp_path / "pos.json").write_text(json.dumps(pos))
    out = tmp_path / "state.json"
    code, printed, err = invoke("simulate", *kit_args("krogh2019-3d", "krogh2019-ex1"),
                                "--grippers", str(tmp_path / "pos.json"), "-o", str(out))
    assert code == 0, err
    assert printed == ""
    check_simulate_doc(json.loads(out.read_text()), list(pos))


def test_simulate_contact_state_round_trip(tmp_path: Path) -> None:
    """The ply lowered onto the mold: its next_state goes back in with --contact."""
    targets = targets_doc("krogh2019-3d", "krogh2019-ex1")["targets"]
    pos = lifted(targets, False)
    pos["g1_1"] = [targets["g1_1"][0], targets["g1_1"][1], targets["g1_1"][2] + 1e-4]
    first = simulate_doc("krogh2019-3d", "krogh2019-ex1", positions=pos, tmp=tmp_path)
    state = first["contact"]["next_state"]
    assert "g1_1" in state["placed"]
    (tmp_path / "state.json").write_text(json.dumps(state))
    second = simulate_doc("krogh2019-3d", "krogh2019-ex1", "--contact",
                          str(tmp_path / "state.json"), positions=pos, tmp=tmp_path)
    assert second["contact_state"] == state
    check_simulate_doc(second, list(targets))
