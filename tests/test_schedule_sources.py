"""The ``source`` column of the schedule CSVs: per row, the stages of
:mod:`propsched.schedule.run` that decided it (docs/reference/file-formats.md), counted in
summary.json ``row_sources``.

* a natural recovery: the first three steps of the reference mission on a propeller the tool
  designed (the case of tests/test_schedule_reach_recovery.py, under the polar physics it was
  built on): the NLP's first solve leaves step 1 short of its thrust; its row is the
  recovery's, the others the first solve's;
* an Ipopt failure of the first solve (injected): every row comes from the recovery;
* the baseline safeguard: an NLP trapped in a poor local optimum at one step on every solve
  (injected, with the exact-BEM polish off, as tests/test_schedule_checks.py does): the
  safeguard takes that step's row from the baseline that flies it on less power, and the CSV
  says which baseline;
* a plain run: every row of the mode tables is ``nlp`` or ``nlp+polish``, of a fixed-rpm
  baseline ``fixed``, and the counts in summary.json are the CSV's.
"""

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

import propsched
from propsched.errors import UserError
from propsched.geometry import load_propeller
from propsched.schedule import polish as exact_polish
from propsched.schedule import run as run_module
from propsched.schedule.baselines import Baseline, parse_levels, schedule_modes
from propsched.schedule.limits import Limits
from propsched.schedule.mission import mission_from_arrays
from propsched.schedule.problem import ModeProblem
from propsched.schedule.run import solve_mission

ROOT = Path(__file__).resolve().parents[1]
DESIGNED = str(ROOT / "tests" / "data" / "schedule" / "designed_nsga2_p20g5s1.json")
#: the first three steps of missions/reference_103.csv
MISSION = """step,phase,altitude_m,velocity_mps,thrust_N
1,takeoff,0.0,47.30,11137.3
2,climb,120.0,58.00,9300.0
3,climb,309.0,62.28,8658.2
"""


def _small():
    return mission_from_arrays([0.0, 1000.0, 3048.0, 3048.0, 700.0],
                               [60.0, 80.0, 114.15, 110.0, 100.21],
                               [9000.0, 6500.0, 3300.0, 3200.0, 1417.0],
                               phase=["takeoff", "climb", "cruise", "cruise", "descent"])


@pytest.mark.usefixtures("former_polars")
def test_a_recovered_step_is_marked_in_the_csv_and_the_summary(tmp_path):
    path = tmp_path / "mission.csv"
    path.write_text(MISSION)
    result = propsched.schedule_mission(path, DESIGNED, bands="none", mode="multi",
                                        diagnostics=False)
    rec = result.modes["multi"].recovery
    assert rec is not None and rec["missed_steps"] == [1]  # the NLP's own miss, not injected
    files = result.write(tmp_path / "out")
    df = pd.read_csv(tmp_path / "out" / "schedule_multi.csv")
    assert df.source[0] in ("nlp+recovery", "nlp+recovery+polish", "exact-bem",
                            "exact-bem+polish")
    assert set(df.source[1:]) <= {"nlp", "nlp+polish"}
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["row_sources"]["multi"] == df.source.value_counts().to_dict()
    assert len(files) == 2


def test_an_ipopt_failure_makes_every_row_the_recoverys(monkeypatch):
    solve, calls = ModeProblem.solve, []

    def first_fails(self, *args, **kw):
        calls.append(kw.get("label"))
        if len(calls) == 1:
            raise UserError("Ipopt failed (injected)")
        return solve(self, *args, **kw)

    monkeypatch.setattr(ModeProblem, "solve", first_fails)
    m = mission_from_arrays([3048.0, 700.0], [114.15, 100.21], [3300.0, 1417.0],
                            phase=["cruise", "descent"])
    result = solve_mission(m, load_propeller(None), Limits(), mode="multi", progress=False,
                           diagnostics=False)
    assert result.modes["multi"].recovery["missed_steps"] == [1, 2]
    sources = result.modes["multi"].table.source
    assert all(s.startswith("nlp+recovery") for s in sources), sources


