"""Frequency sweep over rpm, mode tracking and the Campbell entry points.

Oliveira et al. 2025, section 6.2, Table 3 and Figs. 21-22: blade natural frequencies vs rpm
(0-3000 rpm in steps of 100), engine orders EO = 1, 2, 3, 4, B, 2B, and no-go zones where
|EO rpm/60 - f(rpm)| <= margin f(rpm) with a 2 % margin (crossings and bands: ``resonance``).

* Which modes: every mode whose frequency lies below the highest engine-order line
  (EO_max rpm/60, widened by the margin) somewhere in the sweep, or the lowest ``n_modes``;
  after tracking, every eigenfrequency below that line at every swept rpm is checked to belong
  to a tracked mode (more modes are tracked until it does).
* Labelling: at the first rpm each mode is called flap, edge or torsion after the largest
  share of its elastic strain energy (``BeamModel.strain_energy_split``) and numbered in
  frequency order within its family (flap1, edge1, flap2, torsion1, ...). The names are
  section-frame names: at the large blade angles of a propeller (50-80 deg) "flap1" moves
  mostly in the plane of rotation; ``CampbellResult.out_of_plane`` reports the rotor-frame share.
* Tracking: at each further rpm the tracked modes are matched to the new eigenvectors by the
  mass-weighted modal assurance criterion MAC_ij = (phi_i^T M psi_j)^2 (mass-normalised
  shapes), with an optimal one-to-one assignment, so curves that cross (or veer) keep their
  names. The MAC of each match is reported as the tracking confidence (1 = same shape).

``frequencies.csv``: ``rpm``, then ``<mode>_Hz`` for each tracked mode, then ``<mode>_mac``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline
from scipy.optimize import linear_sum_assignment

from propsched.errors import UserError
from propsched.geometry import load_propeller
from propsched.io import write_csv_atomic
from propsched.structure._blas import single_blas_thread
from propsched.structure.beam import BeamModel, RitzReduction
from propsched.structure.materials import material_from_json
from propsched.structure.resonance import (
    DEFAULT_ORDERS,
    find_nogo_bands,
    parse_orders,
)
from propsched.structure.stations import (
    STEEL,
    BladeStations,
    Material,
    stations_from_propeller,
)

RPM_TO_RAD_S = math.pi / 30.0
FAMILIES = ("flap", "edge", "torsion")
#: MAC above which a shape is the same mode as a tracked one (mass-normalised shapes; the
#: same mode 100 rpm apart gives > 0.95, two different modes near 0)
MAC_SAME_MODE = 0.5


@dataclass
class CampbellResult:
    """Tracked natural frequencies vs rpm.

    rpm (n,); mode_names (k,); freq_hz (n, k); mac (n, k): MAC of each mode with its match at
    the previous rpm (1 at the first rpm); flap_fraction (n, k): flapwise share of the bending
    strain energy (NaN for a mode without bending: pure torsion on a one-element mesh);
    out_of_plane (n, k): share of the kinetic energy in out-of-plane motion;
    info: blade name, blades, hub radius, length, elements, material.
    With a sweep of a model: ``model``, ``sorted_hz`` (n, c) the lowest c eigenfrequencies at
    every rpm in ascending order (continuous branches for the crossing search), ``shapes``
    (n, n_dof, k) the tracked mode shapes, ``energy`` (n, k, 3) flap/edge/torsion shares,
    ``ritz_basis`` (n_dof, n (c + 2)) the shapes of the c + 2 lowest modes at every rpm (the
    basis of the band search's reduced model, :class:`~propsched.structure.beam.RitzReduction`).
    """

    rpm: np.ndarray
    mode_names: list[str]
    freq_hz: np.ndarray
    mac: np.ndarray
    flap_fraction: np.ndarray
    info: dict = field(default_factory=dict)
    out_of_plane: np.ndarray | None = None
    model: BeamModel | None = None
    sorted_hz: np.ndarray | None = None
    shapes: np.ndarray | None = None
    energy: np.ndarray | None = None
    ritz_basis: np.ndarray | None = None
    _reduced: RitzReduction | None = field(default=None, repr=False, compare=False)

    def search_model(self):
        """The model the band and crossing searches solve: the Ritz reduction of ``model`` on
        ``ritz_basis`` (built once), or ``model`` itself without a basis."""
        if self.ritz_basis is None:
            return self.model
        if self._reduced is None:
            self._reduced = RitzReduction(self.model, self.ritz_basis)
        return self._reduced

    def frequency(self, mode: str) -> np.ndarray:
        """Tracked frequency [Hz] of ``mode`` at every rpm of the sweep."""
        return self.freq_hz[:, self._index(mode)]

    def _index(self, mode: str) -> int:
        try:
            return self.mode_names.index(mode)
        except ValueError:
            raise UserError(f"unknown mode {mode!r}; available: "
                            f"{', '.join(self.mode_names)}") from None

    def curve(self, mode: str):
        """Interpolant f(rpm) [Hz] of a tracked curve (cubic spline; linear if < 4 points)."""
        f = self.frequency(mode)
        if self.rpm.size >= 4:
            return CubicSpline(self.rpm, f, bc_type="not-a-knot", extrapolate=False)
        return lambda r: np.interp(r, self.rpm, f)

    def label_at(self, rpm: float, shapes: np.ndarray, j: int) -> str:
        """Name of mode ``j`` of the mass-normalised ``shapes`` (n_dof, >= j + 1; the lowest
        modes at ``rpm`` in ascending order): the tracked mode it matches (MAC >=
        :data:`MAC_SAME_MODE` with a tracked shape at the nearest swept rpm), else a name by
        its own shape -- its family (largest strain-energy share) numbered in frequency order
        among the modes of that family below it (as the tracked names are at the first rpm),
        so a mode the tracked set left out (``--modes N`` below the modes in range) is not
        given the name of another."""
        i = int(np.argmin(np.abs(self.rpm - rpm)))
        mac = (self.shapes[i].T @ self.model.M @ shapes[:, j]) ** 2
        if float(mac.max()) >= MAC_SAME_MODE:
            return self.mode_names[int(np.argmax(mac))]
        fam = np.argmax(self.model.strain_energy_split(shapes[:, :j + 1]), axis=1)
        return f"{FAMILIES[fam[j]]}{int(np.sum(fam == fam[j]))}"

    def to_frame(self) -> pd.DataFrame:
        """Table with ``rpm``, ``<mode>_Hz`` and ``<mode>_mac`` columns."""
        data = {"rpm": self.rpm}
        for j, name in enumerate(self.mode_names):
            data[f"{name}_Hz"] = np.round(self.freq_hz[:, j], 4)
        for j, name in enumerate(self.mode_names):
            data[f"{name}_mac"] = np.round(self.mac[:, j], 4)
        return pd.DataFrame(data)

    def to_csv(self, path) -> Path:
        """Write ``frequencies.csv`` (atomically); return the path."""
        path = Path(path)
        write_csv_atomic(path, self.to_frame())
        return path


def rpm_grid(rpm_max: float = 3000.0, rpm_step: float = 100.0, rpm_min: float = 0.0):
    """rpm values rpm_min, rpm_min + step, ..., ending exactly at rpm_max."""
    if not (isinstance(rpm_max, numbers.Real) and math.isfinite(rpm_max) and rpm_max > 0):
        raise UserError(f"rpm_max must be a positive number, got {rpm_max}",
                        parameters=("rpm_max",), value=rpm_max)
    if not (isinstance(rpm_step, numbers.Real) and math.isfinite(rpm_step) and rpm_step > 0):
        raise UserError(f"rpm_step must be a positive number, got {rpm_step}",
                        parameters=("rpm_step",), value=rpm_step)
    if not (0 <= rpm_min < rpm_max):
        raise UserError(f"rpm range must satisfy 0 <= min < max, got {rpm_min}..{rpm_max}")
    n = math.floor((rpm_max - rpm_min) / rpm_step + 1e-9)
    if n > 20000:
        raise UserError(f"rpm_step {rpm_step} gives {n} sweep points; use a coarser step",
                        parameters=("rpm_step",), value=rpm_step)
    r = rpm_min + rpm_step * np.arange(n + 1)
    if rpm_max - r[-1] > 1e-9 * rpm_max:
        r = np.append(r, rpm_max)
    return r


def frequency_limit_hz(rpm, max_order: float, margin: float) -> np.ndarray:
    """Highest frequency that can make a band at ``rpm``: EO_max rpm/60 / (1 - margin), +1 %."""
    return 1.01 * max_order * np.asarray(rpm, dtype=float) / 60.0 / (1.0 - margin)


def _mode_names(families: np.ndarray) -> list[str]:
    count = dict.fromkeys(FAMILIES, 0)
    names = []
    for fam in families:
        count[FAMILIES[fam]] += 1
        names.append(f"{FAMILIES[fam]}{count[FAMILIES[fam]]}")
    return names


def campbell_sweep(model: BeamModel, rpm, max_order: float | None = None,
                   margin: float = 0.02, n_modes: int | None = None) -> CampbellResult:
    """Natural frequencies vs rpm of every mode that can meet an engine order up to
    ``max_order`` within ``margin`` (or of the lowest ``n_modes``), labelled and tracked
    (module docstring)."""
    rpm = np.asarray(rpm, dtype=float).ravel()
    if rpm.size < 1 or np.any(np.diff(rpm) <= 0) or rpm[0] < 0:
        raise UserError("rpm values of a sweep must be >= 0 and strictly increasing")
    if n_modes is None and max_order is None:
        raise UserError("campbell sweep: give the highest engine order or a number of modes")
    if n_modes is not None and not (isinstance(n_modes, numbers.Integral)
                                    and 1 <= n_modes <= model.n_dof):
        raise UserError(f"modes must be a whole number 1..{model.n_dof} for this mesh, got "
                        f"{n_modes}", parameters=("modes",), value=n_modes)
    with single_blas_thread():
        return _sweep(model, rpm, max_order, margin, n_modes)


def _solve_all(model, rpm, n_cand):
    out = [model.solve(r * RPM_TO_RAD_S, n_cand) for r in rpm]
    return np.stack([o[0] for o in out]), [o[1] for o in out]


def _sweep(model, rpm, max_order, margin, n_modes) -> CampbellResult:
    n_dof = model.n_dof
    if n_modes is not None:
        k, limit = int(n_modes), None
        n_cand = min(n_dof, max(2 * k + 8, 16))
        freqs, vecs = _solve_all(model, rpm, n_cand)
    else:
        limit = frequency_limit_hz(rpm, max_order, margin)
        n_cand = min(n_dof, 16)
        while True:
            freqs, vecs = _solve_all(model, rpm, n_cand)
            below = (freqs < limit[:, None]).sum(axis=1)
            if below.max() + 6 <= n_cand or n_cand == n_dof:
                break
            n_cand = min(n_dof, 2 * n_cand)
        k = int(min(max(below.max() + 2, 1), n_cand))
    while True:
        track = _track(model, freqs, vecs, k)
        if limit is None or k >= n_cand or _covers(track[0], freqs, limit):
            break
        k = min(n_cand, k + 2)  # a mode below the line escaped the tracked set: track more
    sel_idx, mac = track
    freq = np.take_along_axis(freqs, sel_idx, axis=1)
    shapes = np.stack([vecs[i][:, sel_idx[i]] for i in range(rpm.size)])
    energy = np.stack([model.strain_energy_split(s) for s in shapes])
    with np.errstate(invalid="ignore", divide="ignore"):  # NaN: a mode with no bending
        flap_frac = energy[..., 0] / (energy[..., 0] + energy[..., 1])
    oop = np.stack([model.out_of_plane_fraction(s) for s in shapes])
    names = _mode_names(np.argmax(energy[0], axis=1))
    n_sorted = n_cand if limit is None else int(min(n_cand, below.max() + 2))
    n_basis = min(n_cand, n_sorted + 2)
    basis = np.concatenate([v[:, :n_basis] for v in vecs], axis=1)
    st = model.stations
    info = {"blade": st.name, "blades": st.blades, "hub_radius_m": st.hub_radius_m,
            "tip_radius_m": st.tip_radius_m, "n_elements": model.n_elements,
            "torsion": model.torsion, **st.meta}
    return CampbellResult(rpm, names, freq, mac, flap_frac, info, oop, model,
                          freqs[:, :n_sorted], shapes, energy, basis)


def _track(model, freqs, vecs, k):
    """Indices (n, k) of the k modes of the first rpm followed by MAC, and their MAC."""
    n = freqs.shape[0]
    sel_idx = np.empty((n, k), dtype=int)
    mac = np.ones((n, k))
    sel_idx[0] = np.arange(k)
    prev = vecs[0][:, :k]
    for i in range(1, n):
        mac_mat = (prev.T @ model.M @ vecs[i]) ** 2  # (k, n_cand), shapes mass-normalised
        rows, cols = linear_sum_assignment(-mac_mat)
        sel = cols[np.argsort(rows)]
        sel_idx[i] = sel
        mac[i] = mac_mat[np.arange(k), sel]
        prev = vecs[i][:, sel]
    return sel_idx, mac


def _covers(sel_idx, freqs, limit) -> bool:
    """True if at every rpm every eigenfrequency below ``limit`` is a tracked mode."""
    for i in range(freqs.shape[0]):
        need = np.flatnonzero(freqs[i] < limit[i])
        if not np.isin(need, sel_idx[i]).all():
            return False
    return True


# --------------------------------------------------------------------------------------------
# high-level entry points
# --------------------------------------------------------------------------------------------


def blade_stations(prop=None, material: Material | None = None) -> BladeStations:
    """Beam properties of a Propeller object, a propeller JSON path, or None (bundled), of
    ``material``, by default the propeller's own (its JSON ``structure.material``, as every
    designed propeller carries, else the paper's steel)."""
    if isinstance(prop, BladeStations):
        return prop
    if prop is None or isinstance(prop, (str, Path)):
        prop = load_propeller(None if prop is None else str(prop))
    return stations_from_propeller(prop, material or propeller_material(prop))


def propeller_material(prop) -> Material:
    """The material of a propeller's ``structure`` block, else steel (the paper's)."""
    raw = getattr(prop, "structure_info", {}).get("material")
    return STEEL if raw is None else material_from_json(raw, str(prop.name))


#: mesh convergence (issue 20, item 5): a mesh is accepted when no compared frequency moves
#: by more than this fraction between it and a mesh of half its elements
MESH_TOLERANCE = 0.003
#: the coarsest mesh tried (the paper's 25 elements) and the finest
START_ELEMENTS = 25
MAX_ELEMENTS = 400


@dataclass(frozen=True)
class MeshConvergence:
    """How the beam mesh of a sweep was chosen.

    ``elements``: the mesh used; ``compared_with``: the mesh of half as many elements it was
    compared with (None: a mesh given by the caller, not checked); ``max_change``: the largest
    relative change of a compared frequency between the two; ``worst``: which (branch and
    rpm); ``converged``: ``max_change < tolerance``; ``mesh``: "adapted" or "graded"."""

    elements: int
    mesh: str
    compared_with: int | None = None
    max_change: float | None = None
    tolerance: float | None = None
    converged: bool | None = None
    worst: str = ""

    def to_json(self) -> dict:
        out = {"elements": self.elements, "mesh": self.mesh,
               "compared_with_elements": self.compared_with,
               "max_relative_change": None if self.max_change is None
               else round(self.max_change, 6),
               "tolerance": self.tolerance, "converged": self.converged}
        if self.worst:
            out["worst"] = self.worst
        return out

    def headline(self) -> str:
        if self.compared_with is None:
            return f"mesh {self.elements} elements ({self.mesh}; given, convergence not checked)"
        state = "converged" if self.converged else "NOT converged"
        return (f"mesh {self.elements} elements ({self.mesh}) {state}: tracked frequencies "
                f"move {100 * self.max_change:.2f} % from {self.compared_with} elements "
                f"(tolerance {100 * self.tolerance:g} %; largest: {self.worst})")


def converged_model(st: BladeStations, rpm, max_order: float | None, margin: float = 0.02,
                    n_modes: int | None = None, variation: str = "stations",
                    tolerance: float = MESH_TOLERANCE, start: int = START_ELEMENTS,
                    max_elements: int = MAX_ELEMENTS) -> tuple[BeamModel, MeshConvergence]:
    """The beam model of a sweep on a converged mesh.

    Meshes of ``start``, 2 ``start``, 4 ``start``, ... elements (``adapted_nodes``: short
    elements where the section properties change) are compared pairwise by their lowest
    eigenfrequencies (eigenvalues only) at the first, middle and last rpm of the sweep: the
    modes below the highest engine-order line at the last rpm (those a sweep tracks), or the
    lowest ``n_modes``. The first finer mesh of a pair whose frequencies all move by less
    than ``tolerance`` (relative) is used: with the elements' second-order convergence
    (linear torsion elements; the shank blend limits the cubic bending elements to about
    that) its own error is then about a third of the change. Past ``max_elements`` the
    finest mesh is used and reported as not converged.
    """
    if not (0 < tolerance < 0.5):
        raise UserError(f"mesh tolerance must be between 0 and 0.5, got {tolerance}")
    rpm = np.asarray(rpm, dtype=float)
    check = np.unique(rpm[[0, rpm.size // 2, -1]])
    omegas = check * RPM_TO_RAD_S

    def freqs(model, k):
        return np.stack([model.frequencies(w, k) for w in omegas])

    with single_blas_thread():
        coarse = BeamModel(st, start, variation, mesh="adapted")
        n = start
        while True:
            fine = BeamModel(st, 2 * n, variation, mesh="adapted")
            if n_modes is not None:
                k = int(n_modes)
            else:
                top = fine.frequencies(omegas[-1], min(fine.n_dof, 40))
                k = int(np.sum(top < frequency_limit_hz(check[-1], max_order, margin)))
            k = max(1, min(k, coarse.n_dof))
            f_c, f_f = freqs(coarse, k), freqs(fine, k)
            change = np.abs(f_c / f_f - 1.0)
            worst = np.unravel_index(int(np.argmax(change)), change.shape)
            max_change = float(change[worst])
            converged = max_change < tolerance
            if converged or 4 * n > max_elements:
                where = (f"branch {worst[1] + 1} ({f_f[worst]:.2f} Hz) at "
                         f"{check[worst[0]]:.0f} rpm")
                return fine, MeshConvergence(2 * n, "adapted", n, max_change, tolerance,
                                             converged, where)
            coarse, n = fine, 2 * n


def _model(st, rpm, max_order, margin, n_modes, n_elements, variation, grading, tolerance):
    """The sweep's beam: converged (``n_elements`` None) or as given."""
    if n_elements is None and grading is None:
        return converged_model(st, rpm, max_order, margin, n_modes, variation, tolerance)
    n = START_ELEMENTS if n_elements is None else int(n_elements)
    g = 1.0 if grading is None else float(grading)
    return BeamModel(st, n, variation, g), MeshConvergence(n, "graded")


def sweep_blade(st: BladeStations, rpm, max_order: float, margin: float = 0.02,
                n_modes: int | None = None, n_elements: int | None = None,
                variation: str = "stations", grading: float | None = None,
                tolerance: float = MESH_TOLERANCE) -> CampbellResult:
    """:func:`campbell_sweep` of a blade on a converged mesh (``n_elements`` and ``grading``
    None: :func:`converged_model`) or on the given one; ``info["mesh"]`` says which."""
    model, conv = _model(st, rpm, max_order, margin, n_modes, n_elements, variation,
                         grading, tolerance)
    result = campbell_sweep(model, rpm, max_order, margin, n_modes)
    result.info["mesh"] = conv.to_json()
    result.info["mesh_headline"] = conv.headline()
    return result


def campbell(prop=None, rpm_max: float = 3000.0, rpm_step: float = 100.0,
             n_elements: int | None = None, material: Material | None = None,
             orders: str = DEFAULT_ORDERS, margin: float = 0.02, n_modes: int | None = None,
             variation: str = "stations", grading: float | None = None) -> CampbellResult:
    """Campbell sweep of a propeller (object, JSON path, None = bundled) or BladeStations:
    every mode that can meet one of ``orders`` within ``margin`` (or the lowest ``n_modes``),
    on a converged mesh unless ``n_elements`` / ``grading`` are given (:func:`sweep_blade`).
    """
    st = blade_stations(prop, material)
    eos = parse_orders(orders, st.blades) if isinstance(orders, str) else list(orders)
    return sweep_blade(st, rpm_grid(rpm_max, rpm_step), max(eos), margin, n_modes,
                       n_elements, variation, grading)


def nogo_bands(prop=None, rpm_max: float = 3000.0, orders: str = DEFAULT_ORDERS,
               margin: float = 0.02, operating_range=None, rpm_step: float = 100.0,
               n_elements: int | None = None, material: Material | None = None,
               variation: str = "stations", grading: float | None = None):
    """No-go rpm bands of a propeller, for the mission scheduler's ``--nogo auto``.

    ``prop``: a ``propsched.geometry.Propeller`` (its shank included), a propeller JSON path,
    None (bundled paper propeller) or BladeStations. ``orders`` as a string ("1,2,3,4,B,2B")
    or a list of integers. Every mode below the highest engine order is searched, on a
    converged mesh unless ``n_elements`` / ``grading`` are given (:func:`sweep_blade`).
    """
    st = blade_stations(prop, material)
    eos = parse_orders(orders, st.blades) if isinstance(orders, str) else \
        sorted({int(o) for o in orders})
    result = sweep_blade(st, rpm_grid(rpm_max, rpm_step), max(eos), margin,
                         n_elements=n_elements, variation=variation, grading=grading)
    return find_nogo_bands(result, eos, margin, operating_range)
