"""What a ``schedule`` run computed and how it is written: :class:`ModeOutcome` (one mode's
relaxed and final schedules), :class:`ScheduleResult` (both modes, the economy of Eq. 22 and
the band costs, ``summary.json``) and :func:`write_outputs` (the schedule CSVs and
summary.json; the figures are :mod:`propsched.schedule.plots`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from propsched.errors import UserError
from propsched.io import write_json_atomic
from propsched.polars import physics_record
from propsched.schedule import baselines as fixed
from propsched.schedule import export
from propsched.schedule import polish as exact_polish
from propsched.schedule.assignment import LevelAssignment
from propsched.schedule.branch import Band, BranchResult
from propsched.schedule.diagnostics import PowerMap
from propsched.schedule.limits import Limits
from propsched.schedule.mission import Mission
from propsched.schedule.nlp import NLPSolution
from propsched.schedule.problem import ModeProblem

#: The paper's headline numbers (Oliveira et al. 2025, abstract and section 6).
PAPER = {"economy_unconstrained_percent": 1.47, "economy_constrained_percent": 1.40,
         "max_step_saving_percent": 10.0}


#: relative thrust error of the exact-BEM schedule above which the run has failed
THRUST_RTOL = 1e-4
#: relative power margin within which a multi step counts as no worse than a baseline's
NO_WORSE_RTOL = 1e-6


@dataclass
class ModeOutcome:
    """One mode's schedule: relaxed (no bands) and final (bands enforced) solutions.

    ``table``/``table_relaxed``/``table_nearest`` are the exact-BEM tables after the rpm polish
    (:mod:`propsched.schedule.polish`); ``table_nlp``/``table_relaxed_nlp`` the exact BEM at
    the NLP's own rpm (the polish's starting point, for the before/after energies).
    """

    mode: str
    problem: ModeProblem
    relaxed: NLPSolution
    final: NLPSolution
    table_relaxed: export.StepTable
    table: export.StepTable
    branch: BranchResult | None = None
    nearest: NLPSolution | None = None
    table_nearest: export.StepTable | None = None
    wall_s: float = 0.0
    table_nlp: export.StepTable | None = None
    table_relaxed_nlp: export.StepTable | None = None
    polish: exact_polish.PolishResult | None = None
    polish_relaxed: exact_polish.PolishResult | None = None
    sides: list[str] | None = None  # per rpm variable after the exact side check
    #: how the relaxation was made to meet every reachable thrust (run.relax), if the
    #: first solve missed one; ``defect`` in it: the NLP still misses a reachable step
    recovery: dict | None = None

    def energy_var(self, which: str = "final") -> np.ndarray:
        """Exact-BEM energy of each rpm variable's steps [J]."""
        t = self.table if which == "final" else self.table_relaxed
        return np.bincount(self.problem.var_of_step, weights=t.power * self.dt,
                           minlength=self.problem.n_var)

    @property
    def rpm_var(self) -> np.ndarray:
        """The reported rpm variables (polished): per step (multi) or per level (three)."""
        return self.polish.rpm_var if self.polish is not None else self.final.rpm_var

    @property
    def rpm_var_relaxed(self) -> np.ndarray:
        return (self.polish_relaxed.rpm_var if self.polish_relaxed is not None
                else self.relaxed.rpm_var)

    @property
    def dt(self):
        return self.problem.mission.duration_s

    def energy(self, which: str = "final") -> float:
        table = {"final": self.table, "relaxed": self.table_relaxed,
                 "nearest": self.table_nearest}[which]
        return table.energy(self.dt) if table is not None else math.nan

    def cost(self, which: str = "final") -> float:
        """What the objective integrates (:meth:`energy` without a powertrain objective;
        fuel [kg] or battery energy [J] with one)."""
        table = {"final": self.table, "relaxed": self.table_relaxed,
                 "nearest": self.table_nearest}[which]
        return (float(np.sum(self.problem.table_rate(table) * np.asarray(self.dt)))
                if table is not None else math.nan)


