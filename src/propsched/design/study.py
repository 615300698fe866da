"""The design study (paper section 5.2): NSGA-II, AGE-MOEA and SMS-EMOA on Eq. 1 for an
aircraft's requirements (:class:`propsched.design.problem.DesignProblem`), several seeds
each, merged Pareto front, hypervolumes, the selected propeller and the figures
(``python -m propsched design``).

* Algorithms: pymoo's ``NSGA2``, ``AGEMOEA`` and ``SMSEMOA``. The paper's third algorithm,
  AR-MOEA (Tian et al. 2018, an indicator-based MOEA with an adaptive reference set), is not
  in pymoo; SMS-EMOA (Beume et al. 2007, survival by least hypervolume contribution) is the
  indicator-based stand-in.
* Operators as in the algorithms' original references (pymoo defaults): SBX (p = 0.9,
  eta = 15) and polynomial mutation (eta = 20, p = 1/n) on the integer variables as reals,
  rounded back by :class:`pymoo.operators.repair.rounding.RoundingRepair`; integer random
  sampling; duplicates eliminated. Every generated design then goes through the Reynolds
  repair (:class:`propsched.design.problem.ReynoldsRepair`): each station's polar is switched
  to its airfoil's polar at the database Re nearest to the station's actual Re, as the
  paper's section 3.2 describes the algorithm doing; the re_i constraints still check it.
* Run r of algorithm A uses seed ``seed + r``. The (algorithm, seed) runs are independent
  jobs for :func:`propsched.parallel.engine`: in this process (default), ``--workers``
  local processes, or a Dask cluster (``--scheduler local`` or a scheduler address); they
  are merged in a fixed (algorithm, seed) order, so the outputs do not depend on the engine
  or the worker count (tested: serial = process pool = Dask LocalCluster, byte for byte).
  With fewer than two runs per local worker (or one run on Dask) the runs go at once in
  threads of this process and send their populations to the shared workers instead
  (:func:`_population_runs`, :class:`Population`), also byte for byte equal to serial.
* Checkpoints (:mod:`propsched.design.checkpoint`): every run saves its state after every
  generation in ``OUT/checkpoints``; ``--resume`` continues a killed study there and ends
  with byte-identical outputs (tested by interrupting and by SIGKILL). Plain ``.npz``
  arrays, no pickle; that module's docstring explains what is stored and why.
* Merged front: the non-dominated set of all feasible designs evaluated by all runs (the
  archive; distinct variable vectors).
* Hypervolume (pymoo ``HV``): objectives normalised by the ideal and nadir points of the
  merged front, reference point 1.1 x nadir in that scale, for each run's final
  population (feasible, non-dominated) and for its whole archive.
* With a ``[mission]`` table the search is steered by requirements ``[mission] search``
  (:mod:`propsched.design.problem`): ``"points"`` (default) by the point objectives and
  constraints alone, the same designs as the study without the mission (same seeds), the
  mission energy estimated for every design feasible there; ``"objective"`` by the
  energy as a further objective and the mission's flyability as a constraint. Only
  ``"points"`` guarantees a pick no worse (by the estimate) than the point-objective pick
  of the same budget: that pick is one of its candidates
  (:func:`propsched.design.front.point_objective_pick`; issue 21, docs/guide/baselines.md).
* Selection (``--pick``): with a mission objective, default the merged-front design of
  lowest mission energy (:func:`propsched.design.front.select`); without one, the
  merged-front design nearest the ideal point in the normalised objectives (equal
  weights); ``--pick W1,W2,...`` weights the normalised objectives in that distance (one
  per objective); ``--pick N`` takes row N of pareto.csv.
"""


from __future__ import annotations

