"""Airfoil polars: the shipped database (package data ``propsched/data/polars.npz``, found
through :mod:`importlib.resources`), user polar CSVs, and the tabulated section polars the BEM
evaluates.

Every polar lives on one uniform angle-of-attack grid (the database grid, -60..60 deg in
0.5 deg steps), so that the polars of many sections and many designs can be stacked into one
array and evaluated with a single vectorised gather (:class:`PolarTable`).

The database format is described in ``polars/README.md``; it is loaded with
``np.load(..., allow_pickle=False)``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from propsched.compressibility import KORN_KAPPA_CONVENTIONAL, SectionMach, compressible
from propsched.errors import UserError
from propsched.io import check_size, csv_data_line_numbers, found_columns_text
from propsched.io.validate import excerpt, open_polar_database

#: Common angle-of-attack grid of every polar [deg].
ALPHA_GRID_DEG = np.linspace(-60.0, 60.0, 241)
ALPHA_GRID_RAD = np.radians(ALPHA_GRID_DEG)

#: environment variable naming another database file (the CLI's ``--polars FILE`` sets it)
DATABASE_ENV = "PROPSCHED_POLARS"
#: ``on`` (default) or ``off``: whether section polars are corrected to the element Mach number
#: (CLI ``--compressibility``); an environment variable so that worker processes inherit it.
COMPRESSIBILITY_ENV = "PROPSCHED_COMPRESSIBILITY"


def set_compressibility(on: bool) -> None:
    """Switch the Mach correction of every polar table built afterwards (on by default; off
    reproduces the paper's Mach-0 polars)."""
    os.environ[COMPRESSIBILITY_ENV] = "on" if on else "off"


def compressibility_enabled() -> bool:
    """The current ``--compressibility`` setting (``$PROPSCHED_COMPRESSIBILITY``)."""
    value = os.environ.get(COMPRESSIBILITY_ENV, "on").strip().lower()
    if value not in ("on", "off"):
        raise UserError(f"${COMPRESSIBILITY_ENV} must be 'on' or 'off', got {value!r}")
    return value == "on"


#: file name of the database shipped as package data in ``propsched/data/``
BUNDLED_DATABASE = "polars.npz"


def bundled_database_path() -> Path:
    """The database shipped inside the installed package (``propsched/data/polars.npz``)."""
    found = resources.files("propsched") / "data" / BUNDLED_DATABASE
    if not isinstance(found, Path):  # e.g. imported from a zip archive
        raise UserError("propsched is not installed as plain files, so its bundled polar "
                        f"database cannot be opened; set ${DATABASE_ENV} to a polars.npz")
    return found


def default_database_path() -> Path:
    """``$PROPSCHED_POLARS`` when set, else :func:`bundled_database_path`."""
    env = os.environ.get(DATABASE_ENV)
    if env:
        return Path(env)
    return bundled_database_path()


def resolve_database_path(path: str | os.PathLike | None = None) -> Path:
    """``path``, or :func:`default_database_path`; a UserError saying where it looked and
    how to fix it when the file does not exist."""
    from_env = path is None and bool(os.environ.get(DATABASE_ENV))
    found = Path(path) if path is not None else default_database_path()
    if found.is_file():
        return found
    if path is None and not from_env:
        raise UserError(f"the polar database shipped with propsched is missing ({found}); "
                        "reinstall propsched, or give a database with --polars FILE or "
                        f"${DATABASE_ENV} (rebuild one with `python scripts/build_polars.py`)")
    raise UserError(f"polar database not found: {found}"
                    + (f" (from ${DATABASE_ENV}; unset it to use the bundled database)"
                       if from_env else "; give an existing polars.npz"))


@dataclass(frozen=True)
class AirfoilCatalogue:
    """The airfoil list of a polar database without its polar tables: names, titles,
    thickness and camber per airfoil, the airfoil and Re of each polar. Read by
    :func:`load_catalogue` from only those members of the npz, so listing the airfoils does
    not decompress the cl/cd arrays (nor depend on which other arrays the database holds)."""

    path: Path
    airfoil_names: np.ndarray
    airfoil_title: np.ndarray
    airfoil_thickness: np.ndarray
    airfoil_camber: np.ndarray
    polar_airfoil: np.ndarray
    polar_re: np.ndarray

    @property
    def n_polars(self) -> int:
        return int(self.polar_re.size)


def load_catalogue(path: str | os.PathLike | None = None) -> AirfoilCatalogue:
    """The :class:`AirfoilCatalogue` of the database at ``path`` (default: as
    :func:`load_database`)."""
    found = resolve_database_path(path)
    names = ("airfoil_names", "airfoil_title", "airfoil_thickness", "airfoil_camber",
             "polar_airfoil", "polar_re")
    try:
        with open_polar_database(found) as data:  # members are read (and checked) on access
            arrays = {k: data[k] for k in names}
    except (OSError, ValueError, KeyError) as exc:
        raise UserError(f"{found}: not a readable polar database ({exc})") from None
    return AirfoilCatalogue(path=found, **arrays)


#: Why the database build rejects an airfoil (``rejected_reason`` codes, polars/README.md).
REJECTION_TEXT = {
    "too_thin": "thinner than the 6 % t/c the build accepts",
    "too_thick": "thicker than the 30 % t/c the build accepts",
    "blunt_trailing_edge": "trailing-edge gap over 4 % chord",
    "cst_fit_error": "NeuralFoil's 8+8 CST shape cannot represent it within 0.003 c",
    "no_trusted_polar": "no Reynolds number gave a usable trusted alpha range",
    "resampling_error": "its coordinates could not be resampled within 0.002 c",
    "surface_misses_trailing_edge": "a surface of the coordinate file stops short of the "
                                    "trailing edge",
    "parse_error": "its coordinate file could not be read",
}


@dataclass(frozen=True)
class Polar:
    """One airfoil polar on the common grid :data:`ALPHA_GRID_RAD`.

    ``alpha_data_*`` bound the angles where the table holds data (outside, values are held
    constant and the BEM flags the case); ``alpha_trusted_*`` bound the range the source trusts
    (NeuralFoil confidence, or the CSV's own range). ``thickness`` (t/c, None if unknown),
    ``korn_kappa`` and ``mach_ref`` (the Mach number the table holds at) feed the Mach
    correction (:mod:`propsched.compressibility`).
    """

    name: str
    re: float | None
    cl: np.ndarray
    cd: np.ndarray
    alpha_data_min: float
    alpha_data_max: float
    alpha_trusted_min: float
    alpha_trusted_max: float
    alpha_max_ld: float
    cl_max: float
    thickness: float | None = None
    korn_kappa: float = KORN_KAPPA_CONVENTIONAL
    mach_ref: float = 0.0

    @property
    def label(self) -> str:
        return self.name if self.re is None else f"{self.name}@Re={self.re:.3g}"


def _polar_stats(cl: np.ndarray, cd: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """Alpha of max cl/cd and cl_max inside the trusted range [lo, hi] (rad)."""
    inside = (ALPHA_GRID_RAD >= lo - 1e-12) & (ALPHA_GRID_RAD <= hi + 1e-12)
    ld = np.where(inside, cl / np.maximum(cd, 1e-6), -np.inf)
    return float(ALPHA_GRID_RAD[int(np.argmax(ld))]), float(np.max(np.where(inside, cl, -np.inf)))


#: the columns of a polar CSV, by their lower-case spelling (any case is accepted)
POLAR_COLUMNS = {"alpha_deg": "alpha_deg", "cl": "cl", "cd": "cd", "re": "Re",
                 "mach": "mach"}


def _polar_columns(frame, path: Path):
    """``frame`` with its columns named alpha_deg, cl, cd (and Re) whatever their case; a
    UserError saying what was found (and hinting at the delimiter) when one is missing."""
    found = [str(c).strip() for c in frame.columns]
    frame.columns = [POLAR_COLUMNS.get(c.lower(), c) for c in found]
    missing = [c for c in ("alpha_deg", "cl", "cd") if c not in frame.columns]
    if missing:
        hint = (" (name the angle column alpha_deg, in degrees)"
                if "alpha" in [c.lower() for c in found] else "")
        raise UserError(f"{path}: missing column(s) {', '.join(missing)}; "
                        f"{found_columns_text(found)}{hint}; a polar CSV needs "
                        "alpha_deg,cl,cd (any case) and optionally Re, mach, comma separated")
    return frame


def polar_from_csv(path: str | os.PathLike, re: float | None = None,
                   thickness: float | None = None) -> Polar:
    """Read a user polar CSV with columns ``alpha_deg, cl, cd`` and optional ``Re``, ``mach``
    (any case, ``#`` comment lines allowed).

    With several Reynolds numbers in the file, ``re`` picks the nearest (geometrically);
    the table is resampled linearly onto the common grid, its own alpha range is both the data
    and the trusted range. ``mach`` (one value per file) is the Mach number the data were
    measured or computed at (default 0); the Mach correction starts from it. ``thickness``:
    the section's t/c, needed by the drag-rise model.
    """
    import pandas as pd

    path = check_size(Path(path), "polar")
    try:
        frame = pd.read_csv(path, comment="#")
    except FileNotFoundError:
        raise UserError(f"polar file not found: {path}") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read polar file ({exc.strerror})") from None
    except (ValueError, UnicodeDecodeError, pd.errors.ParserError) as exc:
        raise UserError(f"{path}: cannot read as CSV ({exc}); expected columns alpha_deg,cl,cd"
                        ) from None
    frame = _polar_columns(frame, path)
    lines = csv_data_line_numbers(path)
    if len(lines) != len(frame):  # quoted line breaks: fall back to counting rows
        lines = list(range(2, len(frame) + 2))
    optional = tuple(c for c in ("Re", "mach") if c in frame.columns)
    for col in ("alpha_deg", "cl", "cd", *optional):
        values = pd.to_numeric(frame[col], errors="coerce")
        bad = np.flatnonzero(~np.isfinite(values.to_numpy(dtype=float)))
        if bad.size:
            raise UserError(f"{path}: line {lines[bad[0]]}, column {col}: "
                            f"{excerpt(frame[col].iloc[bad[0]])} is not a finite number")
        frame[col] = values
    chosen_re = None
    if "Re" in frame.columns:
        levels = np.unique(frame["Re"].to_numpy(dtype=float))
        if np.any(levels <= 0):
            raise UserError(f"{path}: column Re must be positive")
        target = levels[0] if re is None else re
        chosen_re = float(levels[np.argmin(np.abs(np.log(levels / target)))])
        frame = frame[frame["Re"] == chosen_re]
    mach_ref = 0.0
    if "mach" in frame.columns:
        levels = np.unique(frame["mach"].to_numpy(dtype=float))
        if levels.size != 1 or not 0.0 <= levels[0] < 0.95:
            raise UserError(f"{path}: column mach must hold one value in 0..0.95 per file "
                            f"(found {', '.join(f'{m:g}' for m in levels)}); the Mach "
                            "correction starts from that one table")
        mach_ref = float(levels[0])
    frame = frame.sort_values("alpha_deg")
    alpha = np.radians(frame["alpha_deg"].to_numpy(dtype=float))
    if alpha.size < 3 or np.any(np.diff(alpha) <= 0):
        raise UserError(f"{path}: need at least 3 distinct alpha_deg values per Reynolds number")
    if np.any(frame["cd"].to_numpy() <= 0):
        raise UserError(f"{path}: column cd must be positive")
    cl = np.interp(ALPHA_GRID_RAD, alpha, frame["cl"].to_numpy(dtype=float))
    cd = np.interp(ALPHA_GRID_RAD, alpha, frame["cd"].to_numpy(dtype=float))
    lo, hi = max(alpha[0], ALPHA_GRID_RAD[0]), min(alpha[-1], ALPHA_GRID_RAD[-1])
    a_ld, cl_max = _polar_stats(cl, cd, lo, hi)
    return Polar(name=path.stem, re=chosen_re, cl=cl, cd=cd, alpha_data_min=lo,
                 alpha_data_max=hi, alpha_trusted_min=lo, alpha_trusted_max=hi,
                 alpha_max_ld=a_ld, cl_max=cl_max, thickness=thickness, mach_ref=mach_ref)


class PolarDatabase:
    """The shipped polar database: airfoils x Reynolds numbers on the common alpha grid."""

    def __init__(self, path: str | os.PathLike | None = None):
        self.path = resolve_database_path(path)
        with open_polar_database(self.path) as data:  # io.validate: physical sanity
            self.airfoil_names = data["airfoil_names"].astype(str)
            self.airfoil_thickness = data["airfoil_thickness"].astype(float)
            self.airfoil_camber = data["airfoil_camber"].astype(float)
            self.airfoil_coords = data["airfoil_coords"].astype(float)
            self.airfoil_title = data["airfoil_title"].astype(str)
            self.polar_airfoil = data["polar_airfoil"].astype(int)
            self.polar_re = data["polar_re"].astype(float)
            self.cl = data["cl"].astype(float)
            self.cd = data["cd"].astype(float)
            self.alpha_trusted_min = np.radians(data["alpha_trusted_min"].astype(float))
            self.alpha_trusted_max = np.radians(data["alpha_trusted_max"].astype(float))
            self.alpha_max_ld = np.radians(data["alpha_max_ld"].astype(float))
            self.cl_max = data["cl_max"].astype(float)
            self.re_values = np.unique(data["re_values"].astype(float))
            alpha = data["alpha_deg"].astype(float)
            n_af = self.airfoil_names.size
            self.airfoil_korn_kappa = (data["airfoil_korn_kappa"].astype(float)
                                       if "airfoil_korn_kappa" in data.files
                                       else np.full(n_af, KORN_KAPPA_CONVENTIONAL))
            self.rejected = {}  # name -> (reason, t/c, camber) of airfoils the build dropped
            if "rejected_names" in data.files:
                self.rejected = {
                    str(n): (str(r), float(t), float(c)) for n, r, t, c in zip(
                        data["rejected_names"], data["rejected_reason"],
                        data["rejected_thickness"], data["rejected_camber"], strict=True)}
        if not np.allclose(alpha, ALPHA_GRID_DEG):
            raise UserError(f"{self.path}: alpha grid differs from -60..60 deg step 0.5")
        self._index = {name: i for i, name in enumerate(self.airfoil_names)}
        # names are unique ignoring case too (checked by tests/test_polar_database.py)
        self._index_lower = {name.lower(): i for i, name in enumerate(self.airfoil_names)}

    @property
    def n_polars(self) -> int:
        return int(self.polar_re.size)

    def airfoil_index(self, name: str) -> int:
        """Row of airfoil ``name`` in the airfoil arrays; the case of the name does not
        matter (``NACA653218`` is ``naca653218``)."""
        try:
            return self._index[name] if name in self._index else self._index_lower[name.lower()]
        except KeyError:
            pass
        if name in self.rejected:
            reason, thickness, camber = self.rejected[name]
            why = REJECTION_TEXT.get(reason, reason.replace("_", " "))
            if thickness < 0:  # the build could not read its geometry
                raise UserError(f"airfoil {name!r} is not in the database: the build rejected "
                                f"it ({why}); give its polar as a CSV (polars/README.md)")
            similar = ", ".join(self.similar_airfoils(thickness, camber))
            raise UserError(
                f"airfoil {name!r} (t/c {100 * thickness:.1f} %, camber {100 * camber:.1f} %) "
                f"is not in the database: the build rejected it ({why}); sections of similar "
                f"thickness and camber: {similar}; or give its polar as a CSV "
                "(polars/README.md)")
        close = [n for n in self.airfoil_names if name.lower() in n.lower()][:5]
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise UserError(f"unknown airfoil {name!r}{hint}; list them with "
                        "`python -m propsched polars list --match TEXT`")

    def similar_airfoils(self, thickness: float, camber: float, count: int = 5) -> list[str]:
        """Names of the ``count`` airfoils nearest in (t/c, camber), both in chords."""
        dist = np.hypot(self.airfoil_thickness - thickness, self.airfoil_camber - camber)
        return [str(self.airfoil_names[i]) for i in np.argsort(dist, kind="stable")[:count]]

    def polar_index(self, name: str, re: float | None = None) -> int:
        """Index of the polar of airfoil ``name`` at the database Re nearest to ``re``
        (geometrically; the largest available Re when ``re`` is None)."""
        rows = np.flatnonzero(self.polar_airfoil == self.airfoil_index(name))
        if rows.size == 0:
            raise UserError(f"airfoil {name!r} has no polar in the database")
        if re is None:
            return int(rows[np.argmax(self.polar_re[rows])])
        if not (re > 0 and math.isfinite(re)):
            raise UserError(f"Reynolds number must be positive, got {re!r}")
        return int(rows[np.argmin(np.abs(np.log(self.polar_re[rows] / re)))])

    def polar(self, index: int) -> Polar:
        """The polar stored at row ``index``."""
        return Polar(
            name=str(self.airfoil_names[self.polar_airfoil[index]]),
            re=float(self.polar_re[index]),
            cl=self.cl[index], cd=self.cd[index],
            alpha_data_min=float(ALPHA_GRID_RAD[0]), alpha_data_max=float(ALPHA_GRID_RAD[-1]),
            alpha_trusted_min=float(self.alpha_trusted_min[index]),
            alpha_trusted_max=float(self.alpha_trusted_max[index]),
            alpha_max_ld=float(self.alpha_max_ld[index]), cl_max=float(self.cl_max[index]),
            thickness=float(self.airfoil_thickness[self.polar_airfoil[index]]),
            korn_kappa=float(self.airfoil_korn_kappa[self.polar_airfoil[index]]),
        )

    def coordinates(self, name: str) -> np.ndarray:
        """Unit-chord coordinates (npts, 2) of airfoil ``name``, Selig order."""
        return self.airfoil_coords[self.airfoil_index(name)]


def load_database(path: str | os.PathLike | None = None) -> PolarDatabase:
    """The polar database at ``path``, by default ``$PROPSCHED_POLARS`` or the bundled one
    (cached per resolved file)."""
    return _load_cached(resolve_database_path(path).resolve())


@lru_cache(maxsize=4)
def _load_cached(path: Path) -> PolarDatabase:
    return PolarDatabase(path)


class PolarTable:
    """Stacked tabulated polars ``cl, cd`` of shape ``(..., n_sections, n_alpha)`` on the common
    grid, evaluated by linear interpolation with one vectorised gather.

    Calling it with ``alpha`` of shape ``(..., n_points, n_sections)`` (the BEM layout: designs x
    operating points x sections, the design axis broadcasting with the table's leading axes)
    returns ``(cl, cd)`` of the same shape. Angles beyond the grid are clamped to its ends
    (the BEM flags them through ``alpha_data_*``). With ``section_mach`` (per-section
    :class:`~propsched.compressibility.SectionMach` arrays of shape (..., n_sections)),
    ``table(alpha, mach)`` returns the polars corrected to the element Mach numbers ``mach``
    (same shape as ``alpha``); without it ``mach`` is ignored.
    """

    def __init__(self, cl: np.ndarray, cd: np.ndarray, alpha_data_min, alpha_data_max,
                 alpha_trusted_min, alpha_trusted_max, section_mach: SectionMach | None = None):
        self.cl = np.ascontiguousarray(cl, dtype=float)
        self.cd = np.ascontiguousarray(cd, dtype=float)
        self.alpha_data_min = np.asarray(alpha_data_min, dtype=float)
        self.alpha_data_max = np.asarray(alpha_data_max, dtype=float)
        self.alpha_trusted_min = np.asarray(alpha_trusted_min, dtype=float)
        self.alpha_trusted_max = np.asarray(alpha_trusted_max, dtype=float)
        self._alpha0 = float(ALPHA_GRID_RAD[0])
        self._dalpha = float(ALPHA_GRID_RAD[1] - ALPHA_GRID_RAD[0])
        self._n = ALPHA_GRID_RAD.size
        lead = self.cl.shape[:-2]
        n_sec = self.cl.shape[-2]
        # row offset of each (design, section) table in the flattened array, laid out so it
        # broadcasts against alpha of shape (*lead, n_points, n_sections)
        rows = np.arange(int(np.prod(lead, dtype=int)) * n_sec).reshape(*lead, 1, n_sec)
        self._offset = rows * self._n
        # one row per grid point: (cl, dcl, cd, dcd) so that a single gather serves both
        # coefficients (the slope of a row's last point is never used: indices stop at n - 2)
        flat_cl, flat_cd = self.cl.reshape(-1), self.cd.reshape(-1)
        self._rows = np.stack([flat_cl, np.append(np.diff(flat_cl), 0.0),
                               flat_cd, np.append(np.diff(flat_cd), 0.0)], axis=1)
        self.section_mach = section_mach
        self._mach = None
        if section_mach is not None:  # (*lead, 1, S): broadcasts like the row offsets
            self._mach = SectionMach(*(np.broadcast_to(np.asarray(a, dtype=float),
                                                       (*lead, n_sec))[..., None, :]
                                       for a in (section_mach.thickness, section_mach.kappa,
                                                 section_mach.mach_ref)))

    def __call__(self, alpha, mach=None):
        cl, cd = self._interp(alpha, self._offset)
        if mach is None or self._mach is None:
            return cl, cd
        return compressible(cl, cd, mach, self._mach)

    def element_offsets(self, shape) -> np.ndarray:
        """Flat table offsets of every element of an ``alpha`` array of ``shape`` (for
        :meth:`at`)."""
        return np.broadcast_to(self._offset, shape).reshape(-1)

    def element_mach_data(self, shape) -> SectionMach | None:
        """The Mach-correction data of every element of an ``alpha`` array of ``shape``, flat
        like :meth:`element_offsets` (None for Mach-0 polars)."""
        if self._mach is None:
            return None
        return SectionMach(*(np.broadcast_to(a, shape).reshape(-1) for a in
                             (self._mach.thickness, self._mach.kappa, self._mach.mach_ref)))

    def at(self, offsets):
        """``alpha -> (cl, cd)`` of the flat elements with table ``offsets`` (Mach 0)."""
        return lambda alpha: self._interp(alpha, offsets)

    def _interp(self, alpha, offset):
        x = (np.asarray(alpha) - self._alpha0) * (1.0 / self._dalpha)
        x = np.clip(x, 0.0, self._n - 1.000001)
        i = x.astype(np.intp)
        frac = x - i
        g = np.take(self._rows, offset + i, axis=0)
        return g[..., 0] + frac * g[..., 1], g[..., 2] + frac * g[..., 3]

    @classmethod
    def stack(cls, tables: list[PolarTable]) -> PolarTable:
        """Stack per-propeller tables (all with the same number of sections) along a new
        leading design axis (compressible only if every table is)."""
        mach = None
        if all(t.section_mach is not None for t in tables):
            mach = SectionMach(*(np.stack([np.broadcast_to(getattr(t.section_mach, f),
                                                           t.cl.shape[:-1]) for t in tables])
                                 for f in ("thickness", "kappa", "mach_ref")))
        return cls(np.stack([t.cl for t in tables]), np.stack([t.cd for t in tables]),
                   np.stack([t.alpha_data_min for t in tables]),
                   np.stack([t.alpha_data_max for t in tables]),
                   np.stack([t.alpha_trusted_min for t in tables]),
                   np.stack([t.alpha_trusted_max for t in tables]), mach)
