"""I-Render (thesis 5.3): the I-Buffer pyramid of reused (R), interpolated (I) and evaluated (E) samples.

Each pass is (2N-1) x (2M-1) from the previous N x M; pass k's sample (i, j) is the
final pixel (i, j) * 2^(P-1-k), so a sample evaluated at any pass is exactly the
reference pixel. A new sample is interpolated from its 2 or 4 previous neighbours
when their cluster ids and lit masks agree (5.3.1), else evaluated. Positions,
normals, UVs, AO and shadow ratios are interpolated, never colours: shading (and
the texture lookup) happens per final pixel.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from suture import _native
from suture.pipeline.render.scene import charts_of_nothing
from suture.pipeline.render.trace import Evaluator, Samples

MAX_PASSES = 5  # the thesis: more than 5 passes blur and swim
KEY_STRIDE = 65536
# Pass-control costs in ray-equivalents (a least-squares fit of render times of CesiumMan's three bench
# views and a small sphere, at 1 to 5 passes, when rays went through embreex at about 0.1 us each; the
# native Embree streams cast them 2.5x faster, so the costs of everything but rays are 2.5x as many
# ray-equivalents as fitted):
RAY_SPEEDUP = 2.5  # native Embree's rays per CPU-second over embreex's (render bench, same rays)
BOOKKEEPING = 0.4 * RAY_SPEEDUP  # classifying and averaging one pyramid sample (native upsample)
EVAL_OVERHEAD = (
    4.0 * RAY_SPEEDUP
)  # a pyramid's evaluated sample beyond its rays (smaller batches, packing)
REFERENCE_OVERHEAD = 0.7 * RAY_SPEEDUP  # a reference pixel beyond its rays (one batch)
PASS_COST = 20000.0 * RAY_SPEEDUP  # one pass's fixed overhead
# building the chart check, per texel of the textured looks (once): 0.012-0.015 us of CPU a texel (the
# native rasterizer) against about 0.045 us a reference ray-equivalent, measured on 256² to 2048² textures
CHART_TEXEL = 0.3
UV_TRIANGLE = 7.0  # a textured triangle's UV map for the geometry check (0.28 us, once)
# Each interpolated sample casts its own primary ray (see pyramid), FIRST_HIT ray-equivalents per pyramid
# sample (3 in 4 are new)
FIRST_HIT_CHECK = True
FIRST_HIT = 0.9
MARGIN = 0.8  # another pass count must predict at most this fraction of the best cost so far
# ... and its whole process (STARTUP plus the render) at most WHOLE_MARGIN of the reference's: a gain of a
# few percent of what the user waits for is not seen, and a pyramid's passes add synchronisation points
# that cost wall time on a loaded machine beyond their ray-equivalents (the pass-control sweep's far
# sphere at 513² with 64 + 64 samples: 3 passes predicted 1.07M against 1.38M for the reference, the
# same CPU seconds end to end and 0.80-0.88x the wall time)
WHOLE_MARGIN = 0.9
# Python's start-up with the render command's imports and a small asset's load, in ray-equivalents: 0.3
# to 0.4 s of CPU at about 0.05 us a ray-equivalent (bench: the 17x17 render's whole process)
STARTUP = 6.0e6
# No interpolation across geometric detail inside a cluster: hit neighbours whose shading normals differ
# by more than CREASE_DEGREES (a crease), or whose chord leaves either one's facet plane (the geometric
# normal's: a coarse mesh with smooth normals is flat along its facets) by more than SLOPE_DEGREES (a depth
# step: a crack's wall, a fold behind a silhouette), are evaluated between.
CREASE_DEGREES = 20.0
SLOPE_DEGREES = 10.0
UV_TEXELS = 0.5  # ... or whose UVs differ by more texels than either triangle's UV map predicts
# ... or whose lighting differs by more than LIGHTING_CONTRAST as the display shows it, (0.3 AO + 0.9 (1 -
# shadow))^(1/2.2) (lighting that changes faster than the grid: a groove's wall, a contact shadow, a
# penumbra; the same difference shows more in the dark). Evaluating only: classification has no AO, so
# pass control does not foresee these samples (10-20% more rays on the bench's close views).
LIGHTING_CONTRAST = 0.06
# Secondary terms at a coarser rate than the first hit: in the last LIGHTING_PASSES passes, a sample
# evaluated for its first hit (a chart or cluster boundary, a kink of the UV map, its own primary ray
# leaving its neighbours' cluster) casts its primary and light-centre rays, and takes its AO and shadow
# ratios, which the thesis interpolates like positions and UVs (5.3), from its previous-pass neighbours
# instead of their rays where the lighting's criteria hold there: at least MIN_NEIGHBOURS distinct
# neighbours hit, lit as the sample is (5.3.1), in its asset cluster (the visibility, orientation and
# material channels; the render clusters' chart splits concern the texture only), with no crease or depth
# step between them and the sample's exact first hit, and lighting within LIGHTING_CONTRAST of each other.
# Their mean is the sample's; anything else is evaluated in full. On the bench's close views at 1025²
# with 64 + 64 samples, the last two passes: CesiumMan 6.66M -> 4.90M rays (worst tile 0.083 -> 0.086),
# the torus 7.88M -> 6.18M (0.070), the relief 3.61M -> 2.98M (0.093 -> 0.096), hair 18.3M -> 15.2M
# (0.046 -> 0.052); one qualifying neighbour (a copy from a pixel away) gave worst tiles of 0.12 on the
# relief and the hair. The last three passes (with four passes: all but the first, whose samples are 8
# pixels apart at 1025²), measured again on 2026-12-24: CesiumMan 4.90M -> 4.63M rays (worst tile 0.086
# -> 0.082), the torus 6.18M -> 5.89M (0.070 -> 0.072), the relief 2.98M -> 2.91M (0.096 -> 0.096), the
# hair unchanged (3 passes), the torus' medium view 3.29M -> 3.02M (0.060); mean FLIPs unchanged to 1e-4.
LIGHTING_PASSES = 3
MIN_NEIGHBOURS = 2
# ... and where both terms cannot come from the neighbours, one may: AO and shadows are separate signals (a
# shadow boundary or a penumbra leaves AO smooth, a contact crease in full light leaves the shadow ratio at
# 0), so a sample whose neighbours agree in one term casts only the other's rays. A term qualifies on the
# same neighbours (the shadow ratio's lit as the sample, the AO's lit or not) when the lighting that term
# alone gives, beside the darkest value of the other among them (full shadow for an unlit sample), varies
# by at most LIGHTING_CONTRAST.
PER_TERM = True
# In the last pass the previous level's neighbours are the adjacent pixels, and there the shadow ratio alone
# may come from one lit-alike neighbour smooth with the sample's first hit (two elsewhere; the sample then casts
# its AO rays only), when that ratio is 0 or 1 (full light or an umbra) and no hit neighbour is lit otherwise
# (no shadow boundary at hand): on the bench's close views at 1025² CesiumMan's shadow rays 1.62M -> 1.28M
# (worst tile 0.0823, mean FLIP 0.0036, both unchanged); the tests' relief at 513² with 16 + 16 samples
# 86K -> 60K (worst tile 0.0985 unchanged). Without those two conditions the relief's worst tile rose to
# 0.101 there; one neighbour for AO as well put it at 0.107 at 1025², one for both terms in every pass
# CesiumMan's at 0.18.
LAST_PASS_SHADOW_NEIGHBOURS = 1
AO = 11  # the packed AO column, the shadow ratio's next to it
GEOMETRY = (
    11  # the packed columns the check reads: position, normal, offset (the facet's normal), UV
)


def start_size(n: int, passes: int) -> int:
    return math.ceil((n - 1) / 2 ** (passes - 1)) + 1


class SampleStore:
    """Probed and evaluated samples of the padded final grid, packed (see ``Samples.pack``) and shared by
    every candidate pass count, so no sample is traced twice. Only traced samples take memory: a
    sample's packed record lives in a slot, allocated in the order samples are first probed."""

    def __init__(self, ev: Evaluator, width: int, height: int, pad: int) -> None:
        self.ev = ev
        self.w, self.h = width + pad, height + pad
        self.slot = np.full(self.w * self.h, -1, np.int32)  # int32: half the pages to touch
        self.used = 0
        self._f = np.zeros((0, 16), np.float32)
        self._i = np.zeros((0, 4), np.int32)
        self._done = np.zeros(0, bool)
        self._pix = np.zeros(0, np.int64)
        self._first: np.ndarray | None = None  # see first_clusters; -2 not known yet

    def index(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return y.astype(np.int64) * self.w + x

    def _grow(self, extra: int) -> None:
        need = self.used + extra
        if need <= len(self._pix):
            return
        cap = max(need, 2 * len(self._pix), 4096)
        for name, width, dtype in (("_f", 16, np.float32), ("_i", 4, np.int32)):
            old = getattr(self, name)
            new = np.zeros((cap, width), dtype)
            new[: len(old)] = old
            setattr(self, name, new)
        for name, dtype in (("_done", bool), ("_pix", np.int64)):
            old = getattr(self, name)
            new = np.zeros(cap, dtype)
            new[: len(old)] = old
            setattr(self, name, new)

    def probe(self, idx: np.ndarray) -> None:
        need = idx[self.slot[idx] < 0]
        if len(need):
            u = _distinct(need, len(self.slot))
            self._grow(len(u))
            s = np.arange(self.used, self.used + len(u))
            self.used += len(u)
            self.slot[u] = s
            self._pix[s] = u
            self._f[s], self._i[s] = self.ev.probe_packed(u % self.w, u // self.w)

    def evaluate(self, idx: np.ndarray) -> None:
        self._cast(idx, ao=True, shadow=True)

    def evaluate_term(self, idx: np.ndarray, ao: bool) -> None:
        """The AO (``ao``) or the shadow term alone of samples not evaluated yet, cast into their records,
        which stay not done (the caller gives them the other term)."""
        self._cast(idx, ao=ao, shadow=not ao)

    def _cast(self, idx: np.ndarray, ao: bool, shadow: bool) -> None:
        """The asked terms of samples not evaluated yet, into their records; done once both are cast."""
        self.probe(idx)
        sl = self.slot[idx]
        need = sl[~self._done[sl]]
        if len(need):
            u = _distinct(need, self.used)
            pix = self._pix[u]
            f = self._f[u]
            rec = Samples.unpack(
                f, self._i[u]
            )  # views of f: complete writes its AO and shadow columns
            self.ev.complete(pix % self.w, pix // self.w, rec, ao=ao, shadow=shadow)
            self._f[u, AO : AO + 2] = f[:, AO : AO + 2]  # the rest of the record is unchanged
            if ao and shadow:
                self._done[u] = True

    def f(self, idx: np.ndarray) -> np.ndarray:
        """Packed float fields of (probed) samples."""
        return self._f[self.slot[idx]]

    def i(self, idx: np.ndarray) -> np.ndarray:
        """Packed integer fields of (probed) samples."""
        return self._i[self.slot[idx]]

    def first_clusters(self, idx: np.ndarray) -> np.ndarray:
        """The cluster each sample's own primary ray hits (-1 none), as ``Evaluator.first_clusters``: a
        probed sample's key answers, and a ray is cast once per sample whichever pass counts ask (pass
        control classifies the levels the render then interpolates again)."""
        if self._first is None:
            self._first = np.full(len(self.slot), -2, np.int32)
        out = self._first[idx]
        need = np.flatnonzero(out == -2)
        if len(need):
            asked = idx[need]
            sl = self.slot[asked]
            probed = sl >= 0
            out[need[probed]] = self._i[sl[probed], 1]
            cast = np.flatnonzero(~probed)
            if len(cast):
                y, x = np.divmod(asked[cast], self.w)
                out[need[cast]] = self.ev.first_clusters(x, y)
            self._first[asked] = out[need]
        return out

    def covered(self, step: int, n: int, m: int) -> np.ndarray:
        """Flat (m * n) bool over the pass grid whose sample (i, j) is pixel (i * step, j * step): the
        view's ``Evaluator.coverage`` there, True beyond the image (the padding has no mask)."""
        cover = self.ev.coverage()[::step, ::step][:m, :n]
        out = np.ones((m, n), bool)
        out[: cover.shape[0], : cover.shape[1]] = cover
        return out.ravel()

    def hit(self, idx: np.ndarray) -> np.ndarray:
        return self._i[self.slot[idx], 0].astype(bool)


def _distinct(idx: np.ndarray, size: int) -> np.ndarray:
    """The distinct values of ``idx`` (all in [0, size)), ascending; as np.unique, without its sort or hash."""
    mark = np.zeros(size, bool)
    mark[idx] = True
    return np.flatnonzero(mark)


NORMAL = slice(3, 6)
OFFSET = slice(6, 9)  # the geometric normal, facing the eye, times the ray offset
UV = slice(9, 11)


def pyramid(
    store: SampleStore,
    width: int,
    height: int,
    passes: int,
    evaluate: bool,
    force: bool = False,
    upto: int | None = None,
    progress=None,
):
    """Runs the passes; returns (final records cropped to the image, per-pass counts, last-pass kinds).
    ``progress(i, n, label)`` is called before each pass.

    With ``evaluate`` False only probes are cast (classification for pass control), no records are made
    and the kinds are those of the whole last pass, uncropped; ``upto`` stops after that many passes.
    Interpolation needs the thesis' criteria (same cluster and lit mask) and no crease, depth step or
    kink of the UV map between the neighbours (``CREASE_DEGREES``, ``SLOPE_DEGREES``, ``UV_TEXELS``);
    classifying reads the positions, normals, facet normals and UVs for that, so its counts are the
    render's but for the lighting contrast (``LIGHTING_CONTRAST``), which needs the AO and shadows only
    evaluating has. An interpolated sample's own primary ray must also hit its neighbours' cluster (detail
    thinner than the grid), in both modes.
    """
    n0, m0 = start_size(width, passes), start_size(height, passes)
    get = store.evaluate if evaluate else store.probe
    cols = Samples.SHADED if store.ev.scene.colors is not None else Samples.UNCOLORED
    step = 2 ** (passes - 1)
    j, i = np.mgrid[0:m0, 0:n0]
    src = store.index((i * step).ravel(), (j * step).ravel())
    if progress:
        progress(0, passes, "pass 1")
    get(src)
    if not evaluate:
        cols = GEOMETRY  # classification needs the keys and what the geometry check reads
    f = np.ascontiguousarray(store.f(src)[:, :cols])
    key = store.i(src)
    counts = [{"pass": 1, "size": [n0, m0], "evaluated": n0 * m0, "interpolated": 0, "reused": 0}]
    kinds = np.full(n0 * m0, 2, np.int8)  # 0 reused, 1 interpolated, 2 evaluated
    n, m = n0, m0
    normal = NORMAL.start
    geometry = dict(
        min_cos=math.cos(math.radians(CREASE_DEGREES)),
        max_slope=math.sin(math.radians(SLOPE_DEGREES)),
        pos=0,
        facet=OFFSET.start,
        uv_jacobian=store.ev.scene.uv_jacobian,
        max_texels=UV_TEXELS,
    )
    if evaluate:  # classification has no AO or shadows to compare
        geometry.update(ao=AO, max_contrast=LIGHTING_CONTRAST)
    # evaluating, interpolated UVs must stay on their chart; classifying has no UVs to check
    check = store.ev.scene.chart_check if evaluate else charts_of_nothing()
    for k in range(1, passes if upto is None else upto):
        if progress:
            progress(k, passes, f"pass {k + 1}")
        step //= 2
        n2, m2 = 2 * n - 1, 2 * m - 1
        f_prev, key_prev = f, key
        f, key, kinds = _native.upsample(
            f, np.ascontiguousarray(key), n, m, normal, force, *check, uv=UV.start, **geometry
        )
        # Detail thinner than the grid (a strand, a thin crack, a small part in front) lies between
        # samples that agree: each interpolated sample's own primary ray must hit its neighbours'
        # cluster (the background's -1 for a miss), or it is evaluated.
        it = np.nonzero(kinds == 1)[0] if FIRST_HIT_CHECK else []
        if len(
            it
        ):  # one interpolated from misses whose pixel no triangle nears sees the background too
            it = it[(key[it, 1] != -1) | store.covered(step, n2, m2)[it]]
        if len(it):
            hit_cluster = store.first_clusters(store.index((it % n2) * step, (it // n2) * step))
            kinds[it[hit_cluster != key[it, 1]]] = 2
        e = np.nonzero(kinds == 2)[0]
        e_src = store.index((e % n2) * step, (e // n2) * step)
        terms = None
        if evaluate and not force and k >= passes - LIGHTING_PASSES and len(e):
            store.probe(e_src)  # the first hits: exact in every case
            terms, ratios = _native.lighting_between(
                f_prev, key_prev, n, m, e, store.f(e_src), store.i(e_src), store.ev.scene.lighting_region,
                MIN_NEIGHBOURS, geometry["min_cos"], geometry["max_slope"], 0, normal, OFFSET.start, AO,
                LIGHTING_CONTRAST, LAST_PASS_SHADOW_NEIGHBOURS if k == passes - 1 else 0,
            )  # fmt: skip
            if not PER_TERM:
                terms[terms != 3] = 0
            store.evaluate(e_src[terms == 0])
            store.evaluate_term(e_src[terms == 2], ao=True)  # the shadow ratio from the neighbours
            store.evaluate_term(e_src[terms == 1], ao=False)  # the AO ratio from the neighbours
        else:
            get(e_src)
        key[e] = store.i(e_src)
        f[e] = store.f(e_src)[:, :cols]  # evaluated samples keep their exact bits
        if terms is not None:
            for code, columns in (
                (3, slice(AO, AO + 2)),
                (1, slice(AO, AO + 1)),
                (2, slice(AO + 1, AO + 2)),
            ):
                sel = np.flatnonzero(terms == code)
                if len(sel):
                    f[e[sel], columns] = ratios[sel, columns.start - AO : columns.stop - AO]
            kinds[e[terms != 0]] = 3  # first hits exact, one or both ratios from the neighbours
        one_term = 0 if terms is None else int(np.count_nonzero((terms == 1) | (terms == 2)))
        counts.append({"pass": len(counts) + 1, "size": [n2, m2], "evaluated": int(len(e)),
                       "interpolated": int((kinds == 1).sum()), "reused": int((kinds == 0).sum()),
                       "lighting_interpolated": int((kinds == 3).sum()), "one_term_interpolated": one_term})  # fmt: skip
        n, m = n2, m2
    if not evaluate:  # classification for pass control needs the counts only
        return None, counts, kinds
    if (n, m) == (width, height):  # 2^k + 1 sizes fill the last pass exactly: nothing to crop
        return Samples.unpack(f, key), counts, kinds
    crop = (np.arange(height)[:, None] * n + np.arange(width)[None, :]).ravel()
    return Samples.unpack(f[crop], key[crop]), counts, kinds[crop]


def calibration_grid(
    width: int, height: int, max_passes: int = MAX_PASSES
) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of the coarsest pass: an unbiased subsample that every pass count evaluates."""
    step = 2 ** (max_passes - 1)
    jj, ii = np.mgrid[0:height:step, 0:width:step]
    return ii.ravel(), jj.ravel()


def fixed_cost(scene) -> float:
    """Ray-equivalents any pyramid pays before its first sample: the chart check's maps and the
    textured triangles' UV maps, when the scene has not built them yet."""
    return CHART_TEXEL * scene.chart_texels() + UV_TRIANGLE * scene.uv_triangles()


def pyramid_floor(width: int, height: int, fixed: float = 0.0) -> float:
    """The least exploring pass counts can pay back, in ray-equivalents: a pyramid's every final pixel
    and coarser levels (a third more) are samples, with at least two passes, plus its ``fixed`` cost;
    and exploring itself, lost when it ends with the reference, classifies levels up to half the
    resolution (two passes more)."""
    pixels = width * height
    return (BOOKKEEPING + first_hit()) * pixels * (4 / 3 + 1 / 4) + 4 * PASS_COST + fixed


def first_hit() -> float:
    return FIRST_HIT if FIRST_HIT_CHECK else 0.0


def pays(cost: float, reference: float) -> bool:
    """Whether a pyramid predicted to cost ``cost`` ray-equivalents (fixed costs included) is a gain a
    user sees over the reference's ``reference``: less than ``MARGIN`` times its render, and its whole
    process (``STARTUP`` beside the render) less than ``WHOLE_MARGIN`` times the reference's."""
    return cost < MARGIN * reference and STARTUP + cost < WHOLE_MARGIN * (STARTUP + reference)


def decide(predicted: dict[int, float]) -> int:
    """The pass count to run from predicted costs ({passes: ray-equivalents}, 1 the reference, fixed
    costs included): the reference unless a pass count ``pays`` against it, and more passes (blurrier)
    only when they predict less than ``MARGIN`` times fewer passes'."""
    best = 1
    for p in sorted(k for k in predicted if k > 1):
        if (
            pays(predicted[p], predicted[1])
            if best == 1
            else predicted[p] < MARGIN * predicted[best]
        ):
            best = p
    return best


def reference_is_cheap(
    ev: Evaluator, store: Callable[[], SampleStore] | None = None
) -> tuple[bool, dict]:
    """Whether the reference costs so little that no pass count can pay for itself (``pyramid_floor``).

    The scene's projected bounding box bounds the hit fraction without a ray, so a far, small object
    in a small image is decided for free; otherwise the coarsest pass is probed, into the sample store
    ``store()`` gives when given (pass control probes the same grid first). Exploring further wastes no
    rays: when it ends with the reference, the reference reuses every probed sample."""
    s = ev.s
    per_hit = 1 + s.ao_samples + s.shadow_samples
    pixels = s.width * s.height
    floor = pyramid_floor(s.width, s.height, fixed_cost(ev.scene))
    bound = s.camera.screen_fraction(*ev.scene.bounds, s.width, s.height)
    per_pixel = 1 + REFERENCE_OVERHEAD + bound * per_hit
    why = f"at most {per_pixel:.2f} ray-equivalents per pixel: the scene covers at most {bound:.1%} of the image"
    if pays(floor, per_pixel * pixels):
        x, y = calibration_grid(s.width, s.height)
        if store is None:
            hit_fraction = float(ev.probe(x, y).hit.mean())
        else:
            samples = store()
            grid = samples.index(x, y)
            samples.probe(grid)
            hit_fraction = float(samples.hit(grid).mean())
        per_pixel = 1 + REFERENCE_OVERHEAD + hit_fraction * per_hit
        why = f"{per_pixel:.2f} ray-equivalents per pixel; hit fraction {hit_fraction:.2f}"
    info = {
        "predicted_rays": {"1": round(per_pixel * pixels, 1)},
        "candidates": {},
        "reason": f"the reference is cheap ({why}; any pyramid costs at least {floor:.0f}, beside a start-up of {STARTUP:.0f}): "
        "interpolation cannot pay for itself",
    }
    return not pays(floor, per_pixel * pixels), info


def choose_passes(
    store: SampleStore, width: int, height: int, max_passes: int = MAX_PASSES
) -> tuple[int, dict]:
    """Pass control (5.3.2): the pass count with the least predicted cost; 1 (the reference) unless another
    is clearly cheaper.

    The cost is counted in ray-equivalents, so the choice (and the image) is the same on every run:
    evaluated samples cost their primary and light rays plus, for hits, AO and shadow rays; every pyramid
    sample costs ``BOOKKEEPING``, every evaluated one ``EVAL_OVERHEAD`` more, every pass ``PASS_COST``
    and the pyramid its ``fixed_cost`` (fitted to timed renders on this machine, see the constants);
    ``decide`` picks from the predictions, so passes run only when they predict a gain.
    Candidates are classified by probing only (rays the render reuses), all passes but the last, whose
    evaluated samples are predicted from the pass before (edges: twice as many samples per doubling);
    three passes are predicted from four passes' levels, which they share.
    ``render_irender`` skips this when ``reference_is_cheap``, so pass control never costs more than it
    could save.
    """
    per_hit = 1 + store.ev.s.ao_samples + store.ev.s.shadow_samples
    grid = store.index(*calibration_grid(width, height, max_passes))
    store.probe(grid)  # the hit fraction; every candidate evaluates these samples
    hit_fraction = float(store.hit(grid).mean())
    reference = width * height * (1 + REFERENCE_OVERHEAD + hit_fraction * per_hit)
    fixed = fixed_cost(store.ev.scene)
    predicted = {1: reference}
    detail = {}
    best = 1

    def record(p: int, evaluated: float, samples: float, last: float) -> float:
        detail[p] = {"evaluated": evaluated, "samples": samples, "predicted_last_pass": last,
                     "fixed": round(fixed, 1)}  # fmt: skip
        e_cost = evaluated * (1 + EVAL_OVERHEAD + hit_fraction * per_hit)
        return e_cost + (BOOKKEEPING + first_hit()) * samples + PASS_COST * p + fixed

    def classify(p: int) -> list[dict]:
        if p == 2:  # one pass classified is its first, evaluated in full: its counts need no ray
            n0, m0 = start_size(width, 2), start_size(height, 2)
            return [
                {"pass": 1, "size": [n0, m0], "evaluated": n0 * m0, "interpolated": 0, "reused": 0}
            ]
        return pyramid(store, width, height, p, evaluate=False, upto=p - 1)[1]

    def cost(p: int, counts: list[dict] | None = None) -> float:
        # The first p - 1 passes are classified; the last, which holds most samples, is predicted:
        # evaluated samples follow cluster and shadow edges, curves whose sample count doubles when
        # the grid's resolution does, while the pass's samples are the final grid's.
        counts = classify(p) if counts is None else counts
        n, m = counts[-1]["size"]
        last = 2 * counts[-1]["evaluated"] if p > 2 else counts[-1]["evaluated"]
        evaluated = sum(c["evaluated"] for c in counts) + last
        samples = sum(c["evaluated"] + c["interpolated"] + c["reused"] for c in counts) + (
            2 * n - 1
        ) * (2 * m - 1)
        return record(p, evaluated, samples, last)

    def three_from_four(counts: list[dict]) -> float:
        # Three passes share four passes' last two levels: their first pass (all of the second level)
        # is evaluated, and the edges of the third level are the ones four passes found, so three
        # passes are predicted without probing their whole first grid.
        first = counts[1]["size"][0] * counts[1]["size"][1]
        edges = counts[2]["evaluated"]
        n, m = counts[2]["size"]
        samples = first + counts[2]["evaluated"] + counts[2]["interpolated"] + counts[2]["reused"]
        return record(3, first + 3 * edges, samples + (2 * n - 1) * (2 * m - 1), 2 * edges)

    # Four passes are classified first (their levels predict three passes too); three win unless four
    # are clearly cheaper, then more while they pay, or two when three did not.
    if max_passes >= 4:
        counts4 = classify(4)
        four = cost(4, counts4)
        predicted[3] = three_from_four(counts4)
    elif max_passes == 3:
        predicted[3] = cost(3)
    if max_passes >= 3 and pays(predicted[3], reference):
        best = 3
        if max_passes >= 4:
            predicted[4] = four
            if four < MARGIN * predicted[3]:
                best = 4
                for p in range(5, max_passes + 1):
                    predicted[p] = cost(p)
                    if predicted[p] < MARGIN * predicted[best]:
                        best = p
                    else:
                        break
    if best == 1 and max_passes >= 2:
        predicted[2] = cost(2)
    best = decide(predicted)
    reason = (
        f"{best} passes predict {predicted[best]:.0f} ray-equivalents vs {reference:.0f} for the reference (hit fraction {hit_fraction:.2f})"
        if best > 1
        else f"no pass count predicts clearly fewer ray-equivalents than the reference ({reference:.0f})"
    )
    return best, {
        "predicted_rays": {str(k): round(v, 1) for k, v in sorted(predicted.items())},
        "candidates": {str(k): v for k, v in detail.items()},
        "reason": reason,
    }


def render_irender(
    ev: Evaluator, passes: int | str = "auto", force_evaluate: bool = False, progress=None
):
    """(final records, kinds of the last pass, stats); ``passes``: 1..MAX_PASSES or "auto";
    ``progress(i, n, label)`` hears of pass control and each pass."""
    s = ev.s
    t0 = time.perf_counter()
    control = None
    store = None

    def new_store() -> SampleStore:
        nonlocal store
        if store is None:
            store = SampleStore(ev, s.width, s.height, pad=2 ** (MAX_PASSES - 1) + 1)
        return store

    if passes == "auto":
        if progress:
            progress(0, 1, "pass control")
        cheap, control = reference_is_cheap(ev, new_store)
        if cheap:
            passes = 1
    if passes != 1:
        new_store()
        if passes == "auto":
            passes, control = choose_passes(store, s.width, s.height)
    t1 = time.perf_counter()
    if passes == 1:  # one pass is the reference: every pixel evaluated, in one batch
        if progress:
            progress(0, 1, "pass 1 (every pixel)")
        jj, ii = np.mgrid[0 : s.height, 0 : s.width]
        if store is None:
            rec = ev.evaluate(ii.ravel(), jj.ravel())
        else:  # pass control probed some pixels: their rays are not cast again
            x, y = ii.ravel(), jj.ravel()
            idx = store.index(x, y)
            probed = store.slot[idx] >= 0
            rec = Samples.empty(len(idx))
            fresh = np.flatnonzero(~probed)  # most pixels: the reference's own batch, no packing
            if len(fresh):
                rec.put(fresh, ev.evaluate(x[fresh], y[fresh]))
            old = np.flatnonzero(probed)
            if len(old):
                store.evaluate(idx[old])
                rec.put(old, Samples.unpack(store.f(idx[old]), store.i(idx[old])))
        kinds = np.full(s.width * s.height, 2, np.int8)
        counts = [
            {
                "pass": 1,
                "size": [s.width, s.height],
                "evaluated": s.width * s.height,
                "interpolated": 0,
                "reused": 0,
            }
        ]
    else:
        rec, counts, kinds = pyramid(
            store, s.width, s.height, passes, evaluate=True, force=force_evaluate, progress=progress
        )
    t2 = time.perf_counter()
    stats = {
        "passes": passes,
        "per_pass": counts,
        "seconds": {"pass_control": round(t1 - t0, 4), "passes": round(t2 - t1, 4)},
    }
    if control:
        stats["pass_control"] = control
    return rec, kinds, stats


def render_reference(ev: Evaluator):
    """Every pixel evaluated."""
    s = ev.s
    t0 = time.perf_counter()
    jj, ii = np.mgrid[0 : s.height, 0 : s.width]
    rec = ev.evaluate(ii.ravel(), jj.ravel())
    stats = {"passes": 1, "per_pass": [{"pass": 1, "size": [s.width, s.height], "evaluated": s.width * s.height, "interpolated": 0, "reused": 0}],
             "seconds": {"trace": round(time.perf_counter() - t0, 4)}}  # fmt: skip
    return rec, np.full(s.width * s.height, 2, np.int8), stats
