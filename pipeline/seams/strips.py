"""The shared triangulations of all seam pairs at once (thesis 3.4.1): every pair's strip between its
own and its twin texel chains, closed at both ends, in one ``triangle`` call.

Each pair's PSLG is its two chains (segments joining 4-adjacent texels) closed at each end of the seam
edge by the first own-to-twin segment, from the extremes inwards, that crosses the seam edge and no
chain segment; texels beyond a closing segment are left out. A strip is kept when the call
triangulates it on its own (no point added, none shared with another strip, no triangle reaching
another strip), uses all its points and covers none of the texels it leaves out; the caller
triangulates the others one by one, trying more closings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from suture import _native
from suture.pipeline.seams.nonshared import _cdt


@dataclass
class Strips:
    """The PSLGs of K seam pairs, concatenated: pair i's points are ``pts[base[i] : base[i] + n[i]]``,
    its own texel centres first (``n_own[i]``), then the twin's carried across; ``segs`` (m, 2) index
    ``pts``; ``dup`` names, per point, the own point (index within its pair) a carried one landed on, -1
    none; ``axis`` (K, 2, 2) each seam edge's ends; ``left_pid``, ``left_pts``: the texels each pair must
    leave uncovered."""

    pts: np.ndarray
    n: np.ndarray
    n_own: np.ndarray
    segs: np.ndarray
    dup: np.ndarray
    axis: np.ndarray
    left_pid: np.ndarray
    left_pts: np.ndarray

    @property
    def base(self) -> np.ndarray:
        return np.cumsum(self.n) - self.n

    @classmethod
    def of(cls, pairs: list[tuple]) -> Strips:
        """From per-pair tuples (points (n, 2), segments (m, 2) into points, own count, dup (the twins'
        merge targets, -1 none), axis (2, 2), left (l, 2))."""
        n = np.array([len(p[0]) for p in pairs], np.int64)
        base = np.cumsum(n) - n
        n_own = np.array([p[2] for p in pairs], np.int64)
        dup = np.concatenate(
            [
                np.r_[np.full(o, -1), np.asarray(p[3], np.int64)]
                for p, o in zip(pairs, n_own, strict=True)
            ]
        )
        segs = np.concatenate(
            [
                np.asarray(p[1], np.int64).reshape(-1, 2) + b
                for p, b in zip(pairs, base, strict=True)
            ]
        )
        left = [np.asarray(p[5], float).reshape(-1, 2) for p in pairs]
        return cls(
            pts=np.concatenate([p[0] for p in pairs]).reshape(-1, 2), n=n, n_own=n_own, segs=segs,
            dup=dup, axis=np.array([p[4] for p in pairs], float).reshape(-1, 2, 2),
            left_pid=np.repeat(np.arange(len(pairs)), [len(x) for x in left]).astype(np.int64),
            left_pts=np.concatenate(left) if left else np.zeros((0, 2)),
        )  # fmt: skip

    def pair(self, i: int) -> tuple:
        """Pair i's PSLG as the tuple ``of`` takes."""
        b, n, o = int(self.base[i]), int(self.n[i]), int(self.n_own[i])
        seg = self.segs[(self.segs[:, 0] >= b) & (self.segs[:, 0] < b + n)] - b
        left = self.left_pts[self.left_pid == i]
        return self.pts[b : b + n], seg, o, self.dup[b + o : b + n], self.axis[i], left


def batch_strips(strips: Strips) -> list[np.ndarray | None]:
    """Each pair's triangles as indices into its points, or None where it must go alone."""

    K = len(strips.n)
    out: list[np.ndarray | None] = [None] * K
    if not K:
        return out
    n, n_own, pts = strips.n, strips.n_own, strips.pts
    base = np.cumsum(n) - n
    pid = np.repeat(np.arange(K), n)
    local = np.arange(n.sum()) - base[pid]
    own = local < n_own[pid]
    # twins that landed on an own centre are merged into it
    target = np.arange(len(pts))
    hit = strips.dup >= 0
    target[hit] = base[pid[hit]] + strips.dup[hit]
    keep = target == np.arange(len(pts))
    segs = target[strips.segs]
    segs = segs[segs[:, 0] != segs[:, 1]]
    seg_pid = pid[segs[:, 0]]
    a, b = strips.axis[:, 0], strips.axis[:, 1]
    along = ((pts - a[pid]) * (b - a)[pid]).sum(axis=1)
    # ranks of the kept own / twin points of each pair along the seam edge, from either end
    rank = {}
    for end, sign in ((0, 1.0), (1, -1.0)):
        for kind, mask in (("own", own & keep), ("twin", ~own & keep)):
            idx = np.flatnonzero(mask)
            order = idx[np.lexsort((sign * along[idx], pid[idx]))]
            first = np.searchsorted(pid[order], np.arange(K))
            r = np.arange(len(order)) - first[pid[order]]
            table = np.full((K, 8), -1, np.int64)
            sel = r < 8
            table[pid[order[sel]], r[sel]] = order[sel]
            rank[end, kind] = table
    # the first closing per pair end that crosses the seam edge and no chain segment
    seg_at = np.searchsorted(seg_pid[np.argsort(seg_pid, kind="stable")], np.arange(K + 1))
    segs = segs[np.argsort(seg_pid, kind="stable")]
    # up to three closings per pair end, nearest the end first (own rank, twin rank with rank sums 0,
    # 1, ... 7), natively: [pair, end, option] = (own point, twin point), the same as their ranks
    options, ranks, found = _native.strip_closings(
        np.ascontiguousarray(pts, np.float64), np.ascontiguousarray(strips.axis, np.float64),
        np.ascontiguousarray([[rank[end, "own"], rank[end, "twin"]] for end in (0, 1)], np.int64),
        np.ascontiguousarray(segs, np.int64), seg_at.astype(np.int64),
    )  # fmt: skip
    done = np.zeros(K, bool)
    left = (strips.left_pid, strips.left_pts)  # (pair, point) of the texels to leave uncovered
    for x, y in ((0, 0), (0, 1), (1, 0), (1, 1), (0, 2), (2, 0)):
        active = ~done & (found[:, 0] > x) & (found[:, 1] > y)
        if not active.any():
            continue
        closing = np.stack([options[:, 0, x], options[:, 1, y]], 1)
        drop_rank = np.stack([ranks[:, 0, x], ranks[:, 1, y]], 1)
        for k, tri in _attempt(pts, pid, local, keep, segs, rank, closing, drop_rank, active, left):
            out[k] = tri
            done[k] = True
    return out


