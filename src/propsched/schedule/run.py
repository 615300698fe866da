"""The minimum-energy rpm and pitch schedule of a mission in the multi-rotational-speed mode
and the conventional 3-speed mode, with the no-go rpm bands of the blade dynamics (paper
section 6, Eqs. 21-24, Table 4, Figs. 13-24).

The schedule is a list of named stages, each returning a typed result (:func:`solve_mission`
reads as that list): :func:`build` (the mode's NLP problem; the 3-speed mode's levels from the
exact-BEM assignment search) -> :func:`relax` (the NLP without bands, recovered from
exact-BEM feasible points where it misses a reachable thrust) -> :func:`enforce_bands` (the
no-go band enumeration) -> :func:`polish` (the exact-BEM tables, rpm polished) ->
:func:`safeguard` (multi no worse than a baseline). Each stage marks the ``source`` of the rows
it decides (:data:`NLP` ... :data:`BASELINE`), written in the schedule CSVs.

The public entry point is :func:`propsched.schedule_mission` (:mod:`propsched.api`), which
resolves its inputs and calls :func:`solve_mission`; ``python -m propsched schedule``
(:mod:`propsched.commands.schedule`) calls it.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from propsched import runtime
from propsched.bem import OK, Rotor
from propsched.errors import InternalError, UserError
from propsched.schedule import baselines as fixed
from propsched.schedule import diagnostics as diag
from propsched.schedule import export
from propsched.schedule import polish as exact_polish
from propsched.schedule.assignment import assign_levels
from propsched.schedule.branch import (
    Band,
    BranchResult,
    band_index,
    enumerate_bands,
    nearest_edge_rule,
)
from propsched.schedule.casadi_polars import SmoothPolars
from propsched.schedule.limits import LIMIT_PARAMETERS, Limits
from propsched.schedule.mission import Mission
from propsched.schedule.nlp import NLPSolution, load_ipopt
from propsched.schedule.problem import START_FRACTIONS, ModeProblem, at_powertrain_limit
from propsched.schedule.reach import (
    FeasiblePoints,
    feasible_points,
    out_of_reach_message,
    thrust_reach,
)
from propsched.schedule.result import (
    NO_WORSE_RTOL,
    THRUST_RTOL,
    ModeOutcome,
    ScheduleResult,
    worse_steps,
)

#: Why the exact-BEM polish is skipped with rate limits (see :mod:`propsched.schedule.polish`).
COUPLED_NO_POLISH = ("max_rpm_step/max_pitch_step_rad couple consecutive steps; a per-variable "
                     "move could break a rate limit, so the NLP's rpm are kept")


class ModeUnreachable(UserError):
    """A mode's schedule cannot make the thrust of some steps within the limits."""

    def __init__(self, message: str, mode: str, steps: list[int], variables: list[str]):
        super().__init__(message, parameters=LIMIT_PARAMETERS)  # the limit that binds
        self.mode, self.steps, self.variables = mode, steps, variables


#: The ``source`` of a schedule row (the schedule CSV's ``source`` column, summary.json
#: ``row_sources``; docs/reference/file-formats.md): the stage that decided its rpm first,
#: then each later stage that changed it, joined by ``+``.
NLP = "nlp"  # the mode's NLP (relaxation, or the band enumeration's final solve)
EXACT = "exact-bem"  # rpm pinned at an exact-BEM feasible point by the reach recovery
RESTART = "+restart"  # the NLP re-solved from a baseline's solution at this step
RECOVERY = "+recovery"  # the NLP re-solved to meet a thrust the first solve missed
BANDS = "+bands"  # moved out of a no-go band by the band enumeration
POLISH = "+polish"  # rpm moved by the exact-BEM polish (side check included)
BASELINE = "baseline:"  # + the schedule's name: the safeguard took a baseline's row


@dataclass(frozen=True)
class Inputs:
    """What every stage of one mission's schedule reads (SI)."""

    mission: Mission
    prop: object  # propsched.geometry.Propeller
    limits: Limits
    bands: list[Band]
    rotor: Rotor
    smooth: SmoothPolars
    progress: bool = False
    powertrain: object | None = None  # propsched.powertrain.Powertrain
    objective: str = "shaft"


@dataclass
class Built:
    """Stage 1, build: one mode's NLP problem and its start ``x0`` (a packed NLP point, or
    None: the problem's own starts); ``source`` per step (:data:`NLP`, or ``nlp+restart``
    where the start is a baseline's solution); ``t0``: when the mode's work began."""

    inputs: Inputs
    problem: ModeProblem
    x0: np.ndarray | None
    source: list[str]
    t0: float


@dataclass
class Relaxed:
    """Stage 2, relax: the NLP solution without the no-go bands meeting every reachable
    thrust, how it was recovered (``recovery``, None: the first solve met them) and the
    ``source`` of each step."""

    solution: NLPSolution
    recovery: dict | None
    source: list[str]


@dataclass
class Enforced:
    """Stage 3, enforce bands: the band-enforced solution (the relaxed one without bands),
    the enumeration, the paper's nearest-edge rule (None unless it flies every step), the
    side of each rpm variable and the ``source`` of each step."""

    solution: NLPSolution
    branch: BranchResult | None
    nearest: NLPSolution | None
    sides: list[str] | None
    source: list[str]


@dataclass
class Polished:
    """Stage 4, polish, of one NLP solution: the exact-BEM table at the NLP's rpm
    (``table_nlp``), the table after the exact-BEM rpm polish, the polish and the sides."""

    table_nlp: export.StepTable
    table: export.StepTable
    polish: exact_polish.PolishResult
    sides: list[str] | None
    #: (N,) the pitch guess ``table`` was re-trimmed from (with ``table.rpm``, the inputs of
    #: its exact BEM: :func:`propsched.schedule.export.evaluate`'s ``known_rows``)
    pitch0: np.ndarray | None = None


