"""XFOIL cross-check of the NeuralFoil polars (``python scripts/build_polars.py --engine xfoil``).

Runs XFOIL (Drela, GPL; the Debian ``xfoil`` package) headless on the same resampled contour the
database stores and on the CST shape NeuralFoil evaluates, and tabulates the differences (see
``polars/README.md``, "XFOIL cross-check" and "Low-Reynolds-number quality"). Nothing XFOIL
computes goes into the database.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from build_polars import (
    ALPHA_DEG,
    PAPER_AIRFOILS,
    RE_VALUES,
    database_dir,
    kulfan_fit,
    neuralfoil_polars,
    parse_dat,
    resample,
    select_files,
)

XFOIL_ALPHA_RANGE = (-5.0, 15.0)
XFOIL_ALPHA_STEP = 0.5


def _xfoil_runner(workdir: Path) -> tuple[list[str], dict, bool]:
    """How to start XFOIL headless: (argv prefix, env, graphics_off).

    Debian's xfoil aborts without a display and, with graphics switched off, traps a floating
    point exception (gfortran FPE trapping).  Preferred: LD_PRELOAD a no-op
    ``_gfortran_set_fpe`` (needs gcc) and switch graphics off; fallback: xvfb-run.
    """
    xfoil = shutil.which("xfoil")
    if xfoil is None:
        raise SystemExit("xfoil not found (Debian: apt-get install -y xfoil xvfb)")
    env = dict(os.environ)
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc:
        src = workdir / "nofpe.c"
        lib = workdir / "libnofpe.so"
        src.write_text("void _gfortran_set_fpe(int v) { (void)v; }\n")
        r = subprocess.run([gcc, "-shared", "-fPIC", "-o", str(lib), str(src)], capture_output=True)
        if r.returncode == 0:
            env["LD_PRELOAD"] = str(lib)
            return [xfoil], env, True
    xvfb = shutil.which("xvfb-run")
    if xvfb:
        return [xvfb, "-a", xfoil], env, False
    raise SystemExit("xfoil needs either gcc (for the FPE shim) or xvfb-run")


def run_xfoil(coords: np.ndarray, re_: float, runner, workdir: Path,
              ncrit: float = 9.0) -> np.ndarray:
    """XFOIL viscous polar (alpha, cl, cd) for one Reynolds number and e^N transition setting
    ``ncrit`` (XFOIL's ``VPAR N``; 9 is its default), converged points only."""
    argv, env, graphics_off = runner
    run = Path(tempfile.mkdtemp(dir=workdir))
    np.savetxt(run / "af.dat", coords, fmt="%.7f", header="af", comments="")
    a0, a1 = XFOIL_ALPHA_RANGE
    cmds = []
    if graphics_off:
        cmds += ["PLOP", "G F", ""]
    cmds += [
        "LOAD af.dat",
        "PANE",
        "OPER",
        f"VISC {re_:.6g}",
        "VPAR",
        f"N {ncrit:g}",
        "",
        "ITER 100",
        "PACC",
        "pol.txt",
        "",
        f"ASEQ 0 {a1} {XFOIL_ALPHA_STEP}",
        "INIT",
        "ALFA 0",
        f"ASEQ {-XFOIL_ALPHA_STEP} {a0} {-XFOIL_ALPHA_STEP}",
        "PACC",
        "",
        "QUIT",
    ]
    try:
        subprocess.run(
            argv,
            input="\n".join(cmds) + "\n",
            text=True,
            cwd=run,
            env=env,
            capture_output=True,
            timeout=300,
        )
    except subprocess.TimeoutExpired:
        pass
    rows = []
    pol = run / "pol.txt"
    if pol.exists():
        for line in pol.read_text().splitlines():
            parts = line.split()
            if len(parts) >= 3:
                try:
                    rows.append([float(parts[0]), float(parts[1]), float(parts[2])])
                except ValueError:
                    continue
    shutil.rmtree(run, ignore_errors=True)
    if not rows:
        return np.zeros((0, 3))
    arr = np.array(rows)
    _, first = np.unique(np.round(arr[:, 0], 3), return_index=True)
    return arr[np.sort(first)][np.argsort(arr[np.sort(first), 0])]


def _in_range(xf: np.ndarray) -> np.ndarray:
    a = xf[:, 0]
    return xf[(a >= XFOIL_ALPHA_RANGE[0] - 1e-9) & (a <= XFOIL_ALPHA_RANGE[1] + 1e-9)]


def xfoil_check(match: str | None, out_dir: Path, model_size: str,
                re_values=RE_VALUES, prefix: str = "xfoil", ncrit: float = 9.0) -> None:
    """XFOIL vs NeuralFoil on the airfoils whose stem contains one of the comma-separated
    ``match`` texts (default: the paper's four) at ``re_values``, both at transition setting
    ``ncrit``; writes
    ``{prefix}_comparison.md/.json`` and ``{prefix}_polars.csv`` into ``out_dir``."""
    if match:
        files = sorted({f for m in match.split(",") for f in select_files(m.strip())})
    else:
        files = [database_dir() / f"{n}.dat" for n in PAPER_AIRFOILS]
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    raw_rows = []
    with tempfile.TemporaryDirectory() as td:
        workdir = Path(td)
        runner = _xfoil_runner(workdir)
        for f in files:
            _, raw = parse_dat(f)
            geo = resample(raw)
            kaf, _ = kulfan_fit(geo["coords"])
            cl_nf, cd_nf, conf_nf = neuralfoil_polars(kaf, model_size, re_values, ncrit)
            # the CST (Kulfan) shape NeuralFoil actually sees, to separate geometry-fit error
            # from network error
            cst_coords = kaf.to_airfoil(n_coordinates_per_side=120).coordinates
            for j, re_ in enumerate(re_values):
                xf = _in_range(run_xfoil(geo["coords"], float(re_), runner, workdir, ncrit))
                xc = _in_range(run_xfoil(cst_coords, float(re_), runner, workdir, ncrit))
                raw_rows += [[f.stem, "resampled", re_, *r] for r in xf]
                raw_rows += [[f.stem, "cst", re_, *r] for r in xc]
                row = {"airfoil": f.stem, "re": float(re_), "n_conv": len(xf)}
                if len(xc) >= 5:
                    row["dcl_mean_cst"] = float(
                        np.mean(np.abs(np.interp(xc[:, 0], ALPHA_DEG, cl_nf[j]) - xc[:, 1]))
                    )
                    row["dcd_rel_mean_cst"] = float(
                        np.mean(np.abs(np.interp(xc[:, 0], ALPHA_DEG, cd_nf[j]) / xc[:, 2] - 1))
                    )
                if len(xf) >= 5:
                    a = xf[:, 0]
                    cln = np.interp(a, ALPHA_DEG, cl_nf[j])
                    cdn = np.interp(a, ALPHA_DEG, cd_nf[j])
                    cfn = np.interp(a, ALPHA_DEG, conf_nf[j])
                    dcl = cln - xf[:, 1]
                    dcd = (cdn - xf[:, 2]) / xf[:, 2]
                    kx, kn = np.argmax(xf[:, 1] / xf[:, 2]), np.argmax(cln / cdn)
                    row.update(
                        alpha_lo=float(a.min()),
                        alpha_hi=float(a.max()),
                        dcl_mean=float(np.mean(np.abs(dcl))),
                        dcl_max=float(np.max(np.abs(dcl))),
                        dcd_rel_mean=float(np.mean(np.abs(dcd))),
                        dcd_rel_median=float(np.median(dcd)),
                        a_ld_xf=float(a[kx]),
                        a_ld_nf=float(a[kn]),
                        ld_xf=float(xf[kx, 1] / xf[kx, 2]),
                        ld_nf=float(cln[kn] / cdn[kn]),
                        clmax_xf=float(xf[:, 1].max()),
                        clmax_nf=float(cln.max()),
                        conf_mean=float(np.mean(cfn)),
                    )
                    if np.any(np.abs(a) < 1e-9):
                        row.update(cl0_xf=float(xf[np.argmin(np.abs(a)), 1]),
                                   cl0_nf=float(np.interp(0.0, ALPHA_DEG, cl_nf[j])))
                rows.append(row)
                print(_fmt_row(row), flush=True)
    with open(out_dir / f"{prefix}_polars.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["airfoil", "geometry", "re", "alpha_deg", "cl", "cd"])
        w.writerows(raw_rows)
    (out_dir / f"{prefix}_comparison.md").write_text(markdown_table(rows))
    (out_dir / f"{prefix}_comparison.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(f"wrote {out_dir / (prefix + '_comparison.md')}")


def _fmt_row(r: dict) -> str:
    if "dcl_mean" not in r:
        return f"{r['airfoil']:>12} Re={r['re']:.0e}  XFOIL converged points: {r['n_conv']}"
    cst = f"  vs CST-shape XFOIL |dcl| {r['dcl_mean_cst']:.3f}" if "dcl_mean_cst" in r else ""
    return (
        f"{r['airfoil']:>12} Re={r['re']:.0e} n={r['n_conv']:3d} "
        f"|dcl| mean {r['dcl_mean']:.3f} max {r['dcl_max']:.3f}  "
        f"|dcd|/cd {100 * r['dcd_rel_mean']:.0f}%  a_LDmax xf {r['a_ld_xf']:.1f} "
        f"nf {r['a_ld_nf']:.1f}  clmax xf {r['clmax_xf']:.2f} nf {r['clmax_nf']:.2f}{cst}"
    )


def markdown_table(rows: list[dict]) -> str:
    head = (
        "| airfoil | Re | XFOIL conv. pts (alpha range) | mean / max abs dcl | "
        "mean abs dcd/cd | median dcd/cd | alpha(L/D max) XFOIL / NF | "
        "(L/D)max XFOIL / NF | cl_max(-5..15) XFOIL / NF | mean NF conf. | "
        "vs XFOIL on CST shape: mean abs dcl, mean abs dcd/cd |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        cst = (
            f"{r['dcl_mean_cst']:.3f}, {100 * r['dcd_rel_mean_cst']:.0f} %"
            if "dcl_mean_cst" in r
            else "-"
        )
        if "dcl_mean" not in r:
            lines.append(
                f"| {r['airfoil']} | {r['re']:.0e} | {r['n_conv']} (no usable XFOIL "
                f"polar) | - | - | - | - | - | - | - | {cst} |"
            )
            continue
        lines.append(
            f"| {r['airfoil']} | {r['re']:.0e} "
            f"| {r['n_conv']} ({r['alpha_lo']:g}..{r['alpha_hi']:g}) "
            f"| {r['dcl_mean']:.3f} / {r['dcl_max']:.3f} | {100 * r['dcd_rel_mean']:.0f} % "
            f"| {100 * r['dcd_rel_median']:+.0f} % | {r['a_ld_xf']:.1f} / {r['a_ld_nf']:.1f} "
            f"| {r['ld_xf']:.0f} / {r['ld_nf']:.0f} | {r['clmax_xf']:.2f} / {r['clmax_nf']:.2f} "
            f"| {r['conf_mean']:.2f} | {cst} |"
        )
    return head + "\n".join(lines) + "\n"
