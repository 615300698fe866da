"""The minimum-energy rpm and pitch schedule of a mission in the multi-rotational-speed mode
and the conventional 3-speed mode, with the no-go rpm bands of the blade dynamics (paper
section 6, Eqs. 21-24, Table 4, Figs. 13-24).

Library entry point: :func:`schedule_mission`, returning a
:class:`~propsched.schedule.result.ScheduleResult` (``python -m propsched schedule`` is
:mod:`propsched.commands.schedule`).
"""

from __future__ import annotations

import time

import numpy as np

from propsched.bem import Rotor
from propsched.errors import UserError
from propsched.schedule import baselines as fixed
from propsched.schedule import diagnostics as diag
from propsched.schedule import export
from propsched.schedule import polish as exact_polish
from propsched.schedule.assignment import assign_levels
from propsched.schedule.branch import (
    Band,
    band_index,
    enumerate_bands,
    nearest_edge_rule,
)
from propsched.schedule.casadi_polars import SmoothPolars
from propsched.schedule.limits import Limits
from propsched.schedule.mission import Mission
from propsched.schedule.problem import ModeProblem, unreachable_message
from propsched.schedule.result import ModeOutcome, ScheduleResult, worse_steps

#: Why the exact-BEM polish is skipped with rate limits (see :mod:`propsched.schedule.polish`).
COUPLED_NO_POLISH = ("--max-rpm-step/--max-pitch-step couple consecutive steps; a per-variable "
                     "move could break a rate limit, so the NLP's rpm are kept")


class ModeUnreachable(UserError):
    """A mode's schedule cannot make the thrust of some steps within the limits."""

    def __init__(self, message: str, mode: str, steps: list[int], variables: list[str]):
        super().__init__(message)
        self.mode, self.steps, self.variables = mode, steps, variables


def _run_mode(mode, mission, prop, limits, bands, rotor, smooth, progress, start_rpm=None,
              start=None, powertrain=None, objective="shaft"):
    """One mode's outcome; the relaxed solve starts at ``start`` (a packed NLP point) or with
    the rpm variables at ``start_rpm``, else from the problem's own starts. ``powertrain``,
    ``objective``: what the NLP and the polish minimise (:class:`ModeProblem`)."""
    t0 = time.perf_counter()
    problem = ModeProblem(mode, mission, prop, limits, rotor=rotor, smooth=smooth,
                          powertrain=powertrain, objective=objective)
    x0 = start if start is not None else (
        problem.start_at(start_rpm) if start_rpm is not None else None)
    relaxed = problem.solve(x0=x0, label="relaxation")
    msg = unreachable_message(problem, relaxed)
    if msg:
        bad = relaxed.infeasible_steps()
        raise ModeUnreachable(f"{mission.source or mission.name}: {msg}", mode=mode,
                              steps=[int(mission.step[i]) for i in bad],
                              variables=sorted({problem.var_names[problem.var_of_step[i]]
                                                for i in bad}))
    branch = nearest = None
    final = relaxed
    if bands:
        branch = enumerate_bands(problem, relaxed, bands, progress=progress, label=mode)
        final = branch.solution
        nearest = nearest_edge_rule(problem, relaxed, bands, label=mode)
        if nearest is not None and nearest.infeasible_steps().size:
            nearest = None  # the nearest edge cannot deliver the thrust: no comparison
    problem.release_nlp()  # the mode's last solve: the polish and the outcome need the trim only
    t_relax0, t_relax, pol_relax, _ = _polished(problem, relaxed, None, [], limits)
    sides = branch.side if branch is not None else None
    if bands:
        known = (t_relax0, t_relax, pol_relax) if final is relaxed else None
        t_final0, t_final, pol_final, sides = _polished(problem, final, sides, bands, limits,
                                                        branch=branch, reuse=pol_relax,
                                                        known=known)
    else:
        t_final0, t_final, pol_final = t_relax0, t_relax, pol_relax
    t_near = None
    if nearest is not None:  # the paper's rule: rpm pinned at the edge, the others polished
        pinned = np.flatnonzero(band_index(relaxed.rpm_var, bands) >= 0)
        t_near = _polished(problem, nearest, None, bands, limits, pinned, reuse=pol_final)[1]
    if bands and _cost(problem, t_final) < _cost(problem, t_relax):
        # the band-enforced schedule is feasible for the relaxed problem: a relaxed optimum
        # costing more is a worse local optimum, replaced by it (relaxed <= enforced)
        relaxed, t_relax, t_relax0, pol_relax = final, t_final, t_final0, pol_final
    oc = ModeOutcome(mode=mode, problem=problem, relaxed=relaxed, final=final,
                     table_relaxed=t_relax, table=t_final, branch=branch, nearest=nearest,
                     table_nearest=t_near, table_nlp=t_final0, table_relaxed_nlp=t_relax0,
                     polish=pol_final, polish_relaxed=pol_relax, sides=sides)
    oc.wall_s = time.perf_counter() - t0
    return oc


