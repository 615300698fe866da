"""The analyze subcommand end to end: table, CSV columns, clean errors."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from propsched import analysis
from propsched.analysis import performance_table
from propsched.geometry import load_propeller

PROP = Path(__file__).parent / "data" / "props" / "apc_10x5.json"


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "propsched", *args], capture_output=True,
                          text=True, cwd=cwd, check=False)


def test_help_lists_subcommands():
    out = run("--help")
    assert out.returncode == 0
    for cmd in ("analyze", "polars", "design", "campbell", "schedule"):
        assert cmd in out.stdout


def test_analyze_writes_csv_with_unit_columns(tmp_path):
    csv = tmp_path / "perf.csv"
    out = run("analyze", str(PROP), "--rpm", "5400", "--velocity", "2,5,10", "--out", str(csv))
    assert out.returncode == 0, out.stderr
    table = pd.read_csv(csv)
    assert list(table.columns[:13]) == ["velocity_mps", "altitude_m", "rpm", "pitch_offset_deg",
                                        "beta75_deg", "thrust_N", "torque_Nm", "power_kW", "CT",
                                        "CP", "J", "eta", "tip_mach"]
    assert table.valid.all() and len(table) == 3


def test_analyze_trim_hits_thrust(tmp_path):
    csv = tmp_path / "perf.csv"
    out = run("analyze", str(PROP), "--rpm", "5400", "--velocity", "5", "--thrust-N", "4",
              "--out", str(csv))
    assert out.returncode == 0, out.stderr
    assert abs(pd.read_csv(csv).thrust_N[0] - 4.0) < 1e-3


def test_analyze_user_errors_are_one_line_exit_2(tmp_path):
    csv = tmp_path / "perf.csv"
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{not json")
    cases = [
        ("analyze", str(tmp_path / "missing.json"), "--rpm", "2000", "--velocity", "10"),
        ("analyze", str(bad_json), "--rpm", "2000", "--velocity", "10"),
        ("analyze", str(PROP), "--rpm", "-100", "--velocity", "10", "--out", str(csv)),
        ("analyze", str(PROP), "--rpm", "5400", "--velocity", "5", "--thrust-N", "1e5",
         "--out", str(csv)),
    ]
    for args in cases:
        out = run(*args)
        assert out.returncode == 2, args
        assert "Traceback" not in out.stderr
        assert len(out.stderr.strip().splitlines()) == 1, out.stderr
        assert out.stderr.startswith("propsched: error:")
    assert not csv.exists()


def test_analyze_sweeps_ranges_rpm_and_J_and_plots(tmp_path):
    """Every combination of the rpm, blade angles and advance ratios given (ranges A:B:STEP
    inclusive); the J column equals the requested J (V = J n D); the beta75 column the blade
    angle asked for; one PNG with CT, CP and eta vs J."""
    csv, png = tmp_path / "sweep.csv", tmp_path / "sweep.png"
    out = run("analyze", str(PROP), "--rpm", "4000,6000", "--J", "0.1:0.5:0.2",
              "--beta75-deg", "15:25:10", "--out", str(csv), "--plot", str(png))
    assert out.returncode == 0, out.stderr
    t = pd.read_csv(csv)
    assert len(t) == 2 * 2 * 3
    assert sorted(set(t.rpm)) == [4000, 6000] and sorted(set(t.beta75_deg.round(9))) == [15, 25]
    assert (t.J.round(9).tolist() == [0.1, 0.3, 0.5] * 4)
    assert png.exists() and png.stat().st_size > 10_000


def test_analyze_trims_the_schedule_takeoff_point_and_names_the_binding_bound():
    """The schedule's takeoff point (2725 rpm, 47.3 m/s, 11 137.3 N, blade angle 25.68 deg at
    75 % radius in schedule_multi.csv with Mach-0 polars at the paper's station Reynolds numbers
    from the Ncrit-9 database,
