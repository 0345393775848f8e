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
from suture.pipeline.build import executors, task
from suture.pipeline.build.cache import Cache, Digests
from suture.pipeline.build.config import BuildOptions, make_options
from suture.pipeline.build.inputs import asset_names, discover, input_bytes, source
from suture.pipeline.build.plan import (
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
from suture.pipeline.core.errors import InputError, OptionError, UsageError, ValidationFailed

ASSET = "asset"  # the asset folder inside each asset's output folder


class Ingest(Stage):
    name, geometry = "ingest", True

    def options_type(self):
        from suture.pipeline.ingest import ReadOptions  # deferred

        return ReadOptions

    def run(self, c: Call):
        from suture.pipeline.ingest.stage import IngestOptions, ingest_file  # deferred

        return "ran", ingest_file(c.source.path, c.asset, IngestOptions(read=c.options))


class Unwrap(Stage):
    name, geometry, reads = "unwrap", True, "geometry"

    def options_type(self):
        from suture.pipeline.unwrap.stage import UnwrapOptions  # deferred

        return UnwrapOptions

    def run(self, c: Call):
        from suture.pipeline.unwrap.stage import unwrap_asset  # deferred

        return "ran", unwrap_asset(c.asset, c.options, c.progress)


def _textured(asset: Path, uv_set: str, texture: str | None = None) -> list:
    from suture.pipeline import ingest  # deferred
    from suture.pipeline.seams.stage import textured_meshes  # deferred

    return textured_meshes(ingest.load(asset), uv_set, texture)


class Seams(Stage):
    name, reads, textures = "seams", "all", True

    def options_type(self):
        from suture.pipeline.seams.stage import BuildOptions  # deferred

        return BuildOptions

    def run(self, c: Call):
        from suture.pipeline.seams.stage import build_asset  # deferred

        if not _textured(c.asset, c.options.uv_set, c.options.texture):
            return "skipped", f"no mesh with a base-colour texture on UV set '{c.options.uv_set}'"
        return "ran", build_asset(c.asset, c.options, c.progress)


class Bake(Stage):
    """``seams bake`` of every mesh with a continuity map, into ``baked/MESH.png``."""

    name, textures, hidden = "bake", True, ("force", "mesh", "read")

    def options_type(self):
        from suture.pipeline.seams.stage import BakeOptions  # deferred

        return BakeOptions

    def run(self, c: Call):
        from dataclasses import replace  # deferred

        from suture.pipeline.seams.stage import bake_asset  # deferred

        if not (c.asset / "seams.usda").is_file():
            return "skipped", "no continuity map (run seams before bake)"
        meshes = [m for m, _ in _textured(c.asset, "st")]
        results = [bake_asset(c.asset, c.folder / "baked" / f"{m.name}.png", replace(c.options, mesh=m.path), c.progress)
                   for m in meshes]  # fmt: skip
        return "ran", {"baked": [r.report() for r in results]}


class Cluster(Stage):
    name, reads = "cluster", "geometry"
    hidden = ("force", "preview", "tuning", "read")

    def options_type(self):
        from suture.pipeline.cluster.stage import ClusterOptions  # deferred

        return ClusterOptions

    def run(self, c: Call):
        from suture.pipeline.cluster.stage import cluster_asset  # deferred

        return "ran", cluster_asset(c.asset, c.options, c.progress)


class Cage(Stage):
    """``cage bind`` to the rig in the ``cages`` file."""

    name, reads = "cage", "geometry"
    file_options = required = ("cages",)

    def options_type(self):
        from suture.pipeline.cages.stage import BindOptions  # deferred

        return BindOptions

    def run(self, c: Call):
        from suture.pipeline.cages.stage import bind_asset  # deferred

        return "ran", bind_asset(c.asset, c.files["cages"], c.options, c.progress)


class Validate(Stage):
    """``validate`` with its options (``ValidateOptions``: profile, select, ignore, severity,
    thresholds, max_warnings, pictures), its report in ``validate.json`` and with ``pictures`` the
    report's pictures in ``validate/NAME.png``; an asset that fails it fails the build."""

    name, textures = "validate", True
    hidden = ("force", "fix", "dry_run", "update_golden", "jobs", "read", "golden", "meters_per_unit", "up_axis")  # fmt: skip

    def options_type(self):
        from suture.pipeline.validate import ValidateOptions  # deferred

        return ValidateOptions

    def run(self, c: Call):
        from suture.pipeline.validate.stage import validate_asset  # deferred

        r = validate_asset(c.asset, c.options)
        pictures = list(r.pictures)
        file = f"{ASSET}/{Path(r.file).name}" if r.file else None
        report = r.report() | {"ok": r.ok, "input": ASSET, "file": file, "pictures": pictures}
        (c.folder / "validate.json").write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
        for name in pictures:
            (c.folder / "validate").mkdir(exist_ok=True)
            (c.folder / "validate" / f"{name}.png").write_bytes(r.pictures[name])
        too_many = c.options.max_warnings is not None and r.warnings > c.options.max_warnings
        if not r.ok or too_many:
            errors = [f.line() for f in r.findings if f.severity == "error"]
            problem = f"{len(errors)} validation errors, the first: {errors[0]}" if errors else f"{r.warnings} warnings, more than the {c.options.max_warnings} allowed"  # fmt: skip
            raise ValidationFailed(problem, c.asset)
        return "ran", None


class Export(Stage):
    """``export`` to ``STEM.FORMAT`` beside the asset folder."""

    name, textures = "export", True
    formats = ("glb", "gltf", "usdz", "usdc", "usda", "obj")

    def run(self, c: Call):
        from suture.pipeline.export.stage import export_file  # deferred

        return "ran", export_file(c.asset, c.folder / f"{c.source.stem}.{c.fmt}")


class Render(Stage):
    """``render`` to ``render.FORMAT`` beside the asset folder."""

    name, textures, formats = "render", True, ("png", "exr")

    def options_type(self):
        from suture.pipeline.render.stage import RenderOptions  # deferred

        return RenderOptions

    def run(self, c: Call):
        from suture.pipeline.render.stage import render_to  # deferred

        r = render_to(c.asset, c.folder / f"render.{c.fmt}", c.options, None, c.progress)
        return "ran", {"stats": r.stats}


STAGES: dict[str, Stage] = {s.name: s for s in (Ingest(), Unwrap(), Seams(), Bake(), Cluster(), Cage(), Validate(), Export(), Render())}  # fmt: skip
MODULES = {  # what a worker process imports once, before its first asset
    "ingest": ("suture.pipeline.ingest.stage",), "unwrap": ("suture.pipeline.unwrap.stage",),
    "seams": ("suture.pipeline.seams.stage",), "bake": ("suture.pipeline.seams.stage",),
    "cluster": ("suture.pipeline.cluster.stage",),
    # the rig's checks import trimesh and manifold3d when a bind runs (cage deform needs neither)
    "cage": ("suture.pipeline.cages.stage", "trimesh", "manifold3d"),
    "validate": ("suture.pipeline.validate.stage",), "export": ("suture.pipeline.export.stage",),
    "render": ("suture.pipeline.render.stage",),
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
    labels_of: dict[str, tuple[str, ...]] = {}
    for path, name in zip(paths, asset_names(paths, options.root), strict=True):
        relative = path.relative_to(options.root.resolve()).as_posix() if path.is_relative_to(options.root.resolve()) else str(path)  # fmt: skip
        labels, opts, origins = _for_asset(options, relative)
        labels_of[name] = labels
        folder = out / name
        manifest = None if options.force else up_to_date(folder, config_digest(labels, opts, __version__), options.root, digests)  # fmt: skip
        if manifest is not None:
            done[name] = AssetOutcome(name, relative, "up to date", tuple(StageOutcome(s, "cached") for s in labels))  # fmt: skip
            continue
        _check_stages(options, labels, origins)
        todo.append(Request(source(path, name), relative, folder, labels, opts, options.root, __version__, STAGES, origins, options.config))  # fmt: skip
    if options.report is not None and not any(
        "validate" in labels for labels in labels_of.values()
    ):
        raise UsageError("--report needs the validate stage (no input's stages have it)")
    if options.dry_run:  # every key here; a build plans in its workers
        for a in (plan_asset(r, digests) for r in todo):
            old = read_manifest(a.folder)
            stages = tuple(StageOutcome(j.label, "cached") if not options.force and cache.has(j.key, a.images)
                           else StageOutcome(j.label, "run", why=_why(j, old, options.force, cache, a.images)) for j in a.stages)  # fmt: skip
            done[a.source.name] = AssetOutcome(a.source.name, a.relative, "would build", stages)
        return _result(options, "dry run", done, [], t0)
    digests.save()
    emit({"event": "plan", "todo": len(todo), "stages": {}})
    failures = []
    failed_validate: dict[str, dict] = {}
    logs = out / "logs"
    relative = {r.source.name: r.relative for r in todo}
    for d in _execute(options, todo, cache_dir, logs, emit):
        done[d.name] = AssetOutcome(d.name, relative[d.name], "failed" if d.failed else "built", d.stages, d.log)  # fmt: skip
        if d.failed:
            bad = d.stages[-1]
            failures.append(Failure(d.name, bad.stage, bad.error or "failed", d.log))
            if d.validate is not None:
                failed_validate[d.name] = d.validate
        emit({"event": "asset", "asset": d.name, "failed": d.failed})
    if options.report is not None:
        _write_report(options, out, done, labels_of, failures, failed_validate)
    return _result(options, _executor(options), done, failures, t0)


def _write_report(options: BuildOptions, out: Path, done: dict, labels_of: dict, failures: list, failed_validate: dict) -> None:  # fmt: skip
    """The validate HTML report of every asset whose stages have validate: its report as the
    validate stage left it (built, cached or failed there), or for an asset that failed before
    validate a line saying where."""
    from suture.pipeline.validate import ValidateOptions, write_html  # deferred: --report
    from suture.pipeline.validate.stage import summarize  # deferred

    failed = {f.asset: f for f in failures}
    reports = []
    for name in sorted(done):
        if "validate" not in labels_of[name]:
            continue
        data = failed_validate.get(name) if name in failed else task.read_validate(out / name)
        if data is not None:
            reports.append(_asset_report(name, data))
        else:
            f = failed.get(name)
            problem = f"failed at {f.stage}, before validate: {f.error}" if f else "no validate report in its output folder"  # fmt: skip
            reports.append(_unvalidated(name, problem))
    given = dict(options.options.get("validate", {}))
    vopts = make_options(ValidateOptions, given, "validate", STAGES["validate"].hidden)
    options.report.parent.mkdir(parents=True, exist_ok=True)
    write_html(summarize(tuple(reports), vopts), options.report)


def _asset_report(name: str, data: dict):
    """A validate ``AssetReport`` from the stage's ``validate.json`` (and pictures)."""
    from suture.pipeline.validate import AssetReport, Change, Finding  # deferred: --report

    d = data["report"]
    return AssetReport(
        input=name, kind=d.get("kind"), readable=d["readable"], rules=tuple(d["rules"]),
        findings=tuple(Finding(**f) for f in d["findings"]), errors=d["errors"], warnings=d["warnings"],
        infos=d["infos"], failed_rules=tuple(d["failed_rules"]), fixes=tuple(Change(**c) for c in d.get("fixes", [])),
        file=f"{name}/{d['file']}" if d.get("file") else None, problem=d.get("problem"),
        golden=d.get("golden"), pictures=data["pictures"],
    )  # fmt: skip


def _unvalidated(name: str, problem: str):
    from suture.pipeline.validate import AssetReport  # deferred: --report

    return AssetReport(input=name, kind=None, readable=False, rules=(), findings=(), errors=0, warnings=0,
                       infos=0, failed_rules=(), problem=problem)  # fmt: skip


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
    used = sorted({m for r in todo for label in r.labels for m in MODULES[label.partition(":")[0]]})
    todo = sorted(todo, key=lambda r: -input_bytes(r.source))  # the largest first (ties by name)
    if options.scheduler or options.dask_local:
        return executors.run_dask(todo, options.scheduler, options.dask_local, cache_dir, options.force, logs, emit, used)  # fmt: skip
    return executors.run_local(todo, _jobs(options), cache_dir, options.force, logs, emit, used)


def _result(
    options: BuildOptions, executor: str, done: dict, failures: list, t0: float
) -> BuildResult:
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
        html_report=None if options.report is None or options.dry_run else options.report.resolve(),
        seconds=round(time.perf_counter() - t0, 3),
    )


def _why(job, old: dict | None, force: bool, cache: Cache, images: dict) -> str:
    """``plan.why``, or that the textures a cached stage made were made of other images."""
    if not force and cache.has(job.key):  # cached, but not for these images
        changed = sorted(k for k, d in images.items() if (old or {}).get("images", {}).get(k) != d)
        return f"texture {changed[0]} changed" if changed else "its images changed"
    return why(job, old, force)
