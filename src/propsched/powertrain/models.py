"""Powertrain models: what the engine or motor consumes to give the propeller its shaft power.

Every model is a small frozen dataclass with one smooth consumption function written once and
usable on numpy arrays and on CasADi symbols (the house rule: physics once). The analytic
models use arithmetic and :func:`_sqrt` only; the measured maps are CasADi B-spline
interpolants (``casadi.interpolant(..., "bspline", ...)``), called numerically on numpy arrays
(:func:`_call_map`) and symbolically in the mission NLP. Conditions that depend on the flight
only (altitude, speed) are numbers per step: :meth:`conditions` turns them into the columns
the consumption function takes, so the NLP sees them as data.

Units: SI inside (rad/s, W, N m, kg/s). The sign convention: ``power`` is the shaft power the
source delivers (>= 0); the consumption of an electric source is the battery power [W], of a
turboshaft the fuel flow [kg/s].

Sources of the equations:

* DC motor: the standard first-order model (M. Drela, "First-Order DC Electric Motor Model",
  MIT Aero & Astro, 2007; the QPROP/QMIL motor model): ``Q = (I - I0(Omega)) / Kv``,
  ``V = Omega / Kv + I R``, electric power ``V I``; controller efficiency constant.
* Turboshaft: a Willans line in corrected (referred) parameters, ``mdot / (delta_t
  sqrt(theta_t)) = m_idle + b P_gas / (delta_t sqrt(theta_t))`` (the Willans approximation:
  L. Guzzella, A. Sciarretta, *Vehicle Propulsion Systems*, 3rd ed., Springer 2013, sec. 3.2;
  corrected parameters: H.I.H. Saravanamuttoo et al., *Gas Turbine Theory*, 7th ed., ch. 4
  and 9), total conditions from the ISA and the flight Mach number (ideal ram recovery). The
  free power turbine's efficiency falls off its best speed as ``1 - k (n - 1)^2`` with
  ``n = N / N_best`` (the blade-speed-ratio parabola of a turbine stage at fixed gas
  conditions, ``k = 1`` for an ideal impulse stage: S.L. Dixon, C.A. Hall, *Fluid Mechanics
  and Thermodynamics of Turbomachinery*, 7th ed., ch. 4), so the gas generator must give
  ``P_gas = P / (1 - k (n - 1)^2)``.
* Gearbox: a constant ratio (engine / propeller speed) and efficiency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from propsched.atmosphere import GAMMA, P0, T0, isa

RPM_PER_RAD_S = 30.0 / math.pi


def _symbolic(x) -> bool:
    return type(x).__module__.startswith("casadi")


def _sqrt(x):
    """Square root of a numpy array or a CasADi symbol."""
    if _symbolic(x):
        import casadi as ca

        return ca.sqrt(x)
    return np.sqrt(x)


def bspline(name: str, axes, values):
    """CasADi B-spline interpolant through ``values`` on the grid ``axes`` (cubic along every
    axis with at least 4 values, else of degree ``n - 1``: linear through 2 values)."""
    import casadi as ca

    values = np.asarray(values, float)
    return ca.interpolant(name, "bspline", [list(map(float, a)) for a in axes],
                          values.ravel(order="F").tolist(),
                          {"degree": [min(3, len(a) - 1) for a in axes]})


def _call_map(fun, axes, *args):
    """A CasADi interpolant of ``len(args)`` inputs at the points ``args``: numerically on numpy
    arrays (mapped over the points), symbolically on CasADi symbols. Every input is clamped to
    its grid axis (CasADi's B-spline is zero outside the grid): past its edges the map keeps
    its edge values; the powertrain's limits should keep the schedule inside the map."""
    if any(_symbolic(a) for a in args):
        import casadi as ca

        return fun(ca.vertcat(*[ca.fmin(ca.fmax(a, ax[0]), ax[-1])
                                for a, ax in zip(args, axes, strict=True)]))
    arrays = np.broadcast_arrays(*[np.clip(np.asarray(a, dtype=float), ax[0], ax[-1])
                                   for a, ax in zip(args, axes, strict=True)])
    shape = arrays[0].shape
    pts = np.vstack([a.ravel() for a in arrays])
    if pts.shape[1] == 0:
        return np.zeros(shape)
    return np.asarray(fun.map(pts.shape[1])(pts)).reshape(shape)


@dataclass(frozen=True)
class Gearbox:
    """A constant-ratio gearbox: ``ratio`` = engine speed / propeller speed, power
    efficiency ``efficiency`` (engine power = propeller power / efficiency)."""

    ratio: float = 1.0
    efficiency: float = 1.0

    def engine_speed(self, omega_prop):
        return self.ratio * omega_prop

    def engine_power(self, power_prop):
        return power_prop / self.efficiency


@dataclass(frozen=True)
class Limits:
    """The source's limits at its own shaft (engine side of the gearbox; None: none)."""

    max_rpm: float | None = None
    min_rpm: float | None = None
    max_torque_Nm: float | None = None
    max_power_W: float | None = None


@dataclass(frozen=True)
class DCMotor:
    """Electric motor + controller, the first-order DC model (module docstring).

    ``kv_rpm_per_V`` speed constant, ``resistance_ohm`` winding (+ controller) resistance,
    no-load current ``I0 = no_load_current_A + no_load_current_per_krpm_A rpm / 1000``,
    ``controller_efficiency`` battery power -> motor terminals."""

    kv_rpm_per_V: float
    resistance_ohm: float
    no_load_current_A: float
    no_load_current_per_krpm_A: float = 0.0
    controller_efficiency: float = 1.0
    kind = "electric"

    @property
    def kv_si(self) -> float:
        """Speed constant [rad/s per V]."""
        return self.kv_rpm_per_V / RPM_PER_RAD_S

    def conditions(self, altitude_m, speed_mps) -> np.ndarray:
        return np.zeros((np.size(altitude_m), 0))

    def consumption(self, omega, power, cond=None):
        """Battery power [W] for shaft power ``power`` [W] at ``omega`` [rad/s]."""
        kv = self.kv_si
        i0 = self.no_load_current_A + self.no_load_current_per_krpm_A * omega \
            * (RPM_PER_RAD_S / 1000.0)
        current = power / omega * kv + i0
        volts = omega / kv + current * self.resistance_ohm
        return volts * current / self.controller_efficiency


@dataclass(frozen=True)
class MotorMap:
    """Electric motor with a measured efficiency map ``eta(rpm, torque)`` (B-spline through
    the grid) and a constant controller efficiency: battery power = P / (eta eta_c)."""

    rpm: tuple
    torque_Nm: tuple
    efficiency: tuple  # row-major (rpm, torque) grid
    controller_efficiency: float = 1.0
    kind = "electric"
    _fun: object = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        eta = np.asarray(self.efficiency, float).reshape(len(self.rpm), len(self.torque_Nm))
        object.__setattr__(self, "_fun", bspline("motor_eta", [self.rpm, self.torque_Nm], eta))

    def conditions(self, altitude_m, speed_mps) -> np.ndarray:
        return np.zeros((np.size(altitude_m), 0))

    def motor_efficiency(self, omega, power):
        return _call_map(self._fun, (self.rpm, self.torque_Nm), omega * RPM_PER_RAD_S,
                         power / omega)

    def consumption(self, omega, power, cond=None):
        return power / (self.motor_efficiency(omega, power) * self.controller_efficiency)


def total_conditions(altitude_m, speed_mps) -> np.ndarray:
    """``(delta_t, sqrt(theta_t))`` (N, 2): total pressure and temperature ratios to the ISA
    sea-level values, ideal ram recovery at the flight Mach number."""
    atm = isa(np.asarray(altitude_m, float))
    mach2 = (np.asarray(speed_mps, float) / atm.speed_of_sound_mps) ** 2
    ram = 1.0 + 0.5 * (GAMMA - 1.0) * mach2
    delta = atm.pressure_Pa / P0 * ram ** (GAMMA / (GAMMA - 1.0))
    theta = atm.temperature_K / T0 * ram
    return np.column_stack([np.atleast_1d(delta), np.atleast_1d(np.sqrt(theta))])


@dataclass(frozen=True)
class Turboshaft:
    """Free-turbine turboshaft, corrected Willans line + power-turbine speed effect (module
    docstring). ``rated_power_W`` and ``rated_sfc_kg_per_Ws`` at sea-level static (ISA),
    ``idle_fraction`` the fuel flow at zero power as a fraction of the rated fuel flow,
    ``best_rpm`` the power-turbine speed of best efficiency (engine shaft), ``speed_k`` the
    parabola coefficient ``k``."""

    rated_power_W: float
    rated_sfc_kg_per_Ws: float
    idle_fraction: float
    best_rpm: float
    speed_k: float = 1.0
    kind = "fuel"

    def conditions(self, altitude_m, speed_mps) -> np.ndarray:
        return total_conditions(altitude_m, speed_mps)

    def turbine_factor(self, omega):
        """Power-turbine efficiency relative to its best, ``1 - k (n - 1)^2``."""
        n = omega * RPM_PER_RAD_S / self.best_rpm
        return 1.0 - self.speed_k * (n - 1.0) ** 2

    def consumption(self, omega, power, cond):
        """Fuel flow [kg/s]; ``cond`` columns ``(delta_t, sqrt(theta_t))``."""
        scale = cond[0] * cond[1]  # delta_t sqrt(theta_t)
        m_rated = self.rated_sfc_kg_per_Ws * self.rated_power_W
        slope = (1.0 - self.idle_fraction) * self.rated_sfc_kg_per_Ws
        return self.idle_fraction * m_rated * scale + slope * power / self.turbine_factor(omega)


@dataclass(frozen=True)
class TurboshaftMap:
    """Turboshaft from a user map ``fuel_flow(rpm, power, altitude)`` (B-spline through the
    grid; engine shaft rpm, kW, m, kg/s). The flight speed does not enter."""

    rpm: tuple
    power_kW: tuple
    altitude_m: tuple
    fuel_flow_kgps: tuple  # row-major (rpm, power, altitude) grid
    kind = "fuel"
    _fun: object = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        f = np.asarray(self.fuel_flow_kgps, float).reshape(len(self.rpm), len(self.power_kW),
                                                          len(self.altitude_m))
        object.__setattr__(self, "_fun", bspline("fuel_flow", [self.rpm, self.power_kW,
                                                               self.altitude_m], f))

    def conditions(self, altitude_m, speed_mps) -> np.ndarray:
        return np.asarray(altitude_m, float).reshape(-1, 1)

    def consumption(self, omega, power, cond):
        return _call_map(self._fun, (self.rpm, self.power_kW, self.altitude_m),
                         omega * RPM_PER_RAD_S, power / 1e3, cond[0])


@dataclass(frozen=True)
class Powertrain:
    """A source (motor or turboshaft) behind a gearbox, with the source's limits.

    :meth:`consumption` is the one function of propeller speed and shaft power the schedule
    minimises (battery power [W] or fuel flow [kg/s]); :meth:`operating_point` gives the
    engine-side speed, torque, power and efficiency of the schedule CSVs."""

    name: str
    source: object
    gearbox: Gearbox = Gearbox()
    limits: Limits = Limits()
    battery_kWh: float | None = None
    file: str = ""

    @property
    def kind(self) -> str:
        """``electric`` (battery power, W) or ``fuel`` (fuel flow, kg/s)."""
        return self.source.kind

    def conditions(self, altitude_m, speed_mps) -> np.ndarray:
        """Per-step flight conditions the consumption takes (N, k)."""
        return self.source.conditions(altitude_m, speed_mps)

    def consumption(self, omega_prop, power_prop, cond):
        """Battery power [W] or fuel flow [kg/s] for propeller shaft power ``power_prop`` [W]
        at propeller speed ``omega_prop`` [rad/s]; ``cond`` the columns of
        :meth:`conditions` (a sequence: numpy columns or CasADi symbols)."""
        return self.source.consumption(self.gearbox.engine_speed(omega_prop),
                                       self.gearbox.engine_power(power_prop), cond)

    def consumption_of_steps(self, rpm_prop, power_prop, altitude_m, speed_mps) -> np.ndarray:
        """:meth:`consumption` of mission steps (numpy; rpm, W, m, m/s)."""
        cond = self.conditions(altitude_m, speed_mps)
        omega = np.asarray(rpm_prop, float) / RPM_PER_RAD_S
        return np.asarray(self.consumption(omega, np.asarray(power_prop, float),
                                           [cond[:, k] for k in range(cond.shape[1])]),
                          dtype=float)

    def operating_point(self, rpm_prop, power_prop, altitude_m, speed_mps) -> dict:
        """Engine-side speed [rpm], torque [N m], shaft power [W], consumption and the
        efficiency ``shaft power / consumption`` (electric: battery to propeller shaft incl.
        gearbox; fuel: the specific fuel consumption [kg/(W s)] instead) of mission steps."""
        rpm_prop = np.asarray(rpm_prop, float)
        power_prop = np.asarray(power_prop, float)
        rpm_e = self.gearbox.ratio * rpm_prop
        p_e = power_prop / self.gearbox.efficiency
        rate = self.consumption_of_steps(rpm_prop, power_prop, altitude_m, speed_mps)
        out = {"rpm": rpm_e, "torque_Nm": p_e / (rpm_e / RPM_PER_RAD_S), "power_W": p_e,
               "consumption": rate}
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.kind == "electric":
                out["efficiency"] = power_prop / rate
            else:
                out["sfc_kg_per_Ws"] = rate / p_e
        return out

    def violations(self, rpm_prop, power_prop, rtol: float = 0.0) -> np.ndarray:
        """Per step, whether the engine-side speed, torque or power exceeds a limit by more
        than ``rtol`` (relative)."""
        lim = self.limits
        rpm_e = self.gearbox.ratio * np.asarray(rpm_prop, float)
        p_e = np.asarray(power_prop, float) / self.gearbox.efficiency
        bad = np.zeros(rpm_e.shape, dtype=bool)
        if lim.max_rpm is not None:
            bad |= rpm_e > lim.max_rpm * (1 + rtol)
        if lim.min_rpm is not None:
            bad |= rpm_e < lim.min_rpm * (1 - rtol)
        if lim.max_power_W is not None:
            bad |= p_e > lim.max_power_W * (1 + rtol)
        if lim.max_torque_Nm is not None:
            bad |= p_e / (rpm_e / RPM_PER_RAD_S) > lim.max_torque_Nm * (1 + rtol)
        return bad

    def limit_text(self) -> str:
        """The power and torque limits in words (engine / motor shaft)."""
        lim = self.limits
        parts = ([] if lim.max_power_W is None else [f"power limit {lim.max_power_W / 1e3:g} kW"]) \
            + ([] if lim.max_torque_Nm is None else [f"torque limit {lim.max_torque_Nm:g} N m"])
        return " / ".join(parts) or "limits"

    def propeller_rpm_range(self) -> tuple[float | None, float | None]:
        """The source's speed limits at the propeller [rpm]."""
        lim, r = self.limits, self.gearbox.ratio
        return (None if lim.min_rpm is None else lim.min_rpm / r,
                None if lim.max_rpm is None else lim.max_rpm / r)
