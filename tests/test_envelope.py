"""The aircraft's operating envelope travels with the propeller (issue 20 item 3): the
``operating`` block of propeller JSON files, the one rule that resolves each limit (option >
propeller file > built-in default, propsched.envelope.resolve) in the CLI and the API, and the
block design.json gets from the requirements."""

import json
import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import propsched
from propsched.cli import main
from propsched.commands.flags import in_cli_terms
from propsched.design.operating import envelope_from_requirements
from propsched.design.requirements import load_requirements
from propsched.envelope import BUILT_IN, DEFAULT, FILE, OPTION, Envelope, resolve
from propsched.errors import UserError
from propsched.geometry import load_propeller

ROOT = Path(__file__).resolve().parents[1]
BUNDLED = ROOT / "src" / "propsched" / "data" / "paper_propeller.json"


def _propeller_file(tmp_path, operating) -> Path:
    """The bundled paper propeller with ``operating`` as its block (None: no block)."""
    data = json.loads(BUNDLED.read_text())
    data.pop("operating", None)
    if operating is not None:
        data["operating"] = operating
    path = tmp_path / "prop.json"
    path.write_text(json.dumps(data))
    return path


def _climb_mission(tmp_path) -> Path:
    """Steps 19-25 of the paper mission (climb, 85-100 m/s): unconstrained, the bundled
    propeller flies them near 2300-2400 rpm (README), so a 2000 rpm ceiling binds."""
    lines = (ROOT / "missions" / "reference_103.csv").read_text().splitlines()
    header = next(i for i, t in enumerate(lines) if t.startswith("step,"))
    rows = [t.split(",") for t in lines[header + 19:header + 26]]
    path = tmp_path / "climb.csv"
    path.write_text("step,phase,altitude_m,velocity_mps,thrust_N\n"
                    + "".join(f"{k + 1},{','.join(r[1:])}\n" for k, r in enumerate(rows)))
    return path


# ------------------------------------------------------------------------ the rule
def test_each_limit_comes_from_the_option_else_the_file_else_the_default():
    env = Envelope(rpm_range=(800.0, 1250.0), tip_mach_max=0.75, source="a.toml")
    r = resolve(env, rpm_max=1100.0)
    assert (r.rpm_min, r.rpm_max, r.tip_mach_max) == (800.0, 1100.0, 0.75)
    assert r.source["rpm_min"] == FILE and r.source["rpm_max"] == OPTION
    assert r.source["tip_mach_max"] == FILE
    # the file gives no blade angle: the built-in default, and the schedule's old defaults
    assert r.source["beta75_min"] == r.source["beta75_max"] == DEFAULT
    assert (math.degrees(r.beta75_min_rad), math.degrees(r.beta75_max_rad)) == (0.0, 75.0)
    bare = resolve(None)
    assert (bare.rpm_min, bare.rpm_max, bare.tip_mach_max) == (800.0, 3000.0, 0.8)
    assert set(bare.source.values()) == {DEFAULT}
    assert bare.campbell_range is None and bare.campbell_rpm_max == 3000.0


def test_an_option_that_crosses_the_files_other_end_is_one_error_naming_both():
    env = Envelope(rpm_range=(800.0, 1250.0), source="aircraft/atr72_class.toml")
    with pytest.raises(UserError, match=r"rpm_min 1300 rpm \(option\) is not below "
                                        r"rpm_max 1250 rpm \(propeller file, from "
                                        r"aircraft/atr72_class.toml\)") as info:
        resolve(env, rpm_min=1300.0)
    assert str(in_cli_terms(info.value)).startswith(  # the CLI names its options
        "--rpm-min 1300 rpm (option) is not below --rpm-max 1250 rpm")


def test_campbell_range_is_the_files_campbell_rpm_else_its_rpm_and_all_clears_it():
    assert resolve(Envelope(rpm_range=(800.0, 1250.0),
                            campbell_rpm_range=(900.0, 1200.0))).campbell_range == (900.0, 1200.0)
    r = resolve(Envelope(rpm_range=(800.0, 1250.0)))
    assert r.campbell_range == (800.0, 1250.0) and r.source["campbell_range"] == FILE
    r = resolve(Envelope(rpm_range=(800.0, 1250.0)), campbell_range="all")
    assert r.campbell_range is None and r.source["campbell_range"] == OPTION
    # the sweep reaches the file's highest rpm when that is above the built-in 3000
    assert resolve(Envelope(rpm_range=(3000.0, 6000.0))).campbell_rpm_max == 6000.0


