"""Propeller definition: the :class:`Propeller` dataclass and its versioned JSON format.

A propeller has a diameter, hub/diameter ratio, blade count, blade sections (r/R, chord,
twist at zero pitch offset) and airfoil stations (r/R + a database airfoil and Reynolds number,
or a user polar CSV). Each section's polar is the linear mix of the two neighbouring station
polars (as JavaProp/OptProp blend 9 sections between each pair of the 4 design stations); its
shape (for the structure model) is the same mix of the station coordinates.

JSON schema (``format_version`` 1) — see README "Propeller JSON"::

    {"format": "propsched.propeller", "format_version": 1, "name": "...",
     "diameter_m": 1.879, "hub_ratio": 0.225, "blades": 8,
     "stations": [{"r_over_R": 0.225, "airfoil": "fx74cl6140", "re": 1e6},
                  {"r_over_R": 0.48, "polar_csv": "my_polar.csv"}, ...],
     "sections": {"r_over_R": [...], "chord_m": [...], "twist_deg": [...]},
     "structure": {"shank": {...}},          (optional, see :class:`Shank`)
     "operating": {"rpm": [800, 1250], ...}, (optional: the aircraft's envelope,
                                              :mod:`propsched.envelope`)
     "polars": {"ncrit": 6},                 (optional: the transition setting the
                                              propeller was designed with)
     "design": {...free-form provenance...}}
"""

from __future__ import annotations

import json
import math
import os
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from importlib import resources
from itertools import pairwise
from pathlib import Path

import numpy as np

from propsched.compressibility import SectionMach, incompressible_lift
from propsched.config import RunConfig
from propsched.config import current as current_config
from propsched.envelope import Envelope, envelope_from_json
from propsched.errors import InputWarning, UserError
from propsched.io import read_json, write_json_atomic
from propsched.io.validate import check_name, excerpt, unknown_names
from propsched.polars import (
    Polar,
    PolarLevels,
    PolarTable,
    config_key,
    levels_from_csv,
    load_database,
)
from propsched.reynolds import log_levels

FORMAT = "propsched.propeller"
FORMAT_VERSION = 1
N_SECTIONS = 31  # 4 design stations + 9 interpolated between each pair (paper section 3.2)


@dataclass(frozen=True)
class AirfoilStation:
    """An airfoil at radius ``r_over_R``: a database airfoil (+ Re choice) or a polar CSV
    (+ its section's ``thickness`` t/c, which the Mach drag-rise model needs)."""

    r_over_R: float
    airfoil: str | None = None
    re: float | None = None
    polar_csv: str | None = None
    thickness: float | None = None

    def to_json(self) -> dict:
        out: dict = {"r_over_R": self.r_over_R}
        if self.polar_csv is not None:
            out["polar_csv"] = self.polar_csv
            if self.thickness is not None:
                out["thickness"] = self.thickness
        else:
            out["airfoil"] = self.airfoil
        if self.re is not None:
            out["re"] = self.re
        return out


@dataclass(frozen=True)
class Sections:
    """Blade elements for the BEM: radius, integration width, chord, twist (SI, rad)."""

    r_m: np.ndarray
    dr_m: np.ndarray
    chord_m: np.ndarray
    twist_rad: np.ndarray


@dataclass(frozen=True)
class Shank:
    """Structural blade root: a solid elliptic (round if both axes are equal) section held by
    the pitch-change bearing, blended into the airfoil sections.

    The beam is clamped at ``clamp_r_over_R`` (the bearing; may lie inside the hub), the shank
    section is constant out to ``end_r_over_R``, and its section constants blend linearly into
    those of the airfoil sections between ``end_r_over_R`` and ``blend_end_r_over_R``.
    ``major_axis_m`` lies along the chord, ``minor_axis_m`` across it. Structure only: the BEM
    still sees the airfoil sections from the hub to the tip.
    """

    clamp_r_over_R: float
    end_r_over_R: float
    blend_end_r_over_R: float
    major_axis_m: float
    minor_axis_m: float
    note: str = ""

    def to_json(self) -> dict:
        out = {"clamp_r_over_R": self.clamp_r_over_R, "end_r_over_R": self.end_r_over_R,
               "blend_end_r_over_R": self.blend_end_r_over_R,
               "major_axis_m": self.major_axis_m, "minor_axis_m": self.minor_axis_m}
        if self.note:
            out["note"] = self.note
        return out


