"""Writing the asset model into a USD stage (the geometry and material prims)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pxr import Gf, Kind, Sdf, Tf, Usd, UsdGeom, UsdShade, UsdSkel, Vt
from suture.pipeline.core import usd_cameras, usd_curves, usd_instances, usd_skel
from suture.pipeline.core.model import Asset, Indexed, Material, Mesh, TextureRef
from suture.pipeline.core.names import unique
from suture.pipeline.core.texture_infos import map_texture_infos, reindexed
from suture.pipeline.core.transforms import decompose

SLOT_INPUT = {
    "base_color": "diffuseColor",
    "emissive": "emissiveColor",
    "normal": "normal",
    "occlusion": "occlusion",
}
WRAP_TOKEN = {"repeat": "repeat", "clamp": "clamp", "mirror": "mirror"}


def json_dumps(value) -> str:
    """Deterministic JSON for pass-through data stored in customData."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def prim_name(name: str, taken: set[str]) -> str:
    """A valid, sibling-unique prim name."""
    return unique(Tf.MakeValidIdentifier(name or "prim"), taken)


NAME_KEY = (
    "suture:name"  # customData: the name a prim's could not be (a glTF name with '-', ' ', '.')
)


def keep_name(prim: Usd.Prim, name: str) -> None:
    """Records ``name`` on the prim made for it where the prim's name differs (made valid or
    unique), so readers give it back."""
    if name and prim.GetName() != name:
        prim.SetCustomDataByKey(NAME_KEY, name)


def _set_indexed_primvar(
    api: UsdGeom.PrimvarsAPI, name: str, type_name, data: Indexed, vt_type
) -> UsdGeom.Primvar:
    pv = api.CreatePrimvar(name, type_name, UsdGeom.Tokens.faceVarying)
    pv.Set(vt_type.FromNumpy(np.ascontiguousarray(data.values.astype(np.float32))))
    pv.SetIndices(Vt.IntArray.FromNumpy(np.ascontiguousarray(data.indices.astype(np.int32))))
    return pv


