"""Sewing the Seams (thesis 3.4) as a sampler: ``ContinuityMap`` filters textures of one atlas with
Algorithm 1 (bilinear inside charts, barycentric on sewing triangles in cells that reach outside a
chart: the nearest seam pair's shared triangles, then the non-shared triangulation at seam vertices,
in the native core), built from the asset or loaded from the sidecar files ``seams build`` writes
(``pipeline.seams.sidecar``).

Where no sewing triangle holds a point near a seam, the sampler reads the triangles at the nearest
point of the nearest seam instance: a point just off a chart's corner (the gap triangles there stop at
the chart's border; a float32 uv on a seam lands outside as often as inside) takes the value of the seam
point beside it, which the twin chart shares. Where none holds that point either (a gap the non-shared
triangulation could not fill), it returns the mean of both seam instances' values, each a bilinear lookup over its
own chart's texels only (no gutter is read); the mean is the same seen from either side, so the
filter stays continuous across the seam there too.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from pxr import Usd
from suture import _native
from suture.pipeline import ingest
from suture.pipeline.core.errors import InputError, UsageError
from suture.pipeline.core.images import read_image, read_texture
from suture.pipeline.core.layers import root_layer_path
from suture.pipeline.core.model import Asset, Mesh, TextureRef
from suture.pipeline.core.sampling import WRAP_MODES
from suture.pipeline.core.topology import chart_ids
from suture.pipeline.seams.pairs import SeamPairs
from suture.pipeline.seams.sidecar import read_sidecars, stored_map, table_meshes
from suture.pipeline.seams.table import SewingTable, build_table
from suture.pipeline.seams.travelers import TravelersMap
from suture.pipeline.seams.travelers import build as build_travelers
from suture.pipeline.seams.union import union_mesh
from suture.pipeline.seams.wrapping import (
    MARGIN,
    Padding,
    grown_mesh,
    into_unit,
    padding,
    placed_mesh,
)

BAND = 1.5  # pixels: the fallback applies this close to a seam instance
NO_PADDING = Padding()


def tangent_frames(pairs: SeamPairs) -> np.ndarray:
    """(E, 2, 2, 2): the orthogonal maps of tangent vectors from each instance's chart into its twin's
    (the rotation of Eq. 7 without its longitudinal scale; a mirrored twin also reflects)."""
    out = np.zeros((len(pairs), 2, 2, 2))
    for side, (sa, sb, da, db) in enumerate(
        ((pairs.a0, pairs.b0, pairs.a1, pairs.b1), (pairs.a1, pairs.b1, pairs.a0, pairs.b0))
    ):
        t0 = np.arctan2(*(sb - sa)[:, ::-1].T)
        t1 = np.arctan2(*(db - da)[:, ::-1].T)

        def rot(t):
            c, s = np.cos(t), np.sin(t)
            return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)

        flip = np.zeros((len(pairs), 2, 2))
        flip[:, 0, 0] = 1.0
        flip[:, 1, 1] = np.where(pairs.mirrored, -1.0, 1.0)
        out[:, side] = rot(t1) @ flip @ rot(-t0)
    return out


def textured_mesh(
    asset: Asset, path, mesh: str | None, uv_set: str, texture: str | None = None
) -> tuple[Mesh, TextureRef]:
    """The mesh named ``mesh`` (prim path or name; optional when one mesh has a base-colour texture on
    ``uv_set``, or when ``texture``, a file name, is given: then the first mesh reading it) and its
    base-colour texture reference."""
    textured = asset.base_color_meshes(uv_set)
    if mesh is not None:
        textured = [(m, r) for m, r in textured if m.path == mesh or m.name == mesh]
    if texture is not None:
        name = Path(texture).name
        textured = [(m, r) for m, r in textured if asset.textures[r.texture].name == name]
        textured = textured[:1]
    if not textured:
        what = f" reading texture {Path(texture).name}" if texture is not None else ""
        raise InputError(
            f"no textured mesh{' ' + mesh if mesh else ''}{what} with UV set '{uv_set}'", path
        )
    if len(textured) > 1:
        raise UsageError(
            f"several textured meshes; name one of: {', '.join(m.path or m.name for m, _ in textured)}",
            path,
        )
    return textured[0]


class ContinuityMap:
    """A continuous filter of textures on one mesh's atlas (width x height texels).

    ``padding``: charts lying beyond a clamp-to-edge edge are sewn on the texture grown by that many
    texels (``wrapping.Padding``); ``table`` is then the grown texture's, while ``pairs``, ``inside``
    and the sampled points are the texture's own."""

    def __init__(
        self,
        mesh: Mesh | None,
        width: int,
        height: int,
        uv_set: str = "st",
        table: SewingTable | None = None,
        padding: Padding = NO_PADDING,
    ) -> None:
        self._mesh, self._uv_set = mesh, uv_set
        self.width, self.height = width, height
        self.padding = padding
        gw, gh = padding.size(width, height)
        if table is None:
            table = build_table(grown_mesh(mesh, uv_set, padding, width, height), gw, gh, uv_set)
        self.table = table
        self.pairs: SeamPairs = self.table.pairs
        self.inside = self.table.inside
        if padding:  # the seam pairs and the covered texels of the texture itself
            back = lambda uv: padding.from_grown(uv, width, height)  # noqa: E731
            pr = self.table.pairs
            self.pairs = dataclasses.replace(
                pr, a0=back(pr.a0), b0=back(pr.b0), a1=back(pr.a1), b1=back(pr.b1)
            )
            self.inside = self.table.inside[
                padding.top : padding.top + height, padding.left : padding.left + width
            ]
        self.scale = np.array([width, height], float)
        self._native_table = self._pack()

    @property
    def uv_set(self) -> str:
        """The UV set the map was built on (its texture is sampled through it)."""
        return self._uv_set

    @property
    def mesh(self) -> Mesh | None:
        """The mesh whose atlas this is (None for a map read from sidecars alone)."""
        return self._mesh

    def _pack(self, cell_count: np.ndarray | None = None) -> _native.SewingTable:
        """The native sampler's table: its bounds checked once, the arrays read in place (so not to be
        written while it exists); ``cell_count`` replaces the cells' list lengths (zeros: no cell
        lists, plain bilinear everywhere)."""
        t = self.table
        ns = t.nonshared
        fwd, back = t.matrices
        return _native.SewingTable(
            t.width,
            t.height,
            np.ascontiguousarray(t.cell_start, np.int32),
            np.ascontiguousarray(t.cell_count if cell_count is None else cell_count, np.int32),
            np.ascontiguousarray(t.quadrants, np.uint8),
            np.ascontiguousarray(t.entries, np.int32),
            np.ascontiguousarray(t.positions(), np.float64),
            np.ascontiguousarray(t.tri_vertex, np.int64),
            np.ascontiguousarray(t.tri_pair, np.int32),
            np.ascontiguousarray(np.stack([fwd[:, :2], back[:, :2]], 1), np.float64),
            np.ascontiguousarray(t.segments(), np.float64),
            np.ascontiguousarray(tangent_frames(self.pairs), np.float64),
            np.ascontiguousarray(t.chart, np.int32),
            np.ascontiguousarray(t.pair_charts, np.int32),
            BAND,
            np.ascontiguousarray(ns.xy[ns.tri].reshape(-1, 3, 2), np.float64),
            np.ascontiguousarray(ns.tri, np.int32),
            np.ascontiguousarray(ns.start, np.int32),
            np.ascontiguousarray(ns.texel, np.int64),
            np.ascontiguousarray(ns.weight, np.float64),
            np.ascontiguousarray(ns.frame, np.int32),
        )

    texture: np.ndarray | None = None
    wrap: tuple[str, str] = ("repeat", "repeat")
    source: Path | None = None  # the sidecar table it was read from, if any
    mesh_path: str = ""  # the mesh it belongs to (set by load)

    @classmethod
    def load(
        cls,
        path,
        mesh: str | None = None,
        uv_set: str = "st",
        texture: str | None = None,
        read: ingest.ReadOptions = ingest.ReadOptions(),
    ) -> ContinuityMap:
        """The continuity map of a textured mesh of an asset (a prim path; optional with one textured
        mesh), or of a texture (``texture``, a file name: the map of every mesh reading it).

        An asset folder whose mesh carries ``SutureContinuityMapAPI`` (``suture seams build``) is read
        from its sidecar files (a texture several meshes read has one map for all of them); otherwise
        the map is built from the geometry and base-colour texture (with ``texture``, of all the
        meshes reading it). ``read``: how the asset's layers and textures are read.
        """
        asset = ingest.load(path, read)
        m, ref = textured_mesh(asset, path, mesh, uv_set, texture)
        mesh_path = m.path or m.name
        wrap = (ref.sampler.wrap_s, ref.sampler.wrap_t)
        stored = None
        if m.path and Path(path).suffix.lower() in (".usda", ".usdc", ".usd", ""):
            stored = stored_map(root_layer_path(path), m.path, read.allow_external)
            if stored is not None and stored.uv_set != uv_set:
                stored = None  # a map of another UV set (e.g. the mirror fix's st_bijective)
        sharing = [
            x for x, r in asset.base_color_meshes(uv_set)
            if r.texture == ref.texture and (r.sampler.wrap_s, r.sampler.wrap_t) == wrap
        ]  # fmt: skip
        if stored is not None:  # the meshes a shared stored map covers, in the order it was built
            members = table_meshes(stored.table)
            by_path = {x.path: x for x in sharing}
            if members and all(p in by_path for p in members):
                m = union_mesh([by_path[p] for p in members], uv_set, "shared")
        elif texture is not None and len(sharing) > 1:
            m = union_mesh(sharing, uv_set, "shared")
        n_charts, labels = chart_ids(m, m.uv_sets[uv_set])
        m, how = placed_mesh(m, uv_set, labels, n_charts, wrap)  # charts out of 0..1 where read
        own = stored is not None and stored.texture is not None
        if own and stored.texture.name != asset.textures[ref.texture].name:
            img = read_image(stored.texture)  # the map's own texture (the mirror fix writes one)
        else:
            img = read_texture(asset.textures[ref.texture])
        if stored is not None:
            cmap = cls._from_sidecars(stored.table, m, uv_set)
            cmap._mip_tables = stored.mip_tables
        else:
            w, h = img.shape[1], img.shape[0]
            cmap = cls(m, w, h, uv_set, padding=padding(how.clamped, w, h))
        cmap.texture = img
        cmap.mesh_path = mesh_path
        cmap.wrap = wrap
        return cmap

    @classmethod
    def stored(
        cls,
        stage: Usd.Stage,
        mesh_path: str,
        uv_set: str = "st",
        mesh: Mesh | None = None,
        allow_external: bool = False,
    ) -> ContinuityMap | None:
        """The map an open asset stores for the mesh at ``mesh_path`` on ``uv_set``, read from its
        sidecars (enough to sample; without ``mesh``, the Traveler's Map of another border width
        cannot be rebuilt), or None; sidecars outside the asset's folder only with
        ``allow_external``."""
        info = stored_map(stage, mesh_path, allow_external)
        if info is None or info.uv_set != uv_set:
            return None
        cmap = cls._from_sidecars(info.table, mesh, uv_set)
        cmap.mesh_path = mesh_path
        return cmap

    @classmethod
    def _from_sidecars(cls, table_path: Path, mesh: Mesh | None, uv_set: str) -> ContinuityMap:
        table, travelers, doc = read_sidecars(table_path)
        pad = Padding(*doc.get("padding", (0, 0, 0, 0)))
        w, h = table.width - pad.left - pad.right, table.height - pad.top - pad.bottom
        if w < 1 or h < 1:
            raise InputError("continuity map table: padding exceeds its resolution", table_path)
        cmap = cls(mesh, w, h, uv_set, table=table, padding=pad)
        cmap._travelers = None if pad else travelers  # a grown map's is the grown texture's
        cmap.source = Path(table_path)
        return cmap

    def travelers(self, border: int = 2) -> TravelersMap:
        """The Traveler's Map of this atlas (built once per border width)."""
        if getattr(self, "_travelers", None) is None or self._travelers.border != border:
            if self._mesh is None:
                raise UsageError("no Traveler's Map: the map was loaded without its mesh")
            self._travelers = build_travelers(
                self._mesh, self.width, self.height, self._uv_set, border
            )
        return self._travelers

    def travel(self, uv: np.ndarray, direction: np.ndarray | None = None):
        """Points (and directions) that left a chart, mapped onto the twin chart through the Traveler's Map."""
        out, d, _ = self.travelers().travel(uv, direction)
        return out, d

    def level(self, k: int) -> ContinuityMap:
        """The continuity map of mip level ``k`` (3.5): read from the stored mip tables when the asset
        has them, else built from the mesh at (W >> k, H >> k)."""
        if k == 0:
            return self
        cache = self.__dict__.setdefault("_levels", {})
        if k not in cache:
            stored = self.__dict__.get("_mip_tables")
            if stored and k < len(stored):
                level = ContinuityMap._from_sidecars(stored[k], self._mesh, self._uv_set)
            else:
                if self._mesh is None:
                    raise UsageError(
                        f"no mip level {k}: the map was loaded without its mesh or mip tables"
                    )
                lw, lh = max(1, self.width >> k), max(1, self.height >> k)
                p = self.padding  # grown as much at this level, with the margin to spare
                grow = [
                    -(-x // (1 << k)) + (MARGIN if x else 0)
                    for x in (p.left, p.top, p.right, p.bottom)
                ]
                level = ContinuityMap(self._mesh, lw, lh, self._uv_set, padding=Padding(*grow))
            level.wrap = self.wrap
            cache[k] = level
        return cache[k]

    def sample_lod(
        self, uv: np.ndarray, lod, texture=None, wrap=None, tangent: bool = False
    ) -> np.ndarray:
        """Seamless mip-mapped filtering (3.5): ``sample`` at the two mip levels around ``lod`` (a number
        or one per point; level k is the texture box-filtered k times, W >> k texels wide) and
        interpolated between them."""
        if texture is None:
            texture = self.texture
        elif not isinstance(texture, np.ndarray):
            texture = read_image(texture)
        uv = np.asarray(uv, float).reshape(-1, 2)
        lod = np.broadcast_to(np.asarray(lod, float), (len(uv),))
        top = max(0, min(int(np.floor(lod.max())) + 1, _max_level(self.width, self.height)))
        chain = _mip_chain(texture, top)
        lo = np.clip(np.floor(lod).astype(int), 0, top)
        frac = np.where(lo >= top, 0.0, np.clip(lod - lo, 0.0, 1.0))
        out = np.zeros((len(uv), chain[0].shape[2] if chain[0].ndim == 3 else 1), np.float64)
        for k in np.unique(np.concatenate([lo, np.minimum(lo + 1, top)])):
            for sel, weight in (
                (lo == k, 1.0 - frac),
                ((np.minimum(lo + 1, top) == k) & (lo < k), frac),
            ):
                if sel.any():
                    v = self.level(int(k)).sample(uv[sel], chain[k], wrap, tangent)
                    out[sel] += weight[sel, None] * v
        return out.astype(np.float32)

    def filters(self, uv: np.ndarray) -> np.ndarray:
        """(N,) uint8: how ``sample`` filters each point: 0 bilinear, 1 the shared triangulation of its
        nearest seam pair (or, off the seam, another of its chart's), 2 the non-shared triangulation, 3 the mean of both seam instances (no sewing
        triangle holds the point or its nearest seam point), 4 bilinear in a cell that lists seams (no
        triangle holds the point and no seam is within the fallback's reach), 5 the sewing triangles at
        the point of the nearest seam instance nearest it (none holds the point itself: just off a
        chart's corner, outside the gap triangles there)."""
        tex = np.zeros((self.table.height, self.table.width, 1), np.float32)
        uv = np.ascontiguousarray(into_unit(np.asarray(uv, float).reshape(-1, 2), self.wrap))
        return _native.sew_sample(
            tex, 0, 0, self._native_table, uv, explain=True, **self._origin()
        )[1]

    def _origin(self) -> dict:
        """Where the texture lies on the table's grid, for the native sampler (a grown grid only)."""
        p = self.padding
        if not p:
            return {}
        return {"left": p.left, "top": p.top, "own_width": self.width, "own_height": self.height}

    def sample(self, uv: np.ndarray, texture=None, wrap=None, tangent: bool = False) -> np.ndarray:
        """(N, C) filtered values (Algorithm 1), float32: sewing triangles near seams, bilinear elsewhere.

        ``texture``: an array (rows from the top) or an image path of the same atlas; by default the
        asset's base colour. ``tangent``: the texture holds tangent-space vectors (xy stored as
        (v + 1) / 2), and values fetched across a seam are rotated into the sampled chart's frame.
        """
        if texture is None:
            if self.texture is None:
                raise UsageError("no texture: pass one, or use ContinuityMap.load")
            texture = self.texture
        elif not isinstance(texture, np.ndarray):
            texture = read_image(texture)
        if texture.shape[:2] != (self.height, self.width):
            raise UsageError(
                f"texture is {texture.shape[1]}x{texture.shape[0]}, the continuity map {self.width}x{self.height}"
            )
        wrap = wrap or self.wrap
        tex = texture if texture.ndim == 3 else texture[..., None]
        # a point outside 0..1 on a repeat or mirror axis is read where the sampler wraps it, where
        # seams build placed the charts that rely on wrapping
        uv = np.ascontiguousarray(into_unit(np.asarray(uv, float).reshape(-1, 2), wrap))
        return _native.sew_sample(
            np.ascontiguousarray(self.padding.grow(tex), np.float32),
            WRAP_MODES.get(wrap[0], 0),
            WRAP_MODES.get(wrap[1], 0),
            self._native_table,
            uv,
            tangent,
            **self._origin(),
        )


def _max_level(width: int, height: int) -> int:
    """The last mip level ``seams build --mips`` makes (sides halve while both stay >= 8)."""
    k = 0
    while min(width >> (k + 1), height >> (k + 1)) >= 8:
        k += 1
    return k


def _mip_chain(texture: np.ndarray, levels: int) -> list[np.ndarray]:
    """Level 0 and ``levels`` 2x2 box-filtered halvings (odd rows/columns dropped, W >> k wide)."""
    chain = [np.ascontiguousarray(texture, np.float32)]
    for _ in range(levels):
        t = chain[-1]
        h, w = (t.shape[0] // 2) * 2, (t.shape[1] // 2) * 2
        t = t[:h, :w]
        chain.append(
            np.ascontiguousarray(
                0.25 * (t[0::2, 0::2] + t[1::2, 0::2] + t[0::2, 1::2] + t[1::2, 1::2])
            )
        )
    return chain
