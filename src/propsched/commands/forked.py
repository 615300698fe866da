"""A function run in a forked child process beside the command's own work (2 cores: the
``schedule`` command computes the Campbell bands while it draws the mission figures, and draws
the schedule figures while it computes the power map).

While a child runs, the child and the parent use one BLAS thread (and one BEM block thread,
:mod:`propsched.bem.blocks`) each: OpenBLAS threads of
two processes on two cores spin against each other (measured: the power map 3.6 s instead of
1.0 s beside the figures).

The child is a ``fork`` of the command: it starts with the parent's modules and objects (no
pickling of the inputs, no second import) and sends back only its return value (pickled
through a pipe). An exception in the child is raised again in the parent by :meth:`result`
(its type kept when it pickles: a :class:`~propsched.errors.UserError` stays one). Where
``fork`` is not safe or not available (not Linux), or with ``PROPSCHED_NO_FORK=1``, the
function runs in-process when :meth:`result` is called: the same results, one core.
"""

from __future__ import annotations

import os
import signal
import sys
import traceback
from multiprocessing.connection import Pipe

from threadpoolctl import threadpool_limits

from propsched import runtime

#: Set to 1 to run every background function in-process (debugging, profiling).
NO_FORK_ENV = "PROPSCHED_NO_FORK"


def can_fork() -> bool:
    """Whether background functions run in a forked child (Linux, not disabled)."""
    return sys.platform.startswith("linux") and os.environ.get(NO_FORK_ENV, "") != "1"


class ChildFailed(RuntimeError):
    """The child process ended without a result (killed, or its exception did not pickle)."""


class Forked:
    """``fn(*args)`` started in a forked child now; :meth:`result` waits for its value.

    Use as a context manager: leaving the block before :meth:`result` (an error in the
    parent) kills the child, so nothing runs on after the command has stopped.
    """

    def __init__(self, fn, *args):
        self._fn, self._args = fn, args
        self._pid = None
        self._done, self._value = False, None
        if not can_fork():
            return
        sys.stdout.flush()  # the child must not print the parent's buffered output again
        sys.stderr.flush()
        self._blas = threadpool_limits(1, user_api="blas")  # inherited by the child
        self._bem_threads = runtime.set_bem_threads(1)  # likewise the BEM block threads
        recv, send = Pipe(duplex=False)
        pid = os.fork()
        if pid == 0:  # the child: run, send the outcome, leave without the parent's exit code
            recv.close()
            _child(send, fn, args)
        send.close()
        self._pid, self._recv = pid, recv

    def _reaped(self) -> None:
        """The child is gone: the parent's BLAS and BEM threads back."""
        self._pid = None
        self._blas.restore_original_limits()
        runtime.set_bem_threads(self._bem_threads)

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
            kind, payload = self._recv.recv()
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


def _child(send, fn, args) -> None:
    """Body of the forked child (never returns)."""
    code = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
        runtime.die_with_parent()
        try:
            out = ("ok", fn(*args))
        except BaseException as exc:  # noqa: BLE001 - every outcome goes to the parent
            out = ("error", exc)
        try:
            send.send(out)
        except Exception:  # noqa: BLE001 - the outcome does not pickle: send the traceback
            send.send(("traceback", "".join(traceback.format_exception(out[1]))
                       if out[0] == "error" else traceback.format_exc()))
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


class SharedQueue:
    """Indices 0..n-1 handed out once each, to whichever process asks first (the parent and
    the children it forks after creating this): :meth:`drain` runs ``jobs`` (functions of
    ``*args``) until none is left, so two processes share a list of jobs however long each
    takes, the load of the machine included."""

    def __init__(self, n: int):
        import multiprocessing

        self.n = n
        self._next = multiprocessing.Value("i", 0)  # in shared memory, with its own lock

    def take(self) -> int | None:
        """The next index, or None when all are taken."""
        with self._next.get_lock():
            i = self._next.value
            if i >= self.n:
                return None
            self._next.value = i + 1
            return i

    def drain(self, jobs, *args) -> list:
        """Run the jobs not yet taken (by index); their return values."""
        out = []
        while (i := self.take()) is not None:
            out.append(jobs[i](*args))
        return out
