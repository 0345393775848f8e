"""The click group, shared options and the error-to-exit-code mapping."""

from __future__ import annotations

import functools
import json
import sys
import traceback
from collections.abc import Callable

import click
from suture.pipeline.core.errors import SutureError

EXIT_INTERNAL = 4


class Context:
    """Per-invocation settings shared by the output helpers."""

    def __init__(self) -> None:
        self.quiet = False
        self.debug = False
        self.json = False


def ctx_obj() -> Context:
    ctx = click.get_current_context()
    if ctx.obj is None:
        ctx.obj = Context()
    return ctx.obj


def say(text: str) -> None:
    """A line of the command's report on stdout (suppressed by --quiet and --json)."""
    c = ctx_obj()
    if not c.quiet and not c.json:
        click.echo(text)


def warn(text: str) -> None:
    """A warning on stderr (suppressed by --quiet)."""
    if not ctx_obj().quiet:
        click.echo(f"suture: warning: {text}", err=True)


def emit_json(data: dict) -> None:
    click.echo(json.dumps(data, indent=2, sort_keys=True))


def common(fn: Callable) -> Callable:
    """Adds --quiet and --debug, and maps errors to one line and an exit code."""

    @click.option("--quiet", "-q", is_flag=True, help="Print nothing but errors.")
    @click.option("--debug", is_flag=True, help="Show tracebacks for errors.")
    @functools.wraps(fn)
    def wrapper(*args, quiet: bool, debug: bool, **kwargs):
        c = ctx_obj()
        c.quiet, c.debug = quiet, debug
        c.json = bool(kwargs.get("as_json", False))
        try:
            return fn(*args, **kwargs)
        except SutureError as e:
            if debug:
                traceback.print_exc()
            click.echo(f"suture: error: {e}", err=True)
            sys.exit(e.exit_code)
        except click.exceptions.ClickException:
            raise
        except KeyboardInterrupt:
            click.echo("suture: interrupted", err=True)
            sys.exit(130)
        except Exception as e:  # noqa: BLE001 - the one place that turns bugs into exit code 4
            if debug:
                traceback.print_exc()
            first = str(e).strip().splitlines()[0] if str(e).strip() else ""
            click.echo(
                f"suture: internal error: {type(e).__name__}: {first} (run with --debug for the traceback)",
                err=True,
            )
            sys.exit(EXIT_INTERNAL)

    return wrapper


def json_option(fn: Callable) -> Callable:
    return click.option(
        "--json", "as_json", is_flag=True, help="Print the report as JSON on stdout."
    )(fn)


def force_option(fn: Callable) -> Callable:
    return click.option("--force", "-f", is_flag=True, help="Replace existing outputs.")(fn)


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(package_name="suture", prog_name="suture")
def cli() -> None:
    """suture: meshes to production USD and glTF assets, with seam, cage and cluster stages.

    Exit codes: 0 ok, 1 validation failed, 2 usage (or output exists without
    --force), 3 bad input, 4 internal error.
    """
