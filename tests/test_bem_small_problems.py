"""The small-problem paths of the numpy BEM (issue #26 item 3: one analysis point in
milliseconds) give exactly the numbers of the general paths they shortcut: the bracket scan
in one residual call, every element evaluated in each call, the loads on the element polars
of the solve, the Mach-only part of the compressibility correction computed once, the
per-level data at the element Re in two gathers. Each is compared with the general path
on the same inputs (the general path is what large batches and the design loop run)."""

import dataclasses

import numpy as np
import pytest
from bem_cases import ccblade_rotor, sea_level_ops

from propsched.analysis import clear_prepared, prepared_rotor
from propsched.bem import LossModel, Operating, analyze, inflow
from propsched.bem.numerics import first_bracket
from propsched.compressibility import (
    SectionMach,
    compressible,
    compressible_at,
    element_mach_state,
)
from propsched.config import RunConfig, use
from propsched.geometry import load_propeller
from propsched.polars import level_trusted, level_values

#: the physics settings whose polar paths differ (Mach and Re corrections on or off)
CONFIGS = [RunConfig(), RunConfig(compressibility="prandtl-glauert"),
           RunConfig(compressibility="off", reynolds="station")]


def _points(n=12, seed=3):
    """Single operating points over hover, climb, cruise and windmilling blade angles."""
    rng = np.random.default_rng(seed)
    return (np.concatenate([[0.0], rng.uniform(0.0, 150.0, n - 1)]),
            rng.uniform(400.0, 2600.0, n), rng.uniform(-5.0, 65.0, n),
            rng.choice([0.0, 3000.0], n))


def _fields(res):
    return {f.name: np.asarray(getattr(res, f.name)) for f in dataclasses.fields(res)}


@pytest.mark.parametrize("cfg", CONFIGS, ids=lambda c: f"{c.compressibility}-{c.reynolds}")
def test_one_point_equals_the_general_path_bit_for_bit(cfg, monkeypatch):
    """``SMALL_PROBLEM = 0`` switches every shortcut of a single point off (sequential scan,
    inputs gathered per call); the results are the same bits."""
    clear_prepared()
    with use(cfg):
        prop = load_propeller(None)
        rotor = prepared_rotor(prop).rotor
        for v, rpm, beta, h in zip(*_points(), strict=True):
            op = Operating.flight([v], [rpm], [h])
            pitch = np.radians([[beta]]) - prop.twist75_rad
            fast = _fields(analyze(rotor, op, pitch, LossModel()))
            with monkeypatch.context() as m:
                m.setattr(inflow, "SMALL_PROBLEM", 0)
                general = _fields(analyze(rotor, op, pitch, LossModel()))
            for name, value in general.items():
                np.testing.assert_array_equal(fast[name], value, err_msg=name)
    clear_prepared()


@pytest.mark.parametrize("cfg", CONFIGS, ids=lambda c: f"{c.compressibility}-{c.reynolds}")
def test_loads_on_the_solve_polars_equal_the_rotor_polar(cfg):
    """analyze's loads (on the element polars, Mach and Re the solve prepared) against the
    rotor polar called as a whole at the same inflow angles (PolarTable.__call__ with the
    element Mach and Reynolds numbers computed afresh), and its Re and Mach arrays against
    their definitions."""
    clear_prepared()
    with use(cfg):
        prop = load_propeller(None)
        rotor = prepared_rotor(prop).rotor
        v, rpm, beta, h = _points(20, seed=5)
        op = Operating.flight(v, rpm, h)
        pitch = np.radians(beta)[None] - prop.twist75_rad
        res = analyze(rotor, op, pitch, LossModel())
        s, thrust, torque = inflow._loads(rotor, op, pitch, res.phi, LossModel())
        for name in ("alpha", "cl", "cd", "a", "ap", "dT_dr", "dQ_dr"):
            np.testing.assert_allclose(getattr(res, name), getattr(s, name), rtol=1e-13,
                                       atol=1e-300, err_msg=name)
        np.testing.assert_allclose(res.thrust, thrust, rtol=1e-13)
        np.testing.assert_allclose(res.torque, torque, rtol=1e-13)
        np.testing.assert_array_equal(res.re, inflow.element_re(rotor, op))
    clear_prepared()


