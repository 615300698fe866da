"""Exact-BEM rpm polish of a schedule: the last stage after the NLP and the no-go branching.

The NLP chooses the rpm on the smooth BEM (spline polars, smoothed abs/max); every reported
number comes from the exact numpy BEM (tabulated polars, :func:`propsched.bem.analyze`) at the
scheduled rpm with the pitch re-trimmed. Near its minimum the power at trimmed thrust is flat in
rpm, so the small model difference (< 0.2 % of power) moves the argmin: on the reference mission
the NLP's rpm lies up to ~50 rpm (2 %) from the exact-BEM optimum, worth up to 0.02 % of power —
enough for a few steps of ``multi`` to come out slightly above ``three`` in the exact tables.

The polish re-optimises every rpm *variable* (a step in ``multi``, a level in ``three``) on the
exact BEM, all variables at once (one vectorised :func:`propsched.bem.trim_pitch` call per
search round over every step of every still-active variable):

* objective of a variable: the exact energy ``sum P_i dt_i`` of its steps, each step's pitch
  trimmed to the required thrust (levels are separable given per-step pitch, so a level is a
  1-D problem too); a trial rpm is rejected (infinite energy) if any of its steps cannot reach
  the thrust within the pitch limits, the BEM status is not ok, or a blade section leaves its
  polar's trusted alpha range — the NLP's constraints, evaluated exactly;
* search interval: ``WINDOW_FRACTION`` either side of the NLP rpm, intersected with the rpm
  limits (the tip-Mach rpm of every step of the variable included: ``ModeProblem.rpm_ub0``) and
  with the gap between no-go bands that holds the NLP rpm (:func:`allowed_segments`), so a
  polished rpm stays on the side of every band the enumeration chose — except through the
  exact side check (:func:`side_check`): where a band decided a variable (its relaxed rpm lay
  inside it, or the polish stopped on its edge), the other side is polished as well and kept
  if its exact energy is lower, since the enumeration compared the sides on the smooth model
  (random missions showed wrong sides costing up to 0.1 % of a step's power);
* method (vectorised over the variables, one trim call per round, every trim warm-started
  from the step's last two trims: pitch extrapolated in rpm, inflow angles and the first
  (Newton) pitch step from the slope d thrust / d pitch of the last): probes
  ``PROBE_FRACTION`` either side of the NLP rpm; parabolic steps downhill until the optimum is
  bracketed (or found on an rpm limit), then Brent's method from that bracket (the shared
  :func:`propsched.bem.numerics.bracketed_minimum`, as in the takeoff search; parabolic
  interpolation, golden-section fallback: the exact energy has kinks where a section crosses a
  polar-table node, so a parabola through a wide bracket is no proof of the minimum) to
  ``XTOL_RPM``. Variables the parabolic steps
  do not bracket (non-convex probes) take golden-ratio bracketing up to the interval's ends,
  which are evaluated, so an optimum on a limit is found exactly;
* cost: a variable whose exact optimum an earlier polish of the same problem already found
  inside its interval (``reuse``: the relaxation's, for the final and nearest-edge schedules
  after the no-go branching) is not searched again;
* a variable takes the polished point only if its exact energy is lower than at the NLP rpm
  (by more than ``ACCEPT_RTOL``, the trim noise).

With the rate limits (``--max-rpm-step`` / ``--max-pitch-step``) the steps are coupled: moving
one step's rpm (or its re-trimmed pitch) alone can break a limit with its neighbours, and a
joint exact polish would be a second coupled NLP. The polish is then skipped and the NLP's rpm
reported as before.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from propsched.bem import OK, Operating, trim_pitch
from propsched.bem.numerics import bracketed_minimum

#: Search interval: the NLP rpm +- this fraction (measured offsets up to 2 %).
WINDOW_FRACTION = 0.05
#: First probes: the NLP rpm +- this fraction (at least 1 rpm), parabolic steps from there.
PROBE_FRACTION = 0.004
#: Golden-ratio bracketing (where the parabolic steps did not bracket the optimum) starts
#: with probes +- this fraction of the best point (at least 1 rpm).
FIRST_STEP_FRACTION = 0.01
#: Brent's absolute rpm tolerance (power error from it ~1e-9 relative at the curvature found).
XTOL_RPM = 0.25
#: The search starts from the NLP rpm rounded to this [rpm] (engine-independent results).
START_ROUND_RPM = 1e-3
#: Probe distance inside an interval end that holds the best point [rpm].
EDGE_PROBE_RPM = 0.2
#: Relative thrust tolerance of the exact trims (as the tables': power noise ~1e-9).
TRIM_RTOL = 1e-9
#: A polished point is taken only if it lowers the exact energy by more than this (relative):
#: smaller "gains" are trim noise.
ACCEPT_RTOL = 1e-8
#: A parabolic step moves at most this many times the span of the three points it came from.
EXTRAPOLATE_SPANS = 3.0
#: An unbracketed parabolic step goes at least this fraction of the span beyond the best point.
MIN_STEP_SPANS = 0.25
MAX_PARABOLA_ROUNDS = 4
#: First secant step of a trim warm-started from the step's previous trims [rad] (the guess
#: is then within ~1e-4 rad), and of the first trim of a step, from the NLP's pitch.
WARM_FIRST_STEP_RAD = math.radians(0.05)
COLD_FIRST_STEP_RAD = math.radians(0.5)
MAX_BRACKET_ROUNDS = 12
MAX_BRENT_ROUNDS = 40
_GROW = 0.5 * (1.0 + math.sqrt(5.0))


@dataclass
class PolishResult:
    """Outcome of one polish (SI; rpm in rpm)."""

    rpm_var: np.ndarray  # (n_var,) polished rpm variables (the NLP's where not accepted)
    rpm: np.ndarray  # (N,) per step
    pitch: np.ndarray  # (N,) collective offset [rad] trimmed at the polished rpm (NLP's else)
    accepted: np.ndarray  # (n_var,) bool: the polished point was taken
    energy_var_before: np.ndarray  # (n_var,) exact energy at the NLP rpm [J]
    energy_var_after: np.ndarray  # (n_var,) exact energy at the returned rpm [J]
    evaluations: int = 0  # step trims evaluated
    rounds: int = 0  # vectorised trim calls
    wall_s: float = 0.0
    status: str = "polished"
    rpm_var_nlp: np.ndarray | None = None  # the NLP's rpm variables (the starting point)
    admissible: np.ndarray | None = None  # (n_var,) bool: the returned point is admissible
    side_changed: np.ndarray | None = None  # (n_var,) bool: moved across its band (side check)
    side_band: np.ndarray | None = None  # (n_var,) index of the band it was moved across, or -1
    lo: np.ndarray | None = None  # (n_var,) the search interval of each variable
    hi: np.ndarray | None = None
    reused: int = 0  # variables taken from an earlier polish (``polish(reuse=...)``)
    #: (n_var,) bool: the search reached ``XTOL_RPM`` or a limit optimum (True also where
    #: nothing was searched); False where ``MAX_BRENT_ROUNDS`` ran out first
    converged: np.ndarray | None = None

    @property
    def applied(self) -> bool:
        return bool(np.any(self.accepted))

    def summary(self) -> dict:
        shift = (np.abs(self.rpm_var - self.rpm_var_nlp) if self.rpm_var_nlp is not None
                 else np.zeros(0))
        return {"status": self.status, "variables_improved": int(np.sum(self.accepted)),
                "variables": int(self.accepted.size),
                "max_rpm_shift": float(np.max(shift)) if shift.size else 0.0,
                "band_sides_changed": int(np.sum(self.side_changed))
                if self.side_changed is not None else 0,
                "variables_reused": self.reused,
                "variables_unconverged": int(np.sum(~self.converged))
                if self.converged is not None else 0,
                "trim_evaluations": self.evaluations, "search_rounds": self.rounds,
                "wall_s": round(self.wall_s, 4)}


def skipped(sol, reason: str) -> PolishResult:
    """A no-op result keeping the NLP's schedule (``status`` says why)."""
    n = sol.rpm_var.size
    return PolishResult(rpm_var=sol.rpm_var.copy(), rpm=sol.rpm.copy(), pitch=sol.pitch.copy(),
                        accepted=np.zeros(n, dtype=bool), energy_var_before=np.full(n, np.nan),
                        energy_var_after=np.full(n, np.nan), status=f"skipped: {reason}",
                        rpm_var_nlp=sol.rpm_var.copy())


