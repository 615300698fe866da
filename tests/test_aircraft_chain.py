"""The bundled aircraft other than the paper's (aircraft/*.toml with missions/*.csv) run the
whole chain design -> campbell -> schedule, as the README shows, at a small budget."""

import json
from pathlib import Path

import pytest

from propsched.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _chain(tmp_path, aircraft: str, mission: str, study: list[str]):
    d = tmp_path / "d"
    assert main(["design", "--requirements", str(ROOT / "aircraft" / aircraft), *study,
                 "--seeds", "1", "--out", str(d)]) == 0
    summary = json.loads((d / "summary.json").read_text())
    assert summary["n_feasible_evaluations"] >= 1 and (d / "design.json").is_file()
    assert main(["campbell", str(d / "design.json"), "--out", str(d / "c")]) == 0
    assert (d / "c" / "nogo.json").is_file()
    # --mode multi: whether the 3-speed baseline can fly every step is the schedule stage's
    # business (its reliability), not this chain's
    assert main(["schedule", str(ROOT / "missions" / mission), "--propeller",
                 str(d / "design.json"), "--nogo", str(d / "c" / "nogo.json"), "--mode",
                 "multi", "--out", str(d / "s")]) == 0
    s = json.loads((d / "s" / "summary.json").read_text())
    assert (d / "s" / "schedule_multi.csv").is_file()
    return summary, s


def test_electric_trainer_chain(tmp_path, capsys):
    summary, _ = _chain(tmp_path, "velis_class.toml", "velis_class.csv",
                        ["--algorithms", "nsga2", "--pop", "16", "--gen", "3", "--seed", "0"])
    assert summary["objectives"] == ["P_cruise_kW", "P_Toff_kW"]
    # the takeoff power limit of the requirements holds for the selected design
    assert summary["selected"]["P_Toff_kW"] <= 57.6


@pytest.mark.slow  # 34 mission steps per design: ~40 s of design on a loaded 2-core machine
def test_regional_turboprop_chain(tmp_path, capsys):
    summary, _ = _chain(tmp_path, "atr72_class.toml", "atr72_class.csv",
                        ["--algorithms", "nsga2", "--pop", "20", "--gen", "4", "--seed", "1"])
    # the requirements name the PW127-class powertrain: the mission objective is fuel
    assert summary["objectives"] == ["P_Toff_kW", "F_sector_kg"]
    assert summary["selected"]["P_Toff_kW"] <= 2050.0
