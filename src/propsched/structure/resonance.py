"""Engine orders, Campbell crossings and rpm no-go bands (Oliveira et al. 2025, section 6.2).

A crossing is where an engine-order line EO rpm/60 meets a natural frequency; a band is where
|EO rpm/60 - f(rpm)| <= margin f(rpm).

Search: with a swept model (``CampbellResult.model``) the search runs on the *sorted*
eigenfrequency branches f_1(rpm) <= f_2(rpm) <= ... (continuous in rpm whatever the modes do,
so no crossing can hide in a veering or a mislabelled track): sign changes of
EO rpm/60 - s f_j(rpm) are found on a fine scan of a monotone (PCHIP) interpolant of the swept
branches, then refined with ``brentq`` on direct eigen-solutions of the beam, so crossings and
band edges are those of the model itself, not of an interpolant. Each crossing (band) is named
after the tracked mode whose shape best matches (MAC) the eigenvector at the crossing (band
middle). Without a model (a CampbellResult built from a table, e.g. the paper's Table 3) the
tracked curves are searched through their cubic splines.
"""

from __future__ import annotations

import itertools
import math
import numbers
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq

from propsched.errors import UserError
from propsched.structure._blas import single_blas_thread
from propsched.structure.nogo import NogoBand

DEFAULT_ORDERS = "1,2,3,4,B,2B"
RPM_TO_RAD_S = math.pi / 30.0


def parse_orders(text: str, blades: int | None) -> list[int]:
    """Engine orders from "1,2,3,4,B,2B" (B = blade count); sorted, duplicates removed."""
    out = set()
    for tok in str(text).split(","):
        t = tok.strip().upper()
        if not t:
            continue
        try:
            if t.endswith("B"):
                if blades is None or blades < 1:
                    raise UserError(f"engine order {tok.strip()!r} needs the blade count: give a "
                                    "propeller JSON, a '# blades = N' header or blades N",
                                    parameters=("blades",))
                mult = t[:-1].strip()
                eo = (int(mult) if mult else 1) * int(blades)
            else:
                eo = int(t)
        except ValueError:
            raise UserError(f"orders: cannot read {tok.strip()!r}; use positive integers and "
                            "B multiples, e.g. 1,2,3,4,B,2B", parameters=("orders",),
                            value=text) from None
        if eo < 1:
            raise UserError(f"orders: engine order {tok.strip()!r} must be positive",
                            parameters=("orders",), value=text)
        out.add(eo)
    if not out:
        raise UserError("orders: no engine orders given, e.g. orders 1,2,3,4,B,2B",
                        parameters=("orders",), value=text)
    return sorted(out)


def check_orders(orders) -> list[int]:
    """Engine orders given as numbers: sorted whole numbers >= 1, duplicates removed."""
    try:
        eos = sorted({int(o) for o in orders if int(o) == o})
        whole = len(eos) == len({float(o) for o in orders})
    except (TypeError, ValueError):
        eos, whole = [], False
    if not (eos and whole and eos[0] >= 1):
        raise UserError(f"orders must be positive whole engine orders, got {orders!r}",
                        parameters=("orders",), value=orders)
    return eos


def check_margin(margin) -> float:
    """The relative no-go margin ``margin``, checked to lie in (0, 1)."""
    if not (isinstance(margin, numbers.Real) and 0 < margin < 1):
        raise UserError(f"margin must be between 0 and 1 (e.g. 0.02 for 2 %), got {margin}",
                        parameters=("margin",), value=margin)
    return float(margin)


@dataclass(frozen=True)
class Crossing:
    """An engine-order line meeting a natural-frequency curve."""

    mode: str
    engine_order: int
    rpm: float
    freq_hz: float


def _brackets(y: np.ndarray) -> np.ndarray:
    """Indices j with a sign change (or a zero at the left end) between y[j] and y[j+1]."""
    return np.flatnonzero((np.sign(y[:-1]) * np.sign(y[1:]) < 0) | (y[:-1] == 0))


def _scan_points(rpm: np.ndarray) -> int:
    return max(200, 16 * (rpm.size - 1) + 1)


