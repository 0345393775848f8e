"""``suture validate``: the CI gate over any number of inputs, with reports for CI servers."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import click
from suture.cli.app import common, ctx_obj, emit_json, force_option, json_option, progress_for, say
from suture.pipeline import ingest
from suture.pipeline.core.errors import UsageError
from suture.pipeline.core.staging import atomic_write_text, check_writable
from suture.pipeline.validate import PROFILES, THRESHOLDS, ValidateOptions, options_from_config
from suture.pipeline.validate.registry import markdown_table, ordered
from suture.pipeline.validate.stage import validate_paths


def _selectors(value: str | None) -> tuple[str, ...] | None:
    return None if value is None else tuple(s.strip() for s in value.split(",") if s.strip())


def _thresholds(items: tuple[str, ...]) -> tuple[tuple[str, float], ...]:
    out = []
    for item in items:
        name, eq, value = item.partition("=")
        try:
            out.append((name.strip(), float(value)))
        except ValueError:
            raise click.BadParameter(
                f"takes NAME=NUMBER, not '{item}'", param_hint="--threshold"
            ) from None
        if not eq:
            raise click.BadParameter(f"takes NAME=NUMBER, not '{item}'", param_hint="--threshold")
    return tuple(out)


def _list_rules(as_json: bool) -> None:
    if as_json:
        emit_json({"rules": [{"id": r.id, "category": r.category, "severity": r.severity,
                              "default": r.default, "inputs": list(r.kinds), "fixer": r.fixer is not None,
                              "description": r.description} for r in ordered()]})  # fmt: skip
    else:
        click.echo(markdown_table(), nl=False)


def _print(result) -> None:
    for a in result.assets:
        if not a.readable:
            say(f"{a.input}: unreadable: {a.problem}")
            continue
        say(
            f"{a.input}: {'ok' if a.ok else 'FAILED'} ({a.errors} errors, {a.warnings} warnings, {a.infos} infos)"
        )
        for f in a.findings:
            say(f"  {f.line()}")
        for c in a.fixes:
            say(f"  fix {c.rule} {c.location}: {c.change}")
        if a.fix_layer:
            say(f"  wrote {a.fix_layer}")
        elif a.fixes:
            say("  dry run: nothing written")
    t = result.totals
    say(f"{t['assets']} inputs: {t['failed']} failed, {t['unreadable']} unreadable; {t['errors']} errors, "
        f"{t['warnings']} warnings, {t['infos']} infos")  # fmt: skip


@click.command(
    "validate",
    epilog="Example: suture validate build/ models/*.glb -j 2 --junit validate.xml --html validate.html",
)
@click.argument("inputs", nargs=-1)
@click.option(
    "-j",
    "--jobs",
    type=click.IntRange(1, 256),
    default=None,
    help="Validate N inputs at a time, in worker processes.  [default: 1]",
)
@click.option(
    "--profile",
    type=click.Choice(list(PROFILES)),
    default=None,
    help="Rule set and thresholds: "
    + "; ".join(f"{p.name}: {p.description}" for p in PROFILES.values())
    + ".",
)
@click.option(
    "--select",
    default=None,
    metavar="RULES",
    help="Comma-separated rule ids, categories or codes to run instead of the profile's (ALL: every rule).",
)
@click.option("--extend-select", default=None, metavar="RULES", help="Rules to run in addition.")
@click.option(
    "--ignore",
    default=None,
    metavar="RULES",
    help="Rules (or codes below a rule) not to run or report.",
)
@click.option(
    "--threshold",
    "thresholds",
    multiple=True,
    metavar="NAME=VALUE",
    help=f"Override a threshold ({', '.join(THRESHOLDS)}); repeatable.",
)
@click.option(
    "--config",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Configuration file (default: the nearest suture.toml from the current folder up).",
)
@click.option("--isolated", is_flag=True, help="Ignore every suture.toml.")
@click.option(
    "--golden",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Folder of golden renders: render every input and compare it (render rules).",
)
@click.option(
    "--update-golden", is_flag=True, help="Write the golden renders instead of comparing."
)
@click.option(
    "--fix",
    is_flag=True,
    help="Apply the fixers into a fix layer over each USD input (ASSET/fix.usda, NAME.fix.usda).",
)
@click.option("--dry-run", is_flag=True, help="With --fix: report the changes, write nothing.")
@click.option(
    "--meters-per-unit",
    type=float,
    default=None,
    help="What --fix authors for a missing metersPerUnit.",
)
@click.option(
    "--up-axis",
    type=click.Choice(["Y", "Z"]),
    default=None,
    help="What --fix authors for a missing upAxis.",
)
@click.option(
    "--max-warnings",
    type=click.IntRange(0),
    default=None,
    help="Fail (exit 1) on more warnings than N.",
)
@click.option(
    "--junit",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write a JUnit XML report.",
)
@click.option(
    "--report-json",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the JSON report to a file.",
)
@click.option(
    "--html",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write a self-contained HTML report with pictures.",
)
@click.option(
    "--views",
    is_flag=True,
    help="With --html: write a suture view page of each input into REPORT_views/ beside the report "
    "and link it from the report.",
)
@click.option(
    "--list-rules",
    is_flag=True,
    help="List every rule (a Markdown table; with --json, JSON) and exit.",
)
@click.option("--allow-external", is_flag=True,
              help="Allow files named by an input outside its folder (absolute, ../, symlinks).")  # fmt: skip
@force_option
@json_option
@common
def validate_cmd(inputs, jobs, profile, select, extend_select, ignore, thresholds, config, isolated,
                 golden, update_golden, fix, dry_run, meters_per_unit, up_axis, max_warnings, junit,
                 report_json, html, views, list_rules, allow_external, force, as_json) -> None:  # fmt: skip
    """Validate USD assets and layers, glTF/GLB, OBJ, PLY, STL and OFF files (paths, folders, globs):
    every rule of the profile; exit 0 clean, 1 an error (or more warnings than --max-warnings),
    3 an input that cannot be read."""
    if list_rules:
        _list_rules(as_json)
        return
    if not inputs:
        raise UsageError("give at least one input (a file, folder or glob)")
    base = ValidateOptions() if isolated else options_from_config(config=config)
    given = {
        "jobs": jobs, "profile": profile, "select": _selectors(select), "golden": golden,
        "meters_per_unit": meters_per_unit, "up_axis": up_axis, "max_warnings": max_warnings,
    }  # fmt: skip
    changes = {k: v for k, v in given.items() if v is not None}
    changes["extend_select"] = base.extend_select + (_selectors(extend_select) or ())
    changes["ignore"] = base.ignore + (_selectors(ignore) or ())
    changes["thresholds"] = base.thresholds + _thresholds(thresholds)
    flags = {
        "update_golden": update_golden,
        "fix": fix,
        "dry_run": dry_run,
        "force": force,
        "pictures": html is not None,
    }
    changes |= {k: v for k, v in flags.items() if v}
    changes["read"] = ingest.ReadOptions(allow_external, allow_missing=True)  # missing: findings
    options = dataclasses.replace(base, **changes)
    if views and html is None:
        raise UsageError("--views needs --html (the report that links the pages)")
    views_dir = html.with_name(f"{html.stem}_views") if views else None
    for report in (junit, report_json, html, views_dir):
        if report is not None:
            check_writable(report, force)
    progress = progress_for("validate")
    result = validate_paths(list(inputs), options, progress)
    progress.done()
    if junit is not None:
        from suture.pipeline.validate.junit import write_junit  # deferred: xml, only when asked

        write_junit(result, junit)
    if report_json is not None:
        atomic_write_text(report_json, json.dumps(result.report(), indent=2, sort_keys=True) + "\n")
    if html is not None:
        links = None
        if views_dir is not None:
            # deferred: the view stage's imports (the cages stage's trimesh) are start-up time
            from suture.pipeline.view.stage import ViewOptions, report_pages

            readable = [(i, a.input) for i, a in enumerate(result.assets) if a.readable]
            # the pages follow the inputs' external files as validate did; a missing one is the
            # page's problem (validate's findings already name it)
            view = ViewOptions(force=force, read=ingest.ReadOptions(options.read.allow_external))
            pages = report_pages([name for _, name in readable], views_dir, view)
            links = {i: (p.href, p.problem) for (i, _), p in zip(readable, pages, strict=True)}
        from suture.pipeline.validate.html import write_html  # deferred: only when asked

        write_html(result, html, links)
    if as_json:
        emit_json(result.report())
    else:
        _print(result)
    for w in result.warnings:
        click.echo(f"suture: warning: {w}", err=True)
    for a in result.assets:
        if not a.readable:
            click.echo(f"suture: {a.input}: unreadable: {a.problem}", err=True)
        elif a.errors:
            click.echo(
                f"suture: {a.input}: FAILED ({a.errors} errors, {a.warnings} warnings)", err=True
            )
    if result.exit_code == 1 and not result.totals["errors"] and not ctx_obj().quiet:
        click.echo(
            f"suture: {result.totals['warnings']} warnings, more than the {result.max_warnings} allowed",
            err=True,
        )
    raise SystemExit(result.exit_code)
