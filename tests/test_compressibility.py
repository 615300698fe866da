"""Mach correction of the section polars (propsched.compressibility) against independent
references: linearised potential-flow theory (Prandtl-Glauert), XROTOR's drag-rise law (Drela,
xaero.f CLCDCM) and AeroSandbox's NeuralFoil compressible path (an independent critical-Mach
estimate from the section's pressure distribution; tests/data/compressibility/README.md)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from propsched.compressibility import LOCK_DMACH, SectionMach, compressible, drag_divergence_mach
from propsched.errors import UserError
from propsched.geometry import blend_polars
from propsched.polars import load_database, polar_from_csv

DATA = Path(__file__).parent / "data" / "compressibility"
RE = 3e6  # the reference sweeps' Reynolds number (a turboprop tip at takeoff)


def _section_table(name: str, model: str = "karman-tsien", re: float = RE):
    """The BEM's polar table (one section) of a database airfoil, Mach-corrected."""
    db = load_database()
    return blend_polars([db.polar(db.polar_index(name, re))], np.ones((1, 1)), model)


def _karman_tsien_lift(cl0: float, mach, tc: float):
    """Karman-Tsien lift of an independent two-surface model, written out here: mean surface
    pressures Cp0 = -2 t/c -+ cl0/2 (elliptic-section thickness suction, even loading split),
    each Cp = Cp0 / (sqrt(1 - M^2) + M^2 / (1 + sqrt(1 - M^2)) Cp0 / 2) (von Karman 1941)."""
    out = []
    for m in np.atleast_1d(mach):
        b = math.sqrt(1.0 - m * m)
        kt = [cp / (b + m * m / (1.0 + b) * cp / 2.0) for cp in (-2 * tc + cl0 / 2,
                                                                  -2 * tc - cl0 / 2)]
        out.append(kt[0] - kt[1])
    return np.array(out)


def _at(table, alpha_deg: float, mach):
    mach = np.asarray(mach, dtype=float)
    alpha = np.full((*mach.shape, 1), math.radians(alpha_deg))
    cl, cd = table(alpha, mach[..., None])
    return cl[..., 0], cd[..., 0]


def _reference(name: str, alpha_deg: float) -> pd.DataFrame:
    ref = pd.read_csv(DATA / "aerosandbox_mach_sweep.csv", comment="#")
    return ref[(ref.airfoil == name) & (ref.alpha_deg == alpha_deg)].reset_index(drop=True)


def _divergence(mach, cd) -> float:
    """Drag-divergence Mach: first Mach where dcd/dM reaches 0.1 (linear interpolation)."""
    slope = np.gradient(cd, mach)
    k = int(np.argmax(slope >= 0.1))
    assert k > 0, "no drag divergence in the sweep"
    return float(np.interp(0.1, slope[k - 1:k + 1], mach[k - 1:k + 1]))


def test_lift_rises_like_prandtl_glauert_below_critical_and_drag_stays():
    """NACA 0012 at alpha 2 deg, model "prandtl-glauert": below the critical Mach the lift
    grows by 1/sqrt(1 - M^2) (linearised subsonic theory) and the profile drag does not change
    (no wave drag). The independent AeroSandbox path gives the same lift rise within 3 % (it
    softens the Prandtl-Glauert factor: its beta^2 is a soft-max of +-(1 - M^2), 2.8 % lower
    lift at 0.6)."""
    table = _section_table("naca0012", "prandtl-glauert")
    mach = np.array([0.0, 0.3, 0.5, 0.6])
    cl, cd = _at(table, 2.0, mach)
    assert cl[0] > 0.15
    np.testing.assert_allclose(cl / cl[0], 1.0 / np.sqrt(1.0 - mach**2), rtol=1e-12)
    np.testing.assert_allclose(cd, cd[0], rtol=1e-12)
    crit = drag_divergence_mach(cl[-1], 0.12) - LOCK_DMACH
    assert mach[-1] < crit  # all points really are subcritical
    ref = _reference("naca0012", 2.0)
    ref_ratio = np.interp(mach[1:], ref.mach, ref.cl) / np.interp(0.3, ref.mach, ref.cl)
    np.testing.assert_allclose(cl[1:] / cl[1], ref_ratio, rtol=0.03)


@pytest.mark.parametrize(("name", "alpha_deg"), [("naca0012", 2.0), ("naca4412", 2.0),
                                                  ("naca4412", 6.0)])
