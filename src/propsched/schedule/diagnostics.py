"""Why a saving is what it is: the power map of a mission and schedule diagnostics (issue 12).

* :func:`power_map`: exact-BEM shaft power of every step over an rpm grid, the pitch trimmed
  to the step's thrust (:func:`propsched.bem.trim_pitch` within the blade-angle limits); a
  grid point counts as feasible where the thrust is reached with BEM status ok, every section
  inside its polar's trusted alpha range and the rpm within the tip-Mach limit — the
  schedule's own constraints. The paper discusses the same picture through its Figs. 16/20:
  where the power curve of a step is flat, a fixed level costs little.
* :func:`flat_intervals`: per step, the rpm interval whose power lies within a fraction of
  the step's minimum (linear interpolation between grid points).
* :func:`limit_flags`: per step, whether a schedule's rpm sits on a limit (tip Mach, rpm
  range, a no-go band edge).
* :func:`crossings`: the consecutive steps between which two schedules' rpm cross.
* :func:`diagnose`: all of them for a ScheduleResult (``schedule_mission(diagnostics=True)``
  calls it; the ``schedule`` command calls it itself, beside the figures being drawn).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from propsched.atmosphere import isa
from propsched.bem import OK, Operating, Rotor, tip_mach_rpm, trim_pitch
from propsched.schedule.limits import Limits

#: rpm grid points of the power map, and the largest number of steps mapped (evenly chosen).
MAP_RPM_POINTS = 32
MAP_MAX_STEPS = 200
#: An rpm within this of a limit sits on it [rpm] (the polish's Brent tolerance is 0.25).
ON_LIMIT_RPM = 0.5


@dataclass
class PowerMap:
    """Exact power over (step, rpm) (SI; rpm in rpm)."""

    steps: np.ndarray  # (K,) 0-based indices of the mapped steps
    rpm: np.ndarray  # (G,) rpm grid
    power: np.ndarray  # (K, G) [W], nan where not reached or past the tip-Mach limit
    feasible: np.ndarray  # (K, G) inside every schedule constraint
    tip_rpm: np.ndarray  # (K,) tip-Mach rpm of each mapped step

    def step_minimum(self, extra_power=None) -> np.ndarray:
        """Least feasible power of each mapped step [W]: over the grid and, where given,
        ``extra_power`` (K,) (e.g. the multi schedule's exact optimum at that step)."""
        p = np.where(self.feasible, self.power, np.inf).min(axis=1)
        if extra_power is not None:
            p = np.minimum(p, np.asarray(extra_power, dtype=float))
        return p

    def penalty_percent(self, extra_power=None) -> np.ndarray:
        """(K, G) power over the step's minimum, percent (nan where not reached)."""
        pmin = self.step_minimum(extra_power)
        return 100.0 * (self.power / pmin[:, None] - 1.0)


def map_rpm_range(limits: Limits, schedules_rpm, tip_rpm) -> tuple[float, float]:
    """rpm range of the power map: 15 % below the lowest scheduled rpm to 5 % above the
    highest scheduled or tip-Mach rpm, within the rpm limits."""
    lo = 0.85 * min(float(np.min(r)) for r in schedules_rpm)
    hi = 1.05 * max(max(float(np.max(r)) for r in schedules_rpm), float(np.max(tip_rpm)))
    return max(limits.rpm_min, lo), min(limits.rpm_max, hi)


def power_map(mission, prop, rotor, limits: Limits, *, rpm_range=None,
              n_rpm: int = MAP_RPM_POINTS, max_steps: int = MAP_MAX_STEPS) -> PowerMap:
    """The power map of ``mission`` over ``rpm_range`` (default: the rpm limits), at most
    ``max_steps`` evenly spaced steps (all of a shorter mission). Points past the tip-Mach
    limit are not trimmed (infeasible for every schedule that keeps it). Cost: one vectorised
    trim of the other points (~1.5 s CPU for 103 steps x 32 rpm)."""
    lo, hi = rpm_range if rpm_range is not None else (limits.rpm_min, limits.rpm_max)
    grid = np.linspace(lo, hi, n_rpm)
    n = mission.n_steps
    steps = np.arange(n) if n <= max_steps else np.unique(
        np.round(np.linspace(0, n - 1, max_steps)).astype(int))
    k = steps.size
    a = np.asarray(isa(mission.altitude_m[steps]).speed_of_sound_mps, float)
    tip = tip_mach_rpm(prop.radius_m, mission.velocity_mps[steps], a, limits.tip_mach_max)
    below_tip = grid[None, :] <= tip[:, None] + 1e-6  # only these are trimmed (the cost)
    si, gi = np.nonzero(below_tip)
    idx = steps[si]
    op = Operating.flight(mission.velocity_mps[idx], grid[gi], mission.altitude_m[idx])
    tr = trim_pitch(rotor, op, mission.thrust_N[idx],
                    pitch_bounds=limits.pitch_offset_bounds(prop.twist75_rad), xtol=1e-6)
    res = tr.result
    reached = tr.reachable[0] & (res.status[0] == OK)
    power = np.full((k, n_rpm), np.nan)
    power[si, gi] = np.where(reached, res.power[0], np.nan)
    feasible = np.zeros((k, n_rpm), dtype=bool)
    feasible[si, gi] = reached & res.alpha_trusted[0].all(axis=-1)
    return PowerMap(steps=steps, rpm=grid, power=power, feasible=feasible, tip_rpm=tip)


def flat_intervals(pm: PowerMap, fraction: float, extra_power=None) -> np.ndarray:
    """(K, 2) rpm interval of each mapped step around its minimum whose feasible power is
    within ``fraction`` (0.01 = 1 %) of the minimum; nan where nothing is feasible."""
    pen = np.where(pm.feasible, pm.penalty_percent(extra_power), np.inf) / 100.0
    out = np.full((pm.steps.size, 2), np.nan)
    g = pm.rpm
    for k in range(pm.steps.size):  # one step's grid row (64 points); not a BEM hot path
        row = pen[k]
        inside = row <= fraction
        if not inside.any():
            j = int(np.argmin(row))
            if np.isfinite(row[j]):
                out[k] = g[j], g[j]
            continue
        j0 = int(np.argmin(row))
        a = j0
        while a > 0 and inside[a - 1]:
            a -= 1
        b = j0
        while b < g.size - 1 and inside[b + 1]:
            b += 1
        out[k, 0] = _edge(g, row, a - 1, a, fraction) if a > 0 else g[a]
        out[k, 1] = _edge(g, row, b + 1, b, fraction) if b < g.size - 1 else g[b]
    return out


def _edge(g, row, outside: int, inside: int, fraction: float) -> float:
    """Where the penalty crosses ``fraction`` between an outside and an inside grid point
    (the inside point where the outside one is infeasible)."""
    if not np.isfinite(row[outside]):
        return float(g[inside])
    t = (fraction - row[inside]) / (row[outside] - row[inside])
    return float(g[inside] + t * (g[outside] - g[inside]))


def limit_flags(rpm, tip_rpm, limits: Limits, bands=()) -> dict[str, np.ndarray]:
    """Per step, whether ``rpm`` sits on the tip-Mach limit (or past it: a baseline allowed
    there), the rpm range or a band edge."""
    rpm = np.asarray(rpm, dtype=float)
    edges = np.array([e for b in bands for e in (b.rpm_min, b.rpm_max)])
    on_edge = (np.abs(rpm[:, None] - edges[None, :]).min(axis=1) <= ON_LIMIT_RPM
               if edges.size else np.zeros(rpm.size, dtype=bool))
    return {"tip_mach": np.abs(rpm - tip_rpm) <= ON_LIMIT_RPM,
            "past_tip_mach": rpm > tip_rpm + ON_LIMIT_RPM,
            "rpm_min": rpm <= limits.rpm_min + ON_LIMIT_RPM,
            "rpm_max": rpm >= limits.rpm_max - ON_LIMIT_RPM,
            "band_edge": on_edge}


def crossings(rpm_a, rpm_b, step_numbers) -> list[str]:
    """Consecutive steps ``"i-j"`` between which ``rpm_a - rpm_b`` changes sign (a step
    where they are equal to within 0.5 rpm counts with the step before it)."""
    d = np.asarray(rpm_a, dtype=float) - np.asarray(rpm_b, dtype=float)
    sign = np.where(np.abs(d) <= ON_LIMIT_RPM, 0, np.sign(d))
    out, last, last_k = [], 0, -1
    for k, s in enumerate(sign):
        if s == 0:
            continue
        if last != 0 and s != last:
            out.append(f"{step_numbers[last_k]}-{step_numbers[k]}")
        last, last_k = s, k
    return out


def step_groups(mask, step_numbers) -> str:
    """'1, 2-22, 59-79': the steps where ``mask`` holds, as ranges."""
    steps = np.asarray(step_numbers)[np.asarray(mask, dtype=bool)]
    if steps.size == 0:
        return "none"
    cuts = np.flatnonzero(np.diff(steps) > 1)
    starts, ends = np.r_[steps[0], steps[cuts + 1]], np.r_[steps[cuts], steps[-1]]
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in zip(starts, ends, strict=True))


