"""Spanwise beam properties of one blade: from a section-property CSV or a propeller's solid
airfoil sections (with an optional structural shank).

Section-property CSV (``read_sections_csv``), one row per spanwise station::

    # hub_radius_m = 0.2114        (optional clamp radius; default: the first span_m)
    # blades = 8                   (optional; needed only for engine orders B, 2B)
    # name = my blade              (optional)
    # precone_deg = 0              (optional; blade axis tilted out of the plane of rotation)
    # tip_mass_kg = 0              (optional tip mass, with tip_offset_m (chordwise, + to the
    #                               leading edge), tip_inertia_flap_kgm2, tip_inertia_edge_kgm2,
    #                               tip_inertia_torsion_kgm2 about its own centre of mass)
    span_m,mass_per_length_kgpm,EI_flap_Nm2,EI_edge_Nm2,twist_deg[,GJ_Nm2,
        inertia_flap_kgm,inertia_edge_kgm,inertia_twist_deg,cg_offset_m]
    0.2114,9.52,3.1e4,1.2e6,52.0
    ...

Required columns as before; the optional ones switch on more physics (absent: as before):

* ``GJ_Nm2`` torsional stiffness: adds the torsional degree of freedom (needs the inertias);
* ``inertia_flap_kgm`` / ``inertia_edge_kgm``: section mass moments of inertia per unit length
  about the centre of mass, about the chordwise (flapwise principal, int rho zeta^2 dA) and the
  normal (int rho eta^2 dA) axis: rotary inertia, polar inertia (their sum), the centrifugal
  torsion ("tennis racket") term and the tension-torsion term (k^2 = their sum / m);
* ``inertia_twist_deg``: angle of the mass principal axes (default: ``twist_deg``);
* ``cg_offset_m``: centre of mass ahead of the elastic axis along the chord (default 0).

``span_m`` is the distance from the rotation axis [m], strictly increasing; the last row is the
tip. ``EI_flap_Nm2`` is the flapwise (minor principal) bending stiffness, ``EI_edge_Nm2`` the
edgewise (major principal) one, ``twist_deg`` the angle of the flapwise principal axis (for a
symmetric section: the chord) from the plane of rotation. The beam is clamped at the hub
radius; rows inboard of it are replaced by one interpolated root station.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from propsched.errors import InputWarning, UserError
from propsched.io import (
    check_size,
    check_unique_columns,
    csv_data_line_numbers,
    csv_field_count_error,
)
from propsched.io.validate import (
    check_blades,
    check_name,
    check_tip_mass,
    excerpt,
    unknown_names,
)
from propsched.structure.sections import (
    SectionProperties,
    ellipse_section,
    polygon_section_properties,
    solid_torsion_constant,
)

#: plausible Young's modulus [Pa] and density [kg/m^3] of a blade material (structural
#: foams ~0.1 GPa, 30 kg/m^3; diamond ~1200 GPa; osmium 22 590 kg/m^3)
MIN_E_PA, MAX_E_PA = 0.05e9, 2000e9
MIN_DENSITY, MAX_DENSITY = 10.0, 30000.0


@dataclass(frozen=True)
class Material:
    """Blade material, homogeneous in the section: Young's modulus E [Pa], density rho
    [kg/m^3], Poisson nu; optional shear modulus ``shear_Pa`` (given for orthotropic or
    laminated materials; default E / (2 (1 + nu))), design allowable stress
    ``allowable_Pa`` (for the root-stress check, :mod:`propsched.structure.sizing`) and the
    ``source`` of the figures (presets: :mod:`propsched.structure.materials`)."""

    name: str = "structural steel"
    E_Pa: float = 200e9
    rho_kgpm3: float = 7850.0
    poisson: float = 0.3
    shear_Pa: float | None = None
    allowable_Pa: float | None = None
    source: str = ""

    def __post_init__(self):
        if not (self.E_Pa > 0 and self.rho_kgpm3 > 0 and 0 <= self.poisson < 0.5):
            raise UserError(f"material {self.name!r}: E and density must be positive and "
                            "Poisson's ratio in [0, 0.5)")
        # beyond every solid a blade is made of: a value in another unit (E in Pa where GPa
        # was asked, 200e9 GPa; a density in g/cm^3, 7.85 kg/m^3)
        if not MIN_E_PA <= self.E_Pa <= MAX_E_PA:
            raise UserError(f"material {self.name!r}: E = {self.E_Pa / 1e9:.4g} GPa is outside "
                            f"{MIN_E_PA / 1e9:g} .. {MAX_E_PA / 1e9:g} GPa (foams to diamond); "
                            "check the value and its unit (E_GPa, --E-GPa are in GPa)")
        if not MIN_DENSITY <= self.rho_kgpm3 <= MAX_DENSITY:
            raise UserError(f"material {self.name!r}: density {self.rho_kgpm3:.4g} kg/m^3 is "
                            f"outside {MIN_DENSITY:g} .. {MAX_DENSITY:g} kg/m^3; check the value "
                            "and its unit (kg/m^3, steel 7850: not g/cm^3)")
        for key in ("shear_Pa", "allowable_Pa"):
            v = getattr(self, key)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise UserError(f"material {self.name!r}: {key} must be positive")

    @property
    def G_Pa(self) -> float:
        """Shear modulus: the given one, else E / (2 (1 + nu)) (isotropic)."""
        if self.shear_Pa is not None:
            return self.shear_Pa
        return self.E_Pa / (2.0 * (1.0 + self.poisson))

    def to_json(self) -> dict:
        """The material as design.json / nogo.json record it (SI)."""
        out = {"name": self.name, "E_Pa": self.E_Pa, "G_Pa": self.G_Pa,
               "rho_kgpm3": self.rho_kgpm3, "poisson": self.poisson,
               "allowable_Pa": self.allowable_Pa}
        if self.source:
            out["source"] = self.source
        return out


#: The paper's blade material (section 6.2): structural steel, E = 200 GPa, rho = 7850 kg/m^3;
#: allowable: the 0.2 % proof stress of quenched and tempered AISI 4340 (the bundled blade's
#: shank note), used with the sizing rule's safety factor.
STEEL = Material(allowable_Pa=860e6,
                 source="E, rho: Oliveira et al. 2025 section 6.2 (structural steel); "
                        "allowable: 0.2 % proof stress of AISI 4340 quenched and tempered, "
                        "~860 MPa (MMPDS-01 Table 2.3.1.0(b))")


@dataclass(frozen=True)
class TipMass:
    """Concentrated mass at the blade tip: mass [kg], centre of mass ``offset_m`` ahead of the
    elastic axis along the tip chord, mass moments of inertia [kg m^2] about its centre of
    mass: about the chordwise axis (flap), the normal axis (edge) and the span axis (torsion).
    In the centrifugal terms the body is treated as a lamina in the section plane."""

    mass_kg: float
    offset_m: float = 0.0
    inertia_flap_kgm2: float = 0.0
    inertia_edge_kgm2: float = 0.0
    inertia_torsion_kgm2: float = 0.0

    def __post_init__(self):
        vals = (self.mass_kg, self.offset_m, self.inertia_flap_kgm2, self.inertia_edge_kgm2,
                self.inertia_torsion_kgm2)
        if not all(math.isfinite(v) for v in vals) or self.mass_kg < 0 or min(vals[2:]) < 0:
            raise UserError("tip mass: mass and inertias must be finite and >= 0")


_OPTIONAL = ("GJ_Nm2", "inertia_flap_kgm", "inertia_edge_kgm", "inertia_beta_rad",
             "cg_offset_m")


@dataclass(frozen=True)
class BladeStations:
    """Spanwise beam properties of one blade (SI).

    r_m: station distance from the rotation axis, increasing; the beam runs from
    ``hub_radius_m`` (the clamp) to ``r_m[-1]`` (the tip). mass_per_length_kgpm: m;
    EI_flap_Nm2 / EI_edge_Nm2: principal bending stiffnesses (minor / major axis);
    beta_rad: angle of the flapwise principal axis from the plane of rotation.
    Optional (None = not modelled, as in the paper): GJ_Nm2 (torsion), inertia_flap_kgm /
    inertia_edge_kgm (section mass moments per unit length about the centre of mass),
    inertia_beta_rad (their principal-axis angle, default beta_rad), cg_offset_m (centre of
    mass ahead of the elastic axis along the chord, default 0); tip (TipMass), precone_rad.
    """

    r_m: np.ndarray
    mass_per_length_kgpm: np.ndarray
    EI_flap_Nm2: np.ndarray
    EI_edge_Nm2: np.ndarray
    beta_rad: np.ndarray
    hub_radius_m: float
    name: str = "blade"
    blades: int | None = None
    meta: dict = field(default_factory=dict)
    GJ_Nm2: np.ndarray | None = None
    inertia_flap_kgm: np.ndarray | None = None
    inertia_edge_kgm: np.ndarray | None = None
    inertia_beta_rad: np.ndarray | None = None
    cg_offset_m: np.ndarray | None = None
    tip: TipMass | None = None
    precone_rad: float = 0.0

    def __post_init__(self):
        keys = ("r_m", "mass_per_length_kgpm", "EI_flap_Nm2", "EI_edge_Nm2", "beta_rad")
        arrays = {}
        for key in keys + _OPTIONAL:
            raw = getattr(self, key)
            if raw is None:
                continue
            a = np.asarray(raw, dtype=float).ravel()
            if not np.all(np.isfinite(a)):
                raise UserError(f"blade {self.name!r}: {key} contains NaN/inf")
            arrays[key] = a
            object.__setattr__(self, key, a)
        n = arrays["r_m"].size
        if n < 2 or any(a.size != n for a in arrays.values()):
            raise UserError(f"blade {self.name!r}: need >= 2 stations with equal-length arrays")
        if np.any(np.diff(arrays["r_m"]) <= 0):
            raise UserError(f"blade {self.name!r}: span positions must be strictly increasing")
        for key in ("mass_per_length_kgpm", "EI_flap_Nm2", "EI_edge_Nm2", "GJ_Nm2"):
            if key in arrays and np.any(arrays[key] <= 0):
                raise UserError(f"blade {self.name!r}: {key} must be positive at every station")
        for key in ("inertia_flap_kgm", "inertia_edge_kgm"):
            if key in arrays and np.any(arrays[key] < 0):
                raise UserError(f"blade {self.name!r}: {key} must be >= 0 at every station")
        if self.GJ_Nm2 is not None and (self.inertia_flap_kgm is None
                                        or self.inertia_edge_kgm is None):
            raise UserError(f"blade {self.name!r}: torsion (GJ) needs the section mass moments "
                            "of inertia inertia_flap_kgm and inertia_edge_kgm")
        if self.GJ_Nm2 is not None and np.any(self.inertia_flap_kgm + self.inertia_edge_kgm
                                              <= 0):
            raise UserError(f"blade {self.name!r}: torsion needs a positive polar mass moment "
                            "(inertia_flap_kgm + inertia_edge_kgm) at every station")
        hub = float(self.hub_radius_m)
        if not (0.0 <= hub < arrays["r_m"][-1]):
            raise UserError(f"blade {self.name!r}: hub radius {hub} m must be >= 0 and below "
                            f"the tip radius {arrays['r_m'][-1]} m")
        if not (math.isfinite(self.precone_rad) and abs(self.precone_rad) < math.radians(45)):
            raise UserError(f"blade {self.name!r}: precone must be within +-45 deg")
        object.__setattr__(self, "hub_radius_m", hub)
        if self.tip is not None:  # io.validate: a tip mass that is still a blade's
            check_tip_mass(self.tip.mass_kg, (self.tip.inertia_flap_kgm2,
                                              self.tip.inertia_edge_kgm2,
                                              self.tip.inertia_torsion_kgm2),
                           float(np.trapezoid(arrays["mass_per_length_kgpm"], arrays["r_m"])),
                           float(arrays["r_m"][-1] - hub),
                           f"{self.meta.get('source', 'blade')}: blade {self.name!r}")

    @property
    def tip_radius_m(self) -> float:
        return float(self.r_m[-1])

    @property
    def has_torsion(self) -> bool:
        return self.GJ_Nm2 is not None

    @property
    def has_rotary_inertia(self) -> bool:
        return self.inertia_flap_kgm is not None and self.inertia_edge_kgm is not None

    def profiles(self) -> dict[str, np.ndarray]:
        """All per-station arrays with defaults filled in (zeros, beta for the inertial twist);
        angles unwrapped (axis angles are defined modulo pi)."""
        zero = np.zeros_like(self.r_m)
        beta = np.unwrap(self.beta_rad, period=np.pi)
        ib = beta if self.inertia_beta_rad is None else np.unwrap(self.inertia_beta_rad,
                                                                   period=np.pi)
        return {"m": self.mass_per_length_kgpm, "EI_flap": self.EI_flap_Nm2,
                "EI_edge": self.EI_edge_Nm2, "beta": beta,
                "GJ": zero if self.GJ_Nm2 is None else self.GJ_Nm2,
                "i_flap": zero if self.inertia_flap_kgm is None else self.inertia_flap_kgm,
                "i_edge": zero if self.inertia_edge_kgm is None else self.inertia_edge_kgm,
                "i_beta": ib, "cg": zero if self.cg_offset_m is None else self.cg_offset_m}

    def interpolate(self, r) -> dict[str, np.ndarray]:
        """``profiles()`` interpolated linearly at r (constant beyond the ends)."""
        r = np.asarray(r, dtype=float)
        return {k: np.interp(r, self.r_m, v) for k, v in self.profiles().items()}

    def check_flap_edge_order(self, where: str | None = None) -> None:
        """Warn when EI_flap > EI_edge over most of the span: likely swapped columns (the
        flapwise stiffness of a blade section is the smaller one)."""
        frac = float(np.mean(self.EI_flap_Nm2 > self.EI_edge_Nm2))
        if frac > 0.5:
            warnings.warn(f"{where or self.name}: EI_flap_Nm2 > EI_edge_Nm2 at "
                          f"{100 * frac:.0f} % of the stations; flapwise is the minor "
                          "principal stiffness, so the columns are probably swapped (the "
                          "flap/edge labels will be swapped too)", UserWarning, stacklevel=2)


# --------------------------------------------------------------------------------------------
# section-property CSV
# --------------------------------------------------------------------------------------------

SECTION_COLUMNS = ("span_m", "mass_per_length_kgpm", "EI_flap_Nm2", "EI_edge_Nm2", "twist_deg")
OPTIONAL_COLUMNS = ("GJ_Nm2", "inertia_flap_kgm", "inertia_edge_kgm", "inertia_twist_deg",
                    "cg_offset_m")
_HEADER = re.compile(r"^\s*#\s*([A-Za-z_][A-Za-z0-9_]*)\s*[:=]\s*(.+?)\s*$")
_TIP_KEYS = ("tip_mass_kg", "tip_offset_m", "tip_inertia_flap_kgm2", "tip_inertia_edge_kgm2",
             "tip_inertia_torsion_kgm2")


def _read_header(path: Path) -> dict[str, str]:
    header: dict[str, str] = {}
    with path.open(encoding="utf-8-sig") as fh:  # a BOM (Excel) before the first comment
        for line in fh:
            if not line.lstrip().startswith("#"):
                if line.strip():
                    break
                continue
            m = _HEADER.match(line)
            if m:
                header[m.group(1).lower()] = m.group(2)
    return header


def _header_number(header, key, path, kind=float):
    try:
        return kind(header[key])
    except ValueError:
        raise UserError(f"{path}: header '{key} = {header[key]}' is not a"
                        f"{'n integer' if kind is int else ' number'}") from None


def read_sections_csv(path, hub_radius_m: float | None = None,
                      blades: int | None = None) -> BladeStations:
    """Read a section-property table CSV (format in the module docstring) into BladeStations.

    ``hub_radius_m`` / ``blades`` override the header comments. Every problem raises a
    UserError naming the file, line (the file line: comment and blank lines counted, as in
    the mission CSV) and column.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: section-property file not found")
    check_size(path, "section-property")
    try:
        header = _read_header(path)
    except UnicodeDecodeError:
        raise UserError(f"{path}: not UTF-8 text; save the section-property CSV as UTF-8"
                        ) from None
    try:
        df = pd.read_csv(path, comment="#", skipinitialspace=True, encoding="utf-8-sig")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise (csv_field_count_error(path, exc)
               or UserError(f"{path}: cannot read as CSV ({str(exc).splitlines()[0]})")) from exc
    ragged = csv_field_count_error(path, df)
    if ragged is not None:
        raise ragged
    df.columns = [str(c).strip() for c in df.columns]
    check_unique_columns(path)
    missing = [c for c in SECTION_COLUMNS if c not in df.columns]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)}; expected "
                        f"{','.join(SECTION_COLUMNS)}")
    # a misspelt optional column (GJ_Nm for GJ_Nm2 would drop torsion) is refused; any other
    # unknown column is ignored with a warning
    unknown = unknown_names(list(df.columns), SECTION_COLUMNS + OPTIONAL_COLUMNS, str(path),
                            "column", "section-property")
    if unknown:
        warnings.warn(f"{path}: column(s) {', '.join(excerpt(c) for c in unknown[:6])} "
                      "ignored (not section-property columns)", InputWarning, stacklevel=2)
    lines = csv_data_line_numbers(path)
    if len(lines) != len(df):  # quoted line breaks: fall back to counting rows
        lines = list(range(2, len(df) + 2))
    values = {}
    for col in SECTION_COLUMNS + tuple(c for c in OPTIONAL_COLUMNS if c in df.columns):
        num = pd.to_numeric(df[col], errors="coerce")
        bad = np.flatnonzero(~np.isfinite(num.to_numpy(dtype=float)))
        if bad.size:
            raise UserError(f"{path}, line {lines[bad[0]]}, column {col}: "
                            f"{excerpt(df[col].iloc[bad[0]])} is not a finite number",
                            file=path, row=lines[bad[0]], column=col)
        values[col] = num.to_numpy(dtype=float)
    if len(df) < 2:
        raise UserError(f"{path}: need at least 2 stations (rows), got {len(df)}")
    span = values["span_m"]
    dec = np.flatnonzero(np.diff(span) <= 0)
    if dec.size:
        raise UserError(f"{path}, line {lines[dec[0] + 1]}, column span_m: span positions "
                        "must be strictly increasing (distance from the rotation axis, last "
                        "row = tip)", file=path, row=lines[dec[0] + 1], column="span_m")
    for col in ("mass_per_length_kgpm", "EI_flap_Nm2", "EI_edge_Nm2", "GJ_Nm2"):
        bad = np.flatnonzero(values[col] <= 0) if col in values else []
        if len(bad):
            raise UserError(f"{path}, line {lines[bad[0]]}, column {col}: must be positive",
                            file=path, row=lines[bad[0]], column=col)
    if "GJ_Nm2" in values and not {"inertia_flap_kgm", "inertia_edge_kgm"} <= set(values):
        raise UserError(f"{path}: column GJ_Nm2 (torsion) needs the columns inertia_flap_kgm "
                        "and inertia_edge_kgm (section mass moments of inertia per length)")
    if hub_radius_m is None and "hub_radius_m" in header:
        hub_radius_m = _header_number(header, "hub_radius_m", path)
    if hub_radius_m is None:
        hub_radius_m = float(span[0])
    if not (0 <= hub_radius_m < span[-1]):
        raise UserError(f"{path}: hub radius {hub_radius_m} m must be >= 0 and below the tip "
                        f"span_m {span[-1]} m")
    if blades is None and "blades" in header:
        blades = _header_number(header, "blades", path, int)
    check_blades(blades, f"{path}: header or blades argument")
    tip = None
    if "tip_mass_kg" in header:
        tip = TipMass(*(_header_number(header, k, path) if k in header else 0.0
                        for k in _TIP_KEYS))
    precone = math.radians(_header_number(header, "precone_deg", path)) \
        if "precone_deg" in header else 0.0
    keep = span > hub_radius_m
    if not np.all(keep):  # drop rows inboard of the clamp, keep an interpolated root station
        for c in values:
            values[c] = np.concatenate([[np.interp(hub_radius_m, span, values[c])],
                                        values[c][keep]])
    twist_i = values.get("inertia_twist_deg")
    st = BladeStations(
        r_m=values["span_m"], mass_per_length_kgpm=values["mass_per_length_kgpm"],
        EI_flap_Nm2=values["EI_flap_Nm2"], EI_edge_Nm2=values["EI_edge_Nm2"],
        beta_rad=np.radians(values["twist_deg"]), hub_radius_m=hub_radius_m,
        name=check_name(header.get("name", path.stem), str(path)), blades=blades,
        meta={"source": str(path)},
        GJ_Nm2=values.get("GJ_Nm2"), inertia_flap_kgm=values.get("inertia_flap_kgm"),
        inertia_edge_kgm=values.get("inertia_edge_kgm"),
        inertia_beta_rad=None if twist_i is None else np.radians(twist_i),
        cg_offset_m=values.get("cg_offset_m"), tip=tip, precone_rad=precone)
    st.check_flap_edge_order(str(path))
    return st


