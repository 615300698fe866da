"""Bracketed solution of Ning's inflow residual for whole arrays of blade elements, and the
BEM analysis built on it (:func:`analyze`).

Every element's inflow angle ``phi`` is bracketed in the first search region with a sign change
(CCBlade.jl's order: propeller (0, pi/2], windmill/brake [-pi/2, 0), reverse flow
[pi/2, pi)) and refined by Illinois (:mod:`propsched.bem.numerics`), each element dropping
out as soon as it has converged. No Python loop runs over sections or points.
"""

from __future__ import annotations

import copy
import math
import weakref
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from propsched.bem.blocks import join, point_blocks, run_blocks
from propsched.bem.cases import tabulated
from propsched.bem.equations import (
    ElementGeometry,
    LossModel,
    SectionLoads,
    element_geometry,
    element_mach,
    element_state,
    rotor_coefficients,
    section_loads,
    state_residual,
)
from propsched.bem.numerics import first_bracket, illinois
from propsched.bem.types import (
    ALPHA_RANGE_TOL,
    OK,
    BEMResult,
    Operating,
    Rotor,
    case_status,
)
from propsched.compressibility import correction_of, element_mach_state, mach_in_range
from propsched.polars import ElementReynolds
from propsched.reynolds import element_reynolds, locate

PHI_EPS = 1e-6
N_SCAN = 7  # bracket scan points per search region (15 deg apart in the propeller region)
#: phi search regions in order: 0 propeller, 1 windmill/brake, 2 reverse flow
REGIONS = ((PHI_EPS, 0.5 * math.pi), (-0.5 * math.pi, -PHI_EPS),
           (0.5 * math.pi, math.pi - PHI_EPS))
PHI_XTOL = 1e-10  # rad, bracket width of the analysis
PHI_XTOL_FAST = 1e-9  # rad, warm-started solves; thrust changes ~1e-8 relative per 1e-9 rad
#: problems of at most this many elements are "small": the cost of a residual call is then
#: its fixed numpy overhead, not its size, so they scan a search region in one call and
#: evaluate every element in each call (the elements not asked for at :data:`IDLE_PHI`,
#: their values dropped) instead of gathering the inputs of the ones asked for; a large
#: problem scans point by point, its elements leaving at their first sign change
SMALL_PROBLEM = 256
#: inflow angle [rad] at which a small problem evaluates the elements not asked for (inside
#: the propeller region, where the residual is finite)
IDLE_PHI = 0.5


def sound_for(rotor: Rotor, op: Operating):
    """Speed of sound (..., 1) for the equations when the rotor polar is Mach-corrected
    (:mod:`propsched.compressibility`), else None (Mach-0 polars)."""
    if getattr(rotor.polars, "section_mach", None) is None:
        return None
    return op.speed_of_sound[..., None]


def nu_for(rotor: Rotor, op: Operating):
    """Kinematic viscosity (..., 1) for the equations when the rotor polar depends on the
    Reynolds number (:mod:`propsched.reynolds`), else None."""
    if not getattr(rotor.polars, "reynolds_dependent", False):
        return None
    return op.nu[..., None]


def element_re(rotor: Rotor, op: Operating):
    """Element Reynolds numbers (D, P, S) of the undisturbed relative flow
    (:func:`propsched.reynolds.element_reynolds`)."""
    return element_reynolds(rotor.chord, op.velocity[..., None], op.omega[..., None], rotor.r,
                            op.nu[..., None])


@dataclass(frozen=True)
class RotorElements:
    """The operating-point independent data of a rotor's blade elements laid out flat for
    an element array of one shape (:class:`ElementResidual`): the :class:`ElementGeometry`
    rows (r, r_hub, sigma, tip_exponent, hub_exponent) (5, n), the chords (n,), and for
    tabulated polars the table offsets and Mach-correction data of every element;
    ``nonpositive``: every Prandtl exponent factor is <= 0
    (:attr:`~propsched.bem.equations.ElementGeometry.exponents_nonpositive`)."""

    rotor: weakref.ref
    geometry: np.ndarray
    chord: np.ndarray
    offsets: np.ndarray | None
    mach_data: object
    nonpositive: bool = False


