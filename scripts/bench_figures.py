"""CPU time of the schedule figures of the main job (``--help`` for options).

Each case (``--src``, repeatable: a checkout's ``src`` folder) runs in a fresh process that
schedules the mission once (``propsched.api.schedule_mission``, every default, diagnostics
and power map included: the ``schedule`` command's result) and then draws every figure of
it (``propsched.schedule.plots.plot_all``) ``--passes`` times into a temporary folder,
timing each figure's process CPU time. The first pass pays what a process pays once (fonts,
caches); the command draws each figure once, in one of two processes. Cases alternate, run
by run (``-n``), so a change of machine load hits all alike; the medians per figure and per
pass are printed per case, with the load average before and after. ``--keep DIR`` leaves
each case's last figures in ``DIR/case<k>`` (to compare their pixels).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "reference_103.csv"


def _child(mission: str, out: str, passes: int) -> None:
    """In the case's process: schedule ``mission``, draw its figures ``passes`` times into
    ``out``; print ``{"figure name": [CPU s per pass]}`` as JSON."""
    import time

    from propsched import runtime
    from propsched.api import schedule_mission

    runtime.configure()
    result = schedule_mission(mission, diagnostics=True)
    from propsched.schedule import plots

    times: dict[str, list[float]] = {}
    for _ in range(passes):
        jobs = [*plots.figure_jobs(result), lambda o: plots.power_map_figure(result, o)[0]]
        for draw in jobs:
            t0 = time.process_time()
            path = draw(Path(out))
            times.setdefault(path.name, []).append(time.process_time() - t0)
    print(json.dumps(times))


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        _child(argv[1], argv[2], int(argv[3]))
        return 0
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--src", action="append", default=None,
                   help="a checkout's src folder (repeatable; default: this one's)")
    p.add_argument("-n", "--runs", type=int, default=3, help="processes per case (default 3)")
    p.add_argument("--passes", type=int, default=3,
                   help="times every figure is drawn per process (default 3)")
    p.add_argument("--mission", default=str(MISSION), help="mission CSV")
    p.add_argument("--keep", default=None, help="leave each case's figures in DIR/case<k>")
    args = p.parse_args(argv)
    srcs = [Path(s).resolve() for s in args.src or [ROOT / "src"]]
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} "
          f"({os.cpu_count()} CPUs)")
    for k, src in enumerate(srcs):
        print(f"case {k + 1}: PYTHONPATH={src}")
    runs: list[list[dict]] = [[] for _ in srcs]
    with tempfile.TemporaryDirectory(prefix="bench_figures_") as tmp:
        for _ in range(args.runs):
            for k, src in enumerate(srcs):
                out = Path(args.keep) / f"case{k + 1}" if args.keep else Path(tmp) / f"c{k}"
                out.mkdir(parents=True, exist_ok=True)
                proc = subprocess.run(
                    [sys.executable, str(Path(__file__).resolve()), "--child",
                     str(Path(args.mission).resolve()), str(out), str(args.passes)],
                    env=dict(os.environ, PYTHONPATH=str(src)), capture_output=True, text=True,
                    check=True)
                runs[k].append(json.loads(proc.stdout.strip().splitlines()[-1]))
    names = list(runs[0][0])
    head = "".join(f"{f'case {k + 1}':>10}" for k in range(len(srcs)))
    ratio = "".join(f"{f'{k + 1}/1':>8}" for k in range(1, len(srcs)))
    print(f"\nCPU ms per figure, median over runs and passes after the first:\n"
          f"{'figure':<34}{head}{ratio}")

    def median_ms(k, name, first=False):
        values = [t for r in runs[k] for t in (r[name][:1] if first else r[name][1:] or
                                               r[name])]
        return 1000.0 * statistics.median(values)

    for name in names:
        ms = [median_ms(k, name) for k in range(len(srcs))]
        print(f"{name:<34}" + "".join(f"{v:>10.1f}" for v in ms)
              + "".join(f"{v / ms[0]:>8.2f}" for v in ms[1:]))
    for label, first in (("all figures, first pass", True),
                         ("all figures, later passes", False)):
        tot = [sum(median_ms(k, n, first) for n in names) for k in range(len(srcs))]
        print(f"{label:<34}" + "".join(f"{v:>10.1f}" for v in tot)
              + "".join(f"{v / tot[0]:>8.2f}" for v in tot[1:]))
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
