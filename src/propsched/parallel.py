"""Where independent jobs run: in-process, on local worker processes, or on a Dask cluster.

``--scheduler`` (design, schedule) picks the engine:

* absent / ``none`` — in this process, one job after the other (the default);
* ``local`` — a ``distributed.LocalCluster`` started for the run on this machine
  (``--workers`` processes, one thread each, loopback only);
* ``tcp://HOST:PORT`` (or any address ``distributed.Client`` accepts) — an existing Dask
  scheduler; every worker needs propsched installed (``pip install propsched[dask]``) and
  the same polar database.

Without ``--scheduler``, ``--workers N > 1`` uses a local process pool. Jobs are pure
functions of their arguments, so every engine returns the same results in the same order.

``engine(..., shared={key: value})`` places large read-only values (e.g. a design problem
with its polar database) on every worker once, when the engine starts, instead of with every
job; a job reads them with :func:`shared_value`.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from concurrent.futures import CancelledError, ProcessPoolExecutor
from contextlib import contextmanager

from propsched import runtime
from propsched.errors import UserError

CONNECT_TIMEOUT_S = 10.0  # waiting for a remote Dask scheduler
WORKER_TIMEOUT_S = 60.0  # waiting for the first worker to join a remote Dask scheduler


class EngineLost(Exception):
    """The engine itself failed (the Dask scheduler or its workers went away) with some jobs
    finished: ``done`` maps the index of each finished item to its result."""

    def __init__(self, done: dict, cause: str):
        super().__init__(cause)
        self.done, self.cause = done, cause

#: The values of ``engine(shared=...)`` in this process (client or worker).
_SHARED: dict = {}


def _set_shared(values: dict) -> None:
    _SHARED.update(values)


def _start_worker(values: dict, settings: runtime.Settings | None = None,
                  bem_threads: int | None = None) -> None:
    """Initialiser of a local worker process: the shared values, the client's process
    settings (:mod:`propsched.runtime`; a forked worker has them already, a Dask worker is a
    fresh process), the BEM block threads (:mod:`propsched.bem.blocks`): the client's
    explicit count, else one since the workers already occupy the cores, and one BLAS
    thread for the same reason (:func:`limit_blas_threads`) unless the client set a count."""
    runtime.set_bem_threads(bem_threads or 1)
    if bem_threads is None:
        limit_blas_threads()
    if settings is not None:
        runtime.configure(settings)
    _set_shared(values)


def limit_blas_threads() -> None:
    """One thread for the BLAS/OpenMP libraries of this (worker) process for the rest of its
    life: with two workers on two cores, BLAS threads of their own (the structural checks'
    eigensolves, pymoo's linear algebra) only compete with the other worker."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def shared_value(key: str):
    """A value that :func:`engine` placed on this worker (``shared={key: value}``)."""
    try:
        return _SHARED[key]
    except KeyError:
        raise RuntimeError(f"no shared value {key!r} on this worker (a worker that joined "
                           "after the engine started?)") from None


class _Serial:
    def map(self, fn: Callable, items: Iterable) -> list:
        return [fn(item) for item in items]


class _Pool:
    def __init__(self, pool: ProcessPoolExecutor):
        self._pool = pool

    def map(self, fn: Callable, items: Iterable) -> list:
        return list(self._pool.map(fn, items))


class _Dask:
    def __init__(self, client):
        self._client = client

    def map(self, fn: Callable, items: Iterable) -> list:
        """Results in order. A job's own exception is raised as itself; losing the scheduler
        (or every worker) raises :class:`EngineLost` with the jobs finished so far."""
        from distributed import as_completed

        items = list(items)
        futures = self._client.map(fn, items, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        done: dict[int, object] = {}
        failed = None
        try:
            for fut in as_completed(futures):
                if fut.status == "error":
                    failed = fut
                    break
                if fut.status != "finished":
                    raise EngineLost(done, f"a job was {fut.status}")
                done[index[fut.key]] = fut.result()
        except (CancelledError, OSError, TimeoutError) as exc:
            raise EngineLost(done, f"{type(exc).__name__}: {exc}") from None
        if failed is not None:
            failed.result()  # raises the job's own exception
        return [done[i] for i in range(len(items))]


@contextmanager
def _quiet(logger_name: str):
    """Silence the ERROR records (tracebacks of reconnection attempts) of a library's logger
    during the block: the caller reports the failure itself, in one line."""
    names = [logger_name] + [n for n in logging.root.manager.loggerDict
                             if n.startswith(logger_name + ".")]
    loggers = [logging.getLogger(n) for n in names]  # each may set its own level
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


@contextmanager
def engine(scheduler: str | None = None, workers: int = 1, shared: dict | None = None):
    """Context manager yielding an object with ``map(fn, items) -> list`` (order kept);
    ``shared`` values are set on every worker first (:func:`shared_value`)."""
    if workers < 1:
        raise UserError(f"workers must be >= 1, got {workers}", parameters=("workers",))
    shared = dict(shared or {})
    if scheduler in (None, "", "none"):
        if workers == 1:
            before = dict(_SHARED)
            _set_shared(shared)
            try:
                yield _Serial()
            finally:
                _SHARED.clear()
                _SHARED.update(before)
        else:
            pool = ProcessPoolExecutor(max_workers=workers, initializer=_start_worker,
                                       initargs=(shared, runtime.settings(),
                                                 runtime.bem_threads_setting()))
            try:
                yield _Pool(pool)
            except BaseException:
                # Ctrl-C or an error: drop the queued jobs instead of running them first
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown(wait=True)
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise UserError("scheduler needs Dask: pip install 'propsched[dask]'",
                        parameters=("scheduler",)) from None
    if scheduler == "local":
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          host="127.0.0.1", dashboard_address=":0") as cluster, \
                Client(cluster) as client:
            client.run(_start_worker, shared, runtime.settings(), runtime.bem_threads_setting())
            yield _Dask(client)
        return
    try:
        client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise UserError(f"scheduler {scheduler}: cannot connect to a Dask scheduler "
                        f"({exc}); start one with `dask scheduler` or use scheduler local",
                        parameters=("scheduler",)) from None
    with _quiet("distributed"), client:  # a lost scheduler is reported by EngineLost
        try:
            client.wait_for_workers(1, timeout=WORKER_TIMEOUT_S)
        except (TimeoutError, OSError):
            raise UserError(f"scheduler {scheduler}: no Dask worker joined within "
                            f"{WORKER_TIMEOUT_S:g} s; start one with `dask worker "
                            f"{scheduler}`", parameters=("scheduler",)) from None
        if shared:
            client.run(_set_shared, shared)
        if runtime.settings() is not None:  # the client's process settings on its workers
            client.run(runtime.configure, runtime.settings())
        yield _Dask(client)
