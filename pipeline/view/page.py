"""The viewer page: one self-contained HTML file holding the asset's meshes (world-space corners),
its textures as raw RGBA8, each textured mesh's continuity map packed for the GPU (``pack``) and the
bundled script (three.js and the sewing sampler's GLSL, ``data/viewer.bundle.js``). Arrays travel
deflated and base64-encoded in a JSON block; nothing is fetched when the page is opened."""

from __future__ import annotations

import base64
import json
import zlib
from dataclasses import dataclass
from html import escape
from pathlib import Path

import numpy as np
from suture.pipeline import seams
from suture.pipeline.core.errors import InputError, UsageError
from suture.pipeline.core.images import read_image, read_texture
from suture.pipeline.core.model import Asset, Mesh
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.view.pack import pack_map

BUNDLE = Path(__file__).parent / "data" / "viewer.bundle.js"
WRAP = {"repeat": 0, "clamp": 1, "mirror": 2}
BAKED_SUFFIX = "_baked"  # seams bake's ASSET/textures/STEM_baked.png, which bake.usda binds


@dataclass(frozen=True)
class MeshView:
    """What the page shows of one mesh."""

    name: str
    triangles: int
    texture: str | None  # the base-colour texture's name
    continuity_map: str | None  # "sidecars", "built" (no sidecars: built from the mesh) or None
    baked: str | None  # the baked texture's path
    cage_influence: bool  # a cage binding's b for the influence overlay


def _blob(a: np.ndarray) -> str:
    return base64.b64encode(zlib.compress(np.ascontiguousarray(a).tobytes(), 6)).decode("ascii")


def rgba8(img: np.ndarray) -> np.ndarray:
    """(H, W, 4) uint8 of a float image in 0..1 (grey and RGB get opaque alpha): what the page uploads."""
    img = img if img.ndim == 3 else img[..., None]
    c = img.shape[2]
    rgb = np.repeat(img[..., :1], 3, 2) if c < 3 else img[..., :3]
    alpha = img[..., 3:4] if c >= 4 else (img[..., 1:2] if c == 2 else np.ones_like(img[..., :1]))
    return np.round(np.clip(np.concatenate([rgb, alpha], 2), 0.0, 1.0) * 255.0).astype(np.uint8)


class _Images:
    """The page's images, one per distinct source."""

    def __init__(self) -> None:
        self.entries: list[dict] = []
        self._index: dict[str, int] = {}

    def add(self, key: str, pixels: np.ndarray) -> int:
        if key not in self._index:
            px = rgba8(pixels)
            self._index[key] = len(self.entries)
            self.entries.append(
                {"name": key, "width": px.shape[1], "height": px.shape[0], "data": _blob(px)}
            )
        return self._index[key]


