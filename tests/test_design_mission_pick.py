"""The mission-energy design pick (issue 21 item 6): with ``[mission] search = "points"``
(the default) the study's search is the one without the mission (same seed, same designs),
so its lowest-mission-energy pick can be no worse, by the energy estimate, than the
paper-objective pick of the same budget; ``search = "objective"`` keeps the energy as a
search objective. The requirements key's errors name file and key."""

from dataclasses import replace

import numpy as np
import pytest
from test_design_requirements import MINIMAL, _write

from propsched.design.front import merged_front, point_objective_pick, select, variable_columns
from propsched.design.problem import DesignProblem, with_mission_arrays
from propsched.design.requirements import MissionObjective, load_requirements
from propsched.design.study import run_one
from propsched.errors import UserError
from propsched.schedule.mission import load_mission


def _paper_with_mission(search: str, stride: int = 10):
    """The paper's requirements with every ``stride``-th step of the reference mission as
    the mission (11 of 103 steps: takeoff, climb, cruise and descent, a cheap evaluation)."""
    paper = load_requirements(None)
    m = load_mission("missions/reference_103.csv")
    s = slice(None, None, stride)
    req = replace(paper, mission=MissionObjective(name="ref", file="reference_103.csv",
                                                  search=search))
    return paper, with_mission_arrays(req, m.altitude_m[s], m.velocity_mps[s],
                                      m.thrust_N[s], m.duration_s[s])


def test_points_search_visits_the_paper_designs_and_picks_no_worse():
    """pop 20, gen 5, seed 1 (7 of 100 designs fly the mission; the paper pick is one)."""
    paper, req = _paper_with_mission("points")
    pa, pm = DesignProblem(paper), DesignProblem(req)
    assert pm.n_obj == 2 and pm.n_ieq_constr == pa.n_ieq_constr  # what pymoo sees
    a = run_one("nsga2", 1, 20, 5, requirements=paper)
    b = run_one("nsga2", 1, 20, 5, requirements=req)
    cols = variable_columns(pa)
    assert np.array_equal(a.evaluations[cols].to_numpy(), b.evaluations[cols].to_numpy())
    # the mission is flown exactly for the designs feasible without it
    flown = np.isfinite(b.evaluations["E_ref_kWh"].to_numpy())
    assert not np.any(flown & ~a.evaluations["feasible"].to_numpy())
    assert np.all(b.evaluations["feasible"].to_numpy() <= flown)
    front_a, front_m = merged_front(a.evaluations, pa), merged_front(b.evaluations, pm)
    row_a, _ = select(front_a, None, pa.objective_names)
    row_m, rule = select(front_m, None, pm.objective_names)
    assert "lowest mission energy E_ref_kWh" in rule
    paper_pick = front_a.iloc[[row_a]][cols].to_numpy(dtype=float)
    assert np.array_equal(point_objective_pick(b.evaluations, pm)[cols].to_numpy(dtype=float),
                          paper_pick)
    same = (b.evaluations[cols].to_numpy(dtype=float) == paper_pick).all(axis=1)
    e_paper = b.evaluations.loc[same, "E_ref_kWh"].min()
    assert np.isfinite(e_paper)  # the paper pick flies the mission: not a vacuous test
    e_pick = front_m.iloc[row_m]["E_ref_kWh"]
    assert e_pick <= e_paper
    # the pick is the lowest estimate of the designs that fly the mission trusted, or the
    # paper pick where that is lower
    trusted = b.evaluations.loc[b.evaluations["feasible"], "E_ref_kWh"]
    assert e_pick == min(trusted.min(), e_paper)


def test_objective_search_makes_the_energy_a_search_objective():
    _, req = _paper_with_mission("objective")
    pr = DesignProblem(req)
    assert pr.n_obj == 3 and "mission_ref" in pr.constraints
    assert "alpha_ref" not in pr.constraints
    assert pr.n_ieq_constr == len(pr.constraints)
    _, req = _paper_with_mission("points")
    pr = DesignProblem(req)
    # the points search flies the mission for the pick only: its two columns are evaluated
    # but pymoo sees every other constraint (by name: the [structure]/blade-check columns
    # may follow them)
    assert {"mission_ref", "alpha_ref"} <= set(pr.constraints)
    seen = [pr.constraints[k] for k in pr.search_constraints]
    assert seen == [c for c in pr.constraints if c not in ("mission_ref", "alpha_ref")]
    assert pr.n_ieq_constr == len(pr.constraints) - 2


MISSION = '\n[mission]\nfile = "m.csv"\n'


@pytest.mark.parametrize("extra, search", [("", "points"), ('search = "objective"\n',
                                                            "objective")])
def test_mission_search_key(tmp_path, extra, search):
    req = load_requirements(_write(tmp_path, MINIMAL + MISSION + extra))
    assert req.mission.search == search


def test_mission_only_study_searches_on_the_energy(tmp_path):
    text = MINIMAL.replace('role = "both"', 'role = "constraint"')
    text = text.replace('design = true', 'design = true\nrole = "constraint"')
    assert load_requirements(_write(tmp_path, text + MISSION)).mission.search == "objective"
    p = _write(tmp_path, text + MISSION + 'search = "points"\n')
    with pytest.raises(UserError) as exc:
        load_requirements(p)
    msg = str(exc.value)
    assert str(p) in msg and "mission.search" in msg and "\n" not in msg


def test_mission_search_bad_value_names_the_key(tmp_path):
    p = _write(tmp_path, MINIMAL + MISSION + 'search = "energy"\n')
    with pytest.raises(UserError) as exc:
        load_requirements(p)
    assert "mission.search" in str(exc.value) and "points, objective" in str(exc.value)
