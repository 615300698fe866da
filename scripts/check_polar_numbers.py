"""Re-run the commands behind the figures of docs/theory/polars.md and check the printed values.

    python scripts/check_polar_numbers.py

Each check runs one ``propsched analyze`` command (a subprocess, as a user would) and compares
the beta75 and power of its last row with the figures the page quotes, to the digits it prints
(0.01 deg, 0.1 kW); then the measured-propeller RMS errors of
``scripts/compare_measured_props.py`` (to 0.005 %). Exit 1 on any difference.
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
    (TAKEOFF, [], 24.48, 939.9),
    (TAKEOFF, ["--ncrit", "9"], 24.50, 937.1),
    (TAKEOFF, ["--reynolds", "station", "--compressibility", "prandtl-glauert", "--ncrit", "9"],
     24.76, 941.8),
    (TAKEOFF, ["--reynolds", "station", "--compressibility", "off", "--ncrit", "9"], 25.68, 930.2),
    (TABLE4, [], 25.22, 936.9),
    (TABLE4, ["--ncrit", "9"], 25.24, 934.6),
    (TABLE4, ["--compressibility", "off"], 26.59, 930.2),
    (TABLE4, ["--reynolds", "station"], 25.28, 938.4),
    (TABLE4, ["--reynolds", "station", "--compressibility", "prandtl-glauert", "--ncrit", "9"],
     25.47, 939.4),
    (TABLE4, ["--reynolds", "station", "--compressibility", "off", "--ncrit", "9"], 26.43, 933.0),
)
#: (polars row label, CT RMS, CP RMS) of the APC 10x5 rows
APC = (("measured polar (NACA 4412, Re 5e4)", 0.0509, 0.0651),
       ("database (default: Ncrit 6)", 0.0500, 0.0645),
       ("database Ncrit 9", 0.1926, 0.1348),
       ("database Ncrit 9, station Re 5e4", 0.2373, 0.1605))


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
    import tempfile

    import pandas as pd

    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "measured.csv"
        subprocess.run([sys.executable, str(ROOT / "scripts" / "compare_measured_props.py"),
                        "--csv", str(csv)], capture_output=True, cwd=ROOT, check=True)
        table = pd.read_csv(csv)
    table = table[table.propeller == "APC Thin Electric 10x5"]
    for label, ct, cp in APC:
        row = table[table.polars == label]
        nums = [float(row.CT_rms.iloc[0]), float(row.CP_rms.iloc[0])] if len(row) else []
        ok = len(nums) == 2 and abs(nums[0] - ct) <= 5e-5 and abs(nums[1] - cp) <= 5e-5
        bad += not ok
        print(f"{'ok  ' if ok else 'FAIL'} APC 10x5, {label}: CT/CP RMS {nums} (page {ct}, "
              f"{cp})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
