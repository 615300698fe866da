"""Smooth section polars for the mission NLP: least-squares cubic B-splines of the tabulated
blended polars, and their use inside CasADi expressions.

The numpy BEM evaluates each section's polar by linear interpolation of its table on the common
0.5 deg grid (:class:`propsched.polars.PolarTable`), which has a kink at every grid point; a
Newton-type NLP solver needs C2 functions. :class:`SmoothPolars` fits, per section, a uniform
cubic B-spline with 1 deg knot spacing over -60..60 deg to the table (weighted least squares with
a small curvature penalty), i.e. a C2 approximation of the same data. At 1 deg spacing the rotor
power and thrust computed with the spline polars differ from the tabulated ones by < 0.2 %
(measured on the paper's airfoils; 2 deg spacing gave up to 0.7 %).

How the spline enters the CasADi graph: the NLP needs the polar's value and its first and
second derivatives at the current iterate, nothing else. :meth:`SmoothPolars.local_model` returns
a callable ``alpha -> (cl, cd)`` that is the second-order Taylor model of the spline about a
numeric expansion point ``a0``::

    cl(alpha) = cl(a0) + cl'(a0) (alpha - a0) + 1/2 cl''(a0) (alpha - a0)^2

with ``a0`` and the six coefficients as symbolic inputs. Evaluated at ``alpha = a0`` (the NLP sets
``a0`` to the current alpha at every evaluation) its value, gradient and Hessian are exactly those
of the spline, so the BEM expressions and their exact derivatives come out of CasADi's AD while
the spline itself is evaluated in vectorised numpy (:meth:`SmoothPolars.evaluate`). This keeps
the symbolic per-section function tiny (about 150 instructions) whatever the table size.

Reynolds number: for a Reynolds-dependent table (:mod:`propsched.reynolds`) the local model is
the second-order Taylor model in ``(alpha, x = ln Re)`` of the Hermite mix of the level splines,
with ``x`` the element's ``ln(c sqrt(V^2 + (Omega r)^2) / nu)`` inside the CasADi graph (a
function of the rpm unknown); its derivatives in ``x`` are zero where ``Re`` is clamped to the
database's range.

Compressibility: the spline holds the table's reference-Mach polar; the Mach correction of
:mod:`propsched.compressibility` (Prandtl-Glauert lift, Korn/Lock drag rise) is applied on top of
the local model inside the CasADi graph (:meth:`SmoothPolars.local_model_mach`), so the NLP's
polar is a smooth function of alpha and of the element Mach number, and its exact derivatives in
both come from AD. The stall angles and lift extremes that bound that correction depend on the
element Re (linear in ln Re between levels, :func:`propsched.polars.level_values`); they enter
the graph with their ln-Re slopes (:meth:`SmoothPolars.stall_model`) like the trusted range, so
the derivatives in the rpm include their change (without the slopes the tip sections' residual
was 3.8e-5 relative off its finite difference in the rpm).
"""

from __future__ import annotations

import math

import numpy as np

from propsched.compressibility import SectionMach, compressible
from propsched.polars import ALPHA_GRID_RAD, PolarTable, level_trusted, level_values
from propsched.reynolds import hermite_weights, locate, pchip_slopes

#: Knot spacing of the smoothing splines [rad].
KNOT_SPACING_RAD = math.radians(1.0)
#: Curvature penalty of the least-squares fit (relative to the data term).
RIDGE = 1e-6
#: Names of the per-instance polar-model inputs, in order: the expansion point (alpha, ln Re)
#: and the value, first and second derivatives of cl and cd there
MODEL_FIELDS = ("a0", "cl0", "cl1", "cl2", "cd0", "cd1", "cd2",
                "x0", "clx", "clax", "clxx", "cdx", "cdax", "cdxx")