def _corners(
    asset: Asset, mesh: Mesh, uv_set: str, influence: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Per-corner world positions, normals, uvs, cluster ids, colours and cage influence b (-1
    without a binding) of a mesh."""
    m = asset.world_matrix(mesh.node) if mesh.node >= 0 else np.eye(4)
    pts = mesh.points @ m[:3, :3] + m[3, :3]
    tri = mesh.triangles.reshape(-1, 3)
    pos = pts[tri].reshape(-1, 3)
    if mesh.normals is not None:
        nrm = mesh.normals.corners() @ np.linalg.inv(m[:3, :3]).T
    else:
        p = pts[tri]
        nrm = np.repeat(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), 3, 0)
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
    uv = mesh.uv_sets[uv_set].corners() if uv_set in mesh.uv_sets else np.zeros((len(pos), 2))
    ids = mesh.attributes.get("clusterId")
    cluster = ids.corners().reshape(-1) if ids is not None else np.zeros(len(pos))
    colors = mesh.colors.corners()[:, :3] if mesh.colors is not None else np.ones((len(pos), 3))
    b = -np.ones(len(pos))
    if influence is not None and len(influence) == len(mesh.points):
        b = np.asarray(influence, np.float64)[tri].reshape(-1)
    return {
        "position": pos.astype(np.float32),
        "normal": nrm.astype(np.float32),
        "uv": np.asarray(uv, np.float32),
        "cluster": np.asarray(cluster, np.float32),
        "color": np.asarray(colors, np.float32),
        "influence": b.astype(np.float32),
    }


def seam_lines(asset: Asset, mesh: Mesh, cmap: seams.ContinuityMap) -> np.ndarray:
    """(E, 2, 3) float32 world-space endpoints of the map's seam edges."""
    m = asset.world_matrix(mesh.node) if mesh.node >= 0 else np.eye(4)
    pts = mesh.points @ m[:3, :3] + m[3, :3]
    return pts[cmap.pairs.vertices].astype(np.float32)


def build_page(
    path: Path,
    asset: Asset,
    uv_set: str = "st",
    baked: Path | None = None,
    influence: dict[str, np.ndarray] | None = None,
    read: ReadOptions = ReadOptions(),
) -> tuple[bytes, list[MeshView]]:
    """The HTML page of the asset at ``path`` (loaded as ``asset``, by ``read``) and what it shows
    per mesh; ``baked``: a folder of ``MESH.png`` baked textures (``seams bake``, ``build``'s
    ``baked/``); ``influence``: the cage binding's b of each bound mesh by prim path."""
    if not BUNDLE.is_file():
        raise UsageError(f"the viewer's script is not built ({BUNDLE}): run ci/bundle_viewer")
    if not asset.meshes:
        raise InputError("no meshes to view", path)
    images = _Images()
    maps: list[dict] = []
    meshes: list[dict] = []
    views: list[MeshView] = []
    textured = {id(m) for m, _ in asset.base_color_meshes(uv_set)}
    influence = influence or {}
    for mesh in asset.meshes:
        mat = asset.materials[mesh.material] if mesh.material >= 0 else None
        ref = mat.base_color if mat is not None else None
        entry = {
            "name": mesh.path or mesh.name,
            "map": -1,
            "image": -1,
            "baked": -1,
            "wrap": [0, 0],
            "base_color_factor": list(mat.base_color_factor) if mat else [0.8, 0.8, 0.8, 1.0],
            "double_sided": bool(mat.double_sided) if mat else True,
        }
        how = None
        tex_name = baked_path = None
        if ref is not None and id(mesh) in textured:
            tex = asset.textures[ref.texture]
            tex_name = tex.name
            entry["wrap"] = [WRAP.get(ref.sampler.wrap_s, 0), WRAP.get(ref.sampler.wrap_t, 0)]
            cmap = seams.ContinuityMap.load(path, mesh.path or mesh.name, uv_set, read=read)
            packed = pack_map(cmap)
            packed["arrays"] = {
                k: {"dtype": d, "components": c, "count": len(a), "data": _blob(a)}
                for k, (d, c, a) in packed["arrays"].items()
            }
            own = cmap.source.name if cmap.source is not None else tex.name
            # a map grown for charts beyond a clamped edge samples the grown texture (edge texels
            # repeated), its points moved onto the grown grid by pad
            packed["image"] = images.add(f"{own}:map", cmap.padding.grow(cmap.texture))
            packed["wrap"] = entry["wrap"]
            pad = cmap.padding
            packed["pad"] = [pad.left, pad.top, pad.right, pad.bottom]
            entry["map"] = len(maps)
            maps.append(packed)
            entry["seams"] = _blob(seam_lines(asset, mesh, cmap))
            how = "sidecars" if cmap.source is not None else "built"
            if cmap.source is not None and Path(tex.name).stem.endswith(BAKED_SUFFIX):
                # seams bake rebound the material (bake.usda): plain shows the artist's texture
                # the map was built for, the baked switch the material's
                entry["image"] = packed["image"]
                entry["baked"] = images.add(tex.name, read_texture(tex))
                baked_path = str(tex.path)
            else:
                entry["image"] = images.add(tex.name, read_texture(tex))
                candidate = baked / f"{mesh.name}.png" if baked is not None else None
                if candidate is not None and candidate.is_file():
                    img = read_image(candidate)
                    if img.shape[:2] == cmap.texture.shape[:2]:
                        entry["baked"] = images.add(str(candidate), img)
                        baked_path = str(candidate)
        b = influence.get(mesh.path)
        entry.update({k: _blob(v) for k, v in _corners(asset, mesh, uv_set, b).items()})
        meshes.append(entry)
        views.append(
            MeshView(
                mesh.path or mesh.name,
                len(mesh.triangles),
                tex_name,
                how,
                baked_path,
                b is not None,
            )
        )
    data = json.dumps(
        {
            "meshes": meshes,
            "maps": maps,
            "images": images.entries,
            "up_axis": "Z" if str(asset.up_axis).upper() == "Z" else "Y",
        },
        sort_keys=True,
    ).replace("</", "<\\/")
    script = BUNDLE.read_text(encoding="utf-8").replace("</script", "<\\/script")
    title = escape(Path(path).name)
    html = TEMPLATE.format(title=title, data=data, script=script)
    return html.encode("utf-8"), views


TEMPLATE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title} - suture view</title>
<style>
html, body {{ margin: 0; height: 100%; background: #292b30; color: #ddd; font: 13px sans-serif; }}
#view {{ width: 100%; height: 100%; display: block; }}
#panel {{ position: fixed; top: 8px; left: 8px; background: rgba(0,0,0,.6); padding: 8px; border-radius: 4px; }}
#panel label {{ display: block; margin: 2px 0; }}
</style>
</head>
<body>
<canvas id="view"></canvas>
<div id="panel">
<b>{title}</b>
<label>filter <select id="mode">
<option value="plain">plain bilinear</option>
<option value="map">continuity map</option>
<option value="baked">baked texture</option>
</select></label>
<label>overlay <select id="overlay">
<option value="none">none</option>
<option value="clusters">cluster ids</option>
<option value="filter">sampler path (green shared, blue non-shared, purple nearest seam point, red mean, yellow listed)</option>
<option value="error">cross-seam error of the filter (heat, full scale 32/255)</option>
<option value="influence">cage influence b (red T, blue J)</option>
<option value="colors">vertex colours</option>
</select></label>
<label><input type="checkbox" id="seams"> seam edges</label>
<label><input type="checkbox" id="lit"> lighting</label>
<div id="status"></div>
</div>
<script id="suture-data" type="application/json">{data}</script>
<script>{script}</script>
</body>
</html>
"""