class _Branches:
    """The functions searched: sorted model branches (refined by direct solves) or, without
    a model, the tracked curves' splines."""

    def __init__(self, result):
        self.result = result
        self.exact = result.model is not None and result.sorted_hz is not None
        lo, hi = float(result.rpm[0]), float(result.rpm[-1])
        self.lo, self.hi = lo, hi
        self.x = np.linspace(lo, hi, _scan_points(result.rpm))
        if self.exact:
            self.model = result.search_model()
            curves = result.sorted_hz.T
            self.interp = [PchipInterpolator(result.rpm, c) for c in curves] \
                if result.rpm.size >= 2 else [lambda r, c=c: np.full_like(r, c[0]) for c in curves]
        else:
            self.interp = [result.curve(n) for n in result.mode_names]
        self._freqs: dict[float, np.ndarray] = {}

    def __len__(self):
        return len(self.interp)

    def value(self, j: int, rpm: float) -> float:
        if not self.exact:
            return float(self.interp[j](rpm))
        key = float(rpm)  # the root search: eigenvalues only (the shapes only for labels)
        if key not in self._freqs:
            self._freqs[key] = self.model.frequencies(key * RPM_TO_RAD_S, len(self))
        return float(self._freqs[key][j])

    def label(self, j: int, rpm: float) -> str:
        if self.exact:
            shapes = self.model.solve(float(rpm) * RPM_TO_RAD_S, len(self))[1]
            return self.result.label_at(rpm, shapes, j)
        return self.result.mode_names[j]

    def roots(self, j: int, eo: int, scale: float) -> list[float]:
        """rpm in (lo, hi] where EO rpm/60 = scale f_j(rpm)."""
        y = eo * self.x / 60.0 - scale * self.interp[j](self.x)
        out = []
        for i in _brackets(y):
            a, b = self.x[i], self.x[i + 1]

            def g(r):
                return eo * r / 60.0 - scale * self.value(j, r)

            ga, gb = g(a), g(b)
            if ga == 0:
                out.append(float(a))
            elif ga * gb < 0:
                out.append(float(brentq(g, a, b, xtol=1e-4)))
            else:  # interpolant and model disagree on this bracket: keep the scan root
                yi = y[i], y[i + 1]
                out.append(float(a + (b - a) * yi[0] / (yi[0] - yi[1])))
        if y[-1] == 0:
            out.append(float(self.x[-1]))
        return sorted(r for r in set(out) if r > 0)


def find_crossings(result, orders) -> list[Crossing]:
    """Crossings of each engine-order line EO rpm/60 with every searched branch (rpm > 0)."""
    br = _Branches(result)
    out = []
    with single_blas_thread():
        for j in range(len(br)):
            for eo in orders:
                for r in br.roots(j, eo, 1.0):
                    out.append(Crossing(br.label(j, r), int(eo), r, br.value(j, r)))
    return sorted(out, key=lambda c: (c.rpm, c.engine_order))


def find_nogo_bands(result, orders, margin: float = 0.02,
                    operating_range=None) -> list[NogoBand]:
    """No-go bands: rpm intervals with |EO rpm/60 - f(rpm)| <= margin f(rpm).

    Computed over the swept rpm range for every searched branch and engine order. If
    ``operating_range`` = (lo, hi) is given, only bands intersecting it are kept (whole, not
    clipped: the paper ignores EO 16 crossings at 350-750 rpm the engine only passes through).
    Bands of zero width (a line touching the margin at one swept end) are dropped.
    """
    check_margin(margin)
    op = check_range(operating_range)
    with single_blas_thread():
        return _bands(_Branches(result), orders, margin, op)


def _bands(br, orders, margin, op) -> list[NogoBand]:
    bands = []
    for j in range(len(br)):
        for eo in orders:
            def g(r, s, eo=eo, j=j):
                return eo * r / 60.0 - s * br.value(j, r)

            def g_scan(r, s, eo=eo, j=j):  # interpolant: to classify the pieces between edges
                return eo * r / 60.0 - s * float(br.interp[j](r))

            edges = set(br.roots(j, eo, 1 + margin)) | set(br.roots(j, eo, 1 - margin))
            pts = sorted(edges | {br.lo, br.hi})
            inside = []
            for a, b in itertools.pairwise(pts):
                if b - a < 1e-6:
                    continue
                m = 0.5 * (a + b)
                if g_scan(m, 1 + margin) <= 0 <= g_scan(m, 1 - margin):
                    if inside and abs(inside[-1][1] - a) < 1e-6:
                        inside[-1][1] = b
                    else:
                        inside.append([a, b])
            for a, b in inside:
                if op is not None and (b < op[0] or a > op[1]):
                    continue
                ga, gb = g(a, 1.0), g(b, 1.0)
                cross = float(brentq(lambda r: g(r, 1.0), a, b, xtol=1e-4)) \
                    if ga * gb < 0 else None
                where = 0.5 * (a + b) if cross is None else cross
                bands.append(NogoBand(float(a), float(b), br.label(j, where), int(eo), cross))
    return sorted(bands, key=lambda b: (b.rpm_min, b.rpm_max))


def check_range(operating_range):
    """Validated (lo, hi) rpm list or None."""
    if operating_range is None:
        return None
    try:
        vals = [float(v) for v in operating_range]
    except (TypeError, ValueError):
        vals = []
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals) or not (0 <= vals[0] < vals[1]):
        raise UserError(f"operating_range must be LO,HI rpm with 0 <= LO < HI, got "
                        f"{operating_range}", parameters=("operating_range",),
                        value=operating_range)
    return vals
