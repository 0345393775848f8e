"""The asset commands: ingest, export, convert, unwrap, inspect, validate."""

from __future__ import annotations

from pathlib import Path

import click
from suture.cli.app import cli, common, emit_json, force_option, json_option, say, warn
from suture.cli.progress import Progress
from suture.pipeline import __version__, export, ingest
from suture.pipeline.core.errors import UsageError, ValidationFailed
from suture.pipeline.core.layers import root_layer_path, write_asset_dir

allow_external_option = click.option(
    "--allow-external", is_flag=True, help="Allow URIs that point outside the input file's folder."
)


def _load(path: str, allow_external: bool = False):
    asset = ingest.load(path, allow_external=allow_external)
    for w in asset.warnings:
        warn(f"{path}: {w}")
    return asset


@cli.command("ingest", epilog="Example: suture ingest model.glb -o build/model")
@click.argument("input", type=click.Path(dir_okay=False, path_type=str))
@click.option(
    "-o",
    "--output",
    "out",
    required=True,
    type=click.Path(path_type=str),
    help="Asset folder to write.",
)
@allow_external_option
@force_option
@json_option
@common
def ingest_cmd(input: str, out: str, allow_external: bool, force: bool, as_json: bool) -> None:
    """Read a mesh file into an asset folder (asset.usda over geom.usdc, textures/)."""
    asset = _load(input, allow_external)
    root = write_asset_dir(asset, Path(out), __version__, force=force)
    tris = sum(m.triangles.shape[0] for m in asset.meshes)
    if as_json:
        emit_json(
            {
                "asset": str(root),
                "meshes": len(asset.meshes),
                "triangles": tris,
                "textures": len(asset.textures),
                "warnings": asset.warnings,
            }
        )
    say(
        f"wrote {root} ({len(asset.meshes)} meshes, {tris} triangles, {len(asset.textures)} textures)"
    )


@cli.command("export", epilog="Example: suture export build/model -o dist/model.glb")
@click.argument("asset", type=click.Path(path_type=str))
@click.option(
    "-o",
    "--output",
    "out",
    required=True,
    type=click.Path(path_type=str),
    help="Output file: .glb .gltf .usda .usdc .usdz .obj",
)
@force_option
@common
def export_cmd(asset: str, out: str, force: bool) -> None:
    """Write an asset folder (or any supported file) as glTF, GLB, OBJ or one USD layer."""
    written = export.save(_load(asset), Path(out), force=force)
    say("wrote " + ", ".join(str(p) for p in written))


@cli.command("convert", epilog="Example: suture convert model.obj model.usdz")
@click.argument("input", type=click.Path(dir_okay=False, path_type=str))
@click.argument("output", type=click.Path(path_type=str))
@allow_external_option
@force_option
@common
def convert_cmd(input: str, output: str, allow_external: bool, force: bool) -> None:
    """Convert between any supported formats in one step (USD output is self-contained)."""
    if Path(output).suffix.lower() not in export.OUTPUT_FORMATS:
        raise UsageError(
            f"unsupported output format '{Path(output).suffix or output}' (supported: {', '.join(export.OUTPUT_FORMATS)})",
            output,
        )
    written = export.save(_load(input, allow_external), Path(output), force=force)
    say("wrote " + ", ".join(str(p) for p in written))


@cli.command("unwrap", epilog="Example: suture unwrap build/model --resolution 2048 --bake-field")
@click.argument("asset", type=click.Path(path_type=str))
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
@force_option
@json_option
@common
def unwrap_cmd(
    asset: str, resolution: int, padding: int, bake_field: bool, force: bool, as_json: bool
) -> None:
    """Give meshes without UVs an xatlas multi-chart atlas (all meshes with --force), in uv.usdc."""
    from suture.pipeline.unwrap import unwrap_asset

    root_layer_path(Path(asset))
    progress = Progress(bool(as_json) or click.get_current_context().obj.quiet, "unwrap")
    summary = unwrap_asset(
        Path(asset), resolution, padding, force=force, bake=bake_field, progress=progress
    )
    progress.done()
    if as_json:
        emit_json(summary)
        return
    for m in summary["meshes"]:
        tex = f", texture {m['texture']}" if m["texture"] else ""
        say(
            f"{m['mesh']}: {m['charts']} charts, utilization {m['utilization']:.1%}, L2 stretch {m['l2_stretch']:.3f} (max {m['max_stretch']:.3f}){tex}"
        )
    for p in summary["skipped"]:
        say(f"{p}: has UVs, kept (use --force to unwrap it too)")
    say(f"wrote {summary['layer']}" if summary["layer"] else "nothing to unwrap")


@cli.command("inspect", epilog="Example: suture inspect build/model --json")
@click.argument("asset", type=click.Path(path_type=str))
@allow_external_option
@json_option
@common
def inspect_cmd(asset: str, allow_external: bool, as_json: bool) -> None:
    """Report meshes, triangles, UV charts, seams, materials, textures, layers and defects."""
    from suture.pipeline.inspect import inspect_asset

    p = Path(asset)
    root = root_layer_path(p) if p.is_dir() else p
    report = inspect_asset(_load(asset, allow_external), root)
    if as_json:
        emit_json(report)
        return
    say(
        f"{asset}: {report['meshes_count']} meshes, {report['triangles']} triangles, {report['vertices']} vertices"
    )
    say(
        f"  UV sets {', '.join(report['uv_sets']) or '-'}; {report['uv_charts']} charts, {report['seam_edges']} seam edges"
    )
    say(
        f"  defects: {report['degenerate_triangles']} degenerate triangles, {report['nonmanifold_edges']} non-manifold edges, {report['boundary_edges']} boundary edges"
    )
    say(f"  materials: {', '.join(report['materials']) or '-'}")
    for t in report["textures"]:
        say(f"  texture {t['name']}: {t['width']}x{t['height']}")
    for layer in report["layers"]:
        say(f"  layer {layer['layer']}{'' if layer['exists'] else ' (missing)'}")
    b = report["bounds"]
    say(
        f"  bounds {tuple(round(x, 6) for x in b['min'])} .. {tuple(round(x, 6) for x in b['max'])}; metersPerUnit {report['meters_per_unit']}, upAxis {report['up_axis']}"
    )
    for m in report["meshes"]:
        say(
            f"  mesh {m['path'] or m['name']}: {m['triangles']} triangles, {m['vertices']} vertices, {m['uv_charts']} charts, {m['seam_edges']} seams"
        )


@cli.command(
    "validate", epilog="Example: suture validate build/model --json || echo 'asset is invalid'"
)
@click.argument("asset", type=click.Path(path_type=str))
@json_option
@common
def validate_cmd(asset: str, as_json: bool) -> None:
    """Run every USD validator and suture's primvar size checks; exit 1 when any fails."""
    from suture.pipeline.validate import validate_stage

    report = validate_stage(Path(asset))
    if as_json:
        emit_json(report)
    else:
        for line in report["usd_validation"] + report["primvar_sizes"]:
            click.echo(f"  {line}")
        say(f"{report['file']}: {'ok' if report['ok'] else 'FAILED'}")
    if not report["ok"]:
        raise ValidationFailed(
            f"{len(report['usd_validation']) + len(report['primvar_sizes'])} validation errors",
            report["file"],
        )
