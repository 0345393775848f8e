"""xatlas' chart and packing pass (``generate``), run here or, for a mesh big enough that it takes
seconds, in a child process (``generate_apart``): xatlas reports no progress and holds the GIL
while it works, so only a process of its own leaves this one free to show that it is still at it
(and a crash of xatlas ends that process, not suture).

Run as a script (``python xatlas_run.py``) it reads the mesh as an .npz on stdin and writes the
atlas as one on stdout; it imports numpy and xatlas only, so it starts in a fraction of a second."""

from __future__ import annotations

import io
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

import numpy as np

APART = 5000  # triangles from which generate_apart runs xatlas in a child process
BEAT = 0.5  # seconds between two heartbeats


def generate(points: np.ndarray, triangles: np.ndarray, resolution: int, padding: int) -> dict:
    """xatlas on one mesh (float32 points, uint32 triangles): {vmapping, indices, uvs, charts,
    utilization, width, height}."""
    import xatlas  # deferred: the script imports it only once it has read its input

    atlas = xatlas.Atlas()
    atlas.add_mesh(np.ascontiguousarray(points, dtype=np.float32), np.ascontiguousarray(triangles, dtype=np.uint32))  # fmt: skip
    pack = xatlas.PackOptions()
    pack.resolution = int(resolution)
    pack.padding = int(padding)
    pack.bilinear = True
    atlas.generate(xatlas.ChartOptions(), pack)
    vmapping, indices, uvs = atlas[0]
    return {
        "vmapping": vmapping, "indices": indices, "uvs": uvs, "charts": int(atlas.chart_count),
        "utilization": float(atlas.utilization), "width": int(atlas.width), "height": int(atlas.height),
    }  # fmt: skip


def _pack(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    return buf.getvalue()


def _unpack(data: bytes) -> dict:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def generate_apart(
    points: np.ndarray,
    triangles: np.ndarray,
    resolution: int,
    padding: int,
    beat: Callable[[float], None],
) -> dict:
    """``generate`` in a child process, calling ``beat(seconds so far)`` every ``BEAT`` seconds
    while it runs."""
    job = _pack({"points": points.astype(np.float32), "triangles": triangles.astype(np.uint32),
                 "resolution": resolution, "padding": padding})  # fmt: skip
    with tempfile.TemporaryFile() as stdin, tempfile.TemporaryFile() as stdout, tempfile.TemporaryFile() as stderr:  # fmt: skip
        stdin.write(job)
        stdin.seek(0)
        proc = subprocess.Popen([sys.executable, "-I", __file__], stdin=stdin, stdout=stdout, stderr=stderr)  # fmt: skip
        t0 = time.monotonic()
        try:
            while True:
                try:
                    proc.wait(timeout=BEAT)
                    break
                except subprocess.TimeoutExpired:
                    beat(time.monotonic() - t0)
        finally:
            if proc.poll() is None:  # interrupted (Ctrl-C): xatlas stops with us
                proc.kill()
                proc.wait()
        stdout.seek(0)
        stderr.seek(0)
        out, err = stdout.read(), stderr.read()
    if proc.returncode != 0:
        last = err.decode(errors="replace").strip().splitlines()[-1:] or [f"exit status {proc.returncode}"]  # fmt: skip
        why = f"signal {-proc.returncode}" if proc.returncode < 0 else last[0]
        raise RuntimeError(f"xatlas failed on {len(triangles)} triangles ({why})")
    got = _unpack(out)
    return {k: (v.item() if v.ndim == 0 else v) for k, v in got.items()}


if __name__ == "__main__":
    given = _unpack(sys.stdin.buffer.read())
    result = generate(given["points"], given["triangles"], int(given["resolution"]), int(given["padding"]))  # fmt: skip
    sys.stdout.buffer.write(_pack(result))
