"""seams measure reads 8-bit textures as 8 bits and scales them itself: the values read_texture gives."""

import numpy as np
from suture.pipeline.core.images import read_texture, write_image
from suture.pipeline.core.model import Texture
from suture.pipeline.seams.measure import read_texture_float


def test_eight_bit_texture_scaled_as_the_decoder_does(tmp_path):
    codes = np.arange(256, dtype=np.uint8).reshape(16, 16)
    px = np.stack([codes, codes[::-1], codes.T], -1)
    path = tmp_path / "codes.png"
    write_image(path, px)
    tex = Texture(path=path, name="codes.png")
    got, want = read_texture_float(tex), read_texture(tex)
    assert got.dtype == np.float32 and got.shape == (16, 16, 3)
    assert np.array_equal(got.view(np.uint32), want.view(np.uint32))


def test_float_texture_read_as_it_is(tmp_path):
    px = np.random.default_rng(3).random((8, 8, 3)).astype(np.float32)
    path = tmp_path / "f.exr"
    write_image(path, px, "float")
    tex = Texture(path=path, name="f.exr")
    got = read_texture_float(tex)
    assert got.dtype == np.float32 and np.array_equal(got, read_texture(tex))
