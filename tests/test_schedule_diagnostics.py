"""Schedule diagnostics: crossings, limit flags, flat intervals on a known power curve, and
the power map against the exact-BEM trim it is made of."""

import numpy as np
import pytest
from schedule_cases import DATA, LIMITS, schedule_propeller, schedule_rotor

from propsched.bem import Operating, trim_pitch
from propsched.schedule.branch import Band
from propsched.schedule.diagnostics import (
    FlatSpec,
    PowerMap,
    _map_points,
    crossings,
    flat_intervals,
    flat_intervals_many,
    limit_flags,
    power_map,
    step_groups,
)
from propsched.schedule.limits import Limits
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


def test_flat_intervals_many_is_separate_calls_with_fewer_evaluations():
    """The batched form (one evaluation per round for every question) gives each question
    the interval and ends of its own call, with fewer ``points`` calls: three steps (one
    walking to the rpm limit, one with a band beside its optimum), 1 % and 3 %, with and
    without the band, the map itself as the evaluator (counted)."""
    grid = np.linspace(1200.0, 2800.0, 17)
    centre = np.array([2000.0, 1300.0, 2300.0])
    curv = np.array([0.01 / 200.0**2, 0.002 / 400.0**2, 0.01 / 150.0**2])
    power = 1e5 * (1 + curv[:, None] * (grid[None, :] - centre[:, None]) ** 2)
    feasible = np.ones_like(power, dtype=bool)
    feasible[2, -2:] = False  # step 3 not reached at the highest rpm
    pm = PowerMap(steps=np.arange(3), rpm=grid, power=power, feasible=feasible,
                  tip_rpm=np.array([2900.0, 2900.0, 2750.0]))
    limits = Limits(rpm_min=1100.0, rpm_max=3000.0)
    band = Band(2150.0, 2250.0)
    specs = [FlatSpec(f, None, None, bands) for bands in ((), (band,)) for f in (0.01, 0.03)]
    calls = []
    base = _map_points(pm)

    def points(rows, rpm):
        calls.append(len(rows))
        return base(rows, rpm)

    many = flat_intervals_many(pm, specs, points=points, limits=limits)
    n_many, calls[:] = len(calls), []
    for sp, got in zip(specs, many, strict=True):
        one = flat_intervals(pm, sp.fraction, points=points, limits=limits, bands=sp.bands)
        assert np.array_equal(got.rpm, one.rpm, equal_nan=True)
        assert got.ends == one.ends
        assert np.array_equal(got.optimum_rpm, one.optimum_rpm)
    assert 0 < n_many < len(calls)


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


DESIGNED = DATA / "designed_nsga2_p20g5s1.json"


def _exact(prop, rotor, limits, mission, i, rpm):
    """(power [W], feasible) of step ``i`` at ``rpm`` by the exact trim (as the schedule's
    constraints: thrust reached, status ok, every section trusted, within the tip Mach)."""
    rpm = np.atleast_1d(np.asarray(rpm, dtype=float))
    op = Operating.flight(np.full(rpm.size, mission.velocity_mps[i]), rpm,
                          np.full(rpm.size, mission.altitude_m[i]))
    tr = trim_pitch(rotor, op, mission.thrust_N[i],
                    pitch_bounds=limits.pitch_offset_bounds(twist75(prop)), xtol=1e-6)
    r = tr.result
    ok = tr.reachable[0] & (r.status[0] == 0) & r.alpha_trusted[0].all(axis=-1)
    return r.power[0], ok


