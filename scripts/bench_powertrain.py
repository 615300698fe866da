"""NLP cost of the powertrain objective (``python scripts/bench_powertrain.py --help``).

Solves the relaxation (no bands) of the multi and three modes of a mission (default
missions/reference_103.csv with the bundled paper propeller) N times for each objective:
shaft energy without a powertrain, fuel with the analytic ``paper_turboshaft`` and fuel with a
``turboshaft_map`` B-spline sampled from that model (rpm x power x altitude grid, zero flight
speed); prints wall and CPU time per solve, Ipopt iterations and the objective's total, and
the load average before and after (on a shared machine compare CPU times). Run from the
repository root with ``PYTHONPATH=src``. Issue 23's budget: <= 1.5 s per solve, 103 steps.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from propsched.geometry import load_propeller
from propsched.powertrain import Powertrain, TurboshaftMap, load_powertrain
from propsched.powertrain.models import total_conditions
from propsched.schedule.limits import Limits
from propsched.schedule.mission import load_mission
from propsched.schedule.problem import ModeProblem


def sampled_map(pt: Powertrain) -> Powertrain:
    """``pt``'s turboshaft sampled on an 8 x 10 x 6 (rpm, kW, m) grid at zero flight speed."""
    rpm = np.linspace(12000, 31000, 8)
    pkw = np.linspace(50, 1100, 10)
    alt = np.linspace(0, 4000, 6)
    R, P, A = np.meshgrid(rpm, pkw, alt, indexing="ij")
    cond = total_conditions(A.ravel(), np.zeros(A.size))
    f = pt.source.consumption(R.ravel() * np.pi / 30, P.ravel() * 1e3, [cond[:, 0], cond[:, 1]])
    return Powertrain("sampled map", TurboshaftMap(tuple(rpm), tuple(pkw), tuple(alt),
                                                   tuple(np.ravel(f))), pt.gearbox, pt.limits)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", default="missions/reference_103.csv")
    ap.add_argument("--propeller", default=None)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    mission = load_mission(args.mission)
    prop = load_propeller(args.propeller)
    pt = load_powertrain("paper_turboshaft")
    cases = (("shaft", {}), ("fuel, analytic", {"powertrain": pt, "objective": "fuel"}),
             ("fuel, B-spline map", {"powertrain": sampled_map(pt), "objective": "fuel"}))
    print(f"load average before: {os.getloadavg()[0]:.2f}; {mission.n_steps} steps")
    for rep in range(args.repeats):
        for label, kw in cases:
            for mode in ("multi", "three"):
                problem = ModeProblem(mode, mission, prop, Limits(), **kw)
                t0, c0 = time.perf_counter(), time.process_time()
                sol = problem.solve(label="relaxation")
                print(f"{rep} {label:20s} {mode:5s} wall {time.perf_counter() - t0:6.3f} s  "
                      f"cpu {time.process_time() - c0:6.3f} s  {sol.iterations:3d} it  "
                      f"{sol.status}  total {sol.energy:.6g}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
