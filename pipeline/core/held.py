"""An asset folder's model kept in memory between the stages of one build task.

Every stage entry point reads the asset folder it is given (``ingest.load``), so that a stage run
on its own and a stage run by ``suture build`` read the same thing. Inside ``Hold.active()`` (the
build runs each asset's stages in one) such a read first looks in the hold: when the folder's
layers hold the same bytes as at the last read of it with the same options, the model read then is
handed out again (a copy: a stage may change the model it is given) instead of being read again.

The key of a read is the folder's content as far as the reader can see it: the bytes of every USD
layer and KTX2 file in it (the reader reads those) and the name, size, modification time and inode
of every other file (the reader only looks at whether those are there). A stage that writes a layer
changes the key, so the stage after it reads the new composition from disk, exactly as when the
stages are run one by one; a stage that writes nothing in the asset (``validate``, ``export``, a
skipped ``seams``) leaves its model in the hold for the next one.
"""

from __future__ import annotations

import contextvars
import copy
import os
from collections.abc import Callable, Hashable, Iterator
from contextlib import contextmanager
from pathlib import Path

import blake3

READ_BYTES = (".usda", ".usdc", ".usd", ".ktx2")  # files whose bytes a read of the model reads
KEPT = 2  # models a hold keeps (a task reads one folder, mostly with one set of options)

_active: contextvars.ContextVar[Hold | None] = contextvars.ContextVar("suture_hold", default=None)


def fingerprint(folder: Path) -> tuple:
    """What a read of the asset folder ``folder`` depends on (see the module's doc)."""
    out = []
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames.sort()
        for name in sorted(filenames):
            path = os.path.join(dirpath, name)
            rel = os.path.relpath(path, folder)
            if name.lower().endswith(READ_BYTES):
                with open(path, "rb") as f:
                    out.append((rel, blake3.blake3(f.read()).digest()))
            else:
                st = os.stat(path)
                out.append((rel, st.st_size, st.st_mtime_ns, st.st_ino))
    return tuple(out)


class Hold:
    """Models of asset folders read inside ``active()``, by folder, read options and content."""

    def __init__(self) -> None:
        self.models: dict[tuple, object] = {}
        self.reads = 0  # models read from disk
        self.reused = 0  # models handed out again

    @contextmanager
    def active(self) -> Iterator[Hold]:
        token = _active.set(self)
        try:
            yield self
        finally:
            _active.reset(token)

    def read(self, root: Path, options: Hashable, read: Callable[[], object]) -> object:
        folder = Path(root).resolve().parent
        key = (str(folder), options, fingerprint(folder))
        found = self.models.get(key)
        if found is not None:
            self.reused += 1
            return copy.deepcopy(found)
        model = read()
        self.reads += 1
        self.models = {k: v for k, v in self.models.items() if k[:2] != key[:2]}  # stale ones
        self.models[key] = copy.deepcopy(model)
        while len(self.models) > KEPT:
            self.models.pop(next(iter(self.models)))
        return model

    def clear(self) -> None:
        self.models.clear()


def held_read(root: Path, options: Hashable, read: Callable[[], object]) -> object:
    """``read()`` of the asset folder whose root layer is ``root`` with ``options`` (hashable: the
    reader's options and limits), or inside an active hold the model it kept of the same content."""
    hold = _active.get()
    return read() if hold is None else hold.read(root, options, read)
