"""Sewing the Seams' per-texel structure (thesis 3.4.1-3.4.2): sewing triangles, per-cell triangle
lists with quadrant flags, everything the sampler (Algorithm 1) and the sidecar files need.

Coordinates are image pixels: x = u W to the right, y = (1 - v) H downwards, texel (j, i) centred at
(i + 0.5, j + 0.5). A *cell* is the square between four texel centres, the support of one bilinear
lookup: cell (j, i) has corners at texels (j..j+1, i..i+1) and is stored at [j + 1, i + 1].

For every seam pair k the trustworthy texel centres of side 0 near s (inside the chart, an 8-neighbour
outside) and those of side 1 near s', carried across by T(s' -> s), are triangulated once (a
constrained Delaunay triangulation by ``triangle``, whose segments join 4-adjacent trustworthy texels
of one side, so triangle edges follow the edge of the bilinear region, closed at both ends of the
seam edge by a segment from an own to a twin texel). Texels associated with two or more seam edges
(their eight neighbours' square meets both) join no shared triangulation: they and the gaps at seam
vertices go to the non-shared triangulation (``pipeline.seams.nonshared``). A triangle is stored once: a
vertex is a texel index and a flag saying it is a twin texel (placed at T(s' -> s) of its centre). The
cells list it twice, as placed in side-0 space and carried to side 1 by T(s -> s'); an affine map keeps
barycentrics, so a point and its twin across the seam read the same three texels with the same
weights: the filter is continuous across the seam.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from suture import _native
from suture.pipeline.core.arrays import ranges, unique_sorted
from suture.pipeline.core.gcpause import gc_paused
from suture.pipeline.core.heap import trim_heap
from suture.pipeline.core.model import Mesh
from suture.pipeline.core.topology import chart_ids
from suture.pipeline.seams.nonshared import NonShared, Shared, build_nonshared, repeats
from suture.pipeline.seams.pairs import SeamPairs, seam_pairs
from suture.pipeline.seams.strips import Strips, batch_strips

RADIUS = 1.0  # texels: a trustworthy texel joins the triangulation of the seam edges that cross the
# square of its eight neighbours' centres (3.4.1)
BAND = 1.5  # pixels: cells this close to a seam instance list it (the sampler's fallback)
TWIN = np.int64(1) << 31  # vertex flag: a twin texel, placed by T(s' -> s)
CHUNK = 1 << 16  # triangles per step of the per-triangle arithmetic


@dataclass
class SewingTable:
    """The sewing triangles of one atlas and the cells' lists of them."""

    width: int
    height: int
    chart: np.ndarray  # (H, W) chart id of each texel centre, -1 outside every chart
    pairs: SeamPairs
    pair_charts: np.ndarray  # (E, 2) chart id of each seam pair's two instances
    tri_vertex: np.ndarray  # (T, 3) int64: texel index j * W + i, | TWIN for twin texels
    tri_pair: np.ndarray  # (T,) int32: the seam pair whose triangulation holds the triangle
    # cells are the squares between texel centres, (H + 1, W + 1)
    cell_start: np.ndarray  # int32 offset of the cell's list in ``entries``
    cell_count: np.ndarray  # int32 length of the list
    quadrants: np.ndarray  # uint8: bit 2 qy + qx set when a listed triangle reaches that quadrant
    # entries: 2 * triangle + side (side 1: the triangle seen through T(s -> s')), or
    # -(2 * pair + side) - 1 for a seam instance within BAND of the cell
    entries: np.ndarray
    nonshared: NonShared = field(default_factory=NonShared)  # entries 2 * (T + m): its triangle m

    @property
    def inside(self) -> np.ndarray:
        """(H, W) bool: texel centres covered by a chart."""
        return self.chart >= 0

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """T(s -> s') and T(s' -> s) in pixel coordinates, (E, 3, 3)."""
        return _pixel_matrices(self.pairs, self.width, self.height)

    def segments(self) -> np.ndarray:
        """(E, 2, 4) each seam instance [pair][side] as ax, ay, bx, by in pixel coordinates."""
        w, h = self.width, self.height
        px = lambda uv: np.stack([uv[:, 0] * w, (1.0 - uv[:, 1]) * h], 1)  # noqa: E731
        pr = self.pairs
        return np.stack(
            [np.concatenate([px(pr.a0), px(pr.b0)], 1), np.concatenate([px(pr.a1), px(pr.b1)], 1)],
            1,
        )

    def positions(self) -> np.ndarray:
        """(T, 2, 3, 2) triangle vertices in pixel coordinates: [:, 0] in side-0 space, [:, 1] in side
        1's; computed once, when first asked for (the build itself reads them a chunk at a time)."""
        cached = self.__dict__.get("_positions")
        if cached is not None and len(cached) == len(self.tri_vertex):
            return cached
        out = np.empty((len(self.tri_vertex), 2, 3, 2))
        for lo in range(0, len(out), CHUNK):  # in chunks: whole-array temporaries were 0.2 GB
            out[lo : lo + CHUNK] = self.placed(lo, lo + CHUNK)
        self._positions = out
        return out

    def placed(self, lo: int, hi: int) -> np.ndarray:
        """``positions()[lo:hi]``, computed without the others."""
        fwd, back = self.matrices
        sl = slice(lo, hi)
        vertex = self.tri_vertex[sl]
        texel = vertex & ~TWIN
        cx = (texel % self.width + 0.5).astype(float)
        cy = (texel // self.width + 0.5).astype(float)
        twin = (vertex & TWIN) != 0
        m = back[self.tri_pair[sl]][:, None]  # twin centres into side-0 space
        mx = m[..., 0, 0] * cx + m[..., 0, 1] * cy + m[..., 0, 2]
        my = m[..., 1, 0] * cx + m[..., 1, 1] * cy + m[..., 1, 2]
        x0, y0 = np.where(twin, mx, cx), np.where(twin, my, cy)
        f = fwd[self.tri_pair[sl]][:, None]
        x1 = np.where(twin, cx, f[..., 0, 0] * x0 + f[..., 0, 1] * y0 + f[..., 0, 2])
        y1 = np.where(
            twin, cy, f[..., 1, 0] * x0 + f[..., 1, 1] * y0 + f[..., 1, 2]
        )  # twins: exactly their centres
        o = np.empty((len(vertex), 2, 3, 2))
        o[:, 0, :, 0], o[:, 0, :, 1], o[:, 1, :, 0], o[:, 1, :, 1] = x0, y0, x1, y1
        return o


def _pixel_matrices(pairs: SeamPairs, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 7's matrices conjugated into pixel coordinates (x = u W, y = (1 - v) H)."""
    to_px = np.array([[width, 0, 0], [0, -height, height], [0, 0, 1]], float)
    from_px = np.linalg.inv(to_px)
    return to_px @ pairs.matrices(True) @ from_px, to_px @ pairs.matrices(False) @ from_px


def trustworthy(chart: np.ndarray) -> np.ndarray:
    """Texels inside a chart with at least one of their eight neighbours outside it (3.4.1);
    ``chart``: (H, W) chart id per texel, -1 outside every chart."""
    pad = np.pad(chart, 1, constant_values=-1)
    out = np.zeros(chart.shape, bool)
    h, w = chart.shape
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx or dy:
                out |= pad[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] != chart
    return (chart >= 0) & out


def _near_all(
    chart_of: np.ndarray, chart: np.ndarray, a: np.ndarray, b: np.ndarray, third: np.ndarray
):
    """For every seam instance k (pixel segment a[k]-b[k] of a face of chart ``chart[k]``): the flat
    indices of the trustworthy texels of that chart whose neighbour square the segment crosses, on the side of its
    line where the face lies (``third``: the face's corner off the edge). Returns (instance, texel),
    sorted by instance then texel."""
    h, w = chart_of.shape
    lo = np.floor(np.minimum(a, b) - RADIUS - 1).astype(np.int64)
    hi = np.ceil(np.maximum(a, b) + RADIUS + 1).astype(np.int64)
    i0, j0 = np.maximum(lo[:, 0], 0), np.maximum(lo[:, 1], 0)
    i1, j1 = np.minimum(hi[:, 0], w), np.minimum(hi[:, 1], h)
    nx, ny = np.maximum(i1 - i0, 0), np.maximum(j1 - j0, 0)
    n = nx * ny
    k = np.repeat(np.arange(len(a)), n)
    r = ranges(0, n)
    jj, ii = j0[k] + r // np.maximum(nx[k], 1), i0[k] + r % np.maximum(nx[k], 1)
    keep = chart_of[jj, ii] == chart[k]
    k, jj, ii = k[keep], jj[keep], ii[keep]
    c = np.stack([ii + 0.5, jj + 0.5], 1)
    ab = b[k] - a[k]
    crosses = _square_reach(c, a[k], b[k])
    face_side = ab[:, 0] * (third[k, 1] - a[k, 1]) - ab[:, 1] * (third[k, 0] - a[k, 0])
    side = ab[:, 0] * (c[:, 1] - a[k, 1]) - ab[:, 1] * (c[:, 0] - a[k, 0])
    sel = crosses & (side * face_side >= 0)
    return k[sel], (jj[sel] * w + ii[sel]).astype(np.int64)


def _square_reach(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether each segment a-b meets the square of half-side RADIUS around c (the square of a texel's
    eight neighbours for RADIUS 1): Liang-Barsky clipping of the segment to the square."""
    lo, hi = np.zeros(len(c)), np.ones(len(c))
    for axis in (0, 1):
        d = b[:, axis] - a[:, axis]
        e0 = c[:, axis] - RADIUS - a[:, axis]
        e1 = c[:, axis] + RADIUS - a[:, axis]
        flat = np.abs(d) < 1e-300
        with np.errstate(divide="ignore", invalid="ignore"):
            t0, t1 = e0 / d, e1 / d
        t0, t1 = np.minimum(t0, t1), np.maximum(t0, t1)
        inside = (e0 <= 0) & (e1 >= 0)
        lo = np.where(flat, np.where(inside, lo, 2.0), np.maximum(lo, t0))
        hi = np.where(flat, np.where(inside, hi, -1.0), np.minimum(hi, t1))
    return lo <= hi


def _segments(inst: np.ndarray, flat: np.ndarray, width: int) -> np.ndarray:
    """PSLG segments (m, 2), as index pairs into ``flat``, joining 4-adjacent texels of the same seam
    instance (``inst``, ``flat`` sorted by instance then texel); sorted by their first index."""
    key = inst.astype(np.int64) * (1 << 40) + flat
    out = []
    for step in (1, width):
        nb = key + step
        at = np.minimum(np.searchsorted(key, nb), max(len(key) - 1, 0))
        hit = (key[at] == nb) if len(key) else np.zeros(0, bool)
        if step == 1:
            hit &= (flat + 1) % width != 0  # not across a row end
        k = np.flatnonzero(hit)
        out.append(np.stack([k, at[k]], 1))
    seg = np.concatenate(out)
    return seg[np.argsort(seg[:, 0], kind="stable")]


def _hull(points: np.ndarray, segments: np.ndarray, n_own: int, dup: np.ndarray) -> np.ndarray:
    """A shared triangulation that could not be closed as a strip (``strips.batch_strips``): the
    constrained Delaunay triangulation of the convex hull of its PSLG (``triangle``), as indices into
    ``points``; the first ``n_own`` points are one chart's texel centres, the rest the twin's carried
    across, and ``dup[j]`` names the own point the j-th carried one landed on (-1: none), which it is
    merged into."""
    index = np.arange(len(points))
    hit = dup >= 0
    index[n_own:][hit] = dup[hit]
    keep = index == np.arange(len(points))
    first = np.flatnonzero(keep)
    inverse = (np.cumsum(keep) - 1)[index]
    if len(first) < 3:
        return np.zeros((0, 3), np.int64)
    segs = inverse[np.asarray(segments, np.int64).reshape(-1, 2)]
    segs = segs[segs[:, 0] != segs[:, 1]]
    tri = _cdt(points[first], segs, "pcQ" if len(segs) else "Q")  # c: the whole convex hull
    return np.zeros((0, 3), np.int64) if tri is None else first[tri]


def _cdt(pts: np.ndarray, segs: np.ndarray, opts: str) -> np.ndarray | None:
    """``triangle``'s triangles of a PSLG, or None when it fails or adds Steiner points."""
    import triangle  # deferred: 0.2 s of start-up, only when a map is built

    if repeats(pts):
        return None  # triangle can crash on repeated points
    data = {"vertices": pts}
    if len(segs):
        data["segments"] = segs
    try:
        out = triangle.triangulate(data, opts)
    except Exception:  # noqa: BLE001 - degenerate (collinear) input
        return None
    tri = out.get("triangles")
    if tri is None or len(out["vertices"]) != len(pts) or not len(tri):
        return None
    return np.asarray(tri, np.int64)


@gc_paused()  # about 10% of the build went to the collector's passes over its tuples
def build_table(
    mesh: Mesh,
    width: int,
    height: int,
    uv_set: str = "st",
    exclude: frozenset[int] = frozenset(),
    labels: np.ndarray | None = None,
    pairs: SeamPairs | None = None,
    step: Callable[[str], None] | None = None,
) -> SewingTable:
    """Trustworthy texels, the per-pair triangulations and the cells' triangle lists of one atlas;
    seams touching the charts in ``exclude`` get no sewing triangles; ``pairs``: the seam pairs to
    sew, when not all of the mesh's (``pairs.distinct``: mirror twins' seams once); ``step(name)``
    hears of each part (seam pairs, texels, seam texels, shared and non-shared triangles)."""
    say = step or (lambda name: None)
    if pairs is None:
        say("seam pairs")
        pairs = seam_pairs(mesh, uv_set)
    say("texels")
    uv = mesh.uv_sets[uv_set]
    st = uv.corners().reshape(-1, 3, 2)
    xy = np.stack([st[..., 0] * width, (1.0 - st[..., 1]) * height], -1)
    face = _native.rasterize_ids(np.ascontiguousarray(xy, np.float64), width, height)
    inside = face >= 0
    if labels is None:  # chart id per face
        _, labels = chart_ids(mesh, uv)
    # (H, W) int32 (not int64): full-texture arrays alive through the whole build
    chart = np.where(inside, labels.astype(np.int32)[np.maximum(face, 0)], np.int32(-1))
    del face, inside
    trusted = trustworthy(chart)
    chart_of = np.where(trusted, chart, np.int32(-1))
    del trusted

    def to_px(uv):
        return np.stack([uv[:, 0] * width, (1.0 - uv[:, 1]) * height], 1)

    a0, b0, a1, b1 = to_px(pairs.a0), to_px(pairs.b0), to_px(pairs.a1), to_px(pairs.b1)
    third0, third1 = _third(xy[pairs.f0], a0, b0), _third(xy[pairs.f1], a1, b1)
    _, back = _pixel_matrices(pairs, width, height)
    say("seam texels")
    k0, t0 = _near_all(chart_of, labels[pairs.f0], a0, b0, third0)
    k1, t1 = _near_all(chart_of, labels[pairs.f1], a1, b1, third1)
    assoc = _Associations(
        np.concatenate([2 * k0, 2 * k1 + 1]), np.concatenate([t0, t1]), 2 * len(pairs)
    )
    # texels associated with two or more seam edges go to the non-shared triangulation (3.4.1)
    texels, uses = np.unique(np.concatenate([t0, t1]), return_counts=True)
    multi = texels[uses > 1]
    keep0, keep1 = ~np.isin(t0, multi), ~np.isin(t1, multi)
    # the left-out texels of each pair in its side-0 space, which its closing segments must leave out
    xk1, xt1 = k1[~keep1], t1[~keep1]
    xm = back[xk1]
    xc1 = np.stack([xt1 % width + 0.5, xt1 // width + 0.5], 1).astype(float)
    left_k = np.concatenate([k0[~keep0], xk1])
    left_p = np.concatenate([
        np.stack([t0[~keep0] % width + 0.5, t0[~keep0] // width + 0.5], 1).astype(float),
        np.einsum("nij,nj->ni", xm[:, :2, :2], xc1) + xm[:, :2, 2],
    ])  # fmt: skip
    order = np.argsort(left_k, kind="stable")
    left_k, left_p = left_k[order], left_p[order]
    left_at = np.searchsorted(left_k, np.arange(len(pairs) + 1))
    k0, t0, k1, t1 = k0[keep0], t0[keep0], k1[keep1], t1[keep1]
    s0, s1 = (
        np.searchsorted(k0, np.arange(len(pairs) + 1)),
        np.searchsorted(k1, np.arange(len(pairs) + 1)),
    )
    g0, g1 = _segments(k0, t0, width), _segments(k1, t1, width)
    e0, e1 = np.searchsorted(g0[:, 0], s0), np.searchsorted(g1[:, 0], s1)

    def centre(t):
        return np.stack([t % width + 0.5, t // width + 0.5], 1).astype(float)

    c0, c1 = centre(t0), centre(t1)
    m1 = back[k1]  # every twin centre carried into its pair's side-0 space, at once
    moved_all = np.einsum("nij,nj->ni", m1[:, :2, :2], c1) + m1[:, :2, 2]
    # a carried centre that lands on one of its pair's own centres is merged into it
    n_tex = width * height
    own_key = k0.astype(np.int64) * n_tex + t0
    cx, cy = np.floor(moved_all[:, 0]) + 0.5, np.floor(moved_all[:, 1]) + 0.5
    on = (np.abs(moved_all[:, 0] - cx) <= 1e-9) & (np.abs(moved_all[:, 1] - cy) <= 1e-9)
    on &= (cx > 0) & (cx < width) & (cy > 0) & (cy < height)
    cand = k1.astype(np.int64) * n_tex + ((cy - 0.5) * width + (cx - 0.5)).astype(np.int64)
    at = np.minimum(np.searchsorted(own_key, cand), max(len(own_key) - 1, 0))
    hit = on & (own_key[at] == cand) if len(own_key) else np.zeros(len(cand), bool)
    dup_all = np.where(hit, at - s0[k1], -1)
    verts, owner, shared = [], [], [None] * len(pairs)
    # a chart sharing texture space with another (3.7): its texels are not its own
    ex = np.fromiter(exclude, np.int64, len(exclude))
    no, nt = np.diff(s0), np.diff(s1)
    todo = np.flatnonzero(
        ~np.isin(labels[pairs.f0], ex) & ~np.isin(labels[pairs.f1], ex) & (no > 0) & (nt > 0)
        & (no + nt >= 3)
    )  # fmt: skip
    say("shared triangles")
    strips = _strip_inputs(todo, (c0, moved_all, s0, s1, g0, g1, e0, e1, dup_all), a0, b0,
                           (left_p, left_at))  # fmt: skip
    batch = batch_strips(strips)
    retry = [i for i, tri in enumerate(batch) if tri is None]  # together, away from the strips they
    if retry:  # met in the batch; then alone; then their hulls
        again = batch_strips(Strips.of([strips.pair(i) for i in retry]))
        for i, tri in zip(retry, again, strict=True):
            batch[i] = tri if tri is not None else batch_strips(Strips.of([strips.pair(i)]))[0]
    base = strips.base.tolist()
    for i, (k, tri) in enumerate(zip(todo.tolist(), batch, strict=True)):
        if tri is None:
            tri = _hull(*strips.pair(i)[:4])
        if not len(tri):
            continue
        own, twin = t0[s0[k] : s0[k + 1]], t1[s1[k] : s1[k + 1]]
        ids = np.concatenate([own, twin | TWIN])
        shared[k] = Shared(ids=ids, points=strips.pts[base[i] : base[i] + len(ids)], tri=tri)
        verts.append(ids[tri])  # triangles no sewing cell lists are dropped by _fill_cells
        owner.append(np.full(len(tri), k, np.int32))
    tri_vertex = np.concatenate(verts) if verts else np.zeros((0, 3), np.int64)
    tri_pair = np.concatenate(owner) if owner else np.zeros(0, np.int32)
    # what only the strips read goes before the non-shared triangulation (whose peak meets the
    # shared cells'): it reads ``shared`` (views of the strips' points), ``assoc`` and ``chart_of``
    del verts, owner, batch, strips, moved_all, c0, c1, dup_all, m1, xm, own_key, cand, at, hit
    del t0, t1, k0, k1, g0, g1, left_p, left_k, on, cx, cy, xc1, keep0, keep1, xt1, xk1
    del texels, uses, multi
    table = SewingTable(
        width=width, height=height, chart=chart, pairs=pairs,
        pair_charts=np.stack([labels[pairs.f0], labels[pairs.f1]], 1).astype(np.int32),
        tri_vertex=tri_vertex, tri_pair=tri_pair,
        cell_start=np.zeros((height + 1, width + 1), np.int32),
        cell_count=np.zeros((height + 1, width + 1), np.int32),
        quadrants=np.zeros((height + 1, width + 1), np.uint8), entries=np.zeros(0, np.int32),
    )  # fmt: skip
    say("non-shared triangles")
    with ThreadPoolExecutor(1) as pool:  # the shared triangles' cells beside the non-shared work,
        # from its start (they waited for its border graph, when their peaks met; the cells are
        # now sewn a chunk at a time, and the build waited 1 s for them at 4096²)
        cells = [pool.submit(_shared_cells, table, (third0, third1))]
        table.nonshared = build_nonshared(
            width, height, pairs, table.pair_charts, table.segments(), chart, chart_of, assoc,
            shared, exclude,
        )  # fmt: skip
        result = [cells.pop().result()]  # the list alone holds it: _fill_cells frees it as it goes
        # what only the triangulations read goes before the cells' lists are sorted (the peak)
        del chart_of, assoc, shared
        trim_heap()  # and the non-shared triangulation's fragments
        _fill_cells(table, result)
    trim_heap()
    return table


def _strip_inputs(todo, parts, a0, b0, left) -> Strips:
    """The PSLGs of the pairs ``todo`` (strips.Strips) from every pair's own centres ``c0`` and carried
    twin centres ``c1`` (pair k's at s0[k] .. s0[k + 1], s1[k] .. s1[k + 1]), chain segments ``g0``,
    ``g1`` (pair k's at e0[k] .. e0[k + 1], indexing c0 / c1), twins' merge targets ``dup``, and the
    left-out texels ``left`` (points, pair k's at at[k] .. at[k + 1])."""
    c0, c1, s0, s1, g0, g1, e0, e1, dup = parts
    no, nt = s0[todo + 1] - s0[todo], s1[todo + 1] - s1[todo]
    n = no + nt
    base = np.cumsum(n) - n
    own, twin = ranges(s0[todo], s0[todo + 1]), ranges(s1[todo], s1[todo + 1])
    at_own = own - np.repeat(s0[todo] - base, no)  # where each lands in the concatenation
    at_twin = twin - np.repeat(s1[todo] - base - no, nt)
    pts = np.empty((int(n.sum()), 2))
    pts[at_own], pts[at_twin] = c0[own], c1[twin]
    dups = np.full(len(pts), -1, np.int64)
    dups[at_twin] = dup[twin]
    r0, r1 = ranges(e0[todo], e0[todo + 1]), ranges(e1[todo], e1[todo + 1])
    n0, n1 = e0[todo + 1] - e0[todo], e1[todo + 1] - e1[todo]
    seg0 = g0[r0] - np.repeat(s0[todo] - base, n0)[:, None]
    seg1 = g1[r1] - np.repeat(s1[todo] - base - no, n1)[:, None]
    # pair by pair, own chain first, as the per-pair PSLGs list them
    order = np.argsort(np.r_[np.repeat(2 * np.arange(len(todo)), n0),
                             np.repeat(2 * np.arange(len(todo)) + 1, n1)], kind="stable")  # fmt: skip
    left_p, left_at = left
    lr = ranges(left_at[todo], left_at[todo + 1])
    return Strips(
        pts=pts, n=n.astype(np.int64), n_own=no.astype(np.int64),
        segs=np.concatenate([seg0, seg1]).reshape(-1, 2)[order].astype(np.int64), dup=dups,
        axis=np.stack([a0[todo], b0[todo]], 1),
        left_pid=np.repeat(np.arange(len(todo)), left_at[todo + 1] - left_at[todo]).astype(np.int64),
        left_pts=left_p[lr].reshape(-1, 2),
    )  # fmt: skip


class _Associations:
    """Seam instance (2 * pair + side) -> the trustworthy texels associated with it: ``texel``
    sorted by instance then texel, instance i's at ``at[i] .. at[i + 1]``."""

    def __init__(self, inst: np.ndarray, texel: np.ndarray, n_inst: int) -> None:
        order = np.lexsort((texel, inst))
        self.texel = np.ascontiguousarray(texel[order], np.int64)
        self.at = np.searchsorted(inst[order], np.arange(n_inst + 1)).astype(np.int64)

    def get(self, inst: int, default=()):
        lo, hi = self.at[inst], self.at[inst + 1]
        return self.texel[lo:hi].tolist() if hi > lo else default


def _third(tri: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The corner of each triangle (E, 3, 2) that is farthest from its seam edge's line a-b."""
    ab = b - a
    n = np.stack([-ab[:, 1], ab[:, 0]], 1)
    d = np.abs(np.einsum("ekd,ed->ek", tri - a[:, None], n))
    return tri[np.arange(len(tri)), np.argmax(d, axis=1)]


def _shared_cells(table: SewingTable, thirds: tuple[np.ndarray, np.ndarray]) -> tuple:
    """The cells listing each seam instance (``thirds``: each face's corner off its seam edge, per
    side) and the cells each shared triangle copy lists in; native, so it runs beside the non-shared
    triangulation."""
    h, w = table.height, table.width
    n_inst = 2 * max(len(table.pairs), 1)
    seg = table.segments().reshape(-1, 4)  # row 2 * pair + side: the instance
    third = np.stack(thirds, 1).reshape(-1, 2)
    inst_cell, inst = _native.seam_cells(
        np.ascontiguousarray(seg, np.float64), np.ascontiguousarray(third, np.float64),
        np.ascontiguousarray(table.chart, np.int32), BAND,
    )  # fmt: skip
    known = np.sort(inst_cell * n_inst + inst)  # each instance visits a cell once

    # the triangles' positions CHUNK at a time ((T, 2, 3, 2) float64, 57 MB at 4096², were held
    # through the non-shared triangulation's peak); their rows' order does not matter, the cells'
    # lists are sorted
    pair = np.ascontiguousarray(table.tri_pair, np.int32)
    parts = [(np.zeros(0, np.int64), np.zeros(0, np.uint8), np.zeros(0, np.int32))]
    for lo in range(0, len(pair), CHUNK):
        c, q, e = _native.sew_cells(
            table.placed(lo, lo + CHUNK), pair[lo : lo + CHUNK], w, h, known, n_inst
        )
        e += np.int32(2 * lo)  # entries 2 * t + side of the chunk's triangles: of all of them
        parts.append((c, q, e))
    del known
    tc, tq, te = (np.concatenate(x) for x in zip(*parts, strict=True))
    del parts
    # the cells listing a seam instance of each chart, where the non-shared triangles go
    n_charts = int(max(table.chart.max(), table.pair_charts.max(initial=0))) + 1
    inst_chart = table.pair_charts.reshape(-1)[inst].astype(np.int64)
    known_chart = unique_sorted(inst_cell * (2 * n_charts) + 2 * inst_chart)
    return inst_cell, inst, tc, tq, te, n_charts, known_chart


def _fill_cells(table: SewingTable, shared_cells: list) -> None:
    """The cells' lists: every seam instance in the cells within BAND of it on its face's side of the
    seam line (as -(2 pair + side) - 1), and every triangle copy in the cells it overlaps that list its
    own seam instance, the only cells where the sampler can pick it; quadrant bits say which quarters
    of the cell the listed triangles reach. Cells whose four texels lie in one chart and that no seam
    crosses list nothing: plain bilinear is exact there, and the edge of that region joins 4-adjacent
    trustworthy texels, segments of every triangulation near it. Triangles no cell lists are dropped.
    ``shared_cells``: a list holding what ``_shared_cells`` returned, taken out of it so that each of
    its arrays is freed once used (this is the build's peak memory)."""
    inst_cell, inst, tc, tq, te, n_charts, known_chart = shared_cells.pop()
    h, w = table.height, table.width
    ns = table.nonshared
    nc, nq, ne = np.zeros(0, np.int64), np.zeros(0, np.uint8), np.zeros(0, np.int32)
    if len(ns):  # in the cells listing a seam instance of their chart
        xy = ns.xy[ns.tri]
        nc, nq, ne = _native.sew_cells(
            np.ascontiguousarray(np.stack([xy, xy], 1), np.float64),
            np.ascontiguousarray(ns.chart, np.int32), w, h, known_chart, 2 * n_charts,
        )  # fmt: skip
        del xy
    del known_chart
    # drop unlisted triangles; entries, int32 throughout (their count fits): a triangle copy 2 * t +
    # side renumbered over the kept triangles, then the kept non-shared triangles m as 2 * (T + m)
    used = np.flatnonzero(np.bincount(te >> 1, minlength=len(table.tri_vertex)))
    remap = np.full(len(table.tri_vertex), -1, np.int32)
    remap[used] = np.arange(len(used), dtype=np.int32)
    te = 2 * remap[te >> 1] + (te & 1)
    del remap
    if len(ns):
        m = ne >> 1
        kept = np.flatnonzero(np.bincount(m, minlength=len(ns)))
        at = np.full(len(ns), -1, np.int32)
        at[kept] = np.arange(len(kept), dtype=np.int32)
        table.nonshared = ns.subset(kept)
        ne = 2 * (np.int32(len(used)) + at[m])
        del m, at, kept
    table.tri_vertex, table.tri_pair = table.tri_vertex[used], table.tri_pair[used]
    del used
    n = len(inst) + len(tc) + len(nc)
    if not n:
        return
    cells = np.concatenate([inst_cell, tc, nc]).astype(np.int32)
    del inst_cell, tc, nc
    quads = np.concatenate([np.zeros(len(inst), np.uint8), tq, nq])
    del tq, nq
    ents = np.concatenate([(-inst - 1).astype(np.int32), te.astype(np.int32), ne.astype(np.int32)])
    del inst, te, ne
    # a counting sort by cell into the table's int32 arrays (argsort's int64 keys and permutation
    # and the sorted copies were the build's peak memory at 4096²)
    start, count, qm, ents = _native.cell_lists(cells, quads, ents, (h + 1) * (w + 1))
    table.cell_start = start.reshape(h + 1, w + 1)
    table.cell_count = count.reshape(h + 1, w + 1)
    table.quadrants = qm.reshape(h + 1, w + 1)
    table.entries = ents