#: (id(rotor), shape) -> RotorElements of the last few rotors (:func:`rotor_elements`)
_ROTOR_ELEMENTS: dict[tuple, RotorElements] = {}
ROTOR_ELEMENTS_CACHE_SIZE = 8


def rotor_elements(rotor: Rotor, shape) -> RotorElements:
    """The :class:`RotorElements` of ``rotor`` for element arrays of ``shape``, built once
    and, for small problems (:data:`SMALL_PROBLEM` elements at most: a few KB each), kept
    for the last :data:`ROTOR_ELEMENTS_CACHE_SIZE` (rotor, shape) pairs (a rotor is
    immutable, its arrays read only: :class:`propsched.analysis.PreparedRotor`; an entry
    holds the rotor weakly and is used only while it is the same object). A point after
    the first of the same rotor skips this set-up (issue #26 item 3); a large batch, whose
    set-up is a small part of its solve, is not kept (its rows would hold memory)."""
    key = (id(rotor), shape)
    found = _ROTOR_ELEMENTS.get(key)
    if found is not None and found.rotor() is rotor:
        return found
    g = element_geometry(rotor.r, rotor.chord, rotor.blades, rotor.r_tip, rotor.r_hub)
    geometry = np.stack([_flat(x, shape) for x in (g.r, g.r_hub, g.sigma, g.tip_exponent,
                                                    g.hub_exponent)])
    pol = rotor.polars
    offsets = mach_data = None
    if tabulated(pol):
        offsets = pol.element_offsets(shape)
        mach_data = pol.element_mach_data(shape)
    found = RotorElements(weakref.ref(rotor), geometry, _flat(rotor.chord, shape), offsets,
                          mach_data, bool(np.all(geometry[3:5] <= 0.0)))
    if geometry.shape[1] > SMALL_PROBLEM:
        return found
    _ROTOR_ELEMENTS.pop(key, None)
    _ROTOR_ELEMENTS[key] = found
    while len(_ROTOR_ELEMENTS) > ROTOR_ELEMENTS_CACHE_SIZE:  # blocks may run on threads
        try:
            _ROTOR_ELEMENTS.pop(next(iter(_ROTOR_ELEMENTS)), None)
        except (StopIteration, RuntimeError):
            break
    return found


