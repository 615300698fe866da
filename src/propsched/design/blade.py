"""Blade-level pieces of the design problem (:mod:`propsched.design.problem`): the blended
section polars of a batch of designs, the paper's chord peak() check made precise, and the
Reynolds cells of the polar database."""

from __future__ import annotations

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
