"""Every execution engine (serial, process pool, Dask LocalCluster with 2 workers on loopback)
returns exactly the serial results, in order."""

import numpy as np
import pytest
from bem_cases import apc_10x5_rotor, sea_level_ops

from propsched.bem import trim_pitch
from propsched.errors import UserError
from propsched.parallel import engine, shared_value


def trimmed_power(velocity: float) -> float:
    """A real job: APC 10x5 trimmed to 3 N at 5400 rpm; shaft power [W]."""
    tr = trim_pitch(apc_10x5_rotor(), sea_level_ops([velocity], 5400.0), 3.0)
    return float(tr.result.power[0, 0])


VELOCITIES = [1.0, 4.0, 7.0, 10.0, 13.0]


def scaled_power(velocity: float) -> float:
    """A job reading a value the engine placed on its worker (``shared``)."""
    return shared_value("scale") * trimmed_power(velocity)


def test_process_pool_equals_serial():
    with engine(None, 1) as serial:
        ref = serial.map(trimmed_power, VELOCITIES)
    with engine(None, 2) as pool:
        got = pool.map(trimmed_power, VELOCITIES)
    assert got == ref  # bit-identical
    for workers in (1, 2):
        with engine(None, workers, shared={"scale": 2.0}) as eng:
            assert eng.map(scaled_power, VELOCITIES) == [2.0 * p for p in ref]
    with pytest.raises(RuntimeError, match="no shared value"):
        shared_value("scale")  # the serial engine restores the values it set


def test_dask_local_cluster_equals_serial():
    with engine(None, 1) as serial:
        ref = serial.map(trimmed_power, VELOCITIES)
    with engine("local", 2, shared={"scale": 2.0}) as cluster:
        got = cluster.map(trimmed_power, VELOCITIES)
        scaled = cluster.map(scaled_power, VELOCITIES)
    assert np.array_equal(got, ref)
    assert np.array_equal(scaled, 2.0 * np.array(ref))


def test_bad_engine_settings_are_user_errors(monkeypatch):
    monkeypatch.setattr("propsched.parallel.CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(UserError, match="workers"):
        with engine(None, 0):
            pass
    with pytest.raises(UserError, match="cannot connect"):
        with engine("tcp://127.0.0.1:1", 1):
            pass


def _bem_threads(_):
    from propsched.bem.blocks import thread_count

    return thread_count()


def _blas_threads(_):
    from threadpoolctl import threadpool_info

    return max((p["num_threads"] for p in threadpool_info()), default=1)


def test_local_workers_run_one_bem_thread_each():
    """The worker processes already occupy the cores: one BEM block thread and one BLAS
    thread each, unless the client set a BEM thread count (--threads, $PROPSCHED_THREADS)."""
    from propsched import runtime

    before = runtime.set_bem_threads(None)
    try:
        with engine(None, 2) as eng:
            assert eng.map(_bem_threads, [0, 1]) == [1, 1]
            assert eng.map(_blas_threads, [0, 1]) == [1, 1]
        runtime.set_bem_threads(3)
        with engine(None, 2) as eng:
            assert eng.map(_bem_threads, [0, 1]) == [3, 3]
    finally:
        runtime.set_bem_threads(before)
