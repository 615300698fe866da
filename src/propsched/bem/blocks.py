"""Large batches of operating points split into contiguous blocks evaluated on threads.

The numpy BEM spends its time in whole-array loops over (design x point x section) blade
elements, and numpy releases the GIL inside them, so a batch of many operating points — a
mission of 10 000 steps, a power map — runs on several cores when its points are split into
one block per thread. The BEM of an operating point does not depend on the other points of
its batch (every iteration is element-wise with per-element stopping; tested:
``tests/test_bem_blocks.py``), so the joined result equals the single-batch result exactly.

* Threads: the process setting :func:`propsched.runtime.set_bem_threads` (an integer >= 1;
  ``1`` switches the splitting off; the commands layer sets it from ``--threads`` or
  ``$PROPSCHED_THREADS``), default the number of CPUs this process may run on.
* A batch is split over threads only if every block keeps at least
  :data:`MIN_ELEMENTS_PER_BLOCK` blade elements (smaller batches are dominated by per-call
  overhead), and never inside a block (a trim calling :func:`~propsched.bem.inflow.analyze`
  from a block runs it on that thread).
* A batch larger than :data:`MAX_ELEMENTS_PER_BLOCK` elements is cut into blocks of at most
  that size even on one thread, so that the BEM's temporaries (~1 KB per element) stay bounded
  for any batch (a 10 000-step mission trimmed at once would otherwise hold ~0.4 GB of them).
* The threads are the process's pool (:func:`propsched.runtime.thread_pool`; their malloc
  arena is a process setting of :mod:`propsched.runtime`).
"""

from __future__ import annotations

import itertools
import threading
from dataclasses import fields, is_dataclass

import numpy as np

from propsched import runtime

#: Smallest block worth a thread [blade elements = designs x points x sections].
MIN_ELEMENTS_PER_BLOCK = 30_000
#: Largest block [blade elements] (bounded memory; ~2 100 points of a 31-section blade).
MAX_ELEMENTS_PER_BLOCK = 65_536

_state = threading.local()


def thread_count() -> int:
    """Threads for large BEM batches (:func:`propsched.runtime.bem_threads`: the process's
    setting, default the usable CPU count)."""
    return runtime.bem_threads()


def point_blocks(n_points: int, elements_per_point: int) -> list[slice] | None:
    """Contiguous slices of the point axis — one per thread, more where a block would exceed
    :data:`MAX_ELEMENTS_PER_BLOCK` — or ``None`` (do not split: a batch small enough for one
    block on one thread, or already inside a block)."""
    if getattr(_state, "inside", False):
        return None
    total = n_points * max(elements_per_point, 1)
    n = max(min(thread_count(), total // MIN_ELEMENTS_PER_BLOCK),
            -(-total // MAX_ELEMENTS_PER_BLOCK))
    n = min(n, n_points)
    if n < 2:
        return None
    edges = np.linspace(0, n_points, n + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(edges)]


def run_blocks(fn, blocks: list[slice]):
    """``fn(block)`` for every block, on the thread pool (in this thread with one thread); the
    results in block order (an exception in a block is raised here)."""

    def task(block):
        _state.inside = True
        try:
            return fn(block)
        finally:
            _state.inside = False

    threads = min(thread_count(), len(blocks))
    if threads == 1:  # blocks for bounded memory only: one after the other, here
        return [task(b) for b in blocks]
    return list(runtime.thread_pool(threads).map(task, blocks))


def join(parts, axis: int = 1):
    """The per-block results joined along the point ``axis``: arrays concatenated, dataclasses
    (e.g. :class:`~propsched.bem.types.BEMResult`) field by field."""
    first = parts[0]
    if isinstance(first, np.ndarray):
        return np.concatenate(parts, axis=axis)
    if is_dataclass(first):
        return type(first)(**{f.name: join([getattr(p, f.name) for p in parts], axis)
                              for f in fields(first)})
    raise TypeError(f"cannot join block results of type {type(first).__name__}")


def block_of(x, shape, block: slice):
    """``x`` broadcast to ``shape`` (leading axes (D, P)) and cut to the points ``block``."""
    return np.broadcast_to(np.asarray(x, dtype=float), shape)[:, block]