class ElementResidual:
    """``sin(phi) R(phi)`` of individual blade elements of a (D, P, S) problem at blade angles
    ``theta``, called as ``f(phi, idx)`` for the flat elements ``idx``.

    The factor ``sin(phi)`` keeps the roots of Ning's residual but bounds it as phi -> 0,
    where R itself grows like -1/phi and would stall the regula falsi on that end of the
    bracket (the sign flips uniformly in the brake region phi < 0, so brackets stay valid).
    Tabulated polars are evaluated per element (a view on the table); other polars on the
    whole problem.
    """

    def __init__(self, rotor: Rotor, op: Operating, theta, loss: LossModel):
        v, w = op.velocity[..., None], op.omega[..., None]
        self.shape = broadcast_shape(np.shape(theta), rotor.r.shape, v.shape)
        self.size = math.prod(self.shape)
        self.loss = loss
        self.rotor, self.op = rotor, op
        self._every = np.arange(self.size)
        shape, n = self.shape, self.size
        const = rotor_elements(rotor, shape)
        self._chord = const.chord
        self._nonpositive = const.nonpositive

        # per-element inputs (phi-independent factors computed once) packed as rows of one
        # array: one gather per evaluation; rows (theta, r, r_hub, sigma, tip and hub
        # exponent factors, V,
        # Omega, V / (Omega r)), the geometry rows from the rotor's cached element data
        packed = np.empty((9, n))
        packed[0].reshape(shape)[...] = theta
        packed[1:6] = const.geometry
        packed[6].reshape(shape)[...] = v
        packed[7].reshape(shape)[...] = w
        np.divide(packed[6], packed[7] * packed[1], out=packed[8])  # of state_residual
        self._packed = packed
        pol = rotor.polars
        if tabulated(pol):  # PolarTable or CasePolars: per-element views
            self._table = pol
            self._offsets = const.offsets
        else:
            self._table, self._polar = None, pol
        reynolds = getattr(pol, "reynolds_dependent", False)
        section_mach = getattr(pol, "section_mach", None) is not None
        # the speed of the undisturbed relative flow, shared by the element Reynolds and
        # Mach numbers (element_re, element_mach: the same operations, the same bits)
        speed = None
        if reynolds or section_mach:
            speed = np.sqrt(packed[6] * packed[6] + (packed[7] * packed[1]) ** 2)
        # Reynolds-dependent polars: the (phi-independent) element Reynolds numbers and their
        # level offsets and weights, computed once
        self._re = self._reynolds = None
        if reynolds:
            self._re = const.chord * speed / _flat(op.nu[..., None], shape)
            if self._table is not None:
                self._reynolds = self._table.element_reynolds(shape, self._re,
                                                              offsets=const.offsets)
        # Mach-corrected polars: the (phi-independent) element Mach numbers, computed once,
        # and the trusted range that bounds the attached-flow lift correction
        self._mach = self._mach_data = self._trusted = None
        if section_mach:
            self._mach = speed / _flat(op.speed_of_sound[..., None], shape)
            if self._table is not None:
                self._mach_data = const.mach_data
                re, pos = self._shaped_reynolds()
                if pos is None or n > SMALL_PROBLEM:
                    stall = self._table.stall_data(re, pos)
                else:  # with the trusted range at the same Re (of trusted_range) at once:
                    # small problems only (the 8-row temporaries of a large batch raised
                    # the main job's peak RSS 327 -> 367 MiB)
                    stall, self._trusted = self._table.stall_and_trusted(re, pos)
                self._stall = np.empty((len(stall), n))
                for row, x in zip(self._stall, stall, strict=True):
                    row.reshape(shape)[...] = x
        self._model = getattr(pol, "compressibility", "karman-tsien")
        if self._mach_data is not None:  # the angle-independent part of the correction
            self._mach_state = element_mach_state(self._mach, self._mach_data,
                                                  model=self._model)
        # what a call for every element uses (a small problem's every call): the polar of
        # all elements and their geometry, built once instead of on every call
        self._polar_every = self.polar(self._every)
        self._pack_every()

    def _pack_every(self) -> None:
        """The rows and geometry of every element from ``_packed`` (after its angle row or
        elements changed)."""
        self._rows_every = tuple(self._packed)
        self._geometry_every = _packed_geometry(self._rows_every, self._nonpositive)

    def at_theta(self, theta) -> ElementResidual:
        """This residual at other blade angles ``theta`` (same shape): the angle-independent
        set-up (element Re and Mach numbers, polar offsets and weights, stall data, the Mach
        part of the correction) is shared, only the angle row is new. The same values as a
        residual built at ``theta``: the trim's successive pitches of the same cases."""
        other = copy.copy(self)
        other._packed = self._packed.copy()
        other._packed[0].reshape(self.shape)[...] = theta
        other._pack_every()
        return other

    def take_cases(self, k, rotor: Rotor, op: Operating, theta) -> ElementResidual:
        """The residual of the cases ``k`` of this case problem (shape (K, 1, S), a
        tabulated polar: :class:`propsched.bem.cases.Cases`) at blade angles ``theta``
        (len(k), 1, S); ``rotor``, ``op``: those cases' (:meth:`~propsched.bem.cases.Cases.
        take`). The angle-independent set-up (geometry, element Re and Mach numbers, polar
        offsets and Hermite weights, stall data, the Mach part of the correction) is
        gathered from this residual's instead of computed again: every set-up value is a
        function of its own element, so element by element these are the values a residual
        built for those cases holds (tests/test_bem_inflow_take.py); the trim's steps on
        the cases still iterating (:func:`propsched.bem.trim.trim_cases`)."""
        if self._table is None or len(self.shape) != 3 or self.shape[1] != 1:
            return ElementResidual(rotor, op, theta, self.loss)
        k = np.asarray(k)
        per = self.shape[2]
        el = (k[:, None] * per + np.arange(per)).reshape(-1)
        other = copy.copy(self)
        other.rotor, other.op, other._table = rotor, op, rotor.polars
        other.shape = (k.size, 1, per)
        other.size = el.size
        other._every = np.arange(el.size)
        other._packed = self._packed[:, el]
        other._packed[0].reshape(other.shape)[...] = theta
        other._chord = self._chord[el]
        other._nonpositive = bool(np.all(other._packed[4:6] <= 0.0))
        other._offsets = self._offsets[el]
        if self._re is not None:
            other._re = self._re[el]
        if self._reynolds is not None:
            r = self._reynolds
            other._reynolds = ElementReynolds(
                r.offsets[el], r.weights[el], r.in_range[el],
                None if r.position is None else r.position[el])
        other._trusted = None if self._trusted is None else tuple(
            x.reshape(-1)[el].reshape(other.shape) for x in self._trusted)
        if self._mach is not None:
            other._mach = self._mach[el]
            if self._mach_data is not None:
                other._mach_data = self._mach_data.take(el)
                other._stall = self._stall[:, el]
                other._mach_state = self._mach_state.take(el)
        other._polar_every = other.polar(other._every)
        other._pack_every()
        return other

    def polar(self, idx):
        """``alpha -> (cl, cd)`` of the flat elements ``idx``."""
        everything = len(idx) == self.size
        if self._table is not None:
            reynolds = self._reynolds
            if reynolds is not None and not everything:
                reynolds = reynolds.take(idx)
            # (a Reynolds-dependent table reads the offsets of ``reynolds``)
            base = self._table.at(self._offsets if everything or reynolds is not None
                                  else self._offsets[idx], reynolds)
            if self._mach_data is None:
                return base
            state = self._mach_state if everything else self._mach_state.take_terms(idx)
            stall = tuple(self._stall if everything else self._stall[:, idx])  # rows once
            correct = correction_of(state, self._model)
            return lambda alpha: correct(*base(alpha), (alpha, *stall))

        def whole(alpha):  # alpha (..., len(idx)): leading axes for several trial angles
            lead = np.shape(alpha)[:-1]
            full = np.zeros((*lead, self.size))
            full[..., idx] = alpha
            full = full.reshape(*lead, *self.shape)
            mach = None if self._mach is None else self._mach.reshape(self.shape)
            if self._re is not None:
                cl, cd = self._polar(full, mach, self._re.reshape(self.shape))
            elif self._mach is None:
                cl, cd = self._polar(full)
            else:
                cl, cd = self._polar(full, mach)
            return (np.broadcast_to(cl, full.shape).reshape(*lead, -1)[..., idx],
                    np.broadcast_to(cd, full.shape).reshape(*lead, -1)[..., idx])

        return whole

    def _inputs(self, idx):
        """Per-element inputs of the increasing flat indices ``idx`` (no copy for all)."""
        return self._packed if len(idx) == self.size else np.take(self._packed, idx, axis=1)

    def __call__(self, phi, idx):
        if self.size <= SMALL_PROBLEM and len(idx) < self.size:  # every element, see SMALL_PROBLEM
            every = np.full((*np.shape(phi)[:-1], self.size), IDLE_PHI)
            every[..., idx] = phi
            return self(every, self._every)[..., idx]
        if len(idx) == self.size:
            theta, r, _, _, _, _, v, w, lam = self._rows_every
            polar, geometry = self._polar_every, self._geometry_every
        else:
            inputs = self._inputs(idx)
            theta, r, _, _, _, _, v, w, lam = inputs
            polar, geometry = self.polar(idx), _packed_geometry(inputs, self._nonpositive)
        st = element_state(phi, theta=theta, polar=polar, loss=self.loss, geometry=geometry)
        return st.sphi * state_residual(st, r=r, velocity=v, omega=w, lam=lam)

    def no_induction_phi(self, idx):
        """The inflow angle without induction, ``atan2(V, Omega r)`` (fallback angle)."""
        _, r, _, _, _, _, v, w, _ = self._inputs(idx)
        return np.arctan2(v, w * r)

    def loads(self, phi) -> SectionLoads:
        """:func:`~propsched.bem.equations.section_loads` of every element (shape
        :attr:`shape`) at inflow angles ``phi``, on the element polars, Mach and Reynolds
        numbers this residual has prepared (the values the rotor polar gives there)."""
        theta, r, r_hub, _, _, _, v, w, _ = self._packed
        shape = self.shape
        s = section_loads(np.reshape(phi, -1), theta=theta, r=r, chord=self._chord,
                          blades=_flat(self.rotor.blades, shape), r_tip=None, r_hub=r_hub,
                          velocity=v, omega=w, rho=_flat(self.op.rho[..., None], shape),
                          polar=self._polar_every, loss=self.loss,
                          geometry=self._geometry_every)
        return SectionLoads(*(x.reshape(shape) for x in (s.alpha, s.cl, s.cd, s.a, s.ap, s.W,
                                                          s.dT_dr, s.dQ_dr)),
                            F=s.F if np.ndim(s.F) == 0 else s.F.reshape(shape))

    def element_re(self):
        """Element Reynolds numbers (shape :attr:`shape`, a new array) as
        :func:`element_re` gives them."""
        if self._re is not None:
            return self._re.reshape(self.shape).copy()
        return element_re(self.rotor, self.op)

    def element_mach(self):
        """Element Mach numbers (shape :attr:`shape`, a new array) as
        :func:`~propsched.bem.equations.element_mach` gives them."""
        if self._mach is not None:
            return self._mach.reshape(self.shape).copy()
        op = self.op
        return element_mach(op.velocity[..., None], op.omega[..., None], self.rotor.r,
                            op.speed_of_sound[..., None])

    def _shaped_reynolds(self):
        """``(re, pos)``: the element Reynolds numbers (shape :attr:`shape`, None for a
        Re-less polar) and, for a tabulated Reynolds-dependent one, their
        :class:`~propsched.reynolds.ReynoldsPosition` (one locate shared by the Hermite
        weights, the stall data and the trusted range; else None)."""
        re = None if self._re is None else self._re.reshape(self.shape)
        pos = None if self._reynolds is None else self._reynolds.position_as(self.shape)
        return re, pos

    def trusted_range(self):
        """The rotor polar's trusted alpha range ``(lo, hi)`` at the element Reynolds
        numbers (:meth:`propsched.polars.RotorPolar.trusted_range`; a polar without it: its
        ``alpha_trusted_min/max``)."""
        pol = self.rotor.polars
        if self._trusted is not None:
            return self._trusted
        if getattr(pol, "trusted_range", None) is None:
            return pol.alpha_trusted_min[:, None, :], pol.alpha_trusted_max[:, None, :]
        re, pos = self._shaped_reynolds()
        if pos is not None:
            return pol.trusted_range(re, pos)
        return pol.trusted_range(re if getattr(pol, "reynolds_dependent", False) else None)

    def re_in_range(self):
        """Elements (shape :attr:`shape`) whose Reynolds number lies within the polar's
        levels (:func:`propsched.reynolds.locate`; all of them for a Re-less polar)."""
        if self._re is None:
            return np.ones(self.shape, dtype=bool)
        if self._reynolds is not None:
            return self._reynolds.in_range.reshape(self.shape)
        return locate(self.rotor.polars.log_re, self._re).in_range.reshape(self.shape)


