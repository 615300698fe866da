"""The multi-objective propeller design problem (Oliveira et al. 2025, Eq. 1), generalised to
an aircraft's :class:`~propsched.design.requirements.Requirements`, as a vectorised pymoo
:class:`~pymoo.core.problem.Problem`. The paper's problem is the default requirements file
(``src/propsched/data/requirements/paper.toml``).

Design variables (all integers, paper section 2; bounds and steps from the requirements):

====  =========================================  ===========================================
x1-4  polar of stations 1-4                       index into the station's candidate polars
                                                  (every database row with airfoils = "any":
                                                  the database row itself)
x5    diameter [mm]                               paper 1200 .. 2000
x6    blade count                                 paper 4 .. 13
x7    hub/diameter ratio in per mille             paper 150 .. 250 (0.150 .. 0.250)
x8    rpm of the MIL design point                 paper 1000 .. 3000 (top of climb)
====  =========================================  ===========================================

Stations sit at the hub, 1/3, 2/3 and the tip of the blade (paper Fig. 1); 31 cell-centred
blade elements blend the station polars linearly (:func:`propsched.geometry.blend_weights`),
and their design angle of attack is the stations' max-L/D angle blended the same way.

Powers are per propeller, SI inside (W, J). The design point's power is that of the
Adkins-Liebeck MIL design at the point and x8 rpm — the MIL design is exactly consistent
with the BEM, so this equals :func:`propsched.bem.analyze` at zero pitch offset. Every other
point's power is :func:`propsched.bem.min_power` for its thrust, over its rpm range limited
to the helical tip-Mach limit and over pitch (blade angle at 3/4 radius within the point's
range). The optional mission objective is the energy ``sum_i P_i dt_i`` of a mission
flown at minimum power per step (same search, all steps of all designs in one batch).
Objectives: the powers of the points with role objective/both, then the mission energy.

What steers the search with a mission (requirements ``[mission] search``, issue 21):
``"objective"``: all objectives and constraints. ``"points"`` (default): pymoo sees only
the point objectives and the constraints of the problem without the mission
(:attr:`DesignProblem.search_objectives`, :attr:`DesignProblem.search_constraints`), so a
run visits exactly the designs of the run without the mission (same seed). The mission
(energy, ``mission_<m>``, ``alpha_<m>``) is flown only for the designs that meet every
search constraint, like ``nogo`` (elsewhere the energy is nan and the two constraints 0);
the evaluation's feasibility includes it: a feasible design flies every step at a trusted
min-power trim, which the scheduler can fly too. The energy is kept where the thrusts
are reachable even if a trim leaves the trusted range (the scheduler may still fly a
trusted trim nearby): :func:`propsched.design.front.merged_front` uses it for the
point-objective pick.

Constraints, ``G <= 0`` (pymoo's constraint-dominance: feasible first, then by summed
violation), each normalised to be O(1) at a clear violation
(:meth:`DesignProblem.constraint_names`):

``cr_max``      ``max(c/R)/cr_max - 1``;  ``cr_min``: ``1 - min(c/R)/cr_min`` (all elements).
``alpha_1..4``  trusted-alpha constraint of station i, see :class:`AlphaRequirement`.
``re_1..4``     (Reynolds rule "nearest") Reynolds compatibility (paper 3.2): the station's
                polar Re must be the database Re geometrically closest to the station's
                actual Re (MIL design, :func:`propsched.design.mil.station_reynolds`). With
                the log-midpoints ``lo, hi`` to the neighbouring database Re values (0 and
                inf at the ends), ``g = max(ln(lo/Re), ln(Re/hi)) / ln(10)``.
``peak``        no spurious peaks or discontinuities in the chord (:func:`chord_peak`).
``mach_<D>``    helical tip Mach at the design point ``M/M_max - 1``.
``<point>``     each other point's thrust is reachable with tip Mach <= M_max (the paper's
                RPM_constraint): 0 if so, else the shortfall ``1 - T_max/T_req``.
``power_<p>``   (points with max_power_kW) ``P/P_max - 1``.
``mission_<m>`` (mission objective) the largest thrust shortfall over the mission's steps.
``alpha_<m>``   (mission search "points") the alpha constraint over the mission's steps
                (largest over the stations); ``alpha_1..4`` then cover the points only.
``stress``, ``flap_1p`` (requirements ``[structure]`` ``checks``, on by default) root stress
                margin >= 1 and no first-flap 1/rev crossing in the operating rpm range
                (:mod:`propsched.design.structural`).
``mil``         a MIL blade with the design thrust exists: ``Tc/Tc_max - 1`` (A&L's
                ``Tc <= I1^2/(4 I2)``), 0 when it does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np
from pymoo.core.problem import Problem
from pymoo.core.repair import Repair

from propsched.atmosphere import isa
from propsched.bem import LossModel, Rotor, min_power
from propsched.bem.cases import CasePolars
from propsched.compressibility import SectionMach
from propsched.config import current as current_config
from propsched.design.blade import (
    DesignPointPolars,
    SectionPolars,
    chord_peak,
    reynolds_cells,
    section_stall,
)
from propsched.design.mil import MILResult, design_mil, max_ld_alpha
from propsched.design.requirements import Requirements, load_requirements
from propsched.design.rewindow import flight_reynolds_bounds, reynolds_window, windowed_table
from propsched.errors import UserError
from propsched.geometry import N_SECTIONS, blend_weights, mix_levels, per_design
from propsched.polars import (
    ALPHA_GRID_RAD,
    PolarDatabase,
    PolarTable,
    ReynoldsWindowExceeded,
    load_database,
)
from propsched.reynolds import element_reynolds, log_levels

#: blade fractions of the 4 design stations: hub, 1/3, 2/3, tip (paper Fig. 1)
STATION_T = np.array([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0])
#: the paper's required alpha ranges [deg] per station (section 2; minima read as negative)
PAPER_ALPHA_MIN_DEG = (-20.0, -20.0, -15.0, -15.0)
PAPER_ALPHA_MAX_DEG = (40.0, 30.0, 20.0, 15.0)

#: The paper's BEM loss model (section 3.2: JavaProp "uses the tip loss factor derived from
#: Prandtl's theory"): tip loss only, requirements ``loss = "tip"`` (README "Design problem").
PAPER_LOSS = LossModel(tip=True, hub=False)
LOSS_MODELS = {"tip": PAPER_LOSS, "tip+hub": LossModel(tip=True, hub=True)}

#: MIL zeta iterations per batch: the fixed point converges in 10-30 iterations except right
#: at the thrust limit Tc -> I1^2/(4 I2), where it crawls; such designs count as having no
#: MIL blade (constraint ``mil``)
MIL_MAXITER = 60

#: most designs evaluated at once with Reynolds-dependent polars
#: (:meth:`DesignProblem.design_blocks`): ~5 MB each, ~10 MB at the peak of building them.
#: The BEM's trims cost a fixed part per iteration (numpy calls) plus a part per design:
#: blocks of 50 cost ~0.87x of blocks of 25 per design (docs/benchmarks/design.md)
DESIGN_BLOCK = 50
#: most designs of one Reynolds repair pass (:meth:`DesignProblem.snap_reynolds`): its MIL
#: designs evaluate the polars at the design angles only (~20 kB per design), and their
#: zeta loop costs a fixed part per iteration, so a whole offspring batch goes at once
REPAIR_BLOCK = 1000
#: the per-design arrays of a MIL result (all but the batch's iteration count and extras)
MIL_ROW_FIELDS = tuple(f.name for f in fields(MILResult) if f.name not in ("iterations",
                                                                             "extra"))
#: designs whose MIL result a problem keeps for the evaluation after the Reynolds repair
MIL_KEPT = 4096
#: airfoil combinations whose section stall data a problem keeps (DesignProblem.section_stall)
STALL_CACHE = 4096

#: objective value given to pymoo where an objective cannot be computed (the design is then
#: infeasible, so constraint-dominance never compares it by objectives) [W or J]
BIG_POWER = 1e8


class ReynoldsRepair(Repair):
    """Round the SBX/PM offspring to the variables' grids (integers and steps), then (Reynolds
    rule "nearest") snap each station's polar to the database polar of the same airfoil at
    the Reynolds number geometrically closest to the station's actual Reynolds number (paper
    section 3.2: "the algorithm seeks the base Reynolds number ... geometrically closest to
    the calculated Reynolds number for the section"), by up to ``n_iter`` MIL redesigns (the
    same fixed point as :func:`propsched.design.mil.design_propeller`). Stations whose
    airfoil lacks that Re keep their polar; the ``re_i`` constraints still check the result
    (a snap can change the chord and with it the Reynolds number). Applied by the study to
    every generated design before evaluation (pymoo ``repair``)."""

    def __init__(self, problem: DesignProblem, n_iter: int = 3):
        super().__init__()
        self.problem = problem
        self.n_iter = n_iter

    def _do(self, problem, X, **kwargs):
        X = self.problem.on_grid(X)
        if self.problem.req.reynolds != "nearest":
            return X
        return self.problem.snap_reynolds(X, self.n_iter)


def point_power(rotor, velocity, altitude, thrust, *, rpm_bounds, beta75_bounds,
                tip_mach_max: float, loss: LossModel = PAPER_LOSS, cost=None):
    """Minimum power of a rotor batch at points (velocity, altitude, thrust: scalars or
    arrays of P points): :func:`propsched.bem.min_power` with the pitch bounded so that the
    blade angle at 3/4 radius stays within ``beta75_bounds`` (pairs of scalars or arrays)."""
    bounds = (beta75_bounds[0] - rotor.twist75, beta75_bounds[1] - rotor.twist75)
    return min_power(rotor, velocity, altitude, thrust, rpm_bounds=rpm_bounds,
                     tip_mach_max=tip_mach_max, pitch_bounds=bounds, loss=loss, cost=cost)


@dataclass(frozen=True)
class AlphaRequirement:
    """How the paper's alpha-range constraint is read (README "Design problem").

    The paper requires each station's polar to hold data over fixed ranges (max 40/30/20/15,
    min -20/-20/-15/-15 deg), chosen "to provide airfoil codes with lift and drag data
    present" because its XFOIL polars stop where XFOIL fails. Our polars have data over the
    whole -60..60 deg grid (NeuralFoil inside the trusted range, Viterna-Corrigan outside),
    so data presence is automatic; what can go wrong is the BEM using *untrusted* data.

    ``mode="operating"`` (default): station i's constraint is the largest excursion, over the
    blade elements assigned to station i (largest blending weight) and over every point (the
    design point at the design alpha, the others and the mission steps at their trimmed
    pitch), of alpha beyond the element polar's trusted range, divided by ``scale_deg``
    (``<= 0`` when all alphas are trusted). ``mode="paper"``: the literal check on the
    trusted range, ``g = max(tmin - req_min, req_max - tmax)/scale_deg`` with the paper's
    required ranges capped at ``cap_deg`` (|alpha|) — with NeuralFoil's confidence the
    trusted range rarely passes +-25 deg, so uncapped (``cap_deg=None``) stations 1-2 can
    never be feasible.
    """

    mode: str = "operating"
    scale_deg: float = 5.0
    cap_deg: float | None = 25.0


@dataclass
class Evaluation:
    """Everything computed for a batch of N designs (SI units, angles in rad); K off-design
    points, in the requirements' order without the design point."""

    X: np.ndarray  # (N, 8) integer variables
    polar_index: np.ndarray  # (N, 4) database polar rows
    diameter: np.ndarray  # (N,) m
    blades: np.ndarray  # (N,)
    hub_ratio: np.ndarray  # (N,)
    rpm_design: np.ndarray  # (N,)
    p_design: np.ndarray  # (N,) W, nan where no MIL design
    point_power: np.ndarray  # (N, K) W, nan where infeasible
    point_rpm: np.ndarray  # (N, K) nan where infeasible
    point_pitch: np.ndarray  # (N, K) rad, collective pitch offset, nan where infeasible
    point_beta75: np.ndarray  # (N, K) rad
    mission_energy: np.ndarray  # (N, M) J, M = 0 or 1, nan where not flyable
    objectives: np.ndarray  # (N, n_obj) W / J, nan where not computable
    station_re: np.ndarray  # (N, 4) actual station Reynolds numbers
    G: np.ndarray  # (N, n_constraints)
    r_over_R: np.ndarray  # (N, S)
    chord: np.ndarray  # (N, S) m
    twist: np.ndarray  # (N, S) rad
    mil_ok: np.ndarray  # (N,) bool

    @property
    def F(self) -> np.ndarray:
        return np.where(np.isfinite(self.objectives), self.objectives, BIG_POWER)

    @property
    def feasible(self) -> np.ndarray:
        return np.all(self.G <= 0.0, axis=1)


