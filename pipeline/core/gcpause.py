"""Pausing Python's cyclic garbage collector over allocation-heavy work."""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def gc_paused() -> Iterator[None]:
    """Runs the block with the cyclic collector off (reference counting still frees everything that
    is not in a cycle), restoring its state after. For builders that create many short-lived tuples
    and lists, where the collector's passes over the growing heap cost more than the work."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def trim_heap() -> None:
    """Hands the C heap's free pages back to the operating system (glibc's ``malloc_trim``; nothing
    elsewhere). After a phase that made and dropped millions of small objects and arrays, freed
    memory stays in the process as fragments: at 4096² with 4,740 charts, 0.35 GB of a continuity
    map build's RSS after its sewing table was such free memory, and the sidecar writing's buffers
    came on top of it."""
    global _libc
    if _libc is None:
        import ctypes
        import ctypes.util

        try:
            lib = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            _libc = lib if hasattr(lib, "malloc_trim") else False
        except OSError:
            _libc = False
    if _libc:
        _libc.malloc_trim(0)


_libc = None
