"""The Reynolds-dependent table of a design batch packed over the Re levels each design can
reach (issue 26 item 2).

A design's elements sit at ``Re = c sqrt(V^2 + (Omega r)^2) / nu``
(:func:`propsched.reynolds.element_reynolds`, the undisturbed relative flow: it does not
depend on the inflow being solved for). Over the points the evaluation flies (design point,
off-design points, mission steps) the chord ``c`` and radius ``r`` are fixed by the MIL
blade, ``V`` and ``nu`` (ISA at the point's altitude) by the point, and ``Omega`` lies in
``[min(rpm_lo, rpm_tip), rpm_hi]`` (:func:`propsched.bem.min_power`: the tip-Mach rpm caps the
upper bound and, below ``rpm_lo``, the lower one). :func:`reynolds_window` turns those
bounds (widened by :data:`WINDOW_MARGIN`) into the database levels each (design, section)
row needs (one width for the batch, typically 3-4 of the 8 levels; a design's sections
together span 5-8); :func:`windowed_table` packs only them (and their PCHIP slopes in
ln Re, computed with one more level on each side where there is one, so every packed slope
is the slope of the whole table: the interior PCHIP slope at a level reads that level's
two neighbours only, the end slope the first or last three levels).

Everything else of the table (``log_re``, per-level trusted ranges, stall data) stays on all
levels, so an element's Reynolds position, its clamp-and-flag beyond the database and its
Hermite weights are those of the whole table. An element whose Re needs a level pair outside
its row's window (the bound is exact arithmetic with a margin, so this is a safety net)
raises :class:`propsched.polars.ReynoldsWindowExceeded` when its table offsets are made
(:meth:`propsched.polars.TableRows.check_window`);
the evaluation then flies the block again on the whole table.
"""

from __future__ import annotations

import math

import numpy as np

from propsched.atmosphere import isa
from propsched.bem.types import tip_mach_rpm
from propsched.geometry import mix_level_ranges
from propsched.polars import (
    ALPHA_GRID_RAD,
    PolarTable,
    TableRows,
    _pack_level_rows,
)
from propsched.reynolds import log_levels, pchip_slopes

#: relative widening of the element Re bounds before they pick levels (the bound uses the
#: BEM's own formula; the margin covers rounding and an ISA state computed separately)
WINDOW_MARGIN = 0.05
#: designs whose levels :func:`windowed_table` mixes and differentiates at a time: their
#: mixed cl, cd (~8 MB for 8 designs of 31 sections on 8 levels) and slope temporaries stay
#: in the cache instead of a whole block's ~50 MB going through memory (~0.8x the time of
#: the whole block at once, the same numbers: every step is per row)
WINDOW_CHUNK = 8


def flight_reynolds_bounds(chord, r, r_tip, points, tip_mach: float):
    """Lowest and highest element Re (N, S) of blades ``chord, r`` (N, S) with tip radius
    ``r_tip`` (N,) over ``points``: groups ``(velocity, altitude, rpm_lo, rpm_hi)``, the
    first two (P,) and the rpm bounds broadcasting to (N, P) (a fixed rpm: both the same)."""
    chord, r = np.asarray(chord, dtype=float), np.asarray(r, dtype=float)
    lo = np.full(chord.shape, np.inf)
    hi = np.full(chord.shape, -np.inf)
    for velocity, altitude, rpm_lo, rpm_hi in points:  # a few groups, not points or designs
        v, h = np.broadcast_arrays(np.atleast_1d(np.asarray(velocity, dtype=float)),
                                   np.atleast_1d(np.asarray(altitude, dtype=float)))
        atm = isa(h)
        nu, a = atm.kinematic_viscosity_m2ps, atm.speed_of_sound_mps
        shape = (chord.shape[0], v.size)
        # min_power's lowest rpm: min(rpm_lo, tip-Mach rpm); its highest at most rpm_hi
        rpm_min = np.minimum(np.broadcast_to(rpm_lo, shape),
                             tip_mach_rpm(np.asarray(r_tip)[:, None], v, a, tip_mach))
        for rpm, out, reduce in ((rpm_min, lo, np.minimum),
                                 (np.broadcast_to(rpm_hi, shape), hi, np.maximum)):
            omega = np.asarray(rpm, dtype=float) * math.pi / 30.0  # (N, P)
            re = (chord[:, None, :] * np.sqrt(v[None, :, None] ** 2
                                              + (omega[..., None] * r[:, None, :]) ** 2)
                  / nu[None, :, None])  # (N, P, S)
            reduce(out, reduce.reduce(re, axis=1), out=out)
    return lo, hi


