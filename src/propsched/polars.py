"""Airfoil polars: the shipped databases (package data ``propsched/data/polars_ncrit6.npz``,
the default, and ``polars_ncrit9.npz``, found through :mod:`importlib.resources`), user polar
CSVs, and the tabulated section polars the BEM evaluates.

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
from functools import cached_property, lru_cache
from importlib import resources
from pathlib import Path
from typing import Protocol

import numpy as np

from propsched.compressibility import (
    KORN_KAPPA_CONVENTIONAL,
    SectionMach,
    compressible,
)
from propsched.config import DATABASE_ENV as DATABASE_ENV  # re-exported: the variable name
from propsched.config import RunConfig
from propsched.config import current as current_config
from propsched.errors import UserError
from propsched.io import check_size, csv_data_line_numbers, found_columns_text
from propsched.io.validate import excerpt, open_polar_database
from propsched.reynolds import (
    ReynoldsPosition,
    hermite_weights,
    interpolate_levels,
    linear_weights,
    locate,
    log_levels,
    pchip_slopes,
)

#: Common angle-of-attack grid of every polar [deg].
ALPHA_GRID_DEG = np.linspace(-60.0, 60.0, 241)
ALPHA_GRID_RAD = np.radians(ALPHA_GRID_DEG)
# the grid for :func:`lookup` as 0-d arrays (an operation of an array with one skips the
# conversion of a Python float on every call, a third of its cost on a point's few dozen
# elements; the same bits)
_ALPHA_FIRST = np.array(float(ALPHA_GRID_RAD[0]))
_PER_ALPHA_STEP = np.array(1.0 / float(ALPHA_GRID_RAD[1] - ALPHA_GRID_RAD[0]))
_ALPHA_LAST_CELL = np.array(ALPHA_GRID_RAD.size - 1.000001)
_ZERO, _CD_FLOOR = np.array(0.0), np.array(1e-6)

#: transition settings (e^N Ncrit) whose full database ships as package data in
#: ``propsched/data/`` (:func:`bundled_database_name`): 6 "propeller-like" (free-stream and
#: blade-wake turbulence; the setting that reproduces measured propellers,
#: docs/theory/polars.md "Transition setting") and 9, XFOIL's standard low-turbulence tunnel
BUNDLED_NCRITS = (6.0, 9.0)
#: the transition setting of a run that names none (``RunConfig.ncrit`` None)
DEFAULT_NCRIT = 6.0
#: how to build a database for another transition setting (error messages, ``polars`` help)
BUILD_HINT = ("from a propsched source checkout, `python scripts/build_polars.py --ncrit {n:g} "
              "--out polars_ncrit{n:g}.npz` (needs the 'polars' extra: neuralfoil, "
              "aerosandbox), then give it as polars=polars_ncrit{n:g}.npz")


def bundled_database_name(ncrit: float | None = None) -> str:
    """File name of the bundled database for transition setting ``ncrit`` (None: the
    default :data:`DEFAULT_NCRIT`): ``polars_ncrit<N>.npz``, built by
    ``scripts/build_polars.py --ncrit N``."""
    return f"polars_ncrit{(DEFAULT_NCRIT if ncrit is None else ncrit):g}.npz"


def bundled_database_path(ncrit: float | None = None) -> Path:
    """The database shipped inside the installed package (``propsched/data/polars*.npz``)."""
    found = resources.files("propsched") / "data" / bundled_database_name(ncrit)
    if not isinstance(found, Path):  # e.g. imported from a zip archive
        raise UserError("propsched is not installed as plain files, so its bundled polar "
                        "database cannot be opened; give a polars.npz as polars=FILE",
                        parameters=("polars",))
    return found


def default_database_path(config: RunConfig | None = None) -> Path:
    """The database of ``config`` (default: the active :func:`propsched.config.current`): its
    ``polars`` file when set, else the bundled one for its ``ncrit``."""
    cfg = config if config is not None else current_config()
    if cfg.polars:
        return Path(cfg.polars)
    return bundled_database_path(cfg.ncrit)


def resolve_database_path(path: str | os.PathLike | None = None,
                          config: RunConfig | None = None) -> Path:
    """``path``, or :func:`default_database_path`; a UserError saying where it looked and
    how to fix it when the file does not exist."""
    cfg = config if config is not None else current_config()
    given = path is not None or bool(cfg.polars)
    found = Path(path) if path is not None else default_database_path(cfg)
    if found.is_file():
        return found
    if not given and cfg.ncrit not in (None, *BUNDLED_NCRITS):
        bundled = " and ".join(f"{n:g}" for n in BUNDLED_NCRITS)
        raise UserError(f"no bundled polar database for Ncrit {cfg.ncrit:g} (propsched ships "
                        f"Ncrit {bundled}); use ncrit {bundled.replace(' and ', ' or ')}, "
                        f"or build one: {BUILD_HINT.format(n=cfg.ncrit)}",
                        parameters=("ncrit", "polars"))
    if not given:
        raise UserError(f"the polar database shipped with propsched is missing ({found}); "
                        "reinstall propsched, or give a database as polars=FILE "
                        "(rebuild one with `python scripts/build_polars.py`)",
                        parameters=("polars",))
    raise UserError(f"polar database not found: {found}; give an existing polars.npz",
                    parameters=("polars",), file=found)


def compressibility_enabled() -> bool:
    """Whether the active run configuration corrects polars to the element Mach number."""
    return current_config().compressible


def config_key(config: RunConfig | None = None) -> tuple:
    """What a polar table built under ``config`` (default: the active one) depends on: the
    resolved database file, the compressibility model and the Reynolds mode (hashable)."""
    cfg = config if config is not None else current_config()
    try:
        db = str(resolve_database_path(None, cfg).resolve())
    except UserError:
        db = f"missing:{cfg.polars}:{cfg.ncrit}"
    return (db, cfg.compressibility, cfg.reynolds)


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
    #: the e^N transition setting the database was built with
    ncrit: float = 9.0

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
            if "ncrit" in data.files:
                arrays["ncrit"] = float(data["ncrit"][0])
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


@dataclass(frozen=True)
class PolarLevels:
    """One airfoil's polars at several Reynolds numbers ``re`` (L,) on the common grid:
    ``cl``, ``cd`` (L, n_alpha), trusted range per level (L,), one data range; interpolated in
    ``ln Re`` by :mod:`propsched.reynolds` (:meth:`at`, :meth:`on`). ``re`` None: one polar
    that holds at every Reynolds number (a CSV without an Re column)."""

    name: str
    re: np.ndarray | None
    cl: np.ndarray
    cd: np.ndarray
    alpha_data_min: float
    alpha_data_max: float
    alpha_trusted_min: np.ndarray
    alpha_trusted_max: np.ndarray
    thickness: float | None = None
    korn_kappa: float = KORN_KAPPA_CONVENTIONAL
    mach_ref: float = 0.0

    @classmethod
    def single(cls, polar: Polar) -> PolarLevels:
        return cls(polar.name, None if polar.re is None else np.array([polar.re]),
                   polar.cl[None], polar.cd[None], polar.alpha_data_min, polar.alpha_data_max,
                   np.array([polar.alpha_trusted_min]), np.array([polar.alpha_trusted_max]),
                   polar.thickness, polar.korn_kappa, polar.mach_ref)

    def at(self, re: float | None) -> Polar:
        """The polar at Reynolds number ``re`` (Hermite in ``ln Re``, clamped beyond the
        levels; None: the highest level)."""
        if self.re is None or self.re.size == 1 or re is None:
            k = -1
            cl, cd = self.cl[k], self.cd[k]
            lo, hi = float(self.alpha_trusted_min[k]), float(self.alpha_trusted_max[k])
            chosen = None if self.re is None else float(self.re[k])
        else:
            x = log_levels(self.re)
            cl = interpolate_levels(x, self.cl, re)
            cd = np.maximum(interpolate_levels(x, self.cd, re), 1e-6)
            pos = locate(x, re)
            w0, w1 = linear_weights(pos)
            j = int(pos.j)
            lo = float(w0 * self.alpha_trusted_min[j] + w1 * self.alpha_trusted_min[j + 1])
            hi = float(w0 * self.alpha_trusted_max[j] + w1 * self.alpha_trusted_max[j + 1])
            chosen = float(re)
        a_ld, cl_max = _polar_stats(cl, cd, lo, hi)
        return Polar(self.name, chosen, cl, cd, self.alpha_data_min, self.alpha_data_max, lo, hi,
                     a_ld, cl_max, self.thickness, self.korn_kappa, self.mach_ref)

    def on(self, re_grid: np.ndarray) -> PolarLevels:
        """These polars resampled onto the levels ``re_grid`` (exact at the own levels)."""
        if self.re is not None and np.array_equal(self.re, re_grid):
            return self
        polars = [self.at(float(r)) for r in re_grid]
        return PolarLevels(self.name, np.asarray(re_grid, dtype=float),
                           np.stack([p.cl for p in polars]), np.stack([p.cd for p in polars]),
                           self.alpha_data_min, self.alpha_data_max,
                           np.array([p.alpha_trusted_min for p in polars]),
                           np.array([p.alpha_trusted_max for p in polars]),
                           self.thickness, self.korn_kappa, self.mach_ref)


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


def csv_polars(path: str | os.PathLike, thickness: float | None = None
               ) -> list[tuple[float | None, Polar]]:
    """Read a user polar CSV with columns ``alpha_deg, cl, cd`` and optional ``Re``, ``mach``
    (any case, ``#`` comment lines allowed).

    Returns ``(Re, polar)`` per Reynolds number of the file in increasing order (one pair with
    Re None without an Re column); each table is resampled linearly onto the common grid, its
    own alpha range is both the data and the trusted range. ``mach`` (one value per file) is
    the Mach number the data were measured or computed at (default 0); the Mach correction
    starts from it. ``thickness``:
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
                            f"{excerpt(frame[col].iloc[bad[0]])} is not a finite number",
                            file=path, row=lines[bad[0]], column=col)
        frame[col] = values
    mach_ref = 0.0
    if "mach" in frame.columns:
        levels = np.unique(frame["mach"].to_numpy(dtype=float))
        if levels.size != 1 or not 0.0 <= levels[0] < 0.95:
            raise UserError(f"{path}: column mach must hold one value in 0..0.95 per file "
                            f"(found {', '.join(f'{m:g}' for m in levels)}); the Mach "
                            "correction starts from that one table")
        mach_ref = float(levels[0])
    if "Re" not in frame.columns:
        return [(None, _csv_polar(frame, path, None, thickness, mach_ref))]
    levels = np.unique(frame["Re"].to_numpy(dtype=float))
    if np.any(levels <= 0):
        raise UserError(f"{path}: column Re must be positive")
    return [(float(lv), _csv_polar(frame[frame["Re"] == lv], path, float(lv), thickness,
                                   mach_ref)) for lv in levels]


