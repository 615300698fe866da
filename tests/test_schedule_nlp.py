"""The mission NLP against independent references.

* its per-section CasADi function IS the shared numpy BEM equations (same numbers);
* its assembled gradient, Jacobian and Hessian agree with finite differences;
* per step, its optimum equals a brute-force search (rpm in 1-rpm steps, pitch trimmed by the
  numpy BEM with the tabulated polars) within 0.1 % of power;
* the smoothed-BEM power at the solution equals the exact numpy BEM within 0.5 %;
* step k of the NLP uses row k of the mission;
* unreachable thrust and Ipopt failures are reported, not hidden.
"""

import math
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from schedule_cases import LIMITS, schedule_propeller, schedule_rotor

from propsched.bem import OK, Operating, analyze, trim_pitch
from propsched.bem.backend import NUMPY
from propsched.bem.equations import LossModel, inflow_residual, section_loads
from propsched.config import RunConfig, current, use
from propsched.errors import UserError
from propsched.geometry import load_propeller
from propsched.schedule.casadi_polars import MODEL_FIELDS, TRUSTED_FIELDS, SmoothPolars
from propsched.schedule.derivative_check import check_derivatives
from propsched.schedule.mission import mission_from_arrays
from propsched.schedule.nlp import twist75
from propsched.schedule.problem import ModeProblem
from propsched.schedule.run import solve_mission
from propsched.schedule.sections import (
    MACH_FIELDS,
    SECTION,
    SMOOTHING,
    STALL_FIELDS,
    compiled_section_functions,
    section_functions,
)


def brute_force(velocity, altitude, thrust, limits=LIMITS, rpm_lo=None, rpm_hi=None):
    """Minimum exact-BEM power over rpm in 1-rpm steps (pitch trimmed by the numpy BEM) with
    the NLP's constraints: status ok, every alpha in its trusted range, tip Mach, rpm and pitch
    limits. Returns (rpm, power, rpm grid, power grid)."""
    from propsched.atmosphere import isa

    a = float(isa(altitude).speed_of_sound_mps)
    r_tip = schedule_propeller().radius_m
    tip_rpm = math.sqrt((limits.tip_mach_max * a) ** 2 - velocity**2) / r_tip * 30 / math.pi
    lo = limits.rpm_min if rpm_lo is None else rpm_lo
    hi = min(limits.rpm_max, tip_rpm) if rpm_hi is None else rpm_hi
    rpm = np.arange(math.ceil(lo), math.floor(hi) + 1, 1.0)
    op = Operating.flight(np.full(rpm.size, velocity), rpm, np.full(rpm.size, altitude))
    tr = trim_pitch(schedule_rotor(), op, thrust, pitch_bounds=limits.pitch_offset_bounds(
        twist75(schedule_propeller())))
    r = tr.result
    ok = tr.reachable[0] & (r.status[0] == OK) & r.alpha_trusted[0].all(axis=-1)
    power = np.where(ok, r.power[0], np.inf)
    k = int(np.argmin(power))
    return rpm[k], power[k], rpm, power


def exact_power_at(rpm, velocity, altitude, thrust):
    op = Operating.flight([velocity], [rpm], [altitude])
    tr = trim_pitch(schedule_rotor(), op, thrust, pitch_bounds=LIMITS.pitch_offset_bounds(
        twist75(schedule_propeller())))
    assert tr.reachable[0, 0]
    return float(tr.result.power[0, 0])


# three steps of different character: climb, cruise at the top of climb altitude, descent
STEPS = {"altitude_m": [1000.0, 3048.0, 700.0], "velocity_mps": [80.0, 114.15, 100.21],
         "thrust_N": [6500.0, 3300.0, 1417.0]}


@lru_cache(maxsize=1)
def _three_step_solution():
    m = mission_from_arrays(STEPS["altitude_m"], STEPS["velocity_mps"], STEPS["thrust_N"],
                            phase=["climb", "cruise", "descent"])
    problem = ModeProblem("multi", m, schedule_propeller(), LIMITS)
    return problem, problem.solve()