def write_mesh_prim(stage: Usd.Stage, path: Sdf.Path, mesh: Mesh) -> UsdGeom.Mesh:
    """Defines a triangle UsdGeomMesh holding ``mesh``."""
    m = UsdGeom.Mesh.Define(stage, path)
    pts = np.ascontiguousarray(mesh.points.astype(np.float32))
    m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    n = mesh.triangles.shape[0]
    m.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(n, 3, dtype=np.int32)))
    m.CreateFaceVertexIndicesAttr(
        Vt.IntArray.FromNumpy(np.ascontiguousarray(mesh.triangles.reshape(-1).astype(np.int32)))
    )
    m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    m.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    lo, hi = (pts.min(axis=0), pts.max(axis=0)) if len(pts) else (np.zeros(3), np.zeros(3))
    m.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
    api = UsdGeom.PrimvarsAPI(m)
    for name, uv in sorted(mesh.uv_sets.items()):
        write_uv_set(m.GetPrim(), name, uv)
    if mesh.normals is not None:
        _set_indexed_primvar(
            api, "normals", Sdf.ValueTypeNames.Normal3fArray, mesh.normals, Vt.Vec3fArray
        )
    if mesh.tangents is not None:
        xyz = Indexed(mesh.tangents.values[:, :3], mesh.tangents.indices)
        _set_indexed_primvar(api, "tangents", Sdf.ValueTypeNames.Vector3fArray, xyz, Vt.Vec3fArray)
        sign = Indexed(mesh.tangents.values[:, 3], mesh.tangents.indices)
        _set_indexed_primvar(
            api, "tangentSigns", Sdf.ValueTypeNames.FloatArray, sign, Vt.FloatArray
        )
    colors = mesh.colors if mesh.colors is not None else mesh.display_colors
    if colors is not None:
        rgb = Indexed(colors.values[:, :3], colors.indices)
        _set_indexed_primvar(
            api, "displayColor", Sdf.ValueTypeNames.Color3fArray, rgb, Vt.Vec3fArray
        )
        if mesh.colors is not None:  # glTF's COLOR_0, which multiplies the material's colour
            api.GetPrimvar("displayColor").GetAttr().SetCustomDataByKey(VERTEX_COLORS, True)
        if colors.values.shape[1] == 4 and np.any(colors.values[:, 3] != 1.0):
            alpha = Indexed(colors.values[:, 3], colors.indices)
            _set_indexed_primvar(
                api, "displayOpacity", Sdf.ValueTypeNames.FloatArray, alpha, Vt.FloatArray
            )
    for name, attr in sorted(mesh.attributes.items()):
        if (
            name == "clusterId"
        ):  # per-triangle ids: a uniform int primvar, as the cluster stage writes it
            per_tri = attr.corners().reshape(-1)[::3]
            pv = api.CreatePrimvar(
                "suture:clusterId", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform
            )
            pv.Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(per_tri.astype(np.int32))))
            continue
        width = attr.values.shape[1] if attr.values.ndim == 2 else 1
        types = {
            1: (Sdf.ValueTypeNames.FloatArray, Vt.FloatArray),
            2: (Sdf.ValueTypeNames.Float2Array, Vt.Vec2fArray),
            3: (Sdf.ValueTypeNames.Float3Array, Vt.Vec3fArray),
            4: (Sdf.ValueTypeNames.Float4Array, Vt.Vec4fArray),
        }
        tn, vt = types[width]
        vals = attr.values.reshape(-1) if width == 1 else attr.values
        _set_indexed_primvar(api, f"suture:{name}", tn, Indexed(vals, attr.indices), vt)
    prim = m.GetPrim()
    if mesh.extras:
        prim.SetCustomDataByKey("suture:gltfExtras", json_dumps(mesh.extras))
    if mesh.group:
        prim.SetCustomDataByKey("suture:gltfMesh", mesh.group)
    return m


def write_subsets(stage: Usd.Stage, prim: Usd.Prim, mesh: Mesh, mat_paths: list) -> None:
    """``mesh.subsets`` as GeomSubsets of the materialBind family (faces are the mesh's
    triangles), each bound to its material (one of none is bound to nothing)."""
    if not mesh.subsets:
        return
    api = UsdShade.MaterialBindingAPI.Apply(prim)
    taken: set[str] = {c.GetName() for c in prim.GetChildren()}
    for s in mesh.subsets:
        name = prim_name(s.name, taken)
        subset = api.CreateMaterialBindSubset(
            name, Vt.IntArray.FromNumpy(np.ascontiguousarray(s.triangles, dtype=np.int32))
        )
        if s.material >= 0:
            material = UsdShade.Material(stage.GetPrimAtPath(mat_paths[s.material]))
            UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(material)
    api.SetMaterialBindSubsetsFamilyType(UsdGeom.Tokens.nonOverlapping)


def write_uv_set(prim: Usd.Prim, name: str, uv: Indexed) -> None:
    """Authors a UV set as an indexed faceVarying texCoord2f primvar, with its float32 round-off."""
    _set_indexed_primvar(
        UsdGeom.PrimvarsAPI(prim), name, Sdf.ValueTypeNames.TexCoord2fArray, uv, Vt.Vec2fArray
    )
    write_roundoff(prim, name, uv.values)


def write_roundoff(prim: Usd.Prim, primvar: str, values: np.ndarray) -> None:
    """Stores what float32 loses of float64 UVs, so a glTF round trip is bit-exact.

    Written only when nonzero; every layer that rewrites the primvar blocks it.
    """
    name = f"suture:roundoff:{primvar}"
    rest = values - values.astype(np.float32).astype(np.float64)
    if np.any(rest != 0.0):
        attr = prim.CreateAttribute(name, Sdf.ValueTypeNames.Float2Array, custom=True)
        attr.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(rest.astype(np.float32))))
    elif prim.GetAttribute(name):
        prim.GetAttribute(name).Block()


