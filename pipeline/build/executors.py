"""Where a build's tasks run: a local process pool (one task per asset, its stages in turn), or a
Dask distributed cluster (one task per (asset, stage), each depending on the one before, and one per
asset putting its output in place), an existing one or a LocalCluster started for the build."""

from __future__ import annotations

import importlib
import multiprocessing
import queue
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from suture.pipeline.build import task
from suture.pipeline.build.cache import Cache
from suture.pipeline.build.plan import Request
from suture.pipeline.core.errors import UsageError

_events = None  # a worker's queue to the build's display


def _init_worker(events) -> None:
    global _events
    _events = events


def _emit(event: dict) -> None:
    if _events is not None:
        _events.put(event)


def _import_all(modules: list[str]) -> None:
    for m in modules:
        importlib.import_module(m)


def _run_asset(req: Request, cache_dir: Path, force: bool, logs: Path) -> task.Done:
    return task.plan_and_run(req, cache_dir, force, logs, _emit)


def run_local(
    assets: list[Request],
    jobs: int,
    cache_dir: Path,
    force: bool,
    logs: Path,
    emit: Callable[[dict], None],
    preload: list[str] = (),
) -> Iterator[task.Done]:
    """Each asset planned and its stages run in one of ``jobs`` worker processes, forked from a
    server that imported ``preload`` once; yields each asset's outcome as it ends, passing the
    workers' events to ``emit``; a bad option stops the build."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["suture.pipeline.build.task", *preload])
    events = ctx.Queue()
    stop = threading.Event()

    def relay() -> None:
        while not stop.is_set():
            try:
                emit(events.get(timeout=0.1))
            except queue.Empty:
                continue

    relay_thread = threading.Thread(target=relay, daemon=True)
    relay_thread.start()
    pool = ProcessPoolExecutor(min(jobs, len(assets)) or 1, mp_context=ctx, initializer=_init_worker, initargs=(events,))  # fmt: skip
    try:
        futures = [pool.submit(_run_asset, a, cache_dir, force, logs) for a in assets]
        for f in as_completed(futures):
            done = f.result()
            if done.usage is not None:
                raise task.refusal(done.usage)
            yield done
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        stop.set()
        relay_thread.join()


def run_dask(
    requests: list[Request],
    scheduler: str | None,
    local_workers: int | None,
    cache_dir: Path,
    force: bool,
    logs: Path,
    emit: Callable[[dict], None],
    preload: list[str] = (),
) -> Iterator[task.Done]:
    """Each asset planned on a worker, then every (asset, stage) as a Dask task depending on the one before, on the scheduler at
    ``scheduler`` or a LocalCluster of ``local_workers`` processes; Dask reruns the tasks of a lost
    worker (what they wrote before is replaced by the same bytes)."""
    try:
        import dask  # deferred: only farm builds need Dask
        from distributed import Client, LocalCluster, as_completed  # deferred: as above
        from distributed.utils import get_mp_context  # deferred: as above
    except ImportError:
        raise UsageError("Dask is not installed (pip install 'suture[farm]')") from None
    cluster = None
    if scheduler is None:
        # workers forked from a server that imported the stages once (as the local pool's are),
        # without the statistical profiler sampling every task's stack 100 times a second
        settings = {"distributed.worker.profile.enabled": False, "distributed.worker.multiprocessing-method": "forkserver"}  # fmt: skip
        with dask.config.set(settings):
            get_mp_context().set_forkserver_preload(["distributed", "suture.pipeline.build.task", *preload])  # fmt: skip
            cluster = LocalCluster(n_workers=local_workers, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=50)  # fmt: skip
    try:
        with Client(cluster if cluster is not None else scheduler, timeout="20s") as client:
            if cluster is None:  # a farm's workers import the stages before the first task
                client.run(_import_all, list(preload))
            # planned on the workers (imports the stages where they are imported anyway)
            planned = client.gather(client.map(task.plan, requests, pure=False, retries=2))
            bad = next((p for p in planned if isinstance(p, tuple)), None)
            if bad is not None:
                raise task.refusal(bad)
            cache = Cache(cache_dir)
            for a in planned:
                emit({"event": "planned", "asset": a.source.name, "stages": [j.label for j in a.stages if force or not cache.has(j.key)]})  # fmt: skip
            finals = []
            for a in planned:
                name = a.source.name
                prev = None
                for i, job in enumerate(a.stages):
                    prev = client.submit(task.run_one, a, i, cache_dir, force, prev, key=f"{name}:{job.label}:{job.key[:12]}", pure=False, retries=2)  # fmt: skip
                    prev.add_done_callback(lambda f, n=name, s=job.label: emit({"event": "done", "asset": n, "stage": s}))  # fmt: skip
                finals.append(client.submit(task.assemble, a, cache_dir, logs, prev, key=f"{name}:assemble:{a.config[:12]}", pure=False, retries=2))  # fmt: skip
            for f in as_completed(finals):
                yield f.result()
    except OSError as e:
        raise UsageError(f"cannot reach the Dask scheduler: {e}", scheduler) from None
    finally:
        if cluster is not None:
            cluster.close()