#: the trusted alpha range at the expansion point and its slopes in ln Re (Reynolds-dependent
#: builds: the NLP's per-section unknown is the position in that range)
TRUSTED_FIELDS = ("tlo", "tlo_x", "thi", "thi_x")


def _basis(t: np.ndarray):
    """Uniform cubic B-spline basis values and first/second derivatives at ``t`` in [0, 1]
    (rows = the 4 basis functions of the interval)."""
    t2, t3 = t * t, t * t * t
    omt = 1.0 - t
    b = np.stack([omt**3, 3 * t3 - 6 * t2 + 4, -3 * t3 + 3 * t2 + 3 * t + 1, t3]) / 6.0
    d1 = np.stack([-0.5 * omt**2, 1.5 * t2 - 2 * t, -1.5 * t2 + t + 0.5, 0.5 * t2])
    d2 = np.stack([omt, 3 * t - 2, -3 * t + 1, t])
    return b, d1, d2


def _mix(splines, w):
    """``sum_q w_q splines_q`` for cl and for cd at once: the Hermite mix
    (:mod:`propsched.reynolds`) of one alpha derivative ``splines`` (8, ...) of the splines of
    levels j, j+1 and of their ln-Re slopes (cl's four, then cd's) with the weights ``w``
    (4 arrays (...)); returns (2, ...). The sum runs over q in order, from 0.0 as Python's
    ``sum`` did (the same float operations, the same signed zeros)."""
    parts = splines.reshape(2, 4, *splines.shape[1:])
    return 0.0 + np.sum(parts * np.stack(w), axis=1)


