"""glTF 2.0 / GLB reader: JSON checked here, buffers decoded by the native core."""

from __future__ import annotations

import base64
import json
from dataclasses import replace
from pathlib import Path
from urllib.parse import unquote

import numpy as np
from suture import _native
from suture.pipeline.core import ktx2
from suture.pipeline.core.channels import PngOf
from suture.pipeline.core.errors import InputError, MissingFile
from suture.pipeline.core.files import input_folder, read_input
from suture.pipeline.core.limits import current
from suture.pipeline.core.model import (
    Asset,
    Curves,
    Indexed,
    Material,
    Mesh,
    MorphTarget,
    Node,
    PointInstancer,
    Sampler,
    SkinWeights,
    Texture,
    TextureRef,
)
from suture.pipeline.core.names import unique_file
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.core.texture_infos import SAMPLER_KEY, UV_SET_KEY, map_texture_infos
from suture.pipeline.core.transforms import compose
from suture.pipeline.core.weld import weld, weld_wide
from suture.pipeline.ingest import gltf_decode, gltf_json, gltf_scene, gltf_shape

WRAP = {33071: "clamp", 33648: "mirror", 10497: "repeat"}
FILTER = {
    9728: "nearest",
    9729: "linear",
    9984: "nearest_mipmap_nearest",
    9985: "linear_mipmap_nearest",
    9986: "nearest_mipmap_linear",
    9987: "linear_mipmap_linear",
}
KNOWN_EXTENSIONS = {
    "KHR_texture_transform",
    "KHR_mesh_quantization",
    "KHR_lights_punctual",
    "EXT_mesh_gpu_instancing",
}
MIME_EXT = {"image/png": ".png", "image/jpeg": ".jpg", "image/webp": ".webp", "image/ktx2": ".ktx2"}


def _sniff_ext(data: bytes, mime: str) -> str:
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return ".png"
    if data[:3] == b"\xff\xd8\xff":
        return ".jpg"
    if _is_webp(data):
        return ".webp"
    return MIME_EXT.get(mime, ".bin")


def _is_webp(data: bytes) -> bool:
    return data[:4] == b"RIFF" and data[8:12] == b"WEBP"


def _webp(tex: Texture, stem: str) -> Texture:
    """A WebP image (EXT_texture_webp) as the PNG USD and the stages read, decoded when first
    used; glTF export writes the PNG."""
    name = (stem or "image") + ".png"
    png = Texture(path=Path(name), name=name, mime_type="image/png", make=PngOf(tex))
    png.container = tex.container
    return png


def trs_matrix(node: dict) -> np.ndarray:
    """A glTF node's local transform as a USD (row-vector) matrix."""
    if "matrix" in node:
        m = np.asarray(node["matrix"], dtype=np.float64)
        if m.shape != (16,) or not np.all(np.isfinite(m)):
            raise ValueError("matrix must be 16 finite numbers")
        return m.reshape(4, 4)  # column-major glTF == row-vector USD
    t = np.asarray(node.get("translation", [0, 0, 0]), dtype=np.float64)
    r = np.asarray(node.get("rotation", [0, 0, 0, 1]), dtype=np.float64)
    s = np.asarray(node.get("scale", [1, 1, 1]), dtype=np.float64)
    if t.shape != (3,) or r.shape != (4,) or s.shape != (3,):
        raise ValueError("translation, rotation and scale must have 3, 4 and 3 numbers")
    return compose(t, r, s)


def _uv_transform(ext: dict | None) -> np.ndarray | None:
    """KHR_texture_transform as a 3x3 matrix on glTF uv (column vectors)."""
    if not ext:
        return None
    ox, oy = ext.get("offset", [0.0, 0.0])
    r = float(ext.get("rotation", 0.0))
    sx, sy = ext.get("scale", [1.0, 1.0])
    c, s = np.cos(r), np.sin(r)
    t = np.array([[1, 0, ox], [0, 1, oy], [0, 0, 1]], dtype=np.float64)
    rot = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]], dtype=np.float64)
    sc = np.array([[sx, 0, 0], [0, sy, 0], [0, 0, 1]], dtype=np.float64)
    return t @ rot @ sc


def _triangulate(mode: int, idx: np.ndarray) -> np.ndarray:
    if mode == 4:
        n = len(idx) // 3 * 3
        return idx[:n].reshape(-1, 3)
    if len(idx) < 3:
        return np.zeros((0, 3), dtype=idx.dtype)
    i = np.arange(len(idx) - 2)
    if mode == 5:
        odd = (i % 2).astype(bool)
        a = np.where(odd, idx[i + 1], idx[i])
        b = np.where(odd, idx[i], idx[i + 1])
        return np.stack([a, b, idx[i + 2]], axis=1)
    return np.stack([np.full_like(i, idx[0], dtype=idx.dtype), idx[i + 1], idx[i + 2]], axis=1)


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