def _trap_every_multi_relaxation(monkeypatch, step):
    """Every multi relaxation (the first solve and the safeguard's restart) pinned at the top
    of its rpm range at ``step``, and no exact-BEM polish: the multi row there stays worse
    than a baseline's on every solve."""
    real = ModeProblem.solve

    def solve(self, rpm_lb=None, rpm_ub=None, **kw):
        if self.mode == "multi" and str(kw.get("label", "")).startswith("relaxation"):
            lb, ub = self.rpm_lb0.copy(), self.rpm_ub0.copy()
            lb[step] = ub[step]
            kw.pop("x0", None)
            return real(self, lb, ub, **kw)
        return real(self, rpm_lb, rpm_ub, **kw)

    monkeypatch.setattr(ModeProblem, "solve", solve)
    monkeypatch.setattr(run_module.exact_polish, "polish",
                        lambda problem, sol, lo, hi, **kw: exact_polish.skipped(sol, "test"))


@pytest.mark.parametrize("kind", ["levels", "three"])
def test_the_safeguard_marks_the_rows_it_takes_from_a_baseline(monkeypatch, kind):
    _trap_every_multi_relaxation(monkeypatch, step=4)
    levels = Baseline("levels", "levels",
                      levels=parse_levels("takeoff=2300,climb=2300,cruise=2000,descent=1700"))
    result = solve_mission(_small(), load_propeller(None), Limits(),
                           mode="multi" if kind == "levels" else "both", progress=False,
                           baselines=[levels] if kind == "levels" else [], diagnostics=False)
    record = result.restarts[0]
    assert 5 in record["steps_taken_from_baseline"]
    mu = result.modes["multi"]
    rival = result.baselines["levels"].table if kind == "levels" else result.modes["three"].table
    assert mu.table.source[4] == f"baseline:{kind}"
    assert mu.table.rpm[4] == rival.rpm[4] and mu.table.power[4] == rival.power[4]
    taken = [s for s in mu.table.source if s.startswith("baseline:")]
    assert len(taken) == len(record["steps_taken_from_baseline"])
    assert result.row_sources()["multi"][f"baseline:{kind}"] == len(taken)
    assert result.check_failures() == []


def test_plain_rows_are_the_nlps_or_the_polishs_and_fixed_for_a_baseline():
    levels = Baseline("levels", "levels",
                      levels=parse_levels("takeoff=2300,climb=2300,cruise=2000,descent=1700"))
    result = solve_mission(_small(), load_propeller(None), Limits(), mode="multi",
                           progress=False, baselines=[levels], diagnostics=False)
    mu = result.modes["multi"]
    moved = mu.table.rpm != mu.table.nlp_rpm
    assert mu.table.source == ["nlp+polish" if k else "nlp" for k in moved]
    assert result.row_sources()["levels"] == {"fixed": 5}
    frame = result.to_dataframe("multi")
    assert list(frame.columns)[-1] == "source" and list(frame.source) == mu.table.source
    assert np.all(np.isfinite(frame.power_kW))


@pytest.mark.parametrize("mode, specs, levels, expected", [
    (None, [], None, ("both", [])),
    (None, ["levels=climb=2000"], None, ("multi", ["levels=climb=2000"])),
    (None, ["optimal"], None, ("both", ["optimal"])),
    (None, [], "climb=2000", ("both", ["levels"])),
    ("multi", [" optimal "], None, ("both", [" optimal "])),
    ("three", [], None, ("three", [])),
    ("multi", "given", "climb=2000", ("multi", ["given", "levels"])),
])
def test_one_rule_of_modes_and_baselines(mode, specs, levels, expected):
    assert schedule_modes(mode, specs, levels) == expected


def test_a_bad_mode_is_refused():
    with pytest.raises(UserError, match="mode must be multi, three or both"):
        schedule_modes("four")


def test_a_rival_equal_to_within_trim_noise_leaves_the_row_the_modes_own():
    """The safeguard takes a baseline's row only where it is lower by more than
    ``NO_WORSE_RTOL`` (the rule that found the step worse): on the Velis-class mission the
    3-speed rows were lower than multi's by 2e-10-2e-9 relative (the exact trim's noise) and
    21 of 22 multi rows used to read ``baseline:three``."""
    from propsched.schedule.result import NO_WORSE_RTOL

    class Rival:
        schedule = "three"

        def __init__(self, power):
            self.enforced = SimpleNamespace(power=np.asarray(power, dtype=float))
            self.usable_enforced = np.ones(len(power), dtype=bool)

    own = np.array([1.0e5, 2.0e5, 3.0e5])
    noise = own * np.array([1 - 2e-9, 1 - 0.5 * NO_WORSE_RTOL, 1 - 3 * NO_WORSE_RTOL])
    take, _, who = run_module._lowest_rival(own, [Rival(noise)], "enforced")
    assert take.tolist() == [False, False, True]
    assert who.tolist() == ["", "", "three"]
