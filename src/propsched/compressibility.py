"""Compressibility correction of section polars with a stated range: lift by Karman-Tsien
(or Prandtl-Glauert), the stall lift reduced with Mach as XROTOR does, drag rise by the Korn
critical-Mach relation and Lock's fourth-power law.

The stored polars (NeuralFoil, XFOIL, user CSVs) are incompressible or measured at one reference
Mach number ``M_ref``. At an element Mach number ``M`` the correction is

* lift in the attached range (between the angles of the polar's minimum and maximum lift in
  its trusted range), Karman-Tsien (von Karman 1941;
  Tsien 1939) ``Cp = Cp_0 / (beta + M^2 / (1 + beta) Cp_0 / 2)``, ``beta = sqrt(1 - M^2)``,
  applied to a two-surface model of the section: mean surface pressures
  ``Cp_0 = -2 t/c -+ cl_0 / 2`` (upper/lower: the thickness suction of a thin elliptic section
  on both sides, the loading split evenly), ``cl = Cp_lower - Cp_upper``. The suction side is
  amplified more than the pressure side, so the lift grows faster than Prandtl-Glauert's
  (4-7 % more at M 0.6 for a 12 % section at cl 0.5); ``cl_0`` is the incompressible value (the
  table's at ``M_ref`` converted back by the inverse of the same rule). ``model=
  "prandtl-glauert"``: the former correction, ``cl(M) = cl_0 / beta`` (Glauert 1928) on the
  whole table (post-stall and cl_max scaled too, no stall limit), kept to reproduce earlier
  results;
  Beyond the stall angles (post-stall) the lift is left unscaled: the correction fades out
  over :data:`STALL_FADE_RAD` beyond them, so the post-stall branch does not grow with Mach;
* stall lift reduced with Mach (XROTOR ``CLCDCM``, Drela): the section stalls where the
  compressible drag reaches a stall level ``CDMSTALL = 0.1``; with this module's drag model
  that is ``|cl| <= cl_lim(M) = 10 (kappa - t/c - (0.1/80)^(1/3) + dM_stall - M)``,
  ``dM_stall = (0.1/20)^(1/4)``, and ``|cl|`` is limited to it (smoothly for NLP builds);
* critical Mach, Korn's relation as given by Mason (*Configuration Aerodynamics*, ch. 7; Gur,
  Mason & Schetz, *J. Aircraft* 47(6), 2010): drag-divergence Mach
  ``M_dd = kappa - t/c - |cl|/10`` (unswept section; ``kappa`` 0.87 for conventional sections,
  0.95 for supercritical ones) and ``M_crit = M_dd - (0.1/80)^(1/3)``;
* wave drag, Lock's empirical law: ``cd_w = 20 (M - M_crit)^4`` for ``M > M_crit`` (zero
  below), so that ``dcd/dM = 0.1`` exactly at ``M_dd``, the usual drag-divergence definition.

Polars measured at ``M_ref > 0`` already contain their wave drag at ``M_ref``; it is removed
before adding the one at ``M``.

Range: the model is a subsonic-section model; it is used up to an element Mach number of
:data:`MACH_VALID_MAX` (0.9: beyond it the section carries strong shocks that neither
Karman-Tsien nor Lock's law describe). Above it the evaluation is frozen at ``MACH_VALID_MAX``
and the BEM flags the element (``BEMResult.mach_in_range``), like an angle of attack outside
the trusted range; a tip-Mach limit above it is refused (:func:`check_tip_mach_limit`).

The functions run on numpy arrays (``ops = numpy``) and on CasADi symbols (``ops`` =
:class:`propsched.bem.backend.CasadiOps`); they need only ``sqrt, fabs, fmin, fmax``. Everything
is C2 except ``|cl|`` and the stall limit, which are smoothed when ``smoothing = eps > 0`` (NLP
builds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Korn technology factor of a conventional (NACA 4/5/6-series-like) section.
KORN_KAPPA_CONVENTIONAL = 0.87
#: Korn technology factor of a supercritical section.
KORN_KAPPA_SUPERCRITICAL = 0.95
#: Lock's law: ``cd_w = LOCK_FACTOR (M - M_crit)^4``.
LOCK_FACTOR = 20.0
#: ``M_dd - M_crit`` implied by Lock's law and ``dcd/dM = 0.1`` at ``M_dd``.
LOCK_DMACH = (0.1 / (4.0 * LOCK_FACTOR)) ** (1.0 / 3.0)
#: Largest element Mach number the model is valid at (and evaluated at: frozen beyond).
MACH_VALID_MAX = 0.9
#: kept for callers of the former name
MACH_MAX = MACH_VALID_MAX
#: XROTOR's compressible-stall drag level ``CDMSTALL``
CD_STALL = 0.1
#: Mach excess over M_crit at which Lock's law reaches :data:`CD_STALL`
STALL_DMACH = (CD_STALL / LOCK_FACTOR) ** 0.25
#: width [rad] over which the lift correction fades out beyond the trusted alpha range
STALL_FADE_RAD = math.radians(3.0)
#: lift models; "off" is handled by the callers (no correction at all)
LIFT_MODELS = ("karman-tsien", "prandtl-glauert")
#: mean thickness suction ``-Cp_0 = 2 t/c`` of both surfaces (thin elliptic section, whose
#: surface speed is ``V (1 + t/c)``) in the two-surface Karman-Tsien lift model
THICKNESS_SUCTION = 2.0
#: Newton steps of :func:`incompressible_lift` (converged to 1e-12 below M 0.8)
INVERSE_STEPS = 4


@dataclass(frozen=True)
class SectionMach:
    """Per-section data of the correction (arrays broadcasting against the section axis):
    thickness ratio ``t/c``, Korn factor ``kappa`` and the Mach number ``mach_ref`` at which the
    tabulated polar holds."""

    thickness: np.ndarray
    kappa: np.ndarray
    mach_ref: np.ndarray

    def take(self, index) -> SectionMach:
        """The sections ``index`` (numpy fancy index on the flattened arrays)."""
        return SectionMach(*(np.ravel(a)[index] for a in (self.thickness, self.kappa,
                                                         self.mach_ref)))


def check_tip_mach_limit(tip_mach_max: float) -> float:
    """``tip_mach_max`` if the compressibility model covers it, else a ValueError naming the
    model's range (the commands layer maps it to its flag)."""
    if not (0.0 < tip_mach_max <= MACH_VALID_MAX):
        raise ValueError(f"tip Mach limit {tip_mach_max:g} is outside the compressibility "
                         f"model's range (0, {MACH_VALID_MAX:g}]: Karman-Tsien lift and Lock's "
                         "drag rise describe subsonic sections only")
    return tip_mach_max