# customData on displayColor: vertex colours multiplying the material's colour (glTF's COLOR_0),
# which a USD displayColor under a bound material is not
VERTEX_COLORS = "suture:vertexColors"
# customData on a suture asset's root: its displayColors are marked so (an asset written before
# the mark reads every displayColor as vertex colours, as it was written)
COLOUR_RULE = "suture:vertexColorsMarked"
KTX2_ATTR = "suture:ktx2"  # on a UsdUVTexture: the KHR_texture_basisu file its PNG was decoded from


def ktx2_name(png_path: str) -> str:
    """Where a texture's KTX2 original sits: beside it, with the .ktx2 suffix."""
    stem, dot, _ext = png_path.rpartition(".")
    return f"{stem if dot else png_path}.ktx2"


def _texture_shader(
    stage: Usd.Stage,
    mat_path: Sdf.Path,
    slot: str,
    ref: TextureRef,
    asset: Asset,
    texture_paths: list[str],
    readers: dict[str, UsdShade.Shader],
    scale: tuple[float, float, float, float],
) -> UsdShade.Shader:
    if ref.uv_set not in readers:
        r = UsdShade.Shader.Define(
            stage, mat_path.AppendChild(Tf.MakeValidIdentifier(f"{ref.uv_set}Reader"))
        )
        r.CreateIdAttr("UsdPrimvarReader_float2")
        r.CreateInput("varname", Sdf.ValueTypeNames.String).Set(ref.uv_set)
        readers[ref.uv_set] = r
    t = UsdShade.Shader.Define(stage, mat_path.AppendChild(f"{slot}Texture"))
    t.CreateIdAttr("UsdUVTexture")
    t.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(texture_paths[ref.texture]))
    t.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
        readers[ref.uv_set].ConnectableAPI(), "result"
    )
    t.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set(WRAP_TOKEN[ref.sampler.wrap_s])
    t.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set(WRAP_TOKEN[ref.sampler.wrap_t])
    color = slot in ("base_color", "emissive")
    t.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB" if color else "raw")
    if slot == "normal":
        s = ref.scale
        t.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(2 * s, 2 * s, 2.0, 1.0))
        t.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(-s, -s, -1.0, 0.0))
    else:
        t.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(*scale))
    prim = t.GetPrim()
    tex = asset.textures[ref.texture]
    if tex.ktx2 is not None and not tex.missing:  # the KTX2 glTF export writes back
        attr = prim.CreateAttribute(KTX2_ATTR, Sdf.ValueTypeNames.Asset, custom=True)
        attr.Set(Sdf.AssetPath(ktx2_name(texture_paths[ref.texture])))
        prim.SetCustomDataByKey("suture:ktx2Fallback", bool(tex.ktx2_fallback))
    prim.SetCustomDataByKey("suture:magFilter", ref.sampler.mag_filter)
    prim.SetCustomDataByKey("suture:minFilter", ref.sampler.min_filter)
    prim.SetCustomDataByKey("suture:scale", float(ref.scale))
    return t


