"""``propsched analyze``: BEM performance table of one propeller over operating points.

The points are every combination of the given rpm, flight speeds (or advance ratios
J = V / (n D)) and blade settings: a blade angle at 75 % radius ``beta75`` (the schedule CSVs'
``beta75_deg``), a collective offset added to the twist (``pitch_offset``), or the blade angle
trimmed to a required thrust within the same blade-angle range as ``schedule``
(:data:`BETA75_RANGE_DEG`, 0..75 deg at 75 % radius, or the propeller's operating block).

Each point's ``status`` is the BEM case status (``ok``, ``windmill``, ``beyond-data``, ...)
and, for a converged case with sections outside their polar's trusted angle-of-attack range,
``stalled (k/S sections outside trusted alpha)`` (some above the range) or ``negative stall
(k/S ...)`` (all below it): :func:`stall_status`. A point whose thrust trim cannot reach the
thrust within the blade-angle range is ``unreachable`` (:data:`UNREACHABLE`): its
blade-angle-dependent figures are NaN, the others kept; a sweep warns how many points are,
and only a sweep with no reachable point is refused. ``sections_outside_trusted_alpha`` counts
them with the rule the schedule enforces on every step (:attr:`propsched.bem.BEMResult.
alpha_trusted`, :func:`propsched.bem.types.alpha_in_range` on the blended polars' trusted
range); ``valid`` stays the BEM's own verdict (a converged, physical state).

The BEM arrays of a propeller (its sections and blended polar table, a
:class:`~propsched.bem.Rotor`) are built once per propeller content, polar database and
compressibility setting and kept (:func:`prepared_rotor`), so that a caller asking for one
point after another (the Python API in a loop, :func:`propsched.api.analyze_point`) pays only
for the BEM solve.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pandas as pd

from propsched.atmosphere import isa
from propsched.bem import OK, STATUS_TEXT, LossModel, Operating, Rotor, analyze, trim_pitch
from propsched.config import RunConfig
from propsched.config import current as current_config
from propsched.envelope import BETA75_RANGE_DEG
from propsched.errors import InputWarning, UserError
from propsched.geometry import Propeller
from propsched.polars import resolve_database_path

COLUMNS = ["velocity_mps", "altitude_m", "rpm", "pitch_offset_deg", "beta75_deg", "thrust_N",
           "torque_Nm", "power_kW", "CT", "CP", "J", "eta", "tip_mach", "valid",
           "sections_outside_trusted_alpha", "status", "mach_in_range", "re_in_range"]
#: ``status`` of a point whose thrust trim cannot reach the thrust within the blade-angle range
UNREACHABLE = "unreachable"
#: the columns that depend on the blade angle: NaN at an unreachable point (its rpm, speed,
#: J and tip Mach stand; ``valid`` is False and no section is counted or flagged)
TRIMMED_COLUMNS = ("pitch_offset_deg", "beta75_deg", "thrust_N", "torque_Nm", "power_kW", "CT",
                   "CP", "eta")
__all__ = ["BETA75_RANGE_DEG", "COLUMNS", "UNREACHABLE", "PreparedRotor", "performance_columns",
           "performance_groups", "performance_table", "prepared_rotor", "stall_status"]


def _positive(values, name: str, allow_zero: bool = False) -> np.ndarray:
    what = ">= 0" if allow_zero else "positive"
    try:
        v = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError):
        v = np.array([np.nan])
    ok = np.isfinite(v) & ((v >= 0) if allow_zero else (v > 0))  # NaN: not ok
    if v.size == 0 or not ok.all():
        raise UserError(f"{name} values must be finite and {what}, got {values}",
                        parameters=(name,), value=values)
    return v


#: operating points per BEM batch in :func:`performance_table`: a sweep of any size runs in
#: batches of this many points (about 36 KB of BEM state each), so memory stays bounded
CHUNK_POINTS = 4096


def _chunks(n: int, size: int):
    """Consecutive slices of ``range(n)`` of at most ``size`` elements."""
    return [slice(i, min(i + size, n)) for i in range(0, n, size)]


@dataclass(frozen=True)
class PreparedRotor:
    """The BEM arrays of one propeller (:meth:`propsched.bem.Rotor.from_propellers`: section
    radii, chords, twist and the blended, Mach-corrected polar table), shared between calls:
    read it, do not modify it. ``key`` is what they were built from (:func:`rotor_key`)."""

    key: tuple
    rotor: Rotor
    twist75_rad: float  # the propeller's twist at 75 % radius (beta75 = twist75 + offset)


#: propellers whose BEM arrays :func:`prepared_rotor` keeps (least recently built dropped)
PREPARED_CACHE_SIZE = 16
_PREPARED: dict[tuple, PreparedRotor] = {}


def rotor_key(prop: Propeller) -> tuple:
    """What the BEM arrays of ``prop`` depend on, by value (hashable): its geometry (sections
    bit for bit, blades, diameter, hub), its polar sources (stations, polar-CSV files with
    size and modification time, :meth:`Propeller._polar_key`), the polar database file (path,
    size, modification time) and the run configuration (all of it: what
    :func:`propsched.polars.config_key` names).
    Two equal propellers loaded twice share a key; an edited one (or an edited database) gets
    a new one."""
    cfg = current_config()
    try:
        db = _database_file(cfg.polars, cfg.ncrit)  # the run configuration's database
        st = db.stat()
        database = (str(db), st.st_size, st.st_mtime_ns)
    except (UserError, OSError):  # propellers of polar CSVs only need no database
        database = None
    geometry = (float(prop.diameter_m), float(prop.hub_ratio), int(prop.blades),
                *(np.asarray(a, dtype=float).tobytes()
                  for a in (prop.r_over_R, prop.chord_m, prop.twist_rad)))
    # the whole configuration (frozen, hashable): what config_key() names, without resolving
    # the database path again on every call
    return geometry, prop._polar_key(), database, cfg


@lru_cache(maxsize=8)
def _database_file(polars: str | None, ncrit: float | None):
    """The resolved polar-database path of a run configuration's ``polars`` and ``ncrit``
    (both None: the bundled file), cached on exactly what it depends on; its size and
    modification time are read on every call of :func:`rotor_key`."""
    return resolve_database_path(None, RunConfig(polars=polars, ncrit=ncrit)).resolve()


def prepared_rotor(prop: Propeller) -> PreparedRotor:
    """The :class:`PreparedRotor` of ``prop``, built on the first call for its
    :func:`rotor_key` and kept (at most :data:`PREPARED_CACHE_SIZE` propellers)."""
    key = rotor_key(prop)
    found = _PREPARED.get(key)
    if found is None:
        found = PreparedRotor(key, Rotor.from_propellers([prop]), prop.twist75_rad)
        _PREPARED[key] = found
        while len(_PREPARED) > PREPARED_CACHE_SIZE:
            _PREPARED.pop(next(iter(_PREPARED)))
    return found


def clear_prepared() -> None:
    """Forget every prepared rotor (the next call rebuilds; tests and benchmarks)."""
    _PREPARED.clear()


def performance_table(prop: Propeller, rpm, *, velocity_mps=None, J=None,
                      altitude_m: float = 0.0, beta75_deg=None, pitch_offset_deg=None,
                      thrust_N: float | None = None, beta75_range_deg=BETA75_RANGE_DEG,
                      loss: LossModel | None = None) -> pd.DataFrame:
    """One row per (rpm, blade setting, speed): the propeller at each rpm and speed (or
    advance ratio ``J``) with blade angle(s) ``beta75_deg``, offset(s) ``pitch_offset_deg``
    (default offset 0) or trimmed to ``thrust_N`` within ``beta75_range_deg``. Units at this
    edge: rpm, deg, kW; SI inside. The columns of :func:`performance_columns` as a table
    (a point out of the thrust's reach: status ``unreachable``, with an InputWarning)."""
    columns, n_settings = performance_columns(
        prop, rpm, velocity_mps=velocity_mps, J=J, altitude_m=altitude_m,
        beta75_deg=beta75_deg, pitch_offset_deg=pitch_offset_deg, thrust_N=thrust_N,
        beta75_range_deg=beta75_range_deg, loss=loss)
    table = pd.DataFrame(columns)[COLUMNS]
    table.attrs["settings"] = n_settings  # blade settings per rpm (curves to plot)
    return table


def performance_columns(prop: Propeller, rpm, *, velocity_mps=None, J=None,
                        altitude_m: float = 0.0, beta75_deg=None, pitch_offset_deg=None,
                        thrust_N: float | None = None, beta75_range_deg=BETA75_RANGE_DEG,
                        loss: LossModel | None = None) -> tuple[dict[str, np.ndarray], int]:
    """The :data:`COLUMNS` of :func:`performance_table` as arrays (no pandas: the per-point
    path of the API), and the number of blade settings per rpm. With ``thrust_N``, the points
    out of its reach are rows of status :data:`UNREACHABLE` (one :class:`InputWarning`
    counting them and naming what binds at the first); none within reach: the
    :class:`UserError` of the first point (what binds there)."""
    rpm = _positive(rpm, "rpm")
    if (velocity_mps is None) == (J is None):
        raise UserError("give the flight speeds (velocity_mps) or the advance ratios (J)",
                        parameters=("velocity_mps", "J"))
    speeds = _positive(velocity_mps if J is None else J, "velocity_mps" if J is None else "J",
                       allow_zero=True)
    if sum(x is not None for x in (beta75_deg, pitch_offset_deg, thrust_N)) > 1:
        raise UserError("give one of beta75_deg, pitch_offset_deg and thrust_N",
                        parameters=("beta75_deg", "pitch_offset_deg", "thrust_N"))
    loss = loss or LossModel()
    prepared = prepared_rotor(prop)
    rotor, t75 = prepared.rotor, prepared.twist75_rad
    if beta75_deg is not None:
        settings = np.radians(np.atleast_1d(np.asarray(beta75_deg, float))) - t75
    elif pitch_offset_deg is not None:
        settings = np.radians(np.atleast_1d(np.asarray(pitch_offset_deg, float)))
    else:
        settings = np.zeros(1)
    if not np.all(np.isfinite(settings)):
        name = "beta75_deg" if beta75_deg is not None else "pitch_offset_deg"
        raise UserError(f"blade angles ({name}) must be finite numbers [deg]",
                        parameters=(name,), value=beta75_deg if beta75_deg is not None
                        else pitch_offset_deg)
    for name, given in (("beta75_deg", beta75_deg), ("pitch_offset_deg", pitch_offset_deg)):
        if given is not None and not np.all(np.abs(np.asarray(given, float)) < 90.0):
            raise UserError(f"{name} values must lie between -90 and 90 deg, got {given}",
                            parameters=(name,), value=given)
    # every combination, speed fastest: (rpm, setting, speed) (filled arrays: a fraction of
    # the cost of np.broadcast_arrays for the API's one point)
    combos = (rpm.size, settings.size, speeds.size)
    r, p, s = (_filled(a, combos) for a in (rpm[:, None, None], settings[None, :, None],
                                             speeds[None, None, :]))
    v = s * (r / 60.0) * prop.diameter_m if J is not None else s
    frames, reached = [], []
    for part in _chunks(v.size, CHUNK_POINTS):  # bounded memory for any sweep size
        vp, rp = v[part], r[part]
        if thrust_N is not None:
            res, reach = _trimmed(rotor, vp, rp, float(altitude_m), t75, float(thrust_N),
                                  beta75_range_deg, loss)
            reached.append(reach)
        else:
            op = _flight(vp, rp, float(altitude_m))
            res = analyze(rotor, op, p[None, part], loss)
        pitch = res.pitch[0]
        outside = res.sections_outside_trusted
        frames.append({
            "velocity_mps": vp, "altitude_m": np.full(vp.size, float(altitude_m)), "rpm": rp,
            "pitch_offset_deg": np.degrees(pitch), "beta75_deg": np.degrees(pitch + t75),
            "thrust_N": res.thrust[0], "torque_Nm": res.torque[0],
            "power_kW": res.power[0] / 1e3, "CT": res.CT[0], "CP": res.CP[0], "J": res.J[0],
            "eta": res.eta[0], "tip_mach": res.tip_mach[0], "valid": res.valid[0],
            "sections_outside_trusted_alpha": outside[0],
            "status": stall_status(res, rotor.polars, outside)[0],
            # every section within the compressibility model's Mach range / the database's
            # Reynolds levels (else the polar is frozen / clamped there: a flag, like stall)
            "mach_in_range": res.mach_in_range[0].all(axis=-1),
            "re_in_range": res.re_in_range[0].all(axis=-1),
        })
    columns = frames[0] if len(frames) == 1 else {
        c: np.concatenate([f[c] for f in frames]) for c in COLUMNS}
    if thrust_N is not None:
        _flag_unreachable(columns, np.concatenate(reached), rotor, float(altitude_m), t75,
                          float(thrust_N), beta75_range_deg, loss)
    return columns, int(settings.size)


def _flag_unreachable(columns, reach, rotor, altitude_m, t75, thrust_N, beta75_range_deg,
                      loss) -> None:
    """Mark the points of ``columns`` (in place) that the trim could not bring to
    ``thrust_N`` (``reach`` False) as :data:`UNREACHABLE` rows, with one InputWarning; no
    point within reach: the :class:`UserError` of the first (:func:`_out_of_reach`)."""
    out = np.flatnonzero(~reach)
    if out.size == 0:
        return
    j = int(out[0])
    error = _out_of_reach(rotor, float(columns["velocity_mps"][j]), float(columns["rpm"][j]),
                          altitude_m, t75, thrust_N, beta75_range_deg, loss)
    if out.size == reach.size:
        raise error
    for c in TRIMMED_COLUMNS:
        columns[c][out] = np.nan
    columns["valid"][out] = False
    columns["sections_outside_trusted_alpha"][out] = 0
    columns["mach_in_range"][out] = True
    columns["re_in_range"][out] = True
    columns["status"][out] = UNREACHABLE
    warning = InputWarning(f"{out.size} of {reach.size} points cannot reach the thrust "
                           f"(status {UNREACHABLE}, blade angle and power empty); the first: "
                           f"{error}")
    warning.parameters = error.parameters  # the CLI names its flags, as in the error
    warnings.warn(warning, stacklevel=4)


def _filled(x, shape) -> np.ndarray:
    """``x`` broadcast to ``shape`` as a new flat float array."""
    out = np.empty(shape)
    out[...] = x
    return out.reshape(-1)


def stall_status(res, polars, outside=None) -> np.ndarray:
    """(D, P) status text of BEM results ``res`` on the rotor's ``polars``: the case status
    (``ok``, ``beyond-data``, ...), and where that is ``ok`` but some section's angle of attack
    lies outside its trusted range (the schedule's rule, ``res.alpha_trusted``): ``stalled
    (k/S sections outside trusted alpha)`` when any lies above the range, else ``negative stall
    (k/S ...)`` (all below it). ``outside``: ``res.sections_outside_trusted`` when already
    known."""
    outside = res.sections_outside_trusted if outside is None else outside
    n_sections = res.alpha_trusted.shape[-1]
    text = np.array([STATUS_TEXT[int(k)] for k in res.status.ravel()], dtype=object)
    text = text.reshape(res.status.shape)
    flagged = np.nonzero((res.status == OK) & (outside > 0))
    if flagged[0].size == 0:
        return text
    above = np.any(~res.alpha_trusted & (res.alpha > polars.alpha_trusted_max[:, None, :]),
                   axis=-1)
    for idx in zip(*flagged, strict=True):
        kind = "stalled" if above[idx] else "negative stall"
        text[idx] = f"{kind} ({int(outside[idx])}/{n_sections} sections outside trusted alpha)"
    return text


@lru_cache(maxsize=64)
def _air(altitude_m: float) -> tuple[float, float, float]:
    """Density, speed of sound and kinematic viscosity of the ISA at one altitude [m] (a
    :class:`UserError` outside the model's range, not cached)."""
    atm = isa(np.array([altitude_m]))
    return (float(atm.density_kgpm3[0]), float(atm.speed_of_sound_mps[0]),
            float(atm.kinematic_viscosity_m2ps[0]))


def _flight(velocity, rpm, altitude_m: float) -> Operating:
    """``Operating.flight(velocity, rpm, altitude_m)`` for points (P,) at one altitude, the
    ISA state computed once per altitude (the same numbers: one point after another)."""
    v = np.asarray(velocity, dtype=float).reshape(1, -1)
    n = np.asarray(rpm, dtype=float).reshape(1, -1)
    air = np.empty((3, *v.shape))  # filled rows: cheaper than three np.full
    air.T[...] = _air(altitude_m)
    return Operating(v, n * math.pi / 30.0, *air)


def _trimmed(rotor, velocity, rpm, altitude_m, t75, thrust_N, beta75_range_deg, loss):
    """BEM result with the pitch trimmed to ``thrust_N`` and the (P,) mask of the points
    where it is within reach (``t75``: the twist at 75 % radius)."""
    if not (math.isfinite(thrust_N) and thrust_N > 0):
        raise UserError(f"thrust_N must be a positive number, got {thrust_N}",
                        parameters=("thrust_N",), value=thrust_N)
    lo_deg, hi_deg = beta75_range_deg
    if not (math.isfinite(lo_deg) and math.isfinite(hi_deg) and lo_deg < hi_deg):
        raise UserError(f"blade-angle range beta75_range_deg {lo_deg:g}..{hi_deg:g} deg must be "
                        "finite and increasing", parameters=("beta75_range_deg",),
                        value=beta75_range_deg)
    bounds = (math.radians(lo_deg) - t75, math.radians(hi_deg) - t75)
    op = _flight(velocity, rpm, altitude_m)
    trim = trim_pitch(rotor, op, thrust_N, pitch_bounds=bounds, loss=loss)
    return trim.result, trim.reachable[0]


def _out_of_reach(rotor, velocity, rpm, altitude_m, t75, thrust_N, beta75_range_deg,
                  loss) -> UserError:
    """The :class:`UserError` of a point (``velocity`` [m/s], ``rpm``) whose thrust trim
    cannot reach ``thrust_N``: the binding blade-angle bound, or the stall below the upper
    one, and the fix."""
    lo_deg, hi_deg = beta75_range_deg
    bounds = (math.radians(lo_deg) - t75, math.radians(hi_deg) - t75)
    where = f"at {velocity:.2f} m/s and {rpm:.0f} rpm"
    one = Operating.flight([velocity], [rpm], [altitude_m])
    at = [analyze(rotor, one, b, loss) for b in bounds]
    t_lo, t_hi = (float(r.thrust[0, 0]) for r in at)
    # the largest thrust of a valid BEM state over the range, and where it is
    scan = np.linspace(bounds[0], bounds[1], 16)
    many = Operating.flight(np.full(16, velocity), np.full(16, rpm), np.full(16, altitude_m))
    res = analyze(rotor, many, scan[None, :], loss)
    valid_t = np.where(res.status[0] == OK, res.thrust[0], -np.inf)
    k = int(np.argmax(valid_t))
    top = float(valid_t[k])
    if thrust_N < t_lo and int(at[0].status[0, 0]) == OK:  # a valid BEM state at the bound
        return UserError(f"thrust {thrust_N:.1f} N is not reachable {where}: the lower "
                         f"blade-angle bound binds (beta75 {lo_deg:g} deg already gives "
                         f"{t_lo:.1f} N); lower beta75_range_deg[0] or the rpm",
                         parameters=("beta75_range_deg[0]",))
    if k == scan.size - 1:
        why = f"the upper blade-angle bound binds (beta75 {hi_deg:g} deg gives {t_hi:.1f} N)"
        fix = "raise beta75_range_deg[1] or the rpm"
    else:
        why = (f"the blade stalls below the upper bound (at most {top:.1f} N near beta75 "
               f"{np.degrees(scan[k] + t75):.1f} deg within {lo_deg:g}..{hi_deg:g})")
        fix = "raise the rpm"
    return UserError(f"thrust {thrust_N:.1f} N is not reachable {where}: {why}; {fix} or lower "
                     "the thrust", parameters=("beta75_range_deg[1]", "thrust_N"), fix=fix)


def performance_groups(table: pd.DataFrame):
    """``(label, rows)`` of each curve of a table: one per rpm and, with several blade
    settings, per setting (its constant beta75)."""
    several = table.attrs.get("settings", 1) > 1
    keys = ["rpm", table.beta75_deg.round(4).rename("setting")] if several else ["rpm"]
    for key, rows in table.groupby(keys, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        label = f"{key[0]:.0f} rpm" + (f", beta75 {key[1]:.1f} deg" if several else "")
        yield label, rows
