"""An aircraft's propeller requirements for the design stage, read from a TOML file
(``python -m propsched design --requirements aircraft.toml``; format in the README section
"Design your own propeller"). The paper's requirements (Oliveira et al. 2025, Eq. 1 and
Table 2) are the bundled default :data:`PAPER_REQUIREMENTS_FILE`.

Everything is converted to SI here (m, m/s, N, W, rad); rpm stays rpm (it is a design
variable in rpm). A mistake is one :class:`~propsched.errors.UserError` line naming the
file, the key and the fix.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

from propsched.atmosphere import isa
from propsched.envelope import Envelope
from propsched.errors import UserError
from propsched.geometry import Shank
from propsched.io import read_toml
from propsched.io.validate import excerpt
from propsched.structure.materials import PRESETS
from propsched.structure.resonance import parse_orders
from propsched.structure.sizing import CONSTRUCTIONS, BladeStructure, ShankRule
from propsched.structure.stations import STEEL, Material

#: the paper's requirements, used when ``design`` gets no ``--requirements``
PAPER_REQUIREMENTS_FILE = resources.files("propsched") / "data" / "requirements" / "paper.toml"
ROLES = ("objective", "constraint", "both")
ALPHA_MODES = ("operating", "paper")
REYNOLDS_RULES = ("nearest", "off")
LOSS_MODELS = ("tip", "tip+hub")


@dataclass(frozen=True)
class OperatingPoint:
    """One design point per propeller (SI). ``design``: the Adkins-Liebeck MIL point, whose
    rpm is a design variable in ``rpm_bounds`` (step ``rpm_step``); every other point is
    flown at minimum power over rpm in ``rpm_bounds`` and blade angle at 3/4 radius in
    ``beta75_bounds`` [rad]. ``role``: ``objective`` (power minimised), ``constraint`` (must
    be flyable within ``max_power``), ``both`` (minimised and limited); every point must be
    flyable (thrust reachable within the tip-Mach limit). ``label`` names the objective
    column ``P_<label>_kW``."""

    name: str
    label: str
    altitude: float  # m
    velocity: float  # m/s
    thrust: float  # N per propeller
    role: str = "objective"
    design: bool = False
    rpm_bounds: tuple[float, float] = (1000.0, 3000.0)
    rpm_step: int = 1
    beta75_bounds: tuple[float, float] = (0.0, math.radians(65.0))
    max_power: float | None = None  # W per propeller

    @property
    def objective(self) -> bool:
        return self.role in ("objective", "both")


@dataclass(frozen=True)
class MissionObjective:
    """Energy of the mission CSV ``file`` flown at minimum power per step (each step: rpm in
    ``rpm_bounds``, blade angle at 3/4 radius in ``beta75_bounds``, tip-Mach limit); the
    arrays (per propeller, SI) are read by the commands layer (:func:`with_mission_arrays`).

    ``search`` (key ``search``): what steers the design search. ``"points"`` (default when
    some point is an objective): the point objectives and constraints alone, the same
    search as without the mission (same seed, same designs); the mission energy is
    estimated for every design that meets them and the pick is the lowest of those
    (:mod:`propsched.design.problem`, issue 21). ``"objective"``: the energy is a search
    objective and the mission's flyability a search constraint."""

    name: str
    file: str
    rpm_bounds: tuple[float, float] = (800.0, 3000.0)
    beta75_bounds: tuple[float, float] = (0.0, math.radians(75.0))
    search: str = "points"
    altitude: tuple[float, ...] = ()
    velocity: tuple[float, ...] = ()
    thrust: tuple[float, ...] = ()
    duration: tuple[float, ...] = ()
    #: a powertrain TOML (path or bundled name, docs/guide/powertrain.md): the mission is then
    #: flown at minimum fuel or battery energy per step and the objective is that total
    powertrain: str | None = None
    powertrain_kind: str | None = None  # "fuel" or "electric"

    @property
    def loaded(self) -> bool:
        return len(self.thrust) > 0

    @property
    def column(self) -> str:
        """The objective's name: ``E_<name>_kWh`` (shaft energy), ``B_<name>_kWh`` (battery
        energy) or ``F_<name>_kg`` (fuel)."""
        if self.powertrain_kind == "fuel":
            return f"F_{self.name}_kg"
        return f"{'B' if self.powertrain_kind == 'electric' else 'E'}_{self.name}_kWh"

    @property
    def scale(self) -> float:
        """SI value per unit of :attr:`column` (J per kWh, or 1 for kg)."""
        return 1.0 if self.powertrain_kind == "fuel" else 3.6e6