@dataclass
class Safeguard:
    """Stage 5, baseline safeguard: the multi outcome to keep and what was done
    (``record``, an entry of ``ScheduleResult.restarts``; None: no baseline was better)."""

    multi: ModeOutcome | None
    record: dict | None = None


def solve_mission(mission: Mission, prop, limits: Limits | None = None, *, mode: str = "both",
                  bands: list[Band] | None = None, band_source: str = "none",
                  progress: bool = True, baselines: list[fixed.Baseline] | None = None,
                  diagnostics: bool = True, powertrain=None,
                  objective: str = "shaft", diagnostics_ahead: bool = False
                  ) -> ScheduleResult:
    """The stages of one mission's schedule, on resolved inputs (``mode`` multi, three or
    both; the public entry point, which resolves them, is :func:`propsched.schedule_mission`):
    every fixed-rpm baseline of ``baselines`` flown by the exact BEM
    (:func:`propsched.schedule.baselines.evaluate_fixed`; first, so that a refused level fails
    before any NLP is solved); per mode :func:`build` -> :func:`relax` ->
    :func:`enforce_bands` -> :func:`polish`; then :func:`safeguard` (multi no worse than a
    baseline) and, with ``diagnostics``, the power map and schedule diagnostics
    (:mod:`propsched.schedule.diagnostics`). With a ``powertrain``
    (:class:`propsched.powertrain.Powertrain`) its limits hold and ``objective`` "fuel" or
    "electric" minimises its fuel mass or battery energy instead of the shaft energy; every
    schedule and baseline is evaluated with it (:mod:`propsched.schedule.powertrain_report`).
    With both modes and :func:`propsched.runtime.parallel_modes` configured, the two modes
    are solved at once on two processes (:func:`_both_modes_at_once`; the same result);
    with ``diagnostics`` or ``diagnostics_ahead`` (the caller calls
    :func:`~propsched.schedule.diagnostics.diagnose` later) this process computes the power
    map and flat intervals while it waits for the 3-speed mode."""
    t0 = time.perf_counter()
    limits = limits if limits is not None else Limits()
    rotor = Rotor.from_propellers([prop])
    inputs = Inputs(mission, prop, limits, list(bands or []), rotor,
                    SmoothPolars(prop.polar_table()), progress, powertrain, objective)
    result = ScheduleResult(mission=mission, propeller_name=prop.name, limits=limits,
                            bands=inputs.bands, band_source=band_source,
                            powertrain=powertrain, objective=objective)
    _fly_fixed_baselines(inputs, result, baselines or [])
    if mode == "both" and runtime.parallel_modes():
        _both_modes_at_once(inputs, result, diagnostics or diagnostics_ahead)
    else:
        if mode in ("multi", "both"):
            result.modes["multi"] = solve_mode(build(inputs, "multi"))
        if mode in ("three", "both"):
            _keep_three_speed(result, _three_speed(inputs, alone=mode == "three"))
    guard = safeguard(inputs, result)
    if guard.record is not None:
        result.restarts.append(guard.record)
        result.modes["multi"] = guard.multi
    if diagnostics:
        diag.diagnose(result, prop, rotor)
    result.wall_s = time.perf_counter() - t0
    return result


def solve_mode(built: Built) -> ModeOutcome:
    """One mode's schedule: :func:`relax` -> :func:`enforce_bands` -> :func:`polish`."""
    relaxed = relax(built)
    enforced = enforce_bands(built, relaxed)
    return polish(built, relaxed, enforced)


def build(inputs: Inputs, mode: str, *, mission: Mission | None = None, start_rpm=None,
          start=None, restarted=None) -> Built:
    """Stage 1: the mode's NLP problem (:class:`ModeProblem`, what the NLP and the polish
    minimise: ``inputs.objective``) on ``mission`` (default the inputs'; the 3-speed mode's
    has the exact-BEM level assignment's levels), started at ``start`` (a packed NLP point)
    or with the rpm variables at ``start_rpm`` (the assignment search's levels), else from
    the problem's own starts. ``restarted`` (N,) bool: the steps whose start is a baseline's
    solution (:func:`safeguard`)."""
    t0 = time.perf_counter()
    m = mission if mission is not None else inputs.mission
    problem = ModeProblem(mode, m, inputs.prop, inputs.limits, rotor=inputs.rotor,
                          smooth=inputs.smooth, powertrain=inputs.powertrain,
                          objective=inputs.objective)
    x0 = start if start is not None else (
        problem.start_at(start_rpm) if start_rpm is not None else None)
    source = [NLP + RESTART if restarted is not None and restarted[i] else NLP
              for i in range(m.n_steps)]
    return Built(inputs, problem, x0, source, t0)


def relax(built: Built) -> Relaxed:
    """Stage 2: the NLP without the no-go bands, meeting the thrust of every step the exact
    BEM reaches (:func:`_relaxation`: restarts from exact-BEM feasible points, a feasibility
    phase; :class:`ModeUnreachable` for a step out of reach). The steps of the rpm variables
    it had to recover are ``+recovery``, or :data:`EXACT` where the kept solution pins them
    at their exact-BEM feasible rpm."""
    problem = built.problem
    sol, recovery, recovered, pinned = _relaxation(problem, built.x0)
    var = problem.var_of_step
    source = [EXACT if var[i] in pinned else s + RECOVERY if var[i] in recovered else s
              for i, s in enumerate(built.source)]
    return Relaxed(sol, recovery, source)