def _csv_polar(frame, path: Path, re: float | None, thickness, mach_ref: float) -> Polar:
    """The :class:`Polar` of the rows ``frame`` (one Reynolds number) of a polar CSV."""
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
    return Polar(name=path.stem, re=re, cl=cl, cd=cd, alpha_data_min=lo,
                 alpha_data_max=hi, alpha_trusted_min=lo, alpha_trusted_max=hi,
                 alpha_max_ld=a_ld, cl_max=cl_max, thickness=thickness, mach_ref=mach_ref)


def polar_from_csv(path: str | os.PathLike, re: float | None = None,
                   thickness: float | None = None) -> Polar:
    """The polar of a user polar CSV (:func:`csv_polars`) at the Reynolds number of the file
    nearest to ``re`` (geometrically; the lowest when ``re`` is None)."""
    found = csv_polars(path, thickness)
    if found[0][0] is None:
        return found[0][1]
    levels = np.array([lv for lv, _ in found])
    target = levels[0] if re is None else re
    return found[int(np.argmin(np.abs(np.log(levels / target))))][1]


def levels_from_csv(path: str | os.PathLike, thickness: float | None = None) -> PolarLevels:
    """Every Reynolds number of a user polar CSV as :class:`PolarLevels` (data and trusted
    range: the alpha range common to all of them)."""
    found = csv_polars(path, thickness)
    first = found[0][1]
    if found[0][0] is None:
        return PolarLevels.single(first)
    lo = max(p.alpha_data_min for _, p in found)
    hi = min(p.alpha_data_max for _, p in found)
    return PolarLevels(first.name, np.array([lv for lv, _ in found]),
                       np.stack([p.cl for _, p in found]), np.stack([p.cd for _, p in found]),
                       lo, hi, np.array([p.alpha_trusted_min for _, p in found]),
                       np.array([p.alpha_trusted_max for _, p in found]), thickness,
                       first.korn_kappa, first.mach_ref)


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
            #: the e^N transition setting the database was built with
            self.ncrit = float(data["ncrit"][0]) if "ncrit" in data.files else 9.0  # before
            # the key existed every database was built at NeuralFoil's default n_crit 9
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

    def airfoil_levels(self, name: str) -> PolarLevels:
        """Every polar of airfoil ``name`` as :class:`PolarLevels` (increasing Re)."""
        rows = np.flatnonzero(self.polar_airfoil == self.airfoil_index(name))
        if rows.size == 0:
            raise UserError(f"airfoil {name!r} has no polar in the database")
        rows = rows[np.argsort(self.polar_re[rows])]
        af = self.polar_airfoil[rows[0]]
        return PolarLevels(
            name=str(self.airfoil_names[af]), re=self.polar_re[rows].copy(),
            cl=self.cl[rows], cd=self.cd[rows],
            alpha_data_min=float(ALPHA_GRID_RAD[0]), alpha_data_max=float(ALPHA_GRID_RAD[-1]),
            alpha_trusted_min=self.alpha_trusted_min[rows],
            alpha_trusted_max=self.alpha_trusted_max[rows],
            thickness=float(self.airfoil_thickness[af]),
            korn_kappa=float(self.airfoil_korn_kappa[af]))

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


