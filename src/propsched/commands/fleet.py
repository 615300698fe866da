"""The totals of a batch of missions (``propsched schedule MISSIONS... --summary-only``): one
JSON object summing the per-mission rows of ``batch_summary.csv``, so that a fleet of
missions (an operator's month) reads as one figure per mode."""

from __future__ import annotations

#: the totals file a ``--summary-only`` batch writes beside ``batch_summary.csv``
BATCH_TOTALS = "batch_totals.json"


def batch_totals(rows: list[dict]) -> dict:
    """Totals of the batch rows (:func:`propsched.commands.schedule.run_schedule_job`):
    missions by status; over the solved missions (status ``ok``) the steps, the energy of
    each mode summed over the missions that have it [kWh] (``energy_kWh``) with their count
    (``missions_per_mode``: a mission whose 3-speed baseline is infeasible has no ``three``
    energy), and the fleet's energy saving of ``multi`` over ``three`` on the summed energies
    of the missions that have both, ``100 (1 - E_multi / E_three)`` [%] (not a mean of the
    per-mission percentages, which would weigh a short hop like a long mission)."""
    ok = [r for r in rows if r.get("status") == "ok"]
    statuses: dict[str, int] = {}
    for r in rows:
        statuses[r.get("status", "?")] = statuses.get(r.get("status", "?"), 0) + 1
    modes = sorted({k[len("energy_"):-len("_kWh")] for r in ok for k in r
                    if k.startswith("energy_") and k.endswith("_kWh")})
    totals = {"missions": len(rows), "status": statuses,
              "steps": int(sum(r.get("steps", 0) for r in ok)),
              "energy_kWh": {m: float(sum(r[f"energy_{m}_kWh"] for r in ok
                                          if f"energy_{m}_kWh" in r)) for m in modes},
              "missions_per_mode": {m: sum(f"energy_{m}_kWh" in r for r in ok) for m in modes},
              "solver_wall_s": round(float(sum(r.get("wall_s", 0.0) for r in ok)), 3)}
    both = [r for r in ok if "energy_multi_kWh" in r and "energy_three_kWh" in r]
    three = sum(r["energy_three_kWh"] for r in both)
    if both and three > 0:
        multi = sum(r["energy_multi_kWh"] for r in both)
        totals["energy_saving_constrained_percent"] = 100.0 * (1.0 - multi / three)
        totals["saving_over_missions"] = len(both)
    return totals
