"""Evaluating samples (the expensive part: primary, shadow and AO rays) and shading them.

A sample is a final-image pixel. ``probe`` casts its primary ray and the ray to the
light's center (cluster id and lit mask, what I-Render's decisions need); ``complete``
adds ambient occlusion and soft shadows; ``shade`` turns any sample record, evaluated
or interpolated, into linear RGB. Every step is elementwise per sample, so a pixel's
value does not depend on which other pixels are evaluated with it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from suture import _native
from suture.pipeline.core.raytrace import build_rays, cached, intersect_rays, occluded_rays
from suture.pipeline.render.camera import Camera
from suture.pipeline.render.scene import RenderScene

AMBIENT, KEY = 0.3, 0.9  # shading weights of the AO term and the key light


@dataclass
class Settings:
    width: int
    height: int
    camera: Camera
    light: np.ndarray  # center
    light_radius: float
    shadow_samples: int = 16
    ao_samples: int = 16
    ao_radius: float = 0.0  # 0: a quarter of the scene's radius
    background: tuple[float, float, float, float] = (0.05, 0.05, 0.06, 1.0)
    threads: int = 2


@dataclass
class Samples:
    """The I-Buffer record of n samples. A miss has no attributes: its float fields are ``empty``'s
    defaults where it was probed, zeros where I-Render's levels reused or interpolated it (nothing reads
    them: shading and the AOVs take hits' fields only)."""

    hit: np.ndarray
    cluster: np.ndarray
    look: np.ndarray
    pos: np.ndarray
    normal: np.ndarray
    uv: np.ndarray
    color: np.ndarray
    lit: np.ndarray
    ao: np.ndarray
    shadow: np.ndarray
    offset: np.ndarray = field(
        repr=False
    )  # origin offset for secondary rays (geometric normal, facing the eye)
    tri: np.ndarray = field(repr=False)  # the triangle hit, -1 none

    @classmethod
    def empty(cls, n: int) -> Samples:
        f4 = np.float32
        return cls(
            hit=np.zeros(n, bool), cluster=np.full(n, -1, np.int32), look=np.zeros(n, np.int32),
            pos=np.zeros((n, 3), f4), normal=np.zeros((n, 3), f4), uv=np.zeros((n, 2), f4),
            color=np.ones((n, 3), f4), lit=np.zeros(n, bool), ao=np.ones(n, f4),
            shadow=np.zeros(n, f4), offset=np.zeros((n, 3), f4), tri=np.full(n, -1, np.int32),
        )  # fmt: skip

    FLOATS = (
        ("pos", 3),
        ("normal", 3),
        ("offset", 3),
        ("uv", 2),
        ("ao", 1),
        ("shadow", 1),
        ("color", 3),
    )
    # the leading columns I-Render interpolates: shading's and the offset (the geometric normal, which its
    # geometry check reads)
    SHADED = 16
    UNCOLORED = 13  # the same without vertex colours (the colour columns are all ones)

    def pack(self) -> tuple[np.ndarray, np.ndarray]:
        """(n, 16) float32 of the interpolable attributes, (n, 4) int32 of the triangle hit plus one
        (0: no hit), cluster, look, lit (records hold float32 fields, so packing loses nothing)."""
        f = np.concatenate(
            [getattr(self, k).reshape(len(self.hit), -1) for k, _ in self.FLOATS], axis=1
        ).astype(np.float32, copy=False)
        tri = np.where(self.hit, self.tri + 1, 0)
        i = np.stack([tri, self.cluster, self.look, self.lit], axis=1).astype(np.int32)
        return f, i

    @classmethod
    def unpack(cls, f: np.ndarray, i: np.ndarray) -> Samples:
        """The inverse of ``pack``; fields missing from a narrower ``f`` (the pyramid interpolates the
        first ``SHADED`` or ``UNCOLORED`` columns only) are zeros, colours ones (read-only)."""
        out, col = {}, 0
        for k, w in cls.FLOATS:
            if col + w <= f.shape[1]:
                v = f[:, col : col + w]
            else:  # read-only constant views: a final pyramid level of a million rows needs no copies
                v = np.broadcast_to(np.float32(1.0 if k == "color" else 0.0), (len(f), w))
            col += w
            out[k] = v[:, 0] if w == 1 else v
        return cls(
            hit=i[:, 0] != 0,
            cluster=i[:, 1],
            look=i[:, 2],
            lit=i[:, 3].astype(bool),
            tri=i[:, 0] - 1,
            **out,
        )

    def take(self, idx: np.ndarray) -> Samples:
        return Samples(**{k: getattr(self, k)[idx] for k in self.__dataclass_fields__})

    def put(self, idx: np.ndarray, other: Samples) -> None:
        for k in self.__dataclass_fields__:
            getattr(self, k)[idx] = getattr(other, k)