@dataclass
class Rival:
    """A baseline's exact per-step tables without and with the bands, and the steps
    (bool masks) where its solution is a feasible multi-rpm step."""

    relaxed: export.StepTable
    enforced: export.StepTable
    usable_relaxed: np.ndarray
    usable_enforced: np.ndarray
    schedule: str = ""  # its schedule CSV's name (schedule_<name>.csv): three, levels, ...


def worse_steps(multi: ModeOutcome, rival: Rival, rtol: float = NO_WORSE_RTOL):
    """Steps (indices) where the multi-rpm schedule needs more power than ``rival`` at a
    step where the rival's solution is feasible for multi, without bands or with them (with a
    powertrain objective: more fuel or battery power)."""
    rate = multi.problem.table_rate
    return np.flatnonzero(
        (rival.usable_enforced & (rate(multi.table) > rate(rival.enforced) * (1 + rtol)))
        | (rival.usable_relaxed
           & (rate(multi.table_relaxed) > rate(rival.relaxed) * (1 + rtol))))


@dataclass
class ScheduleResult:
    """Everything one ``schedule`` run computed (SI inside)."""

    mission: Mission
    propeller_name: str
    limits: Limits
    bands: list[Band]
    band_source: str
    modes: dict[str, ModeOutcome] = field(default_factory=dict)
    wall_s: float = 0.0
    baselines: dict[str, fixed.FixedOutcome] = field(default_factory=dict)  # fixed rpm
    power_map: PowerMap | None = None
    #: the power map and flat intervals computed ahead, while the 3-speed mode ran in
    #: another process (:func:`propsched.schedule.diagnostics.diagnose_ahead`); not an output
    diagnostics_ahead: object | None = field(default=None, repr=False)
    diagnostics: dict | None = None
    #: the 3-speed mode's step -> level assignment (:mod:`propsched.schedule.assignment`)
    assignment: LevelAssignment | None = None
    powertrain: object | None = None  # propsched.powertrain.Powertrain: evaluated, limits hold
    objective: str = "shaft"  # what the NLP minimised: shaft, fuel or electric

    def schedules_rpm(self, with_relaxed: bool = False) -> dict[str, np.ndarray]:
        """Every schedule's per-step rpm: multi, three, the fixed baselines (and, with
        ``with_relaxed`` and bands, the multi schedule without bands)."""
        out = {mode: oc.table.rpm for mode, oc in self.modes.items()}
        if with_relaxed and "multi" in self.modes and self.bands:
            out["multi (no bands)"] = self.modes["multi"].table_relaxed.rpm
        out.update({name: fo.table.rpm for name, fo in self.baselines.items()})
        return out

    def baseline_comparisons(self) -> dict[str, dict]:
        """Multi vs each fixed-rpm baseline (:func:`propsched.schedule.baselines.comparison`;
        energies over the steps the baseline reaches), like for like: a baseline's rpm are
        fixed, never moved out of a band, so the ``constrained`` figures (band-enforced multi
        against it) are like for like only when none of its rpm lies inside a no-go band;
        otherwise they are nan, with ``constrained_like_for_like`` false (the
        ``unconstrained`` ones, both ignoring the bands, still are)."""
        mu = self.modes.get("multi")
        if mu is None:
            return {}
        out = {}
        for name, fo in self.baselines.items():
            c = fixed.comparison(mu.table_relaxed, mu.table, fo.table, mu.dt, fo.reachable)
            c["constrained_like_for_like"] = not fo.in_band
            if fo.in_band:
                for key in [k for k in c if "constrained" in k and "unconstrained" not in k
                            and k != "constrained_like_for_like"]:
                    c[key] = np.full_like(c[key], np.nan) if isinstance(
                        c[key], np.ndarray) else math.nan
            out[name] = c
        return out

    restarts: list[dict] = field(default_factory=list)  # multi re-solved from a baseline
    #: baselines that cannot fly the mission (mode -> steps, levels, reason, fix)
    infeasible_baselines: dict[str, dict] = field(default_factory=dict)
    #: the polar physics the schedule was solved with (taken when the result is made)
    physics: dict = field(default_factory=physics_record)

    def check_failures(self) -> list[str]:
        """What must hold of every schedule and does not (empty when all is well): the exact
        BEM meets every step's thrust within :data:`THRUST_RTOL`; with bands, no
        band-enforced rpm lies inside a band and the relaxed schedule costs no more than the
        band-enforced one; multi-rpm needs no more power than the 3-speed baseline at any
        step (:data:`NO_WORSE_RTOL`); the NLP met the
        thrust of every step the exact-BEM reach search reaches (``ModeOutcome.recovery``)."""
        m = self.mission
        out = []
        for mode, oc in self.modes.items():
            if oc.recovery is not None and "defect" in oc.recovery:
                out.append(f"{mode}: {oc.recovery['defect']} (summary.json modes.{mode}."
                           "reach_recovery)")
            for name, t in (("no bands", oc.table_relaxed), ("bands enforced", oc.table)):
                err = np.abs(t.thrust / m.thrust_N - 1.0)
                if np.max(err) > THRUST_RTOL:
                    i = int(np.argmax(err))
                    out.append(f"{mode} ({name}): thrust off by {100 * err[i]:.3f} % at step "
                               f"{m.step[i]} (tolerance {100 * THRUST_RTOL:g} %)")
            inside = [b.name for b in self.bands if np.any(b.contains(oc.table.rpm))]
            if inside:
                out.append(f"{mode} (bands enforced): an rpm inside the no-go band(s) "
                           + ", ".join(inside))
            if self.bands and oc.cost() < oc.cost("relaxed") * (1 - 1e-9):
                out.append(f"{mode}: bands enforced {export.kwh(oc.energy()):.3f} kWh below "
                           f"no bands {export.kwh(oc.energy('relaxed')):.3f} kWh")
        mu = self.modes.get("multi")
        for name, rival in self.rivals().items():
            worse = worse_steps(mu, rival)
            if worse.size:
                out.append(f"multi needs more power than the {name} baseline at step(s) "
                           + ", ".join(str(m.step[i]) for i in worse[:10]))
        return out

    def rivals(self) -> dict[str, Rival]:
        """Every baseline whose per-step solutions are feasible multi-rpm steps, so that the
        multi schedule must need no more power there: the 3-speed mode (all steps) and,
        without rate limits (which couple steps), each fixed-rpm baseline at its
        :meth:`~propsched.schedule.baselines.FixedOutcome.multi_feasible` steps. Empty
        without the multi schedule."""
        if "multi" not in self.modes:
            return {}
        out = {}
        if "three" in self.modes:
            th = self.modes["three"]
            every = np.ones(self.mission.n_steps, dtype=bool)
            out["3-speed"] = Rival(th.table_relaxed, th.table, every, every, "three")
        if not self.limits.coupled:
            for name, fo in self.baselines.items():
                out[name] = Rival(fo.table, fo.table, *fo.multi_feasible(self.bands), name)
        return out

    # ------------------------------------------------------------------ comparisons
    def comparison(self) -> dict:
        """Multi vs 3-speed, like for like: each figure compares the two schedules under the
        same constraints, the ``unconstrained`` ones both without the no-go bands (relaxed),
        the ``constrained`` ones both with them (band-enforced; without bands the two are the
        same). Economy (Eq. 22; positive = multi saves), per-step difference (Figs. 17/24),
        largest per-step saving and its step, peak power (band-enforced)."""
        if not ("multi" in self.modes and "three" in self.modes):
            return {}
        mu, th = self.modes["multi"], self.modes["three"]
        step = self.mission.step
        diff_free = export.per_step_difference_percent(mu.table_relaxed.power,
                                                       th.table_relaxed.power)
        diff_band = export.per_step_difference_percent(mu.table.power, th.table.power)
        peak3 = float(np.max(th.table.power))
        return {
            "energy_saving_unconstrained_percent": -export.economy_percent(
                mu.energy("relaxed"), th.energy("relaxed")),
            "energy_saving_constrained_percent": -export.economy_percent(mu.energy(),
                                                                         th.energy()),
            "max_step_saving_unconstrained_percent": float(-np.min(diff_free)),
            "max_step_saving_constrained_percent": float(-np.min(diff_band)),
            "step_of_max_saving_unconstrained": int(step[int(np.argmin(diff_free))]),
            "step_of_max_saving": int(step[int(np.argmin(diff_band))]),
            "peak_power_three_kW": peak3 / 1e3,
            "peak_power_multi_kW": float(np.max(mu.table.power)) / 1e3,
            "peak_power_saving_percent": 100.0 * (peak3 - float(np.max(mu.table.power))) / peak3,
            "per_step_difference_unconstrained_percent": diff_free,
            "per_step_difference_constrained_percent": diff_band,
        }

    def band_costs(self) -> list[dict]:
        """Energy each band costs per mode: the exact-BEM energy (constrained - relaxed, both
        polished) of the steps or levels it moved (relaxed rpm inside it, or moved across it
        by the exact side check), the side each went to, and the smooth NLP's own figure
        (``cost_nlp_kWh``: constrained - relaxed NLP energy of the relaxed-inside ones)."""
        out = []
        for mode, oc in self.modes.items():
            br = oc.branch
            sides = oc.sides if oc.sides is not None else (br.side if br is not None else [])
            d_exact = oc.energy_var("final") - oc.energy_var("relaxed")
            crossed = (oc.polish.side_band if oc.polish is not None
                       and oc.polish.side_band is not None else np.full(oc.problem.n_var, -1))
            for b, band in enumerate(self.bands):
                # the variables the band moved: relaxed rpm inside it, or moved across it by
                # the exact side check (the band was active in the exact model only)
                moved = [] if br is None else np.flatnonzero((br.band_of_var == b)
                                                             | (crossed == b)).tolist()
                cost = 0.0 if br is None else br.band_cost_J[b]
                out.append({"mode": mode, "band": band.name, "rpm_min": band.rpm_min,
                            "rpm_max": band.rpm_max, "cause": band.label,
                            "cost_kWh": export.kwh(float(np.sum(d_exact[moved]))),
                            "cost_nlp_kWh": export.kwh(cost),
                            "moved": [oc.problem.var_names[k] for k in moved],
                            "sides": [sides[k] for k in moved]})
        return out

    def write(self, out_dir) -> list[Path]:
        """Write the schedule CSVs and summary.json to ``out_dir``; returns the paths."""
        return write_outputs(self, out_dir)

    def schedule_tables(self) -> dict[str, export.StepTable]:
        """The exact-BEM step table of each written schedule CSV, by name: ``multi``,
        ``three``, with bands ``multi_unconstrained`` and ``three_unconstrained`` (the
        schedules the 'no structural constraint' savings compare), then each fixed-rpm
        baseline under its own name (schedule_<name>.csv)."""
        tables = {}
        for mode, oc in self.modes.items():
            tables[mode] = oc.table
            if self.bands:
                tables[f"{mode}_unconstrained"] = oc.table_relaxed
        tables.update({name: fo.table for name, fo in self.baselines.items()})
        return tables

    def rpm_level(self, schedule: str):
        """The level of every step of a fixed-level schedule (``three``, a ``levels``
        baseline; the CSV's ``rpm_level`` column), None for the others."""
        if schedule == "three" and "three" in self.modes:
            return self.modes["three"].problem.mission.rpm_level
        fo = self.baselines.get(schedule)
        return None if fo is None else fo.level_of_step

    def to_dataframe(self, schedule: str | None = None):
        """The table of schedule_<schedule>.csv (columns and units of the CSV); without a
        name all of them, stacked, with a leading ``schedule`` column naming each row's."""
        import pandas as pd

        tables = self.schedule_tables()
        if schedule is not None:
            if schedule not in tables:
                raise UserError(f"no schedule {schedule!r} in this result; it has "
                                f"{', '.join(tables)}")
            return export.table_frame(self.mission, tables[schedule], self.rpm_level(schedule),
                                      self.powertrain)
        frames = [export.table_frame(self.mission, t, self.rpm_level(name),
                                     self.powertrain).assign(schedule=name)
                  for name, t in tables.items()]
        out = pd.concat(frames, ignore_index=True)
        return out[["schedule", *[c for c in out.columns if c != "schedule"]]]

    def row_sources(self) -> dict[str, dict[str, int]]:
        """Per schedule CSV (:meth:`schedule_tables`), how many of its rows each ``source``
        gave (the stages of :mod:`propsched.schedule.run`; docs/reference/file-formats.md)."""
        out = {}
        for name, table in self.schedule_tables().items():
            values, counts = np.unique(np.asarray(table.source, dtype=str), return_counts=True)
            out[name] = {str(v): int(c) for v, c in zip(values, counts, strict=True)}
        return out

    # ------------------------------------------------------------------ summary
    def summary(self) -> dict:
        m = self.mission
        lim = self.limits
        modes = {}
        for mode, oc in self.modes.items():
            t = oc.table
            entry = {
                "energy_kWh": export.kwh(oc.energy()),
                "energy_relaxed_kWh": export.kwh(oc.energy("relaxed")),
                "energy_nlp_smooth_kWh": export.kwh(oc.final.shaft_energy),
                "peak_power_kW": float(np.max(t.power)) / 1e3,
                "rpm_range": [float(np.min(t.rpm)), float(np.max(t.rpm))],
                "wall_s": round(oc.wall_s, 3),
                "nlp_solves": oc.problem.n_solves,
                "relaxed_solve": _solve_stats(oc.relaxed),
                "final_solve": _solve_stats(oc.final),
                "solve_log": oc.problem.solve_log,
                "verification": _verification(oc),
                "polish": _polish_summary(oc.polish, oc.table_nlp, oc.table, oc.dt),
            }
            if oc.recovery is not None:
                entry["reach_recovery"] = oc.recovery
            if self.bands:
                entry["polish_relaxed"] = _polish_summary(oc.polish_relaxed,
                                                          oc.table_relaxed_nlp,
                                                          oc.table_relaxed, oc.dt)
            if mode == "three":
                entry["levels"] = {name.split(" ", 1)[1]: round(float(r), 2) for name, r in
                                   zip(oc.problem.var_names, oc.rpm_var, strict=True)}
                entry["levels_relaxed"] = {
                    name.split(" ", 1)[1]: round(float(r), 2) for name, r in
                    zip(oc.problem.var_names, oc.rpm_var_relaxed, strict=True)}
                entry["level_of_step"] = list(oc.problem.mission.rpm_level)
                if self.assignment is not None:
                    entry["assignment"] = self.assignment.summary(m)
            if oc.branch is not None:
                br = oc.branch
                entry["branching"] = {"strategy": br.strategy, "nodes": br.nodes,
                                      "nlp_solves": br.nlp_solves, "rounds": br.log}
            if oc.nearest is not None:
                entry["paper_nearest_edge_rule_kWh"] = export.kwh(oc.energy("nearest"))
                entry["enumeration_gain_over_nearest_edge_kWh"] = export.kwh(
                    oc.energy("nearest") - oc.energy())
            modes[mode] = entry
        comp = self.comparison()  # per-step arrays become lists (one entry per step)
        extra = {}
        if self.powertrain is not None:
            from propsched.schedule.powertrain_report import summary

            extra["powertrain"] = summary(self)
        return {
            "format": "propsched.schedule", "format_version": export.FORMAT_VERSION,
            "mission": {"file": m.source, "steps": m.n_steps,
                        "durations": "from duration_s" if m.has_duration else
                        f"equal steps (Eq. 24), {m.duration_s[0]:g} s each for kWh",
                        "total_time_s": float(np.sum(m.duration_s))},
            "propeller": self.propeller_name,
            "physics": self.physics,
            "checks": {"failures": self.check_failures(), "multi_restarts": self.restarts},
            "infeasible_baselines": self.infeasible_baselines,
            "limits": {"rpm_min": lim.rpm_min, "rpm_max": lim.rpm_max,
                       "beta75_min_deg": math.degrees(lim.beta75_min_rad),
                       "beta75_max_deg": math.degrees(lim.beta75_max_rad),
                       "tip_mach_max": lim.tip_mach_max, "max_rpm_step": lim.max_rpm_step,
                       "max_pitch_step_deg": None if lim.max_pitch_step_rad is None else
                       math.degrees(lim.max_pitch_step_rad)},
            "limits_source": dict(lim.source) or None,  # option / propeller file / default
            "nogo": {"source": self.band_source,
                     "bands": [{"rpm_min": b.rpm_min, "rpm_max": b.rpm_max, "cause": b.label}
                               for b in self.bands]},
            "modes": modes,
            "comparison": comp,
            # the paper's headline figures, for the paper's mission only (missions/README.md)
            "paper": PAPER if m.reference == "paper" else None,
            "band_costs": self.band_costs(),
            "baselines": self._baselines_summary(),
            "row_sources": self.row_sources(),
            "diagnostics": self.diagnostics,
            "wall_s": round(self.wall_s, 3),
            **extra,
        }

    def _baselines_summary(self) -> dict:
        comps = self.baseline_comparisons()
        out = {}
        for name, fo in self.baselines.items():
            b = fo.baseline
            entry = {"kind": b.kind, "description": b.describe(),
                     "energy_kWh": export.kwh(float(np.sum((fo.table.power * self.mission.
                                                            duration_s)[fo.reachable]))),
                     "peak_power_kW": float(np.max(fo.table.power)) / 1e3,
                     "rpm_range": [float(np.min(fo.table.rpm)), float(np.max(fo.table.rpm))],
                     "notes": fo.notes, "unreachable_steps": fo.unreachable(self.mission),
                     "in_band": fo.in_band,
                     "past_tip_mach": bool(fo.over_tip_mach.size),
                     "past_tip_mach_steps": (self.mission.step[fo.over_tip_mach]),
                     "max_tip_mach": float(np.max(fo.table.tip_mach)),
                     "wall_s": round(fo.wall_s, 3)}
            if b.levels is not None:
                entry["levels"] = {k: round(v, 2) for k, v in b.levels.rpm.items()}
                entry["reference_rpm"] = b.levels.reference_rpm
                entry["level_of_step"] = list(fo.level_of_step)
            if name in comps:
                entry["comparison"] = comps[name]
            out[name] = entry
        return out


