"""``suture view``: the asset in a web page whose shader samples the continuity maps."""

from __future__ import annotations

from pathlib import Path

import click
from suture.cli.app import common, emit_json, force_option, json_option, read_options, say
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.view import page_server
from suture.pipeline.view.stage import ViewOptions, view_asset


@click.command(
    "view",
    epilog="Examples: suture view build/model -o view.html; suture view build/model --serve",
)
@click.argument("asset", type=click.Path(path_type=Path))
@click.option(
    "-o", "--output", "out", default=None, type=click.Path(dir_okay=False, path_type=Path),
    help="The HTML page to write (self-contained: it fetches nothing).",
)  # fmt: skip
@click.option("--serve", is_flag=True, help="Serve the page on 127.0.0.1 and print its URL.")
@click.option(
    "--port", default=0, type=click.IntRange(0, 65535), help="Port for --serve (0: any free one)."
)
@click.option("--uv-set", default="st", show_default=True, help="The UV set the textures use.")
@click.option(
    "--baked", default=None, type=click.Path(file_okay=False, path_type=Path),
    help="Folder of MESH.png baked textures (default: ASSET/../baked when it exists).",
)  # fmt: skip
@read_options(missing=False)
@force_option
@json_option
@common
def view_cmd(asset: Path, out: Path | None, serve: bool, port: int, uv_set: str, baked: Path | None,
             read: ReadOptions, force: bool, as_json: bool) -> None:  # fmt: skip
    """Write a self-contained web page showing the asset, filtered plain, through the continuity
    maps (a WebGL2 shader) or with the baked texture, with cluster, seam and error overlays."""
    if out is None and not serve:
        raise click.UsageError("give -o PAGE.html, --serve, or both")
    r = view_asset(asset, out, ViewOptions(uv_set, baked, force, read))
    if as_json:
        emit_json(r.report())
    else:
        for m in r.meshes:
            say(
                f"  {m.name}: {m.triangles} triangles, "
                + (
                    f"{m.texture}, continuity map from {m.continuity_map}"
                    if m.texture
                    else "untextured"
                )
                + (f", baked {m.baked}" if m.baked else "")
            )
        if out is not None:
            say(f"wrote {r.output} ({r.bytes / 1e6:.1f} MB, {len(r.meshes)} meshes)")
    if serve:
        server = page_server(r.page, port)
        host, bound = server.server_address[:2]
        click.echo(f"serving http://{host}:{bound}/ (Ctrl-C stops)", err=as_json)
        try:
            server.serve_forever()
        except KeyboardInterrupt:
            pass
        finally:
            server.server_close()
