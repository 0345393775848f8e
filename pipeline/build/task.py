"""Running an asset's stages where an executor put them: all of them in one process (the local
pool), or one (asset, stage) at a time with ``assemble`` at the end (Dask: in the scratch folder
the asset's previous stage left on that worker, else one refilled from the cache). Either way every stage
that ran is stored in the cache as it ends, and the output folder is replaced in one rename once the
last stage is done, so a killed build leaves the previous output or the new one, never a mix."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from suture.pipeline.build.cache import MANIFEST, Cache, Entry, Folder, digest_file
from suture.pipeline.build.plan import AssetJob, Call, Request, StageJob, plan_asset
from suture.pipeline.build.result import StageOutcome
from suture.pipeline.core.errors import InputError, OutsidePath, SutureError, UsageError
from suture.pipeline.core.held import Hold
from suture.pipeline.core.results import plain
from suture.pipeline.core.staging import mkstemp_beside, publish, staged_dir

Emit = Callable[[dict], None]


@dataclass(frozen=True)
class Done:
    """An asset's outcome as a worker reports it."""

    name: str
    stages: tuple[StageOutcome, ...]
    failed: bool
    log: str  # the log file written
    usage: tuple | None = None  # a bad stage option (``refusal``): the build stops
    validate: dict | None = None  # a failed validate stage's report (``read_validate``)


class Failed(Exception):
    def __init__(self, outcome: StageOutcome, validate: dict | None = None) -> None:
        self.outcome = outcome
        self.validate = validate


def read_validate(folder: Path) -> dict | None:
    """The validate stage's report in an asset's output folder: {"report": validate.json,
    "pictures": {name: PNG bytes}}, or None when there is none."""
    try:
        report = json.loads((folder / "validate.json").read_text())
        pictures = {n: (folder / "validate" / f"{n}.png").read_bytes() for n in report.get("pictures", [])}  # fmt: skip
    except (OSError, ValueError):
        return None
    return {"report": report, "pictures": pictures}


def run_stage(
    job: StageJob, folder: Folder, asset: AssetJob, emit: Emit, log: list[str]
) -> StageOutcome:
    """Runs one stage in ``folder`` and stores what it changed under its key; raises ``Failed``."""
    name = asset.source.name
    emit({"event": "start", "asset": name, "stage": job.label})
    last = [0.0]

    def progress(i: int, n: int, label: str = "") -> None:
        now = time.monotonic()
        if now - last[0] >= 0.1:
            last[0] = now
            emit({"event": "progress", "asset": name, "stage": job.label, "i": i, "n": n, "label": label})  # fmt: skip

    t0 = time.perf_counter()
    call = Call(folder.root, asset.source, job.options, job.files, job.fmt, progress)
    try:
        status, result = job.stage.run(call)
    except Exception as e:  # noqa: BLE001 - one asset's failure, of any kind, does not stop the build
        # the scratch folder's name means nothing: the output folder's is given
        error = str(e).replace(str(folder.root), str(asset.folder))
        if not isinstance(e, SutureError):
            error = f"internal error: {type(e).__name__}: {error}"
        elif job.stage.name == "ingest":
            error += _read_hint(e)
        log += [f"{job.label}: FAILED: {error}", traceback.format_exc()]
        outcome = StageOutcome(job.label, "failed", round(time.perf_counter() - t0, 3), error=error)
        emit({"event": "failed", "asset": name, "stage": job.label})
        raise Failed(outcome, read_validate(folder.root) if job.stage.name == "validate" else None) from None  # fmt: skip
    entry = folder.diff(status, passthrough=job.stage.name == "ingest")
    folder.cache.put(job.key, entry)
    seconds = round(time.perf_counter() - t0, 3)
    log.append(f"{job.label}: {status} in {seconds:.2f} s (key {job.key[:16]})")
    if result is not None:
        text = result if isinstance(result, str) else json.dumps(plain(result), sort_keys=True)
        log.append("  " + text.replace(str(folder.root), str(asset.folder)))
    emit({"event": "done", "asset": name, "stage": job.label})
    return StageOutcome(job.label, status, seconds)


def plan(req: Request) -> AssetJob | tuple:
    """The asset's job, planned here, or what is wrong with its stage options: (exit code,
    problem, file), which ``refusal`` raises where the build runs."""
    try:
        return plan_asset(req, digest_file)
    except (UsageError, InputError) as e:
        return (e.exit_code, e.problem, e.path)


