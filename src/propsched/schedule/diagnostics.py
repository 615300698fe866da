"""Why a saving is what it is: the power map of a mission and schedule diagnostics (issue 12).

* :func:`power_map`: exact-BEM shaft power of every step over an rpm grid, the pitch trimmed
  to the step's thrust (:func:`propsched.bem.trim_pitch` within the blade-angle limits); a
  grid point counts as feasible where the thrust is reached with BEM status ok, every section
  inside its polar's trusted alpha range and the rpm within the tip-Mach limit — the
  schedule's own constraints. The paper discusses the same picture through its Figs. 16/20:
  where the power curve of a step is flat, a fixed level costs little.
* :func:`flat_intervals`: per step, the rpm interval whose power lies within a fraction of
  the step's minimum (linear interpolation between grid points).
* :func:`limit_flags`: per step, whether a schedule's rpm sits on a limit (tip Mach, rpm
  range, a no-go band edge).
* :func:`crossings`: the consecutive steps between which two schedules' rpm cross.
* :func:`diagnose`: all of them for a ScheduleResult (``schedule_mission(diagnostics=True)``
  calls it; the ``schedule`` command calls it itself, beside the figures being drawn).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from propsched.atmosphere import isa
from propsched.bem import OK, Operating, Rotor, tip_mach_rpm, trim_pitch
from propsched.schedule.limits import Limits

#: rpm grid points of the power map, and the largest number of steps mapped (evenly chosen).
MAP_RPM_POINTS = 32
MAP_MAX_STEPS = 200
#: An rpm within this of a limit sits on it [rpm] (the polish's Brent tolerance is 0.25).
ON_LIMIT_RPM = 0.5


@dataclass
class PowerMap:
    """Exact power over (step, rpm) (SI; rpm in rpm)."""

    steps: np.ndarray  # (K,) 0-based indices of the mapped steps
    rpm: np.ndarray  # (G,) rpm grid
    power: np.ndarray  # (K, G) [W], nan where not reached or past the tip-Mach limit
    feasible: np.ndarray  # (K, G) inside every schedule constraint
    tip_rpm: np.ndarray  # (K,) tip-Mach rpm of each mapped step

    def step_minimum(self, extra_power=None) -> np.ndarray:
        """Least feasible power of each mapped step [W]: over the grid and, where given,
        ``extra_power`` (K,) (e.g. the multi schedule's exact optimum at that step)."""
        p = np.where(self.feasible, self.power, np.inf).min(axis=1)
        if extra_power is not None:
            p = np.minimum(p, np.asarray(extra_power, dtype=float))
        return p

    def penalty_percent(self, extra_power=None) -> np.ndarray:
        """(K, G) power over the step's minimum, percent (nan where not reached)."""
        pmin = self.step_minimum(extra_power)
        return 100.0 * (self.power / pmin[:, None] - 1.0)


def map_rpm_range(limits: Limits, schedules_rpm, tip_rpm) -> tuple[float, float]:
    """rpm range of the power map: 15 % below the lowest scheduled rpm to 5 % above the
    highest scheduled or tip-Mach rpm, within the rpm limits."""
    lo = 0.85 * min(float(np.min(r)) for r in schedules_rpm)
    hi = 1.05 * max(max(float(np.max(r)) for r in schedules_rpm), float(np.max(tip_rpm)))
    return max(limits.rpm_min, lo), min(limits.rpm_max, hi)


def power_map(mission, prop, rotor, limits: Limits, *, rpm_range=None,
              n_rpm: int = MAP_RPM_POINTS, max_steps: int = MAP_MAX_STEPS) -> PowerMap:
    """The power map of ``mission`` over ``rpm_range`` (default: the rpm limits), at most
    ``max_steps`` evenly spaced steps (all of a shorter mission). Points past the tip-Mach
    limit are not trimmed (infeasible for every schedule that keeps it). Cost: one vectorised
    trim of the other points (~1.5 s CPU for 103 steps x 32 rpm)."""
    lo, hi = rpm_range if rpm_range is not None else (limits.rpm_min, limits.rpm_max)
    grid = np.linspace(lo, hi, n_rpm)
    n = mission.n_steps
    steps = np.arange(n) if n <= max_steps else np.unique(
        np.round(np.linspace(0, n - 1, max_steps)).astype(int))
    k = steps.size
    a = np.asarray(isa(mission.altitude_m[steps]).speed_of_sound_mps, float)
    tip = tip_mach_rpm(prop.radius_m, mission.velocity_mps[steps], a, limits.tip_mach_max)
    below_tip = grid[None, :] <= tip[:, None] + 1e-6  # only these are trimmed (the cost)
    si, gi = np.nonzero(below_tip)
    p, ok, _ = exact_points(mission, rotor, limits, prop.twist75_rad, steps[si], grid[gi])
    power = np.full((k, n_rpm), np.nan)
    power[si, gi] = p
    feasible = np.zeros((k, n_rpm), dtype=bool)
    feasible[si, gi] = ok
    return PowerMap(steps=steps, rpm=grid, power=power, feasible=feasible, tip_rpm=tip)


#: Why a point is not feasible (:func:`exact_points`), and the other ends of a flat interval.
NOT_REACHED, UNTRUSTED = "thrust not reached", "trusted alpha range"
END_POWER, END_TIP, END_RPM, END_BAND, END_MAP = ("power", "tip Mach", "rpm limit",
                                                  "band edge", "map edge")


def exact_points(mission, rotor, limits: Limits, twist75_rad: float, steps, rpm):
    """Exact BEM of ``steps`` (indices, with repeats) at ``rpm``, the pitch trimmed to each
    step's thrust within the blade-angle limits: ``(power [W] (nan where the thrust is not
    reached or the BEM status is not ok), feasible (also every section trusted), why not
    (per point: "" or :data:`NOT_REACHED` / :data:`UNTRUSTED`))``. The caller keeps the
    points within the tip-Mach limit."""
    steps = np.asarray(steps, dtype=int)
    op = Operating.flight(mission.velocity_mps[steps], np.asarray(rpm, dtype=float),
                          mission.altitude_m[steps])
    tr = trim_pitch(rotor, op, mission.thrust_N[steps],
                    pitch_bounds=limits.pitch_offset_bounds(twist75_rad), xtol=1e-6)
    res = tr.result
    reached = tr.reachable[0] & (res.status[0] == OK)
    trusted = res.alpha_trusted[0].all(axis=-1)
    why = np.where(~reached, NOT_REACHED, np.where(trusted, "", UNTRUSTED))
    return np.where(reached, res.power[0], np.nan), reached & trusted, why


#: rpm tolerance of a flat-interval end found by bisection [rpm]
INTERVAL_XTOL_RPM = 0.25
#: half width of the bracket tried around a power crossing's estimate [rpm] (both sides in
#: and out: the end is found to :data:`INTERVAL_XTOL_RPM`)
CONFIRM_HALF_WIDTH_RPM = 0.45 * INTERVAL_XTOL_RPM
#: rounds of estimate-and-confirm before a power crossing's bracket is bisected
CROSSING_ROUNDS = 2


@dataclass
class FlatIntervals:
    """Per mapped step of a power map: the rpm interval around the step's optimum whose
    feasible power lies within a fraction of the step's minimum (nan where nothing is
    feasible), what ends each side (``ends[k] = (low, high)``: :data:`END_POWER`, a limit
    :data:`END_TIP` / :data:`END_RPM` / :data:`END_BAND` / :data:`END_MAP`, or why the next
    rpm is not feasible, :data:`NOT_REACHED` / :data:`UNTRUSTED`) and the optimum's rpm."""

    rpm: np.ndarray  # (K, 2)
    ends: list[tuple[str, str]]
    optimum_rpm: np.ndarray  # (K,)


def flat_intervals(pm: PowerMap, fraction: float, extra_power=None, *, optimum_rpm=None,
                   points=None, limits: Limits | None = None, bands=()) -> FlatIntervals:
    """The rpm interval of each mapped step that holds its optimum and whose feasible power
    is within ``fraction`` (0.01 = 1 %) of the step's minimum (over the map's feasible points
    and ``extra_power`` (K,), the schedule's exact optimum at that step; with ``bands``, the
    rpm inside them are not feasible).

    From the optimum (``optimum_rpm`` (K,), default the map's least-power point) each side
    walks the map's grid to the first point that is out (power above the threshold, or not
    feasible) or to the hard limit of that side: the tip-Mach rpm and ``--rpm-max`` above,
    ``--rpm-min`` below (from ``limits``; without them the map's range) and the nearest band
    edges. A side whose grid points are all in ends exactly at the limit if the limit itself
    is in; otherwise the end is found between the last point in and the first point out to
    :data:`INTERVAL_XTOL_RPM` (a power crossing estimated from the nearest known powers and
    confirmed, else bisection: :func:`_bisect_ends`) by
    ``points(rows, rpm) -> (power, feasible, why)`` (the exact
    trim of :func:`exact_points`; default: the map linearly interpolated, feasible where both
    neighbours are). The end is the last rpm found in, so the interval holds only rpm within
    the tolerance, and it ends at a limit to round-off when the limit binds. Between the last
    grid point in and a limit found in (e.g. ``--rpm-min`` below the map's range) the power
    is taken to stay in: at a fixed thrust it is U-shaped in rpm."""
    spec = FlatSpec(fraction, extra_power, optimum_rpm, bands)
    return flat_intervals_many(pm, [spec], points=points, limits=limits)[0]


@dataclass(frozen=True)
class FlatSpec:
    """One :func:`flat_intervals` question of :func:`flat_intervals_many`."""

    fraction: float
    extra_power: np.ndarray | None = None
    optimum_rpm: np.ndarray | None = None
    bands: tuple = ()


def flat_intervals_many(pm: PowerMap, specs, *, points=None,
                        limits: Limits | None = None) -> list[FlatIntervals]:
    """:func:`flat_intervals` of each :class:`FlatSpec` of ``specs`` on one map, their exact
    evaluations shared: the limit points of all of them in one ``points`` call (each distinct
    (step, rpm) once) and their interval ends refined together, one ``points`` call per
    round (the same rpm are probed as by separate calls; each point's trim does not depend
    on the others of its batch, so the results are those of separate calls)."""
    points = points if points is not None else _map_points(pm)
    walks = [_walk_grid(pm, sp, limits) for sp in specs]
    pending = [(w, *t) for w in walks for t in w.pending]
    if pending:  # the limits themselves (and any gap between the map's range and a limit)
        ks = np.array([t[1] for t in pending])
        lims = np.array([t[4] for t in pending])
        pw, ok, why = _unique_points(points, ks, lims)
        for (w, k, side, a, lim), p, good, wy in zip(pending, pw, ok, why, strict=True):
            if good and p <= w.thresh[k] * (1.0 + 1e-12):
                w.out[k, side] = lim
                w.ends[k][side] = w.limit_why[side][k]
            else:
                w.brackets.append((k, side, a, lim, wy, np.nan, p,
                                   _samples_at_limit(pm, k, lim, p)))
    _bisect_ends([w for w in walks if w.brackets], points)
    return [w.finish() for w in walks]


def _unique_points(points, rows, rpm):
    """``points(rows, rpm)`` with each distinct (row, rpm) pair evaluated once."""
    pairs = np.stack([np.asarray(rows, dtype=float), np.asarray(rpm, dtype=float)], axis=1)
    uniq, back = np.unique(pairs, axis=0, return_inverse=True)
    back = back.reshape(-1)
    pw, ok, why = points(uniq[:, 0].astype(int), uniq[:, 1])
    return np.asarray(pw)[back], np.asarray(ok)[back], np.asarray(why)[back]


class _Walk:
    """The grid walk of one :class:`FlatSpec` (:func:`flat_intervals`): the ends found on the
    grid (``out``, ``ends``), the limit points still to check (``pending``: (k, side, last
    rpm in, limit)) and the brackets still to bisect (``brackets``: (k, side, a in, b out, why
    b is out, power at a, at b, the map's samples around b or None))."""

    def __init__(self, k_steps, thresh, r0, none, limit_why):
        self.thresh, self.r0, self.none, self.limit_why = thresh, r0, none, limit_why
        self.out = np.full((k_steps, 2), np.nan)
        self.ends = [["", ""] for _ in range(k_steps)]
        self.pending: list[tuple] = []
        self.brackets: list[tuple] = []

    def finish(self) -> FlatIntervals:
        r0 = self.r0
        out = np.c_[np.minimum(self.out[:, 0], r0), np.maximum(self.out[:, 1], r0)]
        out[self.none] = np.nan  # (above: round-off at a limit)
        return FlatIntervals(rpm=out, ends=[tuple(e) for e in self.ends], optimum_rpm=r0)


def _walk_grid(pm: PowerMap, spec: FlatSpec, limits: Limits | None) -> _Walk:
    """Each side of each step walked on the map's grid from the optimum (:func:`flat_intervals`)."""
    g = pm.rpm
    allowed = (band_mask(g, spec.bands))[None, :]
    feas = pm.feasible & allowed
    p_grid = np.where(feas, pm.power, np.inf)
    pmin = p_grid.min(axis=1)
    if spec.extra_power is not None:
        extra = spec.extra_power
        pmin = np.minimum(pmin, np.where(np.isfinite(extra), extra, np.inf))
    thresh = pmin * (1.0 + spec.fraction)
    inside = feas & (pm.power <= thresh[:, None])
    r0 = g[np.argmin(p_grid, axis=1)].astype(float)
    if spec.optimum_rpm is not None:
        opt = np.asarray(spec.optimum_rpm, dtype=float)
        r0 = np.where(np.isfinite(opt), opt, r0)
    none = ~np.isfinite(pmin)
    (lo_lim, lo_why), (hi_lim, hi_why) = _side_limits(pm, r0, limits, spec.bands)
    walk = _Walk(pm.steps.size, thresh, r0, none, (lo_why, hi_why))
    for k in np.flatnonzero(~none):
        for side, lim in ((0, lo_lim[k]), (1, hi_lim[k])):
            order = (np.flatnonzero((g < r0[k]) & (g > lim))[::-1] if side == 0
                     else np.flatnonzero((g > r0[k]) & (g < lim)))
            a, pa = r0[k], np.nan
            for j in order:
                if not inside[k, j]:
                    why = ("" if feas[k, j] else END_BAND if not allowed[0, j]
                           else UNTRUSTED if np.isfinite(pm.power[k, j]) else NOT_REACHED)
                    walk.brackets.append((k, side, a, g[j], why, pa, pm.power[k, j],
                                          _three_grid_points(pm, k, j)))
                    break
                a, pa = g[j], pm.power[k, j]
            else:
                walk.pending.append((k, side, a, lim))
    return walk


def _samples_at_limit(pm: PowerMap, k: int, lim: float, p: float):
    """The samples of a bracket ending on a limit found out (power ``p`` there): the map's
    three grid points nearest the limit, the farthest of them replaced by the limit."""
    r3, p3 = _three_grid_points(pm, k, int(np.argmin(np.abs(pm.rpm - lim))))
    if np.isfinite(p) and not np.any(r3 == lim):
        far = int(np.argmax(np.abs(r3 - lim)))
        r3, p3 = r3.copy(), p3.copy()
        r3[far], p3[far] = lim, p
    return r3, p3


def _three_grid_points(pm: PowerMap, k: int, j: int):
    """``(rpm (3,), power (3,))`` of map row ``k`` at grid points ``j - 1, j, j + 1`` (moved
    inside the grid), nan powers where one is not known: the samples of the quadratic
    crossing estimate of :func:`_bisect_ends`."""
    if pm.rpm.size < 3:
        return np.full(3, np.nan), np.full(3, np.nan)
    centre = min(max(j, 1), pm.rpm.size - 2)
    jj = np.arange(centre - 1, centre + 2)
    return pm.rpm[jj].astype(float), pm.power[k, jj].astype(float)


def band_mask(rpm, bands) -> np.ndarray:
    """Bool per rpm: outside every (open) no-go band."""
    rpm = np.asarray(rpm, dtype=float)
    ok = np.ones(rpm.shape, dtype=bool)
    for b in bands:
        ok &= ~((rpm > b.rpm_min) & (rpm < b.rpm_max))
    return ok


def _side_limits(pm: PowerMap, r0, limits, bands):
    """Per mapped step, ``((low limit, its name), (high limit, its name))`` around ``r0``:
    the rpm limits (or the map's range without ``limits``), the tip-Mach rpm above, and the
    nearest band edges."""
    k_steps = pm.steps.size
    lo = np.full(k_steps, limits.rpm_min if limits is not None else pm.rpm[0], dtype=float)
    lo_why = np.full(k_steps, END_RPM if limits is not None else END_MAP, dtype=object)
    top = limits.rpm_max if limits is not None else pm.rpm[-1]
    hi = np.minimum(pm.tip_rpm, top).astype(float)
    hi_why = np.where(pm.tip_rpm < top, END_TIP,
                      END_RPM if limits is not None else END_MAP).astype(object)
    for b in bands:
        above = (b.rpm_min >= r0 - 1e-6) & (b.rpm_min < hi)
        hi, hi_why = np.where(above, b.rpm_min, hi), np.where(above, END_BAND, hi_why)
        below = (b.rpm_max <= r0 + 1e-6) & (b.rpm_max > lo)
        lo, lo_why = np.where(below, b.rpm_max, lo), np.where(below, END_BAND, lo_why)
    return (lo, lo_why), (hi, hi_why)


def _bisect_ends(walks: list[_Walk], points) -> None:
    """Shrink every bracket of ``walks`` at once to :data:`INTERVAL_XTOL_RPM` and write the
    last rpm in to each walk's ``out``/``ends``. A power crossing (the rpm out beyond the
    bracket is feasible, its power above the threshold) is first estimated by the quadratic
    through the three known powers nearest the bracket (the map's grid points, then the
    probes) and tried on a bracket of :data:`CONFIRM_HALF_WIDTH_RPM` either side of the
    estimate: kept where both sides confirm it (the end is then found to the tolerance in
    one round), narrowed to the side that holds the crossing where not, for at most
    :data:`CROSSING_ROUNDS` rounds; then bisection (every other end, e.g. where the next
    rpm is not feasible). Every point is the exact trim of ``points``: the end is an rpm
    found in, within the tolerance of the first rpm found out."""
    if not walks:
        return
    owner = np.concatenate([np.full(len(w.brackets), i) for i, w in enumerate(walks)])
    brackets = [t for w in walks for t in w.brackets]
    k = np.array([t[0] for t in brackets])
    side = np.array([t[1] for t in brackets])
    a, b = (np.array([t[j] for t in brackets], dtype=float) for j in (2, 3))
    why = np.array([t[4] or END_POWER for t in brackets], dtype=object)
    thr = np.array([walks[o].thresh[kk] for o, kk in zip(owner, k, strict=True)])
    none3 = np.full(3, np.nan)
    known_r = np.array([none3 if t[7] is None else t[7][0] for t in brackets]).reshape(-1, 3)
    known_p = np.array([none3 if t[7] is None else t[7][1] for t in brackets]).reshape(-1, 3)

    def probe(idx, rpm):
        pw, ok, w = _unique_points(points, k[idx], rpm)
        good = ok & (pw <= thr[idx])
        return good, np.where(np.asarray(w) == "", END_POWER, np.asarray(w)), pw

    for _ in range(CROSSING_ROUNDS):
        cand = np.flatnonzero((why == END_POWER) & (np.abs(b - a) > INTERVAL_XTOL_RPM))
        x = _crossing_estimate(known_r[cand], known_p[cand], thr[cand], a[cand], b[cand])
        use = np.isfinite(x)
        idx, x = cand[use], x[use]
        if not idx.size:
            break
        d = np.sign(b[idx] - a[idx])
        inner, outer = np.minimum(a[idx], b[idx]), np.maximum(a[idx], b[idx])
        # the side of a and the side of b, inside the bracket (never past a limit)
        lo = np.clip(x - d * CONFIRM_HALF_WIDTH_RPM, inner, outer)
        hi = np.clip(x + d * CONFIRM_HALF_WIDTH_RPM, inner, outer)
        good, w, pw = probe(np.r_[idx, idx], np.r_[lo, hi])
        n = idx.size
        lo_in, hi_in = good[:n], good[n:]
        # the crossing lies beyond hi (both in), between lo and hi, or before lo (lo out)
        a[idx] = np.where(lo_in, np.where(hi_in, hi, lo), a[idx])
        b_new = np.where(~lo_in, lo, np.where(hi_in, b[idx], hi))
        why[idx] = np.where(~lo_in, w[:n], np.where(hi_in, why[idx], w[n:]))
        b[idx] = b_new
        # the next estimate: the three known powers nearest the new bracket
        r5 = np.c_[known_r[idx], lo, hi]
        p5 = np.c_[known_p[idx], pw[:n], pw[n:]]
        mid = 0.5 * (a[idx] + b[idx])
        dist = np.where(np.isfinite(p5), np.abs(r5 - mid[:, None]), np.inf)
        near = np.argsort(dist, axis=1, kind="stable")[:, :3]
        known_r[idx] = np.take_along_axis(r5, near, axis=1)
        known_p[idx] = np.where(np.isfinite(np.take_along_axis(dist, near, axis=1)),
                                np.take_along_axis(p5, near, axis=1), np.nan)
    todo = np.flatnonzero(np.abs(b - a) > INTERVAL_XTOL_RPM)
    while todo.size:
        mid = 0.5 * (a[todo] + b[todo])
        good, w, _ = probe(todo, mid)
        a[todo[good]] = mid[good]
        b[todo[~good]] = mid[~good]
        why[todo[~good]] = w[~good]
        todo = todo[np.abs(b[todo] - a[todo]) > INTERVAL_XTOL_RPM]
    for j in range(k.size):
        walk = walks[owner[j]]
        walk.out[k[j], side[j]] = a[j]
        walk.ends[k[j]][side[j]] = str(why[j])


def _crossing_estimate(r3, p3, thr, a, b) -> np.ndarray:
    """(n,) rpm in the bracket ``[a, b]`` (either order) where the quadratic through the
    points ``(r3, p3)`` (n, 3) rises through ``thr`` (n,) going from ``a`` to ``b``
    (Newton's divided differences; the line through the two finite points where one power
    is nan, e.g. a grid point past the tip-Mach limit); nan where there are not enough
    distinct finite points or no such crossing in the bracket."""
    finite = np.isfinite(p3)
    two = finite.sum(axis=1) == 2
    if np.any(two):  # the unknown sample replaced by a copy of a known one: a line
        r3, p3 = r3.copy(), p3.copy()
        order = np.argsort(~finite, axis=1, kind="stable")  # the finite ones first
        fr = np.take_along_axis(r3, order, axis=1)
        fp = np.take_along_axis(p3, order, axis=1)
        r3[two] = np.c_[fr[two, :2], fr[two, :1]]
        p3[two] = np.c_[fp[two, :2], fp[two, :1]]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r0, r1, r2 = r3.T
        p0, p1, p2 = p3.T
        f01 = (p1 - p0) / (r1 - r0)
        f12 = (p2 - p1) / (r2 - r1)
        f012 = np.where(two, 0.0, (f12 - f01) / (r2 - r0))
        m = 0.5 * (a + b)
        e0, e1 = r0 - m, r1 - m
        c2 = f012
        c1 = f01 - f012 * (e0 + e1)
        c0 = p0 - f01 * e0 + f012 * e0 * e1 - thr
        disc = np.sqrt(c1 * c1 - 4.0 * c2 * c0)
        q = -0.5 * (c1 + np.where(c1 < 0, -disc, disc))  # stable roots q / c2, c0 / q
        roots = np.stack([q / c2, c0 / q, -c0 / c1])  # the last: the linear case
        d = np.sign(b - a)
        rising = (2.0 * c2 * roots + c1) * d > 0
        half = 0.5 * np.abs(b - a)
        inside = np.isfinite(roots) & (np.abs(roots) < half) & rising
        inside[2] &= ~np.isfinite(roots[0]) & ~np.isfinite(roots[1])
        pick = np.argmax(inside, axis=0)
        u = np.take_along_axis(roots, pick[None], 0)[0]
        return np.where(inside.any(axis=0), m + u, np.nan)


def _map_points(pm: PowerMap):
    """``points(rows, rpm)`` of :func:`flat_intervals` from the map alone: power linearly
    interpolated between grid points, feasible where both neighbours are."""
    g = pm.rpm

    def points(rows, rpm):
        rows, rpm = np.asarray(rows, dtype=int), np.asarray(rpm, dtype=float)
        j = np.clip(np.searchsorted(g, rpm) - 1, 0, g.size - 2)
        t = (rpm - g[j]) / (g[j + 1] - g[j])
        p = (1 - t) * pm.power[rows, j] + t * pm.power[rows, j + 1]
        ok = pm.feasible[rows, j] & pm.feasible[rows, j + 1]
        on = np.isclose(t, 0.0) | np.isclose(t, 1.0)  # on a grid point: that point alone
        jj = np.where(np.isclose(t, 1.0), j + 1, j)
        ok = np.where(on, pm.feasible[rows, jj], ok)
        p = np.where(on, pm.power[rows, jj], p)
        why = np.where(ok, "", np.where(np.isfinite(p), UNTRUSTED, NOT_REACHED))
        return p, ok, why

    return points


def limit_flags(rpm, tip_rpm, limits: Limits, bands=()) -> dict[str, np.ndarray]:
    """Per step, whether ``rpm`` sits on the tip-Mach limit (or past it: a baseline allowed
    there), the rpm range or a band edge."""
    rpm = np.asarray(rpm, dtype=float)
    edges = np.array([e for b in bands for e in (b.rpm_min, b.rpm_max)])
    on_edge = (np.abs(rpm[:, None] - edges[None, :]).min(axis=1) <= ON_LIMIT_RPM
               if edges.size else np.zeros(rpm.size, dtype=bool))
    return {"tip_mach": np.abs(rpm - tip_rpm) <= ON_LIMIT_RPM,
            "past_tip_mach": rpm > tip_rpm + ON_LIMIT_RPM,
            "rpm_min": rpm <= limits.rpm_min + ON_LIMIT_RPM,
            "rpm_max": rpm >= limits.rpm_max - ON_LIMIT_RPM,
            "band_edge": on_edge}


def crossings(rpm_a, rpm_b, step_numbers) -> list[str]:
    """Consecutive steps ``"i-j"`` between which ``rpm_a - rpm_b`` changes sign (a step
    where they are equal to within 0.5 rpm counts with the step before it)."""
    d = np.asarray(rpm_a, dtype=float) - np.asarray(rpm_b, dtype=float)
    sign = np.where(np.abs(d) <= ON_LIMIT_RPM, 0, np.sign(d))
    out, last, last_k = [], 0, -1
    for k, s in enumerate(sign):
        if s == 0:
            continue
        if last != 0 and s != last:
            out.append(f"{step_numbers[last_k]}-{step_numbers[k]}")
        last, last_k = s, k
    return out


def step_groups(mask, step_numbers) -> str:
    """'1, 2-22, 59-79': the steps where ``mask`` holds, as ranges."""
    steps = np.asarray(step_numbers)[np.asarray(mask, dtype=bool)]
    if steps.size == 0:
        return "none"
    cuts = np.flatnonzero(np.diff(steps) > 1)
    starts, ends = np.r_[steps[0], steps[cuts + 1]], np.r_[steps[cuts], steps[-1]]
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in zip(starts, ends, strict=True))


