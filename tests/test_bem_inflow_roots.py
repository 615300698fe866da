"""The inflow solve keeps its roots and its cheaper numpy paths equal the general expressions
(issue #26 item 3: one analysis point in milliseconds, without changing the physics).

* Root choice: 48 hard single points of the bundled propeller (static thrust into stall, near
  stall, windmilling/brake, high tip Mach), solved by main at a008b70 before the inflow-solve
  changes (tests/data/bem/inflow_roots/, scripts/make_inflow_root_reference.py). Near stall
  a search region's first bracket can hold several roots (a solver picking another one moved
  a point's thrust by up to 60 % in a trial): every element must stay on the stored root, to
  the solver's bracket width (1e-10 rad) plus rounding, alone and in one batch.
* The numpy shortcuts (Prandtl factor and Karman-Tsien correction on precomputed terms,
  Illinois without compaction, the rotor element cache) against the general expressions
  they replace.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from propsched.analysis import clear_prepared, prepared_rotor
from propsched.bem import LossModel, Operating, analyze, inflow
from propsched.bem.equations import ElementGeometry, element_geometry, prandtl_factor
from propsched.bem.numerics import illinois
from propsched.compressibility import (
    SectionMach,
    compressible_at,
    element_mach_state,
)
from propsched.geometry import load_propeller

REFERENCE = Path(__file__).parent / "data" / "bem" / "inflow_roots" / "hard_points_a008b70.npz"
#: inflow angle tolerance [rad]: two solves to a bracket width of PHI_XTOL (1e-10) each
PHI_ATOL = 3 * inflow.PHI_XTOL


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {k: data[k] for k in data.files}


def test_hard_points_keep_their_inflow_root(reference):
    """Each point alone (the small-problem path) and all 48 in one batch (the general path)
    find the root main found at a008b70, with the same case status."""
    clear_prepared()
    prop = load_propeller(None)
    rotor = prepared_rotor(prop).rotor
    pts = reference["points"]
    assert sorted(set(reference["status"])) == [0, 1, 3]  # ok, windmill and beyond-data cases
    for i, (v, rpm, beta, h) in enumerate(pts):
        res = analyze(rotor, Operating.flight([v], [rpm], [h]),
                      np.radians([[beta]]) - prop.twist75_rad, LossModel())
        np.testing.assert_allclose(res.phi[0, 0], reference["phi"][i], rtol=0, atol=PHI_ATOL,
                                   err_msg=f"point {i}")
        assert res.status.item() == reference["status"][i]
        np.testing.assert_allclose(res.thrust.item(), reference["thrust"][i], rtol=1e-8,
                                   atol=1e-6)
    batch = analyze(rotor, Operating.flight(pts[:, 0][None], pts[:, 1][None], pts[:, 3][None]),
                    np.radians(pts[:, 2])[None] - prop.twist75_rad, LossModel())
    np.testing.assert_allclose(batch.phi[0], reference["phi"], rtol=0, atol=PHI_ATOL)
    np.testing.assert_array_equal(batch.status[0], reference["status"])
    np.testing.assert_allclose(batch.power[0], reference["power"], rtol=1e-8, atol=1e-6)
    clear_prepared()


def test_uncompacted_illinois_gives_the_compacted_iterates():
    """``compact=False`` (small problems: every problem in every call) returns the same bits
    as the compacted iteration, in both stopping modes."""
    rng = np.random.default_rng(4)
    c = rng.uniform(0.05, 7.0, 40)

    def f(x, idx):
        return x**3 - c[idx]

    idx = np.arange(c.size)
    a, b = np.zeros(c.size), np.full(c.size, 2.0)
    for until, (lo, hi) in (("bracket", (a, b)), ("step", (np.cbrt(c) - 0.05, np.cbrt(c) + 0.07))):
        fa, fb = f(lo, idx), f(hi, idx)
        one = illinois(f, lo, hi, fa, fb, xtol=1e-11, until=until)
        other = illinois(f, lo, hi, fa, fb, xtol=1e-11, until=until, compact=False)
        for x, y in zip(one[:2], other[:2], strict=True):
            np.testing.assert_array_equal(x, y)


def test_numpy_prandtl_factor_is_the_general_expression():
    """The numpy Prandtl factor on the precomputed exponent factors against the general
    (CasADi-shared) expression on the same elements, tip and hub losses on and off, including
    a section at the tip (F floored) and phi of both signs."""
    r = np.linspace(0.2, 1.0, 9)
    g = element_geometry(r, 0.1 * np.ones(9), 3.0, 1.0, 0.15)
    general = dataclasses.replace(g, tip_exponent=None, hub_exponent=None)
    sphi = np.sin(np.linspace(-1.2, 1.5, 9))[:, None] * np.ones(9)
    for loss in (LossModel(), LossModel(hub=False), LossModel(tip=False),
                 LossModel(tip=False, hub=False)):
        np.testing.assert_allclose(prandtl_factor(g, sphi, loss),
                                   prandtl_factor(general, sphi, loss), rtol=1e-13)
    assert isinstance(general, ElementGeometry) and general.tip_exponent is None


@pytest.mark.parametrize("mach_ref", [0.0, 0.3])
def test_numpy_karman_tsien_is_the_general_expression(mach_ref):
    """The numpy Karman-Tsien correction on the precomputed Mach terms against the general
    expressions (state without them), attached and stalled angles, Mach 0.1 to beyond the
    model's range, tables at M_ref 0 and 0.3."""
    rng = np.random.default_rng(7)
    n = 200
    mach = rng.uniform(0.1, 0.95, n)
    section = SectionMach(rng.uniform(0.06, 0.18, n), np.full(n, 0.87), np.full(n, mach_ref))
    state = element_mach_state(mach, section)
    assert state.terms is not None
    general = dataclasses.replace(state, terms=None)
    alpha = rng.uniform(-0.4, 0.5, n)
    cl, cd = 6.0 * np.clip(alpha, -0.2, 0.25), 0.01 + alpha**2
    stall = (alpha, np.full(n, -0.2), np.full(n, 0.25), np.full(n, -1.2), np.full(n, 1.5))
    fast = compressible_at(cl, cd, state, stall=stall)
    slow = compressible_at(cl, cd, general, stall=stall)
    for x, y in zip(fast, slow, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-15)


def test_rotor_element_cache_follows_the_rotor_object():
    """The cached element data belong to one rotor object: a point on another rotor (other
    chords) is solved on its own data, a point after clearing the cache gives the same bits
    as the cached one, and only small problems are kept."""
    clear_prepared()
    prop = load_propeller(None)
    rotor = prepared_rotor(prop).rotor
    op = Operating.flight([40.0], [1900.0], [0.0])
    pitch = np.radians([[30.0]]) - prop.twist75_rad
    first = analyze(rotor, op, pitch, LossModel())
    wider = dataclasses.replace(rotor, chord=rotor.chord * 1.2)
    other = analyze(wider, op, pitch, LossModel())
    assert other.thrust.item() > 1.05 * first.thrust.item()
    inflow._ROTOR_ELEMENTS.clear()
    again = analyze(rotor, op, pitch, LossModel())
    for f in dataclasses.fields(first):
        np.testing.assert_array_equal(getattr(again, f.name), getattr(first, f.name))
    # a large batch is not kept (its element rows would hold memory)
    many = Operating.flight(np.linspace(0.0, 80.0, 20), np.full(20, 1900.0), np.zeros(20))
    analyze(rotor, many, np.full((1, 20), pitch.item()), LossModel())
    assert all(shape == (1, 1, 31) for _, shape in inflow._ROTOR_ELEMENTS)
    clear_prepared()
