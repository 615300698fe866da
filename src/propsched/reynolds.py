"""Reynolds-number interpolation of section polars between the database levels.

A polar database holds each airfoil at a few Reynolds numbers ``Re_0 < ... < Re_{L-1}``
(levels). A blade element at Reynolds number ``Re`` (chord x relative speed / kinematic
viscosity) takes its polar as a piecewise cubic Hermite interpolant in ``x = ln Re`` through the
level polars, alpha point by alpha point::

    f(alpha, x) = h00(t) f_j + h01(t) f_{j+1} + h (h10(t) m_j + h11(t) m_{j+1})

with ``x_j <= x <= x_{j+1}``, ``h = x_{j+1} - x_j``, ``t = (x - x_j) / h`` and the Hermite basis
``h00 = 2t^3 - 3t^2 + 1``, ``h10 = t^3 - 2t^2 + t``, ``h01 = 3t^2 - 2t^3``, ``h11 = t^3 - t^2``.
The slopes ``m_j = df/dx`` at the levels are those of the monotone PCHIP interpolant
(Fritsch & Carlson 1980, the slopes of :class:`scipy.interpolate.PchipInterpolator`), so the
polar is C1 in ``ln Re``, equal to the database at every level and never overshoots the two
neighbouring levels (no cl_max above both of them). Beyond the database range ``Re`` is clamped
to the end level (the polar is held) and the element is flagged (:func:`locate`).

The trusted alpha range is interpolated linearly in ``ln Re`` between the levels.

The same weights serve the numpy BEM (tabulated polars, :class:`propsched.polars.PolarTable`),
the design loop and the mission NLP (:mod:`propsched.schedule.casadi_polars`, which also needs
the first and second derivatives in ``x``: :func:`hermite_weights` with ``derivative``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def log_levels(re_levels) -> np.ndarray:
    """``ln Re`` of strictly increasing positive levels (a ValueError otherwise)."""
    re_levels = np.asarray(re_levels, dtype=float)
    if re_levels.ndim != 1 or re_levels.size < 1 or np.any(re_levels <= 0) or np.any(
            np.diff(re_levels) <= 0):
        raise ValueError("Reynolds levels must be positive and strictly increasing")
    return np.log(re_levels)


def pchip_slopes(x, y, axis: int = 0, interior: bool = False) -> np.ndarray:
    """Slopes ``dy/dx`` at the knots ``x`` (L,) of the PCHIP interpolant of ``y`` (L along
    ``axis``): zero where the data turn (Fritsch-Carlson), the three-point end formula limited
    as in SciPy (the slopes of :class:`scipy.interpolate.PchipInterpolator`, computed here
    directly: building the interpolator cost ~4x more for the design loop's tables). One
    level gives zero slopes. ``interior``: the L - 2 slopes at the inner knots only (L >= 3;
    those of a longer run of knots around them: each reads its two neighbours only)."""
    y = np.moveaxis(np.asarray(y, dtype=float), axis, 0)
    if y.shape[0] < 2:
        return np.moveaxis(np.zeros_like(y), 0, axis)
    x = np.asarray(x, dtype=float)
    h = np.diff(x).reshape(-1, *(1,) * (y.ndim - 1))  # (L - 1, 1, ...)
    m = np.diff(y, axis=0) / h  # secant slopes
    if y.shape[0] == 2:
        return np.moveaxis(np.stack([m[0], m[0]]), 0, axis)
    d = np.empty_like(y[:-2] if interior else y)
    inner = d if interior else d[1:-1]
    # interior: weighted harmonic mean of the neighbouring secants, 0 where the data turn
    w1, w2 = 2.0 * h[1:] + h[:-1], h[1:] + 2.0 * h[:-1]
    flat = (np.sign(m[1:]) != np.sign(m[:-1])) | (m[1:] == 0) | (m[:-1] == 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        inner[...] = np.where(flat, 0.0, (w1 + w2) / (w1 / m[:-1] + w2 / m[1:]))
    if interior:
        return np.moveaxis(d, 0, axis)
    d[0] = _pchip_end(h[0], h[1], m[0], m[1])
    d[-1] = _pchip_end(h[-1], h[-2], m[-1], m[-2])
    return np.moveaxis(d, 0, axis)


def _pchip_end(h0, h1, m0, m1):
    """SciPy's PCHIP end slope: the three-point formula, 0 where its sign differs from the
    end secant's, at most 3x that secant where the secants change sign."""
    d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    d = np.where(np.sign(d) != np.sign(m0), 0.0, d)
    return np.where((np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3.0 * np.abs(m0)), 3.0 * m0,
                    d)


@dataclass(frozen=True)
class ReynoldsPosition:
    """Where elements sit between the levels: interval ``j`` (lower level), local ``t`` in
    [0, 1], interval width ``h`` in ``ln Re``, and ``in_range`` (False where ``Re`` was outside
    the levels and clamped)."""

    j: np.ndarray
    t: np.ndarray
    h: np.ndarray
    in_range: np.ndarray

    def __getitem__(self, index) -> ReynoldsPosition:
        """The positions of the elements ``index`` (any numpy index of the arrays)."""
        return ReynoldsPosition(self.j[index], self.t[index], self.h[index],
                                self.in_range[index])


#: relative tolerance on the end levels before an element counts as beyond the database
RANGE_RTOL = 1e-9


def locate(x_levels: np.ndarray, re) -> ReynoldsPosition:
    """:class:`ReynoldsPosition` of Reynolds numbers ``re`` (any shape) on levels with
    ``ln Re`` ``x_levels`` (L >= 2)."""
    x_levels = np.asarray(x_levels, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.log(np.asarray(re, dtype=float))
    x = np.where(np.isfinite(x), x, x_levels[0])
    lo, hi = x_levels[0], x_levels[-1]
    in_range = (x >= lo - RANGE_RTOL) & (x <= hi + RANGE_RTOL)
    xc = np.minimum(np.maximum(x, lo), hi)  # np.clip, without its overhead on small arrays
    j = np.minimum(np.maximum(x_levels.searchsorted(xc, side="right") - 1, 0),
                   x_levels.size - 2)
    h = x_levels[j + 1] - x_levels[j]
    return ReynoldsPosition(j=j, t=(xc - x_levels[j]) / h, h=h, in_range=in_range)


def hermite_weights(pos: ReynoldsPosition, derivative: int = 0):
    """Weights ``(w0, w1, v0, v1)`` of ``f = w0 f_j + w1 f_{j+1} + v0 m_j + v1 m_{j+1}`` (or of
    its first/second derivative in ``ln Re`` for ``derivative`` 1/2; zero where the position
    was clamped: the polar is held constant there)."""
    t, h = pos.t, pos.h
    t2 = t * t
    if derivative == 0:
        t3 = t2 * t
        return (2 * t3 - 3 * t2 + 1, 3 * t2 - 2 * t3, h * (t3 - 2 * t2 + t), h * (t3 - t2))
    held = ~pos.in_range
    if derivative == 1:
        w = ((6 * t2 - 6 * t) / h, (6 * t - 6 * t2) / h, 3 * t2 - 4 * t + 1, 3 * t2 - 2 * t)
    elif derivative == 2:
        w = ((12 * t - 6) / h**2, (6 - 12 * t) / h**2, (6 * t - 4) / h, (6 * t - 2) / h)
    else:
        raise ValueError("derivative must be 0, 1 or 2")
    return tuple(np.where(held, 0.0, wk) for wk in w)


def linear_weights(pos: ReynoldsPosition):
    """``(1 - t, t)``: the linear interpolation in ``ln Re`` used for the trusted range."""
    return 1.0 - pos.t, pos.t


def interpolate_levels(x_levels, values, re, axis: int = 0) -> np.ndarray:
    """``values`` (L along ``axis``) at the scalar Reynolds number ``re`` by the Hermite rule
    of this module (clamped beyond the levels): a station polar at a fixed Re."""
    values = np.moveaxis(np.asarray(values, dtype=float), axis, 0)
    if values.shape[0] == 1:
        return values[0]
    slopes = pchip_slopes(x_levels, values, 0)
    pos = locate(x_levels, re)
    j = int(pos.j)
    w0, w1, v0, v1 = hermite_weights(pos)
    return (w0 * values[j] + w1 * values[j + 1] + v0 * slopes[j] + v1 * slopes[j + 1])


def element_reynolds(chord, velocity, omega, r, nu, ops=np):
    """Element Reynolds number ``c sqrt(V^2 + (Omega r)^2) / nu`` of the undisturbed relative
    flow (the convention of CCBlade.jl and of :func:`propsched.bem.equations.element_mach`:
    the induced velocities are left out, so the polar does not depend on the inflow angle
    being solved for)."""
    return chord * ops.sqrt(velocity * velocity + (omega * r) ** 2) / nu