def enforce_bands(built: Built, relaxed: Relaxed) -> Enforced:
    """Stage 3: the no-go band enumeration from the relaxed solution (:func:`_enumerate`;
    none without bands) and the paper's nearest-edge rule to compare it with. Where the
    enumeration re-solved, a variable moved out of a band is ``+bands`` and a pinned one is
    free again (``nlp+recovery``)."""
    problem, bands = built.problem, built.inputs.bands
    if not bands:
        return Enforced(relaxed.solution, None, None, None, relaxed.source)
    branch = _enumerate(problem, relaxed.solution, bands, built.inputs.progress)
    nearest = nearest_edge_rule(problem, relaxed.solution, bands, label=problem.mode)
    if nearest is not None and nearest.infeasible_steps().size:
        nearest = None  # the nearest edge cannot deliver the thrust: no comparison
    source = relaxed.source
    if branch.solution is not relaxed.solution:
        moved = branch.band_of_var[problem.var_of_step] >= 0
        source = [(NLP + RECOVERY if s == EXACT else s) + (BANDS if moved[i] else "")
                  for i, s in enumerate(source)]
    return Enforced(branch.solution, branch, nearest, branch.side, source)


def polish(built: Built, relaxed: Relaxed, enforced: Enforced) -> ModeOutcome:
    """Stage 4: the exact-BEM tables of the relaxed and band-enforced solutions with the rpm
    polished (:func:`_polish_solution`), the recovery judged on the exact BEM
    (:func:`_judge_recovery`), the nearest-edge rule polished with its rpm pinned at the
    edge; a relaxed schedule costing more than the band-enforced one (feasible for it: a
    worse local optimum) is replaced by it (relaxed <= enforced)."""
    problem, bands = built.problem, built.inputs.bands
    problem.release_nlp()  # the mode's last solve: the polish and the outcome need the trim only
    free = _polish_solution(built, relaxed.solution, relaxed.source)
    _judge_recovery(relaxed.recovery, problem.mission, free.table, problem.limits)
    final = free
    if bands:
        final = _polish_solution(built, enforced.solution, enforced.source, enforced.sides,
                                 bands=bands, branch=enforced.branch, reuse=free,
                                 known=free if enforced.solution is relaxed.solution else None)
    t_near = None
    if enforced.nearest is not None:  # the paper's rule: rpm pinned at the edge, the others
        pinned = np.flatnonzero(band_index(relaxed.solution.rpm_var, bands) >= 0)  # polished
        t_near = _polish_solution(built, enforced.nearest, enforced.source, pinned=pinned,
                                  reuse=final, bands=bands).table
    relaxed_sol = relaxed.solution
    if bands and _cost(problem, final.table) < _cost(problem, free.table):
        # the band-enforced schedule is feasible for the relaxed problem: a relaxed optimum
        # costing more is a worse local optimum, replaced by it (relaxed <= enforced)
        relaxed_sol, free = enforced.solution, final
    oc = ModeOutcome(mode=problem.mode, problem=problem, relaxed=relaxed_sol,
                     final=enforced.solution, table_relaxed=free.table, table=final.table,
                     branch=enforced.branch, nearest=enforced.nearest, table_nearest=t_near,
                     table_nlp=final.table_nlp, table_relaxed_nlp=free.table_nlp,
                     polish=final.polish, polish_relaxed=free.polish, sides=final.sides,
                     recovery=relaxed.recovery)
    oc.wall_s = time.perf_counter() - built.t0
    return oc


def safeguard(inputs: Inputs, result: ScheduleResult) -> Safeguard:
    """Stage 5: if the one mission NLP landed in a worse local optimum than some baseline at
    a step where the baseline's solution is a feasible multi step (:meth:`ScheduleResult.
    rivals`: the 3-speed mode, fixed levels, a given rpm), solve multi again from the
    baselines' per-step solutions there (:func:`solve_mode`) and keep the lower-cost
    outcome; where a baseline's exact-BEM step is still lower (steps are independent without
    rate limits), that row is taken (``source`` ``baseline:<schedule>``)."""
    mission, multi, rivals = inputs.mission, result.modes.get("multi"), result.rivals()
    worse = {name: worse_steps(multi, r) for name, r in rivals.items()}
    worse = {name: w for name, w in worse.items() if w.size}
    if not worse:
        return Safeguard(multi)
    steps = np.unique(np.concatenate(list(worse.values())))
    start, restarted = _start_from_rivals(multi, list(rivals.values()))
    again = solve_mode(build(inputs, "multi", start=start, restarted=restarted))
    again.wall_s += multi.wall_s
    better = (again.cost() <= multi.cost() and
              again.cost("relaxed") <= multi.cost("relaxed"))
    record = {"mode": "multi", "from": sorted(worse),
              "steps": [int(mission.step[i]) for i in steps],
              "kept": "restart" if better else "first solve",
              "energy_first_kWh": export.kwh(multi.energy()),
              "energy_restart_kWh": export.kwh(again.energy())}
    mu = again if better else multi
    if not inputs.limits.coupled:  # steps independent: a baseline's feasible step is a multi step
        taken, tables = [], {}
        for name, which in (("table", "enforced"), ("table_relaxed", "relaxed")):
            rate = mu.problem.table_rate
            take, rows, who = _lowest_rival(rate(getattr(mu, name)), list(rivals.values()),
                                            which, rate)
            if np.any(take):
                table = export.take_rows(getattr(mu, name), rows, take)
                tables[name] = replace(table, source=[
                    BASELINE + w if t else s
                    for s, t, w in zip(table.source, take, who, strict=True)])
                taken += [int(mission.step[i]) for i in np.flatnonzero(take)]
        mu = replace(mu, **tables)
        record["steps_taken_from_baseline"] = sorted(set(taken))
    return Safeguard(mu, record)


