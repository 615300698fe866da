"""The totals of a batch of missions (``propsched schedule MISSIONS... --summary-only``): one
JSON object summing the per-mission rows of ``batch_summary.csv``, so that a fleet of
missions (an operator's month) reads as one figure per mode."""

from __future__ import annotations

#: the totals file a ``--summary-only`` batch writes beside ``batch_summary.csv``
BATCH_TOTALS = "batch_totals.json"


def batch_totals(rows: list[dict]) -> dict:
    """Totals of the batch rows (:func:`propsched.commands.schedule.run_schedule_job`):
    missions by status, steps and mission energies [kWh] summed over the solved missions
    (status ``ok``), and the energy saving of ``multi`` over the ``three`` baseline on the
    fleet's summed energies, ``100 (1 - E_multi / E_three)`` [%] (not a mean of the
    per-mission percentages, which would weigh a short hop like a long mission)."""
    ok = [r for r in rows if r.get("status") == "ok"]
    statuses: dict[str, int] = {}
    for r in rows:
        statuses[r.get("status", "?")] = statuses.get(r.get("status", "?"), 0) + 1
    energy_keys = sorted({k for r in ok for k in r if k.startswith("energy_")
                          and k.endswith("_kWh")})
    totals = {"missions": len(rows), "status": statuses,
              "steps": int(sum(r.get("steps", 0) for r in ok)),
              **{k: float(sum(r[k] for r in ok if k in r)) for k in energy_keys},
              "solver_wall_s": round(float(sum(r.get("wall_s", 0.0) for r in ok)), 3)}
    multi, three = totals.get("energy_multi_kWh"), totals.get("energy_three_kWh")
    if multi is not None and three and all("energy_multi_kWh" in r and "energy_three_kWh" in r
                                           for r in ok):
        totals["energy_saving_constrained_percent"] = 100.0 * (1.0 - multi / three)
    return totals