def refusal(bad: tuple) -> SutureError:
    """The error ``plan`` returned: a bad option on the command line (exit 2) or in suture.toml
    (exit 3, naming it)."""
    code, problem, path = bad
    return (InputError if code == InputError.exit_code else UsageError)(problem, path)


@dataclass(frozen=True)
class Planned:
    """An asset planned on a Dask worker: its job (``plan``'s (exit code, problem, file) when a stage
    option is bad) and its stages that were not in the cache then, before any of them ran (for the
    display)."""

    job: AssetJob | tuple
    todo: tuple[str, ...]


def plan_todo(req: Request, cache_dir: Path, force: bool) -> Planned:
    job = plan(req)
    if isinstance(job, tuple):
        return Planned(job, ())
    cache = Cache(cache_dir)
    return Planned(
        job, tuple(j.label for j in job.stages if force or not cache.has(j.key, job.images))
    )


def plan_and_run(req: Request, cache_dir: Path, force: bool, logs: Path, emit: Emit) -> Done:
    """Plans the asset here, then ``run_asset``."""
    asset = plan(req)
    if isinstance(asset, tuple):
        return Done(req.source.name, (), True, "", usage=asset)
    cache = Cache(cache_dir)
    emit({"event": "planned", "asset": asset.source.name, "stages": [j.label for j in asset.stages if force or not cache.has(j.key, asset.images)]})  # fmt: skip
    return run_asset(asset, cache_dir, force, logs, emit)


def run_asset(asset: AssetJob, cache_dir: Path, force: bool, logs: Path, emit: Emit) -> Done:
    """Every stage of ``asset`` in this process, in its staged output folder: cached ones replayed,
    the others run (the asset folder on disk between them; its model, read by a stage, kept in
    memory for the next stage while the folder's layers stay the same: ``core.held``)."""
    # each stage's cache writes made durable and renamed by a thread while the next stage runs
    # (the output folder is put in place once they all are)
    cache = Cache(cache_dir, deferred=True)
    outcomes: list[StageOutcome] = []
    log = [f"{asset.source.name} from {asset.relative}"]
    failed, validate = False, None
    hold = Hold()
    try:
        with staged_dir(asset.folder, force=True) as tmp, hold.active():
            folder = Folder(tmp, cache, asset.source.textures, asset.images)
            for job in asset.stages:
                entry = None if force else cache.get(job.key, asset.images)
                if entry is None:
                    outcomes.append(run_stage(job, folder, asset, emit, log))
                else:
                    folder.apply(entry)
                    outcomes.append(StageOutcome(job.label, "cached"))
                    log.append(f"{job.label}: cached (key {job.key[:16]})")
            write_manifest(tmp, asset, folder)
            cache.flush()
    except Failed as f:
        outcomes.append(f.outcome)
        failed, validate = True, f.validate
        later = asset.stages[len(outcomes) :]
        emit({"event": "dropped", "asset": asset.source.name, "stages": [j.label for j in later if force or not cache.has(j.key, asset.images)]})  # fmt: skip
    finally:
        cache.close()
    if hold.reads or hold.reused:
        log.append(f"asset model: read {hold.reads} times, kept in memory for {hold.reused} more reads")  # fmt: skip
    return Done(asset.source.name, tuple(outcomes), failed, str(write_log(logs, asset, log)), validate=validate)  # fmt: skip


def write_manifest(folder: Path, asset: AssetJob, tracked: Folder) -> None:
    manifest = {
        "config": asset.config,
        "inputs": asset.inputs,
        "stages": {j.label: {"key": j.key, "material": j.material} for j in asset.stages},
        "images": asset.images,
        "files": tracked.manifest(),
    }
    (folder / MANIFEST).write_text(json.dumps(manifest, sort_keys=True, indent=1))


def write_log(logs: Path, asset: AssetJob, lines: list[str]) -> Path:
    """``logs/NAME.log``, replaced in one rename."""
    path = logs / f"{asset.source.name}.log"
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = mkstemp_beside(path)
    with os.fdopen(fd, "w") as f:
        f.write("\n".join(lines) + "\n")
    publish(tmp, path)
    return path


# Dask: one task per (asset, stage), then one per asset putting its output in place.


