"""The click group, the shared options and output helpers, and the error-to-exit-code mapping."""

from __future__ import annotations

import functools
import importlib
import json
import os
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

import click
from suture.cli import interrupt
from suture.cli.progress import Progress
from suture.pipeline.core import limits
from suture.pipeline.core.errors import (
    LimitExceeded,
    MissingFile,
    OptionError,
    OutputExists,
    OutsidePath,
    StaleSidecar,
    SutureError,
)

EXIT_INTERNAL = 4
LIMIT_FLAGS = ("max_memory", "max_texture_pixels", "max_triangles")

# The commands, imported only when run (or listed by --help): each loads only the stages it uses.
COMMANDS = {
    "ingest": "suture.cli.commands:ingest_cmd",
    "export": "suture.cli.commands:export_cmd",
    "convert": "suture.cli.commands:convert_cmd",
    "unwrap": "suture.cli.commands:unwrap_cmd",
    "inspect": "suture.cli.commands:inspect_cmd",
    "validate": "suture.cli.validate:validate_cmd",
    "seams": "suture.cli.seams:seams_group",
    "cluster": "suture.cli.cluster:cluster_cmd",
    "render": "suture.cli.render:render_cmd",
    "cage": "suture.cli.cage:cage_group",
    "demo": "suture.cli.demo:demo_cmd",
    "build": "suture.cli.build:build_cmd",
    "view": "suture.cli.view:view_cmd",
}
# The first paragraph of each command's help: ``suture --help`` lists the commands from it without
# importing them (their stages' numpy, pxr, trimesh and scipy: 1.4 s); a test checks that it agrees
# with each command's own help.
SUMMARIES = {
    "ingest": "Read a mesh file into an asset folder (asset.usda over geom.usdc, textures/).",
    "export": "Write an asset folder (or any supported file) as glTF, GLB, OBJ or one USD layer.",
    "convert": "Convert between any supported formats in one step (USD output is self-contained).",
    "unwrap": "Give meshes without UVs an xatlas multi-chart atlas (all meshes with --all), in "
    "uv.usdc.",
    "inspect": "Report meshes, triangles, UV charts, seams, materials, textures, layers and defects.",
    "validate": "Validate USD assets and layers, glTF/GLB, OBJ, PLY, STL and OFF files (paths, "
    "folders, globs): every rule of the profile; exit 0 clean, 1 an error (or more warnings than "
    "--max-warnings), 3 an input that cannot be read.",
    "seams": "Texture continuity across UV seams.",
    "cluster": "Cluster triangles (visibility, orientation, stretch, ...) into "
    "primvars:suture:clusterId in clusters.usda.",
    "render": "Render an asset on Embree: the reference ray tracer or I-Render's interpolated passes.",
    "cage": "Multi-cage rigs: bind a mesh to closed cages, deform it by posed cages, show the blend "
    "regions.",
    "demo": "Run ingest, unwrap, inspect, seams, cluster, cage, validate, render and export on the "
    "bundled fixture into OUT_DIR.",
    "build": "Build many assets: inputs (globs, or [build] of suture.toml) through a pipeline of "
    "stages, each (asset, stage) cached by a hash of what it reads, on local processes or Dask.",
    "view": "Write a self-contained web page showing the asset, filtered plain, through the "
    "continuity maps (a WebGL2 shader) or with the baked texture, with cluster, seam and error "
    "overlays.",
}
# Helper processes a command starts before it is imported, so that their start-up overlaps its
# imports: validate's Khronos glTF validator (node and the validator's module, a tenth of a second
# on the other core, which the first glTF answer otherwise waits for).
PRESTART = {
    "validate": "suture.pipeline.validate.khronos:prestart",
    "build": "suture.pipeline.build.server:prestart",  # the workers' fork server
}
NO_WORK_FLAGS = {"-h", "--help", "--list-rules"}
# Commands whose process ends without the interpreter's teardown once their outputs are written (its
# atexit handlers still run, see ``cli.main.quick_exit``): freeing a run's pxr, numpy, OpenImageIO
# and model objects one by one, joining the libraries' thread pools and the final garbage
# collection take 0.1-0.3 s that nobody waits for.
QUICK_EXIT = {"render", "validate", "seams", "build"}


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


def flag_of(option: str) -> str:
    """The current command's flag for an options field: the click option of that name, else --name."""
    ctx = click.get_current_context(silent=True)
    for p in ctx.command.params if ctx is not None else ():
        if p.name == option and isinstance(p, click.Option):
            return max(p.opts, key=len)
    return "--" + option.replace("_", "-")