def allowed_segments(problem, rpm_var, bands=()) -> tuple[np.ndarray, np.ndarray]:
    """Per rpm variable, the interval of allowed rpm that holds ``rpm_var``: the rpm limits
    (``rpm_lb0``, ``rpm_ub0``: rpm and tip-Mach limits) cut at the nearest band edge below and
    above it (a value on an edge belongs to its own side)."""
    from propsched.schedule.branch import INSIDE_TOL_RPM

    r = np.asarray(rpm_var, dtype=float)
    lo = problem.rpm_lb0.astype(float).copy()
    hi = problem.rpm_ub0.astype(float).copy()
    for b in bands:
        above = b.rpm_max <= r + INSIDE_TOL_RPM  # the band lies below the rpm
        below = b.rpm_min >= r - INSIDE_TOL_RPM  # the band lies above the rpm
        lo = np.where(above, np.maximum(lo, b.rpm_max), lo)
        hi = np.where(below & ~above, np.minimum(hi, b.rpm_min), hi)
    return np.minimum(lo, r), np.maximum(hi, r)


class _Energy:
    """Exact energy of the steps of rpm variables at trial rpm values (one trim call).

    Every trim is warm-started from the step's last two trims (pitch extrapolated linearly in
    rpm, inflow angles of the last one), so that it converges in a few BEM evaluations."""

    def __init__(self, problem, pitch0):
        self.problem = problem
        vs = problem.var_of_step
        order = np.argsort(vs, kind="stable")
        self.steps_of = np.split(order, np.cumsum(np.bincount(vs, minlength=problem.n_var))[:-1])
        n_steps = vs.size
        self.pitch = np.asarray(pitch0, dtype=float).copy()  # best pitch so far, per step
        # the last two trims of every step (rpm, pitch; inflow angles of the last)
        self.rpm1 = np.full(n_steps, np.nan)
        self.rpm2 = np.full(n_steps, np.nan)
        self.pitch1 = self.pitch.copy()
        self.pitch2 = self.pitch.copy()
        self.phi1 = None
        self.slope1 = np.full(n_steps, np.nan)  # d thrust / d pitch of the last trim [N/rad]
        self.evaluations = 0
        self.rounds = 0

    def _guesses(self, steps, rpm):
        """Pitch and inflow-angle guesses (or None) of ``steps`` at ``rpm``, and whether the
        trims are warm (every step trimmed before)."""
        r1, r2, p1, p2 = self.rpm1[steps], self.rpm2[steps], self.pitch1[steps], self.pitch2[steps]
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = (p1 - p2) / (r1 - r2)
        slope = np.where(np.isfinite(slope) & (np.abs(rpm - r1) <= 0.1 * r1), slope, 0.0)
        pitch = np.where(np.isfinite(r1), p1 + slope * (rpm - r1), self.pitch[steps])
        warm = self.phi1 is not None and bool(np.all(np.isfinite(r1)))
        return pitch, (self.phi1[steps][None] if warm else None), warm

    def __call__(self, vars_, u):
        """``(energy, raw_energy, steps, owner, pitch)`` of variables ``vars_`` at rpm ``u``:
        ``energy`` is inf where a step is not admissible, ``raw_energy`` ignores admissibility
        (inf only where the BEM gave no finite power); ``owner`` maps ``steps`` into vars_."""
        p = self.problem
        m = p.mission
        parts = [self.steps_of[k] for k in vars_]
        steps = np.concatenate(parts) if parts else np.zeros(0, dtype=int)
        owner = np.repeat(np.arange(len(parts)), [s.size for s in parts])
        rpm = np.asarray(u, dtype=float)[owner]
        op = Operating.flight(m.velocity_mps[steps], rpm, m.altitude_m[steps])
        guess, phi, warm = self._guesses(steps, rpm)
        tr = trim_pitch(p.rotor, op, m.thrust_N[steps], pitch_bounds=p.pitch_bounds,
                        rtol=TRIM_RTOL, pitch_guess=guess[None, :], phi_guess=phi,
                        first_step=WARM_FIRST_STEP_RAD if warm else COLD_FIRST_STEP_RAD,
                        slope_guess=self.slope1[steps][None, :] if warm else None)
        res = tr.result
        power = res.power[0]
        ok = (tr.reachable[0] & (res.status[0] == OK) & res.alpha_trusted[0].all(axis=-1)
              & (rpm <= p.tip_rpm[steps] + 1e-6) & np.isfinite(power))
        raw_ok = tr.reachable[0] & np.isfinite(power)
        # remember the finite trims for the next guesses
        good = steps[raw_ok]
        self.rpm2[good], self.pitch2[good] = self.rpm1[good], self.pitch1[good]
        self.rpm1[good], self.pitch1[good] = rpm[raw_ok], tr.pitch[0][raw_ok]
        if self.phi1 is None:
            self.phi1 = np.zeros((self.rpm1.size, res.phi.shape[-1]))
        self.phi1[good] = res.phi[0][raw_ok]
        self.slope1[good] = tr.slope[0][raw_ok]
        dt = m.duration_s[steps]
        n = len(parts)
        bad = np.bincount(owner, weights=(~ok).astype(float), minlength=n) > 0
        raw_bad = np.bincount(owner, weights=(~raw_ok).astype(float), minlength=n) > 0
        # the objective's rate: the power, or a powertrain's consumption (inf past its limits)
        rate = p.cost_rate(steps, rpm, power) if p.powertrain is not None else power
        e = np.bincount(owner, weights=np.where(raw_ok, rate, 0.0) * dt, minlength=n)
        self.evaluations += steps.size
        self.rounds += 1
        return (np.where(bad, np.inf, e), np.where(raw_bad, np.inf, e), steps, owner,
                tr.pitch[0])


