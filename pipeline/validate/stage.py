"""The validate stage: every input (paths, folders, globs) checked by the selected rules, in one
process or a pool of them (``jobs``), into one typed result; ``validate_asset`` checks one."""

from __future__ import annotations

import os
import threading
from collections import deque
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
from suture.pipeline.core.heap import keep_freed_memory, share_main_arena
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.validate import khronos
from suture.pipeline.validate.engine import Pending, begin_input, validate_input
from suture.pipeline.validate.inputs import expand
from suture.pipeline.validate.options import ValidateOptions
from suture.pipeline.validate.results import AssetReport, ValidateResult
from suture.pipeline.validate.selection import Selection

Progress = Callable[[int, int, str], None]

__all__ = ["AssetReport", "ValidateOptions", "ValidateResult", "validate_asset", "validate_paths"]


class StageTools:
    """The entry points of other stages the rules call (see ``subject.Tools``), imported when first
    called: most runs need none of them, and the cages, render and cluster stages' imports (trimesh,
    scipy) are a second of start-up."""

    def __init__(self, threads: int, read: ReadOptions = ReadOptions()) -> None:
        self.threads, self.read = threads, read  # read: how a rendered input's files are read

    def render(self, path: Path, size: int, samples: int, aov: str = "beauty") -> np.ndarray:
        from suture.pipeline.render.stage import RenderOptions
        from suture.pipeline.render.stage import run as render_run

        opts = RenderOptions(width=size, height=size, shadow_samples=samples, ao_samples=samples,
                             threads=self.threads, aov=aov, read=self.read)  # fmt: skip
        r = render_run(Path(path), opts)
        return r.image if aov == "beauty" else r.aov(aov)

    def build_seams(self, asset_dir: Path, **options):
        from suture.pipeline.seams.stage import BuildOptions, build_asset

        return build_asset(asset_dir, BuildOptions(**options))

    def cage_bindings(self, stage):
        from suture.pipeline.cages import stage as cages_stage

        return cages_stage.load_bindings(stage)


def golden_key(path: Path) -> str:
    """The golden image's name of an input: its path below the current folder (else absolute),
    folders joined by '__'."""
    p = Path(os.path.abspath(path))
    try:
        p = p.relative_to(Path.cwd())
    except ValueError:
        pass
    return "__".join(part for part in p.parts if part not in ("/", "")) or "asset"


def validate_asset(path: Path, options: ValidateOptions = ValidateOptions()) -> AssetReport:
    """The report of one input."""
    threads = 1 if options.jobs > 1 else 2
    return validate_input(
        Path(path), golden_key(path), options, StageTools(threads, options.read), Selection(options)
    )


def validate_in_order(
    paths: Iterable,
    options: ValidateOptions,
    done: Callable[[int, AssetReport], None] | None = None,
) -> list[AssetReport]:
    """The reports of ``paths``, validated one after the other in this process, each begun before
    the ones before are finished (up to ``IN_FLIGHT`` begun, holding up to ``IN_FLIGHT_BYTES``, see
    ``engine.Pending``); ``done(k, report)`` as the k-th finishes, in order."""
    keep_freed_memory()
    share_main_arena()  # the exporter thread's GLBs reuse the kept heap (subject._export_later)
    tools = StageTools(1 if options.jobs > 1 else 2, options.read)
    selection = Selection(options)
    reports: list[AssetReport] = []
    held = 0

    def settle() -> None:
        nonlocal held
        begun, size = pending.popleft()
        held -= size
        reports.append(begun.finish() if isinstance(begun, Pending) else begun)
        if done is not None:
            done(len(reports) - 1, reports[-1])

    pending: deque[tuple[Pending | AssetReport, int]] = deque()
    for p in paths:
        begun = begin_input(Path(p), golden_key(p), options, tools, selection)
        size = _held_bytes(Path(p)) if isinstance(begun, Pending) else 0
        pending.append((begun, size))
        held += size
        # the oldest is finished once its answers came, or when too many wait: the validator may
        # lag inputs behind (a large asset's exported GLB takes node longer than this process
        # takes for the next input; small inputs after large ones go on meanwhile)
        while pending and (
            len(pending) > IN_FLIGHT or held > IN_FLIGHT_BYTES or _ready(pending[0][0])
        ):
            settle()
    while pending:
        settle()
    return reports


