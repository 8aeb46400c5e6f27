"""Figures of a plan folder (``flexplan plot``, ``plan --plots``): every kind, real PNGs.

The folders are the linear (straight-line) drapes of the 2D strip (paper Sec. 3.2,
Fig. 9) and of 3D Example 1 (Sec. 5.3): both plan in a few seconds. They are infeasible
(several contact segments, as the paper says of Fig. 9), so the setpoint figures get a
copy of each folder with streams added by ``flexplan.timing.parametrize``, written the
way ``flexplan.pipeline`` writes them.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flexplan.config import load_problem
from flexplan.pipeline import run_plan
from flexplan.plots.folder import choose_frames, load_folder, parse_iterations
from flexplan.plots.shapes import assemble_cables, coons_patch, patch_shear_deg, resample
from tests.cli_helpers import add_setpoints, invoke

ROOT = Path(__file__).resolve().parent.parent
KIT_2D = (ROOT / "molds" / "krogh2019-2d.yaml", ROOT / "plies" / "krogh2019-2d.yaml")
KIT_EX1 = (ROOT / "molds" / "krogh2019-3d.yaml", ROOT / "plies" / "krogh2019-ex1.yaml")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Pixel sizes the figures must have (width, height): fixed figure size at 100 dpi.
EXPECTED_PX = {
    ("drape", 2): (1100, 430), ("drape", 3): (1350, 480),  # 3D: one row of 3 panels
    ("target_net", 2): (1000, 420), ("target_net", 3): (1300, 560),
    ("paths", 2): (1400, 480), ("paths", 3): (1400, 480),
    ("iterations", 2): (1100, 720), ("iterations", 3): (1100, 720),
    ("setpoints", 2): (1000, 860), ("setpoints", 3): (1000, 860),
}
KINDS = {"drape", "target_net", "paths", "iterations", "setpoints"}


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk (read directly, not via matplotlib)."""
    head = path.read_bytes()[:24]
    assert head[:8] == PNG_SIGNATURE, f"{path} is not a PNG"
    assert head[12:16] == b"IHDR", f"{path}: IHDR is not the first chunk"
    return struct.unpack(">II", head[16:24])


def make_plan(folder: Path, kit: tuple[Path, Path]) -> Path:
    """A linear plan of a kit in ``folder`` (inputs named by absolute path)."""
    run_plan(load_problem(*kit), folder, strategy="linear")
    return folder


@pytest.fixture(scope="module")
def plan_2d(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_plan(tmp_path_factory.mktemp("p2d") / "out", KIT_2D)


@pytest.fixture(scope="module")
def plan_ex1(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_plan(tmp_path_factory.mktemp("pex1") / "out", KIT_EX1)


@pytest.fixture(scope="module")
def timed_2d(plan_2d: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return add_setpoints(plan_2d, tmp_path_factory.mktemp("t2d") / "out")


@pytest.fixture(scope="module")
def timed_ex1(plan_ex1: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return add_setpoints(plan_ex1, tmp_path_factory.mktemp("tex1") / "out")


# --------------------------------------------------------------------------- pure helpers


def test_coons_patch_reproduces_its_four_edges_and_a_plane() -> None:
    rng = np.random.default_rng(6)
    n = 9
    t = np.linspace(0, 1, n)[:, None]
    c = [rng.normal(size=(4, 3)) for _ in range(4)]  # random cubic-ish edges

    def curve(p: np.ndarray) -> np.ndarray:
        return ((1 - t) ** 3 * p[0] + 3 * (1 - t) ** 2 * t * p[1] + 3 * (1 - t) * t**2 * p[2]
                + t**3 * p[3])

    p00, p10, p01, p11 = rng.normal(size=(4, 3))
    bottom = curve(np.array([p00, c[0][1], c[0][2], p10]))
    top = curve(np.array([p01, c[1][1], c[1][2], p11]))
    left = curve(np.array([p00, c[2][1], c[2][2], p01]))
    right = curve(np.array([p10, c[3][1], c[3][2], p11]))
    S = coons_patch(bottom, top, left, right)
    assert S.shape == (n, n, 3)
    np.testing.assert_allclose(S[:, 0], bottom, atol=1e-12)
    np.testing.assert_allclose(S[:, -1], top, atol=1e-12)
    np.testing.assert_allclose(S[0, :], left, atol=1e-12)
    np.testing.assert_allclose(S[-1, :], right, atol=1e-12)
    # Straight edges of a planar parallelogram give the bilinear (here affine) patch.
    a, b = np.array([1.0, 0, 0]), np.array([0.5, 1.0, 0])
    line = lambda p, q: p + t * (q - p)  # noqa: E731
    o = np.zeros(3)
    P = coons_patch(line(o, a), line(b, a + b), line(o, b), line(a, a + b))
    u, v = np.meshgrid(t[:, 0], t[:, 0], indexing="ij")
    np.testing.assert_allclose(P, u[..., None] * a + v[..., None] * b, atol=1e-12)


def test_patch_shear_of_a_parallelogram_is_its_shear_angle() -> None:
    gamma = np.radians(20.0)  # the validation mold's shear angle (paper Sec. 5.2)
    a = np.array([0.15, 0.0, 0.0])
    b = 0.15 * np.array([np.sin(gamma), np.cos(gamma), 0.0])
    t = np.linspace(0, 1, 7)[:, None]
    patch = coons_patch(t * a, b + t * a, t * b, a + t * b)
    np.testing.assert_allclose(patch_shear_deg(patch), 20.0, atol=1e-9)


def test_resample_is_uniform_in_arc_length() -> None:
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 2, 0]], dtype=float)
    s = np.array([0.0, 1.0, 3.0])
    r = resample(pts, s, 4)
    np.testing.assert_allclose(r, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 2, 0]])


