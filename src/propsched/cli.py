"""Console entry point ``propsched`` (and ``python -m propsched``): the command layer is
:mod:`propsched.commands`; :func:`run` is what the entry points call."""

from __future__ import annotations

import atexit
import os
import sys

from propsched.commands.main import main

__all__ = ["main", "run"]


def run() -> None:
    """:func:`main` as a process: exit with its code, the ``atexit`` handlers run and stdout
    and stderr flushed, but without the interpreter's teardown of every module and object
    (0.3-0.5 s after a ``schedule`` run with matplotlib, pandas, SciPy and CasADi loaded,
    measured). Nothing propsched writes depends on that teardown: every file is written and
    closed inside its context manager before :func:`main` returns."""
    status = [1]  # until main() returns: an exception escaping it is a failure

    def leave():  # registered first, so the last atexit handler to run
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(status[0])

    atexit.register(leave)
    try:
        status[0] = main()
    except SystemExit as exc:  # argparse: --help (0), a usage error (2)
        status[0] = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        raise
    sys.exit(status[0])


if __name__ == "__main__":
    run()