@lru_cache(maxsize=64)
def broadcast_shape(*shapes) -> tuple:
    """``np.broadcast_shapes(*shapes)``, kept for the few shapes a process meets (it costs
    a few microseconds, a noticeable part of the set-up of one point's solve)."""
    return np.broadcast_shapes(*shapes)


def _packed_geometry(packed, nonpositive: bool = False) -> ElementGeometry:
    """The :class:`ElementGeometry` of the rows (r, r_hub, sigma, tip and hub exponent
    factors) of :class:`ElementResidual`'s packed inputs (``nonpositive``: of
    :class:`RotorElements`)."""
    _, r, r_hub, sigma, tip_e, hub_e = packed[:6]
    return ElementGeometry(r, r_hub, sigma, None, None, tip_e, hub_e, nonpositive)


def _flat(x, shape) -> np.ndarray:
    """``x`` broadcast to ``shape``, flattened (a new float array: filling one costs a
    fraction of ``np.broadcast_to(x, shape).reshape(-1)`` on a few dozen elements)."""
    return _filled(x, shape).reshape(-1)


def _filled(x, shape, dtype=float) -> np.ndarray:
    """A new array of ``shape`` holding ``x`` broadcast (``np.broadcast_to(x, shape).copy()``
    for a fraction of its cost on small arrays)."""
    out = np.empty(shape, dtype=dtype)
    out[...] = x
    return out


