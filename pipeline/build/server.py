"""The fork server a build's local workers (the pool's, a LocalCluster's) are forked from: it
imports the stages once. ``suture build`` starts it before its own imports (``prestart``) and
tells it the stages' modules once it knows them; it is ended with the build.

Imports only the standard library: ``prestart`` runs before the command's modules are imported."""

from __future__ import annotations

import atexit
import contextlib
import json
import multiprocessing
import multiprocessing.forkserver
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

PRELOAD_FILE = "SUTURE_BUILD_PRELOAD"  # read by ``preload`` in the server
# the thread pools of the numeric libraries the stages load (numpy's and scipy's OpenBLAS, OpenMP)
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _thread_environment(workers: int) -> dict[str, str]:
    """The numeric libraries' threads per worker process: the cores shared among ``workers`` (at
    least 1), for the variables the user did not set. OpenBLAS's idle threads spin: with -j 2 on
    2 cores each worker's spun beside the other worker (0.27 s CPU of a 50-asset build with
    -j 1, on the core the worker does not use)."""
    threads = max(1, _cores() // max(1, workers))
    return {k: str(threads) for k in THREAD_VARIABLES if k not in os.environ}


@contextlib.contextmanager
def _library_threads(workers: int) -> Iterator[None]:
    """``_thread_environment`` in this process's environment while a server started inside
    inherits it (the libraries read it when they load there); as it was afterwards."""
    saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    os.environ.update(_thread_environment(workers))
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


_told: Path | None = None  # the file a server started by ``prestart`` waits for


def prestart() -> None:
    """``suture build``'s first step, before its imports (``cli.app.PRESTART``): the server starts
    now and imports the build's own modules (0.1 s, no pxr: suture's schema plug-in goes to USD
    through PXR_PLUGINPATH_NAME) while this process imports the command, reads the configuration
    and plans, then waits to be told the stages' modules (``start_server``). Not for --scheduler
    or --dry-run, which fork no worker; a server never told (nothing to run, an error, a scheduler
    from suture.toml) is ended at exit."""
    global _told
    args = sys.argv[sys.argv.index("build") + 1 :] if "build" in sys.argv else []
    if any(a.partition("=")[0] in ("--scheduler", "--dry-run") for a in args):
        return
    folder = Path(tempfile.mkdtemp(prefix="suture-build-"))
    _told = folder / "preload.json"
    multiprocessing.get_context("forkserver").set_forkserver_preload(
        ["suture.pipeline.build.task", "suture.pipeline.build.preload"]
    )
    os.environ[PRELOAD_FILE] = str(_told)
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        del os.environ[PRELOAD_FILE]
    atexit.register(_end_prestarted, folder)


def _end_prestarted(folder: Path) -> None:
    stop_server()
    shutil.rmtree(folder, ignore_errors=True)


def start_server(modules: list[str], workers: int) -> None:
    """The server importing ``modules`` once, with the numeric libraries' threads of ``workers``
    processes: the one ``prestart`` started, told them now (it has imported the build's own
    modules meanwhile), else one started here."""
    global _told
    server = multiprocessing.forkserver._forkserver
    if _told is not None and server._forkserver_pid is not None:
        told, _told = _told, None
        tmp = told.with_suffix(".tmp")
        tmp.write_text(json.dumps({"modules": modules, "environment": _thread_environment(workers)}))  # fmt: skip
        os.replace(tmp, told)  # whole: the server polls for it
        return
    multiprocessing.get_context("forkserver").set_forkserver_preload(modules)
    with _library_threads(workers):
        multiprocessing.forkserver.ensure_running()


def stop_server() -> None:
    """Ends the server at once, once the workers it forked have ended. Left to itself it ends when
    this process does, tearing down an interpreter holding the stages' libraries (pxr, scipy,
    OpenBLAS's threads): 0.3-0.4 s after the build, which a caller reading the build's output
    waits for (the server holds its stdout)."""
    server = multiprocessing.forkserver._forkserver
    with server._lock:
        if server._forkserver_pid is None:
            return
        with contextlib.suppress(ProcessLookupError):
            os.kill(server._forkserver_pid, signal.SIGKILL)
        server._stop_unlocked()  # reaps it, closes its pipe and removes its socket
