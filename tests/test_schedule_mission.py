"""Mission CSV format: the bundled missions load, malformed files get one clear line naming
the row and column, phases map to the 3-speed levels as documented in missions/README.md."""

from pathlib import Path

import numpy as np
import pytest

from propsched.errors import UserError
from propsched.schedule.mission import (
    DEFAULT_STEP_S,
    LEVELS,
    level_for_phase,
    load_mission,
    mission_from_arrays,
)

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def _write(tmp_path, text, name="m.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_reference_mission_reconstructs_the_papers_known_points():
    m = load_mission(MISSIONS / "reference_103.csv")
    assert m.n_steps == 103
    assert not m.has_duration and np.all(m.duration_s == DEFAULT_STEP_S)
    phases = {1: "takeoff", 2: "climb", 22: "climb", 23: "cruise", 37: "cruise", 38: "descent",
              58: "descent", 59: "second_climb", 79: "second_climb", 80: "second_descent",
              100: "second_descent", 101: "hold", 103: "hold"}
    for step, phase in phases.items():
        assert m.phase[step - 1] == phase
    # Table 2 / Table 4 known points (velocity m/s, thrust N per engine, altitude m)
    known = {1: (47.30, 11137.3, 0.0), 22: (114.15, 3530.0, 3048.0), 42: (100.21, 1417.0, 700.0),
             52: (74.53, 1445.9, 370.0), 53: (72.03, 1555.3, 340.0), 93: (74.53, 1467.9, 420.0),
             94: (71.40, 1567.1, 380.0)}
    for step, (v, t, h) in known.items():
        assert m.velocity_mps[step - 1] == pytest.approx(v, abs=0.005)
        assert m.thrust_N[step - 1] == pytest.approx(t, abs=0.05)
        assert m.altitude_m[step - 1] == pytest.approx(h, abs=0.05)
    assert np.all(m.altitude_m[22:37] == 3048.0)  # cruise at 3 048 m, Mach 0.35
    assert np.all(m.velocity_mps[22:37] == pytest.approx(114.15))


def test_other_bundled_mission_has_durations_and_differs():
    m = load_mission(MISSIONS / "regional_hop_44.csv")
    assert m.has_duration and m.n_steps == 44
    assert len(set(m.duration_s)) > 1
    assert set(m.rpm_level) == set(LEVELS)


def test_phase_mapping_to_three_speed_levels():
    assert level_for_phase("takeoff") == "climb"
    assert level_for_phase("second_climb") == "climb"
    assert level_for_phase("cruise") == "cruise"
    assert level_for_phase("second_descent") == "descent"
    assert level_for_phase("hold") == "descent"
    assert level_for_phase("taxi") is None


def test_rpm_level_column_overrides_the_phase(tmp_path):
    p = _write(tmp_path, "step,phase,altitude_m,velocity_mps,thrust_N,rpm_level\n"
                         "1,taxi,0,40,9000,climb\n2,cruise,1000,90,3000,\n")
    m = load_mission(p)
    assert list(m.rpm_level) == ["climb", "cruise"]
    idx, used = m.level_index()
    assert used == ["climb", "cruise"] and list(idx) == [0, 1]


@pytest.mark.parametrize("text, expect", [
    ("step,phase,altitude_m,velocity_mps\n1,climb,0,50\n", "missing column(s) thrust_N"),
    ("step,phase,altitude_m,velocity_mps,thrust_N\n1,climb,0,50,abc\n",
     "line 2, column thrust_N"),
    ("step,phase,altitude_m,velocity_mps,thrust_N\n1,climb,0,50,100\n2,climb,0,-3,100\n",
     "line 3, column velocity_mps: must be positive"),
    ("step,phase,altitude_m,velocity_mps,thrust_N\n1,climb,0,50,100\n3,climb,0,50,100\n",
     "line 3, column step: expected step 2"),
    ("step,phase,altitude_m,velocity_mps,thrust_N\n1,climb,25000,50,100\n",
     "line 2, column altitude_m"),
    ("step,phase,altitude_m,velocity_mps,thrust_N\n1,taxi,0,50,100\n",
     "line 2, column phase: no rpm level known"),
    ("step,phase,altitude_m,velocity_mps,thrust_N,duration_s\n1,climb,0,50,100,0\n",
     "line 2, column duration_s"),
    ("step,phase,altitude_m,velocity_mps,thrust_N,duration\n1,climb,0,50,100,3\n",
     "column 'duration' is not a mission column; did you mean duration_s?"),
    ("step,phase,altitude_m,velocity_mps,thrust_N,RPM\n1,climb,0,50,100,3\n",
     "did you mean rpm?"),
    # the second thrust_N was called 'thrust_N.1', an unknown column, before
    ("step,phase,altitude_m,velocity_mps,thrust_N,thrust_N\n1,climb,0,50,100,100\n",
     "line 1: column 'thrust_N' given twice"),
    ("# a comment\nstep,phase,altitude_m,velocity_mps,thrust_N,thrust_N\n1,climb,0,50,100,100\n",
     "line 2: column 'thrust_N' given twice"),
    # one line with a field too many: named by its file line
    ("step,phase,altitude_m,velocity_mps,thrust_N\n1,climb,0,50,100\n2,climb,0,50,100,7\n",
     "line 3: 6 fields, the header has 5"),
    # every line (or the first) with a field too many: pandas took the steps for an index
    # and blamed the step column for the phase before; now the first such line is named
    ("step,phase,altitude_m,velocity_mps,thrust_N\n1,climb,0,50,100,\n",
     "line 2: 6 fields, the header has 5"),
    ("# a mission\nstep,phase,altitude_m,velocity_mps,thrust_N\n1,climb,0,50,100,7\n"
     "2,climb,0,50,100\n", "line 3: 6 fields, the header has 5"),
    # empty cells were reported as "nan is not a finite number"
    ("step,phase,altitude_m,velocity_mps,thrust_N\n1,climb,,50,100\n",
     "line 2, column altitude_m: empty; give a number"),
    ("step,phase,altitude_m,velocity_mps,thrust_N\n1,climb,0,50\n",
     "line 2, column thrust_N: empty"),
    ("step,phase,altitude_m,velocity_mps,thrust_N\n1,climb,nan,50,100\n",
     "line 2, column altitude_m: 'nan' is not a finite number"),
    ("", "empty file; a mission CSV needs a header line"),
    ("step,phase,altitude_m,velocity_mps,thrust_N\n", "no steps"),
    # comment and blank lines count: the message names the line an editor shows
    ("# a mission\n# two comment lines\nstep,phase,altitude_m,velocity_mps,thrust_N\n"
     "1,climb,0,50,100\n\n2,climb,0,-3,100\n", "line 6, column velocity_mps"),
])
def test_malformed_mission_names_line_and_column(tmp_path, text, expect):
    p = _write(tmp_path, text)
    with pytest.raises(UserError) as err:
        load_mission(p)
    msg = str(err.value)
    assert expect in msg
    assert "\n" not in msg and str(p) in msg


def test_a_mission_not_in_utf8_is_one_line_naming_the_encoding(tmp_path):
    """A Latin-1 export (a spreadsheet's plain "CSV") quoted the codec's message and asked
    for the columns before."""
    p = tmp_path / "m.csv"
    p.write_bytes("step,phase,altitude_m,velocity_mps,thrust_N\n1,mont\xe9e climb,0,50,100\n"
                  .encode("latin-1"))
    with pytest.raises(UserError, match=r"m\.csv: not UTF-8 text; save the mission CSV as "
                                        "UTF-8"):
        load_mission(p)


def test_an_extra_column_is_ignored_with_a_warning(tmp_path):
    """A column the format does not know (notes, a flight-data export's time_s) was refused
    before; now the mission loads as without it, with one warning naming the column."""
    from propsched.errors import InputWarning

    body = ["1,climb,0,50,100", "2,cruise,3000,110,3000"]
    plain = load_mission(_write(tmp_path, "step,phase,altitude_m,velocity_mps,thrust_N\n"
                                + "\n".join(body) + "\n", "plain.csv"))
    extra = _write(tmp_path, "step,phase,altitude_m,velocity_mps,thrust_N,notes,time_s\n"
                   + "".join(f"{b},flaps 10,{k}\n" for k, b in enumerate(body)), "extra.csv")
    with pytest.warns(InputWarning, match=r"extra\.csv: column\(s\) 'notes', 'time_s' ignored"):
        m = load_mission(extra)
    for field in ("altitude_m", "velocity_mps", "thrust_N", "duration_s", "phase", "rpm_level"):
        assert np.array_equal(getattr(m, field), getattr(plain, field)), field


def test_missing_mission_file(tmp_path):
    with pytest.raises(UserError, match="not found"):
        load_mission(tmp_path / "nope.csv")


def test_resample_keeps_flight_time_profile_and_phases():
    """Resampling to N equal steps keeps the total flight time, interpolates the profile
    linearly between step midpoints (a linear ramp stays exact) and keeps each new step's
    phase and level from the original step holding its midpoint."""
    from propsched.schedule.mission import resample

    m = mission_from_arrays([0.0, 100.0, 200.0, 300.0], 50.0, [4000.0, 3000.0, 2000.0, 1000.0],
                            phase=["climb", "climb", "cruise", "descent"], duration_s=10.0)
    r = resample(m, 8)
    assert r.n_steps == 8 and np.isclose(r.duration_s.sum(), 40.0)
    t = (np.arange(8) + 0.5) * 5.0
    assert np.allclose(r.altitude_m, np.clip(10.0 * (t - 5.0), 0.0, 300.0))
    assert list(r.phase) == ["climb"] * 4 + ["cruise"] * 2 + ["descent"] * 2
    assert list(r.rpm_level) == ["climb"] * 4 + ["cruise"] * 2 + ["descent"] * 2


def test_reference_header_marks_the_paper_mission(tmp_path):
    """Only a ``# reference: paper`` header line makes a mission the paper's."""
    body = "step,phase,altitude_m,velocity_mps,thrust_N\n1,climb,0,50,100\n"
    assert load_mission(_write(tmp_path, body)).reference is None
    marked = tmp_path / "marked.csv"
    marked.write_text("# my note: not a key\n# reference: paper\n" + body)
    assert load_mission(marked).reference == "paper"
    bundled = Path(__file__).resolve().parents[1] / "missions"
    assert load_mission(bundled / "reference_103.csv").reference == "paper"
    for other in ("regional_hop_44.csv", "atr72_class.csv", "velis_class.csv"):
        assert load_mission(bundled / other).reference is None, other
