"""Minimum-induced-loss (MIL) propeller design after Adkins & Liebeck (1994), vectorised over
designs.

Reference: C. N. Adkins and R. H. Liebeck, "Design of optimum propellers", J. Propulsion and
Power 10(5), 676-682, 1994 (A&L below). Given blade count ``B``, tip and hub radius, flight
speed ``V``, rotational speed ``Omega``, air data, a required thrust ``T`` and, per blade element,
a section polar and a design angle of attack, the method finds the chord and blade angle that
give the Betz (minimum induced loss) loading. With ``zeta = v'/V`` the displacement-velocity
ratio of the wake, ``lambda = V/(Omega R)``, ``xi = r/R``, ``x = Omega r / V`` (A&L Eqs. 18-27):

* ``tan(phi) = lambda (1 + zeta/2) / xi``                              (flow angle)
* ``G = F x cos(phi) sin(phi)``,  ``W c = 4 pi lambda G V R zeta / (cl B)``  (circulation)
* ``eps = cd/cl``,  ``a = zeta/2 cos^2(phi) (1 - eps tan phi)``,
  ``a' = zeta/(2x) cos(phi) sin(phi) (1 + eps/tan phi)``,  ``W = V (1 + a)/sin(phi)``
* ``c = (W c)/W``,  ``beta = alpha + phi``
* ``I1' = 4 xi G (1 - eps tan phi)``, ``I2' = lambda I1'/(2 xi) (1 + eps/tan phi) sin phi cos phi``,
  ``J1' = 4 xi G (1 + eps/tan phi)``, ``J2' = J1'/2 (1 - eps tan phi) cos^2 phi``
* ``Tc = 2T/(rho V^2 pi R^2) = I1 zeta - I2 zeta^2`` gives the new ``zeta``;
  ``Pc = 2P/(rho V^3 pi R^2) = J1 zeta + J2 zeta^2``.

Iterate on ``zeta`` to a fixed point. Two deliberate choices make the design *exactly*
consistent with :mod:`propsched.bem` (an analysis of the design at its design point returns
the design thrust to solver precision — checked in ``tests/test_design_mil.py``):

1. The Prandtl factor ``F`` is the BEM's own (:func:`propsched.bem.equations.prandtl_loss`,
   Ning's form with the local flow angle; tip and, by default, hub loss). A&L write the tip
   factor with the tip flow angle ``phi_t``; any F works in their derivation as long as the
   analysis uses the same one, and with the BEM's F the A&L relations for ``a``, ``a'`` and
   ``W c`` reduce exactly to Ning's ``k = a/(1+a)``, ``k' = a'/(1-a')`` (derivation in the
   README "MIL design").
2. The integrals ``I1, I2, J1, J2`` use the BEM's quadrature: the midpoint rule over the blade
   elements with their cell widths ``dr`` (no trapezoid, no extrapolation to hub and tip).

Arrays: section inputs ``(D, S)``, rotor inputs ``(D,)`` (or scalars that broadcast).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from propsched.atmosphere import isa
from propsched.bem.equations import (
    LossModel,
    element_loads,
    element_mach,
    element_state,
    prandtl_loss,
)
from propsched.config import current as current_config
from propsched.geometry import (
    AirfoilStation,
    Propeller,
    blend_polars,
    blend_weights,
    paper_station_positions,
    per_design,
    section_positions,
)
from propsched.polars import ALPHA_GRID_RAD, PolarTable, load_database
from propsched.reynolds import element_reynolds

#: minimum design lift coefficient accepted (A&L divide by cl)
CL_MIN_DESIGN = 1e-3


@dataclass(frozen=True)
class DesignPoint:
    """A MIL design point (SI): thrust [N], flight speed [m/s], ISA altitude [m], rpm."""

    thrust: float
    velocity: float
    altitude: float
    rpm: float

    @property
    def omega(self) -> float:
        return self.rpm * math.pi / 30.0


#: The paper's top-of-climb design point per engine (Table 2: 7.06 kN total, Mach 0.35 at
#: 3048 m = 114.15 m/s) at the selected propeller's 1337 rpm (section 5.2).
PAPER_TOC = DesignPoint(thrust=3530.0, velocity=114.15, altitude=3048.0, rpm=1337.0)


@dataclass
class MILResult:
    """A batch of MIL designs: section arrays ``(D, S)``, rotor arrays ``(D,)`` (SI, rad)."""

    r: np.ndarray
    dr: np.ndarray
    chord: np.ndarray
    twist: np.ndarray  # blade angle beta = alpha + phi at zero pitch offset [rad]
    phi: np.ndarray
    alpha: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    a: np.ndarray
    ap: np.ndarray
    W: np.ndarray
    F: np.ndarray
    re: np.ndarray
    mach: np.ndarray
    zeta: np.ndarray
    thrust: np.ndarray
    power: np.ndarray
    torque: np.ndarray
    efficiency: np.ndarray
    converged: np.ndarray  # zeta iteration converged and the thrust is reachable
    feasible_thrust: np.ndarray  # Tc <= I1^2/(4 I2): the requested thrust exists
    tc_ratio: np.ndarray  # Tc / (I1^2/(4 I2)) at the final zeta: > 1 where no MIL design exists
    iterations: int
    extra: dict = field(default_factory=dict)


def _section_polar(polars, alpha, mach, re=None):
    """Evaluate a (D, S, n_alpha) polar table at ``alpha`` (D, S) -> (cl, cd) (D, S), at the
    element Mach numbers ``mach`` (D, S) when the table is Mach-corrected, and at the element
    Reynolds numbers ``re`` (D, S) when it is Reynolds-dependent."""
    if getattr(polars, "reynolds_dependent", False):
        cl, cd = polars(alpha[:, None, :], None if getattr(polars, "section_mach", None) is None
                        else mach[:, None, :], re[:, None, :])
    elif getattr(polars, "section_mach", None) is None:
        cl, cd = polars(alpha[:, None, :])
    else:
        cl, cd = polars(alpha[:, None, :], mach[:, None, :])
    return cl[:, 0, :], cd[:, 0, :]


#: relative change of the element Reynolds numbers below which the MIL design with
#: Reynolds-dependent polars counts as consistent (with the zeta tolerance)
RE_RTOL = 1e-10
#: element Reynolds number the Reynolds-dependent design starts from (any start converges:
#: the polars depend weakly on ln Re)
RE_START = 1e6


def max_ld_alpha(table: PolarTable) -> np.ndarray:
    """Angle of attack of maximum cl/cd of each tabulated section polar, within its trusted
    range, refined by a parabola through the grid maximum and its two neighbours (so that it
    varies continuously along the blend instead of jumping by grid steps). Shape = table
    leading shape ``(..., S)`` [rad]."""
    grid = ALPHA_GRID_RAD
    lo = table.alpha_trusted_min[..., None]
    hi = table.alpha_trusted_max[..., None]
    inside = (grid >= lo - 1e-12) & (grid <= hi + 1e-12)
    ld = np.where(inside, table.cl / np.maximum(table.cd, 1e-6), -np.inf)
    j = np.argmax(ld, axis=-1)
    n = grid.size
    jm, jp = np.clip(j - 1, 0, n - 1), np.clip(j + 1, 0, n - 1)
    f0 = np.take_along_axis(ld, j[..., None], -1)[..., 0]
    fm = np.take_along_axis(ld, jm[..., None], -1)[..., 0]
    fp = np.take_along_axis(ld, jp[..., None], -1)[..., 0]
    denom = fm - 2.0 * f0 + fp
    ok = np.isfinite(fm) & np.isfinite(fp) & (denom < 0) & (jm < j) & (jp > j)
    with np.errstate(invalid="ignore", divide="ignore"):
        shift = np.where(ok, 0.5 * (fm - fp) / np.where(ok, denom, -1.0), 0.0)
    step = grid[1] - grid[0]
    return grid[j] + np.clip(shift, -0.5, 0.5) * step


def design_mil(r, dr, r_tip, r_hub, blades, velocity, omega, rho, nu, speed_of_sound, thrust,
               polars, alpha_design=None, *, loss: LossModel = LossModel(),
               tol: float = 1e-12, maxiter: int = 200) -> MILResult:
    """Adkins-Liebeck MIL design for a required thrust, for ``D`` designs at once.

    ``r, dr``: blade-element radii and cell widths (D, S) [m]; ``r_tip, r_hub, blades,
    velocity, omega, rho, nu, speed_of_sound, thrust``: (D,) or scalars (SI); ``polars``: a
    :class:`PolarTable` with (D, S, n_alpha) tables (or any ``alpha(D,1,S) -> (cl, cd)``
    callable); ``alpha_design``: (D, S) design angle of attack [rad], default the max-L/D
    angle of each section polar (:func:`max_ld_alpha`).

    A Reynolds-dependent ``polars`` (``reynolds_dependent``, e.g. a
    :class:`PolarTable` over Re levels) is evaluated at each element's own Reynolds number,
    the BEM's (:func:`propsched.reynolds.element_reynolds` of the chord being designed), inside
    the zeta fixed point: each iteration takes the chord of the current zeta, its element Re
    and the polars there, so that the design converges to Re-consistent polars (a design
    stops when zeta changes by less than ``tol`` and the element Re by less than
    :data:`RE_RTOL`). The analysis of the design then evaluates the same polars.
    """
    r = np.atleast_2d(np.asarray(r, dtype=float))
    dr = np.broadcast_to(np.asarray(dr, dtype=float), r.shape)
    n_d = r.shape[0]

    def col(v):
        return np.broadcast_to(np.asarray(v, dtype=float).reshape(-1, 1), (n_d, 1))

    R, Rh, B = col(r_tip), col(r_hub), col(blades)
    V, Om, rho_, nu_, a_snd, T = (col(v) for v in (velocity, omega, rho, nu, speed_of_sound,
                                                    thrust))
    if alpha_design is None:
        alpha_design = max_ld_alpha(polars)
    alpha = np.broadcast_to(np.asarray(alpha_design, dtype=float), r.shape)
    mach = element_mach(V, Om, r, a_snd)
    by_re = getattr(polars, "reynolds_dependent", False)
    re_el = np.full(r.shape, RE_START)
    cl, cd = _section_polar(polars, alpha, mach, re_el)
    cl, cd = np.maximum(cl, CL_MIN_DESIGN), np.array(cd)
    eps = cd / cl
    xi = r / R
    dxi = dr / R
    lam = V / (Om * R)
    x = Om * r / V
    area = math.pi * R * R
    Tc = 2.0 * T / (rho_ * V * V * area)
    zeta = np.sqrt(1.0 + Tc) - 1.0  # actuator-disk start: zeta = 2a, Tc = 4a(1+a)
    feasible = np.ones((n_d, 1), dtype=bool)
    tc_ratio = np.zeros((n_d, 1))
    done = np.zeros((n_d, 1), dtype=bool)
    it = 0
    pol, n_k = polars, n_d  # the polars of the designs still iterating, and their count
    for it in range(1, maxiter + 1):  # noqa: B007
        # each design stops on its own (its result does not depend on the rest of the
        # batch): an iteration works on the designs still iterating only
        k = np.flatnonzero(~done[:, 0])
        xi_k, lam_k, zeta_k = xi[k], lam[k], zeta[k]
        phi = np.arctan(lam_k * (1.0 + 0.5 * zeta_k) / xi_k)
        sphi, cphi = np.sin(phi), np.cos(phi)
        tphi = sphi / cphi
        F = prandtl_loss(phi, r[k], R[k], Rh[k], B[k], loss, sphi=sphi)
        G = F * x[k] * cphi * sphi
        re_change = None
        if by_re:  # the polars at the element Re of this zeta's chord (the BEM's Re)
            chord = _chord(zeta_k, lam_k, G, V[k], R[k], cl[k], B[k], eps[k], cphi, sphi,
                           tphi)
            re_new = element_reynolds(chord, V[k], Om[k], r[k], nu_[k])
            if k.size != n_k:  # the designs' polars, taken again only when some stopped
                pol, n_k = polars if k.size == n_d else _designs(polars, k), k.size
            cl_new, cd_new = _section_polar(pol, alpha[k], mach[k], re_new)
            re_change = np.max(np.abs(re_new / re_el[k] - 1.0), axis=1, keepdims=True)
            re_el[k] = re_new
            cl[k] = np.maximum(cl_new, CL_MIN_DESIGN)
            cd[k] = cd_new
            eps[k] = cd[k] / cl[k]
        eps_k = eps[k]
        i1p = 4.0 * xi_k * G * (1.0 - eps_k * tphi)
        i2p = lam_k * i1p / (2.0 * xi_k) * (1.0 + eps_k / tphi) * sphi * cphi
        I1 = np.sum(i1p * dxi[k], axis=1, keepdims=True)
        I2 = np.sum(i2p * dxi[k], axis=1, keepdims=True)
        half = I1 / (2.0 * I2)
        disc = half * half - Tc[k] / I2
        zeta_new = half - np.sqrt(np.maximum(disc, 0.0))
        feasible[k] = disc >= 0.0
        tc_ratio[k] = Tc[k] / (I2 * half * half)
        change = np.abs(zeta_new - zeta_k)
        zeta[k] = zeta_new
        done[k] = (change < tol) & (re_change < RE_RTOL) if by_re else change < tol
        if done.all():
            break
    converged = feasible & done
    # final geometry at the converged zeta
    phi = np.arctan(lam * (1.0 + 0.5 * zeta) / xi)
    sphi, cphi = np.sin(phi), np.cos(phi)
    tphi = sphi / cphi
    F = prandtl_loss(phi, r, R, Rh, B, loss)
    G = F * x * cphi * sphi
    Wc = 4.0 * math.pi * lam * G * V * R * zeta / (cl * B)
    a = 0.5 * zeta * cphi * cphi * (1.0 - eps * tphi)
    ap = zeta / (2.0 * x) * cphi * sphi * (1.0 + eps / tphi)
    W = V * (1.0 + a) / sphi
    chord = Wc / W
    # loads with the BEM's element equations at the design angle (equal to the I/J integrals)
    st = element_state(phi, theta=alpha + phi, r=r, chord=chord, blades=B, r_tip=R, r_hub=Rh,
                       polar=lambda _alpha: (cl, cd), loss=loss)
    dT, dQ = element_loads(W, rho_, chord, B, r, st.cn, st.ct)
    thrust_out = np.sum(dT * dr, axis=1)
    torque = np.sum(dQ * dr, axis=1)
    power = torque * Om[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        eff = thrust_out * V[:, 0] / power
    return MILResult(
        r=r, dr=dr, chord=chord, twist=alpha + phi, phi=phi, alpha=alpha, cl=cl, cd=cd, a=a,
        ap=ap, W=W, F=F, re=Wc / nu_, mach=W / a_snd, zeta=zeta[:, 0], thrust=thrust_out,
        power=power, torque=torque, efficiency=eff, converged=converged[:, 0],
        feasible_thrust=feasible[:, 0], tc_ratio=tc_ratio[:, 0], iterations=it,
    )


def _designs(polars, k):
    """The polars of designs ``k`` of a batch polar (a view where the polar offers one)."""
    if hasattr(polars, "take"):
        return polars.take(k)
    from propsched.bem.cases import CasePolars

    return CasePolars.from_table(polars, k)


def _chord(zeta, lam, G, V, R, cl, B, eps, cphi, sphi, tphi):
    """A&L chord ``c = (W c) / W`` at ``zeta`` (module docstring)."""
    a = 0.5 * zeta * cphi * cphi * (1.0 - eps * tphi)
    return 4.0 * math.pi * lam * G * V * R * zeta / (cl * B) * sphi / (V * (1.0 + a))


def design_mil_re(r, dr, r_tip, r_hub, blades, velocity, omega, rho, nu, speed_of_sound,
                  thrust, polar_for_re: Callable[[np.ndarray], PolarTable], alpha_design=None,
                  *, re_start=None, re_rtol: float = 1e-4, max_re_iter: int = 50,
                  loss: LossModel = LossModel()) -> MILResult:
    """MIL design with Reynolds-dependent section polars, the section Reynolds numbers iterated
    to consistency: ``polar_for_re(re (D, S)) -> PolarTable`` is rebuilt from the Reynolds
    numbers ``W c / nu`` of the previous design until they change by less than ``re_rtol``
    (relative). ``alpha_design`` may be a callable ``table -> (D, S)``, an array, or None
    (max L/D). ``result.extra['re_iterations']`` counts the redesigns."""
    r = np.atleast_2d(np.asarray(r, dtype=float))
    re = np.full(r.shape, 1e6) if re_start is None else np.broadcast_to(re_start, r.shape)
    res = None
    k = 0
    for k in range(1, max_re_iter + 1):  # noqa: B007
        table = polar_for_re(re)
        alpha = alpha_design(table) if callable(alpha_design) else alpha_design
        res = design_mil(r, dr, r_tip, r_hub, blades, velocity, omega, rho, nu, speed_of_sound,
                         thrust, table, alpha, loss=loss)
        change = np.max(np.abs(res.re / re - 1.0))
        re = res.re
        if change < re_rtol:
            break
    res.extra["re_iterations"] = k
    res.extra["re_converged"] = bool(change < re_rtol)
    return res


# ------------------------------------------------------------------------ station-airfoil design
def design_alpha(station_polars, weights, rule: str = "stations") -> np.ndarray:
    """Design angle of attack of each section (S,) [rad] from the station polars and the
    (S, K) blending weights: ``"stations"`` blends the stations' max-L/D angles,
    ``"blended"`` takes the max-L/D angle of each blended polar."""
    if rule == "stations":
        st = PolarTable(np.stack([p.cl for p in station_polars]),
                        np.stack([p.cd for p in station_polars]), 0, 0,
                        [p.alpha_trusted_min for p in station_polars],
                        [p.alpha_trusted_max for p in station_polars])
        return weights @ max_ld_alpha(st)
    if rule == "blended":
        return max_ld_alpha(blend_polars(station_polars, weights))
    raise ValueError(f"unknown alpha rule {rule!r}")


def station_reynolds(section_t, section_re, station_t) -> np.ndarray:
    """Reynolds number at each design station (D, K): the section Reynolds numbers (D, S)
    interpolated linearly along the blade fraction ``t`` and held at the end elements' values
    beyond them (the hub and tip stations lie half a cell outside the first and last
    element)."""
    section_re = np.atleast_2d(section_re)
    out = np.empty((section_re.shape[0], len(station_t)))
    # one interpolation matrix for all designs: the same t grids for every design
    w = blend_weights(np.asarray(section_t), np.asarray(station_t))  # (K, S)
    out[:] = per_design(section_re, w)
    return out


def design_propeller(airfoils, diameter_m: float, blades: int, hub_ratio: float,
                     point: DesignPoint = PAPER_TOC, *, re=None, name: str = "propeller",
                     n_sections: int = 31, loss: LossModel = LossModel(),
                     alpha_rule: str = "stations",
                     max_re_iter: int = 20) -> tuple[Propeller, MILResult]:
    """MIL propeller from 4 station airfoils (hub, 1/3, 2/3, tip of the blade; paper Fig. 1).

    Each station uses the database polar of its airfoil at ``re[k]``; with ``re=None`` the
    station Reynolds numbers are iterated to consistency: design, take each station's
    Reynolds number (:func:`station_reynolds`), switch the station to the database polar of
    that airfoil nearest to it (geometrically), redesign, until no station changes polar (or a
    cycle is detected, then the last design is kept and ``design['re_consistent']`` is False).
    Sections are blended from the station polars (:func:`propsched.geometry.blend_polars`).
    Design angle of attack (``alpha_rule``): ``"stations"`` (default; the issue's and
    JavaProp's model) = the max-L/D angle of each *station* polar, blended to the sections with
    the same linear weights as the polars; ``"blended"`` = the max-L/D angle of each blended
    section polar. The second jumps where the L/D maximum of a 2-airfoil mix switches from one
    parent's peak to the other's, which puts steps into the chord (see README "MIL design").
    """
    db = load_database()
    k_st = len(airfoils)
    station_r = paper_station_positions(hub_ratio) if k_st == 4 else (
        hub_ratio + (1 - hub_ratio) * np.linspace(0, 1, k_st))
    sec_r = section_positions(hub_ratio, n_sections)
    weights = blend_weights(station_r, sec_r)
    R = 0.5 * diameter_m
    atm = isa(point.altitude)
    fixed = re is not None
    res_list = list(re) if fixed else [1e6] * k_st
    rows = [db.polar_index(a, r_) for a, r_ in zip(airfoils, res_list, strict=True)]
    seen = []
    consistent = fixed
    for _ in range(max_re_iter):
        polars = [db.polar(i) for i in rows]
        table = blend_polars(polars, weights, current_config().compressibility)
        table = PolarTable.stack([table])
        alpha = design_alpha(polars, weights, alpha_rule)[None]
        edges = np.concatenate(([hub_ratio * R], 0.5 * (sec_r[1:] + sec_r[:-1]) * R, [R]))
        res = design_mil(sec_r[None] * R, np.diff(edges)[None], R, hub_ratio * R, blades,
                         point.velocity, point.omega, atm.density_kgpm3,
                         atm.kinematic_viscosity_m2ps, atm.speed_of_sound_mps, point.thrust,
                         table, alpha, loss=loss)
        st_re = station_reynolds((sec_r - hub_ratio) / (1 - hub_ratio), res.re,
                                 (station_r - hub_ratio) / (1 - hub_ratio))[0]
        if fixed:
            break
        new_rows = [db.polar_index(a, float(x)) for a, x in zip(airfoils, st_re, strict=True)]
        if new_rows == rows:
            consistent = True
            break
        seen.append(tuple(rows))
        rows = new_rows
        if tuple(rows) in seen:
            break
    stations = tuple(AirfoilStation(float(sr), airfoil=a, re=float(db.polar_re[i]))
                     for sr, a, i in zip(station_r, airfoils, rows, strict=True))
    design = {
        "method": "Adkins & Liebeck (1994) minimum induced loss, propsched.design.mil",
        "design_point": {"thrust_N": point.thrust, "velocity_mps": point.velocity,
                         "altitude_m": point.altitude, "rpm": point.rpm},
        "design_alpha": {"stations": "max L/D of each station polar, blended linearly",
                         "blended": "max L/D of each blended section polar"}[alpha_rule],
        "loss": {"tip": loss.tip, "hub": loss.hub},
        "power_W": float(res.power[0]),
        "thrust_W_check_N": float(res.thrust[0]),
        "efficiency": float(res.efficiency[0]),
        "zeta": float(res.zeta[0]),
        "station_re_actual": [float(v) for v in st_re],
        "re_consistent": bool(consistent),
        "converged": bool(res.converged[0]),
    }
    design["thrust_N"] = design.pop("thrust_W_check_N")
    prop = Propeller(name=name, diameter_m=float(diameter_m), hub_ratio=float(hub_ratio),
                     blades=int(blades), stations=stations, r_over_R=sec_r,
                     chord_m=res.chord[0], twist_rad=res.twist[0], design=design)
    return prop, res
