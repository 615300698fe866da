#!/usr/bin/env python
"""Regenerate ``src/propsched/data/paper_propeller.json``: the propeller selected in the paper
(Oliveira et al., Machines 2025, section 5.2), designed with propsched's Adkins-Liebeck MIL
code (:func:`propsched.design.mil.design_propeller`) at the paper's top-of-climb point.

Airfoils FX 74-CL6-140 / NPL ARC CP 1372 / NACA 65(3)-218 / NACA M5 at the hub, 1/3, 2/3 and tip
of the blade; D = 1879 mm, B = 8, hub/diameter 0.225; design point 3530 N (Table 2 total
7.06 kN halved), Mach 0.35 = 114.15 m/s at 3048 m, 1337 rpm. Station Reynolds numbers are
iterated to consistency with the polar database. The script also evaluates the takeoff
objective (minimum power over rpm and pitch for 11135 N at 47.30 m/s, sea level, helical tip
Mach < 0.8) and stores both objectives in the file's ``design`` block. The loss model is the
paper's (Prandtl tip loss only, :data:`propsched.design.problem.PAPER_LOSS`), as in the
design study. The file's ``operating`` block is the envelope of the paper's requirements, by
the rule ``design`` writes into every design.json (:data:`PAPER_ENVELOPE`). The physics is
:data:`propsched.config.PAPER` (Mach-0 polars of the Ncrit-9 database at each station's fixed
Reynolds number), whatever the process's configuration, so the file is reproduced. The
``structure`` block (a plausible root shank, not designed here: its note says how it was
sized) is carried over from the shipped file.

Usage: ``python scripts/make_paper_propeller.py [--out PATH] [--check]``
(``--check`` compares the result with the shipped file without writing: exit 1 naming the
fields that differ by more than 1e-9 relative, the database's file name and size apart).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from propsched.bem import Operating, Rotor, analyze, trim_pitch
from propsched.config import PAPER, use
from propsched.design.mil import PAPER_TOC, design_propeller
from propsched.design.operating import envelope_from_requirements
from propsched.design.problem import PAPER_LOSS, point_power
from propsched.design.requirements import load_requirements
from propsched.geometry import load_propeller
from propsched.polars import load_database

AIRFOILS = ("fx74cl6140", "nplx", "naca653218", "m5")
#: the paper's takeoff point (bundled requirements, src/propsched/data/requirements/paper.toml)
PAPER_TAKEOFF = next(p for p in load_requirements(None).points if p.name == "takeoff")
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "src" / "propsched" / "data" / \
    "paper_propeller.json"
#: the paper's envelope, as ``design`` derives it from the bundled paper requirements: rpm
#: 1000-3000 (Eq. 1's design bound on x8 and the takeoff search), helical tip Mach 0.8 (the
#: RPM_constraint of section 3), Campbell bands that matter in 1000-3000 rpm (section 6.2:
#: the crossings at 1244 and 2736 rpm lie "in the aircraft operating range", those in
#: 350-750 rpm are only passed through); blade angle 0-65 deg at 75 % radius is the bundled
#: requirements' takeoff search bound (the paper gives none; its Table 4 flies 26.7-50.1 deg).
#: The no-go margin and engine orders (2 %, 1,2,3,4,B,2B: section 6.2) are left out: they are
#: the built-in defaults (propsched.envelope.BUILT_IN), so the bundled propeller's bands are
#: the same and its headlines keep saying "built-in default" for them
PAPER_ENVELOPE = replace(
    envelope_from_requirements(load_requirements(None)), campbell_margin=None,
    campbell_orders=None,
    source="the paper's requirements, src/propsched/data/requirements/paper.toml")
PAPER_TABLE4_TAKEOFF = {"power_kW": 942.1, "rpm": 2668, "CT": 0.369, "CP": 0.373, "eta": 0.559,
                        "beta75_deg": 26.69, "thrust_N": 11137.3, "velocity_mps": 47.30}


def _db_model(path) -> str:
    with np.load(path, allow_pickle=False) as data:
        return str(data["neuralfoil_model"][0]) if "neuralfoil_model" in data else "?"


def build():
    prop, _mil = design_propeller(AIRFOILS, 1.879, 8, 0.225, PAPER_TOC, loss=PAPER_LOSS,
                                  name="Oliveira et al. 2025 selected propeller (propsched MIL)")
    rotor = Rotor.from_propellers([prop])
    op_toc = Operating.flight(PAPER_TOC.velocity, PAPER_TOC.rpm, PAPER_TOC.altitude)
    toc = analyze(rotor, op_toc, 0.0, PAPER_LOSS)
    toc_default = analyze(rotor, op_toc)  # propsched's default loss model (tip + hub)
    to = point_power(rotor, PAPER_TAKEOFF.velocity, PAPER_TAKEOFF.altitude, PAPER_TAKEOFF.thrust,
                     rpm_bounds=PAPER_TAKEOFF.rpm_bounds,
                     beta75_bounds=PAPER_TAKEOFF.beta75_bounds, tip_mach_max=0.8,
                     loss=PAPER_LOSS)
    pitch = float(to.pitch[0, 0])
    rpm = float(to.rpm[0, 0])
    res = to.result
    beta75 = float(np.interp(0.75, prop.r_over_R, prop.twist_rad)) + pitch
    # the paper's Table 4 takeoff row is at 2668 rpm (the edge of its no-go zone 2668-2804):
    # the same point trimmed to its 11137.3 N
    t4 = PAPER_TABLE4_TAKEOFF
    op4 = Operating.flight(t4["velocity_mps"], t4["rpm"], 0.0)
    tr4 = trim_pitch(rotor, op4, t4["thrust_N"], pitch_bounds=(math.radians(-60.0),
                                                               math.radians(20.0)),
                     loss=PAPER_LOSS)
    r4 = tr4.result
    beta75_4 = float(np.interp(0.75, prop.r_over_R, prop.twist_rad)) + float(tr4.pitch[0, 0])
    db = load_database()
    design = dict(prop.design)
    design.update({
        "source": "scripts/make_paper_propeller.py",
        "paper": "Oliveira et al., Machines 2025, 13(6), 490, section 5.2",
        "polar_database": {"path": db.path.name, "n_polars": db.n_polars,
                           "neuralfoil_model": _db_model(db.path)},
        "P_TOC_kW": round(float(toc.power[0, 0]) / 1e3, 3),
        "loss_model_note": "designed and evaluated with the paper's tip-loss-only BEM; with "
                           "propsched's default tip + hub loss the blade at zero pitch offset "
                           "gives the thrust below at the design point",
        "toc_with_default_loss": {"thrust_N": round(float(toc_default.thrust[0, 0]), 2),
                                  "power_kW": round(float(toc_default.power[0, 0]) / 1e3, 3)},
        "takeoff": {"thrust_N": PAPER_TAKEOFF.thrust, "velocity_mps": PAPER_TAKEOFF.velocity,
                    "altitude_m": PAPER_TAKEOFF.altitude, "tip_mach_max": 0.8,
                    "P_Toff_kW": round(float(to.power[0, 0]) / 1e3, 3), "rpm": round(rpm, 2),
                    "pitch_deg": round(math.degrees(pitch), 3),
                    "CT": round(float(res.CT[0, 0]), 4), "CP": round(float(res.CP[0, 0]), 4),
                    "eta": round(float(res.eta[0, 0]), 4),
                    "beta75_deg": round(math.degrees(beta75), 3),
                    "tip_mach": round(float(res.tip_mach[0, 0]), 4)},
        "paper_table4_takeoff": PAPER_TABLE4_TAKEOFF,
        "at_paper_table4_point": {"rpm": t4["rpm"], "thrust_N": t4["thrust_N"],
                                  "power_kW": round(float(r4.power[0, 0]) / 1e3, 3),
                                  "CT": round(float(r4.CT[0, 0]), 4),
                                  "CP": round(float(r4.CP[0, 0]), 4),
                                  "eta": round(float(r4.eta[0, 0]), 4),
                                  "beta75_deg": round(math.degrees(beta75_4), 3)},
    })
    shipped = load_propeller(DEFAULT_OUT)
    return replace(prop, design=design, operating=PAPER_ENVELOPE, shank=shipped.shank,
                   structure_info=shipped.structure_info)


def differences(new, old, path="", rtol=1e-9) -> list[str]:
    """The JSON paths where ``new`` and ``old`` differ (numbers by more than ``rtol``
    relative), the polar database's file name and size apart (the database grows and was
    renamed; the propeller's numbers say whether its polars are the same)."""
    if path == "/design/polar_database":
        return []
    if isinstance(new, dict) and isinstance(old, dict):
        return [p for k in sorted(set(new) | set(old))
                for p in ([f"{path}/{k}"] if (k in new) != (k in old)
                          else differences(new[k], old[k], f"{path}/{k}", rtol))]
    if isinstance(new, list) and isinstance(old, list):
        if len(new) != len(old):
            return [path]
        return [p for i, (a, b) in enumerate(zip(new, old, strict=True))
                for p in differences(a, b, f"{path}[{i}]", rtol)]
    numbers = (int, float)
    if isinstance(new, numbers) and isinstance(old, numbers) and not isinstance(new, bool):
        return [] if math.isclose(new, old, rel_tol=rtol, abs_tol=1e-300) else [path]
    return [] if new == old else [path]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--check", action="store_true",
                    help="compare with the shipped file, do not write")
    args = ap.parse_args(argv)
    with use(PAPER):
        prop = build()
    d = prop.design
    print(json.dumps({k: d[k] for k in ("P_TOC_kW", "takeoff", "paper_table4_takeoff",
                                        "at_paper_table4_point", "station_re_actual",
                                        "re_consistent")}, indent=1))
    print("stations:", [(s.airfoil, s.re) for s in prop.stations])
    print("c/R:", np.round(prop.chord_m / prop.radius_m, 4).tolist())
    if args.check:
        diff = differences(json.loads(json.dumps(prop.to_json())),
                           json.loads(DEFAULT_OUT.read_text()))
        print("same as the shipped file" if not diff else
              f"differs from the shipped file in {len(diff)} fields: {', '.join(diff[:8])}")
        return 1 if diff else 0
    prop.save(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