# --------------------------------------------------------------------------------------------
# solid sections of a propeller blade
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SectionTable:
    """What :func:`stations_from_propeller` reads from a propeller's sections, independent of
    its shank, pitch, material and stations: the section radii ``r_m``, chords ``chord_m``,
    twist ``twist_rad``, unit-chord outlines ``coords`` (n_sections, npts, 2) and their
    unit-chord constants ``unit`` (:func:`~propsched.structure.sections.
    polygon_section_properties`). Computed once by :func:`section_table` for the several
    station builds of one blade (:mod:`propsched.structure.sizing`)."""

    r_m: np.ndarray
    chord_m: np.ndarray
    twist_rad: np.ndarray
    coords: np.ndarray
    unit: SectionProperties


def section_table(prop) -> SectionTable:
    """The :class:`SectionTable` of a ``propsched.geometry`` Propeller (checked: one outline
    per section, positive chords)."""
    secs = prop.sections()
    r = np.asarray(secs.r_m, dtype=float)
    chord = np.asarray(secs.chord_m, dtype=float)
    coords = np.asarray(prop.section_coordinates(), dtype=float)
    name = str(getattr(prop, "name", "propeller"))
    if coords.ndim != 3 or coords.shape[0] != r.size:
        raise UserError(f"propeller {name!r}: section_coordinates() must have shape "
                        f"({r.size}, npts, 2), got {coords.shape}")
    if np.any(chord <= 0):
        raise UserError(f"propeller {name!r}: every section chord must be positive")
    return SectionTable(r, chord, np.asarray(secs.twist_rad, dtype=float), coords,
                        polygon_section_properties(coords))  # unit chord