def solve_elements(f: ElementResidual, idx, xtol: float = PHI_XTOL):
    """Bracket search over :data:`REGIONS` and Illinois refinement for the flat elements
    ``idx`` of ``f``. Returns ``(phi, converged, region)`` (n,): region 0, 1 or 2 for the
    bracket used, -1 where none was found (phi is then the no-induction angle)."""
    idx = np.asarray(idx)
    n = idx.size
    a, b = np.zeros(n), np.zeros(n)
    fa, fb = np.zeros(n), np.zeros(n)
    region = _filled(-1, n, np.int8)
    todo = np.arange(n)
    for k, (lo, hi) in enumerate(REGIONS):
        if todo.size == 0:
            break
        ak, bk, fak, fbk, found = first_bracket(f, _filled(lo, todo.size),
                                                _filled(hi, todo.size), N_SCAN, idx[todo],
                                                at_once=todo.size <= SMALL_PROBLEM)
        if k == 0 and found.all():  # the usual case: every element in the propeller region
            a, b, fa, fb = ak, bk, fak, fbk
            region[:] = 0
            break
        use = todo[found]
        a[use], b[use], fa[use], fb[use] = ak[found], bk[found], fak[found], fbk[found]
        region[use] = k
        todo = todo[~found]
    compact = f.size > SMALL_PROBLEM
    got = np.flatnonzero(region >= 0)
    if got.size == n:  # every element bracketed: no fallback angles, no gathers
        phi, conv = illinois(f, a, b, fa, fb, xtol=xtol, idx=idx, compact=compact)
        return phi, conv, region
    phi = f.no_induction_phi(idx)
    conv = np.zeros(n, dtype=bool)
    phi[got], conv[got] = illinois(f, a[got], b[got], fa[got], fb[got], xtol=xtol,
                                   idx=idx[got], compact=compact)
    return phi, conv, region


