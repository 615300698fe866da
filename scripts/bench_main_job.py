"""Whole-process benchmark of the default main job, with its parts (``--help`` for options).

The README's main command, ``python -m propsched schedule missions/reference_103.csv --out X``
(every default: both modes, ``--nogo auto`` Campbell bands, diagnostics with the power map,
figures), run N times as a fresh process each; prints each run's wall time, CPU time (user +
sys, ``os.wait4``: the process and the forked helpers it waited for) and peak RSS
(``ru_maxrss``: the largest of those processes, not their sum), then the medians and the
minima (on a shared machine the minimum is the run least slowed by the others).

``--old PATH`` adds a second case, another checkout (``PATH/src``, e.g. a ``git worktree`` of
263dabd), run alternately with this one, so a change of machine load hits both alike.
``--src`` (repeatable) names the ``src`` folders directly, ``--mission`` another mission CSV,
``--extra`` appends options to the command (e.g. ``--extra "--compressibility off
--no-diagnostics"``); each is given once (for every case) or once per case.

Parts (``--parts K``, default 1): K more runs per case, each in a fresh process sampled by
a CPU-time signal (``SIGPROF`` every 5 ms of process CPU, every thread counted; a few per
cent of overhead) with ``PROPSCHED_NO_FORK=1`` (the Campbell bands and the figures
in-process, so every part is in the one profile: the same work on one process). Each
sample's CPU goes to the innermost frame of its stack that names a part (an import anywhere
in the stack makes it "imports"); the table gives the CPU seconds per part, the median over
the K runs:

* imports: module loading (``importlib``), wherever it happens;
* polar load: the polar database and the blended section tables (``load_database``,
  ``polar_table`` and what they call);
* Campbell: the ``--nogo auto`` blade dynamics (``propsched/structure``, ``load_bands``);
* 3-speed assignment: the exact-BEM search of the step -> level assignment;
* NLP: the rest of ``schedule_mission`` (the NLP solves, the band enumeration, checks);
* polish: the exact-BEM rpm polish;
* diagnostics: the power map and the schedule diagnostics;
* figures: matplotlib drawing and the plot modules;
* other: the rest (argument parsing, mission and propeller loading, writing the files).

The load average is printed before and after (the machine is shared: compare CPU times
when it is busy, and only the ratios of cases run in the same call).
"""

from __future__ import annotations

import argparse
import json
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

#: (part, test on (function name, file path)) in order: the first test a frame passes names
#: its part; a sample goes to the innermost frame with a part.
PART_RULES = (
    ("figures", lambda fn, f: "/matplotlib/" in f or f.endswith("plots.py")),
    ("polar load", lambda fn, f: fn in {"load_database", "_load_cached", "polar_table",
                                        "PolarDatabase.__init__", "station_levels"}),
    ("Campbell", lambda fn, f: "/propsched/structure/" in f or fn == "load_bands"),
    ("3-speed assignment", lambda fn, f: f.endswith("schedule/assignment.py")),
    ("polish", lambda fn, f: f.endswith("schedule/polish.py")),
    ("diagnostics", lambda fn, f: f.endswith("schedule/diagnostics.py")),
    ("NLP", lambda fn, f: fn == "schedule_mission"),
)
PARTS = ("imports", *(name for name, _ in PART_RULES), "other")


def run_once(src: Path, mission: Path, out: Path, extra: list[str]) -> dict:
    """One whole ``propsched schedule`` process: wall [s], CPU [s], peak RSS [MiB], exit code."""
    cmd = [sys.executable, "-m", "propsched", "schedule", str(mission), "--out", str(out),
           *extra]
    return _measure(cmd, dict(os.environ, PYTHONPATH=str(src)))


def _measure(cmd: list[str], env: dict) -> dict:
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)  # usage includes the children it waited for
    wall = time.perf_counter() - t0
    rc = os.waitstatus_to_exitcode(status)
    tail = err.decode(errors="replace").strip().splitlines()[-1:] if rc else []
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime,
            "rss": usage.ru_maxrss / 1024.0, "rc": rc, "error": tail}


def parts_once(src: Path, mission: Path, out: Path, extra: list[str]) -> dict:
    """One profiled process (module docstring): CPU seconds per part, and the run's figures."""
    result = out.with_suffix(".parts.json")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--profile-child", str(result),
           "schedule", str(mission), "--out", str(out), *extra]
    r = _measure(cmd, dict(os.environ, PYTHONPATH=str(src), PROPSCHED_NO_FORK="1"))
    r["parts"] = json.loads(result.read_text()) if r["rc"] == 0 else {}
    return r


def _part_of_code(code, cache: dict) -> str | None:
    """The part a function (code object) names, or None (cached per code object)."""
    if code not in cache:
        fn, file = code.co_qualname, code.co_filename
        cache[code] = ("imports" if fn == "_find_and_load" else
                       next((name for name, test in PART_RULES if test(fn, file)), None))
    return cache[code]


def part_of(frame, cache: dict) -> str:
    """The part of the stack ending in ``frame``: "imports" if an import is on it, else the
    innermost frame's with a part, else "other"."""
    found = None
    while frame is not None:
        part = _part_of_code(frame.f_code, cache)
        if part == "imports":
            return part
        found = found or part
        frame = frame.f_back
    return found or "other"


