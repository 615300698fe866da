"""``propsched polars list|show``: browse the airfoil polar database
(:mod:`propsched.polars`)."""

from __future__ import annotations

import argparse
import math

from propsched.commands.help import HelpFormatter
from propsched.errors import UserError

# numpy and propsched.polars are imported by the actions, not for `polars --help`


def add_arguments(p) -> None:
    """The options of ``propsched polars`` on its subparser ``p``."""
    psub = p.add_subparsers(dest="polars_command", metavar="ACTION", required=True)
    q = psub.add_parser("list", help="list airfoils (and their Reynolds numbers)",
                        formatter_class=HelpFormatter,
                        epilog="examples:\n  propsched polars list --match naca65\n"
                               "  propsched polars list | head")
    q.add_argument("--match", default=None,
                   help="only airfoils whose name or title contains this text, any case "
                        "(default: all)")
    _add_ncrit_option(q)
    q.set_defaults(func=run_list)
    q = psub.add_parser("show", help="print (and plot) the polars of one airfoil",
                        formatter_class=HelpFormatter,
                        epilog="examples:\n  propsched polars show NACA653218\n"
                               "  propsched polars show m5 --plot m5.png")
    q.add_argument("name", help="airfoil name, any case, e.g. naca653218")
    q.add_argument("--plot", default=None,
                   help="save a cl/cd/L-D plot to this PNG (default: no plot)")
    _add_ncrit_option(q)
    q.set_defaults(func=run_show)


def _ncrit(text: str) -> float:
    """argparse type of ``--ncrit`` (a finite number; commands.common.number imports
    pandas, which ``polars list`` does not need)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _add_ncrit_option(q) -> None:
    q.add_argument("--ncrit", type=_ncrit, default=None,
                   help="transition setting of the bundled database to browse: 6 (default, "
                        "propeller-like) or 9 (low-turbulence tunnel); for another N build a "
                        "database with scripts/build_polars.py --ncrit N and give it with "
                        "--polars FILE")


def run_list(args: argparse.Namespace) -> int:
    """One line per airfoil with t/c, camber and Re values (from the database's catalogue:
    the polar tables are not read)."""
    import numpy as np

    from propsched.polars import load_catalogue

    db = load_catalogue()
    count = 0
    for i, name in enumerate(db.airfoil_names):
        if args.match and args.match.lower() not in (name + " " + db.airfoil_title[i]).lower():
            continue
        res = db.polar_re[db.polar_airfoil == i]
        res_text = ",".join(f"{r:.0e}".replace("e+0", "e") for r in np.sort(res))
        print(f"{name:<24} t/c={db.airfoil_thickness[i]:.3f} camber={db.airfoil_camber[i]:.3f} "
              f"Re={res_text}  {db.airfoil_title[i]}")
        count += 1
    if count == 0:
        raise UserError(f"no airfoil matches {args.match!r}")
    print(f"{count} airfoil(s); database: {db.path} (Ncrit {db.ncrit:g}, {db.n_polars} "
          "polars); bundled: --ncrit 6 (default) or 9; another Ncrit: scripts/build_polars.py "
          "--ncrit N, then --polars FILE")
    return 0


def run_show(args: argparse.Namespace) -> int:
    """Per-Re summary of one airfoil and an optional cl/cd/L-D plot."""
    import numpy as np

    from propsched.io import check_output_file
    from propsched.polars import ALPHA_GRID_DEG, load_database

    if args.plot:  # before the work: a folder, a dangling link, /proc (as analyze --plot)
        check_output_file(args.plot, "--plot", f"{args.name}.png")
    db = load_database()
    i = db.airfoil_index(args.name)
    rows = np.flatnonzero(db.polar_airfoil == i)
    rows = rows[np.argsort(db.polar_re[rows])]
    print(f"{args.name}: {db.airfoil_title[i]}  t/c={db.airfoil_thickness[i]:.4f} "
          f"camber={db.airfoil_camber[i]:.4f}  (Ncrit {db.ncrit:g}: {db.path.name})")
    print(f"{'Re':>10} {'trusted alpha [deg]':>22} {'alpha(L/D max)':>15} {'cl_max':>7} "
          f"{'cl(0)':>7} {'cd_min':>8}")
    zero = int(np.argmin(np.abs(ALPHA_GRID_DEG)))
    for j in rows:
        p = db.polar(j)
        print(f"{p.re:>10.3g} {math.degrees(p.alpha_trusted_min):>10.1f} .. "
              f"{math.degrees(p.alpha_trusted_max):>6.1f} {math.degrees(p.alpha_max_ld):>15.1f} "
              f"{p.cl_max:>7.3f} {p.cl[zero]:>7.3f} {np.min(p.cd):>8.5f}")
    if args.plot:
        # imported here: matplotlib takes longer to load than the listing itself
        from propsched.plots import plot_airfoil_polars

        plot_airfoil_polars(db, args.name, args.plot)
        print(f"wrote {args.plot}")
    return 0
