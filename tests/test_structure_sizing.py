"""Blade structure of designed propellers (issue 20, items 1, 2, 4): material presets, the
quasi-isotropic laminate, the shank sizing rule and root stress, the requirements'
``[structure]`` table, the design-stage checks and the structure block of a propeller JSON."""

import math
from dataclasses import replace

import numpy as np
import pytest

from propsched.design.requirements import load_requirements, parse_requirements
from propsched.errors import UserError
from propsched.geometry import load_propeller
from propsched.structure.campbell import blade_stations
from propsched.structure.materials import PRESETS, quasi_isotropic
from propsched.structure.sizing import BladeStructure, ShankRule, sized_structure

PAPER = load_propeller(None)
BARE = replace(PAPER, shank=None)
T_BLADE = 11135.0 / 8  # the paper's takeoff thrust per blade


def test_quasi_isotropic_laminate_of_an_isotropic_ply_is_that_material():
    # exact check of the invariants: an isotropic "ply" makes the same material back
    e, nu = 70e9, 0.33
    assert quasi_isotropic(e, e, e / (2 * (1 + nu)), nu) == pytest.approx(
        (e, e / (2 * (1 + nu)), nu), rel=1e-12)
    # T300/5208: Tsai & Hahn (1980) quote E = 69.7 GPa, G = 26.9 GPa, nu = 0.30 for the
    # quasi-isotropic laminate of this ply
    qi = PRESETS["carbon_epoxy_qi"]
    assert qi.E_Pa == pytest.approx(69.7e9, rel=0.005)
    assert qi.G_Pa == pytest.approx(26.9e9, rel=0.005)
    assert qi.allowable_Pa == pytest.approx(0.004 * qi.E_Pa)
    assert all(m.source and m.allowable_Pa for m in PRESETS.values())


def test_shank_rule_reproduces_the_bundled_blade_hand_sizing():
    # the bundled blade's note: 1.07 MN at 3000 rpm needs 56 mm at 430 MPa (860 / 2),
    # thrust bending adds ~30 MPa, "rounded up to 60 mm"; same stations as that shank
    rule = ShankRule(2.0, 0.19, 0.26, 0.40)
    sized, info = sized_structure(BARE, BladeStructure(shank=rule), 3000.0, T_BLADE)
    d = sized.shank.minor_axis_m
    assert 0.056 <= d <= 0.062
    f, m = info["centrifugal_force_kN"] * 1e3, info["bending_moment_Nm"]
    sigma = 4 * f / (math.pi * d**2) + 32 * m / (math.pi * d**3)
    assert 2.0 * sigma <= 860e6 < 2.0 * (4 * f / (math.pi * (d - 1e-3) ** 2)
                                         + 32 * m / (math.pi * (d - 1e-3) ** 3))
    # with the blend end fixed at 0.40 R the narrow MIL airfoil there is the weak section
    assert info["stress_max_r_over_R"] > 0.3 and info["root_stress_margin"] < 1


def test_sized_blade_has_a_root_stress_margin_of_at_least_one():
    sized, info = sized_structure(BARE, BladeStructure(), 2765.0, T_BLADE)
    assert info["blend_end_by_strength"] and info["root_stress_margin"] >= 1.0
    assert sized.shank.blend_end_r_over_R > 0.4  # the fairing runs out past the weak root
    # an explicit, too thin shank is reported, not resized
    _, thin = sized_structure(BARE, BladeStructure(shank=ShankRule(diameter_m=0.03)),
                              2765.0, T_BLADE)
    assert thin["shank_given"] and thin["root_stress_margin"] < 1



def test_mass_per_length_is_the_stations_mass_bit_for_bit():
    # the shank sizing's fixed point uses it in place of full station builds
    from propsched.geometry import Shank
    from propsched.structure.stations import (
        mass_per_length,
        section_table,
        stations_from_propeller,
    )

    table = section_table(BARE)
    shanks = (None, PAPER.shank, Shank(0.19, 0.26, 0.26, 0.05, 0.05),  # no blend length
              Shank(0.15, 0.2, 0.55, 0.07, 0.04))
    for shank in shanks:
        prop = replace(BARE, shank=shank)
        st = stations_from_propeller(prop, PRESETS["carbon_epoxy_qi"], n_stations=57)
        r, m = mass_per_length(prop, PRESETS["carbon_epoxy_qi"], 57, table)
        assert np.array_equal(r, st.r_m) and np.array_equal(m, st.mass_per_length_kgpm)