#: Blended polar tables of the propellers seen in this process (:meth:`Propeller.polar_table`),
#: oldest dropped first beyond POLAR_TABLE_CACHE_SIZE.
POLAR_TABLE_CACHE_SIZE = 32
_POLAR_TABLES: dict[tuple, PolarTable] = {}


@dataclass(frozen=True)
class Propeller:
    """A propeller geometry (SI inside: metres, radians)."""

    name: str
    diameter_m: float
    hub_ratio: float
    blades: int
    stations: tuple[AirfoilStation, ...]
    r_over_R: np.ndarray
    chord_m: np.ndarray
    twist_rad: np.ndarray
    design: dict = field(default_factory=dict)
    base_dir: str = "."  # folder that relative polar_csv paths are resolved against
    shank: Shank | None = None  # structural root (structure model only)
    operating: Envelope | None = None  # the aircraft's envelope (defaults of later stages)
    #: the rest of the JSON ``structure`` block (material, construction, sizing: read by
    #: propsched.structure; kept as JSON here)
    structure_info: dict = field(default_factory=dict)
    #: the e^N transition setting of the polars the propeller was designed with (JSON
    #: ``"polars": {"ncrit": N}``): the later stages' default (:func:`propeller_ncrit`)
    ncrit: float | None = None
    #: what the propeller was read from (the JSON file), for messages; not part of its value
    source: str = field(default="", compare=False)

    @property
    def radius_m(self) -> float:
        return 0.5 * self.diameter_m

    @property
    def hub_radius_m(self) -> float:
        return self.hub_ratio * self.radius_m

    @property
    def twist75_rad(self) -> float:
        """Twist at r/R = 0.75 (:func:`twist75`): blade angle beta_75 = twist75 + pitch offset."""
        return float(twist75(self.r_over_R, self.twist_rad))

    def sections(self) -> Sections:
        """Blade elements: the stored sections, each integrated over the cell between the
        midpoints to its neighbours, bounded by the hub and the tip (midpoint rule)."""
        r = self.r_over_R * self.radius_m
        edges = np.concatenate(([self.hub_radius_m], 0.5 * (r[1:] + r[:-1]), [self.radius_m]))
        return Sections(r_m=r, dr_m=np.diff(edges), chord_m=self.chord_m, twist_rad=self.twist_rad)

    def station_weights(self) -> np.ndarray:
        """(n_sections, n_stations) linear blending weights of the station airfoils."""
        return blend_weights([s.r_over_R for s in self.stations], self.r_over_R)

    def station_levels(self) -> list[PolarLevels]:
        """The polars of each station at every Reynolds number of its source (database rows
        of its airfoil, or the Re values of its polar CSV)."""
        out = []
        for s in self.stations:
            if s.polar_csv is not None:
                path = Path(s.polar_csv)
                if not path.is_absolute():
                    path = Path(self.base_dir) / path
                out.append(levels_from_csv(path, s.thickness))
            else:
                db = load_database()  # its own errors name the database, not the station
                with self._naming_station(s):
                    out.append(db.airfoil_levels(s.airfoil))
        return out

    @contextmanager
    def _naming_station(self, station: AirfoilStation):
        """A UserError about a station's airfoil (not in the database) restated with the
        propeller and the station it comes from: the message named the airfoil only."""
        try:
            yield
        except UserError as exc:
            where = self.source or f"propeller {excerpt(self.name, 60)}"
            k = self.stations.index(station)
            raise UserError(f"{where}: stations[{k}] (r/R = {station.r_over_R:g}): {exc}",
                            parameters=exc.parameters, file=self.source or exc.file,
                            fix=exc.fix) from None

    def station_polars(self) -> list[Polar]:
        """The polar of each station at its fixed ``re`` (the paper's station Reynolds number;
        interpolated in ln Re between the source's levels, the highest level without ``re``)."""
        return [lv.at(s.re) for s, lv in zip(self.stations, self.station_levels(), strict=True)]

    def polar_table(self, compressibility: bool | str | None = None,
                    config: RunConfig | None = None) -> PolarTable:
        """Blended section polars with their data/trusted ranges under ``config`` (default:
        the active :func:`propsched.config.current`): with Reynolds mode ``"flight"`` a
        Reynolds-dependent table (n_sections x L x n_alpha over the stations' Re levels, each
        element at its own Re in the BEM), with ``"station"`` one polar per section from the
        stations' fixed ``re``; corrected to the element Mach number unless its
        compressibility is ``"off"``. ``compressibility`` (True/False or a model name)
        overrides the configuration's model.

        Computed once per process for a given set of stations, sections, polar-CSV files
        (the key holds each CSV's size and modification time, so an edited file is re-read)
        and configuration (database file, models); the table is shared between calls: read
        it, do not modify it."""
        cfg = config if config is not None else current_config()
        if compressibility is not None:
            model = {True: "karman-tsien", False: "off"}.get(compressibility, compressibility)
            cfg = cfg.replace(compressibility=model)
        key = (self._polar_key(), config_key(cfg))
        table = _POLAR_TABLES.get(key)
        if table is None:
            weights = self.station_weights()
            if cfg.reynolds == "station":
                table = blend_polars(self.station_polars(), weights, cfg.compressibility)
            else:
                table = blend_levels(self.station_levels(), weights, cfg.compressibility)
            _POLAR_TABLES[key] = table
            while len(_POLAR_TABLES) > POLAR_TABLE_CACHE_SIZE:
                _POLAR_TABLES.pop(next(iter(_POLAR_TABLES)))
        return table

    def _polar_key(self) -> tuple:
        """What :meth:`polar_table` depends on (hashable)."""
        files = []
        for s in self.stations:
            if s.polar_csv is not None:
                path = Path(s.polar_csv)
                path = path if path.is_absolute() else Path(self.base_dir) / path
                try:
                    st = path.stat()
                    files.append((str(path), st.st_size, st.st_mtime_ns))
                except OSError:
                    files.append((str(path), None, None))  # the read reports the error
        return (self.stations, np.asarray(self.r_over_R, dtype=float).tobytes(),
                str(self.base_dir), tuple(files))

    def section_coordinates(self) -> np.ndarray:
        """Unit-chord section shapes (n_sections, npts, 2), blended like the polars.

        Stations given by a polar CSV have no shape: they raise a UserError here."""
        db = load_database()
        coords = []
        for s in self.stations:
            if s.airfoil is None:
                raise UserError(f"station at r/R={s.r_over_R} uses a polar CSV and has no "
                                "airfoil shape; the structure model needs database airfoils "
                                "(or give a sections table)", parameters=("sections",))
            with self._naming_station(s):
                coords.append(db.coordinates(s.airfoil))
        return np.einsum("sk,kpd->spd", self.station_weights(), np.stack(coords))

    def to_json(self) -> dict:
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "name": self.name,
            "diameter_m": self.diameter_m,
            "hub_ratio": self.hub_ratio,
            "blades": self.blades,
            "stations": [s.to_json() for s in self.stations],
            "sections": {
                "r_over_R": [round(float(v), 8) for v in self.r_over_R],
                "chord_m": [round(float(v), 8) for v in self.chord_m],
                "twist_deg": [round(math.degrees(v), 6) for v in self.twist_rad],
            },
            **({"structure": {**({"shank": self.shank.to_json()} if self.shank else {}),
                              **self.structure_info}}
               if self.shank or self.structure_info else {}),
            **({"operating": self.operating.to_json()} if self.operating else {}),
            **({"polars": {"ncrit": self.ncrit}} if self.ncrit is not None else {}),
            "design": self.design,
        }

    def save(self, path: str | os.PathLike) -> None:
        write_json_atomic(path, self.to_json())


