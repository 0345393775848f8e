"""``suture seams``: continuity across UV seams (thesis chapter 3). So far: measure."""

from __future__ import annotations

from pathlib import Path

import click
from suture.cli.app import cli, common, emit_json, json_option, say


@cli.group("seams", epilog="Example: suture seams measure build/model --json")
def seams_group() -> None:
    """Texture continuity across UV seams."""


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
        for method in ("plain_bilinear", "dilation_2px", "continuity_map"):
            r = m[method]
            say(
                f"  {method:15s} RMS {r['rms']:.3f}  max {r['max']:.1f}  p95 edge mean {r['p95_edge_mean']:.3f}  edges > 1: {r['edges_above_1']:.1%}"
            )