def test_small_problem_with_an_analytic_polar_equals_the_general_path(monkeypatch):
    """A polar that is a plain function (CCBlade's analytic case): the residual called with
    several trial angles per element at once (the one-call scan) gives the same bits."""
    rotor = ccblade_rotor()
    op = sea_level_ops(np.array([5.0, 20.0, 40.0]), np.array([5400.0, 5400.0, 6000.0]))
    fast = _fields(analyze(rotor, op, 0.02, LossModel()))
    monkeypatch.setattr(inflow, "SMALL_PROBLEM", 0)
    general = _fields(analyze(rotor, op, 0.02, LossModel()))
    for name, value in general.items():
        np.testing.assert_array_equal(fast[name], value, err_msg=name)


def test_first_bracket_at_once_is_the_sequential_scan():
    rng = np.random.default_rng(2)
    n, n_scan = 200, 7
    k, c = rng.uniform(0.5, 6, n), rng.uniform(0, 2 * np.pi, n)
    lo, hi = rng.uniform(-1, 0, n), rng.uniform(0.5, 3, n)

    def f(x, idx):
        return np.sin(k[idx] * x + c[idx]) + 0.3  # some problems without a sign change

    seq = first_bracket(f, lo, hi, n_scan)
    once = first_bracket(f, lo, hi, n_scan, at_once=True)
    assert 0 < seq[4].sum() < n
    for a, b in zip(seq, once, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("model", ["karman-tsien", "prandtl-glauert"])
def test_compressible_at_a_prepared_state_and_its_subsets(model):
    """The Mach-only part computed once and taken for a subset of elements gives
    :func:`compressible` of that subset (tables at M_ref = 0 and M_ref > 0)."""
    rng = np.random.default_rng(4)
    n = 50
    mach = rng.uniform(0.1, 0.95, n)
    section = SectionMach(rng.uniform(0.06, 0.2, n), np.full(n, 0.87),
                          np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0.05, 0.3, n)))
    cl, cd = rng.uniform(-1.2, 1.6, n), rng.uniform(0.006, 0.1, n)
    alpha = rng.uniform(-0.3, 0.4, n)
    stall = (alpha, np.full(n, -0.2), np.full(n, 0.25), np.full(n, -1.0), np.full(n, 1.4))
    state = element_mach_state(mach, section, model=model)
    whole = compressible(cl, cd, mach, section, model=model, stall=stall)
    np.testing.assert_array_equal(compressible_at(cl, cd, state, model=model, stall=stall)[0],
                                  whole[0])
    idx = np.flatnonzero(rng.random(n) < 0.4)
    part = compressible_at(cl[idx], cd[idx], state.take(idx), model=model,
                           stall=tuple(x[idx] for x in stall))
    for got, want in zip(part, whole, strict=True):
        np.testing.assert_array_equal(got, want[idx])


def test_level_data_at_the_element_re_is_linear_in_ln_re():
    """level_values and level_trusted against np.interp in ln Re, element by element
    (clamped at the end levels), for a (D, P, S) layout broadcasting (D, 1, S, L) levels."""
    rng = np.random.default_rng(6)
    log_re = np.log([5e4, 1e5, 3e5, 1e6, 3e6])
    d, p, s, L = 2, 4, 3, log_re.size
    lo_lv, hi_lv = rng.uniform(-0.3, 0, (d, 1, s, L)), rng.uniform(0.1, 0.4, (d, 1, s, L))
    re = np.exp(rng.uniform(np.log(2e4), np.log(6e6), (d, p, s)))
    lo, hi = level_trusted(log_re, lo_lv, hi_lv, re)
    k3 = np.stack([lo_lv, hi_lv, 2 * hi_lv])  # (3, D, 1, S, L)
    vals = level_values(log_re, k3, re)
    for i, j, m in np.ndindex(d, p, s):
        x = np.log(re[i, j, m])
        want = [np.interp(x, log_re, a[i, 0, m]) for a in (lo_lv, hi_lv, 2 * hi_lv)]
        assert lo[i, j, m] == pytest.approx(want[0], rel=1e-12, abs=1e-15)
        assert hi[i, j, m] == pytest.approx(want[1], rel=1e-12, abs=1e-15)
        for got, w in zip(vals, want, strict=True):
            assert got[i, j, m] == pytest.approx(w, rel=1e-12, abs=1e-15)


