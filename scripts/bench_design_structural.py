#!/usr/bin/env python
"""CPU time of the design stage's structural checks per checked design
(:class:`propsched.design.structural.StructuralChecks`: shank sizing, beam, eigen-solves),
here and, with ``--versus TREE``, in another checkout that has them, on the same designs.

Records the designs that reach the checks in one in-process NSGA-II run of the paper
requirements (``--pop``, ``--gen``, ``--seed``; the designs that meet every other
constraint), then evaluates them all through ``StructuralChecks.evaluate`` in a child process
per tree (``PYTHONPATH=TREE/src``), alternating the trees ``--repeat`` times so that load from
other processes hits both alike, and prints each pass's CPU ms per checked design, the
medians and their ratio, and whether both trees gave the same outputs (every value of
``evaluate`` and every sizing dict bit for bit; a difference is an error, exit 1, unless
every relative difference is within ``--tolerance``; the largest of each output printed,
absolute and relative).

    PYTHONPATH=src python scripts/bench_design_structural.py [--pop 100] [--gen 20] [--seed 0]
        [--repeat 3] [--versus /tmp/old] [--tolerance 1e-4]
"""

from __future__ import annotations

import argparse
import os
import pickle
import statistics
import subprocess
import sys
import tempfile

import numpy as np

#: run in a child process: CPU seconds of StructuralChecks.evaluate over the recorded
#: designs, their outputs and sizing dicts pickled to argv[2]
CHILD = """
import pickle, sys, time
from propsched.design.requirements import load_requirements
from propsched.design.structural import StructuralChecks
props, rpm = pickle.load(open(sys.argv[1], "rb"))
checks = StructuralChecks(load_requirements(None))
checks.evaluate(props[:2], rpm[:2])  # imports, first calls
t = time.process_time()
out = checks.evaluate(props, rpm)
cpu = time.process_time() - t
infos = [checks.design(p)[1] for p in props]
pickle.dump((cpu, out, infos), open(sys.argv[2], "wb"))
"""


def record(pop: int, gen: int, seed: int):
    """The designs (propellers) and design-point rpm that reach the checks in one run."""
    from propsched.design import structural
    from propsched.design.study import run_study

    seen = []
    evaluate = structural.StructuralChecks.evaluate

    def recording(self, props, rpm_design):
        seen.append((list(props), np.array(rpm_design, dtype=float)))
        return evaluate(self, props, rpm_design)

    structural.StructuralChecks.evaluate = recording
    try:
        runs = run_study(["nsga2"], 1, pop, gen, seed=seed, workers=1, show_progress=False)
    finally:
        structural.StructuralChecks.evaluate = evaluate
    props = [p for batch, _ in seen for p in batch]
    rpm = np.concatenate([r for _, r in seen]) if seen else np.zeros(0)
    return props, rpm, sum(r.n_eval for r in runs)


def same(a, b) -> bool:
    (_, out_a, info_a), (_, out_b, info_b) = a, b
    return (out_a.keys() == out_b.keys()
            and all(np.array_equal(out_a[k], out_b[k], equal_nan=True) for k in out_a)
            and info_a == info_b)


def differences(a, b) -> dict[str, tuple[float, float]]:
    """Largest absolute and relative (to |x_b|) difference of each ``evaluate`` output
    (NaN where one tree has NaN and the other not)."""
    (_, out_a, _), (_, out_b, _) = a, b
    out = {}
    for k in out_a:
        x, y = out_a[k], out_b[k]
        if not np.array_equal(np.isnan(x), np.isnan(y)):
            out[k] = (float("nan"), float("nan"))
            continue
        ok = ~np.isnan(x)
        d = np.abs(x[ok] - y[ok])
        rel = d / np.maximum(np.abs(y[ok]), 1e-300)
        out[k] = (float(d.max()), float(rel.max())) if d.size else (0.0, 0.0)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pop", type=int, default=100)
    ap.add_argument("--gen", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--versus", metavar="TREE", default=None)
    ap.add_argument("--tolerance", type=float, default=0.0,
                    help="largest relative difference of an evaluate output between the "
                         "trees that is not an error (default 0: bit for bit, sizing dicts "
                         "equal)")
    a = ap.parse_args(argv)
    props, rpm, n_eval = record(a.pop, a.gen, a.seed)
    print(f"{len(props)} of {n_eval} designs reach the checks (NSGA-II {a.pop} x {a.gen}, "
          f"seed {a.seed}); load average {os.getloadavg()[0]:.2f}")
    if not props:
        return 0
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir)
    trees = {"this": here} | ({"versus": a.versus} if a.versus else {})
    cost = {name: [] for name in trees}
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        designs = os.path.join(tmp, "designs.pkl")
        with open(designs, "wb") as f:
            pickle.dump((props, rpm), f)
        for k in range(a.repeat):
            for name, tree in trees.items():
                out = os.path.join(tmp, f"{name}.pkl")
                env = {**os.environ, "PYTHONPATH": os.path.join(os.path.abspath(tree), "src")}
                done = subprocess.run([sys.executable, "-c", CHILD, designs, out], env=env,
                                      capture_output=True, text=True)
                if done.returncode:
                    sys.exit(f"bench_design_structural: {name} failed:\n{done.stderr}")
                with open(out, "rb") as f:
                    results[name] = pickle.load(f)
                cost[name].append(results[name][0] / len(props))
                print(f"pass {k + 1} {name}: {1e3 * cost[name][-1]:.2f} CPU ms per checked "
                      f"design")
    med = {name: statistics.median(c) for name, c in cost.items()}
    for name in trees:
        ratio = f", {med[name] / med['versus']:.2f}x versus" if a.versus else ""
        print(f"{name}: median {1e3 * med[name]:.2f} CPU ms per checked design{ratio}")
    print(f"load average {os.getloadavg()[0]:.2f}")
    if a.versus:
        if not same(results["this"], results["versus"]):
            diff = differences(results["this"], results["versus"])
            print("outputs differ between the trees; largest absolute / relative difference:")
            for k, (d_abs, d_rel) in diff.items():
                print(f"  {k}: {d_abs:.2e} / {d_rel:.2e}")
            info_same = results["this"][2] == results["versus"][2]
            print(f"sizing dicts {'identical' if info_same else 'DIFFER'}")
            within = info_same and all(d <= a.tolerance for _, d in diff.values())
            return 0 if within else 1
        print("outputs identical in both trees (every evaluate value and sizing dict)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
