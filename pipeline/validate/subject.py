"""One input as the rules see it: what was read of it (each read once, on first use) and what the
rules leave for the report's pictures."""

from __future__ import annotations

import itertools
import os
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import replace
from functools import cached_property
from pathlib import Path
from typing import Protocol

import numpy as np
from pxr import UsdGeom
from suture.pipeline import export, ingest
from suture.pipeline.core.diagnostics import Diagnostic
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.layers import root_layer_path
from suture.pipeline.core.model import Asset
from suture.pipeline.core.usd_read import open_stage, read_stage
from suture.pipeline.validate import khronos
from suture.pipeline.validate.meshes import MeshView, asset_meshes, usd_meshes
from suture.pipeline.validate.options import ValidateOptions

_exported = itertools.count()  # names the exported GLBs in the scratch folder

CPU_SECONDS = False  # whether reports carry each rule's CPU seconds (``measure_cpu``)


def measure_cpu(on: bool = True) -> None:
    """Reports carry each rule's CPU seconds (``AssetReport.cpu_seconds``) beside its wall
    seconds. A thread's CPU clock is a system call (the wall clock is not): two per rule and input
    are 0.1-0.2 ms of a small input's 4 ms, so only a benchmark that reads them asks for them."""
    global CPU_SECONDS
    CPU_SECONDS = on


def clock() -> tuple[float, float]:
    """(wall seconds, this thread's CPU seconds, 0 unless ``measure_cpu``), to time a rule by."""
    return time.perf_counter(), time.thread_time() if CPU_SECONDS else 0.0


_exports: queue.SimpleQueue | None = None  # the exporter thread's work, and the process it is in
_exports_pid = 0


def _export_later(work: Callable[[], None]) -> None:
    """Runs ``work`` on the exporter thread of this process (one, so the GLBs that ``gltf/export``
    validates are written and queued in order). Most of an export runs without the GIL (the texture
    decoded and CRC-checked, the GLB written by the native writer): on a large asset it overlaps
    this thread's other rules. A daemon thread: a process that ends never waits for it (a build's
    worker stopped by Ctrl-C while the thread started, or with work queued, would otherwise hang in
    its exit); reports wait for their answers themselves (``Subject.close``)."""
    global _exports, _exports_pid
    if _exports is None or _exports_pid != os.getpid():  # a forked child has no such thread
        todo: queue.SimpleQueue = queue.SimpleQueue()
        thread = threading.Thread(target=_run_exports, args=(todo,), name="suture-export")
        thread.daemon = True
        thread.start()
        _exports, _exports_pid = todo, os.getpid()  # set once it runs (start may be interrupted)
    _exports.put(work)


def _run_exports(todo: queue.SimpleQueue) -> None:
    while True:
        todo.get()()


class Tools(Protocol):
    """The other stages' entry points that rules call (a stage's library may not import them:
    ``validate.stage`` passes them in)."""

    def render(self, path: Path, size: int, samples: int, aov: str = "beauty") -> np.ndarray:
        """(H, W, 4) linear image of the asset, reference mode, its camera or the iso view."""

    def build_seams(self, asset_dir: Path, **options):
        """``seams.stage.build_asset`` with BuildOptions(**options)."""

    def cage_bindings(self, stage) -> tuple[dict, list]:
        """``cages.stage.load_bindings``: (rig vertex ids by cage name, per bound mesh (prim, A, B,
        faces, rest vertices, b))."""


