"""What keeps the mission NLP's memory per step small (issue 16) and can silently regress:

* the layout's per-instance index arrays and nonzero maps are int32, not numpy's int64;
* the section functions evaluated in chunks give exactly the one-map values (the chunking
  only bounds CasADi's per-map pattern storage);
* a released NLP refuses to solve or evaluate with a clear InternalError while the numpy BEM
  trim, the starts and packing (used by the polish and the baseline restart) keep working.
"""

import numpy as np
import pytest
from schedule_cases import LIMITS, schedule_propeller

from propsched.errors import InternalError
from propsched.schedule.layout import index_dtype
from propsched.schedule.mission import mission_from_arrays
from propsched.schedule.problem import ModeProblem
from propsched.schedule.sections import SECTION, BufferedMap, compiled_section_functions

MISSION = {"altitude_m": [1000.0, 3048.0, 700.0, 300.0],
           "velocity_mps": [80.0, 114.15, 100.21, 72.0],
           "thrust_N": [6500.0, 3300.0, 1417.0, 1600.0]}


def _problem(mode="multi"):
    m = mission_from_arrays(MISSION["altitude_m"], MISSION["velocity_mps"], MISSION["thrust_N"],
                            phase=["climb", "cruise", "descent", "descent"])
    return ModeProblem(mode, m, schedule_propeller(), LIMITS)


def test_index_dtype_is_int32_until_int64_is_needed():
    assert index_dtype(10) == np.int32
    assert index_dtype(2**31 - 2) == np.int32
    assert index_dtype(2**31) == np.int64


@pytest.mark.parametrize("mode", ["multi", "three"])
def test_layout_index_arrays_are_int32(mode):
    nlp = _problem(mode).nlp
    lay = nlp.layout
    arrays = {f"x[{k}]": v for k, v in lay.x.items()} | {f"g[{k}]": v for k, v in lay.g.items()}
    arrays |= {"jac nonzero map": lay._jac_inv, "hess nonzero map": lay._hess_inv,
               "step_of_inst": nlp.step_of_inst, "sec_of_inst": nlp.sec_of_inst,
               "var_of_step": nlp.var_of_step}
    for b in [*lay.variables.values(), *lay.constraints.values()]:
        arrays[f"{b.name}.step"] = b.step
        if b.section_input is not None:
            arrays[f"{b.name}.member_of_inst"] = b.section_input.member_of_inst
        if b.section_output is not None:
            arrays[f"{b.name}.row_of_inst"] = b.section_output.row_of_inst
    wide = {k: v.dtype for k, v in arrays.items() if v.dtype != np.int32}
    assert not wide


def test_chunked_section_map_equals_one_map_exactly():
    """Chunks of 7 (with a remainder chunk) against one map over all 50 instances: the same
    compiled per-instance code, so bit-identical values; the outputs follow the inputs."""
    rng = np.random.default_rng(3)
    n = 50
    z = np.column_stack([rng.uniform(100, 250, n), rng.uniform(-0.2, 0.2, n),
                         rng.uniform(0.1, 1.2, n)])
    q = rng.uniform(0.05, 1.0, (n, SECTION.width))
    # tip and hub radius around the section radii
    q[:, SECTION.column("r_tip")], q[:, SECTION.column("r_hub")] = 1.5, 0.2
    w = rng.normal(size=(n, 3))
    for fun, inputs, width in zip(compiled_section_functions()[0], ([z, q], [z, q, w]),
                                  (12, 6), strict=True):
        chunked = BufferedMap(fun, n, inputs, width, chunk=7)
        whole = BufferedMap(fun, n, inputs, width, chunk=n)
        assert len(chunked._calls) == 8 and len(whole._calls) == 1
        a = chunked().copy()
        assert np.all(np.isfinite(a)) and np.array_equal(a, whole())
        z[:, 0] *= 1.01  # evaluated in place: a changed input changes every chunk's rows
        changed = np.any(chunked() != a, axis=1)
        assert changed.all()
        z[:, 0] /= 1.01


def test_released_problem_refuses_to_solve_while_trim_still_works():
    problem = _problem()
    sol = problem.solve()
    steps = np.arange(problem.mission.n_steps)
    before = problem.trim(steps, sol.rpm)
    problem.release_nlp()
    with pytest.raises(InternalError, match="was released"):
        problem.solve(warm=sol)
    with pytest.raises(InternalError, match="was released"):
        problem.nlp.eval_f(sol.x)
    after = problem.trim(steps, sol.rpm)
    for a, b in zip(before, after, strict=True):
        np.testing.assert_array_equal(a, b)
    # starts and packing (the baseline restart packs a start from a released multi problem)
    x = problem.start_at(sol.rpm_var)
    assert x.shape == sol.x.shape
    assert np.array_equal(problem.nlp.unpack(problem.nlp.pack(sol.rpm_var, sol.pitch, sol.phi))[1],
                          sol.pitch)
    assert problem.nlp.solver is None and problem.nlp.layout.jac_sp is None
