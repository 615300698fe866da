"""No-go bands by branch enumeration: exact against brute force and exhaustive enumeration,
better than the paper's "nearest allowed rpm" rule where that rule is not optimal."""

import itertools
import math

import numpy as np
import pytest
from schedule_cases import LIMITS, schedule_propeller, schedule_rotor

from propsched.bem import OK, Operating, Rotor, trim_pitch
from propsched.config import PAPER, use
from propsched.schedule.branch import Band, band_index, enumerate_bands, nearest_edge_rule
from propsched.schedule.limits import Limits
from propsched.schedule.mission import mission_from_arrays
from propsched.schedule.nlp import twist75
from propsched.schedule.problem import ModeProblem


def _power_curve(velocity, altitude, thrust, rpm, rotor=None):
    """Exact numpy-BEM power (pitch trimmed) at each rpm; inf where not a valid trim."""
    op = Operating.flight(np.full(rpm.size, velocity), rpm, np.full(rpm.size, altitude))
    rotor = schedule_rotor() if rotor is None else rotor
    tr = trim_pitch(rotor, op, thrust, pitch_bounds=LIMITS.pitch_offset_bounds(
        twist75(schedule_propeller())))
    r = tr.result
    ok = tr.reachable[0] & (r.status[0] == OK) & r.alpha_trusted[0].all(axis=-1)
    return np.where(ok, r.power[0], np.inf)


DESCENT = (100.21, 700.0, 1417.0)  # Table 4, step 42: flat power above the optimum rpm


def _constructed_case(rotor):
    """A band around the relaxed optimum whose NEAREST edge is the worse side: the optimum sits
    closer to the lower edge, but power rises faster below the optimum than above it."""
    v, h, t = DESCENT
    rpm = np.arange(900.0, 2400.0 + 1, 1.0)
    p = _power_curve(v, h, t, rpm, rotor)
    r_opt = rpm[int(np.argmin(p))]
    for width in range(150, 900, 10):
        lo, hi = r_opt - 0.42 * width, r_opt + 0.58 * width
        p_lo, p_hi = np.interp(lo, rpm, p), np.interp(hi, rpm, p)
        if p_lo > p_hi * 1.003:  # the far edge is better by > 0.3 %
            allowed = (rpm <= lo) | (rpm >= hi)
            return Band(float(lo), float(hi), "constructed"), rpm, p, allowed
    raise AssertionError("power curve not asymmetric enough for the constructed case")


def test_enumeration_finds_the_better_side_where_nearest_edge_is_not_optimal():
    """Built on the Mach-0 (paper) polars, whose descent power curve is flat above the optimum
    and steep below; with the Mach drag rise (default) it is nearly symmetric and no band of
    this shape exists (README, "Compressibility")."""
    with use(PAPER):
        _enumeration_case()


def _enumeration_case():
    rotor = Rotor.from_propellers([schedule_propeller()])
    band, _, p, allowed = _constructed_case(rotor)
    v, h, t = DESCENT
    # a second, free step checks that independent steps are left alone
    m = mission_from_arrays([h, 3048.0], [v, 114.15], [t, 3300.0], phase=["descent", "cruise"])
    problem = ModeProblem("multi", m, schedule_propeller(), LIMITS, rotor=rotor)
    relaxed = problem.solve()
    assert band_index(relaxed.rpm_var, [band]).tolist() == [0, -1]
    assert relaxed.rpm_var[0] - band.rpm_min < band.rpm_max - relaxed.rpm_var[0]  # lower edge
    result = enumerate_bands(problem, relaxed, [band], progress=False)
    final = result.solution
    assert result.side == ["above", "free"]
    assert final.rpm_var[0] >= band.rpm_max - 1e-6
    assert final.rpm_var[1] == pytest.approx(relaxed.rpm_var[1], abs=0.5)
    # equals the brute-force best allowed rpm within 0.1 % of power (exact BEM at both)
    p_best = float(np.min(np.where(allowed, p, np.inf)))
    p_final = float(_power_curve(v, h, t, np.array([final.rpm_var[0]]), rotor)[0])
    assert p_final == pytest.approx(p_best, rel=1e-3)
    # the paper's rule (nearest allowed rpm) is measurably worse here
    rule = nearest_edge_rule(problem, relaxed, [band])
    assert rule.rpm_var[0] == pytest.approx(band.rpm_min, abs=1e-6)
    assert rule.energy_var[0] > final.energy_var[0] * 1.002
    assert result.band_cost_J[0] == pytest.approx(final.energy - relaxed.energy, rel=1e-6)
    assert result.band_cost_J[0] > 0


def test_uncoupled_enumeration_equals_per_step_brute_force_over_allowed_rpm():
    """Several steps in two bands, solved in batched rounds; each step's final power equals
    the brute-force minimum over the rpm outside the bands (1-rpm grid) within 0.1 %."""
    h = np.array([700.0, 370.0, 2000.0])
    v = np.array([100.21, 74.53, 105.0])
    t = np.array([1417.0, 1445.9, 4200.0])
    m = mission_from_arrays(h, v, t, phase=["descent", "descent", "climb"])
    problem = ModeProblem("multi", m, schedule_propeller(), LIMITS)
    relaxed = problem.solve()
    bands = [Band(relaxed.rpm[0] - 60.0, relaxed.rpm[0] + 40.0),
             Band(relaxed.rpm[2] - 30.0, relaxed.rpm[2] + 30.0)]
    result = enumerate_bands(problem, relaxed, bands, progress=False)
    final = result.solution
    assert np.all(band_index(final.rpm, bands) < 0)
    for i in range(3):
        rpm = np.arange(800.0, min(2700.0, problem.rpm_ub0[i]) + 1e-9, 1.0)
        allowed = band_index(rpm, bands) < 0
        p = _power_curve(v[i], h[i], t[i], rpm[allowed])
        p_final = float(_power_curve(v[i], h[i], t[i], np.array([final.rpm[i]]))[0])
        assert p_final == pytest.approx(float(np.min(p)), rel=1e-3), i
    assert result.nodes >= 3 and result.strategy.startswith("independent")


