"""The per-point path of ``analyze`` (issue #26 item 3): the propeller's BEM arrays are built
once per propeller content, polar database and compressibility setting
(:func:`propsched.analysis.prepared_rotor`), and reusing them changes no number."""

import dataclasses

import numpy as np
import pytest

from propsched import api
from propsched.analysis import clear_prepared, performance_table, prepared_rotor
from propsched.config import RunConfig, current, use
from propsched.errors import UserError
from propsched.geometry import load_propeller

NUMBERS = ["thrust_N", "torque_Nm", "power_kW", "CT", "CP", "J", "eta", "tip_mach",
           "beta75_deg", "pitch_offset_deg"]

POINTS = [{"rpm": [1400.0, 2000.0], "velocity_mps": [0.0, 60.0, 120.0], "beta75_deg": [20.0, 35.0]},
          {"rpm": [1800.0], "J": [0.4, 0.9], "pitch_offset_deg": [-2.0, 3.0]},
          {"rpm": [1900.0], "velocity_mps": [40.0, 90.0], "thrust_N": 4000.0}]


@pytest.fixture
def prop():
    clear_prepared()
    yield load_propeller(None)
    clear_prepared()


@pytest.mark.parametrize("kwargs", POINTS)
def test_cached_and_rebuilt_rotor_give_the_same_table(prop, kwargs):
    rebuilt = []
    for _ in range(2):
        clear_prepared()  # every call builds the rotor arrays afresh
        rebuilt.append(performance_table(prop, **kwargs))
    cached = [performance_table(prop, **kwargs) for _ in range(2)]  # the kept rotor
    for table in (rebuilt[1], *cached):
        np.testing.assert_allclose(table[NUMBERS], rebuilt[0][NUMBERS], rtol=1e-12, atol=0)
        assert list(table.status) == list(rebuilt[0].status)
        assert list(table.valid) == list(rebuilt[0].valid)


def test_analyze_point_is_the_row_of_the_table(prop):
    table = api.analyze(prop, rpm=[1700.0, 2100.0], velocity_mps=[30.0, 80.0],
                        beta75_deg=28.0).table
    for _, row in table.iterrows():
        point = api.analyze_point(prop, rpm=row.rpm, velocity_mps=row.velocity_mps,
                                  beta75_deg=28.0)
        assert list(point) == list(table.columns)
        for c in NUMBERS:
            assert point[c] == pytest.approx(row[c], rel=1e-12, abs=0)
        assert point["status"] == row.status and point["valid"] == row.valid


def test_prepared_rotor_is_keyed_by_value_not_by_object(prop):
    again = load_propeller(None)  # another object with the same content
    assert prepared_rotor(again) is prepared_rotor(prop)
    longer = dataclasses.replace(prop, chord_m=prop.chord_m * 1.1)  # an edited blade
    assert prepared_rotor(longer) is not prepared_rotor(prop)
    args = {"rpm": 1800.0, "velocity_mps": 60.0, "beta75_deg": 30.0}
    base, wide = api.analyze_point(prop, **args), api.analyze_point(longer, **args)
    assert wide["thrust_N"] > 1.02 * base["thrust_N"]  # not the cached narrower blade
    clear_prepared()
    assert api.analyze_point(longer, **args) == wide


def test_compressibility_setting_is_part_of_the_key(prop):
    """The run configuration in force keys the rotor (set for a block with config.use, so
    the process configuration of later tests is untouched)."""
    args = {"rpm": 2200.0, "velocity_mps": 130.0, "beta75_deg": 40.0}  # tip Mach ~0.8
    on = api.analyze_point(prop, **args)
    assert current().compressible
    with use(current().replace(compressibility="off")):
        off = api.analyze_point(prop, **args)
        clear_prepared()
        assert api.analyze_point(prop, **args) == off  # what a fresh rotor gives
    assert off["power_kW"] != pytest.approx(on["power_kW"], rel=1e-6)
    assert api.analyze_point(prop, **args) == on  # the default again (rebuilt, not "off")
    assert current() == RunConfig()


def test_analyze_point_takes_one_point(prop):
    with pytest.raises(UserError, match="one rpm, one speed"):
        api.analyze_point(prop, rpm=1800.0, velocity_mps=[30.0, 60.0], beta75_deg=30.0)


def test_out_of_reach_in_a_sweep_is_a_row_and_alone_an_error(prop):
    """api.analyze: a point the trim cannot bring to the thrust is a row of status
    unreachable (NaN blade angle and power, one InputWarning), the other rows as alone;
    api.analyze_point of that point: its UserError (no point of the 'sweep' within reach),
    naming what binds."""
    from propsched.errors import InputWarning

    with pytest.warns(InputWarning, match="1 of 2 points cannot reach the thrust"):
        table = api.analyze(prop, rpm=1600.0, velocity_mps=[30.0, 70.0], altitude_m=1000.0,
                            thrust_N=8000.0).to_dataframe()
    assert list(table.status == "unreachable") == [True, False]
    assert np.isnan(table.power_kW[0]) and np.isnan(table.beta75_deg[0])
    alone = api.analyze_point(prop, rpm=1600.0, velocity_mps=70.0, altitude_m=1000.0,
                              thrust_N=8000.0)
    assert all(alone[c] == table[c][1] for c in NUMBERS)
    with pytest.raises(UserError, match=r"not reachable at 30\.00 m/s and 1600 rpm: the "
                                        "blade stalls"):
        api.analyze_point(prop, rpm=1600.0, velocity_mps=30.0, altitude_m=1000.0,
                          thrust_N=8000.0)
