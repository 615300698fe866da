"""The Python API (propsched.api, re-exported by ``propsched``): the results' DataFrames are
the CLI's CSVs (same columns, same values), ``schedule_mission(..., bands=load_nogo(path))``
works, and the two example scripts of examples/ run (tiny budgets)."""

from __future__ import annotations

import dataclasses
import runpy
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from schedule_cases import write_nogo

import propsched
from propsched.cli import main
from propsched.structure.nogo import outward

ROOT = Path(__file__).resolve().parents[1]
PROP = str(ROOT / "tests" / "data" / "schedule" / "test_propeller.json")
MISSION = """step,phase,altitude_m,velocity_mps,thrust_N
1,takeoff,0,47.3,11137.3
2,climb,1800,95,5200
3,cruise,3048,114.15,3300
4,descent,700,100.21,1417
"""


def test_import_is_light_and_lists_the_api():
    code = ("import sys, propsched; heavy = [m for m in ('pandas', 'scipy', 'casadi', 'pymoo') "
            "if m in sys.modules]; assert not heavy, heavy; print(sorted(dir(propsched)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    for name in ("load_propeller", "analyze", "design_propeller", "campbell",
                 "schedule_mission", "load_mission", "load_nogo", "Limits"):
        assert name in out
    assert callable(propsched.schedule_mission) and callable(propsched.design_propeller)
    with pytest.raises(AttributeError):
        _ = propsched.no_such_name


def test_analyze_dataframe_is_the_cli_csv(tmp_path):
    csv = tmp_path / "cli.csv"
    assert main(["analyze", PROP, "--rpm", "2000", "--velocity", "30,60",
                 "--pitch-offset-deg", "2", "--out", str(csv)]) == 0
    run = propsched.analyze(PROP, rpm=2000, velocity_mps=[30, 60], pitch_offset_deg=2)
    pd.testing.assert_frame_equal(run.to_dataframe(), pd.read_csv(csv), check_dtype=False)
    written = run.write(tmp_path / "api")
    pd.testing.assert_frame_equal(pd.read_csv(written[0]), pd.read_csv(csv))


def test_schedule_accepts_load_nogo_and_matches_the_cli(tmp_path):
    mission = tmp_path / "mission.csv"
    mission.write_text(MISSION)
    nogo = write_nogo(tmp_path / "nogo.json", [(1580.0, 1620.0)])
    result = propsched.schedule_mission(mission, PROP, bands=propsched.load_nogo(nogo))
    assert [b.rpm_min for b in result.bands] == [1580.0]
    written = result.write(tmp_path / "api")
    assert {p.name for p in written} == {"schedule_multi.csv", "schedule_three.csv",
                                         "schedule_multi_unconstrained.csv",
                                         "schedule_three_unconstrained.csv", "summary.json"}
    for name in ("multi", "three", "multi_unconstrained", "three_unconstrained"):
        pd.testing.assert_frame_equal(result.to_dataframe(name),
                                      pd.read_csv(tmp_path / "api" / f"schedule_{name}.csv"),
                                      check_dtype=False, rtol=1e-9)
    stacked = result.to_dataframe()
    assert stacked.columns[0] == "schedule" and len(stacked) == 4 * 4
    # the CLI on the same inputs writes the same multi schedule
    assert main(["schedule", str(mission), "--propeller", PROP, "--nogo", str(nogo),
                 "--out", str(tmp_path / "cli")]) == 0
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "cli" / "schedule_multi.csv"),
                                  result.to_dataframe("multi"), check_dtype=False, rtol=1e-6)
    with pytest.raises(propsched.UserError, match="bands must be"):
        propsched.schedule_mission(mission, PROP, bands=[1, 2])
    # the paper's figures only beside the paper's mission (`# reference: paper` header)
    from propsched.commands.schedule import headline

    assert result.summary()["paper"] is None
    assert "propsched     paper" not in headline(result) and "1.47" not in headline(result)
    result.mission = dataclasses.replace(result.mission, reference="paper")
    assert result.summary()["paper"]["economy_unconstrained_percent"] == 1.47
    assert "propsched     paper" in headline(result) and "1.47%" in headline(result)


