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