def physics_record(config: RunConfig | None = None) -> dict:
    """The polar physics a result was computed with (``config``, default the active one), for
    the ``physics`` block of a summary.json: the database file's name and its transition
    setting (read from the file, so a ``--polars`` database reports its own), the
    compressibility model and the Reynolds-number rule."""
    cfg = config if config is not None else current_config()
    path = resolve_database_path(None, cfg)
    return {"polar_database": path.name, "ncrit": _load_cached(path.resolve()).ncrit,
            "compressibility": cfg.compressibility, "reynolds": cfg.reynolds}


@lru_cache(maxsize=4)
def _load_cached(path: Path) -> PolarDatabase:
    return PolarDatabase(path)


@dataclass(frozen=True)
class ElementReynolds:
    """Per-element Reynolds data of a Reynolds-dependent table (flat, like the element
    offsets): ``offsets`` into the table at the element's lower level, the Hermite
    weights (n, 4) of :func:`mix_weights`, the linear weights (2, n)
    of its trusted range and ``in_range`` (False: clamped to the database's Re range);
    ``position``: the elements' :class:`~propsched.reynolds.ReynoldsPosition` (flat) for
    the stall data and trusted range at the same Re (None: not kept)."""

    offsets: np.ndarray
    weights: np.ndarray
    in_range: np.ndarray
    position: ReynoldsPosition | None = None

    def take(self, idx) -> ElementReynolds:
        return ElementReynolds(self.offsets[idx], self.weights[idx], self.in_range[idx])

    def position_as(self, shape) -> ReynoldsPosition | None:
        """:attr:`position` reshaped to ``shape`` (the elements' array shape)."""
        p = self.position
        return None if p is None else ReynoldsPosition(
            p.j.reshape(shape), p.t.reshape(shape), p.h.reshape(shape),
            p.in_range.reshape(shape))


