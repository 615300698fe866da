"""The process-wide settings of a propsched run, in one place: the BEM blocks' thread pool,
glibc's malloc tuning, numba's on-disk cache for pymoo's compiled functions, and the set-up of
forked helper processes.

Importing propsched, or calling any library function, changes nothing in the process. The
commands layer calls :func:`configure` when a command starts (``propsched.commands.main``); a
Python program calls ``propsched.api.configure()`` for the same. Library modules only *ask*
this module, and get what :func:`configure` enabled, nothing otherwise:

* :func:`thread_pool`: the threads that run large BEM batches in blocks
  (:mod:`propsched.bem.blocks`); configured, its threads share one malloc arena; their
  number is :func:`bem_threads` (set by :func:`set_bem_threads`, default the usable CPUs);
* :func:`release_free_memory`: before a large allocation (each Ipopt solve), the heap's free
  pages handed back to the system;
* :func:`prepare_numba`: pymoo's numba-compiled functions kept in numba's on-disk cache;
* :func:`die_with_parent`: a forked helper killed with its parent;
* :class:`Forked`: a function run in a forked child process, its value pickled back;
  :func:`parallel_modes`: whether the schedule solves its two modes at once that way.

The C-library calls are best effort (:func:`c_call`): where the library or the function does
not exist (another C library or system) a call does nothing. Results never depend on any of
this; memory peaks and start-up times do.
"""

from __future__ import annotations

import ctypes
import io
import os
import signal
import sys
import threading
import traceback
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, replace
from functools import lru_cache

#: glibc's ``mallopt`` parameter number of ``M_ARENA_MAX`` (malloc.h).
M_ARENA_MAX = -8
#: Linux's ``prctl`` option ``PR_SET_PDEATHSIG`` (linux/prctl.h).
PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class Settings:
    """What :func:`configure` turns on (each measured where it was introduced)."""

    #: threads of the BEM pool share one malloc arena (glibc ``mallopt(M_ARENA_MAX, 1)``):
    #: with an arena per thread each kept the freed blocks of its BEM temporaries (+70 MiB
    #: peak at 2 000 steps on two threads, none with one arena, no slower)
    share_malloc_arena: bool = True
    #: ``malloc_trim(0)`` before each Ipopt solve: the numpy trims before a solve leave freed
    #: blocks resident, and Ipopt's work memory would come on top of them (10 000 steps both +
    #: paper bands peak 1 035 -> 992 MiB)
    trim_before_solve: bool = True
    #: numba's on-disk cache for pymoo's AGE-MOEA functions, which pymoo compiles on first call
    #: in every process (~2.5 s) where loading the cache takes milliseconds
    numba_cache: bool = True
    #: the 3-speed mode of a ``mode="both"`` schedule solved in a forked child process while
    #: this one solves the multi mode (:func:`propsched.schedule.run.solve_mission`; Linux):
    #: the same results on two cores. Off unless asked for (the commands layer turns it on,
    #: not with ``PROPSCHED_NO_FORK=1``, nor in batch workers): forking a process that runs
    #: other threads of its own (a Dask worker, a GUI) is not safe
    parallel_modes: bool = False


_settings: Settings | None = None  # None: not configured, the library changes nothing
_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_bem_threads: int | None = None  # set_bem_threads; None: the usable CPUs
_lock = threading.Lock()


def configure(settings: Settings | None = None, **changes) -> Settings:
    """Apply ``settings`` (default: every item on; keyword arguments change single fields,
    e.g. ``configure(numba_cache=False)``) to this process and to the helpers it forks
    afterwards; the settings now in force. Calling it again replaces the settings (what was
    applied to the C library stays applied)."""
    global _settings
    chosen = replace(settings or Settings(), **changes)
    with _lock:
        _settings = chosen
        if chosen.share_malloc_arena:
            c_call("mallopt", M_ARENA_MAX, 1)
    return chosen


@contextmanager
def configured(**changes) -> Iterator[Settings]:
    """The settings in force changed by ``changes`` (:func:`configure`; configured first if
    they were not) for a ``with`` block, the previous settings back after it."""
    global _settings
    previous = _settings
    try:
        yield configure(previous, **changes)
    finally:
        with _lock:
            _settings = previous


def settings() -> Settings | None:
    """The settings in force, or None when :func:`configure` was not called."""
    return _settings


