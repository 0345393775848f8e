"""The validate stage: every input (paths, folders, globs) checked by the selected rules, in one
process or a pool of them (``jobs``), into one typed result; ``validate_asset`` checks one."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from suture.pipeline.cages import stage as cages_stage
from suture.pipeline.render.stage import RenderOptions
from suture.pipeline.render.stage import run as render_run
from suture.pipeline.seams.stage import BuildOptions, build_asset
from suture.pipeline.validate import khronos
from suture.pipeline.validate.engine import validate_input
from suture.pipeline.validate.inputs import expand
from suture.pipeline.validate.options import ValidateOptions
from suture.pipeline.validate.results import AssetReport, ValidateResult
from suture.pipeline.validate.selection import Selection

Progress = Callable[[int, int, str], None]

__all__ = ["AssetReport", "ValidateOptions", "ValidateResult", "validate_asset", "validate_paths"]


class StageTools:
    """The entry points of other stages the rules call (see ``subject.Tools``)."""

    def __init__(self, threads: int) -> None:
        self.threads = threads

    def render(self, path: Path, size: int, samples: int, aov: str = "beauty") -> np.ndarray:
        opts = RenderOptions(width=size, height=size, shadow_samples=samples, ao_samples=samples,
                             threads=self.threads, aov=aov)  # fmt: skip
        r = render_run(Path(path), opts)
        return r.image if aov == "beauty" else r.aov(aov)

    def build_seams(self, asset_dir: Path, **options):
        return build_asset(asset_dir, BuildOptions(**options))

    def cage_bindings(self, stage):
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
    if options.jobs == 1 or len(paths) < 2:
        for i, p in enumerate(paths):
            reports[i] = validate_asset(p, options)
            if progress:
                progress(i + 1, len(paths), str(p))
    else:
        spawn = multiprocessing.get_context("spawn")  # pxr's and TBB's threads do not survive fork
        with ProcessPoolExecutor(min(options.jobs, len(paths)), mp_context=spawn) as pool:
            futures = {pool.submit(validate_asset, p, options): i for i, p in enumerate(paths)}
            for done, fut in enumerate(as_completed(futures), 1):
                reports[futures[fut]] = fut.result()
                if progress:
                    progress(done, len(paths), str(paths[futures[fut]]))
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
