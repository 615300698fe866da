"""A design study from typed settings to its output folder: :class:`DesignSettings` (validated
on construction; with ``resume`` the unset ones come from the checkpointed study),
:func:`run_design` (the runs) and :func:`write_outputs` (pareto.csv, evaluations.csv,
hypervolume.csv, design.json, summary.json). The figures are :mod:`propsched.design.plots`,
drawn from the :class:`StudyOutputs` this returns."""

from __future__ import annotations

import numbers
import time
from contextlib import ExitStack
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import numpy as np
import pandas as pd

from propsched import runtime
from propsched.config import current as current_config
from propsched.design import checkpoint as ckpt
from propsched.design.feasibility import feasibility_report
from propsched.design.front import (
    hypervolume_table,
    merged_front,
    paper_design_variables,
    propeller_from_row,
    row_evaluation,
    select,
)
from propsched.design.operating import envelope_from_requirements
from propsched.design.problem import (
    DesignProblem,
    Evaluation,
    candidate_rows,
    database_levels,
)
from propsched.design.requirements import Requirements
from propsched.design.structural import StructuralChecks, with_structure
from propsched.design.study import ALGORITHM_LABEL, ALGORITHMS, RunResult, run_study
from propsched.errors import UserError
from propsched.geometry import Propeller
from propsched.io import atomic_path, write_json_atomic
from propsched.polars import load_database

#: the settings that define a study (and are stored with its checkpoints)
STUDY_KEYS = ("algorithms", "seeds", "pop", "gen", "seed")
#: largest study settings (a population of 1e9 ran out of memory after minutes)
STUDY_LIMITS = {"seeds": 1000, "pop": 10_000, "gen": 100_000, "workers": 1024}


@dataclass(frozen=True)
class DesignSettings:
    """Options of one design study (the ``design`` command's), checked on construction.

    ``algorithms``: names from :data:`propsched.design.study.ALGORITHMS`; run r of each uses
    seed ``seed + r`` for ``seeds`` runs; ``pop`` x ``gen`` per run; ``workers``/``scheduler``
    the engine; ``resume`` continues the checkpointed study; ``pick`` the selection rule
    (:func:`propsched.design.front.select`); ``requirements`` the requirements file (None:
    the paper's)."""

    algorithms: tuple[str, ...] = ALGORITHMS
    seeds: int = 5
    pop: int = 100
    gen: int = 100
    seed: int = 0
    workers: int = 1
    scheduler: str | None = None
    resume: bool = False
    pick: str | None = None
    requirements: str | None = None

    def check_pick(self, objectives) -> None:
        """Reject a ``pick`` that cannot select now, not after the runs: weights that do not
        fit the objectives, or a row index that is not a whole number or that no front of
        this study can have (at most one row per evaluation); the row is checked against
        the front itself when the study ends, before any file is written."""
        if self.pick is None:
            return
        text = str(self.pick).strip()
        if "," in text:
            select(pd.DataFrame({c: [1.0] for c in objectives}), self.pick, objectives)
            return
        try:
            row = int(text)
        except ValueError:
            raise UserError(f"pick must be weights 'W1,W2,...' or a pareto.csv row index, "
                            f"got {self.pick!r}", parameters=("pick",),
                            value=self.pick) from None
        most = self.pop * self.gen * self.seeds * len(self.algorithms)
        if not 0 <= row < most:
            raise UserError(f"pick row {row}: this study's front has fewer than {most} "
                            "rows; give a row of its pareto.csv (0, 1, ...) or weights",
                            parameters=("pick",), value=self.pick)

    def __post_init__(self):
        if not self.algorithms:
            raise UserError("algorithms is empty; give e.g. nsga2,agemoea,smsemoa",
                            parameters=("algorithms",), value=self.algorithms)
        for name in self.algorithms:
            if name not in ALGORITHMS:
                raise UserError(f"unknown algorithm {name!r} in algorithms; choose from "
                                f"{', '.join(ALGORITHMS)}", parameters=("algorithms",),
                                value=self.algorithms)
        for option, value, lo in (("seeds", self.seeds, 1), ("pop", self.pop, 4),
                                  ("gen", self.gen, 1), ("workers", self.workers, 1),
                                  ("seed", self.seed, 0)):
            if not isinstance(value, numbers.Integral) or isinstance(value, bool):
                raise UserError(f"{option} must be a whole number, got {value!r}",
                                parameters=(option,), value=value)
            if value < lo:
                raise UserError(f"{option} must be at least {lo}, got {value}",
                                parameters=(option,), value=value)
            if value > STUDY_LIMITS.get(option, value):  # a typo, or a study exhausting memory
                raise UserError(f"{option} {value} is above the limit {STUDY_LIMITS[option]}",
                                parameters=(option,), value=value)

    @classmethod
    def resolve(cls, out: str | Path, study: dict | None = None, **given) -> DesignSettings:
        """Settings from ``given`` options, where None means unset: unset study options
        (:data:`STUDY_KEYS`) take the requirements' ``[study]`` values (``study``), else
        the class defaults, or with ``resume=True`` the values of the study checkpointed in
        ``out`` (given ones must then equal those; the checkpoint folder checks that when
        the study starts)."""
        base = {f.name: f.default for f in fields(cls)}
        base.update(study or {})
        if given.get("resume"):
            saved = ckpt.read_study(Path(out) / ckpt.FOLDER)["settings"]
            base.update({k: saved[k] for k in STUDY_KEYS if k in saved})
        base.update({k: v for k, v in given.items() if v is not None})
        base["algorithms"] = tuple(base["algorithms"])
        return cls(**base)

    def options(self) -> dict:
        """The settings as summary.json records them."""
        out = asdict(self)
        out["algorithms"] = ",".join(self.algorithms)
        return out