CHUNK_RAYS = 1 << 19  # secondary rays per batch of hits (about 6 MB of origins and directions)


class Evaluator:
    """Casts rays for samples of one scene and one set of settings; counts them by kind."""

    def __init__(self, scene: RenderScene, settings: Settings) -> None:
        self.scene = scene
        self.s = settings
        self.es = cached(
            scene, "rays", lambda: build_rays(scene.tri)
        )  # native Embree, once per scene
        self.eps = 1e-4 * scene.radius
        self.ao_radius = settings.ao_radius or 0.25 * scene.radius
        self.rays = {"primary": 0, "light": 0, "shadow": 0, "ao": 0}
        self._buffers: dict[str, np.ndarray] | None = None  # secondary rays, see _ray_buffers
        self._coverage: np.ndarray | None = None  # see coverage

    def probe(self, x: np.ndarray, y: np.ndarray) -> Samples:
        """Primary hit attributes and the lit mask of pixels (x, y)."""
        if isinstance(self.es, _native.EmbreeRays):
            return Samples.unpack(*self.probe_packed(x, y))
        return self._probe(x, y)

    def probe_packed(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``probe``'s records packed (``Samples.pack``), made natively on the native Embree scene (the
        numpy arithmetic of ``_probe``, the same bits)."""
        if not isinstance(self.es, _native.EmbreeRays):
            return self._probe(x, y).pack()
        s, c = self.s, self.s.camera
        f, key, traced = _native.probe(
            self.es, c.eye, c.forward, c.right, c.up, float(np.tan(np.radians(c.fov) / 2)),
            s.width / s.height, s.width, s.height, np.ascontiguousarray(x, np.int64),
            np.ascontiguousarray(y, np.int64), *cached(self.scene, "probe", self._probe_arrays),
            self.eps, [float(v) for v in s.light], s.threads,
        )  # fmt: skip
        self.rays["primary"] += len(f)
        self.rays["light"] += traced
        return f, key

    def _probe_arrays(self) -> tuple:
        """The scene's arrays as the native probe takes them (made once per scene): corners and UVs in
        doubles (float32 UVs widen exactly, as the numpy probe's interpolation reads them), normals and
        colours in float32, cluster and look ids in int64."""
        sc = self.scene
        colors = None if sc.colors is None else np.ascontiguousarray(sc.colors, np.float32)
        return (np.ascontiguousarray(sc.tri, np.float64), np.ascontiguousarray(sc.normals, np.float32),
                np.ascontiguousarray(sc.uv, np.float64), colors, np.ascontiguousarray(sc.cluster, np.int64),
                np.ascontiguousarray(sc.look_of, np.int64))  # fmt: skip

    def _probe(self, x: np.ndarray, y: np.ndarray) -> Samples:
        """``probe`` in numpy, for a scene traced by embreex."""
        s = self.s
        o, d = s.camera.rays(x, y, s.width, s.height)
        r = intersect_rays(self.es, o, d, s.threads)
        self.rays["primary"] += len(o)
        out = Samples.empty(len(o))
        hit = r["primID"] >= 0
        t = r["primID"][hit]
        u, v = r["u"][hit], r["v"][hit]
        sc = self.scene

        def bary(a: np.ndarray) -> np.ndarray:
            # (1 - u - v) a0 + u a1 + v a2 of the hit triangles' corners in doubles, natively in numpy's
            # order; elementwise, so a sample's bits never depend on its batch
            return _native.hit_attributes(a, t, u, v, s.threads)

        out.hit = hit
        out.tri[hit] = t
        out.cluster[hit] = sc.cluster[t]
        out.look[hit] = sc.look_of[t]
        out.pos[hit] = bary(sc.tri)
        n = _unit(bary(sc.normals))
        g = _unit(r["Ng"][hit].astype(np.float64))
        dh = d[hit].astype(np.float64)
        g *= np.where(_dot(g, dh) > 0, -1.0, 1.0)[:, None]
        n = np.where((_dot(n, g) < 0)[:, None], -n, n)  # shading normal on the eye's side
        out.normal[hit] = n
        out.offset[hit] = g * self.eps
        out.uv[hit] = bary(sc.uv)
        if sc.colors is not None:
            out.color[hit] = bary(sc.colors)
        # Lit mask: the light's center is visible and in front of the surface.
        p = (out.pos[hit] + out.offset[hit]).astype(np.float64)  # the rounded fields, as _complete
        to_l = s.light[None, :] - p
        dist = np.sqrt(_dot(to_l, to_l))
        dl = to_l / dist[:, None]
        front = _dot(out.normal[hit].astype(np.float64), dl) > 0
        # a surface facing away from the light is unlit without a ray
        far = np.where(front, dist, -1.0)
        blocked = occluded_rays(self.es, p, dl, far, s.threads, negative_blocked=True)
        self.rays["light"] += int(np.count_nonzero(front))
        out.lit[hit] = front & ~blocked
        return out

    def first_clusters(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The render cluster the primary ray of each pixel (x, y) hits, -1 none: one ray a pixel, none
        for pixels no triangle's projection comes near (``coverage``: they see nothing)."""
        s = self.s
        # the pyramid's padding beyond the image has no mask: its rays are cast
        edge = (x >= s.width) | (y >= s.height)
        seen = self.coverage().ravel()[np.where(edge, 0, y * s.width + x)]
        sel = None  # every pixel
        if not seen.all():
            sel = np.flatnonzero(seen | edge)
            x, y = x[sel], y[sel]
        clusters = np.full(len(x), -1, np.int64)
        if len(x):
            c = s.camera
            if isinstance(self.es, _native.EmbreeRays):  # rays made and traced natively
                tan = float(np.tan(np.radians(c.fov) / 2))
                prim = self.es.first_prims(
                    c.eye, c.forward, c.right, c.up, tan, s.width / s.height, s.width, s.height,
                    np.ascontiguousarray(x, np.int64), np.ascontiguousarray(y, np.int64), s.threads,
                )  # fmt: skip
            else:
                o, d = c.rays(x, y, s.width, s.height)
                prim = intersect_rays(self.es, o, d, s.threads)["primID"]
            self.rays["primary"] += len(x)
            hit = prim >= 0
            clusters[hit] = self.scene.cluster[prim[hit]]
        if sel is None:
            return clusters
        out = np.full(len(seen), -1, np.int64)
        out[sel] = clusters
        return out

    def coverage(self) -> np.ndarray:
        """(height, width) bool: the pixels whose primary rays may hit the scene (within a pixel of a
        triangle's projected bounding rectangle; ``_native.screen_cover``), made once per view. A pixel
        outside sees the background without a ray."""
        if self._coverage is None:
            s, c = self.s, self.s.camera
            tan = float(np.tan(np.radians(c.fov) / 2))
            self._coverage = _native.screen_cover(
                np.ascontiguousarray(self.scene.tri, np.float64), c.eye, c.forward, c.right, c.up, tan,
                s.width / s.height, s.width, s.height,
            ).view(bool)  # fmt: skip
        return self._coverage

    def complete(
        self, x: np.ndarray, y: np.ndarray, rec: Samples, ao: bool = True, shadow: bool = True
    ) -> None:
        """Ambient occlusion and soft shadows (or the one of them asked for) for the hit samples of ``rec``
        (in place), in chunks of hits whose rays stay a few MB (the buffers are reused instead of faulting
        in fresh memory)."""
        hit = np.nonzero(rec.hit)[0]
        chunk = max(1, CHUNK_RAYS // max(1, self.s.ao_samples, self.s.shadow_samples))
        if isinstance(self.es, _native.EmbreeRays):  # no ray buffers: one call
            chunk = max(1, len(hit))
        for start in range(0, len(hit), chunk):
            self._complete(x, y, rec, hit[start : start + chunk], ao, shadow)

    def _complete(
        self, x: np.ndarray, y: np.ndarray, rec: Samples, hit: np.ndarray, ao: bool, shadow: bool
    ) -> None:
        s = self.s
        pixel = (y[hit].astype(np.int64) * 65536 + x[hit]).astype(
            np.uint32
        )  # the same key at every pass
        p = (rec.pos[hit] + rec.offset[hit]).astype(np.float64)
        normal = np.ascontiguousarray(rec.normal[hit])
        # native Embree: the rays are made inside the trace loops, never stored
        if isinstance(self.es, _native.EmbreeRays):
            if ao and s.ao_samples:
                k = s.ao_samples
                blocked = self.es.ao_blocked(p, normal, pixel, k, self.ao_radius, s.threads)
                self.rays["ao"] += len(hit) * k
                rec.ao[hit] = (k - blocked).astype(np.float32) / np.float32(k)
            if shadow and s.shadow_samples:
                k = s.shadow_samples
                blocked, traced = self.es.light_blocked(p, normal, pixel, k, [float(c) for c in s.light],
                                                        float(s.light_radius), s.threads)  # fmt: skip
                self.rays["shadow"] += traced
                rec.shadow[hit] = blocked.astype(np.float32) / np.float32(k)
            elif shadow:
                rec.shadow[hit] = np.where(rec.lit[hit], 0.0, 1.0).astype(np.float32)
            return
        buf = self._ray_buffers(len(hit) * max(s.ao_samples, s.shadow_samples))
        if ao and s.ao_samples:
            k = s.ao_samples
            n = len(hit) * k
            _native.ao_rays(p, normal, pixel, k, buf["o"], buf["d"], s.threads)
            o, d = buf["o"][:n], buf["d"][:n]
            blocked = occluded_rays(self.es, o, d, buf["ao_far"][:n], s.threads)
            self.rays["ao"] += len(o)
            rec.ao[hit] = (k - blocked.reshape(-1, k).sum(axis=1)).astype(np.float32) / np.float32(
                k
            )
        if not shadow:
            return
        if s.shadow_samples:
            k = s.shadow_samples
            n = len(hit) * k
            _native.light_rays(p, normal, pixel, k, [float(c) for c in s.light], float(s.light_radius),
                               buf["o"], buf["d"], buf["far"], buf["front"], s.threads)  # fmt: skip
            o, d, far, front = buf["o"][:n], buf["d"][:n], buf["far"][:n], buf["front"][:n]
            # light samples behind the surface (tfar -1) are shadowed without a ray
            blocked = occluded_rays(self.es, o, d, far, s.threads, negative_blocked=True)
            self.rays["shadow"] += int(np.count_nonzero(front))
            rec.shadow[hit] = ((blocked | (front == 0)).reshape(-1, k).sum(axis=1)).astype(
                np.float32
            ) / np.float32(k)
        else:
            rec.shadow[hit] = np.where(rec.lit[hit], 0.0, 1.0).astype(np.float32)

    def _ray_buffers(self, rays: int) -> dict[str, np.ndarray]:
        """Secondary-ray buffers of at least ``rays`` rows, kept for the next chunk."""
        buf = self._buffers
        if buf is None or len(buf["o"]) < rays:
            rows = max(rays, CHUNK_RAYS)
            buf = {"o": np.empty((rows, 3), np.float32), "d": np.empty((rows, 3), np.float32),
                   "far": np.empty(rows, np.float32), "front": np.empty(rows, np.uint8),
                   "ao_far": np.full(rows, self.ao_radius, np.float32)}  # fmt: skip
            self._buffers = buf
        return buf

    def evaluate(self, x: np.ndarray, y: np.ndarray) -> Samples:
        rec = self.probe(x, y)
        self.complete(x, y, rec)
        return rec


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _unit(a: np.ndarray) -> np.ndarray:
    return a / np.maximum(np.sqrt(_dot(a, a)), 1e-30)[:, None]


def shade(scene: RenderScene, settings: Settings, rec: Samples) -> np.ndarray:
    """(n, 4) linear RGBA of sample records: albedo (texture at the UV) x (ambient AO + key light x (1 - shadow))."""
    out = np.empty((len(rec.hit), 4), dtype=np.float32)
    hit = np.flatnonzero(rec.hit)
    if not len(hit):
        out[:] = np.asarray(settings.background, dtype=np.float32)
        return out
    if len(scene.looks) == 1:  # one material: every hit's (no look column to gather)
        lo = hi = 0
    else:
        look = rec.look[hit]
        lo, hi = int(look.min()), int(look.max())
    if lo == hi:  # one material: no per-look selection
        one = scene.looks[lo]
        if one.image is None:  # one colour: a row stride of 0, read in place
            albedo = np.broadcast_to(one.factor[:3].astype(np.float32), (len(hit), 3))
        else:
            albedo = np.ascontiguousarray(one.albedo(rec.uv[hit]), np.float32)
    else:
        albedo = np.empty((len(hit), 3), dtype=np.float32)
        for k in np.unique(look):
            sel = look == k
            albedo[sel] = scene.looks[int(k)].albedo(rec.uv[hit[sel]])
    # the record fields are read in place (I-Render's are strided views of its pyramid); the kernel writes
    # the background rows too, on its threads (their first touches of out's pages among them)
    _native.lambert(out, hit, albedo, rec.color, rec.pos, rec.normal, rec.ao, rec.shadow,
                    [float(c) for c in settings.light], AMBIENT, KEY, settings.threads,
                    [float(c) for c in np.asarray(settings.background, dtype=np.float32)])  # fmt: skip
    return out