def _attempt(pts, pid, local, keep, segs, rank, closing, drop_rank, active, left):
    """(pair, triangles) of the ``active`` pairs whose strips, closed by ``closing`` (K, 2, 2), one
    ``triangle`` call triangulates on their own, using all their points and covering none of the
    texels they leave out."""
    K = len(active)
    closed = active.copy()
    # points beyond a closing are left out; one end's closing must not be beyond the other's
    dropped = np.zeros(len(pts), bool)
    for end in (0, 1):
        for kind, col in (("own", 0), ("twin", 1)):
            tab = rank[end, kind]
            beyond = (
                (np.arange(8)[None] < drop_rank[:, end, col][:, None])
                & (tab >= 0)
                & closed[:, None]
            )
            dropped[tab[beyond]] = True
    closed &= ~dropped[closing.reshape(K, 4)].any(axis=1)
    use = keep & ~dropped & closed[pid]
    # a point two strips share sends both alone (triangle can crash on repeated points)
    at = np.flatnonzero(use)
    order = at[np.lexsort((pts[at, 1], pts[at, 0]))]
    same = (pts[order[1:]] == pts[order[:-1]]).all(axis=1)
    shared_pt = np.zeros(len(pts), bool)
    shared_pt[order[1:][same]] = shared_pt[order[:-1][same]] = True
    closed &= np.bincount(pid[shared_pt], minlength=K) == 0
    use = keep & ~dropped & closed[pid]
    compact = np.cumsum(use) - 1
    chain = segs[use[segs].all(axis=1)]
    ends = closing[closed].reshape(-1, 2)
    all_segs = compact[np.concatenate([chain, ends])]
    if use.sum() < 3:
        return []
    found = _cdt(pts[use], all_segs, distinct=True)  # the strips sharing a point are left out
    if found is None:
        return []
    tri, steiner = found
    back = np.flatnonzero(use)
    bad = np.zeros(K, bool)
    if len(steiner):  # the strips around an added point
        lo = np.full((K, 2), np.inf)
        hi = np.full((K, 2), -np.inf)
        np.minimum.at(lo, pid[use], pts[use])
        np.maximum.at(hi, pid[use], pts[use])
        for s in steiner:
            bad |= ((lo - 1e-6 <= s) & (s <= hi + 1e-6)).all(axis=1)
        tri = tri[(tri < use.sum()).all(axis=1)]
    g = back[tri]
    o = pid[g]
    mixed = (o[:, 0] != o[:, 1]) | (o[:, 1] != o[:, 2])
    bad[o[mixed].reshape(-1)] = True
    g, o = g[~mixed], o[~mixed, 0]
    # every kept point used, no left-out texel covered
    used = np.zeros(len(pts), bool)
    used[g.reshape(-1)] = True
    bad |= np.bincount(pid[use & ~used], minlength=K) > 0
    bad |= ~closed
    q_pid = np.concatenate([left[0], pid[keep & dropped]])
    q_pts = np.concatenate([left[1], pts[keep & dropped]])
    mine = active[q_pid]
    q_pid, q_pts = q_pid[mine], q_pts[mine]
    order = np.argsort(o, kind="stable")
    g, o = g[order], o[order]
    t_at = np.searchsorted(o, np.arange(K + 1))
    if len(q_pts):
        lo = t_at[q_pid]
        hi = np.where(bad[q_pid], lo, t_at[q_pid + 1])
        covered = _native.points_covered(
            np.ascontiguousarray(q_pts, np.float64), np.ascontiguousarray(pts[g], np.float64),
            lo.astype(np.int64), hi.astype(np.int64), 1e-9,
        )  # fmt: skip
        bad[q_pid[covered.astype(bool)]] = True
    return [(k, local[g[t_at[k] : t_at[k + 1]]]) for k in np.flatnonzero(~bad)]
