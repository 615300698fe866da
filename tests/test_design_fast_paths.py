"""The design loop's cheaper paths give the values of the straightforward computations they
replace (issue 26 item 2): the packed table rows, the per-level gathers and the stall data
computed once per airfoil combination.

Each cut keeps the same floating-point operations in the same order, so the comparisons are
exact (``assert_array_equal``) except where stated; a whole study is checked against the
previous version by hand (docs/benchmarks/design.md: pareto.csv and evaluations.csv equal).
"""

import numpy as np
import pytest

from propsched.design.problem import DesignProblem, database_levels
from propsched.geometry import mix_levels
from propsched.polars import _pack_rows, level_values
from propsched.reynolds import linear_weights, locate, pchip_slopes


def _stacked_rows(cl, cd, log_re):
    """The former packing: each column made contiguous, then stacked."""
    cols = [cl, cd]
    if log_re is not None:
        cols += [pchip_slopes(log_re, cl, -2), pchip_slopes(log_re, cd, -2)]
    out = []
    for c in cols:
        step = np.concatenate([np.diff(c, axis=-1), np.zeros((*c.shape[:-1], 1))], axis=-1)
        if log_re is not None:
            c, step = (np.swapaxes(a, -1, -2) for a in (c, step))
        out += [np.ascontiguousarray(c).reshape(-1), np.ascontiguousarray(step).reshape(-1)]
    return np.stack(out, axis=1)


@pytest.mark.parametrize("shape, levels", [((3, 5, 4, 241), 4), ((2, 6, 241), None),
                                           ((7, 241), None), ((2, 3, 1, 241), 1)])
def test_packed_rows_are_the_stacked_columns(shape, levels):
    rng = np.random.default_rng(7)
    cl, cd = rng.normal(size=shape), rng.uniform(0.005, 0.2, shape)
    log_re = None if levels is None else np.log(np.geomspace(2e4, 5e6, levels))
    np.testing.assert_array_equal(_pack_rows(cl, cd, log_re), _stacked_rows(cl, cd, log_re))


def test_level_values_is_the_per_array_interpolation():
    rng = np.random.default_rng(8)
    log_re = np.log(np.geomspace(1e4, 1e7, 6))
    levels = rng.normal(size=(4, 3, 1, 5, 6))
    re = np.exp(rng.uniform(np.log(5e3), np.log(2e7), (3, 2, 5)))  # across and beyond
    pos = locate(log_re, re)
    w0, w1 = linear_weights(pos)
    j = pos.j[..., None]
    for got, lv in zip(level_values(log_re, levels, re), levels, strict=True):
        lv = np.broadcast_to(lv, (3, 2, 5, 6))
        want = (w0 * np.take_along_axis(lv, j, -1)[..., 0]
                + w1 * np.take_along_axis(lv, j + 1, -1)[..., 0])
        np.testing.assert_array_equal(got, want)


@pytest.fixture(scope="module")
def problem():
    return DesignProblem()


def test_cached_section_stall_is_the_tables_own(problem):
    """The stall data the problem keeps per airfoil combination equal the stall data a table
    of the same sections computes itself (to 1e-15: the two blends may sum the four stations
    in another order), on a first call and from the cache; a table given them evaluates as
    one that computed them."""
    rng = np.random.default_rng(9)
    X = problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1) for _ in range(5)]))
    af = problem.db.polar_airfoil[problem.polar_rows(X)]
    af = np.concatenate([af, af[:2]])  # repeated combinations in one batch
    lv = database_levels(problem.db)
    rows = lv.rows[af]
    mach = problem._station_mach(af, "karman-tsien")
    args = (problem.weights, lv.cl[rows], lv.cd[rows],
            np.full((af.shape[0], 4), -np.pi / 3), np.full((af.shape[0], 4), np.pi / 3),
            np.swapaxes(lv.trusted_min[rows], -1, -2), np.swapaxes(lv.trusted_max[rows], -1, -2),
            mach, lv.re, "karman-tsien")
    own = mix_levels(*args)
    problem._stall_cache.clear()
    first = problem.section_stall(af)
    again = problem.section_stall(af)
    np.testing.assert_array_equal(again, first)
    np.testing.assert_allclose(first, own.stall, rtol=1e-15, atol=1e-15)
    given = mix_levels(*args, stall=first)
    re = np.exp(rng.uniform(np.log(1e4), np.log(1e7), (af.shape[0], 3, problem.n_sections)))
    alpha = rng.uniform(-0.3, 0.4, re.shape)
    m = rng.uniform(0.1, 0.8, re.shape)
    for g, w in zip(given(alpha, m, re), own(alpha, m, re), strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-14, atol=1e-15)


def test_evaluation_after_the_repair_equals_a_fresh_one(problem):
    """The evaluation takes the MIL results the Reynolds repair kept (mil_batch keep=True):
    its objectives and constraints equal those of a problem that designs again (exact: a
    design's MIL result depends on that design alone)."""
    rng = np.random.default_rng(10)
    X = problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1) for _ in range(6)]))
    X = problem.snap_reynolds(X)
    problem.mil_batch(X, design_point_only=True, keep=True)
    taken = problem.mil_batch(X, design_point_only=True)
    assert taken[2] is None  # the kept results: no design-point table rebuilt
    fresh = problem._mil_batch(X, True)
    for name in ("chord", "twist", "power", "re", "tc_ratio", "converged"):
        np.testing.assert_array_equal(getattr(taken[3], name), getattr(fresh[3], name))
    problem.mil_batch(X, design_point_only=True, keep=True)
    kept = problem.evaluate_batch(X)
    again = problem.evaluate_batch(X)  # nothing kept now: designed afresh
    np.testing.assert_array_equal(kept.F, again.F)
    np.testing.assert_array_equal(kept.G, again.G)


def test_section_stall_of_an_empty_batch_has_the_batch_axis_empty(problem):
    """A block where no design reaches the stall data (every member infeasible earlier) gets
    an empty (4, 0, S, L) array, the shape a non-empty batch has with N = 0 (the CLI's small
    study crashed on ``np.stack`` of nothing)."""
    rng = np.random.default_rng(3)
    X = problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1)]))
    af = problem.db.polar_airfoil[problem.polar_rows(X)]
    one = problem.section_stall(af)
    empty = problem.section_stall(af[:0])
    assert empty.shape == (one.shape[0], 0, *one.shape[2:])
