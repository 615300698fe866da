"""BEM against independent references: CCBlade's analytic propeller (code verification) and
the UIUC wind-tunnel measurements of APC Thin Electric propellers (validation), with the
measured-propeller polar and with the shipped polar database at the default settings."""

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from bem_cases import DATA, apc_10x5_rotor, ccblade_rotor, sea_level_ops

from propsched.bem import LossModel, analyze
from propsched.config import RunConfig, use
from propsched.polars import ALPHA_GRID_DEG, load_database

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import compare_measured_props as measured_props

sys.path.pop(0)

NO_LOSS = LossModel(tip=False, hub=False)
CASE = DATA / "ccblade_analytic_prop"


def test_bem_matches_ccblade_analytic_thrust_and_torque_sweep():
    ref = pd.read_csv(CASE / "caseA_a4s_analytic_prop_T_Q_vs_V.csv")
    res = analyze(ccblade_rotor(), sea_level_ops(ref.Vinf_m_s.to_numpy(), 2100.0), 0.0, NO_LOSS)
    # 1e-4 relative; the absolute floor (5e-3 N, 5e-4 N m: ~1e-6 of the peak loads) covers
    # the reference's own convergence level where T and Q cross zero near V = 35 m/s
    np.testing.assert_allclose(res.thrust[0], ref.thrust_N, rtol=1e-4, atol=5e-3)
    np.testing.assert_allclose(res.torque[0], ref.torque_Nm, rtol=1e-4, atol=5e-4)
    assert np.all(res.converged)


def test_bem_matches_ccblade_nondimensional_point():
    res = analyze(ccblade_rotor(), sea_level_ops([20.0], 2100.0), 0.0, NO_LOSS)
    # CCBlade's own tolerances for these values are 1e-7 / 1e-8 / 1e-6 absolute
    assert res.CT[0, 0] == pytest.approx(0.056110238632657, abs=1e-7)
    assert res.CQ[0, 0] == pytest.approx(0.004337202960642, abs=1e-8)
    assert res.eta[0, 0] == pytest.approx(0.735350632777002, abs=1e-6)


def test_bem_matches_ccblade_cambered_station_values():
    res = analyze(ccblade_rotor(math.radians(-3.0)), sea_level_ops([5.0], 2100.0), 0.0, NO_LOSS)
    r4 = 0.296
    omega = 2100 * math.pi / 30
    expected = {  # CCBlade.jl test values, station 4 (r = 0.296 m), per blade
        "T": (res.thrust[0, 0], 1223.0506862888788),
        "Q": (res.torque[0, 0], 113.79919472569034),
        "Np": (res.dT_dr[0, 0, 3] / 2, 427.3902632382494),
        "Tp": (res.dQ_dr[0, 0, 3] / 2 / r4, 122.38414345762305),
        "a": (res.a[0, 0, 3], 2.2845512476210943),
        "ap": (res.ap[0, 0, 3], 0.05024950801920044),
        "u": (res.a[0, 0, 3] * 5.0, 11.422756238105471),
        "v": (res.ap[0, 0, 3] * omega * r4, 3.2709314141649575),
        "phi": (res.phi[0, 0, 3], 0.2596455971546484),
        "alpha": (res.alpha[0, 0, 3], 0.23369406105568025),
    }
    for name, (got, want) in expected.items():
        # station values to 1e-6 relative; we reach ~1e-11
        assert got == pytest.approx(want, rel=1e-6), name


