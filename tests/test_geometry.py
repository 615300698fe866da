"""Propeller JSON round trip, validation messages, blending and user polar CSVs."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from propsched.errors import UserError
from propsched.geometry import (
    blend_weights,
    load_propeller,
    paper_station_positions,
    propeller_from_json,
    section_positions,
)
from propsched.polars import ALPHA_GRID_RAD, polar_from_csv

PROPS = Path(__file__).parent / "data" / "props"


def _doc():
    return json.loads((PROPS / "apc_10x5.json").read_text())


def test_json_round_trip_preserves_the_propeller(tmp_path):
    prop = load_propeller(PROPS / "apc_10x5.json")
    out = tmp_path / "copy.json"
    prop.save(out)
    data = json.loads(out.read_text())
    data["stations"] = [dict(s, polar_csv=str(PROPS / s["polar_csv"])) for s in data["stations"]]
    again = propeller_from_json(data)
    np.testing.assert_allclose(again.chord_m, prop.chord_m)
    np.testing.assert_allclose(again.twist_rad, prop.twist_rad, atol=1e-9)
    assert again.blades == prop.blades and again.diameter_m == prop.diameter_m


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.pop("diameter_m"), "missing field 'diameter_m'"),
    (lambda d: d.update(blades="8"), "'blades' must be an integer"),
    (lambda d: d.update(diameter_m=-1.0), "diameter_m must lie in"),
    (lambda d: d.update(format_version=9), "unsupported format_version"),
    (lambda d: d["sections"].update(chord_m=[0.1]), "same length"),
    (lambda d: d["sections"].update(r_over_R=list(reversed(d["sections"]["r_over_R"]))),
     "must increase"),
    (lambda d: d["stations"].reverse(), "sorted by increasing"),
    # a misspelt optional field was silently ignored before (the station's polar Re, the
    # operating envelope fell back to the defaults)
    (lambda d: d["stations"][0].update(Thickness=d["stations"][0].pop("thickness")),
     r"x.json: stations\[0\]: field 'Thickness' is not a propeller field; did you mean "
     r"thickness\?"),
    (lambda d: d.update(operatng={"rpm": [800, 2000]}),
     "field 'operatng' is not a propeller field; did you mean operating"),
    (lambda d: d["sections"].update(twist_dg=d["sections"].pop("twist_deg")),
     "field 'twist_dg' is not a propeller field; did you mean twist_deg"),
])
def test_bad_propeller_json_gives_clear_error(mutate, message):
    doc = _doc()
    mutate(doc)
    with pytest.raises(UserError, match=message):
        propeller_from_json(doc, where="x.json")


def test_an_unknown_propeller_field_is_ignored_with_a_warning():
    """A field no propeller JSON has (a note of where the blade came from) is ignored, with
    one warning naming it: the propeller is the one without it."""
    from propsched.errors import InputWarning

    doc = _doc()
    doc["notes"] = "scanned blade, 2026"
    doc["stations"][1]["source"] = "wind tunnel"
    with pytest.warns(InputWarning) as seen:
        prop = propeller_from_json(doc, where="x.json")
    assert [str(w.message) for w in seen] == [
        "x.json: field(s) notes ignored (not propeller fields)",
        "x.json: stations[1]: field(s) source ignored (not propeller fields)"]
    plain = propeller_from_json(_doc(), where="x.json")
    assert prop.stations == plain.stations and np.array_equal(prop.chord_m, plain.chord_m)


def test_invalid_json_text_names_line_and_column(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "propsched.propeller",\n "blades": }')
    with pytest.raises(UserError, match=r"bad.json: invalid JSON at line 2"):
        load_propeller(bad)


def test_blend_weights_are_linear_and_sum_to_one():
    stations = paper_station_positions(0.225)
    sections = section_positions(0.225)
    w = blend_weights(stations, sections)
    assert w.shape == (31, 4)
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    # linear blend reproduces a linear function of radius exactly
    np.testing.assert_allclose(w @ stations, sections)
    assert np.count_nonzero(w > 1e-12, axis=1).max() <= 2


def test_sections_integrate_over_the_whole_blade():
    prop = load_propeller(PROPS / "apc_10x5.json")
    s = prop.sections()
    assert s.dr_m.sum() == pytest.approx(prop.radius_m - prop.hub_radius_m)


def test_polar_csv_resampled_and_ranges_from_data():
    p = polar_from_csv(PROPS / "naca4412_re5e4.csv")
    assert p.cl.shape == ALPHA_GRID_RAD.shape
    i0 = int(np.argmin(np.abs(ALPHA_GRID_RAD)))
    assert 0.3 < p.cl[i0] < 0.7  # cambered NACA 4412 at 0 deg
    assert p.alpha_trusted_min == pytest.approx(math.radians(-60))
    assert 0 < p.alpha_max_ld < math.radians(12)


def test_polar_csv_errors_name_row_and_column(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("alpha_deg,cl,cd\n0,0.1,0.01\n1,abc,0.01\n2,0.3,0.01\n")
    with pytest.raises(UserError, match=r"line 3, column cl: 'abc'"):
        polar_from_csv(f)
    f.write_text("# from a wind tunnel\n\nalpha_deg,cl,cd\n0,0.1,0.01\n1,0.2,x\n")
    with pytest.raises(UserError, match=r"line 5, column cd"):  # the file's line number
        polar_from_csv(f)
    f.write_text("alpha_deg;CL;CD\n0;0.1;0.01\n")
    with pytest.raises(UserError, match=r"found 'alpha_deg;CL;CD' \(one column: is the file "
                                        r"separated by ';'"):
        polar_from_csv(f)
    f.write_text("alpha,cl,cd\n0,0.1,0.01\n")
    with pytest.raises(UserError, match=r"missing column.*found 'alpha', 'cl', 'cd'.*alpha_deg"):
        polar_from_csv(f)


def test_polar_csv_column_names_any_case(tmp_path):
    f = tmp_path / "upper.csv"
    f.write_text("Alpha_deg,CL,CD,RE\n-5,-0.4,0.012,1e6\n0,0.1,0.01,1e6\n5,0.6,0.012,1e6\n")
    p = polar_from_csv(f)
    assert p.re == 1e6
    i0 = int(np.argmin(np.abs(ALPHA_GRID_RAD)))
    assert p.cl[i0] == pytest.approx(0.1) and p.cd[i0] == pytest.approx(0.01)


def test_an_unknown_airfoil_is_named_with_its_file_and_station(tmp_path):
    """The message named the airfoil only ('unknown airfoil ...'): not which file, nor
    which of its stations."""
    doc = json.loads((Path(__file__).resolve().parents[1] / "src" / "propsched" / "data"
                      / "paper_propeller.json").read_text())
    doc["stations"][2]["airfoil"] = "nosuchfoil"
    path = tmp_path / "p.json"
    path.write_text(json.dumps(doc))
    prop = load_propeller(path)
    for build in (prop.polar_table, prop.section_coordinates):
        with pytest.raises(UserError) as exc:
            build()
        r = doc["stations"][2]["r_over_R"]
        assert str(exc.value).startswith(f"{path}: stations[2] (r/R = {r:g}): unknown airfoil "
                                         "'nosuchfoil'")
        assert exc.value.file == str(path)
