"""Mode tracking, crossings, no-go bands, nogo.json, the propeller adapter and the CLI."""

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from propsched.cli import main
from propsched.errors import UserError
from propsched.structure.beam import BeamModel
from propsched.structure.campbell import CampbellResult, campbell_sweep, nogo_bands, rpm_grid
from propsched.structure.nogo import NogoBand, load_nogo, load_nogo_document, save_nogo
from propsched.structure.resonance import find_crossings, find_nogo_bands, parse_orders
from propsched.structure.sections import polygon_section_properties
from propsched.structure.stations import STEEL, BladeStations, stations_from_propeller

DATA = Path(__file__).parent / "data" / "beam"


def _uniform(ei_flap, ei_edge, beta=(0.0, 0.0), n=2, hub=0.0):
    r = np.linspace(hub, hub + 1.0, n)
    return BladeStations(r_m=r, mass_per_length_kgpm=np.ones(n), EI_flap_Nm2=np.full(n, ei_flap),
                         EI_edge_Nm2=np.full(n, ei_edge), beta_rad=np.linspace(*beta, n),
                         hub_radius_m=hub, blades=4)


def _southwell_result(f0=47.2, k=1.6, step=100.0):
    rpm = rpm_grid(3000.0, step)
    f = np.sqrt(f0**2 + k * (rpm / 60) ** 2)
    one = np.ones((rpm.size, 1))
    return CampbellResult(rpm, ["flap1"], f[:, None], one, one)


def test_crossing_flap_and_edge_curves_keep_their_names():
    # untwisted uniform beam: edge1 (25.0 rad/s-units at rest) starts above flap2 (22.0) but
    # stiffens less, so flap2 crosses it near Omega ~ 5. eigh returns them sorted; MAC
    # tracking must keep flap2 flapwise (energy fraction 1) and monotone through the crossing.
    model = BeamModel(_uniform(1.0, (25.0 / 3.51602) ** 2), 25)
    omega = np.linspace(0.0, 12.0, 25)
    res = campbell_sweep(model, omega * 30 / math.pi, n_modes=4)
    f2, e1 = res.frequency("flap2"), res.frequency("edge1")
    assert f2[0] < e1[0] and f2[-1] > e1[-1]  # they do cross
    assert np.all(np.diff(f2) > 0) and np.all(np.diff(e1) > 0)
    j2, je = res.mode_names.index("flap2"), res.mode_names.index("edge1")
    assert np.all(res.flap_fraction[:, j2] > 0.999) and np.all(res.flap_fraction[:, je] < 1e-3)
    assert res.mac.min() > 0.99  # shapes change little between steps: confident matches


def test_twisted_blade_tracking_reports_confidence_in_0_1():
    model = BeamModel(_uniform(1.0, 30.0, beta=(0.9, 0.2), n=20, hub=0.3), 20)
    res = campbell_sweep(model, np.linspace(0, 120, 13), n_modes=4)
    # the lowest four at rest, in frequency order, named by strain energy (twist couples
    # them: flap2 sits just below edge1 here)
    assert res.mode_names == ["flap1", "flap2", "edge1", "flap3"]
    assert np.all(np.diff(res.freq_hz[0]) > 0)
    assert np.all((res.mac > 0) & (res.mac <= 1 + 1e-9))
    assert np.all(res.mac[0] == 1.0)


