"""One no-go band type: the Campbell analysis' NogoBand and the schedule's merged Band share
one edge convention (the edges are allowed operating points, within EDGE_TOL_RPM), and
merging overlapping bands keeps every cause."""

import numpy as np

from propsched.schedule.branch import Band, band_index, bands_from_nogo
from propsched.structure.nogo import EDGE_TOL_RPM, NogoBand


def test_nogo_band_and_schedule_band_agree_at_the_edges():
    rpm = np.array([1212.0, 1213.0, 1213.0 + 0.5 * EDGE_TOL_RPM, 1213.5, 1244.0, 1274.5,
                    1275.0 - 0.5 * EDGE_TOL_RPM, 1275.0, 1276.0])
    inside = [False, False, False, True, True, True, False, False, False]
    nogo = NogoBand(1213.0, 1275.0, "flap1", 8, 1244.0)
    (band,) = bands_from_nogo([nogo])
    assert isinstance(band, NogoBand)
    assert nogo.contains(rpm).tolist() == inside == band.contains(rpm).tolist()
    assert bool(nogo.contains(1244.0)) and not bool(nogo.contains(1275.0))  # scalars too


def test_merging_keeps_every_cause_and_a_single_band_as_it_was():
    bands = bands_from_nogo([NogoBand(2668.0, 2804.0, "edge2", 16, 2696.0),
                             NogoBand(1213.0, 1275.0, "flap1", 8, 1244.0),
                             NogoBand(2700.0, 3000.0, "flap1", 1, None)])
    assert [(b.rpm_min, b.rpm_max) for b in bands] == [(1213.0, 1275.0), (2668.0, 3000.0)]
    assert [b.label for b in bands] == ["flap1 EO8", "edge2 EO16 + flap1 EO1"]
    assert bands[0].crossing_rpm == 1244.0 and bands[0].name == "1213-1275 rpm"
    assert band_index([1000.0, 1250.0, 2668.0, 2900.0], bands).tolist() == [-1, 0, -1, 1]


def test_a_band_made_by_hand_names_itself():
    assert Band(1650.0, 1750.0, "test band").label == "test band"
    assert Band(1650.0, 1750.0).label == ""


def test_bands_covering_the_whole_rpm_range_name_the_step_and_range(tmp_path, capsys):
    """A nogo.json whose band covers every rpm the step may fly (a hand-edited band,
    500-4000 rpm) read 'outside the no-go bands: no rpm outside the no-go bands flies it':
    no step, no range."""
    import json
    from pathlib import Path

    from propsched.cli import main

    mission = tmp_path / "m.csv"
    mission.write_text("step,phase,altitude_m,velocity_mps,thrust_N\n1,cruise,1000,60,1200\n")
    nogo = tmp_path / "nogo.json"
    nogo.write_text(json.dumps({"format_version": 1, "bands": [
        {"rpm_min": 500.0, "rpm_max": 4000.0, "mode": "flap1", "engine_order": 2}]}))
    prop = Path(__file__).resolve().parent / "data" / "schedule" / "test_propeller.json"
    out = tmp_path / "out"
    code = main(["schedule", str(mission), "--propeller", str(prop), "--nogo", str(nogo),
                 "--mode", "multi", "--plots", "none", "--no-diagnostics", "--rpm-min", "800",
                 "--rpm-max", "3000", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and not out.exists()
    assert "step 1: the no-go bands cover its whole rpm range 800.." in err, err
