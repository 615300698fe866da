"""The step -> level assignment of the optimal 3-speed baseline (issue 21, items 2 and 3):
the search is the exact optimum over assignments (brute force), a takeoff the climb level
cannot fly gets another level, the reasons of an infeasible shared level name the binding
pair, and the ``conventional`` preset of the requirements."""

import itertools
import math

import numpy as np
import pytest

from propsched.bem import Rotor
from propsched.errors import UserError
from propsched.geometry import load_propeller
from propsched.schedule.assignment import assign_levels, best_assignment
from propsched.schedule.baselines import at_tip_speed, build_baselines
from propsched.schedule.limits import Limits
from propsched.schedule.mission import mission_from_arrays
from propsched.schedule.run import solve_mission


def _brute_force(E, pinned, k):
    """min over every unit -> level assignment of sum over levels of the best common
    candidate of the level's units (the definition, no exchange of minima)."""
    n_units = E.shape[0]
    best = math.inf
    for assign in itertools.product(range(k), repeat=n_units):
        a = np.array(assign)
        if np.any((pinned >= 0) & (a != pinned)):
            continue
        total = sum(float(np.min(E[a == lev].sum(axis=0))) for lev in range(k)
                    if np.any(a == lev))
        best = min(best, total)
    return best


@pytest.mark.parametrize("seed", range(6))
def test_search_is_the_brute_force_optimum(seed):
    rng = np.random.default_rng(seed)
    n_units, n_cand, k = 6, 7, 3
    E = rng.uniform(1.0, 10.0, (n_units, n_cand))
    E[rng.uniform(size=E.shape) < 0.35] = np.inf  # infeasible points
    pinned = np.full(n_units, -1)
    if seed % 2:
        pinned[[0, 3]] = [2, 0]  # the user's rpm_level on two units
    got = best_assignment(E, pinned, k)
    want = _brute_force(E, pinned, k)
    assert got.energy == pytest.approx(want, rel=1e-12) if math.isfinite(want) \
        else not math.isfinite(got.energy)
    if math.isfinite(want):  # the returned assignment achieves it
        a, r = got.unit_level, got.level_rpm_index
        assert np.all(a[pinned >= 0] == pinned[pinned >= 0])
        assert float(np.sum(E[np.arange(n_units), r[a]])) == pytest.approx(want, rel=1e-12)


@pytest.fixture(scope="module")
def paper():
    prop = load_propeller(None)
    return prop, Rotor.from_propellers([prop])


def _mission(rpm_level=None):
    """A takeoff needing ~2290 rpm and a climb step whose tip-Mach limit caps it at 2208 rpm
    (the issue's case: takeoff shares the climb level by the phase mapping)."""
    return mission_from_arrays([0.0, 6000.0, 6000.0, 1000.0], [47.3, 130.0, 120.0, 80.0],
                               [14500.0, 3000.0, 2500.0, 1000.0],
                               phase=["takeoff", "climb", "cruise", "descent"],
                               rpm_level=rpm_level)


def test_takeoff_the_climb_level_cannot_fly_gets_another_level(paper):
    prop, rotor = paper
    m = _mission()
    a = assign_levels(m, rotor, Limits(), prop.twist75_rad)
    assert not math.isfinite(a.default_energy_J)  # takeoff and climb cannot share a level
    assert a.feasible and a.level_of_step[0] != a.level_of_step[1]
    res = solve_mission(m, prop, mode="three", progress=False, diagnostics=False)
    three = res.modes["three"]
    assert "three" not in res.infeasible_baselines
    np.testing.assert_allclose(three.table.thrust, m.thrust_N, rtol=1e-6)
    levels = res.rpm_level("three")
    assert levels[0] != levels[1] and len(set(levels)) <= 3
    # the NLP does at least as well as the search's grid point it starts from
    assert three.energy() <= a.energy_J * (1 + 1e-6)
    assert res.summary()["modes"]["three"]["assignment"]["moved_from_phase_mapping"]


def test_shared_level_reasons_name_the_binding_pair(paper):
    prop, rotor = paper
    m = _mission(rpm_level=["climb", "climb", "cruise", "descent"])  # the user's choice
    a = assign_levels(m, rotor, Limits(), prop.twist75_rad)
    assert not a.feasible and not a.searched
    assert a.level_of_step.tolist() == ["climb", "climb", "cruise", "descent"]
    (reason,) = a.reasons  # only the climb level fails
    assert reason.startswith("level climb: step 1 (takeoff) needs >= ")
    assert "step 2 (climb) is capped at 2208 rpm (tip Mach 0.8 at 130.0 m/s, 6000 m" in reason
    info = a.infeasible_report(m)
    assert info["steps"] == [1, 2] and info["variables"] == ["climb"]
    with pytest.raises(UserError, match="step 2 \\(climb\\) is capped at 2208 rpm"):
        solve_mission(m, prop, mode="three", progress=False, diagnostics=False)


def test_conventional_preset_at_equal_tip_speed():
    m = mission_from_arrays([0.0, 3000.0, 5000.0, 2000.0, 300.0], 100.0, 5000.0,
                            phase=["takeoff", "climb", "cruise", "descent", "approach"])
    (b,) = build_baselines(["conventional=aircraft/atr72_class.toml"], m)
    assert b.name == "conventional" and b.kind == "levels"
    assert b.levels.rpm["takeoff"] == pytest.approx(1212.0)
    assert b.levels.rpm["cruise"] == pytest.approx(0.82 * 1212.0)
    scaled, note = at_tip_speed(b, 3.5)  # a 3.5 m propeller: same tip speed as 3.93 m
    assert scaled.levels.rpm["takeoff"] == pytest.approx(1212.0 * 3.93 / 3.5)
    assert "3930 mm" in note
    with pytest.raises(UserError, match="no \\[conventional\\] table"):
        build_baselines(["conventional=aircraft/velis_class.toml"], m)


def test_a_phase_run_no_level_flies_is_split_into_steps(paper):
    """One phase run whose steps need disjoint rpm (the issue's random-mission case): no
    assignment of whole runs flies, single steps do."""
    prop, rotor = paper
    m = mission_from_arrays([0.0, 6000.0, 3000.0], [47.3, 130.0, 90.0],
                            [14500.0, 3000.0, 2000.0], phase=["hold"] * 3)
    a = assign_levels(m, rotor, Limits(), prop.twist75_rad)
    assert a.feasible and a.split_runs and a.level_of_step[0] != a.level_of_step[1]
    assert "phase runs split" in a.headline(m)


@pytest.mark.parametrize("block, message", [
    ('levels = "takeoff=100%"\n', "conventional.reference_rpm: missing"),
    ('levels = "takeoff"\nreference_rpm = 2000\n', "conventional.levels"),
    ('levels = "takeoff=100%"\nreference_rpm = -5\n', "conventional.reference_rpm"),
    ('levels = "takeoff=100%"\nreference_rpm = 2000\nrpm = 3\n', "unknown key"),
])
def test_bad_conventional_table_is_one_line_naming_the_key(tmp_path, block, message):
    from propsched.design.requirements import PAPER_REQUIREMENTS_FILE, load_requirements

    p = tmp_path / "req.toml"
    p.write_text(PAPER_REQUIREMENTS_FILE.read_text() + "\n[conventional]\n" + block)
    with pytest.raises(UserError, match=message):
        load_requirements(p)
    p.write_text(PAPER_REQUIREMENTS_FILE.read_text()
                 + '\n[conventional]\nlevels = "climb=90%"\nreference_rpm = 2000\n')
    assert load_requirements(p).conventional.reference_rpm == 2000.0
