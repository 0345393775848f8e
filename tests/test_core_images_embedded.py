"""core.images on embedded textures: their bytes are read through a file of the texture's own name
in one folder per thread and process, the file removed after each use and the folder at exit."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from suture.pipeline.core import images
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.images import read_texture, texture_size, verify_texture, write_image
from suture.pipeline.core.model import Texture


@pytest.fixture
def png(tmp_path) -> bytes:
    write_image(tmp_path / "t.png", np.linspace(0, 1, 48 * 32 * 3).reshape(32, 48, 3))
    return (tmp_path / "t.png").read_bytes()


def test_embedded_texture_is_read_through_its_name_and_leaves_nothing(png, monkeypatch):
    tex = Texture(Path("/nowhere/albedo.png"), "textures/albedo.png", data=png)
    seen = []
    size = images.image_size
    monkeypatch.setattr(images, "image_size", lambda p: seen.append(Path(p)) or size(p))
    assert texture_size(tex) == (48, 32) and texture_size(tex) == (48, 32)
    assert read_texture(tex).shape == (32, 48, 3)
    verify_texture(tex)
    folder = seen[0].parent
    assert [p.name for p in seen] == ["albedo.png", "albedo.png"] and seen[1].parent == folder
    assert folder.is_dir() and list(folder.iterdir()) == []  # each file removed after its use
    broken = Texture(Path("/nowhere/b.png"), "b.png", data=png[: len(png) // 2])
    with pytest.raises(InputError, match="embedded texture b.png"):
        verify_texture(broken, "/in/asset.glb")
    assert list(folder.iterdir()) == []


def test_each_thread_has_its_own_folder(png):
    tex = Texture(Path("/nowhere/t.png"), "t.png", data=png)
    texture_size(tex)
    mine = images._scratch.folder
    other = []
    t = threading.Thread(target=lambda: (texture_size(tex), other.append(images._scratch.folder)))
    t.start()
    t.join()
    assert mine[0] == other[0][0] == os.getpid() and mine[1] != other[0][1]


def test_the_folders_are_removed_at_exit(png, tmp_path):
    (tmp_path / "t.png").write_bytes(png)
    code = (
        "import sys, threading\n"
        "from pathlib import Path\n"
        "from suture.pipeline.core.images import texture_size\n"
        "from suture.pipeline.core.model import Texture\n"
        "tex = Texture(Path('x.png'), 'x.png', data=Path(sys.argv[1]).read_bytes())\n"
        "t = threading.Thread(target=texture_size, args=(tex,))\n"
        "t.start(); t.join()\n"
        "print(texture_size(tex))\n"
    )
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "t.png")], env=env,
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert (r.returncode, r.stdout, r.stderr) == (0, "(48, 32)\n", "")
    assert list(scratch.iterdir()) == []
