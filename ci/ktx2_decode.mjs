// Decodes level 0 of a Basis Universal KTX2 file with three.js's copy of the Basis Universal
// transcoder (the one its KTX2Loader runs in a worker), an implementation independent of suture's,
// for the KTX2 tests. Prints {"width", "height", "rgba": base64 RGBA8, row 0 at the top}.
// usage: node ci/ktx2_decode.mjs FILE.ktx2   (SUTURE_NODE_MODULES: the node_modules with three)
import fs from "node:fs";
import path from "node:path";
import { createRequire } from "node:module";

const here = path.dirname(new URL(import.meta.url).pathname);
const modules = path.resolve(process.env.SUTURE_NODE_MODULES || path.join(here, "node", "node_modules"));
const dir = path.join(modules, "three", "examples", "jsm", "libs", "basis");
const source = fs.readFileSync(path.join(dir, "basis_transcoder.js"), "utf8");
// a classic script defining the BASIS factory: run it with node's require for its file access
const BASIS = new Function("module", "exports", "require", "__dirname", `${source}\nreturn BASIS;`)(
  { exports: {} },
  {},
  createRequire(path.join(dir, "basis_transcoder.js")),
  dir,
);
const RGBA32 = 13; // basis_universal's transcoder_texture_format cTFRGBA32

const M = await BASIS({ wasmBinary: fs.readFileSync(path.join(dir, "basis_transcoder.wasm")) });
M.initializeBasis();
const file = new M.KTX2File(new Uint8Array(fs.readFileSync(process.argv[2])));
if (!file.isValid() || !file.startTranscoding()) {
  console.error(`not a transcodable KTX2 file: ${process.argv[2]}`);
  process.exit(3);
}
const out = new Uint8Array(file.getImageTranscodedSizeInBytes(0, 0, 0, RGBA32));
if (!file.transcodeImage(out, 0, 0, 0, RGBA32, 0, -1, -1)) {
  console.error(`transcoding failed: ${process.argv[2]}`);
  process.exit(3);
}
process.stdout.write(
  JSON.stringify({ width: file.getWidth(), height: file.getHeight(), rgba: Buffer.from(out).toString("base64") }),
);
file.close();
file.delete();
