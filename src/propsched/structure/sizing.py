"""Blade structure of a designed propeller: the retention shank sized by a stated rule, and the
root stresses it is checked by.

Rule (what the bundled paper blade's 60 mm shank was sized by, by hand; its note in
``src/propsched/data/paper_propeller.json``): the blade is held by the pitch-change bearing,
the beam clamped there; a round solid shank of diameter d runs out to the cuff and blends into
the airfoil sections (:class:`propsched.geometry.Shank`, the section model of
:func:`propsched.structure.stations.stations_from_propeller`). At a section r the blade
carries

    F(r) = Omega_max^2 int_r^R m(rho) rho d rho          (centrifugal force, highest rpm)
    M(r) = T_b (r_T - r)                                 (takeoff thrust bending)
    sigma(r) = F / A + M / W                             (W = I / y_max, flapwise)

with Omega_max the highest rpm the requirements allow (their largest rpm bound, capped where
the static sea-level helical tip Mach reaches the tip-Mach limit), T_b the largest point
thrust per blade (normally takeoff) acting at r_T = 0.75 R (the thrust centroid of a
propeller blade's loading, ~0.7-0.75 R; an assumption, stated), A, I, y_max of the section
(flapwise: the smaller section modulus, conservative for bending in any direction). The
shank diameter is the smallest whole millimetre with ``safety_factor`` sigma(clamp) <= the
material's allowable (the shank's own mass included by iteration); its stations follow the
bundled blade's proportions to the hub ratio h: clamp at 0.845 h (the bearing inside the hub),
shank end at h + 0.035, blend end at h + 0.175 (r/R) or, where the bare airfoil sections
there cannot carry their own centrifugal load (a minimum-induced-loss blade is narrow at the
root: the paper blade's 78 mm chord at 0.40 R would see 2 800 MPa at 3000 rpm in solid
steel), at the smallest r/R outboard of which every airfoil section meets ``safety_factor``
sigma <= allowable: the structural root fairing (cuff) runs out to there, its section
constants blended linearly from the shank's to the airfoil's (structure only: the BEM still
sees the airfoils). Every one of these may be given instead (``[structure.shank]`` of the
requirements). The root-stress margin is ``allowable / (safety_factor max_r sigma(r))`` over
the whole blade (W in the blend linear between the shank's and the airfoil's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq

from propsched.errors import UserError
from propsched.geometry import Shank
from propsched.structure.beam import outboard_integral
from propsched.structure.sections import polygon_section_properties
from propsched.structure.stations import (
    STEEL,
    Material,
    mass_per_length,
    section_table,
    stations_from_propeller,
)

#: the bundled blade's shank proportions (r/R) relative to its hub ratio 0.225: clamp 0.19,
#: shank end 0.26, blend end 0.40
CLAMP_OVER_HUB = 0.845
END_OFFSET = 0.035
BLEND_OFFSET = 0.175
THRUST_ARM_R_OVER_R = 0.75
CONSTRUCTIONS = ("solid",)


@dataclass(frozen=True)
class ShankRule:
    """The shank sizing rule (module docstring); any field given replaces its rule value."""

    safety_factor: float = 2.0
    clamp_r_over_R: float | None = None
    end_r_over_R: float | None = None
    blend_end_r_over_R: float | None = None
    diameter_m: float | None = None  # given: not sized
    thrust_arm_r_over_R: float = THRUST_ARM_R_OVER_R

    def stations(self, hub_ratio: float) -> tuple[float, float, float]:
        """(clamp, shank end, blend end) r/R for a blade of ``hub_ratio``."""
        clamp = CLAMP_OVER_HUB * hub_ratio if self.clamp_r_over_R is None \
            else self.clamp_r_over_R
        end = hub_ratio + END_OFFSET if self.end_r_over_R is None else self.end_r_over_R
        blend = hub_ratio + BLEND_OFFSET if self.blend_end_r_over_R is None \
            else self.blend_end_r_over_R
        clamp = min(clamp, hub_ratio)
        end = max(end, clamp)
        blend = min(max(blend, end), 0.95)
        return clamp, end, blend

    def to_json(self) -> dict:
        return {"safety_factor": self.safety_factor, "clamp_r_over_R": self.clamp_r_over_R,
                "end_r_over_R": self.end_r_over_R,
                "blend_end_r_over_R": self.blend_end_r_over_R,
                "diameter_mm": None if self.diameter_m is None else self.diameter_m * 1e3,
                "thrust_arm_r_over_R": self.thrust_arm_r_over_R}


@dataclass(frozen=True)
class BladeStructure:
    """The requirements' blade structure: material, construction, shank rule and whether the
    design stage checks the root stress and the first-flap 1/rev crossing (``checks``, with
    the band ``margin``) on ``elements`` adapted beam elements (at the two ends of the rpm
    range: :mod:`propsched.design.structural`); ``margin`` and the engine ``orders`` are
    also the no-go bands' that ``campbell`` and ``schedule --nogo auto`` use for the design
    (its JSON ``operating`` block, :mod:`propsched.design.operating`)."""

    material: Material = STEEL
    construction: str = "solid"
    shank: ShankRule = field(default_factory=ShankRule)
    checks: bool = True
    margin: float = 0.02
    elements: int = 40
    source: str = ""
    orders: str = "1,2,3,4,B,2B"

    def to_json(self) -> dict:
        out = {"material": self.material.to_json(), "construction": self.construction,
               "shank_rule": self.shank.to_json(), "checks": self.checks,
               "flap_1p_margin": self.margin}
        if self.source:
            out["source"] = self.source
        return out


def highest_rpm(rpm_upper: float, diameter_m: float, tip_mach: float,
                speed_of_sound_mps: float = 340.294) -> float:
    """The highest rpm a propeller can be run at: ``rpm_upper`` capped where the static
    helical tip Mach (sea level, ISA) reaches ``tip_mach``."""
    return float(min(rpm_upper, tip_mach * speed_of_sound_mps * 60.0 / (math.pi * diameter_m)))


class _Blade:
    """What the sizing reads from one blade, computed once for its several station builds:
    the :class:`~propsched.structure.stations.SectionTable` (does not depend on the shank)
    and the flapwise section modulus I_min / y_max [m^3] of each airfoil section."""

    def __init__(self, prop):
        self.prop = prop
        self.table = tab = section_table(prop)
        p = polygon_section_properties(tab.coords, tab.chord_m)
        a = p.principal_angle[:, None]
        dx = tab.coords[..., 0] * tab.chord_m[:, None] - p.centroid_x[:, None]
        dy = tab.coords[..., 1] * tab.chord_m[:, None] - p.centroid_y[:, None]
        y_max = np.max(np.abs(-dx * np.sin(a) + dy * np.cos(a)), axis=1)
        self.modulus = p.I_min / y_max

    def airfoil_modulus(self, r) -> np.ndarray:
        """Flapwise section modulus of the airfoil sections at r, linear in r between the
        sections."""
        return np.interp(r, self.table.r_m, self.modulus)

    def stations(self, material, shank: Shank | None, torsion: bool = False):
        """The 101 stations of the blade with ``shank`` (None: bare, clamped at the hub)."""
        return stations_from_propeller(replace(self.prop, shank=shank), material,
                                       n_stations=101, torsion=torsion, table=self.table)

    def mass(self, material, shank: Shank | None):
        """(r, m) of :meth:`stations` (the same numbers), the mass only."""
        return mass_per_length(replace(self.prop, shank=shank), material, n_stations=101,
                               table=self.table)


def _stress_profile(r, mass, rho, blade: _Blade, omega: float, thrust_per_blade: float,
                    r_thrust: float, shank: Shank | None = None) -> np.ndarray:
    """sigma(r) = F/A + M/W [Pa] at the stations r of mass per length ``mass`` of material
    density ``rho`` (module docstring). Inside the shank W is the round section's, in the
    blend it runs linearly to the airfoil's."""
    f = omega**2 * outboard_integral(r, mass, r, 1)
    m = thrust_per_blade * np.maximum(r_thrust - r, 0.0)
    area = mass / rho
    w = blade.airfoil_modulus(r)
    if shank is not None:
        tip = blade.prop.radius_m
        r_e, r_b = shank.end_r_over_R * tip, shank.blend_end_r_over_R * tip
        w_s = math.pi * shank.minor_axis_m**2 * shank.major_axis_m / 32.0
        w_b = float(blade.airfoil_modulus([r_b])[0])
        t = np.clip((r - r_e) / max(r_b - r_e, 1e-12), 0.0, 1.0)
        w = np.where(r < r_b, (1 - t) * w_s + t * w_b, w)
    return f / area + m / w


