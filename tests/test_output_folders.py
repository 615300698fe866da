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


#: a child that leaves what SIGKILL leaves: an atomic temporary in the folder and in a
#: subfolder, a staging folder beside it, and its lock
KILLED_CHILD = """
import os, signal, sys
from pathlib import Path
from propsched import io as folders
out = Path(sys.argv[1])
held = [folders.output_lock(out), folders.atomic_path(out / "summary.json"),
        folders.atomic_path(out / "sub" / "state.npz"), folders.staged_folder(out)]
entered = [cm.__enter__() for cm in held]  # kept referenced: never closed
(entered[-1] / "schedule_multi.csv").write_text("partial")
os.kill(os.getpid(), signal.SIGKILL)
"""


def _child(code, *args, **kw):
    import propsched  # the child runs the propsched under test

    env = {**os.environ, "PYTHONPATH": str(Path(propsched.__file__).parents[1])}
    return subprocess.Popen([sys.executable, "-c", code, *map(str, args)], env=env, **kw)


def test_leftovers_of_a_killed_run_are_cleaned(tmp_path, mission):
    """A stale lock (dead process), atomic temporaries and a staging folder, as SIGKILL
    leaves them (made by a real killed run), are removed by the next run on the folder."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("user file")
    _child(KILLED_CHILD, out).wait()
    left = sorted(p.name for p in tmp_path.rglob(".*"))
    assert len(left) == 5, left  # lock, two temporaries, the staging folder and its marker
    assert main(["schedule", str(mission), "--nogo", "none", "--mode", "multi",
                 "--out", str(out)]) == 0
    left = sorted(p.name for p in tmp_path.rglob(".*"))
    assert left == [], left
    assert (out / "keep.txt").read_text() == "user file"
    assert (out / "summary.json").is_file()


def test_user_files_that_look_like_temporaries_are_kept(tmp_path, mission):
    """Issue 25 case 2: names like the temporaries of old versions, without propsched's
    prefix and marker, are the user's."""
    out = tmp_path / "out"
    (out / "sub").mkdir(parents=True)
    user = [out / ".notes.txt.abcdefgh.tmp", out / "sub" / ".draft.md.12345678.tmp",
            out / ".thesis.staging-abcdefgh" / "chapter1.tex",
            tmp_path / ".out.staging-abcdefgh" / "x.txt",
            # propsched's pattern but no marker inside: not provably propsched's
            tmp_path / f".out.propsched-staging-00000000-{_dead_pid()}-abcdef12" / "y.txt"]
    for p in user:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text("mine")
    assert main(["schedule", str(mission), "--nogo", "none", "--mode", "multi", "--plots",
                 "none", "--no-diagnostics", "--out", str(out)]) == 0
    assert [p.read_text() for p in user] == ["mine"] * len(user)


#: a child holding run A: the lock of P/a and a staging folder with a result in it, until
#: told to publish on stdin
LIVE_CHILD = """
import sys
from pathlib import Path
from propsched import io as folders
final = Path(sys.argv[1])
with folders.output_lock(final), folders.staged_folder(final) as stage:
    (stage / "schedule_multi.csv").write_text("A")
    (stage / "summary.json").write_text("{}")
    print("ready", flush=True)
    sys.stdin.readline()
"""


