"""The aircraft's operating envelope as a propeller carries it, and the one rule that turns it
into the limits of every stage.

A propeller JSON may hold an ``operating`` block (written by ``design`` from the requirements
TOML, :func:`propsched.design.operating.envelope_from_requirements`; optional, every field
optional)::

    "operating": {"rpm": [800, 1250], "tip_mach_max": 0.8, "beta75_deg": [0, 75],
                  "campbell_rpm": [800, 1250], "campbell_margin": 0.02,
                  "campbell_orders": "1,2,3,4,B,2B", "source": "aircraft/atr72_class.toml"}

``rpm``: the rotational speeds the aircraft allows; ``tip_mach_max``: the helical tip-Mach
limit; ``beta75_deg``: the blade angle at 75 % radius (twist(0.75 R) + collective offset, the
schedule CSVs' ``beta75_deg``); ``campbell_rpm``: the rpm range in which Campbell no-go bands
matter (the requirements' structural keep-clear range, else the rpm range);
``campbell_margin`` and ``campbell_orders``: the relative frequency margin and the engine
orders ("1,2,3,4,B,2B", B = blade count) of those no-go bands (the requirements'
``[structure] margin`` and ``orders``).

The rule (:func:`resolve`), the same for the CLI and the Python API: each limit is taken from
the explicit option if one is given (``option``), else from the propeller's operating block
(``propeller file``), else from the built-in default (``built-in default``,
:data:`BUILT_IN`). Each end of a range is a limit of its own (``--rpm-max`` alone keeps the
file's lowest rpm). The resolved limits carry where each came from, for the headlines and
summary files.

SI inside (rpm stays rpm, angles in radians); degrees only in the JSON.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from propsched.errors import UserError

OPTION, FILE, DEFAULT = "option", "propeller file", "built-in default"


@dataclass(frozen=True)
class Envelope:
    """An operating envelope (every field optional: None = not given). ``beta75_range_rad``
    bounds beta_75 [rad]; ``source`` says where the block came from (a requirements file)."""

    rpm_range: tuple[float, float] | None = None
    tip_mach_max: float | None = None
    beta75_range_rad: tuple[float, float] | None = None
    campbell_rpm_range: tuple[float, float] | None = None
    campbell_margin: float | None = None
    campbell_orders: str | None = None
    source: str = ""

    def to_json(self) -> dict:
        """The JSON ``operating`` block (degrees for the blade angle; absent fields left out)."""
        out: dict = {}
        if self.rpm_range is not None:
            out["rpm"] = [float(v) for v in self.rpm_range]
        if self.tip_mach_max is not None:
            out["tip_mach_max"] = float(self.tip_mach_max)
        if self.beta75_range_rad is not None:
            out["beta75_deg"] = [round(math.degrees(v), 9) for v in self.beta75_range_rad]
        if self.campbell_rpm_range is not None:
            out["campbell_rpm"] = [float(v) for v in self.campbell_rpm_range]
        if self.campbell_margin is not None:
            out["campbell_margin"] = float(self.campbell_margin)
        if self.campbell_orders is not None:
            out["campbell_orders"] = self.campbell_orders
        if self.source:
            out["source"] = self.source
        return out


    def describe(self) -> str:
        """``rpm 800-1250, tip Mach 0.8, beta75 0-75 deg, Campbell range 800-1250 rpm, no-go
        margin 2 %, EO 1,2,3,4,B,2B (from SOURCE)``: the fields given, for a headline."""
        parts = []
        if self.rpm_range is not None:
            parts.append(f"rpm {self.rpm_range[0]:g}-{self.rpm_range[1]:g}")
        if self.tip_mach_max is not None:
            parts.append(f"tip Mach {self.tip_mach_max:g}")
        if self.beta75_range_rad is not None:
            lo, hi = (math.degrees(v) for v in self.beta75_range_rad)
            parts.append(f"beta75 {lo:.4g}-{hi:.4g} deg")
        if self.campbell_rpm_range is not None:
            lo, hi = self.campbell_rpm_range
            parts.append(f"Campbell range {lo:g}-{hi:g} rpm")
        if self.campbell_margin is not None:
            parts.append(f"no-go margin {100 * self.campbell_margin:g} %")
        if self.campbell_orders is not None:
            parts.append(f"EO {self.campbell_orders}")
        return (", ".join(parts) or "no limits") + (f" (from {self.source})" if self.source
                                                    else "")


#: the limits when neither an option nor the propeller file gives one: rpm 800-3000, tip Mach
#: 0.8 (the paper's), blade angle at 75 % radius 0-75 deg (fine pitch to near feather, not
#: meant to be active), Campbell bands over the whole sweep (no operating range) of engine
#: orders 1, 2, 3, 4, B, 2B within a 2 % frequency margin (the paper's, section 6.2)
BETA75_RANGE_DEG = (0.0, 75.0)
BUILT_IN = Envelope(rpm_range=(800.0, 3000.0), tip_mach_max=0.8,
                    beta75_range_rad=tuple(map(math.radians, BETA75_RANGE_DEG)),
                    campbell_rpm_range=None, campbell_margin=0.02,
                    campbell_orders="1,2,3,4,B,2B")
#: top of the Campbell sweep when no option and no file range asks for more [rpm]
CAMPBELL_RPM_MAX = 3000.0
KEYS = ("rpm", "tip_mach_max", "beta75_deg", "campbell_rpm", "campbell_margin",
        "campbell_orders", "source")


def _number(value, where: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise UserError(f"{where}: operating.{key} must be a finite number, got {value!r}")
    return float(value)


def _pair(raw: dict, key: str, where: str, lo: float, hi: float, unit: str):
    if key not in raw:
        return None
    value = raw[key]
    if not isinstance(value, list) or len(value) != 2:
        raise UserError(f"{where}: operating.{key} must be [LOW, HIGH] [{unit}], got {value!r}")
    a, b = (_number(v, where, key) for v in value)
    if not (lo <= a < b <= hi):
        raise UserError(f"{where}: operating.{key} = {value!r} must satisfy {lo:g} <= LOW < "
                        f"HIGH <= {hi:g} [{unit}]")
    return a, b


#: one engine order of ``campbell_orders``: N or NB (B = blade count), N a positive integer
#: (the syntax of :func:`propsched.structure.resonance.parse_orders`, which this lower layer
#: may not import: tests/test_import_graph.py)
_ORDER = re.compile(r"\s*(?:[1-9][0-9]*|(?:[1-9][0-9]*)?\s*[bB])\s*")


def envelope_from_json(raw, where: str) -> Envelope | None:
    """Validate a propeller JSON's optional ``operating`` block (None when absent)."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise UserError(f"{where}: 'operating' must be an object, e.g. {{\"rpm\": [800, 1250]}}")
    unknown = sorted(set(raw) - set(KEYS))
    if unknown:
        raise UserError(f"{where}: operating: unknown field(s) {', '.join(unknown)} (allowed: "
                        f"{', '.join(KEYS)})")
    rpm = _pair(raw, "rpm", where, 1e-9, 1e6, "rpm")
    beta = _pair(raw, "beta75_deg", where, -89.0, 89.0, "deg")
    campbell = _pair(raw, "campbell_rpm", where, 0.0, 1e6, "rpm")
    tip = None
    if "tip_mach_max" in raw:
        tip = _number(raw["tip_mach_max"], where, "tip_mach_max")
        if not 0.1 < tip <= 1.5:
            raise UserError(f"{where}: operating.tip_mach_max must lie in (0.1, 1.5], got {tip}")
    margin = None
    if "campbell_margin" in raw:
        margin = _number(raw["campbell_margin"], where, "campbell_margin")
        if not 0 < margin < 1:
            raise UserError(f"{where}: operating.campbell_margin must lie in (0, 1) (0.02 = "
                            f"2 %), got {margin}")
    orders = raw.get("campbell_orders")
    if orders is not None and not (isinstance(orders, str) and all(
            _ORDER.fullmatch(t) for t in orders.split(","))):
        raise UserError(f"{where}: operating.campbell_orders must list positive engine orders "
                        f"and B multiples like \"1,2,3,4,B,2B\", got {orders!r}")
    source = raw.get("source", "")
    if not isinstance(source, str):
        raise UserError(f"{where}: operating.source must be a string, got {source!r}")
    return Envelope(rpm_range=rpm, tip_mach_max=tip,
                    beta75_range_rad=None if beta is None else tuple(map(math.radians, beta)),
                    campbell_rpm_range=campbell, campbell_margin=margin,
                    campbell_orders=orders, source=source)


