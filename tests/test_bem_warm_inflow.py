"""The warm-started inflow solve of the trim (``bem.inflow.solve_inflow_near``) finds the
roots of the cold search (``analyze``) to its tolerance, whether the prediction brackets the
root at once, only with its outer points, or not at all (the full search), and the trim's
final result equals a cold analysis at its pitches where some cases went to the scan."""

import math
from dataclasses import fields

import numpy as np
import pytest
from schedule_cases import schedule_rotor

from propsched.bem import LossModel, Operating, analyze, trim_pitch
from propsched.bem.cases import Cases
from propsched.bem.inflow import PHI_XTOL_FAST, solve_inflow_near

V = np.array([30.0, 55.0, 80.0, 110.0, 60.0, 60.0])
RPM = np.array([2200.0, 2000.0, 2300.0, 2500.0, 2000.0, 2000.0])
ALT = np.array([0.0, 1500.0, 3000.0, 6000.0, 500.0, 500.0])
PITCH = np.radians([-20.0, -15.0, -10.0, -5.0, -12.0, -25.0])


def _cases_and_cold():
    cases = Cases.build(schedule_rotor(), Operating.flight(V, RPM, ALT))
    cold = analyze(cases.rotor, cases.op, PITCH[:, None])
    assert np.all(cold.converged)
    return cases, cold


@pytest.mark.parametrize("offset, inner, outer", [
    (1e-6, 1e-5, 1e-3),   # the inner interval brackets every root
    (5e-4, 1e-5, 1e-3),   # only the outer points do: the root right of the prediction
    (-5e-4, 1e-5, 1e-3),  # ... left of it
    (0.3, 1e-5, 1e-3),    # a bad prediction: no sign change at all, the full search
])
def test_warm_solve_finds_the_cold_roots(offset, inner, outer):
    """Every element's inflow angle within the warm tolerance (two estimates agreeing to
    PHI_XTOL_FAST: Illinois converges superlinearly, so the root is closer still; 10x
    allows for the last step) of the cold analysis' root (bracket 1e-10), region 0."""
    cases, cold = _cases_and_cold()
    n, s = cold.phi.shape[0], cold.phi.shape[-1]
    pred = cold.phi - offset
    phi, region = solve_inflow_near(cases.rotor, cases.op, PITCH[:, None], pred,
                                    np.full((n, 1, s), inner), np.full((n, 1, s), outer),
                                    LossModel())
    np.testing.assert_allclose(phi, cold.phi, rtol=0, atol=10 * PHI_XTOL_FAST)
    np.testing.assert_array_equal(region, 0)


def test_trim_result_is_the_cold_analysis_at_its_pitches():
    """With cases the fast trim cannot meet (two thrusts beyond the propeller: the scan),
    the trim's result is field for field a cold analysis of all cases at the returned
    pitches (the re-analysis covers only the scanned cases, element by element the same)."""
    rotor = schedule_rotor()
    op = Operating.flight(V, RPM, ALT)
    thrust = np.array([9000.0, 5000.0, 3000.0, 1500.0, 3e5, 1e6])
    tr = trim_pitch(rotor, op, thrust, pitch_bounds=(math.radians(-60.0), math.radians(20.0)))
    assert not tr.converged[0, 4:].any() and tr.converged[0, :4].all()
    cold = analyze(rotor, op, tr.pitch)
    for f in fields(cold):
        np.testing.assert_array_equal(getattr(tr.result, f.name), getattr(cold, f.name),
                                      err_msg=f.name)
