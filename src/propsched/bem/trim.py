"""Collective pitch trim of a rotor to a required thrust (numpy BEM).

The trim evaluates the BEM many times at nearby pitches. Three things make it cheap without
changing the equations that are solved:
(1) work on a flat list of rotor cases (design x operating point), and at every step only on
    the cases still iterating (:mod:`propsched.bem.cases`, a view of the polar table);
(2) the inflow root at a new pitch is bracketed around a prediction from the previous roots
    (in attached flow d(phi)/d(theta) lies in (0, 1)), falling back to the full bracket
    search for the elements that need it (:func:`propsched.bem.inflow.solve_inflow_near`);
(3) thrust is near-linear in pitch: secant steps (Illinois once bracketed) from a momentum-
    theory guess converge in a few evaluations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from propsched.bem.blocks import block_of, join, point_blocks, run_blocks
from propsched.bem.cases import Cases
from propsched.bem.equations import LossModel
from propsched.bem.inflow import (
    ElementResidual,
    analysis_of,
    analyze,
    element_re,
    residual_loads,
    solve_near,
)
from propsched.bem.numerics import secant_root
from propsched.bem.types import BEMResult, Operating, Rotor, TrimResult
from propsched.polars import ALPHA_GRID_RAD


def pitch_guess(rotor: Rotor, op: Operating, thrust):
    """First pitch guess (K, 1): blade angle at 3/4 radius = the inflow angle with actuator-
    disk induction (``v_i = (sqrt(V^2 + 2T/(rho A)) - V)/2``) plus the max-L/D angle of that
    section's polar, minus the section's twist; also the predicted inflow angles (K, 1, S)
    ``atan((V + v_i)/(Omega r))``."""
    r = rotor.r[:, 0, :]
    i75 = np.argmin(np.abs(r - 0.75 * rotor.r_tip[:, 0, :]), axis=1)
    rows = np.arange(r.shape[0])
    r75 = r[rows, i75][:, None]
    twist75 = rotor.twist[rows, 0, i75][:, None]
    pol = rotor.polars
    # cl, cd of the 3/4-radius section at every grid angle (n_alpha, K)
    re75 = None
    lo = pol.alpha_trusted_min[rows, i75]
    hi = pol.alpha_trusted_max[rows, i75]
    if getattr(pol, "reynolds_dependent", False):
        re = element_re(rotor, op)
        re75 = re[rows, 0, i75]
        lo, hi = (x[rows, 0, i75] for x in pol.trusted_range(re))
    alpha = _max_ld_alpha(pol.rows(rows, i75, re75), lo, hi, r.shape[0])[:, None]
    area = math.pi * (rotor.r_tip[:, 0, :] ** 2 - rotor.r_hub[:, 0, :] ** 2)
    v = op.velocity
    vi = 0.5 * (np.sqrt(v * v + 2.0 * np.maximum(thrust, 0.0) / (op.rho * area)) - v)
    phi = np.arctan2((v + vi)[..., None], op.omega[..., None] * rotor.r)
    return np.arctan2(v + vi, op.omega * r75) + alpha - twist75, phi


def _max_ld_alpha(polar, lo, hi, n: int) -> np.ndarray:
    """(n,) the angle of :data:`~propsched.polars.ALPHA_GRID_RAD` of highest cl/cd within
    each case's trusted range ``[lo, hi]`` (n,) of ``polar`` (``alpha (G, n) -> (cl, cd)``),
    the grid's first angle where the range holds no grid angle. Only the grid angles inside
    the widest range are looked up (the others are never taken): the same angle as the
    argmax over the whole grid."""
    g = ALPHA_GRID_RAD
    lo_b, hi_b = np.broadcast_to(lo, (n,)), np.broadcast_to(hi, (n,))
    some = ~(np.isnan(lo_b) | np.isnan(hi_b))
    if not some.any():
        return np.full(n, g[0])
    i0 = int(np.searchsorted(g, np.min(lo_b[some]), side="left"))
    i1 = int(np.searchsorted(g, np.max(hi_b[some]), side="right"))
    if i1 <= i0:
        return np.full(n, g[0])
    grid = g[i0:i1, None]
    cl, cd = polar(grid + np.zeros((1, n)))
    inside = (grid >= lo_b) & (grid <= hi_b)
    ld = np.where(inside, cl / np.maximum(cd, 1e-6), -np.inf)
    return np.where(inside.any(axis=0), grid[np.argmax(ld, axis=0), 0], g[0])


class CasesResidual:
    """The element residual of all flat ``cases`` at any pitch (K,): its angle-independent
    set-up (element Re and Mach numbers, polar offsets and weights, stall data) built at the
    first pitch and shared by the later ones (:meth:`~propsched.bem.inflow.ElementResidual.
    at_theta`): the successive pitches of one trim call."""

    def __init__(self, cases: Cases, loss: LossModel):
        self.cases, self.loss = cases, loss
        self._first: ElementResidual | None = None

    def at(self, pitch) -> ElementResidual:
        """The residual of every case at its pitch offset ``pitch`` (K,) [rad]."""
        theta = self.cases.rotor.twist + pitch[:, None, None]
        if self._first is None:
            self._first = ElementResidual(self.cases.rotor, self.cases.op, theta, self.loss)
            return self._first
        return self._first.at_theta(theta)

    def subset(self, idx, sub: Cases, pitch) -> ElementResidual:
        """The residual of the cases ``idx`` (their :meth:`Cases.take` ``sub``) at pitch
        offsets ``pitch`` (len(idx),): the set-up gathered from the residual of every case
        once that is built (:meth:`~propsched.bem.inflow.ElementResidual.take_cases`: the
        same values), else built for them."""
        theta = sub.rotor.twist + pitch[:, None, None]
        if self._first is None:
            return ElementResidual(sub.rotor, sub.op, theta, self.loss)
        return self._first.take_cases(idx, sub.rotor, sub.op, theta)

    @property
    def built(self) -> bool:
        return self._first is not None


@dataclass
class FastTrim:
    pitch: np.ndarray  # (K,)
    thrust: np.ndarray
    torque: np.ndarray
    converged: np.ndarray  # thrust within rtol of the target, the case status would be OK
    max_thrust: np.ndarray
    phi: np.ndarray  # (K, S)
    slope: np.ndarray  # (K,) d thrust / d pitch [N/rad], secant of the last two steps
    evaluations: int
    #: the element residual of all K cases (:class:`CasesResidual`), None if never built
    residual: CasesResidual | None = None


def trim_cases(cases: Cases, target, p_lo, p_hi, loss: LossModel, *, pitch0=None,
                phi0=None, rtol: float = 1e-6, maxiter: int = 12,
                first_step: float = math.radians(2.0),
                max_step: float = math.radians(12.0), first_slope=None) -> FastTrim:
    """Pitch of each case (arrays (K,)) giving ``target`` thrust: secant steps on
    thrust(pitch), Illinois once the target is bracketed
    (:func:`~propsched.bem.numerics.secant_root`), each BEM evaluation warm-started from
    the inflow angles of the previous ones and run on the still-active cases only. Cases that
    stall short of the target (thrust not rising with pitch on two steps), hit a pitch
    bound or do not converge in ``maxiter`` steps come back with ``converged`` False.
    ``pitch0`` / ``phi0`` (K, S): optional first guesses; ``first_slope`` (K,): an estimate
    of d thrust / d pitch there (e.g. from a trim at a nearby rpm), making the second step a
    Newton step (at most ``first_step`` long) instead of a fixed ``first_step``."""
    n = cases.n
    n_s = cases.rotor.r.shape[-1]
    target = np.broadcast_to(np.asarray(target, dtype=float), (n,)).copy()
    p_lo = np.broadcast_to(np.asarray(p_lo, dtype=float), (n,))
    p_hi = np.broadcast_to(np.asarray(p_hi, dtype=float), (n,))
    tol = rtol * np.abs(target)
    guess = phi_guess = None
    if pitch0 is None or phi0 is None:  # (a warm start from a nearby trim needs neither)
        guess, phi_guess = pitch_guess(cases.rotor, cases.op, target[:, None])
    p0 = guess[:, 0] if pitch0 is None else np.broadcast_to(pitch0, (n,))
    b = np.clip(p0, p_lo, p_hi)

    everything = CasesResidual(cases, loss)  # set up once per call; subsets gathered from it

    def evaluate(idx, pitch, pred, inner, outer):
        sub = cases if idx.size == n else cases.take(idx)
        f = everything.at(pitch) if idx.size == n else everything.subset(idx, sub, pitch)
        ph, reg = solve_near(f, pred[:, None, :], inner[:, None, :], outer[:, None, :])
        t, q, ok = residual_loads(f, sub.rotor, sub.op, ph, reg)
        return ph[:, 0, :], t[:, 0], q[:, 0], ok[:, 0]

    every = np.arange(n)
    pred0 = phi_guess[:, 0, :] if phi0 is None else np.broadcast_to(phi0, (n, n_s))
    w_in = np.full((n, 1), 0.01 if phi0 is not None else 0.03)
    phi_b, tb, qb, okb = evaluate(every, b, pred0, w_in, 4.0 * w_in + 0.05)
    fb = tb - target
    max_thrust = np.where(okb, tb, -np.inf)
    sgn = np.where(fb < 0, 1.0, -1.0)
    a = b + sgn * first_step
    if first_slope is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = -fb / np.broadcast_to(first_slope, (n,))
        use = np.isfinite(newton) & (newton != 0.0) & (np.abs(newton) < first_step)
        a = np.where(use, b + newton, a)
    a = np.clip(a, p_lo, p_hi)
    a = np.where(a == b, b - sgn * first_step, a)
    step = np.abs(a - b)[:, None]
    # in attached flow d(phi)/d(theta) lies in (0, 1): predict half the pitch step
    phi_a, ta, qa, oka = evaluate(every, a, phi_b + 0.5 * (a - b)[:, None], 0.5 * step + 1e-5,
                                  1.5 * step + 2e-3)
    fa = ta - target
    max_thrust = np.maximum(max_thrust, np.where(oka, ta, -np.inf))

    # b the newer point; each element's inflow angle extrapolated linearly in pitch from the
    # last two points (the payloads at a and b)
    def next_point(idx, c, ends):
        a_, b_, pa, pb = ends
        dp = (c - b_)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            dphi = np.clip((pb["phi"] - pa["phi"]) / (b_ - a_)[:, None], -1.0, 1.5)
        dphi = np.where(np.isfinite(dphi), dphi, 0.5)
        phi_c, tc, qc, okc = evaluate(idx, c, pb["phi"] + dphi * dp, 0.2 * np.abs(dp) + 2e-6,
                                      1.5 * np.abs(dp) + 2e-3)
        max_thrust[idx] = np.maximum(max_thrust[idx], np.where(okc, tc, -np.inf))
        return tc - target[idx], okc, {"phi": phi_c, "torque": qc}

    root = secant_root(next_point, b, fb, a, fa, p_lo, p_hi, ftol=tol, maxiter=maxiter,
                       max_step=max_step, min_push=first_step, valid_b=oka,
                       payload={"phi": (phi_b, phi_a), "torque": (qb, qa)})
    return FastTrim(pitch=root.x, thrust=root.fx + target, torque=root.payload["torque"],
                    converged=root.converged, max_thrust=max_thrust, phi=root.payload["phi"],
                    slope=root.slope, evaluations=2 + root.evaluations,
                    residual=everything if everything.built else None)


def trim_scan(rotor: Rotor, op: Operating, target, pitch_bounds, n_scan: int, loss: LossModel,
              xtol: float, rtol: float = 0.0, with_analysis: bool = False):
    """The robust reference trim: a scan of ``n_scan`` pitches over the bounds only finds
    the bracket, the first interval where thrust crosses the target upwards (the lowest-pitch
    root); :func:`~propsched.bem.numerics.secant_root` (Illinois on that bracket, every
    evaluation a full :func:`analyze`) refines it until the thrust is within ``rtol`` or
    the bracket narrower than ``xtol``. Returns ``(pitch, reachable, max_thrust,
    converged)``: where no interval crosses the target (``reachable`` False) the pitch is
    the scan's best and ``converged`` is False. ``with_analysis`` (tabulated polars): also the
    :class:`BEMResult` (D, P) at the returned pitches, taken from the scan's and the
    refinement's analyses (every returned pitch was analysed there: element by element the
    same cold analysis) instead of analysing them again."""
    shape = np.broadcast_shapes(op.velocity.shape, (*rotor.r.shape[:1], 1))
    target = np.broadcast_to(np.asarray(target, dtype=float), shape)
    lo_b = np.broadcast_to(pitch_bounds[0], shape)
    hi_b = np.broadcast_to(pitch_bounds[1], shape)
    t = np.linspace(0.0, 1.0, n_scan)
    scan = lo_b + t[:, None, None] * (hi_b - lo_b)
    scanned = _scan_analysis(rotor, op, scan, shape, loss)
    thrust_scan = _per_scan_pitch(scanned.thrust, n_scan, shape)
    excess = thrust_scan - target
    ok_sign = (excess[:-1] <= 0) & (excess[1:] > 0)
    reachable = ok_sign.any(axis=0)
    j = np.argmax(ok_sign, axis=0)
    j1 = np.minimum(j + 1, n_scan - 1)

    def take(arr, k):
        return np.take_along_axis(arr, k[None], 0)[0].reshape(-1)

    best = np.argmax(thrust_scan, axis=0)
    pitch = take(scan, best)  # unreachable: the best of the scan
    converged = np.zeros(pitch.size, dtype=bool)
    idx = np.flatnonzero(reachable.reshape(-1))
    cases = Cases.build(rotor, op)
    flat_target = target.reshape(-1)
    keep = with_analysis and cases is not None
    # the analysis of each case at its returned pitch: the scan's best, or the refinement's
    # newest iterate (refine_on_analysis keeps it, starting from the scan's at b)
    at = {f.name: _scan_pick(getattr(scanned, f.name), np.where(reachable, j1, best), n_scan,
                             shape) for f in fields(BEMResult)} if keep else None

    if idx.size:
        a, b = take(scan, j)[idx], take(scan, j1)[idx]
        latest = {name: arr[idx] for name, arr in at.items()} if keep else None
        root = refine_on_analysis(None if cases is None else cases.take(idx),
                                  flat_target[idx], loss, a, take(excess, j)[idx], b,
                                  take(excess, j1)[idx], a, b, rtol=rtol, xtol=xtol,
                                  maxiter=40, batch=(rotor, op, idx, pitch), latest=latest)
        pitch[idx], converged[idx] = root.x, root.converged
        if keep:
            for name, arr in at.items():
                arr[idx] = latest[name]
    out = (pitch.reshape(shape), reachable, thrust_scan.max(axis=0), converged.reshape(shape))
    if not with_analysis:
        return out
    result = (analyze(rotor, op, pitch.reshape(shape), loss) if at is None else
              BEMResult(**{name: arr.reshape(*shape, *arr.shape[1:])
                           for name, arr in at.items()}))
    return (*out, result)


def _scan_analysis(rotor: Rotor, op: Operating, scan, shape, loss: LossModel) -> BEMResult:
    """:func:`analyze` (leading axes (D, n_scan * P), pitch ``i`` of point ``p`` at column
    ``i * P + p``) at every scan pitch ``scan`` (n_scan, D, P): one analysis of the points
    repeated once per pitch (a point's analysis does not depend on its batch), so a call
    costs one analysis' sequence of iterations, not ``n_scan`` of them."""
    n_scan = scan.shape[0]

    def repeated(x):
        return np.tile(np.broadcast_to(x, shape), (1, n_scan))

    ops = Operating(*(repeated(x) for x in (op.velocity, op.omega, op.rho, op.speed_of_sound,
                                            op.nu)))
    pitch = np.moveaxis(scan, 0, 1).reshape(shape[0], n_scan * shape[1])
    return analyze(rotor, ops, pitch, loss)


def _per_scan_pitch(x, n_scan: int, shape) -> np.ndarray:
    """A (D, n_scan * P) field of :func:`_scan_analysis` as (n_scan, D, P)."""
    return np.moveaxis(np.reshape(x, (shape[0], n_scan, shape[1])), 1, 0)


def _scan_pick(x, k, n_scan: int, shape) -> np.ndarray:
    """The flat cases' (D * P, ...) values of a field ``x`` (D, n_scan * P, ...) of
    :func:`_scan_analysis` at the scan pitch ``k`` (D, P) of each case."""
    x = np.asarray(x)
    x = x.reshape(shape[0], n_scan, shape[1], *x.shape[2:])
    d, p = np.indices(shape)
    return x[d, k, p].reshape(shape[0] * shape[1], *x.shape[3:])


def refine_on_analysis(cases: Cases | None, target, loss: LossModel, a, fa, b, fb, lo, hi, *,
                       rtol: float, maxiter: int, xtol: float = 0.0, batch=None, latest=None):
    """:func:`~propsched.bem.numerics.secant_root` on thrust - ``target`` of the flat
    ``cases`` with every evaluation a full :func:`analyze` (no warm start): the refinement of
    a scan's bracket, or a few steps correcting a pitch that :func:`analyze` finds off the
    target. ``(a, fa)``, ``(b, fb)``: two points (``b`` the newer), ``[lo, hi]`` the bounds.
    ``batch``: ``(rotor, op, idx, pitch)`` where ``cases`` is None (a non-tabulated polar):
    each evaluation is then one analysis of the whole (D, P) batch, the cases ``idx`` (flat)
    at the trial pitch and the others at ``pitch`` (flat). ``latest`` (with ``cases``):
    ``{field: (K, ...) array}`` of :class:`BEMResult` fields at ``b``, updated in place with
    each case's newest analysis: on return the analysis at the returned ``x``."""
    target = np.asarray(target, dtype=float)
    everything = None if cases is None else CasesResidual(cases, loss)

    def thrust_excess(sel, p, _ends):
        if cases is not None and sel.size == target.size:
            done = analysis_of(everything.at(p), cases.rotor, cases.op, p[:, None])
        elif cases is not None:
            sub = cases.take(sel)
            done = analyze(sub.rotor, sub.op, p[:, None], loss)
        if cases is not None:
            f = done.thrust[:, 0] - target[sel]
            for name, arr in (latest or {}).items():
                arr[sel] = np.reshape(getattr(done, name), (sel.size, *arr.shape[1:]))
        else:
            rotor, op, idx, at = batch
            full = np.array(at, dtype=float)
            full[idx[sel]] = p
            shape = np.broadcast_shapes(op.velocity.shape, (*rotor.r.shape[:1], 1))
            f = analyze(rotor, op, full.reshape(shape), loss).thrust.reshape(-1)[idx[sel]]
            f = f - target[sel]
        return f, np.ones(sel.size, dtype=bool), {}

    return secant_root(thrust_excess, a, fa, b, fb, lo, hi, ftol=rtol * np.abs(target),
                       maxiter=maxiter, max_step=math.inf, min_push=0.0, xtol=xtol)


def trim_pitch(rotor: Rotor, op: Operating, thrust_required, *,
               pitch_bounds=(math.radians(-15.0), math.radians(60.0)), n_scan: int = 10,
               loss: LossModel = LossModel(), xtol: float = 1e-7, rtol: float = 1e-6,
               pitch_guess=None, phi_guess=None,
               first_step: float = math.radians(2.0), slope_guess=None) -> TrimResult:
    """Collective pitch giving ``thrust_required`` [N] at each operating point.

    Fast path (:func:`trim_cases`, tabulated polars): secant/Illinois steps on
    thrust(pitch) from a momentum-theory guess (or ``pitch_guess``), warm-started inflow,
    until the thrust is within ``rtol``; the result is then re-analysed with :func:`analyze`.
    Cases where that fails (stall before the target, a bound, or :func:`analyze` picking a
    different inflow root) — and all cases of a non-tabulated polar — go to the reference
    search: a scan of ``n_scan`` pitches over ``pitch_bounds`` (scalars or arrays
    broadcasting to (D, P)) for the first interval where thrust crosses the requirement (the
    lowest-pitch root, attached flow), refined by Illinois until the thrust is within
    ``rtol`` or the pitch bracket narrower than ``xtol`` (:func:`trim_scan`). Both paths
    are the one bracketed root solver :func:`~propsched.bem.numerics.secant_root`; in
    attached flow thrust rises monotonically with pitch and both find the same root.
    ``converged`` flags every case whose returned pitch meets the thrust (never silently
    otherwise). ``phi_guess``
    (D, P, S): predicted inflow angles (e.g. of a trim at a nearby rpm), ``first_step``: the
    first secant step from the guess (small when the guess is good), ``slope_guess`` (D, P):
    d thrust / d pitch there (e.g. the ``slope`` of such a trim) for a Newton first step.
    """
    shape = np.broadcast_shapes(op.velocity.shape, (*rotor.r.shape[:1], 1))
    target = np.broadcast_to(np.asarray(thrust_required, dtype=float), shape)
    lo_b = np.broadcast_to(np.asarray(pitch_bounds[0], dtype=float), shape)
    hi_b = np.broadcast_to(np.asarray(pitch_bounds[1], dtype=float), shape)
    n_sec = rotor.r.shape[-1]
    blocks = point_blocks(shape[1], shape[0] * n_sec)
    if blocks:  # a large batch: one block of points per thread (propsched.bem.blocks)
        def block(b):
            return trim_pitch(
                rotor, op.points(b, shape[1]), target[:, b], pitch_bounds=(lo_b[:, b], hi_b[:, b]),
                n_scan=n_scan, loss=loss, xtol=xtol, rtol=rtol,
                pitch_guess=None if pitch_guess is None else block_of(pitch_guess, shape, b),
                phi_guess=None if phi_guess is None else block_of(phi_guess, (*shape, n_sec), b),
                first_step=first_step,
                slope_guess=None if slope_guess is None else block_of(slope_guess, shape, b))

        return join(run_blocks(block, blocks))
    cases = Cases.build(rotor, op)
    if cases is None:
        pitch, reachable, max_thrust, converged = trim_scan(rotor, op, target, (lo_b, hi_b),
                                                             n_scan, loss, xtol, rtol)
        return TrimResult(pitch=pitch, result=analyze(rotor, op, pitch, loss),
                          reachable=reachable, converged=converged, max_thrust=max_thrust,
                          slope=np.full(shape, np.nan))
    guess = None if pitch_guess is None else np.broadcast_to(pitch_guess, shape).ravel()
    phi0 = (None if phi_guess is None else
            np.broadcast_to(phi_guess, (*shape, rotor.r.shape[-1])).reshape(-1, rotor.r.shape[-1]))
    slope0 = None if slope_guess is None else np.broadcast_to(slope_guess, shape).ravel()
    fast = trim_cases(cases, target.ravel(), lo_b.ravel(), hi_b.ravel(), loss, pitch0=guess,
                       phi0=phi0, rtol=rtol, first_step=first_step, first_slope=slope0)
    pitch = fast.pitch.reshape(shape).copy()
    # the re-analysis of the cases the fast path trimmed (the others go to the scan)
    tried = np.flatnonzero(fast.converged)
    if tried.size == fast.pitch.size:
        done = _analysis_of_cases(fast.residual, cases, fast.pitch, shape, rotor, op, loss)
    else:
        sub = cases.take(tried)
        done = analyze(sub.rotor, sub.op, fast.pitch[tried][:, None], loss)
    good_flat = np.zeros(fast.pitch.size, dtype=bool)
    thrust_flat = np.full(fast.pitch.size, -np.inf)
    thrust_flat[tried] = done.thrust.reshape(-1)
    flat_target = target.ravel()
    good_flat[tried] = (np.abs(thrust_flat[tried] - flat_target[tried])
                        <= 10 * rtol * np.abs(flat_target[tried]))
    good = good_flat.reshape(shape)
    reachable, converged = good.copy(), good.copy()
    max_thrust = np.maximum(fast.max_thrust.reshape(shape),
                            np.where(good, thrust_flat.reshape(shape), -np.inf))
    parts = [(tried, done)]
    redo = np.flatnonzero(~good_flat)
    if redo.size:
        sub = cases.take(redo)
        p_s, r_s, mt_s, c_s, at_s = trim_scan(sub.rotor, sub.op, flat_target[redo][:, None],
                                               (lo_b.ravel()[redo][:, None],
                                                hi_b.ravel()[redo][:, None]), n_scan, loss,
                                               xtol, rtol, with_analysis=True)
        pitch.reshape(-1)[redo] = p_s[:, 0]
        reachable.reshape(-1)[redo] = r_s[:, 0]
        converged.reshape(-1)[redo] = c_s[:, 0]
        max_thrust.reshape(-1)[redo] = np.maximum(max_thrust.reshape(-1)[redo], mt_s[:, 0])
        parts.append((redo, at_s))
    # every case analysed once at its final pitch (element by element the same as one
    # analysis of the whole batch)
    result = done if len(parts) == 1 and tried.size == fast.pitch.size else _assemble(shape,
                                                                                       parts)
    slope = fast.slope.reshape(shape).copy()
    slope.reshape(-1)[redo] = np.nan
    return TrimResult(pitch=pitch, result=result, reachable=reachable, converged=converged,
                      max_thrust=np.where(np.isfinite(max_thrust), max_thrust, 0.0),
                      slope=slope)


def _analysis_of_cases(residual, cases: Cases, pitch, shape, rotor: Rotor, op: Operating,
                       loss: LossModel) -> BEMResult:
    """:func:`analyze` of ``rotor`` and ``op`` at the flat case pitches ``pitch`` (K,),
    leading axes ``shape`` = (D, P): with the trim's residual of all cases (their set-up
    shared, :func:`~propsched.bem.inflow.analysis_of`) where there is one, element by
    element the same cold analysis."""
    if residual is None:
        return analyze(rotor, op, pitch.reshape(shape), loss)
    res = analysis_of(residual.at(pitch), cases.rotor, cases.op, pitch[:, None])
    return BEMResult(**{f.name: np.reshape(getattr(res, f.name),
                                           (*shape, *np.shape(getattr(res, f.name))[2:]))
                        for f in fields(BEMResult)})


def _assemble(shape, parts) -> BEMResult:
    """The analysis (leading axes ``shape`` = (D, P)) of all flat cases from ``parts``, a
    list of ``(idx, result)``: the analysis of the flat cases ``idx`` alone (any leading
    axes of ``len(idx)`` points), later parts replacing earlier ones."""
    def merged(name):
        arrays = [(idx, np.asarray(getattr(res, name))) for idx, res in parts]
        trailing = arrays[0][1].shape[2:]
        out = np.empty((int(np.prod(shape)), *trailing), dtype=arrays[0][1].dtype)
        for idx, arr in arrays:
            out[idx] = arr.reshape(len(idx), *trailing)
        return out.reshape(*shape, *trailing)

    return BEMResult(**{f.name: merged(f.name) for f in fields(BEMResult)})
