"""Each blade element at its own Reynolds number (propsched.reynolds): continuity across the
database's Re levels, the similarity law CT(J, Re) at fixed J, each element's polar the
interpolated database polar at its Re, clamping and flagging beyond the database, the paper's
station-Re mode, and the run configuration that selects them."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from propsched.atmosphere import isa
from propsched.bem import LossModel, Operating, Rotor, analyze
from propsched.config import RunConfig, current, from_environment, use
from propsched.geometry import AirfoilStation, blend_polars, load_propeller
from propsched.polars import ALPHA_GRID_RAD, PolarTable, load_database
from propsched.reynolds import element_reynolds, hermite_weights, locate, pchip_slopes

MACH0 = RunConfig(compressibility="off")


def _small_prop(scale: float = 1.0):
    """A 0.5 m two-blade propeller of NACA 4412 sections (chords scaled by ``scale``)."""
    base = load_propeller(None)
    r = np.linspace(0.2, 0.98, 21)
    return replace(base, name="small", diameter_m=0.5, hub_ratio=0.15, blades=2,
                   stations=(AirfoilStation(0.15, airfoil="naca4412", re=1e5),
                             AirfoilStation(1.0, airfoil="naca4412", re=1e5)),
                   r_over_R=r, chord_m=scale * 0.05 * (1.2 - 0.6 * r),
                   twist_rad=np.arctan(0.5 / (math.pi * r)), shank=None)


def _ct_cp(prop, rpm, J, altitude=0.0, config=MACH0):
    with use(config):
        rotor = Rotor.from_propellers([prop])
        rpm = np.atleast_1d(np.asarray(rpm, dtype=float))
        v = J * rpm / 60.0 * prop.diameter_m
        res = analyze(rotor, Operating.flight(v, rpm, altitude), 0.0, LossModel())
    return res


def test_hermite_weights_reproduce_levels_and_cubics():
    """The Hermite rule is exact at the levels and for cubic data with exact slopes (an
    independent check of the basis and of its x-derivatives by finite differences)."""
    x = np.log(np.array([3e4, 5e4, 1e5, 2e5, 5e5, 1e6]))
    f = lambda u: 0.3 * u**3 - 2.0 * u**2 + u  # noqa: E731
    df = lambda u: 0.9 * u**2 - 4.0 * u + 1.0  # noqa: E731
    re = np.exp(np.linspace(x[0], x[-1], 301))
    pos = locate(x, re)
    w = hermite_weights(pos)
    got = w[0] * f(x[pos.j]) + w[1] * f(x[pos.j + 1]) + w[2] * df(x[pos.j]) + w[3] * df(
        x[pos.j + 1])
    np.testing.assert_allclose(got, f(np.log(re)), rtol=1e-12, atol=1e-9)
    inner = (np.log(re) > x[0] + 1e-3) & (np.log(re) < x[-1] - 1e-3)
    for d in (1, 2):
        wd = hermite_weights(pos, d)
        deriv = wd[0] * f(x[pos.j]) + wd[1] * f(x[pos.j + 1]) + wd[2] * df(x[pos.j]) + \
            wd[3] * df(x[pos.j + 1])
        exact = df(np.log(re)) if d == 1 else 1.8 * np.log(re) - 4.0
        np.testing.assert_allclose(deriv[inner], exact[inner], rtol=1e-9, atol=1e-8)
    # PCHIP slopes never overshoot: the interpolant of monotone data stays monotone
    y = np.array([0.1, 0.5, 0.52, 0.9, 0.91, 0.95])
    m = pchip_slopes(x, y)
    vals = w[0] * y[pos.j] + w[1] * y[pos.j + 1] + w[2] * m[pos.j] + w[3] * m[pos.j + 1]
    assert np.all(np.diff(vals) >= -1e-12)


def test_thrust_and_power_continuous_across_every_database_level():
    """Sweeping rpm at fixed J moves every element's Re across the database levels
    (5e4 ... 1e6 here): CT and CP have no jump anywhere. A jump (the former nearest-level
    rule: +30 % thrust between station Re 7.0e4 and 7.1e4) would be one step many times its
    neighbours; the polar is C1 in ln Re, so the step changes by less than a quarter of the
    largest step within 10 points."""
    prop = _small_prop()
    rpm = np.geomspace(600.0, 16000.0, 600)
    res = _ct_cp(prop, rpm, 0.4)
    assert np.all(res.status[0] == 0) and np.all(res.CT[0] > 0)
    levels = load_database().re_values
    crossed = [lv for lv in levels if res.re[0].min() < lv < res.re[0].max()]
    assert len(crossed) >= 4, crossed
    for coef in (res.CT[0], res.CP[0]):
        step = np.diff(coef)
        # consecutive steps of a C1 curve on a fine grid are nearly equal (also through its
        # turning points); a jump is one step far above its neighbours: then the change of
        # step is as large as the largest step nearby
        change = np.abs(np.diff(step))
        window = np.lib.stride_tricks.sliding_window_view(np.pad(np.abs(step), 10, "edge"),
                                                          21).max(axis=1)
        assert np.all(change <= 0.25 * window[1:]), np.max(change / window[1:])
    # the case: stations near Re 7e4 give close thrusts, not +30 %
    lo, hi = (_ct_cp(_small_prop(s), 3000.0, 0.4).thrust[0, 0] for s in (1.0, 1.0143))
    assert abs(hi / lo - 1.0) < 0.05


def test_ct_at_fixed_j_follows_the_reynolds_similarity_law():
    """With Mach-0 polars CT and CP at fixed J depend on the Reynolds number only
    (non-dimensional BEM): at sea level they change with rpm (Re grows with rpm) as the
    database polars say (lift up, drag down with Re: CT and the efficiency rise); at 5000 m,
    the rpm
    scaled by nu(5000)/nu(0) gives every element the same Re, and CT, CP equal the sea-level
    values to 1e-9."""
    prop = _small_prop()
    sea = _ct_cp(prop, [1500.0, 3000.0, 6000.0], 0.45)
    assert np.all(sea.CT[0] > 0) and sea.CT[0, -1] / sea.CT[0, 0] > 1.02
    assert np.all(np.diff(sea.eta[0]) > 0)
    nu0, nu5 = (float(isa(h).kinematic_viscosity_m2ps) for h in (0.0, 5000.0))
    high = _ct_cp(prop, 3000.0 * nu5 / nu0, 0.45, altitude=5000.0)
    np.testing.assert_allclose(high.re[0], sea.re[0, [1]], rtol=1e-9)
    assert high.CT[0, 0] == pytest.approx(sea.CT[0, 1], rel=1e-9)
    assert high.CP[0, 0] == pytest.approx(sea.CP[0, 1], rel=1e-9)
    # the paper's station mode: one polar per station whatever the flight condition
    station = _ct_cp(prop, [1500.0, 3000.0, 6000.0], 0.45, config=MACH0.replace(
        reynolds="station"))
    np.testing.assert_allclose(station.CT[0], station.CT[0, 0], rtol=1e-12)


def test_each_element_uses_the_database_polar_at_its_own_reynolds_number():
    """The BEM's polar of every element equals the airfoil's database polars interpolated to
    the element's Re (scipy's PCHIP through the levels, evaluated independently here, then
    linear in alpha): cl, cd at the converged angles to 1e-12."""
    from scipy.interpolate import PchipInterpolator

    prop = _small_prop()
    res = _ct_cp(prop, [2000.0, 7000.0], 0.3)
    lv = load_database().airfoil_levels("naca4412")
    x = np.log(lv.re)
    for p in range(2):
        for s in (0, 10, 20):
            re_e = res.re[0, p, s]
            cl = PchipInterpolator(x, lv.cl, axis=0)(np.clip(np.log(re_e), x[0], x[-1]))
            cd = PchipInterpolator(x, lv.cd, axis=0)(np.clip(np.log(re_e), x[0], x[-1]))
            a = res.alpha[0, p, s]
            assert res.cl[0, p, s] == pytest.approx(np.interp(a, ALPHA_GRID_RAD, cl), abs=1e-12)
            assert res.cd[0, p, s] == pytest.approx(np.interp(a, ALPHA_GRID_RAD, cd), abs=1e-12)
    chord, r = prop.chord_m[5], prop.r_over_R[5] * prop.radius_m
    omega = 2000.0 * math.pi / 30.0
    v = 0.3 * 2000.0 / 60.0 * prop.diameter_m
    want = element_reynolds(chord, v, omega, r, float(isa(0.0).kinematic_viscosity_m2ps))
    assert res.re[0, 0, 5] == pytest.approx(want, rel=1e-12)


def test_reynolds_beyond_the_database_is_clamped_and_flagged():
    """A 0.1 m propeller at 800 rpm sits below the lowest level (3e4): the polar is held at
    that level (the result equals one at a slightly different low Re) and re_in_range is
    False there; inside the range it is True."""
    tiny = replace(_small_prop(0.2), diameter_m=0.1)
    low = _ct_cp(tiny, [700.0, 800.0], 0.3)
    assert np.all(low.re[0] < 3e4) and not low.re_in_range.any()
    assert low.CT[0, 0] == pytest.approx(low.CT[0, 1], rel=1e-9)  # held: Re-independent
    ok = _ct_cp(_small_prop(), 3000.0, 0.3)
    assert ok.re_in_range.all() and ok.mach_in_range.all()


def test_the_mach_range_is_flagged_and_the_tip_mach_limit_bounded(tmp_path):
    """The issue's case: 3189 rpm at 140 m/s and 7000 m gives tip Mach 1.10: the elements
    beyond the model's M 0.9 are flagged (mach_in_range False); the library refuses a tip-Mach
    limit above the range with the range in the message, and the CLI names the flag."""
    from propsched.cli import main
    from propsched.compressibility import MACH_VALID_MAX, check_tip_mach_limit

    prop = load_propeller(None)
    rotor = Rotor.from_propellers([prop])
    res = analyze(rotor, Operating.flight(140.0, 3189.0, 7000.0), math.radians(45.0)
                  - rotor.twist75)
    assert res.tip_mach[0, 0] > 1.05
    assert not res.mach_in_range[0, 0, -1] and res.mach_in_range[0, 0, 0]
    with pytest.raises(ValueError, match=r"0\.9"):
        check_tip_mach_limit(1.5)
    assert check_tip_mach_limit(MACH_VALID_MAX) == MACH_VALID_MAX
    assert main(["schedule", "missions/reference_103.csv", "--tip-mach-max", "1.5",
                 "--out", str(tmp_path / "x")]) == 2


def test_run_configuration_is_explicit_and_keys_the_cache(tmp_path):
    """The library reads no environment: a RunConfig (from the commands layer's
    from_environment, or given) selects database and models; the polar-table cache keys on
    the resolved database, so a copy of the database gives a new table, not a stale one."""
    import shutil

    from propsched.polars import bundled_database_path

    assert current() == RunConfig()
    cfg = from_environment({"PROPSCHED_COMPRESSIBILITY": "off", "PROPSCHED_REYNOLDS": "station",
                            "PROPSCHED_NCRIT": "9"})
    assert cfg == RunConfig(compressibility="off", reynolds="station", ncrit=9.0)
    prop = load_propeller(None)
    with use(cfg):
        assert prop.polar_table().section_mach is None and prop.polar_table().log_re is None
    table = prop.polar_table()
    assert table.log_re is not None and table.section_mach is not None
    copy = tmp_path / "copy.npz"
    shutil.copyfile(bundled_database_path(), copy)
    with use(RunConfig(polars=str(copy))):
        other = prop.polar_table()
    assert other is not table
    np.testing.assert_array_equal(other.cl, table.cl)
    with pytest.raises(Exception, match="ncrit"):
        RunConfig(ncrit=-1.0)


def test_station_mode_interpolates_the_station_re_without_jumps():
    """``reynolds = "station"``: each station's polar at its ``re`` (the paper's design Re),
    interpolated in ln Re: 7.0e4 and 7.1e4 give nearly the same table (the nearest-level rule
    switched from the 5e4 to the 1e5 polar between them)."""
    db = load_database()
    lv = db.airfoil_levels("naca4412")
    a, b = lv.at(7.0e4), lv.at(7.1e4)
    jump = np.max(np.abs(lv.at(5e4).cl - lv.at(1e5).cl))  # the nearest-level switch
    assert np.max(np.abs(a.cl - b.cl)) < 0.05 * jump
    at_level = lv.at(1e5)
    ref = db.polar(db.polar_index("naca4412", 1e5))
    np.testing.assert_array_equal(at_level.cl, ref.cl)
    t = blend_polars([a], np.ones((1, 1)))
    assert isinstance(t, PolarTable) and t.log_re is None
