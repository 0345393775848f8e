"""The asset commands: ingest, export, convert, unwrap, inspect."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import click
from suture.cli.app import (
    common,
    emit_json,
    force_option,
    json_option,
    progress_for,
    read_options,
    say,
    warn,
)
from suture.pipeline import ingest

# Each command imports its stage when it runs: they share this module, and a stage's imports (pxr for
# those that write or read USD) are not every command's (a GLB converted to OBJ needs no USD).


def scene_options(f):
    """--fps and --purpose: how an animated glTF is sampled and which USD purposes are read."""
    f = click.option(
        "--purpose",
        "purposes",
        multiple=True,
        type=click.Choice(["proxy", "guide"]),
        help="Also read USD prims of this purpose (render and default ones always are); repeatable.",
    )(f)
    return click.option(
        "--fps",
        default=30.0,
        show_default=True,
        type=click.FloatRange(0, 1000, min_open=True),
        help="USD timeCodesPerSecond of an animated glTF; CUBICSPLINE keys are sampled at it.",
    )(f)


def _scene(read: ingest.ReadOptions, fps: float, purposes: tuple[str, ...]) -> ingest.ReadOptions:
    return dataclasses.replace(read, fps=fps, include_purposes=tuple(purposes))


def _warn_all(source, warnings) -> None:
    for w in warnings:
        warn(f"{source}: {w}")


@click.command("ingest", epilog="Example: suture ingest model.glb -o build/model")
@click.argument("input", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "-o",
    "--output",
    "out",
    required=True,
    type=click.Path(path_type=Path),
    help="Asset folder to write.",
)
@click.option(
    "--base-color",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Texture for meshes without one (a UsdPreviewSurface on their UVs).",
)
@click.option(
    "--normal-map",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Normal map to go with --base-color.",
)
@read_options
@scene_options
@force_option
@json_option
@common
def ingest_cmd(
    input: Path,
    out: Path,
    base_color: Path | None,
    normal_map: Path | None,
    read: ingest.ReadOptions,
    fps: float,
    purposes: tuple[str, ...],
    force: bool,
    as_json: bool,
) -> None:
    """Read a mesh file into an asset folder (asset.usda over geom.usdc, textures/)."""
    from suture.pipeline.ingest.stage import IngestOptions, ingest_file

    r = ingest_file(
        input, out, IngestOptions(_scene(read, fps, purposes), force, base_color, normal_map)
    )
    _warn_all(input, r.warnings)
    if as_json:
        emit_json(r.report())
    say(f"wrote {r.asset} ({r.meshes} meshes, {r.triangles} triangles, {r.textures} textures)")


def _export(
    source: Path, out: Path, read: ingest.ReadOptions, force: bool, compress: str | None = None
) -> None:
    from suture.pipeline.export import WriteOptions
    from suture.pipeline.export.stage import ExportOptions, export_file

    r = export_file(source, out, ExportOptions(read, WriteOptions(force, compress)))
    _warn_all(source, r.warnings)
    say("wrote " + ", ".join(str(p) for p in r.files))


@click.command("export", epilog="Example: suture export build/model -o dist/model.glb")
@click.argument("asset", type=click.Path(path_type=Path))
@click.option(
    "-o", "--output", "out", required=True, type=click.Path(path_type=Path),
    help="Output file: .glb .gltf .usda .usdc .usdz .obj",
)  # fmt: skip
@click.option(
    "--compress",
    type=click.Choice(["draco", "meshopt"]),
    help="Compress glTF geometry: KHR_draco_mesh_compression or EXT_meshopt_compression.",
)
@read_options
@force_option
@common
def export_cmd(
    asset: Path, out: Path, compress: str | None, read: ingest.ReadOptions, force: bool
) -> None:
    """Write an asset folder (or any supported file) as glTF, GLB, OBJ or one USD layer."""
    _export(asset, out, read, force, compress)


@click.command("convert", epilog="Example: suture convert model.obj model.usdz")
@click.argument("input", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("output", type=click.Path(path_type=Path))
@read_options
@scene_options
@force_option
@common
def convert_cmd(
    input: Path,
    output: Path,
    read: ingest.ReadOptions,
    fps: float,
    purposes: tuple[str, ...],
    force: bool,
) -> None:
    """Convert between any supported formats in one step (USD output is self-contained)."""
    _export(input, output, _scene(read, fps, purposes), force)


@click.command("unwrap", epilog="Example: suture unwrap build/model --resolution 2048 --bake-field")
@click.argument("asset", type=click.Path(path_type=Path))
@click.option(
    "--resolution",
    default=1024,
    show_default=True,
    type=click.IntRange(16, 16384),
    help="Atlas resolution in texels.",
)
@click.option(
    "--padding",
    default=4,
    show_default=True,
    type=click.IntRange(0, 64),
    help="Texels between charts.",
)
@click.option(
    "--bake-field",
    is_flag=True,
    help="Bake a smooth 3D colour field into a texture on the new atlas.",
)
@click.option(
    "--all",
    "all_meshes",
    is_flag=True,
    help="Unwrap meshes that have UVs too (textures read through their old UVs are not re-baked).",
)
@read_options
@force_option
@json_option
@common
def unwrap_cmd(
    asset: Path,
    resolution: int,
    padding: int,
    bake_field: bool,
    all_meshes: bool,
    read: ingest.ReadOptions,
    force: bool,
    as_json: bool,
) -> None:
    """Give meshes without UVs an xatlas multi-chart atlas (all meshes with --all), in uv.usdc."""
    from suture.pipeline.unwrap.stage import UnwrapOptions, unwrap_asset

    opts = UnwrapOptions(
        resolution, padding, bake_field, all_meshes=all_meshes, force=force, read=read
    )
    with progress_for("unwrap") as progress:
        r = unwrap_asset(asset, opts, progress)
    if as_json:
        emit_json(r.report())
        return
    for m in r.meshes:
        tex = f", texture {m.texture}" if m.texture else ""
        say(
            f"{m.mesh}: {m.charts} charts, utilization {m.utilization:.1%}, L2 stretch {m.l2_stretch:.3f} (max {m.max_stretch:.3f}){tex}"
        )
    for p in r.skipped:
        say(f"{p}: has UVs, kept (use --all to unwrap it too)")
    say(f"wrote {r.layer}" if r.layer else "nothing to unwrap")


@click.command("inspect", epilog="Example: suture inspect build/model --json")
@click.argument("asset", type=click.Path(path_type=Path))
@read_options
@json_option
@common
def inspect_cmd(asset: Path, read: ingest.ReadOptions, as_json: bool) -> None:
    """Report meshes, triangles, UV charts, seams, materials, textures, layers and defects."""
    from suture.pipeline.inspect import InspectOptions, inspect_file

    r = inspect_file(asset, InspectOptions(read))
    _warn_all(asset, r.warnings)
    if as_json:
        emit_json(r.report())
        return
    say(f"{asset}: {r.meshes_count} meshes, {r.triangles} triangles, {r.vertices} vertices")
    say(f"  UV sets {', '.join(r.uv_sets) or '-'}; {r.uv_charts} charts, {r.seam_edges} seam edges")
    say(
        f"  defects: {r.degenerate_triangles} degenerate triangles, {r.nonmanifold_edges} non-manifold edges, {r.boundary_edges} boundary edges"
    )
    say(f"  materials: {', '.join(r.materials) or '-'}")
    for t in r.textures:
        say(
            f"  texture {t.name}: "
            + (f"{t.width}x{t.height}" if t.width else "(missing or unreadable)")
        )
    for layer in r.layers:
        say(f"  layer {layer.layer}{'' if layer.exists else ' (missing)'}")
    b = r.bounds
    say(
        f"  bounds {tuple(round(x, 6) for x in b.min)} .. {tuple(round(x, 6) for x in b.max)}; metersPerUnit {r.meters_per_unit}, upAxis {r.up_axis}"
    )
    for m in r.meshes:
        say(
            f"  mesh {m.path or m.name}: {m.triangles} triangles, {m.vertices} vertices, {m.uv_charts} charts, {m.seam_edges} seams"
        )
        for k in m.subsets:
            say(f"    subset {k.name}: {k.triangles} triangles, material {k.material}")
    _say_scene(r.scene)


def _say_scene(s) -> None:
    for k in s.skins:
        say(f"  skin {k.path or k.name}: {k.joints} joints")
    for a in s.animations:
        say(
            f"  animation {a.name}: {a.start:g} .. {a.end:g} s, {a.channels} channels, {a.keys} keys"
        )
    if s.blend_shapes:
        say(f"  blend shapes: {s.blend_shapes}")
    if s.prototypes:
        say(f"  instancing: {s.prototypes} prototypes shown {s.instances} times")
    if s.point_instancers:
        say(f"  point instancers: {s.point_instancers}, {s.instancer_rows} instances")
    if s.cameras:
        say(f"  cameras: {', '.join(s.cameras)}")
    if s.lights:
        say(f"  lights: {', '.join(s.lights)}")
    if s.curves:
        say(f"  points and lines: {', '.join(s.curves)}")
