"""Fixed-rpm baselines (issue 12): level lists, phase -> level mapping, given rpm schedules
flown by the exact BEM, and what a baseline reports (unreachable thrust, no-go bands, tip
Mach) instead of silently changing."""

from functools import lru_cache

import numpy as np
import pytest
from schedule_cases import LIMITS, schedule_propeller, schedule_rotor

from propsched.errors import UserError
from propsched.schedule.baselines import (
    Baseline,
    evaluate_fixed,
    levels_of_steps,
    parse_levels,
)
from propsched.schedule.branch import Band
from propsched.schedule.mission import mission_from_arrays
from propsched.schedule.run import solve_mission

PHASES = ["takeoff", "climb", "cruise", "descent", "hold"]
MISSION = {"altitude_m": [0.0, 1200.0, 3048.0, 700.0, 300.0],
           "velocity_mps": [47.3, 85.0, 114.15, 100.21, 75.0],
           "thrust_N": [11137.3, 6000.0, 3300.0, 1417.0, 2790.0]}


def _mission(**kw):
    return mission_from_arrays(MISSION["altitude_m"], MISSION["velocity_mps"],
                               MISSION["thrust_N"], phase=PHASES, **kw)


@lru_cache(maxsize=1)
def _multi():
    return solve_mission(_mission(), schedule_propeller(), LIMITS, mode="multi",
                            progress=False).modes["multi"]


def test_level_list_values_percentages_and_aliases():
    lv = parse_levels("takeoff=2725,climb=100%,cruise=82%,descent=82%,hold=descent",
                      reference_rpm=2405.0)
    assert lv.rpm == pytest.approx({"takeoff": 2725.0, "climb": 2405.0, "cruise": 0.82 * 2405,
                                    "descent": 0.82 * 2405, "hold": 0.82 * 2405})
    assert parse_levels("reference=2000,cruise=50%").rpm == {"cruise": 1000.0}


@pytest.mark.parametrize("text, needle", [
    ("climb=90%", "no reference rpm"), ("climb", "NAME=VALUE"), ("climb=1,climb=2", "twice"),
    ("hold=descent", "neither an rpm"), ("2climb=100", "not a level name"),
    ("climb=0", "positive rpm")])
def test_bad_level_lists_say_what_is_wrong(text, needle):
    with pytest.raises(UserError, match=needle):
        parse_levels(text)


def test_phases_map_to_named_levels_and_the_csv_column_overrides():
    """A level named like a phase keyword (takeoff, hold) takes that phase; other phases
    use the default mapping (climb / cruise / descent); an rpm_level entry wins."""
    m = _mission()
    five = ["takeoff", "climb", "cruise", "descent", "hold"]
    assert list(levels_of_steps(m, five)) == five
    assert list(levels_of_steps(m, ["climb", "cruise", "descent"])) == [
        "climb", "climb", "cruise", "descent", "descent"]
    m2 = _mission(rpm_level=["climb", "climb", "cruise", "loiter", "loiter"])
    assert list(levels_of_steps(m2, ["climb", "cruise", "loiter"]))[3:] == ["loiter"] * 2
    with pytest.raises(UserError, match="add descent=RPM"):
        levels_of_steps(m, ["climb", "cruise"])


def test_given_rpm_equal_to_the_multi_schedule_gives_the_multi_energy():
    """Flying the multi schedule's own rpm as a given schedule re-trims the same pitch with
    the same exact BEM: energy equal to 1e-6 relative (both trims stop at a relative thrust
    error of 1e-9, worth ~1e-9 of power)."""
    mu = _multi()
    m = mu.problem.mission
    out = evaluate_fixed(Baseline("given", "given", rpm=mu.table.rpm, source="multi"), m,
                         schedule_propeller(), schedule_rotor(), LIMITS, [])
    assert out.reachable.all() and not out.notes
    assert out.table.energy(m.duration_s) == pytest.approx(mu.energy(), rel=1e-6)


def test_fixed_levels_cost_at_least_the_multi_energy():
    """A fixed level cannot beat the per-step optimum: every step's exact power at the level
    is at least the multi schedule's (which the exact polish optimised per step)."""
    mu = _multi()
    lv = parse_levels("climb=2300,cruise=2000,descent=1700")
    out = evaluate_fixed(Baseline("levels", "levels", levels=lv), mu.problem.mission,
                         schedule_propeller(), schedule_rotor(), LIMITS, [])
    assert np.all(out.table.power >= mu.table.power * (1 - 1e-9))
    assert list(out.level_of_step) == ["climb", "climb", "cruise", "descent", "descent"]


