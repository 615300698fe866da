"""Every saving printed or stored compares schedules under the same constraints (issue 21
item 4): the 'no structural constraint' figures relaxed multi against relaxed 3-speed, the
'bands enforced' ones band-enforced against band-enforced; a fixed-rpm baseline with a level
inside a band has no band-enforced saving.

The bands are placed on the cruise and descent levels of the test mission's own relaxed
3-speed schedule (a first run without bands), so the relaxed and band-enforced 3-speed
schedules differ and a mixed comparison would show, whatever the polar physics puts the
levels at; every figure is recomputed from the written schedule CSVs (equal steps: energy
ratios are power sums)."""

import contextlib
import io
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from schedule_cases import write_nogo

from propsched.cli import main

DATA = Path(__file__).resolve().parent / "data" / "schedule"
PROP = str(DATA / "test_propeller.json")
MISSION = (DATA / "eight_steps.csv").read_text()  # 8 steps, every rpm level
#: half-width of the bands put on the relaxed 3-speed levels [rpm]
HALF_WIDTH = 30.0
#: CSV power has 4 decimals in kW (0.1 W): savings recomputed from it agree to ~1e-5 %
PCT_TOL = 1e-4


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("savings")
    mission = tmp / "mission.csv"
    mission.write_text(MISSION)
    free = tmp / "free"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["schedule", str(mission), "--propeller", PROP, "--nogo", "none",
                     "--mode", "three", "--plots", "none", "--no-diagnostics",
                     "--out", str(free)]) == 0
    three = pd.read_csv(free / "schedule_three.csv")
    levels = [float(three.rpm[three.phase == ph].iloc[0]) for ph in ("cruise", "descent")]
    bands = [(r - HALF_WIDTH, r + HALF_WIDTH) for r in levels]  # the named cruise level
    # of the fixed-rpm baseline below sits inside the first band
    nogo = write_nogo(tmp / "nogo.json", bands)
    out = tmp / "out"
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        code = main(["schedule", str(mission), "--propeller", PROP, "--nogo", str(nogo),
                     "--mode", "both",
                     "--levels", f"climb=2532,cruise={levels[0]:.0f},descent=1500",
                     "--plots", "none", "--no-diagnostics", "--out", str(out)])
    assert code == 0
    power = {name: pd.read_csv(out / f"schedule_{name}.csv").power_kW.to_numpy()
             for name in ("multi", "multi_unconstrained", "three", "three_unconstrained",
                          "levels")}
    return json.loads((out / "summary.json").read_text()), power, text.getvalue()


def _saving(p_multi, p_base):
    return -100.0 * (p_multi.sum() - p_base.sum()) / p_base.sum()


def test_the_bands_bind_on_the_3_speed_baseline(run):
    _, power, _ = run
    assert power["three"].sum() > power["three_unconstrained"].sum() * (1 + 1e-5)


def test_summary_savings_are_like_for_like(run):
    summary, power, _ = run
    comp = summary["comparison"]
    free = _saving(power["multi_unconstrained"], power["three_unconstrained"])
    band = _saving(power["multi"], power["three"])
    assert comp["energy_saving_unconstrained_percent"] == pytest.approx(free, abs=PCT_TOL)
    assert comp["energy_saving_constrained_percent"] == pytest.approx(band, abs=PCT_TOL)
    # the mixed figure (relaxed multi vs band-enforced 3-speed) is not what is stored
    mixed = _saving(power["multi_unconstrained"], power["three"])
    assert abs(mixed - free) > 10 * PCT_TOL
    for key, (mu, th) in {"unconstrained": ("multi_unconstrained", "three_unconstrained"),
                          "constrained": ("multi", "three")}.items():
        diff = 100.0 * (power[mu] - power[th]) / power[th]
        assert np.allclose(comp[f"per_step_difference_{key}_percent"], diff, atol=1e-4)
        assert comp[f"max_step_saving_{key}_percent"] == pytest.approx(-diff.min(), abs=1e-4)
    d_free = (power["multi_unconstrained"] - power["three_unconstrained"]) \
        / power["three_unconstrained"]
    d_band = (power["multi"] - power["three"]) / power["three"]
    assert comp["step_of_max_saving_unconstrained"] == int(np.argmin(d_free)) + 1
    assert comp["step_of_max_saving"] == int(np.argmin(d_band)) + 1


def test_printed_savings_are_the_stored_ones(run):
    summary, _, text = run
    comp = summary["comparison"]

    def printed(label):
        m = re.search(re.escape(label) + r"\s+(-?[\d.]+)%", text)
        assert m, label
        return float(m.group(1))

    assert printed("energy saving, no structural constraint") == pytest.approx(
        comp["energy_saving_unconstrained_percent"], abs=0.006)
    assert printed("energy saving, no-go bands enforced") == pytest.approx(
        comp["energy_saving_constrained_percent"], abs=0.006)
    step = comp["step_of_max_saving_unconstrained"]
    assert printed(f"largest step saving, no constraint (step {step})") == pytest.approx(
        comp["max_step_saving_unconstrained_percent"], abs=0.006)
    assert printed(f"largest step saving, bands enforced (step {comp['step_of_max_saving']})"
                   ) == pytest.approx(comp["max_step_saving_constrained_percent"], abs=0.006)


def test_a_baseline_level_inside_a_band_has_no_band_enforced_saving(run):
    summary, power, text = run
    c = summary["baselines"]["levels"]["comparison"]
    assert c["constrained_like_for_like"] is False
    assert c["energy_saving_constrained_percent"] is None  # nan in JSON
    assert c["energy_saving_unconstrained_percent"] == pytest.approx(
        _saving(power["multi_unconstrained"], power["levels"]), abs=PCT_TOL)
    assert re.search(r"levels\s+[\d.]+%\s+n/a", text)
