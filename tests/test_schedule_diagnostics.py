"""Schedule diagnostics: crossings, limit flags, flat intervals on a known power curve, and
the power map against the exact-BEM trim it is made of."""

import numpy as np
import pytest
from schedule_cases import LIMITS, schedule_propeller, schedule_rotor

from propsched.bem import Operating, trim_pitch
from propsched.schedule.branch import Band
from propsched.schedule.diagnostics import (
    PowerMap,
    crossings,
    flat_intervals,
    limit_flags,
    power_map,
    step_groups,
)
from propsched.schedule.mission import mission_from_arrays
from propsched.schedule.nlp import twist75


def test_crossings_and_step_groups():
    a = np.array([2000.0, 1900.0, 1800.0, 1800.0, 1700.0, 1900.0])
    b = np.full(6, 1800.0)
    # a - b: +, +, 0, 0, -, + : crosses between 2 and 5 (equal steps join the earlier side)
    assert crossings(a, b, np.arange(1, 7)) == ["2-5", "5-6"]
    assert step_groups([True, True, False, True, False, True], np.arange(1, 7)) == "1-2, 4, 6"
    assert step_groups([False] * 3, np.arange(1, 4)) == "none"


def test_limit_flags_name_each_limit():
    rpm = np.array([800.0, 2400.2, 1580.0, 3000.0, 1700.0])
    tip = np.array([2600.0, 2400.0, 2600.0, 3100.0, 2600.0])
    flags = limit_flags(rpm, tip, LIMITS, [Band(1580.0, 1620.0)])
    assert not flags["past_tip_mach"].any()
    assert flags["rpm_min"].tolist() == [True, False, False, False, False]
    assert flags["tip_mach"].tolist() == [False, True, False, False, False]
    assert flags["band_edge"].tolist() == [False, False, True, False, False]
    assert flags["rpm_max"].tolist() == [False, False, False, True, False]


def test_flat_interval_of_a_parabola_is_exact():
    """Power 1 + c (rpm - 2000)^2: the interval within f of the minimum is
    2000 -+ sqrt(f / c); the grid interpolation is linear, so the error is below the grid
    spacing times the curvature's relative change (here < 2 rpm on a 10-rpm grid)."""
    grid = np.arange(1500.0, 2500.1, 10.0)
    c = 0.01 / 200.0**2  # 1 % at +-200 rpm
    pm = PowerMap(steps=np.array([0]), rpm=grid, power=(1 + c * (grid - 2000) ** 2)[None, :],
                  feasible=np.ones((1, grid.size), bool), tip_rpm=np.array([3000.0]))
    lo, hi = flat_intervals(pm, 0.01).rpm[0]
    assert lo == pytest.approx(1800.0, abs=2.0) and hi == pytest.approx(2200.0, abs=2.0)
    lo3, hi3 = flat_intervals(pm, 0.03).rpm[0]
    assert hi3 - lo3 == pytest.approx(2 * 200 * np.sqrt(3), abs=4.0)


def test_power_map_is_the_exact_trim_and_respects_tip_mach():
    m = mission_from_arrays([1000.0, 3048.0], [80.0, 114.15], [6500.0, 3300.0],
                            phase=["climb", "cruise"])
    prop = schedule_propeller()
    pm = power_map(m, prop, schedule_rotor(), LIMITS, rpm_range=(1500.0, 2900.0), n_rpm=8)
    op = Operating.flight(np.full(8, 114.15), pm.rpm, np.full(8, 3048.0))
    tr = trim_pitch(schedule_rotor(), op, 3300.0,
                    pitch_bounds=LIMITS.pitch_offset_bounds(twist75(prop)))
    ok = tr.reachable[0] & (pm.rpm <= pm.tip_rpm[1])  # past the tip-Mach rpm: not trimmed
    assert ok.sum() >= 4
    assert np.allclose(pm.power[1][ok], tr.result.power[0][ok], rtol=1e-6)
    assert np.all(np.isnan(pm.power[1][pm.rpm > pm.tip_rpm[1] + 1e-6]))
    assert not np.any(pm.feasible[:, pm.rpm > pm.tip_rpm.max() + 1e-6])
