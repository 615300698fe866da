"""Rotor problems as flat lists of cases (one design at one operating point each), with the
section polars of every case as a view on the parent table: the trim and minimum-power
searches work on the cases still iterating without copying polar tables."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from propsched.bem.types import Operating, Rotor
from propsched.compressibility import SectionMach
from propsched.polars import (
    ElementReynolds,
    PolarArrays,
    PolarTable,
    TableRows,
    TabulatedPolars,
    mix_weights,
    stall_stats,
)
from propsched.reynolds import locate


class CasePolars(TabulatedPolars):
    """Section polars of K rotor cases as a view on a parent table (case k uses design row
    ``d[k]`` of a :class:`PolarTable`, or of Re-less :class:`~propsched.polars.PolarArrays`
    (D, S, n_alpha)), evaluated by the same model and kernel
    (:class:`~propsched.polars.TabulatedPolars`), ``alpha`` of shape (..., K, P, S). Usable
    as a :class:`Rotor` polar; ``take`` selects cases and ``rows`` single elements, both
    without copying the tables. ``section_mach``: the Mach-correction data laid out like the
    offsets (K, 1, S), or None (Mach-0 polars)."""

    def __init__(self, table: TableRows, offset, data_min, data_max, trusted_min, trusted_max,
                 section_mach: SectionMach | None = None, *, log_re=None,
                 level_trusted=None, compressibility: str = "karman-tsien", stall=None):
        self._table, self._offset = table, offset  # parent rows, (K, 1, S) row offsets
        self.log_re = log_re
        if level_trusted is not None:  # (K, S, L) each, of a Re table
            self.level_trusted_min, self.level_trusted_max = level_trusted
        self.compressibility = compressibility
        self.stall = stall  # (4, K, S[, L]) stall angles and lift extremes, or None
        self.section_mach = self._mach = section_mach
        self.alpha_data_min, self.alpha_data_max = data_min, data_max  # (K, S)
        self.alpha_trusted_min, self.alpha_trusted_max = trusted_min, trusted_max

    @classmethod
    def from_table(cls, pol: PolarTable | PolarArrays, d=None) -> CasePolars:
        """Cases ``d`` (design rows; default all) of a :class:`PolarTable` (its rows shared)
        or of Re-less plain arrays (read in place: no packing)."""
        table = isinstance(pol, PolarTable)
        log_re = pol.log_re if table else None
        n_lev = 1 if log_re is None else log_re.size
        n_d, n_s = pol.cl.shape[0], pol.cl.shape[1]
        if d is None:
            d = np.arange(n_d)
        dp = d if n_d > 1 else np.zeros_like(d)
        off = ((dp[:, None] * n_s + np.arange(n_s)[None, :]) * (n_lev * pol.cl.shape[-1])
               )[:, None, :]
        if table and pol.level_start is not None:  # a window of levels per design row
            off = pol.case_offsets(dp)

        def rows(x):
            return np.broadcast_to(np.asarray(x, dtype=float), (n_d, n_s))[dp]

        mach = pol.section_mach
        if mach is not None:
            mach = _map(mach, lambda a: rows(a)[:, None, :])
        stall = pol.stall if table else None
        if stall is None and mach is not None:
            stall = stall_stats(pol.cl, np.broadcast_to(pol.alpha_trusted_min, (n_d, n_s)),
                                np.broadcast_to(pol.alpha_trusted_max, (n_d, n_s)))
        if stall is not None:
            stall = np.broadcast_to(stall, (4, n_d, *stall.shape[2:]))[:, dp]
        level = None
        if log_re is not None:
            level = (pol.level_trusted_min[dp], pol.level_trusted_max[dp])
        storage = pol._table if table else TableRows(plain=(pol.cl.reshape(-1),
                                                            pol.cd.reshape(-1)))
        return cls(storage, off, rows(pol.alpha_data_min), rows(pol.alpha_data_max),
                   rows(pol.alpha_trusted_min), rows(pol.alpha_trusted_max), mach,
                   log_re=log_re, level_trusted=level, compressibility=pol.compressibility,
                   stall=stall)

    def take(self, k) -> CasePolars:
        mach = None if self.section_mach is None else _map(self.section_mach, lambda a: a[k])
        level = None if self.log_re is None else (self.level_trusted_min[k],
                                                   self.level_trusted_max[k])
        return CasePolars(self._table, self._offset[k],
                          *(a[k] for a in (self.alpha_data_min, self.alpha_data_max,
                                           self.alpha_trusted_min, self.alpha_trusted_max)),
                          mach, log_re=self.log_re, level_trusted=level,
                          compressibility=self.compressibility,
                          stall=None if self.stall is None else self.stall[:, k])

    def rows(self, k, s, re=None):
        """Flat elements (case k[i], section s[i]): ``alpha -> (cl, cd)`` (Mach 0) of alpha
        (..., n_elements), at the elements' Reynolds numbers ``re`` (n_elements,) for a
        Reynolds-dependent table."""
        off = self._offset[k, 0, s]
        if self.log_re is None:
            return self.at(off)
        pos = locate(self.log_re, re)
        lower = off + pos.j
        self._table.check_window(lower)
        el = ElementReynolds(lower, mix_weights(pos), pos.in_range)
        return self.at(el.offsets, el)


def _map(mach: SectionMach, index) -> SectionMach:
    """``index`` applied to each per-section array of ``mach``."""
    return SectionMach(index(mach.thickness), index(mach.kappa), index(mach.mach_ref))


def tabulated(pol) -> bool:
    """A polar the fast paths can index: a :class:`~propsched.polars.TabulatedPolars` (a
    :class:`PolarTable` or a :class:`CasePolars`)."""
    return isinstance(pol, TabulatedPolars)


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
            case_pol = pol.take(d if pol._offset.shape[0] > 1 else np.zeros_like(d))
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
