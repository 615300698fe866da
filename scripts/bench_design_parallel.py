#!/usr/bin/env python
"""Benchmark of ``propsched design --workers 2`` against ``--workers 1`` for one study size
(issue 16: "``design --seeds 1 --workers 2`` at least 1.6x faster than ``--workers 1`` on a
100 x 10 run"; issue 26: at least 1.6x on an idle 2-core machine for one run and for the
default study).

Runs the whole command as a child process (imports, runs, output files and figures: what a
user waits for), alternating the worker counts ``--repeat`` times so that load from other
processes on the machine hits both alike, and prints for each run its wall time and CPU time
(the child and its worker processes) and the cores that other processes kept busy meanwhile
(``/proc/stat`` busy time minus the run's own CPU: on a shared machine a speed-up measured
while others use a core understates what idle cores give), then the medians and the
speed-up of the median wall times, and checks that every run with ``--workers`` wrote the
same fronts as the one-worker run of the same seed (``pareto.csv``, ``evaluations.csv`` and
``hypervolume.csv`` cell for cell, run times left out; a difference is an error, exit 1).
``--quiet C`` waits (up to ``--quiet-wait`` s) before each run until other processes use
less than C cores.

    python scripts/bench_design_parallel.py [--pop 100] [--gen 10] [--algorithms nsga2]
        [--seeds 1] [--repeat 3] [--workers 2] [--plots png|none] [--quiet 0.3]

``--algorithms`` unset runs the command's default (all three algorithms: ``--seeds 1`` is
three runs; ``--seeds 5`` the default study's 15 runs, e.g. with ``--gen 3`` a measured
fraction of it).

``--versus TREE`` measures instead the CPU time per design evaluation of one in-process
NSGA-II run (``--pop``, ``--gen``) here and in another checkout TREE (``git worktree add
/tmp/old 263dabd``), alternating, with ``--physics`` variants of this tree, and extrapolates
the paper's full study (150 000 evaluations) from it (an extrapolation: longer runs evolve
more feasible designs, which cost more).

``--replay`` measures instead, in this process and in CPU time (so load from other processes
barely matters), what bounds a single run on two workers: one serial run of the study with
every evaluation and Reynolds-repair batch recorded, the rest of the run (set-up, pymoo's
steps), then each batch evaluated whole and as the two blocks two workers get. A batch's
cost has a fixed part (the BEM's sequential trim iterations), so the blocks cost more than
the whole; the run on two workers takes at least ``rest + sum over batches of the larger
block``.
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time


def busy_seconds() -> float | None:
    """CPU seconds all processes of the machine have been busy (``/proc/stat``; None where
    there is none)."""
    try:
        with open("/proc/stat") as f:
            ticks = [int(v) for v in f.readline().split()[1:]]
    except OSError:
        return None
    idle = ticks[3] + ticks[4]  # idle, iowait
    return (sum(ticks[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def others_cores(seconds: float = 2.0) -> float | None:
    """Cores other processes keep busy now, over ``seconds``."""
    b0 = busy_seconds()
    time.sleep(seconds)
    b1 = busy_seconds()
    return None if b0 is None else (b1 - b0) / seconds


def wait_quiet(cores: float, most_s: float) -> None:
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < most_s:
        busy = others_cores()
        if busy is None or busy < cores:
            return


def one_run(args, workers: int, out: str) -> tuple[float, float, float | None]:
    """Wall and CPU seconds (user + system, the child and its workers) of one study, and
    the cores other processes kept busy meanwhile (None without ``/proc/stat``)."""
    cmd = [sys.executable, "-m", "propsched", "design", "--pop", str(args.pop), "--gen",
           str(args.gen), "--seeds", str(args.seeds), "--seed", str(args.seed), "--workers",
           str(workers),
           "--plots", args.plots, "--out", out]
    if args.algorithms:
        cmd += ["--algorithms", args.algorithms]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    busy0 = busy_seconds()
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    busy1 = busy_seconds()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        sys.exit(f"bench_design_parallel: {' '.join(cmd)} failed:\n{done.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    others = None if busy0 is None else max(0.0, (busy1 - busy0 - cpu) / wall)
    return wall, cpu, others


#: the output files that hold the study's fronts (compared between worker counts)
FRONT_FILES = ("pareto.csv", "evaluations.csv", "hypervolume.csv")


#: columns that hold run times, not results (left out of the comparison)
TIME_COLUMNS = ("seconds",)


def _rows(path: str) -> list[list[str]]:
    """The CSV rows of ``path`` without its :data:`TIME_COLUMNS`, as text."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    keep = [k for k, name in enumerate(rows[0]) if name not in TIME_COLUMNS] if rows else []
    return [[row[k] for k in keep] for row in rows]


