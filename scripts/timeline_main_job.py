"""Wall-clock timeline of the default main job on its processes (``--help`` for options).

Runs ``python -m propsched schedule missions/reference_103.csv --out TMP`` once, as a fresh
process whose named functions (:data:`TRACED`) and heavy imports (:data:`IMPORTS`) are timed
where they run: in the parent or in one of the children it forks (the Campbell bands, the
3-speed mode, the figure child). Prints one line per call that took at least ``--min``
seconds: process (P0 the parent, P1.. the children in order of appearance), start and end
[s since start-up], wall and CPU seconds of that process (user + sys) inside the call, the
name indented by process. A call's wall time above its CPU time is waiting: on the other
process (``Forked.result``), or for a core on a busy machine (compare with the load average
printed before and after).

The functions are wrapped when their module is first imported (an import hook), so the
imports happen where and when the command makes them; the hook costs microseconds per call.
Nothing the command writes changes. ``--src`` picks the checkout, ``--extra`` appends
options to the command.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "reference_103.csv"

#: module -> functions (``"Class.method"`` for a method) timed on every call
TRACED = {
    "propsched.commands.schedule": ("load_bands", "schedule_mission", "_figures_while_waiting",
                                    "_diagnose_and_write", "diagnose", "headline"),
    "propsched.schedule.run": ("assign_levels", "solve_mode", "build", "relax",
                               "enforce_bands", "polish", "safeguard", "_three_speed"),
    "propsched.schedule.diagnostics": ("diagnose_ahead", "diagnose", "power_map"),
    "propsched.schedule.plots": ("power_map_figure", "_mission_figure", "_rpm_figure",
                                 "_economy_figure", "_baseline_economy_figure", "_eta_figure",
                                 "_ct_cp_figure", "_beta75_figure", "_rpm_nogo_figure"),
    "propsched.schedule.result": ("ScheduleResult.write",),
    "propsched.runtime": ("Forked.result",),
    "propsched.commands.forked": ("SharedQueue.drain",),
    "propsched.geometry": ("Propeller.polar_table",),
}
#: modules whose import (with what it imports) is timed
IMPORTS = ("numpy", "pandas", "scipy.interpolate", "scipy.optimize", "scipy.special",
           "scipy.linalg", "numpy.f2py", "matplotlib", "matplotlib.pyplot", "casadi",
           "propsched.commands.schedule", "propsched.schedule.plots",
           "propsched.structure.campbell")


def _child(log: str, argv: list[str]) -> None:
    """Run ``python -m propsched ARGV`` here with the hook installed; each timed call appends
    ``pid, start, end, cpu, name`` (tab-separated) to ``log``."""
    import functools
    import importlib.abc
    import importlib.machinery
    import runpy
    import time

    t0 = time.perf_counter()  # CLOCK_MONOTONIC: one clock for the parent and its forks

    def record(name, start, cpu):
        with open(log, "a") as f:
            f.write(f"{os.getpid()}\t{start - t0:.3f}\t{time.perf_counter() - t0:.3f}\t"
                    f"{cpu:.3f}\t{name}\n")

    def timed(fn, name):
        @functools.wraps(fn)
        def call(*args, **kwargs):
            start, cpu = time.perf_counter(), time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                record(name, start, time.process_time() - cpu)
        return call

    class Loader(importlib.abc.Loader):
        def __init__(self, inner, name):
            self.inner, self.name = inner, name

        def create_module(self, spec):
            return self.inner.create_module(spec)

        def exec_module(self, module):
            start, cpu = time.perf_counter(), time.process_time()
            self.inner.exec_module(module)
            if self.name in IMPORTS:
                record(f"import {self.name}", start, time.process_time() - cpu)
            short = self.name.rsplit(".", 1)[-1]
            for item in TRACED.get(self.name, ()):
                owner, _, attr = item.rpartition(".")
                target = getattr(module, owner) if owner else module
                setattr(target, attr, timed(getattr(target, attr), f"{short}.{item}"))

    class Finder(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path, target=None):
            if name not in IMPORTS and name not in TRACED:
                return None
            spec = importlib.machinery.PathFinder.find_spec(name, path)
            if spec is not None and spec.loader is not None:
                spec.loader = Loader(spec.loader, name)
            return spec

    sys.meta_path.insert(0, Finder())
    sys.argv = ["propsched", *argv]
    runpy.run_module("propsched", run_name="__main__", alter_sys=True)


def timeline(log: Path, shortest: float) -> list[str]:
    """The printed lines of a log (:func:`_child`), sorted by start time."""
    rows = [line.rstrip("\n").split("\t") for line in log.read_text().splitlines()]
    pids = list(dict.fromkeys(r[0] for r in rows))
    out = [f"{'proc':<5}{'start':>7}{'end':>8}{'wall':>7}{'CPU':>7}  name"]
    for pid, start, end, cpu, name in sorted(rows, key=lambda r: float(r[1])):
        wall = float(end) - float(start)
        if wall >= shortest:
            k = pids.index(pid)
            out.append(f"{f'P{k}':<5}{float(start):>7.2f}{float(end):>8.2f}{wall:>7.2f}"
                       f"{float(cpu):>7.2f}  {'    ' * k}{name}")
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        _child(argv[1], argv[2:])
        return 0
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--src", default=str(ROOT / "src"), help="the checkout's src folder")
    p.add_argument("--mission", default=str(MISSION), help="mission CSV")
    p.add_argument("--extra", default="", help="options appended to the command")
    p.add_argument("--min", type=float, default=0.1,
                   help="shortest call printed [s wall] (default 0.1)")
    args = p.parse_args(argv)
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} "
          f"({os.cpu_count()} CPUs)")
    with tempfile.TemporaryDirectory(prefix="timeline_main_") as tmp:
        log = Path(tmp) / "calls.tsv"
        cmd = [sys.executable, str(Path(__file__).resolve()), "--child", str(log),
               "schedule", str(Path(args.mission).resolve()), "--out", str(Path(tmp) / "out"),
               *shlex.split(args.extra)]
        done = subprocess.run(cmd, env=dict(os.environ, PYTHONPATH=str(Path(args.src))),
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=False)
        if done.returncode != 0:
            print(done.stderr.decode(errors="replace").strip().splitlines()[-1:])
            return 1
        print("\n".join(timeline(log, args.min)))
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
