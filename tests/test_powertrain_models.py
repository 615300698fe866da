"""Powertrain models: the DC motor and the corrected Willans turboshaft against hand
calculations of their defining equations, the maps through their grid values, one function on
numpy arrays and CasADi symbols (same numbers), exact derivatives against finite differences,
and the bundled files."""

import math

import numpy as np
import pytest

from propsched.powertrain import (
    DCMotor,
    Gearbox,
    MotorMap,
    Powertrain,
    Turboshaft,
    TurboshaftMap,
    load_powertrain,
)
from propsched.powertrain.models import total_conditions
from propsched.powertrain.symbolic import consumption_derivatives, evaluate_derivatives

MOTOR = DCMotor(kv_rpm_per_V=9.5493, resistance_ohm=0.0375, no_load_current_A=1.0,
                no_load_current_per_krpm_A=1.0, controller_efficiency=0.98)


def test_dc_motor_matches_the_first_order_model_by_hand():
    # Drela's model: I = Q Kv + I0, V = Omega / Kv + I R, battery power V I / eta_c
    omega, power = 2350 * math.pi / 30, 49.2e3
    kv = 9.5493 * math.pi / 30  # rad/s per V
    torque = power / omega
    current = torque * kv + 1.0 + 1.0 * 2.35
    volts = omega / kv + current * 0.0375
    expected = volts * current / 0.98
    assert MOTOR.consumption(np.array([omega]), np.array([power]))[0] == pytest.approx(
        expected, rel=1e-12)
    # the E-811-class constants give 95.4 % motor efficiency at the continuous rating
    assert power / (expected * 0.98) == pytest.approx(0.954, abs=5e-4)


def test_turboshaft_gives_its_rated_sfc_at_sea_level_static_and_best_speed():
    ts = Turboshaft(rated_power_W=1e6, rated_sfc_kg_per_Ws=0.3 / 3.6e6, idle_fraction=0.25,
                    best_rpm=20000.0, speed_k=1.0)
    cond = total_conditions(np.zeros(1), np.zeros(1))
    np.testing.assert_allclose(cond, [[1.0, 1.0]], rtol=1e-12)  # ISA sea level, static
    omega = np.array([20000 * math.pi / 30])
    col = [cond[:, 0], cond[:, 1]]
    rated = ts.consumption(omega, np.array([1e6]), col)[0]
    assert rated == pytest.approx(0.3 * 1000 / 3600, rel=1e-12)  # 0.3 kg/kWh x 1000 kW
    idle = ts.consumption(omega, np.array([0.0]), col)[0]
    assert idle == pytest.approx(0.25 * rated, rel=1e-12)
    # 80 % of the best speed: the turbine gives 1 - 0.2^2 = 96 % of its best efficiency, so the
    # gas generator's share of the fuel grows by 1 / 0.96
    slow = ts.consumption(0.8 * omega, np.array([1e6]), col)[0]
    assert slow - idle == pytest.approx((rated - idle) / 0.96, rel=1e-12)


def test_total_conditions_follow_the_isa_and_ideal_ram_recovery():
    cond = total_conditions(np.array([5182.0]), np.array([141.0]))
    # ISA troposphere by hand: T = T0 + L h, p / p0 = (T / T0)^(-g / (L R)), a = sqrt(g R T)
    t = 288.15 - 0.0065 * 5182.0
    p_ratio = (t / 288.15) ** (9.80665 / (0.0065 * 287.05287))
    mach2 = 141.0 ** 2 / (1.4 * 287.05287 * t)
    ram = 1 + 0.2 * mach2
    assert cond[0, 0] == pytest.approx(p_ratio * ram ** 3.5, rel=1e-9)
    assert cond[0, 1] == pytest.approx(math.sqrt(t / 288.15 * ram), rel=1e-9)


def test_gearbox_moves_speed_and_power_to_the_engine_side():
    pt = Powertrain("t", MOTOR, Gearbox(ratio=2.0, efficiency=0.95))
    op = pt.operating_point(np.array([1000.0]), np.array([19e3]), np.zeros(1), np.zeros(1))
    assert op["rpm"][0] == 2000.0
    assert op["power_W"][0] == pytest.approx(20e3, rel=1e-12)
    assert op["torque_Nm"][0] == pytest.approx(20e3 / (2000 * math.pi / 30), rel=1e-12)
    direct = MOTOR.consumption(np.array([2000 * math.pi / 30]), np.array([20e3]))[0]
    assert op["consumption"][0] == pytest.approx(direct, rel=1e-12)


def _grid_motor():
    rpm = np.array([500.0, 1000, 1500, 2000, 2500])
    torque = np.array([10.0, 60, 110, 160, 210])
    eta = 0.80 + 0.1 * np.outer(np.sin(rpm / 2500), np.cos(torque / 400))
    return MotorMap(tuple(rpm), tuple(torque), tuple(eta.ravel()), 0.97), rpm, torque, eta


