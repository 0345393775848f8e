"""The unwrap stage on an asset folder: xatlas atlases for meshes without UVs in ``uv.usdc``,
optionally with a baked 3D colour field bound as their base colour."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
from pxr import UsdGeom, UsdShade
from suture.pipeline import ingest
from suture.pipeline.core.diagnostics import captured
from suture.pipeline.core.errors import InputError, OptionError, OutputExists
from suture.pipeline.core.images import write_image
from suture.pipeline.core.layers import TEXTURES, open_without, root_layer_path, write_stage_layer
from suture.pipeline.core.limits import current
from suture.pipeline.core.model import Asset, Indexed, Material, Texture, TextureRef
from suture.pipeline.core.results import Result
from suture.pipeline.core.usd_read import read_stage
from suture.pipeline.core.usd_write import prim_name, write_material, write_uv_set
from suture.pipeline.unwrap.atlas import AtlasStats, unwrap_mesh
from suture.pipeline.unwrap.field import bake_field

LAYER = "uv.usdc"


@dataclass(frozen=True)
class UnwrapOptions:
    resolution: int = 1024  # atlas texels per side
    padding: int = 4  # texels between charts
    bake_field: bool = False  # bake field_colors into a texture on each new atlas
    all_meshes: bool = False  # unwrap meshes that have UVs too
    force: bool = False  # replace uv.usdc and baked textures
    read: ingest.ReadOptions = ingest.ReadOptions()  # how the asset's layers and textures are read

    def __post_init__(self) -> None:
        if not 16 <= self.resolution <= 16384:
            raise OptionError(
                "UnwrapOptions", "resolution", f"must be 16..16384, not {self.resolution}"
            )
        if not 0 <= self.padding <= 64:
            raise OptionError("UnwrapOptions", "padding", f"must be 0..64, not {self.padding}")


@dataclass(frozen=True)
class UnwrappedMesh:
    mesh: str  # prim path
    charts: int
    utilization: float
    l2_stretch: float
    max_stretch: float
    texture: str | None  # the baked field, relative to the asset folder


@dataclass(frozen=True)
class UnwrapResult(Result):
    layer: Path | None  # None when no mesh needed unwrapping
    meshes: tuple[UnwrappedMesh, ...]
    skipped: tuple[str, ...]  # meshes kept as they are (they have UVs)


def texture_name(mesh_name: str) -> str:
    """The baked field's file name for a mesh."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in mesh_name) + "_field.png"


def unwrap_asset(
    asset_dir: Path,
    options: UnwrapOptions = UnwrapOptions(),
    progress: Callable[[int, int, str], None] | None = None,
) -> UnwrapResult:
    """Unwraps the asset's meshes without UVs (all with ``all_meshes``) into ``uv.usdc``; with
    ``bake_field`` also writes ``textures/<mesh>_field.png`` on each new atlas and binds a material
    using it. ``progress(i, n, label)`` is called before each mesh and each field bake."""
    root = root_layer_path(asset_dir)
    if (root.parent / LAYER).exists():  # an earlier unwrap's UVs are its own: made again
        with captured() as diagnostics:  # as ingest.load reads: USD's warnings, the limits
            asset = read_stage(open_without(root.parent, [LAYER], options.read), root, None, options.read)  # fmt: skip
        asset.warnings.extend(d.warning for d in diagnostics)
        current().check_triangles(sum(len(m.triangles) for m in asset.meshes), root)
    else:
        asset = ingest.load(root, options.read)
    atlases = _unwrap_meshes(asset, options, progress)
    tex_dir = root.parent / TEXTURES
    textures = (
        _bake_fields(asset, atlases, tex_dir, options, progress) if options.bake_field else {}
    )
    try:
        layer = None
        if atlases:
            layer = write_stage_layer(
                root.parent,
                LAYER,
                lambda st: _author(st, asset, atlases, textures, tex_dir),
                options.force,
            )
    except BaseException:
        for name in textures.values():
            (tex_dir / name).unlink(missing_ok=True)
        raise
    return UnwrapResult(
        layer=layer,
        meshes=tuple(
            UnwrappedMesh(
                mesh=asset.meshes[i].path,
                charts=s.charts,
                utilization=round(s.utilization, 4),
                l2_stretch=round(s.l2_stretch, 4),
                max_stretch=round(s.max_stretch, 4),
                texture=f"{TEXTURES}/{textures[i]}" if i in textures else None,
            )
            for i, (_, s) in atlases.items()
        ),
        skipped=tuple(m.path for i, m in enumerate(asset.meshes) if i not in atlases),
    )