def mach_in_range(mach) -> np.ndarray:
    """Element Mach numbers within the model's range (:data:`MACH_VALID_MAX`)."""
    return np.asarray(mach) <= MACH_VALID_MAX + 1e-12


def prandtl_glauert_beta(mach, ops=np):
    """``sqrt(1 - M^2)`` with ``M`` limited to :data:`MACH_VALID_MAX`."""
    m = ops.fmin(mach, MACH_VALID_MAX)
    return ops.sqrt(1.0 - m * m)


def _smooth_max(x, floor, ops, eps):
    d = x - floor
    return 0.5 * (x + floor + ops.sqrt(d * d + eps * eps))


def _abs(x, ops, smoothing):
    return ops.sqrt(x * x + smoothing**2) if smoothing > 0 else ops.fabs(x)


@dataclass(frozen=True)
class MachFactors:
    """The angle-of-attack independent factors of the correction at Mach numbers ``mach``
    (:func:`mach_factors`): ``m = min(M, MACH_VALID_MAX)``, ``beta = sqrt(1 - m^2)``, half
    the Karman-Tsien factor ``m^2 / (1 + beta)`` and ``beta / 2``. A solver that evaluates
    the polar of the same elements many times (the BEM inflow iteration) computes them
    once."""

    m: object
    beta: object
    kt_half: object  # m^2 / (1 + beta) / 2
    beta_half: object  # beta / 2

    def take(self, index) -> MachFactors:
        """The elements ``index`` (numpy fancy index on flat arrays)."""
        return MachFactors(self.m[index], self.beta[index], self.kt_half[index],
                           self.beta_half[index])