def twist75(r_over_R, twist_rad):
    """Twist at 75 % radius, linear in the section table (``np.interp``: constant beyond the
    first/last section), the reference of the blade angle ``beta_75 = twist75 + pitch``.

    Row-wise for (..., S) arrays with increasing ``r_over_R``; returns shape (...,)."""
    x = np.asarray(r_over_R, dtype=float)
    y = np.asarray(twist_rad, dtype=float)
    x, y = np.broadcast_arrays(x, y)
    j = np.clip(np.sum(x <= 0.75, axis=-1, keepdims=True), 1, x.shape[-1] - 1)
    x0, x1 = np.take_along_axis(x, j - 1, -1)[..., 0], np.take_along_axis(x, j, -1)[..., 0]
    y0, y1 = np.take_along_axis(y, j - 1, -1)[..., 0], np.take_along_axis(y, j, -1)[..., 0]
    t = np.clip(0.75 - x0, 0.0, x1 - x0)  # clamped at the table's ends
    return y0 + (y1 - y0) / (x1 - x0) * t


def blend_weights(station_r, section_r) -> np.ndarray:
    """Linear interpolation weights (n_sections, n_stations); constant beyond the end stations."""
    station_r = np.asarray(station_r, dtype=float)
    section_r = np.asarray(section_r, dtype=float)
    eye = np.eye(station_r.size)
    return np.stack([np.interp(section_r, station_r, eye[k]) for k in range(station_r.size)],
                    axis=1)


