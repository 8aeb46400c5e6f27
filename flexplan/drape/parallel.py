"""Plans tried in turn, the next one started beside the current one on a free core.

``step_method`` "auto" (``incremental._plan_auto``) tries plans one after another until
one is ok. A plan is single-threaded (one BLAS thread, ``flexplan/__init__.py``) and
deterministic, and no plan depends on another, so with a second core the next plan in
line can run beside the current one, in a forked process: the answer is the one that
trying them in turn gives (the first ok plan, with the plans before it), only sooner when
a plan is not ok. Plans whose answer is no longer needed are stopped. The one difference
from trying them in turn: a plan started early has more of the shared wall-clock budget
left, so a plan that would have been cut short by it may finish.

Fork only (Linux, macOS): the plans are closures over the problem, never pickled; their
results come back pickled through a pipe. Where processes cannot be forked (Windows, or
inside a daemonic worker) the plans run in turn in this process.
"""

from __future__ import annotations

import gc
import multiprocessing as mp
import os
import signal
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any, Generic, TypeVar

T = TypeVar("T")
Progress = Callable[[dict[str, Any]], None]
#: One plan to try: called with a progress callback (or None), returns the plan.
Task = Callable[[Progress | None], T]

#: Plans side by side at most by default (``default_workers``): ``auto`` rarely needs a
#: third plan, and each process holds its own ply model (~100-150 MB on the 3x2 kits).
DEFAULT_WORKERS = 2


#: ``prctl`` option: the signal a process gets when its parent dies (Linux).
PR_SET_PDEATHSIG = 1

#: Where a container's CPU limit is (cgroup v2, then v1): quota and period [us].
CGROUP_CPU_MAX = Path("/sys/fs/cgroup/cpu.max")
CGROUP_V1_QUOTA = Path("/sys/fs/cgroup/cpu/cpu.cfs_quota_us")
CGROUP_V1_PERIOD = Path("/sys/fs/cgroup/cpu/cpu.cfs_period_us")


def available_cores() -> int:
    """Cores this process may run on: those of its CPU affinity, no more than a CPU limit
    of its cgroup allows (a container run with ``--cpus 1`` or a Kubernetes limit of one
    CPU sees every core of the host in its affinity), rounded down, at least 1."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on Linux
        cores = os.cpu_count() or 1
    limit = cgroup_cpu_limit()
    if limit is not None:
        cores = min(cores, int(limit))
    return max(1, cores)


def cgroup_cpu_limit() -> float | None:
    """The CPU limit of this process's cgroup [CPUs], or None where there is none."""
    try:
        if CGROUP_CPU_MAX.exists():
            quota, period = CGROUP_CPU_MAX.read_text().split()[:2]
            return None if quota == "max" else float(quota) / float(period)
        if CGROUP_V1_QUOTA.exists():
            quota_us = float(CGROUP_V1_QUOTA.read_text())
            return (None if quota_us <= 0
                    else quota_us / float(CGROUP_V1_PERIOD.read_text()))
    except (OSError, ValueError, ZeroDivisionError):
        return None
    return None


def default_workers() -> int:
    """Plans side by side by default: one per core, at most ``DEFAULT_WORKERS``."""
    return max(1, min(DEFAULT_WORKERS, available_cores()))


def can_fork() -> bool:
    """Whether this process may fork worker processes (not a daemonic one)."""
    return ("fork" in mp.get_all_start_methods()
            and not mp.current_process().daemon)


class _Running(Generic[T]):
    """A task in a forked process, and the pipe its messages come through."""

    def __init__(self, ctx: Any, task: Task[T], forward: bool):
        self.conn, child = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_child, args=(task, child, forward, os.getpid()),
                                   daemon=True)
        self.process.start()
        child.close()

    def stop(self, *, finished: bool = False) -> None:
        """Stop the process (``finished``: it has sent its result and exits by itself)."""
        if not finished and self.process.is_alive():
            self.process.terminate()
        self.process.join()
        self.conn.close()


