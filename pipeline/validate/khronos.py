"""The Khronos glTF validator (npm ``gltf-validator``), run by node as one long-lived process per
worker (``khronos.mjs``), so its start-up (half a second) is paid once; files are queued to it and
answered while the worker goes on with other rules (node runs on the other core). Bytes it already
validated in this process, self-contained, are answered again without a second validation (see
``khronos.mjs``: the GLB exported from an asset ingested from a GLB of the same run)."""

from __future__ import annotations

import atexit
import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import threading
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path

from suture.pipeline.core.heap import share_main_arena

SCRIPT = Path(__file__).with_name("khronos.mjs")
HOW_TO_GET = (
    "the Khronos glTF validator is not installed: the gltf rules did not run (install node and "
    "'npm install gltf-validator', then set SUTURE_NODE_MODULES to that node_modules folder)"
)
ENDED = "the Khronos glTF validator process ended"
SEVERITY = {0: "error", 1: "warning", 2: "info", 3: "info"}  # hints are reported as info


def node_modules() -> Path | None:
    """The node_modules folder holding gltf-validator: SUTURE_NODE_MODULES, else the source tree's
    ci/node/node_modules (where ci/setup installs it); None without node or the package."""
    if shutil.which("node") is None:
        return None
    env = os.environ.get("SUTURE_NODE_MODULES")
    candidates = [Path(env)] if env else []
    candidates.append(Path(__file__).resolve().parents[2] / "ci" / "node" / "node_modules")
    return next((c for c in candidates if (c / "gltf-validator").is_dir()), None)


class Validator:
    """One node process answering file after file, in the order they were submitted; a thread
    reads its answers, so files can be queued while the caller does other work (``submit``)."""

    def __init__(self, modules: Path) -> None:
        self.proc = subprocess.Popen(
            ["node", str(SCRIPT), str(modules)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            bufsize=1,
        )
        self._lock = threading.Lock()
        self._waiting: deque[tuple[Future, Callable | None, Path]] = deque()
        self._ended = False
        self._closed = False  # ended by ``close``, not by a file
        self.reused = 0  # answers given again for bytes validated before
        self._scratch: Path | None = None
        threading.Thread(target=self._answers, daemon=True).start()
        atexit.register(self.close)
        # a multiprocessing worker (a build's) ends by os._exit: its atexit handlers never run,
        # multiprocessing's own finalizers do
        if (mp := sys.modules.get("multiprocessing.util")) is not None:
            mp.Finalize(None, self.close, exitpriority=0)

    def close(self) -> None:
        """Ends the node process (its input closed), waits for it and removes the scratch folder."""
        self._closed = True
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)
            self._scratch = None

    def scratch(self) -> Path:
        """A temporary folder for files made to be validated (one for the process: a folder made
        and removed per file costs more than the file), removed by ``close``."""
        if self._scratch is None or not self._scratch.is_dir():
            self._scratch = Path(tempfile.mkdtemp(prefix="suture-validate-"))
        return self._scratch

    def submit(
        self, path: Path, then: Callable[[], None] | None = None, again: bool = True
    ) -> Future:
        """Queues one file; the future's result is its report (see ``report``). ``then`` runs once
        the validator is done with the file (to remove a temporary one). A process that has ended
        hands the file to the next one (``again``: once)."""
        fut: Future = Future()
        with self._lock:
            if not self._ended and not self._closed:  # closed: its input is, before it has ended
                self._waiting.append((fut, then, path))
                try:
                    self.proc.stdin.write(str(Path(path).resolve()) + "\n")
                    self.proc.stdin.flush()
                    return fut
                except (OSError, ValueError):  # it ended (or its input closed): none is waiting
                    self._waiting.pop()
        nxt = validator() if again and not self._closed else None
        if nxt is not None and nxt is not self:
            return nxt.submit(path, then, again=False)
        if then is not None:
            then()
        fut.set_result({"failure": ENDED})
        return fut

    def report(self, path: Path) -> dict:
        """The validator's report of one file: counts and messages (code, severity, pointer,
        message), or {"failure": why} when it could not validate it."""
        return self.submit(path).result()

    def _answers(self) -> None:
        for line in self.proc.stdout:
            with self._lock:
                fut, then, _ = self._waiting.popleft()
            if then is not None:
                then()
            answer = json.loads(line)
            if answer.pop("reused", False):
                self.reused += 1
            fut.set_result(answer)
        with self._lock:
            self._ended = True
            left = list(self._waiting)
            self._waiting.clear()
        # the file it was validating ended it (node ran out of memory, the validator threw where
        # khronos.mjs cannot catch it): that file's answer is the failure, the others go to a new
        # process (unless this one was closed: then they fail too)
        for k, (fut, then, path) in enumerate(left):
            if k == 0 or self._closed:
                if then is not None:
                    then()
                fut.set_result({"failure": f"{ENDED} while validating the file"})
                continue
            nxt = validator()
            if nxt is None or nxt is self:
                fut.set_result({"failure": ENDED})
                continue
            nxt.submit(path, then, again=False).add_done_callback(lambda f, to=fut: relay(f, to))