def run_design(settings: DesignSettings, out: str | Path, show_progress: bool = True,
               requirements: Requirements | None = None) -> tuple[list[RunResult], float]:
    """All runs of the study, checkpointed in ``out/checkpoints``; returns the runs and the
    wall time [s]. ``requirements``: the aircraft's (mission arrays loaded; None: the
    paper's)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"out {out} exists and is not a folder", parameters=("out",),
                        value=str(out))
    db = load_database()  # fail early with the database's own message
    if requirements is not None:  # and on unknown airfoils
        for k, names in enumerate(requirements.airfoils):
            candidate_rows(requirements, db, k, names)
    if current_config().reynolds == "flight":
        # the polar levels of Reynolds-dependent polars, made once per process at the first
        # evaluation: made here, before local workers are forked, they inherit them, and so
        # do this process's outputs (which evaluate the front designs again)
        database_levels(db)
    t0 = time.perf_counter()
    runs = run_study(settings.algorithms, settings.seeds, settings.pop, settings.gen,
                     settings.seed, settings.workers, show_progress,
                     scheduler=settings.scheduler, checkpoint_dir=out / ckpt.FOLDER,
                     resume=settings.resume, requirements=requirements,
                     requirements_file=settings.requirements)
    return runs, time.perf_counter() - t0


@dataclass
class StudyOutputs:
    """What :func:`write_outputs` wrote and what the figures are drawn from."""

    summary: dict
    problem: DesignProblem
    runs: list[RunResult]
    finals: pd.DataFrame  # final populations of all runs
    front: pd.DataFrame  # merged front, the rows of pareto.csv
    selected_row: int
    propeller: Propeller  # the selected design (design.json)
    paper_evaluation: Evaluation | None  # paper requirements: the bundled paper propeller


def write_outputs(runs: list[RunResult], out: Path, *, pick: str | None = None,
                  wall_seconds: float | None = None,
                  settings: DesignSettings | None = None,
                  requirements: Requirements | None = None,
                  workers: int = 1) -> StudyOutputs:
    """Write pareto.csv, evaluations.csv, hypervolume.csv, design.json and summary.json of a
    finished study (``requirements``: as given to :func:`run_design`). ``workers`` > 1: the
    front designs' re-evaluation and structure (:func:`front_jobs`) are shared with
    ``workers - 1`` forked children of this process (Linux; the caller decides), the same
    files."""
    out = Path(out)
    problem = DesignProblem(requirements)
    objectives = list(problem.objective_names)
    evals = pd.concat([r.evaluations for r in runs], ignore_index=True)
    finals = pd.concat([r.final for r in runs], ignore_index=True)
    front = merged_front(evals, problem)
    feasibility = feasibility_report(evals, problem.constraints)
    if not len(front):
        raise UserError(f"no feasible design found: {feasibility['warning']}")
    row, rule = select(front, pick, objectives)  # before writing: no partial output
    out.mkdir(parents=True, exist_ok=True)
    fmt = "%.10g"
    with ExitStack() as stack:  # leaving early (an error) stops the children
        jobs = [stack.enter_context(j) for j in
                front_jobs(problem, front, workers, paper=requirements is None)]
        write_csv_atomic_fmt(out / "evaluations.csv", evals, fmt)  # while the children work
        front_evs, structure, paper_ev = joined_front_jobs([j.result() for j in jobs])
    front = front.copy()
    for c in STRUCTURE_COLUMNS:
        front[c] = structure[c]
    with_index = front.copy()
    with_index.insert(0, "row", np.arange(len(front)))
    write_csv_atomic_fmt(out / "pareto.csv", with_index, fmt)
    hv = hypervolume_table(runs, front, objectives) if len(front) else pd.DataFrame()
    if len(hv):
        write_csv_atomic_fmt(out / "hypervolume.csv", hv, fmt)
    prop, _ = propeller_from_row(problem, front.iloc[row], "propsched design study selection",
                                 {"selection": rule, "pareto_row": row}, front_evs[row])
    # the aircraft's envelope travels with the propeller (campbell and schedule defaults)
    # ... and so does the transition setting of the polars it was designed with
    prop = replace(prop, operating=envelope_from_requirements(problem.req),
                   ncrit=problem.db.ncrit)
    prop = with_structure(problem.req, prop)  # every design.json carries its structure
    prop.save(out / "design.json")
    summary = {
        "requirements": problem.req.source,
        "aircraft": problem.req.name,
        "propellers": problem.req.propellers,
        "objectives": objectives,
        "constraints": list(problem.constraints),
        "algorithms": sorted({r.algorithm for r in runs}, key=ALGORITHMS.index),
        "algorithm_labels": ALGORITHM_LABEL,
        "seeds": sorted({r.seed for r in runs}),
        "n_evaluations": len(evals),
        "n_feasible_evaluations": int(evals["feasible"].sum()),
        "feasibility": feasibility,
        "n_pareto": len(front),
        "wall_seconds": None if wall_seconds is None else round(wall_seconds, 2),
        "run_seconds": {f"{r.algorithm}/{r.seed}": round(r.seconds, 2) for r in runs},
        "hypervolume_normalisation": None if not len(hv) else {
            "ideal": hv.attrs["ideal_kW"], "nadir": hv.attrs["nadir_kW"],
            "reference_point": [1.1] * len(objectives)},
        "selected_row": row,
        "selection_rule": rule,
        "selected": {c: float(front.iloc[row][c]) for c in objectives},
    }
    if requirements is None:  # the paper's problem: compare with the paper's propeller
        paper_X = paper_design_variables(problem)
        F = front[objectives].to_numpy()
        pf = paper_ev.objectives[0] / 1e3
        dominating = int(np.sum(np.all(F <= pf, axis=1))) if np.all(np.isfinite(pf)) else None
        summary["paper_propeller"] = {
            "variables": [int(v) for v in paper_X[0]],
            **{c: float(v) for c, v in zip(objectives, pf, strict=True)},
            "feasible": bool(paper_ev.feasible[0]),
            "violated": [c for c, g in zip(problem.constraints, paper_ev.G[0], strict=True)
                         if g > 0],
            "front_designs_weakly_dominating_it": dominating,
        }
    if problem.margin is not None:
        summary["structure"] = structural_agreement(problem, front, front_evs)
    if settings is not None:
        summary["options"] = settings.options()
    write_json_atomic(out / "summary.json", summary)
    return StudyOutputs(summary, problem, runs, finals, front, row, prop, paper_ev)


#: pareto.csv columns of each front design's structure (:mod:`propsched.design.structural`)
STRUCTURE_COLUMNS = ("flap1_per_rev", "edge1_per_rev", "torsion1_per_rev",
                     "root_stress_margin", "shank_diameter_mm")


def front_jobs(problem: DesignProblem, front: pd.DataFrame, workers: int = 1,
               paper: bool = False) -> list[runtime.Forked]:
    """The front designs' re-evaluation and structure (:func:`front_share`) in contiguous
    shares of the rows, the paper propeller (``paper``) with the last share: the first share
    runs in this process when its ``result()`` is asked for, each other one in a child forked
    now (``workers`` shares at most). A design's re-evaluation
    (:func:`propsched.design.front.row_evaluation`) gives the bits of its evaluation in the
    study, and its structure is one beam per design, so the shares give the results of one
    process; join the ``result()`` values,
    in order, with :func:`joined_front_jobs`."""
    n = len(front)
    shares = np.array_split(np.arange(n), max(1, min(workers, n + int(paper))))
    return [runtime.Forked(front_share, problem, front, share, paper and k == len(shares) - 1,
                           fork=k > 0) for k, share in enumerate(shares)]


def front_share(problem: DesignProblem, front: pd.DataFrame, rows, paper: bool):
    """Rows ``rows`` of ``front`` each re-evaluated on its own
    (:func:`propsched.design.front.row_evaluation`), their :data:`STRUCTURE_COLUMNS` (each
    design's first flap, edge and torsion frequency per rev at its design-point rpm, root
    stress margin and shank diameter: :class:`StructuralChecks`) and, with ``paper``, the
    paper propeller's evaluation (else None)."""
    evs = [row_evaluation(problem, front.iloc[k]) for k in rows]
    props = [propeller_from_row(problem, front.iloc[k], "front design", {}, ev)[0]
             for k, ev in zip(rows, evs, strict=True)]
    rpm = front[f"rpm_{problem.dp.name}"].to_numpy(dtype=float)[rows]
    cols = StructuralChecks(problem.req).evaluate(props, rpm)
    paper_ev = problem.evaluate_batch(paper_design_variables(problem)) if paper else None
    return evs, {c: cols[c] for c in STRUCTURE_COLUMNS}, paper_ev