@dataclass(frozen=True)
class StructuralMargin:
    """The requirements' ``[structure]`` table (SI): keep the rpm range ``keep_clear_rpm``
    free of no-go bands of ``orders`` ("1,2,3,4,B,2B") at frequency ``margin``, blade of
    ``material``; the reduced model's ``elements`` and ``rpm_samples`` (speeds over the
    keep-clear range: this constraint's only; the design-stage ``flap_1p`` check solves at
    the ends of its range, :mod:`propsched.design.structural`); ``shank`` the structural root
    given to every design (:class:`propsched.geometry.Shank`)."""

    keep_clear_rpm: tuple[float, float]
    margin: float = 0.02
    orders: str = "1,2,3,4,B,2B"
    material: Material = STEEL
    elements: int = 40
    rpm_samples: int = 5
    shank: Shank | None = None  # structural root of every design (None: clamped at the hub)


@dataclass(frozen=True)
class ConventionalLevels:
    """The requirements' ``[conventional]`` table: how the aircraft's operators set the
    propeller speed per phase (``levels``, the ``--levels`` syntax, percentages of
    ``reference_rpm``); with ``reference_diameter_m`` the reference is the rpm of a
    propeller of that diameter, so another diameter flies it at the same tip speed.
    ``schedule --baseline conventional=FILE.toml`` flies it as a fixed-level baseline."""

    levels: str
    reference_rpm: float
    reference_diameter_m: float | None = None


@dataclass(frozen=True)
class Requirements:
    """What the design stage needs from the aircraft (see the module docstring)."""

    name: str
    propellers: int
    points: tuple[OperatingPoint, ...]
    diameter_mm: tuple[int, int] = (1200, 2000)
    diameter_step_mm: int = 1
    blades: tuple[int, int] = (4, 13)
    hub_permille: tuple[int, int] = (150, 250)
    hub_step_permille: int = 1
    airfoils: tuple = ("any",) * 4  # per station: "any" or a tuple of airfoil names
    tip_mach: float = 0.8
    c_over_R: tuple[float, float] = (0.04, 0.4)
    alpha_mode: str = "operating"
    alpha_scale_deg: float = 5.0
    alpha_cap_deg: float | None = 25.0
    reynolds: str = "nearest"
    loss: str = "tip"
    mission: MissionObjective | None = None
    structure: StructuralMargin | None = None  # the no-go-band constraint (keep_clear_rpm)
    blade: BladeStructure = field(default_factory=BladeStructure)  # [structure]: the blade
    operating: Envelope | None = None  # the [operating] table (propsched.design.operating)
    study: dict = field(default_factory=dict)
    conventional: ConventionalLevels | None = None
    ncrit: float | None = None  # [polars] ncrit: the transition setting of the study's polars
    source: str = ""

    @property
    def design_point(self) -> OperatingPoint:
        return next(p for p in self.points if p.design)

    @property
    def max_thrust(self) -> float:
        """The largest point thrust per propeller [N] (normally takeoff): the bending load of
        the root-stress check."""
        return max(p.thrust for p in self.points)

    @property
    def off_design(self) -> tuple[OperatingPoint, ...]:
        return tuple(p for p in self.points if not p.design)

    @property
    def objective_names(self) -> tuple[str, ...]:
        """The objective columns: ``P_<label>_kW`` of the points with role objective/both
        in file order, then ``E_<mission>_kWh`` (per propeller)."""
        return tuple([f"P_{p.label}_kW" for p in self.points if p.objective]
                     + ([self.mission.column] if self.mission else []))


# ------------------------------------------------------------------------------ reading
def _allowed(lo, hi) -> str:
    """``outside 1 .. 64``, or with one bound only ``must be >= 4`` / ``must be <= 14``
    (not ``outside 4 .. None``)."""
    if lo is None:
        return f"must be <= {hi:g}"
    if hi is None:
        return f"must be >= {lo:g}"
    return f"outside {lo:g} .. {hi:g}"


