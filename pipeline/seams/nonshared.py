"""The Non-Shared Triangulation (thesis 3.4.1): the sewing triangles between the shared
triangulations' ends, built for each chart on its own.

Near a seam vertex the shared triangulations of its two seam edges stop short of it: texels
associated with both edges (their eight neighbours' square meets both) join neither, because each
edge would carry them to the twin chart with a different T(s -> s'). Each shared triangulation's
closing segment (its boundary edge that crosses the seam edge, nearest that end) crosses it at an
*intersection vertex* I, valued by the linear interpolation along that edge, so I has the same value
seen from either chart. A *gap* runs along a chart's border from one intersection vertex, through the
seam vertices between (and along whole seam edges without a shared triangulation: subtexel edges),
to the next intersection vertex, and back inside the chart along 4-adjacent trustworthy texels (the
walk, the path search and the polygons run natively: ``_native.gap_polygons``, native/gaps.cpp). The
gaps' polygons are triangulated by ``triangle`` (constrained Delaunay, the polygon's edges as
segments), all in one call. A seam vertex takes the mean of the nearest trustworthy texel of every
chart it lies on, the same in every chart, so the gaps of the charts meeting there agree along the
seam edges they share: the filter stays continuous across seams and from the shared triangles into
the gaps. A chart whose whole border has no shared triangulation (a chart of a few texels) is its
border loop, holes cut out. A gap that cannot be triangulated takes its twins' gaps with it, so both
sides of a seam always agree (``result``).

A vertex is a list of (texel, weight, frame) entries; frame 2 * pair + side names the tangent-frame
map from that instance's chart into the gap's chart (the same as the shared triangles use), -1 none.
"""

from __future__ import annotations

import functools
from array import array
from dataclasses import dataclass, field
from itertools import chain

import numpy as np
from suture import _native
from suture.pipeline.core.arrays import ranges, unique_sorted

TWIN = np.int64(1) << 31
VALUE_BATCH = 8192  # seam vertex instances whose windows are searched together
CAPS_BATCH = 4096  # seam pairs whose caps are found together


@dataclass
class NonShared:
    """Weighted-vertex triangles: ``tri`` (M, 3) rows of ``xy`` in chart ``chart[m]``'s pixel space."""

    xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    start: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int32))  # CSR into entries
    texel: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    weight: np.ndarray = field(default_factory=lambda: np.zeros(0))
    frame: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    tri: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int32))
    chart: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))

    def __len__(self) -> int:
        return len(self.tri)

    def subset(self, keep: np.ndarray) -> NonShared:
        """The triangles ``keep`` (indices), with only the vertices they use."""
        tri = self.tri[keep]
        used = unique_sorted(tri)
        remap = np.full(len(self.xy), -1, np.int64)
        remap[used] = np.arange(len(used))
        lengths = np.diff(self.start)[used].astype(np.int64)
        head = np.cumsum(lengths) - lengths
        rows = np.repeat(self.start[used].astype(np.int64) - head, lengths) + np.arange(
            lengths.sum()
        )
        return NonShared(
            xy=self.xy[used], start=np.r_[0, np.cumsum(lengths)].astype(np.int32),
            texel=self.texel[rows], weight=self.weight[rows], frame=self.frame[rows],
            tri=remap[tri].astype(np.int32), chart=self.chart[keep],
        )  # fmt: skip


@dataclass
class Shared:
    """One seam pair's shared triangulation: vertex ids (texel | TWIN), side-0 positions, triangles."""

    ids: np.ndarray
    points: np.ndarray
    tri: np.ndarray


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _piece(pair: int, what: int, side: int) -> int:
    """A seam piece a gap's polygon covers on one side of the seam: what 0 / 1 the cap at that end of
    the pair's edge, 2 the whole edge; its twin piece (the other side) is the code ^ 1."""
    return ((pair * 3 + what) << 1) | side


def all_caps(shared: list, a: np.ndarray, b: np.ndarray) -> list:
    """How each pair's shared triangulation covers its seam edge a[k]-b[k] (side-0 pixels), at each
    end: "in" (the end lies inside it), None (it does not reach the edge) or (t, u, p, q): its
    boundary edge p-q (vertex ids) crosses the edge at a + t (b - a) = P_p + u (P_q - P_p), the
    crossing nearest that end. None for a pair without one."""
    have_all = [k for k, st in enumerate(shared) if st is not None]
    out: list = [None] * len(shared)
    for lo in range(0, len(have_all), CAPS_BATCH):  # a pair's caps are its own: in batches, the
        _caps(shared, a, b, have_all[lo : lo + CAPS_BATCH], out)  # temporaries were 0.3 GB
    return out


