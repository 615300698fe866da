"""The shared 1-D numerics (propsched.bem.numerics) against closed-form roots and scipy's
bounded Brent, and the one beta75 definition against numpy's interpolation."""

import math

import numpy as np
import pytest
from schedule_cases import schedule_propeller, schedule_rotor
from scipy.optimize import minimize_scalar

from propsched.bem import OK, LossModel, Operating, analyze
from propsched.bem.inflow import rotor_loads, solve_inflow
from propsched.bem.numerics import (
    Brent,
    bracketed_minimum,
    first_bracket,
    illinois,
    secant_root,
)
from propsched.geometry import twist75


class Counted:
    """``f(x, idx)`` recording how many problem evaluations it served."""

    def __init__(self, f):
        self.f, self.calls, self.evaluations = f, 0, 0

    def __call__(self, x, idx):
        self.calls += 1
        self.evaluations += np.size(x)
        return self.f(x, idx)


def test_first_bracket_is_the_first_sign_change_of_a_full_scan():
    """Sequential evaluation with early stop gives exactly the full scan's first interval,
    with fewer evaluations (problems whose root lies early stop early)."""
    rng = np.random.default_rng(0)
    n, n_scan = 500, 9
    k, c = rng.uniform(1, 6, n), rng.uniform(0, 2 * math.pi, n)
    lo, hi = np.zeros(n), np.full(n, 3.0)

    def f(x, idx):
        return np.sin(k[idx] * x + c[idx])

    counted = Counted(f)
    a, b, fa, fb, found = first_bracket(counted, lo, hi, n_scan)
    x = lo + np.linspace(0, 1, n_scan)[:, None] * (hi - lo)
    fx = np.sin(k * x + c)
    change = np.sign(fx[:-1]) * np.sign(fx[1:]) <= 0
    j = np.argmax(change, axis=0)
    cols = np.arange(n)
    assert np.array_equal(found, change.any(axis=0))
    assert np.array_equal(a[found], x[j, cols][found])
    assert np.array_equal(b[found], x[j + 1, cols][found])
    assert np.array_equal(fa[found], fx[j, cols][found])
    assert np.array_equal(fb[found], fx[j + 1, cols][found])
    assert counted.evaluations < 0.7 * n * n_scan


def test_masked_illinois_matches_each_problem_solved_alone():
    """Every problem follows its own iteration (bit-identical to solving it alone) and is
    evaluated only until it converges: the batch costs the sum of the single-problem
    iteration counts, not n times the slowest one. Roots of x^3 = c are exact (cbrt)."""
    rng = np.random.default_rng(1)
    c = np.concatenate([rng.uniform(0.01, 8.0, 60), [1.0, 8.0]])  # two roots on a bracket end
    n = c.size

    def f(x, idx):
        return x**3 - c[idx]

    a, b = np.zeros(n), np.full(n, 2.0)
    batch = Counted(f)
    x, conv = illinois(batch, a, b, f(a, np.arange(n)), f(b, np.arange(n)), xtol=1e-12)
    assert conv.all()
    np.testing.assert_allclose(x, np.cbrt(c), rtol=0, atol=1e-11)
    single_evals = []
    for i in range(n):
        one = Counted(lambda x_, idx_, i=i: x_**3 - c[i])
        xi, _ = illinois(one, a[i:i + 1], b[i:i + 1], f(a[i:i + 1], [i]), f(b[i:i + 1], [i]),
                         xtol=1e-12)
        assert xi[0] == x[i]
        single_evals.append(one.evaluations)
    assert batch.evaluations == sum(single_evals)
    assert batch.evaluations < 0.8 * batch.calls * n  # the slowest problem sets the calls


def test_illinois_step_mode_stops_on_agreeing_estimates():
    """``until="step"``: stops when two estimates agree to xtol, near the root."""
    c = np.linspace(0.5, 7.5, 20)

    def f(x, idx):
        return x**3 - c[idx]

    a, b = np.cbrt(c) - 0.05, np.cbrt(c) + 0.07
    idx = np.arange(c.size)
    x, done, _ = illinois(f, a, b, f(a, idx), f(b, idx), xtol=1e-9, until="step")
    assert done.all()
    np.testing.assert_allclose(x, np.cbrt(c), atol=1e-8)


