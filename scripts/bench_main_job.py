"""Whole-process benchmark of the default main job (``python scripts/bench_main_job.py --help``).

The README's main command, ``python -m propsched schedule missions/reference_103.csv --out X``
(every default: both modes, ``--nogo auto`` Campbell bands, diagnostics with the power map,
figures), run N times as a fresh process each; prints each run's wall time, CPU time (user +
sys, ``os.wait4``: the process and the forked helpers it waited for) and peak RSS
(``ru_maxrss``: the largest of those processes, not their sum), then the medians and the
minima (on a shared machine the minimum is the run least slowed by the others).

``--src`` runs another checkout's ``src`` (e.g. ``--src /work/wt-old/src``), ``--mission`` another
mission CSV, ``--extra`` appends options to the command (e.g. ``--extra "--compressibility off
--no-diagnostics"`` for the job without the features added after 263dabd). Each may be given
once (for every case) or once per case: several cases alternate run by run, so a change of
machine load hits all of them alike. The load average is printed before and after (the
machine is shared: compare CPU times when it is busy).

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


def run_once(src: Path, mission: Path, out: Path, extra: list[str]) -> dict:
    """One whole ``propsched schedule`` process: wall [s], CPU [s], peak RSS [MiB], exit code."""
    cmd = [sys.executable, "-m", "propsched", "schedule", str(mission), "--out", str(out),
           *extra]
    env = dict(os.environ, PYTHONPATH=str(src))
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)  # usage includes the children it waited for
    wall = time.perf_counter() - t0
    rc = os.waitstatus_to_exitcode(status)
    tail = err.decode(errors="replace").strip().splitlines()[-1:] if rc else []
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime,
            "rss": usage.ru_maxrss / 1024.0, "rc": rc, "error": tail}


def _per_case(values, n: int, name: str) -> list:
    if len(values) == 1:
        return values * n
    if len(values) != n:
        raise SystemExit(f"bench_main_job: give {name} once or once per case ({n})")
    return values


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-n", "--runs", type=int, default=3, help="runs per case (default 3)")
    p.add_argument("--src", action="append", default=None,
                   help="a checkout's src folder (repeatable; default: this one's)")
    p.add_argument("--mission", action="append", default=None,
                   help="mission CSV (repeatable; default missions/reference_103.csv)")
    p.add_argument("--extra", action="append", default=None,
                   help="options appended to the command (repeatable)")
    args = p.parse_args(argv)
    n = max(len(args.src or [1]), len(args.mission or [1]), len(args.extra or [1]))
    cases = list(zip(_per_case([Path(s).resolve() for s in args.src or [ROOT / "src"]], n,
                               "--src"),
                     _per_case([Path(m).resolve() for m in args.mission or [MISSION]], n,
                               "--mission"),
                     _per_case(args.extra or [""], n, "--extra"), strict=True))
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} "
          f"({os.cpu_count()} CPUs)")
    for k, (src, mission, extra) in enumerate(cases):
        print(f"case {k + 1}: PYTHONPATH={src} python -m propsched schedule {mission} "
              f"--out TMP {extra}".rstrip())
    runs: list[list[dict]] = [[] for _ in cases]
    with tempfile.TemporaryDirectory(prefix="bench_main_") as tmp:
        print(f"{'run':>4}  {'case':>4}{'wall [s]':>10}{'CPU [s]':>9}{'peak RSS [MiB]':>16}")
        for i in range(args.runs):
            for k, (src, mission, extra) in enumerate(cases):
                r = run_once(src, mission, Path(tmp) / f"out_{i}_{k}", shlex.split(extra))
                runs[k].append(r)
                note = ("" if r["rc"] == 0
                        else f"  FAILED (exit {r['rc']}): {' '.join(r['error'])}")
                print(f"{i + 1:>4}  {k + 1:>4}{r['wall']:>10.2f}{r['cpu']:>9.2f}"
                      f"{r['rss']:>16.0f}{note}", flush=True)
    for name, stat in (("median", statistics.median), ("min", min)):
        print(f"{name}:")
        for k, rs in enumerate(runs):
            print(f"      {k + 1:>4}{stat(r['wall'] for r in rs):>10.2f}"
                  f"{stat(r['cpu'] for r in rs):>9.2f}{stat(r['rss'] for r in rs):>16.0f}")
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0 if all(r["rc"] == 0 for rs in runs for r in rs) else 1


if __name__ == "__main__":
    sys.exit(main())
