"""``python -m propsched schedule``: end to end on a small mission, output files and columns,
one-line errors with exit code 2 and no partial output."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from schedule_cases import write_nogo

from propsched.cli import main
from propsched.schedule.export import COLUMNS

DATA = Path(__file__).resolve().parent / "data" / "schedule"
PROP = str(DATA / "test_propeller.json")

MISSION = (DATA / "eight_steps.csv").read_text()  # 8 steps, every rpm level


def _files(tmp_path, mission=MISSION, bands=((1580.0, 1620.0), (1660.0, 1720.0))):
    m = tmp_path / "mission.csv"
    m.write_text(mission)
    return m, write_nogo(tmp_path / "nogo.json", bands)


def test_schedule_both_modes_end_to_end(tmp_path, capsys):
    m, n = _files(tmp_path)
    out = tmp_path / "out"
    code = main(["schedule", str(m), "--propeller", PROP, "--nogo", str(n), "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    # not the paper's mission (no `# reference: paper` line): its figures are not printed
    assert "1.47%" not in text and "1.40%" not in text and "up to 10%" not in text
    for mode in ("multi", "three"):
        df = pd.read_csv(out / f"schedule_{mode}.csv")
        # a fixed-level schedule says which level each step flies (issue 21)
        assert list(df.columns) == list(COLUMNS) + (["rpm_level"] if mode == "three" else [])
        assert len(df) == 8 and list(df.step) == list(range(1, 9))
        assert np.allclose(df.thrust_N, pd.read_csv(m, comment="#").thrust_N)
        for lo, hi in ((1580.0, 1620.0), (1660.0, 1720.0)):
            assert np.all((df.rpm <= lo + 1e-6) | (df.rpm >= hi - 1e-6))
        assert np.all(df.tip_mach <= 0.8 + 1e-9)
        assert set(df.nogo_side) <= {"free", "below", "above"}
        assert set(df.nogo_side) != {"free"}  # the bands catch a relaxed rpm in both modes
    summary = json.loads((out / "summary.json").read_text())
    assert summary["nogo"]["bands"][0]["rpm_min"] == 1580.0
    costs = [c for c in summary["band_costs"] if c["moved"]]
    assert costs and all(c["cost_kWh"] >= -1e-9 for c in costs)
    comp = summary["comparison"]
    # multi cannot need more energy than the three-speed baseline, nor the bands less than the
    # relaxation: exactly so in the NLP's smooth model; in the exact-BEM evaluation reported in
    # the CSVs up to the smooth-vs-exact model error (< 0.2 % of power, measured < 0.02 %)
    mu, th = summary["modes"]["multi"], summary["modes"]["three"]
    assert mu["energy_nlp_smooth_kWh"] <= th["energy_nlp_smooth_kWh"]
    assert comp["energy_saving_unconstrained_percent"] >= -0.05
    assert comp["energy_saving_unconstrained_percent"] >= \
        comp["energy_saving_constrained_percent"] - 0.02
    for mode in ("multi", "three"):
        ver = summary["modes"][mode]["verification"]
        assert ver["max_abs_smooth_vs_exact_power_percent"] < 0.5
        assert ver["max_abs_thrust_error_percent"] < 1e-3
        assert ver["all_sections_in_trusted_alpha"]
    assert len(summary["modes"]["three"]["levels"]) == 3
    pngs = sorted(p.name for p in out.glob("fig*.png"))
    assert pngs == sorted(["fig13_altitude.png", "fig14_velocity.png", "fig15_thrust.png",
                           "fig16_rpm.png", "fig17_power_economy.png", "fig18_eta.png",
                           "fig19_ct_cp.png", "fig20_beta75.png", "fig23_rpm_nogo.png",
                           "fig24_power_economy_nogo.png", "fig_power_map.png"])
    diag = summary["diagnostics"]
    assert set(diag["on_limit_steps"]) == {"multi", "three"}
    assert len(diag["within_1pct_rpm"]) == len(diag["mapped_steps"]) == 8
    assert summary["format_version"] == 2 and summary["baselines"] == {}


def test_single_mode_and_no_bands(tmp_path):
    m, _ = _files(tmp_path)
    out = tmp_path / "o"
    assert main(["schedule", str(m), "--propeller", PROP, "--nogo", "none", "--mode", "multi",
                 "--out", str(out)]) == 0
    assert (out / "schedule_multi.csv").exists() and not (out / "schedule_three.csv").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["nogo"]["bands"] == [] and summary["comparison"] == {}


def test_rate_limits_are_obeyed(tmp_path):
    m, n = _files(tmp_path)
    out = tmp_path / "rl"
    assert main(["schedule", str(m), "--propeller", PROP, "--nogo", str(n), "--mode", "multi",
                 "--max-rpm-step", "400", "--max-pitch-step", "12", "--out", str(out)]) == 0
    df = pd.read_csv(out / "schedule_multi.csv")
    assert np.all(np.abs(np.diff(df.rpm)) <= 400.0 + 1e-6)


@pytest.mark.parametrize("mission, expect", [
    # line 6 of the file: the comment line and the header come first
    (MISSION.replace("4,cruise,3048,114.15,3300", "4,cruise,3048,fast,3300"),
     "line 6, column velocity_mps"),
    (MISSION.replace("5,cruise,3048,114.15,3250", "5,cruise,3048,114.15,90000"),
     "step 5: required 90000.0 N exceeds the max reachable"),
])
def test_errors_are_one_line_exit_2_and_leave_no_output(tmp_path, capsys, mission, expect):
    m, n = _files(tmp_path, mission)
    out = tmp_path / "bad"
    code = main(["schedule", str(m), "--propeller", PROP, "--nogo", str(n), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert expect in err and err.count("\n") == 1
    assert not out.exists() or not any(out.iterdir())


def test_bad_options_and_files(tmp_path, capsys):
    m, _ = _files(tmp_path)
    assert main(["schedule", str(m), "--propeller", PROP, "--rpm-min", "2000", "--rpm-max",
                 "1000", "--nogo", "none"]) == 2
    assert "--rpm-max must exceed --rpm-min" in capsys.readouterr().err
    assert main(["schedule", str(m), "--propeller", PROP, "--nogo",
                 str(tmp_path / "missing.json")]) == 2
    assert "no-go file not found" in capsys.readouterr().err
    # blade dynamics need airfoil shapes; this propeller has polar CSVs only
    assert main(["schedule", str(m), "--propeller", PROP, "--nogo", "auto"]) == 2
    assert "--nogo auto" in capsys.readouterr().err
    # limits that leave no blade section inside its trusted alpha range
    cruise = tmp_path / "cruise.csv"
    cruise.write_text("step,phase,altitude_m,velocity_mps,thrust_N\n1,cruise,3048,114.15,3300\n")
    assert main(["schedule", str(cruise), "--propeller", PROP, "--nogo", "none",
                 "--beta75-min-deg", "0", "--beta75-max-deg", "5"]) == 2
    err = capsys.readouterr().err
    assert "trusted alpha range" in err and "step 1" in err and err.count("\n") == 1


def test_baselines_in_one_run_each_with_csv_economy_and_flags(tmp_path, capsys):
    """--baseline optimal (the three mode), two fixed level sets (one allowed past the
    tip-Mach limit, flagged) and a given rpm column: each its own CSV, figure and economy."""
    mission = MISSION.replace("thrust_N\n", "thrust_N,rpm\n")
    rows = mission.strip().splitlines()
    given = [2600, 2400, 2300, 2200, 2200, 1700, 1700, 1700]
    mission = "\n".join(rows[:2] + [f"{r},{g}" for r, g in zip(rows[2:], given, strict=True)])
    m, n = _files(tmp_path, mission + "\n")
    out = tmp_path / "b"
    assert main(["schedule", str(m), "--propeller", PROP, "--nogo", str(n), "--out", str(out),
                 "--baseline", "optimal", "--baseline", "levels=climb=2300,cruise=90%,"
                 "descent=1700,reference=2300", "--baseline", "levels=climb=2950,cruise=2200,"
                 "descent=2200", "--baseline", "given", "--baseline-past-tip-mach"]) == 0
    text = capsys.readouterr().out
    assert "PAST TIP MACH" in text and "multi vs baseline" in text
    s = json.loads((out / "summary.json").read_text())
    assert set(s["baselines"]) == {"levels", "levels2", "given"}
    assert s["baselines"]["levels"]["levels"] == {"climb": 2300.0, "cruise": 2070.0,
                                                  "descent": 1700.0}
    assert s["baselines"]["levels2"]["past_tip_mach"]
    assert not s["baselines"]["levels"]["past_tip_mach"]
    for name in ("three", "levels", "levels2", "given"):
        df = pd.read_csv(out / f"schedule_{name}.csv")
        level = ["rpm_level"] if name != "given" else []  # fixed levels name each step's
        assert list(df.columns) == list(COLUMNS) + level
    assert list(pd.read_csv(out / "schedule_levels.csv").rpm_level[:3]) == ["climb"] * 3
    assert np.allclose(pd.read_csv(out / "schedule_given.csv").rpm, given)
    for name in ("levels", "levels2", "given"):
        c = s["baselines"][name]["comparison"]
        # fixed rpm cannot beat the optimum; with a level inside a band (kept there) only the
        # no-bands saving is like for like (issue 21 item 4)
        assert c["energy_saving_unconstrained_percent"] > 0
        if s["baselines"][name]["in_band"]:
            assert c["energy_saving_constrained_percent"] is None
            assert c["constrained_like_for_like"] is False
        else:
            assert c["energy_saving_constrained_percent"] > 0
        assert (out / f"fig17_power_economy_{name}.png").exists()


def test_renamed_and_conflicting_options_are_one_line_errors(tmp_path, capsys):
    m, _ = _files(tmp_path)
    for argv, needle in (
            (["--pitch-min-deg", "5"], "--pitch-min-deg was renamed to --beta75-min-deg"),
            (["--mode", "three", "--baseline", "optimal"], "either --mode or --baseline"),
            (["--baseline", "levels"], "needs --levels"),
            (["--baseline", "fastest"], "unknown kind 'fastest'"),
            (["--levels", "climb=3500,cruise=2000,descent=1700"], "outside the rpm range"),
            (["--baseline", "given"], "needs an rpm column")):
        assert main(["schedule", str(m), "--propeller", PROP, "--nogo", "none",
                     "--out", str(tmp_path / "x"), *argv]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, (argv, err)
