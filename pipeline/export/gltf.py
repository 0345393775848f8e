"""glTF 2.0 / GLB writer: the document is assembled here, serialized by tinygltf in the native core."""

from __future__ import annotations

import copy
import json
import re
import struct
from pathlib import Path
from urllib.parse import quote

import numpy as np
from suture import _native
from suture.pipeline import __version__
from suture.pipeline.core.arrays import column_bounds
from suture.pipeline.core.errors import SutureError
from suture.pipeline.core.model import Asset, Indexed, Mesh, Sampler
from suture.pipeline.core.staging import check_writable, write_set
from suture.pipeline.core.texture_infos import (
    SAMPLER_KEY,
    UV_SET_KEY,
    map_texture_infos,
    texture_infos,
)
from suture.pipeline.core.transforms import y_up_meters
from suture.pipeline.core.weld import weld_indices
from suture.pipeline.export import gltf_compress, gltf_scene
from suture.pipeline.export.images import gltf_image

WRAP = {"clamp": 33071, "mirror": 33648, "repeat": 10497}
FILTER = {
    "nearest": 9728,
    "linear": 9729,
    "nearest_mipmap_nearest": 9984,
    "linear_mipmap_nearest": 9985,
    "nearest_mipmap_linear": 9986,
    "linear_mipmap_linear": 9987,
}
FLOAT, USHORT, UINT = 5126, 5123, 5125


def _sampler(fields) -> Sampler:
    """The model Sampler of a glTF sampler object (glTF's defaults where it says nothing)."""
    fields = fields if isinstance(fields, dict) else {}
    wrap = {v: k for k, v in WRAP.items()}
    filt = {v: k for k, v in FILTER.items()}
    return Sampler(
        wrap_s=wrap.get(fields.get("wrapS"), "repeat"),
        wrap_t=wrap.get(fields.get("wrapT"), "repeat"),
        mag_filter=filt.get(fields.get("magFilter"), "default"),
        min_filter=filt.get(fields.get("minFilter"), "default"),
    )


CHUNK_JSON, CHUNK_BIN = 0x4E4F534A, 0x004E4942
TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}