class Scratch:
    """A Dask worker's scratch folder of one asset, holding what its stages up to ``index`` wrote.
    Its stages' cache writes are made durable and renamed by a thread of its own (``writes``)
    while the asset's next stages run on this worker, as a local worker's are; ``remove`` waits
    for them, so they are in place before the asset's output is. A stage that runs on another
    worker waits for them there (``_settled``)."""

    def __init__(self, cache_dir: Path, asset: AssetJob) -> None:
        self.path = Path(tempfile.mkdtemp(prefix="suture-build-"))
        self.writes = Cache(cache_dir, deferred=True)
        self.folder = Folder(self.path, self.writes, asset.source.textures, asset.images)
        self.index = -1
        self.hold = Hold()  # the asset's model, from one of its stages to the next

    def remove(self) -> None:
        """Removes the folder once its stages' cache writes are in place (raises the first that
        failed)."""
        try:
            self.writes.close()
        finally:
            shutil.rmtree(self.path, ignore_errors=True)

    def discard(self) -> None:
        """``remove``, its failed writes left out (the stages whose entries they were run again)."""
        with contextlib.suppress(Exception):
            self.remove()


_scratch: dict[tuple, Scratch] = {}  # a worker's folders, by asset folder and stage keys
_scratch_lock = threading.Lock()
SCRATCH_KEPT = 8  # folders a worker keeps for the next stage of their asset
SETTLE_SECONDS = 10.0  # how long a stage waits for another worker's cache entry to land


def _scratch_key(asset: AssetJob) -> tuple:
    return (str(asset.folder), tuple(j.key for j in asset.stages))


def _pop_scratch(asset: AssetJob) -> Scratch | None:
    with _scratch_lock:
        return _scratch.pop(_scratch_key(asset), None)


def _settled(cache: Cache, key: str, images: dict | None = None) -> Entry | None:
    """The entry of ``key``, waited for while another worker's writer may still be putting it in
    place (its task has ended, so it is on its way), up to ``SETTLE_SECONDS``; None if it never
    lands (that worker was lost first)."""
    deadline = time.monotonic() + SETTLE_SECONDS
    while (entry := cache.get(key)) is None and time.monotonic() < deadline:
        time.sleep(0.01)
    return entry if entry is not None and entry.replays(images) else None


def _take_scratch(asset: AssetJob, index: int, cache_dir: Path, log: list[str]) -> Scratch:
    """The folder of ``asset`` with stages 0..index-1 in it: the one this worker left after an
    earlier stage of the asset (the next stage usually runs where its input is), brought up to
    date from the cache, else a new one filled from the cache; a stage whose entry never landed
    is run again here (``run_stage`` raises ``Failed``)."""
    s = _pop_scratch(asset)
    if s is None or s.index >= index:
        if s is not None:
            s.discard()
        s = Scratch(cache_dir, asset)
    cache = Cache(cache_dir)
    try:
        for prev in asset.stages[s.index + 1 : index]:
            entry = _settled(cache, prev.key, asset.images)
            if entry is None:
                run_stage(prev, s.folder, asset, lambda e: None, log)
            else:
                s.folder.apply(entry)
    except BaseException:
        s.discard()
        raise
    s.index = index - 1
    return s


def _keep_scratch(asset: AssetJob, s: Scratch) -> None:
    with _scratch_lock:
        _scratch[_scratch_key(asset)] = s
        evicted = [_scratch.pop(next(iter(_scratch))) for _ in range(len(_scratch) - SCRATCH_KEPT)]
    for old in evicted:
        old.discard()


def run_one(
    asset: AssetJob | Planned | str,
    index: int,
    cache_dir: Path,
    force: bool,
    before: dict | None = None,
) -> dict:
    """Stage ``index`` of ``asset`` in a scratch folder holding what the stages before it wrote
    (``_take_scratch``; ``before``: the previous stage's outcome, a failure stops here; ``asset``:
    ``plan``'s result, a tuple when a stage option is bad)."""
    if isinstance(asset, Planned):
        asset = asset.job
    if isinstance(asset, tuple):
        return {"failed": True, "stages": [], "log": [], "usage": asset}
    if before is not None and before["failed"]:
        return before
    cache = Cache(cache_dir)
    job = asset.stages[index]
    outcomes = list(before["stages"]) if before else []
    if not force and cache.has(job.key, asset.images):
        return {"failed": False, "stages": [*outcomes, StageOutcome(job.label, "cached")], "log": (before or {}).get("log", []) + [f"{job.label}: cached (key {job.key[:16]})"]}  # fmt: skip
    log = list((before or {}).get("log", []))
    s = None
    try:
        s = _take_scratch(asset, index, cache_dir, log)
        with s.hold.active():
            outcomes.append(run_stage(job, s.folder, asset, lambda e: None, log))
    except Failed as f:
        if s is not None:
            s.discard()
        return {
            "failed": True,
            "stages": [*outcomes, f.outcome],
            "log": log,
            "validate": f.validate,
        }
    except BaseException:
        if s is not None:
            s.discard()
        raise
    s.index = index
    if index + 1 < len(asset.stages):
        _keep_scratch(asset, s)  # its cache writes land while the next stage runs
    else:
        s.remove()  # its writes in place before the output is
    return {"failed": False, "stages": outcomes, "log": log}