def joined_front_jobs(parts):
    """The :func:`front_share` results of :func:`front_jobs` joined: every front row's
    evaluation, the structure columns over the front, the paper propeller's evaluation."""
    evs = [ev for part in parts for ev in part[0]]
    structure = {c: np.concatenate([part[1][c] for part in parts]) for c in STRUCTURE_COLUMNS}
    paper = next((part[2] for part in parts if part[2] is not None), None)
    return evs, structure, paper


def structural_agreement(problem: DesignProblem, front: pd.DataFrame,
                         evaluations=None) -> dict:
    """The reduced ``nogo`` constraint against the full Campbell sweep on the front designs
    (:func:`propsched.design.margin.NogoMargin.full_check`); ``evaluations``: the rows'
    :func:`propsched.design.front.row_evaluation` if already made."""
    spec = problem.req.structure
    rows = []
    t0 = time.perf_counter()
    for k in range(len(front)):
        prop, _ = propeller_from_row(problem, front.iloc[k], "front design", {},
                                     None if evaluations is None else evaluations[k])
        prop = replace(prop, shank=spec.shank)
        full = problem.margin.full_check(prop)
        reduced_clear = bool(front.iloc[k]["g_nogo"] <= 0)
        rows.append({"row": k, "reduced_g": float(front.iloc[k]["g_nogo"]),
                     "reduced_clear": reduced_clear, **full,
                     "agree": reduced_clear == full["clear"]})
    seconds = time.perf_counter() - t0
    return {"keep_clear_rpm": list(spec.keep_clear_rpm), "margin": spec.margin,
            "orders": spec.orders, "elements": spec.elements,
            "rpm_samples": spec.rpm_samples, "n_front": len(rows),
            "n_agree": sum(r["agree"] for r in rows),
            "full_sweep_seconds_per_design": round(seconds / max(len(rows), 1), 3),
            "front": rows}


def write_csv_atomic_fmt(path, frame: pd.DataFrame, float_format: str) -> None:
    """Atomic CSV with a fixed float format (byte-identical for identical results)."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False, float_format=float_format)
