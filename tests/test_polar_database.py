"""Checks of the committed airfoil polar databases ``src/propsched/data/polars_ncrit6.npz``
(the default) and ``polars_ncrit9.npz`` (the package data the installed propsched opens);
every check runs on both.

Needs only numpy and the committed file (no AeroSandbox / NeuralFoil).  The physical checks
compare against independent references (thin-airfoil theory, symmetry, flat-plate / post-stall
drag levels, NACA 0012 wind-tunnel data), never against the NeuralFoil output itself.
"""

from __future__ import annotations

import numpy as np
import pytest

from propsched.polars import BUNDLED_NCRITS, bundled_database_path

PAPER_AIRFOILS = ("fx74cl6140", "nplx", "naca653218", "m5")
RE_VALUES = (3e4, 5e4, 1e5, 2e5, 5e5, 1e6, 2e6, 5e6)


@pytest.fixture(scope="module", params=BUNDLED_NCRITS, ids=lambda n: f"ncrit{n:g}")
def ncrit(request):
    return request.param


@pytest.fixture(scope="module")
def db(ncrit):
    with np.load(bundled_database_path(ncrit), allow_pickle=False) as z:  # no pickle needed
        return {k: z[k] for k in z.files}  # materialise every array


def _polar(db, name, re):
    ia = np.flatnonzero(db["airfoil_names"] == name)
    assert ia.size == 1, name
    ip = np.flatnonzero((db["polar_airfoil"] == ia[0]) & (db["polar_re"] == re))
    assert ip.size == 1, (name, re)
    return int(ip[0])


def test_file_small_and_no_object_arrays(db, ncrit):
    assert bundled_database_path(ncrit).stat().st_size < 30e6
    for k, v in db.items():
        assert v.dtype != object, k
        assert v.dtype.kind in "fiuU", (k, v.dtype)
    assert int(db["format_version"][0]) == 1
    assert float(db["ncrit"][0]) == ncrit


def test_shapes_consistent(db):
    na = len(db["alpha_deg"])
    assert na == 241
    np.testing.assert_allclose(db["alpha_deg"], np.arange(-60, 60.25, 0.5))
    np.testing.assert_allclose(db["re_values"], RE_VALUES)
    n_af = len(db["airfoil_names"])
    nx = len(db["x_stations"])
    assert db["airfoil_coords"].shape == (n_af, 2 * nx - 1, 2)
    assert db["airfoil_coords"].dtype == np.float32
    for k in (
        "airfoil_title",
        "airfoil_thickness",
        "airfoil_camber",
        "airfoil_te_thickness",
        "airfoil_cst_error",
    ):
        assert db[k].shape == (n_af,), k
    assert len(set(db["airfoil_names"].tolist())) == n_af  # unique names
    n_p = len(db["polar_airfoil"])
    for k in ("cl", "cd", "confidence"):
        assert db[k].shape == (n_p, na), k
    assert db["cl"].dtype == np.float32 and db["cd"].dtype == np.float32
    assert db["confidence"].dtype == np.uint8
    for k in (
        "polar_re",
        "alpha_trusted_min",
        "alpha_trusted_max",
        "alpha_max_ld",
        "cl_max",
        "ld_max",
    ):
        assert db[k].shape == (n_p,), k
    assert db["polar_airfoil"].min() >= 0 and db["polar_airfoil"].max() < n_af
    assert np.isin(db["polar_re"], db["re_values"]).all()
    # every airfoil has at least one polar, no (airfoil, Re) pair twice
    assert np.unique(db["polar_airfoil"]).size == n_af
    pairs = db["polar_airfoil"].astype(np.int64) * 100 + np.searchsorted(
        db["re_values"], db["polar_re"]
    )
    assert np.unique(pairs).size == n_p


def test_no_nan(db):
    for k, v in db.items():
        if v.dtype.kind == "f":
            assert np.isfinite(v).all(), k


def test_paper_airfoils_at_every_re(db):
    for name in PAPER_AIRFOILS:
        for re in RE_VALUES:
            _polar(db, name, re)


def test_geometry_common_parameterisation(db):
    xs = db["x_stations"]
    c = db["airfoil_coords"].astype(np.float64)
    nx = len(xs)
    # Selig order: upper TE -> LE, then lower LE -> TE, at the same cosine-spaced stations
    np.testing.assert_allclose(c[:, :nx, 0], np.broadcast_to(xs[::-1], (len(c), nx)), atol=1e-6)
    np.testing.assert_allclose(c[:, nx - 1 :, 0], np.broadcast_to(xs, (len(c), nx)), atol=1e-6)
    np.testing.assert_allclose(xs, 0.5 * (1 - np.cos(np.linspace(0, np.pi, nx))), atol=1e-12)
    yu, yl = c[:, :nx, 1][:, ::-1], c[:, nx - 1 :, 1]
    t = (yu - yl).max(axis=1)
    np.testing.assert_allclose(t, db["airfoil_thickness"], atol=1e-5)
    assert (yu - yl).min() >= -1e-3 - 1e-6  # documented filter tolerance
    assert db["airfoil_thickness"].min() >= 0.06 and db["airfoil_thickness"].max() <= 0.30
    # independent reference: the NACA designation gives the max thickness (12 % for 0012)
    i = np.flatnonzero(db["airfoil_names"] == "naca0012")
    if i.size:
        assert abs(float(db["airfoil_thickness"][i[0]]) - 0.12) < 0.002
        assert abs(float(db["airfoil_camber"][i[0]])) < 1e-3


