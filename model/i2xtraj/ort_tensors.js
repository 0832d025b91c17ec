// ONNX Runtime (npm onnxruntime-node) and raw tensor files, shared by
// model/i2xtraj/ort_run.js and bench/ort_time.js.
//
// A tensor folder holds a manifest [{name, dtype: "float32"|"int64", shape,
// file}] and one little-endian raw file per tensor, relative to the folder
// (model/i2xtraj/ort.py writes and reads the same form).
'use strict';
const fs = require('fs');
const path = require('path');

const arrayTypes = {float32: Float32Array, int64: BigInt64Array};

// onnxruntime-node from $I2X_ORT_NODE_MODULES (scripts/install-ort.sh) or the usual lookup.
function loadOrt() {
  const ortDir = process.env.I2X_ORT_NODE_MODULES;
  return require(ortDir ? path.join(ortDir, 'onnxruntime-node') : 'onnxruntime-node');
}

// The manifest's tensors as ort.Tensor feeds, by name.
function readFeeds(ort, dir, manifest = 'inputs.json') {
  const specs = JSON.parse(fs.readFileSync(path.join(dir, manifest), 'utf8'));
  const feeds = {};
  for (const spec of specs) {
    const ArrayType = arrayTypes[spec.dtype];
    if (!ArrayType) throw new Error(`input ${spec.name}: unsupported dtype ${spec.dtype}`);
    const bytes = fs.readFileSync(path.join(dir, spec.file));
    const data = new ArrayType(bytes.buffer, bytes.byteOffset, bytes.byteLength / ArrayType.BYTES_PER_ELEMENT);
    feeds[spec.name] = new ort.Tensor(spec.dtype, data, spec.shape);
  }
  return feeds;
}

// A session on one thread with every graph optimisation.
function createSession(ort, modelPath) {
  return ort.InferenceSession.create(modelPath, {
    intraOpNumThreads: 1,
    interOpNumThreads: 1,
    graphOptimizationLevel: 'all',
    executionMode: 'sequential',
  });
}

module.exports = {loadOrt, readFeeds, createSession};
