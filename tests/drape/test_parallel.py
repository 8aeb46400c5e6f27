"""Plans side by side (``flexplan.drape.parallel``) give what trying them in turn gives.

``first_ok`` must return the results of its tasks in order up to the first ok one, as a
loop over them would, whichever finishes first; stop the tasks no longer needed; raise a
task's failure only where the loop would have met it. ``step_method`` auto's plans with
two workers must be the plans of one worker, to the waypoint."""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from pathlib import Path

import numpy as np
import pytest

from flexplan.drape import incremental as inc
from flexplan.drape import parallel

pytestmark = pytest.mark.skipif(not parallel.can_fork(), reason="needs fork")


def task(value, ok: bool, *, wait_for=None, then_set=None, pid_file=None, sleep=0.0):
    """A task returning (value, ok); optionally it waits for one event (up to 30 s, and
    returns whether it came), sets another, writes its pid, sleeps."""
    def run(progress):
        if pid_file is not None:
            Path(pid_file).write_text(str(os.getpid()))
        if then_set is not None:
            then_set.set()
        seen = wait_for.wait(30.0) if wait_for is not None else None
        if progress is not None:
            progress({"value": value})
        time.sleep(sleep)
        return value, ok, seen
    return run


def is_ok(result) -> bool:
    return result[1]


def test_results_come_in_order_up_to_the_first_ok_one_whichever_ends_first():
    # task 1 waits for task 2 to have started: they run at the same time, and task 2 (not
    # ok) ends first; the answer is still task 1's, not ok, then task 2's, then task 3's
    started = mp.get_context("fork").Event()
    tasks = [task("a", False, wait_for=started), task("b", False, then_set=started),
             task("c", True), task("d", True)]
    nexts, seen = [], []
    out = parallel.first_ok(tasks, is_ok, workers=2, progress=seen.append,
                            on_next=lambda i, r: nexts.append((i, r[0])))
    assert [r[0] for r in out] == ["a", "b", "c"]
    assert out[0][2] is True, "task 2 must have run beside task 1"
    assert nexts == [(0, "a"), (1, "b")]
    assert {"value": "a"} in seen and {"value": "d"} not in seen
    # one after another, in this process: the same
    ev = mp.get_context("fork").Event()
    ev.set()
    alone = parallel.first_ok([task("a", False, wait_for=ev), task("b", False),
                               task("c", True), task("d", True)], is_ok, workers=1)
    assert [r[:2] for r in alone] == [r[:2] for r in out]


def test_a_task_no_longer_needed_is_stopped(tmp_path):
    pid_file = tmp_path / "pid"
    started = mp.get_context("fork").Event()
    out = parallel.first_ok([task("a", True, wait_for=started),
                             task("b", True, then_set=started, pid_file=pid_file, sleep=600)],
                            is_ok, workers=2)
    assert [r[0] for r in out] == ["a"]
    pid = int(pid_file.read_text())
    with pytest.raises(ProcessLookupError):  # gone, and reaped
        os.kill(pid, 0)


def failing(progress):
    raise ValueError("boom")


def test_a_failure_is_raised_only_where_trying_in_turn_meets_it():
    started = mp.get_context("fork").Event()
    # task 2 fails (at once), but task 1 is ok: never needed
    out = parallel.first_ok([task("a", True, wait_for=started, sleep=0.2),
                             lambda p: (started.set(), failing(p))], is_ok, workers=2)
    assert [r[0] for r in out] == ["a"]
    # needed, it is raised as itself (the caller maps its type), the worker's traceback
    # in a note
    with pytest.raises(ValueError, match="boom") as info:
        parallel.first_ok([task("a", False), failing], is_ok, workers=2)
    assert any("worker process of plan 2" in n and "failing" in n
               for n in info.value.__notes__)
    # a worker killed outright: the caller learns it
    with pytest.raises(parallel.WorkerError, match="ended without a result"):
        parallel.first_ok([task("a", False), lambda p: os.kill(os.getpid(), 9)], is_ok,
                          workers=2)


def test_no_further_task_starts_once_the_budget_says_stop():
    calls = []

    def budget():
        calls.append(1)
        return False

    out = parallel.first_ok([task("a", False), task("b", True)], is_ok, workers=2,
                            may_continue=budget)
    assert [r[0] for r in out] == ["a"] and calls


