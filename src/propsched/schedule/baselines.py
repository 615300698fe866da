"""Baselines the multi-rpm schedule is compared with (issue 12).

A baseline is a conventional way of flying the mission:

* ``optimal``: energy-optimal fixed rpm levels, one per level name (the paper's 3-speed
  schedule; an NLP, :class:`propsched.schedule.problem.ModeProblem` mode ``"three"``);
* ``levels``: fixed levels of given value, absolute rpm or a percentage of a stated reference
  rpm, any number of named levels (:func:`parse_levels`), each step mapped to a level from its
  phase (:func:`levels_of_steps`, overridden by the mission's ``rpm_level`` column);
* ``given``: a per-step rpm schedule (the mission's ``rpm`` column, or the ``rpm`` column of a
  previous schedule CSV: :func:`load_rpm_schedule`);
* ``conventional=FILE.toml``: the fixed levels of the requirements' ``[conventional]`` table
  (the way the aircraft's operators set the propeller speed: percentages of a reference rpm,
  scaled to the flown propeller's diameter at equal tip speed where the table gives the
  reference diameter; :func:`conventional_levels`), flown as a ``levels`` baseline.

The ``optimal`` baseline also chooses which steps share a level
(:mod:`propsched.schedule.assignment`); ``levels`` and ``rpm_level`` keep the user's mapping.

The last two fix the rpm of every step, so nothing is optimised: each step's pitch is trimmed
to the required thrust by the exact numpy BEM (:func:`evaluate_fixed`). A step whose rpm cannot
make the thrust within the blade-angle limits is reported with its largest reachable thrust and
the other steps are still evaluated; an rpm inside a no-go band is reported, never moved; an
rpm above a step's helical tip-Mach limit is refused unless ``past_tip_mach`` is set, and then
flagged.
"""

from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass, field

import numpy as np

from propsched.atmosphere import isa
from propsched.bem import OK, Operating, tip_mach_rpm, trim_pitch
from propsched.errors import UserError
from propsched.io import check_size, check_unique_columns, csv_data_line_numbers
from propsched.io.validate import excerpt, given_step_order
from propsched.schedule import export
from propsched.schedule.branch import Band, band_index
from propsched.schedule.diagnostics import step_groups
from propsched.schedule.limits import Limits
from propsched.schedule.mission import (
    PHASE_KEYWORDS,
    Mission,
    reject_renamed,
    valid_level_name,
)
from propsched.schedule.reach import fixed_rpm_reach

KINDS = ("optimal", "levels", "given")
#: A ``--baseline`` kind that builds a ``levels`` baseline from a requirements file.
CONVENTIONAL = "conventional"
#: Reserved key of a level list: the rpm its percentages refer to.
REFERENCE_KEY = "reference"
#: A level within this of a step's tip-Mach rpm counts as on the limit, not past it [rpm]: a
#: level written as a rounded rpm (2405 for a cap of 2404.99) must not be refused.
TIP_MACH_TOL_RPM = 0.5
_NUMBER = re.compile(r"^[0-9]*\.?[0-9]+(e[-+]?[0-9]+)?$", re.IGNORECASE)


@dataclass(frozen=True)
class LevelSet:
    """Named rpm levels (rpm), as given by ``text`` (``takeoff=2725,climb=100%,hold=descent``)."""

    rpm: dict[str, float]
    text: str
    reference_rpm: float | None = None


