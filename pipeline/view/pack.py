"""The continuity map packed for a WebGL2 fragment shader (``schemas/continuity_map_gpu.md``): the
sampler's tables from ``seams.ContinuityMap`` (read from the sidecars ``seams build`` writes, or built
from the mesh) as flat int32/float32 arrays, each uploaded as one integer or float texture."""

from __future__ import annotations

import numpy as np
from suture.pipeline import seams

LINE = 1024  # texels per row of the linear (1D) textures
BAND = 1.5  # pixels: the sampler's fallback reach (seams.ContinuityMap's)


def pack_map(cmap: seams.ContinuityMap) -> dict[str, object]:
    """The arrays of ``schemas/continuity_map_gpu.md``: name -> (dtype, components, flat array)
    under ``arrays``, the scalars beside them."""
    t = cmap.table
    w, h = t.width, t.height
    n_tri = len(t.tri_vertex)
    ns = t.nonshared
    cells = np.zeros((h + 1, w + 1, 4), np.int32)
    cells[..., 0] = t.cell_start.reshape(h + 1, w + 1)
    cells[..., 1] = t.cell_count.reshape(h + 1, w + 1)
    cells[..., 2] = t.quadrants.reshape(h + 1, w + 1)
    pos = np.zeros((2 * n_tri + len(ns), 8), np.float32)
    if n_tri:
        pos[: 2 * n_tri, :6] = t.positions().reshape(2 * n_tri, 6)
    if len(ns):
        pos[2 * n_tri :, :6] = ns.xy[ns.tri].reshape(-1, 6)
    tri = np.zeros((n_tri, 4), np.int32)
    tri[:, :3] = t.tri_vertex & 0x7FFFFFFF  # the texel; the twin flag only matters for tangent maps
    tri[:, 3] = t.tri_pair
    fwd, back = t.matrices
    n_pairs = len(t.pairs)
    inst = np.zeros((n_pairs, 2, 3, 4), np.float32)
    inst[:, :, 0] = t.segments()
    inst[:, 0, 1, :3], inst[:, 0, 2, :3] = fwd[:, 0], fwd[:, 1]
    inst[:, 1, 1, :3], inst[:, 1, 2, :3] = back[:, 0], back[:, 1]
    ns_tri = np.zeros((len(ns), 4), np.int32)
    ns_tri[:, :3] = ns.tri
    ns_row = np.zeros((len(ns.texel), 2), np.int32)
    ns_row[:, 0] = ns.texel
    ns_row[:, 1] = np.asarray(ns.weight, np.float32).view(np.int32)
    arrays = {
        "cells": ("int32", 4, cells),
        "entries": ("int32", 1, t.entries),
        "positions": ("float32", 4, pos),
        "triangles": ("int32", 4, tri),
        "instances": ("float32", 4, inst),
        "instance_chart": ("int32", 1, t.pair_charts),
        "chart": ("int32", 1, t.chart),
        "ns_triangles": ("int32", 4, ns_tri),
        "ns_start": ("int32", 1, ns.start),
        "ns_rows": ("int32", 2, ns_row),
    }
    return {
        "width": w,
        "height": h,
        "triangles": n_tri,
        "band": BAND,
        "line": LINE,
        "arrays": {
            k: (d, c, np.ascontiguousarray(a, d).reshape(-1)) for k, (d, c, a) in arrays.items()
        },
    }
