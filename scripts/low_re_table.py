"""Low-Reynolds-number table: database polars against XFOIL at the same transition setting.

    python scripts/low_re_table.py --xfoil polars/xfoil_ncrit6_polars.csv [--ncrit 6]

For every airfoil and Reynolds number of the XFOIL file (written by ``scripts/build_polars.py
--engine xfoil --ncrit N``; the ``resampled`` geometry, the contour the database stores) and the
bundled database of that Ncrit: cl at 0 deg, lift slope (least squares over -2..6 deg), cl_max
and minimum cd over the angles XFOIL converged on within -5..15 deg (cd over -4..8 deg), side
by side, as a Markdown table. NACA 4412 at Re 5e4 also gets the measured-propeller polar of
tests/data/props/naca4412_re5e4.csv (the CCBlade tutorial's).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from propsched.config import RunConfig, use
from propsched.errors import UserError
from propsched.polars import ALPHA_GRID_DEG, load_database

ROOT = Path(__file__).resolve().parents[1]
MEASURED = ROOT / "tests" / "data" / "props" / "naca4412_re5e4.csv"


def metrics(alpha_deg, cl, cd, lo: float = -5.0, hi: float = 15.0) -> dict:
    """cl0, slope /rad (-2..6 deg), cl_max (lo..hi), cd_min (-4..8 deg) of one polar."""
    alpha_deg, cl, cd = (np.asarray(v, float) for v in (alpha_deg, cl, cd))
    fit = (alpha_deg >= -2.0) & (alpha_deg <= 6.0)
    slope = np.polyfit(np.radians(alpha_deg[fit]), cl[fit], 1)[0]
    inside = (alpha_deg >= lo) & (alpha_deg <= hi)
    drag = (alpha_deg >= -4.0) & (alpha_deg <= 8.0)
    return {"cl0": float(np.interp(0.0, alpha_deg, cl)), "slope": float(slope),
            "cl_max": float(cl[inside].max()), "cd_min": float(cd[drag].min())}


def table(xfoil_csv: Path, ncrit: float) -> str:
    xf = pd.read_csv(xfoil_csv)
    xf = xf[xf.geometry == "resampled"]
    with use(RunConfig(ncrit=ncrit)):
        db = load_database()
    lines = ["| airfoil | Re | source | cl0 | slope /rad | cl_max | cd_min |",
             "|---|---|---|---|---|---|---|"]
    for (name, re_), pol in xf.groupby(["airfoil", "re"], sort=False):
        pol = pol.sort_values("alpha_deg")
        lo, hi = pol.alpha_deg.min(), pol.alpha_deg.max()
        try:
            p = db.polar(db.polar_index(name, re_))
        except UserError:  # e.g. rejected by the build (too thin): XFOIL only, no row
            continue
        rows = [(f"XFOIL Ncrit {ncrit:g}", metrics(pol.alpha_deg, pol.cl, pol.cd)),
                (f"database Ncrit {db.ncrit:g}", metrics(ALPHA_GRID_DEG, p.cl, p.cd, lo, hi))]
        if name == "naca4412" and re_ == 5e4:
            m = pd.read_csv(MEASURED, comment="#")
            rows.append(("measured-propeller polar", metrics(m.alpha_deg, m.cl, m.cd, lo, hi)))
        for label, v in rows:
            lines.append(f"| {name} | {re_:.0e} | {label} (alpha {lo:g}..{hi:g}) | "
                         f"{v['cl0']:.3f} | {v['slope']:.2f} | {v['cl_max']:.2f} | "
                         f"{v['cd_min']:.4f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--xfoil", type=Path, required=True, help="XFOIL polars CSV")
    ap.add_argument("--ncrit", type=float, default=6.0, help="bundled database (default 6)")
    args = ap.parse_args()
    print(table(args.xfoil, args.ncrit))


if __name__ == "__main__":
    main()
