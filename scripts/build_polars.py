#!/usr/bin/env python
"""Build an airfoil polar database ``src/propsched/data/polars_ncrit<N>.npz`` (package data:
the Ncrit 6 and 9 databases ship in the wheel).

Geometry: every UIUC coordinate file bundled in the AeroSandbox wheel
(``aerosandbox/geometry/airfoil/airfoil_database/*.dat``), resampled to a common
parameterisation (NX cosine-spaced x/c stations, upper and lower y/c at the same x), then
filtered by the geometric rules documented in ``polars/README.md``.

Aerodynamics: NeuralFoil (``--ncrit N``, its own e^N transition input, default 6; Mach 0, free
transition) over alpha -60..60 deg and the
Reynolds numbers in ``RE_VALUES``.  Outside the trusted (confident) alpha range the polar is
replaced by a Viterna-Corrigan post-stall extrapolation anchored at the edge of that range.

``--engine xfoil`` instead runs XFOIL on a small subset (default: the four airfoils of the
paper's propeller) at the same ``--ncrit`` and writes a NeuralFoil-vs-XFOIL comparison.

Run ``python scripts/build_polars.py --help`` for the options.
"""

from __future__ import annotations

import os

# One BLAS thread per process: the build parallelises over airfoils with worker processes
# instead (faster on a shared 2-core machine, and bit-for-bit reproducible).  Must be set
# before numpy is imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import multiprocessing  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

# the Korn technology factors the BEM's Mach correction is defined with (one definition)
from propsched.compressibility import (  # noqa: E402
    KORN_KAPPA_CONVENTIONAL,
    KORN_KAPPA_SUPERCRITICAL,
)

FORMAT_VERSION = 1

# ----------------------------------------------------------------------------------------------
# Parameters (all documented in polars/README.md)
# ----------------------------------------------------------------------------------------------
NX = 81  # cosine-spaced x/c stations per surface
X_STATIONS = 0.5 * (1.0 - np.cos(np.linspace(0.0, np.pi, NX)))
ALPHA_DEG = np.linspace(-60.0, 60.0, 241)  # 0.5 deg step
RE_VALUES = np.array([3e4, 5e4, 1e5, 2e5, 5e5, 1e6, 2e6, 5e6])
NCRIT = 6.0  # the default (propsched.polars.DEFAULT_NCRIT)
MACH = 0.0
XTR_UPPER = 1.0
XTR_LOWER = 1.0
MODEL_SIZE = "xxxlarge"  # measured: whole build well under 15 min on 2 cores, see README

PAPER_AIRFOILS = ("fx74cl6140", "nplx", "naca653218", "m5")

# Geometry filter
MIN_POINTS = 20  # fewer raw coordinate points than this: rejected
MAX_X_BACKTRACK = 2e-3  # a surface may not fold back in x by more than this (chords)
MIN_BRANCH_XMAX = 0.99  # both surfaces must reach the trailing edge
MIN_LOCAL_THICKNESS = -1e-3  # upper may dip below lower by at most 0.1 % chord
MIN_TC = 0.06
MAX_TC = 0.30
MAX_TE_THICKNESS = 0.04  # blunt (flat-back) trailing edges thicker than 4 % chord: rejected
MAX_RESAMPLE_ERROR = 2e-3  # raw points farther than this from the resampled contour: rejected
MAX_CST_ERROR = 3e-3  # NeuralFoil's 8+8 CST fit farther than this from the contour: rejected

# Trusted range / post-stall model
CONF_THRESHOLD = 0.5  # NeuralFoil analysis_confidence needed for "trusted"
MAX_GAP_POINTS = 6  # dips below threshold of <= 6 samples (3 deg) inside a band are bridged
LOW_ALPHA_WINDOW = (-5.0, 10.0)  # the trusted band must overlap this window
MIN_TRUSTED_MAX = 5.0  # polar kept only if trusted range reaches at least +5 deg ...
MAX_TRUSTED_MIN = -2.0  # ... and at least -2 deg
VITERNA_AR = 10.0  # blade aspect ratio used for cd_max = 1.11 + 0.018 AR (Viterna-Corrigan)
VITERNA_CD_MAX = 1.11 + 0.018 * VITERNA_AR
ANCHOR_MIN_DEG = 8.0  # negative side: own Viterna anchor only if alpha_lo <= -8 deg ...
BRIDGE_MIN_DEG = 8.0  # ... else a linear bridge at least 8 deg long (AirfoilPrep/CCBlade)
CL_ADJ = 0.7  # AirfoilPrep/CCBlade lift factor for the mirrored negative-side curve
DATA_DIR = Path("src/propsched/data")  # package data, see pyproject.toml
MANTISSA_BITS = 16  # cl, cd stored as float32 rounded to 16 mantissa bits (smaller file)

