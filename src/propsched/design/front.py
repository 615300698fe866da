"""The merged Pareto front of a design study and what is read off it: hypervolumes, the
selected design (``--pick``) and its propeller (see :mod:`propsched.design.study` for the
rules)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from pymoo.indicators.hv import HV
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from propsched.design.problem import STATION_T
from propsched.design.study import RunResult
from propsched.errors import UserError
from propsched.geometry import AirfoilStation, Propeller, load_propeller


def nondominated(F: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of F (minimisation)."""
    if len(F) == 0:
        return np.zeros(0, dtype=int)
    return np.sort(NonDominatedSorting().do(F, only_non_dominated_front=True))


def variable_columns(problem) -> list[str]:
    """The evaluation-table columns of the 8 design variables."""
    return ["x1_polar", "x2_polar", "x3_polar", "x4_polar", "diameter_mm", "blades",
            "hub_ratio", f"rpm_{problem.dp.name}"]


def merged_front(evals: pd.DataFrame, problem) -> pd.DataFrame:
    """Non-dominated feasible designs of all evaluations (distinct variable vectors), sorted
    by the objectives in order; the first evaluation that found each is kept (algorithm,
    seed, generation). With mission search "points" (:mod:`propsched.design.problem`) the
    point-objective pick is a row too (:func:`point_objective_pick`)."""
    objectives = list(problem.objective_names)
    feas = evals[evals["feasible"]].drop_duplicates(subset=variable_columns(problem),
                                                    keep="first")
    F = feas[objectives].to_numpy()
    front = feas.iloc[nondominated(F)]
    if getattr(problem, "mission_for_pick", False):
        pick = point_objective_pick(evals, problem)
        if pick is not None and not _contains(front, pick, variable_columns(problem)):
            front = pd.concat([front, pick])
    front = front.sort_values(objectives, kind="mergesort")
    return front.reset_index(drop=True)


def point_objective_pick(evals: pd.DataFrame, problem) -> pd.DataFrame | None:
    """The design the study without the mission selects (the nearest-ideal design of the
    front of the point objectives over the designs meeting the search constraints), one
    row, if its mission thrusts are reachable (finite energy estimate), else None. It joins
    the merged front of a mission search "points" even where a min-power trim leaves the
    trusted range (the scheduler keeps every section trusted and may still fly it): the
    lowest-energy pick is then never a design of higher estimated energy than the
    point-objective pick, and a study whose paper pick flies the mission always has a pick
    (issue 21: seed 4, 5 of docs/guide/baselines.md)."""
    names = [problem.constraints[k] for k in problem.search_constraints]
    points = [problem.objective_names[k] for k in problem.search_objectives]
    ok = (evals[[f"g_{c}" for c in names]].to_numpy() <= 0.0).all(axis=1)
    feas = evals[ok].drop_duplicates(subset=variable_columns(problem), keep="first")
    if not len(feas):
        return None
    front = feas.iloc[nondominated(feas[points].to_numpy())]
    front = front.sort_values(points, kind="mergesort").reset_index(drop=True)
    row, _ = select(front, None, points)
    energy = mission_energy_column(problem.objective_names)
    return front.iloc[[row]] if np.isfinite(front.iloc[row][energy]) else None


def _contains(frame: pd.DataFrame, row: pd.DataFrame, columns) -> bool:
    return bool((frame[columns].to_numpy() == row[columns].to_numpy()).all(axis=1).any())


def normalise(F, ideal, nadir):
    span = np.where(nadir - ideal > 0, nadir - ideal, 1.0)
    return (F - ideal) / span