class DesignProblem(Problem):
    """Eq. 1 of the paper for an aircraft's requirements (the paper's by default): 8 integer
    variables, one objective per point with role objective/both (plus the mission energy),
    the constraints of the module docstring; ``_evaluate`` runs the whole population as one
    batch (:meth:`evaluate_batch`)."""

    def __init__(self, requirements: Requirements | None = None,
                 database: PolarDatabase | None = None, *, n_sections: int = N_SECTIONS,
                 record: bool = False):
        req = requirements if requirements is not None else load_requirements(None)
        self.req = req
        self.db = database if database is not None else load_database()
        self.alpha_req = AlphaRequirement(req.alpha_mode, req.alpha_scale_deg,
                                          req.alpha_cap_deg)
        self.loss = LOSS_MODELS[req.loss]
        self.dp = req.design_point
        self.off = req.off_design
        self.n_sections = n_sections
        self.margin = None
        if req.structure is not None:
            from propsched.design.margin import NogoMargin  # beam model: only when asked

            self.margin = NogoMargin(req.structure)
        self.structural = None
        if req.blade.checks:
            from propsched.design.structural import StructuralChecks  # beam model

            self.structural = StructuralChecks(req)
        if req.mission is not None and not req.mission.loaded:
            raise ValueError("the mission's arrays are not loaded (with_mission_arrays)")
        db = self.db
        n_pol = db.n_polars
        self.candidates = [self._candidate_rows(k, a) for k, a in enumerate(req.airfoils)]
        self.candidate_pos = []
        for rows in self.candidates:
            pos = np.full(n_pol, -1, dtype=np.int64)
            pos[rows] = np.arange(rows.size)
            self.candidate_pos.append(pos)
        self.var_lo = np.array([0, 0, 0, 0, req.diameter_mm[0], req.blades[0],
                                req.hub_permille[0], int(self.dp.rpm_bounds[0])])
        self.var_step = np.array([1, 1, 1, 1, req.diameter_step_mm, 1, req.hub_step_permille,
                                  self.dp.rpm_step])
        hi = np.array([*(r.size - 1 for r in self.candidates), req.diameter_mm[1],
                       req.blades[1], req.hub_permille[1], int(self.dp.rpm_bounds[1])])
        xu = self.var_lo + (hi - self.var_lo) // self.var_step * self.var_step
        self.constraints = self.constraint_names()
        self.objective_names = req.objective_names
        #: the mission is flown for the pick only, not given to the search (module docstring)
        self.mission_for_pick = req.mission is not None and req.mission.search == "points"
        mission_columns = ((f"mission_{req.mission.name}", f"alpha_{req.mission.name}")
                           if self.mission_for_pick else ())
        #: the objective and constraint columns pymoo sees
        self.search_objectives = np.arange(len(self.objective_names)
                                           - int(self.mission_for_pick))
        self.search_constraints = np.array([k for k, c in enumerate(self.constraints)
                                            if c not in mission_columns], dtype=np.int64)
        super().__init__(n_var=8, n_obj=self.search_objectives.size,
                         n_ieq_constr=self.search_constraints.size, xl=self.var_lo.copy(),
                         xu=xu, vtype=int, elementwise=False)
        # constant blade layout in blade fraction t = (r/R - h)/(1 - h): the blending
        # weights do not depend on the hub ratio
        self.t = (np.arange(n_sections) + 0.5) / n_sections
        self.weights = blend_weights(STATION_T, self.t)  # (S, 4)
        self.used = self.weights > 1e-12
        self.owner = np.argmax(self.weights, axis=1)  # station each element is assigned to
        self.cl = db.cl
        self.cd = db.cd
        self.alpha_design = database_design_alpha(db)  # (n_polars,) rad
        self.re_lo, self.re_hi = reynolds_cells(db.re_values)
        self.re_sorted = np.sort(db.re_values)
        self.polar_re_cell = np.searchsorted(self.re_sorted, db.polar_re)
        # station Reynolds number = blade-element Re interpolated along the blade fraction
        self.station_interp = blend_weights(self.t, STATION_T)  # (4, S)
        # polar row of (airfoil, Re cell), -1 where the database lacks that Re
        self.row_of = np.full((len(db.airfoil_names), len(self.re_sorted)), -1, dtype=np.int64)
        self.row_of[db.polar_airfoil, self.polar_re_cell] = np.arange(n_pol)
        self.atm_design = isa(self.dp.altitude)
        self.record = record
        self.records: list[Evaluation] = []
        self._stall_cache: dict[bytes, np.ndarray] = {}  # section_stall per airfoil combination
        self._mil_kept: dict = {}  # run configuration -> design -> kept MIL result (mil_batch)

    def _candidate_rows(self, station: int, airfoils) -> np.ndarray:
        return candidate_rows(self.req, self.db, station, airfoils)

    def constraint_names(self) -> tuple[str, ...]:
        """The constraint columns, in G order (module docstring)."""
        req = self.req
        names = ["cr_max", "cr_min", *(f"alpha_{i}" for i in range(1, 5))]
        if req.reynolds == "nearest":
            names += [f"re_{i}" for i in range(1, 5)]
        names += ["peak", f"mach_{self.dp.name}"]
        for p in self.off:
            names.append(p.name)
            if p.max_power is not None:
                names.append(f"power_{p.name}")
        if self.dp.max_power is not None:
            names.append(f"power_{self.dp.name}")
        if req.mission is not None:
            names.append(f"mission_{req.mission.name}")
            if req.mission.search == "points":
                names.append(f"alpha_{req.mission.name}")
        if req.structure is not None:
            names.append("nogo")
        if req.blade.checks:
            names += ["stress", "flap_1p"]
        return (*names, "mil")

    # ------------------------------------------------------------------ decoding
    def on_grid(self, X) -> np.ndarray:
        """X rounded to the variables' integer grids (bounds and steps)."""
        X = np.asarray(np.rint(X), dtype=np.int64)
        X = np.clip(X, self.xl, self.xu)
        if np.any(self.var_step != 1):
            X = self.var_lo + np.rint((X - self.var_lo) / self.var_step).astype(
                np.int64) * self.var_step
            X = np.minimum(X, self.xu)
        return X

    def polar_rows(self, X) -> np.ndarray:
        """Database polar rows (N, 4) of the variables x1-x4."""
        X = np.asarray(X, dtype=np.int64)
        return np.stack([self.candidates[k][X[:, k]] for k in range(4)], axis=1)

    def variables_from_rows(self, rows) -> np.ndarray:
        """The variables x1-x4 (N, 4) of database polar rows (-1 where a row is not a
        candidate of its station)."""
        rows = np.asarray(rows, dtype=np.int64)
        return np.stack([self.candidate_pos[k][rows[:, k]] for k in range(4)], axis=1)

    def decode(self, X):
        X = np.asarray(np.rint(X), dtype=np.int64)
        return (self.polar_rows(X), X[:, 4] / 1000.0, X[:, 5].astype(float), X[:, 6] / 1000.0,
                X[:, 7].astype(float))

    def section_table(self, polar_index) -> SectionPolars | PolarTable:
        """Blended section polars of station polars (N, 4) under the run configuration's
        Reynolds mode: ``"flight"`` (default) the Reynolds-dependent table (N, S, L, n_alpha)
        of the stations' airfoils over the database's Re levels, each element evaluated at
        its own Re, built by the same mix as the propeller's
        (:func:`propsched.geometry.mix_levels`, :meth:`Propeller.polar_table`);
        ``"station"`` (the paper's) the (N, S, n_alpha) mix of the station rows themselves,
        each at its fixed database Re."""
        cfg = current_config()
        if cfg.reynolds == "flight":
            return self._level_table(polar_index, cfg.compressibility)
        w = self.weights
        cl = np.einsum("sk,nka->nsa", w, self.cl[polar_index])
        cd = np.einsum("sk,nka->nsa", w, self.cd[polar_index])
        tmin = self.db.alpha_trusted_min[polar_index]  # (N, 4)
        tmax = self.db.alpha_trusted_max[polar_index]
        used = self.used[None]
        sec_min = np.max(np.where(used, tmin[:, None, :], -np.inf), axis=2)
        sec_max = np.min(np.where(used, tmax[:, None, :], np.inf), axis=2)
        n, s = cl.shape[:2]
        grid_lo, grid_hi = -np.pi / 3.0, np.pi / 3.0  # the -60..60 deg grid
        mach = None
        model = current_config().compressibility
        if model != "off":
            af = self.db.polar_airfoil[polar_index]  # (N, 4)
            mach = SectionMach(per_design(self.db.airfoil_thickness[af], w),
                               per_design(self.db.airfoil_korn_kappa[af], w), np.zeros((n, s)))
        return SectionPolars(cl, cd, np.full((n, s), grid_lo), np.full((n, s), grid_hi),
                             sec_min, sec_max, mach, compressibility=model)

    def _level_table(self, polar_index, model: str) -> PolarTable:
        """The Reynolds-dependent section table of station polars (N, 4) (:meth:`section_table`)."""
        return self._build_level_table(self.db.polar_airfoil[polar_index], model)

    def _station_mach(self, af, model: str) -> SectionMach | None:
        """Blended t/c and Korn factor of the sections of station airfoils ``af`` (N, 4)."""
        if model == "off":
            return None
        return SectionMach(per_design(self.db.airfoil_thickness[af], self.weights),
                           per_design(self.db.airfoil_korn_kappa[af], self.weights),
                           np.zeros((af.shape[0], self.n_sections)))

    def design_point_table(self, polar_index, alpha, model: str,
                           mach: SectionMach | None = None) -> DesignPointPolars:
        """The Reynolds-dependent section polars of station polars (N, 4) at the design
        angles ``alpha`` (N, S) only (:class:`DesignPointPolars`: the table's values there);
        ``mach``: their :meth:`_station_mach` if already known."""
        lv = database_levels(self.db)
        af = self.db.polar_airfoil[polar_index]
        rows = lv.rows[af]  # (N, 4, L)
        if mach is None:
            mach = self._station_mach(af, model)
        return DesignPointPolars(self.weights, lv.cl, lv.cd,
                                 np.swapaxes(lv.trusted_min[rows], -1, -2),
                                 np.swapaxes(lv.trusted_max[rows], -1, -2), alpha,
                                 log_levels(lv.re), mach,
                                 model if model != "off" else "karman-tsien",
                                 stall=None if mach is None else self.section_stall(af),
                                 rows=rows)

    def section_stall(self, af) -> np.ndarray:
        """Stall data (4, N, S, L) of the Reynolds-dependent sections of station airfoils
        ``af`` (N, 4) (:func:`propsched.design.blade.section_stall`): they depend on the
        airfoils alone, which the Reynolds repair keeps, so each combination is computed once
        (at most :data:`STALL_CACHE` combinations are kept, ~8 kB each; a batch that would
        overfill the cache empties it and keeps its own combinations)."""
        lv = database_levels(self.db)
        if len(af) == 0:  # no design of the batch reaches this point: (4, 0, S, L)
            rows = lv.rows[af]
            return section_stall(self.weights, lv.cl[rows],
                                 np.swapaxes(lv.trusted_min[rows], -1, -2),
                                 np.swapaxes(lv.trusted_max[rows], -1, -2))
        keys = [row.tobytes() for row in np.ascontiguousarray(af, dtype=np.int64)]
        cache = self._stall_cache
        unique = list(dict.fromkeys(keys))
        new = [k for k in unique if k not in cache]
        if len(cache) + len(new) > STALL_CACHE:
            cache.clear()  # the batch's cached combinations go too: compute all of them
            new = unique
        if new:
            rows = lv.rows[np.array([np.frombuffer(k, dtype=np.int64) for k in new])]
            stall = section_stall(self.weights, lv.cl[rows],
                                  np.swapaxes(lv.trusted_min[rows], -1, -2),
                                  np.swapaxes(lv.trusted_max[rows], -1, -2))
            cache.update((k, stall[:, i]) for i, k in enumerate(new))
        return np.stack([cache[k] for k in keys], axis=1)

    def _build_level_table(self, af, model: str) -> PolarTable:
        lv = database_levels(self.db)
        rows = lv.rows[af]  # (N, 4, L)
        n = af.shape[0]
        mach = self._station_mach(af, model)
        grid = np.full((n, 4), ALPHA_GRID_RAD[0]), np.full((n, 4), ALPHA_GRID_RAD[-1])
        return mix_levels(self.weights, lv.cl[rows], lv.cd[rows], *grid,
                          np.swapaxes(lv.trusted_min[rows], -1, -2),
                          np.swapaxes(lv.trusted_max[rows], -1, -2), mach, lv.re, model,
                          stall=self.section_stall(af))

    # ------------------------------------------------------------------ evaluation
    def mil_batch(self, X, design_point_only: bool = False, keep: bool = False):
        """The MIL designs of a batch at the design point: ``(decoded, geometry, table, mil,
        mil_ok, station_re)`` (station_re (N, 4), nan where no MIL blade).
        ``design_point_only``: with Reynolds-dependent polars the table is the polars at the
        design angles only (:class:`DesignPointPolars`), which is all the MIL design
        evaluates (the Reynolds repair, and the evaluation, which builds the whole table for
        the designs with a MIL blade only). ``keep``: with Reynolds-dependent polars the
        designs' MIL results are kept for the next call without ``keep`` under the same run
        configuration, which takes them and returns ``table`` None (the Reynolds repair
        designs the designs the evaluation designs again; the evaluation reads ``table``
        only for its type): when every design of its batch was kept, all of them; otherwise
        the results a design of the whole batch gives: a design's MIL result depends on
        that design and its MIL inputs alone (:meth:`_mil_inputs`, products over the batch
        whose rounding may depend on the batch), so a kept result is taken where its inputs
        equal the batch's, and the other designs are designed with the batch's inputs."""
        cfg = current_config()
        if not (design_point_only and cfg.reynolds == "flight"):
            return self._mil_batch(X, design_point_only)
        keys = [row.tobytes() for row in np.asarray(np.rint(X), dtype=np.int64)]
        kept = self._mil_kept.setdefault(cfg, {})
        if keep:
            out = self._mil_batch(X, design_point_only)
            if sum(map(len, self._mil_kept.values())) + len(keys) > MIL_KEPT:
                self._mil_kept.clear()
                kept = self._mil_kept.setdefault(cfg, {})
            kept.update(zip(keys, _mil_rows(*out[3:], out[2].section_mach), strict=True))
            return out
        if not keys or not any(k in kept for k in keys):
            return self._mil_batch(X, design_point_only)
        layout = self._layout(X)
        if all(k in kept for k in keys):
            rows = [kept[k] for k in keys]
            for k in keys:
                kept.pop(k, None)
        else:  # as a design of the whole batch (a kept result where its inputs are the same;
            # the results stay kept, as they would for a design of the whole batch)
            inputs = self._mil_inputs(layout[0][0], cfg.compressibility)
            same = np.array([k in kept and _same_inputs(kept[k][0], inputs, i)
                             for i, k in enumerate(keys)])
            todo = np.flatnonzero(~same)
            alpha_d, mach = inputs
            part = self._mil_batch(X[todo], design_point_only, (alpha_d[todo], None if mach is
                                   None else _map_mach(mach, lambda a: a[todo])))
            new = iter(_mil_rows(*part[3:], part[2].section_mach))
            rows = [kept[k] if ok else next(new) for k, ok in zip(keys, same, strict=True)]
        mil = MILResult(**{f: np.stack([r[0][f] for r in rows]) for f in MIL_ROW_FIELDS},
                        iterations=max(r[0]["iterations"] for r in rows))
        return (*layout, None, mil, np.array([r[1] for r in rows]),
                np.stack([r[2] for r in rows]))

    def kept_mil(self, X) -> dict:
        """The MIL results kept (``mil_batch(keep=True)``) for designs X under the run
        configuration, by design (for :meth:`keep_mil` in another process)."""
        kept = self._mil_kept.get(current_config(), {})
        keys = (row.tobytes() for row in np.asarray(np.rint(X), dtype=np.int64))
        return {k: kept[k] for k in keys if k in kept}

    def keep_mil(self, rows: dict) -> None:
        """Keep MIL results of :meth:`kept_mil` for the next ``mil_batch`` (a design's MIL
        result depends on that design and the run configuration alone)."""
        if not rows:
            return
        if sum(map(len, self._mil_kept.values())) + len(rows) > MIL_KEPT:
            self._mil_kept.clear()
        self._mil_kept.setdefault(current_config(), {}).update(rows)

    def _layout(self, X):
        """Decoded variables ``(idx, D, B, h, rpm)`` and blade layout ``(R, r/R, r, dr)``."""
        idx, D, B, h, rpm = self.decode(X)
        S = self.n_sections
        R = 0.5 * D
        r_over_R = h[:, None] + (1.0 - h[:, None]) * self.t[None, :]
        r = R[:, None] * r_over_R
        dr = (R * (1.0 - h) / S)[:, None] * np.ones(S)
        return (idx, D, B, h, rpm), (R, r_over_R, r, dr)

    def _mil_inputs(self, idx, model: str):
        """``(alpha_d, mach)`` of a batch's Reynolds-dependent MIL design (station polars
        ``idx`` (N, 4)): the sections' design angles (N, S) and :meth:`_station_mach`, both
        both mixed per design (:func:`per_design`)."""
        return (per_design(self.alpha_design[idx], self.weights),
                self._station_mach(self.db.polar_airfoil[idx], model))

    def _mil_batch(self, X, design_point_only: bool, inputs=None):
        """:meth:`mil_batch` designing every design of ``X``; ``inputs``: the designs'
        :meth:`_mil_inputs` (design-point-only Reynolds-dependent design) if already
        known."""
        (idx, D, B, h, rpm), (R, r_over_R, r, dr) = self._layout(X)
        cfg = current_config()
        if design_point_only and cfg.reynolds == "flight":
            alpha_d, mach = (self._mil_inputs(idx, cfg.compressibility) if inputs is None
                             else inputs)
            table = self.design_point_table(idx, alpha_d, cfg.compressibility, mach)
        else:
            alpha_d = per_design(self.alpha_design[idx], self.weights)  # (N, S)
            table = self.section_table(idx)
        dp, atm = self.dp, self.atm_design
        omega = rpm * math.pi / 30.0
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            mil = design_mil(r, dr, R, h * R, B, dp.velocity, omega, atm.density_kgpm3,
                             atm.kinematic_viscosity_m2ps, atm.speed_of_sound_mps, dp.thrust,
                             table, alpha_d, loss=self.loss, maxiter=MIL_MAXITER)
        mil_ok = (mil.converged & np.all(np.isfinite(mil.chord), axis=1)
                  & np.all(mil.chord > 0, axis=1) & np.isfinite(mil.power) & (mil.power > 0))
        re_sec = np.where(mil_ok[:, None], mil.re, np.nan)
        st_re = per_design(re_sec, self.station_interp)  # (N, 4)
        return (idx, D, B, h, rpm), (R, r_over_R, r, dr), table, mil, mil_ok, st_re

    def _fly(self, rotor, velocity, altitude, thrust, rpm_bounds, beta75_bounds, cost=None):
        return point_power(rotor, velocity, altitude, thrust, rpm_bounds=rpm_bounds,
                           beta75_bounds=beta75_bounds, tip_mach_max=self.req.tip_mach,
                           loss=self.loss, cost=cost)

    def design_blocks(self, n: int, most: int = DESIGN_BLOCK) -> list[slice]:
        """Contiguous blocks of a batch of ``n`` designs evaluated one after the other: with
        Reynolds-dependent polars each design holds a (S x L x n_alpha) table of ~4 MB while
        it is evaluated, so batches are cut into blocks of at most :data:`DESIGN_BLOCK`
        designs (``most``; a design's evaluation depends on that design only, to the bit, so
        the results are those of one batch wherever it is cut)."""
        size = most if current_config().reynolds == "flight" else max(n, 1)
        starts = list(range(0, max(n, 1), size))
        return [slice(a, b) for a, b in zip(starts, [*starts[1:], n], strict=True)]

    def evaluate_batch(self, X) -> Evaluation:
        """Objectives, constraints and details of a batch of designs X (N, 8), evaluated in
        :meth:`design_blocks`."""
        X = np.asarray(X)
        blocks = self.design_blocks(len(X))
        if len(blocks) == 1:
            return self._evaluate_block(X)
        return join_evaluations([self._evaluate_block(X[b]) for b in blocks])

    def _evaluate_block(self, X) -> Evaluation:
        designed = self.mil_batch(X, design_point_only=True)
        try:
            return self._evaluate_designed(X, designed, windowed=True)
        except ReynoldsWindowExceeded:  # an element beyond its window (rewindow.py): again
            return self._evaluate_designed(X, designed, windowed=False)  # on every level

    def _evaluate_designed(self, X, designed, windowed: bool) -> Evaluation:
        """:meth:`_evaluate_block` after the MIL designs ``designed`` (:meth:`mil_batch`);
        ``windowed``: the designs with a MIL blade fly on tables packed over the Re levels
        they can reach (:mod:`propsched.design.rewindow`)."""
        (idx, D, B, h, rpm), (R, r_over_R, r, dr), table, mil, mil_ok, st_re = designed
        req, dp, atm = self.req, self.dp, self.atm_design
        n, S, K = idx.shape[0], self.n_sections, len(self.off)
        omega = rpm * math.pi / 30.0
        chord, twist = mil.chord, mil.twist
        G = np.zeros((n, len(self.constraints)))
        col = {name: k for k, name in enumerate(self.constraints)}
        G[:, col["mil"]] = np.where(mil_ok, 0.0, np.maximum(np.nan_to_num(
            mil.tc_ratio - 1.0, nan=1.0, posinf=1.0), 1e-3))
        cr_min, cr_max = req.c_over_R
        c_R = np.where(mil_ok[:, None], chord / R[:, None], 0.1)
        G[:, col["cr_max"]] = np.where(mil_ok, c_R.max(axis=1) / cr_max - 1.0, 0.0)
        G[:, col["cr_min"]] = np.where(mil_ok, 1.0 - c_R.min(axis=1) / cr_min, 0.0)
        G[:, col["peak"]] = np.where(mil_ok, chord_peak(c_R), 0.0)
        tip_speed = omega * R
        mach_dp = np.sqrt(dp.velocity**2 + tip_speed**2) / atm.speed_of_sound_mps
        G[:, col[f"mach_{dp.name}"]] = mach_dp / req.tip_mach - 1.0
        if req.reynolds == "nearest":
            cell = self.polar_re_cell[idx]
            lo, hi = self.re_lo[cell], self.re_hi[cell]
            with np.errstate(divide="ignore", invalid="ignore"):
                g_re = np.maximum(np.log(lo / st_re), np.log(st_re / hi)) / math.log(10.0)
            G[:, [col[f"re_{i}"] for i in range(1, 5)]] = np.where(mil_ok[:, None], g_re, 0.0)
        p_design = np.where(mil_ok, mil.power, np.nan)
        if dp.max_power is not None:
            G[:, col[f"power_{dp.name}"]] = np.where(mil_ok, p_design / dp.max_power - 1.0, 0.0)
        # off-design points and mission: only designs with a MIL blade
        pw, rpm_k, pitch_k, beta_k = (np.full((n, K), np.nan) for _ in range(4))
        energy = np.full((n, 1 if req.mission else 0), np.nan)
        # (alpha, element Re) (N, S) or (N, P, S) per point flown, nan where not flown
        alphas = [(mil.alpha, element_reynolds(chord, dp.velocity, omega[:, None], r,
                                               atm.kinematic_viscosity_m2ps))]
        ok_i = np.flatnonzero(mil_ok)
        rotor = None
        window = (self._reynolds_window(chord[ok_i], r[ok_i], R[ok_i], rpm[ok_i])
                  if windowed else None)
        pol_ok = self._flown_polars(table, idx, ok_i, window)  # the designs with a MIL blade
        if ok_i.size:
            rotor = Rotor.from_arrays(r[ok_i], dr[ok_i], chord[ok_i], twist[ok_i], B[ok_i],
                                      R[ok_i], (h * R)[ok_i], pol_ok)
        if K:
            g_pt = np.ones((n, K))
            alpha_pt = np.full((n, K, S), np.nan)
            re_pt = np.full((n, K, S), np.nan)
            if rotor is not None:
                mp = self._fly(rotor, np.array([p.velocity for p in self.off]),
                               np.array([p.altitude for p in self.off]),
                               np.array([p.thrust for p in self.off]),
                               (np.array([p.rpm_bounds[0] for p in self.off]),
                                np.array([p.rpm_bounds[1] for p in self.off]))
                               if K > 1 else self.off[0].rpm_bounds,
                               (np.array([p.beta75_bounds[0] for p in self.off]),
                                np.array([p.beta75_bounds[1] for p in self.off])))
                feas = mp.feasible
                pw[ok_i] = np.where(feas, mp.power, np.nan)
                rpm_k[ok_i] = np.where(feas, mp.rpm, np.nan)
                pitch_k[ok_i] = np.where(feas, mp.pitch, np.nan)
                beta_k[ok_i] = np.where(feas, rotor.twist75 + mp.pitch, np.nan)
                thrust = np.array([p.thrust for p in self.off])
                shortfall = 1.0 - mp.max_thrust / thrust
                g_pt[ok_i] = np.where(feas, 0.0, np.maximum(shortfall, 1e-3))
                alpha_pt[ok_i] = np.where(feas[..., None], mp.result.alpha, np.nan)
                re_pt[ok_i] = mp.result.re
            for k, p in enumerate(self.off):
                G[:, col[p.name]] = g_pt[:, k]
                alphas.append((alpha_pt[:, k], re_pt[:, k]))
                if p.max_power is not None:
                    G[:, col[f"power_{p.name}"]] = np.where(
                        np.isfinite(pw[:, k]), pw[:, k] / p.max_power - 1.0, 0.0)
        if req.mission is not None and not self.mission_for_pick:
            g_m, alpha_m = self._mission(rotor, ok_i, energy, n, S)
            G[:, col[f"mission_{req.mission.name}"]] = g_m
            alphas.append(alpha_m)
        G[:, [col[f"alpha_{i}"] for i in range(1, 5)]] = self._alpha_of(
            idx, pol_ok, alphas, ok_i)
        if self.margin is not None:
            G[:, col["nogo"]] = self._nogo(G, idx, D, B, h, r_over_R, chord, twist, col)
        if self.mission_for_pick:  # the designs the search calls feasible fly the mission
            k = np.flatnonzero(np.all(G <= 0.0, axis=1))  # mission columns still 0 here
            if k.size:
                sub = Rotor.from_arrays(r[k], dr[k], chord[k], twist[k], B[k], R[k],
                                        (h * R)[k], pol_ok.take(np.searchsorted(ok_i, k)))
                g_m, alpha_m = self._mission(sub, k, energy, n, S)
                flown = np.zeros(n, dtype=bool)
                flown[k] = True
                g_alpha = self._alpha_of(idx, pol_ok, [alpha_m], ok_i).max(axis=1)
                G[:, col[f"mission_{req.mission.name}"]] = np.where(flown, g_m, 0.0)
                G[:, col[f"alpha_{req.mission.name}"]] = np.where(flown, g_alpha, 0.0)
        if self.structural is not None:
            self._structural(G, idx, D, B, h, rpm, r_over_R, chord, twist, col)
        by_label = {dp.label: p_design, **{p.label: pw[:, k] for k, p in enumerate(self.off)}}
        objectives = [by_label[p.label] for p in req.points if p.objective]
        if req.mission is not None:
            objectives.append(energy[:, 0])
        return Evaluation(
            X=np.asarray(np.rint(X), dtype=np.int64), polar_index=idx, diameter=D, blades=B,
            hub_ratio=h, rpm_design=rpm, p_design=p_design, point_power=pw, point_rpm=rpm_k,
            point_pitch=pitch_k, point_beta75=beta_k, mission_energy=energy,
            objectives=np.stack(objectives, axis=1), station_re=st_re, G=G,
            r_over_R=r_over_R, chord=chord, twist=twist, mil_ok=mil_ok)

    def _nogo(self, G, idx, D, B, h, r_over_R, chord, twist, col):
        """Structural constraint ``nogo`` (:mod:`propsched.design.margin`), computed only for
        the designs that meet every other constraint (elsewhere 0: they are infeasible
        already, and the beam model is the costliest part of their evaluation)."""
        g = np.zeros(G.shape[0])
        others = np.delete(G, col["nogo"], axis=1)
        k = np.flatnonzero(np.all(others <= 0.0, axis=1))
        if k.size:
            from propsched.design.margin import design_propeller_of

            names = self.db.airfoil_names[self.db.polar_airfoil[idx[k]]]
            props = [design_propeller_of(r_over_R[i], chord[i], twist[i], D[i], B[i], h[i],
                                         STATION_T, names[j], self.req.structure.shank)
                     for j, i in enumerate(k)]
            g[k] = self.margin.values(props)
        return g

    def _structural(self, G, idx, D, B, h, rpm, r_over_R, chord, twist, col):
        """Constraints ``stress`` and ``flap_1p`` (:mod:`propsched.design.structural`) of the
        designs that meet every other constraint (elsewhere 0, as ``nogo``)."""
        own = [col["stress"], col["flap_1p"]]
        k = np.flatnonzero(np.all(np.delete(G, own, axis=1) <= 0.0, axis=1))
        if k.size:
            from propsched.design.margin import design_propeller_of

            names = self.db.airfoil_names[self.db.polar_airfoil[idx[k]]]
            props = [design_propeller_of(r_over_R[i], chord[i], twist[i], D[i], B[i], h[i],
                                         STATION_T, names[j]) for j, i in enumerate(k)]
            out = self.structural.evaluate(props, rpm[k])
            G[k, col["stress"]] = out["g_stress"]
            G[k, col["flap_1p"]] = out["g_flap_1p"]

    def _mission(self, rotor, ok_i, energy, n, S):
        """Mission energy (into ``energy``), its constraint and the steps' (alpha, element
        Re) (N, P, S) of the designs ``ok_i`` with a MIL blade."""
        m = self.req.mission
        thrust = np.asarray(m.thrust)
        g = np.ones(n)
        alpha = np.full((n, thrust.size, S), np.nan)
        re = np.full((n, thrust.size, S), np.nan)
        if rotor is None:
            return g, (alpha, re)
        velocity, altitude = np.asarray(m.velocity), np.asarray(m.altitude)
        rate = _mission_rate(m, velocity, altitude)
        mp = self._fly(rotor, velocity, altitude, thrust, m.rpm_bounds, m.beta75_bounds,
                       cost=rate)
        flown = np.all(mp.feasible, axis=1)
        value = mp.power if rate is None else rate(
            mp.rpm.ravel(), mp.power.ravel(), np.arange(mp.power.size)).reshape(mp.power.shape)
        flown &= np.all(np.isfinite(np.where(mp.feasible, value, 0.0)), axis=1)
        e = np.sum(np.where(mp.feasible, value, 0.0) * np.asarray(m.duration), axis=1)
        energy[ok_i, 0] = np.where(flown, e, np.nan)
        shortfall = np.max(np.where(mp.feasible, 0.0, 1.0 - mp.max_thrust / thrust), axis=1)
        g[ok_i] = np.where(flown, 0.0, np.maximum(shortfall, 1e-3))
        alpha[ok_i] = np.where(mp.feasible[..., None], mp.result.alpha, np.nan)
        re[ok_i] = mp.result.re
        return g, (alpha, re)

    def _flown_polars(self, table, idx, ok_i, window=None) -> CasePolars:
        """The section polars of the designs ``ok_i`` (those with a MIL blade, which fly the
        other points) as a rotor polar: the batch's table rows, or with Reynolds-dependent
        polars (whose MIL design needed the design angles only, :class:`DesignPointPolars`)
        the Reynolds-dependent table of those designs alone, over every level or, with
        ``window`` (:meth:`_reynolds_window`), over the levels each design can reach."""
        if table is None or isinstance(table, DesignPointPolars):
            if window is None:
                full = self.section_table(idx[ok_i])
            else:
                model = current_config().compressibility
                af = self.db.polar_airfoil[idx[ok_i]]
                full = windowed_table(self.weights, database_levels(self.db), af,
                                      self._station_mach(af, model), model,
                                      self.section_stall(af), *window)
            return case_polars(full, np.arange(ok_i.size))
        return case_polars(table, ok_i)

    def _reynolds_window(self, chord, r, r_tip, rpm):
        """The Re window (:func:`~propsched.design.rewindow.reynolds_window`) of MIL blades
        ``chord, r`` (N, S) with tip radius ``r_tip`` and design rpm (N,) over every point
        the evaluation flies: the design point, the off-design points and the mission's
        steps, each over its rpm bounds; None (every level) unless the Reynolds-dependent
        table is built here."""
        if current_config().reynolds != "flight" or chord.shape[0] == 0:
            return None
        dp, m = self.dp, self.req.mission
        points = [([dp.velocity], [dp.altitude], rpm[:, None], rpm[:, None])]
        points += [([p.velocity], [p.altitude], p.rpm_bounds[0], p.rpm_bounds[1])
                   for p in self.off]
        if m is not None:
            points.append((m.velocity, m.altitude, m.rpm_bounds[0], m.rpm_bounds[1]))
        lo, hi = flight_reynolds_bounds(chord, r, r_tip, points, self.req.tip_mach)
        return reynolds_window(lo, hi, log_levels(database_levels(self.db).re))

    def _alpha_of(self, idx, pol_ok, alphas, ok_i):
        """:meth:`_alpha_constraint` (N, 4): in mode "operating" of the designs ``ok_i``
        (polars ``pol_ok``), 0 for the others (no MIL blade: infeasible already); in mode
        "paper" of every design (it reads the station rows only)."""
        if self.alpha_req.mode == "paper":
            return self._alpha_constraint(idx, None, alphas, None)
        out = np.zeros((idx.shape[0], 4))
        if ok_i.size:
            out[ok_i] = self._alpha_constraint(idx[ok_i], pol_ok,
                                               [(a[ok_i], re[ok_i]) for a, re in alphas],
                                               np.ones(ok_i.size, dtype=bool))
        return out

    def _alpha_constraint(self, idx, table, alphas, mil_ok):
        """Station alpha constraints (N, 4); ``alphas``: pairs (element alphas, element
        Reynolds numbers) (N, S) or (N, P, S) of every point flown (nan where not flown): the
        trusted range is the table's at the element Re (Reynolds-dependent table)."""
        req = self.alpha_req
        scale = math.radians(req.scale_deg)
        if req.mode == "paper":
            amin = np.radians(np.array(PAPER_ALPHA_MIN_DEG))
            amax = np.radians(np.array(PAPER_ALPHA_MAX_DEG))
            if req.cap_deg is not None:
                cap = math.radians(req.cap_deg)
                amin, amax = np.maximum(amin, -cap), np.minimum(amax, cap)
            tmin = self.db.alpha_trusted_min[idx]
            tmax = self.db.alpha_trusted_max[idx]
            return np.maximum(tmin - amin, amax - tmax) / scale
        if req.mode != "operating":
            raise ValueError(f"unknown alpha mode {req.mode!r}")
        exc = np.full(table.alpha_trusted_min.shape, -np.inf)  # (N, S)
        for a, re in alphas:  # the points flown (a few arrays), not elements or designs
            a = a.reshape(a.shape[0], -1, a.shape[-1])  # (N, P, S)
            if getattr(table, "reynolds_dependent", False):
                lo, hi = table.trusted_range(re.reshape(a.shape))
            else:
                lo, hi = table.alpha_trusted_min[:, None], table.alpha_trusted_max[:, None]
            e = np.where(np.isnan(a), -np.inf, np.maximum(lo - a, a - hi))
            exc = np.maximum(exc, e.max(axis=1))
        out = np.full((idx.shape[0], 4), -np.inf)
        for k in range(4):  # 4 stations, not individuals
            sel = self.owner == k
            out[:, k] = exc[:, sel].max(axis=1)
        out = np.where(mil_ok[:, None], out / scale, 0.0)
        return np.maximum(out, -1.0)

    def snap_reynolds(self, X, n_iter: int = 3):
        """X with station polars switched to the nearest-Re polar of their airfoil
        (:class:`ReynoldsRepair`)."""
        X = np.array(X, dtype=np.int64)
        blocks = self.design_blocks(len(X), REPAIR_BLOCK)
        if len(blocks) > 1:
            return np.concatenate([self.snap_reynolds(X[b], n_iter) for b in blocks])
        db = self.db
        todo = np.arange(len(X))  # the designs a pass designs: those the last pass changed
        for _ in range(n_iter):
            *_, mil_ok, st_re = self.mil_batch(X[todo], design_point_only=True, keep=True)
            idx = self.polar_rows(X[todo])
            with np.errstate(invalid="ignore", divide="ignore"):
                want = np.argmin(np.abs(np.log(st_re[..., None] / self.re_sorted)), axis=-1)
            new = self.row_of[db.polar_airfoil[idx], want]
            new = np.where(mil_ok[:, None] & (new >= 0), new, idx)
            changed = np.any(new != idx, axis=1)
            if not changed.any():
                break
            todo = todo[changed]
            X[todo, :4] = self.variables_from_rows(new[changed])
        return X

    def _evaluate(self, X, out, *args, **kwargs):
        ev = self.evaluate_batch(X)
        if self.record:
            self.records.append(ev)
        out["F"] = ev.F[:, self.search_objectives]
        out["G"] = ev.G[:, self.search_constraints]


