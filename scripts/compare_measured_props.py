"""CT and CP of measured propellers (UIUC wind-tunnel sweeps) against the BEM with the shipped
polar databases and with the measured-propeller polar, as RMS errors of the mean measured value.

    python scripts/compare_measured_props.py [--ncrit-db N=FILE ...] [--polar-csv LABEL=FILE ...]
        [--csv OUT.csv]

Propellers (:data:`PROPELLERS`): the APC Thin Electric 10x5 at 5400 rpm (tests/data/bem/
apc_thin_electric_10x5, the CCBlade.jl tutorial's case) and the APC Thin Electric 9x4.5, 9x6,
11x7 and 11x10 at two rpm each (tests/data/bem/uiuc_apc: UIUC geometry and sweeps). Their
section airfoil is not published; all are modelled with NACA 4412 sections, hub at 0.10 R.

Each row is one polar source, every element at its own Reynolds number unless said otherwise:
``measured polar`` (the NACA 4412 polar of the CCBlade tutorial, one Re 5e4:
tests/data/props/naca4412_re5e4.csv), ``database (default)`` (the run defaults: the bundled
Ncrit-6 database), ``database Ncrit 9`` (the bundled low-turbulence database), ``database
Ncrit 9, station Re 5e4`` (the rule before issue 22) and one row per ``--ncrit-db`` file (a
database built by ``scripts/build_polars.py --ncrit N``). Default compressibility
(Karman-Tsien; tip Mach 0.13-0.25 here) throughout. The ``bar`` column says whether CT and
CP RMS are both within 1.5x those of the measured polar (the issue's bar).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from propsched.bem import LossModel, Operating, Rotor, analyze
from propsched.config import RunConfig, use
from propsched.geometry import AirfoilStation, load_propeller, propeller_from_json

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
UIUC = DATA / "bem" / "uiuc_apc"
INCH = 0.0254
#: the measured-propeller polar (NACA 4412, Re 5e4) and its thickness
MEASURED_POLAR = DATA / "props" / "naca4412_re5e4.csv"
#: the issue's bar: shipped-database RMS error at most this times the measured-polar one
BAR = 1.5


@dataclass(frozen=True)
class MeasuredSweep:
    """One UIUC sweep: the propeller (JSON file, or UIUC geometry file and diameter), the
    measured J, CT, CP file and its rpm."""

    name: str
    sweep: Path
    rpm: float
    propeller_json: Path | None = None
    uiuc_geometry: Path | None = None
    diameter_in: float | None = None

    def propeller(self):
        """The propeller with the measured polar at every station."""
        if self.propeller_json is not None:
            return load_propeller(self.propeller_json)
        return uiuc_propeller(self.uiuc_geometry, self.diameter_in, self.name)

    def measurements(self) -> pd.DataFrame:
        """J, CT, CP of the sweep (CSV, or the UIUC whitespace table)."""
        if self.sweep.suffix == ".csv":
            return pd.read_csv(self.sweep)
        return pd.read_csv(self.sweep, sep=r"\s+")


def uiuc_propeller(geometry: Path, diameter_in: float, name: str):
    """A 2-blade propeller from a UIUC geometry file (r/R, c/R, beta deg), NACA 4412 measured
    polar at every station, hub at 0.10 R (as the CCBlade tutorial's 10x5)."""
    geom = pd.read_csv(geometry, sep=r"\s+")
    radius = 0.5 * diameter_in * INCH
    station = {"polar_csv": MEASURED_POLAR.name, "thickness": 0.12}
    data = {
        "format": "propsched.propeller", "format_version": 1,
        "name": name.lower().replace(" ", "-"), "diameter_m": diameter_in * INCH,
        "hub_ratio": 0.1, "blades": 2,
        "stations": [{"r_over_R": 0.15, **station}, {"r_over_R": 1.0, **station}],
        "sections": {"r_over_R": geom["r/R"].tolist(),
                     "chord_m": (geom["c/R"] * radius).tolist(),
                     "twist_deg": geom["beta"].tolist()},
    }
    return propeller_from_json(data, where=str(geometry), base_dir=str(MEASURED_POLAR.parent))


def _uiuc(name: str, stem: str, diameter_in: float, runs: tuple[str, ...]):
    return tuple(MeasuredSweep(name, UIUC / f"{stem}_{run}.txt", float(run.split("_")[1]),
                               uiuc_geometry=UIUC / f"{stem}_geom.txt", diameter_in=diameter_in)
                 for run in runs)


#: every measured sweep compared
PROPELLERS = (
    MeasuredSweep("APC Thin Electric 10x5", DATA / "bem" / "apc_thin_electric_10x5" /
                  "uiuc_perf_5400rpm.csv", 5400.0, propeller_json=DATA / "props" /
                  "apc_10x5.json"),
    *_uiuc("APC Thin Electric 9x4.5", "apce_9x45", 9.0, ("rd0996_4002", "jb0998_6018")),
    *_uiuc("APC Thin Electric 9x6", "apce_9x6", 9.0, ("rd0988_4003", "rd0991_6038")),
    *_uiuc("APC Thin Electric 11x7", "apce_11x7", 11.0, ("kt0535_3003", "kt0539_4997")),
    *_uiuc("APC Thin Electric 11x10", "apce_11x10", 11.0, ("kt0511_3006", "kt0463_5007")),
)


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
    return replace(prop, stations=tuple(AirfoilStation(s.r_over_R, airfoil=airfoil, re=re)
                                        for s in prop.stations))


def with_polar_csv(prop, path: Path, re: float | None = None, thickness: float = 0.12):
    """``prop`` with every station the polar CSV ``path`` (station Re ``re``, for the
    ``station`` Reynolds rule; NACA 4412 t/c by default)."""
    return replace(prop, stations=tuple(
        AirfoilStation(s.r_over_R, re=re, polar_csv=str(Path(path).resolve()),
                       thickness=thickness) for s in prop.stations))


def sweep_rows(case: MeasuredSweep, ncrit_dbs=(), polar_csvs=()) -> list[tuple]:
    """(propeller, rpm, polars, CT RMS, CP RMS) of every polar source for one sweep."""
    sweep = case.measurements()
    measured = case.propeller()
    db_prop = with_database_airfoil(measured, "naca4412", 5e4)
    default = RunConfig()
    sources = [("measured polar (NACA 4412, Re 5e4)", measured,
                default.replace(reynolds="station")),
               ("database (default: Ncrit 6)", db_prop, default),
               ("database Ncrit 9", db_prop, default.replace(ncrit=9.0)),
               ("database Ncrit 9, station Re 5e4", db_prop,
                default.replace(ncrit=9.0, reynolds="station")),
               ("database Ncrit 6, station Re 5e4", db_prop,
                default.replace(ncrit=6.0, reynolds="station"))]
    sources += [(f"database Ncrit {n}", db_prop, default.replace(polars=str(f)))
                for n, f in ncrit_dbs]
    sources += [(f"CSV {label}", with_polar_csv(measured, f), default)
                for label, f in polar_csvs]
    return [(case.name, case.rpm, label, *rms_errors(prop, sweep, case.rpm, cfg))
            for label, prop, cfg in sources]


def comparison_table(ncrit_dbs=(), polar_csvs=()) -> pd.DataFrame:
    """Every sweep x polar source, with the ratios to the measured-polar error and the bar."""
    rows = [r for case in PROPELLERS for r in sweep_rows(case, ncrit_dbs, polar_csvs)]
    table = pd.DataFrame(rows, columns=["propeller", "rpm", "polars", "CT_rms", "CP_rms"])
    first = table.groupby(["propeller", "rpm"])
    table["CT_ratio"] = table.CT_rms / first.CT_rms.transform("first")
    table["CP_ratio"] = table.CP_rms / first.CP_rms.transform("first")
    table["bar"] = (table.CT_ratio <= BAR) & (table.CP_ratio <= BAR)
    return table


def summary_table(table: pd.DataFrame) -> pd.DataFrame:
    """One row per sweep: measured-polar, default and best-Ncrit CT/CP RMS (best: the
    smallest CT + CP RMS among the database rows at flight Re), and the bar at the default."""
    out = []
    for (name, rpm), rows in table.groupby(["propeller", "rpm"], sort=False):
        ref = rows.iloc[0]
        dflt = rows[rows.polars.str.startswith("database (default")].iloc[0]
        flight = rows[rows.polars.str.startswith("database") & ~rows.polars.str.contains(
            "station")]
        best = flight.loc[(flight.CT_rms + flight.CP_rms).idxmin()]
        ncrit = "6" if best.polars.startswith("database (default") else best.polars.split()[-1]
        out.append((name, rpm, ref.CT_rms, ref.CP_rms, dflt.CT_rms, dflt.CP_rms,
                    dflt.CT_ratio, dflt.CP_ratio, bool(dflt.bar), ncrit, best.CT_rms,
                    best.CP_rms))
    return pd.DataFrame(out, columns=[
        "propeller", "rpm", "measured_CT", "measured_CP", "default_CT", "default_CP",
        "default_CT_ratio", "default_CP_ratio", "default_bar", "best_ncrit", "best_CT",
        "best_CP"])


def source_table(table: pd.DataFrame) -> pd.DataFrame:
    """One row per polar source over all sweeps: mean CT and CP RMS, mean ratios to the
    measured-polar error, and on how many sweeps it meets the bar."""
    g = table.groupby("polars", sort=False)
    return pd.DataFrame({"mean_CT_rms": g.CT_rms.mean(), "mean_CP_rms": g.CP_rms.mean(),
                         "mean_CT_ratio": g.CT_ratio.mean(), "mean_CP_ratio": g.CP_ratio.mean(),
                         "sweeps_meeting_bar": g.bar.sum(), "sweeps": g.bar.size()})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ncrit-db", action="append", default=[], metavar="N=FILE",
                    help="a polar database built at Ncrit N (repeatable)")
    ap.add_argument("--polar-csv", action="append", default=[], metavar="LABEL=FILE",
                    help="a multi-Re polar CSV flown at every station (repeatable)")
    ap.add_argument("--csv", type=Path, default=None, help="write the table here")
    args = ap.parse_args()
    dbs = [tuple(spec.split("=", 1)) for spec in args.ncrit_db]
    csvs = [tuple(spec.split("=", 1)) for spec in args.polar_csv]
    table = comparison_table(dbs, csvs)
    with pd.option_context("display.width", 200, "display.max_rows", 500,
                           "display.float_format", "{:.4f}".format):
        print(table.to_string(index=False))
        print()
        print(summary_table(table).to_string(index=False))
        print()
        print(source_table(table).to_string())
    if args.csv is not None:
        table.to_csv(args.csv, index=False)


if __name__ == "__main__":
    main()