class _Table:
    """A TOML table being read: typed getters that name the file and key on error, and a
    check that no unknown key is left."""

    def __init__(self, data: dict, where: str, path: str):
        self.data, self.where, self.path, self.used = data, where, path, set()

    def key(self, name: str) -> str:
        return f"{self.where}.{name}" if self.where else name

    def fail(self, name: str, message: str):
        raise UserError(f"{self.path}, key {self.key(name)}: {message}")

    def get(self, name: str, default=None, *, required: bool = False):
        self.used.add(name)
        if name not in self.data:
            if required:
                self.fail(name, "missing; add it")
            return default
        return self.data[name]

    def number(self, name: str, default=None, *, required=False, lo=None, hi=None,
               positive=False, integer=False):
        v = self.get(name, default, required=required)
        if v is None or (v is default and name not in self.data):
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(name, f"{excerpt(v)} is not a finite number")
        if integer and v != int(v):
            self.fail(name, f"{excerpt(v)} must be a whole number")
        if positive and v <= 0:
            self.fail(name, f"{excerpt(v)} must be positive")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            self.fail(name, f"{excerpt(v)} {_allowed(lo, hi)}")
        return int(v) if integer else float(v)

    def pair(self, name: str, default=None, *, required=False, lo=None, hi=None,
             integer=False):
        v = self.get(name, default, required=required)
        if v is None or (v is default and name not in self.data):
            return v
        ok = isinstance(v, list) and len(v) == 2 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            for x in v)
        if not ok or v[0] > v[1]:
            self.fail(name, f"{excerpt(v)} must be [LOW, HIGH] with LOW <= HIGH")
        if integer and any(x != int(x) for x in v):
            self.fail(name, f"{excerpt(v)} must be whole numbers")
        if (lo is not None and v[0] < lo) or (hi is not None and v[1] > hi):
            self.fail(name, f"{excerpt(v)} {_allowed(lo, hi)}")
        return (int(v[0]), int(v[1])) if integer else (float(v[0]), float(v[1]))

    def text(self, name: str, default=None, *, required=False, choices=None):
        v = self.get(name, default, required=required)
        if v is None or (v is default and name not in self.data):
            return v
        if not isinstance(v, str) or not v.strip():
            self.fail(name, f"{excerpt(v)} must be a non-empty string")
        if choices is not None and v not in choices:
            self.fail(name, f"{excerpt(v)} is not one of {', '.join(choices)}")
        return v

    def table(self, name: str, *, required=False) -> _Table | None:
        v = self.get(name, None, required=required)
        if v is None:
            return None
        if not isinstance(v, dict):
            self.fail(name, f"must be a table [{self.key(name)}]")
        return _Table(v, self.key(name), self.path)

    def done(self, allowed_hint: str = ""):
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            self.fail(unknown[0], "unknown key; allowed: " + ", ".join(sorted(self.used))
                      + allowed_hint)


def load_requirements(path=None) -> Requirements:
    """Read and validate a requirements TOML file (the paper's when ``path`` is None)."""
    if path is None:
        text, where, folder = PAPER_REQUIREMENTS_FILE.read_text(), "paper requirements", None
    else:
        p = Path(path)
        if not p.is_file():
            raise UserError(f"requirements file not found: {p}; give a TOML file (format: "
                            "README, 'Design your own propeller')")
        # size, nesting and value limits (io.validate) checked before and after parsing
        return parse_requirements(read_toml(p, "requirements"), str(p), p.parent)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{where}: not valid TOML ({exc}); fix the syntax") from None
    return parse_requirements(data, where, folder)