def _caps(shared: list, a: np.ndarray, b: np.ndarray, have: list, out: list) -> None:
    """``all_caps`` of the pairs ``have`` (each with a shared triangulation), into ``out``."""
    pts = np.concatenate([shared[k].points for k in have])
    ids = np.concatenate([shared[k].ids for k in have])
    base = np.cumsum([0] + [len(shared[k].points) for k in have])[:-1]
    tri = np.concatenate([shared[k].tri + o for k, o in zip(have, base, strict=True)])
    owner = np.repeat(have, [len(shared[k].tri) for k in have])
    # boundary edges: used by one triangle
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    key = e[:, 0] * len(pts) + e[:, 1]
    uniq, first, count = np.unique(key, return_index=True, return_counts=True)
    edge, pair = e[first[count == 1]], np.tile(owner, 3)[first[count == 1]]
    p, q = pts[edge[:, 0]], pts[edge[:, 1]]
    sa, sb = a[pair], b[pair]
    d, r = sb - sa, q - p
    den = _cross(d, r)
    ok = np.abs(den) > 1e-300
    den = np.where(ok, den, 1.0)
    t, u = _cross(p - sa, r) / den, _cross(p - sa, d) / den
    ok &= (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    hit = np.flatnonzero(ok)
    inside = [_inside_any(pts, tri, owner, end) for end in (a, b)]
    by_pair = {}
    order = hit[np.lexsort((t[hit], pair[hit]))]
    for h, k in zip(order.tolist(), pair[order].tolist(), strict=True):
        by_pair.setdefault(k, []).append(h)
    t, u, p_id, q_id = t.tolist(), u.tolist(), ids[edge[:, 0]].tolist(), ids[edge[:, 1]].tolist()
    inside = [x.tolist() for x in inside]
    for k in have:
        hits = by_pair.get(k, [])
        ends = []
        for end in (0, 1):
            if inside[end][k]:
                ends.append("in")
            elif not hits:
                ends.append(None)
            else:
                h = hits[0] if end == 0 else hits[-1]
                ends.append((t[h], u[h], p_id[h], q_id[h]))
        out[k] = tuple(ends)


def _inside_any(
    pts: np.ndarray, tri: np.ndarray, owner: np.ndarray, point: np.ndarray
) -> np.ndarray:
    """(E,) bool: whether point[k] lies in one of pair k's triangles."""
    out = np.zeros(len(point), bool)
    for lo in range(0, len(tri), 1 << 16):  # in chunks: whole-array temporaries were 0.1 GB
        t, own = tri[lo : lo + (1 << 16)], owner[lo : lo + (1 << 16)]
        a, b, c = pts[t[:, 0]], pts[t[:, 1]], pts[t[:, 2]]
        p = point[own]
        det = _cross(b - a, c - a)
        ok = np.abs(det) > 1e-300
        l1 = _cross(p - a, c - a) / np.where(ok, det, 1.0)
        l2 = _cross(b - a, p - a) / np.where(ok, det, 1.0)
        out[own[ok & (l1 >= -1e-9) & (l2 >= -1e-9) & (1 - l1 - l2 >= -1e-9)]] = True
    return out


def repeats(pts: np.ndarray) -> bool:
    """Whether two rows of ``pts`` are equal, or one is not finite."""
    if not np.isfinite(pts).all():
        return True
    d = pts[np.lexsort((pts[:, 1], pts[:, 0]))]
    return bool((d[1:] == d[:-1]).all(axis=1).any())


def _cdt(pts: np.ndarray, segs: np.ndarray, distinct: bool = False):
    """(triangles, Steiner points it added) of ``triangle``'s constrained Delaunay triangulation of the
    polygons ``segs`` close (p: only their insides), or None when it fails; ``distinct``: the caller
    has left out every repeated point (no second sort to find them)."""
    import triangle  # deferred: 0.2 s of start-up, only when a map is built

    if not np.isfinite(pts).all() if distinct else repeats(pts):
        return None  # triangle can crash on repeated points
    try:
        out = triangle.triangulate({"vertices": pts, "segments": segs}, "pQ")
    except Exception:  # noqa: BLE001 - degenerate input
        return None
    tri = out.get("triangles")
    if tri is None or not len(tri):
        return None
    return np.asarray(tri, np.int64), np.asarray(out["vertices"])[len(pts) :]


def _strictly_inside(p, ring: list) -> bool:
    """Whether point p lies inside the polygon ``ring`` and farther than 1e-9 from its edges."""
    inside = False
    n = len(ring)
    for k in range(n):
        a, b = ring[k], ring[(k + 1) % n]
        dx, dy = b[0] - a[0], b[1] - a[1]
        l2 = dx * dx + dy * dy
        t = 0.0 if l2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2))
        if (p[0] - a[0] - t * dx) ** 2 + (p[1] - a[1] - t * dy) ** 2 <= 1e-18:
            return False
        if (a[1] > p[1]) != (b[1] > p[1]) and p[0] < a[0] + (p[1] - a[1]) * dx / dy:
            inside = not inside
    return inside


