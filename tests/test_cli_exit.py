"""The process entry point (propsched.cli.run): main's exit code, complete stdout and stderr,
without the interpreter's teardown."""

import os
import subprocess
import sys
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")
MISSION_TEXT = ("step,phase,altitude_m,velocity_mps,thrust_N\n"
                "1,climb,1000,80,6500\n2,cruise,3048,114.15,3300\n")


def _run(*args, cwd):
    env = dict(os.environ, PYTHONPATH=SRC)
    return subprocess.run([sys.executable, "-m", "propsched", *args], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=300)


def test_exit_codes_and_messages_come_through(tmp_path):
    assert _run("--help", cwd=tmp_path).returncode == 0
    usage = _run("schedule", cwd=tmp_path)  # argparse: the mission is missing
    assert usage.returncode == 2 and "mission" in usage.stderr
    missing = _run("schedule", "nope.csv", cwd=tmp_path)
    assert missing.returncode == 2
    assert missing.stderr.strip() == "propsched: error: mission file not found: nope.csv"


def test_a_run_prints_everything_and_writes_complete_files(tmp_path):
    (tmp_path / "m.csv").write_text(MISSION_TEXT)
    done = _run("schedule", "m.csv", "--mode", "multi", "--nogo", "none", "--plots", "none",
                "--out", "out", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.rstrip().splitlines()[-1].startswith("wrote ")  # the last line flushed
    assert (tmp_path / "out" / "summary.json").read_text().rstrip().endswith("}")