def assemble(asset: AssetJob | Planned | tuple, cache_dir: Path, logs: Path, last: dict) -> Done:
    """Puts the asset's output folder in place from the cache once its last stage is done."""
    if isinstance(asset, Planned):
        asset = asset.job
    if isinstance(asset, tuple):  # a bad stage option: the build stops
        return Done("", (), True, "", usage=asset)
    log = [f"{asset.source.name} from {asset.relative}", *last["log"]]
    if not last["failed"]:
        kept = _pop_scratch(asset)  # an earlier stage ran here, the last was cached
        if kept is not None:
            kept.remove()
        cache = Cache(cache_dir)
        entries = [_settled(cache, job.key, asset.images) for job in asset.stages]
        if None in entries:  # a worker was lost before its writes landed: its stages run here
            _take_scratch(asset, len(asset.stages), cache_dir, log).remove()
            entries = [cache.get(job.key, asset.images) for job in asset.stages]
        with staged_dir(asset.folder, force=True) as tmp:
            folder = Folder(tmp, cache, asset.source.textures, asset.images)
            for entry in entries:
                folder.apply(entry)
            write_manifest(tmp, asset, folder)
    return Done(asset.source.name, tuple(last["stages"]), last["failed"], str(write_log(logs, asset, log)),
                validate=last.get("validate"))  # fmt: skip


@dataclass(frozen=True)
class First:
    """The result of an asset's first Dask task, kept on its worker: the asset's plan (its later
    stages' tasks read it there) and the first stage's outcome."""

    planned: Planned
    outcome: dict


def events_topic(build: str) -> str:
    """The Dask event topic on which a build's workers tell its client each asset's stages to run
    and each stage's end (display events: ``planned`` and ``done``)."""
    return f"suture-build-events-{build}"


def run_step(
    asset: Request | First,
    index: int,
    cache_dir: Path,
    force: bool,
    before: First | dict | None = None,
    logs: Path | None = None,
    build: str = "",
) -> First | dict | Done:
    """One Dask task: stage ``index`` of an asset (``run_one``). The first plans the asset from its
    request and tells the client (the Dask event ``events_topic(build)``) the stages that will
    run, so the plan itself never leaves the workers; each tells the stage's end the same way
    (the client follows only the last stages' futures); with ``logs`` (the last stage) the task
    also puts the asset's output in place (``assemble``) and returns its outcome. One task per
    stage and none besides: each task is a round trip to the scheduler."""
    if index == 0:
        planned = plan_todo(asset, cache_dir, force)
        _tell(build, {"event": "planned", "asset": asset.source.name, "stages": list(planned.todo)})
    else:
        planned = asset.planned
    if isinstance(before, First):
        before = before.outcome
    outcome = run_one(planned, index, cache_dir, force, before)
    if not isinstance(planned.job, tuple):
        job = planned.job
        _tell(build, {"event": "done", "asset": job.source.name, "stage": job.stages[index].label})
    if logs is not None:
        return assemble(planned, cache_dir, logs, outcome)
    return First(planned, outcome) if index == 0 else outcome


def _tell(build: str, event: dict) -> None:
    try:
        from distributed import get_worker  # deferred: only farm builds need Dask

        worker = get_worker()
    except (ImportError, ValueError):  # not on a Dask worker
        return
    worker.log_event(events_topic(build), event)


def _read_hint(e: SutureError) -> str:
    """What lets ingest read an input's file it refused: a field of the build's ingest options
    (``[build.options.ingest]`` of suture.toml, or ``-O ingest.FIELD=true``). A missing file gets
    none: ingest would keep its path, and the stages after it that read it fail on it."""
    return " (refused; ingest.allow_external = true reads it)" if isinstance(e, OutsidePath) else ""
