"""Generated production-like atlases (for the seams tests and ``ci/bench/seams_bench.py``): a torus cut
into thousands of square charts, each packed rotated and scaled into its own tile of the texture, and a
smooth 3D field baked on them, so every chart edge is a seam and plain bilinear breaks at every one.

Some charts can be mirrored (their UVs reflected: their seams join a chart to a mirror twin, 3.7),
smaller than a texel, or shifted one period out of the unit square (read through texture wrapping);
the second half of the charts can share the first half's texels as mirror twins or duplicates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from suture import _native
from suture.pipeline.core.model import Asset, Indexed, Material, Mesh, Texture, TextureRef
from suture.pipeline.unwrap import field_colors


@dataclass(frozen=True)
class AtlasSpec:
    charts: int  # about this many (a rectangle of blocks on the torus)
    size: int  # texture side, texels
    quads: int = 3  # each chart is quads x quads quads (2 triangles each)
    gutter: float = 3.0  # texels between a chart's bounding circle and its tile's edge
    mirrored: tuple[int, ...] = ()  # charts whose UVs are reflected
    subtexel: tuple[int, ...] = ()  # charts shrunk below one texel
    wrapped: tuple[int, ...] = ()  # charts moved one period to the right (u > 1)
    wrap: str = "repeat"  # how wrapped charts are moved: repeat shifts them, mirror reflects them
    # into u 1..2 (where a mirror sampler reads them back at their tile)
    # charts sharing texels (3.7): the charts of the second half of the torus (in its long direction)
    # are "mirror" twins of the first half's (block k of the second half mirrors the first half's block
    # from its end, as mirrored halves of a model do) or "copy" duplicates (block k repeats block k),
    # on the same texels, their UVs shifted by ``twin_shift`` periods in u (mirror twins unshifted: the
    # two charts meeting where the halves meet fold into one)
    twins: str | None = None
    twin_shift: int = 0
    seed: int = 0
    extra: dict = field(default_factory=dict, compare=False)


def grid_atlas(spec: AtlasSpec) -> tuple[Mesh, np.ndarray]:
    """The mesh (UV set ``st``) and its (size, size, 3) uint8 texture."""
    rng = np.random.default_rng(spec.seed)
    nb_u = max(2, int(round(np.sqrt(spec.charts * 1.6))))
    nb_u += nb_u % 2 if spec.twins else 0
    nb_v = max(2, int(round(spec.charts / nb_u)))
    q = spec.quads
    nu, nv = nb_u * q, nb_v * q
    a = 2 * np.pi * np.arange(nu) / nu
    b = 2 * np.pi * np.arange(nv) / nv
    aa, bb = np.meshgrid(a, b, indexing="ij")
    r = 0.4 * (1 + 0.1 * np.sin(3 * aa) * np.cos(2 * bb))
    points = np.stack(
        [(1 + r * np.cos(bb)) * np.cos(aa), (1 + r * np.cos(bb)) * np.sin(aa), r * np.sin(bb)], -1
    ).reshape(-1, 3)
    iu, iv = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    iu, iv = iu.reshape(-1), iv.reshape(-1)

    def vid(u, v):
        return (u % nu) * nv + (v % nv)

    quad = np.stack([vid(iu, iv), vid(iu + 1, iv), vid(iu + 1, iv + 1), vid(iu, iv + 1)], 1)
    # each quad's two triangles: split along its diagonal 0-2, or 1-3 in the mirror twins' half (so
    # a twin's triangles are its original's, mirrored)
    other = (iu >= nu // 2) & (spec.twins == "mirror")
    tri_a = np.where(other[:, None], [0, 1, 3], [0, 1, 2])
    tri_b = np.where(other[:, None], [1, 2, 3], [0, 2, 3])
    rows = np.arange(len(quad))[:, None]
    tris = np.concatenate([quad[rows, tri_a], quad[rows, tri_b]]).astype(np.int32)
    # corner offsets (du, dv) of each triangle's corners within its quad
    off = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    corner_off = np.concatenate([off[tri_a], off[tri_b]])
    qu, qv = np.concatenate([iu, iu]), np.concatenate([iv, iv])
    chart = (qu // q) * nb_v + (qv // q)  # per triangle
    n_charts = nb_u * nb_v
    local = np.stack([qu % q, qv % q], 1)[:, None, :] + corner_off - q / 2.0  # (T, 3, 2)

    tiles = int(np.ceil(np.sqrt(n_charts)))
    tile = 1.0 / tiles
    room = tile - 2 * spec.gutter / spec.size  # the chart's bounding circle's diameter
    theta = rng.uniform(0, 2 * np.pi, n_charts)
    scale = room / (q * np.sqrt(2)) * rng.uniform(0.75, 1.0, n_charts)
    scale[list(spec.subtexel)] = 0.6 / spec.size / q
    flip = np.ones(n_charts)
    flip[list(spec.mirrored)] = -1.0
    tx, ty = np.arange(n_charts) % tiles, np.arange(n_charts) // tiles
    centre = np.stack([(tx + 0.5) * tile, (ty + 0.5) * tile], 1)
    centre += rng.uniform(-0.3, 0.3, (n_charts, 2)) / spec.size  # off the texel grid
    c, s = np.cos(theta), np.sin(theta)
    lx, ly = local[..., 0] * flip[chart, None], local[..., 1]
    k = chart[:, None]
    st = np.stack([c[k] * lx - s[k] * ly, s[k] * lx + c[k] * ly], -1) * scale[k, None]
    st += centre[chart][:, None, :]
    if spec.twins:  # nb_u is even: block bu mirrors block nb_u - 1 - bu, or copies bu - nb_u / 2
        bu, bv = chart // nb_v, chart % nb_v
        twin = bu >= nb_u // 2
        mirror = spec.twins == "mirror"
        src = ((nb_u - 1 - bu if mirror else bu - nb_u // 2) * nb_v + bv)[twin]
        k = src[:, None]  # the original chart, at the (mirrored) grid position
        lx, ly = (-1.0 if mirror else 1.0) * local[twin, :, 0] * flip[k], local[twin, :, 1]
        st[twin] = np.stack([c[k] * lx - s[k] * ly, s[k] * lx + c[k] * ly], -1) * scale[k, None]
        st[twin] += centre[src][:, None, :]
        # on a grid of 2^-20 (exact in float32 up to u 8): shifted a period, a copy stays exact
        st = np.round(st * 2.0**20) / 2.0**20
        st[twin, :, 0] += spec.twin_shift
    # where the texels are: the twins' texels are the first half's (its field is baked there)
    baked = chart // nb_v < nb_u // 2 if spec.twins else np.ones(len(st), bool)
    home = st.copy()
    moved = np.isin(chart, spec.wrapped)
    st[moved, :, 0] = (2.0 - st[moved, :, 0]) if spec.wrap == "mirror" else st[moved, :, 0] + 1.0
    # one UV value per (chart, grid vertex)
    key = chart[:, None].astype(np.int64) * (nu * nv) + tris
    _, first, inverse = np.unique(key.reshape(-1), return_index=True, return_inverse=True)
    uv = Indexed(st.reshape(-1, 2)[first].astype(np.float64), inverse.astype(np.int32))
    mesh = Mesh(name="atlas", points=points, triangles=tris, uv_sets={"st": uv})
    return mesh, _bake(points, tris[baked], home[baked], spec.size)


def _bake(points: np.ndarray, tris: np.ndarray, st: np.ndarray, size: int) -> np.ndarray:
    """The 3D field on every texel centre a triangle covers; the rest black."""
    xy = np.stack([st[..., 0] * size, (1.0 - st[..., 1]) * size], -1)
    face, bary = _native.rasterize(np.ascontiguousarray(xy, np.float64), size, size)
    img = np.zeros((size, size, 3), np.uint8)
    lo, hi = points.min(0), points.max(0)
    rows = 1 << max(0, 22 - int(np.log2(size)))  # a few M texels at a time
    for y in range(0, size, rows):
        f, w = face[y : y + rows], bary[y : y + rows]
        inside = f >= 0
        pos = np.einsum("nk,nkd->nd", w[inside].astype(np.float64), points[tris[f[inside]]])
        img[y : y + rows][inside] = np.round(field_colors(pos, lo, hi) * 255).astype(np.uint8)
    return img


def atlas_asset(spec: AtlasSpec, wrap: str = "repeat") -> Asset:
    """The atlas as an Asset with one material whose base colour is the texture (PNG bytes)."""
    import tempfile  # deferred: only to encode the PNG

    from suture.pipeline.core.images import write_image
    from suture.pipeline.core.model import Sampler

    mesh, img = grid_atlas(spec)
    mesh.material = 0
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "atlas.png"
        write_image(p, img)
        data = p.read_bytes()
    tex = Texture(path=Path("atlas.png"), name="atlas.png", mime_type="image/png", data=data)
    mat = Material(
        name="atlas_mat",
        metallic_factor=0.0,
        base_color=TextureRef(texture=0, sampler=Sampler(wrap_s=wrap, wrap_t=wrap)),
    )
    return Asset(name="atlas", meshes=[mesh], materials=[mat], textures=[tex])


def welded_seams(mesh: Mesh, uv_set: str = "st") -> tuple[np.ndarray, ...]:
    """An independent finding of the seams, for checking maps: vertices welded by position (1e-6 of
    the bounding box), every edge two faces share whose UVs differ there, as (a0, b0, a1, b1), both
    instances oriented from the same welded vertex to the other."""
    pts = mesh.points
    span = float(np.ptp(pts, axis=0).max()) or 1.0
    _, weld = np.unique(np.round(pts / (span * 1e-6)).astype(np.int64), axis=0, return_inverse=True)
    tri = weld.reshape(-1)[mesh.triangles]
    uv = mesh.uv_sets[uv_set].corners().reshape(-1, 3, 2)
    a, b = tri.reshape(-1), np.roll(tri, -1, axis=1).reshape(-1)
    ua, ub = uv.reshape(-1, 2), np.roll(uv, -1, axis=1).reshape(-1, 2)
    key = np.minimum(a, b).astype(np.int64) * (int(weld.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    start = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    count = np.diff(np.r_[start, len(ks)])
    h0, h1 = order[start[count == 2]], order[start[count == 2] + 1]

    def oriented(h):
        flip = (a[h] > b[h])[:, None]
        return np.where(flip, ub[h], ua[h]), np.where(flip, ua[h], ub[h])

    (a0, b0), (a1, b1) = oriented(h0), oriented(h1)
    seam = (np.abs(a0 - a1).max(axis=1) > 1e-7) | (np.abs(b0 - b1).max(axis=1) > 1e-7)
    return a0[seam], b0[seam], a1[seam], b1[seam]


def worst_seam(sampler, seams_: tuple[np.ndarray, ...], width: int, height: int) -> np.ndarray:
    """Per welded seam edge (``welded_seams``), the largest difference of ``sampler(uv)`` (N, C)
    between its two instances at the same edge parameter, 4 samples per texel of the longer one."""
    a0, b0, a1, b1 = seams_
    size = np.array([width, height], float)
    length = np.maximum(
        np.linalg.norm((b0 - a0) * size, axis=1), np.linalg.norm((b1 - a1) * size, axis=1)
    )
    n = np.maximum(1, np.ceil(4 * length).astype(np.int64))
    edge = np.repeat(np.arange(len(n)), n)
    t = ((np.arange(len(edge)) - np.repeat(np.cumsum(n) - n, n)) + 0.5) / n[edge]
    p0 = a0[edge] + (b0 - a0)[edge] * t[:, None]
    p1 = a1[edge] + (b1 - a1)[edge] * t[:, None]
    d = np.abs(sampler(p0).astype(np.float64) - sampler(p1)).max(axis=1)
    out = np.zeros(len(n))
    np.maximum.at(out, edge, d)
    return out
