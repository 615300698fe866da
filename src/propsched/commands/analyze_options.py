"""The options of ``propsched analyze`` (the parser only: it builds without numpy or the
libraries of the run, which :mod:`propsched.commands.analyze` imports when the subcommand
runs)."""

from __future__ import annotations

import argparse

from propsched.commands.common import LazyRun, add_compressibility_option, number, number_list


def add_arguments(p) -> None:
    """The options of ``propsched analyze`` on its subparser ``p``."""
    p.add_argument("propeller", nargs="?", default=None,
                   help="propeller JSON (default: the bundled paper propeller)")
    p.add_argument("--rpm", type=number_list, required=True,
                   help="rotational speed(s) [rpm]: list and/or ranges A:B:STEP")
    speed = p.add_mutually_exclusive_group(required=True)
    speed.add_argument("--velocity", type=number_list, default=None,
                       help="flight speed(s) [m/s], e.g. 2,5,10 or 0:120:5")
    speed.add_argument("--J", dest="J", type=number_list, default=None,
                       help="advance ratio(s) J = V/(n D) instead of speeds, e.g. 0:1.6:0.05")
    p.add_argument("--altitude", type=number, default=0.0, help="ISA altitude [m]")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--beta75-deg", type=number_list, default=None,
                   help="blade angle(s) at 75 %% radius [deg] (the schedule CSVs' beta75_deg; "
                        "default: not set, the blade as built, offset 0)")
    g.add_argument("--pitch-offset-deg", type=number_list, default=None,
                   help="collective offset(s) added to the twist [deg] (default 0)")
    g.add_argument("--thrust-N", type=number, default=None,
                   help="trim the blade angle to give this thrust [N] at every point "
                        "(default: not set, use --beta75-deg or --pitch-offset-deg)")
    p.add_argument("--beta75-min-deg", type=number, default=None,
                   help="lowest blade angle at 75 %% radius of the trim [deg] (default: the "
                        "propeller file's operating block, else 0, as schedule)")
    p.add_argument("--beta75-max-deg", type=number, default=None,
                   help="highest blade angle at 75 %% radius of the trim [deg] (default: the "
                        "propeller file's operating block, else 75)")
    p.add_argument("--pitch-deg", dest="pitch_deg", default=None, help=argparse.SUPPRESS)
    p.add_argument("--no-tip-loss", action="store_true", help="switch Prandtl tip loss off")
    p.add_argument("--no-hub-loss", action="store_true", help="switch Prandtl hub loss off")
    p.add_argument("--out", default=None,
                   help="write the table to this CSV file (default: print only)")
    p.add_argument("--plot", default=None, metavar="FILE.png",
                   help="plot CT, CP and eta against J, one line per rpm (and blade setting) "
                        "(default: no plot)")
    add_compressibility_option(p)
    p.set_defaults(func=LazyRun("propsched.commands.analyze"))
