"""The 3-speed assignment's feasibility edges (issue 26, item 1): the estimate-and-confirm
search (:func:`propsched.schedule.assignment.edge_search`) finds the point the sequential
bisection of the interval found (EDGE_BISECTIONS rounds: to 1/128 of the candidate
spacing), in fewer trimmed points and fewer trim calls."""

import numpy as np
import pytest

import propsched.schedule.assignment as A
from propsched.bem import Rotor
from propsched.geometry import load_propeller
from propsched.schedule.limits import Limits
from propsched.schedule.mission import load_mission, mission_from_arrays


def _bisection(ok, bad, fly, levels):
    """The definition: ``levels`` sequential bisection rounds, kept on the feasible side."""
    ok, bad = np.array(ok, float), np.array(bad, float)
    for _ in range(levels):
        mid = 0.5 * (ok + bad)
        f = fly(mid)
        ok, bad = np.where(f, mid, ok), np.where(f, bad, mid)
    return ok


@pytest.mark.parametrize("kind", ["margin", "deficit", "known", "none"])
def test_edge_search_is_the_bisection_on_a_single_crossing(kind):
    rng = np.random.default_rng(7)
    n = 40
    ok = rng.uniform(800.0, 2800.0, n)
    bad = ok + rng.choice([-1.0, 1.0], n) * rng.uniform(0.5, 90.0, n)
    edge = ok + rng.uniform(0.0, 1.0, n) * (bad - ok)  # the true crossing
    curv = rng.uniform(-0.8, 0.8, n)  # a margin that is not linear in rpm

    def margin_at(rpm, e):
        x = (rpm - ok[e]) / (bad[e] - ok[e]) - (edge[e] - ok[e]) / (bad[e] - ok[e])
        return -x * (1.0 + curv[e] * x)  # positive on the feasible side, one root

    def probe(rpm, e):
        m = margin_at(rpm, e)
        fly = m > 0
        mar = m if kind == "margin" else np.full(e.size, np.nan)
        dfc = np.where(fly, np.nan, m) if kind == "deficit" else np.full(e.size, np.nan)
        return fly, mar, dfc

    all_e = np.arange(n)
    m_ok = margin_at(ok, all_e) if kind == "margin" else np.full(n, np.nan)
    m_bad = margin_at(bad, all_e) if kind == "margin" else np.full(n, np.nan)
    d_bad = margin_at(bad, all_e) if kind == "deficit" else np.full(n, np.nan)
    known = edge if kind == "known" \
        else np.full(n, np.nan)
    calls = []

    def counted(rpm, e):
        calls.append(e.size)
        return probe(rpm, e)

    index = A.edge_search(ok, bad, 7, counted, m_ok, m_bad, d_bad, known)
    got = A.grid_point(ok, bad, index, 7)
    want = _bisection(ok, bad, lambda r: margin_at(r, all_e) > 0, 7)
    np.testing.assert_array_equal(got, want)  # bit for bit: the same grid point
    assert np.all(np.abs(got - edge) <= np.abs(bad - ok) / 128 * (1 + 1e-12))
    assert np.all(margin_at(got, all_e) > 0)
    if kind == "known":  # the tip-Mach rpm: one round, the pair around it
        assert len(calls) == 1 and sum(calls) <= 2 * n
    else:  # a margin far from linear (curv): fewer rounds, not always fewer points
        assert len(calls) <= 4


def _every(k_step):
    full = load_mission("missions/reference_103.csv")
    k = np.arange(0, full.n_steps, k_step)
    m = mission_from_arrays(full.altitude_m[k], full.velocity_mps[k], full.thrust_N[k],
                            phase=list(np.asarray(full.phase)[k]),
                            duration_s=full.duration_s[k])
    prop = load_propeller(None)
    return m, Rotor.from_propellers([prop]), prop.twist75_rad


@pytest.fixture(scope="module")
def reference_subset():
    """Every 8th step of the reference mission (takeoff, climb, cruise, descent: thrust,
    trusted-alpha and tip-Mach edges)."""
    return _every(8)