def test_band_edges_and_crossing_match_the_analytic_southwell_solution():
    # f^2 = f0^2 + K n^2 and EO n = (1 +- margin) f have closed-form roots; the cubic spline
    # through 100-rpm samples reproduces them to ~1e-5 rpm, so 0.01 rpm is a loose bound.
    f0, k, m = 47.2, 1.6, 0.02
    bands = find_nogo_bands(_southwell_result(f0, k), [1, 2, 3, 4, 8, 16], m)
    assert [b.engine_order for b in bands] == [16, 8, 4, 3, 2]  # EO 1 never crosses (K > 1)
    for b in bands:
        eo = b.engine_order
        lo = 60 * (1 - m) * f0 / math.sqrt(eo**2 - (1 - m) ** 2 * k)
        hi = 60 * (1 + m) * f0 / math.sqrt(eo**2 - (1 + m) ** 2 * k)
        cr = 60 * f0 / math.sqrt(eo**2 - k)
        assert (b.rpm_min, b.rpm_max, b.crossing_rpm) == pytest.approx((lo, hi, cr), abs=0.01)
        n = b.rpm_min / 60  # the definition holds with equality at the edges
        assert abs(eo * n - math.sqrt(f0**2 + k * n**2)) == pytest.approx(
            m * math.sqrt(f0**2 + k * n**2), abs=1e-4)  # Hz; edges good to ~1e-5 rpm
    cross = find_crossings(_southwell_result(f0, k), [8])
    assert len(cross) == 1 and cross[0].rpm == pytest.approx(bands[1].crossing_rpm, abs=1e-6)


def test_operating_range_keeps_only_bands_that_intersect_it():
    res = _southwell_result()
    all_bands = find_nogo_bands(res, [2, 3, 4, 8, 16], 0.02)
    kept = find_nogo_bands(res, [2, 3, 4, 8, 16], 0.02, operating_range=(800, 3000))
    assert {b.engine_order for b in kept} == {2, 3}
    assert all(b in all_bands for b in kept)  # whole bands, not clipped
    with pytest.raises(UserError, match="operating_range"):
        find_nogo_bands(res, [2], 0.02, operating_range=(900, 800))
    with pytest.raises(UserError, match="margin"):
        find_nogo_bands(res, [2], 1.5)


def test_engine_orders_parse_blade_multiples():
    assert parse_orders("1,2,3,4,B,2B", 8) == [1, 2, 3, 4, 8, 16]
    assert parse_orders(" 3 , b ,4", 4) == [3, 4]
    for bad in ("1,x", "0", "1,,", ""):
        if bad == "1,,":
            assert parse_orders(bad, 2) == [1]
            continue
        with pytest.raises(UserError):
            parse_orders(bad, 8)
    with pytest.raises(UserError, match="blade count"):
        parse_orders("1,B", None)


def test_frequencies_csv_has_hz_and_mac_columns(tmp_path):
    model = BeamModel(_uniform(1.0, 30.0), 10)
    res = campbell_sweep(model, [0.0, 50.0, 100.0], n_modes=4)
    df = pd.read_csv(res.to_csv(tmp_path / "frequencies.csv"))
    # untwisted, EI_edge = 30 EI_flap: flap 3.516, edge 3.516 sqrt(30) = 19.3, flap 22.0, 61.7
    assert list(df.columns) == ["rpm", "flap1_Hz", "edge1_Hz", "flap2_Hz", "flap3_Hz",
                                "flap1_mac", "edge1_mac", "flap2_mac", "flap3_mac"]
    assert df["flap1_Hz"].iloc[0] == pytest.approx(3.51602 / (2 * math.pi), rel=1e-4)


def test_nogo_json_round_trip(tmp_path):
    bands = [NogoBand(2668.0, 2804.0, "flap1", 4, 2736.0), NogoBand(1213, 1275, "flap1", 8, None)]
    p = tmp_path / "nogo.json"
    save_nogo(p, bands, {"propeller": "paper", "margin": 0.02,
                         "operating_range_rpm": [800, 3000], "engine_orders": [4, 8]})
    doc = json.loads(p.read_text())
    assert doc["format_version"] == 1 and doc["operating_range_rpm"] == [800.0, 3000.0]
    assert [b["rpm_min"] for b in doc["bands"]] == [1213.0, 2668.0]  # sorted
    meta, back = load_nogo_document(p)
    assert meta["propeller"] == "paper" and meta["margin"] == 0.02
    assert back == sorted(bands, key=lambda b: b.rpm_min)
    assert back[0].contains(1240) and not back[0].contains(1300)


