"""suture rules: what suture's stages write is there when asked for and still true: continuity maps
(present, current, seamless), cluster ids, cage binding weights."""

from __future__ import annotations

import numpy as np
from pxr import UsdGeom
from suture.pipeline import seams
from suture.pipeline.core.errors import InputError, UsageError
from suture.pipeline.core.images import read_texture
from suture.pipeline.core.model import Texture
from suture.pipeline.core.sampling import bilinear
from suture.pipeline.validate.findings import Change, Issue
from suture.pipeline.validate.memo import digest, remembered
from suture.pipeline.validate.registry import rule

MAP_API = "SutureContinuityMapAPI"


def _textured(s):
    """(mesh, base-colour texture reference) of the asset's meshes textured through st."""
    return s.asset.base_color_meshes("st", read_through=True)


def _prim(s, mesh):
    return s.stage.GetPrimAtPath(mesh.path) if mesh.path else None


def _has_map(s, mesh) -> bool:
    prim = _prim(s, mesh)
    return bool(prim) and MAP_API in prim.GetAppliedSchemas()


def _rebuild_fixer(s, findings):
    """Rebuilds the asset's continuity maps (``seams build``, with the options the stored maps were
    built with) into the fix layer and a folder beside it."""
    meshes = sorted({f.location for f in findings})
    prims = [p for p in (s.stage.GetPrimAtPath(m) for m in meshes) if p]
    stored = [p for p in prims if MAP_API in p.GetAppliedSchemas()]
    first = stored[0] if stored else None

    def attr(name, default):
        v = first.GetAttribute(f"suture:continuity:{name}").Get() if first else None
        return default if v is None else v

    options = {
        "border": int(attr("border", 2)),
        "mips": bool(attr("mipTables", [])),
        "mirror_fix": attr("uvSet", "st") == "st_bijective",
        "force": True,
    }
    what = ", ".join(meshes)
    return [(Change(findings[0].rule, what, f"continuity maps rebuilt ({'mips, ' if options['mips'] else ''}border {options['border']})"),
             lambda fix: fix.rebuild_continuity_maps(options))]  # fmt: skip


def _seam_pairs(mesh, uv_set: str = "st"):
    """``seams.seam_pairs`` of one of the mesh's UV sets (``memo``: the triangles, the UV set and
    the point count are all it reads)."""
    uv = mesh.uv_sets[uv_set]
    key = digest(mesh.triangles, uv.indices, uv.values, np.array(len(mesh.points)))
    return remembered("seam-pairs", key, lambda: seams.seam_pairs(mesh, uv_set))


def _usd_with_asset(s) -> bool:
    return s.stage is not None and s.asset is not None


@rule("suture/continuity-map-present", "error",
      "every mesh textured on st with seams has a continuity map (suture seams build); selected "
      "by the film and strict profiles", ("usd",), needs=_usd_with_asset, fixer=_rebuild_fixer,
      default=False)  # fmt: skip
def map_present(s):
    return [Issue("no continuity map (suture seams build)", m.path)
            for m, _ in _textured(s) if not _has_map(s, m) and len(_seam_pairs(m))]  # fmt: skip


@rule("suture/continuity-map-current", "error",
      "stored continuity maps are readable and were built from the mesh's current texture and UVs "
      "(the hashes their tables record)", ("usd",), needs=_usd_with_asset, fixer=_rebuild_fixer)  # fmt: skip
def map_current(s):
    out = []
    for m, ref in _textured(s):
        if not _has_map(s, m):
            continue
        info = seams.stored_map(s.stage, m.path, s.options.read.allow_external)
        if info is None or not info.table.is_file():
            out.append(Issue("the continuity map's table does not resolve", m.path, "missing"))
            continue
        try:
            sources = seams.table_sources(info.table)
        except InputError as e:  # StaleSidecar included
            out.append(Issue(f"unreadable continuity map: {e.problem}", m.path, "unreadable"))
            continue
        if sources is None:
            out.append(Issue("the continuity map records no source hashes (built by an older "
                             "suture): cannot tell whether it is current", m.path, "unknown", "warning"))  # fmt: skip
            continue
        uv_set = sources["uv_set"]
        if uv_set not in m.uv_sets:
            out.append(Issue(f"stale: UV set {uv_set} it was built from is gone", m.path, "stale"))
            continue
        if "unbaked" not in s.notes:  # a bake rebinds to its textures: the map is the artist's
            s.notes["unbaked"] = seams.unbaked(s.asset, s.file)
        now = seams.source_hashes(m, uv_set, s.notes["unbaked"].textures[ref.texture])
        # a map shared by the meshes reading one texture records each mesh's own UV hash
        was = {**sources, "uv_sha256": sources.get("meshes", {}).get(m.path, sources["uv_sha256"])}
        changed = [what for key, what in (("texture_sha256", "the texture"), ("uv_sha256", f"UV set {uv_set}"))
                   if now[key] != was[key]]  # fmt: skip
        if changed:
            out.append(
                Issue(
                    f"stale: {' and '.join(changed)} changed since the map was built",
                    m.path,
                    "stale",
                )
            )
    return out


