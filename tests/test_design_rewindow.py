"""The design batch's Reynolds table packed over each design's Re window
(:mod:`propsched.design.rewindow`) evaluates exactly as the table over every level: same
values and PCHIP slopes inside the window, the same clamp-and-flag beyond the database, and
an element outside its window never reads another level's data (it raises, and the
evaluation flies the block again on the whole table)."""

import numpy as np
import pytest

from propsched.bem.cases import CasePolars
from propsched.design import rewindow
from propsched.design.problem import DesignProblem, database_levels
from propsched.design.rewindow import (
    flight_reynolds_bounds,
    reynolds_window,
    windowed_table,
)
from propsched.polars import ReynoldsWindowExceeded
from propsched.reynolds import element_reynolds, locate


@pytest.fixture(scope="module")
def problem():
    return DesignProblem()


def _tables(problem, n, seed, model="karman-tsien"):
    """Full and windowed tables of ``n`` random designs, with an MIL-like blade (chord,
    radius, rpm) per design and the element Re bounds of every point."""
    rng = np.random.default_rng(seed)
    X = problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1) for _ in range(n)]))
    (idx, _, _, _, rpm), (R, _, r, _) = problem._layout(X)
    chord = R[:, None] * rng.uniform(0.04, 0.25, (n, problem.n_sections))
    window = problem._reynolds_window(chord, r, R, rpm)
    af = problem.db.polar_airfoil[idx]
    full = problem._build_level_table(af, model)
    lv = database_levels(problem.db)
    win = windowed_table(problem.weights, lv, af, problem._station_mach(af, model), model,
                         problem.section_stall(af), *window)
    return rng, chord, r, R, rpm, window, full, win


def test_window_is_narrower_than_the_levels(problem):
    *_, window, full, win = _tables(problem, 6, 1)
    width = window[1]
    assert width < full.log_re.size  # the point of the window
    assert win._table.packed.shape[0] * full.log_re.size == full._table.packed.shape[0] * width


@pytest.mark.parametrize("width, chunk", [(2, 8), (3, 8), (5, 8), (3, 2)])
def test_packed_rows_are_the_whole_tables_rows(problem, width, chunk, monkeypatch):
    """Every packed row of a windowed table (value, ln Re slope and their angle steps, for cl
    and cd) is bitwise the whole table's row at the same level, for windows starting
    anywhere: at the first level, inside, ending at the last level (where the slopes use the
    end formula), and for designs in any chunk (:data:`~propsched.design.rewindow.
    WINDOW_CHUNK`: 9 designs in chunks of 8 and 1, or of 2 and a last one)."""
    monkeypatch.setattr(rewindow, "WINDOW_CHUNK", chunk)
    rng = np.random.default_rng(20 + width)
    n, s = 9, problem.n_sections
    X = problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1) for _ in range(n)]))
    af = problem.db.polar_airfoil[problem.polar_rows(X)]
    lv = database_levels(problem.db)
    n_lev = lv.re.size
    start = rng.integers(0, n_lev - width + 1, (n, s))
    start[0, 0], start[0, 1] = 0, n_lev - width  # both database ends
    full = problem._build_level_table(af, "off")
    win = windowed_table(problem.weights, lv, af, None, "off", problem.section_stall(af),
                         start, width)
    n_alpha = full.cl.shape[-1]
    whole = full._table.packed.reshape(n, s, n_alpha, n_lev, -1)
    got = win._table.packed.reshape(n, s, n_alpha, width, -1)
    levels = start[:, :, None] + np.arange(width)  # (n, s, width)
    want = np.take_along_axis(whole, levels[:, :, None, :, None], axis=3)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(win.cl, np.take_along_axis(full.cl, levels[..., None], 2))
    # everything besides the packed levels is the whole table's
    for name in ("level_trusted_min", "level_trusted_max", "alpha_trusted_min",
                 "alpha_trusted_max", "alpha_data_min", "alpha_data_max", "stall", "log_re"):
        np.testing.assert_array_equal(getattr(win, name), getattr(full, name))


