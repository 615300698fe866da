"""Heavier verification of the scheduler on the full 103-step reference mission (marked slow:
``pytest -m slow tests/test_schedule_slow.py``, about 2 minutes).

* multi: every 8th step of the NLP schedule against a brute-force search (rpm in 1-rpm steps,
  pitch trimmed by the numpy BEM), within 0.1 % of power; after the exact-BEM rpm polish, no
  step above the brute force (1e-6 relative slack);
* three: each shared level against a brute-force search of the level rpm (10-rpm grid refined
  in 1-rpm steps) minimising the level's summed exact-BEM energy, within 0.1 % (polished: no
  level above it, 1e-6 slack);
* the whole both-mode run with the paper's bands: every step outside every band, smooth vs
  exact power within 0.5 %, thrust met.
"""

import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from propsched.bem import OK, Operating, Rotor, trim_pitch
from propsched.config import PAPER, use
from propsched.geometry import load_propeller
from propsched.schedule.branch import band_index, bands_from_nogo
from propsched.schedule.export import evaluate
from propsched.schedule.limits import Limits
from propsched.schedule.mission import load_mission
from propsched.schedule.polish import polish
from propsched.schedule.problem import ModeProblem
from propsched.schedule.run import solve_mission
from propsched.structure.nogo import load_nogo

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "schedule"
LIMITS = Limits()

pytestmark = pytest.mark.slow


@lru_cache(maxsize=1)
def _setup():
    prop = load_propeller(DATA / "test_propeller.json")
    return prop, Rotor.from_propellers([prop]), load_mission(ROOT / "missions" /
                                                              "reference_103.csv")


def _powers(problem, steps, rpm):
    """Exact-BEM power of each (step, rpm) pair (pitch trimmed); inf where not admissible."""
    m = problem.mission
    op = Operating.flight(m.velocity_mps[steps], rpm, m.altitude_m[steps])
    tr = trim_pitch(problem.rotor, op, m.thrust_N[steps], pitch_bounds=problem.pitch_bounds)
    r = tr.result
    ok = (tr.reachable[0] & (r.status[0] == OK) & r.alpha_trusted[0].all(axis=-1)
          & (rpm <= problem.tip_rpm[steps] + 1e-9))
    return np.where(ok, r.power[0], np.inf)


def test_multi_schedule_equals_brute_force_on_the_reference_mission():
    prop, rotor, m = _setup()
    problem = ModeProblem("multi", m, prop, LIMITS, rotor=rotor)
    sol = problem.solve()
    table = evaluate(problem, sol)
    pol = polish(problem, sol)
    polished = evaluate(problem, sol, rpm=pol.rpm, pitch0=pol.pitch)
    for i in range(0, m.n_steps, 8):
        hi = min(LIMITS.rpm_max, problem.tip_rpm[i])
        rpm = np.arange(LIMITS.rpm_min, math.floor(hi) + 1, 1.0)
        p = _powers(problem, np.full(rpm.size, i), rpm)
        assert table.power[i] == pytest.approx(float(np.min(p)), rel=1e-3), i
        assert polished.power[i] <= float(np.min(p)) * (1 + 1e-6), i


def test_three_speed_levels_equal_brute_force_level_search():
    prop, rotor, m = _setup()
    problem = ModeProblem("three", m, prop, LIMITS, rotor=rotor)
    sol = problem.solve()
    table = evaluate(problem, sol)
    pol = polish(problem, sol)
    polished = evaluate(problem, sol, rpm=pol.rpm, pitch0=pol.pitch)
    dt = m.duration_s
    for k in range(problem.n_var):
        steps = np.flatnonzero(problem.var_of_step == k)

        def level_energy(rpms, steps=steps):
            s = np.repeat(steps, rpms.size)
            r = np.tile(rpms, steps.size)
            p = _powers(problem, s, r).reshape(steps.size, rpms.size)
            return (p * dt[steps, None]).sum(axis=0)

        coarse = np.arange(LIMITS.rpm_min, problem.rpm_ub0[k] + 1e-9, 10.0)
        e = level_energy(coarse)
        c = coarse[int(np.argmin(e))]
        fine = np.arange(max(LIMITS.rpm_min, c - 10.0), min(problem.rpm_ub0[k], c + 10.0) + 1e-9,
                         1.0)
        best = float(np.min(level_energy(fine)))
        ours = float(np.sum(table.power[steps] * dt[steps]))
        assert ours == pytest.approx(best, rel=1e-3), problem.var_names[k]
        assert float(np.sum(polished.power[steps] * dt[steps])) <= best * (1 + 1e-6)


