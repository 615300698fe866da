"""Powertrain-aware scheduling: a flat efficiency map gives the shaft schedule back (rpm and
energy scaled by the efficiency), the motor's limits hold at every step of every schedule the
NLP decides, and the CLI reports shaft and fuel / battery savings side by side with the
powertrain columns and figure."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from propsched.cli import main
from propsched.geometry import load_propeller
from propsched.powertrain import MotorMap, Powertrain, load_powertrain
from propsched.powertrain.files import BUNDLED
from propsched.schedule.mission import load_mission
from propsched.schedule.run import solve_mission

ROOT = Path(__file__).resolve().parents[1]
#: a Velis-class propeller of the test_aircraft_chain design (tests/data/powertrain/README.md)
VELIS_PROP = ROOT / "tests" / "data" / "powertrain" / "velis_p16g3.json"
VELIS = ROOT / "missions" / "velis_class.csv"


def _velis(mode="multi", **kw):
    return solve_mission(load_mission(VELIS), load_propeller(VELIS_PROP), mode=mode,
                            progress=False, diagnostics=False, **kw)


def test_flat_map_gives_the_shaft_schedule_and_scales_its_energy():
    eta = 0.9
    rpm, torque = (300.0, 1000, 2000, 3500), (0.0, 100, 250, 500)
    flat = Powertrain("flat", MotorMap(rpm, torque, (eta,) * 16, 1.0))
    shaft = _velis()
    electric = _velis(powertrain=flat, objective="electric")
    a, b = shaft.modes["multi"], electric.modes["multi"]
    # the same objective up to a constant factor, so the same optimum; the two NLPs differ in
    # layout (a shaft-power variable), so Ipopt (tolerance 1e-9) ends at rpm up to ~1e-5 rpm
    # apart (measured 8e-6 rpm, 9e-9 relative) where the power is flat in rpm
    np.testing.assert_allclose(b.table.rpm, a.table.rpm, rtol=1e-6, atol=0)
    dt = electric.mission.duration_s
    battery = np.sum(flat.consumption_of_steps(b.table.rpm, b.table.power,
                                               electric.mission.altitude_m,
                                               electric.mission.velocity_mps) * dt)
    assert battery == pytest.approx(a.energy() / eta, rel=1e-9)
    assert b.cost() == pytest.approx(a.energy() / eta, rel=1e-9)


def test_motor_limits_hold_at_every_step(tmp_path):
    text = (BUNDLED / "e811_class.toml").read_text()
    text = text.replace("max_torque_Nm = 220.0", "max_torque_Nm = 170.0")
    text = text.replace("max_power_kW = 57.6", "max_power_kW = 45.0")
    (tmp_path / "tight.toml").write_text(text)
    pt = load_powertrain(tmp_path / "tight.toml")
    result = _velis(mode="both", powertrain=pt, objective="electric")
    lim = pt.limits
    binding = 0
    for mode, oc in result.modes.items():
        for t in (oc.table, oc.table_relaxed):
            op = pt.operating_point(t.rpm, t.power, result.mission.altitude_m,
                                    result.mission.velocity_mps)
            assert np.all(op["torque_Nm"] <= lim.max_torque_Nm * (1 + 1e-9)), mode
            assert np.all(op["power_W"] <= lim.max_power_W * (1 + 1e-9)), mode
            assert np.all(op["rpm"] <= lim.max_rpm + 1e-9), mode
            assert np.all(np.abs(t.thrust / result.mission.thrust_N - 1) < 1e-4)
            binding += int(np.sum(op["torque_Nm"] > 0.98 * lim.max_torque_Nm))
    assert binding > 0  # the tightened limits do bind: the test can fail
    assert result.check_failures() == []


@pytest.mark.slow  # the whole command with its figures: ~9 s on a loaded 2-core machine
def test_cli_electric_reports_battery_energy_peak_power_and_the_map(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["schedule", str(VELIS), "--propeller", str(VELIS_PROP), "--nogo", "none",
                 "--no-diagnostics", "--powertrain", "e811_class", "--objective", "electric",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "battery kWh" in text and "battery saving" in text
    s = json.loads((out / "summary.json").read_text())["powertrain"]
    assert s["kind"] == "electric" and s["objective"] == "electric"
    multi, three = s["schedules"]["multi"], s["schedules"]["three"]
    assert multi["battery_energy_kWh"] > multi["shaft_energy_kWh"]  # losses
    assert 0 < multi["battery_used_percent"] < 100
    c = s["comparisons"]["three"]
    # (summary.json rounds to 6 decimals: 1e-6 kWh of ~10 kWh is 1e-5 % of the saving)
    assert c["battery_saving_percent"] == pytest.approx(
        100 * (1 - multi["battery_energy_kWh"] / three["battery_energy_kWh"]), abs=1e-4)
    # the electric objective spends no more battery energy than the 3-speed schedule
    assert c["battery_saving_percent"] >= -1e-9
    frame = pd.read_csv(out / "schedule_multi.csv")
    for col in ("engine_rpm", "engine_torque_Nm", "powertrain_efficiency",
                "electric_power_kW", "powertrain_limits_ok"):
        assert col in frame
    assert frame.powertrain_limits_ok.all()
    assert frame.electric_power_kW.max() == pytest.approx(multi["peak_electric_power_kW"],
                                                          rel=1e-4)
    assert (out / "powertrain_map.png").stat().st_size > 10_000


def test_operating_points_figure_is_drawn(tmp_path):
    from propsched.powertrain.plots import operating_points_figure

    for name in ("e811_class", "pw127_class"):
        pt = load_powertrain(name)
        top = pt.limits.max_rpm / pt.gearbox.ratio
        rpm = np.array([0.6, 0.8, 0.95]) * top
        power = np.array([0.3, 0.5, 0.8]) * pt.limits.max_power_W
        path = operating_points_figure(pt, np.array([0.0, 500, 1000]), np.array([30.0, 40, 50]),
                                       np.ones(3), {"multi": (rpm, power)},
                                       tmp_path / f"{name}.png")
        assert path.stat().st_size > 10_000


def test_cli_fuel_objective_reports_shaft_and_fuel_savings_vs_each_baseline(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["schedule", str(ROOT / "missions" / "reference_103.csv"), "--nogo", "none",
                 "--plots", "none", "--no-diagnostics", "--powertrain", "paper_turboshaft",
                 "--objective", "fuel", "--baseline", "optimal",
                 "--levels", "climb=2405,cruise=82%,descent=82%,reference=2405",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "fuel kg" in text and "fuel saving" in text
    s = json.loads((out / "summary.json").read_text())["powertrain"]
    for name in ("three", "levels"):
        c = s["comparisons"][name]
        assert {"shaft_saving_percent", "fuel_saving_percent"} <= set(c)
        # fuel is what the multi schedule minimised: it burns no more than either baseline
        assert c["fuel_saving_percent"] >= -1e-9
    frame = pd.read_csv(out / "schedule_levels.csv")
    assert {"fuel_flow_kgps", "sfc_kg_per_kWh", "engine_rpm"} <= set(frame.columns)


@pytest.mark.parametrize("name, objective", [("e811_class", "electric"),
                                             ("paper_turboshaft", "fuel")])
def test_powertrain_nlp_derivatives_match_finite_differences(tmp_path, name, objective):
    import casadi as ca

    from propsched.schedule.derivative_check import check_derivatives
    from propsched.schedule.limits import Limits
    from propsched.schedule.problem import ModeProblem

    lines = VELIS.read_text().splitlines()
    header = next(k for k, s in enumerate(lines) if s.startswith("step,"))
    (tmp_path / "m.csv").write_text("\n".join(lines[header:header + 6]) + "\n")
    mission = load_mission(tmp_path / "m.csv")
    pt = load_powertrain(name)
    p = ModeProblem("multi", mission, load_propeller(VELIS_PROP), Limits(), powertrain=pt,
                    objective=objective)
    nlp = p.nlp
    assert "motor_torque" in nlp.layout.constraints or pt.limits.max_torque_Nm is None
    x = p.start().copy()
    # the shaft-power variables a little off the section powers: a general point
    x[nlp.layout.x["shaft_power"]] = 1.02 * (nlp.solution(x, None, None, "", 0, 0.0).power
                                             / nlp.objective.power_scale)
    # the columns the powertrain blocks touch, and two of the others
    cols = np.r_[nlp.layout.x["rpm"], nlp.layout.x["shaft_power"], nlp.layout.x["pitch"][:1],
                 nlp.layout.x["alpha"][:1]]
    assert check_derivatives(nlp, x, cols=cols) == []
    # Lagrangian Hessian (upper triangle) vs central differences of its gradient
    rng = np.random.default_rng(0)
    lam_f, lam_g = 0.7, rng.normal(size=nlp.ng)
    hess = np.asarray(ca.DM(nlp.hess_sp, ca.DM(nlp.eval_hess(x, lam_f, lam_g))))

    def grad_lag(z):
        return lam_f * nlp.eval_grad_f(z) + nlp.jacobian(z).T @ lam_g

    for j in cols:
        h = 1e-6 * max(1.0, abs(x[j]))
        e = np.zeros(nlp.nx)
        e[j] = h
        fd = (grad_lag(x + e) - grad_lag(x - e)) / (2 * h)
        full = np.triu(hess) + np.triu(hess, 1).T
        np.testing.assert_allclose(full[:, j], fd, rtol=1e-4,
                                   atol=1e-6 * max(1.0, np.abs(fd).max()))


def test_thrust_beyond_the_motor_power_limit_names_the_limit(tmp_path, capsys):
    text = (BUNDLED / "e811_class.toml").read_text().replace("max_power_kW = 57.6",
                                                              "max_power_kW = 30.0")
    (tmp_path / "weak.toml").write_text(text)
    out = tmp_path / "s"
    code = main(["schedule", str(VELIS), "--propeller", str(VELIS_PROP), "--nogo", "none",
                 "--plots", "none", "--no-diagnostics", "--mode", "multi", "--powertrain",
                 str(tmp_path / "weak.toml"), "--objective", "electric", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "power limit 30 kW" in err and "holds step(s) 1," in err and "weak.toml" in err
    assert not out.exists()


def test_batch_rows_carry_the_powertrain_totals(tmp_path, capsys):
    lines = [s for s in VELIS.read_text().splitlines() if not s.startswith("#")]
    folder = tmp_path / "missions"
    folder.mkdir()
    (folder / "a.csv").write_text("\n".join(lines[:5]) + "\n")  # takeoff and climb
    (folder / "b.csv").write_text("\n".join([lines[0], *(
        f"{k + 1}," + row.split(",", 1)[1] for k, row in enumerate(lines[6:9]))]) + "\n")
    out = tmp_path / "out"
    assert main(["schedule", str(folder), "--propeller", str(VELIS_PROP), "--nogo", "none",
                 "--plots", "none", "--no-diagnostics", "--mode", "multi", "--powertrain",
                 "e811_class", "--objective", "electric", "--out", str(out)]) == 0
    table = pd.read_csv(out / "batch_summary.csv")
    assert list(table.status) == ["ok", "ok"]
    assert (table.multi_battery_energy_kWh > table.energy_multi_kWh).all()
    assert "electric_power_kW" in pd.read_csv(out / "a" / "schedule_multi.csv")
