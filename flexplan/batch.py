"""``flexplan batch``: many plans in parallel worker processes, one output folder each.

A job file is YAML naming a mold and a ply (paths relative to the job file) and, optionally,
a settings file and inline overrides with the schema of a settings file plus ``strategy``::

    mold: ../../molds/krogh2019-2d.yaml
    ply: ../../plies/krogh2019-2d.yaml
    settings: relaxed.yaml          # optional, as ``plan --settings``
    strategy: linear                # optional: optimized (default) or linear
    quality: {max_bridging_gap: 0.01}   # optional, wins over the settings file

Each job writes ``OUTROOT/<job name>`` (the job file's stem) through
``flexplan.pipeline.run_plan``, so a folder appears whole or not at all. The run is recorded
in ``OUTROOT/manifest.jsonl``, one JSON object per job::

    name, job, status, exit_code, plan_status, output, message, strategy, input_sha256,
    started, finished (ISO 8601, UTC), duration_s

``status`` is ``ok`` (exit 0), ``infeasible`` (3: plan.json with diagnostics, no setpoints),
``invalid`` (2: nothing written), ``error`` (1: internal error, or 130 when the worker was
interrupted) or ``skipped`` (the folder already holds a complete output of the same inputs:
``exit_code`` and ``plan_status`` repeat its outcome, 0/ok or 3/infeasible). Lines are
appended and flushed as jobs finish, in completion order; when the run ends (also when it
is interrupted) the manifest is rewritten atomically, sorted by job name, so a finished
manifest reads back in a deterministic order. Each run rewrites the manifest for its own
jobs.

A rerun skips a job when ``OUTROOT/<name>/plan.json`` has the job's strategy and the
``input_sha256`` that ``flexplan.config.load_problem`` computes for the job's inputs now
(the bytes of mold, ply and settings; inline overrides enter through the merged settings
document). The check is on content, not on modification times: editing an input re-runs its
job, ``touch`` alone does not; ``force=True`` (``--force``) re-runs everything.

Exit code of a batch (``batch_exit_code``): 1 when any job had an internal error, else 2
when any job was invalid, else 3 when any job is infeasible (run now or skipped), else 0.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import os
import signal
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from datetime import UTC, datetime
from multiprocessing.context import BaseContext
from pathlib import Path
from typing import IO, Any, Literal

import yaml
from pydantic import Field, field_validator

from flexplan.config.loader import load_problem, read_yaml, validate
from flexplan.config.models import (
    MotionModel,
    OptimizationModel,
    QualityModel,
    SettingsFile,
    Strict,
)
from flexplan.drape.parallel import available_cores
from flexplan.errors import (
    EXIT_INFEASIBLE,
    EXIT_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    InputError,
    exit_code_for,
)
from flexplan.pipeline import run_plan
from flexplan.problem import Problem

logger = logging.getLogger(__name__)

#: Suffixes of the job files collected from a folder.
JOB_SUFFIXES = (".yaml", ".yml")
#: File name of the manifest inside OUTROOT.
MANIFEST_NAME = "manifest.jsonl"
#: Lock file inside OUTROOT: one batch per OUTROOT at a time.
LOCK_NAME = ".batch.lock"
#: Strategy of a job that names none (the default of ``flexplan plan``).
DEFAULT_STRATEGY = "optimized"
#: Sections of a job file that override the settings (schema of ``SettingsFile``).
SETTINGS_SECTIONS = ("optimization", "quality", "motion")
#: Seconds a terminated worker gets to clean up its temporary folder before it is killed.
TERMINATE_GRACE_S = 5.0

Status = Literal["ok", "infeasible", "invalid", "error", "skipped"]


# --------------------------------------------------------------------------- job files


class JobFile(Strict):
    """A batch job: which kit to plan and how (paths relative to the job file)."""

    mold: str = Field(min_length=1, description="mold YAML file, relative to the job file")
    ply: str = Field(min_length=1, description="ply YAML file, relative to the job file")
    settings: str | None = Field(None, min_length=1,
                                 description="settings YAML file, relative to the job file")
    description: str = Field("", description="free text")
    strategy: Literal["optimized", "linear"] | None = Field(
        None, description="'optimized' (default) or 'linear'")
    optimization: OptimizationModel | None = Field(
        None, description="overrides of the optimizer settings (as in a settings file)")
    quality: QualityModel | None = Field(None, description="overrides of the quality thresholds")
    motion: MotionModel | None = Field(None, description="overrides of the motion limits")

    @field_validator("mold", "ply", "settings")
    @classmethod
    def _not_stdin(cls, v: str | None) -> str | None:
        if v == "-":
            raise ValueError("a job file cannot read standard input ('-'); name a file")
        return v


@dataclasses.dataclass(frozen=True)
class Job:
    """A job file to run and the name of its output folder (the file's stem)."""

    path: Path
    name: str


def collect_jobs(paths: Sequence[str | Path]) -> list[Job]:
    """Job files named by ``paths``: files as given, folders as their sorted ``*.yaml/*.yml``.

    The same file named twice runs once; two different files with the same stem are an
    ``InputError`` (they would write the same output folder).
    """
    jobs: list[Job] = []
    seen: dict[Path, Job] = {}
    names: dict[str, Job] = {}
    for arg in paths:
        for path in _job_files(Path(arg)):
            key = path.resolve()
            if key in seen:
                continue
            job = Job(path=path, name=path.stem)
            if job.name in (MANIFEST_NAME, LOCK_NAME):
                raise InputError(f"a job cannot be named {job.name!r} (OUTROOT/{job.name} is "
                                 "batch's own file); rename the job file", file=str(path))
            if job.name in names:
                raise InputError(
                    f"two jobs are named {job.name!r} ({names[job.name].path} and {path}); "
                    "the output folder is named after the job file, so rename one",
                    file=str(path))
            seen[key] = names[job.name] = job
            jobs.append(job)
    if not jobs:
        raise InputError("no job files given")
    return jobs


def _job_files(path: Path) -> list[Path]:
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix in JOB_SUFFIXES and p.is_file()
                       and not p.name.startswith("."))
        if not files:
            raise InputError(f"no job files ({', '.join('*' + s for s in JOB_SUFFIXES)}) in "
                             "this folder", file=str(path))
        return files
    if path.is_file():
        return [path]
    raise InputError("no such job file or folder", file=str(path))