#: Power tolerances of the flat-interval diagnostics (fractions of the step minimum).
FLAT_FRACTIONS = (0.01, 0.03)


def flat_questions(pm: PowerMap, bands=(), optimum=None) -> tuple[list[str], list[FlatSpec]]:
    """The summary.json keys and :func:`flat_intervals_many` questions of
    :func:`schedule_diagnostics`: 1 % and 3 % around the multi optimum without and, with
    ``bands``, with the bands."""
    optimum = optimum or {}
    variants = {"": ((), optimum.get("relaxed"))}
    if bands:
        variants["_bands"] = (bands, optimum.get("bands"))
    keys, specs = [], []
    for suffix, (excluded, opt) in variants.items():
        rpm, power = (None, None) if opt is None else (np.asarray(x)[pm.steps] for x in opt)
        for f in FLAT_FRACTIONS:
            keys.append(f"within_{round(100 * f)}pct_rpm{suffix}")
            specs.append(FlatSpec(f, power, rpm, tuple(excluded)))
    return keys, specs


def schedule_diagnostics(mission, pm: PowerMap, schedules: dict, tip_rpm, limits: Limits,
                         bands=(), optimum=None, points=None, flat=None) -> dict:
    """The diagnostics of a run for summary.json: per schedule (name -> per-step rpm) the
    steps on each limit; per mapped step the rpm intervals within 1 % and 3 % of its minimum
    power around the optimum (:func:`flat_intervals`; ``optimum``: ``{"relaxed": (rpm,
    power), "bands": (rpm, power)}`` per step, the multi schedule's exact optimum without
    and with the bands, the minimum where it beats the grid; ``points``: the exact trim of
    :func:`flat_intervals`), with what ends each side, and with ``bands`` the same around
    the band-enforced optimum with the bands excluded; the steps where the first schedule's
    rpm crosses each other's. ``flat``: the answers to :func:`flat_questions`, computed
    already (:func:`diagnose_ahead`)."""
    keys, specs = flat_questions(pm, bands, optimum)
    if flat is None:
        flat = flat_intervals_many(pm, specs, points=points, limits=limits)
    answers = flat
    flat, flat_ends = {}, {}
    for key, fi in zip(keys, answers, strict=True):
        flat[key], flat_ends[f"{key}_ends"] = fi.rpm, [list(e) for e in fi.ends]
    step_no = mission.step
    limits_out = {}
    for name, rpm in schedules.items():
        flags = limit_flags(rpm, tip_rpm, limits, bands)
        limits_out[name] = {k: step_groups(v, step_no) for k, v in flags.items()}
    names = list(schedules)
    cross = {f"{names[0]} vs {n}": crossings(schedules[names[0]], schedules[n], step_no)
             for n in names[1:]}
    width = {k: v[:, 1] - v[:, 0] for k, v in flat.items()}
    return {
        "on_limit_steps": limits_out,
        "crossings": cross,
        "mapped_steps": step_no[pm.steps],
        **{k: np.round(v, 2) for k, v in flat.items()},
        **flat_ends,
        "median_width_rpm": {k: round(float(np.nanmedian(w)), 1) if np.any(np.isfinite(w))
                             else None for k, w in width.items()},
    }


