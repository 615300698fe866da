#!/usr/bin/env python
"""Benchmark of the design evaluation with the Mach correction on (``--compressibility on``,
Karman-Tsien, the default) against off (issue 26 item 2: "design evaluation with
compressibility no slower than without").

Runs one in-process NSGA-II study (``--pop``, ``--gen``, ``--seed``; after a warm-up run that
loads the database) per setting in a child process, alternating the settings (and the trees,
with ``--versus TREE``) ``--repeat`` times so that load from other processes hits all alike,
and prints the CPU ms per design evaluation of each run, the medians and the on/off ratio.

The two settings do not do the same work: the designs evolve differently, and with the
correction the takeoff power's minimum over rpm lies inside the rpm range more often (wave
drag penalises a high tip Mach number): without it the minimum sits at the tip-Mach bound
for about 7 designs in 10 (4 in 10 with it), which :func:`propsched.bem.min_power` finds
with fewer speed levels and no Brent steps (pop 100 gen 10 seed 1: 3.1 case trims per
design off, 4.9 on). ``--breakdown`` therefore also runs each setting once with counters (a
few % slower) and prints per design: the BEM element-state evaluations (elements x residual
calls), the trims, the MIL design iterations (designs x iterations), and the CPU per
element-state evaluation inside the residual and per MIL design iteration, so that "the
correction costs X per evaluation" and "the compressible run evaluates more" can be told
apart. ``--same-designs`` evaluates the designs of one run per setting under both settings
(:meth:`propsched.design.problem.DesignProblem.evaluate_batch` in blocks of ``--pop``): the
cost per design with the two studies' different designs taken out (the designs of a run
evolved under one setting are more often feasible, and reach the structural checks, under
it).

    python scripts/bench_design_compressibility.py [--pop 100] [--gen 10] [--seed 1]
        [--repeat 3] [--breakdown] [--same-designs] [--versus TREE]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile

#: run in a child process: CPU seconds per evaluated design of one in-process NSGA-II run
#: under ``compressibility`` (argv[4]), with counters when argv[5] is "count"
CHILD = r"""
import sys, time
import numpy as np
from propsched.config import RunConfig, use
from propsched.design.study import run_study
pop, gen, seed, model, mode = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), \
    sys.argv[4], sys.argv[5]
clock = time.process_time
count = {}
#: the design variables as evaluations.csv holds them
VARIABLES = ["x1_polar", "x2_polar", "x3_polar", "x4_polar", "diameter_mm", "blades",
             "hub_ratio", "rpm_toc"]

def counted(owner, name, items):
    f = getattr(owner, name)
    def g(*a, **k):
        t = clock()
        r = f(*a, **k)
        c = count.setdefault(name, [0, 0, 0.0])
        c[0] += 1
        c[1] += items(a, r)
        c[2] += clock() - t
        return r
    setattr(owner, name, g)

if mode == "count":
    import propsched.bem.inflow as inflow
    import propsched.bem.minpower as minpower
    import propsched.design.problem as problem
    from propsched.bem import trim
    from propsched.design import mil

    call = inflow.ElementResidual.__call__
    def residual(self, phi, idx):  # the calls that evaluate (not the small-problem relay)
        if self.size <= inflow.SMALL_PROBLEM and len(idx) < self.size:
            return call(self, phi, idx)
        t = clock()
        r = call(self, phi, idx)
        c = count.setdefault("residual", [0, 0, 0.0])
        c[0] += 1
        c[1] += np.size(phi)
        c[2] += clock() - t
        return r
    inflow.ElementResidual.__call__ = residual
    counted(trim, "trim_cases", lambda a, r: a[0].n)
    minpower.trim_cases = trim.trim_cases
    counted(mil, "design_mil", lambda a, r: r.iterations * np.shape(r.chord)[0])
    problem.design_mil = mil.design_mil

if mode.startswith("designs="):  # the designs of one run per setting, for "same="
    X = []
    for m in ("karman-tsien", "off"):
        with use(RunConfig(compressibility=m)):
            runs = run_study(["nsga2"], 1, pop, gen, seed=seed, workers=1,
                             show_progress=False)
        X.append(runs[0].evaluations[VARIABLES].to_numpy(float))
    X = np.concatenate(X)
    X[:, 6] = np.rint(1000.0 * X[:, 6])  # hub ratio -> its variable (per mille)
    np.save(mode.split("=", 1)[1], X)
    sys.exit(0)
with use(RunConfig(compressibility=model)):
    if mode.startswith("same="):  # those designs evaluated, in blocks of a population
        from propsched.design.problem import DesignProblem
        X = np.load(mode.split("=", 1)[1])
        problem = DesignProblem()
        problem.evaluate_batch(X[:8])
        t = clock()
        for b in range(0, len(X), pop):
            problem.evaluate_batch(X[b:b + pop])
        cpu, n = clock() - t, len(X)
    else:
        run_study(["nsga2"], 1, 8, 1, seed=5, workers=1, show_progress=False)
        count.clear()
        t = clock()
        runs = run_study(["nsga2"], 1, pop, gen, seed=seed, workers=1, show_progress=False)
        cpu = clock() - t
        n = sum(r.n_eval for r in runs)
print("COST", cpu / n, n)
for k, (calls, items, sec) in count.items():
    print("COUNT", k, calls, items, sec)
