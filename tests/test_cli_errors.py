"""Exit codes of the CLI: a user mistake is one ``propsched: error:`` line and exit 2; any other
exception is a bug in propsched, reported as an internal error with the exception, its message
and where it was raised, exit 1 (never 2), the full traceback with PROPSCHED_DEBUG=1."""

from pathlib import Path

import pytest

from propsched.commands import analyze
from propsched.commands.main import DEBUG_ENV, main
from propsched.schedule import run as schedule_run

DATA = Path(__file__).resolve().parent / "data" / "schedule"
REFERENCE = str(Path(__file__).resolve().parents[1] / "missions" / "reference_103.csv")
MISSION = """step,phase,altitude_m,velocity_mps,thrust_N
1,takeoff,0,47.3,11137.3
2,climb,600,75,7000
3,cruise,3048,114.15,3300
"""


def _raise_index_error(*args, **kwargs):
    raise IndexError("injected fault: index 7 is out of bounds")


def test_bug_in_a_command_is_an_internal_error_exit_1(monkeypatch, capsys):
    monkeypatch.delenv(DEBUG_ENV, raising=False)
    monkeypatch.setattr(analyze, "performance_table", _raise_index_error)
    code = main(["analyze", "--rpm", "2000", "--velocity", "50"])
    err = capsys.readouterr().err
    assert code == 1
    first = err.splitlines()[0]
    assert first.startswith("propsched: internal error (a bug in propsched, please report): "
                            "IndexError: injected fault: index 7 is out of bounds")
    # where it was raised: this file, the line of the raise above
    line = _raise_index_error.__code__.co_firstlineno + 1
    assert f"{__file__}:{line} in _raise_index_error" in first
    assert "propsched: error:" not in err and "Traceback" not in err
    assert f"{DEBUG_ENV}=1" in err


