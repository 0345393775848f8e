"""``suture seams``: continuity across UV seams (thesis chapter 3): build, measure, bake."""

from __future__ import annotations

from pathlib import Path

import click
from suture.cli.app import cli, common, emit_json, force_option, json_option, say
from suture.cli.progress import Progress

border_option = click.option(
    "--border",
    default=2,
    show_default=True,
    type=click.IntRange(1, 64),
    help="Traveler's Map security-border width in texels.",
)
mesh_option = click.option(
    "--mesh", default=None, help="Prim path of the textured mesh (optional when there is one)."
)


def output_option(help_text: str):
    """The required ``-o/--output`` image file of a command."""
    return click.option(
        "-o",
        "--output",
        "out",
        required=True,
        type=click.Path(dir_okay=False, path_type=Path),
        help=help_text,
    )


@cli.group("seams", epilog="Example: suture seams measure build/model --json")
def seams_group() -> None:
    """Texture continuity across UV seams."""


@seams_group.command("build", epilog="Example: suture seams build build/model --mips")
@click.argument("asset", type=click.Path(path_type=Path))
@click.option("--uv-set", default="st", show_default=True)
@click.option(
    "--texture",
    default=None,
    help="Only the meshes using this base-colour texture (file name or path).",
)
@click.option(
    "--resolution",
    type=click.IntRange(4, 16384),
    default=None,
    help="Build for an N x N texture instead of the texture's own size.",
)
@border_option
@click.option(
    "--mips", is_flag=True, help="Also build every mip level (halvings down to 8 texels)."
)
@click.option(
    "--mirror-fix",
    is_flag=True,
    help="Charts sharing texture space (3.7) get their own texels: UV set st_bijective, a texture twice as wide.",
)
@force_option
@json_option
@common
def build_cmd(
    asset: Path,
    uv_set: str,
    texture: str | None,
    resolution: int | None,
    border: int,
    mips: bool,
    mirror_fix: bool,
    force: bool,
    as_json: bool,
) -> None:
    """Build the continuity map of every textured mesh: sidecar files in ASSET/textures and seams.usda."""
    from suture.pipeline.seams.stage import build_asset

    progress = Progress(as_json or click.get_current_context().obj.quiet, "seams build")
    report = build_asset(
        asset, uv_set, texture, resolution, border, mips, force, progress, mirror_fix
    )
    progress.done()
    if as_json:
        emit_json(report)
        return
    for m in report["maps"]:
        for w in m["warnings"]:
            click.echo(f"suture: warning: {m['mesh']}: {w}", err=True)
        say(
            f"{m['mesh']} level {m['level']} ({m['texture']} {m['size'][0]}x{m['size'][1]}): {m['seam_edges']} seam edges, "
            f"{m['triangles']} shared and {m['nonshared_triangles']} non-shared sewing triangles, "
            f"{m['sidecar_bytes'] / 1e3:.0f} kB of sidecars, {m['seconds']:.2f} s"
        )
    say(f"wrote {report['layer']}")


@seams_group.command("measure", epilog="Example: suture seams measure build/model --json")
@click.argument("asset", type=click.Path(path_type=Path))
@click.option("--uv-set", default="st", show_default=True)
@json_option
@common
def measure_cmd(asset: Path, uv_set: str, as_json: bool) -> None:
    """Cross-seam RGB difference (0-255) of each textured mesh, plain bilinear, 2-pixel dilation, continuity map."""
    from suture.pipeline import ingest
    from suture.pipeline.core.errors import UsageError
    from suture.pipeline.seams.measure import measure_asset

    report = measure_asset(ingest.load(asset), uv_set)
    if not report["meshes"]:
        raise UsageError(
            f"no mesh with seams and a base-colour texture on UV set '{uv_set}'", asset
        )
    if as_json:
        emit_json(report)
        return
    for m in report["meshes"]:
        say(
            f"{m['mesh']} ({m['texture']} {m['size'][0]}x{m['size'][1]}, {m['seam_edges']} seam edges):"
        )
        for method in ("plain_bilinear", "dilation_2px", "baked", "continuity_map"):
            r = m[method]
            say(
                f"  {method:15s} RMS {r['rms']:.3f}  max {r['max']:.1f}  p95 edge mean {r['p95_edge_mean']:.3f}  edges > 1: {r['edges_above_1']:.1%}"
            )


