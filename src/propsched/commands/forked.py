"""A function run in a forked child process beside the command's own work (2 cores: the
``schedule`` command computes the Campbell bands while it draws the mission figures, and draws
the schedule figures while it computes the power map).

:class:`Forked` is :class:`propsched.runtime.Forked` (the child, its pipe and its threads
are described there) forked where :func:`can_fork` says so: on Linux, unless
``PROPSCHED_NO_FORK=1``; otherwise the function runs in-process when :meth:`result` is
called: the same results, one core.
"""

from __future__ import annotations

import os
import sys

from propsched import runtime
from propsched.runtime import ChildFailed, Ready

__all__ = ["NO_FORK_ENV", "ChildFailed", "Forked", "Ready", "SharedQueue", "can_fork"]

#: Set to 1 to run every background function in-process (debugging, profiling).
NO_FORK_ENV = "PROPSCHED_NO_FORK"


def can_fork() -> bool:
    """Whether background functions run in a forked child (Linux, not disabled)."""
    return sys.platform.startswith("linux") and os.environ.get(NO_FORK_ENV, "") != "1"


class Forked(runtime.Forked):
    """``fn(*args)`` in a forked child where :func:`can_fork`, else in-process (see the
    module docstring); use as a context manager."""

    def __init__(self, fn, *args):
        super().__init__(fn, *args, fork=can_fork())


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