@pytest.mark.parametrize("text, msg", [
    ("not json", "invalid JSON at line 1"),
    ("[]", "JSON object"),
    ('{"format_version": 2, "bands": []}', "format_version"),
    ('{"format_version": 1}', "'bands' must be a list"),
    ('{"format_version": 1, "bands": [{"rpm_min": 1, "rpm_max": 2, "mode": "f"}]}',
     r"bands\[0\]: missing 'engine_order'"),
    (('{"format_version": 1, "bands": [{"rpm_min": 5, "rpm_max": 2, "mode": "f", '
     '"engine_order": 8}]}'), "rpm_min <= rpm_max"),
    (('{"format_version": 1, "bands": [{"rpm_min": "a", "rpm_max": 2, "mode": "f", '
     '"engine_order": 8}]}'), "rpm_min: expected a finite number"),
    (('{"format_version": 1, "bands": [{"rpm_min": 1, "rpm_max": 2, "mode": "f", '
     '"engine_order": 2.5}]}'), "positive integer"),
])
def test_malformed_nogo_file_is_a_clear_user_error(tmp_path, text, msg):
    p = tmp_path / "nogo.json"
    p.write_text(text)
    with pytest.raises(UserError, match=msg) as exc:
        load_nogo(p)
    assert str(p) in str(exc.value) and "\n" not in str(exc.value)


def _naca(t, n=81):
    beta = np.linspace(0, np.pi, n)
    x = 0.5 * (1 - np.cos(beta))
    yt = 5 * t * (0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3
                  - 0.1036 * x**4)
    return np.vstack([np.stack([x, yt], -1)[::-1], np.stack([x, -yt], -1)[1:]])


class _FakePropeller:
    """Stand-in for propsched.geometry.Propeller with the attributes the adapter uses."""

    name, blades, radius_m, hub_radius_m = "synthetic", 3, 1.0, 0.2

    def __init__(self, twist_deg=(0.0, 0.0), thick=(0.12, 0.12), chord=(0.2, 0.1)):
        s = (np.arange(11) + 0.5) / 11
        self.r = 0.2 + 0.8 * s
        self.chord = chord[0] + (chord[1] - chord[0]) * s
        self.twist = np.radians(twist_deg[0] + (twist_deg[1] - twist_deg[0]) * s)
        self.thick = thick[0] + (thick[1] - thick[0]) * s

    def sections(self):
        return SimpleNamespace(r_m=self.r, chord_m=self.chord, twist_rad=self.twist)

    def section_coordinates(self):
        return np.stack([_naca(t) for t in self.thick])


def test_propeller_adapter_scales_solid_sections_and_uses_the_twist():
    prop = _FakePropeller(twist_deg=(40.0, 10.0))
    st = stations_from_propeller(prop)
    unit = polygon_section_properties(_naca(0.12))
    c_root = np.interp(0.2, prop.r, prop.chord)  # constant extrapolation inboard of section 1
    assert st.hub_radius_m == 0.2 and st.tip_radius_m == 1.0 and st.blades == 3
    assert st.mass_per_length_kgpm[0] == pytest.approx(STEEL.rho_kgpm3 * unit.area * c_root**2)
    assert st.EI_flap_Nm2[0] == pytest.approx(STEEL.E_Pa * unit.I_min * c_root**4)
    assert st.EI_edge_Nm2[0] == pytest.approx(STEEL.E_Pa * unit.I_max * c_root**4)
    # symmetric section: the flapwise principal axis is the chord, at the blade angle
    assert np.degrees(st.beta_rad[[0, -1]]) == pytest.approx(np.degrees(prop.twist[[0, -1]]))


def test_nogo_bands_api_accepts_a_propeller_object():
    bands = nogo_bands(_FakePropeller(), rpm_max=3000, orders="1,2,3,B,2B", margin=0.02)
    assert all(isinstance(b, NogoBand) and b.rpm_min < b.rpm_max for b in bands)
    assert {b.engine_order for b in bands} <= {1, 2, 3, 6}
    assert bands, "a 0.8 m steel blade crosses low engine orders below 3000 rpm"


