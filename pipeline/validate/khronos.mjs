// The Khronos glTF validator as one long-lived process for suture validate: it reads a file path per
// line on stdin and answers each with one JSON line on stdout. argv[2] is the node_modules folder
// holding gltf-validator.
import fs from "node:fs";
import path from "node:path";
import readline from "node:readline";
import { createRequire } from "node:module";

const require = createRequire(path.join(path.resolve(process.argv[2]), "x.js"));
const validator = require("gltf-validator");

for await (const file of readline.createInterface({ input: process.stdin, terminal: false })) {
  let answer;
  try {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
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
    });
    const issues = report.issues;
    answer = {
      errors: issues.numErrors,
      warnings: issues.numWarnings,
      infos: issues.numInfos,
      hints: issues.numHints,
      messages: issues.messages.map((m) => ({ code: m.code, severity: m.severity, pointer: m.pointer || "", message: m.message })),
    };
  } catch (e) {
    answer = { failure: String(e) };
  }
  process.stdout.write(JSON.stringify(answer) + "\n");
}
