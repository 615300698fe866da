"""The options of ``propsched schedule`` (the parser only: it builds without numpy or the
libraries of the run, which :mod:`propsched.commands.schedule` imports when the subcommand
runs)."""

from __future__ import annotations

import argparse

from propsched.commands.common import (
    LazyRun,
    add_compressibility_option,
    add_plots_option,
    number,
    positive_int,
)

#: Options renamed by format version 2 (one meaning of pitch), refused with the new name.
RENAMED_OPTIONS = {"--pitch-min-deg": "--beta75-min-deg", "--pitch-max-deg": "--beta75-max-deg"}


def add_arguments(p) -> None:
    """The options of ``propsched schedule`` on its subparser ``p``."""
    p.add_argument("mission", nargs="+",
                   help="mission CSV(s) or folder(s) of them (see missions/README.md)")
    p.add_argument("--propeller", default=None,
                   help="propeller JSON (default: the bundled paper propeller)")
    p.add_argument("--mode", choices=["multi", "three", "both"], default=None,
                   help="multi = free rpm per step, three = the conventional 3-speed "
                        "schedule (= --baseline optimal), both = solve both and compare them "
                        "(default: both; with --baseline, what the baselines imply)")
    p.add_argument("--baseline", action="append", default=None, metavar="KIND[=VALUE]",
                   help="a baseline to compare the multi schedule with (repeatable): "
                        "'optimal' (energy-optimal fixed levels, the 3-speed mode), "
                        "'levels=SPEC' (fixed levels, e.g. climb=2405,cruise=82%%,"
                        "descent=82%%,reference=2405; 'levels' alone uses --levels), "
                        "'given' (the mission CSV's rpm column) or 'given=FILE.csv' (the rpm "
                        "column of a previous schedule CSV) or 'conventional=FILE.toml' (the "
                        "requirements' [conventional] levels) (default: none, --mode decides)")
    p.add_argument("--levels", default=None, metavar="SPEC",
                   help="fixed rpm levels NAME=RPM|PCT%%|OTHER_LEVEL [rpm or %% of the "
                        "reference rpm], comma separated, e.g. "
                        "takeoff=2725,climb=100%%,cruise=82%%,descent=82%%,hold=descent "
                        "(adds --baseline levels); steps map to levels by phase, the CSV's "
                        "rpm_level column overrides (default: not set, no levels baseline)")
    p.add_argument("--reference-rpm", type=number, default=None,
                   help="the rpm that level percentages refer to [rpm] (or reference=RPM in "
                        "SPEC) (default: not set, percentages then need reference= in SPEC)")
    p.add_argument("--baseline-past-tip-mach", action="store_true",
                   help="let a fixed-rpm baseline exceed the tip-Mach limit (flagged in the "
                        "outputs); by default such a level is refused")
    p.add_argument("--no-diagnostics", action="store_true",
                   help="skip the power map and schedule diagnostics (saves ~1-3 s)")
    p.add_argument("--nogo", default="auto",
                   help="no-go rpm bands: auto (computed from the propeller's Campbell "
                        "diagram, with the engine orders and margin of its operating block, "
                        "else 1,2,3,4,B,2B and 2 %%), none, or a nogo.json path")
    envelope = ("(default: the propeller file's operating block, else %s; the headline says "
                "which)")
    p.add_argument("--rpm-min", type=number, default=None,
                   help="lowest rotational speed [rpm] " + envelope % "800")
    p.add_argument("--rpm-max", type=number, default=None,
                   help="highest rotational speed [rpm] " + envelope % "3000")
    p.add_argument("--beta75-min-deg", type=number, default=None,
                   help="lowest blade angle at 75 %% radius [deg] (the CSV's beta75_deg) "
                        + envelope % "0")
    p.add_argument("--beta75-max-deg", type=number, default=None,
                   help="highest blade angle at 75 %% radius [deg] " + envelope % "75")
    for old in RENAMED_OPTIONS:
        p.add_argument(old, default=None, help=argparse.SUPPRESS)
    p.add_argument("--tip-mach-max", type=number, default=None,
                   help="helical tip Mach number limit [-] " + envelope % "0.8")
    p.add_argument("--max-rpm-step", type=number, default=None,
                   help="max rpm change between consecutive steps [rpm]")
    p.add_argument("--max-pitch-step", type=number, default=None,
                   help="max pitch change between consecutive steps [deg]")
    p.add_argument("--out", default=None,
                   help="output folder (default: next to the mission); with several missions "
                        "each gets DIR/<mission name>")
    p.add_argument("--powertrain", default=None, metavar="FILE",
                   help="powertrain TOML (motor + controller, or turboshaft + gearbox; "
                        "docs/guide/powertrain.md) or a bundled name (pw127_class, "
                        "e811_class, paper_turboshaft): its limits hold, every schedule "
                        "reports fuel or battery energy (default: none)")
    p.add_argument("--objective", choices=["shaft", "fuel", "electric"], default="shaft",
                   help="what the schedule minimises: shaft energy (the paper's), fuel mass "
                        "(turboshaft powertrain) or battery energy (electric) (default: shaft)")
    p.add_argument("--scheduler", default=None,
                   help="run missions on Dask: 'local' (a LocalCluster of --workers processes) "
                        "or a scheduler address tcp://HOST:PORT (default: in-process)")
    p.add_argument("--workers", type=positive_int, default=1,
                   help="worker processes for a batch of missions")
    p.add_argument("--summary-only", action="store_true",
                   help="for a batch (a fleet of missions): write only batch_summary.csv (one "
                        "row of totals per mission) and batch_totals.json in --out (or "
                        "batch_out beside the first mission), no per-mission folders or "
                        "figures")
    add_compressibility_option(p)
    add_plots_option(p)
    p.set_defaults(func=LazyRun("propsched.commands.schedule"))