def per_design(values, weights) -> np.ndarray:
    """Values at the stations (N, K) of N designs blended by ``weights`` (S, K), e.g.
    :func:`blend_weights`: (N, S), each design's sums on their own (``np.einsum``). A BLAS
    product ``values @ weights.T`` rounds a one-design batch (a matrix-vector kernel)
    otherwise than a batch of two or more (a matrix-matrix kernel), which made a design's
    evaluation depend on its batch."""
    return np.einsum("nk,sk->ns", values, weights)


def _model(compressibility: bool | str) -> str:
    """The compressibility model name of a bool (True: Karman-Tsien) or model name."""
    return {True: "karman-tsien", False: "off"}.get(compressibility, compressibility)


def _incompressible(polars, model: str):
    """The polars with the lift of those given at a reference Mach number > 0 converted to
    incompressible values (:func:`propsched.compressibility.incompressible_lift`), which the
    Mach correction starts from."""
    if model == "off":
        return polars
    return [replace(p, cl=incompressible_lift(p.cl, p.mach_ref, p.thickness, model))
            if p.mach_ref > 0 and p.thickness is not None else p for p in polars]


def _section_mach(polars, weights, model: str) -> SectionMach | None:
    """Blended t/c, Korn factor and reference Mach of the sections (None: Mach-0 polars; a
    UserError if a polar CSV station gives no ``thickness``)."""
    if model == "off":
        return None
    missing = [p.name for p in polars if p.thickness is None]
    if missing:
        raise UserError(f"polar CSV {missing[0]!r} has no section thickness: add "
                        "\"thickness\": t/c to its station in the propeller JSON (the Mach "
                        "drag-rise model needs it) or run with compressibility off",
                        parameters=("compressibility",))
    return SectionMach(*(weights @ np.array([getattr(p, f) for p in polars])
                         for f in ("thickness", "korn_kappa", "mach_ref")))


def _intersect(used, values, reduce):
    """Per section, the max (``reduce`` np.max) or min of ``values`` (stations along the
    last axis, leading axes broadcasting) over the stations the section mixes."""
    v = np.asarray(values, dtype=float)
    fill = -np.inf if reduce is np.max else np.inf
    return reduce(np.where(used, v, fill), axis=-1)


def blend_polars(polars: list[Polar], weights: np.ndarray,
                 compressibility: bool | str = False) -> PolarTable:
    """Section polars as the weighted mix of the station polars; a section's data and trusted
    ranges are the intersection of those of the stations it mixes. With ``compressibility``
    (True or a model name of :mod:`propsched.compressibility`) the sections also get blended
    t/c, Korn factor and reference Mach for the Mach correction."""
    model = _model(compressibility)
    polars = _incompressible(polars, model)
    cl = np.stack([p.cl for p in polars])
    cd = np.stack([p.cd for p in polars])
    used = weights > 1e-12
    return PolarTable(
        weights @ cl, weights @ cd,
        _intersect(used, [p.alpha_data_min for p in polars], np.max),
        _intersect(used, [p.alpha_data_max for p in polars], np.min),
        _intersect(used, [p.alpha_trusted_min for p in polars], np.max),
        _intersect(used, [p.alpha_trusted_max for p in polars], np.min),
        _section_mach(polars, weights, model), compressibility=model if model != "off"
        else "karman-tsien")


