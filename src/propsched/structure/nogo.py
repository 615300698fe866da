"""No-go rpm bands (resonance zones of the Campbell diagram) and their ``nogo.json`` file.

A band is the rpm range where an engine-order excitation EO * rpm / 60 lies within a relative
margin of a blade natural frequency, |EO rpm/60 - f(rpm)| <= margin f(rpm) (Oliveira et al.
2025, section 6.2: +-2 % around the natural frequencies, giving 1213-1275 and 2668-2804 rpm).

``nogo.json`` (format_version 1)::

    {"format_version": 1, "propeller": "NAME", "margin": 0.02,
     "operating_range_rpm": [LO, HI] or null,
     "bands": [{"rpm_min": 1213.0, "rpm_max": 1275.0, "mode": "flap1", "engine_order": 8,
                "crossing_rpm": 1244.0}, ...]}

Further top-level keys (engine orders, material, mesh) are informative and ignored on loading.
``crossing_rpm`` may be null for a band where the curves come within the margin without
crossing.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from propsched.errors import UserError
from propsched.io import read_json, write_json_atomic
from propsched.io.validate import excerpt

FORMAT_VERSION = 1


#: An rpm within this of a band's edge is on the edge, i.e. outside the band [rpm].
EDGE_TOL_RPM = 1e-3


@dataclass(frozen=True)
class NogoBand:
    """A no-go rpm band: the rotor must not run at ``rpm_min < rpm < rpm_max``.

    The one band type of propsched (the Campbell analysis writes it, the schedule keeps every
    step out of it). The edges are allowed operating points — a schedule pushed out of a band
    sits on its edge, where the excitation is at the margin itself — and an rpm within
    :data:`EDGE_TOL_RPM` of an edge counts as on it. ``mode`` and ``engine_order`` name the
    resonance behind the band and ``crossing_rpm`` where its curves cross (None: they come
    within the margin without crossing); a band merged from overlapping ones
    (:func:`propsched.schedule.branch.bands_from_nogo`) names every cause in ``mode`` and has
    ``engine_order`` 0.
    """

    rpm_min: float
    rpm_max: float
    mode: str = ""
    engine_order: int = 0
    crossing_rpm: float | None = None

    @property
    def name(self) -> str:
        """``"1213-1275 rpm"``."""
        return f"{self.rpm_min:.0f}-{self.rpm_max:.0f} rpm"

    @property
    def label(self) -> str:
        """What causes the band: ``"flap1 EO8"`` (or the causes of a merged band)."""
        return f"{self.mode} EO{self.engine_order}".strip() if self.engine_order else self.mode

    def contains(self, rpm):
        """Whether ``rpm`` (a number or an array) lies inside the band, edges excluded."""
        rpm = np.asarray(rpm, dtype=float)
        return (rpm > self.rpm_min + EDGE_TOL_RPM) & (rpm < self.rpm_max - EDGE_TOL_RPM)

    def to_dict(self) -> dict:
        """The band as nogo.json writes it: edges rounded outward to 0.001 rpm (a rounded
        band contains the computed one), the crossing to the nearest 0.001 rpm."""
        d = asdict(self)
        d["rpm_min"], d["rpm_max"] = outward(self.rpm_min, self.rpm_max, 3)
        d["crossing_rpm"] = None if self.crossing_rpm is None else round(
            float(self.crossing_rpm), 3)
        return d


def outward(lo: float, hi: float, decimals: int = 0) -> tuple[float, float]:
    """(lo, hi) rounded outward to ``decimals`` decimal places: lo down, hi up, so the
    rounded interval contains [lo, hi] (a band edge written rounded never falls inside the
    band it bounds)."""
    scale = 10.0**decimals
    down = math.floor(float(lo) * scale) / scale
    up = math.ceil(float(hi) * scale) / scale
    if down > lo:  # the product rounded up onto a whole number
        down -= 1.0 / scale
    if up < hi:
        up += 1.0 / scale
    return (round(down, decimals), round(up, decimals)) if decimals > 0 else (down, up)


def save_nogo(path, bands, meta: dict | None = None) -> None:
    """Write ``bands`` to ``path`` as nogo.json (atomically).

    ``meta`` supplies ``propeller``, ``margin`` and ``operating_range_rpm`` (and optionally
    further informative keys, written after them).
    """
    meta = dict(meta or {})
    op = meta.pop("operating_range_rpm", None)
    doc = {
        "format_version": FORMAT_VERSION,
        "propeller": meta.pop("propeller", None),
        "margin": meta.pop("margin", None),
        "operating_range_rpm": None if op is None else [float(op[0]), float(op[1])],
        "bands": [b.to_dict() for b in sorted(bands, key=lambda b: (b.rpm_min, b.rpm_max))],
    }
    doc.update(meta)
    write_json_atomic(path, doc)


def load_nogo_document(path) -> tuple[dict, list[NogoBand]]:
    """Read and validate a nogo.json; return (top-level metadata without bands, bands)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no-go file not found (make one with `propsched campbell`)")
    doc = read_json(path, "nogo")
    if not isinstance(doc, dict):
        raise UserError(f"{path}: expected a JSON object with 'format_version' and 'bands'")
    if doc.get("format_version") != FORMAT_VERSION:
        raise UserError(f"{path}: format_version must be {FORMAT_VERSION}, got "
                        f"{doc.get('format_version')!r}")
    raw = doc.get("bands")
    if not isinstance(raw, list):
        raise UserError(f"{path}: 'bands' must be a list of band objects")
    bands = []
    for i, b in enumerate(raw):
        where = f"{path}: bands[{i}]"
        if not isinstance(b, dict):
            raise UserError(f"{where}: expected an object with rpm_min, rpm_max, mode, "
                            "engine_order")
        for key in ("rpm_min", "rpm_max", "mode", "engine_order"):
            if key not in b:
                raise UserError(f"{where}: missing '{key}'")
        lo, hi = _number(b["rpm_min"], f"{where}.rpm_min"), _number(b["rpm_max"],
                                                                     f"{where}.rpm_max")
        if not (0 <= lo <= hi):
            raise UserError(f"{where}: need 0 <= rpm_min <= rpm_max, got {lo}, {hi}")
        eo = b["engine_order"]
        if isinstance(eo, bool) or not isinstance(eo, (int, float)) or not math.isfinite(eo) \
                or eo != int(eo) or not 1 <= eo <= 1000:
            raise UserError(f"{where}.engine_order: expected a positive integer (at most "
                            f"1000), got {excerpt(eo)}")
        cr = b.get("crossing_rpm")
        cr = None if cr is None else _number(cr, f"{where}.crossing_rpm")
        mode = b["mode"]
        if not isinstance(mode, str) or not mode.strip() or len(mode) > 64:
            raise UserError(f"{where}.mode: expected a mode name such as 'flap1', got "
                            f"{excerpt(mode)}")
        bands.append(NogoBand(lo, hi, mode, int(eo), cr))
    margin = doc.get("margin")
    if margin is not None:
        _number(margin, f"{path}: margin")
    op = doc.get("operating_range_rpm")
    if op is not None and (not isinstance(op, list) or len(op) != 2):
        raise UserError(f"{path}: operating_range_rpm must be [lo, hi] or null")
    meta = {k: v for k, v in doc.items() if k != "bands"}
    return meta, bands


def load_nogo(path) -> list[NogoBand]:
    """Read the bands of a nogo.json (UserError naming the file and entry if malformed)."""
    return load_nogo_document(path)[1]


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise UserError(f"{where}: expected a finite number, got {excerpt(value)}")
    return float(value)
