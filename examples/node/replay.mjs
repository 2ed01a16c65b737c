// Replay a brdfx artifact's reference pairs with onnxruntime-node, without any brdfx code.
//
//   node replay.mjs ARTIFACT_DIR        (npm install first; see README "Artifacts and validation")
//
// Reads ARTIFACT_DIR/artifact.json, checks the schema major version, the ONNX file name (a plain name
// inside the folder) and its SHA-256, runs model.onnx on the recorded reference inputs and compares the
// output f with the recorded outputs: |f - f_ref| <= rtol |f_ref| + atol. Exit 0 when every pair
// matches, 1 when the artifact is invalid, 2 when the path is unusable.
import { createHash } from 'node:crypto';
import { existsSync, lstatSync, readFileSync } from 'node:fs';
import path from 'node:path';
import ort from 'onnxruntime-node';

const SUPPORTED_MAJOR = 1;

function fail(code, message) {
  console.error(`replay: ${message}`);
  process.exit(code);
}

function readInside(dir, name) {
  if (typeof name !== 'string' || !/^[A-Za-z0-9_][A-Za-z0-9_.-]*$/.test(name) || name.includes('..')) {
    fail(1, `${dir}: file name ${JSON.stringify(name)} is not a plain name inside the artifact`);
  }
  const file = path.join(dir, name);
  if (!existsSync(file)) fail(1, `${dir}: ${name} is missing`);
  if (lstatSync(file).isSymbolicLink()) fail(1, `${dir}: ${name} is a symbolic link`);
  return readFileSync(file);
}

async function main() {
  const dir = process.argv[2];
  if (!dir) fail(2, 'usage: node replay.mjs ARTIFACT_DIR');
  if (!existsSync(path.join(dir, 'artifact.json'))) fail(2, `${dir}: not an artifact (no artifact.json)`);
  let doc;
  try {
    doc = JSON.parse(readInside(dir, 'artifact.json').toString('utf8'));
  } catch (err) {
    fail(1, `${dir}: artifact.json is not valid JSON (${err.message})`);
  }
  if (doc === null || typeof doc !== 'object' || Array.isArray(doc)) fail(1, `${dir}: artifact.json is not an object`);
  const major = Number(String(doc.schema_version).split('.')[0]);
  if (major !== SUPPORTED_MAJOR) fail(1, `${dir}: schema version ${doc.schema_version} (this script reads ${SUPPORTED_MAJOR}.x)`);
  const model = readInside(dir, doc.onnx.file);
  const digest = createHash('sha256').update(model).digest('hex');
  if (digest !== doc.onnx.sha256) fail(1, `${dir}: ${doc.onnx.file} does not match its SHA-256`);

  let session;
  try {
    session = await ort.InferenceSession.create(new Uint8Array(model));
  } catch (err) {
    fail(1, `${dir}: onnxruntime-node cannot load the graph (${String(err.message).split('\n')[0]})`);
  }
  const ref = doc.reference;
  const feeds = {};
  for (const spec of doc.signature.inputs) {
    const rows = ref.inputs[spec.name];
    if (!Array.isArray(rows)) fail(1, `${dir}: no reference values for input ${spec.name}`);
    const flat = rows.flat();
    const dims = spec.shape.length === 2 ? [rows.length, spec.shape[1]] : [rows.length];
    feeds[spec.name] = new ort.Tensor('float32', Float32Array.from(flat), dims);
  }
  const result = await session.run(feeds);
  const f = result.f.data;
  const expected = ref.outputs.f.flat();
  if (f.length !== expected.length) fail(1, `${dir}: the graph gives ${f.length} values, ${expected.length} recorded`);
  let worst = 0;
  for (let i = 0; i < f.length; i++) {
    const err = Math.abs(f[i] - expected[i]);
    const allowed = ref.rtol * Math.abs(expected[i]) + ref.atol;
    worst = Math.max(worst, err / allowed);
    if (!(err <= allowed)) {
      fail(1, `${dir}: reference value ${i} replays to ${f[i]}, recorded ${expected[i]}`);
    }
  }
  console.log(`ok ${dir}: ${doc.kind} ${doc.name}, ${ref.outputs.f.length} reference pairs reproduced by ` +
              `onnxruntime-node (worst ${(worst * 100).toFixed(3)}% of the tolerance)`);
}

main().catch((err) => fail(1, String(err && err.message ? err.message : err).split('\n')[0]));
