"""Output folders under concurrency and faults: one run at a time per folder (a lock), the
temporaries of killed runs removed by the next run, a mission folder complete or absent."""

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from propsched.cli import main

MISSION_TEXT = ("step,phase,altitude_m,velocity_mps,thrust_N\n"
                "1,climb,1000,80,6500\n2,cruise,3048,114.15,3300\n")


@pytest.fixture
def mission(tmp_path):
    path = tmp_path / "m3.csv"
    path.write_text(MISSION_TEXT)
    return path


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_second_run_on_the_same_folder_is_refused(tmp_path, mission, capsys):
    from propsched.io import output_lock

    out = tmp_path / "out"
    with output_lock(out):  # another run (this process) holds the folder
        code = main(["schedule", str(mission), "--nogo", "none", "--mode", "multi",
                     "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "another propsched run" in err and "\n" not in err
    assert not out.exists()
    assert main(["schedule", str(mission), "--nogo", "none", "--mode", "multi",
                 "--out", str(out)]) == 0  # the lock was released


def test_leftovers_of_a_killed_run_are_cleaned(tmp_path, mission):
    """A stale lock (dead process), 0-byte atomic temporaries and a staging folder, as SIGKILL
    leaves them, are removed by the next run on the folder."""
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / ".out.propsched-lock").write_text(f"{socket.gethostname()} {_dead_pid()}")
    (out / ".summary.json.ab12cd34.tmp").write_bytes(b"")
    (out / "sub").mkdir()
    (out / "sub" / ".state.npz.x_y9z8w7.tmp").write_bytes(b"")
    stage = tmp_path / ".out.staging-q1w2e3r4"
    stage.mkdir()
    (stage / "schedule_multi.csv").write_text("partial")
    (out / "keep.txt").write_text("user file")
    assert main(["schedule", str(mission), "--nogo", "none", "--mode", "multi",
                 "--out", str(out)]) == 0
    left = sorted(p.name for p in tmp_path.rglob(".*"))
    assert left == [], left
    assert (out / "keep.txt").read_text() == "user file"
    assert (out / "summary.json").is_file()


def test_clean_stale_keeps_ordinary_files(tmp_path):
    from propsched.io import clean_stale

    (tmp_path / ".hidden_config").write_text("x")
    (tmp_path / "data.tmp").write_text("x")
    (tmp_path / ".a.12345678.tmp").write_text("")
    assert [p.name for p in clean_stale(tmp_path)] == [".a.12345678.tmp"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [".hidden_config", "data.tmp"]


@pytest.mark.parametrize("where", ["command", "figure child"])
def test_an_interrupted_write_leaves_no_mission_folder(tmp_path, mission, monkeypatch, where):
    """Ctrl-C while the figures are drawn (CSVs and summary.json already written), in the
    command's process or in its forked figure child (whose interrupt comes back to the
    parent): the mission folder is absent, not half-written, and no staging folder remains."""
    import propsched.schedule.plots as plots

    command, save = os.getpid(), plots._save

    def interrupted(*a, **k):
        if (os.getpid() == command) == (where == "command"):
            raise KeyboardInterrupt
        return save(*a, **k)

    monkeypatch.setattr(plots, "_save", interrupted)
    out = tmp_path / "out"
    code = main(["schedule", str(mission), "--nogo", "none", "--mode", "multi",
                 "--out", str(out)])
    assert code == 130
    assert not out.exists()
    assert sorted(os.listdir(tmp_path)) == ["m3.csv"]


def test_a_rerun_replaces_the_files_of_an_existing_folder(tmp_path, mission):
    out = tmp_path / "out"
    args = ["schedule", str(mission), "--nogo", "none", "--mode", "multi", "--out", str(out)]
    assert main(args) == 0
    first = (out / "schedule_multi.csv").read_bytes()
    (out / "report.html").write_text("kept")
    assert main(args) == 0
    assert (out / "schedule_multi.csv").read_bytes() == first
    assert (out / "report.html").read_text() == "kept"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m3.csv", "out"]


def test_batch_jobs_carry_absolute_paths(tmp_path, monkeypatch):
    """Paths are resolved on the client: a Dask worker started in another folder gets
    absolute mission, propeller, no-go and output paths."""
    from schedule_cases import write_nogo

    import propsched.commands.schedule as cmd

    (tmp_path / "a.csv").write_text(MISSION_TEXT)
    (tmp_path / "b.csv").write_text(MISSION_TEXT)
    write_nogo(tmp_path / "nogo.json", [])
    seen = []

    class Recorder:
        def __init__(self, *a):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *a):
            return False

        def map(self, fn, jobs):
            seen.extend(jobs)
            return [{"mission": Path(j.mission).stem, "status": "ok", "error": ""}
                    for j in jobs]

    monkeypatch.setattr(cmd, "engine", Recorder)
    monkeypatch.chdir(tmp_path)
    assert main(["schedule", "a.csv", "b.csv", "--nogo", "nogo.json", "--out", "o"]) == 0
    assert len(seen) == 2
    for job in seen:
        for p in (job.mission, job.nogo, job.out_dir):
            assert Path(p).is_absolute(), p


def test_a_failed_run_leaves_no_folder_made_for_its_lock(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("step,phase,altitude_m,velocity_mps,thrust_N\n1,takeoff,0,47.3,250000\n")
    out = tmp_path / "a" / "b" / "out"
    assert main(["schedule", str(bad), "--nogo", "none", "--mode", "multi",
                 "--out", str(out)]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]
