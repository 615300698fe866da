"""The exact-BEM rpm polish after the NLP (:mod:`propsched.schedule.polish`).

* on the reference mission, the polished multi-speed schedule needs no more power than the
  polished 3-speed schedule at ANY step (1e-6 relative slack), with and without no-go bands,
  and every rpm stays outside every band, on the enumeration's side unless the exact side
  check moved it;
* the polished power of a step is the minimum of the exact BEM over a fine rpm grid around it;
* the polish only ever lowers the exact energy, and summary.json records it before and after;
* the smooth-vs-exact verification still compares the NLP's own solution, not the polished one;
* with rate limits the polish is skipped and the NLP's rpm are reported;
* the exact side check takes the side of a band that the smooth model got wrong.
"""

import math
from functools import lru_cache
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from propsched.bem import OK, Operating, analyze, trim_pitch
from propsched.geometry import load_propeller
from propsched.schedule.branch import Band, band_index
from propsched.schedule.limits import Limits
from propsched.schedule.mission import load_mission, mission_from_arrays
from propsched.schedule.polish import allowed_segments
from propsched.schedule.run import solve_mission

#: expected figures and constructed cases of these tests were derived with the former polar
#: physics (tests/conftest.py); under the default ones (issue 22) they need regenerating
pytestmark = pytest.mark.usefixtures("former_polars")

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "schedule"


@lru_cache(maxsize=1)
def _prop():
    return load_propeller(DATA / "test_propeller.json")


#: bands that catch relaxed rpm of this propeller on the reference mission: descent steps and
#: the descent level (1 588 rpm), second-climb steps (the paper's bands catch none here)
BANDS = [Band(1495.0, 1545.0), Band(1575.0, 1625.0), Band(2590.0, 2640.0)]


@lru_cache(maxsize=2)
def _reference(with_bands: bool):
    bands = BANDS if with_bands else []
    m = load_mission(ROOT / "missions" / "reference_103.csv")
    return solve_mission(m, _prop(), Limits(), mode="both", bands=bands,
                            progress=False), bands


@pytest.mark.parametrize("with_bands", [False, True])
def test_multi_needs_no_more_power_than_three_at_any_step(with_bands):
    result, bands = _reference(with_bands)
    mu, th = result.modes["multi"], result.modes["three"]
    assert np.all(mu.table.power <= th.table.power * (1.0 + 1e-6))
    assert np.all(mu.table_relaxed.power <= th.table.power * (1.0 + 1e-6))
    assert np.all(mu.table_relaxed.power <= mu.table.power * (1.0 + 1e-6))
    comp = result.comparison()
    assert np.max(comp["per_step_difference_constrained_percent"]) <= 1e-4
    for oc in (mu, th):
        t = oc.table
        assert np.all(band_index(t.rpm, bands) < 0)
        assert np.all(t.alpha_trusted) and np.all(t.status == OK)
        assert np.max(np.abs(t.thrust / result.mission.thrust_N - 1.0)) < 1e-6
        assert np.all(t.tip_mach <= 0.8 + 1e-9)
        # on the side of each band the enumeration chose (as the NLP's final rpm), unless the
        # exact side check moved the variable across a band (then labelled with its side)
        moved = oc.polish.side_changed[oc.problem.var_of_step]
        for band in bands:
            same = (t.rpm <= band.rpm_min + 1e-3) == (oc.final.rpm <= band.rpm_min + 1e-3)
            assert np.all(same | moved)
        assert all(t.nogo_side[i] != "free" for i in np.flatnonzero(moved))
        if with_bands:
            assert set(t.nogo_side) > {"free"}  # the bands moved something in both modes
            # the paper's nearest-edge rule, also outside every band (its nearer edge may lie
            # above the tip-Mach rpm: then the other edge) and never better than enumeration
            assert np.all(band_index(oc.table_nearest.rpm, bands) < 0)
            assert oc.energy() <= oc.energy("nearest") * (1.0 + 1e-9)


def test_polish_lowers_the_exact_energy_and_is_recorded():
    result, _ = _reference(False)
    summary = result.summary()
    for mode, oc in result.modes.items():
        pol = oc.polish
        assert pol.status == "polished" and pol.applied
        assert np.all(pol.energy_var_after <= pol.energy_var_before)
        e_nlp, e_pol = oc.table_nlp.energy(oc.dt), oc.table.energy(oc.dt)
        assert e_pol < e_nlp
        entry = summary["modes"][mode]["polish"]
        assert entry["energy_before_kWh"] == pytest.approx(e_nlp / 3.6e6, rel=1e-12)
        assert entry["energy_after_kWh"] == pytest.approx(e_pol / 3.6e6, rel=1e-12)
        assert summary["modes"][mode]["energy_kWh"] == pytest.approx(entry["energy_after_kWh"])
        assert entry["gain_percent"] > 0.0
        # the reported rpm are the polished ones, the NLP's are kept beside them
        assert np.array_equal(oc.table.rpm, pol.rpm)
        assert np.array_equal(oc.table.nlp_rpm, oc.final.rpm)
        assert np.any(np.abs(oc.table.rpm - oc.final.rpm) > 1.0)
    levels = summary["modes"]["three"]["levels"]
    assert list(levels.values()) == pytest.approx(list(result.modes["three"].polish.rpm_var),
                                                  abs=0.01)