def test_maps_pass_through_their_grid_values():
    mm, rpm, torque, eta = _grid_motor()
    R, Q = np.meshgrid(rpm, torque, indexing="ij")
    got = mm.motor_efficiency(R.ravel() * math.pi / 30, Q.ravel() * R.ravel() * math.pi / 30)
    np.testing.assert_allclose(got, eta.ravel(), rtol=1e-10)
    alt = np.array([0.0, 2000, 4000])
    power = np.array([100.0, 400, 700, 1000])
    rpm3 = np.array([18000.0, 20000, 22000])
    f = (0.02 + 1e-4 * power[None, :, None] * (1 + 0.1 * (rpm3[:, None, None] / 20000 - 1) ** 2)
         * (1 - 2e-5 * alt[None, None, :]))
    f = np.broadcast_to(f, (3, 4, 3))
    tm = TurboshaftMap(tuple(rpm3), tuple(power), tuple(alt), tuple(f.ravel()))
    A, B, C = np.meshgrid(rpm3, power, alt, indexing="ij")
    got = tm.consumption(A.ravel() * math.pi / 30, B.ravel() * 1e3, [C.ravel()])
    np.testing.assert_allclose(got, f.ravel(), rtol=1e-10)


@pytest.mark.parametrize("name", ["dc", "motor_map", "turboshaft", "turboshaft_map"])
def test_one_function_on_numpy_and_casadi_with_exact_derivatives(name):
    if name == "dc":
        pt = Powertrain("m", MOTOR, Gearbox(1.0, 1.0))
        alt, v, rpm, power = np.zeros(3), np.zeros(3), [900.0, 1700, 2400], [5e3, 30e3, 55e3]
    elif name == "motor_map":
        pt = Powertrain("m", _grid_motor()[0])
        alt, v, rpm, power = np.zeros(3), np.zeros(3), [700.0, 1300, 2200], [3e3, 10e3, 30e3]
    elif name == "turboshaft":
        pt = load_powertrain("pw127_class")
        alt, v = np.array([0.0, 3000, 5182]), np.array([62.0, 110, 141])
        rpm, power = [1212.0, 1050, 984], [1.9e6, 1.2e6, 0.9e6]
    else:
        rpm3, p, a = (18000.0, 20000, 22000, 24000), (100.0, 400, 700, 1000), (0.0, 3000, 6000)
        R, P, A = np.meshgrid(rpm3, p, a, indexing="ij")
        f = 0.02 + 1e-4 * P * (1 + 0.3 * (R / 21000 - 1) ** 2) * (1 - 2e-5 * A)
        pt = Powertrain("t", TurboshaftMap(rpm3, p, a, tuple(f.ravel())), Gearbox(10.0, 0.98))
        alt, v, rpm, power = np.array([500.0, 2500, 5000]), np.zeros(3), [1900.0, 2100, 2300], \
            [2e5, 5e5, 8e5]
    rpm, power = np.asarray(rpm), np.asarray(power)
    omega = rpm * math.pi / 30
    cond = pt.conditions(alt, v)
    numeric = pt.consumption_of_steps(rpm, power, alt, v)
    fun = consumption_derivatives(pt, 3)
    d = evaluate_derivatives(fun, omega, power, cond)
    np.testing.assert_allclose(d[0], numeric, rtol=1e-12)  # the same function on symbols

    def f(om, pw):
        return pt.consumption(om, pw, [cond[:, k] for k in range(cond.shape[1])])

    ho, hp = 1e-4 * omega, 1e-4 * power  # central differences: error ~h^2, well below 1e-5
    fo = (f(omega + ho, power) - f(omega - ho, power)) / (2 * ho)
    fp = (f(omega, power + hp) - f(omega, power - hp)) / (2 * hp)
    np.testing.assert_allclose(d[1], fo, rtol=1e-5, atol=1e-9 * np.abs(numeric / omega).max())
    np.testing.assert_allclose(d[2], fp, rtol=1e-5, atol=1e-12)
    foo = (f(omega + ho, power) - 2 * numeric + f(omega - ho, power)) / ho ** 2
    fop = (f(omega + ho, power + hp) - f(omega + ho, power - hp) - f(omega - ho, power + hp)
           + f(omega - ho, power - hp)) / (4 * ho * hp)
    scale_oo = np.abs(numeric).max() / omega.min() ** 2
    np.testing.assert_allclose(d[3], foo, rtol=1e-3, atol=1e-4 * scale_oo)
    np.testing.assert_allclose(d[4], fop, rtol=1e-3,
                               atol=1e-4 * np.abs(numeric).max() / (omega.min() * power.min()))


def test_bundled_powertrains_load_with_their_public_figures():
    pw = load_powertrain("pw127_class")
    assert pw.kind == "fuel" and pw.limits.max_power_W == 2051e3
    assert pw.propeller_rpm_range()[1] == pytest.approx(1212.0)
    e = load_powertrain("e811_class")
    assert e.kind == "electric" and e.battery_kWh == 24.8
    assert e.limits.max_power_W == 57.6e3 and e.limits.max_rpm == 2500.0
    # the torque limit is the takeoff power at the top speed
    assert e.limits.max_torque_Nm == pytest.approx(57.6e3 / (2500 * math.pi / 30), rel=3e-3)
    assert load_powertrain("paper_turboshaft").kind == "fuel"
