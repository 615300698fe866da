"""The design loop evaluates each blade element at its own Reynolds number, with the physics
of the numpy analysis (issue 22 item 1).

A candidate of the paper's problem (its selected propeller's variables) is evaluated by the
batch problem (:meth:`DesignProblem.evaluate_batch`); the propeller it describes (the
design's own output path, :func:`propsched.design.front.propeller_from_row`) is then analysed
by the numpy BEM (:func:`propsched.bem.analyze`) at the design point and at the takeoff rpm
and pitch the design loop found, under the same run configuration:

* design point: the analysis gives the design thrust to 1e-9 and the design loop's power to
  1e-9 (the MIL design is exactly consistent with the BEM; its zeta fixed point stops at
  1e-12 and, with element Re, at element Re consistent to 1e-10);
* takeoff: the loop's power is the analysis power at its rpm and pitch to 1e-9 (min_power's
  result is an analysis result), the thrust the required one to the trim tolerance 1e-5.

Both Reynolds modes: ``flight`` (default; Re = chord x relative speed / nu at the point's
altitude, PCHIP in ln Re) and the paper's ``station``. The two give different designs (the
element Re differs from the station rows' Re), so the check is not vacuous.
"""

import numpy as np
import pytest

from propsched.atmosphere import isa
from propsched.bem import OK, Operating, Rotor, analyze
from propsched.config import RunConfig, use
from propsched.design.front import paper_design_variables, propeller_from_row
from propsched.design.problem import PAPER_LOSS, DesignProblem, database_levels
from propsched.design.study import evaluation_frame
from propsched.reynolds import element_reynolds


@pytest.fixture(scope="module")
def problem():
    return DesignProblem()


@pytest.fixture(scope="module")
def evaluated(problem):
    """Per Reynolds mode: the loop's evaluation, the output path's re-evaluation and the
    analyses at the design point and at takeoff (computed once per mode)."""
    cache = {}

    def get(mode):
        if mode not in cache:
            cache[mode] = _evaluate(problem, mode)
        return cache[mode]

    return get


def _evaluate(problem, mode):
    with use(RunConfig(reynolds=mode)):
        X = paper_design_variables(problem)
        ev = problem.evaluate_batch(X)
        frame = evaluation_frame(problem, ev)
        prop, ev2 = propeller_from_row(problem, frame.iloc[0], "candidate", {})
        dp, to = problem.dp, problem.off[0]
        rotor = Rotor.from_propellers([prop])
        at_dp = analyze(rotor, Operating.flight(dp.velocity, ev.rpm_design[0], dp.altitude),
                        0.0, PAPER_LOSS)
        at_to = analyze(rotor, Operating.flight(to.velocity, ev.point_rpm[0, 0], to.altitude),
                        ev.point_pitch[0, 0], PAPER_LOSS)
    return ev, ev2, at_dp, at_to


@pytest.mark.parametrize("mode", ["flight", "station"])
def test_design_evaluation_is_the_numpy_analysis(problem, evaluated, mode):
    ev, ev2, at_dp, at_to = evaluated(mode)
    assert ev.mil_ok[0] and np.isfinite(ev.point_power[0, 0])
    assert np.array_equal(ev.G, ev2.G)  # the output path re-evaluates the same design
    assert at_dp.status[0, 0] == OK and at_to.status[0, 0] == OK
    assert at_dp.thrust[0, 0] == pytest.approx(problem.dp.thrust, rel=1e-9)
    assert at_dp.power[0, 0] == pytest.approx(ev.p_design[0], rel=1e-9)
    assert at_to.thrust[0, 0] == pytest.approx(problem.off[0].thrust, rel=1e-5)
    assert at_to.power[0, 0] == pytest.approx(ev.point_power[0, 0], rel=1e-9)


def test_flight_mode_uses_the_element_reynolds_numbers(problem, evaluated):
    """In flight mode the design's element Re are those of the analysis at each point (chord x
    undisturbed relative speed / nu), not the station rows' Re, and the result differs from
    the station mode's."""
    flight, _, at_dp, at_to = evaluated("flight")
    station, *_ = evaluated("station")
    dp = problem.dp
    re_dp = element_reynolds(flight.chord[0], dp.velocity, flight.rpm_design[0] * np.pi / 30,
                             flight.r_over_R[0] * flight.diameter[0] / 2,
                             isa(dp.altitude).kinematic_viscosity_m2ps)
    np.testing.assert_allclose(at_dp.re[0, 0], re_dp, rtol=1e-12)
    assert not np.allclose(at_to.re[0, 0], at_dp.re[0, 0], rtol=0.05)  # takeoff vs climb
    assert flight.p_design[0] != pytest.approx(station.p_design[0], rel=1e-6)
    assert not np.allclose(flight.chord, station.chord, rtol=1e-6)


def test_database_levels_are_the_database_rows(problem):
    """The design loop's per-airfoil level table holds the database rows themselves (and a
    resampled polar only where an airfoil lacks a level)."""
    db = problem.db
    lv = database_levels(db)
    for row in (0, 1234, db.n_polars - 1):
        af, j = db.polar_airfoil[row], np.searchsorted(lv.re, db.polar_re[row])
        assert lv.rows[af, j] == row
    assert lv.cl.shape[0] >= db.n_polars


@pytest.mark.parametrize("compressibility", ["karman-tsien", "off"])
def test_design_point_polars_are_the_tables_values(problem, compressibility):
    """The Reynolds repair's MIL design evaluates the section polars at the design angles only
    (DesignPointPolars): the batch table's values there, at any element Re (across and beyond
    the levels) and Mach, to rounding (1e-12: the same arithmetic, sums possibly in another
    order)."""
    rng = np.random.default_rng(4)
    X = problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1) for _ in range(6)]))
    idx = problem.polar_rows(X)
    alpha = problem.alpha_design[idx] @ problem.weights.T
    table = problem._build_level_table(problem.db.polar_airfoil[idx], compressibility)
    point = problem.design_point_table(idx, alpha, compressibility)
    re = np.exp(rng.uniform(np.log(1e4), np.log(1e7), (6, 1, problem.n_sections)))
    mach = rng.uniform(0.1, 0.85, re.shape)
    a = alpha[:, None, :]
    want = table(a, mach, re) if compressibility != "off" else table(a, None, re)
    got = point(a, mach, re) if compressibility != "off" else point(a, None, re)
    for w, g in zip(want, got, strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-14)
    with pytest.raises(ValueError, match="design angles"):
        point(a + 0.01, mach, re)
