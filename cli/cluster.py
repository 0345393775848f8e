"""``suture cluster``: per-triangle cluster ids from information-theoretic channels (thesis 5.2)."""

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
from suture.pipeline.cluster import Tuning
from suture.pipeline.cluster.stage import LAYER, ClusterOptions, cluster_asset, preview_clusters
from suture.pipeline.core.errors import UsageError
from suture.pipeline.core.layers import root_layer_path
from suture.pipeline.core.read_options import ReadOptions

CLUSTERING_FLAGS = ("channels", "thresholds", "viewpoints", "max_seeds", "no_smooth")


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise UsageError(f"--thresholds must be comma-separated numbers, not '{text}'") from None


@click.command(
    "cluster",
    epilog="Example: suture cluster build/model --channels visibility,orientation --thresholds 0.4,0.2 --preview clusters.png",
)
@click.argument("asset", type=click.Path(path_type=Path))
@click.option(
    "--channels", default="visibility,orientation,stretch", show_default=True,
    help="Channels applied in sequence (visibility, orientation, stretch, material).",
)  # fmt: skip
@click.option(
    "--thresholds", default="0.5,0.3,0.1", show_default=True,
    help="One Jensen-Shannon threshold in [0, 1] per channel: 0 about one cluster per triangle, 1 one cluster.",
)  # fmt: skip
@click.option(
    "--viewpoints",
    default=42,
    show_default=True,
    type=click.IntRange(4, 1024),
    help="Viewpoints of the visibility channel.",
)
@click.option(
    "--max-seeds", default=64, show_default=True, type=click.IntRange(1, 100000),
    help="Most seeds the seed search picks per cluster and channel.",
)  # fmt: skip
@click.option("--no-smooth", is_flag=True, help="Skip boundary smoothing (5.2.3).")
@click.option(
    "--preview", type=click.Path(dir_okay=False, path_type=Path),
    help="Also write a PNG picture of the clusters (alone on a clustered asset: just the picture).",
)  # fmt: skip
@read_options
@force_option
@json_option
@common
def cluster_cmd(asset: Path, channels: str, thresholds: str, viewpoints: int, max_seeds: int, no_smooth: bool,
                preview: Path | None, read: ReadOptions, force: bool, as_json: bool) -> None:  # fmt: skip
    """Cluster triangles (visibility, orientation, stretch, ...) into primvars:suture:clusterId in clusters.usda."""
    root = root_layer_path(asset)
    ctx = click.get_current_context()
    only_preview = all(ctx.get_parameter_source(p).name == "DEFAULT" for p in CLUSTERING_FLAGS)
    if preview is not None and only_preview and not force and (root.parent / LAYER).exists():
        if preview_clusters(root.parent, preview, read=read):
            say(f"wrote {preview}")
            return
    opts = ClusterOptions(
        channels=tuple(c.strip() for c in channels.split(",") if c.strip()),
        thresholds=_floats(thresholds),
        viewpoints=viewpoints,
        tuning=Tuning(max_seeds=max_seeds, smooth=not no_smooth),
        preview=preview,
        force=force,
        read=read,
    )
    with progress_for("cluster") as progress:
        r = cluster_asset(root.parent, opts, progress)
    for w in r.warnings:
        warn(w)
    if as_json:
        emit_json(r.report())
        return
    say(
        f"{r.clusters} clusters over {r.triangles} triangles ({', '.join(r.channels)}; thresholds {', '.join(map(str, r.thresholds))}; {r.keyframes} keyframe(s)) in {r.seconds:.2f} s"
    )
    for m in r.meshes:
        say(f"  {m.mesh}: {m.clusters} clusters")
    say(f"wrote {r.layer}" + (f" and {preview}" if preview else ""))
