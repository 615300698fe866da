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
* :func:`die_with_parent`: a forked helper killed with its parent.

The C-library calls are best effort (:func:`c_call`): where the library or the function does
not exist (another C library or system) a call does nothing. Results never depend on any of
this; memory peaks and start-up times do.
"""

from __future__ import annotations

import ctypes
import os
import signal
import threading
from concurrent.futures import ThreadPoolExecutor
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
