"""Data types of the numpy BEM: batched rotor geometry, operating points, results, status.

Array layout: rotor geometry ``(D, 1, S)``, operating points ``(D or 1, P)``, section
results ``(D, P, S)``, rotor results ``(D, P)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from propsched.atmosphere import isa
from propsched.geometry import twist75
from propsched.polars import PolarTable

# case status codes (BEMResult.status)
OK = 0
WINDMILL = 1  # thrust or power <= 0: windmilling / braking state
REVERSE = 2  # inflow solution only outside the propeller region 0 < phi < pi/2
BEYOND_DATA = 3  # some section's alpha outside its polar's data range
NOT_CONVERGED = 4  # no sign change of the residual found
STATUS_TEXT = {OK: "ok", WINDMILL: "windmill", REVERSE: "reverse-flow",
               BEYOND_DATA: "beyond-data", NOT_CONVERGED: "not-converged"}

#: alpha tolerance [rad] of the polar data/trusted range checks
ALPHA_RANGE_TOL = 1e-9


@dataclass(frozen=True)
class Rotor:
    """Batched rotor geometry: ``D`` designs of ``S`` sections each (SI units)."""

    r: np.ndarray  # (D, 1, S) [m]
    dr: np.ndarray  # (D, 1, S) [m]
    chord: np.ndarray  # (D, 1, S) [m]
    twist: np.ndarray  # (D, 1, S) [rad]
    blades: np.ndarray  # (D, 1, 1)
    r_tip: np.ndarray  # (D, 1, 1) [m]
    r_hub: np.ndarray  # (D, 1, 1) [m]
    polars: PolarTable  # tables (D, S, n_alpha), or an analytic polar with the same interface

    @property
    def diameter(self) -> np.ndarray:
        return 2.0 * self.r_tip[..., 0]  # (D, 1)

    @property
    def twist75(self) -> np.ndarray:
        """(D, 1) twist at 75 % radius (:func:`propsched.geometry.twist75`): the blade angle
        ``beta_75`` is this plus the collective pitch."""
        return twist75(self.r[:, 0, :] / self.r_tip[:, 0, :], self.twist[:, 0, :])[:, None]

    @classmethod
    def from_arrays(cls, r, dr, chord, twist, blades, r_tip, r_hub, polars):
        """Build from (D, S) section arrays and (D,) rotor arrays (1-D inputs mean D = 1).

        ``polars`` is a :class:`PolarTable` ((S, n_alpha) tables are given a design axis) or any
        callable ``alpha -> (cl, cd)`` with ``alpha_data_*``/``alpha_trusted_*`` (D, S) arrays."""
        sec = [np.atleast_2d(np.asarray(v, dtype=float))[:, None, :] for v in (r, dr, chord,
                                                                               twist)]
        rot = [np.atleast_1d(np.asarray(v, dtype=float)).reshape(-1, 1, 1)
               for v in (blades, r_tip, r_hub)]
        if isinstance(polars, PolarTable) and polars.cl.ndim == 2:
            polars = PolarTable.stack([polars])
        return cls(*sec, *rot, polars=polars)

    @classmethod
    def from_propellers(cls, propellers) -> Rotor:
        """Stack propellers with equal section counts into one batch."""
        secs = [p.sections() for p in propellers]
        return cls.from_arrays(
            np.stack([s.r_m for s in secs]), np.stack([s.dr_m for s in secs]),
            np.stack([s.chord_m for s in secs]), np.stack([s.twist_rad for s in secs]),
            [p.blades for p in propellers], [p.radius_m for p in propellers],
            [p.hub_radius_m for p in propellers],
            PolarTable.stack([p.polar_table() for p in propellers]))


@dataclass(frozen=True)
class Operating:
    """Operating points ``(D or 1, P)``: flight speed, rotational speed, ISA air."""

    velocity: np.ndarray  # [m/s]
    omega: np.ndarray  # [rad/s]
    rho: np.ndarray  # [kg/m^3]
    speed_of_sound: np.ndarray  # [m/s]
    nu: np.ndarray  # [m^2/s]

    @classmethod
    def flight(cls, velocity, rpm, altitude=0.0) -> Operating:
        """Broadcast velocity [m/s], rpm and ISA altitude [m] to 2-D (D or 1, P) arrays."""
        v, n, h = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in
                                        (velocity, rpm, altitude)))
        if v.ndim < 2:
            v, n, h = (np.atleast_1d(x)[None, :] for x in (v, n, h))
        atm = isa(h)
        return cls(v, n * math.pi / 30.0, atm.density_kgpm3, atm.speed_of_sound_mps,
                   atm.kinematic_viscosity_m2ps)

    def points(self, block: slice, n_points: int) -> Operating:
        """The operating points ``block`` (a slice of the point axis, of ``n_points`` points
        after broadcasting)."""
        return Operating(*(np.broadcast_to(x, (x.shape[0], n_points))[:, block]
                           for x in (self.velocity, self.omega, self.rho, self.speed_of_sound,
                                     self.nu)))

    def with_omega(self, omega) -> Operating:
        shape = np.broadcast_shapes(np.shape(omega), self.velocity.shape)
        b = lambda x: np.broadcast_to(x, shape)  # noqa: E731
        return Operating(b(self.velocity), b(omega), b(self.rho), b(self.speed_of_sound),
                         b(self.nu))


@dataclass
class BEMResult:
    """Rotor results ``(D, P)`` and section results ``(D, P, S)`` (SI units)."""

    thrust: np.ndarray
    torque: np.ndarray
    power: np.ndarray
    CT: np.ndarray
    CQ: np.ndarray
    CP: np.ndarray
    J: np.ndarray
    eta: np.ndarray
    tip_mach: np.ndarray
    pitch: np.ndarray
    converged: np.ndarray
    status: np.ndarray
    phi: np.ndarray
    alpha: np.ndarray
    re: np.ndarray
    mach: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    a: np.ndarray
    ap: np.ndarray
    dT_dr: np.ndarray
    dQ_dr: np.ndarray
    alpha_trusted: np.ndarray  # (D, P, S) bool: alpha within the polar's trusted range
    #: (D, P, S) bool: element Re within the polar database's levels (else clamped to them)
    re_in_range: np.ndarray
    #: (D, P, S) bool: element Mach within the compressibility model's range
    mach_in_range: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        return self.status == OK

    @property
    def sections_outside_trusted(self) -> np.ndarray:
        """(D, P) number of sections whose angle of attack lies outside their polar's trusted
        range (``alpha_trusted`` false): the schedule requires none at every step, ``analyze``
        reports the count."""
        return np.sum(~self.alpha_trusted, axis=-1)

    def take(self, index) -> BEMResult:
        """Sub-select rotor cases with a numpy index on the (D, P) axes."""
        return BEMResult(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    def put(self, index, other: BEMResult) -> None:
        """Overwrite the rotor cases ``index`` (a numpy index on the (D, P) axes) with the
        cases of ``other`` (in place; ``other`` holds exactly those cases)."""
        for f in fields(self):
            getattr(self, f.name)[index] = getattr(other, f.name)


def alpha_in_range(alpha, lo, hi) -> np.ndarray:
    """(D, P, S) alpha within the (D, S) range ``[lo, hi]`` (to :data:`ALPHA_RANGE_TOL`)."""
    return (alpha >= lo[:, None, :] - ALPHA_RANGE_TOL) & (alpha <= hi[:, None, :] + ALPHA_RANGE_TOL)


def case_status(thrust, power, alpha, polars, region, converged) -> np.ndarray:
    """Status (D, P) of rotor cases from their thrust, power, section angles of attack
    (checked against the polar's data range), inflow regions and convergence flags
    (D, P, S); later rules override earlier ones."""
    in_data = alpha_in_range(alpha, polars.alpha_data_min, polars.alpha_data_max)
    status = np.full(np.shape(thrust), OK, dtype=np.int8)
    status = np.where((thrust <= 0) | (power <= 0), WINDMILL, status)
    status = np.where(~in_data.all(axis=-1), BEYOND_DATA, status)
    status = np.where((region > 0).any(axis=-1), REVERSE, status)
    return np.where(~converged.all(axis=-1), NOT_CONVERGED, status).astype(np.int8)


@dataclass
class TrimResult:
    """Pitch trimmed to a required thrust; ``reachable`` False where no pitch gives it
    (``max_thrust`` then says how much thrust the scan found); ``converged`` False where the
    returned pitch does not give it to the tolerance (unreachable, or the solver stopped
    short: the caller decides what such a case means)."""

    pitch: np.ndarray  # (D, P) [rad]
    result: BEMResult
    reachable: np.ndarray  # (D, P) bool
    converged: np.ndarray  # (D, P) bool: thrust within rtol (or the pitch bracketed to xtol)
    max_thrust: np.ndarray  # (D, P) [N], largest thrust seen in the pitch scan
    slope: np.ndarray  # (D, P) [N/rad], d thrust / d pitch near the trim (NaN: not known)


@dataclass
class MinPowerResult:
    """Minimum shaft power over rpm and pitch for a required thrust."""

    rpm: np.ndarray  # (D, P)
    pitch: np.ndarray  # (D, P) [rad]
    power: np.ndarray  # (D, P) [W] (inf where infeasible)
    feasible: np.ndarray  # (D, P) bool
    result: BEMResult
    max_thrust: np.ndarray | None = None  # (D, P) [N] largest valid thrust met in the search
    #: (D, P) bool: the rpm search converged to its tolerance (or to a limit optimum) within
    #: its ``n_refine`` budget; False where the budget ran out (or a grid search, infeasible)
    rpm_converged: np.ndarray | None = None


def tip_mach_rpm(radius_m, velocity, speed_of_sound, tip_mach_max: float) -> np.ndarray:
    """Largest rpm keeping the helical tip Mach ``sqrt(V^2 + (Omega R)^2)/a <= tip_mach_max``."""
    vt2 = (tip_mach_max * np.asarray(speed_of_sound)) ** 2 - np.asarray(velocity) ** 2
    return np.sqrt(np.maximum(vt2, 0.0)) / np.asarray(radius_m) * 30.0 / math.pi


def max_rpm_for_tip_mach(rotor: Rotor, velocity, speed_of_sound, tip_mach_max: float):
    """:func:`tip_mach_rpm` for every design of a batched rotor, shape (D, P)."""
    return tip_mach_rpm(rotor.r_tip[..., 0], velocity, speed_of_sound, tip_mach_max)

