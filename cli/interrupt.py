"""Ctrl-C noted for the whole command, so it ends with exit 130 even when the KeyboardInterrupt
itself was lost (raised inside a finalizer, or a worker's child killed first made a stage fail)."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def noted() -> Iterator[threading.Event]:
    """An event set on SIGINT while the block runs; the KeyboardInterrupt is still raised."""
    seen = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield seen
        return

    def on_sigint(signum, frame) -> None:
        seen.set()
        signal.default_int_handler(signum, frame)

    before = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGINT, before)
