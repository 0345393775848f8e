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
