"""What a rule computed from a mesh's arrays, kept for the process by their content: an asset folder
and the GLB it was ingested from, validated in one run (``suture validate build/ models/``), hold
the same points and faces, and the geometry rules' numbers and the seam pairs are functions of
those arrays alone. A 400k-triangle mesh's arrays hash in 2-3 ms (BLAKE3); its non-manifold and
degenerate-face counts take 40-55 ms."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TypeVar

import blake3
import numpy as np

T = TypeVar("T")
BUDGET = 64 << 20  # bytes of arrays kept (a few numbers count 64), the oldest dropped first

_kept: dict[tuple[str, bytes], tuple[object, int]] = {}
_held = 0


def digest(*arrays: np.ndarray) -> bytes:
    """BLAKE3 of the arrays' dtypes, shapes and bytes, in order."""
    h = blake3.blake3()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape};".encode())
        h.update(a.reshape(-1).view(np.uint8))
    return h.digest()


def remembered(what: str, key: bytes, compute: Callable[[], T]) -> T:
    """``compute()``, or what it gave before for ``what`` of the content ``key`` in this process."""
    global _held
    k = (what, key)
    if k in _kept:
        return _kept[k][0]  # type: ignore[return-value]
    value = compute()
    size = _size(value)
    while _kept and _held + size > BUDGET:
        _held -= _kept.pop(next(iter(_kept)))[1]
    if size <= BUDGET:
        _kept[k] = (value, size)
        _held += size
    return value


def _size(value: object) -> int:
    """Bytes of the arrays in a value (a tuple, list or dataclass of them), 64 for anything else."""
    if isinstance(value, np.ndarray):
        return value.nbytes
    if isinstance(value, tuple | list):
        return sum(map(_size, value)) + 64
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return sum(_size(getattr(value, f.name)) for f in dataclasses.fields(value)) + 64
    return 64