def _cost(problem, table) -> float:
    """What the objective integrates over the mission for a step table (the shaft energy
    [J] without a powertrain: ``table.energy``)."""
    return float(np.sum(problem.table_rate(table) * np.asarray(problem.mission.duration_s)))


def _lowest_rival(power, rivals, which: str, rate=None):
    """Per step, the rival whose usable step needs less power than ``power`` and least of
    all: ``(take mask, rival table rows to take)`` for ``which`` = "relaxed" or
    "enforced"; ``None`` rows where no rival is lower. ``rate``: what is compared per step
    of a table (default its power; a powertrain objective's consumption)."""
    rate = rate if rate is not None else (lambda t: t.power)
    best, table, take = power.copy(), None, np.zeros(power.size, dtype=bool)
    for r in rivals:
        t, usable = getattr(r, which), getattr(r, f"usable_{which}")
        lower = usable & (rate(t) < best)
        if np.any(lower):
            table = t if table is None else export.take_rows(table, t, lower)
            best = np.where(lower, rate(t), best)
            take |= lower
    return take, table


def _start_from_rivals(multi: ModeOutcome, rivals) -> np.ndarray:
    """A multi NLP start taking, at each step where a baseline's solution is a feasible
    multi step needing less power, that rpm with the pitch and inflow re-trimmed there
    (numpy BEM); the first solve's point elsewhere."""
    sol, problem = multi.relaxed, multi.problem
    take, rows = _lowest_rival(problem.table_rate(multi.table_relaxed), rivals, "relaxed",
                               problem.table_rate)
    rpm, pitch, phi = sol.rpm.copy(), sol.pitch.copy(), sol.phi.copy()
    steps = np.flatnonzero(take)
    if steps.size:
        p, f, _, ok, _ = problem.trim(steps, rows.rpm[steps])
        steps, p, f = steps[ok], p[ok], f[ok]
        rpm[steps], pitch[steps], phi[steps] = rows.rpm[steps], p, f
    return problem.nlp.pack(rpm, pitch, phi)