@pytest.mark.parametrize("reynolds", [False, True])
@pytest.mark.parametrize("compressible", [False, True])
def test_casadi_section_function_is_the_shared_numpy_equations(compressible, reynolds):
    """The NLP builds its constraints from propsched.bem.equations: evaluated numerically, the
    CasADi function returns what the numpy path of the same equations returns (Mach-0 polars,
    and polars corrected to the element Mach number at a tip-like 0.78; station-Re polars, and
    Reynolds-dependent ones at the element's own Re, the unknown then being the position in
    the trusted range there)."""
    # the schedule tests' propeller has Re-less CSV polars; the bundled one database airfoils
    prop = load_propeller(None) if reynolds else schedule_propeller()
    mode = "flight" if reynolds else "station"
    smooth = SmoothPolars(prop.polar_table(config=RunConfig(reynolds=mode)))
    sec = prop.sections()
    s = 17
    omega, pitch, phi, v, rho, nu = 190.0, math.radians(2.0), math.radians(38.0), 95.0, 1.0, 2e-5
    sound = math.hypot(v, omega * sec.r_m[s]) / 0.78  # element Mach 0.78
    alpha = sec.twist_rad + pitch - phi  # every section at the same phi; use section s
    re = sec.chord_m * np.hypot(v, omega * sec.r_m) / nu
    model = smooth.model_inputs(alpha, re if reynolds else None)[:, s]
    mach = smooth.section_mach
    mach_q = [sound, mach.thickness[s], mach.kappa[s], mach.mach_ref[s]]
    stall = [a[s] for a in smooth.stall_data(re if reynolds else None)]
    trusted = [0.0] * 4
    z2 = alpha[s]
    x = None
    if reynolds:
        trusted = [a[s] for a in smooth.trusted_model(re)]
        z2 = (alpha[s] - trusted[0]) / (trusted[2] - trusted[0])
        x = math.log(re[s])
    polar = SmoothPolars.local_model(*model, x=x)
    if compressible:
        polar = SmoothPolars.local_model_mach(*model, thickness=mach_q[1], kappa=mach_q[2],
                                              mach_ref=mach_q[3], stall=stall, ops=np,
                                              smoothing=SMOOTHING, x=x)
    kw = {"theta": sec.twist_rad[s] + pitch, "r": sec.r_m[s], "chord": sec.chord_m[s],
          "blades": prop.blades, "r_tip": prop.radius_m, "r_hub": prop.hub_radius_m,
          "velocity": v, "omega": omega, "polar": polar,
          "loss": LossModel(smoothing=SMOOTHING), "ops": NUMPY,
          "speed_of_sound": sound if compressible else None}
    res = inflow_residual(phi, **kw)[0]
    loads = section_loads(phi, rho=rho, **kw)
    ref = np.array([res, loads.dT_dr * sec.dr_m[s], loads.dQ_dr * sec.dr_m[s] * omega])
    q = SECTION.vector(
        velocity=v, rho=rho, r=sec.r_m[s], chord=sec.chord_m[s], twist=sec.twist_rad[s],
        dr=sec.dr_m[s], blades=prop.blades, r_tip=prop.radius_m, r_hub=prop.hub_radius_m, nu=nu,
        **dict(zip(MODEL_FIELDS, model, strict=True)),
        **dict(zip(MACH_FIELDS, mach_q, strict=True)),
        **dict(zip(TRUSTED_FIELDS, trusted, strict=True)),
        **dict(zip(STALL_FIELDS, stall, strict=True)))
    funs_of = (section_functions(compressible=compressible, reynolds=reynolds),
               compiled_section_functions(compressible=compressible, reynolds=reynolds)[0])
    for funs in funs_of:
        got = np.asarray(funs[0](ca.DM([omega, pitch, z2]), ca.DM(q))).ravel()[:3]
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-13)
    if compressible:  # the correction changes the answer: the test exercises it
        z = ca.DM([omega, pitch, z2])
        plain = np.asarray(section_functions(reynolds=reynolds)[0](z, ca.DM(q))).ravel()[:3]
        assert abs(plain[1] / ref[1] - 1) > 1e-3


def _perturbed_point(nlp, sol):
    rng = np.random.default_rng(0)
    x = sol.x + rng.normal(0, 1e-3, sol.x.size)
    x[nlp.layout.x["thrust_excess"]] = x[nlp.layout.x["thrust_shortfall"]] = 1e-3
    return x, rng.normal(0, 1, nlp.ng)


def _fd_columns(nlp):
    lay = nlp.layout
    return np.concatenate([lay.x["rpm"], lay.x["pitch"], lay.x["alpha"][[0, 5, 40, 70]],
                           lay.x["thrust_excess"][:1], lay.x["thrust_shortfall"][:1]])


