"""Wavefront MTL material libraries: PBR materials and their textures, by the path rules."""

from __future__ import annotations

import math
import re
from pathlib import Path

from suture.pipeline.core.channels import LUMINANCE, Channel, Packed, file_name
from suture.pipeline.core.errors import InputError, MissingFile
from suture.pipeline.core.files import normalize_ref, read_input, resolve_ref
from suture.pipeline.core.model import Asset, Material, Texture, TextureRef
from suture.pipeline.core.names import unique_file
from suture.pipeline.core.read_options import ReadOptions

# map_* options and how many arguments each takes (-o, -s, -t take 1 to 3 numbers)
MAP_OPTIONS = {
    "-blendu": 1, "-blendv": 1, "-bm": 1, "-boost": 1, "-cc": 1, "-clamp": 1, "-imfchan": 1,
    "-mm": 2, "-texres": 1, "-type": 1, "-o": 3, "-s": 3, "-t": 3,
}  # fmt: skip
SLOTS = {"map_kd": "base_color", "map_bump": "normal", "bump": "normal", "norm": "normal",
         "map_ke": "emissive"}  # fmt: skip
# statements whose argument is a name or a file, '#' included (3ds Max names "Material #25")
NAMED = ("newmtl", "map", "bump", "norm", "disp", "decal", "refl")
NAME_COMMENT = re.compile(r"\s+#(\s.*)?$")  # after a name: whitespace, '#', whitespace or the end
UNREAD_MAPS = ("map_ps", "map_ns", "map_ks", "map_ka", "disp", "decal", "refl", "map_refl",
               "map_aat")  # fmt: skip
# maps of one value each, packed into the channels glTF reads them from (``core.channels``)
VALUE_MAPS = ("map_pr", "map_pm", "map_d")
IMFCHAN = {"r": 0, "g": 1, "b": 2, "m": 3, "l": LUMINANCE, "z": 0}  # z (depth): the first


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def map_channel(arg: str) -> int | None:
    """The channel a map's ``-imfchan`` option names, None without one."""
    parts = arg.lower().split()
    for i, p in enumerate(parts[:-1]):
        if p == "-imfchan" and parts[i + 1] in IMFCHAN:
            return IMFCHAN[parts[i + 1]]
    return None


def map_file(arg: str) -> str:
    """The file name of a map_* statement: what follows its options (it may contain spaces)."""
    parts = arg.split()
    i = 0
    while i < len(parts) and parts[i].lower() in MAP_OPTIONS:
        n = MAP_OPTIONS[parts[i].lower()]
        i += 1
        for _ in range(n):
            if i < len(parts) - 1 and (n == 1 or _is_number(parts[i])):
                i += 1
    return " ".join(parts[i:])