def parse_requirements(data: dict, where: str, folder: Path | None) -> Requirements:
    """:class:`Requirements` from parsed TOML ``data`` (``where`` names the file in errors;
    mission files are relative to ``folder``)."""
    top = _Table(data, "", where)
    ac = top.table("aircraft", required=True)
    name = ac.text("name", "aircraft")
    n_prop = ac.number("propellers", required=True, lo=1, hi=64, integer=True)
    ac.done()
    tip_mach, points = _constraints_and_points(top, n_prop)
    var = top.table("variables", required=True)
    diameter = var.pair("diameter_mm", required=True, lo=100, hi=20000, integer=True)
    d_step = var.number("diameter_step_mm", 1, lo=1, integer=True)
    blades = var.pair("blades", required=True, lo=2, hi=20, integer=True)
    hub = var.pair("hub_ratio", required=True, lo=0.01, hi=0.6)
    hub_pm = (round(hub[0] * 1000), round(hub[1] * 1000))
    if any(abs(h * 1000 - round(h * 1000)) > 1e-6 for h in hub):
        var.fail("hub_ratio", f"{list(hub)} must be multiples of 0.001")
    hub_step = var.number("hub_ratio_step", 0.001, lo=0.001, hi=0.5)
    if abs(hub_step * 1000 - round(hub_step * 1000)) > 1e-6:
        var.fail("hub_ratio_step", f"{hub_step} must be a multiple of 0.001")
    airfoils = _airfoils(var)
    var.done()
    con = top.table("constraints")
    c_r, alpha, re_rule, loss = (0.04, 0.4), ("operating", 5.0, 25.0), "nearest", "tip"
    if con is not None:
        c_r = con.pair("c_over_R", c_r, lo=1e-4, hi=2.0)
        mode = con.text("alpha", "operating", choices=ALPHA_MODES)
        scale = con.number("alpha_scale_deg", 5.0, positive=True)
        cap = con.number("alpha_cap_deg", 25.0, positive=True)
        alpha = (mode, scale, cap)
        re_rule = con.text("reynolds", re_rule, choices=REYNOLDS_RULES)
        loss = con.text("loss", loss, choices=LOSS_MODELS)
        con.used.add("tip_mach")
        con.done()
    mission = _mission(top, folder, n_prop, any(p.objective for p in points))
    structure, blade = _structure(top)
    operating = _operating(top)
    study = _study(top)
    conventional = _conventional(top)
    ncrit = _polar_setting(top)
    top.done()
    if not any(p.objective for p in points) and (mission is None):
        raise UserError(f"{where}: no objective; give a point role = \"objective\" or "
                        "\"both\", or a [mission] table")
    return Requirements(
        name=name, propellers=n_prop, points=points, diameter_mm=diameter,
        diameter_step_mm=d_step, blades=blades, hub_permille=hub_pm,
        hub_step_permille=round(hub_step * 1000), airfoils=airfoils, tip_mach=tip_mach,
        c_over_R=c_r, alpha_mode=alpha[0], alpha_scale_deg=alpha[1], alpha_cap_deg=alpha[2],
        reynolds=re_rule, loss=loss, mission=mission, structure=structure, blade=blade,
        operating=operating, study=study, source=where, conventional=conventional,
        ncrit=ncrit)


def _constraints_and_points(top: _Table, n_prop: int):
    con = top.table("constraints")
    tip_mach = 0.8 if con is None else con.number("tip_mach", 0.8, lo=0.1, hi=1.5)
    raw = top.get("point", required=True)
    if not isinstance(raw, list) or not raw or not all(isinstance(p, dict) for p in raw):
        top.fail("point", "give one [[point]] table per design point")
    points = [_point(_Table(p, f"point[{k}]", top.path), n_prop, tip_mach)
              for k, p in enumerate(raw)]
    names = [p.name for p in points]
    for k, n in enumerate(names):
        if n in names[:k]:
            raise UserError(f"{top.path}, key point[{k}].name: {n!r} used twice; name each "
                            "point once")
    labels = [p.label for p in points]
    for k, n in enumerate(labels):
        if n in labels[:k]:
            raise UserError(f"{top.path}, key point[{k}].label: {n!r} used twice")
    n_design = sum(p.design for p in points)
    if n_design != 1:
        raise UserError(f"{top.path}, key point: {n_design} points have design = true; "
                        "exactly one point is the MIL design point")
    return tip_mach, tuple(points)


#: plausibility limits of an operating point (as a mission step's, schedule/mission.py)
MAX_VELOCITY_MPS = 300.0
MAX_THRUST_N = 1.0e6
MAX_POWER_KW = 1.0e5