def test_choose_frames_default_spreads_six_with_first_and_last() -> None:
    assert choose_frames(45) == [0, 9, 18, 26, 35, 44]
    assert choose_frames(3) == [0, 1, 2]
    assert choose_frames(45, [44, 1, 12, 12]) == [1, 12, 44]
    with pytest.raises(Exception, match=r"--iterations: 45 is not a waypoint \(0\.\.44\)"):
        choose_frames(45, [45])
    # waypoint numbers with a gap (a recovery event stepped back from 14 to 10)
    ks = [*range(11), *range(15, 30)]
    assert choose_frames(ks, [15, 0]) == [0, 11]
    with pytest.raises(Exception, match=r"12 is not a waypoint \(0\.\.29, with gaps"):
        choose_frames(ks, [12])
    assert parse_iterations("1, 12,24") == [1, 12, 24]
    assert parse_iterations(None) is None
    with pytest.raises(Exception, match="comma-separated"):
        parse_iterations("1;2")


def test_palette_mapping_is_exact_where_pillow_is_not() -> None:
    """White stays white (Pillow's own palette lookup maps it to a near-white grey)."""
    from flexplan.plots.canvas import nearest_index

    rgb = np.array([[[255, 255, 255], [250, 250, 250], [0, 0, 1], [214, 39, 40]]], np.uint8)
    palette = np.array([[0, 0, 0], [255, 255, 255], [252, 252, 252], [214, 39, 40]], np.uint8)
    assert nearest_index(rgb, palette).tolist() == [[1, 2, 0, 3]]


# --------------------------------------------------------------------------- re-simulation


@pytest.mark.parametrize("which", ["plan_2d", "plan_ex1"])
def test_reassembled_cables_keep_their_fabric_length(which: str,
                                                     request: pytest.FixtureRequest) -> None:
    """Sub-cables plus contact portions make the whole cable, gripper to gripper."""
    from flexplan.simulate import simulate

    folder = load_folder(request.getfixturevalue(which))
    problem = folder.problem
    assert problem is not None
    w = folder.waypoints[-1]  # the most contact of the drape
    assert w["contact_state"]["intervals"], "the last waypoint should have contact"
    doc = simulate(problem, w["positions"], w["contact_state"])
    points, arc, contact = assemble_cables(problem, doc, w["contact_state"])
    assert contact
    pitch = problem.ply.grid.pitch_x
    for a, b in problem.ply.grid.x_edges:
        label = f"{folder.ids[a]}-{folder.ids[b]}"
        pts = points[label]
        np.testing.assert_allclose(pts[0], w["positions"][folder.ids[a]], atol=1e-9)
        np.testing.assert_allclose(pts[-1], w["positions"][folder.ids[b]], atol=1e-9)
        polyline = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        assert arc[label][-1] == pytest.approx(pitch, abs=1e-9)
        # Chords of the free pieces are a little shorter than their fabric; contact
        # portions follow the mold below a straight plan-view line, not the fabric's own
        # path, so the sum is only close to the fabric length (0.2 % on Example 1).
        assert polyline == pytest.approx(pitch, rel=0.01)


# --------------------------------------------------------------------------- every figure


def check_figures(figures: list[Any], dim: int, outdir: Path) -> None:
    assert {f.kind for f in figures} == KINDS
    for f in figures:
        assert f.path.parent == outdir / "figures"
        assert png_size(f.path) == EXPECTED_PX[(f.kind, dim)] == f.size_px, f.path.name
        assert f.path.stat().st_size < 400_000