class Subject:
    """An input being validated: ``open()`` it (InputError when it cannot be read at all), then
    the rules read ``stage``, ``asset``, ``meshes``, ``gltf_report`` ... ."""

    def __init__(self, path: Path, kind: str, key: str, options: ValidateOptions, tools: Tools):
        self.path, self.kind, self.key = Path(path), kind, key
        self.options, self.tools = options, tools
        self.file = self.path
        self.stage = None
        self.diagnostics: list[Diagnostic] = []  # what USD posted while this input was validated
        self.asset_problem = ""  # why ``asset`` is None
        self.pictures: dict[str, bytes] = {}  # PNGs for the HTML report, by name
        self.notes: dict = {}  # what one rule measured that another (or a picture) reuses
        self._queued: dict[str, Future] = {}  # the Khronos validator's answers to come
        self.background: dict[str, tuple[float, float]] = {}  # rule -> (wall, CPU) on other threads

    def open(self) -> None:
        if self.kind == "usd":
            self.file = root_layer_path(self.path)
            self.stage = open_stage(self.file, self.diagnostics, self.options.read)
        elif not self.path.is_file():
            raise InputError("no such file", self.path)
        elif self.kind == "gltf" and self.asset is None:  # its model reads: so did its document
            try:
                ingest.read_document(self.path)
            except InputError:  # unreadable when the Khronos validator cannot read it either
                if self.gltf_report is None or "failure" in self.gltf_report:
                    raise
        elif self.kind == "mesh" and self.asset is None:
            raise InputError(self.asset_problem, self.path)

    @cached_property
    def asset(self) -> Asset | None:
        """The asset model (USD through the stage already open), or None with ``asset_problem``."""
        try:
            if self.stage is not None:
                return read_stage(self.stage, self.file, None, self.options.read)
            # a glTF without meshes is valid glTF: gltf/import reports it, the other rules see none
            return ingest.load(
                self.file, replace(self.options.read, allow_empty=self.kind == "gltf")
            )
        except InputError as e:
            self.asset_problem = e.problem
            return None

    @cached_property
    def meshes(self) -> list[MeshView]:
        if self.stage is not None:
            return usd_meshes(self.stage)
        return asset_meshes(self.asset) if self.asset is not None else []

    def queue_gltf(self) -> None:
        """Queues this glTF/GLB file to the Khronos validator (``gltf_report`` collects it)."""
        v = khronos.validator()
        if v is not None and "gltf" not in self._queued:
            early = khronos.early_answer(self.file)
            self._queued["gltf"] = early if early is not None else v.submit(self.file)

    def queue_export(self) -> None:
        """Exports the asset as a GLB into the validator's scratch folder (the file removed once
        validated) and queues it to the Khronos validator (``exported_gltf_report`` collects it),
        both on the exporter thread (``_export_later``) while this one goes on with the others."""
        v = khronos.validator()
        asset = self.asset
        if v is None or asset is None or "export" in self._queued:
            return
        glb = v.scratch() / f"{next(_exported)}-{self.file.stem}.glb"
        self._queued["export"] = answer = Future()

        def work() -> None:  # resolves ``answer`` whatever happens (the report waits for it)
            t0, c0 = clock()
            try:
                try:
                    export.save(asset, glb, export.WriteOptions(staged=False))
                finally:  # before the answer can come (the report reads it once the answers came)
                    t1, c1 = clock()
                    wall, cpu = t1 - t0, c1 - c0
                    self.background["gltf/export"] = (wall, cpu)
                validated = v.submit(glb, then=lambda: glb.unlink(missing_ok=True))
            except Exception as e:  # raised where the rule collects it, as the rule's own error
                glb.unlink(missing_ok=True)
                answer.set_exception(e)
                return
            validated.add_done_callback(lambda f: khronos.relay(f, answer))

        _export_later(work)

    @cached_property
    def gltf_report(self) -> dict | None:
        """The Khronos validator's report of this glTF/GLB file (None when it is not installed)."""
        self.queue_gltf()
        return self._queued["gltf"].result() if "gltf" in self._queued else None

    @cached_property
    def exported_gltf_report(self) -> dict | None:
        """The Khronos validator's report of the GLB suture exports from this asset."""
        self.queue_export()
        return self._queued["export"].result() if "export" in self._queued else None

    def ready(self) -> bool:
        """Whether every answer queued for it has come."""
        return all(fut.done() for fut in self._queued.values())

    def close(self) -> None:
        """Waits for what is still queued (its temporary files go)."""
        for fut in self._queued.values():
            fut.exception()

    def meters_per_unit(self) -> float | None:
        """As declared: the stage's metersPerUnit, 1 for glTF, None for formats without units."""
        if self.kind == "gltf":
            return 1.0
        if self.stage is None:
            return None
        return float(UsdGeom.GetStageMetersPerUnit(self.stage))
