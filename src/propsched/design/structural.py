"""Structural checks of the design stage (issue 20, item 2): every design gets the blade
structure of the requirements' ``[structure]`` table (:class:`~propsched.structure.sizing.
BladeStructure`: material, shank sized by :func:`propsched.structure.sizing.sized_structure`)
and two constraints, on by default (``checks = false`` switches them off):

``stress``   ``safety_factor sigma_max / allowable - 1`` (<= 0: root stress margin >= 1) with
             sigma_max the largest F/A + M/W along the blade at the highest rpm the
             requirements allow (the envelope's top rpm capped at the static tip-Mach rpm) and
             the largest point thrust.
``flap_1p``  no 1/rev crossing of the lowest mode (the first flap mode; any other mode lies
             above it) with the band margin m inside the operating rpm range
             [rpm_lo, rpm_hi] (the envelope's rpm range, :mod:`propsched.design.operating`,
             to the highest rpm above): with rho = (rpm/60) / f_1,
             ``g = min(1 + m - rho(rpm_lo), rho(rpm_hi) - (1 - m)) / m`` (<= 0: clear).

Why the two ends of the range suffice (rho is the lowest mode's, and increases with rpm): the
beam's stiffness is affine in s = Omega^2 and its mass does not depend on Omega,
K(s) = K_e + s (K_T - K_S) (:meth:`propsched.structure.beam.BeamModel.stiffness`: tension,
softening, precone and tip-mass terms all scale with Omega^2), so the lowest eigenvalue

    lambda_1(s) = min_phi (phi^T K_e phi + s phi^T (K_T - K_S) phi) / (phi^T M phi)

is a minimum of functions affine in s, hence concave (Rayleigh's minimum principle, e.g. Bathe,
"Finite Element Procedures", 1996, chapter 10), with lambda_1(0) > 0 (the clamped blade
at rest). For a concave lambda_1 the chord slope (lambda_1(s) - lambda_1(0)) / s does not
increase, so lambda_1(s) / s = chord slope + lambda_1(0) / s strictly decreases, and
rho^2 = (Omega / 2 pi)^2 / f_1^2 = s / lambda_1(s) strictly increases with s (as long as
lambda_1 > 0; once it is not, the solve at rpm_hi raises too). So min rho is rho(rpm_lo) and
max rho is rho(rpm_hi): the two end solves give the g of any sampling of the range that
includes its ends (``tests/test_structure_sizing.py`` sweeps rho densely). The two solves
are :meth:`~propsched.structure.beam.BeamModel.first_frequencies`: the lowest eigenvalue by
block inverse iteration on the banded matrices, certified by Sylvester's law of inertia to
be the lowest mode's (so the argument above applies to what is computed), equal to the dense
solution to the ~1e-7 relative to which the double-precision matrices define it (the former
5 dense samples: the same g to ~1e-5). This holds for the lowest mode only: higher modes,
the nogo constraint's (:mod:`propsched.design.margin`), are not concave and are still
sampled.

The beam: ``elements`` (default 40) adapted elements (:func:`propsched.structure.beam.
adapted_nodes`) with torsion; frequencies per rev of the first flap, edge and torsion mode (by
their strain energy) at the design-point rpm are reported. Computed for the designs that meet
every other constraint only (elsewhere 0: infeasible already), one design at a time (a shank
sizing whose last stations build is the beam's, and a 200-dof beam with two first-mode
solves and one design-point solve with mode shapes: measured in ``docs/theory/structure.md``).
The design-point solve (:func:`design_point_modes`) looks for each family's first mode among
the lowest 8; when the lowest 4 already hold all three families (every sized paper blade
but 5 of 1893 seen, 287 of 315 Velis- and ATR-class ones) those 4 decide alone, by
:meth:`~propsched.structure.beam.BeamModel.lowest_modes` (Lanczos on the banded matrices,
certified by a Sturm count), the dense 8-mode solve otherwise.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from propsched.design.operating import envelope_from_requirements
from propsched.design.requirements import Requirements
from propsched.structure._blas import single_blas_thread
from propsched.structure.beam import BeamModel
from propsched.structure.sizing import highest_rpm, sized_blade

NAMES = ("stress", "flap_1p")
FAMILIES = ("flap", "edge", "torsion")
#: the design-point modes searched for each family's first, and the fewer solved for first
#: (a sized blade's lowest 4 are flap 1, edge 1 and flap 2 and torsion 1 in either order,
#: except where torsion 1 lies above flap 3: module docstring)
MODES = 8
FAST_MODES = 4


class StructuralChecks:
    """The ``stress`` and ``flap_1p`` constraints and the per-rev frequencies of a batch."""

    def __init__(self, req: Requirements):
        self.req = req
        self.spec = req.blade
        # the operating range: the envelope the design carries (design.operating)
        self.rpm_lo, self.rpm_hi = envelope_from_requirements(req).rpm_range

    def design(self, prop):
        """(sized propeller, sizing dict, highest rpm, the sized blade's stations with
        torsion) of one design."""
        rpm_max = highest_rpm(self.rpm_hi, prop.diameter_m, self.req.tip_mach)
        sized, info, st = sized_blade(prop, self.spec, rpm_max,
                                      self.req.max_thrust / prop.blades)
        return sized, info, rpm_max, st

    def evaluate(self, props, rpm_design) -> dict[str, np.ndarray]:
        """Per design: ``g_stress``, ``g_flap_1p``, ``root_stress_margin``,
        ``shank_diameter_mm``, ``flap1_per_rev``, ``edge1_per_rev``, ``torsion1_per_rev``
        (at ``rpm_design``)."""
        n = len(props)
        out = {k: np.full(n, np.nan) for k in (
            "g_stress", "g_flap_1p", "root_stress_margin", "shank_diameter_mm",
            "flap1_per_rev", "edge1_per_rev", "torsion1_per_rev")}
        with single_blas_thread():  # small dense eigenproblems: threads only contend
            self._evaluate(props, rpm_design, out)
        return out

    def _evaluate(self, props, rpm_design, out) -> None:
        m = self.spec.margin
        for i, prop in enumerate(props):  # one beam per design (module docstring)
            _, info, rpm_max, st = self.design(prop)
            model = BeamModel(st, self.spec.elements, mesh="adapted")
            ends = (self.rpm_lo, max(rpm_max, self.rpm_lo + 1.0))  # rho increasing: docstring
            f_1 = model.first_frequencies([r * math.pi / 30.0 for r in ends])
            rho_lo, rho_hi = (r / 60.0 / f for r, f in zip(ends, f_1, strict=True))
            out["g_flap_1p"][i] = min(1 + m - rho_lo, rho_hi - (1 - m)) / m
            out["root_stress_margin"][i] = info["root_stress_margin"]
            out["g_stress"][i] = 1.0 / info["root_stress_margin"] - 1.0
            out["shank_diameter_mm"][i] = info["shank_diameter_mm"]
            f, fam = design_point_modes(model, float(rpm_design[i]) * math.pi / 30.0)
            for k, name in enumerate(FAMILIES):
                hit = np.flatnonzero(fam == k)
                if hit.size:
                    out[f"{name}1_per_rev"][i] = f[hit[0]] / (float(rpm_design[i]) / 60.0)


def design_point_modes(model: BeamModel, omega_rad_s: float):
    """(frequencies [Hz], family index into ``FAMILIES`` by strain energy) of the lowest
    ``MODES`` modes, of which the checks report each family's first; or of the lowest
    ``FAST_MODES`` only when these already hold a mode of every family (the first of each is
    then the same): from :meth:`~propsched.structure.beam.BeamModel.lowest_modes`
    (certified Lanczos on the banded matrices), the dense :meth:`~propsched.structure.
    beam.BeamModel.solve` where that is not certified or a family is missing."""
    fast = model.lowest_modes(omega_rad_s, FAST_MODES)
    if fast is not None:
        fam = np.argmax(model.strain_energy_split(fast[1]), axis=1)
        if np.all(np.isin(np.arange(len(FAMILIES)), fam)):
            return fast[0], fam
    f, shapes = model.solve(omega_rad_s, MODES)
    return f, np.argmax(model.strain_energy_split(shapes), axis=1)


def with_structure(req: Requirements, prop):
    """The propeller with the requirements' blade structure: its sized shank and the JSON
    ``structure`` block (material, construction, shank rule, the sizing numbers)."""
    sized, info, _, _ = StructuralChecks(req).design(prop)
    return replace(sized, structure_info={**req.blade.to_json(), "sizing": info})
