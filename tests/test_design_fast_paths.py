"""The design loop's cheaper paths give the values of the straightforward computations they
replace (issue 26 item 2): the packed table rows, the per-level gathers and the stall data
computed once per airfoil combination.

Each cut keeps the same floating-point operations in the same order, so the comparisons are
exact (``assert_array_equal``) except where stated; a whole study is checked against the
previous version by hand (docs/benchmarks/design.md: pareto.csv and evaluations.csv equal).
"""

import numpy as np
import pytest

from propsched.design.problem import MIL_ROW_FIELDS, DesignProblem, database_levels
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


def test_a_full_stall_cache_starts_again_from_the_batch(problem, monkeypatch):
    """A batch that would overfill the stall cache, holding combinations already cached beside
    new ones, gets every combination's stall data (a default study, pop 100, crashed with a
    KeyError at generation 44 when the cache was emptied under the batch's cached keys), equal
    to those of an empty cache."""
    import propsched.design.problem as problem_module

    rng = np.random.default_rng(11)
    X = problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1) for _ in range(6)]))
    af = problem.db.polar_airfoil[problem.polar_rows(X)]
    assert len({row.tobytes() for row in af}) == 6
    monkeypatch.setattr(problem_module, "STALL_CACHE", 4)
    problem._stall_cache.clear()
    problem.section_stall(af[:3])
    mixed = af[2:5]  # one cached combination, two new: 3 + 2 > 4 empties the cache
    got = problem.section_stall(mixed)
    assert len(problem._stall_cache) == 3
    problem._stall_cache.clear()
    np.testing.assert_array_equal(got, problem.section_stall(mixed))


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


def _snap_every_design_each_pass(problem, X, n_iter=3):
    """The former Reynolds repair: every pass designs every design of the batch again."""
    X = np.array(X, dtype=np.int64)
    for _ in range(n_iter):
        *_, mil_ok, st_re = problem._mil_batch(X, True)
        idx = problem.polar_rows(X)
        with np.errstate(invalid="ignore", divide="ignore"):
            want = np.argmin(np.abs(np.log(st_re[..., None] / problem.re_sorted)), axis=-1)
        new = problem.row_of[problem.db.polar_airfoil[idx], want]
        new = np.where(mil_ok[:, None] & (new >= 0), new, idx)
        if np.array_equal(new, idx):
            break
        X[:, :4] = problem.variables_from_rows(new)
    return X


def _random_designs(problem, n, seed):
    rng = np.random.default_rng(seed)
    return problem.on_grid(np.array([rng.integers(problem.xl, problem.xu + 1)
                                     for _ in range(n)]))


def test_repair_passes_that_redesign_only_the_changed_designs_give_the_full_repair():
    """A repair pass after the first designs only the designs the last pass changed (a
    design's MIL result depends on that design alone): the repaired batch is the one of
    passes that design every design again; the evaluation then designs the block again
    (the last pass changed some designs, which have no kept result): its objectives and
    constraints equal a fresh problem's."""
    problem, fresh = DesignProblem(), DesignProblem()
    X = _random_designs(problem, 40, 11)
    repaired = problem.snap_reynolds(X)
    np.testing.assert_array_equal(repaired, _snap_every_design_each_pass(fresh, X))
    assert not np.array_equal(repaired, X)  # the repair changed some designs
    kept = problem.kept_mil(repaired)
    assert 0 < len(kept) < len(repaired)  # some designs changed in the last pass
    ev, want = problem.evaluate_batch(repaired), fresh.evaluate_batch(repaired)
    np.testing.assert_array_equal(ev.F, want.F)
    np.testing.assert_array_equal(ev.G, want.G)
    assert problem.kept_mil(repaired).keys() == kept.keys()  # not taken: designed again


def test_a_block_with_some_designs_kept_designs_the_others_as_the_whole_block_does():
    """Where the repair kept the MIL results of only some designs of a block (its last pass
    changed the others), the evaluation takes the kept results whose MIL inputs equal the
    block's and designs only the other designs, with the block's inputs: the MIL results
    of designing the whole block. A kept result from other inputs (here a changed design
    angle: e.g. a product over another batch rounded otherwise) is designed again."""
    problem, fresh = DesignProblem(), DesignProblem()
    repaired = problem.snap_reynolds(_random_designs(problem, 40, 11))
    kept = problem.kept_mil(repaired)
    assert 0 < len(kept) < len(repaired)
    other = kept[next(iter(kept))][0]
    other["alpha"] = other["alpha"] + 1e-3
    sizes = []
    design = problem._mil_batch
    problem._mil_batch = lambda X, *args: sizes.append(len(X)) or design(X, *args)
    got = problem.mil_batch(repaired, design_point_only=True)
    want = fresh._mil_batch(repaired, True)
    assert len(sizes) == 1 and len(repaired) - len(kept) + 1 <= sizes[0] < len(repaired)
    for name in MIL_ROW_FIELDS:
        np.testing.assert_array_equal(getattr(got[3], name), getattr(want[3], name))
    np.testing.assert_array_equal(got[4], want[4])
    np.testing.assert_array_equal(got[5], want[5])


def test_kept_mil_results_sent_to_another_problem_evaluate_as_there():
    """The population-parallel run sends the kept MIL results of the worker that repaired a
    block with the block to the worker that evaluates it (kept_mil -> keep_mil): that
    evaluation takes them (no MIL design of those designs) and equals a fresh one."""
    here, there, fresh = DesignProblem(), DesignProblem(), DesignProblem()
    X = here.snap_reynolds(_random_designs(here, 12, 12))
    rows = here.kept_mil(X)
    there.keep_mil(rows)
    assert len(rows) == len(X)  # this batch's last repair pass changed no design
    assert there.mil_batch(X, design_point_only=True)[2] is None  # nothing designed again
    there.keep_mil(rows)
    ev, want = there.evaluate_batch(X), fresh.evaluate_batch(X)
    np.testing.assert_array_equal(ev.F, want.F)
    np.testing.assert_array_equal(ev.G, want.G)


def test_design_point_polars_keep_the_mach_state_only_for_the_same_mach(problem):
    """DesignPointPolars computes the elements' Mach state once for the MIL loop's fixed
    Mach numbers: a call with other Mach numbers (also the same array changed in place)
    evaluates as a fresh object, and so do the polars of a subset of designs (take)."""
    X = _random_designs(problem, 5, 13)
    idx = problem.polar_rows(X)
    alpha = (problem.alpha_design[idx] @ problem.weights.T)[:, None, :]
    rng = np.random.default_rng(14)
    re = np.exp(rng.uniform(np.log(1e4), np.log(1e7), alpha.shape))
    mach = rng.uniform(0.1, 0.85, alpha.shape)
    point = problem.design_point_table(idx, alpha[:, 0], "karman-tsien")
    point(alpha, mach, re)
    mach[:] = rng.uniform(0.1, 0.85, alpha.shape)  # in place: must not reuse the state
    for m in (mach, 0.5 * mach):
        got = point(alpha, m, re)
        want = problem.design_point_table(idx, alpha[:, 0], "karman-tsien")(alpha, m, re)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)
    k = np.array([4, 1])
    got = point.take(k)(alpha[k], mach[k], re[k])
    want = problem.design_point_table(idx[k], alpha[k, 0], "karman-tsien")(alpha[k], mach[k],
                                                                            re[k])
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
