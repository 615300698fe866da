"""The whole mission as ONE nonlinear program, solved by Ipopt through CasADi.

Formulation (simultaneous BEM; paper section 6, Eqs. 21-24)::

    minimise    sum_i P_i dt_i / E_ref  +  rho_el sum_i (s+_i + s-_i)               (Eq. 21)
    over        u_i = rpm_i / 1000   (one per step),
                pitch_i              (collective offset added to the twist, per step),
                alpha_is             (angle of attack of every step i and section s;
                                      inflow angle phi_is = twist_s + pitch_i - alpha_is),
                s+_i, s-_i >= 0      (elastic thrust slacks)
    subject to  R(phi_is; rpm, pitch, V_i, ...) = 0         Ning's BEM residual, per section
                T_i / T_req,i - 1 - s+_i + s-_i = 0          thrust = required
                alpha_min,s <= alpha_is <= alpha_max,s   trusted polar range (bounds)
                rpm_min <= rpm <= min(rpm_max, rpm at helical tip Mach M_max)   (bounds)
                pitch_min <= pitch_i <= pitch_max
                |rpm_{i+1} - rpm_i| <= max_rpm_step, |pitch_{i+1} - pitch_i| <= max_pitch_step
                (optional coupling rows)
                u_j - u_i = 0  for consecutive steps i < j of the same rpm level ("three")

The per-section unknowns are the angles of attack, not the inflow angles: the trusted polar
range is then a bound on each unknown instead of one inequality row per step and section
(measured, 2 000 steps: 126 000 -> 64 000 constraints, the relaxation 5.3-5.7 -> 3.9-4.1 s CPU,
the same optimum to 1e-11; 10 000 steps both + paper bands 74.7 -> 54.7 s, 1.37 -> 1.04 GB).
A hard bound cannot be crossed during Ipopt's feasibility restoration, so from a poor start
(e.g. the trim start of a step whose thrust is out of reach) a solve may end
``Infeasible_Problem_Detected``; the next trim start then solves it, unless
:func:`propsched.schedule.problem._diagnose` finds that no rpm and pitch gives the step any
state inside the trusted range (a true infeasibility, reported as such).

The rpm *variables* the no-go enumeration branches on (one per step in "multi", one per level
in "three") are the per-step ``u`` of each variable's first step, which carries the variable's
bounds; a level's other steps are tied to it by the chain of equalities above (each step to the
previous step of its level). A shared level variable would instead enter every residual,
thrust row and Hessian entry of its steps: one dense column (and row) of the KKT matrix per
level, which made the 3-speed factorisation superlinear in the number of steps (issue 16);
the chain keeps the arrow-shaped per-step structure of "multi" with two entries per tie row.

``P_i`` and ``T_i`` are the sums over sections of the element loads of
:func:`propsched.bem.equations.section_loads`, and ``R`` is
:func:`propsched.bem.equations.inflow_residual` — the same functions the numpy analysis solves,
called here with CasADi symbols (smooth abs/max switched on by ``LossModel(smoothing=...)``).
The helical tip-Mach limit ``sqrt(V^2 + (Omega R)^2) / a <= M_max`` depends on the rpm only, so
it is imposed exactly as an upper bound on each rpm variable.

The slacks make every solve feasible: a step whose thrust cannot be reached within the limits
ends with ``s-_i > 0`` and is reported (its thrust is then the largest reachable, because the
penalty ``rho_el`` far exceeds the energy value of thrust). Without such steps the slacks vanish
to solver tolerance and the thrust equality holds.

Derivatives: the per-section expressions are built ONCE as tiny CasADi SX functions of
``z = (Omega, pitch, alpha)`` (value, 3x3 Jacobian, 3x3 weighted Hessian, exact AD), mapped over
all steps x sections; the mission-level gradient, constraint Jacobian and Lagrangian Hessian are
assembled from them with fixed sparsity (arrow-shaped: each step couples its rpm and pitch with
its own sections only) and handed to Ipopt as CasADi callbacks
(:mod:`propsched.schedule.callbacks`). The variables and constraints are declared once, as the
table of named blocks of :meth:`MissionNLP._blocks`; :class:`propsched.schedule.layout.Layout`
generates from it the index blocks, sparsity patterns, values, bounds and the index ->
(block, step) lookup that names a violated constraint or a wrong derivative. The smooth section
polars enter as a local quadratic model about the current alpha
(:mod:`propsched.schedule.casadi_polars`); the section functions are in
:mod:`propsched.schedule.sections`.
Powertrain objective (``--objective fuel|electric``, :class:`PowertrainObjective`): the
objective becomes ``sum_i F(Omega_i, P_i; h_i, V_i) dt_i / F_ref`` with ``F`` the battery power
or fuel flow of :mod:`propsched.powertrain` (one CasADi function with exact derivatives). So
that the per-step structure stays arrow-shaped, ``P_i`` is a variable of its own (block
``shaft_power``, scaled) tied to the section powers by the linear-in-outputs row
``shaft_power_def``: ``sum_s dP_is / P_scale - p_i = 0``; ``F`` then adds only a 2x2 Hessian
block (rpm, shaft power) per step. The source's power limit is the bound of ``p_i``, its
torque limit the linear row ``motor_torque``: ``P_i - Q_max Omega_i <= 0`` (both at the
propeller shaft, through the gearbox). Without a powertrain none of these blocks exist and
the NLP is the one above, unchanged.
The problem structure (sizes, level mapping, coupling rows) is built once; the mission data,
bounds and starting point are set per solve, so branch re-solves cost no rebuild.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from propsched.bem.equations import LossModel
from propsched.config import RunConfig
from propsched.config import current as current_config
from propsched.errors import InternalError
from propsched.reynolds import element_reynolds, locate
from propsched.schedule.callbacks import CallbackErrors, ctrl_c_recorded, make_callbacks
from propsched.schedule.casadi_polars import MODEL_FIELDS, TRUSTED_FIELDS, SmoothPolars
from propsched.schedule.derivative_check import check_derivatives
from propsched.schedule.layout import (
    OMEGA_PER_U,
    POWER,
    RESIDUAL,
    RPM_SCALE,
    THRUST,
    Block,
    Layout,
    Linear,
    SectionInput,
    SectionOutput,
    index_dtype,
    indices,
)
from propsched.schedule.sections import (
    CHUNK,
    SMOOTHING,
    STALL_FIELDS,
    STALL_SLOPE_FIELDS,
    BufferedMap,
    SectionData,
    compiled_section_functions,
    set_mach_columns,
)

ELASTIC_PENALTY = 10.0  # rho_el, per unit relative thrust shortfall (objective is O(1))
SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Ipopt options added for a re-solve started from a previous solution with its multipliers
#: (:meth:`MissionNLP.solve` given ``lam_g0``: the no-go enumeration's rounds and final solve,
#: the nearest-edge rule): Ipopt's warm start (Ipopt options reference, "Warm Start") takes
#: the given point and multipliers, pushed only 1e-9 off their bounds, and starts the barrier
#: at mu 1e-9 instead of 0.1, so that it does not first walk away from an optimum that only a
#: few bounds (the new band edges) move. Measured on the reference mission: those solves
#: 11/9/11/5 -> 8/8/8/2 iterations (multi), 6/6/6/5 -> 4/5/1/2 (three), the same optima to
#: Ipopt's tolerance.
WARM_START_OPTIONS = {
    "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-9,
    "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_bound_frac": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9, "ipopt.warm_start_slack_bound_frac": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
}


@dataclass
class MissionData:
    """Per-solve numbers of the NLP (SI): flight condition per step, step weights."""

    velocity: np.ndarray  # (N,) [m/s]
    rho: np.ndarray  # (N,) [kg/m^3]
    thrust: np.ndarray  # (N,) required [N]
    dt: np.ndarray  # (N,) [s]
    e_ref: float  # energy scale [J]
    speed_of_sound: np.ndarray | None = None  # (N,) [m/s], needed by Mach-corrected polars
    nu: np.ndarray | None = None  # (N,) [m^2/s], needed by Reynolds-dependent polars


@dataclass
class PowertrainObjective:
    """The powertrain objective of a mission NLP (module docstring): ``powertrain``
    (:class:`propsched.powertrain.Powertrain`), its per-step flight conditions ``cond`` (N, k),
    the scale ``power_scale`` [W] of the shaft-power variable and the limits at the propeller
    shaft (None: none). ``shaft`` makes the consumption the shaft power itself (the limits
    apply, the objective is today's)."""

    powertrain: object
    cond: np.ndarray
    power_scale: float
    max_power_W: float | None = None
    max_torque_Nm: float | None = None
    shaft: bool = False

    def derivatives(self, n_steps: int):
        """The CasADi function of :func:`propsched.powertrain.symbolic.consumption_derivatives`
        (or, with ``shaft``, None: F = P)."""
        if self.shaft:
            return None
        from propsched.powertrain.symbolic import consumption_derivatives

        return consumption_derivatives(self.powertrain, n_steps)


@dataclass
class NLPSolution:
    """One Ipopt solve: status, iterate and the per-step quantities of the smooth model (SI)."""

    status: str
    success: bool
    iterations: int
    wall_s: float
    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    objective: float
    rpm_var: np.ndarray  # (n_u,)
    rpm: np.ndarray  # (N,)
    pitch: np.ndarray  # (N,) [rad]
    phi: np.ndarray  # (N, S) [rad]
    thrust: np.ndarray  # (N,) [N], smooth model
    power: np.ndarray  # (N,) [W], smooth model
    shortfall: np.ndarray  # (N,) relative thrust shortfall s- (0 when feasible)
    excess: np.ndarray  # (N,) relative thrust excess s+
    energy_var: np.ndarray  # (n_u,) energy of the steps of each rpm variable [J]
    stats: dict = field(default_factory=dict)
    diagnosis: str = ""  # failed solve: where the final iterate is worst (block and step)
    #: with a powertrain objective, ``energy_var`` is the objective's quantity (battery J or
    #: fuel kg per rpm variable) and this the shaft energy [J]; None otherwise
    shaft_energy_var: np.ndarray | None = None

    @property
    def energy(self) -> float:
        return float(np.sum(self.energy_var))

    @property
    def shaft_energy(self) -> float:
        """Shaft energy [J] (= :attr:`energy` without a powertrain objective)."""
        return self.energy if self.shaft_energy_var is None else float(
            np.sum(self.shaft_energy_var))

    def infeasible_steps(self, tol: float = 1e-4) -> np.ndarray:
        """Indices of steps whose thrust could not be met (relative slack > tol)."""
        return np.flatnonzero((self.shortfall > tol) | (self.excess > tol))


@dataclass
class Point:
    """One evaluation point: the variables per block and the section values (cached)."""

    x: np.ndarray
    var: dict  # block name -> values
    vals: np.ndarray  # (3, M) section outputs R, dT, dP
    jac: np.ndarray  # (9, M) section Jacobians (column-major d out / d z)
    consumption: np.ndarray | None = None  # (6, N) powertrain F and derivatives, on demand


class MissionNLP:
    """The mission NLP of one propeller and one problem structure.

    ``var_of_step[i]`` is the rpm variable of step i (``arange(N)`` for "multi", the level index
    for "three"), ``var_names`` their names for messages. ``couple_rpm`` / ``couple_pitch`` add
    the consecutive-step coupling rows. ``config`` (default: the active
    :class:`~propsched.config.RunConfig`) says whether the section functions are compiled
    (``jit``, ``c_compiler``, ``cache_home``) and whether every solve first checks the
    derivatives (``check_derivatives``).
    """

    def __init__(self, rotor_geometry: dict, smooth: SmoothPolars, var_of_step,
                 couple_rpm: bool = False, couple_pitch: bool = False,
                 loss: LossModel = LossModel(), ipopt_options: dict | None = None,
                 var_names=None, step_numbers=None,
                 objective: PowertrainObjective | None = None,
                 config: RunConfig | None = None):
        import casadi as ca

        self.config = cfg = config if config is not None else current_config()

        self.objective = objective
        self.geom = rotor_geometry
        self.smooth = smooth
        var_of_step = np.asarray(var_of_step)
        N = self.n_steps = var_of_step.size
        S = self.n_sections = smooth.n_sections
        M = self.n_inst = N * S
        # step and instance indices in the smallest dtype holding them (layout.index_dtype)
        idx = self.index_dtype = index_dtype(M + 1)
        self.var_of_step = var_of_step.astype(idx)
        self.n_u = int(self.var_of_step.max()) + 1
        self.loss = loss
        self.var_names = list(var_names) if var_names is not None else None
        self.step_of_inst = np.repeat(indices(N, bound=M + 1), S)
        self.sec_of_inst = np.tile(indices(S, bound=M + 1), N)
        pairs = indices(N - 1, bound=M + 1)
        self.rpm_pairs = pairs[self.var_of_step[1:] != self.var_of_step[:-1]] if couple_rpm \
            else pairs[:0]
        # every rpm variable's first step carries its bounds; the others follow by the tie chain
        order = np.argsort(self.var_of_step, kind="stable").astype(idx)
        first = np.r_[True, self.var_of_step[order][1:] != self.var_of_step[order][:-1]]
        self.step_of_var = order[first]
        self.tie_next, self.tie_prev = order[1:][~first[1:]], order[:-1][~first[1:]]
        self.pitch_pairs = pairs if couple_pitch else pairs[:0]
        variables, constraints = self._blocks()
        pairs = (() if objective is None else
                 (("rpm", "rpm"), ("rpm", "shaft_power"), ("shaft_power", "shaft_power")))
        self.layout = Layout(variables, constraints, N, M, step_numbers, objective_pairs=pairs)
        self._consumption = None if objective is None else objective.derivatives(N)
        self.nx, self.ng = self.layout.nx, self.layout.ng
        self.jac_sp, self.hess_sp = self.layout.jac_sp, self.layout.hess_sp
        # ---- CasADi pieces: per-section functions mapped over all instances, in place
        self.compressible = smooth.section_mach is not None
        self.reynolds = smooth.reynolds_dependent
        (val_jac, hes), self.backend = compiled_section_functions(
            loss.tip, loss.hub, SMOOTHING, self.compressible, self.reynolds,
            smooth.compressibility, jit=cfg.jit, compiler=cfg.c_compiler,
            cache_home=cfg.cache_home)
        self._z = np.zeros((M, 3))
        self._data = SectionData(M)  # the named section inputs q of every instance
        self._q = self._data.array
        self._w = np.zeros((M, 3))
        self._val_jac = BufferedMap(val_jac, M, [self._z, self._q], 12)
        self._hes = BufferedMap(hes, M, [self._z, self._q, self._w], 6)
        self._cache_key = None
        self._cache: Point | None = None
        self.data: MissionData | None = None
        self._errors = CallbackErrors()
        self._callbacks = make_callbacks(self, self._errors)
        opts = {
            "grad_f": self._callbacks["grad_f"], "jac_g": self._callbacks["jac_g"],
            "hess_lag": self._callbacks["hess_lag"],
            "calc_lam_p": False, "calc_lam_x": False, "calc_f": False, "calc_g": False,
            "no_nlp_grad": True, "print_time": False, "error_on_fail": False,
            "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-9,
            "ipopt.acceptable_tol": 1e-6, "ipopt.max_iter": 400,
            "ipopt.mu_strategy": "adaptive", "ipopt.linear_solver": "mumps",
            # keep the rpm bounds exact (tip Mach, band edges): no internal bound relaxation
            "ipopt.bound_relax_factor": 0.0,
        }
        for k, v in (ipopt_options or {}).items():
            opts[k if "." in k else f"ipopt.{k}"] = v
        self._opts = opts
        self.solver = ca.nlpsol("mission", "ipopt", self._callbacks["nlp"], opts)
        self._solver_is_warm = False  # self.solver has WARM_START_OPTIONS (_solver)

    # ------------------------------------------------------------------ the block table
    def _blocks(self) -> tuple[list[Block], list[Block]]:
        """The variables and constraints of the NLP (module docstring), in ``x``/``g`` order."""
        N, M = self.n_steps, self.n_inst
        st, sec = self.step_of_inst, self.sec_of_inst
        vos = self.var_of_step
        idx = self.index_dtype
        steps, inst = np.arange(N, dtype=idx), np.arange(M, dtype=idx)
        pr, pp = self.rpm_pairs, self.pitch_pairs
        rep, nxt, prv = self.step_of_var, self.tie_next, self.tie_prev
        names = self.var_names

        def rpm_label(k):
            v = vos[k]
            if rep.size == N:  # one variable per step
                return f"step {k + 1}"
            name = names[v] if names else f"rpm variable {v}"
            return f"step {k + 1}, " + (name if rep[v] == k else f"tied to {name}")

        def pair_label(pairs):
            return lambda k: f"steps {pairs[k] + 1}-{pairs[k] + 2}"

        def tie_label(k):
            return f"steps {prv[k] + 1}-{nxt[k] + 1}" + (f", {names[vos[nxt[k]]]}"
                                                         if names else "")

        def rpm_bounds(rpm_lb, rpm_ub, **_):
            # the variable's bounds on its first step; the tied steps only loosely bounded
            lo = 0.5 * np.asarray(rpm_lb, float)[vos] / RPM_SCALE
            hi = 2.0 * np.asarray(rpm_ub, float)[vos] / RPM_SCALE
            lo[rep], hi[rep] = np.asarray(rpm_lb) / RPM_SCALE, np.asarray(rpm_ub) / RPM_SCALE
            return lo, hi

        def rate_bounds(step):
            return lambda limits, **_: (-step(limits), step(limits))

        def zero(**_):
            return 0.0, 0.0

        variables = [
            Block("rpm", steps, label=rpm_label, bounds=rpm_bounds,
                  section_input=SectionInput(0, OMEGA_PER_U, st)),
            Block("pitch", steps, bounds=lambda pitch_bounds, **_: pitch_bounds,
                  section_input=SectionInput(1, 1.0, st)),
            Block("alpha", st, section=sec, bounds=self._alpha_bounds,
                  section_input=SectionInput(2, 1.0, inst)),  # Re polars: trusted position
            Block("thrust_excess", steps, bounds=lambda **_: (0.0, np.inf)),
            Block("thrust_shortfall", steps, bounds=lambda **_: (0.0, np.inf)),
        ]
        constraints = [
            Block("bem_residual", st, section=sec, bounds=zero,
                  value=lambda pt: pt.vals[RESIDUAL],
                  section_output=SectionOutput(RESIDUAL, inst)),
            Block("thrust", steps, bounds=zero,
                  value=lambda pt: (pt.vals[THRUST].reshape(N, -1).sum(axis=1)
                                    / self.data.thrust - 1.0 - pt.var["thrust_excess"]
                                    + pt.var["thrust_shortfall"]),
                  section_output=SectionOutput(THRUST, st, lambda: self.data.thrust[st]),
                  linear=(Linear("thrust_excess", steps, steps, -1.0),
                          Linear("thrust_shortfall", steps, steps, 1.0))),
            Block("rpm_level_tie", nxt, label=tie_label, bounds=zero,
                  value=lambda pt: pt.var["rpm"][nxt] - pt.var["rpm"][prv],
                  linear=(Linear("rpm", np.arange(nxt.size, dtype=idx), nxt, 1.0),
                          Linear("rpm", np.arange(nxt.size, dtype=idx), prv, -1.0))),
            Block("rpm_rate", pr + 1, label=pair_label(pr),
                  bounds=rate_bounds(lambda lim: lim.max_rpm_step / RPM_SCALE),
                  value=lambda pt: pt.var["rpm"][pr + 1] - pt.var["rpm"][pr],
                  linear=(Linear("rpm", np.arange(pr.size, dtype=idx), pr + 1, 1.0),
                          Linear("rpm", np.arange(pr.size, dtype=idx), pr, -1.0))),
            Block("pitch_rate", pp + 1, label=pair_label(pp),
                  bounds=rate_bounds(lambda lim: lim.max_pitch_step_rad),
                  value=lambda pt: pt.var["pitch"][pp + 1] - pt.var["pitch"][pp],
                  linear=(Linear("pitch", np.arange(pp.size, dtype=idx), pp + 1, 1.0),
                          Linear("pitch", np.arange(pp.size, dtype=idx), pp, -1.0))),
        ]
        if self.objective is not None:
            self._powertrain_blocks(variables, constraints)
        return variables, constraints

    def _powertrain_blocks(self, variables, constraints) -> None:
        """The shaft-power variable, its defining row and the torque-limit row of a
        powertrain objective (module docstring)."""
        N, M = self.n_steps, self.n_inst
        ob = self.objective
        idx = self.index_dtype
        steps = np.arange(N, dtype=idx)
        st = self.step_of_inst
        scale = ob.power_scale
        divisor = np.full(M, scale)
        p_max = np.inf if ob.max_power_W is None else ob.max_power_W / scale
        variables.append(Block("shaft_power", steps,
                               bounds=lambda **_: (-np.inf, p_max)))
        constraints.append(Block(
            "shaft_power_def", steps, bounds=lambda **_: (0.0, 0.0),
            value=lambda pt: (pt.vals[POWER].reshape(N, -1).sum(axis=1) / scale
                              - pt.var["shaft_power"]),
            section_output=SectionOutput(POWER, st, lambda: divisor),
            linear=(Linear("shaft_power", steps, steps, -1.0),)))
        if ob.max_torque_Nm is not None:
            c = ob.max_torque_Nm * OMEGA_PER_U / scale
            constraints.append(Block(
                "motor_torque", steps, bounds=lambda **_: (-np.inf, 0.0),
                value=lambda pt: pt.var["shaft_power"] - c * pt.var["rpm"],
                linear=(Linear("shaft_power", steps, steps, 1.0),
                        Linear("rpm", steps, steps, -c))))

    def _alpha_bounds(self, **_):
        """Bounds of the per-section unknowns: the section's trusted alpha range, or (for
        Reynolds-dependent polars, whose trusted range moves with the element Re and so with
        the rpm unknown) [0, 1], the unknown being the position in the range at the element's
        Re (:meth:`alpha_of`)."""
        sm, sec = self.smooth, self.sec_of_inst
        if self.reynolds:
            return np.zeros(sec.size), np.ones(sec.size)
        return sm.alpha_trusted_min[sec], sm.alpha_trusted_max[sec]

    def _instance_re(self, omega) -> np.ndarray:
        """Element Reynolds numbers (N, S) at the per-step rotational speeds ``omega`` (N,)."""
        g = self.geom
        return element_reynolds(g["chord"][None, :], self.data.velocity[:, None],
                                np.asarray(omega, float)[:, None], g["r"][None, :],
                                self.data.nu[:, None])

    def alpha_of(self, position, omega) -> np.ndarray:
        """Angles of attack (N, S) of the trusted-range positions ``position`` (N, S) at the
        per-step rotational speeds ``omega`` (Reynolds-dependent polars)."""
        lo, _, hi, _ = self.smooth.trusted_model(self._instance_re(omega))
        return lo + np.asarray(position).reshape(lo.shape) * (hi - lo)

    def position_of(self, alpha, omega) -> np.ndarray:
        """The inverse of :meth:`alpha_of`."""
        lo, _, hi, _ = self.smooth.trusted_model(self._instance_re(omega))
        return (np.asarray(alpha).reshape(lo.shape) - lo) / np.maximum(hi - lo, 1e-9)

    # ------------------------------------------------------------------ data and evaluation
    def set_data(self, data: MissionData) -> None:
        """Set the flight conditions of the steps (no rebuild)."""
        N = self.n_steps
        if data.velocity.shape != (N,):
            raise ValueError(f"mission data for {data.velocity.shape} steps, NLP built for {N}")
        self.data = data
        g = self.geom
        st, sec = self.step_of_inst, self.sec_of_inst
        q = self._data
        q["velocity"] = data.velocity[st]
        q["rho"] = data.rho[st]
        for name in ("r", "chord", "twist", "dr"):
            q[name] = g[name][sec]
        for name in ("blades", "r_tip", "r_hub"):
            q[name] = g[name]
        if self.compressible:
            set_mach_columns(q, data.speed_of_sound, self.smooth.section_mach, st, sec,
                             None if self.reynolds else self.smooth.stall_data())
        if self.reynolds:
            if data.nu is None:
                raise ValueError("a Reynolds-dependent NLP needs MissionData.nu")
            q["nu"] = data.nu[st]
        self._cache_key = None
        self._w_p = (data.dt / data.e_ref)  # objective weight of P_i (or of F_i)

    def unpack(self, x):
        """``(u per step, pitch, phi (N, S), s+, s-)`` of ``x`` (``phi = twist + pitch -
        alpha``)."""
        self._check_layout("unpacked")
        v = self.layout.unpack(x)
        alpha = v["alpha"].reshape(self.n_steps, self.n_sections)
        if self.reynolds:
            alpha = self.alpha_of(alpha, v["rpm"] * OMEGA_PER_U)
        return (v["rpm"], v["pitch"], self.geom["twist"][None, :] + v["pitch"][:, None] - alpha,
                v["thrust_excess"], v["thrust_shortfall"])

    def pack(self, rpm_var, pitch, phi, sp=None, sm=None) -> np.ndarray:
        """``x`` from the rpm variables (n_u,) [rpm], per-step pitch, phi and slacks."""
        self._check_layout("packed")
        u = np.asarray(rpm_var, dtype=float)[self.var_of_step] / RPM_SCALE
        alpha = self.alpha(pitch, phi)
        if self.reynolds:
            alpha = self.position_of(alpha, u * OMEGA_PER_U)
        return self.layout.pack({
            "rpm": u,
            "pitch": pitch,
            "alpha": alpha.ravel(),
            "thrust_excess": 0.0 if sp is None else sp,
            "thrust_shortfall": 0.0 if sm is None else sm})

    def alpha(self, pitch, phi):
        return self.geom["twist"][None, :] + np.asarray(pitch)[:, None] - phi

    def _point(self, x) -> Point:
        """Section values (and inputs) at ``x``, cached for repeated calls at the same point."""
        if self.released:
            raise InternalError(self._released_message("evaluated"))
        x = np.asarray(x, dtype=float).ravel()
        key = x.tobytes()
        if key == self._cache_key:
            return self._cache
        var = self.layout.unpack(x)
        for slot, z in enumerate(self.layout.z(var)):
            self._z[:, slot] = z
        S = self.n_sections
        alpha = var["alpha"].reshape(self.n_steps, S)
        rows = max(1, CHUNK // S)  # the spline's temporaries (~240 B per instance) in chunks
        q = self._data
        re = pos = None
        if self.reynolds:
            re = element_reynolds(q["chord"], q["velocity"], self._z[:, 0], q["r"], q["nu"])
            re = re.reshape(self.n_steps, S)
            pos = locate(self.smooth.log_re, re)  # once for every use of re below
            trusted = self.smooth.trusted_model(re, pos)
            q.set_group(TRUSTED_FIELDS, np.stack(trusted))
            lo, hi = trusted[0], trusted[2]
            alpha = lo + alpha * (hi - lo)
            if self.compressible:
                model = self.smooth.stall_model(re, pos)
                q.set_group(STALL_FIELDS, np.stack(model[0::2]))
                q.set_group(STALL_SLOPE_FIELDS, np.stack(model[1::2]))
        for a in range(0, self.n_steps, rows):
            part = (None, None) if re is None else (re[a:a + rows], pos[a:a + rows])
            q.set_group(MODEL_FIELDS, self.smooth.model_inputs(alpha[a:a + rows], *part),
                        slice(a * S, (a + rows) * S))
        self._cache_key = key
        out = self._val_jac().T  # (12, M): values, then Jacobians (section_functions)
        self._cache = Point(x=x, var=var, vals=out[:3].copy(), jac=out[3:].copy())
        return self._cache

    def _consumption_values(self, pt: Point) -> np.ndarray:
        """Powertrain ``(F, F_omega, F_P, F_omega_omega, F_omega_P, F_PP)`` (6, N) at ``pt``
        (consumption per second; shaft objective: F = P)."""
        if pt.consumption is None:
            omega = pt.var["rpm"] * OMEGA_PER_U
            power = pt.var["shaft_power"] * self.objective.power_scale
            if self._consumption is None:
                zero = np.zeros_like(power)
                pt.consumption = np.vstack([power, zero, np.ones_like(power), zero, zero, zero])
            else:
                from propsched.powertrain.symbolic import evaluate_derivatives

                pt.consumption = evaluate_derivatives(self._consumption, omega, power,
                                                      self.objective.cond)
        return pt.consumption

    def eval_f(self, x) -> float:
        pt = self._point(x)
        if self.objective is not None:
            value = self._consumption_values(pt)[0] @ self._w_p
        else:
            power = pt.vals[POWER].reshape(self.n_steps, self.n_sections).sum(axis=1)
            value = power @ self._w_p
        return float(value + ELASTIC_PENALTY * (pt.var["thrust_excess"].sum()
                                                + pt.var["thrust_shortfall"].sum()))

    def eval_g(self, x) -> np.ndarray:
        return self.layout.g_values(self._point(x))

    def eval_grad_f(self, x) -> np.ndarray:
        pt = self._point(x)
        if self.objective is not None:
            d = self._consumption_values(pt)
            grad = np.zeros(self.nx)
            grad[self.layout.x["rpm"]] = self._w_p * d[1] * OMEGA_PER_U
            grad[self.layout.x["shaft_power"]] = self._w_p * d[2] * self.objective.power_scale
        else:
            grad = self.layout.section_gradient(pt.jac, self._w_p[self.step_of_inst])
        grad[self.layout.x["thrust_excess"]] = ELASTIC_PENALTY
        grad[self.layout.x["thrust_shortfall"]] = ELASTIC_PENALTY
        return grad

    def eval_jac_g(self, x) -> np.ndarray:
        """Nonzeros of the constraint Jacobian in the order of ``self.jac_sp``."""
        return self.layout.jac_values(self._point(x).jac)

    def eval_hess(self, x, lam_f: float, lam_g) -> np.ndarray:
        """Nonzeros of the upper triangle of the Lagrangian Hessian (order of ``hess_sp``)."""
        self._point(x)  # the in-place inputs hold x
        lam_g = np.asarray(lam_g, dtype=float).ravel()
        if self.objective is None:
            weights = self.layout.output_weights(lam_g, lam_f * self._w_p[self.step_of_inst])
            extra = ()
        else:  # the section power enters through the shaft_power_def row only
            weights = self.layout.output_weights(lam_g, 0.0)
            d = self._consumption_values(self._point(x))
            w, s = lam_f * self._w_p, self.objective.power_scale
            extra = (w * d[3] * OMEGA_PER_U ** 2, w * d[4] * OMEGA_PER_U * s, w * d[5] * s * s)
        for k, w in enumerate(weights):
            self._w[:, k] = w
        return self.layout.hess_values(self._hes().T, extra)

    # ------------------------------------------------------------------ checks
    def jacobian(self, x) -> np.ndarray:
        """Dense constraint Jacobian at ``x`` (tests, debug checks)."""
        import casadi as ca

        return np.asarray(ca.DM(self.jac_sp, ca.DM(self.eval_jac_g(x))))

    def describe_failure(self, x, lbx, ubx, lbg, ubg) -> str:
        """Where the iterate ``x`` of a failed solve is worst: a non-finite section value or
        the constraint (or bound) farthest outside its limits, named by block and step."""
        pt = self._point(x)
        bad = np.flatnonzero(~np.all(np.isfinite(pt.vals), axis=0))
        if bad.size:
            entry = self.layout.describe_g(self.layout.g["bem_residual"][bad[0]])
            return (f"non-finite BEM values at {entry.label} ({bad.size} of "
                    f"{self.n_inst} sections)")
        worst = self.layout.worst_violation(self.eval_g(x), lbg, ubg)
        xv = np.maximum(np.maximum(lbx - x, x - ubx), 0.0)
        if worst is None and not np.any(xv > 0):
            return "final iterate within every bound and constraint"
        if worst is None or (np.any(xv > 0) and xv.max() > worst[1]):
            k = int(np.argmax(xv))
            return f"variable {self.layout.describe_x(k)} outside its bounds by {xv[k]:.3g}"
        return f"largest constraint violation {worst[0]}: {worst[1]:.3g}"

    # ------------------------------------------------------------------ release
    @property
    def released(self) -> bool:
        return self.solver is None

    def release(self) -> None:
        """Free what only solves need: the Ipopt solver (its KKT structures and MUMPS
        factors, ~64 KB per step), the callbacks, the section maps and their per-instance
        buffers, the cached point and the layout's derivative patterns. ``pack``, ``unpack``,
        the bounds and the layout's lookup keep working; a later solve or evaluation raises
        an :class:`InternalError` (build a new NLP instead)."""
        self.solver = self._callbacks = self._opts = None
        self._val_jac = self._hes = None
        self._z = self._q = self._data = self._w = None
        self._cache = self._cache_key = None
        self.layout.release_derivatives()
        self.jac_sp = self.hess_sp = None

    def __getstate__(self) -> dict:
        """A released NLP pickles without its layout (its blocks' bound and value rules are
        closures): what a mode's outcome sent from another process needs
        (:func:`propsched.schedule.run.solve_mission` with both modes at once) is its
        numbers, not ``pack``/``unpack``, which then raise an :class:`InternalError`."""
        if not self.released:
            raise TypeError("a MissionNLP pickles only once released (MissionNLP.release)")
        return {**self.__dict__, "layout": None, "_consumption": None}

    def _check_layout(self, what: str) -> None:
        if self.layout is None:
            raise InternalError(f"the mission NLP ({self.n_steps} steps) came from another "
                                f"process without its layout and cannot be {what}")

    def _released_message(self, what: str) -> str:
        return (f"the mission NLP ({self.n_steps} steps, {self.n_u} rpm variables) was released "
                f"(MissionNLP.release) and cannot be {what}; build a new one to solve again")

    # ------------------------------------------------------------------ solve
    def constraint_bounds(self, limits) -> tuple[np.ndarray, np.ndarray]:
        """``(lbg, ubg)``: equalities and coupling limits (the trusted alpha ranges are the
        bounds of the ``alpha`` unknowns, :meth:`variable_bounds`)."""
        return self.layout.g_bounds(limits=limits)

    def variable_bounds(self, rpm_lb, rpm_ub, pitch_bounds) -> tuple[np.ndarray, np.ndarray]:
        """``(lbx, ubx)`` for rpm-variable bounds ``rpm_lb``, ``rpm_ub`` (n_u,) [rpm] and the
        collective-offset bounds ``pitch_bounds`` [rad]."""
        return self.layout.x_bounds(rpm_lb=rpm_lb, rpm_ub=rpm_ub, pitch_bounds=pitch_bounds)

    def _solver(self, warm: bool):
        """The Ipopt solver with the options, and (``warm``) :data:`WARM_START_OPTIONS` on
        top. CasADi fixes a solver's options when it is created, so a change of kind builds
        the other solver (a few ms: the callbacks and patterns are shared) in place of this
        one: one solver at a time, as each keeps its KKT structures and MUMPS factors between
        solves (measured, 1 030 steps: two solvers held at once raised the peak RSS
        361 -> 397 MB)."""
        if warm != self._solver_is_warm:
            import casadi as ca

            self.solver = None  # freed before the other is built
            self.solver = ca.nlpsol("mission_warm" if warm else "mission", "ipopt",
                                    self._callbacks["nlp"],
                                    {**self._opts, **WARM_START_OPTIONS} if warm else self._opts)
            self._solver_is_warm = warm
        return self.solver

    def solve(self, x0, lbx, ubx, lbg, ubg, lam_g0=None, lam_x0=None) -> NLPSolution:
        """One Ipopt solve from ``x0``; given multipliers ``lam_g0`` (and ``lam_x0``), a warm
        start (:data:`WARM_START_OPTIONS`).

        An exception inside a callback is re-raised after the solve
        (:class:`propsched.errors.InternalError`, or ``KeyboardInterrupt`` as itself); with
        the configuration's ``check_derivatives`` (``PROPSCHED_CHECK_DERIVATIVES=1`` on the
        command line) the derivatives at ``x0`` are first checked against finite differences
        and an :class:`InternalError` names the wrong entries."""
        if self.released:
            raise InternalError(self._released_message("solved"))
        x0 = np.asarray(x0, dtype=float)
        if self.objective is not None:  # the shaft-power variables consistent with x0
            x0 = x0.copy()
            x0[self.layout.x["shaft_power"]] = 0.0
            pt = self._point(x0)
            x0[self.layout.x["shaft_power"]] = (pt.vals[POWER].reshape(
                self.n_steps, self.n_sections).sum(axis=1) / self.objective.power_scale)
        x0 = np.clip(x0, lbx, ubx)
        if self.config.check_derivatives:
            bad = check_derivatives(self, x0)
            if bad:
                raise InternalError(f"{len(bad)} wrong derivative entries, e.g. "
                                    + "; ".join(str(b) for b in bad[:3]))
        args = {"x0": x0, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        if lam_g0 is not None:
            args["lam_g0"] = lam_g0
        if lam_x0 is not None:
            args["lam_x0"] = lam_x0
        solver = self._solver(lam_g0 is not None)
        t0 = time.perf_counter()
        self._errors.clear()
        with ctrl_c_recorded() as interrupted:
            try:
                sol = solver(**args)
            except RuntimeError as exc:
                self._errors.reraise()
                raise InternalError(f"CasADi failed in the mission NLP: "
                                    f"{str(exc).splitlines()[0][:200]}") from exc
        self._errors.reraise()
        if interrupted():  # CasADi swallowed the Ctrl-C (see ctrl_c_recorded)
            raise KeyboardInterrupt
        wall = time.perf_counter() - t0
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(sol["x"]).ravel()
        out = self.solution(x, np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel(),
                            status, int(stats.get("iter_count", 0)), wall, stats)
        if not out.success:
            out.diagnosis = self.describe_failure(x, lbx, ubx, lbg, ubg)
        return out

    def solution(self, x, lam_g, lam_x, status, iterations, wall, stats=None) -> NLPSolution:
        N, S = self.n_steps, self.n_sections
        u, pitch, phi, sp, sm = self.unpack(x)
        pt = self._point(x)
        finite = bool(np.all(np.isfinite(pt.vals)))
        thrust = pt.vals[THRUST].reshape(N, S).sum(axis=1)
        power = pt.vals[POWER].reshape(N, S).sum(axis=1)
        e_step = power * self.data.dt
        shaft_var = None
        if self.objective is not None and finite:
            shaft_var = np.bincount(self.var_of_step, weights=e_step, minlength=self.n_u)
            e_step = self._consumption_values(pt)[0] * self.data.dt
        success = status in SUCCESS and finite
        return NLPSolution(
            status=status, success=success, iterations=iterations, wall_s=wall, x=x.copy(),
            lam_g=lam_g, lam_x=lam_x, objective=self.eval_f(x) if finite else math.inf,
            rpm_var=u[self.step_of_var] * RPM_SCALE,
            rpm=u[self.step_of_var][self.var_of_step] * RPM_SCALE, pitch=pitch.copy(),
            phi=phi.copy(), thrust=thrust, power=power, shortfall=sm.copy(), excess=sp.copy(),
            energy_var=np.bincount(self.var_of_step, weights=e_step, minlength=self.n_u),
            stats={k: v for k, v in (stats or {}).items()
                   if isinstance(v, (int, float, str, bool))},
            shaft_energy_var=shaft_var,
        )


# ====================================================================== problem set-up
@lru_cache(maxsize=1)
def load_ipopt() -> None:
    """Load CasADi's Ipopt plugin now (a few ms) and let threadpoolctl see the OpenBLAS it
    brings (``libcasadi-tp-openblas``, 2 threads here, a name threadpoolctl does not know):
    before a fork (:func:`propsched.schedule.run.solve_mission` with both modes at once),
    so that :class:`propsched.runtime.Forked` runs MUMPS on one BLAS thread in each process
    as it does numpy's, instead of two spinning OpenBLAS threads per process on two cores.
    The plugin is loaded by building a one-variable solver: ``ca.load_nlpsol("ipopt")``
    prints a CasADi warning ("Solver ipopt is already in use") when an earlier solver of the
    process (an API user's, or one built before this call) loaded it already."""
    import casadi as ca
    from threadpoolctl import OpenBLASController, register

    x = ca.MX.sym("x")
    ca.nlpsol("load_ipopt", "ipopt", {"x": x, "f": x * x})

    class CasadiOpenBLAS(OpenBLASController):
        filename_prefixes = ("libcasadi-tp-openblas",)

    register(CasadiOpenBLAS)


def twist75(prop) -> float:
    """Twist [rad] at r/R = 0.75 (linear in the section table): beta_75 = twist75 + offset."""
    return prop.twist75_rad


def rotor_geometry(prop) -> dict:
    """Section arrays of a :class:`propsched.geometry.Propeller` for the NLP (SI)."""
    sec = prop.sections()
    return {"r": np.asarray(sec.r_m, float), "chord": np.asarray(sec.chord_m, float),
            "twist": np.asarray(sec.twist_rad, float), "dr": np.asarray(sec.dr_m, float),
            "blades": float(prop.blades), "r_tip": float(prop.radius_m),
            "r_hub": float(prop.hub_radius_m)}