def parse_levels(text: str, reference_rpm: float | None = None) -> LevelSet:
    """Levels from ``name=value`` items separated by commas. A value is an rpm (``2725``), a
    percentage of the reference rpm (``82%``; the reference is ``reference_rpm`` or an item
    ``reference=RPM``) or the name of another level (``hold=descent``: the same rpm)."""
    if reference_rpm is not None and not (isinstance(reference_rpm, numbers.Real)
                                          and math.isfinite(reference_rpm) and reference_rpm > 0):
        raise UserError(f"reference_rpm must be a positive rpm, got {reference_rpm!r}",
                        parameters=("reference_rpm",), value=reference_rpm)
    items = [t.strip() for t in text.split(",") if t.strip()]
    raw: dict[str, str] = {}
    for item in items:
        name, eq, value = item.partition("=")
        name, value = name.strip().lower(), value.strip().lower()
        if not eq or not value:
            raise UserError(f"levels: {item!r} is not NAME=VALUE (e.g. climb=2405, "
                            "cruise=82%, hold=descent)", parameters=("levels",))
        if name != REFERENCE_KEY and not valid_level_name(name):
            raise UserError(f"levels: {name!r} is not a level name (letters, digits, _ or -, "
                            "starting with a letter)", parameters=("levels",))
        if name in raw:
            raise UserError(f"levels: level {name!r} given twice", parameters=("levels",))
        raw[name] = value
    if REFERENCE_KEY in raw:
        if not _NUMBER.match(raw[REFERENCE_KEY]):
            raise UserError(f"levels: reference={raw[REFERENCE_KEY]} must be an rpm",
                            parameters=("levels",))
        reference_rpm = float(raw.pop(REFERENCE_KEY))
    if not raw:
        raise UserError("levels: no level given (e.g. climb=2405,cruise=82%,descent=82%)",
                        parameters=("levels",))
    rpm: dict[str, float] = {}
    for name, value in raw.items():
        if value.endswith("%") and _NUMBER.match(value[:-1]):
            if reference_rpm is None:
                raise UserError(f"levels: {name}={value} is a percentage but no reference rpm "
                                "is stated; add reference=RPM to the list or reference_rpm",
                                parameters=("levels", "reference_rpm"))
            rpm[name] = float(value[:-1]) / 100.0 * reference_rpm
        elif _NUMBER.match(value):
            rpm[name] = float(value)
    for name, value in raw.items():  # aliases, after every value is known
        if name not in rpm:
            if value not in rpm:
                raise UserError(f"levels: {name}={value}: {value!r} is neither an rpm, a "
                                "percentage nor a level with a value in the list",
                                parameters=("levels",))
            rpm[name] = rpm[value]
    bad = [n for n, r in rpm.items() if not (math.isfinite(r) and r > 0)]
    if bad:
        raise UserError(f"levels: level {bad[0]} must have a positive rpm",
                        parameters=("levels",))
    return LevelSet(rpm=rpm, text=text, reference_rpm=reference_rpm)


def levels_of_steps(mission: Mission, names) -> np.ndarray:
    """The level of every step among ``names``: the mission's own ``rpm_level`` entry where
    it has one, else the first keyword of :data:`~propsched.schedule.mission.PHASE_KEYWORDS`
    in the phase name that is itself a level (``takeoff``, ``hold``) or maps to one (the
    default mapping: takeoff -> climb, hold -> descent)."""
    names = set(names)
    given = mission.rpm_level_given
    out = []
    for i, ph in enumerate(mission.phase):
        lev = given[i] if given is not None and given[i] else None
        if lev is None:
            p = ph.strip().lower()
            for key, default in PHASE_KEYWORDS:
                if key in p:
                    lev = key if key in names else default
                    break
            lev = lev if lev in names else mission.rpm_level[i]
        if lev not in names:
            raise UserError(f"step {mission.step[i]} (phase {ph!r}) uses rpm level {lev!r}, "
                            f"which levels does not set ({', '.join(sorted(names))}); add "
                            f"{lev}=RPM", parameters=("levels",))
        out.append(lev)
    return np.array(out)


def load_rpm_schedule(path, mission: Mission) -> np.ndarray:
    """The ``rpm`` column of a CSV with one row per mission step (a mission CSV with an rpm
    column, or a schedule CSV written by ``schedule``)."""
    import pandas as pd

    path = check_size(path, "rpm schedule")
    try:
        frame = pd.read_csv(path, comment="#", skipinitialspace=True, encoding="utf-8-sig")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError,
            ValueError) as exc:
        raise UserError(f"{path}: cannot read as CSV ({exc})") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    reject_renamed(frame.columns, str(path))
    if "rpm" not in frame.columns:
        raise UserError(f"{path}: no rpm column; a given rpm schedule needs columns step, rpm")
    check_unique_columns(path, "keep the one to fly")
    if len(frame) != mission.n_steps:
        raise UserError(f"{path}: {len(frame)} rows, the mission has {mission.n_steps} steps; "
                        "give one rpm per step")
    lines = csv_data_line_numbers(path)
    lines = lines if len(lines) == len(frame) else list(range(2, len(frame) + 2))
    rpm = pd.to_numeric(frame["rpm"], errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(rpm) | (rpm <= 0))
    if bad.size:
        k = int(bad[0])
        what = "empty" if pd.isna(frame["rpm"].iloc[k]) else excerpt(frame["rpm"].iloc[k])
        raise UserError(f"{path}, line {lines[k]}, column rpm: {what} is not a positive rpm; "
                        "fix the value", file=path, row=lines[k], column="rpm")
    return rpm[given_step_order(frame, mission.step, path, lines)]