def test_assembled_derivatives_match_finite_differences():
    """Jacobian and gradient by the NLP's own debug check (central differences, h = 1e-7:
    truncation and round-off both ~1e-7 relative, so 1e-5 separates a wrong entry from noise);
    any mismatch is reported by constraint and variable block and step."""
    problem, sol = _three_step_solution()
    nlp = problem.nlp
    x, lam_g = _perturbed_point(nlp, sol)
    bad = check_derivatives(nlp, x, cols=_fd_columns(nlp))
    assert not bad, "\n".join(str(b) for b in bad[:10])
    hess = np.asarray(ca.DM(nlp.hess_sp, ca.DM(nlp.eval_hess(x, 0.7, lam_g)))).copy()
    hess = np.triu(hess) + np.triu(hess, 1).T
    h = 1e-7

    def lag_grad(y):
        return 0.7 * nlp.eval_grad_f(y) + nlp.jacobian(y).T @ lam_g

    for j in _fd_columns(nlp):
        e = np.zeros(nlp.nx)
        e[j] = h
        dl = (lag_grad(x + e) - lag_grad(x - e)) / (2 * h)
        wrong = np.flatnonzero(~np.isclose(hess[:, j], dl, rtol=1e-4, atol=1e-5))
        assert wrong.size == 0, [f"{nlp.layout.describe_x(i)} x {nlp.layout.describe_x(j)}"
                                 for i in wrong[:5]]


def test_derivative_check_names_a_wrong_jacobian_entry(monkeypatch):
    """The debug check can fail: one corrupted dT/dpitch entry of step 2 is reported as the
    thrust row of step 2 against the pitch of step 2, and nothing else."""
    problem, sol = _three_step_solution()
    nlp = problem.nlp
    x, _ = _perturbed_point(nlp, sol)
    lay = nlp.layout
    row, col = lay.g["thrust"][1], lay.x["pitch"][1]
    good = nlp.eval_jac_g
    nz = nlp.jac_sp.get_nz(int(row), int(col))

    def corrupted(y):
        values = good(y).copy()
        values[nz] *= 1.01
        return values

    monkeypatch.setattr(nlp, "eval_jac_g", corrupted)
    bad = check_derivatives(nlp, x, cols=_fd_columns(nlp))
    assert [str(b) for b in bad] == [str(bad[0])] and len(bad) == 1
    assert str(bad[0]).startswith("d thrust [step 2] / d pitch [step 2]")


def test_layout_lookup_names_every_block():
    problem, _ = _three_step_solution()
    lay = problem.nlp.layout
    S = problem.nlp.n_sections
    assert str(lay.describe_g(lay.g["bem_residual"][S + 3])) == "bem_residual [step 2, section 3]"
    assert str(lay.describe_g(lay.g["thrust"][2])) == "thrust [step 3]"
    assert str(lay.describe_x(lay.x["rpm"][0])) == "rpm [step 1]"
    assert lay.describe_x(lay.x["alpha"][-1]) .step == 3
    # every index belongs to exactly one block, in order
    names = [lay.describe_g(i).block for i in range(lay.ng)]
    assert names == [b for b in lay.constraints for _ in range(lay.constraints[b].size)]
    assert lay.nx == sum(b.size for b in lay.variables.values())


def test_per_step_nlp_optimum_equals_brute_force_within_0p1_percent():
    _, sol = _three_step_solution()
    assert sol.success and sol.infeasible_steps().size == 0
    for i in range(3):
        v, h, t = (STEPS[k][i] for k in ("velocity_mps", "altitude_m", "thrust_N"))
        rpm_bf, p_bf, _, _ = brute_force(v, h, t)
        p_nlp = exact_power_at(sol.rpm[i], v, h, t)
        assert p_nlp == pytest.approx(p_bf, rel=1e-3), (i, sol.rpm[i], rpm_bf)
        # the NLP's schedule is no worse than the brute force beyond grid/model resolution
        assert p_nlp >= p_bf * (1 - 1e-3)


def test_smoothed_bem_power_at_the_solution_equals_exact_bem_within_0p5_percent():
    problem, sol = _three_step_solution()
    m = problem.mission
    op = Operating.flight(m.velocity_mps, sol.rpm, m.altitude_m)
    exact = analyze(schedule_rotor(), op, sol.pitch[None, :])
    assert np.all(exact.status == OK)
    assert np.max(np.abs(sol.power / exact.power[0] - 1.0)) < 5e-3
    assert np.max(np.abs(sol.thrust / m.thrust_N - 1.0)) < 1e-8  # thrust equality holds
    assert np.max(np.abs(exact.thrust[0] / m.thrust_N - 1.0)) < 5e-3
    # every section inside its trusted polar range, tip Mach within the limit
    assert np.all(exact.alpha_trusted)
    assert np.all(exact.tip_mach <= LIMITS.tip_mach_max + 1e-9)