def _fly_fixed_baselines(inputs: Inputs, result: ScheduleResult, baselines) -> None:
    """Every fixed-rpm baseline (all but ``optimal``, the 3-speed mode) flown by the exact
    BEM into ``result.baselines``; one that cannot fly the mission is reported
    (``result.infeasible_baselines``) and the multi schedule goes on."""
    for b in baselines:
        if b.kind != "optimal":
            fo = result.baselines[b.name] = fixed.evaluate_fixed(
                b, inputs.mission, inputs.prop, inputs.rotor, inputs.limits, inputs.bands)
            if not fo.reachable.all():
                result.infeasible_baselines[b.name] = fo.infeasible_report(inputs.mission)


def _both_modes_at_once(inputs: Inputs, result: ScheduleResult, map_ahead: bool) -> None:
    """Both modes at once (``mode="both"``): the 3-speed mode (:func:`_three_speed`) in a
    forked child (:class:`propsched.runtime.Forked`, one BEM and one BLAS thread per
    process while both run), the multi mode here. The modes share nothing until the
    safeguard, and a mode's work does not depend on what ran before it in the process, so
    the result is the serial one (``tests/test_schedule_parallel_modes.py``); the child sends
    back its part of the result, the objects of ``inputs`` by reference. An error of the
    multi mode stops the child and is raised, as in the serial order, where the 3-speed
    mode would not have started. With ``map_ahead``, this process then computes the power
    map of the diagnostics over the multi and baseline rpm and the flat intervals around the
    multi optimum (:func:`~propsched.schedule.diagnostics.diagnose_ahead`) while the child
    has not finished: :func:`~propsched.schedule.diagnostics.diagnose` uses them where they
    are what it would compute, and computes its own otherwise."""
    shared = [inputs, inputs.mission, inputs.prop, inputs.limits, inputs.rotor, inputs.smooth,
              inputs.powertrain, *inputs.bands]
    load_ipopt()  # its OpenBLAS limited to one thread per process too while both run
    # the child draws no progress bar (two bars would overwrite each other's line)
    with runtime.Forked(_three_speed, replace(inputs, progress=False), False,
                        shared=shared) as three:
        result.modes["multi"] = solve_mode(build(inputs, "multi"))
        if map_ahead and not three.ready():
            result.diagnostics_ahead = diag.diagnose_ahead(
                result, inputs.prop, inputs.rotor, more=lambda: not three.ready())
        _keep_three_speed(result, three.result())


@dataclass
class ThreeSpeed:
    """What the 3-speed mode adds to a :class:`ScheduleResult`: the level assignment, the
    mode's outcome (None: it cannot fly the mission) and then why (``infeasible``)."""

    assignment: object  # propsched.schedule.assignment.Assignment
    outcome: ModeOutcome | None = None
    infeasible: dict | None = None


def _keep_three_speed(result: ScheduleResult, three: ThreeSpeed) -> None:
    result.assignment = three.assignment
    if three.outcome is not None:
        result.modes["three"] = three.outcome
    if three.infeasible is not None:
        result.infeasible_baselines["three"] = three.infeasible


def _three_speed(inputs: Inputs, alone: bool) -> ThreeSpeed:
    """The 3-speed mode: which steps share which level is part of the optimal baseline
    (the exact-BEM assignment search, :func:`~propsched.schedule.assignment.assign_levels`,
    issue 21), then its stages from the search's levels (a feasible point). A 3-speed
    schedule that cannot fly the mission raises :class:`ModeUnreachable` when it is the only
    schedule asked for (``alone``), else it is reported (``infeasible``) and the multi
    schedule stands."""
    mission = inputs.mission
    assign = assign_levels(mission, inputs.rotor, inputs.limits, inputs.prop.twist75_rad,
                           inputs.bands)
    if not assign.feasible:
        info = assign.infeasible_report(mission)
        if alone:
            raise ModeUnreachable(f"{mission.source or mission.name}: 3-speed baseline: "
                                  f"{info['reason']}", mode="three", steps=info["steps"],
                                  variables=info["variables"])
        return ThreeSpeed(assign, infeasible=info)
    mission3 = mission.with_levels(assign.level_of_step)
    _, used = mission3.level_index()  # start at the search's levels (a feasible point)
    rpm = assign.level_rpm
    start = np.array([rpm[lev] for lev in used]) if rpm else None
    try:
        return ThreeSpeed(assign, solve_mode(build(inputs, "three", mission=mission3,
                                                   start_rpm=start)))
    except UserError as exc:
        if alone:
            raise
        # a baseline that cannot fly the mission does not stop the multi-rpm schedule
        info = _infeasible("three", exc)
        if rpm:  # the exact-BEM search flew every step: the NLP missed a feasible point
            levels = ", ".join(f"{k} {v:.0f}" for k, v in rpm.items())
            info["reason"] = (f"the 3-speed NLP failed although the assignment search "
                              f"flies every step at levels {levels} rpm (exact BEM): a "
                              f"propsched defect, please report; the NLP said: "
                              f"{info['reason']}")
        return ThreeSpeed(assign, infeasible=info)


def _unreachable(problem, steps, message: str) -> ModeUnreachable:
    m = problem.mission
    return ModeUnreachable(f"{m.source or m.name}: {message}", mode=problem.mode,
                           steps=[int(m.step[i]) for i in steps],
                           variables=sorted({problem.var_names[problem.var_of_step[i]]
                                             for i in steps}))


#: the recovery's feasibility phase: the missed steps' rpm variables pinned at their exact-BEM
#: feasible rpm
PINNED = "feasibility phase (missed variables pinned)"


