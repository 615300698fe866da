"""The paper's Eq. 1 as a batch problem (propsched.design.problem).

* A known design (the paper's selected propeller) evaluated by the batch problem equals an
  independent evaluation through the public per-propeller path: the MIL design of
  ``design_propeller`` (same geometry to 1e-9), ``analyze`` at top of climb (P_TOC, 1e-9)
  and ``analyze`` at the reported takeoff rpm and pitch (thrust 11135 N to 1e-5, power equal
  to 1e-9).
* The fast takeoff search (``min_power``) against the reference search (the original
  grid + golden-section search over scan-based trims, kept as ``trim_scan``): same
  feasibility and power within 1e-4 on a random sample of designs (measured 2e-5 on 300
  designs in development).
* Every constraint flags a hand-made violating design, and a design satisfying everything
  exists in the neighbourhood of the paper's design.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from propsched.bem import OK, Operating, Rotor, analyze, max_rpm_for_tip_mach
from propsched.bem.trim import trim_scan
from propsched.config import PAPER as PAPER_PHYSICS
from propsched.config import use
from propsched.design.front import paper_design_variables
from propsched.design.mil import PAPER_TOC, design_propeller
from propsched.design.problem import (
    PAPER_LOSS,
    DesignProblem,
    chord_peak,
    point_power,
    reynolds_cells,
)
from propsched.design.requirements import load_requirements

AIRFOILS = ("fx74cl6140", "nplx", "naca653218", "m5")
#: the bundled paper requirements (src/propsched/data/requirements/paper.toml)
PAPER = load_requirements(None)
TAKEOFF = PAPER.points[1]
#: the paper problem's constraints, in G order
CONSTRAINTS = ("cr_max", "cr_min", "alpha_1", "alpha_2", "alpha_3", "alpha_4", "re_1", "re_2",
               "re_3", "re_4", "peak", "mach_toc", "takeoff", "stress", "flap_1p", "mil")


@pytest.fixture(autouse=True)
def _paper_mach0():
    """These tests check the paper's problem and its (Mach-0) selected design: the paper's
    polars are Mach 0 at the stations' fixed Reynolds numbers (the design loop's rule), so they
    run under propsched.config.PAPER unless a test says otherwise."""
    with use(PAPER_PHYSICS):
        yield


@pytest.fixture(scope="module")
def problem():
    """Built under PAPER too: a module fixture is set up before the autouse one above, and the
    problem keeps the database of its construction (the Ncrit-9 one of the paper design)."""
    with use(PAPER_PHYSICS):
        return DesignProblem()


def takeoff_power(rotor):
    return point_power(rotor, TAKEOFF.velocity, TAKEOFF.altitude, TAKEOFF.thrust,
                       rpm_bounds=TAKEOFF.rpm_bounds, beta75_bounds=TAKEOFF.beta75_bounds,
                       tip_mach_max=PAPER.tip_mach, loss=PAPER_LOSS)


def test_paper_requirements_are_the_papers_table_2():
    toc = PAPER.design_point
    assert (toc.name, toc.thrust, toc.velocity, toc.altitude) == ("toc", 3530.0, 114.15, 3048.0)
    assert (TAKEOFF.thrust, TAKEOFF.velocity, TAKEOFF.altitude) == (11135.0, 47.30, 0.0)
    assert DesignProblem().constraints == CONSTRAINTS


@pytest.fixture(scope="module")
def paper_X(problem):
    return paper_design_variables(problem)


def _col(name):
    return CONSTRAINTS.index(name)


@pytest.mark.parametrize("compressibility", ["on", "off"])
def test_known_design_matches_public_path(problem, paper_X, compressibility):
    """The batch evaluation is the public MIL design + BEM at the stations' Reynolds numbers
    (the design loop's rule), with Mach-corrected polars (default) and with the paper's
    Mach-0 ones."""
    model = {"on": "karman-tsien", "off": "off"}[compressibility]
    with use(PAPER_PHYSICS.replace(compressibility=model)):
        _known_design_matches_public_path(problem, paper_X)


def _known_design_matches_public_path(problem, paper_X):
    ev = problem.evaluate_batch(paper_X)
    re = problem.db.polar_re[paper_X[0, :4]]  # the same station polars on both paths
    prop, _ = design_propeller(AIRFOILS, 1.879, 8, 0.225, PAPER_TOC, re=re, loss=PAPER_LOSS)
    assert np.allclose(ev.chord[0], prop.chord_m, rtol=1e-9, atol=0)
    assert np.allclose(ev.twist[0], prop.twist_rad, rtol=0, atol=1e-10)
    rotor = Rotor.from_propellers([prop])
    toc = analyze(rotor, Operating.flight(PAPER_TOC.velocity, PAPER_TOC.rpm,
                                          PAPER_TOC.altitude), 0.0, PAPER_LOSS)
    assert toc.thrust[0, 0] == pytest.approx(PAPER_TOC.thrust, rel=1e-9)
    assert ev.p_design[0] == pytest.approx(toc.power[0, 0], rel=1e-9)
    to = analyze(rotor, Operating.flight(TAKEOFF.velocity, ev.point_rpm[0, 0], 0.0),
                 ev.point_pitch[0, 0], PAPER_LOSS)
    assert to.status[0, 0] == OK
    assert to.thrust[0, 0] == pytest.approx(TAKEOFF.thrust, rel=1e-5)
    assert ev.point_power[0, 0] == pytest.approx(to.power[0, 0], rel=1e-9)
    assert to.tip_mach[0, 0] <= 0.8 + 1e-9


def test_bundled_propeller_is_the_paper_design(problem, paper_X):
    from propsched.geometry import load_propeller

    prop = load_propeller(None)
    ev = problem.evaluate_batch(paper_X)
    assert np.allclose(prop.chord_m, ev.chord[0], rtol=1e-6)
    assert np.allclose(prop.twist_rad, ev.twist[0], atol=1e-7)
    assert prop.design["P_TOC_kW"] == pytest.approx(ev.p_design[0] / 1e3, abs=1e-3)
    assert prop.design["takeoff"]["P_Toff_kW"] == pytest.approx(ev.point_power[0, 0] / 1e3,
                                                                 rel=1e-4)


def _reference_min_power(rotor, n_rpm=16, n_golden=12):
    """The original P_Toff search: a grid of n_rpm speeds, golden-section refinement around
    the best, every speed trimmed by the scan-based reference trim."""
    base = Operating.flight(TAKEOFF.velocity, 1000.0, 0.0)
    hi = np.minimum(TAKEOFF.rpm_bounds[1],
                    max_rpm_for_tip_mach(rotor, base.velocity, base.speed_of_sound, 0.8))
    lo = np.minimum(TAKEOFF.rpm_bounds[0], hi)
    tw = rotor.twist75
    bounds = (TAKEOFF.beta75_bounds[0] - tw, TAKEOFF.beta75_bounds[1] - tw)

    def power(rpm):
        op = base.with_omega(rpm * math.pi / 30)
        p, reach, _, _ = trim_scan(rotor, op, TAKEOFF.thrust, bounds, 10, PAPER_LOSS, 1e-7)
        res = analyze(rotor, op, p, PAPER_LOSS)
        return np.where(reach & (res.status == OK), res.power, np.inf)

    grid = lo + np.linspace(0, 1, n_rpm)[:, None, None] * (hi - lo)
    pw = np.stack([power(g) for g in grid])
    j = np.argmin(pw, axis=0)
    step = (hi - lo) / (n_rpm - 1)
    c = np.take_along_axis(grid, j[None], 0)[0]
    a, b = np.maximum(c - step, lo), np.minimum(c + step, hi)
    g = 0.5 * (math.sqrt(5) - 1)
    x1, x2 = b - g * (b - a), a + g * (b - a)
    p1, p2 = power(x1), power(x2)
    for _ in range(n_golden):
        left = p1 <= p2
        a, b = np.where(left, a, x1), np.where(left, x2, b)
        x1n, x2n = b - g * (b - a), a + g * (b - a)
        pn = power(np.where(left, x1n, x2n))
        x1, x2, p1, p2 = (np.where(left, x1n, x2), np.where(left, x1, x2n),
                          np.where(left, pn, p2), np.where(left, p1, pn))
    return np.minimum(np.take_along_axis(pw, j[None], 0)[0], np.minimum(p1, p2))[:, 0]


@pytest.mark.parametrize("n", [pytest.param(30, id="30-designs"),
                               pytest.param(200, id="200-designs", marks=pytest.mark.slow)])
def test_fast_takeoff_search_matches_reference(problem, n):
    rng = np.random.default_rng(11)
    X = rng.integers(problem.xl, problem.xu + 1, size=(n, 8))
    X = problem.snap_reynolds(X)  # more designs with a MIL blade and a reachable thrust
    ev = problem.evaluate_batch(X)
    ok = np.flatnonzero(ev.mil_ok)
    idx, D, B, h, _ = problem.decode(X[ok])
    R = D / 2
    r = ev.r_over_R[ok] * R[:, None]
    dr = (R * (1 - h) / problem.n_sections)[:, None] * np.ones(problem.n_sections)
    rotor = Rotor.from_arrays(r, dr, ev.chord[ok], ev.twist[ok], B, R, h * R,
                              problem.section_table(idx).cases())
    mp = takeoff_power(rotor)
    fast = mp.power[:, 0]
    ref = _reference_min_power(rotor)
    assert np.isfinite(ref).sum() >= 3
    # every design the reference finds feasible the fast search finds too; the fast search
    # may also find a narrow window of reachable thrust that the 10-pitch scan steps over:
    # such results are analyze results at the target thrust
    assert np.all(np.isfinite(fast[np.isfinite(ref)]))
    extra = np.isfinite(fast) & ~np.isfinite(ref)
    assert np.all(np.abs(mp.result.thrust[extra, 0] / TAKEOFF.thrust - 1) < 1e-5)
    assert np.all(mp.result.status[extra, 0] == OK)
    both = np.isfinite(ref)
    assert np.max(np.abs(fast[both] / ref[both] - 1.0)) < 1e-4


# ---------------------------------------------------------------------------- constraints
def _neighbour_feasible(problem, paper_X):
    """A feasible design near the paper's: paper airfoils, Re snapped, hub station swapped
    for each of a few candidate airfoils until every constraint holds."""
    db = problem.db
    for name in ("naca4412", "clarky", "naca2412", "e387", "naca4415", "sd7037", "naca0012"):
        try:
            i = db.polar_index(name, 5e5)
        except Exception:  # noqa: BLE001 - airfoil not in this database
            continue
        X = paper_X.copy()
        X[0, 0] = i
        X = problem.snap_reynolds(X)
        ev = problem.evaluate_batch(X)
        if ev.feasible[0]:
            return X
    return None


def test_paper_design_violates_only_the_minimum_chord(problem, paper_X):
    ev = problem.evaluate_batch(paper_X)
    violated = [c for c, g in zip(CONSTRAINTS, ev.G[0], strict=True) if g > 0]
    # our MIL blade has c/R = 0.031 at the first element (the hub station's FX 74-CL6-140 at
    # Re 2e5 is designed at cl 1.1), below the paper's 0.04
    assert violated == ["cr_min"]
    assert np.min(ev.chord[0]) / (ev.diameter[0] / 2) == pytest.approx(0.031, abs=0.002)


@pytest.mark.parametrize("name, change", [
    ("mach_toc", {7: 3000, 4: 2000}),
    ("mil", {4: 1200, 7: 1000}),
    ("cr_max", {5: 4, 4: 1400, 7: 2000}),
    ("re_3", {2: "naca653218@5e4"}),
    ("takeoff", {4: 1300, 5: 4}),
])
def test_each_constraint_flags_a_violating_design(problem, paper_X, name, change):
    X = paper_X.copy()
    for k, v in change.items():
        if isinstance(v, str):
            airfoil, re = v.split("@")
            v = problem.db.polar_index(airfoil, float(re))
        X[0, k] = v
    ev = problem.evaluate_batch(X)
    assert ev.G[0, _col(name)] > 0, dict(zip(CONSTRAINTS, ev.G[0].round(3), strict=True))
    assert not ev.feasible[0]


def test_alpha_constraint_flags_an_untrusted_station(problem, paper_X):
    # hub station on a polar trusted only from -7 to 7.5 deg: at takeoff the root sections run
    # well above that
    X = paper_X.copy()
    X[0, 0] = problem.db.polar_index("nplx", 1e5)
    ev = problem.evaluate_batch(X)
    assert ev.G[0, _col("alpha_1")] > 0


def test_paper_alpha_mode_caps_the_required_range(paper_X):
    # the literal reading: station 2's polar (NPL ARC CP 1372 at Re 1e6, trusted -17..18.5
    # deg) cannot cover the required -20..30 deg, capped at +-25 deg
    pr = DesignProblem(replace(PAPER, alpha_mode="paper"))
    ev = pr.evaluate_batch(paper_X)
    assert ev.G[0, _col("alpha_2")] > 0


def test_peak_constraint_on_the_chord():
    t = np.linspace(0, 1, 31)
    smooth = 0.1 + 0.3 * np.sin(np.pi * (0.1 + 0.8 * t))
    two_peaks = smooth + 0.06 * np.exp(-((t - 0.2) / 0.05) ** 2)
    step = smooth.copy()
    step[12:] *= 0.7
    g = chord_peak(np.stack([smooth, two_peaks, step]))
    assert g[0] <= 0 and g[1] > 0 and g[2] > 0
    assert chord_peak(smooth[None] * 5)[0] == pytest.approx(g[0])  # scale-free


def test_a_feasible_design_exists_near_the_paper_design(problem, paper_X):
    X = _neighbour_feasible(problem, paper_X)
    assert X is not None
    ev = problem.evaluate_batch(X)
    assert np.all(ev.G[0] <= 0) and np.all(np.isfinite(ev.F[0]))


def test_reynolds_cells_are_log_midpoints():
    lo, hi = reynolds_cells([5e4, 1e5, 2e5])
    assert lo[0] == 0 and hi[-1] == np.inf
    assert hi[0] == pytest.approx(math.sqrt(5e9)) and lo[1] == hi[0]


def test_reynolds_repair_makes_station_polars_consistent(problem):
    rng = np.random.default_rng(5)
    X = rng.integers(problem.xl, problem.xu + 1, size=(150, 8))
    Y = problem.snap_reynolds(X)
    ev = problem.evaluate_batch(Y)
    g_re = ev.G[:, [_col(f"re_{i}") for i in range(1, 5)]]
    # airfoils unchanged, only their Re rows; most stations consistent afterwards (one repair
    # pass: 0.87-0.95 of the stations over 50-design samples of seeds 5-10 with the 7- and the
    # 8-Re database, 0.91 on these 150 designs; the rest sit near a Reynolds-cell edge)
    db = problem.db
    assert np.array_equal(db.polar_airfoil[X[:, :4]], db.polar_airfoil[Y[:, :4]])
    assert np.mean(g_re[ev.mil_ok] <= 0) > 0.85