@pytest.mark.parametrize("seed, model", [(2, "karman-tsien"), (3, "off")])
def test_windowed_lookups_equal_the_full_table(problem, seed, model):
    """Random designs, random element states at the points' bounds: every lookup (plain
    call with the Mach correction, per-case rows of :class:`CasePolars`) bitwise equal."""
    rng, chord, r, _, _, window, full, win = _tables(problem, 7, seed, model)
    start, width = window
    n, s = chord.shape
    # element Re of random flight states over the design's rpm and speeds (inside the bound)
    dp = problem.dp
    omega = rng.uniform(800.0, 2700.0, (n, 9, 1)) * np.pi / 30.0
    velocity = rng.uniform(0.0, dp.velocity, (n, 9, 1))
    nu = problem.atm_design.kinematic_viscosity_m2ps
    re = element_reynolds(chord[:, None, :], velocity, omega, r[:, None, :], nu)
    j = locate(full.log_re, re).j
    first = start[:, None, :]
    inside = (j >= first) & (j + 1 <= first + width - 1)
    assert inside.mean() > 0.5  # mostly states the flights reach
    re = np.where(inside, re, np.exp(0.5 * (full.log_re[first] + full.log_re[first + 1])))
    alpha = rng.uniform(-0.4, 0.5, re.shape)
    mach = rng.uniform(0.0, 0.7, re.shape)
    for got, want in zip(win(alpha, mach, re), full(alpha, mach, re), strict=True):
        np.testing.assert_array_equal(got, want)
    k = np.arange(n)
    cw, cf = CasePolars.from_table(win, k), CasePolars.from_table(full, k)
    np.testing.assert_array_equal(cw(alpha, None, re)[0], cf(alpha, None, re)[0])
    kk, ss = np.repeat(k, s), np.tile(np.arange(s), n)
    flat_re = re[:, 0, :].reshape(-1)
    a = alpha[:, 0, :].reshape(-1)
    for got, want in zip(cw.rows(kk, ss, flat_re)(a), cf.rows(kk, ss, flat_re)(a), strict=True):
        np.testing.assert_array_equal(got, want)


def test_window_covers_clamped_elements(problem):
    """Bounds beyond the database range give windows at its ends, and elements beyond it
    (clamped, flagged) read the end levels exactly as with the whole table."""
    lv = database_levels(problem.db)
    log_re = np.log(lv.re)
    n_lev = lv.re.size
    start, width = reynolds_window(np.full((2, 3), lv.re[0] / 10.0), np.full((2, 3), lv.re[1]),
                                   log_re)
    assert np.all(start == 0) and width == 3  # levels 0, 1 and 2 (margin past level 1)
    start, width = reynolds_window(np.full((2, 3), lv.re[-2] * 1.1),
                                   np.full((2, 3), lv.re[-1] * 10.0), log_re)
    assert np.all(start + width == n_lev) and width == 2
    assert reynolds_window(np.full((1, 2), 1e3), np.full((1, 2), 1e8), log_re) is None
    af = problem.db.polar_airfoil[problem.polar_rows(problem.on_grid(np.zeros((3, 8))))]
    s = problem.n_sections
    full = problem._build_level_table(af, "karman-tsien")
    mach = problem._station_mach(af, "karman-tsien")
    alpha = np.full((3, 2, s), 0.1)
    for first, re in ((n_lev - 3, lv.re[-1] * 50.0), (0, lv.re[0] / 50.0)):
        win = windowed_table(problem.weights, lv, af, mach, "karman-tsien",
                             problem.section_stall(af), np.full((3, s), first), 3)
        re = np.full(alpha.shape, re)
        for got, want in zip(win(alpha, np.full(alpha.shape, 0.5), re),
                             full(alpha, np.full(alpha.shape, 0.5), re), strict=True):
            np.testing.assert_array_equal(got, want)


def test_element_outside_its_window_raises_not_reads(problem):
    """An element whose Re needs a level pair below or above its row's window raises
    :class:`ReynoldsWindowExceeded` (never another level's data), in both lookup paths,
    also for the first row (whose pair below the window would be a negative offset)."""
    *_, full, _ = _tables(problem, 4, 5)
    lv = database_levels(problem.db)
    af = problem.db.polar_airfoil[problem.polar_rows(problem.on_grid(np.zeros((4, 8))))]
    s = problem.n_sections
    win = windowed_table(problem.weights, lv, af, None, "off", problem.section_stall(af),
                         np.full((4, s), 2), 3)  # levels 2, 3, 4: pairs (2, 3) and (3, 4)
    alpha = np.zeros((4, 1, s))
    inside = np.full((4, 1, s), np.sqrt(lv.re[2] * lv.re[4]))
    win(alpha, None, inside)  # reads
    for level in (1, 4):  # pair (1, 2) below the window, (4, 5) above it
        bad = inside.copy()
        bad[0, 0, 0] = np.sqrt(lv.re[level] * lv.re[level + 1])
        with pytest.raises(ReynoldsWindowExceeded):
            win(alpha, None, bad)
        with pytest.raises(ReynoldsWindowExceeded):
            CasePolars.from_table(win, np.arange(4)).rows(
                np.arange(4), np.zeros(4, dtype=int), bad[:, 0, 0])(np.zeros(4))
    assert full.log_re.size == lv.re.size