def _parabola(p, f):
    """Vertex ``v``, curvature ``c`` (second derivative) and model value ``fv`` at the vertex
    of the parabolas through the rows of ``p`` (m, 3) with values ``f`` (m, 3) (divided
    differences; ``c <= 0`` or non-finite: no minimum)."""
    x1, x2, x3 = p[:, 0], p[:, 1], p[:, 2]
    f1, f2, f3 = f[:, 0], f[:, 1], f[:, 2]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        d12 = (f2 - f1) / (x2 - x1)
        d23 = (f3 - f2) / (x3 - x2)
        c = 2.0 * (d23 - d12) / (x3 - x1)
        slope2 = d12 + 0.5 * c * (x2 - x1)  # derivative at x2
        v = x2 - slope2 / c
        fv = f2 - 0.5 * slope2 * slope2 / c
    return v, c, fv


def _parabolic_bracket(take, trio, ftrio, para, lo, hi):
    """Brackets of the exact optimum by successive parabolic steps (all variables one trim
    call per round), from three points per variable ``para`` (``trio`` (n, 3) sorted in rpm,
    values ``ftrio``; updated in place).

    Each round fits the parabola through the three points and steps to its vertex (at least
    ``MIN_STEP_SPANS`` of the span downhill beyond the best point, at most
    ``EXTRAPOLATE_SPANS``, within ``[lo, hi]``), then keeps the three consecutive points of the
    four around the best. Returns ``(bracketed, on_limit)``: ``bracketed`` where the best
    point lies between two higher ones (Brent then starts from this bracket, no golden-ratio
    growth needed); ``on_limit`` where the best point is on an rpm limit, the parabola's
    minimum lies beyond it and the energy falls towards it (convex: the optimum is the
    limit). The rest (non-convex, not admissible, not settled in ``MAX_PARABOLA_ROUNDS``) are
    left to the golden-ratio bracketing."""
    bracketed = np.zeros(para.size, dtype=bool)
    on_limit = np.zeros(para.size, dtype=bool)
    act = np.flatnonzero(para)
    p, fp = trio[act], ftrio[act]
    for rnd in range(MAX_PARABOLA_ROUNDS + 1):
        j = np.argmin(fp, axis=1)
        inside = j == 1
        bracketed[act[inside]] = True
        trio[act[inside]], ftrio[act[inside]] = p[inside], fp[inside]
        act, p, fp, j = act[~inside], p[~inside], fp[~inside], j[~inside]
        if act.size == 0 or rnd == MAX_PARABOLA_ROUNDS:
            break
        v, c, _ = _parabola(p, fp)
        xb = p[np.arange(act.size), j]
        span = p[:, 2] - p[:, 0]
        lo_a, hi_a = lo[act], hi[act]
        convex = np.isfinite(v) & (c > 0)
        limit = convex & (((j == 2) & (xb >= hi_a) & (v >= hi_a))
                          | ((j == 0) & (xb <= lo_a) & (v <= lo_a)))
        on_limit[act[limit]] = True
        trio[act[limit]], ftrio[act[limit]] = p[limit], fp[limit]
        down = np.where(j == 2, 1.0, -1.0)
        step = np.clip(down * (v - xb), MIN_STEP_SPANS * span, EXTRAPOLATE_SPANS * span)
        v = np.clip(xb + down * step, lo_a, hi_a)
        go = convex & ~limit & (v != xb)
        act, p, fp, v = act[go], p[go], fp[go], v[go]
        if act.size == 0:
            break
        fu = take(act, v)
        fine = np.isfinite(fu)
        act, p, fp, v, fu = act[fine], p[fine], fp[fine], v[fine], fu[fine]
        # downhill beyond the best end: the new point replaces the far end
        right = v > p[:, 2]
        p = np.where(right[:, None], np.column_stack([p[:, 1], p[:, 2], v]),
                     np.column_stack([v, p[:, 0], p[:, 1]]))
        fp = np.where(right[:, None], np.column_stack([fp[:, 1], fp[:, 2], fu]),
                      np.column_stack([fu, fp[:, 0], fp[:, 1]]))
    return bracketed, on_limit


