"""Blade-level pieces of the design problem (:mod:`propsched.design.problem`): the blended
section polars of a batch of designs, the paper's chord peak() check made precise, and the
Reynolds cells of the polar database."""

from __future__ import annotations

import copy

import numpy as np

from propsched.bem import CasePolars

#: peak(): allowed non-unimodal chord variation and step size, fractions of max chord
PEAK_VARIATION_TOL = 0.02
PEAK_JUMP_TOL = 0.05


class SectionPolars:
    """Blended section polars of a batch: (N, S, n_alpha) tables on the common alpha grid
    with (N, S) data and trusted ranges. Evaluated (``__call__``, ``cases``) through
    :class:`propsched.bem.CasePolars` views, which cost nothing to build, where a
    :class:`propsched.polars.PolarTable` would build a gather layout of the whole batch."""

    def __init__(self, cl, cd, alpha_data_min, alpha_data_max, alpha_trusted_min,
                 alpha_trusted_max, section_mach=None, compressibility="karman-tsien"):
        self.cl = np.ascontiguousarray(cl, dtype=float)
        self.cd = np.ascontiguousarray(cd, dtype=float)
        self.alpha_data_min, self.alpha_data_max = alpha_data_min, alpha_data_max
        self.alpha_trusted_min, self.alpha_trusted_max = alpha_trusted_min, alpha_trusted_max
        self.section_mach = section_mach  # (N, S) SectionMach arrays, None: Mach-0 polars
        self.compressibility = compressibility  # the Mach-correction model
        self._all = CasePolars.from_table(self)

    def __call__(self, alpha, mach=None):
        """``alpha`` (N, P, S) or (..., N, P, S) [, element Mach of the same shape] ->
        (cl, cd)."""
        return self._all(alpha, mach)

    def cases(self, k=None) -> CasePolars:
        """The polars of designs ``k`` (all by default) as a rotor polar."""
        return self._all if k is None else self._all.take(k)