def reynolds_grid(levels: list[PolarLevels]) -> np.ndarray | None:
    """The union of the stations' Reynolds levels (None when no station depends on Re)."""
    found = [lv.re for lv in levels if lv.re is not None]
    return np.unique(np.concatenate(found)) if found else None


def blend_levels(levels: list[PolarLevels], weights: np.ndarray,
                 compressibility: bool | str = False) -> PolarTable:
    """Reynolds-dependent section polars: each station resampled onto the union of the
    stations' Re levels (:meth:`PolarLevels.on`; a polar without Re holds at all of them), then
    mixed per level as :func:`blend_polars` does (trusted range per level: the intersection
    over the mixed stations). A single level gives a Re-less table."""
    grid = reynolds_grid(levels)
    if grid is None or grid.size == 1:
        return blend_polars([lv.at(None) for lv in levels], weights, compressibility)
    model = _model(compressibility)
    on = [lv.on(grid) if lv.re is not None else PolarLevels(
        lv.name, grid, np.repeat(lv.cl, grid.size, 0), np.repeat(lv.cd, grid.size, 0),
        lv.alpha_data_min, lv.alpha_data_max, np.repeat(lv.alpha_trusted_min, grid.size),
        np.repeat(lv.alpha_trusted_max, grid.size), lv.thickness, lv.korn_kappa, lv.mach_ref)
        for lv in levels]
    on = _incompressible(on, model)
    mach = _section_mach(on, weights, model)
    return mix_levels(weights, np.stack([lv.cl for lv in on]), np.stack([lv.cd for lv in on]),
                      np.array([lv.alpha_data_min for lv in on]),
                      np.array([lv.alpha_data_max for lv in on]),
                      np.stack([lv.alpha_trusted_min for lv in on], axis=-1),
                      np.stack([lv.alpha_trusted_max for lv in on], axis=-1), mach,
                      grid, model)


def mix_levels(weights, cl, cd, data_min, data_max, trusted_min, trusted_max,
               section_mach: SectionMach | None, re_grid, model: str,
               stall=None) -> PolarTable:
    """The Reynolds-dependent section table of :func:`blend_levels` from K station polars on
    common Re levels ``re_grid`` (L,): ``cl, cd`` (..., K, L, n_alpha), data ranges
    (..., K), trusted ranges (..., L, K), the leading axes (designs) kept: sections are the
    ``weights`` (S, K) mix per level, data and trusted ranges the intersection over the
    mixed stations. ``section_mach``: the sections' Mach data (or None), ``model`` the
    compressibility model, ``stall`` the sections' stall data if already known (the
    table's :attr:`PolarTable.stall`). Used by :meth:`Propeller.polar_table` and, for a
    population at once, by the design loop (:mod:`propsched.design.problem`)."""
    return PolarTable(
        np.einsum("sk,...kla->...sla", weights, cl),
        np.einsum("sk,...kla->...sla", weights, cd),
        *mix_level_ranges(weights, data_min, data_max, trusted_min, trusted_max),
        section_mach, log_re=log_levels(re_grid),
        compressibility=model if model != "off" else "karman-tsien", stall=stall)


def mix_level_ranges(weights, data_min, data_max, trusted_min, trusted_max):
    """The sections' data ranges (..., S) and per-level trusted ranges (..., S, L) of
    :func:`mix_levels` (the intersection over the mixed stations)."""
    used = weights > 1e-12  # (S, K)
    trusted_min, trusted_max = np.asarray(trusted_min), np.asarray(trusted_max)
    return (_intersect(used, np.asarray(data_min)[..., None, :], np.max),
            _intersect(used, np.asarray(data_max)[..., None, :], np.min),
            _intersect(used[:, None, :], trusted_min[..., None, :, :], np.max),  # (..., S, L)
            _intersect(used[:, None, :], trusted_max[..., None, :, :], np.min))


