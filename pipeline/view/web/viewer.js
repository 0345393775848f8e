// suture view: the page's script (bundled with three.js by ci/setup into ../data/viewer.bundle.js).
// Reads the asset from the page's JSON (<script id="suture-data">), draws its meshes with a filter
// switch (plain bilinear / continuity map / baked texture) and overlays, and exposes window.suture
// for the tests (UV-space sampling, seam probes, frame timing).
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import SEWING from "./sewing.glsl";

const MODES = { plain: 0, map: 1, baked: 2 };
const OVERLAYS = { none: 0, clusters: 1, filter: 2, error: 3, influence: 4, colors: 5 };
// what the UV-space pass writes: the continuity map, the shader's bilinear, or the cross-seam error
// (|value at the nearest seam point - value at its twin|, alpha 1 where a seam is in reach) of either
const UV_WHAT = { map: 0, plain: 1, "error-plain": 2, "error-map": 3 };

async function inflate(b64) {
  const bin = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
  const stream = new Blob([bin]).stream().pipeThrough(new DecompressionStream("deflate"));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

async function typed(entry) {
  const bytes = await inflate(entry.data);
  return entry.dtype === "float32" ? new Float32Array(bytes.buffer) : entry.dtype === "int32" ? new Int32Array(bytes.buffer) : bytes;
}

const FORMATS = {
  float32: { 1: [THREE.RedFormat, "R32F"], 2: [THREE.RGFormat, "RG32F"], 4: [THREE.RGBAFormat, "RGBA32F"] },
  int32: { 1: [THREE.RedIntegerFormat, "R32I"], 2: [THREE.RGIntegerFormat, "RG32I"], 4: [THREE.RGBAIntegerFormat, "RGBA32I"] },
};

function dataTexture(values, dtype, comps, width, height) {
  const [format, internal] = FORMATS[dtype][comps];
  const need = width * height * comps;
  let data = values;
  if (values.length < need) {
    data = new values.constructor(need);
    data.set(values);
  }
  const tex = new THREE.DataTexture(data, width, height, format, dtype === "float32" ? THREE.FloatType : THREE.IntType);
  tex.internalFormat = internal;
  tex.minFilter = tex.magFilter = THREE.NearestFilter;
  tex.generateMipmaps = false;
  tex.needsUpdate = true;
  return tex;
}

function linearTexture(values, dtype, comps, line) {
  const n = Math.max(1, Math.ceil(values.length / comps));
  return dataTexture(values, dtype, comps, Math.min(line, n), Math.ceil(n / line));
}

const WRAPS = [THREE.RepeatWrapping, THREE.ClampToEdgeWrapping, THREE.MirroredRepeatWrapping];

function imageTexture(img, pixels, filter, wrap) {
  const tex = new THREE.DataTexture(pixels, img.width, img.height, THREE.RGBAFormat, THREE.UnsignedByteType);
  tex.minFilter = tex.magFilter = filter;
  tex.generateMipmaps = false;
  tex.wrapS = WRAPS[wrap[0]];
  tex.wrapT = WRAPS[wrap[1]];
  tex.colorSpace = THREE.NoColorSpace;
  tex.needsUpdate = true;
  return tex;
}

// The uniforms of the sewing sampler for one packed map (schemas/continuity_map_gpu.md).
async function mapUniforms(map, image, pixels) {
  const a = {};
  for (const [name, entry] of Object.entries(map.arrays)) a[name] = { ...entry, values: await typed(entry) };
  const lin = (name) => linearTexture(a[name].values, a[name].dtype, a[name].components, map.line);
  return {
    sewTexture: { value: imageTexture(image, pixels, THREE.NearestFilter, map.wrap) },
    sewCells: { value: dataTexture(a.cells.values, "int32", 4, map.width + 1, map.height + 1) },
    sewEntries: { value: lin("entries") },
    sewPositions: { value: lin("positions") },
    sewTriangles: { value: lin("triangles") },
    sewInstances: { value: lin("instances") },
    sewInstanceChart: { value: lin("instance_chart") },
    sewChart: { value: dataTexture(a.chart.values, "int32", 1, map.width, map.height) },
    sewNsTriangles: { value: lin("ns_triangles") },
    sewNsStart: { value: lin("ns_start") },
    sewNsRows: { value: lin("ns_rows") },
    sewSize: { value: new THREE.Vector2(map.width, map.height) },
    sewPad: { value: new THREE.Vector4(...(map.pad || [0, 0, 0, 0])) },
    sewWrap: { value: new THREE.Vector2(map.wrap[0], map.wrap[1]) },
    sewT: { value: map.triangles },
    sewLine: { value: map.line },
    sewBand: { value: map.band },
  };
}

const VERTEX = `
in vec3 position;
in vec3 normal;
in vec2 uv;
in float cluster;
in vec3 color;
in float influence;
uniform mat4 modelViewMatrix;
uniform mat4 projectionMatrix;
uniform mat3 normalMatrix;
uniform float pointSize;
out vec2 vUv;
out vec3 vNormal;
out vec3 vColor;
out float vInfluence;
flat out int vCluster;
void main() {
  vUv = uv;
  vNormal = normalize(normalMatrix * normal);
  vColor = color;
  vInfluence = influence;
  vCluster = int(cluster);
  gl_PointSize = pointSize;
  gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);
}`;

const FRAGMENT = `
${SEWING}
uniform int mode;     // 0 plain bilinear (the hardware's), 1 the continuity map, 2 the baked texture
uniform int overlay;  // 0 none, 1 cluster ids, 2 the sampler's filter kind, 3 cross-seam error, 4 cage influence b, 5 vertex colours
uniform bool hasTexture;
uniform bool hasMap;
uniform bool hasBaked;
uniform bool lit;
uniform vec4 baseFactor;
uniform sampler2D plainTexture;
uniform sampler2D bakedTexture;
in vec2 vUv;
in vec3 vNormal;
in vec3 vColor;
in float vInfluence;  // the cage binding's b (0 J .. 1 T), -1 on a mesh without a binding
flat in int vCluster;
out vec4 fragColor;

vec3 hue(float h) { return clamp(abs(mod(h * 6.0 + vec3(0.0, 4.0, 2.0), 6.0) - 3.0) - 1.0, 0.0, 1.0); }
vec3 heat(float t) { return clamp(vec3(3.0 * t, 3.0 * t - 1.0, 3.0 * t - 2.0), 0.0, 1.0); }

// The texture's value at uv under the current filter (what the view shows).
vec4 filtered(vec2 uv) {
  int way;
  if (mode == 1 && hasMap) return sewSample(uv, way);
  if (mode == 2 && hasBaked) return texture(bakedTexture, vec2(uv.x, 1.0 - uv.y));
  return texture(plainTexture, vec2(uv.x, 1.0 - uv.y));
}

void main() {
  vec2 flipped = vec2(vUv.x, 1.0 - vUv.y);  // GL's t = 0 is the image's top row
  vec4 c = vec4(1.0);
  int way = 0;
  if (hasTexture) {
    if (mode == 1 && hasMap) c = sewSample(vUv, way);
    else if (mode == 2 && hasBaked) c = texture(bakedTexture, flipped);
    else c = texture(plainTexture, flipped);
  }
  c *= baseFactor;
  if (overlay == 1) c.rgb = hue(fract(float(vCluster) * 0.618034)) * 0.8 + 0.2;
  else if (overlay == 2) {
    int w2;
    if (hasMap) sewSample(vUv, w2); else w2 = 0;
    c.rgb = w2 == 0 ? c.rgb * 0.35 : (w2 == 1 ? vec3(0.1, 0.8, 0.2) : (w2 == 2 ? vec3(0.2, 0.4, 1.0) : (w2 == 3 ? vec3(1.0, 0.3, 0.1) : (w2 == 5 ? vec3(0.7, 0.3, 0.9) : vec3(0.9, 0.9, 0.2)))));
  } else if (overlay == 3) {
    // the cross-seam error of the current filter: within the sampler's band of a seam, the difference
    // between the value at the nearest seam point and at its twin on the other chart (black: none;
    // full scale 32/255); elsewhere the texture in dim grey
    vec2 q, t;
    if (hasTexture && hasMap && sewSeamPoint(vUv, sewBand, q, t)) {
      vec4 d = abs(filtered(q) - filtered(t));
      c.rgb = heat(max(d.r, max(d.g, d.b)) * 8.0);
    } else c.rgb = vec3(0.3 * dot(c.rgb, vec3(0.299, 0.587, 0.114)) + 0.1);
  } else if (overlay == 4) c.rgb = vInfluence < 0.0 ? vec3(0.5) : vec3(vInfluence, 0.0, 1.0 - vInfluence);  // red T, blue J
  else if (overlay == 5) c.rgb = vColor;
  vec3 rgb = c.rgb;
  if (lit) {
    vec3 n = normalize(vNormal) * (gl_FrontFacing ? 1.0 : -1.0);
    float k = 0.35 + 0.65 * max(dot(n, normalize(vec3(0.4, 0.7, 0.6))), 0.0);
    rgb = pow(pow(rgb, vec3(2.2)) * k, vec3(1.0 / 2.2));
  }
  fragColor = vec4(rgb, 1.0);
}`;

const UV_FRAGMENT = `
${SEWING}
uniform sampler2D uvs;
uniform int what;  // UV_WHAT
uniform int grid;  // > 0: sample the uv grid of the target's pixel centres instead of the uvs texture
out vec4 fragColor;
vec4 value(vec2 uv, bool plain) {
  int way;
  return plain ? sewBilinear(sewToGrid(uv)) : sewSample(uv, way);
}
void main() {
  vec2 uv = grid > 0 ? gl_FragCoord.xy / float(grid) : texelFetch(uvs, ivec2(gl_FragCoord.xy), 0).xy;
  if (what < 2) {
    fragColor = value(uv, what == 1);
    return;
  }
  vec2 q, t;
  bool near = sewSeamPoint(uv, sewBand, q, t);
  fragColor = near ? vec4(abs(value(q, what == 2) - value(t, what == 2)).rgb, 1.0) : vec4(0.0);
}`;

// A mesh without a map still binds textures of the sampler's types (an empty float texture on an
// integer sampler is a draw error).
const DEFAULT_UNIFORMS = () => {
  const i4 = () => ({ value: dataTexture(new Int32Array(4), "int32", 4, 1, 1) });
  const i1 = () => ({ value: dataTexture(new Int32Array(1), "int32", 1, 1, 1) });
  const i2 = () => ({ value: dataTexture(new Int32Array(2), "int32", 2, 1, 1) });
  const f4 = () => ({ value: dataTexture(new Float32Array(4), "float32", 4, 1, 1) });
  return {
    sewTexture: f4(), sewCells: i4(), sewEntries: i1(), sewPositions: f4(), sewTriangles: i4(), sewInstances: f4(),
    sewInstanceChart: i1(), sewChart: i1(), sewNsTriangles: i4(), sewNsStart: i1(), sewNsRows: i2(),
    sewSize: { value: new THREE.Vector2(1, 1) }, sewPad: { value: new THREE.Vector4(0, 0, 0, 0) },
    sewWrap: { value: new THREE.Vector2(0, 0) }, sewT: { value: 0 },
    sewLine: { value: 1 }, sewBand: { value: 0 },
  };
};

function b64(bytes) {
  let s = "";
  for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  return btoa(s);
}

async function main() {
  const data = JSON.parse(document.getElementById("suture-data").textContent);
  const canvas = document.getElementById("view");
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.outputColorSpace = THREE.LinearSRGBColorSpace;  // the shader writes display values itself
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0.16, 0.17, 0.19);
  const camera = new THREE.PerspectiveCamera(40, 1, 0.01, 1000);
  const zUp = data.up_axis === "Z";  // the stage's up axis: the orbit turns about it
  if (zUp) camera.up.set(0, 0, 1);
  const controls = new OrbitControls(camera, canvas);

  // every texture must fit the device: the cells texture is (W + 1) x (H + 1), a linear one `line` wide
  const gl = renderer.getContext(), limit = gl.getParameter(gl.MAX_TEXTURE_SIZE);
  for (const m of data.maps) {
    const rows = Math.max(...Object.values(m.arrays).map((a) => Math.ceil(a.count / a.components / m.line)));
    if (Math.max(m.width + 1, m.height + 1, rows) > limit)
      throw new Error(`a ${m.width}x${m.height} continuity map needs textures over this device's ${limit} texels`);
  }
  const images = await Promise.all(data.images.map((img) => inflate(img.data)));
  const maps = await Promise.all(data.maps.map((m) => mapUniforms(m, data.images[m.image], images[m.image])));
  const state = { mode: data.maps.length ? "map" : "plain", overlay: "none", lit: true, seams: false };
  const materials = [];
  const seamLines = [];
  const box = new THREE.Box3();

  for (const mesh of data.meshes) {
    const geo = new THREE.BufferGeometry();
    const f32 = async (e) => new Float32Array((await inflate(e)).buffer);
    geo.setAttribute("position", new THREE.BufferAttribute(await f32(mesh.position), 3));
    geo.setAttribute("normal", new THREE.BufferAttribute(await f32(mesh.normal), 3));
    geo.setAttribute("uv", new THREE.BufferAttribute(await f32(mesh.uv), 2));
    geo.setAttribute("cluster", new THREE.BufferAttribute(await f32(mesh.cluster), 1));
    geo.setAttribute("color", new THREE.BufferAttribute(await f32(mesh.color), 3));
    geo.setAttribute("influence", new THREE.BufferAttribute(await f32(mesh.influence), 1));
    geo.computeBoundingBox();
    box.union(geo.boundingBox);
    const mapU = mesh.map >= 0 ? maps[mesh.map] : DEFAULT_UNIFORMS();
    const img = mesh.image >= 0 ? data.images[mesh.image] : null;
    const baked = mesh.baked >= 0 ? data.images[mesh.baked] : null;
    const wrap = mesh.wrap || [0, 0];
    const uniforms = {
      ...mapU,
      mode: { value: 1 }, overlay: { value: 0 }, lit: { value: true }, pointSize: { value: 1 },
      hasTexture: { value: !!img }, hasMap: { value: mesh.map >= 0 }, hasBaked: { value: !!baked },
      baseFactor: { value: new THREE.Vector4(...mesh.base_color_factor) },
      plainTexture: { value: img ? imageTexture(img, images[mesh.image], THREE.LinearFilter, wrap) : null },
      bakedTexture: { value: baked ? imageTexture(baked, images[mesh.baked], THREE.LinearFilter, wrap) : null },
    };
    const material = new THREE.RawShaderMaterial({
      glslVersion: THREE.GLSL3, vertexShader: VERTEX, fragmentShader: FRAGMENT, uniforms,
      side: mesh.double_sided ? THREE.DoubleSide : THREE.FrontSide,
    });
    materials.push(material);
    const obj = new THREE.Mesh(geo, material);
    obj.name = mesh.name;
    scene.add(obj);
    if (mesh.seams) {
      const lg = new THREE.BufferGeometry();
      lg.setAttribute("position", new THREE.BufferAttribute(await f32(mesh.seams), 3));
      const lines = new THREE.LineSegments(lg, new THREE.LineBasicMaterial({ color: 0xffd000, depthTest: false }));
      lines.visible = false;
      lines.renderOrder = 1;
      scene.add(lines);
      seamLines.push(lines);
    }
    mesh._geometry = geo;
    mesh._uniforms = uniforms;
  }

  const centre = box.getCenter(new THREE.Vector3());
  const radius = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1e-6);
  const view = zUp ? new THREE.Vector3(0.6, -1, 0.45) : new THREE.Vector3(0.6, 0.45, 1);
  camera.position.copy(centre).add(view.normalize().multiplyScalar(radius * 3));
  camera.near = radius / 100;
  camera.far = radius * 100;
  controls.target.copy(centre);
  controls.update();

  const apply = () => {
    for (const m of materials) {
      m.uniforms.mode.value = MODES[state.mode];
      m.uniforms.overlay.value = OVERLAYS[state.overlay];
      m.uniforms.lit.value = state.lit;
    }
    for (const l of seamLines) l.visible = state.seams;
  };
  const resize = () => {
    const w = canvas.clientWidth || 800, h = canvas.clientHeight || 600;
    renderer.setSize(w, h, false);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
  };
  const draw = () => {
    resize();
    renderer.render(scene, camera);
  };
  for (const [id, key] of [["mode", "mode"], ["overlay", "overlay"]]) {
    const el = document.getElementById(id);
    el.value = state[key];
    el.addEventListener("change", () => { state[key] = el.value; apply(); draw(); });
  }
  for (const id of ["lit", "seams"]) {
    const el = document.getElementById(id);
    el.checked = state[id];
    el.addEventListener("change", () => { state[id] = el.checked; apply(); draw(); });
  }
  controls.addEventListener("change", draw);
  window.addEventListener("resize", draw);
  apply();
  draw();

  const ortho = new THREE.OrthographicCamera(-1, 1, 1, -1, 0, 1);
  const quad = new THREE.Mesh(new THREE.BufferGeometry(), null);
  quad.geometry.setAttribute("position", new THREE.BufferAttribute(new Float32Array([-1, -1, 0, 3, -1, 0, -1, 3, 0]), 3));
  quad.frustumCulled = false;
  const quadScene = new THREE.Scene();
  quadScene.add(quad);

  window.suture = {
    info: () => ({ meshes: data.meshes.map((m) => ({ name: m.name, map: m.map, image: m.image, baked: m.baked })), maps: data.maps.length, up: camera.up.toArray() }),
    set: (key, value) => { state[key] = value; apply(); draw(); },
    // The continuity map (what "map"), the manual bilinear ("plain") or the cross-seam error of either
    // ("error-map", "error-plain"; UV_WHAT) of map `index` at uvs ([u0, v0, u1, ...]), rendered by a
    // full-screen pass into a float target: [r, g, b, a] per point.
    sampleUV(index, uvs, what = "map") {
      const n = uvs.length / 2, w = Math.min(n, 1024), h = Math.ceil(n / w);
      const src = new Float32Array(w * h * 4);
      for (let i = 0; i < n; ++i) { src[4 * i] = uvs[2 * i]; src[4 * i + 1] = uvs[2 * i + 1]; }
      const uvTex = dataTexture(src, "float32", 4, w, h);
      quad.material = new THREE.RawShaderMaterial({
        glslVersion: THREE.GLSL3, vertexShader: "in vec3 position; void main() { gl_Position = vec4(position, 1.0); }",
        fragmentShader: UV_FRAGMENT, uniforms: { ...maps[index], uvs: { value: uvTex }, what: { value: UV_WHAT[what] }, grid: { value: 0 } },
      });
      const target = new THREE.WebGLRenderTarget(w, h, { type: THREE.FloatType, format: THREE.RGBAFormat, depthBuffer: false });
      renderer.setRenderTarget(target);
      renderer.render(quadScene, ortho);
      const out = new Float32Array(w * h * 4);
      renderer.readRenderTargetPixels(target, 0, 0, w, h, out);
      renderer.setRenderTarget(null);
      target.dispose(); uvTex.dispose(); quad.material.dispose();
      return Array.from(out.subarray(0, 4 * n));
    },
    // A screen-space render of mesh `index`'s seam points (world xyz) as 1-pixel points through the
    // mesh's own material, once with their uvs on one seam instance and once on the other; returns
    // both RGBA8 read-backs (base64) of a size x size target.
    probe(index, xyz, uv0, uv1, mode, size = 256) {
      const mesh = data.meshes[index];
      const target = new THREE.WebGLRenderTarget(size, size, { type: THREE.UnsignedByteType, format: THREE.RGBAFormat });
      const material = materials[index].clone();
      Object.assign(material.uniforms, materials[index].uniforms, { mode: { value: MODES[mode] }, overlay: { value: 0 }, lit: { value: false }, pointSize: { value: 1 } });
      material.depthTest = false;
      const pts = new THREE.BufferGeometry();
      const n = xyz.length / 3;
      pts.setAttribute("position", new THREE.BufferAttribute(new Float32Array(xyz), 3));
      pts.setAttribute("normal", new THREE.BufferAttribute(new Float32Array(3 * n), 3));
      pts.setAttribute("cluster", new THREE.BufferAttribute(new Float32Array(n), 1));
      pts.setAttribute("color", new THREE.BufferAttribute(new Float32Array(3 * n), 3));
      pts.setAttribute("influence", new THREE.BufferAttribute(new Float32Array(n), 1));
      const points = new THREE.Points(pts, material);
      points.frustumCulled = false;
      const probeScene = new THREE.Scene();
      probeScene.add(points);
      const cam = camera.clone();
      cam.aspect = 1;
      cam.updateProjectionMatrix();
      const shots = [];
      for (const uv of [uv0, uv1]) {
        pts.setAttribute("uv", new THREE.BufferAttribute(new Float32Array(uv), 2));
        renderer.setRenderTarget(target);
        renderer.setClearColor(0x000000, 0);
        renderer.clear();
        renderer.render(probeScene, cam);
        const px = new Uint8Array(size * size * 4);
        renderer.readRenderTargetPixels(target, 0, 0, size, size, px);
        shots.push(b64(px));
      }
      renderer.setRenderTarget(null);
      target.dispose(); material.dispose(); pts.dispose();
      void mesh;
      return shots;
    },
    // Mean milliseconds per full-screen UV-space pass over a size x size float target (every pixel
    // samples map `index`: the continuity map, or with plain the shader's own bilinear).
    passTime(index, plain, frames = 5, size = 1024) {
      const material = new THREE.RawShaderMaterial({
        glslVersion: THREE.GLSL3, vertexShader: "in vec3 position; void main() { gl_Position = vec4(position, 1.0); }",
        fragmentShader: UV_FRAGMENT, uniforms: { ...maps[index], uvs: { value: null }, what: { value: plain ? 1 : 0 }, grid: { value: size } },
      });
      quad.material = material;
      const target = new THREE.WebGLRenderTarget(size, size, { type: THREE.FloatType, format: THREE.RGBAFormat, depthBuffer: false });
      const px = new Float32Array(4);
      renderer.setRenderTarget(target);
      const once = () => { renderer.render(quadScene, ortho); renderer.readRenderTargetPixels(target, 0, 0, 1, 1, px); };
      once();
      const t0 = performance.now();
      for (let i = 0; i < frames; ++i) once();
      const ms = (performance.now() - t0) / frames;
      renderer.setRenderTarget(null);
      target.dispose(); material.dispose();
      return ms;
    },
    // The view as drawn now at size x size (the page's camera, the current state): RGBA8 rows from the
    // bottom, base64.
    snapshot(size = 256) {
      renderer.setSize(size, size, false);
      camera.aspect = 1; camera.updateProjectionMatrix();
      renderer.render(scene, camera);
      const gl = renderer.getContext(), px = new Uint8Array(size * size * 4);
      gl.readPixels(0, 0, size, size, gl.RGBA, gl.UNSIGNED_BYTE, px);
      return b64(px);
    },
    // Mean milliseconds per frame of `frames` renders of the whole view at size x size in `mode`.
    frameTime(mode, frames = 10, size = 1024) {
      state.mode = mode; apply();
      renderer.setSize(size, size, false);
      camera.aspect = 1; camera.updateProjectionMatrix();
      const gl = renderer.getContext(), px = new Uint8Array(4);
      renderer.render(scene, camera);
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
      const t0 = performance.now();
      for (let i = 0; i < frames; ++i) { renderer.render(scene, camera); gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px); }
      return (performance.now() - t0) / frames;
    },
  };
  document.body.dataset.ready = "1";
}

main().catch((err) => {
  console.error(err);
  document.body.dataset.ready = "error";
  document.getElementById("status").textContent = String(err);
});