def join_evaluations(parts: list[Evaluation]) -> Evaluation:
    """One :class:`Evaluation` of consecutive blocks of designs."""
    if len(parts) == 1:
        return parts[0]
    return Evaluation(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                         for f in fields(Evaluation)})


def _mil_rows(mil: MILResult, mil_ok, st_re, mach: SectionMach | None
              ) -> list[tuple[dict, bool, np.ndarray]]:
    """Per design of a MIL batch: its :data:`MIL_ROW_FIELDS` (and the batch's iteration
    count, and the section Mach data ``mach`` (N, 1, S) of its polars: with ``alpha``, its
    :meth:`DesignProblem._mil_inputs`), ``mil_ok`` and station Re, as
    :meth:`DesignProblem.mil_batch` keeps them."""
    return [({**{f: getattr(mil, f)[i] for f in MIL_ROW_FIELDS},
              "iterations": mil.iterations,
              "section_mach": None if mach is None else (mach.thickness[i, 0],
                                                         mach.kappa[i, 0])},
             mil_ok[i], st_re[i])
            for i in range(len(mil_ok))]


def _same_inputs(row: dict, inputs, i: int) -> bool:
    """The kept MIL result ``row`` (:func:`_mil_rows`) was designed from the MIL inputs
    (:meth:`DesignProblem._mil_inputs`) of design ``i`` of a batch, bit for bit."""
    alpha_d, mach = inputs
    if not np.array_equal(row["alpha"], alpha_d[i]):
        return False
    kept = row["section_mach"]
    if mach is None or kept is None:
        return mach is None and kept is None
    return np.array_equal(kept[0], mach.thickness[i]) and np.array_equal(kept[1], mach.kappa[i])


