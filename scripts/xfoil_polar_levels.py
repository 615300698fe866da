"""XFOIL polars of one database airfoil at many Reynolds numbers, as a propeller polar CSV.

    python scripts/xfoil_polar_levels.py --airfoil naca4412 --ncrit 6 --out FILE.csv
        [--re 2e4,3e4,...]

XFOIL 6.99 (Debian ``xfoil``; nothing XFOIL computes goes into the shipped database) on the
resampled contour the database stores, alpha -8..22 deg in 0.5 deg steps, at each Re; the
converged range around 0 deg is kept and extended with the database build's own post-stall
model (``build_polars.post_stall``: Viterna-Corrigan anchored at the converged edges), on the
database's alpha grid. The CSV (columns Re, alpha_deg, cl, cd) is a multi-Re polar that a
propeller file's ``polar_csv`` accepts, so the BEM flies it with every element at its own Re
exactly as it flies the database (``scripts/compare_measured_props.py --polar-csv``): the
surrogate-free reference for the measured-propeller comparison (docs/validation/measured.md).
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from pathlib import Path

import numpy as np
import polar_xfoil
from build_polars import ALPHA_DEG, database_dir, parse_dat, post_stall, resample

#: Re levels: the database's below 2e5 and the steps between them where small propellers sit
DEFAULT_RE = (2e4, 3e4, 4e4, 5e4, 6e4, 7e4, 8e4, 1e5, 1.5e5, 2e5)
ALPHA_RANGE_DEG = (-8.0, 22.0)
STEP_GAP_DEG = 1.01  # a gap wider than two steps ends the converged range


def converged_range(alpha: np.ndarray) -> tuple[int, int]:
    """Indices of the contiguous converged angles around 0 deg."""
    lo = hi = int(np.argmin(np.abs(alpha)))
    while hi + 1 < alpha.size and alpha[hi + 1] - alpha[hi] <= STEP_GAP_DEG:
        hi += 1
    while lo > 0 and alpha[lo] - alpha[lo - 1] <= STEP_GAP_DEG:
        lo -= 1
    return lo, hi


def on_database_grid(polar: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(cl, cd) of one XFOIL polar (alpha deg, cl, cd rows) on the database grid: XFOIL over
    its converged range, the build's post-stall model outside; and that range."""
    lo, hi = converged_range(polar[:, 0])
    a, cl, cd = (polar[lo:hi + 1, k] for k in range(3))
    i_lo = int(np.searchsorted(ALPHA_DEG, a[0] - 1e-9))
    i_hi = int(np.searchsorted(ALPHA_DEG, a[-1] + 1e-9)) - 1
    cl_g, cd_g = post_stall(np.interp(ALPHA_DEG, a, cl), np.interp(ALPHA_DEG, a, cd), i_lo, i_hi)
    return cl_g, cd_g, float(ALPHA_DEG[i_lo]), float(ALPHA_DEG[i_hi])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--airfoil", default="naca4412", help="database airfoil (file stem)")
    ap.add_argument("--ncrit", type=float, default=6.0, help="XFOIL e^N transition setting")
    ap.add_argument("--re", default=",".join(f"{r:g}" for r in DEFAULT_RE),
                    help="comma-separated Reynolds numbers")
    ap.add_argument("--out", type=Path, required=True, help="the polar CSV to write")
    args = ap.parse_args()
    polar_xfoil.XFOIL_ALPHA_RANGE = ALPHA_RANGE_DEG
    _, raw = parse_dat(database_dir() / f"{args.airfoil}.dat")
    coords = resample(raw)["coords"]
    rows = []
    with tempfile.TemporaryDirectory() as td:
        runner = polar_xfoil._xfoil_runner(Path(td))
        for re_ in (float(r) for r in args.re.split(",")):
            polar = polar_xfoil.run_xfoil(coords, re_, runner, Path(td), args.ncrit)
            if len(polar) < 10:
                raise SystemExit(f"XFOIL converged on {len(polar)} angles at Re {re_:g}")
            cl, cd, a_lo, a_hi = on_database_grid(polar)
            print(f"Re {re_:8.0f}: XFOIL converged {a_lo:g}..{a_hi:g} deg", flush=True)
            rows += [(re_, a, c, d) for a, c, d in zip(ALPHA_DEG, cl, cd, strict=True)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    with open(tmp, "w", newline="") as fh:
        fh.write(f"# {args.airfoil}, XFOIL 6.99 Ncrit {args.ncrit:g}, resampled database "
                 "contour; post-stall: build_polars.post_stall (scripts/xfoil_polar_levels.py)\n")
        w = csv.writer(fh)
        w.writerow(["Re", "alpha_deg", "cl", "cd"])
        w.writerows((f"{r:g}", f"{a:g}", f"{c:.5f}", f"{d:.6f}") for r, a, c, d in rows)
    tmp.replace(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
