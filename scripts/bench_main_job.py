"""Whole-process benchmark of the default main job (``python scripts/bench_main_job.py --help``).

The README's main command, ``python -m propsched schedule missions/reference_103.csv --out X``
(every default: both modes, ``--nogo auto`` Campbell bands, diagnostics with the power map,
figures), run N times as a fresh process each; prints each run's wall time, CPU time (user +
sys of the child, ``os.wait4``) and peak RSS (``ru_maxrss``), then the medians.

``--extra`` appends options to the command (e.g. ``--extra "--compressibility off --nogo none
--no-diagnostics"`` for the job without the features added after 263dabd); ``--src`` runs
another checkout's ``src`` (e.g. ``--src /work/wt-old/src``); with several ``--src`` the
checkouts alternate run by run, so a change of machine load hits all of them alike. The load
average is printed before and after (the machine is shared: compare CPU times when it is busy).

Target (issue 16): the default job at least 1.5x faster as a whole process than at the start
of that issue (7.5 s wall, 7.8 s CPU measured on the 2-core machine).
"""

from __future__ import annotations

import argparse
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "reference_103.csv"


def run_once(src: Path, out: Path, extra: list[str]) -> dict:
    """One whole ``propsched schedule`` process: wall [s], CPU [s], peak RSS [MiB], exit code."""
    cmd = [sys.executable, "-m", "propsched", "schedule", str(MISSION), "--out", str(out),
           *extra]
    env = dict(os.environ, PYTHONPATH=str(src))
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    rc = os.waitstatus_to_exitcode(status)
    tail = err.decode(errors="replace").strip().splitlines()[-1:] if rc else []
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime,
            "rss": usage.ru_maxrss / 1024.0, "rc": rc, "error": tail}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-n", "--runs", type=int, default=3, help="runs per checkout (default 3)")
    p.add_argument("--src", action="append", default=None,
                   help="a checkout's src folder to run (repeatable; default: this one's)")
    p.add_argument("--extra", default="", help="options appended to the command")
    args = p.parse_args(argv)
    sources = [Path(s).resolve() for s in (args.src or [ROOT / "src"])]
    extra = shlex.split(args.extra)
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} "
          f"({os.cpu_count()} CPUs)")
    print(f"command: python -m propsched schedule {MISSION.relative_to(ROOT)} --out TMP "
          f"{args.extra}".rstrip())
    runs: dict[Path, list[dict]] = {s: [] for s in sources}
    with tempfile.TemporaryDirectory(prefix="bench_main_") as tmp:
        print(f"{'run':>4}  {'src':<40}{'wall [s]':>9}{'CPU [s]':>9}{'peak RSS [MiB]':>16}")
        for k in range(args.runs):
            for s in sources:
                r = run_once(s, Path(tmp) / f"out_{k}_{len(runs[s])}_{sources.index(s)}",
                             extra)
                runs[s].append(r)
                note = ("" if r["rc"] == 0
                        else f"  FAILED (exit {r['rc']}): {' '.join(r['error'])}")
                print(f"{k + 1:>4}  {s!s:<40}{r['wall']:>9.2f}{r['cpu']:>9.2f}"
                      f"{r['rss']:>16.0f}{note}", flush=True)
    print("median:")
    for s, rs in runs.items():
        print(f"      {s!s:<40}{statistics.median(r['wall'] for r in rs):>9.2f}"
              f"{statistics.median(r['cpu'] for r in rs):>9.2f}"
              f"{statistics.median(r['rss'] for r in rs):>16.0f}")
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0 if all(r["rc"] == 0 for rs in runs.values() for r in rs) else 1


if __name__ == "__main__":
    sys.exit(main())