def test_debug_variable_prints_the_full_traceback(monkeypatch, capsys):
    monkeypatch.setenv(DEBUG_ENV, "1")
    monkeypatch.setattr(analyze, "performance_table", _raise_index_error)
    assert main(["analyze", "--rpm", "2000", "--velocity", "50"]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err
    assert "IndexError: injected fault" in err.splitlines()[-1]


def test_bug_deep_in_the_schedule_is_not_dressed_as_a_user_error(tmp_path, monkeypatch, capsys):
    # a fault in the library below the command (the exact-BEM polish of the NLP result)
    monkeypatch.delenv(DEBUG_ENV, raising=False)
    monkeypatch.setattr(schedule_run.exact_polish, "polish", _raise_index_error)
    mission = tmp_path / "m.csv"
    mission.write_text(MISSION)
    out = tmp_path / "out"
    code = main(["schedule", str(mission), "--propeller", str(DATA / "test_propeller.json"),
                 "--nogo", "none", "--mode", "multi", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and "internal error" in err and "IndexError: injected fault" in err
    assert not out.exists()  # nothing written before the fault


@pytest.mark.parametrize("argv, text", [
    (["schedule", "missing.csv"], "mission file not found: missing.csv"),
    (["analyze", "missing.json", "--rpm", "2000", "--velocity", "50"], "missing.json"),
    (["schedule", REFERENCE, "--rpm-min", "-5"],
     "--rpm-min must be positive"),
    # the degrees went through radians: '59.99999999999999..10.0 deg' before
    (["analyze", "--rpm", "2000", "--velocity", "50", "--thrust-N", "1000",
      "--beta75-min-deg", "60", "--beta75-max-deg", "10"],
     "--beta75-min-deg/--beta75-max-deg 60..10 deg must be finite and increasing"),
])
def test_user_mistakes_stay_one_line_exit_2(argv, text, capsys):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("propsched: error: ") and text in err
    assert err.count("\n") == 1


SHADOW = "root:*:19000:0:99999:7:::\ndaemon:$6$abcdefgh$ijklmnop:19000:0:99999:7:::\n"


def _propeller_naming(tmp_path, polar_csv):
    import json

    props = Path(__file__).resolve().parent / "data" / "props"
    doc = json.loads((props / "apc_10x5.json").read_text())
    for st in doc["stations"]:
        st["polar_csv"] = polar_csv
    path = tmp_path / "crafted.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("name", ["shadow", "shadow.csv"])
def test_messages_never_quote_an_arbitrary_file(tmp_path, capsys, name):
    """Issue 25 case 7: a propeller whose polar_csv names a password file (no CSV name, or
    a CSV name over other contents) gets one line that quotes nothing of that file."""
    secret = tmp_path / name
    secret.write_text(SHADOW)
    prop = _propeller_naming(tmp_path, str(secret))
    code = main(["analyze", str(prop), "--rpm", "5000", "--velocity", "5"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    for word in ("root", "daemon", "$6$", "19000"):
        assert word not in err.replace(str(tmp_path), ""), err


def test_path_fields_are_relative_to_the_file_naming_them(tmp_path, monkeypatch, capsys):
    """polar_csv "p.csv" is the p.csv beside the propeller JSON, wherever the run starts."""
    import shutil

    props = Path(__file__).resolve().parent / "data" / "props"
    folder = tmp_path / "a" / "b"
    folder.mkdir(parents=True)
    shutil.copy(props / "naca4412_re5e4.csv", folder / "p.csv")
    prop = _propeller_naming(folder, "p.csv")
    elsewhere = tmp_path / "c"
    elsewhere.mkdir()
    (elsewhere / "p.csv").write_text("not,a,polar\n")  # the cwd's p.csv is not read
    monkeypatch.chdir(elsewhere)
    assert main(["analyze", str(prop), "--rpm", "5000", "--velocity", "5"]) == 0


def test_a_delimiter_hint_still_quotes_column_names(tmp_path, capsys):
    polar = tmp_path / "p.csv"
    polar.write_text("alpha_deg;cl;cd\n0;0.1;0.01\n")
    prop = _propeller_naming(tmp_path, str(polar))
    assert main(["analyze", str(prop), "--rpm", "5000", "--velocity", "5"]) == 2
    assert "found 'alpha_deg;cl;cd' (one column" in capsys.readouterr().err


def test_an_unwritable_plot_is_refused_before_the_work(tmp_path, capsys, monkeypatch):
    def forbidden(*a, **k):
        raise AssertionError("work started before --plot was checked")

    monkeypatch.setattr(analyze, "performance_table", forbidden)
    link = tmp_path / "L"
    link.symlink_to(tmp_path / "nowhere")
    for plot in (tmp_path, link / "p.png"):
        code = main(["analyze", "--rpm", "2000", "--velocity", "50", "--plot", str(plot)])
        err = capsys.readouterr().err
        assert code == 2 and err.startswith("propsched: error: --plot") and err.count("\n") == 1


def test_an_input_warning_is_one_line_and_the_run_goes_on(tmp_path, capsys):
    """A mission with a column the format does not know was refused (exit 2) before; now it
    is flown, and the warning is one ``propsched: warning:`` line (not Python's
    ``file:line: UserWarning`` with the source line of the call)."""
    mission = tmp_path / "m.csv"
    mission.write_text("step,phase,altitude_m,velocity_mps,thrust_N,notes\n"
                       "1,cruise,1000,60,1200,level\n")
    out = tmp_path / "out"
    code = main(["schedule", str(mission), "--propeller", str(DATA / "test_propeller.json"),
                 "--nogo", "none", "--mode", "multi", "--plots", "none", "--no-diagnostics",
                 "--out", str(out)])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert code == 0 and (out / "schedule_multi.csv").is_file()
    assert err == [f"propsched: warning: {mission}: column(s) 'notes' ignored (a mission CSV "
                   "reads step, phase, altitude_m, velocity_mps, thrust_N, duration_s, "
                   "rpm_level, rpm)"]
