"""``suture cluster``: per-triangle cluster ids from information-theoretic channels (thesis 5.2)."""

from __future__ import annotations

from pathlib import Path

import click
from suture.cli.app import cli, common, emit_json, force_option, json_option, say, warn
from suture.cli.progress import Progress
from suture.pipeline.core.errors import UsageError


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--thresholds must be comma-separated numbers, not '{text}'") from None


def write_preview(scene, ids, out: Path, force: bool) -> None:
    from suture.pipeline.cluster.preview import render_clusters
    from suture.pipeline.core.images import write_image
    from suture.pipeline.core.staging import check_writable

    check_writable(out, force)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_image(out, render_clusters(scene, ids))


@cli.command(
    "cluster",
    epilog="Example: suture cluster build/model --channels visibility,orientation --thresholds 0.4,0.2 --preview clusters.png",
)
@click.argument("asset", type=click.Path(path_type=Path))
@click.option(
    "--channels",
    default="visibility,orientation,stretch",
    show_default=True,
    help="Channels applied in sequence (visibility, orientation, stretch, material).",
)
@click.option(
    "--thresholds",
    default="0.5,0.3,0.1",
    show_default=True,
    help="One Jensen-Shannon threshold in [0, 1] per channel: 0 about one cluster per triangle, 1 one cluster.",
)
@click.option(
    "--viewpoints",
    default=42,
    show_default=True,
    type=click.IntRange(4, 1024),
    help="Viewpoints of the visibility channel.",
)
@click.option(
    "--max-seeds",
    default=64,
    show_default=True,
    type=click.IntRange(1, 100000),
    help="Most seeds the seed search picks per cluster and channel.",
)
@click.option("--no-smooth", is_flag=True, help="Skip boundary smoothing (5.2.3).")
@click.option(
    "--preview",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Also write a PNG picture of the clusters (alone on a clustered asset: just the picture).",
)
@force_option
@json_option
@common
def cluster_cmd(asset: Path, channels: str, thresholds: str, viewpoints: int, max_seeds: int, no_smooth: bool,
                preview: Path | None, force: bool, as_json: bool) -> None:  # fmt: skip
    """Cluster triangles (visibility, orientation, stretch, ...) into primvars:suture:clusterId in clusters.usda."""
    from suture.pipeline.cluster.clustering import ClusterOptions
    from suture.pipeline.cluster.stage import LAYER, cluster_asset, existing_ids
    from suture.pipeline.core.layers import root_layer_path

    root = root_layer_path(asset)
    ctx = click.get_current_context()
    defaults = all(
        ctx.get_parameter_source(p).name == "DEFAULT"
        for p in ("channels", "thresholds", "viewpoints", "max_seeds", "no_smooth")
    )
    if preview is not None and defaults and not force and (root.parent / LAYER).exists():
        found = existing_ids(root.parent)
        if found is not None:
            write_preview(*found, preview, force)
            say(f"wrote {preview}")
            return
    names = [c.strip() for c in channels.split(",") if c.strip()]
    progress = Progress(as_json or ctx.obj.quiet, "cluster")
    opts = ClusterOptions(max_seeds=max_seeds, smooth=not no_smooth)
    summary = cluster_asset(
        root.parent, names, _floats(thresholds), viewpoints, opts, force=force, progress=progress
    )
    progress.done()
    for w in summary["warnings"]:
        warn(w)
    if preview is not None:
        write_preview(summary["_scene"], summary["_ids"], preview, force)
    report = {k: v for k, v in summary.items() if not k.startswith("_")}
    report["preview"] = str(preview) if preview else None
    if as_json:
        emit_json(report)
        return
    say(
        f"{report['clusters']} clusters over {report['triangles']} triangles ({', '.join(report['channels'])}; thresholds {', '.join(map(str, report['thresholds']))}; {report['keyframes']} keyframe(s)) in {report['seconds']:.2f} s"
    )
    for m in report["meshes"]:
        say(f"  {m['mesh']}: {m['clusters']} clusters")
    say(f"wrote {report['layer']}" + (f" and {preview}" if preview else ""))
