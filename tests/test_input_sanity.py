"""Inputs checked for meaning (issue 25 cases 4, 5, 10): a polar database with negative drag,
NaN or broken files, a given rpm schedule in another step order, absurd blade counts, tip
masses and phase names are refused with one line and exit 2 before any work, never flown."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from propsched.cli import main
from propsched.errors import UserError
from propsched.polars import bundled_database_path

PAPER_AIRFOILS = ("fx74cl6140", "nplx", "naca653218", "m5")
MISSION = ("step,phase,altitude_m,velocity_mps,thrust_N\n1,takeoff,0,47.3,11137.3\n"
           "2,climb,600,75,7000\n3,cruise,3048,114.15,3300\n4,descent,1000,90,2000\n")
QUIET = ["--nogo", "none", "--plots", "none", "--no-diagnostics", "--mode", "multi"]


@pytest.fixture(autouse=True)
def fresh_polar_tables(monkeypatch):
    """Each test sees its own database: --polars sets $PROPSCHED_POLARS for the process
    (undone here), and the blended-table cache of propsched.geometry is not keyed by the
    database file (in one process; a CLI run starts empty)."""
    import propsched.geometry as geometry
    from propsched.polars import DATABASE_ENV

    # set first so that monkeypatch records it and removes what --polars sets
    monkeypatch.setenv(DATABASE_ENV, "")
    monkeypatch.delenv(DATABASE_ENV)
    geometry._POLAR_TABLES.clear()
    yield
    geometry._POLAR_TABLES.clear()


@pytest.fixture(scope="module")
def small_db():
    """The bundled database cut to the paper propeller's airfoils (a small valid file)."""
    with np.load(bundled_database_path(), allow_pickle=False) as z:
        db = {k: z[k] for k in z.files}
    keep = np.flatnonzero(np.isin(db["airfoil_names"], PAPER_AIRFOILS))
    rows = np.flatnonzero(np.isin(db["polar_airfoil"], keep))
    new_index = {int(old): k for k, old in enumerate(keep)}
    for key in [k for k in db if k.startswith("airfoil_")]:
        db[key] = db[key][keep]
    for key in ("cl", "cd", "confidence", "polar_re", "alpha_trusted_min", "alpha_trusted_max",
                "alpha_max_ld", "cl_max", "ld_max"):
        db[key] = db[key][rows]
    db["polar_airfoil"] = np.array([new_index[int(a)] for a in db["polar_airfoil"][rows]],
                                   dtype=np.int32)
    return db


def _save(path, arrays):
    np.savez(path, **arrays)
    return path


