"""Fuzzed user input: every corrupted file ends in one clear error line, exit code 2, no
traceback and no output file."""

import json
import random
from pathlib import Path

import pytest
from fuzz_inputs import bad_option_cases, corrupt_mission, corrupt_propeller

from propsched.cli import main

PROPS = Path(__file__).parent / "data" / "props"
N_PROPELLER_CASES = 600
N_MISSION_CASES = 600
MISSION = Path(__file__).parents[1] / "missions" / "reference_103.csv"


@pytest.fixture
def valid_propeller(tmp_path):
    doc = json.loads((PROPS / "apc_10x5.json").read_text())
    for st in doc["stations"]:
        st["polar_csv"] = str(PROPS / st["polar_csv"])
    return doc


def _assert_clean_failure(code, capsys, out_file, label):
    err = capsys.readouterr().err
    assert code == 2, f"{label}: exit {code}, stderr {err!r}"
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("propsched: error: "), f"{label}: {err!r}"
    assert "Traceback" not in err
    assert not out_file.exists(), label


def test_corrupted_propeller_json_fails_cleanly(tmp_path, capsys, valid_propeller):
    rng = random.Random(20261212)
    out = tmp_path / "perf.csv"
    for i in range(N_PROPELLER_CASES):
        data = corrupt_propeller(valid_propeller, rng)
        path = tmp_path / f"case_{i}.json"
        path.write_bytes(data)
        code = main(["analyze", str(path), "--rpm", "5400", "--velocity", "5",
                     "--out", str(out)])
        _assert_clean_failure(code, capsys, out, f"case {i}: {data[:120]!r}")


def test_corrupted_mission_csv_fails_cleanly(tmp_path, capsys):
    rng = random.Random(121226)
    valid = MISSION.read_text()
    out_dir = tmp_path / "out"
    for i in range(N_MISSION_CASES):
        data = corrupt_mission(valid, rng)
        path = tmp_path / f"mission_{i}.csv"
        path.write_bytes(data)
        code = main(["schedule", str(path), "--nogo", "none", "--out", str(out_dir)])
        _assert_clean_failure(code, capsys, out_dir, f"case {i}: {data[:200]!r}")


def _nesting_bomb(path):
    path.write_text("[" * 100_000)
    return path


def _big_propeller(path, valid):
    """A syntactically valid propeller with 1.5 M sections (~50 MB)."""
    doc = dict(valid)
    n = 1_500_000
    doc["sections"] = {"r_over_R": [0.5] * n, "chord_m": [0.01] * n, "twist_deg": [10.0] * n}
    path.write_text(json.dumps(doc))
    return path


def test_hostile_input_files_fail_before_parsing(tmp_path, capsys, valid_propeller):
    """Size and nesting limits checked before parsing: a `[` x 100 000 bomb as propeller,
    no-go file or run-folder summary, and a 50 MB propeller, each give one line, exit 2."""
    bomb = _nesting_bomb(tmp_path / "bomb.json")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    _nesting_bomb(run_dir / "summary.json")
    big = _big_propeller(tmp_path / "big.json", valid_propeller)
    out = tmp_path / "out"
    cases = {
        "propeller bomb": ["analyze", str(bomb), "--rpm", "5400", "--velocity", "5",
                           "--out", str(out)],
        "nogo bomb": ["schedule", str(MISSION), "--nogo", str(bomb), "--out", str(out)],
        "summary bomb": ["report", str(run_dir), "--out", str(out)],
        "50 MB propeller": ["analyze", str(big), "--rpm", "5400", "--velocity", "5",
                            "--out", str(out)],
    }
    for label, argv in cases.items():
        _assert_clean_failure(main(argv), capsys, out, label)


