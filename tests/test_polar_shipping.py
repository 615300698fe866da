"""How the polar database ships and is found: package data opened through importlib.resources,
the ``--polars FILE`` / ``$PROPSCHED_POLARS`` override, the catalogue read by ``polars list``,
and the storage precision of the shipped cl/cd against a fresh build."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from propsched.cli import main
from propsched.config import DATABASE_ENV, RunConfig, from_environment, use
from propsched.polars import (
    bundled_database_path,
    load_catalogue,
    load_database,
    resolve_database_path,
)

ROOT = Path(__file__).resolve().parents[1]


def test_bundled_database_is_package_data(monkeypatch):
    monkeypatch.delenv(DATABASE_ENV, raising=False)
    path = bundled_database_path()
    assert path.parent.name == "data" and path.parent.parent.name == "propsched"
    assert path.is_file() and resolve_database_path() == path
    # the wheel takes package data from pyproject's package-data patterns
    text = (ROOT / "pyproject.toml").read_text()
    assert '"data/*.npz"' in text


def test_environment_and_option_override(tmp_path, monkeypatch, capsys):
    """A copy named by the run configuration (from $PROPSCHED_POLARS, read by the commands
    layer only, or --polars) is the one opened; a missing one is a user error naming it."""
    copy = tmp_path / "my_polars.npz"
    shutil.copyfile(bundled_database_path(), copy)
    monkeypatch.setenv(DATABASE_ENV, str(copy))
    assert load_database().path.resolve() == bundled_database_path().resolve()  # library
    cfg = from_environment({DATABASE_ENV: str(copy)})
    with use(cfg):
        assert load_database().path.resolve() == copy.resolve()
    with use(RunConfig(polars=str(copy))):
        assert load_database().path.resolve() == copy.resolve()
    monkeypatch.delenv(DATABASE_ENV)
    assert main(["--polars", str(copy), "polars", "list", "--match", "naca0012"]) == 0
    assert str(copy) in capsys.readouterr().out
    assert main(["--polars", str(tmp_path / "none.npz"), "polars", "list"]) == 2
    err = capsys.readouterr().err
    assert "none.npz" in err and "polar database not found" in err


def test_missing_bundled_database_says_how_to_fix(tmp_path, monkeypatch):
    from propsched import polars
    from propsched.errors import UserError

    monkeypatch.delenv(DATABASE_ENV, raising=False)
    monkeypatch.setattr(polars, "bundled_database_path",
                        lambda ncrit=None: tmp_path / "polars.npz")
    with pytest.raises(UserError, match=r"reinstall propsched.*polars=FILE"):
        polars.resolve_database_path()


def test_catalogue_matches_database():
    """``polars list`` reads only the catalogue members; they are the database's arrays."""
    cat, db = load_catalogue(), load_database()
    assert cat.n_polars == db.n_polars
    np.testing.assert_array_equal(cat.airfoil_names.astype(str), db.airfoil_names)
    np.testing.assert_array_equal(cat.polar_re.astype(float), db.polar_re)
    np.testing.assert_array_equal(cat.polar_airfoil.astype(int), db.polar_airfoil)


def test_airfoil_names_case_insensitive():
    db = load_database()
    assert db.airfoil_index("NACA653218") == db.airfoil_index("naca653218")
    names = [n.lower() for n in db.airfoil_names]
    assert len(set(names)) == len(names)  # so the case-insensitive lookup is unambiguous


def test_stored_mantissa_is_rounded_as_declared():
    """cl, cd are float32 with the low ``23 - mantissa_bits`` bits zero (what makes the
    compressed npz small); the rounding bound 2**-(bits+1) is the accuracy claimed below."""
    with np.load(bundled_database_path(), allow_pickle=False) as z:
        bits = int(z["mantissa_bits"][0])
        for key in ("cl", "cd"):
            u = z[key].view(np.uint32)
            assert not np.any(u & np.uint32((1 << (23 - bits)) - 1)), key


def test_shipped_values_match_a_fresh_build():
    """Rebuild two airfoils with scripts/build_polars.py in full precision and compare with
    the shipped float32 tables. Tolerance: relative 2**-17 (16-bit mantissa rounding, README
    of polars/) + 2**-24 (float64 -> float32) = 7.69e-6, plus 1e-12 absolute: where the
    value is zero (cl at alpha 0 of the symmetric NACA 0012) both builds hold float64
    rounding noise of the network's sums, ~1e-15, which differs between numpy releases
    (measured: 7.8e-16 built here against 3.3e-16 shipped). Needs the `polars` extra
    (AeroSandbox, NeuralFoil); about 5 s."""
    pytest.importorskip("neuralfoil", reason="needs the polars extra: pip install .[polars]")
    pytest.importorskip("aerosandbox", reason="needs the polars extra: pip install .[polars]")
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import build_polars as bp
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    tol = 2.0**-17 + 2.0**-24
    with np.load(bundled_database_path(), allow_pickle=False) as z:
        names, polar_airfoil, polar_re = z["airfoil_names"], z["polar_airfoil"], z["polar_re"]
        cl_all, cd_all = z["cl"], z["cd"]
    for name in ("naca0012", "m5"):
        built = bp.process_airfoil((str(bp.database_dir() / f"{name}.dat"), bp.MODEL_SIZE))
        rows = np.flatnonzero(polar_airfoil == np.flatnonzero(names == name)[0])
        assert [p["re"] for p in built["polars"]] == polar_re[rows].tolist()
        for p, row in zip(built["polars"], rows, strict=True):
            for key, stored in (("cl", cl_all[row]), ("cd", cd_all[row])):
                ref = p[key]
                err = np.abs(stored.astype(float) - ref)
                assert np.all(err <= tol * np.abs(ref) + 1e-12), (name, p["re"], key,
                                                                  float(np.max(err)))
