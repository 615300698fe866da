"""One scheduling mode of one mission: the NLP, its bounds, warm starts from the numpy BEM trim,
and Ipopt failure handling (retry from another start).

The rpm *variables* of a mode are what the no-go enumeration branches on: one per step in
``multi``, one per rpm level in ``three`` (:data:`propsched.schedule.mission.LEVELS`).
"""

from __future__ import annotations

import math

import numpy as np

from propsched import runtime
from propsched.atmosphere import isa
from propsched.bem import OK, Operating, Rotor, analyze, tip_mach_rpm, trim_pitch
from propsched.errors import UserError
from propsched.schedule.casadi_polars import SmoothPolars
from propsched.schedule.limits import LIMIT_PARAMETERS, Limits
from propsched.schedule.mission import Mission
from propsched.schedule.nlp import (
    MissionData,
    MissionNLP,
    NLPSolution,
    PowertrainObjective,
    rotor_geometry,
    twist75,
)

INFEASIBLE = "Infeasible_Problem_Detected"
#: Inflow angles of a start are clipped to the propeller region [rad] (a failed trim's may not
#: be); the NLP's own unknowns are the angles of attack, bounded by the trusted polar range.
PHI_BOUNDS = (1e-3, 0.5 * math.pi - 1e-3)
#: Starting rpm of each attempt as a fraction of the rpm variable's range (lb + f (ub - lb)).
START_FRACTIONS = (0.75, 0.45, 0.95)
#: The objectives of ``--objective``: shaft energy (the paper's), fuel mass or battery energy.
OBJECTIVES = ("shaft", "fuel", "electric")
#: The NLP keeps the powertrain's power and torque limits this much (relative) inside the true
#: ones, so that the exact BEM (within 0.2 % of the smooth NLP model's power) respects them.
POWERTRAIN_LIMIT_MARGIN = 0.005