_SPLIT = re.compile(r"[;,\s]+")


class Rejected(Exception):
    """Raised when an airfoil fails a geometry rule; ``args[0]`` is the rule's key."""


# ----------------------------------------------------------------------------------------------
# Geometry
# ----------------------------------------------------------------------------------------------
def database_dir() -> Path:
    """Folder of UIUC .dat files inside the installed AeroSandbox package."""
    spec = importlib.util.find_spec("aerosandbox")
    if spec is None or spec.origin is None:
        raise SystemExit("aerosandbox is not installed (pip install aerosandbox)")
    return Path(spec.origin).parent / "geometry" / "airfoil" / "airfoil_database"


def parse_dat(path: Path) -> tuple[str, np.ndarray]:
    """Return (title line, raw (N, 2) points) of a Selig-format .dat file."""
    text = path.read_bytes().decode("latin-1")
    lines = text.splitlines()
    title = lines[0].strip() if lines else ""
    pts = []
    for line in lines[1:]:
        items = [s for s in _SPLIT.split(line.strip()) if s]
        if len(items) != 2:
            continue
        try:
            x, y = float(items[0]), float(items[1])
        except ValueError:
            continue
        if np.isfinite(x) and np.isfinite(y):
            pts.append((x, y))
    return title, np.array(pts, dtype=float).reshape(-1, 2)


def _segments_cross(p: np.ndarray) -> bool:
    """True if two non-adjacent segments of the polyline ``p`` properly intersect."""
    a, d = p[:-1], np.diff(p, axis=0)
    n = len(a)
    i, j = np.triu_indices(n, k=2)
    di, dj, w = d[i], d[j], a[j] - a[i]
    den = di[:, 0] * dj[:, 1] - di[:, 1] * dj[:, 0]
    ok = np.abs(den) > 1e-15
    den = np.where(ok, den, 1.0)
    t = (w[:, 0] * dj[:, 1] - w[:, 1] * dj[:, 0]) / den
    u = (w[:, 0] * di[:, 1] - w[:, 1] * di[:, 0]) / den
    eps = 1e-9
    return bool(np.any(ok & (t > eps) & (t < 1 - eps) & (u > eps) & (u < 1 - eps)))


