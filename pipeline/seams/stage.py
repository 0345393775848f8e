"""``seams build`` on an asset folder: the continuity map of every textured mesh as sidecar files in
``ASSET_DIR/textures/`` and a ``seams.usda`` layer applying ``SutureContinuityMapAPI`` to the meshes."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import InputError, UsageError
from suture.pipeline.core.model import Asset, Mesh

LAYER = "seams.usda"
MIN_LEVEL_SIZE = 8  # texels: --mips stops before a side gets smaller


def textured_meshes(
    asset: Asset, uv_set: str, texture: str | None = None
) -> list[tuple[Mesh, int]]:
    """(mesh, texture index) of ``Asset.base_color_meshes``; ``texture`` (a file name or path) keeps
    those using that texture."""
    return [
        (m, ref.texture)
        for m, ref in asset.base_color_meshes(uv_set)
        if texture is None or asset.textures[ref.texture].name == Path(texture).name
    ]


def level_sizes(width: int, height: int, mips: bool) -> list[tuple[int, int]]:
    """Level 0, then halvings while both sides stay at least MIN_LEVEL_SIZE (3.5)."""
    sizes = [(width, height)]
    while mips and min(sizes[-1]) // 2 >= MIN_LEVEL_SIZE:
        w, h = sizes[-1]
        sizes.append((w // 2, h // 2))
    return sizes


def _base(texture_name: str, mesh: Mesh, level: int) -> str:
    stem = Path(texture_name).stem
    name = "".join(c if c.isalnum() or c in "-_" else "_" for c in (mesh.name or "mesh"))
    return f"{stem}.{name}" + (f".mip{level}" if level else "")


def build_asset(
    asset_dir: Path,
    uv_set: str = "st",
    texture: str | None = None,
    resolution: int | None = None,
    border: int = 2,
    mips: bool = False,
    force: bool = False,
    progress=None,
    mirror_fix: bool = False,
) -> dict:
    """Builds, writes and references the continuity maps; returns the report. ``progress(i, n, label)``
    is called before each map."""
    from suture.pipeline import ingest
    from suture.pipeline.core.images import texture_size
    from suture.pipeline.core.layers import TEXTURES, root_layer_path, write_stage_layer
    from suture.pipeline.core.topology import chart_ids
    from suture.pipeline.seams.overlap import overlapping_charts
    from suture.pipeline.seams.sidecar import VERSION, sidecar_names, write_sidecars
    from suture.pipeline.seams.table import build_table
    from suture.pipeline.seams.travelers import build as build_travelers

    root = root_layer_path(asset_dir)
    folder = root.parent / TEXTURES
    asset = ingest.load(root)
    meshes = textured_meshes(asset, uv_set, texture)
    if not meshes:
        what = f" using texture {Path(texture).name}" if texture else ""
        raise UsageError(f"no mesh with a base-colour texture on UV set '{uv_set}'{what}", root)
    plans, fixes = [], {}
    for m, ti in meshes:
        tex = asset.textures[ti]
        mesh_uv = uv_set
        if mirror_fix:
            fixed = _mirror_fix(m, uv_set, tex, folder, force)
            if fixed is not None:
                m, tex, fixes[m.path or m.name] = fixed
                mesh_uv = BIJECTIVE
        w, h = (resolution, resolution) if resolution and mesh_uv == uv_set else texture_size(tex)
        for level, (lw, lh) in enumerate(level_sizes(w, h, mips)):
            base = _base(tex.name, m, level)
            for name in sidecar_names(base).values():
                f = folder / name
                if f.exists() and not force:
                    raise UsageError("already exists (use --force to replace it)", f)
            plans.append((m, tex, level, lw, lh, base, mesh_uv))
    report, refs, charts = [], {}, {}
    for step, (m, tex, level, lw, lh, base, uv_set) in enumerate(plans):
        if progress:
            progress(step, len(plans), f"{m.name} level {level} ({lw}x{lh})")
        t0 = time.perf_counter()
        key = (m.path or m.name, uv_set)
        if key not in charts:  # the same at every mip level
            n, lab = chart_ids(m, m.uv_sets[uv_set])
            charts[key] = (n, lab, _charts_outside(m.uv_sets[uv_set].corners(), lab, n))
        n_charts, labels, outside = charts[key]
        overlaps = overlapping_charts(m.uv_sets[uv_set].corners(), labels, 1.0 / max(lw, lh))
        excluded = frozenset([c for pair in overlaps for c in pair] + list(outside))
        table = build_table(m, lw, lh, uv_set, excluded, labels)
        travelers = build_travelers(m, lw, lh, uv_set, border, table.pairs, table.inside)
        meta = {"resolution": [lw, lh], "mesh": m.path or m.name, "uv_set": uv_set, "border": border,
                "texture": tex.name, "level": level}  # fmt: skip
        names = write_sidecars(folder, base, table, travelers, meta)
        seconds = time.perf_counter() - t0
        covered = np.unique(table.chart[table.chart >= 0])
        empty = sorted(set(range(n_charts)) - set(covered.tolist()) - set(outside))
        warnings = []
        if empty:
            listed = ", ".join(map(str, empty[:20])) + (
                f" and {len(empty) - 20} more" if len(empty) > 20 else ""
            )
            warnings.append(
                f"chart{'s' if len(empty) > 1 else ''} {listed} cover{'' if len(empty) > 1 else 's'} no texel "
                f"centre at {lw}x{lh}: no trustworthy texel to sew with"
            )
        for c, (lo, hi) in outside.items():
            warnings.append(
                f"chart {c} lies outside the unit UV square (u {lo[0]:.3g}..{hi[0]:.3g}, v {lo[1]:.3g}..{hi[1]:.3g}; "
                "it relies on texture wrapping): its seams are left out of the map"
            )
        for (a, b), n in overlaps.items():
            warnings.append(
                f"charts {a} and {b} share texture space ({n} overlapping triangle pairs, a mirrored or "
                "duplicated atlas, 3.7): their seams are left out of the map"
            )
        mirrored = int(table.pairs.mirrored.sum())
        if mirrored:
            warnings.append(
                f"{mirrored} seam edges join a mirrored chart to its twin (3.7): their twin is reflected"
            )
        size = sum((folder / n).stat().st_size for n in names.values())
        fix = fixes.get(m.path or m.name)
        if fix is not None and level == 0:
            warnings.append(
                f"--mirror-fix: charts {', '.join(map(str, fix['moved_charts']))} got their own texels in "
                f"{fix['texture']} (UV set {BIJECTIVE}); the artist's texture and UVs are unchanged"
            )
        refs.setdefault(m.path or m.name, []).append((level, names, lw, lh, tex.name, uv_set))
        report.append({
            "mesh": m.path or m.name, "texture": tex.name, "level": level, "size": [lw, lh],
            "seam_edges": len(table.pairs), "triangles": int(len(table.tri_vertex)),
            "nonshared_triangles": int(len(table.nonshared)),
            "charts": int(n_charts), "overlapping_charts": [[a, b, n] for (a, b), n in overlaps.items()],
            "sidecar_bytes": int(size), "seconds": round(seconds, 3),
            "files": sorted(names.values()), "warnings": warnings,
            **({"mirror_fix": fix} if fix is not None else {}),
        })  # fmt: skip

    def author(stage) -> None:
        from pxr import Gf, Sdf

        for path, levels in refs.items():
            prim = stage.GetPrimAtPath(path)
            if not prim:
                raise InputError(f"mesh {path} is not in the composed asset", root)
            prim.ApplyAPI("SutureContinuityMapAPI")
            levels.sort()
            _, names, lw, lh, tex_name, map_uv = levels[0]
            fix = fixes.get(path)
            if fix is not None:
                from pxr import UsdGeom, Vt
                from suture.pipeline.core.usd_write import write_roundoff

                uv = fix["_uv"]
                pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(
                    BIJECTIVE, Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
                )
                pv.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(uv.values.astype(np.float32))))
                pv.SetIndices(
                    Vt.IntArray.FromNumpy(np.ascontiguousarray(uv.indices.astype(np.int32)))
                )
                write_roundoff(prim, BIJECTIVE, uv.values)
            rel = lambda n: Sdf.AssetPath(f"./{TEXTURES}/{n}")  # noqa: E731
            prim.GetAttribute("suture:continuity:table").Set(rel(names["table"]))
            prim.GetAttribute("suture:continuity:texture").Set(rel(tex_name))
            prim.GetAttribute("suture:continuity:uvSet").Set(map_uv)
            prim.GetAttribute("suture:continuity:resolution").Set(Gf.Vec2i(lw, lh))
            prim.GetAttribute("suture:continuity:border").Set(border)
            prim.GetAttribute("suture:continuity:version").Set(VERSION)
            if len(levels) > 1:
                prim.GetAttribute("suture:continuity:mipTables").Set(
                    [rel(n["table"]) for _, n, *_ in levels]
                )

    layer = write_stage_layer(root.parent, LAYER, author, force=force)
    for entry in report:
        entry.get("mirror_fix", {}).pop("_uv", None)
    return {"layer": str(layer), "maps": report}


BIJECTIVE = "st_bijective"


def _mirror_fix(mesh, uv_set: str, tex, folder: Path, force: bool):
    """(mesh with the bijective UV set, its texture, report) when charts overlap, else None."""
    import dataclasses

    from suture.pipeline.core.images import read_texture, write_image
    from suture.pipeline.core.model import Texture
    from suture.pipeline.core.staging import check_writable
    from suture.pipeline.core.topology import chart_ids
    from suture.pipeline.seams.mirrorfix import bijective_atlas
    from suture.pipeline.seams.overlap import overlapping_charts

    img = read_texture(tex)
    h, w = img.shape[:2]
    _, labels = chart_ids(mesh, mesh.uv_sets[uv_set])
    overlaps = overlapping_charts(mesh.uv_sets[uv_set].corners(), labels, 1.0 / max(w, h))
    if not overlaps:
        return None
    atlas = bijective_atlas(mesh, uv_set, img, overlaps)
    name = f"{Path(tex.name).stem}_bijective.png"
    target = folder / name
    check_writable(target, force)
    write_image(target, atlas.texture)
    fixed = dataclasses.replace(mesh, uv_sets={**mesh.uv_sets, BIJECTIVE: atlas.uv})
    report = {"moved_charts": atlas.moved, "uv_set": BIJECTIVE, "texture": name, "_uv": atlas.uv}
    return fixed, Texture(path=target, name=name), report


def stored_map(stage_or_path, mesh_path: str) -> dict | None:
    """{table, uv_set, texture, mip_tables} of a mesh's stored continuity map (its
    ``SutureContinuityMapAPI``), or None; ``stage_or_path``: an open stage or a root layer path."""
    from pxr import Usd
    from suture.pipeline.core.schemas import register

    register()
    stage = (
        stage_or_path
        if isinstance(stage_or_path, Usd.Stage)
        else Usd.Stage.Open(str(stage_or_path))
    )
    prim = stage.GetPrimAtPath(mesh_path) if mesh_path.startswith("/") else None
    if not prim or "SutureContinuityMapAPI" not in prim.GetAppliedSchemas():
        return None
    table = prim.GetAttribute("suture:continuity:table").Get()
    if table is None or not table.resolvedPath:
        return None
    tex = prim.GetAttribute("suture:continuity:texture").Get()
    return {
        "table": Path(table.resolvedPath),
        "uv_set": prim.GetAttribute("suture:continuity:uvSet").Get() or "st",
        "texture": Path(tex.resolvedPath) if tex is not None and tex.resolvedPath else None,
        "mip_tables": [
            Path(t.resolvedPath)
            for t in prim.GetAttribute("suture:continuity:mipTables").Get() or []
        ],
    }


def _charts_outside(uv_corners: np.ndarray, labels: np.ndarray, n_charts: int) -> dict:
    """{chart: (uv min, uv max)} of the charts not inside [0, 1]^2 (tiled by texture wrapping)."""
    t = uv_corners.reshape(-1, 3, 2)
    out = {}
    for c in range(n_charts):
        pts = t[labels == c].reshape(-1, 2)
        lo, hi = pts.min(0), pts.max(0)
        if (lo < -1e-6).any() or (hi > 1 + 1e-6).any():
            out[c] = (lo, hi)
    return out
