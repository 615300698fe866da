"""The blade-structure table of ``docs/theory/structure.md`` (issue 20, "Must show"): for each
designed propeller, the first flap / edge / torsion frequencies at rest and per rev at the
design-point rpm, the root stress margin, and the Campbell bands inside the operating range.

    python scripts/structure_table.py NAME=DESIGN.json:LO,HI [NAME=DESIGN.json:LO,HI ...]

Each design.json is one ``propsched design`` output (its ``structure`` block gives the margin,
its material is the campbell material); LO,HI the operating rpm range. Prints a Markdown
table; the Campbell sweep is ``propsched.campbell`` at its defaults (converged mesh, 0..3000
rpm or the range's top, EO 1,2,3,4,B,2B, 2 %).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import propsched
from propsched.geometry import load_propeller
from propsched.structure.beam import BeamModel


def _first(run, fam: str, rpm: float):
    """Frequency [Hz] of the lowest mode of family ``fam`` at ``rpm`` (strain energy)."""
    model: BeamModel = run.result.model
    f, shapes = model.solve(rpm * math.pi / 30.0, 10)
    k = ("flap", "edge", "torsion").index(fam)
    hit = np.flatnonzero(np.argmax(model.strain_energy_split(shapes), axis=1) == k)
    return float(f[hit[0]]) if hit.size else float("nan")


def row(name: str, path: str, lo: float, hi: float) -> str:
    prop = load_propeller(path)
    run = propsched.campbell(path, rpm_max=max(3000.0, hi), operating_range=(lo, hi))
    rpm = float(prop.design.get("design_point", {}).get("rpm", 0.5 * (lo + hi)))
    rest = [_first(run, f, 0.0) for f in ("flap", "edge", "torsion")]
    per_rev = [_first(run, f, rpm) / (rpm / 60.0) for f in ("flap", "edge", "torsion")]
    sizing = prop.structure_info.get("sizing", {})
    flap_1p = [b for b in run.bands if b.engine_order == 1]
    mesh = run.result.info["mesh"]
    return (f"| {name} | {prop.structure_info.get('material', {}).get('name', 'steel')} | "
            f"{prop.diameter_m:.2f} m, B {prop.blades} | "
            f"{sizing.get('shank_diameter_mm', float('nan')):.0f} mm to "
            f"{sizing.get('blend_end_r_over_R', float('nan')):.2f} R | "
            + " / ".join(f"{v:.2f}" for v in rest) + f" Hz | {rpm:.0f} | "
            + " / ".join(f"{v:.2f}" for v in per_rev)
            + f" | {sizing.get('root_stress_margin', float('nan')):.2f} | "
            f"{len(run.bands)} in {lo:g}-{hi:g} | {'yes' if flap_1p else 'none'} | "
            f"{mesh['elements']} ({100 * mesh['max_relative_change']:.2f} %) |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cases", nargs="+", help="NAME=DESIGN.json:LO,HI")
    args = ap.parse_args(argv)
    print("| case | material | size | shank | flap1 / edge1 / torsion1 at rest | design rpm "
          "| per rev there | root stress margin | bands | 1/rev flap band | mesh |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for case in args.cases:
        name, rest = case.split("=", 1)
        path, rng = rest.rsplit(":", 1)
        lo, hi = (float(v) for v in rng.split(","))
        print(row(name, path, lo, hi))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
