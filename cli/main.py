"""Entry point of the ``suture`` command: its start-up and its exit."""

from __future__ import annotations

import atexit
import gc
import os
import sys
import threading
from typing import NoReturn

# the collector is off while this module's imports run too (see main), unless an importer turned it off
_collecting = gc.isenabled()
gc.disable()
try:
    from suture.cli import app
    from suture.cli.app import cli  # noqa: F401 - the group, as tests and scripts import it
finally:
    if _collecting:
        gc.enable()


def main() -> None:
    # The collector is off while start-up imports the command's modules (click, numpy, pxr: tens of
    # thousands of objects and no garbage, which the collector would otherwise walk again and again), then
    # those are frozen out of its generations (app.LazyGroup.get_command).
    gc.disable()
    app.LazyGroup.on_import = _started
    try:
        app.cli(prog_name="suture")  # click's standalone mode always ends in SystemExit
    except SystemExit as e:
        code = e.code
    else:
        code = 0
    finally:
        app.LazyGroup.on_import = None
        gc.enable()
    if app.LazyGroup.resolved in app.QUICK_EXIT:
        quick_exit(code)
    sys.exit(code)


def _started() -> None:
    gc.freeze()
    gc.enable()


def quick_exit(code: object) -> NoReturn:
    """Ends the process as ``sys.exit(code)`` would, without the interpreter's teardown: other
    threads that are not daemons are waited for, the atexit handlers run (the Khronos validator's
    process ended, temporary folders removed), stdout and stderr flushed; the modules and objects
    are not freed one by one and there is no final garbage collection."""
    if code is None:
        status = 0
    elif isinstance(code, int):
        status = code
    else:
        print(code, file=sys.stderr)
        status = 1
    shutdown = getattr(threading, "_shutdown", None)
    if shutdown is not None:  # as the interpreter's exit: threading's exit hooks (a thread pool's
        shutdown()  # idle workers woken), then every other thread that is not a daemon joined
    else:  # pragma: no cover - an interpreter without it
        for t in threading.enumerate():
            if t is not threading.main_thread() and not t.daemon:
                t.join()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader gone (| head) or the stream closed
            pass
    os._exit(status)


if __name__ == "__main__":
    main()