def _relaxation(problem: ModeProblem, x0) -> tuple[NLPSolution, dict | None, np.ndarray,
                                                    np.ndarray]:
    """The relaxed (no bands) NLP solution, meeting the thrust of every step that the
    exact-BEM reach search (:func:`~propsched.schedule.reach.thrust_reach`) reaches, the
    record of how (None: the first solve met every thrust), the rpm variables it recovered
    and those the kept solution pins at their exact-BEM feasible rpm.

    Out of reach is decided on the exact BEM only, never by the NLP: a missed step that an
    exact-BEM grid point flies (:func:`~propsched.schedule.reach.feasible_points`, cheap) is
    reachable; the others go to the reach search, and one it cannot reach raises
    :class:`ModeUnreachable` (the user's mission or limits; exit 2). A step the NLP misses but
    the exact BEM reaches is the NLP's failure (a poor local optimum of the elastic thrust, or
    an Ipopt failure): the relaxation restarts from the feasible points of the missed steps'
    rpm variables (the search's own point among the candidates); if that still
    misses, a feasibility phase pins those variables at their feasible rpm and then frees them
    from the pinned solution. Steps every attempt misses (``nlp_missed_steps``) are judged on
    the exact BEM by :func:`_judge_recovery`. In the 3-speed mode a level none of whose
    candidate rpm flies all its steps, each reachable alone, is a baseline that cannot fly
    the mission (:class:`ModeUnreachable` naming the steps' rpm ranges)."""
    m = problem.mission
    try:
        sol = problem.solve(x0=x0, label="relaxation")
        missed, how = sol.infeasible_steps(), sol.status
    except UserError as exc:  # Ipopt's failure is not a verdict on the mission
        sol, missed, how = None, np.arange(m.n_steps), " ".join(str(exc).split())
    if sol is not None and not missed.size:
        return sol, None, np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    variables = np.unique(problem.var_of_step[missed])
    pts = feasible_points(problem, variables)
    # a feasible grid point proves a step reachable; the search decides the others
    alone = np.isnan(pts.step_rpm_range[:, 0])
    unsure = pts.steps[alone & np.isin(pts.steps, missed)]
    record = {"missed_steps": [int(m.step[i]) for i in missed], "first_solve": how}
    if unsure.size:
        reach = thrust_reach(problem, unsure)
        out = reach.outside(m.thrust_N[unsure])
        if np.any(out):
            raise _unreachable(problem, unsure[out], out_of_reach_message(problem, reach))
        record["reach_search"] = {"steps": [int(m.step[i]) for i in unsure],
                                  "required_N": m.thrust_N[unsure],
                                  "max_N": reach.max_thrust, "min_N": reach.min_thrust}
        # reachable off the grid: the grid again with the search's own rpm of each variable
        extra = problem.rpm_lb0[variables].copy()
        at = np.searchsorted(variables, problem.var_of_step[unsure])
        extra[at] = reach.rpm_at_max
        pts = feasible_points(problem, variables, extra)
    if problem.mode == "three" and not pts.found.all():
        raise _unreachable(problem, missed, _no_common_rpm_message(problem, pts))
    record["feasible_rpm"] = {problem.var_names[k]: r for k, r in
                              zip(pts.variables, pts.rpm, strict=True)}
    record["attempts"] = []
    start = _start_at_points(problem, sol, pts)
    tried, solved = [], {}

    def attempt(how, **kw):
        try:
            s = problem.solve(label=f"relaxation {how}", must_succeed=False, **kw)
        except UserError as exc:  # the NLP's diagnosis; the search has reached these steps
            record["attempts"].append({"start": how, "error": " ".join(str(exc).split())})
            return None
        bad = s.infeasible_steps() if s.success else np.arange(m.n_steps)
        record["attempts"].append({"start": how, "status": s.status,
                                   "missed_steps": [int(m.step[i]) for i in bad]})
        solved[how] = s
        tried.append((bad.size, len(tried), s))
        return s if s.success and not bad.size else None

    done = attempt("from the exact-BEM feasible points", x0=start)
    kept = "restart from the feasible points"
    if done is None and pts.found.any():
        lb, ub = problem.rpm_lb0.copy(), problem.rpm_ub0.copy()
        pin = pts.variables[pts.found]
        lb[pin] = ub[pin] = pts.rpm[pts.found]
        pinned = attempt(PINNED, rpm_lb=lb, rpm_ub=ub, x0=start)
        if pinned is not None:
            done = attempt("from the pinned solution", warm=pinned)
            kept = "freed from the pinned solution"
            if done is None or done.energy > pinned.energy:
                done, kept = pinned, "pinned at the feasible points"
    if done is None:  # judged on the exact BEM by _judge_recovery once the tables exist
        done = min(tried, key=lambda t: t[:2])[2] if tried else sol
        kept = "solve with the fewest missed steps"
        if done is None or (not done.success and sol is not None):
            done = sol
        if done is None:  # not one solution to write: nothing to keep but the record
            raise InternalError(f"{m.source or m.name} ({problem.mode}): no NLP solve "
                                f"succeeded, although the exact-BEM search reaches every "
                                f"step: {record}")
        still = done.infeasible_steps()
        record["nlp_missed_steps"] = [int(m.step[i]) for i in still]
        held = at_powertrain_limit(problem, done, still)
        if held:  # the exact-BEM reach knows no powertrain: its limit is the user's to raise
            pt = problem.powertrain
            raise _unreachable(problem, held, (
                f"the powertrain's {pt.limit_text()} holds step(s) "
                f"{', '.join(str(m.step[i]) for i in held)} below the required thrust "
                f"(raise it in {pt.file or pt.name})"))
        if done.success and np.all(problem.trim(still, done.rpm[still])[3]):
            # the exact BEM flies them at the NLP's rpm: the shortfall is the smooth model's
            # own, cleared so that the band enumeration branches these steps like the others
            # (it takes a step it sees missed as infeasible); the tables judge them again
            done.shortfall[still] = done.excess[still] = 0.0
            record["nlp_slack_cleared"] = True
    record["kept"] = kept
    none = np.zeros(0, dtype=int)
    pins = pts.variables[pts.found] if done is solved.get(PINNED, False) else none
    return done, record, (variables if done is not sol else none), pins