def _polished(problem, sol, sides, bands, limits, pinned=None, branch=None, reuse=None,
              known=None):
    """``(exact table at the NLP rpm, exact table after the rpm polish, PolishResult, sides)``.
    The polish keeps every rpm variable on its side of every band, except that with a
    ``branch`` result the other side of each band the enumeration decided is polished too and
    taken where its exact energy is lower (:func:`~propsched.schedule.polish.side_check`;
    ``sides`` then follow); it is skipped with rate limits (:data:`COUPLED_NO_POLISH`).
    ``reuse``: an earlier polish of the problem whose variables are kept where the NLP left
    them where they were (:func:`~propsched.schedule.polish.polish`). ``known``: the
    ``(table at the NLP rpm, polished table, PolishResult)`` of an earlier call on the same
    solution ``sol`` without bands, every variable free of them (no relaxed rpm inside a
    band); its tables are returned again where the polish ends at the same rpm and pitch (the
    exact BEM would only repeat them; a side moved across a band moves the rpm)."""
    t_nlp = known[0] if known is not None else export.evaluate(problem, sol, sides)
    if limits.coupled:
        return t_nlp, t_nlp, exact_polish.skipped(sol, COUPLED_NO_POLISH), sides
    lo, hi = exact_polish.allowed_segments(problem, sol.rpm_var, bands)
    if pinned is not None and len(pinned):
        lo[pinned] = hi[pinned] = sol.rpm_var[pinned]
    pol = exact_polish.polish(problem, sol, lo, hi, reuse=reuse)
    if branch is not None and bands:
        pol = exact_polish.side_check(problem, sol, pol, bands, branch.band_of_var)
        if np.any(pol.side_changed):
            sides = list(sides)
            for k in np.flatnonzero(pol.side_changed):
                b = bands[pol.side_band[k]]
                sides[k] = "below" if pol.rpm_var[k] <= b.rpm_min + 1e-3 else "above"
    if not pol.applied:
        return t_nlp, t_nlp, pol, sides
    if (known is not None and np.array_equal(pol.rpm, known[2].rpm)
            and np.array_equal(pol.pitch, known[2].pitch)):
        return t_nlp, known[1], pol, sides
    return (t_nlp, export.evaluate(problem, sol, sides, rpm=pol.rpm, pitch0=pol.pitch,
                                   at_nlp=t_nlp), pol, sides)


def _no_worse_than_baselines(result, mission, prop, limits, bands, rotor, smooth, progress,
                             **objective):
    """If the one mission NLP landed in a worse local optimum than some baseline at a step
    where the baseline's solution is a feasible multi step (:meth:`ScheduleResult.rivals`:
    the 3-speed mode, fixed levels, a given rpm), solve multi again from the baselines'
    per-step solutions there and keep the lower-energy outcome; where a baseline's exact-BEM
    step is still lower (steps are independent without rate limits), that step is taken.
    Recorded in ``result.restarts``."""
    multi, rivals = result.modes.get("multi"), result.rivals()
    worse = {name: worse_steps(multi, r) for name, r in rivals.items()}
    worse = {name: w for name, w in worse.items() if w.size}
    if not worse:
        return
    steps = np.unique(np.concatenate(list(worse.values())))
    again = _run_mode("multi", mission, prop, limits, bands, rotor, smooth, progress,
                      start=_start_from_rivals(multi, list(rivals.values())), **objective)
    again.wall_s += multi.wall_s
    better = (again.cost() <= multi.cost() and
              again.cost("relaxed") <= multi.cost("relaxed"))
    result.restarts.append({"mode": "multi", "from": sorted(worse),
                            "steps": [int(mission.step[i]) for i in steps],
                            "kept": "restart" if better else "first solve",
                            "energy_first_kWh": export.kwh(multi.energy()),
                            "energy_restart_kWh": export.kwh(again.energy())})
    if better:
        result.modes["multi"] = again
    if not limits.coupled:  # steps independent: a baseline's feasible step is a multi step
        mu = result.modes["multi"]
        taken = []
        for name, which in (("table", "enforced"), ("table_relaxed", "relaxed")):
            rate = mu.problem.table_rate
            take, rows = _lowest_rival(rate(getattr(mu, name)), list(rivals.values()), which,
                                       rate)
            if np.any(take):
                setattr(mu, name, export.take_rows(getattr(mu, name), rows, take))
                taken += [int(mission.step[i]) for i in np.flatnonzero(take)]
        result.restarts[-1]["steps_taken_from_baseline"] = sorted(set(taken))


def _infeasible(mode: str, exc: UserError) -> dict:
    """What summary.json and the printout say of a baseline that cannot fly the mission:
    the steps and rpm variables (levels) that fail, the reason with the binding limit, and
    the fix."""
    text = " ".join(str(exc).split())
    steps = getattr(exc, "steps", [])
    variables = getattr(exc, "variables", [])
    fix = ("raise the binding limit named above (e.g. --tip-mach-max when a level's rpm is "
           "capped by its fastest step), or give the capping steps another phase (level) in "
           "the mission CSV" if steps else "see the reason; the multi-rpm schedule is "
           "unaffected")
    return {"feasible": False, "steps": steps, "variables": variables, "reason": text,
            "fix": fix}