which the old -15..60 deg offset range
    could not reach) is trimmed over the schedule's blade-angle range 0..75
    deg; an out-of-reach thrust names the bound (or stall) that binds; --pitch-deg is refused
    with the new option names."""
    out = run("analyze", "--rpm", "2725", "--velocity", "47.3", "--thrust-N", "11137.3",
              "--compressibility", "off", "--reynolds", "station",
              "--ncrit", "9")  # Mach-0, station-Re polars of the Ncrit-9 database
    assert out.returncode == 0, out.stderr
    row = out.stdout.strip().splitlines()[-1].split()
    assert abs(float(row[4]) - 25.68) < 0.05  # beta75_deg
    low = run("analyze", "--rpm", "2725", "--velocity", "47.3", "--thrust-N", "11137.3",
              "--beta75-max-deg", "20")
    assert low.returncode == 2 and "upper blade-angle bound binds (beta75 20 deg" in low.stderr
    high = run("analyze", "--rpm", "2725", "--velocity", "47.3", "--thrust-N", "100",
               "--beta75-min-deg", "30")
    assert high.returncode == 2 and "lower blade-angle bound binds" in high.stderr
    old = run("analyze", "--rpm", "2725", "--velocity", "47.3", "--pitch-deg", "25.68")
    assert old.returncode == 2 and "--beta75-deg" in old.stderr and "--pitch-offset-deg" in \
        old.stderr


def test_ranges_reject_bad_steps():
    out = run("analyze", str(PROP), "--rpm", "5000", "--velocity", "10:0:1")
    assert out.returncode == 2 and "A <= B" in out.stderr


@pytest.mark.parametrize("trim", [False, True])
def test_a_sweep_in_small_batches_equals_the_sweep_in_one_batch(monkeypatch, trim):
    """``performance_table`` runs large sweeps in batches of ``CHUNK_POINTS`` points (bounded
    memory); the per-element solves are independent, so batching must not change any value."""
    prop = load_propeller(None)
    kwargs = {"velocity_mps": np.linspace(30.0, 110.0, 9), "altitude_m": 1000.0}
    kwargs.update({"thrust_N": 3000.0} if trim else {"beta75_deg": [30.0, 40.0]})
    whole = performance_table(prop, [1600.0, 2000.0, 2400.0], **kwargs)
    monkeypatch.setattr(analysis, "CHUNK_POINTS", 4)
    batched = performance_table(prop, [1600.0, 2000.0, 2400.0], **kwargs)
    assert len(whole) == (27 if trim else 54)
    pd.testing.assert_frame_equal(whole, batched, check_exact=True)


def test_a_point_out_of_the_thrusts_reach_is_a_flagged_row(tmp_path):
    """8000 N at 1600 rpm: out of reach at 30 m/s (the blade stalls first), within reach at
    70 m/s. The whole command failed before; now the sweep is written, the 30 m/s row has
    status unreachable and empty blade angle and power, one warning line counts it, exit 0,
    and the reachable row is the row of a sweep of that point alone, bit for bit."""
    csv = tmp_path / "perf.csv"
    out = run("analyze", "--rpm", "1600", "--velocity", "30,70", "--altitude", "1000",
              "--thrust-N", "8000", "--out", str(csv))
    assert out.returncode == 0, out.stderr
    assert out.stderr.startswith("propsched: warning: 1 of 2 points cannot reach the thrust "
                                 "(status unreachable") and len(out.stderr.splitlines()) == 1
    assert "not reachable at 30.00 m/s and 1600 rpm: the blade stalls" in out.stderr
    assert "1 with the thrust out of reach" in out.stdout
    lines = csv.read_text().splitlines()
    t = pd.read_csv(csv)
    assert t.status[0] == "unreachable" and t.status[1] != "unreachable" and not t.valid[0]
    assert t.loc[0, ["beta75_deg", "power_kW", "thrust_N", "eta"]].isna().all()
    assert t.J[0] > 0 and t.loc[1, ["beta75_deg", "power_kW"]].notna().all()
    alone = tmp_path / "alone.csv"
    assert run("analyze", "--rpm", "1600", "--velocity", "70", "--altitude", "1000",
               "--thrust-N", "8000", "--out", str(alone)).returncode == 0
    assert alone.read_text().splitlines() == [lines[0], lines[2]]


def test_a_sweep_out_of_reach_everywhere_is_still_refused():
    """No point within reach: the one-line error of the first point, exit 2, as before."""
    out = run("analyze", "--rpm", "1600", "--velocity", "30,40", "--altitude", "1000",
              "--thrust-N", "8000")
    assert out.returncode == 2 and len(out.stderr.splitlines()) == 1
    assert out.stderr.startswith("propsched: error: thrust 8000.0 N is not reachable at "
                                 "30.00 m/s and 1600 rpm: the blade stalls below the upper "
                                 "bound")


def test_the_unreachable_warning_names_the_cli_flag():
    """The warning restates the library's parameter (beta75_range_deg[1]) with the flag
    typed, as the error of a sweep out of reach everywhere does."""
    out = run("analyze", "--rpm", "2725,3600", "--velocity", "47.3", "--thrust-N", "11137.3",
              "--beta75-max-deg", "22")
    assert out.returncode == 0, out.stderr
    assert "1 of 2 points cannot reach" in out.stderr and "beta75_range_deg" not in out.stderr
    assert "upper blade-angle bound binds (beta75 22 deg" in out.stderr
    assert "raise --beta75-max-deg or the rpm" in out.stderr