def _point(t: _Table, n_prop: int, tip_mach: float) -> OperatingPoint:
    name = t.text("name", required=True)
    if not name.replace("_", "").isalnum():
        t.fail("name", f"{name!r}: use letters, digits and _ only (it names CSV columns)")
    label = t.text("label", name)
    if not label.replace("_", "").isalnum():
        t.fail("label", f"{label!r}: use letters, digits and _ only")
    alt = t.number("altitude_m", required=True, lo=-500.0, hi=20000.0)
    v = t.number("velocity_mps", positive=True, hi=MAX_VELOCITY_MPS)
    mach = t.number("mach", positive=True, hi=1.0)
    if (v is None) == (mach is None):
        t.fail("velocity_mps", "give exactly one of velocity_mps or mach")
    if v is None:
        v = mach * isa(alt).speed_of_sound_mps
    thrust = t.number("thrust_N", positive=True, hi=MAX_THRUST_N)
    total = t.number("thrust_total_N", positive=True, hi=MAX_THRUST_N * n_prop)
    if (thrust is None) == (total is None):
        t.fail("thrust_N", "give exactly one of thrust_N (per propeller) or thrust_total_N "
                           "(all propellers)")
    if thrust is None:
        thrust = total / n_prop
    role = t.text("role", "objective", choices=ROLES)
    design = t.get("design", False)
    if not isinstance(design, bool):
        t.fail("design", f"{design!r} must be true or false")
    rpm = t.pair("rpm", (1000.0, 3000.0), lo=10.0, hi=100000.0)
    rpm_step = t.number("rpm_step", 1, lo=1, hi=10_000, integer=True)
    if design and any(r != int(r) for r in rpm):
        t.fail("rpm", f"{list(rpm)}: the design point's rpm bounds must be whole numbers")
    beta = t.pair("beta75_deg", (0.0, 65.0), lo=-30.0, hi=90.0)
    pmax = t.number("max_power_kW", positive=True, hi=MAX_POWER_KW)
    if role == "both" and pmax is None:
        t.fail("max_power_kW", 'role = "both" needs max_power_kW (the power available per '
                               'propeller); without a limit use role = "objective"')
    if role == "objective" and pmax is not None:
        t.fail("role", 'a point with max_power_kW is a constraint: set role = "both" (or '
                       '"constraint")')
    t.done()
    return OperatingPoint(name=name, label=label, altitude=alt, velocity=v, thrust=thrust,
                          role=role, design=design, rpm_bounds=rpm, rpm_step=rpm_step,
                          beta75_bounds=(math.radians(beta[0]), math.radians(beta[1])),
                          max_power=None if pmax is None else pmax * 1e3)


def _airfoils(var: _Table):
    v = var.get("airfoils", "any")
    if v == "any":
        return ("any",) * 4

    def names(x, key):
        if x == "any":
            return "any"
        if not isinstance(x, list) or not x or not all(isinstance(a, str) for a in x):
            var.fail(key, f"{x!r} must be \"any\" or a list of airfoil names")
        return tuple(x)

    if isinstance(v, list) and len(v) == 4 and all(isinstance(x, (list, str)) for x in v) \
            and not all(isinstance(x, str) and x != "any" for x in v):
        return tuple(names(x, "airfoils") for x in v)
    return (names(v, "airfoils"),) * 4


#: what steers the search of a study with a mission (:class:`MissionObjective`)
MISSION_SEARCHES = ("points", "objective")