def solve_inflow(rotor: Rotor, op: Operating, pitch, loss: LossModel = LossModel(),
                 xtol: float = PHI_XTOL):
    """Inflow angle ``phi`` (D, P, S) solving the residual at collective ``pitch``, with the
    (converged, region) arrays of :func:`solve_elements`."""
    return _solve(rotor, op, pitch, loss, xtol)[1:]


def _solve(rotor: Rotor, op: Operating, pitch, loss: LossModel, xtol: float = PHI_XTOL):
    """:func:`solve_inflow` and the :class:`ElementResidual` it solved."""
    theta = rotor.twist + np.asarray(pitch, dtype=float)[..., None]
    f = ElementResidual(rotor, op, theta, loss)
    phi, conv, region = solve_elements(f, np.arange(f.size), xtol)
    return f, phi.reshape(f.shape), conv.reshape(f.shape), region.reshape(f.shape)


def solve_inflow_near(rotor: Rotor, op: Operating, pitch, pred, inner, outer,
                      loss: LossModel):
    """Inflow angle (K, 1, S) of a case problem at ``pitch`` (K, 1) near a predicted root
    ``pred``: the residual is evaluated at ``pred -+ inner`` and, only for the elements
    without a sign change there, at ``pred -+ outer``; Illinois refines the innermost
    interval with a sign change until two estimates agree to :data:`PHI_XTOL_FAST`;
    elements without a sign change in ``[pred - outer, pred + outer]`` get the full search
    of :func:`solve_elements`. Returns ``(phi, region)`` (region as in
    :func:`solve_elements`)."""
    theta = rotor.twist + pitch[..., None]
    return solve_near(ElementResidual(rotor, op, theta, loss), pred, inner, outer)