class _Builder:
    def __init__(self, asset: Asset, binary: bool, image_prefix: str) -> None:
        self.asset = asset
        self.binary = binary
        self.image_prefix = image_prefix
        self.chunks: list[bytes] = []
        self.size = 0
        self.doc: dict = {"asset": {"version": "2.0", "generator": f"suture {__version__}"}}
        self.lists: dict[str, list] = {
            k: []
            for k in (
                "accessors",
                "bufferViews",
                "images",
                "samplers",
                "textures",
                "materials",
                "meshes",
                "nodes",
            )
        }
        self.texture_keys: dict[str, int] = {}
        self.ktx2_index: dict[int, int] = {}
        self.extensions_required: set[str] = set()
        self.sampler_keys: dict[tuple, int] = {}
        self.image_index: dict[int, int] = {}
        self.double_sided_copies: dict[int, int] = {}  # material -> its double-sided copy
        self.extensions_used: set[str] = set()
        self.image_files: dict[str, bytes] = {}

    def view(self, data: bytes, target: int | None) -> int:
        pad = (-self.size) % 4
        if pad:
            self.chunks.append(b"\0" * pad)
            self.size += pad
        bv = {"buffer": 0, "byteOffset": self.size, "byteLength": len(data)}
        if target:
            bv["target"] = target
        self.chunks.append(data)
        self.size += len(data)
        self.lists["bufferViews"].append(bv)
        return len(self.lists["bufferViews"]) - 1

    def accessor(
        self, arr: np.ndarray, ctype: int, target: int | None, minmax: bool = False
    ) -> int:
        a = np.ascontiguousarray(arr)
        width = 1 if a.ndim == 1 else a.shape[1]
        acc = {
            "bufferView": self.view(a.tobytes(), target),
            "componentType": ctype,
            "count": int(a.shape[0]),
            "type": TYPE[width],
        }
        if minmax and a.shape[0]:
            lo, hi = column_bounds(a.reshape(a.shape[0], -1))
            acc["min"] = [float(x) for x in lo]
            acc["max"] = [float(x) for x in hi]
        self.lists["accessors"].append(acc)
        return len(self.lists["accessors"]) - 1

    def image(self, tex: int) -> int:
        if tex not in self.image_index:
            t = self.asset.textures[tex]
            img: dict = {"name": Path(t.name).stem}
            if t.missing:  # kept as authored (--allow-missing)
                img["uri"] = quote(t.path.as_posix())
                self.lists["images"].append(img)
                self.image_index[tex] = len(self.lists["images"]) - 1
                return self.image_index[tex]
            name, mime, data = gltf_image(t)
            if self.binary:
                img["bufferView"] = self.view(data, None)
                img["mimeType"] = mime
            else:
                img["uri"] = self.image_prefix + name
                self.image_files[name] = data
            self.lists["images"].append(img)
            self.image_index[tex] = len(self.lists["images"]) - 1
        return self.image_index[tex]

    def texture(self, tex: int, sampler: Sampler) -> int:
        skey = (sampler.wrap_s, sampler.wrap_t, sampler.mag_filter, sampler.min_filter)
        if skey not in self.sampler_keys:
            s = {"wrapS": WRAP[sampler.wrap_s], "wrapT": WRAP[sampler.wrap_t]}
            if sampler.mag_filter in ("nearest", "linear"):
                s["magFilter"] = FILTER[sampler.mag_filter]
            if sampler.min_filter in FILTER:
                s["minFilter"] = FILTER[sampler.min_filter]
            self.lists["samplers"].append(s)
            self.sampler_keys[skey] = len(self.lists["samplers"]) - 1
        t = self.asset.textures[tex]
        if t.ktx2 is not None and not t.missing:  # KHR_texture_basisu, as the source had it
            entry = {"extensions": {"KHR_texture_basisu": {"source": self.ktx2_image(tex)}}}
            if t.ktx2_fallback:
                entry["source"] = self.image(tex)
            else:
                self.extensions_required.add("KHR_texture_basisu")
        else:
            entry = {"source": self.image(tex)}
        entry["sampler"] = self.sampler_keys[skey]
        key = json.dumps(entry, sort_keys=True)
        if key not in self.texture_keys:
            self.lists["textures"].append(entry)
            self.texture_keys[key] = len(self.lists["textures"]) - 1
        return self.texture_keys[key]

    def ktx2_image(self, tex: int) -> int:
        """The glTF image of a texture's KTX2 original."""
        if tex not in self.ktx2_index:
            t = self.asset.textures[tex]
            img: dict = {"name": Path(t.name).stem}
            if self.binary:
                img["bufferView"] = self.view(t.ktx2, None)
                img["mimeType"] = "image/ktx2"
            else:
                name = Path(t.name).stem + ".ktx2"
                img["uri"] = self.image_prefix + name
                self.image_files[name] = t.ktx2
            self.lists["images"].append(img)
            self.ktx2_index[tex] = len(self.lists["images"]) - 1
        return self.ktx2_index[tex]

    def material_sets(self, m: int) -> list[str]:
        """The UV sets material ``m`` reads, in TEXCOORD order ("st" first)."""
        mat = self.asset.materials[m]
        used = {ref.uv_set for ref in mat.texture_refs().values()}
        used.update(
            v[UV_SET_KEY]
            for v in texture_infos(mat.extensions)
            if isinstance(v.get(UV_SET_KEY), str)
        )
        return sorted(used, key=lambda s: (s != "st", s))

    def materials(self) -> None:
        for i, mat in enumerate(self.asset.materials):
            sets = self.material_sets(i)

            def info(ref, extra=None, sets=sets):
                d = {"index": self.texture(ref.texture, ref.sampler)}
                if sets.index(ref.uv_set):
                    d["texCoord"] = sets.index(ref.uv_set)
                if extra is not None:
                    d.update(extra)
                return d

            pbr: dict = {
                "baseColorFactor": [float(x) for x in mat.base_color_factor],
                "metallicFactor": float(mat.metallic_factor),
                "roughnessFactor": float(mat.roughness_factor),
            }
            if mat.base_color:
                pbr["baseColorTexture"] = info(mat.base_color)
            if mat.metallic_roughness:
                pbr["metallicRoughnessTexture"] = info(mat.metallic_roughness)
            out: dict = {"name": mat.source_name or mat.name, "pbrMetallicRoughness": pbr}
            if mat.normal:
                out["normalTexture"] = info(
                    mat.normal,
                    {"scale": float(mat.normal.scale)} if mat.normal.scale != 1.0 else None,
                )
            if mat.occlusion:
                out["occlusionTexture"] = info(
                    mat.occlusion,
                    {"strength": float(mat.occlusion.scale)}
                    if mat.occlusion.scale != 1.0
                    else None,
                )
            if mat.emissive:
                out["emissiveTexture"] = info(mat.emissive)
            if any(mat.emissive_factor):
                out["emissiveFactor"] = [float(x) for x in mat.emissive_factor]
            if mat.alpha_mode != "OPAQUE":
                out["alphaMode"] = mat.alpha_mode
                if mat.alpha_mode == "MASK":
                    out["alphaCutoff"] = float(mat.alpha_cutoff)
            if mat.double_sided:
                out["doubleSided"] = True
            if mat.extras:
                out["extras"] = mat.extras
            if mat.extensions:
                out["extensions"] = map_texture_infos(
                    mat.extensions, lambda v, sets=sets: self._texture_info(v, sets)
                )
                self.extensions_used.update(mat.extensions)
            self.lists["materials"].append(out)

    def _texture_info(self, v: dict, sets: list[str]) -> dict | None:
        """A passed-through extension's textureInfo pointed at this document's texture and at the
        TEXCOORD its UV set has here (``sets``: the material's, in TEXCOORD order)."""
        if not 0 <= v["index"] < len(self.asset.textures):
            return None
        info = {kk: vv for kk, vv in v.items() if kk not in (SAMPLER_KEY, UV_SET_KEY)}
        info["index"] = self.texture(v["index"], _sampler(v.get(SAMPLER_KEY)))
        if v.get(UV_SET_KEY) in sets:  # written as the source had it: explicit or not
            coord = sets.index(v[UV_SET_KEY])
            tt = (info.get("extensions") or {}).get("KHR_texture_transform")
            if isinstance(tt, dict) and "texCoord" in tt:  # the override is what viewers read
                info["extensions"] = {**info["extensions"],
                                      "KHR_texture_transform": {**tt, "texCoord": coord}}  # fmt: skip
            elif coord or "texCoord" in v:
                info["texCoord"] = coord
        return info

    def double_sided(self, material: int) -> int:
        """The material drawn on a double-sided mesh: itself when double-sided, else a double-sided
        copy (glTF says it of materials, USD of meshes), made once."""
        if material >= 0 and self.asset.materials[material].double_sided:
            return material
        if material not in self.double_sided_copies:
            made = (
                copy.deepcopy(self.lists["materials"][material])
                if material >= 0
                else {"name": "default"}
            )
            made["name"] = f"{made.get('name', 'material')} (double-sided)"
            made["doubleSided"] = True
            self.lists["materials"].append(made)
            self.double_sided_copies[material] = len(self.lists["materials"]) - 1
        return self.double_sided_copies[material]

    def primitive(self, mesh: Mesh) -> dict:
        sets = self.material_sets(mesh.material) if mesh.material >= 0 else []
        sets += sorted((s for s in mesh.uv_sets if s not in sets), key=lambda s: (s != "st", s))
        cols = [mesh.triangles.reshape(-1)]
        streams: list[tuple[str, Indexed | None]] = [(s, mesh.uv_sets.get(s)) for s in sets]
        extra = [("NORMAL", mesh.normals), ("TANGENT", mesh.tangents), ("COLOR_0", mesh.colors)]
        extra += [
            ("_FEATURE_ID_0" if name == "clusterId" else f"_{name.upper()}", a)
            for name, a in sorted(mesh.attributes.items())
        ]
        for _, a in streams + extra:
            if a is not None:
                cols.append(a.indices)
        cols += [t.normals.indices for t in mesh.morph_targets if t.normals is not None]
        first, inverse = weld_indices(cols)  # one glTF vertex per distinct corner combination
        corner = first
        attrs: dict[str, int] = {}
        point_of = mesh.triangles.reshape(-1)[corner]
        pts = mesh.points[point_of].astype(np.float32)
        attrs["POSITION"] = self.accessor(pts, FLOAT, 34962, minmax=True)
        gltf_scene.skin_attributes(self, mesh, point_of, attrs)
        for k, (name, uv) in enumerate(streams):
            if uv is None:
                self.asset.warnings.append(
                    f"mesh {mesh.name}: no UV set '{name}' for its material; zeros written"
                )
                st = np.zeros((len(corner), 2))
            else:
                st = uv.values[uv.indices[corner]]
            tex = np.empty((len(corner), 2), dtype=np.float32)
            tex[:, 0] = st[:, 0]
            tex[:, 1] = 1.0 - st[:, 1]
            attrs[f"TEXCOORD_{k}"] = self.accessor(tex, FLOAT, 34962)
        for name, a in extra:
            if a is None:
                continue
            vals = a.values[a.indices[corner]].astype(np.float32)
            if name == "TANGENT":
                xyz = vals[:, :3]
                length = np.linalg.norm(xyz, axis=1, keepdims=True)
                xyz = np.divide(
                    xyz, length, out=np.tile(np.float32([1, 0, 0]), (len(xyz), 1)), where=length > 0
                )
                vals = np.hstack([xyz, np.where(vals[:, 3:] < 0, -1.0, 1.0)]).astype(np.float32)
            if name == "NORMAL":
                length = np.linalg.norm(vals, axis=1, keepdims=True)
                bad = ~(np.abs(length - 1.0) < 5e-4)
                vals = np.where(
                    bad,
                    np.divide(
                        vals,
                        length,
                        out=np.tile(np.float32([0, 0, 1]), (len(vals), 1)),
                        where=length > 0,
                    ),
                    vals,
                )
            if vals.ndim == 2 and vals.shape[1] == 1:
                vals = vals[:, 0]
            attrs[name] = self.accessor(vals, FLOAT, 34962)
        idx = inverse.astype(np.uint16 if len(first) < 65536 else np.uint32)
        prim = {
            "attributes": attrs,
            "indices": self.accessor(idx, USHORT if idx.dtype == np.uint16 else UINT, 34963),
            "mode": 4,
        }
        material = self.double_sided(mesh.material) if mesh.double_sided else mesh.material
        if material >= 0:
            prim["material"] = material
        if mesh.morph_targets:
            prim["targets"] = gltf_scene.morph_targets(self, mesh, point_of, corner)
        if mesh.extensions:  # passed through from the source, textures remapped
            prim["extensions"] = map_texture_infos(
                mesh.extensions, lambda v: self._texture_info(v, sets)
            )
            self.extensions_used.update(mesh.extensions)
        if "clusterId" in mesh.attributes:  # EXT_mesh_features: cluster ids as feature ids
            ids = mesh.attributes["clusterId"]
            count = int(len(np.unique(ids.values[ids.indices])))
            features = prim.setdefault("extensions", {}).setdefault("EXT_mesh_features", {})
            features["featureIds"] = [
                *features.get("featureIds", []),
                {"featureCount": count, "attribute": 0},
            ]
        return prim

    def curve_meshes(self, node_list: list[dict]) -> None:
        """Point and line primitives: one glTF mesh per node, on the node itself when it has no
        triangle mesh, else on a child node."""
        at: dict[int, list] = {}
        for c in self.asset.curves:
            at.setdefault(c.node, []).append(c)
        for node, items in at.items():
            prims = []
            for c in items:
                attrs = {"POSITION": self.accessor(c.points.astype(np.float32), FLOAT, 34962, True)}
                if c.colors is not None:
                    attrs["COLOR_0"] = self.accessor(c.colors.astype(np.float32), FLOAT, 34962)
                prim = {"attributes": attrs, "mode": int(c.mode)}
                if c.material >= 0:
                    prim["material"] = c.material
                prims.append(prim)
            self.lists["meshes"].append({"name": items[0].name, "primitives": prims})
            if node >= 0 and "mesh" not in node_list[node]:
                holder = node
            else:
                node_list.append({"name": items[0].name})
                holder = len(node_list) - 1
                if node >= 0:
                    node_list[node].setdefault("children", []).append(holder)
            node_list[holder]["mesh"] = len(self.lists["meshes"]) - 1

    def build(self) -> tuple[str, bytes]:
        a = self.asset
        self.materials()
        groups: dict[tuple[int, str], list[int]] = {}
        for i, mesh in enumerate(a.meshes):
            key = (mesh.node, mesh.group or f"#{i}")
            groups.setdefault(key, []).append(i)
        node_list = self.lists["nodes"]
        animated = gltf_scene.animated_nodes(a)
        for i, node in enumerate(a.nodes):
            n: dict = {"name": node.source_name or node.name}
            n.update(gltf_scene.transform_fields(node.matrix, i in animated))
            if node.extras:
                n["extras"] = node.extras
            if node.camera >= 0:
                n["camera"] = node.camera
            if node.light >= 0:
                n["extensions"] = {"KHR_lights_punctual": {"light": node.light}}
            node_list.append(n)
        weight_node: dict[int, int] = {}
        instancer_of = {m: inst for inst in a.instancers for m in inst.meshes}
        for (node, _), members in groups.items():
            first = a.meshes[members[0]]
            gm: dict = {
                "name": first.group.split("#")[0] if first.group else first.name,
                "primitives": [
                    self.primitive(part) for i in members for part in a.meshes[i].by_material()
                ],
            }
            if first.extras:
                gm["extras"] = first.extras
            if first.morph_weights is not None:
                gm["weights"] = [float(w) for w in first.morph_weights]
                names = [t.name for t in first.morph_targets]
                if names != [f"target_{k}" for k in range(len(names))]:
                    gm["extras"] = {**(gm.get("extras") or {}), "targetNames": names}
            self.lists["meshes"].append(gm)
            mi = len(self.lists["meshes"]) - 1
            for place in [node, *first.instances]:
                if place >= 0 and "mesh" not in node_list[place]:
                    holder = place
                else:
                    node_list.append({"name": gm["name"]})
                    holder = len(node_list) - 1
                    if place >= 0:
                        node_list[place].setdefault("children", []).append(holder)
                node_list[holder]["mesh"] = mi
                if first.skin is not None:
                    node_list[holder]["skin"] = first.skin.skin
                if first.morph_targets and place >= 0:
                    weight_node[place] = holder
                inst = instancer_of.get(members[0])
                if inst is not None:
                    node_list[holder].setdefault("extensions", {})["EXT_mesh_gpu_instancing"] = (
                        gltf_scene.gpu_instancing(self, inst)
                    )
        self.curve_meshes(node_list)
        parents = {c for n in node_list for c in n.get("children", [])}
        for i, node in enumerate(a.nodes):
            if node.parent >= 0:
                node_list[node.parent].setdefault("children", []).append(i)
                parents.add(i)
        roots = [i for i in range(len(node_list)) if i not in parents]
        frame = y_up_meters(a.up_axis, a.meters_per_unit)
        if frame is not None and roots:  # glTF is +Y up, in metres: one root node turns and scales
            node_list.append(
                {
                    "name": a.name or "root",
                    "children": roots,
                    **gltf_scene.transform_fields(frame, False),
                }
            )
            roots = [len(node_list) - 1]
        if a.skins:
            self.doc["skins"] = gltf_scene.skins(self, a)
        clips = gltf_scene.animations(self, a, weight_node)
        if clips:
            self.doc["animations"] = clips
        if a.cameras:
            self.doc["cameras"] = gltf_scene.cameras(a)
        if a.lights:
            self.extensions_used.add("KHR_lights_punctual")
        self.doc["scene"] = 0
        self.doc["scenes"] = [{"nodes": roots}]
        for k, v in self.lists.items():
            if v:
                self.doc[k] = v
        if a.extras:
            self.doc["extras"] = a.extras
        if a.extensions:
            self.doc["extensions"] = dict(a.extensions)
            self.extensions_used.update(a.extensions)
        if a.lights:
            self.doc.setdefault("extensions", {})["KHR_lights_punctual"] = {
                "lights": gltf_scene.lights(a)
            }
        _collect_extensions(self.doc, self.extensions_used)
        if self.extensions_used:
            self.doc["extensionsUsed"] = sorted(self.extensions_used)
        if self.extensions_required:
            self.doc["extensionsRequired"] = sorted(self.extensions_required)
        data = b"".join(self.chunks)
        data += b"\0" * ((-len(data)) % 4)
        self.doc["buffers"] = [{"byteLength": len(data)}]
        return json.dumps(self.doc, sort_keys=True), data