def test_coupled_branch_and_bound_matches_exhaustive_enumeration():
    """With a rate limit the steps interact; branch and bound returns the best of all 2^N
    below/above combinations of the N steps (checked by solving every combination) and obeys
    the limit."""
    h = np.array([700.0, 600.0, 500.0, 420.0])
    v = np.array([100.0, 92.0, 84.0, 76.0])
    t = np.array([1420.0, 1425.0, 1435.0, 1450.0])
    limits = Limits(max_rpm_step=60.0)
    m = mission_from_arrays(h, v, t, phase="descent")
    problem = ModeProblem("multi", m, schedule_propeller(), limits)
    relaxed = problem.solve()
    mid = float(np.mean(relaxed.rpm[1:3]))
    bands = [Band(mid - 45.0, mid + 45.0)]
    inside = np.flatnonzero(band_index(relaxed.rpm, bands) >= 0)
    assert inside.size >= 1
    result = enumerate_bands(problem, relaxed, bands, progress=False)
    final = result.solution
    assert result.strategy.startswith("branch and bound")
    assert np.all(band_index(final.rpm, bands) < 0)
    assert np.all(np.abs(np.diff(final.rpm)) <= 60.0 + 1e-6)
    assert final.energy >= relaxed.energy * (1 - 1e-9)
    best = math.inf
    for sides in itertools.product(("below", "above"), repeat=m.n_steps):
        lb, ub = problem.rpm_lb0.copy(), problem.rpm_ub0.copy()
        for k, side in enumerate(sides):
            if side == "below":
                ub[k] = bands[0].rpm_min
            else:
                lb[k] = bands[0].rpm_max
        sol = problem.solve(lb, ub, warm=relaxed, must_succeed=False, infeasible_ok=True)
        if sol.success and sol.infeasible_steps().size == 0:
            best = min(best, sol.energy)
    assert final.energy == pytest.approx(best, rel=1e-6)


def test_three_speed_levels_obey_the_bands_and_stay_independent():
    h = np.array([300.0, 1500.0, 3048.0, 3048.0, 700.0, 370.0])
    v = np.array([65.0, 90.0, 114.15, 114.15, 100.21, 74.53])
    t = np.array([7000.0, 5200.0, 3300.0, 3250.0, 1417.0, 1445.9])
    phases = ["climb", "climb", "cruise", "cruise", "descent", "descent"]
    m = mission_from_arrays(h, v, t, phase=phases)
    problem = ModeProblem("three", m, schedule_propeller(), LIMITS)
    relaxed = problem.solve()
    assert problem.var_names == ["level climb", "level cruise", "level descent"]
    level = relaxed.rpm_var[2]
    bands = [Band(level - 40.0, level + 80.0)]
    result = enumerate_bands(problem, relaxed, bands, progress=False)
    final = result.solution
    assert np.all(band_index(final.rpm_var, bands) < 0)
    assert result.side == ["free", "free", "below"]
    assert np.allclose(final.rpm_var[:2], relaxed.rpm_var[:2], atol=0.5)
    assert np.allclose(final.energy_var[:2], relaxed.energy_var[:2], rtol=1e-6)
    assert final.energy_var[2] > relaxed.energy_var[2]
    # the shared level drives every step of its group
    assert np.allclose(final.rpm[4:], final.rpm_var[2])


def test_integer_limits_keep_fractional_bounds_and_the_enumeration_ends():
    """Limits given as Python ints (``Limits(rpm_min=800, rpm_max=2500)``, as the API
    example does) once made the rpm-variable bounds integer arrays: the tip-Mach rpm was
    truncated, and a band edge at 1619.5 rpm written into a child node became 1619, inside the
    band, so the enumeration branched on the same band for ever. The bounds stay floats and a
    band with fractional edges around the relaxed optimum is left on one side."""
    v, h, t = DESCENT
    m = mission_from_arrays([h], [v], [t], phase=["descent"])
    limits = Limits(rpm_min=800, rpm_max=2500)
    problem = ModeProblem("multi", m, schedule_propeller(), limits)
    assert problem.rpm_lb0.dtype == float and problem.rpm_ub0.dtype == float
    assert problem.rpm_ub0[0] == pytest.approx(min(2500.0, float(problem.tip_rpm[0])), abs=1e-9)
    relaxed = problem.solve()
    r = float(relaxed.rpm_var[0])
    band = Band(r - 30.25, r + 0.5, "fractional edges")  # the optimum near the upper edge
    result = enumerate_bands(problem, relaxed, [band], progress=False)
    final = float(result.solution.rpm_var[0])
    assert final <= band.rpm_min + 1e-6 or final >= band.rpm_max - 1e-6
    assert result.nodes <= 4  # two sides, nothing re-branched
