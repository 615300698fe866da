"""Analyse a propeller with the Python API: the bundled paper propeller at 2000 rpm over a
speed sweep at its design blade angles (collective pitch offset 0), with each point's status
(stalled points say how many blade sections are outside their trusted angle-of-attack range);
the table is written to OUT_DIR if given.

    python examples/analyze_propeller.py [OUT_DIR]

(``load_propeller("my_prop.json")`` loads your own propeller.)
"""

import sys

from propsched import analyze, load_propeller

prop = load_propeller()  # the bundled paper propeller
print(f"{prop.name}: D = {prop.diameter_m:.2f} m, {prop.blades} blades")

perf = analyze(prop, rpm=2000, velocity_mps=[0, 40, 80, 120], altitude_m=1000, pitch_offset_deg=0)
table = perf.to_dataframe()  # the columns of `propsched analyze --out`, with their units
print(table[["velocity_mps", "beta75_deg", "thrust_N", "power_kW", "eta", "tip_mach",
             "status"]].to_string(index=False, float_format=lambda v: f"{v:.3f}"))
# status: "ok", or why a point is not to be trusted: the BEM's case status, or "stalled (k/S
# sections outside trusted alpha)" where blade sections leave their polars' trusted range
trusted = table[table["status"] == "ok"]
if len(trusted):
    best = trusted.loc[trusted["eta"].idxmax()]
    print(f"best efficiency of the trusted points {best['eta']:.3f} at "
          f"{best['velocity_mps']:.0f} m/s")
else:
    print("no point is trusted (every one stalled or outside the polar data)")

if len(sys.argv) > 1:
    for path in perf.write(sys.argv[1]):
        print(f"wrote {path}")
