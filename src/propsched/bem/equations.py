"""Blade-element momentum equations for a propeller, written once for every backend.

The same functions evaluate on numpy arrays (the bracketed analysis in :mod:`propsched.bem.inflow`)
and on CasADi symbols (the simultaneous mission NLP in :mod:`propsched.schedule.nlp`, where the
inflow angle ``phi`` is a decision variable and :func:`inflow_residual` an equality constraint).

Conventions (propeller, CCBlade.jl ``turbine = false``; Ning 2014, Wind Energy 17, 1327-1345):

* ``phi`` is the inflow angle from the plane of rotation, ``theta = twist + pitch`` the local
  blade angle, ``alpha = theta - phi``.
* Axial induction ``a`` adds to the free stream, ``V (1 + a)``; swirl ``a'`` reduces the
  rotational speed, ``Omega r (1 - a')``.
* Normal (thrust) and tangential (torque) force coefficients
  ``cn = cl cos(phi) - cd sin(phi)``, ``ct = cl sin(phi) + cd cos(phi)``.
* Momentum balance with Prandtl loss ``F`` and local solidity ``sigma' = B c / (2 pi r)``:
  ``k = sigma' cn / (4 F sin^2 phi)``, ``k' = sigma' ct / (4 F sin phi cos phi)``,
  ``a = k / (1 - k)``, ``a' = k' / (1 + k')``.
* Ning's single residual, multiplied through by the induction denominators so that it stays
  finite when ``k -> 1``:  ``R(phi) = sin(phi) (1 - k) - (V / (Omega r)) cos(phi) (1 + k')``.

Units: SI throughout (m, s, rad, N, W, kg/m^3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from propsched.bem.backend import NUMPY, smooth_abs, smooth_max
from propsched.reynolds import element_reynolds

#: Floor on the Prandtl factor so that a section placed exactly at the tip or hub stays finite:
#: the residual then drives it to (almost) zero lift, i.e. zero load, which is the physical limit.
F_FLOOR = 1e-6


@dataclass(frozen=True)
class LossModel:
    """Prandtl tip and hub loss switches and the smoothing used for NLP builds."""

    tip: bool = True
    hub: bool = True
    smoothing: float = 0.0  # > 0: smooth |.| and max(.) for gradient-based solvers


@dataclass
class ElementGeometry:
    """The phi-independent factors of blade elements: radius ``r``, hub radius, local solidity
    ``sigma' = B c / (2 pi r)`` and the numerators ``B/2 (R - r)``, ``B/2 (r - R_hub)`` of the
    Prandtl exponents (computed once per element by a solver that evaluates it many times),
    and the exponents' factors ``-B/2 (R - r) / r`` and ``-B/2 (r - R_hub) / R_hub`` (the
    exponents are these over ``|sin phi|``; the numpy evaluation of :func:`prandtl_factor`
    uses them; with them ``tip`` and ``hub`` may be None). ``exponents_nonpositive``: the
    caller has checked that every exponent factor is <= 0 (elements between hub and tip), so
    that the floor of the exponents at 0 changes nothing and is skipped."""

    r: object
    r_hub: object
    sigma: object
    tip: object
    hub: object
    tip_exponent: object = None
    hub_exponent: object = None
    exponents_nonpositive: bool = False


def element_geometry(r, chord, blades, r_tip, r_hub) -> ElementGeometry:
    """:class:`ElementGeometry` of elements (``chord`` None: no solidity, Prandtl use only)."""
    sigma = None if chord is None else blades * chord / (2.0 * math.pi * r)
    tip, hub = blades / 2.0 * (r_tip - r), blades / 2.0 * (r - r_hub)
    return ElementGeometry(r=r, r_hub=r_hub, sigma=sigma, tip=tip, hub=hub,
                           tip_exponent=-(tip / r), hub_exponent=-(hub / r_hub))


def prandtl_loss(phi, r, r_tip, r_hub, blades, loss: LossModel, ops=NUMPY, sphi=None):
    """Prandtl tip x hub loss factor ``F`` (Ning 2014, Eq. 13; Glauert's form).

    ``F_tip = 2/pi acos(exp(-B/2 (R - r) / (r |sin phi|)))`` and
    ``F_hub = 2/pi acos(exp(-B/2 (r - R_hub) / (R_hub |sin phi|)))``.
    """
    return prandtl_factor(element_geometry(r, None, blades, r_tip, r_hub),
                          ops.sin(phi) if sphi is None else sphi, loss, ops)


def prandtl_factor(g: ElementGeometry, sphi, loss: LossModel, ops=NUMPY):
    """:func:`prandtl_loss` from the element geometry and ``sin(phi)``."""
    if ops is NUMPY and loss.smoothing <= 0 and g.tip_exponent is not None:
        return _prandtl_numpy(g, sphi, loss)
    sphi = smooth_abs(ops, sphi, loss.smoothing)
    sphi = smooth_max(ops, sphi, 1e-9, loss.smoothing * 1e-3)
    factor = 1.0
    if loss.tip:
        f_tip = g.tip / (g.r * sphi) if g.tip is not None else -g.tip_exponent / sphi
        f_tip = smooth_max(ops, f_tip, 0.0, loss.smoothing * 1e-3)
        factor = factor * (2.0 / math.pi) * ops.arccos(ops.exp(-f_tip))
    if loss.hub:
        f_hub = g.hub / (g.r_hub * sphi) if g.hub is not None else -g.hub_exponent / sphi
        f_hub = smooth_max(ops, f_hub, 0.0, loss.smoothing * 1e-3)
        factor = factor * (2.0 / math.pi) * ops.arccos(ops.exp(-f_hub))
    if not (loss.tip or loss.hub):
        return 1.0
    return smooth_max(ops, factor, F_FLOOR, loss.smoothing * 1e-4)


def _prandtl_numpy(g: ElementGeometry, sphi, loss: LossModel):
    """:func:`prandtl_factor` on numpy arrays without smoothing, from the precomputed
    exponent factors of ``g`` (the same expressions, fewer numpy calls: the BEM inflow solve
    evaluates it ~10 times per element)."""
    if not (loss.tip or loss.hub):
        return 1.0
    inv = _ONE / np.maximum(np.abs(sphi), _SPHI_FLOOR)
    factor = None
    for on, exponent in ((loss.tip, g.tip_exponent), (loss.hub, g.hub_exponent)):
        if on:  # 2/pi acos(exp(-f)), f = B/2 (..) / (.. |sin phi|) floored at 0
            scaled = exponent * inv  # (<= 0 or NaN already where every factor is <= 0)
            if not g.exponents_nonpositive:
                scaled = np.minimum(scaled, _ZERO)
            part = np.arccos(np.exp(scaled))
            factor = part if factor is None else factor * part
    return np.maximum(_PRANDTL_SCALE[bool(loss.tip and loss.hub)] * factor, _F_FLOOR)


#: constants of :func:`_prandtl_numpy` as 0-d arrays (an operation of an array with one skips
#: the conversion of a Python float on every call; the same bits): 1, the floor of
#: ``|sin phi|``, 0, ``F_FLOOR`` and the scale ``(2/pi)^k`` of one factor (k = 1) or two
_ONE, _SPHI_FLOOR, _ZERO, _F_FLOOR = (np.array(x) for x in (1.0, 1e-9, 0.0, F_FLOOR))
_PRANDTL_SCALE = {False: np.array(2.0 / math.pi), True: np.array((2.0 / math.pi) ** 2)}


def force_coefficients(cl, cd, sphi, cphi):
    """Normal and tangential force coefficients ``(cn, ct)`` in the rotor frame from the
    polar coefficients and ``sin``, ``cos`` of phi."""
    return cl * cphi - cd * sphi, cl * sphi + cd * cphi


def induction_parameters(cn, ct, sigma, F, sphi, cphi):
    """``(k, k')`` of the momentum balance (see module docstring)."""
    four_f_s = 4.0 * F * sphi
    return sigma * cn / (four_f_s * sphi), sigma * ct / (four_f_s * cphi)


@dataclass
class ElementState:
    """The state of blade elements at inflow angle ``phi``: angle of attack, polar
    coefficients, ``sin``/``cos`` of phi, force coefficients, Prandtl factor and the
    momentum-balance parameters ``k``, ``k'`` (module docstring)."""

    alpha: object
    cl: object
    cd: object
    sphi: object
    cphi: object
    cn: object
    ct: object
    F: object
    k: object
    kp: object


def element_state(phi, *, theta, polar, loss: LossModel, ops=NUMPY, r=None, chord=None,
                  blades=None, r_tip=None, r_hub=None,
                  geometry: ElementGeometry | None = None) -> ElementState:
    """:class:`ElementState` of elements with blade angle ``theta`` at inflow angle ``phi``;
    ``polar(alpha) -> (cl, cd)`` evaluates the section polars (tabulated for numpy, B-splines
    for CasADi); the elements are given by ``r, chord, blades, r_tip, r_hub`` or by their
    precomputed ``geometry``. The one place where the element equations are evaluated: the
    residual, the loads, the MIL design and the mission NLP all go through it."""
    g = element_geometry(r, chord, blades, r_tip, r_hub) if geometry is None else geometry
    alpha = theta - phi
    cl, cd = polar(alpha)
    sphi, cphi = ops.sin(phi), ops.cos(phi)
    cn, ct = force_coefficients(cl, cd, sphi, cphi)
    F = prandtl_factor(g, sphi, loss, ops)
    k, kp = induction_parameters(cn, ct, g.sigma, F, sphi, cphi)
    return ElementState(alpha, cl, cd, sphi, cphi, cn, ct, F, k, kp)


def element_mach(velocity, omega, r, speed_of_sound, ops=NUMPY):
    """Element Mach number ``sqrt(V^2 + (Omega r)^2) / a`` of the undisturbed relative flow.

    Induced velocities are left out so that the Mach number, and with it the polar, does not
    depend on the inflow angle being solved for. Against ``W / a`` at the converged solution
    this is at most 2.1 % higher (median 1.6 %) at the paper's takeoff point and 0.8 % at top
    of climb: the swirl slows the tangential flow more than the axial induction speeds it up
    (polars/README.md, "Compressibility").
    """
    return ops.sqrt(velocity * velocity + (omega * r) ** 2) / speed_of_sound


def at_element_mach(polar, *, velocity, omega, r, speed_of_sound, ops=NUMPY, chord=None,
                    nu=None):
    """``polar`` itself, or ``alpha -> polar(alpha, mach, re)`` at the :func:`element_mach`
    when ``speed_of_sound`` is given (a Mach-corrected polar, :mod:`propsched.compressibility`)
    and at the :func:`propsched.reynolds.element_reynolds` when the kinematic viscosity ``nu``
    is given (a Reynolds-dependent polar)."""
    if speed_of_sound is None and nu is None:
        return polar
    mach = None if speed_of_sound is None else element_mach(velocity, omega, r,
                                                            speed_of_sound, ops)
    if nu is None:
        return lambda alpha: polar(alpha, mach)
    re = element_reynolds(chord, velocity, omega, r, nu, ops)
    return lambda alpha: polar(alpha, mach, re)


def inflow_residual(phi, *, theta, r, chord, blades, r_tip, r_hub, velocity, omega, polar,
                    loss: LossModel, ops=NUMPY, speed_of_sound=None, nu=None):
    """Ning's residual ``R(phi) = sin(phi)(1 - k) - V/(Omega r) cos(phi)(1 + k')``; with
    ``speed_of_sound`` [m/s] and/or ``nu`` [m^2/s] the polar is called at the element Mach and
    Reynolds numbers (:func:`at_element_mach`).

    Returns ``(R, cl, cd, F)``."""
    polar = at_element_mach(polar, velocity=velocity, omega=omega, r=r,
                            speed_of_sound=speed_of_sound, ops=ops, chord=chord, nu=nu)
    st = element_state(phi, theta=theta, r=r, chord=chord, blades=blades, r_tip=r_tip,
                       r_hub=r_hub, polar=polar, loss=loss, ops=ops)
    return state_residual(st, r=r, velocity=velocity, omega=omega), st.cl, st.cd, st.F


def state_residual(st: ElementState, *, r, velocity, omega, lam=None):
    """Ning's residual of an :class:`ElementState` (see :func:`inflow_residual`); ``lam``:
    ``V / (Omega r)`` when already known (it does not depend on phi)."""
    lam = velocity / (omega * r) if lam is None else lam
    return st.sphi * (1.0 - st.k) - lam * st.cphi * (1.0 + st.kp)


@dataclass
class SectionLoads:
    """Per-section results at a converged (or NLP-feasible) inflow angle."""

    alpha: object
    cl: object
    cd: object
    a: object  # axial induction (u = a V)
    ap: object  # swirl induction (v = a' Omega r)
    W: object  # relative speed [m/s]
    dT_dr: object  # thrust per unit span, all blades [N/m]
    dQ_dr: object  # torque per unit span, all blades [N m/m]
    F: object


def element_loads(W, rho, chord, blades, r, cn, ct):
    """Thrust and torque per unit span of ``blades`` blades, ``dT/dr = B 1/2 rho W^2 c cn``,
    ``dQ/dr = B 1/2 rho W^2 c ct r``."""
    q_c = 0.5 * rho * (W * W) * chord * blades
    return q_c * cn, q_c * ct * r


def section_loads(phi, *, theta, r, chord, blades, r_tip, r_hub, velocity, omega, rho, polar,
                  loss: LossModel, ops=NUMPY, speed_of_sound=None, nu=None,
                  geometry: ElementGeometry | None = None) -> SectionLoads:
    """Loads of each blade element at inflow angle ``phi`` (all ``blades`` blades together).

    ``1 + a = 1/(1 - k)``, ``1 - a' = 1/(1 + k')``; the relative speed comes from the better
    conditioned side of the velocity triangle, ``W = Omega r (1 - a') / cos(phi)`` or
    ``W = V (1 + a) / sin(phi)`` (equal at a solution of the residual; the first also holds in
    hover, V = 0); loads by :func:`element_loads`. ``speed_of_sound``, ``nu``: as in
    :func:`inflow_residual`; ``geometry``: the elements' precomputed
    :class:`ElementGeometry` (as in :func:`element_state`).
    """
    polar = at_element_mach(polar, velocity=velocity, omega=omega, r=r,
                            speed_of_sound=speed_of_sound, ops=ops, chord=chord, nu=nu)
    st = element_state(phi, theta=theta, r=r, chord=chord, blades=blades, r_tip=r_tip,
                       r_hub=r_hub, polar=polar, loss=loss, ops=ops, geometry=geometry)
    one_minus_k = _nonzero(ops, 1.0 - st.k)
    one_plus_kp = _nonzero(ops, 1.0 + st.kp)
    w_tangential = omega * r / (one_plus_kp * st.cphi)
    w_axial = velocity / (one_minus_k * st.sphi)
    W = ops.fabs(ops.where(ops.fabs(st.cphi) >= ops.fabs(st.sphi), w_tangential, w_axial))
    dT_dr, dQ_dr = element_loads(W, rho, chord, blades, r, st.cn, st.ct)
    return SectionLoads(
        alpha=st.alpha, cl=st.cl, cd=st.cd, a=st.k / one_minus_k, ap=st.kp / one_plus_kp, W=W,
        dT_dr=dT_dr, dQ_dr=dQ_dr, F=st.F,
    )


def _nonzero(ops, x, tiny: float = 1e-12):
    """``x`` with magnitudes below ``tiny`` replaced by ``tiny`` (keeps divisions finite)."""
    return ops.where(ops.fabs(x) < tiny, tiny, x)


def rotor_coefficients(thrust, torque, omega, rho, diameter, velocity):
    """``(power, CT, CQ, CP, J, eta)`` from thrust [N] and torque [N m] (n in rev/s).

    ``CT = T/(rho n^2 D^4)``, ``CQ = Q/(rho n^2 D^5)``, ``CP = P/(rho n^3 D^5)``, ``J = V/(n D)``,
    ``eta = J CT / CP``.
    """
    n = omega / (2.0 * math.pi)
    power = torque * omega
    CT = thrust / (rho * n**2 * diameter**4)
    CQ = torque / (rho * n**2 * diameter**5)
    CP = power / (rho * n**3 * diameter**5)
    J = velocity / (n * diameter)
    eta = J * CT / CP
    return power, CT, CQ, CP, J, eta