def test_evaluation_falls_back_to_the_whole_table(problem, monkeypatch):
    """A window too narrow for the flights (forced here) makes the evaluation raise inside
    the BEM and fly the block again on every level: the same evaluation as without
    windows."""
    rng = np.random.default_rng(6)
    X = problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1) for _ in range(12)]))
    designed = problem.mil_batch(X, design_point_only=True)
    want = problem._evaluate_designed(X, designed, windowed=False)
    if not designed[4].any():
        pytest.skip("no design of the sample has a MIL blade")  # pragma: no cover
    calls = []

    def narrow(lo, hi, log_re):
        calls.append(1)
        return np.zeros(lo.shape, dtype=np.intp), 2  # levels 0 and 1 only

    monkeypatch.setattr("propsched.design.problem.reynolds_window", narrow)
    with pytest.raises(ReynoldsWindowExceeded):
        problem._evaluate_designed(X, designed, windowed=True)
    got = problem._evaluate_block(X)
    assert calls
    np.testing.assert_array_equal(got.G, want.G)
    np.testing.assert_array_equal(got.objectives, want.objectives)


@pytest.mark.parametrize("seed", [8, 9])
def test_evaluation_on_windows_equals_the_whole_table(problem, seed):
    """A random batch evaluated on the windowed tables (without the fallback: a window too
    narrow would raise here) gives bitwise the evaluation on every level, with windows
    narrower than the database."""
    rng = np.random.default_rng(seed)
    X = problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1) for _ in range(30)]))
    designed = problem.mil_batch(X, design_point_only=True)
    (_, _, _, _, rpm), (R, _, r, _), _, mil, ok, _ = designed
    k = np.flatnonzero(ok)
    assert k.size
    _, width = problem._reynolds_window(mil.chord[k], r[k], R[k], rpm[k])
    assert width < database_levels(problem.db).re.size
    got = problem._evaluate_designed(X, designed, windowed=True)
    want = problem._evaluate_designed(X, designed, windowed=False)
    for name in ("G", "objectives", "p_design", "point_power", "point_rpm", "point_pitch",
                 "point_beta75", "mission_energy", "chord", "twist"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)


def test_bound_holds_the_flown_element_re(problem):
    """The element Re of every off-design state the evaluation's minimum-power search
    returns lies inside the bound, with the margin to spare."""
    from propsched.bem import Rotor
    from propsched.design.problem import case_polars

    rng = np.random.default_rng(7)
    X = problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1) for _ in range(20)]))
    designed = problem.mil_batch(X, design_point_only=True)
    (idx, _, B, h, _), (R, _, r, dr), _, mil, ok, _ = designed
    k = np.flatnonzero(ok)
    assert k.size
    pts = [([p.velocity], [p.altitude], p.rpm_bounds[0], p.rpm_bounds[1]) for p in problem.off]
    lo, hi = flight_reynolds_bounds(mil.chord[k], r[k], R[k], pts, problem.req.tip_mach)
    rotor = Rotor.from_arrays(r[k], dr[k], mil.chord[k], mil.twist[k], B[k], R[k], (h * R)[k],
                              case_polars(problem.section_table(idx[k]), np.arange(k.size)))
    off = problem.off
    mp = problem._fly(rotor, np.array([p.velocity for p in off]),
                      np.array([p.altitude for p in off]), np.array([p.thrust for p in off]),
                      (np.array([p.rpm_bounds[0] for p in off]),
                       np.array([p.rpm_bounds[1] for p in off])),
                      (np.array([p.beta75_bounds[0] for p in off]),
                       np.array([p.beta75_bounds[1] for p in off])))
    re = mp.result.re  # (N, P, S)
    flown = np.isfinite(re)
    assert flown.any()
    assert np.all(np.where(flown, re, lo[:, None]) >= lo[:, None] * (1.0 - 1e-12))
    assert np.all(np.where(flown, re, hi[:, None]) <= hi[:, None] * (1.0 + 1e-12))
    assert rewindow.WINDOW_MARGIN > 0


def test_interior_pchip_slopes_are_those_of_the_longer_run():
    """The interior-only PCHIP slopes of a run of levels equal the whole run's slopes there
    (bitwise: each reads its two neighbours with the same operations)."""
    from propsched.reynolds import pchip_slopes

    rng = np.random.default_rng(11)
    x = np.log(np.array([3e4, 5e4, 1e5, 2e5, 5e5, 1e6, 2e6, 5e6]))
    y = rng.normal(size=(3, 8, 5)).cumsum(axis=1) * rng.choice([-1.0, 1.0], (3, 8, 5))
    whole = pchip_slopes(x, y, 1)
    for a in range(1, 5):
        np.testing.assert_array_equal(
            pchip_slopes(x[a - 1:a + 4], y[:, a - 1:a + 4], 1, interior=True),
            whole[:, a:a + 3])