def _map_mach(mach: SectionMach, index) -> SectionMach:
    """``index`` applied to each per-section array of ``mach``."""
    return SectionMach(index(mach.thickness), index(mach.kappa), index(mach.mach_ref))


def case_polars(table: SectionPolars | PolarTable, k) -> CasePolars:
    """The section polars of designs ``k`` of a batch table as a rotor polar (a view)."""
    if isinstance(table, SectionPolars):
        return table.cases(k)
    return CasePolars.from_table(table, np.asarray(k))


@dataclass(frozen=True)
class DatabaseLevels:
    """Every airfoil of a database on the database's Reynolds levels ``re`` (L,): ``rows``
    (n_airfoils, L) index the level polars in ``cl, cd`` (n, n_alpha) and ``trusted_min/max``
    (n,): the database rows themselves, and for an airfoil without some level the polar
    resampled there as the propeller's table does (:meth:`propsched.polars.PolarLevels.on`)."""

    re: np.ndarray
    rows: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    trusted_min: np.ndarray
    trusted_max: np.ndarray


@lru_cache(maxsize=4)
def database_levels(db: PolarDatabase) -> DatabaseLevels:
    """:class:`DatabaseLevels` of a database, computed once per database (no copy of the
    complete airfoils' polars)."""
    grid = np.unique(db.polar_re)
    n_af, n_lev = len(db.airfoil_names), grid.size
    rows = np.full((n_af, n_lev), -1, dtype=np.int64)
    rows[db.polar_airfoil, np.searchsorted(grid, db.polar_re)] = np.arange(db.n_polars)
    extra_cl, extra_cd, extra_lo, extra_hi = [], [], [], []
    incomplete = np.flatnonzero(np.any(rows < 0, axis=1)
                                & np.isin(np.arange(n_af), db.polar_airfoil))
    for af in incomplete:  # once per database, for the few airfoils lacking a level
        levels = db.airfoil_levels(str(db.airfoil_names[af]))
        missing = np.flatnonzero(rows[af] < 0)
        rows[af, missing] = db.n_polars + len(extra_cl) + np.arange(missing.size)
        for polar in (levels.at(float(grid[j])) for j in missing):  # as PolarLevels.on
            extra_cl.append(polar.cl)
            extra_cd.append(polar.cd)
            extra_lo.append(polar.alpha_trusted_min)
            extra_hi.append(polar.alpha_trusted_max)
    rows[rows < 0] = 0  # airfoils without any polar: never a candidate

    def joined(base, extra):
        return np.concatenate([base, np.reshape(extra, (-1, *base.shape[1:]))]) if extra \
            else base

    return DatabaseLevels(grid, rows, joined(db.cl, extra_cl), joined(db.cd, extra_cd),
                          joined(db.alpha_trusted_min, extra_lo),
                          joined(db.alpha_trusted_max, extra_hi))