def _seam_errors(s, mesh, ref, through_map: bool):
    """(per-sample differences, per-edge means) across the mesh's seams, or None without seams
    (or, through the map, when the UV set it serves is gone: continuity-map-current says so). A
    mirror fix's map serves its own UV set (st_bijective), whose seams it is measured on."""
    uv_set, tex = "st", s.asset.textures[ref.texture]
    if through_map:
        info = seams.stored_map(s.stage, mesh.path, s.options.read.allow_external)
        uv_set = info.uv_set if info is not None else "st"
        if uv_set not in mesh.uv_sets:
            return None
        if info is not None and info.texture is not None and info.texture.name != tex.name:
            tex = Texture(path=info.texture, name=info.texture.name)  # the mirror fix's texture
    pairs = _seam_pairs(mesh, uv_set)
    if not len(pairs):
        return None
    cache = s.notes.setdefault("textures", {})
    if tex.name not in cache:
        cache[tex.name] = read_texture(tex)
    img = cache[tex.name]
    h, w = img.shape[:2]
    wrap = (ref.sampler.wrap_s, ref.sampler.wrap_t)
    if through_map:
        cmap = seams.ContinuityMap.stored(
            s.stage, mesh.path, uv_set, allow_external=s.options.read.allow_external
        )
        sampler = lambda uv: cmap.sample(uv, img, wrap)  # noqa: E731
    else:
        sampler = lambda uv: bilinear(img, uv, wrap)  # noqa: E731
    d, per_edge = seams.edge_differences(sampler, pairs, w, h)
    s.notes.setdefault("seam-errors", {})[(mesh.path or mesh.name, through_map)] = (
        mesh,
        pairs,
        per_edge,
    )
    return d, per_edge


@rule("suture/seam-error-bilinear", "warning",
      "on textured meshes without a continuity map, the RMS cross-seam difference of plain bilinear "
      "filtering is below seam-bilinear-rms (8 on 0-255): above it seams show", needs=lambda s: s.asset is not None)  # fmt: skip
def seam_bilinear(s):
    limit = s.options.value("seam-bilinear-rms")
    out = []
    for m, ref in _textured(s):
        if s.stage is not None and _has_map(s, m):
            continue  # suture/seam-error-map measures what its renderer samples
        r = _seam_errors(s, m, ref, False)
        if r is not None:
            rep = seams.discontinuity_summary(*r)
            if rep["rms"] > limit:
                out.append(Issue(f"plain bilinear: RMS {rep['rms']:.3g}, max {rep['max']:.3g} across "
                                 f"{len(r[1])} seam edges (limit {limit:g})", m.path or m.name))  # fmt: skip
    return out


@rule("suture/seam-error-map", "error",
      "the largest cross-seam difference through a stored continuity map is below seam-map-max "
      "(0.5 on 0-255)", ("usd",), needs=_usd_with_asset)  # fmt: skip
def seam_map(s):
    limit = s.options.value("seam-map-max")
    out = []
    for m, ref in _textured(s):
        if not _has_map(s, m):
            continue
        try:
            r = _seam_errors(s, m, ref, True)
        except InputError:
            continue  # an unreadable map: suture/continuity-map-current says so
        if r is not None:
            rep = seams.discontinuity_summary(*r)
            if rep["max"] > limit:
                out.append(Issue(f"through the continuity map: max {rep['max']:.3g}, RMS {rep['rms']:.3g} "
                                 f"(limit {limit:g})", m.path))  # fmt: skip
    return out


@rule("suture/cluster-ids", "error",
      "cluster ids (primvars:suture:clusterId) are on every mesh when on any, uniform, one per "
      "face, and dense (0..count-1 all used)", ("usd",))  # fmt: skip