def _unwrap_meshes(
    asset: Asset, options: UnwrapOptions, progress
) -> dict[int, tuple[Indexed, AtlasStats]]:
    todo = [i for i, m in enumerate(asset.meshes) if options.all_meshes or not m.uv_sets]
    for i in todo:  # its UVs are per triangle corner, which a polygon's face-vertices cannot hold
        m = asset.meshes[i]
        if m.source_faces is not None:
            raise InputError(
                f"mesh {m.path or m.name} has polygons or hole faces: unwrap writes UVs on "
                "triangles (make the asset with suture ingest, which triangulates it)",
                asset.source,
            )
    out = {}
    for n, i in enumerate(todo):
        name = asset.meshes[i].name
        beat = None
        if progress:
            progress(n, len(todo), name)
            beat = partial(_xatlas_beat, progress, n, len(todo), name)
        out[i] = unwrap_mesh(asset.meshes[i], options.resolution, options.padding, beat)
    return out


def _xatlas_beat(progress, n: int, count: int, mesh: str, seconds: float) -> None:
    """xatlas at work on mesh ``n`` of ``count`` for ``seconds`` (it says nothing of its own)."""
    progress(n, count, f"{mesh}: xatlas charts and packing, {seconds:.0f} s")


def _bake_fields(
    asset: Asset, atlases: dict, tex_dir: Path, options: UnwrapOptions, progress=None
) -> dict[int, str]:
    """{mesh index: texture file name} of the fields baked on the new atlases (over the whole asset's
    world bounds, so one field runs through every mesh)."""
    if not atlases:
        return {}
    tex_dir.mkdir(exist_ok=True)
    world = {
        i: (np.c_[m.points, np.ones(len(m.points))] @ asset.world_matrix(m.node))[:, :3]
        for i, m in enumerate(asset.meshes)
    }
    every = np.concatenate(list(world.values()))
    lo, hi = every.min(0), every.max(0)
    out = {}
    for k, (i, (uv, _)) in enumerate(atlases.items()):
        m = asset.meshes[i]
        name = texture_name(m.name)
        if (tex_dir / name).exists() and not options.force:
            raise OutputExists(tex_dir / name)
        step = partial(_field_step, progress, k, len(atlases), m.name)
        image = bake_field(world[i], m.triangles, uv, options.resolution, lo, hi, step)
        step(1, 1, "writing")
        write_image(tex_dir / name, image)
        out[i] = name
    return out


def _field_step(progress, k: int, count: int, mesh: str, j: int, n: int, label: str) -> None:
    """Block ``j`` of ``n`` of the field bake of mesh ``k`` of ``count``, in percent of each mesh:
    the bake's blocks 0..90, writing its texture the rest."""
    if progress:
        progress(k * 100 + 90 * j // n, count * 100, f"field bake {mesh}: {label}")


def _author(stage, asset: Asset, atlases: dict, textures: dict[int, str], tex_dir: Path) -> None:
    root_prim = stage.GetDefaultPrim()
    looks_prim = root_prim.GetChild("Materials")
    taken = {c.GetName() for c in looks_prim.GetChildren()} if looks_prim else set()
    for i, (uv, _) in atlases.items():
        m = asset.meshes[i]
        prim = stage.GetPrimAtPath(m.path)
        write_uv_set(prim, "st", uv)
        if i not in textures:
            continue
        looks = root_prim.GetPath().AppendChild("Materials")
        UsdGeom.Scope.Define(stage, looks)
        path = looks.AppendChild(prim_name(f"{m.name}_field", taken))
        holder = Asset(
            name=asset.name, textures=[Texture(path=tex_dir / textures[i], name=textures[i])]
        )
        mat = Material(
            name=path.name,
            metallic_factor=0.0,
            roughness_factor=0.8,
            base_color=TextureRef(texture=0),
        )
        material = write_material(stage, path, mat, holder, [f"./{TEXTURES}/{textures[i]}"])
        UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)
