"""Best-effort calls into the C library of this process: glibc's malloc tuning
(``mallopt``, ``malloc_trim``) and Linux's ``prctl``. Where the library or the function does
not exist (another C library or system) a call does nothing."""

from __future__ import annotations

import ctypes
from functools import lru_cache


@lru_cache(maxsize=1)
def _library():
    return ctypes.CDLL(None, use_errno=True)  # the symbols already loaded: the C library's


def call(name: str, *args: int) -> bool:
    """``name(*args)`` of the C library, if it has that function; whether it was called."""
    try:
        getattr(_library(), name)(*args)
    except (OSError, AttributeError, TypeError):  # TypeError: no CDLL(None) on Windows
        return False
    return True
