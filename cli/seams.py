"""``suture seams``: continuity across UV seams (thesis chapter 3): build, measure, simulate, bake."""

from __future__ import annotations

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
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.seams.stage import (
    BakeOptions,
    BuildOptions,
    MeasureOptions,
    SimulateOptions,
    bake_asset,
    build_asset,
    measure_asset,
    simulate_asset,
)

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


@click.group("seams", epilog="Example: suture seams measure build/model --json")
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
    "--mirror-fix", is_flag=True,
    help="Charts sharing texture space (3.7) get their own texels: UV set st_bijective, a texture twice as wide.",
)  # fmt: skip
@read_options(missing=False)
@force_option
@json_option
@common
def build_cmd(asset: Path, uv_set: str, texture: str | None, resolution: int | None, border: int, mips: bool,
              mirror_fix: bool, read: ReadOptions, force: bool, as_json: bool) -> None:  # fmt: skip
    """Build the continuity map of every textured mesh: sidecar files in ASSET/textures and seams.usda."""
    opts = BuildOptions(uv_set, texture, resolution, border, mips, mirror_fix, force, read=read)
    with progress_for("seams build") as progress:
        r = build_asset(asset, opts, progress)
    if as_json:
        emit_json(r.report())
        return
    for m in r.maps:
        who = f"{len(m.meshes)} meshes ({', '.join(m.meshes)})" if m.meshes else m.mesh
        for w in m.warnings:
            warn(f"{who}: {w}")
        say(
            f"{who} level {m.level} ({m.texture} {m.size[0]}x{m.size[1]}): {m.seam_edges} seam edges, "
            f"{m.triangles} shared and {m.nonshared_triangles} non-shared sewing triangles, "
            f"{m.sidecar_bytes / 1e3:.0f} kB of sidecars, {m.seconds:.2f} s"
        )
    say(f"wrote {r.layer}")


@seams_group.command("measure", epilog="Example: suture seams measure build/model --json")
@click.argument("asset", type=click.Path(path_type=Path))
@click.option("--uv-set", default="st", show_default=True)
@read_options(missing=False)
@json_option
@common
def measure_cmd(asset: Path, uv_set: str, read: ReadOptions, as_json: bool) -> None:
    """Cross-seam RGB difference (0-255) of each textured mesh, plain bilinear, 2-pixel dilation, continuity map."""
    with progress_for("seams measure") as progress:
        r = measure_asset(asset, MeasureOptions(uv_set, read), progress)
    if as_json:
        emit_json(r.report())
        return
    for m in r.meshes:
        say(
            f"{m['mesh']} ({m['texture']} {m['size'][0]}x{m['size'][1]}, {m['seam_edges']} seam edges):"
        )
        for method in ("plain_bilinear", "dilation_2px", "baked", "continuity_map"):
            x = m[method]
            say(
                f"  {method:15s} RMS {x['rms']:.3f}  max {x['max']:.1f}  p95 edge mean {x['p95_edge_mean']:.3f}  edges > 1: {x['edges_above_1']:.1%}"
            )


@seams_group.command(
    "simulate", epilog="Example: suture seams simulate build/model -o gray_scott.png --steps 4000"
)
@click.argument("asset", type=click.Path(path_type=Path))
@output_option(
    "The pattern to write (.png or .exr): V of the Gray-Scott model, scaled to its maximum."
)
@mesh_option
@click.option("--steps", default=3000, show_default=True, type=click.IntRange(1, 1_000_000))
@click.option(
    "--through", type=click.Choice(["map", "plain"]), default="map", show_default=True,
    help="map: the stencil reads across seams through the Traveler's Map; plain: no flux across chart edges.",
)  # fmt: skip
@click.option("--seed", default=0, show_default=True, type=int)
@border_option
@read_options(missing=False)
@force_option
@json_option
@common
def simulate_cmd(asset: Path, out: Path, mesh: str | None, steps: int, through: str, seed: int, border: int,
                 read: ReadOptions, force: bool, as_json: bool) -> None:  # fmt: skip
    """Run Gray-Scott reaction-diffusion in texture space, reading across seams (thesis 3.6)."""
    opts = SimulateOptions(mesh, steps, through, seed, border, force, read)
    with progress_for("seams simulate") as progress:
        r = simulate_asset(asset, out, opts, progress)
    if as_json:
        emit_json(r.report())
        return
    say(
        f"wrote {r.output} ({r.size[0]}x{r.size[1]}, {r.steps} steps through {r.through} in {r.seconds:.1f} s; "
        f"V differs by {r.inward_seam_rms:.4f} RMS half a texel either side of the seams)"
    )


@seams_group.command(
    "bake",
    epilog="Example: suture seams bake build/model (every texture, rebound in bake.usda), or "
    "suture seams bake build/model -o build/model/textures/albedo_padded.png",
)
@click.argument("asset", type=click.Path(path_type=Path))
@click.option(
    "-o", "--output", "out", default=None, type=click.Path(dir_okay=False, path_type=Path),
    help="The padded texture to write (.png or .exr) when the asset (or --mesh) reads one texture; "
    "without it every texture is baked into ASSET/textures/STEM_baked.png and bake.usda rebinds the materials.",
)  # fmt: skip
@mesh_option
@border_option
@click.option(
    "--allow-chart-edits", is_flag=True,
    help="Also solve the chart texels that bilinear lookups on seams read (the least change in least "
    "squares), for atlases whose charts touch with no gutter; by default chart texels are untouched.",
)  # fmt: skip
@read_options(missing=False)
@force_option
@common
def bake_cmd(
    asset: Path, out: Path | None, mesh: str | None, border: int, allow_chart_edits: bool,
    read: ReadOptions, force: bool,
) -> None:  # fmt: skip
    """Write seam-aware padded copies of base-colour textures, each once for every mesh reading it:
    gutter texels filled from the twin chart and solved so plain bilinear filtering agrees across
    seams; chart texels are untouched unless --allow-chart-edits."""
    opts = BakeOptions(mesh, border, force, allow_chart_edits, read)
    with progress_for("seams bake") as progress:
        r = bake_asset(asset, out, opts, progress)
    for t in r.textures:
        e = t.chart_edits
        edits = (
            f"; {e.changed} of {e.texels} chart texels changed, by up to {e.max:.1f}/255 "
            f"({e.rms:.2f} RMS)"
            if allow_chart_edits
            else ""
        )
        say(
            f"wrote {t.output} ({t.size[0]}x{t.size[1]}, {len(t.meshes)} mesh{'es' if len(t.meshes) > 1 else ''}, "
            f"{t.border_texels} border texels from twin charts{edits})"
        )
    if out is None:
        say(f"wrote {r.output} (materials read the baked textures)")
