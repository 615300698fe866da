"""The thrust a step can reach within the limits: the largest (and least) thrust over every
allowed rpm and blade pitch, with every blade section inside its polar's trusted alpha range and
a valid BEM state (the feasible set of the schedule NLP, paper Eq. 21, on the exact numpy BEM),
and the limit that binds at the maximum.

Found by a grid over (rpm, pitch) per step refined twice around its best feasible point, so the
figure is a feasible thrust (never more than the true maximum) within a fraction of a percent
of it (tested against a fine brute-force grid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from propsched.bem import OK, Operating, analyze

N_RPM, N_PITCH, N_REFINE = 17, 41, 2


@dataclass
class Reach:
    """Per asked step: the largest and least feasible thrust [N] (nan: no feasible point),
    the rpm and collective offset [rad] of the largest, and what binds there."""

    steps: np.ndarray
    max_thrust: np.ndarray
    min_thrust: np.ndarray
    rpm_at_max: np.ndarray
    pitch_at_max: np.ndarray
    binding: list[str]

    def outside(self, required) -> np.ndarray:
        """Per asked step, whether the ``required`` thrust [N] is out of reach: above the
        largest feasible thrust, below the least, or no feasible point at all. This, never an
        NLP's failure to meet a thrust, is what makes a step out of reach."""
        required = np.asarray(required, dtype=float)
        with np.errstate(invalid="ignore"):
            return ~(np.isfinite(self.max_thrust) & (required <= self.max_thrust)
                     & (required >= self.min_thrust))


def _feasible_thrust(rotor, m, steps, rpm, pitch):
    """Thrust [N] of each (step, rpm, pitch) point, nan where the point is infeasible."""
    op = Operating.flight(m.velocity_mps[steps], rpm, m.altitude_m[steps])
    res = analyze(rotor, op, pitch[None, :])
    ok = (res.status[0] == OK) & res.alpha_trusted[0].all(axis=-1)
    return np.where(ok, res.thrust[0], np.nan)


def _grid(rotor, m, steps, lo, hi, plo, phi, sign):
    """Best of a (rpm, pitch) grid per step for ``sign`` * thrust: (value, rpm, pitch); one
    rpm per step where the rpm is fixed (``lo == hi`` everywhere)."""
    n = len(steps)
    fr = np.linspace(0.0, 1.0, 1 if np.all(lo == hi) else N_RPM)
    fp = np.linspace(0.0, 1.0, N_PITCH)
    rpm = lo[:, None, None] + fr[None, :, None] * (hi - lo)[:, None, None]
    pitch = plo[:, None, None] + fp[None, None, :] * (phi - plo)[:, None, None]
    rpm, pitch = np.broadcast_arrays(rpm, pitch)
    idx = np.repeat(steps, fr.size * N_PITCH)
    t = _feasible_thrust(rotor, m, idx, rpm.ravel(), pitch.ravel()).reshape(n, -1)
    score = np.where(np.isfinite(t), sign * t, -np.inf)
    k = np.argmax(score, axis=1)
    rows = np.arange(n)
    return (np.where(np.isfinite(score[rows, k]), t[rows, k], np.nan),
            rpm.reshape(n, -1)[rows, k], pitch.reshape(n, -1)[rows, k])


def _search(rotor, m, pitch_bounds, steps, rpm_lb, rpm_ub, sign):
    plo0, phi0 = pitch_bounds
    lo, hi = rpm_lb.copy(), rpm_ub.copy()
    plo, phi = np.full(len(steps), plo0), np.full(len(steps), phi0)
    best = np.full(len(steps), np.nan)
    best_rpm, best_pitch = (lo + hi) / 2, (plo + phi) / 2
    for _ in range(N_REFINE + 1):
        t, r, p = _grid(rotor, m, steps, lo, hi, plo, phi, sign)
        better = np.isfinite(t) & ~(sign * best >= sign * t)
        best = np.where(better, t, best)
        best_rpm = np.where(better, r, best_rpm)
        best_pitch = np.where(better, p, best_pitch)
        # next grid: two cells either side of the best point, inside the limits
        dr, dp = 2 * (hi - lo) / (N_RPM - 1), 2 * (phi - plo) / (N_PITCH - 1)
        lo, hi = np.maximum(best_rpm - dr, rpm_lb), np.minimum(best_rpm + dr, rpm_ub)
        plo, phi = np.maximum(best_pitch - dp, plo0), np.minimum(best_pitch + dp, phi0)
    return best, best_rpm, best_pitch