def _collect_extensions(value, found: set[str]) -> None:
    """Every extension name used anywhere in the document (nested pass-through included)."""
    if isinstance(value, dict):
        ext = value.get("extensions")
        if isinstance(ext, dict):
            found.update(ext)
        for v in value.values():
            _collect_extensions(v, found)
    elif isinstance(value, list):
        for v in value:
            _collect_extensions(v, found)


def write_gltf(
    asset: Asset, out: Path, force: bool = False, compress: str | None = None, staged: bool = True
) -> list[Path]:
    """Writes .glb (one file) or .gltf (+ .bin + image files beside it); ``compress``: "draco" or
    "meshopt" geometry (``gltf_compress``). ``staged=False`` writes them in place instead of as
    one staged set (``write_set``): for a scratch file no one reads while it is written."""
    out = Path(out)
    binary = out.suffix.lower() == ".glb"
    builder = _Builder(asset, binary, image_prefix="")
    doc_json, data = builder.build()
    # the buffer's file: the output's name without what a URI would read as an escape, a fragment
    # or a query (tinygltf writes it under its URI as given)
    bin_name = re.sub(r"[%#?]", "_", out.stem) + ".bin"
    doc = json.loads(doc_json)
    if compress:
        doc, data = gltf_compress.compress(doc, data, compress)
    sidecars = [] if binary else [bin_name, *builder.image_files]

    def write(folder: Path, name_of) -> None:
        # a copy of what is changed below (the buffer's and images' uris), not of the whole document
        d = {**doc, "buffers": [dict(b) for b in doc["buffers"]]}
        if "images" in doc:
            d["images"] = [dict(img) for img in doc["images"]]
        uri = name_of(bin_name) if not binary else bin_name
        # served from memory; the native writer embeds it in a GLB. Image URIs are percent-encoded
        # (a file named "50% grey.png" is "50%25%20grey.png"), the files keep their names.
        d["buffers"][0]["uri"] = uri
        for img in d.get("images", []):
            if not binary and img.get("uri") in builder.image_files:
                img["uri"] = quote(name_of(img["uri"]))
        if compress:  # a fallback buffer without data, which tinygltf's writer cannot hold
            _write_plain(folder / out.name, d, data, binary)
        else:
            try:
                _native.write_gltf(json.dumps(d, sort_keys=True), data, uri, str(folder / out.name), binary)  # fmt: skip
            except _native.FormatError as e:
                raise SutureError(str(e), out) from None
        if not binary:
            for name, blob in builder.image_files.items():
                (folder / name_of(name)).write_bytes(blob)

    if staged:
        write_set(out, sidecars, write, force)
    else:
        check_writable(out, force)
        write(out.parent, lambda name: name)
    return [out] + [out.parent / n for n in sidecars]


def _write_plain(path: Path, doc: dict, data: bytes, binary: bool) -> None:
    """The document and buffer 0 as a GLB, or as .gltf JSON beside buffer 0's .bin file."""
    if not binary:
        path.write_text(json.dumps(doc, sort_keys=True))
        (path.parent / doc["buffers"][0]["uri"]).write_bytes(data)
        return
    doc = json.loads(json.dumps(doc))
    del doc["buffers"][0]["uri"]
    text = json.dumps(doc, sort_keys=True).encode()
    text += b" " * (-len(text) % 4)
    data += b"\0" * (-len(data) % 4)
    body = struct.pack("<II", len(text), CHUNK_JSON) + text
    body += struct.pack("<II", len(data), CHUNK_BIN) + data
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