def _pack_rows(cl: np.ndarray, cd: np.ndarray, log_re: np.ndarray | None) -> np.ndarray:
    """One row per table grid point for a single gather: ``(cl, dcl, cd, dcd)`` (Re-less
    tables, rows in (..., n_alpha) order), or also the ``ln Re`` slopes ``(m_cl, dm_cl, m_cd,
    dm_cd)`` of tables (..., L, n_alpha), rows in (..., n_alpha, L) order: the two levels an
    element mixes are adjacent rows (one cache line apart). ``d*`` is the step to the next
    angle (the step of a table's last angle is never used: indices stop at n - 2)."""
    if log_re is not None:
        return _pack_level_rows([cl, cd, pchip_slopes(log_re, cl, -2),
                                 pchip_slopes(log_re, cd, -2)])
    cols = [np.asarray(c, dtype=float) for c in (cl, cd)]
    # written in place into the packed array (one pass per column, no temporaries)
    out = np.empty((*cols[0].shape, 2 * len(cols)))
    for k, c in enumerate(cols):
        out[..., 2 * k] = c
        step = out[..., 2 * k + 1]
        np.subtract(c[..., 1:], c[..., :-1], out=step[..., :-1])
        step[..., -1] = 0.0
    return out.reshape(-1, out.shape[-1])


def _pack_level_rows(cols) -> np.ndarray:
    """:func:`_pack_rows` of a Reynolds-dependent table's columns ``cols`` (each (..., L,
    n_alpha)): each value column written once into the angle-major, level-minor packed
    array, then every angle step in one subtraction along the packed angle axis (the same
    values as column by column, ~0.55x the time of stepping each transposed column: the
    packed array is written in fewer strided passes)."""
    cols = [np.asarray(c, dtype=float) for c in cols]
    out = np.empty((*cols[0].shape[:-2], cols[0].shape[-1], cols[0].shape[-2], len(cols), 2))
    for k, c in enumerate(cols):
        out[..., k, 0] = np.swapaxes(c, -1, -2)
    np.subtract(out[..., 1:, :, :, 0], out[..., :-1, :, :, 0], out=out[..., :-1, :, :, 1])
    out[..., -1, :, :, 1] = 0.0
    return out.reshape(-1, 2 * len(cols))


def stall_columns(trusted_min, trusted_max) -> slice:
    """The columns of the common grid that :func:`stall_stats` reads for trusted ranges
    ``trusted_min/max`` (broadcasting): from the first grid angle inside any range to the
    last one, or from the grid's first angle where some range holds none (its stall data
    are then that angle's). Over these columns every range's extremes are those over the
    whole grid (a design batch's ranges span ~1/3 of it)."""
    grid = ALPHA_GRID_RAD
    lo, hi = np.broadcast_arrays(np.asarray(trusted_min, dtype=float) - 1e-12,
                                 np.asarray(trusted_max, dtype=float) + 1e-12)
    if lo.size == 0:
        return slice(0, grid.size)
    first = grid.searchsorted(lo, side="left")  # the first angle >= lo
    end = grid.searchsorted(hi, side="right")  # past the last angle <= hi
    some = (end > first) & ~np.isnan(lo) & ~np.isnan(hi)
    if not some.all():
        return slice(0, max(int(end[some].max()) if some.any() else 0, 1))
    return slice(int(first.min()), int(end.max()))


def stall_stats(cl: np.ndarray, trusted_min, trusted_max, columns: slice | None = None
                ) -> np.ndarray:
    """``(alpha_clmin, alpha_clmax, cl_min, cl_max)`` (4, ...) of polars ``cl`` (..., n_alpha)
    on the common grid within their trusted ranges (...): the stall angles and lift extremes
    the Mach correction keeps (:func:`propsched.compressibility.compressible`). Only the
    grid columns :func:`stall_columns` are read; ``columns``: ``cl`` holds only those
    (..., columns) (e.g. a mix computed there alone)."""
    if columns is None:
        columns = stall_columns(trusted_min, trusted_max)
        cl = np.asarray(cl)[..., columns]
    grid = ALPHA_GRID_RAD[columns]
    inside = ((grid >= np.asarray(trusted_min)[..., None] - 1e-12)
              & (grid <= np.asarray(trusted_max)[..., None] + 1e-12))
    hi = np.where(inside, cl, -np.inf)
    lo = np.where(inside, cl, np.inf)
    i_max, i_min = np.argmax(hi, axis=-1), np.argmin(lo, axis=-1)
    return np.stack([grid[i_min], grid[i_max], np.take_along_axis(cl, i_min[..., None], -1)[..., 0],
                     np.take_along_axis(cl, i_max[..., None], -1)[..., 0]])


class ReynoldsWindowExceeded(Exception):
    """An element of a windowed table (:attr:`TableRows.window`) needs a Reynolds level
    pair outside the levels packed for its row: the caller evaluates again with the whole
    table (never a RuntimeError: the BEM's inflow search catches those)."""