class _Reader:
    def __init__(self, path: Path, options: ReadOptions) -> None:
        self.path = path
        self.options = options
        allow_external = options.allow_external
        self.warnings: list[str] = []
        self.doc, binary = gltf_json.read_document(path)
        gltf_shape.check_shape(self.doc, path)
        decoded = gltf_decode.compressed(self.doc)
        if decoded:  # Draco and meshopt data decoded into one embedded buffer
            glb = gltf_decode.glb_bin(path) if binary else None
            self.doc = gltf_decode.decoded_document(self.doc, glb, path, allow_external)
        gltf_json.check(self.doc, path, allow_external, options.allow_missing, self.warnings)
        self.zero_indices = gltf_json.zero_index_primitives(self.doc)
        foreign = gltf_json.foreign_data_uris(self.doc, path)
        try:
            if decoded or foreign or (self.zero_indices and not binary):
                patched = json.loads(json.dumps(self.doc))
                if decoded or not binary:
                    for i, j in self.zero_indices:
                        del patched["meshes"][i]["primitives"][j]["indices"]
                for i, data in foreign.items():  # as data URIs the native loader reads
                    patched["buffers"][i]["uri"] = gltf_json.NATIVE_DATA_URIS[0] + _b64(data)
                glb = gltf_decode.glb_bin(path) if binary and not decoded else None
                if (
                    glb is not None
                    and patched.get("buffers")
                    and "uri" not in patched["buffers"][0]
                ):
                    patched["buffers"][0]["uri"] = gltf_json.NATIVE_DATA_URIS[0] + _b64(glb)
                self.native = _native.load_gltf_text(
                    json.dumps(patched), str(input_folder(path)), allow_external
                )
            else:
                self.native = _native.load_gltf(str(path), binary, allow_external)
        except _native.FormatError as e:
            raise InputError(str(e), path) from None
        self.asset = Asset(name=path.stem)

    def fail(self, msg: str) -> None:
        raise InputError(msg, self.path)

    def _accessor_index(self, index) -> int:
        """An accessor index checked against the document (a native int holds 2^31 - 1 at most)."""
        count = len(self.doc.get("accessors", []))
        if type(index) is not int or not 0 <= index < count:
            self.fail(f"accessor {index!r} does not exist ({count} exist)")
        return index

    def accessor(self, index: int) -> np.ndarray:
        try:
            return self.native.accessor_float(self._accessor_index(index))
        except _native.FormatError as e:
            raise InputError(str(e), self.path) from None

    def indices(self, index: int) -> np.ndarray:
        try:
            return self.native.accessor_indices(self._accessor_index(index))
        except _native.FormatError as e:
            raise InputError(str(e), self.path) from None

    def read(self) -> Asset:
        self._textures()
        self._materials()
        self._nodes()
        a = self.asset
        a.skins = gltf_scene.read_skins(self.doc, self.node_map, self.accessor, self.fail)
        for mesh in a.meshes:
            if mesh.skin is not None and mesh.skin.skin >= len(a.skins):
                self.fail(f"mesh {mesh.name} refers to a missing skin {mesh.skin.skin}")
        a.animations = gltf_scene.read_animations(
            self.doc, self.node_map, self.accessor, self.morph_counts, self.fail, self.warnings
        )
        if not a.meshes and not a.curves and not self.options.allow_empty:
            self.fail(
                f"no meshes in scene {self.doc.get('scene', 0)} (the file's meshes are in others)"
                if self.unread_meshes
                else "no meshes in file"
            )
        a.extras = self.doc.get("extras") if isinstance(self.doc.get("extras"), dict) else None
        unknown = {
            k: v for k, v in (self.doc.get("extensions") or {}).items() if k not in KNOWN_EXTENSIONS
        }
        a.extensions = unknown or None
        a.warnings.extend(self.warnings)
        a.source = self.path
        return a

    def _textures(self) -> None:
        images = self.doc.get("images", [])
        self.image_textures: dict[int, int] = {}
        used: set[str] = set()
        for i, img in enumerate(images):
            uri = img.get("uri")
            mime = img.get("mimeType", "")
            data = None
            if uri is not None:
                data = gltf_json.data_uri_bytes(uri, f"image {i}", self.path)
            if uri is not None and data is None:
                try:
                    p = gltf_json.resolve_uri(
                        uri, self.path, "texture", self.options.allow_external
                    )
                    tex = Texture(path=p, name=p.name, mime_type=mime)
                    if mime == "image/ktx2" or p.suffix.lower() == ".ktx2":
                        tex = self._ktx2(read_input(p, "texture"), p.stem, p)
                    elif mime == "image/webp" or p.suffix.lower() == ".webp":
                        tex = _webp(tex, p.stem)
                except MissingFile as e:  # checked: only with allow_missing
                    self.warnings.append(f"{e.problem}; the material keeps its path")
                    written = unquote(uri).replace("\\", "/")
                    tex = Texture(path=Path(written), name=Path(written).name, mime_type=mime,
                                  missing=True)  # fmt: skip
            else:
                data = self.native.image_bytes(i) if data is None else data
                stem = img.get("name") or f"image_{i}"
                stem = "".join(c if c.isalnum() or c in "-_." else "_" for c in stem)
                if ktx2.is_ktx2(data):
                    tex = self._ktx2(data, stem, self.path)
                else:
                    name = stem + _sniff_ext(data, mime)
                    tex = Texture(path=Path(name), name=name, mime_type=mime, data=data)
                    tex.container = self.path
                    if _is_webp(data):
                        tex = _webp(tex, stem)
                tex.container = self.path
            tex.name = unique_file(tex.name, used)
            self.image_textures[i] = len(self.asset.textures)
            self.asset.textures.append(tex)

    def _ktx2(self, data: bytes, stem: str, where: Path) -> Texture:
        """A KTX2 image as the PNG USD reads, keeping the KTX2 for glTF export."""
        name = (stem or "image") + ".png"
        png = ktx2.to_png(data, where)
        return Texture(path=Path(name), name=name, mime_type="image/png", data=png, ktx2=data)

    def _source(self, t: int) -> int | None:
        """The image glTF texture ``t`` shows: KHR_texture_basisu's KTX2 when it has one (its PNG
        or JPEG ``source``, if any, then becomes the fallback written back beside it); the PNG or
        JPEG ``source``, else EXT_texture_webp's image (decoded to PNG: USD reads no WebP)."""
        tex = self.doc.get("textures", [])[t]
        src = tex.get("source")
        webp = ((tex.get("extensions") or {}).get("EXT_texture_webp") or {}).get("source")
        if src not in self.image_textures and webp in self.image_textures:
            src = webp
        basisu = ((tex.get("extensions") or {}).get("KHR_texture_basisu") or {}).get("source")
        if basisu not in self.image_textures:
            return src
        if src in self.image_textures and src != basisu:
            fallback = self.asset.textures[self.image_textures[src]]
            fallback.ktx2 = self.asset.textures[self.image_textures[basisu]].ktx2
            fallback.ktx2_fallback = True
            return src
        return basisu

    def _texref(self, info: dict | None) -> tuple[TextureRef | None, np.ndarray | None]:
        if not isinstance(info, dict) or "index" not in info:
            return None, None
        textures = self.doc.get("textures", [])
        t = info["index"]
        if not isinstance(t, int) or not 0 <= t < len(textures):
            self.fail(f"material texture index {t!r} refers to a missing texture")
        tex = textures[t]
        src = self._source(t)
        if src not in self.image_textures:
            self.warnings.append(f"texture {t} has no supported image source; dropped")
            return None, None
        sampler = Sampler()
        if "sampler" in tex:
            samplers = self.doc.get("samplers", [])
            s = tex["sampler"]
            if not isinstance(s, int) or not 0 <= s < len(samplers):
                self.fail(f"texture {t} sampler {s!r} refers to a missing sampler")
            sd = samplers[s]
            sampler = Sampler(
                wrap_s=WRAP.get(sd.get("wrapS", 10497), "repeat"),
                wrap_t=WRAP.get(sd.get("wrapT", 10497), "repeat"),
                mag_filter=FILTER.get(sd.get("magFilter", 9729), "linear"),
                min_filter=FILTER.get(sd.get("minFilter", 9987), "linear_mipmap_linear"),
            )
        ext = (info.get("extensions") or {}).get("KHR_texture_transform")
        coord = int((ext or {}).get("texCoord", info.get("texCoord", 0)))
        scale = float(info.get("scale", info.get("strength", 1.0)))
        ref = TextureRef(
            texture=self.image_textures[src], uv_set=_set_name(coord), sampler=sampler, scale=scale
        )
        return ref, _uv_transform(ext)

    def _image_texture(self, v: dict) -> dict | None:
        """An extension's textureInfo pointed at the model texture of its image (with its sampler,
        kept for the export); None when the texture has no image."""
        textures = self.doc.get("textures", [])
        src = self._source(v["index"]) if 0 <= v["index"] < len(textures) else None
        if src not in self.image_textures:
            return None
        out = {**v, "index": self.image_textures[src]}
        tt = (v.get("extensions") or {}).get("KHR_texture_transform")
        coord = (
            tt.get("texCoord", v.get("texCoord", 0))
            if isinstance(tt, dict)
            else v.get("texCoord", 0)
        )
        if gltf_json.is_int(coord) and coord >= 0:
            out[UV_SET_KEY] = _set_name(coord)  # the export numbers its sets anew
        s = textures[v["index"]].get("sampler")
        samplers = self.doc.get("samplers", [])
        if isinstance(s, int) and 0 <= s < len(samplers) and samplers[s]:
            out[SAMPLER_KEY] = dict(samplers[s])
        return out

    def _materials(self) -> None:
        self.uv_transforms: list[dict[str, tuple[str, np.ndarray]]] = []
        converted = 0
        for i, m in enumerate(self.doc.get("materials", [])):
            pbr = m.get("pbrMetallicRoughness") or {}
            sg = (m.get("extensions") or {}).get(gltf_json.SPEC_GLOSS)
            if isinstance(sg, dict) and "pbrMetallicRoughness" not in m:
                pbr, m = _metal_rough(sg), {**m, "extensions": {
                    k: v for k, v in m["extensions"].items() if k != gltf_json.SPEC_GLOSS}}  # fmt: skip
                converted += 1
                if "specularGlossinessTexture" in sg:
                    self.warnings.append(
                        f"material {i}: its specularGlossinessTexture is not converted "
                        "(roughness is 1 - glossinessFactor)"
                    )
            mat = Material(name=m.get("name") or f"material_{i}")
            mat.base_color_factor = tuple(
                float(x) for x in pbr.get("baseColorFactor", [1, 1, 1, 1])
            )
            mat.metallic_factor = float(pbr.get("metallicFactor", 1.0))
            mat.roughness_factor = float(pbr.get("roughnessFactor", 1.0))
            mat.emissive_factor = tuple(float(x) for x in m.get("emissiveFactor", [0, 0, 0]))
            mat.alpha_mode = m.get("alphaMode", "OPAQUE")
            mat.alpha_cutoff = float(m.get("alphaCutoff", 0.5))
            mat.double_sided = bool(m.get("doubleSided", False))
            mat.extras = m.get("extras") if isinstance(m.get("extras"), dict) else None
            unknown = {
                k: v for k, v in (m.get("extensions") or {}).items() if k not in KNOWN_EXTENSIONS
            }
            mat.extensions = map_texture_infos(unknown, self._image_texture) or None
            slots = {
                "base_color": pbr.get("baseColorTexture"),
                "metallic_roughness": pbr.get("metallicRoughnessTexture"),
                "normal": m.get("normalTexture"),
                "occlusion": m.get("occlusionTexture"),
                "emissive": m.get("emissiveTexture"),
            }
            refs = {slot: self._texref(info) for slot, info in slots.items()}
            refs = {slot: r for slot, r in refs.items() if r[0] is not None}
            transforms: dict[str, tuple[str, np.ndarray]] = {}
            for slot, (ref, xf) in refs.items():
                if xf is not None:
                    # Transform the set in place when every slot reading it agrees; else give it a name.
                    sharing = [x for r, x in refs.values() if r.uv_set == ref.uv_set]
                    agree = all(x is not None and np.array_equal(x, xf) for x in sharing)
                    name = ref.uv_set if agree else f"{ref.uv_set}_{slot}"
                    transforms[name] = (ref.uv_set, xf)
                    ref.uv_set = name
                setattr(mat, slot, ref)
            mat.extensions = self._unbake(mat.extensions, transforms, mat.name)
            self.uv_transforms.append(transforms)
            self.asset.materials.append(mat)
        if converted:
            self.warnings.append(
                f"{converted} {gltf_json.SPEC_GLOSS} material(s) read as metal-rough (diffuse as base "
                "colour, metallic 0, roughness 1 - glossiness)"
            )

    def _nodes(self) -> None:
        nodes = self.doc.get("nodes", [])
        parents = [-1] * len(nodes)
        for i, n in enumerate(nodes):
            for c in n.get("children", []):
                if not isinstance(c, int) or not 0 <= c < len(nodes) or parents[c] != -1 or c == i:
                    self.fail(f"node {i} has an invalid child {c!r}")
                parents[c] = i
        scenes = self.doc.get("scenes", [])
        scene = self.doc.get("scene", 0)
        if scenes and isinstance(scene, int) and 0 <= scene < len(scenes):
            roots = [
                r
                for r in scenes[scene].get("nodes", [])
                if isinstance(r, int) and 0 <= r < len(nodes)
            ]
        else:
            roots = [i for i in range(len(nodes)) if parents[i] == -1]
        stack = [(r, -1) for r in reversed(roots)]
        seen: set[int] = set()
        used_meshes: set[int] = set()
        self.unread_meshes = 0  # meshes the selected scene does not draw
        self.node_map: dict[int, int] = {}
        self.morph_counts: dict[int, int] = {}
        self.placed: dict[tuple, list[Mesh]] = {}
        self.placed_curves: dict[tuple, list[Curves]] = {}
        self.curves_of: tuple | None = None
        animated_weights = {
            c.get("target", {}).get("node")
            for a in self.doc.get("animations", [])
            for c in a.get("channels", [])
            if c.get("target", {}).get("path") == "weights"
        }
        cameras = self.doc.get("cameras", [])
        self.asset.cameras = [
            gltf_scene.read_camera(self.doc, i, self.fail) for i in range(len(cameras))
        ]
        lights = ((self.doc.get("extensions") or {}).get("KHR_lights_punctual") or {}).get(
            "lights", []
        )
        self.asset.lights = [
            gltf_scene.read_light(self.doc, i, self.fail) for i in range(len(lights))
        ]
        while stack:
            i, parent = stack.pop()
            if i in seen:
                self.fail(f"node {i} appears twice in the hierarchy (cycle)")
            seen.add(i)
            n = nodes[i]
            try:
                matrix = trs_matrix(n)
            except (ValueError, TypeError) as e:
                self.fail(f"node {i}: {e}")
            node = Node(name=n.get("name") or f"node_{i}", matrix=matrix, parent=parent)
            node.extras = n.get("extras") if isinstance(n.get("extras"), dict) else None
            if "camera" in n:
                if not isinstance(n["camera"], int) or not 0 <= n["camera"] < len(cameras):
                    self.fail(f"node {i} refers to a missing camera {n['camera']!r}")
                node.camera = n["camera"]
            light = ((n.get("extensions") or {}).get("KHR_lights_punctual") or {}).get("light")
            if light is not None:
                if not isinstance(light, int) or not 0 <= light < len(lights):
                    self.fail(f"node {i} refers to a missing light {light!r}")
                node.light = light
            self.asset.nodes.append(node)
            me = len(self.asset.nodes) - 1
            self.node_map[i] = me
            if "mesh" in n:
                m = n["mesh"]
                if not isinstance(m, int) or not 0 <= m < len(self.doc.get("meshes", [])):
                    self.fail(f"node {i} refers to a missing mesh {m!r}")
                used_meshes.add(m)
                skin = n.get("skin", -1)
                if skin != -1 and (
                    not isinstance(skin, int) or not 0 <= skin < len(self.doc.get("skins", []))
                ):
                    self.fail(f"node {i} refers to a missing skin {skin!r}")
                weights = n.get("weights")
                gm = self.doc["meshes"][m]
                morphed = any(p.get("targets") for p in gm["primitives"])
                gpu = (n.get("extensions") or {}).get("EXT_mesh_gpu_instancing")
                # one prototype per mesh used by several nodes; skinned, morphed and GPU-instanced
                # uses keep meshes of their own
                own = skin != -1 or morphed or gpu is not None or i in animated_weights
                key = (m, i if own else -1)
                if key in self.placed:
                    for mesh in self.placed[key]:
                        mesh.instances.append(me)
                    for c in self.placed_curves.get(key, []):  # points and lines are copied
                        self.asset.curves.append(replace(c, node=me))
                else:
                    self.curves_of = key
                    self.placed[key] = self._mesh(m, me, skin, weights)
                if gpu is not None:
                    self._gpu_instances(gpu, me, self.placed[key], f"node {i}")
                self.morph_counts[me] = max(
                    (len(p.get("targets", [])) for p in gm["primitives"]), default=0
                )
            stack.extend((c, me) for c in reversed(n.get("children", [])))
        unused = [m for m in range(len(self.doc.get("meshes", []))) if m not in used_meshes]
        if scenes and isinstance(scene, int) and 0 <= scene < len(scenes):
            self.unread_meshes = len(unused)
            if unused:  # meshes of other scenes, or of none: not drawn by this one
                self.asset.warnings.append(f"{len(unused)} mesh(es) not in scene {scene}: not read")
        else:  # no scene: every mesh, those of no node at the origin
            for m in unused:
                self._mesh(m, -1, -1, None)

    def _gpu_instances(self, ext: dict, node: int, meshes: list[Mesh], what: str) -> None:
        """EXT_mesh_gpu_instancing: a point instancer drawing the node's mesh."""
        attrs = ext.get("attributes") or {}
        rows = {}
        for key, width in (("TRANSLATION", 3), ("ROTATION", 4), ("SCALE", 3)):
            if key in attrs:
                data = np.asarray(self.accessor(attrs[key]), dtype=np.float64)
                if data.ndim != 2 or data.shape[1] != width or not np.all(np.isfinite(data)):
                    self.fail(f"{what}: EXT_mesh_gpu_instancing {key} must be finite VEC{width}")
                rows[key] = data
        counts = {len(v) for v in rows.values()}
        if len(counts) != 1:
            self.fail(
                f"{what}: EXT_mesh_gpu_instancing attributes differ in count ({sorted(counts)})"
            )
        n = counts.pop()
        rot = rows.get("ROTATION", np.tile([0.0, 0, 0, 1], (n, 1)))
        norm = np.linalg.norm(rot, axis=1, keepdims=True)
        if np.any(norm == 0):
            self.fail(f"{what}: EXT_mesh_gpu_instancing ROTATION has a zero quaternion")
        first = len(self.asset.meshes) - len(meshes)
        self.asset.instancers.append(
            PointInstancer(
                node=node,
                meshes=list(range(first, first + len(meshes))),
                translations=rows.get("TRANSLATION", np.zeros((n, 3))),
                rotations=rot / norm,
                scales=rows.get("SCALE", np.ones((n, 3))),
            )
        )

    def _mesh(self, index: int, node: int, skin: int, weights) -> list[Mesh]:
        gmesh = self.doc["meshes"][index]
        base = gmesh.get("name") or f"mesh_{index}"
        prims = gmesh["primitives"]
        group = f"{base}#{index}#{node}"
        names = (
            gmesh.get("extras", {}).get("targetNames")
            if isinstance(gmesh.get("extras"), dict)
            else None
        )
        default = weights if weights is not None else gmesh.get("weights")
        out = []
        key, self.curves_of = self.curves_of, None
        for j, prim in enumerate(prims):
            name = base if len(prims) == 1 else f"{base}_{j}"
            what = f"mesh {index} primitive {j}"
            if prim.get("mode", 4) in (0, 1, 2, 3):
                c = self._curves(prim, name, what, self.zero_indices.get((index, j)), skin)
                if c is not None:
                    c.node = node
                    self.asset.curves.append(c)
                    self.placed_curves.setdefault(key, []).append(c)
                continue
            mesh = self._primitive(prim, name, what, self.zero_indices.get((index, j)), skin, names)
            if mesh is None:
                continue
            if mesh.morph_targets:
                w = (
                    np.zeros(len(mesh.morph_targets))
                    if default is None
                    else np.asarray(default, dtype=np.float64)
                )
                if w.shape != (len(mesh.morph_targets),):
                    self.fail(
                        f"{what}: {len(mesh.morph_targets)} morph targets but {w.size} weights"
                    )
                mesh.morph_weights = w
            mesh.node = node
            mesh.group = group
            mesh.extras = gmesh.get("extras") if isinstance(gmesh.get("extras"), dict) else None
            self.asset.meshes.append(mesh)
            out.append(mesh)
        return out

    def _unbake(self, value, transforms: dict, material: str):
        """Passed-through textureInfos whose KHR_texture_transform is the one baked into their
        UV set in place lose it (the set already carries it); another one cannot be kept."""
        if isinstance(value, list):
            return [self._unbake(v, transforms, material) for v in value]
        if not isinstance(value, dict):
            return value
        out = {}
        for k, v in value.items():
            ext = (v.get("extensions") or {}) if isinstance(v, dict) else {}
            if isinstance(v, dict) and "index" in v and "KHR_texture_transform" in ext:
                tt = ext["KHR_texture_transform"]
                uv = _set_name(int(tt.get("texCoord", v.get("texCoord", 0))))
                baked = transforms.get(uv)
                if baked is not None and baked[0] == uv:
                    rest = {e: x for e, x in ext.items() if e != "KHR_texture_transform"}
                    v = {kk: vv for kk, vv in v.items() if kk != "extensions"}
                    if rest:
                        v["extensions"] = rest
                    if not np.allclose(_uv_transform(tt), baked[1]):
                        self.warnings.append(
                            f"material {material}: {k}'s KHR_texture_transform differs from its "
                            "UV set's; not carried"
                        )
                out[k] = v
                continue
            out[k] = self._unbake(v, transforms, material)
        return out

    def _primitive_extensions(self, prim: dict) -> dict | None:
        """A primitive's extensions that travel through USD untouched: all but EXT_mesh_features
        of cluster-style ids (feature ids in _FEATURE_ID_0, which the export writes itself)."""
        ext = dict(prim.get("extensions") or {})
        features = ext.get("EXT_mesh_features")
        ids = features.get("featureIds") if isinstance(features, dict) else None
        if (
            isinstance(ids, list)
            and len(ids) == 1
            and isinstance(ids[0], dict)
            and set(ids[0]) <= {"attribute", "featureCount"}
            and ids[0].get("attribute") == 0
            and set(features) == {"featureIds"}
        ):
            del ext["EXT_mesh_features"]
        return map_texture_infos(ext, self._image_texture) or None

    def _positions(self, attrs: dict, what: str) -> np.ndarray:
        """A primitive's POSITION, checked to be finite VEC3."""
        if "POSITION" not in attrs:
            self.fail(f"{what}: no POSITION attribute")
        pos = self.accessor(attrs["POSITION"])
        if pos.shape[1] != 3:
            self.fail(f"{what}: POSITION must be VEC3")
        if not np.all(np.isfinite(pos)):
            bad = int(np.nonzero(~np.all(np.isfinite(pos), axis=1))[0][0])
            self.fail(f"{what}: POSITION has NaN/Inf values (first at vertex {bad})")
        return pos

    def _curves(
        self, prim: dict, name: str, what: str, zero_indices: int | None, skin: int
    ) -> Curves | None:
        """A point, line, line-loop or line-strip primitive, its vertices in drawing order."""
        mode = prim["mode"]
        attrs = prim["attributes"]
        pos = self._positions(attrs, what)
        nv = pos.shape[0]
        count = zero_indices
        if count is None and "indices" in prim:
            count = self.doc["accessors"][prim["indices"]].get("count", 0)
        # an int64 index and a float64 point per vertex drawn, made before anything counts them
        current().check_memory(
            (count or 0) * (8 + 24), f"{what} ({count} vertices drawn)", self.path
        )
        if zero_indices is not None:
            idx = np.zeros(zero_indices, dtype=np.int64)
        elif "indices" in prim:
            idx = self.indices(prim["indices"]).astype(np.int64)
        else:
            idx = np.arange(nv, dtype=np.int64)
        if len(idx) and int(idx.max()) >= nv:
            self.fail(f"{what}: index {int(idx.max())} out of range ({nv} vertices)")
        if mode == 1:
            idx = idx[: len(idx) // 2 * 2]
        if len(idx) < (1 if mode == 0 else 2):
            self.warnings.append(f"{what}: no points or segments; skipped")
            return None
        c = Curves(name=name, mode=mode, points=pos[idx].astype(np.float64))
        if "COLOR_0" in attrs:
            colors = self.accessor(attrs["COLOR_0"])
            if colors.shape[0] != nv:
                self.fail(
                    f"{what}: attribute COLOR_0 has {colors.shape[0]} elements, POSITION has {nv}"
                )
            c.colors = colors[idx].astype(np.float32)
        dropped = sorted(k for k in attrs if k not in ("POSITION", "COLOR_0"))
        if prim.get("targets"):
            dropped.append("morph targets")
        if skin != -1:
            dropped.append("skin")
        if dropped:
            self.warnings.append(
                f"{what}: {', '.join(dropped)} of a point/line primitive not carried"
            )
        mat = prim.get("material", -1)
        if mat != -1:
            if not isinstance(mat, int) or not 0 <= mat < len(self.asset.materials):
                self.fail(f"{what}: material {mat!r} does not exist")
            c.material = mat
        return c

    def _primitive(
        self,
        prim: dict,
        name: str,
        what: str,
        zero_indices: int | None = None,
        skin: int = -1,
        target_names: list | None = None,
    ) -> Mesh | None:
        mode = prim.get("mode", 4)
        if mode not in (4, 5, 6):
            self.fail(f"{what}: unknown primitive mode {mode!r}")
        attrs = prim["attributes"]
        pos = self._positions(attrs, what)
        nv = pos.shape[0]
        if zero_indices is not None:
            idx = np.zeros(zero_indices, dtype=np.uint32)
        else:
            idx = (
                self.indices(prim["indices"])
                if "indices" in prim
                else np.arange(nv, dtype=np.uint32)
            )
        if len(idx) and int(idx.max()) >= nv:
            self.fail(f"{what}: index {int(idx.max())} out of range ({nv} vertices)")
        tri = _triangulate(mode, idx.astype(np.int64))
        if tri.shape[0] == 0:
            self.warnings.append(f"{what}: no triangles; skipped")
            return None
        corners = tri.reshape(-1).astype(np.int32)
        streams = {}
        for key, acc in sorted(attrs.items()):
            if key == "POSITION":
                continue
            streams[key] = self.accessor(acc)
            if streams[key].shape[0] != nv:
                self.fail(
                    f"{what}: attribute {key} has {streams[key].shape[0]} elements, POSITION has {nv}"
                )
        skin_weights = self._skin_weights(streams, nv, skin, what)
        targets = self._targets(prim, nv, what)
        # weld by position and by what rides on the points, so no point gets another's data
        key = [pos.astype(np.float64)]
        if skin_weights is not None:
            key += [skin_weights[0], skin_weights[1]]
        key += [t["POSITION"] for t in targets if "POSITION" in t]
        first, inverse = weld_wide(np.hstack(key)) if len(key) > 1 else weld(pos)
        mesh = Mesh(
            name=name, points=pos[first].astype(np.float64), triangles=inverse[tri].astype(np.int32)
        )
        if skin_weights is not None:
            mesh.skin = SkinWeights(skin, skin_weights[0][first], skin_weights[1][first])
        for k, t in enumerate(targets):
            label = target_names[k] if target_names and k < len(target_names) else f"target_{k}"
            offsets = t["POSITION"][first] if "POSITION" in t else np.zeros((len(first), 3))
            normals = Indexed(t["NORMAL"].astype(np.float32), corners) if "NORMAL" in t else None
            mesh.morph_targets.append(MorphTarget(str(label), offsets, normals))
        if any("TANGENT" in t for t in targets):
            self.warnings.append(f"{what}: morph target TANGENT offsets not carried")
        mat = prim.get("material", -1)
        if mat != -1:
            if not isinstance(mat, int) or not 0 <= mat < len(self.asset.materials):
                self.fail(f"{what}: material {mat!r} does not exist")
            mesh.material = mat
        mesh.extensions = self._primitive_extensions(prim)
        for key, data in streams.items():
            if key.startswith("TEXCOORD_"):
                if data.shape[1] != 2:
                    self.fail(f"{what}: {key} must be VEC2")
                st = data.astype(np.float64)
                st[:, 1] = 1.0 - st[:, 1]
                mesh.uv_sets[_set_name(int(key[9:]))] = Indexed(st, corners)
            elif key == "NORMAL":
                mesh.normals = Indexed(np.array(data, dtype=np.float32), corners)
            elif key == "TANGENT":
                if data.shape[1] != 4:
                    self.fail(f"{what}: TANGENT must be VEC4")
                mesh.tangents = Indexed(np.array(data, dtype=np.float32), corners)
            elif key == "COLOR_0":
                rgba = (
                    data if data.shape[1] == 4 else np.hstack([data, np.ones((nv, 1), np.float32)])
                )
                mesh.colors = Indexed(rgba, corners)
            elif (
                key == "_FEATURE_ID_0"
                and "EXT_mesh_features" not in (mesh.extensions or {})
                and "EXT_mesh_features" in (prim.get("extensions") or {})
            ):
                mesh.attributes["clusterId"] = Indexed(np.array(data)[:, 0], corners)
            elif key.startswith("_"):
                mesh.attributes[key[1:]] = Indexed(np.array(data), corners)
            elif not key.startswith(("JOINTS_", "WEIGHTS_")):
                self.warnings.append(f"{what}: attribute {key} not carried")
        if mesh.material >= 0:
            for set_name, (src, xf) in self.uv_transforms[mesh.material].items():
                if src in mesh.uv_sets:
                    mesh.uv_sets[set_name] = _apply_uv_transform(mesh.uv_sets[src], xf)
        return mesh

    def _skin_weights(
        self, data: dict, nv: int, skin: int, what: str
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """(joint indices, normalized weights), (nv, 4 or 8), of a skinned primitive."""
        sets = sorted(int(k[7:]) for k in data if k.startswith("JOINTS_"))
        if skin < 0 or not sets:
            if skin >= 0:
                self.fail(f"{what}: the node has a skin but the primitive has no JOINTS_0")
            if sets:  # glTF ignores joints without a skin
                self.warnings.append(f"{what}: JOINTS/WEIGHTS on a node without a skin not carried")
            return None
        sets = sets[:2]
        if len(sets) < len(sorted(k for k in data if k.startswith("JOINTS_"))):
            self.warnings.append(f"{what}: JOINTS_2 and above not carried")
        joints, weights = [], []
        for n in sets:
            if f"WEIGHTS_{n}" not in data:
                self.fail(f"{what}: JOINTS_{n} without WEIGHTS_{n}")
            j, w = data[f"JOINTS_{n}"], data[f"WEIGHTS_{n}"]
            if j.shape[1] != 4 or w.shape[1] != 4:
                self.fail(f"{what}: JOINTS_{n} and WEIGHTS_{n} must be VEC4")
            joints.append(j)
            weights.append(w)
        j = np.hstack(joints).astype(np.int32)
        w = np.hstack(weights).astype(np.float64)
        count = len(self.doc["skins"][skin].get("joints", []))
        if np.any(w < 0) or not np.all(np.isfinite(w)):
            self.fail(f"{what}: negative or non-finite joint weights")
        used = w > 0
        if np.any(used & ((j < 0) | (j >= count))):
            self.fail(f"{what}: joint index out of range (the skin has {count} joints)")
        j = np.where(used, j, 0)
        total = w.sum(axis=1, keepdims=True)
        if np.any(total <= 0):
            self.fail(f"{what}: a vertex has no joint weight")
        return j, (w / total).astype(np.float32)

    def _targets(self, prim: dict, nv: int, what: str) -> list[dict[str, np.ndarray]]:
        targets = prim.get("targets", [])
        if not isinstance(targets, list):
            self.fail(f"{what}: targets must be an array")
        out = []
        accessors = len(self.doc.get("accessors", []))
        for k, t in enumerate(targets):
            if not isinstance(t, dict):
                self.fail(f"{what}: morph target {k} is not an object")
            got = {}
            for attr, acc in t.items():
                if not isinstance(acc, int) or not 0 <= acc < accessors:
                    self.fail(f"{what}: morph target {k} {attr} refers to a missing accessor")
                arr = np.asarray(self.accessor(acc), dtype=np.float64)
                if arr.shape != (nv, 3):
                    self.fail(f"{what}: morph target {k} {attr} must be {nv} VEC3")
                got[attr] = arr
            out.append(got)
        return out


def _set_name(coord: int) -> str:
    return "st" if coord == 0 else f"st{coord}"


def _apply_uv_transform(uv: Indexed, xf: np.ndarray) -> Indexed:
    g = uv.values.copy()
    g[:, 1] = 1.0 - g[:, 1]  # back to glTF's v-down space, where the transform is defined
    out = g @ xf[:2, :2].T + xf[:2, 2]
    out[:, 1] = 1.0 - out[:, 1]
    return Indexed(out, uv.indices)


def read_gltf(path: Path, options: ReadOptions = ReadOptions()) -> Asset:
    """Reads a .gltf or .glb file into the model."""
    asset = _Reader(Path(path), options).read()
    asset.frames_per_second = float(options.fps)
    return asset


def json_dumps(value) -> str:
    """Deterministic JSON used wherever suture stores pass-through data."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def _metal_rough(sg: dict) -> dict:
    """A pbrMetallicRoughness block for a specular-glossiness material without one (older
    Sketchfab and Substance exports): its diffuse as the base colour, a dielectric, the roughness
    the glossiness leaves."""
    pbr: dict = {"metallicFactor": 0.0}
    if "diffuseFactor" in sg:
        pbr["baseColorFactor"] = sg["diffuseFactor"]
    if "diffuseTexture" in sg:
        pbr["baseColorTexture"] = sg["diffuseTexture"]
    pbr["roughnessFactor"] = 1.0 - min(max(float(sg.get("glossinessFactor", 1.0)), 0.0), 1.0)
    return pbr