def _bisected_edges(mission, rotor, limits, twist75, unit, cand, feasible):
    """The feasibility edges by EDGE_BISECTIONS sequential bisection rounds of every edge's
    interval (the search before the estimates)."""
    n_units = unit.max() + 1
    fu = np.array([feasible[unit == u].all(axis=0) for u in range(n_units)])
    uu, jj = np.nonzero(fu[:, :-1] != fu[:, 1:])
    good_low = fu[uu, jj]
    a, b = cand[jj], cand[jj + 1]
    members = [np.flatnonzero(unit == u) for u in range(n_units)]
    steps = np.concatenate([members[u] for u in uu])
    owner = np.repeat(np.arange(uu.size), [members[u].size for u in uu])

    def fly(mid):
        cause = A._evaluate(rotor, mission, limits, twist75, steps, mid[owner])[1]
        bad = np.zeros(uu.size, dtype=bool)
        np.logical_or.at(bad, owner, cause != A.FEASIBLE)
        return ~bad

    return _bisection(np.where(good_low, a, b), np.where(good_low, b, a), fly,
                      A.EDGE_BISECTIONS)


def test_estimated_edges_are_the_bisected_ones_in_fewer_trimmed_points(reference_subset,
                                                                     monkeypatch):
    mission, rotor, twist75 = reference_subset
    limits = Limits()
    unit, _, _ = A.units_of(mission)
    n = mission.n_steps
    a = np.asarray(A.isa(mission.altitude_m).speed_of_sound_mps, float)
    tip = A.tip_mach_rpm(A.rotor_radius(rotor), mission.velocity_mps, a, limits.tip_mach_max)
    cand = np.unique(np.round(np.concatenate([
        np.linspace(limits.rpm_min, min(limits.rpm_max, tip.max()), A.GRID_POINTS),
        [tip[unit == u].min() for u in range(unit.max() + 1)]]), 3))
    cand = cand[cand <= limits.rpm_max]
    si, ci = np.divmod(np.arange(n * cand.size), cand.size)
    _, cause, _, _, margin, deficit = (v.reshape(n, cand.size) for v in A._evaluate(
        rotor, mission, limits, twist75, si, cand[ci]))
    feasible = cause == A.FEASIBLE
    calls = []
    trim = A.trim_pitch

    def counting(rotor_, op, thrust, **kw):
        calls.append(np.size(thrust))
        return trim(rotor_, op, thrust, **kw)

    monkeypatch.setattr(A, "trim_pitch", counting)
    want = _bisected_edges(mission, rotor, limits, twist75, unit, cand, feasible)
    old_calls, calls[:] = list(calls), []
    got = A._unit_edges(mission, rotor, limits, twist75, unit, cand, feasible, margin, tip,
                        deficit)
    assert want.size >= 4  # edges of more than one kind
    np.testing.assert_array_equal(got, want)  # the same grid point of each interval
    assert sum(calls) < sum(old_calls) and len(calls) < len(old_calls), (calls, old_calls)


def test_untrimmed_points_are_only_where_the_unit_fails_and_complete_is_the_full_table():
    """The curves trim a step only where its unit's likeliest-to-fail steps all fly: the
    unit energies (the search's input) are the full table's, and :func:`complete` gives the
    full table bit for bit (every 4th step of the reference mission: runs of 5-6 steps)."""
    mission, rotor, twist75 = _every(4)
    limits = Limits()
    unit, _, _ = A.units_of(mission)
    curves = A.power_curves(mission, rotor, limits, twist75, unit)
    n, c = mission.n_steps, curves.rpm.size
    si, ci = np.divmod(np.arange(n * c), c)
    full = [v.reshape(n, c) for v in A._evaluate(rotor, mission, limits, twist75, si,
                                                 curves.rpm[ci])]
    skipped = curves.cause == A.UNTRIMMED
    # fewer trimmed points than the full table (TIP_MACH points are never trimmed)
    assert np.sum(~skipped & (curves.cause != A.TIP_MACH)) < np.sum(full[1] != A.TIP_MACH)
    assert skipped.any()
    fu = np.array([(full[1][unit == u] == A.FEASIBLE).all(axis=0)
                   for u in range(unit.max() + 1)])
    assert not np.any(skipped & fu[unit])  # only where the unit fails
    energy = np.zeros((unit.max() + 1, c))
    np.add.at(energy, unit, curves.power * mission.duration_s[:, None])
    energy_full = np.zeros_like(energy)
    np.add.at(energy_full, unit, full[0] * mission.duration_s[:, None])
    np.testing.assert_array_equal(energy, energy_full)
    done = A.complete(curves, mission, rotor, limits, twist75)
    for got, want in zip((done.power, done.cause, done.worst_section, done.worst_alpha,
                          done.alpha_margin, done.thrust_deficit), full, strict=True):
        np.testing.assert_array_equal(got, want)