def mach_factors(mach, ops=np) -> MachFactors:
    """:class:`MachFactors` of Mach numbers ``mach``."""
    m = ops.fmin(mach, MACH_VALID_MAX)
    beta = ops.sqrt(1.0 - m * m)
    return MachFactors(m, beta, (m * m / (1.0 + beta)) * 0.5, 0.5 * beta)


def karman_tsien_cp(cp0, mach, ops=np, factors: MachFactors | None = None):
    """Karman-Tsien rule ``Cp = Cp_0 / (beta + M^2 / (1 + beta) Cp_0 / 2)`` (von Karman 1941),
    the denominator kept above ``beta / 2`` (locally supersonic beyond: outside the rule);
    ``factors``: the :func:`mach_factors` of ``mach`` when already known."""
    f = mach_factors(mach, ops) if factors is None else factors
    den = ops.fmax(f.beta + f.kt_half * cp0, f.beta_half)
    return cp0 / den


def compressible_lift(cl0, mach, thickness, model: str = "karman-tsien", ops=np,
                      factors: MachFactors | None = None):
    """Lift coefficient at ``mach`` of the incompressible ``cl0``: Prandtl-Glauert
    ``cl0 / beta``, or Karman-Tsien on a two-surface pressure model (module docstring): mean
    surface pressures ``Cp_0 = -2 t/c -+ cl0/2`` (thickness suction of an elliptic section on
    both sides, the loading split evenly), each corrected by :func:`karman_tsien_cp`,
    ``cl = Cp_lower - Cp_upper``. ``factors``: the :func:`mach_factors` of ``mach`` when
    already known."""
    f = mach_factors(mach, ops) if factors is None else factors
    if model == "prandtl-glauert":
        return cl0 / f.beta
    suction, half = -(THICKNESS_SUCTION * thickness), 0.5 * cl0
    return (karman_tsien_cp(suction + half, mach, ops, f)
            - karman_tsien_cp(suction - half, mach, ops, f))


def incompressible_lift(cl, mach, thickness, model: str = "karman-tsien", ops=np):
    """The inverse of :func:`compressible_lift` (Newton steps from the Prandtl-Glauert value,
    unrolled so that it also runs on CasADi symbols)."""
    beta = prandtl_glauert_beta(mach, ops)
    cl0 = cl * beta
    if model == "prandtl-glauert":
        return cl0
    for _ in range(INVERSE_STEPS):
        eps = 1e-6
        f = compressible_lift(cl0, mach, thickness, model, ops)
        slope = (compressible_lift(cl0 + eps, mach, thickness, model, ops) - f) / eps
        cl0 = cl0 + (cl - f) / slope
    return cl0


def stall_lift_limit(mach, thickness, kappa, ops=np, m=None):
    """XROTOR-like compressible stall limit ``cl_lim(M)`` of ``|cl|`` (module docstring);
    ``m``: ``min(M, MACH_VALID_MAX)`` when already known."""
    m = ops.fmin(mach, MACH_VALID_MAX) if m is None else m
    return ops.fmax(10.0 * (kappa - thickness - LOCK_DMACH + STALL_DMACH - m), 0.0)


def critical_mach(cl, thickness, kappa, ops=np, smoothing: float = 0.0):
    """Korn critical Mach ``kappa - t/c - |cl|/10 - (0.1/80)^(1/3)`` of an unswept section."""
    return kappa - thickness - 0.1 * _abs(cl, ops, smoothing) - LOCK_DMACH


def wave_drag(mach, mach_crit, ops=np, m=None):
    """Lock's law ``20 max(0, M - M_crit)^4`` (C3 in M); ``m``: ``min(M, MACH_VALID_MAX)``
    when already known."""
    excess = ops.fmax((ops.fmin(mach, MACH_VALID_MAX) if m is None else m) - mach_crit, 0.0)
    excess2 = excess * excess
    return LOCK_FACTOR * excess2 * excess2