import copy
import socket
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.algorithms.moo.sms import SMSEMOA
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM
from pymoo.operators.repair.rounding import RoundingRepair
from pymoo.operators.sampling.rnd import IntegerRandomSampling
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from propsched import runtime
from propsched.config import RunConfig, process_config, set_process_config, use
from propsched.config import current as current_config
from propsched.design import checkpoint as ckpt
from propsched.design.problem import DesignProblem, ReynoldsRepair, join_evaluations
from propsched.errors import UserError
from propsched.parallel import engine, shared_value
from propsched.polars import default_database_path

ALGORITHMS = ("nsga2", "agemoea", "smsemoa")
ALGORITHM_LABEL = {"nsga2": "NSGA-II", "agemoea": "AGE-MOEA",
                   "smsemoa": "SMS-EMOA (stand-in for AR-MOEA)"}


def make_algorithm(name: str, pop: int, problem=None):
    """A pymoo algorithm with integer-aware operators (rounding repair) and, given the
    problem, the Reynolds repair (:class:`propsched.design.problem.ReynoldsRepair`) applied
    to every generated design."""
    kw = {"pop_size": pop, "sampling": IntegerRandomSampling(),
          "crossover": SBX(prob=0.9, eta=15, vtype=float, repair=RoundingRepair()),
          "mutation": PM(eta=20, vtype=float, repair=RoundingRepair()),
          "eliminate_duplicates": True}
    if problem is not None:
        kw["repair"] = ReynoldsRepair(problem)
    if name == "nsga2":
        return NSGA2(**kw)
    if name == "agemoea":
        try:  # imported here: pymoo's age module refuses to import without numba
            from pymoo.algorithms.moo import age
        except Exception as exc:  # noqa: BLE001 - pymoo raises a bare Exception without numba
            raise UserError(f"AGE-MOEA needs numba ({exc}); install it or drop agemoea "
                            "from algorithms", parameters=("algorithms",)) from None
        runtime.prepare_numba(age, age.AGEMOEASurvival)  # the on-disk cache, if configured
        return age.AGEMOEA(**kw)
    if name == "smsemoa":
        return SMSEMOA(**kw)
    raise UserError(f"unknown algorithm {name!r}; choose from {', '.join(ALGORITHMS)}")


# ------------------------------------------------------------------------------ tables
def evaluation_frame(problem, ev, **tags) -> pd.DataFrame:
    """One row per evaluated design: tags, decoded variables (x1-x4 as database polar rows),
    each point's power (``P_<label>_kW``), the mission energy (``E_<name>_kWh``, per
    propeller), each off-design point's rpm, pitch and beta75, station Reynolds numbers and
    constraint values (units in the column names)."""
    db = problem.db
    req = problem.req
    idx = ev.polar_index
    cols = {k: np.full(len(ev.X), v) for k, v in tags.items()}
    for k in range(4):
        cols[f"x{k + 1}_polar"] = idx[:, k]
    cols["diameter_mm"] = ev.X[:, 4]
    cols["blades"] = ev.X[:, 5]
    cols["hub_ratio"] = ev.X[:, 6] / 1000.0
    cols[f"rpm_{problem.dp.name}"] = ev.X[:, 7]
    for k in range(4):
        cols[f"airfoil_{k + 1}"] = db.airfoil_names[db.polar_airfoil[idx[:, k]]]
        cols[f"re_polar_{k + 1}"] = db.polar_re[idx[:, k]]
    off = {p.name: k for k, p in enumerate(problem.off)}
    for p in req.points:
        cols[f"P_{p.label}_kW"] = (ev.p_design if p.design else
                                   ev.point_power[:, off[p.name]]) / 1e3
    if req.mission is not None:
        cols[req.mission.column] = ev.mission_energy[:, 0] / req.mission.scale
    for k, p in enumerate(problem.off):
        cols[f"rpm_{p.name}"] = ev.point_rpm[:, k]
        cols[f"pitch_{p.name}_deg"] = np.degrees(ev.point_pitch[:, k])
        cols[f"beta75_{p.name}_deg"] = np.degrees(ev.point_beta75[:, k])
    for k in range(4):
        cols[f"re_station_{k + 1}"] = ev.station_re[:, k]
    for j, name in enumerate(problem.constraints):
        cols[f"g_{name}"] = ev.G[:, j]
    cols["feasible"] = ev.feasible
    return pd.DataFrame(cols)


