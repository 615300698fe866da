"""Reading and validating powertrain files: a small TOML file and, for measured maps, a CSV grid.

Format (docs/guide/powertrain.md)::

    [powertrain]
    name = "..."
    type = "turboshaft" | "turboshaft_map" | "dc_motor" | "motor_map"
    battery_kWh = 24.8            # optional, electric only (reported beside the energy)

    [gearbox]                     # optional (default: direct drive)
    ratio = 17.16                 # engine / propeller speed
    efficiency = 0.985

    [limits]                      # optional, at the engine / motor shaft
    max_rpm = 2500.0
    min_rpm = 500.0
    max_torque_Nm = 220.0
    max_power_kW = 57.6

    [turboshaft]                  # type = "turboshaft"
    rated_power_kW, rated_sfc_kg_per_kWh, idle_fraction, best_rpm, speed_k (default 1)
    [dc_motor]                    # type = "dc_motor"
    kv_rpm_per_V, resistance_ohm, no_load_current_A, no_load_current_per_krpm_A (default 0),
    controller_efficiency (default 1)
    [motor_map]                   # type = "motor_map": CSV rpm, torque_Nm, efficiency
    file = "map.csv", controller_efficiency (default 1)
    [turboshaft_map]              # type = "turboshaft_map": CSV rpm, power_kW, altitude_m,
    file = "map.csv"              #   fuel_flow_kgps

A map CSV is a full grid: one row per combination of the axis values, rows sorted by the axes
(first column slowest), each axis strictly increasing. Every mistake is a :class:`UserError`
naming the file, key or line and column.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from propsched.errors import UserError
from propsched.io import check_size, read_toml
from propsched.powertrain.models import (
    DCMotor,
    Gearbox,
    Limits,
    MotorMap,
    Powertrain,
    Turboshaft,
    TurboshaftMap,
)

TYPES = ("turboshaft", "turboshaft_map", "dc_motor", "motor_map")
MOTOR_MAP_COLUMNS = ("rpm", "torque_Nm", "efficiency")
TURBOSHAFT_MAP_COLUMNS = ("rpm", "power_kW", "altitude_m", "fuel_flow_kgps")
#: Bundled powertrain files (src/propsched/data/powertrain/), by short name.
BUNDLED = Path(__file__).resolve().parents[1] / "data" / "powertrain"


class _Table:
    """One TOML table with typed, range-checked reads and a check for unknown keys."""

    def __init__(self, data, name: str, where: str):
        if not isinstance(data, dict):
            raise UserError(f"{where}: [{name}] must be a table")
        self.data, self.name, self.where, self.used = data, name, where, set()

    def fail(self, key: str, why: str):
        raise UserError(f"{self.where}: [{self.name}] {key}: {why}")

    def number(self, key, default=None, *, lo=None, hi=None, positive=False, required=False):
        self.used.add(key)
        if key not in self.data:
            if required:
                self.fail(key, "missing; add it (format: docs/guide/powertrain.md)")
            return default
        v = self.data[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(key, f"must be a finite number, got {v!r}")
        v = float(v)
        if positive and v <= 0:
            self.fail(key, f"must be > 0, got {v:g}")
        if lo is not None and v < lo:
            self.fail(key, f"must be >= {lo:g}, got {v:g}")
        if hi is not None and v > hi:
            self.fail(key, f"must be <= {hi:g}, got {v:g}")
        return v

    def text(self, key, default=None, required=False) -> str | None:
        self.used.add(key)
        if key not in self.data:
            if required:
                self.fail(key, "missing; add it (format: docs/guide/powertrain.md)")
            return default
        v = self.data[key]
        if not isinstance(v, str) or not v.strip():
            self.fail(key, f"must be a non-empty string, got {v!r}")
        return v.strip()

    def done(self):
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            self.fail(unknown[0], "unknown key; allowed: " + ", ".join(sorted(self.used)))


def _efficiency(table: _Table, key: str, default=1.0) -> float:
    v = table.number(key, default)
    if not 0.0 < v <= 1.0:
        table.fail(key, f"an efficiency must lie in (0, 1], got {v:g}")
    return v


def load_powertrain(path) -> Powertrain:
    """Read and validate a powertrain TOML file (and its map CSV); a bundled name
    (``pw127_class``, ``e811_class``, ``paper_turboshaft``) is looked up in the package data."""
    p = Path(path)
    if not p.exists() and (BUNDLED / f"{path}.toml").is_file():
        p = BUNDLED / f"{path}.toml"
    where = str(p)
    data = read_toml(p, "powertrain")  # size, nesting and value limits (io.validate)
    top = _Table(data, "", where)
    top.used.update(("powertrain", "gearbox", "limits", *TYPES))
    top.done()
    if "powertrain" not in data:
        raise UserError(f"{where}: missing table [powertrain] (name, type); format: "
                        "docs/guide/powertrain.md")
    head = _Table(data["powertrain"], "powertrain", where)
    name = head.text("name", p.stem)
    kind = head.text("type", required=True)
    if kind not in TYPES:
        head.fail("type", f"{kind!r} is not one of {', '.join(TYPES)}")
    battery = head.number("battery_kWh", None, positive=True)
    head.done()
    for other in TYPES:
        if other != kind and other in data:
            raise UserError(f"{where}: table [{other}] given but type = {kind!r}; remove it")
    if kind not in data:
        raise UserError(f"{where}: type = {kind!r} needs a table [{kind}]; format: "
                        "docs/guide/powertrain.md")
    gearbox = Gearbox()
    if "gearbox" in data:
        g = _Table(data["gearbox"], "gearbox", where)
        gearbox = Gearbox(ratio=g.number("ratio", 1.0, positive=True, hi=1000.0),
                          efficiency=_efficiency(g, "efficiency"))
        g.done()
    limits = Limits()
    if "limits" in data:
        li = _Table(data["limits"], "limits", where)
        power = li.number("max_power_kW", None, positive=True)
        limits = Limits(max_rpm=li.number("max_rpm", None, positive=True),
                        min_rpm=li.number("min_rpm", None, lo=0.0),
                        max_torque_Nm=li.number("max_torque_Nm", None, positive=True),
                        max_power_W=None if power is None else 1e3 * power)
        li.done()
        if (limits.min_rpm is not None and limits.max_rpm is not None
                and limits.min_rpm >= limits.max_rpm):
            li.fail("min_rpm", f"{limits.min_rpm:g} must be below max_rpm {limits.max_rpm:g}")
    t = _Table(data[kind], kind, where)
    source = _source(kind, t, p.parent)
    t.done()
    if battery is not None and source.kind != "electric":
        raise UserError(f"{where}: [powertrain] battery_kWh: only for an electric source "
                        f"(type = {kind!r}); remove it")
    return Powertrain(name=name, source=source, gearbox=gearbox, limits=limits,
                      battery_kWh=battery, file=where)


def _source(kind: str, t: _Table, folder: Path):
    if kind == "turboshaft":
        return Turboshaft(
            rated_power_W=1e3 * t.number("rated_power_kW", required=True, positive=True),
            rated_sfc_kg_per_Ws=t.number("rated_sfc_kg_per_kWh", required=True, positive=True,
                                         hi=5.0) / 3.6e6,
            idle_fraction=t.number("idle_fraction", required=True, lo=0.0, hi=0.95),
            best_rpm=t.number("best_rpm", required=True, positive=True),
            speed_k=t.number("speed_k", 1.0, lo=0.0, hi=3.0))
    if kind == "dc_motor":
        return DCMotor(kv_rpm_per_V=t.number("kv_rpm_per_V", required=True, positive=True),
                       resistance_ohm=t.number("resistance_ohm", required=True, lo=0.0),
                       no_load_current_A=t.number("no_load_current_A", required=True, lo=0.0),
                       no_load_current_per_krpm_A=t.number("no_load_current_per_krpm_A", 0.0,
                                                           lo=0.0),
                       controller_efficiency=_efficiency(t, "controller_efficiency"))
    file = t.text("file", required=True)
    path = Path(file) if Path(file).is_absolute() else folder / file
    if kind == "motor_map":
        axes, values = read_map(path, MOTOR_MAP_COLUMNS)
        bad = np.flatnonzero(~((values > 0) & (values <= 1)))
        if bad.size:
            raise UserError(f"{path}, line {_line(path, bad[0])}, column efficiency: "
                            f"{values.ravel()[bad[0]]:g} is not an efficiency in (0, 1]",
                            file=path, row=_line(path, bad[0]), column="efficiency")
        return MotorMap(rpm=tuple(axes[0]), torque_Nm=tuple(axes[1]),
                        efficiency=tuple(values.ravel()),
                        controller_efficiency=_efficiency(t, "controller_efficiency"))
    axes, values = read_map(path, TURBOSHAFT_MAP_COLUMNS)
    bad = np.flatnonzero(values.ravel() < 0)
    if bad.size:
        raise UserError(f"{path}, line {_line(path, bad[0])}, column fuel_flow_kgps: "
                        f"{values.ravel()[bad[0]]:g} is negative",
                        file=path, row=_line(path, bad[0]), column="fuel_flow_kgps")
    return TurboshaftMap(rpm=tuple(axes[0]), power_kW=tuple(axes[1]),
                         altitude_m=tuple(axes[2]), fuel_flow_kgps=tuple(values.ravel()))


def _data_lines(path: Path) -> list[int]:
    """File line numbers (1-based) of the data rows (after the header, comments skipped)."""
    lines = []
    header_seen = False
    with open(path, encoding="utf-8-sig", newline="") as fh:
        for k, text in enumerate(fh, start=1):
            if not text.strip() or text.lstrip().startswith("#"):
                continue
            if header_seen:
                lines.append(k)
            header_seen = True
    return lines


def _line(path: Path, row: int) -> int:
    lines = _data_lines(path)
    return lines[row] if row < len(lines) else row + 2


def read_map(path: Path, columns: tuple[str, ...]) -> tuple[list[np.ndarray], np.ndarray]:
    """``(axes, values)`` of a map CSV: the axis values of the first ``len(columns) - 1``
    columns and the last column on their full grid (shape of the axes); UserError naming the
    line and column of the first problem."""
    path = check_size(path, "powertrain map")
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            rows = list(csv.reader(line for line in fh
                                   if line.strip() and not line.lstrip().startswith("#")))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise UserError(f"{path}: cannot read as CSV ({exc})") from None
    if not rows:
        raise UserError(f"{path}: empty; expected columns {', '.join(columns)}")
    header = [c.strip() for c in rows[0]]
    missing = [c for c in columns if c not in header]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)} (found "
                        f"{', '.join(header) or 'none'}); a map needs {', '.join(columns)}")
    unknown = [c for c in header if c not in columns]
    if unknown:
        raise UserError(f"{path}: unknown column(s) {', '.join(unknown)}; allowed: "
                        f"{', '.join(columns)}")
    lines = _data_lines(path)
    body = rows[1:]
    if len(body) < 2:
        raise UserError(f"{path}: a map needs at least 2 data rows, got {len(body)}")
    col = {c: header.index(c) for c in columns}
    data = np.empty((len(body), len(columns)))
    for r, row in enumerate(body):
        line = lines[r] if r < len(lines) else r + 2
        if len(row) != len(header):
            raise UserError(f"{path}, line {line}: {len(row)} fields, the header has "
                            f"{len(header)}", file=path, row=line)
        for j, c in enumerate(columns):
            text = row[col[c]].strip()
            try:
                v = float(text)
            except ValueError:
                raise UserError(f"{path}, line {line}, column {c}: {text!r} is not a "
                                "number", file=path, row=line, column=c) from None
            if not math.isfinite(v):
                raise UserError(f"{path}, line {line}, column {c}: {text!r} is not finite",
                                file=path, row=line, column=c)
            data[r, j] = v
    axes = [np.unique(data[:, j]) for j in range(len(columns) - 1)]
    shape = tuple(a.size for a in axes)
    for j, a in enumerate(axes):
        if a.size < 2:
            raise UserError(f"{path}, column {columns[j]}: a map axis needs at least 2 values, "
                            f"got {a.size}", file=path, column=columns[j])
    if np.prod(shape) != len(body):
        raise UserError(f"{path}: {len(body)} rows, but the axes' values make a grid of "
                        f"{' x '.join(map(str, shape))} = {int(np.prod(shape))}; give every "
                        "combination once")
    # expected rows of a sorted full grid (first column slowest); the first differing row is
    # where the order (monotone axes) is broken
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))
    diff = np.flatnonzero(np.any(grid != data[:, :-1], axis=1))
    if diff.size:
        r = int(diff[0])
        j = int(np.flatnonzero(grid[r] != data[r, :-1])[0])
        raise UserError(f"{path}, line {lines[r]}, column {columns[j]}: rows must form a full "
                        "grid sorted by the axes (first column slowest, each axis strictly "
                        f"increasing); expected {grid[r, j]:g}, got {data[r, j]:g}",
                        file=path, row=lines[r], column=columns[j])
    return axes, data[:, -1].reshape(shape)
