"""Benchmark one ``analyze`` point in a process after the first (issue #26 item 3).

Times, in CPU seconds per point (``time.process_time``, so that other work on the machine
inflates the figures less than wall time would), the same random operating points of the
bundled propeller through

* ``rebuild``: :func:`propsched.api.analyze` on the propeller JSON with the prepared BEM
  arrays dropped before every point: the per-point path before the cache (read the JSON,
  build the rotor arrays, solve, build the table);
* ``table``: :func:`propsched.api.analyze` on a loaded :class:`~propsched.geometry.Propeller`
  (prepared rotor reused, pandas table built);
* ``point``: :func:`propsched.api.analyze_point` on it (prepared rotor, no table);
* ``BEM solve``: :func:`propsched.bem.analyze` on a ready Rotor alone, the floor of the
  above (the solve itself: for a problem this small, :data:`propsched.bem.inflow.
  SMALL_PROBLEM`, the bracket scan is one residual call and every call evaluates every
  element, tests/test_bem_small_problems.py);

alternating the variants point by point, and checks that every variant gives the same
numbers (to 1e-12 relative). Prints the medians and the speed-up of ``point`` over
``rebuild``.

    PYTHONPATH=src python scripts/bench_analyze_point.py [--points 200] [--thrust] [--count]

``--count``: also the residual evaluations (calls of the element residual, each evaluating
every element of the point at one or more trial angles) per BEM solve, counted in a separate
pass after the timings.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from propsched import api
from propsched.analysis import clear_prepared, prepared_rotor
from propsched.bem import LossModel, Operating, analyze, inflow
from propsched.geometry import load_propeller

BUNDLED = Path(__file__).resolve().parents[1] / "src" / "propsched" / "data" / \
    "paper_propeller.json"
NUMBERS = ("thrust_N", "torque_Nm", "power_kW", "CT", "CP", "eta", "beta75_deg")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=200, help="operating points (default 200)")
    ap.add_argument("--thrust", action="store_true",
                    help="trim each point to a thrust instead of a given blade angle")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--count", action="store_true",
                    help="also count residual evaluations per BEM solve")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    rpm = rng.uniform(1200.0, 2200.0, args.points)
    speed = rng.uniform(0.0, 130.0, args.points)
    setting = rng.uniform(15.0, 45.0, args.points)
    key = "thrust_N" if args.thrust else "beta75_deg"
    prop = load_propeller(BUNDLED)
    if args.thrust:  # a reachable thrust: 80 % of the thrust at the random blade angle
        setting = np.array([0.8 * api.analyze_point(prop, rpm=n, velocity_mps=v,
                                                    beta75_deg=b)["thrust_N"]
                            for n, v, b in zip(rpm, speed, setting, strict=True)])
        keep = setting > 100.0
        rpm, speed, setting = rpm[keep], speed[keep], setting[keep]
        args.points = int(keep.sum())
    api.analyze_point(prop, rpm=2000.0, velocity_mps=50.0, beta75_deg=30.0)  # first: imports
    rotor = prepared_rotor(prop).rotor
    twist75 = prop.twist75_rad
    loss = LossModel()

    def rebuild(i):
        clear_prepared()
        return api.analyze(BUNDLED, rpm=rpm[i], velocity_mps=speed[i],
                           **{key: setting[i]}).table.iloc[0]

    def table(i):
        return api.analyze(prop, rpm=rpm[i], velocity_mps=speed[i],
                           **{key: setting[i]}).table.iloc[0]

    def point(i):
        return api.analyze_point(prop, rpm=rpm[i], velocity_mps=speed[i], **{key: setting[i]})

    def solve(i):
        op = Operating.flight(speed[i:i + 1], rpm[i:i + 1], np.zeros(1))
        return analyze(rotor, op, np.radians(setting[i:i + 1])[None] - twist75, loss)

    variants = {"rebuild": rebuild, "table": table, "point": point}
    if not args.thrust:
        variants["BEM solve"] = solve
    times = {name: [] for name in variants}
    for i in range(args.points):
        rows = {}
        for name, f in variants.items():
            t0 = time.process_time()
            rows[name] = f(i)
            times[name].append(time.process_time() - t0)
        for name in ("table", "point"):
            for c in NUMBERS:
                a, b = float(rows["rebuild"][c]), float(rows[name][c])
                if not abs(a - b) <= 1e-12 * max(1.0, abs(a)):
                    raise SystemExit(f"{name} differs from rebuild at point {i}: {c} {b} vs {a}")
            if rows[name]["status"] != rows["rebuild"]["status"]:
                raise SystemExit(f"{name} status differs at point {i}")
    med = {name: 1e3 * float(np.median(t)) for name, t in times.items()}
    what = "thrust-trimmed" if args.thrust else "given blade angle"
    print(f"{args.points} random points ({what}), median CPU ms per point:")
    for name, ms in med.items():
        print(f"  {name:<10} {ms:7.3f} ms")
    print(f"  point vs rebuild: {med['rebuild'] / med['point']:.2f}x faster; "
          "identical to 1e-12 (checked)")
    if args.count:
        calls = count_evaluations(point if args.thrust else solve, args.points)
        print(f"  residual evaluations per {'point' if args.thrust else 'BEM solve'}: "
              f"{calls:.2f}")


def count_evaluations(run, n_points: int) -> float:
    """Mean calls of :class:`propsched.bem.inflow.ElementResidual` per ``run(i)`` (outer
    calls only: a small problem's call for some elements evaluates all of them in one inner
    call)."""
    calls, depth = 0, 0
    plain = inflow.ElementResidual.__call__

    def counted(self, phi, idx):
        nonlocal calls, depth
        calls += depth == 0
        depth += 1
        try:
            return plain(self, phi, idx)
        finally:
            depth -= 1

    inflow.ElementResidual.__call__ = counted
    try:
        for i in range(n_points):
            run(i)
    finally:
        inflow.ElementResidual.__call__ = plain
    return calls / n_points


if __name__ == "__main__":
    main()