def test_bem_follows_apc_10x5_measurement_within_stated_error():
    meas = pd.read_csv(DATA / "apc_thin_electric_10x5" / "uiuc_perf_5400rpm.csv")
    D = 0.254
    n = 5400 / 60
    V = meas.J.to_numpy() * n * D
    res = analyze(apc_10x5_rotor(), sea_level_ops(V, 5400.0), 0.0, LossModel())
    assert np.all(res.converged)
    ct_rms = np.sqrt(np.mean((res.CT[0] - meas.CT) ** 2)) / np.mean(meas.CT)
    cp_rms = np.sqrt(np.mean((res.CP[0] - meas.CP) ** 2)) / np.mean(meas.CP)
    print(f"APC 10x5 @5400 rpm: RMS error CT {ct_rms:.1%}, CP {cp_rms:.1%} (of mean measured)")
    # BEM with one Re = 5e4 polar typically follows the UIUC data within 10-15 %; we measure
    # 5.5 % (CT) and 7.3 % (CP) and assert that level with a small margin
    assert ct_rms < 0.07
    assert cp_rms < 0.09


def _default_and_measured_polar_errors(case):
    """(CT, CP) RMS errors of one UIUC sweep with the measured-propeller polar (its one Re) and
    with the shipped database at the default run settings (Ncrit 6, each element at its own
    Re, Karman-Tsien)."""
    sweep = case.measurements()
    prop = case.propeller()
    ref = measured_props.rms_errors(prop, sweep, case.rpm, RunConfig(reynolds="station"))
    db_prop = measured_props.with_database_airfoil(prop, "naca4412", 5e4)
    return ref, measured_props.rms_errors(db_prop, sweep, case.rpm, RunConfig()), db_prop, sweep


def test_default_polars_meet_the_measured_polar_bar_on_the_apc_10x5():
    """Issue 22's bar on the APC Thin Electric 10x5 at 5400 rpm: with the shipped database at
    the default settings, CT and CP RMS errors within 1.5x those with the measured-propeller
    polar (measured: CT 5.00 % against 5.09 %, CP 6.45 % against 6.51 %: 0.98x / 0.99x). The
    low-turbulence Ncrit-9 database is not (CT 19.3 %, 3.8x: laminar separation at Re 5e4-1e5
    that the propeller does not see), which is why it is not the default."""
    case = measured_props.PROPELLERS[0]
    assert case.name == "APC Thin Electric 10x5"
    (ref_ct, ref_cp), (ct, cp), db_prop, sweep = _default_and_measured_polar_errors(case)
    assert ct <= 1.5 * ref_ct and cp <= 1.5 * ref_cp
    ct9, _ = measured_props.rms_errors(db_prop, sweep, case.rpm, RunConfig(ncrit=9.0))
    assert ct9 > 1.5 * ref_ct


#: the one sweep where the default misses the bar (CT 4.3 % against 2.0 %, 2.1x; no Ncrit from
#: 5 to 9 meets it). Diagnosed (docs/validation/measured.md, "The APC 11x10 at 5007 rpm"): the
#: thrust-carrying elements sit at Re 6-7.3e4, above the measured polar's one Re 5e4, where NACA
#: 4412 lifts more (XFOIL and the database agree there); XFOIL polars at the element Re miss the
#: bar too, frozen at Re 5e4 they meet it. Not the surrogate: the assumed airfoil (APC does not
#: publish it) or physics the BEM lacks, which cannot be settled with the data at hand.
_MISSES = {("APC Thin Electric 11x10", 5007.0)}
_MISS_REASON = ("CT 2.1x: element Re 6-7e4 vs the measured polar frozen at Re 5e4; XFOIL at the "
                "element Re misses too (1.69x), so not the surrogate; the APC airfoil is unknown")


@pytest.mark.parametrize("case", [
    pytest.param(c, marks=pytest.mark.xfail(strict=True, reason=_MISS_REASON))
    if (c.name, c.rpm) in _MISSES else c for c in measured_props.PROPELLERS[1:]],
    ids=lambda c: f"{c.name.split()[-1]}@{c.rpm:g}")
def test_default_polars_against_the_other_uiuc_apc_sweeps(case):
    """The same bar on the four other UIUC APC Thin Electric propellers (9x4.5, 9x6, 11x7,
    11x10, two rpm each; tests/data/bem/uiuc_apc; NACA 4412 sections assumed as for the 10x5).
    Measured ratios default / measured polar: CT 0.56-1.29x, CP 0.67-1.35x on the eight sweeps
    that pass (docs/validation/measured.md)."""
    (ref_ct, ref_cp), (ct, cp), _, _ = _default_and_measured_polar_errors(case)
    assert ct <= 1.5 * ref_ct and cp <= 1.5 * ref_cp


