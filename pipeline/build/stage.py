"""``suture build``'s entry point: the stages a build can run (each the stage's own entry point
called with its options object) and ``build``, which plans, consults the cache and runs what is
left on the local pool or Dask.

Stage modules are imported when a stage runs or its options are made, so a build with nothing to do
reads no more than its inputs and manifests."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path

from suture.pipeline import __version__
from suture.pipeline.build import executors
from suture.pipeline.build.cache import Cache, Digests
from suture.pipeline.build.config import BuildOptions
from suture.pipeline.build.inputs import asset_names, discover, source
from suture.pipeline.build.plan import (
    AssetJob,
    Call,
    Request,
    Stage,
    check_labels,
    config_digest,
    plan_asset,
    read_manifest,
    up_to_date,
    why,
)
from suture.pipeline.build.result import AssetOutcome, BuildResult, Failure, StageOutcome
from suture.pipeline.core.errors import InputError, OptionError, ValidationFailed

ASSET = "asset"  # the asset folder inside each asset's output folder


class Ingest(Stage):
    name, geometry = "ingest", True

    def options_type(self):
        from suture.pipeline.ingest import ReadOptions  # deferred: imported when a build uses it

        return ReadOptions

    def run(self, c: Call):
        from suture.pipeline.ingest.stage import IngestOptions, ingest_file  # deferred: as above

        return "ran", ingest_file(c.source.path, c.asset, IngestOptions(read=c.options))


class Unwrap(Stage):
    name, geometry, reads = "unwrap", True, "geometry"

    def options_type(self):
        from suture.pipeline.unwrap.stage import UnwrapOptions  # deferred: imported when a build uses it

        return UnwrapOptions

    def run(self, c: Call):
        from suture.pipeline.unwrap.stage import unwrap_asset  # deferred: as above

        return "ran", unwrap_asset(c.asset, c.options, c.progress)


def _textured(asset: Path, uv_set: str, texture: str | None = None) -> list:
    from suture.pipeline import ingest  # deferred: imported when a build uses it
    from suture.pipeline.seams.stage import textured_meshes  # deferred: as above

    return textured_meshes(ingest.load(asset), uv_set, texture)


class Seams(Stage):
    name, reads, textures = "seams", "all", True

    def options_type(self):
        from suture.pipeline.seams.stage import BuildOptions  # deferred: imported when a build uses it

        return BuildOptions

    def run(self, c: Call):
        from suture.pipeline.seams.stage import build_asset  # deferred: as above

        if not _textured(c.asset, c.options.uv_set, c.options.texture):
            return "skipped", f"no mesh with a base-colour texture on UV set '{c.options.uv_set}'"
        return "ran", build_asset(c.asset, c.options, c.progress)


class Bake(Stage):
    """``seams bake`` of every mesh with a continuity map, into ``baked/MESH.png``."""

    name, textures, hidden = "bake", True, ("force", "mesh")

    def options_type(self):
        from suture.pipeline.seams.stage import BakeOptions  # deferred: imported when a build uses it

        return BakeOptions

    def run(self, c: Call):
        from dataclasses import replace  # deferred: as above

        from suture.pipeline.seams.stage import bake_asset  # deferred: as above

        if not (c.asset / "seams.usda").is_file():
            return "skipped", "no continuity map (run seams before bake)"
        meshes = [m for m, _ in _textured(c.asset, "st")]
        results = [bake_asset(c.asset, c.folder / "baked" / f"{m.name}.png", replace(c.options, mesh=m.path), c.progress)
                   for m in meshes]  # fmt: skip
        return "ran", {"baked": [r.report() for r in results]}


class Cluster(Stage):
    name, reads = "cluster", "geometry"
    hidden = ("force", "preview", "tuning")

    def options_type(self):
        from suture.pipeline.cluster.stage import ClusterOptions  # deferred: imported when a build uses it

        return ClusterOptions

    def run(self, c: Call):
        from suture.pipeline.cluster.stage import cluster_asset  # deferred: as above

        return "ran", cluster_asset(c.asset, c.options, c.progress)


class Cage(Stage):
    """``cage bind`` to the rig in the ``cages`` file."""

    name, reads = "cage", "geometry"
    file_options = required = ("cages",)

    def options_type(self):
        from suture.pipeline.cages.stage import BindOptions  # deferred: imported when a build uses it

        return BindOptions

    def run(self, c: Call):
        from suture.pipeline.cages.stage import bind_asset  # deferred: as above

        return "ran", bind_asset(c.asset, c.files["cages"], c.options, c.progress)


class Validate(Stage):
    """``validate``, its report in ``validate.json``; an asset that fails it fails the build."""

    name, textures = "validate", True

    def run(self, c: Call):
        from suture.pipeline.validate.stage import validate_asset  # deferred: imported when a build uses it

        r = validate_asset(c.asset)
        report = r.report() | {"ok": r.ok, "input": ASSET, "file": f"{ASSET}/{Path(r.file).name}"}
        (c.folder / "validate.json").write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
        if not r.ok:
            errors = [f.line() for f in r.findings if f.severity == "error"]
            raise ValidationFailed(f"{len(errors)} validation errors, the first: {errors[0]}", c.asset)  # fmt: skip
        return "ran", None


class Export(Stage):
    """``export`` to ``STEM.FORMAT`` beside the asset folder."""

    name, textures = "export", True
    formats = ("glb", "gltf", "usdz", "usdc", "usda", "obj")

    def run(self, c: Call):
        from suture.pipeline.export.stage import export_file  # deferred: imported when a build uses it

        return "ran", export_file(c.asset, c.folder / f"{c.source.stem}.{c.fmt}")


class Render(Stage):
    """``render`` to ``render.FORMAT`` beside the asset folder."""

    name, textures, formats = "render", True, ("png", "exr")

    def options_type(self):
        from suture.pipeline.render.stage import RenderOptions  # deferred: imported when a build uses it

        return RenderOptions

    def run(self, c: Call):
        from suture.pipeline.render.stage import render_to  # deferred: as above

        r = render_to(c.asset, c.folder / f"render.{c.fmt}", c.options, None, c.progress)
        return "ran", {"stats": r.stats}


STAGES: dict[str, Stage] = {s.name: s for s in (Ingest(), Unwrap(), Seams(), Bake(), Cluster(), Cage(), Validate(), Export(), Render())}  # fmt: skip
MODULES = {  # what a worker process imports once, before its first asset
    "ingest": "suture.pipeline.ingest.stage", "unwrap": "suture.pipeline.unwrap.stage",
    "seams": "suture.pipeline.seams.stage", "bake": "suture.pipeline.seams.stage",
    "cluster": "suture.pipeline.cluster.stage", "cage": "suture.pipeline.cages.stage",
    "validate": "suture.pipeline.validate.stage", "export": "suture.pipeline.export.stage",
    "render": "suture.pipeline.render.stage",
}  # fmt: skip


def _for_asset(options: BuildOptions, relative: str) -> tuple[tuple[str, ...], dict, dict]:
    """The stages and {stage: {field: value}} of the input at ``relative`` (overrides applied), and
    where in suture.toml each came from ({"stages" or (stage, field): "[build]" or
    "[[build.override]] 'GLOB'"}; the command line's values are not in it)."""
    from wcmatch import glob  # deferred: only a build matches globs

    stages, opts = options.stages, {k: dict(v) for k, v in options.options.items()}
    origins: dict = {}
    if options.config is not None:
        origins = {(k, f): "[build]" for k, v in opts.items() for f in v} | {"stages": "[build]"}
    for o in options.overrides:
        if glob.globmatch(relative, o.glob, flags=glob.GLOBSTAR | glob.BRACE):
            where = f"[[build.override]] '{o.glob}'"
            if o.stages:
                stages, origins["stages"] = o.stages, where
            for k, v in o.options.items():
                opts[k] = {**opts.get(k, {}), **v}
                origins |= {(k, f): where for f in v}
    return stages, opts, {k: v for k, v in origins.items() if k not in options.given}


def _check_stages(options: BuildOptions, labels: tuple[str, ...], origins: dict) -> None:
    """check_labels; stages that suture.toml gave are bad input there (exit 3, naming the file)."""
    try:
        check_labels(labels, STAGES)
    except OptionError as e:
        if "stages" in origins:
            raise InputError(f"{origins['stages']} stages {e.problem}", options.config) from None
        raise


def build(options: BuildOptions, on_event: Callable[[dict], None] | None = None) -> BuildResult:
    """Builds every input through its stages (``options.dry_run``: only says what would run and
    why); ``on_event`` hears of the plan, each stage's start, progress and end, and each asset's end."""
    t0 = time.perf_counter()
    emit = on_event or (lambda event: None)
    out, cache_dir = options.output.resolve(), options.cache_dir.resolve()
    from_file = options.config is not None and "stages" not in options.given
    _check_stages(options, options.stages, {"stages": "[build]"} if from_file else {})
    paths = discover(options.inputs, options.root, exclude=(out, cache_dir))
    cache = Cache(cache_dir)
    digests = Digests(cache)
    done: dict[str, AssetOutcome] = {}
    todo: list[Request] = []
    for path, name in zip(paths, asset_names(paths, options.root)):
        relative = path.relative_to(options.root.resolve()).as_posix() if path.is_relative_to(options.root.resolve()) else str(path)  # fmt: skip
        labels, opts, origins = _for_asset(options, relative)
        folder = out / name
        manifest = None if options.force else up_to_date(folder, config_digest(labels, opts, __version__), options.root, digests)  # fmt: skip
        if manifest is not None:
            done[name] = AssetOutcome(name, relative, "up to date", tuple(StageOutcome(s, "cached") for s in labels))  # fmt: skip
            continue
        _check_stages(options, labels, origins)
        todo.append(Request(source(path, name), relative, folder, labels, opts, options.root, __version__, STAGES, origins, options.config))  # fmt: skip
    if options.dry_run:  # every key here; a build plans in its workers
        for a in (plan_asset(r, digests) for r in todo):
            old = read_manifest(a.folder)
            stages = tuple(StageOutcome(j.label, "cached") if not options.force and cache.has(j.key)
                           else StageOutcome(j.label, "run", why=why(j, old, options.force)) for j in a.stages)  # fmt: skip
            done[a.source.name] = AssetOutcome(a.source.name, a.relative, "would build", stages)
        return _result(options, "dry run", done, [], t0)
    digests.save()
    emit({"event": "plan", "todo": len(todo), "stages": {}})
    failures = []
    logs = out / "logs"
    relative = {r.source.name: r.relative for r in todo}
    for d in _execute(options, todo, cache_dir, logs, emit):
        done[d.name] = AssetOutcome(d.name, relative[d.name], "failed" if d.failed else "built", d.stages, d.log)  # fmt: skip
        if d.failed:
            bad = d.stages[-1]
            failures.append(Failure(d.name, bad.stage, bad.error or "failed", d.log))
        emit({"event": "asset", "asset": d.name, "failed": d.failed})
    return _result(options, _executor(options), done, failures, t0)


def _jobs(options: BuildOptions) -> int:
    """-j, else the cores this process may run on."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return options.jobs or cores or 1


def _executor(options: BuildOptions) -> str:
    if options.scheduler:
        return f"dask {options.scheduler}"
    if options.dask_local:
        return f"dask LocalCluster {options.dask_local}"
    return f"local -j {_jobs(options)}"


def _execute(options: BuildOptions, todo: list[Request], cache_dir: Path, logs: Path, emit):
    if not todo:
        return iter(())
    used = sorted({MODULES[label.partition(":")[0]] for r in todo for label in r.labels})
    if options.scheduler or options.dask_local:
        return executors.run_dask(todo, options.scheduler, options.dask_local, cache_dir, options.force, logs, emit, used)  # fmt: skip
    return executors.run_local(todo, _jobs(options), cache_dir, options.force, logs, emit, used)


def _result(options: BuildOptions, executor: str, done: dict, failures: list, t0: float) -> BuildResult:
    assets = tuple(done[k] for k in sorted(done))
    stages = [s for a in assets for s in a.stages]
    return BuildResult(
        output=options.output.resolve(),
        cache=options.cache_dir.resolve(),
        executor=executor,
        dry_run=options.dry_run,
        assets=assets,
        failed=tuple(sorted(failures, key=lambda f: f.asset)),
        ran=sum(s.status in ("ran", "skipped") for s in stages),
        cached=sum(s.status == "cached" for s in stages),
        seconds=round(time.perf_counter() - t0, 3),
    )
