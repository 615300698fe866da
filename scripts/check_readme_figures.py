"""Re-run the example commands of README.md and check the figures the README quotes.

    python scripts/check_readme_figures.py [--quick] [--keep DIR]

Each check runs one README command (a subprocess from the repository root, as a user would;
outputs into a temporary folder, or ``--keep DIR``), reads figures from its printed output and
compares them with the figures the README's text quotes next to that command (read from
README.md with a pattern, so an edited README is checked as it stands). Tolerance: one unit
in the last digit the README prints (e.g. 0.01 kWh, 0.01 %, 0.1 kW, 0.01 deg, 1 rpm), which
covers the run-to-run spread of the exact-BEM polish; counts (bands, elements, airfoils) must
be equal. Run times the README quotes are not checked (machine and load dependent).

``--quick`` runs only the seconds-long checks (database, the Table 4 analysis); the full set
also runs the main job and the design -> campbell -> schedule chain (minutes). Exit 1 on a
difference or when a README pattern is not found.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Check:
    """One README example: its command (``{out}`` is the output folder), the README text
    quoting its figures and the printed output holding them, one named group per figure."""

    name: str
    command: tuple[str, ...]
    readme: str
    output: str | Callable[[str, Path], dict[str, str] | None]
    quick: bool = False


def _n(name: str) -> str:
    return f"(?P<{name}>-?[0-9][0-9 ]*(?:\\.[0-9]+)?)"


CHECKS = (
    Check("polar database", ("polars", "list"),
          rf"{_n('airfoils')} UIUC airfoils x 8 Reynolds numbers \({_n('polars')} NeuralFoil",
          r"(?P<airfoils>[0-9]+) airfoil\(s\); database: \S*polars_ncrit6\.npz \(Ncrit 6, "
          r"(?P<polars>[0-9]+) polars\)", quick=True),
    Check("Table 4 takeoff point", ("analyze", "--rpm", "2668", "--velocity", "47.30",
                                    "--altitude", "0", "--thrust-N", "11137.3"),
          rf"gives {_n('power')} kW, beta75 {_n('beta')} deg, CP {_n('cp')}, eta {_n('eta')} ",
          r"(?m)^\s*47\.3\s+0\s+2668\s+\S+\s+(?P<beta>\S+)\s+\S+\s+\S+\s+(?P<power>\S+)\s+\S+"
          r"\s+(?P<cp>\S+)\s+\S+\s+(?P<eta>\S+)", quick=True),
    Check("main job", ("schedule", "missions/reference_103.csv", "--out", "{out}/main"),
          rf"multi-rpm {_n('multi')} kWh against {_n('three')} kWh\s+for the energy-optimal "
          rf"3-speed schedule: a saving of {_n('banded')} % with the bands enforced and\s+"
          rf"{_n('free')} %\s+without",
          r"multi \(bands enforced\)\s+(?P<multi>[0-9.]+)[\s\S]*three \(bands enforced\)\s+"
          r"(?P<three>[0-9.]+)[\s\S]*no structural constraint\s+(?P<free>[0-9.]+)%[\s\S]*"
          r"no-go bands enforced\s+(?P<banded>[0-9.]+)%"),
    Check("design", ("design", "--requirements", "aircraft/velis_class.toml", "--pop", "20",
                     "--gen", "3", "--seeds", "1", "--algorithms", "nsga2", "--out",
                     "{out}/trainer"),
          rf"selects D {_n('diameter')} mm, {_n('blades')} carbon/epoxy blades with a sized "
          rf"root shank, P_cruise {_n('p_cruise')} kW,\s+P_Toff {_n('p_toff')} kW, and writes "
          rf"`runs/trainer/design.json` with its structure and the aircraft's\s+operating "
          rf"envelope \(rpm {_n('rpm_min')}-{_n('rpm_max')}, tip Mach {_n('tip_mach')}\)",
          lambda stdout, out: _design_figures(out / "trainer")),
    Check("campbell", ("campbell", "{out}/trainer/design.json", "--out",
                       "{out}/trainer/campbell"),
          rf"converges its mesh \({_n('elements')} elements, {_n('change')} %\), finds "
          rf"{_n('bands')} bands in the propeller's operating range\s+{_n('range_lo')}-"
          rf"{_n('range_hi')} rpm \(e\.g\. {_n('band_lo')}-{_n('band_hi')} rpm, flap1 x EO 4\)",
          lambda stdout, out: _campbell_figures(stdout)),
    Check("trainer schedule", ("schedule", "missions/velis_class.csv", "--propeller",
                               "{out}/trainer/design.json", "--nogo",
                               "{out}/trainer/campbell/nogo.json", "--out",
                               "{out}/trainer/schedule"),
          rf"multi-rpm {_n('multi')} kWh against {_n('three')} kWh for the 3-speed schedule "
          rf"\({_n('saving')} %; up to {_n('step')} % at one\s+step\)",
          r"multi \(bands enforced\)\s+(?P<multi>[0-9.]+)[\s\S]*three \(bands enforced\)\s+"
          r"(?P<three>[0-9.]+)[\s\S]*no-go bands enforced\s+(?P<saving>[0-9.]+)%[\s\S]*"
          r"bands enforced \(step [0-9]+\)\s+(?P<step>[0-9.]+)%"),
)


def _design_figures(folder: Path) -> dict[str, str] | None:
    """The selected design's diameter, blades, powers and operating envelope, from the files
    ``design`` writes (its summary.json and design.json)."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
        design = json.loads((folder / "design.json").read_text())
        op = design["operating"]
    except (OSError, ValueError, KeyError):
        return None
    return {"diameter": f"{1000 * design['diameter_m']:.0f}", "blades": str(design["blades"]),
            "p_cruise": f"{summary['selected']['P_cruise_kW']:.1f}",
            "p_toff": f"{summary['selected']['P_Toff_kW']:.1f}",
            "rpm_min": f"{op['rpm'][0]:g}", "rpm_max": f"{op['rpm'][1]:g}",
            "tip_mach": f"{op.get('tip_mach_max', float('nan')):g}"}