def message(e: SutureError) -> str:
    """The error's one line as the command line says it: the flag that changes the outcome added."""
    if isinstance(e, OptionError):
        text = f"{flag_of(e.option)} {e.problem}"
        return f"{e.path}: {text}" if e.path else text
    hint = {
        OutputExists: "use --force to replace it",
        OutsidePath: "refused; use --allow-external to read it"
        if _takes("allow_external")
        else "refused",
        StaleSidecar: "rebuild it with suture seams build --force",
    }
    for kind, text in hint.items():
        if isinstance(e, kind):
            return f"{e} ({text})"
    if isinstance(e, LimitExceeded):
        flag = f"--{e.limit.replace('_', '-')} or " if e.limit in LIMIT_FLAGS else ""
        return f"{e} (raise it with {flag}[limits] {e.limit} in suture.toml)"
    if isinstance(e, MissingFile) and e.authored and _takes("allow_missing"):
        return f"{e} (use --allow-missing to go on without it, keeping its path)"
    return str(e)


MAX_MESSAGE = 1000  # characters of an error line (a parser may quote a whole data URI)


def _one_line(text: str) -> str:
    """The message on one line, its middle cut where it runs over MAX_MESSAGE characters."""
    text = " ".join(text.split())
    if len(text) <= MAX_MESSAGE:
        return text
    half = MAX_MESSAGE // 2
    return f"{text[:half]} ... ({len(text) - 2 * half} characters left out) ... {text[-half:]}"


def _fail(code: int, text: str, path: str | None, as_json: bool) -> None:
    text = _one_line(text)
    if as_json:
        click.echo(
            json.dumps({"error": {"code": code, "message": text, "file": path}}, sort_keys=True)
        )
    click.echo(f"suture: {'internal ' if code == EXIT_INTERNAL else ''}error: {text}", err=True)
    sys.exit(code)