@pytest.fixture
def mission(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text(MISSION)
    return path


def _one_line_exit_2(code, capsys, *texts):
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert code == 2, (code, err)
    assert err.startswith("propsched: error: ") and "\n" not in err, err
    assert "Traceback" not in err and "warning" not in captured.out.lower(), captured
    for text in texts:
        assert text in err, err
    return err


def test_the_valid_small_database_schedules(tmp_path, small_db, mission):
    """The control case: the cut database flies the mission (so each refusal below is the
    defect's, not the cut's)."""
    db = _save(tmp_path / "ok.npz", small_db)
    assert main(["--polars", str(db), "schedule", str(mission), *QUIET,
                 "--out", str(tmp_path / "out")]) == 0


def test_negative_drag_database_is_refused(tmp_path, small_db, mission, capsys):
    """Issue 25 case 5: cd = -|cd| gave efficiencies above 1 and 31.12 instead of 34.31 kWh
    without a warning."""
    bad = dict(small_db, cd=-np.abs(small_db["cd"]))
    db = _save(tmp_path / "neg.npz", bad)
    out = tmp_path / "out"
    code = main(["--polars", str(db), "schedule", str(mission), *QUIET, "--out", str(out)])
    _one_line_exit_2(code, capsys, "cd is <= 0", "neg.npz")
    assert not out.exists()


def _bad_databases(small_db, tmp_path):
    """(label, file, expected text) of every kind of broken database file."""
    nan = dict(small_db, cl=np.full_like(small_db["cl"], np.nan),
               cd=np.full_like(small_db["cd"], np.nan))
    missing = {k: v for k, v in small_db.items() if k != "cd"}
    reversed_alpha = dict(small_db, alpha_deg=small_db["alpha_deg"][::-1].copy())
    wrong_shape = dict(small_db, cl=small_db["cl"][:, :10])
    text_cl = dict(small_db, cl=small_db["cl"].astype(str))
    out_of_list = dict(small_db, polar_airfoil=small_db["polar_airfoil"] + 99)
    good = _save(tmp_path / "good.npz", small_db)
    data = good.read_bytes()
    files = {
        "text": (b"alpha,cl,cd\n0,0.1,0.01\n", "not a readable .npz"),
        "empty": (b"", "not a readable .npz"),
        "truncated": (data[: len(data) // 2], "npz"),
        "pickled": (pickle.dumps({"cl": [1.0]}), "not a readable .npz"),
    }
    for label, (raw, text) in files.items():
        path = tmp_path / f"{label}.npz"
        path.write_bytes(raw)
        yield label, path, text
    obj = tmp_path / "object.npz"
    np.savez(obj, **dict(small_db, cl=np.array([object()] * 3, dtype=object)))
    yield "object array", obj, "'cl' unreadable"
    npy = tmp_path / "single.npz"
    with open(npy, "wb") as fh:
        np.save(fh, small_db["cl"])
    yield "single .npy", npy, "a single array"
    for label, arrays, text in (("all NaN", nan, "NaN"), ("missing cd", missing, "'cd' missing"),
                                ("alpha decreasing", reversed_alpha, "strictly increasing"),
                                ("wrong shape", wrong_shape, "shape"),
                                ("text cl", text_cl, "expected numbers"),
                                ("airfoil index", out_of_list, "not in airfoil_names")):
        yield label, _save(tmp_path / f"{label.replace(' ', '_')}.npz", arrays), text


def test_broken_database_files_are_one_line_exit_2(tmp_path, small_db, capsys):
    """Issue 25 case 10: text, empty, truncated, pickled, object-array, single-array,
    all-NaN, incomplete and misshapen databases (exit 1 before), each one line naming the
    file, no CasADi warning, nothing written."""
    n = 0
    for label, path, text in _bad_databases(small_db, tmp_path):
        out = tmp_path / f"perf_{n}.csv"
        code = main(["--polars", str(path), "analyze", "--rpm", "2000", "--velocity", "50",
                     "--out", str(out)])
        err = _one_line_exit_2(code, capsys, str(path))
        assert text in err, (label, err)
        # a file that is no archive (text, empty, a pickle) quoted numpy's "This file
        # contains pickled (object) data. If you trust the file ..." before
        said = err.replace(str(path), "")
        if label in ("text", "empty", "pickled"):
            assert "trust" not in said and "pickle" not in said, (label, err)
        assert not out.exists(), label
        n += 1
    assert n == 12


def test_an_all_nan_database_stops_before_the_nlp(tmp_path, small_db, mission, capsys):
    nan = dict(small_db, cl=np.full_like(small_db["cl"], np.nan))
    db = _save(tmp_path / "nan.npz", nan)
    code = main(["--polars", str(db), "schedule", str(mission), *QUIET,
                 "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert code == 2 and "NaN" in captured.err
    assert "casadi" not in (captured.out + captured.err).lower()


# ------------------------------------------------------------------ given rpm schedules


def _mission_obj(path):
    from propsched.schedule.mission import load_mission

    return load_mission(path)


def test_a_given_schedule_is_matched_by_step(tmp_path, mission):
    """Issue 25 case 4: rows 4, 3, 2, 1 are steps 4, 3, 2, 1, not 1..4 in file order."""
    from propsched.schedule.baselines import load_rpm_schedule

    given = tmp_path / "g.csv"
    given.write_text("step,rpm\n4,2400\n3,2300\n2,2200\n1,2100\n")
    assert list(load_rpm_schedule(given, _mission_obj(mission))) == [2100, 2200, 2300, 2400]


@pytest.mark.parametrize("rows, text", [
    ("1,2000\n2,2000\n3,2000\n7,2000\n", "steps not in the mission: 7"),
    ("1,2000\n2,2000\n2,2000\n4,2000\n", "step 2 given twice"),
    ("1,2000\n2,2000\n3,2000\n4.5,2000\n", "is not a step number"),
    ("1,2000\n2,2000\n3,2000\nx,2000\n", "is not a step number"),
])
def test_a_given_schedule_with_wrong_steps_is_refused(tmp_path, mission, capsys, rows, text):
    given = tmp_path / "g.csv"
    given.write_text("step,rpm\n" + rows)
    out = tmp_path / "out"
    code = main(["schedule", str(mission), *QUIET[:-2], "--baseline", f"given={given}",
                 "--out", str(out)])
    _one_line_exit_2(code, capsys, text, "g.csv")
    assert not out.exists()


@pytest.mark.parametrize("text, message", [
    # the second rpm column was ignored (read as 'rpm.1'): which one flew was a guess
    ("step,rpm,rpm\n1,2000,2100\n2,2000,2100\n3,2000,2100\n4,2000,2100\n",
     "line 1: column 'rpm' given twice; keep the one to fly"),
    # an empty cell was quoted as 'nan is not a positive rpm'
    ("step,rpm\n1,2000\n2,\n3,2000\n4,2000\n", "line 3, column rpm: empty is not a positive"),
])
def test_a_given_schedule_with_a_doubled_column_or_empty_cell(tmp_path, mission, text,
                                                              message):
    from propsched.schedule.baselines import load_rpm_schedule

    given = tmp_path / "g.csv"
    given.write_text(text)
    with pytest.raises(UserError, match=message):
        load_rpm_schedule(given, _mission_obj(mission))


def test_a_given_schedule_needs_a_step_column(tmp_path, mission):
    from propsched.schedule.baselines import load_rpm_schedule

    given = tmp_path / "g.csv"
    given.write_text("rpm\n2000\n2000\n2000\n2000\n")
    with pytest.raises(UserError, match="no step column"):
        load_rpm_schedule(given, _mission_obj(mission))


# ------------------------------------------------------------------ structure inputs

SECTIONS = ("span_m,mass_per_length_kgpm,EI_flap_Nm2,EI_edge_Nm2,twist_deg\n"
            "0.2,9.5,3.1e4,1.2e6,52\n0.5,5.0,1.0e4,5.0e5,30\n0.9,2.0,2.0e3,1.0e5,15\n")


@pytest.mark.parametrize("header, text", [
    ("# blades = 1000000000\n", "blades"),
    ("# blades = 0\n", "blades"),
    ("# tip_mass_kg = 1e308\n", "tip mass"),
])
def test_absurd_section_headers_are_refused(tmp_path, capsys, header, text):
    path = tmp_path / "s.csv"
    path.write_text(header + SECTIONS)
    out = tmp_path / "out"
    code = main(["campbell", "--sections", str(path), "--plots", "none", "--out", str(out)])
    _one_line_exit_2(code, capsys, text, "s.csv")
    assert not out.exists()


def test_a_sections_csv_with_a_bom_keeps_its_header(tmp_path):
    """Saved with a BOM (Excel's CSV UTF-8), the '# blades = 8' line before the columns was
    not read (the BOM hid its '#'): campbell then refused orders B, 2B for want of a blade
    count."""
    from propsched.structure.stations import read_sections_csv

    text = "# blades = 8\n# hub_radius_m = 0.15\n" + SECTIONS
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    plain.write_text(text)
    bom.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    a, b = read_sections_csv(plain), read_sections_csv(bom)
    assert b.blades == a.blades == 8 and b.hub_radius_m == a.hub_radius_m == 0.15
    assert np.array_equal(b.r_m, a.r_m) and np.array_equal(b.EI_flap_Nm2, a.EI_flap_Nm2)


@pytest.mark.parametrize("columns, extra, text", [
    # a misspelt optional column silently dropped torsion before
    (",GJ_Nm", ",1e3", "column 'GJ_Nm' is not a section-property column; did you mean GJ_Nm2?"),
    # the second EI_edge_Nm2 was read as an ignored 'EI_edge_Nm2.1' before
    (",EI_edge_Nm2", ",1e5", "column 'EI_edge_Nm2' given twice; keep one"),
])
def test_a_misspelt_or_doubled_sections_column_is_refused(tmp_path, columns, extra, text):
    from propsched.structure.stations import read_sections_csv

    head, *rows = SECTIONS.splitlines()
    path = tmp_path / "s.csv"
    path.write_text("\n".join([head + columns] + [r + extra for r in rows]) + "\n")
    with pytest.raises(UserError, match=text):
        read_sections_csv(path)


@pytest.mark.parametrize("extra, text", [
    # the first data line one field longer: pandas took span_m for an index and the
    # message was "row 2, column twist_deg: nan is not a finite number" before
    ({0: ",7"}, "s.csv, line 3: 6 fields, the header has 5; remove the extra commas"),
    # every line longer (a trailing comma): "row 2, column span_m: ... strictly increasing"
    ({0: ",", 1: ",", 2: ","}, "s.csv, line 3: 6 fields, the header has 5"),
    # a later line: the tokenizer's own text before
    ({2: ",7"}, "s.csv, line 5: 6 fields, the header has 5; remove the extra commas"),
])
def test_a_sections_line_with_a_field_too_many_is_named(tmp_path, capsys, extra, text):
    """The same check as the mission CSV's (io.csv_field_count_error), lines counted as an
    editor shows them (the comment line is line 1)."""
    head, *rows = SECTIONS.splitlines()
    rows = [r + extra.get(k, "") for k, r in enumerate(rows)]
    path = tmp_path / "s.csv"
    path.write_text("\n".join(["# blades = 4", head, *rows]) + "\n")
    code = main(["campbell", "--sections", str(path), "--plots", "none",
                 "--out", str(tmp_path / "out")])
    _one_line_exit_2(code, capsys, text)


def test_a_bad_sections_value_names_the_file_line(tmp_path):
    """Numbered as the mission CSV's lines (comment and blank lines counted), not as data
    rows ("row 2" before)."""
    from propsched.structure.stations import read_sections_csv

    head, *rows = SECTIONS.splitlines()
    rows[1] = rows[1].replace("5.0,", "-5.0,", 1)
    path = tmp_path / "s.csv"
    path.write_text("\n".join(["# blades = 4", head, rows[0], "", *rows[1:]]) + "\n")
    with pytest.raises(UserError, match=r"s\.csv, line 5, column mass_per_length_kgpm: must "
                                        "be positive"):
        read_sections_csv(path)


def test_an_unknown_sections_column_is_ignored_with_a_warning(tmp_path):
    from propsched.errors import InputWarning
    from propsched.structure.stations import read_sections_csv

    head, *rows = SECTIONS.splitlines()
    path = tmp_path / "s.csv"
    path.write_text("\n".join([head + ",notes"] + [r + ",scan" for r in rows]) + "\n")
    with pytest.warns(InputWarning, match=r"s\.csv: column\(s\) 'notes' ignored"):
        read_sections_csv(path)


def test_a_non_utf8_sections_csv_is_one_line(tmp_path, capsys):
    path = tmp_path / "s.csv"
    path.write_bytes(b"# name = bl\xe4de\xff\n" + SECTIONS.encode())
    code = main(["campbell", "--sections", str(path), "--plots", "none",
                 "--out", str(tmp_path / "out")])
    _one_line_exit_2(code, capsys, "UTF-8", "s.csv")


@pytest.mark.parametrize("option", [["--tip-mass-kg", "1e308"],
                                    ["--tip-mass-kg", "1", "--tip-inertia-kgm2", "1e300,0,0"]])
def test_campbell_absurd_tip_mass_is_exit_2(tmp_path, capsys, option):
    out = tmp_path / "out"
    code = main(["campbell", "--plots", "none", *option, "--out", str(out)])
    _one_line_exit_2(code, capsys, "tip")
    assert not out.exists()


# ------------------------------------------------------------------ sizes and labels


def test_a_huge_phase_name_is_refused_before_any_work(tmp_path, capsys):
    path = tmp_path / "m.csv"
    path.write_text(MISSION.replace("cruise", "cruise" + "x" * 1_000_000))
    code = main(["schedule", str(path), *QUIET, "--out", str(tmp_path / "out")])
    err = _one_line_exit_2(code, capsys, "at most 64")
    assert len(err) < 400


def test_a_refused_huge_array_is_not_echoed(tmp_path, capsys):
    import json
    from pathlib import Path

    doc = json.loads((Path(__file__).parent / "data" / "props" / "apc_10x5.json").read_text())
    doc["diameter_m"] = [0.25] * 100_000
    path = tmp_path / "p.json"
    path.write_text(json.dumps(doc))
    code = main(["analyze", str(path), "--rpm", "5000", "--velocity", "5"])
    err = _one_line_exit_2(code, capsys, "diameter_m")
    assert len(err) < 400


@pytest.mark.parametrize("text, what", [
    ("a = " + "[" * 5000 + "]" * 5000 + "\n", "nested"),
    ("a = " + "{b = " * 3000 + "1" + "}" * 3000 + "\n", "nested"),
    ("[propeller]\nblades = " + "9" * 400 + "\n", "digits"),
    ("name = '" + "x" * 10_000 + "'\n", "characters"),
])
def test_hostile_requirements_toml_is_one_line(tmp_path, capsys, text, what):
    path = tmp_path / "r.toml"
    path.write_text(text)
    out = tmp_path / "out"
    code = main(["design", "--requirements", str(path), "--pop", "4", "--gen", "1",
                 "--seeds", "1", "--algorithms", "nsga2", "--plots", "none",
                 "--out", str(out)])
    _one_line_exit_2(code, capsys, what, "r.toml")
    assert not out.exists()


def test_a_huge_requirements_toml_is_refused_unread(tmp_path, capsys, monkeypatch):
    import tomllib

    def forbidden(*a, **k):
        raise AssertionError("parsed a file above the size limit")

    monkeypatch.setattr(tomllib, "loads", forbidden)
    path = tmp_path / "r.toml"
    path.write_text("# " + "x" * 2_000_000 + "\n")
    code = main(["design", "--requirements", str(path), "--plots", "none",
                 "--out", str(tmp_path / "out")])
    _one_line_exit_2(code, capsys, "limit", "r.toml")


def test_toml_files_with_a_bom_or_crlf_read_as_without(tmp_path):
    """A requirements or powertrain TOML saved with a BOM (Windows Notepad) was refused:
    'not valid TOML (Invalid statement (at line 1, column 1))'."""
    from propsched.design.requirements import PAPER_REQUIREMENTS_FILE, load_requirements
    from propsched.powertrain.files import load_powertrain

    text = PAPER_REQUIREMENTS_FILE.read_text()
    plain, bom = tmp_path / "plain.toml", tmp_path / "bom.toml"
    plain.write_text(text)
    bom.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    assert load_requirements(bom).points == load_requirements(plain).points
    bundled = PAPER_REQUIREMENTS_FILE.parents[1] / "powertrain"
    pt = tmp_path / "pt.toml"
    pt.write_bytes(b"\xef\xbb\xbf" + (bundled / "e811_class.toml").read_bytes())
    assert load_powertrain(pt).name == load_powertrain(bundled / "e811_class.toml").name


def test_excerpts_are_short_and_printable():
    from propsched.io.validate import excerpt

    assert excerpt("abc") == "'abc'"
    assert excerpt("x" * 1000) == repr("x" * 32 + "...")
    assert excerpt("root:\x00\x1b[31m") == repr("root:??[31m")
    assert excerpt([1] * 100_000) == "a list of 100000 values"
    assert excerpt(10**400) == "a number of 401 characters"
    assert excerpt(2.5) == "2.5"


@pytest.mark.parametrize("text, what", [
    ("a = " + "[" * 5000 + "]" * 5000 + "\n", "nested"),
    ("[powertrain]\nname = 'x'\ntype = 'electric'\nrated_kW = " + "9" * 400 + "\n", "digits"),
])
def test_hostile_powertrain_toml_is_one_line(tmp_path, mission, capsys, text, what):
    path = tmp_path / "pt.toml"
    path.write_text(text)
    code = main(["schedule", str(mission), *QUIET, "--powertrain", str(path),
                 "--out", str(tmp_path / "out")])
    _one_line_exit_2(code, capsys, what, "pt.toml")


def test_names_that_are_printed_hold_no_control_characters(tmp_path, capsys):
    """A propeller, blade or phase name is printed: a terminal escape sequence in it is
    refused (it would drive the user's terminal)."""
    import json
    from pathlib import Path

    doc = json.loads((Path(__file__).parent / "data" / "props" / "apc_10x5.json").read_text())
    doc["name"] = "prop\x1b]0;owned\x07"
    for st in doc["stations"]:
        st["polar_csv"] = str(Path(__file__).parent / "data" / "props" / st["polar_csv"])
    prop = tmp_path / "p.json"
    prop.write_text(json.dumps(doc))
    code = main(["analyze", str(prop), "--rpm", "5000", "--velocity", "5"])
    assert "\x1b" not in _one_line_exit_2(code, capsys, "printable")
    sections = tmp_path / "s.csv"
    sections.write_text("# name = bl\x1b[2Jade\n" + SECTIONS)
    code = main(["campbell", "--sections", str(sections), "--plots", "none",
                 "--out", str(tmp_path / "out")])
    assert "\x1b" not in _one_line_exit_2(code, capsys, "printable")
    mission = tmp_path / "m.csv"
    mission.write_text(MISSION.replace("cruise", "cru\x1b[31mise"))
    code = main(["schedule", str(mission), *QUIET, "--out", str(tmp_path / "o")])
    assert "\x1b" not in _one_line_exit_2(code, capsys, "control characters")


def test_a_broken_database_is_not_blamed_on_a_propeller_station(tmp_path, capsys):
    """The message of a station's unknown airfoil names the propeller file and station; a
    database that cannot be read at all is not the station's fault and keeps its own
    message."""
    bad = tmp_path / "db.npz"
    bad.write_text("alpha,cl,cd\n")
    code = main(["--polars", str(bad), "analyze", "--rpm", "2000", "--velocity", "50"])
    err = _one_line_exit_2(code, capsys, str(bad))
    assert err.startswith(f"propsched: error: {bad}: not a readable .npz"), err