def _reusable(prev, lo, hi) -> np.ndarray:
    """Variables whose polish ``prev`` (a PolishResult of the same problem: the same exact
    energy function of each variable) already holds the optimum in ``[lo, hi]``: its
    optimum lies in ``[lo, hi]`` and is either inside its own search interval (a minimum of
    the function, as every polish assumes one per interval) or on a limit that bounds
    ``[lo, hi]`` too. The NLP's new start does not matter then: the search would end there."""
    if prev is None or prev.lo is None:
        return np.zeros(lo.size, dtype=bool)
    x = prev.rpm_var
    interior = (x > prev.lo) & (x < prev.hi)
    same_limit = ((x == prev.lo) & (x == lo)) | ((x == prev.hi) & (x == hi))
    return (x >= lo) & (x <= hi) & (interior | same_limit) & (hi > lo)


def polish(problem, sol, lo=None, hi=None, start=None, pitch=None,
           reuse: PolishResult | None = None) -> PolishResult:
    """Polish the rpm variables of ``sol`` (an NLP solution of ``problem``, a ModeProblem) on
    the exact BEM within ``[lo, hi]`` per variable (default: the rpm limits; pass
    :func:`allowed_segments` to respect no-go bands; ``lo == hi`` pins a variable). The search
    starts from ``start`` (default: the NLP's rpm variables) with the pitch guesses ``pitch``
    (default: the NLP's). ``reuse``: an earlier polish of the same problem (e.g. of the
    relaxation before the no-go branching); variables whose exact optimum it already found
    inside ``[lo, hi]`` keep its result without a new search (:func:`_reusable`)."""
    t0 = time.perf_counter()
    x_nlp = np.asarray(sol.rpm_var if start is None else start, dtype=float).copy()
    pitch_nlp = np.asarray(sol.pitch if pitch is None else pitch, dtype=float)
    n = x_nlp.size
    lo = problem.rpm_lb0.astype(float) if lo is None else np.asarray(lo, dtype=float)
    hi = problem.rpm_ub0.astype(float) if hi is None else np.asarray(hi, dtype=float)
    # start from the NLP point rounded to START_ROUND_RPM (pitch guesses likewise): the search
    # path, hence the result, does not depend on the last bits of the NLP solution (which vary
    # with e.g. the BLAS thread count), so every engine writes the same files
    x0 = np.clip(np.round(x_nlp / START_ROUND_RPM) * START_ROUND_RPM, np.minimum(lo, hi), hi)
    lo = np.minimum(np.maximum(lo, x0 * (1.0 - WINDOW_FRACTION)), x0)
    hi = np.maximum(np.minimum(hi, x0 * (1.0 + WINDOW_FRACTION)), x0)
    reused = _reusable(reuse, lo, hi)
    obj = _Energy(problem, np.round(pitch_nlp, 7))
    # the reference: the (rounded) start point, its energy counted even if a section is
    # marginally out of the trusted range there (a candidate must be admissible AND lower);
    # pinned variables are not evaluated
    f0 = np.full(n, np.inf)
    adm0 = np.zeros(n, dtype=bool)
    free = np.flatnonzero((hi > lo) & ~reused)
    if free.size:
        f_adm, f0[free], steps, _, pt0 = obj(free, x0[free])
        adm0[free] = np.isfinite(f_adm)
        obj.pitch[steps] = pt0
    best_x, best_f = x0.copy(), f0.copy()
    best_pitch = obj.pitch.copy()

    def take(vars_, u):
        """Admissible energy of ``vars_`` at ``u``; keeps the best point and its pitch."""
        fu, _, st, own, pt = obj(vars_, u)
        obj.pitch[st] = np.where(np.isfinite(fu[own]), pt, obj.pitch[st])
        better = fu < best_f[vars_]
        best_x[vars_[better]], best_f[vars_[better]] = u[better], fu[better]
        sel = better[own]
        best_pitch[st[sel]] = pt[sel]
        return fu

    live = np.isfinite(f0) & (hi > lo) & ~reused
    searched = live.copy()
    # ---- probes either side of the start
    h = np.maximum(PROBE_FRACTION * x0, 1.0)
    a, b = np.maximum(x0 - h, lo), np.minimum(x0 + h, hi)
    fa, fb = np.full(n, np.inf), np.full(n, np.inf)
    for pt_, fv_ in ((a, fa), (b, fb)):
        k = np.flatnonzero(live & (pt_ != x0))
        if k.size:
            fv_[k] = take(k, pt_[k])
    # ---- parabolic steps downhill until the optimum is bracketed (or found on a limit);
    # the rest (and any variable the model does not settle) go on to golden-ratio bracketing
    trio = np.stack([a, x0, b], axis=1)
    ftrio = np.stack([fa, f0, fb], axis=1)
    para = live & (a < x0) & (x0 < b) & np.all(np.isfinite(ftrio), axis=1)
    bracketed, on_limit = _parabolic_bracket(take, trio, ftrio, para, lo, hi)
    x, fx = x0.copy(), f0.copy()
    k = np.flatnonzero(bracketed)
    a[k], x[k], b[k] = trio[k, 0], trio[k, 1], trio[k, 2]
    fa[k], fx[k], fb[k] = ftrio[k, 0], ftrio[k, 1], ftrio[k, 2]
    # best on a limit: x there, the other end its neighbour (the edge probe below checks it)
    for end, near in ((2, 1), (0, 1)):
        k = np.flatnonzero(on_limit & (np.argmin(ftrio, axis=1) == end))
        x[k], fx[k] = trio[k, end], ftrio[k, end]
        nb, fnb = trio[k, near], ftrio[k, near]
        a[k], fa[k] = (nb, fnb) if end == 2 else (x[k], np.inf)
        b[k], fb[k] = (x[k], np.inf) if end == 2 else (nb, fnb)
    # variables left to the robust search start again from their best point
    k = np.flatnonzero(live & para & ~bracketed & ~on_limit)
    if k.size:
        xk = best_x[k]
        x[k], fx[k] = xk, best_f[k]
        h[k] = np.maximum(FIRST_STEP_FRACTION * xk, 1.0)
        a[k], b[k] = np.maximum(xk - h[k], lo[k]), np.minimum(xk + h[k], hi[k])
        fa[k], fb[k] = np.inf, np.inf
        for pt_, fv_ in ((a, fa), (b, fb)):
            j = k[pt_[k] != xk]
            if j.size:
                fv_[j] = take(j, pt_[j])
    # ---- bracket (a, x, b) with f(x) <= f(a), f(b): golden-ratio steps downhill; an
    # interval end reached downhill becomes x (a limit optimum)
    for _ in range(MAX_BRACKET_ROUNDS):
        right = live & (fb < fx) & (fb <= fa)
        left = live & (fa < fx) & ~right
        if not np.any(right | left):
            break
        k = np.flatnonzero(right)
        a[k], fa[k], x[k], fx[k] = x[k], fx[k], b[k], fb[k]
        b[k] = np.minimum(x[k] + _GROW * (x[k] - a[k]), hi[k])
        k = np.flatnonzero(left)
        b[k], fb[k], x[k], fx[k] = x[k], fx[k], a[k], fa[k]
        a[k] = np.maximum(x[k] - _GROW * (b[k] - x[k]), lo[k])
        edge_r, edge_l = right & (b == x), left & (a == x)
        fb[edge_r], fa[edge_l] = np.inf, np.inf
        k = np.flatnonzero((right & ~edge_r) | (left & ~edge_l))
        if k.size:
            u = np.where(right[k], b[k], a[k])
            fu = take(k, u)
            r_k = right[k]
            fb[k[r_k]], fa[k[~r_k]] = fu[r_k], fu[~r_k]
    # ---- Brent on [a, b] from x; best point on an interval end (an rpm limit or band
    # edge): one probe just inside first; if it is not better the optimum is on the limit
    # (power convex there) and x is final
    found = bracketed_minimum(lambda k, u, _near: take(k, u), a, x, b, fa, fx, fb,
                              xtol=XTOL_RPM, maxiter=MAX_BRENT_ROUNDS, live=live,
                              edge_probe=EDGE_PROBE_RPM)
    converged = found.converged | ~searched
    accepted = (searched & np.isfinite(best_f) & (best_f < f0 * (1.0 - ACCEPT_RTOL))
                & (best_x != x0))
    rpm_var = np.where(accepted, best_x, x_nlp)
    after = np.where(accepted, best_f, f0)
    admissible = accepted | adm0
    pitch_out = np.where(accepted[problem.var_of_step], best_pitch, pitch_nlp)
    if np.any(reused):
        rpm_var[reused], accepted[reused] = reuse.rpm_var[reused], reuse.accepted[reused]
        f0[reused], after[reused] = reuse.energy_var_before[reused], reuse.energy_var_after[reused]
        admissible[reused] = reuse.admissible[reused]
        if reuse.converged is not None:
            converged[reused] = reuse.converged[reused]
        from_prev = reused[problem.var_of_step]
        pitch_out[from_prev] = reuse.pitch[from_prev]
    return PolishResult(rpm_var=rpm_var, rpm=rpm_var[problem.var_of_step], pitch=pitch_out,
                        accepted=accepted, energy_var_before=f0, energy_var_after=after,
                        evaluations=obj.evaluations, rounds=obj.rounds,
                        wall_s=time.perf_counter() - t0, rpm_var_nlp=x_nlp,
                        admissible=admissible, side_changed=np.zeros(n, dtype=bool),
                        lo=lo, hi=hi, reused=int(np.sum(reused)), converged=converged)


