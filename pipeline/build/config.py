"""What a build is asked to do: ``[build]`` of suture.toml and the command line, as one frozen
``BuildOptions``; and stage options given as text or TOML values turned into their options objects."""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from suture.pipeline.core.errors import InputError, OptionError, UsageError

CONFIG = "suture.toml"
DEFAULT_OUTPUT = "build"
DEFAULT_STAGES = ("ingest", "unwrap", "seams", "cluster", "validate", "export:glb")
CACHE = ".suture-cache"


@dataclass(frozen=True)
class Override:
    """Stages and options for the inputs matching ``glob`` (relative to the build's root)."""

    glob: str
    stages: tuple[str, ...] | None = None  # None: the build's stages
    options: Mapping = field(default_factory=dict)  # {stage: {field: value}}, over the build's


@dataclass(frozen=True)
class BuildOptions:
    root: Path = Path(".")  # globs and relative paths are relative to it (suture.toml's folder)
    inputs: tuple[str, ...] = ()  # globs: ** and {a,b} allowed
    output: Path = Path(DEFAULT_OUTPUT)
    cache: Path | None = None  # default: OUTPUT/.suture-cache
    stages: tuple[str, ...] = DEFAULT_STAGES  # in order; a format after a colon (export:glb)
    options: Mapping = field(default_factory=dict)  # {stage: {field: value}}
    overrides: tuple[Override, ...] = ()  # later ones win
    jobs: int | None = None  # local worker processes (None: the core count)
    scheduler: str | None = None  # a Dask scheduler's address
    dask_local: int | None = None  # workers of a Dask LocalCluster
    dry_run: bool = False
    force: bool = False  # run every stage, whatever the cache holds
    report: Path | None = (
        None  # the validate HTML report of every asset validated, written after the build
    )
    config: Path | None = None  # the suture.toml read: what it gave is bad input when wrong
    # what the command line gave over it: "stages" and (stage, field) of each -O
    given: frozenset = frozenset()

    def __post_init__(self) -> None:
        if not self.inputs:
            raise UsageError("no inputs: give globs, or [build] inputs in suture.toml")
        if not self.stages:
            raise OptionError("BuildOptions", "stages", "is empty")
        if self.jobs is not None and not 1 <= self.jobs <= 1024:
            raise OptionError("BuildOptions", "jobs", f"must be 1..1024, not {self.jobs}")
        if self.dask_local is not None and not 1 <= self.dask_local <= 1024:
            raise OptionError(
                "BuildOptions", "dask_local", f"must be 1..1024, not {self.dask_local}"
            )
        if self.scheduler is not None and self.dask_local is not None:
            raise OptionError("BuildOptions", "scheduler", "and dask_local exclude each other")
        if self.scheduler is not None and "://" not in self.scheduler:
            raise OptionError("BuildOptions", "scheduler", f"must be an address like tcp://HOST:8786, not '{self.scheduler}'")  # fmt: skip

    @property
    def cache_dir(self) -> Path:
        return self.cache if self.cache is not None else self.output / CACHE


def load_config(
    file: Path | None = None,
    *,
    cwd: Path | None = None,
    inputs: tuple[str, ...] = (),
    stages: str | None = None,
    options: tuple[str, ...] = (),
    **settings,
) -> BuildOptions:
    """``BuildOptions`` from ``file`` (default ``cwd/suture.toml`` when there is one), with the
    command line's ``inputs``, comma-separated ``stages``, ``STAGE.FIELD=VALUE`` ``options`` and
    other ``settings`` (output, cache, jobs, ...; None: not given) over it. Relative paths in the
    file are relative to its folder, those of the command line to ``cwd``."""
    cwd = Path(cwd or Path.cwd()).resolve()
    file = file if file is not None else (cwd / CONFIG if (cwd / CONFIG).is_file() else None)
    base: dict = {}
    if file is not None:
        base = _read_toml(Path(file))
    root = Path(file).resolve().parent if file is not None else cwd
    kw: dict = {"root": root}
    if "inputs" in base:
        kw["inputs"] = tuple(_strings(base["inputs"], "inputs", file))
    if "output" in base:
        kw["output"] = root / str(base["output"])
    if "cache" in base:
        kw["cache"] = root / str(base["cache"])
    if "report" in base:
        kw["report"] = root / str(base["report"])
    if "stages" in base:
        kw["stages"] = tuple(_strings(base["stages"], "stages", file))
    kw["options"] = _stage_tables(base.get("options", {}), "options", file)
    overrides = base.get("override", [])
    if not isinstance(overrides, list):
        raise InputError("[[build.override]] must be an array of tables", file)
    kw["overrides"] = tuple(_override(o, file) for o in overrides)
    given: set = set()
    if inputs:
        kw["inputs"] = tuple(inputs)
        if file is None or root != cwd:
            kw["root"] = cwd
    if stages:
        kw["stages"] = tuple(s.strip() for s in stages.split(",") if s.strip())
        given.add("stages")
    for text in options:  # over the file's options and its overrides' too
        stage, name, value = _option_text(text)
        given.add((stage, name))
        kw["options"] = _set(kw["options"], stage, name, value)
        kw["overrides"] = tuple(dataclasses.replace(o, options=_set(o.options, stage, name, value)) for o in kw["overrides"])  # fmt: skip
    for name, value in settings.items():
        if value is not None:
            kw[name] = cwd / value if name in ("output", "cache", "report") else value
    kw.setdefault("output", root / DEFAULT_OUTPUT)
    if file is not None:
        kw["config"], kw["given"] = Path(file), frozenset(given)
    return BuildOptions(**kw)