def _campbell_figures(stdout: str) -> dict[str, str] | None:
    """Mesh size and convergence, the band count, the range and the first flap1 x EO 4 band
    of the ``campbell`` listing."""
    mesh = re.search(r"mesh (?P<elements>[0-9]+) elements.*?move (?P<change>[0-9.]+) %", stdout)
    head = re.search(r"no-go bands .*intersecting (?P<lo>[0-9]+)-(?P<hi>[0-9]+) rpm:", stdout)
    bands = re.findall(r"(?m)^\s+([0-9]+) -\s+([0-9]+) rpm\s+(\S+)\s+EO (\S+)", stdout)
    flap4 = [b for b in bands if b[2] == "flap1" and b[3] == "4"]
    if mesh is None or head is None or not flap4:
        return None
    return {"elements": mesh["elements"], "change": mesh["change"], "bands": str(len(bands)),
            "range_lo": head["lo"], "range_hi": head["hi"], "band_lo": flap4[0][0],
            "band_hi": flap4[0][1]}


def _value(text: str) -> float:
    return float(text.replace(" ", ""))


def _unit(text: str) -> float:
    """One unit in the last printed digit of ``text``."""
    digits = text.strip().replace(" ", "").partition(".")[2]
    return 10.0 ** -len(digits)


def run_check(check: Check, readme: str, out: Path) -> list[str]:
    """The differences of one check (empty: it agrees)."""
    quoted = re.search(check.readme, " ".join(readme.split()))  # line breaks are spaces
    if quoted is None:
        return [f"README text not found: {check.readme!r}"]
    cmd = [sys.executable, "-m", "propsched",
           *(a.replace("{out}", str(out)) for a in check.command)]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if done.returncode != 0:
        return [f"`{' '.join(cmd[2:])}` exit {done.returncode}: {done.stderr.strip()[-300:]}"]
    if callable(check.output):
        printed = check.output(done.stdout, out)
    else:
        found = re.search(check.output, done.stdout)
        printed = found.groupdict() if found is not None else None
    if printed is None:
        return [f"figures not found in the output of `{' '.join(cmd[2:])}`"]
    bad = []
    for name, text in quoted.groupdict().items():
        if name not in printed:
            return [f"check {check.name}: no output figure for README figure {name!r}"]
        want, got = _value(text), _value(printed[name])
        tol = 1.01 * _unit(text) if "." in text else 0.0
        if abs(got - want) > tol:
            bad.append(f"{name}: README {text.strip()}, command gives {printed[name]}")
    return bad


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="only the seconds-long checks (database, analysis)")
    ap.add_argument("--keep", type=Path, default=None,
                    help="write the commands' outputs here (default: a temporary folder)")
    args = ap.parse_args(argv)
    readme = (ROOT / "README.md").read_text()
    failed = 0
    with tempfile.TemporaryDirectory(prefix="readme-figures-") as tmp:
        out = args.keep if args.keep is not None else Path(tmp)
        for check in CHECKS:
            if args.quick and not check.quick:
                continue
            problems = run_check(check, readme, out)
            failed += bool(problems)
            print(f"{'FAIL' if problems else 'ok  '} {check.name}"
                  + "".join(f"\n     {p}" for p in problems), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
