// An independent glTF evaluator for the tests: three.js's GLTFLoader and AnimationMixer.
// Usage: node gltf_eval.mjs FILE CLIP TIME... (CLIP -1: no animation)
// Prints one JSON object: {"clips": [{"name", "duration"}], "samples": [[x, y, z, ...] per time],
// "strokes": [{"kind": "Points"|"LineSegments"|"LineLoop"|"Line", "points": [x, y, z, ...]}]}
// with the world-space positions of every mesh vertex (skinned and morphed), meshes in scene order.
import fs from "node:fs";
import path from "node:path";
import { pathToFileURL } from "node:url";

// FileLoader reports progress with the browser's ProgressEvent while reading data URIs
globalThis.ProgressEvent ??= class ProgressEvent extends Event {
  constructor(type, init = {}) {
    super(type);
    Object.assign(this, init);
  }
};

const here = path.dirname(new URL(import.meta.url).pathname);
const modules = path.resolve(process.env.SUTURE_NODE_MODULES || path.join(here, "node", "node_modules"));
const THREE = await import(pathToFileURL(path.join(modules, "three/build/three.module.js")));
const { GLTFLoader } = await import(pathToFileURL(path.join(modules, "three/examples/jsm/loaders/GLTFLoader.js")));
const { MeshoptDecoder } = await import(
  pathToFileURL(path.join(modules, "three/examples/jsm/libs/meshopt_decoder.module.js"))
);

// The document with every buffer as a data URI and without images (geometry is all we evaluate).
function selfContained(file) {
  const raw = fs.readFileSync(file);
  let doc, bin = null;
  if (raw.readUInt32LE(0) === 0x46546c67) {
    let off = 12;
    while (off < raw.length) {
      const len = raw.readUInt32LE(off), type = raw.readUInt32LE(off + 4);
      const chunk = raw.subarray(off + 8, off + 8 + len);
      if (type === 0x4e4f534a) doc = JSON.parse(chunk.toString("utf8"));
      else if (type === 0x004e4942) bin = chunk;
      off += 8 + len;
    }
  } else {
    doc = JSON.parse(raw.toString("utf8"));
  }
  (doc.buffers || []).forEach((b, i) => {
    let data;
    if (b.uri === undefined && b.extensions?.EXT_meshopt_compression?.fallback) return;
    if (b.uri === undefined) data = bin;
    else if (b.uri.startsWith("data:")) return;
    else data = fs.readFileSync(path.join(path.dirname(file), decodeURIComponent(b.uri)));
    b.uri = "data:application/octet-stream;base64," + Buffer.from(data).toString("base64");
  });
  delete doc.images;
  delete doc.textures;
  delete doc.samplers;
  for (const m of doc.materials || []) {
    const pbr = m.pbrMetallicRoughness || {};
    delete pbr.baseColorTexture;
    delete pbr.metallicRoughnessTexture;
    delete m.normalTexture;
    delete m.occlusionTexture;
    delete m.emissiveTexture;
    delete m.extensions;
  }
  return doc;
}

const [file, clipArg, ...times] = process.argv.slice(2);
const doc = selfContained(file);
const gltf = await new Promise((resolve, reject) =>
  new GLTFLoader().setMeshoptDecoder(MeshoptDecoder).parse(JSON.stringify(doc), "", resolve, reject),
);
// glTF rotations are unit quaternions; three.js would apply a non-unit key as a scale too
for (const c of gltf.animations)
  for (const track of c.tracks)
    if (track instanceof THREE.QuaternionKeyframeTrack && !track.createInterpolant.isInterpolantFactoryMethodGLTFCubicSpline) {
      const q = new THREE.Quaternion();
      for (let i = 0; i + 3 < track.values.length; i += 4)
        q.fromArray(track.values, i).normalize().toArray(track.values, i);
    }
const clips = gltf.animations.map((c) => ({ name: c.name, duration: c.duration }));
const mixer = new THREE.AnimationMixer(gltf.scene);
const clip = Number(clipArg);
if (clip >= 0) {
  const action = mixer.clipAction(gltf.animations[clip]);
  action.setLoop(THREE.LoopOnce, 1);
  action.clampWhenFinished = true;
  action.play();
}
const meshes = [];
gltf.scene.traverse((o) => {
  if (o.isMesh) meshes.push(o);
});
const samples = [];
const v = new THREE.Vector3();
const instance = new THREE.Matrix4();
for (const t of times.map(Number)) {
  mixer.setTime(t);
  gltf.scene.updateMatrixWorld(true);
  const out = [];
  for (const m of meshes) {
    const n = m.geometry.attributes.position.count;
    const copies = m.isInstancedMesh ? m.count : 1; // EXT_mesh_gpu_instancing
    for (let k = 0; k < copies; k++) {
      if (m.isInstancedMesh) m.getMatrixAt(k, instance);
      for (let i = 0; i < n; i++) {
        m.getVertexPosition(i, v);
        if (m.isInstancedMesh) v.applyMatrix4(instance);
        v.applyMatrix4(m.matrixWorld);
        out.push(v.x, v.y, v.z);
      }
    }
  }
  samples.push(out);
}
// point and line objects (drawn as they stand after the last time): their kind and the world
// positions of their vertices in drawing order (the index applied)
const strokes = [];
gltf.scene.traverse((o) => {
  if (!(o.isPoints || o.isLine)) return;
  const pos = o.geometry.attributes.position;
  const order = o.geometry.index ? Array.from(o.geometry.index.array) : [...Array(pos.count).keys()];
  const points = [];
  for (const i of order) {
    v.fromBufferAttribute(pos, i).applyMatrix4(o.matrixWorld);
    points.push(v.x, v.y, v.z);
  }
  strokes.push({ kind: o.type, points });
});
console.log(JSON.stringify({ clips, samples, strokes }));