def test_brent_matches_scipy_bounded_minimum_and_carries_payloads():
    """Minima of (x - m)^2 + 0.3 sin(3 x) on brackets around them agree with scipy's bounded
    Brent to the tolerance (1e-6); the payload (here x^2) stays attached to its point."""
    m = np.linspace(-1.0, 1.5, 12)

    def g(x, i):
        return (x - m[i]) ** 2 + 0.3 * np.sin(3 * x)

    ref = np.array([minimize_scalar(lambda x, i=i: g(x, i), bounds=(m[i] - 1, m[i] + 1),
                                    method="bounded", options={"xatol": 1e-10}).x
                    for i in range(m.size)])
    lo, hi, x0 = m - 1, m + 1, m.copy()
    idx = np.arange(m.size)
    brent = Brent(lo, hi, x0, g(x0, idx), lo, g(lo, idx), hi, g(hi, idx), xtol=1e-7,
                  payload={"sq": (x0**2, lo**2, hi**2)})
    brent.run(lambda act, u: (g(u, act), {"sq": u**2}), maxiter=100)
    assert brent.propose()[0].size == 0  # all converged
    np.testing.assert_allclose(brent.x, ref, atol=1e-6)
    np.testing.assert_array_equal(brent.payload["sq"][0], brent.x**2)
    np.testing.assert_array_equal(brent.fx, g(brent.x, idx))


def _exp_roots():
    """Increasing f(x) = exp(k x) - c on [0, 2], root log(c)/k; the last four have no root
    inside the bounds (c below f(0) or above f(2)) and must come back flagged."""
    k = np.concatenate([np.linspace(0.5, 3.0, 16), [1.0, 2.0, 1.0, 2.0]])
    root = np.concatenate([np.linspace(0.05, 1.95, 16), [-0.5, -0.2, 2.5, 3.0]])
    return k, np.exp(k * root), root


def test_secant_root_meets_analytical_roots_and_flags_rootless_cases():
    """From a guess (two points, no bracket) inside the bounds [0, 2]: every root inside is
    found with |f| <= ftol (so |x - root| <= ftol / f'(root) = 1e-12 / (k c)), and every
    case whose root lies outside the bounds comes back failed, never converged."""
    k, c, root = _exp_roots()
    n = k.size
    lo, hi = np.zeros(n), np.full(n, 2.0)

    def f(idx, x, _ends):
        return np.exp(k[idx] * x) - c[idx], np.ones(idx.size, dtype=bool), {}

    a, b = np.full(n, 1.0), np.full(n, 1.1)
    fa, fb = f(np.arange(n), a, None)[0], f(np.arange(n), b, None)[0]
    out = secant_root(f, a, fa, b, fb, lo, hi, ftol=1e-12, maxiter=60, max_step=0.5,
                      min_push=0.05)
    inside = np.arange(16)
    assert out.converged[inside].all() and not out.failed[inside].any()
    np.testing.assert_allclose(out.x[inside], root[inside], rtol=0, atol=1e-11)
    assert out.failed[16:].all() and not out.converged[16:].any()
    # the pitch of a rootless case is where the search stopped: on the bound nearest its root
    np.testing.assert_array_equal(out.x[16:], [0.0, 0.0, 2.0, 2.0])


def test_secant_root_on_a_given_bracket_stops_at_xtol_and_flags_maxiter():
    """Given a sign-changing bracket (a scan's), Illinois keeps it: a step function (no
    |f| <= ftol anywhere) converges by bracket width, to within xtol of the jump; with too
    few iterations the cases are neither converged nor failed (the caller must look)."""
    jump = np.linspace(0.1, 0.9, 9)

    def f(idx, x, _ends):
        return np.where(x >= jump[idx], 1.0, -1.0) + 0.01 * x, np.ones(idx.size, bool), {}

    n = jump.size
    a, b = np.zeros(n), np.ones(n)
    fa, fb = f(np.arange(n), a, None)[0], f(np.arange(n), b, None)[0]
    out = secant_root(f, a, fa, b, fb, a, b, ftol=1e-12, maxiter=200, max_step=np.inf,
                      min_push=0.0, xtol=1e-9)
    assert out.converged.all()
    np.testing.assert_allclose(out.x, jump, atol=1e-9)
    short = secant_root(f, a, fa, b, fb, a, b, ftol=1e-12, maxiter=3, max_step=np.inf,
                        min_push=0.0, xtol=1e-9)
    assert not short.converged.any() and not short.failed.any()