@dataclass(frozen=True)
class Baseline:
    """One baseline of a run; ``name`` names its CSV (``schedule_<name>.csv``)."""

    name: str
    kind: str
    levels: LevelSet | None = None
    rpm: np.ndarray | None = None  # given per-step rpm
    source: str = ""  # where a given schedule came from
    past_tip_mach: bool = False
    #: the levels' rpm are those of a propeller of this diameter [m]: flown at equal tip
    #: speed by another (``conventional``); None: the rpm as given
    reference_diameter_m: float | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"baseline kind must be one of {KINDS}, got {self.kind!r}")

    def describe(self) -> str:
        if self.kind == "optimal":
            return "energy-optimal fixed levels"
        if self.kind == "levels":
            return f"fixed levels {self.levels.text}" + (
                f" ({self.source})" if self.source else "")
        return f"given rpm schedule ({self.source})"


#: The modes a schedule run solves: free rpm per step, the 3-speed mode (the ``optimal``
#: baseline), or both.
MODES = ("multi", "three", "both")


def schedule_modes(mode: str | None, specs=(), levels: str | None = None
                   ) -> tuple[str, list[str]]:
    """The one rule of what a run solves and compares, for the API and the CLI alike:
    ``(mode, baseline specs)``. ``mode`` None: "both" when no baseline spec is given or one
    is ``optimal`` (the 3-speed mode), else "multi" (the baselines given are the comparison);
    a given "multi" becomes "both" with an ``optimal`` baseline. A ``levels`` SPEC adds the
    ``levels`` baseline unless a spec names it already. ``specs``: ``--baseline`` specs (one
    string or a sequence)."""
    specs = [specs] if isinstance(specs, str) else list(specs)
    if mode is not None and mode not in MODES:
        raise UserError(f"mode must be multi, three or both, got {mode!r}",
                        parameters=("mode",), value=mode)
    optimal = "optimal" in (s.partition("=")[0].strip() for s in specs)
    if mode is None:
        mode = "both" if not specs or optimal else "multi"
    elif mode == "multi" and optimal:
        mode = "both"
    if levels and "levels" not in (s.strip() for s in specs):
        specs.append("levels")
    return mode, specs


def build_baselines(specs, mission: Mission, *, levels: str | None = None,
                    reference_rpm: float | None = None,
                    past_tip_mach: bool = False) -> list[Baseline]:
    """The :class:`Baseline` list of the ``--baseline`` specs (``optimal``,
    ``levels[=SPEC]``, ``given[=FILE.csv]``; ``levels`` is ``--levels``) for one mission;
    names ``levels``, ``levels2``, ..., ``given``, ``given2``, ... (file
    ``schedule_<name>.csv``); ``optimal`` is the three mode (``schedule_three.csv``)."""
    out, count = [], {}
    for spec in specs:
        kind, _, value = (t.strip() for t in spec.partition("="))
        if kind == CONVENTIONAL:
            if count.get(kind):
                raise UserError(f"baselines {spec}: give conventional once",
                                parameters=("baselines",))
            count[kind] = 1
            out.append(conventional_levels(value, past_tip_mach))
            continue
        if kind not in KINDS:
            raise UserError(f"baselines {spec}: unknown kind {kind!r}; use optimal, "
                            "levels[=SPEC], given[=FILE.csv] or conventional=FILE.toml",
                            parameters=("baselines",))
        count[kind] = count.get(kind, 0) + 1
        name = kind if count[kind] == 1 else f"{kind}{count[kind]}"
        if kind == "optimal":
            if value:
                raise UserError(f"baselines {spec}: optimal takes no value",
                                parameters=("baselines",))
            if count[kind] == 1:
                out.append(Baseline("three", "optimal"))
        elif kind == "levels":
            text = value or levels
            if not text:
                raise UserError("baselines 'levels' needs levels SPEC (or 'levels=SPEC')",
                                parameters=("levels", "baselines"))
            out.append(Baseline(name, "levels", levels=parse_levels(text, reference_rpm),
                                past_tip_mach=past_tip_mach))
        else:
            rpm = load_rpm_schedule(value, mission) if value else None
            out.append(Baseline(name, "given", rpm=rpm,
                                source=value or "the mission's rpm column",
                                past_tip_mach=past_tip_mach))
    return out


