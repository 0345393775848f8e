"""Where a build's tasks run: a local process pool (one task per asset, its stages in turn), or a
Dask distributed cluster (one task per (asset, stage), each depending on the one before, the first
planning the asset and the last putting its output in place), an existing one or a LocalCluster
started for the build."""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import multiprocessing
import threading
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from suture.pipeline.build import task
from suture.pipeline.build.plan import Request
from suture.pipeline.build.result import WorkerLost
from suture.pipeline.build.server import start_server, stop_server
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
    workers = min(jobs, len(assets)) or 1
    start_server(["suture.pipeline.build.task", *preload], workers)
    events = ctx.Queue()

    relayed = [0]  # events passed on so far

    def relay() -> None:  # until the None put after the workers have ended (no polling)
        while (event := events.get()) is not None:
            emit(event)
            relayed[0] += 1

    relay_thread = threading.Thread(target=relay, daemon=True)
    relay_thread.start()
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker, initargs=(events,))  # fmt: skip
    try:
        futures = {pool.submit(_run_asset, a, cache_dir, force, logs): a for a in assets}
        for f in as_completed(futures):
            try:
                done = f.result()
            except BrokenProcessPool:
                raise WorkerLost(
                    [a.relative for g, a in futures.items() if not _finished(g)]
                ) from None
            if done.usage is not None:
                raise task.refusal(done.usage)
            yield done
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        # the workers have ended, their events sent: the relay ends at once after the last one
        # (polling for a stop flag every 0.1 s kept every build up to 0.1 s longer)
        events.put(None)
        _join_relay(relay_thread, relayed, events)
        stop_server()


def _finished(f: Future) -> bool:
    """Whether the asset's task ended with its outcome (a lost worker fails the rest)."""
    return f.done() and not f.cancelled() and f.exception() is None


RELAY_GRACE = 1.0  # seconds the relay may pass on nothing before the build stops waiting for it


def _join_relay(relay_thread: threading.Thread, relayed: list[int], events) -> None:
    """Waits for the relay while it passes events on. A worker killed while it wrote to the queue
    (the pool's own SIGTERM to the rest once one died, a SIGKILL) leaves the queue's write lock
    held: the None never arrives, and this process stops waiting instead of hanging (its own
    write of the None abandoned, so that its exit does not wait for it either)."""
    while relay_thread.is_alive():
        seen = relayed[0]
        relay_thread.join(RELAY_GRACE)
        if relay_thread.is_alive() and relayed[0] == seen:
            events.cancel_join_thread()
            return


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
    """Every asset as Dask tasks on the scheduler at ``scheduler`` or a LocalCluster of
    ``local_workers`` processes: each of its stages depending on the one before, the first planning
    it and the last putting its output in place; the whole graph is submitted at once (a plan goes
    to its stages on the worker that made it, not through this process), while a LocalCluster's
    workers are still starting. Dask reruns the tasks of a lost worker (what they wrote before is replaced by
    the same bytes)."""
    if scheduler is None and importlib.util.find_spec("distributed") is not None:
        # the LocalCluster's workers are forked from a server that imports Dask and the stages
        # once; started first, it imports them on the other core while this process imports Dask
        # and starts the scheduler (the workers' start-up no longer waits for both, one by one)
        start_server(["distributed", "suture.pipeline.build.task", *preload], local_workers or 1)
    try:
        import dask  # deferred: only farm builds need Dask
        from distributed import Client, LocalCluster, as_completed  # deferred: as above
    except ImportError:
        raise UsageError("Dask is not installed (pip install 'suture[farm]')") from None
    cluster = None
    # this build's task keys, apart from another build's on a shared scheduler
    build = uuid.uuid4().hex[:8]
    # a LocalCluster's workers forked from a server that imported the stages once (as the local
    # pool's are), and none of what a build on two cores pays for and does not use: the dashboard,
    # the statistical profiler sampling every task's stack 100 times a second, the memory monitor
    # of every worker and nanny (10 times a second; the local pool has none either), the system
    # monitor's samples twice a second and each event loop's 50 ticks a second; and no work
    # stealing: an asset's next stage runs where its scratch folder is (a stage moved to the other
    # worker fills a new one from the cache and reads the model again)
    settings = {
        "distributed.worker.profile.enabled": False,
        "distributed.worker.multiprocessing-method": "forkserver",
        "distributed.worker.memory.target": False, "distributed.worker.memory.spill": False,
        "distributed.worker.memory.pause": False, "distributed.worker.memory.terminate": False,
        "distributed.admin.system-monitor.interval": "10s", "distributed.admin.tick.interval": "1s",
        "distributed.scheduler.work-stealing": False,
    }  # fmt: skip
    try:
        with contextlib.ExitStack() as stack:
            if scheduler is None:
                stack.enter_context(dask.config.set(settings))  # read by the workers as they start
                # its workers start while the graph goes in (scale does not wait for them), and
                # each starts on it as soon as it is up, without waiting for the others
                # the scheduler's HTTP server (health routes) starts even with no dashboard, by
                # default on port 8787: a free loopback port instead, so another cluster or
                # dashboard holding 8787 costs no "Port 8787 is already in use" warning on stderr
                cluster = LocalCluster(n_workers=0, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=50,
                                       scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})  # fmt: skip
                cluster.scale(local_workers)
            client = stack.enter_context(Client(cluster if cluster is not None else scheduler, timeout="20s"))  # fmt: skip
            yield from _submit(client, cluster, requests, cache_dir, force, logs, emit, preload, build, as_completed)  # fmt: skip
    except OSError as e:
        raise UsageError(f"cannot reach the Dask scheduler: {e}", scheduler) from None
    finally:
        if cluster is not None:
            cluster.close()
            stop_server()


