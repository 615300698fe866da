"""A mission is refused only for a step the exact-BEM reach search cannot reach, never for an
NLP that misses a reachable thrust (issue 21 item 1).

* the reproduction of the issue at small size: the first three steps of the reference mission
  on a propeller the tool designed (tests/data/schedule/designed_nsga2_p20g5s1.json); the
  NLP's first solve leaves step 1 (takeoff, rpm at the tip-Mach cap) 1 % short of its thrust,
  and the run used to exit 2 with "required 11137.3 N, max reachable 12418.0 N"; it exits 0,
  writes the multi schedule, and flies step 1 at the brute-force minimum power (a 1-rpm grid
  of exact trims, :func:`propsched.schedule.verify.brute_force`);
* an NLP miss forced on every solve (the solutions' thrust slack set) takes the restarts from
  the search's feasible points and the feasibility phase, and the exact-BEM table still flies
  the step; a miss the exact BEM cannot fly either is a defect: exit 1, files and the record
  kept;
* an Ipopt failure of the first solve is no user error: the relaxation restarts from the
  search's feasible points;
* a step truly out of reach is refused (exit 2) naming only that step, with a required thrust
  above the maximum it quotes;
* random missions at the edge of the reach (:func:`propsched.schedule.verify.edge_missions`,
  ``scripts/random_missions.py --edge``): none the search reaches is refused.
"""

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from propsched.cli import main
from propsched.errors import UserError
from propsched.geometry import load_propeller
from propsched.schedule.limits import Limits
from propsched.schedule.mission import load_mission
from propsched.schedule.problem import ModeProblem
from propsched.schedule.run import solve_mission
from propsched.schedule.verify import (
    Envelope,
    MissionJob,
    brute_force,
    check_refusals,
    context,
    edge_missions,
    step_reach,
)

ROOT = Path(__file__).resolve().parents[1]
DESIGNED = str(ROOT / "tests" / "data" / "schedule" / "designed_nsga2_p20g5s1.json")

#: the designed propeller and the issue's reproduction (step 1 reachable, yet refused) date
#: from the former polar physics (station Re, Prandtl-Glauert on the whole table); with the
#: per-element Re and Karman-Tsien polars its takeoff is out of reach (10 997 of 11 137 N),
#: so these tests of the recovery logic run under the physics the case was built on
pytestmark = pytest.mark.usefixtures("former_polars")
#: the first three steps of missions/reference_103.csv (takeoff and the first climb steps)
MISSION = """step,phase,altitude_m,velocity_mps,thrust_N
1,takeoff,0.0,47.30,11137.3
2,climb,120.0,58.00,9300.0
3,climb,309.0,62.28,8658.2
"""


def _mission(tmp_path, text=MISSION):
    path = tmp_path / "mission.csv"
    path.write_text(text)
    return path