def _blend_end_for_strength(blade: _Blade, material, omega, thrust_per_blade, r_thrust, sf,
                            lowest: float) -> float | None:
    """Smallest r/R >= ``lowest`` outboard of which every airfoil section meets
    sf sigma <= allowable (None if none inside 0.95 R): where the root fairing may end.
    The bare blade's stations and mass: :meth:`_Blade.mass` (those of its station build)."""
    r, mass = blade.mass(material, None)
    sig = _stress_profile(r, mass, material.rho_kgpm3, blade, omega, thrust_per_blade,
                          r_thrust)
    tip = blade.prop.radius_m
    inner = r < 0.95 * tip
    bad = np.flatnonzero((sf * sig > material.allowable_Pa) & inner)
    r_ok = lowest * tip if bad.size == 0 else \
        max(lowest * tip, float(r[min(bad[-1] + 1, r.size - 1)]))
    return None if r_ok > 0.95 * tip else r_ok / tip


def _loads(r_m, m, omega: float, thrust_per_blade: float, r_thrust: float):
    """Centrifugal force and thrust bending moment at the clamp r_m[0] (module docstring)."""
    f = omega**2 * outboard_integral(r_m, m, r_m[:1], 1)[0]
    return float(f), float(thrust_per_blade * max(r_thrust - r_m[0], 0.0))


