"""Hostile Python-API values (inf, nan, negative, wrong type) give one clear UserError that
names the parameter at fault in the library's vocabulary, and the CLI's restatement names
its flag (issue 24 item 5). Before, ``Limits(tip_mach_max=inf)`` said "--rpm-min must be
positive" and ``campbell(orders=[])``, ``analyze(rpm="x")`` or ``campbell(margin="x")`` raised
raw ValueError/TypeError tracebacks.

Every case fails before any physics runs (argument checks), so the file costs ~5 s."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import propsched.api as api
from propsched.commands.flags import FLAGS, in_cli_terms, restate
from propsched.errors import UserError
from propsched.schedule.limits import LIMIT_PARAMETERS, Limits

MISSION = "missions/reference_103.csv"
INF, NAN = math.inf, math.nan


def _check(call, parameter: str):
    """``call()`` raises a UserError whose first parameter is ``parameter``, named in its
    message, with no CLI flag in it; the CLI's restatement names the flag instead."""
    with pytest.raises(UserError) as info:
        call()
    exc = info.value
    text = str(exc)
    assert exc.parameter == parameter, (exc.parameters, text)
    assert parameter in text and "--" not in text, text
    cli = str(in_cli_terms(exc))
    assert FLAGS[parameter] in cli, cli
    assert type(in_cli_terms(exc)) is type(exc)  # the class and fields survive
    return exc


LIMITS = [
    ({"tip_mach_max": INF}, "tip_mach_max"),
    ({"tip_mach_max": NAN}, "tip_mach_max"),
    ({"tip_mach_max": 2.0}, "tip_mach_max"),
    ({"rpm_max": NAN}, "rpm_max"),
    ({"rpm_max": -INF}, "rpm_max"),
    ({"rpm_min": -100.0}, "rpm_min"),
    ({"rpm_min": "900"}, "rpm_min"),
    ({"rpm_min": True}, "rpm_min"),  # a bool is not a number of rpm
    ({"rpm_min": None}, "rpm_min"),
    ({"rpm_min": 3500.0}, "rpm_max"),  # above the default rpm_max: rpm_max must exceed it
    ({"beta75_min_rad": NAN}, "beta75_min_rad"),
    ({"beta75_max_rad": 2.0}, "beta75_min_rad"),  # beyond +-89 deg
    ({"max_rpm_step": -1.0}, "max_rpm_step"),
    ({"max_rpm_step": INF}, "max_rpm_step"),
    ({"max_pitch_step_rad": 0.0}, "max_pitch_step_rad"),
    ({"max_pitch_step_rad": [0.1]}, "max_pitch_step_rad"),
]


@pytest.mark.parametrize(("kw", "parameter"), LIMITS)
def test_limits_name_the_parameter(kw, parameter):
    exc = _check(lambda: Limits(**kw), parameter)
    assert set(exc.parameters) <= set(LIMIT_PARAMETERS)


def test_limits_errors_keep_the_value():
    with pytest.raises(UserError) as info:
        Limits(tip_mach_max=INF)
    assert info.value.value == INF and info.value.fix is None


ANALYZE = [
    ({"rpm": NAN, "velocity_mps": 50, "beta75_deg": 30}, "rpm"),
    ({"rpm": -1, "velocity_mps": 50, "beta75_deg": 30}, "rpm"),
    ({"rpm": "fast", "velocity_mps": 50, "beta75_deg": 30}, "rpm"),
    ({"rpm": None, "velocity_mps": 50, "beta75_deg": 30}, "rpm"),
    ({"rpm": 2000, "velocity_mps": INF, "beta75_deg": 30}, "velocity_mps"),
    ({"rpm": 2000, "velocity_mps": [50, "x"], "beta75_deg": 30}, "velocity_mps"),
    ({"rpm": 2000, "J": -1.0, "beta75_deg": 30}, "J"),
    ({"rpm": 2000, "velocity_mps": 50, "J": 0.5, "beta75_deg": 30}, "velocity_mps"),
    ({"rpm": 2000, "velocity_mps": 50, "beta75_deg": NAN}, "beta75_deg"),
    ({"rpm": 2000, "velocity_mps": 50, "beta75_deg": 95.0}, "beta75_deg"),
    ({"rpm": 2000, "velocity_mps": 50, "pitch_offset_deg": INF}, "pitch_offset_deg"),
    ({"rpm": 2000, "velocity_mps": 50, "beta75_deg": 30, "thrust_N": 1000},
     "beta75_deg"),  # two blade settings
    ({"rpm": 2000, "velocity_mps": 50, "thrust_N": INF}, "thrust_N"),
    ({"rpm": 2000, "velocity_mps": 50, "thrust_N": -5.0}, "thrust_N"),
    ({"rpm": 2000, "velocity_mps": 50, "thrust_N": "much"}, "thrust_N"),
    ({"rpm": 2000, "velocity_mps": 50, "beta75_deg": 30, "altitude_m": "high"},
     "altitude_m"),
    ({"rpm": 2000, "velocity_mps": 50, "thrust_N": 1000, "beta75_range_deg": (NAN, 60)},
     "beta75_range_deg"),
    ({"rpm": 2000, "velocity_mps": 50, "thrust_N": 1000, "beta75_range_deg": (60, 10)},
     "beta75_range_deg"),
]


@pytest.mark.parametrize(("kw", "parameter"), ANALYZE)
def test_analyze_point_names_the_parameter(kw, parameter):
    _check(lambda: api.analyze_point(**kw), parameter)


def test_analyze_names_the_parameter_of_a_sweep():
    _check(lambda: api.analyze(rpm=[2000, NAN], velocity_mps=[0, 50], beta75_deg=30), "rpm")
    _check(lambda: api.analyze(rpm=[2000], velocity_mps=[0, -50], beta75_deg=30),
           "velocity_mps")