XFOIL_NACA4412_NCRIT6 = DATA / "uiuc_apc" / "naca4412_xfoil_ncrit6.csv"


def test_database_follows_xfoil_between_its_levels_at_small_propeller_reynolds_numbers():
    """The shipped NACA 4412 polars (Ncrit 6, NeuralFoil at the levels 3e4, 5e4, 1e5, 2e5,
    Hermite in ln Re between them) against XFOIL 6.99 at Ncrit 6 at Re 5e4-1e5, where the
    elements of the UIUC propellers at 5000-6000 rpm sit, including the Re 6e4, 7e4, 8e4 that
    only the interpolation gives (tests/data/bem/uiuc_apc/naca4412_xfoil_ncrit6.csv, written by
    scripts/xfoil_polar_levels.py). Over -4..12 deg we measure |cl| within 0.011 and cd within
    2.7 %; asserted 0.02 and 5 % (a tenth of the Re 5e4 -> 1e5 change of cl0, 0.12, and of
    the minimum cd, 45 %), so the surrogate is not what separates the database from the
    measured-propeller polar on the 11x10 at 5007 rpm."""
    xfoil = pd.read_csv(XFOIL_NACA4412_NCRIT6, comment="#")
    with use(RunConfig(ncrit=6.0)):
        levels = load_database().airfoil_levels("naca4412")
    band = (ALPHA_GRID_DEG >= -4.0) & (ALPHA_GRID_DEG <= 12.0)
    for re in (5e4, 6e4, 7e4, 8e4, 1e5):
        ref = xfoil[xfoil.Re == re].sort_values("alpha_deg")
        assert np.array_equal(ref.alpha_deg.to_numpy(), ALPHA_GRID_DEG)
        polar = levels.at(re)
        assert np.abs(polar.cl - ref.cl.to_numpy())[band].max() < 0.02, re
        assert np.abs(polar.cd / ref.cd.to_numpy() - 1.0)[band].max() < 0.05, re


def test_the_11x10_at_5007_rpm_miss_follows_the_reynolds_number_not_the_surrogate():
    """Why the strict xfail above stays: on the APC 11x10 at 5007 rpm (measured sweep), XFOIL
    Ncrit-6 polars flown exactly like the database (each element at its own Re) give CT RMS
    3.44 % against the measured polar's 2.04 % (1.69x: the bar is missed without the
    surrogate too, and within 1 point of the database's 4.32 %), while the same XFOIL polars
    frozen at the measured polar's Re 5e4 give 2.02 % (0.99x) and the database frozen there
    2.75 % (1.35x). Asserted: the bar's 1.5x on either side, and the 1-point agreement."""
    case = next(c for c in measured_props.PROPELLERS
                if (c.name, c.rpm) == ("APC Thin Electric 11x10", 5007.0))
    (ref_ct, _), (db_ct, _), db_prop, sweep = _default_and_measured_polar_errors(case)
    xfoil_prop = measured_props.with_polar_csv(case.propeller(), XFOIL_NACA4412_NCRIT6)
    xf_ct, _ = measured_props.rms_errors(xfoil_prop, sweep, case.rpm, RunConfig())
    assert xf_ct > 1.5 * ref_ct
    assert abs(xf_ct - db_ct) < 0.01
    frozen = RunConfig(reynolds="station")
    frozen_xf = measured_props.with_polar_csv(case.propeller(), XFOIL_NACA4412_NCRIT6, re=5e4)
    assert measured_props.rms_errors(frozen_xf, sweep, case.rpm, frozen)[0] <= 1.5 * ref_ct
    assert measured_props.rms_errors(db_prop, sweep, case.rpm,
                                     frozen.replace(ncrit=6.0))[0] <= 1.5 * ref_ct