def _base(structure):
    return {"aircraft": {"propellers": 2},
            "point": [{"name": "toc", "design": True, "altitude_m": 3048.0,
                       "velocity_mps": 114.15, "thrust_N": 3530.0}],
            "variables": {"diameter_mm": [1200, 2000], "blades": [4, 13],
                          "hub_ratio": [0.15, 0.25]},
            **({"structure": structure} if structure is not None else {})}


def test_structure_table_presets_overrides_and_errors(tmp_path):
    def blade(structure):
        return parse_requirements(_base(structure), "a.toml", tmp_path).blade

    assert blade(None).material.name == "structural steel" and blade(None).checks
    b = blade({"material": "aluminium_7075_t6", "safety_factor": 3.0, "checks": False,
               "shank": {"diameter_mm": 80}})
    assert b.material.E_Pa == 71.7e9 and b.shank.safety_factor == 3.0 and not b.checks
    assert b.shank.diameter_m == pytest.approx(0.08) and b.shank.clamp_r_over_R is None
    own = blade({"material": "oak", "E_GPa": 12.0, "density_kgpm3": 700.0,
                 "allowable_MPa": 40.0, "G_GPa": 0.8})
    assert (own.material.E_Pa, own.material.G_Pa, own.material.allowable_Pa) == \
        (12e9, 0.8e9, 40e6)
    with pytest.raises(UserError, match=r"structure\.material.*not a preset"):
        blade({"material": "oak"})
    with pytest.raises(UserError, match="construction"):
        blade({"construction": "foam"})


def test_bundled_files_give_composite_blades_to_the_aircraft_and_steel_to_the_paper():
    assert load_requirements(None).blade.material is PRESETS["steel"]
    for f in ("aircraft/atr72_class.toml", "aircraft/velis_class.toml"):
        req = load_requirements(f)
        assert req.blade.material is PRESETS["carbon_epoxy_qi"] and req.blade.source


def test_design_checks_are_constraints_on_by_default_and_switchable(tmp_path):
    from propsched.design.front import paper_design_variables
    from propsched.design.problem import DesignProblem

    req = replace(load_requirements(None), c_over_R=(0.02, 0.4), reynolds="off")
    problem = DesignProblem(req)
    assert {"stress", "flap_1p"} <= set(problem.constraints)
    ev = problem.evaluate_batch(paper_design_variables(problem))
    g = dict(zip(problem.constraints, ev.G[0], strict=True))
    # the paper blade, sized: margin ~1.01 at its 2765 rpm tip-Mach cap; flap1 (11 Hz at
    # rest) far above 1/rev at 1000 rpm, crossing it at ~2935 rpm only (beyond the cap)
    assert -0.05 < g["stress"] <= 0.0 and g["flap_1p"] < 0
    off = DesignProblem(replace(req, blade=replace(req.blade, checks=False)))
    assert not {"stress", "flap_1p"} & set(off.constraints)


def test_propeller_json_structure_block_round_trips_and_sets_the_campbell_material(tmp_path):
    from propsched.design.structural import with_structure

    req = load_requirements("aircraft/velis_class.toml")
    prop = with_structure(req, replace(BARE, name="velis-like"))
    prop.save(tmp_path / "design.json")
    back = load_propeller(str(tmp_path / "design.json"))
    block = back.structure_info
    assert block["material"]["rho_kgpm3"] == 1600.0 and block["construction"] == "solid"
    assert block["sizing"]["shank_diameter_mm"] == back.shank.minor_axis_m * 1e3
    st = blade_stations(str(tmp_path / "design.json"))
    assert st.meta["rho_kgpm3"] == 1600.0 and st.meta["E_Pa"] == pytest.approx(69.7e9, 0.005)
    assert np.isclose(st.hub_radius_m, back.shank.clamp_r_over_R * back.radius_m)