def _mission(top: _Table, folder: Path | None, n_prop: int,
             point_objectives: bool) -> MissionObjective | None:
    m = top.table("mission")
    if m is None:
        return None
    file = m.text("file", required=True)
    path = Path(file) if folder is None or Path(file).is_absolute() else folder / file
    if path.suffix.lower() != ".csv":  # a path field reads only a file named as its format
        m.fail("file", f"{excerpt(file)} must name a mission CSV (*.csv)")
    name = m.text("name", "mission")
    if not name.replace("_", "").isalnum():
        m.fail("name", f"{name!r}: use letters, digits and _ only (it names CSV columns)")
    rpm = m.pair("rpm", (800.0, 3000.0), lo=10.0, hi=100000.0)
    beta = m.pair("beta75_deg", (0.0, 75.0), lo=-30.0, hi=90.0)
    powertrain = m.text("powertrain", None)
    search = m.text("search", "points" if point_objectives else "objective",
                    choices=MISSION_SEARCHES)
    if search == "points" and not point_objectives:
        m.fail("search", '"points" needs a [[point]] with role = "objective" or "both"; '
                         'use search = "objective"')
    m.done()
    kind = None
    if powertrain is not None:
        from propsched.powertrain import load_powertrain

        local = Path(powertrain) if folder is None else folder / powertrain
        powertrain = str(local) if local.is_file() else powertrain
        try:
            kind = load_powertrain(powertrain).kind
        except UserError as exc:
            raise UserError(f"{m.path}, key mission.powertrain: {exc}") from None
    return MissionObjective(name=name, file=str(path), rpm_bounds=rpm,
                            beta75_bounds=(math.radians(beta[0]), math.radians(beta[1])),
                            powertrain=powertrain, powertrain_kind=kind, search=search)


def _structure(top: _Table) -> tuple[StructuralMargin | None, BladeStructure]:
    """The ``[structure]`` table: the blade structure (material, construction, shank rule,
    design-stage checks) and, with ``keep_clear_rpm``, the no-go-band constraint."""
    s = top.table("structure")
    if s is None:
        return None, BladeStructure()
    margin = s.number("margin", 0.02, lo=1e-4, hi=0.5)
    orders = s.get("orders", "1,2,3,4,B,2B")
    if isinstance(orders, list):
        orders = ",".join(str(o) for o in orders)
    if not isinstance(orders, str):
        s.fail("orders", f"{orders!r}: give engine orders like \"1,2,3,4,B,2B\"")
    try:
        parse_orders(orders, 1)
    except UserError as exc:
        s.fail("orders", str(exc))
    material = _material(s)
    construction = s.text("construction", "solid", choices=CONSTRUCTIONS)
    sf = s.number("safety_factor", 2.0, lo=1.0, hi=10.0)
    checks = s.get("checks", True)
    if not isinstance(checks, bool):
        s.fail("checks", f"{checks!r} must be true or false")
    elements = s.number("elements", 40, lo=2, hi=100, integer=True)
    samples = s.number("rpm_samples", 5, lo=2, hi=50, integer=True)
    source = s.text("source", "")
    shank, rule = None, ShankRule(safety_factor=sf)
    sh = s.table("shank")
    if sh is not None:
        clamp = sh.number("clamp_r_over_R", lo=0.0, hi=0.9)
        end = sh.number("end_r_over_R", lo=0.0 if clamp is None else clamp, hi=0.95)
        blend = sh.number("blend_end_r_over_R", lo=0.0 if end is None else end, hi=0.99)
        diameter = sh.number("diameter_mm", positive=True)
        sh.done()
        rule = ShankRule(sf, clamp, end, blend, None if diameter is None else diameter / 1e3)
        if None not in (clamp, end, blend, diameter):
            shank = Shank(clamp, end, blend, diameter / 1e3, diameter / 1e3)
    keep = s.get("keep_clear_rpm")
    nogo = None
    if keep is not None:
        lo, hi = s.pair("keep_clear_rpm", required=True, lo=1.0, hi=100000.0)
        if not lo < hi:
            s.fail("keep_clear_rpm", f"[{lo:g}, {hi:g}]: give LOW < HIGH")
        nogo = StructuralMargin(keep_clear_rpm=(lo, hi), margin=margin, orders=orders,
                                material=material, elements=elements, rpm_samples=samples,
                                shank=shank)
    s.done()
    return nogo, BladeStructure(material, construction, rule, checks, margin, elements, source,
                                orders)