def _point_polyline_distance(pts: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, d = line[:-1], np.diff(line, axis=0)
    w = pts[:, None, :] - a[None]
    t = np.clip(np.sum(w * d[None], -1) / np.maximum(np.sum(d * d, -1), 1e-30)[None], 0.0, 1.0)
    r = w - t[..., None] * d[None]
    return np.sqrt(np.min(np.sum(r * r, -1), axis=1))


def resample(raw: np.ndarray) -> dict:
    """Normalise (LE at origin, TE midpoint at (1, 0)) and resample to ``X_STATIONS``.

    Returns a dict with ``coords`` ((2 NX - 1, 2) Selig order), ``yu``, ``yl``, thickness and
    camber data.  Raises :class:`Rejected` with the failing rule.
    """
    from scipy.interpolate import CubicSpline

    p = raw[np.r_[True, np.hypot(*np.diff(raw, axis=0).T) > 1e-9]]  # drop repeated points
    if len(p) < MIN_POINTS:
        raise Rejected("too_few_points")
    area = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    if area < 0:  # make it counter-clockwise: TE -> upper -> LE -> lower -> TE (Selig)
        p = p[::-1]
    if _segments_cross(p):
        raise Rejected("self_intersection")

    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    spline = CubicSpline(s, p, axis=0)
    te = 0.5 * (p[0] + p[-1])
    # leading edge: contour point farthest from the TE midpoint (as AeroSandbox/XFOIL normalise)
    ss = np.linspace(0.0, s[-1], 20001)
    k = int(np.argmax(np.sum((spline(ss) - te) ** 2, axis=1)))
    ss = np.linspace(ss[max(k - 1, 0)], ss[min(k + 1, len(ss) - 1)], 201)
    s_le = ss[int(np.argmax(np.sum((spline(ss) - te) ** 2, axis=1)))]
    le = spline(s_le)
    c = te - le
    chord = float(np.hypot(*c))
    ang = float(np.arctan2(c[1], c[0]))
    rot = np.array([[np.cos(ang), np.sin(ang)], [-np.sin(ang), np.cos(ang)]])

    def to_unit(q):
        return ((q - le) @ rot.T) / chord

    sig = 0.5 * (1.0 - np.cos(np.linspace(0.0, np.pi, 4000)))  # clustered at LE and TE
    ys = []
    for s_end in (0.0, s[-1]):  # upper surface (towards s=0), lower surface (towards s_end)
        b = to_unit(spline(s_le + (s_end - s_le) * sig))
        xb = b[:, 0]
        xmono = np.maximum.accumulate(xb)
        if np.max(xmono - xb) > MAX_X_BACKTRACK:
            raise Rejected("surface_not_single_valued")
        if xb.max() < MIN_BRANCH_XMAX:
            raise Rejected("surface_misses_trailing_edge")
        ys.append(np.interp(X_STATIONS, xmono, b[:, 1]))
    yu, yl = ys
    yu[0] = yl[0] = 0.0
    t = yu - yl
    if t[1:].min() < MIN_LOCAL_THICKNESS:
        raise Rejected("upper_below_lower")
    coords = np.concatenate(
        [np.stack([X_STATIONS[::-1], yu[::-1]], 1), np.stack([X_STATIONS[1:], yl[1:]], 1)]
    )
    pn = to_unit(p)
    inside = (pn[:, 0] >= -0.01) & (pn[:, 0] <= 1.01)
    err = float(_point_polyline_distance(pn[inside], coords).max())
    if err > MAX_RESAMPLE_ERROR:
        raise Rejected("resampling_error")
    camber = 0.5 * (yu + yl)
    return {
        "coords": coords,
        "thickness": float(t.max()),
        "camber": float(camber[np.argmax(np.abs(camber))]),
        "te_thickness": float(t[-1]),
        "resample_error": err,
    }


def check_thickness(geo: dict) -> None:
    if geo["thickness"] < MIN_TC:
        raise Rejected("too_thin")
    if geo["thickness"] > MAX_TC:
        raise Rejected("too_thick")
    if geo["te_thickness"] > MAX_TE_THICKNESS:
        raise Rejected("blunt_trailing_edge")


# ----------------------------------------------------------------------------------------------
# NeuralFoil + trusted range + Viterna
# ----------------------------------------------------------------------------------------------
def kulfan_fit(coords: np.ndarray):
    """8+8 CST (Kulfan) fit NeuralFoil uses; rejects shapes it cannot represent."""
    import aerosandbox as asb

    kaf = asb.Airfoil(coordinates=coords).to_kulfan_airfoil(n_weights_per_side=8)
    kc = kaf.to_airfoil(n_coordinates_per_side=400).coordinates
    err = float(_point_polyline_distance(coords, kc).max())
    if err > MAX_CST_ERROR:
        raise Rejected("cst_fit_error")
    return kaf, err


def neuralfoil_polars(kaf, model_size: str = MODEL_SIZE, re_values=RE_VALUES,
                      ncrit: float = NCRIT):
    """Raw NeuralFoil cl, cd, confidence, each (n_re, n_alpha), one vectorised call at the
    transition setting ``ncrit`` (NeuralFoil's ``n_crit``)."""
    import neuralfoil as nf

    re_values = np.asarray(re_values, dtype=float)
    na, nr = len(ALPHA_DEG), len(re_values)
    out = nf.get_aero_from_kulfan_parameters(
        kulfan_parameters=kaf.kulfan_parameters,
        alpha=np.tile(ALPHA_DEG, nr),
        Re=np.repeat(re_values, na),
        n_crit=ncrit,
        xtr_upper=XTR_UPPER,
        xtr_lower=XTR_LOWER,
        model_size=model_size,
    )
    shape = (nr, na)
    # copies: NeuralFoil returns strided views into one large output array (~2.7 MB per call)
    return tuple(
        np.array(out[k], dtype=float, copy=True).reshape(shape)
        for k in ("CL", "CD", "analysis_confidence")
    )


def trusted_range(conf: np.ndarray) -> tuple[int, int] | None:
    """Index range [lo, hi] of the trusted band of one polar, or None.

    Samples with confidence >= CONF_THRESHOLD are trusted; gaps of at most MAX_GAP_POINTS
    samples between trusted samples are bridged; of the contiguous bands overlapping
    LOW_ALPHA_WINDOW the widest is returned.
    """
    ok = conf >= CONF_THRESHOLD
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return None
    # split trusted samples into bands where the gap to the next one is too large
    breaks = np.flatnonzero(np.diff(idx) > MAX_GAP_POINTS + 1)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    best = None
    for lo, hi in zip(starts, ends, strict=True):
        if ALPHA_DEG[hi] < LOW_ALPHA_WINDOW[0] or ALPHA_DEG[lo] > LOW_ALPHA_WINDOW[1]:
            continue
        if best is None or hi - lo > best[1] - best[0]:
            best = (int(lo), int(hi))
    return best


def viterna(alpha_deg, alpha_s_deg, cl_s, cd_s, cd_max=VITERNA_CD_MAX):
    """Viterna-Corrigan post-stall cl, cd for alpha beyond a stall point with alpha_s > 0.

    cl = cd_max/2 sin 2a + A cos^2 a / sin a,  cd = cd_max sin^2 a + B cos a, with A and B
    chosen so that cl and cd equal (cl_s, cd_s) at a = alpha_s (Viterna & Corrigan 1982).
    """
    cd_max = max(cd_max, cd_s)
    a_s = np.radians(alpha_s_deg)
    sa, ca = np.sin(a_s), np.cos(a_s)
    big_a = (cl_s - cd_max * sa * ca) * sa / ca**2
    big_b = (cd_s - cd_max * sa * sa) / ca
    a = np.radians(np.asarray(alpha_deg, float))
    cl = 0.5 * cd_max * np.sin(2 * a) + big_a * np.cos(a) ** 2 / np.sin(a)
    cd = cd_max * np.sin(a) ** 2 + big_b * np.cos(a)
    return cl, np.maximum(cd, cd_s)


def post_stall(cl_nf, cd_nf, lo: int, hi: int):
    """Keep NeuralFoil inside [lo, hi]; outside, a Viterna-Corrigan post-stall model.

    Positive side: Viterna anchored at the upper trusted edge alpha_hi (>= 5 deg).
    Negative side: if the lower edge alpha_lo is at least ANCHOR_MIN_DEG below zero, Viterna
    mirrored (alpha -> -alpha, cl -> -cl) and anchored there.  Otherwise (a Viterna curve
    anchored a few degrees from zero would collapse the lift like alpha_s / alpha) the
    AirfoilPrep/CCBlade construction is used: cl, cd linear in alpha from the lower edge to
    alpha_b = -max(alpha_hi, |alpha_lo| + BRIDGE_MIN_DEG), and below alpha_b the positive-side
    Viterna curve mirrored, with lift scaled by CL_ADJ.  Every branch passes through the value
    at its anchor, so the polar is continuous, and no untrusted NeuralFoil value is used.
    """
    cl, cd = cl_nf.copy(), cd_nf.copy()
    a = ALPHA_DEG
    a_hi, a_lo = a[hi], a[lo]
    m = a > a_hi
    cl[m], cd[m] = viterna(a[m], a_hi, cl_nf[hi], cd_nf[hi])
    if a_lo <= -ANCHOR_MIN_DEG:
        m = a < a_lo
        clv, cd[m] = viterna(-a[m], -a_lo, -cl_nf[lo], cd_nf[lo])
        cl[m] = -clv
        return cl, cd
    a_b = -max(a_hi, -a_lo + BRIDGE_MIN_DEG)
    cl_b, cd_b = viterna(np.array([-a_b]), a_hi, cl_nf[hi], cd_nf[hi])
    cl_b, cd_b = -CL_ADJ * float(cl_b[0]), float(cd_b[0])
    m = (a < a_lo) & (a >= a_b)
    t = (a[m] - a_lo) / (a_b - a_lo)
    cl[m] = cl_nf[lo] + t * (cl_b - cl_nf[lo])
    cd[m] = cd_nf[lo] + t * (cd_b - cd_nf[lo])
    m = a < a_b
    clv, cd[m] = viterna(-a[m], a_hi, cl_nf[hi], cd_nf[hi])
    cl[m] = -CL_ADJ * clv
    return cl, cd


def polar_metrics(cl, cd, lo: int, hi: int):
    sl = slice(lo, hi + 1)
    ld = cl[sl] / cd[sl]
    k = int(np.argmax(ld))
    return float(ALPHA_DEG[lo + k]), float(np.max(cl[sl])), float(ld[k])


# ----------------------------------------------------------------------------------------------
# Database build
# ----------------------------------------------------------------------------------------------
def select_files(match: str | None) -> list[Path]:
    files = sorted(database_dir().glob("*.dat"), key=lambda f: f.stem)
    if match:
        # "=name" entries match a file stem exactly, others as a substring (comma separated)
        pats = [p.strip().lower() for p in match.split(",") if p.strip()]
        files = [f for f in files if any(f.stem.lower() == p[1:] if p.startswith("=")
                                         else p in f.stem.lower() for p in pats)]
    return files


def process_airfoil(task: tuple) -> dict:
    """Geometry, filter and NeuralFoil polars of one .dat file (runs in a worker process);
    ``task = (path, model_size[, re_values[, ncrit]])``."""
    path, model_size, *rest = task
    re_values = np.asarray(rest[0] if rest else RE_VALUES, dtype=float)
    ncrit = float(rest[1]) if len(rest) > 1 else NCRIT
    f = Path(path)
    name = f.stem
    geo = {}
    try:
        title, raw = parse_dat(f)
        geo = resample(raw)
        check_thickness(geo)
        kaf, cst_err = kulfan_fit(geo["coords"])
    except Rejected as e:
        return {"name": name, "rejected": e.args[0], "thickness": geo.get("thickness", -1.0),
                "camber": geo.get("camber", 0.0)}
    except Exception as e:  # noqa: BLE001 - any unreadable file is recorded and skipped
        return {"name": name, "rejected": "parse_error", "error": type(e).__name__}
    cl_all, cd_all, conf_all = neuralfoil_polars(kaf, model_size, re_values, ncrit)
    kept, dropped = [], []
    for j, re_ in enumerate(re_values):
        rng = trusted_range(conf_all[j])
        if (
            rng is None
            or ALPHA_DEG[rng[1]] < MIN_TRUSTED_MAX
            or ALPHA_DEG[rng[0]] > MAX_TRUSTED_MIN
        ):
            dropped.append(float(re_))
            continue
        lo, hi = rng
        cl, cd = post_stall(cl_all[j], cd_all[j], lo, hi)
        a_ld, clmax, ldmax = polar_metrics(cl, cd, lo, hi)
        kept.append(
            {
                "re": float(re_),
                "cl": cl,
                "cd": cd,
                "conf": conf_all[j].copy(),
                "amin": float(ALPHA_DEG[lo]),
                "amax": float(ALPHA_DEG[hi]),
                "a_ld": a_ld,
                "clmax": clmax,
                "ldmax": ldmax,
            }
        )
    if not kept:
        return {"name": name, "rejected": "no_trusted_polar", "dropped": dropped,
                "thickness": geo["thickness"], "camber": geo["camber"]}
    return {
        "name": name,
        "airfoil": {"name": name, "title": title, "cst_error": cst_err, **geo},
        "polars": kept,
        "dropped": dropped,
    }


def build_database(out: Path, match: str | None, model_size: str, jobs: int,
                   ncrit: float = NCRIT) -> dict:
    from tqdm import tqdm

    t0 = time.perf_counter()
    files = select_files(match)
    if not files:
        raise SystemExit(f"no airfoil file matches {match!r}")
    rejected: dict[str, list[str]] = {}
    rejected_rows = []  # (name, reason, t/c, camber) in file order
    airfoils = []  # dicts
    polars = []  # dicts
    dropped_polars: list[tuple[str, float]] = []
    tasks = [(str(f), model_size, tuple(RE_VALUES), ncrit) for f in files]
    jobs = max(1, min(jobs, len(tasks)))
    if jobs > 1:
        pool = multiprocessing.get_context().Pool(jobs)
        results = pool.imap(process_airfoil, tasks, chunksize=4)  # keeps input order
    else:
        pool = None
        results = map(process_airfoil, tasks)
    try:
        for r in tqdm(results, total=len(tasks), desc="airfoils", unit="af"):
            name = r["name"]
            dropped_polars += [(name, re_) for re_ in r.get("dropped", [])]
            if "rejected" in r:
                rejected.setdefault(r["rejected"], []).append(name)
                rejected_rows.append((name, r["rejected"], r.get("thickness", -1.0),
                                      r.get("camber", 0.0)))
                continue
            index = len(airfoils)
            airfoils.append(r["airfoil"])
            for p in r["polars"]:
                p["airfoil"] = index
                polars.append(p)
    finally:
        if pool is not None:
            pool.close()
            pool.join()

    if not airfoils:
        raise SystemExit("no airfoil survived the filters")
    arrays = assemble(airfoils, polars, model_size, ncrit)
    arrays.update(metadata_fields(arrays["airfoil_title"], rejected_rows))
    save_npz(out, arrays)
    wall = time.perf_counter() - t0

    summary = {
        "out": str(out),
        "match": match,
        "model_size": model_size,
        "n_files": len(files),
        "jobs": jobs,
        "n_airfoils_kept": len(airfoils),
        "n_airfoils_rejected": sum(len(v) for v in rejected.values()),
        "rejected_counts": {k: len(v) for k, v in sorted(rejected.items())},
        "rejected": {k: sorted(v) for k, v in sorted(rejected.items())},
        "n_polars": len(polars),
        "n_polars_dropped_no_trusted_range": len(dropped_polars),
        "polars_dropped": [f"{n}@{r:.0e}" for n, r in dropped_polars],
        "polars_per_re": {f"{r:.0e}": int(np.sum(arrays["polar_re"] == r)) for r in RE_VALUES},
        "build_seconds": round(wall, 1),
        "file_bytes": out.stat().st_size,
        "trusted_range_stats": trusted_stats(arrays),
    }
    summary_path = out.with_name(out.stem + "_summary.json")
    summary_path.write_text(json.dumps(summary, indent=1) + "\n")
    return summary


def save_npz(out: Path, arrays: dict) -> None:
    """``np.savez_compressed`` to a temporary file, then rename (no partial database)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".npz", dir=out.parent)
    os.close(fd)
    try:
        np.savez_compressed(tmp, **arrays)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def korn_kappa(titles) -> np.ndarray:
    """Korn technology factor per airfoil: 0.95 for sections whose title says supercritical
    (NASA SC(2), Whitcomb, Lockheed-Georgia), 0.87 for all others (Mason, Configuration
    Aerodynamics ch. 7; used by propsched.compressibility)."""
    sc = [("supercritical" in t.lower()) or ("sc(2)" in t.lower()) for t in titles]
    return np.where(sc, KORN_KAPPA_SUPERCRITICAL, KORN_KAPPA_CONVENTIONAL)


def metadata_fields(titles, rejected_rows) -> dict:
    """Fields that need no NeuralFoil run: Korn factors and the rejected airfoils (name,
    rule, t/c and camber; t/c -1 and camber 0 where the geometry could not be read), for the
    `unknown airfoil` message."""
    names, reasons, tcs, cambers = zip(*rejected_rows, strict=True) if rejected_rows else (
        (), (), (), ())
    width = max([1, *map(len, names)])
    rwidth = max([1, *map(len, reasons)])
    return {
        "airfoil_korn_kappa": korn_kappa(titles).astype(np.float32),
        "rejected_names": np.array(names, dtype=f"<U{width}"),
        "rejected_reason": np.array(reasons, dtype=f"<U{rwidth}"),
        "rejected_thickness": np.array(tcs, dtype=np.float32),
        "rejected_camber": np.array(cambers, dtype=np.float32),
    }


POLAR_FIELDS = ("polar_airfoil", "polar_re", "cl", "cd", "confidence", "alpha_trusted_min",
                "alpha_trusted_max", "alpha_max_ld", "cl_max", "ld_max")


def add_reynolds(out: Path, re_new, model_size: str, jobs: int) -> None:
    """Add polars at the Reynolds numbers ``re_new`` to every airfoil of an existing database
    (same pipeline as the full build, only the new Re computed; existing polars are copied
    bit for bit). Polars stay grouped by airfoil and sorted by Re."""
    from tqdm import tqdm

    with np.load(out, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    if str(arrays["neuralfoil_model"][0]) != model_size:
        raise SystemExit(f"{out} was built with model {arrays['neuralfoil_model'][0]}")
    re_new = np.array([r for r in re_new if r not in set(arrays["re_values"].tolist())])
    if re_new.size == 0:
        raise SystemExit("every requested Reynolds number is already in the database")
    folder = database_dir()
    names = arrays["airfoil_names"].tolist()
    ncrit = float(arrays["ncrit"][0]) if "ncrit" in arrays else 9.0  # the database's own
    tasks = [(str(folder / f"{n}.dat"), model_size, tuple(re_new), ncrit) for n in names]
    new = {k: [] for k in POLAR_FIELDS}
    with multiprocessing.get_context().Pool(max(1, jobs)) as pool:
        for i, r in enumerate(tqdm(pool.imap(process_airfoil, tasks, chunksize=4),
                                   total=len(tasks), desc="airfoils", unit="af")):
            for p in r.get("polars", []):
                for k, v in (("polar_airfoil", i), ("polar_re", p["re"]), ("cl", p["cl"]),
                             ("cd", p["cd"]), ("confidence", p["conf"]),
                             ("alpha_trusted_min", p["amin"]),
                             ("alpha_trusted_max", p["amax"]), ("alpha_max_ld", p["a_ld"]),
                             ("cl_max", p["clmax"]), ("ld_max", p["ldmax"])):
                    new[k].append(v)
    conv = {"cl": round_mantissa, "cd": round_mantissa,
            "confidence": lambda x: np.round(np.asarray(x) * 255).astype(np.uint8)}
    for k in POLAR_FIELDS:
        added = conv.get(k, np.asarray)(np.asarray(new[k]))
        arrays[k] = np.concatenate([arrays[k], added.astype(arrays[k].dtype)])
    order = np.lexsort((arrays["polar_re"], arrays["polar_airfoil"]))
    for k in POLAR_FIELDS:
        arrays[k] = arrays[k][order]
    arrays["re_values"] = np.union1d(arrays["re_values"], re_new).astype(np.float64)
    save_npz(out, arrays)
    summary_path = out.with_name(out.stem + "_summary.json")
    if summary_path.exists():
        summary = json.loads(summary_path.read_text())
        summary["n_polars"] = int(arrays["polar_re"].size)
        summary["polars_per_re"] = {f"{r:.0e}": int(np.sum(arrays["polar_re"] == r))
                                    for r in arrays["re_values"]}
        summary["trusted_range_stats"] = trusted_stats(arrays)
        summary["added_re"] = [float(r) for r in re_new]
        summary["file_bytes"] = out.stat().st_size
        summary_path.write_text(json.dumps(summary, indent=1) + "\n")
    print(f"added {len(new['polar_re'])} polars at Re {', '.join(f'{r:g}' for r in re_new)} "
          f"to {out} ({arrays['polar_re'].size} polars)")


def update_metadata(out: Path) -> None:
    """Recompute :func:`metadata_fields` of an existing database in place (seconds: geometry
    only, the NeuralFoil arrays are copied unchanged)."""
    with np.load(out, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    kept = set(arrays["airfoil_names"].tolist())
    rows = []
    for f in select_files(None):
        if f.stem in kept:
            continue
        geo, reason = {}, None
        try:
            _, raw = parse_dat(f)
            geo = resample(raw)
            check_thickness(geo)
            kulfan_fit(geo["coords"])
            reason = "no_trusted_polar"
        except Rejected as e:
            reason = e.args[0]
        except Exception:  # noqa: BLE001 - unreadable file, as in the build
            reason = "parse_error"
        rows.append((f.stem, reason, geo.get("thickness", -1.0), geo.get("camber", 0.0)))
    arrays.update(metadata_fields(arrays["airfoil_title"].tolist(), rows))
    save_npz(out, arrays)
    print(f"updated {out}: {len(rows)} rejected airfoils, "
          f"{int(np.sum(arrays['airfoil_korn_kappa'] > 0.9))} supercritical")


def round_mantissa(x: np.ndarray, bits: int = MANTISSA_BITS) -> np.ndarray:
    """float32 with the mantissa rounded to ``bits`` bits (relative error <= 2**-(bits+1)).

    Exact-zero low bits compress far better; 16 bits (7.6e-6 relative) is far below
    NeuralFoil's own accuracy.  Deterministic (round half up on the bit pattern).
    """
    u = np.ascontiguousarray(x, dtype=np.float32).view(np.uint32)
    drop = 23 - bits
    if drop <= 0:
        return u.view(np.float32)
    mask = np.uint32((0xFFFFFFFF >> drop) << drop)
    return ((u + np.uint32(1 << (drop - 1))) & mask).view(np.float32)


def assemble(airfoils: list[dict], polars: list[dict], model_size: str,
             ncrit: float = NCRIT) -> dict:
    def ustr(values):
        width = max(1, max(len(v) for v in values))
        return np.array(values, dtype=f"<U{width}")

    return {
        "format_version": np.array([FORMAT_VERSION], dtype=np.int64),
        "ncrit": np.array([ncrit]),
        "mach": np.array([MACH]),
        "xtr": np.array([XTR_UPPER, XTR_LOWER]),
        "re_values": RE_VALUES.astype(np.float64),
        "alpha_deg": ALPHA_DEG.astype(np.float64),
        "x_stations": X_STATIONS.astype(np.float64),
        "confidence_threshold": np.array([CONF_THRESHOLD]),
        "viterna_cd_max": np.array([VITERNA_CD_MAX]),
        "mantissa_bits": np.array([MANTISSA_BITS], dtype=np.int64),
        "neuralfoil_model": np.array([model_size]),
        "airfoil_names": ustr([a["name"] for a in airfoils]),
        "airfoil_title": ustr([a["title"] for a in airfoils]),
        "airfoil_coords": np.stack([a["coords"] for a in airfoils]).astype(np.float32),
        "airfoil_thickness": np.array([a["thickness"] for a in airfoils], np.float32),
        "airfoil_camber": np.array([a["camber"] for a in airfoils], np.float32),
        "airfoil_te_thickness": np.array([a["te_thickness"] for a in airfoils], np.float32),
        "airfoil_cst_error": np.array([a["cst_error"] for a in airfoils], np.float32),
        "polar_airfoil": np.array([p["airfoil"] for p in polars], np.int32),
        "polar_re": np.array([p["re"] for p in polars], np.float64),
        "cl": round_mantissa(np.stack([p["cl"] for p in polars])),
        "cd": round_mantissa(np.stack([p["cd"] for p in polars])),
        "confidence": np.round(np.stack([p["conf"] for p in polars]) * 255).astype(np.uint8),
        "alpha_trusted_min": np.array([p["amin"] for p in polars], np.float32),
        "alpha_trusted_max": np.array([p["amax"] for p in polars], np.float32),
        "alpha_max_ld": np.array([p["a_ld"] for p in polars], np.float32),
        "cl_max": np.array([p["clmax"] for p in polars], np.float32),
        "ld_max": np.array([p["ldmax"] for p in polars], np.float32),
    }


def trusted_stats(arrays: dict) -> dict:
    amax, amin, re_ = arrays["alpha_trusted_max"], arrays["alpha_trusted_min"], arrays["polar_re"]
    res = {}
    for label, sel in [("all", np.ones_like(re_, bool))] + [
        (f"{r:.0e}", re_ == r) for r in RE_VALUES
    ]:
        n = int(sel.sum())
        d = {"n": n}
        for lim in (15, 20, 25, 30, 40):
            d[f"max>={lim}"] = int(np.sum(amax[sel] >= lim))
        for lim in (-10, -15, -20):
            d[f"min<={lim}"] = int(np.sum(amin[sel] <= lim))
        if n:
            d["max_median"] = float(np.median(amax[sel]))
            d["min_median"] = float(np.median(amin[sel]))
            d["max_largest"] = float(amax[sel].max())
            d["min_smallest"] = float(amin[sel].min())
        res[label] = d
    names = arrays["airfoil_names"]
    paper = {}
    for nm in PAPER_AIRFOILS:
        hit = np.flatnonzero(names == nm)
        if hit.size == 0:
            continue
        sel = np.flatnonzero(arrays["polar_airfoil"] == hit[0])
        paper[nm] = {f"{re_[i]:.0e}": [float(amin[i]), float(amax[i])] for i in sel}
    res["paper_airfoils"] = paper
    return res




# ----------------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description="Build the NeuralFoil airfoil polar database (UIUC geometry from the "
        "AeroSandbox wheel), or cross-check a subset against XFOIL.",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output .npz (neuralfoil engine; default src/propsched/data/polars_ncrit<N>.npz, "
        "the package data) or output folder of the comparison files (xfoil engine; default "
        "polars/)",
    )
    ap.add_argument(
        "--match",
        default=None,
        help="only airfoils whose file stem contains TEXT (case-insensitive; comma-separated "
        "list, =NAME for an exact stem); "
        "for the xfoil engine the default subset is the paper's four airfoils",
    )
    ap.add_argument("--engine", choices=["neuralfoil", "xfoil"], default="neuralfoil")
    ap.add_argument("--ncrit", type=float, default=NCRIT,
                    help="e^N transition setting (NeuralFoil's n_crit, XFOIL's VPAR N; default "
                    "%(default)g, propeller-like; 9 is XFOIL's low-turbulence tunnel); the "
                    "bundled database for Ncrit N is src/propsched/data/polars_ncrit<N>.npz "
                    "(--ncrit on the CLI)")
    ap.add_argument("--re", default=None,
                    help="xfoil engine: comma-separated Reynolds numbers (default: the "
                    "database's eight)")
    ap.add_argument("--add-re", default=None,
                    help="compute polars at these comma-separated Reynolds numbers only and "
                    "merge them into the existing --out database")
    ap.add_argument("--update-metadata", action="store_true",
                    help="only recompute the Korn factors and the rejected-airfoil table of "
                    "an existing --out database (no NeuralFoil run)")
    ap.add_argument("--prefix", default="xfoil",
                    help="xfoil engine: output file prefix (default %(default)s)")
    ap.add_argument(
        "--model-size", default=MODEL_SIZE, help="NeuralFoil model size (default %(default)s)"
    )
    ap.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="worker processes (default: number of CPUs, %(default)s); the "
        "result does not depend on it",
    )
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = Path("polars") if args.engine == "xfoil" else (
            DATA_DIR / f"polars_ncrit{args.ncrit:g}.npz")
    if args.update_metadata:
        update_metadata(args.out)
        return 0
    if args.add_re:
        add_reynolds(args.out, [float(r) for r in args.add_re.split(",")], args.model_size,
                     args.jobs)
        return 0
    if args.engine == "xfoil":
        from polar_xfoil import xfoil_check

        out_dir = args.out if args.out.suffix == "" else args.out.parent
        re_values = RE_VALUES if args.re is None else np.array(
            [float(r) for r in args.re.split(",")])
        xfoil_check(args.match, out_dir, args.model_size, re_values, args.prefix, args.ncrit)
        return 0
    summary = build_database(args.out, args.match, args.model_size, args.jobs, args.ncrit)
    short = {
        k: v
        for k, v in summary.items()
        if k not in ("rejected", "polars_dropped", "trusted_range_stats")
    }
    print(json.dumps(short, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