class _Lib:
    def __init__(self, path: Path, source: Path, asset: Asset, options: ReadOptions,
                 textures: dict[str, int]) -> None:  # fmt: skip
        self.path, self.source, self.asset, self.options = path, source, asset, options
        self.textures = textures
        self.line = 0
        self.clipped = False

    def fail(self, msg: str) -> None:
        raise InputError(f"line {self.line}: {msg}", self.path)

    def numbers(self, key: str, arg: str, counts: tuple[int, ...]) -> list[float]:
        """The finite numbers of a statement, which must have one of ``counts`` of them."""
        parts = arg.split()
        try:
            vals = [float(x) for x in parts]
        except ValueError:
            vals = []
        if len(vals) not in counts or not all(math.isfinite(v) for v in vals):
            need = " or ".join(map(str, counts))
            self.fail(
                f"{key} takes {need} finite number{'s' if counts[-1] > 1 else ''}, not '{arg}'"
            )
        return vals

    def unit(self, values: list[float]) -> tuple[float, ...]:
        """Colour or alpha values as glTF needs them, in [0, 1] (clipping noted once)."""
        out = tuple(min(max(v, 0.0), 1.0) for v in values)
        if out != tuple(values) and not self.clipped:
            self.clipped = True
            self.asset.warnings.append(f"{self.path.name}: colour values outside 0..1 clipped")
        return out

    def _texture_object(
        self, key: str, arg: str, keeps: str = "the material keeps its path"
    ) -> tuple[str, Texture]:
        """(its key, the texture) a map statement names, read by the path rules once per OBJ."""
        name = map_file(arg)
        if not name:
            self.fail(f"{key} names no file")
        warnings = self.asset.warnings
        try:
            p = resolve_ref(name, self.path, "texture", self.options.allow_external, warnings,
                            root=self.source.parent)  # fmt: skip
            key_path = str(p)
            make = lambda: Texture(path=p, name=p.name)  # noqa: E731
        except MissingFile as e:
            if not self.options.allow_missing:
                raise
            written = normalize_ref(name, "texture", self.path, None)
            warnings.append(f"{e.problem} (from {self.path.name}); {keeps}")
            key_path = written
            make = lambda: Texture(path=Path(written), name=Path(written).name, missing=True)  # noqa: E731
        if ("object", key_path) not in self.textures:
            self.textures["object", key_path] = make()
        return key_path, self.textures["object", key_path]

    def texture(self, key: str, arg: str) -> TextureRef | None:
        """The texture a map statement names, in the asset (its name unique among the asset's)."""
        key_path, tex = self._texture_object(key, arg)
        if key_path not in self.textures:
            taken = {t.name for t in self.asset.textures if not isinstance(t.make, Packed)}
            tex.name = unique_file(tex.name, taken)
            self.textures[key_path] = len(self.asset.textures)
            self.asset.textures.append(tex)
        return TextureRef(texture=self.textures[key_path])

    def read(self) -> dict[str, int]:
        out: dict[str, int] = {}
        cur: Material | None = None
        emissive_given: set[int] = set()  # materials with a Ke statement
        rough_given: set[int] = set()  # with a Pr statement (which Ns does not override)
        value_maps: dict[int, dict[str, tuple[Texture, int | None, str]]] = {}
        text = read_input(self.path, "material library").decode("utf-8-sig", "replace")
        for self.line, raw in enumerate(text.splitlines(), 1):
            line = raw.strip()
            if not line or line.startswith("#"):
                continue
            if not line.lower().startswith(NAMED):  # a trailing comment on a numeric statement
                line = line.split("#", 1)[0].strip()
            else:  # a name keeps its '#' ("Material #25"); a comment follows whitespace
                line = NAME_COMMENT.sub("", line)
            key, _, arg = line.partition(" ")
            arg = arg.strip()
            k = key.lower()
            if k == "newmtl":
                cur = Material(
                    name=arg or f"material_{len(self.asset.materials)}", metallic_factor=0.0
                )
                out[arg] = len(self.asset.materials)
                self.asset.materials.append(cur)
            elif cur is None:
                continue
            elif k in ("kd", "ke") and arg.split()[:1] in (["spectral"], ["xyz"]):
                self.asset.warnings.append(
                    f"{self.path.name} line {self.line}: {key} {arg.split()[0]} not read"
                )
            elif k == "kd":
                v = self.numbers(key, arg, (1, 3))
                rgb = self.unit(v * 3 if len(v) == 1 else v)
                cur.base_color_factor = (*rgb, cur.base_color_factor[3])
            elif k in ("d", "tr"):
                (v,) = self.numbers(key, arg.split()[-1] if arg else "", (1,))
                a = self.unit([v if k == "d" else 1.0 - v])[0]
                cur.base_color_factor = (*cur.base_color_factor[:3], a)
                cur.alpha_mode = "BLEND" if a < 1.0 else cur.alpha_mode
            elif k == "ke":
                v = self.numbers(key, arg, (1, 3))
                _emission(cur, v * 3 if len(v) == 1 else v)
                emissive_given.add(id(cur))
            elif k in ("pr", "pm"):  # the PBR extension's roughness and metallic
                (v,) = self.numbers(key, arg, (1,))
                setattr(cur, "roughness_factor" if k == "pr" else "metallic_factor",
                        self.unit([v])[0])  # fmt: skip
                if k == "pr":
                    rough_given.add(id(cur))
            elif k in VALUE_MAPS:  # packed once the material is read (a source, not in the asset)
                tex = self._texture_object(key, arg, "the statement's value stays")[1]
                value_maps.setdefault(len(self.asset.materials) - 1, {})[k] = (
                    tex, map_channel(arg), map_file(arg))  # fmt: skip
            elif k in UNREAD_MAPS:
                self.asset.warnings.append(
                    f"{self.path.name} line {self.line}: {key} not read (glTF has no such "
                    "separate texture)"
                )
            elif k == "ns" and id(cur) not in rough_given:
                (v,) = self.numbers(key, arg, (1,))
                cur.roughness_factor = min(max(1.0 - math.sqrt(max(v, 0.0) / 1000.0), 0.0), 1.0)
            elif k in SLOTS:
                setattr(cur, SLOTS[k], self.texture(key, arg))
        for m in (self.asset.materials[i] for i in out.values()):
            if m.emissive is not None and id(m) not in emissive_given:  # map_Ke, no Ke: as Ke 1
                m.emissive_factor = (1.0, 1.0, 1.0)
        for i, maps in value_maps.items():
            self.pack(self.asset.materials[i], maps)
        return out

    def pack(self, mat: Material, maps: dict[str, tuple[Texture, int | None, str]]) -> None:
        """map_Pr and map_Pm into a metallic-roughness texture's G and B (the map alone gives the
        value: Blender writes Pr and Pm as the unlinked sockets' values), map_d into the base
        colour's alpha; a map's channel is its ``-imfchan``, else its first (a grey map's). A
        missing map (--allow-missing) is not read: its value stays the statement's."""

        def source(k: str) -> Channel | None:
            if k not in maps or maps[k][0].missing:
                return None
            tex, ch, _ = maps[k]
            return Channel(tex, 0 if ch is None else ch)

        rough, metal = source("map_pr"), source("map_pm")
        if rough or metal:
            sources = (1.0, rough or 1.0, metal or 1.0, 1.0)
            mat.roughness_factor = 1.0 if rough else mat.roughness_factor
            mat.metallic_factor = 1.0 if metal else mat.metallic_factor
            mat.metallic_roughness = TextureRef(self.packed(mat, "metallicRoughness", sources))
        if "map_d" not in maps:
            return
        tex, ch, name = maps["map_d"]
        base = mat.base_color
        base_tex = self.asset.textures[base.texture] if base is not None else None
        if base_tex is not None and ch is None and base_tex is tex:
            mat.alpha_mode = "BLEND"  # the base colour texture's own alpha, as Blender writes it
            return
        opacity = source("map_d")
        if opacity is None:
            return
        if base_tex is not None and base_tex.missing:
            self.asset.warnings.append(
                f"{self.path.name}: material {mat.name}: map_d {name} not read (its base colour "
                "texture is missing)"
            )
            return
        rgb = (
            tuple(Channel(base_tex, k) for k in range(3))
            if base_tex is not None
            else (1.0, 1.0, 1.0)
        )
        mat.base_color = TextureRef(self.packed(mat, "baseColor", (*rgb, opacity)))
        mat.base_color_factor = (*mat.base_color_factor[:3], 1.0)
        mat.alpha_mode = "BLEND"

    def packed(self, mat: Material, slot: str, sources: tuple) -> int:
        """The index of a texture made of ``sources`` (one per set of sources; named last, by
        ``channels.name_packed``)."""
        packed = Packed(sources)
        key = ("packed", packed.key())
        if key not in self.textures:
            self.textures[key] = len(self.asset.textures)
            self.asset.textures.append(packed.texture(file_name(mat.name, slot)))
        return self.textures[key]


def _emission(mat: Material, rgb: list[float]) -> None:
    """Ke as glTF holds it: a factor in 0..1 and, above 1 (Blender writes colour x strength), the
    rest as KHR_materials_emissive_strength."""
    rgb = [max(v, 0.0) for v in rgb]
    strength = max(rgb)
    if strength > 1.0:
        mat.emissive_factor = tuple(v / strength for v in rgb)
        mat.extensions = {**(mat.extensions or {}),
                          "KHR_materials_emissive_strength": {"emissiveStrength": strength}}  # fmt: skip
    else:
        mat.emissive_factor = tuple(rgb)


def read_mtl(path: Path, source: Path, asset: Asset, options: ReadOptions,
             textures: dict[str, int]) -> dict[str, int]:  # fmt: skip
    """Adds the materials of the library ``path`` (named by ``source``) to ``asset``; returns their
    indices by name. ``textures`` (index by path) is shared by every library of one OBJ."""
    return _Lib(path, source, asset, options, textures).read()
