"""Structural margin in the design search (the paper's "coupling of structural and aerodynamic
models in the optimisation", Oliveira et al. 2025, section 7): the constraint ``nogo`` that no
rpm no-go band (|EO rpm/60 - f(rpm)| <= margin f(rpm), section 6.2) of the blade lies inside
the requirements' ``keep_clear_rpm`` range, for every engine order and every mode (flap, edge
and torsion: the :mod:`propsched.structure` model).

Per design of a batch: the solid-section blade of the MIL design
(:func:`propsched.structure.stations.stations_from_propeller`; clamped at the hub, or at the
requirements' shank) on ``elements`` beam elements placed where the section properties change
(default 40, :func:`propsched.structure.beam.adapted_nodes`: within ~0.5 % of the converged
Campbell sweep's frequencies on the bundled blade, so band edges agree to ~10 rpm; 25 elements
missed bands ending 15 rpm inside a range), K(Omega) phi = omega^2 M phi solved at
``rpm_samples`` speeds spread over the keep-clear range only, for the whole batch at once
(Cholesky reduction and one batched ``numpy.linalg.eigvalsh``). The sorted eigenfrequencies f_j
are continuous in rpm, so with rho = EO rpm / (60 f_j) monotone between samples, a band of (j,
EO) meets the range exactly when ``min rho <= 1 + margin`` and ``max rho >= 1 - margin`` over
the samples:

    g = max over (j, EO) of min(1 + m - min rho, max rho - (1 - m)) / m

``<= 0``: clear (a band may touch the range's end); ``g = 1`` when a line crosses a frequency
right in the range (larger when the range spans more of it). What is reduced is the sweep: a
handful of rpm values, no mode tracking, no band refinement (about 25 ms per design against
1.8 s for the full sweep, ``scripts/bench_design_margin.py``); only designs that meet every
other constraint are evaluated. :func:`NogoMargin.full_check` reruns the full Campbell sweep
on the final front, and ``summary.json`` (``structure``) reports where the two agree.
"""

from __future__ import annotations

import math

import numpy as np

from propsched.design.requirements import StructuralMargin
from propsched.geometry import AirfoilStation, Propeller
from propsched.structure.beam import BeamModel
from propsched.structure.campbell import nogo_bands
from propsched.structure.nogo import outward
from propsched.structure.resonance import parse_orders
from propsched.structure.stations import stations_from_propeller


def design_propeller_of(r_over_R, chord, twist, D, B, h, station_t, station_airfoils,
                        shank=None):
    """A :class:`Propeller` of one MIL design (the structure model's input)."""
    stations = tuple(AirfoilStation(float(h + (1 - h) * t), airfoil=str(a))
                     for t, a in zip(station_t, station_airfoils, strict=True))
    return Propeller(name="design", diameter_m=float(D), hub_ratio=float(h), blades=int(B),
                     stations=stations, r_over_R=np.asarray(r_over_R),
                     chord_m=np.asarray(chord), twist_rad=np.asarray(twist), shank=shank)


class NogoMargin:
    """The ``nogo`` constraint of a batch (module docstring)."""

    def __init__(self, spec: StructuralMargin):
        self.spec = spec
        lo, hi = spec.keep_clear_rpm
        self.rpm = np.linspace(lo, hi, spec.rpm_samples)

    def matrices(self, props):
        """Stacked (N, n, n) K_elastic, K_tension - K_softening and M of the reduced beams."""
        models = [BeamModel(stations_from_propeller(p, self.spec.material), self.spec.elements,
                            mesh="adapted") for p in props]
        ke = np.stack([m.K_elastic for m in models])
        kw = np.stack([m.K_tension - m.K_softening for m in models])
        mm = np.stack([m.M for m in models])
        return ke, kw, mm

    def frequencies(self, props) -> np.ndarray:
        """(N, n_rpm, n) sorted rotating-frame eigenfrequencies [Hz] at the sample rpm (nan
        where K(Omega) is not positive definite: an edgewise instability)."""
        ke, kw, mm = self.matrices(props)
        L = np.linalg.cholesky(mm)
        Linv = np.linalg.inv(L)
        om2 = (self.rpm * math.pi / 30.0) ** 2
        K = ke[:, None] + om2[None, :, None, None] * kw[:, None]
        A = Linv[:, None] @ K @ np.swapaxes(Linv, -1, -2)[:, None]
        lam = np.linalg.eigvalsh(0.5 * (A + np.swapaxes(A, -1, -2)))
        return np.sqrt(np.where(lam > 0, lam, np.nan)) / (2.0 * math.pi)

    def values(self, props) -> np.ndarray:
        """Constraint values g (N,) of propellers (module docstring); 1 where unstable."""
        m = self.spec.margin
        f = self.frequencies(props)  # (N, k, n)
        out = np.empty(len(props))
        for i, p in enumerate(props):
            eos = np.array(parse_orders(self.spec.orders, p.blades), dtype=float)
            rho = eos[:, None, None] * self.rpm[None, :, None] / 60.0 / f[i][None]  # (E, k, n)
            if not np.all(np.isfinite(rho)):
                out[i] = 1.0
                continue
            # only branches that can meet the highest order within the margin matter
            g = np.minimum(1 + m - rho.min(axis=1), rho.max(axis=1) - (1 - m)) / m
            out[i] = float(g.max())
        return out

    def full_check(self, prop) -> dict:
        """The full Campbell sweep (converged mesh, 0..max(3000, hi) rpm in 100 rpm steps,
        bands refined) of one propeller: the bands meeting the keep-clear range."""
        lo, hi = self.spec.keep_clear_rpm
        bands = nogo_bands(prop, rpm_max=max(3000.0, hi), orders=self.spec.orders,
                           margin=self.spec.margin, operating_range=(lo, hi),
                           material=self.spec.material)
        return {"clear": not bands,
                "bands_in_range": [[*outward(b.rpm_min, b.rpm_max, 1), b.mode,
                                    b.engine_order] for b in bands]}