@dataclass(frozen=True)
class Resolved:
    """Limits after :func:`resolve` (SI; rpm in rpm) and, per limit name, where it came from
    (:data:`OPTION`, :data:`FILE` or :data:`DEFAULT`)."""

    rpm_min: float
    rpm_max: float
    beta75_min_rad: float
    beta75_max_rad: float
    tip_mach_max: float
    campbell_range: tuple[float, float] | None
    campbell_rpm_max: float
    campbell_margin: float
    campbell_orders: str
    source: dict[str, str] = field(default_factory=dict)


def _pick(name: str, given, from_file, default, source: dict):
    if given is not None:
        source[name] = OPTION
        return given
    if from_file is not None:
        source[name] = FILE
        return from_file
    source[name] = DEFAULT
    return default


def _numbers(values, name: str) -> tuple[float, ...]:
    """``values`` as floats, or a UserError naming the parameter ``name``."""
    try:
        return tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise UserError(f"{name} must be numbers [rpm], got {values!r}", parameters=(name,),
                        value=values) from None


def resolve(envelope: Envelope | None, *, rpm_min: float | None = None,
            rpm_max: float | None = None, beta75_min_rad: float | None = None,
            beta75_max_rad: float | None = None, tip_mach_max: float | None = None,
            campbell_range=None, campbell_rpm_max: float | None = None,
            campbell_margin: float | None = None,
            campbell_orders: str | None = None) -> Resolved:
    """Every limit from the explicit value given (not None), else the propeller's
    ``envelope``, else :data:`BUILT_IN`. ``campbell_range`` "all" asks for every band (no
    range); without it, the file's ``campbell_rpm``, else its ``rpm`` range, else none. The
    Campbell sweep top ``campbell_rpm_max`` defaults to :data:`CAMPBELL_RPM_MAX`, raised to
    the file's highest rpm; the no-go margin ``campbell_margin`` and engine orders
    ``campbell_orders`` follow the rule of every limit. A range whose ends come from different
    places and cross is one UserError naming both."""
    env = envelope or Envelope()
    src: dict[str, str] = {}
    f_rpm = env.rpm_range or (None, None)
    f_beta = env.beta75_range_rad or (None, None)
    out = {
        "rpm_min": _pick("rpm_min", rpm_min, f_rpm[0], BUILT_IN.rpm_range[0], src),
        "rpm_max": _pick("rpm_max", rpm_max, f_rpm[1], BUILT_IN.rpm_range[1], src),
        "beta75_min_rad": _pick("beta75_min", beta75_min_rad, f_beta[0],
                                BUILT_IN.beta75_range_rad[0], src),
        "beta75_max_rad": _pick("beta75_max", beta75_max_rad, f_beta[1],
                                BUILT_IN.beta75_range_rad[1], src),
        "tip_mach_max": _pick("tip_mach_max", tip_mach_max, env.tip_mach_max,
                              BUILT_IN.tip_mach_max, src),
        "campbell_margin": _pick("campbell_margin", campbell_margin, env.campbell_margin,
                                 BUILT_IN.campbell_margin, src),
        "campbell_orders": _pick("campbell_orders", campbell_orders, env.campbell_orders,
                                 BUILT_IN.campbell_orders, src),
    }
    for lo, hi, unit, scale in (("rpm_min", "rpm_max", "rpm", 1.0),
                                ("beta75_min", "beta75_max", "deg", 180.0 / math.pi)):
        a, b = out[_FIELD.get(lo, lo)], out[_FIELD.get(hi, hi)]
        if a >= b and src[lo] != src[hi]:
            raise UserError(f"{lo} {a * scale:g} {unit} ({origin(src[lo], env)}) is "
                            f"not below {hi} {b * scale:g} {unit} "
                            f"({origin(src[hi], env)}); give both ends of the range",
                            parameters=(lo, hi))
    file_campbell = env.campbell_rpm_range or env.rpm_range
    if isinstance(campbell_range, str):
        if campbell_range.strip().lower() != "all":
            raise UserError(f"operating_range must be LO,HI rpm or 'all', got "
                            f"{campbell_range!r}", parameters=("operating_range",),
                            value=campbell_range)
        src["campbell_range"] = OPTION
        crange = None
    else:
        crange = _pick("campbell_range", None if campbell_range is None else
                       _numbers(campbell_range, "operating_range"), file_campbell, None, src)
    if campbell_rpm_max is not None:
        _numbers([campbell_rpm_max], "rpm_max")
    file_top = max([CAMPBELL_RPM_MAX, *(r[1] for r in (env.rpm_range, env.campbell_rpm_range)
                                        if r is not None)])
    top = _pick("campbell_rpm_max", campbell_rpm_max,
                file_top if file_top > CAMPBELL_RPM_MAX else None, CAMPBELL_RPM_MAX, src)
    return Resolved(**out, campbell_range=None if crange is None else tuple(crange),
                    campbell_rpm_max=float(top), source=src)


