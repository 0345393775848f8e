"""The native ordinary padding (texels.dilate) against the NumPy reference it replaced, to the bit."""

import numpy as np
import pytest
from suture.pipeline.seams.texels import dilate


def _any_neighbour(mask: np.ndarray) -> np.ndarray:
    p = np.pad(mask, 1, mode="wrap")
    rows = p[:-2] | p[1:-1] | p[2:]
    return rows[:, :-2] | rows[:, 1:-1] | rows[:, 2:]


def reference(texture: np.ndarray, mask: np.ndarray, pixels: int) -> np.ndarray:
    """The NumPy dilation seams used before: rings in float64, earlier rings read at their float64
    values, neighbours (j - dy, i - dx) summed in (dy, dx) order."""
    out = np.array(texture, np.float32, copy=True)
    h, w = mask.shape
    flat = out.reshape(h * w, -1)
    filled = mask.copy()
    done_idx, done_val = np.zeros(0, np.int64), np.zeros((0, flat.shape[1]))
    for _ in range(pixels):
        j, i = np.nonzero(~filled & _any_neighbour(filled))
        if not len(j):
            break
        acc, count = np.zeros((len(j), flat.shape[1])), np.zeros(len(j))
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dx == dy == 0:
                    continue
                nj, ni = (j - dy) % h, (i - dx) % w
                f = filled[nj, ni]
                k = nj.astype(np.int64) * w + ni
                v = flat[k].astype(np.float64)
                at = np.minimum(np.searchsorted(done_idx, k), max(len(done_idx) - 1, 0))
                ring = (done_idx[at] == k) if len(done_idx) else np.zeros(len(k), bool)
                v[ring] = done_val[at[ring]]
                count += f
                acc += v * f[:, None]
        val = acc / count[:, None]
        k = j.astype(np.int64) * w + i
        flat[k] = val
        filled[j, i] = True
        idx = np.concatenate([done_idx, k])
        order = np.argsort(idx, kind="stable")
        done_idx, done_val = idx[order], np.concatenate([done_val, val])[order]
    return out


@pytest.mark.parametrize(
    "h,w,c,pixels,density",
    [
        (37, 53, 3, 2, 0.05),
        (64, 64, 4, 3, 0.01),
        (1, 19, 1, 2, 0.2),
        (2, 2, 3, 1, 0.3),
        (23, 5, 2, 5, 0.02),
        (16, 16, 3, 0, 0.1),
    ],
)
def test_native_dilation_is_the_numpy_reference_to_the_bit(h, w, c, pixels, density):
    rng = np.random.default_rng(h * 1000 + w)
    tex = rng.random((h, w, c), dtype=np.float32)
    mask = rng.random((h, w)) < density
    mask[h // 2, w // 2] = True
    want = reference(tex, mask, pixels)
    got = dilate(tex, mask, pixels)
    assert got.dtype == np.float32 and got.shape == tex.shape
    assert np.array_equal(got.view(np.uint32), want.view(np.uint32))
    # chart texels and texels beyond the rings keep their values; the rings changed
    assert np.array_equal(got[mask], tex[mask])
    if pixels:
        assert (got != tex).any()


def test_dilation_of_a_single_texel_is_its_value_around_it():
    tex = np.zeros((9, 9, 3), np.float32)
    tex[4, 4] = (0.25, 0.5, 1.0)
    mask = np.zeros((9, 9), bool)
    mask[4, 4] = True
    out = dilate(tex, mask, 2)
    assert np.array_equal(out[2:7, 2:7], np.broadcast_to(tex[4, 4], (5, 5, 3)))
    assert not out[0].any() and not out[:, 8].any()  # beyond two rings: untouched


def test_dilation_2d_texture_and_bad_mask():
    tex = np.arange(12, dtype=np.float32).reshape(3, 4)
    mask = np.zeros((3, 4), bool)
    mask[0, 0] = True
    out = dilate(tex, mask, 1)
    assert out.shape == (3, 4) and out[1, 1] == 0.0 and out[2, 2] == 10.0
    with pytest.raises(ValueError, match="dilation mask does not match the image"):
        dilate(tex, np.zeros((4, 3), bool), 1)


def test_dilation_kept_is_undone_exactly():
    from suture.pipeline.seams.texels import dilate_into

    rng = np.random.default_rng(7)
    tex = rng.random((40, 30, 3), dtype=np.float32)
    mask = rng.random((40, 30)) < 0.03
    work = tex.copy()
    changed, before = dilate_into(work, mask, 2, keep=True)
    assert np.array_equal(work, dilate(tex, mask, 2))
    assert changed.dtype == np.int64 and before.shape == (len(changed), 3)
    # exactly the texels that differ (or were rewritten) lie in the rings, none inside the mask
    assert not mask.reshape(-1)[changed].any() and len(np.unique(changed)) == len(changed)
    assert set(np.flatnonzero((work != tex).any(axis=2))) <= set(changed)
    work.reshape(-1, 3)[changed] = before
    assert np.array_equal(work, tex)
    assert dilate_into(work, mask, 2) is None