def _write_sections(path, blades=True):
    r = np.linspace(0.2, 0.95, 8)
    c = 0.25 - 0.15 * (r - 0.2) / 0.75
    unit = polygon_section_properties(_naca(0.15))
    lines = ["# hub_radius_m = 0.2"] + (["# blades = 6"] if blades else [])
    lines.append("span_m,mass_per_length_kgpm,EI_flap_Nm2,EI_edge_Nm2,twist_deg")
    for ri, ci in zip(r, c, strict=True):
        lines.append(f"{ri},{7850 * unit.area * ci**2},{2e11 * unit.I_min * ci**4},"
                     f"{2e11 * unit.I_max * ci**4},{50 - 40 * (ri - 0.2) / 0.75}")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_cli_campbell_writes_frequencies_nogo_and_plots(tmp_path, capsys):
    csv = _write_sections(tmp_path / "blade.csv")
    out = tmp_path / "out"
    rc = main(["campbell", "--sections", str(csv), "--rpm-max", "2500", "--rpm-step", "100",
               "--operating-range", "300,2500", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "flap1_Hz" in text and "no-go bands" in text
    df = pd.read_csv(out / "frequencies.csv")
    assert df["rpm"].iloc[-1] == 2500 and len(df) == 26
    bands = load_nogo(out / "nogo.json")
    assert all(b.rpm_max >= 300 for b in bands)
    assert (out / "campbell.png").stat().st_size > 10_000
    assert (out / "campbell_zoom.png").stat().st_size > 10_000


@pytest.mark.parametrize("extra, msg", [
    (["--orders", "1,Q"], "--orders"),
    (["--rpm-step", "-5"], "--rpm-step"),
    (["--operating-range", "900,100"], "--operating-range"),
    (["--margin", "0"], "--margin"),
    (["--zoom", "700"], "--zoom"),
    (["--E-GPa", "70"], "--E-GPa"),
])
def test_cli_campbell_bad_input_exits_2_with_one_line(tmp_path, capsys, extra, msg):
    csv = _write_sections(tmp_path / "blade.csv")
    rc = main(["campbell", "--sections", str(csv), "--out", str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and msg in err and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()  # validated before anything is written


def test_cli_campbell_needs_blade_count_for_b_orders(tmp_path, capsys):
    csv = _write_sections(tmp_path / "blade.csv", blades=False)
    rc = main(["campbell", "--sections", str(csv), "--out", str(tmp_path / "o")])
    assert rc == 2 and "blade count" in capsys.readouterr().err


def test_band_definition_applied_to_paper_table3_reproduces_its_crossings():
    # The paper's own Table 3 curves with |EO n - f| <= 0.02 f give its crossings at 1244 and
    # 2736 rpm (to 1 rpm) in the 800-3000 rpm operating range. Its published bands
    # (1213-1275, 2668-2804) are crossing * (1 -+ 0.025); the stated 2 % frequency margin
    # gives 1215-1273 and 2676-2797, so band edges agree to 10 rpm only.
    df = pd.read_csv(DATA / "oliveira2025_table3_blade_frequencies.csv")
    names = ["flap1", "edge1", "flap2", "edge2"]
    f = df[[f"{n}_Hz" for n in names]].to_numpy()
    res = CampbellResult(df["rpm"].to_numpy(float), names, f, np.ones_like(f), np.ones_like(f))
    bands = find_nogo_bands(res, parse_orders("1,2,3,4,B,2B", 8), 0.02, (800, 3000))
    assert [(b.mode, b.engine_order) for b in bands] == [("flap1", 8), ("flap1", 4)]
    assert [b.crossing_rpm for b in bands] == pytest.approx([1244, 2736], abs=1.0)
    edges = [x for b in bands for x in (b.rpm_min, b.rpm_max)]
    assert edges == pytest.approx([1213, 1275, 2668, 2804], abs=10.0)
    # the EO 16 crossings between 350 and 750 rpm the paper mentions (Fig. 22)
    low = [c for c in find_crossings(res, [16]) if 350 <= c.rpm <= 750]
    assert len(low) == 3


def _bundled_propeller_or_skip():
    try:
        from propsched.geometry import load_propeller

        prop = load_propeller(None)
        prop.section_coordinates()
    except (ImportError, UserError, OSError) as exc:
        pytest.skip(f"bundled paper propeller / polar database not available: {exc}")
    return prop


def test_bundled_paper_propeller_gives_physical_campbell_curves():
    # Southwell: f^2 = f0^2 + K n^2 with K of order one for the 1st bending mode (1.64 for a
    # uniform cantilever with the paper's hub ratio; below 1 when, as for this 50-78 deg blade
    # angle, the flatwise mode moves mostly in the plane of rotation and the -m Omega^2 v
    # softening offsets the tension). The paper's Table 3 implies K ~ 84 at 1000 rpm.
    from propsched.structure.campbell import campbell

    res = campbell(_bundled_propeller_or_skip(), rpm_max=3000, rpm_step=500)
    f = res.frequency("flap1")
    k = (f[-1] ** 2 - f[0] ** 2) / (res.rpm[-1] / 60) ** 2
    assert 0.0 < k < 2.5
    assert np.all(np.diff(res.freq_hz, axis=0) > 0)
    assert res.mac.min() > 0.8


def test_a_one_element_mesh_runs_without_a_numpy_warning(tmp_path, capsys):
    """campbell --elements 1 printed numpy's 'RuntimeWarning: invalid value encountered in
    divide' and its source line (the flapwise share of a pure torsion mode, 0/0) on stderr of
    a successful run."""
    import warnings

    out = tmp_path / "c"
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        assert main(["campbell", "--elements", "1", "--plots", "none", "--out", str(out)]) == 0
    assert capsys.readouterr().err == ""
    assert (out / "frequencies.csv").is_file() and (out / "nogo.json").is_file()


@pytest.mark.parametrize("extra, msg", [
    # E in Pa where GPa is asked: a blade 1e9 times too stiff was swept before (exit 0)
    (["--E-GPa", "200e9"], "E = 2e+11 GPa is outside 0.05 .. 2000 GPa"),
    # a density in g/cm^3: a blade 1000 times too light was swept before
    (["--density", "7.85"], "density 7.85 kg/m^3 is outside 10 .. 30000 kg/m^3"),
])
def test_a_material_value_in_another_unit_is_refused(tmp_path, capsys, extra, msg):
    out = tmp_path / "o"
    rc = main(["campbell", "--plots", "none", "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and err.count("\n") == 1 and not out.exists()


def test_a_requirements_material_in_another_unit_is_refused(tmp_path):
    from propsched.design.requirements import PAPER_REQUIREMENTS_FILE, load_requirements

    path = tmp_path / "r.toml"
    path.write_text(PAPER_REQUIREMENTS_FILE.read_text().replace(
        'material = "steel"', 'material = "steel"\nE_GPa = 2e11'))
    with pytest.raises(UserError, match="E = 2e\\+11 GPa is outside"):
        load_requirements(path)


def test_an_unstable_blade_says_what_to_check(tmp_path, capsys):
    """The bundled propeller without its shank (a hand edit dropping 'structure') has a
    non-positive eigenvalue at 3000 rpm; the message ended at '(edgewise instability?)' with
    no way forward."""
    doc = json.loads((Path(__file__).resolve().parents[1] / "src" / "propsched" / "data"
                      / "paper_propeller.json").read_text())
    doc.pop("structure")
    path = tmp_path / "p.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "o"
    assert main(["campbell", str(path), "--plots", "none", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and not out.exists()
    assert "non-positive eigenvalue at 3000 rpm" in err
    assert "check the blade's root and section properties" in err and "--rpm-max" in err