def write_material(
    stage: Usd.Stage, path: Sdf.Path, mat: Material, asset: Asset, texture_paths: list[str]
) -> UsdShade.Material:
    """Defines a UsdPreviewSurface material network for ``mat``."""
    material = UsdShade.Material.Define(stage, path)
    surf = UsdShade.Shader.Define(stage, path.AppendChild("PreviewSurface"))
    surf.CreateIdAttr("UsdPreviewSurface")
    r, g, b, a = (float(x) for x in mat.base_color_factor)
    readers: dict[str, UsdShade.Shader] = {}
    inp = surf.CreateInput
    F, C3, N3 = Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Color3f, Sdf.ValueTypeNames.Normal3f
    if mat.base_color is not None:
        t = _texture_shader(
            stage, path, "base_color", mat.base_color, asset, texture_paths, readers, (r, g, b, a)
        )
        inp("diffuseColor", C3).ConnectToSource(t.ConnectableAPI(), "rgb")
        if mat.alpha_mode != "OPAQUE":
            t.CreateOutput("a", F)
            inp("opacity", F).ConnectToSource(t.ConnectableAPI(), "a")
        t.CreateOutput("rgb", C3)
    else:
        inp("diffuseColor", C3).Set(Gf.Vec3f(r, g, b))
        if mat.alpha_mode != "OPAQUE":
            inp("opacity", F).Set(a)
    if mat.alpha_mode == "MASK":
        inp("opacityThreshold", F).Set(float(mat.alpha_cutoff))
    if mat.metallic_roughness is not None:
        scale = (1.0, float(mat.roughness_factor), float(mat.metallic_factor), 1.0)
        t = _texture_shader(
            stage,
            path,
            "metallic_roughness",
            mat.metallic_roughness,
            asset,
            texture_paths,
            readers,
            scale,
        )
        t.CreateOutput("g", F)
        t.CreateOutput("b", F)
        inp("roughness", F).ConnectToSource(t.ConnectableAPI(), "g")
        inp("metallic", F).ConnectToSource(t.ConnectableAPI(), "b")
    else:
        inp("metallic", F).Set(float(mat.metallic_factor))
        inp("roughness", F).Set(float(mat.roughness_factor))
    if mat.emissive is not None:
        e = tuple(float(x) for x in mat.emissive_factor) + (1.0,)
        t = _texture_shader(stage, path, "emissive", mat.emissive, asset, texture_paths, readers, e)
        t.CreateOutput("rgb", C3)
        inp("emissiveColor", C3).ConnectToSource(t.ConnectableAPI(), "rgb")
    elif any(mat.emissive_factor):
        inp("emissiveColor", C3).Set(Gf.Vec3f(*(float(x) for x in mat.emissive_factor)))
    if mat.normal is not None:
        t = _texture_shader(
            stage, path, "normal", mat.normal, asset, texture_paths, readers, (1, 1, 1, 1)
        )
        t.CreateOutput("rgb", N3)
        inp("normal", N3).ConnectToSource(t.ConnectableAPI(), "rgb")
    if mat.occlusion is not None:
        t = _texture_shader(
            stage, path, "occlusion", mat.occlusion, asset, texture_paths, readers, (1, 1, 1, 1)
        )
        t.CreateOutput("r", F)
        inp("occlusion", F).ConnectToSource(t.ConnectableAPI(), "r")
    material.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
    prim = material.GetPrim()
    prim.SetCustomDataByKey("suture:alphaMode", mat.alpha_mode)
    prim.SetCustomDataByKey("suture:doubleSided", bool(mat.double_sided))
    if mat.extras:
        prim.SetCustomDataByKey("suture:gltfExtras", json_dumps(mat.extras))
    if mat.extensions:
        write_extensions(prim, mat.extensions, texture_paths)
    return material


EXT_TEXTURES = "suture:gltfTextures"  # the files that passed-through extensions' textures name


def write_extensions(prim: Usd.Prim, extensions: dict, texture_paths: list[str]) -> None:
    """Uninterpreted glTF extensions as JSON customData; the textures they name are listed in an
    asset-array attribute (so packaging and path resolution see them) and indexed into it."""
    files: list[str] = []

    def local(i: int) -> int | None:
        if not 0 <= i < len(texture_paths):
            return None
        if texture_paths[i] not in files:
            files.append(texture_paths[i])
        return files.index(texture_paths[i])

    prim.SetCustomDataByKey(
        "suture:gltfExtensions", json_dumps(map_texture_infos(extensions, reindexed(local)))
    )
    if files:
        attr = prim.CreateAttribute(EXT_TEXTURES, Sdf.ValueTypeNames.AssetArray, custom=True)
        attr.Set(Sdf.AssetPathArray([Sdf.AssetPath(f) for f in files]))