@dataclass(frozen=True)
class TableRows:
    """The storage the one tabulated kernel (:func:`lookup`) reads: ``packed`` rows of
    :func:`_pack_rows` (value and step to the next angle side by side: one gather per
    element and level), or for Re-less tables that are evaluated too few times to repay the
    packing (a design batch's blends) the ``plain`` flat ``(cl, cd)`` arrays (two gathers
    per element). ``n_levels``: Reynolds levels per (design, section) row (packed only).
    :attr:`pairs` views the packed rows of a Reynolds-dependent table two at a time."""

    packed: np.ndarray | None = None
    plain: tuple[np.ndarray, np.ndarray] | None = None
    n_levels: int = 1
    #: the rows hold a window of ``n_levels`` consecutive levels of each (design, section)
    #: row (:meth:`PolarTable.__init__` ``level_start``): every element's level pair is
    #: checked to lie inside it (:meth:`check_window`) when its offsets are made
    window: bool = False

    def check_window(self, offsets) -> None:
        """Raise :class:`ReynoldsWindowExceeded` unless every element offset (row base +
        lower level - the row's first packed level) of a windowed table selects a level pair
        inside its row's window (nothing to check otherwise): the remainder by the row length
        ``n_levels x n_alpha`` is the pair's position in the window (a pair below the window
        wraps to the previous row's end, far beyond ``n_levels - 2``). Called where
        :class:`ElementReynolds` offsets are made (:meth:`TabulatedPolars.element_reynolds`,
        :meth:`propsched.bem.CasePolars.rows`), once per element rather than per
        :func:`lookup` (the BEM's inflow search reads the same elements many times)."""
        if self.window and np.any(np.remainder(offsets, self.n_levels * ALPHA_GRID_RAD.size)
                                  > self.n_levels - 2):
            raise ReynoldsWindowExceeded(f"an element's Re needs levels outside the "
                                         f"{self.n_levels} packed for its row")

    @cached_property
    def pairs(self) -> np.ndarray:
        """Row ``k`` of the packed rows followed by row ``k + 1`` (a read-only (N - 1, 8)
        view, no copy): an element's two bracketing Re levels in one gather."""
        rows = np.ascontiguousarray(self.packed)
        n, width = rows.shape
        return np.lib.stride_tricks.as_strided(rows, shape=(n - 1, 2 * width),
                                               strides=rows.strides, writeable=False)

    @cached_property
    def level_step(self) -> np.ndarray:
        """:attr:`n_levels` as a 0-d index array (a cheaper operand of :func:`lookup`'s row
        arithmetic than a Python int; the same values)."""
        return np.array(self.n_levels, dtype=np.intp)

    @classmethod
    def pack(cls, cl: np.ndarray, cd: np.ndarray, log_re: np.ndarray | None) -> TableRows:
        return cls(packed=_pack_rows(cl, cd, log_re),
                   n_levels=1 if log_re is None else int(np.size(log_re)))


def mix_weights(pos: ReynoldsPosition) -> np.ndarray:
    """The Hermite weights of :func:`propsched.reynolds.hermite_weights` at ``pos`` as
    :func:`lookup` reads them: (..., 4), ordered like the value and ``ln Re`` slope of the
    lower level, then of the upper level, in a row pair of :attr:`TableRows.pairs`."""
    w0, w1, v0, v1 = hermite_weights(pos)
    out = np.empty((*np.shape(w0), 4))  # filled column by column: cheaper than np.stack
    for k, w in enumerate((w0, v0, w1, v1)):
        out[..., k] = w
    return out


def lookup(table: TableRows, offsets, alpha, weights=None):
    """The one tabulated-polar kernel: ``(cl, cd)`` at ``alpha`` of the table rows
    ``offsets + i`` (linear in alpha on the common grid, clamped at its ends), and with the
    Hermite ``weights`` (..., 4) of :func:`mix_weights` of a Reynolds-dependent table
    (packed ``table``, ``offsets`` at the element's lower level) the mix of the element's
    two bracketing Re levels (:mod:`propsched.reynolds`): the weights applied to the value
    and step columns of the two levels' rows in one contraction, then the step scaled by
    the position in the alpha cell. Its smooth counterpart for the mission NLP, the same data
    and the same Re rule with cubic B-splines in alpha, is
    :class:`propsched.schedule.casadi_polars.SmoothPolars`."""
    x = (np.asarray(alpha) - _ALPHA_FIRST) * _PER_ALPHA_STEP
    x = np.minimum(np.maximum(x, _ZERO), _ALPHA_LAST_CELL)  # np.clip, cheaper on small arrays
    i = x.astype(np.intp)
    frac = x - i
    if table.plain is not None:
        cl, cd = table.plain
        k = offsets + i
        cl0, cd0 = cl[k], cd[k]
        return cl0 + frac * (cl[k + 1] - cl0), cd0 + frac * (cd[k + 1] - cd0)
    rows = table.packed
    if weights is None:
        g = np.take(rows, offsets + i, axis=0)
        return g[..., 0] + frac * g[..., 1], g[..., 2] + frac * g[..., 3]
    g = table.pairs[offsets + i * table.level_step]  # levels j, j + 1 (np.take would copy)
    # g (..., 16) as (..., 4, 4): (value at j, slope at j, value at j+1, slope at j+1) x
    # (cl, its alpha step, cd, its alpha step); h: the four columns mixed in ln Re
    h = np.einsum("...k,...kc->...c", weights, g.reshape(*g.shape[:-1], 4, 4))
    return h[..., 0] + frac * h[..., 1], np.maximum(h[..., 2] + frac * h[..., 3], _CD_FLOOR)


