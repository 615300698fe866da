"""Minimum shaft power over rotational speed and pitch for a required thrust (the paper's
takeoff objective P_Toff), on the numpy BEM."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np

from propsched.bem.cases import Cases
from propsched.bem.equations import LossModel
from propsched.bem.inflow import analyze
from propsched.bem.numerics import bracketed_minimum
from propsched.bem.trim import pitch_guess, refine_on_analysis, trim_cases, trim_pitch
from propsched.bem.types import (
    OK,
    BEMResult,
    MinPowerResult,
    Operating,
    Rotor,
    max_rpm_for_tip_mach,
)


def min_power(rotor: Rotor, velocity, altitude, thrust_required, *, rpm_bounds=(500.0, 4000.0),
              tip_mach_max: float = 0.8, n_rpm: int = 7, n_refine: int = 5,
              pitch_bounds=(math.radians(-15.0), math.radians(60.0)),
              loss: LossModel = LossModel(), rtol: float = 1e-6,
              cost=None) -> MinPowerResult:
    """Minimum power over rpm (within ``rpm_bounds`` and the tip-Mach limit) and pitch (trimmed
    to the thrust) — the paper's takeoff objective P_Toff.

    The speed search runs down from the upper (tip-Mach) bound on a uniform grid of
    ``n_rpm`` speeds over the bounds: each level is trimmed (:func:`trim_cases`, warm-started
    from the level above) for the cases still descending; a case stops when the thrust is
    no longer reachable (thrust capability falls with speed) or its power has risen on two
    successive levels. ``n_refine`` Brent steps (the shared bracketed minimiser
    :func:`~propsched.bem.numerics.bracketed_minimum`: parabolic interpolation where
    possible, golden section otherwise; unreachable speeds count as infinite power) then
    refine the minimum inside the grid interval around the best level (``rpm_converged``
    says where they reached the rpm tolerance 2.5e-4 relative). This finds the minimum nearest
    the upper bound — the global one when power is unimodal in rpm, as found for every
    takeoff case tested against a full grid search (tests/test_design_problem.py). The winner
    is re-analysed with :func:`analyze` (its pitch corrected by up to two secant steps on
    that analysis), so ``result`` is exactly what ``analyze`` gives at the returned rpm and
    pitch. ``power`` is inf where no speed reaches the thrust with a valid state.
    ``cost``: what is minimised instead of the power, ``cost(rpm, power, cases)`` of the
    trims at ``rpm`` with shaft power ``power`` of the flat (D x P) ``cases`` (e.g. a
    powertrain's fuel flow, inf past its limits); ``power`` stays the shaft power.
    ``pitch_bounds`` may be arrays broadcasting to (D, P). Non-tabulated polars fall back
    to a grid of reference trims (:func:`trim_pitch`).
    """
    base = Operating.flight(velocity, 1000.0, altitude)
    shape = np.broadcast_shapes(base.velocity.shape, (*rotor.r.shape[:1], 1))
    target = np.broadcast_to(np.asarray(thrust_required, dtype=float), shape)
    rpm_hi = np.minimum(rpm_bounds[1], max_rpm_for_tip_mach(rotor, base.velocity,
                                                            base.speed_of_sound, tip_mach_max))
    rpm_hi = np.broadcast_to(rpm_hi, shape)
    rpm_lo = np.broadcast_to(np.minimum(rpm_bounds[0], rpm_hi), shape)
    p_lo = np.broadcast_to(np.asarray(pitch_bounds[0], dtype=float), shape)
    p_hi = np.broadcast_to(np.asarray(pitch_bounds[1], dtype=float), shape)
    cases = Cases.build(rotor, base)
    if cases is None:
        return _min_power_grid(rotor, base, target, rpm_lo, rpm_hi, (p_lo, p_hi), n_rpm, loss,
                               cost)
    rate = (lambda rpm, power, act: power) if cost is None else cost
    n = cases.n
    tgt, plo, phi_b = target.ravel(), p_lo.ravel(), p_hi.ravel()
    hi_f, lo_f = rpm_hi.ravel(), rpm_lo.ravel()
    step = (hi_f - lo_f) / max(n_rpm - 1, 1)
    n_s = cases.rotor.r.shape[-1]
    # per-level results (levels from the top)
    lev_p = np.full((n_rpm, n), np.inf)
    lev_q = np.full((n_rpm, n), np.nan)
    lev_x = hi_f[None, :] - np.arange(n_rpm)[:, None] * step[None, :]
    lev_phi = np.zeros((n_rpm, n, n_s))
    max_thrust = np.full(n, -np.inf)
    active = np.arange(n)
    rises = np.zeros(n, dtype=np.int8)
    best = np.full(n, np.inf)
    for lev in range(n_rpm):
        if active.size == 0:
            break
        sub = cases.take(active).with_omega(lev_x[lev, active] * (math.pi / 30.0))
        if lev == 0:
            pitch0, phi0 = None, None
        else:
            # pitch: the level above corrected by the change of the momentum-theory guess
            # (extrapolated from the two levels above where available); inflow angles from
            # the level above
            q1 = lev_q[lev - 1, active]
            if lev >= 2:
                q2 = lev_q[lev - 2, active]
                pitch0 = np.where(np.isfinite(q2), 2.0 * q1 - q2, q1)
            else:
                above = cases.take(active).with_omega(lev_x[0, active] * (math.pi / 30.0))
                g_new, _ = pitch_guess(sub.rotor, sub.op, tgt[active][:, None])
                g_old, _ = pitch_guess(above.rotor, above.op, tgt[active][:, None])
                pitch0 = q1 + (g_new - g_old)[:, 0]
            phi0 = lev_phi[lev - 1, active]
        tr = trim_cases(sub, tgt[active], plo[active], phi_b[active], loss, pitch0=pitch0,
                         phi0=phi0, rtol=rtol)
        pw = np.where(tr.converged, rate(lev_x[lev, active], tr.torque * sub.op.omega[:, 0],
                                         active), np.inf)
        lev_p[lev, active], lev_q[lev, active], lev_phi[lev, active] = pw, tr.pitch, tr.phi
        max_thrust[active] = np.maximum(max_thrust[active], tr.max_thrust)
        rises[active] = np.where(pw < best[active], 0, rises[active] + 1)
        best[active] = np.minimum(best[active], pw)
        keep = tr.converged & (rises[active] < 2)
        active = active[keep]
    j = np.argmin(lev_p, axis=0)
    cols = np.arange(n)
    x, fx, qx, phx = lev_x[j, cols], lev_p[j, cols], lev_q[j, cols], lev_phi[j, cols]
    # neighbours: the level above (higher rpm, clipped at the top) and below
    jl, jh = np.minimum(j + 1, n_rpm - 1), np.maximum(j - 1, 0)
    lo, flo, qlo = lev_x[jl, cols], lev_p[jl, cols], lev_q[jl, cols]
    hi, fhi, qhi = lev_x[jh, cols], lev_p[jh, cols], lev_q[jh, cols]
    lo = np.where(jl == j, x, lo)
    hi = np.where(jh == j, x, hi)
    live = np.isfinite(fx)
    phlo, phhi = lev_phi[jl, cols], lev_phi[jh, cols]

    def trim_at(act, u, guess, phi0):
        sub = cases.take(act).with_omega(u * (math.pi / 30.0))
        tr = trim_cases(sub, tgt[act], plo[act], phi_b[act], loss, pitch0=guess, phi0=phi0,
                        rtol=rtol)
        max_thrust[act] = np.maximum(max_thrust[act], tr.max_thrust)
        return np.where(tr.converged, rate(u, tr.torque * sub.op.omega[:, 0], act),
                        np.inf), tr

    def refine(act, u, near):
        x_n, w_n, fw_n, pay_x, pay_w = near
        guess = _towards(pay_x["pitch"], pay_w["pitch"], fw_n, x_n, w_n, u)
        fu, tr = trim_at(act, u, guess, pay_x["phi"])
        return fu, {"pitch": tr.pitch, "phi": tr.phi}

    # Brent in the grid interval around the best level; best at the upper bound: a probe just
    # below it first (if that is worse, the minimum is at the bound: power falling towards it)
    found = bracketed_minimum(refine, lo, x, hi, flo, fx, fhi, xtol=2.5e-4, xrtol=2.5e-4,
                              maxiter=n_refine, live=live,
                              edge_probe=np.where(hi == x, 0.02 * (x - lo), 0.0),
                              payload={"pitch": (qlo, qx, qhi), "phi": (phlo, phx, phhi)})
    x, fx, qx = found.x, found.fx, found.payload["pitch"]
    rpm = x.reshape(shape)
    pitch = np.where(np.isfinite(qx), qx, 0.0).reshape(shape)
    feasible = np.isfinite(fx).reshape(shape)
    return _polish(rotor, base, rpm, pitch, feasible, target, max_thrust.reshape(shape), loss,
                   rtol, found.converged.reshape(shape), (p_lo, p_hi))


def _towards(q_x, q_n, f_n, x, x_n, u):
    """Pitch guess at speed ``u``: linear between the best point ``x`` (pitch ``q_x``) and a
    neighbour ``x_n`` (pitch ``q_n``, power ``f_n``) where that neighbour was reachable."""
    with np.errstate(divide="ignore", invalid="ignore"):
        lin = q_x + (q_n - q_x) * (u - x) / (x_n - x)
    return np.where(np.isfinite(f_n) & np.isfinite(lin), lin, q_x)


def _scatter_result(res: BEMResult, sub: BEMResult, flat_cases) -> BEMResult:
    """``res`` (D, P[, S]) with the cases ``flat_cases`` (indices into D x P) replaced by the
    (K, 1[, S]) results ``sub``."""
    out = {}
    n_cases = int(np.prod(res.thrust.shape))
    for f in fields(res):
        full = np.array(getattr(res, f.name))  # a writable copy (pitch may be broadcast)
        part = np.asarray(getattr(sub, f.name))
        flat = full.reshape(n_cases, *full.shape[2:])
        flat[flat_cases] = part.reshape(part.shape[0], *full.shape[2:])
        out[f.name] = full
    return BEMResult(**out)


def _polish(rotor, base, rpm, pitch, feasible, target, max_thrust, loss, rtol, rpm_converged,
            pitch_bounds):
    """Re-analyse the chosen (rpm, pitch) with :func:`analyze`, correct the pitch of the cases
    whose thrust misses the target by up to two secant steps on that analysis (the one trim's
    root solver, :func:`~propsched.bem.trim.refine_on_analysis`, from the pitch and a point
    1e-4 rad above it; on those cases only), and package the :class:`MinPowerResult`."""
    op = base.with_omega(rpm * (math.pi / 30.0))
    res = analyze(rotor, op, pitch, loss)
    pitch = np.array(pitch, dtype=float)
    off = np.flatnonzero((feasible & (np.abs(res.thrust - target)
                                      > rtol * np.abs(target))).ravel())
    cases = Cases.build(rotor, op) if off.size else None
    if cases is not None:
        sub = cases.take(off)
        p = pitch.ravel()[off]
        tgt = target.ravel()[off]
        lo, hi = (np.broadcast_to(b, target.shape).ravel()[off] for b in pitch_bounds)
        up = p + 1e-4
        t_up = analyze(sub.rotor, sub.op, up[:, None], loss).thrust[:, 0]
        root = refine_on_analysis(sub, tgt, loss, up, t_up - tgt, p,
                                  res.thrust.ravel()[off] - tgt, lo, hi, rtol=rtol,
                                  maxiter=2)
        pitch.reshape(-1)[off] = root.x
        res = _scatter_result(res, analyze(sub.rotor, sub.op, root.x[:, None], loss), off)
    good = feasible & (res.status == OK) & (np.abs(res.thrust - target)
                                            <= 10 * rtol * np.abs(target))
    power = np.where(good, res.power, np.inf)
    return MinPowerResult(rpm=rpm, pitch=pitch, power=power, feasible=good, result=res,
                          max_thrust=np.where(np.isfinite(max_thrust), max_thrust, 0.0),
                          rpm_converged=rpm_converged & good)


def _min_power_grid(rotor, base, target, rpm_lo, rpm_hi, pitch_bounds, n_rpm, loss,
                    cost=None):
    """Non-tabulated polars: the best of ``n_rpm`` grid speeds, each trimmed by the reference
    search (no refinement)."""
    t = np.linspace(0.0, 1.0, n_rpm)
    best_p = np.full(target.shape, np.inf)
    best_rpm = np.array(rpm_hi, dtype=float)
    best_pitch = np.zeros(target.shape)
    max_thrust = np.zeros(target.shape)
    for tk in t:  # a handful of speeds, each a whole-batch trim
        rpm = rpm_lo + tk * (rpm_hi - rpm_lo)
        tr = trim_pitch(rotor, base.with_omega(rpm * (math.pi / 30.0)), target,
                        pitch_bounds=pitch_bounds, loss=loss)
        ok = tr.reachable & (tr.result.status == OK)
        p = np.where(ok, tr.result.power, np.inf)
        if cost is not None:
            p = np.where(ok, cost(rpm.ravel(), p.ravel(), np.arange(p.size)).reshape(p.shape),
                         np.inf)
        better = p < best_p
        best_p, best_rpm = np.where(better, p, best_p), np.where(better, rpm, best_rpm)
        best_pitch = np.where(better, tr.pitch, best_pitch)
        max_thrust = np.maximum(max_thrust, tr.max_thrust)
    return _polish(rotor, base, best_rpm, best_pitch, np.isfinite(best_p), target, max_thrust,
                   loss, 1e-6, np.zeros(target.shape, dtype=bool), pitch_bounds)
