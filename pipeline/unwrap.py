"""Unwrap stage: xatlas multi-chart UV atlases, optionally with a baked 3D colour field."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from suture import _native
from suture.pipeline.core.model import Indexed, Mesh


@dataclass
class AtlasStats:
    """What ``unwrap_mesh`` produced for one mesh."""

    charts: int
    utilization: float
    l2_stretch: float
    max_stretch: float
    atlas_width: int
    atlas_height: int


def unwrap_mesh(mesh: Mesh, resolution: int = 1024, padding: int = 4) -> tuple[Indexed, AtlasStats]:
    """A multi-chart atlas for ``mesh`` (st convention, 0..1) and its statistics."""
    import xatlas

    atlas = xatlas.Atlas()
    atlas.add_mesh(
        np.ascontiguousarray(mesh.points, dtype=np.float32),
        np.ascontiguousarray(mesh.triangles, dtype=np.uint32),
    )
    pack = xatlas.PackOptions()
    pack.resolution = int(resolution)
    pack.padding = int(padding)
    pack.bilinear = True
    atlas.generate(xatlas.ChartOptions(), pack)
    vmapping, indices, uvs = atlas[0]
    if not np.array_equal(vmapping[indices], mesh.triangles):
        raise RuntimeError(
            "xatlas reordered faces"
        )  # internal: the corner mapping relies on face order
    uv = unmirror(mesh, Indexed(uvs.astype(np.float64), indices.reshape(-1).astype(np.int32)))
    l2, mx = stretch(mesh, uv)
    stats = AtlasStats(
        int(atlas.chart_count),
        float(atlas.utilization),
        l2,
        mx,
        int(atlas.width),
        int(atlas.height),
    )
    return uv, stats


def unmirror(mesh: Mesh, uv: Indexed) -> Indexed:
    """Mirrors, inside its own bounding box, every chart whose UV winding is opposite to the mesh's
    (xatlas packs some charts mirrored), so seams pair by rotation and scale alone (thesis 3.7).
    A chart whose mirrored footprint would overlap another chart (flipping u, then v) stays mirrored:
    overlapping charts would share texels, and seams to a mirrored twin are handled by reflection."""
    from suture.pipeline.core.topology import chart_ids
    from suture.pipeline.seams.overlap import overlapping_charts

    _, labels = chart_ids(mesh, uv)
    t = uv.corners().reshape(-1, 3, 2)
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    area = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    chart_area = np.bincount(labels, weights=area)
    values = uv.values.copy()
    idx = uv.indices.reshape(-1, 3)
    texel = 1e-4
    for c in np.nonzero(chart_area < 0)[0]:
        v = np.unique(idx[labels == c])
        for axis in (0, 1):
            trial = values.copy()
            lo, hi = trial[v, axis].min(), trial[v, axis].max()
            trial[v, axis] = lo + hi - trial[v, axis]
            corners = trial[uv.indices]
            if not any(c in pair for pair in overlapping_charts(corners, labels, texel)):
                values = trial
                break
    return Indexed(values, uv.indices)


def stretch(mesh: Mesh, uv: Indexed) -> tuple[float, float]:
    """Sander et al.'s L2 texture stretch over the mesh (1 is isometric) and the worst triangle's."""
    p = mesh.points[mesh.triangles].astype(np.float64)
    s = uv.corners().reshape(-1, 3, 2)
    q1, q2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = s[:, 1] - s[:, 0], s[:, 2] - s[:, 0]
    a2 = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    a3 = 0.5 * np.linalg.norm(np.cross(q1, q2), axis=1)
    ok = (np.abs(a2) > 0) & (a3 > 0)
    a2, a3, q1, q2, d1, d2 = a2[ok], a3[ok], q1[ok], q2[ok], d1[ok], d2[ok]
    if not len(a2):
        return float("nan"), float("nan")
    ss = (q1 * d2[:, 1:2] - q2 * d1[:, 1:2]) / a2[:, None]
    st = (-q1 * d2[:, 0:1] + q2 * d1[:, 0:1]) / a2[:, None]
    per = np.sqrt(0.5 * ((ss * ss).sum(1) + (st * st).sum(1)))
    norm = np.sqrt(np.abs(a2).sum() / 2 / a3.sum())
    l2 = np.sqrt((a3 * per * per).sum() / a3.sum()) * norm
    return float(l2), float(per.max() * norm)


def field_colors(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """A smooth procedural RGB field over 3D space, 0..1 (about 1.5 periods across the bounds)."""
    x = (points - lo) / np.maximum(hi - lo, 1e-12)
    dirs = np.array([[1.0, 0.35, 0.2], [0.2, 1.0, 0.45], [0.4, 0.15, 1.0]])
    phase = np.array([0.0, 2.1, 4.2])
    return 0.5 + 0.5 * np.sin(2 * np.pi * 1.5 * (x @ dirs.T) + phase)


def bake_field(
    points: np.ndarray,
    triangles: np.ndarray,
    uv: Indexed,
    size: int,
    lo: np.ndarray,
    hi: np.ndarray,
) -> np.ndarray:
    """(size, size, 3) uint8 texture of ``field_colors`` on the atlas; gutters stay black."""
    st = uv.corners().reshape(-1, 3, 2)
    xy = np.empty_like(st)
    xy[..., 0] = st[..., 0] * size
    xy[..., 1] = (1.0 - st[..., 1]) * size
    tri, bary = _native.rasterize(np.ascontiguousarray(xy), size, size)
    inside = tri >= 0
    t = tri[inside]
    pos = np.einsum("nk,nkd->nd", bary[inside].astype(np.float64), points[triangles[t]])
    img = np.zeros((size, size, 3), dtype=np.uint8)
    img[inside] = np.round(field_colors(pos, lo, hi) * 255).astype(np.uint8)
    return img


def texture_name(mesh_name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in mesh_name) + "_field.png"


def default_texture_dir(asset_dir: Path) -> Path:
    return Path(asset_dir) / "textures"


def unwrap_asset(
    asset_dir: Path,
    resolution: int = 1024,
    padding: int = 4,
    force: bool = False,
    bake: bool = False,
    progress=None,
) -> dict:
    """Unwraps the asset's meshes without UVs (all with ``force``) into ``uv.usdc``.

    With ``bake``, also bakes ``field_colors`` into ``textures/<mesh>_field.png``
    on each new atlas and binds a material using it. Returns the summary.
    """
    from pxr import Sdf, UsdGeom, UsdShade, Vt
    from suture.pipeline.core.errors import UsageError
    from suture.pipeline.core.images import write_image
    from suture.pipeline.core.layers import root_layer_path, write_stage_layer
    from suture.pipeline.core.model import Material, Texture, TextureRef
    from suture.pipeline.core.usd_write import prim_name, write_material, write_roundoff
    from suture.pipeline.ingest import load

    root = root_layer_path(asset_dir)
    asset_dir = root.parent
    asset = load(root)
    todo = [i for i, m in enumerate(asset.meshes) if force or not m.uv_sets]
    results: dict[int, tuple[Indexed, AtlasStats]] = {}
    for n, i in enumerate(todo):
        if progress:
            progress(n, len(todo), asset.meshes[i].name)
        results[i] = unwrap_mesh(asset.meshes[i], resolution, padding)
    tex_dir = default_texture_dir(asset_dir)
    textures: dict[int, str] = {}
    if bake and results:
        tex_dir.mkdir(exist_ok=True)
        all_pts = np.concatenate(
            [
                np.c_[m.points, np.ones(len(m.points))] @ asset.world_matrix(m.node)
                for m in asset.meshes
            ]
        )
        lo, hi = all_pts[:, :3].min(0), all_pts[:, :3].max(0)
        for i, (uv, _) in results.items():
            m = asset.meshes[i]
            name = texture_name(m.name)
            if (tex_dir / name).exists() and not force:
                raise UsageError("already exists (use --force to replace it)", tex_dir / name)
            world = (np.c_[m.points, np.ones(len(m.points))] @ asset.world_matrix(m.node))[:, :3]
            write_image(tex_dir / name, bake_field(world, m.triangles, uv, resolution, lo, hi))
            textures[i] = name

    def author(stage) -> None:
        root_prim = stage.GetDefaultPrim()
        looks_prim = root_prim.GetChild("Materials")
        taken = {c.GetName() for c in looks_prim.GetChildren()} if looks_prim else set()
        for i, (uv, _) in results.items():
            m = asset.meshes[i]
            prim = stage.GetPrimAtPath(m.path)
            pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(
                "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
            )
            pv.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(uv.values.astype(np.float32))))
            pv.SetIndices(Vt.IntArray.FromNumpy(uv.indices))
            write_roundoff(prim, "st", uv.values)
            if i in textures:
                looks = root_prim.GetPath().AppendChild("Materials")
                UsdGeom.Scope.Define(stage, looks)
                path = looks.AppendChild(prim_name(f"{m.name}_field", taken))
                tmp = type(asset)(
                    name=asset.name,
                    textures=[Texture(path=tex_dir / textures[i], name=textures[i])],
                )
                mat = Material(
                    name=path.name,
                    metallic_factor=0.0,
                    roughness_factor=0.8,
                    base_color=TextureRef(texture=0),
                )
                material = write_material(stage, path, mat, tmp, [f"./textures/{textures[i]}"])
                UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)

    try:
        layer = write_stage_layer(asset_dir, "uv.usdc", author, force=force) if results else None
    except BaseException:
        for name in textures.values():
            (tex_dir / name).unlink(missing_ok=True)
        raise
    return {
        "layer": str(layer) if layer else None,
        "meshes": [
            {
                "mesh": asset.meshes[i].path,
                "charts": s.charts,
                "utilization": round(s.utilization, 4),
                "l2_stretch": round(s.l2_stretch, 4),
                "max_stretch": round(s.max_stretch, 4),
                "texture": f"textures/{textures[i]}" if i in textures else None,
            }
            for i, (_, s) in results.items()
        ],
        "skipped": [m.path for i, m in enumerate(asset.meshes) if i not in results],
    }