def attached_weight(alpha, stall_min, stall_max, ops=np, smoothing: float = 0.0):
    """1 between the stall angles (the angles of the polar's minimum and maximum lift in its
    trusted range), fading linearly to 0 over :data:`STALL_FADE_RAD` beyond them: how much of
    the lift correction applies (smoothed corners when ``smoothing > 0``)."""
    if smoothing > 0:
        beyond = _smooth_max(stall_min - alpha, alpha - stall_max, ops, smoothing)
        frac = _smooth_max(beyond, 0.0, ops, smoothing) / STALL_FADE_RAD
        return 1.0 - (-_smooth_max(-frac, -1.0, ops, smoothing))
    beyond = ops.fmax(stall_min - alpha, alpha - stall_max)
    return 1.0 - ops.fmin(ops.fmax(beyond, 0.0) / STALL_FADE_RAD, 1.0)


@dataclass(frozen=True)
class ElementMach:
    """The angle-of-attack independent part of :func:`compressible` for elements at Mach
    numbers ``mach`` with section data ``section``: their :class:`MachFactors`, the stall
    lift limit and, for tables held at ``M_ref > 0``, the factors at ``M_ref``
    (:func:`element_mach_state`). Computed once per element and state by a solver that
    evaluates the polar many times."""

    mach: object
    section: SectionMach
    factors: MachFactors
    limit: object  # stall_lift_limit, Karman-Tsien model only (None for Prandtl-Glauert)
    ref: MachFactors | None  # factors at section.mach_ref, None where every M_ref is 0
    #: numpy Karman-Tsien only: the per-element constants of :func:`_karman_tsien_numpy`
    #: (7, ...): the thickness suction ``-2 t/c``, ``-cl_lim``, ``m - (kappa - t/c -
    #: (0.1/80)^(1/3))`` (``m - M_crit`` at zero lift), the factors ``beta``, ``kt_half``,
    #: ``beta_half`` and ``cl_lim`` (copies: one array holds all it reads); None: the
    #: general expressions
    terms: np.ndarray | None = None

    def take(self, index) -> ElementMach:
        """The elements ``index`` (numpy fancy index on flat arrays)."""
        return ElementMach(self.mach[index], self.section.take(index),
                           self.factors.take(index),
                           None if self.limit is None else self.limit[index],
                           None if self.ref is None else self.ref.take(index),
                           None if self.terms is None else self.terms[:, index])

    def take_terms(self, index) -> ElementMach:
        """The elements ``index`` for :func:`correction_of` alone: with :attr:`terms` and
        every ``M_ref`` 0, the numpy Karman-Tsien correction reads only the terms (one
        gather; the other fields None), else :meth:`take`."""
        if self.terms is None or self.ref is not None:
            return self.take(index)
        return ElementMach(None, None, None, None, None, self.terms[:, index])


def element_mach_state(mach, section: SectionMach, ops=np,
                       model: str = "karman-tsien") -> ElementMach:
    """:class:`ElementMach` of elements at ``mach`` with section data ``section``."""
    factors = mach_factors(mach, ops)
    limit = None
    if model != "prandtl-glauert":
        limit = stall_lift_limit(mach, section.thickness, section.kappa, ops, m=factors.m)
    ref = None
    if not (ops is np and not np.asarray(section.mach_ref).any()):  # Mach-0: nothing to remove
        ref = mach_factors(section.mach_ref, ops)
    terms = None
    if ops is np and limit is not None:  # (the limit's shape holds m's: it is made of m)
        terms = np.empty((7, *np.shape(limit)))
        terms[0] = -(THICKNESS_SUCTION * section.thickness)
        terms[1] = -limit
        terms[2] = factors.m - (section.kappa - section.thickness - LOCK_DMACH)
        terms[3], terms[4], terms[5] = factors.beta, factors.kt_half, factors.beta_half
        terms[6] = limit
    return ElementMach(mach, section, factors, limit, ref, terms)