def conventional_levels(path: str, past_tip_mach: bool = False) -> Baseline:
    """The ``conventional`` baseline of the requirements TOML ``path``: its
    ``[conventional]`` levels (:class:`propsched.design.requirements.ConventionalLevels`)."""
    from propsched.design.requirements import load_requirements

    if not path:
        raise UserError("baselines conventional needs the requirements file: "
                        "conventional=aircraft/atr72_class.toml", parameters=("baselines",))
    req = load_requirements(path)
    conv = req.conventional
    if conv is None:
        raise UserError(f"{path}: no [conventional] table (levels, reference_rpm); add one or "
                        "use baselines levels=SPEC", parameters=("baselines",))
    try:
        levels = parse_levels(conv.levels, conv.reference_rpm)
    except UserError as exc:
        raise UserError(f"{path}, key conventional.levels: {exc}") from None
    return Baseline(CONVENTIONAL, "levels", levels=levels, source=str(path),
                    past_tip_mach=past_tip_mach, reference_diameter_m=conv.reference_diameter_m)


def at_tip_speed(baseline: Baseline, diameter_m: float) -> tuple[Baseline, str | None]:
    """``baseline`` with its levels scaled from its reference diameter to ``diameter_m`` at
    equal tip speed (rpm * D_ref / D), and the note saying so (None: nothing to scale)."""
    d_ref = baseline.reference_diameter_m
    if baseline.levels is None or d_ref is None:
        return baseline, None
    f = d_ref / diameter_m
    lv = baseline.levels
    scaled = LevelSet(rpm={k: v * f for k, v in lv.rpm.items()}, text=lv.text,
                      reference_rpm=None if lv.reference_rpm is None else lv.reference_rpm * f)
    note = (f"levels at the reference's tip speed: {lv.text} of {lv.reference_rpm:.0f} rpm at "
            f"{1000 * d_ref:.0f} mm -> x {f:.4f} for this {1000 * diameter_m:.0f} mm propeller "
            f"({scaled.reference_rpm:.1f} rpm = 100 %)")
    return Baseline(baseline.name, baseline.kind, levels=scaled, source=baseline.source,
                    past_tip_mach=baseline.past_tip_mach), note


@dataclass
class FixedOutcome:
    """A fixed-rpm baseline flown by the exact BEM (SI; rpm in rpm)."""

    baseline: Baseline
    table: export.StepTable
    level_of_step: np.ndarray | None  # (N,) level names (None for a given schedule)
    reachable: np.ndarray  # (N,) bool
    max_thrust: np.ndarray  # (N,) largest thrust reachable at the step's rpm [N] (nan: reached)
    binding: list[str]  # (N,) what caps the thrust at an unreachable step ("" elsewhere)
    tip_rpm: np.ndarray  # (N,) rpm of the tip-Mach limit
    notes: list[str] = field(default_factory=list)
    in_band: list[dict] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def name(self) -> str:
        return self.baseline.name

    @property
    def over_tip_mach(self) -> np.ndarray:
        """Indices of steps whose rpm exceeds the tip-Mach limit (allowed only when asked)."""
        return np.flatnonzero(self.table.rpm > self.tip_rpm + TIP_MACH_TOL_RPM)

    def unreachable(self, mission: Mission) -> list[dict]:
        """Steps whose thrust the rpm cannot make: required and largest reachable thrust."""
        return [{"step": int(mission.step[i]), "required_N": float(mission.thrust_N[i]),
                 "max_reachable_N": float(self.max_thrust[i]), "binding": self.binding[i]}
                for i in np.flatnonzero(~self.reachable)]

    def infeasible_report(self, mission: Mission) -> dict:
        """summary.json's ``infeasible_baselines`` entry of a baseline that cannot make the
        thrust of some steps at its rpm (as the 3-speed mode's: steps, levels, reason, fix)."""
        bad = np.flatnonzero(~self.reachable)
        levels = [] if self.level_of_step is None else sorted(set(self.level_of_step[bad]))
        reason = "; ".join(f"step {mission.step[i]}: required {mission.thrust_N[i]:.1f} N, "
                           f"max {self.max_thrust[i]:.1f} N at {self.table.rpm[i]:.0f} rpm "
                           f"({self.binding[i]})" for i in bad[:5])
        return {"feasible": False, "steps": [int(mission.step[i]) for i in bad],
                "variables": levels, "reason": f"thrust not reachable at its rpm: {reason}"
                + (f" and {bad.size - 5} more" if bad.size > 5 else ""),
                "fix": "raise the rpm of those steps (or the binding limit named), or give them "
                       "another level; the baseline's energy counts the other steps only"}

    def multi_feasible(self, bands: list[Band]) -> tuple[np.ndarray, np.ndarray]:
        """``(without bands, with bands)`` (N,) bool: steps whose (rpm, pitch) is a feasible
        multi-rpm step (thrust reached, every section inside its trusted alpha range, within
        the tip-Mach limit; with bands also outside every band), so the multi schedule
        should need no more power there."""
        ok = (self.reachable & self.table.alpha_trusted
              & (self.table.rpm <= self.tip_rpm + TIP_MACH_TOL_RPM))
        return ok, ok & (band_index(self.table.rpm, bands) < 0)


