"""One tabulated polar model (issue 24 item 3): PolarTable and the BEM's CasePolars views are
the same :class:`propsched.polars.TabulatedPolars` over the one kernel ``polars.lookup``,
whether the rows are packed (a PolarTable's) or plain arrays (a design batch's blends)."""

from dataclasses import dataclass

import numpy as np

from propsched.bem.cases import CasePolars, tabulated
from propsched.compressibility import SectionMach
from propsched.config import RunConfig
from propsched.geometry import load_propeller
from propsched.polars import PolarTable, TabulatedPolars
from propsched.schedule.casadi_polars import SmoothPolars


@dataclass
class Plain:
    """Re-less polars as plain arrays (the PolarArrays protocol)."""

    cl: np.ndarray
    cd: np.ndarray
    alpha_data_min: np.ndarray
    alpha_data_max: np.ndarray
    alpha_trusted_min: np.ndarray
    alpha_trusted_max: np.ndarray
    section_mach: SectionMach | None
    compressibility: str = "karman-tsien"


def _station_table() -> PolarTable:
    prop = load_propeller(None)
    return PolarTable.stack([prop.polar_table(config=RunConfig(reynolds="station"))])


def _angles(shape, seed=0):
    # angles over and beyond the grid (clamped ends), incl. post-stall
    return np.random.default_rng(seed).uniform(np.radians(-70), np.radians(70), shape)


def test_packed_and_plain_rows_give_the_same_polars_bit_for_bit():
    """The same Re-less table evaluated as a PolarTable, as a CasePolars view on its packed
    rows and as a CasePolars view on plain arrays: identical cl, cd (the one kernel), with
    and without the Mach correction (stall data from the same trusted ranges)."""
    table = _station_table()
    plain = Plain(table.cl, table.cd, np.broadcast_to(table.alpha_data_min,
                                                       table.alpha_trusted_min.shape),
                  np.broadcast_to(table.alpha_data_max, table.alpha_trusted_max.shape),
                  table.alpha_trusted_min, table.alpha_trusted_max, table.section_mach,
                  table.compressibility)
    S = table.cl.shape[1]
    alpha = _angles((1, 7, S))
    mach = np.random.default_rng(1).uniform(0.1, 0.85, alpha.shape)
    views = (CasePolars.from_table(table), CasePolars.from_table(plain))
    assert table.section_mach is not None
    for m in (None, mach):
        want = table(alpha, m)
        for view in views:
            got = view(alpha, m)
            assert all(np.array_equal(g, w) for g, w in zip(got, want, strict=True))
    assert not np.array_equal(table(alpha, mach)[0], table(alpha)[0])  # Mach applied


def test_reynolds_table_and_its_case_view_agree_bit_for_bit():
    """A Reynolds-dependent table and its CasePolars view (the BEM's trim and minimum-power
    path) at element Reynolds numbers across and beyond the database levels."""
    table = PolarTable.stack([load_propeller(None).polar_table()])
    assert table.reynolds_dependent
    S = table.cl.shape[1]
    alpha = _angles((1, 9, S), seed=2)
    re = np.exp(np.random.default_rng(3).uniform(np.log(1e4), np.log(1e7), alpha.shape))
    mach = np.full(alpha.shape, 0.6)
    view = CasePolars.from_table(table)
    for m in (None, mach):
        want, got = table(alpha, m, re), view(alpha, m, re)
        assert all(np.array_equal(g, w) for g, w in zip(got, want, strict=True))
    lo, hi = table.trusted_range(re)
    vlo, vhi = view.trusted_range(re)
    assert np.array_equal(lo, vlo) and np.array_equal(hi, vhi)


def test_the_fast_paths_take_exactly_the_tabulated_polars():
    """The BEM's fast paths are chosen by type, not by attributes: the tables and their views
    are tabulated, the NLP's spline stand-in (same interface, other kernel) is not."""
    table = _station_table()
    assert isinstance(table, TabulatedPolars) and tabulated(table)
    assert tabulated(CasePolars.from_table(table))
    assert not tabulated(SmoothPolars(load_propeller(None).polar_table()).as_table())