class ModeProblem:
    """The NLP of one mode ("multi" or "three") for one mission, propeller and limits."""

    def __init__(self, mode: str, mission: Mission, prop, limits: Limits, *,
                 rotor: Rotor | None = None, smooth: SmoothPolars | None = None,
                 ipopt_options: dict | None = None, powertrain=None,
                 objective: str = "shaft"):
        if mode not in ("multi", "three"):
            raise ValueError(f"mode must be 'multi' or 'three', got {mode!r}")
        check_objective(objective, powertrain)
        self.powertrain = powertrain
        self.objective = objective
        self.mode = mode
        self.mission = mission
        self.prop = prop
        self.limits = limits
        self.rotor = rotor if rotor is not None else Rotor.from_propellers([prop])
        self.smooth = smooth if smooth is not None else SmoothPolars(prop.polar_table())
        N = mission.n_steps
        if mode == "multi":
            self.var_of_step = np.arange(N)
            self.var_names = [f"step {k}" for k in mission.step]
        else:
            self.var_of_step, levels = mission.level_index()
            self.var_names = [f"level {lev}" for lev in levels]
        self.n_var = int(self.var_of_step.max()) + 1
        self.twist75 = twist75(prop)
        self.pitch_bounds = limits.pitch_offset_bounds(self.twist75)
        atm = isa(mission.altitude_m)
        self.rho = np.asarray(atm.density_kgpm3, float)
        self.speed_of_sound = np.asarray(atm.speed_of_sound_mps, float)
        self.tip_rpm = tip_mach_rpm(prop.radius_m, mission.velocity_mps, self.speed_of_sound,
                                    limits.tip_mach_max)
        # rpm-variable bounds from the limits and the tip Mach of every step using the variable
        ub = np.full(self.n_var, float(limits.rpm_max))  # float: integer limits would truncate
        np.minimum.at(ub, self.var_of_step, self.tip_rpm)
        self.rpm_lb0 = np.full(self.n_var, float(limits.rpm_min))
        if powertrain is not None:  # the motor's or engine's speed range, at the propeller
            lo, hi = powertrain.propeller_rpm_range()
            if hi is not None:
                ub = np.minimum(ub, hi)
            if lo is not None:
                self.rpm_lb0 = np.maximum(self.rpm_lb0, lo)
        self.rpm_ub0 = ub
        bad = np.flatnonzero(self.rpm_ub0 < self.rpm_lb0)
        if bad.size:
            k = bad[0]
            steps = mission.step[self.var_of_step == k]
            raise UserError(f"{self.var_names[k]} (steps {steps[0]}..{steps[-1]}): the helical "
                            f"tip Mach limit {limits.tip_mach_max:g} allows at most "
                            f"{self.rpm_ub0[k]:.0f} rpm, below rpm_min {limits.rpm_min:g}; "
                            "lower rpm_min or raise tip_mach_max",
                            parameters=("rpm_min", "tip_mach_max"))
        # the first start (every rpm variable at START_FRACTIONS[0] of its range, pitch and
        # inflow angles from the numpy trim there) and, from the power of that trim, the
        # energy scale of the objective
        rpm0 = self.rpm_lb0 + START_FRACTIONS[0] * (self.rpm_ub0 - self.rpm_lb0)
        pitch0, phi0, power, _, _ = self.trim(np.arange(N), rpm0[self.var_of_step])
        power = np.where(np.isfinite(power), power, np.nan)
        fill = np.nanmedian(power) if np.any(np.isfinite(power)) else 1e5
        power = np.where(np.isfinite(power), power, fill)
        e_ref = float(np.sum(power * mission.duration_s))
        pt_objective = None
        if powertrain is not None:
            pt_objective = self._powertrain_objective(e_ref)
            e_ref = float(np.sum(self._consumption(np.arange(N), rpm0[self.var_of_step], power)
                                 * mission.duration_s))
        self.nlp = MissionNLP(rotor_geometry(prop), self.smooth, self.var_of_step,
                              couple_rpm=limits.max_rpm_step is not None,
                              couple_pitch=limits.max_pitch_step_rad is not None,
                              ipopt_options=ipopt_options, var_names=self.var_names,
                              step_numbers=mission.step, objective=pt_objective)
        self.data = MissionData(velocity=mission.velocity_mps, rho=self.rho,
                                thrust=mission.thrust_N, dt=mission.duration_s, e_ref=e_ref,
                                speed_of_sound=self.speed_of_sound,
                                nu=np.asarray(atm.kinematic_viscosity_m2ps, float))
        self.nlp.set_data(self.data)
        self._first_start = self.nlp.pack(rpm0, pitch0, phi0)  # after set_data: Re polars
        self.lbg, self.ubg = self.nlp.constraint_bounds(limits)
        self.n_solves = 0
        self.solve_log: list[dict] = []

    # ------------------------------------------------------------------ powertrain
    def _powertrain_objective(self, e_ref: float) -> PowertrainObjective:
        """The NLP's powertrain objective: conditions per step, the shaft-power scale (the
        start's mean power) and the source's limits at the propeller shaft, kept
        :data:`POWERTRAIN_LIMIT_MARGIN` inside."""
        pt, m = self.powertrain, self.mission
        g, lim = pt.gearbox, pt.limits
        keep = 1.0 - POWERTRAIN_LIMIT_MARGIN
        return PowertrainObjective(
            powertrain=pt, cond=pt.conditions(m.altitude_m, m.velocity_mps),
            power_scale=e_ref / float(np.sum(m.duration_s)),
            max_power_W=None if lim.max_power_W is None else lim.max_power_W * g.efficiency
            * keep,
            max_torque_Nm=None if lim.max_torque_Nm is None else lim.max_torque_Nm * g.ratio
            * g.efficiency * keep,
            shaft=self.objective == "shaft")

    def _consumption(self, steps, rpm, power) -> np.ndarray:
        """What the objective integrates per second at ``steps`` (indices) flown at ``rpm``
        with propeller shaft power ``power`` [W]: the power itself, the battery power [W] or
        the fuel flow [kg/s]."""
        if self.powertrain is None or self.objective == "shaft":
            return power
        m = self.mission
        return self.powertrain.consumption_of_steps(rpm, power, m.altitude_m[steps],
                                                    m.velocity_mps[steps])

    def cost_rate(self, steps, rpm, power) -> np.ndarray:
        """:meth:`_consumption` where the step respects the powertrain's limits, inf where it
        does not (the exact-BEM polish and the comparisons with the baselines use it);
        without a powertrain, ``power`` itself."""
        if self.powertrain is None:
            return power
        rate = self._consumption(steps, rpm, power)
        return np.where(self.powertrain.violations(rpm, power), np.inf, rate)

    def table_rate(self, table) -> np.ndarray:
        """:meth:`cost_rate` of every step of a step table (rpm, power)."""
        if self.powertrain is None:
            return table.power
        return self.cost_rate(np.arange(self.mission.n_steps), table.rpm, table.power)

    def release_nlp(self) -> None:
        """Free the NLP's solver structures once this mode solves no more
        (:meth:`~propsched.schedule.nlp.MissionNLP.release`): the numpy trim, the starts and
        packing keep working, a later :meth:`solve` raises an InternalError."""
        self.nlp.release()

    # ------------------------------------------------------------------ numpy warm start
    def trim(self, steps, rpm):
        """Numpy BEM trim of ``steps`` at ``rpm`` (arrays): ``(pitch, phi, power, feasible,
        max_thrust)`` — the collective offset [rad], inflow angles (clipped to
        :data:`PHI_BOUNDS`), power [W] (inf where not feasible), whether the thrust is reached
        with a valid BEM state inside the trusted alpha range and the tip-Mach limit, and the
        largest reachable thrust [N]."""
        steps = np.asarray(steps, dtype=int)
        rpm = np.asarray(rpm, dtype=float)
        m = self.mission
        op = Operating.flight(m.velocity_mps[steps], rpm, m.altitude_m[steps])
        tr = trim_pitch(self.rotor, op, m.thrust_N[steps],
                        pitch_bounds=self.pitch_bounds, xtol=1e-6)
        res = tr.result
        feasible = (tr.reachable[0] & (res.status[0] == OK) & res.alpha_trusted[0].all(axis=-1)
                    & (rpm <= self.tip_rpm[steps] + 1e-6))
        phi = np.clip(res.phi[0], *PHI_BOUNDS)
        return tr.pitch[0], phi, np.where(feasible, res.power[0], np.inf), feasible, \
            tr.max_thrust[0]

    def start(self, rpm_lb=None, rpm_ub=None, choice: int = 0) -> np.ndarray:
        """A starting point inside the rpm bounds: every rpm variable at a fraction of its
        range (``START_FRACTIONS[choice]``; the first is high in the range, where the required
        thrust is reachable), pitch and inflow angles from the numpy BEM trim there."""
        lb = self.rpm_lb0 if rpm_lb is None else np.asarray(rpm_lb, dtype=float)
        ub = self.rpm_ub0 if rpm_ub is None else np.asarray(rpm_ub, dtype=float)
        if choice == 0 and np.array_equal(lb, self.rpm_lb0) and np.array_equal(ub, self.rpm_ub0):
            return self._first_start.copy()  # trimmed when the problem was built
        frac = START_FRACTIONS[min(choice, len(START_FRACTIONS) - 1)]
        rpm_var = lb + frac * (ub - lb)
        steps = np.arange(self.mission.n_steps)
        pitch, phi, _, _, _ = self.trim(steps, rpm_var[self.var_of_step])
        return self.nlp.pack(rpm_var, pitch, phi)

    def start_at(self, rpm_var) -> np.ndarray:
        """Start with the rpm variables at ``rpm_var`` (clipped to the limits), pitch and
        inflow angles from the numpy BEM trim there."""
        rpm_var = np.clip(np.asarray(rpm_var, dtype=float), self.rpm_lb0, self.rpm_ub0)
        steps = np.arange(self.mission.n_steps)
        pitch, phi, _, _, _ = self.trim(steps, rpm_var[self.var_of_step])
        return self.nlp.pack(rpm_var, pitch, phi)

    def diagnose(self, rpm_lb=None, rpm_ub=None) -> str | None:
        """Why the NLP is infeasible, if a step cannot meet the trusted-alpha limits."""
        lb = self.rpm_lb0 if rpm_lb is None else np.asarray(rpm_lb)
        ub = self.rpm_ub0 if rpm_ub is None else np.asarray(rpm_ub)
        return _diagnose(self, lb, ub)

    def restart_near(self, sol: NLPSolution, rpm_lb, rpm_ub) -> np.ndarray:
        """Start for a re-solve with new rpm bounds: the previous solution, with the rpm of
        every variable now outside its bounds moved onto the nearest bound and its steps
        re-trimmed there by the numpy BEM."""
        rpm_var = np.clip(sol.rpm_var, rpm_lb, rpm_ub)
        moved = np.flatnonzero(np.abs(rpm_var - sol.rpm_var) > 0.5)
        pitch, phi = sol.pitch.copy(), sol.phi.copy()
        steps = np.flatnonzero(np.isin(self.var_of_step, moved))
        if steps.size:
            p, f, _, ok, _ = self.trim(steps, rpm_var[self.var_of_step[steps]])
            pitch[steps] = np.where(ok, p, pitch[steps])
            phi[steps] = np.where(ok[:, None], f, phi[steps])
        return self.nlp.pack(rpm_var, pitch, phi, sol.excess, sol.shortfall)

    # ------------------------------------------------------------------ solve
    def solve(self, rpm_lb=None, rpm_ub=None, x0=None, warm: NLPSolution | None = None,
              label: str = "", must_succeed: bool = True,
              infeasible_ok: bool = False) -> NLPSolution:
        """Solve with the given rpm-variable bounds (intersected with the limits).

        The first attempt starts from ``x0``, else from ``warm`` (a previous solution, see
        :meth:`restart_near`, with its multipliers: Ipopt's warm start,
        :data:`~propsched.schedule.nlp.WARM_START_OPTIONS`), else from :meth:`start`. If
        Ipopt fails it is retried from the other trim starts (``START_FRACTIONS``); if every
        attempt fails, a :class:`UserError` reports Ipopt's status (or, with
        ``must_succeed=False``, the last attempt is returned).
        With ``infeasible_ok``, a locally infeasible problem (possible only through the rate
        limits: the thrust is elastic) is returned at once, status ``Infeasible_Problem_Detected``.
        """
        lb = self.rpm_lb0 if rpm_lb is None else np.maximum(rpm_lb, self.rpm_lb0)
        ub = self.rpm_ub0 if rpm_ub is None else np.minimum(rpm_ub, self.rpm_ub0)
        ub = np.maximum(ub, lb)
        lbx, ubx = self.nlp.variable_bounds(lb, ub, self.pitch_bounds)
        if x0 is not None:
            first = ("given", x0)
        elif warm is not None:
            first = ("previous solution", self.restart_near(warm, lb, ub))
        else:
            first = ("trim start 0", self.start(lb, ub, 0))
        attempts = [first] + [(f"trim start {c}", c) for c in range(len(START_FRACTIONS))
                              if first[0] != f"trim start {c}"]
        sol = None
        n_attempts = 0
        for how, start in attempts:
            if not isinstance(start, np.ndarray):
                start = self.start(lb, ub, start)
            # the heap's free pages back to the system, if the run configured it: the numpy
            # trims before a solve leave freed blocks resident, Ipopt's memory comes on top
            runtime.release_free_memory()
            # from a previous solution: its multipliers too (Ipopt's warm start)
            lam = ({"lam_g0": warm.lam_g, "lam_x0": warm.lam_x}
                   if how == "previous solution" else {})
            sol = self.nlp.solve(start, lbx, ubx, self.lbg, self.ubg, **lam)
            n_attempts += 1
            self.n_solves += 1
            self.solve_log.append({"label": label, "start": how, "status": sol.status,
                                   "iterations": sol.iterations,
                                   "wall_s": round(sol.wall_s, 4)})
            if sol.success or (infeasible_ok and sol.status == INFEASIBLE):
                break
            if sol.status == INFEASIBLE and n_attempts == 1:
                why = self.diagnose(lb, ub)
                if why:  # a limit makes some step impossible: no other start can help
                    raise UserError(why, parameters=LIMIT_PARAMETERS)
        sol.stats["attempts"] = n_attempts
        if infeasible_ok and sol.status == INFEASIBLE:
            return sol
        if must_succeed and not sol.success:
            where = f" ({label})" if label else ""
            raise UserError(f"Ipopt failed on the {self.mode} schedule{where}: status "
                            f"{sol.status} after {n_attempts} starts "
                            f"({', '.join(h for h, _ in attempts[:n_attempts])}), "
                            f"{sol.diagnosis}; try other rpm or blade-angle limits "
                            "(rpm_min/rpm_max, beta75_min_rad/beta75_max_rad)",
                            parameters=("rpm_min", "rpm_max", "beta75_min_rad", "beta75_max_rad"))
        return sol