# ------------------------------------------------------------------------------ one run
@dataclass
class RunResult:
    algorithm: str
    seed: int
    evaluations: pd.DataFrame
    final: pd.DataFrame
    seconds: float
    n_eval: int
    resumed_from: int = 0  # generations restored from a checkpoint
    checkpointed: bool = False  # whether this run wrote checkpoints


@dataclass(frozen=True)
class RunJob:
    """One (algorithm, seed) run as sent to an engine (:mod:`propsched.parallel`)."""

    algorithm: str
    seed: int
    pop: int
    gen: int
    checkpoint_dir: str | None = None  # the study's checkpoint folder
    settings_sha256: str | None = None  # the study's settings hash (checkpoint files)
    database_sha256: str | None = None  # the client's polar database (checked on workers)
    limit_threads: bool = False  # one BLAS thread (worker processes)
    run_config: RunConfig = field(default_factory=RunConfig)  # physics (remote workers too)
    requirements: object = None  # Requirements (None: the paper's)


#: The design problem and the run configuration held by every worker of a
#: population-parallel run (:class:`Population`).
_PROBLEM = "design_problem"
_CONFIG = "run_config"


def _worker_problem():
    set_process_config(shared_value(_CONFIG))
    return shared_value(_PROBLEM)


def _evaluate_block(item):
    """Worker side of :class:`Population`: evaluate a block of designs ``X`` of ``item =
    (X, kept)``, ``kept`` the MIL results the repair kept for them (on whichever worker
    repaired them: :meth:`DesignProblem.kept_mil`)."""
    X, kept = item
    problem = _worker_problem()
    problem.keep_mil(kept)
    return problem.evaluate_batch(X)


def _snap_block(X):
    """Worker side of :class:`Population`: the Reynolds repair of a block of designs, and
    the MIL results it kept for the repaired designs (sent with their evaluation)."""
    problem = _worker_problem()
    X = problem.snap_reynolds(X)
    return X, problem.kept_mil(X)


