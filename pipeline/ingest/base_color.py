"""Giving untextured meshes a texture named on the command line (``ingest --base-color``), for
files that come without materials (an OBJ without its MTL, a bare PLY)."""

from __future__ import annotations

from pathlib import Path

from suture.pipeline.core.files import regular_file
from suture.pipeline.core.model import Asset, Material, Texture, TextureRef


def _texture(asset: Asset, path: Path) -> int:
    regular_file(path, "texture")
    names = {t.name for t in asset.textures}
    name, n = path.name, 1
    while name in names:
        name = f"{path.stem}_{n}{path.suffix}"
        n += 1
    asset.textures.append(Texture(path=Path(path).resolve(), name=name))
    return len(asset.textures) - 1


def apply_base_color(asset: Asset, base_color: Path, normal_map: Path | None = None) -> int:
    """Gives every mesh whose material has no base-colour texture a material with ``base_color``
    (and ``normal_map``) on its first UV set; meshes without UVs are named in a warning. Returns
    how many meshes got it."""
    untextured = [
        m for m in asset.meshes if m.material < 0 or asset.materials[m.material].base_color is None
    ]
    if not untextured:
        asset.warnings.append("every mesh has a base-colour texture; --base-color not used")
        return 0
    tex = _texture(asset, Path(base_color))
    normal = _texture(asset, Path(normal_map)) if normal_map is not None else None
    made: dict[tuple[int, str], int] = {}
    done = 0
    for mesh in untextured:
        if not mesh.uv_sets:
            asset.warnings.append(
                f"mesh {mesh.name} has no UVs; --base-color not applied (run suture unwrap first)"
            )
            continue
        uv_set = "st" if "st" in mesh.uv_sets else next(iter(mesh.uv_sets))
        key = (mesh.material, uv_set)
        if key not in made:
            src = asset.materials[mesh.material] if mesh.material >= 0 else None
            mat = Material(
                name=f"{src.name}_textured" if src else "base_color",
                metallic_factor=src.metallic_factor if src else 0.0,
                roughness_factor=src.roughness_factor if src else 1.0,
                base_color=TextureRef(texture=tex, uv_set=uv_set),
                normal=TextureRef(texture=normal, uv_set=uv_set) if normal is not None else None,
            )
            asset.materials.append(mat)
            made[key] = len(asset.materials) - 1
        mesh.material = made[key]
        done += 1
    return done
