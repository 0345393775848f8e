"""Ray queries on Embree: the native core's packets and streams (``build_rays``, Debian's Embree 3, the
renderer's), or embreex (``build_embree``, the clustering stage's visibility), both batched and float32.

The native scene runs its own threads over 16-ray packets (first hits) and 256-ray streams (occlusion),
at 2-3x embreex's rays per CPU-second; ``intersect_rays`` and ``occluded_rays`` take either scene.
embreex's sharp edges, handled here: rays must be float32; OCCLUDED returns 0 for
occluded and -1 for free and is not combined with ``output=1``; ``tnear`` is 0, so
callers offset secondary origins; a float32 ``dists`` array is overwritten in place
(each batch gets a copy); a changed mesh needs a new scene (no refit).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from suture import _native

if TYPE_CHECKING:
    from concurrent.futures import ThreadPoolExecutor

BATCH = 1 << 16


def cached(owner, key, make):
    """``make()`` computed once per ``owner`` object and ``key`` (kept on the owner, freed with it)."""
    store = owner.__dict__.setdefault("_suture_cache", {})
    if key not in store:
        store[key] = make()
    return store[key]


def build_embree(triangles_xyz: np.ndarray):
    """An Embree scene of (T, 3, 3) triangles."""
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    s = rtcs.EmbreeScene()
    TriangleMesh(s, np.ascontiguousarray(triangles_xyz, dtype=np.float32))
    return s


# The BVH's build quality: Embree's medium (binned SAH) builds a fifth of the time of its high quality
# (spatial splits), the 100K-triangle torus in 33 ms of CPU instead of 168 ms, CesiumMan's 4.7K in 1.5 ms
# instead of 7.8, and the bench's close views (1025², 64 + 64 samples) trace in the same time to 2%, with
# byte-identical images, reference and I-Render: a render's whole process pays the build every time,
# and high quality gains nothing here to pay it back.
BUILD_QUALITY = 1  # RTC_BUILD_QUALITY_MEDIUM


def build_rays(triangles_xyz: np.ndarray) -> _native.EmbreeRays:
    """A native Embree scene of (T, 3, 3) triangles (packet and stream queries)."""
    return _native.EmbreeRays(
        np.ascontiguousarray(triangles_xyz, dtype=np.float32), quality=BUILD_QUALITY
    )


_POOLS: dict[int, ThreadPoolExecutor] = {}


def _pool(threads: int) -> ThreadPoolExecutor:
    """One long-lived pool per thread count: renders call this many times per image."""
    if threads not in _POOLS:
        from concurrent.futures import ThreadPoolExecutor  # deferred: embreex's queries only

        _POOLS[threads] = ThreadPoolExecutor(threads, thread_name_prefix="suture-rays")
    return _POOLS[threads]


def _run_batches(work, n: int, threads: int) -> None:
    """Calls ``work((start, stop))`` for every batch of rays, on ``threads`` threads (embreex drops the GIL)."""
    spans = [(i, min(n, i + BATCH)) for i in range(0, n, BATCH)]
    if threads > 1 and len(spans) > 1:
        list(_pool(threads).map(work, spans))
    else:
        for s in spans:
            work(s)


def occluded_rays(
    es,
    origins: np.ndarray,
    dirs: np.ndarray,
    tfar: np.ndarray,
    threads: int = 2,
    negative_blocked: bool = False,
    coherent: bool = False,
) -> np.ndarray:
    """True where the segment origin + t * dir, 0 < t < tfar, hits a triangle. A negative tfar is an
    empty segment (False), or with ``negative_blocked`` a ray not to trace that counts as blocked:
    Embree returns at once for a ray whose tfar is below 0 (its mark of an occluded ray), so such rays
    cost a call and no traversal, without compacting the batch. ``coherent``: rays of nearby origins
    and directions (rays to a light), which the native scene traces as packets."""
    o = np.ascontiguousarray(origins, dtype=np.float32)
    d = np.ascontiguousarray(dirs, dtype=np.float32)
    if isinstance(es, _native.EmbreeRays):  # a negative tfar is not traced there
        far = np.ascontiguousarray(tfar, dtype=np.float32)
        return es.occluded(o, d, far, negative_blocked, threads, coherent).view(bool)
    far = np.ascontiguousarray(tfar if negative_blocked else np.maximum(tfar, 0), dtype=np.float32)
    out = np.zeros(len(o), dtype=bool)

    def work(span):
        a, b = span
        f = far[a:b]
        r = es.run(o[a:b], d[a:b], dists=f.copy(), query="OCCLUDED")
        out[a:b] = (np.asarray(r) == 0) | (f < 0) if negative_blocked else np.asarray(r) == 0

    _run_batches(work, len(o), threads)
    return out


def intersect_rays(
    es, origins: np.ndarray, dirs: np.ndarray, threads: int = 2
) -> dict[str, np.ndarray]:
    """First hits: primID (-1 for a miss), tfar, barycentric u and v, geometric normal Ng."""
    o = np.ascontiguousarray(origins, dtype=np.float32)
    d = np.ascontiguousarray(dirs, dtype=np.float32)
    if isinstance(es, _native.EmbreeRays):
        return es.intersect(o, d, threads)
    n = len(o)
    out = {"primID": np.full(n, -1, np.int64), "tfar": np.full(n, np.inf, np.float32), "u": np.zeros(n, np.float32),
           "v": np.zeros(n, np.float32), "Ng": np.zeros((n, 3), np.float32)}  # fmt: skip

    def work(span):
        a, b = span
        r = es.run(o[a:b], d[a:b], output=1)
        out["primID"][a:b] = r["primID"]
        out["tfar"][a:b] = r["tfar"]
        out["u"][a:b] = r["u"]
        out["v"][a:b] = r["v"]
        out["Ng"][a:b] = r["Ng"]

    _run_batches(work, n, threads)
    return out


def embree_scene(scene, frame: int):
    """The Embree scene of a cluster ``Scene`` frame."""
    return cached(
        scene, ("embree", frame), lambda: build_embree(scene.frames[frame][scene.triangles])
    )


def occluded(scene, frame: int, origins, dirs, tfar, threads: int = 2) -> np.ndarray:
    return occluded_rays(embree_scene(scene, frame), origins, dirs, tfar, threads)


def first_hit(scene, frame: int, origins, dirs, threads: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """(triangle id or -1, distance) of the first hit along each ray."""
    r = intersect_rays(embree_scene(scene, frame), origins, dirs, threads)
    return r["primID"], np.where(r["primID"] >= 0, r["tfar"], np.inf)