def reynolds_window(re_lo, re_hi, log_re) -> tuple[np.ndarray, int] | None:
    """First level (N, S) and number of levels ``W`` of each (design, section) row's window
    for element Re bounds ``re_lo, re_hi`` (N, S) on levels ``log_re`` (L,): every level
    pair an element between the bounds (widened by :data:`WINDOW_MARGIN`) mixes, clamped to
    the database range as :func:`propsched.reynolds.locate` clamps; one width for the batch
    (the widest row's; narrower windows start lower near the top level). None when the
    window would be every level, or a bound is not finite."""
    n_lev = log_re.size
    if n_lev < 3 or re_lo.size == 0 or not (np.all(np.isfinite(re_lo))
                                             and np.all(np.isfinite(re_hi))):
        return None
    with np.errstate(divide="ignore"):
        x_lo = np.log(np.maximum(re_lo / (1.0 + WINDOW_MARGIN), 0.0))
        x_hi = np.log(re_hi * (1.0 + WINDOW_MARGIN))

    def pair(x):  # locate's level pair of a clamped ln Re
        return np.clip(log_re.searchsorted(np.clip(x, log_re[0], log_re[-1]), side="right")
                       - 1, 0, n_lev - 2)

    first, last = pair(x_lo), pair(x_hi) + 1  # levels first..last
    width = int(np.max(last - first)) + 1
    if width >= n_lev:
        return None
    return np.minimum(first, n_lev - width), width


def windowed_table(weights, levels, af, section_mach, model: str, stall,
                   start: np.ndarray, width: int) -> PolarTable:
    """The Reynolds-dependent section table of station airfoils ``af`` (N, 4) on
    :class:`~propsched.design.problem.DatabaseLevels` ``levels``, mixed as
    :func:`propsched.geometry.mix_levels` mixes it, with only the levels ``start[n, s] ..
    start[n, s] + width - 1`` of section s of design n packed
    (:attr:`PolarTable.level_start`): each value and slope equal to the whole table's (the
    slopes from the window and one level beyond each end)."""
    rows = levels.rows[af]  # (N, 4, L)
    (n, n_sec), n_lev, n_alpha = start.shape, levels.re.size, ALPHA_GRID_RAD.size
    log_re = log_levels(levels.re)
    cols = np.empty((4, n * n_sec, width, n_alpha))
    for d in range(0, n, WINDOW_CHUNK):  # WINDOW_CHUNK designs at a time (cached)
        part = slice(d, min(d + WINDOW_CHUNK, n))
        # as mix_levels mixes, rows (designs x S, L, n_alpha)
        mixed = [np.einsum("sk,...kla->...sla", weights, values[rows[part]]
                           ).reshape(-1, n_lev, n_alpha) for values in (levels.cl, levels.cd)]
        out = cols[:, part.start * n_sec:part.stop * n_sec]  # the chunk's rows (a view)
        flat_start = start[part].reshape(-1)
        for a in np.unique(flat_start):  # the distinct windows (at most L - W + 1), not rows
            sel = np.flatnonzero(flat_start == a)
            e0, e1 = max(a - 1, 0), min(a + width, n_lev - 1)  # the window, one level beyond
            k = slice(a - e0, a - e0 + width)
            inner = e0 == a - 1 and e1 == a + width  # no database end in the window
            for c, values in enumerate(mixed):
                ext = values[sel, e0:e1 + 1]
                out[c, sel] = ext[:, k]
                out[2 + c, sel] = (pchip_slopes(log_re[e0:e1 + 1], ext, -2, interior=True)
                                   if inner else pchip_slopes(log_re[e0:e1 + 1], ext, -2)[:, k])
    packed = TableRows(packed=_pack_level_rows(list(cols)), n_levels=width, window=True)
    grid = np.full((n, 4), ALPHA_GRID_RAD[0]), np.full((n, 4), ALPHA_GRID_RAD[-1])
    ranges = mix_level_ranges(weights, *grid, np.swapaxes(levels.trusted_min[rows], -1, -2),
                              np.swapaxes(levels.trusted_max[rows], -1, -2))
    shape = (n, n_sec, width, n_alpha)
    return PolarTable(cols[0].reshape(shape), cols[1].reshape(shape), *ranges, section_mach,
                      log_re=log_re, compressibility=model if model != "off" else "karman-tsien",
                      stall=stall, rows=packed, level_start=start)