def _die_with_parent(parent: int) -> None:
    """Linux: have the kernel kill this worker when its parent dies (a ``flexplan`` killed
    outright, or a batch worker, must not leave plans running on); elsewhere nothing."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # no prctl: not Linux
        return
    if os.getppid() != parent:  # the parent died before the call
        os._exit(1)


def _child(task: Task[Any], conn: Connection, forward: bool, parent: int) -> None:
    """In the forked process: run ``task``, send its progress (``forward``) and its result
    (or the exception it raised, with the traceback's text) to the parent."""
    _die_with_parent(parent)

    def progress(info: dict[str, Any]) -> None:
        conn.send(("progress", info))

    try:
        conn.send(("done", task(progress if forward else None)))
    except BaseException as exc:  # raised again in the parent
        try:
            conn.send(("error", exc, traceback.format_exc()))
        except Exception:  # an exception that does not pickle
            conn.send(("error", RuntimeError(repr(exc)), traceback.format_exc()))
    finally:
        conn.close()


class WorkerError(RuntimeError):
    """A task's worker process ended without a result (killed: a signal, out of memory).
    An exception the task raised is raised as itself, the worker's traceback in a note."""


def first_ok(tasks: list[Task[T]], ok: Callable[[T], bool], *, workers: int,
             progress: Progress | None = None,
             may_continue: Callable[[], bool] = lambda: True,
             on_next: Callable[[int, T], None] | None = None) -> list[T]:
    """The results of ``tasks`` taken in order until one is ``ok``: that one and those
    before it (all of them when none is ok), exactly as running them one after another.

    ``workers`` > 1 (and forking possible): up to that many tasks at once, each in its
    own process, the next in line started as soon as one ends; a task is started only
    while every result before it is unknown or not ok and ``may_continue()`` holds.
    ``progress`` receives the progress of the task whose result comes next in order only.
    When a task's result is not ok and another follows, ``may_continue()`` decides (as
    before starting it one after another) and ``on_next(i, result)`` is told that task
    ``i + 1`` is next. A task's exception is raised where running them in turn would meet
    it (never for a task whose result is not needed).
    """
    if workers <= 1 or len(tasks) <= 1 or not can_fork():
        return _in_turn(tasks, ok, progress, may_continue, on_next)
    ctx = mp.get_context("fork")
    host_froze = gc.get_freeze_count() > 0  # the caller's own freeze is left as it was
    running: dict[int, _Running[T]] = {}
    done: dict[int, T] = {}  # results that came in, by task, not yet taken in order
    results: list[T] = []
    started = 0
    try:
        while True:
            while len(results) in done:  # take the results in order
                i = len(results)
                result = done.pop(i)
                if isinstance(result, BaseException):  # raised where it would have been
                    raise result
                results.append(result)
                if ok(results[-1]) or i + 1 == len(tasks) or not may_continue():
                    return results
                if on_next is not None:
                    on_next(i, results[-1])
            front = len(results)  # the task whose result comes next
            while (started < len(tasks) and len(running) < workers
                   and (started == front or may_continue())):
                # the objects so far out of the collector's sight: a worker's collections
                # would otherwise write to every one of them (their headers), copying the
                # pages it shares with this process (gentle 6x4's process tree: see
                # ``benchmarks/bench_plan.py``)
                gc.freeze()
                running[started] = _Running(ctx, tasks[started], progress is not None)
                started += 1
            by_conn = {r.conn: i for i, r in running.items()}
            for conn in wait(list(by_conn)):
                i = by_conn[conn]
                try:
                    message = conn.recv()
                except EOFError:  # killed (say, out of memory)
                    message = ("lost", None)
                except Exception as exc:  # a result that does not unpickle
                    message = ("lost", f"sent what could not be read ({exc!r})")
                if message[0] == "progress":
                    if i == front and progress is not None:
                        progress(message[1])
                    continue
                stopped = running.pop(i)
                stopped.stop(finished=True)
                if message[0] == "done":
                    done[i] = message[1]
                    continue
                if message[0] == "error":  # the task's own exception, as in this process
                    failure = message[1]
                    failure.add_note(f"(raised in the worker process of plan {i + 1}:\n"
                                     f"{message[2]})")
                else:
                    why = message[1] or ("ended without a result (exit code "
                                         f"{stopped.process.exitcode})")
                    failure = WorkerError(f"plan {i + 1}'s worker process {why}")
                done[i] = failure  # type: ignore[assignment]
    finally:
        for r in running.values():
            r.stop()
        if not host_froze:
            gc.unfreeze()


def _in_turn(tasks, ok, progress, may_continue, on_next):
    """``first_ok`` in this process, one task after another."""
    results = []
    for i, task in enumerate(tasks):
        if i > 0:
            if not may_continue():
                break
            if on_next is not None:
                on_next(i - 1, results[-1])
        results.append(task(progress))
        if ok(results[-1]):
            break
    return results
