"""``propsched analyze``: BEM performance table of one propeller over operating points
(:func:`propsched.analysis.performance_table`): every combination of the rpm, speeds (or
advance ratios) and blade settings given, optionally CT, CP and eta against J plotted."""

from __future__ import annotations

import argparse
import math

from propsched.analysis import UNREACHABLE, performance_groups, performance_table
from propsched.bem import LossModel
from propsched.commands.common import print_table
from propsched.envelope import provenance_text, resolve
from propsched.errors import UserError
from propsched.geometry import load_propeller
from propsched.io import check_output_file, write_csv_atomic

#: Options renamed when pitch got one meaning, refused with the new names.
RENAMED = {"pitch_deg": "--pitch-deg was renamed: give the blade angle at 75 % radius as "
                        "--beta75-deg (as in the schedule CSVs' beta75_deg) or the offset added "
                        "to the twist as --pitch-offset-deg"}


def run(args: argparse.Namespace) -> int:
    for name, message in RENAMED.items():
        if getattr(args, name) is not None:
            raise UserError(message)
    if args.out:
        check_output_file(args.out)
    if args.plot:  # checked before the work too (a dangling link, a folder, /proc)
        check_output_file(args.plot, "--plot", "perf.png")
    prop = load_propeller(args.propeller)
    lim = resolve(prop.operating, **{
        f"beta75_{end}_rad": None if v is None else math.radians(v)
        for end, v in (("min", args.beta75_min_deg), ("max", args.beta75_max_deg))})
    table = performance_table(
        prop, args.rpm, velocity_mps=args.velocity, J=args.J, altitude_m=args.altitude,
        beta75_deg=args.beta75_deg, pitch_offset_deg=args.pitch_offset_deg,
        thrust_N=args.thrust_N, beta75_range_deg=(math.degrees(lim.beta75_min_rad),
                                                  math.degrees(lim.beta75_max_rad)),
        loss=LossModel(tip=not args.no_tip_loss, hub=not args.no_hub_loss))
    rpm = ", ".join(f"{r:.0f}" for r in args.rpm[:6]) + (" ..." if len(args.rpm) > 6 else "")
    print(f"{prop.name}: D = {prop.diameter_m:.3f} m, B = {prop.blades}, "
          f"hub/D = {prop.hub_ratio:.3f}, {rpm} rpm, altitude {args.altitude:.0f} m")
    if args.thrust_N is not None:
        print(f"trim within {provenance_text(lim, lim.source, ['beta75'])}")
    print_table(table)
    untrusted = int((table["status"] != "ok").sum())
    if untrusted:
        stalled = int(table["status"].str.startswith(("stalled", "negative stall")).sum())
        missed = int((table["status"] == UNREACHABLE).sum())
        print(f"{untrusted} of {len(table)} points not ok ("
              f"{f'{missed} with the thrust out of reach, ' if missed else ''}{stalled} with "
              "blade sections outside their polars' trusted angle-of-attack range, which "
              "schedule never flies: their figures rest on untrusted polar data)")
    if args.out:
        write_csv_atomic(args.out, table)
        print(f"wrote {args.out}")
    if args.plot:
        from propsched.plots import plot_performance  # matplotlib only when drawing

        plot_performance(performance_groups(table), args.plot)
        print(f"wrote {args.plot}")
    return 0