def test_campbell_dataframe_and_files(tmp_path):
    run = propsched.campbell(None, rpm_max=2000, rpm_step=200, elements=12)  # bundled
    written = run.write(tmp_path)
    pd.testing.assert_frame_equal(run.to_dataframe(),
                                  pd.read_csv(tmp_path / "frequencies.csv"), check_dtype=False)
    def key(b):  # nogo.json stores rpm to 0.001, rounded outward
        return (*outward(b.rpm_min, b.rpm_max, 3), b.mode, b.engine_order)

    assert run.bands and [key(b) for b in propsched.load_nogo(written[1])] == sorted(
        key(b) for b in run.bands)


def _run_example(name: str, *args: str) -> dict:
    argv = sys.argv
    sys.argv = [name, *args]
    try:
        return runpy.run_path(str(ROOT / "examples" / name), run_name="__main__")
    finally:
        sys.argv = argv


def test_example_analyze_propeller(tmp_path, capsys):
    env = _run_example("analyze_propeller.py", str(tmp_path))
    table = env["table"]
    assert list(table.velocity_mps) == [0, 40, 80, 120] and table.eta.between(0, 1).all()
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "performance.csv"), table,
                                  check_dtype=False)
    assert "best efficiency" in capsys.readouterr().out


def test_example_design_campbell_schedule(tmp_path):
    """The design -> campbell -> schedule example on an 11-step mission (every 10th step of
    the reference mission); every result's DataFrame equals the CSV its write() made; the limits
    come from the design's operating block (design.json), as for the CLI."""
    full = pd.read_csv(ROOT / "missions" / "reference_103.csv", comment="#")
    short = full.iloc[::10].assign(step=range(1, 12))
    mission = tmp_path / "short.csv"
    short.to_csv(mission, index=False)
    env = _run_example("design_campbell_schedule.py", str(mission), str(tmp_path / "out"))
    out = tmp_path / "out"
    pd.testing.assert_frame_equal(env["study"].to_dataframe(),
                                  pd.read_csv(out / "design" / "pareto.csv"), check_dtype=False)
    assert (out / "design" / "design.json").is_file()
    pd.testing.assert_frame_equal(env["blade"].to_dataframe(),
                                  pd.read_csv(out / "campbell" / "frequencies.csv"),
                                  check_dtype=False)
    pd.testing.assert_frame_equal(env["result"].to_dataframe("multi"),
                                  pd.read_csv(out / "schedule" / "schedule_multi.csv"),
                                  check_dtype=False, rtol=1e-9)
    assert len(env["steps"]) == 11
    # the schedule avoided every no-go band the Campbell analysis found
    for b in env["blade"].bands:
        rpm = env["steps"]["rpm"].to_numpy()
        assert not ((rpm > b.rpm_min + 1.0) & (rpm < b.rpm_max - 1.0)).any(), b


def test_schedule_baselines_through_the_api_are_the_cli_csvs(tmp_path):
    """``levels=`` / ``baselines=`` are the CLI's --levels / --baseline: each fixed-rpm
    baseline's table is ``to_dataframe(name)``, equal to the CSV the CLI writes."""
    mission = tmp_path / "mission.csv"
    mission.write_text(MISSION)
    spec = "climb=2450,cruise=2000,descent=1700"
    result = propsched.schedule_mission(mission, PROP, bands="none", mode="multi",
                                        levels=spec, diagnostics=False)
    assert set(result.schedule_tables()) == {"multi", "levels"}
    assert main(["schedule", str(mission), "--propeller", PROP, "--nogo", "none",
                 "--mode", "multi", "--levels", spec, "--no-diagnostics",
                 "--out", str(tmp_path / "cli")]) == 0
    pd.testing.assert_frame_equal(result.to_dataframe("levels"),
                                  pd.read_csv(tmp_path / "cli" / "schedule_levels.csv"),
                                  check_dtype=False, rtol=1e-9)
    stacked = result.to_dataframe()
    assert list(stacked["schedule"].unique()) == ["multi", "levels"] and len(stacked) == 2 * 4
    both = propsched.schedule_mission(mission, PROP, bands="none", mode="multi",
                                      baselines=["optimal"], diagnostics=False)
    assert set(both.schedule_tables()) == {"multi", "three"}
