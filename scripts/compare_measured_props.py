"""CT and CP of measured propellers (UIUC wind-tunnel sweeps) against the BEM with the shipped
polar database and with the measured-propeller polar, as RMS errors of the mean measured value.

    python scripts/compare_measured_props.py [--ncrit-db N=FILE ...] [--csv OUT.csv]

Propellers: the APC Thin Electric 10x5 at 5400 rpm (tests/data/bem/apc_thin_electric_10x5:
UIUC geometry and sweep; NACA 4412 polar of the CCBlade tutorial, Re 5e4, as the "measured
polar"). Each row of the table is one polar source: ``measured polar`` (the CSV, one Re),
``database`` (the bundled Ncrit 9 database, each element at its own Reynolds number: the
default), ``database, station Re`` (the paper's fixed station Re, 5e4) and one row per
``--ncrit-db`` file (a database built by ``scripts/build_polars.py --ncrit N``). Mach-0 polars
throughout (tip Mach 0.21 at 5400 rpm).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from propsched.bem import LossModel, Operating, Rotor, analyze
from propsched.config import RunConfig, use
from propsched.geometry import AirfoilStation, load_propeller

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
#: measured propellers: (name, propeller JSON with the measured polar, sweep CSV, rpm)
PROPELLERS = (("APC Thin Electric 10x5", DATA / "props" / "apc_10x5.json",
               DATA / "bem" / "apc_thin_electric_10x5" / "uiuc_perf_5400rpm.csv", 5400.0),)


def rms_errors(prop, sweep: pd.DataFrame, rpm: float, config: RunConfig) -> tuple[float, float]:
    """(CT, CP) RMS error over the sweep, each relative to the mean measured value."""
    with use(config):
        rotor = Rotor.from_propellers([prop])
        n = rpm / 60.0
        v = sweep.J.to_numpy() * n * prop.diameter_m
        res = analyze(rotor, Operating.flight(v, rpm, 0.0), 0.0, LossModel())
    ct = np.sqrt(np.mean((res.CT[0] - sweep.CT) ** 2)) / np.mean(sweep.CT)
    cp = np.sqrt(np.mean((res.CP[0] - sweep.CP) ** 2)) / np.mean(sweep.CP)
    return float(ct), float(cp)


def with_database_airfoil(prop, airfoil: str, re: float | None):
    """``prop`` with every station a database airfoil (and station Re ``re``)."""
    from dataclasses import replace

    return replace(prop, stations=tuple(AirfoilStation(s.r_over_R, airfoil=airfoil, re=re)
                                        for s in prop.stations))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ncrit-db", action="append", default=[], metavar="N=FILE",
                    help="a polar database built at Ncrit N (repeatable)")
    ap.add_argument("--csv", type=Path, default=None, help="write the table here")
    args = ap.parse_args()
    off = RunConfig(compressibility="off")
    rows = []
    for name, path, sweep_csv, rpm in PROPELLERS:
        sweep = pd.read_csv(sweep_csv)
        measured = load_propeller(path)
        ref = rms_errors(measured, sweep, rpm, off.replace(reynolds="station"))
        rows.append((name, "measured polar (NACA 4412, Re 5e4)", *ref))
        db_prop = with_database_airfoil(measured, "naca4412", 5e4)
        rows.append((name, "database Ncrit 9, flight Re (default)",
                     *rms_errors(db_prop, sweep, rpm, off)))
        rows.append((name, "database Ncrit 9, station Re 5e4",
                     *rms_errors(db_prop, sweep, rpm, off.replace(reynolds="station"))))
        for spec in args.ncrit_db:
            ncrit, _, file = spec.partition("=")
            cfg = off.replace(polars=file)
            rows.append((name, f"database Ncrit {ncrit}, flight Re",
                         *rms_errors(db_prop, sweep, rpm, cfg)))
    table = pd.DataFrame(rows, columns=["propeller", "polars", "CT_rms", "CP_rms"])
    ref = table.groupby("propeller").CT_rms.transform("first")
    table["CT_vs_measured_polar"] = table.CT_rms / ref
    table["CP_vs_measured_polar"] = table.CP_rms / table.groupby("propeller").CP_rms.transform(
        "first")
    with pd.option_context("display.width", 160, "display.float_format", "{:.4f}".format):
        print(table.to_string(index=False))
    if args.csv is not None:
        table.to_csv(args.csv, index=False)


if __name__ == "__main__":
    main()
