"""``propsched campbell``: blade natural frequencies over rpm, the Campbell diagram and the
no-go rpm bands (:mod:`propsched.structure.campbell`)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from propsched.api import campbell, write_figures
from propsched.commands.common import (
    holding_output_lock,
)
from propsched.envelope import Envelope, origin, resolve
from propsched.errors import UserError
from propsched.geometry import load_propeller
from propsched.io import staged_folder
from propsched.structure.campbell import blade_stations
from propsched.structure.nogo import outward
from propsched.structure.resonance import check_range
from propsched.structure.stations import (
    STEEL,
    BladeStations,
    Material,
    TipMass,
    read_sections_csv,
    with_overrides,
)

#: the names of a campbell folder's results (an earlier run's that a new run into the same
#: folder does not write again are removed: the folder never mixes two runs)
OUTPUT_NAMES = ("frequencies.csv", "nogo.json", "campbell*.png")


def _stations(args: argparse.Namespace, material: Material | None, custom: bool
              ) -> tuple[BladeStations, Envelope | None]:
    """The blade: --sections table or propeller JSON, with the precone / tip-mass options,
    and the propeller file's operating block (None for --sections)."""
    if args.sections and args.propeller:
        raise UserError("give either a propeller JSON or --sections FILE, not both")
    if args.sections:
        if custom:
            raise UserError("--E-GPa/--density apply to a propeller JSON; a --sections table "
                            "already gives mass per length and EI")
        st = read_sections_csv(args.sections, hub_radius_m=args.hub_radius, blades=args.blades)
        envelope = None
    else:
        if args.blades is not None or args.hub_radius is not None:
            raise UserError("--blades/--hub-radius apply to --sections only (the propeller "
                            "JSON gives them)")
        prop = load_propeller(args.propeller)
        st, envelope = blade_stations(prop, material), prop.operating
    inertia = args.tip_inertia_kgm2
    if inertia is not None and len(inertia) != 3:
        raise UserError("--tip-inertia-kgm2 needs three values FLAP,EDGE,TORSION [kg m^2]")
    if args.tip_mass_kg is None and (inertia is not None or args.tip_offset_m is not None):
        raise UserError("--tip-offset-m/--tip-inertia-kgm2 need --tip-mass-kg")
    tip = None
    if args.tip_mass_kg is not None:
        tip = TipMass(args.tip_mass_kg, args.tip_offset_m or 0.0, *(inertia or (0.0, 0.0, 0.0)))
    precone = None if args.precone_deg is None else math.radians(args.precone_deg)
    return with_overrides(st, tip, precone), envelope


