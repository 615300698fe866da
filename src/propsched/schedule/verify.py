"""Random feasible missions and a brute-force reference for the scheduler: does the NLP find,
step by step, the minimum power that an exhaustive 1-rpm search of the exact BEM finds?

* :func:`random_missions` draws missions inside the propeller's envelope: 5-30 steps in 1-5
  phase segments (random phase names, each mapping to a 3-speed level), altitude 0-6000 m and
  airspeed 40-130 m/s interpolated between random segment end values, and per step a thrust
  drawn log-uniformly and kept only if the numpy trim finds, on a grid of rpm up to the
  tip-Mach limit, one rpm where both 1 - margin and 1 + margin times that thrust are reachable
  with a valid BEM state and every blade section inside its trusted alpha range.
* :func:`brute_force` is the reference of a step: the exact numpy BEM at EVERY rpm of a 1-rpm
  grid over the allowed range (plus the range ends and the band edges), the pitch trimmed to
  the thrust by :func:`propsched.bem.trim_pitch` for all rpm candidates of the step at once,
  the same admissibility as the NLP (thrust reachable within the pitch limits, status ok,
  trusted alpha, tip Mach), and the minimum power; with no-go bands only the rpm outside every
  (open) band count.
* :func:`check_mission` solves one mission with the scheduler (``multi`` mode, without bands
  and, for the banded subset, with random bands placed over the unconstrained optimum of a few
  steps) and compares each step's power with the brute force.

``scripts/random_missions.py`` runs it over hundreds of missions (the figures of the issue).
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from propsched.atmosphere import isa
from propsched.bem import OK, Operating, Rotor, tip_mach_rpm, trim_pitch
from propsched.geometry import load_propeller
from propsched.schedule.branch import Band, band_index
from propsched.schedule.limits import Limits
from propsched.schedule.mission import mission_from_arrays
from propsched.schedule.nlp import twist75
from propsched.schedule.problem import ModeProblem
from propsched.schedule.reach import Reach, thrust_reach
from propsched.schedule.run import solve_mission

#: Phase names of random missions (each contains a keyword of the 3-speed level mapping).
PHASES = ("takeoff", "climb", "cruise", "descent", "approach", "hold", "loiter", "go_around",
          "second_climb", "landing")


@dataclass(frozen=True)
class Envelope:
    """Where random missions are drawn (SI)."""

    altitude_m: tuple[float, float] = (0.0, 6000.0)
    velocity_mps: tuple[float, float] = (40.0, 130.0)
    thrust_N: tuple[float, float] = (300.0, 12000.0)
    steps: tuple[int, int] = (5, 30)
    margin: float = 0.05  # relative thrust margin of the feasibility check
    n_rpm_check: int = 10  # rpm grid of the feasibility check


@dataclass
class _Context:
    prop: object
    rotor: object
    pitch_bounds: tuple[float, float]
    radius_m: float
    reach: dict = field(default_factory=dict)  # (altitude, velocity) -> reach search figures


@lru_cache(maxsize=4)
def context(propeller: str | None, limits) -> _Context:
    """Propeller, numpy rotor and pitch bounds (cached per process)."""
    prop = load_propeller(propeller)
    return _Context(prop=prop, rotor=Rotor.from_propellers([prop]),
                    pitch_bounds=limits.pitch_offset_bounds(twist75(prop)),
                    radius_m=float(prop.radius_m))


def tip_rpm(ctx: _Context, altitude, velocity, limits) -> np.ndarray:
    """Upper rpm bound: ``rpm_max`` and the helical tip-Mach limit."""
    a = np.asarray(isa(np.asarray(altitude, dtype=float)).speed_of_sound_mps, dtype=float)
    return np.minimum(limits.rpm_max, tip_mach_rpm(ctx.radius_m, velocity, a,
                                                   limits.tip_mach_max))


def admissible_power(ctx: _Context, altitude, velocity, thrust, rpm, limits,
                     rtol: float = 1e-7) -> np.ndarray:
    """Exact-BEM power [W] of cases (arrays of one shape) with the pitch trimmed to
    ``thrust``; inf where the case is not admissible (as the NLP's constraints)."""
    altitude, velocity, thrust, rpm = np.broadcast_arrays(
        *(np.asarray(x, dtype=float).ravel() for x in (altitude, velocity, thrust, rpm)))
    op = Operating.flight(velocity, rpm, altitude)
    tr = trim_pitch(ctx.rotor, op, thrust, pitch_bounds=ctx.pitch_bounds, rtol=rtol)
    r = tr.result
    top = tip_rpm(ctx, altitude, velocity, limits)
    ok = (tr.reachable[0] & (r.status[0] == OK) & r.alpha_trusted[0].all(axis=-1)
          & (rpm <= top + 1e-6) & (rpm >= limits.rpm_min - 1e-6) & np.isfinite(r.power[0]))
    return np.where(ok, r.power[0], np.inf)


def feasible_steps(ctx: _Context, altitude, velocity, thrust, limits, env: Envelope,
                   chunk: int = 4096) -> np.ndarray:
    """Bool per candidate step: some rpm of an ``n_rpm_check`` grid over the allowed range
    admits both ``(1 - margin)`` and ``(1 + margin)`` times the thrust."""
    h, v, t = (np.asarray(x, dtype=float).ravel() for x in (altitude, velocity, thrust))
    hi = tip_rpm(ctx, h, v, limits)
    g = np.linspace(0.0, 1.0, env.n_rpm_check)
    rpm = limits.rpm_min + g[None, :] * (hi - limits.rpm_min)[:, None]  # (K, G)
    k = h.size
    ok = np.ones((k, env.n_rpm_check), dtype=bool)
    for factor in (1.0 - env.margin, 1.0 + env.margin):
        cases = [np.repeat(h, env.n_rpm_check), np.repeat(v, env.n_rpm_check),
                 np.repeat(t * factor, env.n_rpm_check), rpm.ravel()]
        p = np.concatenate([admissible_power(ctx, *(c[s:s + chunk] for c in cases), limits,
                                             rtol=1e-6)
                            for s in range(0, cases[0].size, chunk)])
        ok &= np.isfinite(p).reshape(k, env.n_rpm_check)
    return ok.any(axis=1) & (hi > limits.rpm_min)


def _flight_plans(n: int, rng, env: Envelope, prefix: str) -> list[dict]:
    """``n`` random flight plans: steps in 1-5 phase segments, altitude and airspeed
    interpolated between random segment end values, random phase names; thrust not drawn."""
    plans = []
    for j in range(n):
        n_steps = int(rng.integers(env.steps[0], env.steps[1] + 1))
        k = int(rng.integers(1, min(5, n_steps) + 1))
        cuts = np.sort(rng.choice(np.arange(1, n_steps), size=k - 1, replace=False))
        sizes = np.diff(np.concatenate(([0], cuts, [n_steps])))
        h, v, phase = [], [], []
        for size in sizes:
            h0, h1 = rng.uniform(*env.altitude_m, size=2)
            v0, v1 = rng.uniform(*env.velocity_mps, size=2)
            f = np.linspace(0.0, 1.0, size)
            h += list(h0 + f * (h1 - h0))
            v += list(v0 + f * (v1 - v0))
            phase += [str(rng.choice(PHASES))] * size
        plans.append({"name": f"{prefix}_{j:03d}", "h": np.array(h), "v": np.array(v),
                      "phase": phase, "t": np.full(n_steps, np.nan)})
    return plans


def random_missions(n: int, seed: int = 0, propeller: str | None = None, limits=None,
                    env: Envelope = Envelope(), max_rounds: int = 60) -> list:
    """``n`` random feasible missions (:class:`propsched.schedule.mission.Mission`), seeded."""
    limits = limits if limits is not None else Limits()
    ctx = context(propeller, limits)
    rng = np.random.default_rng(seed)
    plans = _flight_plans(n, rng, env, f"random_{seed}")
    # thrusts: draw, check all pending steps at once, redraw the infeasible (their speed too
    # after a few rounds: some slow, high steps may have no feasible thrust at all)
    lo, hi = np.log(env.thrust_N[0]), np.log(env.thrust_N[1])
    for rnd in range(max_rounds):
        pend = [(j, i) for j, p in enumerate(plans) for i in np.flatnonzero(np.isnan(p["t"]))]
        if not pend:
            break
        if rnd and rnd % 8 == 0:
            for j, i in pend:
                plans[j]["v"][i] = rng.uniform(*env.velocity_mps)
        t = np.exp(rng.uniform(lo, hi, size=len(pend)))
        hh = np.array([plans[j]["h"][i] for j, i in pend])
        vv = np.array([plans[j]["v"][i] for j, i in pend])
        ok = feasible_steps(ctx, hh, vv, t, limits, env)
        for (j, i), good, tk in zip(pend, ok, t, strict=True):
            if good:
                plans[j]["t"][i] = round(float(tk), 1)
    else:
        raise RuntimeError("random_missions: could not draw feasible thrusts for every step")
    return [mission_from_arrays(np.round(p["h"], 1), np.round(p["v"], 2), p["t"],
                                phase=p["phase"], name=p["name"]) for p in plans]


def step_reach(ctx: _Context, mission, limits) -> Reach:
    """The exact-BEM reach search (:func:`propsched.schedule.reach.thrust_reach`) of every
    step of ``mission`` as the ``multi`` schedule sees it (its rpm and pitch limits). The
    search does not depend on the required thrust: each flight condition is searched once
    per process (cached on ``ctx``)."""
    keys = list(zip(mission.altitude_m.tolist(), mission.velocity_mps.tolist(), strict=True))
    new = sorted({k for k in keys if k not in ctx.reach})
    if new:
        h, v = (np.array(x) for x in zip(*new, strict=True))
        probe = mission_from_arrays(h, v, np.full(h.size, 1000.0), phase=["cruise"] * h.size)
        r = thrust_reach(ModeProblem("multi", probe, ctx.prop, limits, rotor=ctx.rotor),
                         np.arange(h.size))
        for j, k in enumerate(new):
            ctx.reach[k] = (r.max_thrust[j], r.min_thrust[j], r.rpm_at_max[j],
                            r.pitch_at_max[j], r.binding[j])
    cols = list(zip(*(ctx.reach[k] for k in keys), strict=True))
    return Reach(np.arange(mission.n_steps), *(np.array(c) for c in cols[:4]), list(cols[4]))


def edge_missions(n: int, seed: int = 0, propeller: str | None = None, limits=None,
                  env: Envelope = Envelope(), fraction=(0.9, 0.999),
                  beyond_every: int = 0, max_rounds: int = 20) -> list:
    """``n`` random missions whose steps ask for ``fraction`` (drawn uniformly) of the
    largest thrust the exact-BEM reach search finds at their flight condition: the edge of
    the envelope, where an NLP is most likely to miss a thrust (the takeoff of a designed
    propeller, issue 21). With ``beyond_every`` = k, one step of every k-th mission asks for
    1.02-1.2 times its reach instead (a mission to refuse). Flight conditions whose search
    finds no feasible point are drawn again (altitude and airspeed)."""
    limits = limits if limits is not None else Limits()
    ctx = context(propeller, limits)
    rng = np.random.default_rng(seed)
    plans = _flight_plans(n, rng, env, f"edge_{seed}")
    for _ in range(max_rounds):
        h = np.concatenate([p["h"] for p in plans])
        v = np.concatenate([p["v"] for p in plans])
        probe = mission_from_arrays(h, v, np.full(h.size, 1000.0), phase=["cruise"] * h.size)
        top = step_reach(ctx, probe, limits).max_thrust
        if np.all(np.isfinite(top)):
            break
        k = 0
        for p in plans:  # redraw the steps with no feasible point at all
            bad = ~np.isfinite(top[k:k + p["h"].size])
            p["h"][bad] = rng.uniform(*env.altitude_m, size=int(bad.sum()))
            p["v"][bad] = rng.uniform(*env.velocity_mps, size=int(bad.sum()))
            k += p["h"].size
    else:
        raise RuntimeError("edge_missions: some flight conditions have no feasible point")
    out, k = [], 0
    for j, p in enumerate(plans):
        size = p["h"].size
        f = rng.uniform(*fraction, size=size)
        if beyond_every and j % beyond_every == 0:
            f[int(rng.integers(size))] = rng.uniform(1.02, 1.2)
        out.append(mission_from_arrays(p["h"], p["v"], np.floor(f * top[k:k + size] * 10) / 10,
                                       phase=p["phase"], name=p["name"]))
        k += size
    return out


def check_refusals(job: MissionJob) -> dict:
    """Solve ``job`` in both modes without bands and check that it is refused exactly when
    the exact-BEM reach search (:func:`step_reach`, the same limits) cannot reach one of its
    steps, and then only for such steps; a flown mission must pass every check of the
    schedule (:meth:`ScheduleResult.check_failures`: thrust met by the exact BEM, multi no
    worse than the 3-speed baseline). Plain numbers (picklable)."""
    from propsched.schedule.run import ModeUnreachable

    mission = job.mission()
    ctx = context(job.propeller, job.limits)
    reach = step_reach(ctx, mission, job.limits)
    outside = reach.outside(mission.thrust_N)
    out = {"name": job.name, "steps": mission.n_steps,
           "out_of_reach_steps": [int(s) for s in mission.step[outside]], "failures": []}
    t0 = time.perf_counter()
    try:
        res = solve_mission(mission, ctx.prop, job.limits, mode="both", progress=False,
                               diagnostics=False)
    except ModeUnreachable as exc:
        out["refused_steps"] = list(exc.steps)
        wrong = sorted(set(exc.steps) - set(out["out_of_reach_steps"]))
        if wrong:
            out["failures"].append(f"refused step(s) {wrong} that the reach search reaches: "
                                   f"{' '.join(str(exc).split())}")
        return {**out, "wall_s": round(time.perf_counter() - t0, 3)}
    except Exception as exc:  # noqa: BLE001 - every failure is reported, none hidden
        out["failures"].append(f"{type(exc).__name__}: {' '.join(str(exc).split())}")
        return {**out, "wall_s": round(time.perf_counter() - t0, 3)}
    out["failures"] += res.check_failures()
    out["recovered"] = [oc.recovery["missed_steps"] for oc in res.modes.values()
                        if oc.recovery is not None]
    out["three_infeasible"] = "three" in res.infeasible_baselines
    return {**out, "wall_s": round(time.perf_counter() - t0, 3)}


def random_bands(rng, centres, n_max: int = 3, width=(40.0, 200.0)) -> list:
    """1..n_max random no-go bands, each over a randomly picked rpm of ``centres`` (so they
    catch unconstrained optima), merged where they overlap."""
    count = int(rng.integers(1, n_max + 1))
    items = []
    for _ in range(count):
        c = float(rng.choice(centres))
        w = float(rng.uniform(*width))
        lo = round(c - rng.uniform(0.1, 0.9) * w, 1)
        items.append((lo, round(lo + w, 1)))
    items.sort()
    merged: list[list[float]] = []
    for lo, hi in items:
        if merged and lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    return [Band(lo, hi, "random") for lo, hi in merged]


@dataclass
class BruteForce:
    """Per step: the rpm grid and the admissible power at every grid rpm (inf: not)."""

    rpm: list[np.ndarray]
    power: list[np.ndarray]
    evaluations: int
    wall_s: float

    def best(self, bands=()) -> tuple[np.ndarray, np.ndarray]:
        """Minimum power and its rpm per step, over the rpm outside every (open) band."""
        p_best, r_best = [], []
        for rpm, p in zip(self.rpm, self.power, strict=True):
            allowed = band_index(rpm, list(bands)) < 0 if bands else np.ones(rpm.size, bool)
            q = np.where(allowed, p, np.inf)
            k = int(np.argmin(q))
            p_best.append(q[k])
            r_best.append(rpm[k])
        return np.array(p_best), np.array(r_best)


def brute_force(ctx: _Context, mission, limits, extra_rpm=(), step_rpm: float = 1.0,
                steps=None) -> BruteForce:
    """The reference: every rpm of a ``step_rpm`` grid over [rpm_min, min(rpm_max, tip-Mach
    rpm)] plus the range ends and ``extra_rpm`` inside it (band edges), one vectorised trim of
    all of a step's rpm candidates at once."""
    t0 = time.perf_counter()
    steps = range(mission.n_steps) if steps is None else steps
    top = tip_rpm(ctx, mission.altitude_m, mission.velocity_mps, limits)
    rpms, powers = [], []
    n_eval = 0
    for i in steps:
        grid = np.arange(math.ceil(limits.rpm_min), math.floor(top[i]) + 1.0, step_rpm)
        extra = [e for e in extra_rpm if limits.rpm_min <= e <= top[i]]
        rpm = np.unique(np.concatenate([grid, [limits.rpm_min, top[i]], extra]))
        p = admissible_power(ctx, mission.altitude_m[i], mission.velocity_mps[i],
                             mission.thrust_N[i], rpm, limits)
        rpms.append(rpm)
        powers.append(p)
        n_eval += rpm.size
    return BruteForce(rpm=rpms, power=powers, evaluations=n_eval,
                      wall_s=time.perf_counter() - t0)


@dataclass(frozen=True)
class MissionJob:
    """One mission to check (picklable: plain arrays)."""

    name: str
    altitude_m: tuple
    velocity_mps: tuple
    thrust_N: tuple
    phase: tuple
    propeller: str | None
    limits: object
    band_seed: int | None = None  # None: no banded run

    @classmethod
    def of(cls, mission, propeller, limits, band_seed=None) -> MissionJob:
        return cls(name=mission.name, altitude_m=tuple(mission.altitude_m.tolist()),
                   velocity_mps=tuple(mission.velocity_mps.tolist()),
                   thrust_N=tuple(mission.thrust_N.tolist()),
                   phase=tuple(str(p) for p in mission.phase), propeller=propeller,
                   limits=limits, band_seed=band_seed)

    def mission(self):
        return mission_from_arrays(self.altitude_m, self.velocity_mps, self.thrust_N,
                                   phase=list(self.phase), name=self.name)


def _solve(mission, ctx, limits, bands):
    """Schedule powers per step, or the failure message."""
    t0 = time.perf_counter()
    try:
        res = solve_mission(mission, ctx.prop, limits, mode="multi", bands=bands,
                               progress=False)
    except Exception as exc:  # noqa: BLE001 - every failure is reported, none hidden
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return None, f"{type(exc).__name__}: {msg}", time.perf_counter() - t0, \
            traceback.format_exc(limit=3)
    t = res.modes["multi"].table
    problems = []
    if bands and np.any(band_index(t.rpm, bands) >= 0):
        problems.append("a scheduled rpm lies inside a no-go band")
    if np.max(np.abs(t.thrust / mission.thrust_N - 1.0)) > 1e-5:
        problems.append("thrust not met")
    if not np.all(t.alpha_trusted) or not np.all(t.status == OK):
        problems.append("a step is not admissible in the exact BEM")
    wall = time.perf_counter() - t0
    return t, ("; ".join(problems) or None), wall, None


def _feasible_bands(ctx, mission, limits, bf: BruteForce, seed: int) -> list:
    """1-3 random bands over the unconstrained brute-force optima that leave every step
    feasible (up to 50 draws; none if no draw does)."""
    p_ref, r_ref = bf.best()
    rng = np.random.default_rng(seed)
    for _ in range(50):
        bands = random_bands(rng, r_ref[np.isfinite(p_ref)])
        edges = [e for b in bands for e in (b.rpm_min, b.rpm_max)]
        p_b, _ = _with_edges(ctx, mission, limits, bf, edges).best(bands)
        if np.all(np.isfinite(p_b)):
            return bands
    return []


def check_mission(job: MissionJob) -> dict:
    """Solve ``job`` (multi mode, no bands; and with random bands if ``band_seed``) and compare
    every step's power with :func:`brute_force`. Returns plain numbers (picklable)."""
    mission = job.mission()
    limits = job.limits
    ctx = context(job.propeller, limits)
    bf = brute_force(ctx, mission, limits)
    out = {"name": job.name, "steps": mission.n_steps, "runs": []}
    runs = [("no bands", [])]
    if job.band_seed is not None:
        bands = _feasible_bands(ctx, mission, limits, bf, job.band_seed)
        if bands:
            runs.append(("bands " + ", ".join(b.name for b in bands), bands))
    for label, bands in runs:
        ref = _with_edges(ctx, mission, limits, bf, [e for b in bands for e in
                                                     (b.rpm_min, b.rpm_max)]) if bands else bf
        p_bf, rpm_bf = ref.best(bands)
        table, problem, wall, tb = _solve(mission, ctx, limits, bands)
        run = {"label": label, "bands": [[b.rpm_min, b.rpm_max] for b in bands],
               "wall_s": round(wall, 3), "failure": problem, "traceback": tb,
               "bf_infeasible_steps": [int(i) + 1 for i in np.flatnonzero(~np.isfinite(p_bf))]}
        if table is not None:
            err = (table.power - p_bf) / p_bf
            run.update({"rel_error": err.tolist(), "rpm": table.rpm.tolist(),
                        "rpm_bf": rpm_bf.tolist(), "power_W": table.power.tolist(),
                        "power_bf_W": p_bf.tolist()})
        out["runs"].append(run)
    out["bf_evaluations"] = bf.evaluations
    out["bf_wall_s"] = round(bf.wall_s, 3)
    return out


def check_baselines(job: MissionJob) -> dict:
    """Solve ``job`` in both modes (with its random bands if ``band_seed``, else none) and
    report the schedule's own guarantees (:meth:`ScheduleResult.check_failures`: multi no
    worse than the 3-speed baseline at any step, relaxed no dearer than band-enforced, thrust
    met) with the largest per-step excess of multi over three (negative: multi always
    lower). Plain numbers (picklable)."""
    mission = job.mission()
    ctx = context(job.propeller, job.limits)
    bands = []
    if job.band_seed is not None:
        bf = brute_force(ctx, mission, job.limits, step_rpm=10.0)
        bands = _feasible_bands(ctx, mission, job.limits, bf, job.band_seed)
    out = {"name": job.name, "steps": mission.n_steps,
           "bands": [[b.rpm_min, b.rpm_max] for b in bands]}
    try:
        res = solve_mission(mission, ctx.prop, job.limits, mode="both", bands=bands,
                               progress=False)
    except Exception as exc:  # noqa: BLE001 - every failure is reported, none hidden
        return {**out, "failures": [f"{type(exc).__name__}: {str(exc).splitlines()[0]}"],
                "restarts": [], "max_step_excess": math.nan}
    if "three" not in res.modes:  # the baseline cannot fly it: recorded, multi unaffected
        return {**out, "failures": res.check_failures(), "restarts": res.restarts,
                "max_step_excess": math.nan, "infeasible_baseline": res.infeasible_baselines}
    mu, th = res.modes["multi"], res.modes["three"]
    excess = max(float(np.max(mu.table.power / th.table.power - 1.0)),
                 float(np.max(mu.table_relaxed.power / th.table_relaxed.power - 1.0)))
    return {**out, "failures": res.check_failures(), "restarts": res.restarts,
            "max_step_excess": excess}


def _with_edges(ctx, mission, limits, bf: BruteForce, edges) -> BruteForce:
    """``bf`` with the band edges inside each step's range added as candidates."""
    if not edges:
        return bf
    top = tip_rpm(ctx, mission.altitude_m, mission.velocity_mps, limits)
    rpms, powers = [], []
    for i in range(mission.n_steps):
        e = np.array([x for x in edges if limits.rpm_min <= x <= top[i]], dtype=float)
        if e.size:
            pe = admissible_power(ctx, mission.altitude_m[i], mission.velocity_mps[i],
                                  mission.thrust_N[i], e, limits)
            rpm = np.concatenate([bf.rpm[i], e])
            p = np.concatenate([bf.power[i], pe])
        else:
            rpm, p = bf.rpm[i], bf.power[i]
        rpms.append(rpm)
        powers.append(p)
    return BruteForce(rpm=rpms, power=powers, evaluations=bf.evaluations, wall_s=bf.wall_s)


def summarise(results: list[dict], tolerance: float = 1e-3) -> dict:
    """Totals over :func:`check_mission` results: runs solved, steps, relative power error vs
    the brute force (max, mean |.|, min: negative = the schedule beats the 1-rpm grid),
    steps beyond ``tolerance``, and the failures with their messages."""
    runs = [(r["name"], run) for r in results for run in r["runs"]]
    errs = [np.asarray(run["rel_error"]) for _, run in runs if "rel_error" in run]
    allerr = np.concatenate(errs) if errs else np.zeros(0)
    failures = [f"{name} [{run['label']}]: {run['failure']}" for name, run in runs
                if run["failure"]]
    failures += [f"{name} [{run['label']}]: brute force finds no admissible rpm at step(s) "
                 f"{run['bf_infeasible_steps']}" for name, run in runs
                 if run["bf_infeasible_steps"]]
    beyond = [(name, run["label"], int(i) + 1, float(e)) for name, run in runs
              if "rel_error" in run for i, e in enumerate(run["rel_error"]) if e > tolerance]
    banded = [run for _, run in runs if run["bands"]]
    return {
        "missions": len(results),
        "runs": len(runs),
        "runs_solved": sum(1 for _, run in runs if "rel_error" in run and not run["failure"]),
        "banded_runs": len(banded),
        "steps": int(sum(r["steps"] for r in results)),
        "steps_compared": int(allerr.size),
        "max_rel_error": float(np.max(allerr)) if allerr.size else math.nan,
        "mean_abs_rel_error": float(np.mean(np.abs(allerr))) if allerr.size else math.nan,
        "min_rel_error": float(np.min(allerr)) if allerr.size else math.nan,
        "steps_beyond_tolerance": beyond,
        "tolerance": tolerance,
        "failures": failures,
        "bf_evaluations": int(sum(r["bf_evaluations"] for r in results)),
        "solve_wall_s": float(sum(run["wall_s"] for _, run in runs)),
        "bf_wall_s": float(sum(r["bf_wall_s"] for r in results)),
    }