def step_rpm(baseline: Baseline, mission: Mission) -> tuple[np.ndarray, np.ndarray | None]:
    """``(rpm per step, level per step or None)`` of a fixed-rpm baseline."""
    if baseline.kind == "levels":
        lev = levels_of_steps(mission, baseline.levels.rpm)
        return np.array([baseline.levels.rpm[v] for v in lev]), lev
    if baseline.kind == "given":
        rpm = baseline.rpm if baseline.rpm is not None else mission.rpm
        if rpm is None:
            raise UserError(f"{mission.source or mission.name}: baselines given needs an rpm "
                            "column in the mission CSV (or given=SCHEDULE.csv)",
                            parameters=("baselines",))
        return np.asarray(rpm, dtype=float), None
    raise ValueError("the optimal baseline has no fixed rpm")


def _groups(steps: np.ndarray) -> str:
    return step_groups(np.ones(steps.size, dtype=bool), steps)


def evaluate_fixed(baseline: Baseline, mission: Mission, prop, rotor, limits: Limits,
                   bands: list[Band]) -> FixedOutcome:
    """Fly ``baseline`` (kind ``levels`` or ``given``): exact-BEM pitch trim of every step
    at its rpm (the reference search of :func:`propsched.bem.trim_pitch` within the
    blade-angle limits, then secant steps to a relative thrust error of 1e-9, as the schedule
    tables). Raises :class:`UserError` if an rpm lies outside ``--rpm-min/--rpm-max`` or,
    unless ``baseline.past_tip_mach``, above a step's tip-Mach limit."""
    import time

    t0 = time.perf_counter()
    baseline, scaled = at_tip_speed(baseline, prop.diameter_m)
    rpm, lev = step_rpm(baseline, mission)
    if rpm.shape != (mission.n_steps,):
        raise UserError(f"baseline {baseline.name}: {rpm.size} rpm for {mission.n_steps} steps")

    def what(idx):
        """The levels (or the rpm range) of steps ``idx``, and the verb that agrees."""
        if lev is None:
            return f"rpm {rpm[idx].min():.0f}-{rpm[idx].max():.0f}", "lies"
        first = {}  # each level of idx at its first step, in step order
        for i in idx:
            first.setdefault(lev[i], i)
        names = ", ".join(f"{n} ({rpm[i]:.0f} rpm)" for n, i in first.items())
        return (f"level {names}", "lies") if len(first) == 1 else (f"levels {names}", "lie")

    outside = np.flatnonzero((rpm < limits.rpm_min - 1e-9) | (rpm > limits.rpm_max + 1e-9))
    if outside.size:
        names, verb = what(outside)
        raise UserError(f"baseline {baseline.name}: {names} at step(s) "
                        f"{_groups(mission.step[outside])} {verb} outside the rpm range "
                        f"{limits.rpm_min:g}..{limits.rpm_max:g}"
                        + (f" ({scaled})" if scaled else "") + "; change the level or "
                        "rpm_min/rpm_max", parameters=("rpm_min", "rpm_max"))
    atm = isa(mission.altitude_m)
    tip_rpm = tip_mach_rpm(prop.radius_m, mission.velocity_mps,
                           np.asarray(atm.speed_of_sound_mps, float), limits.tip_mach_max)
    over = np.flatnonzero(rpm > tip_rpm + TIP_MACH_TOL_RPM)
    notes = [] if scaled is None else [scaled]
    if over.size:
        names, verb = what(over)
        text = (f"{names} {'exceeds' if verb == 'lies' else 'exceed'} the tip-Mach limit "
                f"{limits.tip_mach_max:g} at step(s) "
                f"{_groups(mission.step[over])} (at most {tip_rpm[over].min():.0f} rpm there)")
        if not baseline.past_tip_mach:
            raise UserError(f"baseline {baseline.name}: {text}; lower it or allow it with "
                            "past_tip_mach (the baseline is then flagged)",
                            parameters=("past_tip_mach",))
        notes.append(f"PAST TIP MACH: {text}")
    offsets = limits.pitch_offset_bounds(prop.twist75_rad)
    op = Operating.flight(mission.velocity_mps, rpm, mission.altitude_m)
    tr = trim_pitch(rotor, op, mission.thrust_N, pitch_bounds=offsets, xtol=1e-7)
    reachable = tr.reachable[0] & (tr.result.status[0] == OK)
    table = export.fixed_table(rotor, mission, rpm, tr.pitch[0], prop.twist75_rad, reachable)
    in_band = []
    where = band_index(rpm, bands)
    for b, band in enumerate(bands):
        idx = np.flatnonzero(where == b)
        if idx.size:
            steps = _groups(mission.step[idx])
            in_band.append({"band": band.name, "steps": steps, "rpm": sorted(set(
                np.round(rpm[idx], 2).tolist()))})
            names, verb = what(idx)
            notes.append(f"{names} {verb} inside the no-go band {band.name} at step(s) "
                         f"{steps} (kept there: a fixed baseline is not moved)")
    bad = np.flatnonzero(~reachable)
    max_thrust = np.full(mission.n_steps, np.nan)  # filled where the thrust is out of reach
    binding = [""] * mission.n_steps
    if bad.size:  # the true maximum (valid state, trusted alpha) at the step's rpm
        max_thrust[bad], why = fixed_rpm_reach(rotor, mission, bad, rpm[bad], limits,
                                               prop.twist75_rad)
        for i, w in zip(bad, why, strict=True):
            binding[i] = w
        notes.append("thrust not reachable at its rpm within the blade-angle limits at step(s) "
                     + "; ".join(f"{mission.step[i]} (required {mission.thrust_N[i]:.1f} N, "
                                 f"max {max_thrust[i]:.1f} N: {binding[i]})" for i in bad[:5])
                     + (f" and {bad.size - 5} more" if bad.size > 5 else "")
                     + "; its energy covers the other steps only")
    untrusted = np.flatnonzero(reachable & ~table.alpha_trusted)
    if untrusted.size:
        notes.append(f"blade sections outside their polars' trusted alpha range at step(s) "
                     f"{_groups(mission.step[untrusted])}")
    return FixedOutcome(baseline=baseline, table=table, level_of_step=lev, reachable=reachable,
                        max_thrust=max_thrust, binding=binding, tip_rpm=tip_rpm, notes=notes,
                        in_band=in_band, wall_s=time.perf_counter() - t0)


