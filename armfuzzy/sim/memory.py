"""Large arrays backed by transparent huge pages where the OS offers them.

A recording is written once, front to back, into fresh memory; every first touch of a 4 KiB page
is a page fault. On a virtual machine a fault costs microseconds (measured here: ~10 µs, 0.3 s
for the 96 MB that one simulated second of 1,000 arms records, 8 % of the run); a 2 MiB huge
page takes 512 of them in one. Linux's ``madvise(MADV_HUGEPAGE)`` asks for them on an anonymous
mapping (honoured when ``/sys/kernel/mm/transparent_hugepage/enabled`` is ``always`` or
``madvise``); elsewhere, or for small arrays, this is ``np.empty``.
"""

from __future__ import annotations

import math
import mmap

import numpy as np

#: Arrays at least this large [bytes] are mapped on their own (smaller ones: np.empty).
HUGE_PAGE_MIN_BYTES = 4 * 2**20
_ADVICE = getattr(mmap, "MADV_HUGEPAGE", None)


def empty(shape: tuple[int, ...]) -> np.ndarray:
    """An uninitialised C-contiguous float64 array of ``shape`` (like ``np.empty``), on huge
    pages when it is large and the platform supports them."""
    nbytes = 8 * math.prod(shape)
    if _ADVICE is None or nbytes < HUGE_PAGE_MIN_BYTES:
        return np.empty(shape)
    try:
        buffer = mmap.mmap(-1, nbytes)
        buffer.madvise(_ADVICE)
    except (OSError, ValueError):  # no such advice on this kernel, or no memory to map
        return np.empty(shape)
    # The array keeps the mapping alive (it is the array's base) and unmaps it when freed.
    return np.frombuffer(buffer, dtype=np.float64).reshape(shape)