def write_asset_prims(
    stage: Usd.Stage, root: Sdf.Path, asset: Asset, texture_paths: list[str]
) -> None:
    """Defines ``root``/Geom (nodes, meshes, skeletons) and ``root``/Materials for ``asset``.

    Each node's meshes are authored right after the node and before its child
    nodes, so a traversal meets meshes in the model's order. Joint nodes live in
    their Skeleton (``usd_skel``), not as prims.
    """
    plans = usd_skel.plan_skeletons(asset)
    joints = {j: p for p in plans for j in p.joints}
    skel_roots = {p.root for p in plans}
    animated = set(usd_skel.animated_nodes(asset, plans))
    geom_path = root.AppendChild("Geom")
    geom = (
        UsdSkel.Root.Define(stage, geom_path)
        if -1 in skel_roots
        else UsdGeom.Scope.Define(stage, geom_path)
    ).GetPath()
    mat_paths: list[Sdf.Path] = []
    if asset.materials:
        looks = UsdGeom.Scope.Define(stage, root.AppendChild("Materials")).GetPath()
        names: set[str] = set()
        for mat in asset.materials:
            p = looks.AppendChild(prim_name(mat.name, names))
            write_material(stage, p, mat, asset, texture_paths)
            keep_name(stage.GetPrimAtPath(p), mat.source_name or mat.name)
            mat_paths.append(p)
    taken: dict[Sdf.Path, set[str]] = {}
    groups = usd_instances.instanced_groups(asset)
    shared = {m for members in groups.values() for m in members}
    drawn = {m for inst in asset.instancers for m in inst.meshes}
    by_node: dict[int, list[int]] = {}
    for i, mesh in enumerate(asset.meshes):
        if i not in shared and i not in drawn:
            by_node.setdefault(mesh.node, []).append(i)
    mesh_prims: dict[int, Usd.Prim] = {}
    curves_at: dict[int, list] = {}
    for c in asset.curves:
        curves_at.setdefault(c.node, []).append(c)

    def define_curves(parent: Sdf.Path, node: int) -> None:
        for c in curves_at.get(node, []):
            p = parent.AppendChild(prim_name(c.name, taken.setdefault(parent, set())))
            prim = usd_curves.write_curves(stage, p, c)
            c.path = str(p)
            if c.material >= 0:
                material = UsdShade.Material(stage.GetPrimAtPath(mat_paths[c.material]))
                UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)

    def define_meshes(parent: Sdf.Path, meshes: list[int]) -> None:
        for i in meshes:
            mesh = asset.meshes[i]
            p = parent.AppendChild(prim_name(mesh.name, taken.setdefault(parent, set())))
            m = write_mesh_prim(stage, p, mesh)
            if mesh.extensions:
                write_extensions(m.GetPrim(), mesh.extensions, texture_paths)
            mesh.path = str(p)
            mesh_prims[i] = m.GetPrim()
            if mesh.material >= 0:
                material = UsdShade.Material(stage.GetPrimAtPath(mat_paths[mesh.material]))
                UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(material)
            write_subsets(stage, m.GetPrim(), mesh, mat_paths)
            # a glTF material's doubleSided too, as USD renderers read it
            drawn = mesh.drawn_materials()
            if mesh.double_sided or any(asset.materials[k].double_sided for k in drawn):
                m.CreateDoubleSidedAttr(True)

    prototypes: dict[tuple[int, str], Sdf.Path] = {}
    placed_at: dict[int, list[tuple[int, str]]] = {}
    if groups:
        scope = usd_instances.prototypes_scope(stage, root)
        for key, members in groups.items():
            label = _group_label(asset, members)
            p = scope.AppendChild(prim_name(label, taken.setdefault(scope, set())))
            UsdGeom.Xform.Define(stage, p)
            define_meshes(p, members)
            prototypes[key] = p
            first = asset.meshes[members[0]]
            for n in [first.node, *first.instances]:
                placed_at.setdefault(n, []).append(key)
    instancers_at: dict[int, list] = {}
    for inst in asset.instancers:
        instancers_at.setdefault(inst.node, []).append(inst)
    parents = {n.parent for n in asset.nodes}
    node_paths: list[Sdf.Path | None] = []
    attached = []
    for i, node in enumerate(asset.nodes):
        matrix = node.matrix
        parent_node = node.parent
        if i in joints:
            has_content = (
                i in by_node
                or i in curves_at
                or node.camera >= 0
                or node.light >= 0
                or any(
                    asset.nodes[c].parent == i and c not in joints
                    for c in range(i + 1, len(asset.nodes))
                )
            )
            if not has_content:
                node_paths.append(None)
                node.path = ""
                continue
            # content under a joint: placed at the joint's rest pose, in the Skeleton's space
            plan = joints[i]
            world_p = asset.world_matrix(plan.parent) if plan.parent >= 0 else np.eye(4)
            matrix = asset.world_matrix(i) @ np.linalg.inv(world_p)
            parent_node = plan.parent
            attached.append(node.name)
        parent = geom if parent_node < 0 else node_paths[parent_node]
        p = parent.AppendChild(prim_name(node.name, taken.setdefault(parent, set())))
        xf = (UsdSkel.Root if i in skel_roots else UsdGeom.Xform).Define(stage, p)
        keep_name(xf.GetPrim(), node.source_name or node.name)
        if i in animated:
            usd_skel.add_trs_ops(xf)
        elif not np.array_equal(matrix, np.eye(4)):
            add_static_ops(xf, matrix)
        if node.extras:
            xf.GetPrim().SetCustomDataByKey("suture:gltfExtras", json_dumps(node.extras))
        node_paths.append(p)
        node.path = str(p)
        define_meshes(p, by_node.get(i, []))
        define_curves(p, i)
        alone = not (
            by_node.get(i)
            or curves_at.get(i)
            or i in parents
            or i in skel_roots
            or i in instancers_at
            or node.camera >= 0
            or node.light >= 0
            or len(placed_at.get(i, [])) != 1
        )
        for key in placed_at.get(i, []):
            if alone:  # the node itself is the instance
                usd_instances.place(stage, p, prototypes[key])
                continue
            label = _group_label(asset, groups[key])
            usd_instances.place(
                stage, p.AppendChild(prim_name(label, taken.setdefault(p, set()))), prototypes[key]
            )
        for inst in instancers_at.get(i, []):
            label = _group_label(asset, inst.meshes) + "_instances"
            path = p.AppendChild(prim_name(label, taken.setdefault(p, set())))
            _, proto = usd_instances.write_point_instancer(stage, path, inst)
            define_meshes(proto, inst.meshes)
        if node.camera >= 0:
            cam = asset.cameras[node.camera]
            usd_cameras.write_camera(
                stage, p.AppendChild(prim_name(cam.name, taken.setdefault(p, set()))), cam
            )
        if node.light >= 0:
            light = asset.lights[node.light]
            usd_cameras.write_light(
                stage, p.AppendChild(prim_name(light.name, taken.setdefault(p, set()))), light
            )
    define_meshes(geom, by_node.get(-1, []))
    define_curves(geom, -1)
    if attached:
        asset.warnings.append(
            "content under joints follows them at the rest pose only: " + ", ".join(attached)
        )
    usd_skel.write_skeletons(stage, asset, plans, node_paths, geom, mesh_prims)
    usd_skel.write_animation(stage, asset, plans, node_paths, stage.GetPrimAtPath(root))