def hypervolume_table(runs: list[RunResult], front: pd.DataFrame,
                      objectives) -> pd.DataFrame:
    """Hypervolume of each run's final population and archive, normalised objectives."""
    objectives = list(objectives)
    Fm = front[objectives].to_numpy()
    ideal, nadir = Fm.min(axis=0), Fm.max(axis=0)
    hv = HV(ref_point=np.full(len(objectives), 1.1))
    rows = []
    for run in runs:
        row = {"algorithm": run.algorithm, "seed": run.seed}
        for label, frame in (("final", run.final), ("archive", run.evaluations)):
            f = frame[frame["feasible"]][objectives].to_numpy()
            row[f"n_feasible_{label}"] = len(f)
            row[f"hv_{label}"] = float(hv(normalise(f, ideal, nadir))) if len(f) else 0.0
        row["n_eval"] = run.n_eval
        row["seconds"] = round(run.seconds, 2)
        rows.append(row)
    table = pd.DataFrame(rows)
    table.attrs["ideal_kW"] = ideal.tolist()
    table.attrs["nadir_kW"] = nadir.tolist()
    return table


def mission_energy_column(objectives) -> str | None:
    """The mission objective (``E_<name>_kWh`` shaft energy, ``B_<name>_kWh`` battery energy
    or ``F_<name>_kg`` fuel: :attr:`~propsched.design.requirements.MissionObjective.column`,
    last by :attr:`~propsched.design.requirements.Requirements.objective_names`), if any."""
    last = list(objectives)[-1] if len(objectives) else ""
    ok = (last[:2] in ("E_", "B_") and last.endswith("_kWh")) or (
        last.startswith("F_") and last.endswith("_kg"))
    return last if ok else None


def select(front: pd.DataFrame, pick: str | None, objectives) -> tuple[int, str]:
    """Row of the selected design and the rule used (see :mod:`propsched.design.study`):
    ``--pick`` weights or row; else, with a mission objective, the front's lowest mission
    energy (the objective the mission stands for: a compromise nearest the ideal point of
    three normalised objectives flew the mission with up to 0.8 % more energy, issue 21);
    else the design nearest the ideal point, equal weights."""
    if len(front) == 0:
        raise UserError("no feasible design found; increase pop/gen or seeds (the "
                        "summary's feasibility section says which constraints bind)",
                        parameters=("pop", "gen", "seeds"))
    objectives = list(objectives)
    n = len(objectives)
    F = front[objectives].to_numpy()
    ideal, nadir = F.min(axis=0), F.max(axis=0)
    weights = np.ones(n)
    energy = mission_energy_column(objectives)
    if pick is None and energy is not None:
        e = front[energy].to_numpy(dtype=float)
        row = int(np.nanargmin(e))
        return row, (f"lowest mission energy {energy} of the merged front, i.e. of every "
                     "feasible design evaluated and, with [mission] search = \"points\", "
                     "the point-objective pick (the flown schedule's energy is within "
                     "~0.2 % of this estimate); --pick W1,..,Wn for the design nearest the "
                     "ideal point instead")
    if pick is not None:
        text = str(pick).strip()
        if "," not in text:
            try:
                row = int(text)
            except ValueError:
                raise UserError(f"pick must be {n} comma-separated weights or a "
                                f"pareto.csv row index, got {pick!r}", parameters=("pick",),
                                value=pick) from None
            if not 0 <= row < len(front):
                raise UserError(f"pick row {row} outside pareto.csv (0..{len(front) - 1})",
                                parameters=("pick",), value=pick)
            return row, f"row {row} of pareto.csv (--pick)"
        try:
            weights = np.array([float(v) for v in text.split(",")])
        except ValueError:
            raise UserError(f"pick weights must be {n} numbers (one per objective: "
                            f"{', '.join(objectives)}), got {pick!r}", parameters=("pick",),
                            value=pick) from None
        if weights.size != n or np.any(weights < 0) or not np.any(weights > 0) or not np.all(
                np.isfinite(weights)):
            raise UserError(f"pick weights must be {n} non-negative numbers (one per "
                            f"objective: {', '.join(objectives)}), got {pick!r}",
                            parameters=("pick",), value=pick)
    d = np.sqrt(np.sum(weights * normalise(F, ideal, nadir) ** 2, axis=1))
    row = int(np.argmin(d))
    rule = (f"nearest the ideal point of the merged front in objectives normalised to "
            f"[0, 1] by its ideal and nadir, weights {', '.join(f'{w:g}' for w in weights)}")
    return row, rule