def test_lookup_of_both_re_levels_in_one_gather_against_scipy_pchip():
    """The Reynolds-dependent lookup (both bracketing levels from one gather of paired rows)
    against scipy's PchipInterpolator in ln Re at grid angles (where the alpha interpolation
    is exact), linear in alpha between them; the shared Re position gives the trusted range
    and stall data of a fresh locate, bit for bit."""
    from scipy.interpolate import PchipInterpolator

    from propsched.polars import ALPHA_GRID_RAD, PolarTable

    rng = np.random.default_rng(11)
    s, n_lev, n_a = 3, 5, ALPHA_GRID_RAD.size
    log_re = np.log([5e4, 1e5, 3e5, 1e6, 3e6])
    cl = rng.uniform(-1.0, 1.5, (s, n_lev, n_a))
    cd = rng.uniform(0.01, 0.2, (s, n_lev, n_a))
    tmin, tmax = rng.uniform(-0.3, -0.1, (s, n_lev)), rng.uniform(0.1, 0.3, (s, n_lev))
    table = PolarTable(cl, cd, np.full(s, ALPHA_GRID_RAD[0]), np.full(s, ALPHA_GRID_RAD[-1]),
                       tmin, tmax, log_re=log_re)
    p = 40
    re = np.exp(rng.uniform(log_re[0], log_re[-1], (p, s)))
    node = rng.integers(10, n_a - 10, (p, s))
    got_cl, got_cd = table(ALPHA_GRID_RAD[node], re=re)
    for i, j in np.ndindex(p, s):
        x = np.log(re[i, j])
        want_cl = PchipInterpolator(log_re, cl[j, :, node[i, j]])(x)
        want_cd = PchipInterpolator(log_re, cd[j, :, node[i, j]])(x)
        # 1e-10: scipy evaluates the same cubic in its power basis, the kernel in the
        # Hermite basis (random data: slopes of a few units per ln Re, rounding ~1e-12)
        assert got_cl[i, j] == pytest.approx(want_cl, rel=1e-10, abs=1e-10)
        assert got_cd[i, j] == pytest.approx(max(want_cd, 1e-6), rel=1e-10, abs=1e-10)
    frac = rng.uniform(0.0, 1.0, (p, s))
    mid_cl, mid_cd = table(ALPHA_GRID_RAD[node] + frac * (ALPHA_GRID_RAD[1] - ALPHA_GRID_RAD[0]),
                           re=re)
    next_cl, next_cd = table(ALPHA_GRID_RAD[node + 1], re=re)
    np.testing.assert_allclose(mid_cl, got_cl + frac * (next_cl - got_cl), rtol=1e-10,
                               atol=1e-12)
    np.testing.assert_allclose(mid_cd, got_cd + frac * (next_cd - got_cd), rtol=1e-10,
                               atol=1e-12)
    shape = re.shape
    el = table.element_reynolds(shape, re.reshape(-1))
    pos = el.position_as(shape)
    for shared, fresh in zip(table.trusted_range(re, pos), table.trusted_range(re),
                             strict=True):
        np.testing.assert_array_equal(shared, fresh)
    for shared, fresh in zip(table.stall_data(re, pos), table.stall_data(re), strict=True):
        np.testing.assert_array_equal(shared, fresh)