def test_first_flap_rho_increases_with_rpm_so_the_range_ends_give_g_flap_1p():
    # design.structural: lambda_1 is concave in Omega^2, so rho = (rpm/60)/f_1 of the lowest
    # mode increases with rpm and the two end solves give the g of any sampling with the ends
    from propsched.design.structural import StructuralChecks
    from propsched.structure._blas import single_blas_thread
    from propsched.structure.beam import BeamModel
    from propsched.structure.stations import TipMass, with_overrides

    blades = [(None, BARE), ("aircraft/velis_class.toml", replace(BARE, diameter_m=1.8)),
              ("aircraft/atr72_class.toml", replace(BARE, hub_ratio=0.3,
                                                    chord_m=0.7 * BARE.chord_m))]
    for file, prop in blades:
        req = load_requirements(file)
        checks = StructuralChecks(req)
        _, _, rpm_max, st = checks.design(prop)
        top = max(rpm_max, checks.rpm_lo + 1.0)
        extra = with_overrides(st, TipMass(0.5, 0.01, 1e-4, 1e-4, 1e-4), math.radians(5))
        for stations in (st, extra):  # precone and a tip mass: K still affine in Omega^2
            model = BeamModel(stations, req.blade.elements, mesh="adapted")
            rpm = np.linspace(10.0, 1.5 * top, 60)
            f1 = np.array([model.frequencies(r * math.pi / 30, 1)[0] for r in rpm])
            assert np.all(np.diff(rpm / 60 / f1) > 0), file
            # the checks' first-mode solver: the dense lowest frequency to the ~1e-7 the
            # problem defines it to (BeamModel.first_frequencies), rho increasing as well
            fast = model.first_frequencies(rpm * math.pi / 30)
            assert np.allclose(fast, f1, rtol=1e-6, atol=0), file
            assert np.all(np.diff(rpm / 60 / fast) > 0), file
        # the former 5 dense samples over the range: the same g within what the first
        # frequency's precision moves it by (~1e-7 relative in rho, / margin)
        model = BeamModel(st, req.blade.elements, mesh="adapted")
        rpm = np.linspace(checks.rpm_lo, top, 5)
        with single_blas_thread():
            f1 = np.array([model.frequencies(r * math.pi / 30, 1)[0] for r in rpm])
        rho = rpm / 60 / f1
        m = req.blade.margin
        g5 = min(1 + m - rho.min(), rho.max() - (1 - m)) / m
        g = checks.evaluate([prop], np.array([0.8 * top]))["g_flap_1p"][0]
        assert abs(g - g5) <= 1e-4 * max(1.0, abs(g5)), file


def test_first_frequencies_certify_the_lowest_mode_and_fall_back_to_the_dense_solve():
    from propsched.design.structural import StructuralChecks
    from propsched.structure.beam import BeamModel

    checks = StructuralChecks(load_requirements(None))
    _, _, rpm_max, st = checks.design(BARE)
    model = BeamModel(st, 40, mesh="adapted")
    om = rpm_max * math.pi / 30
    f, shapes = model.solve(om, 6)
    ke, kw, mb = model._banded()
    # a start block without the first mode (modes 2-5, M-orthogonal to it) converges to the
    # second eigenvalue; the inertia certificate rejects it (the dense solve decides)
    lam, _ = model._first_eigenvalue(ke + om**2 * kw, mb, shapes[:, 1:5].copy())
    assert lam is None
    assert np.isclose(model.first_frequencies([om])[0], f[0], rtol=1e-6, atol=0)
    # K(Omega) not positive definite (softening made to win): the dense path raises
    model.K_omega2 = model.K_omega2 - 50.0 * model.M
    model._band = None
    with pytest.raises(UserError, match="non-positive eigenvalue"):
        model.first_frequencies([om])


