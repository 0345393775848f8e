"""Box cages with a fixed triangulation, so neighbouring boxes share identical border triangles."""

from __future__ import annotations

import numpy as np

QUADS = [
    (0, 1, 3, 2),
    (4, 6, 7, 5),
    (0, 4, 5, 1),
    (2, 3, 7, 6),
    (0, 2, 6, 4),
    (1, 5, 7, 3),
]  # -x +x -y +y -z +z


def hexahedron_faces(corners: np.ndarray) -> np.ndarray:
    """Outward triangles of a hexahedron with corners indexed 4i + 2j + k; each quad is split along
    the diagonal through its lexicographically smallest corner."""
    faces = []
    for q in QUADS:
        s = min(range(4), key=lambda i: tuple(np.round(corners[q[i]], 9)))
        q = q[s:] + q[:s]
        faces += [(q[0], q[1], q[2]), (q[0], q[2], q[3])]
    return np.array(faces, dtype=np.int32)


def box_cage(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """(8 corners, 12 triangles) of the axis-aligned box [lo, hi]."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    corners = np.array(
        [[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], dtype=float
    )
    return corners, hexahedron_faces(corners)


def tube_chain(
    segments: int, sides: int = 12, length: float = 1.0, radius: float = 0.5
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """A chain of prism cages along +x: cage i spans rings i and i + 1 (``sides`` vertices each) and
    shares its end caps (fans from the ring's first vertex) with its neighbours. Adjacency degree
    <= 2, as in the thesis' Sintel rig."""
    a = 2 * np.pi * np.arange(sides) / sides
    ring = np.c_[np.zeros(sides), radius * np.cos(a), radius * np.sin(a)]
    fan = [(0, k + 1, k) for k in range(1, sides - 1)]  # faces -x for a ring seen from +x
    out = []
    for i in range(segments):
        pts = np.vstack([ring + [i * length, 0, 0], ring + [(i + 1) * length, 0, 0]])
        tri = [f for f in fan] + [(sides + f[0], sides + f[2], sides + f[1]) for f in fan]
        for k in range(sides):
            k1 = (k + 1) % sides
            tri += [(k, k1, sides + k1), (k, sides + k1, sides + k)]
        out.append((f"seg{i:02d}", pts, np.array(tri, dtype=np.int32)))
    return out