def paper_station_positions(hub_ratio: float) -> np.ndarray:
    """r/R of the 4 design stations: hub, 1/3 and 2/3 of the blade, tip (paper Fig. 1)."""
    return hub_ratio + (1.0 - hub_ratio) * np.array([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0])


def section_positions(hub_ratio: float, n: int = N_SECTIONS) -> np.ndarray:
    """r/R of ``n`` blade elements: centres of ``n`` equal cells from hub to tip.

    Cell centres keep every element off the tip and hub, where Prandtl's factor vanishes."""
    return hub_ratio + (1.0 - hub_ratio) * (np.arange(n) + 0.5) / n


# ------------------------------------------------------------------------------- JSON I/O
def _require(data: dict, key: str, kind, where: str):
    if key not in data:
        raise UserError(f"{where}: missing field {key!r}")
    value = data[key]
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
                value):
            raise UserError(f"{where}: field {key!r} must be a finite number, got {excerpt(value)}")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise UserError(f"{where}: field {key!r} must be an integer, got {excerpt(value)}")
        return value
    if not isinstance(value, kind) or (kind is str and not value.strip()):
        raise UserError(f"{where}: field {key!r} must be a non-empty {kind.__name__}, "
                        f"got {excerpt(value)}")
    return value


#: most blade sections (and airfoil stations) a propeller file may list: a BEM element per
#: section, so more would only cost memory and time (designs use ~40)
MAX_SECTIONS = 2000


#: the fields of a propeller JSON, of a station and of ``sections`` (docs/reference/file-formats.md)
TOP_FIELDS = ("format", "format_version", "name", "diameter_m", "hub_ratio", "blades",
              "stations", "sections", "structure", "operating", "polars", "design")
STATION_FIELDS = ("r_over_R", "airfoil", "re", "polar_csv", "thickness")
SECTION_FIELDS = ("r_over_R", "chord_m", "twist_deg")


def _ignore_unknown(block: dict, known: tuple[str, ...], where: str, prefix: str) -> None:
    """A field of ``block`` not in ``known``: a misspelt one (``Re``, ``operatng``) is a
    UserError naming the one meant, any other is ignored with an InputWarning."""
    unknown = unknown_names(list(block), known, where, "field", "propeller")
    if unknown:
        shown = ", ".join(prefix + excerpt(k).strip("'") for k in unknown[:6])
        warnings.warn(f"{where}: field(s) {shown}{' and more' if len(unknown) > 6 else ''} "
                      f"ignored (not propeller fields)", InputWarning, stacklevel=3)


