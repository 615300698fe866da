"""Physical sanity and size limits of the data in user files, checked once where each file is
read (the readers call these; the limits are listed in docs/reference/threat-model.md).

* polar databases (:func:`open_polar_database`): a readable ``.npz`` of plain arrays
  (``allow_pickle=False``), every array the reader takes present with its kind and shape,
  ``alpha_deg`` finite and strictly increasing, ``cl`` finite, ``cd`` finite and > 0, Reynolds
  numbers > 0, trusted ranges ordered, the airfoil of every polar in the airfoil list;
* given rpm schedules (:func:`given_step_order`): rows matched to the mission by ``step``;
* labels (:func:`check_labels`): phase and level names at most :data:`MAX_LABEL` characters;
* blade counts (:func:`check_blades`), tip masses (:func:`check_tip_mass`), printed names
  (:func:`check_name`);
* parsed TOML documents (:func:`check_toml_values`): nesting, integer size, text and array
  lengths.

Messages quote a value of a file only through :func:`excerpt`: at most
:data:`EXCERPT_CHARS` printable characters, so no message carries a file's contents.
"""

from __future__ import annotations

import math
import os
import zipfile
import zlib
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from propsched.errors import UserError

#: longest excerpt of a file's value quoted in a message [characters]
EXCERPT_CHARS = 32
#: longest phase or level name [characters] (a figure legend holds about 40)
MAX_LABEL = 64
#: most blades of a propeller (as the propeller JSON's limit)
MAX_BLADES = 20
#: largest polar database file [bytes] and its largest uncompressed content [bytes]
MAX_DATABASE_BYTES = 500_000_000
MAX_DATABASE_UNPACKED = 2_000_000_000
#: TOML limits: nesting depth, integer magnitude (exact in a float), text and array length
MAX_TOML_DEPTH = 16
MAX_TOML_INTEGER = 2**53
MAX_TOML_TEXT = 4096
MAX_TOML_ITEMS = 100_000
#: a tip mass beyond this multiple of the blade's own mass is no blade tip [-]
MAX_TIP_MASS_RATIO = 100.0


def excerpt(value, limit: int = EXCERPT_CHARS) -> str:
    """A short, printable quotation of ``value`` for a message: numbers as they are (if
    short), lists and objects by their size, text cut to ``limit`` characters with every
    character outside printable ASCII shown as ``?``."""
    if isinstance(value, (list, tuple, dict)):
        try:
            text = repr(value) if len(value) <= limit else ""
        except (ValueError, RecursionError):  # a 400-digit integer inside, deep nesting
            text = ""
        if text and len(text) <= limit and text.isascii() and text.isprintable():
            return text
        return (f"an object with {len(value)} fields" if isinstance(value, dict)
                else f"a list of {len(value)} values")
    if isinstance(value, (bool, int, float, np.number)):
        text = repr(value.item() if isinstance(value, np.number) else value)
        return text if len(text) <= limit else f"a number of {len(text)} characters"
    text = "".join(c if " " <= c <= "~" else "?" for c in str(value)[: limit + 1])
    return repr(text[:limit] + "..." if len(text) > limit else text)


def unknown_names(names, known, where: str, what: str, of: str) -> list[str]:
    """The names of ``names`` (columns, keys) not in ``known``, for the caller to ignore with
    a warning; a UserError for one that reads as a misspelt known name (the same letters in
    another case, or a difflib ratio >= 0.8: ``duration`` for ``duration_s``, ``Re`` for
    ``re``) when that name itself is absent: a typo must not pass as an ignored extra. The
    message calls a name a ``what`` (column, field) of an ``of`` (mission, propeller)."""
    import difflib

    known = tuple(known)
    unknown = [n for n in names if n not in known]
    for name in unknown:
        text = str(name)
        near = [k for k in known if k.lower() == text.lower()] or difflib.get_close_matches(
            text, known, n=1, cutoff=0.8)
        if near and near[0] not in names:
            raise UserError(f"{where}: {what} {excerpt(text)} is not a {of} {what}; did you "
                            f"mean {near[0]}? rename it", file=where)
    return unknown


