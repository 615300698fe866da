"""The one pitch trim (propsched.bem.trim on bem.numerics.secant_root) flags every case it
does not trim: ``TrimResult.converged`` on both its paths, and the schedule tables' re-trim
(``schedule.export.retrim``), which used to return unconverged pitches silently."""

import math
from types import SimpleNamespace

import numpy as np
from schedule_cases import schedule_propeller, schedule_rotor

from propsched.bem import LossModel, Operating, analyze, trim_pitch
from propsched.bem.cases import Cases
from propsched.bem.trim import refine_on_analysis, trim_scan
from propsched.schedule.export import retrim

BOUNDS = (math.radians(-60.0), math.radians(20.0))
V = np.array([30.0, 55.0, 80.0, 110.0, 60.0, 60.0])
RPM = np.array([2200.0, 2000.0, 2300.0, 2500.0, 2000.0, 2000.0])
ALT = np.array([0.0, 1500.0, 3000.0, 6000.0, 500.0, 500.0])
# the last two thrusts are far beyond the propeller (its scan finds ~1.03e4 N at most there)
THRUST = np.array([9000.0, 5000.0, 3000.0, 1500.0, 3e5, 1e6])


def test_trim_pitch_flags_exactly_the_cases_it_cannot_trim():
    """Converged cases meet the thrust of the returned result to 10 rtol (the fast path's
    acceptance after its re-analysis); the unreachable ones are flagged on both counts."""
    op = Operating.flight(V, RPM, ALT)
    tr = trim_pitch(schedule_rotor(), op, THRUST, pitch_bounds=BOUNDS, rtol=1e-9)
    np.testing.assert_array_equal(tr.converged[0], [True] * 4 + [False] * 2)
    np.testing.assert_array_equal(tr.reachable[0], tr.converged[0])
    ok = tr.converged[0]
    np.testing.assert_allclose(tr.result.thrust[0, ok], THRUST[ok], rtol=1e-8)


def test_scan_path_refines_the_bracket_to_the_thrust_tolerance():
    """The reference path (a scan that only finds the bracket, then secant_root on it with
    full analyses) meets the thrust to rtol 1e-9 where a root lies in the bounds, and finds
    the same root as the fast path (thrust monotone in pitch here: one root)."""
    rotor = schedule_rotor()
    op = Operating.flight(V, RPM, ALT)
    pitch, reachable, max_thrust, converged = trim_scan(rotor, op, THRUST, BOUNDS, 10,
                                                        LossModel(), 1e-12, 1e-9)
    np.testing.assert_array_equal(converged[0], [True] * 4 + [False] * 2)
    np.testing.assert_array_equal(reachable[0], converged[0])
    assert np.all(max_thrust[0, 4:] < THRUST[4:])
    res = analyze(rotor, op, pitch)
    np.testing.assert_allclose(res.thrust[0, :4], THRUST[:4], rtol=1e-9)
    fast = trim_pitch(rotor, op, THRUST, pitch_bounds=BOUNDS, rtol=1e-9)
    np.testing.assert_allclose(pitch[0, :4], fast.pitch[0, :4], atol=1e-8)


def test_retrim_flags_steps_it_cannot_trim_and_meets_the_others():
    """From pitches 0.5 deg off the trim, the re-trim meets the thrust to its rtol 1e-9 on
    the reachable steps (the result being exactly analyze's at the returned pitch) and
    flags the two unreachable ones instead of returning them as trimmed."""
    rotor = schedule_rotor()
    op = Operating.flight(V, RPM, ALT)
    tr = trim_pitch(rotor, op, THRUST, pitch_bounds=BOUNDS)
    pitch0 = tr.pitch[0] + math.radians(0.5)
    mission = SimpleNamespace(velocity_mps=V, altitude_m=ALT, thrust_N=THRUST)
    pitch, res, converged = retrim(rotor, mission, RPM, pitch0)
    np.testing.assert_array_equal(converged, [True] * 4 + [False] * 2)
    np.testing.assert_allclose(res.thrust[0, :4], THRUST[:4], rtol=1e-9)
    exact = analyze(rotor, op, pitch[None, :])
    np.testing.assert_array_equal(res.thrust, exact.thrust)
    np.testing.assert_array_equal(res.power, exact.power)


def test_refine_on_analysis_corrects_a_pitch_in_two_secant_steps():
    """min_power's last correction (a pitch that analyze finds off the target, plus a point
    1e-4 rad above it, two secant steps on full analyses): from 0.05 deg off the trim the
    thrust meets rtol 1e-6 (secant convergence from 1e-3 relative error: ~1e-3 * 1e-3)."""
    rotor = schedule_rotor()
    op = Operating.flight(V[:4], RPM[:4], ALT[:4])
    tr = trim_pitch(rotor, op, THRUST[:4], pitch_bounds=BOUNDS, rtol=1e-10)
    p = tr.pitch[0] + math.radians(0.05)
    up = p + 1e-4
    cases = Cases.build(rotor, op)
    t_p = analyze(rotor, op, p[None, :]).thrust[0]
    t_up = analyze(rotor, op, up[None, :]).thrust[0]
    assert np.all(np.abs(t_p / THRUST[:4] - 1.0) > 1e-4)  # a real correction
    root = refine_on_analysis(cases, THRUST[:4], LossModel(), up, t_up - THRUST[:4], p,
                              t_p - THRUST[:4], *BOUNDS, rtol=1e-6, maxiter=2)
    assert root.converged.all()
    thrust = analyze(rotor, op, root.x[None, :]).thrust[0]
    np.testing.assert_allclose(thrust, THRUST[:4], rtol=1e-6)
    np.testing.assert_allclose(root.x, tr.pitch[0], atol=1e-6)



def test_the_scan_analyses_all_its_pitches_in_one_batch_bit_for_bit():
    """``trim_scan`` analyses its pitches as one batch of repeated points: the thrust of each
    (pitch, design, point) equals that point's own analysis at that pitch, bit for bit (two
    designs, per-design pitch bounds)."""
    from propsched.bem import Rotor
    from propsched.bem.trim import _per_scan_pitch, _scan_analysis

    one_rotor = schedule_rotor()
    prop = schedule_propeller()
    rotor = Rotor.from_propellers([prop, prop])
    op = Operating.flight(V[:4], RPM[:4], ALT[:4])
    lo = np.array([[math.radians(-20.0)], [math.radians(-10.0)]]) + np.zeros((2, 4))
    hi = lo + math.radians(40.0)
    scan = lo + np.linspace(0.0, 1.0, 5)[:, None, None] * (hi - lo)
    got = _per_scan_pitch(_scan_analysis(rotor, op, scan, (2, 4), LossModel()).thrust, 5,
                          (2, 4))
    assert got.shape == (5, 2, 4)
    for i, p in enumerate(scan):
        for d in range(2):
            for j in range(4):
                alone = analyze(one_rotor, Operating.flight(V[j], RPM[j], ALT[j]),
                                np.array([[p[d, j]]]))
                assert got[i, d, j] == alone.thrust[0, 0]