def test_verification_still_compares_the_nlps_own_solution():
    result, _ = _reference(False)
    m = result.mission
    for mode, oc in result.modes.items():
        sol = oc.final
        exact = analyze(oc.problem.rotor, Operating.flight(m.velocity_mps, sol.rpm,
                                                           m.altitude_m), sol.pitch[None, :])
        assert np.allclose(oc.table.power_at_nlp_pitch, exact.power[0], rtol=1e-12)
        ver = result.summary()["modes"][mode]["verification"]
        expect = 100 * np.max(np.abs(sol.power / exact.power[0] - 1.0))
        assert ver["max_abs_smooth_vs_exact_power_percent"] == pytest.approx(expect, abs=1e-6)
        assert ver["max_abs_smooth_vs_exact_power_percent"] < 0.5


def test_polished_power_is_the_exact_minimum_over_a_fine_rpm_grid():
    result, _ = _reference(False)
    oc = result.modes["multi"]
    p = oc.problem
    m = result.mission
    steps = np.array([3, 20, 30, 45, 52, 70, 85, 95])
    grid = np.arange(-40.0, 40.01, 0.5)
    s = np.repeat(steps, grid.size)
    rpm = np.clip(oc.table.rpm[s] + np.tile(grid, steps.size), p.rpm_lb0[s], p.rpm_ub0[s])
    op = Operating.flight(m.velocity_mps[s], rpm, m.altitude_m[s])
    tr = trim_pitch(p.rotor, op, m.thrust_N[s], pitch_bounds=p.pitch_bounds, rtol=1e-9)
    r = tr.result
    ok = tr.reachable[0] & (r.status[0] == OK) & r.alpha_trusted[0].all(axis=-1)
    best = np.where(ok, r.power[0], np.inf).reshape(steps.size, grid.size).min(axis=1)
    assert np.all(oc.table.power[steps] <= best * (1.0 + 1e-7))


def test_allowed_segments_keep_each_variable_between_its_band_edges():
    problem = SimpleNamespace(rpm_lb0=np.full(6, 800.0), rpm_ub0=np.array([3000.0] * 5 + [2700]))
    bands = [Band(1213.0, 1275.0), Band(2668.0, 2804.0)]
    lo, hi = allowed_segments(problem, np.array([1000.0, 1213.0, 1275.0, 2000.0, 2900.0,
                                                 2668.0]), bands)
    assert lo.tolist() == [800.0, 800.0, 1275.0, 1275.0, 2804.0, 1275.0]
    assert hi.tolist() == [1213.0, 1213.0, 2668.0, 2668.0, 3000.0, 2668.0]


def test_rate_limits_skip_the_polish():
    m = mission_from_arrays([0.0, 600.0, 1800.0, 3048.0], [47.3, 75.0, 95.0, 114.15],
                            [11137.3, 7000.0, 5200.0, 3300.0],
                            phase=["takeoff", "climb", "climb", "cruise"])
    lim = Limits(max_rpm_step=300.0)
    result = solve_mission(m, _prop(), lim, mode="multi", progress=False)
    oc = result.modes["multi"]
    assert oc.polish.status.startswith("skipped") and not oc.polish.applied
    assert np.array_equal(oc.table.rpm, oc.final.rpm)
    assert np.all(np.abs(np.diff(oc.table.rpm)) <= 300.0 + 1e-6)
    assert result.summary()["modes"]["multi"]["polish"]["status"].startswith("skipped")
    assert math.isclose(result.summary()["modes"]["multi"]["polish"]["gain_percent"], 0.0)


def test_exact_side_check_takes_the_band_side_the_smooth_model_got_wrong():
    """A step (found by scripts/random_missions.py) whose unconstrained rpm lies inside a band:
    the enumeration, comparing the sides on the smooth model, picks the lower edge; in the exact
    BEM the upper edge needs 0.1 % less power, and the side check takes it."""
    lim = Limits()
    m = mission_from_arrays([294.1], [72.94], [1148.3], phase=["descent"])
    band = Band(1125.3, 1251.9)
    result = solve_mission(m, load_propeller(None), lim, mode="multi", bands=[band],
                              progress=False)
    oc = result.modes["multi"]
    assert oc.table_nlp.rpm[0] == pytest.approx(band.rpm_min, abs=1e-3)  # smooth: below
    assert oc.polish.side_changed[0] and oc.sides == ["above"]
    assert oc.table.rpm[0] == pytest.approx(band.rpm_max, abs=1e-3)
    assert oc.table.nogo_side == ["above"]
    assert oc.table.power[0] < oc.table_nlp.power[0] * (1 - 5e-4)
    # brute force: every rpm (1-rpm steps and the band edges) outside the band
    p = oc.problem
    rpm = np.concatenate([np.arange(800.0, math.floor(p.rpm_ub0[0]) + 1.0),
                          [band.rpm_min, band.rpm_max]])
    rpm = rpm[band_index(rpm, [band]) < 0]
    op = Operating.flight(np.full(rpm.size, 72.94), rpm, np.full(rpm.size, 294.1))
    tr = trim_pitch(p.rotor, op, np.full(rpm.size, 1148.3), pitch_bounds=p.pitch_bounds)
    r = tr.result
    ok = tr.reachable[0] & (r.status[0] == OK) & r.alpha_trusted[0].all(axis=-1)
    assert oc.table.power[0] <= np.min(np.where(ok, r.power[0], np.inf)) * (1 + 1e-6)
    cost = next(c for c in result.band_costs() if c["moved"])
    assert cost["sides"] == ["above"] and cost["cost_kWh"] > 0