def at_powertrain_limit(problem: ModeProblem, sol: NLPSolution, steps) -> list[int]:
    """The ``steps`` (indices) whose NLP solution sits on the powertrain's power or torque
    limit (within twice :data:`POWERTRAIN_LIMIT_MARGIN`)."""
    ob = problem.nlp.objective
    if ob is None:
        return []
    power = sol.power[steps]
    near = 1.0 - 2 * POWERTRAIN_LIMIT_MARGIN
    hit = np.zeros(len(steps), dtype=bool)
    if ob.max_power_W is not None:
        hit |= power >= near * ob.max_power_W
    if ob.max_torque_Nm is not None:
        hit |= power / (sol.rpm[steps] * math.pi / 30.0) >= near * ob.max_torque_Nm
    return [int(i) for i in np.asarray(steps)[hit]]


def check_objective(objective: str, powertrain) -> None:
    """UserError unless ``objective`` is one of :data:`OBJECTIVES` and fits the powertrain
    (fuel: a turboshaft; electric: a motor)."""
    if objective not in OBJECTIVES:
        raise UserError(f"objective {objective!r}: choose one of {', '.join(OBJECTIVES)}",
                        parameters=("objective",))
    if objective == "shaft":
        return
    if powertrain is None:
        raise UserError(f"objective {objective} needs powertrain FILE (a "
                        f"{'turboshaft' if objective == 'fuel' else 'motor'} TOML, "
                        "docs/guide/powertrain.md)", parameters=("objective", "powertrain"))
    if powertrain.kind != objective:
        name = powertrain.file or powertrain.name
        raise UserError(f"objective {objective}: the powertrain {name} is "
                        f"{powertrain.kind} (use objective {powertrain.kind})",
                        parameters=("objective",))


