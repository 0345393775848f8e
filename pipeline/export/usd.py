"""Self-contained USD output: one layer (textures copied beside it) or a .usdz package."""

from __future__ import annotations

import dataclasses
import struct
import tempfile
from pathlib import Path

from pxr import Sdf, Usd, UsdUtils
from suture.pipeline import __version__
from suture.pipeline.core.errors import InputError, SutureError
from suture.pipeline.core.layers import root_name, write_textures
from suture.pipeline.core.model import Asset
from suture.pipeline.core.staging import write_set
from suture.pipeline.core.usd_write import define_root, set_stage_metadata, write_asset_prims


def _write_layer(asset: Asset, path: Path, tex_dir: Path, prefix: str) -> None:
    paths = write_textures(asset, tex_dir, prefix) if asset.textures else []
    stage = Usd.Stage.CreateNew(str(path))
    name = root_name(asset)
    define_root(stage, name, asset, __version__)
    write_asset_prims(stage, Sdf.Path(f"/{name}"), asset, paths)
    set_stage_metadata(stage, asset, name)
    stage.GetRootLayer().Save()


def clear_zip_times(path: Path) -> None:
    """Sets every entry's time in a zip (USD stamps the current time) to 1980-01-01 00:00, in place.

    Only the 2-byte time and date fields change, so USDZ's 64-byte data alignment is kept.
    """
    data = bytearray(path.read_bytes())
    end = data.rfind(b"PK\x05\x06")
    if end < 0:
        raise SutureError("the .usdz package has no zip directory", path)
    count, size, start = struct.unpack_from("<HII", data, end + 10)
    pos = start
    for _ in range(count):
        if data[pos : pos + 4] != b"PK\x01\x02":
            raise SutureError("unexpected zip directory entry", path)
        struct.pack_into(
            "<HH", data, pos + 12, 0, 0x21
        )  # central entry: time 00:00, date 1980-01-01
        local = struct.unpack_from("<I", data, pos + 42)[0]
        struct.pack_into("<HH", data, local + 10, 0, 0x21)  # the entry's local header
        n, m, k = struct.unpack_from("<HHH", data, pos + 28)
        pos += 46 + n + m + k
    path.write_bytes(bytes(data))


def write_usd(asset: Asset, out: Path, force: bool = False) -> list[Path]:
    """Writes .usda/.usdc (+ ``<stem>_textures/``) or a .usdz with the textures packed."""
    out = Path(out)
    tex_name = f"{out.stem}_textures"
    if out.suffix.lower() == ".usdz":
        missing = next((t for t in asset.textures if t.missing), None)
        if missing is not None:
            raise InputError(
                f"texture '{missing.path.as_posix()}' is missing, and a .usdz must hold its "
                "textures (write .usda or .usdc to keep the path)",
                asset.source,
            )

        if any(t.ktx2 is not None for t in asset.textures):
            # a package may hold PNG and JPEG images only (ARKit, UsdUtils' file-extension check)
            asset.warnings.append(
                "KTX2 originals are not packed (a .usdz holds PNG and JPEG only): a glTF exported "
                "from it carries their PNGs"
            )
            asset = dataclasses.replace(
                asset,
                textures=[
                    dataclasses.replace(t, ktx2=None, ktx2_fallback=False) for t in asset.textures
                ],
            )

        def package(folder: Path, name_of) -> None:
            with tempfile.TemporaryDirectory() as work:
                layer = Path(work) / f"{out.stem}.usdc"
                _write_layer(asset, layer, Path(work) / "textures", "./textures/")
                if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer)), str(folder / out.name)):  # fmt: skip
                    raise SutureError("could not write the .usdz package", out)
                clear_zip_times(folder / out.name)

        write_set(out, [], package, force)
        return [out]
    sidecars = [tex_name] if asset.textures else []

    def write(folder: Path, name_of) -> None:
        if asset.textures:
            _write_layer(asset, folder / out.name, folder / name_of(tex_name), f"./{name_of(tex_name)}/")  # fmt: skip
        else:
            _write_layer(asset, folder / out.name, folder / tex_name, "")

    write_set(out, sidecars, write, force)
    return [out] + [out.parent / s for s in sidecars]
