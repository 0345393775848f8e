"""A call run on a daemon thread while the caller goes on (numpy, scipy.sparse and the native
kernels release the GIL, so the two share both cores); a daemon, so an interrupted process never
waits for it at exit."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Background(Generic[T]):
    """``fn(*args)`` started on its own thread; ``result()`` (from any thread, any number of times)
    waits for it and returns its value or raises what it raised."""

    def __init__(self, fn: Callable[..., T], *args, name: str = "suture-background") -> None:
        self._value: T | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(fn, args), name=name, daemon=True)
        self._thread.start()

    def _run(self, fn: Callable[..., T], args: tuple) -> None:
        try:
            self._value = fn(*args)
        except BaseException as e:  # noqa: BLE001 - handed to the caller by result()
            self._error = e

    def result(self) -> T:
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value