def _diagnose(problem: ModeProblem, rpm_lb, rpm_ub, n_grid: int = 12) -> str | None:
    """Steps for which no grid rpm within the bounds gives a valid numpy trim with every
    section inside its trusted alpha range; a one-line explanation, or None if none found."""
    m = problem.mission
    lim = problem.limits
    N = m.n_steps
    frac = np.linspace(0.0, 1.0, n_grid)
    lo, hi = rpm_lb[problem.var_of_step], rpm_ub[problem.var_of_step]
    rpm = (lo[:, None] + frac[None, :] * (hi - lo)[:, None]).ravel()
    steps = np.repeat(np.arange(N), n_grid)
    op = Operating.flight(m.velocity_mps[steps], rpm, m.altitude_m[steps])
    tr = trim_pitch(problem.rotor, op, m.thrust_N[steps], pitch_bounds=problem.pitch_bounds,
                    xtol=1e-5)
    res = tr.result
    sm = problem.smooth
    alpha = res.alpha[0]
    excess = np.maximum(alpha - sm.alpha_trusted_max, sm.alpha_trusted_min - alpha)  # (P, S)
    worst = excess.max(axis=1).reshape(N, n_grid)
    valid = (tr.reachable[0] & (res.status[0] == OK)).reshape(N, n_grid)
    bad = [i for i in range(N) if not np.any(valid[i] & (worst[i] <= 1e-9))]
    bad = [i for i in bad if not _some_trusted_state(problem, i, rpm_lb, rpm_ub, n_grid)]
    if not bad:
        return None
    parts = []
    for i in bad[:3]:
        cand = np.where(valid[i], worst[i], np.inf)
        g = int(np.argmin(cand))
        if not np.isfinite(cand[g]):
            parts.append(f"step {m.step[i]}: no valid trim within the limits")
            continue
        k = i * n_grid + g
        s = int(np.argmax(excess[k]))
        parts.append(f"step {m.step[i]}: least violation at {rpm[k]:.0f} rpm, section r/R "
                     f"{problem.prop.r_over_R[s]:.2f} at alpha {math.degrees(alpha[k, s]):.1f} "
                     f"deg, trusted {math.degrees(sm.alpha_trusted_min[s]):.1f}.."
                     f"{math.degrees(sm.alpha_trusted_max[s]):.1f} deg")
    more = f" (and {len(bad) - 3} more steps)" if len(bad) > 3 else ""
    return ("no rpm and pitch within the limits keeps every blade section inside its polar's "
            "trusted alpha range (blade angle at 75 % radius "
            f"{math.degrees(lim.beta75_min_rad):.1f}..{math.degrees(lim.beta75_max_rad):.1f} "
            "deg): " + "; ".join(parts) + more
            + "; widen beta75_min_rad/beta75_max_rad or use polars trusted over a wider range")


def _some_trusted_state(problem: ModeProblem, i: int, rpm_lb, rpm_ub, n_grid: int) -> bool:
    """Whether some grid rpm and pitch within the bounds gives step ``i`` a valid BEM state
    with every section inside its trusted alpha range, whatever its thrust: then the NLP is
    feasible for that step (the thrust is elastic) and an unreachable thrust, not the alpha
    range, is what the trims ran into."""
    m = problem.mission
    k = problem.var_of_step[i]
    rpm = np.repeat(np.linspace(rpm_lb[k], rpm_ub[k], n_grid), n_grid)
    pitch = np.tile(np.linspace(*problem.pitch_bounds, n_grid), n_grid)
    op = Operating.flight(np.full(rpm.size, m.velocity_mps[i]), rpm,
                          np.full(rpm.size, m.altitude_m[i]))
    res = analyze(problem.rotor, op, pitch[None, :])
    ok = (res.status[0] == OK) & res.alpha_trusted[0].all(axis=-1)
    return bool(np.any(ok))
