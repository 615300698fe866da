"""Which steps share which rpm level in the optimal fixed-level (3-speed) baseline (issue 21).

The paper's 3-speed schedule flies the mission at three rpm levels. Which steps share a level
is part of the baseline: the phase-keyword mapping of
:data:`~propsched.schedule.mission.PHASE_KEYWORDS` (takeoff shares the climb level) fails
for a propeller whose climb level is capped by its top-of-climb tip-Mach limit below the rpm
its takeoff needs, although a schedule giving takeoff another level's rpm flies. So the
optimal baseline chooses the assignment as well as the levels:

* **Units.** The mission is cut into phase runs (maximal runs of consecutive steps with the
  same phase name). A step with its own ``rpm_level`` entry in the mission CSV keeps it (the
  user's choice); every other run is a unit the search assigns to one level.
* **Levels.** The levels the phase mapping uses (climb, cruise, descent for a full mission)
  plus any level the ``rpm_level`` column names: the number of levels is the user's, the
  search only decides which units share them.
* **Rule.** Minimum mission energy: over an rpm candidate set (a grid over the rpm limits
  and the feasibility edges of every unit, found to 1/128 of the candidate spacing by a
  crossing estimate confirmed with the grid points around it, :func:`edge_search`), each unit's
  energy curve E_u(rpm) = sum of its steps' exact-BEM power (pitch trimmed to the thrust)
  times their durations, infinite where some step is infeasible (thrust out of reach within
  the blade-angle limits, a section outside its trusted alpha range, past the tip-Mach
  limit). For K levels at rpm r_1..r_K the best assignment puts each free unit on the level
  where E_u is least, so the optimum over assignments AND levels is the minimum over K-sets
  of candidates of sum_u min_k E_u(r_k) — enumerated exactly (no heuristic; the test
  compares it with a brute force over every assignment). The 3-speed NLP then optimises the
  levels' rpm continuously for the chosen assignment, started at the search's levels (a
  feasible point).
* **Split runs.** When no assignment of whole phase runs flies (a run whose own steps need
  disjoint rpm), the search runs again with every free step a unit of its own, on at least
  three levels: the baseline then flies whenever some fixed three-level schedule can (on
  the candidate rpm).
* **Bands.** The search uses the schedule's relaxed constraints; if its assignment leaves
  a level no rpm outside the no-go bands, it is searched again with band rpm excluded.
* **Long missions.** Above :data:`MAX_SEARCH_STEPS` steps the phase mapping is kept
  unsearched (the curves would cost more than the 3-speed NLP).

The curves cost one vectorised trim per (step, candidate rpm) where the step's unit can fly
(the steps likeliest to fail first, :func:`_table`): ~1.5-2 s CPU for 103 steps.

When no assignment flies, :func:`binding_pairs` names, per failing level of the
phase-mapped assignment, the step that forces the level up (its thrust, or its trusted
alpha range) and the step that caps it (tip Mach, trusted range, the rpm limit), with the
numbers. (A level that only flies inside a no-go band is left to the band enumeration of the
3-speed NLP, which reports it.)
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field

import numpy as np

from propsched.atmosphere import isa
from propsched.bem import OK, Operating, tip_mach_rpm, trim_pitch
from propsched.schedule.branch import band_index
from propsched.schedule.diagnostics import step_groups
from propsched.schedule.limits import Limits
from propsched.schedule.mission import LEVELS, Mission, level_for_phase, valid_level_name

#: Uniform rpm grid points of the curves (the unit edges come on top).
GRID_POINTS = 25
#: Bisection steps of a unit's feasibility edge (grid spacing / 2^k: 0.3 rpm at 800-3000).
EDGE_BISECTIONS = 7
#: Largest number of level tuples enumerated (ordered tuples with user-named levels).
MAX_TUPLES = 4_000_000
#: Longest mission searched (the curves cost one trim per step and candidate rpm).
MAX_SEARCH_STEPS = 600

_STEP = re.compile(r"step (\d+)")

# why a (step, rpm) point is infeasible (UNTRIMMED: not trimmed, another step of its unit
# fails at that rpm, see :func:`_table`)
FEASIBLE, THRUST_HIGH, THRUST_LOW, NO_STATE, UNTRUSTED, TIP_MACH, UNTRIMMED = range(7)


@dataclass
class PowerCurves:
    """Exact power of every step over candidate rpm (SI; rpm in rpm); a point whose unit
    fails there may be UNTRIMMED (power inf; :func:`complete` trims it)."""

    rpm: np.ndarray  # (C,) sorted candidates
    power: np.ndarray  # (N, C) [W], inf where infeasible
    cause: np.ndarray  # (N, C) int: FEASIBLE or why not
    worst_section: np.ndarray  # (N, C) section index furthest outside its trusted range
    worst_alpha: np.ndarray  # (N, C) its angle of attack [rad]
    tip_rpm: np.ndarray  # (N,)
    r_over_R: np.ndarray  # (S,) the sections' radius fraction
    alpha_margin: np.ndarray | None = None  # (N, C) of _evaluate [rad] (edge estimates)
    thrust_deficit: np.ndarray | None = None  # (N, C) of _evaluate (edge estimates)

    @property
    def feasible(self) -> np.ndarray:
        return self.cause == FEASIBLE


def _evaluate(rotor, mission: Mission, limits: Limits, twist75: float, steps, rpm):
    """Per (step, rpm) pair: power [W] (inf if infeasible), cause, worst section, its alpha
    the trusted-alpha margin [rad] (the least distance of a section's angle of attack
    inside its trusted range, negative outside; nan where the pitch was not trimmed) and the
    thrust deficit ln(max thrust / thrust) where the thrust is out of reach (else nan)."""
    steps = np.asarray(steps, dtype=int)
    rpm = np.asarray(rpm, dtype=float)
    n = steps.size
    power = np.full(n, np.inf)
    cause = np.full(n, TIP_MACH)
    worst = np.zeros(n, dtype=int)
    walpha = np.zeros(n)
    margin = np.full(n, np.nan)
    deficit = np.full(n, np.nan)
    a = np.asarray(isa(mission.altitude_m[steps]).speed_of_sound_mps, float)
    tip = tip_mach_rpm(rotor_radius(rotor), mission.velocity_mps[steps], a, limits.tip_mach_max)
    below = rpm <= tip + 1e-6
    k = np.flatnonzero(below)
    if k.size:
        s = steps[k]
        op = Operating.flight(mission.velocity_mps[s], rpm[k], mission.altitude_m[s])
        tr = trim_pitch(rotor, op, mission.thrust_N[s],
                        pitch_bounds=limits.pitch_offset_bounds(twist75), xtol=1e-6)
        res = tr.result
        reach, ok = tr.reachable[0], res.status[0] == OK
        trusted = res.alpha_trusted[0]  # (P, S)
        c = np.where(~reach, np.where(tr.max_thrust[0] < mission.thrust_N[s], THRUST_HIGH,
                                      THRUST_LOW),
                     np.where(~ok, NO_STATE, np.where(trusted.all(axis=-1), FEASIBLE,
                                                      UNTRUSTED)))
        cause[k] = c
        power[k] = np.where(c == FEASIBLE, res.power[0], np.inf)
        # the first section outside its trusted range (named in the reasons)
        alpha = res.alpha[0]
        w = np.argmax(~trusted, axis=-1)
        worst[k] = w
        walpha[k] = alpha[np.arange(k.size), w]
        lo, hi = _trusted_range(rotor, res)
        inside = np.minimum(alpha - lo[0], hi[0] - alpha).min(axis=-1)
        margin[k] = np.where(reach & ok, inside, np.nan)
        tmax = tr.max_thrust[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            deficit[k] = np.where((c == THRUST_HIGH) & (tmax > 0),
                                  np.log(tmax / mission.thrust_N[s]), np.nan)
    return power, cause, worst, walpha, margin, deficit


def _trusted_range(rotor, res):
    """The trusted alpha range (lo, hi) [rad] at the elements of the BEM result ``res``."""
    pol = rotor.polars
    if getattr(pol, "trusted_range", None) is None:
        return pol.alpha_trusted_min[:, None, :], pol.alpha_trusted_max[:, None, :]
    lo, hi = pol.trusted_range(res.re)
    return np.broadcast_to(lo, res.alpha.shape), np.broadcast_to(hi, res.alpha.shape)


def rotor_radius(rotor) -> float:
    """Tip radius [m] of the (single-propeller) BEM rotor."""
    return float(np.asarray(rotor.r_tip).ravel()[0])


def units_of(mission: Mission, per_step: bool = False
             ) -> tuple[np.ndarray, list[str], np.ndarray]:
    """``(unit per step, unit phase names, pinned level per unit or '')``: the phase runs
    (maximal runs of one phase name; with ``per_step`` every step); a step with its own
    rpm_level entry is a unit of its own pinned to that level."""
    given = mission.rpm_level_given
    unit = np.zeros(mission.n_steps, dtype=int)
    names, pinned = [], []
    for i, ph in enumerate(mission.phase):
        pin = str(given[i]) if given is not None and given[i] else ""
        new = (per_step or i == 0 or pin or pinned[-1] or ph != mission.phase[i - 1])
        if new:
            names.append(str(ph))
            pinned.append(pin)
        unit[i] = len(names) - 1
    return unit, names, np.array(pinned, dtype=object)


def default_levels(mission: Mission) -> np.ndarray:
    """The phase-keyword level of every step (the mission's own rpm_level where given)."""
    given = mission.rpm_level_given
    out = [str(given[i]) if given is not None and given[i]
           else (level_for_phase(ph) or mission.rpm_level[i]) for i, ph in
           enumerate(mission.phase)]
    return np.array(out)


def power_curves(mission: Mission, rotor, limits: Limits, twist75: float, unit,
                 bands=()) -> PowerCurves:
    """The exact power of every step over the candidate rpm: a uniform grid over the rpm
    limits (up to the highest tip-Mach rpm), every unit's tip-Mach rpm, the band edges, and
    every unit's feasibility edges (:func:`_unit_edges`). A step is trimmed only where the
    steps of its unit likeliest to fail all fly (:func:`_table`; UNTRIMMED elsewhere, where
    its unit's energy is infinite whatever its power: :func:`complete` trims the rest)."""
    a = np.asarray(isa(mission.altitude_m).speed_of_sound_mps, float)
    tip = tip_mach_rpm(rotor_radius(rotor), mission.velocity_mps, a, limits.tip_mach_max)
    top = min(limits.rpm_max, float(np.max(tip)))
    lo = limits.rpm_min
    grid = np.linspace(lo, max(top, lo), GRID_POINTS)
    unit_tip = np.array([tip[unit == u].min() for u in range(unit.max() + 1)])
    extra = [unit_tip[(unit_tip >= lo) & (unit_tip <= limits.rpm_max)]]
    for b in bands:
        extra.append(np.array([b.rpm_min, b.rpm_max]))
    cand = np.unique(np.round(np.concatenate([grid, *extra]), 3))
    cand = cand[(cand >= lo - 1e-9) & (cand <= limits.rpm_max + 1e-9)]

    def table(rpm):
        return _table(rotor, mission, limits, twist75, rpm, unit, tip)

    power, cause, worst, walpha, margin, deficit = table(cand)
    edges = _unit_edges(mission, rotor, limits, twist75, unit, cand, cause == FEASIBLE,
                        margin, tip, deficit, cause == UNTRIMMED)
    edges = np.setdiff1d(np.round(edges, 3), cand)
    if edges.size:
        more = table(edges)
        allc = np.concatenate([cand, edges])
        order = np.argsort(allc)
        power, cause, worst, walpha, margin, deficit = (
            np.concatenate([x, y], axis=1)[:, order] for x, y in
            zip((power, cause, worst, walpha, margin, deficit), more, strict=True))
        cand = allc[order]
    r_over_r = (np.asarray(rotor.r)[0, 0] / rotor_radius(rotor)).copy()
    return PowerCurves(rpm=cand, power=power, cause=cause, worst_section=worst,
                       worst_alpha=walpha, tip_rpm=tip, r_over_R=r_over_r,
                       alpha_margin=margin, thrust_deficit=deficit)


def _table(rotor, mission, limits, twist75, rpm, unit, tip) -> list[np.ndarray]:
    """:func:`_evaluate` over (step, ``rpm``) as (N, C) arrays, in two trim calls: first the
    steps of each unit likeliest to fail (its first and last, its highest and lowest thrust,
    its lowest tip-Mach rpm), then the others only at the rpm where those all fly. Where one
    of them fails the unit's energy is infinite whatever the others' power, so the others
    are left UNTRIMMED there (power inf)."""
    n, c = mission.n_steps, rpm.size
    first = np.zeros(n, dtype=bool)
    for u in range(unit.max() + 1):
        m = np.flatnonzero(unit == u)
        first[m[[0, -1, np.argmax(mission.thrust_N[m]), np.argmin(mission.thrust_N[m]),
                 np.argmin(tip[m])]]] = True
    out = [np.full((n, c), np.inf), np.full((n, c), UNTRIMMED), np.zeros((n, c), dtype=int),
           np.zeros((n, c)), np.full((n, c), np.nan), np.full((n, c), np.nan)]
    rows = np.flatnonzero(first)
    for pts in (np.repeat(rows, c), None):
        if pts is None:  # the other steps where every first step of their unit flies
            fly = np.ones((unit.max() + 1, c), dtype=bool)
            np.logical_and.at(fly, unit[rows], out[1][rows] == FEASIBLE)
            si, ci = np.nonzero(~first[:, None] & fly[unit])
        else:
            si, ci = pts, np.tile(np.arange(c), rows.size)
        if si.size:
            for o, v in zip(out, _evaluate(rotor, mission, limits, twist75, si, rpm[ci]),
                            strict=True):
                o[si, ci] = v
    return out


def complete(curves: PowerCurves, mission: Mission, rotor, limits: Limits, twist75: float
             ) -> PowerCurves:
    """``curves`` with every UNTRIMMED point trimmed (for the per-step feasibility of the
    split runs and of :func:`binding_pairs`)."""
    si, ci = np.nonzero(curves.cause == UNTRIMMED)
    if si.size == 0:
        return curves
    arrays = [a.copy() for a in (curves.power, curves.cause, curves.worst_section,
                                 curves.worst_alpha, curves.alpha_margin,
                                 curves.thrust_deficit)]
    for o, v in zip(arrays, _evaluate(rotor, mission, limits, twist75, si, curves.rpm[ci]),
                    strict=True):
        o[si, ci] = v
    power, cause, worst, walpha, margin, deficit = arrays
    return PowerCurves(rpm=curves.rpm, power=power, cause=cause, worst_section=worst,
                       worst_alpha=walpha, tip_rpm=curves.tip_rpm, r_over_R=curves.r_over_R,
                       alpha_margin=margin, thrust_deficit=deficit)


def _unit_edges(mission, rotor, limits, twist75, unit, cand, feasible, margin=None,
                tip=None, deficit=None, untrimmed=None) -> np.ndarray:
    """rpm where each unit's feasibility (every step of it feasible) changes between two
    neighbouring candidates ``a``, ``b``: the last feasible point of the 2^EDGE_BISECTIONS
    grid of [a, b] before an infeasible one, counted from the feasible side (the point the
    bisection of the interval finds, to (b - a) / 2^EDGE_BISECTIONS; vectorised over all
    edges), found by estimate and confirmation (:func:`edge_search`).

    The estimate of the quantity that crosses its limit: the unit's tip-Mach rpm (``tip``
    (N,)) where the tip-Mach limit fails; the trusted-alpha margin (``margin`` (N, C) of
    :func:`_evaluate`) interpolated between the bracket's ends where the trusted range
    fails; the thrust deficit (``deficit`` (N, C)) extrapolated from the infeasible side
    where the thrust is out of reach (``untrimmed``: points without these, not failing)."""
    n_units = unit.max() + 1
    fu = np.array([feasible[unit == u].all(axis=0) for u in range(n_units)])  # (U, C)
    uu, jj = np.nonzero(fu[:, :-1] != fu[:, 1:])
    if uu.size == 0:
        return np.zeros(0)
    good_low = fu[uu, jj]  # feasible at the lower candidate
    a, b = cand[jj].astype(float), cand[jj + 1].astype(float)
    ok_side = np.where(good_low, a, b)
    bad_side = np.where(good_low, b, a)
    members = [np.flatnonzero(unit == u) for u in range(n_units)]
    steps = np.concatenate([members[u] for u in uu])
    owner = np.repeat(np.arange(uu.size), [members[u].size for u in uu])
    c_ok, c_bad = np.where(good_low, jj, jj + 1)[owner], np.where(good_low, jj + 1, jj)[owner]
    nan = np.full(steps.size, np.nan)
    fly_bad = feasible[steps, c_bad] | (False if untrimmed is None else
                                        untrimmed[steps, c_bad])
    m_ok = _unit_margin(uu.size, owner, feasible[steps, c_ok],
                        nan if margin is None else margin[steps, c_ok])
    m_bad = _unit_margin(uu.size, owner, fly_bad,
                         nan if margin is None else margin[steps, c_bad])
    d_bad = _unit_margin(uu.size, owner, fly_bad,
                         nan if deficit is None else deficit[steps, c_bad])
    known = np.full(uu.size, np.nan)
    if tip is not None:
        at_tip = np.zeros(uu.size, dtype=bool)
        np.logical_or.at(at_tip, owner, bad_side[owner] > tip[steps] + 1e-6)
        low_tip = np.full(uu.size, np.inf)
        np.minimum.at(low_tip, owner, tip[steps])
        known = np.where(at_tip & (bad_side > ok_side), low_tip, np.nan)

    def unit_feasible(rpm, edges):
        """(feasible, alpha margin, thrust deficit) of each of ``edges`` at its ``rpm``:
        one trim call."""
        st = np.concatenate([members[u] for u in uu[edges]])
        own = np.repeat(np.arange(edges.size), [members[u].size for u in uu[edges]])
        _, cause, _, _, mar, dfc = _evaluate(rotor, mission, limits, twist75, st, rpm[own])
        fly = cause == FEASIBLE
        ok = np.ones(edges.size, dtype=bool)
        np.logical_and.at(ok, own, fly)
        return (ok, _unit_margin(edges.size, own, fly, mar),
                _unit_margin(edges.size, own, fly, dfc))

    index = edge_search(ok_side, bad_side, EDGE_BISECTIONS, unit_feasible, m_ok, m_bad, d_bad,
                        known)
    return grid_point(ok_side, bad_side, index, EDGE_BISECTIONS)


def _unit_margin(n_edges, owner, fly, margin) -> np.ndarray:
    """Per edge, the least ``margin`` of its steps where every step flies, else the least
    of the failing steps' (nan if one of those has none)."""
    all_fly = np.ones(n_edges, dtype=bool)
    np.logical_and.at(all_fly, owner, fly)
    use = all_fly[owner] | ~fly
    out = np.full(n_edges, np.inf)
    with np.errstate(invalid="ignore"):
        np.minimum.at(out, owner[use], margin[use])  # nan propagates: no estimate
    return np.where(np.isinf(out), np.nan, out)


def grid_point(ok_side, bad_side, index, levels: int) -> np.ndarray:
    """The point ``index`` of the 2^levels grid from ``ok_side`` to ``bad_side``, by the
    arithmetic of a bisection that ends there (bit for bit its last feasible midpoint)."""
    ok, bad = np.array(ok_side, float), np.array(bad_side, float)
    lo, hi = np.zeros(ok.size, dtype=np.int64), np.full(ok.size, 2 ** levels)
    for _ in range(levels):
        mid, m = 0.5 * (ok + bad), (lo + hi) // 2
        take = m <= index
        ok, bad = np.where(take, mid, ok), np.where(take, bad, mid)
        lo, hi = np.where(take, m, lo), np.where(take, hi, m)
    return ok


#: Estimate-and-confirm rounds of an edge before it is bisected.
EDGE_ESTIMATES = 3


def edge_search(ok_side, bad_side, levels: int, probe, m_ok, m_bad, d_bad, known
                ) -> np.ndarray:
    """Index (0 .. 2^levels - 1) of the last feasible point of the 2^levels grid from each
    ``ok_side`` (feasible) to ``bad_side`` (not) before an infeasible one: the answer of
    ``levels`` bisection rounds where feasibility changes once in the interval, in fewer
    points and rounds (the idea of the interval-end search of
    :mod:`propsched.schedule.diagnostics`: a crossing estimate confirmed by the two grid
    points around it; an edge's first interpolated estimate also probes one more grid
    point either side, an eighth of the bracket away).
    ``probe(rpm, edges)`` -> (feasible, margin, deficit) at one rpm per
    entry of ``edges`` (one batch per round). The estimate: ``known`` (an rpm, nan: none;
    its first round only); else the ``margin`` (positive where feasible, e.g. inside the
    trusted alpha range;
    ``m_ok``, ``m_bad`` at the ends) interpolated between the bracket's ends; else the
    ``deficit`` (negative where infeasible, known there only; ``d_bad``) extrapolated
    through the bracket's infeasible end and the infeasible point before it. An edge
    without an estimate (or after :data:`EDGE_ESTIMATES` rounds with one) probes its
    bracket's quarters."""
    ok, bad = np.asarray(ok_side, float), np.asarray(bad_side, float)
    n, full = ok.size, 2 ** levels
    lo, hi = np.zeros(n, dtype=np.int64), np.full(n, full, dtype=np.int64)
    m_lo, m_hi = np.array(m_ok, float), np.array(m_bad, float)
    d_hi, d_prev = np.array(d_bad, float), np.full(n, np.nan)
    i_prev = np.full(n, -1, dtype=np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        from_known = (np.asarray(known, float) - ok) / ((bad - ok) / full)
    tries = np.zeros(n, dtype=int)
    while np.any(hi - lo > 1):
        e = np.flatnonzero(hi - lo > 1)
        with np.errstate(invalid="ignore", divide="ignore"):
            from_margin = lo[e] + m_lo[e] / (m_lo[e] - m_hi[e]) * (hi[e] - lo[e])
            from_deficit = hi[e] - d_hi[e] * (hi[e] - i_prev[e]) / (d_hi[e] - d_prev[e])
        from_deficit = np.where(i_prev[e] >= 0, from_deficit, np.nan)
        exact = np.isfinite(from_known[e]) & (tries[e] == 0)
        est = np.where(exact, from_known[e],
                       np.where(np.isfinite(from_margin), from_margin, from_deficit))
        use = np.isfinite(est) & (tries[e] < EDGE_ESTIMATES)
        wide = use & ~exact
        tries[e[use]] += 1
        pts = set()
        for i, q in enumerate(e):
            width = int(hi[q] - lo[q])
            if use[i]:  # the pair around the estimate (first: and one either side of it)
                k = int(min(max(math.floor(est[i]), lo[q]), hi[q] - 1))
                w = max(1, width // 8) if wide[i] else 0
                cand = (k - w, k, k + 1, k + 1 + w)
            else:  # the bracket's quarters
                cand = tuple(int(lo[q] + width * j // 4) for j in (1, 2, 3))
            pts.update((q, c) for c in cand if lo[q] < c < hi[q])
        pts = sorted(pts)
        edge = np.array([q[0] for q in pts], dtype=np.int64)
        idx = np.array([q[1] for q in pts], dtype=np.int64)
        fly, mar, dfc = probe(grid_point(ok[edge], bad[edge], idx, levels), edge)
        for j in range(edge.size - 1, -1, -1):  # infeasible points from the bad side first
            q, i = edge[j], idx[j]
            if not fly[j] and lo[q] < i < hi[q]:
                i_prev[q], d_prev[q] = hi[q], d_hi[q]
                hi[q], m_hi[q], d_hi[q] = i, mar[j], dfc[j]
        for j in range(edge.size):
            q, i = edge[j], idx[j]
            if fly[j] and lo[q] < i < hi[q]:
                lo[q], m_lo[q] = i, mar[j]
    return lo


@dataclass
class SearchResult:
    """The optimum of :func:`best_assignment` (candidate indices; inf energy: none flies)."""

    energy: float
    level_rpm_index: np.ndarray  # (K,) candidate index of each level
    unit_level: np.ndarray  # (U,) level index of each unit


def best_assignment(unit_energy: np.ndarray, pinned: np.ndarray, n_levels: int,
                    allowed=None) -> SearchResult:
    """Minimum over level rpm (candidate indices, one per level) and unit -> level
    assignment of the total energy sum_u E[u, r_level(u)] (``unit_energy`` (U, C), inf where
    infeasible); ``pinned`` (U,) level index of a unit the user pinned, -1 where free;
    ``allowed`` (C,) bool candidates a level may use. Exact: enumerates every rpm tuple
    (ordered for the levels with pinned units, a set of distinct candidates for the others,
    which are interchangeable) and puts each free unit on its cheapest level of the tuple.
    Infinite energy when none flies or the tuples exceed :data:`MAX_TUPLES`."""
    E = np.asarray(unit_energy, dtype=float)
    n_cand = E.shape[1]
    idx = np.arange(n_cand) if allowed is None else np.flatnonzero(allowed)
    lv_pinned = sorted(set(pinned[pinned >= 0].tolist()))
    lv_other = [k for k in range(n_levels) if k not in lv_pinned]
    n_other = min(len(lv_other), idx.size)
    count = idx.size ** len(lv_pinned) * math.comb(idx.size, n_other)
    none = SearchResult(math.inf, np.zeros(n_levels, dtype=int), np.maximum(pinned, 0))
    if idx.size == 0 or count > MAX_TUPLES:
        return none
    part_p = (np.array(np.meshgrid(*[idx] * len(lv_pinned), indexing="ij")).reshape(
        len(lv_pinned), -1).T if lv_pinned else np.zeros((1, 0), dtype=np.int64))
    m = math.comb(idx.size, n_other)
    part_o = np.fromiter(itertools.chain.from_iterable(itertools.combinations(idx, n_other)),
                         dtype=np.int64, count=m * n_other).reshape(m, n_other)
    tuples = np.empty((part_p.shape[0] * m, n_levels), dtype=np.int64)
    cols = lv_pinned + lv_other[:n_other]
    tuples[:, cols] = np.concatenate([np.repeat(part_p, m, axis=0),
                                      np.tile(part_o, (part_p.shape[0], 1))], axis=1)
    for k in lv_other[n_other:]:  # more levels than candidates: unused copies
        tuples[:, k] = tuples[:, cols[-1]]
    free = pinned < 0
    ef = E[free]
    best_e, best_t = math.inf, None
    for start in range(0, tuples.shape[0], 200_000):
        c = tuples[start:start + 200_000]
        total = ef[:, c].min(axis=2).sum(axis=0) if ef.size else np.zeros(c.shape[0])
        for u in np.flatnonzero(~free):
            total = total + E[u, c[:, pinned[u]]]
        j = int(np.argmin(total))
        if total[j] < best_e:
            best_e, best_t = float(total[j]), c[j]
    if best_t is None:
        return none
    lev = np.where(free, np.argmin(E[:, best_t], axis=1), pinned)
    return SearchResult(best_e, best_t, lev.astype(int))


@dataclass
class LevelAssignment:
    """The step -> level assignment of the optimal fixed-level baseline and how it was
    chosen (see the module docstring)."""

    level_of_step: np.ndarray  # (N,) level names
    level_rpm: dict  # level -> rpm of the search (the NLP then refines it) [rpm]
    energy_J: float  # the search's energy (inf: no assignment flies)
    default_energy_J: float  # the phase-mapped assignment at its best common rpm (inf: none)
    searched: bool  # False: every step's level is the user's (rpm_level column)
    changed: list[dict] = field(default_factory=list)  # units moved off their phase level
    reasons: list[str] = field(default_factory=list)  # binding pairs when none flies
    curves: PowerCurves | None = None
    split_runs: bool = False  # no assignment of whole phase runs flies: single steps
    skipped: str = ""  # why the search did not run (the phase mapping is then kept)

    @property
    def feasible(self) -> bool:
        """Whether the search found an assignment that flies (or did not search)."""
        return bool(self.skipped) or math.isfinite(self.energy_J)

    def infeasible_report(self, mission: Mission) -> dict:
        """summary.json's ``infeasible_baselines`` entry when no assignment flies: the
        binding pair of every failing level of the phase-mapped assignment."""
        steps = sorted({int(s) for r in self.reasons for s in _STEP.findall(r)})
        levels = [r.split(":", 1)[0].removeprefix("level ") for r in self.reasons]
        n_lev = len(dict.fromkeys(default_levels(mission).tolist()))
        what = (f"no assignment of the mission's phase runs to {n_lev} rpm levels flies "
                "every step; phase-mapped levels: " if self.searched else
                "the mission's rpm_level assignment does not fly every step: ")
        return {"feasible": False, "steps": steps, "variables": levels,
                "reason": (what
                           + "; ".join(self.reasons or ["(no single level fails alone)"])),
                "fix": "raise the capping limit named (e.g. tip_mach_max), or give the "
                       "forcing steps a level of their own (rpm_level column); the "
                       "multi-rpm schedule is unaffected"}

    def summary(self, mission: Mission) -> dict:
        """summary.json's ``assignment`` entry of the 3-speed mode."""
        units = []
        for lev in dict.fromkeys(self.level_of_step.tolist()):
            mask = self.level_of_step == lev
            units.append({"level": lev, "steps": step_groups(mask, mission.step),
                          "phases": sorted(set(mission.phase[mask].tolist()))})
        return {"rule": "minimum mission energy over the phase-run -> level assignments "
                        "(steps with an rpm_level entry keep it) and the levels' rpm; single "
                        "steps when no assignment of whole phase runs flies",
                "searched": self.searched, "split_phase_runs": self.split_runs,
                "skipped": self.skipped or None, "levels": units,
                "moved_from_phase_mapping": self.changed,
                "energy_search_kWh": _kwh(self.energy_J),
                "energy_phase_mapping_kWh": _kwh(self.default_energy_J),
                "level_rpm_search": {k: round(v, 1) for k, v in self.level_rpm.items()}}

    def headline(self, mission: Mission) -> str:
        """One line for the printout: the levels and their steps, and what moved."""
        parts = [f"{lev} {step_groups(self.level_of_step == lev, mission.step)}"
                 for lev in dict.fromkeys(self.level_of_step.tolist())]
        moved = "; ".join(f"{c['phase']} (steps {c['steps']}) on {c['level']} instead of "
                          f"{c['phase_level']}" for c in self.changed)
        if self.skipped:
            rule = self.skipped
        elif not self.searched:
            rule = "the user's rpm_level"
        elif not self.changed:
            rule = "phase mapping (already the minimum-energy assignment)"
        else:
            rule = ("phase runs split, no assignment of whole runs flies; " if self.split_runs
                    else "") + f"minimum-energy assignment: {moved}"
        return "three-speed assignment [steps]: " + ", ".join(parts) + f" ({rule})"


def _kwh(e: float):
    return round(e / 3.6e6, 4) if math.isfinite(e) else None


def _level_names(mission: Mission, pinned) -> list[str]:
    default = default_levels(mission)
    used = list(dict.fromkeys(default.tolist()))
    names = [lev for lev in LEVELS if lev in used] + [lev for lev in used if lev not in LEVELS]
    for p in pinned:
        if p and p not in names:
            names.append(p)
    return names


def _name_levels(search: SearchResult, pinned, default_unit_level, weight) -> list[int]:
    """Level index -> name index: a level with pinned units keeps its name; the others are
    interchangeable and are named so that the most step time keeps its phase-mapped level."""
    k = search.level_rpm_index.size
    fixed = set(pinned[pinned >= 0].tolist())
    other = [j for j in range(k) if j not in fixed]
    best, out = -1.0, list(range(k))
    for perm in itertools.permutations(other):
        name = list(range(k))
        for j, p in zip(other, perm, strict=True):
            name[j] = p
        score = float(np.sum(weight[np.array(name)[search.unit_level] == default_unit_level]))
        if score > best:
            best, out = score, name
    return out


def assign_levels(mission: Mission, rotor, limits: Limits, twist75: float, bands=(),
                  curves: PowerCurves | None = None) -> LevelAssignment:
    """The minimum-energy step -> level assignment (module docstring) with the search's
    level rpm, the phase-mapped assignment's energy and, when none flies, the binding
    pairs (:func:`binding_pairs`). Units are the phase runs; when no assignment of them
    flies, single steps (contiguous groups of any length) on at least three levels (the
    3-speed schedule's, a mission of fewer phase levels gets the unused ones). A mission of
    more than :data:`MAX_SEARCH_STEPS` steps keeps the phase mapping (``skipped``)."""
    default_lev = default_levels(mission)
    if mission.n_steps > MAX_SEARCH_STEPS:
        return LevelAssignment(level_of_step=default_lev, level_rpm={}, energy_J=math.nan,
                               default_energy_J=math.nan, searched=False,
                               skipped=f"{mission.n_steps} steps > {MAX_SEARCH_STEPS}: the "
                                       "phase mapping, not searched")
    unit, unit_phase, pinned_name = units_of(mission)
    if curves is None:
        curves = power_curves(mission, rotor, limits, twist75, unit, bands)
    names = _level_names(mission, pinned_name)
    out = _assign(mission, curves, unit, unit_phase, pinned_name, names, default_lev, bands)
    if not out.feasible:  # the per-step feasibility of every point is needed below
        curves = complete(curves, mission, rotor, limits, twist75)
    if not out.feasible and out.searched:  # split the phase runs: any step on any level
        step_unit, step_phase, step_pin = units_of(mission, per_step=True)
        bad = [u for u in range(unit.max() + 1)
               if not np.any(curves.feasible[unit == u].all(axis=0))]
        steps = np.flatnonzero(np.isin(unit, bad))
        curves = _with_edges(mission, rotor, limits, twist75, curves, steps)
        three = names + [lev for lev in LEVELS if lev not in names][:max(0, len(LEVELS)
                                                                          - len(names))]
        split = _assign(mission, curves, step_unit, step_phase, step_pin, three, default_lev,
                        bands)
        split.default_energy_J, split.split_runs = out.default_energy_J, True
        out = split
    if not out.feasible:
        out.reasons = binding_pairs(mission, rotor, limits, twist75, curves, default_lev)
    return out


def _with_edges(mission, rotor, limits, twist75, curves: PowerCurves, steps) -> PowerCurves:
    """``curves`` with the feasibility edges of each of ``steps`` alone added."""
    if len(steps) == 0:
        return curves
    unit = np.full(mission.n_steps, -1)
    unit[steps] = np.arange(len(steps))
    sub = np.asarray(steps)
    edges = _unit_edges(mission.flight_of(sub), rotor, limits, twist75, np.arange(sub.size),
                        curves.rpm, curves.feasible[sub], _rows(curves.alpha_margin, sub),
                        curves.tip_rpm[sub], _rows(curves.thrust_deficit, sub))
    edges = np.setdiff1d(np.round(edges, 3), curves.rpm)
    if edges.size == 0:
        return curves
    n = mission.n_steps
    si, ci = np.divmod(np.arange(n * edges.size), edges.size)
    more = [v.reshape(n, edges.size) for v in
            _evaluate(rotor, mission, limits, twist75, si, edges[ci])]
    allc = np.concatenate([curves.rpm, edges])
    order = np.argsort(allc)
    nan = np.full((n, curves.rpm.size), np.nan)
    have = (curves.power, curves.cause, curves.worst_section, curves.worst_alpha,
            nan if curves.alpha_margin is None else curves.alpha_margin,
            nan if curves.thrust_deficit is None else curves.thrust_deficit)
    power, cause, worst, walpha, margin, deficit = (
        np.concatenate([x, y], axis=1)[:, order] for x, y in zip(have, more, strict=True))
    return PowerCurves(rpm=allc[order], power=power, cause=cause, worst_section=worst,
                       worst_alpha=walpha, tip_rpm=curves.tip_rpm, r_over_R=curves.r_over_R,
                       alpha_margin=margin, thrust_deficit=deficit)


def _rows(table, rows):
    return None if table is None else table[rows]


def _assign(mission, curves, unit, unit_phase, pinned_name, names, default_lev,
            bands) -> LevelAssignment:
    """The search over the assignments of ``unit`` (per step) to the levels ``names``."""
    n_units = unit.max() + 1
    dflt_unit = np.array([names.index(default_lev[unit == u][0]) for u in range(n_units)])
    pinned = np.array([names.index(p) if p else -1 for p in pinned_name])
    E = np.zeros((n_units, curves.rpm.size))
    np.add.at(E, unit, curves.power * mission.duration_s[:, None])
    weight = np.bincount(unit, weights=mission.duration_s, minlength=n_units)
    default = _fixed_assignment(E, dflt_unit, len(names))
    searched = bool(np.any(pinned < 0))
    search = best_assignment(E, pinned, len(names))
    if not math.isfinite(search.energy) and math.isfinite(default.energy):
        search, searched = default, False  # too many tuples to enumerate: the phase mapping
    if bands and math.isfinite(search.energy):
        free_rpm = band_index(curves.rpm, list(bands)) < 0
        if not np.all(free_rpm[search.level_rpm_index]):
            # some level only flies inside a band: can another assignment stay clear?
            if not _level_has_band_free_rpm(E, search, free_rpm):
                again = best_assignment(E, pinned, len(names), allowed=free_rpm)
                if math.isfinite(again.energy):
                    search = again
    order = _name_levels(search, pinned, dflt_unit, weight)
    label = [names[order[j]] for j in range(len(names))]
    for j in set(search.unit_level.tolist()):  # a level none of whose steps has its name
        on = np.flatnonzero(search.unit_level == j)  # is named after its longest phase run
        if pinned[on].max() < 0 and not np.any(dflt_unit[on] == order[j]):
            own = unit_phase[on[np.argmax(weight[on])]].strip().lower()
            if valid_level_name(own) and own not in label:
                label[j] = own
    unit_name = np.array([label[j] for j in search.unit_level])
    level_rpm = {label[j]: float(curves.rpm[search.level_rpm_index[j]])
                 for j in sorted(set(search.unit_level.tolist()))}
    feasible = math.isfinite(search.energy)
    level_of_step = unit_name[unit] if feasible else default_lev
    moved = np.zeros(mission.n_steps, dtype=bool)
    if feasible:
        moved = unit_name[unit] != np.array(names)[dflt_unit[unit]]
    changed = []
    for i in np.flatnonzero(moved):  # consecutive moved steps of one phase and level: one
        key = (str(mission.phase[i]), str(level_of_step[i]), str(default_lev[i]))
        if changed and changed[-1]["key"] == key and changed[-1]["last"] == i - 1:
            changed[-1]["last"] = i
        else:
            changed.append({"key": key, "first": i, "last": i})
    changed = [{"phase": c["key"][0], "level": c["key"][1], "phase_level": c["key"][2],
                "steps": step_groups(np.isin(np.arange(mission.n_steps),
                                             np.arange(c["first"], c["last"] + 1)),
                                     mission.step)} for c in changed]
    return LevelAssignment(level_of_step=np.asarray(level_of_step, dtype=str),
                           level_rpm=level_rpm, energy_J=search.energy,
                           default_energy_J=default.energy, searched=searched,
                           changed=changed, curves=curves)


def _fixed_assignment(E, unit_level, n_levels) -> SearchResult:
    """The best common rpm of each level of a given unit -> level assignment."""
    total, choice = 0.0, np.zeros(n_levels, dtype=int)
    for k in range(n_levels):
        rows = unit_level == k
        if np.any(rows):
            cost = E[rows].sum(axis=0)
            choice[k] = int(np.argmin(cost))
            total += float(cost[choice[k]])
    return SearchResult(total, choice, np.asarray(unit_level, dtype=int))


def _level_has_band_free_rpm(E, search: SearchResult, free_rpm) -> bool:
    """Whether every level of ``search`` has a band-free candidate its units all fly."""
    for k in set(search.unit_level.tolist()):
        cost = E[search.unit_level == k].sum(axis=0)
        if not np.any(np.isfinite(cost) & free_rpm):
            return False
    return True


# ------------------------------------------------------------------ why none flies
def binding_pairs(mission: Mission, rotor, limits: Limits, twist75: float,
                  curves: PowerCurves, level_of_step) -> list[str]:
    """Per level of ``level_of_step`` that no common rpm flies: the step forcing the level
    up and the step capping it, each with its limit and the numbers (a step no rpm at all
    flies is named alone)."""
    out = []
    feas = curves.feasible
    r = curves.rpm
    for lev in dict.fromkeys(np.asarray(level_of_step).tolist()):
        steps = np.flatnonzero(np.asarray(level_of_step) == lev)
        if np.any(feas[steps].all(axis=0)):
            continue
        alone = [i for i in steps if not feas[i].any()]
        if alone:
            i = alone[0]
            out.append(f"level {lev}: step {mission.step[i]} flies at no rpm within the "
                       f"limits ({_cause_text(mission, curves, i, int(np.argmin(r)))})")
            continue
        lo = np.array([r[feas[i]].min() for i in steps])
        hi = np.array([r[feas[i]].max() for i in steps])
        i, j = steps[int(np.argmax(lo))], steps[int(np.argmin(hi))]
        r_lo, r_hi = float(lo.max()), float(hi.min())
        if r_lo <= r_hi:  # intervals overlap but holes do not: name the first clash
            i, j, r_lo, r_hi = _first_clash(steps, feas, r)
        below = np.flatnonzero(r < r_lo)
        above = np.flatnonzero(r > r_hi)
        why_up = _force_text(mission, rotor, limits, twist75, curves, i,
                             below[-1] if below.size else None)
        why_cap = _cap_text(mission, limits, curves, j, r_hi, above[0] if above.size else None)
        out.append(f"level {lev}: step {mission.step[i]} ({mission.phase[i]}) needs >= "
                   f"{r_lo:.0f} rpm ({why_up}) while step {mission.step[j]} "
                   f"({mission.phase[j]}) is capped at {r_hi:.0f} rpm ({why_cap})")
    return out


def _first_clash(steps, feas, r):
    common = feas[steps[0]].copy()
    first = steps[0]
    for s in steps[1:]:
        if not np.any(common & feas[s]):
            lo_s, hi_c = r[feas[s]].min(), r[common].max()
            if lo_s > hi_c:
                return s, first, float(lo_s), float(hi_c)
            return first, s, float(r[common].min()), float(r[feas[s]].max())
        common &= feas[s]
    return steps[0], steps[-1], float(r[0]), float(r[-1])


def _cause_text(mission, curves, i, c) -> str:
    cause = curves.cause[i, c]
    if cause == TIP_MACH:
        return (f"past the tip-Mach limit above {curves.tip_rpm[i]:.0f} rpm "
                f"({mission.velocity_mps[i]:.1f} m/s at {mission.altitude_m[i]:.0f} m)")
    if cause == THRUST_HIGH:
        return f"thrust {mission.thrust_N[i]:.1f} N out of reach"
    if cause == THRUST_LOW:
        return f"thrust {mission.thrust_N[i]:.1f} N below the least reachable at the lowest pitch"
    if cause == NO_STATE:
        return "no valid BEM state"
    return (f"the section at r/R {curves.r_over_R[curves.worst_section[i, c]]:.2f} at alpha "
            f"{math.degrees(curves.worst_alpha[i, c]):.1f} deg, outside its polar's trusted "
            "range")


def _force_text(mission, rotor, limits, twist75, curves, i, c_below) -> str:
    if c_below is None:
        return f"rpm_min {limits.rpm_min:g}"
    rpm = float(curves.rpm[c_below])
    cause = curves.cause[i, c_below]
    if cause == THRUST_HIGH:
        from propsched.schedule.reach import fixed_rpm_reach

        tmax, why = fixed_rpm_reach(rotor, mission, [i], [rpm], limits, twist75)
        return (f"thrust: required {mission.thrust_N[i]:.1f} N, max reachable "
                f"{tmax[0]:.1f} N at {rpm:.0f} rpm, {why[0]}")
    return f"at {rpm:.0f} rpm: {_cause_text(mission, curves, i, c_below)}"


def _cap_text(mission, limits, curves, j, r_hi, c_above) -> str:
    if c_above is None:
        if r_hi >= limits.rpm_max - 1e-6:
            return f"rpm_max {limits.rpm_max:g}"
        return (f"tip Mach {limits.tip_mach_max:g} at {mission.velocity_mps[j]:.1f} m/s, "
                f"{mission.altitude_m[j]:.0f} m (tip_mach_max)")
    rpm = float(curves.rpm[c_above])
    if curves.cause[j, c_above] == TIP_MACH:
        return (f"tip Mach {limits.tip_mach_max:g} at {mission.velocity_mps[j]:.1f} m/s, "
                f"{mission.altitude_m[j]:.0f} m (tip_mach_max)")
    return f"at {rpm:.0f} rpm: {_cause_text(mission, curves, j, c_above)}"