@pytest.mark.usefixtures("former_polars")  # the designed propeller's case (see below)
def test_intervals_hold_their_optimum_and_end_at_the_binding_limit():
    """Issue 21 item 5, on a designed propeller whose takeoff, climb and cruise optima ride
    the tip-Mach limit, with --rpm-min above the descent's flat region and a band across the
    cruise interval: every interval (1 %, 3 %; without and with the band) holds the multi
    optimum of its step; an end named after a limit is that limit (to the 0.005 rpm of the
    stored 2-decimal rounding); at an end named 'power' the power is within the fraction
    0.5 rpm inside and beyond it (or infeasible) 0.5 rpm outside (bisection tolerance
    0.25 rpm); an end named after the trusted alpha range is feasible 0.5 rpm inside and not
    0.5 rpm outside (on the edge itself feasibility turns on the last 1e-6 rad of the trimmed
    pitch). Run under the former polar physics, on which the designed propeller
    (tests/data/schedule/designed_nsga2_p20g5s1.json) and its takeoff case were built: with
    the per-element Re polars its takeoff thrust is out of reach."""
    from propsched.bem import Rotor
    from propsched.geometry import load_propeller
    from propsched.schedule.run import solve_mission

    prop = load_propeller(DESIGNED)
    rotor = Rotor.from_propellers([prop])
    limits = Limits(rpm_min=1450.0)
    band = Band(2150.0, 2250.0)
    m = mission_from_arrays([0.0, 120.0, 3048.0, 700.0], [47.3, 58.0, 114.15, 100.21],
                            [11137.3, 9300.0, 3300.0, 1417.0],
                            phase=["takeoff", "climb", "cruise", "descent"])
    res = solve_mission(m, prop, limits, mode="multi", bands=[band], progress=False)
    dg, mu = res.diagnostics, res.modes["multi"]
    steps = np.asarray(res.power_map.steps)
    tip = mu.problem.tip_rpm[steps]
    seen = set()
    for suffix, table, bands in (("", mu.table_relaxed, []), ("_bands", mu.table, [band])):
        rpm_opt, p_opt = table.rpm[steps], table.power[steps]
        pm = res.power_map
        allowed = np.ones(pm.rpm.size, bool) if not bands else ~band.contains(pm.rpm)
        pmin = np.minimum(np.where(pm.feasible & allowed, pm.power, np.inf).min(axis=1), p_opt)
        for f in (0.01, 0.03):
            key = f"within_{round(100 * f)}pct_rpm{suffix}"
            iv, ends = np.asarray(dg[key], dtype=float), dg[f"{key}_ends"]
            assert np.all(iv[:, 0] - 0.005 <= rpm_opt) and np.all(rpm_opt <= iv[:, 1] + 0.005)
            for k, i in enumerate(steps):
                for side, out in ((0, -0.5), (1, 0.5)):
                    end, why = iv[k, side], ends[k][side]
                    seen.add(why)
                    limit = {"tip Mach": tip[k], "band edge": (band.rpm_max, band.rpm_min)[side],
                             "rpm limit": (limits.rpm_min, limits.rpm_max)[side]}.get(why)
                    if limit is not None:
                        assert end == pytest.approx(limit, abs=0.005), (key, k, why)
                        continue
                    (p_in, p_out), (ok_in, ok_out) = _exact(prop, rotor, limits, m, i,
                                                             [end - out, end + out])
                    assert ok_in and p_in <= pmin[k] * (1 + f), (key, k, why)
                    if why == "power":
                        assert not ok_out or p_out > pmin[k] * (1 + f), (key, k, side)
                    else:
                        assert why == "trusted alpha range" and not ok_out, (key, k, why)
    assert {"tip Mach", "rpm limit", "band edge", "power"} <= seen


