"""``suture demo``: every stage that exists, on the bundled fixture."""

from __future__ import annotations

from pathlib import Path

import click
from suture.cli.app import common, force_option, say
from suture.pipeline.demo import DemoOptions, run_demo


@click.command("demo", epilog="Example: suture demo out/demo")
@click.argument("out_dir", type=click.Path(file_okay=False, path_type=Path))
@force_option
@common
def demo_cmd(out_dir: Path, force: bool) -> None:
    """Run ingest, unwrap, inspect, seams, cluster, cage, validate, render and export on the bundled fixture into OUT_DIR."""
    run_demo(out_dir, DemoOptions(force), on_step=lambda s: say(f"{s.stage:<8} {s.message}"))