@lru_cache(maxsize=1)
def _c_library():
    return ctypes.CDLL(None, use_errno=True)  # the symbols already loaded: the C library's


def c_call(name: str, *args: int) -> bool:
    """``name(*args)`` of the C library, if it has that function; whether it was called."""
    try:
        getattr(_c_library(), name)(*args)
    except (OSError, AttributeError, TypeError):  # TypeError: no CDLL(None) on Windows
        return False
    return True


def thread_pool(n: int) -> ThreadPoolExecutor:
    """The process's pool of at least ``n`` threads for BEM blocks (made on first use, grown
    when more threads are asked for)."""
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size < n:
            if _pool is not None:
                _pool.shutdown(wait=True)
            _pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="propsched-bem")
            _pool_size = n
        return _pool


def set_bem_threads(n: int | None) -> int | None:
    """Make ``n`` the thread count of large BEM batches in this process
    (:mod:`propsched.bem.blocks`; None: the usable CPU count, 1: no threading); the previous
    setting. The commands layer sets it from ``--threads`` or ``$PROPSCHED_THREADS``
    (:func:`propsched.config.threads_from_environment`); worker processes get one thread
    each unless the client set a count (:mod:`propsched.parallel`)."""
    global _bem_threads
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
        raise ValueError(f"BEM threads must be a whole number >= 1 or None, got {n!r}")
    with _lock:
        previous, _bem_threads = _bem_threads, n
    return previous


def bem_threads_setting() -> int | None:
    """The thread count set by :func:`set_bem_threads` (None: not set)."""
    return _bem_threads


def bem_threads() -> int:
    """Threads for large BEM batches: the :func:`set_bem_threads` count, else the number of
    CPUs this process may run on."""
    if _bem_threads is not None:
        return _bem_threads
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def release_free_memory() -> None:
    """Hand the heap's free pages back to the system (glibc ``malloc_trim``), if configured
    (:attr:`Settings.trim_before_solve`)."""
    if _settings is not None and _settings.trim_before_solve:
        c_call("malloc_trim", 0)


def prepare_numba(*owners) -> None:
    """Keep the machine code of the numba-compiled functions of ``owners`` (modules or
    classes) in numba's on-disk cache (``__pycache__`` beside their source, or
    ``$NUMBA_CACHE_DIR``), as ``@jit(cache=True)`` would, if configured
    (:attr:`Settings.numba_cache`). numba keys the cache on the source file and its own
    version. Without a writable cache location the functions stay compiled per process."""
    if _settings is None or not _settings.numba_cache:
        return
    from numba.core.caching import NullCache
    from numba.core.dispatcher import Dispatcher

    for owner in owners:
        for value in vars(owner).values():
            fn = getattr(value, "__func__", value)  # a staticmethod's function
            if isinstance(fn, Dispatcher) and isinstance(fn._cache, NullCache):
                try:
                    fn.enable_caching()
                except RuntimeError:  # numba: no writable cache location
                    return


def die_with_parent() -> None:
    """Ask Linux to kill this (forked) process when its parent dies, e.g. by SIGKILL, so no
    orphan goes on writing into a staging folder (best effort: ``prctl PR_SET_PDEATHSIG``)."""
    c_call("prctl", PR_SET_PDEATHSIG, int(signal.SIGKILL))


def parallel_modes() -> bool:
    """Whether :attr:`Settings.parallel_modes` is configured and a child can be forked here
    (Linux)."""
    return (_settings is not None and _settings.parallel_modes
            and sys.platform.startswith("linux"))


class ChildFailed(RuntimeError):
    """The child process ended without a result (killed, or its exception did not pickle)."""