def test_power_crossing_ends_are_found_to_tolerance_in_few_exact_points():
    """A non-quadratic exact power (``points`` analytic, counted): each interval end is an
    rpm whose power is within the threshold, within ``INTERVAL_XTOL_RPM`` of the analytic
    crossing, and the quadratic estimate from the map's grid finds it with at most 4
    evaluated points per end (bisection from a 50-rpm grid bracket needs 8)."""
    from propsched.schedule.diagnostics import INTERVAL_XTOL_RPM

    grid = np.linspace(1000.0, 3000.0, 41)
    centre = np.array([1900.0, 2100.0, 2400.0])
    width = np.array([300.0, 250.0, 400.0])

    def exact(rows, rpm):
        x = (np.asarray(rpm) - centre[rows]) / width[rows]
        return 1e5 * (1.0 + 0.01 * x**2 + 0.004 * x**3 + 0.001 * x**4)

    pm = PowerMap(steps=np.arange(3), rpm=grid, power=exact(np.repeat(np.arange(3), 41)
                                                            .reshape(3, 41), grid[None, :]),
                  feasible=np.ones((3, 41), dtype=bool), tip_rpm=np.full(3, 3100.0))
    probed = []

    def points(rows, rpm):
        probed.extend(zip(rows.tolist(), np.asarray(rpm).tolist(), strict=True))
        p = exact(rows, rpm)
        return p, np.ones(p.shape, dtype=bool), np.full(p.shape, "", dtype=object)

    fi = flat_intervals(pm, 0.01, points=points,
                        limits=Limits(rpm_min=1000.0, rpm_max=3000.0))
    fine = np.linspace(1000.0, 3000.0, 2_000_001)
    for k in range(3):
        thr = 1.01 * exact(np.full(1, k), pm.rpm[np.argmin(pm.power[k])])[0]
        inside = fine[exact(np.full(fine.size, k), fine) <= thr]
        for end, true in zip(fi.rpm[k], (inside.min(), inside.max()), strict=True):
            assert exact(np.array([k]), end)[0] <= thr
            assert abs(end - true) <= INTERVAL_XTOL_RPM
        assert fi.ends[k] == ("power", "power")
    assert len(probed) <= 4 * 6


def test_crossing_estimate_is_exact_for_a_quadratic_and_nan_without_a_crossing():
    from propsched.schedule.diagnostics import _crossing_estimate

    r3 = np.array([[1900.0, 1950.0, 2000.0]] * 3)
    p3 = 1.0 + 1e-6 * (r3 - 1700.0) ** 2  # rises through 1.04 at 1900, 1.09 at 2000
    thr = np.array([1.0 + 1e-6 * 210.0**2, 1.0 + 1e-6 * 210.0**2, 5.0])
    a = np.array([1900.0, 2000.0, 1900.0])  # second: going down, where power falls
    b = np.array([2000.0, 1900.0, 2000.0])
    x = _crossing_estimate(r3, p3, thr, a, b)
    assert x[0] == pytest.approx(1910.0, abs=1e-9)
    assert np.isnan(x[1]) and np.isnan(x[2])


def test_crossing_estimate_is_the_line_where_one_sample_is_unknown():
    from propsched.schedule.diagnostics import _crossing_estimate

    r3 = np.array([[2400.0, 2450.0, 2500.0], [2400.0, 2450.0, 2500.0]])
    p3 = np.array([[1.0, 2.0, np.nan], [np.nan, np.nan, 2.0]])
    x = _crossing_estimate(r3, p3, np.array([1.5, 1.5]), np.array([2400.0, 2400.0]),
                           np.array([2450.0, 2450.0]))
    assert x[0] == pytest.approx(2425.0) and np.isnan(x[1])


def test_an_interval_end_never_passes_its_limit():
    """A crossing estimated right below the tip-Mach limit: the confirming probes stay
    inside the bracket, so an exact power that dips back in past the limit (hostile) does
    not move the end past it."""
    grid = np.linspace(1450.0, 2660.0, 12)  # 2000 on the grid, 2550 in, 2660 past the limit
    c = 0.01 / 600.05**2  # 1 % at 2000 +- 600.05 rpm
    tip = 2600.1

    def smooth(rpm):
        return 1e5 * (1.0 + c * (np.asarray(rpm) - 2000.0) ** 2)

    def points(rows, rpm):
        rpm = np.asarray(rpm, dtype=float)
        p = np.where(rpm > tip, 1e5, smooth(rpm))  # back in past the limit
        return p, np.ones(rpm.shape, dtype=bool), np.full(rpm.shape, "", dtype=object)

    pm = PowerMap(steps=np.array([0]), rpm=grid, power=smooth(grid)[None, :],
                  feasible=np.ones((1, grid.size), dtype=bool), tip_rpm=np.array([tip]))
    fi = flat_intervals(pm, 0.01, points=points, limits=Limits(rpm_min=1000.0,
                                                               rpm_max=3000.0))
    assert fi.rpm[0, 1] <= tip
    assert fi.rpm[0, 1] == pytest.approx(2600.05, abs=0.25)
