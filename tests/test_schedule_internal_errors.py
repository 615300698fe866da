"""A bug inside the mission NLP's callbacks is an internal error, never a user error.

An exception raised inside a CasADi callback (here an ``IndexError`` injected into the
constraint-Jacobian evaluation) must come out of the solve as itself, chained to an
:class:`InternalError` — not as an Ipopt status that the scheduler reports as a user error
("try other rpm or blade-angle limits", exit 2) after retrying other starts. Ctrl-C inside a
callback must stop the run as ``KeyboardInterrupt``, not count as a failed start.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from schedule_cases import DATA, LIMITS, schedule_propeller

from propsched.errors import InternalError, UserError
from propsched.schedule.mission import mission_from_arrays
from propsched.schedule.nlp import MissionNLP
from propsched.schedule.problem import ModeProblem

ROOT = Path(__file__).resolve().parents[1]
MESSAGE = "injected fault in eval_jac_g"


def _mission():
    return mission_from_arrays([1000.0, 3048.0, 700.0], [80.0, 114.15, 100.21],
                               [6500.0, 3300.0, 1417.0], phase=["climb", "cruise", "descent"])


def _raise(exc):
    def eval_jac_g(self, x):
        raise exc

    return eval_jac_g


def test_callback_exception_is_reraised_as_internal_error_after_one_start(monkeypatch):
    problem = ModeProblem("multi", _mission(), schedule_propeller(), LIMITS)
    monkeypatch.setattr(MissionNLP, "eval_jac_g", _raise(IndexError(MESSAGE)))
    with pytest.raises(InternalError) as err:
        problem.solve()
    assert not isinstance(err.value, UserError)
    assert isinstance(err.value.__cause__, IndexError)
    assert MESSAGE in str(err.value) and "mission_jac_g" in str(err.value)
    assert problem.solve_log == []  # no failed start recorded, no retry from other starts
    # the stored error is cleared: the next solve with a working Jacobian succeeds
    monkeypatch.undo()
    assert problem.solve().success


def test_keyboard_interrupt_in_a_callback_propagates(monkeypatch):
    problem = ModeProblem("multi", _mission(), schedule_propeller(), LIMITS)
    monkeypatch.setattr(MissionNLP, "eval_jac_g", _raise(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        problem.solve()
    assert problem.solve_log == []


def test_cli_exits_1_with_the_message_on_an_injected_callback_fault(tmp_path):
    mission = tmp_path / "m.csv"
    mission.write_text("step,phase,altitude_m,velocity_mps,thrust_N\n"
                       "1,climb,1000,80,6500\n2,cruise,3048,114.15,3300\n"
                       "3,descent,700,100.21,1417\n")
    driver = (
        "import sys\n"
        "from propsched.schedule.nlp import MissionNLP\n"
        "def eval_jac_g(self, x):\n"
        f"    raise IndexError({MESSAGE!r})\n"
        "MissionNLP.eval_jac_g = eval_jac_g\n"
        "from propsched.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n")
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-c", driver, "schedule", str(mission), "--propeller",
         str(DATA / "test_propeller.json"), "--nogo", "none", "--mode", "multi", "--out",
         str(out)], capture_output=True, text=True, timeout=300,
        env={**os.environ, "PYTHONPATH": str(ROOT / "src")}, cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert MESSAGE in proc.stderr
    assert "try other" not in proc.stderr  # not disguised as a limits problem
    assert not out.exists()  # no partial output


def test_ctrl_c_swallowed_by_casadi_still_stops_the_run(monkeypatch):
    """A SIGINT that arrives while Ipopt runs C code reaches CasADi's interrupt check, which
    swallows the KeyboardInterrupt (a "KeyboardInterruptException" warning, a failed solve,
    and the next start would run). Simulated by a solver that swallows it the same way: the
    run must still stop with KeyboardInterrupt after that one start."""
    import signal

    problem = ModeProblem("multi", _mission(), schedule_propeller(), LIMITS)
    real = problem.nlp.solver

    def swallowing_solver(**args):
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            pass  # what CasADi's intermediate callback does
        return real(**args)

    monkeypatch.setattr(problem.nlp, "solver", swallowing_solver)
    with pytest.raises(KeyboardInterrupt):
        problem.solve()
    assert problem.solve_log == []
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handler restored