def test_bracketed_minimum_finds_interior_and_limit_minima():
    """g(x) = (x - m)^2 + 0.1 (x - m)^4 on [0, 1]: interior minima to the tolerance (1e-7:
    Brent's stop is at most ~3 tol from the minimiser); minima beyond the upper end are the
    end itself, found by the edge probe (``at_limit``); a budget of 2 iterations leaves the
    interior ones flagged unconverged; payloads (here 3 x) stay with x."""
    m = np.array([0.13, 0.37, 0.52, 0.71, 0.94, 1.3, 2.0])

    def g(x, i):
        return (x - m[i]) ** 2 + 0.1 * (x - m[i]) ** 4

    n = m.size
    idx = np.arange(n)
    grid = np.linspace(0.0, 1.0, 5)
    vals = np.stack([g(np.full(n, t), idx) for t in grid])
    j = np.argmin(vals, axis=0)
    x = grid[j]
    a, b = grid[np.maximum(j - 1, 0)], grid[np.minimum(j + 1, 4)]
    a, b = np.where(j == 0, x, a), np.where(j == 4, x, b)

    def f(act, u, near):
        assert near[0].shape == act.shape  # the best point of each evaluated problem
        return g(u, act), {"y": 3 * u}

    out = bracketed_minimum(f, a, x, b, g(a, idx), g(x, idx), g(b, idx), xtol=1e-7,
                            maxiter=100, edge_probe=1e-3,
                            payload={"y": (3 * a, 3 * x, 3 * b)})
    assert out.converged.all()
    np.testing.assert_allclose(out.x[:5], m[:5], atol=3e-7)
    np.testing.assert_array_equal(out.at_limit, m > 1.0)
    np.testing.assert_array_equal(out.x[5:], [1.0, 1.0])
    np.testing.assert_array_equal(out.payload["y"], 3 * out.x)
    short = bracketed_minimum(f, a, x, b, g(a, idx), g(x, idx), g(b, idx), xtol=1e-7,
                              maxiter=2, edge_probe=1e-3,
                              payload={"y": (3 * a, 3 * x, 3 * b)})
    assert not short.converged[:5].any() and short.converged[5:].all()


def test_twist75_is_numpy_interpolation_row_by_row():
    """geometry.twist75 = np.interp(0.75, r/R, twist) per row, clamped beyond the table."""
    rng = np.random.default_rng(2)
    r = np.sort(rng.uniform(0.15, 1.0, (6, 31)), axis=1)
    r[4] = np.linspace(0.8, 1.0, 31)  # table starts beyond 0.75: first value
    r[5] = np.linspace(0.2, 0.7, 31)  # table ends before 0.75: last value
    tw = rng.uniform(0.1, 1.0, (6, 31))
    ref = [np.interp(0.75, r[i], tw[i]) for i in range(6)]
    np.testing.assert_allclose(twist75(r, tw), ref, rtol=0, atol=1e-15)
    prop = schedule_propeller()
    assert prop.twist75_rad == pytest.approx(np.interp(0.75, prop.r_over_R, prop.twist_rad),
                                             abs=1e-15)
    assert schedule_rotor().twist75[0, 0] == pytest.approx(prop.twist75_rad, abs=1e-12)


def test_rotor_loads_status_is_analyze_status():
    """rotor_loads (the trim's evaluation) reports ok exactly where analyze's status is OK,
    with the same thrust, over points from windmilling to high load."""
    rotor = schedule_rotor()
    rpm = np.linspace(800.0, 2600.0, 12)
    op = Operating.flight(np.full(12, 90.0), rpm, 2000.0)
    pitch = np.linspace(-0.6, 0.2, 12)[None, :]
    res = analyze(rotor, op, pitch)
    phi, _, region = solve_inflow(rotor, op, pitch)
    thrust, _, ok = rotor_loads(rotor, op, pitch, phi, region, LossModel())
    np.testing.assert_array_equal(thrust, res.thrust)
    np.testing.assert_array_equal(ok, res.status == OK)
    assert ok.any() and not ok.all()