@dataclass
class Ahead:
    """What :func:`diagnose` needs, computed while the 3-speed mode ran in another process
    (:func:`diagnose_ahead`): the power map over the multi and baseline rpm, and for the
    multi optimum ``optimum`` the answers to :func:`flat_questions` (None: not computed)."""

    power_map: PowerMap
    optimum: dict
    flat: list[FlatIntervals] | None = None


def _multi_optimum(result) -> dict | None:
    """The multi schedule's exact optimum per step without and with the bands (rpm, power)
    (:func:`schedule_diagnostics`)."""
    mu = result.modes.get("multi")
    return None if mu is None else {
        "relaxed": (mu.table_relaxed.rpm, mu.table_relaxed.power),
        "bands": (mu.table.rpm, mu.table.power)}


def _same_optimum(a: dict | None, b: dict | None) -> bool:
    if a is None or b is None:
        return a is b
    return a.keys() == b.keys() and all(
        np.array_equal(x, y, equal_nan=True) for k in a for x, y in zip(a[k], b[k], strict=True))


def diagnose_ahead(result, prop, rotor, more=lambda: True) -> Ahead:
    """What :func:`diagnose` would compute if the result's schedules so far (the multi mode
    and the fixed baselines, the 3-speed mode still running) were all: the power map and,
    if ``more()`` says so after it (the 3-speed mode not finished), the flat intervals
    around the multi optimum. :func:`diagnose` uses the map when the rpm range over every
    schedule is the same (the 3-speed rpm inside it) and the intervals when the map and the
    multi optimum are (the safeguard did not change the multi schedule); else it computes
    its own."""
    tip = result.modes["multi"].problem.tip_rpm
    rng = map_rpm_range(result.limits, list(result.schedules_rpm().values()), tip)
    pm = power_map(result.mission, prop, rotor, result.limits, rpm_range=rng)
    ahead = Ahead(pm, _multi_optimum(result))
    if more():
        ahead.flat = flat_intervals_many(pm, flat_questions(pm, result.bands, ahead.optimum)[1],
                                         points=_points(result, prop, rotor, pm),
                                         limits=result.limits)
    return ahead