def side_check(problem, sol, pol: PolishResult, bands, band_of_var) -> PolishResult:
    """Exact-BEM check of the band sides the enumeration chose on the smooth model.

    For every rpm variable whose unconstrained optimum lay inside a band
    (``band_of_var[k] >= 0``), or whose polished rpm ends on a band edge (the band is then
    active in the exact model although the smooth relaxation lay outside it), the other side
    of that band is polished too — from the band's other edge, inside the gap beyond it — and
    taken if its exact energy is lower (the two sides' smooth energies can differ from the
    exact ones by more than the sides differ: measured up to 0.1 % of a step's power on random
    missions). Returns ``pol`` with those variables replaced (``side_changed``,
    ``side_band``)."""
    from propsched.schedule.branch import INSIDE_TOL_RPM

    band_of_var = np.asarray(band_of_var).copy()
    for b, band in enumerate(bands):  # free variables stopped on a band edge by the polish
        on_edge = ((np.abs(pol.rpm_var - band.rpm_min) <= 1e-3)
                   | (np.abs(pol.rpm_var - band.rpm_max) <= 1e-3))
        band_of_var = np.where((band_of_var < 0) & on_edge & pol.accepted, b, band_of_var)
    start = pol.rpm_var.copy()
    other = np.zeros(start.size, dtype=bool)
    for k in np.flatnonzero(band_of_var >= 0):
        b = bands[band_of_var[k]]
        edge = b.rpm_max if pol.rpm_var[k] <= b.rpm_min + INSIDE_TOL_RPM else b.rpm_min
        if problem.rpm_lb0[k] - 1e-9 <= edge <= problem.rpm_ub0[k] + 1e-9:
            start[k] = float(np.clip(edge, problem.rpm_lb0[k], problem.rpm_ub0[k]))
            other[k] = True
    if not np.any(other):
        return pol
    lo, hi = allowed_segments(problem, start, bands)
    lo = np.where(other, lo, start)
    hi = np.where(other, hi, start)
    alt = polish(problem, sol, lo, hi, start=start, pitch=pol.pitch)
    cur_ok = pol.admissible if pol.admissible is not None else np.isfinite(pol.energy_var_after)
    take = other & alt.admissible & (~cur_ok | (alt.energy_var_after
                                                < pol.energy_var_after * (1.0 - ACCEPT_RTOL)))
    step_take = take[problem.var_of_step]
    rpm_var = np.where(take, alt.rpm_var, pol.rpm_var)
    return PolishResult(
        rpm_var=rpm_var, rpm=rpm_var[problem.var_of_step],
        pitch=np.where(step_take, alt.pitch, pol.pitch), accepted=pol.accepted | take,
        energy_var_before=pol.energy_var_before,
        energy_var_after=np.where(take, alt.energy_var_after, pol.energy_var_after),
        evaluations=pol.evaluations + alt.evaluations, rounds=pol.rounds + alt.rounds,
        wall_s=pol.wall_s + alt.wall_s, status=pol.status, rpm_var_nlp=pol.rpm_var_nlp,
        lo=pol.lo, hi=pol.hi, reused=pol.reused,
        converged=None if pol.converged is None or alt.converged is None
        else np.where(take, alt.converged, pol.converged),
        admissible=np.where(take, True, cur_ok), side_changed=take,
        side_band=np.where(take, band_of_var, -1))
