"""Schedule tables and files: every reported number comes from the exact numpy BEM
(:func:`propsched.bem.analyze`, tabulated polars) at the scheduled rpm, with the pitch re-trimmed
locally from the NLP's pitch so that the thrust equals the requirement; the NLP (smooth polars)
only decides the schedule. Energies: Eq. 21, economy: Eqs. 22-24 (Oliveira et al. 2025).

Output files (written atomically, never partial): ``schedule_multi.csv``, ``schedule_three.csv``
and one ``schedule_<baseline>.csv`` per fixed-rpm baseline (one row per step, columns
:data:`COLUMNS`), ``summary.json`` (``format_version`` :data:`FORMAT_VERSION`).

Pitch has one meaning in every file: ``beta75_deg`` is the blade angle at 75 % radius,
twist(0.75 R) + collective offset. Version 1 files called it ``pitch_deg``
(:data:`propsched.schedule.mission.RENAMED_COLUMNS`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from propsched.bem import STATUS_TEXT, Operating, analyze, trim_pitch
from propsched.io import write_csv_atomic

#: Version of the schedule output formats (CSV columns, summary.json); 2: ``beta75_deg``.
FORMAT_VERSION = 2
#: The re-trim's bracket: the guess (the NLP's pitch, or a trim to 1e-6) +- this [rad] (the
#: reach of the secant it replaces: 10 steps of at most 0.02 rad).
RETRIM_SPAN_RAD = 0.2
#: Its first secant step [rad] (the guess misses the thrust by < 0.2 % of power), and the
#: pitch bracket width at which its bracket-scan fallback stops [rad].
RETRIM_FIRST_STEP_RAD = 1e-3
RETRIM_XTOL_RAD = 1e-10
#: relative tolerance of the powertrain limit check of the reported schedules (trim noise)
LIMIT_RTOL = 1e-9
COLUMNS = ("step", "phase", "altitude_m", "velocity_mps", "thrust_N", "rpm", "beta75_deg",
           "power_kW", "torque_Nm", "CT", "CP", "J", "eta", "tip_mach", "nogo_side", "source")



@dataclass
class StepTable:
    """Exact-BEM evaluation of a schedule (SI arrays, one entry per step)."""

    rpm: np.ndarray
    pitch: np.ndarray  # collective offset [rad]
    beta75: np.ndarray  # blade angle at 75 % radius [rad]
    thrust: np.ndarray
    power: np.ndarray
    torque: np.ndarray
    CT: np.ndarray
    CP: np.ndarray
    J: np.ndarray
    eta: np.ndarray
    tip_mach: np.ndarray
    status: np.ndarray
    alpha_trusted: np.ndarray  # bool per step: every section inside its trusted range
    nogo_side: list[str]
    nlp_power: np.ndarray  # smooth-model power at the NLP solution [W]
    nlp_pitch: np.ndarray  # NLP pitch [rad]
    power_at_nlp_pitch: np.ndarray  # exact BEM power at the NLP's rpm AND pitch [W]
    nlp_rpm: np.ndarray  # NLP rpm (``rpm`` differs where the exact-BEM polish moved it)
    #: bool per step: the re-trim met the thrust (:func:`retrim`); where False the thrust
    #: check of the run (``result.py``, THRUST_RTOL) reports the step
    trim_converged: np.ndarray
    #: per step, the stages that decided the row (the CSV's ``source`` column:
    #: :mod:`propsched.schedule.run`, docs/reference/file-formats.md)
    source: list[str]

    def energy(self, dt) -> float:
        """Mission energy sum P_i dt_i [J] (Eq. 21)."""
        return float(np.sum(self.power * np.asarray(dt)))


def take_rows(table: StepTable, other: StepTable, take) -> StepTable:
    """``table`` with the rows (steps) where ``take`` is true taken from ``other``."""
    take = np.asarray(take, dtype=bool)
    out = {}
    for f in fields(StepTable):
        a, b = getattr(table, f.name), getattr(other, f.name)
        if isinstance(a, np.ndarray):
            out[f.name] = np.where(take.reshape(-1, *([1] * (a.ndim - 1))), b, a)
        else:
            out[f.name] = [y if t else x for x, y, t in zip(a, b, take, strict=True)]
    return StepTable(**out)


def retrim(rotor, mission, rpm, pitch0, rtol: float = 1e-9, first=None):
    """Numpy BEM result with the pitch re-trimmed from the guess ``pitch0`` so that the
    thrust equals the mission's: :func:`propsched.bem.trim_pitch` (the one bracketed trim)
    inside ``pitch0 +- RETRIM_SPAN_RAD``, on the steps whose thrust is off by more than
    ``rtol`` only. Returns ``(pitch, BEMResult, converged)``; ``converged`` is False where no
    pitch in the bracket meets the thrust to ``rtol`` (the pitch and result there are the
    trim's best effort: the caller decides). ``first``: the BEM result at ``(rpm, pitch0)``
    if already known."""
    v, alt = mission.velocity_mps, mission.altitude_m
    target = np.asarray(mission.thrust_N, dtype=float)
    pitch = np.array(pitch0, dtype=float)
    res = first if first is not None else analyze(rotor, Operating.flight(v, rpm, alt),
                                                  pitch[None, :])
    converged = np.abs(res.thrust[0] - target) <= rtol * target
    todo = np.flatnonzero(~converged)
    if todo.size == 0:
        return pitch, res, converged
    res = res.take(([0],))  # a copy (fancy index): ``first`` stays as it was
    guess = pitch[todo]
    tr = trim_pitch(rotor, Operating.flight(v[todo], rpm[todo], alt[todo]), target[todo],
                    pitch_bounds=(guess - RETRIM_SPAN_RAD, guess + RETRIM_SPAN_RAD),
                    rtol=rtol, xtol=RETRIM_XTOL_RAD, pitch_guess=guess[None, :],
                    first_step=RETRIM_FIRST_STEP_RAD)
    res.put((0, todo), tr.result.take(0))
    pitch[todo], converged[todo] = tr.pitch[0], tr.converged[0]
    return pitch, res, converged


def evaluate(problem, sol, sides=None, rpm=None, pitch0=None,
             at_nlp: StepTable | None = None, source=None, known_rows=()) -> StepTable:
    """Exact numpy BEM at the NLP solution ``sol`` of ``problem`` (a ModeProblem), or at the
    per-step ``rpm`` (with the pitch re-trimmed from ``pitch0``) that the exact-BEM polish
    (:mod:`propsched.schedule.polish`) found from it; the ``nlp_*`` and
    ``power_at_nlp_pitch`` fields always describe the NLP's own solution (taken from
    ``at_nlp``, this function's table at ``sol``, when given). ``source``: per step, where
    the row came from (default ``nlp``). With ``at_nlp``, the steps whose ``rpm`` and
    ``pitch0`` are the NLP's own, or those of a table of ``known_rows`` (``(rpm, pitch0,
    table)`` triples: earlier tables of the same problem and the inputs they were evaluated
    at), are taken from it, not analysed and re-trimmed again (:func:`_known_rows`)."""
    m = problem.mission
    if at_nlp is not None and rpm is not None and pitch0 is not None:
        return _known_rows(problem, sol, sides, np.asarray(rpm, dtype=float),
                           np.asarray(pitch0, dtype=float), at_nlp, source, known_rows)
    at_sol = None if at_nlp is not None else analyze(
        problem.rotor, Operating.flight(m.velocity_mps, sol.rpm, m.altitude_m),
        sol.pitch[None, :])
    same_power = at_nlp.power_at_nlp_pitch if at_nlp is not None else at_sol.power[0]
    own = rpm is None and pitch0 is None  # the NLP's schedule: the retrim starts from at_sol
    rpm = sol.rpm if rpm is None else np.asarray(rpm, dtype=float)
    pitch0 = sol.pitch if pitch0 is None else np.asarray(pitch0, dtype=float)
    pitch, res, trimmed = retrim(problem.rotor, m, rpm, pitch0, first=at_sol if own else None)
    side_var = sides if sides is not None else ["free"] * problem.n_var
    return StepTable(
        rpm=np.array(rpm, dtype=float), pitch=pitch, beta75=pitch + problem.twist75,
        thrust=res.thrust[0], power=res.power[0], torque=res.torque[0], CT=res.CT[0],
        CP=res.CP[0], J=res.J[0], eta=res.eta[0], tip_mach=res.tip_mach[0],
        status=res.status[0], alpha_trusted=res.alpha_trusted[0].all(axis=-1),
        nogo_side=[side_var[k] for k in problem.var_of_step], nlp_power=sol.power.copy(),
        nlp_pitch=sol.pitch.copy(), power_at_nlp_pitch=same_power.copy(),
        nlp_rpm=sol.rpm.copy(), trim_converged=trimmed,
        source=list(source) if source is not None else ["nlp"] * m.n_steps)


#: the StepTable fields of the exact BEM at a step's rpm and re-trimmed pitch
_EXACT_FIELDS = ("rpm", "pitch", "beta75", "thrust", "power", "torque", "CT", "CP", "J", "eta",
                 "tip_mach", "status", "alpha_trusted", "trim_converged")


def _known_rows(problem, sol, sides, rpm, pitch0, at_nlp: StepTable, source,
                known_rows=()) -> StepTable:
    """:func:`evaluate` at ``rpm`` with the pitch re-trimmed from ``pitch0`` (e.g. a polished
    schedule), given ``at_nlp``, its table at ``sol``, and ``known_rows``: a step whose
    ``rpm`` and ``pitch0`` are exactly the NLP's (``sol.rpm``, ``sol.pitch``: the polish left
    it where it was), or exactly those a table of ``known_rows`` was evaluated at (e.g. a
    variable the polish took from an earlier polish), gets that table's row: the same
    analysis from the same guess followed by the same re-trim (each step's :func:`retrim` is
    element by element independent of the others). Only the other steps are analysed and
    re-trimmed."""
    m = problem.mission
    out = {name: np.array(getattr(at_nlp, name)) for name in _EXACT_FIELDS}
    todo = np.ones(rpm.size, dtype=bool)
    for rpm_k, pitch_k, table in ((sol.rpm, sol.pitch, at_nlp), *known_rows):
        hit = todo & (rpm == rpm_k) & (pitch0 == pitch_k)
        for name in _EXACT_FIELDS:
            out[name][hit] = getattr(table, name)[hit]
        todo &= ~hit
    rows = np.flatnonzero(todo)
    if rows.size:
        sub = m.flight_of(rows)
        pitch, res, trimmed = retrim(problem.rotor, sub, rpm[rows], pitch0[rows])
        out["rpm"][rows], out["pitch"][rows] = rpm[rows], pitch
        out["beta75"][rows] = pitch + problem.twist75
        for name in ("thrust", "power", "torque", "CT", "CP", "J", "eta", "tip_mach", "status"):
            out[name][rows] = getattr(res, name)[0]
        out["alpha_trusted"][rows] = res.alpha_trusted[0].all(axis=-1)
        out["trim_converged"][rows] = trimmed
    side_var = sides if sides is not None else ["free"] * problem.n_var
    return StepTable(**out, nogo_side=[side_var[k] for k in problem.var_of_step],
                     nlp_power=sol.power.copy(), nlp_pitch=sol.pitch.copy(),
                     power_at_nlp_pitch=at_nlp.power_at_nlp_pitch.copy(),
                     nlp_rpm=sol.rpm.copy(),
                     source=list(source) if source is not None else ["nlp"] * m.n_steps)


def fixed_table(rotor, mission, rpm, pitch0, twist75_rad: float, reachable) -> StepTable:
    """Exact BEM at a fixed per-step ``rpm``, the pitch re-trimmed from ``pitch0`` to the
    thrust where ``reachable`` (elsewhere the BEM at ``pitch0``); the ``nlp_*`` fields repeat
    the exact values (no NLP decided this schedule)."""
    rpm = np.asarray(rpm, dtype=float)
    pitch, res, trimmed = retrim(rotor, mission, rpm, pitch0)
    if not np.all(reachable):
        at0 = analyze(rotor, Operating.flight(mission.velocity_mps, rpm, mission.altitude_m),
                      np.asarray(pitch0, dtype=float)[None, :])
        keep = np.asarray(reachable)
        pitch = np.where(keep, pitch, pitch0)
        for name in ("thrust", "power", "torque", "CT", "CP", "J", "eta", "tip_mach", "status"):
            getattr(res, name)[0] = np.where(keep, getattr(res, name)[0], getattr(at0, name)[0])
        res.alpha_trusted[0] = np.where(keep[:, None], res.alpha_trusted[0],
                                        at0.alpha_trusted[0])
    return StepTable(
        rpm=rpm.copy(), pitch=pitch, beta75=pitch + twist75_rad, thrust=res.thrust[0],
        power=res.power[0], torque=res.torque[0], CT=res.CT[0], CP=res.CP[0], J=res.J[0],
        eta=res.eta[0], tip_mach=res.tip_mach[0], status=res.status[0],
        alpha_trusted=res.alpha_trusted[0].all(axis=-1), nogo_side=["fixed"] * rpm.size,
        nlp_power=res.power[0].copy(), nlp_pitch=pitch.copy(),
        power_at_nlp_pitch=res.power[0].copy(), nlp_rpm=rpm.copy(),
        trim_converged=trimmed & np.asarray(reachable, dtype=bool), source=["fixed"] * rpm.size)


def table_frame(mission, table: StepTable, rpm_level=None, powertrain=None):
    """The schedule CSV as a pandas DataFrame (rpm, deg and kW at this edge); with a
    ``powertrain``, its columns after :data:`COLUMNS`
    (:func:`powertrain_columns`); ``rpm_level`` (N,): the level of
    every step of a fixed-level schedule, a last column ``rpm_level``."""
    import pandas as pd

    frame = pd.DataFrame({
        "step": mission.step,
        "phase": mission.phase,
        "altitude_m": np.round(mission.altitude_m, 2),
        "velocity_mps": np.round(mission.velocity_mps, 3),
        "thrust_N": np.round(mission.thrust_N, 2),
        "rpm": np.round(table.rpm, 2),
        "beta75_deg": np.round(np.degrees(table.beta75), 4),
        "power_kW": np.round(table.power / 1e3, 4),
        "torque_Nm": np.round(table.torque, 3),
        "CT": np.round(table.CT, 6),
        "CP": np.round(table.CP, 6),
        "J": np.round(table.J, 6),
        "eta": np.round(table.eta, 6),
        "tip_mach": np.round(table.tip_mach, 5),
        "nogo_side": table.nogo_side,
        "source": table.source,
    }, columns=list(COLUMNS))
    if powertrain is not None:
        frame = frame.assign(**powertrain_columns(powertrain, mission, table))
    if rpm_level is not None:
        frame["rpm_level"] = np.asarray(rpm_level, dtype=str)
    return frame


def powertrain_columns(powertrain, mission, table) -> dict[str, np.ndarray]:
    """The powertrain columns of one schedule CSV (engine / motor shaft side; rpm, N m, kW)."""
    op = powertrain.operating_point(table.rpm, table.power, mission.altitude_m,
                                    mission.velocity_mps)
    out = {"engine_rpm": np.round(op["rpm"], 2),
           "engine_torque_Nm": np.round(op["torque_Nm"], 3),
           "engine_power_kW": np.round(op["power_W"] / 1e3, 4)}
    if powertrain.kind == "electric":
        out["powertrain_efficiency"] = np.round(op["efficiency"], 6)
        out["electric_power_kW"] = np.round(op["consumption"] / 1e3, 4)
    else:
        out["sfc_kg_per_kWh"] = np.round(op["sfc_kg_per_Ws"] * 3.6e6, 6)
        out["fuel_flow_kgps"] = np.round(op["consumption"], 7)
    out["powertrain_limits_ok"] = ~powertrain.violations(table.rpm, table.power, LIMIT_RTOL)
    return out


def write_schedule_csv(path, mission, table: StepTable, rpm_level=None,
                       powertrain=None) -> None:
    write_csv_atomic(path, table_frame(mission, table, rpm_level, powertrain))


def check_table(table: StepTable, mission) -> list[str]:
    """Warnings about the exact-BEM evaluation (status not OK); a missed thrust is a failure
    (:meth:`propsched.schedule.result.ScheduleResult.check_failures`)."""
    bad = np.flatnonzero(table.status != 0)
    if not bad.size:
        return []
    return ["exact BEM status not ok at step(s) "
            + ", ".join(f"{mission.step[i]} ({STATUS_TEXT.get(int(table.status[i]))})"
                        for i in bad[:5])]


def economy_percent(e_multi: float, e_three: float) -> float:
    """Eq. 22: (E_multi - E_3) / E_3 x 100 (negative = multi saves energy)."""
    return 100.0 * (e_multi - e_three) / e_three


def per_step_difference_percent(p_multi, p_three) -> np.ndarray:
    """Per-step power difference (P_multi - P_3) / P_3 x 100 (Figs. 17 and 24)."""
    return 100.0 * (np.asarray(p_multi) - np.asarray(p_three)) / np.asarray(p_three)


def kwh(energy_j: float) -> float:
    """J -> kWh."""
    return energy_j / 3.6e6