def propeller_from_json(data, where: str = "propeller JSON", base_dir: str = ".") -> Propeller:
    """Validate a parsed propeller JSON document and build the :class:`Propeller`."""
    if not isinstance(data, dict):
        raise UserError(f"{where}: top level must be a JSON object")
    _ignore_unknown(data, TOP_FIELDS, where, "")
    if data.get("format") != FORMAT:
        raise UserError(f"{where}: field 'format' must be {FORMAT!r}")
    version = _require(data, "format_version", int, where)
    if version != FORMAT_VERSION:
        raise UserError(f"{where}: unsupported format_version {version} (this propsched "
                        f"reads {FORMAT_VERSION})")
    name = check_name(str(data.get("name", "propeller")), where)
    diameter = _require(data, "diameter_m", float, where)
    hub_ratio = _require(data, "hub_ratio", float, where)
    blades = _require(data, "blades", int, where)
    if not 0.01 <= diameter <= 20.0:
        raise UserError(f"{where}: diameter_m must lie in 0.01..20 m, got {diameter}")
    if not 0.0 < hub_ratio < 0.9:
        raise UserError(f"{where}: hub_ratio must lie in (0, 0.9), got {hub_ratio}")
    if not 1 <= blades <= 20:
        raise UserError(f"{where}: blades must be 1..20, got {blades}")
    raw_stations = _require(data, "stations", list, where)
    if not raw_stations:
        raise UserError(f"{where}: 'stations' must list at least one airfoil station")
    if len(raw_stations) > MAX_SECTIONS:
        raise UserError(f"{where}: {len(raw_stations)} stations; at most {MAX_SECTIONS}")
    stations = []
    for i, st in enumerate(raw_stations):
        w = f"{where}: stations[{i}]"
        if not isinstance(st, dict):
            raise UserError(f"{w} must be an object")
        _ignore_unknown(st, STATION_FIELDS, w, "")
        r = _require(st, "r_over_R", float, w)
        if not 0.0 <= r <= 1.0:
            raise UserError(f"{w}: r_over_R must lie in 0..1, got {r}")
        re = _require(st, "re", float, w) if st.get("re") is not None else None
        if re is not None and not 1e3 <= re <= 1e8:
            raise UserError(f"{w}: re must lie in 1e3..1e8, got {re}")
        if "polar_csv" in st:
            tc = _require(st, "thickness", float, w) if st.get("thickness") is not None else None
            if tc is not None and not 0.005 <= tc <= 0.6:
                raise UserError(f"{w}: thickness (t/c) must lie in 0.005..0.6, got {tc}")
            stations.append(AirfoilStation(r, polar_csv=_require(st, "polar_csv", str, w), re=re,
                                           thickness=tc))
        else:
            stations.append(AirfoilStation(r, airfoil=_require(st, "airfoil", str, w), re=re))
    if any(b.r_over_R <= a.r_over_R for a, b in pairwise(stations)):
        raise UserError(f"{where}: stations must be sorted by increasing r_over_R")
    sec = _require(data, "sections", dict, where)
    _ignore_unknown(sec, SECTION_FIELDS, where, "sections.")
    arrays = {}
    for key in ("r_over_R", "chord_m", "twist_deg"):
        values = _require(sec, key, list, f"{where}: sections")
        if len(values) > MAX_SECTIONS:
            raise UserError(f"{where}: sections.{key} has {len(values)} entries; at most "
                            f"{MAX_SECTIONS} blade sections are allowed")
        try:
            arr = np.array(values, dtype=float)
        except (TypeError, ValueError):
            raise UserError(f"{where}: sections.{key} must be a list of numbers") from None
        if arr.ndim != 1 or not np.all(np.isfinite(arr)):
            raise UserError(f"{where}: sections.{key} must be a list of finite numbers")
        arrays[key] = arr
    n = arrays["r_over_R"].size
    if n < 2 or any(a.size != n for a in arrays.values()):
        raise UserError(f"{where}: sections r_over_R, chord_m, twist_deg need the same length "
                        ">= 2")
    r = arrays["r_over_R"]
    if np.any(np.diff(r) <= 0) or r[0] < hub_ratio - 1e-9 or r[-1] > 1.0 + 1e-9:
        raise UserError(f"{where}: sections.r_over_R must increase within [hub_ratio, 1]")
    if np.any(arrays["chord_m"] <= 0) or np.any(arrays["chord_m"] > diameter):
        raise UserError(f"{where}: sections.chord_m must be positive and below the diameter")
    if np.any(np.abs(arrays["twist_deg"]) > 90.0):
        raise UserError(f"{where}: sections.twist_deg must lie within -90..90 deg")
    shank = _shank_from_json(data.get("structure"), hub_ratio, where)
    operating = envelope_from_json(data.get("operating"), where)
    info = {k: v for k, v in (data.get("structure") or {}).items() if k != "shank"}
    design = data.get("design", {})
    return Propeller(name=name, diameter_m=diameter, hub_ratio=hub_ratio, blades=blades,
                     stations=tuple(stations), r_over_R=r, chord_m=arrays["chord_m"],
                     twist_rad=np.radians(arrays["twist_deg"]),
                     design=design if isinstance(design, dict) else {}, base_dir=base_dir,
                     shank=shank, operating=operating, structure_info=info,
                     ncrit=_ncrit_from_json(data.get("polars"), where), source=where)