def test_auto_side_by_side_is_the_plan_of_one_after_another(monkeypatch):
    # the first linearized plan is made to fail at its start; the second (smaller first
    # trust region) is then the plan, whether it ran beside the first or after it (with 12
    # rounds a step: with the default 8 the 2D plan from radius 0.125 is not ok)
    from tests.drape.test_linear_step import kit_problem

    run = inc._Drape.run

    def fail_first(self, t0):
        if self.settings.step_method == "linearized" and self.linear_radius == inc.LINEAR_RADIUS:
            time.sleep(0.5)  # let the second plan start beside it
            return self.refuse(["forced to fail"], "optimized", t0)
        return run(self, t0)

    monkeypatch.setattr(inc._Drape, "run", fail_first)
    one = inc.plan_drape(kit_problem("2d", linear_rounds=12), workers=1)
    seen = []
    two = inc.plan_drape(kit_problem("2d", linear_rounds=12), workers=2, progress=seen.append)
    assert one.ok and two.ok
    assert two.settings.step_method == "linearized"
    assert (two.quality.iterations, two.evaluations) == (one.quality.iterations,
                                                         one.evaluations)
    assert len(two.waypoints) == len(one.waypoints)
    for a, b in zip(one.waypoints, two.waypoints, strict=True):
        np.testing.assert_array_equal(a.positions, b.positions)
        assert a.state == b.state
    strip = [{k: v for k, v in a.items() if k != "wall_time_s"} for a in one.earlier_attempts]
    assert strip == [{k: v for k, v in a.items() if k != "wall_time_s"}
                     for a in two.earlier_attempts]
    assert len(strip) == 1 and "forced to fail" in strip[0]["reason"]
    notice = [i for i, info in enumerate(seen) if "attempt" in info]
    assert len(notice) == 1 and seen[notice[0]]["trust_radius"] == inc.RETRY_LINEAR_RADII[0]
    # each attempt's own wall time, within the whole call's
    assert 0 < two.earlier_attempts[0]["wall_time_s"] <= two.wall_time


@pytest.mark.parametrize(("v2", "v1", "limit"), [
    ("max 100000\n", None, None),
    ("150000 100000\n", None, 1.5),
    ("400000 100000\n", None, 4.0),
    (None, ("-1", "100000"), None),
    (None, ("50000", "100000"), 0.5),
    (None, None, None),
])
def test_a_containers_cpu_limit_caps_the_cores(tmp_path, monkeypatch, v2, v1, limit):
    # a container limited to 1.5 CPUs (docker --cpus, a Kubernetes limit) sees all of the
    # host's cores in its affinity; two plans side by side would share one CPU's quota
    paths = {"CGROUP_CPU_MAX": tmp_path / "cpu.max",
             "CGROUP_V1_QUOTA": tmp_path / "cfs_quota_us",
             "CGROUP_V1_PERIOD": tmp_path / "cfs_period_us"}
    for name, path in paths.items():
        monkeypatch.setattr(parallel, name, path)
    if v2 is not None:
        paths["CGROUP_CPU_MAX"].write_text(v2)
    if v1 is not None:
        paths["CGROUP_V1_QUOTA"].write_text(v1[0])
        paths["CGROUP_V1_PERIOD"].write_text(v1[1])
    assert parallel.cgroup_cpu_limit() == limit
    monkeypatch.setattr(parallel.os, "sched_getaffinity", lambda pid: {0, 1, 2, 3, 4, 5})
    expected = 6 if limit is None else max(1, min(6, int(limit)))
    assert parallel.available_cores() == expected
    assert parallel.default_workers() == min(parallel.DEFAULT_WORKERS, expected)


def test_workers_die_with_their_parent(tmp_path):
    # a flexplan killed outright (SIGKILL: no clean-up runs) must not leave its plans
    # running on: the kernel ends the workers with it (Linux)
    import subprocess
    import sys

    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux's")
    # each worker writes its pid to a file of its own, whole (a rename): two workers
    # writing one file raced (the reader saw it truncated by the second)
    script = f"""
import os
import time
from pathlib import Path
from flexplan.drape import parallel
def slow(progress):
    part = Path({str(tmp_path)!r}) / f"{{os.getpid()}}.part"
    part.write_text(str(os.getpid()))
    os.replace(part, part.with_suffix(".pid"))
    time.sleep(600)
parallel.first_ok([slow, slow], lambda r: True, workers=2)
"""
    parent = subprocess.Popen([sys.executable, "-c", script])
    workers = []
    try:
        for _ in range(300):  # up to 30 s for both workers to start
            pid_files = sorted(tmp_path.glob("*.pid"))
            if len(pid_files) == 2:
                break
            time.sleep(0.1)
        workers = [int(f.read_text()) for f in pid_files]
        assert len(workers) == 2, "the two workers did not start"
        for worker in workers:
            os.kill(worker, 0)  # running
    finally:
        parent.kill()
        parent.wait()
    for worker in workers:
        for _ in range(300):  # up to 30 s for the kernel to end it
            try:
                os.kill(worker, 0)
            except ProcessLookupError:
                break
            # a zombie until init reaps it: the state in /proc says
            stat = Path(f"/proc/{worker}/stat")
            if stat.exists() and stat.read_text().rsplit(")", 1)[1].split()[0] == "Z":
                break
            time.sleep(0.1)
        else:
            pytest.fail(f"worker {worker} still running after its parent was killed")


def test_the_collector_sees_everything_again_once_the_workers_are_done():
    # first_ok freezes the collector's objects before each fork (the workers would copy
    # the pages they share with this process); this process must not keep them frozen
    import gc

    out = parallel.first_ok([task("a", False), task("b", True)], is_ok, workers=2)
    assert [r[0] for r in out] == ["a", "b"]
    assert gc.get_freeze_count() == 0
    # a caller that froze its own objects (a preloading server) keeps them frozen
    gc.freeze()
    try:
        kept = gc.get_freeze_count()
        assert kept > 0
        parallel.first_ok([task("a", False), task("b", True)], is_ok, workers=2)
        assert gc.get_freeze_count() >= kept
    finally:
        gc.unfreeze()