def comparison(multi_relaxed, multi_final, base, dt, counted=None) -> dict:
    """Multi schedule vs one baseline (exact tables): energy saving of Eq. 22 (positive =
    multi saves) without and with the no-go bands, per-step power difference
    (P_multi - P_b) / P_b (Figs. 17/24) and the largest per-step saving. ``counted`` (N,)
    bool restricts the energies to the steps the baseline could fly (thrust reached)."""
    dt = np.asarray(dt, dtype=float)
    keep = np.ones(dt.size, dtype=bool) if counted is None else np.asarray(counted, bool)
    e_b = float(np.sum((base.power * dt)[keep]))

    def saving(t):
        return -export.economy_percent(float(np.sum((t.power * dt)[keep])), e_b)

    diff_free = export.per_step_difference_percent(multi_relaxed.power, base.power)
    diff_band = export.per_step_difference_percent(multi_final.power, base.power)
    band_kept = np.where(keep, diff_band, np.inf)
    return {
        "energy_saving_unconstrained_percent": saving(multi_relaxed),
        "energy_saving_constrained_percent": saving(multi_final),
        "max_step_saving_unconstrained_percent": float(-np.min(np.where(keep, diff_free,
                                                                        np.inf))),
        "max_step_saving_constrained_percent": float(-np.min(band_kept)),
        "step_of_max_saving": int(np.argmin(band_kept)) + 1,
        "steps_counted": int(keep.sum()),
        "per_step_difference_unconstrained_percent": diff_free,
        "per_step_difference_constrained_percent": diff_band,
    }
