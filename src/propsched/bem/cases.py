"""Rotor problems as flat lists of cases (one design at one operating point each), with the
section polars of every case as a view on the parent table: the trim and minimum-power
searches work on the cases still iterating without copying polar tables."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from propsched.bem.types import Operating, Rotor
from propsched.compressibility import SectionMach, compressible
from propsched.polars import (
    ALPHA_GRID_RAD,
    ElementReynolds,
    level_trusted,
    level_values,
    lookup,
    stall_stats,
)
from propsched.reynolds import hermite_weights, locate


class CasePolars:
    """Section polars of K rotor cases as a view on a parent table (case k uses design row
    ``d[k]`` of a :class:`PolarTable` or any object with its ``cl, cd`` (D, S, n_alpha)
    arrays on the common grid and ``alpha_*`` (D, S) ranges), evaluated like the table:
    linear interpolation in alpha (and, for a Reynolds-dependent :class:`PolarTable`, Hermite
    in ln Re at the element Reynolds numbers ``re``), ``alpha`` of shape (..., K, P, S). Usable
    as a :class:`Rotor` polar; ``take`` selects cases and ``rows`` single elements, both
    without copying the tables. ``section_mach``: the Mach-correction data laid out like the
    offsets, or None (Mach-0 polars)."""

    def __init__(self, cl, cd, off, data_min, data_max, trusted_min, trusted_max,
                 section_mach: SectionMach | None = None, *, rows=None, log_re=None,
                 level_trusted=None, compressibility: str = "karman-tsien", stall=None):
        self._cl, self._cd, self._off = cl, cd, off  # flat tables, (K, 1, S) row offsets
        self._rows = rows  # packed rows of a PolarTable (polars.lookup), or None
        self.log_re = log_re
        self.level_trusted = level_trusted  # (K, S, L) pairs (min, max) of a Re table
        self.compressibility = compressibility
        self.stall = stall  # (4, K, S[, L]) stall angles and lift extremes, or None
        self.section_mach = section_mach
        self.alpha_data_min, self.alpha_data_max = data_min, data_max  # (K, S)
        self.alpha_trusted_min, self.alpha_trusted_max = trusted_min, trusted_max
        self._n = ALPHA_GRID_RAD.size
        self._a0 = float(ALPHA_GRID_RAD[0])
        self._inv = 1.0 / float(ALPHA_GRID_RAD[1] - ALPHA_GRID_RAD[0])

    @property
    def reynolds_dependent(self) -> bool:
        return self.log_re is not None

    @classmethod
    def from_table(cls, pol, d=None) -> CasePolars:
        """Cases ``d`` (design rows; default all) of a tabulated polar (see
        :func:`tabulated`)."""
        log_re = getattr(pol, "log_re", None)
        n_lev = 1 if log_re is None else log_re.size
        n_d, n_s = pol.cl.shape[0], pol.cl.shape[1]
        if d is None:
            d = np.arange(n_d)
        dp = d if n_d > 1 else np.zeros_like(d)
        off = ((dp[:, None] * n_s + np.arange(n_s)[None, :]) * (n_lev * pol.cl.shape[-1])
               )[:, None, :]

        def rows(x):
            return np.broadcast_to(np.asarray(x, dtype=float), (n_d, n_s))[dp]

        mach = getattr(pol, "section_mach", None)
        if mach is not None:
            mach = _map(mach, lambda a: rows(a)[:, None, :])
        packed = getattr(pol, "_rows", None)
        stall = getattr(pol, "stall", None)
        if stall is None and mach is not None:
            stall = stall_stats(pol.cl, np.broadcast_to(pol.alpha_trusted_min, (n_d, n_s)),
                                np.broadcast_to(pol.alpha_trusted_max, (n_d, n_s)))
        if stall is not None:
            stall = np.broadcast_to(stall, (4, n_d, *stall.shape[2:]))[:, dp]
        level = None
        if log_re is not None:
            level = (pol.level_trusted_min[dp], pol.level_trusted_max[dp])
        return cls(None if packed is not None else pol.cl.reshape(-1),
                   None if packed is not None else pol.cd.reshape(-1), off,
                   rows(pol.alpha_data_min), rows(pol.alpha_data_max),
                   rows(pol.alpha_trusted_min), rows(pol.alpha_trusted_max), mach, rows=packed,
                   log_re=log_re, level_trusted=level,
                   compressibility=getattr(pol, "compressibility", "karman-tsien"),
                   stall=stall)

    def _like(self, off, k, mach) -> CasePolars:
        level = None if self.level_trusted is None else tuple(a[k] for a in self.level_trusted)
        pick = (lambda a: a[k]) if k is not None else (lambda a: a)
        return CasePolars(self._cl, self._cd, off,
                          *(None if a is None else pick(a) for a in (
                              self.alpha_data_min, self.alpha_data_max,
                              self.alpha_trusted_min, self.alpha_trusted_max)),
                          mach, rows=self._rows, log_re=self.log_re, level_trusted=level,
                          compressibility=self.compressibility,
                          stall=None if self.stall is None or k is None else self.stall[:, k])

    def take(self, k) -> CasePolars:
        mach = None if self.section_mach is None else _map(self.section_mach, lambda a: a[k])
        return self._like(self._off[k], k, mach)

    def rows(self, k, s, re=None):
        """Flat elements (case k[i], section s[i]): ``alpha -> (cl, cd)`` (Mach 0) of alpha
        (..., n_elements), at the elements' Reynolds numbers ``re`` (n_elements,) for a
        Reynolds-dependent table."""
        off = self._off[k, 0, s]
        if self.log_re is None:
            return self.at(off)
        pos = locate(self.log_re, re)
        el = ElementReynolds(off + pos.j, np.stack(hermite_weights(pos)),
                             pos.in_range)
        return self.at(el.offsets, el)

    def element_offsets(self, shape) -> np.ndarray:
        """Flat table offsets of every element of a (K or 1, P, S) problem ``shape``."""
        return np.broadcast_to(self._off, shape).reshape(-1)

    def element_reynolds(self, shape, re_flat) -> ElementReynolds:
        """:class:`~propsched.polars.ElementReynolds` of the elements of ``shape`` at the
        flat Reynolds numbers ``re_flat``."""
        pos = locate(self.log_re, re_flat)
        return ElementReynolds(self.element_offsets(shape) + pos.j,
                               np.stack(hermite_weights(pos)), pos.in_range)

    def trusted_range(self, re=None):
        """Trusted alpha range ``(lo, hi)`` (K, P, S) at the element Reynolds numbers ``re``
        (a Re-less table: its (K, 1, S) range)."""
        if self.log_re is None or re is None:
            return self.alpha_trusted_min[:, None, :], self.alpha_trusted_max[:, None, :]
        lo, hi = self.level_trusted
        return level_trusted(self.log_re, lo[:, None], hi[:, None], re)

    def stall_data(self, re=None):
        """Stall angles and lift extremes (4 arrays (K, P, S)) at the element Reynolds numbers
        ``re`` (:func:`propsched.polars.stall_stats`)."""
        if self.log_re is None:
            return list(self.stall[:, :, None, :])
        return level_values(self.log_re, self.stall[:, :, None], re)

    def element_mach_data(self, shape) -> SectionMach | None:
        """The Mach-correction data of every element of a (K or 1, P, S) problem ``shape``,
        flat like :meth:`element_offsets` (None for Mach-0 polars)."""
        if self.section_mach is None:
            return None
        return _map(self.section_mach, lambda a: np.broadcast_to(a, shape).reshape(-1))

    def at(self, offsets, reynolds: ElementReynolds | None = None) -> CasePolars:
        """The polar of flat elements given by their table ``offsets`` (from
        :meth:`element_offsets`, or with ``reynolds`` its offsets): a (Mach-0) polar of alpha
        (..., n_elements)."""
        if reynolds is not None:
            rows, n_lev = self._rows, self.log_re.size
            return lambda alpha: lookup(rows, reynolds.offsets, alpha, reynolds.weights, n_lev)
        return CasePolars(self._cl, self._cd, offsets, None, None, None, None, rows=self._rows,
                          compressibility=self.compressibility)

    def __call__(self, alpha, mach=None, re=None):
        if self.log_re is not None:
            if re is None:
                raise ValueError("a Reynolds-dependent polar needs the element Re")
            shape = np.broadcast_shapes(np.shape(alpha), np.shape(re), self._off.shape)
            el = self.element_reynolds(shape, np.broadcast_to(re, shape).reshape(-1))
            off = el.offsets.reshape(shape)
            cl, cd = lookup(self._rows, off, alpha, el.weights.reshape(4, *shape),
                            self.log_re.size)
        elif self._rows is not None:
            cl, cd = lookup(self._rows, self._off, alpha)
        else:
            x = np.clip((np.asarray(alpha) - self._a0) * self._inv, 0.0, self._n - 1.000001)
            i = x.astype(np.intp)
            frac = x - i
            k = self._off + i
            cl0, cd0 = self._cl[k], self._cd[k]
            cl, cd = cl0 + frac * (self._cl[k + 1] - cl0), cd0 + frac * (self._cd[k + 1] - cd0)
        if mach is None or self.section_mach is None:
            return cl, cd
        stall = None if self.stall is None else (alpha, *self.stall_data(re))
        return compressible(cl, cd, mach, self.section_mach, model=self.compressibility,
                            stall=stall)


def _map(mach: SectionMach, index) -> SectionMach:
    """``index`` applied to each per-section array of ``mach``."""
    return SectionMach(index(mach.thickness), index(mach.kappa), index(mach.mach_ref))


def tabulated(pol) -> bool:
    """A polar the fast path can index: a :class:`PolarTable` (or any object with its
    ``cl, cd`` (D or 1, S, n_alpha) arrays on the common grid and ``alpha_*`` (D or 1, S)
    arrays), or a :class:`CasePolars`."""
    if isinstance(pol, CasePolars):
        return True
    cl = getattr(pol, "cl", None)
    n_dim = 3 if getattr(pol, "log_re", None) is None else 4
    return (isinstance(cl, np.ndarray) and cl.ndim == n_dim and cl.flags.c_contiguous
            and all(hasattr(pol, k) for k in ("cd", "alpha_data_min", "alpha_data_max",
                                              "alpha_trusted_min", "alpha_trusted_max")))


@dataclass(frozen=True)
class Cases:
    """K rotor cases, each one design at one operating point: a (K, 1, S) rotor with a
    :class:`CasePolars` and (K, 1) operating points."""

    rotor: Rotor
    op: Operating

    @classmethod
    def build(cls, rotor: Rotor, op: Operating) -> Cases | None:
        """All (design, point) pairs of a (D, P) problem, design-major; None unless the
        rotor polar is a (D or 1, S, n) :class:`PolarTable`."""
        pol = rotor.polars
        if not tabulated(pol):
            return None
        shape = np.broadcast_shapes(op.velocity.shape, (rotor.r.shape[0], 1))
        d, m = (x.ravel() for x in np.indices(shape))
        n_d = rotor.r.shape[0]

        def rows(x):
            return np.broadcast_to(x, (n_d, *x.shape[1:]))[d]

        if isinstance(pol, CasePolars):
            case_pol = pol.take(d if pol._off.shape[0] > 1 else np.zeros_like(d))
        else:
            case_pol = CasePolars.from_table(pol, d)
        rot = Rotor(rows(rotor.r), rows(rotor.dr), rows(rotor.chord), rows(rotor.twist),
                    rows(rotor.blades), rows(rotor.r_tip), rows(rotor.r_hub), case_pol)

        def pts(x):
            return np.broadcast_to(x, shape)[d, m][:, None]

        return cls(rot, Operating(pts(op.velocity), pts(op.omega), pts(op.rho),
                                  pts(op.speed_of_sound), pts(op.nu)))

    @property
    def n(self) -> int:
        return self.rotor.r.shape[0]

    def take(self, k) -> Cases:
        r = self.rotor
        o = self.op
        return Cases(Rotor(r.r[k], r.dr[k], r.chord[k], r.twist[k], r.blades[k], r.r_tip[k],
                            r.r_hub[k], r.polars.take(k)),
                      Operating(o.velocity[k], o.omega[k], o.rho[k], o.speed_of_sound[k],
                                o.nu[k]))

    def with_omega(self, omega) -> Cases:
        o = self.op
        return Cases(self.rotor, Operating(o.velocity, np.reshape(omega, (-1, 1)), o.rho,
                                            o.speed_of_sound, o.nu))