def stations_from_propeller(prop, material: Material = STEEL, pitch_rad: float = 0.0,
                            n_stations: int = 201, torsion: bool = True,
                            table: SectionTable | None = None) -> BladeStations:
    """Solid-section beam properties of a ``propsched.geometry`` Propeller blade.

    Uses ``prop.sections()`` (r_m, chord_m, twist_rad) and ``prop.section_coordinates()``
    (unit-chord outlines, (n_sections, npts, 2)), or their ``table`` (:func:`section_table`
    of ``prop`` or of the same blade with another shank: the same numbers, computed once).
    The unit-chord section constants (area a, principal moments i_min, i_max, principal angle
    phi), the chord and the blade angle are interpolated linearly in r onto ``n_stations``
    points from the hub radius to the tip radius (constant beyond the outermost sections),
    then scaled: m = rho a c^2, EI = E i c^4, mass moments rho i c^4,
    GJ = G J(a c^2, (i_min + i_max) c^4) (Saint-Venant, ``sections``).
    The elastic axis and the centre of mass are taken at the section centroid (solid,
    homogeneous section; the shear centre of a solid airfoil lies within a few % chord of it).

    ``prop.shank`` (a ``geometry.Shank``), if set, moves the clamp to the pitch bearing and
    replaces the root by a solid ellipse, blended linearly (in every section constant) into
    the airfoil sections between its end and blend end; inside the shank the principal axes
    keep the blade angle of the blend end.

    Rotor-frame orientation: the airfoil frame (x from LE to TE, y to the suction side) maps to
    the rotor frame by a reflection-rotation (the LE leads in the direction of rotation and is
    raised by the blade angle theta towards the thrust direction), so the flapwise principal
    axis lies at beta = theta + pitch - phi from the plane of rotation.
    ``torsion=False`` leaves out GJ and the mass moments (the paper's bending-only model).
    """
    tab = section_table(prop) if table is None else table
    r, unit = tab.r_m, tab.unit
    theta = tab.twist_rad + float(pitch_rad)
    name = str(getattr(prop, "name", "propeller"))
    tip_r = float(prop.radius_m)
    hub, rr, shank = _station_radii(prop, n_stations)
    c, area = _chord_area(tab, rr)
    i_min = np.interp(rr, r, unit.I_min) * c**4
    i_max = np.interp(rr, r, unit.I_max) * c**4
    phi = np.interp(rr, r, np.unwrap(unit.principal_angle, period=np.pi))
    beta = np.interp(rr, r, theta) - phi
    if shank is not None:
        area, i_min, i_max, beta = _blend_shank(rr, area, i_min, i_max, beta, shank, tip_r)
    rho, e_mod = material.rho_kgpm3, material.E_Pa
    extra = {}
    if torsion:
        extra = {"GJ_Nm2": material.G_Pa * solid_torsion_constant(area, i_min + i_max),
                 "inertia_flap_kgm": rho * i_min, "inertia_edge_kgm": rho * i_max}
    meta = {"material": material.name, "E_Pa": e_mod, "rho_kgpm3": rho,
            "pitch_rad": float(pitch_rad)}
    if shank is not None:
        meta["shank"] = shank.to_json()
    return BladeStations(
        r_m=rr, mass_per_length_kgpm=rho * area, EI_flap_Nm2=e_mod * i_min,
        EI_edge_Nm2=e_mod * i_max, beta_rad=beta, hub_radius_m=hub, name=name,
        blades=int(getattr(prop, "blades", 0)) or None, meta=meta, **extra)