class Population:
    """One run's per-design work — the evaluation of every population and the Reynolds
    repair of every offspring batch — sent to the workers of an engine
    (:func:`propsched.parallel.engine` with ``shared={_PROBLEM: problem}``) in contiguous
    blocks of designs, the blocks joined in order. A design's evaluation and repair depend
    on that design only (per-design iterations; test_design_study checks the outputs equal
    the serial run's), so a single (algorithm, seed) run uses every worker. A batch costs a
    fixed part (the BEM's sequential trim iterations) plus a part per design, so it is split
    only as far as the idle workers need: into ``ceil(workers / runs)`` blocks, ``runs()``
    being the number of runs sending batches to the same workers at that moment (two blocks
    for one run on two workers; whole batches for three runs); a design alone gives the same
    bits as in a batch, so a block may hold one design.
    ``problem`` is the run's problem: a shallow copy of the workers' one whose batches go to
    the engine (the workers' copy keeps the plain methods)."""

    def __init__(self, eng, workers_problem, workers: int, runs=lambda: 1):
        self.eng, self.workers, self.runs = eng, max(1, workers), runs
        self.problem = copy.copy(workers_problem)
        self.problem.records = []  # this run's archive (the copy would share the list)
        self.problem.evaluate_batch = self.evaluate
        self.problem.snap_reynolds = self.snap
        self._kept: dict = {}  # the last repair's kept MIL results (DesignProblem.kept_mil)

    def _split(self, X):
        X = np.asarray(X)
        blocks = -(-self.workers // max(1, self.runs()))
        return [b for b in np.array_split(X, max(1, min(blocks, len(X)))) if len(b)]

    def evaluate(self, X):
        kept, self._kept = self._kept, {}
        items = []
        for block in self._split(X):
            keys = (row.tobytes() for row in np.asarray(np.rint(block), dtype=np.int64))
            items.append((block, {k: kept[k] for k in keys if k in kept}))
        return join_evaluations(self.eng.map(_evaluate_block, items))

    def snap(self, X, n_iter: int = 3):
        if n_iter != 3:
            raise ValueError("Population.snap: the workers repair with n_iter=3")
        done = self.eng.map(_snap_block, self._split(X))
        for _, kept in done:
            self._kept.update(kept)
        return np.concatenate([x for x, _ in done])


def archived_evaluation(records, X) -> ckpt.ArchivedEvaluation:
    """The evaluations of designs X taken from a run's archive ``records`` (every member of
    a population was evaluated when it was generated, so the final population needs no new
    evaluation: a design's evaluation depends on that design only), rows in X's order."""
    where: dict[bytes, tuple[int, int]] = {}
    for g, ev in enumerate(records):
        for i, row in enumerate(np.asarray(ev.X, dtype=np.int64)):
            where.setdefault(row.tobytes(), (g, i))
    try:
        pos = [where[row.tobytes()] for row in np.asarray(np.rint(X), dtype=np.int64)]
    except KeyError:
        raise RuntimeError("a population member is missing from the run's archive") from None
    return ckpt.ArchivedEvaluation(**{
        k: np.stack([np.asarray(getattr(records[g], k))[i] for g, i in pos])
        for k in ckpt.ARCHIVE_FIELDS})


def run_one(algorithm: str, seed: int, pop: int, gen: int, progress=None, *,
            checkpoint=None, on_generation=None, requirements=None,
            problem=None) -> RunResult:
    """One optimisation run; every evaluation is recorded.

    ``checkpoint`` (:class:`propsched.design.checkpoint.RunCheckpoint`): continue from its
    saved state if it has one, and save the state after every generation.
    ``progress(n)`` is called with the number of finished generations as they finish;
    ``on_generation(algorithm, seed, generation)`` after each generation's checkpoint (a
    test hook: raising there interrupts the study like a kill). ``requirements``
    (:class:`propsched.design.requirements.Requirements`, mission arrays loaded): the
    aircraft's problem, the paper's by default. ``problem``: the run's DesignProblem
    instead (a :class:`Population` one for a population-parallel run)."""
    problem = problem if problem is not None else DesignProblem(requirements, record=True)
    alg = make_algorithm(algorithm, pop, problem)
    # what pymoo.optimize.minimize does, with the generation loop in our hands
    alg.setup(problem, termination=("n_gen", gen), seed=seed, verbose=False,
              save_history=False)
    seconds0, start = 0.0, 0
    if checkpoint is not None:
        state = checkpoint.load()
        if state is not None:
            problem.records = checkpoint.load_archive(state)
            checkpoint.restore(alg, state)
            seconds0, start = state.seconds, state.generation
            if progress is not None and start:
                progress(start)
    t0 = time.perf_counter()
    while alg.has_next():
        alg.next()
        if checkpoint is not None:
            checkpoint.save(alg, problem.records, seconds0 + time.perf_counter() - t0)
        if progress is not None:
            progress(1)
        if on_generation is not None:
            on_generation(algorithm, seed, alg.n_iter - 1)
    seconds = seconds0 + time.perf_counter() - t0
    frames = [evaluation_frame(problem, ev, algorithm=algorithm, seed=seed, generation=g + 1)
              for g, ev in enumerate(problem.records)]
    evals = pd.concat(frames, ignore_index=True)
    final = evaluation_frame(problem, archived_evaluation(problem.records, alg.pop.get("X")),
                             algorithm=algorithm, seed=seed, generation=gen)
    return RunResult(algorithm, seed, evals, final, seconds, len(evals), resumed_from=start,
                     checkpointed=checkpoint is not None)


def _checkpoint_of(job: RunJob):
    if job.checkpoint_dir is None:
        return None
    ck = ckpt.RunCheckpoint(job.checkpoint_dir, job.algorithm, job.seed, job.settings_sha256)
    return ck if ck.visible() else None  # a worker that does not see the folder


def run_job(job: RunJob, progress=None, on_generation=None, problem=None) -> RunResult:
    """Run one job (in this process or on a worker of any engine; ``problem`` as in
    :func:`run_one`) under the client's run configuration."""
    with use(job.run_config):
        return _run_job(job, progress, on_generation, problem)


def _run_job(job: RunJob, progress, on_generation, problem) -> RunResult:
    if job.database_sha256 is not None:
        here = ckpt.database_sha256()
        if here != job.database_sha256:
            raise UserError(f"the polar database {default_database_path()} on "
                            f"{socket.gethostname()} differs from the one of the study "
                            f"(sha256 {here[:12]}, not {job.database_sha256[:12]}); install "
                            "the same polars.npz on every worker")
    args = (job.algorithm, job.seed, job.pop, job.gen, progress)
    kw = {"checkpoint": _checkpoint_of(job), "on_generation": on_generation,
          "requirements": job.requirements, "problem": problem}
    if not job.limit_threads:
        return run_one(*args, **kw)
    with threadpool_limits(1):
        return run_one(*args, **kw)


def _in_process(scheduler, workers: int, n_jobs: int) -> bool:
    return scheduler in (None, "", "none") and (workers <= 1 or n_jobs == 1)


def _population_parallel(scheduler, workers: int, n_jobs: int) -> bool:
    """Runs in this process with every population split over the engine's workers: a local
    pool with fewer than two runs per worker (whole runs per worker would leave workers
    idle: 3 runs on 2 workers take 2 runs' time), or a Dask cluster for a single run."""
    if scheduler in (None, "", "none"):
        return workers > 1 and n_jobs < 2 * workers
    return n_jobs == 1


def run_study(algorithms, seeds: int, pop: int, gen: int, seed: int = 0, workers: int = 1,
              show_progress: bool = True, *, scheduler: str | None = None,
              checkpoint_dir=None, resume: bool = False,
              on_generation=None, requirements=None,
              requirements_file=None) -> list[RunResult]:
    """All (algorithm, seed) runs, returned in that fixed order whatever the engine.

    ``scheduler``/``workers`` choose the engine (:func:`propsched.parallel.engine`): in this
    process (default), ``workers`` local processes, or a Dask cluster (``"local"`` or a
    scheduler address). ``checkpoint_dir``: checkpoint every generation of every run there
    (:mod:`propsched.design.checkpoint`); ``resume`` continues from those checkpoints (the
    study settings must be the same). ``on_generation``: test hook, in-process runs only.
    ``requirements``: the aircraft's (:func:`propsched.design.requirements.load_requirements`,
    mission arrays loaded), the paper's by default; ``requirements_file`` the TOML they
    were read from, recorded with the checkpoints for ``design --resume``."""
    algorithms = list(algorithms)
    population = _population_parallel(scheduler, workers, len(algorithms) * seeds)
    in_process = population or _in_process(scheduler, workers, len(algorithms) * seeds)
    digest = None
    if checkpoint_dir is not None:
        settings = ckpt.study_settings(algorithms, seeds, pop, gen, seed, requirements)
        digest = ckpt.prepare(checkpoint_dir, settings, resume, requirements_file)
        checkpoint_dir = str(Path(checkpoint_dir).resolve())
    elif resume:
        raise ValueError("resume needs a checkpoint_dir")
    jobs = [RunJob(a, seed + k, pop, gen, checkpoint_dir, digest,
                   None if in_process else ckpt.database_sha256(), not in_process,
                   current_config(), requirements)
            for a in algorithms for k in range(seeds)]
    total = len(jobs) * gen
    bar = tqdm(total=total, desc="design study", unit="gen", disable=not show_progress,
               dynamic_ncols=True)
    try:
        if population:
            return _population_runs(jobs, scheduler, workers, bar, on_generation)
        if in_process:
            out = []
            for job in jobs:
                bar.set_postfix_str(f"{job.algorithm} seed {job.seed}")
                out.append(run_job(job, progress=bar.update, on_generation=on_generation))
            return out
        if on_generation is not None:
            raise ValueError("on_generation works with in-process runs only")
        n = workers if scheduler not in (None, "", "none") else min(workers, len(jobs))
        with engine(scheduler, n) as eng, _poll_progress(bar, checkpoint_dir, jobs):
            out = eng.map(run_job, jobs)
        bar.update(total - bar.n)
        return out
    finally:
        bar.close()


def _population_runs(jobs, scheduler, workers: int, bar, on_generation) -> list[RunResult]:
    """All runs at once, each in a thread of this process, every population split over the
    engine's workers (:class:`Population`): while one run does its pymoo step here (survival,
    mating), the workers evaluate the other runs' designs, so no worker waits for this
    process unless a single run is left. Each run has its own algorithm, random generator
    and archive, so the results do not depend on how the threads interleave. The first
    failure (or Ctrl-C) stops the other runs after their current generation (each has its
    checkpoint) and is raised."""
    previous = process_config()
    set_process_config(jobs[0].run_config)  # one study, its threads: the same for every job
    try:
        return _population_study(jobs, scheduler, workers, bar, on_generation)
    finally:
        set_process_config(previous)


def _population_study(jobs, scheduler, workers: int, bar, on_generation) -> list[RunResult]:
    shared = {_PROBLEM: DesignProblem(jobs[0].requirements, record=True),
              _CONFIG: jobs[0].run_config}
    stop = threading.Event()
    running = set(range(len(jobs)))  # the runs not finished (set.discard is atomic)

    def after_generation(algorithm, seed, generation):
        if on_generation is not None:
            on_generation(algorithm, seed, generation)
        if stop.is_set():
            raise _Stopped

    def one(k, eng):
        job = jobs[k]
        run = Population(eng, shared[_PROBLEM], workers, lambda: len(running))
        try:
            return run_job(job, progress=bar.update, on_generation=after_generation,
                           problem=run.problem)
        except BaseException:
            stop.set()
            raise
        finally:
            running.discard(k)

    if len(jobs) > 1:
        bar.set_postfix_str(f"{len(jobs)} runs at once")
    with engine(scheduler, workers, shared=shared) as eng:
        if len(jobs) == 1:  # no other run to overlap: this thread
            return [one(0, eng)]
        with ThreadPoolExecutor(len(jobs), thread_name_prefix="design-run") as threads:
            return _results(stop, [threads.submit(one, k, eng) for k in range(len(jobs))])


def _results(stop, futures) -> list:
    """The results of the run threads of :func:`_population_runs` in order, once all ended;
    the first real failure raised (not a run's :class:`_Stopped`)."""
    try:
        errors = [f.exception() for f in futures]  # waits for every run to end
    except BaseException:  # Ctrl-C here: end the runs at their next generation
        stop.set()
        raise
    first = next((e for e in errors if e is not None and not isinstance(e, _Stopped)), None)
    if first is not None:
        raise first
    return [f.result() for f in futures]


class _Stopped(Exception):
    """A run of :func:`_population_runs` ended early because another one failed."""


@contextmanager
def _poll_progress(bar, checkpoint_dir, jobs, interval_s: float = 0.5):
    """Move the progress bar from the runs' checkpoint files while workers run them."""
    if checkpoint_dir is None or bar.disable:
        yield
        return
    names = [ckpt.run_name(j.algorithm, j.seed) for j in jobs]
    done = threading.Event()

    def poll():
        while not done.wait(interval_s):
            n = sum(ckpt.read_progress(checkpoint_dir, name) for name in names)
            if n > bar.n:
                bar.update(n - bar.n)

    thread = threading.Thread(target=poll, name="design-progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