def test_both_modes_with_the_papers_bands_on_the_reference_mission():
    prop, _, m = _setup()
    bands = bands_from_nogo(load_nogo(ROOT / "missions" / "nogo_paper.json"))
    result = solve_mission(m, prop, LIMITS, mode="both", bands=bands, progress=False)
    for oc in result.modes.values():
        t = oc.table
        assert np.all(band_index(t.rpm, bands) < 0)
        assert np.max(np.abs(oc.final.power / t.power_at_nlp_pitch - 1.0)) < 5e-3
        # the polish lowers the exact energy of every rpm variable (step or level)
        var, dt = oc.problem.var_of_step, m.duration_s
        e_pol = np.bincount(var, weights=oc.table.power * dt)
        e_nlp = np.bincount(var, weights=oc.table_nlp.power * dt)
        assert np.all(e_pol <= e_nlp * (1 + 1e-8))
        assert np.max(np.abs(t.thrust / m.thrust_N - 1.0)) < 1e-5
        assert np.all(t.alpha_trusted) and np.all(t.status == OK)
        assert oc.final.energy >= oc.relaxed.energy * (1 - 1e-9)
    comp = result.comparison()
    assert comp["energy_saving_unconstrained_percent"] > 0.0
    assert np.max(comp["per_step_difference_constrained_percent"]) <= 1e-4


# Issue 12's table (saving multi vs baseline, largest per-step saving, percent), measured when
# the issue was filed (Mach-0 polars: --compressibility off) with the same exact BEM by
# hand-built sub-missions; the new options must
# give it within 0.02 percentage points of saving (rounding of the published figures: +-0.005)
# and 0.1 of the per-step figure (published to 1-2 decimals).
ISSUE12_ROWS = (
    ("climb=2384,cruise=2280,descent=1795", False, 0.69, 3.3),
    ("reference=2405,climb=100%,cruise=82%,descent=82%", False, 1.04, 5.6),
    ("reference=2725,climb=100%,cruise=82%,descent=82%", True, 1.50, 9.9),
)


def test_issue12_baseline_table_through_the_new_options():
    with use(PAPER):  # the issue's Mach-0 polars at the stations' Re
        _issue12_baseline_table()


def _issue12_baseline_table():
    from propsched.schedule.baselines import Baseline, parse_levels

    mission = load_mission(ROOT / "missions" / "reference_103.csv")
    prop = load_propeller(None)
    baselines = [Baseline(f"row{k}", "levels", levels=parse_levels(text), past_tip_mach=past)
                 for k, (text, past, _, _) in enumerate(ISSUE12_ROWS)]
    result = solve_mission(mission, prop, LIMITS, mode="both", progress=False,
                              baselines=baselines, diagnostics=False)
    comp = result.comparison()
    assert comp["energy_saving_unconstrained_percent"] == pytest.approx(0.35, abs=0.02)
    assert comp["max_step_saving_constrained_percent"] == pytest.approx(2.47, abs=0.01)
    got = result.baseline_comparisons()
    for k, (_, past, saving, step) in enumerate(ISSUE12_ROWS):
        c = got[f"row{k}"]
        assert c["energy_saving_unconstrained_percent"] == pytest.approx(saving, abs=0.02)
        assert c["max_step_saving_constrained_percent"] == pytest.approx(step, abs=0.1)
        assert bool(result.baselines[f"row{k}"].over_tip_mach.size) == past
