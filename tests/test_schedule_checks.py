"""Multi-rpm against its baselines (3-speed, fixed levels, given rpm): never worse at any
step, relaxed never dearer than band-enforced, a missed thrust printed as a failure; a
baseline that cannot fly the mission does not stop the multi-rpm schedule (issue 15 item 1,
issue 13 "a chain that never breaks")."""

import json
from pathlib import Path

import numpy as np
import pytest
from schedule_cases import DATA

import propsched.schedule.result as result_module
import propsched.schedule.run as run_module
from propsched.cli import main
from propsched.geometry import load_propeller
from propsched.schedule import polish as exact_polish
from propsched.schedule.baselines import Baseline, parse_levels
from propsched.schedule.branch import Band
from propsched.schedule.limits import Limits
from propsched.schedule.mission import mission_from_arrays
from propsched.schedule.problem import ModeProblem
from propsched.schedule.result import worse_steps
from propsched.schedule.run import solve_mission
from propsched.schedule.verify import MissionJob, check_baselines, random_missions

#: expected figures and constructed cases of these tests were derived with the former polar
#: physics (tests/conftest.py); under the default ones (issue 22) they need regenerating
pytestmark = pytest.mark.usefixtures("former_polars")

LIMITS = Limits()


def _mission():
    return mission_from_arrays([0.0, 1000.0, 3048.0, 3048.0, 700.0],
                               [60.0, 80.0, 114.15, 110.0, 100.21],
                               [9000.0, 6500.0, 3300.0, 3200.0, 1417.0],
                               phase=["takeoff", "climb", "cruise", "cruise", "descent"])


def _trap_first_multi_relaxation(monkeypatch, step=0, rpm=None):
    """The first multi relaxation is pinned to ``rpm`` (default: the top of its range) at
    ``step``: a feasible but poor local optimum there, as the one mission NLP found inside a
    long mission."""
    real = ModeProblem.solve
    state = {"done": False}

    def solve(self, rpm_lb=None, rpm_ub=None, **kw):
        if self.mode == "multi" and kw.get("label") == "relaxation" and not state["done"]:
            state["done"] = True
            lb, ub = self.rpm_lb0.copy(), self.rpm_ub0.copy()
            lb[step] = ub[step] = ub[step] if rpm is None else rpm
            kw.pop("x0", None)
            return real(self, lb, ub, **kw)
        return real(self, rpm_lb, rpm_ub, **kw)

    monkeypatch.setattr(ModeProblem, "solve", solve)
    # and no exact-BEM rpm polish (inside a long mission it did not recover the step either)
    monkeypatch.setattr(run_module.exact_polish, "polish",
                        lambda problem, sol, lo, hi, **kw: exact_polish.skipped(sol, "test"))


def test_multi_restarts_from_the_baseline_where_it_is_worse(monkeypatch):
    _trap_first_multi_relaxation(monkeypatch)
    res = solve_mission(_mission(), load_propeller(None), LIMITS, mode="both",
                           progress=False)
    mu, th = res.modes["multi"], res.modes["three"]
    assert res.restarts and 1 in res.restarts[0]["steps"]
    assert res.restarts[0]["kept"] == "restart"
    assert worse_steps(mu, res.rivals()["3-speed"]).size == 0
    assert np.all(mu.table.power <= th.table.power * (1 + 1e-6))
    assert res.check_failures() == []


#: fixed levels inside every step's tip-Mach limit of :func:`_mission`
LEVELS = "takeoff=2300,climb=2300,cruise=2000,descent=1700"


@pytest.mark.parametrize("kind", ["levels", "given"])
def test_multi_restarts_from_a_fixed_rpm_baseline_where_it_is_worse(monkeypatch, kind):
    """Named levels and a given rpm schedule are baselines multi must not lose to either:
    their per-step solution is a feasible multi step, the start of the re-solve."""
    m = _mission()
    lv = parse_levels(LEVELS)
    base = (Baseline("levels", "levels", levels=lv) if kind == "levels" else
            Baseline("given", "given", rpm=np.array([2300.0, 2300, 2000, 2000, 1700]),
                     source="test"))
    _trap_first_multi_relaxation(monkeypatch, step=4)  # descent pinned at its tip-Mach rpm
    res = solve_mission(m, load_propeller(None), LIMITS, mode="multi", progress=False,
                           baselines=[base], diagnostics=False)
    assert res.restarts and res.restarts[0]["from"] == [kind] and 5 in res.restarts[0]["steps"]
    mu, fo = res.modes["multi"], res.baselines[kind]
    assert worse_steps(mu, res.rivals()[kind]).size == 0
    assert np.all(mu.table.power <= fo.table.power * (1 + 1e-6))
    assert res.check_failures() == []


def test_a_fixed_baseline_inside_a_band_binds_multi_only_without_bands():
    """A level inside a no-go band is no feasible band-enforced multi step: there it is
    compared with the schedule without bands only."""
    m = _mission()
    bands = [Band(1650.0, 1750.0, "test band")]
    res = solve_mission(m, load_propeller(None), LIMITS, mode="multi", bands=bands,
                           progress=False, diagnostics=False,
                           baselines=[Baseline("levels", "levels", levels=parse_levels(LEVELS))])
    rival = res.rivals()["levels"]
    assert rival.usable_relaxed[4] and not rival.usable_enforced[4]
    assert res.check_failures() == []


def test_relaxed_never_costs_more_than_band_enforced(monkeypatch):
    """The trapped relaxation costs more than the band-enforced schedule, which is feasible
    for it: the relaxed outcome becomes that schedule."""
    _trap_first_multi_relaxation(monkeypatch, step=2)
    bands = [Band(2600.0, 2700.0, "test band")]
    res = solve_mission(_mission(), load_propeller(None), LIMITS, mode="multi",
                           bands=bands, progress=False)
    oc = res.modes["multi"]
    assert oc.energy("relaxed") <= oc.energy() * (1 + 1e-12)
    assert res.check_failures() == []


