"""Re-run the commands behind the figures of docs/theory/polars.md and check the printed values.

    python scripts/check_polar_numbers.py

Each check runs one ``propsched analyze`` command (a subprocess, as a user would) and compares
the beta75 and power of its last row with the figures the page quotes, to the digits it prints
(0.01 deg, 0.1 kW); then the measured-propeller RMS errors of
``scripts/compare_measured_props.py`` (to 0.05 %). Exit 1 on any difference.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TAKEOFF = ["analyze", "--rpm", "2725", "--velocity", "47.3", "--thrust-N", "11137.3"]
TABLE4 = ["analyze", "--rpm", "2668", "--velocity", "47.30", "--altitude", "0",
          "--thrust-N", "11137.3"]
#: (command, options, beta75 deg, power kW) as quoted in docs/theory/polars.md
ANALYZE = (
    (TAKEOFF, [], 24.50, 937.1),
    (TAKEOFF, ["--reynolds", "station", "--compressibility", "prandtl-glauert"], 24.76, 941.8),
    (TAKEOFF, ["--reynolds", "station", "--compressibility", "off"], 25.68, 930.2),
    (TAKEOFF, ["--ncrit", "6"], 24.48, 939.9),
    (TABLE4, [], 25.24, 934.6),
    (TABLE4, ["--compressibility", "off"], 26.54, 928.0),
    (TABLE4, ["--reynolds", "station"], 25.22, 938.9),
    (TABLE4, ["--reynolds", "station", "--compressibility", "prandtl-glauert"], 25.47, 939.4),
    (TABLE4, ["--reynolds", "station", "--compressibility", "off"], 26.43, 933.0),
    (TABLE4, ["--ncrit", "6"], 25.22, 936.9),
)
#: (polars row label, CT RMS, CP RMS) of the APC 10x5 table
APC = (("measured polar (NACA 4412, Re 5e4)", 0.0545, 0.0728),
       ("database Ncrit 9, flight Re (default)", 0.2005, 0.1404),
       ("database Ncrit 9, station Re 5e4", 0.2451, 0.1657),
       ("database Ncrit 5, flight Re", 0.0552, 0.0734),
       ("database Ncrit 6, flight Re", 0.0533, 0.0722))


def run_analyze(args: list[str]) -> tuple[float, float]:
    out = subprocess.run([sys.executable, "-m", "propsched", *args], capture_output=True,
                         text=True, cwd=ROOT, check=True).stdout.strip().splitlines()
    head, row = out[-2].split(), out[-1].split()
    return float(row[head.index("beta75_deg")]), float(row[head.index("power_kW")])


def main() -> int:
    bad = 0
    for cmd, opts, beta, power in ANALYZE:
        got_beta, got_power = run_analyze(cmd + opts)
        ok = abs(got_beta - beta) <= 0.0051 and abs(got_power - power) <= 0.051
        bad += not ok
        print(f"{'ok  ' if ok else 'FAIL'} {' '.join(cmd + opts)}: beta75 {got_beta} deg "
              f"(page {beta}), {got_power} kW (page {power})")
    data = ROOT / "src" / "propsched" / "data"
    table = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "compare_measured_props.py"),
         "--ncrit-db", f"5={data / 'polars_ncrit5.npz'}",
         "--ncrit-db", f"6={data / 'polars_ncrit6.npz'}"],
        capture_output=True, text=True, cwd=ROOT, check=True).stdout
    for label, ct, cp in APC:
        line = next((ln for ln in table.splitlines() if label in ln), "")
        nums = [float(v) for v in line.replace(label, "").split()[-4:-2]] if line else []
        ok = len(nums) == 2 and abs(nums[0] - ct) <= 5e-4 and abs(nums[1] - cp) <= 5e-4
        bad += not ok
        print(f"{'ok  ' if ok else 'FAIL'} APC 10x5, {label}: CT/CP RMS {nums} (page {ct}, "
              f"{cp})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