# ------------------------------------------------------------------------ the file
def test_operating_block_round_trips_and_files_without_it_still_load(tmp_path):
    env = Envelope(rpm_range=(800.0, 1250.0), tip_mach_max=0.78,
                   beta75_range_rad=(math.radians(-5.0), math.radians(70.0)),
                   campbell_rpm_range=(850.0, 1200.0), campbell_margin=0.03,
                   campbell_orders="1,2,B", source="x.toml")
    prop = load_propeller(_propeller_file(tmp_path, env.to_json()))
    assert prop.operating == env
    prop.save(tmp_path / "again.json")
    assert load_propeller(tmp_path / "again.json").operating == env
    assert load_propeller(_propeller_file(tmp_path, None)).operating is None


@pytest.mark.parametrize("block, message", [
    ({"rpm": [1250, 800]}, "operating.rpm"),
    ({"rpm": 1000}, "operating.rpm must be"),
    ({"tip_mach_max": 2.0}, "tip_mach_max must lie"),
    ({"beta75_deg": [0, "75"]}, "operating.beta75_deg must be a finite number"),
    ({"rpm_limits": [800, 1250]}, "unknown field"),
    ([800, 1250], "'operating' must be an object"),
    ({"campbell_margin": 0.0}, "campbell_margin must lie in"),
    ({"campbell_margin": "3 %"}, "campbell_margin must be a finite number"),
    ({"campbell_orders": "1,2,xB"}, "campbell_orders must list"),
    ({"campbell_orders": [1, 2]}, "campbell_orders must list"),
])
def test_a_bad_operating_block_is_one_error_naming_the_file_and_field(tmp_path, block,
                                                                      message):
    path = _propeller_file(tmp_path, block)
    with pytest.raises(UserError, match=message) as err:
        load_propeller(path)
    assert str(path) in str(err.value)


def test_design_writes_the_requirements_envelope():
    # independent reading of the TOML file: the bounds every point and the mission give
    raw = tomllib.loads((ROOT / "aircraft" / "atr72_class.toml").read_text())
    rpm = [b for p in raw["point"] for b in p["rpm"]] + raw["mission"]["rpm"]
    env = envelope_from_requirements(load_requirements(ROOT / "aircraft" / "atr72_class.toml"))
    assert env.rpm_range == (min(rpm), max(rpm)) == (800.0, 1250.0)
    assert env.tip_mach_max == raw["constraints"]["tip_mach"]
    assert [round(math.degrees(v), 9) for v in env.beta75_range_rad] == \
        raw["mission"]["beta75_deg"]
    assert env.campbell_rpm_range == env.rpm_range  # no [structure] keep-clear range


def test_an_operating_table_in_the_requirements_gives_what_the_points_do_not(tmp_path):
    # the electric trainer's points search 1500-2500 rpm; its [operating] table lets the
    # descent steps of its mission run slower (aircraft/velis_class.toml says why)
    path = ROOT / "aircraft" / "velis_class.toml"
    raw = tomllib.loads(path.read_text())
    assert {tuple(p["rpm"]) for p in raw["point"]} == {(1500, 2500)}
    env = envelope_from_requirements(load_requirements(path))
    assert env.rpm_range == tuple(raw["operating"]["rpm"]) == (800.0, 2500.0)
    assert env.campbell_rpm_range == env.rpm_range
    beta = [math.degrees(v) for v in env.beta75_range_rad]  # not given: from the points
    assert beta == pytest.approx(next(p["beta75_deg"] for p in raw["point"]
                                      if "beta75_deg" in p))
    bad = tmp_path / "bad.toml"
    bad.write_text(path.read_text().replace("rpm = [800, 2500]", "tip_mach = 0.7"))
    with pytest.raises(UserError, match=r"operating.tip_mach: unknown key.*\[constraints\] "
                                        r"tip_mach"):
        load_requirements(bad)


def test_the_bundled_paper_propeller_carries_the_papers_envelope():
    # Oliveira et al. 2025 Eq. 1: rpm 1000-3000 (x8 and the takeoff search), tip Mach < 0.8
    op = load_propeller().operating
    assert op.rpm_range == (1000.0, 3000.0) and op.tip_mach_max == 0.8
    assert op.campbell_rpm_range == (1000.0, 3000.0)
    # written by the rule design uses (scripts/make_paper_propeller.py), but for the no-go
    # margin and orders, left out because they are the built-in defaults
    paper = envelope_from_requirements(load_requirements(None))
    assert (paper.campbell_margin, paper.campbell_orders) == (BUILT_IN.campbell_margin,
                                                              BUILT_IN.campbell_orders)
    assert op.campbell_margin is None and op.campbell_orders is None
    assert replace(op, source="") == replace(paper, source="", campbell_margin=None,
                                             campbell_orders=None)


