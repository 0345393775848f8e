"""``suture build``: many assets through a pipeline of stages, cached, in parallel locally or on Dask."""

from __future__ import annotations

from pathlib import Path

import click
from suture.cli.app import common, ctx_obj, emit_json, json_option, say
from suture.cli.progress import BuildDisplay
from suture.pipeline.build import BuildFailed, BuildResult, load_config
from suture.pipeline.build.stage import STAGES, build

EPILOG = (
    "Example: suture build 'assets/**/*.{glb,gltf,obj,usd}' -o build/ "
    "--stages ingest,unwrap,seams,cluster,validate,export:glb -O unwrap.resolution=512"
)


@click.command("build", epilog=EPILOG)
@click.argument("inputs", nargs=-1)
@click.option(
    "-o", "--output", type=click.Path(file_okay=False, path_type=Path),
    help="Output folder (default: [build] output of suture.toml, else build).",
)  # fmt: skip
@click.option(
    "--stages",
    help=f"Comma-separated stages in order, formats after a colon (export:glb). Stages: {', '.join(STAGES)}.",
)
@click.option(
    "-O", "--option", "options", multiple=True, metavar="STAGE.FIELD=VALUE",
    help="A stage option (a field of its options object; lists comma-separated), e.g. cluster.thresholds=0.4,0.2,0.1.",
)  # fmt: skip
@click.option(
    "--config", "config_file", type=click.Path(dir_okay=False, path_type=Path),
    help="The suture.toml to read (default: ./suture.toml when there is one).",
)  # fmt: skip
@click.option(
    "--cache", type=click.Path(file_okay=False, path_type=Path),
    help="Cache folder, shareable over NFS (default: OUTPUT/.suture-cache).",
)  # fmt: skip
@click.option(
    "-j", "--jobs", type=click.IntRange(1, 1024), help="Local worker processes (default: the core count)."
)  # fmt: skip
@click.option(
    "--scheduler", metavar="ADDRESS", help="Run on this Dask scheduler (tcp://HOST:8786)."
)
@click.option(
    "--dask-local", type=click.IntRange(1, 1024), metavar="N",
    help="Run on a Dask LocalCluster of N worker processes.",
)  # fmt: skip
@click.option(
    "--report", type=click.Path(dir_okay=False, path_type=Path),
    help="Write the validate HTML report of every asset built (replaced on each build); needs the validate stage.",
)  # fmt: skip
@click.option("--dry-run", is_flag=True, help="Print what would run and why; build nothing.")
@click.option("--force", "-f", is_flag=True, help="Ignore the cache: run every stage.")
@json_option
@common
def build_cmd(inputs: tuple[str, ...], output: Path | None, stages: str | None, options: tuple[str, ...],
              config_file: Path | None, cache: Path | None, jobs: int | None, scheduler: str | None,
              dask_local: int | None, report: Path | None, dry_run: bool, force: bool, as_json: bool) -> None:  # fmt: skip
    """Build many assets: inputs (globs, or [build] of suture.toml) through a pipeline of stages,
    each (asset, stage) cached by a hash of what it reads, on local processes or Dask."""
    cfg = load_config(config_file, inputs=inputs, stages=stages, options=options, output=output, cache=cache,
                      jobs=jobs, scheduler=scheduler, dask_local=dask_local, report=report, dry_run=dry_run,
                      force=force)  # fmt: skip
    with BuildDisplay(ctx_obj().quiet or as_json) as display:
        r = build(cfg, display)
    if as_json:
        emit_json(r.report())
    elif dry_run:
        _say_plan(r)
    else:
        _say_summary(r)
    if r.failed:
        for f in r.failed:
            click.echo(f"suture: {f.asset} failed at {f.stage}: {f.error} (log: {f.log})", err=True)
        if as_json:  # the summary above says what failed
            raise SystemExit(BuildFailed.exit_code)
        raise BuildFailed(len(r.failed), len(r.assets))


def _say_plan(r: BuildResult) -> None:
    for a in r.assets:
        say(f"{a.name}: {a.status}")
        for s in a.stages:
            if s.status == "run":
                say(f"  {s.stage}: runs ({s.why})")
    runs = sum(s.status == "run" for a in r.assets for s in a.stages)
    say(f"{runs} stages would run, {r.cached} cached ({len(r.assets)} assets)")


def _say_summary(r: BuildResult) -> None:
    built = sum(a.status == "built" for a in r.assets)
    current = sum(a.status == "up to date" for a in r.assets)
    say(
        f"{len(r.assets)} assets: {built} built, {current} up to date, {len(r.failed)} failed; "
        f"{r.ran} stages ran, {r.cached} cached, in {r.seconds:.1f} s ({r.executor}) -> {r.output}"
    )
    if r.html_report is not None:
        say(f"validate report: {r.html_report}")
