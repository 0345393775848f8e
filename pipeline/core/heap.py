"""The C heap (glibc): freed memory kept for reuse (``mallopt``), for the stages that make many
large numpy temporaries of the same sizes one input after another (validate's rules): by default
glibc returns each freed block of more than 128 KiB (or, adaptively, a few MiB) to the system and
maps fresh pages for the next, and every first touch of a page is a page fault, which in a
virtual machine costs more than the arithmetic on it (400k-triangle face areas: 35 ms, 8 ms with
the memory reused), or handed back after a phase that fragmented it (``malloc_trim``)."""

from __future__ import annotations

import ctypes
import functools
import sys

M_TRIM_THRESHOLD = -1  # glibc's malloc.h
M_MMAP_THRESHOLD = -3
M_ARENA_MAX = -8


@functools.cache
def _glibc():
    """The C library when it is glibc (has mallopt and malloc_trim), else None; looked up once."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        lib = ctypes.CDLL(None)
    except OSError:
        return None
    return lib if hasattr(lib, "mallopt") and hasattr(lib, "malloc_trim") else None


@functools.cache
def keep_freed_memory() -> bool:
    """Blocks up to 32 MiB (glibc's largest mmap threshold) come from the heap, and the heap is
    trimmed only when 1 GiB lies free at its top; True when set (Linux with glibc), else nothing
    changes. The process keeps its peak heap until it exits (set once per process)."""
    lib = _glibc()
    if lib is None:
        return False
    mallopt = lib.mallopt
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, 32 << 20)) and bool(mallopt(M_TRIM_THRESHOLD, 1 << 30))


@functools.cache
def share_main_arena() -> bool:
    """Threads started from now on allocate from the main heap (glibc's arena limit set to one),
    so ``keep_freed_memory``'s kept blocks serve them too. By default each thread gets an arena of
    its own, mapped in heaps of at most 64 MiB that are unmapped again as their blocks are freed: a
    thread making a large asset's 20 MB GLB again and again faults in every page of it each time
    (validate's exporter thread: 53,000 page faults and 0.15 s of CPU on 5 large assets, 900 with
    the main heap). For processes whose threads seldom allocate at the same time (the arena's lock
    is shared); True when set (Linux with glibc)."""
    lib = _glibc()
    if lib is None:
        return False
    mallopt = lib.mallopt
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_ARENA_MAX, 1))


def trim_heap() -> None:
    """Hands the C heap's free pages back to the operating system (nothing where the C library is
    not glibc). After a phase that made and dropped millions of small objects and arrays, freed
    memory stays in the process as fragments: at 4096² with 4,740 charts, 0.35 GB of a continuity
    map build's RSS after its sewing table was such free memory, and the sidecar writing's buffers
    came on top of it."""
    lib = _glibc()
    if lib is not None:
        lib.malloc_trim(0)