def _relative_to(base: Path, name: str) -> str:
    p = Path(name).expanduser()
    return os.path.normpath(p if p.is_absolute() else base / p)


def load_job(path: str | Path) -> tuple[Problem, str]:
    """The ``Problem`` and strategy of a job file; ``InputError`` names the file and field.

    Inline overrides are merged over the settings file section by section (inline keys
    win); the merged document goes through ``load_problem`` like a ``--settings`` file, so
    ``input_sha256`` covers it.
    """
    name, _, doc = read_yaml(path)
    job = validate(JobFile, doc, name)
    base = Path(path).parent
    mold, ply = _relative_to(base, job.mold), _relative_to(base, job.ply)
    settings = _relative_to(base, job.settings) if job.settings else None
    inline = {k: doc[k] for k in SETTINGS_SECTIONS if doc.get(k) is not None}
    if not inline:
        problem = load_problem(mold, ply, settings)
    else:
        merged = _merge_settings(settings, inline)
        validate(SettingsFile, merged, name)  # cross-field checks after the merge
        with tempfile.TemporaryDirectory(prefix="flexplan-job-") as tmp:
            merged_path = Path(tmp) / "settings.yaml"
            merged_path.write_text(yaml.safe_dump(merged, sort_keys=True), encoding="utf-8")
            problem = load_problem(mold, ply, merged_path)
    sources = {k: v for k, v in problem.sources.items() if k != "settings"}
    if settings:
        sources["settings"] = settings
    sources["job"] = name
    return dataclasses.replace(problem, sources=sources), job.strategy or DEFAULT_STRATEGY


