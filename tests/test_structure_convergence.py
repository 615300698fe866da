"""Campbell modes converged by default (issue 20, item 5): the mesh refinement and its report,
the Ritz-reduced band search, the sections-CSV header keys with digits, band names that do
not depend on ``--modes`` and band edges rounded outward."""

import math

import numpy as np
import pytest

from propsched.structure.beam import BeamModel, RitzReduction, adapted_nodes
from propsched.structure.campbell import (
    MESH_TOLERANCE,
    blade_stations,
    campbell_sweep,
    converged_model,
    rpm_grid,
    sweep_blade,
)
from propsched.structure.nogo import NogoBand, load_nogo, outward, save_nogo
from propsched.structure.resonance import find_nogo_bands, parse_orders
from propsched.structure.stations import read_sections_csv

RPM = rpm_grid(3000.0, 100.0)


@pytest.fixture(scope="module")
def bundled():
    return blade_stations(None)


def test_adapted_mesh_puts_short_elements_in_the_shank_blend(bundled):
    nodes = adapted_nodes(bundled, 50)
    shank = bundled.meta["shank"]
    tip = bundled.tip_radius_m
    blend = (nodes[:-1] >= shank["end_r_over_R"] * tip) & \
        (nodes[1:] <= shank["blend_end_r_over_R"] * tip)
    lengths = np.diff(nodes)
    assert nodes[0] == bundled.hub_radius_m and nodes[-1] == tip
    assert np.all(lengths > 0)
    # the shortest elements sit where GJ and EI fall ~100x: the end of the shank blend
    uniform = (tip - bundled.hub_radius_m) / 50
    assert blend[int(np.argmin(lengths))]
    assert lengths.min() < 0.2 * uniform < 0.5 * lengths.max()


def test_default_mesh_is_converged_and_says_so(bundled):
    model, conv = converged_model(bundled, RPM, 16, 0.02)
    assert conv.converged and conv.max_change < MESH_TOLERANCE
    assert conv.elements == model.n_elements == 2 * conv.compared_with
    assert "converged" in conv.headline()
    # beyond the pair the check compared: a mesh of twice as many elements again
    ref = BeamModel(bundled, 2 * conv.elements, mesh="adapted")
    for rpm in (0.0, 3000.0):
        w = rpm * math.pi / 30
        f, f_ref = model.frequencies(w, 5), ref.frequencies(w, 5)
        assert np.max(np.abs(f / f_ref - 1)) < MESH_TOLERANCE
    # the peer rotating-beam code: torsion1 73.09 / 73.08 Hz at rest (401 / 801
    # nodes); the paper's 25 elements gave 75.4 Hz
    f0 = model.frequencies(0.0, 5)
    assert abs(f0[2] / 73.08 - 1) < MESH_TOLERANCE


def test_ritz_reduced_model_matches_full_solves_between_swept_rpm(bundled):
    model = BeamModel(bundled, 30, mesh="adapted")
    res = campbell_sweep(model, RPM, 16, 0.02)
    red = RitzReduction(model, res.ritz_basis)
    n = res.sorted_hz.shape[1]
    for rpm in (50.0, 1234.5, 2950.0):  # between sweep points
        w = rpm * math.pi / 30
        f_full, f_red = model.frequencies(w, n), red.frequencies(w, n)
        # Rayleigh-Ritz: upper bounds, error second order in the basis gap
        assert np.all(f_red >= f_full * (1 - 1e-12))
        assert np.max(f_red / f_full - 1) < 1e-6


def test_sections_header_keys_with_digits_are_read(tmp_path):
    path = tmp_path / "tip.csv"
    path.write_text("# blades = 3\n# tip_mass_kg = 0.5\n# tip_inertia_flap_kgm2 = 0.001\n"
                    "# tip_inertia_edge_kgm2 = 0.002\n# tip_inertia_torsion_kgm2 = 0.003\n"
                    "span_m,mass_per_length_kgpm,EI_flap_Nm2,EI_edge_Nm2,twist_deg\n"
                    "0.1,2.0,1e3,1e5,30\n1.0,1.0,5e2,5e4,10\n")
    tip = read_sections_csv(path).tip
    assert (tip.inertia_flap_kgm2, tip.inertia_edge_kgm2, tip.inertia_torsion_kgm2) == \
        (0.001, 0.002, 0.003)


def _key(band):
    return (band.engine_order, round(band.crossing_rpm or band.rpm_min))


def test_band_names_do_not_depend_on_the_number_of_tracked_modes(bundled):
    # with --modes 2 only flap1 and edge1 are tracked, but the band search covers every
    # branch below 2B: a torsion or flap2 band must keep its own name
    eos = parse_orders("1,2,3,4,B,2B", bundled.blades)
    model = BeamModel(bundled, 25)
    full = {_key(b): b.mode for b in find_nogo_bands(campbell_sweep(model, RPM, max(eos)),
                                                     eos)}
    few = {_key(b): b.mode for b in find_nogo_bands(campbell_sweep(model, RPM, n_modes=2),
                                                    eos)}
    shared = set(full) & set(few)
    assert len(shared) >= 15
    assert {k: few[k] for k in shared} == {k: full[k] for k in shared}
    assert {"torsion1", "flap2"} <= {few[k] for k in shared}


def test_band_edges_are_rounded_outward(tmp_path):
    band = NogoBand(1000.0006, 1099.9994, "flap1", 2, 1050.0)
    save_nogo(tmp_path / "nogo.json", [band], {"propeller": "x", "margin": 0.02})
    back = load_nogo(tmp_path / "nogo.json")[0]
    assert back.rpm_min <= band.rpm_min and back.rpm_max >= band.rpm_max
    assert back.rpm_max - back.rpm_min < band.rpm_max - band.rpm_min + 0.002
    assert outward(1075.9, 1128.2) == (1075.0, 1129.0)


@pytest.mark.slow
def test_bundled_bands_at_default_settings_within_half_a_percent_of_200_elements(bundled):
    eos = parse_orders("1,2,3,4,B,2B", bundled.blades)
    default = find_nogo_bands(sweep_blade(bundled, RPM, max(eos)), eos)
    fine = find_nogo_bands(campbell_sweep(BeamModel(bundled, 200), RPM, max(eos)), eos)
    assert len(default) == len(fine)
    for a, b in zip(default, fine, strict=True):
        assert (a.mode, a.engine_order) == (b.mode, b.engine_order)
        if b.crossing_rpm is not None:
            assert abs(a.crossing_rpm / b.crossing_rpm - 1) < 0.005
