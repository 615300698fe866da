"""Fleet benchmark (issue #26 item 4): ``propsched schedule FOLDER --summary-only`` over ``--n``
random missions (:func:`propsched.schedule.verify.random_missions`, the generator of
``scripts/random_missions.py``: 0-6000 m, 40-130 m/s, 5-30 steps, random phases, every
thrust reachable) on ``--workers 1`` (in process), ``--workers 2`` (a local process pool)
and a Dask LocalCluster of 2 workers (``--scheduler local``), each run as its own
``python -m propsched`` process with the command's defaults otherwise (``--nogo auto``,
``--mode both``, diagnostics on).

Prints per engine: wall time, CPU time of the process tree (``getrusage`` of the waited-for
descendants, the Dask workers included), missions per core-second (missions / CPU s), missions
per wall second, the peak resident memory of the largest single process (``ru_maxrss``) and
the peak summed RSS of the whole tree (sampled every 0.2 s with psutil), and checks that every
engine gives the same batch totals (to 1e-9).

    PYTHONPATH=src python scripts/bench_fleet.py --n 50 [--seed 0] [--engines 1,2,dask]

On a loaded machine the times are ratios only; missions per core-second is the figure least
affected by other work (it still rises when the cores are shared with other processes).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

ENGINES = {"1": ["--workers", "1"], "2": ["--workers", "2"],
           "dask": ["--scheduler", "local", "--workers", "2"]}


def write_missions(n: int, seed: int, folder: Path) -> int:
    """``n`` random missions as CSV files in ``folder``; returns the number of steps."""
    import pandas as pd

    from propsched.schedule.limits import Limits
    from propsched.schedule.verify import random_missions

    folder.mkdir(parents=True)
    steps = 0
    for m in random_missions(n, seed, None, Limits()):
        pd.DataFrame({"step": m.step, "phase": m.phase, "altitude_m": m.altitude_m,
                      "velocity_mps": m.velocity_mps, "thrust_N": m.thrust_N}).to_csv(
            folder / f"{m.name}.csv", index=False)
        steps += m.n_steps
    return steps


def run_engine(missions: Path, out: Path, options: list[str]) -> dict:
    """One ``propsched schedule ... --summary-only`` process: wall, CPU, memory, totals."""
    cmd = [sys.executable, "-m", "propsched", "schedule", str(missions), "--summary-only",
           "--out", str(out), *options]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = psutil.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    peak_tree = 0
    while proc.poll() is None:
        try:
            tree = [proc, *proc.children(recursive=True)]
            peak_tree = max(peak_tree, sum(p.memory_info().rss for p in tree
                                           if p.is_running()))
        except psutil.Error:  # a process of the tree ended between the listing and the read
            pass
        time.sleep(0.2)
    wall = time.perf_counter() - t0
    err = proc.stderr.read()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode not in (0, 3):
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{err}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "maxrss_MiB": after.ru_maxrss / 1024,
            "tree_rss_MiB": peak_tree / 2**20, "exit": proc.returncode,
            "totals": json.loads((out / "batch_totals.json").read_text())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=50, help="random missions (default 50)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--engines", default="1,2,dask",
                    help="comma list of 1, 2, dask (default all three)")
    args = ap.parse_args()
    names = [e.strip() for e in args.engines.split(",")]
    with tempfile.TemporaryDirectory(prefix="propsched-fleet-") as tmp:
        folder = Path(tmp) / "missions"
        steps = write_missions(args.n, args.seed, folder)
        print(f"{args.n} random missions (seed {args.seed}, {steps} steps); load average "
              f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
        print(f"{'engine':<24} {'wall s':>8} {'CPU s':>8} {'missions/core-s':>16} "
              f"{'missions/wall-s':>16} {'max RSS MiB':>12} {'tree RSS MiB':>13}")
        results = {}
        for name in names:
            r = run_engine(folder, Path(tmp) / f"out-{name}", ENGINES[name])
            results[name] = r
            label = " ".join(ENGINES[name])
            print(f"{label:<24} {r['wall_s']:8.1f} {r['cpu_s']:8.1f} "
                  f"{args.n / r['cpu_s']:16.3f} {args.n / r['wall_s']:16.3f} "
                  f"{r['maxrss_MiB']:12.0f} {r['tree_rss_MiB']:13.0f}")
        first = results[names[0]]["totals"]
        print(f"totals ({names[0]}): {first}")
        for name in names[1:]:
            other = results[name]["totals"]
            for key, value in first.items():
                same = (other.get(key) == value if not isinstance(value, float)
                        else abs(other.get(key, float("nan")) - value) <= 1e-9 * max(1, abs(value)))
                if not same and key != "solver_wall_s":
                    print(f"engine {name}: totals differ at {key}: {other.get(key)} vs {value}")


if __name__ == "__main__":
    main()
