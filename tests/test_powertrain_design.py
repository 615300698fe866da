"""The design stage's mission objective with a powertrain: the minimum-power search
(``propsched.bem.min_power``) minimises a given cost instead of the shaft power, and a
requirements [mission] table naming a powertrain makes the objective its fuel or battery
energy."""

import math
from pathlib import Path

import numpy as np
import pytest

from propsched.bem import Operating, Rotor, min_power, trim_pitch
from propsched.design.requirements import load_requirements
from propsched.errors import UserError
from propsched.geometry import load_propeller

ROOT = Path(__file__).resolve().parents[1]
#: paper takeoff point (Table 2): 11 135 N per propeller at 47.3 m/s, sea level
V, H, T = 47.30, 0.0, 11135.0
#: the blade angle at 3/4 radius within 0..65 deg (the paper's takeoff bounds)
TW75 = load_propeller(None).twist75_rad
PITCH = (-TW75, math.radians(65.0) - TW75)


@pytest.fixture(scope="module")
def rotor():
    return Rotor.from_propellers([load_propeller(None)])


def test_a_scaled_power_cost_finds_the_same_minimum(rotor):
    plain = min_power(rotor, V, H, T, rpm_bounds=(1000.0, 3000.0), pitch_bounds=PITCH)
    scaled = min_power(rotor, V, H, T, rpm_bounds=(1000.0, 3000.0), pitch_bounds=PITCH,
                       cost=lambda rpm, power, cases: 2.5 * power)
    # Brent's parabolic steps round differently on a scaled function: the same minimum to
    # 1e-6 (measured 7e-8 relative in rpm)
    assert scaled.rpm[0, 0] == pytest.approx(plain.rpm[0, 0], rel=1e-6)
    # power: flat at the minimum, but each trim meets the thrust only to min_power's rtol
    # 1e-6, which moves the power by as much (measured 2.6e-9 with the per-element Re polars)
    assert scaled.power[0, 0] == pytest.approx(plain.power[0, 0], rel=1e-6)


def test_the_search_minimises_the_cost_against_a_fine_grid(rotor):
    # a cost with a best speed well above the power's best rpm (a turbine's speed penalty)
    def cost(rpm, power, cases):
        return power / (1.0 - 0.5 * (np.asarray(rpm) / 2900.0 - 1.0) ** 2)

    res = min_power(rotor, V, H, T, rpm_bounds=(1000.0, 3000.0), pitch_bounds=PITCH, cost=cost)
    plain = min_power(rotor, V, H, T, rpm_bounds=(1000.0, 3000.0), pitch_bounds=PITCH)
    grid = np.linspace(plain.rpm[0, 0] - 150.0, res.rpm[0, 0] + 150.0, 120)
    op = Operating.flight(np.full(grid.size, V), grid, np.full(grid.size, H))
    tr = trim_pitch(rotor, op, np.full(grid.size, T), pitch_bounds=PITCH)
    ok = tr.reachable[0] & np.isfinite(tr.result.power[0])
    c_grid = np.where(ok, cost(grid, tr.result.power[0], None), np.inf)
    found = cost(res.rpm[0, 0], res.power[0, 0], None)
    assert found <= c_grid.min() * (1 + 1e-4)  # no grid rpm is cheaper (grid step ~3 rpm)
    assert res.rpm[0, 0] > plain.rpm[0, 0] + 20  # it moved towards the cost's best speed


def _requirements(tmp_path, powertrain_line):
    text = (ROOT / "aircraft" / "atr72_class.toml").read_text()
    text = text.replace('file = "../missions/atr72_class.csv"',
                        f'file = "{ROOT / "missions" / "atr72_class.csv"}"')
    text = text.replace('powertrain = "pw127_class"', powertrain_line)
    (tmp_path / "r.toml").write_text(text)
    return tmp_path / "r.toml"


def test_requirements_powertrain_names_the_objective(tmp_path):
    req = load_requirements(ROOT / "aircraft" / "atr72_class.toml")
    assert req.mission.powertrain_kind == "fuel"
    assert req.objective_names == ("P_Toff_kW", "F_sector_kg")
    assert req.mission.scale == 1.0
    e811 = load_requirements(_requirements(tmp_path, 'powertrain = "e811_class"'))
    assert e811.objective_names[-1] == "B_sector_kWh" and e811.mission.scale == 3.6e6
    none = load_requirements(_requirements(tmp_path, ""))
    assert none.objective_names[-1] == "E_sector_kWh" and none.mission.powertrain is None


def test_requirements_bad_powertrain_is_one_line_naming_the_key(tmp_path):
    with pytest.raises(UserError) as exc:
        load_requirements(_requirements(tmp_path, 'powertrain = "no_such_engine.toml"'))
    msg = str(exc.value)
    assert "key mission.powertrain" in msg and "powertrain file not found" in msg
    assert "\n" not in msg


@pytest.mark.slow  # 24 ATR designs x 34 steps, twice: ~20 s on a loaded 2-core machine
def test_design_mission_burns_no_more_fuel_than_at_minimum_power(tmp_path):
    from dataclasses import replace

    from propsched.commands.design import read_requirements
    from propsched.design.problem import DesignProblem, _mission_rate

    req, _ = read_requirements(ROOT / "aircraft" / "atr72_class.toml")
    # search "objective": the mission flown for every design with a MIL blade
    req = replace(req, mission=replace(req.mission, search="objective"))
    fuel = DesignProblem(req)
    shaft = DesignProblem(replace(req, mission=replace(req.mission, powertrain=None,
                                                       powertrain_kind=None)))
    rng = np.random.default_rng(3)
    X = fuel.snap_reynolds(fuel.on_grid(rng.uniform(fuel.xl, fuel.xu, size=(24, 8))))
    ev_f, ev_s = fuel.evaluate_batch(X), shaft.evaluate_batch(X)
    both = np.isfinite(ev_f.mission_energy[:, 0]) & np.isfinite(ev_s.mission_energy[:, 0])
    assert both.sum() >= 2
    assert fuel.objective_names[-1] == "F_sector_kg"
    # the fuel of the minimum-power schedule (its rpm and power per step, the same engine)
    m = req.mission
    rate = _mission_rate(m, np.asarray(m.velocity), np.asarray(m.altitude))
    k = np.flatnonzero(both)
    mp = shaft._fly(_rotor_of(shaft, X[k]), np.asarray(m.velocity), np.asarray(m.altitude),
                    np.asarray(m.thrust), m.rpm_bounds, m.beta75_bounds)
    at_min_power = np.sum(rate(mp.rpm.ravel(), mp.power.ravel(), np.arange(mp.power.size))
                          .reshape(mp.power.shape) * np.asarray(m.duration), axis=1)
    got = ev_f.mission_energy[k, 0]
    # the per-step search (Brent to 2.5e-4 of the rpm) finds no more fuel than at minimum
    # power, and less wherever the engine's speed penalty moves the optimum
    assert np.all(got <= at_min_power * (1 + 1e-6))
    assert np.any(got < at_min_power * (1 - 1e-4))


def _rotor_of(problem, X):
    """The rotors of designs X (every one with a MIL blade), as the problem builds them."""
    (_, _, B, h, _), (R, _, r, dr), table, mil, mil_ok, _ = problem.mil_batch(X)
    assert mil_ok.all()
    return Rotor.from_arrays(r, dr, mil.chord, mil.twist, B, R, h * R, table.cases())