_validator: Validator | None = None
_starting = threading.Lock()


def relay(done: Future, to: Future) -> None:
    """``to`` takes ``done``'s result or exception."""
    e = done.exception()
    if e is not None:
        to.set_exception(e)
    else:
        to.set_result(done.result())


def validator() -> Validator | None:
    """This process's validator (started on first use), or None when it is not installed."""
    global _validator
    with _starting:  # the answers' thread of an ended process may start the next one
        if _validator is None or _validator.proc.poll() is not None or _validator._ended:
            modules = node_modules()
            _validator = Validator(modules) if modules is not None else None
        return _validator


def prestart() -> None:
    """The validate command's first step, before its imports: the process's threads share the main
    heap (``core.heap.share_main_arena``, set before its first thread, the answers' reader,
    starts), the validator is started, its start-up overlapping the imports, and the glTF/GLB
    files named on the command line are validated while the imports run (``early``)."""
    share_main_arena()
    if validator() is not None:
        argv = sys.argv[1:]
        early(argv[argv.index("validate") + 1 :] if "validate" in argv else [])


_early: dict[str, Future] = {}  # resolved path -> the answer to a file queued before the inputs
_early_todo: deque[str] = deque()


def early(args: list[str]) -> None:
    """Queues the glTF/GLB files among ``args`` to the validator, largest first (the order the
    command begins them in), one at a time, until ``stop_early``: the other core is idle while the
    command imports its modules (a third of a second), and node validates the first files then
    (a large GLB takes it 0.16 s) instead of after. ``early_answer`` hands a queued file's answer to
    the input that names it; one no input claims (a value of an option, a file a worker takes, gltf
    rules not selected) cost only that idle time."""
    files = []
    for a in args:
        if a.lower().endswith((".glb", ".gltf")):
            try:
                st = os.stat(a)
            except (OSError, ValueError):
                continue
            if stat.S_ISREG(st.st_mode):
                files.append((-st.st_size, os.path.realpath(a)))
    files.sort(key=lambda f: f[0])  # stable: ties in the order given, as the command takes them
    _early_todo.extend(dict.fromkeys(path for _, path in files))
    _queue_next()


def _queue_next(done: Future | None = None) -> None:
    """Queues the next early file once the one before is answered (called on the answers' thread)."""
    if done is not None and done.exception() is not None:  # the process ended
        _early_todo.clear()
    v = _validator
    try:
        path = _early_todo.popleft()
    except IndexError:  # none left, or stopped
        return
    if v is not None:
        _early[path] = fut = v.submit(path)
        fut.add_done_callback(_queue_next)


def stop_early() -> None:
    """No more files are queued early: the command begins its inputs, which queue their own."""
    _early_todo.clear()


def early_answer(path: Path) -> Future | None:
    """The answer to ``path`` queued early (once; None when it was not), unless its process ended."""
    if not _early:
        return None
    fut = _early.pop(os.path.realpath(path), None)
    return None if fut is None or (fut.done() and fut.exception() is not None) else fut