def test_every_figure_kind_2d(timed_2d: Path) -> None:
    from flexplan.plots import plot_folder

    figures = plot_folder(timed_2d, [0, 11, 36, 44])
    check_figures(figures, 2, timed_2d)
    names = sorted(f.path.name for f in figures)
    assert names == ["drape.png", "iterations.png", "paths.png", "setpoints_g1_1.png",
                     "setpoints_g2_1.png", "setpoints_g3_1.png", "target_net.png"]


def test_every_figure_kind_example1(timed_ex1: Path) -> None:
    from flexplan.plots import plot_folder

    figures = plot_folder(timed_ex1, [0, 60, 98], color_by="shear")
    check_figures(figures, 3, timed_ex1)
    assert len([f for f in figures if f.kind == "setpoints"]) == 4


def test_waypoint_numbers_with_gaps_draw(timed_ex1: Path, tmp_path: Path) -> None:
    """A plan with recovery events keeps waypoints numbered with gaps (plan.json ``k``);
    the figures pick waypoints by that number (``flexplan plan --plots`` crashed on an
    optimized Example 1 plan that looked them up by position)."""
    import shutil

    from flexplan.plots import plot_folder

    folder = tmp_path / "out"
    shutil.copytree(timed_ex1, folder)
    doc = json.loads((folder / "plan.json").read_text())
    for w in doc["waypoints"][40:]:
        w["k"] += 7
    (folder / "plan.json").write_text(json.dumps(doc))
    last = doc["waypoints"][-1]["k"]
    figures = plot_folder(folder, [0, 47, last])
    check_figures(figures, 3, folder)
    with pytest.raises(Exception, match="is not a waypoint"):
        plot_folder(folder, [41])


