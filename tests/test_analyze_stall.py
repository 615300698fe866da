"""Stall reported the same way everywhere (issue 20 item 6): ``analyze`` (CLI, API, CSV) counts
per point the blade sections outside their polar's trusted angle-of-attack range and says
``stalled (k/S ...)`` instead of ``ok``, by the rule the schedule enforces on every step."""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import propsched
from propsched.analysis import stall_status
from propsched.bem import OK, Operating, Rotor, analyze
from propsched.cli import main
from propsched.geometry import load_propeller
from propsched.polars import load_database

#: expected figures and constructed cases of these tests were derived with the former polar
#: physics (tests/conftest.py); under the default ones (issue 22) they need regenerating
pytestmark = pytest.mark.usefixtures("former_polars")

ROOT = Path(__file__).resolve().parents[1]
BUNDLED = ROOT / "src" / "propsched" / "data" / "paper_propeller.json"
#: examples/analyze_propeller.py: the bundled propeller at 2000 rpm, 1000 m, offset 0
RPM, ALTITUDE, SPEEDS = 2000.0, 1000.0, [40.0, 80.0, 120.0]


def _hand_outside_counts(phi: np.ndarray, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """Sections outside their trusted range per point, computed from the propeller file and
    the polar database directly: alpha = (twist + pitch) - phi (the BEM's convention,
    bem/equations.py: alpha = theta - phi), each section's trusted range the intersection of
    those of the two airfoil stations it is blended from. Also returns the smallest distance
    [deg] of any section's alpha from its range's nearer edge (inside or out), so that no
    verdict hangs on a tolerance."""
    data = json.loads(BUNDLED.read_text())
    r = np.array(data["sections"]["r_over_R"])
    twist = np.radians(data["sections"]["twist_deg"])
    db = load_database()
    st_r = np.array([s["r_over_R"] for s in data["stations"]])
    polars = [db.polar(db.polar_index(s["airfoil"], s["re"])) for s in data["stations"]]
    lo, hi = np.empty(r.size), np.empty(r.size)
    for i, x in enumerate(r):
        k = np.searchsorted(st_r, x, side="right") - 1
        used = [k] if math.isclose(x, st_r[k]) else [k, k + 1]
        lo[i] = max(polars[j].alpha_trusted_min for j in used)
        hi[i] = min(polars[j].alpha_trusted_max for j in used)
    alpha = twist + pitch - phi  # (points, sections)
    excess = np.maximum(alpha - hi, lo - alpha)
    return (excess > 0).sum(axis=1), float(np.degrees(np.abs(excess).min()))


def test_analyze_says_stalled_with_the_section_count_and_exits_0(tmp_path, capsys):
    out = tmp_path / "perf.csv"
    assert main(["analyze", "--rpm", f"{RPM:g}", "--velocity", ",".join(f"{v:g}" for v in
                                                                    SPEEDS),
                 "--altitude", f"{ALTITUDE:g}", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    table = pd.read_csv(out)
    # the element solution of the same points, and the angles checked by hand
    prop = load_propeller()
    res = analyze(Rotor.from_propellers([prop]),
                  Operating.flight(SPEEDS, [RPM] * 3, [ALTITUDE] * 3), 0.0)
    assert np.all(res.status[0] == OK)
    hand, gap = _hand_outside_counts(res.phi[0], 0.0)
    # no alpha within 0.05 deg of an edge: far beyond the range check's 1e-9 rad tolerance
    # and the inflow solution's convergence, so the counts below are not tolerance effects
    assert gap > 0.05
    assert list(hand) == [31, 16, 0]
    assert list(table["sections_outside_trusted_alpha"]) == list(hand)
    assert list(table["status"]) == ["stalled (31/31 sections outside trusted alpha)",
                                     "stalled (16/31 sections outside trusted alpha)", "ok"]
    assert "stalled (31/31 sections outside trusted alpha)" in printed
    assert "2 of 3 points not ok" in printed


def test_the_api_table_and_the_example_carry_the_same_status(capsys, monkeypatch):
    table = propsched.analyze(None, rpm=RPM, velocity_mps=SPEEDS, altitude_m=ALTITUDE,
                              pitch_offset_deg=0).to_dataframe()
    assert list(table["sections_outside_trusted_alpha"]) == [31, 16, 0]
    import runpy

    monkeypatch.setattr("sys.argv", ["analyze_propeller.py"])  # print only, write nothing
    runpy.run_path(str(ROOT / "examples" / "analyze_propeller.py"), run_name="__main__")
    lines = capsys.readouterr().out.splitlines()
    at_40 = next(t for t in lines if t.split()[:1] == ["40.000"])
    assert "1202" in at_40 and at_40.rstrip().endswith(
        "stalled (31/31 sections outside trusted alpha)")


def test_analyze_ok_means_the_schedules_trusted_alpha_check_passes(tmp_path):
    # the schedule's exact-BEM table of the same points (thrust = the analysed thrust, so the
    # re-trim keeps the blade angle) flags the same points as outside the trusted range
    from propsched.schedule import export
    from propsched.schedule.mission import load_mission

    prop = load_propeller()
    table = propsched.analyze(prop, rpm=RPM, velocity_mps=SPEEDS, altitude_m=ALTITUDE,
                              pitch_offset_deg=0).to_dataframe()
    path = tmp_path / "m.csv"
    path.write_text("step,phase,altitude_m,velocity_mps,thrust_N\n" + "".join(
        f"{k + 1},climb,{ALTITUDE},{v},{t}\n"
        for k, (v, t) in enumerate(zip(SPEEDS, table["thrust_N"], strict=True))))
    mission = load_mission(path)
    steps = export.fixed_table(Rotor.from_propellers([prop]), mission, np.full(3, RPM),
                               np.zeros(3), prop.twist75_rad, np.ones(3, bool))
    assert np.allclose(steps.pitch, 0.0, atol=1e-6)
    assert list(steps.alpha_trusted) == list(table["sections_outside_trusted_alpha"] == 0)


def test_negative_stall_and_bem_failures_keep_their_own_words():
    class Res:  # two points of two sections: one below its range, one BEM failure
        status = np.array([[OK, 3]])
        alpha = np.radians([[[-20.0, 2.0], [30.0, 30.0]]])
        alpha_trusted = np.array([[[False, True], [False, False]]])
        sections_outside_trusted = alpha_trusted.__invert__().sum(axis=-1)

    class Polars:
        alpha_trusted_max = np.radians([[15.0, 15.0]])

    assert list(stall_status(Res, Polars)[0]) == [
        "negative stall (1/2 sections outside trusted alpha)", "beyond-data"]


def test_the_performance_plot_marks_stalled_points(tmp_path, monkeypatch):
    import propsched.plots as plots
    from propsched.analysis import performance_groups

    figures = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: figures.append(fig))
    table = propsched.analyze(None, rpm=RPM, velocity_mps=SPEEDS, altitude_m=ALTITUDE,
                              pitch_offset_deg=0).to_dataframe()
    plots.plot_performance(performance_groups(table), tmp_path / "p.png")
    crosses = [ln for ln in figures[0].axes[0].lines if ln.get_marker() == "x"]
    assert sum(len(ln.get_xdata()) for ln in crosses) == 2  # the 40 and 80 m/s points
    assert np.allclose(sorted(crosses[0].get_xdata()),
                       sorted(table.J[table.status != "ok"]))