class RotorPolar(Protocol):
    """What the BEM (:mod:`propsched.bem`) asks of a rotor's section polars: called as
    ``polar(alpha, mach=None, re=None) -> (cl, cd)`` with ``alpha`` (..., P, S) (``mach``:
    element Mach numbers, used when ``section_mach`` is not None; ``re``: element Reynolds
    numbers, needed when ``reynolds_dependent``), with the data and trusted alpha ranges
    (..., S) and :meth:`trusted_range` at the element Re. Implemented by the tabulated
    polars (:class:`TabulatedPolars`) and by the NLP's spline polars
    (:class:`propsched.schedule.casadi_polars.SmoothPolarTable`)."""

    section_mach: SectionMach | None
    compressibility: str
    alpha_data_min: np.ndarray
    alpha_data_max: np.ndarray
    alpha_trusted_min: np.ndarray
    alpha_trusted_max: np.ndarray

    @property
    def reynolds_dependent(self) -> bool: ...

    def trusted_range(self, re=None) -> tuple[np.ndarray, np.ndarray]: ...

    def __call__(self, alpha, mach=None, re=None) -> tuple[np.ndarray, np.ndarray]: ...


class PolarArrays(Protocol):
    """Re-less section polars given as plain arrays on the common grid (``cl, cd``
    (D, S, n_alpha), ranges (D or 1, S), optional Mach data): the input of
    :meth:`propsched.bem.CasePolars.from_table` besides a :class:`PolarTable` (e.g. the
    design loop's blends, :class:`propsched.design.blade.SectionPolars`)."""

    cl: np.ndarray
    cd: np.ndarray
    alpha_data_min: np.ndarray
    alpha_data_max: np.ndarray
    alpha_trusted_min: np.ndarray
    alpha_trusted_max: np.ndarray
    section_mach: SectionMach | None
    compressibility: str


class TabulatedPolars:
    """The one tabulated polar model (a :class:`RotorPolar`): linear interpolation in alpha on
    the common grid, for Reynolds-dependent tables the Hermite rule in ln Re between levels
    (:mod:`propsched.reynolds`) with the trusted range and stall data linear in ln Re, and
    the Mach correction of :func:`propsched.compressibility.compressible` on top, all through
    :func:`lookup`. The BEM's fast paths use the per-element views (:meth:`element_offsets`,
    :meth:`element_reynolds`, :meth:`element_mach_data`, :meth:`at`).

    Subclasses (:class:`PolarTable`, :class:`propsched.bem.CasePolars`) set ``_table``
    (:class:`TableRows`), ``_offset`` (row offsets (..., 1, S) broadcasting against alpha
    (..., P, S)), ``_mach`` (:class:`SectionMach` arrays laid out like ``_offset``, or None),
    ``stall`` ((4, ..., S[, L]) :func:`stall_stats`, or None: no stall limits), ``log_re``,
    ``compressibility``, the ``alpha_*`` ranges (..., S) and, for a Reynolds-dependent
    table, ``level_trusted_min/max`` (..., S, L)."""

    _table: TableRows
    _offset: np.ndarray
    _mach: SectionMach | None
    stall: np.ndarray | None
    log_re: np.ndarray | None
    compressibility: str

    @property
    def reynolds_dependent(self) -> bool:
        return self.log_re is not None

    def __call__(self, alpha, mach=None, re=None):
        if self.log_re is None:
            cl, cd = lookup(self._table, self._offset, alpha)
        else:
            if re is None:
                raise ValueError("a Reynolds-dependent polar table needs the element Re")
            shape = np.broadcast_shapes(np.shape(alpha), np.shape(re), self._offset.shape)
            el = self.element_reynolds(shape, np.broadcast_to(re, shape).reshape(-1))
            cl, cd = lookup(self._table, el.offsets.reshape(shape), alpha,
                            el.weights.reshape(*shape, 4))
        if mach is None or self._mach is None:
            return cl, cd
        stall = None if self.stall is None else (alpha, *self.stall_data(re))
        return compressible(cl, cd, mach, self._mach, model=self.compressibility, stall=stall)

    def stall_data(self, re=None, pos: ReynoldsPosition | None = None):
        """:func:`stall_stats` at the element Reynolds numbers ``re`` (..., n_points,
        n_sections), linear in ln Re between levels (a Re-less table: (..., 1, n_sections));
        ``pos``: :func:`~propsched.reynolds.locate` of ``re`` when already known."""
        return level_values(self.log_re, self.stall[..., None, :, :] if self.log_re is not None
                            else self.stall[..., None, :], re, pos)

    def stall_and_trusted(self, re, pos: ReynoldsPosition):
        """``(stall_data(re, pos), trusted_range(re, pos))`` of a Reynolds-dependent table
        (the same values): both level sets mixed in one gather where their layouts agree
        (the BEM's set-up of one point needs both)."""
        levels = self._stall_trusted_levels
        if levels is None:
            return self.stall_data(re, pos), self.trusted_range(re, pos)
        rows = _linear_in_levels(pos, levels)
        return list(rows[:-2]), (rows[-2], rows[-1])

    @cached_property
    def _stall_trusted_levels(self) -> np.ndarray | None:
        """The stall data's levels of :meth:`stall_data` followed by :attr:`_trusted_levels`
        ((6, ..., 1, S, L), built once), or None where their shapes differ."""
        stall = self.stall[..., None, :, :]
        trusted = self._trusted_levels
        if stall.shape[1:] != trusted.shape[1:]:
            return None
        return np.concatenate([stall, trusted])

    def element_offsets(self, shape) -> np.ndarray:
        """Flat table offsets of every element of an ``alpha`` array of ``shape`` (for
        :meth:`at`)."""
        return np.broadcast_to(self._offset, shape).reshape(-1)

    def element_reynolds(self, shape, re_flat, offsets=None) -> ElementReynolds:
        """:class:`ElementReynolds` of the elements of an ``alpha`` array of ``shape`` at the
        flat Reynolds numbers ``re_flat`` (``offsets``: their :meth:`element_offsets` when
        already known)."""
        pos = locate(self.log_re, re_flat)
        if offsets is None:
            offsets = self.element_offsets(shape)
        offsets = offsets + pos.j
        self._table.check_window(offsets)
        return ElementReynolds(offsets, mix_weights(pos), pos.in_range, pos)

    def trusted_range(self, re=None, pos: ReynoldsPosition | None = None):
        """Trusted alpha range ``(lo, hi)`` at the element Reynolds numbers ``re`` (shape
        (..., n_points, n_sections); ``pos``: their :func:`~propsched.reynolds.locate` when
        already known); a Re-less table returns its (..., 1, n_sections) range."""
        if self.log_re is None or re is None:
            return self.alpha_trusted_min[..., None, :], self.alpha_trusted_max[..., None, :]
        lo, hi = _linear_in_levels(locate(self.log_re, re) if pos is None else pos,
                                   self._trusted_levels)
        return lo, hi

    @cached_property
    def _trusted_levels(self) -> np.ndarray:
        """``level_trusted_min/max`` as :func:`level_trusted` stacks them, (2, ..., 1, S, L),
        built once (:meth:`trusted_range` of every analysis of the table)."""
        return np.stack(np.broadcast_arrays(self.level_trusted_min[..., None, :, :],
                                            self.level_trusted_max[..., None, :, :]))

    def element_mach_data(self, shape) -> SectionMach | None:
        """The Mach-correction data of every element of an ``alpha`` array of ``shape``, flat
        like :meth:`element_offsets` (None for Mach-0 polars)."""
        if self._mach is None:
            return None
        return SectionMach(*(np.broadcast_to(a, shape).reshape(-1) for a in
                             (self._mach.thickness, self._mach.kappa, self._mach.mach_ref)))

    def at(self, offsets, reynolds: ElementReynolds | None = None):
        """``alpha -> (cl, cd)`` of the flat elements with table ``offsets`` (Mach 0; for a
        Reynolds-dependent table ``reynolds`` of those elements, whose offsets are used)."""
        table = self._table
        if reynolds is None:
            return lambda alpha: lookup(table, offsets, alpha)
        return lambda alpha: lookup(table, reynolds.offsets, alpha, reynolds.weights)