def row_variables(problem, row: pd.Series) -> np.ndarray:
    """The Eq. 1 variables (1, 8) of one design row (of evaluations.csv or pareto.csv)."""
    rows = np.array([row[[f"x{k}_polar" for k in range(1, 5)]].to_list()], dtype=np.int64)
    X = [*problem.variables_from_rows(rows)[0], row["diameter_mm"], row["blades"],
         round(float(row["hub_ratio"]) * 1000), row[f"rpm_{problem.dp.name}"]]
    return np.array([X], dtype=np.int64)


def row_evaluation(problem, row: pd.Series):
    """One design row re-evaluated on its own (a batch of one design, equal to the bit to
    the row's evaluation in its study's batch)."""
    return problem.evaluate_batch(row_variables(problem, row))


def propeller_from_row(problem, row: pd.Series, name: str, extra: dict, ev=None):
    """The Propeller (JSON-ready) of one design row, re-evaluated (``ev``: its
    :func:`row_evaluation` if already made; the same propeller)."""
    X = row_variables(problem, row)
    if ev is None:
        ev = problem.evaluate_batch(X)
    db = problem.db
    h = float(ev.hub_ratio[0])
    stations = tuple(AirfoilStation(float(h + (1 - h) * t),
                                    airfoil=str(db.airfoil_names[db.polar_airfoil[i]]),
                                    re=float(db.polar_re[i]))
                     for t, i in zip(STATION_T, ev.polar_index[0], strict=True))
    dp = problem.dp
    points = {}
    for k, p in enumerate(problem.off):
        points[p.name] = {"thrust_N": p.thrust, "velocity_mps": p.velocity,
                          "altitude_m": p.altitude, "rpm": float(ev.point_rpm[0, k]),
                          "pitch_deg": float(np.degrees(ev.point_pitch[0, k])),
                          f"P_{p.label}_kW": float(ev.point_power[0, k] / 1e3)}
    design = {
        "method": "propsched design study (Oliveira et al. 2025 Eq. 1), Adkins-Liebeck MIL",
        "requirements": problem.req.source,
        "variables": {k: int(v) for k, v in zip(
            ["x1_polar_row", "x2_polar_row", "x3_polar_row", "x4_polar_row", "x5_diameter_mm",
             "x6_blades", "x7_hub_permille", "x8_rpm_design"],
            [*ev.polar_index[0], *X[0, 4:]], strict=True)},
        f"P_{dp.label}_kW": float(ev.p_design[0] / 1e3),
        "design_point": {"name": dp.name, "thrust_N": dp.thrust, "velocity_mps": dp.velocity,
                         "altitude_m": dp.altitude, "rpm": float(ev.rpm_design[0])},
        "points": points,
        "station_re_actual": [float(v) for v in ev.station_re[0]],
        "feasible": bool(ev.feasible[0]),
        **extra,
    }
    if problem.req.mission is not None:
        m = problem.req.mission
        design[m.column] = float(ev.mission_energy[0, 0] / m.scale)
    prop = Propeller(name=name, diameter_m=float(ev.diameter[0]), hub_ratio=h,
                     blades=int(ev.blades[0]), stations=stations, r_over_R=ev.r_over_R[0],
                     chord_m=ev.chord[0], twist_rad=ev.twist[0], design=design)
    return prop, ev


def paper_design_variables(problem) -> np.ndarray:
    """The paper's selected propeller as Eq. 1 variables of the paper's problem (its station
    polars at the Re that the bundled propeller's Re iteration chose)."""
    prop = load_propeller(None)
    db = problem.db
    idx = [db.polar_index(s.airfoil, s.re) for s in prop.stations]
    return np.array([[*idx, round(prop.diameter_m * 1000), prop.blades,
                      round(prop.hub_ratio * 1000), round(prop.design["design_point"]["rpm"])]],
                    dtype=np.int64)