def _enumerate(problem: ModeProblem, relaxed: NLPSolution, bands, progress):
    """The no-go band enumeration (:func:`~propsched.schedule.branch.enumerate_bands`). Where
    it finds no side of a band that meets the thrust, the exact BEM judges, never the NLP: if
    exact-BEM points outside every band fly every step
    (:func:`~propsched.schedule.reach.feasible_points`), the enumeration failed (a defect of
    propsched, :class:`InternalError`, exit 1); else the steps no grid point flies go to the
    reach search on each gap between the bands, and one it reaches in none is out of reach
    (:class:`ModeUnreachable`, naming its best gap's figures); a 3-speed level each of whose
    steps flies alone but not together is refused as in :func:`_relaxation`. With rate
    limits the steps are coupled, so points that fly each step alone prove nothing: the
    enumeration's failure is a UserError naming the rate limits."""
    try:
        return enumerate_bands(problem, relaxed, bands, progress=progress, label=problem.mode)
    except UserError as exc:
        failure = exc
    m = problem.mission
    pts = feasible_points(problem, np.arange(problem.n_var), bands=bands)
    unsure = pts.steps[np.isnan(pts.step_rpm_range[:, 0])]
    for i in unsure:
        reaches = [thrust_reach(problem, [i], rpm_lb=lo, rpm_ub=hi)
                   for lo, hi in _gaps(problem, problem.var_of_step[i], bands)]
        if not any(not r.outside(m.thrust_N[[i]])[0] for r in reaches):
            best = max(reaches, key=lambda r: np.nan_to_num(r.max_thrust[0], nan=-np.inf),
                       default=None)
            var = problem.var_of_step[i]
            text = (f"step {int(m.step[i])}: the no-go bands cover its whole rpm range "
                    f"{problem.rpm_lb0[var]:.0f}..{problem.rpm_ub0[var]:.0f} rpm (no rpm outside "
                    "them); check the no-go bands or widen the rpm range"
                    if best is None else out_of_reach_message(problem, best))
            raise _unreachable(problem, [i], f"outside the no-go bands: {text}") from failure
    if problem.mode == "three" and not pts.found.all():
        raise _unreachable(problem, pts.steps[np.isin(problem.var_of_step[pts.steps],
                                                      pts.variables[~pts.found])],
                           "outside the no-go bands: " + _no_common_rpm_message(problem, pts)
                           ) from failure
    if problem.limits.coupled:  # points that fly each step alone may not fly the mission
        raise UserError(f"{m.source or m.name} ({problem.mode}): {failure}; each step flies "
                        "alone outside the bands, but the rate limits couple them "
                        "(max_rpm_step/max_pitch_step_rad)",
                        parameters=("max_rpm_step", "max_pitch_step_rad")) from failure
    raise InternalError(f"{m.source or m.name} ({problem.mode}): the no-go band enumeration "
                        f"found no feasible side ({' '.join(str(failure).split())}), but "
                        "exact-BEM points outside every band fly every step: a defect of "
                        "propsched") from failure


def _gaps(problem: ModeProblem, var: int, bands):
    """The rpm-variable bound arrays ``(lb, ub)`` of each gap between the bands inside the
    bounds of ``var`` (the other variables at their own bounds)."""
    lo, hi = problem.rpm_lb0[var], problem.rpm_ub0[var]
    cuts = sorted({lo, hi, *(e for b in bands for e in (b.rpm_min, b.rpm_max) if lo < e < hi)})
    for a, b in itertools.pairwise(cuts):
        if any(band.contains(0.5 * (a + b)) for band in bands):
            continue
        lb, ub = problem.rpm_lb0.copy(), problem.rpm_ub0.copy()
        lb[var], ub[var] = a, b
        yield lb, ub


def _judge_recovery(record: dict | None, mission: Mission, table, limits=None) -> None:
    """Judge the steps the relaxed NLP still misses after every restart of
    :func:`_relaxation` on its exact-BEM table (the pitch re-trimmed at the NLP's rpm, then
    the rpm polished): where the table meets their thrust within :data:`THRUST_RTOL` with a
    valid BEM state and every section trusted, the shortfall was the smooth NLP model's own
    and the written schedule flies them (``resolved``); else ``defect``: a bug of propsched
    that :meth:`ScheduleResult.check_failures` reports (exit 1; the files and this record
    in summary.json kept). With rate limits (``limits.coupled``) the re-trimmed table must
    also keep them (within :data:`RATE_RTOL`) between a missed step and its neighbours:
    else the shortfall was the rate limits', and the thrust is out of reach within them (a
    UserError, nothing written)."""
    if not record or not record.get("nlp_missed_steps"):
        return
    at = np.flatnonzero(np.isin(mission.step, record["nlp_missed_steps"]))
    if limits is not None and limits.coupled:
        _check_rates(mission, table, limits, at)
    err = np.abs(table.thrust[at] / mission.thrust_N[at] - 1.0)
    flies = (err <= THRUST_RTOL) & table.alpha_trusted[at] & (table.status[at] == OK)
    if np.all(flies):
        record["resolved"] = ("the exact-BEM table flies them (pitch re-trimmed at the NLP's "
                              "rpm): the smooth NLP model's own shortfall")
    else:
        record["defect"] = ("the schedule misses the thrust of step(s) "
                            + ", ".join(str(mission.step[i]) for i in at[~flies][:10])
                            + " that the exact-BEM reach search reaches, after every restart")