class PolarTable(TabulatedPolars):
    """Stacked tabulated polars ``cl, cd`` of shape ``(..., n_sections, n_alpha)`` on the common
    grid, or with ``log_re`` (L,) the ``ln Re`` of L Reynolds levels, ``(..., n_sections, L,
    n_alpha)`` (each section at each level); evaluated by the one kernel :func:`lookup`
    (:class:`TabulatedPolars`) with one vectorised gather per level.

    Calling it with ``alpha`` of shape ``(..., n_points, n_sections)`` (the BEM layout: designs x
    operating points x sections, the design axis broadcasting with the table's leading axes)
    returns ``(cl, cd)`` of the same shape; a Reynolds-dependent table also needs the element
    Reynolds numbers ``re`` (same shape; clamped to the levels). Angles beyond the grid are
    clamped to its ends (the BEM flags them through ``alpha_data_*``). With ``section_mach``
    (per-section :class:`~propsched.compressibility.SectionMach` arrays of shape
    (..., n_sections)), ``table(alpha, mach)`` returns the polars corrected to the element Mach
    numbers ``mach`` (same shape as ``alpha``); without it ``mach`` is ignored.

    ``alpha_trusted_min/max`` (..., n_sections) hold the trusted range of a Re-less table, and
    of a Reynolds-dependent one its range at the levels' intersection (conservative);
    :meth:`trusted_range` gives the range at the element Reynolds numbers (``level_trusted_*``
    (..., n_sections, L) interpolated linearly in ``ln Re``).
    """

    def __init__(self, cl: np.ndarray, cd: np.ndarray, alpha_data_min, alpha_data_max,
                 alpha_trusted_min, alpha_trusted_max, section_mach: SectionMach | None = None,
                 log_re: np.ndarray | None = None, compressibility: str = "karman-tsien",
                 stall: np.ndarray | None = None, rows: TableRows | None = None,
                 level_start=None):
        self.cl = np.ascontiguousarray(cl, dtype=float)
        self.cd = np.ascontiguousarray(cd, dtype=float)
        self.log_re = None if log_re is None else np.asarray(log_re, dtype=float)
        self.compressibility = compressibility
        self.alpha_data_min = np.asarray(alpha_data_min, dtype=float)
        self.alpha_data_max = np.asarray(alpha_data_max, dtype=float)
        tmin = np.asarray(alpha_trusted_min, dtype=float)
        tmax = np.asarray(alpha_trusted_max, dtype=float)
        #: (4, ..., n_sections[, L]) stall angles and lift extremes (:func:`stall_stats`;
        #: ``stall``: those values if the caller knows them already)
        self.stall = stall_stats(self.cl, tmin, tmax) if stall is None else stall
        if self.log_re is not None:
            self.level_trusted_min, self.level_trusted_max = tmin, tmax
            tmin, tmax = tmin.max(axis=-1), tmax.min(axis=-1)
        self.alpha_trusted_min, self.alpha_trusted_max = tmin, tmax
        n_alpha = ALPHA_GRID_RAD.size
        n_lev = 1 if self.log_re is None else self.log_re.size
        if rows is not None:  # packed by the caller (a window of levels: ``level_start``)
            n_lev = rows.n_levels
        lead = self.cl.shape[:-2] if self.log_re is None else self.cl.shape[:-3]
        n_sec = self.cl.shape[len(lead)]
        # row offset of each (design, section) table in the flattened array, laid out so it
        # broadcasts against alpha of shape (*lead, n_points, n_sections)
        flat = np.arange(int(np.prod(lead, dtype=int)) * n_sec).reshape(*lead, 1, n_sec)
        self._offset = flat * (n_alpha * n_lev)
        #: (*lead, n_sections) first database level packed for each (design, section) row
        #: (a windowed table: ``cl``, ``cd`` hold those ``rows.n_levels`` levels,
        #: ``log_re`` and the trusted ranges all of them), or None
        self.level_start = None
        if level_start is not None:  # offset + the element's level j: the row's pair j
            self.level_start = np.asarray(level_start, dtype=np.intp)
            self._offset = self._offset - self.level_start[..., None, :]
        self._table = rows if rows is not None else TableRows.pack(self.cl, self.cd,
                                                                   self.log_re)
        self.section_mach = section_mach
        self._mach = None
        if section_mach is not None:  # (*lead, 1, S): broadcasts like the row offsets
            self._mach = SectionMach(*(np.broadcast_to(np.asarray(a, dtype=float),
                                                       (*lead, n_sec))[..., None, :]
                                       for a in (section_mach.thickness, section_mach.kappa,
                                                 section_mach.mach_ref)))

    def case_offsets(self, d) -> np.ndarray:
        """Row offsets (K, 1, S) of design rows ``d`` (K,) of a table with one leading
        design axis (:meth:`propsched.bem.CasePolars.from_table`)."""
        return self._offset.reshape(-1, *self._offset.shape[-2:])[d]

    @classmethod
    def stack(cls, tables: list[PolarTable]) -> PolarTable:
        """Stack per-propeller tables (all with the same number of sections and the same Re
        levels) along a new leading design axis (compressible only if every table is)."""
        if any(t.level_start is not None for t in tables):
            raise ValueError("windowed Reynolds tables cannot be stacked")
        mach = None
        first = tables[0]
        if all(t.section_mach is not None for t in tables):
            n_sec = [t.alpha_data_min.shape for t in tables]
            mach = SectionMach(*(np.stack([np.broadcast_to(getattr(t.section_mach, f), n)
                                           for t, n in zip(tables, n_sec, strict=True)])
                                 for f in ("thickness", "kappa", "mach_ref")))
        if first.log_re is not None:
            if any(t.log_re is None or not np.array_equal(t.log_re, first.log_re)
                   for t in tables):
                raise ValueError("stacked Reynolds-dependent tables need the same Re levels")
            tmin = np.stack([t.level_trusted_min for t in tables])
            tmax = np.stack([t.level_trusted_max for t in tables])
        else:
            tmin = np.stack([t.alpha_trusted_min for t in tables])
            tmax = np.stack([t.alpha_trusted_max for t in tables])
        return cls(np.stack([t.cl for t in tables]), np.stack([t.cd for t in tables]),
                   np.stack([np.broadcast_to(t.alpha_data_min, t.alpha_trusted_min.shape)
                             for t in tables]),
                   np.stack([np.broadcast_to(t.alpha_data_max, t.alpha_trusted_max.shape)
                             for t in tables]),
                   tmin, tmax, mach, first.log_re, first.compressibility)


