"""Benchmark the vectorised BEM against a per-section scipy brentq loop on the same equations.

Prints rotor cases/s (one case = one propeller at one operating point, 31 sections) for a
batch of 100 propellers x 20 operating points, and the same cases solved section by section
with ``scipy.optimize.brentq`` (bracket (eps, pi/2], as a plain implementation would).

    python scripts/bench_bem.py [--designs 100] [--points 20] [--loop-cases 200] [--reynolds]

``--reynolds``: Reynolds-dependent tables (the database's 8 levels, each element at its own Re,
:mod:`propsched.reynolds`) instead of one table per section.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.optimize import brentq

from propsched.bem import LossModel, Operating, Rotor, analyze
from propsched.bem.equations import inflow_residual, section_loads
from propsched.polars import ALPHA_GRID_RAD, PolarTable
from propsched.reynolds import element_reynolds, interpolate_levels

#: the polar database's Reynolds levels (--reynolds)
RE_LEVELS = np.array([3e4, 5e4, 1e5, 2e5, 5e5, 1e6, 2e6, 5e6])


def synthetic_batch(n_designs: int, n_points: int, seed: int = 0, reynolds: bool = False):
    """Random propellers (31 cell-centred sections) on a smooth thin-airfoil polar (with
    ``reynolds``, one per database Re level: lift slope and drag scaled with ln Re)."""
    rng = np.random.default_rng(seed)
    n_s = 31
    r_tip = rng.uniform(0.6, 1.0, n_designs)
    hub = rng.uniform(0.15, 0.25, n_designs)
    frac = (np.arange(n_s) + 0.5) / n_s
    r = r_tip[:, None] * (hub[:, None] + (1 - hub[:, None]) * frac)
    dr = r_tip[:, None] * (1 - hub[:, None]) / n_s * np.ones(n_s)
    chord = r_tip[:, None] * rng.uniform(0.06, 0.12, (n_designs, 1)) * (1.3 - 0.6 * frac)
    pitch_len = rng.uniform(1.5, 3.0, (n_designs, 1)) * r_tip[:, None]
    twist = np.arctan(pitch_len / (2 * math.pi * r))
    a = ALPHA_GRID_RAD
    cl = np.clip(2 * math.pi * a + 0.4, -1.2, 1.5)
    cd = 0.008 + 0.01 * (cl - 0.4) ** 2 + 1.5 * np.sin(a) ** 2
    shape = (n_designs, n_s, a.size)
    if reynolds:
        x = np.log(RE_LEVELS / 1e6)[:, None]
        cl_l = cl * (1.0 + 0.04 * x)
        cd_l = cd * np.exp(-0.2 * x)
        shape = (n_designs, n_s, RE_LEVELS.size, a.size)
        table = PolarTable(np.broadcast_to(cl_l, shape), np.broadcast_to(cd_l, shape),
                           np.full(shape[:2], a[0]), np.full(shape[:2], a[-1]),
                           np.full(shape[:3], -0.3), np.full(shape[:3], 0.3),
                           log_re=np.log(RE_LEVELS))
    else:
        table = PolarTable(np.broadcast_to(cl, shape), np.broadcast_to(cd, shape),
                           np.full(shape[:2], a[0]), np.full(shape[:2], a[-1]),
                           np.full(shape[:2], -0.3), np.full(shape[:2], 0.3))
    rotor = Rotor.from_arrays(r, dr, chord, twist, rng.integers(3, 9, n_designs), r_tip,
                              hub * r_tip, table)
    op = Operating.flight(rng.uniform(20, 120, (n_designs, n_points)),
                          rng.uniform(1000, 2500, (n_designs, n_points)), 1000.0)
    return rotor, op


def brentq_loop(rotor: Rotor, op: Operating, cases, loss: LossModel):
    """Thrust of the listed (design, point) cases, one brentq call per section."""
    thrust = []
    for d, p in cases:
        total = 0.0
        for s in range(rotor.r.shape[-1]):
            kw = {"theta": rotor.twist[d, 0, s], "r": rotor.r[d, 0, s],
                  "chord": rotor.chord[d, 0, s], "blades": rotor.blades[d, 0, 0],
                  "r_tip": rotor.r_tip[d, 0, 0], "r_hub": rotor.r_hub[d, 0, 0],
                  "velocity": op.velocity[d, p], "omega": op.omega[d, p], "loss": loss}

            cl_e, cd_e = rotor.polars.cl[d, s], rotor.polars.cd[d, s]
            if rotor.polars.log_re is not None:  # the element's polar at its own Re
                re = element_reynolds(kw["chord"], kw["velocity"], kw["omega"], kw["r"],
                                      op.nu[d, p])
                cl_e, cd_e = (interpolate_levels(rotor.polars.log_re, t, re) for t in
                              (cl_e, cd_e))

            def polar(alpha, cl_e=cl_e, cd_e=cd_e):
                return (np.interp(alpha, ALPHA_GRID_RAD, cl_e),
                        np.interp(alpha, ALPHA_GRID_RAD, cd_e))

            phi = brentq(lambda x: inflow_residual(x, polar=polar, **kw)[0], 1e-6,  # noqa: B023
                         0.5 * math.pi, xtol=1e-10)
            loads = section_loads(phi, rho=op.rho[d, p], polar=polar, **kw)
            total += loads.dT_dr * rotor.dr[d, 0, s]
        thrust.append(total)
    return np.array(thrust)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--designs", type=int, default=100)
    parser.add_argument("--points", type=int, default=20)
    parser.add_argument("--loop-cases", type=int, default=200,
                        help="cases timed through the brentq loop (extrapolated per case)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--reynolds", action="store_true",
                        help="Reynolds-dependent tables (8 levels, each element at its Re)")
    args = parser.parse_args()
    loss = LossModel()
    rotor, op = synthetic_batch(args.designs, args.points, reynolds=args.reynolds)
    analyze(rotor, op, 0.0, loss)  # warm-up
    best = best_cpu = math.inf
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        res = analyze(rotor, op, 0.0, loss)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    n_cases = args.designs * args.points
    vec_rate = n_cases / best
    rng = np.random.default_rng(1)
    cases = [(int(d), int(p)) for d, p in zip(rng.integers(0, args.designs, args.loop_cases),
                                              rng.integers(0, args.points, args.loop_cases),
                                              strict=True)]
    t0 = time.perf_counter()
    loop_thrust = brentq_loop(rotor, op, cases, loss)
    loop_time = time.perf_counter() - t0
    loop_rate = len(cases) / loop_time
    vec_thrust = np.array([res.thrust[d, p] for d, p in cases])
    err = np.max(np.abs(loop_thrust / vec_thrust - 1))
    print(f"batch: {args.designs} propellers x {args.points} operating points x 31 sections "
          f"= {n_cases} rotor cases")
    print(f"vectorised BEM : {best * 1e3:8.1f} ms  -> {vec_rate:10.0f} cases/s "
          f"({vec_rate * 31:.3g} sections/s); CPU time {best_cpu * 1e3:.1f} ms (steadier on a "
          f"shared machine)")
    print(f"brentq loop    : {loop_time / len(cases) * 1e3:8.2f} ms/case -> {loop_rate:10.0f} "
          f"cases/s (timed on {len(cases)} cases)")
    print(f"speed-up       : {vec_rate / loop_rate:8.1f} x   (max thrust difference "
          f"{err:.1e} relative)")


if __name__ == "__main__":
    main()