def same_fronts(one: str, many: str) -> list[str]:
    """The front files that differ between two output folders (empty: identical), each
    compared as text, cell by cell, except its run-time columns."""
    return [f"{os.path.basename(many)}/{name}" for name in FRONT_FILES
            if _rows(os.path.join(one, name)) != _rows(os.path.join(many, name))]


def replay(args) -> None:
    """The ``--replay`` figures (module docstring)."""
    import numpy as np

    from propsched.design.problem import DesignProblem
    from propsched.design.study import ALGORITHMS, run_study

    batches = []
    evaluate, snap = DesignProblem.evaluate_batch, DesignProblem.snap_reynolds

    def cpu_of(fn, *a):
        c = time.process_time()
        fn(*a)
        return time.process_time() - c

    def recorded(fn):
        def call(self, X, *a):
            batches.append((fn, np.array(X)))
            return fn(self, X, *a)
        return call

    algorithms = args.algorithms.split(",") if args.algorithms else list(ALGORITHMS)
    DesignProblem.evaluate_batch, DesignProblem.snap_reynolds = recorded(evaluate), \
        recorded(snap)
    try:
        run_cpu = cpu_of(run_study, algorithms, 1, args.pop, args.gen, args.seed, 1, False)
    finally:
        DesignProblem.evaluate_batch, DesignProblem.snap_reynolds = evaluate, snap
    problem = DesignProblem()
    whole = split_sum = split_max = 0.0
    for fn, X in batches:
        whole += cpu_of(fn, problem, X)
        blocks = [cpu_of(fn, problem, b) for b in np.array_split(X, min(2, len(X)))]
        split_sum, split_max = split_sum + sum(blocks), split_max + max(blocks)
    rest = run_cpu - whole
    print(f"replay of {','.join(algorithms)} {args.pop} x {args.gen} (CPU s, this process): "
          f"run {run_cpu:.2f} = {len(batches)} batches {whole:.2f} + rest (set-up, pymoo) "
          f"{rest:.2f}; the batches in two blocks: {split_sum:.2f} "
          f"(+{100 * (split_sum / whole - 1):.0f} %), larger blocks {split_max:.2f}")
    print(f"one run on 2 workers takes at least {rest:.2f} + {split_max:.2f} = "
          f"{rest + split_max:.2f} s: at most {run_cpu / (rest + split_max):.2f}x")


#: run in a child process by ``--versus``: CPU seconds per evaluated design of one in-process
#: NSGA-II run (after a warm-up run that loads the database), with the physics ``ENV``
COST_CHILD = """
import contextlib, sys, time
from propsched.design.study import run_study
pop, gen, physics = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
try:
    from propsched.config import RunConfig, use
    ctx = use(RunConfig(**dict(x.split("=") for x in physics.split(",") if x)))
except ImportError:  # a version without run configurations
    ctx = contextlib.nullcontext()
with ctx:
    run_study(["nsga2"], 1, 8, 1, seed=5, workers=1, show_progress=False)
    t = time.process_time()
    runs = run_study(["nsga2"], 1, pop, gen, seed=0, workers=1, show_progress=False)
    cpu = time.process_time() - t
print("COST", cpu / sum(r.n_eval for r in runs))
"""

#: evaluations of the paper's full study: 3 algorithms x 5 seeds x 100 designs x 100 generations
FULL_STUDY = 150_000