def test_unreachable_steps_are_reported_and_the_rest_still_solved():
    """At 900 rpm the takeoff thrust is out of reach: that step is reported with its largest
    reachable thrust (below the requirement), the other steps are trimmed to their thrust."""
    m = _mission()
    rpm = np.array([900.0, 2300.0, 2000.0, 1700.0, 1700.0])
    out = evaluate_fixed(Baseline("given", "given", rpm=rpm, source="test"), m,
                         schedule_propeller(), schedule_rotor(), LIMITS, [])
    bad = out.unreachable(m)
    assert [b["step"] for b in bad] == [1]
    assert 0 < bad[0]["max_reachable_N"] < m.thrust_N[0]
    assert np.allclose(out.table.thrust[1:], m.thrust_N[1:], rtol=1e-6)
    assert any("step(s) 1 (required 11137.3 N" in n for n in out.notes)


def test_level_inside_a_band_is_reported_not_moved_and_tip_mach_needs_consent():
    m = _mission()
    lv = parse_levels("climb=2300,cruise=2000,descent=1700")
    out = evaluate_fixed(Baseline("levels", "levels", levels=lv), m, schedule_propeller(),
                         schedule_rotor(), LIMITS, [Band(1650.0, 1750.0)])
    assert np.allclose(out.table.rpm[3:], 1700.0)
    assert out.in_band == [{"band": "1650-1750 rpm", "steps": "4-5", "rpm": [1700.0]}]
    fast = Baseline("fast", "levels", levels=parse_levels("climb=2900,cruise=2000,descent=1700"))
    with pytest.raises(UserError, match=r"tip-Mach limit 0\.8 at step"):
        evaluate_fixed(fast, m, schedule_propeller(), schedule_rotor(), LIMITS, [])
    flagged = evaluate_fixed(Baseline("fast", "levels", levels=fast.levels, past_tip_mach=True),
                             m, schedule_propeller(), schedule_rotor(), LIMITS, [])
    assert flagged.over_tip_mach.size and flagged.notes[0].startswith("PAST TIP MACH")
    assert np.max(flagged.table.tip_mach) > 0.8


def test_given_schedule_from_a_csv_and_renamed_columns(tmp_path):
    """The rpm of a previous schedule CSV is a given schedule; a format-1 file (pitch_deg)
    is refused with the new column name, as is a row count that does not match."""
    from propsched.schedule.baselines import load_rpm_schedule

    m = _mission()
    ok = tmp_path / "s.csv"
    ok.write_text("step,rpm,beta75_deg\n" + "".join(f"{k + 1},{2000 + k},30\n" for k in range(5)))
    assert list(load_rpm_schedule(ok, m)) == [2000.0, 2001.0, 2002.0, 2003.0, 2004.0]
    old = tmp_path / "old.csv"
    old.write_text(ok.read_text().replace("beta75_deg", "pitch_deg"))
    with pytest.raises(UserError, match="pitch_deg was renamed to beta75_deg"):
        load_rpm_schedule(old, m)
    short = tmp_path / "short.csv"
    short.write_text("step,rpm\n1,2000\n")
    with pytest.raises(UserError, match="1 rows, the mission has 5 steps"):
        load_rpm_schedule(short, m)


def test_a_note_on_steps_of_several_levels_names_each_level():
    """Steps of two levels at one rpm inside a band (or past the tip-Mach limit): the note
    names both levels, not the first step's alone (it said "level takeoff (1700 rpm) ...
    at step(s) 1-11, 36-41" where steps 2-11 flew the climb level and 39-41 go-around)."""
    m = _mission()
    lv = parse_levels("takeoff=1700,climb=2300,cruise=2000,descent=1700")
    out = evaluate_fixed(Baseline("levels", "levels", levels=lv), m, schedule_propeller(),
                         schedule_rotor(), LIMITS, [Band(1650.0, 1750.0)])
    note = next(n for n in out.notes if "no-go band" in n)
    assert note.startswith("levels takeoff (1700 rpm), descent (1700 rpm) lie inside the "
                           "no-go band 1650-1750 rpm at step(s) 1, 4-5"), note
