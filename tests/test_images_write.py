"""``core.images.write_image``: what a reader of the written file gets back, whatever the shape and
type handed to it; images taller than the rows it hands OpenImageIO at a time included."""

from __future__ import annotations

import numpy as np
import pytest
from suture.pipeline.core.images import WRITE_ROWS, read_image, write_image


def _expected_8bit(px: np.ndarray) -> np.ndarray:
    return np.floor(np.clip(px, 0, 1) * np.float32(255) + np.float32(0.5)).astype(np.uint8)


@pytest.mark.parametrize("shape", [(2 * WRITE_ROWS + 7, 33), (WRITE_ROWS + 3, 20, 1), (70, 41, 3)])  # fmt: skip
def test_float_pixels_read_back_as_their_8_bit_values(tmp_path, shape):
    """A 2-D array is one channel (OpenImageIO's own write_image read a 2-D float array's rows
    wrongly: 2,063 of 2,100 pixels of a 70x30 image). (RGBA goes through OpenImageIO's alpha
    association for PNG, as before.)"""
    px = np.random.default_rng(4).random(shape, dtype=np.float32)
    write_image(tmp_path / "x.png", px)
    got = read_image(tmp_path / "x.png", keep_8bit=True)
    want = _expected_8bit(px).reshape(shape[0], shape[1], -1)
    assert got.shape == want.shape
    # OpenImageIO's conversion rounds the same but for values within an ulp of a half step
    assert (np.abs(got.astype(int) - want) > 1).sum() == 0
    assert (got != want).mean() < 1e-3


def test_8_bit_and_32_bit_integer_pixels_are_written_as_they_are(tmp_path):
    rng = np.random.default_rng(5)
    u8 = rng.integers(0, 256, (WRITE_ROWS * 2 + 1, 17, 3), dtype=np.uint8)
    write_image(tmp_path / "u.png", u8)
    np.testing.assert_array_equal(read_image(tmp_path / "u.png", keep_8bit=True), u8)
    u32 = rng.integers(0, 2**32, (WRITE_ROWS + 9, 13, 2), dtype=np.uint32)
    write_image(tmp_path / "u.exr", u32, "uint32", channel_names=["chart", "seam"])
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(tmp_path / "u.exr"))
    try:
        assert inp.spec().channelnames == ("chart", "seam")  # EXR keeps them sorted
        np.testing.assert_array_equal(inp.read_image(oiio.UINT32), u32)
    finally:
        inp.close()


def test_float_exr_keeps_every_bit(tmp_path):
    px = np.random.default_rng(6).random((WRITE_ROWS + 40, 29, 3), dtype=np.float32)
    write_image(tmp_path / "f.exr", px, "float")
    np.testing.assert_array_equal(read_image(tmp_path / "f.exr"), px)
