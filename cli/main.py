"""Entry point of the ``suture`` command."""

from __future__ import annotations

import atexit
import os
import sys
import threading
from typing import NoReturn

from suture.cli.app import QUICK_EXIT, LazyGroup, cli


def main() -> None:
    try:
        cli(prog_name="suture")
    except SystemExit as e:
        if LazyGroup.resolved in QUICK_EXIT:
            quick_exit(e.code)
        raise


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