class Forked:
    """``fn(*args)`` started in a forked child now (``fork`` True; else run in-process when
    :meth:`result` is called: the same results, one core); :meth:`result` waits for its
    value.

    The child is a ``fork`` of this process: it starts with its modules and objects (no
    pickling of the inputs, no second import) and sends back only its return value, pickled
    through a pipe; objects of ``shared`` (made before the fork, e.g. the propeller and its
    polars) that the value refers to are sent as references and come back as this process's
    own objects. An exception in the child is raised again by :meth:`result` (its type kept
    when it pickles). While the child runs, it and this process use one BLAS thread and one
    BEM block thread each: OpenBLAS threads of two processes on two cores spin against each
    other (measured: the power map 3.6 s instead of 1.0 s beside the figures).

    Use as a context manager: leaving the block before :meth:`result` (an error here) kills
    the child, so nothing runs on after the caller has stopped.
    """

    def __init__(self, fn, *args, fork: bool = True, shared=()):
        self._fn, self._args = fn, args
        self._shared = list(shared)
        self._pid = None
        self._done, self._value = False, None
        if not fork:
            return
        from multiprocessing.connection import Pipe

        from threadpoolctl import threadpool_limits

        sys.stdout.flush()  # the child must not print the parent's buffered output again
        sys.stderr.flush()
        self._blas = threadpool_limits(1, user_api="blas")  # inherited by the child
        self._bem_threads = set_bem_threads(1)  # likewise the BEM block threads
        recv, send = Pipe(duplex=False)
        pid = os.fork()
        if pid == 0:  # the child: run, send the outcome, leave without the parent's exit code
            recv.close()
            _child(send, fn, args, self._shared)
        send.close()
        self._pid, self._recv = pid, recv

    def _reaped(self) -> None:
        """The child is gone: the parent's BLAS and BEM threads back."""
        self._pid = None
        self._blas.restore_original_limits()
        set_bem_threads(self._bem_threads)

    def ready(self) -> bool:
        """Whether :meth:`result` would return without waiting (in-process: never before)."""
        return self._done or (self._pid is not None and self._recv.poll())

    def result(self):
        """The function's return value (raises what it raised)."""
        if self._done:
            return self._value
        if self._pid is None:
            self._value, self._done = self._fn(*self._args), True
            return self._value
        try:
            kind, payload = _loads(self._recv.recv_bytes(), self._shared)
        except EOFError:
            kind, payload = "lost", None
        finally:
            self._recv.close()
            _, status = os.waitpid(self._pid, 0)
            self._reaped()
        self._done = True
        if kind == "ok":
            self._value = payload
            return payload
        if kind == "error":
            raise payload
        if kind == "traceback":
            raise ChildFailed(f"background {self._fn.__name__} failed:\n{payload}")
        raise ChildFailed(f"background {self._fn.__name__} ended without a result (exit status "
                          f"{os.waitstatus_to_exitcode(status)})")

    def cancel(self) -> None:
        """Kill the child if it still runs (no-op otherwise)."""
        if self._pid is None:
            return
        try:
            os.kill(self._pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(self._pid, 0)
        self._recv.close()
        self._reaped()
        self._done = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.cancel()
        return False


def _dumps(value, shared) -> bytes:
    """``value`` pickled, the objects of ``shared`` as references (their index)."""
    import pickle  # here: not on the start-up path of every command

    ids = {id(obj): k for k, obj in enumerate(shared)}

    class SharedPickler(pickle.Pickler):
        def persistent_id(self, obj):
            return ids.get(id(obj))

    buf = io.BytesIO()
    SharedPickler(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(value)
    return buf.getvalue()


def _loads(data: bytes, shared):
    """The value of :func:`_dumps`, its references resolved to the objects of ``shared``."""
    import pickle

    class SharedUnpickler(pickle.Unpickler):
        def persistent_load(self, pid):
            return shared[pid]

    return SharedUnpickler(io.BytesIO(data)).load()


def _child(send, fn, args, shared) -> None:
    """Body of the forked child (never returns)."""
    code = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
        die_with_parent()
        try:
            out = ("ok", fn(*args))
        except BaseException as exc:  # noqa: BLE001 - every outcome goes to the parent
            out = ("error", exc)
        try:
            data = _dumps(out, shared)
        except Exception:  # noqa: BLE001 - the outcome does not pickle: send the traceback
            data = _dumps(("traceback", "".join(traceback.format_exception(out[1]))
                           if out[0] == "error" else traceback.format_exc()), ())
        send.send_bytes(data)
        send.close()
    except BaseException:  # noqa: BLE001 - the pipe itself failed: the parent sees EOF
        code = 1
    finally:
        os._exit(code)


class Ready:
    """A value computed already, with the interface of :class:`Forked`."""

    def __init__(self, value):
        self._value = value

    def ready(self) -> bool:
        return True

    def result(self):
        return self._value

    def cancel(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
