"""Imported by the fork server that ``server.prestart`` started before the build knew its stages:
waits for the file naming the modules its workers need (and their numeric libraries' thread
counts), then imports them, so that the workers it forks start with them imported."""

from __future__ import annotations

import importlib
import json
import os
import signal
import time

from suture.pipeline.build.server import PRELOAD_FILE

POLL = 0.002  # seconds between looks for the file (it comes within a fraction of a second)


def _wait() -> None:
    path = os.environ.pop(PRELOAD_FILE, None)
    if path is None:
        return
    # a Ctrl-C reaches this whole process group: the server ignores it while it waits and imports
    # (as it does once it serves; the build ends it at exit) instead of printing a traceback, and
    # puts back the handler its forked workers get
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        build = os.getppid()
        while not os.path.exists(path):
            if os.getppid() != build:  # the build ended without telling (nothing to run, an error)
                os._exit(0)
            time.sleep(POLL)
        with open(path) as f:
            told = json.load(f)
        os.environ.update(told["environment"])  # before the libraries that read it load
        for name in told["modules"]:
            try:
                importlib.import_module(name)
            except ImportError:  # as the fork server's own preloading: the worker reports it
                pass
    finally:
        signal.signal(signal.SIGINT, previous)


_wait()
