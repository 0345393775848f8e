"""core.heap: freed memory kept for reuse where the C library is glibc."""

from __future__ import annotations

import platform
import subprocess
import sys

from suture.pipeline.core.heap import keep_freed_memory


def test_keep_freed_memory_on_glibc_only():
    glibc = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"
    assert keep_freed_memory() is glibc
    assert keep_freed_memory() is glibc  # once per process; asked again, the same answer


def test_large_temporaries_reuse_their_pages():
    """The same 8 MB temporaries made 40 times: with the heap kept, the pages are touched once,
    not once per temporary (fewer than a quarter of the minor page faults)."""
    if not (sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"):
        return
    script = """
import resource, sys
import numpy as np
from suture.pipeline.core.heap import keep_freed_memory
if sys.argv[1] == "kept":
    keep_freed_memory()
a = np.ones(1_000_000)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(40):
    b = a * 2.0
    c = b + a
    del b, c
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""
    faults = _faults(script, "default", "kept")
    assert faults["kept"] * 4 < faults["default"], faults


def test_a_threads_large_blocks_reuse_the_kept_heap():
    """A thread making the same four 20 MB blocks 20 times (validate's exporter thread writing GLBs):
    with the main arena shared, they come from the heap kept for reuse, not from a thread arena
    whose heaps are mapped and unmapped again (fewer than a third of the minor page faults)."""
    if not (sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"):
        return
    script = """
import resource, sys, threading
from suture.pipeline.core.heap import keep_freed_memory, share_main_arena
keep_freed_memory()
if sys.argv[1] == "shared":
    assert share_main_arena()

def work():
    for _ in range(20):
        blocks = [bytearray(20_000_000) for _ in range(4)]  # more than a thread heap holds
        for b in blocks:
            b[::4096] = b"x" * len(b[::4096])
        del blocks

before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
t = threading.Thread(target=work)
t.start()
t.join()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""
    faults = _faults(script, "own", "shared")
    assert faults["shared"] * 3 < faults["own"], faults


def _faults(script: str, *modes: str) -> dict[str, int]:
    """The minor page faults ``script`` prints, run in a process of its own with each mode."""
    return {
        mode: int(
            subprocess.run(
                [sys.executable, "-c", script, mode], capture_output=True, text=True, check=True
            ).stdout
        )
        for mode in modes
    }
