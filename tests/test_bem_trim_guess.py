"""``bem.trim_pitch`` from a pitch guess (``pitch_guess``, ``slope_guess``: e.g. the trim at
the neighbouring rpm of the same step) gives the cold trim's answer within the trim's thrust
tolerance, and falls back to the full search where the guess is bad."""

import math

import numpy as np
import pytest
from schedule_cases import schedule_rotor

from propsched.bem import Operating, trim_pitch

BOUNDS = (math.radians(-60.0), math.radians(20.0))
RTOL = 1e-6  # trim_pitch's default thrust tolerance
V = np.array([30.0, 55.0, 80.0, 110.0])
ALT = np.array([0.0, 1500.0, 3000.0, 6000.0])
THRUST = np.array([9000.0, 5000.0, 3000.0, 1500.0])
RPM = np.array([2200.0, 2000.0, 2300.0, 2500.0])


def _trim(rpm, **kw):
    op = Operating.flight(V, rpm, ALT)
    return trim_pitch(schedule_rotor(), op, THRUST, pitch_bounds=BOUNDS, xtol=1e-6, **kw)


def _same_root(tr, cold):
    """Both meet the thrust to rtol (each is one cold analysis at its pitch), so their
    pitches differ by at most 2 rtol T / (dT/dpitch) (x1.5 for the curvature)."""
    assert tr.converged.all() and cold.converged.all()
    np.testing.assert_allclose(tr.result.thrust[0], THRUST, rtol=RTOL)
    np.testing.assert_allclose(cold.result.thrust[0], THRUST, rtol=RTOL)
    bound = 1.5 * 2 * RTOL * THRUST / np.abs(cold.slope[0])
    assert np.all(np.abs(tr.pitch[0] - cold.pitch[0]) <= bound)
    np.testing.assert_allclose(tr.result.power[0], cold.result.power[0], rtol=1e-5)


def test_a_guess_from_the_neighbouring_rpm_gives_the_cold_root():
    near = _trim(RPM - 80.0)
    _same_root(_trim(RPM, pitch_guess=near.pitch, slope_guess=near.slope,
                     first_step=math.radians(0.5)), _trim(RPM))


@pytest.mark.parametrize("offset_deg, slope", [(25.0, None), (-40.0, -1.0), (3.0, 1e-3)])
def test_a_bad_guess_falls_back_to_the_cold_root(offset_deg, slope):
    """Guesses far off (beyond stall, at the lower bound) or with a wrong-signed or tiny
    slope: the trim still converges to the cold trim's root within the tolerance."""
    cold = _trim(RPM)
    _same_root(_trim(RPM, pitch_guess=np.clip(cold.pitch + math.radians(offset_deg), *BOUNDS),
                     slope_guess=None if slope is None else np.full((1, 4), slope),
                     first_step=math.radians(0.5)), cold)


def test_the_max_ld_angle_of_the_guess_is_the_whole_grid_argmax():
    """``pitch_guess`` looks the 3/4-radius polar up only at the grid angles inside the
    widest trusted range: the angle is the argmax over the whole grid (the reference form),
    also for a case whose range holds no grid angle, and for a NaN range."""
    from propsched.bem.trim import _max_ld_alpha
    from propsched.polars import ALPHA_GRID_RAD

    def polar(alpha):  # a smooth cl/cd with its best angle inside each case's range
        return 0.1 + 5.7 * np.sin(alpha), 0.01 + 0.5 * (alpha - 0.05) ** 2

    lo = np.radians([-5.0, 2.0, 10.1, 3.0, np.nan])
    hi = np.radians([12.0, 4.0, 10.2, 3.0, 8.0])
    g = ALPHA_GRID_RAD[:, None]
    cl, cd = polar(g + np.zeros((1, lo.size)))
    ld = np.where((g >= lo) & (g <= hi), cl / np.maximum(cd, 1e-6), -np.inf)
    reference = ALPHA_GRID_RAD[np.argmax(ld, axis=0)]
    np.testing.assert_array_equal(_max_ld_alpha(polar, lo, hi, lo.size), reference)
    assert reference[2] == ALPHA_GRID_RAD[0]  # no grid angle in [10.1, 10.2] deg
