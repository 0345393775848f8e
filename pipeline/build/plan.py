"""Planning a build: each asset's stages with their options objects and cache keys, and whether
the asset's output folder is already what they make.

A stage's key is the BLAKE3 of: suture's version, the stage and its options, the bytes of the files
its options name, the stages before it (the root layer lists their layers), the keys of the stages
whose output it reads (all of them, or for a geometry reader only those changing geometry: ingest,
unwrap), for ingest the source's bytes with every non-image file it references and the images'
names, and for a stage reading textures (seams, bake, render, validate, export) the images' bytes.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from suture.pipeline.build.cache import MANIFEST, digest_json, unchanged
from suture.pipeline.build.config import make_options
from suture.pipeline.build.inputs import Source
from suture.pipeline.core.errors import InputError, OptionError, UsageError
from suture.pipeline.core.results import plain


@dataclass(frozen=True)
class Call:
    """What a stage's ``run`` gets: the asset's output folder (``asset/`` in it is the asset)."""

    folder: Path
    source: Source
    options: object  # the stage's options object (None for a stage without)
    files: dict  # {option: Path} of the build-level file options (cage: cages)
    fmt: str | None  # after the colon: export:glb
    progress: Callable[[int, int, str], None] | None = None

    @property
    def asset(self) -> Path:
        return self.folder / "asset"


class Stage:
    """One kind of build stage: subclasses name their options type and run it."""

    name = ""
    geometry = False  # what it writes changes the geometry later stages read
    reads = "all"  # "all" earlier stages' output, or only "geometry"
    textures = False  # reads the images' bytes
    formats: tuple[str, ...] = ()  # after the colon; the first is the default
    hidden: tuple[str, ...] = ("force", "read")  # options fields a build does not set
    # build-level options naming a file (not on the options type)
    file_options: tuple[str, ...] = ()
    required: tuple[str, ...] = ()  # of those, the ones that must be given

    def options_type(self) -> type | None:
        return None

    def run(self, call: Call) -> tuple[str, object]:
        """Runs on ``call.asset``; returns (ran or skipped, the stage's result or a reason)."""
        raise NotImplementedError


@dataclass(frozen=True)
class StageJob:
    label: str
    stage: Stage
    fmt: str | None
    options: object
    files: dict  # {option: absolute Path}
    key: str
    material: dict = field(compare=False)  # what the key was made of, for the reasons


@dataclass(frozen=True)
class AssetJob:
    source: Source
    relative: str  # the source relative to the build's root
    folder: Path  # output/NAME
    stages: tuple[StageJob, ...]
    inputs: dict  # {path relative to the build's root: digest} of every file the keys read
    config: str  # digest of the asset's stages and options as given
    images: dict = field(default_factory=dict)  # {image relative to the source: digest}


def parse_label(label: str, stages: dict[str, Stage]) -> tuple[Stage, str | None]:
    name, _, fmt = label.partition(":")
    stage = stages.get(name)
    if stage is None:
        raise OptionError("BuildOptions", "stages", f"has unknown stage '{name}' (choose from {', '.join(stages)})")  # fmt: skip
    if stage.formats:
        fmt = fmt or stage.formats[0]
        if fmt not in stage.formats:
            raise OptionError("BuildOptions", "stages", f"has '{label}': {name} writes {', '.join(stage.formats)}")  # fmt: skip
    elif fmt:
        raise OptionError("BuildOptions", "stages", f"has '{label}': {name} takes no format")
    return stage, fmt or None


def check_labels(labels: tuple[str, ...], stages: dict[str, Stage]) -> None:
    for label in labels:
        parse_label(label, stages)
    if labels[0].partition(":")[0] != "ingest":
        raise OptionError("BuildOptions", "stages", f"must start with ingest, not '{labels[0]}'")
    if len(set(labels)) != len(labels):
        raise OptionError("BuildOptions", "stages", "names a stage twice")


def config_digest(labels: tuple[str, ...], options: dict, version: str) -> str:
    """The asset's stages and options as given (before types are known)."""
    return digest_json({"suture": version, "stages": list(labels), "options": {k: options.get(k.partition(":")[0], {}) for k in labels}})  # fmt: skip


def up_to_date(
    folder: Path, config: str, root: Path, digests: Callable[[Path], str]
) -> dict | None:
    """The manifest of ``folder`` when its last build had this ``config``, every input it read
    still has the same bytes and every output is in place; else None."""
    manifest = read_manifest(folder)
    if manifest is None or manifest.get("config") != config:
        return None
    for path, digest in manifest["inputs"].items():
        if digests(root / path) != digest:
            return None
    return manifest if unchanged(folder, manifest["files"]) else None


def read_manifest(folder: Path) -> dict | None:
    try:
        return json.loads((folder / MANIFEST).read_text())
    except (OSError, ValueError):
        return None


@dataclass(frozen=True)
class Request:
    """An asset to plan (in the build's process for a dry run or Dask, else in the worker, so the
    build's process imports no stage)."""

    source: Source
    relative: str  # the source relative to the build's root
    folder: Path  # output/NAME
    labels: tuple[str, ...]
    options: dict  # {stage: {field: value}} as given
    root: Path
    version: str
    stages: dict[str, Stage]
    # where in suture.toml each of ``options`` came from (build.stage._for_asset), and the file
    origins: dict = field(default_factory=dict)
    config: Path | None = None


def plan_asset(req: Request, digests: Callable[[Path], str]) -> AssetJob:
    """The asset's stage jobs with their options objects and keys."""
    source, folder, labels, options, stages = req.source, req.folder, req.labels, req.options, req.stages  # fmt: skip
    root, version = req.root, req.version
    check_labels(labels, stages)

    def file_digest(p: Path) -> str:
        return digests(p) if p.is_file() else "missing"

    def rel(p: Path, base: Path) -> str:
        try:
            return p.relative_to(base).as_posix()
        except ValueError:
            return p.as_posix()

    base = source.path.parent

    def key(p: Path) -> str:
        return rel(p, root.resolve())

    inputs = {key(source.path): file_digest(source.path)}
    refs = {rel(p, base): file_digest(p) for p in source.files}
    textures = {rel(p, base): file_digest(p) for p in source.textures}
    inputs |= {key(p): file_digest(p) for p in source.files + source.textures}
    jobs: list[StageJob] = []
    for i, label in enumerate(labels):
        stage, fmt = parse_label(label, stages)
        given = dict(options.get(stage.name, {}))
        files = {}
        for name in stage.file_options:
            if name in given:
                files[name] = (root / str(given.pop(name))).resolve()
            elif name in stage.required:
                raise UsageError(f"stage option {stage.name}.{name} is required (the {name} file)")
        cls = stage.options_type()
        obj = None
        try:
            if cls is not None:
                obj = _resolve_paths(make_options(cls, given, stage.name, stage.hidden), root)
            elif given:
                raise OptionError(stage.name, next(iter(given)), "is not an option (the stage takes none)")  # fmt: skip
        except OptionError as e:  # named as -O and suture.toml name it, not as the class does
            where = req.origins.get((stage.name, e.option))
            if where is not None:  # the file's value: bad input, named where it is
                raise InputError(f"{where} options.{stage.name}.{e.option} {e.problem}", req.config) from None  # fmt: skip
            raise UsageError(f"stage option {stage.name}.{e.option} {e.problem}") from None
        file_digests = {name: file_digest(p) for name, p in sorted(files.items())}
        opt_files = _option_files(obj)
        file_digests |= {f"options.{k}": file_digest(p) for k, p in opt_files.items()}
        inputs |= {key(p): file_digest(p) for p in (*files.values(), *opt_files.values())}
        material = {
            "suture": version,
            "stage": label,
            "options": _options_json(obj),
            "files": file_digests,
            "layers": list(labels[:i]),
            "upstream": {j.label: j.key for j in jobs if stage.reads == "all" or j.stage.geometry},
        }
        if i == 0:
            material["source"] = {"name": source.path.name, "bytes": inputs[key(source.path)],
                                  "files": refs, "textures": sorted(textures)}  # fmt: skip
        if stage.textures:
            material["textures"] = textures
        jobs.append(StageJob(label, stage, fmt, obj, files, digest_json(material), material))
    return AssetJob(
        source,
        req.relative,
        folder,
        tuple(jobs),
        inputs,
        config_digest(labels, options, version),
        textures,
    )


def _resolve_paths(obj, root: Path):
    """The options object with relative Path fields made relative to the build's root."""
    changes = {k: (root / v).resolve() for k, v in vars(obj).items() if isinstance(v, Path) and not v.is_absolute()}  # fmt: skip
    return type(obj)(**{**vars(obj), **changes}) if changes else obj


def _option_files(obj) -> dict[str, Path]:
    return {k: v for k, v in vars(obj).items() if isinstance(v, Path)} if obj is not None else {}


def _options_json(obj):
    """The options as JSON for the key: file paths left out (their bytes are in the key)."""
    if obj is None:
        return None
    return {k: v for k, v in plain(obj).items() if not isinstance(getattr(obj, k), Path)}


def why(job: StageJob, old: dict | None, force: bool) -> str:
    """Why a stage runs: what changed since the last build of the asset (``old``: its manifest)."""
    if force:
        return "--force"
    before = (old or {}).get("stages", {}).get(job.label)
    if before is None:
        return "not built before"
    a, b = job.material, before["material"]
    out = []
    sa, sb = a.get("source", {}), b.get("source", {})
    if sa.get("bytes") != sb.get("bytes"):
        out.append(f"source {sa['name']} changed")
    out += [f"file {k} changed" for k, d in sa.get("files", {}).items() if d != sb.get("files", {}).get(k)]  # fmt: skip
    out += [f"texture {k} changed" for k, d in a.get("textures", {}).items() if d != b.get("textures", {}).get(k)]  # fmt: skip
    out += [f"{k} file changed" for k in a["files"] if a["files"][k] != b["files"].get(k)]
    if a["options"] != b["options"]:
        out.append("options changed")
    if a["suture"] != b["suture"]:
        out.append(f"suture {b['suture']} -> {a['suture']}")
    if a["layers"] != b["layers"]:
        out.append("stages before it changed")
    if not out:
        changed = [k for k in a["upstream"] if a["upstream"][k] != b["upstream"].get(k)]
        out.append(f"after {changed[0]}" if changed else "not in the cache")
    return "; ".join(out[:3])
