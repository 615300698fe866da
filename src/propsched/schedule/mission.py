"""Flight missions: the mission CSV format (``missions/README.md``), the phase -> rpm-level
mapping of the fixed-level baselines, named level values (``--levels``) and resampling.

A mission is a sequence of quasi-steady steps, each with an ISA altitude, a true airspeed and the
thrust required from ONE engine (the paper's Figs. 13-15; the aircraft has two). Steps last
``duration_s`` each; when the column is absent all steps are equal (the paper's Eq. 24) and a
nominal :data:`DEFAULT_STEP_S` is used only to express energies in kWh — the economy of Eqs.
22-24 does not depend on it.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import numpy as np

from propsched.atmosphere import H_MAX, H_MIN
from propsched.errors import InputWarning, UserError
from propsched.io import (
    check_size,
    check_unique_columns,
    csv_comment_fields,
    csv_data_line_numbers,
    csv_field_count_error,
    found_columns_text,
)
from propsched.io.validate import check_labels, excerpt, unknown_names

REQUIRED_COLUMNS = ("step", "phase", "altitude_m", "velocity_mps", "thrust_N")
OPTIONAL_COLUMNS = ("duration_s", "rpm_level", "rpm")
#: Column names of format version 1 files and their new names (rejected with the new name).
RENAMED_COLUMNS = {"pitch_deg": "beta75_deg (blade angle at 75 % radius)"}


def reject_renamed(columns, where: str) -> None:
    """One-line error for a column that format version 2 renamed."""
    old = [c for c in columns if c in RENAMED_COLUMNS]
    if old:
        raise UserError(f"{where}: column {old[0]} was renamed to {RENAMED_COLUMNS[old[0]]} "
                        "(format version 2); rename the column", file=where, column=old[0])


#: Step length assumed when the mission has no duration_s column [s].
DEFAULT_STEP_S = 60.0

#: The three rpm levels of the conventional baseline ("three" mode), in level order. Any other
#: level name may be given in the ``rpm_level`` column (or ``--levels``); it sorts after these.
LEVELS = ("climb", "cruise", "descent")
#: A level name: lower-case letters, digits, ``_`` and ``-``, starting with a letter.
_LEVEL_CHARS = set("abcdefghijklmnopqrstuvwxyz0123456789_-")
#: Default phase -> level mapping: the phase name is matched by these keywords (first match).
#: Takeoff shares the climb level (takeoff/climb power setting), cruise has its own, and every
#: low-power phase (descent, approach, hold, landing) shares the descent level.
PHASE_KEYWORDS = (
    ("takeoff", "climb"), ("climb", "climb"), ("go_around", "climb"), ("go-around", "climb"),
    ("cruise", "cruise"),
    ("descent", "descent"), ("approach", "descent"), ("hold", "descent"),
    ("landing", "descent"), ("loiter", "descent"),
)


@dataclass(frozen=True)
class Mission:
    """A mission: per-step arrays (SI) in step order."""

    name: str
    step: np.ndarray  # int, 1..N, consecutive
    phase: np.ndarray  # str
    altitude_m: np.ndarray
    velocity_mps: np.ndarray
    thrust_N: np.ndarray
    duration_s: np.ndarray
    has_duration: bool
    rpm_level: np.ndarray  # str: the rpm level of every step (fixed-level baselines)
    source: str = ""
    rpm: np.ndarray | None = None  # (N,) given rpm schedule (the CSV's rpm column), if any
    #: the CSV's own rpm_level entries ('' where the phase mapping chose the level)
    rpm_level_given: np.ndarray | None = None
    #: ``# reference: NAME`` header line of the file (``paper`` marks the paper's mission:
    #: only then does the schedule report print the paper's published figures beside its own)
    reference: str | None = None

    @property
    def n_steps(self) -> int:
        return int(self.step.size)

    def level_index(self) -> tuple[np.ndarray, list[str]]:
        """``(index per step into the used levels, used level names)``: the levels of
        :data:`LEVELS` first, in that order, then any other level in order of first use."""
        first_use = list(dict.fromkeys(self.rpm_level.tolist()))
        used = [lev for lev in LEVELS if lev in first_use] + [
            lev for lev in first_use if lev not in LEVELS]
        lookup = {lev: k for k, lev in enumerate(used)}
        return np.array([lookup[v] for v in self.rpm_level], dtype=int), used

    def with_levels(self, rpm_level) -> Mission:
        """The same mission with another step -> level assignment."""
        return replace(self, rpm_level=np.asarray(rpm_level, dtype=str))

    def flight_of(self, steps) -> FlightSteps:
        """The flight conditions of the steps ``steps`` (indices)."""
        return FlightSteps(self.altitude_m[steps], self.velocity_mps[steps],
                           self.thrust_N[steps])


@dataclass(frozen=True)
class FlightSteps:
    """The flight conditions (SI) of some steps of a mission: what an exact-BEM trim of
    those steps reads (:meth:`Mission.flight_of`)."""

    altitude_m: np.ndarray
    velocity_mps: np.ndarray
    thrust_N: np.ndarray


# plausibility limits of a propeller mission step (beyond them the file is surely wrong)
MAX_VELOCITY_MPS = 300.0  # ~Mach 0.9 at sea level
MAX_THRUST_N = 1.0e6
MAX_DURATION_S = 1.0e6
MAX_RPM = 1.0e5


def valid_level_name(name: str) -> bool:
    """Whether ``name`` can name an rpm level (``rpm_level`` column, ``--levels``)."""
    return bool(name) and name[0].isalpha() and set(name) <= _LEVEL_CHARS


def level_for_phase(phase: str) -> str | None:
    """Default rpm level of a phase name (None if no keyword matches)."""
    p = phase.strip().lower()
    for key, level in PHASE_KEYWORDS:
        if key in p:
            return level
    return None


def _column(frame, col: str, path: str, lines, *, positive: bool = False, lo=None, hi=None):
    """Numbers of column ``col``; ``lines`` is the file line of each row (for the errors)."""
    import pandas as pd

    values = pd.to_numeric(frame[col], errors="coerce").to_numpy(dtype=float)
    raw = frame[col].to_numpy()
    empty = (frame[col].isna() | (frame[col].astype(str).str.strip() == "")).to_numpy()
    for k, v in enumerate(values):
        row = lines[k]
        if empty[k]:
            raise UserError(f"{path}, line {row}, column {col}: empty; give a number",
                            file=path, row=row, column=col)
        if not math.isfinite(v):
            raise UserError(f"{path}, line {row}, column {col}: {excerpt(raw[k])} is not a finite "
                            "number; fix the value", file=path, row=row, column=col)
        if positive and v <= 0:
            raise UserError(f"{path}, line {row}, column {col}: must be positive, got {v:g}",
                            file=path, row=row, column=col)
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            low = "" if lo is None else f"{lo:g}"
            raise UserError(f"{path}, line {row}, column {col}: {v:g} outside the allowed range "
                            f"{low}..{hi:g}; fix the value", file=path, row=row, column=col)
    return values


#: most column names quoted in a warning
MAX_SHOWN = 6


def load_mission(path) -> Mission:
    """Read and validate a mission CSV (format: ``missions/README.md``).

    Raises :class:`UserError` naming the file, row and column of the first problem.
    """
    import pandas as pd

    path = check_size(path, "mission")
    try:
        # a BOM (Excel) tolerated; no text read as NaN: an empty cell is '' and 'nan' is text
        frame = pd.read_csv(path, comment="#", dtype=str, skipinitialspace=True,
                            encoding="utf-8-sig", keep_default_na=False)
    except UnicodeDecodeError:
        raise UserError(f"{path}: not UTF-8 text; save the mission CSV as UTF-8 (CSV UTF-8 in "
                        "a spreadsheet)", file=path) from None
    except pd.errors.EmptyDataError:
        raise UserError(f"{path}: empty file; a mission CSV needs a header line "
                        f"{','.join(REQUIRED_COLUMNS)} and one line per step",
                        file=path) from None
    except pd.errors.ParserError as exc:
        raise (csv_field_count_error(path, exc)
               or UserError(f"{path}: cannot read as CSV ({excerpt(exc, 80)}); expected "
                            f"columns {', '.join(REQUIRED_COLUMNS)}", file=path)) from None
    except (ValueError, OSError) as exc:
        raise UserError(f"{path}: cannot read as CSV ({excerpt(exc, 80)}); expected columns "
                        f"{', '.join(REQUIRED_COLUMNS)}") from None
    ragged = csv_field_count_error(path, frame)
    if ragged is not None:
        raise ragged
    frame.columns = [str(c).strip() for c in frame.columns]
    check_unique_columns(path)
    missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)}; "
                        f"{found_columns_text(frame.columns)}; a mission CSV needs "
                        f"{', '.join(REQUIRED_COLUMNS)} (optional: {', '.join(OPTIONAL_COLUMNS)})"
                        ", comma separated")
    reject_renamed(frame.columns, str(path))
    # a misspelt column (Thrust_N, duration) is refused; any other is ignored with a warning
    unknown = unknown_names(list(frame.columns), REQUIRED_COLUMNS + OPTIONAL_COLUMNS, str(path),
                            "column", "mission")
    if unknown:
        warnings.warn(f"{path}: column(s) {', '.join(excerpt(c) for c in unknown[:MAX_SHOWN])}"
                      f"{' and more' if len(unknown) > MAX_SHOWN else ''} ignored (a mission "
                      f"CSV reads {', '.join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)})",
                      InputWarning, stacklevel=2)
        frame = frame.drop(columns=unknown)
    if len(frame) == 0:
        raise UserError(f"{path}: the mission has no steps")
    where = str(path)
    lines = csv_data_line_numbers(path)
    if len(lines) != len(frame):  # quoted line breaks: fall back to counting rows
        lines = list(range(2, len(frame) + 2))
    steps = _column(frame, "step", where, lines)
    for k, s in enumerate(steps):
        if s != k + 1:
            raise UserError(f"{where}, line {lines[k]}, column step: expected step {k + 1}, got "
                            f"{s:g}; steps must be numbered 1, 2, 3, ... in order",
                            file=where, row=lines[k], column="step")
    altitude = _column(frame, "altitude_m", where, lines, lo=H_MIN, hi=H_MAX)
    velocity = _column(frame, "velocity_mps", where, lines, positive=True, hi=MAX_VELOCITY_MPS)
    thrust = _column(frame, "thrust_N", where, lines, positive=True, hi=MAX_THRUST_N)
    phase = frame["phase"].fillna("").astype(str).str.strip().to_numpy()
    check_labels(phase, where, lines, "phase")
    for k, ph in enumerate(phase):
        if not ph:
            raise UserError(f"{where}, line {lines[k]}, column phase: empty; name the flight phase "
                            "(e.g. takeoff, climb, cruise, descent, hold)",
                            file=where, row=lines[k], column="phase")
    has_duration = "duration_s" in frame.columns
    if has_duration:
        duration = _column(frame, "duration_s", where, lines, positive=True, hi=MAX_DURATION_S)
    else:
        duration = np.full(len(frame), DEFAULT_STEP_S)
    levels = []
    given = frame["rpm_level"].fillna("").astype(str).str.strip().str.lower().to_numpy() \
        if "rpm_level" in frame.columns else None
    for k, ph in enumerate(phase):
        if given is not None and given[k]:
            lev = given[k]
            if not valid_level_name(lev):
                raise UserError(f"{where}, line {lines[k]}, column rpm_level: "
                                f"{excerpt(given[k])} is not a level name (letters, digits, "
                                f"_ or -, starting with a letter), e.g. {', '.join(LEVELS)} "
                                "or takeoff", file=where, row=lines[k], column="rpm_level")
        else:
            lev = level_for_phase(ph)
            if lev is None:
                raise UserError(f"{where}, line {lines[k]}, column phase: no rpm level known for "
                                f"phase {excerpt(ph)}; add an rpm_level column "
                                f"({'|'.join(LEVELS)}) or use a phase name containing one of "
                                f"{', '.join(sorted({kw for kw, _ in PHASE_KEYWORDS}))}",
                                file=where, row=lines[k], column="phase")
        levels.append(lev)
    rpm = (_column(frame, "rpm", where, lines, positive=True, hi=MAX_RPM) if "rpm" in frame.columns
           else None)
    return Mission(name=path.stem, step=steps.astype(int), phase=phase, altitude_m=altitude,
                   velocity_mps=velocity, thrust_N=thrust, duration_s=duration,
                   has_duration=has_duration, rpm_level=np.array(levels), source=str(path),
                   rpm=rpm, rpm_level_given=None if given is None else np.asarray(given, str),
                   reference=csv_comment_fields(path).get("reference"))


def mission_from_arrays(altitude_m, velocity_mps, thrust_N, *, phase=None, duration_s=None,
                        rpm_level=None, rpm=None, name: str = "mission") -> Mission:
    """Build a :class:`Mission` from arrays (tests, scripts); phases default to 'cruise'."""
    h = np.atleast_1d(np.asarray(altitude_m, dtype=float))
    n = h.size
    v = np.broadcast_to(np.asarray(velocity_mps, dtype=float), (n,)).copy()
    t = np.broadcast_to(np.asarray(thrust_N, dtype=float), (n,)).copy()
    ph = np.array(["cruise"] * n if phase is None else list(np.broadcast_to(phase, (n,))))
    has_d = duration_s is not None
    d = (np.broadcast_to(np.asarray(duration_s, dtype=float), (n,)).copy() if has_d
         else np.full(n, DEFAULT_STEP_S))
    if rpm_level is None:
        lev = [level_for_phase(p) or "cruise" for p in ph]
    else:
        lev = list(np.broadcast_to(rpm_level, (n,)))
    rpm = None if rpm is None else np.broadcast_to(np.asarray(rpm, dtype=float), (n,)).copy()
    return Mission(name=name, step=np.arange(1, n + 1), phase=ph, altitude_m=h, velocity_mps=v,
                   thrust_N=t, duration_s=d, has_duration=has_d, rpm_level=np.array(lev),
                   rpm=rpm, rpm_level_given=None if rpm_level is None else np.array(lev))


def resample(mission: Mission, n_steps: int) -> Mission:
    """The mission resampled to ``n_steps`` equal steps over the same flight time (e.g. a
    103-step mission as 1-Hz flight data): altitude, speed and thrust interpolated linearly in
    time between the original step midpoints, phase, level and given rpm of the original step
    that holds the new step's midpoint. Energies of a resampled mission approach the
    original's as the profile varies slowly across its steps."""
    if n_steps < 1:
        raise UserError(f"resample: number of steps must be positive, got {n_steps}")
    end = np.cumsum(mission.duration_s)
    total = float(end[-1])
    mid_old = end - 0.5 * mission.duration_s
    t_new = (np.arange(n_steps) + 0.5) * (total / n_steps)
    owner = np.minimum(np.searchsorted(end, t_new, side="right"), mission.n_steps - 1)

    def interp(y):
        return np.interp(t_new, mid_old, y)

    given = mission.rpm_level_given
    return Mission(name=f"{mission.name}_{n_steps}", step=np.arange(1, n_steps + 1),
                   phase=mission.phase[owner], altitude_m=interp(mission.altitude_m),
                   velocity_mps=interp(mission.velocity_mps), thrust_N=interp(mission.thrust_N),
                   duration_s=np.full(n_steps, total / n_steps), has_duration=True,
                   rpm_level=mission.rpm_level[owner],
                   rpm=None if mission.rpm is None else mission.rpm[owner],
                   rpm_level_given=None if given is None else given[owner])


def mission_frame(mission: Mission):
    """The mission as a mission-CSV DataFrame (``missions/README.md``)."""
    import pandas as pd

    cols = {"step": mission.step, "phase": mission.phase,
            "altitude_m": np.round(mission.altitude_m, 3),
            "velocity_mps": np.round(mission.velocity_mps, 4),
            "thrust_N": np.round(mission.thrust_N, 3)}
    if mission.has_duration:
        cols["duration_s"] = np.round(mission.duration_s, 6)
    if mission.rpm_level_given is not None:
        cols["rpm_level"] = mission.rpm_level_given
    if mission.rpm is not None:
        cols["rpm"] = np.round(mission.rpm, 3)
    return pd.DataFrame(cols)