def solve_near(f: ElementResidual, pred, inner, outer):
    """:func:`solve_inflow_near` on a ready residual ``f`` (e.g. :meth:`ElementResidual.
    at_theta` of the previous pitch's)."""
    every = np.arange(f.size)
    pred = np.broadcast_to(pred, f.shape).reshape(-1)

    def around(width, idx):
        w = np.broadcast_to(width, f.shape).reshape(-1)[idx]
        return np.clip(np.stack([pred[idx] - w, pred[idx] + w]), PHI_EPS, 0.5 * math.pi)

    def crosses(pts, vals):
        return (np.sign(vals[0]) * np.sign(vals[1]) <= 0) & (pts[1] > pts[0])

    # the inner interval first: with a good prediction it brackets nearly every element
    a, b = around(inner, every)
    fa, fb = f(np.stack([a, b]), every)
    ok = crosses((a, b), (fa, fb))
    wide = np.flatnonzero(~ok)
    if wide.size:  # the outer points, left interval preferred (as one 4-point scan would)
        lo, hi = around(outer, wide)
        flo, fhi = f(np.stack([lo, hi]), wide)
        left = crosses((lo, a[wide]), (flo, fa[wide]))
        right = ~left & crosses((b[wide], hi), (fb[wide], fhi))
        ai, bi, fai, fbi = a[wide], b[wide], fa[wide], fb[wide]
        a[wide] = np.where(left, lo, np.where(right, bi, ai))
        fa[wide] = np.where(left, flo, np.where(right, fbi, fai))
        b[wide] = np.where(left, ai, np.where(right, hi, bi))
        fb[wide] = np.where(left, fai, np.where(right, fhi, fbi))
        ok[wide] = left | right
    ok = np.flatnonzero(ok)
    phi = np.zeros(f.size)
    conv = np.zeros(f.size, dtype=bool)
    phi[ok], conv[ok], _ = illinois(f, a[ok], b[ok], fa[ok], fb[ok], xtol=PHI_XTOL_FAST,
                                    maxiter=33, until="step", idx=ok,
                                    compact=f.size > SMALL_PROBLEM)
    region = np.zeros(f.size, dtype=np.int8)
    bad = np.flatnonzero(~conv)
    if bad.size:
        phi[bad], _, region[bad] = solve_elements(f, bad)
    return phi.reshape(f.shape), region.reshape(f.shape)


def _loads(rotor: Rotor, op: Operating, pitch, phi, loss: LossModel):
    """Section loads at inflow angles ``phi`` and their thrust and torque sums."""
    theta = rotor.twist + np.asarray(pitch, dtype=float)[..., None]
    s = section_loads(phi, theta=theta, r=rotor.r, chord=rotor.chord, blades=rotor.blades,
                      r_tip=rotor.r_tip, r_hub=rotor.r_hub, velocity=op.velocity[..., None],
                      omega=op.omega[..., None], rho=op.rho[..., None], polar=rotor.polars,
                      speed_of_sound=sound_for(rotor, op), nu=nu_for(rotor, op),
                      loss=loss)
    return s, np.sum(s.dT_dr * rotor.dr, axis=-1), np.sum(s.dQ_dr * rotor.dr, axis=-1)


def residual_loads(f: ElementResidual, rotor: Rotor, op: Operating, phi, region):
    """:func:`rotor_loads` of the problem of the residual ``f`` (its ``rotor``, ``op``), on
    the element polars ``f`` has prepared (the values the rotor polar gives there, as in
    :func:`analyze`), without evaluating the rotor polar again."""
    s = f.loads(phi)
    thrust = np.sum(s.dT_dr * rotor.dr, axis=-1)
    torque = np.sum(s.dQ_dr * rotor.dr, axis=-1)
    status = case_status(thrust, torque * op.omega, s.alpha, rotor.polars, region, region >= 0)
    return thrust, torque, status == OK