@seams_group.command(
    "simulate",
    epilog="Example: suture seams simulate build/model -o gray_scott.png --steps 4000",
)
@click.argument("asset", type=click.Path(path_type=Path))
@output_option(
    "The pattern to write (.png or .exr): V of the Gray-Scott model, scaled to its maximum."
)
@mesh_option
@click.option("--steps", default=3000, show_default=True, type=click.IntRange(1, 1_000_000))
@click.option(
    "--through",
    type=click.Choice(["map", "plain"]),
    default="map",
    show_default=True,
    help="map: the stencil reads across seams through the Traveler's Map; plain: no flux across chart edges.",
)
@click.option("--seed", default=0, show_default=True, type=int)
@border_option
@force_option
@json_option
@common
def simulate_cmd(
    asset: Path,
    out: Path,
    mesh: str | None,
    steps: int,
    through: str,
    seed: int,
    border: int,
    force: bool,
    as_json: bool,
) -> None:
    """Run Gray-Scott reaction-diffusion in texture space, reading across seams (thesis 3.6)."""
    import time

    import numpy as np
    from suture.pipeline import ingest
    from suture.pipeline.core.images import write_image
    from suture.pipeline.core.staging import check_writable
    from suture.pipeline.seams.sewing import ContinuityMap
    from suture.pipeline.seams.simulate import inward_seam_difference, simulate

    check_writable(out, force)
    cmap = ContinuityMap.load(asset, mesh)
    t = time.perf_counter()
    progress = Progress(as_json or click.get_current_context().obj.quiet, "seams simulate")
    field = simulate(cmap.travelers(border), steps, through, seed, progress=progress)
    progress.done()
    seconds = time.perf_counter() - t
    peak = float(field.max())
    img = np.repeat((field / peak if peak > 0 else field)[..., None], 3, axis=2)
    write_image(out, img, "float" if out.suffix.lower() == ".exr" else "uint8")
    target = next(
        m for m in ingest.load(asset).meshes if m.path == cmap.mesh_path or m.name == cmap.mesh_path
    )
    rep = {
        "output": str(out), "steps": steps, "through": through, "seconds": round(seconds, 3),
        "size": [cmap.width, cmap.height],
        "inward_seam_rms": round(inward_seam_difference(field, target, cmap.pairs), 5),
    }  # fmt: skip
    if as_json:
        emit_json(rep)
        return
    say(
        f"wrote {out} ({cmap.width}x{cmap.height}, {steps} steps through {through} in {seconds:.1f} s; "
        f"V differs by {rep['inward_seam_rms']:.4f} RMS half a texel either side of the seams)"
    )


@seams_group.command(
    "bake",
    epilog="Example: suture seams bake build/model -o build/model/textures/albedo_padded.png",
)
@click.argument("asset", type=click.Path(path_type=Path))
@output_option("The padded texture to write (.png or .exr).")
@mesh_option
@border_option
@force_option
@common
def bake_cmd(asset: Path, out: Path, mesh: str | None, border: int, force: bool) -> None:
    """Write a seam-aware padded copy of the base-colour texture: gutter texels filled from the twin chart
    and solved so plain bilinear filtering agrees across seams; chart texels are untouched."""
    from suture.pipeline.core.images import write_image
    from suture.pipeline.core.staging import check_writable
    from suture.pipeline.seams.bake import bake_solved
    from suture.pipeline.seams.sewing import ContinuityMap

    check_writable(out, force)
    cmap = ContinuityMap.load(asset, mesh)
    tm = cmap.travelers(border)
    write_image(
        out,
        bake_solved(cmap.texture, cmap.pairs, tm, cmap.wrap),
        "float" if out.suffix.lower() == ".exr" else "uint8",
    )
    say(
        f"wrote {out} ({cmap.width}x{cmap.height}, {int((tm.seam >= 0).sum())} border texels from twin charts)"
    )