def test_a_thrust_error_above_tolerance_is_a_printed_failure(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(result_module, "THRUST_RTOL", 1e-16)  # every schedule misses it
    path = tmp_path / "m.csv"
    path.write_text("step,phase,altitude_m,velocity_mps,thrust_N\n1,cruise,3048,114.15,3300\n")
    out = tmp_path / "out"
    code = main(["schedule", str(path), "--nogo", "none", "--mode", "multi", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert "propsched: FAILED check: multi (no bands): thrust off by" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["checks"]["failures"]


#: a go-around thrust at 4806 m and 90.8 m/s that the climb level cannot make: its rpm is
#: capped by the tip Mach of the fast climb-level step 2 at 114.3 m/s (bundled propeller:
#: at most ~11 670 N); multi-rpm flies it (steps 2 and 18 of random mission 4, seed 1)
CHAIN = ("step,phase,altitude_m,velocity_mps,thrust_N\n"
         "1,go_around,4806.2,90.82,11957.0\n2,go_around,4987.6,114.29,5564.2\n"
         "3,cruise,5000,110,2600\n4,descent,1000,90,1200\n")


#: the same chain with steps 1 and 2 pinned on one level by the user's own rpm_level column:
#: the 3-speed search may not move them apart (it would fly step 1 on a level of its own)
CHAIN_PINNED = ("step,phase,altitude_m,velocity_mps,thrust_N,rpm_level\n"
                "1,go_around,4806.2,90.82,11957.0,climb\n2,go_around,4987.6,114.29,5564.2,climb\n"
                "3,cruise,5000,110,2600,\n4,descent,1000,90,1200,\n")


def test_a_shared_level_baseline_now_flies_by_its_assignment(tmp_path, capsys):
    """The chain whose go-around the climb level cannot fly: the 3-speed search gives step 1
    a level of its own and the baseline flies (issue 21, item 2)."""
    path = tmp_path / "chain.csv"
    path.write_text(CHAIN)
    out = tmp_path / "out"
    code = main(["schedule", str(path), "--nogo", "none", "--mode", "both", "--plots", "none",
                 "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert (out / "schedule_three.csv").is_file()
    levels = json.loads((out / "summary.json").read_text())["modes"]["three"]["level_of_step"]
    assert levels[0] != levels[1]


def test_an_infeasible_baseline_does_not_break_the_chain(tmp_path, capsys):
    path = tmp_path / "chain.csv"
    path.write_text(CHAIN_PINNED)
    out = tmp_path / "out"
    code = main(["schedule", str(path), "--nogo", "none", "--mode", "both", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert (out / "schedule_multi.csv").is_file() and not (out / "schedule_three.csv").exists()
    info = json.loads((out / "summary.json").read_text())["infeasible_baselines"]["three"]
    assert info["steps"] == [1, 2] and info["variables"] == ["climb"]
    # the binding pair: step 1 forces the shared level up, step 2's tip Mach caps it
    assert "step 1 (go_around) needs >=" in info["reason"]
    assert "step 2 (go_around) is capped at" in info["reason"] and "tip Mach 0.8" in info["reason"]
    # summary.json is the library's record (the API writes the same file): parameter names;
    # the printout restates them with the flags the user types
    assert "tip_mach_max" in info["fix"]
    assert "fix: raise the capping limit named (e.g. --tip-mach-max)" in captured.out
    assert "3-speed baseline: NOT FEASIBLE at step(s) 1, 2 (climb)" in captured.out


def test_an_unreachable_fixed_baseline_does_not_break_the_chain(tmp_path, capsys):
    """Named levels too low for the go-around thrust: multi is written (exit 0), the
    baseline's unreachable step is in summary.json with the true maximum at its rpm (the
    thrust-reach search with the rpm pinned, below the requirement) and what binds."""
    path = tmp_path / "chain.csv"
    path.write_text(CHAIN)
    out = tmp_path / "out"
    code = main(["schedule", str(path), "--nogo", "none", "--baseline",
                 "levels=go_around=1500,cruise=1500,descent=1500", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert (out / "schedule_multi.csv").is_file() and (out / "schedule_levels.csv").is_file()
    summary = json.loads((out / "summary.json").read_text())
    info = summary["infeasible_baselines"]["levels"]
    assert 1 in info["steps"] and info["variables"][0] == "go_around"
    assert "required 11957.0 N" in info["reason"] and "blade angle" in info["reason"]
    assert summary["checks"]["failures"] == []


def test_only_the_baseline_asked_for_is_an_error(tmp_path, capsys):
    path = tmp_path / "chain.csv"
    path.write_text(CHAIN_PINNED)
    out = tmp_path / "out"
    code = main(["schedule", str(path), "--nogo", "none", "--mode", "three", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "is capped at" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("propeller", [None, str(DATA / "designed_p20g5s3.json")],
                         ids=["bundled", "designed"])
def test_random_missions_multi_never_worse_than_three(propeller):
    """Over random missions (one with random no-go bands) of a bundled and a designed
    propeller: multi <= 3-speed at every step, relaxed <= enforced, thrust met."""
    missions = random_missions(3, 7, propeller, LIMITS)
    results = [check_baselines(MissionJob.of(m, propeller, LIMITS,
                                             band_seed=11 if j == 0 else None))
               for j, m in enumerate(missions)]
    for r in results:
        assert r["failures"] == [], (r["name"], r["failures"])
        if "infeasible_baseline" not in r:
            assert r["max_step_excess"] <= 1e-6, r["name"]
    assert Path(DATA / "designed_p20g5s3.json").is_file()