def _ncrit_from_json(block, where: str) -> float | None:
    """The optional ``polars`` block of a propeller JSON: ``{"ncrit": N}``, N in (0, 14]."""
    if block is None:
        return None
    if not isinstance(block, dict) or set(block) - {"ncrit"}:
        raise UserError(f"{where}: 'polars' must be an object with the one key 'ncrit', e.g. "
                        "{\"ncrit\": 6}", parameters=("polars",))
    n = block.get("ncrit")
    if n is None:
        return None
    if isinstance(n, bool) or not isinstance(n, (int, float)) or not (
            math.isfinite(n) and 0 < n <= 14):
        raise UserError(f"{where}: polars.ncrit must be a number in (0, 14], got "
                        f"{excerpt(n)}", parameters=("ncrit",))
    return float(n)


def propeller_ncrit(path: str | os.PathLike | None) -> float | None:
    """The transition setting a propeller file names (``"polars": {"ncrit": N}``), None for
    the bundled propeller or a file that names none; the commands layer makes it the run's
    default (:class:`propsched.config.RunConfig` ``ncrit``) unless ``--ncrit``,
    ``$PROPSCHED_NCRIT`` or ``--polars`` choose."""
    if path is None:
        return None
    data = read_json(Path(path), "propeller")
    if not isinstance(data, dict):
        return None  # load_propeller reports the malformed file
    return _ncrit_from_json(data.get("polars"), str(path))


#: the fields of a propeller JSON's ``structure`` block
STRUCTURE_KEYS = ("shank", "material", "construction", "sizing", "shank_rule", "checks",
                  "flap_1p_margin", "source")


def _shank_from_json(structure, hub_ratio: float, where: str) -> Shank | None:
    """Validate the optional ``structure`` block: ``shank`` here; ``material`` (an object),
    ``construction``, ``sizing``, ``rule`` (informative) are kept for propsched.structure."""
    if structure is None:
        return None
    if not isinstance(structure, dict):
        raise UserError(f"{where}: 'structure' must be an object, e.g. {{\"shank\": {{...}}}}")
    unknown = sorted(set(structure) - set(STRUCTURE_KEYS))
    if unknown:
        raise UserError(f"{where}: structure: unknown field(s) {', '.join(unknown)} "
                        f"(allowed: {', '.join(STRUCTURE_KEYS)})")
    if "material" in structure and not isinstance(structure["material"], dict):
        raise UserError(f"{where}: structure.material must be an object (E_Pa, rho_kgpm3, ...)")
    raw = structure.get("shank")
    if raw is None:
        return None
    w = f"{where}: structure.shank"
    if not isinstance(raw, dict):
        raise UserError(f"{w} must be an object")
    keys = ("clamp_r_over_R", "end_r_over_R", "blend_end_r_over_R", "major_axis_m",
            "minor_axis_m")
    vals = {k: _require(raw, k, float, w) for k in keys}
    if not (0.0 < vals["clamp_r_over_R"] <= hub_ratio + 1e-9):
        raise UserError(f"{w}: clamp_r_over_R must lie in (0, hub_ratio = {hub_ratio}], got "
                        f"{vals['clamp_r_over_R']} (the pitch bearing is at or inside the hub)")
    if not (vals["clamp_r_over_R"] <= vals["end_r_over_R"] <= vals["blend_end_r_over_R"]
            < 1.0):
        raise UserError(f"{w}: need clamp_r_over_R <= end_r_over_R <= blend_end_r_over_R < 1")
    if not (0 < vals["minor_axis_m"] <= vals["major_axis_m"]):
        raise UserError(f"{w}: need 0 < minor_axis_m <= major_axis_m (m), got "
                        f"{vals['minor_axis_m']}, {vals['major_axis_m']}")
    note = raw.get("note", "")
    return Shank(**vals, note=str(note))


PAPER_PROPELLER = "paper_propeller.json"


def load_propeller(path: str | os.PathLike | None = None) -> Propeller:
    """Read a propeller JSON file; ``None`` gives the bundled paper propeller."""
    if path is None:
        text = resources.files("propsched").joinpath("data", PAPER_PROPELLER).read_text()
        return propeller_from_json(json.loads(text), where=f"bundled {PAPER_PROPELLER}")
    path = Path(path)
    data = read_json(path, "propeller")
    return propeller_from_json(data, where=str(path), base_dir=str(path.parent))
