"""Requirements files for the design stage (propsched.design.requirements): the bundled
paper file reproduces the hard-wired study (byte for byte in one process; within the solvers'
tolerances against the front stored from main), user mistakes are one-line errors naming file
and key, and a custom aircraft's file changes the problem as it says."""

import textwrap

import numpy as np
import pandas as pd
import pytest
from test_design_problem import CONSTRAINTS

from propsched.cli import main
from propsched.design.problem import DesignProblem
from propsched.design.requirements import load_requirements
from propsched.errors import UserError

BASELINE = "tests/data/design_p20g5s3/pareto.csv"
STUDY = ["--pop", "20", "--gen", "5", "--seeds", "1", "--algorithms", "nsga2,agemoea",
         "--seed", "3"]
#: the polar physics the stored front was made with (before issue 22: station Re,
#: Prandtl-Glauert on the whole table, the Ncrit-9 database)
FORMER_POLARS = ["--reynolds", "station", "--compressibility", "prandtl-glauert", "--ncrit", "9"]

MINIMAL = """
[aircraft]
propellers = 1
[[point]]
name = "cruise"
design = true
altitude_m = 1000.0
mach = 0.2
thrust_total_N = 600.0
rpm = [1500, 2500]
rpm_step = 10
[[point]]
name = "takeoff"
altitude_m = 0.0
velocity_mps = 30.0
thrust_N = 1500.0
role = "both"
max_power_kW = 60.0
[variables]
diameter_mm = [1500, 1800]
diameter_step_mm = 20
blades = [2, 4]
hub_ratio = [0.15, 0.20]
airfoils = ["naca4412", "clarky"]
[constraints]
reynolds = "off"
"""


#: Tolerances of the stored front's float columns (tests/data/design_p20g5s3/pareto.csv, written
#: by main's hard-wired study with the dependency releases of that day). Another numpy, SciPy
#: or libm rounds differently, which moves every iterative solver of the chain inside its own
#: stopping tolerance, so a fresh machine can only match the stored numbers that closely
#: (measured: rpm_takeoff 2646.398222 against 2646.398148, 2.8e-8 relative). The modal
#: columns of the blade checks (issue 20) are as sensitive: the former-physics path of issue 22
#: gives chords 1 ulp (3e-16) off main's old ones, which moved flap1_per_rev by 3.6e-9 and
#: edge1_per_rev by 1e-9 relative on this front (tests/data/design_p20g5s3/README.md):
#: (column prefix, relative, absolute, why)
FRONT_TOLERANCES = (
    ("P_", 1e-5, 0.0, "thrust trimmed to 1e-6 relative; the minimum over rpm is flat"),
    ("rpm_takeoff", 2.5e-4, 0.0, "Brent's rpm bracket stops at 2.5e-4 relative (bem.minpower)"),
    ("pitch_takeoff_deg", 0.0, 0.02, "follows the rpm along the trimmed thrust"),
    ("beta75_takeoff_deg", 0.0, 0.02, "follows the rpm along the trimmed thrust"),
    ("re_station_", 1e-4, 0.0, "the MIL design's Re iteration stops at a 1e-4 change"),
    ("g_", 0.0, 1e-3, "constraint values computed from the columns above"),
    *((f"{family}1_per_rev", 1e-7, 0.0, "beam eigenproblem M phi = mu K phi with cond(K) ~3e10:"
       " a 1e-15 change of the blade's section properties moves f_1 by 5e-9 relative")
      for family in ("flap", "edge", "torsion")),
)


def _assert_same_front(path, reference):
    """The front at ``path`` is the stored one: the same designs (every design variable,
    airfoil, polar Re, feasibility: exact) and every float column within FRONT_TOLERANCES."""
    got, ref = pd.read_csv(path), pd.read_csv(reference)
    assert list(got.columns) == list(ref.columns) and len(got) == len(ref)
    for column in ref.columns:
        tol = next((t for t in FRONT_TOLERANCES if column.startswith(t[0])), None)
        if tol is None:
            assert got[column].tolist() == ref[column].tolist(), column
        else:
            np.testing.assert_allclose(got[column], ref[column], rtol=tol[1], atol=tol[2],
                                       err_msg=f"{column}: {tol[3]}")


@pytest.fixture(scope="module")
def default_study(tmp_path_factory):
    """``design`` without ``--requirements`` (the study of the stored reference front)."""
    out = tmp_path_factory.mktemp("default") / "d"
    assert main(["design", *STUDY, *FORMER_POLARS, "--out", str(out)]) == 0
    return out / "pareto.csv"


def test_default_study_matches_the_hard_wired_one(default_study):
    _assert_same_front(default_study, BASELINE)