def compressible(cl_ref, cd_ref, mach, section: SectionMach, ops=np,
                 smoothing: float = 0.0, model: str = "karman-tsien", stall=None):
    """``(cl, cd)`` at element Mach ``mach`` from the tabulated incompressible lift
    ``cl_ref`` (a table given at ``M_ref > 0`` is converted once when built,
    :func:`incompressible_lift`) and drag ``cd_ref`` at ``section.mach_ref`` (see the module
    docstring). ``stall = (alpha, alpha_clmin,
    alpha_clmax, cl_min, cl_max)``: the angle of attack and the table's stall angles and
    lift extremes (in its trusted range); the lift correction then fades out beyond the stall
    angles and the lift stays within ``[cl_min, cl_max]`` (neither grows with Mach, XROTOR's
    rule). Without it the whole correction applies. The same as :func:`compressible_at` of
    the :func:`element_mach_state`."""
    return compressible_at(cl_ref, cd_ref, element_mach_state(mach, section, ops, model), ops,
                           smoothing, model, stall)


def compressible_at(cl_ref, cd_ref, state: ElementMach, ops=np, smoothing: float = 0.0,
                    model: str = "karman-tsien", stall=None):
    """:func:`compressible` of elements whose angle-of-attack independent part ``state``
    (:func:`element_mach_state`, with the same ``model``) is already known."""
    if (state.terms is not None and ops is np and smoothing <= 0 and model == "karman-tsien"
            and stall is not None):
        return _karman_tsien_numpy(cl_ref, cd_ref, state, stall)
    mach, section, factors = state.mach, state.section, state.factors
    cl0 = cl_ref
    rise = compressible_lift(cl0, mach, section.thickness, model, ops, factors) - cl_ref
    if model == "prandtl-glauert":  # the former correction: the whole table scaled
        cl = cl_ref + rise
        crit = critical_mach(cl, section.thickness, section.kappa, ops, smoothing)
        ref = mach_factors(section.mach_ref, ops) if state.ref is None else state.ref
        cl_at_ref = compressible_lift(cl0, section.mach_ref, section.thickness, model, ops,
                                      ref)
        crit_ref = critical_mach(cl_at_ref, section.thickness, section.kappa, ops, smoothing)
        return cl, (cd_ref + wave_drag(mach, crit, ops, factors.m)
                    - wave_drag(section.mach_ref, crit_ref, ops, ref.m))
    limit = state.limit
    lo, hi = -limit, limit
    if stall is not None:
        alpha, a_min, a_max, cl_min, cl_max = stall
        rise = rise * attached_weight(alpha, a_min, a_max, ops, smoothing)
        lo = _smooth_max(lo, ops.fmin(cl_min, cl_ref), ops, smoothing) if smoothing > 0 \
            else ops.fmax(lo, ops.fmin(cl_min, cl_ref))
        hi = -_smooth_max(-hi, -ops.fmax(cl_max, cl_ref), ops, smoothing) if smoothing > 0 \
            else ops.fmin(hi, ops.fmax(cl_max, cl_ref))
    cl = cl_ref + rise
    if smoothing > 0:  # smooth clip of cl to [lo, hi]
        cl = -_smooth_max(-_smooth_max(cl, lo, ops, smoothing), -hi, ops, smoothing)
    else:
        cl = ops.fmin(ops.fmax(cl, lo), hi)
    crit = critical_mach(cl, section.thickness, section.kappa, ops, smoothing)
    cd = cd_ref + wave_drag(mach, crit, ops, factors.m)
    if state.ref is None:  # Mach-0 tables: no wave drag to remove
        return cl, cd
    cl_at_ref = compressible_lift(cl0, section.mach_ref, section.thickness, model, ops,
                                  state.ref)
    crit_ref = critical_mach(cl_at_ref, section.thickness, section.kappa, ops, smoothing)
    return cl, cd - wave_drag(section.mach_ref, crit_ref, ops, state.ref.m)