def _sized_models():
    """(model, design-point-like omega) of sized paper, Velis-class and ATR-class blades, one
    with a tip mass and precone as well (test_first_flap_rho_increases_... blades)."""
    from propsched.design.structural import StructuralChecks
    from propsched.structure.beam import BeamModel
    from propsched.structure.stations import TipMass, with_overrides

    blades = [(None, BARE), ("aircraft/velis_class.toml", replace(BARE, diameter_m=1.8)),
              ("aircraft/atr72_class.toml", replace(BARE, hub_ratio=0.3,
                                                    chord_m=0.7 * BARE.chord_m))]
    for file, prop in blades:
        req = load_requirements(file)
        _, _, rpm_max, st = StructuralChecks(req).design(prop)
        extra = with_overrides(st, TipMass(0.5, 0.01, 1e-4, 1e-4, 1e-4), math.radians(5))
        for stations in (st, extra):
            for share in (0.0, 0.6, 1.0):
                yield (BeamModel(stations, req.blade.elements, mesh="adapted"),
                       share * rpm_max * math.pi / 30)


def test_lowest_modes_match_the_dense_generalised_eigenproblem():
    # BeamModel.lowest_modes (certified Lanczos on the banded matrices) against LAPACK's
    # dense solution of K phi = omega^2 M phi on the assembled matrices: frequencies to 1e-6
    # relative (the problem defines them to ~1e-7: K's condition number ~1e11), the same
    # shapes (|phi^T M phi_dense| = 1 for mass-normalised shapes) and energy families
    import scipy.linalg

    for model, om in _sized_models():
        fast = model.lowest_modes(om, 4)
        assert fast is not None
        f, shapes = fast
        k = model.stiffness(om)
        lam, vec = scipy.linalg.eigh(k, model.M, subset_by_index=[0, 3])
        assert np.allclose(f, np.sqrt(lam) / (2 * math.pi), rtol=1e-6, atol=0)
        overlap = np.abs(np.sum(shapes * (model.M @ vec), axis=0))  # eigh: M-normalised
        assert np.allclose(overlap, 1.0, atol=1e-6)
        assert np.array_equal(np.argmax(model.strain_energy_split(shapes), axis=1),
                              np.argmax(model.strain_energy_split(vec), axis=1))


def test_lowest_modes_certificate_rejects_a_missing_mode_and_the_checks_fall_back():
    from propsched.design import structural
    from propsched.structure.beam import BeamModel, _negative_eigenvalues

    # the inertia count of the certificate: Bunch-Kaufman 1x1 and 2x2 pivots
    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 30):
        a = rng.standard_normal((n, n))
        for mat in (a + a.T, np.kron(np.eye(n), [[0.0, 1.0], [1.0, 0.0]])):
            assert _negative_eigenvalues(mat) == np.sum(np.linalg.eigvalsh(mat) < 0)
    assert _negative_eigenvalues(np.zeros((3, 3))) is None

    checks = structural.StructuralChecks(load_requirements(None))
    _, _, rpm_max, st = checks.design(BARE)
    model = BeamModel(st, 40, mesh="adapted")
    om = rpm_max * math.pi / 30
    f = model.solve(om, 8)[0]
    lam = (2 * math.pi * f) ** 2
    # the certificate counts the eigenvalues below sigma = (1 + 1e-3) lambda_k: 4 for the
    # lowest 4, but 5 for Ritz values that had missed the first mode (modes 2-5)
    assert model._modes_below(om, (1 + 1e-3) * lam[3]) == 4
    assert model._modes_below(om, (1 + 1e-3) * lam[4]) == 5
    fast = model.lowest_modes(om, 4)
    assert np.allclose(fast[0], f[:4], rtol=1e-6, atol=0)
    dense = structural.design_point_modes(model, om)
    assert np.array_equal(dense[0], fast[0])
    # a count that is not 4 (here made so): not certified, the design-point modes are the
    # dense 8, the same first 4 families
    model._modes_below = lambda omega, sigma: 5
    assert model.lowest_modes(om, 4) is None
    f_d, fam_d = structural.design_point_modes(model, om)
    assert f_d.size == 8 and np.array_equal(f_d, f)
    assert np.array_equal(fam_d[:4], dense[1]) and np.allclose(dense[0], f_d[:4], rtol=1e-6)
    # K(Omega) not positive definite (softening made to win): None, and the dense path raises
    model = BeamModel(st, 40, mesh="adapted")
    model.K_omega2 = model.K_omega2 - 50.0 * model.M
    assert model.lowest_modes(om, 4) is None
    with pytest.raises(UserError, match="non-positive eigenvalue"):
        structural.design_point_modes(model, om)