#: relative excess over a rate limit that the exact-BEM table of a missed step may show (its
#: pitch re-trimmed on the exact BEM: the smooth NLP model's ~0.2 % power difference moves
#: it by hundredths of a degree)
RATE_RTOL = 0.01


def _check_rates(mission: Mission, table, limits, at: np.ndarray) -> None:
    """UserError when the exact-BEM ``table`` breaks ``limits``' rpm or blade-angle rate
    limit by more than :data:`RATE_RTOL` between a step of ``at`` and a neighbour."""
    pairs = np.unique(np.concatenate([at - 1, at]))
    pairs = pairs[(pairs >= 0) & (pairs < mission.n_steps - 1)]
    for name, values, limit, unit, scale in (
            ("max_rpm_step", table.rpm, limits.max_rpm_step, "rpm", 1.0),
            ("max_pitch_step_rad", table.beta75, limits.max_pitch_step_rad, "deg",
             180.0 / math.pi)):
        if limit is None or not pairs.size:
            continue
        jump = np.abs(values[pairs + 1] - values[pairs])
        k = int(np.argmax(jump))
        if jump[k] > limit * (1.0 + RATE_RTOL):
            missed = ", ".join(str(s) for s in mission.step[at][:10])
            raise UserError(
                f"{mission.source or mission.name}: the thrust of step(s) {missed} is out of "
                f"reach within the rate limits: flying it changes the "
                f"{'rpm' if unit == 'rpm' else 'blade angle'} by {jump[k] * scale:.1f} {unit} "
                f"between steps {mission.step[pairs[k]]} and {mission.step[pairs[k] + 1]} "
                f"({name} {limit * scale:g} {unit}); relax max_rpm_step/max_pitch_step_rad",
                parameters=("max_rpm_step", "max_pitch_step_rad"))


def _start_at_points(problem: ModeProblem, sol: NLPSolution | None,
                     pts: FeasiblePoints) -> np.ndarray:
    """An NLP start with the rpm variables of ``pts`` at their feasible points (rpm, trimmed
    pitch and inflow angles) and the others where ``sol`` left them (without ``sol``: at
    the problem's first trim start fraction)."""
    found = pts.variables[pts.found]
    if sol is None:
        rpm_var = problem.rpm_lb0 + START_FRACTIONS[0] * (problem.rpm_ub0 - problem.rpm_lb0)
        rpm_var[found] = pts.rpm[pts.found]
        return problem.start_at(rpm_var)
    rpm_var, pitch, phi = sol.rpm_var.copy(), sol.pitch.copy(), sol.phi.copy()
    rpm_var[found] = pts.rpm[pts.found]
    at = np.isin(problem.var_of_step[pts.steps], found)
    pitch[pts.steps[at]], phi[pts.steps[at]] = pts.pitch[at], pts.phi[at]
    return problem.nlp.pack(rpm_var, pitch, phi)


def _no_common_rpm_message(problem: ModeProblem, pts: FeasiblePoints) -> str:
    """Why a level cannot fly its steps although each is reachable alone: on the exact-BEM
    grid of :func:`~propsched.schedule.reach.feasible_points`, the step whose feasible rpm
    start highest (it forces the level up) and the one whose feasible rpm end lowest (it caps
    the level), or the steps that fly at no grid rpm."""
    m = problem.mission
    parts = []
    for k in pts.variables[~pts.found]:
        at = np.flatnonzero(problem.var_of_step[pts.steps] == k)
        rng = pts.step_rpm_range[at]
        head = (f"{problem.var_names[k]} ({problem.rpm_lb0[k]:.0f}..{problem.rpm_ub0[k]:.0f} "
                "rpm): no rpm of an exact-BEM grid flies all its steps")
        none = at[np.isnan(rng[:, 0])]
        if none.size:
            parts.append(f"{head}; step(s) {', '.join(str(m.step[pts.steps[j]]) for j in none[:5])}"
                         " fly at no grid rpm (each reachable at some rpm of the search)")
            continue
        up, cap = at[int(np.argmax(rng[:, 0]))], at[int(np.argmin(rng[:, 1]))]
        parts.append(f"{head}: step {m.step[pts.steps[up]]} flies at "
                     f"{pts.step_rpm_range[up, 0]:.0f}-{pts.step_rpm_range[up, 1]:.0f} rpm only, "
                     f"step {m.step[pts.steps[cap]]} at {pts.step_rpm_range[cap, 0]:.0f}-"
                     f"{pts.step_rpm_range[cap, 1]:.0f} rpm only")
    return "thrust not reachable at one rpm per level: " + "; ".join(parts)


def _cost(problem, table) -> float:
    """What the objective integrates over the mission for a step table (the shaft energy
    [J] without a powertrain: ``table.energy``)."""
    return float(np.sum(problem.table_rate(table) * np.asarray(problem.mission.duration_s)))