class DesignPointPolars:
    """Reynolds-dependent section polars of a batch at one fixed angle of attack per element
    (the MIL design angle ``alpha`` (N, S)), at any element Reynolds and Mach numbers: what
    the MIL design needs (:func:`propsched.design.mil.design_mil`) without the batch's whole
    (N, S, L, n_alpha) table (:class:`propsched.polars.PolarTable`, ~5 MB per design).

    It evaluates what the table's kernel (:func:`propsched.polars.lookup`) evaluates there:
    the two grid angles bracketing ``alpha``, linear between them; in ``ln Re`` the Hermite
    rule of :mod:`propsched.reynolds` with the PCHIP slopes, which are computed angle by angle,
    so the slopes of those two angles alone are the table's; the Mach correction with the
    stall data of the whole blended lift curve (:func:`propsched.polars.stall_stats`). Equal
    to the table's values to rounding (tests/test_design_element_re.py)."""

    reynolds_dependent = True

    def __init__(self, weights, cl, cd, trusted_min, trusted_max, alpha, log_re,
                 section_mach=None, compressibility="karman-tsien", stall=None, rows=None):
        """``weights`` (S, K); station tables ``cl, cd`` (N, K, L, n_alpha), or with ``rows``
        (N, K, L) polar tables (n, n_alpha) and the rows of the station tables in them (only
        the columns used are gathered); station trusted ranges (N, L, K); ``alpha`` (N, S);
        ``section_mach``: (N, S) SectionMach or None; ``stall``: the sections'
        :func:`section_stall` (4, N, S, L) if already known."""
        from propsched.polars import ALPHA_GRID_RAD
        from propsched.reynolds import pchip_slopes

        grid = ALPHA_GRID_RAD
        self.alpha = np.asarray(alpha, dtype=float)
        x = np.clip((self.alpha - grid[0]) * (1.0 / (grid[1] - grid[0])), 0.0,
                    grid.size - 1.000001)
        i = x.astype(np.intp)
        self._frac = (x - i)[:, None, :]  # (N, 1, S)
        cols = np.stack([i, i + 1], axis=-1)[:, :, None, None, :]  # (N, S, 1, 1, 2)
        if rows is None:
            n, k_st, n_lev = cl.shape[0], cl.shape[1], cl.shape[2]
            at = (np.arange(n)[:, None, None, None, None],
                  np.arange(k_st)[None, None, :, None, None],
                  np.arange(n_lev)[None, None, None, :, None], cols)
        else:
            at = (np.asarray(rows)[:, None, :, :, None], cols)
        # (N, S, L, 2): the sections' lift and drag at the two angles, their ln-Re slopes
        sec_cl = np.einsum("sk,nskla->nsla", weights, cl[at])
        sec_cd = np.einsum("sk,nskla->nsla", weights, cd[at])
        # (N, S, L, 2, 4): (cl, m_cl, cd, m_cd) at the two angles
        two = np.stack([sec_cl, pchip_slopes(log_re, sec_cl, -2), sec_cd,
                        pchip_slopes(log_re, sec_cd, -2)], axis=-1)
        # (N, S, L, 4): at the design angle, linear between the two (the kernel's step, done
        # once: the angles are fixed)
        f = self._frac[:, 0, :, None, None]
        at = two[..., 0, :] + f * (two[..., 1, :] - two[..., 0, :])
        self.log_re = log_re
        self.section_mach = None
        if section_mach is not None:
            from propsched.compressibility import SectionMach

            self.section_mach = SectionMach(*(np.asarray(a, dtype=float)[:, None, :] for a in (
                section_mach.thickness, section_mach.kappa, section_mach.mach_ref)))
            # the stall data of each level after the polars: (N, S, L, 8), one gather
            if stall is None:
                stall = section_stall(weights, cl if rows is None else cl[rows], trusted_min,
                                      trusted_max)
            at = np.concatenate([at, np.moveaxis(stall, 0, -1)], axis=-1)
        self._rows = at
        self.compressibility = compressibility
        self._index()

    def _index(self) -> None:
        """Gather views of the rows: ``_pairs`` (N S L - 1, 2 w) holds a (design, section,
        level) row of ``_rows`` (N, S, L, w: (cl, m_cl, cd, m_cd) at the design angle, then
        the stall data where Mach-corrected) followed by the next level's (the two levels
        an element mixes, one gather, no copy), ``_base`` (N, S) the row of each element's
        level 0; and no element Mach state yet (:meth:`_mach_state`)."""
        n, s, n_lev = self._rows.shape[:3]
        self._base = (np.arange(n * s) * n_lev).reshape(n, s)
        self._pairs = _level_pairs(self._rows.reshape(n * s * n_lev, -1))
        self._state = None  # (mach, its ElementMach)

    def take(self, k) -> DesignPointPolars:
        """The polars of designs ``k`` (a view-like copy of their rows)."""
        out = copy.copy(self)
        for name in ("alpha", "_frac", "_rows"):
            setattr(out, name, getattr(self, name)[k])
        if self.section_mach is not None:
            m = self.section_mach
            out.section_mach = type(m)(m.thickness[k], m.kappa[k], m.mach_ref[k])
        out._index()
        return out

    def _mach_state(self, mach):
        """The elements' Mach state (:func:`propsched.compressibility.element_mach_state`),
        computed again only for other Mach numbers (the MIL design's element Mach numbers
        are fixed: one state per batch of iterating designs)."""
        from propsched.compressibility import element_mach_state

        if self._state is None or not np.array_equal(self._state[0], mach):
            mach = np.array(mach, dtype=float)  # a copy: the caller's array may change
            self._state = (mach, element_mach_state(mach, self.section_mach, np,
                                                    self.compressibility))
        return self._state[1]

    def __call__(self, alpha, mach=None, re=None):
        """``(cl, cd)`` (N, 1, S) at the design angles ``alpha`` (N, 1, S) (a ValueError for
        other angles), element Mach ``mach`` and Reynolds numbers ``re`` (N, 1, S)."""
        from propsched.compressibility import compressible_at
        from propsched.reynolds import hermite_weights, linear_weights, locate

        if not np.array_equal(np.broadcast_to(alpha, self._frac.shape), self.alpha[:, None]):
            raise ValueError("DesignPointPolars holds the polars at its design angles only")
        pos = locate(self.log_re, re)
        row = self._base + pos.j[:, 0, :]  # (N, S): the element's lower level
        w0, w1, v0, v1 = (w[:, 0, :] for w in hermite_weights(pos))
        g = self._pairs[row]  # (N, S, 2 w): level j, then j + 1
        width = self._rows.shape[-1]
        lo, hi = g[..., :4], g[..., width:width + 4]  # (cl, m_cl, cd, m_cd) at the angle
        cl = (w0 * lo[..., 0] + w1 * hi[..., 0] + v0 * lo[..., 1] + v1 * hi[..., 1])[:, None]
        cd = np.maximum(w0 * lo[..., 2] + w1 * hi[..., 2] + v0 * lo[..., 3] + v1 * hi[..., 3],
                        1e-6)[:, None]
        if mach is None or self.section_mach is None:
            return cl, cd
        # the stall data linear in ln Re at the same levels (as polars.level_values)
        w0, w1 = linear_weights(pos)
        stall = list(np.moveaxis(w0[:, 0, :, None] * g[..., 4:8] + w1[:, 0, :, None]
                                 * g[..., width + 4:], -1, 0)[:, :, None, :])
        return compressible_at(cl, cd, self._mach_state(mach), model=self.compressibility,
                               stall=(alpha, *stall))