def _points(result, prop, rotor, pm):
    """The exact trim of the power map's steps (:func:`exact_points`), as
    :func:`flat_intervals_many` calls it."""
    def points(rows, rpm):
        return exact_points(result.mission, rotor, result.limits, prop.twist75_rad,
                            pm.steps[rows], rpm)

    return points


def diagnose(result, prop, rotor=None) -> None:
    """Set ``result.power_map`` (over every schedule's rpm range, :func:`map_rpm_range`) and
    ``result.diagnostics`` (:func:`schedule_diagnostics`, the interval ends bisected on the
    exact trim) of a ScheduleResult; ``rotor`` (default: built from ``prop``) is the BEM rotor
    of the schedule. The time it takes is added to ``result.wall_s``."""
    t0 = time.perf_counter()
    schedules = result.schedules_rpm()
    some = next(iter(result.modes.values()), None)
    if some is None:
        return
    rotor = rotor if rotor is not None else Rotor.from_propellers([prop])
    tip = some.problem.tip_rpm
    rng = map_rpm_range(result.limits, list(schedules.values()), tip)
    ahead = result.diagnostics_ahead  # computed while the 3-speed mode ran: the same map?
    known = None if ahead is None else ahead.power_map
    pm = result.power_map = (known if known is not None and known.rpm.size == MAP_RPM_POINTS
                             and known.rpm[0] == rng[0] and known.rpm[-1] == rng[1] else
                             power_map(result.mission, prop, rotor, result.limits,
                                       rpm_range=rng))
    optimum = _multi_optimum(result)
    flat = (ahead.flat if known is pm and _same_optimum(ahead.optimum, optimum) else None)
    result.diagnostics = schedule_diagnostics(result.mission, pm, schedules, tip,
                                              result.limits, result.bands, optimum,
                                              _points(result, prop, rotor, pm), flat)
    result.wall_s += time.perf_counter() - t0


def diagnostics_lines(diag: dict) -> list[str]:
    """The console lines of :func:`schedule_diagnostics`."""
    lines = ["schedule diagnostics (exact BEM, pitch trimmed):"]
    for name, flags in diag["on_limit_steps"].items():
        on = [f"{k.replace('_', ' ')} at steps {v}" for k, v in flags.items() if v != "none"]
        lines.append(f"  {name}: rpm on " + ("; ".join(on) if on else "no limit"))
    w = diag["median_width_rpm"]
    lines.append("  rpm interval within 1 % / 3 % of a step's minimum power: median width "
                 f"{_fmt(w.get('within_1pct_rpm'))} / {_fmt(w.get('within_3pct_rpm'))} rpm")
    for pair, steps in diag["crossings"].items():
        lines.append(f"  {pair}: rpm cross between steps "
                     + (", ".join(steps) if steps else "nowhere"))
    return lines


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.0f}"