@lru_cache(maxsize=4)
def database_design_alpha(db: PolarDatabase) -> np.ndarray:
    """Design angle of attack of every database polar: its refined max-L/D angle within the
    trusted range (:func:`propsched.design.mil.max_ld_alpha`), computed once per database (the
    study builds a problem per run). The polars go in as :class:`SectionPolars` views: a
    :class:`~propsched.polars.PolarTable` would build a gather layout of the whole database
    (~0.3 s) that the max-L/D search does not use."""
    n_pol = db.n_polars
    table = SectionPolars(db.cl[:, None], db.cd[:, None], np.full((n_pol, 1), -np.pi),
                          np.full((n_pol, 1), np.pi), db.alpha_trusted_min[:, None],
                          db.alpha_trusted_max[:, None])  # one section per polar
    alpha = max_ld_alpha(table)[:, 0]
    alpha.setflags(write=False)
    return alpha


def candidate_rows(req: Requirements, db: PolarDatabase, station: int, airfoils) -> np.ndarray:
    """Database polar rows a station may use: all for ``"any"``, else every polar of the
    named airfoils (a one-line error naming the requirements key for an unknown name)."""
    if airfoils == "any":
        return np.arange(db.n_polars)
    try:
        ids = [db.airfoil_index(a) for a in airfoils]
    except UserError as exc:
        raise UserError(f"{req.source}, key variables.airfoils (station {station + 1}): "
                        f"{exc}") from None
    return np.flatnonzero(np.isin(db.polar_airfoil, ids))