def sized_structure(prop, structure: BladeStructure, rpm_max: float,
                    thrust_per_blade: float):
    """The propeller with its shank sized by the rule (or as given) and the sizing numbers.

    Returns (propeller with ``shank``, dict with the loads, stresses, diameter, margin).
    """
    sized, info, _ = sized_blade(prop, structure, rpm_max, thrust_per_blade)
    return sized, info


def sized_blade(prop, structure: BladeStructure, rpm_max: float, thrust_per_blade: float):
    """:func:`sized_structure` and the sized blade's 101 stations with torsion (the design
    stage's beam, :mod:`propsched.design.structural`).

    The blade's sections are read once (:class:`_Blade`); the station builds (the bare
    blade's for the blend end, the sized blade's) interpolate them as
    :func:`~propsched.structure.stations.stations_from_propeller` does and each fixed-point
    step of the shank diameter needs only the mass (:func:`~propsched.structure.stations.
    mass_per_length`), so the numbers are those of separate full builds.
    """
    if structure.construction not in CONSTRUCTIONS:
        raise UserError(f"construction {structure.construction!r}: only "
                        f"{', '.join(CONSTRUCTIONS)} is modelled")
    mat, rule = structure.material, structure.shank
    if mat.allowable_Pa is None:
        raise UserError(f"material {mat.name!r} has no allowable stress: give allowable_MPa")
    blade = _Blade(prop)
    tip = prop.radius_m
    clamp, end, blend = rule.stations(prop.hub_ratio)
    omega = rpm_max * math.pi / 30.0
    r_t = rule.thrust_arm_r_over_R * tip
    sf, allow = rule.safety_factor, mat.allowable_Pa
    strong = None
    if rule.blend_end_r_over_R is None:  # the fairing runs out where the airfoil can carry
        strong = _blend_end_for_strength(blade, mat, omega, thrust_per_blade, r_t, sf, blend)
        blend = blend if strong is None else strong

    def shank_of(d):
        return Shank(clamp, end, blend, d, d, note="sized by propsched.structure.sizing")

    if rule.diameter_m is not None:
        d = rule.diameter_m
    else:
        d = 0.05 * tip
        for _ in range(4):  # the shank's own mass: a few fixed-point steps
            f_c, m_c = _loads(*blade.mass(mat, shank_of(d)), omega, thrust_per_blade, r_t)

            def excess(x, f_c=f_c, m_c=m_c):
                return sf * (4 * f_c / (math.pi * x * x) + 32 * m_c / (math.pi * x**3)) - allow

            d_new = brentq(excess, 1e-4, 2 * tip, xtol=1e-7)
            if abs(d_new - d) < 1e-5:
                d = d_new
                break
            d = d_new
        d = math.ceil(d * 1e3 - 1e-9) / 1e3  # the next whole millimetre
    sized = replace(prop, shank=shank_of(d))
    st = blade.stations(mat, sized.shank, torsion=True)
    f_c, m_c = _loads(st.r_m, st.mass_per_length_kgpm, omega, thrust_per_blade, r_t)
    sig = _stress_profile(st.r_m, st.mass_per_length_kgpm, mat.rho_kgpm3, blade, omega,
                          thrust_per_blade, r_t, sized.shank)
    worst = int(np.argmax(sig))
    s_clamp = float(sig[0])
    margin = allow / (sf * float(sig[worst]))
    mass = float(np.trapezoid(st.mass_per_length_kgpm, st.r_m))
    return sized, {
        "rule": "sigma = F/A + M/W along the blade; F: centrifugal force at the highest rpm, "
                "M: largest point thrust per blade at thrust_arm_r_over_R; shank diameter: "
                "smallest whole mm with safety_factor sigma(clamp) <= allowable; blend end: "
                "where the airfoil sections carry their load (propsched.structure.sizing)",
        "rpm_max": round(rpm_max, 2), "thrust_per_blade_N": round(thrust_per_blade, 2),
        "safety_factor": sf, "allowable_MPa": round(allow / 1e6, 3),
        "shank_diameter_mm": round(d * 1e3, 3), "shank_given": rule.diameter_m is not None,
        "clamp_r_over_R": round(clamp, 5), "end_r_over_R": round(end, 5),
        "blend_end_r_over_R": round(blend, 5),
        "blade_mass_kg": round(mass, 4), "centrifugal_force_kN": round(f_c / 1e3, 4),
        "bending_moment_Nm": round(m_c, 3),
        "stress_clamp_MPa": round(s_clamp / 1e6, 3),
        "stress_max_MPa": round(float(sig[worst]) / 1e6, 3),
        "stress_max_r_over_R": round(float(st.r_m[worst]) / tip, 4),
        "blend_end_by_strength": strong is not None,
        "root_stress_margin": round(margin, 4),
    }, st
