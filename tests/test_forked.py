"""The forked background functions of the commands (propsched.commands.forked): the child's
value or exception comes back, a child that dies or cannot send is reported, an abandoned
child is killed, and the schedule command writes the same files with and without forking."""

import json
import os
import time
from pathlib import Path

import pytest
from threadpoolctl import threadpool_info

from propsched.cli import main
from propsched.commands import forked
from propsched.commands.forked import ChildFailed, Forked, SharedQueue
from propsched.errors import UserError

needs_fork = pytest.mark.skipif(not forked.can_fork(), reason="fork-based background only on "
                                "Linux (elsewhere the in-process path below is the one used)")


def _pid_and_blas(x):
    return x, os.getpid(), max(i["num_threads"] for i in threadpool_info()
                                if i["user_api"] == "blas")


def _raise_user_error():
    raise UserError("bad propeller: fix it")


def _unpicklable():
    return lambda: 1


def _die():
    os._exit(3)


@needs_fork
def test_the_value_comes_from_a_child_on_one_blas_thread():
    before = [i["num_threads"] for i in threadpool_info()]
    with Forked(_pid_and_blas, 7) as job:
        x, pid, blas = job.result()
    assert x == 7 and pid != os.getpid()
    assert blas == 1
    assert [i["num_threads"] for i in threadpool_info()] == before  # restored afterwards


@needs_fork
def test_ready_says_whether_the_result_is_there():
    with Forked(time.sleep, 0.3) as job:
        assert not job.ready()
        deadline = time.monotonic() + 30
        while not job.ready() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert job.ready()
        assert job.result() is None and job.ready()


@needs_fork
def test_a_user_error_in_the_child_stays_a_user_error():
    with Forked(_raise_user_error) as job, pytest.raises(UserError, match="bad propeller"):
        job.result()


@needs_fork
def test_an_unpicklable_value_and_a_dead_child_are_reported():
    with Forked(_unpicklable) as job, pytest.raises(ChildFailed, match="failed"):
        job.result()
    with Forked(_die) as job, pytest.raises(ChildFailed, match="exit status 3"):
        job.result()


@needs_fork
def test_an_abandoned_child_is_killed():
    with Forked(time.sleep, 60) as job:
        pid = job._pid
    with pytest.raises(ChildProcessError):  # killed and reaped: no such child any more
        os.waitpid(pid, os.WNOHANG)


def _job(i):
    def run():
        time.sleep(0.002)
        return i, os.getpid()
    return run


def test_a_shared_queue_runs_every_job_once_across_two_processes():
    jobs = [_job(i) for i in range(60)]
    queue = SharedQueue(len(jobs))
    with Forked(queue.drain, jobs) as child:
        mine = queue.drain(jobs)
        theirs = child.result()
    assert sorted(i for i, _ in mine + theirs) == list(range(60))
    assert all(pid == os.getpid() for _, pid in mine)
    if forked.can_fork():
        assert all(pid != os.getpid() for _, pid in theirs)


def test_without_fork_the_function_runs_in_process(monkeypatch):
    monkeypatch.setenv(forked.NO_FORK_ENV, "1")
    with Forked(_pid_and_blas, 5) as job:
        assert job.result()[:2] == (5, os.getpid())
    with Forked(_raise_user_error) as job, pytest.raises(UserError):
        job.result()


MISSION_TEXT = ("step,phase,altitude_m,velocity_mps,thrust_N\n"
                "1,climb,1000,80,6500\n2,climb,2000,95,5200\n3,cruise,3048,114.15,3300\n")


def _without_timings(obj):
    if isinstance(obj, dict):
        return {k: _without_timings(v) for k, v in obj.items()
                if not (k.endswith("wall_s") or k.endswith("_seconds"))}
    if isinstance(obj, list):
        return [_without_timings(v) for v in obj]
    return obj


@needs_fork
def test_the_schedule_command_writes_the_same_files_with_and_without_fork(tmp_path,
                                                                          monkeypatch):
    """--nogo auto with figures: the Campbell bands and the schedule figures come from forked
    children; with PROPSCHED_NO_FORK=1 everything runs in one process. Same bytes (CSVs,
    PNGs), same summary.json up to the timings. (Without the diagnostics, to keep it quick:
    they and the power map run in the parent process either way.)"""
    mission = tmp_path / "m.csv"
    mission.write_text(MISSION_TEXT)
    outs = {}
    for mode in ("fork", "serial"):
        if mode == "serial":
            monkeypatch.setenv(forked.NO_FORK_ENV, "1")
        outs[mode] = tmp_path / mode
        assert main(["schedule", str(mission), "--mode", "multi", "--no-diagnostics",
                     "--out", str(outs[mode])]) == 0
    names = sorted(p.name for p in outs["fork"].iterdir())
    assert names == sorted(p.name for p in outs["serial"].iterdir())
    assert "fig16_rpm.png" in names and "fig13_altitude.png" in names
    for name in names:
        a, b = (outs[m] / name for m in ("fork", "serial"))
        if name == "summary.json":
            assert _without_timings(json.loads(a.read_text())) == _without_timings(
                json.loads(b.read_text()))
        else:
            assert a.read_bytes() == b.read_bytes(), name


def _child_pid_then_sleep(pid_file):
    pid_file.write_text(str(os.getpid()))
    time.sleep(60)


def _alive(pid: int) -> bool:
    """Running (a zombie, dead but not yet reaped by an init that may never do it, is not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


@needs_fork
def test_the_child_dies_with_its_parent(tmp_path):
    """A command killed outright (SIGKILL, no cleanup) leaves no background child running."""
    import signal
    import subprocess
    import sys

    pid_file = tmp_path / "child.pid"
    code = ("import sys, time; sys.path[:0] = [sys.argv[1]]; from pathlib import Path; "
            "from test_forked import _child_pid_then_sleep; "
            "from propsched.commands.forked import Forked; "
            "job = Forked(_child_pid_then_sleep, Path(sys.argv[2])); time.sleep(60)")
    parent = subprocess.Popen([sys.executable, "-c", code, str(Path(__file__).parent),
                               str(pid_file)])
    deadline = time.monotonic() + 30
    while not (pid_file.exists() and pid_file.read_text()) and time.monotonic() < deadline:
        time.sleep(0.05)
    child = int(pid_file.read_text())
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    while time.monotonic() < deadline:
        if not _alive(child):
            break
        time.sleep(0.05)
    else:
        os.kill(child, signal.SIGKILL)
        pytest.fail("the background child outlived its killed parent")