def _merge_settings(settings: str | None, inline: dict[str, Any]) -> dict[str, Any]:
    base: dict[str, Any] = {}
    if settings is not None:
        set_name, _, base = read_yaml(settings)
        validate(SettingsFile, base, set_name)
    merged = {k: dict(v) for k, v in base.items() if isinstance(v, dict)}
    for section, values in inline.items():
        merged[section] = {**merged.get(section, {}), **values}
    return merged


def complete_status(folder: Path, input_sha256: str, strategy: str) -> str | None:
    """``plan.json``'s status if ``folder`` holds a complete output of these inputs, else None.

    Complete: ``plan.json`` with the same ``input_sha256`` and strategy and status ``ok``
    (with ``setpoints.json``) or ``infeasible``.
    """
    try:
        doc = json.loads((folder / "plan.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("input_sha256") != input_sha256:
        return None
    if doc.get("strategy") != strategy:
        return None
    status = doc.get("status")
    if status == "ok" and (folder / "setpoints.json").is_file():
        return "ok"
    return "infeasible" if status == "infeasible" else None


# --------------------------------------------------------------------------- one job


@dataclasses.dataclass(frozen=True)
class JobResult:
    """One line of the manifest."""

    name: str
    job: str  #: the job file as given
    status: Status
    exit_code: int
    message: str
    started: str  #: ISO 8601, UTC
    finished: str  #: ISO 8601, UTC
    duration_s: float  #: wall-clock time of the job [s]
    output: str | None = None  #: the job's folder; None when the job wrote nothing
    plan_status: str | None = None  #: "ok" or "infeasible" when a plan exists
    strategy: str | None = None
    input_sha256: str | None = None

    def to_json(self) -> dict[str, Any]:
        """The manifest line as a mapping."""
        return dataclasses.asdict(self)

    @property
    def infeasible(self) -> bool:
        """True when the job's plan (run now or skipped) is infeasible."""
        return self.plan_status == "infeasible"


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


#: State of a worker process for its signal handler (each worker has its own copy).
_IN_JOB = False
_STOPPING = False


def _worker_init() -> None:
    """Worker set-up: SIGINT/SIGTERM end the running job cleanly, an idle worker at once."""
    signal.signal(signal.SIGINT, _worker_signal)
    signal.signal(signal.SIGTERM, _worker_signal)


def _worker_signal(signum: int, frame: object) -> None:
    global _STOPPING
    if _STOPPING:  # a second signal must not cut the clean-up of the first short
        return
    _STOPPING = True
    if not _IN_JOB:
        os._exit(EXIT_INTERRUPTED)
    raise KeyboardInterrupt(signal.Signals(signum).name)


def run_job(job: Job, out_root: Path, force: bool = False,
            plan_workers: int | None = 1) -> JobResult:
    """Run one job (in a worker process); every failure becomes a result, none is raised.
    ``plan_workers``: processes for the plans of ``step_method`` auto (``run_plan``)."""
    global _IN_JOB
    started, t0 = _now(), time.perf_counter()
    folder = Path(out_root) / job.name
    fields: dict[str, Any] = {}
    _IN_JOB = True
    try:
        problem, strategy = load_job(job.path)
        fields = {"strategy": strategy, "input_sha256": problem.input_sha256}
        previous = None if force else complete_status(folder, problem.input_sha256, strategy)
        if previous is not None:
            fields.update(status="skipped", plan_status=previous,
                          exit_code=EXIT_OK if previous == "ok" else EXIT_INFEASIBLE,
                          message=f"output complete ({previous}) and inputs unchanged")
        else:
            outcome = run_plan(problem, folder, strategy=strategy, workers=plan_workers)
            fields.update(_outcome_fields(outcome.summary, outcome.exit_code))
    except (Exception, KeyboardInterrupt) as exc:
        fields.update(_failure_fields(job, exc))
    finally:
        _IN_JOB = False
        if _STOPPING:  # signalled: the job has cleaned up; the batch is stopping
            os._exit(EXIT_INTERRUPTED)
    written = fields.get("plan_status") is not None and (folder / "plan.json").is_file()
    return JobResult(name=job.name, job=str(job.path), started=started, finished=_now(),
                     duration_s=round(time.perf_counter() - t0, 3),
                     output=str(folder) if written else None, **fields)


def _outcome_fields(summary: dict[str, Any], code: int) -> dict[str, Any]:
    if code == EXIT_OK:
        dur = summary.get("drape_duration_s")
        message = (f"max target error {summary['max_target_error_mm']:.2f} mm, drape "
                   + ("-" if dur is None else f"{dur:.2f} s"))
        return {"status": "ok", "plan_status": "ok", "exit_code": code, "message": message}
    return {"status": "infeasible", "plan_status": "infeasible", "exit_code": code,
            "message": summary.get("reason") or "no feasible drape"}


def _failure_fields(job: Job, exc: BaseException) -> dict[str, Any]:
    code = exit_code_for(exc)
    if code == EXIT_INPUT:
        return {"status": "invalid", "exit_code": code, "message": _one_line(str(exc))}
    if code == EXIT_INFEASIBLE:
        return {"status": "infeasible", "exit_code": code, "message": _one_line(str(exc))}
    if code == EXIT_INTERRUPTED:
        return {"status": "error", "exit_code": code,
                "message": f"interrupted ({exc or 'SIGINT'}); nothing was written"}
    logger.error("job %s: internal error", job.name, exc_info=exc)
    return {"status": "error", "exit_code": EXIT_INTERNAL,
            "message": _one_line(f"internal error: {type(exc).__name__}: {exc}")}


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _lost_result(job: Job, why: str) -> JobResult:
    now = _now()
    return JobResult(name=job.name, job=str(job.path), status="error", exit_code=EXIT_INTERNAL,
                     message=why, started=now, finished=now, duration_s=0.0)


# --------------------------------------------------------------------------- the batch


@dataclasses.dataclass(frozen=True)
class BatchResult:
    """What ``run_batch`` did: one result per job, sorted by name."""

    results: tuple[JobResult, ...]
    manifest: Path
    workers: int

    @property
    def exit_code(self) -> int:
        """The batch's exit code (see ``batch_exit_code``)."""
        return batch_exit_code(self.results)

    def counts(self) -> dict[str, int]:
        """Number of jobs per status."""
        out: dict[str, int] = {}
        for r in self.results:
            out[r.status] = out.get(r.status, 0) + 1
        return out


def batch_exit_code(results: Sequence[JobResult]) -> int:
    """1 if any job had an internal error, else 2 if any was invalid, else 3 if any is
    infeasible (run or skipped), else 0."""
    statuses = {r.status for r in results}
    if "error" in statuses:
        return EXIT_INTERNAL
    if "invalid" in statuses:
        return EXIT_INPUT
    if any(r.infeasible or r.status == "infeasible" for r in results):
        return EXIT_INFEASIBLE
    return EXIT_OK


def default_workers(n_jobs: int) -> int:
    """min(jobs, usable CPUs): the CPUs this process may run on, else ``os.cpu_count()``."""
    return max(1, min(n_jobs, available_cores()))


class Manifest:
    """``manifest.jsonl``: lines appended as jobs finish, then rewritten sorted by name."""

    def __init__(self, path: Path):
        self.path = path
        self._fh: IO[str] | None = _writable(path)

    def append(self, result: JobResult) -> None:
        """Append one line and flush it, so ``tail -f`` and a crash both see it."""
        if self._fh is not None:
            self._fh.write(json.dumps(result.to_json()) + "\n")
            self._fh.flush()

    def finish(self, results: Sequence[JobResult]) -> None:
        """Replace the manifest atomically with ``results`` sorted by name."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        tmp = self.path.with_name(f".{self.path.name}.partial")
        text = "".join(json.dumps(r.to_json()) + "\n" for r in sorted(results,
                                                                     key=lambda r: r.name))
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(self.path)


@contextlib.contextmanager
def _exclusive(out_root: Path) -> Iterator[None]:
    """One batch per OUTROOT at a time (advisory lock where the platform has one)."""
    try:
        import fcntl
    except ImportError:  # not on POSIX: no lock
        yield
        return
    with _writable(out_root / LOCK_NAME) as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError("another flexplan batch is writing to this folder",
                             file=str(out_root)) from None
        yield


def _writable(path: Path) -> IO[str]:
    try:
        return path.open("w", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot be written ({exc.strerror or exc})", file=str(path)) from None


def _prepare_root(out_root: Path) -> None:
    if out_root.exists() and not out_root.is_dir():
        raise InputError("exists and is not a folder", file=str(out_root))
    try:
        out_root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the folder ({exc.strerror or exc})",
                         file=str(out_root)) from None


OnResult = Callable[[JobResult, int, int], None]


def run_batch(jobs: Sequence[Job], out_root: str | Path, *, workers: int | None = None,
              force: bool = False, on_result: OnResult | None = None,
              mp_context: BaseContext | None = None) -> BatchResult:
    """Run ``jobs`` in ``workers`` processes, writing ``OUTROOT/<name>`` and the manifest.

    A failing job stops none of the others. When a worker process dies (killed, out of
    memory), the pool goes with it: the jobs that had not finished run again one at a time,
    each in a process of its own, so only the culprit is reported as ``error``.
    ``on_result(result, done, total)`` is called in this process as each job finishes. An
    interruption (KeyboardInterrupt or any other exception raised here) stops the workers,
    whose running jobs write nothing, leaves a sorted manifest of the finished jobs and is
    re-raised.
    """
    out_root = Path(out_root)
    _prepare_root(out_root)
    n_workers = workers or default_workers(len(jobs))
    results: dict[str, JobResult] = {}

    def record(result: JobResult) -> None:
        results[result.name] = result
        manifest.append(result)
        if on_result is not None:
            on_result(result, len(results), len(jobs))

    with _exclusive(out_root):
        manifest = Manifest(out_root / MANIFEST_NAME)
        try:
            lost = _run_pool(jobs, out_root, n_workers, force, record, mp_context)
            for job in lost:  # isolate them: a second death is this job's own
                if _run_pool([job], out_root, 1, force, record, mp_context):
                    record(_lost_result(job, "the worker process died (killed by a signal, "
                                        "or out of memory?)"))
        finally:
            manifest.finish(list(results.values()))
    ordered = tuple(sorted(results.values(), key=lambda r: r.name))
    return BatchResult(results=ordered, manifest=manifest.path, workers=n_workers)


def _run_pool(jobs: Sequence[Job], out_root: Path, workers: int, force: bool,
              record: Callable[[JobResult], None], mp_context: BaseContext | None
              ) -> list[Job]:
    """Run ``jobs`` in one pool; the jobs lost to a dead worker process are returned."""
    lost: list[Job] = []
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp_context,
                               initializer=_worker_init)
    try:
        # the CPUs left over per job go to its plans of step_method auto
        plan_workers = max(1, available_cores() // workers)
        futures: dict[Future[JobResult], Job] = {
            pool.submit(run_job, job, out_root, force, plan_workers): job for job in jobs}
        for future in as_completed(futures):
            job = futures[future]
            try:
                record(future.result())
            except BrokenProcessPool:
                lost.append(job)
            except Exception as exc:  # the result could not come back (pickling, ...)
                record(_lost_result(job, _one_line(f"internal error: {type(exc).__name__}: "
                                                   f"{exc}")))
    except BaseException:
        _terminate(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return sorted(lost, key=lambda j: j.name)


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop a pool's workers now: SIGTERM each, kill the ones that linger.

    The pool then sees its workers gone and fails the queued jobs; the caller's
    ``shutdown(wait=True)`` joins its manager thread (so nothing is left for exit time).
    """
    # The executor has no public way to stop running work; its worker table is the handle.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for p in processes:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + TERMINATE_GRACE_S
    for p in processes:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join()