def _run_cli(argv, capsys):
    """``main(argv)``'s exit code, argparse's SystemExit included."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_bad_options_fail_cleanly(tmp_path, capsys):
    """Every hostile option value (nan, inf, empty, text, zero/negative counts, unknown
    options) of every subcommand: one line, exit 2, nothing written."""
    n = 0
    for label, argv in bad_option_cases(str(MISSION)):
        out = tmp_path / f"out_{n}"
        code = _run_cli([*argv, "--out", str(out)], capsys)
        _assert_clean_failure(code, capsys, out, label)
        n += 1
    assert n > 150


def _output_location_cases(tmp_path):
    """(label, argv) of every subcommand with an output location it cannot write: an existing
    file given as a folder, a path under a file, a folder given as a file, /proc."""
    a_file = tmp_path / "a_file"
    a_file.write_text("keep me\n")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "summary.json").write_text("{}")
    cmds = {
        "analyze": ["analyze", "--rpm", "2000", "--velocity", "50"],
        "report": ["report", str(run_dir)],
        "schedule": ["schedule", str(MISSION), "--nogo", "none"],
        "schedule batch": ["schedule", str(MISSION), str(MISSION.parent / "regional_hop_44.csv"),
                           "--nogo", "none"],
        "campbell": ["campbell"],
        "design": ["design", "--pop", "4", "--gen", "1", "--seeds", "1",
                   "--algorithms", "nsga2"],
    }
    file_outputs = {"analyze", "report"}
    for name, argv in cmds.items():
        bad = [a_file / "x.out", "/proc/propsched_x/y" if name in file_outputs else "/proc/x"]
        bad.append(tmp_path if name in file_outputs else a_file)
        for out in bad:
            yield f"{name} --out {out}", [*argv, "--out", str(out)]


def test_unwritable_output_locations_fail_before_any_work(tmp_path, capsys, monkeypatch):
    """Output locations are checked before solving: one line, exit 2, nothing written, and
    the solver/study/sweep is never called."""
    import propsched.commands.analyze
    import propsched.commands.campbell
    import propsched.commands.design
    import propsched.commands.schedule

    def forbidden(*a, **k):
        raise AssertionError("work started before the output location was checked")

    for module, name in [(propsched.commands.schedule, "schedule_mission"),
                         (propsched.commands.analyze, "performance_table"),
                         (propsched.commands.design, "run_design"),
                         (propsched.commands.campbell, "campbell")]:  # api.campbell
        monkeypatch.setattr(module, name, forbidden)
    n = 0
    for label, argv in _output_location_cases(tmp_path):
        if n == 0:
            before = sorted(str(p) for p in tmp_path.rglob("*"))
        code = _run_cli(argv, capsys)
        err = capsys.readouterr().err
        assert code == 2, f"{label}: exit {code}, {err!r}"
        assert len(err.strip().splitlines()) == 1 and err.startswith("propsched: error: --out"), \
            f"{label}: {err!r}"
        n += 1
    assert sorted(str(p) for p in tmp_path.rglob("*")) == before
    assert (tmp_path / "a_file").read_text() == "keep me\n"
    assert n == 18


# ------------------------------------------------------------------ every other surface

NEW_SURFACES = ("requirements TOML", "sections CSV", "nogo.json", "given rpm file",
                "polar CSV", "polar database", "environment")


@pytest.mark.parametrize("surface", NEW_SURFACES)
def test_every_input_surface_fails_cleanly(tmp_path, surface):
    """Issue 25: every corrupted file of every surface (and every bad environment value)
    ends in one line, exit 2, nothing written, and never reaches the work (the command's
    solver, study or sweep is replaced by a sentinel that counts as 'accepted')."""
    from fuzz_inputs import reliability

    row = reliability(tmp_path, 30, surfaces=(surface,))[surface]
    assert row["failures"] == [], row["failures"][:5]
    assert row.get("clean", 0) >= 18


@pytest.mark.slow
def test_every_input_surface_fails_cleanly_at_scale(tmp_path):
    """The figures of docs/reference/threat-model.md: 300 cases per surface."""
    from fuzz_inputs import SURFACES, reliability

    table = reliability(tmp_path, 300, surfaces=SURFACES)
    assert {s: r["failures"][:3] for s, r in table.items() if r["failures"]} == {}


def test_the_harness_sees_each_outcome(tmp_path, monkeypatch):
    """The classifier can fail: a valid input is 'accepted', a bug 'crash', two lines
    'partial' (so a clean figure means something)."""
    from fuzz_inputs import run_case

    import propsched.commands.analyze as analyze

    out = tmp_path / "p.csv"
    base = ["analyze", "--rpm", "2000", "--velocity", "50"]
    assert run_case([*base, "--out", str(out)], out) == "accepted"
    clean = tmp_path / "c.csv"
    assert run_case(["analyze", "--rpm", "2000", "--out", str(clean)], clean) == "clean"

    def bug(*a, **k):
        raise IndexError("injected")

    monkeypatch.setattr(analyze, "performance_table", bug)
    assert run_case([*base, "--out", str(tmp_path / "q.csv")], tmp_path / "q.csv") == "crash"
    # refused, but an output is there (the accepted run above wrote it)
    assert run_case(["analyze", "--rpm", "2000", "--out", str(out)], out) == "partial"