def _level_pairs(rows: np.ndarray) -> np.ndarray:
    """Row ``k`` of the contiguous ``rows`` (n, w) followed by row ``k + 1``: a read-only
    (n - 1, 2 w) view (as :attr:`propsched.polars.TableRows.pairs`)."""
    n, width = rows.shape
    return np.lib.stride_tricks.as_strided(rows, shape=(max(n - 1, 0), 2 * width),
                                           strides=rows.strides, writeable=False)


def section_stall(weights, cl, trusted_min, trusted_max) -> np.ndarray:
    """Stall data (4, N, S, L) (:func:`propsched.polars.stall_stats`) of the sections mixed
    by ``weights`` (S, K) from station tables ``cl`` (N, K, L, n_alpha) at every Re level,
    within the intersection of the mixed stations' trusted ranges (N, L, K)."""
    from propsched.polars import stall_columns, stall_stats

    used = (weights > 1e-12)[:, None, :]  # (S, 1, K)
    lo = np.max(np.where(used, trusted_min[..., None, :, :], -np.inf), axis=-1)  # (N, S, L)
    hi = np.min(np.where(used, trusted_max[..., None, :, :], np.inf), axis=-1)
    cols = stall_columns(lo, hi)  # the sections mixed at the angles stall_stats reads only
    return stall_stats(np.einsum("sk,nkla->nsla", weights, cl[..., cols]), lo, hi, cols)


def chord_peak(c_over_R: np.ndarray, *, variation_tol: float = PEAK_VARIATION_TOL,
               jump_tol: float = PEAK_JUMP_TOL) -> np.ndarray:
    """The paper's peak() constraint, made precise, for chords (N, S): ``<= 0`` when the chord
    distribution has a single maximum and no discontinuity.

    With ``c`` divided by its maximum and steps ``d_k = c_{k+1} - c_k``:

    * spurious peaks: the total variation in excess of a single-maximum profile,
      ``E = sum |d_k| - (2 max c - c_first - c_last)`` (0 exactly when c rises then falls);
    * discontinuity: a step much larger than its neighbours,
      ``J = max_k (|d_k| - 2 max(|d_{k-1}|, |d_{k+1}|))``;

    ``g = max(E - variation_tol, J - jump_tol)``; defaults allow 2 % of the maximum chord of
    wiggle and flag a step that exceeds twice its neighbours by 5 % of the maximum chord.
    """
    c = np.asarray(c_over_R, dtype=float)
    cmax = np.max(c, axis=1, keepdims=True)
    c = c / cmax
    d = np.abs(np.diff(c, axis=1))
    excess = d.sum(axis=1) - (2.0 - c[:, 0] - c[:, -1])
    left = np.concatenate([np.zeros((c.shape[0], 1)), d[:, :-1]], axis=1)
    right = np.concatenate([d[:, 1:], np.zeros((c.shape[0], 1))], axis=1)
    jump = np.max(d - 2.0 * np.maximum(left, right), axis=1)
    return np.maximum(excess - variation_tol, jump - jump_tol)


def reynolds_cells(re_values) -> tuple[np.ndarray, np.ndarray]:
    """Log-midpoint cell ``(lo, hi)`` of each database Reynolds number (0 / inf at the ends)."""
    v = np.sort(np.asarray(re_values, dtype=float))
    mid = np.sqrt(v[1:] * v[:-1])
    return np.concatenate(([0.0], mid)), np.concatenate((mid, [np.inf]))