class SmoothPolars:
    """The NLP's counterpart of the one tabulated polar model
    (:class:`propsched.polars.TabulatedPolars`, kernel :func:`propsched.polars.lookup`): the
    same table data, the same Hermite rule in ln Re with the same PCHIP level slopes, the same
    trusted range and stall data (linear in ln Re) and the same Mach correction
    (:func:`propsched.compressibility.compressible`), with the linear interpolation in alpha
    replaced by a C2 spline fit (module docstring).

    Per-section C2 cubic B-spline fits of a :class:`PolarTable` (one design, S sections),
    for a Reynolds-dependent table one fit per section and Re level of the polar and of its
    ln-Re slopes (the Hermite data of :mod:`propsched.reynolds`), so the NLP's polar is the
    same Hermite mix in ln Re of spline polars: C2 in alpha, C1 in ln Re.

    ``coef_*`` have shape (S * L, K + 3) (row ``s L + l``) for K knot intervals of width ``h``
    starting at ``alpha0``; outside [alpha0, alpha0 + K h] the polar is held at its end values
    (derivatives zero), like the table.
    """

    def __init__(self, table: PolarTable, spacing_rad: float = KNOT_SPACING_RAD,
                 ridge: float = RIDGE):
        cl = np.asarray(table.cl, dtype=float)
        cd = np.asarray(table.cd, dtype=float)
        self.log_re = table.log_re
        n_lev = 1 if self.log_re is None else self.log_re.size
        if cl.ndim == (3 if self.log_re is None else 4):  # stacked (1, S, [L,] n) tables
            if cl.shape[0] != 1:
                raise ValueError("SmoothPolars takes the polars of one propeller")
            cl, cd = cl[0], cd[0]
        self.n_sections = cl.shape[0]
        self.n_levels = n_lev
        self.compressibility = table.compressibility
        lo, hi = float(ALPHA_GRID_RAD[0]), float(ALPHA_GRID_RAD[-1])
        self.n_int = round((hi - lo) / spacing_rad)
        self.h = (hi - lo) / self.n_int
        self.alpha0 = lo
        S = self.n_sections
        self.alpha_trusted_min = np.ravel(table.alpha_trusted_min).astype(float)[-S:]
        self.alpha_trusted_max = np.ravel(table.alpha_trusted_max).astype(float)[-S:]
        self.alpha_data_min = np.broadcast_to(np.ravel(table.alpha_data_min), (S,)).astype(float)
        self.alpha_data_max = np.broadcast_to(np.ravel(table.alpha_data_max), (S,)).astype(float)
        self.level_trusted_min = self.level_trusted_max = None
        if self.log_re is not None:
            self.level_trusted_min = np.asarray(table.level_trusted_min).reshape(S, n_lev)
            self.level_trusted_max = np.asarray(table.level_trusted_max).reshape(S, n_lev)
        #: (4, S[, L]) stall angles and lift extremes of the table (Mach correction)
        self.stall = np.asarray(table.stall).reshape(4, S, *([n_lev] if self.log_re is not None
                                                              else []))
        mach = table.section_mach
        #: per-section Mach-correction data (S,) arrays, or None (Mach-0 polars)
        self.section_mach = None if mach is None else SectionMach(
            *(np.broadcast_to(np.asarray(a, dtype=float), (S,)).copy()
              for a in (mach.thickness, mach.kappa, mach.mach_ref)))
        design = self._design_matrix(ALPHA_GRID_RAD)  # (n_alpha, K + 3)
        n_coef = design.shape[1]
        d2 = np.diff(np.eye(n_coef), 2, axis=0)  # second differences of the coefficients
        lhs = design.T @ design + ridge * design.shape[0] * (d2.T @ d2)
        tables = [cl.reshape(S * n_lev, -1), cd.reshape(S * n_lev, -1)]
        if self.log_re is not None:
            tables += [pchip_slopes(self.log_re, cl, -2).reshape(S * n_lev, -1),
                       pchip_slopes(self.log_re, cd, -2).reshape(S * n_lev, -1)]
        rhs = design.T @ np.concatenate(tables).T  # (n_coef, n_tables * S * L)
        #: every fit's coefficients in one table (``coef_*`` are views of its row blocks:
        #: cl, cd[, their ln-Re slopes]): :meth:`_evaluate` gathers its splines in one take
        self._coef_all = np.ascontiguousarray(np.linalg.solve(lhs, rhs).T)
        rows = S * n_lev
        self.coef_cl, self.coef_cd = self._coef_all[:rows], self._coef_all[rows:2 * rows]
        self.coef_mcl = self.coef_mcd = None
        self._trusted_levels = None  # (2, S, L) per-level trusted range (:meth:`trusted_model`)
        if self.log_re is not None:
            self.coef_mcl = self._coef_all[2 * rows:3 * rows]
            self.coef_mcd = self._coef_all[3 * rows:]
            self._trusted_levels = np.stack((self.level_trusted_min, self.level_trusted_max))

    @property
    def reynolds_dependent(self) -> bool:
        return self.log_re is not None

    def _locate(self, alpha: np.ndarray):
        u = (np.asarray(alpha, dtype=float) - self.alpha0) / self.h
        inside = (u >= 0.0) & (u <= self.n_int)
        u = np.clip(u, 0.0, self.n_int)
        j = np.minimum(u.astype(np.intp), self.n_int - 1)
        return j, u - j, inside

    def _design_matrix(self, alpha: np.ndarray) -> np.ndarray:
        j, t, _ = self._locate(alpha)
        b, _, _ = _basis(t)
        out = np.zeros((alpha.size, self.n_int + 3))
        rows = np.arange(alpha.size)
        for m in range(4):
            out[rows, j + m] = b[m]
        return out

    def _splines(self, rows, alpha, derivatives: int):
        """Values (and alpha derivatives) at ``alpha`` (...) of the splines of rows ``rows``
        (P, ...) of :attr:`_coef_all`: ``(val,)`` or ``(val, d/dalpha, d2/dalpha2)``, each
        (P, ...) (the knot interval and the basis at ``alpha`` computed once for all P)."""
        j, t, inside = self._locate(alpha)
        b, d1, d2 = _basis(t)
        cols = np.stack([j + m for m in range(4)])
        c = self._coef_all.ravel().take(rows[:, None] * self._coef_all.shape[1] + cols)
        val = np.sum(c * b, axis=1)  # (P, 4, ...) -> (P, ...)
        if derivatives == 0:
            return (val,)
        g1 = np.where(inside, np.sum(c * d1, axis=1) / self.h, 0.0)
        g2 = np.where(inside, np.sum(c * d2, axis=1) / self.h**2, 0.0)
        return val, g1, g2

    def evaluate(self, alpha, derivatives: int = 0, re=None):
        """Spline polars at ``alpha`` [rad], shape (..., S) (last axis = section), at the
        element Reynolds numbers ``re`` (same shape) for a Reynolds-dependent table.

        Returns ``(cl, cd)`` for ``derivatives = 0``, or
        ``(cl, cl', cl'', cd, cd', cd'')`` (per radian) for ``derivatives = 2``.
        """
        full = self._evaluate(alpha, re, derivatives)
        if derivatives == 0:
            return full[0], full[1]
        return full[:6]

    def _evaluate(self, alpha, re, derivatives: int, pos=None):
        """(cl, [cl_a, cl_aa,] cd, [...]) and with derivatives also the ln-Re ones
        ``(clx, clax, clxx, cdx, cdax, cdxx)`` (zeros for a Re-less table); ``pos``:
        :func:`~propsched.reynolds.locate` of ``re`` when already known."""
        alpha = np.asarray(alpha, dtype=float)
        sec = np.broadcast_to(np.arange(self.n_sections), alpha.shape)
        if self.log_re is None:
            # rows of coef_cl, then of coef_cd
            sp = self._splines(np.stack((sec, sec + self.n_sections)), alpha, derivatives)
            if derivatives == 0:
                return sp[0][0], sp[0][1]
            zero = np.zeros_like(alpha)
            return (sp[0][0], sp[1][0], sp[2][0], sp[0][1], sp[1][1], sp[2][1],
                    zero, zero, zero, zero, zero, zero)
        if re is None:
            raise ValueError("a Reynolds-dependent smooth polar needs the element Re")
        if pos is None:
            pos = locate(self.log_re, np.broadcast_to(re, alpha.shape))
        row = sec * self.n_levels + pos.j
        # levels j, j+1 and their ln-Re slopes, of cl then cd (blocks of :attr:`_coef_all`:
        # cl, cd, cl slope, cd slope)
        R = self.n_sections * self.n_levels
        sp = self._splines(np.stack([row + (block * R + nxt) for block in (0, 2, 1, 3)
                                     for nxt in (0, 1)]), alpha, derivatives)
        w = hermite_weights(pos)
        if derivatives:
            w1, w2 = hermite_weights(pos, 1), hermite_weights(pos, 2)
        if derivatives == 0:
            cl, cd = _mix(sp[0], w)
            return cl, np.maximum(cd, 1e-6)
        # (cl, cd) of: the value, d/dalpha, d2/dalpha2, d/dx, d2/dalpha dx, d2/dx2
        (cl, cd), (cla, cda), (claa, cdaa), (clx, cdx), (clax, cdax), (clxx, cdxx) = (
            _mix(sp[k], wk) for k, wk in ((0, w), (1, w), (2, w), (0, w1), (1, w1), (0, w2)))
        return cl, cla, claa, cd, cda, cdaa, clx, clax, clxx, cdx, cdax, cdxx

    def model_inputs(self, alpha, re=None, pos=None) -> np.ndarray:
        """Rows ``MODEL_FIELDS`` (14, ...) of the local quadratic model about ``alpha`` (and
        ``ln re``, clamped to the levels, for a Reynolds-dependent table; ``pos``:
        :func:`~propsched.reynolds.locate` of ``re`` when already known)."""
        alpha = np.asarray(alpha, dtype=float)
        d = self._evaluate(alpha, re, 2, pos)
        if self.log_re is None:
            x0 = np.zeros_like(alpha)
        else:
            x0 = np.clip(np.log(np.broadcast_to(re, alpha.shape)), self.log_re[0],
                         self.log_re[-1])
        return np.stack((alpha, *d[:6], x0, *d[6:]))

    def stall_data(self, re=None):
        """Stall angles and lift extremes (4 arrays (..., S)) at the element Reynolds numbers
        ``re`` (..., S) (a Re-less table: its (S,) arrays)."""
        if self.log_re is None:
            return list(self.stall)
        return level_values(self.log_re, self.stall, re)

    def _linear_model(self, per_level, re, pos=None):
        """Values at the element Reynolds numbers ``re`` (..., S) of per-level data
        ``per_level`` (k, S, L) (linear in ``ln Re`` between levels,
        :func:`propsched.polars.level_values`) and their slopes in ``ln Re`` (zero where
        clamped): ``(v_0, v_0x, v_1, v_1x, ...)``; within a level interval ``v + v_x (x - x0)``
        is exact. ``pos``: :func:`~propsched.reynolds.locate` of ``re`` when already known.
        All k in two gathers (each section's own row, at levels j and j + 1)."""
        if pos is None:
            pos = locate(self.log_re, re)
        sec = np.arange(self.n_sections)
        a, b = per_level[:, sec, pos.j], per_level[:, sec, pos.j + 1]  # (k, ..., S)
        d = b - a
        values, slopes = a + pos.t * d, np.where(pos.in_range, d / pos.h, 0.0)
        return tuple(v for pair in zip(values, slopes, strict=True) for v in pair)

    def stall_model(self, re, pos=None):
        """:meth:`stall_data` at the element Reynolds numbers ``re`` (..., S) of a
        Reynolds-dependent table with the slopes in ``ln Re``, interleaved as
        :meth:`_linear_model` returns them (``STALL_FIELDS`` order, each followed by its
        slope): the NLP's stall data follow the element Re through the rpm unknown."""
        return self._linear_model(self.stall, re, pos)

    def trusted_model(self, re, pos=None):
        """Trusted range at the element Reynolds numbers ``re`` (..., S) and its slopes in
        ``ln Re`` (zero where clamped): ``(lo, lo_x, hi, hi_x)``; the range is linear in ln Re
        between levels, so ``lo + lo_x (x - x0)`` is exact within the interval."""
        return self._linear_model(self._trusted_levels, re, pos)

    def trusted_over(self, re_lo, re_hi):
        """Trusted alpha range ``(lo, hi)`` (..., S) valid at every Reynolds number between
        ``re_lo`` and ``re_hi`` (..., S): the intersection of the linear-in-ln-Re range over
        that interval (its extremes lie at the interval ends or at levels inside it); the
        section range of a Re-less table."""
        if self.log_re is None:
            shape = np.broadcast_shapes(np.shape(re_lo), (self.n_sections,))
            return (np.broadcast_to(self.alpha_trusted_min, shape).copy(),
                    np.broadcast_to(self.alpha_trusted_max, shape).copy())
        lo_end, hi_end = (level_trusted(self.log_re, self.level_trusted_min,
                                        self.level_trusted_max, r) for r in (re_lo, re_hi))
        tmin, tmax = np.maximum(lo_end[0], hi_end[0]), np.minimum(lo_end[1], hi_end[1])
        x_lo, x_hi = np.log(np.minimum(re_lo, re_hi)), np.log(np.maximum(re_lo, re_hi))
        for k, x in enumerate(self.log_re):
            inside = (x > x_lo) & (x < x_hi)
            tmin = np.where(inside, np.maximum(tmin, self.level_trusted_min[:, k]), tmin)
            tmax = np.where(inside, np.minimum(tmax, self.level_trusted_max[:, k]), tmax)
        return tmin, tmax

    @staticmethod
    def local_model(a0, cl0, cl1, cl2, cd0, cd1, cd2, x0=0.0, clx=0.0, clax=0.0, clxx=0.0,
                    cdx=0.0, cdax=0.0, cdxx=0.0, x=None):
        """``alpha -> (cl, cd)``: second-order Taylor model of the spline about ``a0`` (and
        about ``x0 = ln Re`` when the element's ``x = ln Re`` is given; works on numbers,
        numpy arrays and CasADi symbols alike)."""

        def polar(alpha):
            da = alpha - a0
            cl = cl0 + da * (cl1 + 0.5 * da * cl2)
            cd = cd0 + da * (cd1 + 0.5 * da * cd2)
            if x is not None:
                dx = x - x0
                cl = cl + dx * (clx + da * clax + 0.5 * dx * clxx)
                cd = cd + dx * (cdx + da * cdax + 0.5 * dx * cdxx)
            return cl, cd

        return polar

    @staticmethod
    def local_model_mach(*model, thickness, kappa, mach_ref, stall, ops, smoothing: float,
                         x=None, compressibility: str = "karman-tsien"):
        """``(alpha, mach) -> (cl, cd)``: :meth:`local_model` corrected to the element Mach
        number (:func:`propsched.compressibility.compressible`, ``|cl|``, the stall fade and
        the lift limits smoothed by ``smoothing``; ``stall``: the element's stall angles and
        lift extremes, numbers or, for a Reynolds-dependent build, expressions in the element's
        ``ln Re`` (:meth:`stall_model`: linear about the expansion point, exact within a level
        interval), so that their change with the rpm is in the derivatives)."""
        local = SmoothPolars.local_model(*model, x=x)
        section = SectionMach(thickness, kappa, mach_ref)

        def polar(alpha, mach):
            cl, cd = local(alpha)
            return compressible(cl, cd, mach, section, ops, smoothing, model=compressibility,
                                stall=(alpha, *stall))

        return polar

    def as_table(self) -> SmoothPolarTable:
        """A :class:`PolarTable` stand-in whose ``__call__`` evaluates the splines, so the numpy
        BEM (:func:`propsched.bem.analyze`) can run on exactly the NLP's polars."""
        return SmoothPolarTable(self)


