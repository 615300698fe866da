"""Random-mission reliability of the scheduler against an exhaustive 1-rpm search:
``python scripts/random_missions.py --n 200 --seed 0``.

Draws ``--n`` random feasible missions within the bundled propeller's envelope (altitude
0-6000 m, 40-130 m/s, 5-30 steps, random phases; every step's thrust checked with the numpy
trim, see :mod:`propsched.schedule.verify`), solves each with the scheduler in ``multi`` mode
without no-go bands and, for every ``--band-every``-th mission, also with 1-3 random bands laid
over unconstrained optima, and compares every step's power with the brute-force reference (rpm
in 1-rpm steps over the allowed range, pitch trimmed by the numpy BEM, minimum power).

With ``--baselines``: solves every mission in both modes instead (multi and the 3-speed
baseline, with the random bands where drawn) and checks the scheduler's own guarantees: multi
needs no more power than the baseline at any step, the relaxed schedule costs no more than the
band-enforced one, the thrust is met (exit 0 when no mission fails one).

With ``--edge``: draws missions at the edge of the envelope instead (every step asks for
``--edge-fraction`` of the largest thrust the exact-BEM reach search finds there; one step of
every ``--beyond-every``-th mission for 1.02-1.2 times it), solves each in both modes and
checks that a mission is refused exactly when the reach search cannot reach one of its steps,
and then only for such steps, and that every flown mission passes the schedule's checks
(issue 21: "out of reach" is the search's verdict, never the NLP's).

Prints: missions and runs solved / total, steps, max / mean / min relative power error vs the
brute force, the steps beyond the tolerance, failures with their messages, wall times. Exit
code 0 when every run is solved and every step is within ``--tolerance`` (default 0.1 %).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=200, help="number of missions (default 200)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--band-every", type=int, default=4,
                    help="every k-th mission is also solved with random no-go bands (0: none)")
    ap.add_argument("--min-steps", type=int, default=5)
    ap.add_argument("--max-steps", type=int, default=30)
    ap.add_argument("--propeller", default=None, help="propeller JSON (default: bundled)")
    ap.add_argument("--workers", type=int, default=1, help="worker processes")
    ap.add_argument("--tolerance", type=float, default=1e-3,
                    help="relative power tolerance vs the brute force (default 1e-3)")
    ap.add_argument("--baselines", action="store_true",
                    help="check multi <= 3-speed at every step and relaxed <= enforced instead "
                         "of the brute-force comparison")
    ap.add_argument("--edge", action="store_true",
                    help="missions at the edge of the reach search's thrust: check that none "
                         "it reaches is refused (see above)")
    ap.add_argument("--edge-fraction", type=float, nargs=2, default=(0.5, 0.999),
                    metavar=("LO", "HI"),
                    help="--edge: thrust as a fraction of the reach search's largest "
                         "(default 0.5 0.999)")
    ap.add_argument("--beyond-every", type=int, default=4,
                    help="--edge: one step of every k-th mission out of reach (0: none)")
    ap.add_argument("--out", default=None, help="write the full results as JSON here")
    ap.add_argument("--write-missions", default=None, metavar="DIR",
                    help="also write the generated missions as CSV files to DIR")
    args = ap.parse_args(argv)

    from tqdm import tqdm

    from propsched.parallel import engine
    from propsched.schedule.limits import Limits
    from propsched.schedule.verify import (
        Envelope,
        MissionJob,
        check_baselines,
        check_mission,
        check_refusals,
        edge_missions,
        random_missions,
        summarise,
    )

    t0 = time.perf_counter()
    limits = Limits()
    env = Envelope(steps=(args.min_steps, args.max_steps))
    if args.edge:
        missions = edge_missions(args.n, args.seed, args.propeller, limits, env,
                                 fraction=tuple(args.edge_fraction),
                                 beyond_every=args.beyond_every)
    else:
        missions = random_missions(args.n, args.seed, args.propeller, limits, env)
    t_gen = time.perf_counter() - t0
    if args.write_missions:
        _write(missions, Path(args.write_missions))
    band_every = 0 if args.edge else args.band_every  # --edge: no bands (the reach's own)
    jobs = [MissionJob.of(m, args.propeller, limits,
                          band_seed=(args.seed * 100003 + j) if band_every
                          and j % band_every == 0 else None)
            for j, m in enumerate(missions)]
    print(f"{len(missions)} random missions ({sum(m.n_steps for m in missions)} steps, seed "
          f"{args.seed}) drawn in {t_gen:.1f} s; {sum(j.band_seed is not None for j in jobs)} "
          f"also with random no-go bands; {args.workers} worker(s)")
    check = (check_refusals if args.edge else check_baselines if args.baselines
             else check_mission)
    if args.workers == 1:
        results = [check(job) for job in tqdm(jobs, unit="mission")]
    else:
        with engine(None, args.workers) as eng:
            results = eng.map(check, jobs)
    wall = time.perf_counter() - t0
    if args.edge:
        if args.out:
            Path(args.out).write_text(json.dumps({"results": results, "seed": args.seed,
                                                  "n": args.n}, indent=1))
        return edge_report(results, wall)
    if args.baselines:
        return baseline_report(results, wall)
    s = summarise(results, args.tolerance)
    print(report(s, wall, t_gen))
    if args.out:
        Path(args.out).write_text(json.dumps({"summary": s, "results": results,
                                              "seed": args.seed, "n": args.n}, indent=1))
        print(f"wrote {args.out}")
    ok = s["runs_solved"] == s["runs"] and not s["steps_beyond_tolerance"] and not s["failures"]
    return 0 if ok else 1


def baseline_report(results: list[dict], wall: float) -> int:
    """Print the --baselines totals; exit code 1 if any mission fails a check."""
    failed = [r for r in results if r["failures"]]
    restarted = [r for r in results if r["restarts"]]
    infeasible = [r["name"] for r in results if "infeasible_baseline" in r]
    worst = max((r["max_step_excess"] for r in results if r["max_step_excess"] == r[
        "max_step_excess"]), default=float("nan"))
    print(f"missions: {len(results)} ({sum(bool(r['bands']) for r in results)} with random "
          f"no-go bands), steps: {sum(r['steps'] for r in results)}")
    print(f"largest per-step excess of multi over 3-speed: {100 * worst:+.6f} % "
          "(negative: multi lower at every step)")
    print(f"multi re-solved from the 3-speed solution: {len(restarted)} missions")
    print(f"3-speed baseline infeasible (multi written, reported): {len(infeasible)} missions"
          + (f" ({', '.join(infeasible[:10])})" if infeasible else ""))
    print(f"missions failing a check: {len(failed)}")
    for r in failed[:20]:
        print(f"  {r['name']}: {'; '.join(r['failures'])}")
    print(f"wall time: {wall:.1f} s")
    return 1 if failed else 0


def edge_report(results: list[dict], wall: float) -> int:
    """Print the --edge totals; exit code 1 if any mission fails a check."""
    failed = [r for r in results if r["failures"]]
    refused = [r for r in results if "refused_steps" in r]
    beyond = [r for r in results if r["out_of_reach_steps"]]
    recovered = [r for r in results if any(r.get("recovered", []))]
    flown_beyond = [r["name"] for r in results if r["out_of_reach_steps"]
                    and "refused_steps" not in r and not r["failures"]]
    print(f"missions: {len(results)}, steps: {sum(r['steps'] for r in results)}; with a step "
          f"the reach search cannot reach: {len(beyond)}")
    print(f"refused: {len(refused)} (each naming only steps out of the search's reach unless "
          "listed below)")
    print(f"flown although a step is beyond the search's reach (the NLP found more thrust): "
          f"{len(flown_beyond)}" + (f" ({', '.join(flown_beyond[:10])})" if flown_beyond
                                    else ""))
    print(f"flown after the NLP missed a reachable thrust and was restarted: {len(recovered)}")
    print(f"3-speed baseline infeasible (multi written): "
          f"{sum(bool(r.get('three_infeasible')) for r in results)}")
    print(f"missions failing a check: {len(failed)}")
    for r in failed[:20]:
        print(f"  {r['name']}: {'; '.join(r['failures'])}")
    print(f"wall time: {wall:.1f} s")
    return 1 if failed else 0


def report(s: dict, wall: float, t_gen: float) -> str:
    lines = [
        f"missions: {s['missions']}; runs solved: {s['runs_solved']} / {s['runs']} "
        f"({s['banded_runs']} with random no-go bands)",
        f"steps: {s['steps']} ({s['steps_compared']} step comparisons with the banded runs)",
        f"relative power error vs brute force (schedule - brute force) / brute force: "
        f"max {100 * s['max_rel_error']:+.5f} %, mean |.| {100 * s['mean_abs_rel_error']:.6f} %, "
        f"min {100 * s['min_rel_error']:+.5f} % (negative: the schedule beats the 1-rpm grid)",
        f"steps beyond {100 * s['tolerance']:g} %: {len(s['steps_beyond_tolerance'])}",
    ]
    for name, label, step, e in s["steps_beyond_tolerance"][:20]:
        lines.append(f"  {name} [{label}] step {step}: {100 * e:+.4f} %")
    lines.append(f"failures: {len(s['failures'])}")
    lines += [f"  {f}" for f in s["failures"][:20]]
    lines.append(f"wall time: {wall:.1f} s (missions drawn {t_gen:.1f} s, scheduler "
                 f"{s['solve_wall_s']:.1f} s, brute force {s['bf_wall_s']:.1f} s over "
                 f"{s['bf_evaluations']} trimmed rpm candidates; the last two summed over "
                 "workers)")
    return "\n".join(lines)


def _write(missions, folder: Path) -> None:
    import pandas as pd

    folder.mkdir(parents=True, exist_ok=True)
    for m in missions:
        pd.DataFrame({"step": m.step, "phase": m.phase, "altitude_m": m.altitude_m,
                      "velocity_mps": m.velocity_mps, "thrust_N": m.thrust_N}).to_csv(
            folder / f"{m.name}.csv", index=False)


if __name__ == "__main__":
    raise SystemExit(main())