def add_static_ops(xf: UsdGeom.Xformable, matrix: np.ndarray) -> None:
    """A node's fixed transform as translate/orient/scale ops (double precision) when USD composes
    those back to exactly ``matrix``, else one 4x4 transform op: placements that only move or
    scale take 24-byte ops instead of a 128-byte matrix, losing nothing."""
    m = np.asarray(matrix, dtype=np.float64)
    if np.array_equal(m[:3, :3], np.eye(3)) and np.array_equal(m[:, 3], [0.0, 0.0, 0.0, 1.0]):
        xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*m[3, :3].tolist()))
        return  # a pure move (the common placement): SetTranslate gives back exactly m
    if np.array_equal(m[:, 3], [0.0, 0.0, 0.0, 1.0]):
        t, q, s = decompose(m)
        ops = []
        if np.any(t != 0.0):
            ops.append(("translate", Gf.Vec3d(*map(float, t)), Gf.Matrix4d().SetTranslate))
        quat = Gf.Quatd(float(q[3]), *map(float, q[:3]))
        if not np.array_equal(q, [0.0, 0.0, 0.0, 1.0]):
            ops.append(("orient", quat, Gf.Matrix4d().SetRotate))
        if np.any(s != 1.0):
            ops.append(("scale", Gf.Vec3d(*map(float, s)), Gf.Matrix4d().SetScale))
        # USD applies the ops in xformOpOrder from the right: scale, then orient, then translate
        composed = Gf.Matrix4d(1.0)
        for _, value, make in ops:
            composed = make(value) * composed
        if np.array_equal(np.asarray(composed), m):
            double = UsdGeom.XformOp.PrecisionDouble
            for kind, value, _ in ops:
                add = {"translate": xf.AddTranslateOp, "orient": xf.AddOrientOp}.get(
                    kind, xf.AddScaleOp
                )
                add(double).Set(value)
            return
    xf.AddTransformOp().Set(Gf.Matrix4d(m.tolist()))


