"""What a powertrain makes of each schedule: the mission's fuel mass or battery energy and the
savings of the multi-rpm schedule in shaft energy and in fuel / battery energy side by side
(summary.json ``powertrain``, the headline; the per-step columns of the schedule CSVs are
:func:`propsched.schedule.export.powertrain_columns`). Every figure comes from the exact-BEM
step tables and :meth:`propsched.powertrain.Powertrain.operating_point`."""

from __future__ import annotations

import numpy as np

from propsched.schedule import export


def totals(powertrain, mission, table, reachable=None) -> dict:
    """Mission totals of one schedule (over the ``reachable`` steps when given): shaft energy,
    fuel [kg] or battery energy [kWh] (and its share of the battery), peak electric power, the
    steps past a powertrain limit."""
    keep = np.ones(mission.n_steps, bool) if reachable is None else np.asarray(reachable)
    dt = np.asarray(mission.duration_s)
    rate = powertrain.consumption_of_steps(table.rpm, table.power, mission.altitude_m,
                                           mission.velocity_mps)
    bad = powertrain.violations(table.rpm, table.power, export.LIMIT_RTOL)
    out = {"shaft_energy_kWh": export.kwh(float(np.sum((table.power * dt)[keep])))}
    if powertrain.kind == "electric":
        e = export.kwh(float(np.sum((rate * dt)[keep])))
        out["battery_energy_kWh"] = e
        out["peak_electric_power_kW"] = float(np.max(rate[keep])) / 1e3
        if powertrain.battery_kWh is not None:
            out["battery_used_percent"] = 100.0 * e / powertrain.battery_kWh
    else:
        out["fuel_kg"] = float(np.sum((rate * dt)[keep]))
        out["peak_fuel_flow_kgps"] = float(np.max(rate[keep]))
    out["steps_past_limits"] = [int(s) for s in mission.step[bad]]
    return out


def consumption_key(powertrain) -> str:
    return "battery_energy_kWh" if powertrain.kind == "electric" else "fuel_kg"


def _saving(ours: float, theirs: float) -> float:
    return 100.0 * (theirs - ours) / theirs


def schedules(result) -> dict[str, tuple]:
    """``name -> (table, reachable mask or None)`` of every reported schedule."""
    out = {name: (t, None) for name, t in result.schedule_tables().items()
           if name not in result.baselines}
    out.update({name: (fo.table, fo.reachable) for name, fo in result.baselines.items()})
    return out


def summary(result) -> dict:
    """summary.json ``powertrain``: the file, its kind and limits, the objective, the totals of
    every schedule and the savings of multi (bands enforced) vs three and each baseline, in
    shaft energy and in the powertrain's consumption, over the steps both fly."""
    pt, m = result.powertrain, result.mission
    key = consumption_key(pt)
    tables = schedules(result)
    out = {"name": pt.name, "file": pt.file, "kind": pt.kind, "objective": result.objective,
           "gearbox": {"ratio": pt.gearbox.ratio, "efficiency": pt.gearbox.efficiency},
           "limits": {"max_rpm": pt.limits.max_rpm, "min_rpm": pt.limits.min_rpm,
                      "max_torque_Nm": pt.limits.max_torque_Nm,
                      "max_power_kW": None if pt.limits.max_power_W is None
                      else pt.limits.max_power_W / 1e3},
           "battery_kWh": pt.battery_kWh,
           "schedules": {name: totals(pt, m, t, keep) for name, (t, keep) in tables.items()},
           "comparisons": {}}
    if "multi" not in tables:
        return out
    multi = tables["multi"][0]
    for name, (t, keep) in tables.items():
        if name in ("multi", "multi_unconstrained"):
            continue
        ours, theirs = totals(pt, m, multi, keep), totals(pt, m, t, keep)
        entry = {"shaft_saving_percent": _saving(ours["shaft_energy_kWh"],
                                                 theirs["shaft_energy_kWh"]),
                 f"{'battery' if pt.kind == 'electric' else 'fuel'}_saving_percent":
                     _saving(ours[key], theirs[key]),
                 f"multi_{key}": ours[key], f"{name}_{key}": theirs[key],
                 "steps_counted": int(np.sum(keep)) if keep is not None else m.n_steps}
        if pt.kind == "electric":
            entry["peak_electric_power_multi_kW"] = ours["peak_electric_power_kW"]
            entry[f"peak_electric_power_{name}_kW"] = theirs["peak_electric_power_kW"]
        out["comparisons"][name] = entry
    return out


def headline_lines(result) -> list[str]:
    """The printed powertrain table: per schedule shaft energy, fuel or battery energy (peak
    electric power), then multi's savings vs each other schedule in both."""
    s = summary(result)
    electric = s["kind"] == "electric"
    unit = "battery kWh" if electric else "fuel kg"
    key = "battery_energy_kWh" if electric else "fuel_kg"
    lines = ["", f"powertrain {s['name']} ({s['kind']}); objective {s['objective']}",
             f"{'schedule':<30}{'shaft kWh':>12}{unit:>14}"
             + (f"{'peak el. kW':>13}" if electric else "") + "  limits"]
    for name, tot in s["schedules"].items():
        past = tot["steps_past_limits"]
        lines.append(f"{name:<30}{tot['shaft_energy_kWh']:>12.2f}{tot[key]:>14.3f}"
                     + (f"{tot['peak_electric_power_kW']:>13.2f}" if electric else "")
                     + ("  ok" if not past else f"  PAST at step(s) "
                        f"{', '.join(map(str, past[:8]))}"))
    if s["comparisons"]:
        what = "battery" if electric else "fuel"
        lines.append(f"{'multi vs':<30}{'shaft saving':>14}{what + ' saving':>16}")
        for name, c in s["comparisons"].items():
            lines.append(f"{name:<30}{c['shaft_saving_percent']:>13.2f}%"
                         f"{c[what + '_saving_percent']:>15.2f}%")
    return lines