def thrust_reach(problem, steps, rpm_lb=None, rpm_ub=None) -> Reach:
    """Largest and least thrust of ``steps`` (indices) of ``problem`` (a
    :class:`~propsched.schedule.problem.ModeProblem`) over the rpm-variable bounds (default:
    the limits) and the pitch limits."""
    steps = np.asarray(steps, dtype=int)
    lb = problem.rpm_lb0 if rpm_lb is None else np.asarray(rpm_lb, dtype=float)
    ub = problem.rpm_ub0 if rpm_ub is None else np.asarray(rpm_ub, dtype=float)
    var = problem.var_of_step[steps]
    lo, hi = lb[var], ub[var]
    where = (problem.rotor, problem.mission, problem.pitch_bounds, steps)
    tmax, rmax, pmax = _search(*where, lo, hi, +1.0)
    tmin, _, _ = _search(*where, lo, hi, -1.0)
    binding = [_binding(problem, s, r, p, h)
               for s, r, p, h in zip(steps, rmax, pmax, hi, strict=True)]
    return Reach(steps, tmax, tmin, rmax, pmax, binding)


def out_of_reach_message(problem, reach: Reach, shown: int = 5) -> str:
    """One line naming the steps of ``reach`` whose required thrust is out of reach
    (:meth:`Reach.outside`; at most ``shown`` of them) with the reachable range and the
    limit that binds, and the limits searched."""
    m, lim = problem.mission, problem.limits
    required = m.thrust_N[reach.steps]
    out = np.flatnonzero(reach.outside(required))
    parts = []
    for k in out[:shown]:
        i, hi, lo = reach.steps[k], reach.max_thrust[k], reach.min_thrust[k]
        if not np.isfinite(hi):
            parts.append(f"step {m.step[i]}: required {m.thrust_N[i]:.1f} N, no rpm and pitch "
                         "within the limits gives a valid BEM state with every blade section "
                         "inside its polar's trusted alpha range (widen beta75_min_rad/"
                         "beta75_max_rad or use polars trusted over a wider range)")
        elif m.thrust_N[i] < lo:
            parts.append(f"step {m.step[i]}: required {m.thrust_N[i]:.1f} N is below the least "
                         f"reachable thrust {lo:.1f} N")
        else:
            parts.append(f"step {m.step[i]}: required {m.thrust_N[i]:.1f} N exceeds the max "
                         f"reachable {hi:.1f} N at {reach.rpm_at_max[k]:.0f} rpm "
                         f"({reach.binding[k]})")
    more = f" (and {out.size - shown} more)" if out.size > shown else ""
    return (f"thrust not reachable within the limits (rpm {lim.rpm_min:.0f}..{lim.rpm_max:.0f}, "
            f"tip Mach <= {lim.tip_mach_max:g}, blade angle at 75 % radius "
            f"{math.degrees(lim.beta75_min_rad):.1f}..{math.degrees(lim.beta75_max_rad):.1f} deg, "
            "trusted polar alpha; exact-BEM search): " + "; ".join(parts) + more)


def _binding(problem, step: int, rpm: float, pitch: float, rpm_hi: float) -> str:
    """What limits the thrust of ``step`` at its maximum (``rpm``, collective ``pitch``):
    the rpm cap (``rpm_max``, or the tip Mach limit of this step or of another step sharing
    its rpm variable), and the pitch cap (``beta75_max_rad``, else the trusted alpha range)."""
    lim, m = problem.limits, problem.mission
    var = problem.var_of_step[step]
    parts = []
    if rpm >= rpm_hi - 0.01 * (rpm_hi - problem.rpm_lb0[var]) - 1e-6:
        if rpm_hi < problem.rpm_ub0[var] - 1e-6:
            parts.append(f"rpm capped at {rpm_hi:.0f} by the edge of a no-go band")
        elif rpm_hi < lim.rpm_max - 1e-6:
            same = np.flatnonzero(problem.var_of_step == var)
            j = int(same[np.argmin(problem.tip_rpm[same])])
            at = ("" if j == step else
                  f" at step {m.step[j]} ({m.velocity_mps[j]:.1f} m/s, {m.altitude_m[j]:.0f} m,"
                  f" same rpm variable: {problem.var_names[var]})")
            parts.append(f"rpm capped at {rpm_hi:.0f} by the tip Mach limit "
                         f"{lim.tip_mach_max:g}{at} (tip_mach_max)")
        else:
            parts.append(f"rpm at rpm_max {lim.rpm_max:g}")
    parts.append(pitch_binding(lim, pitch, problem.pitch_bounds, problem.twist75))
    return "; ".join(parts)


def pitch_binding(limits, pitch: float, pitch_bounds, twist75: float) -> str:
    """What caps the thrust at collective ``pitch`` [rad]: ``beta75_max_rad``, else the edge
    of the polars' trusted alpha range."""
    plo, phi = pitch_bounds
    if pitch >= phi - 0.01 * (phi - plo) - 1e-9:
        return f"blade angle at beta75_max_rad {math.degrees(limits.beta75_max_rad):g} deg"
    return (f"blade angle {math.degrees(pitch + twist75):.1f} deg at the edge of the polars' "
            "trusted alpha range (stall)")