def test_the_bundled_paper_propeller_is_what_its_script_builds(capsys):
    """scripts/make_paper_propeller.py --check rebuilds the bundled propeller (under
    config.PAPER, whatever the process configuration: the default Ncrit-6 database gave
    chords 25 % apart) and finds every field within 1e-9 relative of the shipped file; its
    comparison names a field that differs."""
    import sys
    from pathlib import Path

    scripts = Path(__file__).resolve().parents[1] / "scripts"
    sys.path.insert(0, str(scripts))
    try:
        import make_paper_propeller as script
    finally:
        sys.path.remove(str(scripts))
    assert script.main(["--check"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("same as the shipped file")
    old = {"sections": {"chord_m": [0.1, 0.2]}, "design": {"polar_database": {"path": "a"}}}
    new = {"sections": {"chord_m": [0.1, 0.2 * (1 + 1e-6)]},
           "design": {"polar_database": {"path": "b"}}}
    assert script.differences(new, old) == ["/sections/chord_m[1]"]


# ------------------------------------------------------------------------ the stages
def test_schedule_takes_its_limits_from_the_propeller_file_unless_an_option_is_given(
        tmp_path, capsys):
    prop = _propeller_file(tmp_path, {"rpm": [1000, 2000], "tip_mach_max": 0.8,
                                      "beta75_deg": [0, 75], "source": "test envelope"})
    mission = _climb_mission(tmp_path)
    common = ["--nogo", "none", "--plots", "none", "--no-diagnostics", "--mode", "both"]
    assert main(["schedule", str(mission), "--propeller", str(prop), *common,
                 "--out", str(tmp_path / "file")]) == 0
    out = capsys.readouterr().out
    assert ("limits: rpm 1000-2000 [propeller file], beta75 0-75 deg [propeller file], tip "
            "Mach 0.8 [propeller file]") in out
    summary = json.loads((tmp_path / "file" / "summary.json").read_text())
    assert summary["limits"]["rpm_max"] == 2000.0
    assert set(summary["limits_source"].values()) == {FILE}
    for name in ("multi", "three"):
        rpm = pd.read_csv(tmp_path / "file" / f"schedule_{name}.csv")["rpm"]
        assert rpm.max() <= 2000.0 + 1e-6
    # the option overrides the file, and the ceiling was binding: above it the steps fly faster
    assert main(["schedule", str(mission), "--propeller", str(prop), *common,
                 "--rpm-max", "3000", "--out", str(tmp_path / "opt")]) == 0
    out = capsys.readouterr().out
    assert "rpm 1000-3000 [low: propeller file, high: option]" in out
    assert pd.read_csv(tmp_path / "opt" / "schedule_multi.csv")["rpm"].max() > 2100.0


def test_the_api_resolves_the_limits_as_the_cli(tmp_path):
    prop = load_propeller(_propeller_file(tmp_path, {"rpm": [1000, 2000], "source": "t"}))
    mission = propsched.load_mission(_climb_mission(tmp_path))
    res = propsched.schedule_mission(mission, prop, bands="none", mode="multi",
                                     diagnostics=False)
    src = dict(res.limits.source)
    assert (res.limits.rpm_min, res.limits.rpm_max) == (1000.0, 2000.0)
    assert src["rpm_max"] == FILE and src["tip_mach_max"] == DEFAULT
    assert res.summary()["limits_source"] == src
    res = propsched.schedule_mission(mission, prop, bands="none", mode="multi",
                                     diagnostics=False, rpm_range=(None, 1800.0))
    assert res.limits.rpm_max == 1800.0 and dict(res.limits.source)["rpm_max"] == OPTION
    assert res.modes["multi"].table.rpm.max() <= 1800.0 + 1e-6
    with pytest.raises(UserError, match="not both"):
        propsched.schedule_mission(mission, prop, bands="none", rpm_range=(1000, 2000),
                                   limits=propsched.Limits())


def test_campbell_keeps_the_bands_of_the_files_operating_range(tmp_path, capsys):
    prop = _propeller_file(tmp_path, {"rpm": [1000, 2000], "campbell_rpm": [1400, 2000]})
    run = propsched.campbell(prop, rpm_step=200, elements=12)
    assert run.operating_range == [1400.0, 2000.0]
    assert run.limits_source == {"campbell_range": FILE, "campbell_rpm_max": DEFAULT,
                                 "campbell_margin": DEFAULT, "campbell_orders": DEFAULT}
    assert all(b.rpm_max >= 1400.0 and b.rpm_min <= 2000.0 for b in run.bands)
    every = propsched.campbell(prop, rpm_step=200, elements=12, operating_range="all")
    assert every.operating_range is None and len(every.bands) > len(run.bands)
    assert main(["campbell", str(prop), "--rpm-step", "200", "--elements", "12",
                 "--plots", "none", "--out", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert ("limits: operating range 1400-2000 rpm [propeller file], sweep to 3000 rpm "
            "[built-in default]") in out
    nogo = json.loads((tmp_path / "c" / "nogo.json").read_text())
    assert nogo["operating_range_rpm"] == [1400.0, 2000.0]
    assert nogo["limits_source"]["operating_range_rpm"] == FILE


def test_built_in_defaults_are_the_schedules_limits_defaults():
    from propsched.schedule.limits import Limits

    lim = Limits()
    assert (lim.rpm_min, lim.rpm_max) == BUILT_IN.rpm_range
    assert (lim.beta75_min_rad, lim.beta75_max_rad) == BUILT_IN.beta75_range_rad


@pytest.mark.slow  # a small ATR-class design (~10 s) and a 34-step schedule (~10 s)
def test_atr_chain_never_exceeds_the_aircrafts_1250_rpm_without_an_rpm_option(tmp_path,
                                                                             capsys):
    d = tmp_path / "d"
    assert main(["design", "--requirements", str(ROOT / "aircraft" / "atr72_class.toml"),
                 "--pop", "20", "--gen", "3", "--seeds", "1", "--seed", "2", "--algorithms",
                 "nsga2", "--plots", "none", "--out", str(d)]) == 0
    assert ("design.json operating envelope: rpm 800-1250, tip Mach 0.8, beta75 0-75 deg, "
            "Campbell range 800-1250 rpm") in capsys.readouterr().out
    design = json.loads((d / "design.json").read_text())
    assert design["operating"]["rpm"] == [800.0, 1250.0]
    assert main(["campbell", str(d / "design.json"), "--plots", "none",
                 "--out", str(d / "c")]) == 0
    assert json.loads((d / "c" / "nogo.json").read_text())["operating_range_rpm"] == \
        [800.0, 1250.0]
    assert main(["schedule", str(ROOT / "missions" / "atr72_class.csv"), "--propeller",
                 str(d / "design.json"), "--mode", "both", "--plots", "none",
                 "--out", str(d / "s")]) == 0
    for csv in sorted((d / "s").glob("schedule_*.csv")):
        assert pd.read_csv(csv)["rpm"].max() <= 1250.0 + 1e-6, csv.name
    summary = json.loads((d / "s" / "summary.json").read_text())
    assert summary["limits"]["rpm_max"] == 1250.0
    assert summary["limits_source"]["rpm_max"] == FILE


# ------------------------------------------- the no-go margin and orders of the requirements
UAV25 = ROOT / "tests" / "data" / "aircraft" / "uav25.toml"  # [structure] margin = 0.03


@pytest.fixture(scope="module")
def uav25_design(tmp_path_factory):
    """design.json of a small study of the 25 kg UAV, whose requirements set a 3 % margin."""
    out = tmp_path_factory.mktemp("uav25")
    assert main(["design", "--requirements", str(UAV25), "--pop", "8", "--gen", "2",
                 "--seeds", "1", "--algorithms", "nsga2", "--plots", "none",
                 "--out", str(out)]) == 0
    return out / "design.json"


def _band_edge_ratios(folder) -> list[float]:
    """EO rpm/60 / f(rpm) at both edges of every band of a campbell folder, f the band's mode
    interpolated in frequencies.csv: 1 -+ margin (|EO rpm/60 - f| = margin f at an edge)."""
    nogo = json.loads((Path(folder) / "nogo.json").read_text())
    freq = pd.read_csv(Path(folder) / "frequencies.csv")
    out = []
    for b in nogo["bands"]:
        for rpm in (b["rpm_min"], b["rpm_max"]):
            f = float(np.interp(rpm, freq["rpm"], freq[f"{b['mode']}_Hz"]))
            out.append(b["engine_order"] * rpm / 60.0 / f)
    return out


def test_design_json_carries_the_requirements_margin_and_orders(tmp_path, uav25_design):
    raw = tomllib.loads(UAV25.read_text())
    block = json.loads(uav25_design.read_text())["operating"]
    assert block["campbell_margin"] == raw["structure"]["margin"] == 0.03
    assert block["campbell_orders"] == "1,2,3,4,B,2B"  # the file gives none: the default used
    toml = UAV25.read_text().replace("margin = 0.03", 'margin = 0.05\norders = "1,2,B"')
    path = tmp_path / "orders.toml"
    path.write_text(toml)
    env = envelope_from_requirements(load_requirements(path))
    assert (env.campbell_margin, env.campbell_orders) == (0.05, "1,2,B")


def test_campbell_of_a_design_uses_its_margin_unless_margin_is_given(tmp_path, capsys,
                                                                    uav25_design):
    common = ["--rpm-step", "250", "--elements", "12", "--plots", "none"]
    assert main(["campbell", str(uav25_design), *common, "--out", str(tmp_path / "f")]) == 0
    out = capsys.readouterr().out
    assert f"margin 3 % [propeller file, from {UAV25.relative_to(ROOT)}]" in out or \
        f"margin 3 % [propeller file, from {UAV25}]" in out
    nogo = json.loads((tmp_path / "f" / "nogo.json").read_text())
    assert nogo["margin"] == 0.03 and nogo["limits_source"]["margin"] == FILE
    ratios = _band_edge_ratios(tmp_path / "f")
    assert len(ratios) >= 2
    # each edge at 1 -+ 3 % (2 % would be 0.98 / 1.02); the slack is the linear
    # interpolation of f over the 250 rpm steps of frequencies.csv
    assert all(min(abs(r - 0.97), abs(r - 1.03)) < 2e-3 for r in ratios), ratios
    # the option overrides the file
    assert main(["campbell", str(uav25_design), *common, "--margin", "0.02",
                 "--out", str(tmp_path / "o")]) == 0
    assert "margin 2 % [option]" in capsys.readouterr().out
    nogo = json.loads((tmp_path / "o" / "nogo.json").read_text())
    assert nogo["margin"] == 0.02 and nogo["limits_source"]["margin"] == OPTION
    ratios = _band_edge_ratios(tmp_path / "o")
    assert len(ratios) >= 2
    assert all(min(abs(r - 0.98), abs(r - 1.02)) < 2e-3 for r in ratios), ratios


def test_the_api_and_nogo_auto_use_the_files_margin_and_orders(uav25_design):
    from propsched.schedule.branch import bands_from_nogo, load_bands

    prop = load_propeller(uav25_design)
    run = propsched.campbell(prop, rpm_step=250, elements=12)
    assert run.margin == 0.03 and run.limits_source["campbell_margin"] == FILE
    assert run.orders == sorted({1, 2, 3, 4, prop.blades, 2 * prop.blades})
    given = propsched.campbell(prop, rpm_step=250, elements=12, margin=0.02, orders=[1, 2])
    assert (given.margin, given.orders) == (0.02, [1, 2])
    assert given.limits_source["campbell_margin"] == given.limits_source["campbell_orders"] \
        == OPTION
    # schedule --nogo auto (and schedule_mission(bands="auto")): the file's 3 % bands
    lo, hi = prop.operating.rpm_range
    bands, text = load_bands("auto", prop, None, rpm_range=(lo, hi))
    assert "margin 3 %; orders and margin from the propeller file" in text
    # the same bands as the API's campbell of the file at its 3 % (the old code: 2 %)
    same = propsched.campbell(prop, rpm_max=hi, operating_range=(lo, hi))
    assert same.margin == 0.03 and len(bands) >= 1
    assert [(b.rpm_min, b.rpm_max) for b in bands] == \
        [(b.rpm_min, b.rpm_max) for b in bands_from_nogo(same.bands)]


def test_propellers_without_a_margin_keep_the_built_in_margin_and_orders(tmp_path):
    lim = resolve(load_propeller(None).operating)  # the bundled propeller: no margin given
    assert (lim.campbell_margin, lim.campbell_orders) == (0.02, "1,2,3,4,B,2B")
    assert lim.source["campbell_margin"] == lim.source["campbell_orders"] == DEFAULT
    lim = resolve(load_propeller(_propeller_file(tmp_path, {"rpm": [1000, 2000]})).operating,
                  campbell_margin=0.04)
    assert lim.campbell_margin == 0.04 and lim.source["campbell_margin"] == OPTION