def test_a_waypoint_with_a_stretched_edge_still_draws() -> None:
    """A plan's waypoint whose edge grippers are 0.4 % farther apart than their fabric
    (an infeasible Example 2 plan ended so): ``flexplan simulate`` refuses such input,
    the figures of the plan redraw it (``plan --plots`` once failed on it as if it were
    a user's input error)."""
    from flexplan.errors import InputError
    from flexplan.plots.shapes import ply_shape
    from flexplan.simulate import simulate
    problem = load_problem(*KIT_EX1)
    ids = list(problem.ply.grid.ids)
    P = {g: [0.1 + 0.15 * (i % 2), 0.05 + 0.15 * (i // 2), 0.25] for i, g in enumerate(ids)}
    a, b = problem.ply.grid.x_edges[0]
    P[ids[b]][0] = P[ids[a]][0] + problem.ply.grid.pitch_x * 1.004
    with pytest.raises(InputError, match="woven prepreg does not stretch"):
        simulate(problem, P, None)
    shape = ply_shape(problem, {"k": 7, "positions": P, "contact_state": {}}, ids)
    assert np.all(np.isfinite(shape.grippers))


def test_3d_drape_panels_come_in_rows_of_three_then_four() -> None:
    from flexplan.plots.drape import drape_3d_layout

    assert drape_3d_layout(1) == (1, 1, (1350, 480))
    assert drape_3d_layout(6) == (2, 3, (1350, 880))  # the paper's six panels
    assert drape_3d_layout(8) == (2, 4, (1350, 880))
    assert drape_3d_layout(12) == (3, 4, (1350, 1280))


def test_infeasible_plan_draws_all_but_the_setpoints(plan_2d: Path) -> None:
    from flexplan.plots import plot_folder

    figures = plot_folder(plan_2d, [0, 44])
    assert {f.kind for f in figures} == KINDS - {"setpoints"}
    for f in figures:
        assert png_size(f.path) == EXPECTED_PX[(f.kind, 2)]


def test_missing_input_files_still_draw_the_paths(plan_2d: Path, tmp_path: Path) -> None:
    from flexplan.plots import plot_folder

    out = tmp_path / "moved"
    shutil.copytree(plan_2d, out)
    plan = json.loads((out / "plan.json").read_text())
    plan["inputs"] = {"mold": "no/such/mold.yaml", "ply": "no/such/ply.yaml"}
    (out / "plan.json").write_text(json.dumps(plan))
    folder = load_folder(out)
    assert folder.problem is None
    assert any("not found" in n for n in folder.notes)
    figures = plot_folder(out, [0, 44])
    assert {f.kind for f in figures} == KINDS - {"setpoints"}
    # ... and --mold/--ply point to the files again.
    assert load_folder(out, mold=str(KIT_2D[0]), ply=str(KIT_2D[1])).problem is not None


# --------------------------------------------------------------------------- command line


def test_cli_plot_writes_and_lists_the_figures(plan_2d: Path) -> None:
    code, out, err = invoke("plot", str(plan_2d), "--iterations", "0,11,36", "--quiet")
    assert code == 0, err
    paths = [Path(p) for p in out.splitlines()]
    assert [p.name for p in paths] == ["drape.png", "target_net.png", "paths.png",
                                       "iterations.png"]
    assert all(p.parent == plan_2d / "figures" and p.is_file() for p in paths)
    assert err == ""


@pytest.mark.parametrize(("args", "needle"), [
    (["--iterations", "0,999"], "--iterations: 999 is not a waypoint (0..44)"),
    (["--iterations", "x"], "--iterations: must be comma-separated"),
])
def test_cli_plot_bad_iterations_exit_2(plan_2d: Path, args: list[str], needle: str) -> None:
    code, out, err = invoke("plot", str(plan_2d), *args)
    assert code == 2 and out == ""
    assert err.startswith("flexplan: error: ") and needle in err
    assert len(err.strip().splitlines()) == 1


def test_cli_plot_where_figures_cannot_be_written_exit_2(plan_2d: Path, tmp_path: Path) -> None:
    out = tmp_path / "blocked"
    shutil.copytree(plan_2d, out, ignore=shutil.ignore_patterns("figures"))
    (out / "figures").write_text("a file where the figures folder should be")
    code, _, err = invoke("plot", str(out), "--iterations", "0")
    assert code == 2
    assert err.startswith(f"flexplan: error: {out / 'figures' / 'drape.png'}: cannot write")
    assert len(err.strip().splitlines()) == 1


def test_cli_plot_not_a_plan_folder_exit_2(tmp_path: Path) -> None:
    code, _, err = invoke("plot", str(tmp_path))
    assert code == 2
    assert f"{tmp_path / 'plan.json'}: not found" in err
    code, _, err = invoke("plot", str(tmp_path / "absent"))
    assert code == 2 and "not a folder" in err


@pytest.mark.parametrize("command", ["plot", "report"])
def test_without_matplotlib_the_commands_say_how_to_install_it(
        command: str, plan_2d: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    code, out, err = invoke(command, str(plan_2d))
    assert code == 2 and out == ""
    assert err.strip() == ("flexplan: error: figures need matplotlib, which is not "
                           "installed: pip install 'flexplan[plot]'")


def test_plan_with_plots_draws_an_infeasible_plan(tmp_path: Path) -> None:
    out = tmp_path / "out"
    code, _, err = invoke("plan", str(KIT_2D[0]), "--ply", str(KIT_2D[1]), "-o", str(out),
                          "--strategy", "linear", "--plots", "--quiet")
    assert code == 3, err
    for name in ("drape.png", "target_net.png", "paths.png", "iterations.png"):
        assert png_size(out / "figures" / name)


def test_the_core_never_imports_matplotlib(tmp_path: Path) -> None:
    """Planning, and importing the plot and report modules, load no matplotlib."""
    code = (
        "import sys\n"
        "from flexplan.config import load_problem\n"
        "from flexplan.pipeline import run_plan\n"
        "import flexplan.cli, flexplan.plots, flexplan.report\n"
        f"run_plan(load_problem({str(KIT_2D[0])!r}, {str(KIT_2D[1])!r}), "
        f"{str(tmp_path / 'o')!r}, strategy='linear')\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'PIL'))\n"
        "assert not bad, bad\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=False)
    assert run.returncode == 0, run.stderr


@pytest.mark.skipif(sys.platform == "win32", reason="needs a POSIX pseudo-terminal")
def test_progress_goes_to_a_terminal_stderr_never_to_stdout(tmp_path: Path) -> None:
    """With stderr a terminal, progress is shown there; stdout stays one JSON object."""
    import pty

    master, slave = pty.openpty()
    chunks: list[bytes] = []

    def drain() -> None:
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:
                return
            if not data:
                return
            chunks.append(data)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        run = subprocess.run(
            [sys.executable, "-m", "flexplan.cli", "plan", str(KIT_2D[0]), "--ply",
             str(KIT_2D[1]), "-o", str(tmp_path / "o"), "--strategy", "linear", "--json"],
            stdout=subprocess.PIPE, stderr=slave, check=False, timeout=120)
    finally:
        os.close(slave)
        reader.join(timeout=5)
        os.close(master)
    assert run.returncode == 3
    summary = json.loads(run.stdout.decode())  # the whole of stdout is one JSON object
    assert summary["status"] == "infeasible" and summary["iterations"] == 44
    shown = b"".join(chunks).decode(errors="replace")
    assert "\rflexplan: iteration" in shown and "contact segments" in shown
    assert b"\r" not in run.stdout and b"flexplan: iteration" not in run.stdout
