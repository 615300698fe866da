"""The shorter chain of one trim call (``bem.trim.trim_cases``): the residual of all cases is
set up once per call and moved to each new pitch (``ElementResidual.at_theta``), and the
thrust of each step is summed from that residual's prepared element polars
(``inflow.residual_loads``). Both must give the values of a residual built afresh and of
``rotor_loads`` on the rotor polar bit for bit, for a Mach-0 Re-less rotor and for the
bundled propeller (Reynolds-dependent, Mach-corrected polars), so that the trim's answers do
not move."""

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from schedule_cases import schedule_propeller, schedule_rotor

from propsched.analysis import prepared_rotor
from propsched.bem import LossModel, Operating, Rotor, analyze, trim_pitch
from propsched.bem.cases import Cases
from propsched.bem.inflow import ElementResidual, residual_loads, rotor_loads, solve_inflow
from propsched.bem.trim import trim_scan
from propsched.geometry import load_propeller

BUNDLED = Path(__file__).resolve().parents[1] / "src" / "propsched" / "data" / \
    "paper_propeller.json"


def _bundled_rotor():
    return prepared_rotor(load_propeller(BUNDLED)).rotor


@pytest.mark.parametrize("make_rotor", [schedule_rotor, _bundled_rotor])
def test_residual_moved_to_another_pitch_is_the_residual_built_there(make_rotor):
    """at_theta(theta) evaluates exactly as ElementResidual(..., theta, ...) at many angles
    (all elements and a subset), and leaves the residual it came from unchanged."""
    rng = np.random.default_rng(3)
    n = 7
    op = Operating.flight(rng.uniform(0.0, 120.0, n), rng.uniform(900.0, 2500.0, n),
                          rng.choice([0.0, 4000.0], n))
    cases = Cases.build(make_rotor(), op)
    loss = LossModel()
    p0, p1 = rng.uniform(-0.5, 0.3, (2, n))
    first = ElementResidual(cases.rotor, cases.op, cases.rotor.twist + p0[:, None, None], loss)
    moved = first.at_theta(cases.rotor.twist + p1[:, None, None])
    fresh = ElementResidual(cases.rotor, cases.op, cases.rotor.twist + p1[:, None, None], loss)
    again = ElementResidual(cases.rotor, cases.op, cases.rotor.twist + p0[:, None, None], loss)
    every = np.arange(fresh.size)
    some = every[::3]
    phi = rng.uniform(-1.5, 3.0, (4, fresh.size))
    np.testing.assert_array_equal(moved(phi, every), fresh(phi, every))
    np.testing.assert_array_equal(moved(phi[:, some], some), fresh(phi[:, some], some))
    np.testing.assert_array_equal(first(phi, every), again(phi, every))
    got, ref = moved.loads(phi[0]), fresh.loads(phi[0])
    for f in fields(ref):
        np.testing.assert_array_equal(getattr(got, f.name), getattr(ref, f.name))


@pytest.mark.parametrize("make_rotor", [schedule_rotor, _bundled_rotor])
def test_loads_from_the_prepared_residual_are_the_rotor_loads(make_rotor):
    """residual_loads gives rotor_loads' thrust, torque and OK flags bit for bit, over points
    from windmilling to high load (some OK, some not)."""
    rpm = np.linspace(800.0, 2600.0, 12)
    op = Operating.flight(np.full(12, 90.0), rpm, 2000.0)
    cases = Cases.build(make_rotor(), op)
    pitch = np.linspace(-0.6, 0.4, 12)[:, None]
    phi, _, region = solve_inflow(cases.rotor, cases.op, pitch)
    f = ElementResidual(cases.rotor, cases.op, cases.rotor.twist + pitch[..., None],
                        LossModel())
    got = residual_loads(f, cases.rotor, cases.op, phi, region)
    ref = rotor_loads(cases.rotor, cases.op, pitch, phi, region, LossModel())
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_array_equal(a, b)
    assert got[2].any() and not got[2].all()


@pytest.mark.parametrize("thrust", [
    [9000.0, 5000.0, 3000.0, 1500.0],  # every case trimmed on the fast path
    [9000.0, 5000.0, 3e5, 1500.0],     # one beyond reach: the scan, parts assembled
])
def test_trim_result_is_a_cold_analysis_at_its_pitches_for_two_designs(thrust):
    """The trim's result (on the fast path analysed with the trim's own residual of all
    cases moved to the final pitches) is field for field, shape and dtype, the cold
    ``analyze`` of the (2 designs, 4 points) batch at the returned pitches."""
    prop = schedule_propeller()
    rotor = Rotor.from_propellers([prop, prop])
    op = Operating.flight(np.array([30.0, 55.0, 80.0, 110.0]),
                          np.array([2200.0, 2000.0, 2300.0, 2500.0]),
                          np.array([0.0, 1500.0, 3000.0, 6000.0]))
    target = np.array([thrust, np.array(thrust) * 0.9])
    bounds = (np.radians([[-60.0], [-55.0]]), np.radians([[20.0], [25.0]]))
    tr = trim_pitch(rotor, op, target, pitch_bounds=bounds)
    assert tr.converged.sum() == (8 if thrust[2] < 1e5 else 6)
    cold = analyze(rotor, op, tr.pitch)
    for f in fields(cold):
        got, ref = np.asarray(getattr(tr.result, f.name)), np.asarray(getattr(cold, f.name))
        assert got.shape == ref.shape and got.dtype == ref.dtype, f.name
        np.testing.assert_array_equal(got, ref, err_msg=f.name)


def test_scan_returns_the_analysis_of_its_pitches_without_analysing_them_again():
    """trim_scan(with_analysis=True) takes the analysis at each returned pitch from the scan
    (unreachable: the scan's best pitch) or from the refinement's newest iterate: field for
    field, shape and dtype, the cold analysis at those pitches, with the same pitches as
    without it."""
    prop = schedule_propeller()
    rotor = Rotor.from_propellers([prop, prop])
    op = Operating.flight(np.array([30.0, 55.0, 80.0]), np.array([2200.0, 2000.0, 2300.0]),
                          np.array([0.0, 1500.0, 3000.0]))
    target = np.array([[9000.0, 3e5, 3000.0], [8000.0, 4000.0, 2e6]])
    bounds = (np.radians([[-60.0], [-55.0]]), np.radians([[20.0], [25.0]]))
    plain = trim_scan(rotor, op, target, bounds, 10, LossModel(), 1e-7, 1e-6)
    *out, got = trim_scan(rotor, op, target, bounds, 10, LossModel(), 1e-7, 1e-6,
                          with_analysis=True)
    for a, b in zip(out, plain, strict=True):
        np.testing.assert_array_equal(a, b)
    assert out[1].sum() == 4  # two beyond reach, four refined
    cold = analyze(rotor, op, out[0])
    for f in fields(cold):
        g, ref = np.asarray(getattr(got, f.name)), np.asarray(getattr(cold, f.name))
        assert g.shape == ref.shape and g.dtype == ref.dtype, f.name
        np.testing.assert_array_equal(g, ref, err_msg=f.name)