def test_lift_follows_karman_tsien_in_a_mach_sweep(name, alpha_deg):
    """The default model's attached-flow lift against the Karman-Tsien numbers of the
    two-surface model computed here from the Mach-0 lift and t/c (1e-9: the same closed form,
    so a wrong factor or sign fails), over M 0..0.7 while the section stays below its XROTOR
    stall limit; at least Prandtl-Glauert's rise (the suction side dominates) and within
    10 % of it at M 0.6 (the spread the issue quotes, 4-10 %)."""
    table = _section_table(name)
    tc = float(load_database().airfoil_thickness[load_database().airfoil_index(name)])
    mach = np.linspace(0.0, 0.7, 15)
    cl, _ = _at(table, alpha_deg, mach)
    ref = _karman_tsien_lift(float(cl[0]), mach, tc)
    keep = np.abs(ref) <= 10.0 * (0.87 - tc - LOCK_DMACH + (0.1 / 20) ** 0.25 - mach)
    keep &= ref <= float(table.stall[3, 0])  # below the Mach-0 cl_max (not raised)
    assert keep.sum() >= 8
    np.testing.assert_allclose(cl[keep], ref[keep], rtol=1e-9)
    pg = cl[0] / np.sqrt(1.0 - mach**2)
    assert np.all(cl[keep] >= pg[keep] - 1e-12)
    at06 = np.argmin(np.abs(mach - 0.6))
    if keep[at06]:
        assert cl[at06] / pg[at06] - 1.0 < 0.10


def test_stall_lift_is_not_scaled_up_with_mach():
    """NACA 4412, Re 1e6 (the issue's case): at 20 deg (post-stall) the lift stays at its
    Mach-0 value (1.54; Prandtl-Glauert on the whole table gave 2.57 at M 0.8), no angle ever
    lifts above the Mach-0 cl_max, and near the drag-divergence Mach the stall lift drops to
    XROTOR's compressible-stall limit 10 (kappa - t/c - dM_crit + dM_stall - M)."""
    table = _section_table("naca4412", re=1e6)
    tc = float(load_database().airfoil_thickness[load_database().airfoil_index("naca4412")])
    cl_max0 = float(table.stall[3, 0])
    cl20, _ = _at(table, 20.0, np.array([0.0, 0.5, 0.6, 0.7]))
    np.testing.assert_allclose(cl20, cl20[0], rtol=1e-12)
    alpha = np.radians(np.arange(-10.0, 30.0, 0.5))[:, None]
    for m in (0.3, 0.5, 0.6, 0.7, 0.8):
        cl, _ = table(alpha, np.full_like(alpha, m))
        assert np.max(cl) <= cl_max0 + 1e-12
    limit = 10.0 * (0.87 - tc - LOCK_DMACH + (0.1 / 20) ** 0.25 - 0.8)
    cl, _ = _at(table, 10.0, np.array([0.8]))
    assert cl[0] == pytest.approx(limit, rel=1e-6)  # t/c stored as float32


def test_drag_rise_above_critical_follows_xrotor_law():
    """Given the same drag-divergence Mach, the wave drag (Lock's 20 (M - M_crit)^4) matches
    XROTOR's compressibility drag 10 (M - M_crit,x)^3 with M_crit,x = M_dd - (0.002/10)^(1/3)
    (xaero.f: CDMFACTOR 10, MEXP 3, CDMDD 0.002) within 0.0015 + 15 % from 0.03 below to 0.1
    above M_dd: two independently fitted empirical laws; a wrong exponent or offset would
    differ by 2-10x there."""
    table = _section_table("naca0012")
    _, cd0 = _at(table, 2.0, np.array([0.0]))
    mach = np.linspace(0.60, 0.85, 251)
    cl, cd = _at(table, 2.0, mach)
    m_dd = drag_divergence_mach(cl, 0.12)
    rise = cd - cd0[0]
    xrotor = 10.0 * np.maximum(mach - (m_dd - (0.002 / 10.0) ** (1.0 / 3.0)), 0.0) ** 3
    window = (mach >= m_dd - 0.03) & (mach <= m_dd + 0.10)
    assert window.sum() > 50
    assert np.all(np.abs(rise - xrotor)[window] <= 0.0015 + 0.15 * xrotor[window])
    above = mach >= m_dd + 0.05
    assert np.all(rise[above] > 0.01)  # a real drag rise, not a rounding effect


@pytest.mark.parametrize(("name", "alpha_deg"), [("naca0012", 0.0), ("naca0012", 2.0),
                                                  ("naca64210", 1.0), ("m5", 2.0),
                                                  ("naca653218", 2.0)])
