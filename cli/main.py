"""Entry point of the ``suture`` command: its start-up and its exit."""

from __future__ import annotations

import atexit
import gc
import os
import sys
import threading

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
    if app.LazyGroup.resolved in app.FAST_EXIT:
        _exit_now(code)
    sys.exit(code)


def _started() -> None:
    gc.freeze()
    gc.enable()


def _exit_now(code: object) -> None:
    """Ends the process as ``sys.exit(code)`` would, less the interpreter's finalization (tearing down
    every module and library object of numpy, pxr and OpenImageIO, and joining the libraries' thread
    pools: about 0.1 s of CPU and 0.2-0.3 s of wall time under load, after the outputs are written).
    The exit handlers still run and the standard streams are flushed; with another Python thread
    alive, or a code that is not a number, it exits the ordinary way."""
    if code is None:
        code = 0
    if not isinstance(code, int) or threading.active_count() > 1:
        sys.exit(code)
    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed or broken stream: let the interpreter report it
        sys.exit(code)
    os._exit(code & 0xFF)


if __name__ == "__main__":
    main()