# inputs begun and not yet finished, at most (each holds its stage and model): with 64, 100
# small and 5 large pairs left the main thread waiting 0.2-0.3 s for node's answers on the large
# exports while the GLBs after them could go on (the same peak memory with 256: the byte budget
# bounds large inputs)
IN_FLIGHT = 256
IN_FLIGHT_BYTES = 128 << 20  # and their files' bytes, at most (``_held_bytes``; one input any)


def _ready(begun: Pending | AssetReport) -> bool:
    return not isinstance(begun, Pending) or begun.ready()


def _held_bytes(path: Path) -> int:
    """What an input begun holds, estimated by its files: a file's bytes, or those of the files at
    the top of a folder (an asset folder's layers; its textures are read as the rules need them)."""
    try:
        if not path.is_dir():
            return path.stat().st_size
        with os.scandir(path) as entries:
            return sum(e.stat().st_size for e in entries if e.is_file())
    except OSError:
        return 0


def input_size(path: Path) -> int:
    """Bytes of a file, or of the files below a folder (as ``Path.rglob`` lists them: links to
    files followed, links to folders not)."""
    if path.is_file():
        return path.stat().st_size
    return _tree_bytes(str(path))


def _tree_bytes(folder: str) -> int:
    # os.scandir's entries carry their type: an asset folder's few files without a Path each
    # (Path.rglob: 19-22 ms of start-up for the bench's 210 inputs, this 4.5 ms)
    try:
        with os.scandir(folder) as it:
            entries = list(it)
    except OSError:  # not a folder, or unreadable: nothing counted
        return 0
    total = 0
    for e in entries:
        try:
            if e.is_file():
                total += e.stat().st_size
            elif e.is_dir(follow_symlinks=False):
                total += _tree_bytes(e.path)
        except OSError:  # gone since listed
            pass
    return total


# The estimate of an input's work that decides whether -j N starts workers (measured with -j 1 on
# the development machine: a 2k-triangle asset's folder or GLB, a 400k-triangle one's 20 MB).
WORK_PER_INPUT_S = 0.007  # seconds an input costs whatever its size
WORK_PER_MB_S = 0.01  # and per megabyte of its files
WORKER_START_S = 1.0  # a worker process's start-up: Python, suture's imports, its node process


def _work(size: int) -> float:
    return WORK_PER_INPUT_S + size / 1e6 * WORK_PER_MB_S