def test_step_k_of_the_nlp_uses_row_k_of_the_mission():
    h = np.array([0.0, 1500.0, 3048.0, 700.0, 300.0])
    v = np.array([55.0, 85.0, 114.15, 100.0, 72.0])
    t = np.array([9000.0, 5500.0, 3300.0, 1417.0, 1600.0])
    fwd = ModeProblem("multi", mission_from_arrays(h, v, t), schedule_propeller(), LIMITS).solve()
    rev = ModeProblem("multi", mission_from_arrays(h[::-1], v[::-1], t[::-1]), schedule_propeller(),
                      LIMITS).solve()
    assert np.allclose(fwd.thrust, t, rtol=1e-8)
    assert np.allclose(rev.rpm[::-1], fwd.rpm, atol=0.5)
    assert np.allclose(rev.power[::-1], fwd.power, rtol=1e-6)


def test_unreachable_thrust_reports_step_required_and_reachable():
    m = mission_from_arrays([0.0, 500.0, 800.0], [60.0, 70.0, 80.0], [8000.0, 60000.0, 5000.0])
    with pytest.raises(UserError) as err:
        solve_mission(m, schedule_propeller(), LIMITS, mode="multi", progress=False)
    msg = str(err.value)
    assert "step 2: required 60000.0 N exceeds the max reachable" in msg
    assert "step 1" not in msg and "step 3" not in msg
    reach = float(msg.split("max reachable ")[1].split(" N")[0])
    assert 5000.0 < reach < 60000.0


def test_ipopt_failure_is_retried_then_reported():
    m = mission_from_arrays(STEPS["altitude_m"], STEPS["velocity_mps"], STEPS["thrust_N"])
    problem = ModeProblem("multi", m, schedule_propeller(), LIMITS, ipopt_options={"max_iter": 1})
    with pytest.raises(UserError) as err:
        problem.solve()
    assert "Maximum_Iterations_Exceeded" in str(err.value)
    assert "after 3 starts" in str(err.value)
    assert [e["start"] for e in problem.solve_log] == ["trim start 0", "trim start 1",
                                                       "trim start 2"]


def test_uncompiled_fallback_gives_the_same_schedule():
    """Without JIT compilation (``RunConfig(jit=False)``, ``PROPSCHED_NO_JIT=1`` on the
    command line) CasADi's virtual machine evaluates the same functions: same solution to
    solver precision."""
    _, sol = _three_step_solution()
    _, backend = compiled_section_functions(jit=False)
    assert "virtual machine" in backend
    m = mission_from_arrays(STEPS["altitude_m"], STEPS["velocity_mps"], STEPS["thrust_N"],
                            phase=["climb", "cruise", "descent"])
    with use(current().replace(jit=False)):
        problem = ModeProblem("multi", m, schedule_propeller(), LIMITS)
        vm = problem.solve()
    assert "virtual machine" in problem.nlp.backend
    assert np.allclose(vm.rpm, sol.rpm, atol=1e-3)
    assert vm.energy == pytest.approx(sol.energy, rel=1e-9)


def _three_mode_nlp(n_steps):
    """A 'three' NLP of ``n_steps`` steps cycling through climb, cruise and descent."""
    k = np.arange(n_steps) % 3
    m = mission_from_arrays(np.take(STEPS["altitude_m"], k), np.take(STEPS["velocity_mps"], k),
                            np.take(STEPS["thrust_N"], k),
                            phase=[("climb", "cruise", "descent")[i] for i in k])
    return ModeProblem("three", m, schedule_propeller(), LIMITS).nlp


def test_three_mode_kkt_has_no_dense_column():
    """The shared rpm levels keep the per-step sparsity (issue 16): every column of the
    constraint Jacobian and of the Hessian holds as many entries at 30 steps as at 9 (a level
    variable shared by all its steps would hold ~S entries per step), and each level is tied
    along its steps by two-entry rows."""
    small, large = _three_mode_nlp(9), _three_mode_nlp(30)
    for a, b in ((small.jac_sp, large.jac_sp), (small.hess_sp, large.hess_sp)):
        col_a, col_b = np.diff(a.colind()).max(), np.diff(b.colind()).max()
        assert col_b == col_a
    ties = large.layout.g["rpm_level_tie"]
    assert ties.size == 30 - 3
    jac = large.jacobian(large.pack([2000.0, 1800.0, 1500.0], np.zeros(30),
                                    np.full((30, large.n_sections), 0.5)))
    assert np.all(np.count_nonzero(jac[ties], axis=1) == 2)