def _submit(client, cluster, requests, cache_dir, force, logs, emit, preload, build, as_completed):  # fmt: skip
    """The build's whole graph submitted to ``client`` in one ``compute``: per asset one task per
    stage, each depending on the one before (the first plans the asset, the last puts its output
    in place); yields each asset's outcome as it ends. Keys are STAGE-ASSET-BUILD: Dask groups the
    tasks by STAGE, so the first stages (the roots) form one group that it hands out as workers
    have room, each asset's later stages following its first."""
    import dask  # deferred: only farm builds need Dask
    from dask import delayed  # deferred: as above

    if cluster is None:  # a farm's workers import the stages before the first task
        client.run(_import_all, list(preload))
    topic = task.events_topic(build)
    # each asset's stages to run, told by the worker that planned it (the plan stays there), and
    # each stage's end, told by its worker
    client.subscribe_topic(topic, lambda event: emit(event[1]))
    finals = []
    for rank, r in enumerate(requests):
        name = r.source.name
        first = prev = None
        # the assets in the order given (the largest first), each asset's stages before the next
        # asset's, as the local pool runs them (left to Dask's own order, the last assets given
        # came first, and the largest ran alone at the end)
        with dask.annotate(priority=len(requests) - rank):
            for i, label in enumerate(r.labels):
                last = i == len(r.labels) - 1
                prev = delayed(task.run_step, pure=False, traverse=False)(
                    r if i == 0 else first, i, cache_dir, force, prev, logs if last else None, build,
                    dask_key_name=f"{label}-{name}-{build}",
                )  # fmt: skip
                first = prev if i == 0 else first
        finals.append(prev)
    try:
        # only the last stages' results come back here (the earlier ones, the plans among them,
        # stay on the workers); a future for every stage, with a done callback each for the
        # display, cost this process (whose thread runs the scheduler) a report and a hand-off
        # to Dask's callback thread per stage
        futures = client.compute(finals, retries=2, optimize_graph=False)
        for f in as_completed(futures):
            done = f.result()
            if done.usage is not None:
                raise task.refusal(done.usage)
            yield done
    finally:
        client.unsubscribe_topic(topic)
