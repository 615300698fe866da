"""The transition setting (Ncrit) named by the input files (issue 22 item 2: "requirements and
propeller files may name it"): a requirements file's ``[polars] ncrit``, a propeller JSON's
``"polars": {"ncrit": N}`` (written by ``design``), taken as the run's setting unless
``--ncrit``/``$PROPSCHED_NCRIT``/``--polars`` choose, and refused with a clear message when
malformed."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from propsched.commands.main import main
from propsched.design.requirements import PAPER_REQUIREMENTS_FILE, load_requirements
from propsched.errors import UserError
from propsched.geometry import load_propeller

APC = Path(__file__).parent / "data" / "props" / "apc_10x5.json"


def _analyze(tmp_path, prop, *extra):
    """CT of the APC 10x5 at 5400 rpm over J (its blade Re ~5e4-1e5, where the transition
    setting moves the polars most)."""
    out = tmp_path / f"perf{len(list(tmp_path.iterdir()))}.csv"
    code = main(["analyze", str(prop), "--rpm", "5400", "--velocity", "2,5,8", "--out", str(out),
                 *extra])
    assert code == 0
    return pd.read_csv(out)["CT"].to_numpy()


def _with_ncrit(tmp_path, ncrit=None) -> Path:
    """The APC 10x5 geometry on the database's NACA 4412 (the test file carries a measured
    polar CSV, which no transition setting changes), naming ``ncrit`` if given."""
    data = json.loads(APC.read_text())
    data["stations"] = [{"r_over_R": st["r_over_R"], "airfoil": "naca4412"}
                        for st in data["stations"]]
    if ncrit is not None:
        data["polars"] = {"ncrit": ncrit}
    path = tmp_path / f"apc_ncrit{ncrit}.json"
    path.write_text(json.dumps(data))
    return path


def test_a_propeller_file_naming_ncrit_is_flown_on_that_database(tmp_path):
    """A propeller naming Ncrit 9 gives what ``--ncrit 9`` gives for the same propeller
    without the block (bit for bit: the same database and the same code), and not what the
    default Ncrit 6 gives (CT differs by percents at this Re, docs/theory/polars.md); the
    command line still overrides the file."""
    named, plain = _with_ncrit(tmp_path, 9), _with_ncrit(tmp_path)
    nine = _analyze(tmp_path, plain, "--ncrit", "9")
    six = _analyze(tmp_path, plain)
    assert (_analyze(tmp_path, named) == nine).all()
    assert abs(nine / six - 1).max() > 0.01
    assert (_analyze(tmp_path, named, "--ncrit", "6") == six).all()


def test_a_propeller_json_keeps_its_ncrit_through_save_and_load(tmp_path):
    prop = load_propeller(_with_ncrit(tmp_path, 9))
    assert prop.ncrit == 9.0
    prop.save(tmp_path / "again.json")
    assert load_propeller(tmp_path / "again.json").ncrit == 9.0
    assert load_propeller(_with_ncrit(tmp_path)).ncrit is None


@pytest.mark.parametrize("block, fragment", [
    ({"ncrit": 20}, "polars.ncrit must be a number in (0, 14]"),
    ({"ncrit": "six"}, "polars.ncrit must be a number in (0, 14]"),
    ({"ncrit": 6, "re": 1e5}, "'polars' must be an object with the one key 'ncrit'"),
    ([6], "'polars' must be an object with the one key 'ncrit'"),
])
def test_a_malformed_polars_block_is_a_clear_error(tmp_path, capsys, block, fragment):
    data = json.loads(_with_ncrit(tmp_path, 6).read_text())
    data["polars"] = block
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(UserError, match="polars"):
        load_propeller(path)
    code = main(["analyze", str(path), "--rpm", "5400", "--velocity", "5",
                 "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert code == 2 and fragment in err and str(path) in err
    assert not (tmp_path / "x.csv").exists()


def test_requirements_name_the_studys_transition_setting(tmp_path):
    text = PAPER_REQUIREMENTS_FILE.read_text()
    assert load_requirements(None).ncrit is None  # the paper's file names none: the default
    (tmp_path / "r.toml").write_text(text + "\n[polars]\nncrit = 9\n")
    assert load_requirements(tmp_path / "r.toml").ncrit == 9.0
    (tmp_path / "bad.toml").write_text(text + "\n[polars]\nncrit = 30\n")
    with pytest.raises(UserError, match="ncrit"):
        load_requirements(tmp_path / "bad.toml")
    (tmp_path / "typo.toml").write_text(text + "\n[polars]\nn_crit = 9\n")
    with pytest.raises(UserError, match="unknown key"):
        load_requirements(tmp_path / "typo.toml")


def test_the_run_takes_the_files_setting_unless_an_option_or_the_environment_chooses(
        tmp_path, monkeypatch):
    """Precedence of :func:`propsched.commands.main.run_config`: ``--ncrit`` or
    ``$PROPSCHED_NCRIT`` (or a ``--polars`` database) over the input file's setting, the
    file's over the default (None: Ncrit 6)."""
    from argparse import Namespace

    from propsched.commands.main import run_config
    from propsched.config import NCRIT_ENV

    req = tmp_path / "r.toml"
    req.write_text(PAPER_REQUIREMENTS_FILE.read_text() + "\n[polars]\nncrit = 9\n")
    prop = _with_ncrit(tmp_path, 9)
    assert run_config(Namespace(requirements=str(req))).ncrit == 9.0
    assert run_config(Namespace(propeller=str(prop))).ncrit == 9.0
    assert run_config(Namespace(propeller=None)).ncrit is None
    assert run_config(Namespace(propeller=str(prop), ncrit=6.0)).ncrit == 6.0
    monkeypatch.setenv(NCRIT_ENV, "6")
    assert run_config(Namespace(propeller=str(prop))).ncrit == 6.0