@holding_output_lock
def run(args: argparse.Namespace) -> int:
    """frequencies.csv, nogo.json, the two PNGs (:func:`propsched.api.campbell`); print the
    table, crossings and bands."""
    e_gpa, rho = args.E_GPa, args.density
    custom = e_gpa is not None or rho is not None
    material = None  # the propeller's own (design.json structure.material), else steel
    if custom:
        material = Material(name="custom", E_Pa=STEEL.E_Pa if e_gpa is None else e_gpa * 1e9,
                            rho_kgpm3=STEEL.rho_kgpm3 if rho is None else rho)
    st, envelope = _stations(args, material, custom)
    # the zoom shows the operating range when there is one (a fixed window shows nothing
    # for most blades), else the paper's Fig. 22 window
    op = args.operating_range if args.operating_range == "all" else check_range(
        args.operating_range)  # checked before the sweep
    op = resolve(envelope, campbell_range=op).campbell_range
    zoom = args.zoom or (list(op) if op else [350.0, 750.0])
    if len(zoom) != 2 or not (0 <= zoom[0] < zoom[1]):
        raise UserError(f"--zoom must be LO,HI rpm with 0 <= LO < HI, got {zoom}")
    run_ = campbell(st, rpm_max=args.rpm_max, rpm_step=args.rpm_step, orders=args.orders,
                    margin=args.margin, operating_range=args.operating_range,
                    elements=args.elements, grading=args.grading, properties=args.properties,
                    modes=args.modes, material=None if args.sections else material,
                    operating=envelope)
    out = Path(args.out)
    # complete or unchanged (full disk), no earlier run's results left beside the new ones
    with staged_folder(out, last="nogo.json", owned=OUTPUT_NAMES) as stage:
        files = run_.write(stage)
        if args.plots != "none":
            files += write_figures(run_, stage, zoom=zoom)
    written = [out / p.relative_to(stage) for p in files]
    _print_summary(st, run_.result, args.properties, run_.orders, run_.margin,
                   run_.operating_range, run_.crossings, run_.bands)
    src, rng = run_.limits_source, run_.operating_range
    print("limits: operating range " + (f"{rng[0]:g}-{rng[1]:g} rpm" if rng else "all bands")
          + f" [{src['campbell_range']}], sweep to {run_.result.rpm[-1]:g} rpm "
          f"[{src['campbell_rpm_max']}], margin {100 * run_.margin:g} % "
          f"[{origin(src['campbell_margin'], envelope)}], EO {','.join(map(str, run_.orders))} "
          f"[{origin(src['campbell_orders'], envelope)}]")
    print(f"wrote {', '.join(str(p) for p in written)}")
    return 0


def _print_summary(st, result, variation, orders, margin, op, crossings, bands):
    frame = result.to_frame()
    cols = ["rpm"] + [f"{n}_Hz" for n in result.mode_names]
    extras = [s for s, on in (("torsion", result.model.torsion),
                              ("rotary inertia", result.model.rotary_inertia),
                              (f"precone {math.degrees(st.precone_rad):g} deg",
                               st.precone_rad != 0),
                              (f"tip mass {st.tip.mass_kg if st.tip else 0:g} kg",
                               st.tip is not None),
                              ("shank", "shank" in st.meta),
                              (str(st.meta.get("material")), "material" in st.meta)) if on]
    print(f"{st.name}: {st.blades or '?'} blades, clamp {st.hub_radius_m:.4f} m, tip "
          f"{st.tip_radius_m:.4f} m, {variation} properties"
          + (f", {', '.join(extras)}" if extras else ""))
    print(result.info["mesh_headline"])
    print(f"{len(result.mode_names)} tracked modes (every mode below EO {max(orders)} "
          f"within the margin, or --modes)")
    print(frame[cols].to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    low = float(frame[[f"{n}_mac" for n in result.mode_names]].to_numpy().min())
    print(f"lowest tracking MAC: {low:.3f}")
    rng = "" if op is None else f" in {op[0]:g}-{op[1]:g} rpm"
    shown = [c for c in crossings if op is None or op[0] <= c.rpm <= op[1]]
    print(f"crossings{rng}: " + (", ".join(f"{c.mode} x EO {c.engine_order} at {c.rpm:.0f} rpm"
                                          f" ({c.freq_hz:.1f} Hz)" for c in shown) or "none"))
    rng = "" if op is None else f" intersecting {op[0]:g}-{op[1]:g} rpm"
    print(f"no-go bands (margin {100 * margin:g} %, EO {orders}){rng}:")
    if not bands:
        print("  none")
    for b in bands:
        if b.crossing_rpm is not None:
            cr = f"crossing {b.crossing_rpm:.0f} rpm"
        elif b.rpm_max >= result.rpm[-1] - 1e-6 or b.rpm_min <= result.rpm[0] + 1e-6:
            cr = "crossing outside the sweep"
        else:
            cr = "no crossing (within the margin only)"
        lo, hi = outward(b.rpm_min, b.rpm_max)
        print(f"  {lo:7.0f} - {hi:7.0f} rpm  {b.mode:9s} EO {b.engine_order:<3d} "
              f"{cr}")
