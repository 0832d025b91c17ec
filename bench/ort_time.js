// Times ONNX Runtime (npm onnxruntime-node) on one ONNX file: 1 intra-op and
// 1 inter-op thread, every graph optimisation, inputs from raw tensors.
//
//   node bench/ort_time.js MODEL.onnx DIR RUNS
// DIR/inputs.json: [{name, dtype, shape, file}] (model/i2xtraj/ort.py's form).
// Prints {"median_ms": ..., "runs_ms": [...]} after 3 warm-up runs.
'use strict';
const fs = require('fs');
const path = require('path');

const ortDir = process.env.I2X_ORT_NODE_MODULES;
const ort = require(ortDir ? path.join(ortDir, 'onnxruntime-node') : 'onnxruntime-node');
const arrayTypes = {float32: Float32Array, int64: BigInt64Array};

async function main() {
  const [modelPath, dir, runsText] = process.argv.slice(2);
  const runs = Number(runsText || 20);
  const specs = JSON.parse(fs.readFileSync(path.join(dir, 'inputs.json'), 'utf8'));
  const feeds = {};
  for (const spec of specs) {
    const ArrayType = arrayTypes[spec.dtype];
    const bytes = fs.readFileSync(path.join(dir, spec.file));
    const data = new ArrayType(bytes.buffer, bytes.byteOffset, bytes.byteLength / ArrayType.BYTES_PER_ELEMENT);
    feeds[spec.name] = new ort.Tensor(spec.dtype, data, spec.shape);
  }
  const session = await ort.InferenceSession.create(modelPath, {
    intraOpNumThreads: 1,
    interOpNumThreads: 1,
    graphOptimizationLevel: 'all',
    executionMode: 'sequential',
  });
  for (let i = 0; i < 3; ++i) await session.run(feeds);
  const times = [];
  for (let i = 0; i < runs; ++i) {
    const t0 = process.hrtime.bigint();
    await session.run(feeds);
    times.push(Number(process.hrtime.bigint() - t0) / 1e6);
  }
  const sorted = [...times].sort((a, b) => a - b);
  console.log(JSON.stringify({median_ms: sorted[Math.floor(sorted.length / 2)], runs_ms: times}));
}

main().catch((err) => {
  console.error(`ort_time: ${err.message}`);
  process.exit(1);
});
