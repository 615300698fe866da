"""The structural constraint of the design search (propsched.design.margin) against the full
Campbell sweep (propsched.structure.campbell.nogo_bands: converged mesh, 100 rpm sweep, mode
tracking, bands refined) on the bundled paper blade with its shank.

Ranges chosen from that blade's converged bands (1075-1129 edge1 x3, 1085-1131 torsion1 x4,
1458-1520 torsion1 x3, 1864-1992 edge1 x2, 2027-2156 flap2 x8, 2232-2331 torsion1 x2,
2612-3000 flap1 x1, 2635-2755 edge2 x16 at 2 %): the reduced constraint must bind (g > 0)
exactly where the full sweep finds a band in the range, including ranges that end 12-15 rpm
from a band edge (a few % of a band's width: the reduced model's sampling must not miss or
invent a band there)."""

import numpy as np
import pytest

from propsched.design.margin import NogoMargin
from propsched.design.requirements import StructuralMargin, parse_requirements
from propsched.errors import UserError
from propsched.geometry import load_propeller

PROP = load_propeller(None)
RANGES = [(1145, 1445), (1535, 1850), (1500, 1700), (2345, 2600), (1100, 1200),
          (1995, 2220), (2170, 2220)]


@pytest.mark.parametrize("rng", RANGES)
def test_reduced_constraint_binds_where_the_full_sweep_has_a_band(rng):
    m = NogoMargin(StructuralMargin(keep_clear_rpm=rng, shank=PROP.shank))
    g = m.values([PROP])[0]
    full = m.full_check(PROP)
    assert (g > 0) == (not full["clear"]), (rng, g, full)


def test_whole_operating_range_binds_and_batch_is_per_design():
    m = NogoMargin(StructuralMargin(keep_clear_rpm=(1000, 3000), shank=PROP.shank))
    g = m.values([PROP, PROP])
    assert g[0] > 1 and g[0] == g[1]


def test_structure_table_is_read_and_validated(tmp_path):
    base = {"aircraft": {"propellers": 2},
            "point": [{"name": "toc", "design": True, "altitude_m": 3048.0,
                       "velocity_mps": 114.15, "thrust_N": 3530.0}],
            "variables": {"diameter_mm": [1200, 2000], "blades": [4, 13],
                          "hub_ratio": [0.15, 0.25]}}
    req = parse_requirements({**base, "structure": {
        "keep_clear_rpm": [1500, 1800], "margin": 0.03, "orders": "1,2,B",
        "shank": {"clamp_r_over_R": 0.19, "end_r_over_R": 0.26, "blend_end_r_over_R": 0.4,
                  "diameter_mm": 60}}}, "a.toml", tmp_path)
    s = req.structure
    assert s.keep_clear_rpm == (1500.0, 1800.0) and s.margin == 0.03 and s.orders == "1,2,B"
    assert s.shank.major_axis_m == pytest.approx(0.06)
    with pytest.raises(UserError, match="keep_clear_rpm"):
        parse_requirements({**base, "structure": {"keep_clear_rpm": [1800, 1800]}}, "a.toml",
                           tmp_path)
    with pytest.raises(UserError, match="orders"):
        parse_requirements({**base, "structure": {"keep_clear_rpm": [1, 2], "orders": "x"}},
                           "a.toml", tmp_path)


def test_design_problem_nogo_column_is_the_margin_of_the_mil_blade():
    """The problem's ``nogo`` column: the reduced constraint of the MIL blade where every
    other constraint holds, 0 elsewhere (an infeasible 1.2 m design)."""
    from dataclasses import replace

    from propsched.design.front import paper_design_variables
    from propsched.design.margin import design_propeller_of
    from propsched.design.problem import STATION_T, DesignProblem
    from propsched.design.requirements import load_requirements

    spec = StructuralMargin(keep_clear_rpm=(1000, 3000), shank=PROP.shank)
    # c/R >= 0.02 and no Reynolds rule: the paper's blade (hub c/R 0.031, station 2 just off
    # its Re cell) then meets every other constraint, so its nogo value is computed
    problem = DesignProblem(replace(load_requirements(None), structure=spec,
                                    c_over_R=(0.02, 0.4), reynolds="off"))
    assert "nogo" in problem.constraints
    X = paper_design_variables(problem)
    small = X.copy()
    small[0, 4] = problem.xl[4]  # 1.2 m: cannot make the takeoff thrust
    ev = problem.evaluate_batch(np.vstack([X, small]))
    col = problem.constraints.index("nogo")
    others = np.delete(ev.G, col, axis=1)
    assert np.any(others[1] > 0) and ev.G[1, col] == 0.0
    db = problem.db
    names = db.airfoil_names[db.polar_airfoil[ev.polar_index[0]]]
    blade = design_propeller_of(ev.r_over_R[0], ev.chord[0], ev.twist[0], ev.diameter[0],
                                ev.blades[0], ev.hub_ratio[0], STATION_T, names, PROP.shank)
    assert np.all(others[0] <= 0)
    expected = NogoMargin(spec).values([blade])[0]
    assert expected > 1 and ev.G[0, col] == pytest.approx(expected, rel=1e-12)