def planned_workers(sizes: list[int], jobs: int) -> int:
    """How many worker processes ``jobs`` starts beside this process for inputs of these sizes
    (bytes): jobs - 1 at most, one fewer than the CPUs, and one per 4 worker start-ups of
    estimated work (a worker ready after its start-up S that shares W seconds of work saves
    (W - S) / 2 at best, less where node already runs on the other core)."""
    if jobs < 2 or len(sizes) < 2:
        return 0
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    work = sum(_work(n) for n in sizes)
    return max(0, min(jobs - 1, (cpus or 1) - 1, int(work // (4 * WORKER_START_S))))


def _tasks(paths: list, sizes: list[int]) -> list[list[int]]:
    """The inputs in tasks for the processes to take, largest first: the inputs of one name (a
    folder and the GLB it was ingested from: the second's export is answered from the first's
    Khronos report in the same process) in one task, small ones together up to 0.1 s of work (a
    worker's round trip is a millisecond)."""
    groups: dict[str, list[int]] = {}
    for i, p in enumerate(paths):
        p = Path(p)
        groups.setdefault(p.stem if p.is_file() else p.name, []).append(i)
    ordered_groups = sorted(groups.values(), key=lambda g: -sum(sizes[i] for i in g))
    tasks: list[list[int]] = []
    work = 0.0
    for g in ordered_groups:
        w = sum(_work(sizes[i]) for i in g)
        if tasks and work + w <= 0.1:
            tasks[-1] += g
            work += w
        else:
            tasks.append(list(g))
            work = w
    return tasks


def _warm(node: bool) -> None:
    """A worker's start-up before it takes inputs: its heap set, its Khronos process started."""
    keep_freed_memory()
    share_main_arena()
    if node:
        khronos.validator()


def validate_paths(
    inputs: list, options: ValidateOptions = ValidateOptions(), progress: Progress | None = None
) -> ValidateResult:
    """Validates every input (expanded: folders recursively, globs); ``progress(i, n, input)`` is
    called as each finishes. With ``jobs`` > 1, workers are started where the inputs' estimated
    work repays their start-up (``planned_workers``)."""
    khronos.stop_early()  # the inputs queue their own files from here on
    paths = expand(inputs)
    warnings = []
    rules = Selection(options).rules()
    gltf = any(r.category == "gltf" and r.id != "gltf/import" for r in rules)
    if gltf and khronos.node_modules() is None:
        warnings.append(khronos.HOW_TO_GET)
    reports: list[AssetReport | None] = [None] * len(paths)
    finished = 0
    lock = threading.Lock()

    def done(i: int, report: AssetReport) -> None:
        nonlocal finished
        with lock:
            reports[i], finished = report, finished + 1
            if progress:
                progress(finished, len(paths), str(paths[i]))

    sizes = [input_size(Path(p)) for p in paths] if len(paths) > 1 else []
    workers = planned_workers(sizes, options.jobs)
    if workers == 0:
        # largest first (the reports stay in the inputs' order): a large input's export and
        # Khronos validation then run on the other core while this process reads the small ones,
        # instead of node validating the last large GLBs with this process waiting
        order = sorted(range(len(paths)), key=lambda i: -sizes[i]) if sizes else range(len(paths))
        validate_in_order([paths[i] for i in order], options, lambda k, r: done(order[k], r))
        return summarize(tuple(reports), options, tuple(warnings))
    # this process and each worker take the next task from the front as they are free (a worker
    # once started up: this process does not wait for it)
    tasks = deque(_tasks(paths, sizes))
    take = threading.Lock()

    def next_task() -> list[int] | None:
        with take:
            return tasks.popleft() if tasks else None

    # deferred: multiprocessing and its pool, only where workers start
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    failed: list[BaseException] = []

    def feed(pool: ProcessPoolExecutor) -> None:
        try:
            pool.submit(_warm, gltf).result()
            while (task := next_task()) is not None:
                got = pool.submit(validate_in_order, [paths[i] for i in task], options).result()
                for i, report in zip(task, got, strict=True):
                    done(i, report)
        except BaseException as e:  # noqa: BLE001 - raised in this process's thread below
            failed.append(e)
            with take:
                tasks.clear()

    taken: list[int] = []

    def mine():
        while (task := next_task()) is not None:
            for i in task:
                taken.append(i)
                yield paths[i]

    spawn = multiprocessing.get_context("spawn")  # pxr's and TBB's threads do not survive fork
    with ProcessPoolExecutor(workers, mp_context=spawn) as pool:
        feeders = [threading.Thread(target=feed, args=(pool,)) for _ in range(workers)]
        for t in feeders:
            t.start()
        try:
            validate_in_order(mine(), options, lambda k, r: done(taken[k], r))
        except BaseException:
            with take:  # the workers finish what they have and take no more
                tasks.clear()
            raise
        finally:
            for t in feeders:
                t.join()
    if failed:
        raise failed[0]
    return summarize(tuple(reports), options, tuple(warnings))


def summarize(
    reports: tuple[AssetReport, ...], options: ValidateOptions, warnings=()
) -> ValidateResult:
    """The run's result and exit code from its inputs' reports."""
    totals = {
        "assets": len(reports),
        "unreadable": sum(not r.readable for r in reports),
        "failed": sum(r.readable and r.errors > 0 for r in reports),
        "errors": sum(r.errors for r in reports),
        "warnings": sum(r.warnings for r in reports),
        "infos": sum(r.infos for r in reports),
        "rules_run": sum(len(r.rules) for r in reports),
        "failed_rules": sum(len(r.failed_rules) for r in reports),
    }
    too_many = options.max_warnings is not None and totals["warnings"] > options.max_warnings
    code = 3 if totals["unreadable"] else 1 if totals["errors"] or too_many else 0
    return ValidateResult(ok=code == 0, exit_code=code, profile=options.profile, totals=totals,
                          assets=reports, warnings=tuple(warnings), max_warnings=options.max_warnings)  # fmt: skip