def check_labels(names, where: str, lines, column: str) -> None:
    """Every name of ``column`` (phase, level) printable and at most :data:`MAX_LABEL`
    characters."""
    for k, name in enumerate(names):
        if len(name) > MAX_LABEL:
            raise UserError(f"{where}, line {lines[k]}, column {column}: a name of {len(name)} "
                            f"characters; use at most {MAX_LABEL}")
        if not name.isprintable():
            raise UserError(f"{where}, line {lines[k]}, column {column}: {excerpt(name)} holds "
                            "control characters; use printable text")


#: longest propeller or blade name [characters]
MAX_NAME = 200


def check_name(name: str, where: str) -> str:
    """A name that is printed (propeller, blade): printable (no terminal control sequences)
    and at most :data:`MAX_NAME` characters."""
    if len(name) > MAX_NAME or not name.isprintable():
        raise UserError(f"{where}: name {excerpt(name)} must be printable text of at most "
                        f"{MAX_NAME} characters")
    return name


def check_blades(blades: int | None, where: str) -> int | None:
    """A blade count of 1 .. :data:`MAX_BLADES` (None: not given)."""
    if blades is not None and not 1 <= blades <= MAX_BLADES:
        raise UserError(f"{where}: blades = {excerpt(blades)}; a propeller has 1 .. "
                        f"{MAX_BLADES} blades")
    return blades


def check_tip_mass(mass_kg: float, inertias_kgm2, blade_mass_kg: float, span_m: float,
                   where: str) -> None:
    """A tip mass of at most :data:`MAX_TIP_MASS_RATIO` times the blade's own mass, its
    moments of inertia at most that mass times the span squared (beyond, the beam's matrices
    lose every digit of the blade and the eigenvalues are noise)."""
    limit = MAX_TIP_MASS_RATIO * blade_mass_kg
    if mass_kg > limit:
        raise UserError(f"{where}: tip mass {mass_kg:.4g} kg is more than "
                        f"{MAX_TIP_MASS_RATIO:g} times the blade's own mass "
                        f"({blade_mass_kg:.4g} kg); check the value and its unit (kg)")
    for value in inertias_kgm2:
        if value > limit * span_m**2:
            raise UserError(f"{where}: tip inertia {value:.4g} kg m^2 exceeds the tip-mass "
                            f"limit times the span squared ({limit * span_m**2:.4g} kg m^2); "
                            "check the value and its unit (kg m^2)")


def given_step_order(frame, steps: np.ndarray, path, lines) -> np.ndarray:
    """Row of ``frame`` (a given rpm schedule) for each mission step in ``steps``, matched
    by the ``step`` column; a UserError for a missing column, a step that is not a whole
    number, a duplicate, a missing or an extra step."""
    import pandas as pd

    if "step" not in frame.columns:
        raise UserError(f"{path}: no step column; a given rpm schedule needs columns step, "
                        "rpm (one row per mission step)")
    values = pd.to_numeric(frame["step"], errors="coerce").to_numpy(dtype=float)
    for k, v in enumerate(values):
        if not (math.isfinite(v) and v == int(v)):
            raise UserError(f"{path}, line {lines[k]}, column step: "
                            f"{excerpt(frame['step'].iloc[k])} is not a step number")
    given = values.astype(np.int64)
    seen: dict[int, int] = {}
    for k, s in enumerate(given):
        if s in seen:
            raise UserError(f"{path}, line {lines[k]}, column step: step {s} given twice "
                            f"(also line {lines[seen[s]]}); give one rpm per step")
        seen[s] = k
    want = {int(s) for s in steps}
    extra = sorted(set(seen) - want)
    missing = sorted(want - set(seen))
    if extra or missing:
        what = "; ".join(
            t for t in (f"steps not in the mission: {_few(extra)}" if extra else "",
                        f"mission steps without an rpm: {_few(missing)}" if missing else "")
            if t)
        raise UserError(f"{path}: the step column does not match the mission's steps "
                        f"({what}); give one row per mission step")
    return np.array([seen[int(s)] for s in steps])


def _few(values, count: int = 5) -> str:
    shown = ", ".join(str(v) for v in values[:count])
    return shown + (f" and {len(values) - count} more" if len(values) > count else "")


# ---------------------------------------------------------------- TOML


def toml_depth(text: str) -> int:
    """Deepest nesting of ``[``/``{`` in a TOML text, counted on the raw characters (brackets
    inside strings count too: an upper bound)."""
    raw = np.frombuffer(text.encode("utf-8", "surrogatepass"), dtype=np.uint8)
    step = (np.isin(raw, (ord("["), ord("{"))).astype(np.int64)
            - np.isin(raw, (ord("]"), ord("}"))))
    return int(np.cumsum(step).max(initial=0))