@lru_cache(maxsize=4)
def _powertrain(path: str):
    """The powertrain file of a mission objective, read once per process (checked when the
    requirements were read)."""
    from propsched.powertrain import load_powertrain

    return load_powertrain(path)


def _mission_rate(mission, velocity, altitude):
    """With a powertrain named by the mission objective, the function the mission's
    per-step search minimises and the objective integrates: ``rate(rpm, power, cases)`` =
    fuel flow [kg/s] or battery power [W] of the flat (designs x steps) ``cases``, inf past
    the powertrain's limits; None without a powertrain (the shaft power itself)."""
    if mission.powertrain is None:
        return None
    pt = _powertrain(mission.powertrain)
    n_steps = velocity.size

    def rate(rpm, power, cases):
        step = np.asarray(cases) % n_steps
        out = pt.consumption_of_steps(rpm, power, altitude[step], velocity[step])
        return np.where(pt.violations(rpm, power), np.inf, out)

    return rate


def with_mission_arrays(req: Requirements, altitude, velocity, thrust, duration) -> Requirements:
    """The requirements with the mission's steps (per propeller, SI) filled in."""
    from dataclasses import replace

    m = replace(req.mission, altitude=tuple(map(float, altitude)),
                velocity=tuple(map(float, velocity)), thrust=tuple(map(float, thrust)),
                duration=tuple(map(float, duration)))
    return replace(req, mission=m)
