"""``suture render``: validation images, reference (Embree ray tracing) or I-Render (thesis 5.3)."""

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
from suture.pipeline.core.errors import UsageError
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.render.stage import (
    AOVS,
    MODES,
    RenderOptions,
    compare,
    render_views,
    view_path,
)


def _background(text: str) -> tuple[float, ...]:
    if text == "transparent":
        return (0.0, 0.0, 0.0, 0.0)
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) not in (3, 4):
        raise UsageError(f"--background takes r,g,b (linear, 0..1) or 'transparent', not '{text}'")
    return tuple(v) if len(v) == 4 else (*v, 1.0)


class PassesType(click.ParamType):
    """A pass count or "auto"."""

    name = "N|auto"

    def convert(self, value, param, ctx):
        if isinstance(value, int) or value == "auto":
            return value
        try:
            return int(value)
        except ValueError:
            self.fail(f"takes a number or 'auto', not '{value}'", param, ctx)


@click.command(
    "render",
    epilog="Example: suture render build/model -o shot.png --mode irender --width 1025 --height 1025 --stats stats.json",
)
@click.argument("asset", type=click.Path(path_type=Path))
@click.option(
    "-o",
    "--output",
    "out",
    required=True,
    type=click.Path(path_type=Path),
    help="Image (.exr linear, .png sRGB), or a folder with --compare.",
)
@click.option("--mode", type=click.Choice(MODES), default="reference", show_default=True)
@click.option(
    "--passes", default="auto", show_default=True, type=PassesType(),
    help="I-Render passes (1..5) or auto (pass control).",
)  # fmt: skip
@click.option("--width", default=512, show_default=True, type=click.IntRange(1, 16384))
@click.option("--height", default=512, show_default=True, type=click.IntRange(1, 16384))
@click.option(
    "--view",
    "views",
    multiple=True,
    help="front, back, left, right, top, iso or orbit:DEGREES (default: the asset's camera, else iso); "
    "repeat it for several views of one load, each written to OUTPUT with {view} replaced by its name.",
)
@click.option(
    "--fov",
    default=35.0,
    show_default=True,
    type=click.FloatRange(0, 180, min_open=True, max_open=True),
    help="Vertical field of view in degrees (framed views).",
)
@click.option(
    "--distance",
    default=1.0,
    show_default=True,
    type=click.FloatRange(0, min_open=True),
    help="Framed views: camera distance relative to the framing distance (0.5 is twice as close).",
)
@click.option("--shadow-samples", default=16, show_default=True, type=click.IntRange(0, 4096))
@click.option("--ao-samples", default=16, show_default=True, type=click.IntRange(0, 4096))
@click.option(
    "--ao-radius",
    default=0.0,
    show_default=True,
    type=click.FloatRange(0),
    help="AO ray length (0: a quarter of the scene radius).",
)
@click.option(
    "--background",
    default="0.05,0.05,0.06",
    show_default=True,
    help="r,g,b in linear 0..1, or 'transparent'.",
)
@click.option(
    "--time",
    "time_code",
    type=float,
    default=None,
    help="USD time code to render (default: the first time sample, if any).",
)
@click.option(
    "--aov",
    type=click.Choice(AOVS),
    default="beauty",
    show_default=True,
)
@click.option(
    "--stats",
    "stats_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write render statistics as JSON.",
)
@click.option(
    "--compare",
    "compare_flag",
    is_flag=True,
    help="Write reference and I-Render images, the FLIP error map and compare.json into OUTPUT.",
)
@click.option("--threads", default=2, show_default=True, type=click.IntRange(1, 256))
@read_options
@force_option
@json_option
@common
def render_cmd(asset: Path, out: Path, mode: str, passes: int | str, width: int, height: int, views: tuple[str, ...], fov: float, distance: float,
               shadow_samples: int, ao_samples: int, ao_radius: float, background: str, time_code: float | None, aov: str,
               stats_path: Path | None, compare_flag: bool, threads: int, read: ReadOptions, force: bool, as_json: bool) -> None:  # fmt: skip
    """Render an asset on Embree: the reference ray tracer or I-Render's interpolated passes."""
    opts = RenderOptions(width=width, height=height, mode=mode, passes=passes, view=views[0] if views else None, fov=fov, distance=distance,
                         shadow_samples=shadow_samples, ao_samples=ao_samples, ao_radius=ao_radius,
                         background=_background(background), time=time_code, threads=threads, aov=aov, force=force, read=read)  # fmt: skip
    if compare_flag:
        if len(views) > 1:
            raise UsageError("--compare renders one view; give --view once")
        with progress_for("render --compare") as progress:
            rep = compare(asset, out, opts, progress)
        for w in rep.irender.get("warnings", ()):
            warn(f"{asset}: {w}")
        if as_json:
            emit_json(rep.report())
            return
        say(f"wrote {out}/reference.png, irender.png, error.png, mask.png, compare.json")
        say(
            f"{rep.psnr_text}, mean FLIP {rep.mean_flip} (worst 16x16 tile {rep.worst_tile_flip}), {rep.passes} passes, evaluated {rep.evaluated_fraction:.1%}, speedup {rep.speedup}x"
        )
        return
    with progress_for("render") as progress:
        renders = render_views(asset, out, opts, views, stats_path, progress)
    for w in renders[0].stats.get("warnings", ()):  # one load: every view's warnings are these
        warn(f"{asset}: {w}")
    if as_json:
        emit_json(renders[0].stats if len(renders) == 1 else {"views": [r.stats for r in renders]})
        return
    for r in renders:
        stats, view = r.stats, r.stats.get("view")
        extra = (
            f", {stats['passes']} passes ({stats['pass_control']['reason']})"
            if "pass_control" in stats
            else ""
        )
        say(
            f"wrote {r.path} ({width}x{height} {mode}{extra}; {stats['rays']['total']} rays in {stats['seconds']['render']:.2f} s)"
        )
        if stats["clusters"] != "asset" and mode == "irender":
            say(f"  clusters: {stats['clusters']}")
        if stats_path:
            say(f"wrote {view_path(stats_path, view or opts.view)}")