#: Power tolerances of the flat-interval diagnostics (fractions of the step minimum).
FLAT_FRACTIONS = (0.01, 0.03)


def schedule_diagnostics(mission, pm: PowerMap, schedules: dict, tip_rpm, limits: Limits,
                         bands=(), optimum_power=None) -> dict:
    """The diagnostics of a run for summary.json: per schedule (name -> per-step rpm) the
    steps on each limit; per mapped step the rpm intervals within 1 % and 3 % of its minimum
    power (``optimum_power``: the multi schedule's exact per-step power, the minimum where it
    beats the grid); the steps where the first schedule's rpm crosses each other's."""
    extra = None if optimum_power is None else np.asarray(optimum_power)[pm.steps]
    flat = {f"within_{round(100 * f)}pct_rpm": flat_intervals(pm, f, extra)
            for f in FLAT_FRACTIONS}
    step_no = mission.step
    limits_out = {}
    for name, rpm in schedules.items():
        flags = limit_flags(rpm, tip_rpm, limits, bands)
        limits_out[name] = {k: step_groups(v, step_no) for k, v in flags.items()}
    names = list(schedules)
    cross = {f"{names[0]} vs {n}": crossings(schedules[names[0]], schedules[n], step_no)
             for n in names[1:]}
    width = {k: np.round(v[:, 1] - v[:, 0], 1) for k, v in flat.items()}
    return {
        "on_limit_steps": limits_out,
        "crossings": cross,
        "mapped_steps": step_no[pm.steps],
        **{k: np.round(v, 1) for k, v in flat.items()},
        "median_width_rpm": {k: float(np.nanmedian(w)) if np.any(np.isfinite(w)) else None
                             for k, w in width.items()},
    }


