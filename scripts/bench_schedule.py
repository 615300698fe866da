"""Benchmark of the mission scheduler (``python scripts/bench_schedule.py --help``).

Prints, in one run, for the reference 103-step mission and the bundled propeller:

1. the wall time of ONE 103-step mission NLP (multi mode, from the numpy trim start), with the
   set-up (trim start, structure) shown separately, and of the exact-BEM rpm polish that
   follows it (:mod:`propsched.schedule.polish`);
2. the wall time of the full ``both`` schedule with no-go bands (relaxations, band
   enumeration, three-speed mode, exact-BEM evaluation of every schedule);
3. a per-step peer: ``scipy.optimize.minimize(method="SLSQP")`` over (rpm, pitch) of every step
   on the same numpy BEM (tabulated polars, finite-difference gradients) with the same
   constraints (thrust = required, trusted alpha of every section, rpm, tip Mach and pitch
   limits) from the same starting point, with its energy beside ours (NLP + polish, and the
   NLP alone).

Targets: <= 1 s, <= 10 s, and >= 10x faster than the peer at equal or lower energy.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _slsqp_peer(problem, x0_rpm, x0_pitch, maxiter: int = 100):
    """Per-step SLSQP on the exact numpy BEM; returns (rpm, pitch, power, n_fail, wall, n_eval)."""
    from scipy.optimize import minimize

    from propsched.bem import Operating, analyze

    m = problem.mission
    rotor = problem.rotor
    sm = problem.smooth
    lo_a, hi_a = sm.alpha_trusted_min, sm.alpha_trusted_max
    plo, phi_ = problem.pitch_bounds
    rpm_out, pitch_out, power_out = [], [], []
    n_fail = 0
    n_eval = 0
    t0 = time.perf_counter()
    for i in range(m.n_steps):
        cache = {}

        def bem(x, i=i, cache=cache):
            nonlocal n_eval
            key = (float(x[0]), float(x[1]))
            if key not in cache:
                n_eval += 1
                op = Operating.flight([m.velocity_mps[i]], [x[0] * 1000.0], [m.altitude_m[i]])
                cache.clear()
                cache[key] = analyze(rotor, op, np.array([[x[1]]]))
            return cache[key]

        def power(x):
            return float(bem(x).power[0, 0]) / 1e5

        def thrust_eq(x, i=i):
            return float(bem(x).thrust[0, 0]) / m.thrust_N[i] - 1.0

        def alpha_margin(x):
            a = bem(x).alpha[0, 0]
            return np.concatenate([a - lo_a, hi_a - a])

        ub = problem.rpm_ub0[problem.var_of_step[i]] / 1000.0
        lb = problem.rpm_lb0[problem.var_of_step[i]] / 1000.0
        res = minimize(power, [x0_rpm[i] / 1000.0, x0_pitch[i]], method="SLSQP",
                       bounds=[(lb, ub), (plo, phi_)],
                       constraints=[{"type": "eq", "fun": thrust_eq},
                                    {"type": "ineq", "fun": alpha_margin}],
                       options={"maxiter": maxiter, "ftol": 1e-9})
        ok = res.success and abs(thrust_eq(res.x)) < 1e-5 and np.all(alpha_margin(res.x) > -1e-6)
        n_fail += 0 if ok else 1
        rpm_out.append(res.x[0] * 1000.0)
        pitch_out.append(res.x[1])
        power_out.append(float(bem(res.x).power[0, 0]))
    return (np.array(rpm_out), np.array(pitch_out), np.array(power_out), n_fail,
            time.perf_counter() - t0, n_eval)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mission", default=str(ROOT / "missions" / "reference_103.csv"))
    ap.add_argument("--propeller", default=None, help="propeller JSON (default: bundled)")
    ap.add_argument("--nogo", default=str(ROOT / "missions" / "nogo_paper.json"),
                    help="no-go bands for the 'both' run (default: the paper's bands)")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions of the timed NLP solve")
    ap.add_argument("--skip-peer", action="store_true", help="skip the SLSQP peer")
    ap.add_argument("--compressibility", choices=["on", "off"], default="on",
                    help="Mach-corrected polars (default on, as the CLI)")
    args = ap.parse_args(argv)

    from propsched.config import current, set_process_config
    from propsched.geometry import load_propeller

    set_process_config(current().replace(
        compressibility="karman-tsien" if args.compressibility == "on" else "off"))
    from propsched.schedule import export
    from propsched.schedule.branch import load_bands
    from propsched.schedule.limits import Limits
    from propsched.schedule.mission import load_mission
    from propsched.schedule.polish import polish
    from propsched.schedule.problem import ModeProblem
    from propsched.schedule.run import solve_mission
    from propsched.schedule.sections import compiled_section_functions

    mission = load_mission(args.mission)
    prop = load_propeller(args.propeller)
    limits = Limits()
    _, backend = compiled_section_functions(compressible=args.compressibility == "on")
    print(f"mission {args.mission} ({mission.n_steps} steps), propeller {prop.name}, "
          f"compressibility {args.compressibility}")
    print(f"per-section functions: {backend}")

    # 1. one mission NLP
    from propsched.bem import Rotor
    from propsched.schedule.casadi_polars import SmoothPolars

    t0 = time.perf_counter()
    rotor = Rotor.from_propellers([prop])
    smooth = SmoothPolars(prop.polar_table())
    t_polars = time.perf_counter() - t0
    t0 = time.perf_counter()
    problem = ModeProblem("multi", mission, prop, limits, rotor=rotor, smooth=smooth)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    x0 = problem.start()
    t_start = time.perf_counter() - t0
    walls, iters = [], []
    for _ in range(max(1, args.repeat)):
        sol = problem.solve(x0=x0)
        walls.append(sol.wall_s)
        iters.append(sol.iterations)
    n_var = problem.nlp.nx
    print(f"\n1. one {mission.n_steps}-step NLP ({n_var} variables, {problem.nlp.ng} "
          f"constraints): Ipopt {min(walls):.3f} s (best of {len(walls)}, {iters[0]} "
          f"iterations, {sol.status})  [target <= 1 s]")
    print(f"   set-up: polar database + blended/spline polars {t_polars:.3f} s, NLP structure "
          f"{t_build:.3f} s, numpy trim start {t_start:.3f} s")
    nlp_only = export.evaluate(problem, sol)
    t0 = time.perf_counter()
    pol = polish(problem, sol)
    ours = export.evaluate(problem, sol, rpm=pol.rpm, pitch0=pol.pitch)
    t_polish = time.perf_counter() - t0
    e_ours = ours.energy(mission.duration_s)
    e_nlp = nlp_only.energy(mission.duration_s)
    print(f"   exact-BEM rpm polish: {t_polish:.3f} s ({pol.evaluations} step trims in "
          f"{pol.rounds} rounds, {int(pol.accepted.sum())} of {pol.accepted.size} steps moved, "
          f"up to {np.max(np.abs(pol.rpm - sol.rpm)):.1f} rpm); exact energy "
          f"{export.kwh(e_nlp):.4f} -> {export.kwh(e_ours):.4f} kWh")

    # 2. full 'both' schedule with bands
    bands, source = load_bands(args.nogo, prop, args.propeller,
                               rpm_range=(limits.rpm_min, limits.rpm_max))
    t0 = time.perf_counter()
    result = solve_mission(mission, prop, limits, mode="both", bands=bands,
                              band_source=source, progress=False)
    t_both = time.perf_counter() - t0
    comp = result.comparison()
    n_solves = sum(oc.problem.n_solves for oc in result.modes.values())
    print(f"2. full 'both' schedule with {len(bands)} no-go bands ({source}): {t_both:.2f} s "
          f"({n_solves} NLP solves)  [target <= 10 s]")
    print(f"   energy multi {export.kwh(result.modes['multi'].energy()):.2f} kWh, three "
          f"{export.kwh(result.modes['three'].energy()):.2f} kWh, saving "
          f"{comp['energy_saving_constrained_percent']:.2f} % (no bands "
          f"{comp['energy_saving_unconstrained_percent']:.2f} %)")

    # 3. per-step SLSQP peer on the same BEM
    if not args.skip_peer:
        u0 = problem.nlp.unpack(x0)
        rpm0 = u0[0][problem.var_of_step] * 1000.0
        _, _, power, n_fail, t_peer, n_eval = _slsqp_peer(problem, rpm0, u0[1])
        e_peer = float(np.sum(power * mission.duration_s))
        speed = t_peer / (min(walls) + t_start + t_polish)
        speed_all = t_peer / (min(walls) + t_start + t_polish + t_build + t_polars)
        print(f"3. per-step scipy SLSQP peer: {t_peer:.1f} s ({n_eval} BEM evaluations, "
              f"{n_fail} steps not converged); energy {export.kwh(e_peer):.4f} kWh vs ours "
              f"{export.kwh(e_ours):.4f} kWh (peer {1e6 * (e_peer / e_ours - 1):+.2f} ppm; NLP "
              f"alone {export.kwh(e_nlp):.4f} kWh, peer {100 * (e_peer / e_nlp - 1):+.4f} %); "
              f"ours is {speed:.0f}x faster (NLP + trim start + polish; {speed_all:.0f}x with "
              "all set-up)  [target >= 10x, energy <=]")
        rel = power / ours.power - 1.0
        print(f"   per step, peer vs ours: {int(np.sum(rel > 1e-6))} steps higher, "
              f"{int(np.sum(rel < -1e-6))} lower by more than 1 ppm; largest "
              f"{1e6 * np.max(rel):+.2f} ppm, smallest {1e6 * np.min(rel):+.2f} ppm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