def _closed_stdout() -> None:
    """stdout's reader went away (``| head``): not an error for a command-line tool."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except OSError:
        pass
    sys.exit(0)


def common(fn: Callable) -> Callable:
    """Adds --quiet and --debug, and maps errors to one line and an exit code."""

    @click.option("--quiet", "-q", is_flag=True, help="Print nothing but errors.")
    @click.option("--debug", is_flag=True, help="Show tracebacks for errors.")
    @click.option(
        "--max-memory", metavar="SIZE", help="Largest array, image or file read (e.g. 8G)."
    )
    @click.option("--max-texture-pixels", metavar="N", help="Largest texture, width x height.")
    @click.option("--max-triangles", metavar="N", help="Most triangles of one input file.")
    @functools.wraps(fn)
    def wrapper(
        *args,
        quiet: bool,
        debug: bool,
        max_memory: str | None,
        max_texture_pixels: str | None,
        max_triangles: str | None,
        **kwargs,
    ):
        c = ctx_obj()
        c.quiet, c.debug = quiet, debug
        c.json = bool(kwargs.get("as_json", False))
        with interrupt.noted() as interrupted:
            try:
                result = guarded(
                    args, kwargs, debug, (max_memory, max_texture_pixels, max_triangles)
                )
            except SystemExit as e:
                if interrupted.is_set() and e.code != 130:
                    _interrupted()
                raise
            if interrupted.is_set():
                _interrupted()
            return result

    def guarded(args: tuple, kwargs: dict, debug: bool, limit_flags: tuple):
        c = ctx_obj()
        max_memory, max_texture_pixels, max_triangles = limit_flags
        try:
            chosen = limits.from_config(
                Path.cwd(),
                max_memory=max_memory,
                max_texture_pixels=max_texture_pixels,
                max_triangles=max_triangles,
            )
            with limits.applied(chosen):
                return fn(*args, **kwargs)
        except SutureError as e:
            if debug:
                traceback.print_exc()
            _fail(e.exit_code, message(e), e.path, c.json)
        except click.exceptions.ClickException:
            raise
        except KeyboardInterrupt:
            _interrupted()
        except BrokenPipeError:
            _closed_stdout()
        except Exception as e:  # noqa: BLE001 - the one place that turns bugs into exit code 4
            if debug:
                traceback.print_exc()
            first = str(e).strip().splitlines()[0] if str(e).strip() else ""
            _fail(
                EXIT_INTERNAL,
                f"{type(e).__name__}: {first} (run with --debug for the traceback)",
                None,
                c.json,
            )

    return wrapper


def _interrupted() -> None:
    click.echo("suture: interrupted", err=True)
    sys.exit(130)


def json_option(fn: Callable) -> Callable:
    return click.option(
        "--json", "as_json", is_flag=True, help="Print the report as JSON on stdout."
    )(fn)


def force_option(fn: Callable) -> Callable:
    return click.option("--force", "-f", is_flag=True, help="Replace existing outputs.")(fn)


def read_options(fn: Callable | None = None, *, missing: bool = True) -> Callable:
    """--allow-external and (unless ``missing`` is False: a command that needs every texture it
    reads) --allow-missing, handed to the command as ``read`` (ReadOptions)."""
    if fn is None:
        return functools.partial(read_options, missing=missing)
    from suture.pipeline.core.read_options import ReadOptions  # a dataclass: no reader imported

    @functools.wraps(fn)
    def wrapper(*args, allow_external: bool, allow_missing: bool = False, **kwargs):
        return fn(*args, read=ReadOptions(allow_external, allow_missing), **kwargs)

    if missing:
        wrapper = click.option(
            "--allow-missing",
            is_flag=True,
            help="A missing texture, material library or layer is a warning (its path kept).",
        )(wrapper)
    return click.option(
        "--allow-external",
        is_flag=True,
        help="Allow files named by the input outside its folder (absolute, ../, symlinks).",
    )(wrapper)


def _takes(option: str) -> bool:
    """Whether the current command has the option (a hint names only a flag it takes)."""
    ctx = click.get_current_context(silent=True)
    return ctx is not None and any(p.name == option for p in ctx.command.params)


def progress_for(title: str):
    """The stderr progress line of a long stage (off with --quiet, --json or when not a terminal)."""
    c = ctx_obj()
    return Progress(c.quiet or c.json, title)


class LazyGroup(click.Group):
    """A group whose commands are imported when used, so a command loads only what it needs."""

    # main's start-up: called once a command's module is imported; the command resolved last
    on_import: Callable[[], None] | None = None
    resolved: str | None = None

    def __init__(
        self, *args, lazy: dict[str, str], summaries: dict[str, str] | None = None, **kwargs
    ) -> None:
        super().__init__(*args, **kwargs)
        self.lazy = lazy
        self.summaries = summaries or {}

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(super().list_commands(ctx)) | set(self.lazy))

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The commands' list as click writes it, a lazy command's line from its summary (the
        command is not imported)."""
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = []
        for name in names:
            if name in self.lazy and name in self.summaries:  # shortened as click shortens help
                cmd = click.Command(name, help=self.summaries[name])
            else:
                cmd = self.get_command(ctx, name)
            if cmd is not None and not cmd.hidden:
                rows.append((name, cmd.get_short_help_str(limit)))
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def shell_complete(self, ctx: click.Context, incomplete: str) -> list:
        """The commands that start with ``incomplete`` and their short help, as click completes
        them, a lazy command's from its summary (a TAB imports no command), then the options."""
        from click.shell_completion import CompletionItem

        items = []
        for name in self.list_commands(ctx):
            if not name.startswith(incomplete):
                continue
            if name in self.lazy and name in self.summaries:
                cmd = click.Command(name, help=self.summaries[name])
            else:
                cmd = self.get_command(ctx, name)
            if cmd is not None and not cmd.hidden:
                items.append(CompletionItem(name, help=cmd.get_short_help_str()))
        return items + click.Command.shell_complete(self, ctx, incomplete)

    def resolve_command(self, ctx: click.Context, args: list[str]):
        name = args[0] if args else None
        if (
            name in PRESTART
            and len(args) > 1
            and not ctx.resilient_parsing
            and not NO_WORK_FLAGS & set(args[1:])
        ):
            module, attr = PRESTART[name].split(":")
            getattr(importlib.import_module(module), attr)()
        resolved = super().resolve_command(ctx, args)
        LazyGroup.resolved = resolved[0]
        return resolved

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name in self.lazy:
            module, attr = self.lazy[name].split(":")
            command = getattr(importlib.import_module(module), attr)
            if LazyGroup.on_import is not None:
                LazyGroup.on_import()
            return command
        return super().get_command(ctx, name)


@click.group(
    cls=LazyGroup,
    lazy=COMMANDS,
    summaries=SUMMARIES,
    context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100},
)
@click.version_option(package_name="suture", prog_name="suture")
def cli() -> None:
    """suture: meshes to production USD and glTF assets, with seam, cage and cluster stages.

    Exit codes: 0 ok, 1 validation failed, 2 usage (or output exists without
    --force), 3 bad input, 4 internal error.
    """
