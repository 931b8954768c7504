"""Give the C heap's free pages back to the system between the blocks of a long pass.

A streamed replay allocates and frees, per block, millions of objects too big for Python's own
allocator (the overlay's message texts, 0.5-2 kB each) and thousands of numpy arrays below
glibc's mmap threshold, among a few that live on (display rows, the sketches' buffers). glibc
returns free memory to the system only from the top of its heap, so those survivors pin pages
that are free but still resident: the process's RSS grew with the recording's length (241 MiB
for one minute at 500 Hz, 513 MiB for an hour) while what it held stayed flat. `malloc_trim(0)`
releases every whole free page inside the heap too (glibc ≥ 2.8, by madvise); it costs a few
milliseconds on a heap of a few hundred MiB, once per block of ~16k samples.

Elsewhere than glibc (musl, macOS) there is no malloc_trim and `release_free_heap` does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util


def _libc_trim():
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        trim = libc.malloc_trim
    except (OSError, AttributeError, TypeError):
        return None
    trim.argtypes = [ctypes.c_size_t]
    trim.restype = ctypes.c_int
    return trim


_TRIM = _libc_trim()


def release_free_heap() -> bool:
    """Return the heap's free pages to the system; True if the C library can (glibc)."""
    if _TRIM is None:
        return False
    _TRIM(0)
    return True