def test_designed_propeller_takeoff_is_flown_not_refused(tmp_path, capsys):
    path = _mission(tmp_path)
    out = tmp_path / "out"
    code = main(["schedule", str(path), "--propeller", DESIGNED, "--nogo", "none", "--mode",
                 "both", "--plots", "none", "--no-diagnostics", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    df = pd.read_csv(out / "schedule_multi.csv")
    mission = load_mission(path)
    assert np.allclose(df.thrust_N, mission.thrust_N)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["checks"]["failures"] == []
    # the exact BEM of the written step 1 meets its thrust at the brute-force minimum power:
    # 1-rpm grid, pitch trimmed; the schedule may sit between grid points, so it may be below
    # the grid minimum by the power change over 1 rpm (< 1e-4 here), and above it by no more
    # than the polish tolerance (0.1 %, as the random-mission acceptance)
    ctx = context(DESIGNED, Limits())
    ref, _ = brute_force(ctx, mission, Limits(), steps=[0]).best()
    p1 = df.power_kW[0] * 1e3
    assert ref[0] * (1 - 1e-4) <= p1 <= ref[0] * (1 + 1e-3)


def _miss_step_0(monkeypatch, shortfall=0.01, rpm=None):
    """Every NLP solve returns step 0 with a thrust shortfall (and, with ``rpm``, at that
    rpm), as the issue's first solve did."""
    solve = ModeProblem.solve

    def missing(self, *args, **kw):
        sol = solve(self, *args, **kw)
        sol.shortfall[0] = shortfall
        if rpm is not None:
            sol.rpm[0] = sol.rpm_var[self.var_of_step[0]] = rpm
        return sol

    monkeypatch.setattr(ModeProblem, "solve", missing)


def test_forced_misses_take_every_restart_and_the_exact_table_flies_the_step(monkeypatch):
    prop = load_propeller(DESIGNED)
    mission = _edge_mission()
    _miss_step_0(monkeypatch)
    result = solve_mission(mission, prop, Limits(), mode="multi", progress=False,
                              diagnostics=False)
    rec = result.modes["multi"].recovery
    assert rec["missed_steps"] == [1]
    assert [a["start"] for a in rec["attempts"]] == [
        "from the exact-BEM feasible points", "feasibility phase (missed variables pinned)"]
    assert rec["nlp_missed_steps"] == [1] and "resolved" in rec and "defect" not in rec
    assert result.check_failures() == []


def _edge_mission():
    from propsched.schedule.mission import mission_from_arrays

    return mission_from_arrays([0.0, 3048.0], [47.3, 114.15], [11137.3, 3300.0],
                               phase=["takeoff", "cruise"], name="edge")


def test_a_miss_the_exact_bem_cannot_fly_is_a_defect_exit_1(tmp_path, monkeypatch, capsys):
    # the NLP's "solution" leaves step 1 at --rpm-min, where the takeoff thrust is out of
    # reach; with a rate limit the exact-BEM polish keeps the NLP's rpm, so the written table
    # misses it too: a defect of propsched (exit 1), the files and the record kept
    _miss_step_0(monkeypatch, shortfall=0.3, rpm=800.0)
    path = _mission(tmp_path)
    out = tmp_path / "out"
    code = main(["schedule", str(path), "--propeller", DESIGNED, "--nogo", "none", "--mode",
                 "multi", "--plots", "none", "--no-diagnostics", "--max-rpm-step", "3000",
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "FAILED check" in err and "reach search reaches" in err
    rec = json.loads((out / "summary.json").read_text())["modes"]["multi"]["reach_recovery"]
    assert "defect" in rec and rec["nlp_missed_steps"] == [1]
    assert (out / "schedule_multi.csv").is_file()


def test_an_ipopt_failure_of_the_first_solve_is_no_user_error(monkeypatch):
    solve, calls = ModeProblem.solve, []

    def first_fails(self, *args, **kw):
        calls.append(kw.get("label"))
        if len(calls) == 1:
            raise UserError("Ipopt failed on the multi schedule (relaxation): status "
                            "Maximum_Iterations_Exceeded after 3 starts")
        return solve(self, *args, **kw)

    monkeypatch.setattr(ModeProblem, "solve", first_fails)
    result = solve_mission(_edge_mission(), load_propeller(DESIGNED), Limits(), mode="multi",
                              progress=False, diagnostics=False)
    rec = result.modes["multi"].recovery
    assert rec["first_solve"].startswith("Ipopt failed") and rec["missed_steps"] == [1, 2]
    assert result.check_failures() == []


def test_a_step_out_of_reach_is_refused_naming_only_it(tmp_path, capsys):
    text = MISSION.replace("3,climb,309.0,62.28,8658.2", "3,climb,309.0,62.28,30000")
    code = main(["schedule", str(_mission(tmp_path, text)), "--propeller", DESIGNED, "--nogo",
                 "none", "--mode", "multi", "--plots", "none", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert not (tmp_path / "o").exists()
    named = re.findall(r"step (\d+): required ([\d.]+) N exceeds the max reachable ([\d.]+) N",
                       err)
    assert [n[0] for n in named] == ["3"], err
    assert float(named[0][1]) > float(named[0][2])
    assert "step 1" not in err


@pytest.mark.parametrize("seed", [3])
def test_edge_missions_reached_by_the_search_are_never_refused(seed):
    limits = Limits()
    missions = edge_missions(2, seed, DESIGNED, limits, Envelope(steps=(2, 3)),
                             fraction=(0.5, 0.999), beyond_every=2)
    results = [check_refusals(MissionJob.of(m, DESIGNED, limits)) for m in missions]
    for m, r in zip(missions, results, strict=True):
        assert r["failures"] == [], r
        if r["out_of_reach_steps"]:  # the drawn one beyond the reach: refused for it only
            assert set(r.get("refused_steps", r["out_of_reach_steps"])) <= set(
                r["out_of_reach_steps"])
        else:
            assert "refused_steps" not in r
            reach = step_reach(context(DESIGNED, limits), m, limits)
            assert not reach.outside(m.thrust_N).any()
    assert any(r["out_of_reach_steps"] for r in results)  # the refusal path is exercised
    assert any("refused_steps" not in r for r in results)


@pytest.mark.slow
def test_the_issue_reproduction_at_full_size(tmp_path, capsys):
    """Issue 21's first reproduction on the whole reference mission (103 steps): exit 0, the
    multi schedule written with every thrust met."""
    out = tmp_path / "out"
    code = main(["schedule", str(ROOT / "missions" / "reference_103.csv"), "--propeller",
                 DESIGNED, "--nogo", "none", "--mode", "both", "--plots", "none", "--out",
                 str(out)])
    assert code == 0, capsys.readouterr().err
    df = pd.read_csv(out / "schedule_multi.csv")
    assert len(df) == 103
    assert np.allclose(df.thrust_N, load_mission(ROOT / "missions" / "reference_103.csv").thrust_N)


def test_a_level_no_rpm_of_which_flies_all_its_steps_names_the_binding_pair():
    """The 3-speed message when each step of a level flies alone but no grid rpm flies them
    all: the step whose feasible rpm start highest forces the level up, the one whose end
    lowest caps it (synthetic ranges: the message is a function of them)."""
    from types import SimpleNamespace

    from propsched.schedule.mission import mission_from_arrays
    from propsched.schedule.reach import FeasiblePoints
    from propsched.schedule.run import _no_common_rpm_message

    m = mission_from_arrays([0.0, 500.0, 3000.0], [47.3, 80.0, 110.0], [9000.0, 6000.0, 3000.0],
                            phase=["climb"] * 3)
    problem = SimpleNamespace(mission=m, var_of_step=np.zeros(3, int), var_names=["level climb"],
                              rpm_lb0=np.array([800.0]), rpm_ub0=np.array([2500.0]))
    pts = FeasiblePoints(variables=np.array([0]), rpm=np.array([np.nan]), steps=np.arange(3),
                         pitch=np.zeros(3), phi=np.zeros((3, 2)),
                         step_rpm_range=np.array([[2200.0, 2500.0], [1500.0, 2400.0],
                                                  [800.0, 2100.0]]))
    msg = _no_common_rpm_message(problem, pts)
    assert "level climb (800..2500 rpm)" in msg
    assert "step 1 flies at 2200-2500 rpm only, step 3 at 800-2100 rpm only" in msg


@pytest.mark.parametrize("band, code", [((2600.0, 3000.0), 2), ((2700.0, 2750.0), 0)])
def test_with_bands_the_exact_bem_decides_too(tmp_path, capsys, band, code):
    """The takeoff flies at 2673-2801 rpm only: a band over all of it makes the mission out of
    reach (exit 2, the band edge named as what caps the rpm), a band inside it does not (the
    takeoff's NLP miss, cleared by the exact BEM, is branched like any step, so no written rpm
    lies inside the band)."""
    from schedule_cases import write_nogo

    nogo = write_nogo(tmp_path / "nogo.json", [band])
    out = tmp_path / "out"
    got = main(["schedule", str(_mission(tmp_path)), "--propeller", DESIGNED, "--nogo",
                str(nogo), "--mode", "multi", "--plots", "none", "--no-diagnostics", "--out",
                str(out)])
    err = capsys.readouterr().err
    assert got == code, err
    if code == 2:
        assert "outside the no-go bands" in err and "step 1: required 11137.3 N exceeds" in err
        assert "edge of a no-go band" in err and not out.exists()
    else:
        rpm = pd.read_csv(out / "schedule_multi.csv").rpm
        assert not np.any((rpm > band[0] + 1e-3) & (rpm < band[1] - 1e-3))


def test_a_thrust_out_of_reach_within_the_rate_limits_is_refused(tmp_path, capsys):
    """With rate limits the NLP may miss a thrust because the limits couple the steps (a
    go-around after a descent at --max-pitch-step 1 --max-rpm-step 100); the exact-BEM
    table re-trims the pitch to the thrust, and used to be written (exit 0) with the blade
    angle changing by 8.9 deg between steps 1 and 2. It is refused, naming the limits."""
    mission = tmp_path / "m.csv"
    mission.write_text("step,phase,altitude_m,velocity_mps,thrust_N\n"
                       "1,descent,300,62,1500\n2,go_around,300,64,8600\n3,climb,500,70,7000\n")
    code = main(["schedule", str(mission), "--propeller",
                 str(Path(__file__).parent / "data" / "schedule" / "test_propeller.json"),
                 "--nogo", "none", "--mode", "multi", "--plots", "none", "--no-diagnostics",
                 "--max-pitch-step", "1", "--max-rpm-step", "100", "--out",
                 str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 2, err
    assert re.search(r"out of reach within the rate limits: flying it changes the blade "
                     r"angle by \d+\.\d deg between steps 1 and 2 \(--max-pitch-step 1 deg\)",
                     err), err
    assert not (tmp_path / "out" / "schedule_multi.csv").exists()
