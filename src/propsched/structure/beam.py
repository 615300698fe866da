"""Rotating, pretwisted, tapered Euler-Bernoulli beam finite element for propeller blades,
with optional torsion, rotary inertia, mass-axis offset, tip mass and precone.

Model (Oliveira et al. 2025, section 4, after Rao & Gupta's rotating twisted tapered element
without shear; the torsion, offset and centrifugal terms follow the linearised rotating-beam
energies of Hodges & Dowell, NASA TN D-7818, 1974, without Coriolis and axial stretching):

* Rotor frame: x in the plane of rotation (direction of rotation), y along the rotation axis
  (thrust direction), z radial. The blade is a cantilever clamped at the clamp radius R_h and
  free at the tip; s = arc length from the clamp, the blade axis coned by the precone angle
  b_p towards +y, so a point of the axis lies at R_h + s cos b_p from the rotation axis.
* Degrees of freedom per node: (v, v', w, w') -- v edgewise/in-plane, w flapwise/out-of-plane,
  cubic Hermite (paper Fig. 4) -- plus the twist phi (linear) when the blade has GJ.
* Sections: principal bending stiffnesses EI_flap (minor) / EI_edge at angle beta from the
  plane of rotation, rotated to EI_x, EI_y, EI_xy at every Gauss point (pretwist coupling);
  GJ; mass m; mass moments about the centre of mass i_flap = int rho zeta^2, i_edge =
  int rho eta^2 at the inertial angle beta_i, and the centre of mass e ahead of the elastic
  axis along the chord (x_c, y_c) = e (cos beta, sin beta). About the elastic axis
  J_xx = int rho x^2 dA, J_yy = int rho y^2 dA, J_xy = int rho x y dA (parallel-axis terms
  included).
* A section point (x, y) moves by (v - y phi, w + x phi, -x v' - y w'). Energies per length:

      U   = 1/2 [EI_y v''^2 + 2 EI_xy v'' w'' + EI_x w''^2 + GJ phi'^2]
      T_k = 1/2 [m (vd^2 + wd^2) + (J_xx + J_yy) phid^2 - 2 m y_c vd phid + 2 m x_c wd phid
                 + J_xx vd'^2 + 2 J_xy vd' wd' + J_yy wd'^2]                  (rotary inertia)
      U_T = 1/2 T(s) [v'^2 + w'^2 + k^2 phi'^2] + Omega^2 r m (x_c w' - y_c v') phi
      U_S = -1/2 Omega^2 [m v^2 + m sin^2 b_p w^2 + (J_yy - J_xx) phi^2 - 2 m y_c v phi
                          + J_xx v'^2 + 2 J_xy v' w' + J_yy w'^2]

  U_T: centrifugal tension T(s) = Omega^2 cos b_p [int_s^L m (R_h + sigma cos b_p) d sigma
  + M_tip (R_h + L cos b_p)], with the tension-torsion ("trapeze") term k^2 = (J_xx + J_yy)/m
  and the tension acting on the offset centre of mass; U_S: centrifugal softening of in-plane
  (and, with precone, coned out-of-plane) motion, the propeller-moment ("tennis racket")
  torsion term (J_xx - J_yy) Omega^2 phi^2 / 2 and the rotary terms. The tip mass is a lumped
  section with its own inertia at the tip node.
* Switches: ``rotary_inertia`` (the J v'^2 terms in T_k and U_S), ``tension_torsion``
  (k^2 T phi'^2): both on by default, off to compare with codes that omit them.
* Section constants: ``variation="stations"`` (default) samples the piecewise-linear station
  data at the Gauss points; ``"linear"`` makes them linear between the element end values
  (paper Eqs. 16-20). 5-point Gauss-Legendre quadrature, all elements at once with numpy.
* K(Omega) = K_e + Omega^2 (K_T - K_S), so a sweep only re-solves K phi = omega^2 M phi.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.linalg.lapack
import scipy.sparse
import scipy.sparse.linalg

from propsched.errors import UserError
from propsched.structure.sections import rotate_second_moments
from propsched.structure.stations import BladeStations

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(5)
_GAUSS_X = 0.5 * (_GAUSS_X + 1.0)  # on [0, 1]
_GAUSS_W = 0.5 * _GAUSS_W
_G3_X, _G3_W = np.polynomial.legendre.leggauss(3)


def _hermite(xi: np.ndarray):
    """Cubic Hermite functions on [0, 1] and their 1st/2nd xi-derivatives, each (n, 4).

    Slope functions are per unit element length; multiply columns 1 and 3 by l.
    """
    x2, x3 = xi * xi, xi**3
    n0 = np.stack([1 - 3 * x2 + 2 * x3, xi - 2 * x2 + x3, 3 * x2 - 2 * x3, -x2 + x3], -1)
    n1 = np.stack([-6 * xi + 6 * x2, 1 - 4 * xi + 3 * x2, 6 * xi - 6 * x2, -2 * xi + 3 * x2], -1)
    n2 = np.stack([-6 + 12 * xi, -4 + 6 * xi, 6 - 12 * xi, -2 + 6 * xi], -1)
    return n0, n1, n2


#: the Hermite functions (n0, n1, n2) and the linear ones (1 - xi, xi) at the Gauss points
_HERMITE_GAUSS = _hermite(_GAUSS_X)
_LINEAR_GAUSS = np.stack([1 - _GAUSS_X, _GAUSS_X], -1)


def outboard_integral(knots: np.ndarray, m_knots: np.ndarray, r, power: int) -> np.ndarray:
    """int_r^R m(rho) rho^power d rho for m linear between ``knots`` (R = knots[-1]).

    Exact (3-point Gauss per segment, the integrand has degree <= 2). Paper/Rao & Gupta
    centrifugal force T(z) = Omega^2 int_z^R rho A r dr uses power 1 (r from the axis).
    """
    return _outboard_integrals(knots, m_knots, r, (power,))[0]


def _outboard_integrals(knots: np.ndarray, m_knots: np.ndarray, r, powers) -> list:
    """:func:`outboard_integral` for each of ``powers``, the segments, Gauss points and
    m samples computed once for all of them: the whole segments and the parts from each r to
    the end of its segment in one pass (each a row of its own, the same numbers as two)."""
    r = np.asarray(r, dtype=float)
    a, l_k = knots[:-1], np.diff(knots)
    k = np.clip(np.searchsorted(knots, r, side="right") - 1, 0, a.size - 1)
    rc = np.clip(r, knots[0], knots[-1]).ravel()
    lo = np.concatenate([a, rc])  # segment k, then the part of r's segment from r
    hi = np.concatenate([knots[1:], (a[k] + l_k[k]).ravel()])
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    x = mid[:, None] + half[:, None] * _G3_X
    m = np.interp(x, knots, m_knots)
    out = []
    for p in powers:  # int_lo^hi m rho^p on each row
        both = half * np.sum(_G3_W * m * x**p, axis=-1)
        full, part = both[:a.size], both[a.size:].reshape(r.shape)
        outboard = np.concatenate([np.cumsum(full[::-1])[::-1], [0.0]])  # knot k to the tip
        out.append(part + outboard[k + 1])
    return out


def _negative_eigenvalues(a: np.ndarray) -> int | None:
    """The number of negative eigenvalues of the symmetric matrix ``a`` from its
    Bunch-Kaufman factorisation P A P^T = L D L^T (LAPACK dsytrf): by Sylvester's law of
    inertia D has the inertia of A, and D is block diagonal with 1x1 blocks and 2x2 blocks
    [[a, b], [b, c]] (which have one negative eigenvalue when a c - b^2 < 0, two when
    a c - b^2 > 0 and a + c < 0). None where D is singular (a zero eigenvalue)."""
    lu, ipiv, info = scipy.linalg.lapack.dsytrf(a, lower=1)
    if info:  # info > 0: D(info, info) is exactly zero
        return None
    d = np.diag(lu)
    two = np.flatnonzero(ipiv < 0)  # rows of the 2x2 blocks, in pairs (k, k + 1)
    one = np.ones(d.size, dtype=bool)
    one[two] = False
    first = two[0::2]
    a11, a22, a21 = d[first], d[first + 1], lu[first + 1, first]
    det = a11 * a22 - a21 * a21
    if np.any(d[one] == 0) or np.any(det == 0):
        return None
    return int(np.sum(d[one] < 0) + np.sum(det < 0) + 2 * np.sum((det > 0) & (a11 + a22 < 0)))


def graded_nodes(r0: float, r1: float, n_elements: int, grading: float = 1.0) -> np.ndarray:
    """Node radii of ``n_elements`` elements in geometric progression from r0 to r1.

    ``grading`` = length of the last (tip) element / length of the first (root) element:
    1 gives equal elements, > 1 refines the root (where the section properties of a blade
    change fastest), < 1 the tip.
    """
    if not (math.isfinite(grading) and grading > 0):
        raise UserError(f"element grading must be a positive ratio, got {grading}")
    n = int(n_elements)
    if n == 1 or abs(grading - 1.0) < 1e-12:
        return np.linspace(r0, r1, n + 1)
    q = grading ** (1.0 / (n - 1))
    lengths = q ** np.arange(n)
    return r0 + (r1 - r0) * np.concatenate([[0.0], np.cumsum(lengths) / lengths.sum()])


#: models with at least this many dofs solve for a few modes by sparse shift-invert Lanczos
SPARSE_MIN_DOF = 300

#: :meth:`BeamModel.first_frequencies`: block size, relative change of the lowest Ritz value
#: that ends the iteration, iteration cap, relative margin of the inertia certificate
FIRST_MODE_BLOCK = 4
FIRST_MODE_RTOL = 1e-13
FIRST_MODE_MAXITER = 50
FIRST_MODE_CERTIFY = 1e-6

#: :meth:`BeamModel.lowest_modes`: basis size (per wanted mode) from which the residuals are
#: checked, relative residual that ends the iteration, step cap, relative margin of the
#: Sturm certificate
LOWEST_MODES_CHECK = 4
LOWEST_MODES_RTOL = 1e-6
LOWEST_MODES_MAXSTEPS = 12
LOWEST_MODES_CERTIFY = 1e-3

#: weight of the property-change density against the uniform one in :func:`adapted_nodes`
ADAPT_WEIGHT = 2.0


def adapted_nodes(stations: BladeStations, n_elements: int,
                  weight: float = ADAPT_WEIGHT) -> np.ndarray:
    """Node radii of ``n_elements`` elements placed where the section properties change.

    Equidistribution of a mesh density (de Boor's principle, e.g. Carey & Dinh, "Grading
    functions and mesh redistribution", SIAM J. Numer. Anal. 22, 1985): the nodes sit at
    equal steps of the integral of

        rho(r) = 1/L + weight * d(r) / int d dr,   d = sum_P |d ln P / dr|

    over P = EI_flap, EI_edge, m (and GJ with torsion). One third of the elements (weight 2)
    are spread evenly, two thirds follow the relative rate of change of the stiffness and
    mass: a shank blend where GJ and EI fall by two orders of magnitude in a few centimetres
    (where the curvature of every mode, ~M/EI, and the twist rate, ~T/GJ, change fastest)
    gets short elements, a smooth taper near-uniform ones. A blade of constant properties
    gets equal elements.
    """
    st = stations
    r0, r1, n = st.hub_radius_m, st.tip_radius_m, int(n_elements)
    r = np.union1d(st.r_m[(st.r_m > r0) & (st.r_m < r1)], [r0, r1])
    prof = st.interpolate(r)
    keys = ("EI_flap", "EI_edge", "m") + (("GJ",) if st.has_torsion else ())
    d = sum(np.abs(np.diff(np.log(prof[k]))) for k in keys) / np.diff(r)  # per interval
    total = float(np.sum(d * np.diff(r)))
    if n == 1 or total <= 1e-9:
        return np.linspace(r0, r1, n + 1)
    dens = 1.0 / (r1 - r0) + weight * d / total
    cum = np.concatenate([[0.0], np.cumsum(dens * np.diff(r))])
    nodes = np.interp(np.linspace(0.0, cum[-1], n + 1), cum, r)
    nodes[0], nodes[-1] = r0, r1
    return nodes


#: what to do about a non-positive eigenvalue (the rotating blade's stiffness lost to the
#: centrifugal softening of its edgewise bending: too weak a root, or a property in another
#: unit)
UNSTABLE_FIX = ("check the blade's root and section properties (a shank, EI and mass in their "
                "units) or sweep to a lower rpm_max")


class BeamModel:
    """Assembled rotating-blade FE model; ``solve(omega)`` gives natural frequencies and modes.

    ``n_elements`` elements from the clamp to the tip (25 by default, as the paper):
    ``mesh="graded"`` equal or in geometric progression (``grading``, see ``graded_nodes``),
    ``mesh="adapted"`` placed where the section properties change (``adapted_nodes``).
    Free dofs exclude the clamped root node: ``dofs_per_node`` (4, or 5 with torsion) per
    node, ordered (v, v', w, w'[, phi]).
    """

    def __init__(self, stations: BladeStations, n_elements: int = 25,
                 variation: str = "stations", grading: float = 1.0,
                 rotary_inertia: bool = True, tension_torsion: bool = True,
                 mesh: str = "graded"):
        if mesh not in ("graded", "adapted"):
            raise UserError(f"beam mesh must be 'graded' or 'adapted', got {mesh!r}")
        if int(n_elements) < 1:
            raise UserError(f"number of beam elements must be >= 1, got {n_elements}")
        if variation not in ("linear", "stations"):
            raise UserError(f"property variation must be 'linear' or 'stations', got "
                            f"{variation!r}")
        self.stations = st = stations
        self.variation = variation
        self.n_elements = ne = int(n_elements)
        self.torsion = st.has_torsion
        self.rotary_inertia = bool(rotary_inertia) and st.has_rotary_inertia
        nd = self.dofs_per_node = 5 if self.torsion else 4
        self.mesh = mesh
        self.nodes_r = adapted_nodes(st, ne) if mesh == "adapted" else \
            graded_nodes(st.hub_radius_m, st.tip_radius_m, ne, grading)
        l_e = self.element_length = np.diff(self.nodes_r)
        wts = _GAUSS_W[None, :] * l_e[:, None]  # (ne, ng) physical weights
        r_g = self.nodes_r[:-1, None] + l_e[:, None] * _GAUSS_X[None, :]

        if variation == "linear":
            knots = self.nodes_r
        else:
            rs = st.r_m
            knots = np.union1d(self.nodes_r, rs[(rs > self.nodes_r[0]) & (rs < self.nodes_r[-1])])
        at_knots = st.interpolate(knots)
        g = {k: np.interp(r_g, knots, v) for k, v in at_knots.items()}
        eix, eiy, eixy = rotate_second_moments(g["EI_flap"], g["EI_edge"], g["beta"])
        m = g["m"]
        jyy, jxx, jxy = rotate_second_moments(g["i_flap"], g["i_edge"], g["i_beta"])
        xc, yc = g["cg"] * np.cos(g["beta"]), g["cg"] * np.sin(g["beta"])
        jxx, jyy, jxy = jxx + m * xc**2, jyy + m * yc**2, jxy + m * xc * yc
        self._gauss = (wts, g["EI_flap"], g["EI_edge"], g["beta"], g["GJ"])

        cp, sp = math.cos(st.precone_rad), math.sin(st.precone_rad)
        hub = st.hub_radius_m
        tip = st.tip
        tip_mass = 0.0 if tip is None else tip.mass_kg
        # T/Omega^2 = cos b_p [(1 - cos b_p) R_h int m + cos b_p int m r] + tip mass term,
        # at the Gauss points and (last) at the clamp R_h
        int_m, int_mr = _outboard_integrals(knots, at_knots["m"], np.append(r_g, hub), (0, 1))
        t_all = cp * ((1 - cp) * hub * int_m + cp * int_mr) \
            + cp * tip_mass * (hub + (st.tip_radius_m - hub) * cp)
        t_g = t_all[:-1].reshape(r_g.shape)
        self.tension_per_omega2_root = float(t_all[-1])  # T(R_h)/Omega^2 [kg m]

        n0, n1, n2 = _HERMITE_GAUSS
        scale = np.stack([np.ones(ne), l_e, np.ones(ne), l_e], -1)[:, None, :]
        h0 = n0[None] * scale
        h1 = n1[None] * scale / l_e[:, None, None]
        h2 = n2[None] * scale / l_e[:, None, None] ** 2
        self._h2 = h2
        p0 = np.broadcast_to(_LINEAR_GAUSS[None], (ne, 5, 2))
        p1 = np.broadcast_to(np.array([-1.0, 1.0])[None, None, :] / l_e[:, None, None],
                             (ne, 5, 2))
        self._p1 = p1

        def ein(c, a, b):  # sum_g c[e,g] a[e,g,i] b[e,g,j] -> (ne, i, j)
            return np.einsum("eg,egi,egj->eij", c, a, b)

        rot = 1.0 if self.rotary_inertia else 0.0
        # blocks shared by K_T (vv, ww), K_S and M: each integral computed once
        mass = ein(wts * m, h0, h0)
        rot_v, rot_w, rot_vw = (rot * ein(wts * j, h1, h1) for j in (jxx, jyy, jxy))
        tension = ein(wts * t_g, h1, h1)
        blocks_e = {("v", "v"): ein(wts * eiy, h2, h2), ("w", "w"): ein(wts * eix, h2, h2),
                    ("v", "w"): ein(wts * eixy, h2, h2)}
        blocks_t = {("v", "v"): tension, ("w", "w"): tension}
        blocks_s = {("v", "v"): mass + rot_v, ("w", "w"): sp**2 * mass + rot_w,
                    ("v", "w"): rot_vw}
        blocks_m = {("v", "v"): blocks_s["v", "v"], ("w", "w"): mass + rot_w,
                    ("v", "w"): rot_vw}
        if self.torsion:
            k2 = (jxx + jyy) / m if tension_torsion else 0.0 * m
            blocks_e["p", "p"] = ein(wts * g["GJ"], p1, p1)
            blocks_t["p", "p"] = ein(wts * t_g * k2, p1, p1)
            blocks_t["v", "p"] = ein(wts * (-r_g * m * yc), h1, p0)
            blocks_t["w", "p"] = ein(wts * (r_g * m * xc), h1, p0)
            blocks_s["p", "p"] = ein(wts * (jyy - jxx), p0, p0)
            blocks_s["v", "p"] = ein(wts * (-m * yc), h0, p0)
            blocks_m["p", "p"] = ein(wts * (jxx + jyy), p0, p0)
            blocks_m["v", "p"] = blocks_s["v", "p"]
            blocks_m["w", "p"] = ein(wts * (m * xc), h0, p0)

        dofs = {"v": np.array([0, 1, nd, nd + 1]), "w": np.array([2, 3, nd + 2, nd + 3]),
                "p": np.array([4, nd + 4])}
        self._dofs = dofs
        nel = 2 * nd
        idx = nd * np.arange(ne)[:, None] + np.arange(nel)[None, :]
        self._elem_idx = idx
        local = {"v": slice(0, 2), "w": slice(2, 4), "p": slice(4, 5)}  # dofs within a node
        free = np.arange(ne)  # nodes 1..ne, the root node clamped

        def assemble(blocks, point=None):
            """Global matrix of the element blocks (element e joins nodes e and e + 1), clamped
            root rows/columns left out. A node's diagonal block is the sum of its two
            elements' blocks in element order, as a scatter-add in element order sums them;
            the other blocks are one element's."""
            ke = np.zeros((ne, 2, nd, 2, nd))  # (element, end, dof, end, dof)
            for (a, b), blk in blocks.items():
                blk = blk.reshape(ne, 2, blk.shape[1] // 2, 2, blk.shape[2] // 2)
                ke[:, :, local[a], :, local[b]] += blk
                if a != b:
                    ke[:, :, local[b], :, local[a]] += np.transpose(blk, (0, 3, 4, 1, 2))
            diag = ke[:, 1, :, 1, :].copy()
            diag[:-1] += ke[1:, 0, :, 0, :]
            if point is not None:
                diag[-1] += point
            upper, lower = ke[1:, 0, :, 1, :], ke[1:, 1, :, 0, :]  # (node k, k + 1), (k + 1, k)
            gmat = np.zeros((ne, nd, ne, nd))  # (G + G^T) / 2, block by block
            gmat[free, :, free, :] = 0.5 * (diag + np.transpose(diag, (0, 2, 1)))
            gmat[free[:-1], :, free[1:], :] = 0.5 * (upper + np.transpose(lower, (0, 2, 1)))
            gmat[free[1:], :, free[:-1], :] = 0.5 * (lower + np.transpose(upper, (0, 2, 1)))
            return gmat.reshape(ne * nd, ne * nd)

        tip_m, tip_s, tip_t = self._tip_matrices(sp, rot)
        self.K_elastic = assemble(blocks_e)
        self.K_tension = assemble(blocks_t, tip_t)  # per unit Omega^2
        self.K_softening = assemble(blocks_s, tip_s)  # per unit Omega^2, subtracted
        self.M = assemble(blocks_m, tip_m)
        self.n_dof = self.M.shape[0]
        self.K_omega2 = self.K_tension - self.K_softening  # K(Omega) = K_e + Omega^2 K_omega2
        self._sparse = None  # (K_elastic, K_omega2, M) for _eigsh
        self._band = None  # their upper band storage, for first_frequencies

    def _tip_matrices(self, sp: float, rot: float):
        """Tip-node (nd x nd) mass, softening and tension-offset matrices of the tip mass."""
        st, nd = self.stations, self.dofs_per_node
        zero = np.zeros((nd, nd))
        t = st.tip
        if t is None or not any((t.mass_kg, t.inertia_flap_kgm2, t.inertia_edge_kgm2,
                                 t.inertia_torsion_kgm2)):
            return None, None, None
        beta = float(st.interpolate([st.tip_radius_m])["beta"][0])
        xc, yc = t.offset_m * math.cos(beta), t.offset_m * math.sin(beta)
        jyy, jxx, jxy = rotate_second_moments(t.inertia_flap_kgm2, t.inertia_edge_kgm2, beta)
        jxx, jyy, jxy = jxx + t.mass_kg * xc**2, jyy + t.mass_kg * yc**2, \
            jxy + t.mass_kg * xc * yc
        mm, ms, mt = zero.copy(), zero.copy(), zero.copy()
        for mat, wfac in ((mm, 1.0), (ms, sp**2)):
            mat[0, 0] += t.mass_kg
            mat[2, 2] += wfac * t.mass_kg
        mm[1, 1] += jxx
        mm[3, 3] += jyy
        mm[1, 3] += jxy
        ms[1, 1] += rot * jxx
        ms[3, 3] += rot * jyy
        ms[1, 3] += rot * jxy
        if self.torsion:
            mm[4, 4] += t.inertia_torsion_kgm2 + t.mass_kg * t.offset_m**2
            mm[0, 4] += -t.mass_kg * yc
            mm[2, 4] += t.mass_kg * xc
            ms[4, 4] += jyy - jxx
            ms[0, 4] += -t.mass_kg * yc
            r_tip = st.tip_radius_m
            mt[1, 4] += -r_tip * t.mass_kg * yc
            mt[3, 4] += r_tip * t.mass_kg * xc
        for mat in (mm, ms, mt):  # symmetric: mirror the upper triangle
            mat += np.triu(mat, 1).T
        return mm, ms, mt

    def stiffness(self, omega_rad_s: float) -> np.ndarray:
        """K(Omega) = K_e + Omega^2 (K_T - K_S)."""
        om2 = float(omega_rad_s) ** 2
        return self.K_elastic + om2 * self.K_omega2

    def solve(self, omega_rad_s: float, n_modes: int | None = None):
        """Natural frequencies [Hz] (ascending) and mass-normalised mode shapes (n_dof, k).

        Solves K(Omega) phi = omega^2 M phi with ``scipy.linalg.eigh``; frequencies are in the
        rotating frame, which is what the Campbell diagram compares with engine orders.
        """
        lam, vec = self._eigh(omega_rad_s, n_modes, shapes=True)
        vec = vec / np.sqrt(np.sum(vec * (self.M @ vec), axis=0))
        return np.sqrt(lam) / (2 * math.pi), vec

    def frequencies(self, omega_rad_s: float, n_modes: int | None = None) -> np.ndarray:
        """The natural frequencies [Hz] of :meth:`solve` (the same eigenvalues, bit for bit),
        without the mode shapes: ~35 % cheaper, for root searches in rpm. (For all n_dof
        modes LAPACK's eigenvalue-only path differs in the last digits: computed with them.)"""
        if n_modes is None or int(n_modes) >= self.n_dof:
            return self.solve(omega_rad_s, n_modes)[0]
        return np.sqrt(self._eigh(omega_rad_s, n_modes, shapes=False)) / (2 * math.pi)

    def first_frequencies(self, omegas_rad_s) -> np.ndarray:
        """The lowest natural frequency [Hz] at each rotor speed of ``omegas_rad_s``: the
        first of :meth:`frequencies` to the precision the double-precision problem defines
        (below), for checks that need the first mode only (the design stage's 1/rev check,
        :mod:`propsched.design.structural`).

        Block inverse (subspace) iteration with Rayleigh-Ritz (Bathe, "Finite Element
        Procedures", 1996, section 11.6) on the banded matrices: X <- K(Omega)^-1 M X with
        the band Cholesky factor of K(Omega) (LAPACK dpbtrf/dpbtrs, half-bandwidth
        2 dofs_per_node - 1), then the Ritz problem on span(X), ``FIRST_MODE_BLOCK``
        vectors, the converged block of one speed starting the next; until the lowest Ritz
        value theta changes by <= ``FIRST_MODE_RTOL`` of itself. theta >= lambda_1 (a Ritz
        value is an upper bound), and a band Cholesky factor of
        K(Omega) - (1 - FIRST_MODE_CERTIFY) theta M exists only when every eigenvalue lies
        above (1 - FIRST_MODE_CERTIFY) theta (Sylvester's law of inertia): so theta is
        certified to be the lowest mode's eigenvalue (within 1e-6 of it), never a higher
        mode's. Where K(Omega) is not positive definite, the iteration does not converge or
        the certificate fails, the dense :meth:`frequencies` decides (and raises for a
        non-positive eigenvalue).

        Precision: a sized blade's K has a condition number ~1e11, so its matrices define
        lambda_1 to ~1e-7 relatively only: on the 1532 range-end solves of 766 sized blades
        the dense solution moves by up to 3.4e-7 when the dofs are numbered in reverse (the
        same eigenproblem), and this one differs from the dense one by up to 1.9e-7 (median
        2.9e-9; ``docs/theory/structure.md``).
        """
        omegas = np.atleast_1d(np.asarray(omegas_rad_s, dtype=float))
        ke, kw, mb = self._banded()
        nd, n, p = self.dofs_per_node, self.n_dof, min(FIRST_MODE_BLOCK, self.n_dof)
        x = np.zeros((n, p))  # start: a ramp along the span in each of the first p dofs
        for c in range(p):
            x[c % nd::nd, c] = 1.0 + np.arange(x[c % nd::nd].shape[0]) * (c // nd + 1)
        out = np.empty(omegas.size)
        for i, om in enumerate(omegas):
            lam, x = self._first_eigenvalue(ke + om**2 * kw, mb, x)
            out[i] = math.sqrt(lam) / (2 * math.pi) if lam is not None else \
                self.frequencies(om, 1)[0]
        return out

    def _first_eigenvalue(self, k_band, m_band, x):
        """(lambda_1, the converged block) of :meth:`first_frequencies` at one speed, or
        (None, x) where the dense solution must decide."""
        dpbtrf, dpbtrs = scipy.linalg.lapack.dpbtrf, scipy.linalg.lapack.dpbtrs
        chol, info = dpbtrf(k_band)
        if info:
            return None, x
        m, prev = self.M, math.inf
        mx = m @ x
        try:
            for _ in range(FIRST_MODE_MAXITER):
                y, _ = dpbtrs(chol, mx)
                my = m @ y
                a, b = y.T @ mx, y.T @ my  # Ritz matrices: y^T K y = y^T M x, y^T M y
                li = np.linalg.inv(np.linalg.cholesky(0.5 * (b + b.T)))
                theta, q = np.linalg.eigh(li @ (0.5 * (a + a.T)) @ li.T)
                t = li.T @ q
                x, mx = y @ t, my @ t  # M-orthonormal Ritz vectors (ascending), M x
                if abs(theta[0] - prev) <= FIRST_MODE_RTOL * theta[0]:
                    break
                prev = theta[0]
            else:
                return None, x
        except np.linalg.LinAlgError:
            return None, x
        lam = float(theta[0])
        if not lam > 0 or dpbtrf(k_band - (1.0 - FIRST_MODE_CERTIFY) * lam * m_band)[1]:
            return None, x
        return lam, x

    def lowest_modes(self, omega_rad_s: float, n_modes: int):
        """The lowest ``n_modes`` natural frequencies [Hz] (ascending) and mass-normalised
        mode shapes of :meth:`solve`, to the precision the double-precision problem defines
        them (below), or None where they are not certified (the caller solves densely).

        Block shift-invert Lanczos (Krylov subspace) with Rayleigh-Ritz and full
        re-orthogonalisation (Bathe, "Finite Element Procedures", 1996, section 11.5;
        Grimes, Lewis & Simon, SIAM J. Matrix Anal. Appl. 15, 1994) on S = K(Omega)^-1 M,
        self-adjoint in the M inner product: the blocks Q_0, Q_1, ... are M-orthonormal,
        Q_0 from one ramp along the span per kind of dof (so that no family of modes is
        missing from the start), Q_j from S Q_(j-1) with the band Cholesky factor of
        K(Omega) (dpbtrf/dpbtrs); the Ritz values mu of Q^T M S Q approximate the largest
        eigenvalues 1/lambda of S, and 1/mu >= lambda_i (Cauchy interlacing: upper bounds).
        K S Q = M Q, so the projection needs M products only (the inverse form of
        :meth:`_eigh`, precise where K is badly conditioned). It stops when every wanted
        Ritz vector's relative residual ||S q - mu q||_M / mu is <= ``LOWEST_MODES_RTOL``,
        checked from ``LOWEST_MODES_CHECK`` basis vectors per wanted mode on; the shapes are
        S q (one more inverse iteration).

        Certificate (Sturm sequence check, Bathe section 11.4.3 / 11.6.4): K - sigma M with
        sigma = (1 + ``LOWEST_MODES_CERTIFY``) lambda_k (the k-th Ritz value) has exactly as
        many negative eigenvalues as the pencil has eigenvalues below sigma (Sylvester's law
        of inertia; counted from the Bunch-Kaufman factorisation, LAPACK dsytrf). Exactly k
        means that no mode below the k-th is missing from the basis, so the Ritz pairs are
        the lowest k modes. None where K(Omega) is not positive definite, the basis breaks
        down or does not converge in ``LOWEST_MODES_MAXSTEPS`` steps, or the count is not k
        (a missing mode, or the (k+1)-th eigenvalue within the margin of the k-th).

        Precision: equal to the dense :meth:`solve` within the ~1e-7 relative to which a
        sized blade's matrices (K's condition number ~1e11) define the frequencies
        (``docs/theory/structure.md``).
        """
        nd, n = self.dofs_per_node, self.n_dof
        k = max(1, min(int(n_modes), n))
        x = np.zeros((n, nd))
        for c in range(nd):  # a ramp along the span in each kind of dof
            x[c::nd, c] = 1.0 + np.arange(n // nd)
        ke, kw, _ = self._banded()
        chol, info = scipy.linalg.lapack.dpbtrf(ke + float(omega_rad_s) ** 2 * kw)
        if info:
            return None
        try:
            mu, shapes = self._lanczos(chol, x, k, min(LOWEST_MODES_MAXSTEPS, n // nd))
        except np.linalg.LinAlgError:  # breakdown of the basis: the caller solves densely
            return None
        if mu is None or not np.all(mu > 0):
            return None
        lam = 1.0 / mu
        if self._modes_below(omega_rad_s, (1.0 + LOWEST_MODES_CERTIFY) * lam[-1]) != k:
            return None
        shapes = shapes / np.sqrt(np.sum(shapes * (self.M @ shapes), axis=0))
        return np.sqrt(lam) / (2 * math.pi), shapes

    def _lanczos(self, chol, x: np.ndarray, k: int, steps: int):
        """(the k largest Ritz values mu of S, descending, and the shapes S q) of the block
        Krylov iteration of :meth:`lowest_modes` from ``x`` with the band Cholesky factor
        ``chol`` of K(Omega), or (None, None) where it does not converge in ``steps``
        blocks; raises LinAlgError where the basis breaks down."""
        m = self.M
        n, b = x.shape
        # Q, M Q, S Q by block, column-major so that the first blocks are contiguous
        q, mq, y = (np.empty((n, b * steps), order="F") for _ in range(3))
        w = x
        for j in range(steps):
            c0, c1 = j * b, (j + 1) * b
            for _ in range(2 if j else 0):  # M-orthogonal to the blocks so far, twice
                w = w - q[:, :c0] @ (mq[:, :c0].T @ w)
            mw = m @ w
            g = w.T @ mw
            r_inv = np.linalg.inv(np.linalg.cholesky(0.5 * (g + g.T))).T
            q[:, c0:c1], mq[:, c0:c1] = w @ r_inv, mw @ r_inv
            y[:, c0:c1] = scipy.linalg.lapack.dpbtrs(chol, mq[:, c0:c1])[0]
            w = y[:, c0:c1]
            if c1 < min(LOWEST_MODES_CHECK * k, n) or c1 <= k:
                continue
            t = mq[:, :c1].T @ y[:, :c1]  # Q^T M S Q
            mu, v = np.linalg.eigh(0.5 * (t + t.T))
            mu, v = mu[:-k - 1:-1], v[:, :-k - 1:-1]  # the k largest, descending
            shapes = y[:, :c1] @ v
            res = shapes - q[:, :c1] @ (v * mu)
            if np.all(np.sqrt(np.sum(res * (m @ res), axis=0)) <= LOWEST_MODES_RTOL * mu):
                return mu, shapes
        return None, None

    def _modes_below(self, omega_rad_s: float, sigma: float) -> int | None:
        """The number of eigenvalues omega^2 < sigma at ``omega_rad_s``: the negative
        eigenvalues of K(Omega) - sigma M (Sylvester's law of inertia), None where sigma is
        one."""
        return _negative_eigenvalues(self.stiffness(omega_rad_s) - sigma * self.M)

    def _banded(self):
        """K_elastic, K_omega2 and M in LAPACK's upper band storage, ab[u + i - j, j] =
        a[i, j] for max(0, j - u) <= i <= j, u = 2 dofs_per_node - 1 (an element couples the
        dofs of its two nodes only)."""
        if self._band is None:
            u, j = 2 * self.dofs_per_node - 1, np.arange(self.n_dof)
            i = j[None, :] - (u - np.arange(u + 1))[:, None]
            inside = i >= 0
            i = np.where(inside, i, 0)
            self._band = tuple(np.where(inside, a[i, j], 0.0)
                               for a in (self.K_elastic, self.K_omega2, self.M))
        return self._band

    def _eigh(self, omega_rad_s: float, n_modes: int | None, shapes: bool):
        """Eigenvalues omega^2 (ascending) of the lowest ``n_modes`` and, with ``shapes``,
        their eigenvectors (not normalised)."""
        n = self.n_dof
        k = n if n_modes is None else max(1, min(int(n_modes), n))
        if n >= SPARSE_MIN_DOF and 4 * k <= n:
            out = self._eigsh(omega_rad_s, k)
            if out is not None:
                lam, vec = out
                return (lam, vec) if shapes else lam
        kmat = self.stiffness(omega_rad_s)
        vec = None
        try:
            # inverse form M phi = mu K phi, mu = 1/omega^2: the lowest modes are the largest mu,
            # computed to full relative precision even when EI_edge/EI_flap and the mesh make
            # K badly conditioned (the direct form loses eps * lambda_max absolutely).
            out = scipy.linalg.eigh(self.M, kmat, subset_by_index=[n - k, n - 1],
                                    check_finite=False, eigvals_only=not shapes)
            mu, vec = out if shapes else (out, None)
            lam = 1.0 / mu[::-1]
            vec = vec[:, ::-1] if shapes else None
        except np.linalg.LinAlgError:  # K(Omega) not positive definite
            out = scipy.linalg.eigh(kmat, self.M, subset_by_index=[0, k - 1],
                                    check_finite=False, eigvals_only=not shapes)
            lam, vec = out if shapes else (out, None)
        if not np.all(lam > 0):
            raise UserError(f"blade {self.stations.name!r}: non-positive eigenvalue at "
                            f"{omega_rad_s * 30 / math.pi:.0f} rpm (edgewise instability?): "
                            f"{UNSTABLE_FIX}", parameters=("rpm_max",))
        return (lam, vec) if shapes else lam

    def _eigsh(self, omega_rad_s: float, k: int):
        """The lowest k eigenpairs by shift-invert Lanczos on the banded sparse matrices
        (ARPACK through ``scipy.sparse.linalg.eigsh``, sigma = 0, one sparse LU of K(Omega),
        a fixed start vector so that runs repeat bit for bit):
        ~5x faster than the dense solution at 500 dofs, frequencies within ~1e-7 of it.
        None when K(Omega) is singular or ARPACK does not converge (the dense path decides)."""
        if self._sparse is None:
            self._sparse = tuple(scipy.sparse.csc_matrix(a) for a in (
                self.K_elastic, self.K_omega2, self.M))
        ke, kw, mm = self._sparse
        kmat = (ke + float(omega_rad_s) ** 2 * kw).tocsc()
        try:
            lu = scipy.sparse.linalg.splu(kmat)
            inv = scipy.sparse.linalg.LinearOperator(kmat.shape, matvec=lu.solve, dtype=float)
            lam, vec = scipy.sparse.linalg.eigsh(kmat, k=k, M=mm, sigma=0.0, which="LM",
                                                 OPinv=inv, v0=np.ones(kmat.shape[0]))
        except (RuntimeError, scipy.sparse.linalg.ArpackNoConvergence,
                scipy.sparse.linalg.ArpackError):
            return None
        order = np.argsort(lam)
        lam, vec = lam[order], vec[:, order]
        if not np.all(lam > 0):
            return None
        return lam, vec

    def _element_dofs(self, shapes: np.ndarray) -> np.ndarray:
        shapes = np.asarray(shapes, dtype=float)
        if shapes.ndim == 1:
            shapes = shapes[:, None]
        full = np.vstack([np.zeros((self.dofs_per_node, shapes.shape[1])), shapes])
        return full[self._elem_idx]  # (ne, 2 nd, k)

    def strain_energy_split(self, shapes: np.ndarray) -> np.ndarray:
        """Flapwise bending, edgewise bending and torsion shares of each mode's elastic strain
        energy, (k, 3), rows summing to 1.

        With curvatures on the section's principal axes, kappa_f = w'' cos b - v'' sin b and
        kappa_e = v'' cos b + w'' sin b, the bending energy is exactly
        1/2 int (EI_flap kappa_f^2 + EI_edge kappa_e^2) ds; torsion 1/2 int GJ phi'^2 ds.
        """
        q = self._element_dofs(shapes)
        v2 = np.einsum("egi,eik->egk", self._h2, q[:, self._dofs["v"]])
        w2 = np.einsum("egi,eik->egk", self._h2, q[:, self._dofs["w"]])
        wts, ef_g, ee_g, b_g, gj_g = self._gauss
        cs, sn = np.cos(b_g)[..., None], np.sin(b_g)[..., None]
        kf = w2 * cs - v2 * sn
        ke = v2 * cs + w2 * sn
        parts = [np.einsum("eg,egk->k", wts * ef_g, kf * kf),
                 np.einsum("eg,egk->k", wts * ee_g, ke * ke)]
        if self.torsion:
            t1 = np.einsum("egi,eik->egk", self._p1, q[:, self._dofs["p"]])
            parts.append(np.einsum("eg,egk->k", wts * gj_g, t1 * t1))
        else:
            parts.append(np.zeros_like(parts[0]))
        u = np.stack(parts, -1)
        return u / u.sum(axis=1, keepdims=True)

    def bending_energy_split(self, shapes: np.ndarray) -> np.ndarray:
        """Flapwise fraction of the bending strain energy of each mode, (k,) in [0, 1]."""
        u = self.strain_energy_split(shapes)
        return u[:, 0] / (u[:, 0] + u[:, 1])

    def out_of_plane_fraction(self, shapes: np.ndarray) -> np.ndarray:
        """Share of each mode's kinetic energy in out-of-plane (w, w') motion, (k,) in [0, 1].

        Rotor-frame complement to ``strain_energy_split``: at large blade angles the
        flatwise (flap) mode moves mostly in the plane of rotation.
        """
        shapes = np.asarray(shapes, dtype=float)
        if shapes.ndim == 1:
            shapes = shapes[:, None]
        nd = self.dofs_per_node
        w_only = shapes * np.isin(np.arange(self.n_dof) % nd, (2, 3))[:, None]
        ke_w = np.sum(w_only * (self.M @ w_only), axis=0)
        ke = np.sum(shapes * (self.M @ shapes), axis=0)
        return ke_w / ke

    def nodal_displacements(self, shapes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(v, w) at all nodes including the root, each (n_elements + 1, k)."""
        shapes = np.asarray(shapes, dtype=float)
        if shapes.ndim == 1:
            shapes = shapes[:, None]
        nd = self.dofs_per_node
        full = np.vstack([np.zeros((nd, shapes.shape[1])), shapes])
        return full[0::nd], full[2::nd]


class RitzReduction:
    """Rayleigh-Ritz projection of a :class:`BeamModel` on the span of given mode shapes.

    Q is an M-orthonormal basis of the span of ``basis`` (n_dof, m) (from the eigenvectors
    of its mass Gram matrix B^T M B; directions with Gram eigenvalues below 1e-12 of the
    largest dropped), K_r(Omega) = Q^T K(Omega) Q and Q^T M Q = I: the eigenvalues of the
    small problem are upper bounds of the model's, exact for shapes in the span and in error
    by the square of the shapes' distance to it (Rayleigh-Ritz; e.g. Bathe, "Finite Element
    Procedures", 1996, section 10.3.2). With the lowest modes at every rpm of a sweep as the
    basis, the modes at an rpm between two swept ones lie almost in it, so the band-edge
    root searches (hundreds of eigen-solutions) run on an m x m problem instead of the
    n_dof x n_dof one (``structure.resonance``).
    """

    def __init__(self, model: BeamModel, basis: np.ndarray):
        b = np.asarray(basis, dtype=float)
        gram = b.T @ model.M @ b
        s, u = np.linalg.eigh(0.5 * (gram + gram.T))
        keep = s > 1e-12 * s[-1]
        self.Q = b @ (u[:, keep] / np.sqrt(s[keep]))
        self.model = model
        self.K_elastic = self.Q.T @ model.K_elastic @ self.Q
        self.K_omega2 = self.Q.T @ model.K_omega2 @ self.Q
        self.n_dof = self.Q.shape[1]

    def solve(self, omega_rad_s: float, n_modes: int | None = None):
        """Natural frequencies [Hz] and mass-normalised full-model shapes (n_dof_full, k) of
        the reduced problem (the :meth:`BeamModel.solve` contract)."""
        k = self.n_dof if n_modes is None else max(1, min(int(n_modes), self.n_dof))
        kmat = self.K_elastic + float(omega_rad_s) ** 2 * self.K_omega2
        lam, y = scipy.linalg.eigh(0.5 * (kmat + kmat.T), subset_by_index=[0, k - 1],
                                   check_finite=False)
        if not np.all(lam > 0):
            raise UserError(f"blade {self.model.stations.name!r}: non-positive eigenvalue at "
                            f"{omega_rad_s * 30 / math.pi:.0f} rpm (edgewise instability?): "
                            f"{UNSTABLE_FIX}", parameters=("rpm_max",))
        return np.sqrt(lam) / (2 * math.pi), self.Q @ y

    def frequencies(self, omega_rad_s: float, n_modes: int | None = None) -> np.ndarray:
        """The natural frequencies [Hz] of :meth:`solve`."""
        return self.solve(omega_rad_s, n_modes)[0]