def check_toml_values(data, where: str, key: str = "", depth: int = 0) -> None:
    """Every value of a parsed TOML document within the TOML limits (module constants):
    a one-line UserError naming the key otherwise."""
    name = key or "(top level)"
    if depth > MAX_TOML_DEPTH:
        raise UserError(f"{where}, key {name}: nested deeper than {MAX_TOML_DEPTH} levels")
    if isinstance(data, dict):
        if len(data) > MAX_TOML_ITEMS:
            raise UserError(f"{where}, key {name}: more than {MAX_TOML_ITEMS} keys")
        for k, v in data.items():
            check_toml_values(v, where, f"{key}.{k}" if key else str(k), depth + 1)
    elif isinstance(data, list):
        if len(data) > MAX_TOML_ITEMS:
            raise UserError(f"{where}, key {name}: {len(data)} items, at most {MAX_TOML_ITEMS}")
        for i, v in enumerate(data):
            check_toml_values(v, where, f"{key}[{i}]", depth + 1)
    elif isinstance(data, bool):
        return
    elif isinstance(data, int) and abs(data) > MAX_TOML_INTEGER:
        raise UserError(f"{where}, key {name}: an integer of {len(str(abs(data)))} digits; "
                        f"give a number within +-2^53")
    elif isinstance(data, str) and len(data) > MAX_TOML_TEXT:
        raise UserError(f"{where}, key {name}: a text of {len(data)} characters, at most "
                        f"{MAX_TOML_TEXT}")


# ---------------------------------------------------------------- polar databases

#: member -> kind of array (numpy dtype kinds) of a polar database (polars/README.md)
_NUMERIC, _TEXT = "fiu", "U"
_KINDS = {"airfoil_names": _TEXT, "airfoil_title": _TEXT, "rejected_names": _TEXT,
          "rejected_reason": _TEXT, "polar_airfoil": "iu"}


#: the first bytes of a zip archive (an .npz) and of a NumPy .npy file
_ZIP_MAGIC = b"PK"
_NPY_MAGIC = b"\x93NUMPY"


def has_npz_signature(path) -> bool:
    """Whether the file at ``path`` starts as an ``.npz`` (a zip archive) or an ``.npy``
    does. Checked before ``np.load``, which takes any other file for a pickle and refuses it
    with "if you trust the file, ... allow_pickle": no advice to give about a text file."""
    with open(path, "rb") as fh:
        return fh.read(len(_NPY_MAGIC)).startswith((_ZIP_MAGIC, _NPY_MAGIC))