def _solve_stats(sol: NLPSolution) -> dict:
    return {"status": sol.status, "iterations": sol.iterations, "wall_s": round(sol.wall_s, 4),
            "attempts": sol.stats.get("attempts", 1)}


def _polish_summary(pol, table_before, table_after, dt) -> dict | None:
    """Exact energies before (NLP rpm) and after the rpm polish, and the search figures."""
    if pol is None or table_before is None:
        return None
    e0, e1 = table_before.energy(dt), table_after.energy(dt)
    return {**pol.summary(), "energy_before_kWh": export.kwh(e0),
            "energy_after_kWh": export.kwh(e1), "gain_percent": 100.0 * (e0 - e1) / e0}


def _verification(oc: ModeOutcome) -> dict:
    """Smooth NLP model vs exact numpy BEM at the NLP's own final solution (before the polish:
    ``power_at_nlp_pitch`` is the exact BEM at the NLP's rpm and pitch), and the exact-BEM
    checks of the reported (polished) schedule."""
    t = oc.table
    t_nlp = oc.table_nlp if oc.table_nlp is not None else t
    return {
        "max_abs_smooth_vs_exact_power_percent": float(np.max(np.abs(
            oc.final.power / t_nlp.power_at_nlp_pitch - 1.0)) * 100.0),
        "max_abs_retrim_pitch_change_deg": float(np.max(np.abs(np.degrees(t_nlp.pitch
                                                                          - t_nlp.nlp_pitch)))),
        "max_abs_thrust_error_percent": float(np.max(np.abs(t.thrust / oc.problem.mission.thrust_N
                                                            - 1.0)) * 100.0),
        "all_sections_in_trusted_alpha": bool(np.all(t.alpha_trusted)),
        "max_tip_mach": float(np.max(t.tip_mach)),
    }


def write_outputs(result: ScheduleResult, out_dir) -> list[Path]:
    """The schedule CSV of each of :meth:`ScheduleResult.schedule_tables` (modes, the
    unconstrained multi schedule when bands are enforced, fixed-rpm baselines) and
    summary.json; returns the written paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, table in result.schedule_tables().items():
        path = out_dir / f"schedule_{name}.csv"
        export.write_schedule_csv(path, result.mission, table, result.rpm_level(name),
                                  result.powertrain)
        written.append(path)
    path = out_dir / "summary.json"
    write_json_atomic(path, _jsonable(result.summary()))
    written.append(path)
    return written


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_jsonable(v) for v in obj.tolist()]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return round(v, 6) if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
