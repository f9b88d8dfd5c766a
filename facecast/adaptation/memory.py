"""Giving the memory of a large request back to the system.

A UED body of several megabytes becomes, while lxml parses and validates it, a tree ten to
twenty times its size in native memory. Python frees it, but glibc's allocator keeps the freed
pages in its arenas (one per thread that allocated), so a server that once answered a few large
bodies stays hundreds of megabytes large (12 MB bodies on two threads: 69 MB -> 470 MB, held).
``malloc_trim(0)`` returns the free pages of every arena to the system (glibc >= 2.8); after it
the same process is back at 70 MB. An error raised while parsing keeps the tree alive through a
reference cycle (its traceback's frames) until the cycle collector runs, so the garbage is
collected first. Other C libraries have no such call and are left alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import gc

#: bodies at least this large are followed by a trim (smaller ones leave little behind)
TRIM_AFTER_BYTES = 1 << 20
#: seconds between such an answer and the trim: the thread that parsed the body may still
#: hold its tree (or an error's traceback may) when the answer is sent
TRIM_DELAY = 0.5


@functools.cache
def _malloc_trim():
    name = ctypes.util.find_library("c")
    if not name:
        return None
    try:
        trim = ctypes.CDLL(name).malloc_trim
    except (OSError, AttributeError):  # not glibc
        return None
    trim.argtypes = [ctypes.c_size_t]
    trim.restype = ctypes.c_int
    return trim


def can_release() -> bool:
    """Can this process give freed heap memory back to the system (glibc's malloc_trim)?"""
    return _malloc_trim() is not None


def release_memory() -> bool:
    """Collect garbage and return the allocator's free pages to the system; True if any
    pages were returned."""
    # an error raised while parsing keeps the tree alive through its traceback's frames, a
    # reference cycle that only the cycle collector frees
    gc.collect()
    trim = _malloc_trim()
    return bool(trim(0)) if trim is not None else False