def test_naca0012_thin_airfoil_theory(db):
    """NACA 0012 at Re 1e6 vs thin-airfoil theory.

    Reference: thin-airfoil theory dcl/dalpha = 2 pi per rad, cl(0) = 0 for a symmetric section.
    Tolerance 15 %: thickness raises and the boundary layer lowers the slope by a few percent
    (wind tunnel, Abbott & von Doenhoff: ~0.105-0.11 per deg, i.e. -4..+5 % of 2 pi).
    cl(0) within 0.02: symmetry, not fitted.
    """
    if "naca0012" not in db["airfoil_names"]:
        pytest.skip("naca0012 filtered out")
    ip = _polar(db, "naca0012", 1e6)
    a = db["alpha_deg"]
    m = (a >= -4) & (a <= 4)
    slope = np.polyfit(np.radians(a[m]), db["cl"][ip, m].astype(float), 1)[0]
    assert abs(slope / (2 * np.pi) - 1) < 0.15, slope
    assert abs(float(db["cl"][ip, a == 0][0])) < 0.02
    # symmetric section: cl odd, cd even in alpha (to 0.03 / 10 % over the trusted band)
    lo, hi = db["alpha_trusted_min"][ip], db["alpha_trusted_max"][ip]
    m = (a >= max(lo, -hi)) & (a <= min(hi, -lo))
    cl, cd = db["cl"][ip, m], db["cd"][ip, m]
    assert np.max(np.abs(cl + cl[::-1])) < 0.03
    assert np.max(np.abs(cd - cd[::-1]) / cd) < 0.10
    # wind-tunnel minimum drag of the smooth NACA 0012 is ~0.0055-0.006 (Re 3-9e6); a
    # free-transition Re 1e6 value must lie within 0.004..0.008
    assert 0.004 < float(db["cd"][ip, a == 0][0]) < 0.008


def test_cd_positive(db):
    assert db["cd"].min() > 0


def test_post_stall_drag_levels(db):
    """Far past stall the section behaves like a flat plate: cd ~ cd_max sin^2(alpha).

    Reference: flat-plate / post-stall data (Hoerner; Viterna-Corrigan cd_max 1.1-2.0):
    at |alpha| = 60 deg cd must lie between 0.5 and 2.0 and lift must not exceed 2.
    """
    a = db["alpha_deg"]
    for edge in (a == -60, a == 60):
        cd = db["cd"][:, edge]
        assert cd.min() > 0.5 and cd.max() < 2.0
    assert np.abs(db["cl"][:, np.abs(a) >= 40]).max() < 2.0


def test_trusted_range_contains_best_ld(db):
    lo, hi = db["alpha_trusted_min"], db["alpha_trusted_max"]
    assert (lo < hi).all()
    assert ((db["alpha_max_ld"] >= lo) & (db["alpha_max_ld"] <= hi)).all()
    # documented minimum coverage of a kept polar
    assert (hi >= 5.0).all() and (lo <= -2.0).all()
    assert (db["ld_max"] > 0).all()


def test_trusted_edges_are_confident(db):
    """At both ends of the trusted range NeuralFoil's confidence is above the threshold."""
    a = db["alpha_deg"]
    thr = float(db["confidence_threshold"][0]) * 255
    ilo = np.searchsorted(a, db["alpha_trusted_min"])
    ihi = np.searchsorted(a, db["alpha_trusted_max"])
    rows = np.arange(len(ilo))
    assert (db["confidence"][rows, ilo] >= np.floor(thr)).all()
    assert (db["confidence"][rows, ihi] >= np.floor(thr)).all()


def test_viterna_continuous_at_switch(db):
    """No jump where the post-stall extrapolation takes over from NeuralFoil.

    The stored value at each trusted edge is compared with the extrapolated branch carried
    back to the edge by linear extrapolation from the next two samples outside:
    |f(edge) - (2 f(edge +- 0.5) - f(edge +- 1))|.  A continuous branch gives only its
    curvature term f'' h^2 (< 0.01 in cl for a Viterna curve anchored at 5 deg); a real
    discontinuity gives its full size (an unmatched Viterna or flat-plate curve is off by
    0.3-1 in cl).  Tolerances: 0.03 in cl, 0.002 in cd.  Inside the extrapolated region every
    0.5 deg step must stay below 0.3 in cl and 0.05 in cd (steeper than any attached lift slope,
    2 pi/rad = 0.055 per step, yet far below a jump).
    """
    a = db["alpha_deg"]
    cl, cd = db["cl"].astype(float), db["cd"].astype(float)
    ilo = np.searchsorted(a, db["alpha_trusted_min"])
    ihi = np.searchsorted(a, db["alpha_trusted_max"])
    rows = np.arange(len(ilo))
    for edge, s in ((ihi, 1), (ilo, -1)):
        ok = (edge + 2 * s >= 0) & (edge + 2 * s < len(a))
        r, j = rows[ok], edge[ok]
        for f, tol in ((cl, 0.03), (cd, 0.002)):
            jump = np.abs(f[r, j] - (2 * f[r, j + s] - f[r, j + 2 * s]))
            assert jump.max() < tol
    jj = np.arange(len(a) - 1)[None, :]
    outside = (jj >= ihi[:, None]) | (jj < ilo[:, None])
    assert np.abs(np.diff(cl, axis=1))[outside].max() < 0.3
    assert np.abs(np.diff(cd, axis=1))[outside].max() < 0.05