def versus(args) -> None:
    """``--versus TREE``: CPU time per design evaluation here and in another checkout (e.g.
    ``git worktree add /tmp/old 263dabd``), alternating, and the full study extrapolated."""
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir)
    trees = {"this": (here, ""), "versus": (args.versus, "")}
    for physics in args.physics:
        trees[f"this {physics}"] = (here, physics)
    cost: dict[str, list[float]] = {k: [] for k in trees}
    for r in range(args.repeat):
        for name, (tree, physics) in trees.items():
            env = dict(os.environ, PYTHONPATH=os.path.join(tree, "src"),
                       PYTHONDONTWRITEBYTECODE="1")
            done = subprocess.run([sys.executable, "-c", COST_CHILD, str(args.pop),
                                   str(args.gen), physics], capture_output=True, text=True,
                                  env=env, cwd=tree)
            line = [x for x in done.stdout.splitlines() if x.startswith("COST")]
            if done.returncode != 0 or not line:
                sys.exit(f"bench_design_parallel --versus: {name} failed:\n{done.stderr}")
            cost[name].append(float(line[0].split()[1]))
            print(f"  repeat {r + 1} {name}: {1e3 * cost[name][-1]:.2f} CPU ms per design "
                  f"(load {os.getloadavg()[0]:.1f})", flush=True)
    base = statistics.median(cost["versus"])
    for name, v in cost.items():
        m = statistics.median(v)
        print(f"{name}: median {1e3 * m:.2f} CPU ms per design, {m / base:.2f}x versus; full "
              f"study ({FULL_STUDY} designs) extrapolated: {m * FULL_STUDY:.0f} CPU s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pop", type=int, default=100)
    ap.add_argument("--gen", type=int, default=10)
    ap.add_argument("--algorithms", default=None, help="default: the command's (all three)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=1,
                    help="seeds per algorithm (the default study: 5, with the three "
                         "algorithms 15 runs, whole runs per worker)")
    ap.add_argument("--workers", type=int, default=2, help="compared with 1 worker")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--plots", choices=("png", "none"), default="png")
    ap.add_argument("--quiet", type=float, default=None,
                    help="wait before each run until other processes use fewer cores")
    ap.add_argument("--quiet-wait", type=float, default=300.0,
                    help="longest wait for --quiet [s]")
    ap.add_argument("--replay", action="store_true",
                    help="the CPU-time bound of one run on two workers instead (docstring)")
    ap.add_argument("--versus", metavar="TREE", default=None,
                    help="CPU time per design evaluation here and in checkout TREE instead")
    ap.add_argument("--physics", action="append", default=[],
                    help="with --versus: also this tree under RunConfig fields, e.g. "
                         "reynolds=station or compressibility=off (repeatable)")
    args = ap.parse_args(argv)
    if args.versus:
        versus(args)
        return 0
    if args.replay:
        replay(args)
        return 0

    label = args.algorithms or "all three algorithms"
    print(f"design --pop {args.pop} --gen {args.gen} --seeds {args.seeds} ({label}), plots "
          f"{args.plots}; {os.cpu_count()} CPUs, load average before "
          f"{os.getloadavg()[0]:.2f}")
    times: dict[int, list[tuple[float, float]]] = {1: [], args.workers: []}
    differ = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeat):
            for w in (1, args.workers) if r % 2 == 0 else (args.workers, 1):
                if args.quiet is not None:
                    wait_quiet(args.quiet, args.quiet_wait)
                wall, cpu, others = one_run(args, w, os.path.join(tmp, f"w{w}_{r}"))
                times[w].append((wall, cpu))
                meanwhile = "" if others is None else f"  (others used {others:.2f} cores)"
                print(f"  repeat {r + 1} workers {w}: wall {wall:6.2f} s  cpu {cpu:6.2f} s"
                      + meanwhile, flush=True)
            differ += same_fronts(os.path.join(tmp, f"w1_{r}"),
                                  os.path.join(tmp, f"w{args.workers}_{r}"))
    med = {w: (statistics.median(t[0] for t in v), statistics.median(t[1] for t in v))
           for w, v in times.items()}
    for w, (wall, cpu) in med.items():
        print(f"workers {w}: median wall {wall:6.2f} s, cpu {cpu:6.2f} s")
    print(f"speed-up (median wall, workers 1 / workers {args.workers}): "
          f"{med[1][0] / med[args.workers][0]:.2f}x; best pair "
          f"{min(t[0] for t in times[1]) / min(t[0] for t in times[args.workers]):.2f}x; "
          f"load average after {os.getloadavg()[0]:.2f}")
    if differ:
        print(f"FRONTS DIFFER between 1 and {args.workers} workers: {', '.join(differ)}")
        return 1
    print(f"fronts identical: {', '.join(FRONT_FILES)} of every {args.workers}-worker run = "
          "those of the 1-worker run of the same seed, cell for cell (run times left out)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