class _Builder:
    """Collects the gaps' polygons and triangulates them."""

    def __init__(
        self, width, height, pairs, pair_charts, segments, chart, chart_of, assoc, shared, exclude
    ):
        self.w, self.h = width, height
        self.pairs, self.pair_charts = pairs, pair_charts
        self.seg = segments  # (E, 2, 4) each instance in its own chart's pixels
        self.chart = chart  # (H, W) chart of each texel centre, -1 outside
        self.chart_of = chart_of  # (H, W) chart of trustworthy texels, -1 elsewhere
        self.assoc = assoc  # inst -> texels associated with it (multi-edge ones included)
        self.shared = shared  # pair -> Shared or None
        self.exclude = exclude
        self.candidates, self.pending, self.failed = [], [], 0
        # the kept polygons' vertices, flat: x, y; entries per vertex; (texel, weight, frame) rows
        # (Python tuples and lists of them were a tenth of the build's peak memory at 4096²)
        self.vx, self.vlen, self.ve = array("d"), array("q"), array("d")
        self.loops: dict[int, list] = {}
        self.vertex_value: dict[int, list[tuple[int, int]]] = {}
        self._ends()

    # the border graph: instance ends meeting at one point of a chart
    def _ends(self) -> None:
        E = len(self.pairs)
        self.seg_list = self.seg.tolist()
        self.vert_list = self.pairs.vertices.tolist()
        self.chart_list = self.pair_charts.tolist()
        self.state = {}
        self.charts_at: dict[int, list[tuple[int, float, float]]] = {}
        covers = all_caps(self.shared, self.seg[:, 0, :2], self.seg[:, 0, 2:])
        # the same per instance end for the native gap walk: kind (0 no cap, 1 inside, 2 a cap, 3
        # blocked), the caps' t, u and vertex ids
        self.kind = np.zeros((2 * E, 2), np.int8)
        self.tu = np.zeros((2 * E, 2, 2))
        self.pq = np.zeros((2 * E, 2, 2), np.int64)
        caps = []
        for k in range(E):
            vk, ck, sk = self.vert_list[k], self.chart_list[k], self.seg_list[k]
            blocked = ck[0] in self.exclude or ck[1] in self.exclude
            cover = (None, None) if self.shared[k] is None or blocked else covers[k]
            for s in (0, 1):
                inst = 2 * k + s
                c = ck[s]
                self.state[inst] = "blocked" if blocked else cover
                if blocked:
                    self.kind[inst] = 3
                else:
                    for end, cap in enumerate(cover):
                        if cap == "in":
                            self.kind[inst, end] = 1
                        elif cap is not None:
                            self.kind[inst, end] = 2
                            caps.append((2 * inst + end, *cap))
                for end in (0, 1):
                    x, y, v = sk[s][2 * end], sk[s][2 * end + 1], vk[end]
                    at = self.charts_at.setdefault(v, [])
                    if (c, x, y) not in at:
                        at.append((c, x, y))
        if caps:
            at = np.array([c[0] for c in caps], np.int64)
            self.tu.reshape(-1, 2)[at] = [c[1:3] for c in caps]
            self.pq.reshape(-1, 2)[at] = [c[3:] for c in caps]
        # each instance's own texels: its shared triangulation's vertices that its triangles use, in
        # the triangulation's order (side 1's: the twin texels)
        have = [k for k in range(E) if self.shared[k] is not None]
        sizes = np.array([len(self.shared[k].ids) for k in have], np.int64)
        if have:
            ids = np.concatenate([self.shared[k].ids for k in have]).astype(np.int64)
            base = np.cumsum(sizes) - sizes
            used = np.zeros(len(ids), bool)
            used[
                np.concatenate(
                    [
                        self.shared[k].tri.reshape(-1) + b
                        for k, b in zip(have, base.tolist(), strict=True)
                    ]
                )
            ] = True
            inst = 2 * np.repeat(np.array(have, np.int64), sizes)[used] + ((ids[used] & TWIN) != 0)
            order = np.argsort(inst, kind="stable")
            self.own_texels = np.ascontiguousarray((ids[used] & ~TWIN)[order])
            self.own_at = np.searchsorted(inst[order], np.arange(2 * E + 1)).astype(np.int64)
        else:
            self.own_texels, self.own_at = np.zeros(0, np.int64), np.zeros(2 * E + 1, np.int64)

    @functools.cached_property
    def ends(self) -> dict[tuple, list[tuple[int, int]]]:
        """(chart, seam vertex, x, y) -> the instance ends there (only the border loops read it)."""
        out: dict[tuple, list[tuple[int, int]]] = {}
        for k, (vk, ck, sk) in enumerate(
            zip(self.vert_list, self.chart_list, self.seg_list, strict=True)
        ):
            for s in (0, 1):
                for end in (0, 1):
                    key = (ck[s], vk[end], sk[s][2 * end], sk[s][2 * end + 1])
                    out.setdefault(key, []).append((2 * k + s, end))
        return out

    @functools.cached_property
    def pairs_at(self) -> dict[int, list[int]]:
        """Seam vertex -> the pairs whose edge ends there, in pair order (only the border loops read it)."""
        out: dict[int, list[int]] = {}
        for k, vk in enumerate(self.vert_list):
            for v in vk:
                out.setdefault(v, []).append(k)
        return out

    def _end_key(self, inst: int, end: int) -> tuple:
        k, s = inst >> 1, inst & 1
        sg = self.seg_list[k][s]
        return (self.chart_list[k][s], self.vert_list[k][end], sg[2 * end], sg[2 * end + 1])

    def _next(self, inst: int, end: int):
        """The other instance end at this end's point of the chart, or None (not exactly two there)."""
        at = self.ends[self._end_key(inst, end)]
        if len(at) != 2:
            return None
        return at[1] if at[0] == (inst, end) else at[0]

    def _value(self, v: int) -> list[tuple[int, int]]:
        """(texel, chart) entries of seam vertex v: the nearest trustworthy texel of each chart it is on."""
        if not self.vertex_value:
            self._values()
        return self.vertex_value.get(v, [])

    def _values(self) -> None:
        """Every seam vertex's entries at once: in a 7 x 7 window around each chart instance of it."""
        rows = [
            (v, c, x, y)
            for v, at in self.charts_at.items()
            for c, x, y in at
            if c not in self.exclude
        ]
        if not rows:
            self.vertex_value[-1] = []
            self.value_v, self.value_at = np.zeros(0, np.int64), np.zeros(1, np.int64)
            self.value_texel, self.value_chart = np.zeros(0, np.int64), np.zeros(0, np.int32)
            return
        v, c_all = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
        xy_all = np.array([(r[2], r[3]) for r in rows], float)
        di, dj = np.meshgrid(np.arange(-3, 4), np.arange(-3, 4))
        found, texel = np.zeros(len(rows), bool), np.zeros(len(rows), np.int64)
        for lo in range(0, len(rows), VALUE_BATCH):  # (rows, 49) temporaries: 0.4 GB at once
            sl = slice(lo, lo + VALUE_BATCH)
            xy, c = xy_all[sl], c_all[sl]
            ii = np.floor(xy[:, :1]).astype(np.int64) + di.reshape(1, -1)
            jj = np.floor(xy[:, 1:]).astype(np.int64) + dj.reshape(1, -1)
            ok = (ii >= 0) & (ii < self.w) & (jj >= 0) & (jj < self.h)
            hit = ok & (
                self.chart_of[np.clip(jj, 0, self.h - 1), np.clip(ii, 0, self.w - 1)] == c[:, None]
            )
            d = (ii + 0.5 - xy[:, :1]) ** 2 + (jj + 0.5 - xy[:, 1:]) ** 2
            flat = jj * self.w + ii
            # nearest, ties to the lower texel index: order by distance, then index
            rank = np.where(hit, d, np.inf)
            best = np.lexsort((np.where(hit, flat, np.iinfo(np.int64).max), rank), axis=1)[:, 0]
            found[sl] = hit[np.arange(len(xy)), best]
            texel[sl] = flat[np.arange(len(xy)), best]
        c = c_all
        for k in range(len(rows)):
            entries = self.vertex_value.setdefault(int(v[k]), [])
            if found[k]:
                entries.append((int(texel[k]), int(c[k])))
        # the same as CSR arrays for the native gap walk: each vertex's entries in the rows' order
        order = np.argsort(v[found], kind="stable")
        self.value_texel = texel[found][order]
        self.value_chart = c[found][order].astype(np.int32)
        vs = v[found][order].astype(np.int64)
        self.value_v, first = np.unique(vs, return_index=True)
        self.value_at = np.r_[first, len(vs)].astype(np.int64)

    def _frame_into(self, chart: int, other: int, v: int, prefer: list[int]) -> int:
        """The frame code from ``other`` into ``chart`` through a seam edge at vertex v (one of the
        pairs ``prefer`` if it joins them), -1 if none."""
        if other == chart:
            return -1
        at = self.pairs_at.get(v, ())
        for k in [k for k in prefer if k in at] + list(at):
            c0, c1 = self.chart_list[k]
            if (c0, c1) == (chart, other):
                return 2 * int(k) + 1
            if (c0, c1) == (other, chart):
                return 2 * int(k)
        return -1

    def _centre(self, texel: int) -> tuple[float, float]:
        return (texel % self.w + 0.5, texel // self.w + 0.5)

    def _walk(self, inst: int, end: int):
        """Along the chart's border from this instance end: per seam vertex, ((3D id, position),
        the next instance end there or None), at most once round every instance."""
        cur, cur_end = inst, end
        for _ in range(4 * len(self.pairs) + 4):
            k, s = cur >> 1, cur & 1
            sg = self.seg_list[k][s]
            nxt = self._next(cur, cur_end)
            yield (self.vert_list[k][cur_end], (sg[2 * cur_end], sg[2 * cur_end + 1])), nxt
            if nxt is None:
                return
            cur, cur_end = nxt[0], 1 - nxt[1]

    def _associated(self, along: list[int]) -> set[int]:
        """The texels associated with any of these instances."""
        out: set[int] = set()
        for a in along:
            out.update(self.assoc.get(a, ()))
        return out

    def _seam_vertices(self, chart: int, border: list, along: list[int]) -> list:
        """Ring entries of a gap's seam vertices, each texel turned into ``chart``'s frame through the
        gap's own seam edges where one joins its chart."""
        prefer = [a >> 1 for a in along]
        return [
            (pos, [(t, 1.0, self._frame_into(chart, c, v, prefer)) for t, c in self._value(v)])
            for v, pos in border
        ]

    def gaps(self) -> None:
        """Every gap from one cap to the next along a chart's border, its path back through the chart's
        texels and its polygon, natively (gap_polygons: what this walk did in Python, the same
        polygons in the same order). The path runs through 4-adjacent associated texels away from its
        own strips' texels; else, where the border's texels are only 8-connected or joined through a
        strip's, through any associated ones, 4- then 8-adjacent; else, where a seam vertex is closer
        to a texel row than the row's texels, around it through any texel of the chart nearby."""
        if not self.vertex_value:
            self._values()
        xy, vlen, ve, rec, piece_at, pieces, failed = _native.gap_polygons(
            np.ascontiguousarray(self.seg, np.float64), np.ascontiguousarray(self.pairs.vertices, np.int64),
            np.ascontiguousarray(self.pair_charts, np.int32), self.kind, self.tu, self.pq, self.own_at,
            self.own_texels, self.assoc.at, self.assoc.texel, self.value_v, self.value_at,
            self.value_texel, self.value_chart, np.ascontiguousarray(self.chart, np.int32),
        )  # fmt: skip
        self.failed += failed
        v_base, e_base = len(self.vlen), len(self.ve) // 3
        self.vx.frombytes(xy.tobytes())
        self.vlen.frombytes(vlen.tobytes())
        self.ve.frombytes(ve.tobytes())
        rec = rec + np.array([0, v_base, 0, e_base, 0, 0])
        pieces, piece_at = pieces.tolist(), piece_at.tolist()
        for g, (chart, v0, m, e0, rows, n) in enumerate(rec.tolist()):
            self.pending.append(
                (chart, (v0, m, e0, rows), n, pieces[piece_at[g] : piece_at[g + 1]])
            )

    def loop(self, inst: int, seen_inst: set) -> None:
        """A chart whose border is seam edges without shared triangles all round: one gap."""
        chart = self.chart_list[inst >> 1][inst & 1]
        along, border = [inst], []
        for point, nxt in self._walk(inst, 1):
            border.append(point)
            if nxt is None:
                return
            j, _ = nxt
            if self.state[j] != (None, None):
                return
            if j == inst:
                break
            along.append(j)
        else:
            return
        seen_inst.update(along)
        ring = self._seam_vertices(chart, border, along)
        texels = self._associated(along)
        pieces = [_piece(a >> 1, 2, a & 1) for a in along]
        extra = [(self._centre(t), [(t, 1.0, -1)]) for t in sorted(texels)]
        self.loops.setdefault(chart, []).append((ring, extra, pieces))

    def close_loops(self) -> None:
        """The border loops of each chart become one gap: the loop that holds the chart's texels, less
        the loops around its holes. A chart without exactly one such loop is left to the fallback."""
        for chart, loops in sorted(self.loops.items()):
            outer, holes = [], []
            for ring, extra, pieces in loops:
                xy = [(float(p[0]), float(p[1])) for p, _ in ring]
                inside = sum(_strictly_inside((float(p[0]), float(p[1])), xy) for p, _ in extra)
                # a chart that covers no texel centre is its loop, valued by its seam vertices alone
                (outer if not extra or 2 * inside > len(extra) else holes).append(
                    (xy, ring, extra, pieces)
                )
            if not outer:  # only loops around holes (the outer border has shared triangles): each
                for hole in holes:  # fills the hull of its texels, less the hole
                    found = self._with_holes(None, [hole])
                    if found is None:
                        self.failed += 1
                    else:
                        self.candidates.append((chart, self._keep(found[0]), *found[1:]))
                continue
            if len(outer) != 1:
                self.failed += len(loops)
                continue
            if not holes:
                _, ring, extra, pieces = outer[0]
                self._polygon(chart, ring, extra, pieces)
                continue
            found = self._with_holes(outer[0], holes)
            if found is None:
                self.failed += len(loops)
            else:
                self.candidates.append((chart, self._keep(found[0]), *found[1:]))

    def _with_holes(self, outer, holes):
        """(points, triangles, pieces) of a border loop with hole loops inside it, or None; without
        the border loop (None), the convex hull of the holes' texels less the holes."""
        import triangle  # deferred: 0.2 s of start-up, only when a map is built

        rings = ([outer] if outer else []) + holes
        clean, segs, marks = [], [], []
        for _, ring, _, _ in rings:
            base = len(clean)
            clean += [((float(p[0]), float(p[1])), e) for p, e in ring]
            segs += [(base + i, base + (i + 1) % len(ring)) for i in range(len(ring))]
        for xy, *_ in holes:  # a point just inside each hole, beside the middle of one of its edges
            mark = None
            for k in range(len(xy)):
                a, b = xy[k], xy[(k + 1) % len(xy)]
                mx, my, nx, ny = (a[0] + b[0]) / 2, (a[1] + b[1]) / 2, a[1] - b[1], b[0] - a[0]
                norm = max(np.hypot(nx, ny), 1e-300)
                for sgn in (1e-3, -1e-3):
                    q = (mx + sgn * nx / norm, my + sgn * ny / norm)
                    if _strictly_inside(q, xy):
                        mark = q
                        break
                if mark:
                    break
            if mark is None:
                return None
            marks.append(mark)
        for p, e in outer[2] if outer else [x for h in holes for x in h[2]]:
            q = (float(p[0]), float(p[1]))
            if outer and not _strictly_inside(q, outer[0]):
                continue
            if not any(_strictly_inside(q, h[0]) for h in holes):
                clean.append((q, e))
        pts = np.array([p for p, _ in clean])
        if repeats(pts):
            return None  # triangle can crash on repeated points
        try:
            out = triangle.triangulate(
                {"vertices": pts, "segments": np.array(segs), "holes": np.array(marks)},
                "pQ" if outer else "pcQ",
            )
        except Exception:  # noqa: BLE001 - degenerate input
            return None
        tri = out.get("triangles")
        if tri is None or not len(tri) or len(out["vertices"]) != len(pts):
            return None
        return clean, np.asarray(tri, np.int64), [p for r in rings for p in r[3]]

    def _polygon(self, chart: int, ring: list, extra: list, pieces: list) -> None:
        """Keeps a gap's polygon (``ring``, with ``extra`` points inside it) for triangulation;
        ``pieces``: the seam pieces (``_piece``) it covers along its seam edges."""
        clean = []
        for pos, ent in ring:  # drop repeated points (a crossing exactly at a seam vertex)
            if not ent:
                self.failed += 1
                return
            pos = (float(pos[0]), float(pos[1]))
            if (
                clean
                and abs(clean[-1][0][0] - pos[0]) <= 1e-9
                and abs(clean[-1][0][1] - pos[1]) <= 1e-9
            ):
                continue
            clean.append((pos, ent))
        if (
            len(clean) > 1
            and max(abs(clean[0][0][0] - clean[-1][0][0]), abs(clean[0][0][1] - clean[-1][0][1]))
            <= 1e-9
        ):
            clean.pop()
        if len(clean) < 3:
            self.failed += 1
            return
        n = len(clean)
        ring_xy = [q for q, _ in clean]
        xs, ys = zip(*ring_xy, strict=True)
        x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
        for pos, ent in extra:
            pos = (float(pos[0]), float(pos[1]))
            if x0 < pos[0] < x1 and y0 < pos[1] < y1 and _strictly_inside(pos, ring_xy):
                clean.append((pos, ent))
        self.pending.append((chart, self._keep(clean), n, pieces))

    def _keep(self, clean: list) -> tuple[int, int, int, int]:
        """Stores a polygon's (position, entries) vertices; (first vertex, vertices, first entry
        row, rows) of it in the flat arrays."""
        v0, e0 = len(self.vlen), len(self.ve) // 3
        self.vx.extend([c for p, _ in clean for c in p])
        self.vlen.extend([len(ent) for _, ent in clean])
        self.ve.extend([x for _, ent in clean for row in ent for x in row])
        return v0, len(clean), e0, len(self.ve) // 3 - e0

    def _xy(self, v0: int, m: int) -> np.ndarray:
        """(m, 2) positions of the stored vertices v0 .. v0 + m."""
        return np.frombuffer(self.vx, np.float64)[2 * v0 : 2 * (v0 + m)].reshape(-1, 2).copy()

    def _triangulate_all(self) -> None:
        """All kept polygons in one ``triangle`` call; a polygon that call does not triangulate on its
        own (it crosses itself or another, or repeats another's point) is triangulated alone."""
        if not self.pending:
            return
        sizes = np.array([c[1][1] for c in self.pending], np.int64)
        ring_n = np.array([c[2] for c in self.pending], np.int64)
        v0 = np.array([c[1][0] for c in self.pending], np.int64)
        pts_a = np.frombuffer(self.vx, np.float64).reshape(-1, 2)[ranges(v0, v0 + sizes)]
        owner = np.repeat(np.arange(len(self.pending)), sizes)
        first = np.cumsum(sizes) - sizes  # each polygon's ring: segments i -> i + 1, closed
        i = ranges(0, ring_n)
        n = np.repeat(ring_n, ring_n)
        start = np.repeat(first, ring_n)
        segs = np.stack([start + i, start + (i + 1) % n], 1)
        bad = np.zeros(len(self.pending), bool)
        # a point two polygons share goes alone (triangle can crash on repeated points)
        order = np.lexsort((pts_a[:, 1], pts_a[:, 0]))
        same = (pts_a[order[1:]] == pts_a[order[:-1]]).all(axis=1)
        bad[owner[order[1:][same]]] = True
        bad[owner[order[:-1][same]]] = True
        keep = ~bad[owner]
        index = np.cumsum(keep) - 1
        segs = index[segs[keep[segs[:, 0]]]]
        pts_a, owner, kept = pts_a[keep], owner[keep], np.flatnonzero(keep)
        # the points two polygons share are left out above: distinct
        tri = _cdt(pts_a, segs, distinct=True) if len(pts_a) >= 3 else None
        if tri is None:
            bad[:] = True
            tri, o = np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
        else:
            tri, extra_pts = tri
            if len(extra_pts):  # Steiner points: the polygons around them
                lo = np.full((len(self.pending), 2), np.inf)
                hi = np.full((len(self.pending), 2), -np.inf)
                np.minimum.at(lo, owner, pts_a)
                np.maximum.at(hi, owner, pts_a)
                for q in extra_pts:
                    bad |= ((lo - 1e-6 <= q) & (q <= hi + 1e-6)).all(axis=1)
                tri = tri[(tri < len(pts_a)).all(axis=1)]
            o = owner[tri]
            mixed = (o[:, 0] != o[:, 1]) | (o[:, 1] != o[:, 2])
            bad[o[mixed].ravel()] = True
            tri, o = tri[~mixed], o[~mixed, 0]
        order = np.argsort(o, kind="stable")
        tri, o = kept[tri[order]], o[order]  # back to the numbering of all the points
        at = np.searchsorted(o, np.arange(len(self.pending) + 1))
        base = np.r_[first, sizes.sum()]
        # a polygon must use every vertex of its ring
        used = np.zeros(int(base[-1]), bool)
        used[tri.reshape(-1)] = True
        ring = start + i
        ring_owner = np.repeat(np.arange(len(self.pending)), ring_n)
        bad |= np.bincount(ring_owner[~used[ring]], minlength=len(self.pending)) > 0
        bad = (bad | (at[1:] == at[:-1])).tolist()
        at, base = at.tolist(), base.tolist()
        for idx, (chart, kept_at, n, pieces) in enumerate(self.pending):
            if not bad[idx]:
                self.candidates.append(
                    (chart, kept_at, tri[at[idx] : at[idx + 1]] - base[idx], pieces)
                )
                continue
            one = _cdt(
                self._xy(kept_at[0], kept_at[1]),
                np.stack([np.arange(n), (np.arange(n) + 1) % n], 1),
            )
            if one is None or len(one[1]):
                self.failed += 1  # the polygon crosses itself: left to the sampler's fallback
            else:
                self.candidates.append((chart, kept_at, one[0], pieces))
        self.pending = []

    def result(self) -> NonShared:
        """The candidates whose every seam piece the twin chart's gaps also cover: a gap one chart
        could not triangulate makes its twins fall back too, so both sides agree along the seam."""
        self._triangulate_all()
        alive = self.candidates
        # every candidate's pieces flat (owner: its candidate), dropped round by round until each
        # live candidate's pieces all have their twins among the live ones' (sets of Python ints
        # were 0.7 s of CPU at 4096²)
        n_pieces = np.array([len(c[3]) for c in alive], np.int64)
        piece = np.fromiter(chain.from_iterable(c[3] for c in alive), np.int64, int(n_pieces.sum()))
        owner = np.repeat(np.arange(len(alive)), n_pieces)
        live = np.ones(len(alive), bool)
        while True:
            on = live[owner]
            lost = on & ~np.isin(piece ^ 1, piece[on])
            if not lost.any():
                break
            dead = unique_sorted(owner[lost])
            self.failed += len(dead)
            live[dead] = False
        alive = [c for c, keep in zip(alive, live.tolist(), strict=True) if keep]
        if not alive:
            return NonShared()
        rec = np.array([c[1] for c in alive], np.int64).reshape(-1, 4)  # v0, m, e0, rows
        base = np.cumsum(rec[:, 1]) - rec[:, 1]
        tris = [tri + b for (_, _, tri, _), b in zip(alive, base.tolist(), strict=True)]
        charts = np.repeat([c[0] for c in alive], [len(c[2]) for c in alive]).astype(np.int32)
        vi = ranges(rec[:, 0], rec[:, 0] + rec[:, 1])
        xy = np.frombuffer(self.vx, np.float64).reshape(-1, 2)[vi]
        lengths = np.frombuffer(self.vlen, np.int64)[vi]
        flat = np.frombuffer(self.ve, np.float64).reshape(-1, 3)[
            ranges(rec[:, 2], rec[:, 2] + rec[:, 3])
        ]  # texel, weight, frame
        total = np.repeat(
            np.bincount(np.repeat(np.arange(len(lengths)), lengths), flat[:, 1]), lengths
        )
        return NonShared(
            xy=xy, start=np.r_[0, np.cumsum(lengths)].astype(np.int32),
            texel=flat[:, 0].astype(np.int64), weight=flat[:, 1] / total, frame=flat[:, 2].astype(np.int32),
            tri=np.concatenate(tris).astype(np.int32), chart=charts,
        )  # fmt: skip


def build_nonshared(
    width,
    height,
    pairs,
    pair_charts,
    segments,
    chart,
    chart_of,
    assoc,
    shared,
    exclude,
) -> NonShared:
    """The gaps' triangles of an atlas. ``segments``: (E, 2, 4) seam instances in pixels; ``chart``,
    ``chart_of``: (H, W) chart ids of every / of the trustworthy texel centres (-1: none); ``assoc``:
    instance 2 * pair + side -> its associated trustworthy texels; ``shared``: pair -> Shared or None."""  # fmt: skip
    b = _Builder(
        width, height, pairs, pair_charts, segments, chart, chart_of, assoc, shared, exclude
    )
    b.gaps()
    looped: set = set()
    for inst in sorted(b.state):
        if b.state[inst] == (None, None) and inst not in looped:
            b.loop(inst, looped)
    b.close_loops()
    return b.result()