def test_drag_divergence_mach_agrees_with_pressure_based_estimate(name, alpha_deg):
    """Korn's M_dd (from t/c and cl) against AeroSandbox's (from NeuralFoil's minimum pressure
    coefficient) on the same section at fixed alpha: within 0.05, the spread between empirical
    drag-divergence estimates (measured: 0.012-0.047 apart). Both with Prandtl-Glauert lift
    (AeroSandbox's): the drag-rise models are compared at the same lift."""
    table = _section_table(name, "prandtl-glauert")
    mach = np.arange(0.30, 0.9201, 0.001)
    _, cd = _at(table, alpha_deg, mach)
    ours = _divergence(mach, cd)
    ref = _reference(name, alpha_deg)
    theirs = _divergence(ref.mach.to_numpy(), ref.cd.to_numpy())
    assert abs(ours - theirs) <= 0.05, (ours, theirs)


def test_reference_mach_of_a_csv_polar_is_removed_before_correcting(tmp_path):
    """A table measured at M_ref = 0.5 returns itself at 0.5 and elsewhere the values of the
    incompressible lift under the lift rule (Prandtl-Glauert here, Karman-Tsien by the
    default); a file with two Mach numbers is a clear user error."""
    alpha = np.arange(-10.0, 12.5, 0.5)
    path = tmp_path / "p.csv"
    pd.DataFrame({"alpha_deg": alpha, "cl": 0.1 * alpha, "cd": 0.01 + 1e-4 * alpha**2,
                  "mach": 0.5}).to_csv(path, index=False)
    polar = polar_from_csv(path, thickness=0.10)
    assert polar.mach_ref == 0.5
    table = blend_polars([polar], np.ones((1, 1)), "prandtl-glauert")
    a = np.full((3, 1), math.radians(4.0))
    cl, cd = table(a, np.array([[0.5], [0.0], [0.6]]))
    assert cl[0, 0] == pytest.approx(0.4, rel=1e-12)
    assert cl[1, 0] == pytest.approx(0.4 * math.sqrt(0.75), rel=1e-12)
    assert cl[2, 0] == pytest.approx(0.4 * math.sqrt(0.75 / 0.64), rel=1e-12)
    assert cd[0, 0] == pytest.approx(0.0116, rel=1e-12)
    kt = blend_polars([polar], np.ones((1, 1)), "karman-tsien")
    cl, _ = kt(a, np.array([[0.5], [0.0], [0.6]]))
    assert cl[0, 0] == pytest.approx(0.4, rel=1e-10)
    assert _karman_tsien_lift(float(cl[1, 0]), 0.5, 0.10)[0] == pytest.approx(0.4, rel=1e-10)
    assert cl[2, 0] == pytest.approx(_karman_tsien_lift(float(cl[1, 0]), 0.6, 0.10)[0],
                                     rel=1e-10)
    two = tmp_path / "two.csv"
    pd.DataFrame({"alpha_deg": [0, 1, 2, 0, 1, 2], "cl": 0.0, "cd": 0.01,
                  "mach": [0.3] * 3 + [0.6] * 3}).to_csv(two, index=False)
    with pytest.raises(UserError, match="one value"):
        polar_from_csv(two)
    with pytest.raises(UserError, match="thickness"):
        blend_polars([polar_from_csv(path)], np.ones((1, 1)), True)


def test_symbolic_and_numeric_correction_agree():
    """The CasADi form (NLP) is the numpy form: value at a supercritical point."""
    ca = pytest.importorskip("casadi")
    from propsched.bem.backend import CasadiOps

    sec = SectionMach(np.array(0.1), np.array(0.87), np.array(0.0))
    stall = (0.05, -0.2, 0.25, -1.0, 1.4)  # alpha inside the stall angles
    x = ca.SX.sym("x", 3)
    f = ca.Function("f", [x], list(compressible(x[0], x[1], x[2],
                                                SectionMach(0.1, 0.87, 0.0), CasadiOps(),
                                                stall=stall)))
    got = [float(v) for v in f([0.3, 0.008, 0.76])]
    ref = compressible(0.3, 0.008, 0.76, sec, stall=stall)
    np.testing.assert_allclose(got, [float(ref[0]), float(ref[1])], rtol=1e-14)
    assert float(ref[1]) > 0.009  # supercritical: wave drag present


def test_rejected_airfoil_message_says_why_and_suggests_similar_sections():
    db = load_database()
    reason, thickness, camber = db.rejected["e63"]
    assert reason == "too_thin" and 0.03 < thickness < 0.06 and camber > 0.03
    with pytest.raises(UserError) as err:
        db.airfoil_index("e63")
    text = str(err.value)
    assert "thinner than the 6 % t/c" in text and "e635" not in text
    suggested = text.split("camber: ")[1].split(";")[0].split(", ")
    assert len(suggested) == 5
    for name in suggested:
        i = db.airfoil_index(name)
        assert abs(db.airfoil_thickness[i] - thickness) < 0.03
        assert abs(db.airfoil_camber[i] - camber) < 0.02
