"""Design -> blade dynamics -> mission schedule with the Python API, on tiny budgets (a real
study uses the defaults: 3 algorithms x 5 seeds x 100 x 100).

    python examples/design_campbell_schedule.py MISSION.csv [OUT_DIR]

1. a small NSGA-II design study; its selected propeller is ``study.propeller``;
2. the Campbell diagram of that blade and its no-go rpm bands over the rpm limits;
3. the minimum-energy schedule of the mission with those bands enforced.
"""

import sys
from pathlib import Path

from propsched import campbell, design_propeller, load_mission, schedule_mission

mission = load_mission(sys.argv[1])
out = Path(sys.argv[2]) if len(sys.argv) > 2 else None

study = design_propeller(algorithms=["nsga2"], seeds=1, pop=12, gen=3, seed=1)
front = study.to_dataframe()  # pareto.csv
print(f"design: {len(front)} designs on the front; selected row "
      f"{study.summary['selected_row']}: D = {study.propeller.diameter_m:.2f} m, "
      f"{study.propeller.blades} blades")

# the design carries its aircraft's operating envelope (design.json "operating": rpm range,
# tip-Mach limit, blade-angle range, Campbell range); campbell and schedule_mission take their
# limits from it unless given explicitly (Limits(...), operating_range=...)
blade = campbell(study.propeller)
print(f"campbell: {len(blade.bands)} no-go band(s): "
      + ", ".join(f"{b.rpm_min:.0f}-{b.rpm_max:.0f} rpm" for b in blade.bands))

result = schedule_mission(mission, study.propeller, bands=blade.bands, mode="both")
steps = result.to_dataframe("multi")  # schedule_multi.csv
energy = {mode: oc.energy() / 3.6e6 for mode, oc in result.modes.items()}  # J -> kWh
print(f"schedule: {len(steps)} steps, multi-rpm {energy['multi']:.2f} kWh, three-speed "
      f"{energy['three']:.2f} kWh")

if out is not None:
    for part, run in (("design", study), ("campbell", blade), ("schedule", result)):
        written = run.write(out / part)  # CSV/JSON; write_figures(run, dir) adds PNGs
        print(f"wrote {len(written)} files to {out / part}")