def _group_label(asset: Asset, members: list[int]) -> str:
    first = asset.meshes[members[0]]
    return first.group.split("#")[0] if first.group else first.name


def set_stage_metadata(stage: Usd.Stage, asset: Asset, root_name: str) -> None:
    """defaultPrim, upAxis and metersPerUnit, authored on the stage's root layer."""
    stage.SetDefaultPrim(stage.GetPrimAtPath(f"/{root_name}"))
    UsdGeom.SetStageUpAxis(
        stage, UsdGeom.Tokens.z if asset.up_axis.upper() == "Z" else UsdGeom.Tokens.y
    )
    UsdGeom.SetStageMetersPerUnit(stage, float(asset.meters_per_unit))
    if asset.animations:
        fps = float(asset.frames_per_second)
        usd_skel.set_time_range(
            stage,
            fps,
            min(a.time_range()[0] for a in asset.animations) * fps,
            max(a.time_range()[1] for a in asset.animations) * fps,
        )


def define_root(stage: Usd.Stage, root_name: str, asset: Asset, version: str) -> Usd.Prim:
    """The component-kind default prim, with SutureAssetAPI applied."""
    prim = UsdGeom.Xform.Define(stage, f"/{root_name}").GetPrim()
    Usd.ModelAPI(prim).SetKind(Kind.Tokens.component)
    prim.ApplyAPI("SutureAssetAPI")
    prim.GetAttribute("suture:version").Set(version)
    prim.SetCustomDataByKey(COLOUR_RULE, True)  # its displayColors say which are vertex colours
    src = asset.source.name if isinstance(asset.source, Path) else ""
    prim.GetAttribute("suture:sourceName").Set(src)
    if asset.extras:
        prim.SetCustomDataByKey("suture:gltfExtras", json_dumps(asset.extras))
    if asset.extensions:
        prim.SetCustomDataByKey("suture:gltfExtensions", json_dumps(asset.extensions))
    return prim