def _lowest_rival(power, rivals, which: str, rate=None):
    """Per step, the rival whose usable step needs less power than ``power`` and least of
    all: ``(take mask, rival table rows to take, rival schedule name per step)`` for
    ``which`` = "relaxed" or "enforced"; ``None`` rows and "" names where no rival is
    lower. ``rate``: what is compared per step of a table (default its power; a powertrain
    objective's consumption). Lower means lower by more than :data:`NO_WORSE_RTOL` of the
    step's own value, the rule of :func:`worse_steps`: a rival equal to within the exact
    trim's noise (~1e-9) leaves the step the mode's own."""
    rate = rate if rate is not None else (lambda t: t.power)
    best, table, take = power.copy(), None, np.zeros(power.size, dtype=bool)
    margin = NO_WORSE_RTOL * np.abs(power)
    who = np.full(power.size, "", dtype=object)
    for r in rivals:
        t, usable = getattr(r, which), getattr(r, f"usable_{which}")
        lower = usable & (rate(t) < best - margin)
        if np.any(lower):
            table = t if table is None else export.take_rows(table, t, lower)
            best = np.where(lower, rate(t), best)
            take |= lower
            who[lower] = r.schedule
    return take, table, who


def _start_from_rivals(multi: ModeOutcome, rivals) -> tuple[np.ndarray, np.ndarray]:
    """A multi NLP start taking, at each step where a baseline's solution is a feasible
    multi step needing less power, that rpm with the pitch and inflow re-trimmed there
    (numpy BEM); the first solve's point elsewhere. Returns the packed start and the (N,)
    mask of the steps started from a baseline."""
    sol, problem = multi.relaxed, multi.problem
    take, rows, _ = _lowest_rival(problem.table_rate(multi.table_relaxed), rivals, "relaxed",
                               problem.table_rate)
    rpm, pitch, phi = sol.rpm.copy(), sol.pitch.copy(), sol.phi.copy()
    steps = np.flatnonzero(take)
    if steps.size:
        p, f, _, ok, _ = problem.trim(steps, rows.rpm[steps])
        steps, p, f = steps[ok], p[ok], f[ok]
        rpm[steps], pitch[steps], phi[steps] = rows.rpm[steps], p, f
    return problem.nlp.pack(rpm, pitch, phi), np.isin(np.arange(rpm.size), steps)


def _polish_solution(built: Built, sol: NLPSolution, source: list[str], sides=None, *,
                     pinned=None, branch: BranchResult | None = None,
                     reuse: Polished | None = None, known: Polished | None = None,
                     bands=()) -> Polished:
    """The exact-BEM tables of ``sol`` before and after the rpm polish; the rows whose rpm it
    moves get ``+polish`` on their ``source``. The polish keeps every rpm variable on its side
    of every band of ``bands``, except that with a ``branch`` result the other side of each band the
    enumeration decided is polished too and taken where its exact energy is lower
    (:func:`~propsched.schedule.polish.side_check`; ``sides`` then follow); ``pinned``
    variables stay at the NLP's rpm; it is skipped with rate limits
    (:data:`COUPLED_NO_POLISH`). ``reuse``: an earlier stage of the problem whose polished
    variables are kept where the NLP left them where they were (:func:`~propsched.schedule.
    polish.polish`), and whose table rows are kept where the polish asks for the same rpm and
    pitch guess (:func:`~propsched.schedule.export.evaluate`'s ``known_rows``). ``known``:
    the stage's result for the same solution ``sol`` without bands, every variable free of
    them (no relaxed rpm inside a band); its tables are returned again where the polish ends
    at the same rpm and pitch (the exact BEM would only repeat them; a side moved across a
    band moves the rpm)."""
    problem = built.problem
    t_nlp = known.table_nlp if known is not None else export.evaluate(problem, sol, sides,
                                                                      source=source)
    if built.inputs.limits.coupled:
        return Polished(t_nlp, t_nlp, exact_polish.skipped(sol, COUPLED_NO_POLISH), sides,
                        sol.pitch)
    lo, hi = exact_polish.allowed_segments(problem, sol.rpm_var, bands)
    if pinned is not None and len(pinned):
        lo[pinned] = hi[pinned] = sol.rpm_var[pinned]
    pol = exact_polish.polish(problem, sol, lo, hi,
                              reuse=reuse.polish if reuse is not None else None)
    if branch is not None and bands:
        pol = exact_polish.side_check(problem, sol, pol, bands, branch.band_of_var)
        if np.any(pol.side_changed):
            sides = list(sides)
            for k in np.flatnonzero(pol.side_changed):
                b = bands[pol.side_band[k]]
                sides[k] = "below" if pol.rpm_var[k] <= b.rpm_min + 1e-3 else "above"
    if not pol.applied:
        return Polished(t_nlp, t_nlp, pol, sides, sol.pitch)
    if (known is not None and np.array_equal(pol.rpm, known.polish.rpm)
            and np.array_equal(pol.pitch, known.polish.pitch)):
        return Polished(t_nlp, known.table, pol, sides, pol.pitch)
    moved = pol.rpm != sol.rpm
    earlier = (() if reuse is None or reuse.pitch0 is None
               else ((reuse.table.rpm, reuse.pitch0, reuse.table),))
    return Polished(t_nlp, export.evaluate(
        problem, sol, sides, rpm=pol.rpm, pitch0=pol.pitch, at_nlp=t_nlp,
        source=[s + POLISH if moved[i] else s for i, s in enumerate(source)],
        known_rows=earlier), pol, sides, pol.pitch)


def _infeasible(mode: str, exc: UserError) -> dict:
    """What summary.json and the printout say of a baseline that cannot fly the mission:
    the steps and rpm variables (levels) that fail, the reason with the binding limit, and
    the fix."""
    text = " ".join(str(exc).split())
    steps = getattr(exc, "steps", [])
    variables = getattr(exc, "variables", [])
    fix = ("raise the binding limit named above (e.g. tip_mach_max when a level's rpm is "
           "capped by its fastest step), or give the capping steps another phase (level) in "
           "the mission CSV" if steps else "see the reason; the multi-rpm schedule is "
           "unaffected")
    return {"feasible": False, "steps": steps, "variables": variables, "reason": text,
            "fix": fix}
