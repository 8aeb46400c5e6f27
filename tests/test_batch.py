"""``flexplan batch``: job files, the manifest, reruns, parallel workers, exit codes.

Real plans use the 2D kit with the linear strategy and a 10 mm step (5 iterations, about
half a second each): with the paper's thresholds it is infeasible (exit 3), with relaxed
quality thresholds it is ok (exit 0).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import typer

from flexplan import batch as batch_mod
from flexplan import cli
from flexplan.batch import (
    Job,
    JobResult,
    batch_exit_code,
    collect_jobs,
    complete_status,
    default_workers,
    load_job,
    run_batch,
)
from flexplan.config import load_problem
from flexplan.errors import (
    CableError,
    GeometryError,
    InfeasibleDrapeError,
    InputError,
    SolverError,
    exit_code_for,
)

ROOT = Path(__file__).resolve().parents[1]
MOLD_2D = ROOT / "molds" / "krogh2019-2d.yaml"
PLY_2D = ROOT / "plies" / "krogh2019-2d.yaml"
RELAXED = """quality:
  max_contact_segments: 10
  max_bridging_gap: 0.010
  max_penetration: 0.010
"""


def _write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def make_kit(root: Path) -> Path:
    """A folder with a kit and three jobs: ok (exit 0), infeasible (3), invalid (2)."""
    shutil.copy2(MOLD_2D, _write(root / "molds" / "m.yaml", ""))
    shutil.copy2(PLY_2D, _write(root / "plies" / "p.yaml", ""))
    broken = PLY_2D.read_text(encoding="utf-8").replace("EI: 1.0e-5", "EI: -1.0")
    _write(root / "plies" / "broken.yaml", broken)
    kit = ("mold: ../molds/m.yaml\nply: ../plies/p.yaml\nstrategy: linear\n"
           "optimization: {linear_step: 0.010}\n")
    _write(root / "jobs" / "ok.yaml", kit + RELAXED)
    _write(root / "jobs" / "infeasible.yaml", kit)
    _write(root / "jobs" / "invalid.yaml",
           "mold: ../molds/m.yaml\nply: ../plies/broken.yaml\nstrategy: linear\n")
    return root


def read_manifest(root: Path) -> list[dict]:
    return [json.loads(line) for line in
            (root / "manifest.jsonl").read_text(encoding="utf-8").splitlines()]


def flexplan_cmd() -> list[str]:
    return [sys.executable, "-m", "flexplan.cli"]


@pytest.fixture(scope="module")
def kit(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_kit(tmp_path_factory.mktemp("kit"))


@pytest.fixture(scope="module")
def first_run(kit: Path, tmp_path_factory: pytest.TempPathFactory):
    """One batch of the three jobs with two workers; lines seen as each job finished."""
    root = tmp_path_factory.mktemp("out") / "runs"
    seen: list[int] = []

    def on_result(result: JobResult, done: int, total: int) -> None:
        seen.append(len((root / "manifest.jsonl").read_text(encoding="utf-8").splitlines()))

    result = run_batch(collect_jobs([kit / "jobs"]), root, workers=2, on_result=on_result)
    return root, result, seen


# --------------------------------------------------------------------------- manifest


def test_a_bad_job_stops_none_of_the_others(first_run) -> None:
    root, result, _ = first_run
    by_name = {r.name: r for r in result.results}
    assert {n: (r.status, r.exit_code) for n, r in by_name.items()} == {
        "infeasible": ("infeasible", 3), "invalid": ("invalid", 2), "ok": ("ok", 0)}
    assert (root / "ok" / "setpoints.json").is_file()
    assert (root / "ok" / "setpoints" / "g1_1.csv").is_file()
    assert (root / "infeasible" / "plan.json").is_file()
    assert not (root / "infeasible" / "setpoints").exists()
    assert not (root / "invalid").exists(), "an invalid job writes nothing"
    assert result.exit_code == 2
    assert result.workers == 2


def test_manifest_has_one_sorted_line_per_job(first_run) -> None:
    root, _, _ = first_run
    lines = read_manifest(root)
    assert [j["name"] for j in lines] == ["infeasible", "invalid", "ok"]
    for j in lines:
        assert set(j) >= {"name", "job", "status", "exit_code", "started", "finished",
                          "duration_s", "output", "message", "plan_status"}
        assert j["started"] <= j["finished"] and j["duration_s"] >= 0
        assert j["job"].endswith(f"{j['name']}.yaml")
    ok, invalid = lines[2], lines[1]
    assert ok["output"] == str(root / "ok") and ok["plan_status"] == "ok"
    assert ok["message"].startswith("max target error")
    assert invalid["output"] is None and invalid["plan_status"] is None
    # the message names the file and the field
    assert "broken.yaml" in invalid["message"] and "material.EI" in invalid["message"]
    infeasible = lines[0]
    assert "contact segments" in infeasible["message"]
    plan = json.loads((root / "infeasible" / "plan.json").read_text(encoding="utf-8"))
    assert plan["input_sha256"] == infeasible["input_sha256"]
    assert plan["inputs"]["job"] == infeasible["job"]


def test_manifest_lines_are_written_as_jobs_finish(first_run) -> None:
    _, _, seen = first_run
    assert seen == [1, 2, 3]


# --------------------------------------------------------------------------- reruns


def _stamp(path: Path) -> tuple[int, int, bytes]:
    st = path.stat()
    return st.st_ino, st.st_mtime_ns, path.read_bytes()


def test_rerun_skips_complete_jobs(first_run, kit: Path, tmp_path: Path) -> None:
    root = tmp_path / "runs"
    shutil.copytree(first_run[0], root)
    before = {n: _stamp(root / n / "plan.json") for n in ("ok", "infeasible")}
    t0 = time.perf_counter()
    again = run_batch(collect_jobs([kit / "jobs"]), root, workers=2)
    by_name = {r.name: r for r in again.results}
    assert by_name["ok"].status == by_name["infeasible"].status == "skipped"
    assert (by_name["ok"].exit_code, by_name["ok"].plan_status) == (0, "ok")
    assert (by_name["infeasible"].exit_code, by_name["infeasible"].plan_status) == (
        3, "infeasible")
    assert by_name["invalid"].status == "invalid", "an invalid job is never skipped"
    assert {n: _stamp(root / n / "plan.json") for n in before} == before
    assert time.perf_counter() - t0 < 10
    assert [j["status"] for j in read_manifest(root)] == ["skipped", "invalid", "skipped"]
    # a skipped infeasible output still counts as infeasible; skipped ok counts as ok
    assert run_batch(collect_jobs([kit / "jobs" / "infeasible.yaml", kit / "jobs" / "ok.yaml"]),
                     root).exit_code == 3
    assert run_batch(collect_jobs([kit / "jobs" / "ok.yaml"]), root).exit_code == 0


def test_editing_an_input_reruns_its_job_touching_does_not(first_run, tmp_path: Path) -> None:
    kit = make_kit(tmp_path / "kit")  # the same bytes, so the first run's outputs match
    root = tmp_path / "runs"
    shutil.copytree(first_run[0], root)
    jobs = collect_jobs([kit / "jobs" / "ok.yaml", kit / "jobs" / "infeasible.yaml"])
    old = {r.name: r.input_sha256 for r in first_run[1].results}

    os.utime(kit / "plies" / "p.yaml")  # a newer mtime, the same content
    assert {r.status for r in run_batch(jobs, root).results} == {"skipped"}

    with (kit / "plies" / "p.yaml").open("a", encoding="utf-8") as fh:
        fh.write("# edited\n")
    rerun = {r.name: r for r in run_batch(jobs, root, workers=2).results}
    assert rerun["ok"].status == "ok" and rerun["infeasible"].status == "infeasible"
    for name in ("ok", "infeasible"):
        assert rerun[name].input_sha256 != old[name]
        plan = json.loads((root / name / "plan.json").read_text(encoding="utf-8"))
        assert plan["input_sha256"] == rerun[name].input_sha256

    forced = run_batch(jobs[:1], root, force=True).results
    assert [(r.name, r.status) for r in forced] == [("ok", "ok")]


def test_complete_status_needs_the_same_hash_strategy_and_files(tmp_path: Path) -> None:
    folder = tmp_path / "x"
    assert complete_status(folder, "h", "linear") is None
    _write(folder / "plan.json", json.dumps({"status": "ok", "input_sha256": "h",
                                             "strategy": "linear"}))
    assert complete_status(folder, "h", "linear") is None, "ok without setpoints"
    _write(folder / "setpoints.json", "{}")
    assert complete_status(folder, "h", "linear") == "ok"
    assert complete_status(folder, "other", "linear") is None
    assert complete_status(folder, "h", "optimized") is None
    _write(folder / "plan.json", "{not json")
    assert complete_status(folder, "h", "linear") is None


def test_an_override_changes_the_hash_and_the_strategy_defaults_to_optimized(
        kit: Path, tmp_path: Path) -> None:
    job = _write(tmp_path / "j.yaml", f"mold: {kit}/molds/m.yaml\nply: {kit}/plies/p.yaml\n")
    problem, strategy = load_job(job)
    assert strategy == "optimized"
    _write(job, job.read_text() + "quality: {max_bridging_gap: 0.004}\n")
    changed, _ = load_job(job)
    assert changed.input_sha256 != problem.input_sha256
    assert changed.quality.max_bridging_gap == pytest.approx(0.004)


# --------------------------------------------------------------------------- parallel workers


def test_three_jobs_on_two_workers_all_complete(kit: Path, tmp_path: Path) -> None:
    jobs = [shutil.copy2(kit / "jobs" / "infeasible.yaml", kit / "jobs" / f"par{k}.yml")
            for k in range(3)]
    try:
        done = subprocess.run([*flexplan_cmd(), "batch", *map(str, jobs), "-o",
                               str(tmp_path / "runs"), "--workers", "2", "--json"],
                              capture_output=True, text=True, timeout=120)
    finally:
        for j in jobs:
            Path(j).unlink()
    assert done.returncode == 3, done.stderr
    doc = json.loads(done.stdout)
    assert doc["workers"] == 2 and doc["counts"] == {"infeasible": 3}
    names = [j["name"] for j in doc["jobs"]]
    assert names == ["par0", "par1", "par2"]
    for name in names:
        assert (tmp_path / "runs" / name / "plan.json").is_file()
    assert len(read_manifest(tmp_path / "runs")) == 3
    # two of them ran at the same time
    spans = sorted((j["started"], j["finished"]) for j in doc["jobs"])
    assert spans[1][0] < spans[0][1]
    # progress went to stderr, one line per job
    assert done.stderr.count("flexplan: [") == 3


def _die_or_reject(path, *args, **kwargs):  # replaces load_job in forked workers
    if Path(path).stem == "crash":
        os._exit(9)
    raise InputError("rejected by the test", file=str(path))


def test_a_dead_worker_takes_only_its_own_job_down(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("needs the fork start method to patch the workers")
    monkeypatch.setattr(batch_mod, "load_job", _die_or_reject)
    jobs = [Job(path=_write(tmp_path / f"{n}.yaml", "x: 1\n"), name=n)
            for n in ("a", "b", "crash", "d", "e")]
    result = run_batch(jobs, tmp_path / "runs", workers=2,
                       mp_context=multiprocessing.get_context("fork"))
    statuses = {r.name: r.status for r in result.results}
    assert statuses == {"a": "invalid", "b": "invalid", "crash": "error", "d": "invalid",
                        "e": "invalid"}
    assert "died" in next(r.message for r in result.results if r.name == "crash")
    assert result.exit_code == 1
    assert len(read_manifest(tmp_path / "runs")) == 5


# --------------------------------------------------------------------------- job files


def test_collect_jobs_from_files_and_folders(tmp_path: Path) -> None:
    for name in ("b.yaml", "a.yml", ".hidden.yaml", "notes.txt"):
        _write(tmp_path / "jobs" / name, "x: 1\n")
    jobs = collect_jobs([tmp_path / "jobs", tmp_path / "jobs" / "a.yml"])
    assert [(j.name, j.path.name) for j in jobs] == [("a", "a.yml"), ("b", "b.yaml")]
    _write(tmp_path / "other" / "a.yaml", "x: 1\n")
    with pytest.raises(InputError, match=r"two jobs are named 'a'.*a\.yml.*a\.yaml"):
        collect_jobs([tmp_path / "jobs", tmp_path / "other" / "a.yaml"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match=r"empty: no job files"):
        collect_jobs([tmp_path / "empty"])
    with pytest.raises(InputError, match="no such job file or folder"):
        collect_jobs([tmp_path / "missing.yaml"])


@pytest.mark.parametrize(("text", "match"), [
    ("mold: m.yaml\n", r"j\.yaml: ply: required field is missing"),
    ("mold: m.yaml\nply: p.yaml\nstrategy: fast\n", r"j\.yaml: strategy: Input should be"),
    ("mold: m.yaml\nply: p.yaml\nquality: {max_gap: 1}\n", r"j\.yaml: quality\.max_gap: unknown"),
    ("mold: m.yaml\nply: p.yaml\nworkers: 2\n", r"j\.yaml: workers: unknown key"),
    ("mold: '-'\nply: p.yaml\n", r"j\.yaml: mold: a job file cannot read standard input"),
    ("- mold: m.yaml\n", r"j\.yaml: top level must be a mapping"),
])
def test_job_file_errors_name_the_file_and_the_field(tmp_path: Path, text: str,
                                                     match: str) -> None:
    with pytest.raises(InputError, match=match):
        load_job(_write(tmp_path / "j.yaml", text))


def test_job_paths_are_relative_to_the_job_file(kit: Path) -> None:
    job = _write(kit / "deep" / "er" / "j.yaml", "mold: ../../molds/m.yaml\n"
                 "ply: ../../plies/missing.yaml\n")
    with pytest.raises(InputError, match=r"plies/missing\.yaml: file not found"):
        load_job(job)


def test_a_job_without_overrides_hashes_like_plan(kit: Path, tmp_path: Path) -> None:
    job = _write(kit / "jobs-plain" / "plain.yaml", "mold: ../molds/m.yaml\n"
                 "ply: ../plies/p.yaml\nstrategy: linear\n")
    problem, strategy = load_job(job)
    assert strategy == "linear"
    assert problem.input_sha256 == load_problem(kit / "molds" / "m.yaml",
                                                kit / "plies" / "p.yaml").input_sha256
    assert set(problem.sources) == {"mold", "ply", "job"}


def test_inline_overrides_win_over_the_settings_file(kit: Path, tmp_path: Path) -> None:
    _write(tmp_path / "s.yaml", "quality: {max_bridging_gap: 0.004, max_penetration: 0.002}\n"
           "optimization: {c_max_seg: 0.5}\n")
    head = f"mold: {kit}/molds/m.yaml\nply: {kit}/plies/p.yaml\nsettings: s.yaml\n"
    job = _write(tmp_path / "j.yaml", head + "quality: {max_bridging_gap: 0.006}\n")
    problem, _ = load_job(job)
    assert problem.quality.max_bridging_gap == pytest.approx(0.006)
    assert problem.quality.max_penetration == pytest.approx(0.002)
    assert problem.settings.c_max_seg == pytest.approx(0.5)
    assert problem.sources["settings"] == str(tmp_path / "s.yaml")
    # a cross-field rule checked after the merge names the job file
    _write(job, head + "optimization: {c_min_seg: 0.8}\n")
    with pytest.raises(InputError, match=r"j\.yaml: optimization: c_min_seg must not exceed"):
        load_job(job)
    # errors in the settings file name the settings file
    _write(tmp_path / "s.yaml", "quality: {bogus: 1}\n")
    with pytest.raises(InputError, match=r"s\.yaml: quality\.bogus: unknown key"):
        load_job(job)


def test_the_example_jobs_load() -> None:
    jobs = collect_jobs([ROOT / "examples" / "jobs"])
    assert len(jobs) >= 3
    strategies = {load_job(j.path)[1] for j in jobs}
    assert strategies == {"linear", "optimized"}


# --------------------------------------------------------------------------- exit codes


def _result(status: str, code: int, plan_status: str | None = None) -> JobResult:
    return JobResult(name=status, job="j", status=status, exit_code=code,  # type: ignore[arg-type]
                     message="", started="", finished="", duration_s=0.0,
                     plan_status=plan_status)


def test_batch_exit_code_is_the_worst_job() -> None:
    ok, skipped_ok = _result("ok", 0, "ok"), _result("skipped", 0, "ok")
    infeasible, skipped_inf = _result("infeasible", 3, "infeasible"), _result("skipped", 3,
                                                                               "infeasible")
    invalid, error = _result("invalid", 2), _result("error", 1)
    assert batch_exit_code([ok, skipped_ok]) == 0
    assert batch_exit_code([ok, skipped_inf]) == 3
    assert batch_exit_code([ok, infeasible]) == 3
    assert batch_exit_code([infeasible, invalid]) == 2
    assert batch_exit_code([invalid, error, ok]) == 1


@pytest.mark.parametrize("exc", [InputError("x"), GeometryError("x"), InfeasibleDrapeError("x"),
                                 SolverError("x"), CableError("x"), RuntimeError("x"),
                                 KeyboardInterrupt()])
def test_exit_code_for_matches_the_cli(exc: BaseException) -> None:
    def body() -> None:
        raise exc

    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with pytest.raises(typer.Exit) as info:
            cli.run_guarded(body)
    finally:
        for s, h in handlers.items():
            signal.signal(s, h)
    assert info.value.exit_code == exit_code_for(exc)
    assert (cli.EXIT_OK, cli.EXIT_INTERNAL, cli.EXIT_INPUT, cli.EXIT_INFEASIBLE,
            cli.EXIT_INTERRUPTED) == (0, 1, 2, 3, 130)


def test_default_workers_is_bounded_by_jobs_and_cpus() -> None:
    assert default_workers(1) == 1
    assert 1 <= default_workers(1000) <= (os.cpu_count() or 1)


# --------------------------------------------------------------------------- command line


def test_cli_refuses_bad_arguments_before_running(kit: Path, tmp_path: Path) -> None:
    _write(tmp_path / "other" / "ok.yaml", (kit / "jobs" / "ok.yaml").read_text())
    out = tmp_path / "runs"
    done = subprocess.run([*flexplan_cmd(), "batch", str(kit / "jobs"),
                           str(tmp_path / "other" / "ok.yaml"), "-o", str(out)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.startswith("flexplan: error: ") and "two jobs are named 'ok'" in (
        done.stderr)
    assert not out.exists()
    _write(out, "a file")
    with pytest.raises(InputError, match="runs: exists and is not a folder"):
        run_batch(collect_jobs([kit / "jobs" / "invalid.yaml"]), out)


def test_one_batch_at_a_time_per_output_root(kit: Path, tmp_path: Path) -> None:
    fcntl = pytest.importorskip("fcntl")
    root = tmp_path / "runs"
    root.mkdir()
    with (root / ".batch.lock").open("w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(InputError, match="another flexplan batch"):
            run_batch(collect_jobs([kit / "jobs" / "invalid.yaml"]), root)


@pytest.mark.slow
def test_sigterm_stops_the_batch_and_keeps_finished_jobs(kit: Path, tmp_path: Path) -> None:
    slow = _write(tmp_path / "jobs" / "z-slow.yaml",
                  f"mold: {ROOT}/molds/krogh2019-3d.yaml\nply: {ROOT}/plies/krogh2019-ex2.yaml\n")
    root = tmp_path / "runs"
    proc = subprocess.Popen([*flexplan_cmd(), "batch", str(kit / "jobs" / "infeasible.yaml"),
                             str(slow), "-o", str(root), "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        manifest = root / "manifest.jsonl"
        if manifest.is_file() and manifest.read_text(encoding="utf-8").strip():
            break
        time.sleep(0.1)
    if proc.poll() is not None:
        pytest.skip("the optimized job finished before it could be interrupted")
    time.sleep(0.5)
    signalled = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert time.monotonic() - signalled < batch_mod.TERMINATE_GRACE_S, "a worker lingered"
    assert "interrupted (SIGTERM)" in err
    assert "Traceback" not in err and "Exception ignored" not in err
    assert [j["name"] for j in read_manifest(root)] == ["infeasible"]
    assert not (root / "z-slow").exists()
    assert not [p.name for p in root.iterdir() if p.name.endswith(".partial")]
