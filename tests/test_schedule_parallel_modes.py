"""Both modes at once (issue 26 item 1): with :attr:`propsched.runtime.Settings.parallel_modes`
the 3-speed mode of a ``mode="both"`` schedule is solved in a forked child while the parent
solves the multi mode and then the power map of the diagnostics; the written result is the
serial one, byte for byte (summary.json's wall times aside), and the child's objects come back
as the parent's own inputs."""

import json
import sys

import numpy as np
import pytest
from schedule_cases import schedule_propeller, schedule_rotor, write_nogo
from threadpoolctl import threadpool_info

from propsched import runtime
from propsched.api import schedule_mission
from propsched.schedule.diagnostics import diagnose, power_map

MISSION = """# small test mission: every rpm level used
step,phase,altitude_m,velocity_mps,thrust_N
1,takeoff,0,47.3,11137.3
2,climb,600,75,7000
3,climb,1800,95,5200
4,cruise,3048,114.15,3300
5,cruise,3048,114.15,3250
6,descent,700,100.21,1417
7,descent,370,74.53,1445.9
8,hold,300,75,2790
"""


def _without_wall_times(value):
    if isinstance(value, dict):
        return {k: _without_wall_times(v) for k, v in value.items() if k != "wall_s"}
    if isinstance(value, list):
        return [_without_wall_times(v) for v in value]
    return value


def _solve_and_write(tmp_path, name, mission, nogo):
    result = schedule_mission(mission, schedule_propeller(), bands=str(nogo), mode="both")
    out = tmp_path / name
    result.write(out)
    return result, {p.name: p.read_bytes() for p in sorted(out.iterdir())}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork: Linux only")
def test_both_modes_at_once_equal_the_serial_result(tmp_path, monkeypatch):
    mission = tmp_path / "mission.csv"
    mission.write_text(MISSION)
    nogo = write_nogo(tmp_path / "nogo.json", ((1580.0, 1620.0), (1660.0, 1720.0)))
    forked, blas = [], {}

    class Spy(runtime.Forked):  # records that the 3-speed mode really ran in a child
        def __init__(self, fn, *args, **kw):
            super().__init__(fn, *args, **kw)
            forked.append(self._pid is not None)
            blas.update({i["filepath"]: i["num_threads"] for i in threadpool_info()
                         if i["user_api"] == "blas"})

    monkeypatch.setattr(runtime, "Forked", Spy)
    serial, files_serial = _solve_and_write(tmp_path, "serial", mission, nogo)
    assert forked == []  # not configured: serial
    with runtime.configured(parallel_modes=True):
        assert runtime.parallel_modes()
        both, files_both = _solve_and_write(tmp_path, "both", mission, nogo)
    assert not runtime.parallel_modes() or runtime.settings().parallel_modes is False
    assert forked == [True]
    # while both run, every BLAS of the process is on one thread, CasADi's own (MUMPS) too
    assert blas and set(blas.values()) == {1}
    assert any("casadi" in path for path in blas)
    assert list(both.modes) == list(serial.modes) == ["multi", "three"]
    assert set(files_both) == set(files_serial) and len(files_serial) >= 5
    for name, data in files_serial.items():
        if name == "summary.json":
            assert (_without_wall_times(json.loads(files_both[name]))
                    == _without_wall_times(json.loads(data)))
        else:
            assert files_both[name] == data, name
    three = both.modes["three"]
    # the inputs come back by reference: the parent's own propeller, limits and polars
    assert three.problem.prop is both.modes["multi"].problem.prop
    assert three.problem.smooth is both.modes["multi"].problem.smooth
    assert three.problem.limits is both.limits
    assert both.assignment.headline(both.mission) == serial.assignment.headline(serial.mission)
    # the power map computed while the 3-speed child ran is the diagnostics' own (the 3-speed
    # rpm inside the multi range here), equal to the serial run's
    assert serial.power_map_ahead is None
    assert both.power_map is both.power_map_ahead
    for name in ("steps", "rpm", "power", "feasible", "tip_rpm"):
        assert np.array_equal(getattr(both.power_map, name), getattr(serial.power_map, name),
                              equal_nan=name == "power"), name
    # a map ahead over another rpm range (a 3-speed rpm below the multi ones) is not used
    before = serial.power_map
    lo, hi = before.rpm[0], before.rpm[-1]
    other = serial.power_map_ahead = power_map(serial.mission, schedule_propeller(),
                                               schedule_rotor(), serial.limits,
                                               rpm_range=(lo + 10.0, hi))
    diagnose(serial, schedule_propeller(), schedule_rotor())
    assert serial.power_map is not other
    assert np.array_equal(serial.power_map.power, before.power, equal_nan=True)