def _set(options: Mapping, stage: str, name: str, value) -> dict:
    return {**options, stage: {**options.get(stage, {}), name: value}}


def _read_toml(path: Path) -> dict:
    try:
        import tomllib  # deferred: only a build reads suture.toml
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # deferred: as above
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as e:
        raise InputError(f"cannot read ({e.strerror})", path) from None
    except UnicodeDecodeError as e:
        raise InputError(f"not UTF-8 text ({e.reason} at byte {e.start})", path) from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"malformed TOML: {e}", path) from None
    build = doc.get("build")
    if not isinstance(build, dict):
        raise InputError("has no [build] table", path)
    known = {"inputs", "output", "cache", "report", "stages", "options", "override"}
    unknown = sorted(set(build) - known)
    if unknown:
        raise InputError(f"[build] has unknown key '{unknown[0]}' (known: {', '.join(sorted(known))})", path)  # fmt: skip
    return build


def _strings(value, what: str, file) -> list[str]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError(f"[build] {what} must be a string or a list of strings", file)
    return value


def _stage_tables(value, what: str, file) -> dict:
    if not isinstance(value, dict) or not all(isinstance(v, dict) for v in value.values()):
        raise InputError(f"[build] {what} must hold one table per stage ([build.{what}.unwrap])", file)  # fmt: skip
    return {k: dict(v) for k, v in value.items()}


def _override(value, file) -> Override:
    if not isinstance(value, dict) or not isinstance(value.get("glob"), str):
        raise InputError("each [[build.override]] needs a glob", file)
    stages = value.get("stages")
    return Override(
        glob=value["glob"],
        stages=None if stages is None else tuple(_strings(stages, "override stages", file)),
        options=_stage_tables(value.get("options", {}), "override.options", file),
    )


def _option_text(text: str) -> tuple[str, str, str]:
    target, eq, value = text.partition("=")
    stage, dot, name = target.strip().rpartition(".")
    if not eq or not dot or not stage or not name:
        raise OptionError("BuildOptions", "options", f"takes STAGE.FIELD=VALUE, not '{text}'")
    return stage, name.replace("-", "_"), value.strip()


def make_options(cls: type, values: Mapping, owner: str, hidden: tuple[str, ...] = ()):
    """``cls(**values)`` with each value (command-line text or a TOML value) converted to its
    field's type; unknown fields and ``hidden`` ones are refused, naming ``owner``."""
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.name not in hidden]
    kwargs = {}
    for name, value in values.items():
        if name not in names:
            raise OptionError(owner, name, f"is not an option (choose from {', '.join(names)})")
        kwargs[name] = coerce(hints[name], value, owner, name)
    return cls(**kwargs)


def coerce(hint, value, owner: str, name: str):
    """``value`` as type ``hint``: text is parsed ("0.4,0.1" for a tuple, "true" for a bool),
    TOML lists become tuples and integers floats where a float is wanted."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None or (isinstance(value, str) and value.lower() in ("none", "")):
            return None
        for a in options:
            try:
                return coerce(a, value, owner, name)
            except OptionError:
                continue
        raise OptionError(owner, name, f"cannot be '{value}'")
    if origin is tuple:
        args = typing.get_args(hint)
        items = value.split(",") if isinstance(value, str) else value
        if not isinstance(items, (list, tuple)):
            raise OptionError(owner, name, f"takes a list, not '{value}'")
        if len(args) > 1 and args[-1] is not Ellipsis:  # a fixed tuple: one type per item
            if len(items) != len(args):
                raise OptionError(owner, name, f"takes {len(args)} values, not {value!r}")
            return tuple(coerce(a, v.strip() if isinstance(v, str) else v, owner, name) for a, v in zip(args, items, strict=True))  # fmt: skip
        kind = args[0] if args else str
        return tuple(
            coerce(kind, v.strip() if isinstance(v, str) else v, owner, name) for v in items
        )
    if hint in (Mapping, dict):
        if not isinstance(value, Mapping):
            raise OptionError(owner, name, f"takes a table, not {value!r}")
        return dict(value)
    if hint is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in (
            "true",
            "yes",
            "1",
            "on",
            "false",
            "no",
            "0",
            "off",
        ):
            return value.lower() in ("true", "yes", "1", "on")
        raise OptionError(owner, name, f"takes true or false, not '{value}'")
    if hint in (int, float):
        try:
            if isinstance(value, bool):
                raise ValueError
            if hint is int and isinstance(value, float):
                raise ValueError
            return hint(value)
        except (ValueError, TypeError, OverflowError):
            raise OptionError(owner, name, f"takes a number, not '{value}'") from None
    if hint is str:
        if not isinstance(value, str):
            raise OptionError(owner, name, f"takes text, not {value!r}")
        return value
    if hint is Path:
        if not isinstance(value, str):
            raise OptionError(owner, name, f"takes a file name, not {value!r}")
        return Path(value)
    raise OptionError(owner, name, "cannot be set from a build")
