"""Names unique among their siblings: a prim's, a clip's, an MTL material's."""

from __future__ import annotations


def unique(base: str, taken: set[str]) -> str:
    """``base``, or ``base_1``, ``base_2``, ... the first not in ``taken``; added to it."""
    name, n = base, 1
    while name in taken:
        name, n = f"{base}_{n}", n + 1
    taken.add(name)
    return name


def unique_file(name: str, taken: set[str]) -> str:
    """``unique`` for a file name: the counter goes before its extension (``a_1.png``)."""
    stem, dot, ext = name.rpartition(".")
    out, n = name, 1
    while out in taken:
        out, n = (f"{stem}_{n}.{ext}" if dot else f"{name}_{n}"), n + 1
    taken.add(out)
    return out
