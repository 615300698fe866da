"""Both modes at once (issue 26 item 1): with :attr:`propsched.runtime.Settings.parallel_modes`
the 3-speed mode of a ``mode="both"`` schedule is solved in a forked child while the parent
solves the multi mode and then the power map of the diagnostics; the written result is the
serial one, byte for byte (summary.json's wall times aside), and the child's objects come back
as the parent's own inputs."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from schedule_cases import schedule_propeller, schedule_rotor, write_nogo
from threadpoolctl import threadpool_info

from propsched import runtime
from propsched.api import schedule_mission
from propsched.schedule import diagnostics
from propsched.schedule.branch import Band

DATA = Path(__file__).resolve().parent / "data" / "schedule"
MISSION = (DATA / "eight_steps.csv").read_text()  # 8 steps, every rpm level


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
    assert serial.diagnostics_ahead is None
    assert both.power_map is both.diagnostics_ahead.power_map
    for name in ("steps", "rpm", "power", "feasible", "tip_rpm"):
        assert np.array_equal(getattr(both.power_map, name), getattr(serial.power_map, name),
                              equal_nan=name == "power"), name


def test_diagnose_takes_what_was_computed_ahead_only_where_it_is_its_own(tmp_path,
                                                                        monkeypatch):
    """diagnose() uses a map and flat intervals computed ahead (diagnostics.diagnose_ahead)
    when they are what it would compute, and computes its own over another rpm range or for
    another multi optimum; the diagnostics are the same every time."""
    prop, rotor = schedule_propeller(), schedule_rotor()
    (tmp_path / "mission.csv").write_text(MISSION)
    result = schedule_mission(tmp_path / "mission.csv", prop, bands=[Band(1580.0, 1620.0)],
                              mode="both")
    reference, pm_ref = json.dumps(result.diagnostics, default=str), result.power_map
    calls = []
    real = diagnostics.flat_intervals_many

    def counted(*args, **kw):
        calls.append(1)
        return real(*args, **kw)

    monkeypatch.setattr(diagnostics, "flat_intervals_many", counted)
    result.diagnostics_ahead = diagnostics.diagnose_ahead(result, prop, rotor)
    assert len(calls) == 1
    diagnostics.diagnose(result, prop, rotor)
    assert len(calls) == 1  # both taken
    assert result.power_map is result.diagnostics_ahead.power_map
    assert json.dumps(result.diagnostics, default=str) == reference
    # another multi optimum (as after a safeguard restart): the intervals are computed again
    rpm, power = result.diagnostics_ahead.optimum["bands"]
    result.diagnostics_ahead.optimum["bands"] = (rpm, power * 1.01)
    diagnostics.diagnose(result, prop, rotor)
    assert len(calls) == 2
    assert json.dumps(result.diagnostics, default=str) == reference
    # a map over another rpm range (a 3-speed rpm below the multi ones): not used either
    lo, hi = pm_ref.rpm[0], pm_ref.rpm[-1]
    other = diagnostics.power_map(result.mission, prop, rotor, result.limits,
                                  rpm_range=(lo + 10.0, hi))
    result.diagnostics_ahead = diagnostics.Ahead(other, diagnostics._multi_optimum(result))
    diagnostics.diagnose(result, prop, rotor)
    assert result.power_map is not other and len(calls) == 3
    assert np.array_equal(result.power_map.power, pm_ref.power, equal_nan=True)
    assert json.dumps(result.diagnostics, default=str) == reference