def test_bundled_paper_file_given_explicitly_gives_the_same_front(tmp_path, default_study):
    """Both studies run in this process (same releases): the same bytes."""
    from propsched.design.requirements import PAPER_REQUIREMENTS_FILE

    out = tmp_path / "d"
    assert main(["design", *STUDY, *FORMER_POLARS, "--requirements",
                 str(PAPER_REQUIREMENTS_FILE), "--out", str(out)]) == 0
    assert (out / "pareto.csv").read_bytes() == default_study.read_bytes()


def _write(tmp_path, text):
    p = tmp_path / "aircraft.toml"
    p.write_text(textwrap.dedent(text))
    return p


def test_custom_requirements_define_the_problem(tmp_path):
    req = load_requirements(_write(tmp_path, MINIMAL))
    assert req.propellers == 1 and req.design_point.name == "cruise"
    assert req.design_point.velocity == pytest.approx(0.2 * 336.43, rel=1e-3)  # Mach at 1 km
    assert req.design_point.thrust == 600.0  # total / 1 propeller
    pr = DesignProblem(req)
    assert pr.objective_names == ("P_cruise_kW", "P_takeoff_kW")
    assert pr.constraints == ("cr_max", "cr_min", "alpha_1", "alpha_2", "alpha_3", "alpha_4",
                              "peak", "mach_cruise", "takeoff", "power_takeoff", "stress",
                              "flap_1p", "mil")
    assert list(pr.xl[4:]) == [1500, 2, 150, 1500] and list(pr.xu[4:]) == [1800, 4, 200, 2500]
    rng = np.random.default_rng(0)
    X = pr.on_grid(rng.uniform(pr.xl, pr.xu, size=(40, 8)))
    assert np.all((X[:, 4] - 1500) % 20 == 0) and np.all((X[:, 7] - 1500) % 10 == 0)
    names = {pr.db.airfoil_names[pr.db.polar_airfoil[r]] for r in pr.polar_rows(X).ravel()}
    assert names <= {"naca4412", "clarky"}
    ev = pr.evaluate_batch(X)
    # the power limit: g = P/P_max - 1 wherever takeoff was flown
    k = pr.constraints.index("power_takeoff")
    flown = np.isfinite(ev.point_power[:, 0])
    assert flown.any()
    assert np.allclose(ev.G[flown, k], ev.point_power[flown, 0] / 60e3 - 1.0)


@pytest.mark.parametrize("change, key, text", [
    (("propellers = 1", "propellers = 0"), "aircraft.propellers", "outside"),
    (("mach = 0.2", "mach = 0.2\nvelocity_mps = 60.0"), "point[0].velocity_mps",
     "exactly one of"),
    (('role = "both"', 'role = "sometimes"'), "point[1].role", "not one of"),
    (('role = "both"', 'role = "objective"'), "point[1].role", 'role = "both"'),
    (("blades = [2, 4]", "blades = [4, 2]"), "variables.blades", "LOW <= HIGH"),
    (("diameter_mm = [1500, 1800]", "diameter_mm = [1500, 1800]\ncolour = 3"),
     "variables.colour", "unknown key"),
    (('reynolds = "off"', 'reynolds = "closest"'), "constraints.reynolds", "nearest, off"),
    (("design = true\n", ""), "point", "design = true"),
    (("thrust_total_N = 600.0", "thrust_total_N = -1"), "point[0].thrust_total_N",
     "positive"),
    # a bound on one side only read "1 outside 4 .. None" before
    (("[aircraft]", "[study]\npop = 1\n[aircraft]"), "study.pop", "1 must be >= 4"),
    (("[aircraft]", "[polars]\nncrit = 99\n[aircraft]"), "polars.ncrit", "99 must be <= 14"),
])
def test_mistakes_are_one_line_errors_naming_file_and_key(tmp_path, change, key, text):
    p = _write(tmp_path, MINIMAL.replace(*change))
    with pytest.raises(UserError) as exc:
        load_requirements(p)
    msg = str(exc.value)
    assert str(p) in msg and key in msg and text in msg and "\n" not in msg


def test_unknown_airfoil_and_bad_toml_through_the_command(tmp_path, capsys):
    p = _write(tmp_path, MINIMAL.replace('"clarky"', '"clarkyy"'))
    assert main(["design", "--requirements", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "variables.airfoils" in err and "clarkyy" in err and "\n" not in err
    p.write_text("[aircraft\n")
    assert main(["design", "--requirements", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "not valid TOML" in err and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_paper_constraints_unchanged():
    assert DesignProblem().constraints == CONSTRAINTS