def mass_per_length(prop, material: Material = STEEL, n_stations: int = 201,
                    table: SectionTable | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(r_m, mass_per_length_kgpm) of :func:`stations_from_propeller` with these arguments,
    the same numbers, from the section areas alone (no stiffness, angles or BladeStations
    checks): for loops that need only the mass of a blade whose shank changes (the shank
    sizing's fixed point, :mod:`propsched.structure.sizing`)."""
    tab = section_table(prop) if table is None else table
    _, rr, shank = _station_radii(prop, n_stations)
    area = _chord_area(tab, rr)[1]
    if shank is not None:
        w, inside, r_blend = _shank_weights(rr, shank, float(prop.radius_m))
        a_s = ellipse_section(shank.major_axis_m, shank.minor_axis_m)[0]
        area = _blend(area, a_s, np.interp(r_blend, rr, area), w, inside)
    return rr, material.rho_kgpm3 * area


def _station_radii(prop, n_stations: int):
    """(clamp radius, station radii, shank or None): ``n_stations`` from the clamp (the hub,
    or the shank's clamp) to the tip, with a shank also exactly its end and blend end."""
    tip_r = float(prop.radius_m)
    shank = getattr(prop, "shank", None)
    hub = float(prop.hub_radius_m) if shank is None else shank.clamp_r_over_R * tip_r
    rr = np.linspace(hub, tip_r, n_stations)
    if shank is not None:
        rr = np.union1d(rr, [shank.end_r_over_R * tip_r, shank.blend_end_r_over_R * tip_r])
    return hub, rr, shank


def _chord_area(tab: SectionTable, rr):
    """Chord and airfoil section area at the stations rr (linear in r between sections)."""
    c = np.interp(rr, tab.r_m, tab.chord_m)
    return c, np.interp(rr, tab.r_m, tab.unit.area) * c**2


def _shank_weights(rr, shank, tip_r):
    """(w, inside, r_blend): blend weight 0 (shank) .. 1 (airfoil) at rr, rr < blend end."""
    r_end, r_blend = shank.end_r_over_R * tip_r, shank.blend_end_r_over_R * tip_r
    if r_blend > r_end:
        w = np.clip((rr - r_end) / (r_blend - r_end), 0.0, 1.0)
    else:
        w = (rr > r_end).astype(float)
    return w, rr < r_blend, r_blend


def _blend(v, v_shank, v_blend, w, inside):
    """The shank's value blended linearly into the airfoil's value at the blend end inside
    it, the airfoil's ``v`` outboard."""
    return np.where(inside, (1 - w) * v_shank + w * v_blend, v)


def _blend_shank(rr, area, i_min, i_max, beta, shank, tip_r):
    """Shank ellipse inboard of its end, linear blend of the section constants to the airfoil
    values at the blend end, airfoil outboard; principal angle fixed inboard of the blend end."""
    w, inside, r_blend = _shank_weights(rr, shank, tip_r)
    at_shank = ellipse_section(shank.major_axis_m, shank.minor_axis_m)
    out = [_blend(v, v_s, np.interp(r_blend, rr, v), w, inside)
           for v, v_s in zip((area, i_min, i_max), at_shank, strict=True)]
    out.append(np.where(inside, np.interp(r_blend, rr, beta), beta))
    return tuple(out)


def with_overrides(st: BladeStations, tip: TipMass | None = None,
                   precone_rad: float | None = None) -> BladeStations:
    """Copy of ``st`` with a tip mass and/or precone set (None keeps the present value)."""
    return replace(st, tip=st.tip if tip is None else tip,
                   precone_rad=st.precone_rad if precone_rad is None else float(precone_rad))
