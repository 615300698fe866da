"""The options of ``propsched campbell`` (the parser only: it builds without numpy or the
libraries of the run, which :mod:`propsched.commands.campbell` imports when the subcommand
runs)."""

from __future__ import annotations

from propsched.commands.common import (
    LazyRun,
    add_plots_option,
    count_at_most,
    floats,
    number,
    positive_int,
)

#: most beam elements (a mesh study converges far below; more only costs memory)
MAX_ELEMENTS = 2000


def add_arguments(p) -> None:
    """The options of ``propsched campbell`` on its subparser ``p``."""
    p.add_argument("propeller", nargs="?", default=None,
                   help="propeller JSON (default: the bundled paper propeller, with its shank)")
    p.add_argument("--sections", default=None,
                   help="section-property CSV instead of a propeller JSON")
    p.add_argument("--rpm-max", type=number, default=None,
                   help="highest rpm of the sweep [rpm] (default 3000, or the propeller "
                        "file's highest operating rpm if above)")
    p.add_argument("--rpm-step", type=number, default=100.0,
                   help="rpm step of the sweep [rpm] (default 100)")
    p.add_argument("--orders", default=None,
                   help="engine orders, B = blade count (default: the propeller file's "
                        "operating campbell_orders, else 1,2,3,4,B,2B)")
    p.add_argument("--margin", type=number, default=None,
                   help="relative frequency margin [-] (default: the propeller file's "
                        "operating campbell_margin, else 0.02, i.e. 2 %%)")
    p.add_argument("--operating-range", type=_range_or_all, default=None,
                   help="LO,HI [rpm]: keep only bands that intersect this range, or 'all' "
                        "(default: the propeller file's operating block, campbell_rpm else "
                        "rpm; without one, all)")
    p.add_argument("--zoom", type=floats, default=None,
                   help="LO,HI [rpm] of the zoomed diagram (default: the operating range, "
                        "from --operating-range or the propeller file; without one 350,750 as "
                        "the paper's Fig 22)")
    p.add_argument("--elements", type=count_at_most(MAX_ELEMENTS), default=None,
                   help="beam elements (default: refined from 25 until every tracked "
                        "frequency moves < 0.3 %% between a mesh and one of half its elements)")
    p.add_argument("--grading", type=number, default=None,
                   help="tip/root element length ratio [-] of a graded mesh (1: equal "
                        "lengths; > 1 refines the root; default: the converged adapted mesh)")
    p.add_argument("--properties", choices=["linear", "stations"], default="stations",
                   help="section properties sampled from the input stations at Gauss points "
                        "(default stations; converged where properties step, e.g. at a shank) "
                        "or linear between element ends (paper Eqs. 16-20)")
    p.add_argument("--modes", type=positive_int, default=None,
                   help="track the lowest N modes (default: every mode below the highest "
                        "engine order over the sweep)")
    p.add_argument("--precone-deg", type=number, default=None,
                   help="precone angle of the blade axis [deg] (default: the --sections "
                        "header's, else 0)")
    p.add_argument("--tip-mass-kg", type=number, default=None,
                   help="tip mass [kg] (default: the --sections header's, else none)")
    p.add_argument("--tip-offset-m", type=number, default=None,
                   help="tip-mass centre ahead of the elastic axis along the chord [m] "
                        "(default 0; needs --tip-mass-kg)")
    p.add_argument("--tip-inertia-kgm2", type=floats, default=None,
                   help="FLAP,EDGE,TORSION mass moments of inertia of the tip mass [kg m^2] "
                        "(default 0,0,0; needs --tip-mass-kg)")
    p.add_argument("--E-GPa", dest="E_GPa", type=number, default=None,
                   help="Young's modulus [GPa] (default: the propeller JSON's structure "
                        "material, else 200, steel; propeller JSON only)")
    p.add_argument("--density", type=number, default=None,
                   help="material density [kg/m^3] (default: the propeller JSON's "
                        "structure material, else 7850, steel; propeller JSON only)")
    p.add_argument("--hub-radius", type=number, default=None,
                   help="clamp radius [m] for --sections (default: header or first span_m)")
    p.add_argument("--blades", type=positive_int, default=None,
                   help="blade count for --sections (for orders B, 2B; default: header)")
    p.add_argument("--out", default="runs/campbell", help="output folder (default runs/campbell)")
    add_plots_option(p)
    p.set_defaults(func=LazyRun("propsched.commands.campbell"))


def _range_or_all(text: str):
    """argparse type of ``--operating-range``: LO,HI or ``all``."""
    return "all" if text.strip().lower() == "all" else floats(text)