def rotor_loads(rotor: Rotor, op: Operating, pitch, phi, region, loss: LossModel):
    """Thrust, torque (K, 1) and whether the case status of :func:`analyze` would be OK, at
    inflow angles ``phi`` from :func:`solve_inflow_near`."""
    s, thrust, torque = _loads(rotor, op, pitch, phi, loss)
    status = case_status(thrust, torque * op.omega, s.alpha, rotor.polars, region, region >= 0)
    return thrust, torque, status == OK


def analyze(rotor: Rotor, op: Operating, pitch=0.0, loss: LossModel = LossModel()) -> BEMResult:
    """BEM analysis at collective pitch offset ``pitch`` [rad] (scalar or (D|1, P)); a large
    batch of points runs in blocks on threads (:mod:`propsched.bem.blocks`)."""
    pitch = np.broadcast_to(np.asarray(pitch, dtype=float),
                            broadcast_shape(np.shape(pitch), op.velocity.shape,
                                            (*rotor.r.shape[:1], 1)))
    # one point is never split (point_blocks would say so after reading the thread count)
    blocks = pitch.shape[1] > 1 and point_blocks(pitch.shape[1],
                                                 pitch.shape[0] * rotor.r.shape[-1])
    if blocks:
        n = pitch.shape[1]
        return join(run_blocks(lambda b: analyze(rotor, op.points(b, n), pitch[:, b], loss),
                               blocks))
    theta = rotor.twist + pitch[..., None]
    return analysis_of(ElementResidual(rotor, op, theta, loss), rotor, op, pitch)


def analysis_of(f: ElementResidual, rotor: Rotor, op: Operating, pitch) -> BEMResult:
    """:func:`analyze` of one block on a ready residual ``f`` of ``rotor`` and ``op`` at the
    blade angles ``rotor.twist + pitch[..., None]`` (e.g. :meth:`ElementResidual.at_theta`
    of the previous pitch's residual): the cold search and refinement of every element."""
    phi, conv, region = (x.reshape(f.shape) for x in solve_elements(f, f._every))
    s = f.loads(phi)  # the loads on the element polars the solve used
    thrust = np.sum(s.dT_dr * rotor.dr, axis=-1)
    torque = np.sum(s.dQ_dr * rotor.dr, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        power, CT, CQ, CP, J, eta = rotor_coefficients(thrust, torque, op.omega, op.rho,
                                                       rotor.diameter, op.velocity)
    eta = np.where((power > 0) & (thrust > 0), eta, 0.0)
    pol = rotor.polars
    tip_speed = op.omega * rotor.r_tip[..., 0]
    re = f.element_re()
    mach = f.element_mach()
    lo, hi = f.trusted_range()
    re_ok = f.re_in_range()
    return BEMResult(
        thrust=thrust, torque=torque, power=power, CT=CT, CQ=CQ, CP=CP, J=J, eta=eta,
        tip_mach=np.sqrt(op.velocity**2 + tip_speed**2) / op.speed_of_sound,
        pitch=np.broadcast_to(pitch, thrust.shape), converged=conv.all(axis=-1),
        status=case_status(thrust, power, s.alpha, pol, region, conv),
        phi=phi, alpha=s.alpha, re=re, mach=mach, cl=s.cl, cd=s.cd, a=s.a, ap=s.ap,
        dT_dr=s.dT_dr, dQ_dr=s.dQ_dr,
        alpha_trusted=(s.alpha >= lo - ALPHA_RANGE_TOL) & (s.alpha <= hi + ALPHA_RANGE_TOL),
        re_in_range=_filled(re_ok, s.alpha.shape, bool),
        mach_in_range=_filled(mach_in_range(mach), s.alpha.shape, bool),
    )