def _velis_takeoff_nlp(tmp_path):
    """The NLP of the first five steps of the Velis-class mission flown by the powertrain
    tests' propeller, under the active run configuration, at its start point."""
    from propsched.schedule.limits import Limits
    from propsched.schedule.mission import load_mission

    root = Path(__file__).resolve().parents[1]
    lines = (root / "missions" / "velis_class.csv").read_text().splitlines()
    header = next(k for k, s in enumerate(lines) if s.startswith("step,"))
    (tmp_path / "m.csv").write_text("\n".join(lines[header:header + 6]) + "\n")
    prop = load_propeller(root / "tests" / "data" / "powertrain" / "velis_p16g3.json")
    problem = ModeProblem("multi", load_mission(tmp_path / "m.csv"), prop, Limits())
    return problem.nlp, problem.start()


@pytest.mark.parametrize("ncrit", [None, 9])
def test_tip_rpm_derivatives_under_default_physics(tmp_path, ncrit):
    """Default physics (element Re from the flight, Karman-Tsien with stall limits), on the
    default Ncrit 6 database and on the Ncrit 9 one: the assembled derivatives of the BEM
    residuals and thrust in the rpm and pitch of every step and in the tip sections'
    unknowns match central differences, at the tip sections too, where the compressible
    stall data move with the element Re (and so with the rpm). Before the stall data
    carried their ln-Re slopes into the NLP this was 3.8e-5 relative off at section 29 of
    the Velis-class blade (Ncrit 9); the check's 1e-5 (round-off and truncation of h = 1e-7
    are ~1e-7) separates the two."""
    with use(RunConfig(ncrit=ncrit)):
        nlp, x = _velis_takeoff_nlp(tmp_path)
        assert nlp.reynolds and nlp.compressible  # the default physics
        S = nlp.n_sections
        cols = nlp.layout.x["rpm"]
        tip_rows = nlp.layout.g["bem_residual"].reshape(-1, S)[:, -3:]
        tip_alpha = nlp.layout.x["alpha"].reshape(-1, S)[:, -3:].ravel()
        assert check_derivatives(nlp, x, cols=np.r_[cols, nlp.layout.x["pitch"], tip_alpha]) == []
        jac = nlp.jacobian(x)[np.ix_(tip_rows.ravel(), cols)]
        assert np.abs(jac).max() > 1e-3  # the tip residuals do depend on the rpm


def test_tip_derivative_check_fails_without_the_stall_data_slopes(tmp_path, monkeypatch):
    """The case above exercises the Re-dependence of the stall data: on the Ncrit 9 database
    (where the tip sections' stall data move with Re over these steps) the same check with the
    ln-Re slopes of the stall data dropped fails at the tip. (On the Ncrit 6 database the
    stall data of these steps do not move with Re where the blade sits: dropping the slopes
    changes no derivative there, measured, so that database cannot show the defect.)"""
    with use(RunConfig(ncrit=9)):
        nlp, x = _velis_takeoff_nlp(tmp_path)
        S = nlp.n_sections
        full = nlp.smooth.stall_model

        def without_slopes(re, pos=None):
            model = list(full(re, pos))
            model[1::2] = [np.zeros_like(v) for v in model[1::2]]
            return tuple(model)

        monkeypatch.setattr(nlp.smooth, "stall_model", without_slopes)
        nlp._cache_key = None
        bad = check_derivatives(nlp, x, cols=nlp.layout.x["rpm"])
    assert any(b.row.block == "bem_residual" and b.row.section >= S - 3 for b in bad)


def test_loading_ipopt_after_a_solver_prints_nothing():
    """``load_ipopt`` (before the forks of a two-mode schedule) in a process where a solver
    already loaded the plugin (an API user's, or an earlier schedule's) writes no CasADi
    warning: a user's one-line error message stayed two lines when it did."""
    import subprocess
    import sys

    code = ("import casadi as ca\n"
            "x = ca.MX.sym('x')\n"
            "ca.nlpsol('user', 'ipopt', {'x': x, 'f': x * x})\n"
            "from propsched.schedule.nlp import load_ipopt\n"
            "load_ipopt()\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, timeout=120)
    assert "already in use" not in done.stdout + done.stderr
    assert done.stdout + done.stderr == ""