class SmoothPolarTable:
    """The spline polars as a :class:`propsched.polars.RotorPolar` (one design, S sections):
    a callable ``(alpha, mach=None, re=None) -> (cl, cd)`` with the table's ``alpha_*``
    ranges, so the numpy BEM runs on exactly the NLP's polars."""

    def __init__(self, smooth: SmoothPolars):
        s = smooth
        self.smooth = smooth
        self.section_mach = s.section_mach
        self.compressibility = s.compressibility
        self.log_re = s.log_re
        self.alpha_data_min, self.alpha_data_max = s.alpha_data_min[None], s.alpha_data_max[None]
        self.alpha_trusted_min = s.alpha_trusted_min[None]
        self.alpha_trusted_max = s.alpha_trusted_max[None]
        if s.log_re is not None:
            self.level_trusted_min = s.level_trusted_min[None]
            self.level_trusted_max = s.level_trusted_max[None]

    @property
    def reynolds_dependent(self) -> bool:
        return self.log_re is not None

    def trusted_range(self, re=None):
        if self.log_re is None or re is None:
            return self.alpha_trusted_min[:, None, :], self.alpha_trusted_max[:, None, :]
        return level_trusted(self.log_re, self.level_trusted_min[:, None],
                             self.level_trusted_max[:, None], re)

    def __call__(self, alpha, mach=None, re=None):
        cl, cd = self.smooth.evaluate(alpha, re=re)
        if mach is None or self.smooth.section_mach is None:
            return cl, cd
        return compressible(cl, cd, mach, self.smooth.section_mach, model=self.compressibility,
                            stall=(alpha, *self.smooth.stall_data(re)))
