"""Large BEM batches split into blocks of points on threads (:mod:`propsched.bem.blocks`).

The BEM of an operating point does not depend on the other points of its batch, so the joined
block results must equal the one-batch results exactly (every field, bit for bit), for the
analysis and for the pitch trim with and without warm starts; the thread count is a process
setting (:func:`propsched.runtime.set_bem_threads`) that the commands layer takes from
``--threads`` or ``PROPSCHED_THREADS``, a bad value a one-line user error.
"""

import os
from dataclasses import fields, is_dataclass

import numpy as np
import pytest

from propsched import runtime
from propsched.bem import Operating, Rotor, analyze, blocks, trim_pitch
from propsched.config import THREADS_ENV, threads_from_environment
from propsched.errors import UserError
from propsched.geometry import load_propeller


def _assert_identical(a, b, path=""):
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if is_dataclass(x):
            _assert_identical(x, y, f"{path}{f.name}.")
        else:
            assert np.array_equal(x, y, equal_nan=True), f"{path}{f.name} differs"


@pytest.fixture(autouse=True)
def _threads_restored():
    """Each test leaves the process's BEM thread setting as it found it."""
    before = runtime.bem_threads_setting()
    yield
    runtime.set_bem_threads(before)


@pytest.fixture(scope="module")
def case():
    prop = load_propeller(None)
    rotor = Rotor.from_propellers([prop])
    rng = np.random.default_rng(7)
    n = 301  # not a multiple of the block count: uneven blocks
    v = rng.uniform(40.0, 130.0, n)
    rpm = rng.uniform(1100.0, 2800.0, n)
    alt = rng.uniform(0.0, 7000.0, n)
    thrust = rng.uniform(2000.0, 11000.0, n)
    return rotor, Operating.flight(v, rpm, alt), thrust


def _run(monkeypatch, threads, fn, max_elements=10**9):
    runtime.set_bem_threads(threads)
    monkeypatch.setattr(blocks, "MIN_ELEMENTS_PER_BLOCK", 100)  # split this small batch
    monkeypatch.setattr(blocks, "MAX_ELEMENTS_PER_BLOCK", max_elements)
    return fn()


@pytest.mark.parametrize("threads", [2, 3, "1, blocks of at most 40 points"])
def test_blocks_equal_one_batch(monkeypatch, case, threads):
    rotor, op, thrust = case
    cap = 10**9
    if isinstance(threads, str):  # one thread, the batch cut for bounded memory (8 blocks)
        threads, cap = 1, 40 * rotor.r.shape[-1]
        assert len(_run(monkeypatch, 1, lambda: blocks.point_blocks(301, 31), cap)) == 8
    pitch = np.linspace(-0.1, 0.4, op.velocity.shape[1])[None, :]
    one = _run(monkeypatch, 1, lambda: analyze(rotor, op, pitch))
    split = _run(monkeypatch, threads, lambda: analyze(rotor, op, pitch), cap)
    _assert_identical(one, split)
    bounds = (np.radians(-10.0), np.radians(50.0))
    tr1 = _run(monkeypatch, 1, lambda: trim_pitch(rotor, op, thrust, pitch_bounds=bounds))
    trn = _run(monkeypatch, threads, lambda: trim_pitch(rotor, op, thrust, pitch_bounds=bounds),
               cap)
    _assert_identical(tr1, trn)
    assert np.any(tr1.reachable) and not np.all(tr1.reachable)  # both trim paths are used
    # warm-started trims (the schedule polish's): guesses cut into the same blocks
    warm = {"pitch_bounds": bounds, "pitch_guess": tr1.pitch + 0.01,
            "phi_guess": tr1.result.phi, "first_step": np.radians(0.05)}
    w1 = _run(monkeypatch, 1, lambda: trim_pitch(rotor, op, thrust, **warm))
    wn = _run(monkeypatch, threads, lambda: trim_pitch(rotor, op, thrust, **warm), cap)
    _assert_identical(w1, wn)


def test_blocks_split_only_large_batches_and_never_inside_a_block():
    runtime.set_bem_threads(4)
    per_block = blocks.MIN_ELEMENTS_PER_BLOCK
    assert blocks.point_blocks(10, per_block // 20) is None  # too small for two blocks
    got = blocks.point_blocks(1001, 200)  # 200 200 elements: one block per thread
    assert len(got) == 4 and got[0].start == 0 and got[-1].stop == 1001
    assert sum(b.stop - b.start for b in got) == 1001
    inner = blocks.run_blocks(lambda b: blocks.point_blocks(1001, 200), got)
    assert inner == [None] * 4
    runtime.set_bem_threads(1)
    assert blocks.point_blocks(10, 200) is None  # one thread, within the largest block
    cap = blocks.MAX_ELEMENTS_PER_BLOCK
    got = blocks.point_blocks(10**4, 31)  # one thread: cut for bounded memory only
    assert len(got) == -(-10**4 * 31 // cap) and all((b.stop - b.start) * 31 <= cap + 31
                                                     for b in got)


@pytest.mark.parametrize("text", ["0", "two", "-3", "1e3", "5000"])
def test_a_bad_thread_count_is_a_user_error(text):
    """A bad ``$PROPSCHED_THREADS`` is a one-line user error naming it (read by the commands
    layer only); a bad setting from a program a ValueError."""
    with pytest.raises(UserError, match="PROPSCHED_THREADS"):
        threads_from_environment({THREADS_ENV: text})
    with pytest.raises(ValueError):
        runtime.set_bem_threads(0)
    assert threads_from_environment({THREADS_ENV: " "}) is None
    assert threads_from_environment({THREADS_ENV: "3"}) == 3


def test_the_library_reads_no_thread_variable(monkeypatch):
    """The thread count is the process setting, whatever the environment says (issue 24: only
    the commands layer reads the environment)."""
    monkeypatch.setenv(THREADS_ENV, "7")
    runtime.set_bem_threads(None)
    assert blocks.thread_count() == len(os.sched_getaffinity(0))  # the usable CPUs, not 7
    runtime.set_bem_threads(2)
    assert blocks.thread_count() == 2


def test_threads_option_sets_the_thread_count_and_refuses_bad_values(monkeypatch, capsys):
    """``--threads 3`` is the BEM thread count during the run (and of its workers, through
    the environment); main() gives the caller's environment back when it returns."""
    from propsched.commands import polars
    from propsched.commands.main import main

    monkeypatch.delenv(THREADS_ENV, raising=False)
    seen = []
    run_list = polars.run_list
    monkeypatch.setattr(polars, "run_list",
                        lambda args: seen.append(blocks.thread_count()) or run_list(args))
    assert main(["--threads", "3", "polars", "list", "--match", "naca0012"]) == 0
    assert seen == [3]
    assert THREADS_ENV not in os.environ and runtime.bem_threads_setting() is None
    with pytest.raises(SystemExit) as exc:
        main(["--threads", "0", "polars", "list"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--threads" in err[0]