class PolarDatabaseFile:
    """The arrays of a polar database ``.npz``, each checked when first read (kind, shape,
    physical sanity: the module docstring); ``files`` lists the members. Every failure is a
    one-line UserError naming the file and the array."""

    def __init__(self, path: Path):
        self.path = path
        try:
            size = path.stat().st_size
        except OSError as exc:
            raise UserError(f"{path}: cannot read the polar database ({exc.strerror})") from None
        if size > MAX_DATABASE_BYTES:
            raise UserError(f"{path}: {size / 1e6:.0f} MB is larger than any polar database "
                            f"propsched reads (limit {MAX_DATABASE_BYTES / 1e6:g} MB)")
        try:
            numpy_file = has_npz_signature(path)
        except OSError as exc:
            raise UserError(f"{path}: cannot read the polar database ({exc.strerror})") from None
        if not numpy_file:
            raise self._bad("not a readable .npz archive (it does not start as a zip archive "
                            "does)")
        try:
            npz = np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise self._bad(f"not a readable .npz archive ({_reason(exc)})") from None
        if not isinstance(npz, np.lib.npyio.NpzFile):
            raise self._bad("a single array, not an .npz archive of the database's arrays")
        self._npz = npz
        unpacked = sum(info.file_size for info in npz.zip.infolist())
        if unpacked > MAX_DATABASE_UNPACKED:
            npz.close()
            raise self._bad(f"unpacks to {unpacked / 1e9:.1f} GB (limit "
                            f"{MAX_DATABASE_UNPACKED / 1e9:g} GB)")
        self.files = list(npz.files)
        self._read: dict[str, np.ndarray] = {}

    def _bad(self, problem: str) -> UserError:
        return UserError(f"{self.path}: {problem}; not a usable polar database (rebuild it "
                         "with scripts/build_polars.py, or unset polars / $PROPSCHED_POLARS "
                         "for the bundled one)", parameters=("polars",), file=self.path)

    def close(self) -> None:
        self._npz.close()

    def __getitem__(self, key: str) -> np.ndarray:
        if key in self._read:
            return self._read[key]
        if key not in self.files:
            raise self._bad(f"array {key!r} missing")
        try:
            arr = self._npz[key]
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
            raise self._bad(f"array {key!r} unreadable ({_reason(exc)})") from None
        kind = _KINDS.get(key, _TEXT if key.endswith("_title") else _NUMERIC)
        if arr.dtype.kind not in kind:
            raise self._bad(f"array {key!r} holds {arr.dtype.name} values, expected "
                            f"{'text' if kind == _TEXT else 'numbers'}")
        self._read[key] = arr
        self._check(key, arr)
        return arr

    def _shape(self, key: str, arr: np.ndarray, shape: tuple) -> None:
        if arr.shape != shape:
            raise self._bad(f"array {key!r} has shape {arr.shape}, expected {shape}")

    def _check(self, key: str, arr: np.ndarray) -> None:
        """The physical sanity of member ``key`` (and its shape against those it must fit)."""
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            bad = int(np.count_nonzero(~np.isfinite(arr)))
            raise self._bad(f"array {key!r} holds {bad} NaN or infinite values")
        def n_polars() -> int:
            return self["polar_re"].size

        def n_airfoils() -> int:
            return self["airfoil_names"].size

        if key == "alpha_deg":
            if arr.ndim != 1 or arr.size < 2 or np.any(np.diff(arr) <= 0):
                raise self._bad("alpha_deg must be a strictly increasing list of angles")
        elif key in ("cl", "cd"):
            self._shape(key, arr, (n_polars(), self["alpha_deg"].size))
            if key == "cd" and np.any(arr <= 0):
                raise self._bad(f"cd is <= 0 in {int(np.count_nonzero(arr <= 0))} entries "
                                "(drag is positive)")
        elif key in ("polar_re", "re_values"):
            if arr.ndim != 1 or arr.size == 0 or np.any(arr <= 0):
                raise self._bad(f"{key} must list positive Reynolds numbers")
            if key == "re_values" and not np.all(np.isin(self["polar_re"], arr)):
                raise self._bad("re_values must list the Reynolds number of every polar")
        elif key == "polar_airfoil":
            self._shape(key, arr, (n_polars(),))
            if arr.size and (arr.min() < 0 or arr.max() >= n_airfoils()):
                raise self._bad("polar_airfoil names an airfoil that is not in airfoil_names")
        elif key in ("alpha_trusted_min", "alpha_trusted_max", "alpha_max_ld", "cl_max"):
            self._shape(key, arr, (n_polars(),))
            if key == "alpha_trusted_max" and np.any(arr <= self["alpha_trusted_min"]):
                raise self._bad("alpha_trusted_max must exceed alpha_trusted_min")
        elif key == "airfoil_names":
            if arr.ndim != 1 or arr.size == 0:
                raise self._bad("airfoil_names must list at least one airfoil")
        elif key in ("airfoil_title", "airfoil_camber", "airfoil_korn_kappa"):
            self._shape(key, arr, (n_airfoils(),))
        elif key == "airfoil_thickness":
            self._shape(key, arr, (n_airfoils(),))
            if np.any((arr <= 0) | (arr >= 1)):
                raise self._bad("airfoil_thickness (t/c) must lie in (0, 1)")
        elif key == "airfoil_coords":
            if arr.ndim != 3 or arr.shape[0] != n_airfoils() or arr.shape[2] != 2:
                raise self._bad(f"airfoil_coords has shape {arr.shape}, expected "
                                f"({n_airfoils()}, points, 2)")


def _reason(exc: BaseException) -> str:
    return excerpt(f"{type(exc).__name__}: {exc}", 80).strip("'\"")


@contextmanager
def open_polar_database(path: str | os.PathLike):
    """The checked arrays of the polar database at ``path`` (:class:`PolarDatabaseFile`),
    closed when the block ends."""
    db = PolarDatabaseFile(Path(path))
    try:
        yield db
    finally:
        db.close()
