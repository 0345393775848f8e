"""Ray queries on Embree (embreex): batched, float32, threaded over ray batches."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

BATCH = 1 << 16


class SceneCache:
    """One Embree scene per (object, frame): a changed mesh needs a new scene (no refit)."""

    def __init__(self) -> None:
        self._scenes: dict[tuple[int, int], object] = {}

    def get(self, key: tuple[int, int], triangles_xyz: np.ndarray):
        if key not in self._scenes:
            from embreex import rtcore_scene as rtcs
            from embreex.mesh_construction import TriangleMesh

            s = rtcs.EmbreeScene()
            TriangleMesh(s, np.ascontiguousarray(triangles_xyz, dtype=np.float32))
            self._scenes[key] = s
        return self._scenes[key]


_cache = SceneCache()


def embree_scene(scene, frame: int):
    """The Embree scene of a cluster ``Scene`` frame."""
    return _cache.get((id(scene), frame), scene.frames[frame][scene.triangles])


def _run_batches(work, n: int, threads: int) -> None:
    """Calls ``work((start, stop))`` for every batch of rays, on ``threads`` threads (embreex drops the GIL)."""
    spans = [(i, min(n, i + BATCH)) for i in range(0, n, BATCH)]
    if threads > 1 and len(spans) > 1:
        with ThreadPoolExecutor(threads) as ex:
            list(ex.map(work, spans))
    else:
        for s in spans:
            work(s)


def occluded(
    scene, frame: int, origins: np.ndarray, dirs: np.ndarray, tfar: np.ndarray, threads: int = 2
) -> np.ndarray:
    """True where the segment origin + t * dir, 0 < t < tfar, hits a triangle."""
    es = embree_scene(scene, frame)
    o = np.ascontiguousarray(origins, dtype=np.float32)
    d = np.ascontiguousarray(dirs, dtype=np.float32)
    far = np.ascontiguousarray(np.maximum(tfar, 0), dtype=np.float32)
    out = np.zeros(len(o), dtype=bool)

    def work(span):
        a, b = span
        r = es.run(o[a:b], d[a:b], dists=far[a:b].copy(), query="OCCLUDED")
        out[a:b] = np.asarray(r) == 0  # embreex: 0 occluded, -1 free

    _run_batches(work, len(o), threads)
    return out


def first_hit(
    scene, frame: int, origins: np.ndarray, dirs: np.ndarray, threads: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """(triangle id or -1, distance) of the first hit along each ray."""
    es = embree_scene(scene, frame)
    o = np.ascontiguousarray(origins, dtype=np.float32)
    d = np.ascontiguousarray(dirs, dtype=np.float32)
    prim = np.full(len(o), -1, dtype=np.int64)
    dist = np.full(len(o), np.inf, dtype=np.float32)

    def work(span):
        a, b = span
        r = es.run(o[a:b], d[a:b], output=1)
        prim[a:b] = r["primID"]
        dist[a:b] = np.where(r["primID"] >= 0, r["tfar"], np.inf)

    _run_batches(work, len(o), threads)
    return prim, dist