def diagnose(result, prop, rotor=None) -> None:
    """Set ``result.power_map`` (over every schedule's rpm range, :func:`map_rpm_range`) and
    ``result.diagnostics`` (:func:`schedule_diagnostics`) of a ScheduleResult; ``rotor``
    (default: built from ``prop``) is the BEM rotor of the schedule. The time it takes is
    added to ``result.wall_s``."""
    t0 = time.perf_counter()
    schedules = result.schedules_rpm()
    some = next(iter(result.modes.values()), None)
    if some is None:
        return
    rotor = rotor if rotor is not None else Rotor.from_propellers([prop])
    tip = some.problem.tip_rpm
    rng = map_rpm_range(result.limits, list(schedules.values()), tip)
    result.power_map = power_map(result.mission, prop, rotor, result.limits, rpm_range=rng)
    mu = result.modes.get("multi")
    optimum = mu.table_relaxed.power if mu is not None else None
    result.diagnostics = schedule_diagnostics(result.mission, result.power_map, schedules, tip,
                                              result.limits, result.bands, optimum)
    result.wall_s += time.perf_counter() - t0


def diagnostics_lines(diag: dict) -> list[str]:
    """The console lines of :func:`schedule_diagnostics`."""
    lines = ["schedule diagnostics (exact BEM, pitch trimmed):"]
    for name, flags in diag["on_limit_steps"].items():
        on = [f"{k.replace('_', ' ')} at steps {v}" for k, v in flags.items() if v != "none"]
        lines.append(f"  {name}: rpm on " + ("; ".join(on) if on else "no limit"))
    w = diag["median_width_rpm"]
    lines.append("  rpm interval within 1 % / 3 % of a step's minimum power: median width "
                 f"{_fmt(w.get('within_1pct_rpm'))} / {_fmt(w.get('within_3pct_rpm'))} rpm")
    for pair, steps in diag["crossings"].items():
        lines.append(f"  {pair}: rpm cross between steps "
                     + (", ".join(steps) if steps else "nowhere"))
    return lines


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.0f}"