def fixed_rpm_reach(rotor, mission, steps, rpm, limits, twist75: float):
    """``(largest feasible thrust [N], what binds)`` of ``steps`` flown at the fixed ``rpm``
    (one per step) over the pitch limits: the same search as :func:`thrust_reach` with the
    rpm pinned (the fixed-rpm baselines' unreachable-step reports)."""
    steps = np.asarray(steps, dtype=int)
    rpm = np.asarray(rpm, dtype=float)
    bounds = limits.pitch_offset_bounds(twist75)
    tmax, _, pmax = _search(rotor, mission, bounds, steps, rpm, rpm, +1.0)
    return tmax, [pitch_binding(limits, p, bounds, twist75) for p in pmax]


#: rpm candidates per rpm variable of :func:`feasible_points` (evenly over its bounds, plus
#: one given rpm such as the reach search's rpm of the largest thrust)
N_FEASIBLE_RPM = 25
#: trims per vectorised batch of :func:`feasible_points` (bounds its memory on long levels)
TRIM_CHUNK = 20_000


@dataclass
class FeasiblePoints:
    """Exact-BEM feasible points of some rpm variables of a problem: per variable the
    candidate rpm that flies every one of its steps (thrust met, valid BEM state, every
    section inside its trusted alpha range, tip Mach) with the least energy, nan where no
    candidate does; per step of those variables the trimmed collective offset [rad] and
    inflow angles there, and the rpm range of the candidates at which that step alone flies
    (nan where none)."""

    variables: np.ndarray
    rpm: np.ndarray
    steps: np.ndarray
    pitch: np.ndarray
    phi: np.ndarray
    step_rpm_range: np.ndarray  # (len(steps), 2)

    @property
    def found(self) -> np.ndarray:
        return np.isfinite(self.rpm)


def feasible_points(problem, variables, extra_rpm=None, bands=()) -> FeasiblePoints:
    """The least-energy feasible point of each of ``variables`` (rpm-variable indices of
    ``problem``, a :class:`~propsched.schedule.problem.ModeProblem`) over
    :data:`N_FEASIBLE_RPM` rpm from its lower to its upper bound and ``extra_rpm`` (one per
    variable, clipped to the bounds), each step's pitch trimmed by the numpy BEM
    (:meth:`ModeProblem.trim`): the feasible set of the schedule NLP (paper Eq. 21) searched
    on the exact BEM, the restart points of an NLP that missed a reachable thrust. With
    ``bands`` (no-go bands: ``rpm_min``, ``rpm_max``, ``contains``) the rpm inside them are
    not feasible and their edges are candidates too."""
    variables = np.unique(np.asarray(variables, dtype=int))
    lo, hi = problem.rpm_lb0[variables], problem.rpm_ub0[variables]
    cand = lo[:, None] + np.linspace(0.0, 1.0, N_FEASIBLE_RPM)[None, :] * (hi - lo)[:, None]
    if extra_rpm is not None:
        cand = np.c_[cand, np.clip(np.asarray(extra_rpm, dtype=float), lo, hi)]
    if bands:
        edges = np.array([e for b in bands for e in (b.rpm_min, b.rpm_max)], dtype=float)
        cand = np.c_[cand, np.clip(edges[None, :], lo[:, None], hi[:, None])]
    steps = np.flatnonzero(np.isin(problem.var_of_step, variables))
    pos = np.searchsorted(variables, problem.var_of_step[steps])
    n_s, n_g = steps.size, cand.shape[1]
    rpm = cand[pos].ravel()
    flat = np.repeat(steps, n_g)
    parts = [problem.trim(flat[a:a + TRIM_CHUNK], rpm[a:a + TRIM_CHUNK])
             for a in range(0, flat.size, TRIM_CHUNK)]
    pitch, phi, power, ok = (np.concatenate([p[j] for p in parts]) for j in range(4))
    ok = ok.reshape(n_s, n_g)
    for b in bands:
        ok &= ~b.contains(cand[pos])
    step_energy = np.where(ok, power.reshape(n_s, n_g), np.inf) \
        * problem.mission.duration_s[steps][:, None]
    energy = np.zeros((variables.size, n_g))
    np.add.at(energy, pos, step_energy)
    best = np.argmin(energy, axis=1)
    rows = np.arange(variables.size)
    found = np.isfinite(energy[rows, best])
    pick = best[pos] + n_g * np.arange(n_s)
    rpm_grid = cand[pos]
    with np.errstate(invalid="ignore"):
        rng = np.c_[np.where(ok, rpm_grid, np.inf).min(axis=1),
                    np.where(ok, rpm_grid, -np.inf).max(axis=1)]
    rng[~ok.any(axis=1)] = np.nan
    return FeasiblePoints(variables=variables,
                          rpm=np.where(found, cand[rows, best], np.nan), steps=steps,
                          pitch=pitch[pick], phi=phi[pick], step_rpm_range=rng)