def _material(s: _Table) -> Material:
    """``material`` (a preset of :mod:`propsched.structure.materials`, or a name) with
    ``E_GPa``, ``G_GPa``, ``density_kgpm3``, ``poisson``, ``allowable_MPa`` overriding the
    preset's values (all of E_GPa, density_kgpm3 and allowable_MPa for a non-preset name)."""
    name = s.text("material", "steel")
    e = s.number("E_GPa", positive=True)
    g = s.number("G_GPa", positive=True)
    rho = s.number("density_kgpm3", positive=True)
    nu = s.number("poisson", lo=0.0, hi=0.499)
    allow = s.number("allowable_MPa", positive=True)
    if name in PRESETS:
        base = PRESETS[name]
    elif None in (e, rho, allow):
        s.fail("material", f"{name!r} is not a preset ({', '.join(PRESETS)}); for your own "
                           "material give E_GPa, density_kgpm3 and allowable_MPa (and G_GPa)")
    else:
        base = Material(name, e * 1e9, rho, 0.3 if nu is None else nu, source="requirements")
    if (e, g, rho, nu, allow) == (None,) * 5:
        return base
    return replace(base, E_Pa=base.E_Pa if e is None else e * 1e9,
                   rho_kgpm3=base.rho_kgpm3 if rho is None else rho,
                   poisson=base.poisson if nu is None else nu,
                   shear_Pa=base.shear_Pa if g is None else g * 1e9,
                   allowable_Pa=base.allowable_Pa if allow is None else allow * 1e6,
                   source=base.source + ("; " if base.source else "")
                   + "values overridden in the requirements")


def _polar_setting(top: _Table) -> float | None:
    """The optional ``[polars]`` table: ``ncrit``, the e^N transition setting of the bundled
    polar database the study uses (:class:`propsched.config.RunConfig` ``ncrit``; the
    command line's ``--ncrit`` or ``$PROPSCHED_NCRIT`` override it)."""
    t = top.table("polars")
    if t is None:
        return None
    ncrit = t.number("ncrit", None, positive=True, hi=14.0)
    t.done()
    return ncrit


def _operating(top: _Table) -> Envelope | None:
    """The optional ``[operating]`` table: the aircraft's envelope where the design points
    and the mission do not give all of it (``rpm``, ``beta75_deg``, ``campbell_rpm``; the
    tip-Mach limit is ``[constraints] tip_mach``), :mod:`propsched.design.operating`."""
    t = top.table("operating")
    if t is None:
        return None
    rpm = t.pair("rpm", lo=1.0, hi=100000.0)
    beta = t.pair("beta75_deg", lo=-89.0, hi=89.0)
    campbell = t.pair("campbell_rpm", lo=0.0, hi=100000.0)
    for name, v in (("rpm", rpm), ("beta75_deg", beta), ("campbell_rpm", campbell)):
        if v is not None and not v[0] < v[1]:
            t.fail(name, f"{list(v)}: give LOW < HIGH")
    t.done(" (the tip-Mach limit is [constraints] tip_mach)")
    return Envelope(rpm_range=rpm, campbell_rpm_range=campbell,
                    beta75_range_rad=None if beta is None else tuple(map(math.radians, beta)))


def _conventional(top: _Table) -> ConventionalLevels | None:
    c = top.table("conventional")
    if c is None:
        return None
    levels = c.text("levels", required=True)
    items = [t.strip() for t in levels.split(",") if t.strip()]
    if not items or any("=" not in t for t in items):
        c.fail("levels", f"{levels!r} must be NAME=VALUE items separated by commas, e.g. "
                         "\"takeoff=100%,climb=100%,cruise=82%,descent=82%\"")
    ref = c.number("reference_rpm", required=True, positive=True, hi=100000.0)
    dia = c.number("reference_diameter_mm", None, positive=True, hi=20000.0)
    c.done()
    return ConventionalLevels(levels=levels, reference_rpm=ref,
                              reference_diameter_m=None if dia is None else dia / 1e3)


def _study(top: _Table) -> dict:
    s = top.table("study")
    if s is None:
        return {}
    out = {}
    algs = s.get("algorithms")
    if algs is not None:
        if not isinstance(algs, list) or not all(isinstance(a, str) for a in algs):
            s.fail("algorithms", f"{algs!r} must be a list of names, e.g. [\"nsga2\"]")
        out["algorithms"] = tuple(algs)
    for key, lo in (("pop", 4), ("gen", 1), ("seeds", 1), ("seed", 0)):
        v = s.number(key, None, lo=lo, integer=True)
        if v is not None:
            out[key] = v
    s.done()
    return out