def test_a_schedule_records_the_physics_it_was_solved_with(tmp_path):
    """summary.json's ``physics`` block names the database, its Ncrit (read from the file),
    the compressibility model and the Reynolds rule: here a propeller naming Ncrit 9 flown
    with ``--compressibility off``."""
    prop = load_propeller(None)
    from dataclasses import replace

    replace(prop, ncrit=9.0).save(tmp_path / "p.json")
    (tmp_path / "m.csv").write_text("step,phase,altitude_m,velocity_mps,thrust_N\n"
                                    "1,cruise,3048,114.15,3300\n")
    out = tmp_path / "out"
    code = main(["schedule", str(tmp_path / "m.csv"), "--propeller", str(tmp_path / "p.json"),
                 "--nogo", "none", "--mode", "multi", "--compressibility", "off",
                 "--no-diagnostics", "--plots", "none", "--out", str(out)])
    assert code == 0
    physics = json.loads((out / "summary.json").read_text())["physics"]
    assert physics == {"polar_database": "polars_ncrit9.npz", "ncrit": 9.0,
                       "compressibility": "off", "reynolds": "flight"}


def test_the_api_flies_a_propeller_on_its_own_ncrit_unless_given_a_config(tmp_path):
    """:func:`propsched.analyze` without ``config``: the propeller's named Ncrit (as the CLI);
    with ``config``: that configuration, whatever the file says."""
    import propsched
    from propsched.config import RunConfig

    named = load_propeller(_with_ncrit(tmp_path, 9))
    kw = {"rpm": 5400, "velocity_mps": [2, 5, 8]}

    def ct(prop, **extra):
        return propsched.analyze(prop, **kw, **extra).to_dataframe()["CT"].to_numpy()

    plain = load_propeller(_with_ncrit(tmp_path))
    nine, six = ct(plain, config=RunConfig(ncrit=9)), ct(plain)
    assert (ct(named) == nine).all()
    assert (ct(named, config=RunConfig()) == six).all()
    assert abs(nine / six - 1).max() > 0.01
    point = propsched.analyze_point(named, rpm=5400, velocity_mps=5)
    assert point["CT"] == nine[1]