def _profile_child(result: str, argv: list[str]) -> None:
    """Run ``python -m propsched ARGV`` in this process, sampling its stack every 5 ms of
    process CPU time (``SIGPROF``; the CPU time since the previous sample goes to the part of
    the stack at this one, so a long call into C or a wait for the BEM threads counts for the
    part that made it), and write the CPU seconds per part to ``result`` (JSON)."""
    import runpy
    import signal

    totals = dict.fromkeys(PARTS, 0.0)
    cache: dict = {}
    last = [time.process_time()]

    def sample(signum, frame):
        now = time.process_time()
        totals[part_of(frame, cache)] += now - last[0]
        last[0] = now

    signal.signal(signal.SIGPROF, sample)
    signal.setitimer(signal.ITIMER_PROF, 0.005, 0.005)
    sys.argv = ["propsched", *argv]
    try:
        runpy.run_module("propsched", run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        if exc.code not in (0, None):
            raise
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0, 0)
    totals["other"] += time.process_time() - last[0]
    Path(result).write_text(json.dumps(totals))
    sys.stdout.flush()
    os._exit(0)  # the current CLI leaves without the interpreter's teardown too


def _per_case(values, n: int, name: str) -> list:
    if len(values) == 1:
        return values * n
    if len(values) != n:
        raise SystemExit(f"bench_main_job: give {name} once or once per case ({n})")
    return values


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--profile-child"]:
        _profile_child(argv[1], argv[2:])
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-n", "--runs", type=int, default=3, help="runs per case (default 3)")
    p.add_argument("--parts", type=int, default=1,
                   help="profiled runs per case for the parts table (default 1; 0: none)")
    p.add_argument("--old", default=None,
                   help="another checkout's root (its src/) as a second, alternating case")
    p.add_argument("--src", action="append", default=None,
                   help="a checkout's src folder (repeatable; default: this one's)")
    p.add_argument("--mission", action="append", default=None,
                   help="mission CSV (repeatable; default missions/reference_103.csv)")
    p.add_argument("--extra", action="append", default=None,
                   help="options appended to the command (repeatable)")
    args = p.parse_args(argv)
    srcs = [Path(s).resolve() for s in args.src or [ROOT / "src"]]
    if args.old:
        srcs.append((Path(args.old) / "src").resolve())
    n = max(len(srcs), len(args.mission or [1]), len(args.extra or [1]))
    cases = list(zip(_per_case(srcs, n, "--src"),
                     _per_case([Path(m).resolve() for m in args.mission or [MISSION]], n,
                               "--mission"),
                     _per_case(args.extra or [""], n, "--extra"), strict=True))
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} "
          f"({os.cpu_count()} CPUs)")
    for k, (src, mission, extra) in enumerate(cases):
        print(f"case {k + 1}: PYTHONPATH={src} python -m propsched schedule {mission} "
              f"--out TMP {extra}".rstrip())
    runs: list[list[dict]] = [[] for _ in cases]
    profiled: list[list[dict]] = [[] for _ in cases]
    with tempfile.TemporaryDirectory(prefix="bench_main_") as tmp:
        print(f"{'run':>4}  {'case':>4}{'wall [s]':>10}{'CPU [s]':>9}{'peak RSS [MiB]':>16}")
        for i in range(max(args.runs, args.parts)):
            for k, (src, mission, extra) in enumerate(cases):
                todo = []
                if i < args.runs:
                    todo.append(("", run_once, runs))
                if i < args.parts:
                    todo.append((" profiled", parts_once, profiled))
                for tag, fn, store in todo:
                    r = fn(src, mission, Path(tmp) / f"out_{i}_{k}{tag.strip()}",
                           shlex.split(extra))
                    store[k].append(r)
                    note = ("" if r["rc"] == 0
                            else f"  FAILED (exit {r['rc']}): {' '.join(r['error'])}")
                    print(f"{i + 1:>4}  {k + 1:>4}{r['wall']:>10.2f}{r['cpu']:>9.2f}"
                          f"{r['rss']:>16.0f}{tag}{note}", flush=True)
    for name, stat in (("median", statistics.median), ("min", min)):
        print(f"{name}:")
        for k, rs in enumerate(runs):
            if rs:
                print(f"      {k + 1:>4}{stat(r['wall'] for r in rs):>10.2f}"
                      f"{stat(r['cpu'] for r in rs):>9.2f}{stat(r['rss'] for r in rs):>16.0f}")
    if args.parts:
        _print_parts(profiled, [statistics.median(r["cpu"] for r in rs) if rs else None
                                for rs in runs])
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0 if all(r["rc"] == 0 for rs in (*runs, *profiled) for r in rs) else 1


def _print_parts(profiled: list[list[dict]], wall_cpu: list[float | None]) -> None:
    """The parts table: median CPU seconds per part and case (profiled runs, in-process),
    and each case over the last one (the ``--old`` checkout, when given)."""
    n = len(profiled)
    heads = "".join(f"{f'case {k + 1}':>10}" for k in range(n))
    ratios = "".join(f"{f'{k + 1}/{n}':>8}" for k in range(n - 1))
    print(f"\nCPU per part [s] (median of the profiled runs; in-process, "
          f"PROPSCHED_NO_FORK=1):\n{'part':<20}{heads}{ratios}")
    med = [{part: statistics.median(r["parts"].get(part, 0.0) for r in rs) if rs else 0.0
            for part in PARTS} for rs in profiled]
    rows = [(part, [m[part] for m in med]) for part in PARTS]
    rows.append(("total profiled", [sum(m.values()) for m in med]))
    if all(v is not None for v in wall_cpu):
        rows.append(("CPU, default run", wall_cpu))
    for part, vals in rows:
        line = f"{part:<20}" + "".join(f"{v:>10.2f}" for v in vals)
        line += "".join(f"{v / vals[-1]:>8.2f}" if vals[-1] > 0.005 else f"{'-':>8}"
                        for v in vals[:-1])
        print(line)


if __name__ == "__main__":
    sys.exit(main())