def cluster_ids(s):
    found = {}
    for m in s.meshes:
        prim = s.stage.GetPrimAtPath(m.path)
        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("suture:clusterId")
        found[m.path] = (prim, pv if pv and pv.HasValue() else None, len(m.counts))
    with_ids = {p: v for p, v in found.items() if v[1] is not None}
    if not with_ids:
        return []
    out = [
        Issue("no cluster ids, while other meshes have them", p)
        for p, v in found.items()
        if v[1] is None
    ]
    ids, count = [], None
    for path, (prim, pv, faces) in with_ids.items():
        values = np.asarray(pv.ComputeFlattened(), np.int64)
        if pv.GetInterpolation() != UsdGeom.Tokens.uniform:
            out.append(Issue(f"interpolation {pv.GetInterpolation()}, not uniform", path))
        elif len(values) != faces:
            out.append(Issue(f"{len(values)} cluster ids for {faces} faces", path))
        ids.append(values)
        c = prim.GetAttribute("suture:cluster:count").Get()
        count = c if c is not None else count
    ids = np.concatenate(ids)
    n = int(count) if count is not None else int(ids.max()) + 1 if len(ids) else 0
    outside = (ids < 0) | (ids >= n)
    if outside.any():
        out.append(Issue(f"{int(outside.sum())} ids outside 0..{n - 1}", "/"))
    unused = n - len(np.unique(ids[~outside]))
    if unused:
        out.append(Issue(f"not dense: {unused} of the ids 0..{n - 1} are not used", "/"))
    return out


def _bindings(s):
    if "cage-bindings" not in s.notes:
        try:
            s.notes["cage-bindings"] = s.tools.cage_bindings(s.stage)
        except UsageError:  # no binding
            s.notes["cage-bindings"] = ({}, [])
    return s.notes["cage-bindings"]


def _edges(mesh: UsdGeom.Mesh) -> np.ndarray:
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(), np.int64)
    idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), np.int64)
    starts = np.cumsum(counts) - counts
    face = np.repeat(np.arange(len(counts)), counts)
    nxt = starts[face] + (np.arange(len(idx)) - starts[face] + 1) % counts[face]
    e = np.sort(np.stack([idx, idx[nxt]], 1), axis=1)
    return np.unique(e[e[:, 0] != e[:, 1]], axis=0)


@rule("suture/cage-weights", "error",
      "cage binding weights sum to 1 at sampled points (partition of unity) and change across cage "
      "borders no faster than cage-jump (3) times the mesh's median edge", ("usd",),
      needs=lambda s: any("SutureCageBindingAPI" in p.GetAppliedSchemas() for p in s.stage.Traverse()))  # fmt: skip
def cage_weights(s):
    cages, bound = _bindings(s)
    tol, jump = s.options.value("cage-weight-sum"), s.options.value("cage-jump")
    n_samples = int(s.options.value("cage-samples"))
    rng = np.random.default_rng(0)
    out = []
    for prim, A, B, _faces, _rest, _b in bound:
        where = str(prim.GetPath())
        n = A.shape[0]
        rows = np.sort(rng.choice(n, min(n, n_samples), replace=False))
        err = np.abs(np.asarray(A[rows].sum(axis=1)).ravel() - 1.0)
        if (err > tol).any():
            out.append(Issue(f"{int((err > tol).sum())} of {len(rows)} sampled points' weights do "
                             f"not sum to 1 (off by up to {err.max():.3g})", where, "partition"))  # fmt: skip
        mesh = UsdGeom.Mesh(prim)
        e = _edges(mesh)
        if len(e) > n_samples:
            e = e[np.sort(rng.choice(len(e), n_samples, replace=False))]
        pts = np.asarray(mesh.GetPointsAttr().Get(), np.float64)
        mass = np.stack(
            [np.asarray(abs(A[:, ids]).sum(axis=1)).ravel() for ids in cages.values()], 1
        )
        dominant = mass.argmax(axis=1)
        change = np.asarray(abs(A[e[:, 0]] - A[e[:, 1]]).sum(axis=1)).ravel()
        if B.shape[1]:
            change += np.asarray(abs(B[e[:, 0]] - B[e[:, 1]]).sum(axis=1)).ravel()
        length = np.linalg.norm(pts[e[:, 0]] - pts[e[:, 1]], axis=1)
        rate = change / np.maximum(length, 1e-300)
        border = dominant[e[:, 0]] != dominant[e[:, 1]]
        median = float(np.median(rate)) if len(rate) else 0.0
        steep = border & (rate > jump * max(median, 1e-12))
        if steep.any():
            names = list(cages)
            a, b = e[steep][0]
            out.append(Issue(f"{int(steep.sum())} of {int(border.sum())} edges across cage borders "
                             f"change weights up to {rate[steep].max() / median:.3g}x faster than the median "
                             f"edge (first: points {a} and {b}, cages {names[dominant[a]]} and {names[dominant[b]]})",
                             where, "discontinuous"))  # fmt: skip
    return out