def test_a_run_never_deletes_another_live_runs_staging(tmp_path, mission):
    """Issue 25 case 1: run A writes P/a (staging beside it, in P) while run B starts on P:
    B's cleanup keeps A's staging folder, and A publishes all its files."""
    parent = tmp_path / "P"
    child = _child(LIVE_CHILD, parent / "a", stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                   text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        assert main(["schedule", str(mission), "--nogo", "none", "--mode", "multi",
                     "--plots", "none", "--no-diagnostics", "--out", str(parent)]) == 0
    finally:
        child.communicate("go\n", timeout=60)
    assert child.returncode == 0
    assert sorted(p.name for p in (parent / "a").iterdir()) == ["schedule_multi.csv",
                                                               "summary.json"]


def test_a_live_runs_temporaries_survive_cleanup(tmp_path):
    from propsched.io import atomic_path, clean_stale

    with atomic_path(tmp_path / "x.csv") as tmp:  # this live process owns it
        tmp.write_text("writing")
        assert clean_stale(tmp_path) == []
        assert tmp.read_text() == "writing"
    assert (tmp_path / "x.csv").read_text() == "writing"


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


def test_a_rerun_leaves_no_result_of_the_earlier_run(tmp_path, mission):
    """A run into a folder holding an earlier run's results (with no-go bands, both modes)
    that writes fewer files (no bands, multi only, no figures) removes the earlier results it
    does not write again: schedule_three.csv, the *_unconstrained.csv and figures of the
    first run stayed beside the new summary.json before. The user's own files are kept."""
    out = tmp_path / "out"
    nogo = Path(__file__).resolve().parents[1] / "missions" / "nogo_paper.json"
    assert main(["schedule", str(mission), "--nogo", str(nogo), "--no-diagnostics",
                 "--out", str(out)]) == 0
    first = set(os.listdir(out))
    assert {"schedule_three.csv", "schedule_multi_unconstrained.csv", "fig16_rpm.png"} <= first
    (out / "notes.txt").write_text("kept")
    (out / "fig_mine.txt").write_text("kept")
    assert main(["schedule", str(mission), "--nogo", "none", "--mode", "multi",
                 "--plots", "none", "--no-diagnostics", "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == ["fig_mine.txt", "notes.txt", "schedule_multi.csv",
                                       "summary.json"]


def test_staged_folder_removes_only_the_owned_names_not_written_again(tmp_path):
    from propsched.io import staged_folder

    final = tmp_path / "run"
    final.mkdir()
    for name in ("fig1.png", "fig2.png", "a.csv", "summary.json", "fig_user.txt"):
        (final / name).write_text("old")
    (final / "figdir.png").mkdir()  # a folder of an owned name is not a result: kept
    (final / "fig3.png").symlink_to(final / "a.csv")  # nor a link
    with staged_folder(final, owned=("fig*.png", "summary.json")) as stage:
        (stage / "fig1.png").write_text("new")
        (stage / "summary.json").write_text("new")
    assert sorted(os.listdir(final)) == ["a.csv", "fig1.png", "fig3.png", "fig_user.txt",
                                         "figdir.png", "summary.json"]
    assert (final / "fig1.png").read_text() == "new"
    with staged_folder(final) as stage:  # no owned names: nothing removed (the former rule)
        (stage / "summary.json").write_text("newer")
    assert "fig1.png" in os.listdir(final)
    # a folder without an earlier run's summary is the user's: a file there that merely
    # shares a result's name is kept
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "fig_plan.png").write_text("user's")
    with staged_folder(mine, owned=("fig*.png", "summary.json")) as stage:
        (stage / "summary.json").write_text("new")
    assert sorted(os.listdir(mine)) == ["fig_plan.png", "summary.json"]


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


@pytest.mark.parametrize("name", ["...csv", "..csv", ".hidden.csv"])
def test_mission_names_that_are_no_folder_names_are_refused(tmp_path, capsys, name):
    """Issue 25 case 3: a batch's mission folders are DIR/<mission stem>; the stems '..'
    (``...csv``), '.' (``..csv``) and hidden names are refused before any work, and nothing
    is written outside (or into the root of) --out."""
    b = tmp_path / "top" / "b"
    b.mkdir(parents=True)
    (b / name).write_text(MISSION_TEXT)
    (b / "a.csv").write_text(MISSION_TEXT)
    out = tmp_path / "top" / "out"
    code = main(["schedule", str(b / name), str(b / "a.csv"), "--mode", "multi", "--nogo",
                 "none", "--plots", "none", "--no-diagnostics", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "output folder name" in err, err
    assert sorted(p.name for p in (tmp_path / "top").iterdir()) == ["b"]


def test_a_folder_scan_skips_dot_files(tmp_path, monkeypatch):
    import propsched.commands.schedule as cmd

    (tmp_path / "a.csv").write_text(MISSION_TEXT)
    (tmp_path / ".a.csv.swp.csv").write_text(MISSION_TEXT)
    (tmp_path / "..csv").write_text(MISSION_TEXT)
    assert [p.name for p in cmd.mission_paths([tmp_path])] == ["a.csv"]


def test_the_lock_holds_for_every_name_of_the_folder(tmp_path, mission, capsys):
    """Issue 25 case 8: --out X and --out L (a symbolic link to X) exclude each other."""
    from propsched.io import output_lock

    real = tmp_path / "X"
    real.mkdir()
    link = tmp_path / "L"
    link.symlink_to(real)
    with output_lock(real):
        code = main(["schedule", str(mission), "--nogo", "none", "--mode", "multi",
                     "--plots", "none", "--no-diagnostics", "--out", str(link)])
    err = capsys.readouterr().err
    assert code == 2 and "another propsched run" in err
    assert list(real.iterdir()) == []


def test_a_dangling_symlink_out_is_refused_before_the_solve(tmp_path, mission, capsys,
                                                           monkeypatch):
    import propsched.commands.schedule as cmd

    def forbidden(*a, **k):
        raise AssertionError("solved before the output folder was checked")

    monkeypatch.setattr(cmd, "schedule_mission", forbidden)
    link = tmp_path / "L"
    link.symlink_to(tmp_path / "nowhere")
    code = main(["schedule", str(mission), "--nogo", "none", "--mode", "multi", "--plots",
                 "none", "--out", str(link / "sub")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "symbolic link" in err and "\n" not in err, err
    assert not (tmp_path / "nowhere").exists()


@pytest.mark.parametrize("content", [b"", b"garbage", b"\xff\xfe\x00", b"host -1"])
def test_an_empty_or_corrupt_stale_lock_is_recovered(tmp_path, mission, content):
    """A 0-byte lock (left by a full disk) or a garbled one is no live run's: taken over."""
    out = tmp_path / "out"
    (tmp_path / ".out.propsched-lock").write_bytes(content)
    assert main(["schedule", str(mission), "--nogo", "none", "--mode", "multi", "--plots",
                 "none", "--no-diagnostics", "--out", str(out)]) == 0
    assert (out / "summary.json").is_file()
    assert not (tmp_path / ".out.propsched-lock").exists()


def test_a_lock_of_a_reused_pid_is_stale(tmp_path):
    """A lock naming a live process that started after the lock was written (the pid was
    reused) is taken over."""
    from propsched.io import output_lock

    out = tmp_path / "out"
    (tmp_path / ".out.propsched-lock").write_text(f"{socket.gethostname()} {os.getpid()} 1.0")
    with output_lock(out):
        pass


def test_files_get_the_umask_mode_without_changing_it(tmp_path):
    """Temporaries are created with a mode (the kernel applies the umask): the process
    umask is never flipped (threads writing at once would see 0)."""
    from propsched.io import staged_folder, write_text_atomic

    old = os.umask(0o027)
    try:
        write_text_atomic(tmp_path / "a.txt", "x")
        with staged_folder(tmp_path / "run") as stage:
            write_text_atomic(stage / "b.txt", "y")
        assert os.umask(0o027) == 0o027
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "run").stat().st_mode & 0o777 == 0o750
    assert (tmp_path / "run" / "b.txt").stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["b.txt"]


def _disk_full_after(monkeypatch, n_ok: int, spared: str | None = None):
    """os.replace (every atomic write's last step) fails with ENOSPC after ``n_ok`` calls
    (calls for paths holding ``spared`` not counted, nor failed): the disk fills up while
    the outputs are written."""
    import errno

    real, calls = os.replace, []

    def replace(src, dst, *a, **k):
        if spared is not None and spared in str(dst):
            return real(src, dst, *a, **k)
        calls.append(dst)
        if len(calls) > n_ok:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", replace)
    return calls


#: a study small enough for a test with a feasible front (as tests/test_report.py's)
DESIGN = ["design", "--algorithms", "nsga2", "--seeds", "1", "--pop", "16", "--gen", "4",
          "--seed", "1", "--plots", "none"]


def _full_disk_cases(tmp_path, mission):
    other = tmp_path / "m4.csv"
    other.write_text(MISSION_TEXT)
    run = tmp_path / "run"
    run.mkdir()
    (run / "t.csv").write_text("a,b\n1,2\n")
    q = ["--nogo", "none", "--mode", "multi", "--plots", "none", "--no-diagnostics"]
    return {
        "schedule": (["schedule", str(mission), *q], "out"),
        "batch": (["schedule", str(mission), str(other), *q], "out"),
        "campbell": (["campbell", "--plots", "none"], "out"),
        "analyze": (["analyze", "--rpm", "2000", "--velocity", "0:50:10"], "out.csv"),
        "report": (["report", str(run)], "out.html"),
        "design": (DESIGN, "out"),
    }


@pytest.mark.parametrize("command", ["schedule", "batch", "campbell", "analyze", "report",
                                     "design"])
def test_a_full_disk_is_one_line_exit_2_and_no_partial_output(tmp_path, mission, capsys,
                                                              monkeypatch, command):
    """Issue 25 case 9: the disk fills after the first file: one line naming the file, exit
    2 (1 before in schedule, batch, analyze, report), and no partial output (campbell left
    3 files, design 10); a design study keeps its checkpoints for --resume."""
    argv, name = _full_disk_cases(tmp_path, mission)[command]
    out = tmp_path / name
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    # design: its checkpoints are written, its first output fails; one-file outputs fail at
    # once, the others after their first file
    _disk_full_after(monkeypatch, {"design": 0, "analyze": 0, "report": 0}.get(command, 1),
                     spared="checkpoints" if command == "design" else None)
    code = main([*argv, "--out", str(out)])
    err = [line for line in capsys.readouterr().err.splitlines()
           if line.startswith("propsched")]
    assert code in (2, 3) and len(err) >= 1, (code, err)
    assert "No space left on device" in err[-1 if command == "batch" else 0], err
    monkeypatch.undo()
    after = sorted(str(p) for p in tmp_path.rglob("*"))
    new = sorted(set(after) - set(before))
    if command == "design":  # the study's checkpoints stay for --resume, no output file
        assert "checkpoints" not in err[0], err  # the disk filled while writing the outputs
        assert new and all("checkpoints" in p or p == str(out) for p in new), new
    elif command == "batch":  # each mission folder complete or absent; the table is written
        assert code == 3 or code == 2
        for p in new:
            assert not p.endswith(".tmp") and "staging" not in p, new
    else:
        assert new == [], new


def _exit_code(argv) -> int:
    """``main(argv)``'s exit code, argparse's SystemExit included."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("case", ["no feasible design", "bad PROPSCHED_THREADS", "huge --pop"])
def test_a_design_that_fails_on_its_input_leaves_no_checkpoints(tmp_path, capsys,
                                                                monkeypatch, case):
    """Issue 25 case 9: a user error leaves no checkpoints/ (nor the --out it made)."""
    from propsched.config import THREADS_ENV

    argv = ["design", "--algorithms", "nsga2", "--seeds", "1", "--pop", "4", "--gen", "1",
            "--plots", "none"]
    if case == "bad PROPSCHED_THREADS":
        monkeypatch.setenv(THREADS_ENV, "abc")
    if case == "huge --pop":
        argv[argv.index("--pop") + 1] = "1000000000"
    out = tmp_path / "d"
    code = _exit_code([*argv, "--out", str(out)])
    err = [line for line in capsys.readouterr().err.splitlines()
           if line.startswith("propsched")]
    assert code == 2 and len(err) == 1, err
    assert not out.exists()
    kept = tmp_path / "kept"  # an --out that existed keeps everything but this run's files
    kept.mkdir()
    (kept / "notes.txt").write_text("mine")
    assert _exit_code([*argv, "--out", str(kept)]) == 2
    assert sorted(p.name for p in kept.iterdir()) == ["notes.txt"]


def test_leftovers_are_cleaned_through_a_linked_out(tmp_path, mission):
    """--out L (a link to X): a killed run's temporaries inside X are removed, a link inside
    X is not followed."""
    real, link = tmp_path / "X", tmp_path / "L"
    real.mkdir()
    link.symlink_to(real)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (real / "linked").symlink_to(elsewhere)
    _child(KILLED_CHILD, real).wait()
    stale = f".x.csv.propsched-{folders_host()}-{_dead_pid()}-abcdef12.tmp"
    (elsewhere / stale).write_text("")  # behind a link: never removed
    assert main(["schedule", str(mission), "--nogo", "none", "--mode", "multi", "--plots",
                 "none", "--no-diagnostics", "--out", str(link)]) == 0
    assert sorted(p.name for p in real.rglob(".*")) == []
    assert (elsewhere / stale).exists()


def folders_host() -> str:
    from propsched.io.folders import host_id

    return host_id()
