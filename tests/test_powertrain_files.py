"""Powertrain files: bad TOML keys and bad map CSVs (missing columns, non-monotone or
incomplete axes, negative / NaN / > 1 efficiencies, negative fuel flow) are one line naming the
file, key or line and column, exit 2 from the CLI, before anything is solved or written."""

from pathlib import Path

import pytest

from propsched.cli import main
from propsched.errors import UserError
from propsched.powertrain import load_powertrain

ROOT = Path(__file__).resolve().parents[1]
MISSION = str(ROOT / "missions" / "reference_103.csv")

MOTOR_MAP_TOML = """[powertrain]
name = "map motor"
type = "motor_map"
[motor_map]
file = "map.csv"
controller_efficiency = 0.97
"""


def _map_csv(rows, header="rpm,torque_Nm,efficiency"):
    return header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n"


def _good_rows():
    return [(r, q, 0.9) for r in (1000, 2000, 3000) for q in (10, 100, 200)]


def _write(tmp_path, toml=MOTOR_MAP_TOML, csv=None):
    (tmp_path / "pt.toml").write_text(toml)
    if csv is not None:
        (tmp_path / "map.csv").write_text(csv)
    return tmp_path / "pt.toml"


def test_a_good_map_loads(tmp_path):
    pt = load_powertrain(_write(tmp_path, csv=_map_csv(_good_rows())))
    assert pt.kind == "electric"
    assert pt.source.rpm == (1000.0, 2000.0, 3000.0)


def _bad_rows(kind):
    rows = _good_rows()
    if kind == "order":
        rows[3], rows[4] = rows[4], rows[3]
    elif kind == "missing_row":
        rows = rows[:-1]
    elif kind in ("negative", "nan", "above_one"):
        rows[5] = (rows[5][0], rows[5][1], {"negative": -0.2, "nan": "nan",
                                            "above_one": 1.2}[kind])
    elif kind == "text":
        rows[2] = (rows[2][0], "lots", 0.9)
    return rows


@pytest.mark.parametrize("csv, text", [
    (_map_csv(_good_rows(), header="rpm,torque,efficiency"),
     "missing column(s) torque_Nm"),
    (_map_csv(_bad_rows("order")), "line 5, column torque_Nm: rows must form a full grid"),
    (_map_csv(_bad_rows("missing_row")), "give every combination once"),
    (_map_csv(_bad_rows("negative")), "line 7, column efficiency: -0.2 is not an efficiency"),
    (_map_csv(_bad_rows("nan")), "line 7, column efficiency: 'nan' is not finite"),
    (_map_csv(_bad_rows("above_one")), "line 7, column efficiency: 1.2 is not an efficiency"),
    (_map_csv(_bad_rows("text")), "line 4, column torque_Nm: 'lots' is not a number"),
])
def test_bad_motor_maps_are_one_line_errors(tmp_path, csv, text):
    path = _write(tmp_path, csv=csv)
    with pytest.raises(UserError) as exc:
        load_powertrain(path)
    msg = str(exc.value)
    assert text in msg and str(tmp_path / "map.csv") in msg and "\n" not in msg


TURBO = """[powertrain]
type = "turboshaft"
[turboshaft]
rated_power_kW = 1000.0
rated_sfc_kg_per_kWh = 0.33
idle_fraction = 0.25
best_rpm = 22000.0
"""


@pytest.mark.parametrize("toml, text", [
    (TURBO.replace("idle_fraction = 0.25", "idle_fraction = -0.1"),
     "[turboshaft] idle_fraction: must be >= 0"),
    (TURBO.replace("best_rpm = 22000.0", "best_rpm = nan"), "[turboshaft] best_rpm: must be a "
     "finite number"),
    (TURBO.replace("rated_power_kW = 1000.0\n", ""), "[turboshaft] rated_power_kW: missing"),
    (TURBO + "[gearbox]\nratio = 10\nefficiency = 1.3\n",
     "[gearbox] efficiency: an efficiency must lie in (0, 1]"),
    (TURBO + "[gearbox]\nratio = 10\nefficiency = -0.9\n",
     "[gearbox] efficiency: an efficiency must lie in (0, 1]"),
    (TURBO.replace('type = "turboshaft"', 'type = "steam"'), "is not one of"),
    (TURBO + "best_speed = 1.0\n", "[turboshaft] best_speed: unknown key"),
    (TURBO + "[limits]\nmin_rpm = 3000\nmax_rpm = 2000\n", "must be below max_rpm"),
    (TURBO.replace("[powertrain]", "[powertrain]\nbattery_kWh = 10"),
     "battery_kWh: only for an electric source"),
    ("[powertrain\n", "not valid TOML"),
])
def test_bad_powertrain_tomls_are_one_line_errors(tmp_path, toml, text):
    path = _write(tmp_path, toml=toml)
    with pytest.raises(UserError) as exc:
        load_powertrain(path)
    assert text in str(exc.value) and str(path) in str(exc.value)


def test_bad_turboshaft_map_negative_fuel_flow(tmp_path):
    rows = [(r, p, a, 0.01) for r in (1e4, 2e4) for p in (100, 500) for a in (0, 5000)]
    rows[3] = (*rows[3][:3], -0.01)
    toml = '[powertrain]\ntype = "turboshaft_map"\n[turboshaft_map]\nfile = "map.csv"\n'
    path = _write(tmp_path, toml=toml,
                  csv=_map_csv(rows, header="rpm,power_kW,altitude_m,fuel_flow_kgps"))
    with pytest.raises(UserError, match=r"line 5, column fuel_flow_kgps: -0\.01 is negative"):
        load_powertrain(path)


@pytest.mark.parametrize("extra, text", [
    (["--powertrain", "PT"], "line 7, column efficiency: -0.2 is not an efficiency"),
    (["--objective", "fuel"], "--objective fuel needs --powertrain FILE"),
    (["--powertrain", "e811_class", "--objective", "fuel"],
     "is electric (use --objective electric)"),
    (["--powertrain", "no_such_powertrain.toml"], "powertrain file not found"),
])
def test_cli_bad_powertrain_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, extra,
                                                                  text):
    path = _write(tmp_path, csv=_map_csv(_bad_rows("negative")))
    out = tmp_path / "out"
    argv = ["schedule", MISSION, "--nogo", "none", "--plots", "none", "--out", str(out),
            *[str(path) if a == "PT" else a for a in extra]]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("propsched: error: ") and text in err
    assert err.count("\n") == 1
    assert not out.exists()


def test_map_axes_need_two_values(tmp_path):
    rows = [(1000, q, 0.9) for q in (10, 100)]
    with pytest.raises(UserError, match="column rpm: a map axis needs at least 2 values"):
        load_powertrain(_write(tmp_path, csv=_map_csv(rows)))
