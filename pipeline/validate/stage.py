"""The validate stage: every input (paths, folders, globs) checked by the selected rules, in one
process or a pool of them (``jobs``), into one typed result; ``validate_asset`` checks one."""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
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

    def __init__(self, threads: int) -> None:
        self.threads = threads

    def render(self, path: Path, size: int, samples: int, aov: str = "beauty") -> np.ndarray:
        from suture.pipeline.render.stage import RenderOptions
        from suture.pipeline.render.stage import run as render_run

        opts = RenderOptions(width=size, height=size, shadow_samples=samples, ao_samples=samples,
                             threads=self.threads, aov=aov)  # fmt: skip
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
        Path(path), golden_key(path), options, StageTools(threads), Selection(options)
    )


def validate_in_order(
    paths: list, options: ValidateOptions, done: Callable[[int, AssetReport], None] | None = None
) -> list[AssetReport]:
    """The reports of ``paths``, validated one after the other in this process, each begun before
    the one before is finished (see ``engine.Pending``); ``done(k, report)`` as the k-th finishes."""
    tools = StageTools(1 if options.jobs > 1 else 2)
    selection = Selection(options)
    reports: list[AssetReport] = []

    def settle(begun: Pending | AssetReport) -> None:
        reports.append(begun.finish() if isinstance(begun, Pending) else begun)
        if done is not None:
            done(len(reports) - 1, reports[-1])

    pending = None
    for p in paths:
        begun = begin_input(Path(p), golden_key(p), options, tools, selection)
        if pending is not None:
            settle(pending)
        pending = begun
    if pending is not None:
        settle(pending)
    return reports


def _size(path: Path) -> int:
    """Bytes of a file, or of the files below a folder."""
    if path.is_file():
        return path.stat().st_size
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def validate_paths(
    inputs: list, options: ValidateOptions = ValidateOptions(), progress: Progress | None = None
) -> ValidateResult:
    """Validates every input (expanded: folders recursively, globs); ``progress(i, n, input)`` is
    called as each finishes."""
    paths = expand(inputs)
    warnings = []
    rules = Selection(options).rules()
    if (
        any(r.category == "gltf" and r.id != "gltf/import" for r in rules)
        and khronos.node_modules() is None
    ):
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

    def here(indices: list[int]) -> None:
        validate_in_order([paths[i] for i in indices], options, lambda k, r: done(indices[k], r))

    if options.jobs == 1 or len(paths) < 2:
        here(list(range(len(paths))))
    else:
        # the largest inputs first, a few to a task (a task's inputs overlap in its process); jobs - 1
        # workers take tasks from the front while this process takes them from the back
        order = sorted(range(len(paths)), key=lambda i: -_size(Path(paths[i])))
        size = max(1, min(4, len(paths) // (options.jobs * 8)))
        tasks = [order[k : k + size] for k in range(0, len(order), size)]

        def finished_task(fut, task: list[int]) -> None:
            if not fut.cancelled() and fut.exception() is None:
                for i, report in zip(task, fut.result(), strict=True):
                    done(i, report)

        spawn = multiprocessing.get_context("spawn")  # pxr's and TBB's threads do not survive fork
        with ProcessPoolExecutor(min(options.jobs - 1, len(tasks)), mp_context=spawn) as pool:
            futures = []
            for task in tasks:
                futures.append(pool.submit(validate_in_order, [paths[i] for i in task], options))
                futures[-1].add_done_callback(lambda f, task=task: finished_task(f, task))
            for fut, task in zip(reversed(futures), reversed(tasks), strict=True):
                if not fut.cancel():  # a worker has it: those before it are theirs too
                    break
                here(task)
            for fut in futures:
                if not fut.cancelled():
                    fut.result()  # a worker's error is raised here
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
