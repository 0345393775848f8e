// The Khronos glTF validator as one long-lived process for suture validate: it reads a file path per
// line on stdin and answers each with one JSON line on stdout. argv[2] is the node_modules folder
// holding gltf-validator.
//
// A file whose bytes were validated before in this process, and which loaded no external resource
// then, gets the earlier answer again without a second validation: the validator's messages are a
// function of the bytes and of the resources it loads (the uri option is only copied into the
// report's header, which is not answered), so they are provably the same. That is the GLB suture
// exports from an asset folder ingested from a GLB validated in the same run. Such an answer has
// "reused": true (suture counts and drops it).
import fs from "node:fs";
import path from "node:path";
import readline from "node:readline";
import { createHash } from "node:crypto";
import { createRequire } from "node:module";

const require = createRequire(path.join(path.resolve(process.argv[2]), "x.js"));
const validator = require("gltf-validator");
const answered = new Map(); // sha256 of a self-contained file's bytes -> its answer

// The validator throws some errors outside the promise it returns (gltf-validator 2.0.0-dev.3.10:
// "Invalid URL encoding" for a data URI whose media type holds a stray '%'), which would end this
// process: such an error is the answer to the file being validated.
let failCurrent = null;
process.on("uncaughtException", (e) => {
  if (failCurrent === null) throw e;
  const fail = failCurrent;
  failCurrent = null;
  fail(e);
});

const selfContained = (report) =>
  Array.isArray(report.info?.resources) && report.info.resources.every((r) => r.storage !== "external");

for await (const file of readline.createInterface({ input: process.stdin, terminal: false })) {
  let answer;
  try {
    const bytes = fs.readFileSync(file); // a Buffer is a Uint8Array: validated without a copy
    const key = createHash("sha256").update(bytes).digest("hex");
    const before = answered.get(key);
    if (before !== undefined) {
      process.stdout.write(JSON.stringify({ ...before, reused: true }) + "\n");
      continue;
    }
    const report = await new Promise((resolve, reject) => {
      failCurrent = reject;
      validator
        .validateBytes(bytes, {
          uri: path.basename(file),
          maxIssues: 0,
          externalResourceFunction: (uri) =>
            new Promise((resolve, reject) => {
              try {
                resolve(new Uint8Array(fs.readFileSync(path.join(path.dirname(file), decodeURIComponent(uri)))));
              } catch (e) {
                reject(e.toString());
              }
            }),
        })
        .then(resolve, reject);
    });
    failCurrent = null;
    const issues = report.issues;
    answer = {
      errors: issues.numErrors,
      warnings: issues.numWarnings,
      infos: issues.numInfos,
      hints: issues.numHints,
      messages: issues.messages.map((m) => ({ code: m.code, severity: m.severity, pointer: m.pointer || "", message: m.message })),
    };
    if (selfContained(report)) answered.set(key, answer);
  } catch (e) {
    failCurrent = null;
    answer = { failure: String(e) };
  }
  process.stdout.write(JSON.stringify(answer) + "\n");
}
