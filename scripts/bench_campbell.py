"""Wall time of a Campbell sweep: 31 rpm values (0..3000 step 100), with torsion (5 dofs per
node), every mode below the highest engine order (2B) tracked; by default on the converged
mesh (``structure.campbell.converged_model``), with ``--elements N`` on N equal elements.

    python scripts/bench_campbell.py [PROP.json | --sections FILE] [--elements N] [--repeat 5]

Times the mesh (convergence check and assembly), the sweep (eigen solutions, MAC tracking) and
the crossing + band search (refinement on the Ritz-reduced model) separately; target for
mesh + sweep < 0.5 s on 25 elements. Without a
propeller JSON or --sections it uses the bundled paper propeller (with its shank), else a
synthetic 0.73 m steel blade of similar size.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from propsched.structure.beam import BeamModel
from propsched.structure.campbell import (
    blade_stations,
    campbell_sweep,
    converged_model,
    rpm_grid,
)
from propsched.structure.resonance import find_crossings, find_nogo_bands, parse_orders
from propsched.structure.stations import BladeStations, read_sections_csv


def _synthetic() -> BladeStations:
    """A paper-sized blade (hub 0.211 m, tip 0.940 m), NACA-like solid steel sections."""
    r = np.linspace(0.2114, 0.9395, 31)
    s = (r - r[0]) / (r[-1] - r[0])
    c, t = 0.22 - 0.10 * s, 0.18 - 0.06 * s
    # solid NACA 00xx constants (sections.py on a NACA 0012 outline): A, I_min, I_max
    area, i_min, i_max = 0.6808 * t * c**2, 0.03921 * t**3 * c**4, 0.03701 * t * c**4
    return BladeStations(r_m=r, mass_per_length_kgpm=7850 * area, EI_flap_Nm2=2e11 * i_min,
                         EI_edge_Nm2=2e11 * i_max, beta_rad=np.radians(60 - 40 * s),
                         hub_radius_m=0.2114, name="synthetic", blades=8,
                         GJ_Nm2=7.7e10 * area**4 / (4 * np.pi**2 * (i_min + i_max)),
                         inertia_flap_kgm=7850 * i_min, inertia_edge_kgm=7850 * i_max)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("propeller", nargs="?", default=None)
    ap.add_argument("--sections", default=None)
    ap.add_argument("--elements", type=int, default=None)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    if args.sections:
        st = read_sections_csv(args.sections)
    else:
        try:
            st = blade_stations(args.propeller)
        except Exception as exc:  # bundled propeller not available yet
            if args.propeller is not None:
                raise
            print(f"(bundled propeller unavailable: {exc}; using a synthetic blade)")
            st = _synthetic()
    rpm = rpm_grid(3000.0, 100.0)
    orders = parse_orders("1,2,3,4,B,2B", st.blades or 8)
    t_build, t_sweep, t_search = [], [], []
    for _ in range(max(1, args.repeat)):
        t0 = time.perf_counter()
        if args.elements is None:
            model, conv = converged_model(st, rpm, max(orders), 0.02)
        else:
            model = BeamModel(st, args.elements)
        t1 = time.perf_counter()
        res = campbell_sweep(model, rpm, max(orders), 0.02)
        t2 = time.perf_counter()
        crossings = find_crossings(res, orders)
        bands = find_nogo_bands(res, orders, 0.02)
        t3 = time.perf_counter()
        t_build.append(t1 - t0)
        t_sweep.append(t2 - t1)
        t_search.append(t3 - t2)
    print(f"blade {st.name!r}: {model.n_elements} elements ({model.n_dof} dofs, torsion "
          f"{model.torsion}), {rpm.size} rpm values, {len(res.mode_names)} tracked modes, "
          f"{len(crossings)} crossings, {len(bands)} bands in 0-3000 rpm")
    if args.elements is None:
        print(conv.headline())
    for label, t in (("mesh    ", t_build), ("sweep   ", t_sweep), ("search  ", t_search)):
        print(f"{label} : best {1e3 * min(t):7.2f} ms, median {1e3 * np.median(t):7.2f} ms")
    total = min(t_build) + min(t_sweep)
    print(f"mesh + sweep: {1e3 * total:7.2f} ms  -> {'OK' if total < 0.5 else 'SLOW'} "
          "(target < 0.5 s on 25 elements)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