def level_values(log_re, levels, re, pos: ReynoldsPosition | None = None):
    """Per-level values ``levels`` (k, ..., L) at Reynolds numbers ``re`` (linear in ln Re,
    clamped beyond the levels; ``pos``: :func:`~propsched.reynolds.locate` of ``re`` when
    already known): a list of k arrays; a Re-less table (``log_re`` None) returns its k
    arrays as they are."""
    if log_re is None or re is None:
        return list(levels if log_re is None else levels[..., -1])
    return list(_linear_in_levels(locate(log_re, re) if pos is None else pos, levels))


def level_trusted(log_re, level_min, level_max, re, pos: ReynoldsPosition | None = None):
    """The trusted range ``(lo, hi)`` at Reynolds numbers ``re`` from per-level ranges
    ``level_min/max`` (..., L) broadcasting against ``re`` (...,): linear in ``ln Re``,
    clamped beyond the levels (``pos``: as in :func:`level_values`)."""
    lo, hi = _linear_in_levels(locate(log_re, re) if pos is None else pos,
                               np.stack(np.broadcast_arrays(level_min, level_max)))
    return lo, hi


def _linear_in_levels(pos, levels):
    """The k per-level arrays ``levels`` (k, ..., L) at the positions ``pos`` (of
    :func:`propsched.reynolds.locate` of Reynolds numbers ``re``), linear in ``ln Re``:
    (k, *shape), ``shape`` the broadcast of ``re`` and ``levels`` (...), two gathers for
    all k (indexing the levels' own rows: nothing of ``shape`` x L is built; the row and
    level indices broadcast against each other in the gather, no copies of them)."""
    w0, w1 = linear_weights(pos)
    rows = levels.reshape(levels.shape[0], -1, levels.shape[-1])  # (k, rows, L)
    row = np.arange(rows.shape[1]).reshape(levels.shape[1:-1])
    return w0 * rows[:, row, pos.j] + w1 * rows[:, row, pos.j + 1]
