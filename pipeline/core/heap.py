"""The C heap's freed memory kept for reuse (glibc's mallopt), for the stages that make many
large numpy temporaries of the same sizes one input after another (validate's rules): by default
glibc returns each freed block of more than 128 KiB (or, adaptively, a few MiB) to the system and
maps fresh pages for the next, and every first touch of a page is a page fault, which in a
virtual machine costs more than the arithmetic on it (400k-triangle face areas: 35 ms, 8 ms with
the memory reused)."""

from __future__ import annotations

import ctypes
import sys

M_TRIM_THRESHOLD = -1  # glibc's malloc.h
M_MMAP_THRESHOLD = -3
_done: list[bool] = []


def keep_freed_memory() -> bool:
    """Blocks up to 32 MiB (glibc's largest mmap threshold) come from the heap, and the heap is
    trimmed only when 1 GiB lies free at its top; True when set (Linux with glibc), else nothing
    changes. The process keeps its peak heap until it exits."""
    if _done:
        return _done[0]
    ok = False
    if sys.platform.startswith("linux"):
        try:
            mallopt = ctypes.CDLL(None).mallopt
        except (OSError, AttributeError):  # not glibc
            mallopt = None
        if mallopt is not None:
            mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
            ok = bool(mallopt(M_MMAP_THRESHOLD, 32 << 20)) and bool(
                mallopt(M_TRIM_THRESHOLD, 1 << 30)
            )
    _done.append(ok)
    return ok