def correction_of(state: ElementMach, model: str = "karman-tsien"):
    """``(cl_ref, cd_ref, stall) -> (cl, cd)``: :func:`compressible_at` (numpy, no
    smoothing) of the elements of ``state`` bound once, its choice of expressions made
    here rather than on every call (the BEM inflow solve evaluates it ~10 times per
    element)."""
    if state.terms is not None and model == "karman-tsien":
        return lambda cl_ref, cd_ref, stall: _karman_tsien_numpy(cl_ref, cd_ref, state, stall)
    return lambda cl_ref, cd_ref, stall: compressible_at(cl_ref, cd_ref, state, model=model,
                                                         stall=stall)


#: arrays of at most this many elements: :func:`_karman_tsien_numpy` first checks whether a
#: part of its work changes nothing (one cheap comparison, worth it when a numpy call costs
#: its fixed overhead rather than its size)
SKIP_CHECK_MAX = 1024
#: constants of :func:`_karman_tsien_numpy` as 0-d arrays: an operation of an array with a
#: 0-d array skips the conversion of a Python float on every call (the same values, the
#: same bits; a third cheaper on a point's few dozen elements)
_HALF, _ZERO, _ONE, _TENTH = (np.array(x) for x in (0.5, 0.0, 1.0, 0.1))
_LOCK, _FADE = np.array(LOCK_FACTOR), np.array(STALL_FADE_RAD)


def _karman_tsien_numpy(cl_ref, cd_ref, state: ElementMach, stall):
    """:func:`compressible_at` for numpy, Karman-Tsien, no smoothing, with stall data: the
    same expressions (with :func:`attached_weight`'s) on the per-element constants
    ``state.terms`` (fewer numpy calls per evaluation: the BEM inflow solve evaluates it ~10
    times per element)."""
    suction, lo, excess0, beta, kt_half, beta_half, limit = state.terms
    half = _HALF * cl_ref
    lower, upper = suction + half, suction - half  # two-surface pressures Cp_0
    rise = (lower / np.maximum(beta + kt_half * lower, beta_half)
            - upper / np.maximum(beta + kt_half * upper, beta_half) - cl_ref)
    alpha, a_min, a_max, cl_min, cl_max = stall
    beyond = np.fmax(a_min - alpha, alpha - a_max)  # attached_weight
    # the weight is exactly 1 where beyond <= 0 or NaN: skipped on a few elements when it
    # is 1 everywhere (about half the calls of a point's inflow solve; the same bits)
    small = beyond.size <= SKIP_CHECK_MAX
    if not small or np.count_nonzero(beyond > _ZERO):
        rise *= _ONE - np.fmin(np.fmax(beyond, _ZERO) / _FADE, _ONE)
    lo = np.maximum(lo, np.minimum(cl_min, cl_ref))
    hi = np.minimum(limit, np.maximum(cl_max, cl_ref))
    cl = np.minimum(np.maximum(cl_ref + rise, lo), hi)
    excess = excess0 + _TENTH * np.abs(cl)  # m - M_crit (Korn), Lock's law beyond 0
    if small and np.count_nonzero(excess <= _ZERO) == excess.size:
        cd = cd_ref  # no wave drag anywhere: cd_ref + 0 (most calls of a point's solve)
    else:
        excess = np.maximum(excess, _ZERO)
        excess *= excess
        cd = cd_ref + _LOCK * (excess * excess)
    if state.ref is None:  # Mach-0 tables: no wave drag to remove
        return cl, cd
    section = state.section
    cl_at_ref = compressible_lift(cl_ref, section.mach_ref, section.thickness, "karman-tsien",
                                  np, state.ref)
    crit_ref = critical_mach(cl_at_ref, section.thickness, section.kappa, np)
    return cl, cd - wave_drag(section.mach_ref, crit_ref, np, state.ref.m)


def drag_divergence_mach(cl, thickness, kappa=KORN_KAPPA_CONVENTIONAL):
    """Korn drag-divergence Mach ``kappa - t/c - |cl|/10`` (for reports and tests)."""
    return kappa - np.asarray(thickness) - 0.1 * np.abs(cl)