_FIELD = {"beta75_min": "beta75_min_rad", "beta75_max": "beta75_max_rad"}


def origin(source: str, env: Envelope | None) -> str:
    """``propeller file, from aircraft/uav25.toml`` when a limit came from a file whose block
    names its source, else ``source``."""
    return f"{source}, from {env.source}" if source == FILE and env and env.source else source


def provenance_text(limits, source: dict, names) -> str:
    """``rpm 800-1250 [propeller file], ...``: the limits ``names`` (``rpm``, ``beta75``,
    ``tip_mach_max``, ``campbell_range``, ``campbell_rpm_max``, ``campbell_margin``,
    ``campbell_orders``) of ``limits`` (a
    :class:`Resolved` or anything with its attribute names) and where each came from
    (``source``, by limit name), for a headline."""
    r, s = limits, source
    parts = []
    for name in names:
        if name == "rpm":
            parts.append(f"rpm {r.rpm_min:g}-{r.rpm_max:g} [{_both(s, 'rpm_min', 'rpm_max')}]")
        elif name == "beta75":
            parts.append(f"beta75 {math.degrees(r.beta75_min_rad):.4g}-"
                         f"{math.degrees(r.beta75_max_rad):.4g} deg "
                         f"[{_both(s, 'beta75_min', 'beta75_max')}]")
        elif name == "tip_mach_max":
            parts.append(f"tip Mach {r.tip_mach_max:g} [{s.get('tip_mach_max', 'given')}]")
        elif name == "campbell_range":
            rng = ("all bands" if r.campbell_range is None
                   else f"{r.campbell_range[0]:g}-{r.campbell_range[1]:g} rpm")
            parts.append(f"operating range {rng} [{s.get('campbell_range', 'given')}]")
        elif name == "campbell_rpm_max":
            parts.append(f"sweep to {r.campbell_rpm_max:g} rpm "
                         f"[{s.get('campbell_rpm_max', 'given')}]")
        elif name == "campbell_margin":
            parts.append(f"margin {100 * r.campbell_margin:g} % "
                         f"[{s.get('campbell_margin', 'given')}]")
        elif name == "campbell_orders":
            parts.append(f"EO {r.campbell_orders} [{s.get('campbell_orders', 'given')}]")
        else:
            raise ValueError(f"unknown limit {name!r}")
    return ", ".join(parts)


def _both(source: dict, lo: str, hi: str) -> str:
    a, b = source.get(lo, "given"), source.get(hi, "given")
    return a if a == b else f"low: {a}, high: {b}"