"""

SETTINGS = ("karman-tsien", "off")


def child(tree: str, model: str, args, mode: str = "plain") -> tuple[float, dict]:
    env = dict(os.environ, PYTHONPATH=os.path.join(tree, "src"), PYTHONDONTWRITEBYTECODE="1")
    done = subprocess.run([sys.executable, "-c", CHILD, str(args.pop), str(args.gen),
                           str(args.seed), model, mode], capture_output=True, text=True,
                          env=env, cwd=tree)
    cost = [x.split() for x in done.stdout.splitlines() if x.startswith("COST")]
    if mode.startswith("designs=") and done.returncode == 0:
        return 0.0, {}
    if done.returncode != 0 or not cost:
        sys.exit(f"bench_design_compressibility: {tree} {model} failed:\n{done.stderr}")
    counts = {x.split()[1]: [float(v) for v in x.split()[2:]]
              for x in done.stdout.splitlines() if x.startswith("COUNT")}
    return float(cost[0][1]), {"designs": int(cost[0][2]), **counts}


def breakdown(name: str, tree: str, args) -> None:
    """One counted run per setting: the work per design and the CPU per unit of work."""
    rows = {}
    for model in SETTINGS:
        cost, c = child(tree, model, args, "count")
        n = c["designs"]
        res, tr, mil = c["residual"], c["trim_cases"], c["design_mil"]
        rows[model] = (1e3 * cost, res[1] / n, tr[1] / n, mil[1] / n, 1e6 * res[2] / res[1],
                       1e6 * mil[2] / mil[1], 1e3 * res[2] / n, 1e3 * mil[2] / n)
    labels = ("CPU ms per design (counted run)", "element-state evaluations per design",
              "case trims per design", "MIL design iterations per design",
              "CPU us per element-state evaluation (residual)",
              "CPU us per MIL design iteration", "residual CPU ms per design",
              "MIL CPU ms per design")
    print(f"{name}: per-part work and cost, on (karman-tsien) / off, ratio")
    for i, label in enumerate(labels):
        on, off = rows["karman-tsien"][i], rows["off"][i]
        print(f"  {label:48s} {on:10.3f} {off:10.3f}  {on / off:5.2f}x")


def same_designs(trees: dict, args) -> None:
    """``--same-designs``: the designs of one run per setting (made by the first tree),
    each evaluated under both settings, alternating: the cost per design without the
    difference between the two studies' designs (and without pymoo and the repair)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "designs.npy")
        child(next(iter(trees.values())), "karman-tsien", args, f"designs={path}")
        cost: dict[tuple[str, str], list[float]] = {(t, m): [] for t in trees
                                                    for m in SETTINGS}
        for r in range(args.repeat):
            for t, tree in trees.items():
                for m in SETTINGS:
                    value, c = child(tree, m, args, f"same={path}")
                    cost[t, m].append(value)
                    print(f"  same designs, repeat {r + 1} {t} {m}: {1e3 * value:.2f} CPU ms "
                          f"per design ({c['designs']}; load {os.getloadavg()[0]:.1f})",
                          flush=True)
    for t in trees:
        on, off = (statistics.median(cost[t, m]) for m in SETTINGS)
        print(f"{t}, same designs: median {1e3 * on:.2f} CPU ms per design on, "
              f"{1e3 * off:.2f} off: on/off {on / off:.3f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pop", type=int, default=100)
    ap.add_argument("--gen", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--breakdown", action="store_true",
                    help="also the per-part work and cost of each setting (counted runs)")
    ap.add_argument("--same-designs", action="store_true",
                    help="also the same designs (one run's per setting) evaluated under "
                         "both settings")
    ap.add_argument("--versus", metavar="TREE", default=None,
                    help="also measure another checkout TREE (e.g. git worktree add /tmp/old "
                         "main), alternating")
    args = ap.parse_args(argv)
    here = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                        os.pardir))
    trees = {"this": here}
    if args.versus:
        trees["versus"] = os.path.abspath(args.versus)
    print(f"design nsga2 --pop {args.pop} --gen {args.gen} --seed {args.seed}, in process, "
          f"1 worker; {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    cost: dict[tuple[str, str], list[float]] = {(t, m): [] for t in trees for m in SETTINGS}
    for r in range(args.repeat):
        for t, tree in trees.items():
            for m in SETTINGS:
                cost[t, m].append(child(tree, m, args)[0])
                print(f"  repeat {r + 1} {t} {m}: {1e3 * cost[t, m][-1]:.2f} CPU ms per "
                      f"design (load {os.getloadavg()[0]:.1f})", flush=True)
    for t in trees:
        on, off = (statistics.median(cost[t, m]) for m in SETTINGS)
        print(f"{t}: median {1e3 * on:.2f} CPU ms per design on, {1e3 * off:.2f} off: "
              f"on/off {on / off:.3f}")
    if args.versus:
        for m in SETTINGS:
            a, b = (statistics.median(cost[t, m]) for t in ("this", "versus"))
            print(f"{m}: this/versus {a / b:.3f}")
    if args.same_designs:
        same_designs(trees, args)
    if args.breakdown:
        for t, tree in trees.items():
            breakdown(t, tree, args)
    print(f"load average after {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