CAMPBELL = [
    ({"margin": NAN}, "margin"),
    ({"margin": 1.5}, "margin"),
    ({"margin": "2%"}, "margin"),
    ({"rpm_max": INF}, "rpm_max"),
    ({"rpm_max": "fast"}, "rpm_max"),
    ({"rpm_step": NAN}, "rpm_step"),
    ({"rpm_step": -100.0}, "rpm_step"),
    ({"rpm_step": 1e-6}, "rpm_step"),  # millions of sweep points
    ({"orders": []}, "orders"),
    ({"orders": [-1, 2]}, "orders"),
    ({"orders": [1.5]}, "orders"),
    ({"orders": "1,x"}, "orders"),
    ({"orders": "0"}, "orders"),
    ({"operating_range": (NAN, 1000)}, "operating_range"),
    ({"operating_range": (1000, 500)}, "operating_range"),
    ({"operating_range": "most"}, "operating_range"),
    ({"operating_range": ["a", "b"]}, "operating_range"),
]


@pytest.mark.parametrize(("kw", "parameter"), CAMPBELL)
def test_campbell_names_the_parameter(kw, parameter):
    _check(lambda: api.campbell(**kw), parameter)


def test_campbell_modes_must_be_a_whole_number_in_range():
    """Checked when the mesh is known (before the sweep: ~0.5 s each)."""
    _check(lambda: api.campbell(modes=0), "modes")
    _check(lambda: api.campbell(modes=1.5), "modes")


DESIGN = [
    ({"seeds": 0}, "seeds"),
    ({"pop": "many"}, "pop"),
    ({"pop": 2}, "pop"),
    ({"gen": 1.5}, "gen"),
    ({"gen": NAN}, "gen"),
    ({"workers": 0}, "workers"),
    ({"seed": -1}, "seed"),
    ({"seed": True}, "seed"),
    ({"algorithms": []}, "algorithms"),
    ({"algorithms": ["nsga3"]}, "algorithms"),
    ({"pick": "first"}, "pick"),
]


@pytest.mark.parametrize(("kw", "parameter"), DESIGN)
def test_design_propeller_names_the_parameter(kw, parameter, tmp_path):
    _check(lambda: api.design_propeller(out=tmp_path, **kw), parameter)


SCHEDULE = [
    ({"rpm_range": (800, INF)}, "rpm_max"),
    ({"rpm_range": (NAN, 2000)}, "rpm_min"),
    ({"rpm_range": (2000, 800)}, "rpm_max"),
    ({"rpm_range": (800, 1000, 2000)}, "rpm_range"),
    ({"tip_mach_max": NAN}, "tip_mach_max"),
    ({"tip_mach_max": "0.8"}, "tip_mach_max"),
    ({"beta75_range_deg": (NAN, 60)}, "beta75_min_rad"),
    ({"mode": "fastest"}, "mode"),
    ({"bands": 5}, "bands"),
    ({"levels": "climb=-5"}, "levels"),
    ({"levels": "climb=90%", "reference_rpm": NAN}, "reference_rpm"),
    ({"levels": "climb=90%", "reference_rpm": -2000.0}, "reference_rpm"),
    ({"baselines": ["fixed"]}, "baselines"),
]


@pytest.mark.parametrize(("kw", "parameter"), SCHEDULE)
def test_schedule_mission_names_the_parameter(kw, parameter):
    kw = {"bands": "none", **kw}
    _check(lambda: api.schedule_mission(MISSION, **kw), parameter)


def test_restated_texts_keep_paths_quotes_and_longer_names():
    """The CLI's restatement replaces whole parameter names only: not inside a path or a
    file name, not inside quotes, not a longer name that starts with one."""
    exc = UserError("out runs/out/x: out.csv exists; rpm_min/rpm_max, rpm_min_hint and "
                    "'# blades = N' or blades N", parameters=("out", "rpm_min", "rpm_max",
                                                              "blades"))
    assert str(in_cli_terms(exc)) == ("--out runs/out/x: out.csv exists; --rpm-min/--rpm-max, "
                                      "rpm_min_hint and '# blades = N' or --blades N")
    assert restate("rpm at rpm_max 3000 (tip_mach_max)") == \
        "rpm at --rpm-max 3000 (--tip-mach-max)"


def test_a_mission_file_error_carries_its_file_row_and_column(tmp_path):
    """A bad value in a user file: the message names file, line and column, and so do the
    error's fields (for a program handling the error)."""
    lines = Path(MISSION).read_text().splitlines()
    header = next(k for k, line in enumerate(lines) if not line.startswith("#"))
    cells = lines[header + 2].split(",")
    column = lines[header].split(",").index("thrust_N")
    cells[column] = "lots"
    lines[header + 2] = ",".join(cells)
    bad = tmp_path / "mission.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(UserError) as info:
        api.load_mission(bad)
    exc = info.value
    assert (exc.file, exc.row, exc.column) == (str(bad), header + 3, "thrust_N")
    assert str(exc).startswith(f"{bad}, line {header + 3}, column thrust_N: 'lots'")


def test_the_fields_survive_pickling():
    """A batch job's error crosses a process boundary (commands/forked.py) with its fields."""
    import pickle

    exc = UserError("rpm_min must be positive", parameters=("rpm_min",), value=-1.0,
                    file="m.csv", row=3, column="rpm")
    back = pickle.loads(pickle.dumps(exc))
    assert (str(back), back.parameters, back.value, back.file, back.row, back.column) == \
        ("rpm_min must be positive", ("rpm_min",), -1.0, "m.csv", 3, "rpm")
