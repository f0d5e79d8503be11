// Validate a glTF file with the Khronos glTF-Validator; print its JSON report.
//   node validate.mjs FILE.glb
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

const path = process.argv[2];
const data = new Uint8Array(await readFile(path));
const report = await validator.validateBytes(data, { maxIssues: 200 });
process.stdout.write(JSON.stringify(report, null, 1) + "\n");
