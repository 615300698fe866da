"""Rotating tapered twisted beam FE against published cantilever frequencies and identities."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from propsched.errors import UserError
from propsched.structure.beam import BeamModel
from propsched.structure.stations import BladeStations, read_sections_csv

DATA = Path(__file__).parent / "data" / "beam"


def _uniform(ei_flap=1.0, ei_edge=100.0, m=1.0, length=1.0, hub=0.0, beta=(0.0, 0.0), n=2):
    r = np.linspace(hub, hub + length, n)
    return BladeStations(r_m=r, mass_per_length_kgpm=np.full(n, m),
                         EI_flap_Nm2=np.full(n, ei_flap), EI_edge_Nm2=np.full(n, ei_edge),
                         beta_rad=np.linspace(beta[0], beta[1], n), hub_radius_m=hub)


def _family(model, omega, family, count, n_modes=16):
    f, v = model.solve(omega, n_modes)
    frac = model.bending_energy_split(v)
    sel = frac > 0.5 if family == "flap" else frac <= 0.5
    return 2 * np.pi * f[sel][:count]


def test_uniform_rotating_cantilever_matches_wright_1982_first_three_flap_modes():
    # Wright et al. (1982) to 3 decimals; 25 Hermite elements are converged to < 3e-5, so the
    # 0.5 % requirement leaves the table's rounding (<= 1.5e-4) as the only real difference.
    ref = pd.read_csv(DATA / "wright1982_uniform_cantilever_flap_delta0.csv")
    model = BeamModel(_uniform(), 25)  # m = EI = L = 1: Omega = Omega_bar
    worst = 0.0
    for row in ref.itertuples(index=False):
        w = _family(model, row.Omega_bar, "flap", 3)
        err = np.abs(w / np.array([row.omega1_bar, row.omega2_bar, row.omega3_bar]) - 1)
        worst = max(worst, err.max())
    assert worst < 5e-3
    assert worst < 3e-4  # what the model actually achieves (table rounding)


def _tapered_reference():
    df = pd.read_csv(DATA / "double_tapered_cantilever_nonrotating_ijmme2015_table1.csv")
    df.columns = ["mode", "tau_h", "tau_b", "rr", "dtm"]
    # documented typo: DTM 38.4920 at mode 2, tau_h = tau_b = 0.4 -> Rayleigh-Ritz 20.05
    ref = pd.to_numeric(df["dtm"], errors="coerce")
    ref = ref.where(ref.notna(), df["rr"])
    return df.assign(ref=ref)


def test_non_rotating_double_tapered_cantilever_within_one_percent():
    # b and h linear -> A quadratic, I quartic; the element uses linear A and I between nodes
    # (paper Eqs. 16-20), an O(h^2) error: 0.18 % worst (tau = 0.8, tip I = 0.16 % of root)
    # with 25 elements, well inside the 1 % asked for.
    df = _tapered_reference()
    x = np.linspace(0.0, 1.0, 401)
    worst = 0.0
    for (th, tb), grp in df.groupby(["tau_h", "tau_b"]):
        b, h = 1 - tb * x, 1 - th * x
        st = BladeStations(r_m=x, mass_per_length_kgpm=b * h, EI_flap_Nm2=b * h**3,
                           EI_edge_Nm2=100 * b * h**3, beta_rad=0 * x, hub_radius_m=0.0)
        w = _family(BeamModel(st, 25), 0.0, "flap", 3)
        for row in grp.itertuples(index=False):
            worst = max(worst, abs(w[int(row.mode) - 1] / row.ref - 1))
    assert worst < 0.01
    assert worst < 0.003


def test_lead_lag_of_uniform_beam_follows_flap_frequency_minus_omega_squared():
    # omega_lag^2 = omega_flap^2(Omega; EI_lag) - Omega^2; Wright's flap values with EI_lag
    # give an independent reference; same 0.5 % as the flap case (first two lag modes).
    ref = pd.read_csv(DATA / "wright1982_uniform_cantilever_flap_delta0.csv")
    model = BeamModel(_uniform(ei_flap=400.0, ei_edge=1.0), 25)  # edgewise EI = 1
    for row in ref.itertuples(index=False):
        w = _family(model, row.Omega_bar, "edge", 2)
        expect = np.sqrt(np.array([row.omega1_bar, row.omega2_bar]) ** 2 - row.Omega_bar**2)
        assert w == pytest.approx(expect, rel=5e-3)
    # and exactly (to round-off) against the model's own flap solution with the same EI
    flap = BeamModel(_uniform(ei_flap=1.0, ei_edge=400.0), 25)
    for om in (0.0, 3.0, 10.0):
        wf = _family(flap, om, "flap", 3)
        we = _family(model, om, "edge", 3)
        assert we**2 == pytest.approx(wf**2 - om**2, rel=1e-9)


def test_hub_offset_stiffens_flap_modes_by_southwell_coefficient():
    # Southwell: omega^2 = omega_0^2 + K Omega^2; Bir (2009) / Wright give K ~ 1.17 for the
    # 1st flap mode at zero hub offset and K grows ~ linearly with delta = R_hub / L.
    om = 2.0
    k0 = (_family(BeamModel(_uniform(), 25), om, "flap", 1)[0] ** 2 - 3.51602**2) / om**2
    k1 = (_family(BeamModel(_uniform(hub=1.0), 25), om, "flap", 1)[0] ** 2 - 3.51602**2) / om**2
    assert k0 == pytest.approx(1.17, abs=0.02)
    assert k1 > k0 + 1.0  # delta = 1 adds ~1.5


def test_isotropic_section_is_insensitive_to_pretwist():
    # EI_flap = EI_edge: rotating the section changes nothing (I_xy = 0, I_x = I_y)
    plain = BeamModel(_uniform(ei_flap=1.0, ei_edge=1.0), 20)
    twisted = BeamModel(_uniform(ei_flap=1.0, ei_edge=1.0, beta=(0.0, 1.5), n=30), 20)
    for om in (0.0, 5.0):
        assert twisted.solve(om, 6)[0] == pytest.approx(plain.solve(om, 6)[0], rel=1e-9)


def test_constant_setting_angle_does_not_change_non_rotating_frequencies():
    # a uniformly rotated section: same principal stiffnesses, same eigenvalues at Omega = 0
    base = BeamModel(_uniform(ei_flap=1.0, ei_edge=30.0), 20)
    set30 = BeamModel(_uniform(ei_flap=1.0, ei_edge=30.0, beta=(0.5, 0.5)), 20)
    assert set30.solve(0.0, 6)[0] == pytest.approx(base.solve(0.0, 6)[0], rel=1e-9)
    # ... but the in-plane softening sees the setting angle once rotating
    assert set30.solve(8.0, 1)[0][0] != pytest.approx(base.solve(8.0, 1)[0][0], rel=1e-4)


def test_pretwist_couples_flap_and_edge_motion():
    untwisted = BeamModel(_uniform(ei_flap=1.0, ei_edge=25.0), 25)
    twisted = BeamModel(_uniform(ei_flap=1.0, ei_edge=25.0, beta=(0.0, np.radians(60)), n=40),
                        25)
    # untwisted: bending planes decouple exactly, every mode is pure v or pure w
    _f, v = untwisted.solve(4.0, 6)
    vv, ww = untwisted.nodal_displacements(v)
    assert np.all(np.minimum(np.abs(vv).max(0), np.abs(ww).max(0)) < 1e-12)
    # twisted: the 1st flapwise mode also moves in-plane (|v_tip/w_tip| ~ 0.3 here)
    _f, v = twisted.solve(4.0, 6)
    vv, ww = twisted.nodal_displacements(v)
    ratio = np.abs(vv[-1, 0] / ww[-1, 0])
    assert 0.05 < ratio < 5
    frac = twisted.bending_energy_split(v)
    assert 0.5 < frac[0] < 1.0 - 1e-6  # still flap-dominated, but no longer pure


def test_twisted_tapered_rotating_blade_converges_with_mesh_refinement():
    # Hermite elements: frequency error falls ~h^2..h^4 here (properties linear per element);
    # require monotone convergence 10 -> 25 -> 50 and |f25 - f50| < 0.1 % for 4 modes.
    x = np.linspace(0.3, 1.3, 60)
    taper = 1 - 0.6 * (x - 0.3)
    st = BladeStations(r_m=x, mass_per_length_kgpm=taper**2, EI_flap_Nm2=taper**4,
                       EI_edge_Nm2=40 * taper**4, beta_rad=np.radians(50 - 35 * (x - 0.3)),
                       hub_radius_m=0.3)
    f = {n: BeamModel(st, n).solve(6.0, 4)[0] for n in (10, 25, 50)}
    e10 = np.abs(f[10] / f[50] - 1)
    e25 = np.abs(f[25] / f[50] - 1)
    assert np.all(e25 < e10)
    assert np.all(e25 < 1e-3)


def test_sections_csv_reads_header_hub_and_blades(tmp_path):
    p = tmp_path / "blade.csv"
    p.write_text("# hub_radius_m = 0.2\n# blades: 3\n"
                 "span_m,mass_per_length_kgpm,EI_flap_Nm2,EI_edge_Nm2,twist_deg\n"
                 "0.1,5,100,1000,40\n0.3,4,80,900,30\n1.0,1,10,200,10\n")
    st = read_sections_csv(p)
    assert st.hub_radius_m == 0.2 and st.blades == 3
    assert st.r_m[0] == 0.2  # inboard row replaced by an interpolated root station
    assert st.mass_per_length_kgpm[0] == pytest.approx(4.5)
    assert np.degrees(st.beta_rad[-1]) == pytest.approx(10)
    assert read_sections_csv(p, hub_radius_m=0.05).hub_radius_m == 0.05


@pytest.mark.parametrize("body, msg", [
    ("span_m,mass_per_length_kgpm,EI_flap_Nm2,EI_edge_Nm2\n0.1,1,1,1\n", "missing column"),
    (("span_m,mass_per_length_kgpm,EI_flap_Nm2,EI_edge_Nm2,twist_deg\n0.1,1,1,1,0\n"
     "0.2,x,1,1,0\n"), "line 3, column mass_per_length_kgpm"),
    (("span_m,mass_per_length_kgpm,EI_flap_Nm2,EI_edge_Nm2,twist_deg\n0.2,1,1,1,0\n"
     "0.1,1,1,1,0\n"), "line 3, column span_m"),
    (("span_m,mass_per_length_kgpm,EI_flap_Nm2,EI_edge_Nm2,twist_deg\n0.1,1,-1,1,0\n"
     "0.2,1,1,1,0\n"), "line 2, column EI_flap_Nm2"),
    ("span_m,mass_per_length_kgpm,EI_flap_Nm2,EI_edge_Nm2,twist_deg\n0.1,1,1,1,0\n", "at least 2"),
])
def test_bad_sections_csv_is_one_line_user_error(tmp_path, body, msg):
    p = tmp_path / "bad.csv"
    p.write_text(body)
    with pytest.raises(UserError, match=msg) as exc:
        read_sections_csv(p)
    assert "\n" not in str(exc.value) and str(p) in str(exc.value)


def test_station_sampled_properties_converge_faster_on_a_steep_taper():
    # tau_h = tau_b = 0.8: I falls to 0.16 % of the root value; linear-per-element properties
    # (paper Eqs. 16-20) err 0.18 %, sampling the exact stations at Gauss points ~10x less.
    df = _tapered_reference()
    ref = df[(df.tau_h == 0.8) & (df.tau_b == 0.8)].sort_values("mode")["ref"].to_numpy()
    x = np.linspace(0.0, 1.0, 801)
    b = h = 1 - 0.8 * x
    st = BladeStations(r_m=x, mass_per_length_kgpm=b * h, EI_flap_Nm2=b * h**3,
                       EI_edge_Nm2=100 * b * h**3, beta_rad=0 * x, hub_radius_m=0.0)
    err = {v: np.abs(_family(BeamModel(st, 25, v), 0.0, "flap", 3) / ref - 1).max()
           for v in ("linear", "stations")}
    assert err["stations"] < 0.3 * err["linear"] and err["stations"] < 5e-4
    # with the stations equal to the nodes both variations are the same model
    st2 = _uniform(beta=(0.0, 0.7), n=26)
    a, b = (BeamModel(st2, 25, v).solve(5.0, 6)[0] for v in ("linear", "stations"))
    assert a == pytest.approx(b, rel=1e-12)


def test_frequencies_without_shapes_are_the_eigenvalues_of_solve():
    """The root search's eigenvalue-only solve gives the frequencies of ``solve`` bit for bit
    (so the no-go bands do not depend on which of the two computed them)."""
    model = BeamModel(_uniform(beta=(0.0, 0.6), n=5), 20)
    for omega, k in ((0.0, 6), (3.0, 10), (8.0, 1), (5.0, 79), (5.0, 80), (5.0, None)):
        assert np.array_equal(model.frequencies(omega, k), model.solve(omega, k)[0])
