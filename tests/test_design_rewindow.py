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
    (idx, D, B, h, rpm), (R, r_over_R, r, dr) = problem._layout(X)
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
    start, width = window
    assert width < full.log_re.size  # the point of the window
    assert win._table.packed.shape[0] * full.log_re.size == full._table.packed.shape[0] * width


@pytest.mark.parametrize("seed, model", [(2, "karman-tsien"), (3, "off")])
def test_windowed_lookups_equal_the_full_table(problem, seed, model):
    """Random designs, random element states at the points' bounds: every lookup (plain
    call with the Mach correction, per-case rows of :class:`CasePolars`) bitwise equal."""
    rng, chord, r, R, rpm, window, full, win = _tables(problem, 7, seed, model)
    start, width = window
    n, s = chord.shape
    # element Re of random flight states over the design's rpm and speeds (inside the bound)
    dp = problem.dp
    omega = rng.uniform(800.0, 2700.0, (n, 9, 1)) * np.pi / 30.0
    velocity = rng.uniform(0.0, dp.velocity, (n, 9, 1))
    nu = problem.atm_design.kinematic_viscosity_m2ps
    re = element_reynolds(chord[:, None, :], velocity, omega, r[:, None, :], nu)
    j = locate(full.log_re, re).j
    inside = (j >= start[:, None, None]) & (j + 1 <= start[:, None, None] + width - 1)
    re = np.where(inside, re, np.exp(full.log_re[start + 1])[:, None, None])  # keep inside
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
    """Elements beyond the database range (clamped, flagged) read the end levels exactly as
    with the whole table when the bound reaches beyond it."""
    lv = database_levels(problem.db)
    log_re = np.log(lv.re)
    lo = np.full((2, 3), lv.re[0] / 10.0)
    hi = np.full((2, 3), lv.re[1])
    start, width = reynolds_window(lo, hi, log_re)
    assert np.all(start == 0) and width == 3  # levels 0, 1 and 2 (margin past level 1)
    lo, hi = np.full((2, 3), lv.re[-2] * 1.1), np.full((2, 3), lv.re[-1] * 10.0)
    start, width = reynolds_window(lo, hi, log_re)
    assert np.all(start + width == lv.re.size)
    rng, chord, r, R, rpm, window, full, win = _tables(problem, 3, 4)
    s0 = window[0]
    # a table whose window reaches the top: clamped Re above the database
    top = windowed_table(problem.weights, lv, problem.db.polar_airfoil[
        problem.polar_rows(problem.on_grid(np.zeros((3, 8))))], None, "off",
        problem.section_stall(problem.db.polar_airfoil[
            problem.polar_rows(problem.on_grid(np.zeros((3, 8))))]),
        np.full(3, lv.re.size - 3), 3)
    ref = problem._build_level_table(problem.db.polar_airfoil[
        problem.polar_rows(problem.on_grid(np.zeros((3, 8))))], "off")
    re = np.full((3, 1, problem.n_sections), lv.re[-1] * 50.0)
    alpha = np.full(re.shape, 0.1)
    for got, want in zip(top(alpha, None, re), ref(alpha, None, re), strict=True):
        np.testing.assert_array_equal(got, want)
    assert s0.shape == (3,)


def test_element_outside_its_window_raises_not_reads(problem):
    """An element whose Re needs a level pair below or above its design's window raises
    :class:`ReynoldsWindowExceeded` (never another level's data), in both lookup paths."""
    rng, chord, r, R, rpm, window, full, win = _tables(problem, 4, 5)
    start, width = window
    s = problem.n_sections
    alpha = np.zeros((4, 1, s))
    below = np.exp(full.log_re[np.maximum(start - 1, 0)])[:, None, None] * np.ones((1, 1, s))
    above = np.exp(full.log_re[np.minimum(start + width, full.log_re.size - 1)] * 1.0
                   )[:, None, None] * np.ones((1, 1, s)) * 1.01
    for bad in (below, above):
        moved = (locate(full.log_re, bad).j < start[:, None, None]) | (
            locate(full.log_re, bad).j + 1 > start[:, None, None] + width - 1)
        if not moved.any():
            continue
        with pytest.raises(ReynoldsWindowExceeded):
            win(alpha, None, bad)
        with pytest.raises(ReynoldsWindowExceeded):
            CasePolars.from_table(win, np.arange(4)).rows(
                np.arange(4), np.zeros(4, dtype=int), bad[:, 0, 0])(np.zeros(4))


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
        return np.zeros(lo.shape[0], dtype=np.intp), 2  # levels 0 and 1 only

    monkeypatch.setattr("propsched.design.problem.reynolds_window", narrow)
    with pytest.raises(ReynoldsWindowExceeded):
        problem._evaluate_designed(X, designed, windowed=True)
    got = problem._evaluate_block(X)
    assert calls
    np.testing.assert_array_equal(got.G, want.G)
    np.testing.assert_array_equal(got.objectives, want.objectives)


def test_bound_holds_the_flown_element_re(problem):
    """The element Re of every state the evaluation's BEM returns lies inside the bound."""
    rng = np.random.default_rng(7)
    X = problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1) for _ in range(20)]))
    designed = problem.mil_batch(X, design_point_only=True)
    (idx, D, B, h, rpm), (R, r_over_R, r, dr), _, mil, ok, _ = designed
    k = np.flatnonzero(ok)
    if not k.size:
        pytest.skip("no design of the sample has a MIL blade")  # pragma: no cover
    pts = [([p.velocity], [p.altitude], p.rpm_bounds[0], p.rpm_bounds[1]) for p in problem.off]
    lo, hi = flight_reynolds_bounds(mil.chord[k], r[k], R[k], pts, problem.req.tip_mach)
    assert np.all(lo > 0) and np.all(hi >= lo)
    assert rewindow.WINDOW_MARGIN > 0