def schedule_mission(mission: Mission, prop, limits: Limits | None = None, *, mode: str = "both",
                     bands: list[Band] | None = None, band_source: str = "none",
                     progress: bool = True, baselines: list[fixed.Baseline] | None = None,
                     diagnostics: bool = True, powertrain=None,
                     objective: str = "shaft") -> ScheduleResult:
    """Minimum-energy schedules of ``mission`` for ``prop`` (modes multi, three or both; the
    "three" mode is the ``optimal`` baseline), every fixed-rpm baseline of ``baselines``
    flown by the exact BEM (:func:`propsched.schedule.baselines.evaluate_fixed`) and, with
    ``diagnostics``, the power map and schedule diagnostics
    (:mod:`propsched.schedule.diagnostics`). With a ``powertrain``
    (:class:`propsched.powertrain.Powertrain`) its limits hold and ``objective`` "fuel" or
    "electric" minimises its fuel mass or battery energy instead of the shaft energy; every
    schedule and baseline is evaluated with it (:mod:`propsched.schedule.powertrain_report`)."""
    pt_kw = {"powertrain": powertrain, "objective": objective}
    t0 = time.perf_counter()
    limits = limits if limits is not None else Limits()
    bands = list(bands or [])
    rotor = Rotor.from_propellers([prop])
    smooth = SmoothPolars(prop.polar_table())
    result = ScheduleResult(mission=mission, propeller_name=prop.name, limits=limits,
                            bands=bands, band_source=band_source, **pt_kw)
    for b in baselines or []:  # first: a refused level fails before any NLP is solved
        if b.kind != "optimal":
            fo = result.baselines[b.name] = fixed.evaluate_fixed(b, mission, prop, rotor,
                                                                 limits, bands)
            if not fo.reachable.all():  # reported; the multi schedule goes on
                result.infeasible_baselines[b.name] = fo.infeasible_report(mission)
    if mode in ("multi", "both"):
        result.modes["multi"] = _run_mode("multi", mission, prop, limits, bands, rotor, smooth,
                                          progress, **pt_kw)
    if mode in ("three", "both"):
        # which steps share which level is part of the optimal baseline (issue 21)
        result.assignment = assign = assign_levels(mission, rotor, limits, prop.twist75_rad,
                                                   bands)
        if not assign.feasible:
            info = assign.infeasible_report(mission)
            if "multi" not in result.modes:  # the only schedule asked for
                raise ModeUnreachable(f"{mission.source or mission.name}: 3-speed baseline: "
                                      f"{info['reason']}", mode="three", steps=info["steps"],
                                      variables=info["variables"])
            result.infeasible_baselines["three"] = info
    if mode in ("three", "both") and result.assignment.feasible:
        mission3 = mission.with_levels(result.assignment.level_of_step)
        _, used = mission3.level_index()  # start at the search's levels (a feasible point)
        rpm = result.assignment.level_rpm
        start = np.array([rpm[lev] for lev in used]) if rpm else None
        try:
            result.modes["three"] = _run_mode("three", mission3, prop, limits, bands, rotor,
                                              smooth, progress, start_rpm=start, **pt_kw)
        except UserError as exc:
            if "multi" not in result.modes:  # the only schedule asked for
                raise
            # a baseline that cannot fly the mission does not stop the multi-rpm schedule
            info = result.infeasible_baselines["three"] = _infeasible("three", exc)
            if rpm:  # the exact-BEM search flew every step: the NLP missed a feasible point
                levels = ", ".join(f"{k} {v:.0f}" for k, v in rpm.items())
                info["reason"] = (f"the 3-speed NLP failed although the assignment search "
                                  f"flies every step at levels {levels} rpm (exact BEM): a "
                                  f"propsched defect, please report; the NLP said: "
                                  f"{info['reason']}")
    _no_worse_than_baselines(result, mission, prop, limits, bands, rotor, smooth, progress,
                             **pt_kw)
    if diagnostics:
        diag.diagnose(result, prop, rotor)
    result.wall_s = time.perf_counter() - t0
    return result
