"""Per-generation checkpoints of a design study, so that a killed study can be resumed
(``python -m propsched design --resume``) and ends with the same outputs, byte for byte, as
an uninterrupted run.

Layout, inside the study's ``--out`` folder (a private folder: nothing else reads it)::

    checkpoints/study.json                  format tag, study settings, their SHA-256
    checkpoints/<alg>_seed<k>/state.npz     the run's state after its last finished generation
    checkpoints/<alg>_seed<k>/archive_<i>.npz   the designs evaluated in generation i + 1

What a checkpoint holds, and why it is enough. Between two generations a pymoo 0.6.2
genetic algorithm as the study builds it (:func:`propsched.design.study.make_algorithm`:
NSGA-II, AGE-MOEA or SMS-EMOA; integer sampling, SBX + PM with rounding, the Reynolds
repair, duplicate elimination, a fixed number of generations) is fully described by

* the population, **in order**, with each individual's X, F, G, H, CV, its ``evaluated``
  flags and the survival's annotations (``rank``, ``crowding`` — on the feasible members
  only — and ``n_gen``/``n_iter``), each stored with a presence mask;
* the generation counter, the evaluation counter and the termination's forced-stop flag;
* the state of ``algorithm.random_state``, the numpy PCG64 generator from which pymoo 0.6.2
  draws every random number (the bit generator's state is a small dict of integers).

Everything else (operators, survival, duplicate elimination, termination) holds no state
between generations and is rebuilt from the settings. The evaluation archive of the run
(every design evaluated, which pareto.csv and evaluations.csv are made from) is stored
exactly, one file per generation written once, instead of being re-evaluated: a design
re-evaluated in a different batch agrees only to ~1e-9, not bit for bit. Restoring these
arrays and continuing reproduces the uninterrupted run exactly; the tests check it for the
three algorithms (interrupt after k generations, resume, compare pareto.csv and
evaluations.csv bytes).

Why no pickle. Everything above is numbers, so every file is a plain ``.npz`` read with
``allow_pickle=False`` (strings as unicode arrays, the generator state as JSON text):
loading a checkpoint can never run code, the files can be inspected with numpy, and they do
not depend on pymoo's private class layout. Pickling the pymoo algorithm object would have
been shorter but executes code on load and breaks with any change of pymoo internals.

What is loaded. Every file carries the format tag :data:`FORMAT`, the run's name and the
SHA-256 of the study settings (algorithms in order, seeds, population, generations, base
seed, the polar database's SHA-256, the requirements' SHA-256, the pymoo and propsched
versions). ``--resume`` reads
``study.json`` first and refuses (a one-line :class:`~propsched.errors.UserError`) to
continue a study with other settings, and refuses any run file whose tag, run name or
settings hash differ: a checkpoint is only loaded by the same study that wrote it. (This is
a consistency check, not authentication: whoever can write into ``--out`` can also write
matching numbers; since only numeric arrays are read, the worst a forged file can do is give
wrong results.) A pymoo upgrade changes the hash, so a study is never continued with a
possibly different internal state.

Crash safety. Files are written through :func:`propsched.io.atomic_path` (a temporary file
renamed into place), the generation's archive file before the state that counts it, so a
kill at any moment leaves the previous generation's consistent checkpoint.

On a Dask cluster the runs write their checkpoints from the workers: resuming needs ``--out``
on a folder all machines see under the same path (a shared file system). A worker that does
not see the study's ``study.json`` there runs without checkpoints (the study says so).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
import zipfile
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import pymoo

import propsched
from propsched.config import current as current_config
from propsched.errors import UserError
from propsched.io import atomic_path, read_json, write_json_atomic
from propsched.io.validate import excerpt, has_npz_signature
from propsched.polars import default_database_path

#: format tag of every checkpoint file (bump when the layout or the meaning changes)
FORMAT = "propsched-design-checkpoint/2"
FOLDER = "checkpoints"
STUDY_FILE = "study.json"
STATE_FILE = "state.npz"
#: the Evaluation fields the study's tables are made from (propsched.design.study)
ARCHIVE_FIELDS = ("X", "polar_index", "p_design", "point_power", "point_rpm", "point_pitch",
                  "point_beta75", "mission_energy", "objectives", "station_re", "G")
#: study settings that are command-line options, in the order the messages list them
OPTION_KEYS = ("algorithms", "seeds", "pop", "gen", "seed")
_POP_ATTRS = ("X", "F", "G", "H", "CV")


class CheckpointError(RuntimeError):
    """The algorithm holds state the checkpoint format cannot represent (a pymoo change)."""


# ------------------------------------------------------------------------------ settings
@lru_cache(maxsize=8)
def _file_sha256(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def database_sha256(path: str | os.PathLike | None = None) -> str:
    """SHA-256 of the polar database file the design problem loads (default location)."""
    p = Path(path) if path is not None else default_database_path()
    st = p.stat()
    return _file_sha256(str(p), st.st_size, st.st_mtime_ns)


def study_settings(algorithms, seeds: int, pop: int, gen: int, seed: int,
                   requirements=None) -> dict:
    """Everything the results of a study depend on (besides the code itself); the
    requirements (None: the paper's) enter as the SHA-256 of their values, not of where they
    were read from (:func:`_located_nowhere`)."""
    req = ("" if requirements is None
           else json.dumps(asdict(_located_nowhere(requirements)), sort_keys=True))
    return {"algorithms": list(algorithms), "seeds": int(seeds), "pop": int(pop),
            "gen": int(gen), "seed": int(seed), "database_sha256": database_sha256(),
            "compressibility": current_config().compressible,
            "physics": [current_config().compressibility, current_config().reynolds],
            "requirements_sha256": hashlib.sha256(req.encode()).hexdigest(),
            "pymoo": pymoo.__version__, "propsched": propsched.__version__}


def _located_nowhere(requirements):
    """``requirements`` without the spelling of their paths: the file's name (``source``)
    and the mission CSV's (its values are the mission arrays) blank, a powertrain file's
    path absolute. The same file given as ``aircraft.toml`` or by its absolute path (as
    ``design --resume`` reads it from ``study.json``) is the same study."""
    mission = requirements.mission
    if mission is not None:
        train = mission.powertrain
        if train is not None and Path(train).is_file():
            train = str(Path(train).resolve())
        mission = replace(mission, file="", powertrain=train)
    return replace(requirements, source="", mission=mission)


def settings_hash(settings: dict) -> str:
    text = json.dumps({"format": FORMAT, **settings}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def run_name(algorithm: str, seed: int) -> str:
    return f"{algorithm}_seed{seed}"


#: ``requirements_sha256`` of a study of the paper's requirements (no ``--requirements``)
_EMPTY_SHA256 = hashlib.sha256(b"").hexdigest()


def _describe(settings: dict, keys) -> str:
    parts = []
    for k in keys:
        v = settings.get(k)
        if k == "algorithms":
            v = ",".join(v) if isinstance(v, list) else v
        elif k == "database_sha256":
            k, v = "polar database sha256", str(v)[:12]
        elif k == "requirements_sha256":  # the empty text's: the paper's requirements
            k, v = "requirements", ("of the paper" if v == _EMPTY_SHA256
                                    else f"of sha256 {str(v)[:12]}")
        elif k in ("pymoo", "propsched"):
            v = f"version {v}"
        parts.append(f"{k} {v}" if k in ("polar database sha256", "requirements", "pymoo",
                                         "propsched") else f"--{k} {v}")
    return " ".join(parts)


def read_study(folder: str | os.PathLike) -> dict:
    """The ``study.json`` of a checkpoint folder; UserError when there is nothing to resume."""
    folder = Path(folder)
    path = folder / STUDY_FILE
    if not path.is_file():
        raise UserError(f"resume: no checkpoints in {folder} (no {STUDY_FILE}); run "
                        "without resume to start the study", parameters=("resume",))
    try:
        data = read_json(path)
    except UserError as exc:
        raise UserError(f"resume: {exc}; run without resume to start over",
                        parameters=("resume",)) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT or not isinstance(
            data.get("settings"), dict):
        raise UserError(f"resume: {path} is not a {FORMAT} file (another program or "
                        "version wrote it); run without resume to start over",
                        parameters=("resume",))
    if data.get("settings_sha256") != settings_hash(data["settings"]):
        raise UserError(f"resume: {path} is inconsistent (settings hash); run without "
                        "resume to start over", parameters=("resume",))
    return data


def prepare(folder: str | os.PathLike, settings: dict, resume: bool,
            requirements_file: str | os.PathLike | None = None) -> str:
    """Set up the checkpoint folder of a study; return the settings hash.

    Fresh study: an old checkpoint folder of ours is removed (a folder of the same name that
    is not ours is an error), then ``study.json`` is written, with the absolute path of
    ``requirements_file`` (the requirements TOML the study read, for
    :func:`requirements_file`; not a setting: the settings hold its values' hash).
    ``resume``: the saved settings must equal ``settings`` (else a one-line UserError naming
    the differences)."""
    folder = Path(folder)
    digest = settings_hash(settings)
    if resume:
        saved = read_study(folder)["settings"]
        if saved != settings:
            keys = [k for k in (*OPTION_KEYS, "database_sha256", "requirements_sha256",
                                "pymoo", "propsched")
                    if saved.get(k) != settings.get(k)]
            raise UserError(f"resume: the checkpoints in {folder} belong to a study with "
                            f"{_describe(saved, keys)}, not {_describe(settings, keys)}; "
                            "repeat the original settings (or leave them out), or run "
                            "without resume to start over", parameters=("resume",))
        return digest
    if folder.exists():
        ours = False
        try:
            ours = read_json(folder / STUDY_FILE).get(
                "format", "").startswith(FORMAT.split("/")[0])
        except (UserError, AttributeError):
            ours = False
        if ours:
            shutil.rmtree(folder)
        elif folder.is_dir() and not any(folder.iterdir()):
            pass
        else:
            raise UserError(f"{folder} exists and is not a propsched checkpoint folder; "
                            "remove it or choose another out", parameters=("out",))
    data = {"format": FORMAT, "settings": settings, "settings_sha256": digest}
    if requirements_file is not None:  # as given, and absolute
        data["requirements_file"] = [str(requirements_file),
                                     str(Path(requirements_file).resolve())]
    write_json_atomic(folder / STUDY_FILE, data)
    return digest


def requirements_file(folder: str | os.PathLike) -> str | None:
    """The requirements TOML of the study checkpointed in ``folder`` (None: the paper's, or
    a study checkpointed before the path was recorded): as the study was given it where
    that still names the same file (the outputs, which record the path, are then the
    uninterrupted study's), else its absolute path; a UserError when that file is gone, or
    when there is nothing to resume."""
    saved = read_study(folder).get("requirements_file")
    if saved is None:
        return None
    ok = (isinstance(saved, list) and len(saved) == 2
          and all(isinstance(p, str) and p for p in saved))
    given, path = saved if ok else ("", "")
    if ok and Path(given).resolve() == Path(path) and Path(given).is_file():
        return given
    if not ok or not Path(path).is_file():
        raise UserError(f"resume: the study in {folder} read "
                        f"{excerpt(path or saved, 1024)}, which is gone; give that file's "
                        "content again with requirements FILE, or run without resume to "
                        "start over", parameters=("resume", "requirements"))
    return path


# ------------------------------------------------------------------------------ one run
@dataclass
class ArchivedEvaluation:
    """The fields of a :class:`propsched.design.problem.Evaluation` that the study's tables
    use, as stored in an archive file."""

    X: np.ndarray
    polar_index: np.ndarray
    p_design: np.ndarray
    point_power: np.ndarray
    point_rpm: np.ndarray
    point_pitch: np.ndarray
    point_beta75: np.ndarray
    mission_energy: np.ndarray
    objectives: np.ndarray
    station_re: np.ndarray
    G: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        return np.all(self.G <= 0.0, axis=1)


@dataclass
class RunState:
    generation: int  # finished generations
    seconds: float  # optimisation time so far
    n_records: int  # archive files
    arrays: dict


def _text(value) -> np.ndarray:
    return np.array(str(value))


class RunCheckpoint:
    """Checkpoint files of one (algorithm, seed) run: :meth:`load`, :meth:`restore`,
    :meth:`save` (see the module docstring)."""

    def __init__(self, folder: str | os.PathLike, algorithm: str, seed: int, digest: str):
        self.study = Path(folder)
        self.name = run_name(algorithm, seed)
        self.folder = self.study / self.name
        self.digest = digest
        self.n_saved = 0

    def visible(self) -> bool:
        """Whether this process sees the study's ``study.json`` (a Dask worker on another
        machine may not)."""
        try:
            data = read_json(self.study / STUDY_FILE)
        except UserError:
            return False
        return isinstance(data, dict) and data.get("settings_sha256") == self.digest

    # -------------------------------------------------------------- files
    def _header(self) -> dict:
        return {"format": _text(FORMAT), "run": _text(self.name),
                "settings_sha256": _text(self.digest)}

    def _write(self, path: Path, arrays: dict) -> None:
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez(f, **self._header(), **arrays)

    def _read(self, path: Path) -> dict:
        try:
            if not has_npz_signature(path):  # np.load would advise unpickling it
                raise ValueError("not an .npz archive")
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise UserError(f"resume: cannot read checkpoint {path} ({exc}); delete "
                            f"{self.study} or run without resume",
                            parameters=("resume",)) from None
        for key, want in (("format", FORMAT), ("run", self.name),
                          ("settings_sha256", self.digest)):
            if key not in arrays or str(arrays[key]) != want:
                raise UserError(f"resume: {path} was not written by this study ({key} "
                                f"differs); delete {self.study} or run without resume",
                                parameters=("resume",))
        return arrays

    def _archive_path(self, i: int) -> Path:
        return self.folder / f"archive_{i + 1:05d}.npz"

    # -------------------------------------------------------------- load / restore
    def load(self) -> RunState | None:
        """The saved state, or None when the run has no checkpoint yet."""
        path = self.folder / STATE_FILE
        if not path.exists():
            return None
        a = self._read(path)
        state = RunState(int(a["generation"]), float(a["seconds"]), int(a["n_records"]), a)
        self.n_saved = state.n_records
        return state

    def load_archive(self, state: RunState) -> list[ArchivedEvaluation]:
        out = []
        for i in range(state.n_records):
            a = self._read(self._archive_path(i))
            out.append(ArchivedEvaluation(**{k: a[k] for k in ARCHIVE_FIELDS}))
        return out

    def restore(self, algorithm, state: RunState) -> None:
        """Put a freshly set-up algorithm (``algorithm.setup`` done) into the saved state."""
        from pymoo.core.population import Population

        a = state.arrays
        if int(a["pop_size"]) != algorithm.pop_size:
            raise UserError(f"resume: {self.folder} holds a population of "
                            f"{int(a['pop_size'])}, not {algorithm.pop_size}",
                            parameters=("resume",))
        pop = Population.new("X", a["pop_X"])
        for attr in _POP_ATTRS[1:]:
            pop.set(attr, a[f"pop_{attr}"])
        for key in (str(k) for k in a["pop_data_keys"]):
            # survival annotates the feasible members only (rank, crowding): keep it so
            values, has = a[f"pop_data_{key}"], a[f"pop_has_{key}"]
            for ind, value, present in zip(pop, values, has, strict=True):
                if present:
                    ind.set(key, value)
        evaluated = {str(k) for k in a["pop_evaluated"]}
        for ind in pop:
            ind.evaluated = set(evaluated)
        algorithm.pop = pop
        algorithm.is_initialized = True
        algorithm.start_time = time.time()  # as Algorithm._initialize (only timing)
        algorithm.evaluator.n_eval = int(a["n_eval"])
        algorithm.random_state.bit_generator.state = json.loads(str(a["rng_state"]))
        algorithm.termination.force_termination = bool(a["force_termination"])
        # as at the end of the saved generation (Algorithm._post_advance): optimum and
        # termination progress of generation n_iter, then the counter moves on
        algorithm.n_iter = int(a["n_iter"]) - 1
        algorithm._set_optimum()
        algorithm.termination.update(algorithm)
        algorithm.n_iter = int(a["n_iter"])

    # -------------------------------------------------------------- save
    def save(self, algorithm, records, seconds: float) -> None:
        """Checkpoint after a finished generation: new archive files, then the state."""
        for i in range(self.n_saved, len(records)):
            ev = records[i]
            self._write(self._archive_path(i),
                        {k: np.asarray(getattr(ev, k)) for k in ARCHIVE_FIELDS})
        self.n_saved = len(records)
        pop = algorithm.pop
        arrays = {f"pop_{attr}": np.asarray(pop.get(attr)) for attr in _POP_ATTRS}
        keys = sorted(set().union(*(ind.data for ind in pop)))
        evaluated = sorted(pop[0].evaluated) if len(pop) else []
        if any(sorted(ind.evaluated) != evaluated for ind in pop):
            raise CheckpointError("population members differ in what is evaluated")
        for key in keys:
            has = np.array([key in ind.data for ind in pop])
            values = np.array([ind.data.get(key, 0) for ind in pop])
            if values.dtype.kind not in "biuf" or values.ndim != 1:
                raise CheckpointError(f"population annotation {key!r} is not a number")
            arrays[f"pop_data_{key}"] = values
            arrays[f"pop_has_{key}"] = has
        arrays.update(
            pop_data_keys=np.array(keys, dtype=str), pop_evaluated=np.array(evaluated,
                                                                             dtype=str),
            pop_size=np.array(algorithm.pop_size), n_iter=np.array(algorithm.n_iter),
            generation=np.array(algorithm.n_iter - 1), n_eval=np.array(
                algorithm.evaluator.n_eval),
            force_termination=np.array(bool(algorithm.termination.force_termination)),
            rng_state=_text(json.dumps(algorithm.random_state.bit_generator.state)),
            seconds=np.array(float(seconds)), n_records=np.array(len(records)))
        self._write(self.folder / STATE_FILE, arrays)


def read_progress(folder: str | os.PathLike, name: str) -> int:
    """Finished generations of run ``name`` according to its state file (0 if none or
    unreadable) — for progress bars while workers run."""
    try:
        with np.load(Path(folder) / name / STATE_FILE, allow_pickle=False) as data:
            return int(data["generation"])
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return 0
